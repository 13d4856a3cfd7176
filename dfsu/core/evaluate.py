"""Evaluation as in the paper, and COCO's numbers beside it.

- Precision, recall and F1 = 2PR/(P+R) at IoU > 0.5 with the right class, by the paper's
  matching rule (`dfsu.core.sampling.match`), micro-averaged and per category, at the detector's
  operating threshold.
- Curves over the score threshold: precision-recall, and the paper's "ROC" as recall
  against false positives per image; the threshold that maximises F1. Because matching is
  greedy in descending score, the detections above any threshold match exactly as the
  first ones of the full list, so one sort gives every point of the curves.
- Confusion matrix over the 11 categories plus background, by this rule: each labelled area
  is counted under the class of the highest-scoring detection overlapping it with IoU > 0.5
  (background if none); each detection overlapping no labelled area that much is counted
  as background predicted as its class.
- COCO AP@0.5 and AP@[.5:.95] from pycocotools on the same detections, and our own AP@0.5
  under COCO's rules (checked against pycocotools in the tests).
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dfsu.core import figures
from dfsu.core.sampling import iou, match
from kitchen_sim.detections import Detections
from kitchen_sim.motion import MOTION_TYPES, BoxMotions
from kitchen_sim.ontology import CATEGORIES

# The classes evaluated, id = position + 1: by default the ontology's end categories; a
# dataset of foreign categories brings its own (`dfsu.core.photos`).
ONTOLOGY = tuple(c.name for c in CATEGORIES)


@dataclass
class ImageResult:
    """One image: ground truth, and detections sorted by descending score."""

    image_id: int
    gt_boxes: np.ndarray
    gt_labels: np.ndarray
    det: Detections
    gt_motion: BoxMotions | None = None


def _tp_flags(r: ImageResult) -> np.ndarray:
    m = match(
        torch.from_numpy(r.det.boxes),
        torch.from_numpy(r.det.labels),
        torch.from_numpy(r.det.scores),
        torch.from_numpy(r.gt_boxes),
        torch.from_numpy(r.gt_labels),
    )
    return m.tp.numpy()


def prf(tp: int, n_det: int, n_gt: int) -> dict[str, float]:
    p = tp / n_det if n_det else 0.0
    r = tp / n_gt if n_gt else 0.0
    f1 = 2 * p * r / (p + r) if p + r else 0.0
    return {"precision": p, "recall": r, "f1": f1, "tp": tp, "detections": n_det, "labels": n_gt}


def precision_recall_f1(
    results: Sequence[ImageResult], threshold: float, names: Sequence[str] = ONTOLOGY
) -> dict[str, Any]:
    """Micro P/R/F1 and per-category P/R/F1 of the detections scoring >= `threshold`."""
    tp = np.zeros(len(names) + 1, int)
    nd = np.zeros(len(names) + 1, int)
    ng = np.zeros(len(names) + 1, int)
    for r in results:
        keep = r.det.scores >= threshold
        sub = ImageResult(r.image_id, r.gt_boxes, r.gt_labels, r.det[keep])
        flags = _tp_flags(sub)
        np.add.at(tp, sub.det.labels[flags], 1)
        np.add.at(nd, sub.det.labels, 1)
        np.add.at(ng, r.gt_labels, 1)
    out: dict[str, Any] = prf(int(tp.sum()), int(nd.sum()), int(ng.sum()))
    out["threshold"] = threshold
    out["per_category"] = {
        name: prf(int(tp[i]), int(nd[i]), int(ng[i])) for i, name in enumerate(names, 1)
    }
    return out


def score_curves(results: Sequence[ImageResult]) -> dict[str, list[float]]:
    """Precision, recall, F1 and false positives per image at every distinct score."""
    scores, flags = [], []
    n_gt = sum(len(r.gt_labels) for r in results)
    for r in results:
        scores.append(r.det.scores)
        flags.append(_tp_flags(r))
    s = np.concatenate(scores) if scores else np.zeros(0)
    f = np.concatenate(flags) if flags else np.zeros(0, bool)
    order = np.argsort(-s, kind="stable")
    s, f = s[order], f[order]
    tp = np.cumsum(f)
    fp = np.cumsum(~f)
    last = np.r_[s[1:] != s[:-1], True] if len(s) else np.zeros(0, bool)  # one point per score
    tp, fp, s = tp[last], fp[last], s[last]
    precision = tp / np.maximum(tp + fp, 1)
    recall = tp / max(n_gt, 1)
    f1 = np.where(
        precision + recall > 0, 2 * precision * recall / np.maximum(precision + recall, 1e-12), 0.0
    )
    return {
        "threshold": s.tolist(),
        "precision": precision.tolist(),
        "recall": recall.tolist(),
        "f1": f1.tolist(),
        "fp_per_image": (fp / max(len(results), 1)).tolist(),
    }


def best_f1(
    results: Sequence[ImageResult], curves: dict[str, list[float]] | None = None
) -> dict[str, float] | None:
    """The score threshold of best F1, with its F1, precision and recall (None without
    detections)."""
    curves = curves or score_curves(results)
    if not curves["f1"]:
        return None
    best = int(np.argmax(curves["f1"]))
    return {k: curves[k][best] for k in ("threshold", "f1", "precision", "recall")}


def steady_threshold(curves: dict[str, list[float]], tolerance: float) -> float | None:
    """The middle of the score thresholds whose F1 is within `tolerance` of the best (None
    without detections): on a few held-out images the best F1's own threshold is a noisy
    estimate, the middle of its near-best range a steadier one; tolerance 0 gives the
    best's (the middle of the thresholds sharing it)."""
    if not curves["f1"]:
        return None
    thresholds, f1 = np.asarray(curves["threshold"]), np.asarray(curves["f1"])
    near = thresholds[f1 >= f1.max() - tolerance]
    return float(near.min() + near.max()) / 2


