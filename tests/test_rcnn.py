"""The learned detector (dfsu.rcnn): a tiny real training run on real renders."""

import csv
import dataclasses

import numpy as np
import pytest
import torch

from dfsu.checkpoint import CheckpointError, load_checkpoint
from dfsu.cli import main
from dfsu.data import load_detection_data
from dfsu.detector import Detector
from dfsu.evaluate import detect_dataset, evaluate_results
from dfsu.mining import RunMismatch
from dfsu.rcnn import RcnnParams, RcnnTrainConfig, build_rcnn, train_rcnn
from kitchen_sim.detections import Detections
from kitchen_sim.env import KitchenReachEnv
from kitchen_sim.generate import GenerateConfig, generate
from kitchen_sim.render import FAST_RENDER

TINY = RcnnTrainConfig(
    epochs=20,
    lr=2e-3,
    params=RcnnParams(fpn_channels=32, min_size=120, max_size=160, train_sizes=(120,)),
)


@pytest.fixture(scope="module")
def held_out(tmp_path_factory):
    """Four kitchen-test renders: scenes, palettes and layouts training never saw."""
    out = tmp_path_factory.mktemp("held") / "kitchen-test"
    config = GenerateConfig("kitchen-test", 4, width=160, height=120, render=FAST_RENDER)
    generate(out, config, progress=False)
    return load_detection_data(out)


@pytest.fixture(scope="module")
def trained(tiny_dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("rcnn")
    return run, train_rcnn(load_detection_data(tiny_dataset), run, TINY)


def _ap50(detector, data) -> float:
    return evaluate_results(detect_dataset(detector, data), 0.3, 160, 120)["coco"]["ap50"]


def test_a_tiny_training_run_beats_chance_on_held_out_renders(trained, held_out):
    run, checkpoint = trained
    log = _rows(run / "log.csv")
    assert len(log) == TINY.epochs and log[-1]["train_loss"] < 0.6 * log[0]["train_loss"]
    assert (run / "training_curves.png").is_file() and not (run / "state.pt").exists()
    learned = _ap50(Detector.from_checkpoint(checkpoint, score_threshold=0.01), held_out)
    with torch.random.fork_rng():
        torch.manual_seed(0)
        untrained = build_rcnn(TINY.params)  # ImageNet backbone, new heads: chance
    chance = _ap50(
        Detector(untrained, "rcnn", config=Detector.from_checkpoint(checkpoint).config), held_out
    )
    print(f"held-out AP@0.5: learned {learned:.3f}, untrained {chance:.3f}")
    assert learned > chance + 0.03


def _rows(path):
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def test_the_checkpoint_round_trips_and_refuses_damaged_files(trained, tmp_path):
    _, checkpoint = trained
    model, meta = load_checkpoint(checkpoint)
    assert meta.mode == "rcnn" and meta.rcnn == dataclasses.replace(TINY.params)
    image = [torch.rand(3, 120, 160)]
    again, _ = load_checkpoint(checkpoint)
    with torch.no_grad():
        a, b = model(image)[0], again(image)[0]
    assert torch.equal(a["boxes"], b["boxes"]) and torch.equal(a["scores"], b["scores"])
    damaged = tmp_path / "damaged.safetensors"
    damaged.write_bytes(checkpoint.read_bytes()[: checkpoint.stat().st_size // 3])
    with pytest.raises(CheckpointError, match=r"truncated|cannot be read"):
        load_checkpoint(damaged)


def test_it_drives_the_reaching_environment(trained):
    detector = Detector.from_checkpoint(trained[1], score_threshold=0.0)
    env = KitchenReachEnv(image_size=(160, 120), image=False, detector=detector, max_steps=2)
    obs, _ = env.reset(seed=0)
    assert isinstance(env.detections, Detections) and len(env.detections) > 0
    assert (np.diff(env.detections.scores) <= 0).all()
    assert obs["detections"][0, 4] >= 1
    env.close()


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


def _straight(data, config, run):
    train_rcnn(data, run, config)
    return run / "log.csv"


def test_cli_trains_the_learned_detector_and_refuses_mixed_arguments(
    tiny_dataset, tmp_path, capsys
):
    args = ["train", "--arch", "rcnn", "--data", str(tiny_dataset), "--out", str(tmp_path / "r")]
    assert main([*args, "--epochs", "1", "--num-images", "2", "--quiet"]) == 0
    assert "learned detector" in capsys.readouterr().out
    assert main([*args, "--backbone", "small"]) == 2
    assert "belong to --arch regions" in capsys.readouterr().err
