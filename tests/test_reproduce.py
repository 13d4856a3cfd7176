import dataclasses
import json

import pytest

from dfsu.core.photos import CategoryMap
from dfsu.core.proposals import ProposalParams
from dfsu.learned.rcnn import RcnnParams, RcnnTrainConfig
from dfsu.paper.train import PRESETS
from dfsu.reproduce import ReproducePreset, reproduce
from kitchen_sim import dataset
from kitchen_sim.render import RenderSettings

pytestmark = pytest.mark.trains  # run again under each CPU kernel set (.ci/kernels)

SMALL = dataclasses.replace(
    PRESETS["quick"],
    crop_size=32,
    epochs=2,
    milestones=(1,),
    rounds=2,
    backgrounds_per_image=10,
    hard_negatives_per_image=10,
    proposals=ProposalParams(mode="fast", max_proposals=200),
)
TINY = ReproducePreset(
    "tiny",
    {"kitchen-train": 6, "kitchen-test": 3, "indoor-test": 3},
    160,
    120,
    RenderSettings(0, 0),
    ("small",),
    SMALL,
    shared=dataclasses.replace(
        SMALL, backbone="efficientnet_lite0", mode="shared", crop_size=None, rounds=1, epochs=1
    ),
    rcnn=RcnnTrainConfig(
        epochs=1,
        params=RcnnParams(fpn_channels=16, min_size=120, max_size=160, train_sizes=(120,)),
    ),
    workers=1,
    views_per_scene=2,  # six training images of three kitchens
)


def test_a_tiny_reproduction_writes_the_table_and_figures(tmp_path, monkeypatch, as_foreign):
    monkeypatch.setenv("DFSU_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "repro"
    table = reproduce(out, TINY, progress=False)
    assert "Small CNN round 2" in table and "VGG-S Three rounds" in table
    assert "Learned proposals" in table and "s / image" in table
    assert "Lite0 (ImageNet) over selective search" in table
    assert "How the parts move" in table and "+MAOD indoor" in table  # the learned row's
    assert "(kitchen-train: 3 kitchens)" in (out / "report.md").read_text()
    seeds = [r["seed"] for r in dataset.read_manifest(out / "data" / "kitchen-train")]
    assert len(seeds) == 6 and len(set(seeds)) == 3
    for name in (
        "table.md",
        "table.csv",
        "report.md",
        "results.json",
        "roc_kitchen-test.png",
        "roc_indoor-test.png",
        "runs/small/training_curves.png",
    ):
        assert (out / name).is_file(), name
    for split in ("kitchen-test", "indoor-test"):
        report = out / "eval" / "small" / "round2" / split
        for name in ("metrics.json", "report.md", "curves.png", "confusion.png", "samples.png"):
            assert (report / name).is_file(), (split, name)
    # every round's raw detections on every split, as COCO results that pycocotools reads
    from pycocotools.coco import COCO

    for rnd, split in (
        (1, "kitchen-test"),
        (1, "indoor-test"),
        (2, "kitchen-test"),
        (2, "indoor-test"),
    ):
        path = out / "eval" / "small" / f"round{rnd}" / split / "detections.json"
        rows = json.loads(path.read_text())
        assert rows and {"image_id", "category_id", "bbox", "score"} <= set(rows[0])
        gt = COCO(str(out / "data" / split / "annotations.json"))
        assert len(gt.loadRes(str(path)).getAnnIds()) == len(rows)
        assert f"eval/small/round{rnd}/{split}/detections.json" in (out / "report.md").read_text()
        metrics = json.loads((report / "metrics.json").read_text())
        assert 0 <= metrics["operating_point"]["f1"] <= 1
        assert len(metrics["confusion"]) == 12
    rows = json.loads((out / "results.json").read_text())
    assert [(r["backbone"], r["round"]) for r in rows] == [
        ("small", 1),
        ("small", 2),
        ("efficientnet_lite0-shared", 1),
        ("rcnn", 1),
    ]
    assert all(r["kitchen-test_seconds_per_image"] > 0 for r in rows)
    assert rows[1]["training_set_size"] >= rows[0]["training_set_size"]
    # a second run reuses every finished step
    before = (out / "eval/small/round1/kitchen-test/metrics.json").stat().st_mtime_ns
    reproduce(out, TINY, progress=False)
    assert (out / "eval/small/round1/kitchen-test/metrics.json").stat().st_mtime_ns == before
    # given photos of other categories, every model is also evaluated on them
    photos = as_foreign(out / "data" / "kitchen-test", tmp_path / "photos")
    cmap = CategoryMap.parse(["bar handle=to open"], ["bar handle", "switch", "sofa"])
    table = reproduce(out, TINY, progress=False, photos=(photos, cmap))
    assert "AP@0.5 photos" in table and "R photos" in table
    assert (out / "eval/rcnn/round1/photos/samples.png").is_file()
    assert (out / "eval/small/round1/kitchen-test/metrics.json").stat().st_mtime_ns == before


def test_split_proposals_time_each_split_once_even_where_file_names_repeat(tmp_path):
    from dfsu.core.data import load_detection_data
    from dfsu.reproduce import SplitProposals, generate_splits

    folders = generate_splits(tmp_path / "repro", TINY, progress=False)
    kitchen, indoor = (load_detection_data(folders[s]) for s in ("kitchen-test", "indoor-test"))
    assert kitchen.file_names == indoor.file_names  # both splits name images 000000.png...
    splits = SplitProposals(tmp_path / "cache")
    params = TINY.train.proposals
    first = splits.seconds_per_image(folders["kitchen-test"], kitchen, params)
    assert len(list((tmp_path / "cache").glob("*.npy"))) == len(kitchen)
    splits.seconds_per_image(folders["indoor-test"], indoor, params)
    assert len(list((tmp_path / "cache").glob("*.npy"))) == len(kitchen) + len(indoor)
    assert splits.seconds_per_image(folders["kitchen-test"], kitchen, params) == first


def test_reproduce_into_a_folder_of_another_run_stops_before_any_work(tmp_path, capsys):
    from dfsu.cli import main

    out = tmp_path / "repro"
    (out / "runs" / "rcnn").mkdir(parents=True)
    (out / "runs" / "rcnn" / "config.json").write_text('{"epochs": 1}')
    assert main(["reproduce", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "runs/rcnn' holds a run of another configuration" in err
    assert len(err.strip().splitlines()) == 1
    assert not (out / "data").exists()  # nothing generated, nothing trained
