"""`KitchenReachGoal-v1`: the reach as a goal-conditioned environment, for hindsight
relabelling."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from kitchen_sim.envs.reach import KitchenReachEnv

# the goal-conditioned `observation` vector, in order (positions and velocities in `frame`)
GOAL_OBSERVATION = (
    ("gripper_pos", 3),
    ("gripper_vel", 3),
    ("servo_lead", 3),  # where the tip's servo goal runs ahead of the tip ("ee" control)
    ("joint_pos", 7),
    ("joint_vel", 7),
    ("arm", 1),  # +1 left, -1 right
)
# what the benchmark's reach task observes of Baxter (`kitchen_sim.benchmark.OBSERVATION`):
# an agent trained on it runs on the benchmark's episodes
SENSOR_OBSERVATION = (("gripper_pos", 3), ("joint_pos", 7), ("joint_vel", 7))
LAYOUTS = {"full": GOAL_OBSERVATION, "sensors": SENSOR_OBSERVATION}
GOALS = ("true", "seen")


class KitchenReachGoalEnv(KitchenReachEnv):
    """`KitchenReachEnv` as a goal-conditioned environment (`KitchenReachGoal-v1`): the
    same episodes, actions, success and termination, observed for hindsight relabelling.

    Defaults differ from `KitchenReachEnv` where learning asks: `frame="base"`,
    `image=False`, `reward_type="sparse"`, and longer steps (`max_step=0.05`,
    `frame_skip=25`, `max_steps=50`: a straight reach takes about 28 steps instead of 64,
    so rewards are fewer steps away); every other argument is `KitchenReachEnv`'s.

    ## Observation space (Dict), the convention of gymnasium-robotics' goal environments
    | key | space | meaning |
    |---|---|---|
    | observation | Box((24,)) | `GOAL_OBSERVATION`: tip, tip velocity, servo lead, joints, arm |
    | desired_goal | Box((3,)) | where the detections say the target is, in `frame` |
    | achieved_goal | Box((3,)) | the gripper tip, in `frame` |
    (plus image and depth when asked for). `layout="sensors"` keeps of `observation` what
    the benchmark's tasks observe of Baxter (`SENSOR_OBSERVATION`: tip and joints, 17).
    `desired_goal` is the point that the best reachable detection of the target category
    lifts to (`detection_goal`), fixed at reset; with the ground-truth detector
    (`detector=None`) it is the true target surface's point closest to the tip, unless
    `goal="seen"`: then the best reachable true box's, as the benchmark's `target_point`.
    With no reachable detection it is the tip itself (`info["has_goal"]` False). The
    reward is `compute_reward(achieved_goal, desired_goal, info)`, vectorised over leading
    axes; success, and so termination, stays `KitchenReachEnv`'s (the tip
    within `success_distance` of a true target surface).
    `info` adds `has_goal` and `goal_distance` (tip to desired goal, metres).
    """

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        frame: str = "base",
        image: bool = False,
        reward_type: str = "sparse",
        max_step: float = 0.05,
        frame_skip: int = 25,
        max_steps: int = 50,
        layout: str = "full",
        goal: str = "true",
        **kwargs: Any,
    ) -> None:
        if layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {tuple(LAYOUTS)}, got {layout!r}")
        if goal not in GOALS:
            raise ValueError(f"goal must be one of {GOALS}, got {goal!r}")
        self.layout, self.goal = layout, goal
        super().__init__(
            render_mode,
            frame=frame,
            image=image,
            reward_type=reward_type,
            max_step=max_step,
            frame_skip=frame_skip,
            max_steps=max_steps,
            **kwargs,
        )

    def _state_spaces(self) -> dict[str, spaces.Space]:
        size = sum(n for _, n in LAYOUTS[self.layout])
        return {
            "observation": spaces.Box(-np.inf, np.inf, (size,), np.float64),
            "achieved_goal": spaces.Box(-np.inf, np.inf, (3,), np.float64),
            "desired_goal": spaces.Box(-np.inf, np.inf, (3,), np.float64),
        }

    def _begin(self) -> None:
        self._desired = self._desired_goal()

    def _desired_goal(self) -> np.ndarray:
        """The desired goal, world frame (see the class docstring)."""
        truth = self.detector is None and self.goal == "true"
        point = self.closest_target_point()[1] if truth else self.detection_goal()
        self._has_goal = point is not None
        return self.tip_position if point is None else point

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """The reward for reaching `achieved_goal` when `desired_goal` was asked for (3-D
        points along the last axis, any leading axes, as hindsight relabelling passes them;
        `info` is unused). A float for single points, else an array of the leading shape."""
        distance = np.linalg.norm(
            np.asarray(achieved_goal, np.float64) - np.asarray(desired_goal, np.float64), axis=-1
        )
        return self.reward(distance)

    def _step_reward(self, obs: dict[str, Any], distance: float, info: dict[str, Any]) -> float:
        return float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))

    def _info(self, distance: float | None = None) -> dict[str, Any]:
        info = super()._info(distance)
        info["has_goal"] = self._has_goal
        info["goal_distance"] = float(np.linalg.norm(self.tip_position - self._desired))
        return info

    def observation(self) -> dict[str, Any]:
        """The goal-conditioned observation now (see the class docstring)."""
        tip = self.tip_position
        achieved = self.to_frame(tip)
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._tip_site, velocity, 0
        )
        lead = self._tip_goal - tip if self.control == "ee" else np.zeros(3)
        state = {
            "gripper_pos": achieved,
            "gripper_vel": self.to_frame(velocity[3:], vector=True),
            "servo_lead": self.to_frame(lead, vector=True),
            "joint_pos": self.data.qpos[self._qadr],
            "joint_vel": self.data.qvel[self._dadr],
            "arm": [1.0 if self.side == "left" else -1.0],
        }
        obs: dict[str, Any] = {
            "observation": np.concatenate([state[k] for k, _ in LAYOUTS[self.layout]]),
            "achieved_goal": achieved,
            "desired_goal": self.to_frame(self._desired),
        }
        self._add_images(obs)
        return obs
