"""`dfsu reproduce`: the paper's experiment in one resumable command.

Generate `kitchen-train`, `kitchen-test` and `indoor-test`; train rounds one to three of
hard-negative mining for each configured backbone, the same pipeline on an ImageNet-pretrained
backbone with shared features, and the learned detector; evaluate every model on both test
sets (and, given one, on a COCO dataset of real photos); write the analogue of the paper's
table "Precision and Recall for Different Networks" (markdown and CSV, the paper's own
figures beside it) with the ROC, confusion-matrix, training-curve and sample-detection
figures. Every step writes its result atomically and a second run reuses what is finished.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dfsu.core.photos import CategoryMap, evaluate_photos
from dfsu.core.progress import Progress
from dfsu.learned.rcnn import RCNN_PRESETS, RcnnTrainConfig
from dfsu.paper.train import PRESETS as TRAIN_PRESETS
from dfsu.paper.train import TrainConfig
from kitchen_sim.dataset import write_bytes, write_json
from kitchen_sim.generate import GenerateConfig, add_depth, generate
from kitchen_sim.render import DATASET_RENDER, RenderSettings

# The paper's Table (precision, recall, F1) on SUN kitchens and NYU rooms.
PAPER_TABLE = {
    ("VGG-S", 1): ((0.0526, 0.2392, 0.0862), (0.0169, 0.5025, 0.0327)),
    ("VGG-S", 2): ((0.1618, 0.1505, 0.1559), (0.0848, 0.1558, 0.1098)),
    ("VGG-S", 3): ((0.3152, 0.1158, 0.1694), (0.2382, 0.1553, 0.1880)),
    ("VGG-F", 1): ((0.0478, 0.2508, 0.0803), (0.0129, 0.4975, 0.0251)),
    ("VGG-F", 2): ((0.1989, 0.0908, 0.1247), (0.1334, 0.1559, 0.1438)),
    ("VGG-F", 3): ((0.2974, 0.1154, 0.1663), (0.1341, 0.1005, 0.1149)),
}
TEST_SPLITS = ("kitchen-test", "indoor-test")


@dataclass(frozen=True)
class ReproducePreset:
    """Sizes of one reproduction."""

    name: str
    images: dict[str, int]
    width: int
    height: int
    render: RenderSettings
    backbones: tuple[str, ...]
    train: TrainConfig
    shared: TrainConfig | None = None  # a pretrained backbone over the same proposals
    rcnn: RcnnTrainConfig | None = None  # the learned detector beside the paper's
    workers: int = 2
    # views of each kitchen in kitchen-train (`kitchen-sim generate --views-per-scene`): the
    # same number of images from fewer kitchens; 1 in both presets (docs/datasets.md)
    views_per_scene: int = 1

    def generate_config(self, split: str) -> GenerateConfig:
        """How the reproduction generates `split` (views of each kitchen: kitchen-train's)."""
        return GenerateConfig(
            split,
            num_images=self.images[split],
            width=self.width,
            height=self.height,
            render=self.render,
            views_per_scene=self.views_per_scene if split == "kitchen-train" else 1,
        )


def _pretrained_shared(train: TrainConfig) -> TrainConfig:
    """The paper's pipeline (selective search, a region classifier) on ImageNet-pretrained
    EfficientNet-Lite0 with shared RoI features: one round of 4 epochs (it levels off after
    3 on the quick preset) at a fifth of the small network's learning rates (at theirs SGD
    diverges within a dozen images: stride-16 features reach 30 over the head's 5,488
    inputs)."""
    return dataclasses.replace(
        train,
        backbone="efficientnet_lite0",
        mode="shared",
        crop_size=None,
        rounds=1,
        epochs=4,
        milestones=(2, 3),
        lr_body=train.lr_body / 5,
        lr_last=train.lr_last / 5,
    )


PRESETS = {
    "quick": ReproducePreset(
        "quick",
        {"kitchen-train": 150, "kitchen-test": 40, "indoor-test": 40},
        320,
        240,
        DATASET_RENDER,
        ("small",),
        TRAIN_PRESETS["quick"],
        _pretrained_shared(TRAIN_PRESETS["quick"]),
        RCNN_PRESETS["quick"],
    ),
    "paper": ReproducePreset(
        "paper",
        {"kitchen-train": 540, "kitchen-test": 60, "indoor-test": 100},
        640,
        480,
        DATASET_RENDER,
        ("vgg_s", "vgg_f"),
        TRAIN_PRESETS["paper"],
        _pretrained_shared(TRAIN_PRESETS["paper"]),
        RCNN_PRESETS["paper"],
    ),
}


def _say(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", flush=True)


def generate_splits(out: Path, preset: ReproducePreset, progress: bool = True) -> dict[str, Path]:
    folders = {}
    for split, n in preset.images.items():
        folder = out / "data" / split
        config = preset.generate_config(split)
        _say(
            f"generate {split}: {n} images of {config.scenes} scenes at "
            f"{preset.width}x{preset.height}"
        )
        generate(folder, config, workers=preset.workers, resume=folder.exists(), progress=progress)
        add_depth(folder, workers=preset.workers, progress=progress)  # what the head measures
        folders[split] = folder
    return folders


class SplitProposals:
    """Selective search over each test split once for every evaluation of a reproduction,
    into one cache, timed when computed: an evaluation's seconds per image are then that
    split's proposal time plus its own classification time (both measured, neither from
    a cache that an earlier run left)."""

    def __init__(self, cache: Path) -> None:
        self.cache = cache
        self._seconds: dict[tuple[str, str], float] = {}

    def seconds_per_image(self, folder: Path, data: Any, params: Any) -> float:
        """Seconds per image of `params`' selective search over `data` (the images of
        dataset `folder`), computed on the first call for that folder and those settings."""
        from dfsu.core.proposals import cached_proposals

        key = (str(Path(folder).resolve()), json.dumps(dataclasses.asdict(params)))
        if key not in self._seconds:
            start = time.perf_counter()
            for i in range(len(data)):
                cached_proposals(data.rgb(i), params, self.cache)
            self._seconds[key] = (time.perf_counter() - start) / max(len(data), 1)
        return self._seconds[key]


def evaluate_checkpoint(
    checkpoint: Path,
    data_dir: Path,
    out: Path,
    progress: Progress | None = None,
    proposals: SplitProposals | None = None,
    extra_proposals: int = 0,
    runtime: str = "torch",
) -> dict[str, Any]:
    """Run a checkpoint over a dataset and write its report to `out` (reused if there, made
    with as many extra proposals and the same runtime). Without `proposals`, selective
    search runs inside the timed detection, from an empty cache. `extra_proposals` and
    `runtime` as in `dfsu.core.detector.Detector.from_checkpoint`."""
    from dfsu.core.data import load_detection_data
    from dfsu.core.detector import curve_detector
    from dfsu.core.evaluate import detect_dataset, evaluate_results, write_report

    metrics_path = out / "metrics.json"
    if metrics_path.is_file():
        metrics = json.loads(metrics_path.read_text())
        if (metrics.get("extra_proposals", 0), metrics.get("runtime", "torch")) == (
            extra_proposals,
            runtime,
        ):
            return metrics
    data = load_detection_data(data_dir)
    with tempfile.TemporaryDirectory() as empty:
        cache = proposals.cache if proposals else Path(empty)
        detector, meta = curve_detector(checkpoint, cache, extra_proposals, runtime)
        seconds = 0.0
        if proposals is not None and meta.mode != "rcnn":
            seconds = proposals.seconds_per_image(data_dir, data, detector.proposals)
        start = time.perf_counter()
        results = detect_dataset(detector, data, progress)
        seconds += (time.perf_counter() - start) / max(len(data), 1)
    threshold = meta.detector.score_threshold
    h, w = data.images[0].shape[1:]
    metrics = {
        **evaluate_results(results, threshold, w, h),
        "extra_proposals": extra_proposals,
        "runtime": runtime,
        "seconds_per_image": seconds,
    }
    title = f"{meta.backbone} {meta.mode} round {meta.round} on {data_dir.name}"
    write_report(out, title, metrics, data, results, threshold)
    return metrics


def _label(backbone: str) -> str:
    return {
        "vgg_s": "VGG-S",
        "vgg_f": "VGG-F",
        "efficientnet_lite0": "EfficientNet-Lite0",
        "efficientnet_lite0-shared": "Lite0 (ImageNet) over selective search, shared features",
        "small": "Small CNN",
        "rcnn": "Learned proposals (Faster R-CNN, Lite0 FPN)",
    }.get(backbone, backbone)


def write_table(out: Path, rows: list[dict[str, Any]]) -> str:
    """The paper's table, ours first, the paper's figures beside; markdown and CSV."""
    header = (
        "| network | P kitchen (SUN) | R kitchen | F1 kitchen | P indoor (NYU) | "
        "R indoor | F1 indoor |"
    )
    ours = header + " AP@0.5 kitchen | AP@0.5 indoor | s / image |"
    photos = rows[0].get("photos", {}).get("name") if rows else None
    if photos:
        ours += f" R {photos} | AP@0.5 {photos} |"
    lines = ["## This reproduction", "", ours, "|---" * (10 + 2 * bool(photos)) + "|"]
    for r in rows:
        k, n = r["kitchen-test"], r["indoor-test"]
        lines.append(
            f"| {r['network']} | {k['precision']:.2%} | {k['recall']:.2%} | "
            f"{k['f1']:.4f} | {n['precision']:.2%} | {n['recall']:.2%} | "
            f"{n['f1']:.4f} | {r['kitchen-test_coco']['ap50']:.3f} | "
            f"{r['indoor-test_coco']['ap50']:.3f} | "
            f"{r['kitchen-test_seconds_per_image']:.2f} |"
            + (f" {r['photos']['recall']:.2%} | {r['photos_coco']['ap50']:.3f} |" if photos else "")
        )
    lines += [
        "",
        "AP@0.5 by pycocotools; seconds per image: the whole detection (proposals included) "
        "on kitchen-test, on this machine.",
    ]
    lines += _motion_table(rows)
    if photos:
        lines.append(
            f"On {photos}: recall at the operating threshold and AP@0.5 (mean over the mapped "
            "classes), each model's report in `eval/<model>/round<N>/photos/`."
        )
    lines += [
        "",
        "## The paper (real SUN and NYU photos)",
        "",
        header,
        "|---|---|---|---|---|---|---|",
    ]
    for (net, rnd), (sun, nyu) in PAPER_TABLE.items():
        lines.append(
            f"| {net} {['One', 'Two', 'Three'][rnd - 1]} round{'s' * (rnd > 1)} | "
            f"{sun[0]:.2%} | {sun[1]:.2%} | {sun[2]:.4f} | {nyu[0]:.2%} | "
            f"{nyu[1]:.2%} | {nyu[2]:.4f} |"
        )
    text = "\n".join(lines) + "\n"
    write_bytes(out / "table.md", text.encode())
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(
        [
            "source",
            "network",
            "round",
            "precision_kitchen",
            "recall_kitchen",
            "f1_kitchen",
            "precision_indoor",
            "recall_indoor",
            "f1_indoor",
            "ap50_kitchen",
            "ap50_indoor",
            "seconds_per_image",
        ]
    )
    for r in rows:
        k, n = r["kitchen-test"], r["indoor-test"]
        writer.writerow(
            [
                "ours",
                r["backbone"],
                r["round"],
                k["precision"],
                k["recall"],
                k["f1"],
                n["precision"],
                n["recall"],
                n["f1"],
                r["kitchen-test_coco"]["ap50"],
                r["indoor-test_coco"]["ap50"],
                r["kitchen-test_seconds_per_image"],
            ]
        )
    for (net, rnd), (sun, nyu) in PAPER_TABLE.items():
        writer.writerow(["paper", net, rnd, *sun, *nyu, "", "", ""])
    write_bytes(out / "table.csv", buf.getvalue().encode())
    return text


def _motion_table(rows: list[dict[str, Any]]) -> list[str]:
    """The rows that predict motion, scored as OPD scores it (`motion_ap`), per test split;
    nothing where none does."""
    from dfsu.core.evaluate import MOTION_LEVELS

    moving = [r for r in rows if (r.get("kitchen-test_motion") or {}).get("predicted")]
    if not moving:
        return []
    names = ("PDet", "+M", "+MA", "+MAO", "+MAOD")
    header = " | ".join(f"{n} {s}" for s in ("kitchen", "indoor") for n in names)
    lines = ["", "How the parts move (AP@0.5 over the parts that move, OPD's levels):", ""]
    lines += [f"| network | {header} |", "|---" * 11 + "|"]
    for r in moving:
        cells = [
            f"{m[level]:.3f}" if (m := r.get(f"{split}_motion")) else ""
            for split in ("kitchen-test", "indoor-test")
            for level in MOTION_LEVELS
        ]
        lines.append(f"| {r['network']} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "+M: the motion type right too; +MA: and the axis within 10 degrees (sign ignored); "
        "+MAO: and a rotation's origin within 0.25 of the part's diagonal from the axis "
        "line; +MAOD: and the axis's sign, the way it opens.",
    ]
    return lines


def reproduce(
    out: Path,
    preset: ReproducePreset,
    progress: bool = True,
    photos: tuple[Path, CategoryMap] | None = None,
) -> str:
    """The whole experiment; returns the table as markdown. With `photos` (a COCO dataset
    of other categories and its map), every model is also evaluated on it."""
    from dfsu.core.data import load_detection_data
    from dfsu.core.figures import pr_and_roc
    from dfsu.core.progress import progress_bar
    from dfsu.core.runs import claim_run
    from dfsu.learned.rcnn import claim_rcnn_run, train_rcnn
    from dfsu.paper.mining import train_rounds
    from dfsu.paper.train import plot_training_curves

    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    region_runs = [(b, dataclasses.replace(preset.train, backbone=b)) for b in preset.backbones]
    if preset.shared is not None:
        region_runs.append((f"{preset.shared.backbone}-shared", preset.shared))
    # a run folder left by another configuration stops the reproduction now, not after
    # the steps before it (RunMismatch)
    for name, config in region_runs:
        claim_run(out / "runs" / name, config.to_dict())
    if preset.rcnn is not None:
        claim_rcnn_run(out / "runs" / "rcnn", preset.rcnn)
    write_json(out / "preset.json", dataclasses.asdict(preset))
    folders = generate_splits(out, preset, progress)
    bar = progress_bar() if progress else None
    rows: list[dict[str, Any]] = []
    curves: dict[str, dict[str, Any]] = {s: {} for s in TEST_SPLITS}
    data = load_detection_data(folders["kitchen-train"])  # once for every backbone
    # name, round, label, checkpoint, what else the row records
    trained: list[tuple[str, int, str, Path, dict[str, Any]]] = []
    for name, config in region_runs:
        run = out / "runs" / name
        _say(f"train {name}: {config.rounds} rounds of {config.epochs} epochs")
        results = train_rounds(data, run, config, bar)
        plot_training_curves(run, config.rounds, run / "training_curves.png")
        trained += [
            (
                name,
                r.round,
                f"{_label(name)} round {r.round}",
                r.checkpoint,
                {"training_set_size": r.training_set_size},
            )
            for r in results
        ]
    if preset.rcnn is not None:
        _say(f"train the learned detector: {preset.rcnn.epochs} epochs")
        checkpoint = train_rcnn(data, out / "runs" / "rcnn", preset.rcnn, bar)
        trained.append(("rcnn", 1, _label("rcnn"), checkpoint, {}))
    with tempfile.TemporaryDirectory() as cache:
        proposals = SplitProposals(Path(cache))
        for name, rnd, label, checkpoint, extra in trained:
            row: dict[str, Any] = {"backbone": name, "round": rnd, "network": label, **extra}
            for split in TEST_SPLITS:
                _say(f"evaluate {label} on {split}")
                folder = out / "eval" / name / f"round{rnd}" / split
                metrics = evaluate_checkpoint(checkpoint, folders[split], folder, bar, proposals)
                row[split] = metrics["operating_point"]
                row[f"{split}_best_f1"] = metrics["best_f1"]
                row[f"{split}_coco"] = metrics["coco"]
                row[f"{split}_seconds_per_image"] = metrics["seconds_per_image"]
                row[f"{split}_motion"] = metrics.get("motion")
                curves[split][label] = metrics["curves"]
            if photos is not None:
                _say(f"evaluate {label} on {photos[0].name}")
                folder = out / "eval" / name / f"round{rnd}" / "photos"
                metrics = evaluate_photos(checkpoint, photos[0], photos[1], folder, bar)
                row["photos"] = {"name": photos[0].name, **metrics["operating_point"]}
                row["photos_coco"] = metrics["coco"]
            rows.append(row)
    for split in TEST_SPLITS:
        pr_and_roc(curves[split], out / f"roc_{split}.png", f"{split}: every model and round")
    text = write_table(out, rows)
    write_json(out / "results.json", rows)
    best = max(rows, key=lambda r: r["kitchen-test"]["f1"])
    minutes = (time.perf_counter() - start) / 60
    summary = _summary(preset, best, minutes) + _raw_outputs(rows)
    write_bytes(out / "report.md", (summary + "\n" + text).encode())
    _say(f"done in {minutes:.1f} min: {out / 'report.md'}")
    return text


def _summary(preset: ReproducePreset, best: dict, minutes: float) -> str:
    b, r = best["backbone"], best["round"]
    lines = [
        f"# DFSU reproduction ({preset.name} preset)",
        "",
        f"{preset.images} images at {preset.width}x{preset.height} (kitchen-train: "
        f"{preset.generate_config('kitchen-train').scenes} kitchens); backbones "
        f"{', '.join(preset.backbones)}; {preset.train.rounds} rounds; {minutes:.1f} minutes.",
        "",
        f"Best on kitchen-test: {best['network']} (F1 {best['kitchen-test']['f1']:.3f}; "
        f"indoor-test F1 {best['indoor-test']['f1']:.3f}).",
        "",
        "![ROC kitchen](roc_kitchen-test.png)",
        "",
        "![ROC indoor](roc_indoor-test.png)",
        "",
        f"![confusion](eval/{b}/round{r}/kitchen-test/confusion.png)",
        "",
        f"![training curves](runs/{b}/training_curves.png)",
        "",
        f"![samples](eval/{b}/round{r}/kitchen-test/samples.png)",
        "",
        "Per-model reports: `eval/<backbone>/round<N>/<split>/report.md`.",
        "",
    ]
    return "\n".join(lines)


def _raw_outputs(rows: list[dict[str, Any]]) -> str:
    """Links to every evaluated round's raw detections (COCO results) and metrics."""
    lines = ["", "## Raw detections (COCO results) and metrics", ""]
    lines += [
        "| network | " + " | ".join(TEST_SPLITS) + " |",
        "|---" * (len(TEST_SPLITS) + 1) + "|",
    ]
    for r in rows:
        folder = f"eval/{r['backbone']}/round{r['round']}"
        cells = [
            f"[detections]({folder}/{s}/detections.json), [metrics]({folder}/{s}/metrics.json)"
            for s in TEST_SPLITS
        ]
        lines.append(f"| {r['network']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\n"
