"""Sampling helpers that every room family shares: walls, styles, lights, the robot's
placement, wall devices, distractors and objects on surfaces.

All randomness comes from the one `numpy.random.Generator` that a room sampler seeds, and
every range comes from a `Randomization`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from kitchen_sim.robot.baxter import HeadCamera
from kitchen_sim.scene.builder import Scene
from kitchen_sim.scene.fixtures import Surface, module_surfaces
from kitchen_sim.scene.furniture import furniture_surfaces
from kitchen_sim.scene.objects import CATALOGUE
from kitchen_sim.scene.spec import (
    FURNITURE_OPENINGS,
    SHAPES,
    DeviceSpec,
    FurnitureSpec,
    Hardware,
    Lighting,
    LightSpec,
    ObjectSpec,
    Palette,
    Randomization,
    RobotPlacement,
    RunSpec,
    SensorSpec,
    ShapeSpec,
    Style,
    View,
)
from kitchen_sim.scene.styles import ROLES, finishes, role_textures, textures

ROOM_HEIGHT = 2.6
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


@dataclass(frozen=True)
class Wall:
    """A wall's local frame: x along the wall from `origin`, y into the room, z up."""

    origin: tuple[float, float]
    yaw: float
    length: float

    def point(self, x: float, y: float = 0.0) -> tuple[float, float]:
        return to_world(self.origin, self.yaw, x, y)


def to_world(origin: Sequence[float], yaw: float, x: float, y: float) -> tuple[float, float]:
    """A point (x, y) of a frame at `origin` turned by `yaw` -> world (x, y)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (float(origin[0] + c * x - s * y), float(origin[1] + s * x + c * y))


def walls(width: float, depth: float) -> dict[str, Wall]:
    """The four walls of a width x depth room; "back" faces a robot that looks along +y."""
    return {
        "back": Wall((width, depth), math.pi, width),
        "left": Wall((0.0, depth), -math.pi / 2, depth),
        "right": Wall((width, 0.0), math.pi / 2, depth),
        "front": Wall((0.0, 0.0), 0.0, width),
    }


def uniform(rng: np.random.Generator, bounds: Sequence[float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def openings(
    rng: np.random.Generator, rand: Randomization, names: Sequence[str]
) -> dict[str, float]:
    """Opening fractions of the named doors or drawers, drawn in order: most closed, some
    ajar."""
    return {
        name: uniform(rng, rand.opening) if rng.random() < rand.open_probability else 0.0
        for name in names
    }


def sample_style(
    rng: np.random.Generator, palettes: Sequence[Palette], seed: int, rand: Randomization
) -> Style:
    """Palette and part styles from `rng`; library textures (`rand.texture_probability`)
    from a stream of `seed`'s own, so that they change nothing else in the scene."""
    return Style(
        palette=palettes[int(rng.integers(len(palettes)))],
        handle="knob" if rng.random() < 0.5 else "bar",
        faucet="lever" if rng.random() < 0.6 else "two_handle",
        floor_texture=str(rng.choice(["checker", "speckle", "flat"])),
        counter_speckle=float(rng.choice([0.0, 0.1, 0.25])),
        textures=sample_textures(np.random.default_rng([seed, TEXTURE_STREAM]), rand),
        hardware=sample_hardware(np.random.default_rng([seed, HARDWARE_STREAM]), rand),
    )


TEXTURE_STREAM = 7  # sample_textures' generator: default_rng([scene seed, TEXTURE_STREAM])
SENSOR_STREAM = 11  # sample_sensor's generator: default_rng([scene seed, SENSOR_STREAM])
LIGHTING_STREAM = 13  # sample_lighting's generator
PHOTO_STREAM = 17  # photo_view's generator
SHAPE_STREAM = 19  # sample_shapes' generator
OVERRIDE_STREAM = 23  # takes_overrides' generator
HARDWARE_STREAM = 29  # sample_hardware's generator
VIEW_STREAM = 31  # draw_view's generator: default_rng([scene seed, VIEW_STREAM, view])
VIEW_LATERAL = 0.15  # a view's base moves up to this far sideways, metres


