"""The paper's training protocol, for both classification modes.

SGD with momentum; learning rate 0.005 for the body and 0.05 for the new final layer,
divided by 10 after epoch 40 and again after epoch 60, stopping at 70 (the "paper" preset);
the "quick" preset scales epochs and data for a 2-core CPU. Each epoch logs loss and
validation top-1 / top-5 error to CSV; a run resumes from its last finished epoch.

Run folder::

    RUN/config.json
    RUN/round1/samples.npz  log.csv  model.safetensors   (model written last: round done)
    RUN/round1/state.pt      while the round trains: weights, optimiser, epoch
    RUN/round2/...           samples = round 1's plus its hard examples (see mining.py)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from dfsu.core.checkpoint import CheckpointMeta, DetectorConfig, save_checkpoint
from dfsu.core.data import DetectionData
from dfsu.core.detector import image_tensor
from dfsu.core.proposals import ProposalParams
from dfsu.core.runs import check_finite, load_epoch_state, read_log, save_epoch_state, write_log
from dfsu.paper.detect import crop_regions
from dfsu.paper.models import RegionClassifier
from dfsu.paper.samples import RegionSamples


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on (recorded in `RUN/config.json`)."""

    backbone: str = "small"
    mode: str = "crop"
    crop_size: int | None = None
    epochs: int = 70
    milestones: tuple[int, ...] = (40, 60)
    lr_body: float = 0.005
    lr_last: float = 0.05
    momentum: float = 0.9
    weight_decay: float = 5e-4
    batch_size: int = 128
    val_fraction: float = 0.02
    backgrounds_per_image: int = 100
    proposal_positives: bool = False
    proposals_per_label: int = 3
    rounds: int = 3
    hard_negatives_per_image: int = 100
    seed: int = 0
    pretrained: bool = True
    proposals: ProposalParams = field(default_factory=ProposalParams)
    detector: DetectorConfig = field(default_factory=DetectorConfig)

    def __post_init__(self) -> None:
        if self.mode not in ("crop", "shared"):
            raise ValueError(f"mode must be 'crop' or 'shared', got {self.mode!r}")
        if self.rounds < 1 or self.epochs < 1:
            raise ValueError("rounds and epochs must be >= 1")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        return cls(
            **{
                **d,
                "milestones": tuple(d["milestones"]),
                "proposals": ProposalParams(**d["proposals"]),
                "detector": DetectorConfig(**d["detector"]),
            }
        )


PRESETS: dict[str, TrainConfig] = {
    # the paper: VGG-S, 224-px crops, 70 epochs, quality proposals (a GPU's work)
    "paper": TrainConfig(backbone="vgg_s"),
    # a 2-core CPU (`dfsu train` and `dfsu reproduce` alike): the small network on 48-px
    # crops, 5 epochs scheduled like the paper's 70, fewer background and hard-negative boxes
    # per image, proposals among the positives, fast selective search's first 600 proposals
    # (recall at IoU 0.5 on kitchen-test: 0.83 for 500, 0.86 for 700, 0.87 for all ~1150)
    "quick": TrainConfig(
        backbone="small",
        crop_size=48,
        epochs=5,
        milestones=(3, 4),
        batch_size=64,
        backgrounds_per_image=40,
        hard_negatives_per_image=40,
        proposal_positives=True,
        proposals=ProposalParams(mode="fast", max_proposals=600),
    ),
}


@dataclass
class EpochLog:
    epoch: int
    train_loss: float
    val_top1_error: float
    val_top5_error: float
    lr_body: float
    lr_last: float
    samples_per_s: float
    seconds: float


def _scheduler(opt: torch.optim.Optimizer, config: TrainConfig) -> Any:
    return torch.optim.lr_scheduler.MultiStepLR(opt, milestones=list(config.milestones), gamma=0.1)


# a round's training crops are cut once and kept when they fit in this many bytes (the quick
# preset's 19k 48-px crops: 530 MB, 7 s of each 26-s epoch to cut), else in every batch
CROP_CACHE_BYTES = 2 << 30


