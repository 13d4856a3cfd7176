"""Detection data in memory (images and labelled areas of a `kitchen_sim` dataset, or of a
foreign COCO dataset mapped onto the ontology): what every pipeline trains and is scored
on."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from kitchen_sim.camera import CameraPose, Intrinsics
from kitchen_sim.dataset import has_depth, read_annotations, read_depth, xywh_to_xyxy
from kitchen_sim.motion import BoxMotions
from kitchen_sim.ontology import CATEGORIES, NUM_CLASSES


class CategoryMapError(ValueError):
    """A dataset whose categories are not the ontology's, read without a fitting map."""


@dataclass
class DetectionData:
    """Images (`[3, H, W]` uint8 tensors) with their labelled boxes (xyxy) and labels.

    A label is an ontology category id (1..11), or `NUM_CLASSES + k` for a box that is
    "any of the categories `label_sets[k]`" (a foreign dataset's class mapped onto a node
    of the hierarchy, such as a photo's handle: a knob or a bar handle).

    A dataset that labels how parts move (`kitchen_sim` datasets of format 2) adds each
    box's `gt_motion` and each image's camera `intrinsics` and `poses`; all are None
    otherwise. One with depth (`depth/`, `kitchen-sim depth`) adds each image's `depth`
    (`[H, W]` float32 metres along the optical axis, inf where nothing is seen).
    """

    images: list[torch.Tensor]
    gt_boxes: list[np.ndarray]
    gt_labels: list[np.ndarray]
    image_ids: list[int]
    file_names: list[str]
    label_sets: tuple[tuple[int, ...], ...] = ()
    gt_motion: list[BoxMotions] | None = None
    intrinsics: list[Intrinsics] | None = None
    poses: list[CameraPose] | None = None
    depth: list[np.ndarray] | None = None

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
            None if self.gt_motion is None else [self.gt_motion[i] for i in pick],
            None if self.intrinsics is None else [self.intrinsics[i] for i in pick],
            None if self.poses is None else [self.poses[i] for i in pick],
            None if self.depth is None else [self.depth[i] for i in pick],
        )

    def camera(self, i: int) -> dict[str, Any]:
        """What the data knows of image `i`'s camera, as a detector that predicts motion
        takes it (`dfsu.core.detector.Detector`: intrinsics, depth, up), None where not."""
        return {
            "intrinsics": None if self.intrinsics is None else self.intrinsics[i],
            "depth": None if self.depth is None else self.depth[i],
            "up": None if self.poses is None else self.poses[i].rotation[2],
        }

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
        raise foreign_categories(folder, list(theirs.values()))


def foreign_categories(folder: Path, names: list[str]) -> CategoryMapError:
    """The error for a dataset of foreign categories read without a category map."""
    return CategoryMapError(
        f"{folder}: its categories {sorted(names)} are not the ontology's; map them with "
        "--category-map NAME=CATEGORY (for example 'handle=to open')"
    )


def coco_detection_data(
    folder: Path,
    coco: dict,
    labels: dict[int, int] | None = None,
    limit: int | None = None,
) -> DetectionData:
    """The images of a COCO document (file names relative to `folder`, or to its `images/`)
    with their boxes; `labels` maps category ids to the labels kept (boxes of other
    categories and crowd boxes are dropped); without it every box keeps its category id.
    Where the images record their `camera`, the boxes' motion and the intrinsics come too."""
    from PIL import Image

    by_image: dict[int, list[dict]] = {}
    for ann in coco["annotations"]:
        if labels is None or (ann["category_id"] in labels and not ann.get("iscrowd", 0)):
            by_image.setdefault(ann["image_id"], []).append(ann)
    with_motion = labels is None and all("camera" in image for image in coco["images"][:limit])
    out = DetectionData(
        [],
        [],
        [],
        [],
        [],
        gt_motion=[] if with_motion else None,
        intrinsics=[] if with_motion else None,
        poses=[] if with_motion else None,
        depth=[] if with_motion and has_depth(folder, coco["images"][:limit]) else None,
    )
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
        if out.gt_motion is not None and out.intrinsics is not None and out.poses is not None:
            out.gt_motion.append(BoxMotions.from_dicts([a.get("motion") for a in anns]))
            camera = image["camera"]
            out.poses.append(
                CameraPose(np.asarray(camera["position"]), np.asarray(camera["rotation"]))
            )
            if out.depth is not None:
                out.depth.append(read_depth(folder, image["file_name"]))
            out.intrinsics.append(
                Intrinsics(
                    camera["fx"],
                    camera["fy"],
                    camera["cx"],
                    camera["cy"],
                    image["width"],
                    image["height"],
                )
            )
        out.image_ids.append(image["id"])
        out.file_names.append(image["file_name"])
    return out
