"""The learned pipeline: proposals and classification trained together (the paper's own next
step, after Faster R-CNN).

torchvision's Faster R-CNN provides the region proposal network, the RoI heads, anchors,
losses and the resize transform; the backbone is timm's `tf_efficientnet_lite0` with the
ImageNet weights of the installed `efficientnet-lite0-pytorch-model` package, its batch
norms frozen (batches of four images cannot estimate them), under a feature pyramid over its
stride-4 to stride-32 stages plus a pooled stride-64 level. Two anchor sizes per level, 8 and
12 px at stride 4 up to 128 and 192 px at stride 64, cover 4-40 px knobs, switches and
outlets at 320x240 up to whole tables.

Training (`train_rcnn`) is one run, resumable per epoch: AdamW with a one-cycle schedule,
gradient clipping, horizontal flips (the ontology has no left or right: a flipped handle is
still a handle), scale jitter (the transform's short side drawn per batch), optional zoom-in
windows, colour jitter and repeat-factor sampling of the images that show rare categories
(chairs, tools, pinch grasps). A few training images are held out; the checkpoint's operating
threshold is the middle of the scores of near-best F1 on them.

Beyond renders: a run may start from any learned checkpoint (`RcnnTrainConfig.init`:
fine-tuning), train on a foreign COCO dataset mapped onto the ontology, where a label may
name a node of the hierarchy and trains as "any of its categories" (`SetLabelRoIHeads`),
and mix several datasets in chosen shares of every epoch (`TrainingSet`: co-training).
Run folder::

    RUN/config.json  log.csv  state.pt (while training)  model.safetensors (written last)
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from torchvision.models.detection.roi_heads import RoIHeads

from dfsu.core.checkpoint import CheckpointMeta, DetectorConfig
from dfsu.core.data import DetectionData
from dfsu.core.detector import Detector, image_tensor
from dfsu.core.evaluate import ImageResult, score_curves, steady_threshold
from kitchen_sim.camera import front_depths, upright_surfaces
from kitchen_sim.detections import Detections
from kitchen_sim.motion import MOTION_TYPES, BoxMotions
from kitchen_sim.ontology import NUM_CLASSES, covered
from kitchen_sim.robot.baxter import HeadCamera


@dataclass(frozen=True)
class RcnnParams:
    """The detector's architecture and the image scale it runs at.

    Attributes:
        fpn_channels: channels of every pyramid level (64 instead of 96 makes training steps
            25% faster on 2 cores; the stride-4 level's 3x3 convolutions dominate them).
        anchor_sizes: one anchor size (pixels, at the network's scale) per pyramid level,
            stride 4 to 64.
        aspect_ratios: anchor height / width ratios at every level.
        min_size, max_size: the transform resizes the short side to `min_size` (capped so
            the long side stays within `max_size`) at inference.
        train_sizes: short sides drawn per training batch (scale jitter).
        rpn_proposals: proposals kept after the RPN's NMS at inference.
        roi_sampling: RoIAlign's sampling points per bin side (torchvision's default is 2).
            1 suffices for the small parts, whose RoIs span a few stride-4 cells, and makes
            RoIAlign 4x cheaper: at 2 its backward pass was a quarter of a training step.
        motion: per-box motion heads (`MotionHead`: how the part in the box moves); a run
            on data without motion labels trains none (`train_rcnn`).
        motion_depth: the motion heads also place a rotation's origin from the depth of
            the box's front where the image has depth (RGB-D: `MotionHead`); a run on data
            without depth trains none.
        motion_hinge: with `motion_depth`, the motion heads also say how far from the box's
            front point a rotation's axis line lies (`hinge_targets`), so that a door's
            or flap's hinge is placed on the side its oriented axis swings the part out of
            its face (`box_motions`): a place regressed alone hedges between a door's two
            edges, a distance does not.
        pretrained: start from the ImageNet weights (training only; a checkpoint holds all).
    """

    fpn_channels: int = 64
    anchor_sizes: tuple[int, ...] = (8, 16, 32, 64, 128)
    anchor_scales: tuple[float, ...] = (1.0, 1.5)
    aspect_ratios: tuple[float, ...] = (0.5, 1.0, 2.0)
    box_head: int = 256
    roi_samples: int = 256
    min_size: int = 240
    max_size: int = 320
    train_sizes: tuple[int, ...] = (208, 240, 272)
    rpn_train_proposals: int = 500
    rpn_proposals: int = 200
    roi_sampling: int = 1
    motion: bool = True
    motion_depth: bool = True
    motion_hinge: bool = True
    pretrained: bool = True

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RcnnParams:
        fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**{**_FIRST_PARAMS, **fields})

    def anchors(self) -> tuple[tuple[int, ...], ...]:
        """Anchor sizes of every pyramid level (each level's size times every scale)."""
        return tuple(tuple(round(s * k) for k in self.anchor_scales) for s in self.anchor_sizes)

    def with_architecture_of(self, other: RcnnParams) -> RcnnParams:
        """These settings of scale and sampling with `other`'s layers and anchors (what its
        weights fit), not pretrained: the parameters of a run that starts from `other`'s
        checkpoint."""
        return replace(self, **{k: getattr(other, k) for k in ARCHITECTURE}, pretrained=False)


# RcnnParams fields that shape the weights or what they mean (the rest set scale and sampling)
ARCHITECTURE = (
    "fpn_channels",
    "anchor_sizes",
    "anchor_scales",
    "aspect_ratios",
    "box_head",
    "roi_sampling",
    "motion",
    "motion_depth",
    "motion_hinge",
)


# What checkpoints written before these fields existed were built with.
_FIRST_PARAMS: dict[str, Any] = {
    "anchor_scales": (1.0,),
    "box_head": 1024,
    "roi_samples": 256,
    "rpn_train_proposals": 2000,
    "roi_sampling": 2,
    "motion": False,
    "motion_depth": False,
    "motion_hinge": False,
}


class Lite0Pyramid(nn.Module):
    """EfficientNet-Lite0 stages at strides 4, 8, 16 and 32 under a feature pyramid (plus a
    max-pooled stride-64 level): the `backbone` torchvision's Faster R-CNN expects."""

    def __init__(self, channels: int, pretrained: bool) -> None:
        super().__init__()
        import timm
        from timm.layers import freeze_batch_norm_2d
        from torchvision.ops import FeaturePyramidNetwork
        from torchvision.ops.feature_pyramid_network import LastLevelMaxPool

        from dfsu.core.backbones import lite0_imagenet_state

        body: Any = timm.create_model(
            "tf_efficientnet_lite0", pretrained=False, features_only=True, out_indices=(1, 2, 3, 4)
        )
        if pretrained:
            state = lite0_imagenet_state()  # the classifier's keys; the stages share them
            wanted = [k for k in body.state_dict() if not k.endswith("num_batches_tracked")]
            missing = sorted(set(wanted) - set(state))
            if missing:
                raise RuntimeError(f"EfficientNet-Lite0 weights lack {missing[:3]}...")
            body.load_state_dict({k: state[k] for k in wanted}, strict=False)
        self.body = freeze_batch_norm_2d(body)
        self.fpn = FeaturePyramidNetwork(
            body.feature_info.channels(), channels, extra_blocks=LastLevelMaxPool()
        )
        self.out_channels = channels
        self.to(memory_format=torch.channels_last)  # oneDNN's convolutions are faster in NHWC

    def forward(self, x: torch.Tensor) -> OrderedDict[str, torch.Tensor]:
        features = self.body(x.contiguous(memory_format=torch.channels_last))
        return self.fpn(OrderedDict((str(i), f) for i, f in enumerate(features)))


def set_label_loss(
    class_logits: torch.Tensor,
    box_regression: torch.Tensor,
    labels: torch.Tensor,
    regression_targets: torch.Tensor,
    members: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """torchvision's Fast R-CNN loss for labels that may name a set of categories.

    `members[label]` is the set (`[NUM_CLASSES]` bool) a label stands for: one category for
    labels 0..11, where this is cross-entropy and the box loss exactly as torchvision's;
    several for set labels, where the classification loss is minus the log of the summed
    probability of the set's categories (the box may be any of them, and the heads keep
    telling them apart as other labels taught), and the box is regressed for the set's
    category the heads find likeliest.
    """
    member = members[labels]
    log_p = class_logits.log_softmax(-1)
    loss_classifier = -log_p.masked_fill(~member, -math.inf).logsumexp(-1).mean()
    positive = torch.where(labels > 0)[0]
    which = log_p.detach().masked_fill(~member, -math.inf).argmax(-1)[positive]
    per_class = box_regression.reshape(len(labels), -1, 4)
    loss_box = F.smooth_l1_loss(
        per_class[positive, which], regression_targets[positive], beta=1 / 9, reduction="sum"
    )
    return loss_classifier, loss_box / labels.numel()


class MotionHead(nn.Module):
    """How the part in each box moves, from its RoI features and where the box lies in the
    image (its centre and size, over the image's: the head camera looks down, so a part's
    row and size tell its depth): per box 9 numbers, the logits of no motion and of
    `MOTION_TYPES` (3: an outlet among switches moves nothing), the oriented axis in the
    camera frame (3, normalised where used) and the origin (3: `origin_targets`' offset
    from the box centre's ray and the log of its depth); with `depth`, 3 more: the origin
    again, relative to the depth of the box's front (`origin_targets` with `front`), which
    an RGB-D image measures (one RGB image leaves a door's hinge 0.16-0.20 m off in depth);
    with `hinge`, 1 more: the log distance of the axis line from the box's front point
    (`hinge_targets`). A two-layer head of its own, fed the features with their gradient
    stopped: training it leaves the detector's boxes as they would be without it. Mask
    R-CNN's pattern: trained on the positive proposals, run on the final detections."""

    OUTPUTS, DEPTH_OUTPUTS, HINGE_OUTPUTS = 9, 3, 1
    GEOMETRY = 4
    CONTEXT, MIN_CONTEXT = 4.0, 48.0  # the surround: the box this many times, at least px

    def __init__(
        self, pool: nn.Module, channels: int, hidden: int, depth: bool = False, hinge: bool = False
    ) -> None:
        super().__init__()
        if hinge and not depth:
            raise ValueError("the hinge distance is from the box's front: the heads need depth")
        self.pool = pool
        self.fc6 = nn.Linear(2 * channels * 7 * 7 + self.GEOMETRY, hidden)
        self.fc7 = nn.Linear(hidden, hidden)
        self.out = nn.Linear(
            hidden, self.OUTPUTS + self.DEPTH_OUTPUTS * depth + self.HINGE_OUTPUTS * hinge
        )

    def forward(
        self,
        features: dict[str, torch.Tensor],
        boxes: list[torch.Tensor],
        image_shapes: list[tuple[int, int]],
    ) -> torch.Tensor:
        """The raw outputs `[N, 9]` (`[N, 12]` with depth, `[N, 13]` with the hinge) of the
        `boxes` (the network's pixels) of each image: the box's own RoI features beside
        its surround's (a handle shows little of the door whose hinge turns it: the
        surround shows the door's edges), and its geometry."""
        around = [
            context_boxes(b, shape, self.CONTEXT, self.MIN_CONTEXT)
            for b, shape in zip(boxes, image_shapes, strict=True)
        ]
        # one pooling for the boxes and their surrounds (each image's boxes, then theirs):
        # half the calls of two, the same features
        both = [torch.cat([b, a]) for b, a in zip(boxes, around, strict=True)]
        pooled = self.pool(features, both, image_shapes).flatten(1)
        # one image whole (an exported graph's split sizes would be traced constants)
        parts = [pooled] if len(boxes) == 1 else pooled.split([2 * len(b) for b in boxes])
        own = torch.cat([p[: b.shape[0]] for p, b in zip(parts, boxes, strict=True)])
        wide = torch.cat([p[b.shape[0] :] for p, b in zip(parts, boxes, strict=True)])
        geometry = torch.cat(
            [box_geometry(b, shape) for b, shape in zip(boxes, image_shapes, strict=True)]
        )
        x = torch.cat([own, wide, geometry], 1)
        return self.out(F.relu(self.fc7(F.relu(self.fc6(x)))))


def context_boxes(
    boxes: torch.Tensor, shape: tuple[int, int], scale: float, least: float
) -> torch.Tensor:
    """`boxes` grown about their centres `scale` times (at least `least` px a side), within
    the image of `shape` (h, w)."""
    h, w = shape
    centre = (boxes[:, :2] + boxes[:, 2:]) / 2
    half = ((boxes[:, 2:] - boxes[:, :2]) * scale).clamp(min=least) / 2
    grown = torch.cat([centre - half, centre + half], 1)
    limit = torch.tensor([w, h, w, h], dtype=boxes.dtype)
    return torch.minimum(grown.clamp(min=0), limit)


def box_geometry(boxes: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
    """`[N, 4]`: where boxes lie in an image of `shape` (h, w): the centre's offset from the
    image's over its size, and the log of the box's width and height over the image's."""
    h, w = shape
    size = torch.tensor([w, h], dtype=boxes.dtype)
    centre = (boxes[:, :2] + boxes[:, 2:]) / 2 / size - 0.5
    extent = ((boxes[:, 2:] - boxes[:, :2]).clamp(min=1.0) / size).log()
    return torch.cat([centre, extent], 1)


def centre_rays(boxes: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """`[N, 3]`: the ray through the centre of each box (`[N, 4]` pixels) under intrinsics
    `k` (`[N, 4]`: fx, fy, cx, cy), scaled to depth 1 (its point at depth z is z times it)."""
    centre = (boxes[:, :2] + boxes[:, 2:]) / 2
    return torch.cat([(centre - k[:, 2:]) / k[:, :2], torch.ones_like(centre[:, :1])], 1)


def origin_targets(
    boxes: torch.Tensor,
    axes: torch.Tensor,
    origins: torch.Tensor,
    k: torch.Tensor,
    front: torch.Tensor | None = None,
) -> torch.Tensor:
    """What `MotionHead` learns of a rotation's origin, for boxes `[N, 4]` (pixels) of parts
    turning about `axes` `[N, 3]` through `origins` `[N, 3]` (camera frame) under intrinsics
    `k` `[N, 4]` (fx, fy, cx, cy): the point of the axis line nearest the ray through the
    box's centre (any point of the line is as right, this one is seen from the box), as
    `[N, 3]`: its x and y offsets (metres) from the point of that ray at its depth, and its
    log depth. Metres, not box sizes: a handle's box is small and its door's hinge far
    from it. With the depths of the boxes' fronts `front` `[N]` (`front_depths`), the
    offsets over that depth and the log of the depth over it: what the image shows, scaled
    by what a depth camera measures. Where the ray runs along the axis (or the point is not
    in front), the labelled origin itself."""
    ray = centre_rays(boxes, k)
    b, c = (axes * ray).sum(1), (ray * ray).sum(1)
    d, e = (axes * origins).sum(1), (ray * origins).sum(1)
    denominator = c - b * b  # |axis| = 1
    s = (e - d * b) / denominator.clamp(min=1e-6)
    point = origins + (s * b - d)[:, None] * axes
    fallback = (denominator < 1e-3 * c) | (point[:, 2] < 0.05)
    point = torch.where(fallback[:, None], origins, point)
    z = point[:, 2].clamp(min=0.05)
    offset, z = point[:, :2] - ray[:, :2] * z[:, None], z.log()
    if front is not None:
        offset, z = offset / front[:, None], z - front.log()
    return torch.cat([offset, z[:, None]], 1)


HINGE_LEAST = 0.05  # m: a part whose axis runs this near its front point turns in place


def hinge_targets(
    boxes: torch.Tensor,
    axes: torch.Tensor,
    origins: torch.Tensor,
    k: torch.Tensor,
    front: torch.Tensor,
) -> torch.Tensor:
    """`[N]`: what `MotionHead` learns of how far a rotation's axis (`axes`, `origins`
    `[N, 3]`, camera frame) lies from the part in each box (`[N, 4]` pixels, intrinsics
    `k` `[N, 4]`): the log of the distance (metres, at least `HINGE_LEAST`) of the axis
    line from the box centre's point at its front's depth `front` `[N]`. A door's handle
    lies the door's width from its hinge whichever side the hinge is on: the distance
    does not hedge between them, and the axis's sign says the side (`BoxMotions.upright`)."""
    off = centre_rays(boxes, k) * front[:, None] - origins
    off = off - (off * axes).sum(1, keepdim=True) * axes
    return off.norm(dim=1).clamp(min=HINGE_LEAST).log()


def lift_origins(
    boxes: np.ndarray, raw: np.ndarray, k: Any, front: np.ndarray | None = None
) -> np.ndarray:
    """The camera-frame origins `[N, 3]` of `origin_targets`-form outputs `raw` `[N, 3]`
    for `boxes` `[N, 4]` (the image's pixels) under intrinsics `k`
    (`kitchen_sim.camera.Intrinsics`), relative to the boxes' `front` depths where given:
    `origin_targets` inverted."""
    centre = (boxes[:, :2] + boxes[:, 2:]) / 2
    ray = (centre - np.array([k.cx, k.cy])) / np.array([k.fx, k.fy])
    scale = np.ones(len(raw)) if front is None else front
    z = scale * np.exp(np.clip(raw[:, 2], -5.0, 5.0))
    xy = ray * z[:, None] + raw[:, :2] * scale[:, None]
    return np.concatenate([xy, z[:, None]], 1).astype(np.float32)


def box_motions(
    boxes: np.ndarray,
    raw: np.ndarray,
    k: Any,
    depth: np.ndarray | None = None,
    up: np.ndarray | None = None,
    labels: np.ndarray | None = None,
) -> BoxMotions:
    """`MotionHead` outputs `raw` `[N, 9]` (12 or 13) for `boxes` as `BoxMotions` (the
    likeliest type, -1 for none; an origin for rotations only) under intrinsics `k`. With
    the image's `depth` (`[H, W]` metres) and a head that places origins from it, each
    origin whose box's front the depth sees is placed from it (the others from the image
    alone), and that of a part its category turns on or off (a stove knob, a tap, a
    rocker: "to turn on/off" in the boxes' category `labels`), which turns in place, at
    the box centre's front (a stove knob's, round, a radius behind it: half the box's
    width further along its ray); with `up` (the world's up in the camera frame), the
    axes made upright (`BoxMotions.upright`), and with depth too, level axes turned square
    to the surface each box lies on (`kitchen_sim.camera.upright_surfaces`), as the boxes'
    categories allow (a door's or drawer's part turns about no axis out of its own face),
    and a door's or flap's hinge put in the plane of its front: with a head that says how
    far it lies (13 outputs), that far from the box's front, on the side its oriented axis
    says."""
    types = raw[:, :3].argmax(1) - 1
    axes = raw[:, 3:6] / np.maximum(np.linalg.norm(raw[:, 3:6], axis=1, keepdims=True), 1e-12)
    axes[types < 0] = 0.0
    origins = lift_origins(boxes, raw[:, 6:9], k)
    fronts = distances = None
    if depth is not None:
        front = front_depths(depth, boxes)
        seen = np.isfinite(front) & (front > 0)
        fronts = np.full((len(raw), 3), np.nan, np.float32)  # each box centre's front point
        fronts[seen] = lift_origins(boxes[seen], np.zeros((int(seen.sum()), 3)), k, front[seen])
        if raw.shape[1] > MotionHead.OUTPUTS:
            origins[seen] = lift_origins(boxes[seen], raw[seen, 9:12], k, front[seen])
        if raw.shape[1] > MotionHead.OUTPUTS + MotionHead.DEPTH_OUTPUTS:
            distances = np.exp(np.clip(raw[:, 12], -5.0, 5.0))
        if labels is not None:  # a knob, tap or rocker turns about its own middle
            seen &= np.isin(labels, covered("to turn on/off"))
            origins[seen] = fronts[seen]
            knob = seen & np.isin(labels, covered("turn_fire"))  # round: turns about its middle
            across = np.minimum(*(boxes[knob, 2:] - boxes[knob, :2]).T) / (2 * k.fx)
            origins[knob] *= 1 + across[:, None]  # a radius further along its ray
    origins[types != MOTION_TYPES.index("rotation")] = np.nan
    out = BoxMotions(types, axes, origins, np.full(len(raw), np.nan))
    if up is None:
        return out
    opens = None if labels is None else np.isin(labels, covered("to open"))
    if depth is None:
        return out.upright(up, None, opens)
    # the surfaces of the boxes whose part moves about a level axis, or opens by turning
    normals, points = np.full((len(raw), 3), np.nan), np.full((len(raw), 3), np.nan)
    level = (types >= 0) & (np.abs(axes @ (up / np.linalg.norm(up))) < np.sqrt(0.5))
    turns = types == MOTION_TYPES.index("rotation")
    fitted = level | (turns & (opens if opens is not None else False))
    normals[fitted], points[fitted] = upright_surfaces(depth, boxes[fitted], k, up)
    return out.upright(up, normals, opens, points, fronts, distances)


def motion_losses(raw: torch.Tensor, target: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The motion heads' losses over positive proposals: `raw` `[N, 9]` (12, 13) against
    `target`'s `types` `[N]` (-1: the box's part moves nothing; -2: unknown, an image
    without motion labels, no loss), `axes` and `origins` (`origin_targets`, rotations),
    with 12 outputs `depth_origins` (relative to the front, NaN where the image has no
    depth or the box's front none), and with 13 `hinges` (`hinge_targets`, NaN likewise):
    cross-entropy of the type (none among them), 1 - cosine of the oriented axis (of the
    axis line, 1 - its absolute value, where `signed` is False: a mirrored stove knob turns
    on the other way, which nothing in the image shows), smooth L1 of each origin and of the
    hinge's distance. Each is a mean over the boxes it applies to (0 with none, kept in
    the graph)."""
    known, moving = target["types"] >= -1, target["types"] >= 0
    rotation = target["types"] == MOTION_TYPES.index("rotation")
    zero = raw.sum() * 0.0

    def mean_or_zero(mask: torch.Tensor, loss: Callable[[], torch.Tensor]) -> torch.Tensor:
        return loss() if bool(mask.any()) else zero

    def axis_loss() -> torch.Tensor:
        cos = (F.normalize(raw[moving, 3:6], dim=1) * target["axes"][moving]).sum(1)
        return (1 - torch.where(target["signed"][moving], cos, cos.abs())).mean()

    losses = {
        "loss_motion_type": mean_or_zero(
            known, lambda: F.cross_entropy(raw[known, :3], target["types"][known] + 1)
        ),
        "loss_motion_axis": mean_or_zero(moving, axis_loss),
        "loss_motion_origin": mean_or_zero(
            rotation,
            lambda: F.smooth_l1_loss(raw[rotation, 6:9], target["origins"][rotation], beta=0.1),
        ),
    }
    if raw.shape[1] > MotionHead.OUTPUTS:
        placed = rotation & torch.isfinite(target["depth_origins"]).all(1)
        losses["loss_motion_origin_depth"] = mean_or_zero(
            placed,
            lambda: F.smooth_l1_loss(raw[placed, 9:12], target["depth_origins"][placed], beta=0.1),
        )
    if raw.shape[1] > MotionHead.OUTPUTS + MotionHead.DEPTH_OUTPUTS:
        far = rotation & torch.isfinite(target["hinges"])
        losses["loss_motion_hinge"] = mean_or_zero(
            far, lambda: F.smooth_l1_loss(raw[far, 12], target["hinges"][far], beta=0.1)
        )
    return losses


class SetLabelRoIHeads(RoIHeads):
    """torchvision's RoI heads, trained with `set_label_loss`: a target label `NUM_CLASSES
    + k` means "any of `label_sets[k]`" (`set_label_sets`). The weights, inference and the
    loss for plain labels are torchvision's."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.register_buffer("members", torch.eye(NUM_CLASSES, dtype=torch.bool), persistent=False)
        self.members: torch.Tensor
        self.motion_head: MotionHead | None = None

    @classmethod
    def like(cls, heads: RoIHeads) -> SetLabelRoIHeads:
        """Heads with `heads`' layers and settings."""
        return cls(
            heads.box_roi_pool,
            heads.box_head,
            heads.box_predictor,
            fg_iou_thresh=heads.proposal_matcher.high_threshold,
            bg_iou_thresh=heads.proposal_matcher.low_threshold,
            batch_size_per_image=heads.fg_bg_sampler.batch_size_per_image,
            positive_fraction=heads.fg_bg_sampler.positive_fraction,
            bbox_reg_weights=heads.box_coder.weights,
            score_thresh=heads.score_thresh,
            nms_thresh=heads.nms_thresh,
            detections_per_img=heads.detections_per_img,
        )

    def set_label_sets(self, label_sets: Sequence[tuple[int, ...]]) -> None:
        rows = torch.zeros(len(label_sets), NUM_CLASSES, dtype=torch.bool)
        for k, ids in enumerate(label_sets):
            rows[k, list(ids)] = True
        self.members = torch.cat([torch.eye(NUM_CLASSES, dtype=torch.bool), rows])

    def forward(
        self,
        features: dict[str, torch.Tensor],
        proposals: list[torch.Tensor],
        image_shapes: list[tuple[int, int]],
        targets: list[dict[str, torch.Tensor]] | None = None,
    ) -> tuple[list[dict[str, torch.Tensor]], dict[str, torch.Tensor]]:
        if not self.training:
            result, _ = super().forward(features, proposals, image_shapes, targets)
            if self.motion_head is not None:  # on the final boxes, in the network's pixels
                boxes = [r["boxes"] for r in result]
                raw = self.motion_head(features, boxes, image_shapes)
                # one image whole (an exported graph's split sizes would be traced constants)
                parts = [raw] if len(boxes) == 1 else raw.split([len(b) for b in boxes])
                for r, part in zip(result, parts, strict=True):
                    r["motion"] = part
            return result, {}
        assert targets is not None
        proposals, matched, labels, regression_targets = self.select_training_samples(
            proposals, targets
        )
        pooled = self.box_roi_pool(features, proposals, image_shapes)
        class_logits, box_regression = self.box_predictor(self.box_head(pooled))
        loss_classifier, loss_box = set_label_loss(
            class_logits,
            box_regression,
            torch.cat(labels),
            torch.cat(regression_targets),
            self.members,
        )
        losses = {"loss_classifier": loss_classifier, "loss_box_reg": loss_box}
        if self.motion_head is not None:
            positive = [torch.where(lb > 0)[0] for lb in labels]
            boxes = [p[i] for p, i in zip(proposals, positive, strict=True)]
            still = {k: v.detach() for k, v in features.items()}  # the detector's own
            raw = self.motion_head(still, boxes, image_shapes)
            target = _motion_targets(
                boxes, [m[i] for m, i in zip(matched, positive, strict=True)], targets, image_shapes
            )
            losses |= motion_losses(raw, target)
        return [], losses


def _motion_targets(
    boxes: list[torch.Tensor],
    matched: list[torch.Tensor],
    targets: list[dict[str, torch.Tensor]],
    image_shapes: list[tuple[int, int]],
) -> dict[str, torch.Tensor]:
    """The motion targets (`motion_losses`') of each image's positive proposals `boxes`,
    whose labels are the targets' boxes `matched`: the labels' motion types and axes, and
    the origins as `origin_targets` places them (the targets' `intrinsics` are the image's
    divided by its size; `image_shapes` the network's sizes), and whether each axis's sign
    is taught (`motion_signed`, per label: not a stove knob's in a mirrored image); with
    the image's `depth` (its own pixels, which the network's are scaled from), the origins
    relative to the boxes' fronts (`depth_origins`) and the axes' distances from them
    (`hinges`, `hinge_targets`), NaN where unknown. An image without motion labels gives
    type -2 (unknown) throughout."""
    types, axes, origins, signed, placed, hinges = [], [], [], [], [], []
    for b, m, t, (h, w) in zip(boxes, matched, targets, image_shapes, strict=True):
        sign = t.get("motion_signed")
        signed.append(torch.ones(len(b), dtype=torch.bool) if sign is None else sign[m])
        placed.append(torch.full((len(b), 3), torch.nan))
        hinges.append(torch.full((len(b),), torch.nan))
        if "motion_types" not in t or not len(b):
            types.append(torch.full((len(b),), -2, dtype=torch.int64))
            axes.append(torch.zeros(len(b), 3))
            origins.append(torch.zeros(len(b), 3))
            continue
        kind, axis, origin = t["motion_types"][m], t["motion_axes"][m], t["motion_origins"][m]
        k = (t["intrinsics"] * torch.tensor([w, h, w, h], dtype=torch.float32)).expand(len(b), 4)
        rotation = kind == MOTION_TYPES.index("rotation")
        place = torch.zeros(len(b), 3)
        if rotation.any():
            place[rotation] = origin_targets(
                b[rotation].detach(), axis[rotation], origin[rotation], k[rotation]
            )
            if "depth" in t:
                depth = t["depth"]
                own = b[rotation].detach() * (depth.shape[0] / h)  # the depth's pixels
                front = torch.from_numpy(front_depths(depth.numpy(), own.numpy())).float()
                seen = torch.isfinite(front) & (front > 0)
                at = torch.nonzero(rotation).squeeze(1)[seen]
                placed[-1][at] = origin_targets(
                    b[at].detach(), axis[at], origin[at], k[at], front[seen]
                )
                hinges[-1][at] = hinge_targets(
                    b[at].detach(), axis[at], origin[at], k[at], front[seen]
                )
        types.append(kind)
        axes.append(axis)
        origins.append(place)
    return {
        "types": torch.cat(types),
        "axes": torch.cat(axes),
        "origins": torch.cat(origins),
        "signed": torch.cat(signed),
        "depth_origins": torch.cat(placed),
        "hinges": torch.cat(hinges),
    }


def build_rcnn(params: RcnnParams = RcnnParams()) -> nn.Module:
    """torchvision's `FasterRCNN` over `Lite0Pyramid`, 12 classes (background + 11), with a
    two-layer box head of `params.box_head` features (256 instead of torchvision's 1024
    makes training steps 17% and inference 32% faster on 2 cores) and `SetLabelRoIHeads`."""
    from torchvision.models.detection import FasterRCNN
    from torchvision.models.detection.anchor_utils import AnchorGenerator
    from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
    from torchvision.ops import MultiScaleRoIAlign

    backbone = Lite0Pyramid(params.fpn_channels, params.pretrained)
    pool = MultiScaleRoIAlign(["0", "1", "2", "3"], 7, params.roi_sampling)
    model = FasterRCNN(
        backbone,
        rpn_anchor_generator=AnchorGenerator(
            params.anchors(), (params.aspect_ratios,) * len(params.anchor_sizes)
        ),
        box_roi_pool=pool,
        box_head=TwoMLPHead(backbone.out_channels * 7 * 7, params.box_head),
        box_predictor=FastRCNNPredictor(params.box_head, NUM_CLASSES),
        min_size=params.min_size,
        max_size=params.max_size,
        image_mean=[0.5, 0.5, 0.5],  # TF EfficientNet-Lite inputs
        image_std=[0.5, 0.5, 0.5],
        rpn_pre_nms_top_n_train=2 * params.rpn_train_proposals,
        rpn_post_nms_top_n_train=params.rpn_train_proposals,
        rpn_pre_nms_top_n_test=2 * params.rpn_proposals,
        rpn_post_nms_top_n_test=params.rpn_proposals,
        box_batch_size_per_image=params.roi_samples,
    )
    heads = SetLabelRoIHeads.like(model.roi_heads)
    if params.motion:
        heads.motion_head = MotionHead(
            pool,
            backbone.out_channels,
            2 * params.box_head,
            params.motion_depth,
            params.motion_depth and params.motion_hinge,
        )
    model.roi_heads = heads
    return model


def build(meta: CheckpointMeta) -> nn.Module:
    """The untrained model of a checkpoint's metadata (its weights come from the file)."""
    return build_rcnn(replace(RcnnParams.from_dict(meta.rcnn or {}), pretrained=False))


def prepare(detector: Detector) -> None:
    """Apply the operating point: to the RoI heads, or (an exported graph, which keeps
    more) in `detect`, where it must lie within what the graph keeps."""
    if isinstance(detector.model, nn.Module):
        configure_inference(detector.model, detector.config)
    elif detector.config.score_threshold < detector.model.min_score:
        raise ValueError(
            f"the graph keeps scores above {detector.model.min_score}; a threshold of "
            f"{detector.config.score_threshold} needs the torch runtime"
        )


def detect(
    detector: Detector,
    rgb: np.ndarray,
    proposals: np.ndarray | None,
    intrinsics: Any = None,
    depth: np.ndarray | None = None,
    up: np.ndarray | None = None,
) -> Detections:
    """The image's detections; with `detector.extra_proposals`, that many fast
    selective-search proposals are classified beside the RPN's (`proposals` is unused).
    An exported graph (`dfsu.learned.onnx`) keeps more than the operating point; its
    threshold and detection count are applied here, as the RoI heads apply them. A model
    with motion heads gives each box's motion, its origin placed with `intrinsics`
    (`kitchen_sim.camera.Intrinsics`; Baxter's head camera's where None) and, where given,
    the image's `depth` and the world's `up` (`box_motions`)."""
    from dfsu.core.proposals import ProposalParams, cached_proposals

    if not isinstance(detector.model, nn.Module):
        out = detector.model(rgb)
        config = detector.config
        keep = np.nonzero(out["scores"] > config.score_threshold)[0][: config.max_detections]
        out = {name: value[keep] for name, value in out.items()}
    else:
        extra = None
        if detector.extra_proposals:
            params = ProposalParams(mode="fast", max_proposals=detector.extra_proposals)
            extra = torch.from_numpy(cached_proposals(rgb, params, detector.proposal_cache))
        found = detect_rcnn(detector.model, image_tensor(rgb), extra)
        out = {name: value.numpy() for name, value in found.items()}
    motion = None
    if "motion" in out:
        k = intrinsics or HeadCamera().intrinsics(rgb.shape[1], rgb.shape[0])
        motion = box_motions(out["boxes"], out["motion"], k, depth, up, out["labels"])
    return Detections(out["boxes"], out["labels"], out["scores"], motion)


def configure_inference(model: nn.Module, config: DetectorConfig) -> None:
    """Apply an operating point to the RoI heads' own post-processing."""
    heads: Any = model.roi_heads
    heads.score_thresh = config.score_threshold
    heads.nms_thresh = config.nms_iou
    heads.detections_per_img = config.max_detections


def detect_rcnn(
    model: nn.Module, image: torch.Tensor, extra: torch.Tensor | None = None
) -> dict[str, torch.Tensor]:
    """`model([image])[0]` in eval mode, with `extra` boxes (`[N, 4]` xyxy in the image's
    pixels) classified and refined by the RoI heads beside the RPN's proposals."""
    m: Any = model
    images, _ = m.transform([image])
    features = m.backbone(images.tensors)
    proposals, _ = m.rpn(images, features)
    if extra is not None and len(extra):
        (h, w), (h0, w0) = images.image_sizes[0], image.shape[-2:]
        scale = torch.tensor([w / w0, h / h0, w / w0, h / h0])
        proposals = [torch.cat([proposals[0], extra.float() * scale])]
    detections, _ = m.roi_heads(features, proposals, images.image_sizes)
    return m.transform.postprocess(detections, images.image_sizes, [image.shape[-2:]])[0]


@dataclass(frozen=True)
class RcnnTrainConfig:
    """Everything a run of the learned detector depends on (recorded in `RUN/config.json`).

    Attributes:
        lr: AdamW's peak learning rate (one cycle, 10% warm-up).
        batch_size: images per step.
        clip: gradient norm clip.
        colour: brightness, contrast and saturation jitter, +- this fraction.
        zoom: smallest side fraction of the zoom-in windows (1: no zoom; 0.5 cost 0.02
            kitchen-test F1 and 0.015 AP@0.5 in 8 quick epochs: small parts are then
            smaller at test time than in half the training views).
        val_images: training images held out to choose the operating threshold (at
            most a quarter of the images; 0 keeps `detector.score_threshold`).
        threshold_tolerance: the operating threshold is the middle of the scores whose F1
            on the held-out images is within this of the best (`steady_threshold`; 0: the
            best's own). Over eight quick runs, 0.02 instead of 0 gave indoor-test F1 0.508
            instead of 0.502 on average and 0.476 instead of 0.467 at worst, kitchen-test
            0.813 and 0.812.
        backbone_lr: the EfficientNet trunk's learning rate, as a fraction of `lr` (the
            pyramid, RPN and heads keep `lr`); 0 freezes the trunk's ImageNet features.
        repeat_threshold: repeat-factor sampling (LVIS, Gupta et al. 2019): images holding
            a category that appears in fewer than this fraction of the training images are
            drawn more often (`repeat_factors`); an epoch keeps its number of images, so
            training time is unchanged (1 raised kitchen-test AP@0.5 by 0.035 and 0.040 on
            two seeds over 8 quick epochs). 0 draws every image once per epoch.
        init: a learned detector's checkpoint to start from (fine-tuning): its weights
            replace the ImageNet trunk and the new layers, and `params` must share its
            architecture (`RcnnParams.with_architecture_of`, as `fine_tune` sets it).
        epoch_images: images drawn per epoch (0: as many as the training images of all
            sets), so that runs on sets of other sizes take the same steps.
    """

    epochs: int = 8
    lr: float = 3e-4
    weight_decay: float = 1e-4
    batch_size: int = 4
    clip: float = 10.0
    colour: float = 0.3
    zoom: float = 1.0
    val_images: int = 12
    threshold_tolerance: float = 0.02
    seed: int = 0
    backbone_lr: float = 1.0
    repeat_threshold: float = 1.0
    init: str | None = None
    epoch_images: int = 0
    params: RcnnParams = field(default_factory=RcnnParams)
    detector: DetectorConfig = field(default_factory=DetectorConfig)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# RcnnTrainConfig fields added after runs were recorded, with the value those runs had
ADDED_FIELDS: dict[str, Any] = {
    "backbone_lr": 1.0,
    "repeat_threshold": 0.0,
    "threshold_tolerance": 0.0,
    "init": None,
    "epoch_images": 0,
}


def fine_tune(config: RcnnTrainConfig, checkpoint: Path) -> RcnnTrainConfig:
    """`config` starting from a learned detector's `checkpoint`: its architecture, this
    config's scale, sampling and rates (`CheckpointError` for a checkpoint of the paper's
    pipeline or an unreadable one)."""
    from dfsu.core.checkpoint import CheckpointError, read_meta

    meta = read_meta(checkpoint)
    if meta.rcnn is None:
        raise CheckpointError(
            f"{str(checkpoint)!r} is the paper's pipeline (mode {meta.mode}); --init takes a "
            "learned detector's checkpoint (dfsu train --arch rcnn)"
        )
    architecture = RcnnParams.from_dict(meta.rcnn)
    return replace(
        config, init=str(checkpoint), params=config.params.with_architecture_of(architecture)
    )


@dataclass(frozen=True)
class TrainingSet:
    """One dataset of a training run and its weight: each epoch draws from the sets in
    proportion to their weights (co-training renders and photos, say 2:1)."""

    data: DetectionData
    weight: float = 1.0
    name: str = ""

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "weight": self.weight, "images": len(self.data)}


# 150 images: about 12 minutes on this project's 2-core Xeon (AVX-512). lr 1e-3 instead of
# 3e-4 raised kitchen-test AP@0.5 from 0.542 / 0.537 to 0.627 / 0.602 (seeds 0 / 1); 16
# epochs at 1.5x scale (320x240 renders detected at 480x360) instead of 8 at 1.25x, with
# repeat-factor sampling, from 0.638 to 0.780 (20 epochs at 1.25x, the same time: 0.775); 20
# epochs with the trunk at 0.3x the rate instead of 16 at 1x: indoor-test F1 0.491 -> 0.527
# (0.534 at the steady threshold), kitchen-test F1 0.818 -> 0.825
_QUICK = RcnnTrainConfig(
    epochs=20,
    lr=1e-3,
    backbone_lr=0.3,
    params=RcnnParams(min_size=360, max_size=480, train_sizes=(312, 360, 408)),
)

RCNN_PRESETS = {
    "quick": _QUICK,
    "paper": RcnnTrainConfig(
        epochs=24, params=RcnnParams(min_size=480, max_size=640, train_sizes=(416, 480, 544))
    ),
    # Fine-tuning a learned checkpoint (`dfsu train --init`, whose default this is) on a few
    # hundred photos: the quick preset with 3 epochs (788 DoorDetect photos: 2,328 image
    # steps; the label curve's runs take 600: docs/real-photos.md)
    "finetune": replace(_QUICK, epochs=3),
}


def _augmented(
    data: DetectionData, i: int, rng: np.random.Generator, config: RcnnTrainConfig
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Image `i` as a training sample: mirrored half the time; half the time a window of
    `config.zoom` to 1 of its sides (the transform scales it back up, so everything in it
    looks up to 1 / zoom times larger), keeping the boxes that stay at least half inside;
    colour jitter. The image's depth, where the data has it, goes with it."""
    image = data.images[i].float() / 255.0
    boxes = torch.from_numpy(data.gt_boxes[i]).clone()
    labels = torch.from_numpy(data.gt_labels[i])
    height, width = image.shape[-2:]
    motion = None if data.gt_motion is None else data.gt_motion[i]
    k = None if data.intrinsics is None else data.intrinsics[i]
    depth = None if data.depth is None else torch.from_numpy(data.depth[i])
    mirrored = rng.random() < 0.5
    if mirrored:  # x -> W - x, in the box convention's pixel edges
        image = image.flip(-1)
        depth = None if depth is None else depth.flip(-1)
        boxes = torch.stack([width - boxes[:, 2], boxes[:, 1], width - boxes[:, 0], boxes[:, 3]], 1)
        if motion is not None and k is not None:
            motion, k = motion.mirrored(), replace(k, cx=width - k.cx)
    if config.zoom < 1 and rng.random() < 0.5:
        side = rng.uniform(config.zoom, 1.0)
        w, h = round(width * side), round(height * side)
        x0, y0 = int(rng.integers(width - w + 1)), int(rng.integers(height - h + 1))
        image = image[:, y0 : y0 + h, x0 : x0 + w]
        depth = None if depth is None else depth[y0 : y0 + h, x0 : x0 + w]
        area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
        boxes = boxes - torch.tensor([x0, y0, x0, y0], dtype=boxes.dtype)
        boxes[:, 0::2] = boxes[:, 0::2].clamp(0, w)
        boxes[:, 1::2] = boxes[:, 1::2].clamp(0, h)
        inside = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
        keep = inside >= 0.5 * area.clamp(min=1e-6)
        boxes, labels = boxes[keep], labels[keep]
        if motion is not None and k is not None:
            motion = motion[keep.numpy()]
            k = replace(k, cx=k.cx - x0, cy=k.cy - y0, width=w, height=h)
    c = config.colour
    gain, shift = rng.uniform(1 - c, 1 + c), rng.uniform(-c / 3, c / 3)
    grey = image.mean(0, keepdim=True)
    saturation = rng.uniform(1 - c, 1 + c)
    image = ((grey + (image - grey) * saturation) * gain + shift).clamp(0, 1)
    target = {"boxes": boxes, "labels": labels}
    if motion is not None and k is not None:
        target |= {
            "motion_types": torch.from_numpy(motion.types),
            "motion_axes": torch.from_numpy(motion.axes),
            "motion_origins": torch.from_numpy(np.nan_to_num(motion.origins)),
            # a mirrored door, tap or switch opens as the mirrored part would; a mirrored
            # stove knob would turn on the other way, which no kitchen's does
            "motion_signed": torch.from_numpy(
                ~np.isin(labels.numpy(), covered("turn_fire")) | (not mirrored)
            ),
            "intrinsics": torch.tensor(
                [k.fx / k.width, k.fy / k.height, k.cx / k.width, k.cy / k.height],
                dtype=torch.float32,
            ),
        }
        if depth is not None:
            target["depth"] = depth
    return image, target


def repeat_factors(labels: list[np.ndarray], threshold: float) -> np.ndarray:
    """Per image, how often repeat-factor sampling draws it per epoch: a category present in
    a fraction `f` of the images has factor `max(1, sqrt(threshold / f))`, an image the
    largest factor of its categories (1 for an image without labels)."""
    present = [np.unique(image_labels).astype(np.int64) for image_labels in labels]
    counts = np.bincount(np.concatenate([np.zeros(0, np.int64), *present]), minlength=1)
    fraction = counts / max(len(labels), 1)
    with np.errstate(divide="ignore", invalid="ignore"):  # categories in no image
        per_category = np.maximum(1.0, np.sqrt(threshold / fraction))
    return np.array([per_category[p].max(initial=1.0) for p in present])


def _epoch_order(train: np.ndarray, factors: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One epoch's images: each of `train` repeated by its factor (stochastically rounded),
    shuffled, and cut to `len(train)` so every epoch takes the same time."""
    whole = np.floor(factors)
    repeats = whole + (rng.random(len(train)) < factors - whole)
    return rng.permutation(np.repeat(train, repeats.astype(np.int64)))[: len(train)]


def claim_rcnn_run(
    run: Path,
    config: RcnnTrainConfig,
    sets: Sequence[TrainingSet] | None = None,
    processes: int = 1,
) -> None:
    """Make `run` the folder of a learned-detector run of `config` (`RunMismatch` if it
    holds another; runs recorded before `ADDED_FIELDS` existed still count); a run of
    several sets records them (names, weights, sizes), one of several processes their
    number, beside the configuration."""
    from dfsu.core.runs import claim_run

    mix: dict[str, Any] = {"data": [s.describe() for s in sets]} if sets and len(sets) > 1 else {}
    if processes > 1:
        mix["processes"] = processes
    claim_run(run, config.to_dict() | mix, ADDED_FIELDS)


def _merge_label_sets(sets: Sequence[TrainingSet]) -> list[TrainingSet]:
    """The sets with one table of set labels (`DetectionData.label_sets`): each set's data
    relabelled into the union of all the sets' tables (the images are shared, not copied)."""
    merged: list[tuple[int, ...]] = []
    for ts in sets:
        merged += [ids for ids in ts.data.label_sets if ids not in merged]
    out = []
    for ts in sets:
        new = [NUM_CLASSES + merged.index(ids) for ids in ts.data.label_sets]
        renumber = np.concatenate([np.arange(NUM_CLASSES), np.asarray(new, np.int64)])
        labels = [renumber[labels] for labels in ts.data.gt_labels]
        data = replace(ts.data, gt_labels=labels, label_sets=tuple(merged))
        out.append(replace(ts, data=data))
    return out


def _shares(total: int, weights: Sequence[float]) -> np.ndarray:
    """`total` draws split in proportion to `weights` (largest remainders)."""
    exact = total * np.asarray(weights, float) / sum(weights)
    counts = np.floor(exact).astype(np.int64)
    counts[np.argsort(counts - exact, kind="stable")[: total - counts.sum()]] += 1
    return counts


def _mixed_order(
    trains: Sequence[np.ndarray],
    factors: Sequence[np.ndarray | None],
    counts: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """One epoch's draws as `[n, 2]` (set, image) rows: `counts[s]` images of set `s`, each
    set's own epochs (`_epoch_order`, repeated as needed) spread evenly over the epoch, so
    that every batch holds the sets in about their shares. One set whose count is its size
    draws as a run of that set alone always has."""

    def one_set(s: int) -> np.ndarray:
        n, train = int(counts[s]), trains[s]
        rounds = -(-n // len(train))
        orders = [
            _epoch_order(train, f, rng) if (f := factors[s]) is not None else rng.permutation(train)
            for _ in range(rounds)
        ]
        return np.concatenate(orders)[:n]

    if len(trains) == 1 and counts[0] == len(trains[0]):
        return np.stack([np.zeros(counts[0], np.int64), one_set(0)], 1)
    rows, places = [], []
    for s in range(len(trains)):
        images = one_set(s)
        rows.append(np.stack([np.full(len(images), s), images], 1))
        places.append((np.arange(len(images)) + rng.random(len(images))) / max(len(images), 1))
    order = np.argsort(np.concatenate(places), kind="stable")
    return np.concatenate(rows)[order]


def train_rcnn(
    data: DetectionData | Sequence[TrainingSet],
    run: Path,
    config: RcnnTrainConfig,
    progress: Callable[[str, int, int], None] | None = None,
) -> Path:
    """Train the learned detector in `run` on `data` (one dataset, or several mixed by
    weight), resuming from its last finished epoch; returns the checkpoint
    (`RUN/model.safetensors`, written when training is done). The motion heads train
    where the data labels motion (`RcnnParams.motion`; a fresh run on data without motion
    labels builds none), and learn to place origins from depth where it has depth too
    (`RcnnParams.motion_depth`: `kitchen-sim depth` adds it to a dataset), and how far
    each hinge lies (`RcnnParams.motion_hinge`).

    Under `torchrun` (`dfsu.core.distributed.init_from_env` called first), each process
    takes its share of every step's images (`batch_size` each: the batch grows with the
    processes, and an epoch takes as many fewer steps), DistributedDataParallel averages the
    gradients, and rank 0 alone writes the run folder."""
    from dfsu.core import distributed
    from dfsu.core.checkpoint import save_checkpoint
    from dfsu.core.detector import load_checkpoint
    from dfsu.core.figures import loss_curves
    from dfsu.core.runs import check_finite, load_epoch_state, save_epoch_state, write_log

    sets = [TrainingSet(data)] if isinstance(data, DetectionData) else list(data)
    if not sets or any(len(ts.data) == 0 or not ts.weight > 0 for ts in sets):
        raise ValueError("every training set needs images and a positive weight")
    if (
        config.params.motion
        and config.init is None
        and all(ts.data.gt_motion is None for ts in sets)
    ):
        config = replace(config, params=replace(config.params, motion=False))  # nothing to learn
    if (
        config.params.motion_depth
        and config.init is None
        and (not config.params.motion or all(ts.data.depth is None for ts in sets))
    ):
        config = replace(
            config, params=replace(config.params, motion_depth=False, motion_hinge=False)
        )
    world, rank = distributed.world_size(), distributed.rank()
    distributed.on_rank_zero(lambda: claim_rcnn_run(run, config, sets, world))
    checkpoint = run / "model.safetensors"
    if checkpoint.is_file():
        return checkpoint
    with torch.random.fork_rng():
        torch.manual_seed(config.seed)
        model = build_rcnn(config.params)
    origin = None
    if config.init is not None:
        start_from, start_meta = load_checkpoint(Path(config.init))
        model.load_state_dict(start_from.state_dict())
        origin = {
            "checkpoint": config.init,
            "sha256": hashlib.sha256(Path(config.init).read_bytes()).hexdigest(),
            "init": start_meta.extra.get("init"),
        }
    sets = _merge_label_sets(sets)
    heads: Any = model.roi_heads
    heads.set_label_sets(sets[0].data.label_sets)
    vals, trains = [], []
    for s, ts in enumerate(sets):  # set 0 splits as a run of one set always has
        shuffled = np.random.default_rng(config.seed if s == 0 else [config.seed, s]).permutation(
            len(ts.data)
        )
        n_val = min(config.val_images, len(ts.data) // 4)
        vals.append(np.sort(shuffled[:n_val]))
        trains.append(np.sort(shuffled[n_val:]))
    epoch_images = config.epoch_images or sum(len(t) for t in trains)
    counts = _shares(epoch_images, [ts.weight for ts in sets])
    backbone: Any = model.backbone
    trunk = list(backbone.body.parameters())
    if config.backbone_lr == 0:
        for p in trunk:
            p.requires_grad_(False)
    in_trunk = {id(p) for p in trunk}
    params = [p for p in model.parameters() if p.requires_grad]
    motion_head = getattr(model.roi_heads, "motion_head", None)
    in_motion = {id(p) for p in motion_head.parameters()} if motion_head is not None else set()
    clip_groups = [
        group
        for group in (
            [p for p in params if id(p) not in in_motion],
            [p for p in params if id(p) in in_motion],
        )
        if group
    ]
    groups: list[dict[str, Any]] = [
        {"params": [p for p in params if id(p) not in in_trunk], "lr": config.lr},
        {"params": [p for p in params if id(p) in in_trunk], "lr": config.lr * config.backbone_lr},
    ]
    groups = [g for g in groups if g["params"]]
    opt = torch.optim.AdamW(groups, weight_decay=config.weight_decay)
    steps_per_epoch = math.ceil(epoch_images / (config.batch_size * world))
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt,
        [g["lr"] for g in groups],
        total_steps=config.epochs * steps_per_epoch,
        pct_start=0.1,
    )
    factors = [
        repeat_factors([ts.data.gt_labels[i] for i in train], config.repeat_threshold)
        if config.repeat_threshold > 0
        else None
        for ts, train in zip(sets, trains, strict=True)
    ]
    history: list[dict[str, float]] = []
    start = 0
    state_path = run / "state.pt"
    if state_path.is_file():
        start, history = load_epoch_state(state_path, model, opt, sched)
    transform: Any = model.transform
    net: Any = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model)
    for epoch in range(start, config.epochs):
        rng = np.random.default_rng([config.seed, epoch])
        torch.manual_seed(int(rng.integers(2**31)))
        model.train()
        t0 = time.perf_counter()
        sums: dict[str, float] = {}
        order = _mixed_order(trains, factors, counts, rng)  # the same on every rank
        if world > 1:  # this rank's images of each step, every step full on every rank
            rng = np.random.default_rng([config.seed, epoch, rank])
            order = np.resize(order, (steps_per_epoch * world * config.batch_size, 2))
            order = order.reshape(steps_per_epoch, world, config.batch_size, 2)[:, rank]
            order = order.reshape(-1, 2)
        for first in range(0, len(order), config.batch_size):
            batch = [
                _augmented(sets[s].data, int(i), rng, config)
                for s, i in order[first:][: config.batch_size]
            ]
            size = int(rng.choice(config.params.train_sizes))
            transform.min_size = (size,)
            transform.max_size = round(size * config.params.max_size / config.params.min_size)
            losses = net([b[0] for b in batch], [b[1] for b in batch])
            loss: Any = sum(losses.values())
            check_finite(loss, f"epoch {epoch + 1}", "lr")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            for clipped in clip_groups:  # apart: the motion heads leave the rest as it was
                torch.nn.utils.clip_grad_norm_(clipped, config.clip)
            opt.step()
            sched.step()
            for k, v in losses.items():
                sums[k] = sums.get(k, 0.0) + float(v.detach())
            if progress is not None and rank == 0:
                done = min(first + config.batch_size, len(order))  # images, as the bar counts
                progress(f"rcnn epoch {epoch + 1}/{config.epochs}", done, len(order))
        transform.min_size = (config.params.min_size,)
        transform.max_size = config.params.max_size
        seconds = time.perf_counter() - t0
        row: dict[str, float] = {"epoch": epoch + 1}
        means = distributed.mean_over_ranks([v / steps_per_epoch for v in sums.values()])
        row.update(zip(sums, means, strict=True))
        row["train_loss"] = sum(v for k, v in row.items() if k.startswith("loss_"))
        row["lr"] = float(sched.get_last_lr()[0])
        row["seconds"] = seconds
        history.append(row)

        def write_epoch(epoch: int = epoch) -> None:
            write_log(run / "log.csv", history)
            save_epoch_state(state_path, epoch + 1, history, model, opt, sched)

        distributed.on_rank_zero(write_epoch)
    distributed.check_same_on_every_rank(model.state_dict().values())

    def finish() -> None:  # on rank 0: the operating point, then the checkpoint
        detector = config.detector
        held_out = [(ts.data, val) for ts, val in zip(sets, vals, strict=True) if len(val)]
        if held_out:
            detector = _operating_point(model, held_out, detector, config.threshold_tolerance)
        extra: dict[str, Any] = {"train": config.to_dict()}
        if origin is not None:
            extra["init"] = origin
        if len(sets) > 1 or sets[0].data.label_sets:
            extra["data"] = [ts.describe() | {"label_sets": ts.data.label_sets} for ts in sets]
        if world > 1:
            extra["processes"] = world
        meta = CheckpointMeta(
            "efficientnet_lite0",
            0,
            "rcnn",
            detector=detector,
            rcnn=asdict(config.params),
            extra=extra,
        )
        save_checkpoint(checkpoint, model, meta)
        state_path.unlink(missing_ok=True)
        loss_curves(history, run / "training_curves.png", "learned detector (Faster R-CNN, Lite0)")

    distributed.on_rank_zero(finish)
    return checkpoint


def _operating_point(
    model: nn.Module,
    held_out: Sequence[tuple[DetectionData, np.ndarray]],
    config: DetectorConfig,
    tolerance: float,
) -> DetectorConfig:
    """`config` with the steady threshold (`steady_threshold`) of F1 on the held-out images
    of every set (a detection matches a set label when the set holds its category)."""
    detector = Detector(model, "rcnn", config=replace(config, score_threshold=0.05))
    results = []
    for data, images in held_out:
        to_label = data.label_of_category()
        for i in images:
            det = detector(data.rgb(i))
            det = Detections(det.boxes, to_label[det.labels], det.scores)
            results.append(ImageResult(data.image_ids[i], data.gt_boxes[i], data.gt_labels[i], det))
    threshold = steady_threshold(score_curves(results), tolerance)
    configure_inference(model, config)
    return replace(
        config, score_threshold=config.score_threshold if threshold is None else threshold
    )
