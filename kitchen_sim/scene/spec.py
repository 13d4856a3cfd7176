"""Scene specifications: frozen, seeded descriptions of a room that `build` turns into MuJoCo.

A spec holds every random choice (layout, modules, style, lights, objects, robot placement),
so a scene is re-created exactly from its spec, and the spec is what the dataset manifest
records. Units: metres, radians, RGBA in 0..1. World frame: z up, the room's floor spans
x in [0, width] and y in [0, depth]; the back wall is at y = depth.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

from kitchen_sim.robot.baxter import HeadCamera

RGBA = tuple[float, float, float, float]
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Palette:
    """A named colour scheme; palettes are the unit that dataset splits hold out."""

    COLOURS: ClassVar[tuple[str, ...]] = (
        "cabinet",
        "counter",
        "wall",
        "floor",
        "floor_alt",
        "metal",
        "handle",
        "appliance",
        "wood",
    )

    name: str
    cabinet: RGBA
    counter: RGBA
    wall: RGBA
    floor: RGBA
    floor_alt: RGBA
    metal: RGBA
    handle: RGBA
    appliance: RGBA
    wood: RGBA


@dataclass(frozen=True)
class Hardware:
    """The shapes of a scene's handles (`Randomization.hardware_probability` draws them from
    `sampling.sample_hardware`; the defaults are every other scene's).

    Attributes:
        pull_length: cabinet and drawer bar pulls' length, metres (shortened to fit a front).
        pull_radius: a bar's radius (half its side where square).
        square: bars of square section instead of round.
        standoff: a bar's distance from the front it is fixed to.
        backplate: a plate behind every knob (a rosette) and bar, part of its handle's area.
        knob_radius: cabinet and door knobs' radius.
        fridge_pull: fridge and freezer bars' length, a factor of their usual 0.45 and 0.3 m.
        door_axis: cabinet doors' bars upright ("z") or across ("x"; drawers' are always
            across).
        finish: a handle finish of `styles.finishes()` for every knob and bar instead of the
            palette's handle colour (or texture), or None.
        bow: cabinet and drawer bars are bow pulls, arcs whose ends meet the front.
        mushroom: knobs are mushroom knobs (`meshes.MUSHROOM_KNOB`, 1.6 radii deep) instead
            of balls on 2.4 cm stems.
    """

    pull_length: float = 0.14
    pull_radius: float = 0.008
    square: bool = False
    standoff: float = 0.04
    backplate: bool = False
    knob_radius: float = 0.017
    fridge_pull: float = 1.0
    door_axis: str = "z"
    finish: str | None = None
    bow: bool = False
    mushroom: bool = False


@dataclass(frozen=True)
class Style:
    """Materials and part styles of one scene.

    Attributes:
        handle: "knob" (round knobs, spherical grasp) or "bar" (bar handles, wrap grasp)
            on cabinet doors and drawers.
        faucet: "lever" (single lever mixer) or "two_handle".
        floor_texture: "checker", "speckle" or "flat".
        counter_speckle: fraction of speckled texels on counters (granite look).
        textures: (surface role, library texture) pairs: the roles (`styles.ROLES`) drawn
            with a texture of the library instead of their palette colour.
        hardware: the handles' shapes.
    """

    palette: Palette
    handle: str
    faucet: str
    floor_texture: str
    counter_speckle: float
    textures: tuple[tuple[str, str], ...] = ()
    hardware: Hardware = field(default_factory=Hardware)

    def texture(self, role: str) -> str | None:
        """The library texture of a surface role, or None (its palette colour)."""
        return dict(self.textures).get(role)


@dataclass(frozen=True)
class LightSpec:
    pos: Vec3
    dir: Vec3
    diffuse: Vec3
    castshadow: bool


# -- doors and drawers by name -------------------------------------------------------------
DRAWER_OPENINGS = ("drawer_top", "drawer_middle", "drawer_bottom")


def door_openings(doors: int, prefix: str = "") -> tuple[str, ...]:
    """Names of a unit's doors: one `door`, or `door_left` and `door_right`."""
    return (f"{prefix}door",) if doors == 1 else (f"{prefix}door_left", f"{prefix}door_right")


