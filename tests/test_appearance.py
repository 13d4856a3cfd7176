"""The asset library and textured scenes."""

import dataclasses
import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from PIL import Image

from kitchen_sim.labels import LabelParams, render_labelled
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
