"""A policy learned from the scripted skills' demonstrations, per action family: LeRobot's
ACT, trained by LeRobot's own trainer (`lerobot-train`) from scratch on Baxter's state and
the seen target (no images: an image backbone from scratch is more than 2 cores train in
hours, and pretrained ones cannot be downloaded here), scored on the benchmark's act tasks.

For each family: `kitchen-sim demos --family F --episodes N --no-images` (seeds from 0),
`lerobot-train` saving a checkpoint every `--save-every` steps, and each checkpoint over 25
validation episodes (development seeds, `VALIDATION`): the learning curve, training loss
and validation success, in the JSON and a plot. Runs in LeRobot's environment; every stage
resumes (demos, training by its checkpoints, each validation). The checkpoint best on
validation, one a task, is copied to `WORK/policies/act-F`, which the benchmark scores
(the benchmark's episodes choose nothing):

    .venv-lerobot/bin/python benchmarks/demos_curve.py --work out/demos-curve \\
        [--family drawer ...] [--demos 50] [--noise 0.3] [--steps 6000] [--save-every 2000] \\
        [--out benchmarks/results/demos_curve.json]
    .venv-lerobot/bin/kitchen-sim benchmark act --lerobot-policy out/demos-curve/policies \\
        --task act-drawer ... --workers 2
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from kitchen_sim import benchmark
from kitchen_sim.dataset import write_json
from kitchen_sim.demos import REPO_ID, DemoConfig, record_demos
from kitchen_sim.envs.act import FAMILIES

LEROBOT_POLICY = "kitchen_sim.demos:lerobot_policy"
# ACT, small enough for 2 cores: 128-wide, two encoder layers, chunks of 20 actions
# predicted at every step and ensembled over time (ACT's temporal ensembling: a grasp
# needs the closed loop); every input normalised (LeRobot leaves the environment state as
# it is by default)
ACT = {
    "policy.type": "act",
    "policy.chunk_size": 20,
    "policy.n_action_steps": 1,
    "policy.temporal_ensemble_coeff": 0.01,
    "policy.dim_model": 128,
    "policy.dim_feedforward": 512,
    "policy.n_heads": 4,
    "policy.n_encoder_layers": 2,
    "policy.n_vae_encoder_layers": 2,
    "policy.optimizer_lr": 3e-4,
    "policy.normalization_mapping": json.dumps(
        {"STATE": "MEAN_STD", "ENV": "MEAN_STD", "ACTION": "MEAN_STD"}
    ),
    "batch_size": 64,
}
# the episodes a checkpoint is chosen on: seeds of the act task no demonstration (from 0)
# and no benchmark episode (from 7,000,000) is drawn from
VALIDATION = range(1_000_000, 1_000_025)
LOG_EVERY = 200  # steps between the trainer's log lines
# a log line's loss and its step: the progress bar's count just before it (the line's own
# "step:1K" rounds to thousands)
LOSS = re.compile(r"(\d+)/\d+ \[[^\]]*\]INFO \S+ \S+ \S+ step:\S+ .*? loss:([0-9.]+)")


def train(demos: Path, out: Path, steps: int, save_every: int, seed: int) -> None:
    """`lerobot-train` on the demos, its log kept in `out/train.log` (resumed from its last
    checkpoint where one is saved)."""
    last = out / "checkpoints" / f"{steps:06d}"
    if last.is_dir():
        return
    args = {
        **ACT,
        "dataset.repo_id": REPO_ID,
        "dataset.root": demos,
        "policy.device": "cpu",
        "policy.push_to_hub": "false",
        "steps": steps,
        "save_freq": save_every,
        "log_freq": LOG_EVERY,
        "num_workers": 0,
        "wandb.enable": "false",
        "output_dir": out,
        "seed": seed,
    }
    if (out / "checkpoints/last").exists():
        args = {"config_path": out / "checkpoints/last/pretrained_model/train_config.json"}
        args["resume"] = "true"
    trainer = Path(sys.executable).with_name("lerobot-train")
    with open(out.with_name(out.name + ".log"), "a") as log:
        subprocess.run(
            [str(trainer), *(f"--{k}={v}" for k, v in args.items())],
            stdout=log,
            stderr=subprocess.STDOUT,
            check=True,
        )


def losses(log: Path) -> list[tuple[int, float]]:
    """(step, loss) from the trainer's log lines, one every `LOG_EVERY` steps (a step
    logged again, by a resumed run, as it was last)."""
    found = LOSS.finditer(log.read_text() if log.is_file() else "")
    return sorted({int(m.group(1)): float(m.group(2)) for m in found}.items())


def validate(checkpoint: Path, family: str, out: Path) -> float:
    """The checkpoint's success over `VALIDATION` episodes of the family's act task from
    development seeds (none of the demonstrations', none of the benchmark's): where a
    checkpoint is chosen. Kept in `out` (resumes)."""
    if out.is_file():
        return float(json.loads(out.read_text())["success_once"])
    policy_args = {"path": str(checkpoint / "pretrained_model")}
    runner = benchmark.Episodes(LEROBOT_POLICY, policy_args)
    episodes = [runner.run(f"act-{family}", s) for s in VALIDATION]
    success = sum(e["success_once"] for e in episodes) / len(episodes)
    write_json(out, {"policy_args": policy_args, "success_once": success, "episodes": episodes})
    return success


def plot(curves: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_loss, ax_success) = plt.subplots(1, 2, figsize=(10, 3.6))
    for family, c in curves.items():
        if c["loss"]:
            ax_loss.plot(*zip(*c["loss"], strict=True), label=family)
        ax_success.plot(
            [p["step"] for p in c["checkpoints"]],
            [100 * p["validation"] for p in c["checkpoints"]],
            marker="o", label=f"{family} (kept: step {c['chosen_step']})",
        )  # fmt: skip
    ax_loss.set(xlabel="training step", ylabel="training loss", yscale="log")
    ax_success.set(xlabel="training step", ylabel="success, 25 validation episodes (%)")
    ax_success.set_ylim(0, 100)
    ax_success.axhline(42, color="grey", linestyle=":", linewidth=1)
    ax_success.legend(fontsize=8)
    noise = {c["noise"] for c in curves.values()}
    fig.suptitle(
        "ACT from 50 scripted demonstrations a family (LeRobot's trainer"
        + (f"; DART noise {noise.pop()})" if len(noise) == 1 else ")")
    )
    fig.tight_layout()
    buf = path.with_name("." + path.name)
    fig.savefig(buf, dpi=110, format="png")
    plt.close(fig)
    buf.replace(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, required=True)
    parser.add_argument("--family", action="append", choices=FAMILIES)
    parser.add_argument("--demos", type=int, default=50)
    parser.add_argument(
        "--noise", type=float, default=0.0, help="DART noise on the demonstrations' actions"
    )
    parser.add_argument("--steps", type=int, default=6000)
    parser.add_argument("--save-every", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/demos_curve.json"))
    args = parser.parse_args()
    curves: dict[str, Any] = {}
    for family in args.family or FAMILIES:
        work = args.work / family
        # each stage's time, where this or an earlier run did it from the start
        seconds_path = work / "seconds.json"
        seconds = json.loads(seconds_path.read_text()) if seconds_path.is_file() else {}
        demos = work / "demos"
        config = DemoConfig(args.demos, 0, family, images=False, noise=args.noise)
        fresh, started = not (demos / "demos.json").is_file(), time.perf_counter()
        record_demos(demos, config, progress=False)  # or finish a stopped run
        if fresh:
            seconds["demos"] = time.perf_counter() - started
        fresh, started = not (work / "train/checkpoints").is_dir(), time.perf_counter()
        train(demos, work / "train", args.steps, args.save_every, args.seed)  # or resume it
        if fresh:
            seconds["train"] = time.perf_counter() - started
        write_json(seconds_path, seconds)
        checkpoints = sorted(p for p in (work / "train/checkpoints").iterdir() if p.name.isdigit())
        points = []
        for ckpt in checkpoints:
            point = {"step": int(ckpt.name)}
            point["validation"] = validate(ckpt, family, work / f"val-{ckpt.name}.json")
            points.append(point)
            print(f"{family} step {point['step']}: {100 * point['validation']:.0f}%", flush=True)
        # the checkpoint best on validation (the earlier of equals): the one the benchmark
        # scores (`kitchen-sim benchmark act --lerobot-policy WORK/policies`)
        chosen = max(points, key=lambda p: (p["validation"], -p["step"]))["step"]
        policy = args.work / "policies" / f"act-{family}"
        staged = policy.with_name(policy.name + ".part")
        shutil.rmtree(staged, ignore_errors=True)
        shutil.copytree(work / f"train/checkpoints/{chosen:06d}/pretrained_model", staged)
        shutil.rmtree(policy, ignore_errors=True)
        staged.rename(policy)
        curves[family] = {
            "demos": args.demos,
            "noise": args.noise,
            "seconds": seconds,
            "loss": losses(work / "train.log"),
            "checkpoints": points,
            "chosen_step": chosen,
        }
        record = {
            "benchmark": "demos_curve",
            "act": ACT,
            "steps": args.steps,
            "machine": benchmark.machine(),
            "date": time.strftime("%Y-%m-%d"),
            "curves": curves,
        }
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.out, record)
        plot(curves, args.out.with_suffix(".png"))


if __name__ == "__main__":
    main()
