"""The asset library and textured scenes."""

import dataclasses
import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from PIL import Image

from kitchen_sim.labels import LabelParams, geom_surface_points, render_labelled
from kitchen_sim.render import FAST_RENDER, Renderer
from kitchen_sim.scene.build import build
from kitchen_sim.scene.kitchen import sample_kitchen
from kitchen_sim.scene.spec import Randomization, SceneSpec
from kitchen_sim.scene.styles import (
    ASSETS,
    PALETTES,
    ROLES,
    role_textures,
    texture_file,
    textures,
)

TEXTURED = Randomization(texture_probability=1.0)


def test_the_committed_library_is_what_its_script_makes(tmp_path):
    subprocess.run(
        [sys.executable, str(ASSETS / "make_textures.py"), "--out", str(tmp_path)],
        check=True,
        capture_output=True,
    )
    made = json.loads((tmp_path / "textures.json").read_text())
    assert made == json.loads((ASSETS / "textures.json").read_text())
    for row in made:
        again = np.asarray(Image.open(tmp_path / row["file"]))
        assert np.array_equal(again, np.asarray(Image.open(ASSETS / row["file"]))), row["name"]
    families = {row["family"] for row in made}
    assert families >= {"wood", "granite", "marble", "tiles", "brushed_metal", "fabric", "noisy"}
    size = sum(f.stat().st_size for f in (ASSETS / "textures").glob("*.png"))
    assert size < 4 * 2**20  # small enough to commit


def test_textures_tile_seamlessly():
    for name in ("wood-0", "granite-1", "brushed_metal-0"):
        rgb = np.asarray(Image.open(texture_file(name)), dtype=np.float64)
        across_seam = np.abs(rgb[:, 0] - rgb[:, -1]).mean()
        inside = np.abs(rgb[:, 1:] - rgb[:, :-1]).mean()
        assert across_seam < 2.5 * inside + 2, name


def test_every_role_draws_from_known_textures():
    table = role_textures()
    assert set(table) == set(ROLES) and all(table[r] for r in ROLES)
    assert all(n in textures() for names in table.values() for n in names)
    with pytest.raises(KeyError, match="wood-0"):
        texture_file("velvet")
    assert len(PALETTES) == 10 and PALETTES[0].name == "white-shaker"


def test_textures_change_appearance_not_the_room_or_its_labels():
    plain, textured = sample_kitchen(3), sample_kitchen(3, rand=TEXTURED)
    assert plain.style.textures == () and {r for r, _ in textured.style.textures} == set(ROLES)
    assert dataclasses.replace(textured, style=plain.style) == plain  # same room
    assert SceneSpec.from_dict(json.loads(json.dumps(textured.to_dict()))) == textured
    half = sample_kitchen(3, rand=Randomization(texture_probability=0.5)).style.textures
    assert 0 < len(half) < len(ROLES)
    views = []
    for spec in (plain, textured):
        scene = build(spec)
        data = scene.make_data()
        mujoco.mj_forward(scene.model, data)
        with Renderer(scene.model, 160, 120, FAST_RENDER) as renderer:
            views.append(render_labelled(scene, data, renderer, LabelParams()))
    assert build(textured).model.ntex > build(plain).model.ntex
    assert np.abs(views[0].frame.rgb.astype(int) - views[1].frame.rgb).mean() > 5
    boxes = [[(lb.category_id, lb.bbox) for lb in v.labels] for v in views]
    assert boxes[0] == boxes[1] and boxes[0]


def test_sensor_effects_are_drawn_recorded_and_leave_the_room_alone():
    from kitchen_sim.dataset import TRANSFER, override

    rand = override(Randomization(), TRANSFER)
    plain, noisy = sample_kitchen(5), sample_kitchen(5, rand=rand)
    assert plain.sensor.identity and not noisy.sensor.identity
    assert dataclasses.replace(noisy, style=plain.style, sensor=plain.sensor) == plain
    assert 40 <= noisy.sensor.jpeg_quality <= 95 and -1 <= noisy.sensor.exposure_stops <= 0.7
    assert np.mean(noisy.sensor.white_balance) == pytest.approx(1.0)
    again = SceneSpec.from_dict(json.loads(json.dumps(noisy.to_dict())))
    assert again == noisy
    old = plain.to_dict()
    del old["sensor"]  # a dataset written before the camera effects
    assert SceneSpec.from_dict(old) == plain


