"""The learned detector (dfsu.learned.rcnn): a tiny real training run on real renders."""

import csv
import dataclasses
import json
import shutil

import numpy as np
import pytest
import torch
from PIL import Image

from dfsu.cli import main
from dfsu.core.checkpoint import CheckpointError
from dfsu.core.data import DetectionData, load_detection_data
from dfsu.core.detector import Detector, load_checkpoint
from dfsu.core.evaluate import (
    ImageResult,
    best_f1,
    detect_dataset,
    evaluate_results,
    score_curves,
    steady_threshold,
)
from dfsu.core.runs import RunMismatch
from dfsu.learned.rcnn import (
    RCNN_PRESETS,
    RcnnParams,
    RcnnTrainConfig,
    _augmented,
    _epoch_order,
    build_rcnn,
    hinge_targets,
    lift_origins,
    origin_targets,
    repeat_factors,
    train_rcnn,
)
from kitchen_sim.detections import Detections
from kitchen_sim.envs import KitchenReachEnv
from kitchen_sim.generate import GenerateConfig, generate
from kitchen_sim.motion import BoxMotions
from kitchen_sim.render import FAST_RENDER

pytestmark = pytest.mark.trains  # run again under each CPU kernel set (.ci/kernels)

TINY = RcnnTrainConfig(
    epochs=20,
    lr=2e-3,
    val_images=2,
    params=RcnnParams(fpn_channels=32, min_size=120, max_size=160, train_sizes=(120,)),
)


@pytest.fixture(scope="module")
def held_out_folder(tmp_path_factory):
    """Four kitchen-test renders: scenes, palettes and layouts training never saw."""
    out = tmp_path_factory.mktemp("held") / "kitchen-test"
    config = GenerateConfig("kitchen-test", 4, width=160, height=120, render=FAST_RENDER)
    generate(out, config, progress=False)
    return out


@pytest.fixture(scope="module")
def held_out(held_out_folder):
    return load_detection_data(held_out_folder)


