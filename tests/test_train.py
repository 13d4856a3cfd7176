import dataclasses
import json
import pickle
from itertools import product

import numpy as np
import pytest
import torch

from dfsu.cli import main
from dfsu.core.checkpoint import DetectorConfig
from dfsu.core.data import load_detection_data
from dfsu.core.detector import image_tensor
from dfsu.core.proposals import ProposalParams
from dfsu.core.runs import RunMismatch, claim_run, read_log
from dfsu.paper.detect import crop_regions
from dfsu.paper.mining import train_rounds
from dfsu.paper.samples import HARD_NEGATIVE, HARD_POSITIVE
from dfsu.paper.train import TrainConfig

pytestmark = pytest.mark.trains  # run again under each CPU kernel set (.ci/kernels)

TINY = TrainConfig(
    backbone="small",
    crop_size=32,
    epochs=12,
    milestones=(9,),
    batch_size=32,
    backgrounds_per_image=20,
    val_fraction=0.2,
    rounds=1,
    proposals=ProposalParams(mode="fast", max_proposals=300),
)


@pytest.fixture(scope="module")
def data(tiny_dataset):
    return load_detection_data(tiny_dataset)


@pytest.fixture(scope="module")
def one_round(data, tmp_path_factory, monkeypatch_module):
    run = tmp_path_factory.mktemp("run")
    results = train_rounds(data, run, TINY)
    return run, results


