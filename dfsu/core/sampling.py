"""Boxes: IoU, the paper's matching rule, and the training samples of the paper.

Box contract (ARCHITECTURE.md): float `[N, 4]` `xyxy` pixels, origin at the top-left corner
of the top-left pixel; labels are int64 category ids (0 background, 1..11 functional).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torchvision.ops import box_iou


def iou(a: torch.Tensor | np.ndarray, b: torch.Tensor | np.ndarray) -> torch.Tensor:
    """Pairwise IoU `[len(a), len(b)]` (torchvision's `box_iou`, empty inputs allowed)."""
    a = torch.as_tensor(a, dtype=torch.float32).reshape(-1, 4)
    b = torch.as_tensor(b, dtype=torch.float32).reshape(-1, 4)
    if not len(a) or not len(b):
        return torch.zeros((len(a), len(b)))
    return box_iou(a, b)


@dataclass(frozen=True)
class Matching:
    """The result of matching one image's detections to its ground truth.

    Attributes:
        tp: `[D]` bool, per detection (in the order given): a true positive.
        gt_index: `[D]` int64, the ground truth each detection matched, -1 if none.
        matched_gt: `[G]` bool, ground truth that some detection matched.
    """

    tp: torch.Tensor
    gt_index: torch.Tensor
    matched_gt: torch.Tensor

    @property
    def false_negatives(self) -> torch.Tensor:
        return ~self.matched_gt


def match(
    boxes: torch.Tensor,
    labels: torch.Tensor,
    scores: torch.Tensor,
    gt_boxes: torch.Tensor,
    gt_labels: torch.Tensor,
    threshold: float = 0.5,
) -> Matching:
    """The paper's rule: detections in descending score (ties: the earlier first) each take
    the unmatched ground truth of the same class with the highest IoU, if that IoU exceeds
    `threshold`; a detection that takes one is a true positive."""
    d, g = len(boxes), len(gt_boxes)
    tp = torch.zeros(d, dtype=torch.bool)
    gt_index = torch.full((d,), -1, dtype=torch.int64)
    taken = torch.zeros(g, dtype=torch.bool)
    if d and g:
        overlaps = iou(boxes, gt_boxes)
        same = labels.reshape(-1, 1) == gt_labels.reshape(1, -1)
        order = torch.argsort(-scores.to(torch.float64), stable=True)
        for i in order.tolist():
            cand = torch.where(same[i] & ~taken, overlaps[i], torch.tensor(-1.0))
            j = int(torch.argmax(cand))
            if cand[j] > threshold:
                tp[i], gt_index[i], taken[j] = True, j, True
    return Matching(tp, gt_index, taken)


def random_background_boxes(
    rng: np.random.Generator,
    width: int,
    height: int,
    gt_boxes: np.ndarray,
    count: int = 100,
    max_iou: float = 0.5,
    min_side: int = 8,
    tries: int = 50,
) -> np.ndarray:
    """The paper's background samples: `count` random boxes of varied sizes and aspect
    ratios whose IoU with every labelled area is below `max_iou`.

    Sizes are log-uniform between `min_side` and the image size, so small boxes (the size of
    knobs and outlets) are as common as large ones.
    """
    out = np.zeros((0, 4), dtype=np.float32)
    gt = np.asarray(gt_boxes, dtype=np.float32).reshape(-1, 4)
    for _ in range(tries):
        n = 2 * (count - len(out))
        side = np.exp(rng.uniform(np.log(min_side), np.log(min(width, height)), n))
        aspect = np.exp(rng.uniform(np.log(0.3), np.log(3.3), n))
        bw = np.minimum(side * np.sqrt(aspect), width)
        bh = np.minimum(side / np.sqrt(aspect), height)
        x0 = rng.uniform(0, width - bw)
        y0 = rng.uniform(0, height - bh)
        boxes = np.stack([x0, y0, x0 + bw, y0 + bh], axis=1).astype(np.float32)
        if len(gt):
            boxes = boxes[iou(boxes, gt).max(dim=1).values.numpy() < max_iou]
        out = np.concatenate([out, boxes])[:count]
        if len(out) >= count:
            break
    return out


def proposal_positives(
    proposals: np.ndarray,
    gt_boxes: np.ndarray,
    gt_labels: np.ndarray,
    min_iou: float = 0.5,
    per_label: int | None = None,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Proposals that overlap a labelled area by IoU >= `min_iou`, with that area's label
    (the optional extra positives: boxes shaped like those the detector will classify).
    With `per_label`, at most that many (drawn at random) per labelled area."""
    if not len(proposals) or not len(gt_boxes):
        return np.zeros((0, 4), np.float32), np.zeros(0, np.int64)
    overlaps = iou(proposals, gt_boxes)
    best, idx = overlaps.max(dim=1)
    keep = np.nonzero((best >= min_iou).numpy())[0]
    owner = idx.numpy()[keep]
    if per_label is not None:
        rng = rng or np.random.default_rng(0)
        chosen = [rng.permutation(keep[owner == g])[:per_label] for g in np.unique(owner)]
        keep = np.sort(np.concatenate(chosen)) if chosen else keep[:0]
        owner = idx.numpy()[keep]
    return proposals[keep].astype(np.float32), np.asarray(gt_labels)[owner]
