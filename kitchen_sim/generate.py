"""Parallel, resumable dataset generation.

Every image is a pure function of (split, base seed, index, size, render settings, label
thresholds, views per scene), so the output is the same whatever the number of workers or
the backend. With K views per scene, images K*s .. K*s + K-1 are views of scene s, built
once (`sampling.draw_view`: Baxter's base and head, the doors drawn again per view).

On disk, while a run is in progress::

    DIR/images/000123.png      written atomically
    DIR/.progress/config.json  the run's arguments (a resumed run must match them, and
                               draw the first done image's scene as it was drawn)
    DIR/.progress/000123.json  the image's labels and manifest row, written after its PNG

An image counts as done once its progress file exists, so a run killed at any moment
(`kill -9` included) resumes with no duplicate, missing or truncated image. When every
image is done, `manifest.jsonl` and then `annotations.json` are written atomically and
`.progress/` is removed: a dataset is complete exactly when `annotations.json` exists.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from kitchen_sim import dataset, sensor
from kitchen_sim.labels import LabelledFrame, LabelParams, render_labelled
from kitchen_sim.render import DATASET_RENDER, Renderer, RenderSettings
from kitchen_sim.scene.builder import Scene
from kitchen_sim.scene.sampling import draw_view
from kitchen_sim.scene.spec import SceneSpec, View

PROGRESS = ".progress"
# Dataset frames: shadows on, no multisampling (4x MSAA costs ~40% more on the CPU).


class GenerateError(Exception):
    """A user-facing problem with a generation request (bad arguments, unsafe output)."""


@dataclass(frozen=True)
class GenerateConfig:
    """What a dataset is made of; two runs with equal configs write identical datasets."""

    split: str
    num_images: int
    seed: int = 0
    width: int = 640
    height: int = 480
    render: RenderSettings = DATASET_RENDER
    labels: LabelParams = field(default_factory=LabelParams)
    # (knob, value) pairs that replace the split's Randomization ranges, e.g.
    # (("texture_probability", 0.8), ("exposure_stops", (-1.0, 1.0)))
    randomize: tuple[tuple[str, Any], ...] = ()
    # the share of the images that take `randomize`; the others are the split's own scenes
    randomize_share: float = 1.0
    # labelled views of each built scene (1: every image its own scene)
    views_per_scene: int = 1

    def __post_init__(self) -> None:
        split = dataset.split(self.split)  # raises for an unknown split
        try:
            split.randomization(0, self.randomize)
        except (TypeError, ValueError) as exc:
            raise GenerateError(str(exc)) from None
        if not 0 <= self.randomize_share <= 1:
            raise GenerateError(
                f"--randomize-share must be a number in [0, 1], got {self.randomize_share}"
            )
        if self.randomize_share < 1 and not self.randomize:
            raise GenerateError("--randomize-share goes with --randomize: the share that takes it")
        if self.views_per_scene < 1:
            raise GenerateError(f"--views-per-scene must be >= 1, got {self.views_per_scene}")
        if self.num_images <= 0:
            raise GenerateError(f"--num-images must be positive, got {self.num_images}")
        if self.num_images > dataset.SEEDS_PER_BASE:
            raise GenerateError(f"--num-images must be at most {dataset.SEEDS_PER_BASE}")
        if self.seed < 0:
            raise GenerateError(f"--seed must be >= 0, got {self.seed}")
        if self.width <= 0 or self.height <= 0:
            raise GenerateError(f"image size must be positive, got {self.width}x{self.height}")

    @property
    def scenes(self) -> int:
        """How many scenes (kitchens, rooms) the images are views of."""
        return -(-self.num_images // self.views_per_scene)

    def sample(self, index: int) -> SceneSpec:
        """The scene of image `index`."""
        split = dataset.split(self.split)
        scene = index // self.views_per_scene
        return split.sample(self.seed, scene, self.randomize, self.randomize_share)

    def view(self, scene: Scene, index: int) -> View | None:
        """Image `index`'s view of its built `scene`; None with one view per scene (the
        scene as sampled, as datasets were before views)."""
        if self.views_per_scene == 1:
            return None
        split = dataset.split(self.split)
        s, v = divmod(index, self.views_per_scene)
        rand = split.ranges(self.seed, s, self.randomize, self.randomize_share)
        return draw_view(scene, rand, v)

    def to_dict(self) -> dict[str, Any]:
        """As JSON holds it (tuples as lists), so a stored config compares equal."""
        return json.loads(json.dumps({**asdict(self), "render": self.render.to_dict()}))


# GenerateConfig fields added after datasets were written, with the value those datasets had
ADDED_FIELDS: dict[str, Any] = {"randomize": [], "randomize_share": 1.0, "views_per_scene": 1}


@dataclass
class Item:
    """One generated image and what goes with it."""

    index: int
    png: bytes
    annotations: list[dict[str, Any]]
    manifest: dict[str, Any]
    seconds: dict[str, float]


def file_name(index: int) -> str:
    return f"images/{index:06d}.png"


def render_scene(config: GenerateConfig, indices: Sequence[int]) -> list[Item]:
    """Sample and build the scene of images `indices` (views of one scene) once, then
    render and label each."""
    from kitchen_sim.scene.build import build

    t0 = time.perf_counter()
    spec = config.sample(indices[0])
    t1 = time.perf_counter()
    if config.views_per_scene == 1:
        return [item_from_spec(spec, config, index, t1 - t0)[0] for index in indices]
    scene = build(spec)
    shared = {
        "sample": (t1 - t0) / len(indices),
        "build": (time.perf_counter() - t1) / len(indices),
    }
    with Renderer(scene.model, config.width, config.height, config.render) as renderer:
        return [
            _label(scene, renderer, config, index, config.view(scene, index), dict(shared))[0]
            for index in indices
        ]


def row_config(row: dict[str, Any]) -> GenerateConfig:
    """The configuration a manifest row's image was generated with (its split, size,
    render settings and label thresholds): `item_from_spec` with it, the row's scene and
    its view re-creates the image's PNG bytes and labels exactly."""
    r = row["renderer"]
    return GenerateConfig(
        split=row["split"],
        num_images=row["index"] + 1,
        width=r["width"],
        height=r["height"],
        render=RenderSettings(**{k: r[k] for k in RenderSettings.__dataclass_fields__ if k in r}),
        labels=LabelParams(**row["label_params"]),
    )


