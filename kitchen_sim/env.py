"""Gymnasium environments: Baxter reaches the functional areas that detections point to.

`KitchenReach-v0` is registered when `kitchen_sim` is imported.
"""

from __future__ import annotations

import ctypes
import dataclasses
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from kitchen_sim.camera import CameraPose, Intrinsics, camera_intrinsics, camera_pose
from kitchen_sim.detections import Detections, Detector
from kitchen_sim.labels import LabelParams, render_labelled
from kitchen_sim.ontology import CATEGORIES, NUM_CLASSES, category
from kitchen_sim.render import FAST_RENDER, Frame, Renderer
from kitchen_sim.robot.baxter import ARM_JOINTS, READY_POSE, apply_home, baxter_spec
from kitchen_sim.scene.build import build
from kitchen_sim.scene.builder import Scene, yaw_quat
from kitchen_sim.scene.kitchen import sample_kitchen
from kitchen_sim.scene.spec import CLOSE_VIEW, Randomization

# Baxter close to the counter, head tilted down, doors shut (an open door would hit it).
REACH_RANDOMIZATION = dataclasses.replace(CLOSE_VIEW, open_probability=0.0)
REACH = 1.0  # metres from the shoulder (s1) that targets may lie within (faucets sit ~0.95 m)
MIN_HEIGHT = 0.7  # metres above the floor; the close views rarely label anything lower
RENDER_MODES = ("rgb_array", "depth_array")


