"""Figures of the evaluation: precision-recall and ROC-style curves, confusion matrices and
sample detections beside the ground truth."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kitchen_sim.dataset import write_bytes
from kitchen_sim.ontology import CATEGORIES
from kitchen_sim.visualize import pyplot, save_figure


def pr_and_roc(curves: dict[str, dict[str, list[float]]], path: Path, title: str = "") -> None:
    """Left: precision against recall; right (the paper's ROC figure): recall against false
    positives per image, on a log axis. One line per model or round."""
    plt = pyplot()
    fig, (pr, roc) = plt.subplots(1, 2, figsize=(11, 4.2))
    for name, c in curves.items():
        pr.plot(c["recall"], c["precision"], label=name)
        fppi = np.maximum(np.array(c["fp_per_image"]), 1e-3)
        roc.plot(fppi, c["recall"], label=name)
    pr.set(
        xlabel="recall",
        ylabel="precision",
        xlim=(0, 1),
        ylim=(0, 1.02),
        title="precision-recall (IoU > 0.5, right class)",
    )
    roc.set(
        xlabel="false positives per image",
        ylabel="recall",
        xscale="log",
        ylim=(0, 1.02),
        title="ROC-style: recall vs false positives",
    )
    for ax in (pr, roc):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def confusion(cm: np.ndarray, path: Path, title: str, classes: Sequence[str] | None = None) -> None:
    """Row-normalised confusion matrix (truth rows, prediction columns, background first)
    over the ontology's categories, or `classes`."""
    plt = pyplot()
    names = ["background", *(classes or [c.name for c in CATEGORIES])]
    rows = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(8.5, 7.5))
    im = ax.imshow(rows, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    for i in range(len(names)):
        for j in range(len(names)):
            if cm[i, j]:
                ax.text(
                    j,
                    i,
                    str(cm[i, j]),
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="white" if rows[i, j] > 0.5 else "black",
                )
    ax.set(xlabel="predicted", ylabel="labelled", title=f"confusion: {title}")
    fig.colorbar(im, fraction=0.046)
    fig.tight_layout()
    save_figure(fig, path)


def samples(
    data: Any,
    results: Any,
    threshold: float,
    path: Path,
    count: int = 4,
    colours: Sequence[tuple[int, int, int]] | None = None,
) -> None:
    """A few images: ground truth (left) beside detections (right), colour-coded (by the
    ontology, or one colour per id of `colours`)."""
    from PIL import Image

    from kitchen_sim.visualize import draw_boxes

    rows = []
    for k in range(min(count, len(results))):
        r = results[k]
        rgb = data.rgb(k)
        keep = r.det.scores >= threshold
        truth = draw_boxes(rgb, r.gt_boxes, r.gt_labels, legend=False, colours=colours)
        found = draw_boxes(
            rgb, r.det.boxes[keep], r.det.labels[keep], r.det.scores[keep], colours=colours
        )
        row = Image.new("RGB", (truth.width + found.width, found.height), (255, 255, 255))
        row.paste(truth, (0, 0))
        row.paste(found, (truth.width, 0))
        rows.append(row)
    if not rows:
        return
    sheet = Image.new("RGB", (max(r.width for r in rows), sum(r.height for r in rows)), "white")
    y = 0
    for row in rows:
        sheet.paste(row, (0, y))
        y += row.height
    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    write_bytes(path, buf.getvalue())


def loss_curves(rows: list[dict[str, float]], path: Path, title: str) -> None:
    """Each loss term and their sum against the epoch (the learned detector's training)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    epochs = [r["epoch"] for r in rows]
    for key in [k for k in rows[0] if k.startswith("loss_")] + ["train_loss"]:
        ax.plot(epochs, [r[key] for r in rows], lw=2.5 if key == "train_loss" else 1.2, label=key)
    ax.set(xlabel="epoch", ylabel="loss", title=title, yscale="log")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
