"""The detection track of DFSU-Kitchen's benchmark (`kitchen_sim.benchmark`): a detector,
ours by its checkpoint or anyone's by its COCO results, scored over every test split of the
protocol, into a result file that carries the protocol's version, the code's commit, the
package versions and the machine, beside a report per split."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache, partial
from pathlib import Path
from typing import Any

from dfsu.core.evaluate import evaluate_results, read_coco_results, results_from_coco, write_report
from dfsu.core.photos import CategoryMap, dataset_categories, evaluate_photos
from dfsu.core.progress import Progress
from dfsu.reproduce import evaluate_checkpoint
from kitchen_sim import benchmark
from kitchen_sim.dataset import write_json
from kitchen_sim.generate import generate

THRESHOLD = 0.5  # the operating score threshold of outside detections, as `dfsu evaluate`'s


class BenchmarkError(ValueError):
    """A benchmark request that cannot be scored (missing splits, a bad results folder)."""


def _summary(metrics: dict[str, Any]) -> dict[str, Any]:
    op = metrics["operating_point"]
    return {
        "images": metrics["images"],
        "threshold": op["threshold"],
        "precision": op["precision"],
        "recall": op["recall"],
        "f1": op["f1"],
        "ap50": metrics["coco"]["ap50"],
        "ap": metrics["coco"]["ap"],
        "seconds_per_image": metrics.get("seconds_per_image"),
        "f1_per_category": {k: v["f1"] for k, v in op["per_category"].items()},
        "motion": metrics.get("motion"),  # OPD's levels over the parts that move
    }


def machine() -> dict[str, Any]:
    """`kitchen_sim.benchmark.machine()` with the CPU kernels PyTorch runs and any GPU."""
    import torch

    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    return {**benchmark.machine(), "kernels": torch.backends.cpu.get_cpu_capability(), "gpu": gpu}


def detect(
    data: Path,
    out: Path,
    name: str,
    *,
    checkpoint: Path | None = None,
    detections: Path | None = None,
    runtime: str = "torch",
    photos: tuple[Path, ...] = (),
    category_map: tuple[str, ...] = (),
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Score a checkpoint or a folder of COCO results (`SPLIT.json` for each test split) over
    the protocol's test splits in `data` (generated there where missing, as `kitchen-sim
    benchmark generate` makes them, and verified against the protocol's bytes); write the result
    file `out` and each split's report in `out`'s folder, under `out`'s stem. `photos`:
    real photo sets (COCO, another label set, named by `category_map`'s NAME=CATEGORY items)
    the checkpoint is scored on as well, under `photos:FOLDER` beside the splits."""
    if (checkpoint is None) == (detections is None):
        raise BenchmarkError("give a checkpoint or a folder of detections, not both")
    if photos and (checkpoint is None or not category_map):
        raise BenchmarkError("photo sets go with a checkpoint and a --category-map")
    verified, metrics = {}, {}
    for split in benchmark.TEST_SPLITS:
        folder = data / split
        if not (folder / "annotations.json").is_file():  # made (or finished) here
            config = benchmark.DETECTION_SPLITS[split]
            generate(folder, config, resume=folder.exists(), progress=progress is not None)
        verified[split] = benchmark.verify(folder).identical
        report = out.parent / out.stem / split
        if checkpoint is not None:
            m = evaluate_checkpoint(checkpoint, folder, report, progress, runtime=runtime)
        else:
            assert detections is not None
            m = _score_results(folder, detections / f"{split}.json", report)
        metrics[split] = _summary(m)
    for folder in photos:
        assert checkpoint is not None
        cmap = CategoryMap.parse(list(category_map), dataset_categories(folder))
        report = out.parent / out.stem / f"photos-{folder.name}"
        m = evaluate_photos(checkpoint, folder, cmap, report, progress, runtime=runtime)
        metrics[f"photos:{folder.name}"] = _summary(m)
    result = {
        **benchmark.result_header("detect", name, privileged=False),
        "machine": machine(),
        "detector": {"checkpoint": str(checkpoint)}
        if checkpoint
        else {"detections": str(detections)},
        "data_identical": verified,
        "metrics": metrics,
    }
    write_json(out, result)
    return result


@cache  # one detector a process: the check below and a one-process run share it
def _load_detector(checkpoint: Path, runtime: str, threshold: float) -> Any:
    from dfsu.core.detector import Detector

    return Detector.from_checkpoint(checkpoint, runtime=runtime, score_threshold=threshold)


def detector_maker(
    checkpoint: Path, runtime: str = "torch", threshold: float = 0.1
) -> tuple[Callable[[], Any], str]:
    """For the acting track fed by a checkpoint (`kitchen_sim.benchmark.run_act`'s
    `detector`): a picklable callable that loads it in each worker, checked by loading it
    once here, and what feeds the detections, as the result file says (with the runtime
    that ran it: what "auto" resolved to)."""
    detector = _load_detector(checkpoint, runtime, threshold)  # a bad checkpoint fails here
    what = f"dfsu checkpoint {checkpoint} ({detector.runtime}, scores >= {threshold:g})"
    return partial(_load_detector, checkpoint, runtime, threshold), what


def _score_results(folder: Path, path: Path, report: Path) -> dict[str, Any]:
    from dfsu.core.data import load_detection_data

    if not path.is_file():
        raise BenchmarkError(f"no detections {path}: expected one COCO results file per split")
    data = load_detection_data(folder)
    results = results_from_coco(data, read_coco_results(path))
    h, w = data.images[0].shape[1:]
    metrics = {**evaluate_results(results, THRESHOLD, w, h), "seconds_per_image": None}
    write_report(report, path.name, metrics, data, results, THRESHOLD)
    return metrics
