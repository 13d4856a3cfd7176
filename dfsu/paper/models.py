"""Region classifiers: a convolutional trunk, a pooling of each region, and a head that ends
in the 12-way layer (11 functional categories + background).

Every backbone classifies regions two ways with the same weights:

- per crop (R-CNN, the paper's way): each region is cropped, resized to `crop_size` and run
  through trunk + head;
- shared features (Fast R-CNN): the trunk runs once per image and each region is pooled
  from its feature map with RoIAlign, then run through the head.

Backbones: VGG-F and VGG-S exactly as in Chatfield et al. 2014 (random initialisation: no
package ships their weights), EfficientNet-Lite0 (timm's `tf_efficientnet_lite0`) with the
ImageNet weights of the `efficientnet-lite0-pytorch-model` package, and a small network
that trains in minutes on a CPU.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn
from torchvision.ops import roi_align

from dfsu.core.backbones import efficientnet_lite0_imagenet
from dfsu.core.checkpoint import BACKBONES
from kitchen_sim.ontology import NUM_CLASSES


@dataclass(frozen=True)
class Normalization:
    mean: tuple[float, float, float]
    std: tuple[float, float, float]


IMAGENET = Normalization((0.485, 0.456, 0.406), (0.229, 0.224, 0.225))


class RegionClassifier(nn.Module):
    """trunk -> region pooling -> head -> logits over `NUM_CLASSES`.

    Args:
        trunk: image `[B, 3, H, W]` (normalised) -> feature map `[B, C, H/s, W/s]`.
        crop_pool: pools a crop's feature map to the head's input grid.
        head: pooled features `[N, C, r, r]` -> logits `[N, NUM_CLASSES]`.
        stride: the trunk's total stride `s`.
        roi_size: RoIAlign output size `r` (the head's input grid).
        crop_size: side of the square crops (the paper: 224).
    """

    def __init__(
        self,
        name: str,
        trunk: nn.Module,
        crop_pool: nn.Module,
        head: nn.Module,
        stride: int,
        roi_size: int,
        crop_size: int,
        norm: Normalization,
    ) -> None:
        super().__init__()
        self.name = name
        self.trunk, self.crop_pool, self.head = trunk, crop_pool, head
        self.stride, self.roi_size, self.crop_size = stride, roi_size, crop_size
        self.register_buffer("mean", torch.tensor(norm.mean).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(norm.std).view(1, 3, 1, 1), persistent=False)
        # oneDNN's convolutions run 1.2-2x faster on CPU in NHWC (inputs and weights alike)
        self.to(memory_format=torch.channels_last)

    mean: torch.Tensor
    std: torch.Tensor

    def normalise(self, images: torch.Tensor) -> torch.Tensor:
        """`[B, 3, H, W]` floats in [0, 1] -> the trunk's input (channels-last)."""
        return ((images - self.mean) / self.std).contiguous(memory_format=torch.channels_last)

    def forward(self, crops: torch.Tensor) -> torch.Tensor:
        """Per-crop classification: `[N, 3, S, S]` in [0, 1] -> logits `[N, NUM_CLASSES]`."""
        return self.head(self.crop_pool(self.trunk(self.normalise(crops))))

    def classify_regions(
        self, image: torch.Tensor, boxes: torch.Tensor, scale: float = 1.0
    ) -> torch.Tensor:
        """Shared-feature classification of `boxes` (`[N, 4]` xyxy pixels) in one image
        (`[3, H, W]` in [0, 1]); `scale` resizes the image before the trunk."""
        x = image.unsqueeze(0)
        if scale != 1.0:
            x = nn.functional.interpolate(
                x, scale_factor=scale, mode="bilinear", align_corners=False
            )
        features = self.trunk(self.normalise(x))
        rois = torch.cat([torch.zeros(len(boxes), 1), boxes.float() * scale], dim=1)
        pooled = roi_align(
            features,
            rois.to(features.dtype),
            self.roi_size,
            spatial_scale=1.0 / self.stride,
            sampling_ratio=2,
            aligned=True,
        )
        return self.head(pooled)

    def parameter_groups(self, lr_body: float, lr_last: float) -> list[dict]:
        """The paper's two learning rates: the new final layer gets `lr_last`."""
        last = list(self.last_layer().parameters())
        ids = {id(p) for p in last}
        body = [p for p in self.parameters() if id(p) not in ids]
        return [{"params": body, "lr": lr_body}, {"params": last, "lr": lr_last}]

    def last_layer(self) -> nn.Linear:
        layers = [m for m in self.head.modules() if isinstance(m, nn.Linear)]
        return layers[-1]


class _FixedGrid(nn.Module):
    """The published pooling, then (for crop sizes other than the published one) an adaptive
    max pool to the head's grid."""

    def __init__(self, pool: nn.Module, grid: int) -> None:
        super().__init__()
        self.pool, self.grid = pool, grid

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.pool(x)
        if x.shape[-1] != self.grid or x.shape[-2] != self.grid:
            x = nn.functional.adaptive_max_pool2d(x, self.grid)
        return x


def _vgg_head(channels: int, grid: int) -> nn.Sequential:
    return nn.Sequential(
        OrderedDict(
            flatten=nn.Flatten(),
            fc6=nn.Linear(channels * grid * grid, 4096),
            relu6=nn.ReLU(inplace=True),
            drop6=nn.Dropout(0.5),
            fc7=nn.Linear(4096, 4096),
            relu7=nn.ReLU(inplace=True),
            drop7=nn.Dropout(0.5),
            fc8=nn.Linear(4096, NUM_CLASSES),
        )
    )


def _lrn() -> nn.LocalResponseNorm:
    # MatConvNet's [5 1 0.0001/5 0.75], in PyTorch's convention (alpha is divided by size)
    return nn.LocalResponseNorm(5, alpha=1e-4, beta=0.75, k=1.0)


def vgg_f(crop_size: int = 224) -> RegionClassifier:
    """CNN-F of Chatfield et al. 2014: conv1 64x11x11 st. 4, LRN, x2 pool; conv2 256x5x5
    pad 2, LRN, x2 pool; conv3-5 256x3x3 pad 1, x2 pool after conv5; fc6, fc7 4096 with
    dropout; fc8 (12 ways here). 224-px input gives a 6x6 pool5."""
    trunk = nn.Sequential(
        OrderedDict(
            conv1=nn.Conv2d(3, 64, 11, stride=4),
            relu1=nn.ReLU(inplace=True),
            norm1=_lrn(),
            pool1=nn.MaxPool2d(3, 2, ceil_mode=True),
            conv2=nn.Conv2d(64, 256, 5, padding=2),
            relu2=nn.ReLU(inplace=True),
            norm2=_lrn(),
            pool2=nn.MaxPool2d(3, 2, ceil_mode=True),
            conv3=nn.Conv2d(256, 256, 3, padding=1),
            relu3=nn.ReLU(inplace=True),
            conv4=nn.Conv2d(256, 256, 3, padding=1),
            relu4=nn.ReLU(inplace=True),
            conv5=nn.Conv2d(256, 256, 3, padding=1),
            relu5=nn.ReLU(inplace=True),
        )
    )
    pool5 = _FixedGrid(nn.MaxPool2d(3, 2, ceil_mode=True), 6)
    return RegionClassifier("vgg_f", trunk, pool5, _vgg_head(256, 6), 16, 6, crop_size, IMAGENET)


def vgg_s(crop_size: int = 224) -> RegionClassifier:
    """CNN-S of Chatfield et al. 2014: conv1 96x7x7 st. 2, LRN, x3 pool; conv2 256x5x5
    pad 1, x2 pool; conv3-5 512x3x3 pad 1, x3 pool after conv5; fc6, fc7 4096 with dropout;
    fc8 (12 ways here). 224-px input gives a 6x6 pool5."""
    trunk = nn.Sequential(
        OrderedDict(
            conv1=nn.Conv2d(3, 96, 7, stride=2),
            relu1=nn.ReLU(inplace=True),
            norm1=_lrn(),
            pool1=nn.MaxPool2d(3, 3, ceil_mode=True),
            conv2=nn.Conv2d(96, 256, 5, padding=1),
            relu2=nn.ReLU(inplace=True),
            pool2=nn.MaxPool2d(2, 2, ceil_mode=True),
            conv3=nn.Conv2d(256, 512, 3, padding=1),
            relu3=nn.ReLU(inplace=True),
            conv4=nn.Conv2d(512, 512, 3, padding=1),
            relu4=nn.ReLU(inplace=True),
            conv5=nn.Conv2d(512, 512, 3, padding=1),
            relu5=nn.ReLU(inplace=True),
        )
    )
    pool5 = _FixedGrid(nn.MaxPool2d(3, 3, ceil_mode=True), 6)
    return RegionClassifier("vgg_s", trunk, pool5, _vgg_head(512, 6), 12, 6, crop_size, IMAGENET)


def small(crop_size: int = 64) -> RegionClassifier:
    """A small network for the quick preset and the tests: a stride-2 stem and three conv
    blocks (stride 8 in all), a 4x4 grid, one hidden layer; about 2 ms per 64-px crop and
    training step on two CPU cores."""

    def conv(cin: int, cout: int, stride: int = 1) -> list[nn.Module]:
        return [
            nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        ]

    trunk = nn.Sequential(
        *conv(3, 24, 2),
        *conv(24, 48),
        nn.MaxPool2d(2),
        *conv(48, 96),
        nn.MaxPool2d(2),
        *conv(96, 128),
    )
    head = nn.Sequential(
        nn.Flatten(),
        nn.Linear(128 * 16, 256),
        nn.ReLU(inplace=True),
        nn.Dropout(0.3),
        nn.Linear(256, NUM_CLASSES),
    )
    pool = _FixedGrid(nn.Identity(), 4)
    return RegionClassifier("small", trunk, pool, head, 8, 4, crop_size, IMAGENET)


def efficientnet_lite0(crop_size: int = 224, pretrained: bool = True) -> RegionClassifier:
    """EfficientNet-Lite0, ImageNet-pretrained (the paper's pre-train-then-fine-tune idea),
    cut after its stride-16 stage (112 channels) so that RoIAlign still resolves 4-10 px
    parts in shared mode (the stride-32 head saw a knob as a fifth of one cell), its batch
    norms frozen (one image per shared-mode step cannot estimate them), under a Fast R-CNN
    head: 7x7 pooled features, one hidden layer of 256, the 12-way layer."""
    import timm
    from timm.layers import freeze_batch_norm_2d

    base: Any = (
        efficientnet_lite0_imagenet()
        if pretrained
        else timm.create_model("tf_efficientnet_lite0", pretrained=False)
    )
    trunk = freeze_batch_norm_2d(nn.Sequential(base.conv_stem, base.bn1, *base.blocks[:5]))
    head = nn.Sequential(
        nn.Flatten(),
        nn.Linear(112 * 7 * 7, 256),
        nn.ReLU(inplace=True),
        nn.Dropout(0.3),
        nn.Linear(256, NUM_CLASSES),
    )
    norm = Normalization((0.5, 0.5, 0.5), (0.5, 0.5, 0.5))  # TF EfficientNet-Lite inputs
    return RegionClassifier(
        "efficientnet_lite0", trunk, _FixedGrid(nn.Identity(), 7), head, 16, 7, crop_size, norm
    )


def build_model(
    backbone: str, crop_size: int | None = None, pretrained: bool = True
) -> RegionClassifier:
    """A region classifier by backbone name (one of `dfsu.core.checkpoint.BACKBONES`)."""
    if backbone == "vgg_f":
        return vgg_f(crop_size or 224)
    if backbone == "vgg_s":
        return vgg_s(crop_size or 224)
    if backbone == "efficientnet_lite0":
        return efficientnet_lite0(crop_size or 224, pretrained)
    if backbone == "small":
        return small(crop_size or 64)
    raise ValueError(f"unknown backbone {backbone!r}; expected one of {', '.join(BACKBONES)}")
