"""Counter-run modules, one builder per kind (`MODULES`): base cabinets, drawer stacks,
sinks with faucets, ranges with oven doors and stove knobs, dishwashers and fridges, with
the wall cabinet or hood above. Each takes the scene's `FixtureFactory` (materials, handles,
doors, drawers, carcasses) and builds into its run's body, in the run's local frame; doors
and drawers open as the module spec names them (`kitchen_sim.scene.spec.module_openings`).
"""

from __future__ import annotations

from collections.abc import Callable

from kitchen_sim.scene.builder import PART, TURNING, Body
from kitchen_sim.scene.fixtures import (
    BASIN_DEPTH,
    BURNER,
    COUNTER,
    COUNTER_TOP,
    DOOR,
    DOOR_OPEN,
    FLAP_OPEN,
    FRIDGE_HEIGHT,
    KNOB_TURN,
    TOE,
    WALL_BOTTOM,
    WALL_DEPTH,
    WALL_TOP,
    FixtureFactory,
    fitted_bar,
    wall_shelf_z,
)
from kitchen_sim.scene.spec import DRAWER_OPENINGS, ModuleSpec, RunSpec


def build_module(
    fx: FixtureFactory, run_body: Body, run: RunSpec, m: ModuleSpec, fixture: str
) -> None:
    """Build one module of a counter run and its wall unit."""
    MODULES[m.kind](fx, run_body, run, m, fixture)
    if m.kind not in ("sink", "range", "fridge"):
        fx.counter_slab(run_body, m.x, m.width, run.depth)
    if m.wall == "cabinet":
        wall_cabinet(fx, run_body, m, fixture + "w")
    elif m.wall == "hood":
        hood(fx, run_body, m)


def cabinet(fx: FixtureFactory, run_body: Body, run: RunSpec, m: ModuleSpec, fixture: str) -> None:
    fx.base_unit(run_body, m, run.depth, fixture, shelf=True)


def drawers(fx: FixtureFactory, run_body: Body, run: RunSpec, m: ModuleSpec, fixture: str) -> None:
    d = run.depth
    door_h = COUNTER_TOP - COUNTER - TOE - 0.02
    fx.base_box(run_body, m.x, m.width, d, shelf=False)
    z = COUNTER_TOP - COUNTER - 0.005
    for name, h in zip(DRAWER_OPENINGS, (0.2, 0.24, door_h - 0.45), strict=True):
        fx.drawer(run_body, m.x, m.width, z - h, h - 0.006, d, m.opening(name), fixture)
        z -= h


def wall_cabinet(fx: FixtureFactory, run: Body, m: ModuleSpec, fixture: str) -> None:
    fx.carcass(
        run,
        m.x,
        m.width,
        WALL_BOTTOM,
        WALL_TOP,
        WALL_DEPTH,
        fx.cabinet,
        shelf_z=wall_shelf_z(),
        top=True,
    )
    height = WALL_TOP - WALL_BOTTOM - 0.004
    fx.doors(
        run,
        m.x,
        m.width,
        m.doors,
        WALL_DEPTH,
        WALL_BOTTOM + 0.002,
        height,
        m.openings,
        fixture,
        handle_z=0.07,
        prefix="wall_",
    )


def hood(fx: FixtureFactory, run: Body, m: ModuleSpec) -> None:
    b = fx.b
    cx = m.x + m.width / 2
    b.box(run, (m.width / 2, 0.25, 0.06), (cx, 0.25, WALL_BOTTOM + 0.16), material=fx.metal)
    b.box(run, (0.15, 0.12, 0.4), (cx, 0.12, WALL_BOTTOM + 0.62), material=fx.metal)