def confusion_matrix(
    results: Sequence[ImageResult], threshold: float, classes: int = len(ONTOLOGY)
) -> np.ndarray:
    """`[classes + 1] x [classes + 1]` counts, rows = truth (0 background), columns =
    prediction (see module doc)."""
    cm = np.zeros((classes + 1, classes + 1), dtype=np.int64)
    for r in results:
        keep = r.det.scores >= threshold
        boxes, labels = r.det.boxes[keep], r.det.labels[keep]
        overlaps = iou(r.gt_boxes, boxes).numpy()
        for g, true in enumerate(r.gt_labels):
            hit = np.nonzero(overlaps[g] > 0.5)[0] if len(boxes) else np.zeros(0, int)
            cm[true, labels[hit[0]] if len(hit) else 0] += 1  # detections are best first
        if len(boxes):
            lonely = (
                ~(overlaps > 0.5).any(axis=0) if len(r.gt_labels) else np.ones(len(boxes), bool)
            )
            np.add.at(cm[0], labels[lonely], 1)
    return cm


# -- COCO ---------------------------------------------------------------------------------
def coco_ap50(
    results: Sequence[ImageResult], max_dets: int = 100, classes: int = len(ONTOLOGY)
) -> float:
    """AP at IoU 0.5 under COCO's rules (area range "all", `max_dets` per image and class,
    101-point interpolated precision, mean over categories that have labels)."""
    return average_precision(results, range(1, classes + 1), max_dets)


def average_precision(
    results: Sequence[ImageResult],
    categories: Iterable[int],
    max_dets: int = 100,
    allowed: Callable[[ImageResult], np.ndarray] | None = None,
    ignored: Callable[[ImageResult], np.ndarray] | None = None,
) -> float:
    """AP@0.5 by COCO's rules over `categories`, where `allowed(r)` (`[D, G]` bool over the
    image's detections and labels) may forbid a detection to match a label whatever their
    overlap (OPD's motion levels: a wrong motion matches nothing), and `ignored(r)` (`[G]`
    bool) marks labels that count for nothing: a detection that overlaps one, unmatched,
    is left out rather than counted false (COCO's rule for ignored areas)."""
    rec_thrs = np.linspace(0.0, 1.0, 101)
    aps = []
    for c in categories:
        scores, tps = [], []
        n_gt = 0
        for r in results:
            gi = np.nonzero(r.gt_labels == c)[0]
            ignore = np.zeros(len(gi), bool) if ignored is None else ignored(r)[gi]
            n_gt += int((~ignore).sum())
            sel = np.nonzero(r.det.labels == c)[0]
            sel = sel[np.argsort(-r.det.scores[sel], kind="mergesort")][:max_dets]
            if not len(sel):
                continue
            overlaps = _coco_iou(r.det.boxes[sel], r.gt_boxes[gi])
            can = overlaps.copy()
            if allowed is not None:
                can[~allowed(r)[np.ix_(sel, gi)]] = 0.0
            matched = np.zeros(len(gi), bool)
            for d, score in enumerate(r.det.scores[sel]):
                j = _best_unmatched(can[d], matched | ignore)
                if j < 0:
                    j = _best_unmatched(overlaps[d], matched | ~ignore)
                    if j >= 0:  # an ignored label it overlaps: left out, not false
                        matched[j] = True
                        continue
                else:
                    matched[j] = True
                tps.append(j >= 0)
                scores.append(float(score))
        if n_gt == 0:
            continue
        order = np.argsort(-np.array(scores), kind="mergesort")
        tp = np.cumsum(np.array(tps, bool)[order]) if tps else np.zeros(0)
        fp = np.cumsum(~np.array(tps, bool)[order]) if tps else np.zeros(0)
        recall = tp / n_gt
        precision = tp / np.maximum(tp + fp, np.spacing(1))
        precision = np.maximum.accumulate(precision[::-1])[::-1] if len(precision) else precision
        idx = np.searchsorted(recall, rec_thrs, side="left")
        q = np.array([precision[i] if i < len(precision) else 0.0 for i in idx])
        aps.append(q.mean())
    return float(np.mean(aps)) if aps else float("nan")