def module_openings(kind: str, doors: int, wall: str) -> tuple[str, ...]:
    """Names of a counter module's doors and drawers, base unit first, then its wall unit's
    (`wall_door`...). The sampler draws them in this order."""
    base = {
        "cabinet": door_openings(doors),
        "sink": door_openings(doors),
        "drawers": DRAWER_OPENINGS,
        "range": ("oven_door",),
        "dishwasher": ("door",),
        "fridge": ("fridge_door", "freezer_door"),
    }
    if kind not in base:
        raise ValueError(f"unknown module kind {kind!r}; expected one of: {', '.join(base)}")
    return base[kind] + (door_openings(doors, "wall_") if wall == "cabinet" else ())


FURNITURE_OPENINGS: dict[str, tuple[str, ...]] = {
    "desk": DRAWER_OPENINGS,
    "nightstand": ("drawer_top", "drawer_bottom"),
    "wardrobe": door_openings(2),
    "door": ("leaf",),
}


def _named(openings: Any, names: tuple[str, ...], kind: str) -> dict[str, float]:
    """Openings by name, checked against `names`; a sequence (specs written before openings
    had names) is read in build order."""
    if not isinstance(openings, dict):
        openings = dict(zip(names, openings, strict=False))
    unknown = sorted(set(openings) - set(names))
    if unknown:
        raise ValueError(
            f"{kind} has no door or drawer named {unknown}; its names: {', '.join(names)}"
        )
    return {k: float(v) for k, v in openings.items()}


@dataclass(frozen=True)
class ModuleSpec:
    """One unit of a counter run.

    Attributes:
        kind: "cabinet", "drawers", "sink", "range", "dishwasher" or "fridge".
        x: start along the run, metres from the run's origin.
        width: metres along the run.
        doors: 1 or 2 doors (cabinet, sink, wall cabinet).
        wall: what hangs above: "cabinet", "hood", "none".
        openings: how far each door and drawer is open, by its name in
            `module_openings(kind, doors, wall)`, as a fraction of its range: 0 closed (also
            for names left out), 1 fully open.
        knobs: angle of each stove knob, radians (range only).
    """

    kind: str
    x: float
    width: float
    doors: int = 1
    wall: str = "none"
    openings: dict[str, float] = field(default_factory=dict)
    knobs: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        names = module_openings(self.kind, self.doors, self.wall)
        object.__setattr__(self, "openings", _named(self.openings, names, self.kind))

    def opening(self, name: str) -> float:
        return self.openings.get(name, 0.0)


@dataclass(frozen=True)
class RunSpec:
    """A straight row of modules. Local frame: x along the run, y out of the wall into the
    room, z up; the run's back is at local y = 0.

    Attributes:
        origin: world (x, y) of the run's local origin.
        yaw: world heading of the run's local x axis.
        island: freestanding (no wall, no wall units, counter overhang on the far side).
    """

    origin: Vec2
    yaw: float
    modules: tuple[ModuleSpec, ...]
    island: bool = False
    depth: float = 0.6


@dataclass(frozen=True)
class FurnitureSpec:
    """A piece of furniture standing on the floor at world `pos`, turned by `yaw` (its local
    +y, its front, faces the room). See `kitchen_sim.scene.fixtures.FURNITURE` for kinds.

    Attributes:
        size: width, depth and height (of the top, seat or carcass), metres.
        openings: how far each door or drawer is open, 0..1, by its name in
            `FURNITURE_OPENINGS[kind]` (pieces without any have none).
        variant: a kind-specific style choice, e.g. a door's "knob" or "lever".
    """

    kind: str
    pos: Vec2
    yaw: float
    size: Vec3
    openings: dict[str, float] = field(default_factory=dict)
    variant: str = ""

    def __post_init__(self) -> None:
        names = FURNITURE_OPENINGS.get(self.kind, ())
        object.__setattr__(self, "openings", _named(self.openings, names, self.kind))

    def opening(self, name: str) -> float:
        return self.openings.get(name, 0.0)


