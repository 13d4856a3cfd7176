import pytest

from kitchen_sim.ontology import (
    BACKGROUND_ID,
    CATEGORIES,
    NUM_CLASSES,
    category,
    coco_categories,
    hierarchy,
)

CONTRACT = [
    "spherical_grasp_open",
    "wrap_grasp_open",
    "turn_fire",
    "turn_water",
    "turn_electricity",
    "two_hands_raise_move",
    "cylindrical_grasp_move",
    "hook_grasp_move",
    "pinch_grasp_move",
    "elongated_tool",
    "sit_place",
]


def test_ids_and_names_follow_the_contract():
    assert [c.id for c in CATEGORIES] == list(range(1, 12))
    assert [c.name for c in CATEGORIES] == CONTRACT
    assert BACKGROUND_ID == 0 and NUM_CLASSES == 12


def test_paper_colours_and_distinct_colours():
    assert category(1).colour == (0, 90, 255)  # blue
    r, g, b = category(2).colour
    assert g > 150 and r < 50 and b < 50  # green
    assert category(6).colour == (0, 0, 0)  # black
    assert len({c.colour for c in CATEGORIES}) == 11


def test_hierarchy_has_three_levels_covering_every_category():
    tree = hierarchy()
    assert len(tree) == 3
    leaves = [name for functions in tree.values() for names in functions.values() for name in names]
    assert sorted(leaves) == sorted(CONTRACT)
    assert tree["furniture"] == {"whole furniture": ["sit_place"]}


def test_lookup_by_name_and_clear_errors():
    assert category("turn_water").id == 4
    with pytest.raises(KeyError, match="expected one of"):
        category("turn_on_tv")
    with pytest.raises(KeyError, match=r"expected 1\.\.11"):
        category(0)


def test_coco_categories():
    cats = coco_categories()
    assert [c["id"] for c in cats] == list(range(1, 12))
    assert all(c["supercategory"] for c in cats)