def sample_hardware(rng: np.random.Generator, rand: Randomization) -> Hardware:
    """With probability `rand.hardware_probability`, handle shapes of the spread that
    kitchens have: 8-34 cm bar pulls 0.6-2.4 cm thick, a third of them square, 2.5-4.5 cm
    off the front, backplates and rosettes on a third of the scenes, 2.4-4.4 cm knobs,
    fridge bars up to twice their usual length, bars across the cabinet doors in a third of
    the scenes, a metal, black or white finish (`styles.finishes()`) in 70%, bow pulls in
    40% and mushroom knobs in 60%; else `Hardware()`."""
    if rand.hardware_probability <= 0 or rng.random() >= rand.hardware_probability:
        return Hardware()
    names = list(finishes())
    return Hardware(
        pull_length=uniform(rng, (0.08, 0.34)),
        pull_radius=uniform(rng, (0.003, 0.012)),
        square=bool(rng.random() < 1 / 3),
        standoff=uniform(rng, (0.025, 0.045)),
        backplate=bool(rng.random() < 1 / 3),
        knob_radius=uniform(rng, (0.012, 0.022)),
        fridge_pull=uniform(rng, (1.0, 2.0)),
        door_axis="x" if rng.random() < 0.35 else "z",
        finish=names[int(rng.integers(len(names)))] if rng.random() < 0.7 else None,
        bow=bool(rng.random() < 0.4),
        mushroom=bool(rng.random() < 0.6),
    )


def _chance(seed: int, stream: int, probability: float) -> bool:
    """A draw with `probability` from scene `seed`'s own `stream`: it changes nothing else."""
    return probability > 0 and np.random.default_rng([seed, stream]).random() < probability


def photo_view(seed: int, probability: float) -> bool:
    """Whether scene `seed` is seen as a photo (`PHOTO_VIEW`), from the seed's own stream."""
    return _chance(seed, PHOTO_STREAM, probability)


def takes_overrides(seed: int, share: float) -> bool:
    """Whether scene `seed`, in a dataset of which a `share` of the images take the
    randomisation's overrides, is one of them (from the seed's own stream)."""
    return share >= 1 or _chance(seed, OVERRIDE_STREAM, share)


def sample_textures(rng: np.random.Generator, rand: Randomization) -> tuple[tuple[str, str], ...]:
    """Each surface role, with probability `rand.texture_probability`, gets a texture drawn
    from the library's textures for it."""
    if rand.texture_probability <= 0:
        return ()
    drawn = []
    for role in ROLES:
        if rng.random() < rand.texture_probability:
            names = role_textures()[role]
            drawn.append((role, names[int(rng.integers(len(names)))]))
    return tuple(drawn)


def sample_lights(
    rng: np.random.Generator, rand: Randomization, width: float, depth: float
) -> tuple[LightSpec, ...]:
    n = int(rng.integers(rand.lights[0], rand.lights[1] + 1))
    tint = [float(t) for t in rng.uniform(0.85, 1.0, size=3)]
    lights = []
    for i in range(n):
        pos = (
            uniform(rng, (0.25 * width, 0.75 * width)),
            uniform(rng, (0.3 * depth, 0.8 * depth)),
            ROOM_HEIGHT - 0.05,
        )
        level = uniform(rng, rand.light_level) / math.sqrt(n)
        diffuse = (level * tint[0], level * tint[1], level * tint[2])
        lights.append(LightSpec(pos, (0.0, 0.15, -1.0), diffuse, castshadow=i == 0))
    return tuple(lights)


def sample_camera(rng: np.random.Generator, rand: Randomization) -> HeadCamera:
    return HeadCamera(
        pitch_deg=uniform(rng, rand.camera_pitch_deg), fovy_deg=uniform(rng, rand.camera_fovy_deg)
    )


