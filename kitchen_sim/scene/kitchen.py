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

from kitchen_sim.robot.baxter import HeadCamera
from kitchen_sim.scene.fixtures import Surface, module_surfaces
from kitchen_sim.scene.objects import CATALOGUE
from kitchen_sim.scene.spec import (
    DeviceSpec,
    FurnitureSpec,
    LightSpec,
    ModuleSpec,
    ObjectSpec,
    Palette,
    RobotPlacement,
    RunSpec,
    SceneSpec,
    Style,
)
from kitchen_sim.scene.styles import PALETTES

LAYOUTS = ("straight", "L", "U", "galley", "island")
ROOM_HEIGHT = 2.6
RUN_DEPTH = 0.6
OBJECT_COLOURS = (
    (0.85, 0.85, 0.85, 1.0),
    (0.2, 0.35, 0.7, 1.0),
    (0.75, 0.2, 0.15, 1.0),
    (0.95, 0.8, 0.3, 1.0),
    (0.25, 0.55, 0.3, 1.0),
    (0.15, 0.15, 0.15, 1.0),
    (0.6, 0.6, 0.65, 1.0),
    (0.9, 0.55, 0.25, 1.0),
    (0.55, 0.35, 0.6, 1.0),
    (0.7, 0.55, 0.4, 1.0),
)


def run_to_world(run: RunSpec, x: float, y: float) -> tuple[float, float]:
    """A point in a run's local frame -> world (x, y)."""
    c, s = math.cos(run.yaw), math.sin(run.yaw)
    return (run.origin[0] + c * x - s * y, run.origin[1] + s * x + c * y)


