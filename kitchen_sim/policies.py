"""Reaching policies for `KitchenReachEnv`, with one small interface: `reset(env, obs)` at
the start of an episode, then `act(obs) -> action` each step. The scripted ones read the
robot's state from the environment, so they drive any of its observation layouts and frames
("ee" control).

- `OraclePolicy` goes to the nearest point of the true target area.
- `DetectionPolicy` takes the best detection of the target category within the arm's
  reach, lifts its box centre to 3-D with the head camera's depth image, intrinsics and
  pose (`KitchenReachEnv.detection_goal`), and goes there.
- `FindPolicy` (for `KitchenFindEnv`) pans the head until the target category is
  detected, then reaches it as `DetectionPolicy` does.
- `RandomPolicy` samples actions.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from kitchen_sim.detections import Detections
from kitchen_sim.envs import KitchenReachEnv


class Policy(Protocol):
    def reset(self, env: KitchenReachEnv, obs: dict[str, Any]) -> None: ...

    def act(self, obs: dict[str, Any]) -> np.ndarray: ...


class _Approach:
    """Go to a point `standoff` metres short of the goal first, then in: on the robot's side
    for fixture parts (the hand arrives square to fronts and handles instead of raking across
    counters), above for objects resting on surfaces (categories 6-10)."""

    def __init__(self, category: int, standoff: float = 0.1) -> None:
        self.standoff = standoff
        self.from_above = 6 <= category <= 10
        self.stage = 0

    def action(self, env: KitchenReachEnv, goal: np.ndarray) -> np.ndarray:
        tip = env.tip_position
        if self.stage == 0:
            if self.from_above:
                away = np.array([0.0, 0.0, 1.0])
            else:
                base = np.array([*env.scene.spec.robot.pos, goal[2]]) if env.scene else tip
                away = base - goal
                away[2] = 0.0
            norm = np.linalg.norm(away)
            waypoint = goal + (away / norm * self.standoff if norm > 1e-6 else 0.0)
            if np.linalg.norm(waypoint - tip) < 0.03:
                self.stage = 1
            else:
                return env.action_towards(waypoint)
        return env.action_towards(goal)


class OraclePolicy:
    """Straight to the closest point of the closest target area (the simulator's truth)."""

    def reset(self, env: KitchenReachEnv, obs: dict[str, Any]) -> None:
        self.env = env
        self.approach = _Approach(env.target_category)

    def goal(self) -> np.ndarray:
        return self.env.closest_target_point()[1]

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        return self.approach.action(self.env, self.goal())


class DetectionPolicy:
    """Best reachable detection of the target category -> box centre -> depth -> 3-D goal
    (`KitchenReachEnv.detection_goal`, on the observation's detections where it has them);
    with none, the arm holds still."""

    def __init__(self, depth_percentile: float = 25.0) -> None:
        self.depth_percentile = depth_percentile

    def reset(self, env: KitchenReachEnv, obs: dict[str, Any]) -> None:
        self.env = env
        self.approach = _Approach(env.target_category)
        seen = Detections.from_array(obs["detections"]) if "detections" in obs else None
        self.goal = env.detection_goal(seen, self.depth_percentile)

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        if self.goal is None:
            return np.zeros(3, dtype=np.float32)
        return self.approach.action(self.env, self.goal)


class FindPolicy:
    """For `KitchenFindEnv`: pan the head until a detection of the target category lifts
    to a point the arm can reach (`KitchenReachEnv.detection_goal`), then hold the head and
    reach it as `DetectionPolicy` does. The head turns towards the front first (where the
    arms reach), and on across the whole `pan_range` if nothing turns up."""

    def reset(self, env: KitchenReachEnv, obs: dict[str, Any]) -> None:
        self.env = env
        self.approach = _Approach(env.target_category)
        self.goal: np.ndarray | None = None
        self.direction = -1.0 if float(obs["head_pan"][0]) > 0 else 1.0

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        if self.goal is None:
            self.goal = self.env.detection_goal(Detections.from_array(obs["detections"]))
        if self.goal is not None:
            return np.append(self.approach.action(self.env, self.goal), 0.0).astype(np.float32)
        lo, hi = self.env.pan_range  # type: ignore[attr-defined]
        pan = float(obs["head_pan"][0])
        if (self.direction > 0 and pan >= hi - 0.02) or (self.direction < 0 and pan <= lo + 0.02):
            self.direction = -self.direction
        return np.array([0.0, 0.0, 0.0, self.direction], dtype=np.float32)


class RandomPolicy:
    """Uniform random actions from the environment's own generator."""

    def reset(self, env: KitchenReachEnv, obs: dict[str, Any]) -> None:
        self.env = env

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        return self.env.np_random.uniform(-1.0, 1.0, self.env.action_space.shape).astype(np.float32)


POLICIES = {
    "oracle": OraclePolicy,
    "detector": DetectionPolicy,
    "find": FindPolicy,
    "random": RandomPolicy,
}


def run_episode(
    env: KitchenReachEnv, policy: Policy, seed: int, frames: list[np.ndarray] | None = None
) -> dict[str, Any]:
    """One seeded episode; returns success, final distance, steps and the target (and the
    detector calls, where the environment counts them)."""
    obs, info = env.reset(seed=seed)
    policy.reset(env, obs)
    steps, success = 0, False
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        steps += 1
        if frames is not None:
            frames.append(env.head_view()[0])
        if terminated or truncated:
            success = bool(info["is_success"])
            break
    result = {
        "seed": seed,
        "success": success,
        "distance": info["distance"],
        "steps": steps,
        "target": info["target"],
        "part": info["target_part"],
    }
    if "family" in info:  # KitchenAct-v1: the action, and how far it got
        result["family"] = info["family"]
        result["progress"] = info["progress"]
    if "detector_calls" in info:
        result["detector_calls"] = info["detector_calls"]
    return result


def evaluate_policy(
    env: KitchenReachEnv,
    policy: Policy,
    episodes: int,
    seed: int = 0,
    frames: list[np.ndarray] | None = None,
) -> dict[str, Any]:
    """Episodes seeded `seed, seed + 1, ...`; `frames` collects the first one's head views.

    Returns `{"summary": summarize(...), "episodes": [run_episode(...) per episode]}`.
    """
    results = [
        run_episode(env, policy, seed + k, frames if k == 0 else None) for k in range(episodes)
    ]
    return {"summary": summarize(results), "episodes": results}


def summarize(results: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per target category (per action family, for `KitchenAct-v1`'s episodes) and for
    `"all"`: episodes, success rate, mean final distance, mean steps of the successful
    episodes (None without any)."""
    by_target: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        by_target[r.get("family", r["target"])].append(r)
    summary: dict[str, dict[str, Any]] = {}
    for name, rs in [*sorted(by_target.items()), ("all", list(results))]:
        ok = [r for r in rs if r["success"]]
        summary[name] = {
            "episodes": len(rs),
            "success_rate": len(ok) / len(rs) if rs else 0.0,
            "final_distance": sum(r["distance"] for r in rs) / len(rs) if rs else None,
            "steps_to_success": sum(r["steps"] for r in ok) / len(ok) if ok else None,
        }
    return summary


def summary_table(summary: dict[str, dict[str, Any]]) -> str:
    """`summarize`'s result as a text table, one row per target and one for all."""
    rows = [f"{'target':<24}{'episodes':>9}{'success':>9}{'distance':>10}{'steps':>7}"]
    for name, s in summary.items():  # None (no episode, no success) shows as nan; 0.0 as 0
        distance, steps = (
            float("nan") if s[k] is None else s[k] for k in ("final_distance", "steps_to_success")
        )
        rows.append(
            f"{name:<24}{s['episodes']:>9}{s['success_rate']:>9.0%}{distance:>10.3f}{steps:>7.0f}"
        )
    return "\n".join(rows)