def _best_unmatched(overlaps: np.ndarray, unavailable: np.ndarray) -> int:
    """COCO's greedy match of one detection: the label of highest overlap (at least 0.5)
    among those still available, or -1."""
    best, j = 0.5 - 1e-10, -1  # COCO: min(t, 1 - 1e-10), then ">=" comparisons
    for g in range(len(overlaps)):
        if unavailable[g] or overlaps[g] < best:
            continue
        best, j = overlaps[g], g
    return j


# -- motion, as OPD scores it -------------------------------------------------------------
# OPD (Jiang et al., ECCV 2022): the axis within 10 degrees (sign ignored), a rotation's
# origin within 0.25 of the part's diagonal from the true axis line; +MAOD, ours, the
# oriented axis (the way it opens) within the same 10 degrees too.
AXIS_DEGREES, ORIGIN_DIAGONALS = 10.0, 0.25
MOTION_LEVELS = ("pdet", "m", "ma", "mao", "maod")


def motion_agreement(det: BoxMotions, gt: BoxMotions) -> dict[str, np.ndarray]:
    """Per level of `MOTION_LEVELS` past "pdet", `[D, G]` bool: whether detection d's
    motion is right for label g at that level and every level before it (a detection
    without motion is right at none; a label without motion is matched by none)."""
    axes = det.axes / np.maximum(np.linalg.norm(det.axes, axis=1, keepdims=True), 1e-12)
    cos = axes @ gt.axes.T
    near = np.cos(np.radians(AXIS_DEGREES))
    m = (det.types[:, None] == gt.types[None, :]) & (gt.types[None, :] >= 0)
    ma = m & (np.abs(cos) >= near)
    offset = det.origins[:, None, :] - gt.origins[None, :, :]  # NaN where either has none
    along = (offset * gt.axes[None]).sum(-1, keepdims=True)
    distance = np.linalg.norm(offset - along * gt.axes[None], axis=-1)
    rotation = gt.types == MOTION_TYPES.index("rotation")
    with np.errstate(invalid="ignore"):
        origin_ok = distance <= ORIGIN_DIAGONALS * gt.diagonals[None, :]
    mao = ma & (~rotation[None, :] | origin_ok)
    return {"m": m, "ma": ma, "mao": mao, "maod": mao & (cos >= near)}


def motion_ap(results: Sequence[ImageResult]) -> dict[str, Any] | None:
    """OPD's AP@0.5 levels (`MOTION_LEVELS`: PDet, +M, +MA, +MAO, and +MAOD) over the
    categories of the labels that move, or None where no label has motion; `predicted`
    says whether the detections carry motion at all (without, every level past PDet is 0).
    Labels of those categories whose part moves nothing (an outlet among switches) are
    ignored areas, so that PDet is the detection AP of the parts that move."""
    moving = sorted(
        {
            int(c)
            for r in results
            if r.gt_motion is not None
            for c in r.gt_labels[r.gt_motion.types >= 0]
        }
    )
    if not moving:
        return None
    agreement = {  # by the result itself: ids may repeat across results
        id(r): motion_agreement(
            BoxMotions.none(len(r.det)) if r.det.motion is None else r.det.motion, r.gt_motion
        )
        for r in results
        if r.gt_motion is not None
    }

    def ignored(r: ImageResult) -> np.ndarray:
        return np.ones(len(r.gt_labels), bool) if r.gt_motion is None else r.gt_motion.types < 0

    def allowed_at(level: str) -> Callable[[ImageResult], np.ndarray]:
        def allowed(r: ImageResult) -> np.ndarray:
            if level == "pdet":
                return np.ones((len(r.det), len(r.gt_labels)), bool)
            return agreement.get(id(r), {}).get(
                level, np.zeros((len(r.det), len(r.gt_labels)), bool)
            )

        return allowed

    out: dict[str, Any] = {"categories": [ONTOLOGY[c - 1] for c in moving]}
    for level in MOTION_LEVELS:
        out[level] = average_precision(results, moving, allowed=allowed_at(level), ignored=ignored)
    out["labels"] = sum(
        int((r.gt_motion.types >= 0).sum()) for r in results if r.gt_motion is not None
    )
    out["predicted"] = any(r.det.motion is not None for r in results)  # by the detector
    return out


