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
Each learned detector is timed again as its exported ONNX graph in ONNX Runtime (NAME-onnx:
`dfsu export`, the same boxes), F1 and AP included; one with motion heads also without them
(the same weights, the heads taken off, timed in turn with them: `motion_cost_SIZE`, the
ratio of its time with them to without), and where the dataset has depth (`kitchen-sim
depth`) with them told each image's camera (intrinsics, depth, up: origins from the depth,
axes squared to the surfaces) over without them at the dataset's size:
`motion_camera_cost`. `batch_cost`: the learned network's time per image with two and four
images a batch (a vector env's frames batched) over one at a time, at the dataset's size.
Targets (issue "Learned proposals"): the learned detector <= 0.15 s per 320x240 image and
<= 0.5 s per 640x480 image on 2 cores, >= 3x faster than fast selective search +
classification; (issue "Speed and scale") <= 0.03 s and <= 0.12 s, exported or not;
(issue "How it moves") the motion heads add at most 10% to a detection.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from dfsu.core.checkpoint import read_meta
from dfsu.core.data import load_detection_data
from dfsu.core.detector import CURVE_SCORE, Detector, image_tensor
from dfsu.core.evaluate import detect_dataset, evaluate_results
from dfsu.core.proposals import ProposalParams, selective_search

SIZES = ((320, 240), (640, 480))


def seconds_per_image(
    detector: Detector, images: list[np.ndarray], cameras: list[dict] | None = None
) -> float:
    """Seconds per image of `detector` over `images[1:]` (each told its camera from
    `cameras`, where given), `images[0]` a warm-up (allocations, one-time set-up)."""
    told = cameras or [{}] * len(images)
    detector(images[0], **told[0])
    start = time.perf_counter()
    for image, camera in zip(images[1:], told[1:], strict=True):
        detector(image, **camera)
    return (time.perf_counter() - start) / max(len(images) - 1, 1)


def motion_cost(
    detector: Detector,
    images: list[np.ndarray],
    cameras: list[dict] | None = None,
    rounds: int = 3,
) -> float:
    """A learned detector's time per image with its motion heads (told each image's camera
    from `cameras`, where given: `DetectionData.camera`) over its time without them: each
    image detected with them and without in turn (the heads taken off and put back), so
    that the two times of an image are taken a moment apart and the machine's drift
    cancels; the best of `rounds` per image and way, summed over the images."""
    heads = detector.model.roi_heads
    motion = heads.motion_head
    told = cameras or [{}] * len(images)
    best = {on: np.full(len(images), np.inf) for on in (True, False)}
    detector(images[0], **told[0])  # warm-up
    try:
        for _ in range(rounds):
            for i, (image, camera) in enumerate(zip(images, told, strict=True)):
                for on in (True, False):
                    heads.motion_head = motion if on else None
                    start = time.perf_counter()
                    detector(image, **(camera if on else {}))
                    best[on][i] = min(best[on][i], time.perf_counter() - start)
    finally:
        heads.motion_head = motion
    return float(best[True].sum() / best[False].sum())


@torch.no_grad()
def batch_cost(detector: Detector, images: list[np.ndarray], sizes=(2, 4)) -> dict[str, float]:
    """The learned detector's network over `images` several at a time, as a vector env's
    workers' frames would be batched (torchvision pads a batch to one size): per batch size,
    its time per image over one image at a time (the best of two rounds each)."""
    tensors = [image_tensor(im) for im in images]
    detector.model(tensors[:1])  # warm-up

    def per_image(size: int) -> float:
        best = float("inf")
        for _ in range(2):
            start = time.perf_counter()
            for i in range(0, len(tensors) - size + 1, size):
                detector.model(tensors[i : i + size])
            best = min(best, (time.perf_counter() - start) / (len(tensors) // size * size))
        return best

    one = per_image(1)
    return {f"batch_{size}_over_single": per_image(size) / one for size in sizes}


def at_scale(detector: Detector, factor: float) -> Detector:
    """The learned detector's transform sizes times `factor`, for images `factor` times the
    size of those it detects at its own scale."""
    if detector.mode == "rcnn":
        transform = detector.model.transform
        transform.min_size = tuple(round(s * factor) for s in transform.min_size)
        transform.max_size = round(transform.max_size * factor)
    return detector


def onnx_entry(path: Path, data, images: dict[str, list[np.ndarray]], width: int) -> dict:
    """The learned detector's exported graph in ONNX Runtime (`dfsu.learned.onnx`): F1 and
    AP on the dataset, seconds per image at every size (a graph per scale)."""
    from dfsu.learned.onnx import OnnxRcnn, export_onnx

    meta = read_meta(path)
    threshold = meta.detector.score_threshold
    entry: dict = {"checkpoint": str(path), "mode": "rcnn", "runtime": "onnx"}
    with tempfile.TemporaryDirectory() as tmp:
        for (size_width, _), (size, ims) in zip(SIZES, images.items(), strict=True):
            graph = OnnxRcnn(export_onnx(path, Path(tmp) / f"{size}.onnx", size_width / width))
            if size_width == width:
                curve = replace(meta.detector, score_threshold=min(CURVE_SCORE, threshold))
                found = detect_dataset(Detector(graph, "rcnn", config=curve), data)
                metrics = evaluate_results(found, threshold, width, data.images[0].shape[1])
                entry.update(
                    f1=metrics["operating_point"]["f1"],
                    ap50=metrics["coco"]["ap50"],
                    threshold=threshold,
                )
            detector = Detector(graph, "rcnn", config=meta.detector)
            entry[f"seconds_{size}"] = seconds_per_image(detector, ims)
    return entry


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
                path, proposal_cache=Path(cache), score_threshold=min(CURVE_SCORE, threshold)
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
                if detector.mode == "rcnn" and size_width == width:
                    entry["batch_cost"] = batch_cost(detector, ims)
                if detector.predicts_motion:
                    entry[f"motion_cost_{size}"] = motion_cost(detector, ims)
                    if size_width == width and data.depth is not None:
                        cameras = [data.camera(i) for i in range(len(ims))]
                        entry["motion_camera_cost"] = motion_cost(detector, ims, cameras)
        entries = {name: entry}
        if entry["mode"] == "rcnn":
            entries[f"{name}-onnx"] = onnx_entry(Path(path), data, images, width)
        for key, e in entries.items():
            first = first or e
            for size in images:
                e[f"speedup_{size}"] = first[f"seconds_{size}"] / e[f"seconds_{size}"]
            results["detectors"][key] = e
            print(
                f"{key}: F1 {e['f1']:.3f} AP@0.5 {e['ap50']:.3f}; "
                + ", ".join(
                    f"{s} {e[f'seconds_{s}']:.3f} s ({e[f'speedup_{s}']:.1f}x)" for s in images
                )
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
