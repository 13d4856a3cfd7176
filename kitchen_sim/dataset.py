"""The dataset format on disk (ARCHITECTURE.md): COCO `annotations.json`, `images/` and
`manifest.jsonl`, and the box conversions that the contract rests on.

Boxes in memory are `xyxy` floats with the origin at the top-left corner of the top-left
pixel; COCO files hold `[x, y, w, h]` with the same origin. Each annotation's `area` is its
visible pixel count (the segment area, as in COCO), and carries the extra fields
`visibility`, `full_bbox` (COCO `xywh`), `truncated`, `instance_id`, `fixture` and `part`,
and, where the area's fixture moves, `motion` (`kitchen_sim.motion`: type, axis and origin
in the camera's optical frame, state, range and the moving part's diagonal); each image
record carries its `camera`
(`camera_record`: intrinsics and pose). A dataset may also hold each image's depth
(`depth/`, `kitchen-sim depth`: what Baxter's head camera measures, re-rendered from the
manifest). Every write is atomic: a file appears complete or not at all.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kitchen_sim.camera import CameraPose, Intrinsics
from kitchen_sim.labels import AreaLabel
from kitchen_sim.ontology import coco_categories
from kitchen_sim.scene.spec import CLOSE_VIEW, PHOTO_VIEW, Randomization, SceneSpec

FORMAT_VERSION = 2  # 2: each image's `camera`, each moving area's `motion`


def _file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def xyxy_to_xywh(box: Sequence[float]) -> list[float]:
    x0, y0, x1, y1 = (float(v) for v in box)
    return [x0, y0, x1 - x0, y1 - y0]


def xywh_to_xyxy(box: Sequence[float]) -> list[float]:
    x, y, w, h = (float(v) for v in box)
    return [x, y, x + w, y + h]


def coco_image(
    image_id: int, file_name: str, width: int, height: int, **extra: Any
) -> dict[str, Any]:
    return {"id": image_id, "file_name": file_name, "width": width, "height": height, **extra}


CAMERA_KEYS = ("fx", "fy", "cx", "cy", "position", "rotation")  # `camera_record`'s


def camera_record(intrinsics: Intrinsics, pose: CameraPose) -> dict[str, Any]:
    """An image's camera, as its COCO record and manifest row hold it: pinhole intrinsics
    (pixels) and the optical frame's pose in the world (`rotation`: optical -> world, rows;
    OpenCV's axes, x right, y down, z forward), the frame of the annotations' `motion`."""
    return {
        "fx": intrinsics.fx,
        "fy": intrinsics.fy,
        "cx": intrinsics.cx,
        "cy": intrinsics.cy,
        "position": pose.position.tolist(),
        "rotation": pose.rotation.tolist(),
    }


def coco_annotation(ann_id: int, image_id: int, label: AreaLabel) -> dict[str, Any]:
    motion = {} if label.motion is None else {"motion": label.motion.to_dict()}
    return {
        "id": ann_id,
        "image_id": image_id,
        "category_id": label.category_id,
        "bbox": xyxy_to_xywh(label.bbox),
        "area": float(label.pixels),
        "iscrowd": 0,
        "visibility": label.visibility,
        "full_bbox": xyxy_to_xywh(label.full_bbox),
        "truncated": label.truncated,
        "instance_id": label.instance_id,
        "fixture": label.fixture,
        "part": label.part,
        **motion,
    }


def coco_document(
    images: Sequence[dict[str, Any]], annotations: Sequence[dict[str, Any]], info: dict[str, Any]
) -> dict[str, Any]:
    """A whole COCO file; `info` records how the labels were made (thresholds, renderer)."""
    return {
        "info": {"format_version": FORMAT_VERSION, **info},
        "images": list(images),
        "annotations": list(annotations),
        "categories": coco_categories(),
    }


def _atomic(path: Path, write: Any) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _file_mode())  # mkstemp makes 0600 files; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: Path, obj: Any) -> None:
    """Write JSON atomically."""
    _atomic(path, lambda f: f.write(json.dumps(obj, indent=1).encode()))


def write_bytes(path: Path, data: bytes) -> None:
    """Write bytes atomically."""
    _atomic(path, lambda f: f.write(data))


def write_jsonl(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    """Write JSON lines atomically."""
    _atomic(path, lambda f: f.writelines((json.dumps(r) + "\n").encode() for r in rows))


# -- depth --------------------------------------------------------------------------------
DEPTH_FOLDER = "depth"  # beside images/: one 16-bit PNG each, millimetres, 0 = nothing seen


def depth_path(folder: Path, file_name: str) -> Path:
    """Where the depth of the image `file_name` (`images/NAME.png`) lies in `folder`."""
    return Path(folder) / DEPTH_FOLDER / Path(file_name).name


def write_depth(folder: Path, file_name: str, depth: np.ndarray) -> None:
    """Write an image's depth (`[H, W]` metres, non-finite where nothing is seen) as a
    16-bit PNG of millimetres (0 where nothing is seen or beyond 65.5 m), atomically."""
    import io

    from PIL import Image

    mm = np.where(np.isfinite(depth), np.rint(np.asarray(depth, np.float64) * 1000), 0)
    mm = np.where((mm > 0) & (mm < 65536), mm, 0).astype(np.uint16)
    buf = io.BytesIO()
    Image.fromarray(mm).save(buf, format="PNG")
    write_bytes(depth_path(folder, file_name), buf.getvalue())


def read_depth(folder: Path, file_name: str) -> np.ndarray:
    """An image's depth as `write_depth` wrote it: `[H, W]` float32 metres, inf where
    nothing is seen."""
    from PIL import Image

    with Image.open(depth_path(folder, file_name)) as im:
        mm = np.asarray(im).astype(np.float32)
    return np.where(mm > 0, mm / 1000, np.inf).astype(np.float32)


def has_depth(folder: Path, images: Sequence[dict[str, Any]]) -> bool:
    """Whether every one of the COCO `images` has its depth in `folder`."""
    return bool(images) and all(depth_path(folder, im["file_name"]).is_file() for im in images)


# -- splits -------------------------------------------------------------------------------
TRAIN_PALETTES = (
    "white-shaker",
    "oak",
    "walnut",
    "graphite",
    "sage",
    "navy",
    "cream",
    "red-lacquer",
)
TEST_PALETTES = ("birch", "teal")  # kitchen-test holds these palettes out of training
TRAIN_LAYOUTS = ("straight", "L", "U", "island")
TEST_LAYOUTS = ("straight", "L", "U", "island", "galley")  # galley: never seen in training
SEEDS_PER_BASE = 1_000_000  # images a split can hold for one base seed


Overrides = Sequence[tuple[str, Any]]  # (Randomization knob, value) pairs
# appearance aimed at transfer to real photos: library textures and a real camera's flaws
TRANSFER: tuple[tuple[str, Any], ...] = (
    ("texture_probability", 0.8),
    ("exposure_stops", (-1.0, 0.7)),
    ("white_balance", (0.0, 0.15)),
    ("sensor_noise", (0.0, 6.0)),
    ("blur_sigma", (0.0, 1.0)),
    ("jpeg_quality", (40.0, 95.0)),
)


def override(rand: Randomization, overrides: Overrides) -> Randomization:
    """`rand` with some knobs replaced; each value takes the form of the knob's own (a
    number, or a (low, high) pair). `ValueError` names the knobs for an unknown one, and the
    expected form for a wrong value."""
    knobs = {f.name: getattr(rand, f.name) for f in dataclasses.fields(rand)}
    changes: dict[str, Any] = {}
    for name, value in overrides:
        if name not in knobs:
            raise ValueError(f"unknown randomization knob {name!r}; knobs: {sorted(knobs)}")
        current = knobs[name]
        form = "a (low, high) pair" if isinstance(current, tuple) else "a number"
        try:
            if isinstance(current, tuple):
                low, high = (type(current[0])(v) for v in value)
                if low > high:
                    raise ValueError
                changes[name] = (low, high)
            else:
                changes[name] = type(current)(value)
                if name.endswith("probability") and not 0 <= changes[name] <= 1:
                    form = "a probability in [0, 1]"
                    raise ValueError
        except (TypeError, ValueError):
            raise ValueError(f"randomization knob {name} takes {form}, got {value!r}") from None
    return dataclasses.replace(rand, **changes)


@dataclass(frozen=True)
class Split:
    """A named dataset split: which rooms, palettes and layouts it draws, and its seeds.

    Scene seeds are `seed_offset + base_seed * SEEDS_PER_BASE + index`; the offsets keep the
    splits' seeds disjoint for any base seed. With `close_every` = n, every n-th image is a
    close view (`CLOSE_VIEW`: Baxter at the counter, about to act), the others are drawn
    from the default `Randomization`, of which a `photo_view_probability` share (drawn from
    the scene seed's own stream) take `PHOTO_VIEW`'s camera ranges.
    """

    name: str
    rooms: tuple[str, ...]
    palettes: tuple[str, ...]
    layouts: tuple[str, ...]
    seed_offset: int
    default_images: int
    close_every: int = 0

    def scene_seed(self, base_seed: int, index: int) -> int:
        if not 0 <= index < SEEDS_PER_BASE:
            raise ValueError(f"image index must be in [0, {SEEDS_PER_BASE}), got {index}")
        return self.seed_offset + base_seed * SEEDS_PER_BASE + index

    def randomization(self, index: int, overrides: Overrides = ()) -> Randomization:
        """The ranges image `index` is drawn from, with `overrides` ((knob, value) pairs)
        replacing the split's own (`ValueError` for an unknown knob or a value of the
        wrong form)."""
        return override(CLOSE_VIEW if self.close(index) else Randomization(), overrides)

    def close(self, index: int) -> bool:
        """Whether image `index` is a close view."""
        return bool(self.close_every) and index % self.close_every == self.close_every - 1

    def randomization_info(self, overrides: Overrides = (), share: float = 1.0) -> dict[str, Any]:
        """What the dataset records of its randomisation (`share`: of the images that take
        the overrides)."""
        info: dict[str, Any] = {"default": override(Randomization(), overrides).to_dict()}
        if self.close_every:
            close = override(CLOSE_VIEW, overrides).to_dict()
            info |= {"close_view": close, "close_every": self.close_every}
        if info["default"]["photo_view_probability"]:
            info["photo_view"] = PHOTO_VIEW
        if overrides:
            info["overrides"] = dict(overrides)
            info["overrides_share"] = share
        return info

    def ranges(
        self, base_seed: int, index: int, overrides: Overrides = (), share: float = 1.0
    ) -> Randomization:
        """The ranges scene `index` is drawn from: `randomization`'s, the `overrides`
        where the scene takes them (`sample`), `PHOTO_VIEW`'s camera where it is a photo."""
        from kitchen_sim.scene.sampling import photo_view, takes_overrides

        seed = self.scene_seed(base_seed, index)
        if not takes_overrides(seed, share):
            overrides = ()
        rand = self.randomization(index, overrides)
        if not self.close(index) and photo_view(seed, rand.photo_view_probability):
            rand = override(rand, tuple(PHOTO_VIEW.items()))
        return rand

    def sample(
        self, base_seed: int, index: int, overrides: Overrides = (), share: float = 1.0
    ) -> SceneSpec:
        """The scene of image `index` (rooms take turns, so indoor-test is balanced). With
        `share` < 1, only that share of the images (drawn from each scene seed's own
        stream) take the `overrides`; the others are the split's own, the same scenes that
        a dataset without overrides holds."""
        from kitchen_sim.scene import ROOMS
        from kitchen_sim.scene.styles import palette

        seed = self.scene_seed(base_seed, index)
        room = self.rooms[index % len(self.rooms)]
        palettes = [palette(p) for p in self.palettes]
        rand = self.ranges(base_seed, index, overrides, share)
        if room == "kitchen":
            return ROOMS[room](seed, layouts=self.layouts, palettes=palettes, rand=rand)
        return ROOMS[room](seed, palettes=palettes, rand=rand)


