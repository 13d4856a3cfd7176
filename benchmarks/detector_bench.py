"""Detector benchmark: per image at 640x480 and 320x240, selective-search time and count
(quality vs fast), and classification time per crop vs with shared features on the same
proposals; training samples per second per backbone.

    python benchmarks/detector_bench.py --data data/kitchen-test [--images 3]
        [--out benchmarks/results/detector.json]

Target: shared features at least 20x faster than per-crop classification on the same
proposals (at no worse F1: that comparison needs trained models, see `dfsu evaluate`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from dfsu.detector import classify, image_tensor
from dfsu.models import BACKBONES, build_model
from dfsu.proposals import ProposalParams, selective_search


def _time(fn, repeat: int = 1) -> float:
    start = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - start) / repeat


def proposals_and_classification(images: list[np.ndarray], backbones: list[str]) -> dict:
    out: dict = {}
    for size in ((640, 480), (320, 240)):
        key = f"{size[0]}x{size[1]}"
        resized = [np.asarray(Image.fromarray(im).resize(size)) for im in images]
        entry: dict = {"proposals": {}, "classification": {}}
        boxes = None
        for mode in ("quality", "fast"):
            params = ProposalParams(mode=mode, max_proposals=0)
            times, counts = [], []
            for im in resized:
                t = time.perf_counter()
                b = selective_search(im, params)
                times.append(time.perf_counter() - t)
                counts.append(len(b))
                if mode == "quality" and boxes is None:
                    boxes = torch.from_numpy(b[:2000])
            entry["proposals"][mode] = {
                "seconds": float(np.mean(times)),
                "count": float(np.mean(counts)),
            }
        image = image_tensor(resized[0])
        for name in backbones:
            model = build_model(name, pretrained=False).eval()
            crop = _time(lambda m=model, i=image, b=boxes: classify(m, "crop", i, b, 256))
            shared = _time(lambda m=model, i=image, b=boxes: classify(m, "shared", i, b), 3)
            entry["classification"][name] = {
                "proposals": len(boxes),
                "crop_seconds": crop,
                "shared_seconds": shared,
                "shared_speedup": crop / shared,
            }
            print(
                f"{key} {name}: {len(boxes)} proposals, per-crop {crop:.2f} s, shared "
                f"{shared:.3f} s, {crop / shared:.0f}x"
            )
        out[key] = entry
    return out


def training_rates(backbones: list[str], batch: int = 16) -> dict:
    rates = {}
    for name in backbones:
        model = build_model(name, pretrained=False).train()
        opt = torch.optim.SGD(model.parameters(), lr=1e-3, momentum=0.9)
        x = torch.rand(batch, 3, model.crop_size, model.crop_size)
        y = torch.randint(0, 12, (batch,))

        def step(m=model, o=opt, x=x, y=y) -> None:
            loss = torch.nn.functional.cross_entropy(m(x), y)
            o.zero_grad()
            loss.backward()
            o.step()

        step()
        seconds = _time(step, repeat=3)
        rates[name] = {"crop_size": model.crop_size, "samples_per_s": batch / seconds}
        print(f"train {name} ({model.crop_size} px): {batch / seconds:.0f} samples/s")
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--images", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/detector.json"))
    args = parser.parse_args()
    files = sorted((args.data / "images").glob("*.png"))[: args.images]
    images = [np.asarray(Image.open(f).convert("RGB")) for f in files]
    backbones = [b for b in BACKBONES if b != "vgg_s"] + ["vgg_s"]
    results = {
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "torch_threads": torch.get_num_threads(),
        },
        "images": len(images),
        "per_image": proposals_and_classification(images, ["small", "efficientnet_lite0", "vgg_f"]),
        "training": training_rates(backbones),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