@pytest.fixture(scope="module")
def monkeypatch_module(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("DFSU_CACHE", str(tmp_path_factory.mktemp("cache")))
    yield mp
    mp.undo()


def test_a_tiny_training_run_beats_chance_on_held_out_samples(data, one_round):
    from dfsu.core.detector import load_checkpoint
    from dfsu.paper.samples import RegionSamples

    run, results = one_round
    model, meta = load_checkpoint(results[0].checkpoint)
    assert meta.round == 1 and meta.extra["samples"]["labelled"] > 0
    samples = RegionSamples.load(run / "round1" / "samples.npz")
    _, val = samples.split(TINY.val_fraction, TINY.seed + 1)
    with torch.no_grad():
        probs = torch.cat(
            [
                model(
                    crop_regions(
                        image_tensor(data.images[i]),
                        torch.from_numpy(val.boxes[val.image_index == i]),
                        32,
                    )
                ).softmax(1)
                for i in np.unique(val.image_index)
            ]
        )
    order = np.concatenate(
        [np.nonzero(val.image_index == i)[0] for i in np.unique(val.image_index)]
    )
    labels = val.labels[order]
    pred = probs.argmax(1).numpy()
    fg = 1 - probs[:, 0].numpy()
    pos, neg = fg[labels > 0], fg[labels == 0]
    auc = np.mean([(a > b) + 0.5 * (a == b) for a, b in product(pos, neg)])
    top5 = probs[:, 1:].topk(5).indices.numpy() + 1
    hit5 = np.mean([lab in row for lab, row in zip(labels, top5, strict=True) if lab > 0])
    print(
        f"[{torch.backends.cpu.get_cpu_capability()}] held out: foreground AUC {auc:.2f}, "
        f"top-5 among functional classes {hit5:.2f}, "
        f"accuracy {(pred == labels).mean():.2f}"
    )
    assert auc > 0.8  # functional areas outrank background (chance: 0.5)
    assert hit5 > 0.6  # the right function among the top 5 of 11 (chance: 5/11 = 0.45)
    log = read_log(run / "round1" / "log.csv")
    assert len(log) == TINY.epochs and log[-1]["train_loss"] < log[0]["train_loss"]
    assert log[-1]["lr_body"] == pytest.approx(0.0005)  # divided by 10 after the milestone


def test_the_second_round_holds_the_first_rounds_hard_negatives(data, one_round, tmp_path):
    from dfsu.paper.samples import RegionSamples

    run, _ = one_round
    config = dataclasses.replace(
        TINY, rounds=2, epochs=2, milestones=(1,), detector=DetectorConfig(score_threshold=0.05)
    )
    # continue the finished round one under a two-round configuration, in a copy
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    (copy / "config.json").unlink()
    results = train_rounds(data, copy, config)
    first = RegionSamples.load(copy / "round1" / "samples.npz")
    second = RegionSamples.load(copy / "round2" / "samples.npz")
    assert np.array_equal(second.boxes[: len(first)], first.boxes)  # round one's set, then
    hard = second.origin[len(first) :]
    assert (hard == HARD_NEGATIVE).any() and set(hard.tolist()) <= {HARD_NEGATIVE, HARD_POSITIVE}
    assert (second.labels[len(first) :][hard == HARD_NEGATIVE] == 0).all()
    assert results[1].training_set_size == len(second) > len(first)


def test_a_run_refuses_another_configuration(data, one_round):
    run, _ = one_round
    with pytest.raises(RunMismatch):
        train_rounds(data, run, dataclasses.replace(TINY, epochs=3))


def test_a_run_of_fewer_rounds_takes_more(tmp_path):
    run = tmp_path / "run"
    claim_run(run, TINY.to_dict(), extensible=("rounds",))
    more = dataclasses.replace(TINY, rounds=TINY.rounds + 2).to_dict()
    claim_run(run, more, extensible=("rounds",))
    assert json.loads((run / "config.json").read_text())["rounds"] == TINY.rounds + 2
    with pytest.raises(RunMismatch):  # rounds are not all that may change
        claim_run(run, {**more, "epochs": TINY.epochs + 1}, extensible=("rounds",))
    with pytest.raises(RunMismatch):  # and only where the caller says so
        claim_run(run, TINY.to_dict())


def test_shared_feature_mode_trains(data, tmp_path):
    config = dataclasses.replace(TINY, mode="shared", epochs=3, milestones=(2,))
    results = train_rounds(data, tmp_path / "shared", config)
    log = read_log(tmp_path / "shared" / "round1" / "log.csv")
    assert log[-1]["train_loss"] < log[0]["train_loss"]
    assert results[0].checkpoint.is_file()


def test_a_diverging_run_stops_before_it_writes_a_checkpoint(data, tmp_path):
    config = dataclasses.replace(TINY, epochs=2, lr_body=1e6, lr_last=1e7)
    with pytest.raises(FloatingPointError, match="diverged at round 1 epoch"):
        train_rounds(data, tmp_path / "run", config)
    assert not (tmp_path / "run" / "round1" / "model.safetensors").exists()


def test_cli_train_then_detect(tiny_dataset, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DFSU_CACHE", str(tmp_path / "cache"))
    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "--data",
                str(tiny_dataset),
                "--out",
                str(run),
                "--epochs",
                "2",
                "--rounds",
                "1",
                "--num-images",
                "4",
                "--crop-size",
                "32",
                "--seed",
                "5",
                "--quiet",
            ]
        )
        == 0
    )
    assert "round 1" in capsys.readouterr().out
    assert json.loads((run / "config.json").read_text())["seed"] == 5
    assert (run / "training_curves.png").is_file()
    image = tiny_dataset / "images" / "000000.png"
    out = tmp_path / "det"
    assert (
        main(
            [
                "detect",
                "--checkpoint",
                str(run / "round1" / "model.safetensors"),
                str(image),
                "--out",
                str(out),
                "--threshold",
                "0.0",
            ]
        )
        == 0
    )
    results = json.loads((out / "detections.json").read_text())
    assert results and {"image_id", "category_id", "bbox", "score"} <= set(results[0])
    assert (out / "000000_detections.png").is_file()
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not a checkpoint")
    assert main(["detect", "--checkpoint", str(bad), str(image), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a readable safetensors" in err[0]


def test_a_checkpoint_detector_goes_straight_into_the_env(one_round, tmp_path, capsys):
    from dfsu.core.detector import Detector
    from kitchen_sim.detections import Detections
    from kitchen_sim.envs import KitchenReachEnv

    checkpoint = one_round[1][0].checkpoint
    detector = Detector.from_checkpoint(checkpoint, score_threshold=0.0, max_detections=20)
    assert detector.proposals == TINY.proposals and detector.config.max_detections == 20
    env = KitchenReachEnv(view_size=(96, 72), image=False, detector=detector, max_steps=3)
    obs, _ = env.reset(seed=0)
    assert isinstance(env.detections, Detections) and 0 < len(env.detections) <= 20
    assert np.allclose(Detections.from_array(obs["detections"]).scores, env.detections.scores)
    # and pickles, as spawned vector-env workers need
    again = pickle.loads(pickle.dumps(detector))(env.head_frame().rgb)
    assert np.array_equal(again.boxes, detector(env.head_frame().rgb).boxes)
    env.close()
    with pytest.raises(TypeError, match="no field"):
        Detector.from_checkpoint(checkpoint, threshold=0.2)
    out = tmp_path / "reach.json"
    args = ["reach-eval", "--checkpoint", str(checkpoint), "--episodes", "1", "--threshold", "0"]
    assert main([*args, "--width", "96", "--height", "72", "--out", str(out)]) == 0
    assert "detector policy" in capsys.readouterr().out
    assert json.loads(out.read_text())["summary"]["all"]["episodes"] == 1
    assert main(["reach-eval", "--checkpoint", str(tmp_path / "missing.safetensors")]) == 2
    assert "no checkpoint at" in capsys.readouterr().err


def test_crops_cut_once_per_round_train_the_same_weights_as_crops_cut_per_batch(
    data, tmp_path, monkeypatch
):
    import dfsu.paper.train as train_module
    from dfsu.core.detector import load_checkpoint

    config = dataclasses.replace(TINY, epochs=2, milestones=(1,))
    weights = []
    for limit in (train_module.CROP_CACHE_BYTES, 0):  # kept, then too big to keep
        monkeypatch.setattr(train_module, "CROP_CACHE_BYTES", limit)
        results = train_rounds(data, tmp_path / f"run{limit}", config)
        weights.append(load_checkpoint(results[0].checkpoint)[0].state_dict())
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
