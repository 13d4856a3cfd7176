"""Region proposals: OpenCV's selective search (contrib `ximgproc`), as the paper sets it.

The paper uses selective search's "quality" setting with a minimum segment size of
max(h, w) / 100. OpenCV's `switchToSelectiveSearchQuality()` fixes the graph segmentation's
minimum size at 100 px, so the strategy is assembled here from the same parts: five colour
spaces (HSV, Lab, grey, hue, rgI), five graph segmentations (k = 150, 300, ..., 750) and four
merging strategies. The "fast" setting uses HSV and Lab, k = 150 and 300, two strategies.

OpenCV ranks regions with the C library's `rand()`; it is seeded before every call, so the
same image always gives the same proposals in the same order. Proposals are cached on disk,
keyed by the image's content and the parameters.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import hashlib
import io
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class ProposalParams:
    """Selective-search settings.

    Attributes:
        mode: "quality" (the paper's) or "fast".
        min_size_fraction: minimum segment size as a fraction of max(h, w) (paper: 1/100).
        sigma: Gaussian smoothing of the graph segmentation.
        base_k, inc_k: the graph segmentations' k values: base_k, base_k + inc_k, ...
        max_proposals: keep the best-ranked proposals only (0 keeps all).
        min_box: drop boxes narrower or shorter than this many pixels.
    """

    mode: str = "quality"
    min_size_fraction: float = 0.01
    sigma: float = 0.8
    base_k: int = 150
    inc_k: int = 150
    max_proposals: int = 2000
    min_box: int = 4

    def __post_init__(self) -> None:
        if self.mode not in ("quality", "fast"):
            raise ValueError(f"mode must be 'quality' or 'fast', got {self.mode!r}")
        if not 0 < self.min_size_fraction < 1:
            raise ValueError("min_size_fraction must be in (0, 1)")

    def min_segment_size(self, height: int, width: int) -> int:
        return max(1, round(self.min_size_fraction * max(height, width)))


@functools.lru_cache(maxsize=1)
def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")


def _strategies(cv2: Any, mode: str) -> list[Any]:
    seg = cv2.ximgproc.segmentation
    multiple = seg.createSelectiveSearchSegmentationStrategyMultiple
    out = [
        multiple(
            seg.createSelectiveSearchSegmentationStrategyColor(),
            seg.createSelectiveSearchSegmentationStrategyFill(),
            seg.createSelectiveSearchSegmentationStrategyTexture(),
            seg.createSelectiveSearchSegmentationStrategySize(),
        ),
        multiple(
            seg.createSelectiveSearchSegmentationStrategyFill(),
            seg.createSelectiveSearchSegmentationStrategyTexture(),
            seg.createSelectiveSearchSegmentationStrategySize(),
        ),
    ]
    if mode == "quality":
        out += [
            seg.createSelectiveSearchSegmentationStrategyFill(),
            seg.createSelectiveSearchSegmentationStrategySize(),
        ]
    return out


def selective_search(rgb: np.ndarray, params: ProposalParams = ProposalParams()) -> np.ndarray:
    """Proposals for an `[H, W, 3]` uint8 RGB image, best-ranked first.

    Returns:
        `[N, 4]` float32 boxes, `xyxy` pixels (pixel-corner origin, x1/y1 exclusive).
    """
    import cv2

    rgb = np.ascontiguousarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an [H, W, 3] uint8 RGB image, got {rgb.shape} {rgb.dtype}")
    h, w = rgb.shape[:2]
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    seg = cv2.ximgproc.segmentation
    ss = seg.createSelectiveSearchSegmentation()
    ss.setBaseImage(bgr)
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    lab = cv2.cvtColor(bgr, cv2.COLOR_BGR2Lab)
    images = [hsv, lab]
    ks = [params.base_k, params.base_k + params.inc_k]
    if params.mode == "quality":
        grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
        rgi = cv2.merge([rgb[..., 0], rgb[..., 1], grey])
        images += [grey, np.ascontiguousarray(hsv[..., 0]), rgi]
        ks = [params.base_k + i * params.inc_k for i in range(5)]
    for image in images:
        ss.addImage(image)
    min_size = params.min_segment_size(h, w)
    for k in ks:
        ss.addGraphSegmentation(seg.createGraphSegmentation(params.sigma, float(k), min_size))
    for strategy in _strategies(cv2, params.mode):
        ss.addStrategy(strategy)
    _libc().srand(0)  # OpenCV ranks regions with rand(): make the order repeatable
    rects = np.asarray(ss.process(), dtype=np.float32).reshape(-1, 4)
    boxes = np.column_stack(
        [rects[:, 0], rects[:, 1], rects[:, 0] + rects[:, 2], rects[:, 1] + rects[:, 3]]
    )
    keep = (rects[:, 2] >= params.min_box) & (rects[:, 3] >= params.min_box)
    boxes = boxes[keep]
    if params.max_proposals:
        boxes = boxes[: params.max_proposals]
    return boxes.astype(np.float32)


def cache_root() -> Path:
    import platformdirs

    return Path(os.environ.get("DFSU_CACHE") or platformdirs.user_cache_dir("dfsu-kitchen"))


def cached_proposals(
    rgb: np.ndarray, params: ProposalParams = ProposalParams(), cache: Path | None = None
) -> np.ndarray:
    """`selective_search` through an on-disk cache keyed by image content and parameters."""
    from kitchen_sim.dataset import write_bytes

    key = hashlib.sha1(np.ascontiguousarray(rgb).tobytes())
    key.update(str(rgb.shape).encode())
    key.update(json.dumps(asdict(params), sort_keys=True).encode())
    path = (cache or cache_root() / "proposals") / f"{key.hexdigest()}.npy"
    if path.is_file():
        try:
            return np.load(path)
        except (OSError, ValueError):
            path.unlink(missing_ok=True)  # a damaged entry: compute it again
    boxes = selective_search(rgb, params)
    buf = io.BytesIO()
    np.save(buf, boxes)
    write_bytes(path, buf.getvalue())
    return boxes


RECALL_COUNTS = (100, 300, 1000, 2000, 0)  # 0: all proposals


def proposal_recall(
    folder: Path,
    mode: str = "quality",
    num_images: int = 20,
    counts: tuple[int, ...] = RECALL_COUNTS,
) -> dict:
    """Per category, the fraction of labelled areas that some proposal covers with IoU >=
    0.5 and >= 0.7, keeping the best-ranked `n` proposals, for each `n` in `counts`."""
    from dfsu.core.data import load_detection_data
    from dfsu.core.sampling import iou
    from kitchen_sim.ontology import CATEGORIES

    data = load_detection_data(folder, num_images)
    params = ProposalParams(mode=mode, max_proposals=0)
    hits = {(n, t): np.zeros(len(CATEGORIES) + 1) for n in counts for t in (0.5, 0.7)}
    totals = np.zeros(len(CATEGORIES) + 1)
    numbers, seconds = [], []
    for i in range(len(data)):
        start = time.perf_counter()
        boxes = cached_proposals(data.rgb(i), params)
        seconds.append(time.perf_counter() - start)
        numbers.append(len(boxes))
        gt, labels = data.gt_boxes[i], data.gt_labels[i]
        np.add.at(totals, labels, 1)
        for n in counts:
            kept = boxes[:n] if n else boxes
            best = iou(gt, kept).max(dim=1).values.numpy() if len(kept) else np.zeros(len(gt))
            for t in (0.5, 0.7):
                np.add.at(hits[(n, t)], labels[best >= t], 1)
    per_category = {
        c.name: {
            f"iou{t}@{n or 'all'}": float(hits[(n, t)][c.id] / totals[c.id])
            if totals[c.id]
            else None
            for n in counts
            for t in (0.5, 0.7)
        }
        | {"areas": int(totals[c.id])}
        for c in CATEGORIES
    }
    overall = {
        f"iou{t}@{n or 'all'}": float(hits[(n, t)].sum() / max(totals.sum(), 1))
        for n in counts
        for t in (0.5, 0.7)
    }
    return {
        "mode": mode,
        "images": len(data),
        "mean_proposals": float(np.mean(numbers)),
        "mean_seconds": float(np.mean(seconds)),
        "per_category": per_category,
        "overall": overall,
    }


def recall_table(report: dict) -> str:
    """The recall report as a fixed-width table."""
    keys = [k for k in report["overall"]]
    head = f"{'category':<24}{'areas':>6} " + " ".join(f"{k:>13}" for k in keys)
    lines = [
        f"selective search ({report['mode']}): {report['images']} images, "
        f"{report['mean_proposals']:.0f} proposals and {report['mean_seconds']:.1f} s "
        "per image on average",
        head,
    ]
    for name, row in report["per_category"].items():
        cells = " ".join(f"{'-':>13}" if row[k] is None else f"{row[k]:>13.2f}" for k in keys)
        lines.append(f"{name:<24}{row['areas']:>6} {cells}")
    lines.append(f"{'all':<24}{'':>6} " + " ".join(f"{report['overall'][k]:>13.2f}" for k in keys))
    return "\n".join(lines)
