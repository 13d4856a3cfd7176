"""Detector benchmark: each trained detector's whole per-image detection time (proposals
included, from an empty proposal cache) at 320x240 and 640x480 on the same images, with its
F1 (at its operating threshold) and COCO AP@0.5 on the dataset beside it, and its speed-up
over the first checkpoint named; selective search alone (fast and quality) for reference.

    python benchmarks/detector_bench.py --data out/reproduce-quick/data/kitchen-test \\
        --checkpoint small=out/reproduce-quick/runs/small/round3/model.safetensors \\
        --checkpoint rcnn=out/reproduce-quick/runs/rcnn/model.safetensors \\
        [--images 10] [--out benchmarks/results/detector.json]

At 640x480 the images are the dataset's, upscaled (bicubic), so every detector sees the same
pixels; the learned detector runs at its checkpoint's own scale times the upscaling (one
that detects 320x240 renders at 480x360 detects their 640x480 upscales at 960x720).
Targets (issue "Learned proposals"): the learned detector <= 0.15 s per 320x240 image and
<= 0.5 s per 640x480 image on 2 cores, >= 3x faster than fast selective search +
classification.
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
import torch
from PIL import Image

from dfsu.core.checkpoint import read_meta
from dfsu.core.data import load_detection_data
from dfsu.core.detector import Detector
from dfsu.core.evaluate import detect_dataset, evaluate_results
from dfsu.core.proposals import ProposalParams, selective_search

SIZES = ((320, 240), (640, 480))


def seconds_per_image(detector: Detector, images: list[np.ndarray]) -> float:
    detector(images[0])  # warm-up (allocations, one-time set-up), not counted
    start = time.perf_counter()
    for image in images[1:]:
        detector(image)
    return (time.perf_counter() - start) / max(len(images) - 1, 1)


def at_scale(detector: Detector, factor: float) -> Detector:
    """The learned detector's transform sizes times `factor`, for images `factor` times the
    size of those it detects at its own scale."""
    if detector.mode == "rcnn":
        transform = detector.model.transform
        transform.min_size = tuple(round(s * factor) for s in transform.min_size)
        transform.max_size = round(transform.max_size * factor)
    return detector


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, required=True, help="a test dataset folder")
    parser.add_argument(
        "--checkpoint", action="append", required=True, metavar="NAME=CKPT", help="repeatable"
    )
    parser.add_argument("--images", type=int, default=10, help="images timed per size")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/detector.json"))
    args = parser.parse_args()
    named = dict(c.split("=", 1) for c in args.checkpoint)
    data = load_detection_data(args.data)
    height, width = data.images[0].shape[1:]
    base = [data.rgb(i) for i in range(min(args.images + 1, len(data)))]
    images = {
        f"{w}x{h}": [np.asarray(Image.fromarray(im).resize((w, h), Image.BICUBIC)) for im in base]
        for w, h in SIZES
    }
    results: dict = {
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "torch_threads": torch.get_num_threads(),
        },
        "data": str(args.data),
        "timed_images": len(base) - 1,
        "selective_search": {},
        "detectors": {},
    }
    for size, ims in images.items():
        results["selective_search"][size] = {
            mode: seconds_per_image(
                lambda im, p=ProposalParams(mode=mode, max_proposals=0): selective_search(im, p),
                ims,
            )
            for mode in ("fast", "quality")
        }
        print(f"selective search {size}: {results['selective_search'][size]}")
    first = None
    for name, path in named.items():
        threshold = read_meta(Path(path)).detector.score_threshold
        with tempfile.TemporaryDirectory() as cache:  # scores down to 0.05, as dfsu evaluate
            detector = Detector.from_checkpoint(
                path, proposal_cache=Path(cache), score_threshold=min(0.05, threshold)
            )
            metrics = evaluate_results(detect_dataset(detector, data), threshold, width, height)
            entry = {
                "checkpoint": path,
                "mode": detector.mode,
                "f1": metrics["operating_point"]["f1"],
                "ap50": metrics["coco"]["ap50"],
                "threshold": threshold,
            }
        for (size_width, _), (size, ims) in zip(SIZES, images.items(), strict=True):
            with tempfile.TemporaryDirectory() as cache:
                detector = at_scale(
                    Detector.from_checkpoint(path, proposal_cache=Path(cache)), size_width / width
                )
                entry[f"seconds_{size}"] = seconds_per_image(detector, ims)
        first = first or entry
        for size in images:
            entry[f"speedup_{size}"] = first[f"seconds_{size}"] / entry[f"seconds_{size}"]
        results["detectors"][name] = entry
        print(
            f"{name}: F1 {entry['f1']:.3f} AP@0.5 {entry['ap50']:.3f}; "
            + ", ".join(
                f"{s} {entry[f'seconds_{s}']:.3f} s ({entry[f'speedup_{s}']:.1f}x)" for s in images
            )
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
