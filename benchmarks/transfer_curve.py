"""The label curve: what renders are worth in real labelled photos.

For N real training photos (a seeded subset of those that show handles, each smaller set
inside the larger), three ways of training the learned detector at one budget of
optimiser steps:

- scratch: the ImageNet trunk on the N photos alone;
- finetune: the renders-trained checkpoint fine-tuned on the N photos;
- cotrain: the renders-trained checkpoint trained on renders and the N photos, drawn
  `--render-weight` : 1, at a peak rate of `--cotrain-lr` (defaults 1:1 and 3e-4, which
  keep the renders' F1 best: docs/real-photos.md).

Each is scored on the development photos (handle AP@0.5, recall and precision at its
operating threshold, boxes as drawn and grown x1.35 as evaluation documents for renders'
pixel-tight boxes) and on kitchen-test renders (F1: what the photos cost in simulation).
N = 0 is the renders-trained checkpoint itself (the start of finetune and cotrain, scored
once as "renders"); scratch has no N = 0 point. Every run and evaluation resumes; the JSON
is rewritten after each point.

    python benchmarks/transfer_curve.py --renders out/reproduce-quick/data/kitchen-train \\
        --checkpoint out/reproduce-quick/runs/rcnn/model.safetensors \\
        --photos PHOTOS/doordetect-train --dev PHOTOS/doordetect-dev \\
        --kitchen-test out/reproduce-quick/data/kitchen-test --work out/transfer \\
        [--sizes 0,50,150,398] [--seeds 0] [--seeds-at 50=0,1,2] [--steps 150] \\
        [--ways scratch,finetune,cotrain] [--render-weight 1] [--cotrain-lr 3e-4] \\
        [--out benchmarks/results/transfer_curve.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dfsu.core.data import DetectionData, load_detection_data
from dfsu.core.photos import CategoryMap, dataset_categories, evaluate_photos, load_training_set
from dfsu.learned.rcnn import RCNN_PRESETS, RcnnTrainConfig, TrainingSet, fine_tune, train_rcnn
from dfsu.reproduce import evaluate_checkpoint
from kitchen_sim.dataset import write_json

WAYS = ("scratch", "finetune", "cotrain")
CATEGORY_MAP = ["handle=to open"]
BOX_SCALES = (1.0, 1.35)
EPOCHS = 6  # one-cycle schedule over the budget, split in epochs only to resume


def handle_subset(photos: DetectionData, seed: int, n: int) -> DetectionData:
    """The first `n` of a seeded order of the photos that show a handle (so each smaller
    set of a seed lies inside the larger)."""
    with_handles = np.array([i for i in range(len(photos)) if len(photos.gt_labels[i])])
    return photos.subset(np.random.default_rng(seed).permutation(with_handles)[:n])


def run_config(
    way: str, checkpoint: Path, steps: int, seed: int, cotrain_lr: float
) -> RcnnTrainConfig:
    base: RcnnTrainConfig = RCNN_PRESETS["finetune"]
    config = dataclasses.replace(
        base, epochs=EPOCHS, epoch_images=steps * base.batch_size // EPOCHS, seed=seed
    )
    if way == "cotrain":
        config = dataclasses.replace(config, lr=cotrain_lr)
    return config if way == "scratch" else fine_tune(config, checkpoint)


def score(checkpoint: Path, args: argparse.Namespace, folder: Path) -> dict[str, Any]:
    """Handle AP@0.5, recall and precision on the development photos at each box scale, and
    kitchen-test F1."""
    row: dict[str, Any] = {}
    names = dataset_categories(args.dev)
    for scale in BOX_SCALES:
        cmap = CategoryMap.parse(CATEGORY_MAP, names, scale)
        metrics = evaluate_photos(checkpoint, args.dev, cmap, folder / f"dev-x{scale}")
        handle = metrics["operating_point"]["per_category"]["handle"]
        row[f"dev_x{scale}"] = {
            k: handle[k] for k in ("ap50", "recall", "precision", "f1", "labels", "detections")
        }
    kitchen = evaluate_checkpoint(checkpoint, args.kitchen_test, folder / "kitchen-test")
    row["kitchen_test_f1"] = kitchen["operating_point"]["f1"]
    row["kitchen_test_ap50"] = kitchen["coco"]["ap50"]
    return row


def train_seconds(run: Path) -> float:
    log = run / "log.csv"
    if not log.is_file():
        return 0.0
    lines = log.read_text().splitlines()
    column = lines[0].split(",").index("seconds")
    return sum(float(line.split(",")[column]) for line in lines[1:])


def plan(args: argparse.Namespace) -> list[tuple[str, int, int]]:
    """(way, N, seed) of every point, the first seed's curve first."""
    points = [("renders", 0, 0)] if 0 in args.sizes else []
    ways = args.ways
    points += [(way, n, seed) for seed in args.seeds for n in args.sizes if n for way in ways]
    for n, seeds in args.seeds_at.items():
        points += [(way, n, s) for s in seeds for way in ways if s not in args.seeds]
    return points


