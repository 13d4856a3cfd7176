import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pycocotools.coco import COCO

from kitchen_sim import dataset
from kitchen_sim.camera import camera_pose
from kitchen_sim.cli import main
from kitchen_sim.generate import (
    ADDED_FIELDS,
    PROGRESS,
    GenerateConfig,
    GenerateError,
    generate,
)
from kitchen_sim.labels import LabelParams
from kitchen_sim.render import RenderSettings
from kitchen_sim.scene.spec import CLOSE_VIEW

TINY = dict(width=96, height=72, render=RenderSettings(shadow_size=256, multisamples=0))
CONFIG = GenerateConfig("kitchen-train", num_images=6, seed=3, **TINY)


def _files(folder: Path) -> dict[str, bytes]:
    names = ["annotations.json", "manifest.jsonl", *(f"images/{i:06d}.png" for i in range(6))]
    return {n: (folder / n).read_bytes() for n in names}


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    report = generate(out, CONFIG, workers=1, progress=False)
    assert report.complete and report.generated == 6
    return out


def test_dataset_loads_in_pycocotools_and_matches_its_manifest(reference):
    coco = COCO(str(reference / "annotations.json"))
    rows = dataset.read_manifest(reference)
    assert len(coco.getImgIds()) == len(rows) == 6
    for row in rows:
        image = coco.loadImgs(row["image_id"])[0]
        assert image["file_name"] == row["file_name"] and (reference / row["file_name"]).is_file()
        assert row["split"] == "kitchen-train" and row["scene"]["seed"] == row["seed"]
        assert "view" not in row  # one view per scene: each image its own kitchen, as before
    assert len({row["seed"] for row in rows}) == 6
    anns = coco.loadAnns(coco.getAnnIds())
    assert anns and all("visibility" in a and "full_bbox" in a for a in anns)
    assert sorted(a["id"] for a in anns) == list(range(1, len(anns) + 1))
    assert not (reference / PROGRESS).exists()


def test_two_workers_write_the_same_bytes(reference, tmp_path):
    generate(tmp_path, CONFIG, workers=2, progress=False)
    assert _files(tmp_path) == _files(reference)


def test_ray_backend_writes_the_same_bytes(reference, tmp_path):
    pytest.importorskip("ray")
    generate(tmp_path, CONFIG, workers=2, backend="ray", progress=False)
    assert _files(tmp_path) == _files(reference)


def test_killed_run_resumes_to_the_same_dataset(reference, tmp_path, capsys):
    out = tmp_path / "killed"
    args = [
        "generate",
        "--split",
        "kitchen-train",
        "--num-images",
        "6",
        "--seed",
        "3",
        "--width",
        "96",
        "--height",
        "72",
        "--shadow-size",
        "256",
        "--multisamples",
        "0",
        "--out",
        str(out),
        "--quiet",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "kitchen_sim.cli", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 120
    while len(list((out / PROGRESS).glob("0*.json"))) < 2:
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "annotations.json").exists()  # an unfinished dataset never looks done
    done = len(list((out / PROGRESS).glob("0*.json")))
    assert 2 <= done < 6
    older = tmp_path / "older"  # as if started by a version that drew other scenes
    shutil.copytree(out, older)
    first = min((older / PROGRESS).glob("0*.json"))
    part = json.loads(first.read_text())
    part["manifest"]["scene"]["style"]["handle"] = "other"
    first.write_text(json.dumps(part))
    assert main([*args[:-2], str(older), "--resume", "--quiet"]) == 2
    assert f"draws image {int(first.stem)}'s scene differently" in capsys.readouterr().err
    assert main([*args[:-1], "--resume", "--quiet"]) == 0
    assert _files(out) == _files(reference)


