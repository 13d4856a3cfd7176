"""`kitchen-sim`: render labelled views of simulated rooms and generate datasets.

    kitchen-sim render --seed N [--room kitchen] [--width W --height H] --out DIR
    kitchen-sim generate --split NAME --num-images N --out DIR [--seed S] [--workers K]
                         [--width W --height H] [--backend local|ray] [--resume|--overwrite]
                         [--randomize KNOB=VALUE | --randomize transfer ...]
                         [--randomize-share P] [--views-per-scene K]
    kitchen-sim gallery --out PNG [--split NAME] [--count 12] [--randomize ...]
    kitchen-sim stats DIR [--out PNG]
    kitchen-sim regenerate DIR --image-id N --out DIR
    kitchen-sim depth DIR [--workers K]   (each image's depth, re-rendered: depth/)
    kitchen-sim benchmark generate --out DIR [--split NAME ...] [--workers K]
    kitchen-sim benchmark act --policy MODULE:FACTORY|--lerobot-policy DIR [--task NAME ...]
                          [--workers K] [--episodes N] [--out RESULT.json] [--video DIR]
    kitchen-sim benchmark table RESULT.json|DIR ... [--out MD]
    kitchen-sim benchmark protocol   (the whole protocol as JSON)
    kitchen-sim verify DIR        (a benchmark split, or a folder of them)
    kitchen-sim reach-eval --policy oracle|detector|find|random [--episodes N] [--target NAME]
    kitchen-sim reach-eval --task act --policy oracle|detector|random [--family NAME]

Bad input ends with a one-line message on stderr and exit status 2; no traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kitchen_sim.envs.act import FAMILIES
from kitchen_sim.ontology import CATEGORIES
from kitchen_sim.scene.spec import Randomization
from kitchen_sim.skills import MOTION_MODES


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are `CliError`s (one line, no usage dump)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise CliError(message)


def _int_at_least(low: int, what: str) -> Any:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value

    return parse


def probability(text: str) -> float:
    """An argument type: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {value}")
    return value


def _randomize_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--randomize",
        type=_knob,
        action="append",
        default=[],
        metavar="KNOB=VALUE",
        help="replace one of the split's randomization ranges (repeatable), e.g. "
        "texture_probability=0.8 or exposure_stops=-1,1, or 'transfer' for the set aimed at "
        "real photos (kitchen_sim.dataset.TRANSFER); knobs: "
        + ", ".join(f.name for f in dataclasses.fields(Randomization)),
    )
    p.add_argument(
        "--randomize-share",
        type=probability,
        default=1.0,
        metavar="P",
        help="the share of the images that take --randomize (drawn per image from its scene "
        "seed); the others are the split's own scenes, as a dataset without --randomize "
        "holds them (default 1: all)",
    )


def _knob(text: str) -> tuple[tuple[str, Any], ...]:
    """An argument type: KNOB=NUMBER or KNOB=LOW,HIGH (a Randomization range), or
    "transfer" (`dataset.TRANSFER`)."""
    if text == "transfer":
        from kitchen_sim.dataset import TRANSFER

        return TRANSFER
    name, sep, value = text.partition("=")
    try:
        numbers = tuple(float(v) for v in value.split(","))
    except ValueError:
        numbers = ()
    if not sep or not name or len(numbers) not in (1, 2):
        raise argparse.ArgumentTypeError(
            f"expected KNOB=NUMBER, KNOB=LOW,HIGH or transfer, got {text!r}"
        )
    return ((name, numbers[0] if len(numbers) == 1 else numbers),)


positive_int = _int_at_least(1, "a positive integer")
_seed = _int_at_least(0, "an integer seed >= 0")
non_negative_int = _int_at_least(0, "an integer >= 0")


def _size_args(p: argparse.ArgumentParser, width: int = 640, height: int = 480) -> None:
    p.add_argument(
        "--width", type=positive_int, default=width, help=f"image width (default {width})"
    )
    p.add_argument(
        "--height", type=positive_int, default=height, help=f"image height (default {height})"
    )


