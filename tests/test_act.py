"""KitchenAct-v1 and KitchenActGoal-v1: real grasps move the kitchens' real joints."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import kitchen_sim  # noqa: F401  (registers the environments)
from kitchen_sim import skills
from kitchen_sim.envs import FAMILIES, KitchenActEnv, act
from kitchen_sim.envs.act import OPEN_SLIDE, SLIDE
from kitchen_sim.envs.base import REACH
from kitchen_sim.envs.view import SENSORS, RobotView
from kitchen_sim.motion import BoxMotions
from kitchen_sim.policies import RandomPolicy, run_episode
from kitchen_sim.skills import (
    DetectionSkillPolicy,
    SkillPolicy,
    closing_line,
    grasp_roll,
    round_centre,
    seen_skill,
    true_skill,
)

# a seed per family whose scripted skill succeeds (from true positions)
SKILL_SEEDS = {"drawer": 101, "door": 101, "stove_knob": 101, "faucet": 101, "switch": 104}


@pytest.fixture(scope="module")
def drawer_env():
    e = KitchenActEnv(family="drawer", image=False, view_size=(160, 120))
    yield e
    e.close()


def _skill_episode(env: KitchenActEnv, policy: SkillPolicy, obs: dict) -> tuple[dict, dict]:
    """Run `policy` from the reset observation `obs` to the episode's end: its last
    observation and info."""
    policy.reset(env, obs)
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        if terminated or truncated:
            return obs, info


def _joint_value(env: KitchenActEnv) -> float:
    return float(env.data.qpos[env.model.jnt_qposadr[env.affordance.joint]])


@pytest.mark.parametrize("env_id", ["KitchenAct-v1", "KitchenActGoal-v1"])
def test_gymnasium_checker_passes(env_id):
    env = gym.make(env_id, family="drawer", image=False, max_steps=5)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.shape == (5,)
    env.close()


def test_a_grasp_and_pull_opens_a_real_drawer(drawer_env):
    env = drawer_env
    obs, info = env.reset(seed=SKILL_SEEDS["drawer"])
    assert info["family"] == "drawer" and obs["progress"][0] == 0.0
    assert int(env.model.jnt_type[env.affordance.joint]) == SLIDE
    start = _joint_value(env)
    policy = SkillPolicy()
    policy.reset(env, obs)
    touched, steps = False, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        touched |= bool(policy.skill._touched(way="between"))
        steps += 1
        if terminated or truncated:
            break
    assert terminated and info["is_success"] and steps < env.max_steps
    # the drawer's own slide moved the 12 cm, pulled by the fingers that held its handle
    assert env.affordance.progress(_joint_value(env)) >= OPEN_SLIDE
    assert abs(_joint_value(env) - start) >= OPEN_SLIDE and touched
    assert obs["progress"][0] >= 1.0 and obs["gripper"][0] < 0.9  # closed on the handle
    assert reward > env.progress_reward  # the progress reward and the success bonus


def test_a_random_policy_opens_nothing(drawer_env):
    result = run_episode(drawer_env, RandomPolicy(), seed=SKILL_SEEDS["drawer"])
    assert not result["success"] and result["progress"] < 0.5


@pytest.mark.parametrize("family", FAMILIES)
def test_each_familys_skill_succeeds_on_its_seed(family):
    env = KitchenActEnv(family=family, image=False, view_size=(160, 120))
    result = run_episode(env, SkillPolicy(), seed=SKILL_SEEDS[family])
    warnings = sum(int(w.number) for w in env.data.warning)
    env.close()
    assert result["family"] == family and result["success"], result
    assert warnings == 0  # MuJoCo's: no contact overflow, no bad accelerations


def test_the_same_seed_is_the_same_episode(drawer_env):
    a = run_episode(drawer_env, SkillPolicy(), seed=SKILL_SEEDS["drawer"])
    b = run_episode(drawer_env, SkillPolicy(), seed=SKILL_SEEDS["drawer"])
    assert a == b


@pytest.mark.parametrize(
    "action, message",
    [(np.zeros(3), "shape"), (np.array([0, 0, 0, np.nan, 0]), "finite")],
)
def test_a_bad_action_is_refused_and_changes_nothing(drawer_env, action, message):
    env = drawer_env
    env.reset(seed=3)
    qpos, time = env.data.qpos.copy(), env.data.time
    with pytest.raises(ValueError, match=message):
        env.step(action)
    assert np.array_equal(env.data.qpos, qpos) and env.data.time == time


def test_bad_family_is_refused():
    with pytest.raises(ValueError, match="drawer"):
        KitchenActEnv(family="window")


def test_a_head_view_too_small_to_see_switches_is_refused_at_once():
    with pytest.raises(ValueError, match="view_size must have at least 12288 pixels"):
        KitchenActEnv(view_size=(64, 64))
    KitchenActEnv(image_size=(64, 64)).close()  # the image may be any size


def test_grasp_roll_closes_the_fingers_across_a_bar():
    fingers = np.array([0.0, 1.0, -0.5]) / np.linalg.norm([0.0, 1.0, -0.5])
    for axis in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):
        line = closing_line(fingers, grasp_roll(fingers, axis))
        upright = axis - (axis @ fingers) * fingers  # the bar as the hand sees it
        assert abs(line @ upright) < 1e-9
    assert grasp_roll(fingers, None) == 0.0


def test_the_goal_is_the_joints_state_and_the_skill_reaches_it():
    env = gym.make("KitchenActGoal-v1", family="drawer").unwrapped
    obs, info = env.reset(seed=SKILL_SEEDS["drawer"])
    assert obs["observation"].shape == (29,) and obs["desired_goal"].tolist() == [1.0]
    assert obs["achieved_goal"].tolist() == [0.0]
    policy = SkillPolicy()
    policy.reset(env, obs)
    rewards = []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        rewards.append(reward)
        if terminated or truncated:
            break
    assert terminated and obs["achieved_goal"][0] >= 1.0
    assert set(rewards[:-1]) == {-1.0} and rewards[-1] == 0.0
    assert reward == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
    achieved = np.array([[0.0], [0.5], [1.2]])
    assert env.compute_reward(achieved, np.full((3, 1), 0.5), None).tolist() == [-1, 0, 0]
    assert env.compute_reward(achieved, achieved, None).tolist() == [0, 0, 0]  # relabelled
    env.close()


def test_round_centre_finds_a_ball_and_a_bar_from_their_near_side():
    rng = np.random.default_rng(0)
    near = rng.normal(size=(400, 3))
    near /= np.linalg.norm(near, axis=1, keepdims=True)
    near = near[near[:, 1] < -0.5]  # the cap a camera on -y sees
    centre = np.array([1.0, 2.0, 0.8])
    fitted, radius = round_centre(centre + 0.02 * near, None)
    assert np.allclose(fitted, centre, atol=1e-9) and abs(radius - 0.02) < 1e-9
    bar = np.array([0.0, 0.0, 1.0])
    t = rng.uniform(-0.06, 0.06, 300)
    angle = rng.uniform(-2.2, -0.9, 300)  # the bar's near third, around its axis
    ring = 0.007 * np.stack([np.cos(angle), np.sin(angle), np.zeros(300)], axis=1)
    fitted, radius = round_centre(centre + ring + np.outer(t, bar), bar)
    middle = centre + bar * (t.min() + t.max()) / 2  # halfway between the bar's seen ends
    assert np.allclose(fitted, middle, atol=1e-9) and abs(radius - 0.007) < 1e-9
    assert round_centre(centre + 0.02 * near[:5], None) is None  # too few points


@pytest.mark.parametrize(
    "family, seed, within",
    [("drawer", 2001, 0.01), ("door", 2002, 0.01), ("faucet", 2000, 0.01), ("faucet", 2018, 0.015)],
)
def test_what_the_depth_shows_grasps_where_the_true_geometry_does(family, seed, within):
    """From the true labels' boxes and the head camera's depth, the grasp lands within a
    centimetre or so of the simulator's own (a bar, a knob, a mixer's lever over its spout,
    a two-handle faucet's handle: the seen rim of its post lies lower than the true one)."""
    env = KitchenActEnv(family=family, image=False, view_size=(320, 240))
    obs, _ = env.reset(seed=seed)
    policy = DetectionSkillPolicy()
    policy.reset(env, obs)
    true = true_skill(env)
    assert policy.skill is not None
    assert np.linalg.norm(policy.skill.grasp - true.grasp) < within
    assert abs(np.cos(policy.skill.roll - true.roll)) > 0.99  # the same closing line
    result = run_episode(env, DetectionSkillPolicy(), seed=seed)
    env.close()
    assert result["success"], result


