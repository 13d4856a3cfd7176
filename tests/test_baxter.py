import importlib.metadata
import math

import mujoco
import numpy as np
import pytest

from kitchen_sim.robot import baxter


@pytest.fixture(scope="module")
def robot():
    spec = baxter.baxter_spec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.1])
    model = spec.compile()
    data = mujoco.MjData(model)
    baxter.apply_home(model, data)
    mujoco.mj_forward(model, data)
    return model, data


def test_mesh_cache_is_keyed_by_package_version_and_keeps_the_licence():
    parts = baxter.ensure_meshes()
    root = baxter.cache_dir()
    assert importlib.metadata.version("example-robot-data") in root.name
    assert (
        "BSD" in (root / "LICENSE").read_text()
        or "Redistribution" in (root / "LICENSE").read_text()
    )
    files = [p for ps in parts.values() for p in ps]
    assert len(parts) >= 15 and all(root.joinpath(p.file).is_file() for p in files)
    # multi-material meshes keep their colours: the upper elbow is red and black
    colours = {p.rgba for p in parts["meshes/upper_elbow/E0.DAE"]}
    assert len(colours) == 2


def test_decimated_for_rendering(robot):
    model, _ = robot
    assert model.nmeshface < 60_000  # the package's meshes hold about 340,000 faces


def test_joints_and_actuators(robot):
    model, _ = robot
    arm = [f"{s}_{j}" for s in baxter.SIDES for j in baxter.ARM_JOINTS]
    for name in ["head_pan", *arm]:
        assert model.joint(name).type == mujoco.mjtJoint.mjJNT_HINGE
    actuators = {model.actuator(i).name for i in range(model.nu)}
    assert actuators == {"head_pan", "left_gripper", "right_gripper", *arm}


def test_home_pose_has_no_contacts_and_holds(robot):
    model, data = robot
    assert data.ncon == 0
    start = data.qpos.copy()
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert data.ncon == 0
    assert np.abs(data.qpos - start).max() < 0.01
    assert all(w.number == 0 for w in data.warning)


def test_head_camera_pitch_and_fov(robot):
    model, data = robot
    cam = model.camera("head_camera")
    assert model.cam_fovy[cam.id] == pytest.approx(baxter.HeadCamera().fovy_deg)
    forward = -data.cam_xmat[cam.id].reshape(3, 3)[:, 2]  # MuJoCo cameras look along -z
    pitch = math.degrees(math.asin(-forward[2]))
    assert pitch == pytest.approx(baxter.HeadCamera().pitch_deg, abs=1e-6)
    assert forward[0] > 0.8  # looking ahead, over the screen


def test_head_camera_view_is_not_blocked_by_the_robot(robot):
    model, data = robot
    with mujoco.Renderer(model, 120, 160) as r:
        r.update_scene(data, camera="head_camera")
        r.enable_segmentation_rendering()
        seg = r.render()
    geoms = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    robot_pixels = geoms & (model.geom_bodyid[seg[..., 0]] != 0)  # body 0 holds the floor
    assert geoms.mean() > 0.5  # the floor is in view
    assert robot_pixels.mean() < 0.02


def test_bad_camera_settings():
    with pytest.raises(ValueError, match="fovy"):
        baxter.HeadCamera(fovy_deg=0)
    with pytest.raises(ValueError, match="pitch"):
        baxter.HeadCamera(pitch_deg=95)
