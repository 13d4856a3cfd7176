import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import kitchen_sim  # noqa: F401  (registers the environments)
from kitchen_sim.camera import backproject, project
from kitchen_sim.detections import Detections
from kitchen_sim.envs import KitchenFindEnv, KitchenReachEnv
from kitchen_sim.envs.base import REACH
from kitchen_sim.policies import (
    DetectionPolicy,
    FindPolicy,
    OraclePolicy,
    RandomPolicy,
    run_episode,
)


@pytest.fixture(scope="module")
def env():
    e = KitchenReachEnv(view_size=(64, 48), image=False, max_steps=120)
    yield e
    e.close()


def test_check_env_passes_with_images_and_render():
    env = gym.make(
        "KitchenReach-v1", render_mode="rgb_array", image_size=(32, 24), depth=True, max_steps=5
    )
    check_env(env.unwrapped, skip_render_check=False)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (24, 32, 3) and frame.dtype == np.uint8
    env.close()


def test_depth_render_mode():
    env = gym.make("KitchenReach-v1", render_mode="depth_array", image_size=(32, 24), image=False)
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


def test_the_goal_passes_over_a_part_at_the_edge_of_reach_for_one_well_within_it(env):
    """Two true boxes of the target category lift to points at different distances from
    the arm; the farther scores higher. With a margin between the two, the goal is the
    nearer; without one, or with one that leaves neither, it is the farther."""
    for seed in range(40):
        env.reset(seed=seed)
        lifted = []  # (distance from the shoulder, box, point)
        shoulder = env.shoulder()
        for lb in env._frame_labels:
            if lb.category_id == env.target_category:
                one = Detections.from_labels([lb])
                point = env.detection_goal(one, reach_margin=0.0)
                if point is not None:
                    lifted.append((float(np.linalg.norm(point - shoulder)), one.boxes[0], point))
        if len(lifted) >= 2:
            break
    else:
        pytest.fail("no episode in 40 seeds sees two reachable instances of its target")
    (d_far, far_box, far), (d_near, near_box, near) = sorted(lifted, key=lambda x: -x[0])[:2]
    assert d_far > d_near + 1e-3
    two = Detections(
        np.stack([far_box, near_box]), np.full(2, env.target_category), np.array([0.9, 0.5])
    )
    between = REACH - (d_far + d_near) / 2
    assert np.allclose(env.detection_goal(two, reach_margin=between), near)
    assert np.allclose(env.detection_goal(two, reach_margin=0.0), far)
    assert np.allclose(env.detection_goal(two, reach_margin=REACH), far)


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
    env = KitchenReachEnv(view_size=(64, 48), image=False, target="turn_water")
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
    seen = []

    def one_box(rgb):
        seen.append(rgb.shape)
        return Detections(np.array([[1.0, 2.0, 9.0, 8.0]]), np.array([3]), np.array([0.7]))

    env = KitchenReachEnv(view_size=(64, 48), image=False, detector=one_box)
    obs, _ = env.reset(seed=0)
    assert seen == [(48, 64, 3)]
    assert obs["detections"].shape == (64 * 6,)  # flat: what SB3's checker asks for
    assert (
        np.allclose(obs["detections"][:6], [1, 2, 9, 8, 3, 0.7])
        and (obs["detections"][6:] == -1).all()
    )
    assert len(env.detections) == 1
    env.detector = lambda rgb: [((0, 0, 1, 1), 1, 1.0)]
    with pytest.raises(TypeError, match="Detections"):
        env.reset(seed=0)
    env.close()


# -- the goal-conditioned variant --------------------------------------------------------
@pytest.fixture(scope="module")
def goal_env():
    e = gym.make("KitchenReachGoal-v1").unwrapped
    yield e
    e.close()


@pytest.mark.parametrize("env_id", ["KitchenReach-v1", "KitchenReachGoal-v1", "KitchenFind-v1"])
def test_gymnasium_and_sb3_checkers_pass(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, image_size=(32, 24), max_steps=5)
    check_env(env.unwrapped)
    env.close()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning either, such as an odd observation shape
        sb3_check_env(gym.make(env_id, image=False, max_steps=5).unwrapped)


