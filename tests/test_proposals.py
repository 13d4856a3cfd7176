import numpy as np
import pytest
from conftest import labelled_view

from dfsu.core.proposals import ProposalParams, cached_proposals, proposal_recall, selective_search


@pytest.fixture(scope="module")
def kitchen_rgb():
    return labelled_view(0, 160, 120).frame.rgb


def test_minimum_segment_size_follows_the_paper():
    assert ProposalParams().min_segment_size(480, 640) == 6  # max(h, w) / 100
    assert ProposalParams().min_segment_size(120, 160) == 2
    with pytest.raises(ValueError, match="mode"):
        ProposalParams(mode="slow")


def test_selective_search_is_repeatable_and_in_bounds(kitchen_rgb):
    params = ProposalParams(max_proposals=0)
    a, b = selective_search(kitchen_rgb, params), selective_search(kitchen_rgb, params)
    assert np.array_equal(a, b) and len(a) > 100
    assert (a[:, 0] >= 0).all() and (a[:, 2] <= 160).all() and (a[:, 3] <= 120).all()
    assert ((a[:, 2] - a[:, 0]) >= params.min_box).all()
    assert ((a[:, 3] - a[:, 1]) >= params.min_box).all()
    fast = selective_search(kitchen_rgb, ProposalParams(mode="fast", max_proposals=0))
    assert len(fast) < len(a)  # quality: more colour spaces, segmentations and strategies


def test_larger_minimum_segments_give_fewer_proposals(kitchen_rgb):
    fine = selective_search(kitchen_rgb, ProposalParams(min_size_fraction=0.01, max_proposals=0))
    coarse = selective_search(kitchen_rgb, ProposalParams(min_size_fraction=0.1, max_proposals=0))
    assert len(coarse) < len(fine)


def test_proposals_are_cached_by_content(kitchen_rgb, tmp_path):
    params = ProposalParams(mode="fast")
    first = cached_proposals(kitchen_rgb, params, tmp_path)
    assert len(list(tmp_path.glob("*.npy"))) == 1
    again = cached_proposals(kitchen_rgb, params, tmp_path)
    assert np.array_equal(first, again)
    cached_proposals(kitchen_rgb[::-1].copy(), params, tmp_path)
    assert len(list(tmp_path.glob("*.npy"))) == 2


def test_recall_report(tiny_dataset, tmp_path, monkeypatch):
    monkeypatch.setenv("DFSU_CACHE", str(tmp_path))
    report = proposal_recall(tiny_dataset, "fast", num_images=3)
    assert report["images"] == 3 and report["mean_proposals"] > 50
    overall = report["overall"]
    assert 0 < overall["iou0.5@all"] <= 1
    assert overall["iou0.7@all"] <= overall["iou0.5@all"]
    assert overall["iou0.5@100"] <= overall["iou0.5@all"]