def _render_args(p: argparse.ArgumentParser, shadow: int, samples: int) -> None:
    p.add_argument(
        "--shadow-size",
        type=non_negative_int,
        default=shadow,
        help=f"shadow map size in texels, 0 for no shadows (default {shadow})",
    )
    p.add_argument(
        "--multisamples",
        type=non_negative_int,
        default=samples,
        help=f"MSAA samples per pixel (default {samples})",
    )


def get_parser() -> argparse.ArgumentParser:
    from kitchen_sim.benchmark import DETECTION_SPLITS, OBSERVATION, VERSION
    from kitchen_sim.dataset import SPLITS
    from kitchen_sim.render import DATASET_RENDER, PICTURE_RENDER
    from kitchen_sim.scene import ROOMS

    parser = Parser(
        prog="kitchen-sim",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    render = sub.add_parser("render", help="render one labelled view from Baxter's head camera")
    render.add_argument("--seed", type=_seed, required=True, help="scene seed (integer >= 0)")
    render.add_argument(
        "--room",
        default="kitchen",
        help=f"room family, one of: {', '.join(ROOMS)} (default: kitchen)",
    )
    _size_args(render)
    _render_args(render, PICTURE_RENDER.shadow_size, PICTURE_RENDER.multisamples)
    render.add_argument("--out", type=Path, required=True, help="output folder")

    gen = sub.add_parser("generate", help="generate a dataset split (COCO + manifest)")
    gen.add_argument("--split", required=True, help=f"one of: {', '.join(SPLITS)}")
    gen.add_argument(
        "--num-images",
        type=positive_int,
        default=None,
        help="images to generate (default: the split's paper-sized default: "
        + ", ".join(f"{s.name} {s.default_images}" for s in SPLITS.values())
        + ")",
    )
    gen.add_argument("--out", type=Path, required=True, help="output folder")
    gen.add_argument("--seed", type=_seed, default=0, help="base seed (default 0)")
    gen.add_argument("--workers", type=positive_int, default=1, help="parallel workers (default 1)")
    gen.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local processes, or a Ray cluster (RAY_ADDRESS, or a local one)",
    )
    gen.add_argument(
        "--views-per-scene",
        type=positive_int,
        default=1,
        metavar="K",
        help="labelled views of each built scene: Baxter's base, head and the doors drawn "
        "again per view (default 1: every image its own scene)",
    )
    _size_args(gen)
    _render_args(gen, DATASET_RENDER.shadow_size, DATASET_RENDER.multisamples)
    _randomize_arg(gen)
    mode = gen.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true", help="continue an interrupted run")
    mode.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    gen.add_argument("--quiet", action="store_true", help="no progress bar")

    gallery = sub.add_parser(
        "gallery", help="a grid of a split's first images: the randomisation's spread at a glance"
    )
    gallery.add_argument("--out", type=Path, required=True, help="PNG path")
    gallery.add_argument("--split", default="kitchen-train", help=f"one of: {', '.join(SPLITS)}")
    gallery.add_argument("--count", type=positive_int, default=12)
    gallery.add_argument("--columns", type=positive_int, default=4)
    gallery.add_argument("--seed", type=_seed, default=0, help="base seed (default 0)")
    _size_args(gallery, 240, 180)
    _randomize_arg(gallery)

    stats = sub.add_parser("stats", help="statistics of a dataset, as a table and a figure")
    stats.add_argument("folder", type=Path)
    stats.add_argument(
        "--out", type=Path, default=None, help="figure path (default: FOLDER/stats.png)"
    )

    reach = sub.add_parser(
        "reach-eval",
        help="success of a policy in KitchenReach-v1 or KitchenAct-v1 (true labels; a trained "
        "detector's: dfsu reach-eval)",
    )
    add_reach_arguments(reach, ("oracle", "detector", "find", "random"))
    demos = sub.add_parser(
        "demos",
        help="the scripted skills' successful KitchenAct-v1 episodes as a LeRobot dataset "
        "(needs LeRobot: pip install -e '.[lerobot]' in its own environment); resumes",
    )
    demos.add_argument("--task", choices=("act",), default="act")
    demos.add_argument("--episodes", type=positive_int, required=True, help="successful ones")
    demos.add_argument("--out", type=Path, required=True, help="the dataset's folder")
    demos.add_argument("--family", choices=FAMILIES, default=None, help="default: all, drawn")
    demos.add_argument("--seed", type=_seed, default=0, help="first episode seed (default 0)")
    demos.add_argument(
        "--no-images", action="store_true", help="Baxter's state and the seen target only"
    )
    demos.add_argument(
        "--noise",
        type=probability,
        default=0.0,
        help="DART: the arm's and wrist's actions sent with Gaussian noise of this standard "
        "deviation (0-1, in the action's units), the skill's own recorded (default 0)",
    )
    _size_args(demos, *OBSERVATION["image_size"])  # the benchmark's: the same boxes' pixels
    regen = sub.add_parser("regenerate", help="re-create one image of a dataset from its manifest")
    regen.add_argument("folder", type=Path)
    regen.add_argument("--image-id", type=positive_int, required=True)
    regen.add_argument("--out", type=Path, required=True, help="output folder")
    depth = sub.add_parser(
        "depth",
        help="add each image's depth (what the head camera measures) to a dataset, "
        "re-rendered from its manifest: DIR/depth/NAME.png, 16-bit millimetres",
    )
    depth.add_argument("folder", type=Path)
    depth.add_argument("--workers", type=positive_int, default=1)

    bench = sub.add_parser("benchmark", help=f"the benchmark's protocol, version {VERSION}")
    track = bench.add_subparsers(dest="track", required=True, parser_class=Parser)
    bgen = track.add_parser("generate", help="generate the detection track's splits")
    bgen.add_argument("--out", type=Path, required=True, help="a folder for the splits")
    bgen.add_argument(
        "--split",
        action="append",
        choices=tuple(DETECTION_SPLITS),
        help="one split (repeatable; default: all)",
    )
    bgen.add_argument("--workers", type=positive_int, default=1, help="parallel workers")
    bgen.add_argument("--quiet", action="store_true", help="no progress bar")
    bact = track.add_parser(
        "act", help="run a policy over the acting track's evaluation episodes: a result file"
    )
    policy = bact.add_mutually_exclusive_group(required=True)
    policy.add_argument(
        "--policy",
        metavar="MODULE:FACTORY",
        help="FACTORY(observation_space, action_space, task) -> an object with "
        "reset(observation, info) and act(observation) (docs/benchmark.md), e.g. "
        "kitchen_sim.benchmark:scripted_policy",
    )
    add_policy_arg_argument(bact)
    policy.add_argument(
        "--lerobot-policy",
        type=Path,
        metavar="DIR",
        help="a policy lerobot-train learnt from kitchen-sim demos (its output folder), or "
        "a folder of them, one a task, named by task",
    )
    add_act_arguments(bact)
    track.add_parser("protocol", help="the whole protocol as JSON: splits, tasks, episodes")
    btab = track.add_parser("table", help="the leaderboard's tables from result files")
    btab.add_argument("results", type=Path, nargs="+", help="result files, or folders of them")
    btab.add_argument("--out", type=Path, help="write the Markdown there too")
    brec = track.add_parser(
        "record", help="maintainers: record generated splits' digests as the protocol's"
    )
    brec.add_argument("folder", type=Path, help="a folder holding every split")
    verify = sub.add_parser(
        "verify", help=f"whether generated splits are benchmark {VERSION}'s bytes"
    )
    verify.add_argument("folder", type=Path, help="a split's folder, or a folder of splits")
    return parser


