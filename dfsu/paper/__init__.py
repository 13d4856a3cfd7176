"""The paper's pipeline: selective-search proposals (`dfsu.core.proposals`), a region
classifier over them (`models`), trained in rounds of hard-negative mining (`samples`,
`train`, `mining`), and per-class NMS (`detect`). As a `dfsu.core.checkpoint.Pipeline` it
builds and runs the checkpoints of modes "crop" and "shared"."""

from __future__ import annotations

from typing import TYPE_CHECKING

from dfsu.paper.detect import detect
from dfsu.paper.models import build_model

if TYPE_CHECKING:
    from torch import nn

    from dfsu.core.checkpoint import CheckpointMeta
    from dfsu.core.detector import Detector

__all__ = ["build", "detect", "prepare"]


def build(meta: CheckpointMeta) -> nn.Module:
    return build_model(meta.backbone, meta.crop_size, pretrained=False)


def prepare(detector: Detector) -> None:
    """Nothing to set: `detect` reads the operating point from the detector."""
