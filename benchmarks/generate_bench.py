"""Dataset generation benchmark: labelled images per second with 1 and 2 local workers at
320x240 and 640x480, with the time split across sample, build + compile, render + label,
encode and write; and at 320x240 with one worker, with the appearance randomisation aimed
at transfer (`kitchen_sim.dataset.TRANSFER`: library textures, exposure, white balance,
noise, blur, JPEG), and with it plus the scene knobs of the real-photo runs (photo views,
distractor shapes, kitchen doors, handle shapes), against without, in the same run; and at
320x240 with 4 views of each built kitchen (`--views-per-scene 4`) against one, with 1 and
2 workers. Targets: 2 workers at least 1.7x one; with the randomisation at least 80% of the
images per second without; 4 views per scene at least 2.5x one.

    python benchmarks/generate_bench.py [--images 48] [--out benchmarks/results/generate.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import kitchen_sim  # noqa: F401  (sets MUJOCO_GL)
from kitchen_sim.dataset import TRANSFER
from kitchen_sim.generate import GenerateConfig, generate

# the scene knobs that the README's real-photo rows add to TRANSFER
SCENES = (
    ("photo_view_probability", 0.5),
    ("shapes", (4, 10)),
    ("room_door_probability", 0.5),
    ("hardware_probability", 0.8),
)


def run(width: int, height: int, workers: int, images: int, randomize=(), views: int = 1) -> dict:
    config = GenerateConfig(
        "kitchen-train",
        num_images=images,
        seed=1,
        width=width,
        height=height,
        randomize=randomize,
        views_per_scene=views,
    )
    arrivals: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        report = generate(
            Path(tmp) / "ds",
            config,
            workers=workers,
            progress=False,
            on_item=lambda _: arrivals.append(time.perf_counter()),
        )
    per_image = {k: v / report.generated for k, v in report.stage_seconds.items()}
    # steady state: after each worker's first image (process start, imports, GL context)
    steady = (len(arrivals) - workers) / (arrivals[-1] - arrivals[workers - 1])
    return {
        "images": report.generated,
        "scenes": config.scenes,
        "seconds": report.seconds,
        "images_per_s": report.images_per_second,
        "steady_images_per_s": steady,
        # stage times are summed over workers: per image, as spent inside a worker
        "stage_seconds_per_image": per_image,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--images", type=int, default=48)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/generate.json"))
    args = parser.parse_args()
    results: dict = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "images_per_run": args.images,
        "runs": {},
    }
    for width, height in ((320, 240), (640, 480)):
        one = run(width, height, 1, args.images)
        two = run(width, height, 2, args.images)
        key = f"{width}x{height}"
        entry = {
            "workers_1": one,
            "workers_2": two,
            "speedup_2_over_1": two["images_per_s"] / one["images_per_s"],
            "steady_speedup_2_over_1": two["steady_images_per_s"] / one["steady_images_per_s"],
        }
        results["runs"][key] = entry
        print(
            f"{key}: 1 worker {one['images_per_s']:.2f} img/s, 2 workers "
            f"{two['images_per_s']:.2f} img/s: {entry['speedup_2_over_1']:.2f}x "
            f"(steady state {entry['steady_speedup_2_over_1']:.2f}x)"
        )
    plain = results["runs"]["320x240"]["workers_1"]
    for key, randomize in (("transfer", TRANSFER), ("transfer_and_scenes", TRANSFER + SCENES)):
        timed = run(320, 240, 1, args.images, randomize=randomize)
        ratio = timed["steady_images_per_s"] / plain["steady_images_per_s"]
        results[key] = {
            "overrides": dict(randomize),
            "320x240_workers_1": timed,
            "steady_ratio_to_plain": ratio,
        }
        print(f"320x240 with {key}: {ratio:.2f}x plain (steady state)")
    views: dict = {}
    for workers in (1, 2):
        # one view and four in turn, twice: the machine's speed drifts between runs apart
        pairs = [
            (run(320, 240, workers, args.images), run(320, 240, workers, args.images, views=4))
            for _ in range(2)
        ]
        ratio = sum(p["seconds"] for p, _ in pairs) / sum(f["seconds"] for _, f in pairs)
        views[f"workers_{workers}"] = {
            "views_per_scene_1": [p for p, _ in pairs],
            "views_per_scene_4": [f for _, f in pairs],
            "ratio_4_to_1": ratio,
        }
        print(f"320x240, {workers} worker(s): 4 views per scene {ratio:.2f}x one")
    results["views_per_scene"] = views
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
