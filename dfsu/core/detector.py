"""A detector of either pipeline, from its checkpoint: an image in, `Detections` out.

A checkpoint names its mode, and `PIPELINES`, a plain table, names the package that builds
and runs that mode's model: the paper's pipeline (`dfsu.paper`) or the learned detector
(`dfsu.learned`). It is imported when a checkpoint of its mode is loaded, so this base
imports neither pipeline.

Detections are `kitchen_sim.detections.Detections` (boxes xyxy as ARCHITECTURE.md has
them, category ids, scores), the type the environment, the policies and evaluation take.

    detector = Detector.from_checkpoint("runs/quick/round3/model.safetensors")
    env = KitchenReachEnv(detector=detector)
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
from pathlib import Path
from typing import Any, Protocol, cast

import numpy as np
import torch

from dfsu.core.checkpoint import CheckpointError, CheckpointMeta, DetectorConfig, read_meta
from dfsu.core.proposals import ProposalParams
from kitchen_sim.camera import Intrinsics
from kitchen_sim.detections import Detections

# The package that builds and runs each mode's model (a `Pipeline`).
PIPELINES = {"crop": "dfsu.paper", "shared": "dfsu.paper", "rcnn": "dfsu.learned"}
# What runs a checkpoint: PyTorch, or its exported graph in ONNX Runtime (the module that
# exports and opens the graphs of the modes that have one: `exported(checkpoint)`), or
# "auto": the graph where the mode has one and the `onnx` extra is installed
RUNTIMES = ("torch", "onnx", "auto")
EXPORTS = {"rcnn": "dfsu.learned.onnx"}
ONNX_EXTRA = ("onnx", "onnxruntime")
# Curves and AP need every detection down to this score, up to this many per image
CURVE_SCORE, CURVE_DETECTIONS = 0.05, 300


class Pipeline(Protocol):
    """What a pipeline package (`PIPELINES`) provides to load and run its checkpoints."""

    def build(self, meta: CheckpointMeta) -> torch.nn.Module:
        """The untrained model `meta` describes (its weights come from the file)."""

    def prepare(self, detector: Detector) -> None:
        """Apply the detector's operating point to its model."""

    def detect(
        self,
        detector: Detector,
        rgb: np.ndarray,
        proposals: np.ndarray | None,
        intrinsics: Intrinsics | None = None,
        depth: np.ndarray | None = None,
        up: np.ndarray | None = None,
    ) -> Detections:
        """One image's detections (their motion placed with the camera's `intrinsics`,
        `depth` and `up`, where the model predicts motion)."""


def pipeline(mode: str) -> Pipeline:
    """The package that builds and runs checkpoints of `mode` (`PIPELINES`)."""
    if mode not in PIPELINES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {sorted(PIPELINES)}")
    return cast(Pipeline, importlib.import_module(PIPELINES[mode]))