def place_robot(
    rng: np.random.Generator,
    rand: Randomization,
    x_range: tuple[float, float],
    front_y: float,
    pan: float | None = None,
) -> RobotPlacement:
    """Baxter facing +y, `base_distance` in front of the line y = `front_y`."""
    camera = sample_camera(rng, rand)
    x = uniform(rng, x_range)
    y = max(front_y - uniform(rng, rand.base_distance), 0.0)  # never behind the back wall
    yaw = math.pi / 2 + uniform(rng, rand.base_heading)
    return RobotPlacement((x, y), yaw, uniform(rng, rand.head_pan) if pan is None else pan, camera)


def draw_view(scene: Scene, rand: Randomization, index: int) -> View:
    """View `index` of a built `scene`, drawn from its seed's own stream: view 0 is the
    scene as sampled; the others move Baxter's base about the scene's placement (across
    the width of `rand.base_distance` nearer or further, up to `VIEW_LATERAL` sideways,
    never behind the back wall or into a side wall), draw its heading from
    `rand.base_heading` and turn its head across the width of `rand.head_pan` about the
    scene's pan, and open each door and drawer as `rand.open_probability` and
    `rand.opening` say (knobs, levers and switches keep their states)."""
    spec, doors = scene.spec, scene.doors
    robot = spec.robot
    if index == 0:
        return View(0, robot.pos, robot.yaw, robot.head_pan, dict(scene.joint_states))
    rng = np.random.default_rng([spec.seed, VIEW_STREAM, index])
    near = (rand.base_distance[1] - rand.base_distance[0]) / 2
    pan = (rand.head_pan[1] - rand.head_pan[0]) / 2
    x = float(
        np.clip(robot.pos[0] + uniform(rng, (-VIEW_LATERAL, VIEW_LATERAL)), 0.4, spec.size[0] - 0.4)
    )
    y = max(robot.pos[1] + uniform(rng, (-near, near)), 0.0)
    yaw = math.pi / 2 + uniform(rng, rand.base_heading)
    head_pan = robot.head_pan + uniform(rng, (-pan, pan))
    states = {k: v for k, v in scene.joint_states.items() if k not in doors}
    for name, fraction in openings(rng, rand, list(doors)).items():
        if fraction > 0:
            states[name] = fraction * doors[name]
    return View(index, (x, y), yaw, head_pan, states)


def outlets_and_switches(
    rng: np.random.Generator,
    wall: Wall,
    free: Sequence[tuple[float, float]],
    *,
    outlet_z: tuple[float, float],
    p_outlet: float = 0.45,
    p_switch: float = 0.8,
) -> list[DeviceSpec]:
    """Outlets in free stretches (x0, x1) of a wall, and a light switch at one end."""
    devices = []
    for x0, x1 in free:
        if x1 - x0 > 0.3 and rng.random() < p_outlet:
            x = uniform(rng, (x0 + 0.12, x1 - 0.12))
            devices.append(DeviceSpec("outlet", (*wall.point(x), uniform(rng, outlet_z)), wall.yaw))
    if free and rng.random() < p_switch:
        x = free[0][0] + 0.1 if rng.random() < 0.5 else free[-1][1] - 0.1
        state = 0.3 if rng.random() < 0.5 else 0.0
        devices.append(DeviceSpec("switch", (*wall.point(x), 1.25), wall.yaw, state))
    return devices


def room_door(
    rng: np.random.Generator, rand: Randomization, wall: Wall, x: float
) -> tuple[FurnitureSpec, DeviceSpec]:
    """A door to the next room centred at wall-local x, with a knob or a lever, and the light
    switch beside it."""
    variant = "knob" if rng.random() < 0.5 else "lever"
    door = FurnitureSpec(
        "door",
        wall.point(x),
        wall.yaw,
        (0.85, 0.05, 2.0),
        openings(rng, rand, FURNITURE_OPENINGS["door"]),
        variant,
    )
    on = 0.3 if rng.random() < 0.5 else 0.0
    return door, DeviceSpec("switch", (*wall.point(x + 0.65), 1.2), wall.yaw, on)


