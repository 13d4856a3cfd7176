"""Movable objects: vessels, tools and small items, each one functional area.

Each catalogue entry knows its category, its footprint radius and height at scale 1 (for
placement), the surfaces it may stand on, and how to build itself into a body whose origin
is the centre of its base. Objects are free bodies placed at rest on their surface.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from kitchen_sim.scene import meshes
from kitchen_sim.scene.builder import OBJECT, Body, SceneBuilder, yaw_quat
from kitchen_sim.scene.spec import ObjectSpec

Builder = Callable[[SceneBuilder, Body, float, str], None]


@dataclass(frozen=True)
class ObjectKind:
    """A catalogue entry.

    Attributes:
        category: contract name of its functional category; None for distractors, which
            get no label (books, vases: realistic hard negatives).
        radius: footprint radius at scale 1, metres (a circle that holds it from above).
        height: height at scale 1, metres.
        surfaces: surface kinds it may stand on.
        scale: (min, max) of its random uniform scale.
        build: adds the object's geoms (body, scale, material name).
        half_length: for elongated objects (tools, pans, pens), the footprint is a capsule
            along the body's x axis: this half-length plus `radius` at each end. Such
            objects are laid along the longer side of their surface.
    """

    category: str | None
    radius: float
    height: float
    surfaces: tuple[str, ...]
    scale: tuple[float, float]
    build: Builder
    half_length: float = 0.0


COUNTER_ONLY = ("counter", "table")
ANYWHERE = ("counter", "table", "shelf")
POTS = ("counter", "cooktop")


def _vessel(profile: tuple[tuple[float, float], ...], key: str) -> Builder:
    def build(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
        b.mesh_geom(
            body, (key,), meshes.revolve(profile), (s, s, s), material=mat, collision=OBJECT
        )

    return build


def _mug(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.mesh_geom(
        body, ("mug",), meshes.revolve(meshes.MUG), (s, s, s), material=mat, collision=OBJECT
    )
    b.mesh_geom(
        body,
        ("mug_handle",),
        meshes.torus_section(0.03, 0.007, math.pi * 1.1),
        (s, s, s),
        (0.04 * s, 0, 0.05 * s),
        material=mat,
        collision=OBJECT,
    )


def _kettle(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.mesh_geom(
        body, ("kettle",), meshes.revolve(meshes.KETTLE), (s, s, s), material=mat, collision=OBJECT
    )
    b.mesh_geom(
        body,
        ("kettle_handle",),
        meshes.torus_section(0.06, 0.01, math.pi),
        (s, s, s),
        (0, 0, 0.17 * s),
        material=mat,
        collision=OBJECT,
        quat=[math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0],
    )
    b.capsule(
        body,
        0.012 * s,
        0.045 * s,
        (0.11 * s, 0, 0.1 * s),
        material=mat,
        quat=[0.924, 0.0, 0.383, 0.0],
        collision=OBJECT,
    )


def _pot(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.mesh_geom(
        body, ("pot",), meshes.revolve(meshes.POT), (s, s, s), material=mat, collision=OBJECT
    )
    for side in (-1, 1):
        b.mesh_geom(
            body,
            ("pot_handle",),
            meshes.torus_section(0.025, 0.006, math.pi),
            (s, s, s),
            (side * 0.125 * s, 0, 0.13 * s),
            material=mat,
            collision=OBJECT,
            quat=[1.0, 0.0, 0.0, 0.0] if side > 0 else [0.0, 0.0, 0.0, 1.0],
        )


def _pan(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.cylinder(body, 0.13 * s, 0.02 * s, (0, 0, 0.02 * s), material=mat, collision=OBJECT)
    b.capsule(
        body, 0.011 * s, 0.1 * s, (0.24 * s, 0, 0.035 * s), axis="x", material=mat, collision=OBJECT
    )


def _blender(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.box(body, (0.08 * s, 0.08 * s, 0.05 * s), (0, 0, 0.05 * s), material=mat, collision=OBJECT)
    b.mesh_geom(
        body,
        ("blender_jar",),
        meshes.revolve(meshes.BLENDER_JAR),
        (s, s, s),
        (0, 0, 0.1 * s),
        rgba=(0.75, 0.85, 0.9, 0.6),
        collision=OBJECT,
    )


def _box(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.box(body, (0.14 * s, 0.1 * s, 0.1 * s), (0, 0, 0.1 * s), material=mat, collision=OBJECT)


def _can(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.cylinder(body, 0.033 * s, 0.061 * s, (0, 0, 0.061 * s), material=mat, collision=OBJECT)


def _towel(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.cylinder(body, 0.06 * s, 0.004, (0, 0, 0.004), rgba=(0.55, 0.4, 0.3, 1.0), collision=OBJECT)
    b.cylinder(
        body,
        0.055 * s,
        0.13 * s,
        (0, 0, 0.008 + 0.13 * s),
        rgba=(0.97, 0.97, 0.95, 1.0),
        collision=OBJECT,
    )


def _napkins(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.box(body, (0.08 * s, 0.08 * s, 0.015 * s), (0, 0, 0.015 * s), material=mat, collision=OBJECT)


def _sponge(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.box(body, (0.05 * s, 0.035 * s, 0.015 * s), (0, 0, 0.015 * s), material=mat, collision=OBJECT)


def _pen(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.capsule(body, 0.005, 0.065 * s, (0, 0, 0.005), axis="x", material=mat, collision=OBJECT)


def _remote(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.box(
        body,
        (0.09 * s, 0.024 * s, 0.01),
        (0, 0, 0.01),
        rgba=(0.1, 0.1, 0.11, 1.0),
        collision=OBJECT,
    )
    b.box(body, (0.03 * s, 0.015 * s, 0.002), (0.04 * s, 0, 0.021), material=mat, collision=OBJECT)


def _book(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
    b.box(body, (0.016 * s, 0.075 * s, 0.11 * s), (0, 0, 0.11 * s), material=mat, collision=OBJECT)


def _tool(blade: tuple[float, float, float], kind: str) -> Builder:
    """Elongated tools lying flat: a handle along -x and a working end along +x."""

    def build(b: SceneBuilder, body: Body, s: float, mat: str) -> None:
        b.box(
            body,
            (0.055 * s, 0.011, 0.009),
            (-0.06 * s, 0, 0.009),
            rgba=(0.12, 0.1, 0.09, 1.0),
            collision=OBJECT,
        )
        lx, ly, lz = blade
        if kind == "ladle":
            b.capsule(
                body,
                0.004,
                0.06 * s,
                (0.06 * s, 0, 0.006),
                axis="x",
                material=mat,
                collision=OBJECT,
            )
            b.mesh_geom(
                body,
                ("ladle_bowl",),
                meshes.revolve(meshes.CUP),
                (0.8, 0.8, 0.3),
                (0.15 * s, 0, 0.0),
                material=mat,
                collision=OBJECT,
            )
            return
        b.box(body, (lx * s, ly, lz), (lx * s, 0, lz), material=mat, collision=OBJECT)

    return build


CATALOGUE: dict[str, ObjectKind] = {
    "bowl": ObjectKind(
        "two_hands_raise_move", 0.16, 0.10, ANYWHERE, (0.8, 1.25), _vessel(meshes.BOWL, "bowl")
    ),
    "pot": ObjectKind("two_hands_raise_move", 0.16, 0.16, POTS, (0.8, 1.1), _pot),
    "blender": ObjectKind("two_hands_raise_move", 0.11, 0.34, COUNTER_ONLY, (0.9, 1.1), _blender),
    "box": ObjectKind("two_hands_raise_move", 0.17, 0.2, COUNTER_ONLY, (0.8, 1.3), _box),
    "cup": ObjectKind(
        "cylindrical_grasp_move", 0.04, 0.10, ANYWHERE, (0.85, 1.2), _vessel(meshes.CUP, "cup")
    ),
    "glass": ObjectKind(
        "cylindrical_grasp_move", 0.04, 0.12, ANYWHERE, (0.85, 1.15), _vessel(meshes.CUP, "glass")
    ),
    "bottle": ObjectKind(
        "cylindrical_grasp_move",
        0.037,
        0.27,
        COUNTER_ONLY,
        (0.8, 1.15),
        _vessel(meshes.BOTTLE, "bottle"),
    ),
    "can": ObjectKind("cylindrical_grasp_move", 0.033, 0.122, ANYWHERE, (0.9, 1.1), _can),
    "mug": ObjectKind("hook_grasp_move", 0.08, 0.095, ANYWHERE, (0.9, 1.2), _mug),
    "kettle": ObjectKind("hook_grasp_move", 0.14, 0.25, POTS, (0.9, 1.15), _kettle),
    "pan": ObjectKind("hook_grasp_move", 0.14, 0.05, POTS, (0.85, 1.1), _pan, 0.22),
    "paper_towel": ObjectKind("pinch_grasp_move", 0.06, 0.27, COUNTER_ONLY, (0.9, 1.1), _towel),
    "napkins": ObjectKind("pinch_grasp_move", 0.115, 0.03, COUNTER_ONLY, (0.8, 1.2), _napkins),
    "sponge": ObjectKind("pinch_grasp_move", 0.06, 0.03, COUNTER_ONLY, (0.9, 1.2), _sponge),
    "knife": ObjectKind(
        "elongated_tool",
        0.03,
        0.02,
        COUNTER_ONLY,
        (0.85, 1.2),
        _tool((0.1, 0.012, 0.002), "knife"),
        0.17,
    ),
    "spatula": ObjectKind(
        "elongated_tool",
        0.035,
        0.02,
        COUNTER_ONLY,
        (0.85, 1.15),
        _tool((0.09, 0.03, 0.002), "spatula"),
        0.17,
    ),
    "ladle": ObjectKind(
        "elongated_tool",
        0.04,
        0.03,
        COUNTER_ONLY,
        (0.85, 1.1),
        _tool((0.0, 0.0, 0.0), "ladle"),
        0.17,
    ),
    "pen": ObjectKind("pinch_grasp_move", 0.01, 0.01, COUNTER_ONLY, (0.9, 1.1), _pen, 0.065),
    "remote": ObjectKind("pinch_grasp_move", 0.03, 0.02, COUNTER_ONLY, (0.9, 1.15), _remote, 0.07),
    # distractors
    "book": ObjectKind(None, 0.08, 0.22, ANYWHERE, (0.85, 1.15), _book),
    "vase": ObjectKind(None, 0.07, 0.25, ANYWHERE, (0.6, 1.0), _vessel(meshes.VASE, "vase")),
}
KITCHEN_OBJECTS = (
    "bowl",
    "pot",
    "blender",
    "box",
    "cup",
    "glass",
    "bottle",
    "can",
    "mug",
    "kettle",
    "pan",
    "paper_towel",
    "napkins",
    "sponge",
    "knife",
    "spatula",
    "ladle",
)
DISTRACTORS = ("book", "vase")


def build_object(b: SceneBuilder, world: Body, obj: ObjectSpec, fixture: str) -> None:
    """Add one object as a free body resting at `obj.pos`."""
    kind = CATALOGUE[obj.kind]
    x, y, z = obj.pos
    body = world.add_body(name=fixture, pos=[x, y, z + 0.0005], quat=yaw_quat(obj.yaw))
    body.add_freejoint()
    mat = b.material(obj.rgba, reflectance=0.1)
    if kind.category is None:
        kind.build(b, body, obj.scale, mat)
        return
    b.begin_area()
    kind.build(b, body, obj.scale, mat)
    b.end_area(kind.category, fixture, obj.kind)
