"""`KitchenAct-v1` and `KitchenActGoal-v1`: Baxter reaches a functional area and does what it
affords, opening, turning or switching the fixture's own joint by contact and friction."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from kitchen_sim.envs.base import REACH, REACH_RANDOMIZATION, ArmIK
from kitchen_sim.envs.goal import GOAL_OBSERVATION, KitchenReachGoalEnv
from kitchen_sim.envs.reach import KitchenReachEnv
from kitchen_sim.labels import AreaLabel, geom_surface_points
from kitchen_sim.motion import SLIDE, joint_body
from kitchen_sim.ontology import category
from kitchen_sim.robot.baxter import SIDES
from kitchen_sim.scene.spec import Randomization, SceneSpec

# the action families, with what success asks of the fixture's joint (radians or metres)
FREE = int(mujoco.mjtJoint.mjJNT_FREE)
FAMILIES = ("drawer", "door", "stove_knob", "faucet", "switch")
OPEN_HINGE = np.radians(25.0)  # doors, fridge, oven and dishwasher flaps
OPEN_SLIDE = 0.12  # drawers
TURN_KNOB = np.radians(60.0)  # stove knobs
TURN_FAUCET = 0.3  # faucet levers and handles
ACT_CATEGORIES = ("spherical_grasp_open", "wrap_grasp_open", "turn_fire", "turn_water")
SWITCH = "turn_electricity"  # switches (outlets have no joint: nothing to do)
FACING = np.cos(np.radians(60.0))  # a front faces Baxter within 60 degrees
# Where Baxter stands, metres from the front it faces, per family: a step further back than
# to reach for what it pulls or turns at counter height (room for the hand in front of the
# part), a step more for doors (a door's handle, a dishwasher flap's above all, swings
# towards it: nearer, the wrist reached its range's end as it swung; further, the fridge's
# handles came up, which it cannot open); close in for faucets and wall switches behind
# the counter
BASE_DISTANCE = {
    "drawer": (0.8, 0.95),
    "door": (0.9, 1.05),
    "stove_knob": (0.8, 0.95),
    "faucet": (0.4, 0.5),
    "switch": (0.4, 0.5),
}
# the fingers' pitch down: level fingers fold Baxter's arm at counter height; under a
# counter's edge, steeper ones would hit it
APPROACH_PITCH = np.radians([40.0, 0.0])
# faucets: over the lever (pushed down from above it) and the handles
FAUCET_PITCH = np.radians(25.0)
# switches: the levelest of these at which the arm is clear (over a counter, a level press
# puts the forearm in it)
SWITCH_PITCHES = np.radians([0.0, 20.0, 35.0, 50.0])
STANDOFF = 0.1  # metres in front of a part: where a skill squares up before going in
PENETRATION = 0.002  # metres: an arm's link deeper than this in something passes through it
UNDER = 0.86  # metres: parts below a counter slab's underside
START = (0.55, -0.3)  # the hand starts this far ahead of (along the fingers) and above the shoulder
ORIENTATION_COST = 0.1  # the hand square to the front, as a grasp needs (reach: 0.03)
# metres: a bound on how far across the floor a shoulder (s1) of Baxter's stands from its
# base's centre (0.33 in the ready pose), a switch's area from its plate's centre included
SHOULDER_SPAN = 0.5
# the fewest pixels of a head view that sees every family (the benchmark's 128x128 has
# 16,384): in a 64x64 view a switch is a few pixels, and no kitchen of 2000 had one labelled
MIN_VIEW_PIXELS = 128 * 96


@dataclass(frozen=True)
class Affordance:
    """What acting on one functional area means: the joint it moves and how far.

    Attributes:
        family: one of `FAMILIES`.
        joint: the fixture joint's id in the scene's model.
        start: the joint's value when the episode began.
        sign: +1 or -1, the direction the action moves the joint (`progress` grows along it).
        needed: how far (radians or metres, along `sign`) success asks the joint to move.
        normal: the fixture's front normal at the start (world, unit), out into the room.
    """

    family: str
    joint: int
    start: float
    sign: float
    needed: float
    normal: np.ndarray

    def progress(self, q: float) -> float:
        """How far the joint has moved along `sign` from `start` (radians or metres)."""
        return self.sign * (q - self.start)


def affordance(
    model: mujoco.MjModel, data: mujoco.MjData, geoms: Sequence[int], category_id: int
) -> Affordance | None:
    """The affordance of the area made of `geoms` (ids) of a category, or None where the
    area has no joint to act on (outlets, objects, furniture)."""
    name = category(category_id).name
    if name not in (*ACT_CATEGORIES, SWITCH):
        return None
    body = joint_body(model, geoms)
    if body is None:
        return None
    joint = int(model.body_jntadr[body])
    lo, hi = model.jnt_range[joint]
    q = float(data.qpos[model.jnt_qposadr[joint]])
    normal = data.xmat[body].reshape(3, 3)[:, 1].copy()  # fixtures face their body's +y
    normal[2] = 0.0 if name != SWITCH else normal[2]
    normal /= max(float(np.linalg.norm(normal)), 1e-9)
    slide = int(model.jnt_type[joint]) == SLIDE
    if name == SWITCH:  # flip past the middle of the rocker's travel
        middle = (lo + hi) / 2
        sign = 1.0 if q < middle else -1.0
        return Affordance("switch", joint, q, sign, abs(middle - q) + 1e-3, normal)
    # the way with room to move: a joint at its upper end moves down, and back
    sign = 1.0 if hi - q >= q - lo else -1.0
    if name == "turn_fire":
        return Affordance("stove_knob", joint, q, sign, TURN_KNOB, normal)
    if name == "turn_water":
        return Affordance("faucet", joint, q, sign, TURN_FAUCET, normal)
    opens = 1.0 if hi > 0 else -1.0  # doors, drawers and flaps open away from 0
    if slide:
        return Affordance("drawer", joint, q, opens, OPEN_SLIDE, normal)
    return Affordance("door", joint, q, opens, OPEN_HINGE, normal)


def area_points(model: mujoco.MjModel, data: mujoco.MjData, geoms: Sequence[int]) -> np.ndarray:
    """Points `[N, 3]` (world, now) whose convex hull is the area made of `geoms`."""
    out = []
    for g in geoms:
        local = geom_surface_points(model, int(g))
        rotation = data.geom_xmat[g].reshape(3, 3)
        out.append(local @ rotation.T + data.geom_xpos[g])
    return np.vstack(out)


class KitchenActEnv(KitchenReachEnv):
    """Reach a functional area and do what it affords (`KitchenAct-v1`): open a door or a
    drawer by its knob or handle, turn a stove knob, turn a faucet on, flip a light switch.

    An episode is `KitchenReachEnv`'s, with targets drawn among the areas that have a joint
    to act on (`affordance`) and whose front faces Baxter (within 60 degrees): grasp to
    open (knobs and bar handles of hinged doors, drawers, the fridge, oven and dishwasher),
    turn_fire (stove knobs), turn_water (faucet levers and handles) and turn_electricity
    (switches; outlets have nothing to move). Each episode draws a family of `FAMILIES`
    (`family` names one) and a first target of it that the arm can act on from where
    Baxter stands (posed with its tip on it, the arm sinks into nothing but the target's
    fixture: `_approach`); the other areas of its category that have a joint, face Baxter
    and are within reach are targets too. Nothing is set by hand: the fingers' contacts and
    friction move the fixture's joint.

    Success, which ends the episode, is a target's joint moved far enough from where it
    started: hinged doors and flaps 25 degrees open, drawers 12 cm, stove knobs 60 degrees,
    faucets 0.3 rad, a switch's rocker past the middle of its travel.

    ## Action space: Box(-1, 1, (5,)) ("ee" control) or (9,) ("joint")
    The arm's part as in `KitchenReachEnv`, then:
    | component | meaning |
    |---|---|
    | roll | wrist roll speed, times `max_roll_step` rad per step, about the fingers |
    | grip | finger goal: -1 wide open, +1 closed (linear between) |
    With "ee" control the fingers point into the target's front (pitched down 40 degrees at
    counter height, 25 over faucets, level below a counter's edge; at switches level, or
    the least of 20, 35 or 50 degrees that keeps the forearm out of a counter below),
    level across at roll 0; the roll turns them about that direction.

    ## Observation space (Dict)
    `KitchenReachEnv`'s keys, plus `roll` (Box((1,)), radians), `gripper` (Box((1,)): the
    finger opening, 0 closed to 1 wide open) and `progress` (Box((1,)): the target joint's
    motion along its action over what success needs; 1 or more is success). `progress` is
    the simulator's own state, no sensor of Baxter's: `observe_progress=False` leaves it
    out (the benchmark's tasks do; `info` holds it either way).

    Reward: "dense", `-distance` to the target surface, plus `progress_reward` times the
    progress (up to 1), plus `success_bonus` on success; "sparse", -1 until success, then 0.
    `info` adds `family`, `progress` and `joint` (the fixture joint's name).
    """

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        family: str | None = None,
        max_steps: int = 250,
        max_roll_step: float = 0.15,
        progress_reward: float = 5.0,
        randomization: Randomization = REACH_RANDOMIZATION,
        observe_progress: bool = True,
        **kwargs: Any,
    ) -> None:
        if family is not None and family not in FAMILIES:
            raise ValueError(f"family must be one of {FAMILIES}, got {family!r}")
        self.family = family
        self.max_roll_step = max_roll_step
        self.progress_reward = progress_reward
        self.observe_progress = observe_progress
        super().__init__(render_mode, max_steps=max_steps, randomization=randomization, **kwargs)
        width, height = self.view_size
        if width * height < MIN_VIEW_PIXELS:
            raise ValueError(
                f"view_size must have at least {MIN_VIEW_PIXELS} pixels (128x96), got "
                f"{width}x{height}: a smaller head view labels too few switches to draw "
                "episodes from (image_size may be any)"
            )
        arm = 3 if self.control == "ee" else 7
        self.action_space = spaces.Box(-1.0, 1.0, (arm + 2,), np.float32)

    def _state_spaces(self) -> dict[str, spaces.Space]:
        state = {
            **super()._state_spaces(),
            "roll": spaces.Box(-np.pi, np.pi, (1,), np.float64),
            "gripper": spaces.Box(0.0, 1.0, (1,), np.float64),
        }
        if self.observe_progress:
            state["progress"] = spaces.Box(-np.inf, np.inf, (1,), np.float64)
        return state

    # -- episode ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._family: str | None = None  # drawn with the episode's first kitchen
        return super().reset(seed=seed, options=options)

    def _load(self, scene_seed: int) -> bool:
        """Draw the episode's family once (`family`, or one at random: every family comes
        up as often, however rare its targets), stand Baxter as it needs, and load."""
        if self._family is None:
            self._family = self.family or FAMILIES[int(self.np_random.integers(len(FAMILIES)))]
        base = self.randomization
        self.randomization = dataclasses.replace(base, base_distance=BASE_DISTANCE[self._family])
        try:
            return super()._load(scene_seed)
        finally:
            self.randomization = base

    def _worth_building(self, spec: SceneSpec) -> bool:
        """Whether a kitchen may hold a switch within reach, from its spec (switches' plates
        are placed in it), before its model is built: of the kitchens a switch episode
        draws, 1 in 20 has a switch so near Baxter's base, and 1 in 200 has one within
        reach; building each (60 ms) made such resets take 10 s and more. Other families
        pass (their kitchens rarely lack one)."""
        if self._family != "switch":
            return True
        base = np.array(spec.robot.pos)
        return any(
            device.kind == "switch"
            and float(np.hypot(*(np.array(device.pos[:2]) - base))) < REACH + SHOULDER_SPAN
            for device in spec.devices
        )

    def _worth_looking(self) -> bool:
        """Find the kitchen's affordances (once, for `_choose_targets` too); then whether
        an area of this episode's family lies within an arm's reach (most kitchens hold no
        switch within reach: rendering them for nothing slowed resets)."""
        assert self.scene is not None
        self._affordances: dict[int, Affordance] = {}
        worth = False
        for area in self.scene.areas:
            ids = [self.model.geom(g).id for g in area.geoms]
            a = affordance(self.model, self.data, ids, area.category_id)
            if a is None:
                continue
            self._affordances[area.instance_id] = a
            if a.family == self._family and not worth:
                centre = self.data.geom_xpos[ids].mean(axis=0)
                worth = any(self.reachable(centre, side) for side in SIDES)
        return worth

    def _choose_targets(self, labels: Sequence[AreaLabel]) -> tuple[list[AreaLabel], str] | None:
        """`KitchenReachEnv`'s draw among the areas of this episode's family whose front
        faces Baxter; the first target is drawn so (the skills act on it, and its family
        is the episode's), and every other area of its category with a joint, facing
        Baxter and within the arm's reach, is a target too: acting on any of them succeeds,
        as the observation names only the category."""
        assert self.scene is not None
        base = np.array([*self.scene.spec.robot.pos, 0.0])
        facing = []
        for lb in labels:
            a = self._affordances.get(lb.instance_id)
            if a is None:
                continue
            ids = [self.model.geom(g).id for g in self.scene.areas[lb.instance_id - 1].geoms]
            towards = base - self.data.geom_xpos[ids].mean(axis=0)
            towards[2] = 0.0
            towards /= max(float(np.linalg.norm(towards)), 1e-9)
            flat = a.normal.copy()
            flat[2] = 0.0
            if float(flat @ towards) >= FACING:
                facing.append(lb)
        mine = [lb for lb in facing if self._affordances[lb.instance_id].family == self._family]
        chosen = super()._choose_targets(mine)
        if chosen is None:
            return None
        (first, *_), side = chosen
        fingers = self._approach(first, side)
        if fingers is None:
            return None
        self.fingers = fingers
        others = [
            lb
            for lb in facing
            if lb.category_id == first.category_id
            and lb is not first
            and self.reachable(self._area_centre(self.scene.areas[lb.instance_id - 1].geoms), side)
        ]
        return [first, *others], side

    def _draws(self) -> int:
        return 2000  # about 1 kitchen in 200 has a switch within reach: room for bad luck

    def _start_pose(
        self, ik: ArmIK, data: mujoco.MjData, normal: np.ndarray, fingers: np.ndarray
    ) -> np.ndarray:
        """The arm's joints at the start, the hand out in front of a part facing `normal`,
        already turned along `fingers` (from the ready pose, whose fingers point back at the
        robot, turning them on the way folds the arm to its limits); the IK's posture is set
        to them."""
        ahead = -normal.copy()
        ahead[2] = 0.0
        start = self.shoulder(ik.side) + START[0] * ahead / np.linalg.norm(ahead)
        start[2] += START[1]
        ik.task.set_orientation_cost(ORIENTATION_COST)
        ik.command = None
        q = ik.solve(data, start, iterations=200, fingers=fingers)
        ik.posture.set_target(ik.configuration.q)
        return q

    def _approach(self, target: AreaLabel, side: str) -> np.ndarray | None:
        """The direction the fingers go in along to act on `target` with the arm `side`:
        into its front, pitched down as its family asks (40 degrees at counter height, 25
        over faucets, level below a counter's edge); a switch's, the levelest of
        `SWITCH_PITCHES` that is clear. Clear: Baxter's arm, solved from the start pose with
        its tip `STANDOFF` before the area's centre and then on it, sinks into nothing but
        the target's own fixture and loose objects (a level press of a switch over a
        counter puts the forearm in the counter). None where no pitch is clear: no skill
        reaches the target from where Baxter stands."""
        assert self.scene is not None
        a = self._affordances[target.instance_id]
        geoms = self.scene.areas[target.instance_id - 1].geoms
        centre = self._area_centre(geoms)
        if a.family == "switch":
            pitches = SWITCH_PITCHES
        elif a.family == "faucet":
            pitches = np.array([FAUCET_PITCH])
        else:
            pitches = APPROACH_PITCH[[1 if centre[2] < UNDER else 0]]
        m = self.model
        fixture = m.body_rootid[m.geom_bodyid[m.geom(geoms[0]).id]]
        owner = [m.body(b).name for b in m.geom_bodyid]  # each geom's body
        arm_geoms = np.array([n.startswith(f"baxter/{side}_") for n in owner])
        robot_geoms = np.array([n.startswith("baxter/") for n in owner])
        ik = self._iks.setdefault(side, ArmIK(side))
        for pitch in pitches:
            fingers = -a.normal * np.cos(pitch) + np.array([0.0, 0.0, -np.sin(pitch)])
            ik.place(self.scene)  # each try from the ready pose, as the episode starts
            arm = ik.scene_adr[ik.arm]
            data = mujoco.MjData(m)
            data.qpos[:] = self.data.qpos
            data.qpos[arm] = self._start_pose(ik, data, a.normal, fingers)
            for point in (centre - STANDOFF * fingers, centre):
                data.qpos[arm] = ik.solve(data, point, iterations=300, fingers=fingers)
                if self._arm_blocked(data, arm_geoms, robot_geoms, fixture):
                    break
            else:
                return fingers
        return None

    def _arm_blocked(
        self, data: mujoco.MjData, arm: np.ndarray, robot: np.ndarray, fixture: int
    ) -> bool:
        """Whether the arm's geoms (the mask `arm`), posed in `data`, sink more than
        `PENETRATION` into anything but the body tree `fixture`, loose objects and Baxter
        itself (the mask `robot`)."""
        m = self.model
        mujoco.mj_fwdPosition(m, data)
        for c in data.contact[: data.ncon]:
            if c.dist > -PENETRATION or arm[c.geom1] == arm[c.geom2]:
                continue
            other = c.geom2 if arm[c.geom1] else c.geom1
            if robot[other]:
                continue
            root = m.body_rootid[m.geom_bodyid[other]]
            loose = m.body_jntnum[root] > 0 and m.jnt_type[m.body_jntadr[root]] == FREE
            if root != fixture and not loose:
                return True
        return False

    def _begin(self) -> None:
        assert self.scene is not None
        t = self.targets[0]
        self.affordance = self._affordances[t.instance_id]
        self._goals = [
            (int(self.model.jnt_qposadr[a.joint]), a)
            for a in (self._affordances[lb.instance_id] for lb in self.targets)
        ]
        self._finger = self.model.joint(f"baxter/{self.side[0]}_gripper_l_finger_joint")
        self._grip_act = self.model.actuator(f"baxter/{self.side}_gripper").id
        self._roll = 0.0
        q = self._start_pose(self._ik, self.data, self.affordance.normal, self.fingers)
        self.data.qpos[self._qadr] = q
        self.data.ctrl[self._act] = q
        self.data.qvel[self._dadr] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._tip_goal = self.tip_position
        super()._begin()

    def joint_affordance(self, joint: int) -> Affordance | None:
        """The affordance of the kitchen's area whose fixture `joint` (an id) moves, if any:
        which way acting on it moves it."""
        return next((a for a in self._affordances.values() if a.joint == joint), None)

    @property
    def progress(self) -> float:
        """The most that a target's joint has moved along its action, over what success
        needs of it."""
        return max(a.progress(float(self.data.qpos[q])) / a.needed for q, a in self._goals)

    def _success(self, distance: float) -> bool:
        return self.progress >= 1.0

    # -- stepping -----------------------------------------------------------------------
    def apply_action(self, action: np.ndarray) -> None:
        """The arm's part as `KitchenReachEnv.apply_action`, then the wrist roll and the
        fingers' goal. Bad actions raise `ValueError`, changing nothing."""
        action = self._checked(action)
        self._roll = float(np.clip(self._roll + action[-2] * self.max_roll_step, -np.pi, np.pi))
        self._move_arm(action[:-2])
        lo, hi = self.model.actuator_ctrlrange[self._grip_act]
        self.data.ctrl[self._grip_act] = lo + (hi - lo) * (1.0 - float(action[-1])) / 2.0

    def _solve(self, goal: np.ndarray) -> np.ndarray:
        return self._ik.solve(self.data, goal, fingers=self.fingers, roll=self._roll)

    def reward(self, distance: Any) -> Any:
        """Dense: minus the distance, plus `progress_reward` times the progress (at most 1),
        plus `success_bonus` on success; sparse: -1 until success, then 0."""
        success = self.progress >= 1.0
        if self.reward_type == "sparse":
            return 0.0 if success else -1.0
        return (
            -float(distance)
            + self.progress_reward * float(np.clip(self.progress, 0.0, 1.0))
            + (self.success_bonus if success else 0.0)
        )

    @property
    def roll(self) -> float:
        """The wrist roll the controller holds now (radians, about the fingers)."""
        return self._roll

    @property
    def tip_goal(self) -> np.ndarray:
        """Where the arm's servo steers the tip now (world frame, metres): the controller's
        own goal, which the tip lags."""
        return self._tip_goal.copy()

    def gripper_opening(self) -> float:
        """The fingers' opening now: 0 closed, 1 wide open."""
        q = float(self.data.qpos[self._finger.qposadr[0]])
        lo, hi = self._finger.range
        return float(np.clip((q - lo) / (hi - lo), 0.0, 1.0))

    def observation(self) -> dict[str, Any]:
        obs = super().observation()
        obs["roll"] = np.array([self._roll])
        obs["gripper"] = np.array([self.gripper_opening()])
        if self.observe_progress:
            obs["progress"] = np.array([self.progress])
        return obs

    def _info(self, distance: float | None = None) -> dict[str, Any]:
        info = super()._info(distance)
        info["family"] = self.affordance.family
        info["progress"] = self.progress
        info["joint"] = self.model.joint(self.affordance.joint).name
        return info


# the goal-conditioned `observation` vector of `KitchenActGoal-v1`, in order
ACT_GOAL_OBSERVATION = (
    *GOAL_OBSERVATION,
    ("target_pos", 3),  # where the detections say the target is, in `frame`
    ("roll", 1),
    ("gripper", 1),
)


class KitchenActGoalEnv(KitchenActEnv, KitchenReachGoalEnv):
    """`KitchenActEnv` as a goal-conditioned environment (`KitchenActGoal-v1`): the same
    episodes, actions, success and termination, observed for hindsight relabelling; the goal
    is the target joint's state.

    Defaults differ from `KitchenActEnv` where learning asks: `frame="base"`, `image=False`,
    `reward_type="sparse"`; the steps are `KitchenActEnv`'s (a grasp needs them short).

    ## Observation space (Dict), the convention of gymnasium-robotics' goal environments
    | key | space | meaning |
    |---|---|---|
    | observation | Box((29,)) | `ACT_GOAL_OBSERVATION`: the reach's 24, target, roll, gripper |
    | desired_goal | Box((1,)) | the joint's motion asked for, as a fraction of success's (1.0) |
    | achieved_goal | Box((1,)) | the joint's motion so far (`progress`) |
    (plus image and depth when asked for). The target's point is `KitchenReachGoalEnv`'s
    desired goal (the best reachable detection's, fixed at reset). A goal is reached when
    the joint has moved at least that far: `compute_reward` is 0 there, else -1 ("sparse"),
    or minus the motion still missing ("dense"), vectorised over leading axes.
    """

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        max_step: float = 0.02,
        frame_skip: int = 10,
        **kwargs: Any,
    ) -> None:
        super().__init__(render_mode, max_step=max_step, frame_skip=frame_skip, **kwargs)

    def _state_spaces(self) -> dict[str, spaces.Space]:
        size = sum(n for _, n in ACT_GOAL_OBSERVATION[len(GOAL_OBSERVATION) :])
        size += int(np.prod(KitchenReachGoalEnv._state_spaces(self)["observation"].shape or ()))
        return {
            "observation": spaces.Box(-np.inf, np.inf, (size,), np.float64),
            "achieved_goal": spaces.Box(-np.inf, np.inf, (1,), np.float64),
            "desired_goal": spaces.Box(-np.inf, np.inf, (1,), np.float64),
        }

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """The reward for moving the joint `achieved_goal` when `desired_goal` was asked for
        (fractions of success's motion along the last axis, any leading axes; `info` is
        unused). A float for single goals, else an array of the leading shape."""
        missing = np.asarray(desired_goal, np.float64) - np.asarray(achieved_goal, np.float64)
        missing = np.clip(missing[..., 0], 0.0, None)
        reward = -(missing > 0.0).astype(np.float64) if self.reward_type == "sparse" else -missing
        return float(reward) if reward.ndim == 0 else reward

    def observation(self) -> dict[str, Any]:
        """The goal-conditioned observation now (see the class docstring)."""
        obs = KitchenReachGoalEnv.observation(self)
        extra = [obs["desired_goal"], [self._roll], [self.gripper_opening()]]
        obs["observation"] = np.concatenate([obs["observation"], *extra])
        obs["achieved_goal"] = np.array([self.progress])
        obs["desired_goal"] = np.array([1.0])
        return obs
