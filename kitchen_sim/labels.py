"""Automatic labels: for every functional area, its visible box, full box, visibility and,
where its fixture moves, its motion (`kitchen_sim.motion`).

- visible ("tight") box: the extent of the area's pixels in the segmentation;
- full box: the projection of the area's geometry (surface points of its primitives, vertices
  of its meshes), clipped to the image, with `truncated` set where it leaves the image or
  passes behind the camera;
- visibility: visible pixels / pixels the area covers when it is drawn alone (walls, doors,
  the robot and other areas taken away).

Areas below `LabelParams.min_pixels` visible pixels or `min_visibility` are not labelled.
Boxes are `xyxy` in pixels with the origin at the top-left corner of the top-left pixel:
pixel columns 3..5 give x0 = 3, x1 = 6.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from kitchen_sim.camera import project
from kitchen_sim.motion import Motion, area_motion
from kitchen_sim.render import Frame, Renderer
from kitchen_sim.scene.builder import FunctionalArea, Scene

Box = tuple[float, float, float, float]


@dataclass(frozen=True)
class LabelParams:
    """Thresholds that decide which areas get labels; recorded with every label set."""

    min_pixels: int = 20
    min_visibility: float = 0.2

    def __post_init__(self) -> None:
        if self.min_pixels < 1 or not 0.0 <= self.min_visibility <= 1.0:
            raise ValueError("min_pixels must be >= 1 and min_visibility in [0, 1]")

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class AreaLabel:
    """The label of one visible functional area (boxes `xyxy`, pixels)."""

    instance_id: int
    category_id: int
    fixture: str
    part: str
    bbox: Box
    full_bbox: Box
    truncated: bool
    visibility: float
    pixels: int
    motion: Motion | None = None  # how its fixture moves, in the camera's optical frame


def _sphere_dirs(n: int = 160) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)


_DIRS = _sphere_dirs()
_CIRCLE = np.stack([np.cos(a := np.linspace(0, 2 * np.pi, 72, endpoint=False)), np.sin(a)], 1)


def geom_surface_points(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    """Points `[N, 3]` in the geom's frame whose convex hull is the geom (exact for boxes and
    meshes, dense samples of the silhouette-making surface for round primitives)."""
    t = model.geom_type[geom_id]
    size = model.geom_size[geom_id]
    G = mujoco.mjtGeom
    if t == G.mjGEOM_BOX:
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return corners * size
    if t == G.mjGEOM_SPHERE:
        return _DIRS * size[0]
    if t == G.mjGEOM_ELLIPSOID:
        return _DIRS * size
    if t == G.mjGEOM_CAPSULE:
        ends = np.array([0, 0, size[1]])
        return np.vstack([_DIRS * size[0] + ends, _DIRS * size[0] - ends])
    if t == G.mjGEOM_CYLINDER:
        ring = np.hstack([_CIRCLE * size[0], np.zeros((len(_CIRCLE), 1))])
        lift = np.array([0.0, 0.0, size[1]])
        return np.vstack([ring + lift, ring - lift])
    if t == G.mjGEOM_MESH:
        mesh = model.geom_dataid[geom_id]
        adr, n = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        return np.asarray(model.mesh_vert[adr : adr + n], dtype=np.float64)
    raise ValueError(f"geom {geom_id} has type {t}, which cannot be a functional part")


class AreaIndex:
    """Maps a scene's geoms to its functional areas, and holds their surface points."""

    def __init__(self, scene: Scene) -> None:
        model = scene.model
        self.areas = scene.areas
        self.lookup = np.full(model.ngeom + 1, -1, dtype=np.int32)  # [-1] for "no geom"
        self.geom_ids: list[np.ndarray] = []
        self.points: list[list[np.ndarray]] = []
        for k, area in enumerate(scene.areas):
            ids = np.array([model.geom(g).id for g in area.geoms])
            self.lookup[ids] = k
            self.geom_ids.append(ids)
            self.points.append([geom_surface_points(model, int(i)) for i in ids])

    def area_of_pixels(self, segmentation: np.ndarray) -> np.ndarray:
        """`[H, W]` area index per pixel, -1 where no functional area is seen."""
        return self.lookup[segmentation]

    def world_points(self, data: mujoco.MjData, k: int) -> np.ndarray:
        out = []
        for gid, pts in zip(self.geom_ids[k], self.points[k], strict=True):
            rot = data.geom_xmat[gid].reshape(3, 3)
            out.append(pts @ rot.T + data.geom_xpos[gid])
        return np.vstack(out)