@dataclass(frozen=True)
class DeviceSpec:
    """Something flat on a wall, centre `pos` on the wall surface, facing heading `yaw`:
    an "outlet" or "switch" (functional), or a "frame" or "mirror" (distractors)."""

    kind: str
    pos: Vec3
    yaw: float
    state: float = 0.0  # switch rocker angle, radians
    size: Vec2 = (0.0, 0.0)  # width and height of frames and mirrors, metres
    rgba: RGBA = (0.0, 0.0, 0.0, 0.0)  # picture colour of frames


@dataclass(frozen=True)
class ObjectSpec:
    """A movable object from `kitchen_sim.scene.objects.CATALOGUE` resting at `pos`
    (x, y, surface height), turned by `yaw`, scaled uniformly by `scale`."""

    kind: str
    pos: Vec3
    yaw: float
    scale: float
    rgba: RGBA


@dataclass(frozen=True)
class ShapeSpec:
    """A distractor shape, drawn but without physics: a primitive `kind` (one of `SHAPES`)
    with MuJoCo's `size` parameters at `pos`, turned by the quaternion `quat` (w, x, y, z),
    showing the library `texture`, or colour `rgba` where `texture` is empty."""

    kind: str
    pos: Vec3
    quat: tuple[float, float, float, float]
    size: Vec3
    rgba: RGBA
    texture: str = ""


SHAPES = ("box", "sphere", "cylinder", "capsule", "ellipsoid")


@dataclass(frozen=True)
class Lighting:
    """The room's light beyond its lamps' positions and levels.

    Attributes:
        ambient: ambient light, as a grey level in [0, 1].
        specular: the lamps' specular intensity (highlights on glossy surfaces).
        temperature_k: the lamps' colour temperature, kelvin; 0 keeps their drawn tint.
    """

    ambient: float = 0.35
    specular: float = 0.15
    temperature_k: float = 0.0


@dataclass(frozen=True)
class SensorSpec:
    """One image's camera settings after the optics (`kitchen_sim.sensor` applies them).

    Attributes:
        exposure_stops: brightness change in stops (x 2**stops before clipping).
        white_balance: gains of the red, green and blue channels.
        noise_std: standard deviation of Gaussian sensor noise, 8-bit levels.
        blur_sigma: Gaussian blur, pixels (0: none).
        jpeg_quality: JPEG compression quality, 1..100 (100: none).
    """

    exposure_stops: float = 0.0
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    noise_std: float = 0.0
    blur_sigma: float = 0.0
    jpeg_quality: int = 100

    @property
    def identity(self) -> bool:
        return self == SensorSpec()


