"""dm_control suite-style environments (`pip install -e '.[dm]'`).

    from kitchen_sim import suite
    env = suite.load("reach", task_kwargs={"random": 0})
    timestep = env.reset()
    pixels = env.physics.render(240, 320, camera_id=env.task.camera)
    # dm_control.viewer.launch(env) for an interactive look, where a display exists

`load` returns a real `dm_control.rl.control.Environment` over a `dm_control.mujoco.Physics`
and a `Task`, so dm_control's wrappers (pixels, action noise...), its viewer and
`physics.render` work as with the Control Suite. The tasks are the gymnasium environments':
"reach" `KitchenReachEnv`'s, "act" `KitchenActEnv`'s (reach, then open, turn or switch).
Each episode samples a kitchen (dm_control's one-model convention gives way here: the
physics is reloaded with each episode's kitchen) and names a target; rewards, observations
and actions are the gymnasium environment's, as dm_env specs. Success ends an episode with
discount 0; the step limit ends it with discount 1.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from kitchen_sim.envs import KitchenActEnv, KitchenReachEnv
from kitchen_sim.render import before_gl

before_gl()  # dm_control may open a GL context as it loads
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.mujoco import wrapper  # noqa: E402
from dm_control.rl import control  # noqa: E402
from dm_control.suite import base  # noqa: E402
from dm_env import specs  # noqa: E402


class KitchenPhysics(dm_mujoco.Physics):
    """A dm_control `Physics` that takes over a kitchen's `MjData` (the same memory the task
    steps and observes)."""

    @classmethod
    def over(cls, data: mujoco.MjData) -> KitchenPhysics:
        return cls(wrapper.MjData(data))

    def take_over(self, data: mujoco.MjData) -> None:
        """Switch to another kitchen's data (a new episode's model)."""
        self._reload_from_data(wrapper.MjData(data))


def _spec(space: spaces.Space, name: str) -> specs.Array:
    if isinstance(space, spaces.Discrete):
        return specs.DiscreteArray(int(space.n), dtype=np.int64, name=name)
    if isinstance(space, spaces.Box):
        return specs.BoundedArray(space.shape, space.dtype, space.low, space.high, name=name)
    raise TypeError(f"no dm_env spec for {type(space).__name__} ({name})")


class ReachTask(base.Task):
    """Reach a functional area of the named (or drawn) category: `KitchenReachEnv`'s task
    as a dm_control `Task`. `env_kwargs` are `KitchenReachEnv`'s arguments."""

    env_class: type[KitchenReachEnv] = KitchenReachEnv

    def __init__(self, random: Any = None, **env_kwargs: Any) -> None:
        super().__init__(random)
        self.env = self.env_class(**env_kwargs)
        assert isinstance(self.env.observation_space, spaces.Dict)
        self._observation_spec = {
            k: _spec(s, k) for k, s in self.env.observation_space.spaces.items()
        }
        self._action_spec = _spec(self.env.action_space, "action")

    @property
    def camera(self) -> str:
        """The head camera's name in the physics (for `physics.render(camera_id=...)`)."""
        assert self.env.scene is not None
        return self.env.scene.camera

    def initialize_episode(self, physics: KitchenPhysics) -> None:
        self.env.reset(seed=int(self.random.randint(2**31)))
        physics.take_over(self.env.data)
        super().initialize_episode(physics)

    def before_step(self, action: np.ndarray, physics: KitchenPhysics) -> None:
        self.env.apply_action(action)

    def get_observation(self, physics: KitchenPhysics) -> dict[str, np.ndarray]:
        obs = self.env.observation()
        return {k: np.asarray(v, dtype=self._observation_spec[k].dtype) for k, v in obs.items()}

    def after_step(self, physics: KitchenPhysics) -> None:
        # the distance to the target, once per step, for the reward and the termination
        self._distance = self.env.distance()
        super().after_step(physics)

    def get_reward(self, physics: KitchenPhysics) -> float:
        return self.env.reward(self._distance)

    def get_termination(self, physics: KitchenPhysics) -> float | None:
        return 0.0 if self.env._success(self._distance) else None

    def observation_spec(self, physics: KitchenPhysics) -> dict[str, specs.Array]:
        return self._observation_spec

    def action_spec(self, physics: KitchenPhysics) -> specs.BoundedArray:
        return self._action_spec


class ActTask(ReachTask):
    """Reach a functional area and do what it affords (open, turn, switch):
    `KitchenActEnv`'s task. `env_kwargs` are `KitchenActEnv`'s arguments (`family`...)."""

    env_class = KitchenActEnv


TASKS = {"reach": ReachTask, "act": ActTask}


def load(
    task_name: str = "reach",
    task_kwargs: dict[str, Any] | None = None,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """A dm_control `Environment` for `task_name` (see `TASKS`), as `suite.load` gives.

    Args:
        task_kwargs: `random` (seed or `RandomState`) and the environment's arguments
            (`KitchenReachEnv`'s `image_size`, `image`, `depth`, `detector`, `target`,
            `max_steps`, ...; for "act", `KitchenActEnv`'s `family` too).
        environment_kwargs: passed to `control.Environment` (for example
            `flat_observation=True`).
    """
    if task_name not in TASKS:
        raise ValueError(f"unknown task {task_name!r}; expected one of: {', '.join(TASKS)}")
    task = TASKS[task_name](**(task_kwargs or {}))
    env = task.env
    env.reset(seed=int(task.random.randint(2**31)))  # a first kitchen to build the physics on
    physics = KitchenPhysics.over(env.data)
    step = env.model.opt.timestep * env.frame_skip
    return control.Environment(
        physics,
        task,
        # the limit counts steps as time / step, in floating point: half a step short of
        # max_steps ends the episode at exactly max_steps
        time_limit=(env.max_steps - 0.5) * step,
        n_sub_steps=env.frame_skip,
        **(environment_kwargs or {}),
    )
