"""The scene's appearance, read as data from the asset library (`assets/`, installed as
`kitchen_sim.assets`): named palettes (dataset splits hold out whole palettes, so each name
is stable), the texture library that `assets/make_textures.py` made, the texture families
each surface role may draw from (`materials.json`) and the handles' finishes
(`finishes.json`)."""

from __future__ import annotations

import functools
import importlib.resources
import json
from pathlib import Path

from kitchen_sim.scene.spec import Palette

ASSETS = Path(str(importlib.resources.files("kitchen_sim.assets")))
# surfaces that can take a library texture (Randomization.texture_probability)
ROLES = ("cabinet", "counter", "wall", "floor", "metal", "handle", "appliance", "wood", "fabric")


def _read(name: str) -> object:
    path = ASSETS / name
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} is missing: the asset library ships with kitchen_sim "
            "(its textures are remade by python assets/make_textures.py)"
        )
    return json.loads(path.read_text())


def _rgba(hex_: str) -> tuple[float, float, float, float]:
    v = int(hex_, 16)
    return ((v >> 16 & 255) / 255, (v >> 8 & 255) / 255, (v & 255) / 255, 1.0)


def _palettes() -> tuple[Palette, ...]:
    rows = _read("palettes.json")
    assert isinstance(rows, list)
    return tuple(Palette(row["name"], *(_rgba(row[f]) for f in Palette.COLOURS)) for row in rows)


PALETTES: tuple[Palette, ...] = _palettes()


def palette(name: str) -> Palette:
    for p in PALETTES:
        if p.name == name:
            return p
    raise KeyError(f"unknown palette {name!r}; expected one of {[p.name for p in PALETTES]}")


@functools.cache
def finishes() -> dict[str, tuple[float, float, float, float]]:
    """Handle finishes: name -> colour (`assets/finishes.json`)."""
    rows = _read("finishes.json")
    assert isinstance(rows, dict)
    return {name: _rgba(hex_) for name, hex_ in rows.items() if name != "_"}


def finish(name: str) -> tuple[float, float, float, float]:
    """A handle finish's colour; `KeyError` naming the library's for an unknown one."""
    if name not in finishes():
        raise KeyError(f"unknown handle finish {name!r}; expected one of {sorted(finishes())}")
    return finishes()[name]


@functools.cache
def textures() -> dict[str, str]:
    """The texture library: name -> family (`assets/textures.json`)."""
    rows = _read("textures.json")
    assert isinstance(rows, list)
    return {row["name"]: row["family"] for row in rows}


def texture_file(name: str) -> Path:
    """The PNG of a library texture; `KeyError` naming the library's for an unknown one."""
    if name not in textures():
        raise KeyError(f"unknown texture {name!r}; expected one of {sorted(textures())}")
    return ASSETS / "textures" / f"{name}.png"


@functools.cache
def role_textures() -> dict[str, tuple[str, ...]]:
    """Per surface role (`ROLES`), the library textures it may draw from."""
    families = _read("materials.json")
    assert isinstance(families, dict)
    return {
        role: tuple(n for n, fam in textures().items() if fam in families[role]) for role in ROLES
    }
