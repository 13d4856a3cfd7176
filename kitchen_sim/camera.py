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
