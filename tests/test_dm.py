import unittest

import numpy as np
import pytest

dm_env = pytest.importorskip("dm_env")
from dm_env import test_utils  # noqa: E402

from kitchen_sim.dm import DmEnv  # noqa: E402
from kitchen_sim.env import KitchenReachEnv  # noqa: E402


def _env(max_steps: int = 4) -> DmEnv:
    return DmEnv(KitchenReachEnv(image_size=(64, 48), max_steps=max_steps), seed=0)


class DmEnvConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's own conformance checks: specs, first/mid/last steps, reset after the end."""

    def make_object_under_test(self):
        return _env()

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(10):
            yield rng.uniform(-1, 1, 3).astype(np.float32)


def test_step_limit_truncates_with_discount_one_and_the_next_step_resets():
    env = _env(max_steps=2)
    first = env.reset()
    assert first.first() and set(first.observation) == set(env.observation_spec())
    steps = [env.step(np.zeros(3, np.float32)) for _ in range(3)]
    assert steps[0].mid() and steps[1].last() and steps[1].discount == 1.0
    assert steps[2].first()
    env.close()
