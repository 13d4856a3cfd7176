"""`KitchenFind-v1`: look around, then reach."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from kitchen_sim.envs.base import VIEW_LABELS
from kitchen_sim.envs.reach import KitchenReachEnv
from kitchen_sim.labels import AreaLabel, render_labelled


class KitchenFindEnv(KitchenReachEnv):
    """Look, then reach (`KitchenFind-v1`): the target category has no instance in the head
    camera's first view, so Baxter must pan its head to find one before reaching it.

    An episode samples a kitchen as `KitchenReachEnv` does and names a category none of
    whose instances the first view shows, with an instance that an arm can reach and that a
    view between `pan_range` shows (the head has no tilt joint: its pitch is the scene's).
    Success, reward and termination are `KitchenReachEnv`'s.

    ## Action space
    `KitchenReachEnv`'s, with one more last component: head pan speed in [-1, 1], times
    `max_pan_step` radians per step (positive turns the head to Baxter's left).

    ## Observation space (Dict)
    `KitchenReachEnv`'s, plus `head_pan` (Box((1,)), radians). `detections` are those of the
    last view the detector saw. The detector looks again whenever the head has turned by
    `refresh_pan` or more since it last looked, as long as this episode's
    `detector_budget` of calls lasts; `info` counts `detector_calls` and
    `detector_budget_left`.
    """

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        max_pan_step: float = 0.1,
        pan_range: tuple[float, float] = (-1.2, 1.2),
        start_pan: tuple[float, float] = (0.6, 1.2),
        refresh_pan: float = 0.15,
        detector_budget: int = 32,
        max_steps: int = 250,
        **kwargs: Any,
    ) -> None:
        lo, hi = pan_range
        if not -1.39 <= lo < hi <= 1.39:
            raise ValueError(f"pan_range must lie within head_pan's (-1.39, 1.39), got {pan_range}")
        if detector_budget < 1:
            raise ValueError(f"detector_budget must be at least 1, got {detector_budget}")
        if not 0 <= start_pan[0] <= start_pan[1]:
            raise ValueError(f"start_pan must be 0 <= low <= high radians, got {start_pan}")
        self.max_pan_step = max_pan_step
        self.pan_range = (float(lo), float(hi))
        self.start_pan = start_pan
        self.refresh_pan = refresh_pan
        self.detector_budget = detector_budget
        super().__init__(render_mode, max_steps=max_steps, **kwargs)
        arm = 3 if self.control == "ee" else 7
        self.action_space = spaces.Box(-1.0, 1.0, (arm + 1,), np.float32)
        assert isinstance(self.observation_space, spaces.Dict)
        self.observation_space.spaces["head_pan"] = spaces.Box(-np.pi, np.pi, (1,), np.float64)

    def _turn_head(self) -> None:
        """The head starts turned to one side, by an angle drawn from `start_pan`."""
        side = 1.0 if self.np_random.random() < 0.5 else -1.0
        lo, hi = self.pan_range
        angle = float(np.clip(side * self.np_random.uniform(*self.start_pan), lo, hi))
        self._pan_adr = self.model.joint("baxter/head_pan").qposadr[0]
        self._pan_act = self.model.actuator("baxter/head_pan").id
        self.data.qpos[self._pan_adr] = angle
        self.data.ctrl[self._pan_act] = angle

    def _choose_targets(self, labels: Sequence[AreaLabel]) -> tuple[list[AreaLabel], str] | None:
        """A category absent from the first view, drawn among the reachable instances that
        the views across `pan_range` show (one every 0.3 rad)."""
        assert self.scene is not None and self._view is not None
        first = {lb.category_id for lb in labels}
        pan = self._pan_adr
        start = self.data.qpos[pan]
        around: dict[int, AreaLabel] = {}
        lo, hi = self.pan_range
        for angle in np.linspace(lo, hi, round((hi - lo) / 0.3) + 1):
            self.data.qpos[pan] = angle
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_camlight(self.model, self.data)  # the head camera moves with the head
            seen = render_labelled(self.scene, self.data, self._view, VIEW_LABELS).labels
            for lb in seen:
                if lb.category_id not in first:
                    around.setdefault(lb.instance_id, lb)
        self.data.qpos[pan] = start
        mujoco.mj_forward(self.model, self.data)
        return super()._choose_targets(sorted(around.values(), key=lambda lb: lb.instance_id))

    def _begin(self) -> None:
        self._pan_goal = float(self.data.qpos[self._pan_adr])
        self._looked_at = self._pan_goal
        self.detector_calls = 1  # the first view's

    @property
    def head_pan(self) -> float:
        return float(self.data.qpos[self._pan_adr])

    def apply_action(self, action: np.ndarray) -> None:
        """The arm's part as `KitchenReachEnv.apply_action`; the last component moves the
        head's pan servo goal. Bad actions raise `ValueError`, changing nothing."""
        action = self._checked(action)
        self._move_arm(action[:-1])
        lo, hi = self.pan_range
        step = float(action[-1]) * self.max_pan_step
        self._pan_goal = float(np.clip(self._pan_goal + step, lo, hi))
        self.data.ctrl[self._pan_act] = self._pan_goal

    def _look(self) -> None:
        """Run the detector again if the view has turned enough and the budget allows."""
        turned = abs(self.head_pan - self._looked_at) >= self.refresh_pan
        if not turned or self.detector_calls >= self.detector_budget:
            return
        assert self.scene is not None and self._view is not None
        if self.detector is None:  # the true labels of the new view
            view = render_labelled(self.scene, self.data, self._view, VIEW_LABELS)
            self._frame_labels, self._head = view.labels, view.frame
        else:
            self._head = self.head_frame()
        self._detect()
        self.detector_calls += 1
        self._looked_at = self.head_pan

    def observation(self) -> dict[str, Any]:
        obs = super().observation()
        obs["head_pan"] = np.array([self.head_pan])
        return obs

    def _info(self, distance: float | None = None) -> dict[str, Any]:
        info = super()._info(distance)
        info["detector_calls"] = self.detector_calls
        info["detector_budget_left"] = self.detector_budget - self.detector_calls
        return info
