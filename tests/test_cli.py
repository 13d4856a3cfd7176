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
