"""Rounds of hard-negative mining, as in the paper: after each round, that round's detector
runs over the training images; its false positives (as background) and the labelled areas it
missed (as positives again) join the next round's training set. Each round starts from the
previous round's weights and keeps its own checkpoint; a finished round is never redone.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dfsu.core.data import DetectionData
from dfsu.core.detector import Detector, load_checkpoint
from dfsu.core.progress import Progress
from dfsu.core.proposals import cached_proposals
from dfsu.core.runs import claim_run
from dfsu.core.sampling import match
from dfsu.paper.models import build_model
from dfsu.paper.samples import (
    HARD_NEGATIVE,
    HARD_POSITIVE,
    RegionSamples,
    initial_samples,
)
from dfsu.paper.train import TrainConfig, finish_round, train_round
from kitchen_sim.dataset import write_bytes, write_json


@dataclass
class RoundResult:
    round: int
    checkpoint: Path
    samples: dict[str, int]
    training_set_size: int


def hard_examples(
    detector: Detector, data: DetectionData, per_image: int, progress: Progress | None = None
) -> RegionSamples:
    """The detector's false positives (best-scored first, at most `per_image` per image) as
    background, and the labelled areas it missed as positives."""
    out = RegionSamples.empty()
    for i in range(len(data)):
        det = detector(data.rgb(i))
        m = match(
            torch.from_numpy(det.boxes),
            torch.from_numpy(det.labels),
            torch.from_numpy(det.scores),
            torch.from_numpy(data.gt_boxes[i]),
            torch.from_numpy(data.gt_labels[i]),
        )
        fp = np.nonzero(~m.tp.numpy())[0]
        fp = fp[np.argsort(-det.scores[fp], kind="stable")][:per_image]
        fn = np.nonzero(m.false_negatives.numpy())[0]
        boxes = np.concatenate([det.boxes[fp], data.gt_boxes[i][fn]]).astype(np.float32)
        labels = np.concatenate([np.zeros(len(fp), np.int64), data.gt_labels[i][fn]])
        origin = np.concatenate(
            [np.full(len(fp), HARD_NEGATIVE, np.int8), np.full(len(fn), HARD_POSITIVE, np.int8)]
        )
        out = out.concat(RegionSamples(np.full(len(labels), i, np.int64), boxes, labels, origin))
        if progress is not None:
            progress("mining hard examples", i + 1, len(data))
    return out


def train_rounds(
    data: DetectionData, run: Path, config: TrainConfig, progress: Progress | None = None
) -> list[RoundResult]:
    """Train `config.rounds` rounds in `run`, resuming whatever was left unfinished; a run
    of fewer rounds under the same configuration otherwise goes on to the new count."""
    claim_run(run, config.to_dict(), extensible=("rounds",))
    results = []
    with torch.random.fork_rng():  # the new layers' initial weights follow config.seed
        torch.manual_seed(config.seed)
        model = build_model(config.backbone, config.crop_size, config.pretrained)
    for r in range(1, config.rounds + 1):
        folder = run / f"round{r}"
        folder.mkdir(exist_ok=True)
        checkpoint = folder / "model.safetensors"
        samples_path = folder / "samples.npz"
        if not samples_path.is_file():
            if r == 1:
                proposals = None
                if config.proposal_positives:
                    proposals = [
                        cached_proposals(data.rgb(i), config.proposals) for i in range(len(data))
                    ]
                samples = initial_samples(
                    data,
                    config.seed,
                    config.backgrounds_per_image,
                    proposals,
                    config.proposals_per_label,
                )
            else:
                previous = RegionSamples.load(run / f"round{r - 1}" / "samples.npz")
                detector = Detector.from_checkpoint(run / f"round{r - 1}" / "model.safetensors")
                samples = previous.concat(
                    hard_examples(detector, data, config.hard_negatives_per_image, progress)
                )
            write_bytes(samples_path, samples.to_bytes())
        samples = RegionSamples.load(samples_path)
        if not checkpoint.is_file():
            if r > 1:  # each round starts from the previous round's weights
                model, _ = load_checkpoint(run / f"round{r - 1}" / "model.safetensors")
            train_round(model, data, samples, config, folder, r, progress)
            finish_round(model, config, folder, r, samples)
        else:
            model, _ = load_checkpoint(checkpoint)
        results.append(RoundResult(r, checkpoint, samples.counts(), len(samples)))
    write_json(
        run / "rounds.json",
        [
            {
                "round": x.round,
                "checkpoint": str(x.checkpoint),
                "training_set_size": x.training_set_size,
                "samples": x.samples,
            }
            for x in results
        ],
    )
    return results
