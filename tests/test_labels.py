import dataclasses
from collections import Counter

import numpy as np
import pytest
from conftest import FAST

from kitchen_sim.labels import LabelParams, render_labelled
from kitchen_sim.ontology import CATEGORIES
from kitchen_sim.render import Renderer, RenderSettings
from kitchen_sim.scene.build import build
from kitchen_sim.scene.fixtures import module_surfaces
from kitchen_sim.scene.kitchen import sample_kitchen
from kitchen_sim.scene.sampling import to_world
from kitchen_sim.scene.spec import ObjectSpec, RobotPlacement, door_openings


def test_every_category_is_labelled_across_20_seeds(views):
    seen = Counter(lb.category_id for v in views.values() for lb in v.labels)
    missing = [c.name for c in CATEGORIES if not seen[c.id]]
    assert not missing, f"never labelled: {missing}"


def test_a_typical_view_holds_10_to_30_areas(views):
    counts = [len(v.labels) for v in views.values()]
    assert 10 <= np.median(counts) <= 30, counts


def test_boxes_lie_inside_the_image_and_are_well_formed(views):
    for v in views.values():
        for lb in v.labels:
            for box in (lb.bbox, lb.full_bbox):
                x0, y0, x1, y1 = box
                assert 0 <= x0 < x1 <= 640 and 0 <= y0 < y1 <= 480
            assert lb.pixels >= v.params.min_pixels
            assert v.params.min_visibility <= lb.visibility <= 1


def test_visible_box_of_an_unoccluded_part_matches_its_projection(views):
    checked = 0
    for v in views.values():
        for lb in v.labels:
            if lb.visibility >= 0.999 and not lb.truncated:
                assert np.abs(np.subtract(lb.bbox, lb.full_bbox)).max() <= 2.0, lb
                checked += 1
    assert checked > 50


def test_view_is_not_dominated_by_one_surface(views):
    for seed, v in views.items():
        _, counts = np.unique(v.frame.segmentation, return_counts=True)
        assert counts.max() / v.frame.segmentation.size < 0.6, seed


def test_same_seed_gives_identical_bytes_and_labels():
    def render():
        scene = build(sample_kitchen(11))
        with Renderer(scene.model, 200, 150, RenderSettings()) as r:
            return render_labelled(scene, scene.make_data(), r)

    a, b = render(), render()
    assert a.frame.rgb.tobytes() == b.frame.rgb.tobytes()
    assert a.labels == b.labels


def _cup_in_wall_cabinet(opening: float):
    """A straight kitchen with one cup on the lower shelf of the wall cabinet in front of
    Baxter, whose doors are shut (opening 0) or open."""
    spec = sample_kitchen(2, layout="straight")
    run = spec.runs[0]
    k, module = next(
        (i, m) for i, m in enumerate(run.modules) if m.wall == "cabinet" and m.kind == "cabinet"
    )
    shelf = next(s for s in module_surfaces(module, run) if s.kind == "shelf")
    x, y = to_world(run.origin, run.yaw, *shelf.centre)
    modules = list(run.modules)
    wall_doors = {name: opening for name in door_openings(module.doors, "wall_")}
    modules[k] = dataclasses.replace(module, openings=wall_doors)  # base doors shut
    run = dataclasses.replace(run, modules=tuple(modules))
    robot = RobotPlacement((x, y - 2.2), np.pi / 2, 0.0, spec.robot.camera)
    cup = ObjectSpec("cup", (x, y, shelf.z), 0.0, 1.0, (0.2, 0.35, 0.7, 1.0))
    spec = dataclasses.replace(spec, runs=(run,), objects=(cup,), furniture=(), robot=robot)
    scene = build(spec)
    with Renderer(scene.model, 320, 240, FAST) as r:
        view = render_labelled(scene, scene.make_data(), r)
    return [lb for lb in view.labels if lb.part == "cup"]


def test_an_area_behind_a_closed_door_is_not_labelled():
    seen = _cup_in_wall_cabinet(1.0)
    assert len(seen) == 1 and seen[0].visibility > 0.5
    assert _cup_in_wall_cabinet(0.0) == []


def test_thresholds_decide_what_is_labelled(views):
    v = views[0]
    scene_labels = v.labels
    assert all(lb.pixels >= 20 for lb in scene_labels)
    with pytest.raises(ValueError):
        LabelParams(min_pixels=0)
    with pytest.raises(ValueError):
        LabelParams(min_visibility=1.5)
