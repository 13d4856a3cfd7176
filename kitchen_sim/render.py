"""Off-screen rendering of RGB, metric depth and segmentation from any named camera.

The OpenGL backend is MuJoCo's: `MUJOCO_GL` is honoured, and `kitchen_sim` sets it to
`egl` when it is unset (so import `kitchen_sim` before `mujoco` or set it yourself). Images
are returned top row first (row 0 is the top of the picture), matching the box convention.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import os
from dataclasses import asdict, dataclass, replace
from typing import Any

import mujoco
import numpy as np

from kitchen_sim.camera import CameraPose, Intrinsics, camera_intrinsics, camera_pose
from kitchen_sim.scene.builder import GROUP_AREA

_ISOLATED = 5  # a geom group nothing else uses


@dataclass(frozen=True)
class RenderSettings:
    """Quality knobs. On the CPU (llvmpipe) a kitchen frame's cost is its geometry, not its
    pixels: shadows and reflections draw the scene again, and MuJoCo's primitives are
    tessellated finely (benchmarks/env_bench.py measures each knob).

    Attributes:
        shadow_size: shadow-map size in texels (0 disables shadows).
        multisamples: MSAA samples per pixel (0 or 1 disables it).
        reflection: draw reflective materials' reflections (each reflective geom in the
            scene draws the scene again, whether or not it is in view).
        skybox: draw the skybox (a kitchen's walls hide it).
        cull: leave the geoms outside the camera's view out of the draw where nothing
            outside it can show in it (no shadows, no reflections): the same pixels, less
            geometry.
        slices, stacks, quads: MuJoCo's tessellation (its defaults 28, 16 and 4): slices
            around and stacks along spheres, cylinders and capsules, quads along each side
            of a box or cylinder (for its lighting); fewer draw faster (a kitchen's frame
            is its cylinders and boxes, not its pixels) and change the pixels slightly.
    """

    shadow_size: int = 1024
    multisamples: int = 4
    reflection: bool = True
    skybox: bool = True
    cull: bool = True
    slices: int = 28
    stacks: int = 16
    quads: int = 4

    def __post_init__(self) -> None:
        if self.shadow_size < 0 or self.multisamples < 0:
            raise ValueError("shadow_size and multisamples must be >= 0")
        if self.slices < 3 or self.stacks < 2 or self.quads < 1:
            raise ValueError(
                "slices must be >= 3, stacks >= 2 and quads >= 1, got "
                f"{self.slices}, {self.stacks}, {self.quads}"
            )

    @property
    def culls(self) -> bool:
        """Whether geoms outside the view are left out of the draw (nothing outside the
        view can show in it: no shadows, no reflections)."""
        return self.cull and self.shadow_size == 0 and not self.reflection

    def to_dict(self) -> dict[str, Any]:
        """As a dataset's manifest and config record it: the shadows and multisampling, and
        any other knob only where it is not its default (so records written before those
        knobs existed read the same)."""
        out = asdict(self)
        defaults = RenderSettings()
        return {
            k: v
            for k, v in out.items()
            if k in ("shadow_size", "multisamples") or v != getattr(defaults, k)
        }


# The project's render settings, one definition each:
PICTURE_RENDER = RenderSettings(shadow_size=1024, multisamples=4)  # `kitchen-sim render`
DATASET_RENDER = RenderSettings(shadow_size=1024, multisamples=0)  # dataset frames
FAST_RENDER = RenderSettings(shadow_size=0, multisamples=0)  # tests; the -v0 environments
# the environments' head-camera views: FAST_RENDER's pixels exactly, less the reflections and
# skybox that no head-camera view shows, and so with geoms outside the view left out
VIEW_RENDER = RenderSettings(shadow_size=0, multisamples=0, reflection=False, skybox=False)
# the environments' image observations, by name (`observation_render=`): "exact" draws the
# view's pixels, "coarse" tessellates for small frames (benchmarks/env_bench.py measures each)
OBSERVATION_RENDERS = {
    "exact": VIEW_RENDER,
    "coarse": replace(VIEW_RENDER, slices=12, stacks=6, quads=2),
}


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


def before_gl() -> None:
    """Call before anything (MuJoCo, dm_control) creates an OpenGL context: Triton
    (shipped with CUDA builds of torch, imported by torchvision) segfaults when first
    imported after a Mesa EGL context exists; importing it first is harmless."""
    egl = os.environ.get("MUJOCO_GL", "egl").lower() == "egl"
    if egl and importlib.util.find_spec("triton") is not None:
        importlib.import_module("triton")


@functools.lru_cache(maxsize=1)
def _gl_context() -> mujoco.GLContext:
    """One OpenGL context per process, shared by every renderer.

    Creating a context and compiling MuJoCo's shaders costs about 0.1 s on llvmpipe, more
    than rendering a kitchen frame; renderers draw into MuJoCo's own offscreen framebuffer,
    so the context's size does not matter.
    """
    if _parent_had_gl:
        raise ForkedAfterGL(
            "this process was forked from one that had already opened an OpenGL context, "
            "and Mesa cannot render in such a child (it hangs); start worker processes with "
            "'spawn' or 'forkserver', e.g. gym.make_vec(..., vectorization_mode='async', "
            "vector_kwargs={'context': 'spawn'}), or create the workers before rendering"
        )
    backend = os.environ.get("MUJOCO_GL", "egl").lower()
    before_gl()
    # Pick the backend module ourselves: `mujoco.GLContext` is fixed when mujoco is first
    # imported, which may have been before kitchen_sim set MUJOCO_GL.
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    elif backend == "glfw":
        from mujoco.glfw import GLContext
    else:
        raise RuntimeError(f"MUJOCO_GL={backend!r}; expected egl, osmesa or glfw")
    return GLContext(64, 64)


class ForkedAfterGL(RuntimeError):
    """OpenGL asked for in a process forked from one that had an OpenGL context."""


def _forked() -> None:
    # Mesa's state comes through fork() without the threads that serve it: in a child of a
    # process that has rendered, making any context current hangs. Refuse instead.
    global _parent_had_gl
    _parent_had_gl = _parent_had_gl or _gl_context.cache_info().currsize > 0
    _gl_context.cache_clear()


_parent_had_gl = False
os.register_at_fork(after_in_child=_forked)


class Renderer:
    """Renders one model at one size. Close it (or use it as a context manager) when done.

    Unlike `mujoco.Renderer`, renderers share one OpenGL context per process, and `frame`
    reads segmentation and depth from the same draw.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int = 640,
        height: int = 480,
        settings: RenderSettings = PICTURE_RENDER,
    ) -> None:
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        model.vis.quality.shadowsize = settings.shadow_size
        model.vis.quality.offsamples = settings.multisamples
        model.vis.quality.numslices = settings.slices  # read when the context is made
        model.vis.quality.numstacks = settings.stacks
        model.vis.quality.numquads = settings.quads
        self.model = model
        self.settings = settings
        self.width, self.height = width, height
        self._gl = _gl_context()
        self._gl.make_current()
        self._context: mujoco.MjrContext | None = mujoco.MjrContext(
            model, mujoco.mjtFontScale.mjFONTSCALE_100
        )
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        # reversed z (1 at the near plane, 0 at the far one) keeps depth precise far away
        self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        extent = model.stat.extent
        self._near = model.vis.map.znear * extent
        self._far = model.vis.map.zfar * extent

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._context is not None:
            self._gl.make_current()
            self._context.free()
            self._context = None

    def _draw(
        self,
        data: mujoco.MjData,
        camera: str | int,
        option: mujoco.MjvOption | None = None,
        segment: bool = False,
    ) -> None:
        if self._context is None:
            raise RuntimeError("the renderer is closed")
        cam_id = camera if isinstance(camera, int) else self.model.camera(camera).id
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = cam_id
        option = option or self._option
        groups = self.model.geom_group
        saved = groups.copy()
        if self.settings.culls:
            hidden = np.flatnonzero(np.asarray(option.geomgroup) == 0)
            if len(hidden):  # a group this draw does not show
                groups[self._outside_view(data, cam_id)] = hidden[0]
        try:
            mujoco.mjv_updateScene(
                self.model,
                data,
                option,
                None,
                self._camera,
                mujoco.mjtCatBit.mjCAT_ALL,
                self._scene,
            )
        finally:
            groups[:] = saved
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.settings.reflection
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.settings.skybox
        self._gl.make_current()
        # renderers share the GL context: draw into this one's own framebuffer, not the one
        # the last renderer made or drew with bound
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        mujoco.mjr_render(self._rect, self._scene, self._context)

    def _outside_view(self, data: mujoco.MjData, cam_id: int) -> np.ndarray:
        """Whether each geom's bounding sphere lies wholly outside the camera's view
        (nearer than the near plane, or past a side of the frustum); planes, whose bound is
        infinite, never do."""
        m = self.model
        # camera frame: x right, y up, looking along -z
        rel = (data.geom_xpos - data.cam_xpos[cam_id]) @ data.cam_xmat[cam_id].reshape(3, 3)
        ahead = -rel[:, 2]
        radius = m.geom_rbound * 1.01 + 1e-3
        ty = np.tan(np.deg2rad(m.cam_fovy[cam_id]) / 2)
        tx = ty * self.width / self.height
        outside = ahead + radius < self._near
        for t, across in ((tx, rel[:, 0]), (ty, rel[:, 1])):
            outside |= (np.abs(across) - t * ahead) / np.hypot(1.0, t) > radius
        return outside & (m.geom_rbound > 0)

    def _read(self, rgb: np.ndarray | None, depth: np.ndarray | None) -> None:
        mujoco.mjr_readPixels(rgb, depth, self._rect, self._context)

    def _linear_depth(self, raw: np.ndarray) -> np.ndarray:
        # the buffer holds 1/z mapped to [0, 1], 0 at the far plane; metres along the axis:
        near, far = self._near, self._far
        z = near * far / (raw.astype(np.float64) * (far - near) + near)
        depth = np.flipud(z).astype(np.float32)
        depth[np.flipud(raw) <= 0.0] = np.inf  # nothing drawn
        return depth

    def rgb(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        self._draw(data, camera)
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._read(rgb, None)
        return np.flipud(rgb).copy()  # OpenGL's rows start at the bottom

    def rgbd(self, data: mujoco.MjData, camera: str | int) -> tuple[np.ndarray, np.ndarray]:
        """RGB and metric depth from one shaded draw. Where the renderer multisamples, the
        depth blends foreground and background at silhouettes (`depth` is exact there)."""
        self._draw(data, camera)
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        raw = np.empty((self.height, self.width), dtype=np.float32)
        self._read(rgb, raw)
        return np.flipud(rgb).copy(), self._linear_depth(raw)

    def depth(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        """Metric depth `[H, W]` float32 along the optical axis, `inf` where nothing is."""
        depth = self._segment_pass(data, camera, None, want_depth=True)[1]
        assert depth is not None
        return depth

    def segmentation(
        self, data: mujoco.MjData, camera: str | int, groups: tuple[int, ...] | None = None
    ) -> np.ndarray:
        """Geom id per pixel (-1 for none); `groups` limits which geom groups are drawn."""
        return self._segment_pass(data, camera, groups, want_depth=False)[0]

    def _segment_pass(
        self,
        data: mujoco.MjData,
        camera: str | int,
        groups: tuple[int, ...] | None,
        want_depth: bool,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        # Segment mode draws flat id colours without multisampling, so both the ids and the
        # depth read from it are exact at silhouettes (a multisampled depth buffer blends
        # foreground and background there).
        option = self._option
        if groups is not None:
            option = mujoco.MjvOption()
            option.geomgroup[:] = 0
            for g in groups:
                option.geomgroup[g] = 1
        self._draw(data, camera, option, segment=True)
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        raw = np.empty((self.height, self.width), dtype=np.float32) if want_depth else None
        self._read(rgb, raw)
        code = rgb.astype(np.int64)
        segid = code[..., 0] + code[..., 1] * 256 + code[..., 2] * 65536  # 0: background
        n = self._scene.ngeom
        lookup = np.full(n + 1, -1, dtype=np.int32)
        for g in self._scene.geoms[:n]:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lookup[g.segid + 1] = g.objid
        ids = np.flipud(lookup[np.minimum(segid, n)]).copy()
        return ids, (self._linear_depth(raw) if raw is not None else None)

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
        """RGB, depth and segmentation: two draws (shaded, then segment mode)."""
        segmentation, depth = self._segment_pass(data, camera, None, want_depth=True)
        assert depth is not None
        return Frame(
            rgb=self.rgb(data, camera),
            depth=depth,
            segmentation=segmentation,
            intrinsics=camera_intrinsics(self.model, camera, self.width, self.height),
            pose=camera_pose(self.model, data, camera),
        )