def sink(fx: FixtureFactory, run_body: Body, run: RunSpec, m: ModuleSpec, fixture: str) -> None:
    b = fx.b
    d, x0, w = run.depth, m.x, m.width
    fx.base_unit(run_body, m, d, fixture, shelf=False)
    # counter with an opening: back strip, front strip, two side strips
    ow, y0, y1 = min(w - 0.16, 0.6), 0.16, d - 0.06
    ox0 = x0 + (w - ow) / 2
    zc = COUNTER_TOP - COUNTER / 2
    overhang = 0.02
    b.box(run_body, (w / 2, y0 / 2, COUNTER / 2), (x0 + w / 2, y0 / 2, zc), material=fx.counter)
    front = d + overhang - y1
    b.box(
        run_body,
        (w / 2, front / 2, COUNTER / 2),
        (x0 + w / 2, y1 + front / 2, zc),
        material=fx.counter,
    )
    side = (w - ow) / 2
    for x in (x0 + side / 2, x0 + w - side / 2):
        b.box(
            run_body,
            (side / 2, (y1 - y0) / 2, COUNTER / 2),
            (x, (y0 + y1) / 2, zc),
            material=fx.counter,
        )
    # basin
    zb = COUNTER_TOP - BASIN_DEPTH
    cx, cy = ox0 + ow / 2, (y0 + y1) / 2
    b.box(run_body, (ow / 2, (y1 - y0) / 2, 0.004), (cx, cy, zb), material=fx.metal)
    for s in (-1, 1):
        b.box(
            run_body,
            (0.004, (y1 - y0) / 2, BASIN_DEPTH / 2),
            (cx + s * ow / 2, cy, zb + BASIN_DEPTH / 2),
            material=fx.metal,
        )
        b.box(
            run_body,
            (ow / 2, 0.004, BASIN_DEPTH / 2),
            (cx, cy + s * (y1 - y0) / 2, zb + BASIN_DEPTH / 2),
            material=fx.metal,
        )
    faucet(fx, run_body, (cx, y0 / 2 + 0.01), fixture)


def faucet(fx: FixtureFactory, run: Body, at: tuple[float, float], fixture: str) -> None:
    b = fx.b
    x, y = at
    z = COUNTER_TOP
    if fx.style.faucet == "lever":
        b.begin_area()
        b.cylinder(run, 0.024, 0.11, (x, y, z + 0.11), material=fx.metal)
        b.cylinder(run, 0.012, 0.1, (x, y + 0.1, z + 0.21), axis="y", material=fx.metal)
        b.cylinder(run, 0.013, 0.025, (x, y + 0.19, z + 0.185), material=fx.metal)
        lever = run.add_body(pos=[x, y, z + 0.225])
        b.joint(lever, "hinge", (1, 0, 0), 0.5, 0.0, **TURNING)
        b.capsule(lever, 0.007, 0.04, (0, -0.04, 0.01), axis="y", material=fx.metal, collision=PART)
        b.end_area("turn_water", fixture, "faucet")
        return
    b.cylinder(run, 0.02, 0.13, (x, y, z + 0.13), material=fx.metal)
    b.cylinder(run, 0.011, 0.1, (x, y + 0.1, z + 0.25), axis="y", material=fx.metal)
    for s in (-1, 1):
        handle = run.add_body(pos=[x + s * 0.12, y, z])
        b.joint(handle, "hinge", (0, 0, 1), s * 1.5, 0.0, **TURNING)
        b.begin_area()
        b.cylinder(handle, 0.016, 0.03, (0, 0, 0.03), material=fx.metal, collision=PART)
        b.capsule(handle, 0.006, 0.035, (0, 0, 0.065), axis="x", material=fx.metal, collision=PART)
        b.end_area("turn_water", fixture, "faucet_handle")


def range_(fx: FixtureFactory, run_body: Body, run: RunSpec, m: ModuleSpec, fixture: str) -> None:
    b = fx.b
    d, x0, w = run.depth, m.x, m.width
    top = COUNTER_TOP - COUNTER
    fx.carcass(run_body, x0, w, 0.02, top, d, fx.appliance)
    b.box(
        run_body,
        (w / 2, (d + 0.02) / 2, COUNTER / 2),
        (x0 + w / 2, (d + 0.02) / 2, COUNTER_TOP - COUNTER / 2),
        material=fx.dark,
    )
    for i, (u, v) in enumerate(((0.27, 0.3), (0.73, 0.3), (0.27, 0.7), (0.73, 0.7))):
        b.cylinder(
            run_body,
            0.07 if i % 3 else 0.09,
            BURNER / 2,
            (x0 + u * w, v * d, COUNTER_TOP + BURNER / 2),
            material=fx.metal,
        )
    # oven door, hinged at the bottom
    door_h = 0.58
    oven = _flap(fx, run_body, m, d, 0.12, door_h, "oven_door")
    b.box(
        oven,
        (w / 2 - 0.08, 0.002, door_h / 2 - 0.12),
        (0, DOOR / 2, door_h / 2 - 0.03),
        material=fx.dark,
        collision=PART,
    )
    fx.bar(oven, (0, DOOR / 2, door_h - 0.05), w - 0.12, "x", fixture, "oven_handle")
    # control panel with knobs
    panel_z = 0.12 + door_h + (top - 0.12 - door_h) / 2
    ph = (top - 0.12 - door_h) / 2
    b.box(run_body, (w / 2, 0.01, ph), (x0 + w / 2, d - 0.01, panel_z), material=fx.appliance)
    knobs = list(m.knobs) + [0.0] * 4
    for i in range(4):
        kx = x0 + w * (0.15 + 0.7 * i / 3)
        knob = run_body.add_body(pos=[kx, d, panel_z])
        b.joint(knob, "hinge", (0, 1, 0), KNOB_TURN, knobs[i] / KNOB_TURN, **TURNING)
        b.begin_area()
        b.cylinder(
            knob, 0.02, 0.012, (0, 0.012, 0), axis="y", material=fx.handle_mat, collision=PART
        )
        b.box(
            knob,
            (0.004, 0.006, 0.014),
            (0, 0.028, 0.004),
            material=fx.handle_mat,
            collision=PART,
        )
        b.end_area("turn_fire", fixture, "stove_knob")


