"""Named palettes. Dataset splits hold out whole palettes, so each name is stable."""

from __future__ import annotations

from kitchen_sim.scene.spec import Palette


def _p(
    name: str,
    cabinet: str,
    counter: str,
    wall: str,
    floor: str,
    floor_alt: str,
    metal: str,
    handle: str,
    appliance: str,
    wood: str,
) -> Palette:
    def rgba(hex_: str) -> tuple[float, float, float, float]:
        v = int(hex_, 16)
        return ((v >> 16 & 255) / 255, (v >> 8 & 255) / 255, (v & 255) / 255, 1.0)

    return Palette(
        name,
        rgba(cabinet),
        rgba(counter),
        rgba(wall),
        rgba(floor),
        rgba(floor_alt),
        rgba(metal),
        rgba(handle),
        rgba(appliance),
        rgba(wood),
    )


PALETTES: tuple[Palette, ...] = (
    _p(
        "white-shaker",
        "f2f0ea",
        "8a8a88",
        "dcd6c8",
        "b89a74",
        "a5865f",
        "c8c8c8",
        "9aa0a6",
        "d8d8d8",
        "8b5a2b",
    ),
    _p(
        "oak",
        "c19a6b",
        "e8e4dc",
        "f1ece0",
        "6f6a64",
        "5d5852",
        "bdbdbd",
        "3a3a3a",
        "cfcfcf",
        "a0703c",
    ),
    _p(
        "walnut",
        "5c4033",
        "d9d2c5",
        "e9e2d0",
        "cbbfae",
        "b8ab98",
        "c0c0c0",
        "b8a070",
        "bfbfbf",
        "6b4226",
    ),
    _p(
        "graphite",
        "3b3f44",
        "f0efe9",
        "c9ccd1",
        "9a9a9a",
        "7d7d7d",
        "d0d0d0",
        "e0e0e0",
        "2e2e2e",
        "7a5c3e",
    ),
    _p(
        "sage",
        "9caf88",
        "efece3",
        "f4f1e8",
        "a1887f",
        "8d6e63",
        "c6c6c6",
        "caa86a",
        "e0e0e0",
        "9c6b3c",
    ),
    _p(
        "navy",
        "243b55",
        "ececec",
        "e6e8eb",
        "d7ccc8",
        "bcaaa4",
        "cccccc",
        "c9a227",
        "b0b0b0",
        "8d6e4a",
    ),
    _p(
        "cream",
        "efe6d2",
        "5a4e44",
        "cfe0e8",
        "e0d7c6",
        "c9bda7",
        "bcbcbc",
        "6d5d4b",
        "f2f2f2",
        "b07d48",
    ),
    _p(
        "red-lacquer",
        "9e2b25",
        "2f2f2f",
        "efe8e0",
        "8c8c8c",
        "6e6e6e",
        "c4c4c4",
        "d6d6d6",
        "cacaca",
        "5d3a1a",
    ),
    _p(
        "birch",
        "e3cfa8",
        "404244",
        "dfe7df",
        "7f8c8d",
        "6b7778",
        "b5b5b5",
        "222222",
        "d2d2d2",
        "c49a6c",
    ),
    _p(
        "teal",
        "2e7d7a",
        "f5f3ee",
        "f0e6d8",
        "c2b280",
        "a89a6a",
        "c8c8c8",
        "eeeeee",
        "d5d5d5",
        "7b4f2c",
    ),
)


def palette(name: str) -> Palette:
    for p in PALETTES:
        if p.name == name:
            return p
    raise KeyError(f"unknown palette {name!r}; expected one of {[p.name for p in PALETTES]}")
