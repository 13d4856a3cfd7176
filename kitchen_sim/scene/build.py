"""`SceneSpec` -> compiled MuJoCo `Scene`: room, runs of fixtures, furniture, wall devices,
objects and Baxter, attached together in one `MjSpec`."""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from kitchen_sim.robot.baxter import HeadCamera, baxter_spec
from kitchen_sim.scene.builder import (
    OBJECT,
    PART,
    ROBOT,
    STRUCTURE,
    VISUAL,
    Scene,
    SceneBuilder,
    yaw_quat,
)
from kitchen_sim.scene.fixtures import FixtureFactory
from kitchen_sim.scene.furniture import build_furniture
from kitchen_sim.scene.modules import build_module
from kitchen_sim.scene.objects import build_object
from kitchen_sim.scene.spec import SceneSpec, ShapeSpec

WALL = 0.1  # wall thickness, metres


@functools.lru_cache(maxsize=4)
def _robot(camera: HeadCamera) -> mujoco.MjSpec:
    return baxter_spec(camera, collide_with=STRUCTURE | PART | OBJECT | ROBOT)


CEILING = (0.93, 0.93, 0.91, 1.0)


def _room(b: SceneBuilder, spec: SceneSpec) -> None:
    w, d, h = spec.size
    style = spec.style
    p = style.palette
    world = b.spec.worldbody
    floor_texture = style.texture("floor")  # the library's, 2 tiles per metre, else builtin
    if style.floor_texture == "checker":
        floor = b.surface(floor_texture, p.floor, 2.0, checker=p.floor_alt, repeat=w * 2)
    else:
        speckle = 0.3 if style.floor_texture == "speckle" else 0.0
        floor = b.surface(floor_texture, p.floor, 2.0, speckle=speckle, repeat=w)
    b.box(world, (w / 2 + WALL, d / 2 + WALL, 0.05), (w / 2, d / 2, -0.05), material=floor)
    ceiling = b.material(CEILING)  # above the lamps, which hang 5 cm below it
    b.box(world, (w / 2 + WALL, d / 2 + WALL, 0.05), (w / 2, d / 2, h + 0.05), material=ceiling)
    wall = b.surface(style.texture("wall"), p.wall, 2.0)
    for x in (-WALL / 2, w + WALL / 2):
        b.box(world, (WALL / 2, d / 2, h / 2), (x, d / 2, h / 2), material=wall)
    for y in (-WALL / 2, d + WALL / 2):
        b.box(world, (w / 2, WALL / 2, h / 2), (w / 2, y, h / 2), material=wall)


_SHAPE_TYPES = {  # kind -> (geom type, how many of its size parameters MuJoCo reads)
    "box": (mujoco.mjtGeom.mjGEOM_BOX, 3),
    "sphere": (mujoco.mjtGeom.mjGEOM_SPHERE, 1),
    "cylinder": (mujoco.mjtGeom.mjGEOM_CYLINDER, 2),
    "capsule": (mujoco.mjtGeom.mjGEOM_CAPSULE, 2),
    "ellipsoid": (mujoco.mjtGeom.mjGEOM_ELLIPSOID, 3),
}


def _shape(b: SceneBuilder, shape: ShapeSpec) -> mujoco.MjsGeom:
    gtype, n = _SHAPE_TYPES[shape.kind]
    material = b.surface(shape.texture or None, shape.rgba, 4.0)
    return b.geom(
        b.spec.worldbody,
        gtype,
        shape.size[:n],
        shape.pos,
        quat=shape.quat,
        material=material,
        collision=VISUAL,
    )


def _lights(mj: mujoco.MjSpec, spec: SceneSpec) -> None:
    lighting = spec.lighting
    colour = kelvin_rgb(lighting.temperature_k) if lighting.temperature_k > 0 else None
    for light in spec.lights:
        diffuse = np.asarray(light.diffuse)
        if colour is not None:  # the lamp's level, in the temperature's colour
            diffuse = diffuse.mean() * colour
        mj.worldbody.add_light(
            pos=list(light.pos),
            dir=list(light.dir),
            diffuse=diffuse.tolist(),
            castshadow=light.castshadow,
            cutoff=75.0,
            exponent=2.0,
            specular=[lighting.specular] * 3,
        )
    mj.visual.headlight.ambient = [lighting.ambient] * 3
    mj.visual.headlight.diffuse = [0.25, 0.25, 0.25]
    mj.visual.headlight.specular = [0.0, 0.0, 0.0]
    mj.visual.map.znear = 0.01


def kelvin_rgb(kelvin: float) -> np.ndarray:
    """The colour of a black body at `kelvin` (1000 to 40000 K), as RGB with mean 1, by
    Tanner Helland's published curve fit to blackbody colours (about 6600 K is white)."""
    t = np.clip(kelvin, 1000.0, 40000.0) / 100.0
    if t <= 66:
        r, g = 255.0, 99.47 * np.log(t) - 161.12
        b = 0.0 if t <= 19 else 138.52 * np.log(t - 10) - 305.04
    else:
        r = 329.70 * (t - 60) ** -0.1332
        g = 288.12 * (t - 60) ** -0.0755
        b = 255.0
    rgb = np.clip([r, g, b], 1.0, 255.0)
    return rgb / rgb.mean()


def build(spec: SceneSpec) -> Scene:
    """Build and compile the scene described by `spec`.

    Returns:
        The compiled `Scene`; call `Scene.make_data()` for a `MjData` in its initial state.
    """
    mj = mujoco.MjSpec()
    mj.modelname = f"{spec.room}-{spec.seed}"
    mj.compiler.degree = False
    mj.option.timestep = 0.002
    b = SceneBuilder(mj)
    _room(b, spec)
    _lights(mj, spec)
    factory = FixtureFactory(b, spec.style)
    for i, run in enumerate(spec.runs):
        body = mj.worldbody.add_body(name=f"run{i}", pos=[*run.origin, 0.0], quat=yaw_quat(run.yaw))
        for j, module in enumerate(run.modules):
            build_module(factory, body, run, module, f"run{i}/{module.kind}{j}")
    for i, dev in enumerate(spec.devices):
        factory.device(mj.worldbody, dev, f"{dev.kind}{i}")
    for i, f in enumerate(spec.furniture):
        build_furniture(factory, mj.worldbody, f, f"{f.kind}{i}")
    for i, obj in enumerate(spec.objects):
        build_object(b, mj.worldbody, obj, f"{obj.kind}{i}")
    for i, shape in enumerate(spec.shapes):
        _shape(b, shape).name = f"shape{i}"
    robot = spec.robot
    frame = mj.worldbody.add_frame(pos=[*robot.pos, 0.0], quat=yaw_quat(robot.yaw))
    # attaching consumes a spec; the cached one is copied
    mj.attach(_robot(robot.camera).copy(), prefix="baxter/", frame=frame)
    model = mj.compile()
    return Scene(spec, model, tuple(b.areas), dict(b.joint_states), dict(b.doors))
