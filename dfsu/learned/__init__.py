"""The learned detector: Faster R-CNN over ImageNet EfficientNet-Lite0 with a feature
pyramid, proposals and classes trained together (`rcnn`). As a
`dfsu.core.checkpoint.Pipeline` it builds and runs the checkpoints of mode "rcnn"."""

from dfsu.learned.rcnn import build, detect, prepare

__all__ = ["build", "detect", "prepare"]