def _writable_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".kitchen-sim-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise CliError(f"cannot write to output folder {str(path)!r}: {exc.strerror}") from None
    return path


def _png(image: Any) -> bytes:
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    return buf.getvalue()


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


def _write_view(out: Path, scene: Any, view: Any, png: bytes, params: Any, settings: Any) -> str:
    """Write the files of `kitchen-sim render` for one labelled view: `png` is its RGB
    image, encoded."""
    from kitchen_sim import dataset
    from kitchen_sim.detections import Detections
    from kitchen_sim.labels import area_index
    from kitchen_sim.ontology import category
    from kitchen_sim.visualize import draw_boxes, draw_motion, segmentation_image

    spec, frame, labels = scene.spec, view.frame, view.labels
    height, width = frame.rgb.shape[:2]
    index = area_index(scene)
    area_category = np.zeros(scene.model.ngeom + 1, dtype=np.int64)
    for k, area in enumerate(scene.areas):
        area_category[index.geom_ids[k]] = area.category_id
    boxes = draw_boxes(frame.rgb, [lb.bbox for lb in labels], [lb.category_id for lb in labels])
    motion = Detections.from_labels(labels).motion
    assert motion is not None
    overlay = draw_motion(
        boxes, np.array([lb.bbox for lb in labels]), motion, frame.intrinsics, frame.depth
    )
    dataset.write_bytes(out / "rgb.png", png)
    dataset.write_bytes(out / "depth.npy", _npy(frame.depth))
    dataset.write_bytes(out / "segmentation.npy", _npy(frame.segmentation))
    dataset.write_bytes(
        out / "segmentation.png", _png(segmentation_image(frame.segmentation, area_category))
    )
    dataset.write_bytes(out / "overlay.png", _png(overlay))
    camera = dataset.camera_record(frame.intrinsics, frame.pose)
    image = dataset.coco_image(
        1, "rgb.png", width, height, seed=spec.seed, room=spec.room, camera=camera
    )
    anns = [dataset.coco_annotation(i + 1, 1, lb) for i, lb in enumerate(labels)]
    info = {
        "description": f"kitchen-sim render, {spec.room} seed {spec.seed}",
        "label_params": params.to_dict(),
        "renderer": {
            "width": width,
            "height": height,
            "shadow_size": settings.shadow_size,
            "multisamples": settings.multisamples,
        },
    }
    dataset.write_json(out / "annotations.json", dataset.coco_document([image], anns, info))
    dataset.write_json(out / "scene.json", spec.to_dict())
    cats = {category(lb.category_id).name for lb in labels}
    return (
        f"{spec.room} seed {spec.seed} ({spec.layout}): {len(labels)} labelled areas in "
        f"{len(cats)} categories, {width}x{height} -> {out}"
    )