def wall_picture(rng: np.random.Generator, wall: Wall, x: float, z: float) -> DeviceSpec:
    """A framed picture (a distractor) centred at wall-local x, height z."""
    w, h = uniform(rng, (0.3, 0.7)), uniform(rng, (0.25, 0.5))
    colour = OBJECT_COLOURS[int(rng.integers(len(OBJECT_COLOURS)))]
    return DeviceSpec("frame", (*wall.point(x), z), wall.yaw, 0.0, (w, h), colour)


# -- surfaces and objects ---------------------------------------------------------------
Placement = tuple[tuple[float, float], float, Surface]  # frame origin, frame yaw, surface


def surfaces_of(runs: Sequence[RunSpec], furniture: Sequence[FurnitureSpec]) -> list[Placement]:
    """Every surface objects may stand on, each with the frame it is expressed in."""
    out: list[Placement] = [
        (run.origin, run.yaw, s)
        for run in runs
        for m in run.modules
        for s in module_surfaces(m, run)
        if not (run.island and s.kind == "shelf")
    ]
    out += [(f.pos, f.yaw, s) for f in furniture for s in furniture_surfaces(f)]
    return out


def place_objects_and_distractors(
    rng: np.random.Generator,
    rand: Randomization,
    runs: Sequence[RunSpec],
    furniture: Sequence[FurnitureSpec],
    kinds: Sequence[str],
) -> tuple[ObjectSpec, ...]:
    """Objects of `kinds` on every surface, then distractors (books, vases) between them."""
    from kitchen_sim.scene.objects import DISTRACTORS

    surfaces = surfaces_of(runs, furniture)
    objects = place_objects(rng, rand, surfaces, kinds)
    n = int(rng.integers(rand.distractors[0], rand.distractors[1] + 1))
    return objects + place_objects(rng, rand, surfaces, DISTRACTORS, n, avoid=objects)


def place_objects(
    rng: np.random.Generator,
    rand: Randomization,
    surfaces: Sequence[Placement],
    kinds: Sequence[str],
    count: int | None = None,
    avoid: Sequence[ObjectSpec] = (),
) -> tuple[ObjectSpec, ...]:
    """Rest objects of the given catalogue `kinds` on surfaces, overlapping neither each
    other nor the objects in `avoid`.

    The count, unless given, is the surface area times a `clutter` density, capped by
    `max_objects`.
    """
    if not surfaces:
        return ()
    areas = np.array(
        [4 * s.half[0] * s.half[1] * (0.6 if s.kind == "shelf" else 1.0) for _, _, s in surfaces]
    )
    if count is None:
        count = min(rand.max_objects, round(uniform(rng, rand.clutter) * areas.sum()))
    # footprints as (x, y, z, radius) in the world
    taken = [
        (*o.pos, (CATALOGUE[o.kind].radius + CATALOGUE[o.kind].half_length) * o.scale)
        for o in avoid
    ]
    objects: list[ObjectSpec] = []
    for _ in range(count * 6):
        if len(objects) >= count:
            break
        i = int(rng.choice(len(surfaces), p=areas / areas.sum()))
        origin, yaw, surface = surfaces[i]
        fits = [k for k in kinds if surface.kind in CATALOGUE[k].surfaces]
        if surface.kind == "shelf":
            fits = [k for k in fits if CATALOGUE[k].height * CATALOGUE[k].scale[1] < 0.26]
        if not fits:
            continue
        kind = fits[int(rng.integers(len(fits)))]
        entry = CATALOGUE[kind]
        scale = uniform(rng, entry.scale)
        r, hl = entry.radius * scale, entry.half_length * scale
        # elongated objects lie along the surface's longer side, give or take 0.3 rad
        turn = 0.0 if surface.half[0] >= surface.half[1] else math.pi / 2
        local_yaw = turn + uniform(rng, (-0.3, 0.3)) if hl else uniform(rng, (-math.pi, math.pi))
        hx = surface.half[0] - r - hl * abs(math.cos(local_yaw))
        hy = surface.half[1] - r - hl * abs(math.sin(local_yaw))
        if hx <= 0 or hy <= 0:
            continue
        lx = surface.centre[0] + uniform(rng, (-hx, hx))
        ly = surface.centre[1] + uniform(rng, (-hy, hy))
        x, y = to_world(origin, yaw, lx, ly)
        reach = r + hl  # overlap test with circles: conservative for elongated objects
        if any(
            abs(surface.z - tz) < 0.05 and math.hypot(x - tx, y - ty) < reach + tr + 0.01
            for tx, ty, tz, tr in taken
        ):
            continue
        taken.append((x, y, surface.z, reach))
        colour = OBJECT_COLOURS[int(rng.integers(len(OBJECT_COLOURS)))]
        objects.append(
            ObjectSpec(
                kind,
                (round(x, 4), round(y, 4), surface.z),
                yaw + local_yaw,
                round(scale, 4),
                colour,
            )
        )
    return tuple(objects)