def test_goal_observation_is_the_true_target_and_the_tip_in_the_base_frame(goal_env):
    obs, info = goal_env.reset(seed=4)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    assert obs["observation"].shape == (24,) and info["has_goal"]
    yaw = goal_env.scene.spec.robot.yaw
    world_to_base = np.array(
        [[np.cos(yaw), np.sin(yaw), 0], [-np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
    )
    origin = np.array([*goal_env.scene.spec.robot.pos, 0.0])
    point = goal_env.closest_target_point()[1]
    assert np.allclose(obs["desired_goal"], world_to_base @ (point - origin))
    assert np.allclose(obs["achieved_goal"], world_to_base @ (goal_env.tip_position - origin))
    assert np.allclose(obs["observation"][:3], obs["achieved_goal"])
    # back in the base frame is away from Baxter's heading in the world (the counter is in
    # front: forward, the tip soon meets it)
    tip = goal_env.tip_position.copy()
    for _ in range(8):
        goal_env.step(np.array([-1.0, 0.0, 0.0]))
    moved = goal_env.tip_position - tip
    heading = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    across = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    assert moved @ heading < -0.05 and abs(moved @ across) < 0.02


def test_the_sensors_layout_and_seen_goal_are_what_the_benchmark_reach_observes():
    from kitchen_sim.benchmark import TASKS

    reach = TASKS["reach"]
    bench = gym.make(reach.env_id, **reach.kwargs)
    goal = gym.make(
        "KitchenReachGoal-v1",
        layout="sensors",
        goal="seen",
        max_step=0.02,
        view_size=tuple(reach.kwargs["view_size"]),  # the benchmark's episodes
    )
    seen, _ = bench.reset(seed=reach.seeds[0])
    obs, _ = goal.reset(seed=reach.seeds[0])
    sensors = np.concatenate([seen[k] for k in ("gripper_pos", "joint_pos", "joint_vel")])
    assert np.allclose(obs["observation"], sensors) and obs["observation"].shape == (17,)
    assert np.allclose(obs["desired_goal"], seen["target_point"])
    assert not np.allclose(
        obs["desired_goal"], goal.unwrapped.to_frame(goal.unwrapped.closest_target_point()[1])
    )  # the seen point, not the true closest one
    for env in (bench, goal):
        env.close()
    with pytest.raises(ValueError, match="layout must be one of"):
        gym.make("KitchenReachGoal-v1", layout="everything")


def test_compute_reward_is_vectorised_and_agrees_with_step(goal_env):
    obs, _ = goal_env.reset(seed=5)
    obs, reward, *_, info = goal_env.step(np.zeros(3))
    assert reward == goal_env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == -1
    achieved = np.repeat(obs["achieved_goal"][None], 4, axis=0)
    desired = achieved + np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.05, 0], [0, 0, 1.0]])
    rewards = goal_env.compute_reward(achieved, desired, [info] * 4)
    assert rewards.shape == (4,) and list(rewards) == [0, 0, -1, -1]
    batch = goal_env.compute_reward(achieved.reshape(2, 2, 3), desired.reshape(2, 2, 3), None)
    assert batch.shape == (2, 2)
    dense = gym.make("KitchenReachGoal-v1", reward_type="dense").unwrapped
    assert np.allclose(dense.compute_reward(achieved, desired, None), [10, 9.98, -0.05, -1.0])


def test_going_straight_to_the_desired_goal_reaches_the_target(goal_env):
    successes = 0
    for seed in range(5):
        obs, _ = goal_env.reset(seed=seed)
        for _ in range(goal_env.max_steps):
            step = (obs["desired_goal"] - obs["achieved_goal"]) / goal_env.max_step
            obs, _, terminated, truncated, info = goal_env.step(np.clip(step, -1, 1))
            if terminated or truncated:
                break
        # success is the surface within 3 cm; the goal is one point of it, so about as near
        successes += info["is_success"] and info["goal_distance"] < 0.05
    assert successes >= 4


def test_the_desired_goal_comes_from_the_detector():
    env = KitchenReachEnv(view_size=(64, 48), image=False)
    env.reset(seed=4)
    box = np.array([env.targets[0].bbox])  # a true target of the active arm
    env.close()

    def the_true_box(rgb):
        return Detections(box, np.array([env.target_category]), np.array([0.9]))

    goal_env = gym.make(
        "KitchenReachGoal-v1", view_size=(64, 48), frame="world", detector=the_true_box
    ).unwrapped
    obs, info = goal_env.reset(seed=4)
    assert info["has_goal"]
    assert np.allclose(obs["desired_goal"], goal_env.detection_goal())
    for _ in range(goal_env.max_steps):  # the lifted box leads the arm to the target
        step = (obs["desired_goal"] - obs["achieved_goal"]) / goal_env.max_step
        obs, _, terminated, truncated, info = goal_env.step(np.clip(step, -1, 1))
        if terminated or truncated:
            break
    assert info["is_success"]
    goal_env.detector = lambda rgb: Detections.empty()
    obs, info = goal_env.reset(seed=4)  # nothing found: the goal is to stay
    assert not info["has_goal"] and np.allclose(obs["desired_goal"], obs["achieved_goal"])
    goal_env.close()


