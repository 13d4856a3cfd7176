"""Meshes that primitives cannot make: revolved profiles and torus sections, via trimesh.

All functions return `(vertices [N, 3] float, faces [M, 3] int)` in metres, z up, with the
object's base at z = 0 where it has one. Results are cached: scenes reuse a few shapes many
times with different scales, which MuJoCo applies itself.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import trimesh

Mesh = tuple[np.ndarray, np.ndarray]


def _arrays(mesh: trimesh.Trimesh) -> Mesh:
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int32)
    v.setflags(write=False)
    f.setflags(write=False)
    return v, f


def revolve(profile: tuple[tuple[float, float], ...], sections: int = 24) -> Mesh:
    """Revolve a closed (radius, z) outline about the z axis.

    The outline runs from the axis (radius 0) out and back to the axis, so the solid is closed.
    """
    return _revolve(tuple((float(r), float(z)) for r, z in profile), sections)


@functools.lru_cache(maxsize=64)
def _revolve(profile: tuple[tuple[float, float], ...], sections: int) -> Mesh:
    mesh = trimesh.creation.revolve(np.array(profile), sections=sections)
    mesh.merge_vertices()
    return _arrays(mesh)


def shell_profile(
    outer: tuple[tuple[float, float], ...], wall: float
) -> tuple[tuple[float, float], ...]:
    """A vessel outline: `outer` (radius, z) from the bottom centre up to the rim, plus an
    inner surface `wall` inside it, so bowls and cups are open at the top."""
    inner = [(max(r - wall, 0.0), z + wall) for r, z in reversed(outer[1:])]
    inner[0] = (inner[0][0], outer[-1][1])  # the rim is flat
    inner[-1] = (0.0, outer[0][1] + wall)
    return (*outer, *inner)


@functools.lru_cache(maxsize=32)
def torus_section(
    major: float, minor: float, angle: float = math.pi, arc_steps: int = 16, tube_steps: int = 10
) -> Mesh:
    """Part of a torus in the x-z plane, centred on the origin, from -angle/2 to +angle/2
    about the +x direction, with capped ends: handles of mugs, kettles and doors."""
    arc = np.linspace(-angle / 2, angle / 2, arc_steps + 1)
    tube = np.linspace(0, 2 * math.pi, tube_steps, endpoint=False)
    a, t = np.meshgrid(arc, tube, indexing="ij")
    radius = major + minor * np.cos(t)
    verts = np.stack([radius * np.cos(a), minor * np.sin(t), radius * np.sin(a)], axis=-1)
    verts = verts.reshape(-1, 3)
    faces = []
    for i in range(arc_steps):
        for j in range(tube_steps):
            p = i * tube_steps + j
            q = i * tube_steps + (j + 1) % tube_steps
            # counter-clockwise seen from outside the tube, as the caps are
            faces += [[p, q, p + tube_steps], [q, q + tube_steps, p + tube_steps]]
    # caps: fans around the tube's centre at both ends
    ends: list[list[float]] = []
    for i, sign in ((0, -1), (arc_steps, 1)):
        centre = len(verts) + len(ends)
        ends.append([major * math.cos(arc[i]), 0.0, major * math.sin(arc[i])])
        for j in range(tube_steps):
            p, q = i * tube_steps + j, i * tube_steps + (j + 1) % tube_steps
            faces.append([centre, q, p] if sign < 0 else [centre, p, q])
    mesh = trimesh.Trimesh(np.vstack([verts, ends]), np.array(faces), process=True)
    return _arrays(mesh)


# Profiles, (radius, z), unit-ish sizes that objects scale.
BOWL = shell_profile(((0.0, 0.0), (0.06, 0.0), (0.11, 0.03), (0.15, 0.09), (0.16, 0.10)), 0.006)
POT = shell_profile(((0.0, 0.0), (0.12, 0.0), (0.125, 0.005), (0.125, 0.16)), 0.005)
CUP = shell_profile(((0.0, 0.0), (0.03, 0.0), (0.04, 0.10)), 0.004)
MUG = shell_profile(((0.0, 0.0), (0.04, 0.0), (0.04, 0.095)), 0.004)
BOTTLE = (
    (0.0, 0.0),
    (0.035, 0.0),
    (0.037, 0.005),
    (0.037, 0.17),
    (0.02, 0.22),
    (0.013, 0.24),
    (0.013, 0.27),
    (0.0, 0.27),
)
KETTLE = (
    (0.0, 0.0),
    (0.08, 0.0),
    (0.095, 0.04),
    (0.09, 0.12),
    (0.06, 0.17),
    (0.03, 0.19),
    (0.0, 0.19),
)
BLENDER_JAR = ((0.0, 0.0), (0.05, 0.0), (0.075, 0.22), (0.075, 0.24), (0.0, 0.24))
SHADE = ((0.0, 0.0), (0.2, 0.0), (0.13, 0.22), (0.0, 0.22))
# a cabinet knob of radius 1: a flared foot, a waist, a domed cap; 1.6 deep
MUSHROOM_KNOB = (
    (0.0, 0.0),
    (0.6, 0.0),
    (0.35, 0.35),
    (0.45, 0.7),
    (0.9, 0.95),
    (1.0, 1.2),
    (0.9, 1.45),
    (0.5, 1.57),
    (0.0, 1.6),
)
VASE = ((0.0, 0.0), (0.05, 0.0), (0.07, 0.08), (0.04, 0.2), (0.05, 0.25), (0.0, 0.25))
