"""A `dm_env` adapter for dm_control users (`pip install -e '.[dm]'`).

    from kitchen_sim.dm import DmEnv
    env = DmEnv(KitchenReachEnv(image=False), seed=0)
    timestep = env.reset()

Success ends an episode with discount 0 (terminal); the step limit ends it with discount
1 (truncated), as dm_env distinguishes the two.
"""

from __future__ import annotations

from typing import Any

import dm_env
import gymnasium as gym
import numpy as np
from dm_env import specs
from gymnasium import spaces


def _spec(space: spaces.Space, name: str) -> specs.Array:
    if isinstance(space, spaces.Discrete):
        return specs.DiscreteArray(int(space.n), dtype=np.int64, name=name)
    if isinstance(space, spaces.Box):
        return specs.BoundedArray(space.shape, space.dtype, space.low, space.high, name=name)
    raise TypeError(f"no dm_env spec for {type(space).__name__} ({name})")


class DmEnv(dm_env.Environment):
    """A gymnasium environment with Dict observations and a Box action, as a dm_env.

    Args:
        env: the environment (for example `KitchenReachEnv`).
        seed: seeds the first reset; later resets continue its generator.
    """

    def __init__(self, env: gym.Env, seed: int | None = None) -> None:
        if not isinstance(env.observation_space, spaces.Dict):
            raise TypeError("DmEnv needs a Dict observation space")
        self.env = env
        self._seed = seed
        self._done = True
        self._observation_spec = {k: _spec(s, k) for k, s in env.observation_space.spaces.items()}
        self._action_spec = _spec(env.action_space, "action")

    def reset(self) -> dm_env.TimeStep:
        obs, _ = self.env.reset(seed=self._seed)
        self._seed = None
        self._done = False
        return dm_env.restart(self._convert(obs))

    def step(self, action: np.ndarray) -> dm_env.TimeStep:
        if self._done:
            return self.reset()
        obs, reward, terminated, truncated, _ = self.env.step(action)
        self._done = terminated or truncated
        obs, reward = self._convert(obs), float(reward)
        if terminated:
            return dm_env.termination(reward, obs)
        if truncated:
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def _convert(self, obs: dict[str, Any]) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=self._observation_spec[k].dtype) for k, v in obs.items()}

    def observation_spec(self) -> dict[str, specs.Array]:
        return self._observation_spec

    def action_spec(self) -> specs.Array:
        return self._action_spec

    def close(self) -> None:
        self.env.close()
