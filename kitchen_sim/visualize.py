"""Pictures people look at: colour-coded box overlays with a legend, segmentation maps, and
the two steps every matplotlib figure here shares (`pyplot`, `save_figure`)."""

from __future__ import annotations

import io
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from kitchen_sim.camera import CameraPose, Intrinsics, backproject, project
from kitchen_sim.dataset import write_bytes
from kitchen_sim.motion import MOTION_TYPES, BoxMotions
from kitchen_sim.ontology import CATEGORIES, category

BoxLike = Sequence[float]


def pyplot() -> Any:
    """`matplotlib.pyplot` on the off-screen Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path) -> None:
    """Write a matplotlib figure as a PNG (100 dpi), atomically, and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    pyplot().close(fig)
    write_bytes(path, buf.getvalue())


def _font(size: int) -> ImageFont.FreeTypeFont:
    font = ImageFont.load_default(size=size)
    if not isinstance(font, ImageFont.FreeTypeFont):  # Pillow < 10.1 has no sized default
        raise RuntimeError("overlays need Pillow >= 10.1")
    return font


def draw_boxes(
    rgb: np.ndarray,
    boxes: Sequence[BoxLike] | np.ndarray,
    category_ids: Sequence[int] | np.ndarray,
    scores: Sequence[float] | np.ndarray | None = None,
    legend: bool = True,
    colours: Sequence[tuple[int, int, int]] | None = None,
) -> Image.Image:
    """Draw `xyxy` boxes in their categories' colours, with a legend panel on the right.

    Each box gets a thin white halo so that dark colours (black for two-hands raise-and-move)
    stay visible on dark surfaces. With `scores`, each box is captioned with its score.
    `colours` (one per id, from id 1; no legend) draws the ids of another set of classes.
    """
    image = Image.fromarray(np.asarray(rgb, dtype=np.uint8)).convert("RGB")
    draw = ImageDraw.Draw(image)
    width = max(1, round(image.height / 240))
    font = _font(max(10, image.height // 40))
    for i, (box, cid) in enumerate(zip(boxes, category_ids, strict=True)):
        colour = colours[int(cid) - 1] if colours else category(int(cid)).colour
        x0, y0, x1, y1 = (float(v) for v in box)
        # xyxy with pixel-corner origin: the last covered pixel is x1 - 1
        rect = (x0, y0, max(x0, x1 - 1), max(y0, y1 - 1))
        draw.rectangle(rect, outline=(255, 255, 255), width=width + 2)
        draw.rectangle(rect, outline=colour, width=width)
        if scores is not None:
            draw.text(
                (x0 + 2, max(0, y0 - font.size - 2)),
                f"{scores[i]:.2f}",
                fill=colour,
                font=font,
                stroke_width=1,
                stroke_fill=(255, 255, 255),
            )
    if not legend or colours:
        return image
    return _with_legend(image, Counter(int(c) for c in category_ids))


MOTION_COLOURS = {"rotation": (255, 230, 0), "translation": (0, 230, 255)}
MOTION_LENGTH = 0.15  # metres of axis drawn
NOMINAL_DEPTH = 1.5  # metres: where a translation is drawn from without a depth image


def draw_motion(
    image: Image.Image,
    boxes: np.ndarray,
    motion: BoxMotions,
    intrinsics: Intrinsics,
    depth: np.ndarray | None = None,
) -> Image.Image:
    """Draw the motion of each box that moves (`BoxMotions`, in the camera's frame: labels'
    or a detector's) onto `image` (`draw_boxes`' picture): a rotation's axis through its
    origin (yellow, a dot on the origin), a translation from the box's centre (cyan),
    lifted by `depth` where given (else `NOMINAL_DEPTH` metres), each arrow pointing the
    way that opens it (for a rotation, right-handed about it), within the camera's picture
    (an arrow that runs out of it leaves the legend beside it as it was)."""
    k = intrinsics
    camera = CameraPose(np.zeros(3), np.eye(3))  # the motions' own frame
    picture = image.crop((0, 0, k.width, k.height))
    draw = ImageDraw.Draw(picture)
    width = max(2, round(k.height / 160))
    for box, kind, axis, origin in zip(
        np.asarray(boxes).reshape(-1, 4), motion.types, motion.axes, motion.origins, strict=True
    ):
        if kind < 0:
            continue
        axis = axis.astype(float)
        rotation = not np.isnan(origin).any()
        if rotation:
            start = origin.astype(float) - MOTION_LENGTH / 2 * axis
        else:
            x0, y0, x1, y1 = box
            u, v = (x0 + x1) / 2, (y0 + y1) / 2
            row, col = min(int(v), k.height - 1), min(int(u), k.width - 1)
            z = NOMINAL_DEPTH if depth is None else float(depth[row, col])
            if not np.isfinite(z):
                continue
            start = backproject(np.array([[u, v]]), np.array([z]), camera, k)[0]
        ends = [start, start + MOTION_LENGTH * axis] + ([origin.astype(float)] if rotation else [])
        uv, z_ends = project(np.array(ends), camera, k)
        if (z_ends <= 1e-3).any():
            continue
        a, b = (tuple(p) for p in uv[:2])
        colour = MOTION_COLOURS[MOTION_TYPES[int(kind)]]
        draw.line((a, b), fill=(0, 0, 0), width=width + 2)
        draw.line((a, b), fill=colour, width=width)
        d = np.subtract(b, a)
        n = float(np.hypot(*d))
        if n > 1e-6:  # the arrowhead
            d /= n
            side = np.array([-d[1], d[0]])
            head = 3.0 * width
            tip = np.asarray(b)
            wing = [tuple(tip - head * d + s * head * 0.6 * side) for s in (-1, 1)]
            draw.polygon([tuple(tip), *wing], fill=colour, outline=(0, 0, 0))
        if rotation:
            (ox, oy), r = uv[2], width + 1
            draw.ellipse((ox - r, oy - r, ox + r, oy + r), fill=colour)
    image.paste(picture)
    return image


def _with_legend(image: Image.Image, counts: Counter[int]) -> Image.Image:
    size = max(12, image.height // 34)
    font = _font(size)
    row = int(size * 1.5)
    longest = max(font.getlength(f"{c.id:>2} {c.name} (00)") for c in CATEGORIES)
    panel_w = int(longest + size * 2.5)
    canvas = Image.new("RGB", (image.width + panel_w, max(image.height, row * 13)), (250, 250, 250))
    canvas.paste(image, (0, 0))
    draw = ImageDraw.Draw(canvas)
    x = image.width + size // 2
    draw.text((x, size // 2), "functional areas", fill=(20, 20, 20), font=font)
    for i, c in enumerate(CATEGORIES):
        y = size // 2 + row * (i + 1)
        draw.rectangle((x, y + 2, x + size, y + size + 2), fill=c.colour, outline=(90, 90, 90))
        shade = (20, 20, 20) if counts.get(c.id) else (170, 170, 170)
        draw.text(
            (x + size + 6, y), f"{c.id:>2} {c.name} ({counts.get(c.id, 0)})", fill=shade, font=font
        )
    return canvas


def segmentation_image(segmentation: np.ndarray, area_category: np.ndarray) -> Image.Image:
    """Colour a geom-id map: functional-area pixels in their category colour, other geoms in
    grey levels that tell neighbouring geoms apart, empty pixels black.

    Args:
        segmentation: `[H, W]` geom ids, -1 for none.
        area_category: `[ngeom + 1]` category id per geom (0 where the geom is no area; the
            extra last entry serves the -1 pixels).
    """
    ids = np.asarray(segmentation)
    grey = (40 + (ids * 97) % 160).astype(np.uint8)
    out = np.repeat(grey[..., None], 3, axis=-1)
    out[ids < 0] = 0
    cats = area_category[ids]
    palette = np.array([(0, 0, 0)] + [c.colour for c in CATEGORIES], dtype=np.uint8)
    mask = cats > 0
    out[mask] = palette[cats[mask]]
    return Image.fromarray(out)
