"""Environment benchmark: KitchenReach-v1 steps per second state-only, with 128x128 images,
and with a detector in the loop (detections are refreshed on every reset, so the detector
costs once per episode); state-only steps per second of `gym.make_vec(...,
vectorization_mode="async")` with 1 and with 2 worker processes (resets included, as a
training loop sees them); resident memory after 10 and after 200 resets; then success rates
of the scripted policies over seeded episodes, on KitchenReach-v1 and (pan, then reach) on
KitchenFind-v1. KitchenAct-v1's state-only steps per second are measured beside
KitchenReach-v1's, in the same process (`--steps-only` measures just these two).
Targets: 500 state-only steps/s on one core, 30 steps/s with 128x128 images; KitchenAct-v1
at least 70% of KitchenReach-v1's state-only rate; 2 async workers >= 1.7x one; resident
memory after 200 resets within 10% of that after 10; oracle success >= 95%,
detection-guided >= 80% with the quick-preset checkpoint; KitchenFind-v1's
search-then-reach >= 85% with ground-truth detections.

    python benchmarks/env_bench.py [--episodes 200] [--checkpoint CKPT] [--steps-only]
        [--out benchmarks/results/env.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import kitchen_sim  # noqa: F401  (sets MUJOCO_GL, registers the env)
from kitchen_sim.envs import KitchenActEnv, KitchenFindEnv, KitchenReachEnv
from kitchen_sim.policies import POLICIES, evaluate_policy


def steps_per_second(env: KitchenReachEnv, episodes: int = 10) -> float:
    """Random-action steps per second over `episodes` seeded episodes (kitchens differ in
    cost by a third), resets not counted (see `resets_per_second`)."""
    steps, spent = 0, 0.0
    for seed in range(episodes):
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        done = False
        while not done:
            action = rng.uniform(-1, 1, env.action_space.shape)
            start = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            spent += time.perf_counter() - start
            steps += 1
            done = terminated or truncated
    return steps / spent


def vector_steps_per_second(workers: int, steps: int = 4000) -> float:
    """State-only environment steps per second of `workers` async worker processes, random
    actions, over `steps` environment steps in all; automatic resets included."""
    envs = gym.make_vec(
        "KitchenReach-v1",
        num_envs=workers,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
        image=False,
    )
    envs.reset(seed=0)
    envs.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(steps // workers):
        envs.step(envs.action_space.sample())
    rate = steps // workers * workers / (time.perf_counter() - start)
    envs.close()
    return rate


def resets_per_second(env: KitchenReachEnv, n: int = 5) -> float:
    start = time.perf_counter()
    for seed in range(n):
        env.reset(seed=seed)
    return n / (time.perf_counter() - start)


def resident_mb() -> float:
    """This process's resident memory, MB (Linux)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory_over_resets(marks: tuple[int, ...] = (10, 200)) -> dict[str, float]:
    """Resident memory after each of `marks` resets of one environment (320x240)."""
    env = KitchenReachEnv(image_size=(320, 240), image=False)
    out = {}
    for seed in range(max(marks)):
        env.reset(seed=seed)
        if seed + 1 in marks:
            out[f"after_{seed + 1}_resets"] = resident_mb()
    env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/env.json"))
    parser.add_argument(
        "--steps-only",
        action="store_true",
        help="only the state-only steps per second of KitchenReach-v1 and KitchenAct-v1",
    )
    args = parser.parse_args()
    results: dict = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count()}}
    state = KitchenReachEnv(image=False)
    reach_rate = steps_per_second(state)
    act_rate = steps_per_second(KitchenActEnv(image=False, image_size=(160, 120)))
    results["steps_per_s"] = {
        "state_only": reach_rate,
        "act_state_only": act_rate,
        "act_over_reach": act_rate / reach_rate,
    }
    if args.steps_only:
        _write(results, args.out)
        return
    one, two = vector_steps_per_second(1), vector_steps_per_second(2)
    results["async_steps_per_s"] = {"workers_1": one, "workers_2": two, "ratio": two / one}
    results["steps_per_s"]["image_128"] = steps_per_second(KitchenReachEnv(image_size=(128, 128)))
    results["resets_per_s"] = resets_per_second(state)
    rss = memory_over_resets()
    results["rss_mb"] = {**rss, "ratio": rss["after_200_resets"] / rss["after_10_resets"]}
    detector = None
    if args.checkpoint is not None:
        from dfsu.cli import REACH_THRESHOLD
        from dfsu.core.detector import Detector

        # a fresh proposal cache: every reset pays for its selective search, as a new
        # kitchen would (the user cache would serve these seeds' images from disk)
        cache = Path(tempfile.mkdtemp())
        detector = Detector.from_checkpoint(
            args.checkpoint, proposal_cache=cache, score_threshold=REACH_THRESHOLD
        )
        with_det = KitchenReachEnv(image_size=(320, 240), image=False, detector=detector)
        results["resets_per_s_with_detector"] = resets_per_second(with_det, 3)
    print(json.dumps(results, indent=1))
    results["checkpoint"] = str(args.checkpoint) if args.checkpoint else None
    results["policies"] = {}
    reach, find = KitchenReachEnv, KitchenFindEnv
    runs_of = [("oracle", reach, "oracle", None), ("detector", reach, "detector", detector)]
    if detector is not None:  # the same policy on true boxes: what detection errors cost
        runs_of.append(("detector_true_labels", reach, "detector", None))
    runs_of.append(("random", reach, "random", None))
    runs_of.append(("find", find, "find", None))  # KitchenFind-v1: look, then reach
    if detector is not None:
        runs_of.append(("find_checkpoint", find, "find", detector))
    for name, env_class, policy, det in runs_of:
        env = env_class(image_size=(320, 240), image=False, detector=det)
        run = evaluate_policy(env, POLICIES[policy](), args.episodes)
        env.close()
        summary = run["summary"]["all"]
        results["policies"][name] = {
            "env": env_class.__name__,
            "episodes": summary["episodes"],
            "success_rate": summary["success_rate"],
            "final_distance_mean": summary["final_distance"],
            "detector": "checkpoint" if det is not None else "ground truth",
        }
        if env_class is find:
            calls = [e["detector_calls"] for e in run["episodes"]]
            results["policies"][name]["detector_calls_mean"] = float(np.mean(calls))
        print(f"{name}: success {summary['success_rate']:.1%} over {args.episodes} episodes")
    _write(results, args.out)


def _write(results: dict, out: Path) -> None:
    print(json.dumps(results, indent=1))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