def _coco_iou(det: np.ndarray, gt: np.ndarray) -> np.ndarray:
    if not len(det) or not len(gt):
        return np.zeros((len(det), len(gt)))
    return iou(det, gt).numpy().astype(np.float64)


def coco_documents(
    results: Sequence[ImageResult], width: int, height: int, names: Sequence[str] = ONTOLOGY
) -> tuple[dict, list]:
    """Ground truth and detections as COCO documents (for pycocotools; image sizes do not
    enter box evaluation)."""
    from kitchen_sim.dataset import xyxy_to_xywh

    images: list[dict] = []
    anns: list[dict] = []
    dets: list[dict] = []
    for r in results:
        images.append({"id": r.image_id, "width": width, "height": height})
        for b, c in zip(r.gt_boxes, r.gt_labels, strict=True):
            w, h = float(b[2] - b[0]), float(b[3] - b[1])
            anns.append(
                {
                    "id": len(anns) + 1,
                    "image_id": r.image_id,
                    "category_id": int(c),
                    "bbox": xyxy_to_xywh(b),
                    "area": w * h,
                    "iscrowd": 0,
                }
            )
        dets += r.det.coco_results(r.image_id)
    categories = [{"id": i, "name": n} for i, n in enumerate(names, 1)]
    return {"images": images, "annotations": anns, "categories": categories}, dets