@pytest.fixture(scope="module")
def trained(tiny_dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("rcnn")
    return run, train_rcnn(load_detection_data(tiny_dataset), run, TINY)


def _ap50(detector, data) -> float:
    return evaluate_results(detect_dataset(detector, data), 0.3, 160, 120)["coco"]["ap50"]


def test_a_tiny_training_run_learns_the_parts_of_its_images(trained, tiny_dataset, held_out):
    """Asserts what any kernel set learns by a wide margin: the loss falls tenfold and the
    parts of the images it trained on are found (AP@0.5 0.21-0.28 under the default, AVX2 and
    AVX-512 kernels; chance 0.0005). Held-out AP@0.5 from 8 images (0.03-0.07, chance 0) moves
    with the kernels by more than any margin a test could keep: printed, not asserted."""
    run, checkpoint = trained
    log = _rows(run / "log.csv")

    def detector_loss(row):  # the motion heads' own losses are asserted apart
        return sum(v for k, v in row.items() if k.startswith("loss_") and "motion" not in k)

    assert len(log) == TINY.epochs and detector_loss(log[-1]) < 0.25 * detector_loss(log[0])
    assert (run / "training_curves.png").is_file() and not (run / "state.pt").exists()
    detector = Detector.from_checkpoint(checkpoint, score_threshold=0.01)
    with torch.random.fork_rng():
        torch.manual_seed(0)
        untrained = build_rcnn(TINY.params)  # ImageNet backbone, new heads: chance
    chance = Detector(untrained, "rcnn", config=detector.config)
    seen = load_detection_data(tiny_dataset)
    learned, floor = _ap50(detector, seen), _ap50(chance, seen)
    print(
        f"[{torch.backends.cpu.get_cpu_capability()}] loss {detector_loss(log[0]):.3f} -> "
        f"{detector_loss(log[-1]):.3f}; AP@0.5 on its images: learned {learned:.3f}, "
        f"untrained {floor:.3f}; held out: learned {_ap50(detector, held_out):.3f}, "
        f"untrained {_ap50(chance, held_out):.3f}"
    )
    assert learned > floor + 0.1


def _rows(path):
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def test_the_checkpoint_round_trips_and_refuses_damaged_files(trained, tmp_path):
    _, checkpoint = trained
    model, meta = load_checkpoint(checkpoint)
    assert meta.mode == "rcnn" and RcnnParams.from_dict(meta.rcnn) == TINY.params
    image = [torch.rand(3, 120, 160)]
    again, _ = load_checkpoint(checkpoint)
    with torch.no_grad():
        a, b = model(image)[0], again(image)[0]
    assert torch.equal(a["boxes"], b["boxes"]) and torch.equal(a["scores"], b["scores"])
    damaged = tmp_path / "damaged.safetensors"
    damaged.write_bytes(checkpoint.read_bytes()[: checkpoint.stat().st_size // 3])
    with pytest.raises(CheckpointError, match=r"truncated|cannot be read"):
        load_checkpoint(damaged)


def test_the_operating_threshold_is_the_steady_one_of_held_out_training_images(
    trained, tiny_dataset
):
    _, checkpoint = trained
    data = load_detection_data(tiny_dataset)
    held = np.sort(np.random.default_rng(TINY.seed).permutation(len(data))[: TINY.val_images])
    detector = Detector.from_checkpoint(checkpoint, score_threshold=0.05)
    results = [
        ImageResult(data.image_ids[i], data.gt_boxes[i], data.gt_labels[i], detector(data.rgb(i)))
        for i in held
    ]
    curves = score_curves(results)
    # which F1 two held-out images reach moves with the CPU's kernels (0 under the default
    # ones): the contract is the choice of threshold, whatever the curve
    assert curves["threshold"] and best_f1(results, curves) is not None
    chosen = load_checkpoint(checkpoint)[1].detector.score_threshold
    steady = steady_threshold(curves, TINY.threshold_tolerance)
    assert TINY.threshold_tolerance > 0 and chosen == pytest.approx(steady)


def test_zoom_keeps_boxes_inside_the_window_and_drops_those_mostly_outside():
    image = torch.zeros(3, 100, 200, dtype=torch.uint8)
    boxes = np.array([[10, 10, 30, 30], [150, 60, 190, 90], [0, 0, 200, 100]], np.float32)
    data = DetectionData([image], [boxes], [np.array([1, 2, 3])], [0], ["a.png"])
    config = dataclasses.replace(TINY, zoom=0.5)
    seen_zoom = False
    for seed in range(40):
        out, target = _augmented(data, 0, np.random.default_rng(seed), config)
        h, w = out.shape[-2:]
        b = target["boxes"]
        assert len(b) == len(target["labels"]) and (b[:, 2] > b[:, 0]).all()
        assert (b[:, 0] >= 0).all() and (b[:, 2] <= w).all() and (b[:, 3] <= h).all()
        if (h, w) != (100, 200):
            seen_zoom = True
            assert h / w == pytest.approx(0.5, abs=0.02)
            # the whole-image box keeps the window's share of its area: kept iff >= half
            assert (3 in target["labels"].tolist()) == (h * w >= 0.5 * 100 * 200)
    assert seen_zoom


def test_a_mirrored_image_teaches_every_axis_sign_but_a_stove_knobs():
    """Mirrored, a door opens as the mirrored door would, and a stove knob would turn on
    the other way: only the knob's sign goes untaught; as rendered, every sign is taught."""
    from kitchen_sim.camera import Intrinsics

    image = torch.zeros(3, 100, 200, dtype=torch.uint8)
    boxes = np.array([[10, 10, 30, 30], [150, 20, 160, 90]], np.float32)
    turns = BoxMotions(
        np.zeros(2), np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]), np.ones((2, 3)), np.ones(2)
    )  # a stove knob (turn_fire), a door's bar handle (wrap_grasp_open)
    data = DetectionData(
        [image], [boxes], [np.array([3, 2])], [0], ["a.png"], gt_motion=[turns],
        intrinsics=[Intrinsics(100.0, 100.0, 100.0, 50.0, 200, 100)],
    )  # fmt: skip
    seen = set()
    for seed in range(12):
        _, target = _augmented(data, 0, np.random.default_rng(seed), TINY)
        mirrored = not np.allclose(target["boxes"].numpy(), boxes)
        seen.add(mirrored)
        np.testing.assert_array_equal(target["motion_signed"].numpy(), [not mirrored, True])
    assert seen == {False, True}


def test_repeat_factor_sampling_draws_images_of_rare_categories_more_often():
    labels = [np.array([1, 1, 2]), np.array([1]), np.array([1, 3]), np.array([1]), np.array([])]
    factors = repeat_factors(labels, threshold=0.8)
    # category 1 is in 4 of 5 images (factor 1), 2 and 3 in one each: sqrt(0.8 / 0.2) = 2
    np.testing.assert_allclose(factors, [2.0, 1.0, 2.0, 1.0, 1.0])
    np.testing.assert_allclose(repeat_factors(labels, threshold=0.0), np.ones(5))
    train = np.array([3, 7, 8, 9, 11])
    rng = np.random.default_rng(0)
    drawn = np.zeros(12)
    for _ in range(400):
        order = _epoch_order(train, factors, rng)
        assert len(order) == len(train) and set(order) <= set(train)
        np.add.at(drawn, order, 1)
    # 7 places in the pool, 5 drawn: a rare image is drawn 2 * 5 / 7 times an epoch, others 5 / 7
    np.testing.assert_allclose(drawn[train] / 400, [10 / 7, 5 / 7, 10 / 7, 5 / 7, 5 / 7], atol=0.08)


def test_it_drives_the_reaching_environment(trained):
    detector = Detector.from_checkpoint(trained[1], score_threshold=0.0)
    env = KitchenReachEnv(view_size=(160, 120), image=False, detector=detector, max_steps=2)
    obs, _ = env.reset(seed=0)
    assert isinstance(env.detections, Detections) and len(env.detections) > 0
    assert (np.diff(env.detections.scores) <= 0).all()
    assert obs["detections"][4] >= 1  # the best row's category
    env.close()


def test_extra_proposals_are_classified_by_the_roi_heads_beside_the_rpns(trained, held_out):
    from torchvision.ops import box_iou

    from dfsu.learned.rcnn import configure_inference, detect_rcnn

    model, meta = load_checkpoint(trained[1])
    configure_inference(model.eval(), dataclasses.replace(meta.detector, score_threshold=0.05))
    i = int(np.argmax([len(b) for b in held_out.gt_boxes]))
    image, truth = held_out.images[i].float() / 255, torch.from_numpy(held_out.gt_boxes[i])
    with torch.no_grad():
        plain, again = model([image])[0], detect_rcnn(model, image)
        assert torch.equal(plain["boxes"], again["boxes"]) and len(plain["boxes"])
        model.rpn._post_nms_top_n = {"training": 0, "testing": 0}  # the RPN proposes nothing
        assert len(detect_rcnn(model, image)["boxes"]) == 0
        found = detect_rcnn(model, image, truth)
    assert len(found["boxes"]) > 0
    assert (box_iou(found["boxes"], truth.float()).max(1).values > 0.5).all()


def test_extra_proposals_belong_to_the_learned_detector(trained, tmp_path, capsys):
    from dfsu.core.checkpoint import CheckpointMeta, save_checkpoint
    from dfsu.paper.models import build_model

    with pytest.raises(ValueError, match="belong to the learned detector"):
        Detector(build_model("small"), "crop", extra_proposals=10)
    with pytest.raises(ValueError, match="must be >= 0"):
        Detector(load_checkpoint(trained[1])[0], "rcnn", extra_proposals=-1)
    paper = tmp_path / "paper.safetensors"
    save_checkpoint(paper, build_model("small"), CheckpointMeta("small", 64, "crop"))
    image = tmp_path / "a.png"
    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(image)
    args = ["detect", "--checkpoint", str(paper), str(image), "--out", str(tmp_path / "d")]
    assert main([*args, "--extra-proposals", "10"]) == 2
    err = capsys.readouterr().err
    assert "--extra-proposals goes with a learned detector's checkpoint" in err
    assert len(err.strip().splitlines()) == 1


def test_training_resumes_from_its_last_finished_epoch(tiny_dataset, tmp_path):
    data = load_detection_data(tiny_dataset, limit=4)
    config = dataclasses.replace(TINY, epochs=2)

    def stop_in_epoch_two(what, done, total):
        if what.startswith("rcnn epoch 2"):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_rcnn(data, tmp_path / "run", config, stop_in_epoch_two)
    assert (tmp_path / "run" / "state.pt").is_file()
    assert not (tmp_path / "run" / "model.safetensors").exists()
    first = _rows(tmp_path / "run" / "log.csv")
    train_rcnn(data, tmp_path / "run", config)
    resumed = _rows(tmp_path / "run" / "log.csv")
    assert len(first) == 1 and len(resumed) == 2 and resumed[0] == first[0]
    straight = _rows(_straight(data, config, tmp_path / "straight"))
    assert resumed[1]["train_loss"] == pytest.approx(straight[1]["train_loss"], rel=1e-4)
    with pytest.raises(RunMismatch):
        train_rcnn(data, tmp_path / "run", dataclasses.replace(config, lr=1e-3))


def test_a_frozen_trunk_keeps_its_imagenet_weights(tiny_dataset, tmp_path):
    from dfsu.core.detector import load_checkpoint
    from dfsu.core.runs import claim_run
    from dfsu.learned.rcnn import ADDED_FIELDS, build_rcnn

    data = load_detection_data(tiny_dataset, limit=2)
    config = dataclasses.replace(TINY, epochs=1, val_images=0, backbone_lr=0.0)
    model, _ = load_checkpoint(train_rcnn(data, tmp_path / "frozen", config))
    with torch.random.fork_rng():
        torch.manual_seed(config.seed)
        start = build_rcnn(config.params)  # the run's own initial weights
    trunk, trunk0 = model.backbone.body.state_dict(), start.backbone.body.state_dict()
    assert all(torch.equal(trunk[k], trunk0[k]) for k in trunk0)
    head, head0 = model.roi_heads.state_dict(), start.roi_heads.state_dict()
    assert not all(torch.equal(head[k], head0[k]) for k in head0)
    # a run recorded before the field existed still claims its folder
    old = {k: v for k, v in dataclasses.replace(TINY).to_dict().items() if k != "backbone_lr"}
    claim_run(tmp_path / "old", old)
    claim_run(tmp_path / "old", TINY.to_dict(), ADDED_FIELDS)
    with pytest.raises(RunMismatch):
        claim_run(tmp_path / "old", config.to_dict(), ADDED_FIELDS)


def _straight(data, config, run):
    train_rcnn(data, run, config)
    return run / "log.csv"


def test_cli_trains_the_learned_detector_and_refuses_mixed_arguments(
    tiny_dataset, tmp_path, capsys
):
    args = ["train", "--arch", "rcnn", "--data", str(tiny_dataset), "--out", str(tmp_path / "r")]
    assert main([*args, "--epochs", "1", "--num-images", "2", "--seed", "3", "--quiet"]) == 0
    assert "learned detector" in capsys.readouterr().out
    assert json.loads((tmp_path / "r" / "config.json").read_text())["seed"] == 3
    assert main([*args, "--backbone", "small"]) == 2
    assert "belong to --arch regions" in capsys.readouterr().err
    assert main([*args, "--lr-scale", "0.2"]) == 2
    assert "--lr-scale belong to --arch regions" in capsys.readouterr().err
    regions = ["train", "--data", str(tiny_dataset), "--out", str(tmp_path / "s")]
    assert main([*regions, "--lr-scale", "0"]) == 2
    assert "--lr-scale must be positive" in capsys.readouterr().err
    assert main([*regions, "--backbone-lr", "0"]) == 2
    assert "--backbone-lr belongs to --arch rcnn" in capsys.readouterr().err
    assert main([*args, "--backbone-lr", "-1"]) == 2
    assert "--backbone-lr must be >= 0" in capsys.readouterr().err
    assert main([*regions, "--repeat-threshold", "1"]) == 2
    assert "--repeat-threshold belongs to --arch rcnn" in capsys.readouterr().err
    assert main([*args, "--repeat-threshold", "-0.5"]) == 2
    assert "--repeat-threshold must be >= 0" in capsys.readouterr().err


def test_a_foreign_coco_dataset_scores_as_the_categories_it_maps_to(
    trained, held_out_folder, tmp_path, as_foreign
):
    from dfsu.core.photos import CategoryMap, evaluate_photos
    from dfsu.reproduce import evaluate_checkpoint

    _, checkpoint = trained
    photos = as_foreign(held_out_folder, tmp_path / "photos")
    cmap = CategoryMap.parse(
        ["switch=turn_electricity", "bar handle=wrap_grasp_open"], ["bar handle", "switch", "sofa"]
    )
    foreign = evaluate_photos(checkpoint, photos, cmap, tmp_path / "foreign")
    native = evaluate_checkpoint(checkpoint, held_out_folder, tmp_path / "native")
    added = evaluate_checkpoint(
        checkpoint, held_out_folder, tmp_path / "native", extra_proposals=20
    )
    assert (native["extra_proposals"], added["extra_proposals"]) == (0, 20)  # not the cached
    ours = native["operating_point"]["per_category"]
    theirs = foreign["operating_point"]["per_category"]
    for name, cat in (("switch", "turn_electricity"), ("bar handle", "wrap_grasp_open")):
        for key in ("tp", "detections", "labels"):
            assert theirs[name][key] == ours[cat][key], (name, key)
        assert theirs[name]["labels"] > 0 and 0 <= theirs[name]["ap50"] <= 1
    assert foreign["classes"] == ["switch", "bar handle"] and len(foreign["confusion"]) == 3
    for name in ("report.md", "samples.png", "confusion.png", "detections.json"):
        assert (tmp_path / "foreign" / name).is_file(), name
    # a hierarchy node: both "grasp to open" categories count for one class
    both = CategoryMap.parse(["knob=to open"], ["knob"])
    assert both.covers == ((1, 2),) and both.describe() == {
        "knob": ["spherical_grasp_open", "wrap_grasp_open"]
    }


@pytest.mark.parametrize(
    ("items", "message"),
    [
        (["door=to open"], "has no category \\['door'\\]"),
        (["knob=doorknob"], "neither a category nor a node"),
        (["knob=to open", "bar handle=wrap_grasp_open"], "mapped from both"),
        (["knob="], "maps to nothing"),
        ([], "empty"),
    ],
)
def test_bad_category_maps_are_refused_with_the_names_expected(items, message):
    from dfsu.core.photos import CategoryMap, CategoryMapError

    with pytest.raises(CategoryMapError, match=message):
        CategoryMap.parse(items, ["knob", "bar handle"])


def test_a_box_scale_grows_detections_about_their_centres_within_the_photo():
    from dfsu.core.photos import CategoryMap, CategoryMapError

    det = Detections(
        np.array([[10, 20, 30, 30], [0, 0, 10, 10], [5, 5, 6, 6]], np.float32),
        np.array([2, 1, 7]),
        np.array([0.9, 0.8, 0.7], np.float32),
    )
    plain = CategoryMap.parse(["handle=to open"], ["handle"])
    loose = CategoryMap.parse(["handle=to open"], ["handle"], box_scale=1.5)
    assert np.array_equal(plain.relabel(det, 40, 40).boxes, det.boxes[:2])
    grown = loose.relabel(det, 40, 40)
    assert grown.labels.tolist() == [1, 1]  # the cup (7) is no handle
    assert grown.boxes.tolist() == [[5.0, 17.5, 35.0, 32.5], [0.0, 0.0, 12.5, 12.5]]
    with pytest.raises(CategoryMapError, match="box scale"):
        CategoryMap.parse(["handle=to open"], ["handle"], box_scale=0.0)


def test_cli_evaluates_photos_and_refuses_a_bad_map_in_one_line(
    trained, held_out_folder, tmp_path, capsys, as_foreign
):
    photos = as_foreign(held_out_folder, tmp_path / "photos")
    args = ["evaluate", "--checkpoint", str(trained[1]), "--data", str(photos)]
    out = ["--out", str(tmp_path / "r")]
    assert main([*args, *out, "--category-map", "switch=turn_electricity"]) == 0
    assert "switch (turn_electricity): precision" in capsys.readouterr().out
    assert main([*args, *out, "--category-map", "handle=to open"]) == 2
    err = capsys.readouterr().err
    assert "has no category ['handle']" in err and len(err.strip().splitlines()) == 1
    # a looser box convention is a new evaluation, not the cached one
    cmap = ["--category-map", "switch=turn_electricity", "--box-scale", "1.3"]
    assert main([*args, *out, *cmap]) == 0
    capsys.readouterr()
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["box_scale"] == 1.3 and metrics["extra_proposals"] == 0
    # so are extra proposals: selective search's, classified beside the RPN's
    assert main([*args, *out, *cmap, "--extra-proposals", "30"]) == 0
    capsys.readouterr()
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["extra_proposals"] == 30
    assert "30 selective-search proposals added" in (tmp_path / "r" / "report.md").read_text()
    assert (
        main(
            [
                "evaluate",
                "--checkpoint",
                str(trained[1]),
                "--data",
                str(photos),
                *out,
                "--box-scale",
                "1.3",
            ]
        )
        == 2
    )
    assert "--box-scale goes with --category-map" in capsys.readouterr().err


def test_params_of_checkpoints_written_before_the_new_fields_read_as_they_were_built():
    first = {
        "fpn_channels": 96,
        "anchor_sizes": [8, 16, 32, 64, 128],
        "aspect_ratios": [0.5, 1.0, 2.0],
        "min_size": 240,
        "max_size": 320,
        "train_sizes": [208, 240, 272],
        "rpn_proposals": 300,
        "pretrained": True,
    }
    params = RcnnParams.from_dict(first)
    assert params.anchors() == ((8,), (16,), (32,), (64,), (128,))
    assert (params.box_head, params.roi_samples, params.rpn_train_proposals) == (1024, 256, 2000)
    assert params.roi_sampling == 2
    assert not (params.motion or params.motion_depth or params.motion_hinge)
    two_heads = RcnnParams.from_dict({**first, "motion": True, "motion_depth": True})
    assert not two_heads.motion_hinge  # a checkpoint of 12 motion outputs builds 12
    head = build_rcnn(dataclasses.replace(two_heads, pretrained=False)).roi_heads.motion_head
    assert head.out.out_features == 12
    assert RcnnParams().anchors()[0] == (8, 12) and RcnnParams().anchors()[-1] == (128, 192)


@pytest.mark.parametrize("preset", sorted(RCNN_PRESETS))
def test_presets_train_at_the_scale_they_detect_at(preset):
    params = RCNN_PRESETS[preset].params
    sizes = sorted(params.train_sizes)
    assert sizes[0] < params.min_size < sizes[-1] and params.min_size in sizes


def test_an_exported_graph_detects_as_the_checkpoint_does(trained, held_out, tmp_path, capsys):
    import pickle

    import onnx

    checkpoint = trained[1]
    graph = tmp_path / "detector.onnx"
    args = ["export", "--checkpoint", str(checkpoint), "--out", str(graph)]
    assert main(args) == 0 and "ONNX opset 17" in capsys.readouterr().out
    assert {p.key for p in onnx.load(str(graph)).metadata_props} >= {"dfsu_checkpoint_sha256"}
    torch_detector = Detector.from_checkpoint(checkpoint, score_threshold=0.05)
    onnx_detector = Detector.from_checkpoint(checkpoint, runtime="onnx", score_threshold=0.05)
    assert checkpoint.with_suffix(".onnx").is_file()  # exported beside it at first use
    images = [held_out.rgb(i) for i in range(len(held_out))]
    images.append(np.asarray(Image.fromarray(images[0]).resize((320, 240))))  # another size
    compared = 0
    for rgb in images:
        a, b = torch_detector(rgb), onnx_detector(rgb)
        assert len(a) == len(b) and np.array_equal(a.labels, b.labels)
        np.testing.assert_allclose(b.boxes, a.boxes, atol=0.05)
        np.testing.assert_allclose(b.scores, a.scores, atol=1e-4)
        np.testing.assert_array_equal(b.motion.types, a.motion.types)
        np.testing.assert_allclose(b.motion.axes, a.motion.axes, atol=1e-3)
        compared += len(a)
    assert compared > 0
    again = pickle.loads(pickle.dumps(onnx_detector))  # as a vector env's worker gets it
    np.testing.assert_array_equal(again(images[0]).boxes, onnx_detector(images[0]).boxes)
    # a graph exported from another checkpoint is exported again, not used
    stale = onnx.load(str(checkpoint.with_suffix(".onnx")))
    for prop in stale.metadata_props:
        if prop.key == "dfsu_checkpoint_sha256":
            prop.value = "0" * 64
    onnx.save(stale, str(checkpoint.with_suffix(".onnx")))
    fresh = Detector.from_checkpoint(checkpoint, runtime="onnx")
    assert fresh.model.metadata["dfsu_checkpoint_sha256"] != "0" * 64
    with pytest.raises(ValueError, match="torch runtime"):
        Detector.from_checkpoint(checkpoint, runtime="onnx", extra_proposals=5)
    with pytest.raises(ValueError, match="unknown runtime"):
        Detector.from_checkpoint(checkpoint, runtime="tensorrt")
    # "auto": the graph where it can run what is asked (the onnx extra is installed here)
    assert torch_detector.runtime == "torch" and fresh.runtime == "onnx"
    assert Detector.from_checkpoint(checkpoint, runtime="auto").runtime == "onnx"
    for torch_only in ({"extra_proposals": 5}, {"nms_iou": 0.6}):
        assert Detector.from_checkpoint(checkpoint, runtime="auto", **torch_only).runtime == "torch"


def test_evaluate_and_detect_run_the_exported_graph(trained, held_out_folder, tmp_path, capsys):
    from dfsu.core.checkpoint import CheckpointMeta, save_checkpoint
    from dfsu.paper.models import build_model

    lines = {}
    for runtime in ("torch", "onnx"):
        args = ["evaluate", "--checkpoint", str(trained[1]), "--data", str(held_out_folder)]
        assert main([*args, "--out", str(tmp_path / runtime), "--runtime", runtime]) == 0
        lines[runtime] = capsys.readouterr().out.split("; report")[0]
        metrics = json.loads((tmp_path / runtime / "metrics.json").read_text())
        assert metrics["runtime"] == runtime
    assert lines["onnx"] == lines["torch"] and "F1" in lines["torch"]
    image = tmp_path / "a.png"
    shutil.copy(sorted((held_out_folder / "images").glob("*.png"))[0], image)
    args = ["detect", "--checkpoint", str(trained[1]), str(image), "--out", str(tmp_path / "d")]
    assert main([*args, "--runtime", "onnx", "--threshold", "0.05"]) == 0
    assert json.loads((tmp_path / "d" / "detections.json").read_text())
    paper = tmp_path / "paper.safetensors"
    save_checkpoint(paper, build_model("small"), CheckpointMeta("small", 64, "crop"))
    assert Detector.from_checkpoint(paper, runtime="auto").runtime == "torch"  # no graph
    capsys.readouterr()
    for command in (["export", "--checkpoint", str(paper)], [*args[:2], str(paper), *args[3:]]):
        assert main([*command, *(["--runtime", "onnx"] if command[0] == "detect" else [])]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "only the learned detector" in err[0], err


def test_detect_tells_a_datasets_images_their_camera_as_evaluate_does(
    trained, tiny_dataset, tmp_path, capsys
):
    """`dfsu detect --data` runs on the dataset's images, each told its camera and depth
    (`DetectionData.camera`): the detections, motion included, are those `dfsu evaluate`
    gets, under the dataset's image ids, not those of the bare image; a name the dataset
    lacks is refused in one line."""
    data = load_detection_data(tiny_dataset)
    detector = Detector.from_checkpoint(trained[1], score_threshold=0.0)
    told = [
        detector(data.rgb(i), **data.camera(i)).coco_results(data.image_ids[i])
        for i in range(len(data))
    ]
    hinged = [
        i for i, rows in enumerate(told) if any("origin" in r.get("motion", {}) for r in rows)
    ]
    assert hinged, "no rotation placed in any image"  # the tiny training's heads say some
    i = hinged[0]
    name, told = data.file_names[i].split("/")[-1], told[i]
    bare = detector(data.rgb(i)).coco_results(data.image_ids[i])
    out = tmp_path / "d"
    args = ["detect", "--checkpoint", str(trained[1]), "--data", str(tiny_dataset)]
    args += ["--threshold", "0.0", "--out", str(out)]
    assert main([*args, name]) == 0
    written = (out / "detections.json").read_text()
    assert written == json.dumps(told, indent=1) != json.dumps(bare, indent=1)
    assert (out / f"{name.removesuffix('.png')}_detections.png").is_file()
    assert main(args) == 0  # no names: every image of the dataset
    rows = json.loads((out / "detections.json").read_text())
    assert {row["image_id"] for row in rows} <= set(data.image_ids) and len(rows) > len(told)
    capsys.readouterr()
    assert main([*args[:-1], str(tmp_path / "refused"), "nothere.png"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no image 'nothere.png'" in err[0], err
    assert not (tmp_path / "refused").exists()


@pytest.mark.parametrize("with_depth", [False, True])
def test_a_rotations_origin_is_learned_as_a_point_of_its_axis_line_and_lifted_back(with_depth):
    """`origin_targets` places the origin at the axis line's point nearest the box's ray
    (relative to the box's front, with depth); `lift_origins` must give back a point of
    that line under the same intrinsics (and fronts)."""
    from kitchen_sim.camera import Intrinsics

    rng = np.random.default_rng(0)
    k = Intrinsics(220.0, 220.0, 160.0, 120.0, 320, 240)
    n = 64
    corner = rng.uniform([0, 0], [280, 200], size=(n, 2))
    boxes = np.concatenate([corner, corner + rng.uniform(4, 40, size=(n, 2))], 1)
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    origins = rng.uniform([-1, -1, 1], [1, 1, 3], size=(n, 3))
    front = rng.uniform(0.8, 3.0, size=n) if with_depth else None
    intrinsics = torch.tensor([[k.fx, k.fy, k.cx, k.cy]] * n)
    targets = origin_targets(
        torch.from_numpy(boxes).float(),
        torch.from_numpy(axes).float(),
        torch.from_numpy(origins).float(),
        intrinsics,
        None if front is None else torch.from_numpy(front).float(),
    )
    if with_depth:  # the depth's own scale is gone: what is left is the image's
        plain = origin_targets(
            torch.from_numpy(boxes).float(),
            torch.from_numpy(axes).float(),
            torch.from_numpy(origins).float(),
            intrinsics,
        )
        assert not torch.allclose(targets, plain)
    lifted = lift_origins(boxes, targets.numpy(), k, front)
    offset = lifted - origins
    off_line = offset - (offset * axes).sum(1, keepdims=True) * axes
    np.testing.assert_allclose(np.linalg.norm(off_line, axis=1), 0.0, atol=2e-4)
    assert (lifted[:, 2] > 0).all()


def test_the_motion_heads_train_and_their_detections_carry_motion(trained, tiny_dataset):
    run, checkpoint = trained
    log = _rows(run / "log.csv")
    losses = ("loss_motion_type", "loss_motion_axis", "loss_motion_origin")
    for loss in (*losses, "loss_motion_origin_depth", "loss_motion_hinge"):  # it has depth
        first, last = (np.mean([row[loss] for row in rows]) for rows in (log[:5], log[-5:]))
        assert last < 0.7 * first, loss  # on 8 images the epochs' losses jump: five at a time
    detector = Detector.from_checkpoint(checkpoint, score_threshold=0.01)
    assert detector.predicts_motion
    seen = load_detection_data(tiny_dataset)
    assert seen.depth is not None and seen.poses is not None
    det = detector(seen.rgb(0), intrinsics=seen.intrinsics[0])
    assert det.motion is not None and len(det.motion) == len(det) > 0
    rotations = det.motion.types == 0
    assert np.isnan(det.motion.origins[~rotations]).all()
    assert not np.isnan(det.motion.origins[rotations]).any()
    # told the depth and which way is up: origins placed from the depth, axes upright
    camera = seen.camera(0)
    sensed = detector(seen.rgb(0), **camera).motion
    assert sensed is not None and rotations.any()
    np.testing.assert_array_equal(sensed.types, det.motion.types)
    assert not np.allclose(sensed.origins[rotations], det.motion.origins[rotations])
    moving = sensed.axes[sensed.types >= 0] @ camera["up"]
    assert np.all(np.isclose(np.abs(moving), 1.0, atol=1e-5) | np.isclose(moving, 0.0, atol=1e-5))
    results = detect_dataset(detector, seen)
    scores = evaluate_results(results, 0.3, 160, 120)["motion"]
    assert scores is not None and 0 <= scores["maod"] <= scores["mao"] <= scores["ma"]
    assert scores["ma"] <= scores["m"] <= scores["pdet"]


def test_the_motion_heads_leave_the_detectors_own_training_as_it_was(tiny_dataset, tmp_path):
    """The motion heads learn from the features with their gradient stopped and their own
    gradient clipped apart: the detector's weights come out as a run without them gives."""
    from safetensors.torch import load_file

    data = load_detection_data(tiny_dataset)
    weights = {}
    for motion in (True, False):
        config = dataclasses.replace(
            TINY, epochs=2, params=dataclasses.replace(TINY.params, motion=motion)
        )
        weights[motion] = load_file(str(train_rcnn(data, tmp_path / str(motion), config)))
    heads = {k for k in weights[True] if k.startswith("roi_heads.motion_head.")}
    assert heads and set(weights[True]) - heads == set(weights[False])
    for key, value in weights[False].items():
        torch.testing.assert_close(weights[True][key], value, rtol=0, atol=0, msg=key)


def test_a_part_turned_in_place_turns_about_its_box_centres_front():
    """With depth, a tap's (a rocker's) origin is the box centre at its front's depth,
    whatever the head says, and a stove knob's, round, a radius (half its box's width)
    further along the ray; a door handle's is the head's, placed from the depth of the
    handle's front."""
    from dfsu.learned.rcnn import box_motions
    from kitchen_sim.camera import Intrinsics, front_depths

    k = Intrinsics(220.0, 220.0, 160.0, 120.0, 320, 240)
    depth = np.full((240, 320), 1.6, np.float32)
    depth[100:140, 140:180] = 1.5  # the knob, standing out of its panel
    boxes = np.array([[140.0, 100.0, 180.0, 140.0]] * 3)
    raw = np.zeros((3, 12), np.float32)
    raw[:, 1] = 5.0  # a rotation
    raw[:, 3:6] = [0.0, 0.0, -1.0]  # about the line of sight
    raw[:, 9:12] = [0.1, 0.0, 0.05]  # 0.1 of the depth to the right, a little behind
    labels = np.array([4, 3, 2])  # turn_water, turn_fire, wrap_grasp_open
    motion = box_motions(boxes, raw, k, depth, labels=labels)
    front = front_depths(depth, boxes)
    np.testing.assert_allclose(front, 1.5)
    np.testing.assert_allclose(motion.origins[0], [0.0, 0.0, 1.5], atol=1e-5)
    radius = 40 / 2 * 1.5 / 220  # m: half the knob's 40 px at its front's depth
    np.testing.assert_allclose(motion.origins[1], [0.0, 0.0, 1.5 + radius], atol=1e-5)
    np.testing.assert_allclose(motion.origins[2], [0.15, 0.0, 1.5 * np.exp(0.05)], atol=1e-5)
    plain = box_motions(boxes, raw, k)  # no depth: the image's own origins (raw[:, 6:9])
    np.testing.assert_allclose(plain.origins[:, 2], 1.0, atol=1e-5)


def test_a_hinge_is_put_its_distance_from_the_handle_on_the_side_its_axis_says(shut_doors):
    """A shut door's or flap's hinge (the label's axis line) lies the label's distance
    (`hinge_targets`) from its handle's front point, in the plane of the surface fitted
    about the handle, on the side its oriented axis swings the handle out from: placed so,
    within 3 cm of the label's line; with the axis flipped, on the other side."""
    from kitchen_sim.camera import front_depths

    near, far = [], []
    for view in shut_doors:
        anns, k, boxes, normals = view["anns"], view["k"], view["boxes"], view["normals"]
        front = front_depths(view["depth"], boxes)
        fronts = lift_origins(boxes, np.zeros((len(boxes), 3)), k, front)
        axes = np.array([a["motion"]["axis"] for a in anns])
        origins = np.array([a["motion"]["origin"] for a in anns])
        distances = (
            hinge_targets(
                *(torch.from_numpy(np.asarray(v, np.float32)) for v in (boxes, axes, origins)),
                torch.tensor([[k.fx, k.fy, k.cx, k.cy]] * len(boxes)),
                torch.from_numpy(front).float(),
            )
            .exp()
            .numpy()
        )
        n, opens = len(anns), np.ones(len(anns), bool)
        for sign, out in ((1.0, near), (-1.0, far)):
            guess = BoxMotions(np.zeros(n), sign * axes, np.zeros((n, 3)), np.ones(n))
            made = guess.upright(view["up"], normals, opens, view["points"], fronts, distances)
            for axis, origin, placed, d, nrm in zip(
                axes, origins, made.origins, distances, normals, strict=True
            ):
                if np.isfinite(nrm).all():
                    off = placed - origin
                    out.append((np.linalg.norm(off - (off @ axis) * axis), d))
    assert len(near) >= 3 and max(e for e, _ in near) < 0.03, near
    assert all(e > d for e, d in far), far
