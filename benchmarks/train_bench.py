"""Training benchmark: the quick preset's small CNN (`dfsu reproduce`'s paper pipeline), one
epoch of its round-one samples with every crop cut once for the round
(`dfsu.paper.train.CROP_CACHE_BYTES`, the default) against crops cut again in every batch
(the earlier way), in turn, the cutting included; samples per second, the ratio, and
whether both trained the same weights bit for bit.

    python benchmarks/train_bench.py [--data DIR] [--repeats 3] \\
        [--out benchmarks/results/train.json]

Without `--data`, 150 kitchen-train images at 320x240 are generated first (as `make demo`
does).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import torch

import dfsu.paper.train as paper_train
from dfsu.core.data import load_detection_data
from dfsu.core.proposals import cached_proposals
from dfsu.paper.models import build_model
from dfsu.paper.samples import initial_samples
from kitchen_sim.generate import GenerateConfig, generate
from kitchen_sim.render import DATASET_RENDER


def one_epoch(data, samples, config, folder: Path, cache_bytes: int) -> tuple[float, dict]:
    """Seconds of one epoch of `samples` from the preset's initial weights, and the weights."""
    paper_train.CROP_CACHE_BYTES = cache_bytes
    with torch.random.fork_rng():
        torch.manual_seed(config.seed)
        model = build_model(config.backbone, config.crop_size, config.pretrained)
    start = time.perf_counter()
    paper_train.train_round(model, data, samples, config, folder, 1)
    return time.perf_counter() - start, model.state_dict()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", type=Path, help="a kitchen-train dataset folder")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/train.json"))
    args = parser.parse_args()
    config = dataclasses.replace(paper_train.PRESETS["quick"], epochs=1, milestones=())
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.data
        if folder is None:
            folder = Path(tmp) / "kitchen-train"
            gen = GenerateConfig(
                "kitchen-train", num_images=150, width=320, height=240, render=DATASET_RENDER
            )
            generate(folder, gen, workers=2, progress=False)
        data = load_detection_data(folder)
        proposals = [cached_proposals(data.rgb(i), config.proposals) for i in range(len(data))]
        samples = initial_samples(
            data, config.seed, config.backgrounds_per_image, proposals, config.proposals_per_label
        )
        train, _ = samples.split(config.val_fraction, config.seed + 1)
        kept = paper_train.CROP_CACHE_BYTES
        seconds: dict[str, list[float]] = {"cut_once": [], "cut_per_batch": []}
        weights = {}
        for r in range(args.repeats):
            for name, limit in (("cut_per_batch", 0), ("cut_once", kept)):
                s, weights[name] = one_epoch(data, samples, config, Path(tmp) / f"{name}{r}", limit)
                seconds[name].append(s)
        paper_train.CROP_CACHE_BYTES = kept
    best = {k: min(v) for k, v in seconds.items()}
    same = all(torch.equal(weights["cut_once"][k], v) for k, v in weights["cut_per_batch"].items())
    results = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "images": len(data),
        "samples_per_epoch": len(train),
        "seconds_per_epoch": seconds,
        "samples_per_s": {k: len(train) / v for k, v in best.items()},
        "speedup_cut_once": best["cut_per_batch"] / best["cut_once"],
        "same_weights": same,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
