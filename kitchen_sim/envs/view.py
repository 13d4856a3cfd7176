"""What a policy that acts "from what is seen" may read of an environment: Baxter's own
sensors, and nothing of the scene's model or state.

`RobotView(env)` passes on only `SENSORS`: the arm's and the wrist's own state (the tip from
the joints' forward kinematics, the servo's goal, the roll, the fingers' opening and the
direction they point in, the step sizes), the head camera (its pose and intrinsics, its
depth inside a detection's box, the detections and the 3-D points they lift to through
that depth, with the robot's own pixels filtered out), what the arm can reach, and the
instruction (the category to act on). Reading anything else (`model`, `data`, `scene`,
`progress`, the target's joint or labels) raises `AttributeError` naming what may be read,
so that a policy given a view is honest by construction: the benchmark hands it to an
outside policy that declares `sensors = True`, `kitchen-sim reach-eval --task act --motion
predicted|felt` to its own.
"""

from __future__ import annotations

from typing import Any

SENSORS = frozenset(
    {
        # the action's form
        "action_space",
        "observation_space",
        "max_step",
        "max_roll_step",
        "to_frame",
        # the arm, the wrist and the fingers
        "tip_position",
        "tip_goal",
        "roll",
        "fingers",
        "gripper_opening",
        "reachable",
        "shoulder",
        # the head camera and what the detector found in its view
        "seen_pose",
        "seen_intrinsics",
        "box_points",
        "detections",
        "detection_targets",
        # the instruction
        "target_category",
    }
)


class RobotView:
    """`env` as a policy acting from what is seen may read it (`SENSORS`)."""

    __slots__ = ("_env",)

    def __init__(self, env: Any) -> None:
        object.__setattr__(self, "_env", env._env if isinstance(env, RobotView) else env)

    def __getattr__(self, name: str) -> Any:
        if name in SENSORS:
            return getattr(object.__getattribute__(self, "_env"), name)
        raise AttributeError(
            f"{name!r} is not one of Baxter's own sensors; a policy acting from what is seen "
            f"reads only: {', '.join(sorted(SENSORS))}"
        )

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("a robot's view of the environment is read-only")
