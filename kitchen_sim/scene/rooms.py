"""Other indoor rooms for the cross-domain test (the paper's NYU set): office, living room,
bedroom and bathroom. Same fixtures, same 11 categories, same labelling as kitchens.

Each sampler puts its main piece against the back wall, faced by Baxter, other pieces along
the side walls, a door, outlets and a switch, distractors (lamps, plants, frames, books),
and objects on every surface.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from kitchen_sim.scene.furniture import FABRICS
from kitchen_sim.scene.kitchen import sample_modules
from kitchen_sim.scene.sampling import (
    ROOM_HEIGHT,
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
    uniform,
    wall_picture,
    walls,
)
from kitchen_sim.scene.spec import (
    FURNITURE_OPENINGS,
    DeviceSpec,
    FurnitureSpec,
    Palette,
    Randomization,
    RobotPlacement,
    RunSpec,
    SceneSpec,
)
from kitchen_sim.scene.styles import PALETTES

OFFICE_OBJECTS = ("mug", "cup", "bottle", "can", "pen", "remote", "box", "glass")
LIVING_OBJECTS = ("remote", "mug", "cup", "glass", "bottle", "bowl", "box", "can")
BEDROOM_OBJECTS = ("cup", "glass", "bottle", "remote", "mug", "pen")
BATHROOM_OBJECTS = ("cup", "glass", "bottle", "mug", "sponge", "napkins")


class _Room:
    """What a room sampler accumulates before it becomes a `SceneSpec`."""

    def __init__(
        self, rng: np.random.Generator, rand: Randomization, width: float, depth: float
    ) -> None:
        self.rng, self.rand = rng, rand
        self.width, self.depth = width, depth
        self.walls = walls(width, depth)
        self.furniture: list[FurnitureSpec] = []
        self.devices: list[DeviceSpec] = []
        self.runs: list[RunSpec] = []

    def against(
        self,
        wall: str,
        x: float,
        kind: str,
        size: tuple[float, float, float],
        ajar: dict[str, float] | None = None,
        variant: str = "",
    ) -> FurnitureSpec:
        """A piece with its back against `wall`, centred at wall-local x."""
        w = self.walls[wall]
        piece = FurnitureSpec(kind, w.point(x, size[1] / 2), w.yaw, size, ajar or {}, variant)
        self.furniture.append(piece)
        return piece

    def fabric(self) -> str:
        return str(self.rng.choice(list(FABRICS)))

    def door(self, wall: str, x: float) -> None:
        door, switch = room_door(self.rng, self.rand, self.walls[wall], x)
        self.furniture.append(door)
        self.devices.append(switch)

    def outlets(
        self, wall: str, free: Sequence[tuple[float, float]], z: tuple[float, float] = (0.3, 0.45)
    ) -> None:
        self.devices += outlets_and_switches(
            self.rng, self.walls[wall], free, outlet_z=z, p_outlet=0.6, p_switch=0.0
        )

    def corner_plant_or_lamp(self, wall: str, x: float) -> None:
        w = self.walls[wall]
        if self.rng.random() < 0.5:
            size = (uniform(self.rng, (0.3, 0.5)), 0.3, uniform(self.rng, (0.7, 1.3)))
            self.furniture.append(
                FurnitureSpec("plant", w.point(x, 0.3), w.yaw, size, variant=self.fabric())
            )
        else:
            size = (uniform(self.rng, (0.8, 1.2)), 0.3, uniform(self.rng, (1.4, 1.7)))
            self.furniture.append(
                FurnitureSpec("lamp", w.point(x, 0.3), w.yaw, size, variant=self.fabric())
            )

    def finish(
        self,
        seed: int,
        room: str,
        palettes: Sequence[Palette],
        robot: RobotPlacement,
        kinds: Sequence[str],
        pictures: int = 1,
    ) -> SceneSpec:
        rng, rand = self.rng, self.rand
        back = self.walls["back"]
        for _ in range(pictures):
            if rng.random() < 0.7:
                self.devices.append(
                    wall_picture(
                        rng, back, uniform(rng, (0.6, back.length - 0.6)), uniform(rng, (1.5, 1.8))
                    )
                )
        objects = place_objects_and_distractors(rng, rand, self.runs, self.furniture, kinds)
        return SceneSpec(
            seed=seed,
            room=room,
            layout=room,
            size=(self.width, self.depth, ROOM_HEIGHT),
            style=sample_style(rng, palettes, seed, rand),
            lights=sample_lights(rng, rand, self.width, self.depth),
            runs=tuple(self.runs),
            furniture=tuple(self.furniture),
            devices=tuple(self.devices),
            objects=objects,
            robot=robot,
            lighting=sample_lighting(seed, rand),
            sensor=sample_sensor(seed, rand),
            shapes=sample_shapes(seed, rand, (self.width, self.depth, ROOM_HEIGHT), robot.pos),
        )


def sample_office(
    seed: int, *, palettes: Sequence[Palette] = PALETTES, rand: Randomization = Randomization()
) -> SceneSpec:
    rng = np.random.default_rng(seed)
    r = _Room(rng, rand, uniform(rng, (3.4, 4.6)), uniform(rng, (3.6, 4.6)))
    dw, dd = uniform(rng, (1.2, 1.6)), uniform(rng, (0.6, 0.72))
    x = uniform(rng, (0.4 * r.width, 0.6 * r.width))
    r.against("back", x, "desk", (dw, dd, 0.74), openings(rng, rand, FURNITURE_OPENINGS["desk"]))
    chair_at = r.walls["back"].point(x + uniform(rng, (-0.35, 0.35)), dd + 0.35)
    r.furniture.append(
        FurnitureSpec(
            "office_chair",
            chair_at,
            r.walls["back"].yaw + math.pi + uniform(rng, (-0.7, 0.7)),
            (0.5, 0.48, 0.47),
            variant=r.fabric(),
        )
    )
    if rng.random() < 0.6:  # a drawer unit beside the desk
        side = x - dw / 2 - 0.3 if rng.random() < 0.5 else x + dw / 2 + 0.3
        r.against(
            "back",
            side,
            "nightstand",
            (0.45, 0.55, 0.68),
            openings(rng, rand, FURNITURE_OPENINGS["nightstand"]),
        )
    shelf_wall = "left" if rng.random() < 0.5 else "right"
    sw = r.walls[shelf_wall]
    shelf_x = 0.7 if shelf_wall == "left" else sw.length - 0.7
    r.against(
        shelf_wall, shelf_x, "bookshelf", (uniform(rng, (0.8, 1.0)), 0.32, uniform(rng, (1.5, 1.9)))
    )
    door_wall = "right" if shelf_wall == "left" else "left"
    r.door(door_wall, 1.6 if door_wall == "left" else r.walls[door_wall].length - 1.6)
    r.outlets("back", [(0.2, x - dw / 2 - 0.1), (x + dw / 2 + 0.1, r.width - 0.2)])
    r.outlets("back", [(x - dw / 2 + 0.1, x + dw / 2 - 0.1)], z=(0.92, 1.0))
    r.corner_plant_or_lamp("back", 0.35 if rng.random() < 0.5 else r.width - 0.35)
    robot = place_robot(rng, rand, (x - 0.3, x + 0.3), r.depth - dd)
    return r.finish(seed, "office", palettes, robot, OFFICE_OBJECTS)


def sample_living_room(
    seed: int, *, palettes: Sequence[Palette] = PALETTES, rand: Randomization = Randomization()
) -> SceneSpec:
    rng = np.random.default_rng(seed)
    r = _Room(rng, rand, uniform(rng, (3.8, 5.0)), uniform(rng, (4.0, 5.0)))
    sw, sd = uniform(rng, (1.8, 2.4)), 0.85
    x = uniform(rng, (0.4 * r.width, 0.6 * r.width))
    r.against("back", x, "sofa", (sw, sd, 0.42), variant=r.fabric())
    back = r.walls["back"]
    cw, cd = uniform(rng, (0.9, 1.2)), uniform(rng, (0.5, 0.6))
    ct = back.point(x + uniform(rng, (-0.15, 0.15)), sd + 0.4 + cd / 2)
    r.furniture.append(FurnitureSpec("coffee_table", ct, back.yaw, (cw, cd, 0.42)))
    for sx in (-1, 1):
        if rng.random() < 0.6:
            at = back.point(x + sx * (sw / 2 + 0.55), sd + 0.55)
            r.furniture.append(
                FurnitureSpec(
                    "armchair",
                    at,
                    back.yaw - sx * math.pi / 3,
                    (0.85, 0.8, 0.42),
                    variant=r.fabric(),
                )
            )
    side = "left" if rng.random() < 0.5 else "right"
    wall = r.walls[side]
    length = uniform(rng, (1.2, 1.8))
    x0 = 0.9 if side == "left" else wall.length - 0.9 - length
    modules = sample_modules(rng, rand, length, [], wall_units=False)
    r.runs.append(RunSpec(wall.point(x0), wall.yaw, modules, depth=0.45))
    other = "right" if side == "left" else "left"
    r.door(other, 1.4 if other == "left" else r.walls[other].length - 1.4)
    r.outlets("back", [(0.2, x - sw / 2 - 0.1), (x + sw / 2 + 0.1, r.width - 0.2)])
    r.corner_plant_or_lamp("back", 0.35)
    r.corner_plant_or_lamp("back", r.width - 0.35)
    robot = place_robot(rng, rand, (x - 0.3, x + 0.3), ct[1] - cd / 2)
    return r.finish(seed, "living_room", palettes, robot, LIVING_OBJECTS, pictures=2)


def sample_bedroom(
    seed: int, *, palettes: Sequence[Palette] = PALETTES, rand: Randomization = Randomization()
) -> SceneSpec:
    rng = np.random.default_rng(seed)
    r = _Room(rng, rand, uniform(rng, (3.6, 4.8)), uniform(rng, (4.3, 5.0)))
    bw = uniform(rng, (1.4, 1.8)) if rng.random() < 0.7 else uniform(rng, (0.9, 1.0))
    x = uniform(rng, (0.4 * r.width, 0.6 * r.width))
    r.against("back", x, "bed", (bw, 2.0, 0.5), variant=r.fabric())
    for sx in (-1, 1):
        if rng.random() < 0.8:
            r.against(
                "back",
                x + sx * (bw / 2 + 0.3),
                "nightstand",
                (0.45, 0.4, 0.55),
                openings(rng, rand, FURNITURE_OPENINGS["nightstand"]),
            )
    side = "left" if rng.random() < 0.5 else "right"
    wall = r.walls[side]
    ww = uniform(rng, (1.0, 1.6))
    r.against(
        side,
        0.9 + ww / 2 if side == "left" else wall.length - 0.9 - ww / 2,
        "wardrobe",
        (ww, 0.58, 2.0),
        openings(rng, rand, FURNITURE_OPENINGS["wardrobe"]),
    )
    other = "right" if side == "left" else "left"
    r.door(other, 2.6 if other == "left" else r.walls[other].length - 2.6)
    if rng.random() < 0.5:
        at = r.walls[other].point(1.2 if other == "left" else r.walls[other].length - 1.2, 0.4)
        r.furniture.append(FurnitureSpec("chair", at, r.walls[other].yaw, (0.42, 0.42, 0.46)))
    r.outlets("back", [(0.2, x - bw / 2 - 0.55), (x + bw / 2 + 0.55, r.width - 0.2)], z=(0.3, 0.6))
    r.corner_plant_or_lamp("back", 0.35 if rng.random() < 0.5 else r.width - 0.35)
    robot = place_robot(rng, rand, (x - 0.3, x + 0.3), r.depth - 2.0)
    return r.finish(seed, "bedroom", palettes, robot, BEDROOM_OBJECTS)


def sample_bathroom(
    seed: int, *, palettes: Sequence[Palette] = PALETTES, rand: Randomization = Randomization()
) -> SceneSpec:
    rng = np.random.default_rng(seed)
    r = _Room(rng, rand, uniform(rng, (2.6, 3.4)), uniform(rng, (3.0, 3.8)))
    extra = ["cabinet"] if rng.random() < 0.5 else []
    length = uniform(rng, (0.9, 1.0)) + (0.6 if extra else 0.0)
    x0 = uniform(rng, (0.25, r.width - length - 0.25))
    back = r.walls["back"]
    modules = sample_modules(rng, rand, length, ["sink", *extra], wall_units=False)
    r.runs.append(RunSpec(back.point(x0), back.yaw, modules, depth=0.55))
    sink = next(m for m in modules if m.kind == "sink")
    mx = x0 + sink.x + sink.width / 2
    r.devices.append(
        DeviceSpec(
            "mirror",
            (*back.point(mx), 1.55),
            back.yaw,
            0.0,
            (uniform(rng, (0.5, 0.8)), uniform(rng, (0.6, 0.8))),
        )
    )
    r.devices += outlets_and_switches(
        rng, back, [(x0, x0 + length)], outlet_z=(1.05, 1.15), p_outlet=0.7, p_switch=0.0
    )
    side = "left" if rng.random() < 0.5 else "right"
    wall = r.walls[side]
    tx = 0.9 if side == "left" else wall.length - 0.9
    r.furniture.append(
        FurnitureSpec(
            "towel_bar",
            wall.point(tx),
            wall.yaw,
            (uniform(rng, (0.45, 0.65)), 0.08, 1.15),
            variant=r.fabric(),
        )
    )
    other = "right" if side == "left" else "left"
    r.door(other, 1.6 if other == "left" else r.walls[other].length - 1.6)
    if rng.random() < 0.5:
        at = r.walls[side].point(tx + (0.6 if side == "left" else -0.6), 0.3)
        r.furniture.append(FurnitureSpec("stool", at, 0.0, (0.34, 0.34, 0.5)))
    if rng.random() < 0.5:
        r.corner_plant_or_lamp("back", r.width - 0.3 if x0 < r.width / 2 else 0.3)
    robot = place_robot(rng, rand, (mx - 0.2, mx + 0.2), r.depth - 0.55)
    return r.finish(seed, "bathroom", palettes, robot, BATHROOM_OBJECTS, pictures=0)


INDOOR_ROOMS: dict[str, Callable[..., SceneSpec]] = {
    "office": sample_office,
    "living_room": sample_living_room,
    "bedroom": sample_bedroom,
    "bathroom": sample_bathroom,
}