@dataclass(frozen=True)
class Randomization:
    """The named knobs of the domain randomisation: ranges that samplers draw from. Every
    drawn value lands in the `SceneSpec`; the ranges are recorded with each dataset.

    Attributes:
        camera_pitch_deg: head camera's downward pitch, degrees.
        camera_fovy_deg: head camera's vertical field of view, degrees.
        head_pan: head_pan joint angle, radians.
        base_distance: Baxter's base to the front of what it faces, metres.
        base_heading: jitter of the base's heading, radians.
        clutter: objects per square metre of free surface.
        max_objects: cap on movable objects per scene.
        open_probability: chance that a door or drawer is ajar.
        opening: how far an ajar door or drawer is open, fraction of its range.
        lights: number of ceiling lights.
        light_level: diffuse intensity of the lights (divided by sqrt(count)).
        distractors: number of non-functional distractors (plants, frames, books, lamps).
        texture_probability: chance that each surface role (`styles.ROLES`: cabinets,
            counters, walls, floor, metal, handles, appliances, wood, fabric) is drawn with a
            texture of the library instead of its palette colour.
        exposure_stops: camera exposure change, stops.
        white_balance: largest deviation of a channel's gain from 1 (gains keep mean 1).
        sensor_noise: standard deviation of the sensor's Gaussian noise, 8-bit levels.
        blur_sigma: Gaussian blur of the image, pixels.
        jpeg_quality: JPEG compression quality (100: none).
        ambient: the room's ambient light level.
        specular: the lamps' specular intensity.
        light_temperature_k: the lamps' colour temperature, kelvin ((0, 0): their tint).
        photo_view_probability: chance that an image other than a close view is seen as a
            person photographs doors, cabinets and fridges (`PHOTO_VIEW`'s camera ranges).
        shapes: number of distractor shapes (`ShapeSpec`: boxes, spheres, cylinders...,
            with random library textures or colours) floating about the room.
        room_door_probability: chance that a kitchen has a door to the next room (a knob
            or a lever) on a wall its fixtures leave free.
        hardware_probability: chance that a scene's handles take shapes drawn from
            `sampling.sample_hardware` (long and short, thin and thick, round and square
            bars, bow pulls, backplates and rosettes, ball and mushroom knobs of other
            sizes, longer fridge bars, bars across doors, metal, black and white finishes)
            instead of `Hardware()`.

    Textures, camera settings, the last three lighting knobs, shapes, kitchen doors and
    handle shapes are drawn from random streams of their own: the same seed gives the same
    room (but for the door), and the same labels but where a shape hides a part, whatever
    they are. Whether an image is a photo view is drawn from a stream of its own too; a
    photo view keeps the room's size and fixtures, and redraws the robot's placement and
    what is placed after it.
    """

    camera_pitch_deg: tuple[float, float] = (17.0, 24.0)
    camera_fovy_deg: tuple[float, float] = (54.0, 62.0)
    head_pan: tuple[float, float] = (-0.25, 0.25)
    base_distance: tuple[float, float] = (1.35, 1.75)
    base_heading: tuple[float, float] = (-0.12, 0.12)
    clutter: tuple[float, float] = (2.5, 5.0)
    max_objects: int = 22
    open_probability: float = 0.22
    opening: tuple[float, float] = (0.3, 1.0)
    lights: tuple[int, int] = (1, 3)
    light_level: tuple[float, float] = (0.45, 0.85)
    distractors: tuple[int, int] = (2, 6)
    texture_probability: float = 0.0
    exposure_stops: tuple[float, float] = (0.0, 0.0)
    white_balance: tuple[float, float] = (0.0, 0.0)
    sensor_noise: tuple[float, float] = (0.0, 0.0)
    blur_sigma: tuple[float, float] = (0.0, 0.0)
    jpeg_quality: tuple[float, float] = (100.0, 100.0)
    ambient: tuple[float, float] = (0.35, 0.35)
    specular: tuple[float, float] = (0.15, 0.15)
    light_temperature_k: tuple[float, float] = (0.0, 0.0)
    photo_view_probability: float = 0.0
    shapes: tuple[int, int] = (0, 0)
    room_door_probability: float = 0.0
    hardware_probability: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# Baxter at the counter, about to act: close to the fronts, head tilted down. These are the
# views of `KitchenReach-v1`; the kitchen splits mix them in, so the detector is trained on
# the views it is used on.
CLOSE_VIEW = Randomization(
    camera_pitch_deg=(40.0, 46.0), base_distance=(0.55, 0.68), head_pan=(-0.15, 0.15)
)

