"""Scenes: seeded specs (`spec`), sampled per room family, built into MuJoCo (`build`)."""

from __future__ import annotations

from collections.abc import Callable

from kitchen_sim.scene.kitchen import sample_kitchen
from kitchen_sim.scene.spec import SceneSpec

ROOMS: dict[str, Callable[[int], SceneSpec]] = {"kitchen": sample_kitchen}


def sample_scene(room: str, seed: int) -> SceneSpec:
    """The spec of room family `room` for `seed`.

    Raises:
        ValueError: for an unknown room family, naming the known ones.
    """
    if room not in ROOMS:
        raise ValueError(f"unknown room {room!r}; expected one of: {', '.join(ROOMS)}")
    return ROOMS[room](seed)
