"""How a functional area's fixture moves: the motion labels of every area whose fixture has
a hinge or slide (door, drawer, flap, stove knob, faucet lever, switch rocker).

Every fixture joint is built shut at 0 and fully open at its range's other end
(`SceneBuilder.joint`), so one convention serves them all: the axis is oriented so that
opening (turning on, for knobs, faucets and switches) is positive, a right-hand rotation
about it or travel along it, and `state` is how far open the joint is, 0 shut to 1 at the
range's end. Labels are in the camera's optical frame (OpenCV's: x right, y down, z
forward), as OPD (Jiang et al., ECCV 2022) labels openable parts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from kitchen_sim.camera import CameraPose

HINGE, SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
MOTION_TYPES = ("rotation", "translation")
Vector = tuple[float, float, float]


def joint_body(model: mujoco.MjModel, geoms: Sequence[int] | np.ndarray) -> int | None:
    """The body of an area's fixture joint: the nearest ancestor with a hinge or slide of
    any of the area's geoms (a faucet's spout is fixed; its lever moves)."""
    for g in geoms:
        body = moving_ancestor(model, int(model.geom_bodyid[g]))
        if body is not None:
            return body
    return None


def moving_ancestor(model: mujoco.MjModel, body: int) -> int | None:
    """`body` or its nearest ancestor whose joint is a hinge or slide, if any."""
    while body > 0:
        n, adr = model.body_jntnum[body], model.body_jntadr[body]
        if n and int(model.jnt_type[adr]) in (HINGE, SLIDE):
            return body
        body = int(model.body_parentid[body])
    return None


@dataclass(frozen=True)
class Motion:
    """How an area's fixture moves, in the world frame.

    Attributes:
        type: "rotation" (a hinge) or "translation" (a slide).
        axis: unit vector, oriented so that opening is positive.
        origin: a point on a rotation's axis (metres; the hinge's anchor), None for a
            translation.
        state: how far open now, 0 shut to 1 at the range's end.
        range: the joint's travel from shut to fully open (radians or metres).
        diagonal: the size of the part that moves (the door, the drawer, the knob: every
            geom the joint carries), the diagonal of its box in its own frame (metres), as
            OPD scales its origin threshold.
    """

    type: str
    axis: Vector
    origin: Vector | None
    state: float
    range: float
    diagonal: float

    def to_camera(self, pose: CameraPose) -> Motion:
        """This motion in the optical frame of the camera at `pose` (optical -> world)."""
        axis = _vector(np.asarray(self.axis) @ pose.rotation)
        origin = (
            None
            if self.origin is None
            else _vector(pose.world_to_camera(np.array([self.origin]))[0])
        )
        return Motion(self.type, axis, origin, self.state, self.range, self.diagonal)

    def to_dict(self) -> dict[str, Any]:
        """The COCO annotation's `motion` object (no `origin` for a translation)."""
        out: dict[str, Any] = {"type": self.type, "axis": [_round(v) for v in self.axis]}
        if self.origin is not None:
            out["origin"] = [_round(v) for v in self.origin]
        out["state"] = _round(self.state)
        out["range"] = _round(self.range)
        out["diagonal"] = _round(self.diagonal)
        return out


def _round(v: float) -> float:
    return round(v, 6) + 0.0  # to the micron or microradian; no -0.0


def _vector(v: np.ndarray) -> Vector:
    x, y, z = (float(c) for c in v)
    return (x, y, z)


def area_motion(
    model: mujoco.MjModel, data: mujoco.MjData, geoms: Sequence[int] | np.ndarray
) -> Motion | None:
    """The motion of the area made of `geoms` (ids), or None where its fixture has no
    hinge or slide (outlets, counters, objects, furniture)."""
    body = joint_body(model, geoms)
    if body is None:
        return None
    joint = int(model.body_jntadr[body])
    lo, hi = (float(v) for v in model.jnt_range[joint])
    open_to = hi if abs(hi) >= abs(lo) else lo  # the range's end that is not shut (0)
    opens = 1.0 if open_to > 0 else -1.0
    q = float(data.qpos[model.jnt_qposadr[joint]])
    axis = opens * data.xaxis[joint]
    rotation = int(model.jnt_type[joint]) == HINGE
    return Motion(
        type="rotation" if rotation else "translation",
        axis=_vector(axis / max(float(np.linalg.norm(axis)), 1e-12)),
        origin=_vector(data.xanchor[joint]) if rotation else None,
        state=float(np.clip(q / open_to, 0.0, 1.0)) if open_to else 0.0,
        range=abs(open_to),
        diagonal=_diagonal(model, data, body),
    )


