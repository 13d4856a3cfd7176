"""Free-standing furniture: tables, chairs, stools, desks, office chairs, bookshelves, sofas,
armchairs, coffee tables, beds, nightstands, wardrobes, room doors, towel bars, lamps and
plants.

Each builder works in the piece's own frame: origin on the floor at its centre, +y its
front (facing the room), z up. Pieces with carcasses reuse the cabinet builders of
`kitchen_sim.scene.fixtures` through a child frame whose origin is the back-left corner.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco

from kitchen_sim.scene import meshes
from kitchen_sim.scene.builder import PART, Body, yaw_quat
from kitchen_sim.scene.fixtures import DOOR, FixtureFactory, Surface
from kitchen_sim.scene.spec import FURNITURE_OPENINGS, FurnitureSpec

FABRICS: dict[str, tuple[float, float, float, float]] = {
    "grey": (0.45, 0.46, 0.48, 1.0),
    "blue": (0.22, 0.32, 0.5, 1.0),
    "beige": (0.78, 0.7, 0.58, 1.0),
    "green": (0.3, 0.45, 0.33, 1.0),
    "rust": (0.62, 0.32, 0.2, 1.0),
    "charcoal": (0.18, 0.18, 0.2, 1.0),
}

Builder = Callable[[FixtureFactory, Body, FurnitureSpec, str], None]


def _corner(body: Body, f: FurnitureSpec) -> Body:
    """A child frame at the piece's back-left corner: the cabinet builders' convention."""
    w, d, _ = f.size
    return body.add_body(pos=[-w / 2, -d / 2, 0.0])


def _fabric(fx: FixtureFactory, f: FurnitureSpec) -> str:
    return fx.surface("fabric", FABRICS.get(f.variant, FABRICS["grey"]))


def _legs(
    fx: FixtureFactory,
    body: Body,
    w: float,
    d: float,
    h: float,
    inset: float,
    half: float,
    mat: str,
) -> None:
    for sx in (-1, 1):
        for sy in (-1, 1):
            fx.b.box(
                body,
                (half, half, h / 2),
                (sx * (w / 2 - inset), sy * (d / 2 - inset), h / 2),
                material=mat,
            )


def table(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size
    fx.b.begin_area()
    fx.b.box(body, (w / 2, d / 2, 0.02), (0, 0, h - 0.02), material=fx.wood)
    _legs(fx, body, w, d, h - 0.04, 0.06, 0.025, fx.wood)
    fx.b.end_area("sit_place", fixture, f.kind)


def coffee_table(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size
    fx.b.begin_area()
    fx.b.box(body, (w / 2, d / 2, 0.025), (0, 0, h - 0.025), material=fx.wood)
    fx.b.box(body, (w / 2 - 0.05, d / 2 - 0.05, 0.012), (0, 0, 0.12), material=fx.wood)
    _legs(fx, body, w, d, h - 0.05, 0.04, 0.022, fx.wood)
    fx.b.end_area("sit_place", fixture, f.kind)


def chair(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size
    b = fx.b
    b.begin_area()
    b.box(body, (w / 2, d / 2, 0.02), (0, 0, h - 0.02), material=fx.wood)
    _legs(fx, body, w, d, h - 0.04, 0.03, 0.018, fx.wood)
    for sx in (-1, 1):
        b.box(
            body,
            (0.018, 0.018, 0.22),
            (sx * (w / 2 - 0.03), -d / 2 + 0.018, h + 0.22),
            material=fx.wood,
        )
    b.box(body, (w / 2, 0.015, 0.09), (0, -d / 2 + 0.018, h + 0.33), material=fx.wood)
    b.end_area("sit_place", fixture, f.kind)


def stool(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, _, h = f.size
    b = fx.b
    b.begin_area()
    b.cylinder(body, w / 2, 0.025, (0, 0, h - 0.025), material=fx.wood)
    for i in range(4):
        a = math.pi / 4 + i * math.pi / 2
        r = w / 2 - 0.04
        b.cylinder(
            body,
            0.014,
            (h - 0.05) / 2,
            (r * math.cos(a), r * math.sin(a), (h - 0.05) / 2),
            material=fx.metal,
        )
    b.end_area("sit_place", fixture, f.kind)


def office_chair(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size
    b = fx.b
    fabric = _fabric(fx, f)
    b.begin_area()
    b.box(body, (w / 2, d / 2, 0.04), (0, 0, h - 0.04), material=fabric)
    b.box(body, (w / 2 - 0.02, 0.03, 0.2), (0, -d / 2 + 0.04, h + 0.28), material=fabric)
    b.box(body, (0.02, 0.015, 0.1), (0, -d / 2 + 0.03, h + 0.05), material=fx.dark)
    b.cylinder(body, 0.025, (h - 0.12) / 2, (0, 0, 0.04 + (h - 0.12) / 2), material=fx.metal)
    for i in range(5):
        a = 2 * math.pi * i / 5
        b.capsule(
            body,
            0.015,
            0.14,
            (0.14 * math.cos(a), 0.14 * math.sin(a), 0.05),
            quat=[
                math.cos(a / 2) * math.sqrt(0.5),
                -math.sin(a / 2) * math.sqrt(0.5),
                math.cos(a / 2) * math.sqrt(0.5),
                math.sin(a / 2) * math.sqrt(0.5),
            ],
            material=fx.dark,
        )
        b.sphere(body, 0.025, (0.27 * math.cos(a), 0.27 * math.sin(a), 0.025), material=fx.dark)
    b.end_area("sit_place", fixture, f.kind)


def sofa(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size  # h: seat height
    b = fx.b
    fabric = _fabric(fx, f)
    arm = 0.16 if f.kind == "sofa" else 0.14
    b.begin_area()
    b.box(body, (w / 2, d / 2, (h - 0.14) / 2), (0, 0, 0.06 + (h - 0.14) / 2), material=fabric)
    seats = 1 if f.kind == "armchair" else max(2, round((w - 2 * arm) / 0.65))
    sw = (w - 2 * arm) / seats
    for i in range(seats):
        x = -w / 2 + arm + sw * (i + 0.5)
        b.box(body, (sw / 2 - 0.005, d / 2 - 0.1, 0.05), (x, 0.08, h - 0.05), material=fabric)
        b.box(body, (sw / 2 - 0.005, 0.08, 0.2), (x, -d / 2 + 0.2, h + 0.17), material=fabric)
    b.box(body, (w / 2, 0.1, 0.3), (0, -d / 2 + 0.1, h + 0.1), material=fabric)
    for sx in (-1, 1):
        b.box(body, (arm / 2, d / 2, 0.16), (sx * (w / 2 - arm / 2), 0, h + 0.05), material=fabric)
    _legs(fx, body, w, d, 0.06, 0.05, 0.02, fx.dark)
    b.end_area("sit_place", fixture, f.kind)


def bed(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size  # h: mattress top
    b = fx.b
    linen = b.material((0.93, 0.93, 0.9, 1.0))
    b.begin_area()
    b.box(body, (w / 2, d / 2, (h - 0.22) / 2), (0, 0, 0.05 + (h - 0.27) / 2), material=fx.wood)
    b.box(body, (w / 2 - 0.02, d / 2 - 0.02, 0.1), (0, 0, h - 0.1), material=linen)
    b.box(body, (w / 2, d / 3, 0.015), (0, d / 6, h + 0.005), material=_fabric(fx, f))
    b.box(body, (w / 2, 0.04, 0.45), (0, -d / 2 + 0.04, h + 0.2), material=fx.wood)
    for sx in (-0.25, 0.25) if w > 1.2 else (0.0,):
        b.box(
            body,
            (0.3 if w > 1.2 else 0.32, 0.17, 0.06),
            (sx * w, -d / 2 + 0.3, h + 0.06),
            material=linen,
        )
    _legs(fx, body, w, d, 0.05, 0.05, 0.03, fx.wood)
    b.end_area("sit_place", fixture, f.kind)


def desk(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size
    b = fx.b
    pw = 0.42  # drawer pedestal width, on the right
    b.begin_area()
    b.box(body, (w / 2, d / 2, 0.02), (0, 0, h - 0.02), material=fx.wood)
    for sy in (-1, 1):
        b.box(
            body,
            (0.025, 0.025, (h - 0.04) / 2),
            (-w / 2 + 0.05, sy * (d / 2 - 0.05), (h - 0.04) / 2),
            material=fx.wood,
        )
    b.end_area("sit_place", fixture, f.kind)
    corner = _corner(body, f)
    x0 = w - pw
    fx.carcass(corner, x0, pw, 0.02, h - 0.04, d, fx.cabinet)
    z = h - 0.045
    for name, dh in zip(FURNITURE_OPENINGS["desk"], (0.16, 0.2, h - 0.45), strict=True):
        fx.drawer(corner, x0, pw, z - dh, dh - 0.005, d, f.opening(name), fixture)
        z -= dh


def nightstand(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size
    corner = _corner(body, f)
    fx.carcass(corner, 0.0, w, 0.03, h, d, fx.cabinet, top=True)
    fx.drawer(corner, 0.0, w, h - 0.2, 0.18, d, f.opening("drawer_top"), fixture)
    fx.drawer(corner, 0.0, w, 0.05, h - 0.27, d, f.opening("drawer_bottom"), fixture)


def wardrobe(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size
    corner = _corner(body, f)
    fx.carcass(corner, 0.0, w, 0.05, h, d, fx.cabinet, shelf_z=1.6, top=True)
    fx.doors(corner, 0.0, w, 2, d, 0.06, h - 0.07, f.openings, fixture, handle_z=1.05)


def bookshelf(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    w, d, h = f.size
    corner = _corner(body, f)
    fx.carcass(corner, 0.0, w, 0.02, h, d + DOOR, fx.wood, top=True)
    for z in bookshelf_levels(h)[1:]:
        fx.b.box(
            corner,
            (w / 2 - 0.018, d / 2 - 0.01, 0.009),
            (w / 2, d / 2, z - 0.009),
            material=fx.wood,
        )


def bookshelf_levels(h: float) -> list[float]:
    """Heights of a bookshelf's shelf surfaces (the bottom board first)."""
    n = max(3, round((h - 0.05) / 0.36))
    return [0.02 + 0.018 + i * (h - 0.06) / n for i in range(n)]