def test_async_vector_envs_in_spawned_workers():
    envs = gym.make_vec(
        "KitchenReachGoal-v1",
        num_envs=2,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
        image_size=(32, 24),
        max_steps=4,
    )
    obs, _ = envs.reset(seed=[0, 1])
    assert obs["desired_goal"].shape == (2, 3) and not np.allclose(*obs["desired_goal"])
    for _ in range(4):
        obs, rewards, _, truncated, _ = envs.step(np.zeros((2, 3)))
    assert truncated.all() and rewards.shape == (2,) and obs["observation"].shape == (2, 24)
    obs, *_ = envs.step(np.zeros((2, 3)))  # past the step limit, each worker resets itself
    assert np.isfinite(obs["desired_goal"]).all()
    envs.close()


def _render_once(_):
    from kitchen_sim.render import ForkedAfterGL

    try:
        KitchenReachEnv(view_size=(16, 12), image=False).reset(seed=0)
    except ForkedAfterGL as exc:
        return str(exc)
    return "rendered"


def test_a_process_forked_after_rendering_refuses_gl_instead_of_hanging(env):
    import multiprocessing

    env.reset(seed=0)  # this process has rendered
    with multiprocessing.get_context("fork").Pool(1) as pool:
        message = pool.map_async(_render_once, [0]).get(timeout=60)[0]
    assert "spawn" in message and "forked" in message


# -- look, then reach --------------------------------------------------------------------
@pytest.fixture(scope="module")
def find_env():
    e = gym.make("KitchenFind-v1", view_size=(160, 120), image=False).unwrapped
    yield e
    e.close()


def test_the_target_is_out_of_the_first_view_and_a_turn_of_the_head_shows_it(find_env):
    for seed in range(3):
        obs, info = find_env.reset(seed=seed)
        assert find_env.action_space.shape == (4,) and obs["head_pan"].shape == (1,)
        assert abs(obs["head_pan"][0]) >= find_env.start_pan[0] - 0.01
        target = find_env.target_category
        assert target not in Detections.from_array(obs["detections"]).labels
        assert info["detector_calls"] == 1
        seen_target = False
        for _ in range(30):  # sweep towards the front and across
            obs, *_, info = find_env.step(np.array([0, 0, 0, -np.sign(obs["head_pan"][0])]))
            seen_target |= target in Detections.from_array(obs["detections"]).labels
            if seen_target:
                break
        assert seen_target and info["detector_calls"] > 1


def test_search_then_reach_succeeds(find_env):
    results = [run_episode(find_env, FindPolicy(), s) for s in range(5)]
    assert sum(r["success"] for r in results) >= 4, results
    assert all(1 < r["detector_calls"] <= find_env.detector_budget for r in results)


def test_the_detector_budget_is_counted_and_kept():
    calls = []

    def counting(rgb):
        calls.append(1)
        return Detections.empty()

    env = KitchenFindEnv(view_size=(64, 48), image=False, detector=counting, detector_budget=3)
    obs, info = env.reset(seed=0)
    assert len(calls) == info["detector_calls"] == 1 and info["detector_budget_left"] == 2
    for _ in range(3):  # the head has not turned: no new look
        env.step(np.zeros(4))
    assert len(calls) == 1
    towards_the_front = -np.sign(obs["head_pan"][0])
    for _ in range(20):
        *_, info = env.step(np.array([0, 0, 0, towards_the_front]))
    assert len(calls) == info["detector_calls"] == 3 and info["detector_budget_left"] == 0
    env.close()


def test_find_episodes_are_deterministic(find_env):
    def rollout(seed):
        obs, info = find_env.reset(seed=seed)
        pans = []
        for _ in range(6):
            obs, *_ = find_env.step(np.array([0.2, 0.0, 0.0, 1.0]))
            pans.append(obs["head_pan"][0])
        return info["target"], np.array(pans), obs["detections"], obs["gripper_pos"]

    a, b = rollout(7), rollout(7)
    assert a[0] == b[0] and all(np.array_equal(x, y) for x, y in zip(a[1:], b[1:], strict=True))


def test_bad_find_arguments():
    with pytest.raises(ValueError, match="pan_range"):
        KitchenFindEnv(pan_range=(-2.0, 1.0))
    with pytest.raises(ValueError, match="detector_budget"):
        KitchenFindEnv(detector_budget=0)
    with pytest.raises(ValueError, match="start_pan"):
        KitchenFindEnv(start_pan=(0.8, 0.2))


