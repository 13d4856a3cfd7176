"""`kitchen-sim`: render labelled views of simulated rooms.

Bad input ends with a one-line message on stderr and exit status 2; no traceback.
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise CliError(message)


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer seed >= 0, got {value}")
    return value


def get_parser() -> argparse.ArgumentParser:
    from kitchen_sim.scene import ROOMS

    parser = _Parser(prog="kitchen-sim", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    render = sub.add_parser("render", help="render one labelled view from Baxter's head camera")
    render.add_argument("--seed", type=_seed, required=True, help="scene seed (integer >= 0)")
    render.add_argument(
        "--room",
        default="kitchen",
        help=f"room family, one of: {', '.join(ROOMS)} (default: kitchen)",
    )
    render.add_argument("--width", type=_positive, default=640, help="image width (px)")
    render.add_argument("--height", type=_positive, default=480, help="image height (px)")
    render.add_argument(
        "--shadow-size",
        type=int,
        default=1024,
        help="shadow map size in texels, 0 for no shadows (default 1024)",
    )
    render.add_argument("--multisamples", type=int, default=4, help="MSAA samples (default 4)")
    render.add_argument("--out", type=Path, required=True, help="output folder")
    return parser


def _writable_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".kitchen-sim-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise CliError(f"cannot write to output folder {str(path)!r}: {exc.strerror}") from None
    return path


def _png(image: object) -> bytes:
    buf = io.BytesIO()
    image.save(buf, format="PNG")  # type: ignore[attr-defined]
    return buf.getvalue()


def cmd_render(args: argparse.Namespace) -> str:
    from PIL import Image

    from kitchen_sim import dataset
    from kitchen_sim.labels import LabelParams, area_index, render_labelled
    from kitchen_sim.ontology import category
    from kitchen_sim.render import Renderer, RenderSettings
    from kitchen_sim.scene import sample_scene
    from kitchen_sim.scene.build import build
    from kitchen_sim.visualize import draw_boxes, segmentation_image

    try:
        spec = sample_scene(args.room, args.seed)
        settings = RenderSettings(args.shadow_size, args.multisamples)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    out = _writable_dir(args.out)
    start = time.perf_counter()
    scene = build(spec)
    data = scene.make_data()
    params = LabelParams()
    with Renderer(scene.model, args.width, args.height, settings) as renderer:
        view = render_labelled(scene, data, renderer, params)
    frame, labels = view.frame, view.labels

    index = area_index(scene)
    area_category = np.zeros(scene.model.ngeom + 1, dtype=np.int64)
    for k, area in enumerate(scene.areas):
        area_category[index.geom_ids[k]] = area.category_id
    overlay = draw_boxes(frame.rgb, [lb.bbox for lb in labels], [lb.category_id for lb in labels])
    dataset.write_bytes(out / "rgb.png", _png(Image.fromarray(frame.rgb)))
    buf = io.BytesIO()
    np.save(buf, frame.depth)
    dataset.write_bytes(out / "depth.npy", buf.getvalue())
    buf = io.BytesIO()
    np.save(buf, frame.segmentation)
    dataset.write_bytes(out / "segmentation.npy", buf.getvalue())
    dataset.write_bytes(
        out / "segmentation.png", _png(segmentation_image(frame.segmentation, area_category))
    )
    dataset.write_bytes(out / "overlay.png", _png(overlay))
    image = dataset.coco_image(
        1, "rgb.png", args.width, args.height, seed=spec.seed, room=spec.room
    )
    anns = [dataset.coco_annotation(i + 1, 1, lb) for i, lb in enumerate(labels)]
    info = {
        "description": f"kitchen-sim render, {spec.room} seed {spec.seed}",
        "label_params": params.to_dict(),
        "renderer": {
            "width": args.width,
            "height": args.height,
            "shadow_size": settings.shadow_size,
            "multisamples": settings.multisamples,
        },
    }
    dataset.write_json(out / "annotations.json", dataset.coco_document([image], anns, info))
    dataset.write_json(out / "scene.json", spec.to_dict())
    cats = {category(lb.category_id).name for lb in labels}
    return (
        f"{spec.room} seed {spec.seed} ({spec.layout}): {len(labels)} labelled areas in "
        f"{len(cats)} categories, {args.width}x{args.height} -> {out} "
        f"({time.perf_counter() - start:.1f} s)"
    )


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = get_parser().parse_args(argv)
        print({"render": cmd_render}[args.command](args))
    except CliError as exc:
        print(f"kitchen-sim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("kitchen-sim: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