def item_from_row(row: dict[str, Any]) -> tuple[Item, Scene, LabelledFrame]:
    """A manifest row's image re-created (`item_from_spec` with the row's own scene, view
    and configuration, `row_config`): its PNG bytes and labels exactly, with the scene and
    the labelled frame (depth, segmentation)."""
    seen = View.from_dict(row["view"]) if "view" in row else None
    return item_from_spec(
        SceneSpec.from_dict(row["scene"]), row_config(row), row["index"], view=seen
    )


def item_from_spec(
    spec: SceneSpec,
    config: GenerateConfig,
    index: int,
    sample_seconds: float = 0.0,
    view: View | None = None,
) -> tuple[Item, Scene, LabelledFrame]:
    """Build, render and label `spec` (seen as `view` has it, where given) as image `index`
    of a dataset made with `config` (what `generate` writes, and `kitchen-sim regenerate`
    re-creates). Also returns the scene and the labelled frame (depth, segmentation)."""
    from kitchen_sim.scene.build import build

    t1 = time.perf_counter()
    scene = build(spec)
    seconds = {"sample": sample_seconds, "build": time.perf_counter() - t1}
    with Renderer(scene.model, config.width, config.height, config.render) as renderer:
        item, frame = _label(scene, renderer, config, index, view, seconds)
    return item, scene, frame