_ALL = TRAIN_PALETTES + TEST_PALETTES
SPLITS: dict[str, Split] = {
    s.name: s
    for s in (
        Split("kitchen-train", ("kitchen",), TRAIN_PALETTES, TRAIN_LAYOUTS, 0, 540, 3),
        Split("kitchen-test", ("kitchen",), TEST_PALETTES, TEST_LAYOUTS, 1 << 40, 60, 3),
        Split(
            "indoor-test", ("office", "living_room", "bedroom", "bathroom"), _ALL, (), 1 << 41, 100
        ),
    )
}


def split(name: str) -> Split:
    if name not in SPLITS:
        raise ValueError(f"unknown split {name!r}; expected one of: {', '.join(SPLITS)}")
    return SPLITS[name]


# -- reading ------------------------------------------------------------------------------
def read_manifest(folder: Path) -> list[dict[str, Any]]:
    """The manifest rows of a dataset, in image order."""
    path = Path(folder) / "manifest.jsonl"
    if not path.is_file():
        raise FileNotFoundError(f"{folder} has no manifest.jsonl: not a complete dataset")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def read_annotations(folder: Path) -> dict[str, Any]:
    path = Path(folder) / "annotations.json"
    if not path.is_file():
        raise FileNotFoundError(
            f"{folder} has no annotations.json: not a dataset, or its generation has not "
            "finished (run `kitchen-sim generate ... --resume`)"
        )
    return json.loads(path.read_text())
