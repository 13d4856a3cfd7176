"""Detection data in memory (images and labelled areas of a `kitchen_sim` dataset, or of a
foreign COCO dataset mapped onto the ontology), and the region samples a training round
learns from."""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dfsu.sampling import proposal_positives, random_background_boxes
from kitchen_sim.dataset import read_annotations, xywh_to_xyxy
from kitchen_sim.ontology import CATEGORIES, NUM_CLASSES

# Where a region sample came from.
LABELLED, BACKGROUND, PROPOSAL, HARD_NEGATIVE, HARD_POSITIVE = range(5)
ORIGINS = ("labelled", "background", "proposal", "hard_negative", "hard_positive")


class CategoryMapError(ValueError):
    """A dataset whose categories are not the ontology's, read without a fitting map."""


@dataclass
class DetectionData:
    """Images (`[3, H, W]` uint8 tensors) with their labelled boxes (xyxy) and labels.

    A label is an ontology category id (1..11), or `NUM_CLASSES + k` for a box that is
    "any of the categories `label_sets[k]`" (a foreign dataset's class mapped onto a node
    of the hierarchy, such as a photo's handle: a knob or a bar handle).
    """

    images: list[torch.Tensor]
    gt_boxes: list[np.ndarray]
    gt_labels: list[np.ndarray]
    image_ids: list[int]
    file_names: list[str]
    label_sets: tuple[tuple[int, ...], ...] = ()

    def __len__(self) -> int:
        return len(self.images)

    def rgb(self, i: int) -> np.ndarray:
        return self.images[i].permute(1, 2, 0).numpy()

    def subset(self, indices: Sequence[int]) -> DetectionData:
        """The images `indices`, in that order (the tensors shared, not copied)."""
        pick = [int(i) for i in indices]
        return DetectionData(
            [self.images[i] for i in pick],
            [self.gt_boxes[i] for i in pick],
            [self.gt_labels[i] for i in pick],
            [self.image_ids[i] for i in pick],
            [self.file_names[i] for i in pick],
            self.label_sets,
        )

    def label_of_category(self) -> np.ndarray:
        """Per ontology category id, the label that a detection of it matches here: the
        category itself, or the set label whose set holds it."""
        out = np.arange(NUM_CLASSES, dtype=np.int64)
        for k, ids in enumerate(self.label_sets):
            out[list(ids)] = NUM_CLASSES + k
        return out


def load_detection_data(folder: Path, limit: int | None = None) -> DetectionData:
    """Read a finished `kitchen_sim` dataset (COCO `annotations.json` + `images/`), or any
    COCO dataset whose categories are the ontology's (`CategoryMapError` for another)."""
    coco = read_annotations(Path(folder))
    check_ontology_categories(Path(folder), coco)
    return coco_detection_data(Path(folder), coco, limit=limit)


def check_ontology_categories(folder: Path, coco: dict) -> None:
    """Refuse a COCO document whose categories are not the ontology's ids and names: its
    ids would be read as ours (DoorDetect's 2, "handle", as `wrap_grasp_open`)."""
    ours = {c.id: c.name for c in CATEGORIES}
    theirs = {c["id"]: c["name"] for c in coco.get("categories", [])}
    if any(ours.get(i) != name for i, name in theirs.items()):
        raise CategoryMapError(
            f"{folder}: its categories {sorted(theirs.values())} are not the ontology's; map "
            "them with --category-map NAME=CATEGORY (for example 'handle=to open')"
        )


def coco_detection_data(
    folder: Path,
    coco: dict,
    labels: dict[int, int] | None = None,
    limit: int | None = None,
) -> DetectionData:
    """The images of a COCO document (file names relative to `folder`, or to its `images/`)
    with their boxes; `labels` maps category ids to the labels kept (boxes of other
    categories and crowd boxes are dropped); without it every box keeps its category id."""
    from PIL import Image

    by_image: dict[int, list[dict]] = {}
    for ann in coco["annotations"]:
        if labels is None or (ann["category_id"] in labels and not ann.get("iscrowd", 0)):
            by_image.setdefault(ann["image_id"], []).append(ann)
    out = DetectionData([], [], [], [], [])
    for image in coco["images"][:limit]:
        path = folder / image["file_name"]
        if not path.is_file() and (folder / "images" / image["file_name"]).is_file():
            path = folder / "images" / image["file_name"]
        if not path.is_file():
            raise FileNotFoundError(
                f"{folder}: image {image['file_name']!r} is missing (looked for {path} and "
                f"{folder / 'images' / image['file_name']})"
            )
        with Image.open(path) as im:
            rgb = np.asarray(im.convert("RGB"))
        anns = by_image.get(image["id"], [])
        out.images.append(torch.from_numpy(rgb.copy()).permute(2, 0, 1).contiguous())
        out.gt_boxes.append(
            np.array([xywh_to_xyxy(a["bbox"]) for a in anns], dtype=np.float32).reshape(-1, 4)
        )
        ids = [a["category_id"] for a in anns]
        out.gt_labels.append(
            np.array(ids if labels is None else [labels[i] for i in ids], np.int64)
        )
        out.image_ids.append(image["id"])
        out.file_names.append(image["file_name"])
    return out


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
