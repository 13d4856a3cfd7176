"""Procedural kitchens: a seed -> a `SceneSpec`.

Layouts: "straight" (one run on the back wall), "L" (back + left), "U" (back + left +
right), "galley" (left + right, the robot in the corridor) and "island" (back run plus a
freestanding island in front of it). Every random draw comes from one generator seeded by
the scene's seed, so the spec, and the scene built from it, is a pure function of the seed
(and of the optional overrides).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from kitchen_sim.scene.objects import KITCHEN_OBJECTS
from kitchen_sim.scene.sampling import (
    ROOM_HEIGHT,
    Wall,
    openings,
    outlets_and_switches,
    place_objects_and_distractors,
    place_robot,
    room_door,
    sample_lighting,
    sample_lights,
    sample_sensor,
    sample_shapes,
    sample_style,
    to_world,
    uniform,
    wall_picture,
    walls,
)
from kitchen_sim.scene.spec import (
    DeviceSpec,
    FurnitureSpec,
    ModuleSpec,
    Palette,
    Randomization,
    RobotPlacement,
    RunSpec,
    SceneSpec,
    module_openings,
)
from kitchen_sim.scene.styles import PALETTES

LAYOUTS = ("straight", "L", "U", "galley", "island")
RUN_DEPTH = 0.6


def sample_modules(
    rng: np.random.Generator,
    rand: Randomization,
    length: float,
    required: Sequence[str],
    fridge: bool = False,
    wall_units: bool = True,
) -> tuple[ModuleSpec, ...]:
    """Fill a run of `length` with the required modules and cabinets or drawers."""
    widths = {
        "sink": (0.8, 0.9),
        "range": (0.6, 0.76),
        "dishwasher": (0.6, 0.6),
        "fridge": (0.75, 0.9),
        "cabinet": (0.6, 0.9),
    }
    kinds = list(required)
    if "sink" in kinds and rng.random() < 0.5:
        kinds.insert(kinds.index("sink") + 1, "dishwasher")
    chosen = [(k, float(rng.uniform(*widths[k]))) for k in kinds]
    used = sum(w for _, w in chosen) + (0.8 if fridge else 0.0)
    while length - used > 0.45:
        w = float(min(rng.choice([0.45, 0.5, 0.6, 0.8, 0.9]), length - used))
        chosen.insert(
            int(rng.integers(0, len(chosen) + 1)),
            ("drawers" if rng.random() < 0.3 and w <= 0.6 else "cabinet", w),
        )
        used += w
    if fridge:
        if rng.random() < 0.5:
            chosen.insert(0, ("fridge", 0.8))
        else:
            chosen.append(("fridge", 0.8))
    x = max(0.0, (length - sum(w for _, w in chosen)) / 2)
    modules = []
    for kind, w in chosen:
        wall = {"range": "hood", "fridge": "none"}.get(
            kind, "cabinet" if rng.random() < (0.5 if kind == "sink" else 0.85) else "none"
        )
        if not wall_units:
            wall = "none"
        doors = 2 if w > 0.6 else 1
        ajar = openings(rng, rand, module_openings(kind, doors, wall))
        knobs = (
            tuple(float(rng.uniform(0.8, 3.0)) if rng.random() < 0.2 else 0.0 for _ in range(4))
            if kind == "range"
            else ()
        )
        modules.append(ModuleSpec(kind, round(x, 4), round(w, 4), doors, wall, ajar, knobs))
        x += w
    return tuple(modules)


def _runs(
    rng: np.random.Generator, rand: Randomization, layout: str, width: float, depth: float
) -> tuple[RunSpec, ...]:
    d = RUN_DEPTH

    def _modules(length: float, required: Sequence[str], fridge: bool) -> tuple[ModuleSpec, ...]:
        return sample_modules(rng, rand, length, required, fridge)

    fridge = rng.random() < 0.75
    if layout in ("straight", "island"):
        main = RunSpec((width, depth), math.pi, _modules(width, ["sink", "range"], fridge))
        runs = [main]
        if layout == "island":
            length = float(rng.uniform(1.5, 2.1))
            y = depth - d - float(rng.uniform(1.0, 1.2))
            x0 = width / 2 + length / 2 + float(rng.uniform(-0.3, 0.3))
            kind = "range" if rng.random() < 0.3 else "cabinet"
            runs.append(
                RunSpec((x0, y), math.pi, _modules(length, [kind], False), island=True, depth=0.75)
            )
        return tuple(runs)
    if layout == "L":
        return (
            RunSpec((width, depth), math.pi, _modules(width, ["sink", "range"], False)),
            RunSpec((0.0, depth - d), -math.pi / 2, _modules(depth - d - 1.6, [], fridge)),
        )
    if layout == "U":
        side = depth - d - 1.9
        return (
            RunSpec((width, depth), math.pi, _modules(width, ["sink"], False)),
            RunSpec((0.0, depth - d), -math.pi / 2, _modules(side, ["range"], False)),
            RunSpec((width, depth - d - side), math.pi / 2, _modules(side, [], fridge)),
        )
    if layout == "galley":
        length = depth - 0.3
        return (
            RunSpec((0.0, depth), -math.pi / 2, _modules(length, ["sink"], fridge)),
            RunSpec((width, depth - length), math.pi / 2, _modules(length, ["range"], False)),
        )
    raise ValueError(f"unknown layout {layout!r}; expected one of {LAYOUTS}")


def _devices(rng: np.random.Generator, runs: Sequence[RunSpec]) -> list[DeviceSpec]:
    devices = []
    for run in runs:
        if run.island:
            continue
        wall = Wall(run.origin, run.yaw, sum(m.width for m in run.modules))
        free = [(m.x, m.x + m.width) for m in run.modules if m.kind not in ("range", "fridge")]
        devices += outlets_and_switches(rng, wall, free, outlet_z=(1.02, 1.2))
    return devices


def _furniture(
    rng: np.random.Generator,
    rand: Randomization,
    layout: str,
    runs: Sequence[RunSpec],
    width: float,
    depth: float,
    robot: tuple[float, float],
) -> list[FurnitureSpec]:
    out: list[FurnitureSpec] = []
    if layout == "island":
        island = runs[1]
        length = sum(m.width for m in island.modules)
        for end in (0.0, length):
            if rng.random() < 0.8:
                x, y = to_world(island.origin, island.yaw, end + (0.3 if end else -0.3), 0.45)
                out.append(FurnitureSpec("stool", (x, y), 0.0, (0.36, 0.36, 0.65)))
        return out
    if layout == "U":
        return out
    # a table with chairs beside the robot's line of sight, towards the free side
    side = 1.0 if layout == "L" else float(rng.choice([-1.0, 1.0]))
    tw, td = uniform(rng, (0.8, 1.2)), uniform(rng, (0.7, 0.9))
    tx = robot[0] + side * uniform(rng, (1.0, 1.3))
    tx = float(np.clip(tx, tw / 2 + 0.55, width - tw / 2 - 0.55))
    ty = depth - RUN_DEPTH - uniform(rng, (1.0, 1.4))
    if layout == "galley":
        tx, ty = width / 2, depth - 0.3 - td / 2 - 0.5
    if abs(tx - robot[0]) < 0.9 and abs(ty - robot[1]) < 0.9:
        return out
    out.append(FurnitureSpec("table", (tx, ty), 0.0, (tw, td, 0.75)))
    for sx in (-1, 1):
        if rng.random() < 0.8:
            cx = tx + sx * (tw / 2 + 0.05)
            if abs(cx - robot[0]) > 0.7:
                out.append(FurnitureSpec("chair", (cx, ty), sx * math.pi / 2, (0.42, 0.42, 0.46)))
    return out


def _robot(
    rng: np.random.Generator,
    rand: Randomization,
    layout: str,
    runs: Sequence[RunSpec],
    width: float,
    depth: float,
) -> RobotPlacement:
    if layout == "galley":
        robot = place_robot(rng, rand, (width / 2, width / 2), uniform(rng, (2.2, 2.7)))
        pan = float(rng.choice([-1, 1])) * uniform(rng, (0.35, 0.6))
        return RobotPlacement(robot.pos, robot.yaw, pan, robot.camera)
    front = depth - RUN_DEPTH
    if layout == "island":
        front = runs[1].origin[1] - runs[1].depth
    spread = (0.45, 0.6) if layout in ("L", "U") else (0.35, 0.65)
    return place_robot(rng, rand, (spread[0] * width, spread[1] * width), front)


DOOR_STREAM = 23  # _door's generator: default_rng([scene seed, DOOR_STREAM])


def _door(
    seed: int, rand: Randomization, layout: str, width: float, depth: float
) -> tuple[FurnitureSpec, DeviceSpec] | None:
    """With `rand.room_door_probability`, a door to the next room (and its light switch) on
    a wall the layout leaves free: the right wall, or the back wall of a galley (a U
    kitchen has none), from `seed`'s own stream."""
    rng = np.random.default_rng([seed, DOOR_STREAM])
    if layout == "U" or rng.random() >= rand.room_door_probability:
        return None
    if layout == "galley":  # between the two runs, the switch on the door's left
        wall, span = walls(width, depth)["back"], (RUN_DEPTH + 0.55, width - RUN_DEPTH - 1.2)
    else:  # clear of the back run
        wall, span = walls(width, depth)["right"], (0.7, depth - RUN_DEPTH - 0.8)
    return room_door(rng, rand, wall, uniform(rng, span))


