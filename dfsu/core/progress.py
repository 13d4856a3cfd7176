"""One progress display for the long stages (epochs, mining, detection): a tqdm bar per
stage, closed when the stage is done or replaced when the stage changes."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Progress = Callable[[str, int, int], None]


def progress_bar() -> Progress:
    """A `Progress` callback `(stage, done, total)` that draws tqdm bars on stderr."""
    from tqdm import tqdm

    bars: dict[str, Any] = {}

    def update(stage: str, done: int, total: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            for old in bars.values():
                old.close()
            bars.clear()
            unit = "sample" if "epoch" in stage else "img"
            bar = bars[stage] = tqdm(total=total, desc=stage, unit=unit, dynamic_ncols=True)
        bar.update(done - bar.n)
        if done >= total:  # close now: a bar left to the garbage collector closes, and
            bar.close()  # writes to stderr, whenever that runs, in the middle of later output
            del bars[stage]

    return update
