"""Evaluation on COCO datasets whose categories are not ours, such as real photos.

A category map names, for each of the dataset's categories to evaluate, what it is in the
ontology: one end category (`knob=spherical_grasp_open`), several (`handle=
spherical_grasp_open,wrap_grasp_open`) or a node of the hierarchy (`handle=to open`: the
two "grasp to open" categories). A detection of any category that a dataset class covers
counts as a detection of that class; detections of categories that no class covers, and the
dataset's unmapped categories, are left out. Photos may be JPEG or PNG of any size; the
dataset needs only `annotations.json` (file names relative to its folder, or to its
`images/`).

Annotators draw boxes looser than the simulator's pixel-tight ones (real handle boxes take
in the rosette, the backplate and a margin); a map's `box_scale` grows every detection about
its centre by that factor (clipped to the photo) before it is matched, so that a detector
is scored on what it found rather than on the two conventions' difference.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dfsu.core.data import (
    CategoryMapError,
    DetectionData,
    check_ontology_categories,
    coco_detection_data,
)
from kitchen_sim.dataset import read_annotations
from kitchen_sim.detections import Detections
from kitchen_sim.ontology import NUM_CLASSES, category, covered


@dataclass(frozen=True)
class CategoryMap:
    """The dataset classes evaluated (ids 1..n, in `names` order) and, for each, the
    ontology categories it covers."""

    names: tuple[str, ...]
    covers: tuple[tuple[int, ...], ...]
    box_scale: float = 1.0

    @classmethod
    def parse(
        cls, items: list[str], dataset_names: list[str], box_scale: float = 1.0
    ) -> CategoryMap:
        """From `NAME=WHAT[,WHAT...]` items (WHAT: a category or a hierarchy node) or paths
        of JSON files `{"NAME": "WHAT" or ["WHAT", ...]}`."""
        if not 0.5 <= box_scale <= 3.0:
            raise CategoryMapError(f"box scale must be in [0.5, 3], got {box_scale}")
        pairs: dict[str, list[str]] = {}
        for item in items:
            if "=" in item:
                name, _, what = item.partition("=")
                pairs[name.strip()] = [w.strip() for w in what.split(",") if w.strip()]
                continue
            try:
                raw = json.loads(Path(item).read_text())
            except (OSError, ValueError) as exc:
                raise CategoryMapError(
                    f"category map {item!r}: expected NAME=CATEGORY[,CATEGORY] or a JSON file "
                    f'{{"NAME": "CATEGORY" or [...]}} ({exc})'
                ) from None
            if not isinstance(raw, dict):
                raise CategoryMapError(f"{item}: expected a JSON object NAME -> CATEGORY")
            for name, what in raw.items():
                pairs[name] = [what] if isinstance(what, str) else list(what)
        if not pairs:
            raise CategoryMapError("the category map is empty: give NAME=CATEGORY")
        unknown = sorted(set(pairs) - set(dataset_names))
        if unknown:
            raise CategoryMapError(
                f"the dataset has no category {unknown}; its categories: {sorted(dataset_names)}"
            )
        covers: list[tuple[int, ...]] = []
        owner: dict[int, str] = {}
        for name, whats in pairs.items():
            if not whats:
                raise CategoryMapError(f"{name!r} maps to nothing; give {name}=CATEGORY")
            ids: list[int] = []
            for what in whats:
                try:
                    ids += [i for i in covered(what) if i not in ids]
                except KeyError as exc:
                    raise CategoryMapError(f"{name}={what}: {exc.args[0]}") from None
            for i in ids:
                if i in owner:
                    raise CategoryMapError(
                        f"{category(i).name} is mapped from both {owner[i]!r} and {name!r}: "
                        "each category may count for one dataset class"
                    )
                owner[i] = name
            covers.append(tuple(ids))
        return cls(tuple(pairs), tuple(covers), box_scale)

    def relabel(self, det: Detections, width: int, height: int) -> Detections:
        """`det`, on a `width` x `height` photo, in the dataset's class ids and box scale;
        detections that no class covers are dropped."""
        to_class = np.zeros(NUM_CLASSES, np.int64)  # ontology id -> class id (0: none)
        for k, ids in enumerate(self.covers, 1):
            to_class[list(ids)] = k
        labels = to_class[det.labels]
        keep = labels > 0
        boxes = det.boxes[keep]
        if self.box_scale != 1.0:
            centre = (boxes[:, :2] + boxes[:, 2:]) / 2
            half = (boxes[:, 2:] - boxes[:, :2]) * (self.box_scale / 2)
            boxes = np.concatenate([centre - half, centre + half], axis=1)
            boxes = np.clip(boxes, 0, [width, height, width, height]).astype(det.boxes.dtype)
        return Detections(boxes, labels[keep], det.scores[keep])

    def colours(self) -> list[tuple[int, int, int]]:
        """Each class drawn in the colour of the first category it covers."""
        return [category(ids[0]).colour for ids in self.covers]

    def describe(self) -> dict[str, list[str]]:
        """Each class with the names of the categories it covers."""
        pairs = zip(self.names, self.covers, strict=True)
        return {name: [category(i).name for i in ids] for name, ids in pairs}


def dataset_categories(folder: Path) -> list[str]:
    return [c["name"] for c in _coco(folder)["categories"]]


def _coco(folder: Path) -> dict[str, Any]:
    """A COCO dataset's `annotations.json`, read as every dataset is
    (`kitchen_sim.dataset.read_annotations`), and checked for COCO's keys."""
    path = Path(folder) / "annotations.json"
    try:
        coco = read_annotations(Path(folder))
    except ValueError as exc:
        raise CategoryMapError(f"{path}: not JSON ({exc})") from None
    if not all(k in coco for k in ("images", "annotations", "categories")):
        raise CategoryMapError(f"{path}: expected COCO keys images, annotations, categories")
    return coco


