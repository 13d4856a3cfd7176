"""Reaching policies for `KitchenReachEnv`, with one small interface: `reset(env, obs)` at
the start of an episode, then `act(obs) -> action` each step.

- `OraclePolicy` goes to the nearest point of the true target area.
- `DetectionPolicy` takes the best detection of the target category within the arm's
  reach, lifts its box centre to 3-D with the head camera's depth image, intrinsics and
  pose, and goes there.
- `RandomPolicy` samples actions.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from kitchen_sim.camera import backproject
from kitchen_sim.detections import Detections
from kitchen_sim.env import KitchenReachEnv


class Policy(Protocol):
    def reset(self, env: KitchenReachEnv, obs: dict[str, Any]) -> None: ...

    def act(self, obs: dict[str, Any]) -> np.ndarray: ...


def _towards(goal: np.ndarray, tip: np.ndarray, max_step: float) -> np.ndarray:
    return np.clip((goal - tip) / max_step, -1.0, 1.0).astype(np.float32)


class _Approach:
    """Go to a point `standoff` metres short of the goal first, then in: on the robot's side
    for fixture parts (the hand arrives square to fronts and handles instead of raking across
    counters), above for objects resting on surfaces (categories 6-10)."""

    def __init__(self, category: int, standoff: float = 0.1) -> None:
        self.standoff = standoff
        self.from_above = 6 <= category <= 10
        self.stage = 0

    def action(self, env: KitchenReachEnv, goal: np.ndarray, tip: np.ndarray) -> np.ndarray:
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
                return _towards(waypoint, tip, env.max_step)
        return _towards(goal, tip, env.max_step)


class OraclePolicy:
    """Straight to the closest point of the closest target area (the simulator's truth)."""

    def reset(self, env: KitchenReachEnv, obs: dict[str, Any]) -> None:
        self.env = env
        self.approach = _Approach(int(obs["target_category"]))

    def goal(self) -> np.ndarray:
        return self.env.closest_target_point()[1]

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        return self.approach.action(self.env, self.goal(), obs["gripper_pos"])


class DetectionPolicy:
    """Best reachable detection of the target category -> box centre -> depth -> 3-D goal.

    Every detection of the category is lifted to 3-D: its box centre at a low percentile of
    the depths in the box's central third (functional parts stand out from the surfaces
    behind them, and a thin handle's box holds some of the door behind it). The goal is the
    highest-scoring point the active arm can reach; with none, the arm holds still.
    """

    def __init__(self, depth_percentile: float = 25.0) -> None:
        self.depth_percentile = depth_percentile

    def reset(self, env: KitchenReachEnv, obs: dict[str, Any]) -> None:
        self.env = env
        self.approach = _Approach(int(obs["target_category"]))
        self.goal: np.ndarray | None = None
        mine = Detections.from_array(obs["detections"]).of_category(obs["target_category"])
        _, depth, k, pose = env.head_view(self_filter=True)
        for x0, y0, x1, y1 in mine.sorted().boxes:
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            w, h = max(1.0, (x1 - x0) / 3), max(1.0, (y1 - y0) / 3)
            rows = slice(int(max(0, cy - h / 2)), int(min(depth.shape[0], cy + h / 2 + 1)))
            cols = slice(int(max(0, cx - w / 2)), int(min(depth.shape[1], cx + w / 2 + 1)))
            patch = depth[rows, cols]
            patch = patch[np.isfinite(patch)]
            if not len(patch):
                continue
            z = np.percentile(patch, self.depth_percentile)
            point = backproject(np.array([[cx, cy]]), np.array([z]), pose, k)[0]
            if env.reachable(point):  # the best-scoring reachable detection
                self.goal = point
                break

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        if self.goal is None:
            return np.zeros(3, dtype=np.float32)
        return self.approach.action(self.env, self.goal, obs["gripper_pos"])


class RandomPolicy:
    """Uniform random actions from the environment's own generator."""

    def reset(self, env: KitchenReachEnv, obs: dict[str, Any]) -> None:
        self.env = env

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        return self.env.np_random.uniform(-1.0, 1.0, self.env.action_space.shape).astype(np.float32)


POLICIES = {"oracle": OraclePolicy, "detector": DetectionPolicy, "random": RandomPolicy}


def run_episode(
    env: KitchenReachEnv, policy: Policy, seed: int, frames: list[np.ndarray] | None = None
) -> dict[str, Any]:
    """One seeded episode; returns success, final distance, steps and the target."""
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
    return {
        "seed": seed,
        "success": success,
        "distance": info["distance"],
        "steps": steps,
        "target": info["target"],
        "part": info["target_part"],
    }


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
    """Per target category and for `"all"`: episodes, success rate, mean final distance,
    mean steps of the successful episodes (None without any)."""
    by_target: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        by_target[r["target"]].append(r)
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
    for name, s in summary.items():
        steps = s["steps_to_success"]
        rows.append(
            f"{name:<24}{s['episodes']:>9}{s['success_rate']:>9.0%}"
            f"{s['final_distance'] or float('nan'):>10.3f}{steps or float('nan'):>7.0f}"
        )
    return "\n".join(rows)
