"""Training on foreign COCO sets, fine-tuning from a checkpoint and co-training (dfsu.learned.rcnn,
dfsu.core.photos): tiny real runs on real renders rewritten as a photo-like foreign set."""

import dataclasses
import json

import numpy as np
import pytest
import torch
from torchvision.models.detection.roi_heads import fastrcnn_loss

from dfsu.cli import main
from dfsu.core.checkpoint import read_meta
from dfsu.core.data import CategoryMapError, load_detection_data
from dfsu.core.photos import load_training_set
from dfsu.learned.rcnn import (
    RcnnParams,
    RcnnTrainConfig,
    TrainingSet,
    _mixed_order,
    _shares,
    fine_tune,
    set_label_loss,
    train_rcnn,
)
from kitchen_sim.ontology import NUM_CLASSES

pytestmark = pytest.mark.trains  # run again under each CPU kernel set (.ci/kernels)

TINY = RcnnTrainConfig(
    epochs=6,
    lr=2e-3,
    val_images=2,
    params=RcnnParams(fpn_channels=32, min_size=120, max_size=160, train_sizes=(120,)),
)
NODE_MAP = ["bar handle=to open", "switch=turn_electricity"]


@pytest.fixture(scope="module")
def photos(tiny_dataset, tmp_path_factory, as_foreign):
    """The tiny renders as a foreign COCO set: "bar handle", "switch", "sofa"."""
    return as_foreign(tiny_dataset, tmp_path_factory.mktemp("foreign") / "photos")


@pytest.fixture(scope="module")
def node_run(photos, tmp_path_factory):
    """A tiny detector trained on the foreign set, its bar handles labelled "to open"."""
    data, unmapped = load_training_set(photos, NODE_MAP)
    run = tmp_path_factory.mktemp("node")
    return run, train_rcnn(data, run, TINY), data, unmapped


def test_the_set_loss_is_torchvisions_for_plain_labels_and_a_summed_probability_for_sets():
    gen = torch.Generator().manual_seed(0)
    logits = torch.randn(6, NUM_CLASSES, generator=gen)
    boxes = torch.randn(6, NUM_CLASSES * 4, generator=gen)
    targets = torch.randn(6, 4, generator=gen)
    plain = torch.tensor([0, 1, 2, 5, 0, 11])
    members = torch.cat([torch.eye(NUM_CLASSES, dtype=torch.bool), torch.zeros(1, NUM_CLASSES)])
    members = members.bool()
    members[NUM_CLASSES, [1, 2]] = True  # label 12: "to open"
    ours = set_label_loss(logits, boxes, plain, targets, members)
    theirs = fastrcnn_loss(logits, boxes, [plain], [targets])
    for a, b in zip(ours, theirs, strict=True):
        assert torch.allclose(a, b, atol=1e-6)
    node = torch.tensor([12, 12])
    loss, box = set_label_loss(logits[:2], boxes[:2], node, targets[:2], members)
    p = logits[:2].softmax(-1)
    assert torch.allclose(loss, -(p[:, 1] + p[:, 2]).log().mean(), atol=1e-6)
    # the box is regressed for the likelier of the two
    which = torch.where(p[:, 1] > p[:, 2], 1, 2)
    pred = boxes[:2].reshape(2, -1, 4)[torch.arange(2), which]
    expected = torch.nn.functional.smooth_l1_loss(pred, targets[:2], beta=1 / 9, reduction="sum")
    assert torch.allclose(box, expected / 2, atol=1e-6)


def test_a_foreign_set_with_a_node_label_trains_as_any_of_its_categories(node_run, tiny_dataset):
    run, checkpoint, data, unmapped = node_run
    assert unmapped == ["sofa"]  # its boxes are dropped, its images stay (negatives)
    assert data.label_sets == ((1, 2),)
    renders = load_detection_data(tiny_dataset)
    handles = [int((r == 2).sum()) for r in renders.gt_labels]
    assert [int((p == NUM_CLASSES).sum()) for p in data.gt_labels] == handles
    assert all(set(p.tolist()) <= {5, NUM_CLASSES} for p in data.gt_labels)
    log = [row.split(",") for row in (run / "log.csv").read_text().splitlines()]
    loss = log[0].index("train_loss")
    first, last = float(log[1][loss]), float(log[-1][loss])
    print(f"[{torch.backends.cpu.get_cpu_capability()}] set-label loss {first:.3f} -> {last:.3f}")
    assert last < 0.7 * first
    meta = read_meta(checkpoint)
    assert meta.extra["data"][0]["label_sets"] == [[1, 2]] and "init" not in meta.extra


