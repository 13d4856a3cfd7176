"""Baxter, built at first use from the `example-robot-data` package's `baxter_description`.

The package ships a URDF with COLLADA meshes, which MuJoCo cannot read. At first use each DAE
is split by material, decimated with trimesh and written as OBJ (one file per material, so
the red and black parts keep their colours) under the user's cache directory, keyed by the
package's version; the package's BSD licence is copied beside the derived files. Nothing
derived is committed to this repository.

The MJCF is assembled with `mujoco.MjSpec` from the URDF's kinematic tree, and adds what the
URDF lacks: a head camera that looks over the screen with a configurable downward pitch,
position actuators for `head_pan`, both 7-DoF arms and both grippers, the SRDF's
self-collision exclusions, and gravity compensation so the arms hold their pose.
"""

from __future__ import annotations

import functools
import importlib.metadata
import json
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import platformdirs

from kitchen_sim.camera import Intrinsics

PACKAGE = "example-robot-data"
_DESCRIPTION = "cmeel.prefix/share/example-robot-data/robots/baxter_description"
_CACHE_FORMAT = 2  # bump when the conversion changes
# Decimation: each material part keeps max(600, 1/30) of its faces, about 17k for the robot
# (the package's meshes hold 340k). The head camera sees little of its own robot, and every
# face costs CPU rendering time in every frame.
_MIN_FACES, _KEEP = 600, 1 / 30
ARM_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
SIDES = ("left", "right")

# Rest pose: arms lowered in front of the pedestal, grippers pointing down 0.6 m ahead of
# the base and 0.36 m above the floor, below the head camera's view and free of
# self-contact. The right arm mirrors the left.
_LEFT_HOME = {"s0": -0.6, "s1": 0.8, "e0": 0.0, "e1": 0.0, "w0": 0.0, "w1": 0.75, "w2": 0.0}
HOME_POSE: dict[str, dict[str, float]] = {
    "left": _LEFT_HOME,
    "right": {**_LEFT_HOME, "s0": -_LEFT_HOME["s0"]},
}
# Ready to reach: tips 0.36 m ahead, 0.31 m to each side, 1.13 m up, above counter height.
_LEFT_READY = {"s0": -0.6, "s1": -0.8, "e0": 0.0, "e1": 1.5, "w0": 0.0, "w1": 2.0, "w2": 0.0}
READY_POSE: dict[str, dict[str, float]] = {
    "left": _LEFT_READY,
    "right": {**_LEFT_READY, "s0": -_LEFT_READY["s0"]},
}
FINGER_MEET = 0.008  # metres each finger may close past the URDF's limit: the pads touch
GRIP_GAIN, GRIP_FORCE = 2000.0, 30.0  # N/m and N on the fingers (Baxter's gripper: ~35 N)
PEDESTAL_HEIGHT = 0.93  # base frame above the floor: the pedestal mesh reaches z = -0.924


@dataclass(frozen=True)
class HeadCamera:
    """Baxter's head camera, placed in front of the screen.

    Attributes:
        pitch_deg: downward tilt from the head's horizontal, degrees.
        fovy_deg: vertical field of view, degrees. With square pixels the intrinsics at
            width W and height H are fx = fy = (H / 2) / tan(fovy / 2), cx = W / 2, cy = H / 2
            (pixel-corner origin; see `kitchen_sim.camera`).
        forward: distance of the optical centre in front of the head_pan axis, metres. The
            URDF's camera frame sits behind the screen mesh, which would block the view.
        height: height of the optical centre above the head_pan joint, metres.
    """

    pitch_deg: float = 32.0
    fovy_deg: float = 58.0
    forward: float = 0.2
    height: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 < self.fovy_deg < 170.0:
            raise ValueError(f"fovy_deg must be in (0, 170), got {self.fovy_deg}")
        if not -89.0 < self.pitch_deg < 89.0:
            raise ValueError(f"pitch_deg must be in (-89, 89), got {self.pitch_deg}")

    def intrinsics(self, width: int, height: int) -> Intrinsics:
        """Its pinhole intrinsics for images of `width` x `height`."""
        return Intrinsics.from_fovy(self.fovy_deg, width, height)


@dataclass(frozen=True)
class MeshPart:
    """One material of one converted DAE: an OBJ file and its colour."""

    file: str
    rgba: tuple[float, float, float, float]


def description_dir() -> Path:
    """The installed `baxter_description` folder of `example-robot-data`."""
    try:
        dist = importlib.metadata.distribution(PACKAGE)
    except importlib.metadata.PackageNotFoundError as exc:
        raise RuntimeError(f"Baxter needs the {PACKAGE!r} package: pip install {PACKAGE}") from exc
    path = Path(str(dist.locate_file(_DESCRIPTION)))
    if not (path / "urdf" / "baxter.urdf").is_file():
        raise RuntimeError(f"{PACKAGE} {dist.version} has no baxter_description at {path}")
    return path