def sample_sensor(seed: int, rand: Randomization) -> SensorSpec:
    """Camera settings drawn uniformly from `rand`'s ranges, from `seed`'s own stream (the
    room does not change with them)."""
    rng = np.random.default_rng([seed, SENSOR_STREAM])

    spread = _draw(rng, rand.white_balance)
    gains = 1.0 + spread * rng.uniform(-1.0, 1.0, 3)
    return SensorSpec(
        exposure_stops=_draw(rng, rand.exposure_stops),
        white_balance=tuple(float(g) for g in gains / gains.mean()),  # type: ignore[arg-type]
        noise_std=_draw(rng, rand.sensor_noise),
        blur_sigma=_draw(rng, rand.blur_sigma),
        jpeg_quality=round(_draw(rng, rand.jpeg_quality)),
    )


def sample_lighting(seed: int, rand: Randomization) -> Lighting:
    """Ambient light, highlights and colour temperature drawn uniformly from `rand`'s
    ranges, from `seed`'s own stream (the room does not change with them)."""
    rng = np.random.default_rng([seed, LIGHTING_STREAM])
    return Lighting(
        _draw(rng, rand.ambient), _draw(rng, rand.specular), _draw(rng, rand.light_temperature_k)
    )


def sample_shapes(
    seed: int, rand: Randomization, size: tuple[float, float, float], robot: tuple[float, float]
) -> tuple[ShapeSpec, ...]:
    """`rand.shapes` distractor shapes anywhere in a room of `size`, none within 0.9 m of
    the robot's base at `robot` (so that none fills the camera's view), from `seed`'s own
    stream; half of them with a library texture, the others a random colour."""
    rng = np.random.default_rng([seed, SHAPE_STREAM])
    n = int(rng.integers(rand.shapes[0], rand.shapes[1] + 1))
    names = sorted(textures())
    shapes: list[ShapeSpec] = []
    while len(shapes) < n:
        pos = rng.uniform((0.15, 0.15, 0.05), (size[0] - 0.15, size[1] - 0.15, size[2] - 0.2))
        if math.dist(pos[:2], robot) < 0.9:
            continue
        quat = rng.normal(size=4)
        texture = names[int(rng.integers(len(names)))] if rng.random() < 0.5 else ""
        shapes.append(
            ShapeSpec(
                SHAPES[int(rng.integers(len(SHAPES)))],
                tuple(round(float(v), 4) for v in pos),  # type: ignore[arg-type]
                tuple(float(v) for v in quat / np.linalg.norm(quat)),  # type: ignore[arg-type]
                tuple(round(float(v), 4) for v in rng.uniform(0.03, 0.2, 3)),  # type: ignore[arg-type]
                (*(float(c) for c in rng.uniform(0.0, 1.0, 3)), 1.0),  # type: ignore[arg-type]
                texture,
            )
        )
    return tuple(shapes)


def _draw(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    """Uniform in [lo, hi]; a degenerate range draws nothing (a default that stays put)."""
    return uniform(rng, lo_hi) if lo_hi[1] > lo_hi[0] else float(lo_hi[0])
