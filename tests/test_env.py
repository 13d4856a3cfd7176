import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import kitchen_sim  # noqa: F401  (registers the environments)
from kitchen_sim.camera import backproject, project
from kitchen_sim.env import KitchenReachEnv
from kitchen_sim.policies import DetectionPolicy, OraclePolicy, RandomPolicy, run_episode


@pytest.fixture(scope="module")
def env():
    e = KitchenReachEnv(image_size=(64, 48), image=False, max_steps=120)
    yield e
    e.close()


def test_check_env_passes_with_images_and_render():
    env = gym.make(
        "KitchenReach-v0", render_mode="rgb_array", image_size=(32, 24), depth=True, max_steps=5
    )
    check_env(env.unwrapped, skip_render_check=False)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (24, 32, 3) and frame.dtype == np.uint8
    env.close()


def test_depth_render_mode():
    env = gym.make("KitchenReach-v0", render_mode="depth_array", image_size=(32, 24), image=False)
    env.reset(seed=3)
    depth = env.render()
    assert depth.shape == (24, 32) and (depth > 0).all()
    env.close()


def test_same_seed_same_episode_and_different_seeds_differ(env):
    def rollout(seed):
        obs, info = env.reset(seed=seed)
        rewards, states = [], [obs["gripper_pos"].copy()]
        for a in np.linspace(-1, 1, 15).reshape(5, 3):
            obs, r, *_ = env.step(a)
            rewards.append(r)
            states.append(obs["gripper_pos"].copy())
        return info["scene_seed"], info["target_fixture"], np.array(rewards), np.array(states), obs

    a, b, c = rollout(4), rollout(4), rollout(5)
    assert a[0] == b[0] and a[1] == b[1]
    assert np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3])
    assert np.array_equal(a[4]["detections"], b[4]["detections"])
    assert a[0] != c[0]


def test_oracle_reaches_and_random_rarely_does(env):
    seeds = range(10)
    oracle = [run_episode(env, OraclePolicy(), s) for s in seeds]
    random = [run_episode(env, RandomPolicy(), s) for s in seeds]
    assert sum(r["success"] for r in oracle) >= 9, oracle
    assert sum(r["success"] for r in random) <= 2, random
    assert all(r["steps"] <= env.max_steps for r in oracle)


def test_detection_guided_policy_lifts_boxes_to_targets(env):
    results = [run_episode(env, DetectionPolicy(), s) for s in range(6)]
    assert sum(r["success"] for r in results) >= 5, results


def test_self_filter_masks_baxter_and_nothing_else(env):
    env.reset(seed=2)
    _, raw, _, _ = env.head_view()
    _, filtered, _, _ = env.head_view(self_filter=True)
    seg = env.head_frame().segmentation
    robot = env.robot_pixels(seg)
    baxter = {
        env.model.body(b).name.startswith("baxter/") for b in env.model.geom_bodyid[seg[robot]]
    }
    assert baxter == {True}
    assert robot.any() and (~robot).any()  # the ready arm shows at the bottom of the view
    assert np.isinf(filtered[robot]).all()
    assert np.array_equal(filtered[~robot], raw[~robot])


def test_resting_objects_sleep_and_the_arm_never_does(env):
    env.reset(seed=1)
    for _ in range(30):
        env.step(np.zeros(3))
    arm = env.model.body_treeid[env.model.body(f"baxter/{env.side}_wrist").id]
    assert env.data.tree_awake[arm]
    assert env.data.ntree_awake < env.model.ntree  # doors, drawers and objects at rest
    tip = env.tip_position.copy()
    for _ in range(10):
        env.step(np.array([0.0, 0.0, -1.0]))
    assert tip[2] - env.tip_position[2] > 0.05


def test_backprojection_through_the_head_camera_is_exact(env):
    env.reset(seed=2)
    _, depth, k, pose = env.head_view()
    point = env.tip_position + np.array([0.3, 0.4, -0.2])
    uv, z = project(point[None], pose, k)
    assert np.abs(backproject(uv, z, pose, k)[0] - point).max() < 1e-3
    # and a pixel's rendered depth lifts onto the surface it shows
    rows, cols = np.nonzero(np.isfinite(depth))
    r, c = rows[len(rows) // 2], cols[len(cols) // 2]
    lifted = backproject(np.array([[c + 0.5, r + 0.5]]), depth[r, c : c + 1], pose, k)[0]
    uv2, z2 = project(lifted[None], pose, k)
    assert np.abs(uv2[0] - [c + 0.5, r + 0.5]).max() < 1e-6 and z2[0] == pytest.approx(depth[r, c])


def test_a_named_target_category_comes_up_in_every_episode():
    env = KitchenReachEnv(image_size=(64, 48), image=False, target="turn_water")
    for seed in (0, 1):
        obs, info = env.reset(seed=seed)
        assert info["target"] == "turn_water" and obs["target_category"] == 4
        assert info["target_part"] in ("faucet", "faucet_handle")
    env.close()


def test_bad_arguments():
    with pytest.raises(ValueError, match="control"):
        KitchenReachEnv(control="torque")
    with pytest.raises(ValueError, match="render_mode"):
        KitchenReachEnv(render_mode="human")
    with pytest.raises(ValueError, match="turn_water"):
        KitchenReachEnv(target="sink")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_action_is_refused_and_changes_nothing(env, bad):
    env.reset(seed=3)
    env.step(np.array([0.5, 0.0, 0.0]))
    qpos, ctrl, time = env.data.qpos.copy(), env.data.ctrl.copy(), env.data.time
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, bad, 0.0]))
    assert np.array_equal(env.data.qpos, qpos) and np.array_equal(env.data.ctrl, ctrl)
    assert env.data.time == time
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(4))
    env.step(np.zeros(3))  # the episode goes on
    assert env.data.time > time


def test_any_callable_returning_detections_is_a_detector():
    from kitchen_sim.detections import Detections

    seen = []

    def one_box(rgb):
        seen.append(rgb.shape)
        return Detections(np.array([[1.0, 2.0, 9.0, 8.0]]), np.array([3]), np.array([0.7]))

    env = KitchenReachEnv(image_size=(64, 48), image=False, detector=one_box)
    obs, _ = env.reset(seed=0)
    assert seen == [(48, 64, 3)]
    assert (
        np.allclose(obs["detections"][0], [1, 2, 9, 8, 3, 0.7])
        and (obs["detections"][1:] == -1).all()
    )
    assert len(env.detections) == 1
    env.detector = lambda rgb: [((0, 0, 1, 1), 1, 1.0)]
    with pytest.raises(TypeError, match="Detections"):
        env.reset(seed=0)
    env.close()
