"""Deprecated: the path README showed before the layering. Use `from dfsu import Detector`
(or `dfsu.core.detector`); this module goes in the release after 0.1."""

import warnings

from dfsu.core.detector import Detector, load_checkpoint

warnings.warn(
    "dfsu.detector is deprecated: use `from dfsu import Detector`", DeprecationWarning, stacklevel=2
)
__all__ = ["Detector", "load_checkpoint"]