def _label(
    scene: Scene,
    renderer: Renderer,
    config: GenerateConfig,
    index: int,
    view: View | None,
    seconds: dict[str, float],
) -> tuple[Item, LabelledFrame]:
    """Render and label `scene` as `view` has it (None: as sampled) as image `index`;
    `seconds` holds the time spent before, and gets the time of each stage here."""
    from PIL import Image

    from kitchen_sim.camera import camera_pose

    spec = scene.spec
    t2 = time.perf_counter()
    data = mujoco.MjData(scene.model)
    scene.reset(data, view)
    labelled = render_labelled(scene, data, renderer, config.labels)
    t3 = time.perf_counter()
    stream = [spec.seed, sensor.NOISE_STREAM] + ([] if view is None else [view.index])
    rgb = sensor.apply(labelled.frame.rgb, spec.sensor, np.random.default_rng(stream))
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    t4 = time.perf_counter()
    pose = camera_pose(scene.model, data, scene.camera)
    manifest = {
        "image_id": index + 1,
        "file_name": file_name(index),
        "split": config.split,
        "index": index,
        "seed": spec.seed,
        "room": spec.room,
        "layout": spec.layout,
        "palette": spec.style.palette.name,
        "camera": {
            **dataset.camera_record(labelled.frame.intrinsics, pose),
            "pitch_deg": spec.robot.camera.pitch_deg,
            "fovy_deg": spec.robot.camera.fovy_deg,
            "head_pan": spec.robot.head_pan if view is None else view.head_pan,
        },
        "joint_states": scene.joint_states if view is None else view.joint_states,
        "renderer": {
            "width": config.width,
            "height": config.height,
            **config.render.to_dict(),
            "mujoco_gl": os.environ.get("MUJOCO_GL", ""),
        },
        "label_params": config.labels.to_dict(),
        "scene": spec.to_dict(),
    }
    if view is not None:  # the scene as built, and how this image sees it
        manifest["view"] = view.to_dict()
    anns = [dataset.coco_annotation(0, index + 1, lb) for lb in labelled.labels]
    seconds = {**seconds, "render_label": t3 - t2, "encode": t4 - t3}
    return Item(index, buf.getvalue(), anns, manifest, seconds), labelled


# -- the run ------------------------------------------------------------------------------
@dataclass
class Report:
    """What a call of `generate` did."""

    done_before: int
    generated: int
    seconds: float
    stage_seconds: dict[str, float] = field(default_factory=dict)
    complete: bool = False

    @property
    def images_per_second(self) -> float:
        return self.generated / self.seconds if self.seconds > 0 else 0.0


def _prepare(out: Path, config: GenerateConfig, resume: bool, overwrite: bool) -> set[int]:
    """Check the output folder; return the indices already done."""
    progress = out / PROGRESS
    if out.exists() and not out.is_dir():
        raise GenerateError(f"output {str(out)!r} exists and is not a folder")
    entries = list(out.iterdir()) if out.is_dir() else []
    ours = (out / "annotations.json").is_file() or progress.is_dir()
    if entries and overwrite:
        if not ours:
            raise GenerateError(
                f"refusing to overwrite {str(out)!r}: it does not look like a kitchen-sim dataset"
            )
        shutil.rmtree(out)
        entries = []
    elif entries and not resume:
        raise GenerateError(
            f"output folder {str(out)!r} is not empty; pass --resume to continue it or "
            "--overwrite to replace it"
        )
    wanted = config.to_dict()
    if entries:
        if (out / "annotations.json").is_file() and not progress.is_dir():
            existing = {**ADDED_FIELDS, **dataset.read_annotations(out)["info"]["generate"]}
            if existing != wanted:
                raise GenerateError(f"{str(out)!r} holds a finished dataset of other arguments")
            return set(range(config.num_images))
        if not progress.is_dir():
            raise GenerateError(f"{str(out)!r} is not a kitchen-sim dataset; cannot resume it")
        existing = {**ADDED_FIELDS, **json.loads((progress / "config.json").read_text())}
        if existing != wanted:
            diff = sorted(k for k in wanted if wanted[k] != existing.get(k))
            raise GenerateError(
                f"cannot resume {str(out)!r}: it was started with other arguments "
                f"({', '.join(diff)})"
            )
    try:
        (out / "images").mkdir(parents=True, exist_ok=True)
        progress.mkdir(exist_ok=True)
    except OSError as exc:
        raise GenerateError(f"cannot write to {str(out)!r}: {exc.strerror}") from None
    dataset.write_json(progress / "config.json", wanted)
    for stale in [*out.glob("images/.*.tmp"), *progress.glob(".*.tmp")]:
        stale.unlink()  # left by a killed run: an atomic write that never finished
    done = set()
    for part in progress.glob("[0-9]*.json"):
        index = int(part.stem)
        if index < config.num_images and (out / file_name(index)).is_file():
            done.add(index)
    if done and not _draws_as_before(out, config, min(done)):
        raise GenerateError(
            f"cannot resume {str(out)!r}: this kitchen_sim draws image {min(done)}'s scene "
            "differently from the version that started it; pass --overwrite to start again"
        )
    return done


