"""Scripted skills for `KitchenActEnv`, one per family of action, and the policies that run
them: from the simulator's true positions (`SkillPolicy`) or from what the detector sees
(`DetectionSkillPolicy`: see, choose, reach, act).

Every skill goes the same way: square up in front of the part, go in with the fingers open,
close them, then act:

- pull-open: follow the grasped part's hinge along its arc, or its slide along its line
  (doors, drawers, the fridge, oven and dishwasher; faucet levers are lifted the same way);
- grasp-and-twist: turn the wrist about a part whose hinge runs through the grasp (stove
  knobs, faucet handles);
- rocker press: fingers shut, push the half of a switch's rocker that stands out.

How the part moves once held comes from one of three sources (`MOTION_MODES`):

- "privileged": the joint of the part the fingers touch (found by their contacts), its
  type, axis, anchor and opening sign read from the simulator: the oracle;
- "predicted": the detector's motion for the chosen box (`Detections.motion`: type, axis,
  origin in the head camera's frame, placed in the world by the camera's pose), or where it
  predicts none, a straight pull out along the fingers;
- "felt": the predicted (or default) motion corrected as the hand moves, as mobile
  manipulators open unknown doors and drawers (Jain & Kemp 2010): the hand's own path,
  once long enough, fitted with the circle about the axis (a hinge's centre and radius)
  or a line (a slide).

In "predicted" and "felt" a policy reads only Baxter's own sensors (`RobotView`): what it
holds it learns from its fingers' opening, how far the part has come from its hand's path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from kitchen_sim.detections import Detections
from kitchen_sim.envs.act import STANDOFF, KitchenActEnv, area_points
from kitchen_sim.envs.view import RobotView
from kitchen_sim.motion import MOTION_TYPES, SLIDE, moving_ancestor
from kitchen_sim.ontology import category
from kitchen_sim.policies import RandomPolicy

TWIST_RADIUS = 0.025  # a hinge this close to the grasp turns it in place: twist the wrist
ARC_LEAD = 0.2  # radians the pull's goal runs ahead of the hinge's angle
ARC_STEP = 0.02  # metres at least that it runs ahead along the arc (a faucet handle's is short)
LINE_LEAD = 0.04  # metres the pull's goal runs ahead along a slide
CLOSE_STEPS = 8
PRESS_DEPTH = 0.03  # metres a shut hand pushes past where it touches
PRESS_GAIN = 0.02  # of what success needs: a press that gains less in STALL_STEPS stalls
INSERT_SPEED = 0.5  # of full speed going in: a centimetre to spare beside a knob
ACT_SPEED = 0.3  # of full speed once the part is held: a door is heavy
PIECE_DEPTH = 0.006  # metres: the outermost of a part, which the fingers hold
FINGER_SWEEP = 0.036  # metres from the middle: the open fingers' outer faces
STALL_STEPS, STALL_MOTION = 15, 0.005  # no more than this far (rad or m) in that many steps
# a knob twisted in the fingers: the wrist's servo lags its goal ~0.3 rad and the fingers
# turn ~0.5 rad about the pointer before it turns with them
TWIST_STALL_STEPS = 30
# sensed, the knob's joint unread: a twist this far (radians) without the part done is taken
# to slip round in the fingers (a stove knob needs 60 degrees, ~30 more slip before it turns)
TWIST_TRY = 2.5
FEEL_STEPS = 5  # steps after closing to feel a part in hand before trying again
# what the depth in a detection's box shows (`seen_skill`)
# metres along the fingers about the lifted front: the part, and what is just behind it (a
# lever faucet's: all of it, from the spout's end over the sink back to the lever on top)
SEEN_DEPTH, FAUCET_DEPTH = 0.06, 0.25
LEVER_FAUCET = 0.15  # metres: a faucet's box this tall shows a mixer with its lever on top
SEEN_POINTS = 12  # fewer seen points than this show nothing to act on
ROCKER_POINTS = 5  # a switch's rocker seen in fewer points than this is not there
PAST_REACH = 0.05  # metres past `REACH`: the start pose turns the shoulder away from a target
ROCKER_RELIEF = 0.007  # a switch's rocker stands this far out of its plate (outlets' sockets 3 mm)
PRESS_RETRY = 0.018  # metres further from the rocker's pivot a stalled press tries again
ROCKER_TILT = 0.002  # metres one half of a rocker stands further out than the other, tilted
PLATE_RADIUS = 0.035  # metres about a switch's lifted centre: its plate, not the wall beside
LEVER_TOP = 0.012  # a mixer's lever: its points this near the faucet's top
LEVER_CLEAR = 0.02  # metres over a lever's top: the shut fingers' tip, clear of it
ON_COUNTER = 0.005  # a faucet handle's box: its points this near the lowest are the counter
# the family of action a detection's category asks for (grasp to open: doors and drawers alike)
FAMILY_OF = {"turn_fire": "stove_knob", "turn_water": "faucet", "turn_electricity": "switch"}
MOTION_MODES = ("privileged", "predicted", "felt")
HELD_OPENING = 0.04  # fingers closed on something stop at least this open (nothing: ~0)
STOPPED_STEPS, STOPPED_MOTION = 3, 0.0005  # the fingers' ends stopped: less in that many steps
PRESS_TRAVEL = 0.001  # metres the shut hand must gain in STALL_STEPS: a press that gives
PRESS_MOVED = 0.004  # metres past where it touched: the shut hand has moved what it pressed
FELT_PATH = 0.08  # metres of the hand's path before it is fitted (`felt`)
FELT_RECENT = 6  # till then the hand follows the way its last points went (2 mm apart)
FELT_RADIUS = (0.03, 1.2)  # metres: a fitted circle outside these is no hinge of a kitchen's
FELT_AGREE = 0.01  # metres the hand may lag off the motion's path before it is felt anew
FELT_ARM = 0.1  # metres: a part turned closer than this about its axis leaves no path to feel


@dataclass(frozen=True)
class PartMotion:
    """How a policy takes the part it holds to move (world frame): a "rotation" about
    `axis` through `origin`, or a "translation" along `axis`; opening positive."""

    type: str
    axis: np.ndarray
    origin: np.ndarray | None = None

    @classmethod
    def seen(cls, env: Any, box: np.ndarray, out: np.ndarray) -> PartMotion:
        """The motion that the detections (`env.detections`) give the box `box`, placed in
        the world by the head camera's pose; a straight pull along `out` where they give
        none (a detector without motion heads, or none for this box)."""
        found = env.detections
        same = np.nonzero(np.all(np.isclose(found.boxes, box), axis=1))[0]
        m = found.motion
        if m is None or not len(same) or m.types[same[0]] < 0:
            return cls("translation", np.asarray(out, float))
        k, pose = int(same[0]), env.seen_pose
        axis = pose.rotation @ m.axes[k].astype(float)
        if MOTION_TYPES[int(m.types[k])] == "translation":
            return cls("translation", axis / np.linalg.norm(axis))
        origin = pose.camera_to_world(m.origins[k][None].astype(float))[0]
        return cls("rotation", axis / np.linalg.norm(axis), origin)


@dataclass(frozen=True)
class Sensing:
    """A skill that senses instead of reading the simulator: the `motion` it begins from
    (None for a press, which needs none) and whether it corrects it from the hand's path
    (`felt`)."""

    motion: PartMotion | None = None
    felt: bool = False


def _hand_axes(fingers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hand's x and closing (y) axes at roll 0 with the fingers along `fingers`."""
    z = fingers / np.linalg.norm(fingers)
    y = np.cross([0.0, 0.0, 1.0], z)
    y /= max(float(np.linalg.norm(y)), 1e-9)
    return np.cross(y, z), y


