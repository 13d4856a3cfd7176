"""`dfsu`: the functional-area detector's command line.

    dfsu train --data DIR --out RUN [--backbone B] [--mode crop|shared] [--rounds 3]
               [--preset quick|paper] [--epochs N]
    dfsu train --arch rcnn --data DIR[:WEIGHT] [--data DIR[:WEIGHT] ...] --out RUN
               [--category-map NAME=CATEGORY] [--init CKPT] [--preset quick|paper]
               [--epochs N] [--lr LR] [--backbone-lr F]
    torchrun --nproc-per-node N -m dfsu.cli train --arch rcnn ...   (N processes)
    dfsu export --checkpoint CKPT [--format onnx] [--out GRAPH.onnx]
    dfsu detect --checkpoint CKPT IMAGE... --out DIR [--extra-proposals N] [--runtime onnx]
    dfsu evaluate (--checkpoint CKPT | --detections RESULTS.json) --data DIR --out REPORT
    dfsu evaluate --checkpoint CKPT --data PHOTOS --category-map NAME=CATEGORY --out REPORT
                  [--box-scale S] [--extra-proposals N]   (evaluate: [--runtime torch|onnx])
    dfsu reproduce --out DIR [--preset quick|paper] [--photos DIR --category-map NAME=CAT]
    dfsu reach-eval --checkpoint CKPT [--task reach|act] [--policy detector|find] [--episodes N]
                    [--target NAME] [--video GIF] [--runtime auto|torch|onnx]
    dfsu proposals-recall --data DIR [--mode quality|fast] [--num-images N]
    dfsu benchmark detect (--checkpoint CKPT | --detections DIR) [--data DIR] [--name NAME]
                          [--out RESULT.json] [--photos DIR --category-map NAME=CATEGORY]
    dfsu benchmark act --checkpoint CKPT [--policy MODULE:FACTORY] [--task NAME ...]
                       [--workers K]   (the acting track, the checkpoint's detections fed)
    dfsu categories

Bad input ends with a one-line message on stderr and exit status 2; no traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from kitchen_sim.cli import (
    CliError,
    Parser,
    add_act_arguments,
    add_policy_arg_argument,
    add_reach_arguments,
    benchmark_act,
    non_negative_int,
    parse_policy_args,
    positive_int,
    probability,
    reach_eval,
    run_commands,
)

REACH_THRESHOLD = 0.1  # reach-eval's score threshold: the policy takes the best reachable one
SEEING_POLICY = "kitchen_sim.benchmark:detection_policy"  # dfsu benchmark act's default

# `dfsu train` options of the learned detector alone (RcnnTrainConfig fields, each >= 0)
RCNN_OPTIONS = ("lr", "backbone_lr", "repeat_threshold", "threshold_tolerance", "epoch_images")
CATEGORY_MAP_HELP = (
    "what the categories of a COCO dataset of other names (real photos) are in the "
    "ontology: NAME=CATEGORY, several categories (comma-separated) or a node of the "
    "hierarchy ('handle=to open'); repeatable, or a JSON file {NAME: CATEGORY}"
)
BOX_SCALE_HELP = (
    "with --category-map: grow each detection's box about its centre by this factor before "
    "matching, for datasets whose annotators draw looser boxes than the simulator's "
    "pixel-tight ones (default 1)"
)
EXTRA_PROPOSALS_HELP = (
    "a learned detector's checkpoint (--arch rcnn) also classifies this many fast "
    "selective-search proposals per image beside its own: on real photos they box parts "
    "that a proposal network trained on renders misses (default 0: none)"
)


def get_parser() -> argparse.ArgumentParser:
    from dfsu.core.checkpoint import BACKBONES

    parser = Parser(
        prog="dfsu", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    sub.add_parser("categories", help="print the ontology: ids, names, hierarchy, colours")

    train = sub.add_parser(
        "train",
        help="train the paper's region classifier (hard-negative rounds) or the learned detector",
    )
    train.add_argument(
        "--data",
        type=data_source,
        action="append",
        required=True,
        metavar="DIR[:WEIGHT]",
        help="a dataset folder (kitchen-train renders, or with --category-map any COCO "
        "dataset); --arch rcnn: repeatable, each epoch drawing from the sets in proportion to "
        "their weights (default 1 each), e.g. --data renders --data photos:0.5",
    )
    train.add_argument("--out", type=Path, required=True, help="run folder (resumable)")
    train.add_argument(
        "--preset",
        choices=("quick", "paper", "finetune"),
        default=None,
        help="default quick; finetune (--arch rcnn) with --init",
    )
    train.add_argument(
        "--arch",
        choices=("regions", "rcnn"),
        default="regions",
        help="regions: the paper's selective search + region classifier, hard-negative "
        "rounds; rcnn: proposals and classes learned together (Faster R-CNN on "
        "ImageNet-pretrained EfficientNet-Lite0 with a feature pyramid)",
    )
    train.add_argument(
        "--backbone", choices=BACKBONES, default=None, help="override the preset's backbone"
    )
    train.add_argument(
        "--mode",
        choices=("crop", "shared"),
        default=None,
        help="per-crop (R-CNN) or shared features (RoIAlign)",
    )
    train.add_argument("--rounds", type=positive_int, default=None)
    train.add_argument(
        "--epochs",
        type=positive_int,
        default=None,
        help="override the preset's epochs (milestones scale with it)",
    )
    train.add_argument("--crop-size", type=positive_int, default=None)
    train.add_argument(
        "--num-images", type=positive_int, default=None, help="train on the first N images only"
    )
    train.add_argument(
        "--proposal-positives",
        action="store_true",
        help="also train on proposals with IoU >= 0.5 to a label",
    )
    train.add_argument(
        "--lr-scale",
        type=float,
        help="multiply the preset's learning rates (0.2 for --backbone efficientnet_lite0 "
        "--mode shared, as the reproduction trains it)",
    )
    train.add_argument(
        "--category-map", action="append", metavar="NAME=CATEGORY", help=CATEGORY_MAP_HELP
    )
    train.add_argument(
        "--init",
        type=Path,
        help="--arch rcnn: start from this learned detector's checkpoint (fine-tuning; its "
        "architecture, the preset's scale and rates)",
    )
    train.add_argument(
        "--lr", type=float, help="--arch rcnn: the heads' peak learning rate (AdamW, one cycle)"
    )
    train.add_argument(
        "--backbone-lr",
        type=float,
        help="--arch rcnn: the trunk's learning rate as a fraction of --lr (0 freezes its weights)",
    )
    train.add_argument(
        "--epoch-images",
        type=int,
        help="--arch rcnn: images drawn per epoch (default: the training images of all sets)",
    )
    train.add_argument(
        "--repeat-threshold",
        type=float,
        help="--arch rcnn: repeat-factor sampling's threshold (default 1: images of "
        "categories in fewer of the images are drawn more often; 0 draws each once an epoch)",
    )
    train.add_argument(
        "--threshold-tolerance",
        type=float,
        help="--arch rcnn: the operating threshold is the middle of the scores whose F1 on "
        "the held-out training images is within this of the best (default 0.02; 0: the "
        "best's own)",
    )
    train.add_argument(
        "--no-motion",
        action="store_true",
        help="--arch rcnn: no motion heads (by default they learn how each part moves, "
        "where the data labels it)",
    )
    train.add_argument(
        "--seed",
        type=int,
        default=None,
        help="override the preset's seed (new layers' weights, sample order, held-out split)",
    )
    train.add_argument("--quiet", action="store_true")

    export = sub.add_parser(
        "export", help="write a learned detector as an ONNX graph (pre- and post-processing in)"
    )
    export.add_argument("--checkpoint", type=Path, required=True)
    export.add_argument("--format", choices=("onnx",), default="onnx")
    export.add_argument(
        "--out", type=Path, default=None, help="graph path (default: beside CKPT, .onnx)"
    )

    detect = sub.add_parser("detect", help="detect functional areas in images")
    detect.add_argument("--checkpoint", type=Path, required=True)
    _runtime_arg(detect)
    detect.add_argument(
        "images", type=Path, nargs="*", help="image files; with --data, names of its images"
    )
    detect.add_argument(
        "--data",
        type=Path,
        default=None,
        help="a kitchen_sim dataset whose images to detect (default all of them): each is "
        "told its camera and its depth where the dataset has depth/, as dfsu evaluate tells "
        "it, and detections.json takes the dataset's image ids",
    )
    detect.add_argument("--out", type=Path, required=True)
    detect.add_argument("--threshold", type=probability, default=None, help="score threshold")
    detect.add_argument(
        "--extra-proposals", type=non_negative_int, default=0, help=EXTRA_PROPOSALS_HELP
    )

    ev = sub.add_parser("evaluate", help="P/R/F1, curves, confusion and COCO AP on a dataset")
    source = ev.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", type=Path, help="a dfsu checkpoint to run")
    source.add_argument(
        "--detections", type=Path, help="a COCO results JSON from any detector (image ids of DIR)"
    )
    ev.add_argument("--data", type=Path, required=True, help="a test dataset folder")
    ev.add_argument("--out", type=Path, required=True, help="report folder")
    ev.add_argument(
        "--category-map", action="append", metavar="NAME=CATEGORY", help=CATEGORY_MAP_HELP
    )
    ev.add_argument("--box-scale", type=float, default=1.0, help=BOX_SCALE_HELP)
    ev.add_argument(
        "--extra-proposals", type=non_negative_int, default=0, help=EXTRA_PROPOSALS_HELP
    )
    _runtime_arg(ev)
    ev.add_argument(
        "--threshold",
        type=probability,
        default=0.5,
        help="operating score threshold for --detections (default 0.5)",
    )

    bench = sub.add_parser("benchmark", help="the benchmark's tracks (kitchen-sim benchmark)")
    track = bench.add_subparsers(dest="track", required=True, parser_class=Parser)
    bdet = track.add_parser(
        "detect", help="score a detector over the protocol's test splits: a result file"
    )
    source = bdet.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", type=Path, help="a dfsu checkpoint to run")
    source.add_argument(
        "--detections",
        type=Path,
        help="any detector's COCO results: a folder with kitchen-test.json and indoor-test.json",
    )
    bdet.add_argument(
        "--data",
        type=Path,
        default=Path("out/benchmark"),
        help="the protocol's splits (made there where missing; default out/benchmark)",
    )
    bdet.add_argument(
        "--photos",
        type=Path,
        action="append",
        default=[],
        help="a real photo set (COCO) to score the checkpoint on too (repeatable)",
    )
    bdet.add_argument(
        "--category-map",
        action="append",
        default=[],
        metavar="NAME=CATEGORY",
        help=CATEGORY_MAP_HELP,
    )
    bdet.add_argument("--name", help="the leaderboard row's name (default: the source's)")
    bdet.add_argument(
        "--out", type=Path, help="result file (default: out/benchmark/results/NAME.json)"
    )
    _runtime_arg(bdet)

    bact = track.add_parser(
        "act",
        help="run a policy over the acting track's episodes with a checkpoint's detections in "
        "place of the true boxes: a result file",
    )
    bact.add_argument("--checkpoint", type=Path, required=True, help="a dfsu checkpoint")
    bact.add_argument(
        "--policy",
        metavar="MODULE:FACTORY",
        default=SEEING_POLICY,
        help=f"the policy, as for kitchen-sim benchmark act (default {SEEING_POLICY}: see, "
        "choose, reach, act from the detections; privileged)",
    )
    bact.add_argument(
        "--threshold",
        type=probability,
        default=REACH_THRESHOLD,
        help=f"detector score threshold (default {REACH_THRESHOLD}, as reach-eval's)",
    )
    _runtime_arg(bact, "auto")
    add_policy_arg_argument(bact)
    add_act_arguments(bact)

    rep = sub.add_parser("reproduce", help="the paper's whole experiment: data, rounds, table")
    rep.add_argument("--out", type=Path, required=True)
    rep.add_argument("--preset", choices=("quick", "paper"), default="quick")
    rep.add_argument("--quiet", action="store_true")
    rep.add_argument(
        "--photos", type=Path, help="also evaluate every model on this COCO dataset of photos"
    )
    rep.add_argument(
        "--category-map",
        action="append",
        metavar="NAME=CATEGORY",
        help="what the --photos categories are in the ontology (as for dfsu evaluate)",
    )
    rep.add_argument("--box-scale", type=float, default=1.0, help=BOX_SCALE_HELP)

    reach = sub.add_parser(
        "reach-eval",
        help="detection-guided reaching in KitchenReach-v1 (or KitchenFind-v1), or acting in "
        "KitchenAct-v1 (--task act), with a checkpoint",
    )
    reach.add_argument("--checkpoint", type=Path, required=True, help="a dfsu checkpoint")
    _runtime_arg(reach, "auto")
    reach.add_argument(
        "--threshold",
        type=probability,
        default=REACH_THRESHOLD,
        help=f"detector score threshold (default {REACH_THRESHOLD}: the policy takes the best "
        "reachable detection, so weak ones are candidates, not actions)",
    )
    add_reach_arguments(reach, ("detector", "find"), default="detector")

    recall = sub.add_parser(
        "proposals-recall", help="recall of selective search per category at IoU 0.5 and 0.7"
    )
    recall.add_argument("--data", type=Path, required=True)
    recall.add_argument("--mode", choices=("quality", "fast"), default="quality")
    recall.add_argument("--num-images", type=positive_int, default=20)
    recall.add_argument("--out", type=Path, default=None, help="JSON report path")
    return parser


def _runtime_arg(p: argparse.ArgumentParser, default: str = "torch") -> None:
    p.add_argument(
        "--runtime",
        choices=("torch", "onnx", "auto"),  # dfsu.core.detector.RUNTIMES
        default=default,
        help="onnx: the learned detector's exported graph in ONNX Runtime (dfsu export; "
        "exported beside the checkpoint at first use); auto: that where the onnx extra is "
        f"installed, torch otherwise (default {default})",
    )


def data_source(text: str) -> tuple[Path, float]:
    """An argument type: `DIR` or `DIR:WEIGHT` (a positive number)."""
    folder, _, weight = text.rpartition(":")
    if not folder:
        return Path(text), 1.0
    try:
        value = float(weight)
    except ValueError:
        return Path(text), 1.0  # a colon of the path itself
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected DIR[:WEIGHT] with WEIGHT > 0, got {text!r}")
    return Path(folder), value


def _train_config(args: argparse.Namespace) -> Any:
    from dfsu.paper.train import PRESETS

    for name in RCNN_OPTIONS:
        if getattr(args, name) is not None:
            raise CliError(f"--{name.replace('_', '-')} belongs to --arch rcnn")
    if args.preset == "finetune":
        raise CliError("--preset finetune belongs to --arch rcnn (with --init)")
    if args.no_motion:
        raise CliError("--no-motion belongs to --arch rcnn")
    config = PRESETS[args.preset or "quick"]
    changes: dict[str, Any] = {}
    if args.backbone:
        changes["backbone"] = args.backbone
    if args.mode:
        changes["mode"] = args.mode
    if args.rounds:
        changes["rounds"] = args.rounds
    if args.crop_size:
        changes["crop_size"] = args.crop_size
    if args.proposal_positives:
        changes["proposal_positives"] = True
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.lr_scale is not None:
        if args.lr_scale <= 0:
            raise CliError(f"--lr-scale must be positive, got {args.lr_scale}")
        changes["lr_body"] = config.lr_body * args.lr_scale
        changes["lr_last"] = config.lr_last * args.lr_scale
    if args.epochs:
        factor = args.epochs / config.epochs
        changes["epochs"] = args.epochs
        changes["milestones"] = tuple(
            sorted({max(1, round(m * factor)) for m in config.milestones})
        )
    return dataclasses.replace(config, **changes)


def _progress(quiet: bool) -> Any:
    from dfsu.core.progress import progress_bar

    return None if quiet else progress_bar()


def cmd_train(args: argparse.Namespace) -> str:
    import torch

    from dfsu.core.data import load_detection_data
    from dfsu.core.runs import RunMismatch
    from dfsu.paper.mining import train_rounds
    from dfsu.paper.train import plot_training_curves

    torch.set_num_threads(max(1, torch.get_num_threads()))
    if args.arch == "rcnn":
        return _train_rcnn(args)
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        raise CliError("--arch regions trains in one process; torchrun runs --arch rcnn")
    if len(args.data) > 1 or args.data[0][1] != 1.0 or args.category_map or args.init:
        raise CliError(
            "several --data sets, weights, --category-map and --init belong to --arch rcnn"
        )
    args.data = args.data[0][0]
    try:
        data = load_detection_data(args.data, args.num_images)
        config = _train_config(args)
    except (ValueError, FileNotFoundError) as exc:
        raise CliError(str(exc)) from None
    start = time.perf_counter()
    try:
        results = train_rounds(data, args.out, config, _progress(args.quiet))
    except RunMismatch as exc:
        raise CliError(str(exc)) from None
    except FloatingPointError as exc:
        raise CliError(f"{exc} (--lr-scale)") from None
    plot_training_curves(args.out, config.rounds, args.out / "training_curves.png")
    sizes = ", ".join(f"round {r.round}: {r.training_set_size}" for r in results)
    return (
        f"{args.out}: {config.rounds} rounds of {config.backbone} ({config.mode}) on "
        f"{len(data)} images; training-set sizes {sizes}; last checkpoint "
        f"{results[-1].checkpoint} ({time.perf_counter() - start:.0f} s)"
    )


def _train_rcnn(args: argparse.Namespace) -> str:
    from dfsu.core import distributed
    from dfsu.core.checkpoint import CheckpointError
    from dfsu.core.photos import load_training_set
    from dfsu.core.runs import RunMismatch
    from dfsu.learned.rcnn import RCNN_PRESETS, TrainingSet, fine_tune, train_rcnn

    ignored = [
        f"--{name.replace('_', '-')}"
        for name in ("backbone", "mode", "rounds", "crop_size", "proposal_positives", "lr_scale")
        if getattr(args, name) not in (None, False)
    ]
    if ignored:
        raise CliError(f"{', '.join(ignored)} belong to --arch regions, not --arch rcnn")
    config = RCNN_PRESETS[args.preset or ("finetune" if args.init else "quick")]
    if args.epochs:
        config = dataclasses.replace(config, epochs=args.epochs)
    if args.seed is not None:
        config = dataclasses.replace(config, seed=args.seed)
    if args.no_motion:
        if args.init is not None:
            raise CliError("--no-motion builds new heads; with --init they are the checkpoint's")
        config = dataclasses.replace(
            config, params=dataclasses.replace(config.params, motion=False)
        )
    for name in RCNN_OPTIONS:
        value = getattr(args, name)
        if value is not None:
            if value < 0 or (name == "lr" and value == 0):
                kind = "> 0" if name == "lr" else ">= 0"
                raise CliError(f"--{name.replace('_', '-')} must be {kind}, got {value}")
            config = dataclasses.replace(config, **{name: value})
    sets = []
    try:
        if args.init is not None:
            config = fine_tune(config, args.init)
        for folder, weight in args.data:
            data, unmapped = load_training_set(folder, args.category_map, args.num_images)
            if unmapped:
                print(
                    f"dfsu train: {folder}: categories {unmapped} are not in the category map; "
                    "their boxes are ignored",
                    file=sys.stderr,
                )
            sets.append(TrainingSet(data, weight, str(folder)))
    except (ValueError, FileNotFoundError, CheckpointError) as exc:
        raise CliError(str(exc)) from None
    start = time.perf_counter()
    distributed.init_from_env()  # under torchrun: one process of several
    try:
        checkpoint = train_rcnn(sets, args.out, config, _progress(args.quiet))
    except (RunMismatch, FloatingPointError, CheckpointError) as exc:
        raise CliError(str(exc)) from None
    distributed.leave()
    images = " + ".join(str(len(ts.data)) for ts in sets)
    start_from = f" from {args.init}" if args.init else ""
    return (
        f"{args.out}: learned detector (Faster R-CNN, EfficientNet-Lite0 + FPN){start_from}, "
        f"{config.epochs} epochs on {images} images; checkpoint {checkpoint} "
        f"({time.perf_counter() - start:.0f} s)"
    )


def _check_extra_proposals(args: argparse.Namespace) -> None:
    """`--extra-proposals` only for a learned detector's checkpoint (`CheckpointError` for
    an unreadable one)."""
    from dfsu.core.checkpoint import read_meta

    if args.extra_proposals and (mode := read_meta(args.checkpoint).mode) != "rcnn":
        raise CliError(
            f"--extra-proposals goes with a learned detector's checkpoint (--arch rcnn); "
            f"{args.checkpoint} is the paper's pipeline (mode {mode})"
        )


def cmd_detect(args: argparse.Namespace) -> str:
    from dfsu.core.checkpoint import CheckpointError
    from dfsu.core.detector import Detector
    from kitchen_sim import dataset
    from kitchen_sim.robot.baxter import HeadCamera
    from kitchen_sim.visualize import draw_boxes, draw_motion

    overrides = {} if args.threshold is None else {"score_threshold": args.threshold}
    try:
        _check_extra_proposals(args)
        detector = Detector.from_checkpoint(
            args.checkpoint,
            extra_proposals=args.extra_proposals,
            runtime=args.runtime,
            **overrides,
        )
    except (CheckpointError, ValueError) as exc:
        raise CliError(str(exc)) from None
    results = []
    images = _detect_images(args)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    total = 0
    for stem, image_id, rgb, camera in images:
        det = detector(rgb, **camera)  # a pipeline without motion heads ignores the camera
        total += len(det)
        results += det.coco_results(image_id)
        overlay = draw_boxes(rgb, det.boxes, det.labels, det.scores)
        if det.motion is not None:  # placed as the camera sees it (Baxter's head's default)
            k = camera.get("intrinsics") or HeadCamera().intrinsics(rgb.shape[1], rgb.shape[0])
            overlay = draw_motion(overlay, det.boxes, det.motion, k, camera.get("depth"))
        buf = io.BytesIO()
        overlay.save(buf, format="PNG")
        dataset.write_bytes(out / f"{stem}_detections.png", buf.getvalue())
    dataset.write_json(out / "detections.json", results)
    return f"{len(images)} images, {total} detections -> {out / 'detections.json'}"


def _detect_images(args: argparse.Namespace) -> list[tuple[str, int, Any, dict[str, Any]]]:
    """What `dfsu detect` runs on: each image's file stem, COCO image id, RGB array and
    what is known of its camera (`DetectionData.camera`'s keywords; none for a bare file)."""
    import numpy as np
    from PIL import Image

    from dfsu.core.data import CategoryMapError, load_detection_data

    if args.data is None:
        if not args.images:
            raise CliError("give the images to detect, or --data DIR for a dataset's images")
        out: list[tuple[str, int, Any, dict[str, Any]]] = []
        for k, path in enumerate(args.images, start=1):
            try:
                with Image.open(path) as im:
                    out.append((path.stem, k, np.asarray(im.convert("RGB")), {}))
            except (OSError, ValueError) as exc:
                raise CliError(f"cannot read image {str(path)!r}: {exc}") from None
        return out
    try:
        data = load_detection_data(args.data)
    except (CategoryMapError, FileNotFoundError, ValueError) as exc:
        raise CliError(str(exc)) from None
    index = {Path(name).name: i for i, name in enumerate(data.file_names)}
    missing = [str(p) for p in args.images if p.name not in index]
    if missing:
        raise CliError(
            f"{args.data} has no image {missing[0]!r} (its images: {data.file_names[0]!r}, "
            f"...; give their names, or none for all)"
        )
    picked = [index[p.name] for p in args.images] if args.images else range(len(data))
    return [
        (Path(data.file_names[i]).stem, data.image_ids[i], data.rgb(i), data.camera(i))
        for i in picked
    ]


def cmd_evaluate(args: argparse.Namespace) -> str:

    from dfsu.core.checkpoint import CheckpointError
    from dfsu.core.data import CategoryMapError, load_detection_data
    from dfsu.core.evaluate import (
        evaluate_results,
        read_coco_results,
        results_from_coco,
        write_report,
    )
    from dfsu.reproduce import evaluate_checkpoint

    if args.category_map:
        return _evaluate_photos(args)
    if args.box_scale != 1.0:
        raise CliError("--box-scale goes with --category-map (a dataset drawn as people draw)")
    if args.extra_proposals and not args.checkpoint:
        raise CliError("--extra-proposals goes with --checkpoint (a learned detector's)")
    try:
        if args.checkpoint:
            _check_extra_proposals(args)
            metrics = evaluate_checkpoint(
                args.checkpoint,
                args.data,
                args.out,
                _progress(False),
                extra_proposals=args.extra_proposals,
                runtime=args.runtime,
            )
        else:
            data = load_detection_data(args.data)
            results = results_from_coco(data, read_coco_results(args.detections))
            h, w = data.images[0].shape[1:]
            metrics = evaluate_results(results, args.threshold, w, h)
            write_report(args.out, args.detections.name, metrics, data, results, args.threshold)
    except (CheckpointError, CategoryMapError, FileNotFoundError, ValueError) as exc:
        raise CliError(str(exc)) from None
    op = metrics["operating_point"]
    return (
        f"precision {op['precision']:.3f}, recall {op['recall']:.3f}, F1 {op['f1']:.3f} "
        f"at threshold {op['threshold']:.2f}; COCO AP@0.5 {metrics['coco']['ap50']:.3f}; "
        f"report {args.out / 'report.md'}"
    )


def _evaluate_photos(args: argparse.Namespace) -> str:
    from dfsu.core.checkpoint import CheckpointError
    from dfsu.core.photos import CategoryMap, CategoryMapError, dataset_categories, evaluate_photos

    if not args.checkpoint:
        raise CliError("--category-map needs --checkpoint (detections name our categories)")
    try:
        cmap = CategoryMap.parse(args.category_map, dataset_categories(args.data), args.box_scale)
        _check_extra_proposals(args)
        metrics = evaluate_photos(
            args.checkpoint,
            args.data,
            cmap,
            args.out,
            _progress(False),
            args.extra_proposals,
            args.runtime,
        )
    except (CategoryMapError, CheckpointError, FileNotFoundError, ValueError) as exc:
        raise CliError(str(exc)) from None
    op, coco = metrics["operating_point"], metrics["coco"]
    lines = [
        f"{name} ({', '.join(cmap.describe()[name])}): precision {row['precision']:.3f}, "
        f"recall {row['recall']:.3f}, F1 {row['f1']:.3f}, AP@0.5 {row['ap50']:.3f} "
        f"({row['labels']} boxes)"
        for name, row in op["per_category"].items()
    ]
    lines.append(
        f"all: precision {op['precision']:.3f}, recall {op['recall']:.3f}, F1 {op['f1']:.3f} "
        f"at threshold {op['threshold']:.2f}; COCO AP@0.5 {coco['ap50']:.3f} (mean over "
        f"classes); {metrics['images']} photos; report {args.out / 'report.md'}"
    )
    return "\n".join(lines)


def cmd_benchmark(args: argparse.Namespace) -> str:
    from dfsu.benchmark import BenchmarkError, detect
    from dfsu.core.checkpoint import CheckpointError
    from kitchen_sim.benchmark import VerifyError, leaderboard

    if args.track == "act":
        from dfsu.benchmark import detector_maker

        try:
            maker, what = detector_maker(args.checkpoint, args.runtime, args.threshold)
        except (CheckpointError, FileNotFoundError, ValueError) as exc:
            raise CliError(str(exc)) from None
        policy_args = parse_policy_args(args.policy_arg)
        return benchmark_act(args, args.policy, policy_args, detector=maker, detections=what)
    source = args.checkpoint or args.detections
    if not source.exists():
        raise CliError(f"{source} does not exist")
    name = args.name or (source.parent.name if args.checkpoint else source.name)
    out = args.out or args.data / "results" / f"{name}.json"
    try:
        result = detect(
            args.data,
            out,
            name,
            checkpoint=args.checkpoint,
            detections=args.detections,
            runtime=args.runtime,
            photos=tuple(args.photos),
            category_map=tuple(args.category_map),
            progress=_progress(False),
        )
    except (BenchmarkError, VerifyError, CheckpointError, FileNotFoundError, ValueError) as exc:
        raise CliError(str(exc)) from None
    changed = [s for s, same in result["data_identical"].items() if not same]
    warning = f"\n(not the protocol's bytes: {', '.join(changed)}; see kitchen-sim verify)"
    return f"{out}\n{leaderboard([result])}" + (warning if changed else "")


def cmd_reproduce(args: argparse.Namespace) -> str:
    from dfsu.core.data import foreign_categories
    from dfsu.core.photos import CategoryMap, CategoryMapError, dataset_categories
    from dfsu.core.runs import RunMismatch
    from dfsu.reproduce import PRESETS, reproduce

    photos = None
    if args.category_map and not args.photos:
        raise CliError("--category-map goes with --photos (the dataset it maps)")
    if args.photos:
        try:
            names = dataset_categories(args.photos)
            if not args.category_map:
                raise foreign_categories(args.photos, names)
            cmap = CategoryMap.parse(args.category_map, names, args.box_scale)
        except (CategoryMapError, FileNotFoundError) as exc:
            raise CliError(str(exc)) from None
        photos = (args.photos, cmap)
    try:
        return reproduce(args.out, PRESETS[args.preset], progress=not args.quiet, photos=photos)
    except (RunMismatch, FloatingPointError) as exc:
        raise CliError(str(exc)) from None


def cmd_reach_eval(args: argparse.Namespace) -> str:
    from dfsu.core.checkpoint import CheckpointError
    from dfsu.core.detector import Detector

    try:
        detector = Detector.from_checkpoint(
            args.checkpoint, runtime=args.runtime, score_threshold=args.threshold
        )
    except (CheckpointError, ValueError) as exc:
        raise CliError(str(exc)) from None
    what = f"{args.checkpoint} ({detector.runtime}) at threshold {args.threshold}"
    return reach_eval(args, detector, what)


def cmd_export(args: argparse.Namespace) -> str:
    from dfsu.core.checkpoint import CheckpointError
    from dfsu.learned.onnx import export_onnx

    try:
        path = export_onnx(args.checkpoint, args.out)
    except (CheckpointError, OSError) as exc:
        raise CliError(str(exc)) from None
    return f"{args.checkpoint} -> {path} ({path.stat().st_size / 1e6:.1f} MB, ONNX opset 17)"


def cmd_recall(args: argparse.Namespace) -> str:
    from dfsu.core.proposals import proposal_recall, recall_table

    try:
        report = proposal_recall(args.data, args.mode, args.num_images)
    except FileNotFoundError as exc:
        raise CliError(str(exc)) from None
    if args.out:
        from kitchen_sim.dataset import write_json

        write_json(args.out, report)
    return recall_table(report)


def cmd_categories(args: argparse.Namespace) -> str:
    from kitchen_sim.ontology import CATEGORIES

    rows = [f"{'id':>2}  {'name':<24} {'hierarchy':<58} colour"]
    for c in CATEGORIES:
        path = f"{c.location} > {c.function}"
        rows.append(f"{c.id:>2}  {c.name:<24} {path:<58} #{bytes(c.colour).hex()}")
    return "\n".join(rows)


COMMANDS = {
    "benchmark": cmd_benchmark,
    "categories": cmd_categories,
    "train": cmd_train,
    "export": cmd_export,
    "detect": cmd_detect,
    "evaluate": cmd_evaluate,
    "reproduce": cmd_reproduce,
    "reach-eval": cmd_reach_eval,
    "proposals-recall": cmd_recall,
}


def main(argv: Sequence[str] | None = None) -> int:
    return run_commands(
        "dfsu", get_parser(), COMMANDS, argv, "dfsu train resumes from its last finished epoch"
    )


if __name__ == "__main__":
    sys.exit(main())
