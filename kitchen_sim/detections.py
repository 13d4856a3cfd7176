"""Detections: the one type for "what a detector found in an image".

Boxes follow the project's convention (ARCHITECTURE.md): `xyxy` pixels, origin at the
top-left corner of the top-left pixel. Labels are the ontology's category ids (1..11), scores
are in [0, 1]. A detector that predicts how parts move adds `motion` (`BoxMotions`: type,
axis and origin per box, in the camera frame, as the datasets label them; absent for
detectors without it). The same detections convert to the environment's padded `K x 6` rows (its
observation holds them flattened) and to COCO results (`image_id, category_id, bbox,
score`, `bbox` as `[x, y, w, h]`, and `motion` as the annotations' where predicted).

A detector is any callable `rgb [H, W, 3] uint8 -> Detections`; `dfsu.core.detector.Detector` is
one, and `Detections.from_labels` turns the simulator's own labels into one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from kitchen_sim.dataset import xywh_to_xyxy, xyxy_to_xywh
from kitchen_sim.labels import AreaLabel
from kitchen_sim.motion import BoxMotions

ARRAY_COLUMNS = ("x0", "y0", "x1", "y1", "category", "score")  # padded rows are all -1


@dataclass(frozen=True)
class Detections:
    """One image's detections: `boxes [K, 4]` float32 xyxy, `labels [K]` int64 category
    ids, `scores [K]` float32, and where the detector predicts it, each box's `motion`.
    Inputs are converted to those dtypes and checked."""

    boxes: np.ndarray
    labels: np.ndarray
    scores: np.ndarray
    motion: BoxMotions | None = None

    def __post_init__(self) -> None:
        boxes = np.asarray(self.boxes, dtype=np.float32).reshape(-1, 4)
        labels = np.asarray(self.labels, dtype=np.int64).reshape(-1)
        scores = np.asarray(self.scores, dtype=np.float32).reshape(-1)
        if not len(boxes) == len(labels) == len(scores):
            raise ValueError(
                f"detections need as many boxes, labels and scores, got "
                f"{len(boxes)}, {len(labels)}, {len(scores)}"
            )
        if self.motion is not None and len(self.motion) != len(labels):
            raise ValueError(f"{len(labels)} detections with {len(self.motion)} motions")
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "scores", scores)

    def __len__(self) -> int:
        return len(self.labels)

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 4)), np.zeros(0), np.zeros(0))

    @classmethod
    def from_labels(cls, labels: Sequence[AreaLabel]) -> Detections:
        """The simulator's true labels as detections of score 1, with their motion."""
        return cls(
            np.array([lb.bbox for lb in labels], dtype=np.float32).reshape(-1, 4),
            np.array([lb.category_id for lb in labels]),
            np.ones(len(labels)),
            BoxMotions.from_dicts(
                [None if lb.motion is None else lb.motion.to_dict() for lb in labels]
            ),
        )

    def __getitem__(self, index: Any) -> Detections:
        """A subset by index array, mask or slice."""
        motion = None if self.motion is None else self.motion[index]
        return Detections(self.boxes[index], self.labels[index], self.scores[index], motion)

    def sorted(self) -> Detections:
        """Best first (a stable sort: ties keep their order)."""
        return self[np.argsort(-self.scores, kind="stable")]

    def above(self, threshold: float) -> Detections:
        """Those that score at least `threshold`."""
        return self[self.scores >= threshold]

    def of_category(self, category_id: int) -> Detections:
        return self[self.labels == category_id]

    # -- the environment's observation --------------------------------------------------
    def to_array(self, top_k: int) -> np.ndarray:
        """The best `top_k` as a `[top_k, 6]` float32 array of `ARRAY_COLUMNS`, padded with
        rows of -1."""
        best = self.sorted()[:top_k]
        out = np.full((top_k, len(ARRAY_COLUMNS)), -1.0, dtype=np.float32)
        out[: len(best), :4] = best.boxes
        out[: len(best), 4] = best.labels
        out[: len(best), 5] = best.scores
        return out

    @classmethod
    def from_array(cls, array: np.ndarray) -> Detections:
        """The inverse of `to_array`, from its rows or the same flattened: rows of -1
        (padding) dropped."""
        array = np.asarray(array, dtype=np.float32).reshape(-1, len(ARRAY_COLUMNS))
        rows = array[array[:, 4] >= 1]
        return cls(rows[:, :4], rows[:, 4].round(), rows[:, 5])

    # -- COCO results -------------------------------------------------------------------
    def coco_results(self, image_id: int) -> list[dict[str, Any]]:
        """COCO results rows, `bbox` as `[x, y, w, h]`, with `motion` where predicted."""
        rows = []
        for k, (b, c, s) in enumerate(zip(self.boxes, self.labels, self.scores, strict=True)):
            row = {
                "image_id": int(image_id),
                "category_id": int(c),
                "bbox": xyxy_to_xywh(b),
                "score": float(s),
            }
            motion = None if self.motion is None else self.motion.to_dict(k)
            rows.append(row if motion is None else row | {"motion": motion})
        return rows

    @classmethod
    def from_coco(cls, rows: Iterable[dict[str, Any]]) -> Detections:
        """Detections from COCO results rows of one image (with motion where any row has
        `motion`)."""
        rows = list(rows)
        motions = [r.get("motion") for r in rows]
        return cls(
            np.array([xywh_to_xyxy(r["bbox"]) for r in rows], np.float32).reshape(-1, 4),
            np.array([r["category_id"] for r in rows]),
            np.array([r["score"] for r in rows]),
            BoxMotions.from_dicts(motions) if any(motions) else None,
        )


Detector = Callable[[np.ndarray], Detections]