# A person's photo of doors, cabinets and fridges (the views of real photos such as Open
# Images'): the camera about level, standing further back, turned further, wider or
# narrower lenses. These camera knobs replace an image's own where
# `photo_view_probability` draws a photo view.
PHOTO_VIEW: dict[str, tuple[float, float]] = {
    "camera_pitch_deg": (-4.0, 12.0),
    "camera_fovy_deg": (45.0, 72.0),
    "head_pan": (-0.9, 0.9),
    "base_distance": (1.3, 3.2),
    "base_heading": (-0.3, 0.3),
}


@dataclass(frozen=True)
class RobotPlacement:
    """Baxter's base on the floor (its mobile base is imagined) and its head."""

    pos: Vec2
    yaw: float
    head_pan: float = 0.0
    camera: HeadCamera = field(default_factory=HeadCamera)


@dataclass(frozen=True)
class View:
    """One of the views of a built scene (`kitchen-sim generate --views-per-scene`): where
    Baxter's base stands and how its head turns, and every articulated joint's state (its
    doors and drawers drawn again). The head camera's pitch and lens are the scene's."""

    index: int  # 0 is the scene as sampled
    pos: Vec2
    yaw: float
    head_pan: float
    joint_states: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> View:
        return cls(d["index"], tuple(d["pos"]), d["yaw"], d["head_pan"], dict(d["joint_states"]))


@dataclass(frozen=True)
class SceneSpec:
    """Everything needed to build one scene, exactly."""

    seed: int
    room: str
    layout: str
    size: Vec3  # width (x), depth (y), height (z) of the room
    style: Style
    lights: tuple[LightSpec, ...]
    runs: tuple[RunSpec, ...]
    furniture: tuple[FurnitureSpec, ...]
    devices: tuple[DeviceSpec, ...]
    objects: tuple[ObjectSpec, ...]
    robot: RobotPlacement
    lighting: Lighting = field(default_factory=Lighting)
    sensor: SensorSpec = field(default_factory=SensorSpec)  # after the optics
    shapes: tuple[ShapeSpec, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (tuples become lists); `from_dict` inverts it."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SceneSpec:
        def tup(x: Any) -> Any:
            return tuple(tup(v) for v in x) if isinstance(x, list) else x

        style = d["style"]
        robot = d["robot"]
        return cls(
            seed=d["seed"],
            room=d["room"],
            layout=d["layout"],
            size=tup(d["size"]),
            style=Style(
                **{
                    **{k: tup(v) for k, v in style.items()},
                    "palette": Palette(**{k: tup(v) for k, v in style["palette"].items()}),
                    "hardware": Hardware(**style.get("hardware", {})),
                }
            ),
            lights=tuple(LightSpec(**{k: tup(v) for k, v in x.items()}) for x in d["lights"]),
            runs=tuple(
                RunSpec(
                    origin=tup(r["origin"]),
                    yaw=r["yaw"],
                    island=r["island"],
                    depth=r["depth"],
                    modules=tuple(
                        ModuleSpec(**{k: tup(v) for k, v in m.items()}) for m in r["modules"]
                    ),
                )
                for r in d["runs"]
            ),
            furniture=tuple(
                FurnitureSpec(**{k: tup(v) for k, v in x.items()}) for x in d["furniture"]
            ),
            devices=tuple(DeviceSpec(**{k: tup(v) for k, v in x.items()}) for x in d["devices"]),
            objects=tuple(ObjectSpec(**{k: tup(v) for k, v in x.items()}) for x in d["objects"]),
            robot=RobotPlacement(
                pos=tup(robot["pos"]),
                yaw=robot["yaw"],
                head_pan=robot["head_pan"],
                camera=HeadCamera(**robot["camera"]),
            ),
            lighting=Lighting(**d.get("lighting", {})),
            sensor=SensorSpec(**{k: tup(v) for k, v in d.get("sensor", {}).items()}),
            shapes=tuple(
                ShapeSpec(**{k: tup(v) for k, v in x.items()}) for x in d.get("shapes", [])
            ),
        )