def _draws_as_before(out: Path, config: GenerateConfig, index: int) -> bool:
    """Whether image `index`'s scene and view, as drawn now, are the ones its progress file
    holds (a dataset resumed under another version of the samplers would mix two)."""
    from kitchen_sim.scene.build import build

    written = json.loads((out / PROGRESS / f"{index:06d}.json").read_text())["manifest"]
    spec = config.sample(index)
    if written["scene"] != _as_json(spec.to_dict()):
        return False
    view = config.view(build(spec), index) if "view" in written else None
    return view is None or bool(written["view"] == _as_json(view.to_dict()))


def _as_json(value: Any) -> Any:
    return json.loads(json.dumps(value))


def _save(out: Path, item: Item) -> None:
    dataset.write_bytes(out / file_name(item.index), item.png)
    part = {"annotations": item.annotations, "manifest": item.manifest}
    dataset.write_json(out / PROGRESS / f"{item.index:06d}.json", part)


def _finish(out: Path, config: GenerateConfig) -> None:
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    rows: list[dict[str, Any]] = []
    for index in range(config.num_images):
        part = json.loads((out / PROGRESS / f"{index:06d}.json").read_text())
        row = part["manifest"]
        images.append(
            dataset.coco_image(
                index + 1,
                row["file_name"],
                config.width,
                config.height,
                seed=row["seed"],
                room=row["room"],
                camera={k: row["camera"][k] for k in dataset.CAMERA_KEYS},
            )
        )
        for ann in part["annotations"]:
            annotations.append({**ann, "id": len(annotations) + 1})
        rows.append(row)
    dataset.write_jsonl(out / "manifest.jsonl", rows)
    info = {
        "description": f"DFSU Kitchen {config.split}",
        "split": config.split,
        "generate": config.to_dict(),
        "randomization": dataset.split(config.split).randomization_info(
            config.randomize, config.randomize_share
        ),
    }
    dataset.write_json(out / "annotations.json", dataset.coco_document(images, annotations, info))
    shutil.rmtree(out / PROGRESS)


# a backend renders each list of image indices (the views to do of one scene) with
# `render_scene`, with up to `workers` scenes at once, and yields their items
Backend = Callable[[GenerateConfig, list[list[int]], int], Iterator[Item]]


def _local(config: GenerateConfig, todo: list[list[int]], workers: int) -> Iterator[Item]:
    if workers == 1:
        for indices in todo:
            yield from render_scene(config, indices)
        return
    # spawn, not fork: each worker makes its own OpenGL context
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        pending: set[Future[list[Item]]] = set()
        queue = iter(todo)
        try:
            while True:
                while len(pending) < 2 * workers:
                    views = next(queue, None)
                    if views is None:
                        break
                    pending.add(pool.submit(render_scene, config, views))
                if not pending:
                    return
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield from future.result()
        finally:
            for future in pending:
                future.cancel()


def _ray(config: GenerateConfig, todo: list[list[int]], workers: int) -> Iterator[Item]:
    try:
        import ray
    except ImportError:
        raise GenerateError("the ray backend needs Ray: pip install 'dfsu-kitchen[ray]'") from None
    started = not ray.is_initialized()
    if started:
        ray.init(
            address=os.environ.get("RAY_ADDRESS"),
            num_cpus=workers,
            include_dashboard=False,
            log_to_driver=False,
        )
    remote = ray.remote(num_cpus=1)(render_scene)
    pending: list[Any] = []
    queue = iter(todo)
    try:
        while True:
            while len(pending) < 2 * workers:
                indices = next(queue, None)
                if indices is None:
                    break
                pending.append(remote.remote(config, indices))
            if not pending:
                return
            finished, pending = ray.wait(pending, num_returns=1)
            for ref in finished:
                yield from ray.get(ref)
    finally:
        for ref in pending:
            ray.cancel(ref)
        if started:
            ray.shutdown()


BACKENDS: dict[str, Backend] = {"local": _local, "ray": _ray}


