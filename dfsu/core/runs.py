"""Run folders that resume: the configuration a folder was claimed for, the per-epoch
state and log, and the divergence check, shared by every training loop."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import torch
from torch import nn

from dfsu.core.checkpoint import torch_load_safe
from kitchen_sim.dataset import write_bytes, write_json


class RunMismatch(Exception):
    """A run folder that was started with another configuration."""


def claim_run(
    run: Path,
    config: dict[str, Any],
    added: dict[str, Any] | None = None,
    extensible: tuple[str, ...] = (),
) -> None:
    """Make `run` the folder of a run of `config` (`RUN/config.json`); a folder that holds a
    run of another configuration raises `RunMismatch`. `added` names fields that came after
    runs were recorded, with the value such a run had; `extensible` names fields whose value
    may change without making it another run (the number of rounds: a round does not depend
    on how many follow), and the record takes the new value."""
    run.mkdir(parents=True, exist_ok=True)
    config_path = run / "config.json"
    wanted = json.loads(json.dumps(config))
    if not config_path.is_file():
        write_json(config_path, config)
        return
    recorded = {**(added or {}), **json.loads(config_path.read_text())}
    if {**recorded, **{k: wanted[k] for k in extensible}} != wanted:
        raise RunMismatch(
            f"{str(run)!r} holds a run of another configuration; use a new --out folder"
        )
    if recorded != wanted:
        write_json(config_path, config)


# -- per-epoch resume state, logs and the divergence check, shared with dfsu.learned.rcnn ----------
def check_finite(loss: torch.Tensor, where: str, rates: str) -> None:
    """Stop a diverged run (`FloatingPointError`) before it overwrites good weights."""
    if not torch.isfinite(loss):
        raise FloatingPointError(
            f"training diverged at {where} (loss {float(loss.detach())}); lower {rates}"
        )


def save_epoch_state(
    path: Path, epoch: int, history: list[dict[str, Any]], model: nn.Module, opt: Any, sched: Any
) -> None:
    """Write, atomically, what resuming after `epoch` finished epochs needs."""
    buf = io.BytesIO()
    torch.save(
        {
            "model": model.state_dict(),
            "optimizer": opt.state_dict(),
            "scheduler": sched.state_dict(),
            "epoch": epoch,
            "history": history,
        },
        buf,
    )
    write_bytes(path, buf.getvalue())


def load_epoch_state(
    path: Path, model: nn.Module, opt: Any, sched: Any
) -> tuple[int, list[dict[str, Any]]]:
    """Restore `save_epoch_state`'s model, optimiser and schedule; the finished epochs and
    their log rows."""
    state = torch_load_safe(path)
    model.load_state_dict(state["model"])
    opt.load_state_dict(state["optimizer"])
    sched.load_state_dict(state["scheduler"])
    return int(state["epoch"]), list(state["history"])


def write_log(path: Path, rows: list[dict[str, Any]]) -> None:
    """Per-epoch rows as CSV, the first row's keys as the header."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_bytes(path, buf.getvalue().encode())


def read_log(path: Path) -> list[dict[str, Any]]:
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
