import mujoco
import pytest
from conftest import FAST

from kitchen_sim.labels import render_labelled
from kitchen_sim.render import Renderer
from kitchen_sim.scene import ROOMS
from kitchen_sim.scene.build import build
from kitchen_sim.scene.rooms import INDOOR_ROOMS

SEEDS = range(10)


@pytest.fixture(scope="module", params=sorted(INDOOR_ROOMS))
def room_views(request):
    """Ten scenes of one indoor room family, stepped 0.5 s, then labelled at 320x240."""
    out = []
    for seed in SEEDS:
        scene = build(ROOMS[request.param](seed))
        data = scene.make_data()
        with Renderer(scene.model, 320, 240, FAST) as renderer:
            view = render_labelled(scene, data, renderer)
        for _ in range(round(0.5 / scene.model.opt.timestep)):
            mujoco.mj_step(scene.model, data)
        out.append((scene, data, view))
    return request.param, out


def test_indoor_scenes_step_without_warnings(room_views):
    room, views = room_views
    for scene, data, _ in views:
        assert scene.spec.room == room
        assert [w.number for w in data.warning] == [0] * len(data.warning), scene.spec.seed


def test_every_room_family_yields_six_categories(room_views):
    room, views = room_views
    seen = {lb.category_id for _, _, view in views for lb in view.labels}
    assert len(seen) >= 6, (room, sorted(seen))
    assert all(view.labels for _, _, view in views), "every view shows something to act on"


def test_distractors_are_never_labelled(room_views):
    _, views = room_views
    for _, _, view in views:
        assert not {lb.part for lb in view.labels} & {"book", "vase", "lamp", "plant"}
    distractors = [
        o for scene, _, _ in views for o in scene.spec.objects if o.kind in ("book", "vase")
    ]
    assert distractors, "rooms hold distractors, realistic hard negatives"
