"""Scenes: seeded specs (`spec`), sampled per room family, built into MuJoCo (`build`)."""

from __future__ import annotations

from collections.abc import Callable

from kitchen_sim.scene.kitchen import sample_kitchen
from kitchen_sim.scene.rooms import INDOOR_ROOMS
from kitchen_sim.scene.spec import SceneSpec

# Room families; every sampler takes (seed, *, palettes=..., rand=...).
ROOMS: dict[str, Callable[..., SceneSpec]] = {"kitchen": sample_kitchen, **INDOOR_ROOMS}


def sample_scene(room: str, seed: int) -> SceneSpec:
    """The spec of room family `room` for `seed`.

    Raises:
        ValueError: for an unknown room family, naming the known ones.
    """
    if room not in ROOMS:
        raise ValueError(f"unknown room {room!r}; expected one of: {', '.join(ROOMS)}")
    return ROOMS[room](seed)