def closing_line(fingers: np.ndarray, roll: float) -> np.ndarray:
    """The direction the fingers close along at `roll` (world, unit)."""
    x, y = _hand_axes(fingers)
    return np.cos(roll) * y - np.sin(roll) * x


def grasp_roll(fingers: np.ndarray, axis: np.ndarray | None) -> float:
    """The wrist roll (`KitchenActEnv`'s convention) at which the fingers close across a
    part whose long axis is `axis` (world; None for a round part: roll 0)."""
    if axis is None:
        return 0.0
    x, y = _hand_axes(fingers)
    roll = float(np.arctan2(y @ axis, x @ axis))
    return float((roll + np.pi / 2) % np.pi - np.pi / 2)  # the closing line has no sign


def long_axis(points: np.ndarray, fingers: np.ndarray, ratio: float = 1.8) -> np.ndarray | None:
    """The long axis of points seen along `fingers` (their principal direction across it),
    or None where they are about as wide one way as the other."""
    f = fingers / np.linalg.norm(fingers)
    flat = points - points.mean(axis=0)
    flat = flat - np.outer(flat @ f, f)
    values, vectors = np.linalg.eigh(flat.T @ flat)
    if values[2] < ratio**2 * max(values[1], 1e-12):
        return None
    return vectors[:, 2]