def pycocotools_ap(
    results: Sequence[ImageResult], width: int, height: int, names: Sequence[str] = ONTOLOGY
) -> dict[str, float]:
    """COCO AP@[.5:.95] and AP@0.5 by pycocotools."""
    import contextlib

    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    gt_doc, dets = coco_documents(results, width, height, names)
    if not dets or not gt_doc["annotations"]:
        return {"ap": 0.0, "ap50": 0.0}
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO()
        gt.dataset = gt_doc
        gt.createIndex()
        dt = gt.loadRes(dets)
        ev = COCOeval(gt, dt, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    return {"ap": float(ev.stats[0]), "ap50": float(ev.stats[1])}


# -- running a detector over a dataset ----------------------------------------------------
def detect_dataset(detector: Any, data: Any, progress: Any = None) -> list[ImageResult]:
    """Run `detector` (image -> Detections) over every image of a `DetectionData`; one that
    predicts motion (`predicts_motion`) is told each image's camera intrinsics and which
    way is up, where the data records its camera, and its depth where the data has it
    (`kitchen-sim depth`), to place the origins and axes it finds."""
    out = []
    lift = getattr(detector, "predicts_motion", False) and data.intrinsics is not None
    for i in range(len(data)):
        det = (detector(data.rgb(i), **data.camera(i)) if lift else detector(data.rgb(i))).sorted()
        out.append(_result(data, i, det))
        if progress is not None:
            progress("detecting", i + 1, len(data))
    return out


def read_coco_results(path: Path) -> list[dict]:
    """A COCO results file (a list of {image_id, category_id, bbox, score}); `ValueError`
    naming the problem and the expected form."""
    try:
        rows = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot read detections {str(path)!r}: {exc}") from None
    if not isinstance(rows, list) or any(
        not isinstance(r, dict) or not {"image_id", "category_id", "bbox", "score"} <= set(r)
        for r in rows
    ):
        raise ValueError(
            f"{path}: expected a COCO results list of {{image_id, category_id, bbox, score}}"
        )
    return rows


def results_from_coco(data: Any, detections: list[dict]) -> list[ImageResult]:
    """Pair a dataset with detections from a COCO results file (any detector's)."""
    by_image: dict[int, list[dict]] = {}
    for d in detections:
        by_image.setdefault(int(d["image_id"]), []).append(d)
    out = []
    for i in range(len(data)):
        det = Detections.from_coco(by_image.get(data.image_ids[i], [])).sorted()
        out.append(_result(data, i, det))
    return out


def _result(data: Any, i: int, det: Detections) -> ImageResult:
    motion = None if data.gt_motion is None else data.gt_motion[i]
    return ImageResult(data.image_ids[i], data.gt_boxes[i], data.gt_labels[i], det, motion)


def evaluate_results(
    results: Sequence[ImageResult],
    threshold: float,
    width: int,
    height: int,
    names: Sequence[str] = ONTOLOGY,
) -> dict[str, Any]:
    """Every number of the report, over the classes `names` (ids 1..len(names))."""
    curves = score_curves(results)
    return {
        "images": len(results),
        "classes": list(names),
        "operating_point": precision_recall_f1(results, threshold, names),
        "best_f1": best_f1(results, curves),
        "coco": {
            **pycocotools_ap(results, width, height, names),
            "ours_ap50": coco_ap50(results, classes=len(names)),
        },
        "motion": motion_ap(results),
        "confusion": confusion_matrix(results, threshold, len(names)).tolist(),
        "curves": curves,
    }


def motion_lines(motion: dict[str, Any] | None) -> list[str]:
    """The report's paragraph on motion (`motion_ap`'s levels), nothing without it."""
    if motion is None:
        return []
    levels = " / ".join(f"{motion[level]:.3f}" for level in MOTION_LEVELS)
    return [
        f"Motion (OPD's AP@0.5 over the {motion['labels']} labels of parts that move, in "
        f"{', '.join(motion['categories'])}): PDet / +M / +MA / +MAO / +MAOD {levels}.",
        "",
    ]


def write_report(
    out: Path,
    name: str,
    metrics: dict[str, Any],
    data: Any,
    results: Sequence[ImageResult],
    threshold: float,
    colours: Sequence[tuple[int, int, int]] | None = None,
) -> None:
    """`metrics.json`, the raw detections as COCO results (`detections.json`, every score
    the detector kept, for pycocotools or FiftyOne), `report.md` and figures (PR, ROC-style,
    confusion, samples). `metrics.json` is written last: it marks the report complete.
    Classes other than the ontology's (`metrics["classes"]`) are drawn in `colours`. `name`
    gains what `metrics` records of how the detections were made (a box scale, extra
    proposals)."""
    from kitchen_sim.dataset import write_bytes, write_json

    if metrics.get("box_scale", 1.0) != 1.0:
        name += f", detections' boxes x {metrics['box_scale']:g}"
    if metrics.get("extra_proposals"):
        name += f", {metrics['extra_proposals']} selective-search proposals added"
    out.mkdir(parents=True, exist_ok=True)
    write_json(
        out / "detections.json", [d for r in results for d in r.det.coco_results(r.image_id)]
    )
    figures.pr_and_roc({name: metrics["curves"]}, out / "curves.png")
    classes = metrics.get("classes")
    figures.confusion(np.array(metrics["confusion"]), out / "confusion.png", name, classes)
    figures.samples(data, results, threshold, out / "samples.png", colours=colours)
    op = metrics["operating_point"]
    lines = [
        f"# {name}",
        "",
        f"{metrics['images']} images, score threshold {threshold:.2f}.",
        "",
        "| | precision | recall | F1 |",
        "|---|---|---|---|",
        f"| all | {op['precision']:.3f} | {op['recall']:.3f} | {op['f1']:.3f} |",
    ]
    for cname, row in op["per_category"].items():
        lines.append(
            f"| {cname} | {row['precision']:.3f} | {row['recall']:.3f} | {row['f1']:.3f} |"
        )
    best = metrics["best_f1"]
    if best:
        lines += [
            "",
            f"Best F1 {best['f1']:.3f} at threshold {best['threshold']:.3f} "
            f"(precision {best['precision']:.3f}, recall {best['recall']:.3f}).",
        ]
    coco = metrics["coco"]
    lines += [
        "",
        f"COCO AP@[.5:.95] {coco['ap']:.3f}, AP@0.5 {coco['ap50']:.3f} "
        f"(pycocotools); ours AP@0.5 {coco['ours_ap50']:.3f}.",
        "",
    ]
    lines += motion_lines(metrics.get("motion"))
    lines += [
        "Raw detections (COCO results, image ids of the dataset): "
        "[detections.json](detections.json).",
        "",
        "![curves](curves.png)",
        "",
        "![confusion](confusion.png)",
        "",
        "![samples](samples.png)",
        "",
    ]
    write_bytes(out / "report.md", "\n".join(lines).encode())
    write_json(out / "metrics.json", metrics)
