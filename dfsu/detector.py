"""The two-stage detector: proposals -> region classifier -> per-class NMS -> detections.

Detections are `kitchen_sim.detections.Detections` (boxes xyxy as ARCHITECTURE.md has
them, category ids, scores), the type the environment, the policies and evaluation take.

    detector = Detector.from_checkpoint("runs/quick/round3/model.safetensors")
    env = KitchenReachEnv(detector=detector)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchvision.ops import batched_nms, roi_align

from dfsu.models import RegionClassifier
from dfsu.proposals import ProposalParams, cached_proposals
from kitchen_sim.detections import Detections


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


def image_tensor(image: torch.Tensor | np.ndarray) -> torch.Tensor:
    """`[3, H, W]` float in [0, 1] from a uint8 `[3, H, W]` tensor or `[H, W, 3]` array."""
    if isinstance(image, np.ndarray):
        image = torch.from_numpy(np.array(image, dtype=np.uint8)).permute(2, 0, 1)  # a copy
    return image.float() / 255.0 if image.dtype == torch.uint8 else image.float()


def crop_regions(image: torch.Tensor, boxes: torch.Tensor, size: int) -> torch.Tensor:
    """Square crops `[N, 3, size, size]` of `boxes` (xyxy) from `[3, H, W]`, warped as
    R-CNN warps them (bilinear, RoIAlign-sampled)."""
    rois = torch.cat([torch.zeros(len(boxes), 1), boxes.float()], dim=1)
    return roi_align(
        image.unsqueeze(0), rois, size, spatial_scale=1.0, sampling_ratio=2, aligned=True
    )


@torch.no_grad()
def classify(
    model: RegionClassifier,
    mode: str,
    image: torch.Tensor,
    boxes: torch.Tensor,
    batch: int = 256,
    shared_scale: float = 1.0,
) -> torch.Tensor:
    """Class probabilities `[N, 12]` for `boxes` in one image (`[3, H, W]` in [0, 1])."""
    if not len(boxes):
        return torch.zeros((0, model.last_layer().out_features))
    if mode == "shared":
        return model.classify_regions(image, boxes, shared_scale).softmax(-1)
    if mode != "crop":
        raise ValueError(f"mode must be 'crop' or 'shared', got {mode!r}")
    out = [
        model(crop_regions(image, boxes[i : i + batch], model.crop_size)).softmax(-1)
        for i in range(0, len(boxes), batch)
    ]
    return torch.cat(out)


def postprocess(boxes: torch.Tensor, probs: torch.Tensor, config: DetectorConfig) -> Detections:
    """Each region's best functional class and its probability, thresholded, per-class NMS."""
    scores, labels = probs[:, 1:].max(dim=1)
    labels = labels + 1
    keep = scores >= config.score_threshold
    boxes, scores, labels = boxes[keep], scores[keep], labels[keep]
    kept = batched_nms(boxes.float(), scores, labels, config.nms_iou)[: config.max_detections]
    return Detections(boxes[kept].numpy(), labels[kept].numpy(), scores[kept].numpy())


class Detector:
    """A callable `rgb image [H, W, 3] uint8 -> Detections`, best first (what
    `kitchen_sim.env.KitchenReachEnv` takes as its detector).

    Either pipeline: the paper's (mode "crop" or "shared": selective-search `proposals`, a
    `RegionClassifier`, per-class NMS) or the learned one (mode "rcnn": `dfsu.rcnn`'s
    Faster R-CNN proposes and classifies; `proposals` is unused). `extra_proposals` > 0
    adds that many fast selective-search proposals per image to the learned detector's own:
    selective search knows nothing of renders, so it boxes real photos' parts that a
    proposal network trained on renders misses (README, "Real photos").
    """

    def __init__(
        self,
        model: torch.nn.Module,
        mode: str = "crop",
        proposals: ProposalParams = ProposalParams(),
        config: DetectorConfig = DetectorConfig(),
        proposal_cache: Path | None = None,
        extra_proposals: int = 0,
    ) -> None:
        if extra_proposals < 0:
            raise ValueError(f"extra_proposals must be >= 0, got {extra_proposals}")
        if extra_proposals and mode != "rcnn":
            raise ValueError(
                f"extra proposals belong to the learned detector (mode 'rcnn'), not {mode!r}"
            )
        self.model = model.eval()
        self.mode = mode
        self.proposals = proposals
        self.config = config
        self.proposal_cache = proposal_cache  # folder; default: the user cache
        self.extra_proposals = extra_proposals
        if mode == "rcnn":
            from dfsu.rcnn import configure_inference

            configure_inference(model, config)

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        proposals: ProposalParams | None = None,
        proposal_cache: Path | None = None,
        extra_proposals: int = 0,
        **overrides: Any,
    ) -> Detector:
        """The detector a checkpoint describes: its model, mode, proposals and operating
        point. `proposals` replaces the proposal settings and `proposal_cache` the folder
        that caches them; `extra_proposals` is the constructor's; `overrides` replace
        fields of its `DetectorConfig` (for example `score_threshold=0.1`).

        Raises `dfsu.checkpoint.CheckpointError` for a missing, damaged or foreign file,
        `TypeError` for an override that `DetectorConfig` has no field for and
        `ValueError` for extra proposals to a checkpoint of the paper's pipeline.
        """
        from dfsu.checkpoint import load_checkpoint

        fields = {f.name for f in dataclasses.fields(DetectorConfig)}
        unknown = sorted(set(overrides) - fields)
        if unknown:
            raise TypeError(f"DetectorConfig has no field {unknown}; fields: {sorted(fields)}")
        model, meta = load_checkpoint(Path(path))
        config = dataclasses.replace(meta.detector, **overrides)
        return cls(
            model, meta.mode, proposals or meta.proposals, config, proposal_cache, extra_proposals
        )

    @torch.no_grad()
    def __call__(self, rgb: np.ndarray, proposals: np.ndarray | None = None) -> Detections:
        if self.mode == "rcnn":
            from dfsu.rcnn import detect_rcnn

            extra = None
            if self.extra_proposals:
                params = ProposalParams(mode="fast", max_proposals=self.extra_proposals)
                extra = torch.from_numpy(cached_proposals(rgb, params, self.proposal_cache))
            out = detect_rcnn(self.model, image_tensor(rgb), extra)
            return Detections(out["boxes"].numpy(), out["labels"].numpy(), out["scores"].numpy())
        assert isinstance(self.model, RegionClassifier)
        boxes = torch.from_numpy(
            cached_proposals(rgb, self.proposals, self.proposal_cache)
            if proposals is None
            else np.asarray(proposals, np.float32)
        )
        probs = classify(
            self.model,
            self.mode,
            image_tensor(rgb),
            boxes,
            self.config.batch,
            self.config.shared_scale,
        )
        return postprocess(boxes, probs, self.config)


def curve_detector(
    path: str | Path, proposal_cache: Path | None = None, extra_proposals: int = 0
) -> tuple[Detector, Any]:
    """A checkpoint's detector keeping every score down to 0.05 (300 detections per image),
    for curves and AP, and its metadata, whose operating threshold (`meta.detector`) is the
    one P/R/F1 are reported at."""
    from dfsu.checkpoint import read_meta

    meta = read_meta(Path(path))
    detector = Detector.from_checkpoint(
        path,
        proposal_cache=proposal_cache,
        extra_proposals=extra_proposals,
        score_threshold=min(0.05, meta.detector.score_threshold),
        max_detections=300,
    )
    return detector, meta