def cmd_render(args: argparse.Namespace) -> str:
    from PIL import Image

    from kitchen_sim.labels import LabelParams, render_labelled
    from kitchen_sim.render import Renderer, RenderSettings
    from kitchen_sim.scene import sample_scene
    from kitchen_sim.scene.build import build

    start = time.perf_counter()
    try:
        spec = sample_scene(args.room, args.seed)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    out = _writable_dir(args.out)
    settings = RenderSettings(args.shadow_size, args.multisamples)
    params = LabelParams()
    scene = build(spec)
    with Renderer(scene.model, args.width, args.height, settings) as renderer:
        view = render_labelled(scene, scene.make_data(), renderer, params)
    png = _png(Image.fromarray(view.frame.rgb))
    summary = _write_view(out, scene, view, png, params, settings)
    return f"{summary} ({time.perf_counter() - start:.1f} s)"


def cmd_generate(args: argparse.Namespace) -> str:
    from kitchen_sim import dataset
    from kitchen_sim.generate import GenerateConfig, GenerateError, generate
    from kitchen_sim.render import RenderSettings

    try:
        split = dataset.split(args.split)
        config = GenerateConfig(
            split=split.name,
            num_images=args.num_images or split.default_images,
            seed=args.seed,
            width=args.width,
            height=args.height,
            render=RenderSettings(args.shadow_size, args.multisamples),
            randomize=sum(args.randomize, ()),
            randomize_share=args.randomize_share,
            views_per_scene=args.views_per_scene,
        )
        report = generate(
            args.out,
            config,
            workers=args.workers,
            backend=args.backend,
            resume=args.resume,
            overwrite=args.overwrite,
            progress=not args.quiet,
        )
    except (ValueError, GenerateError) as exc:
        raise CliError(str(exc)) from None
    images = f"{config.num_images} images of {config.scenes} scenes"
    if report.generated == 0 and report.done_before == config.num_images:
        return f"{args.out}: {config.split} is already complete ({images})"
    return (
        f"{args.out}: {config.split} complete, {images} "
        f"({report.generated} generated now, {report.done_before} before), "
        f"{report.images_per_second:.2f} images/s"
    )