def generate(
    out: Path,
    config: GenerateConfig,
    *,
    workers: int = 1,
    backend: str = "local",
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    on_item: Callable[[Item], None] | None = None,
) -> Report:
    """Generate (or finish) the dataset `config` describes in the folder `out`.

    Raises:
        GenerateError: for an unsafe or inconsistent output folder or bad arguments.
    """
    if workers < 1:
        raise GenerateError(f"--workers must be >= 1, got {workers}")
    if backend not in BACKENDS:
        raise GenerateError(f"unknown backend {backend!r}; expected one of: local, ray")
    out = Path(out)
    done = _prepare(out, config, resume, overwrite)
    report = Report(done_before=len(done), generated=0, seconds=0.0)
    if (out / "annotations.json").is_file() and not (out / PROGRESS).is_dir():
        report.complete = True
        return report
    todo: dict[int, list[int]] = {}  # scene -> its views still to do
    for i in range(config.num_images):
        if i not in done:
            todo.setdefault(i // config.views_per_scene, []).append(i)
    start = time.perf_counter()
    bar = _bar(config.num_images, len(done), config.split, progress)
    try:
        for item in BACKENDS[backend](config, list(todo.values()), workers):
            t = time.perf_counter()
            _save(out, item)
            item.seconds["write"] = time.perf_counter() - t
            for key, value in item.seconds.items():
                report.stage_seconds[key] = report.stage_seconds.get(key, 0.0) + value
            report.generated += 1
            bar.update(1)
            if on_item is not None:
                on_item(item)
    finally:
        bar.close()
        report.seconds = time.perf_counter() - start
    _finish(out, config)
    report.complete = True
    return report


class _NoBar:
    def update(self, n: int) -> None: ...

    def close(self) -> None: ...


def _bar(total: int, initial: int, name: str, show: bool) -> Any:
    if not show:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="img", desc=name, dynamic_ncols=True)


# -- depth, re-rendered -------------------------------------------------------------------
def _row_depth(row: dict[str, Any], png: bytes) -> np.ndarray | None:
    """The depth of a manifest row's image, re-rendered as `kitchen-sim regenerate` does
    (`item_from_row`); None where the render does not re-create the image's recorded PNG
    bytes `png`."""
    item, _, labelled = item_from_row(row)
    return labelled.frame.depth if item.png == png else None


def add_depth(folder: Path, *, workers: int = 1, progress: bool = True) -> int:
    """Give every image of the finished dataset `folder` its depth (`dataset.write_depth`:
    `depth/NAME.png`), what Baxter's head camera measures, re-rendered from the manifest;
    returns how many were written. Images that already have it are left (a stopped run
    resumes). Each render must re-create its image's PNG bytes exactly, or its depth would
    not be that image's: `GenerateError` naming the first that does not (another MuJoCo,
    renderer or GL backend than the one that generated the dataset)."""
    if workers < 1:
        raise GenerateError(f"--workers must be >= 1, got {workers}")
    folder = Path(folder)
    try:
        dataset.read_annotations(folder)
        rows = dataset.read_manifest(folder)
    except FileNotFoundError as exc:
        raise GenerateError(str(exc)) from None
    todo = [r for r in rows if not dataset.depth_path(folder, r["file_name"]).is_file()]
    bar = _bar(len(rows), len(rows) - len(todo), f"{folder.name} depth", progress)
    pool = ProcessPoolExecutor(workers, mp_context=get_context("spawn")) if workers > 1 else None
    try:
        pngs = [(folder / r["file_name"]).read_bytes() for r in todo]
        depths = map(_row_depth, todo, pngs) if pool is None else pool.map(_row_depth, todo, pngs)
        for row, depth in zip(todo, depths, strict=True):
            if depth is None:
                made = row["renderer"].get("mujoco_gl") or "another"
                raise GenerateError(
                    f"{folder}: image {row['file_name']} does not re-render as recorded, so its "
                    f"depth would not be this image's (it was made with MUJOCO_GL={made}; "
                    "another MuJoCo or GL backend draws other pixels)"
                )
            dataset.write_depth(folder, row["file_name"], depth)
            bar.update(1)
    finally:
        bar.close()
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return len(todo)