@functools.lru_cache(maxsize=8)
def area_index(scene: Scene) -> AreaIndex:
    """The `AreaIndex` of a scene, cached for the last few scenes (scenes hash by identity)."""
    return AreaIndex(scene)


def _pixel_boxes(area_map: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel counts `[n]` and boxes `[n, 4]` (xyxy, pixel-corner origin) of each area index."""
    rows, cols = np.nonzero(area_map >= 0)
    k = area_map[rows, cols]
    counts = np.bincount(k, minlength=n)
    boxes = np.zeros((n, 4))
    if len(k):
        boxes[:, 0] = np.inf
        boxes[:, 1] = np.inf
        boxes[:, 2] = -np.inf
        boxes[:, 3] = -np.inf
        np.minimum.at(boxes[:, 0], k, cols)
        np.minimum.at(boxes[:, 1], k, rows)
        np.maximum.at(boxes[:, 2], k, cols + 1)
        np.maximum.at(boxes[:, 3], k, rows + 1)
    return counts, boxes


def full_box(index: AreaIndex, data: mujoco.MjData, frame: Frame, k: int) -> tuple[Box, bool]:
    """Projected box of area `k`, clipped to the image, and whether it was truncated."""
    uv, z = project(index.world_points(data, k), frame.pose, frame.intrinsics)
    w, h = frame.intrinsics.width, frame.intrinsics.height
    front = z > 1e-3
    behind = not front.all()
    uv = uv[front]
    if not len(uv):
        return (0.0, 0.0, 0.0, 0.0), True
    x0, y0 = uv.min(axis=0)
    x1, y1 = uv.max(axis=0)
    truncated = behind or x0 < 0 or y0 < 0 or x1 > w or y1 > h
    clipped = (
        float(np.clip(x0, 0, w)),
        float(np.clip(y0, 0, h)),
        float(np.clip(x1, 0, w)),
        float(np.clip(y1, 0, h)),
    )
    return clipped, bool(truncated)


def label_frame(
    scene: Scene,
    data: mujoco.MjData,
    frame: Frame,
    renderer: Renderer,
    camera: str | int,
    params: LabelParams = LabelParams(),
) -> list[AreaLabel]:
    """Label the functional areas seen in `frame` (rendered by `renderer` from `camera`).

    Visibility compares each area's visible pixels with its pixels when nothing else is
    drawn: one render with only functional areas, and, for areas that another area's pixels
    might hide there, one render of the area alone.
    """
    index = area_index(scene)
    n = len(scene.areas)
    counts, boxes = _pixel_boxes(index.area_of_pixels(frame.segmentation), n)
    alone_map = index.area_of_pixels(renderer.area_segmentation(data, camera))
    alone, _ = _pixel_boxes(alone_map, n)
    labels = []
    for k in np.nonzero(counts >= params.min_pixels)[0]:
        full, truncated = full_box(index, data, frame, int(k))
        x0, y0 = int(full[0]), int(full[1])
        x1, y1 = int(np.ceil(full[2])), int(np.ceil(full[3]))
        window = alone_map[y0:y1, x0:x1]
        if ((window >= 0) & (window != k)).any():  # another area may hide part of it
            isolated = renderer.isolated_segmentation(data, camera, index.geom_ids[k])
            alone[k] = int(np.isin(isolated, index.geom_ids[k]).sum())
        visibility = min(1.0, counts[k] / max(alone[k], 1))
        if visibility < params.min_visibility:
            continue
        area: FunctionalArea = scene.areas[k]
        motion = area_motion(scene.model, data, index.geom_ids[k])
        labels.append(
            AreaLabel(
                instance_id=area.instance_id,
                category_id=area.category_id,
                fixture=area.fixture,
                part=area.part,
                bbox=tuple(float(v) for v in boxes[k]),  # type: ignore[arg-type]
                full_bbox=full,
                truncated=truncated,
                visibility=round(float(visibility), 4),
                pixels=int(counts[k]),
                motion=None if motion is None else motion.to_camera(frame.pose),
            )
        )
    return labels


@dataclass(frozen=True)
class LabelledFrame:
    """A rendered view and the labels of the functional areas it shows."""

    frame: Frame
    labels: list[AreaLabel]
    params: LabelParams


def render_labelled(
    scene: Scene,
    data: mujoco.MjData,
    renderer: Renderer,
    params: LabelParams = LabelParams(),
    camera: str | None = None,
) -> LabelledFrame:
    """Render RGB, depth and segmentation from `camera` (default: Baxter's head) and label it."""
    cam = camera or scene.camera
    frame = renderer.frame(data, cam)
    return LabelledFrame(frame, label_frame(scene, data, frame, renderer, cam, params), params)