def cache_dir() -> Path:
    """Where converted meshes live: `$DFSU_KITCHEN_CACHE` or the user's cache directory."""
    root = os.environ.get("DFSU_KITCHEN_CACHE") or platformdirs.user_cache_dir("dfsu-kitchen")
    version = importlib.metadata.version(PACKAGE)
    return Path(root) / f"baxter-{version}-f{_CACHE_FORMAT}"


def _urdf_mesh_files(urdf: ET.Element) -> set[str]:
    return {m.get("filename", "") for m in urdf.iter("mesh")}


def _package_relative(filename: str) -> str:
    return filename.split("baxter_description/", 1)[1]


def _convert(src: Path, out: Path) -> list[dict[str, object]]:
    import trimesh

    scene = trimesh.load(src, force="scene")
    parts = []
    for i, part in enumerate(scene.dump()):  # type: ignore[attr-defined]
        # COLLADA gives a triangle soup: weld it first, or decimation tears it apart
        mesh = trimesh.Trimesh(part.vertices, part.faces)
        mesh.merge_vertices()
        target = max(_MIN_FACES, int(len(mesh.faces) * _KEEP))
        if len(mesh.faces) > target:
            mesh = mesh.simplify_quadric_decimation(face_count=target)
        colour = getattr(getattr(part.visual, "material", None), "main_color", None)
        rgba = (np.asarray(colour, float) / 255.0).tolist() if colour is not None else None
        name = f"{src.stem}_{i}.obj"
        trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(out / name)
        parts.append({"file": name, "rgba": rgba or [0.15, 0.15, 0.15, 1.0]})
    return parts


def ensure_meshes() -> dict[str, list[MeshPart]]:
    """Convert the URDF's DAE meshes once; return, per package-relative DAE path, its parts.

    The conversion writes into a temporary folder that is renamed into place, so an
    interrupted conversion never leaves a cache that looks complete.
    """
    target = cache_dir()
    index_file = target / "index.json"
    if not index_file.is_file():
        src = description_dir()
        urdf = ET.parse(src / "urdf" / "baxter.urdf").getroot()
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=target.name + ".", dir=target.parent))
        try:
            index = {
                rel: _convert(src / rel, tmp)
                for rel in sorted(_package_relative(f) for f in _urdf_mesh_files(urdf))
            }
            shutil.copy(src / "LICENSE", tmp / "LICENSE")
            (tmp / "index.json").write_text(json.dumps(index, indent=1))
            try:
                tmp.rename(target)
            except OSError:  # another process finished first: keep its copy
                if not index_file.is_file():
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    raw = json.loads(index_file.read_text())
    return {
        rel: [MeshPart(str(target / p["file"]), tuple(p["rgba"])) for p in parts]
        for rel, parts in raw.items()
    }


def _floats(text: str | None, default: str = "0 0 0") -> list[float]:
    return [float(v) for v in (text or default).split()]


def _origin(element: ET.Element) -> tuple[list[float], np.ndarray]:
    origin = element.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None)
    rpy = _floats(origin.get("rpy") if origin is not None else None)
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.array(rpy), "XYZ")  # URDF rpy: fixed axes x, y, z
    return xyz, quat


_COLLISION_PRIMITIVES = {
    "box": (mujoco.mjtGeom.mjGEOM_BOX, lambda a: [v / 2 for v in _floats(a["size"])]),
    "cylinder": (
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        lambda a: [float(a["radius"]), float(a["length"]) / 2, 0.0],
    ),
    "sphere": (mujoco.mjtGeom.mjGEOM_SPHERE, lambda a: [float(a["radius"]), 0.0, 0.0]),
}
VISUAL_GROUP = 2
COLLISION_GROUP = 3
ROBOT_COLLISION_BIT = 8  # see kitchen_sim.scene.collision