def room_door(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    """A door in the wall plane, hinged on its left, with a knob or a lever on the room side."""
    w, _, h = f.size
    b = fx.b
    for sx in (-1, 1):  # jambs and head
        b.box(
            body,
            (0.035, 0.02, h / 2 + 0.035),
            (sx * (w / 2 + 0.035), 0.02, h / 2),
            material=fx.interior,
        )
    b.box(body, (w / 2 + 0.07, 0.02, 0.035), (0, 0.02, h + 0.035), material=fx.interior)
    leaf = body.add_body(pos=[-w / 2, 0.025, 0.0])
    b.joint(leaf, "hinge", (0, 0, 1), 1.3, f.opening("leaf"), door=True)
    b.box(
        leaf,
        (w / 2 - 0.003, 0.02, h / 2 - 0.003),
        (w / 2, 0, h / 2),
        material=fx.cabinet,
        collision=PART,
    )
    x, y, z = w - 0.07, 0.02, 1.0
    if f.variant == "lever":
        b.begin_area()
        b.cylinder(
            leaf, 0.026, 0.006, (x, y + 0.006, z), axis="y", material=fx.metal, collision=PART
        )
        b.cylinder(
            leaf, 0.008, 0.025, (x, y + 0.03, z), axis="y", material=fx.metal, collision=PART
        )
        b.capsule(
            leaf, 0.009, 0.05, (x - 0.05, y + 0.055, z), axis="x", material=fx.metal, collision=PART
        )
        b.end_area("wrap_grasp_open", fixture, "door_lever")
    else:
        fx.knob(leaf, (x, y, z), fixture)


def towel_bar(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    """A bar on the wall (at height size[2]) with a towel hanging over it."""
    w, _, h = f.size
    b = fx.b
    b.cylinder(body, 0.009, w / 2, (0, 0.06, h), axis="x", material=fx.metal)
    for sx in (-1, 1):
        b.cylinder(body, 0.007, 0.03, (sx * (w / 2 - 0.02), 0.03, h), axis="y", material=fx.metal)
    b.begin_area()
    towel = b.material(FABRICS.get(f.variant, FABRICS["beige"]))
    b.box(body, (w / 2 - 0.05, 0.006, 0.22), (0, 0.075, h - 0.21), material=towel)
    b.box(body, (w / 2 - 0.05, 0.006, 0.12), (0, 0.048, h - 0.11), material=towel)
    b.end_area("pinch_grasp_move", fixture, "towel")


def lamp(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    """A floor lamp: a distractor, with no functional area."""
    w, _, h = f.size
    b = fx.b
    b.cylinder(body, 0.14, 0.012, (0, 0, 0.012), material=fx.dark)
    b.cylinder(body, 0.012, h / 2, (0, 0, h / 2), material=fx.metal)
    shade = b.material(FABRICS.get(f.variant, FABRICS["beige"]))
    b.mesh_geom(
        body, ("shade",), meshes.revolve(meshes.SHADE), (w, w, 1.0), (0, 0, h - 0.1), material=shade
    )


def plant(fx: FixtureFactory, body: Body, f: FurnitureSpec, fixture: str) -> None:
    """A potted floor plant: a distractor."""
    w, _, h = f.size
    b = fx.b
    pot = b.material(FABRICS.get(f.variant, FABRICS["rust"]))
    pot_r, pot_h = 0.25 * w, 0.3 * h
    b.mesh_geom(
        body,
        ("vase",),
        meshes.revolve(meshes.VASE),
        (pot_r / 0.07, pot_r / 0.07, pot_h / 0.25),
        material=pot,
    )
    leaf = b.material((0.2, 0.45, 0.2, 1.0))
    for i in range(5):
        a = 2 * math.pi * i / 5
        at = (0.2 * w * math.cos(a), 0.2 * w * math.sin(a), pot_h + 0.25 * h + 0.04 * i)
        b.geom(
            body,
            mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            (0.3 * w, 0.2 * w, 0.25 * h),
            at,
            quat=yaw_quat(a),
            material=leaf,
        )


FURNITURE: dict[str, Builder] = {
    "table": table,
    "coffee_table": coffee_table,
    "chair": chair,
    "stool": stool,
    "office_chair": office_chair,
    "sofa": sofa,
    "armchair": sofa,
    "bed": bed,
    "desk": desk,
    "nightstand": nightstand,
    "wardrobe": wardrobe,
    "bookshelf": bookshelf,
    "door": room_door,
    "towel_bar": towel_bar,
    "lamp": lamp,
    "plant": plant,
}


def build_furniture(fx: FixtureFactory, world: Body, f: FurnitureSpec, fixture: str) -> None:
    """Add one piece of furniture at its place in the world."""
    if f.kind not in FURNITURE:
        raise ValueError(f"unknown furniture {f.kind!r}; expected one of {sorted(FURNITURE)}")
    body = world.add_body(pos=[f.pos[0], f.pos[1], 0.0], quat=yaw_quat(f.yaw))
    FURNITURE[f.kind](fx, body, f, fixture)


def furniture_surfaces(f: FurnitureSpec) -> list[Surface]:
    """Where objects can stand on a piece of furniture, in its own frame."""
    w, d, h = f.size
    if f.kind in ("table", "desk", "coffee_table", "nightstand"):
        return [Surface((0.0, 0.0), (w / 2 - 0.06, d / 2 - 0.06), h, "table")]
    if f.kind == "bookshelf":
        return [
            Surface((0.0, 0.0), (w / 2 - 0.05, d / 2 - 0.06), z, "shelf")
            for z in bookshelf_levels(h)
        ]
    return []
