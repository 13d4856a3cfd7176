"""The parts fixtures are made of: materials, knobs and bar handles, hinged doors, drawers,
carcasses, base units and counter slabs, and the wall devices (outlets, switches, frames).
Each builds its own geoms into a parent body in the parent's local frame (x along the run,
y out of the wall into the room, z up) and tags its functional parts. Counter modules are
assembled from them in `modules.py`, furniture in `furniture.py`.

Doors, drawers, oven and dishwasher doors, stove knobs, faucet levers and switch rockers are
real joints, closed at 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from kitchen_sim.scene import meshes, styles
from kitchen_sim.scene.builder import PART, TURNING, Body, SceneBuilder, axis_quat, yaw_quat
from kitchen_sim.scene.spec import RGBA, DeviceSpec, ModuleSpec, RunSpec, Style, door_openings

PANEL = 0.018  # carcass panel thickness
DOOR = 0.02  # door and drawer-front thickness
TOE = 0.1  # toe-kick height
COUNTER_TOP = 0.90  # counter surface height
COUNTER = 0.04  # counter slab thickness
WALL_BOTTOM, WALL_TOP, WALL_DEPTH = 1.45, 2.15, 0.35
FRIDGE_HEIGHT = 1.85
BASIN_DEPTH = 0.18
DOOR_OPEN = 1.9  # radians a cabinet door swings
FLAP_OPEN = -1.45  # radians an oven or dishwasher door drops
KNOB_TURN = 4.7  # radians of a stove knob's travel
BURNER = 0.003  # burner rings stand this far above the cooktop


@dataclass(frozen=True)
class Surface:
    """A horizontal rectangle where objects may rest, in its run's local frame.

    Attributes:
        kind: "counter", "cooktop", "shelf" or "table".
    """

    centre: tuple[float, float]
    half: tuple[float, float]
    z: float
    kind: str


def module_surfaces(module: ModuleSpec, run: RunSpec) -> list[Surface]:
    """Where objects can stand on and in one module (sampler and builder agree on this)."""
    x0, w, d = module.x, module.width, run.depth
    out = []
    if module.kind in ("cabinet", "drawers", "dishwasher"):
        out.append(
            Surface((x0 + w / 2, d / 2), (w / 2 - 0.04, d / 2 - 0.07), COUNTER_TOP, "counter")
        )
    elif module.kind == "range":
        out.append(
            Surface(
                (x0 + w / 2, d / 2), (w / 2 - 0.1, d / 2 - 0.12), COUNTER_TOP + BURNER, "cooktop"
            )
        )
    if module.wall == "cabinet":
        half = (w / 2 - 0.05, WALL_DEPTH / 2 - 0.06)
        centre = (x0 + w / 2, WALL_DEPTH / 2 - 0.01)
        out.append(Surface(centre, half, WALL_BOTTOM + PANEL, "shelf"))
        out.append(Surface(centre, half, wall_shelf_z() + PANEL / 2, "shelf"))
    return out


def fitted_bar(length: float, usual: float, room: float) -> float:
    """A bar `length` long, shortened to 2 `room` (half the stretch of front it may cover)
    but never below the `usual` length, which always fits."""
    return min(length, max(usual, 2 * room))


def wall_shelf_z() -> float:
    return (WALL_BOTTOM + WALL_TOP) / 2


class FixtureFactory:
    """Builds fixtures for one scene in one style."""

    def __init__(self, b: SceneBuilder, style: Style) -> None:
        self.b = b
        self.style = style
        p = style.palette
        self.cabinet = self.surface("cabinet", p.cabinet)
        self.counter = self.surface("counter", p.counter, speckle=style.counter_speckle)
        self.metal = self.surface("metal", p.metal, reflectance=0.3)
        finish = style.hardware.finish
        self.handle_mat = (
            self.surface("handle", p.handle, reflectance=0.2)
            if finish is None
            else b.material(styles.finish(finish), reflectance=0.3)
        )
        self.appliance = self.surface("appliance", p.appliance, reflectance=0.15)
        self.dark = b.material((0.08, 0.08, 0.09, 1.0), reflectance=0.3)
        r, g, bl, _ = (min(1.0, c * 0.85 + 0.1) for c in p.cabinet)
        self.interior = b.material((r, g, bl, 1.0))
        self.wood = self.surface("wood", p.wood)

    def surface(self, role: str, rgba: RGBA, **kwargs: Any) -> str:
        """The material of a surface role (`styles.ROLES`): its library texture where the
        style draws one (4 tiles per metre), else `rgba` with `kwargs`."""
        return self.b.surface(self.style.texture(role), rgba, 4.0, **kwargs)

    # -- handles ----------------------------------------------------------------------
    def knob(self, body: Body, pos: tuple[float, float, float], fixture: str) -> None:
        """A round cabinet knob on a door or drawer front (spherical grasp to open): a ball
        on a stem, or a mushroom knob where the scene's hardware has them; on a rosette
        where it has backplates."""
        b = self.b
        x, y, z = pos
        radius = self.style.hardware.knob_radius
        b.begin_area()
        if self.style.hardware.backplate:
            b.cylinder(
                body,
                1.5 * radius,
                0.002,
                (x, y + 0.002, z),
                axis="y",
                material=self.handle_mat,
                collision=PART,
            )
        if self.style.hardware.mushroom:
            b.mesh_geom(
                body,
                ("mushroom_knob",),
                meshes.revolve(meshes.MUSHROOM_KNOB),
                (radius, radius, radius),
                (x, y, z),
                quat=axis_quat("y"),
                material=self.handle_mat,
                collision=PART,
            )
        else:
            b.cylinder(
                body,
                0.006,
                0.012,
                (x, y + 0.012, z),
                axis="y",
                material=self.handle_mat,
                collision=PART,
            )
            b.sphere(
                body, radius, (x, y + 0.017 + radius, z), material=self.handle_mat, collision=PART
            )
        b.end_area("spherical_grasp_open", fixture, "knob")

    def bar(
        self,
        body: Body,
        pos: tuple[float, float, float],
        length: float,
        axis: str,
        fixture: str,
        part: str = "bar_handle",
    ) -> None:
        """A bar handle (wrap grasp to open): a round or square bar on two standoffs, or
        for cabinets and drawers a bow pull where the scene's hardware has them; on a
        backplate where it has backplates."""
        b = self.b
        hw = self.style.hardware
        x, y, z = pos
        r = hw.pull_radius
        b.begin_area()
        if hw.bow and part == "bar_handle":
            self.bow(body, pos, length, axis)
        else:
            self.straight_bar(body, pos, length, axis)
        if hw.backplate:
            margin = r + 0.012
            half = (
                (length / 2 + 0.008, 0.002, margin)
                if axis == "x"
                else (margin, 0.002, length / 2 + 0.008)
            )
            b.box(body, half, (x, y + 0.002, z), material=self.handle_mat, collision=PART)
        b.end_area("wrap_grasp_open", fixture, part)

    def straight_bar(
        self, body: Body, pos: tuple[float, float, float], length: float, axis: str
    ) -> None:
        """A bar `length` along `axis` held the scene's standoff off the front at `pos` by
        two posts."""
        b = self.b
        hw = self.style.hardware
        x, y, z = pos
        r, out = hw.pull_radius, hw.standoff
        if hw.square:
            half = (length / 2, r, r) if axis == "x" else (r, r, length / 2)
            b.box(body, half, (x, y + out, z), material=self.handle_mat, collision=PART)
        else:
            b.cylinder(
                body,
                r,
                length / 2,
                (x, y + out, z),
                axis=axis,
                material=self.handle_mat,
                collision=PART,
            )
        for s in (-1, 1):
            off = s * (length / 2 - 0.015)
            at = (x + off, y + out / 2, z) if axis == "x" else (x, y + out / 2, z + off)
            b.cylinder(body, 0.005, out / 2, at, axis="y", material=self.handle_mat, collision=PART)

    def bow(self, body: Body, pos: tuple[float, float, float], length: float, axis: str) -> None:
        """A bow pull's grip: an arc `length` across whose ends meet the front at `pos` and
        whose middle stands the scene's standoff off it."""
        hw = self.style.hardware
        half, out = length / 2, hw.standoff
        major = (half**2 + out**2) / (2 * out)
        angle = 2 * math.asin(half / major)
        x, y, z = pos
        # the section's chord lies along its z and it bulges along its x: turn x onto the
        # front's outward y, and z onto the bar's axis
        quat = [0.5, 0.5, 0.5, 0.5] if axis == "x" else [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]
        shape = (round(major, 4), round(hw.pull_radius, 4), round(angle, 3))
        self.b.mesh_geom(
            body,
            ("bow", *shape),
            meshes.torus_section(*shape),
            pos=(x, y + out - major, z),
            quat=quat,
            material=self.handle_mat,
            collision=PART,
        )

    def handle(
        self, body: Body, pos: tuple[float, float, float], axis: str, fixture: str, room: float
    ) -> None:
        """The scene's cabinet handle at `pos`; a bar pull is at most 2 (`room` - 1.5 cm)
        long, `room` being the distance from `pos` to the front's nearest edge along the
        bar (never shorter than the usual 14 cm)."""
        if self.style.handle == "knob":
            self.knob(body, pos, fixture)
        else:
            length = fitted_bar(self.style.hardware.pull_length, 0.14, room - 0.015)
            self.bar(body, pos, length, axis, fixture)

    # -- doors and drawers ------------------------------------------------------------
    def door(
        self,
        parent: Body,
        hinge_x: float,
        front_y: float,
        z0: float,
        width: float,
        height: float,
        side: str,
        opening: float,
        fixture: str,
        handle_z: float,
    ) -> None:
        """A hinged door; `side` is where its hinge is ("left" or "right")."""
        sign = 1.0 if side == "left" else -1.0
        body = parent.add_body(pos=[hinge_x, front_y - DOOR / 2, z0 + height / 2])
        self.b.joint(body, "hinge", (0, 0, 1), sign * DOOR_OPEN, opening, door=True)
        self.b.box(
            body,
            (width / 2, DOOR / 2, height / 2),
            (sign * width / 2, 0, 0),
            material=self.cabinet,
            collision=PART,
        )
        z = handle_z - height / 2
        hw = self.style.hardware
        if self.style.handle == "bar" and hw.door_axis == "x":  # across, 3.5 cm from the edge
            length = fitted_bar(hw.pull_length, 0.14, (width - 0.07) / 2)
            self.bar(body, (sign * (width - 0.035 - length / 2), DOOR / 2, z), length, "x", fixture)
        else:
            self.handle(
                body, (sign * (width - 0.045), DOOR / 2, z), "z", fixture, height / 2 - abs(z)
            )

    def drawer(
        self,
        parent: Body,
        x0: float,
        width: float,
        z0: float,
        height: float,
        depth: float,
        opening: float,
        fixture: str,
    ) -> None:
        b = self.b
        body = parent.add_body(pos=[x0 + width / 2, depth - DOOR / 2, z0 + height / 2])
        inner = depth - 0.08
        b.joint(body, "slide", (0, 1, 0), 0.8 * inner, opening, door=True)
        b.box(
            body,
            (width / 2 - 0.002, DOOR / 2, height / 2 - 0.002),
            material=self.cabinet,
            collision=PART,
        )
        box_h = height / 2 - 0.03
        iw = width / 2 - PANEL - 0.01
        b.box(
            body,
            (iw, inner / 2, 0.006),
            (0, -inner / 2, -box_h),
            material=self.interior,
            collision=PART,
        )
        for s in (-1, 1):
            b.box(
                body,
                (0.006, inner / 2, box_h),
                (s * iw, -inner / 2, 0),
                material=self.interior,
                collision=PART,
            )
        b.box(body, (iw, 0.006, box_h), (0, -inner, 0), material=self.interior, collision=PART)
        self.handle(
            body, (0, DOOR / 2, height / 2 - min(0.06, height / 3)), "x", fixture, width / 2
        )

    # -- carcasses --------------------------------------------------------------------
    def carcass(
        self,
        run: Body,
        x0: float,
        w: float,
        z0: float,
        z1: float,
        depth: float,
        material: str,
        shelf_z: float | None = None,
        top: bool = False,
    ) -> None:
        """Sides, back and bottom of a box open at the front (and at the top unless `top`)."""
        b = self.b
        d = depth - DOOR
        h = (z1 - z0) / 2
        for x in (x0 + PANEL / 2, x0 + w - PANEL / 2):
            b.box(run, (PANEL / 2, d / 2, h), (x, d / 2, z0 + h), material=material)
        b.box(run, (w / 2, PANEL / 2, h), (x0 + w / 2, PANEL / 2, z0 + h), material=material)
        b.box(
            run,
            (w / 2 - PANEL, d / 2, PANEL / 2),
            (x0 + w / 2, d / 2, z0 + PANEL / 2),
            material=self.interior,
        )
        if top:
            b.box(
                run,
                (w / 2, d / 2, PANEL / 2),
                (x0 + w / 2, d / 2, z1 - PANEL / 2),
                material=material,
            )
        if shelf_z is not None:
            b.box(
                run,
                (w / 2 - PANEL, d / 2 - PANEL, PANEL / 2),
                (x0 + w / 2, d / 2 + PANEL / 2, shelf_z),
                material=self.interior,
            )

    def base_box(self, run: Body, x0: float, w: float, depth: float, shelf: bool = True) -> None:
        self.carcass(
            run,
            x0,
            w,
            TOE,
            COUNTER_TOP - COUNTER,
            depth,
            self.cabinet,
            shelf_z=0.45 if shelf else None,
        )
        self.b.box(
            run, (w / 2, 0.01, TOE / 2), (x0 + w / 2, depth - 0.07, TOE / 2), material=self.dark
        )  # toe kick

    def base_unit(self, run: Body, m: ModuleSpec, depth: float, fixture: str, shelf: bool) -> None:
        """A base cabinet with its doors (cabinets and sinks)."""
        self.base_box(run, m.x, m.width, depth, shelf=shelf)
        door_h = COUNTER_TOP - COUNTER - TOE - 0.02
        self.doors(
            run,
            m.x,
            m.width,
            m.doors,
            depth,
            TOE + 0.01,
            door_h,
            m.openings,
            fixture,
            handle_z=door_h - 0.07,
        )

    def counter_slab(
        self, run: Body, x0: float, w: float, depth: float, overhang: float = 0.02
    ) -> None:
        self.b.box(
            run,
            (w / 2, (depth + overhang) / 2, COUNTER / 2),
            (x0 + w / 2, (depth + overhang) / 2, COUNTER_TOP - COUNTER / 2),
            material=self.counter,
        )

    def doors(
        self,
        run: Body,
        x0: float,
        w: float,
        n: int,
        front_y: float,
        z0: float,
        height: float,
        openings: Mapping[str, float],
        fixture: str,
        handle_z: float,
        prefix: str = "",
    ) -> None:
        """One door or a pair, opened as `openings` names them (`door_openings(n, prefix)`)."""
        # 1 mm reveals between neighbouring doors: no peeking into a closed cabinet
        gap = 0.001
        names = door_openings(n, prefix)
        if n == 1:
            side = "left" if (int(x0 * 100) % 2) else "right"
            hinge = x0 + gap / 2 if side == "left" else x0 + w - gap / 2
            opening = openings.get(names[0], 0.0)
            self.door(run, hinge, front_y, z0, w - gap, height, side, opening, fixture, handle_z)
            return
        for name, hinge, side in zip(
            names, (x0 + gap / 2, x0 + w - gap / 2), ("left", "right"), strict=True
        ):
            opening = openings.get(name, 0.0)
            self.door(
                run, hinge, front_y, z0, w / 2 - gap, height, side, opening, fixture, handle_z
            )

    # -- wall devices -----------------------------------------------------------------
    def device(self, world: Body, dev: DeviceSpec, fixture: str) -> None:
        b = self.b
        body = world.add_body(pos=list(dev.pos), quat=yaw_quat(dev.yaw))
        white = b.material((0.93, 0.93, 0.9, 1.0))
        if dev.kind == "outlet":
            b.begin_area()
            b.box(body, (0.036, 0.004, 0.058), (0, 0.004, 0), material=white)
            for z in (-0.022, 0.022):
                b.cylinder(body, 0.017, 0.002, (0, 0.009, z), axis="y", material=white)
                b.box(body, (0.003, 0.0005, 0.006), (-0.006, 0.011, z), material=self.dark)
                b.box(body, (0.003, 0.0005, 0.006), (0.006, 0.011, z), material=self.dark)
            b.end_area("turn_electricity", fixture, "outlet")
        elif dev.kind == "switch":
            b.begin_area()
            b.box(body, (0.036, 0.004, 0.058), (0, 0.004, 0), material=white)
            rocker = body.add_body(pos=[0, 0.008, 0])
            b.joint(rocker, "hinge", (1, 0, 0), 0.3, dev.state / 0.3, **TURNING)
            b.box(rocker, (0.013, 0.006, 0.022), (0, 0.004, 0), material=white, collision=PART)
            b.end_area("turn_electricity", fixture, "switch")
        elif dev.kind in ("frame", "mirror"):  # distractors: no functional area
            w, h = dev.size
            b.box(body, (w / 2, 0.012, h / 2), (0, 0.012, 0), material=self.wood)
            inner = (0.8, 0.85, 0.9, 1.0) if dev.kind == "mirror" else dev.rgba
            b.box(
                body,
                (w / 2 - 0.03, 0.002, h / 2 - 0.03),
                (0, 0.025, 0),
                material=b.material(
                    inner,
                    reflectance=0.6 if dev.kind == "mirror" else 0.0,
                    speckle=0.0 if dev.kind == "mirror" else 0.4,
                ),
            )
        else:
            raise ValueError(
                f"unknown wall device {dev.kind!r}; expected outlet, switch, frame or mirror"
            )
