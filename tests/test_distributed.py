"""`dfsu train --arch rcnn` under torchrun: two real CPU processes (gloo) on a tiny set."""

import json
import os
import subprocess
import sys

import pytest

from dfsu.core import distributed
from dfsu.core.checkpoint import read_meta

pytestmark = pytest.mark.trains  # run again under each CPU kernel set (.ci/kernels)


def _torchrun(tmp_path, data, run, *extra):
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
        "-m", "dfsu.cli", "train", "--arch", "rcnn", "--data", str(data), "--out", str(run),
        "--quiet", *extra,
    ]  # fmt: skip
    return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)


def test_two_processes_train_one_checkpoint_in_step(tiny_dataset, tmp_path):
    run = tmp_path / "run"
    args = ["--epochs", "2", "--epoch-images", "8", "--num-images", "6", "--seed", "1"]
    proc = _torchrun(tmp_path, tiny_dataset, run, *args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # both ranks finished (their weights checked equal before rank 0 wrote them), one wrote
    assert proc.stdout.count("learned detector") == 2
    assert sorted(p.name for p in run.iterdir()) == [
        "config.json",
        "log.csv",
        "model.safetensors",
        "training_curves.png",
    ]
    meta = read_meta(run / "model.safetensors")
    assert meta.extra["processes"] == 2
    assert json.loads((run / "config.json").read_text())["processes"] == 2
    log = (run / "log.csv").read_text().splitlines()
    assert len(log) == 3  # a header and two epochs
    # a finished run is not trained again, by any rank
    again = _torchrun(tmp_path, tiny_dataset, run, *args)
    assert again.returncode == 0 and (run / "log.csv").read_text().splitlines() == log
    # another configuration in the same folder: every rank stops with the same one line
    other = _torchrun(tmp_path, tiny_dataset, run, "--epochs", "3", "--num-images", "6")
    assert other.returncode != 0 and "holds a run of another configuration" in other.stderr


def test_one_process_needs_no_process_group():
    assert (distributed.rank(), distributed.world_size()) == (0, 1)
    assert distributed.on_rank_zero(lambda: 7) == 7
    assert distributed.mean_over_ranks([1.0, 2.0]) == [1.0, 2.0]
    distributed.check_same_on_every_rank([])
