import dataclasses
import json

import mujoco
import numpy as np
import pytest
from conftest import kitchen

from kitchen_sim.scene import sample_scene
from kitchen_sim.scene.build import build
from kitchen_sim.scene.builder import OBJECT
from kitchen_sim.scene.kitchen import LAYOUTS, sample_kitchen
from kitchen_sim.scene.spec import SceneSpec


def _penetration(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Deepest contact penetration (m, >= 0) involving an object."""
    worst = 0.0
    for c in data.contact[: data.ncon]:
        if (model.geom_contype[c.geom1] | model.geom_contype[c.geom2]) & OBJECT:
            worst = max(worst, -c.dist)
    return worst


@pytest.mark.parametrize("seed", range(10))
def test_scene_compiles_steps_cleanly_and_objects_rest(seed):
    scene = kitchen(seed)
    model = scene.model
    data = scene.make_data()
    assert _penetration(model, data) < 1e-3, "objects must be placed at rest, not inside"
    free = [
        b
        for b in range(model.nbody)
        if model.body_jntnum[b]
        and model.jnt_type[model.body_jntadr[b]] == mujoco.mjtJoint.mjJNT_FREE
    ]
    assert free, "kitchens have movable objects"
    start = data.xpos[free].copy()
    for _ in range(round(0.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert _penetration(model, data) < 2e-3
    assert np.linalg.norm(data.xpos[free] - start, axis=1).max() < 0.01  # nothing falls


@pytest.mark.parametrize("layout", LAYOUTS)
def test_every_layout_builds_with_labelled_areas(layout):
    scene = build(sample_kitchen(7, layout=layout))
    assert scene.spec.layout == layout
    cats = {a.category_id for a in scene.areas}
    assert {3, 4} <= cats  # every kitchen has a stove and a sink


def test_specs_are_seeded():
    assert sample_kitchen(3) == sample_kitchen(3)
    assert sample_kitchen(3) != sample_kitchen(4)


def test_spec_survives_json():
    spec = sample_kitchen(5)
    again = SceneSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    assert again == spec


def test_articulations_follow_the_spec():
    spec = sample_kitchen(0)
    scene = build(spec)
    data = scene.make_data()
    assert scene.joint_states, "seed 0 has open doors or drawers"
    for name, value in scene.joint_states.items():
        assert data.qpos[scene.model.joint(name).qposadr[0]] == pytest.approx(value)
    closed = dataclasses.replace(
        spec,
        runs=tuple(
            dataclasses.replace(
                r, modules=tuple(dataclasses.replace(m, openings={}, knobs=()) for m in r.modules)
            )
            for r in spec.runs
        ),
    )
    assert not {
        k: v
        for k, v in build(closed).joint_states.items()
        if not k.startswith("hinge") or abs(v) > 0.31
    }  # only switch rockers remain


def test_unknown_room_and_layout():
    with pytest.raises(ValueError, match="expected one of: kitchen"):
        sample_scene("moon", 0)
    with pytest.raises(ValueError, match="unknown layout"):
        sample_kitchen(0, layout="circular")


def test_doors_and_drawers_open_by_name():
    from kitchen_sim.scene.spec import ModuleSpec, module_openings

    spec = sample_kitchen(0)
    modules = [m for r in spec.runs for m in r.modules]
    for m in modules:  # every door and drawer is named in the spec, in build order
        assert tuple(m.openings) == module_openings(m.kind, m.doors, m.wall)
    names = {n for m in modules for n in m.openings}
    assert {"drawer_top", "oven_door", "wall_door_left"} & names
    # one named door open: exactly its hinge moves, whichever position it has
    cab = next(m for m in modules if m.kind == "cabinet" and m.wall == "cabinet")
    wall_door = module_openings(cab.kind, cab.doors, cab.wall)[-1]
    only = dataclasses.replace(cab, openings={wall_door: 1.0})
    assert only.opening(wall_door) == 1.0 and only.opening("door") == 0.0
    # a spec written before openings had names (a list in build order) still reads
    old = ModuleSpec("drawers", 0.0, 0.6, 1, "cabinet", (0.0, 0.5, 0.0, 0.25))
    assert old.openings == {
        "drawer_top": 0.0,
        "drawer_middle": 0.5,
        "drawer_bottom": 0.0,
        "wall_door": 0.25,
    }
    with pytest.raises(ValueError, match="no door or drawer named \\['lid'\\]"):
        ModuleSpec("range", 0.0, 0.6, openings={"lid": 1.0})
    with pytest.raises(ValueError, match="unknown module kind"):
        ModuleSpec("oven", 0.0, 0.6)
