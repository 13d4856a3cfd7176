"""The region samples a round of the paper's training learns from: labelled areas, random
background boxes, proposals, and the hard examples that mining adds."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dfsu.core.data import DetectionData
from dfsu.core.sampling import proposal_positives, random_background_boxes

# Where a region sample came from.
LABELLED, BACKGROUND, PROPOSAL, HARD_NEGATIVE, HARD_POSITIVE = range(5)
ORIGINS = ("labelled", "background", "proposal", "hard_negative", "hard_positive")


@dataclass
class RegionSamples:
    """A round's training set: boxes in images, with labels and where each came from."""

    image_index: np.ndarray  # [N] int64
    boxes: np.ndarray  # [N, 4] float32, xyxy
    labels: np.ndarray  # [N] int64, 0 = background
    origin: np.ndarray  # [N] int8, one of LABELLED..HARD_POSITIVE

    def __len__(self) -> int:
        return len(self.labels)

    @classmethod
    def empty(cls) -> RegionSamples:
        return cls(
            np.zeros(0, np.int64),
            np.zeros((0, 4), np.float32),
            np.zeros(0, np.int64),
            np.zeros(0, np.int8),
        )

    def concat(self, other: RegionSamples) -> RegionSamples:
        return RegionSamples(
            *(
                np.concatenate([a, b])
                for a, b in (
                    (self.image_index, other.image_index),
                    (self.boxes, other.boxes),
                    (self.labels, other.labels),
                    (self.origin, other.origin),
                )
            )
        )

    def subset(self, keep: np.ndarray) -> RegionSamples:
        return RegionSamples(
            self.image_index[keep], self.boxes[keep], self.labels[keep], self.origin[keep]
        )

    def split(self, fraction: float, seed: int) -> tuple[RegionSamples, RegionSamples]:
        """(train, validation): `fraction` of the samples held out, at random."""
        order = np.random.default_rng(seed).permutation(len(self))
        n_val = max(1, round(fraction * len(self))) if len(self) > 1 else 0
        return self.subset(np.sort(order[n_val:])), self.subset(np.sort(order[:n_val]))

    def counts(self) -> dict[str, int]:
        return {name: int((self.origin == i).sum()) for i, name in enumerate(ORIGINS)}

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        np.savez(
            buf,
            image_index=self.image_index,
            boxes=self.boxes,
            labels=self.labels,
            origin=self.origin,
        )
        return buf.getvalue()

    @classmethod
    def load(cls, path: Path) -> RegionSamples:
        with np.load(path) as z:
            return cls(z["image_index"], z["boxes"], z["labels"], z["origin"])


def initial_samples(
    data: DetectionData,
    seed: int,
    backgrounds_per_image: int = 100,
    proposals: list[np.ndarray] | None = None,
    proposals_per_label: int | None = None,
) -> RegionSamples:
    """The paper's round-one set: every labelled area is a positive, and per image
    `backgrounds_per_image` random boxes with IoU < 0.5 to all of them are background.
    With `proposals` (per image), proposals overlapping a label by IoU >= 0.5 are positives
    too (at most `proposals_per_label` per label)."""
    rng = np.random.default_rng(seed)
    parts = []
    for i in range(len(data)):
        gt, labels = data.gt_boxes[i], data.gt_labels[i]
        h, w = data.images[i].shape[1:]
        bg = random_background_boxes(rng, w, h, gt, backgrounds_per_image)
        boxes = [gt, bg]
        lab = [labels, np.zeros(len(bg), np.int64)]
        org = [np.full(len(gt), LABELLED, np.int8), np.full(len(bg), BACKGROUND, np.int8)]
        if proposals is not None:
            pb, pl = proposal_positives(
                proposals[i], gt, labels, per_label=proposals_per_label, rng=rng
            )
            boxes.append(pb)
            lab.append(pl)
            org.append(np.full(len(pb), PROPOSAL, np.int8))
        n = sum(len(b) for b in boxes)
        parts.append(
            RegionSamples(
                np.full(n, i, np.int64),
                np.concatenate(boxes),
                np.concatenate(lab),
                np.concatenate(org),
            )
        )
    out = RegionSamples.empty()
    for p in parts:
        out = out.concat(p)
    return out
