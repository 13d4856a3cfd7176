"""The learned detector as one ONNX graph, run by ONNX Runtime: no PyTorch at inference.

The graph is the whole detector: an RGB image in (uint8 `[H, W, 3]`, any size), its
pre-processing (to [0, 1], the transform's normalisation and resize), the backbone, the
proposal network and its NMS, the RoI heads and the boxes mapped back to the image's
pixels; out come `boxes` (`[N, 4]` xyxy, float32), `labels` (`[N]`, int64, ontology ids)
and `scores` (`[N]`), best first, and for a model with motion heads `motion` (`[N, 9]`,
12 or 13: the heads' raw outputs, which `rcnn.box_motions` reads with the caller's
intrinsics). It keeps every detection above `CURVE_SCORE` (at most `CURVE_DETECTIONS`, as
curves and AP need them); the detector's own operating threshold and detection count are
applied after (`rcnn.detect`), which gives exactly the detections the graph would give
with them inside (a weaker box never suppresses a stronger one in NMS). The NMS overlap is
the checkpoint's, inside the graph.

    dfsu export --checkpoint RUN/model.safetensors          # writes RUN/model.onnx
    Detector.from_checkpoint("RUN/model.safetensors", runtime="onnx")

The graph's metadata holds the checkpoint's SHA-256, so a graph left from an older
checkpoint is never used for a newer one: `exported` writes it again.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import tempfile
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from dfsu.core.checkpoint import CheckpointError, read_meta
from dfsu.core.detector import CURVE_DETECTIONS, CURVE_SCORE, load_checkpoint
from dfsu.learned.rcnn import configure_inference

OPSET = 17
SUFFIX = ".onnx"
OUTPUTS = ("boxes", "labels", "scores", "motion")


class _Graph(nn.Module):
    """What the graph computes: a uint8 image in, boxes, labels and scores out (and the
    motion heads' outputs, where the model has them)."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, rgb: torch.Tensor) -> tuple[torch.Tensor, ...]:
        image = rgb.permute(2, 0, 1).float() / 255.0
        out = self.model([image])[0]
        return tuple(out[name] for name in OUTPUTS if name in out)


def _need(package: str) -> Any:
    try:
        return importlib.import_module(package)
    except ImportError:
        raise CheckpointError(
            f"the ONNX runtime needs {package}: pip install 'dfsu-kitchen[onnx]'"
        ) from None


def checkpoint_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def export_onnx(checkpoint: Path, out: Path | None = None, scale: float = 1.0) -> Path:
    """Write the learned detector of `checkpoint` as an ONNX graph at `out` (default: beside
    it, `model.onnx` for `model.safetensors`), atomically; returns its path. `scale` > 1
    makes the graph detect images that many times the size the checkpoint detects at (its
    transform's sizes times `scale`).

    Raises:
        CheckpointError: for a missing or damaged checkpoint, or one of the paper's pipeline
            (its selective search is not a graph).
    """
    onnx = _need("onnx")
    checkpoint = Path(checkpoint)
    out = Path(out) if out is not None else checkpoint.with_suffix(SUFFIX)
    model, meta = load_checkpoint(checkpoint)
    if meta.mode != "rcnn":
        raise CheckpointError(
            f"{str(checkpoint)!r} is the paper's pipeline (mode {meta.mode}); only the learned "
            "detector (dfsu train --arch rcnn) exports to ONNX"
        )
    config = meta.detector
    curve = replace(
        config,
        score_threshold=min(CURVE_SCORE, config.score_threshold),
        max_detections=max(CURVE_DETECTIONS, config.max_detections),
    )
    configure_inference(model, curve)
    transform: Any = model.transform
    transform.min_size = tuple(round(s * scale) for s in transform.min_size)
    transform.max_size = round(transform.max_size * scale)
    h, w = 240, 320  # any size: height and width are the graph's dynamic axes
    example = torch.zeros(h, w, 3, dtype=torch.uint8)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with warnings.catch_warnings():  # the tracer's notes on torchvision's shape arithmetic
            warnings.simplefilter("ignore")
            torch.onnx.export(
                _Graph(model).eval(),
                (example,),
                tmp,
                dynamo=False,
                opset_version=OPSET,
                input_names=["rgb"],
                output_names=list(
                    OUTPUTS[: 4 if getattr(model.roi_heads, "motion_head", None) else 3]
                ),
                dynamic_axes={"rgb": {0: "height", 1: "width"}},
            )
        graph = onnx.load(tmp)
        for key, value in (
            ("dfsu_checkpoint_sha256", checkpoint_digest(checkpoint)),
            ("dfsu_nms_iou", repr(config.nms_iou)),
            ("dfsu_min_score", repr(curve.score_threshold)),
        ):
            graph.metadata_props.add(key=key, value=value)
        onnx.save(graph, tmp)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


class OnnxRcnn:
    """An exported learned detector in an ONNX Runtime session: `graph(rgb)` gives the
    boxes, labels and scores of a uint8 `[H, W, 3]` image as numpy arrays. Pickles as its
    path (a vector env's workers open their own sessions)."""

    def __init__(self, path: Path, threads: int | None = None) -> None:
        self.path = Path(path)
        self.threads = threads
        self._open()

    def _open(self) -> None:
        ort = _need("onnxruntime")
        options = ort.SessionOptions()
        options.intra_op_num_threads = self.threads or torch.get_num_threads()
        options.inter_op_num_threads = 1
        self._session = ort.InferenceSession(
            str(self.path), options, providers=["CPUExecutionProvider"]
        )
        self.metadata = self._session.get_modelmeta().custom_metadata_map
        self.outputs = tuple(o.name for o in self._session.get_outputs())

    def __getstate__(self) -> dict[str, Any]:
        return {"path": self.path, "threads": self.threads}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._open()

    def eval(self) -> OnnxRcnn:
        return self

    @property
    def min_score(self) -> float:
        """The lowest score the graph keeps."""
        return float(self.metadata["dfsu_min_score"])

    def __call__(self, rgb: np.ndarray) -> dict[str, np.ndarray]:
        """The graph's outputs (`OUTPUTS`: boxes, labels, scores, and motion where it has
        heads for it) by name."""
        image = np.ascontiguousarray(rgb, dtype=np.uint8)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"expected an RGB image [H, W, 3], got shape {image.shape}")
        return dict(zip(self.outputs, self._session.run(None, {"rgb": image}), strict=True))


def exported(checkpoint: Path) -> OnnxRcnn:
    """The ONNX graph of `checkpoint` beside it, in a session; exported first where it is
    missing or was exported from another checkpoint."""
    checkpoint = Path(checkpoint)
    read_meta(checkpoint)  # a clear error for a missing or foreign file
    path = checkpoint.with_suffix(SUFFIX)
    if path.is_file():
        graph = OnnxRcnn(path)
        if graph.metadata.get("dfsu_checkpoint_sha256") == checkpoint_digest(checkpoint):
            return graph
    return OnnxRcnn(export_onnx(checkpoint, path))
