"""The small vocabulary every fixture and object is built from.

`SceneBuilder` wraps an `MjSpec` and adds geoms with consistent collision bits, visual
groups and materials, and records which geoms form each functional area. The result of a
build is a `Scene`: the compiled model, its areas, and the initial joint states.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, TypeAlias, TypedDict

import mujoco
import numpy as np

from kitchen_sim.ontology import category
from kitchen_sim.scene import meshes
from kitchen_sim.scene.spec import RGBA, SceneSpec, View
from kitchen_sim.scene.styles import texture_file

WHITE: RGBA = (1.0, 1.0, 1.0, 1.0)  # a textured surface shows its texture's own colours

# Collision bits: structure and articulated parts never collide with each other (a door
# touching its carcass would fight its hinge); objects and the robot collide with all.
STRUCTURE, PART, OBJECT, ROBOT = 1, 2, 4, 8
VISUAL = 0  # drawn, never touched (distractor shapes)
CONAFFINITY = {
    VISUAL: 0,
    STRUCTURE: OBJECT | ROBOT,
    PART: OBJECT | ROBOT,
    OBJECT: STRUCTURE | PART | OBJECT | ROBOT,
}


class JointFeel(TypedDict):
    """How a joint resists a hand (`SceneBuilder.joint`'s keywords)."""

    friction: float
    damping: float


# Knobs, faucet levers and switch rockers turn at a finger's touch (N m of friction, N m s
# of damping); doors and drawers keep the builder's heavier defaults
TURNING: JointFeel = {"friction": 0.05, "damping": 0.02}
# Visual groups: functional areas are drawn in group 1 so that labels can render them alone.
GROUP_SCENE, GROUP_AREA = 0, 1

Geom: TypeAlias = mujoco.MjsGeom
Body: TypeAlias = mujoco.MjsBody


@dataclass(frozen=True)
class FunctionalArea:
    """One labelled functional area: a set of geoms with one category.

    Attributes:
        instance_id: unique within the scene, from 1.
        category_id: 1..11 (see `kitchen_sim.ontology`).
        fixture: the fixture or object it belongs to, e.g. "run0/range1".
        part: what it is, e.g. "oven_handle", "knob", "mug".
        geoms: geom names in the compiled model.
    """

    instance_id: int
    category_id: int
    fixture: str
    part: str
    geoms: tuple[str, ...]


@dataclass(eq=False)
class Scene:
    """A compiled scene.

    Attributes:
        spec: what it was built from.
        model: the compiled MuJoCo model.
        areas: functional areas, in instance-id order.
        joint_states: initial qpos of articulated joints by name (doors, drawers, knobs...).
        doors: the fully open qpos of every door, drawer, flap and leaf, by joint name (what
            another view of the scene may leave ajar: `sampling.draw_view`).
        camera: name of the robot's head camera in the model.
    """

    spec: SceneSpec
    model: mujoco.MjModel
    areas: tuple[FunctionalArea, ...]
    joint_states: dict[str, float] = field(default_factory=dict)
    doors: dict[str, float] = field(default_factory=dict)
    camera: str = "baxter/head_camera"

    def __post_init__(self) -> None:
        self._root = self.model.body("baxter/base").id
        # where the spec placed Baxter, as compiled (a view moves it; `reset` puts it back)
        self._placed = (
            self.model.body_pos[self._root].copy(),
            self.model.body_quat[self._root].copy(),
        )

    def reset(self, data: mujoco.MjData, view: View | None = None) -> None:
        """Reset `data` to the scene's initial state: robot at home, articulations as
        sampled; or as `view` has them (Baxter's base moved in the model, its head turned,
        the joints at the view's states)."""
        from kitchen_sim.robot.baxter import apply_home

        head_pan, joint_states = self.spec.robot.head_pan, self.joint_states
        pos, quat = self._placed
        if view is not None:
            head_pan, joint_states = view.head_pan, view.joint_states
            pos = np.array([*view.pos, pos[2]])
            quat = np.array(yaw_quat(view.yaw))
        self.model.body_pos[self._root] = pos
        self.model.body_quat[self._root] = quat
        mujoco.mj_resetData(self.model, data)
        apply_home(self.model, data, prefix="baxter/")
        pan = self.model.joint("baxter/head_pan").qposadr[0]
        data.qpos[pan] = head_pan
        data.ctrl[self.model.actuator("baxter/head_pan").id] = head_pan
        for name, value in joint_states.items():
            data.qpos[self.model.joint(name).qposadr[0]] = value
        mujoco.mj_forward(self.model, data)

    def make_data(self) -> mujoco.MjData:
        data = mujoco.MjData(self.model)
        self.reset(data)
        return data


def yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def axis_quat(axis: str) -> list[float]:
    """Quaternion turning a primitive's local z axis (cylinders, capsules) onto `axis`."""
    h = math.sqrt(0.5)
    return {"x": [h, 0.0, h, 0.0], "y": [h, -h, 0.0, 0.0], "z": [1.0, 0.0, 0.0, 0.0]}[axis]


class SceneBuilder:
    """Adds geoms, bodies, joints and areas to one `MjSpec`."""

    def __init__(self, spec: mujoco.MjSpec) -> None:
        self.spec = spec
        self.areas: list[FunctionalArea] = []
        self.joint_states: dict[str, float] = {}
        self.doors: dict[str, float] = {}
        self._materials: dict[tuple, str] = {}
        self._meshes: dict[tuple, str] = {}
        self._names: dict[str, int] = {}
        self._area_geoms: list[str] | None = None

    # -- naming -------------------------------------------------------------------------
    def unique(self, stem: str) -> str:
        n = self._names.get(stem, 0)
        self._names[stem] = n + 1
        return f"{stem}{n}"

    # -- materials and meshes -----------------------------------------------------------
    def material(
        self,
        rgba: RGBA,
        *,
        speckle: float = 0.0,
        checker: RGBA | None = None,
        reflectance: float = 0.0,
        repeat: float = 1.0,
        texture: str | None = None,
    ) -> str:
        """A named material for `rgba`, with an optional builtin texture or a texture of the
        library (`texture`, a name in `styles.textures()`; its own colours show, times
        `rgba`, with `repeat` tiles per metre). Memoised."""
        key = (
            tuple(round(c, 4) for c in rgba),
            round(speckle, 3),
            checker and tuple(round(c, 4) for c in checker),
            reflectance,
            repeat,
            texture,
        )
        if key in self._materials:
            return self._materials[key]
        name = f"mat{len(self._materials)}"
        if texture is not None:
            image, texture = texture, f"tex{len(self._materials)}"
            self.spec.add_texture(
                name=texture, type=mujoco.mjtTexture.mjTEXTURE_2D, file=str(texture_file(image))
            )
        elif speckle > 0 or checker is not None:
            texture = f"tex{len(self._materials)}"
            dark = checker or (*tuple(0.6 * c for c in rgba[:3]), 1.0)
            self.spec.add_texture(
                name=texture,
                type=mujoco.mjtTexture.mjTEXTURE_2D,
                builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER
                if checker
                else mujoco.mjtBuiltin.mjBUILTIN_FLAT,
                rgb1=list(rgba[:3]),
                rgb2=list(dark[:3]),
                width=256,
                height=256,
                mark=mujoco.mjtMark.mjMARK_RANDOM if speckle > 0 else mujoco.mjtMark.mjMARK_NONE,
                markrgb=list(dark[:3]),
                random=speckle,
            )
        mat = self.spec.add_material(
            name=name,
            rgba=list(rgba),
            reflectance=reflectance,
            texrepeat=[repeat, repeat],
            texuniform=bool(texture),
        )
        if texture:
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture
        self._materials[key] = name
        return name

    def surface(
        self, texture: str | None, rgba: RGBA, tiles_per_metre: float, **kwargs: Any
    ) -> str:
        """A surface's material: the library `texture` where there is one (its own colours,
        `tiles_per_metre`, `kwargs`' reflectance), else `rgba` with `kwargs`."""
        if texture is None:
            return self.material(rgba, **kwargs)
        reflectance = kwargs.get("reflectance", 0.0)
        return self.material(
            WHITE, texture=texture, repeat=tiles_per_metre, reflectance=reflectance
        )

    def mesh(self, key: tuple, data: meshes.Mesh, scale: Sequence[float] = (1, 1, 1)) -> str:
        full = (key, tuple(round(s, 5) for s in scale))
        if full not in self._meshes:
            name = f"mesh{len(self._meshes)}"
            verts, faces = data
            self.spec.add_mesh(
                name=name,
                uservert=verts.flatten().tolist(),
                userface=faces.flatten().tolist(),
                scale=list(scale),
            )
            self._meshes[full] = name
        return self._meshes[full]

    # -- areas --------------------------------------------------------------------------
    def begin_area(self) -> None:
        """Geoms added until `end_area` form one functional area."""
        self._area_geoms = []

    def end_area(self, category_name: str, fixture: str, part: str) -> None:
        geoms = tuple(self._area_geoms or ())
        self._area_geoms = None
        if not geoms:
            raise ValueError(f"area {part!r} of {fixture!r} has no geoms")
        self.areas.append(
            FunctionalArea(len(self.areas) + 1, category(category_name).id, fixture, part, geoms)
        )

    # -- geoms --------------------------------------------------------------------------
    def geom(
        self,
        body: Body,
        gtype: mujoco.mjtGeom,
        size: Sequence[float],
        pos: Sequence[float] = (0, 0, 0),
        *,
        rgba: RGBA | None = None,
        material: str = "",
        quat: Sequence[float] | None = None,
        meshname: str = "",
        collision: int = STRUCTURE,
        density: float = 500.0,
    ) -> Geom:
        """Add a geom; inside `begin_area`/`end_area` it joins that area."""
        in_area = self._area_geoms is not None
        kwargs: dict = dict(
            type=gtype,
            size=list(size) + [0.0] * (3 - len(size)),
            pos=list(pos),
            contype=collision,
            conaffinity=CONAFFINITY[collision],
            group=GROUP_AREA if in_area else GROUP_SCENE,
            density=density,
        )
        if in_area:
            kwargs["name"] = self.unique("area_geom")
        if quat is not None:
            kwargs["quat"] = list(quat)
        if meshname:
            kwargs["meshname"] = meshname
        if material:
            kwargs["material"] = material
        elif rgba is not None:
            kwargs["rgba"] = list(rgba)
        g = body.add_geom(**kwargs)
        if self._area_geoms is not None:
            self._area_geoms.append(kwargs["name"])
        return g

    def box(
        self, body: Body, half: Sequence[float], pos: Sequence[float] = (0, 0, 0), **kw
    ) -> Geom:
        return self.geom(body, mujoco.mjtGeom.mjGEOM_BOX, half, pos, **kw)

    def cylinder(
        self,
        body: Body,
        radius: float,
        half_len: float,
        pos: Sequence[float] = (0, 0, 0),
        axis: str = "z",
        **kw,
    ) -> Geom:
        return self._axial(body, mujoco.mjtGeom.mjGEOM_CYLINDER, radius, half_len, pos, axis, kw)

    def capsule(
        self,
        body: Body,
        radius: float,
        half_len: float,
        pos: Sequence[float] = (0, 0, 0),
        axis: str = "z",
        **kw,
    ) -> Geom:
        return self._axial(body, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, half_len, pos, axis, kw)

    def _axial(
        self,
        body: Body,
        gtype: mujoco.mjtGeom,
        radius: float,
        half_len: float,
        pos: Sequence[float],
        axis: str,
        kw: dict,
    ) -> Geom:
        """A cylinder or capsule along `axis` ("x", "y" or "z"), unless `quat` is given."""
        quat = kw.pop("quat", None) or axis_quat(axis)
        return self.geom(body, gtype, (radius, half_len), pos, quat=quat, **kw)

    def sphere(self, body: Body, radius: float, pos: Sequence[float] = (0, 0, 0), **kw) -> Geom:
        return self.geom(body, mujoco.mjtGeom.mjGEOM_SPHERE, (radius,), pos, **kw)

    def mesh_geom(
        self,
        body: Body,
        key: tuple,
        data: meshes.Mesh,
        scale: Sequence[float] = (1, 1, 1),
        pos: Sequence[float] = (0, 0, 0),
        **kw,
    ) -> Geom:
        return self.geom(
            body, mujoco.mjtGeom.mjGEOM_MESH, (), pos, meshname=self.mesh(key, data, scale), **kw
        )

    # -- joints -------------------------------------------------------------------------
    def joint(
        self,
        body: Body,
        kind: str,
        axis: Sequence[float],
        open_to: float,
        opening: float = 0.0,
        *,
        damping: float = 1.0,
        friction: float = 0.5,
        pos: Sequence[float] = (0, 0, 0),
        door: bool = False,
    ) -> str:
        """Add a hinge or slide joint, closed at 0 and fully open at `open_to` (rad or m),
        held by friction at `opening * open_to`; a `door` (a door, drawer, flap or leaf) is
        recorded in `doors`.

        Returns:
            The joint's name; a non-zero initial value is recorded in `joint_states`.
        """
        name = self.unique(kind)
        body.add_joint(
            name=name,
            pos=list(pos),
            axis=list(axis),
            type=mujoco.mjtJoint.mjJNT_HINGE if kind == "hinge" else mujoco.mjtJoint.mjJNT_SLIDE,
            range=sorted([0.0, open_to]),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=damping,
            frictionloss=friction,
            armature=0.01,
        )
        value = float(np.clip(opening, 0.0, 1.0)) * open_to
        if value != 0.0:
            self.joint_states[name] = value
        if door:
            self.doors[name] = open_to
        return name