class _Builder:
    """Walks the URDF tree and adds bodies, joints and geoms to an `MjSpec`."""

    def __init__(
        self,
        spec: mujoco.MjSpec,
        urdf: ET.Element,
        meshes: dict[str, list[MeshPart]],
        collide_with: int,
    ) -> None:
        self.spec = spec
        self.links = {link.get("name"): link for link in urdf.findall("link")}
        self.children: dict[str, list[ET.Element]] = {}
        for joint in urdf.findall("joint"):
            parent = joint.find("parent")
            assert parent is not None, "URDF joints name their parent"
            self.children.setdefault(parent.get("link", ""), []).append(joint)
        self.meshes = meshes
        self.collide_with = collide_with
        self.mesh_names: dict[str, str] = {}

    def mesh(self, file: str) -> str:
        if file not in self.mesh_names:
            name = Path(file).stem
            # shell inertia: split, decimated parts are open surfaces; the URDF gives the mass
            self.spec.add_mesh(
                name=name, file=file, inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
            )
            self.mesh_names[file] = name
        return self.mesh_names[file]

    def link(self, body: mujoco.MjsBody, name: str) -> None:
        link = self.links[name]
        inertial = link.find("inertial")
        if inertial is not None:
            xyz, quat = _origin(inertial)
            i = inertial.find("inertia").attrib  # type: ignore[union-attr]
            body.mass = float(inertial.find("mass").get("value"))  # type: ignore[union-attr, arg-type]
            body.ipos, body.iquat = xyz, quat
            full = [float(i[k]) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]
            if min(full[:3]) > 0:
                body.fullinertia = full
            else:  # frames such as `right_gripper` carry an all-zero tensor
                body.inertia = [1e-8] * 3
            body.explicitinertial = True
        for visual in link.findall("visual"):
            self.visual(body, visual)
        for collision in link.findall("collision"):
            self.collision(body, collision)
        for joint in self.children.get(name, []):
            self.joint(body, joint)

    def visual(self, body: mujoco.MjsBody, visual: ET.Element) -> None:
        xyz, quat = _origin(visual)
        shape = next(iter(visual.find("geometry")))  # type: ignore[arg-type]
        if shape.tag != "mesh":
            return  # the URDF's primitive visuals are sensor stubs; skip them
        for part in self.meshes[_package_relative(shape.get("filename", ""))]:
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=self.mesh(part.file),
                pos=xyz,
                quat=quat,
                rgba=part.rgba,
                contype=0,
                conaffinity=0,
                group=VISUAL_GROUP,
                density=0,
            )

    def collision(self, body: mujoco.MjsBody, collision: ET.Element) -> None:
        xyz, quat = _origin(collision)
        shape = next(iter(collision.find("geometry")))  # type: ignore[arg-type]
        common = dict(
            pos=xyz,
            quat=quat,
            contype=ROBOT_COLLISION_BIT,
            conaffinity=self.collide_with,
            group=COLLISION_GROUP,
            density=0,
            rgba=[0.5, 0.5, 0.5, 0.3],
        )
        if shape.tag == "mesh":
            parts = self.meshes[_package_relative(shape.get("filename", ""))]
            for part in parts:
                body.add_geom(
                    type=mujoco.mjtGeom.mjGEOM_MESH, meshname=self.mesh(part.file), **common
                )
            return
        geom_type, size = _COLLISION_PRIMITIVES[shape.tag]
        dims = size(shape.attrib)
        if dims[0] <= 0.002 or (shape.tag == "sphere" and dims[0] > 0.2):
            return  # placeholder specks, and planning spheres that would swallow the head
        body.add_geom(type=geom_type, size=dims, **common)

    def joint(self, parent: mujoco.MjsBody, joint: ET.Element) -> None:
        child = joint.find("child").get("link")  # type: ignore[union-attr]
        xyz, quat = _origin(joint)
        body = parent.add_body(name=child, pos=xyz, quat=quat)
        kind = joint.get("type")
        if kind in ("revolute", "prismatic"):
            limit = joint.find("limit")
            lo, hi = float(limit.get("lower")), float(limit.get("upper"))  # type: ignore[union-attr, arg-type]
            body.add_joint(
                name=joint.get("name"),
                axis=_floats(joint.find("axis").get("xyz")),  # type: ignore[union-attr]
                type=mujoco.mjtJoint.mjJNT_HINGE
                if kind == "revolute"
                else mujoco.mjtJoint.mjJNT_SLIDE,
                range=[lo, hi],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                damping=2.0 if kind == "revolute" else 5.0,
                armature=0.01,
            )
        self.link(body, child)  # type: ignore[arg-type]


def _add_head_camera(head: mujoco.MjsBody, camera: HeadCamera) -> None:
    # MuJoCo cameras look along their -z with +y up. Pitch the optical axis down by p:
    # forward = (cos p, 0, -sin p) in the head frame, so z_cam = -forward, x_cam = -y_head.
    p = math.radians(camera.pitch_deg)
    axes = np.array(
        [[0.0, -1.0, 0.0], [math.sin(p), 0.0, math.cos(p)], [-math.cos(p), 0.0, math.sin(p)]]
    )  # rows: camera x, y, z in head frame
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, axes.T.flatten())
    head.add_camera(
        name="head_camera",
        pos=[camera.forward, 0.0, camera.height],
        quat=quat,
        fovy=camera.fovy_deg,
    )


def _gripper_joints(side: str) -> tuple[str, str]:
    s = side[0]
    return f"{s}_gripper_l_finger_joint", f"{s}_gripper_r_finger_joint"