def test_a_switch_is_pressed_on_its_raised_half_and_an_outlet_not_at_all():
    env = KitchenActEnv(family="switch", image=False, view_size=(320, 240))
    obs, _ = env.reset(seed=2010)  # a rocker tilted on: its lower half stands out
    policy = DetectionSkillPolicy()
    policy.reset(env, obs)
    assert policy.skill is not None and policy.skill.press
    assert abs(policy.skill.grasp[2] - true_skill(env).grasp[2]) < 0.005
    outlets = []
    for seed in range(2000, 2020):
        env.reset(seed=seed)
        outlets = [lb for lb in env._frame_labels if lb.part == "outlet"]
        if outlets:
            break
    assert outlets, "no outlet in view in 20 switch episodes"
    for lb in outlets:
        box = np.asarray(lb.bbox, float)
        centre = env.box_points(box).mean(axis=0)
        assert seen_skill(env, centre, box) is None  # sockets, no rocker: nothing to press
    env.close()


def test_a_switch_over_a_counter_is_pressed_from_above_it(monkeypatch):
    env = KitchenActEnv(family="switch", image=False, view_size=(160, 120))

    def pitch() -> float:  # of the fingers, down from the rocker's own normal
        return float(np.degrees(np.arccos(-env.fingers @ env.affordance.normal)))

    env.reset(seed=1002)  # a switch on a clear wall: pressed level
    assert pitch() < 1.0
    obs, _ = env.reset(seed=1000)  # over a counter: level, the forearm would sink into it
    assert 15.0 < pitch() < 25.0 and env.fingers[2] < 0.0
    monkeypatch.setattr(act, "SWITCH_PITCHES", np.radians([0.0]))
    assert env._approach(env.targets[0], env.side) is None
    policy = SkillPolicy()
    obs, info = _skill_episode(env, policy, obs)
    assert info["is_success"] and sum(int(w.number) for w in env.data.warning) == 0
    env.close()


