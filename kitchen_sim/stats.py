"""Dataset statistics: counts per category, areas per image, box sizes and visibility, as a
table and as a figure."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from kitchen_sim.dataset import read_annotations
from kitchen_sim.motion import MOTION_TYPES
from kitchen_sim.ontology import CATEGORIES


def dataset_stats(folder: Path) -> dict[str, Any]:
    """Summary numbers of a finished dataset (see `stats_table` for what they are)."""
    coco = read_annotations(folder)
    anns = coco["annotations"]
    per_image = Counter(a["image_id"] for a in anns)
    counts = [per_image.get(img["id"], 0) for img in coco["images"]]
    rooms = Counter(img.get("room", "?") for img in coco["images"])
    sizes = np.array([np.sqrt(a["bbox"][2] * a["bbox"][3]) for a in anns]) if anns else np.zeros(0)
    return {
        "images": len(coco["images"]),
        "areas": len(anns),
        "rooms": dict(sorted(rooms.items())),
        "per_category": {c.name: sum(a["category_id"] == c.id for a in anns) for c in CATEGORIES},
        "areas_per_image": {
            "mean": float(np.mean(counts)) if counts else 0.0,
            "median": float(np.median(counts)) if counts else 0.0,
            "min": int(min(counts, default=0)),
            "max": int(max(counts, default=0)),
        },
        "box_side_px": {
            "median": float(np.median(sizes)) if len(sizes) else 0.0,
            "p10": float(np.percentile(sizes, 10)) if len(sizes) else 0.0,
            "p90": float(np.percentile(sizes, 90)) if len(sizes) else 0.0,
        },
        "truncated": sum(bool(a.get("truncated")) for a in anns),
        "motion": {
            t: sum(a.get("motion", {}).get("type") == t for a in anns) for t in MOTION_TYPES
        },
    }


def stats_table(stats: dict[str, Any]) -> str:
    per = stats["per_category"]
    api = stats["areas_per_image"]
    lines = [
        f"images {stats['images']}   labelled areas {stats['areas']}   "
        f"rooms {', '.join(f'{k} {v}' for k, v in stats['rooms'].items())}",
        f"areas per image: mean {api['mean']:.1f}, median {api['median']:.0f}, "
        f"min {api['min']}, max {api['max']}",
        f"box side (sqrt(w*h)) px: p10 {stats['box_side_px']['p10']:.0f}, median "
        f"{stats['box_side_px']['median']:.0f}, p90 {stats['box_side_px']['p90']:.0f}   "
        f"truncated {stats['truncated']}",
        "areas that move: "
        + ", ".join(f"{t} {n}" for t, n in stats["motion"].items())
        + " (motion labels)",
        "",
        f"{'id':>2}  {'category':<24} {'areas':>7} {'share':>7}",
    ]
    total = max(stats["areas"], 1)
    for c in CATEGORIES:
        lines.append(f"{c.id:>2}  {c.name:<24} {per[c.name]:>7} {per[c.name] / total:>7.1%}")
    return "\n".join(lines)


def stats_figure(folder: Path, path: Path) -> None:
    """Four panels: areas per category, areas per image, box sizes, visibility."""
    from kitchen_sim.visualize import pyplot, save_figure

    plt = pyplot()

    coco = read_annotations(folder)
    anns = coco["annotations"]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    names = [c.name for c in CATEGORIES]
    counts = [sum(a["category_id"] == c.id for a in anns) for c in CATEGORIES]
    colours = [tuple(v / 255 for v in c.colour) for c in CATEGORIES]
    ax = axes[0, 0]
    ax.barh(names[::-1], counts[::-1], color=colours[::-1], edgecolor="0.3")
    ax.set_title("labelled areas per category")
    per_image = Counter(a["image_id"] for a in anns)
    ax = axes[0, 1]
    ax.hist([per_image.get(img["id"], 0) for img in coco["images"]], bins=20, color="0.4")
    ax.set_title("labelled areas per image")
    ax = axes[1, 0]
    sides = [np.sqrt(a["bbox"][2] * a["bbox"][3]) for a in anns]
    ax.hist(sides, bins=np.geomspace(3, max(sides, default=4) + 1, 30), color="tab:blue")
    ax.set_xscale("log")
    ax.set_title("box size, sqrt(w x h) in pixels")
    ax = axes[1, 1]
    ax.hist([a.get("visibility", 1.0) for a in anns], bins=20, range=(0, 1), color="tab:green")
    ax.set_title("visible fraction of each labelled area")
    fig.suptitle(f"{Path(folder).name}: {len(coco['images'])} images, {len(anns)} areas")
    fig.tight_layout()
    save_figure(fig, path)
