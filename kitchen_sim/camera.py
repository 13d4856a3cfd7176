"""Pinhole cameras: intrinsics and poses of MuJoCo cameras, projection and back-projection.

Conventions (ARCHITECTURE.md): pixel coordinates have x to the right, y down, origin at the
top-left corner of the top-left pixel, so the centre of pixel (row r, column c) is
(c + 0.5, r + 0.5). MuJoCo cameras look along their local -z with +y up; the optical frame
used here is the computer-vision one (x right, y down, z forward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

# MuJoCo camera frame (x right, y up, z backward) -> optical frame (x right, y down, z forward)
_MJ_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels for an image of `width` x `height`."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_fovy(cls, fovy_deg: float, width: int, height: int) -> Intrinsics:
        """MuJoCo's model: square pixels, principal point at the image centre."""
        f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
        return cls(f, f, width / 2, height / 2, width, height)

    def matrix(self) -> np.ndarray:
        """The 3x3 matrix K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass(frozen=True)
class CameraPose:
    """World pose of an optical frame: `position` (m) and `rotation` (3x3, optical -> world)."""

    position: np.ndarray
    rotation: np.ndarray

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        """Points `[N, 3]` in the world -> optical frame (z is depth along the axis)."""
        return (np.asarray(points, float) - self.position) @ self.rotation

    def camera_to_world(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, float) @ self.rotation.T + self.position


def camera_pose(model: mujoco.MjModel, data: mujoco.MjData, camera: str | int) -> CameraPose:
    """The current optical-frame pose of a named (or numbered) MuJoCo camera."""
    cam_id = camera if isinstance(camera, int) else model.camera(camera).id
    rot = data.cam_xmat[cam_id].reshape(3, 3) @ _MJ_TO_OPTICAL
    return CameraPose(data.cam_xpos[cam_id].copy(), rot)


def camera_intrinsics(
    model: mujoco.MjModel, camera: str | int, width: int, height: int
) -> Intrinsics:
    cam_id = camera if isinstance(camera, int) else model.camera(camera).id
    return Intrinsics.from_fovy(float(model.cam_fovy[cam_id]), width, height)


def project(points: np.ndarray, pose: CameraPose, k: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Project world points `[N, 3]` to pixels.

    Returns:
        `(uv, depth)`: `uv` is `[N, 2]` continuous pixel coordinates, `depth` `[N]` metres
        along the optical axis (points with depth <= 0 are behind the camera; their `uv`
        is meaningless).
    """
    pc = pose.world_to_camera(points)
    z = pc[:, 2]
    safe = np.where(np.abs(z) < 1e-9, 1e-9, z)
    uv = np.stack([k.fx * pc[:, 0] / safe + k.cx, k.fy * pc[:, 1] / safe + k.cy], axis=1)
    return uv, z


def backproject(uv: np.ndarray, depth: np.ndarray, pose: CameraPose, k: Intrinsics) -> np.ndarray:
    """Lift pixels `[N, 2]` with depths `[N]` (along the optical axis) to world points."""
    uv = np.atleast_2d(np.asarray(uv, float))
    z = np.asarray(depth, float).reshape(-1)
    pc = np.stack([(uv[:, 0] - k.cx) / k.fx * z, (uv[:, 1] - k.cy) / k.fy * z, z], axis=1)
    return pose.camera_to_world(pc)