def test_a_mixers_lever_is_pushed_down_from_above():
    env = KitchenActEnv(family="faucet", image=False, view_size=(160, 120))
    obs, info = env.reset(seed=1003)
    assert info["target_part"] == "faucet"  # a mixer: its lever hinged across the hand
    skill = true_skill(env)
    lever = env.model.jnt_bodyid[env.affordance.joint]
    top = max(env.data.geom_xpos[g][2] for g in range(env.model.ngeom)
              if env.model.geom_bodyid[g] == lever)  # fmt: skip
    assert skill.press and skill.push[2] == -1.0 and skill.grasp[2] > top
    start = _joint_value(env)
    policy = SkillPolicy()
    obs, info = _skill_episode(env, policy, obs)
    assert info["is_success"] and not policy.skill.handed_over  # pushed, never grasped
    assert _joint_value(env) - start >= 0.3 and obs["gripper"][0] < 0.2  # shut throughout
    env.close()


def test_a_switch_whose_rockers_top_is_hidden_is_pressed_again_further_up():
    env = KitchenActEnv(image=False, view_size=(320, 240))
    obs, info = env.reset(seed=2056)  # a wall cabinet hides the rocker's upper half
    assert info["family"] == "switch"
    policy = DetectionSkillPolicy()
    obs, info = _skill_episode(env, policy, obs)
    first, again = policy.skill, policy.skill.then
    assert first.grasp[2] < true_skill(env).grasp[2] - 0.01  # the seen middle lies low
    assert again is not None and again.grasp[2] > first.grasp[2] + 0.01
    assert info["is_success"] and first.handed_over
    env.close()


def test_a_knob_just_past_reach_from_the_start_pose_is_still_acted_on():
    """The start pose turns the shoulder away from the target drawn within its reach: the
    nearest detection at most `PAST_REACH` beyond it is taken where none is within it."""
    env = KitchenActEnv(image=False, view_size=(320, 240))
    obs, info = env.reset(seed=2012)
    assert info["family"] == "door" and info["target_part"] == "knob"
    seen = env.detections
    assert env.detection_targets(seen) == []
    ranked = env.detection_targets(seen, beyond=skills.PAST_REACH)
    distances = [float(np.linalg.norm(point - env.shoulder())) for point, _ in ranked]
    assert ranked and distances == sorted(distances)  # nearest first
    assert distances[-1] < REACH + skills.PAST_REACH
    obs, info = _skill_episode(env, DetectionSkillPolicy(), obs)
    assert info["is_success"]
    env.close()


def test_a_faucet_handle_turns_along_its_short_arc():
    env = KitchenActEnv(family="faucet", image=False, view_size=(160, 120))
    obs, info = env.reset(seed=1010)
    assert info["target_part"] == "faucet_handle"  # hinged about its post, held 2-3 cm off it
    start = _joint_value(env)
    obs, info = _skill_episode(env, SkillPolicy(), obs)
    assert info["is_success"]
    assert abs(_joint_value(env) - start) >= 0.3
    env.close()


def test_where_a_try_moves_nothing_the_next_detection_is_tried():
    env = KitchenActEnv(image=False, view_size=(320, 240))
    obs, info = env.reset(seed=2088)  # the best-placed knob's grasp holds nothing
    assert info["family"] == "door"
    policy = DetectionSkillPolicy()
    policy.reset(env, obs)
    first = policy.skill
    assert first is not None and policy.skills
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
    assert first.failed and policy.skill is not first
    assert info["is_success"]
    env.close()