def test_the_summary_table_tells_zero_from_missing():
    from kitchen_sim.policies import summary_table

    row = {"episodes": 2, "success_rate": 0.5, "final_distance": 0.0, "steps_to_success": None}
    line = summary_table({"drawer": row}).splitlines()[1]
    assert line.split()[1:] == ["2", "50%", "0.000", "nan"]


def test_an_image_observation_is_a_fresh_render_of_the_same_state():
    from kitchen_sim.render import FAST_RENDER, OBSERVATION_RENDERS, Renderer

    for quality, settings in (("coarse", OBSERVATION_RENDERS["coarse"]), ("exact", FAST_RENDER)):
        env = KitchenReachEnv(
            image_size=(48, 36), depth=True, view_size=(64, 48), observation_render=quality
        )
        env.reset(seed=1)
        for a in np.linspace(-1, 1, 9).reshape(3, 3):
            obs, *_ = env.step(a)
        # "exact" against the -v0 settings: reflections and skybox off and the geoms outside
        # the view culled change no pixel
        with Renderer(env.model, 48, 36, settings) as fresh:
            assert np.array_equal(obs["image"], fresh.rgb(env.data, env.scene.camera))
            depth = np.minimum(fresh.depth(env.data, env.scene.camera), 1e3)
            assert np.array_equal(obs["depth"][..., 0], depth)
        env.close()


def test_frame_skip_k_is_one_action_then_k_steps_of_the_physics():
    import mujoco

    skipping = KitchenReachEnv(image_size=(32, 24), view_size=(64, 48), frame_skip=3)
    single = KitchenReachEnv(image_size=(32, 24), view_size=(64, 48), frame_skip=1)
    skipping.reset(seed=2)
    single.reset(seed=2)
    for a in np.linspace(-1, 1, 6).reshape(2, 3):
        obs, *_ = skipping.step(a)
        single.apply_action(a)
        for _ in range(3):
            mujoco.mj_step(single.model, single.data)
    assert single.data.time == skipping.data.time
    assert np.array_equal(single.data.qpos, skipping.data.qpos)
    seen = single.observation()
    assert all(np.array_equal(obs[k], seen[k]) for k in obs)  # the image drawn once, after
    with pytest.raises(ValueError, match="frame_skip"):
        KitchenReachEnv(frame_skip=0)


def test_a_vector_env_of_two_workers_starts_as_two_single_envs_with_those_seeds():
    kwargs = {"image_size": (32, 24), "view_size": (64, 48), "depth": True}
    envs = gym.make_vec(
        "KitchenReach-v1",
        num_envs=2,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
        **kwargs,
    )
    together, _ = envs.reset(seed=[3, 4])
    envs.close()
    for i, seed in enumerate((3, 4)):
        alone, _ = gym.make("KitchenReach-v1", **kwargs).reset(seed=seed)
        assert all(np.array_equal(together[k][i], alone[k]) for k in alone), seed


def test_the_targets_do_not_depend_on_the_image_an_agent_asks_for():
    from kitchen_sim.envs import KitchenActEnv

    def first(**kwargs):
        env = KitchenActEnv(family="switch", **kwargs)
        _, info = env.reset(seed=245)
        env.close()
        return info["scene_seed"], info["target_part"], env.detections.boxes.tolist()

    # a switch is a few pixels at 64x64: labelled there, no kitchen had one in 2000 draws
    assert first(image_size=(64, 64)) == first(image_size=(160, 120)) == first(image=False)


def test_the_switch_kitchens_ruled_out_before_building_have_no_switch_within_reach():
    import dataclasses

    import mujoco

    from kitchen_sim.envs import KitchenActEnv
    from kitchen_sim.envs.act import BASE_DISTANCE
    from kitchen_sim.robot.baxter import READY_POSE, apply_home
    from kitchen_sim.scene.build import build
    from kitchen_sim.scene.kitchen import sample_kitchen

    env = KitchenActEnv(family="switch", image=False)
    env.reset(seed=0)  # an episode of the switch family
    rand = dataclasses.replace(env.randomization, base_distance=BASE_DISTANCE["switch"])
    ruled_out = 0
    for seed in range(40):
        spec = sample_kitchen(seed, rand=rand)
        if env._worth_building(spec):
            continue
        ruled_out += 1
        env.scene = scene = build(spec)  # the test on the built kitchen, as a reset makes it
        env.model, env.data = scene.model, scene.make_data()
        apply_home(env.model, env.data, "baxter/", READY_POSE)
        mujoco.mj_forward(env.model, env.data)
        assert not env._worth_looking(), seed
    assert ruled_out >= 30