def sample_kitchen(
    seed: int,
    *,
    layout: str | None = None,
    layouts: Sequence[str] = LAYOUTS,
    palettes: Sequence[Palette] = PALETTES,
    rand: Randomization = Randomization(),
) -> SceneSpec:
    """Sample a kitchen.

    Args:
        seed: the only source of randomness.
        layout: force one of `LAYOUTS`; by default drawn from `layouts`.
        layouts: layouts to draw from (dataset splits hold some out).
        palettes: palettes to draw the style from (dataset splits hold some out).
        rand: the ranges of every randomised quantity.

    Raises:
        ValueError: for an unknown layout or an empty palette or layout list.
    """
    for name in [layout] if layout is not None else layouts:
        if name not in LAYOUTS:
            raise ValueError(f"unknown layout {name!r}; expected one of {LAYOUTS}")
    if not palettes or not layouts:
        raise ValueError("palettes and layouts must not be empty")
    rng = np.random.default_rng(seed)
    layout = layout or layouts[int(rng.integers(len(layouts)))]
    width = uniform(rng, (3.6, 4.8))
    depth = uniform(rng, (4.0, 4.8))
    runs = _runs(rng, rand, layout, width, depth)
    robot = _robot(rng, rand, layout, runs, width, depth)
    furniture = _furniture(rng, rand, layout, runs, width, depth, robot.pos)
    devices = _devices(rng, runs)
    objects = place_objects_and_distractors(rng, rand, runs, furniture, KITCHEN_OBJECTS)
    side = walls(width, depth)["right" if layout in ("straight", "island") else "front"]
    if rng.random() < 0.6:
        devices.append(wall_picture(rng, side, uniform(rng, (0.8, side.length - 0.8)), 1.6))
    door = _door(seed, rand, layout, width, depth)
    if door is not None:
        furniture.append(door[0])
        devices = [d for d in devices if d.kind != "frame" or door[0].yaw != side.yaw]
        devices.append(door[1])
    return SceneSpec(
        seed=seed,
        room="kitchen",
        layout=layout,
        size=(width, depth, ROOM_HEIGHT),
        style=sample_style(rng, palettes, seed, rand),
        lights=sample_lights(rng, rand, width, depth),
        runs=runs,
        furniture=tuple(furniture),
        devices=tuple(devices),
        objects=objects,
        robot=robot,
        lighting=sample_lighting(seed, rand),
        sensor=sample_sensor(seed, rand),
        shapes=sample_shapes(seed, rand, (width, depth, ROOM_HEIGHT), robot.pos),
    )