class Skill:
    """One scripted act on one part: square up, go in open, close (or, for a press, stay
    shut), then move as the part's joint lets it.

    Args:
        grasp: where the fingers close (world, metres): the part's middle, at its depth.
        roll: the wrist roll at which they close across the part.
        press: +1 or -1 for a press with the hand shut (a rocker's upper or lower half,
            a lever), 0 to grasp.
        depth: how far past `grasp` the fingers' ends go (metres).
        stop_on_touch: go in only until the fingers' ends touch (a knob's pointer stands
            a centimetre off its face).
        push: for a press, the direction the shut hand pushes from `grasp` once there
            (world, unit); None: on along the fingers, through a rocker's face.
        then: for a press, the skill to go on with where it stalls (the part's joint
            gains less than `PRESS_GAIN` of what success needs in `STALL_STEPS` steps).
        sensing: act from Baxter's own sensors (`Sensing`), not the simulator's joints:
            a touch is the fingers' ends stopping, a hold the fingers stopping open, the
            part's motion `sensing.motion` (corrected from the hand's path where felt), how
            far it has come the hand's own path.
    """

    def __init__(
        self,
        env: KitchenActEnv,
        grasp: np.ndarray,
        roll: float,
        press: int = 0,
        depth: float = 0.012,
        stop_on_touch: bool = False,
        push: np.ndarray | None = None,
        then: Skill | None = None,
        sensing: Sensing | None = None,
    ):
        self.env = env
        self.sensing = sensing
        self.motion = None if sensing is None else sensing.motion
        self._moved = False  # the part has moved (by the hand's path, where sensing)
        self.recent: list[np.ndarray] = []  # the tip's last positions (a stop, sensed)
        self.depth = depth
        self.stop_on_touch = stop_on_touch
        self.grasp = np.asarray(grasp, np.float64)
        self.roll = roll
        self.press = press
        self.out = -env.fingers  # from the part towards where the hand comes from
        self.push = env.fingers if push is None else np.asarray(push, np.float64)
        self._through = push is None  # a rocker is gone through; a lever is pushed from above
        self.then = then
        self.handed_over = False
        self.missed = False  # a try ended with nothing held, or stalled
        self.best, self.since = -np.inf, 0
        self.stage = "align"
        self.steps = 0
        self.joint: int | None = None

    @property
    def failed(self) -> bool:
        """Whether a try of it has missed: the press it ends with stalled, or a grasp held
        nothing or stalled (the skill tries again all the same)."""
        return self.then.failed if self.handed_over and self.then is not None else self.missed

    @property
    def moved(self) -> bool:
        """Whether the part has moved as it held or pressed it (sensed: by the hand's
        path; the skill handed over to says for it)."""
        if self.handed_over and self.then is not None:
            return self.then.moved
        return self._moved

    def action(self) -> np.ndarray:
        if self.handed_over:
            assert self.then is not None
            return self.then.action()
        env = self.env
        self.steps += 1
        tip = env.tip_position
        grip = 1.0 if self.press else -1.0
        if self.stage == "align":
            standoff = self.grasp + self.out * STANDOFF
            off = np.linalg.norm(standoff - tip)
            aligned = off < 0.006 or (off < 0.02 and self.steps > 60)
            if aligned and abs(env.roll - self.roll) < 0.05:
                self.stage, self.steps, self.recent = "insert", 0, []
            return self._to(standoff, self.roll, grip)
        if self.press:
            inside = self.grasp + self.push * (PRESS_DEPTH if self._through else 0.0)
        else:
            inside = self.grasp - self.out * self.depth
        if self.stage == "insert":
            touched = self.stop_on_touch and self._stopped_ahead(tip)
            if touched or np.linalg.norm(inside - tip) < 0.006 or self.steps > 40:
                self.stage, self.steps = ("act" if self.press else "close"), 0
                self.hold = self._touch_point(tip) if touched else inside
            return self._to(inside, self.roll, grip, INSERT_SPEED)
        if self.stage == "close":
            if self.steps >= CLOSE_STEPS:
                self.stage, self.steps = "act", 0
                self._feel()
            return self._to(self.hold, self.roll, 1.0)
        return self._act(tip)

    def _to(self, goal: np.ndarray, roll: float, grip: float, speed: float = 1.0) -> np.ndarray:
        roll_speed = np.clip((roll - self.env.roll) / self.env.max_roll_step, -1.0, 1.0)
        env = self.env  # steer the servo goal, not the lagging tip: it settles where asked
        move = np.clip(env.to_frame(goal - env.tip_goal, vector=True) / env.max_step, -1, 1)
        move = move * speed
        return np.append(move, [roll_speed * speed, grip]).astype(np.float32)

    def _touch_point(self, tip: np.ndarray) -> np.ndarray:
        """Where the fingers close once their ends have met the part: 2 mm back from
        where they stopped; sensed, on the line they went in along (a stop is felt some
        steps after the touch, and the part's round face has pushed the hand aside by
        then)."""
        if self.sensing is None:
            return tip + self.out * 0.002
        return self.grasp + self.out * (float((tip - self.grasp) @ self.out) + 0.002)

    def _stopped_ahead(self, tip: np.ndarray) -> bool:
        """Whether the fingers' ends have met something going in: their pads' contacts
        ahead, or sensing, the tip gaining less than `STOPPED_MOTION` along the fingers in
        `STOPPED_STEPS` steps."""
        if self.sensing is None:
            return bool(self._touched(("_tip",), "ahead"))
        self.recent = [*self.recent[-STOPPED_STEPS:], tip]
        if len(self.recent) <= STOPPED_STEPS:
            return False
        return float((self.recent[-1] - self.recent[0]) @ self.env.fingers) < STOPPED_MOTION

    def _touched(self, parts: tuple[str, ...] = ("", "_tip"), way: str = "any") -> list[int]:
        """The bodies outside the hand that its fingers (or the given parts of them:
        "" the fingers, "_tip" their pads) touch now: `way` "ahead", only where they push
        on along the fingers (their ends stopped); "between", only across them (a part
        held between the fingers); "any", either."""
        env = self.env
        m, d = env.model, env.data
        hand = {
            m.body(f"baxter/{env.side[0]}_gripper_{f}_finger{t}").id
            for f in "lr"
            for t in ("", "_tip")
        }
        mine = {
            m.body(f"baxter/{env.side[0]}_gripper_{f}_finger{t}").id for f in "lr" for t in parts
        }
        closing = d.site_xmat[env._tip_site].reshape(3, 3)[:, 1]
        out = []
        for c in d.contact[: d.ncon]:
            bodies = (int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2]))
            normal = c.frame[:3]
            if way == "ahead" and abs(float(normal @ env.fingers)) < 0.7:
                continue
            if way == "between" and abs(float(normal @ closing)) < 0.7:
                continue
            for a, b in (bodies, bodies[::-1]):
                if a in mine and b not in hand:
                    out.append(b)
        return out

    def _feel(self) -> None:
        """The joint of the part the fingers touch (the nearest jointed ancestor of the
        touched body), and the grasp point in that part's frame; sensing, whether the
        fingers stopped open on something, and where the hand and wrist are then."""
        if self.sensing is not None:
            if self.env.gripper_opening() >= HELD_OPENING:
                self.joint = 0  # holding (no joint is read)
                self.start, self.start_roll = self.env.tip_position, self.env.roll
                self.path = [self.start]
                self._first_way = _first_way(self.start, self.motion)
                self.straying = False  # the hand's path has left the motion's (`felt`)
                self.trusted: PartMotion | None = self.motion  # this hold's start: the last one's
                self.best, self.since = -np.inf, 0
            return
        m = self.env.model
        for touched in self._touched(way="between"):
            body = moving_ancestor(m, touched)
            if body is not None:
                self.joint = int(m.body_jntadr[body])
                held = self.env.joint_affordance(self.joint)  # the target's, or another area's
                self.sign = 1.0 if held is None else held.sign  # the way that part opens
                self.body = body
                self.held = self._local(self.env.tip_position)
                self.grasp_local = self._local(self.grasp)
                self.best, self.since = -np.inf, 0
                return

    def _local(self, point: np.ndarray) -> np.ndarray:
        d = self.env.data
        return d.xmat[self.body].reshape(3, 3).T @ (point - d.xpos[self.body])

    def _world(self, local: np.ndarray) -> np.ndarray:
        d = self.env.data
        return d.xmat[self.body].reshape(3, 3) @ local + d.xpos[self.body]

    def _stalled(self, moved: float, gain: float, steps: int = STALL_STEPS) -> bool:
        """Whether how far the part has `moved` has grown by less than `gain` in the last
        `steps` steps (called once a step while acting)."""
        if moved > self.best + gain:
            self.best, self.since = moved, 0
        self.since += 1
        return self.since > steps

    def _act(self, tip: np.ndarray) -> np.ndarray:
        env = self.env
        if self.press:  # push on through the rocker's half, or the lever down
            if self.sensing is None:
                stalled = self._stalled(env.progress, PRESS_GAIN)
            else:
                travel = float((tip - self.grasp) @ self.push)
                self._moved = self._moved or travel > PRESS_MOVED
                stalled = self._stalled(travel, PRESS_TRAVEL)
            if stalled:
                self.missed = True
                if self.then is not None:
                    self.handed_over = True  # it does not give: the other way
                    return self.action()
            return self._to(self.grasp + self.push * PRESS_DEPTH, self.roll, 1.0, ACT_SPEED)
        if self.joint is None:
            self._feel()
            if self.joint is None:
                if self.steps > FEEL_STEPS:  # nothing in hand: open, back off, again
                    self.stage, self.steps, self.missed = "align", 0, True
                return self._to(tip, self.roll, 1.0)
        if self.sensing is None:
            m, d = env.model, env.data
            sign = self.sign
            moved = sign * float(d.qpos[m.jnt_qposadr[self.joint]])
            axis = d.xaxis[self.joint].copy()
            anchor = d.xanchor[self.joint]
            held = self._world(self.held)
            slide = int(m.jnt_type[self.joint]) == SLIDE
        else:
            sign = 1.0  # the motion's axis is oriented to open
            motion = self._sensed_motion(tip)
            axis, slide = motion.axis, motion.type == "translation"
            anchor = tip if motion.origin is None else motion.origin
            held = _on_path(tip, self.start, motion)
        arm = held - anchor
        radial = arm - (arm @ axis) * axis
        twist = bool(not slide and np.linalg.norm(radial) < TWIST_RADIUS)  # turn it in place
        if self.sensing is not None:
            moved = self._hand_moved(tip, motion, twist)
        self._moved = self._moved or moved > STALL_MOTION
        # an arm at its limits (or a knob slipping in the fingers): let go, grasp again
        if self._stalled(moved, STALL_MOTION, TWIST_STALL_STEPS if twist else STALL_STEPS):
            if self.sensing is None:
                self.grasp = self._world(self.grasp_local)
            else:  # the part came with the hand
                self.grasp = self.grasp + (tip - self.start)
            self.stage, self.steps, self.joint, self.missed = "align", 0, None, True
            return self._to(tip, self.roll, -1.0)
        if slide:
            return self._to(held + sign * axis * LINE_LEAD, self.roll, 1.0, ACT_SPEED)
        if twist:  # turn the wrist about the hinge
            along = float(np.sign(axis @ env.fingers)) or 1.0
            if abs(env.roll) > np.pi - 0.1:  # the wrist's end: let go, turn back, again
                self.roll = env.roll - np.sign(env.roll) * np.pi  # the same closing line
                self.stage, self.steps, self.joint = "align", 0, None
            elif self.sensing is not None and moved > TWIST_TRY:  # slipping round: again
                self.stage, self.steps, self.joint, self.missed = "align", 0, None, True
            return self._to(held, env.roll + sign * along, 1.0, ACT_SPEED)
        turn = np.zeros(4)  # a lead of at least ARC_STEP along the arc: a small one drives little
        lead = max(ARC_LEAD, ARC_STEP / max(float(np.linalg.norm(radial)), 1e-6))
        mujoco.mju_axisAngle2Quat(turn, axis, sign * lead)
        ahead = np.zeros(3)
        mujoco.mju_rotVecQuat(ahead, arm, turn)
        return self._to(anchor + ahead, self.roll, 1.0, ACT_SPEED)

    def _hand_moved(self, tip: np.ndarray, motion: PartMotion, twist: bool) -> float:
        """How far the held part has come along `motion`, from the hand alone: the wrist's
        turn for a part turned in place, the angle the tip has turned through about a
        hinge (radians), its travel along a slide (metres)."""
        if twist:
            return abs(self.env.roll - self.start_roll)
        if motion.origin is None:
            return float((tip - self.start) @ motion.axis)
        a, b = self.start - motion.origin, tip - motion.origin
        a, b = _across(a, motion.axis), _across(b, motion.axis)
        return float(np.arctan2(np.cross(a, b) @ motion.axis, a @ b))

    def _sensed_motion(self, tip: np.ndarray) -> PartMotion:
        """The motion the skill began from, or where felt, corrected by the hand's path
        once the path strays from it (`FELT_AGREE`): the hand then follows the way the part
        gives, and once its path is `FELT_PATH` long, takes the circle about the motion's
        axis (vertical for a pull) that fits the path, turning the way the hand went, or
        where no circle of a kitchen's hinge fits it, a slide along the path. A part turned
        close about its axis (a knob, a faucet's handle) leaves too short a path to feel:
        its motion stays as it began."""
        assert self.sensing is not None and self.motion is not None
        begun = self.trusted  # the motion this hold began from
        if not self.sensing.felt or begun is None:
            return self.motion
        if begun.origin is not None and _radius(self.start, begun) < FELT_ARM:
            return self.motion
        if np.linalg.norm(tip - self.path[-1]) > 0.002:
            self.path.append(tip)
        if not self.straying:
            self.straying = bool(
                np.linalg.norm(tip - _on_path(tip, self.start, begun)) > FELT_AGREE
            )
            if not self.straying:
                return self.motion
        path = np.array(self.path)
        chord = path[-1] - path[0]
        if np.linalg.norm(chord) < FELT_PATH:  # the way it gives, as far as it has gone
            recent = path[-1] - path[max(0, len(path) - FELT_RECENT)]
            norm = float(np.linalg.norm(recent))
            way = recent / norm if norm > 0.005 else self._first_way
            return self._felt(PartMotion("translation", way))
        axis = begun.axis if begun.type == "rotation" else np.array([0.0, 0.0, 1.0])
        fitted = round_centre(path, axis)
        if fitted is None or not FELT_RADIUS[0] < fitted[1] < FELT_RADIUS[1]:
            return self._felt(PartMotion("translation", chord / np.linalg.norm(chord)))
        centre = fitted[0]
        turning = np.cross(path[0] - centre, path[-1] - centre) @ axis
        return self._felt(PartMotion("rotation", axis if turning >= 0 else -axis, centre))

    def _felt(self, motion: PartMotion) -> PartMotion:
        if self.motion is None or motion.type != self.motion.type:  # progress anew along it
            self.best, self.since = -np.inf, 0
        self.motion = motion
        return motion