def _flap(
    fx: FixtureFactory, run_body: Body, m: ModuleSpec, d: float, z0: float, h: float, name: str
) -> Body:
    """A door hinged along its bottom edge (oven, dishwasher), open as `m` names it."""
    body = run_body.add_body(pos=[m.x + m.width / 2, d - DOOR / 2, z0])
    fx.b.joint(body, "hinge", (1, 0, 0), FLAP_OPEN, m.opening(name), door=True)
    fx.b.box(
        body,
        (m.width / 2 - 0.004, DOOR / 2, h / 2),
        (0, 0, h / 2),
        material=fx.appliance,
        collision=PART,
    )
    return body


def dishwasher(
    fx: FixtureFactory, run_body: Body, run: RunSpec, m: ModuleSpec, fixture: str
) -> None:
    b = fx.b
    d, x0, w = run.depth, m.x, m.width
    top = COUNTER_TOP - COUNTER
    fx.carcass(run_body, x0, w, 0.02, top, d, fx.appliance)
    h = top - TOE - 0.01
    flap = _flap(fx, run_body, m, d, TOE, h, "door")
    fx.bar(flap, (0, DOOR / 2, h - 0.06), w - 0.16, "x", fixture, "dishwasher_handle")
    b.box(run_body, (w / 2, 0.01, TOE / 2), (x0 + w / 2, d - 0.07, TOE / 2), material=fx.dark)


def fridge(fx: FixtureFactory, run_body: Body, run: RunSpec, m: ModuleSpec, fixture: str) -> None:
    b = fx.b
    d, x0, w = run.depth + 0.08, m.x, m.width
    fx.carcass(run_body, x0, w, 0.02, FRIDGE_HEIGHT, d, fx.appliance, top=True, shelf_z=1.0)
    split = 1.22
    for name, z0, z1, handle_z in (
        ("fridge_door", 0.03, split, split - 0.35),
        ("freezer_door", split + 0.01, FRIDGE_HEIGHT, split + 0.2),
    ):
        height = z1 - z0
        body = run_body.add_body(pos=[x0 + w - 0.002, d - DOOR / 2, z0 + height / 2])
        b.joint(body, "hinge", (0, 0, 1), -DOOR_OPEN, m.opening(name), door=True)
        b.box(
            body,
            ((w - 0.004) / 2, DOOR / 2, height / 2 - 0.002),
            (-(w - 0.004) / 2, 0, 0),
            material=fx.appliance,
            collision=PART,
        )
        z = handle_z - z0 - height / 2
        usual = 0.45 if height > 0.8 else 0.3
        room = height / 2 - abs(z) - 0.02  # half the longest bar the door holds there
        length = fitted_bar(usual * fx.style.hardware.fridge_pull, usual, room)
        fx.bar(
            body,
            (-(w - 0.06), DOOR / 2, z),
            length,
            "z",
            fixture,
            "fridge_handle",
        )


ModuleBuilder = Callable[[FixtureFactory, Body, RunSpec, ModuleSpec, str], None]
MODULES: dict[str, ModuleBuilder] = {
    "cabinet": cabinet,
    "drawers": drawers,
    "sink": sink,
    "range": range_,
    "dishwasher": dishwasher,
    "fridge": fridge,
}
