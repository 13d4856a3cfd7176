import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image
from pycocotools.coco import COCO

from kitchen_sim.cli import main


def test_render_writes_every_output(tmp_path, capsys):
    out = tmp_path / "seed3"
    assert (
        main(
            [
                "render",
                "--seed",
                "3",
                "--width",
                "320",
                "--height",
                "240",
                "--shadow-size",
                "0",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    summary = capsys.readouterr().out.strip().splitlines()
    assert len(summary) == 1 and "labelled areas" in summary[0]
    rgb = np.asarray(Image.open(out / "rgb.png"))
    assert rgb.shape == (240, 320, 3)
    assert np.load(out / "depth.npy").shape == (240, 320)
    assert np.load(out / "segmentation.npy").dtype == np.int32
    assert Image.open(out / "segmentation.png").size == (320, 240)
    overlay = Image.open(out / "overlay.png")
    assert overlay.height == 240 and overlay.width > 320  # image plus legend
    coco = COCO(str(out / "annotations.json"))
    assert len(coco.getAnnIds()) > 5
    assert json.loads((out / "scene.json").read_text())["seed"] == 3


@pytest.mark.parametrize(
    "args, message",
    [
        (["--seed", "1", "--room", "moon"], "unknown room 'moon'"),
        (["--seed", "1", "--width", "0"], "positive integer"),
        (["--seed", "x"], "integer seed"),
        (["--seed", "1", "--out", "/proc/no/such/place"], "cannot write to output folder"),
    ],
)
def test_bad_input_is_one_line_and_nonzero(args, message, capsys, tmp_path):
    if "--out" not in args:
        args = [*args, "--out", str(tmp_path)]
    assert main(["render", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_console_script_prints_no_traceback(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "kitchen_sim.cli",
            "render",
            "--seed",
            "1",
            "--room",
            "moon",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1


def test_reach_eval_writes_results_and_a_video(tmp_path, capsys):
    out, video = tmp_path / "reach.json", tmp_path / "reach.gif"
    args = ["reach-eval", "--policy", "oracle", "--target", "turn_water", "--episodes", "2"]
    args += ["--width", "96", "--height", "72", "--out", str(out), "--video", str(video)]
    assert main(args) == 0
    table = capsys.readouterr().out
    assert "turn_water" in table and "oracle policy (true labels), 2 episodes" in table
    results = json.loads(out.read_text())
    assert results["summary"]["all"]["episodes"] == 2 and len(results["episodes"]) == 2
    assert {e["target"] for e in results["episodes"]} == {"turn_water"}
    gif = Image.open(video)
    assert gif.n_frames > 1 and gif.size == (96, 72)


def test_reach_eval_find_looks_around_first(tmp_path, capsys):
    out = tmp_path / "find.json"
    args = ["reach-eval", "--policy", "find", "--episodes", "1", "--out", str(out)]
    assert main(args) == 0
    assert "find policy (true labels), 1 episodes" in capsys.readouterr().out
    (episode,) = json.loads(out.read_text())["episodes"]
    assert episode["success"] and episode["detector_calls"] > 1


def test_reach_eval_act_reports_success_per_family(tmp_path, capsys):
    out, strip = tmp_path / "act.json", tmp_path / "act.png"
    args = ["reach-eval", "--task", "act", "--policy", "oracle", "--family", "drawer"]
    args += ["--episodes", "2", "--seed", "101", "--width", "160", "--height", "120"]
    assert main([*args, "--out", str(out), "--video", str(strip)]) == 0
    frames = np.asarray(Image.open(strip))
    assert frames.shape == (120, 6 * 160, 3)  # a filmstrip of the first episode
    assert not np.array_equal(frames[:, :160], frames[:, -160:])  # the arm has moved
    table = capsys.readouterr().out
    assert "drawer" in table and "oracle policy (true labels), 2 episodes" in table
    results = json.loads(out.read_text())
    assert results["task"] == "act" and set(results["summary"]) == {"drawer", "all"}
    assert all(e["family"] == "drawer" and "progress" in e for e in results["episodes"])
    assert results["episodes"][0]["success"]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--policy", "oracle", "--checkpoint", "x.safetensors"], "unrecognized arguments"),
        (["--task", "act", "--policy", "find"], "no 'find' policy"),
        (["--task", "act", "--policy", "oracle", "--target", "turn_water"], "not --target"),
        (["--policy", "oracle", "--family", "door"], "--family names an action"),
        (["--policy", "oracle", "--motion", "felt"], "--motion is how a held part moves"),
        (
            ["--task", "act", "--policy", "oracle", "--motion", "felt"],
            "goes with --policy detector",
        ),
        (["--task", "act", "--policy", "oracle", "--family", "window"], "invalid choice"),
        (["--policy", "oracle", "--episodes", "0"], "expected a positive integer"),
        (["--policy", "oracle", "--target", "sink"], "invalid choice: 'sink'"),
    ],
)
def test_bad_reach_eval_arguments(extra, message, capsys):
    assert main(["reach-eval", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