def _radius(point: np.ndarray, motion: PartMotion) -> float:
    """How far `point` lies from a rotation's axis line."""
    assert motion.origin is not None
    return float(np.linalg.norm(_across(point - motion.origin, motion.axis)))


def _across(vector: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """`vector`'s part across the unit `axis`."""
    return vector - (vector @ axis) * axis


def _first_way(point: np.ndarray, motion: PartMotion | None) -> np.ndarray:
    """The way the part's point at `point` starts to move along `motion` (unit): along a
    slide, or along the tangent of a hinge's circle."""
    if motion is None:
        return np.zeros(3)
    if motion.origin is None:
        return motion.axis
    way = np.cross(motion.axis, point - motion.origin)
    norm = float(np.linalg.norm(way))
    return motion.axis if norm < 1e-9 else way / norm


def _on_path(tip: np.ndarray, start: np.ndarray, motion: PartMotion) -> np.ndarray:
    """Where the part's point held at `start` is, moved as far as the hand at `tip` has
    taken it along `motion`: on the line of a slide, or on the circle a hinge turns it
    along (as far along the axis and off it as it was grasped). The hand drifts from it as
    the fingers slip; steering the part's point, not the hand, keeps the pull on its path."""
    if motion.origin is None:
        return start + motion.axis * float((tip - start) @ motion.axis)
    axis = motion.axis
    grasped, now = start - motion.origin, tip - motion.origin
    across, radial = _across(grasped, axis), _across(now, axis)
    length = float(np.linalg.norm(radial))
    if length < 1e-9:
        return start
    return motion.origin + (grasped @ axis) * axis + radial * (np.linalg.norm(across) / length)


def true_skill(env: KitchenActEnv) -> Skill:
    """The skill for this episode's target from the simulator's true geometry: grasp the
    part's outermost piece (a bar, a knob's ball or pointer, a lever) at its middle."""
    assert env.scene is not None
    a = env.affordance
    ids = [env.model.geom(g).id for g in env.scene.areas[env.targets[0].instance_id - 1].geoms]
    if a.family in ("switch", "faucet"):  # the rocker, the lever: not the plate, the spout
        body = env.model.jnt_bodyid[a.joint]
        ids = [g for g in ids if env.model.geom_bodyid[g] == body]
    points = area_points(env.model, env.data, ids)
    out = -env.fingers
    depth = points @ out
    front = depth.max()
    if a.family == "switch":  # the middle of the rocker's half that stands out, on its face
        centre = points.mean(axis=0)
        half = 0.6 * (points[:, 2].max() - points[:, 2].min()) / 2
        press = 1 if a.sign > 0 else -1
        grasp = centre + np.array([0.0, 0.0, press * half]) + out * (front - centre @ out)
        return Skill(env, grasp, 0.0, press)
    # the piece to hold: the geoms that reach within PIECE_DEPTH of the front
    owner = np.concatenate([[g] * len(area_points(env.model, env.data, [g])) for g in ids])
    held = np.isin(owner, np.unique(owner[depth >= front - PIECE_DEPTH]))
    grasp = grasp_skill(env, points, held, a.family)
    if a.family == "faucet" and abs(env.data.xaxis[a.joint][2]) < 0.5:  # a mixer's lever
        return _lever_skill(env, points, then=grasp)
    return grasp


def grasp_skill(
    env: KitchenActEnv,
    points: np.ndarray,
    held: np.ndarray,
    family: str,
    round_piece: bool = False,
    axis: np.ndarray | None = None,
    sensing: Sensing | None = None,
) -> Skill:
    """The grasp of the piece that `held` (a mask) picks out of a part's surface `points`
    (world; the rest is what lies behind and beside it): across its long axis, at its
    middle, the fingers' ends stopping short of what stands behind the piece where they
    sweep as they close (a stove knob's face behind its pointer; not a knob's stem between
    them). The middle is half the piece's width behind its front; or, for a `round_piece`
    (a bar or a ball seen from one side, the near side only), the centre of the circle
    (across a bar) or sphere that fits its points best (`round_centre`). The long axis is
    the cap's (`long_axis`) unless `axis` is given; `sensing` is the skill's."""
    out = -env.fingers
    depth = points @ out
    front = depth[held].max()
    cap = points[held & (depth >= front - PIECE_DEPTH)]
    axis = long_axis(cap, env.fingers) if axis is None else axis
    roll = grasp_roll(env.fingers, axis)
    closing = closing_line(env.fingers, roll)
    centre = cap.mean(axis=0)
    width = np.ptp(points[held] @ closing)
    grasp = centre + out * (front - width / 2 - centre @ out)
    fitted = round_centre(points[held], axis) if round_piece else None
    if fitted is not None and np.linalg.norm(fitted[0] - grasp) < width:
        grasp, radius = fitted  # the piece is what lies on the fitted surface
        off = points - grasp
        if axis is not None:
            off -= np.outer(off @ axis, axis)
        held, width = np.linalg.norm(off, axis=1) < radius + 0.002, 2 * radius
    rest = points[~held] - grasp
    across = np.cross(closing, env.fingers)
    c = np.abs(rest @ closing)
    under = (c > width / 2 + 0.001) & (c < FINGER_SWEEP) & (np.abs(rest @ across) < 0.021)
    room = 0.012
    if under.any():
        room = min(room, float(-(rest[under] @ out).max()) - 0.003)
    return Skill(
        env,
        grasp,
        roll,
        depth=max(room, 0.0),
        stop_on_touch=family == "stove_knob",
        sensing=sensing,
    )


def _lever_skill(env: KitchenActEnv, points: np.ndarray, then: Skill) -> Skill:
    """A mixer's lever, seen as `points` (its top at least), hinged at its front on the
    faucet and reaching back over the counter: pushed down at its middle from above with
    the hand shut (held at its front, it has little arm to turn, and the fingers closing
    about it there may meet the faucet's body); where that stalls (the wrist on the spout,
    or a lever that turns the other way), go on with `then` (its grasp)."""
    out = -env.fingers
    depth = points @ out
    grasp = points.mean(axis=0)  # across the lever; along it, the middle of its length
    grasp += out * ((depth.min() + depth.max()) / 2 - grasp @ out)
    grasp[2] = points[:, 2].max() + LEVER_CLEAR
    down = np.array([0.0, 0.0, -1.0])
    sensing = None if then.sensing is None else Sensing()
    return Skill(env, grasp, 0.0, press=1, push=down, then=then, sensing=sensing)


def _press_skill(
    env: KitchenActEnv, point: np.ndarray, points: np.ndarray, sensing: Sensing | None
) -> Skill | None:
    """The press of a switch seen as `points` about its plate's lifted `point`: its rocker
    is what stands out of the plate; the half of it that stands further out is pressed, the
    upper one where it is flush (a rocker at the end of its travel that pressing its lower
    half cannot turn). None without a rocker (an outlet's sockets stand 3 mm out)."""
    out = -env.fingers * [1.0, 1.0, 0.0]  # the wall's normal: the fingers may pitch down
    out /= np.linalg.norm(out)
    depth = points @ out
    across = points - point
    across -= np.outer(across @ out, out)
    plate = np.linalg.norm(across, axis=1) < PLATE_RADIUS
    points, depth = points[plate], depth[plate]
    if not len(points):
        return None
    rocker = depth > np.median(depth) + ROCKER_RELIEF / 2
    if rocker.sum() < ROCKER_POINTS or depth.max() - np.median(depth) < ROCKER_RELIEF:
        return None
    points, depth = points[rocker], depth[rocker]
    z = points[:, 2]
    middle = (z.min() + z.max()) / 2
    upper, lower = depth[z > middle].max(initial=-np.inf), depth[z <= middle].max(initial=-np.inf)
    press = -1 if lower > upper + ROCKER_TILT else 1
    grasp = points.mean(axis=0)
    grasp[2] = middle + press * 0.3 * (z.max() - z.min())  # as `true_skill` presses
    grasp = grasp + out * (depth.max() - grasp @ out)
    higher = grasp + np.array([0.0, 0.0, press * PRESS_RETRY])
    further = Skill(env, higher, 0.0, press, sensing=sensing)
    return Skill(env, grasp, 0.0, press, then=further, sensing=sensing)


def seen_skill(
    env: KitchenActEnv, point: np.ndarray, box: np.ndarray, motion: str = "privileged"
) -> Skill | None:
    """The skill for a detection of the episode's category from what the head camera's depth
    shows inside its `box` about its lifted `point` (`KitchenReachEnv.detection_targets`),
    as the true geometry's (`true_skill`) but from seen surface points: the piece held is
    what stands out nearest the hand (a mixer's: its highest points, the lever over the
    spout; a faucet handle's: all of its post above the counter), a switch is pressed on
    the half of its rocker that stands out. None where the points show nothing to act on:
    too few, a plate without a rocker (an outlet), or a faucet's box with nothing standing
    above the counter. `motion` (`MOTION_MODES`) is how the skill learns how the part
    moves once held: from the simulator's joint, or from the detection's motion (with
    `env` a `RobotView`, as it must be then), corrected as the hand moves where "felt"
    (which begins from a straight pull where a door's or drawer's hinge is predicted at its
    handle, `FELT_ARM`)."""
    family = FAMILY_OF.get(category(env.target_category).name, "door")
    sensing = None
    if motion != "privileged":
        out = -np.asarray(env.fingers)
        sensing = Sensing(PartMotion.seen(env, box, out), felt=motion == "felt")
    pose, k = env.seen_pose, env.seen_intrinsics
    mixer = (
        family == "faucet"
        and (box[3] - box[1]) * pose.world_to_camera(point[None])[0, 2] / k.fy > LEVER_FAUCET
    )
    points = env.box_points(box)
    out = -env.fingers
    depth = points @ out
    near = np.abs(depth - point @ out) < (FAUCET_DEPTH if mixer else SEEN_DEPTH)
    points, depth = points[near], depth[near]
    if len(points) < SEEN_POINTS:
        return None
    if family == "switch":
        return _press_skill(env, point, points, None if sensing is None else Sensing())
    if mixer:  # the lever alone, as the true geometry holds it (not the body beneath)
        points = points[points[:, 2] >= points[:, 2].max() - LEVER_TOP]
        grasp = grasp_skill(env, points, np.ones(len(points), bool), family, sensing=sensing)
        return _lever_skill(env, points, then=grasp)
    if family == "faucet":  # a handle: all of it, its post and cross-bar, not the counter
        rim = np.cross([0.0, 0.0, 1.0], out)  # its post's front rim, level across the hand
        held = points[:, 2] > points[:, 2].min() + ON_COUNTER
        if not held.any():  # all of it flat on the counter: no handle there
            return None
        rim /= np.linalg.norm(rim)
        return grasp_skill(env, points, held, family, axis=rim, sensing=sensing)
    held = depth >= depth.max() - PIECE_DEPTH
    round_piece = family in ("drawer", "door")
    skill = grasp_skill(env, points, held, family, round_piece=round_piece, sensing=sensing)
    if (
        round_piece
        and sensing is not None
        and sensing.felt
        and skill.motion is not None
        and skill.motion.origin is not None
        and _radius(skill.grasp, skill.motion) < FELT_ARM
    ):  # a door's hinge at its handle is none: pull straight out and feel it as it gives
        skill.motion = PartMotion("translation", out)
    if family == "stove_knob" and skill.motion is not None and skill.motion.origin is not None:
        # a knob turns about its own shaft: in place, about the predicted axis through the
        # grasp, wherever the predicted origin lies (2 cm off, and the twist is a pull)
        skill.motion = PartMotion("rotation", skill.motion.axis, skill.grasp)
    return skill


def round_centre(points: np.ndarray, axis: np.ndarray | None) -> tuple[np.ndarray, float] | None:
    """The centre and radius of the sphere (`axis` None) or of the cylinder about `axis`
    whose surface fits `points` best (an algebraic least-squares fit: |p - c|^2 = r^2 is
    linear in c and r^2 - |c|^2), the centre on the cylinder's axis halfway between the
    points' ends along it (nearer parts show more pixels: their mean lies off the middle);
    None where they are too few or lie on a line or plane."""
    if len(points) < SEEN_POINTS:
        return None
    middle = points.mean(axis=0)
    flat = points - middle
    if axis is not None:
        along = flat @ axis
        middle = middle + axis * (along.min() + along.max()) / 2
        flat = flat - np.outer(along, axis)
    a = np.column_stack([2 * flat, np.ones(len(flat))])
    solution, _, rank, _ = np.linalg.lstsq(a, (flat**2).sum(axis=1), rcond=None)
    if rank < (3 if axis is not None else 4):
        return None
    centre = solution[:3]
    return middle + centre, float(np.sqrt(max(solution[3] + centre @ centre, 0.0)))


class SkillPolicy:
    """The family's skill on the true target (`true_skill`): what the scripted controllers
    do when they know where the part is."""

    def reset(self, env: KitchenActEnv, obs: dict[str, Any]) -> None:
        self.skill = true_skill(env)

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        return self.skill.action()


class DetectionSkillPolicy:
    """See, choose, reach, act: the best reachable detection of the target category whose
    box the head camera's depth shows something to act on in (`seen_skill`) lifts to 3-D
    (`KitchenReachEnv.detection_targets`); the category chooses the skill, the seen points
    where and how to grasp or press. Where a try misses and nothing has moved (a false
    detection, the wrong part of a faucet), the next detection is tried. With no such
    detection the arm holds still.

    `motion` (`MOTION_MODES`) is how the part moves once held: "privileged" reads its joint
    from the simulator; "predicted" and "felt" take the detection's motion (felt: corrected
    from the hand's path) and see the environment only through a `RobotView`, whatever
    they are handed."""

    def __init__(self, motion: str = "privileged") -> None:
        if motion not in MOTION_MODES:
            raise ValueError(f"unknown motion {motion!r}; expected one of {MOTION_MODES}")
        self.motion = motion

    @property
    def privileged(self) -> bool:
        return self.motion == "privileged"

    def reset(self, env: KitchenActEnv, obs: dict[str, Any]) -> None:
        if not self.privileged:
            env = RobotView(env)  # type: ignore[assignment]
        self.env = env
        seen = Detections.from_array(obs["detections"]) if "detections" in obs else None
        if not self.privileged:
            seen = env.detections  # with their motion
        skills: dict[tuple[float, ...], Skill] = {}

        def accept(point: np.ndarray, box: np.ndarray) -> bool:
            skill = seen_skill(env, point, box, self.motion)
            if skill is not None:
                skills[tuple(box)] = skill
            return skill is not None

        ranked = env.detection_targets(seen, accept=accept, beyond=PAST_REACH)
        self.skills = [skills[tuple(box)] for _, box in ranked]
        self.skill = self.skills.pop(0) if self.skills else None

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        if self.skill is None:
            return np.zeros(self.env.action_space.shape or (), np.float32)
        unmoved = self.env.progress < PRESS_GAIN if self.privileged else not self.skill.moved
        if self.skill.failed and self.skills and unmoved:
            self.skill = self.skills.pop(0)
        return self.skill.action()


# `kitchen-sim reach-eval --task act --policy NAME`
ACT_POLICIES = {"oracle": SkillPolicy, "detector": DetectionSkillPolicy, "random": RandomPolicy}
