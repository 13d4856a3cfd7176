"""Fixture builders: cabinets, drawers, sink, range, dishwasher, fridge, wall units, outlets,
switches and furniture. Each builds its own geoms into a parent body in the parent's local
frame (x along the run, y out of the wall into the room, z up) and tags its functional parts.

Doors, drawers, oven and dishwasher doors, stove knobs, faucet levers and switch rockers are
real joints, closed at 0.
"""

from __future__ import annotations

from dataclasses import dataclass

from kitchen_sim.scene.builder import PART, Body, SceneBuilder, yaw_quat
from kitchen_sim.scene.spec import DeviceSpec, ModuleSpec, RunSpec, Style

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
        out.append(Surface(centre, half, _wall_shelf_z() + PANEL / 2, "shelf"))
    return out


def _wall_shelf_z() -> float:
    return (WALL_BOTTOM + WALL_TOP) / 2


class FixtureFactory:
    """Builds fixtures for one scene in one style."""

    def __init__(self, b: SceneBuilder, style: Style) -> None:
        self.b = b
        self.style = style
        p = style.palette
        self.cabinet = b.material(p.cabinet)
        self.counter = b.material(p.counter, speckle=style.counter_speckle)
        self.metal = b.material(p.metal, reflectance=0.3)
        self.handle_mat = b.material(p.handle, reflectance=0.2)
        self.appliance = b.material(p.appliance, reflectance=0.15)
        self.dark = b.material((0.08, 0.08, 0.09, 1.0), reflectance=0.3)
        r, g, bl, _ = (min(1.0, c * 0.85 + 0.1) for c in p.cabinet)
        self.interior = b.material((r, g, bl, 1.0))
        self.wood = b.material(p.wood)

    # -- handles ----------------------------------------------------------------------
    def knob(self, body: Body, pos: tuple[float, float, float], fixture: str) -> None:
        """A round cabinet knob on a door or drawer front (spherical grasp to open)."""
        b = self.b
        x, y, z = pos
        b.begin_area()
        b.cylinder(
            body,
            0.006,
            0.012,
            (x, y + 0.012, z),
            axis="y",
            material=self.handle_mat,
            collision=PART,
        )
        b.sphere(body, 0.017, (x, y + 0.034, z), material=self.handle_mat, collision=PART)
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
        """A bar handle with two standoffs (wrap grasp to open)."""
        b = self.b
        x, y, z = pos
        b.begin_area()
        b.cylinder(
            body,
            0.008,
            length / 2,
            (x, y + 0.04, z),
            axis=axis,
            material=self.handle_mat,
            collision=PART,
        )
        for s in (-1, 1):
            off = s * (length / 2 - 0.015)
            at = (x + off, y + 0.02, z) if axis == "x" else (x, y + 0.02, z + off)
            b.cylinder(body, 0.005, 0.02, at, axis="y", material=self.handle_mat, collision=PART)
        b.end_area("wrap_grasp_open", fixture, part)

    def handle(self, body: Body, pos: tuple[float, float, float], axis: str, fixture: str) -> None:
        if self.style.handle == "knob":
            self.knob(body, pos, fixture)
        else:
            self.bar(body, pos, 0.14, axis, fixture)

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
        self.b.joint(body, "hinge", (0, 0, 1), sign * DOOR_OPEN, opening)
        self.b.box(
            body,
            (width / 2, DOOR / 2, height / 2),
            (sign * width / 2, 0, 0),
            material=self.cabinet,
            collision=PART,
        )
        self.handle(body, (sign * (width - 0.045), DOOR / 2, handle_z - height / 2), "z", fixture)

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
        b.joint(body, "slide", (0, 1, 0), 0.8 * inner, opening)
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
        self.handle(body, (0, DOOR / 2, height / 2 - min(0.06, height / 3)), "x", fixture)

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

    def base_unit(
        self,
        run: Body,
        m: ModuleSpec,
        depth: float,
        openings: list[float],
        fixture: str,
        shelf: bool,
    ) -> None:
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
            openings,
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
        openings: list[float],
        fixture: str,
        handle_z: float,
    ) -> None:
        # 1 mm reveals between neighbouring doors: no peeking into a closed cabinet
        gap = 0.001
        if n == 1:
            side = "left" if (int(x0 * 100) % 2) else "right"
            hinge = x0 + gap / 2 if side == "left" else x0 + w - gap / 2
            self.door(
                run, hinge, front_y, z0, w - gap, height, side, openings.pop(0), fixture, handle_z
            )
            return
        half = w / 2
        self.door(
            run,
            x0 + gap / 2,
            front_y,
            z0,
            half - gap,
            height,
            "left",
            openings.pop(0),
            fixture,
            handle_z,
        )
        self.door(
            run,
            x0 + w - gap / 2,
            front_y,
            z0,
            half - gap,
            height,
            "right",
            openings.pop(0),
            fixture,
            handle_z,
        )

    # -- modules ----------------------------------------------------------------------
    def module(self, run_body: Body, run: RunSpec, m: ModuleSpec, fixture: str) -> None:
        """Build one module and its wall unit."""
        openings = list(m.openings) + [0.0] * 8
        d = run.depth
        door_h = COUNTER_TOP - COUNTER - TOE - 0.02
        if m.kind == "cabinet":
            self.base_unit(run_body, m, d, openings, fixture, shelf=True)
        elif m.kind == "drawers":
            self.base_box(run_body, m.x, m.width, d, shelf=False)
            z = COUNTER_TOP - COUNTER - 0.005
            for h in (0.2, 0.24, door_h - 0.45):
                self.drawer(run_body, m.x, m.width, z - h, h - 0.006, d, openings.pop(0), fixture)
                z -= h
        elif m.kind == "sink":
            self.sink(run_body, run, m, openings, fixture)
        elif m.kind == "range":
            self.range(run_body, run, m, openings, fixture)
        elif m.kind == "dishwasher":
            self.dishwasher(run_body, run, m, openings, fixture)
        elif m.kind == "fridge":
            self.fridge(run_body, run, m, openings, fixture)
        else:
            raise ValueError(f"unknown module kind {m.kind!r}")
        if m.kind not in ("sink", "range", "fridge"):
            self.counter_slab(run_body, m.x, m.width, d)
        if m.wall == "cabinet":
            self.wall_cabinet(run_body, m, openings, fixture + "w")
        elif m.wall == "hood":
            self.hood(run_body, m)

    def wall_cabinet(self, run: Body, m: ModuleSpec, openings: list[float], fixture: str) -> None:
        self.carcass(
            run,
            m.x,
            m.width,
            WALL_BOTTOM,
            WALL_TOP,
            WALL_DEPTH,
            self.cabinet,
            shelf_z=_wall_shelf_z(),
            top=True,
        )
        height = WALL_TOP - WALL_BOTTOM - 0.004
        self.doors(
            run,
            m.x,
            m.width,
            m.doors,
            WALL_DEPTH,
            WALL_BOTTOM + 0.002,
            height,
            openings,
            fixture,
            handle_z=0.07,
        )

    def hood(self, run: Body, m: ModuleSpec) -> None:
        b = self.b
        cx = m.x + m.width / 2
        b.box(run, (m.width / 2, 0.25, 0.06), (cx, 0.25, WALL_BOTTOM + 0.16), material=self.metal)
        b.box(run, (0.15, 0.12, 0.4), (cx, 0.12, WALL_BOTTOM + 0.62), material=self.metal)

    def sink(
        self, run_body: Body, run: RunSpec, m: ModuleSpec, openings: list[float], fixture: str
    ) -> None:
        b = self.b
        d, x0, w = run.depth, m.x, m.width
        self.base_unit(run_body, m, d, openings, fixture, shelf=False)
        # counter with an opening: back strip, front strip, two side strips
        ow, y0, y1 = min(w - 0.16, 0.6), 0.16, d - 0.06
        ox0 = x0 + (w - ow) / 2
        zc = COUNTER_TOP - COUNTER / 2
        overhang = 0.02
        b.box(
            run_body, (w / 2, y0 / 2, COUNTER / 2), (x0 + w / 2, y0 / 2, zc), material=self.counter
        )
        front = d + overhang - y1
        b.box(
            run_body,
            (w / 2, front / 2, COUNTER / 2),
            (x0 + w / 2, y1 + front / 2, zc),
            material=self.counter,
        )
        side = (w - ow) / 2
        for x in (x0 + side / 2, x0 + w - side / 2):
            b.box(
                run_body,
                (side / 2, (y1 - y0) / 2, COUNTER / 2),
                (x, (y0 + y1) / 2, zc),
                material=self.counter,
            )
        # basin
        zb = COUNTER_TOP - BASIN_DEPTH
        cx, cy = ox0 + ow / 2, (y0 + y1) / 2
        b.box(run_body, (ow / 2, (y1 - y0) / 2, 0.004), (cx, cy, zb), material=self.metal)
        for s in (-1, 1):
            b.box(
                run_body,
                (0.004, (y1 - y0) / 2, BASIN_DEPTH / 2),
                (cx + s * ow / 2, cy, zb + BASIN_DEPTH / 2),
                material=self.metal,
            )
            b.box(
                run_body,
                (ow / 2, 0.004, BASIN_DEPTH / 2),
                (cx, cy + s * (y1 - y0) / 2, zb + BASIN_DEPTH / 2),
                material=self.metal,
            )
        self.faucet(run_body, (cx, y0 / 2 + 0.01), fixture)

    def faucet(self, run: Body, at: tuple[float, float], fixture: str) -> None:
        b = self.b
        x, y = at
        z = COUNTER_TOP
        if self.style.faucet == "lever":
            b.begin_area()
            b.cylinder(run, 0.024, 0.11, (x, y, z + 0.11), material=self.metal)
            b.cylinder(run, 0.012, 0.1, (x, y + 0.1, z + 0.21), axis="y", material=self.metal)
            b.cylinder(run, 0.013, 0.025, (x, y + 0.19, z + 0.185), material=self.metal)
            lever = run.add_body(pos=[x, y, z + 0.225])
            b.joint(lever, "hinge", (1, 0, 0), 0.5, 0.0)
            b.capsule(
                lever, 0.007, 0.04, (0, -0.04, 0.01), axis="y", material=self.metal, collision=PART
            )
            b.end_area("turn_water", fixture, "faucet")
            return
        b.cylinder(run, 0.02, 0.13, (x, y, z + 0.13), material=self.metal)
        b.cylinder(run, 0.011, 0.1, (x, y + 0.1, z + 0.25), axis="y", material=self.metal)
        for s in (-1, 1):
            handle = run.add_body(pos=[x + s * 0.12, y, z])
            b.joint(handle, "hinge", (0, 0, 1), s * 1.5, 0.0)
            b.begin_area()
            b.cylinder(handle, 0.016, 0.03, (0, 0, 0.03), material=self.metal, collision=PART)
            b.capsule(
                handle, 0.006, 0.035, (0, 0, 0.065), axis="x", material=self.metal, collision=PART
            )
            b.end_area("turn_water", fixture, "faucet_handle")

    def range(
        self, run_body: Body, run: RunSpec, m: ModuleSpec, openings: list[float], fixture: str
    ) -> None:
        b = self.b
        d, x0, w = run.depth, m.x, m.width
        top = COUNTER_TOP - COUNTER
        self.carcass(run_body, x0, w, 0.02, top, d, self.appliance)
        b.box(
            run_body,
            (w / 2, (d + 0.02) / 2, COUNTER / 2),
            (x0 + w / 2, (d + 0.02) / 2, COUNTER_TOP - COUNTER / 2),
            material=self.dark,
        )
        for i, (fx, fy) in enumerate(((0.27, 0.3), (0.73, 0.3), (0.27, 0.7), (0.73, 0.7))):
            b.cylinder(
                run_body,
                0.07 if i % 3 else 0.09,
                BURNER / 2,
                (x0 + fx * w, fy * d, COUNTER_TOP + BURNER / 2),
                material=self.metal,
            )
        # oven door, hinged at the bottom
        door_h = 0.58
        oven = run_body.add_body(pos=[x0 + w / 2, d - DOOR / 2, 0.12])
        b.joint(oven, "hinge", (1, 0, 0), FLAP_OPEN, openings.pop(0))
        b.box(
            oven,
            (w / 2 - 0.004, DOOR / 2, door_h / 2),
            (0, 0, door_h / 2),
            material=self.appliance,
            collision=PART,
        )
        b.box(
            oven,
            (w / 2 - 0.08, 0.002, door_h / 2 - 0.12),
            (0, DOOR / 2, door_h / 2 - 0.03),
            material=self.dark,
            collision=PART,
        )
        self.bar(oven, (0, DOOR / 2, door_h - 0.05), w - 0.12, "x", fixture, "oven_handle")
        # control panel with knobs
        panel_z = 0.12 + door_h + (top - 0.12 - door_h) / 2
        ph = (top - 0.12 - door_h) / 2
        b.box(run_body, (w / 2, 0.01, ph), (x0 + w / 2, d - 0.01, panel_z), material=self.appliance)
        knobs = list(m.knobs) + [0.0] * 4
        for i in range(4):
            kx = x0 + w * (0.15 + 0.7 * i / 3)
            knob = run_body.add_body(pos=[kx, d, panel_z])
            b.joint(knob, "hinge", (0, 1, 0), KNOB_TURN, knobs[i] / KNOB_TURN)
            b.begin_area()
            b.cylinder(
                knob, 0.02, 0.012, (0, 0.012, 0), axis="y", material=self.handle_mat, collision=PART
            )
            b.box(
                knob,
                (0.004, 0.006, 0.014),
                (0, 0.028, 0.004),
                material=self.handle_mat,
                collision=PART,
            )
            b.end_area("turn_fire", fixture, "stove_knob")

    def dishwasher(
        self, run_body: Body, run: RunSpec, m: ModuleSpec, openings: list[float], fixture: str
    ) -> None:
        b = self.b
        d, x0, w = run.depth, m.x, m.width
        top = COUNTER_TOP - COUNTER
        self.carcass(run_body, x0, w, 0.02, top, d, self.appliance)
        h = top - TOE - 0.01
        flap = run_body.add_body(pos=[x0 + w / 2, d - DOOR / 2, TOE])
        b.joint(flap, "hinge", (1, 0, 0), FLAP_OPEN, openings.pop(0))
        b.box(
            flap,
            (w / 2 - 0.004, DOOR / 2, h / 2),
            (0, 0, h / 2),
            material=self.appliance,
            collision=PART,
        )
        self.bar(flap, (0, DOOR / 2, h - 0.06), w - 0.16, "x", fixture, "dishwasher_handle")
        b.box(run_body, (w / 2, 0.01, TOE / 2), (x0 + w / 2, d - 0.07, TOE / 2), material=self.dark)

    def fridge(
        self, run_body: Body, run: RunSpec, m: ModuleSpec, openings: list[float], fixture: str
    ) -> None:
        b = self.b
        d, x0, w = run.depth + 0.08, m.x, m.width
        self.carcass(run_body, x0, w, 0.02, FRIDGE_HEIGHT, d, self.appliance, top=True, shelf_z=1.0)
        split = 1.22
        for z0, z1, handle_z in (
            (0.03, split, split - 0.35),
            (split + 0.01, FRIDGE_HEIGHT, split + 0.2),
        ):
            height = z1 - z0
            body = run_body.add_body(pos=[x0 + w - 0.002, d - DOOR / 2, z0 + height / 2])
            b.joint(body, "hinge", (0, 0, 1), -DOOR_OPEN, openings.pop(0))
            b.box(
                body,
                ((w - 0.004) / 2, DOOR / 2, height / 2 - 0.002),
                (-(w - 0.004) / 2, 0, 0),
                material=self.appliance,
                collision=PART,
            )
            length = 0.45 if height > 0.8 else 0.3
            self.bar(
                body,
                (-(w - 0.06), DOOR / 2, handle_z - z0 - height / 2),
                length,
                "z",
                fixture,
                "fridge_handle",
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
            b.joint(rocker, "hinge", (1, 0, 0), 0.3, dev.state / 0.3)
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
