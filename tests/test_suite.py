import unittest

import numpy as np
import pytest

pytest.importorskip("dm_control")
from dm_control.rl import control
from dm_env import test_utils

from kitchen_sim import suite


def _env(max_steps: int = 4, task: str = "reach", **kwargs) -> control.Environment:
    task_kwargs = {"random": 0, "image_size": (64, 48), "max_steps": max_steps, **kwargs}
    return suite.load(task, task_kwargs=task_kwargs)


class SuiteConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's own conformance checks: specs, first/mid/last steps, reset after the end."""

    def make_object_under_test(self):
        return _env()

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(10):
            yield rng.uniform(-1, 1, 3).astype(np.float32)


class ActSuiteConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """The same checks on "act": the arm, the wrist roll and the gripper."""

    def make_object_under_test(self):
        return _env(task="act", family="drawer", image_size=(160, 120))

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(10):
            yield rng.uniform(-1, 1, 5).astype(np.float32)


def test_a_real_dm_control_environment_that_renders_and_steps_the_same_data():
    env = _env(max_steps=2, image=False)
    assert isinstance(env, control.Environment)
    first = env.reset()
    assert first.first() and set(first.observation) == set(env.observation_spec())
    pixels = env.physics.render(48, 64, camera_id=env.task.camera)
    assert pixels.shape == (48, 64, 3) and pixels.std() > 0
    tip = first.observation["gripper_pos"]
    steps = [env.step(np.array([0.0, 0.0, -1.0], np.float32)) for _ in range(3)]
    assert steps[0].mid() and steps[1].last() and steps[1].discount == 1.0  # step limit
    assert steps[1].observation["gripper_pos"][2] < tip[2] - 0.005  # the physics moved it
    assert steps[2].first()  # the next step starts a new episode, a new kitchen
    assert env.physics.data.ptr is env.task.env.data


def test_success_terminates_with_discount_zero():
    from kitchen_sim.policies import OraclePolicy

    env = _env(max_steps=150, image=False)
    timestep = env.reset()
    policy = OraclePolicy()
    policy.reset(env.task.env, timestep.observation)
    while not timestep.last():
        timestep = env.step(policy.act(timestep.observation))
    assert timestep.discount == 0.0 and timestep.reward > 0


def test_the_drawer_skill_opens_a_drawer_and_terminates_with_discount_zero():
    from kitchen_sim.skills import SkillPolicy

    env = _env(max_steps=250, task="act", family="drawer", image=False, view_size=(160, 120))
    timestep = env.reset()
    policy = SkillPolicy()
    policy.reset(env.task.env, timestep.observation)
    while not timestep.last():
        timestep = env.step(policy.act(timestep.observation))
    assert timestep.discount == 0.0 and timestep.observation["progress"][0] >= 1.0


def test_unknown_task_is_refused():
    with pytest.raises(ValueError, match="reach, act"):
        suite.load("stack")