def front_depths(depth: np.ndarray, boxes: np.ndarray, percentile: float = 25.0) -> np.ndarray:
    """`[N]`: how far the front of what each box (`[N, 4]` x0, y0, x1, y1, pixels) shows
    lies along the optical axis in `depth` (`[H, W]` metres, non-finite where nothing is
    seen): a low `percentile` of the finite depths in the box's central third (a functional
    part stands out from the surface behind it, and a thin handle's box holds some of the
    door behind it); NaN where that third sees nothing."""
    out = np.full(len(boxes), np.nan)
    height, width = depth.shape
    for i, (x0, y0, x1, y1) in enumerate(np.asarray(boxes, float).reshape(-1, 4)):
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        w, h = max(1.0, (x1 - x0) / 3), max(1.0, (y1 - y0) / 3)
        rows = slice(int(max(0, cy - h / 2)), int(min(height, cy + h / 2 + 1)))
        cols = slice(int(max(0, cx - w / 2)), int(min(width, cx + w / 2 + 1)))
        patch = depth[rows, cols]
        patch = patch[np.isfinite(patch)]
        if len(patch):
            out[i] = np.percentile(patch, percentile)
    return out


SURFACE_SCALE, SURFACE_LEAST = 3.0, 24.0  # the surround a box's surface is fitted in (px)
SURFACE_POINTS, SURFACE_TRIES, SURFACE_INLIER = 1500, 64, 0.01  # RANSAC: points, planes, m


def upright_surfaces(
    depth: np.ndarray, boxes: np.ndarray, k: Intrinsics, up: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per box (`[N, 4]` pixels), the upright surface that the depth (`[H, W]` metres)
    shows most of around it (`SURFACE_SCALE` times the box, at least `SURFACE_LEAST` px a
    side: the cabinet front a handle is on, a stove's panel, the wall behind a switch),
    fitted by RANSAC, as `(normals, points)`, each `[N, 3]` in the camera frame: its level
    normal (unit, towards the camera) and the middle of the points that lie on it; NaN
    where too little is seen or the surface found lies level (a counter's top tells no
    direction across it). `up` is the world's up in the camera frame."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    normals_out = np.full((len(boxes), 3), np.nan)
    points_out = np.full((len(boxes), 3), np.nan)
    height, width = depth.shape
    for i, (x0, y0, x1, y1) in enumerate(np.asarray(boxes, float).reshape(-1, 4)):
        rng = np.random.default_rng(0)  # a box's surface, whatever other boxes are fitted
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        hw = max((x1 - x0) * SURFACE_SCALE, SURFACE_LEAST) / 2
        hh = max((y1 - y0) * SURFACE_SCALE, SURFACE_LEAST) / 2
        r0, c0 = int(max(0, cy - hh)), int(max(0, cx - hw))
        patch = depth[r0 : int(min(height, cy + hh)), c0 : int(min(width, cx + hw))]
        v, u = np.nonzero(np.isfinite(patch) & (patch > 0))
        if len(v) < 3 * SURFACE_TRIES:
            continue
        pick = rng.choice(len(v), min(len(v), SURFACE_POINTS), replace=False)
        z = patch[v[pick], u[pick]]
        uv = np.stack([u[pick] + c0 + 0.5, v[pick] + r0 + 0.5], 1)
        points = np.column_stack([(uv - [k.cx, k.cy]) / [k.fx, k.fy] * z[:, None], z])
        three = points[rng.integers(len(points), size=(SURFACE_TRIES, 3))]
        normals = np.cross(three[:, 1] - three[:, 0], three[:, 2] - three[:, 0])
        size = np.linalg.norm(normals, axis=1)
        normals, three = normals[size > 1e-12] / size[size > 1e-12, None], three[size > 1e-12]
        if not len(normals):
            continue
        offsets = (three[:, 0] * normals).sum(1)  # each plane: normal . x = offset
        inliers = np.abs(normals @ points.T - offsets[:, None]) < SURFACE_INLIER
        best = int(inliers.sum(axis=1).argmax())
        normal = normals[best]
        if abs(normal @ up) > 0.5:  # within 60 degrees of up: a level surface
            continue
        level = normal - (normal @ up) * up
        level /= np.linalg.norm(level)
        normals_out[i] = -level if level[2] > 0 else level  # towards the camera (z forward)
        points_out[i] = points[inliers[best]].mean(axis=0)
    return normals_out, points_out
