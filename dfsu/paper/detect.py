"""The paper's detector: selective-search proposals -> region classifier -> per-class NMS."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torchvision.ops import batched_nms, roi_align

from dfsu.core.checkpoint import DetectorConfig
from dfsu.core.detector import image_tensor
from dfsu.core.proposals import cached_proposals
from dfsu.paper.models import RegionClassifier
from kitchen_sim.detections import Detections

if TYPE_CHECKING:
    from dfsu.core.detector import Detector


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


def detect(
    detector: Detector,
    rgb: np.ndarray,
    proposals: np.ndarray | None,
    intrinsics: Any = None,
    depth: np.ndarray | None = None,
    up: np.ndarray | None = None,
) -> Detections:
    """Classify the image's selective-search proposals (or `proposals`), then NMS (the
    paper's pipeline predicts no motion: the camera's `intrinsics`, `depth` and `up` are
    not needed)."""
    model = detector.model
    assert isinstance(model, RegionClassifier)
    boxes = torch.from_numpy(
        cached_proposals(rgb, detector.proposals, detector.proposal_cache)
        if proposals is None
        else np.asarray(proposals, np.float32)
    )
    config = detector.config
    probs = classify(
        model, detector.mode, image_tensor(rgb), boxes, config.batch, config.shared_scale
    )
    return postprocess(boxes, probs, config)