def test_output_folder_safety(reference, tmp_path, capsys):
    with pytest.raises(GenerateError, match="not empty"):
        generate(reference, CONFIG, progress=False)
    other = GenerateConfig("kitchen-train", num_images=5, seed=3, **TINY)
    with pytest.raises(GenerateError, match="other arguments"):
        generate(reference, other, resume=True, progress=False)
    report = generate(reference, CONFIG, resume=True, progress=False)
    assert report.complete and report.generated == 0
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    assert (
        main(
            [
                "generate",
                "--split",
                "kitchen-train",
                "--num-images",
                "2",
                "--out",
                str(foreign),
                "--overwrite",
                "--quiet",
            ]
        )
        == 2
    )
    assert "refusing to overwrite" in capsys.readouterr().err
    assert (foreign / "thesis.tex").read_text() == "precious"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--split", "kitchen-val", "--num-images", "2"], "unknown split"),
        (["--split", "kitchen-train", "--num-images", "-1"], "positive integer"),
        (["--split", "kitchen-train", "--num-images", "2", "--workers", "0"], "positive integer"),
        (["--split", "kitchen-train", "--num-images", "2", "--backend", "spark"], "invalid choice"),
        (["--split", "kitchen-train", "--randomize", "texture_probability=2"], "in [0, 1]"),
        (["--split", "kitchen-train", "--randomize", "gloss=0.5"], "unknown randomization knob"),
        (["--split", "kitchen-train", "--randomize", "blur_sigma=2"], "(low, high) pair"),
        (["--split", "kitchen-train", "--randomize", "blur_sigma"], "KNOB=NUMBER"),
        (["--split", "kitchen-train", "--randomize-share", "1.5"], "in [0, 1]"),
        (["--split", "kitchen-train", "--randomize-share", "0.5"], "goes with --randomize"),
        (["--split", "kitchen-train", "--views-per-scene", "0"], "positive integer"),
    ],
)
def test_bad_generate_arguments(args, message, tmp_path, capsys):
    assert main(["generate", *args, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_randomized_datasets_record_their_knobs_and_regenerate(tmp_path):
    out = tmp_path / "textured"
    args = ["generate", "--split", "kitchen-train", "--num-images", "2", "--out", str(out)]
    args += ["--randomize", "texture_probability=1", "--randomize", "jpeg_quality=30,60"]
    assert main([*args, "--width", "96", "--height", "72", "--quiet"]) == 0
    info = json.loads((out / "annotations.json").read_text())["info"]
    assert info["randomization"]["overrides"] == {
        "texture_probability": 1.0,
        "jpeg_quality": [30.0, 60.0],
    }
    assert info["randomization"]["overrides_share"] == info["generate"]["randomize_share"] == 1
    assert info["randomization"]["close_view"]["texture_probability"] == 1.0
    rows = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    assert all(30 <= r["scene"]["sensor"]["jpeg_quality"] <= 60 for r in rows)
    again = tmp_path / "again"
    assert main(["regenerate", str(out), "--image-id", "1", "--out", str(again)]) == 0
    assert (again / "rgb.png").read_bytes() == (out / "images/000000.png").read_bytes()


def test_a_dataset_written_before_the_randomize_fields_is_still_finished(tmp_path):
    config = dataclasses.replace(CONFIG, num_images=1)
    out = tmp_path / "old"
    generate(out, config, progress=False)
    coco = json.loads((out / "annotations.json").read_text())
    for name in ADDED_FIELDS:  # as the versions before them wrote it
        del coco["info"]["generate"][name]
    (out / "annotations.json").write_text(json.dumps(coco))
    report = generate(out, config, resume=True, progress=False)
    assert report.generated == 0


def test_gallery_shows_the_spread_of_a_randomisation(tmp_path, capsys):
    out = tmp_path / "gallery.png"
    args = ["gallery", "--out", str(out), "--count", "3", "--columns", "2"]
    assert main([*args, "--width", "64", "--height", "48", "--randomize", "transfer"]) == 0
    grid = np.asarray(Image.open(out))
    assert grid.shape == (96, 128, 3) and grid[:48, :64].std() > 0 and grid[:48, 64:].std() > 0
    assert (grid[48:, 64:] == 255).all()  # the fourth cell is empty
    assert "3 images of kitchen-train" in capsys.readouterr().out


def test_an_image_regenerates_byte_for_byte_from_its_manifest_line(tmp_path):
    # thresholds other than the defaults: regenerate must take the manifest's own
    config = dataclasses.replace(CONFIG, num_images=4, labels=LabelParams(min_pixels=8))
    reference = tmp_path / "reference"
    generate(reference, config, progress=False)
    out = tmp_path / "again"
    assert main(["regenerate", str(reference), "--image-id", "4", "--out", str(out)]) == 0
    assert (out / "rgb.png").read_bytes() == (reference / "images/000003.png").read_bytes()
    stored = json.loads((reference / "annotations.json").read_text())["annotations"]
    again = json.loads((out / "annotations.json").read_text())
    keys = ("bbox", "category_id", "visibility", "full_bbox", "part")
    mine = [{k: a[k] for k in keys} for a in stored if a["image_id"] == 4]
    assert mine and [{k: a[k] for k in keys} for a in again["annotations"]] == mine
    assert again["info"]["label_params"]["min_pixels"] == 8


def test_stats_table_and_figure(reference, tmp_path, capsys):
    figure = tmp_path / "stats.png"
    assert main(["stats", str(reference), "--out", str(figure)]) == 0
    text = capsys.readouterr().out
    assert "images 6" in text and "sit_place" in text
    assert Image.open(figure).size[0] > 600
    coco = json.loads((reference / "annotations.json").read_text())
    assert f"labelled areas {len(coco['annotations'])}" in text


def test_splits_never_share_seeds_styles_or_the_galley_layout():
    train, test = dataset.split("kitchen-train"), dataset.split("kitchen-test")
    indoor = dataset.split("indoor-test")
    seeds = {
        name: {s.scene_seed(b, i) for b in (0, 1, 7) for i in range(0, 10**6, 997)}
        for name, s in (("train", train), ("test", test), ("indoor", indoor))
    }
    assert not seeds["train"] & seeds["test"] and not seeds["train"] & seeds["indoor"]
    assert not seeds["test"] & seeds["indoor"]
    train_specs = [train.sample(0, i) for i in range(60)]
    test_specs = [test.sample(0, i) for i in range(30)]
    train_palettes = {s.style.palette.name for s in train_specs}
    assert not train_palettes & {s.style.palette.name for s in test_specs}
    assert "galley" not in {s.layout for s in train_specs}
    assert "galley" in {s.layout for s in test_specs}
    assert {s.room for s in (indoor.sample(0, i) for i in range(8))} == {
        "office",
        "living_room",
        "bedroom",
        "bathroom",
    }


def test_default_sizes_follow_the_paper():
    train, test = dataset.split("kitchen-train"), dataset.split("kitchen-test")
    assert train.default_images + test.default_images >= 500
    assert test.default_images / (train.default_images + test.default_images) == pytest.approx(0.1)
    assert dataset.split("indoor-test").default_images == 100


def test_kitchen_splits_mix_in_the_close_views_baxter_acts_from(reference):
    close = CLOSE_VIEW.camera_pitch_deg
    for name in ("kitchen-train", "kitchen-test"):
        s = dataset.split(name)
        pitches = [s.sample(0, i).robot.camera.pitch_deg for i in range(9)]
        is_close = [close[0] <= p <= close[1] for p in pitches]
        assert is_close == [i % 3 == 2 for i in range(9)], (name, pitches)
    indoor = dataset.split("indoor-test")
    assert all(indoor.sample(0, i).robot.camera.pitch_deg < close[0] for i in range(4))
    info = json.loads((reference / "annotations.json").read_text())["info"]["randomization"]
    assert info["close_every"] == 3 and info["close_view"]["camera_pitch_deg"] == list(close)


def test_views_of_one_kitchen_differ_and_regenerate_byte_for_byte(tmp_path, capsys):
    config = dataclasses.replace(CONFIG, num_images=5, views_per_scene=3)
    assert config.scenes == 2
    out = tmp_path / "views"
    crash = RuntimeError("killed after two images")

    def die(item):
        if item.index == 1:
            raise crash

    with pytest.raises(RuntimeError, match="killed"):  # mid-kitchen: view 2 of kitchen 0 left
        generate(out, config, progress=False, on_item=die)
    assert not (out / "annotations.json").exists()
    report = generate(out, config, resume=True, progress=False)
    assert (report.done_before, report.generated) == (2, 3)
    rows = dataset.read_manifest(out)
    assert [r["seed"] for r in rows] == [rows[0]["seed"]] * 3 + [rows[3]["seed"]] * 2
    assert [r["view"]["index"] for r in rows] == [0, 1, 2, 0, 1]
    first = rows[0]
    assert tuple(first["view"]["pos"]) == tuple(first["scene"]["robot"]["pos"])
    poses = [tuple(r["camera"]["position"]) for r in rows[:3]]
    assert len(set(poses)) == 3  # Baxter stands and looks elsewhere in each view
    rand = dataset.split("kitchen-train").ranges(config.seed, 0)
    half = (rand.head_pan[1] - rand.head_pan[0]) / 2
    for r in rows[1:3]:
        assert abs(r["view"]["head_pan"] - first["scene"]["robot"]["head_pan"]) <= half
        assert r["view"]["pos"][1] >= 0 and r["camera"]["head_pan"] == r["view"]["head_pan"]
    images = [(out / r["file_name"]).read_bytes() for r in rows[:3]]
    assert len(set(images)) == 3
    whole = tmp_path / "whole"  # the same dataset, never interrupted
    generate(whole, config, progress=False)
    names = ["annotations.json", "manifest.jsonl", *(f"images/{i:06d}.png" for i in range(5))]
    assert all((whole / n).read_bytes() == (out / n).read_bytes() for n in names)
    for image_id in (3, 5):
        again = tmp_path / f"again{image_id}"
        assert main(["regenerate", str(out), "--image-id", str(image_id), "--out", str(again)]) == 0
        png = (out / f"images/{image_id - 1:06d}.png").read_bytes()
        assert (again / "rgb.png").read_bytes() == png
        stored = json.loads((out / "annotations.json").read_text())["annotations"]
        regenerated = json.loads((again / "annotations.json").read_text())["annotations"]
        assert [a["bbox"] for a in regenerated] == [
            a["bbox"] for a in stored if a["image_id"] == image_id
        ]
    capsys.readouterr()
    assert main(["stats", str(out), "--out", str(tmp_path / "stats.png")]) == 0
    assert "images 5" in capsys.readouterr().out


def test_a_view_redraws_doors_and_keeps_knobs():
    from kitchen_sim.scene.build import build
    from kitchen_sim.scene.sampling import draw_view

    split = dataset.split("kitchen-train")
    rand = dataclasses.replace(split.ranges(0, 0), open_probability=1.0)
    scene = build(split.sample(0, 0))
    assert scene.doors and all(v != 0 for v in scene.doors.values())
    view = draw_view(scene, rand, 1)
    assert set(scene.doors) <= set(view.joint_states)  # every door ajar at probability 1
    for name, state in view.joint_states.items():
        if name in scene.doors:
            lo, hi = sorted(
                (rand.opening[0] * scene.doors[name], rand.opening[1] * scene.doors[name])
            )
            assert lo <= state <= hi
        else:  # a knob, lever or switch: as the scene has it
            assert state == scene.joint_states[name]
    assert draw_view(scene, rand, 1) == view
    same = draw_view(scene, rand, 0)
    assert same.pos == scene.spec.robot.pos and same.joint_states == scene.joint_states
    # a view moves Baxter in the model; a reset without one puts it back as compiled
    data = scene.make_data()
    before = camera_pose(scene.model, data, scene.camera).position.copy()
    scene.reset(data, view)
    moved = camera_pose(scene.model, data, scene.camera).position.copy()
    scene.reset(data)
    assert not np.allclose(moved, before)
    assert np.array_equal(camera_pose(scene.model, data, scene.camera).position, before)


def test_depth_is_re_rendered_from_the_manifest_and_a_changed_image_is_refused(
    tiny_dataset, tmp_path, capsys
):
    """`kitchen-sim depth` re-renders each image's depth (the tiny dataset has it: made by
    `add_depth`), resumes where files exist, and refuses an image whose render no longer
    re-creates its bytes, in one line, writing nothing for it."""
    copy = tmp_path / "data"
    shutil.copytree(tiny_dataset, copy)
    names = sorted(p.name for p in (copy / "depth").iterdir())
    assert names == sorted(Path(im).name for im in os.listdir(copy / "images"))
    for name in names[:2]:
        (copy / "depth" / name).unlink()
    assert main(["depth", str(copy)]) == 0
    assert "depth of 2 images written" in capsys.readouterr().out
    for name in names:
        ours = dataset.read_depth(copy, f"images/{name}")
        np.testing.assert_array_equal(ours, dataset.read_depth(tiny_dataset, f"images/{name}"))
    seen = np.isfinite(ours)
    assert seen.mean() > 0.9 and 0.3 < ours[seen].min() < ours[seen].max() < 20.0
    (copy / "depth" / names[0]).unlink()
    rgb = np.asarray(Image.open(copy / "images" / names[0])).copy()
    rgb[0, 0] ^= 1
    Image.fromarray(rgb).save(copy / "images" / names[0])
    assert main(["depth", str(copy)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert err.startswith("kitchen-sim: error: ") and names[0] in err, err
    assert "does not re-render" in err
    assert not (copy / "depth" / names[0]).exists()