def _cut(data: DetectionData, samples: RegionSamples, idx: np.ndarray, size: int) -> torch.Tensor:
    """The crops `[len(idx), 3, size, size]` of samples `idx`, image by image (a crop is the
    same cut alone or beside any others)."""
    crops = torch.empty((len(idx), 3, size, size))
    for i in np.unique(samples.image_index[idx]):
        sel = np.nonzero(samples.image_index[idx] == i)[0]
        boxes = torch.from_numpy(samples.boxes[idx[sel]])
        crops[torch.from_numpy(sel)] = crop_regions(image_tensor(data.images[i]), boxes, size)
    return crops


def _crop_batches(
    data: DetectionData,
    samples: RegionSamples,
    batch: int,
    order: np.ndarray,
    size: int,
    flip: np.ndarray | None = None,
    cut: torch.Tensor | None = None,
):
    """Yield (crops, labels) for samples in `order`: from `cut` (every sample's crop), or
    cut per batch."""
    for start in range(0, len(order), batch):
        idx = order[start : start + batch]
        crops = cut[torch.from_numpy(idx)] if cut is not None else _cut(data, samples, idx, size)
        if flip is not None:
            f = torch.from_numpy(flip[start : start + batch])
            crops[f] = crops[f].flip(-1)
        yield crops, torch.from_numpy(samples.labels[idx])