def load_photos(folder: Path, cmap: CategoryMap) -> DetectionData:
    """The dataset's images with the boxes of its mapped categories, labelled with the
    map's class ids (1..n)."""
    coco = _coco(Path(folder))
    class_of = {
        c["id"]: cmap.names.index(c["name"]) + 1
        for c in coco["categories"]
        if c["name"] in cmap.names
    }
    try:
        return coco_detection_data(Path(folder), coco, class_of)
    except OSError as exc:
        raise CategoryMapError(f"cannot read a photo of {str(folder)!r}: {exc}") from None


def load_training_set(
    folder: Path, cmap_items: list[str] | None, limit: int | None = None
) -> tuple[DetectionData, list[str]]:
    """A dataset to train on, and the names of its categories that training ignores.

    A dataset whose categories are the ontology's is read as it is. Any other needs
    `cmap_items` (`CategoryMap.parse`'s items; its box scale is 1 here: boxes are learned in
    the dataset's own convention): a class that covers one category trains as that
    category, one that covers several (a node such as "to open") as "any of them"
    (`DetectionData.label_sets`); boxes of unmapped categories are dropped, and images
    left without a box are negatives. `limit`: the first images only.
    """
    coco = _coco(Path(folder))
    names = [c["name"] for c in coco["categories"]]
    try:
        check_ontology_categories(Path(folder), coco)
    except CategoryMapError:
        if not cmap_items:
            raise
    else:
        return coco_detection_data(Path(folder), coco, limit=limit), []
    cmap = CategoryMap.parse(cmap_items, names)
    sets = tuple(ids for ids in cmap.covers if len(ids) > 1)
    label = {
        name: ids[0] if len(ids) == 1 else NUM_CLASSES + sets.index(ids)
        for name, ids in zip(cmap.names, cmap.covers, strict=True)
    }
    labels = {c["id"]: label[c["name"]] for c in coco["categories"] if c["name"] in label}
    data = coco_detection_data(Path(folder), coco, labels, limit)
    data.label_sets = sets
    return data, sorted(set(names) - set(cmap.names))


def evaluate_photos(
    checkpoint: Path,
    folder: Path,
    cmap: CategoryMap,
    out: Path,
    progress: Any = None,
    extra_proposals: int = 0,
    runtime: str = "torch",
) -> dict[str, Any]:
    """Run a checkpoint over a foreign COCO dataset and write its report to `out` (reused if
    there, made with the same map, extra proposals and runtime): P/R/F1 at IoU > 0.5 and COCO AP@0.5
    per mapped class, detections and sample overlays. `extra_proposals` as in
    `dfsu.core.detector.Detector`."""
    import tempfile
    import time

    from dfsu.core.detector import curve_detector
    from dfsu.core.evaluate import coco_ap50, detect_dataset, evaluate_results, write_report

    done = out / "metrics.json"
    if done.is_file():
        metrics = json.loads(done.read_text())
        made = (
            metrics["category_map"],
            metrics.get("box_scale", 1.0),
            metrics.get("extra_proposals", 0),
            metrics.get("runtime", "torch"),
        )
        if made == (cmap.describe(), cmap.box_scale, extra_proposals, runtime):
            return metrics
    data = load_photos(folder, cmap)
    if not len(data):
        raise CategoryMapError(f"{folder}: the dataset has no images")
    with tempfile.TemporaryDirectory() as cache:
        detector, meta = curve_detector(checkpoint, Path(cache), extra_proposals, runtime)
        start = time.perf_counter()
        results = detect_dataset(
            lambda rgb: cmap.relabel(detector(rgb), rgb.shape[1], rgb.shape[0]), data, progress
        )
        seconds = (time.perf_counter() - start) / len(data)
    threshold = meta.detector.score_threshold
    h, w = data.images[0].shape[1:]
    metrics = evaluate_results(results, threshold, w, h, cmap.names)
    for k, name in enumerate(cmap.names, 1):  # AP@0.5 of each class on its own
        alone = [_only(r, k) for r in results]
        metrics["operating_point"]["per_category"][name]["ap50"] = coco_ap50(alone, classes=k)
    metrics |= {
        "category_map": cmap.describe(),
        "box_scale": cmap.box_scale,
        "extra_proposals": extra_proposals,
        "runtime": runtime,
        "seconds_per_image": seconds,
    }
    title = f"{Path(checkpoint).name} on {Path(folder).name} ({', '.join(cmap.names)})"
    write_report(out, title, metrics, data, results, threshold, cmap.colours())
    return metrics


def _only(r: Any, k: int) -> Any:
    """An image's result restricted to class `k`."""
    from dfsu.core.evaluate import ImageResult

    keep = r.gt_labels == k
    return ImageResult(r.image_id, r.gt_boxes[keep], r.gt_labels[keep], r.det[r.det.labels == k])
