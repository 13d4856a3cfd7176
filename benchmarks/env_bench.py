"""Environment benchmark: KitchenReach-v0 steps per second state-only, with 128x128 images,
and with a detector in the loop (detections are refreshed on every reset, so the detector
costs once per episode); resident memory after 10 and after 200 resets; then success rates
of the three policies over seeded episodes.
Targets: 500 state-only steps/s on one core, 30 steps/s with 128x128 images; resident
memory after 200 resets within 10% of that after 10; oracle success >= 95%,
detection-guided >= 80% with the quick-preset checkpoint.

    python benchmarks/env_bench.py [--episodes 200] [--checkpoint CKPT]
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

import numpy as np

import kitchen_sim  # noqa: F401  (sets MUJOCO_GL, registers the env)
from kitchen_sim.env import KitchenReachEnv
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
    args = parser.parse_args()
    results: dict = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count()}}
    state = KitchenReachEnv(image=False)
    images = KitchenReachEnv(image_size=(128, 128))
    results["steps_per_s"] = {
        "state_only": steps_per_second(state),
        "image_128": steps_per_second(images),
    }
    results["resets_per_s"] = resets_per_second(state)
    rss = memory_over_resets()
    results["rss_mb"] = {**rss, "ratio": rss["after_200_resets"] / rss["after_10_resets"]}
    detector = None
    if args.checkpoint is not None:
        from dfsu.cli import REACH_THRESHOLD
        from dfsu.detector import Detector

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
    runs_of = [("oracle", "oracle", None), ("detector", "detector", detector)]
    if detector is not None:  # the same policy on true boxes: what detection errors cost
        runs_of.append(("detector_true_labels", "detector", None))
    runs_of.append(("random", "random", None))
    for name, policy, det in runs_of:
        env = KitchenReachEnv(image_size=(320, 240), image=False, detector=det)
        summary = evaluate_policy(env, POLICIES[policy](), args.episodes)["summary"]["all"]
        env.close()
        results["policies"][name] = {
            "episodes": summary["episodes"],
            "success_rate": summary["success_rate"],
            "final_distance_mean": summary["final_distance"],
            "detector": "checkpoint" if det is not None else "ground truth",
        }
        print(f"{name}: success {summary['success_rate']:.1%} over {args.episodes} episodes")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