def cmd_gallery(args: argparse.Namespace) -> str:
    from kitchen_sim.generate import GenerateConfig, GenerateError, render_scene

    try:
        config = GenerateConfig(
            split=args.split,
            num_images=args.count,
            seed=args.seed,
            width=args.width,
            height=args.height,
            randomize=sum(args.randomize, ()),
            randomize_share=args.randomize_share,
        )
    except (ValueError, GenerateError) as exc:
        raise CliError(str(exc).strip("'\"")) from None
    from PIL import Image

    columns = min(args.columns, args.count)
    rows = -(-args.count // columns)
    grid = Image.new("RGB", (columns * args.width, rows * args.height), "white")
    for k in range(args.count):
        tile = Image.open(io.BytesIO(render_scene(config, [k])[0].png))
        grid.paste(tile, ((k % columns) * args.width, (k // columns) * args.height))
    from kitchen_sim import dataset

    dataset.write_bytes(args.out, _png(grid))
    return f"{args.count} images of {args.split} -> {args.out}"


def cmd_stats(args: argparse.Namespace) -> str:
    from kitchen_sim.stats import dataset_stats, stats_figure, stats_table

    try:
        stats = dataset_stats(args.folder)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        raise CliError(str(exc).strip("'\"")) from None
    figure = args.out or args.folder / "stats.png"
    stats_figure(args.folder, figure)
    return stats_table(stats) + f"\n\nfigure: {figure}"


def cmd_depth(args: argparse.Namespace) -> str:
    from kitchen_sim.generate import GenerateError, add_depth

    try:
        written = add_depth(args.folder, workers=args.workers)
    except GenerateError as exc:
        raise CliError(str(exc)) from None
    return f"{args.folder}: depth of {written} images written to {args.folder / 'depth'}"


def cmd_regenerate(args: argparse.Namespace) -> str:
    from kitchen_sim import dataset
    from kitchen_sim.generate import item_from_row, row_config

    try:
        rows = dataset.read_manifest(args.folder)
    except FileNotFoundError as exc:
        raise CliError(str(exc)) from None
    row = next((r for r in rows if r["image_id"] == args.image_id), None)
    if row is None:
        raise CliError(f"{args.folder} has no image with id {args.image_id} (ids 1..{len(rows)})")
    out = _writable_dir(args.out)
    config = row_config(row)
    item, scene, view = item_from_row(row)
    return _write_view(out, scene, view, item.png, config.labels, config.render)


FILMSTRIP = 6  # frames in `reach-eval --video NAME.png`
LEROBOT_POLICY = "kitchen_sim.demos:lerobot_policy"  # benchmark act --lerobot-policy DIR


def add_policy_arg_argument(p: argparse.ArgumentParser) -> None:
    """`--policy-arg KEY=VALUE` (repeatable): a keyword argument for the policy's factory."""
    p.add_argument(
        "--policy-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a keyword argument for --policy's FACTORY, a string (repeatable), e.g. "
        "model=agent.zip",
    )


def parse_policy_args(items: Sequence[str]) -> dict[str, str]:
    """`--policy-arg` items as keyword arguments (`CliError` for one of another form)."""
    out = {}
    for item in items:
        key, is_set, value = item.partition("=")
        if not key.isidentifier() or not is_set:
            raise CliError(f"--policy-arg {item!r}: expected KEY=VALUE, KEY a Python name")
        out[key] = value
    return out


def add_act_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of a run over the acting track's episodes, beside the policy's
    (`kitchen-sim benchmark act`, `dfsu benchmark act`)."""
    from kitchen_sim.benchmark import EPISODES, TASKS

    p.add_argument(
        "--task", action="append", help=f"one task (repeatable; default all: {', '.join(TASKS)})"
    )
    p.add_argument(
        "--episodes",
        type=positive_int,
        default=EPISODES,
        help=f"the first N of each task's {EPISODES}",
    )
    p.add_argument("--workers", type=positive_int, default=1, help="parallel processes")
    p.add_argument("--name", help="the leaderboard row's name (default: the factory's)")
    p.add_argument("--out", type=Path, help="result file (default out/benchmark/results/NAME.json)")
    p.add_argument("--video", type=Path, help="a folder for each task's first episode (GIF)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def benchmark_act(
    args: argparse.Namespace,
    spec: str,
    policy_args: dict[str, Any],
    source: Path | None = None,
    **fed: Any,
) -> str:
    """Run `benchmark.run_act` with `add_act_arguments`' arguments (and `fed`: a detector,
    and what it is); the result's path and its leaderboard row. The row is named after
    `source` (a policy's folder) or the factory by default."""
    from kitchen_sim import benchmark

    name = args.name or (source or Path(spec.rpartition(":")[2])).name
    out = args.out or Path("out/benchmark/results") / f"{name}.json"
    try:
        result = benchmark.run_act(
            spec,
            out,
            name,
            tasks=tuple(args.task or benchmark.TASKS),
            episodes=args.episodes,
            workers=args.workers,
            videos=args.video,
            progress=not args.quiet,
            policy_args=policy_args,
            **fed,
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return f"{out}\n{benchmark.leaderboard([result]).rstrip()}"


def add_reach_arguments(
    p: argparse.ArgumentParser, policies: Sequence[str], default: str | None = None
) -> None:
    """The arguments of a reach evaluation (`kitchen-sim reach-eval`, `dfsu reach-eval`);
    without a `default`, `--policy` is required."""
    p.add_argument(
        "--policy",
        choices=policies,
        required=default is None,
        default=default,
        help="'find' runs KitchenFind-v1: pan the head to find the target, then reach it",
    )
    p.add_argument(
        "--task",
        choices=("reach", "act"),
        default="reach",
        help="'act' runs KitchenAct-v1: reach the area, then open, turn or switch it "
        "(success per action family)",
    )
    p.add_argument(
        "--target",
        choices=[c.name for c in CATEGORIES],
        default=None,
        help="the category every episode names (default: drawn per episode; reach only)",
    )
    p.add_argument(
        "--family",
        choices=FAMILIES,
        default=None,
        help="the action family every act episode does (default: drawn per episode)",
    )
    p.add_argument(
        "--motion",
        choices=MOTION_MODES,
        default="privileged",
        help="--task act --policy detector: how the held part moves: read from the "
        "simulator's joint (privileged), the detection's motion (predicted), or that "
        "corrected from the hand's path (felt); the last two see only Baxter's own sensors",
    )
    p.add_argument("--episodes", type=positive_int, default=20)
    p.add_argument("--seed", type=_seed, default=0)
    _size_args(p, 320, 240)
    p.add_argument(
        "--video",
        type=Path,
        default=None,
        help="GIF of the first episode (a filmstrip of six frames where the name ends in .png)",
    )
    p.add_argument("--out", type=Path, default=None, help="JSON results")


def reach_eval(args: argparse.Namespace, detector: Any = None, source: str = "true labels") -> str:
    """Run `args.episodes` seeded episodes of `args.policy` (detections from `detector`,
    default the true labels); print a table per target, write JSON and a GIF if asked."""
    from kitchen_sim import dataset
    from kitchen_sim.envs import KitchenActEnv, KitchenFindEnv, KitchenReachEnv
    from kitchen_sim.policies import POLICIES, evaluate_policy, summary_table
    from kitchen_sim.skills import ACT_POLICIES, DetectionSkillPolicy

    size = (args.width, args.height)
    if args.task == "act":
        if args.policy not in ACT_POLICIES:
            raise CliError(
                f"--task act has no {args.policy!r} policy (KitchenAct-v1 starts with its "
                "target in view): use --policy detector (kitchen-sim also: oracle, random)"
            )
        if args.target is not None:
            raise CliError("--task act takes --family (an action), not --target")
        env: KitchenReachEnv = KitchenActEnv(
            view_size=size, image=False, detector=detector, family=args.family
        )
        if args.motion != "privileged" and args.policy != "detector":
            raise CliError(f"--motion {args.motion} goes with --policy detector")
        # the skills' policies act on KitchenActEnv
        policy: Any = (
            DetectionSkillPolicy(args.motion)
            if args.policy == "detector"
            else ACT_POLICIES[args.policy]()
        )
    else:
        if args.family is not None:
            raise CliError("--family names an action: it goes with --task act")
        if args.motion != "privileged":
            raise CliError("--motion is how a held part moves: it goes with --task act")
        env_class = KitchenFindEnv if args.policy == "find" else KitchenReachEnv
        env = env_class(view_size=size, image=False, detector=detector, target=args.target)
        policy = POLICIES[args.policy]()
    frames: list[np.ndarray] | None = [] if args.video else None
    start = time.perf_counter()
    try:
        result = evaluate_policy(env, policy, args.episodes, args.seed, frames)
    finally:
        env.close()
    if args.out:
        record = {"task": args.task, "policy": args.policy, "detections": source}
        if args.task == "act" and args.policy == "detector":
            record["motion"] = args.motion
        record |= result
        dataset.write_json(args.out, record)
    if frames:
        from PIL import Image

        buf = io.BytesIO()
        if args.video.suffix.lower() == ".png":  # a filmstrip: six frames, first to last
            picks = np.linspace(0, len(frames) - 1, FILMSTRIP).round().astype(int)
            Image.fromarray(np.hstack([frames[i] for i in picks])).save(buf, format="PNG")
        else:
            images = [Image.fromarray(f) for f in frames[::2]]
            images[0].save(
                buf, format="GIF", save_all=True, append_images=images[1:], duration=80, loop=0
            )
        dataset.write_bytes(args.video, buf.getvalue())
    return (
        summary_table(result["summary"])
        + f"\n{args.policy} policy ({source}"
        + (f", motion {args.motion}" if args.task == "act" and args.policy == "detector" else "")
        + f"), {args.episodes} episodes from seed {args.seed} "
        f"({time.perf_counter() - start:.0f} s)"
    )


def cmd_reach_eval(args: argparse.Namespace) -> str:
    return reach_eval(args)


def cmd_demos(args: argparse.Namespace) -> str:
    from kitchen_sim.demos import DemoConfig, record_demos

    config = DemoConfig(
        args.episodes, args.seed, args.family, args.width, args.height, not args.no_images,
        args.noise,
    )  # fmt: skip
    try:
        record = record_demos(args.out, config)
    except (ImportError, ValueError, RuntimeError) as exc:
        raise CliError(str(exc)) from None
    return (
        f"{len(record['seeds'])} successful episodes (seeds {record['config']['seed']}.."
        f"{record['next_seed'] - 1}) in {args.out}, a LeRobot dataset"
    )


def cmd_benchmark(args: argparse.Namespace) -> str:
    from kitchen_sim import benchmark, dataset
    from kitchen_sim.generate import GenerateError, generate

    if args.track == "record":
        folders = {name: args.folder / name for name in benchmark.DETECTION_SPLITS}
        try:
            book = benchmark.record(folders)
        except (benchmark.VerifyError, FileNotFoundError) as exc:
            raise CliError(str(exc)) from None
        dataset.write_json(benchmark.CHECKSUMS, book)
        return f"{benchmark.CHECKSUMS}: {len(book['splits'])} splits, made with {book['made_with']}"
    if args.track == "protocol":
        return json.dumps(benchmark.protocol(), indent=1)
    if args.track == "act":
        spec, policy_args = args.policy, parse_policy_args(args.policy_arg)
        if args.lerobot_policy is not None:  # each task's policy there, or refused now
            from kitchen_sim.demos import pretrained_folder

            if policy_args:
                raise CliError("--policy-arg goes with --policy (a factory's arguments)")
            spec, policy_args = LEROBOT_POLICY, {"path": str(args.lerobot_policy)}

            try:
                for t in args.task or benchmark.TASKS:
                    benchmark.task(t)  # an unknown task is named as such first
                    pretrained_folder(args.lerobot_policy, t)
            except ValueError as exc:
                raise CliError(str(exc)) from None
        return benchmark_act(args, spec, policy_args, args.lerobot_policy)
    if args.track == "table":
        paths = [p for r in args.results for p in (sorted(r.glob("*.json")) if r.is_dir() else [r])]
        if not paths:
            raise CliError(f"no result files in {', '.join(map(str, args.results))}")
        try:
            table = benchmark.leaderboard([benchmark.read_result(p) for p in paths])
        except benchmark.ResultError as exc:
            raise CliError(str(exc)) from None
        if args.out:
            dataset.write_bytes(args.out, table.encode())
        return table.rstrip()
    lines = []
    for name in args.split or benchmark.DETECTION_SPLITS:
        config, folder = benchmark.DETECTION_SPLITS[name], args.out / name
        try:
            generate(
                folder,
                config,
                workers=args.workers,
                resume=folder.exists(),
                progress=not args.quiet,
            )
        except GenerateError as exc:
            raise CliError(str(exc)) from None
        lines.append(f"{folder}: {name}, {config.num_images} images")
    return "\n".join(lines)


def cmd_verify(args: argparse.Namespace) -> str:
    from kitchen_sim import benchmark

    folder: Path = args.folder
    if not folder.is_dir():
        raise CliError(f"{folder} is no folder; expected a benchmark split's, or one of them")
    if (folder / "annotations.json").is_file():
        folders = [folder]
    else:
        folders = [folder / n for n in benchmark.DETECTION_SPLITS if (folder / n).is_dir()]
        if not folders:
            raise CliError(
                f"{folder} holds no benchmark split (expected folders named "
                f"{', '.join(benchmark.DETECTION_SPLITS)}, as `kitchen-sim benchmark generate`)"
            )
    try:
        verdicts = [benchmark.verify(f) for f in folders]
    except benchmark.VerifyError as exc:
        raise CliError(str(exc)) from None
    report = "\n".join(line for v in verdicts for line in v.lines())
    differ = [v.split for v in verdicts if not v.identical]
    if differ:
        print(report)  # which images differ, then the one line
        raise CliError(f"{', '.join(differ)}: not benchmark {benchmark.VERSION}'s bytes")
    return report


COMMANDS = {
    "benchmark": cmd_benchmark,
    "verify": cmd_verify,
    "render": cmd_render,
    "generate": cmd_generate,
    "gallery": cmd_gallery,
    "stats": cmd_stats,
    "regenerate": cmd_regenerate,
    "depth": cmd_depth,
    "reach-eval": cmd_reach_eval,
    "demos": cmd_demos,
}


def run_commands(
    prog: str,
    parser: argparse.ArgumentParser,
    commands: dict[str, Any],
    argv: Sequence[str] | None,
    interrupted: str,
) -> int:
    """Parse `argv`, run the chosen command and print what it returns; a `CliError` becomes
    one line on stderr and exit status 2, Ctrl-C a hint and 130."""
    try:
        args = parser.parse_args(argv)
        print(commands[args.command](args))
    except CliError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted ({interrupted})", file=sys.stderr)
        return 130
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return run_commands(
        "kitchen-sim", get_parser(), COMMANDS, argv, "a generate run continues with --resume"
    )


if __name__ == "__main__":
    sys.exit(main())