def _modules(
    rng: np.random.Generator, length: float, required: Sequence[str], fridge: bool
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
        n_open = {"cabinet": 1, "drawers": 3, "sink": 1, "range": 1, "dishwasher": 1, "fridge": 2}[
            kind
        ]
        doors = 2 if w > 0.6 else 1
        n_open = n_open * (doors if kind in ("cabinet", "sink") else 1)
        if wall == "cabinet":
            n_open += doors
        p_open = 0.12 if kind == "fridge" else 0.22
        openings = tuple(
            float(rng.uniform(0.3, 1.0)) if rng.random() < p_open else 0.0 for _ in range(n_open)
        )
        knobs = (
            tuple(float(rng.uniform(0.8, 3.0)) if rng.random() < 0.2 else 0.0 for _ in range(4))
            if kind == "range"
            else ()
        )
        modules.append(ModuleSpec(kind, round(x, 4), round(w, 4), doors, wall, openings, knobs))
        x += w
    return tuple(modules)


def _runs(rng: np.random.Generator, layout: str, width: float, depth: float) -> tuple[RunSpec, ...]:
    d = RUN_DEPTH
    fridge = rng.random() < 0.75
    if layout in ("straight", "island"):
        main = RunSpec((width, depth), math.pi, _modules(rng, width, ["sink", "range"], fridge))
        runs = [main]
        if layout == "island":
            length = float(rng.uniform(1.5, 2.1))
            y = depth - d - float(rng.uniform(1.0, 1.2))
            x0 = width / 2 + length / 2 + float(rng.uniform(-0.3, 0.3))
            kind = "range" if rng.random() < 0.3 else "cabinet"
            runs.append(
                RunSpec(
                    (x0, y), math.pi, _modules(rng, length, [kind], False), island=True, depth=0.75
                )
            )
        return tuple(runs)
    if layout == "L":
        return (
            RunSpec((width, depth), math.pi, _modules(rng, width, ["sink", "range"], False)),
            RunSpec((0.0, depth - d), -math.pi / 2, _modules(rng, depth - d - 1.6, [], fridge)),
        )
    if layout == "U":
        side = depth - d - 1.9
        return (
            RunSpec((width, depth), math.pi, _modules(rng, width, ["sink"], False)),
            RunSpec((0.0, depth - d), -math.pi / 2, _modules(rng, side, ["range"], False)),
            RunSpec((width, depth - d - side), math.pi / 2, _modules(rng, side, [], fridge)),
        )
    if layout == "galley":
        length = depth - 0.3
        return (
            RunSpec((0.0, depth), -math.pi / 2, _modules(rng, length, ["sink"], fridge)),
            RunSpec((width, depth - length), math.pi / 2, _modules(rng, length, ["range"], False)),
        )
    raise ValueError(f"unknown layout {layout!r}; expected one of {LAYOUTS}")


def _devices(rng: np.random.Generator, runs: Sequence[RunSpec]) -> tuple[DeviceSpec, ...]:
    devices = []
    for run in runs:
        if run.island:
            continue
        free = [m for m in run.modules if m.kind not in ("range", "fridge")]
        for m in free:
            if rng.random() < 0.45:
                x = m.x + float(rng.uniform(0.12, m.width - 0.12))
                z = float(rng.uniform(1.02, 1.2))
                devices.append(DeviceSpec("outlet", (*run_to_world(run, x, 0.0), z), run.yaw))
        if free and rng.random() < 0.8:
            m = free[0] if rng.random() < 0.5 else free[-1]
            x = m.x + (0.1 if m is free[0] else m.width - 0.1)
            state = 0.3 if rng.random() < 0.5 else 0.0
            devices.append(DeviceSpec("switch", (*run_to_world(run, x, 0.0), 1.25), run.yaw, state))
    return tuple(devices)


def _furniture(
    rng: np.random.Generator,
    layout: str,
    runs: Sequence[RunSpec],
    width: float,
    depth: float,
    robot: tuple[float, float],
) -> tuple[FurnitureSpec, ...]:
    out: list[FurnitureSpec] = []
    if layout == "island":
        island = runs[1]
        length = sum(m.width for m in island.modules)
        for end in (0.0, length):
            if rng.random() < 0.8:
                x, y = run_to_world(island, end + (0.3 if end else -0.3), 0.45)
                out.append(FurnitureSpec("stool", (x, y), 0.0, (0.36, 0.36, 0.65)))
        return tuple(out)
    if layout == "U":
        return ()
    # a table with chairs beside the robot's line of sight, towards the free side
    side = 1.0 if layout == "L" else float(rng.choice([-1.0, 1.0]))
    tw, td = float(rng.uniform(0.8, 1.2)), float(rng.uniform(0.7, 0.9))
    tx = robot[0] + side * float(rng.uniform(1.0, 1.3))
    tx = float(np.clip(tx, tw / 2 + 0.55, width - tw / 2 - 0.55))
    ty = (
        depth - RUN_DEPTH - float(rng.uniform(1.0, 1.4))
        if layout != "galley"
        else depth - 0.3 - td / 2 - 0.5
    )
    if layout == "galley":
        tx = width / 2
    if abs(tx - robot[0]) < 0.9 and abs(ty - robot[1]) < 0.9:
        return ()
    out.append(FurnitureSpec("table", (tx, ty), 0.0, (tw, td, 0.75)))
    for sx in (-1, 1):
        if rng.random() < 0.8:
            cx = tx + sx * (tw / 2 + 0.05)
            if abs(cx - robot[0]) > 0.7:
                out.append(FurnitureSpec("chair", (cx, ty), sx * math.pi / 2, (0.42, 0.42, 0.46)))
    return tuple(out)


def _world_surfaces(
    runs: Sequence[RunSpec], furniture: Sequence[FurnitureSpec]
) -> list[tuple[RunSpec | None, Surface]]:
    out: list[tuple[RunSpec | None, Surface]] = [
        (run, s)
        for run in runs
        for m in run.modules
        for s in module_surfaces(m, run)
        if not (run.island and s.kind == "shelf")
    ]
    for f in furniture:
        if f.kind == "table":
            w, d, h = f.size
            out.append((None, Surface(f.pos, (w / 2 - 0.08, d / 2 - 0.08), h, "table")))
    return out


def _objects(
    rng: np.random.Generator, surfaces: Sequence[tuple[RunSpec | None, Surface]], count: int
) -> tuple[ObjectSpec, ...]:
    placed: dict[int, list[tuple[float, float, float]]] = {}
    objects: list[ObjectSpec] = []
    areas = np.array(
        [4 * s.half[0] * s.half[1] * (0.6 if s.kind == "shelf" else 1.0) for _, s in surfaces]
    )
    if not len(surfaces):
        return ()
    for _ in range(count * 6):
        if len(objects) >= count:
            break
        i = int(rng.choice(len(surfaces), p=areas / areas.sum()))
        run, surface = surfaces[i]
        kinds = [
            k
            for k, v in CATALOGUE.items()
            if surface.kind in v.surfaces or (surface.kind == "cooktop" and "cooktop" in v.surfaces)
        ]
        if surface.kind == "shelf":
            kinds = [k for k in kinds if CATALOGUE[k].height * CATALOGUE[k].scale[1] < 0.26]
        kind = kinds[int(rng.integers(len(kinds)))]
        spec = CATALOGUE[kind]
        scale = float(rng.uniform(*spec.scale))
        r = spec.radius * scale
        hx, hy = surface.half[0] - r, surface.half[1] - r
        if hx <= 0 or hy <= 0:
            continue
        lx = surface.centre[0] + float(rng.uniform(-hx, hx))
        ly = surface.centre[1] + float(rng.uniform(-hy, hy))
        if any(math.hypot(lx - x, ly - y) < r + pr + 0.01 for x, y, pr in placed.get(i, [])):
            continue
        placed.setdefault(i, []).append((lx, ly, r))
        x, y = run_to_world(run, lx, ly) if run is not None else (lx, ly)
        colour = OBJECT_COLOURS[int(rng.integers(len(OBJECT_COLOURS)))]
        objects.append(
            ObjectSpec(
                kind,
                (round(x, 4), round(y, 4), surface.z),
                float(rng.uniform(-math.pi, math.pi)),
                round(scale, 4),
                colour,
            )
        )
    return tuple(objects)


def _style(rng: np.random.Generator, palettes: Sequence[Palette]) -> Style:
    return Style(
        palette=palettes[int(rng.integers(len(palettes)))],
        handle="knob" if rng.random() < 0.5 else "bar",
        faucet="lever" if rng.random() < 0.6 else "two_handle",
        floor_texture=str(rng.choice(["checker", "speckle", "flat"])),
        counter_speckle=float(rng.choice([0.0, 0.1, 0.25])),
    )


def _lights(rng: np.random.Generator, width: float, depth: float) -> tuple[LightSpec, ...]:
    n = int(rng.integers(1, 4))
    tint = [float(t) for t in rng.uniform(0.85, 1.0, size=3)]
    lights = []
    for i in range(n):
        pos = (
            float(rng.uniform(0.25, 0.75) * width),
            float(rng.uniform(0.3, 0.8) * depth),
            ROOM_HEIGHT - 0.05,
        )
        level = float(rng.uniform(0.45, 0.85)) / math.sqrt(n)
        lights.append(
            LightSpec(
                pos,
                (0.0, 0.15, -1.0),
                (level * tint[0], level * tint[1], level * tint[2]),
                castshadow=i == 0,
            )
        )
    return tuple(lights)


def _robot(
    rng: np.random.Generator, layout: str, runs: Sequence[RunSpec], width: float, depth: float
) -> RobotPlacement:
    pitch = float(rng.uniform(17.0, 24.0))
    camera = HeadCamera(pitch_deg=pitch)
    pan = float(rng.uniform(-0.25, 0.25))
    if layout == "galley":
        y = float(rng.uniform(0.7, 1.1))
        return RobotPlacement(
            (width / 2, y),
            math.pi / 2 + float(rng.uniform(-0.1, 0.1)),
            float(rng.choice([-1, 1]) * rng.uniform(0.35, 0.6)),
            camera,
        )
    front = depth - RUN_DEPTH
    if layout == "island":
        front = runs[1].origin[1] - runs[1].depth
    dist = float(rng.uniform(1.35, 1.75))
    lo, hi = 0.35 * width, 0.65 * width
    if layout in ("L", "U"):
        lo, hi = 0.45 * width, 0.6 * width
    return RobotPlacement(
        (float(rng.uniform(lo, hi)), front - dist),
        math.pi / 2 + float(rng.uniform(-0.12, 0.12)),
        pan,
        camera,
    )


def sample_kitchen(
    seed: int,
    *,
    layout: str | None = None,
    palettes: Sequence[Palette] = PALETTES,
    num_objects: tuple[int, int] = (9, 17),
) -> SceneSpec:
    """Sample a kitchen.

    Args:
        seed: the only source of randomness.
        layout: force one of `LAYOUTS`; by default drawn from the seed.
        palettes: palettes to draw the style from (dataset splits hold some out).
        num_objects: (min, max) objects to place on counters, shelves and tables.

    Raises:
        ValueError: for an unknown layout or an empty palette list.
    """
    if layout is not None and layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}; expected one of {LAYOUTS}")
    if not palettes:
        raise ValueError("palettes must not be empty")
    rng = np.random.default_rng(seed)
    layout = layout or LAYOUTS[int(rng.integers(len(LAYOUTS)))]
    width = float(rng.uniform(3.6, 4.8))
    depth = float(rng.uniform(4.0, 4.8))
    runs = _runs(rng, layout, width, depth)
    robot = _robot(rng, layout, runs, width, depth)
    furniture = _furniture(rng, layout, runs, width, depth, robot.pos)
    surfaces = _world_surfaces(runs, furniture)
    objects = _objects(rng, surfaces, int(rng.integers(*num_objects)))
    return SceneSpec(
        seed=seed,
        room="kitchen",
        layout=layout,
        size=(width, depth, ROOM_HEIGHT),
        style=_style(rng, palettes),
        lights=_lights(rng, width, depth),
        runs=runs,
        furniture=furniture,
        devices=_devices(rng, runs),
        objects=objects,
        robot=robot,
    )