def figure(rows: list[dict[str, Any]], path: Path, scale: float) -> None:
    """Handle AP@0.5 on the development photos against N (left) and kitchen-test F1 (right),
    one line per way, the seeds' spread as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {
        "scratch": "ImageNet trunk, photos only",
        "finetune": "renders, then photos",
        "cotrain": "renders + photos (co-trained)",
    }
    fig, (ax_real, ax_sim) = plt.subplots(1, 2, figsize=(10, 4))
    for way, colour in zip(WAYS, ("tab:grey", "tab:blue", "tab:green"), strict=True):
        starts = ("renders",) if way != "scratch" else ()
        points = [r for r in rows if r["way"] in (way, *starts)]
        ns = sorted({r["n"] for r in points})
        for ax, value in (
            (ax_real, lambda r: r[f"dev_x{scale}"]["ap50"]),
            (ax_sim, lambda r: r["kitchen_test_f1"]),
        ):
            per_n = [[value(r) for r in points if r["n"] == n] for n in ns]
            ax.errorbar(
                ns, [np.mean(v) for v in per_n], yerr=[np.std(v) for v in per_n],
                marker="o", capsize=3, color=colour, label=labels[way],
            )  # fmt: skip
    ax_real.set_ylabel(f"handle AP@0.5, development photos (x{scale} boxes)")
    ax_sim.set_ylabel("F1, kitchen-test renders")
    for ax in (ax_real, ax_sim):
        ax.set_xlabel("real training photos with handles (N)")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    ax_real.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def table(rows: list[dict[str, Any]]) -> str:
    """The points as a markdown table: dev AP@0.5 (recall, precision) at both box scales and
    kitchen-test F1, mean and spread over seeds."""
    out = [
        "| way | N | seeds | dev AP@0.5 | recall | precision | AP@0.5 x1.35 | kitchen-test F1 | "
        "train min |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for way in ("renders", *WAYS):
        for n in sorted({r["n"] for r in rows if r["way"] == way}):
            group = [r for r in rows if r["way"] == way and r["n"] == n]

            def cell(values: list[float], digits: int = 3) -> str:
                mean = f"{np.mean(values):.{digits}f}"
                return mean if len(values) == 1 else f"{mean} ± {np.std(values):.{digits}f}"

            out.append(
                f"| {way} | {n} | {len(group)} | {cell([r['dev_x1.0']['ap50'] for r in group])} | "
                f"{cell([r['dev_x1.0']['recall'] for r in group])} | "
                f"{cell([r['dev_x1.0']['precision'] for r in group])} | "
                f"{cell([r['dev_x1.35']['ap50'] for r in group])} | "
                f"{cell([r['kitchen_test_f1'] for r in group])} | "
                f"{cell([r['train_seconds'] / 60 for r in group], 1)} |"
            )
    return "\n".join(out) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--renders", type=Path, required=True)
    parser.add_argument("--checkpoint", type=Path, required=True, help="renders-trained")
    parser.add_argument("--photos", type=Path, required=True, help="a COCO set with handles")
    parser.add_argument("--dev", type=Path, required=True, help="photos to measure on")
    parser.add_argument("--kitchen-test", type=Path, required=True)
    parser.add_argument("--work", type=Path, required=True, help="runs and reports")
    parser.add_argument("--sizes", default="0,50,150,398")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--seeds-at", default="", help="N=SEED,SEED,... (more seeds at one N)")
    parser.add_argument("--steps", type=int, default=150, help="optimiser steps per run")
    parser.add_argument("--ways", default=",".join(WAYS), help="which ways to train")
    parser.add_argument(
        "--render-weight", type=float, default=1.0, help="renders' share per photo, co-training"
    )
    parser.add_argument("--cotrain-lr", type=float, default=3e-4, help="co-training's peak rate")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/transfer_curve.json"))
    args = parser.parse_args()
    args.sizes = [int(n) for n in args.sizes.split(",")]
    args.seeds = [int(s) for s in args.seeds.split(",")]
    ways = set(args.ways.split(","))
    if ways - set(WAYS):
        parser.error(f"--ways: unknown {sorted(ways - set(WAYS))}; choose from {', '.join(WAYS)}")
    args.ways = [w for w in WAYS if w in ways]
    n_at, _, seeds_at = args.seeds_at.partition("=")
    args.seeds_at = {int(n_at): [int(s) for s in seeds_at.split(",")]} if n_at else {}

    torch.set_num_threads(os.cpu_count() or 1)
    photos, _ = load_training_set(args.photos, CATEGORY_MAP)
    renders = load_detection_data(args.renders)
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    for way, n, seed in plan(args):
        name = f"{way}-n{n}-s{seed}"
        folder = args.work / name
        if n == 0:
            checkpoint, seconds = args.checkpoint, 0.0
        else:
            subset = handle_subset(photos, seed, n)
            sets = [TrainingSet(subset, 1.0, f"{args.photos.name}[{n}]")]
            if way == "cotrain":
                sets.insert(0, TrainingSet(renders, args.render_weight, args.renders.name))
            config = run_config(way, args.checkpoint, args.steps, seed, args.cotrain_lr)
            print(f"[{time.strftime('%H:%M:%S')}] train {name}", flush=True)
            checkpoint = train_rcnn(sets, folder / "run", config)
            seconds = train_seconds(folder / "run")
        print(f"[{time.strftime('%H:%M:%S')}] score {name}", flush=True)
        rows.append({"way": way, "n": n, "seed": seed, "train_seconds": seconds}
                    | score(checkpoint, args, folder))  # fmt: skip
        write_json(
            args.out,
            {
                "benchmark": "transfer_curve",
                "machine": {"cpu": platform.processor() or platform.machine(),
                            "cores": os.cpu_count(), "torch_threads": torch.get_num_threads()},
                "steps_per_run": args.steps,
                "render_weight": args.render_weight,
                "cotrain_lr": args.cotrain_lr,
                "batch_size": RCNN_PRESETS["finetune"].batch_size,
                "scale": dataclasses.asdict(RCNN_PRESETS["finetune"].params),
                "category_map": CATEGORY_MAP,
                "photo_negatives": "none: every training photo shows a handle",
                "wall_seconds": time.perf_counter() - start,
                "points": rows,
            },
        )  # fmt: skip
        for scale in BOX_SCALES:
            figure(rows, args.out.with_name(f"{args.out.stem}_x{scale}.png"), scale)
        args.out.with_suffix(".md").write_text(table(rows))
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
