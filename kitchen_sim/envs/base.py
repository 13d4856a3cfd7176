"""What every kitchen environment shares: the reach and view constants, differential IK for
Baxter's arms, and giving a freed kitchen's memory back."""

from __future__ import annotations

import ctypes
import dataclasses
from typing import Any

import mujoco
import numpy as np

from kitchen_sim.labels import LabelParams
from kitchen_sim.robot.baxter import ARM_JOINTS, baxter_spec
from kitchen_sim.scene.builder import Scene, yaw_quat
from kitchen_sim.scene.spec import CLOSE_VIEW

# Baxter close to the counter, head tilted down, doors shut (an open door would hit it).
REACH_RANDOMIZATION = dataclasses.replace(CLOSE_VIEW, open_probability=0.0)
REACH = 1.0  # metres from the shoulder (s1) that targets may lie within (faucets sit ~0.95 m)
MIN_HEIGHT = 0.7  # metres above the floor; the close views rarely label anything lower
RENDER_MODES = ("rgb_array", "depth_array")
VIEW_LABELS = LabelParams(min_pixels=12)  # what counts as seen in the head camera's view
# the head camera's view that labels the targets, feeds the detector and lifts its boxes
# (whatever size the image observation is: at 64x64 a switch is a few pixels)
VIEW_SIZE = (320, 240)
FRAMES = ("world", "base")
REWARD_TYPES = ("dense", "sparse")


def return_freed_memory() -> None:
    """Give the heap's free pages back to the system. Every reset frees a whole kitchen
    (model, data, GL context: tens of MB in many blocks) and glibc's allocator keeps such
    pages; without this, resident memory grew by a quarter over a hundred resets."""
    if _malloc_trim is not None:
        _malloc_trim(0)


_malloc_trim: Any
try:
    _malloc_trim = ctypes.CDLL("libc.so.6").malloc_trim
except (OSError, AttributeError):  # not glibc: nothing to do
    _malloc_trim = None


class ArmIK:
    """Differential IK for one arm with mink, on a model of Baxter alone (the kitchen's
    free objects are not the solver's business). The model is built once and moved to
    where each scene places Baxter (`place`)."""

    def __init__(self, side: str, orientation_cost: float = 0.03) -> None:
        import mink

        self.model = baxter_spec().compile()  # the head camera does not move the arm
        self._root = self.model.body("base").id
        self.configuration = mink.Configuration(self.model)
        # soft orientation by default: fingers along the line from the shoulder to the goal,
        # level across, so the arm reaches out straight; with level fingers, low knobs and
        # handles folded the forearm back into the torso
        self.task = mink.FrameTask(
            f"{side}_tip", "site", position_cost=1.0, orientation_cost=orientation_cost
        )
        self.posture = mink.PostureTask(self.model, cost=1e-3)
        self.limits = [mink.ConfigurationLimit(self.model)]
        self.side = side
        self.names = [self.model.joint(i).name for i in range(self.model.njnt)]
        self.arm = np.array([self.names.index(f"{side}_{j}") for j in ARM_JOINTS])
        self._mink = mink

    def place(self, scene: Scene) -> None:
        """Stand the solver's Baxter where `scene` has it; forget the last episode."""
        self.model.body_pos[self._root][:2] = scene.spec.robot.pos
        self.model.body_quat[self._root] = yaw_quat(scene.spec.robot.yaw)
        data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, data)
        self.shoulder = data.xpos[self.model.body(f"{self.side}_lower_shoulder").id].copy()
        self.scene_adr = np.array([scene.model.joint(f"baxter/{n}").qposadr[0] for n in self.names])
        self.posture_set = False
        self.command: np.ndarray | None = None

    def solve(
        self,
        data: mujoco.MjData,
        target: np.ndarray,
        iterations: int = 2,
        fingers: np.ndarray | None = None,
        roll: float = 0.0,
    ) -> np.ndarray:
        """Joint positions of the arm that move its tip towards `target` (world, metres).

        The fingers point along `fingers` (a world direction; default: from the shoulder to
        the target), and close along the horizontal line across them, turned by `roll`
        radians about the fingers (right-handed about their direction).
        """
        mink = self._mink
        q = data.qpos[self.scene_adr].copy()
        # continue from the last command while the servos follow it (within 0.2 rad): solving
        # from the lagging measured joints made successive commands disagree and the arm
        # dither; two iterations from the last command track as well as three did from q
        if self.command is not None and np.abs(q[self.arm] - self.command).max() < 0.2:
            q[self.arm] = self.command
        self.configuration.update(q)
        if not self.posture_set:
            self.posture.set_target(q)
            self.posture_set = True
        target = np.asarray(target, dtype=np.float64)
        z = target - self.shoulder if fingers is None else np.asarray(fingers, np.float64)
        z = z / max(float(np.linalg.norm(z)), 1e-6)
        y = np.cross([0.0, 0.0, 1.0], z)  # the line the fingers close along
        y /= max(float(np.linalg.norm(y)), 1e-6)
        x = np.cross(y, z)
        c, s = np.cos(roll), np.sin(roll)
        x, y = c * x + s * y, c * y - s * x
        rotation = np.column_stack([x, y, z])
        self.task.set_target(
            mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), target)
        )
        dt = 0.05
        for _ in range(iterations):
            v = mink.solve_ik(
                self.configuration,
                [self.task, self.posture],
                dt,
                "daqp",
                damping=1e-3,
                limits=self.limits,
            )
            self.configuration.integrate_inplace(v, dt)
        self.command = self.configuration.q[self.arm].copy()
        return self.command.copy()
