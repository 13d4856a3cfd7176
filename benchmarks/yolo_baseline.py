"""YOLO11n (Ultralytics) on the benchmark's detection track, as an outside detector reports
on it: trained from scratch (`yolo11n.yaml`: no pretrained weights can be downloaded here)
on the protocol's `train` split with `val` to choose its best epoch, then run on each test
split, its detections written as COCO results (`DETECTIONS/SPLIT.json`) for
`dfsu benchmark detect --detections DETECTIONS` to score.

Our COCO becomes Ultralytics' layout in `WORK/yolo-data`: each split's images copied under
`SPLIT/images/` and a `SPLIT/labels/NAME.txt` beside each, a line a box: `class cx cy w h`,
the class our category id less one (the ontology's 11 functional areas; background is no
class), the box our visible `bbox` (x, y, width, height in pixels) as its centre and size
over the image's width and height; `dataset.yaml` names the classes. Detections come back
the other way: class + 1, the box's corner and size in pixels, the score as given.

Ultralytics installs `opencv-python`, whose `cv2` would replace the contrib wheel's that
selective search needs, so it runs in an environment of its own (`make yolo`:
`.venv-yolo`), reading only the splits' files; nothing of this project is imported.

    .venv-yolo/bin/python benchmarks/yolo_baseline.py --data out/benchmark --work out/yolo \\
        [--epochs 150] [--imgsz 320] [--batch 16] [--device cpu|0]
    .venv/bin/dfsu benchmark detect --detections out/yolo/detections --data out/benchmark \\
        --name "YOLO11n (from scratch)" --out benchmarks/leaderboard/detect-6-yolo11n.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

TRAIN, VAL, TESTS = "train", "val", ("kitchen-test", "indoor-test")


def write_json(path: Path, data: Any) -> None:
    """Write `data` to `path` atomically (a stopped run leaves no half file)."""
    part = path.with_name(path.name + ".part")
    part.write_text(json.dumps(data, indent=1))
    part.replace(path)


def to_yolo(split: Path, out: Path) -> list[str]:
    """The COCO split `split` in Ultralytics' layout under `out` (made once: a finished
    split has `out/done`); returns the class names, in class order."""
    coco = json.loads((split / "annotations.json").read_text())
    names = [c["name"] for c in sorted(coco["categories"], key=lambda c: c["id"])]
    if (out / "done").is_file():
        return names
    shutil.rmtree(out, ignore_errors=True)
    (out / "images").mkdir(parents=True)
    (out / "labels").mkdir()
    boxes: dict[int, list[tuple[int, float, float, float, float]]] = {
        im["id"]: [] for im in coco["images"]
    }
    for a in coco["annotations"]:
        x, y, w, h = a["bbox"]
        if w > 0 and h > 0:
            boxes[a["image_id"]].append((a["category_id"], x, y, w, h))
    for im in coco["images"]:
        name = Path(im["file_name"]).name
        shutil.copyfile(split / im["file_name"], out / "images" / name)
        width, height = im["width"], im["height"]
        lines = [
            f"{c - 1} {(x + w / 2) / width:.6f} {(y + h / 2) / height:.6f} "
            f"{w / width:.6f} {h / height:.6f}"
            for c, x, y, w, h in boxes[im["id"]]
        ]
        (out / "labels" / Path(name).with_suffix(".txt")).write_text(
            "".join(f"{s}\n" for s in lines)
        )
    (out / "done").write_text("")
    return names


def detections(
    model: Any, split: Path, imgsz: int, device: str
) -> tuple[list[dict[str, Any]], float]:
    """The model's COCO results over the split's images, and its seconds an image."""
    coco = json.loads((split / "annotations.json").read_text())
    results, started = [], time.perf_counter()
    for im in coco["images"]:
        (found,) = model.predict(
            str(split / im["file_name"]), imgsz=imgsz, conf=0.001, max_det=100,
            device=device, verbose=False,
        )  # fmt: skip
        boxes = found.boxes
        for (x0, y0, x1, y1), c, s in zip(
            boxes.xyxy.tolist(), boxes.cls.tolist(), boxes.conf.tolist(), strict=True
        ):
            results.append(
                {
                    "image_id": im["id"],
                    "category_id": int(c) + 1,
                    "bbox": [round(v, 2) for v in (x0, y0, x1 - x0, y1 - y0)],
                    "score": round(float(s), 5),
                }
            )
    return results, (time.perf_counter() - started) / len(coco["images"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=Path("out/benchmark"), help="the splits")
    parser.add_argument("--work", type=Path, default=Path("out/yolo"))
    parser.add_argument("--epochs", type=int, default=150)
    parser.add_argument("--imgsz", type=int, default=320)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu", help="cpu, or a CUDA device's index")
    args = parser.parse_args()
    for split in (TRAIN, VAL, *TESTS):
        if not (args.data / split / "annotations.json").is_file():
            raise SystemExit(
                f"no split {args.data / split}: kitchen-sim benchmark generate --out {args.data}"
            )
    os.environ.setdefault("YOLO_OFFLINE", "1")  # nothing to fetch: no hub, no fonts
    from ultralytics import YOLO

    work = args.work.resolve()
    names = to_yolo(args.data / TRAIN, work / "yolo-data" / TRAIN)
    to_yolo(args.data / VAL, work / "yolo-data" / VAL)
    config = work / "yolo-data" / "dataset.yaml"
    config.write_text(
        f"path: {work / 'yolo-data'}\ntrain: {TRAIN}/images\nval: {VAL}/images\n"
        + "names:\n"
        + "".join(f"  {i}: {n}\n" for i, n in enumerate(names))
    )
    run = work / "train"
    last, finished = run / "weights" / "last.pt", run / "finished"
    started = time.perf_counter()
    if not finished.is_file():  # a stopped training resumes from its last epoch
        resume = last.is_file()
        model = YOLO(str(last) if resume else "yolo11n.yaml")
        model.train(
            data=str(config), epochs=args.epochs, imgsz=args.imgsz, batch=args.batch,
            device=args.device, workers=0, seed=args.seed, deterministic=True, pretrained=False,
            amp=False, plots=False, project=str(work), name="train", exist_ok=True,
            resume=resume,
        )  # fmt: skip
        finished.write_text("")
    train_s = time.perf_counter() - started
    model = YOLO(str(run / "weights" / "best.pt"))  # the epoch best on val
    out = work / "detections"
    out.mkdir(parents=True, exist_ok=True)
    record: dict[str, Any] = {"epochs": args.epochs, "imgsz": args.imgsz, "train_s": train_s}
    for split in TESTS:
        results, seconds = detections(model, args.data / split, args.imgsz, args.device)
        write_json(out / f"{split}.json", results)
        record[f"{split}_seconds_per_image"] = seconds
        print(f"{split}: {len(results)} detections, {seconds:.3f} s an image", flush=True)
    write_json(work / "yolo.json", record)


if __name__ == "__main__":
    main()