# -- acting on seen motion: predicted, felt, through Baxter's own sensors -------------------
def test_the_robots_view_passes_baxters_own_sensors_and_refuses_the_rest(drawer_env):
    env = drawer_env
    env.reset(seed=SKILL_SEEDS["drawer"])
    view = RobotView(env)
    for name in sorted(SENSORS):
        getattr(view, name)  # each is there
    np.testing.assert_array_equal(view.tip_position, env.tip_position)
    for name in ("model", "data", "scene", "progress", "affordance", "targets", "joint_affordance",
                 "_frame_labels", "_head", "step", "reset", "unwrapped"):  # fmt: skip
        with pytest.raises(AttributeError, match="not one of Baxter's own sensors"):
            getattr(view, name)
    with pytest.raises(AttributeError, match="read-only"):
        view.fingers = np.zeros(3)
    assert RobotView(view)._env is env  # a view of a view is the same view


def _mirrored_hinges(env):
    """The episode's detections with every hinge put on the part's other side (mirrored
    across the point of its axis line nearest the box's centre ray), turning the other way,
    so that the part still opens outwards at the grasp: a wrong guess of a door's side."""
    det = env.detections
    m, k = det.motion, env.seen_intrinsics
    axes, origins = m.axes.copy(), m.origins.copy()
    for i in np.nonzero(m.types == 0)[0]:
        o, a = origins[i].astype(float), axes[i].astype(float)
        cx, cy = (det.boxes[i, :2] + det.boxes[i, 2:]) / 2
        centre = np.array([(cx - k.cx) / k.fx, (cy - k.cy) / k.fy, 1.0]) * o[2]
        off = o - centre
        off -= (off @ a) * a
        origins[i], axes[i] = o - 2 * off, -a
    return dataclasses.replace(det, motion=BoxMotions(m.types, axes, origins, m.diagonals))


def _run_from(env, policy, obs):
    policy.reset(env, obs)
    info = {}
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        if terminated or truncated:
            return info


def _door_opens(guess):
    """Whether door seed 3006 (a bar handle) opens with the "predicted" and with the "felt"
    motion when its detections' motion is `guess(env)`; both policies see only Baxter's
    own sensors (`RobotView`)."""
    env = KitchenActEnv(family="door", image=False, view_size=(320, 240))
    outcomes = {}
    for motion in ("predicted", "felt"):
        obs, info = env.reset(seed=3006)
        assert info["target_part"] == "bar_handle"
        env.detections = guess(env)
        policy = DetectionSkillPolicy(motion)
        outcomes[motion] = _run_from(env, policy, obs)["is_success"]
        assert isinstance(policy.env, RobotView)
    env.close()
    return outcomes


def test_a_door_opens_on_felt_motion_from_a_wrong_hinge_side():
    """The true boxes with their motion, the hinge put on the wrong side: pulled along that
    arc ("predicted") the door does not open; "felt", the hand follows the way the door
    gives and fits its hinge from its own path, and opens it."""
    assert _door_opens(_mirrored_hinges) == {"predicted": False, "felt": True}


def _hinges_at_the_handle(env):
    """The episode's detections with every hinge put through the front of its box's part
    (where the depth lifts the box to): a door said to turn in place at its handle."""
    det = env.detections
    m, pose = det.motion, env.seen_pose
    origins = m.origins.copy()
    for point, box in env.detection_targets(det):
        i = int(np.nonzero(np.all(np.isclose(det.boxes, box), axis=1))[0][0])
        if m.types[i] == 0:
            origins[i] = pose.world_to_camera(point[None])[0]
    return dataclasses.replace(det, motion=BoxMotions(m.types, m.axes, origins, m.diagonals))


def test_a_door_whose_hinge_is_predicted_at_its_handle_opens_on_felt_motion():
    """A door's hinge predicted at the handle (a turn in place, which no door makes):
    "felt" pulls straight out instead and feels the hinge as the door gives (so placed, it
    opened 8 of the doors of seeds 3000-3011, 1 without the straight pull)."""
    assert _door_opens(_hinges_at_the_handle) == {"predicted": False, "felt": True}


@pytest.mark.parametrize("family", ["door", "stove_knob"])
def test_the_detections_motion_opens_a_part_as_its_joint_does(family):
    """With the true boxes' motion, a policy that reads nothing of the simulator opens the
    part that the privileged one opens (its hinge, held and turned from the hand alone)."""
    env = KitchenActEnv(family=family, image=False, view_size=(320, 240))
    obs, _ = env.reset(seed=3000)
    assert _run_from(env, DetectionSkillPolicy("predicted"), obs)["is_success"]
    env.close()
    with pytest.raises(ValueError, match="unknown motion"):
        DetectionSkillPolicy("guessed")