def _shared_batches(
    data: DetectionData, samples: RegionSamples, batch: int, rng: np.random.Generator
):
    """Yield (image index, boxes, labels): per image, its positives and up to `batch`
    samples in all (a quarter positives, as Fast R-CNN samples)."""
    for i in rng.permutation(len(data)):
        sel = np.nonzero(samples.image_index == i)[0]
        if not len(sel):
            continue
        pos, neg = sel[samples.labels[sel] > 0], sel[samples.labels[sel] == 0]
        n_pos = min(len(pos), max(1, batch // 4))
        chosen = np.concatenate(
            [
                rng.choice(pos, n_pos, replace=False) if n_pos else pos[:0],
                rng.choice(neg, min(len(neg), batch - n_pos), replace=False),
            ]
        )
        yield (
            int(i),
            torch.from_numpy(samples.boxes[chosen]),
            torch.from_numpy(samples.labels[chosen]),
        )


@torch.no_grad()
def evaluate_samples(
    model: RegionClassifier, data: DetectionData, samples: RegionSamples, config: TrainConfig
) -> tuple[float, float]:
    """Top-1 and top-5 classification error on `samples`."""
    model.eval()
    if not len(samples):
        return float("nan"), float("nan")
    logits = []
    order = np.arange(len(samples))
    if config.mode == "crop":
        for crops, _ in _crop_batches(data, samples, 256, order, model.crop_size):
            logits.append(model(crops))
        out = torch.cat(logits)
    else:
        out = torch.empty((len(samples), model.last_layer().out_features))
        for i in np.unique(samples.image_index):
            sel = np.nonzero(samples.image_index == i)[0]
            out[torch.from_numpy(sel)] = model.classify_regions(
                image_tensor(data.images[i]),
                torch.from_numpy(samples.boxes[sel]),
                config.detector.shared_scale,
            )
    labels = torch.from_numpy(samples.labels)
    top5 = out.topk(5, dim=1).indices
    top1_err = float((top5[:, 0] != labels).float().mean())
    top5_err = float((top5 != labels[:, None]).all(dim=1).float().mean())
    return top1_err, top5_err


def train_round(
    model: RegionClassifier,
    data: DetectionData,
    samples: RegionSamples,
    config: TrainConfig,
    folder: Path,
    round_index: int,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[EpochLog]:
    """Train `model` on `samples` for `config.epochs` epochs, resuming from `folder/state.pt`.

    Returns:
        The per-epoch log (also in `folder/log.csv`).
    """
    folder.mkdir(parents=True, exist_ok=True)
    train, val = samples.split(config.val_fraction, config.seed + round_index)
    opt = torch.optim.SGD(
        model.parameter_groups(config.lr_body, config.lr_last),
        momentum=config.momentum,
        weight_decay=config.weight_decay,
    )
    sched = _scheduler(opt, config)
    history: list[EpochLog] = []
    start_epoch = 0
    state_path = folder / "state.pt"
    if state_path.is_file():
        start_epoch, rows = load_epoch_state(state_path, model, opt, sched)
        history = [EpochLog(**row) for row in rows]
    loss_fn = nn.CrossEntropyLoss()
    size, cut = model.crop_size, None
    fits = len(train) * 3 * size * size * 4 <= CROP_CACHE_BYTES
    if config.mode == "crop" and fits and start_epoch < config.epochs:
        cut = _cut(data, train, np.arange(len(train)), size)
    for epoch in range(start_epoch, config.epochs):
        rng = np.random.default_rng([config.seed, round_index, epoch])
        torch.manual_seed(int(rng.integers(2**31)))
        model.train()
        t0 = time.perf_counter()
        total, seen = 0.0, 0
        lrs = [g["lr"] for g in opt.param_groups]
        if config.mode == "crop":
            order = rng.permutation(len(train))
            flip = rng.random(len(train)) < 0.5
            batches = (
                (model(c), y)
                for c, y in _crop_batches(data, train, config.batch_size, order, size, flip, cut)
            )
        else:
            batches = (
                (
                    model.classify_regions(
                        image_tensor(data.images[i]), b, config.detector.shared_scale
                    ),
                    y,
                )
                for i, b, y in _shared_batches(data, train, config.batch_size, rng)
            )
        for logits, labels in batches:
            loss = loss_fn(logits, labels)
            check_finite(loss, f"round {round_index} epoch {epoch + 1}", "lr_body and lr_last")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(labels)
            seen += len(labels)
            if progress is not None:
                progress(f"round {round_index} epoch {epoch + 1}/{config.epochs}", seen, len(train))
        sched.step()
        seconds = time.perf_counter() - t0
        top1, top5 = evaluate_samples(model, data, val, config)
        history.append(
            EpochLog(
                epoch + 1, total / max(seen, 1), top1, top5, lrs[0], lrs[1], seen / seconds, seconds
            )
        )
        rows = [asdict(h) for h in history]
        write_log(folder / "log.csv", rows)
        save_epoch_state(state_path, epoch + 1, rows, model, opt, sched)
    return history


def finish_round(
    model: RegionClassifier,
    config: TrainConfig,
    folder: Path,
    round_index: int,
    samples: RegionSamples,
) -> Path:
    """Write the round's checkpoint (its completion mark) and drop the resume state."""
    path = folder / "model.safetensors"
    meta = CheckpointMeta(
        config.backbone,
        model.crop_size,
        config.mode,
        proposals=config.proposals,
        detector=config.detector,
        round=round_index,
        extra={"train": config.to_dict(), "samples": samples.counts()},
    )
    save_checkpoint(path, model, meta)
    (folder / "state.pt").unlink(missing_ok=True)
    return path


def plot_training_curves(run: Path, rounds: int, out: Path) -> None:
    """The paper's training-curve figure: loss and validation top-1 / top-5 error per
    epoch, one line per round."""
    from kitchen_sim.visualize import pyplot, save_figure

    fig, (ax_loss, ax_err) = pyplot().subplots(1, 2, figsize=(11, 4))
    for r in range(1, rounds + 1):
        log = run / f"round{r}" / "log.csv"
        if not log.is_file():
            continue
        rows = read_log(log)
        epochs = [row["epoch"] for row in rows]
        ax_loss.plot(epochs, [row["train_loss"] for row in rows], label=f"round {r}")
        ax_err.plot(epochs, [row["val_top1_error"] for row in rows], label=f"round {r} top-1")
        ax_err.plot(epochs, [row["val_top5_error"] for row in rows], "--", label=f"round {r} top-5")
    ax_loss.set(xlabel="epoch", ylabel="training loss", title="loss")
    ax_err.set(xlabel="epoch", ylabel="validation error", title="validation error", ylim=(0, 1))
    ax_loss.legend()
    ax_err.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out)