def test_sensor_effects_change_pixels_as_a_camera_would():
    from kitchen_sim.scene.spec import SensorSpec
    from kitchen_sim.sensor import apply

    rng = np.random.default_rng(0)
    ramp = np.add.outer(np.arange(60), np.arange(80)) % 200 + 20
    checks = 30 * (np.add.outer(np.arange(60) // 4, np.arange(80) // 4) % 2)  # edges to blur
    rgb = (ramp + checks).astype(np.uint8)
    rgb = np.repeat(rgb[..., None], 3, axis=2)
    assert apply(rgb, SensorSpec(), rng) is rgb

    def mean(**kw):
        out = apply(rgb, SensorSpec(**kw), np.random.default_rng(1))
        assert out.shape == rgb.shape and out.dtype == np.uint8
        return out.astype(float)

    assert mean(exposure_stops=0.5).mean() > rgb.mean() + 20
    warm = mean(white_balance=(1.2, 1.0, 0.8))
    assert warm[..., 0].mean() > rgb.mean() > warm[..., 2].mean()
    noisy = mean(noise_std=8.0)
    assert 6 < (noisy - rgb).std() < 10
    blurred = mean(blur_sigma=1.5)
    assert (
        np.abs(np.diff(blurred, axis=1)).mean() < np.abs(np.diff(rgb.astype(float), axis=1)).mean()
    )
    assert 0 < np.abs(mean(jpeg_quality=20) - rgb).mean() < 10
    assert np.array_equal(mean(noise_std=8.0), noisy)  # the same generator, the same noise


def test_lighting_knobs_warm_the_room_and_leave_it_alone():
    from kitchen_sim.scene.build import kelvin_rgb

    warm_rand = Randomization(light_temperature_k=(2700.0, 2700.0), ambient=(0.1, 0.5))
    plain, warm = sample_kitchen(2), sample_kitchen(2, rand=warm_rand)
    assert warm.lighting.temperature_k == 2700 and 0.1 <= warm.lighting.ambient <= 0.5
    assert dataclasses.replace(warm, lighting=plain.lighting) == plain
    assert SceneSpec.from_dict(json.loads(json.dumps(warm.to_dict()))) == warm
    red, _, blue = kelvin_rgb(2700)
    assert red > 1 > blue and np.allclose(kelvin_rgb(6600), 1, atol=0.03)
    means = []
    for spec in (plain, dataclasses.replace(plain, lighting=warm.lighting)):
        scene = build(spec)
        data = scene.make_data()
        mujoco.mj_forward(scene.model, data)
        with Renderer(scene.model, 96, 72, FAST_RENDER) as renderer:
            means.append(renderer.rgb(data, scene.camera).reshape(-1, 3).mean(axis=0))
    assert means[1][0] / means[1][2] > 1.1 * means[0][0] / means[0][2]


def test_distractor_shapes_are_drawn_without_physics_and_hide_what_they_cover():
    from kitchen_sim.scene.spec import SHAPES

    shaped = sample_kitchen(4, rand=Randomization(shapes=(12, 12)))
    plain = sample_kitchen(4)
    assert plain.shapes == () and len(shaped.shapes) == 12
    assert dataclasses.replace(shaped, shapes=()) == plain  # same room
    assert SceneSpec.from_dict(json.loads(json.dumps(shaped.to_dict()))) == shaped
    assert {s.texture != "" for s in shaped.shapes} == {True, False}
    assert all(s.kind in SHAPES for s in shaped.shapes)
    robot = np.array(shaped.robot.pos)
    assert all(np.hypot(*(np.array(s.pos[:2]) - robot)) >= 0.9 for s in shaped.shapes)
    # every kind builds, and none touches anything
    one_of_each = tuple(
        dataclasses.replace(shaped.shapes[0], kind=kind, pos=(1.0 + i * 0.3, 1.0, 1.0))
        for i, kind in enumerate(SHAPES)
    )
    scenes = [build(plain), build(dataclasses.replace(plain, shapes=one_of_each))]
    assert scenes[1].model.ngeom == scenes[0].model.ngeom + len(SHAPES)
    model = scenes[1].model
    added = [model.geom(f"shape{i}").id for i in range(len(SHAPES))]
    assert not model.geom_contype[added].any() and not model.geom_conaffinity[added].any()
    assert sorted(model.geom_type[added]) == sorted(set(model.geom_type[added]))  # 5 kinds
    # a shape in front of the camera hides areas: the labels follow what is visible
    from kitchen_sim.camera import camera_pose

    scene = scenes[0]
    data = scene.make_data()
    mujoco.mj_forward(scene.model, data)
    pose = camera_pose(scene.model, data, scene.camera)
    ahead = tuple(float(v) for v in pose.position + 1.0 * pose.rotation[:, 2])
    screen = dataclasses.replace(one_of_each[0], pos=ahead, size=(0.2, 0.2, 0.2))
    pixels = []
    for spec in (plain, dataclasses.replace(plain, shapes=(screen,))):
        scene = build(spec)
        data = scene.make_data()
        mujoco.mj_forward(scene.model, data)
        with Renderer(scene.model, 160, 120, FAST_RENDER) as renderer:
            pixels.append(sum(lb.pixels for lb in render_labelled(scene, data, renderer).labels))
    assert pixels[1] < pixels[0]


def test_photo_views_take_their_camera_ranges_from_the_scene_seeds_own_stream():
    from kitchen_sim.dataset import split
    from kitchen_sim.scene.spec import PHOTO_VIEW

    train = split("kitchen-train")
    overrides = [("photo_view_probability", 0.5)]
    specs = [train.sample(0, i, overrides) for i in range(40)]
    plain = [train.sample(0, i) for i in range(40)]
    photo = [
        i
        for i, s in enumerate(specs)
        if not train.close(i) and s.robot.camera.pitch_deg < 17.0  # below the default's range
    ]
    lo, hi = PHOTO_VIEW["camera_pitch_deg"]
    assert 5 <= len(photo) <= 22 and not any(train.close(i) for i in photo)
    assert all(lo <= specs[i].robot.camera.pitch_deg <= hi for i in photo)
    others = [i for i in range(40) if specs[i].robot != plain[i].robot]
    assert set(others) <= set(photo)  # only photo views move the camera
    # the same kitchen: a photo view moves the robot and what is sampled after it
    for i in range(40):
        assert (specs[i].layout, specs[i].size, specs[i].runs) == (
            plain[i].layout,
            plain[i].size,
            plain[i].runs,
        )
    info = train.randomization_info(overrides)
    assert info["photo_view"] == PHOTO_VIEW and "photo_view" not in train.randomization_info()
    # never behind the back wall, however far back a view stands
    assert all(s.robot.pos[1] >= 0.0 for s in specs)


def test_a_share_of_the_images_take_the_overrides_and_the_others_are_the_splits_own():
    from kitchen_sim.dataset import TRANSFER, split

    train = split("kitchen-train")
    overrides = (*TRANSFER, ("photo_view_probability", 0.5), ("shapes", (4, 10)))

    def specs(*args):
        return [json.dumps(train.sample(0, i, *args).to_dict()) for i in range(40)]

    plain, full, mixed = specs(), specs(overrides), specs(overrides, 0.5)
    # every image changes under the overrides
    assert all(p != f for p, f in zip(plain, full, strict=True))
    taken = [m == f for m, f in zip(mixed, full, strict=True)]
    assert all(m == (f if t else p) for m, p, f, t in zip(mixed, plain, full, taken, strict=True))
    assert 12 <= sum(taken) <= 28
    assert specs(overrides, 1.0) == full and specs(overrides, 0.0) == plain
    # a larger share keeps the images a smaller one randomised
    assert all(m == f for m, f, t in zip(specs(overrides, 0.8), full, taken, strict=True) if t)
    assert train.randomization_info(overrides, 0.5)["overrides_share"] == 0.5


def test_the_room_has_a_ceiling_that_level_views_see():
    spec = sample_kitchen(6)
    level = dataclasses.replace(
        spec,
        robot=dataclasses.replace(
            spec.robot, camera=dataclasses.replace(spec.robot.camera, pitch_deg=-20.0)
        ),
    )
    scene = build(level)
    data = scene.make_data()
    mujoco.mj_forward(scene.model, data)
    with Renderer(scene.model, 96, 72, FAST_RENDER) as renderer:
        top = renderer.rgb(data, scene.camera)[:8]
    assert top.mean() > 40  # the ceiling, not the black of empty space


def test_kitchens_may_have_a_door_to_the_next_room_on_a_free_wall():
    rand = Randomization(room_door_probability=1.0)
    for layout in ("straight", "L", "galley", "island"):
        plain = sample_kitchen(8, layout=layout)
        with_door = sample_kitchen(8, layout=layout, rand=rand)
        doors = [f for f in with_door.furniture if f.kind == "door"]
        assert len(doors) == 1 and doors[0].variant in ("knob", "lever"), layout
        x, y = doors[0].pos
        w, d, _ = with_door.size
        assert (y == pytest.approx(d)) if layout == "galley" else (x == pytest.approx(w))
        assert with_door.runs == plain.runs and with_door.robot == plain.robot
        assert SceneSpec.from_dict(json.loads(json.dumps(with_door.to_dict()))) == with_door
    assert not [f for f in sample_kitchen(8, layout="U", rand=rand).furniture if f.kind == "door"]
    scene = build(sample_kitchen(8, layout="galley", rand=rand))
    handles = [a for a in scene.areas if a.fixture.startswith("door")]
    assert len(handles) == 1 and handles[0].category_id in (1, 2)


def _extent_in_body(model: mujoco.MjModel, geom: int) -> tuple[np.ndarray, np.ndarray]:
    """A box or cylinder geom's centre and half-extents in its body's frame."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.geom_quat[geom])
    size = model.geom_size[geom]
    half = size if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX else size[[0, 0, 1]]
    return model.geom_pos[geom], np.abs(rot.reshape(3, 3)) @ half


def test_handle_hardware_comes_from_its_own_stream_and_fits_its_fronts():
    from kitchen_sim.scene.spec import Hardware
    from kitchen_sim.scene.styles import finishes

    rand = Randomization(hardware_probability=1.0)
    seed = next(s for s in range(40) if sample_kitchen(s).style.handle == "bar")
    plain, varied = sample_kitchen(seed), sample_kitchen(seed, rand=rand)
    assert plain.style.hardware == Hardware() and varied.style.hardware != Hardware()
    assert dataclasses.replace(varied, style=plain.style) == plain  # same room
    assert SceneSpec.from_dict(json.loads(json.dumps(varied.to_dict()))) == varied
    old = plain.to_dict()
    del old["style"]["hardware"]  # a dataset written before handle shapes were drawn
    assert SceneSpec.from_dict(old) == plain
    long = Hardware(
        pull_length=0.34,
        square=True,
        backplate=True,
        fridge_pull=2.0,
        door_axis="x",
        finish="brass",
    )
    halves, across = {}, {}
    for hardware in (Hardware(), long):
        spec = dataclasses.replace(plain, style=dataclasses.replace(plain.style, hardware=hardware))
        scene = build(spec)
        model = scene.model
        bars = [a for a in scene.areas if a.part in ("bar_handle", "fridge_handle")]
        assert bars
        halves[hardware] = []
        for area in bars:
            ids = [model.geom(name).id for name in area.geoms]
            assert len(ids) == 3 + hardware.backplate  # bar, two standoffs (, backplate)
            body = model.geom_bodyid[ids[0]]
            front = int(np.flatnonzero(model.geom_bodyid == body)[0])  # the door or drawer
            (p, half), (q, room) = _extent_in_body(model, ids[0]), _extent_in_body(model, front)
            for axis in (0, 2):  # along the front: the bar stays on it
                assert abs(p[axis] - q[axis]) + half[axis] <= room[axis] + 1e-9, area
            halves[hardware].append(max(half[0], half[2]))
            hinged = model.jnt_type[model.body_jntadr[body]] == mujoco.mjtJoint.mjJNT_HINGE
            if area.part == "bar_handle" and hinged:  # a cabinet door's
                across.setdefault(hardware, []).append(half[0] > half[2])
            colour = model.mat_rgba[model.geom_matid[ids[0]]][:3]
            assert (hardware.finish is None) != np.allclose(colour, finishes()["brass"][:3])
    assert min(halves[long]) >= min(halves[Hardware()])
    assert max(halves[long]) > max(halves[Hardware()]) + 0.05
    assert not any(across[Hardware()]) and all(across[long])
    gold = dataclasses.replace(plain.style, hardware=Hardware(finish="gold"))
    with pytest.raises(KeyError, match="unknown handle finish 'gold'; expected one of"):
        build(dataclasses.replace(plain, style=gold))


@pytest.mark.parametrize("door_axis", ["z", "x"])
def test_bow_pulls_arc_from_their_fronts(door_axis):
    from kitchen_sim.scene.spec import Hardware

    seed = next(s for s in range(40) if sample_kitchen(s).style.handle == "bar")
    plain = sample_kitchen(seed)
    hardware = Hardware(bow=True, standoff=0.03, pull_radius=0.005, door_axis=door_axis)
    scene = build(
        dataclasses.replace(plain, style=dataclasses.replace(plain.style, hardware=hardware))
    )
    model = scene.model
    pulls = [a for a in scene.areas if a.part == "bar_handle"]
    assert pulls
    for area in pulls:
        (grip,) = [model.geom(name).id for name in area.geoms]  # one arc, no standoffs
        assert model.geom_type[grip] == mujoco.mjtGeom.mjGEOM_MESH
        verts, face = _mesh_on_front(model, grip)
        body = model.geom_bodyid[grip]
        out = verts[:, 1] - face
        assert out.max() == pytest.approx(0.03 + 0.005, abs=1e-3)  # the middle stands off
        assert out.min() == pytest.approx(-0.005, abs=2e-3)  # the ends meet the front
        drawer = model.jnt_type[model.body_jntadr[body]] == mujoco.mjtJoint.mjJNT_SLIDE
        across = drawer or door_axis == "x"
        along, thick = np.ptp(verts[:, [0, 2]], axis=0)[:: 1 if across else -1]
        assert along >= 0.14 - 1e-3 and thick <= 0.011  # a 14 cm arc, 1 cm thick


def _mesh_on_front(model: mujoco.MjModel, geom: int) -> tuple[np.ndarray, float]:
    """A mesh geom's vertices in its body's frame, and the y of the face of the front (the
    body's first geom, a door or drawer) it is fixed to."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.geom_quat[geom])
    verts = geom_surface_points(model, geom) @ rot.reshape(3, 3).T + model.geom_pos[geom]
    front = int(np.flatnonzero(model.geom_bodyid == model.geom_bodyid[geom])[0])
    return verts, float(model.geom_pos[front][1] + model.geom_size[front][1])


def test_mushroom_knobs_stand_on_their_fronts():
    from kitchen_sim.scene.spec import Hardware

    seed = next(s for s in range(40) if sample_kitchen(s).style.handle == "knob")
    plain = sample_kitchen(seed)
    hardware = Hardware(mushroom=True, knob_radius=0.015)
    scene = build(
        dataclasses.replace(plain, style=dataclasses.replace(plain.style, hardware=hardware))
    )
    knobs = [a for a in scene.areas if a.part == "knob"]
    assert knobs
    for area in knobs:
        (knob,) = [scene.model.geom(name).id for name in area.geoms]  # one mesh, no stem
        verts, face = _mesh_on_front(scene.model, knob)
        assert (verts[:, 1] - face).min() == pytest.approx(0.0, abs=1e-4)  # its foot
        assert (verts[:, 1] - face).max() == pytest.approx(1.6 * 0.015, abs=1e-4)
        assert np.ptp(verts[:, [0, 2]], axis=0) == pytest.approx([0.03, 0.03], abs=1e-3)
