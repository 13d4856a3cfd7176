"""The paper's scene-functionality ontology: 11 functional-area categories plus background.

Ids, names and order are a contract (see ARCHITECTURE.md). The hierarchy follows the paper's
ontology figure: location class -> function class -> end category.
"""

from __future__ import annotations

from dataclasses import dataclass

BACKGROUND_ID = 0
BACKGROUND_NAME = "background"


@dataclass(frozen=True)
class Category:
    """One end category of the ontology.

    Attributes:
        id: 1..11 (0 is background, which has no `Category`).
        name: snake_case contract name.
        paper_name: the paper's wording.
        location: top level of the hierarchy ("small part", "object", "furniture").
        function: middle level ("to open", "to turn on/off", "to move", ...).
        colour: RGB in 0..255 for overlays.
    """

    id: int
    name: str
    paper_name: str
    location: str
    function: str
    colour: tuple[int, int, int]


SMALL_PART = "small part of furniture/appliance/wall"
OBJECT = "objects (vessels and tools)"
FURNITURE = "furniture"

CATEGORIES: tuple[Category, ...] = (
    Category(
        1,
        "spherical_grasp_open",
        "spherical grasp (turn) to open",
        SMALL_PART,
        "to open",
        (0, 90, 255),
    ),
    Category(2, "wrap_grasp_open", "wrap grasp (drag) to open", SMALL_PART, "to open", (0, 200, 0)),
    Category(3, "turn_fire", "turn on/off fire", SMALL_PART, "to turn on/off", (230, 30, 30)),
    Category(4, "turn_water", "turn on/off water", SMALL_PART, "to turn on/off", (0, 220, 220)),
    Category(
        5,
        "turn_electricity",
        "turn on/off electricity",
        SMALL_PART,
        "to turn on/off",
        (255, 215, 0),
    ),
    Category(6, "two_hands_raise_move", "two-hands raise-and-move", OBJECT, "to move", (0, 0, 0)),
    Category(
        7, "cylindrical_grasp_move", "cylindrical grasp to move", OBJECT, "to move", (255, 140, 0)
    ),
    Category(8, "hook_grasp_move", "hook grasp to move", OBJECT, "to move", (230, 0, 230)),
    Category(9, "pinch_grasp_move", "pinch grasp to move", OBJECT, "to move", (140, 60, 255)),
    Category(10, "elongated_tool", "manipulate elongated tools", OBJECT, "tools", (150, 90, 40)),
    Category(
        11, "sit_place", "to sit, to place, etc.", FURNITURE, "whole furniture", (255, 105, 180)
    ),
)

NUM_CLASSES = len(CATEGORIES) + 1  # the classifier's 12 ways, background included
_BY_NAME = {c.name: c for c in CATEGORIES}


def category(key: int | str) -> Category:
    """Return the category with this id (1..11) or contract name.

    Raises:
        KeyError: naming the bad key and the accepted ones.
    """
    if isinstance(key, str):
        if key in _BY_NAME:
            return _BY_NAME[key]
        raise KeyError(f"unknown category name {key!r}; expected one of {sorted(_BY_NAME)}")
    if 1 <= key <= len(CATEGORIES):
        return CATEGORIES[key - 1]
    raise KeyError(f"unknown category id {key!r}; expected 1..{len(CATEGORIES)}")


def hierarchy() -> dict[str, dict[str, list[str]]]:
    """The three-level tree: location -> function -> end-category names, in id order."""
    tree: dict[str, dict[str, list[str]]] = {}
    for c in CATEGORIES:
        tree.setdefault(c.location, {}).setdefault(c.function, []).append(c.name)
    return tree


def _node_key(name: str) -> str:
    return " ".join(name.replace("_", " ").lower().split())


def covered(name: str) -> tuple[int, ...]:
    """The end-category ids that `name` covers: an end category's contract name covers
    itself; a node of the hierarchy (a function class such as "to open" or a location class
    such as "furniture"; underscores for spaces, any case) covers the categories under it.

    Raises:
        KeyError: naming the bad name and the accepted ones.
    """
    if name in _BY_NAME:
        return (_BY_NAME[name].id,)
    key = _node_key(name)
    ids = tuple(c.id for c in CATEGORIES if key in (_node_key(c.function), _node_key(c.location)))
    if ids:
        return ids
    nodes = sorted({c.function for c in CATEGORIES} | {c.location for c in CATEGORIES})
    raise KeyError(
        f"{name!r} is neither a category nor a node of the hierarchy; categories: "
        f"{sorted(_BY_NAME)}; nodes: {nodes}"
    )


def coco_categories() -> list[dict[str, object]]:
    """Categories as COCO `categories` entries; `supercategory` is the function class."""
    return [{"id": c.id, "name": c.name, "supercategory": c.function} for c in CATEGORIES]
