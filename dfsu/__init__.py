"""DFSU: the paper's functional-area detector (selective-search proposals, a CNN over regions,
hard-negative mining) and its evaluation, on `kitchen_sim` datasets.

What a user imports stands here: `from dfsu import Detector`."""

from typing import Any

__version__ = "0.1.0"
__all__ = ["Detector", "load_checkpoint"]


def __getattr__(name: str) -> Any:  # lazily, so that `import dfsu` imports no torch
    if name in __all__:
        from dfsu.core import detector

        return getattr(detector, name)
    raise AttributeError(f"module 'dfsu' has no attribute {name!r}")