@functools.lru_cache(maxsize=1)
def _urdf() -> ET.Element:
    return ET.parse(description_dir() / "urdf" / "baxter.urdf").getroot()


@functools.lru_cache(maxsize=1)
def _srdf_excludes() -> tuple[tuple[str, str], ...]:
    srdf = ET.parse(description_dir() / "srdf" / "baxter_manipulation.srdf").getroot()
    return tuple((d.get("link1", ""), d.get("link2", "")) for d in srdf.iter("disable_collisions"))


def baxter_spec(camera: HeadCamera = HeadCamera(), collide_with: int = 0xFF) -> mujoco.MjSpec:
    """A standalone MjSpec of Baxter on its pedestal, base frame at `PEDESTAL_HEIGHT`.

    Args:
        camera: the head camera's placement and field of view.
        collide_with: conaffinity bits of the robot's collision geoms.

    Returns:
        A spec whose root body is `base`; attach it into a scene with `MjSpec.attach`.
        Joint names are the URDF's (`head_pan`, `left_s0` ... `right_w2`, gripper fingers);
        actuators are named after their joints (`left_gripper` / `right_gripper` for hands).
        Site and geom `left_tip` / `right_tip` mark the point between each gripper's finger
        tips.
        The compiled model starts at joint zero; `apply_home` puts its data into `HOME_POSE`.
    """
    meshes = ensure_meshes()
    spec = mujoco.MjSpec()
    spec.modelname = "baxter"
    spec.compiler.degree = False
    root = spec.worldbody.add_body(name="base", pos=[0, 0, PEDESTAL_HEIGHT])
    builder = _Builder(spec, _urdf(), meshes, collide_with)
    builder.link(root, "base")
    _add_head_camera(spec.body("head"), camera)
    for side in SIDES:
        # the URDF's `<side>_gripper` frame sits between the finger tips: the arm's tip
        hand = spec.body(f"{side}_gripper")
        hand.add_site(name=f"{side}_tip", size=[0.008, 0, 0], rgba=[1, 0.5, 0, 1], group=4)
        hand.add_geom(
            name=f"{side}_tip",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.005, 0, 0],
            contype=0,
            conaffinity=0,
            group=4,
            density=0,
        )
    for body in spec.bodies:
        body.gravcomp = 1.0

    spec.add_actuator(
        name="head_pan",
        target="head_pan",
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        gainprm=[20.0] + [0] * 9,
        biasprm=[0, -20.0, -2.0] + [0] * 7,
        ctrlrange=[-1.3963, 1.3963],
        ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )
    for side in SIDES:
        for j in ARM_JOINTS:
            name = f"{side}_{j}"
            joint = spec.joint(name)
            kp = 300.0 if j[0] in "se" else 60.0
            spec.add_actuator(
                name=name,
                target=name,
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                gainprm=[kp] + [0] * 9,
                biasprm=[0, -kp, -0.1 * kp] + [0] * 7,
                ctrlrange=list(joint.range),
                ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            )
        lead, follow = _gripper_joints(side)
        # the URDF's fingers stop 16 mm apart: let them meet, so that the bars and stems of
        # handles (10-20 mm) can be held, as Baxter's narrower finger slots hold them
        spec.joint(lead).range = [-FINGER_MEET, spec.joint(lead).range[1]]
        spec.joint(follow).range = [spec.joint(follow).range[0], FINGER_MEET]
        spec.add_equality(
            type=mujoco.mjtEq.mjEQ_JOINT, name1=follow, name2=lead, data=[0, -1, 0, 0, 0] + [0] * 7
        )
        spec.add_actuator(
            name=f"{side}_gripper",
            target=lead,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            gainprm=[GRIP_GAIN] + [0] * 9,
            biasprm=[0, -GRIP_GAIN, -0.05 * GRIP_GAIN] + [0] * 7,
            forcerange=[-GRIP_FORCE, GRIP_FORCE],
            forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            ctrlrange=list(spec.joint(lead).range),
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
    for a, b in _srdf_excludes():
        if a in builder.links and b in builder.links:
            spec.add_exclude(bodyname1=a, bodyname2=b)
    return spec


def apply_home(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    prefix: str = "",
    pose: dict[str, dict[str, float]] = HOME_POSE,
) -> None:
    """Put the arms of `data` in `pose` (default `HOME_POSE`) and hold them there with their
    actuators.

    `model.qpos0` is left alone: MuJoCo measures hinge angles from it, so changing it would
    move the reference, not the arm.

    Args:
        prefix: the prefix Baxter was attached with (`"baxter/"` in scenes).
    """
    for side in SIDES:
        for j, value in pose[side].items():
            name = f"{prefix}{side}_{j}"
            adr = model.joint(name).qposadr[0]
            data.qpos[adr] = value
            data.ctrl[model.actuator(name).id] = value
