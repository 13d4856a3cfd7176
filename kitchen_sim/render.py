"""Off-screen rendering of RGB, metric depth and segmentation from any named camera.

The OpenGL backend is MuJoCo's: `MUJOCO_GL` is honoured, and `kitchen_sim` sets it to
`egl` when it is unset (so import `kitchen_sim` before `mujoco` or set it yourself). Images
are returned top row first (row 0 is the top of the picture), matching the box convention.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from kitchen_sim.camera import CameraPose, Intrinsics, camera_intrinsics, camera_pose
from kitchen_sim.scene.builder import GROUP_AREA

_ISOLATED = 5  # a geom group nothing else uses


@dataclass(frozen=True)
class RenderSettings:
    """Quality knobs; the cost of CPU (llvmpipe) rendering is dominated by shadows.

    Attributes:
        shadow_size: shadow-map size in texels (0 disables shadows).
        multisamples: MSAA samples per pixel (0 or 1 disables it).
    """

    shadow_size: int = 1024
    multisamples: int = 4

    def __post_init__(self) -> None:
        if self.shadow_size < 0 or self.multisamples < 0:
            raise ValueError("shadow_size and multisamples must be >= 0")


@dataclass(frozen=True)
class Frame:
    """One rendered view.

    Attributes:
        rgb: `[H, W, 3]` uint8.
        depth: `[H, W]` float32 metres along the optical axis (`inf` where nothing is hit).
        segmentation: `[H, W]` int32 geom id per pixel, -1 for none.
        intrinsics: the camera's pinhole intrinsics at this size.
        pose: the camera's optical-frame pose in the world.
    """

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    intrinsics: Intrinsics
    pose: CameraPose


class Renderer:
    """Renders one model at one size. Close it (or use it as a context manager) when done."""

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int = 640,
        height: int = 480,
        settings: RenderSettings = RenderSettings(),
    ) -> None:
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        model.vis.quality.shadowsize = settings.shadow_size
        model.vis.quality.offsamples = settings.multisamples
        if settings.shadow_size == 0:
            model.light_castshadow[:] = 0
        self.model = model
        self.width, self.height = width, height
        self._gl = mujoco.Renderer(model, height=height, width=width)
        self._option = mujoco.MjvOption()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._gl.close()

    def _scene(
        self, data: mujoco.MjData, camera: str | int, option: mujoco.MjvOption | None = None
    ) -> None:
        self._gl.update_scene(data, camera=camera, scene_option=option or self._option)

    def rgb(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        self._scene(data, camera)
        return self._gl.render().copy()

    def depth(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        self._scene(data, camera)
        self._gl.enable_depth_rendering()
        try:
            depth = self._gl.render().astype(np.float32)
        finally:
            self._gl.disable_depth_rendering()
        # MuJoCo reports the far plane where nothing was drawn
        far = self.model.stat.extent * self.model.vis.map.zfar
        depth[depth >= far * 0.999] = np.inf
        return depth

    def segmentation(
        self, data: mujoco.MjData, camera: str | int, groups: tuple[int, ...] | None = None
    ) -> np.ndarray:
        """Geom id per pixel (-1 for none); `groups` limits which geom groups are drawn."""
        option = self._option
        if groups is not None:
            option = mujoco.MjvOption()
            option.geomgroup[:] = 0
            for g in groups:
                option.geomgroup[g] = 1
        self._scene(data, camera, option)
        self._gl.enable_segmentation_rendering()
        try:
            seg = self._gl.render()
        finally:
            self._gl.disable_segmentation_rendering()
        ids = seg[..., 0].astype(np.int32)
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def area_segmentation(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        """Segmentation with only functional-area geoms drawn: each area as if unoccluded
        by the rest of the scene (areas can still hide each other)."""
        return self.segmentation(data, camera, groups=(GROUP_AREA,))

    def isolated_segmentation(
        self, data: mujoco.MjData, camera: str | int, geom_ids: np.ndarray
    ) -> np.ndarray:
        """Segmentation with only `geom_ids` drawn (moved to a spare geom group meanwhile)."""
        saved = self.model.geom_group[geom_ids].copy()
        self.model.geom_group[geom_ids] = _ISOLATED
        try:
            return self.segmentation(data, camera, groups=(_ISOLATED,))
        finally:
            self.model.geom_group[geom_ids] = saved

    def frame(self, data: mujoco.MjData, camera: str | int) -> Frame:
        return Frame(
            rgb=self.rgb(data, camera),
            depth=self.depth(data, camera),
            segmentation=self.segmentation(data, camera),
            intrinsics=camera_intrinsics(self.model, camera, self.width, self.height),
            pose=camera_pose(self.model, data, camera),
        )
