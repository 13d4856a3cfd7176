"""Checkpoints that are safe to load: weights in safetensors, with what inference needs
(architecture, crop size, classification mode, proposal and detector settings, category
names) and the version stored beside them in its metadata.

Loading never unpickles anything, so a foreign file cannot run code; a truncated, foreign or
mismatched file gets a `CheckpointError` that says what is wrong.

This module is the format alone; `dfsu.core.detector.load_checkpoint` builds the model a
checkpoint holds through the pipeline its mode names.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

from dfsu import __version__
from dfsu.core.proposals import ProposalParams
from kitchen_sim.ontology import CATEGORIES

FORMAT = "dfsu-region-classifier"
FORMAT_VERSION = 2  # 2: typed proposal and detector settings (1 kept them in extra.train)

BACKBONES = ("vgg_f", "vgg_s", "efficientnet_lite0", "small")
MODES = ("crop", "shared", "rcnn")


class CheckpointError(Exception):
    """A checkpoint that cannot be used, and why."""


@dataclass(frozen=True)
class DetectorConfig:
    """Operating point of the detector.

    Attributes:
        score_threshold: keep detections whose class probability is at least this.
        nms_iou: per-class non-maximum suppression overlap.
        max_detections: per image, best first.
        batch: regions classified at once.
        shared_scale: image scale for the shared-feature trunk.
    """

    score_threshold: float = 0.5
    nms_iou: float = 0.3
    max_detections: int = 100
    batch: int = 256
    shared_scale: float = 1.0


@dataclass(frozen=True)
class CheckpointMeta:
    """What a checkpoint's weights mean.

    Attributes:
        backbone: one of `BACKBONES`.
        crop_size: side of the square crops, pixels.
        mode: "crop" (per-crop, R-CNN) or "shared" (RoIAlign on shared features) for the
            paper's pipeline; "rcnn" for the learned one (`dfsu.learned.rcnn`).
        proposals: the region proposals the classifier was trained on and runs over.
        detector: the operating point (score threshold, NMS, batch, shared-trunk scale).
        rcnn: the learned pipeline's architecture and scale (mode "rcnn" only), as
            `dfsu.learned.rcnn.RcnnParams` fields.
        categories: category names by id 1..11 (the contract).
        round: hard-negative mining round that produced it (1-based).
        extra: a record of how it was made (training configuration, sample counts); nothing
            that inference reads.
    """

    backbone: str
    crop_size: int
    mode: str
    proposals: ProposalParams = ProposalParams()
    detector: DetectorConfig = DetectorConfig()
    rcnn: dict[str, Any] | None = None
    categories: tuple[str, ...] = tuple(c.name for c in CATEGORIES)
    round: int = 1
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, raw: dict[str, Any], format_version: int = FORMAT_VERSION) -> CheckpointMeta:
        raw = dict(raw)
        if format_version == 1:  # settings lived in the training configuration
            train = raw.get("extra", {}).get("train", {})
            raw["proposals"] = train.get("proposals", {})
            raw["detector"] = train.get("detector", {})
        return cls(
            **{
                **raw,
                "proposals": ProposalParams(**raw.get("proposals", {})),
                "detector": DetectorConfig(**raw.get("detector", {})),
                "rcnn": raw.get("rcnn") or None,
                "categories": tuple(raw["categories"]),
            }
        )


def save_checkpoint(path: Path, model: torch.nn.Module, meta: CheckpointMeta) -> None:
    """Write weights and metadata atomically."""
    from safetensors.torch import save

    from kitchen_sim.dataset import write_bytes

    header = {
        "format": FORMAT,
        "format_version": str(FORMAT_VERSION),
        "dfsu_version": __version__,
        "meta": json.dumps(asdict(meta)),
    }
    tensors = {k: v.detach().contiguous().cpu() for k, v in model.state_dict().items()}
    write_bytes(Path(path), save(tensors, metadata=header))


def read_meta(path: Path) -> CheckpointMeta:
    """The metadata of a checkpoint, checked, without loading its tensors."""
    from safetensors import safe_open

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {str(path)!r}")
    try:
        with safe_open(str(path), framework="pt") as f:
            header = f.metadata() or {}
    except Exception as exc:  # safetensors raises several types for damaged files
        raise CheckpointError(
            f"{str(path)!r} is not a readable safetensors checkpoint (truncated, damaged or "
            f"another format): {exc}"
        ) from None
    if header.get("format") != FORMAT:
        raise CheckpointError(f"{str(path)!r} is a safetensors file but not a dfsu checkpoint")
    version = int(header.get("format_version", "0"))
    if version > FORMAT_VERSION:
        raise CheckpointError(f"{str(path)!r} needs a newer dfsu (format {version})")
    try:
        meta = CheckpointMeta.from_dict(json.loads(header["meta"]), version)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{str(path)!r} has damaged metadata: {exc}") from None
    expected = tuple(c.name for c in CATEGORIES)
    if meta.categories != expected:
        raise CheckpointError(f"{str(path)!r} was trained on other categories: {meta.categories}")
    if meta.mode == "rcnn" and meta.rcnn is None:
        raise CheckpointError(f"{str(path)!r} is a learned detector without its architecture")
    if meta.backbone not in BACKBONES or meta.mode not in MODES:
        raise CheckpointError(
            f"{str(path)!r} names an unknown backbone or mode: {meta.backbone!r}, {meta.mode!r}"
        )
    return meta


def torch_load_safe(path: Path) -> Any:
    """`torch.load` with `weights_only=True` (training state: optimiser, epoch counters)."""
    return torch.load(path, map_location="cpu", weights_only=True)