def test_init_fine_tunes_a_checkpoint_and_records_where_it_started(node_run, photos, tmp_path):
    _, checkpoint, *_ = node_run
    frozen = dataclasses.replace(TINY, epochs=1, epoch_images=4, backbone_lr=0.0)
    config = fine_tune(frozen, checkpoint)
    assert config.params.fpn_channels == 32 and not config.params.pretrained  # its layers
    first = train_rcnn(load_training_set(photos, NODE_MAP)[0], tmp_path / "a", config)
    origin = read_meta(first).extra["init"]
    assert origin["checkpoint"] == str(checkpoint) and len(origin["sha256"]) == 64
    # a frozen trunk is the start's own trunk: its weights came from the checkpoint
    start, tuned = _weights(checkpoint), _weights(first)
    trunk = [k for k in start if k.startswith("backbone.body.")]
    assert trunk and all(torch.equal(start[k], tuned[k]) for k in trunk)
    assert not all(torch.equal(start[k], tuned[k]) for k in start)  # the heads trained
    # a second generation records the whole chain, through the CLI
    args = ["train", "--arch", "rcnn", "--data", str(photos), "--out", str(tmp_path / "b")]
    more = ["--category-map", NODE_MAP[0], "--init", str(first), "--epochs", "1", "--quiet"]
    assert main([*args, *more, "--epoch-images", "4", "--lr", "1e-4"]) == 0
    meta = read_meta(tmp_path / "b" / "model.safetensors")
    assert meta.extra["init"]["checkpoint"] == str(first)
    assert meta.extra["init"]["init"]["checkpoint"] == str(checkpoint)
    assert meta.extra["train"]["lr"] == 1e-4 and meta.extra["train"]["epochs"] == 1
    assert meta.rcnn is not None and meta.rcnn["min_size"] == 360  # the finetune preset scale


def _weights(path):
    from dfsu.core.detector import load_checkpoint

    return load_checkpoint(path)[0].state_dict()


def test_an_epoch_draws_from_the_sets_in_their_weights_and_mixes_every_batch():
    trains = [np.arange(10), np.arange(30)]
    counts = _shares(60, [1.0, 0.5])
    assert counts.tolist() == [40, 20]
    order = _mixed_order(trains, [None, None], counts, np.random.default_rng(0))
    assert len(order) == 60 and (order[:, 0] == 0).sum() == 40
    assert np.array_equal(np.sort(order[order[:, 0] == 0, 1]), np.repeat(np.arange(10), 4))
    assert len(set(order[order[:, 0] == 1, 1].tolist())) == 20  # a set's images before repeats
    for first in range(0, 60, 6):  # each batch of six holds about four of set 0
        assert 3 <= (order[first : first + 6, 0] == 0).sum() <= 5
    # one set drawn once an epoch: as a run of one set always was
    alone = _mixed_order(trains[:1], [None], np.array([10]), np.random.default_rng(3))
    assert np.array_equal(alone[:, 1], np.random.default_rng(3).permutation(10))
    assert _shares(7, [1, 1, 1]).sum() == 7


def test_a_co_training_run_records_its_sets(tiny_dataset, photos, tmp_path):
    renders = load_detection_data(tiny_dataset, limit=4)
    foreign, _ = load_training_set(photos, NODE_MAP)
    sets = [TrainingSet(renders, 2.0, "renders"), TrainingSet(foreign, 1.0, "photos")]
    config = dataclasses.replace(TINY, epochs=1, epoch_images=6, val_images=1)
    checkpoint = train_rcnn(sets, tmp_path / "mix", config)
    recorded = json.loads((tmp_path / "mix" / "config.json").read_text())["data"]
    assert [(d["name"], d["weight"], d["images"]) for d in recorded] == [
        ("renders", 2.0, 4),
        ("photos", 1.0, 8),
    ]
    assert [d["label_sets"] for d in read_meta(checkpoint).extra["data"]] == [[[1, 2]]] * 2
    with pytest.raises(ValueError, match="positive weight"):
        train_rcnn([TrainingSet(renders, 0.0)], tmp_path / "zero", config)


def test_a_foreign_set_is_never_read_as_ours(photos, node_run, tmp_path, capsys):
    with pytest.raises(CategoryMapError, match=r"categories \['bar handle', 'sofa', 'switch'\]"):
        load_detection_data(photos)
    _, checkpoint, *_ = node_run
    out = ["--out", str(tmp_path / "r")]
    for args in (
        ["evaluate", "--checkpoint", str(checkpoint), "--data", str(photos)],
        ["train", "--arch", "rcnn", "--data", str(photos)],
        ["train", "--data", str(photos)],
        ["reproduce", "--photos", str(photos)],
    ):
        assert main([*args, *out]) == 2
        err = capsys.readouterr().err
        assert "are not the ontology's; map them with --category-map" in err, args
        assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--category-map", "handle=to open"], "has no category ['handle']"),
        (["--category-map", "bar handle=knob"], "neither a category nor a node"),
        (["--init", "nowhere.safetensors"], "no checkpoint at 'nowhere.safetensors'"),
        (["--lr", "0"], "--lr must be > 0"),
    ],
)
def test_bad_training_arguments_get_one_line(photos, tmp_path, capsys, extra, message):
    args = ["train", "--arch", "rcnn", "--data", str(photos), "--out", str(tmp_path / "r")]
    assert main([*args, *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_weights_and_missing_photos_get_one_line(photos, tmp_path, capsys):
    args = ["train", "--arch", "rcnn", "--out", str(tmp_path / "r")]
    assert main([*args, "--data", f"{photos}:0"]) == 2
    assert "expected DIR[:WEIGHT] with WEIGHT > 0" in capsys.readouterr().err
    broken = tmp_path / "broken"
    broken.mkdir()
    doc = json.loads((photos / "annotations.json").read_text())
    (broken / "annotations.json").write_text(json.dumps(doc))
    assert main([*args, "--data", str(broken), "--category-map", NODE_MAP[0]]) == 2
    err = capsys.readouterr().err
    first = doc["images"][0]["file_name"]
    assert f"image {first!r} is missing (looked for {broken / first}" in err
    assert len(err.strip().splitlines()) == 1
