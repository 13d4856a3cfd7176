"""Environment benchmark: KitchenReach-v0 steps per second state-only, with 128x128 images,
and with a detector in the loop (detections are refreshed on every reset, so the detector
costs once per episode); then success rates of the three policies over seeded episodes.
Targets: 500 state-only steps/s on one core, 30 steps/s with 128x128 images; oracle
success >= 95%, detection-guided >= 80% with the quick-preset checkpoint.

    python benchmarks/env_bench.py [--episodes 200] [--checkpoint CKPT]
        [--out benchmarks/results/env.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

import kitchen_sim  # noqa: F401  (sets MUJOCO_GL, registers the env)
from kitchen_sim.env import KitchenReachEnv
from kitchen_sim.policies import POLICIES, run_episode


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


def resets_per_second(env: KitchenReachEnv, n: int = 5) -> float:
    start = time.perf_counter()
    for seed in range(n):
        env.reset(seed=seed)
    return n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/env.json"))
    args = parser.parse_args()
    results: dict = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count()}}
    state = KitchenReachEnv(image=False)
    images = KitchenReachEnv(image_size=(128, 128))
    results["steps_per_s"] = {
        "state_only": steps_per_second(state),
        "image_128": steps_per_second(images),
    }
    results["resets_per_s"] = resets_per_second(state)
    detector = None
    if args.checkpoint is not None:
        from kitchen_sim.cli import _dfsu_detector

        detector = _dfsu_detector(args.checkpoint)
        with_det = KitchenReachEnv(image_size=(320, 240), image=False, detector=detector)
        results["resets_per_s_with_detector"] = resets_per_second(with_det, 3)
    print(json.dumps(results, indent=1))
    results["checkpoint"] = str(args.checkpoint) if args.checkpoint else None
    results["policies"] = {}
    runs_of = [("oracle", "oracle", None), ("detector", "detector", detector)]
    if detector is not None:  # the same policy on true boxes: what detection errors cost
        runs_of.append(("detector_true_labels", "detector", None))
    runs_of.append(("random", "random", None))
    for name, policy, det in runs_of:
        env = KitchenReachEnv(image_size=(320, 240), image=False, detector=det)
        runs = [run_episode(env, POLICIES[policy](), seed) for seed in range(args.episodes)]
        rate = sum(r["success"] for r in runs) / len(runs)
        results["policies"][name] = {
            "episodes": len(runs),
            "success_rate": rate,
            "final_distance_mean": float(np.mean([r["distance"] for r in runs])),
            "detector": "checkpoint" if det is not None else "ground truth",
        }
        print(f"{name}: success {rate:.1%} over {len(runs)} episodes")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
