import math

import mujoco
import numpy as np
import pytest

from kitchen_sim.camera import (
    CameraPose,
    Intrinsics,
    backproject,
    camera_intrinsics,
    camera_pose,
    project,
)
from kitchen_sim.render import Renderer, RenderSettings

W, H = 160, 120


def _rotation(yaw: float, pitch: float) -> np.ndarray:
    # optical frame: x right, y down, z forward
    forward = np.array(
        [math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), -math.sin(pitch)]
    )
    right = np.cross(forward, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.stack([right, down, forward], axis=1)


def test_intrinsics_from_fovy():
    k = Intrinsics.from_fovy(90.0, 640, 480)
    assert k.fx == pytest.approx(240.0) and k.fy == k.fx
    assert (k.cx, k.cy) == (320.0, 240.0)
    assert k.matrix()[0, 2] == 320.0


def test_projection_round_trip_is_exact():
    rng = np.random.default_rng(0)
    pose = CameraPose(np.array([0.3, -0.2, 1.7]), _rotation(0.4, 0.35))
    k = Intrinsics.from_fovy(58.0, 640, 480)
    points = pose.camera_to_world(
        np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), rng.uniform(0.5, 4, 50)])
    )
    uv, depth = project(points, pose, k)
    back = backproject(uv, depth, pose, k)
    assert np.abs(back - points).max() < 1e-9  # well inside the 1 mm requirement


@pytest.fixture(scope="module")
def sphere_scene():
    spec = mujoco.MjSpec()
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1])
    cam_body = spec.worldbody.add_body(pos=[0, 0, 1.0])
    cam_body.add_camera(name="cam", fovy=60.0, quat=[math.sqrt(0.5), math.sqrt(0.5), 0, 0])
    # a sphere ahead (+y), up and to the right of the optical axis
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.05, 0, 0],
        pos=[0.3, 2.0, 1.25],
        rgba=[1, 0, 0, 1],
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def test_rendered_sphere_lands_where_it_projects(sphere_scene):
    model, data = sphere_scene
    with Renderer(model, W, H, RenderSettings(0, 0)) as r:
        frame = r.frame(data, "cam")
    mask = frame.segmentation == 0
    rows, cols = np.nonzero(mask)
    uv, z = project(
        np.array([[0.3, 2.0, 1.25]]),
        camera_pose(model, data, "cam"),
        camera_intrinsics(model, "cam", W, H),
    )
    # image row 0 is the top: the sphere is above and right of centre
    assert uv[0, 0] > W / 2 and uv[0, 1] < H / 2
    assert cols.mean() + 0.5 == pytest.approx(uv[0, 0], abs=0.5)
    assert rows.mean() + 0.5 == pytest.approx(uv[0, 1], abs=0.5)
    # metric depth along the optical axis at the sphere's centre pixel: 2 m minus the radius
    r0, c0 = int(uv[0, 1]), int(uv[0, 0])
    assert frame.depth[r0, c0] == pytest.approx(z[0] - 0.05, abs=0.01)
    assert np.isinf(frame.depth[0, 0])  # nothing drawn there


def test_importing_torchvision_after_rendering_is_safe():
    import subprocess
    import sys

    code = (
        "import kitchen_sim\nfrom kitchen_sim.render import _gl_context\n"
        "_gl_context().make_current()\nimport torchvision.ops\nprint('ok')\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-500:]
