import math

import pytest
import trimesh

from kitchen_sim.scene import meshes


@pytest.mark.parametrize(
    "name", ["BOWL", "POT", "CUP", "MUG", "BOTTLE", "KETTLE", "BLENDER_JAR", "VASE"]
)
def test_revolved_profiles_are_closed_solids(name):
    v, f = meshes.revolve(getattr(meshes, name))
    mesh = trimesh.Trimesh(v, f)
    assert mesh.is_watertight and mesh.volume > 0
    assert v[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # base at z = 0


def test_vessels_are_open_at_the_top():
    v, f = meshes.revolve(meshes.BOWL)
    solid = trimesh.Trimesh(*meshes.revolve((*tuple(meshes.BOWL[:5]), (0.0, 0.1))))
    assert trimesh.Trimesh(v, f).volume < 0.3 * solid.volume


def test_torus_section_is_a_closed_arc():
    v, f = meshes.torus_section(0.03, 0.007, math.pi)
    mesh = trimesh.Trimesh(v, f)
    assert mesh.is_watertight and mesh.volume > 0
    # Pappus: the tube's cross-section (a 10-gon) times the arc length of its centre
    section = 10 / 2 * math.sin(2 * math.pi / 10) * 0.007**2
    assert mesh.volume == pytest.approx(section * 0.03 * math.pi, rel=0.02)
    assert v[:, 0].min() > -1e-9  # a half ring on the +x side