def load_checkpoint(path: Path) -> tuple[Any, CheckpointMeta]:
    """The model (in eval mode: a `RegionClassifier`, or torchvision's `FasterRCNN` for mode
    "rcnn") and its metadata."""
    from safetensors.torch import load_file

    meta = read_meta(path)
    try:
        tensors = load_file(str(path))
    except Exception as exc:
        raise CheckpointError(f"{str(path)!r}: its tensors cannot be read: {exc}") from None
    model = pipeline(meta.mode).build(meta)
    try:
        model.load_state_dict(tensors, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(
            f"{str(path)!r} does not fit a {meta.backbone} model: {str(exc).splitlines()[0]}"
        ) from None
    return model.eval(), meta


def image_tensor(image: torch.Tensor | np.ndarray) -> torch.Tensor:
    """`[3, H, W]` float in [0, 1] from a uint8 `[3, H, W]` tensor or `[H, W, 3]` array."""
    if isinstance(image, np.ndarray):
        image = torch.from_numpy(np.array(image, dtype=np.uint8)).permute(2, 0, 1)  # a copy
    return image.float() / 255.0 if image.dtype == torch.uint8 else image.float()


class Detector:
    """A callable `rgb image [H, W, 3] uint8 -> Detections`, best first (what
    `kitchen_sim.envs.KitchenReachEnv` takes as its detector).

    Either pipeline: the paper's (mode "crop" or "shared": selective-search `proposals`, a
    `RegionClassifier`, per-class NMS) or the learned one (mode "rcnn": `dfsu.learned.rcnn`'s
    Faster R-CNN proposes and classifies; `proposals` is unused). `extra_proposals` > 0
    adds that many fast selective-search proposals per image to the learned detector's own:
    selective search knows nothing of renders, so it boxes real photos' parts that a
    proposal network trained on renders misses (README, "Real photos").
    """

    def __init__(
        self,
        model: torch.nn.Module,
        mode: str = "crop",
        proposals: ProposalParams = ProposalParams(),
        config: DetectorConfig = DetectorConfig(),
        proposal_cache: Path | None = None,
        extra_proposals: int = 0,
    ) -> None:
        if extra_proposals < 0:
            raise ValueError(f"extra_proposals must be >= 0, got {extra_proposals}")
        if extra_proposals and mode != "rcnn":
            raise ValueError(
                f"extra proposals belong to the learned detector (mode 'rcnn'), not {mode!r}"
            )
        self.model = model.eval()
        self.mode = mode
        self.proposals = proposals
        self.config = config
        self.proposal_cache = proposal_cache  # folder; default: the user cache
        self.extra_proposals = extra_proposals
        self.pipeline.prepare(self)

    @property
    def pipeline(self) -> Pipeline:
        """The package that runs this mode's model (looked up, not held: a detector pickles
        for spawned vector-env workers, a module does not)."""
        return pipeline(self.mode)

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        proposals: ProposalParams | None = None,
        proposal_cache: Path | None = None,
        extra_proposals: int = 0,
        runtime: str = "torch",
        **overrides: Any,
    ) -> Detector:
        """The detector a checkpoint describes: its model, mode, proposals and operating
        point. `proposals` replaces the proposal settings and `proposal_cache` the folder
        that caches them; `extra_proposals` is the constructor's; `runtime` "onnx" runs the
        learned detector's exported graph in ONNX Runtime (`dfsu.learned.onnx`: the graph
        beside the checkpoint, exported at first use), "auto" wherever it can
        (`resolve_runtime`; `runtime` says which ran); `overrides` replace fields of its
        `DetectorConfig` (for example `score_threshold=0.1`).

        Raises `dfsu.core.checkpoint.CheckpointError` for a missing, damaged or foreign file
        (or a runtime that does not run it), `TypeError` for an override that
        `DetectorConfig` has no field for and `ValueError` for an unknown runtime or extra
        proposals to a checkpoint of the paper's pipeline or to an exported graph.
        """
        fields = {f.name for f in dataclasses.fields(DetectorConfig)}
        unknown = sorted(set(overrides) - fields)
        if unknown:
            raise TypeError(f"DetectorConfig has no field {unknown}; fields: {sorted(fields)}")
        runtime = resolve_runtime(path, runtime, extra_proposals, overrides.get("nms_iou"))
        if runtime == "torch":
            model, meta = load_checkpoint(Path(path))
        else:
            meta = read_meta(Path(path))
            refused = _graph_refusal(path, meta, extra_proposals, overrides.get("nms_iou"))
            if refused is not None:
                raise refused
            model = importlib.import_module(EXPORTS[meta.mode]).exported(Path(path))
        config = dataclasses.replace(meta.detector, **overrides)
        return cls(
            model, meta.mode, proposals or meta.proposals, config, proposal_cache, extra_proposals
        )

    @property
    def runtime(self) -> str:
        """What runs its model: "torch", or "onnx" for an exported graph."""
        return "torch" if isinstance(self.model, torch.nn.Module) else "onnx"

    @property
    def predicts_motion(self) -> bool:
        """Whether its detections carry each box's motion (a learned detector with motion
        heads)."""
        if isinstance(self.model, torch.nn.Module):
            return getattr(getattr(self.model, "roi_heads", None), "motion_head", None) is not None
        return "motion" in getattr(self.model, "outputs", ())

    @torch.no_grad()
    def __call__(
        self,
        rgb: np.ndarray,
        proposals: np.ndarray | None = None,
        intrinsics: Intrinsics | None = None,
        depth: np.ndarray | None = None,
        up: np.ndarray | None = None,
    ) -> Detections:
        """The detections of one `[H, W, 3]` uint8 image; the paper's pipeline classifies
        `proposals` (`[N, 4]` xyxy) instead of its own where they are given. A detector
        that predicts motion places each moving part's origin with the camera's
        `intrinsics` (Baxter's head camera's at its default field of view where None); its
        origins from the image's `depth` (`[H, W]` metres along the optical axis, where the
        model learned to use it), its axes upright where told the world's `up` in the
        camera frame (`kitchen_sim.motion.BoxMotions.upright`)."""
        return self.pipeline.detect(self, rgb, proposals, intrinsics, depth, up)


def resolve_runtime(
    path: str | Path, runtime: str, extra_proposals: int = 0, nms_iou: float | None = None
) -> str:
    """The runtime that `runtime` names for the checkpoint at `path`: "auto" is "onnx"
    for a mode with an exported graph (`EXPORTS`) where the `onnx` extra is installed and
    nothing asked of it needs PyTorch (extra proposals, another NMS overlap than the
    graph's), "torch" otherwise; "torch" and "onnx" are themselves. `ValueError` for an
    unknown runtime."""
    if runtime not in RUNTIMES:
        raise ValueError(f"unknown runtime {runtime!r}; expected one of: {', '.join(RUNTIMES)}")
    if runtime != "auto":
        return runtime
    installed = all(importlib.util.find_spec(package) is not None for package in ONNX_EXTRA)
    refused = _graph_refusal(path, read_meta(Path(path)), extra_proposals, nms_iou)
    return "onnx" if installed and refused is None else "torch"


def _graph_refusal(
    path: str | Path, meta: CheckpointMeta, extra_proposals: int, nms_iou: float | None
) -> Exception | None:
    """Why the checkpoint at `path` (`meta`) cannot run as its exported graph with what is
    asked of it, or None where it can."""
    if meta.mode not in EXPORTS:
        return CheckpointError(
            f"{str(path)!r} is the paper's pipeline (mode {meta.mode}); only the learned "
            "detector (dfsu train --arch rcnn) runs as an ONNX graph"
        )
    if extra_proposals:
        return ValueError("extra proposals need the torch runtime (the graph is fixed)")
    if nms_iou not in (None, meta.detector.nms_iou):
        return ValueError("the graph's NMS overlap is the checkpoint's; use the torch runtime")
    return None


def curve_detector(
    path: str | Path,
    proposal_cache: Path | None = None,
    extra_proposals: int = 0,
    runtime: str = "torch",
) -> tuple[Detector, Any]:
    """A checkpoint's detector keeping every score down to `CURVE_SCORE` (`CURVE_DETECTIONS`
    per image), for curves and AP, and its metadata, whose operating threshold
    (`meta.detector`) is the one P/R/F1 are reported at."""
    meta = read_meta(Path(path))
    detector = Detector.from_checkpoint(
        path,
        proposal_cache=proposal_cache,
        extra_proposals=extra_proposals,
        runtime=runtime,
        score_threshold=min(CURVE_SCORE, meta.detector.score_threshold),
        max_detections=CURVE_DETECTIONS,
    )
    return detector, meta