def _diagonal(model: mujoco.MjModel, data: mujoco.MjData, body: int) -> float:
    """The diagonal of the box, in `body`'s frame, around every geom of `body` and the
    bodies it carries (each geom's own bounding box corners): the same however far open."""
    carried = {body}
    for b in range(body + 1, model.nbody):  # a child's id is above its parent's
        if int(model.body_parentid[b]) in carried:
            carried.add(b)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    corners = []
    for g in np.nonzero(np.isin(model.geom_bodyid, list(carried)))[0]:
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        local = centre + signs * half  # the geom's frame
        corners.append(local @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g])
    if not corners:
        return 0.0
    own = (np.vstack(corners) - data.xpos[body]) @ data.xmat[body].reshape(3, 3)
    return float(np.linalg.norm(np.ptp(own, axis=0)))


@dataclass(frozen=True)
class BoxMotions:
    """The motions of K boxes as arrays: what a detector predicts per box and what the
    ground truth holds per labelled box (`Detections.motion`, `DetectionData.gt_motion`).

    Attributes:
        types: `[K]` int64, an index of `MOTION_TYPES`, or -1 for a box whose part moves
            nothing (or whose motion is unknown).
        axes: `[K, 3]` float32 unit vectors, camera frame, opening positive (0 where -1).
        origins: `[K, 3]` float32, a point on a rotation's axis, camera frame, metres (NaN
            for translations and boxes without motion).
        diagonals: `[K]` float32, the moving part's size (`Motion.diagonal`; NaN where
            unknown, as in predictions).
    """

    types: np.ndarray
    axes: np.ndarray
    origins: np.ndarray
    diagonals: np.ndarray

    def __post_init__(self) -> None:
        types = np.asarray(self.types, dtype=np.int64).reshape(-1)
        axes = np.asarray(self.axes, dtype=np.float32).reshape(-1, 3)
        origins = np.asarray(self.origins, dtype=np.float32).reshape(-1, 3)
        diagonals = np.asarray(self.diagonals, dtype=np.float32).reshape(-1)
        if not len(types) == len(axes) == len(origins) == len(diagonals):
            raise ValueError(
                f"box motions need as many types, axes, origins and diagonals, got "
                f"{len(types)}, {len(axes)}, {len(origins)}, {len(diagonals)}"
            )
        if ((types < -1) | (types >= len(MOTION_TYPES))).any():
            raise ValueError(f"motion types are -1 (none) or indices of {MOTION_TYPES}")
        object.__setattr__(self, "types", types)
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "origins", origins)
        object.__setattr__(self, "diagonals", diagonals)

    def __len__(self) -> int:
        return len(self.types)

    def __getitem__(self, index: Any) -> BoxMotions:
        """A subset by index array, mask or slice."""
        return BoxMotions(
            self.types[index], self.axes[index], self.origins[index], self.diagonals[index]
        )

    @classmethod
    def none(cls, k: int) -> BoxMotions:
        """K boxes that move nothing."""
        return cls(np.full(k, -1), np.zeros((k, 3)), np.full((k, 3), np.nan), np.full(k, np.nan))

    @classmethod
    def from_dicts(cls, motions: Sequence[dict[str, Any] | None]) -> BoxMotions:
        """From COCO `motion` objects (`Motion.to_dict`'s; None or {} for none); `ValueError`
        naming the problem for one of another form."""
        empty = cls.none(len(motions))
        types, axes, origins, diagonals = (
            empty.types,
            empty.axes,
            empty.origins,
            empty.diagonals,
        )  # fresh arrays, filled in place
        for k, m in enumerate(motions):
            if not m:
                continue
            try:
                types[k] = MOTION_TYPES.index(m["type"])
                axes[k] = np.asarray(m["axis"], dtype=np.float32).reshape(3)
                if m.get("origin") is not None:
                    origins[k] = np.asarray(m["origin"], dtype=np.float32).reshape(3)
                diagonals[k] = float(m.get("diagonal", np.nan))
            except (KeyError, TypeError, ValueError):
                raise ValueError(
                    f"a motion must be {{type: {' or '.join(MOTION_TYPES)}, axis: [x, y, z], "
                    f"origin: [x, y, z] (rotations)}}, got {m!r}"
                ) from None
        return cls(types, axes, origins, diagonals)

    def to_dict(self, k: int) -> dict[str, Any] | None:
        """Box `k`'s COCO `motion` object (type, axis, and origin for a rotation), or None."""
        if self.types[k] < 0:
            return None
        out: dict[str, Any] = {
            "type": MOTION_TYPES[int(self.types[k])],
            "axis": [_round(float(v)) for v in self.axes[k]],
        }
        if not np.isnan(self.origins[k]).any():
            out["origin"] = [_round(float(v)) for v in self.origins[k]]
        return out

    def mirrored(self) -> BoxMotions:
        """The motions of the image mirrored left to right (x -> -x in the camera frame, the
        principal point mirrored with it): a translation's axis mirrors, a rotation's (a
        pseudovector) mirrors and flips, so that opening stays positive and right-handed."""
        mirror = np.array([-1.0, 1.0, 1.0], np.float32)
        axes = self.axes * mirror
        rotation = self.types == MOTION_TYPES.index("rotation")
        axes[rotation] *= -1
        return BoxMotions(self.types, axes, self.origins * mirror, self.diagonals)

    def upright(
        self,
        up: np.ndarray,
        normals: np.ndarray | None = None,
        opens: np.ndarray | None = None,
        points: np.ndarray | None = None,
        fronts: np.ndarray | None = None,
        distances: np.ndarray | None = None,
    ) -> BoxMotions:
        """The motions with each axis made vertical or level, whichever it lies nearer
        (`up`: the world's up in the camera frame, `CameraPose.rotation[2]`; the sign of
        each axis kept): kitchens hang doors on vertical hinges, and drawers, knobs'
        shafts and switches' rockers run level, so a robot that knows which way is up
        (its own pose) straightens what a detector predicts a few degrees off.

        With the level `normals` `[K, 3]` of the upright surfaces the boxes lie on
        (`kitchen_sim.camera.upright_surfaces`, NaN where unknown), a level axis is squared
        to the surface: a slide runs along its normal, out of it (towards the camera: a
        drawer's front faces the one who pulls it); a rotation turns about the nearer of
        the normal (a knob's shaft) and the level line across the surface (a flap's hinge,
        a rocker's pivot), its sign kept, except where `opens` `[K]` (bool: the box's
        category opens a door or drawer, "to open"), whose parts turn about no axis out of
        their own face: such a rotation is the slide along it. With `points` `[K, 3]` on
        those surfaces too, the hinge of such a part that turns (a door's, a flap's) is put
        in the plane of its front; with the parts' own points `fronts` `[K, 3]` and how far
        each hinge lies from them, `distances` `[K]` (NaN where unknown), that far from the
        part, on the side from which turning about the oriented axis swings the part out of
        the surface (the part lies along the normal crossed with the axis from its hinge):
        the axis's sign places it."""
        up = np.asarray(up, np.float64) / np.linalg.norm(up)
        types = self.types.copy()
        origins = self.origins.copy()
        axes = self.axes.astype(np.float64)
        along = axes @ up
        vertical = np.abs(along) >= np.sqrt(0.5) * np.linalg.norm(axes, axis=1)
        level = axes - along[:, None] * up
        if normals is not None:
            known = np.isfinite(normals).all(axis=1) & ~vertical & (types >= 0)
            out = np.nan_to_num(np.asarray(normals, np.float64))
            across = np.cross(up, out)
            out_cos, across_cos = (level * out).sum(1), (level * across).sum(1)
            outward = np.abs(out_cos) >= np.abs(across_cos)
            turned = np.where(
                outward[:, None],
                np.sign(out_cos)[:, None] * out,
                np.sign(across_cos)[:, None] * across,
            )
            slide = known & (types == MOTION_TYPES.index("translation"))
            if opens is not None:  # a door's or drawer's part turning out of its face
                slide |= known & outward & np.asarray(opens, bool)
            turned[slide] = out[slide]
            types[slide] = MOTION_TYPES.index("translation")
            origins[slide] = np.nan
            level = np.where(known[:, None], turned, level)
        axes = np.where(vertical[:, None], np.sign(along)[:, None] * up, level)
        norm = np.linalg.norm(axes, axis=1, keepdims=True)
        axes = np.where(norm > 1e-9, axes / np.maximum(norm, 1e-12), 0.0)
        if normals is not None and opens is not None and points is not None:
            hinged = np.asarray(opens, bool) & (types == MOTION_TYPES.index("rotation"))
            hinged &= np.isfinite(points).all(axis=1) & np.isfinite(normals).all(axis=1)
            if fronts is not None and distances is not None:  # on the side the axis says
                side = np.cross(out, axes)
                size = np.linalg.norm(side, axis=1, keepdims=True)
                placed = hinged & np.isfinite(fronts).all(axis=1) & np.isfinite(distances)
                placed &= size[:, 0] > 1e-6
                step = side / np.maximum(size, 1e-12) * np.asarray(distances)[:, None]
                origins[placed] = (np.asarray(fronts) - step)[placed]
            # a hinge lies in its door's plane
            off = ((origins[hinged] - points[hinged]) * out[hinged]).sum(1, keepdims=True)
            origins[hinged] = origins[hinged] - off * out[hinged]
        return BoxMotions(types, axes, origins, self.diagonals)