class KitchenReachEnv(gym.Env):
    """Reach a functional area of a named category with Baxter's arm.

    An episode samples a kitchen from the seed, places Baxter close to its counters, and
    names a target category with at least one instance that the head camera sees and the
    arm can reach: `target` (a category name such as "turn_water"), or by default the
    category of a visible, reachable instance drawn at random (so categories come up as
    often as their instances do). The arm on the target's side is the active one. Success:
    the gripper tip comes within `success_distance` of the target area's surface.

    ## Action space
    | mode | space | meaning |
    |---|---|---|
    | "ee" (default) | Box(-1, 1, (3,)) | tip displacement x `max_step` m, world frame (mink IK) |
    | "joint" | Box(-1, 1, (7,)) | joint velocity, times `max_joint_speed` rad/s, for one step |

    ## Observation space (Dict)
    | key | space | meaning |
    |---|---|---|
    | image | Box(0, 255, (H, W, 3), uint8) | head camera RGB (unless `image=False`) |
    | depth | Box(0, inf, (H, W, 1), float32) | head camera depth, metres (with `depth=True`) |
    | joint_pos, joint_vel | Box((7,)) | the active arm's joints |
    | gripper_pos | Box((3,)) | the tip, world frame, metres |
    | target_category | Discrete(12) | category id of the target (1..11) |
    | detections | Box((K, 6)) | top-K detections at reset: x0, y0, x1, y1, category, score |

    Detections come from the head camera's view at reset (the scene is static; rows of -1
    pad; `env.detections` holds them as `kitchen_sim.detections.Detections`). The detector
    is any callable image -> `Detections`, such as `dfsu.detector.Detector`; by default
    (`detector=None`) the scene's own labels, so the environment runs without torch.

    Actions must be finite: a NaN or infinite action raises `ValueError` and changes nothing.

    Reward: `-distance` to the target surface each step, plus `success_bonus` on success;
    `info` holds `distance`, `reward_distance`, `reward_success`, `is_success`, the target's
    fixture and part. The episode terminates on success and truncates after `max_steps`.
    """

    metadata = {  # noqa: RUF012  (gymnasium's own convention)
        "render_modes": list(RENDER_MODES),
        "render_fps": 25,
    }

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        image_size: tuple[int, int] = (128, 128),
        image: bool = True,
        depth: bool = False,
        detector: Detector | None = None,
        top_k: int = 64,
        control: str = "ee",
        max_steps: int = 150,
        success_distance: float = 0.03,
        max_step: float = 0.02,
        max_joint_speed: float = 1.0,
        frame_skip: int = 10,
        success_bonus: float = 10.0,
        randomization: Randomization = REACH_RANDOMIZATION,
        target: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        if control not in ("ee", "joint"):
            raise ValueError(f"control must be 'ee' or 'joint', got {control!r}")
        self.target = target
        self._target_id = 0
        if target is not None:
            try:
                self._target_id = category(target).id
            except KeyError as exc:
                raise ValueError(f"target: {exc.args[0]}") from None
        self.render_mode = render_mode
        self.width, self.height = image_size
        self.use_depth = depth
        self.detector = detector
        self.top_k = top_k
        self.control = control
        self.max_steps = max_steps
        self.success_distance = success_distance
        self.max_step = max_step
        self.max_joint_speed = max_joint_speed
        self.frame_skip = frame_skip
        self.success_bonus = success_bonus
        self.randomization = randomization
        self.observe_image = image
        obs: dict[str, spaces.Space] = {
            "joint_pos": spaces.Box(-np.inf, np.inf, (7,), np.float64),
            "joint_vel": spaces.Box(-np.inf, np.inf, (7,), np.float64),
            "gripper_pos": spaces.Box(-np.inf, np.inf, (3,), np.float64),
            "target_category": spaces.Discrete(NUM_CLASSES),
            "detections": spaces.Box(-1.0, np.inf, (top_k, 6), np.float32),
        }
        if image:
            obs["image"] = spaces.Box(0, 255, (self.height, self.width, 3), np.uint8)
        if depth:
            obs["depth"] = spaces.Box(0.0, np.inf, (self.height, self.width, 1), np.float32)
        self.observation_space = spaces.Dict(obs)
        dim = 3 if control == "ee" else 7
        self.action_space = spaces.Box(-1.0, 1.0, (dim,), np.float32)
        self.scene: Scene | None = None
        self._renderer: Renderer | None = None
        self._iks: dict[str, _ArmIK] = {}  # per side: Baxter alone, moved to each scene
        self.detections = Detections.empty()

    # -- episode ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        draws = 50 if self.target is None else 500  # one faucet per kitchen, so: more draws
        for _ in range(draws):  # a kitchen with a visible, reachable target
            scene_seed = int(self.np_random.integers(2**31))
            if self._load(scene_seed):
                break
        else:
            wanted = f"a reachable {self.target} area" if self.target else "a reachable area"
            raise RuntimeError(f"no kitchen with {wanted} in {draws} draws")
        self._steps = 0
        self._tip_goal = self.data.site_xpos[self._tip_site].copy()
        return self.observation(), self._info()

    def _load(self, scene_seed: int) -> bool:
        self.close()  # the last kitchen's GL context, before its model goes
        self.scene = scene = build(sample_kitchen(scene_seed, rand=self.randomization))
        _return_freed_memory()
        self.model = scene.model
        # resting objects and shut doors sleep (the arm's actuated trees never do, and a
        # touch wakes what it touches): a third of the physics cost per step
        self.model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
        self.data = scene.make_data()
        apply_home(self.model, self.data, "baxter/", READY_POSE)
        for side in ("left", "right"):  # open hands: a knob or handle fits between the fingers
            act = self.model.actuator(f"baxter/{side}_gripper").id
            self.data.ctrl[act] = self.model.actuator_ctrlrange[act][1]
        mujoco.mj_forward(self.model, self.data)
        self._renderer = Renderer(self.model, self.width, self.height, FAST_RENDER)
        view = render_labelled(scene, self.data, self._renderer, LabelParams(min_pixels=12))
        candidates = []
        for lb in view.labels:
            point = self._area_centre(scene.areas[lb.instance_id - 1].geoms)
            candidates += [(lb, side) for side in ("left", "right") if self.reachable(point, side)]
        if self.target is not None:
            candidates = [c for c in candidates if c[0].category_id == self._target_id]
        if not candidates:
            return False
        lb, side = candidates[int(self.np_random.integers(len(candidates)))]
        self.target_category = lb.category_id
        # every reachable instance of the category counts; the arm is the chosen one's
        self.targets = [
            c[0] for c in candidates if c[0].category_id == lb.category_id and c[1] == side
        ]
        self.side = side
        self._arm_joints = [f"baxter/{side}_{j}" for j in ARM_JOINTS]
        self._qadr = np.array([self.model.joint(j).qposadr[0] for j in self._arm_joints])
        self._dadr = np.array([self.model.joint(j).dofadr[0] for j in self._arm_joints])
        self._act = np.array([self.model.actuator(j).id for j in self._arm_joints])
        self._tip_geom = self.model.geom(f"baxter/{side}_tip").id
        self._tip_site = self.model.site(f"baxter/{side}_tip").id
        self._target_geoms = np.array(
            [
                self.model.geom(g).id
                for t in self.targets
                for g in scene.areas[t.instance_id - 1].geoms
            ]
        )
        if side not in self._iks:
            self._iks[side] = _ArmIK(side)
        self._ik = self._iks[side]
        self._ik.place(scene)
        self._robot_geoms = np.array(
            [self.model.body(b).name.startswith("baxter/") for b in self.model.geom_bodyid]
        )
        self._frame_labels = view.labels
        self._head = view.frame
        self._detect()
        return True

    def reachable(self, point: np.ndarray, side: str | None = None) -> bool:
        """Whether a world point lies within the reach of an arm (default: the active one):
        `REACH` from its shoulder and above `MIN_HEIGHT`."""
        shoulder = self.data.xpos[self.model.body(f"baxter/{side or self.side}_lower_shoulder").id]
        return bool(np.linalg.norm(point - shoulder) < REACH and point[2] > MIN_HEIGHT)

    def _area_centre(self, geoms: Sequence[str]) -> np.ndarray:
        ids = [self.model.geom(g).id for g in geoms]
        return self.data.geom_xpos[ids].mean(axis=0)

    # -- stepping -----------------------------------------------------------------------
    def step(self, action):
        self.apply_action(action)
        for _ in range(self.frame_skip):
            mujoco.mj_step(self.model, self.data)
        self._steps += 1
        distance = self.distance()
        success = distance <= self.success_distance
        truncated = self._steps >= self.max_steps and not success
        obs, info = self.observation(), self._info(distance)
        return obs, self.reward(distance), bool(success), bool(truncated), info

    def apply_action(self, action: np.ndarray) -> None:
        """Set the arm's position servos for one step of `action` (the physics is not
        stepped: `step` does that, as does dm_control's `Environment` over the suite's
        task). A NaN, infinite or misshapen action raises `ValueError`, changing nothing."""
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(
                f"action must have shape {self.action_space.shape}, got {action.shape}"
            )
        if not np.isfinite(action).all():
            raise ValueError(f"action must be finite (no NaN or inf), got {action.tolist()}")
        action = np.clip(action, -1.0, 1.0)
        q = self.data.qpos[self._qadr].copy()
        dt = self.model.opt.timestep * self.frame_skip
        if self.control == "ee":
            # the goal runs ahead of the lagging servos, but never far from the tip
            tip = self.data.site_xpos[self._tip_site]
            self._tip_goal = np.clip(
                self._tip_goal + action * self.max_step, tip - 0.05, tip + 0.05
            )
            q_goal = self._ik.solve(self.data, self._tip_goal)
        else:
            q_goal = q + action * self.max_joint_speed * dt
        lo, hi = self.model.actuator_ctrlrange[self._act].T
        self.data.ctrl[self._act] = np.clip(q_goal, lo, hi)

    def reward(self, distance: float) -> float:
        """The reward at `distance` (metres, `distance()`) from the target surface: minus the
        distance, plus `success_bonus` within `success_distance`."""
        return -distance + (self.success_bonus if distance <= self.success_distance else 0.0)

    def distance(self) -> float:
        """Distance from the gripper tip to the nearest target area's surface, metres."""
        return self.closest_target_point()[0]

    def closest_target_point(self) -> tuple[float, np.ndarray]:
        """The distance from the gripper tip to the nearest target area's surface (metres)
        and that surface point (world frame)."""
        best, point = np.inf, np.zeros(3)
        fromto = np.zeros(6)
        for g in self._target_geoms:
            d = mujoco.mj_geomDistance(self.model, self.data, self._tip_geom, int(g), 1.0, fromto)
            if d < best:
                best, point = d, fromto[3:].copy()
        return float(max(best + self.model.geom_size[self._tip_geom][0], 0.0)), point

    def _info(self, distance: float | None = None) -> dict[str, Any]:
        d = self.distance() if distance is None else distance
        success = d <= self.success_distance
        t = self.targets[0]
        return {
            "distance": d,
            "reward_distance": -d,
            "reward_success": self.success_bonus if success else 0.0,
            "is_success": bool(success),
            "target": CATEGORIES[self.target_category - 1].name,
            "target_fixture": t.fixture,
            "target_part": t.part,
            "arm": self.side,
            "scene_seed": self.scene.spec.seed if self.scene else None,
        }

    # -- observations -------------------------------------------------------------------
    def head_view(
        self, self_filter: bool = False
    ) -> tuple[np.ndarray, np.ndarray, Intrinsics, CameraPose]:
        """The head camera's RGB, depth, intrinsics and pose now.

        With `self_filter`, the depth is `inf` where the camera sees Baxter itself, as a
        robot's self-filter removes its own body from what its sensors see.
        """
        frame = self.head_frame()
        depth = frame.depth
        if self_filter:
            depth = np.where(self.robot_pixels(frame.segmentation), np.inf, depth)
        return frame.rgb, depth, frame.intrinsics, frame.pose

    def head_frame(self) -> Frame:
        """The head camera's RGB, depth, segmentation (geom id per pixel), intrinsics and
        pose now."""
        assert self._renderer is not None and self.scene is not None
        return self._renderer.frame(self.data, self.scene.camera)

    def robot_pixels(self, segmentation: np.ndarray) -> np.ndarray:
        """Where a segmentation (geom id per pixel, -1 for none) shows Baxter itself."""
        return (segmentation >= 0) & self._robot_geoms[np.maximum(segmentation, 0)]

    @property
    def tip_position(self) -> np.ndarray:
        """The active arm's gripper tip now (world frame, metres)."""
        return self.data.site_xpos[self._tip_site].copy()

    def _detect(self) -> None:
        """Run the detector on the head camera's view (at reset: the scene is static, so
        one look tells where things are)."""
        if self.detector is None:
            self.detections = Detections.from_labels(self._frame_labels)
        else:
            found = self.detector(self._head.rgb)
            if not isinstance(found, Detections):
                raise TypeError(
                    "a detector must return kitchen_sim.detections.Detections, got "
                    f"{type(found).__name__}"
                )
            self.detections = found.sorted()
        self._detections = self.detections.to_array(self.top_k)

    def observation(self) -> dict[str, Any]:
        """The observation now (see the class docstring)."""
        assert self._renderer is not None and self.scene is not None
        obs: dict[str, Any] = {
            "joint_pos": self.data.qpos[self._qadr].copy(),
            "joint_vel": self.data.qvel[self._dadr].copy(),
            "gripper_pos": self.data.site_xpos[self._tip_site].copy(),
            "target_category": int(self.target_category),
            "detections": self._detections.copy(),
        }
        if self.observe_image:
            obs["image"] = self._renderer.rgb(self.data, self.scene.camera)
        if self.use_depth:
            depth = self._renderer.depth(self.data, self.scene.camera)
            obs["depth"] = np.minimum(depth, 1e3)[..., None].astype(np.float32)
        return obs

    def camera(self) -> tuple[Intrinsics, CameraPose]:
        assert self.scene is not None
        return (
            camera_intrinsics(self.model, self.scene.camera, self.width, self.height),
            camera_pose(self.model, self.data, self.scene.camera),
        )

    def render(self):
        if self.render_mode is None:
            return None
        rgb, depth, _, _ = self.head_view()
        return rgb if self.render_mode == "rgb_array" else np.minimum(depth, 1e3)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _return_freed_memory() -> None:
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


class _ArmIK:
    """Differential IK for one arm with mink, on a model of Baxter alone (the kitchen's
    free objects are not the solver's business). The model is built once and moved to
    where each scene places Baxter (`place`)."""

    def __init__(self, side: str) -> None:
        import mink

        self.model = baxter_spec().compile()  # the head camera does not move the arm
        self._root = self.model.body("base").id
        self.configuration = mink.Configuration(self.model)
        # soft orientation: fingers along the line from the shoulder to the goal, level
        # across, so the arm reaches out straight; with level fingers, low knobs and handles
        # folded the forearm back into the torso
        self.task = mink.FrameTask(f"{side}_tip", "site", position_cost=1.0, orientation_cost=0.03)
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

    def solve(self, data: mujoco.MjData, target: np.ndarray, iterations: int = 2) -> np.ndarray:
        """Joint positions of the arm that move its tip towards `target` (world, metres)."""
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
        z = target - self.shoulder  # fingers
        z /= max(float(np.linalg.norm(z)), 1e-6)
        y = np.cross([0.0, 0.0, 1.0], z)
        y /= max(float(np.linalg.norm(y)), 1e-6)
        rotation = np.column_stack([np.cross(y, z), y, z])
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
