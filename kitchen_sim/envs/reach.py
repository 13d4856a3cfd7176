"""`KitchenReach-v1`: Baxter reaches the functional areas that detections point to. Its
environment class is the base of the others (scene, robot placement, camera, IK, detector
calls)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from kitchen_sim.camera import (
    CameraPose,
    Intrinsics,
    backproject,
    camera_intrinsics,
    camera_pose,
    front_depths,
)
from kitchen_sim.detections import Detections, Detector
from kitchen_sim.envs.base import (
    FRAMES,
    MIN_HEIGHT,
    REACH,
    REACH_RANDOMIZATION,
    RENDER_MODES,
    REWARD_TYPES,
    VIEW_LABELS,
    VIEW_SIZE,
    ArmIK,
    return_freed_memory,
)
from kitchen_sim.labels import AreaLabel, render_labelled
from kitchen_sim.ontology import CATEGORIES, NUM_CLASSES, category
from kitchen_sim.render import OBSERVATION_RENDERS, VIEW_RENDER, Frame, Renderer
from kitchen_sim.robot.baxter import ARM_JOINTS, READY_POSE, SIDES, apply_home
from kitchen_sim.scene.build import build
from kitchen_sim.scene.builder import Scene
from kitchen_sim.scene.kitchen import sample_kitchen
from kitchen_sim.scene.spec import Randomization, SceneSpec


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
    | "ee" (default) | Box(-1, 1, (3,)) | tip displacement x `max_step` m in `frame` (mink IK) |
    | "joint" | Box(-1, 1, (7,)) | joint velocity, times `max_joint_speed` rad/s, for one step |

    ## Observation space (Dict)
    | key | space | meaning |
    |---|---|---|
    | image | Box(0, 255, (H, W, 3), uint8) | head camera RGB (unless `image=False`) |
    | depth | Box(0, inf, (H, W, 1), float32) | head camera depth, metres (with `depth=True`) |
    | joint_pos, joint_vel | Box((7,)) | the active arm's joints |
    | gripper_pos | Box((3,)) | the tip in `frame`, metres |
    | target_category | Discrete(12) | category id of the target (1..11) |
    | detections | Box((6K,)) | top-K detections at reset, rows of x0, y0, x1, y1, category, score |
    | target_point | Box((3,)) | the seen target's point in `frame` (with `seen_target=True`) |
    | target_box | Box((4,)) | the seen target's box, x0, y0, x1, y1 (with `seen_target=True`) |

    Detections come from the head camera's view at reset (the scene is static; rows of -1
    pad; `Detections.from_array` reads them back, and `env.detections` holds them). That
    view is drawn at `view_size` (default 320x240, the datasets' size), whatever the image
    observation's `image_size`: it labels which areas are seen (so an episode's targets do
    not depend on the image an agent asks for), feeds the detector, and its depth lifts the
    boxes; boxes are in its pixels. The
    seen target (`seen_target=True`) is what Baxter's own sensors tell of it: the best
    detection of the target category that the arm reaches, lifted by the head camera's
    depth (`detection_targets`); where none is, the tip's point and a box of -1. The
    detector is any callable image -> `Detections`, such as `dfsu.core.detector.Detector`; by
    default (`detector=None`) the scene's own labels, so the environment runs without torch.

    `frame="base"` gives every position, velocity and "ee" action in Baxter's base frame
    (x forward, y left, z up from the floor under the base), so that what an agent learns
    carries from one kitchen's layout to the next; "world" is the scene's frame.

    Image observations are drawn with `observation_render`'s settings
    (`kitchen_sim.render.OBSERVATION_RENDERS`): "coarse" (the default) tessellates round
    shapes and boxes coarsely, for small frames; "exact" draws the view's own pixels.

    A step applies the action once (the IK solved once) and runs `frame_skip` physics steps
    (`model.opt.timestep` each) with it: the action repeat; the image observation is drawn
    once, after them, and only the images the observation holds (one draw for RGB-D).

    Actions must be finite: a NaN or infinite action raises `ValueError` and changes nothing.

    Reward (`reward_type`): "dense", `-distance` to the target surface each step plus
    `success_bonus` within `success_distance`; "sparse", -1 until within
    `success_distance`, then 0. `info` holds `distance`, `reward_distance`,
    `reward_success`, `is_success`, the target's fixture and part. The episode terminates on
    success (the tip within `success_distance` of a true target surface) and truncates
    after `max_steps`.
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
        view_size: tuple[int, int] = VIEW_SIZE,
        observation_render: str = "coarse",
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
        frame: str = "world",
        reward_type: str = "dense",
        seen_target: bool = False,
    ) -> None:
        if frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {REWARD_TYPES}, got {reward_type!r}")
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
        for name, size in (("image_size", image_size), ("view_size", view_size)):
            if len(size) != 2 or min(size) <= 0:
                raise ValueError(f"{name} must be (width, height), both positive, got {size}")
        if observation_render not in OBSERVATION_RENDERS:
            raise ValueError(
                f"observation_render must be one of {tuple(OBSERVATION_RENDERS)}, "
                f"got {observation_render!r}"
            )
        if frame_skip < 1:
            raise ValueError(f"frame_skip must be >= 1, got {frame_skip}")
        self.render_mode = render_mode
        self.width, self.height = image_size
        self.view_size = (int(view_size[0]), int(view_size[1]))
        self.observation_render = observation_render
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
        self.frame = frame
        self.reward_type = reward_type
        self.seen_target = seen_target
        obs = self._state_spaces()
        if seen_target:
            obs["target_point"] = spaces.Box(-np.inf, np.inf, (3,), np.float64)
            obs["target_box"] = spaces.Box(-1.0, np.inf, (4,), np.float32)
        if image:
            obs["image"] = spaces.Box(0, 255, (self.height, self.width, 3), np.uint8)
        if depth:
            obs["depth"] = spaces.Box(0.0, np.inf, (self.height, self.width, 1), np.float32)
        self.observation_space = spaces.Dict(obs)
        dim = 3 if control == "ee" else 7
        self.action_space = spaces.Box(-1.0, 1.0, (dim,), np.float32)
        self.scene: Scene | None = None
        self._view: Renderer | None = None  # the head camera's view at `view_size`
        self._eye: Renderer | None = None  # the image observations' (and `render`'s)
        self._iks: dict[str, ArmIK] = {}  # per side: Baxter alone, moved to each scene
        self.detections = Detections.empty()

    # -- episode ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        draws = self._draws()
        for _ in range(draws):  # a kitchen with a visible, reachable target
            scene_seed = int(self.np_random.integers(2**31))
            if self._load(scene_seed):
                break
        else:
            wanted = f"a reachable {self.target} area" if self.target else "a reachable area"
            raise RuntimeError(f"no kitchen with {wanted} in {draws} draws")
        self._steps = 0
        self._tip_goal = self.data.site_xpos[self._tip_site].copy()
        self._begin()
        return self.observation(), self._info()

    def _draws(self) -> int:
        """How many kitchens `reset` may sample to find one with a target."""
        return 50 if self.target is None else 500  # one faucet per kitchen, so: more draws

    def _state_spaces(self) -> dict[str, spaces.Space]:
        """The observation's keys other than image and depth."""
        return {
            "joint_pos": spaces.Box(-np.inf, np.inf, (7,), np.float64),
            "joint_vel": spaces.Box(-np.inf, np.inf, (7,), np.float64),
            "gripper_pos": spaces.Box(-np.inf, np.inf, (3,), np.float64),
            "target_category": spaces.Discrete(NUM_CLASSES),
            "detections": spaces.Box(-1.0, np.inf, (self.top_k * 6,), np.float32),
        }

    def _begin(self) -> None:
        """What an episode fixes once its kitchen is loaded and the arm is ready."""

    def _load(self, scene_seed: int) -> bool:
        spec = sample_kitchen(scene_seed, rand=self.randomization)
        if not self._worth_building(spec):
            return False
        self.close()  # the last kitchen's GL context, before its model goes
        self.scene = scene = build(spec)
        return_freed_memory()
        self.model = scene.model
        # resting objects and shut doors sleep (the arm's actuated trees never do, and a
        # touch wakes what it touches): a third of the physics cost per step
        self.model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
        self.data = scene.make_data()
        apply_home(self.model, self.data, "baxter/", READY_POSE)
        for side in ("left", "right"):  # open hands: a knob or handle fits between the fingers
            act = self.model.actuator(f"baxter/{side}_gripper").id
            self.data.ctrl[act] = self.model.actuator_ctrlrange[act][1]
        self._turn_head()
        mujoco.mj_forward(self.model, self.data)
        if not self._worth_looking():
            return False
        self._view = Renderer(self.model, *self.view_size, VIEW_RENDER)
        view = render_labelled(scene, self.data, self._view, VIEW_LABELS)
        chosen = self._choose_targets(view.labels)
        if chosen is None:
            return False
        self.targets, side = chosen
        self.target_category = self.targets[0].category_id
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
            self._iks[side] = ArmIK(side)
        self._ik = self._iks[side]
        self._ik.place(scene)
        self._robot_geoms = np.array(
            [self.model.body(b).name.startswith("baxter/") for b in self.model.geom_bodyid]
        )
        robot = scene.spec.robot
        self._base_origin = np.array([*robot.pos, 0.0])
        c, s = np.cos(robot.yaw), np.sin(robot.yaw)
        self._base_rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # to world
        self._frame_labels = view.labels
        self._head = view.frame
        self._detect()
        if self.observe_image or self.use_depth or self.render_mode is not None:
            settings = OBSERVATION_RENDERS[self.observation_render]
            size = (self.width, self.height)
            same = size == self.view_size and settings == VIEW_RENDER
            self._eye = self._view if same else Renderer(self.model, *size, settings)
        return True

    def _worth_building(self, spec: SceneSpec) -> bool:
        """Whether a kitchen's spec may hold a target, before its model is built (a cheap
        test that rules kitchens out; here, none)."""
        return True

    def _worth_looking(self) -> bool:
        """Whether the kitchen just built may hold a target, before its view is rendered
        and labelled (a cheap test that rules kitchens out; here, none)."""
        return True

    def _turn_head(self) -> None:
        """Where the head looks at the start (the scene's own pan here)."""

    def _choose_targets(self, labels: Sequence[AreaLabel]) -> tuple[list[AreaLabel], str] | None:
        """The episode's targets and arm, from the areas labelled in the first view: a
        visible instance drawn at random among those an arm can reach (of the `target`
        category, if named); every reachable instance of its category counts, for its arm."""
        assert self.scene is not None
        candidates = []
        for lb in labels:
            point = self._area_centre(self.scene.areas[lb.instance_id - 1].geoms)
            candidates += [(lb, side) for side in SIDES if self.reachable(point, side)]
        if self.target is not None:
            candidates = [c for c in candidates if c[0].category_id == self._target_id]
        if not candidates:
            return None
        lb, side = candidates[int(self.np_random.integers(len(candidates)))]
        same = [c[0] for c in candidates if c[0].category_id == lb.category_id and c[1] == side]
        return same, side

    def reachable(self, point: np.ndarray, side: str | None = None, margin: float = 0.0) -> bool:
        """Whether a world point lies within the reach of an arm (default: the active one):
        `REACH - margin` from its shoulder and above `MIN_HEIGHT`."""
        shoulder = self.shoulder(side)
        return bool(np.linalg.norm(point - shoulder) < REACH - margin and point[2] > MIN_HEIGHT)

    def shoulder(self, side: str | None = None) -> np.ndarray:
        """The shoulder (s1) of an arm (default: the active one) that `reachable` measures
        reach from, now (world frame, metres)."""
        return self.data.xpos[self.model.body(f"baxter/{side or self.side}_lower_shoulder").id]

    def _area_centre(self, geoms: Sequence[str]) -> np.ndarray:
        ids = [self.model.geom(g).id for g in geoms]
        return self.data.geom_xpos[ids].mean(axis=0)

    # -- stepping -----------------------------------------------------------------------
    def step(self, action):
        self.apply_action(action)
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        self._steps += 1
        self._look()
        distance = self.distance()
        success = self._success(distance)
        truncated = self._steps >= self.max_steps and not success
        obs, info = self.observation(), self._info(distance)
        return obs, self._step_reward(obs, distance, info), bool(success), bool(truncated), info

    def _success(self, distance: float) -> bool:
        """Whether the episode has succeeded, with the tip `distance` from the target."""
        return distance <= self.success_distance

    def _step_reward(self, obs: dict[str, Any], distance: float, info: dict[str, Any]) -> float:
        return self.reward(distance)

    def _look(self) -> None:
        """After each step's physics: look again if the view has changed (it does not
        here: the head stays still)."""

    def apply_action(self, action: np.ndarray) -> None:
        """Set the arm's position servos for one step of `action` (the physics is not
        stepped: `step` does that, as does dm_control's `Environment` over the suite's
        task). A NaN, infinite or misshapen action raises `ValueError`, changing nothing."""
        self._move_arm(self._checked(action))

    def _checked(self, action: np.ndarray) -> np.ndarray:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(
                f"action must have shape {self.action_space.shape}, got {action.shape}"
            )
        if not np.isfinite(action).all():
            raise ValueError(f"action must be finite (no NaN or inf), got {action.tolist()}")
        return np.clip(action, -1.0, 1.0)

    def _move_arm(self, action: np.ndarray) -> None:
        q = self.data.qpos[self._qadr].copy()
        dt = self.model.opt.timestep * self.frame_skip
        if self.control == "ee":
            # the goal runs ahead of the lagging servos, but never far from the tip
            tip = self.data.site_xpos[self._tip_site]
            step = action * self.max_step
            if self.frame == "base":
                step = self._base_rotation @ step
            self._tip_goal = np.clip(self._tip_goal + step, tip - 0.05, tip + 0.05)
            q_goal = self._solve(self._tip_goal)
        else:
            q_goal = q + action * self.max_joint_speed * dt
        lo, hi = self.model.actuator_ctrlrange[self._act].T
        self.data.ctrl[self._act] = np.clip(q_goal, lo, hi)

    def _solve(self, goal: np.ndarray) -> np.ndarray:
        """The arm's joint goal that moves the tip towards `goal` (world)."""
        return self._ik.solve(self.data, goal)

    def reward(self, distance: Any) -> Any:
        """The reward at `distance` (metres; a float or an array) from the target surface
        (in `KitchenReachGoalEnv`, from the desired goal): "dense", minus the distance plus
        `success_bonus` within `success_distance`; "sparse", -1 outside `success_distance`
        and 0 within."""
        distance = np.asarray(distance, dtype=np.float64)
        within = distance <= self.success_distance
        if self.reward_type == "sparse":
            reward = np.where(within, 0.0, -1.0)
        else:
            reward = -distance + np.where(within, self.success_bonus, 0.0)
        return float(reward) if reward.ndim == 0 else reward

    def to_frame(self, point: np.ndarray, vector: bool = False) -> np.ndarray:
        """A world point (or with `vector`, a direction) in the observation's `frame`."""
        if self.frame == "world":
            return np.array(point, dtype=np.float64)
        offset = 0.0 if vector else self._base_origin
        return self._base_rotation.T @ (np.asarray(point, np.float64) - offset)

    def action_towards(self, point: np.ndarray) -> np.ndarray:
        """The "ee" action that moves the tip straight towards a world point, a full step
        (`max_step`) at most per axis."""
        step = self.to_frame(point - self.tip_position, vector=True) / self.max_step
        return np.clip(step, -1.0, 1.0).astype(np.float32)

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
        success = self._success(d)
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

    # -- goals --------------------------------------------------------------------------
    def detection_goal(
        self,
        detections: Detections | None = None,
        depth_percentile: float = 25.0,
        reach_margin: float = 0.05,
    ) -> np.ndarray | None:
        """Where the detections (default: this episode's) say the target is: the world point
        of the first of `detection_targets`, or None."""
        ranked = self.detection_targets(detections, depth_percentile, reach_margin, first=True)
        return ranked[0][0] if ranked else None

    def detection_targets(
        self,
        detections: Detections | None = None,
        depth_percentile: float = 25.0,
        reach_margin: float = 0.05,
        accept: Callable[[np.ndarray, np.ndarray], bool] | None = None,
        beyond: float = 0.0,
        first: bool = False,
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """The detections (default: this episode's) of the target category that the arm
        may act on, as (world point, box (x0, y0, x1, y1)), best first: those whose point
        the active arm reaches with `reach_margin` metres to spare, by score; then those it
        reaches at all, by score; then, nearest first, those at most `beyond` metres past
        its reach. `accept(point, box)`, where given, passes over the detections it returns
        False for (a skill that finds nothing to act on there). With `first`, the search
        stops at the first well within reach.

        A box lifts through the self-filtered depth of the view the detector saw: its
        centre, at the depth of its front (`kitchen_sim.camera.front_depths` at
        `depth_percentile`). The part's centre, which decides
        what counts as a target, lies behind it: the margin passes over a part at the edge
        of reach, whose centre may lie beyond it, for one well within it.
        """
        mine = (self.detections if detections is None else detections).of_category(
            self.target_category
        )
        seen = self._head
        depth = self.self_filtered(seen.depth, seen.segmentation)
        k, pose = seen.intrinsics, seen.pose
        within: list[tuple[np.ndarray, np.ndarray]] = []
        edge: list[tuple[np.ndarray, np.ndarray]] = []
        past: list[tuple[float, np.ndarray, np.ndarray]] = []  # (distance, point, box)
        boxes = mine.sorted().boxes
        for box, z in zip(boxes, front_depths(depth, boxes, depth_percentile), strict=True):
            if not np.isfinite(z):
                continue
            cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
            point = backproject(np.array([[cx, cy]]), np.array([z]), pose, k)[0]
            if not self.reachable(point, margin=-beyond) or (
                accept is not None and not accept(point, box)
            ):
                continue
            if self.reachable(point, margin=reach_margin):
                within.append((point, box))
                if first:
                    break
            elif self.reachable(point):
                edge.append((point, box))
            else:
                past.append((float(np.linalg.norm(point - self.shoulder())), point, box))
        past.sort(key=lambda p: p[0])
        return [*within, *edge, *(p[1:] for p in past)]

    def box_points(self, box: np.ndarray) -> np.ndarray:
        """World points `[N, 3]` of the pixels inside `box` (x0, y0, x1, y1) in the view the
        detector saw, lifted by its self-filtered depth (none where it sees Baxter or
        nothing): what a depth camera tells of the area a detection points to."""
        seen = self._head
        x0, y0, x1, y1 = np.asarray(box, float)
        height, width = seen.depth.shape
        rows = slice(int(max(0, y0)), int(min(height, np.ceil(y1))))
        cols = slice(int(max(0, x0)), int(min(width, np.ceil(x1))))
        z = self.self_filtered(seen.depth[rows, cols], seen.segmentation[rows, cols])
        v, u = np.nonzero(np.isfinite(z) & (z > 0))
        uv = np.stack([u + cols.start, v + rows.start], axis=1) + 0.5  # pixel centres
        return backproject(uv, z[v, u], seen.pose, seen.intrinsics)

    @property
    def seen_pose(self) -> CameraPose:
        """The head camera's pose in the view the detector saw."""
        return self._head.pose

    @property
    def seen_intrinsics(self) -> Intrinsics:
        """The head camera's intrinsics in the view the detector saw."""
        return self._head.intrinsics

    def self_filtered(self, depth: np.ndarray, segmentation: np.ndarray) -> np.ndarray:
        """`depth` with `inf` where its `segmentation` shows Baxter itself, as a robot's
        self-filter removes its own body from what its sensors see."""
        return np.where(self.robot_pixels(segmentation), np.inf, depth)

    # -- observations -------------------------------------------------------------------
    def head_view(
        self, self_filter: bool = False
    ) -> tuple[np.ndarray, np.ndarray, Intrinsics, CameraPose]:
        """The head camera's RGB, depth, intrinsics and pose now.

        With `self_filter`, the depth is `self_filtered`.
        """
        frame = self.head_frame()
        depth = frame.depth
        if self_filter:
            depth = self.self_filtered(depth, frame.segmentation)
        return frame.rgb, depth, frame.intrinsics, frame.pose

    def head_frame(self) -> Frame:
        """The head camera's RGB, depth, segmentation (geom id per pixel), intrinsics and
        pose now, at `view_size`."""
        assert self._view is not None and self.scene is not None
        return self._view.frame(self.data, self.scene.camera)

    def robot_pixels(self, segmentation: np.ndarray) -> np.ndarray:
        """Where a segmentation (geom id per pixel, -1 for none) shows Baxter itself."""
        return (segmentation >= 0) & self._robot_geoms[np.maximum(segmentation, 0)]

    @property
    def tip_position(self) -> np.ndarray:
        """The active arm's gripper tip now (world frame, metres)."""
        return self.data.site_xpos[self._tip_site].copy()

    def _detect(self) -> None:
        """Run the detector on the head camera's view `self._head` (at reset: the scene is
        static, so one look tells where things are); one that predicts motion
        (`predicts_motion`) is told the camera's intrinsics, depth and which way is up, to
        place the origins and straighten the axes."""
        if self.detector is None:
            self.detections = Detections.from_labels(self._frame_labels)
        else:
            detector: Any = self.detector
            if getattr(detector, "predicts_motion", False):  # its origins need the camera
                seen = self._head
                found = detector(
                    seen.rgb, intrinsics=seen.intrinsics, depth=seen.depth, up=seen.pose.rotation[2]
                )
            else:
                found = self.detector(self._head.rgb)
            if not isinstance(found, Detections):
                raise TypeError(
                    "a detector must return kitchen_sim.detections.Detections, got "
                    f"{type(found).__name__}"
                )
            self.detections = found.sorted()
        self._detections = self.detections.to_array(self.top_k).reshape(-1)
        if self.seen_target:
            ranked = self.detection_targets(first=True)
            point, box = ranked[0] if ranked else (self.tip_position, np.full(4, -1.0))
            self._seen = (point, np.asarray(box, np.float32))

    def observation(self) -> dict[str, Any]:
        """The observation now (see the class docstring)."""
        obs = {
            "joint_pos": self.data.qpos[self._qadr].copy(),
            "joint_vel": self.data.qvel[self._dadr].copy(),
            "gripper_pos": self.to_frame(self.tip_position),
            "target_category": int(self.target_category),
            "detections": self._detections.copy(),
        }
        if self.seen_target:
            obs["target_point"] = self.to_frame(self._seen[0])
            obs["target_box"] = self._seen[1].copy()
        self._add_images(obs)
        return obs

    def _add_images(self, obs: dict[str, Any]) -> None:
        """The head camera's image and depth now, as the observation asks: one draw."""
        if not (self.observe_image or self.use_depth):
            return
        assert self._eye is not None and self.scene is not None
        camera = self.scene.camera
        if self.observe_image and self.use_depth:
            obs["image"], depth = self._eye.rgbd(self.data, camera)
        elif self.observe_image:
            obs["image"] = self._eye.rgb(self.data, camera)
        else:
            depth = self._eye.depth(self.data, camera)
        if self.use_depth:
            obs["depth"] = np.minimum(depth, 1e3)[..., None].astype(np.float32)

    def camera(self) -> tuple[Intrinsics, CameraPose]:
        assert self.scene is not None
        return (
            camera_intrinsics(self.model, self.scene.camera, self.width, self.height),
            camera_pose(self.model, self.data, self.scene.camera),
        )

    def render(self):
        """The head camera's RGB or depth now at `image_size` (by `render_mode`)."""
        if self.render_mode is None:
            return None
        assert self._eye is not None and self.scene is not None
        if self.render_mode == "rgb_array":
            return self._eye.rgb(self.data, self.scene.camera)
        return np.minimum(self._eye.depth(self.data, self.scene.camera), 1e3)

    def close(self) -> None:
        for renderer in {id(r): r for r in (self._eye, self._view) if r is not None}.values():
            renderer.close()
        self._view = self._eye = None
