import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from dfsu.core.checkpoint import DetectorConfig
from dfsu.core.sampling import iou, match, random_background_boxes
from dfsu.paper.detect import postprocess


@st.composite
def boxes(draw, n_min=1, n_max=8, size=200.0):
    n = draw(st.integers(n_min, n_max))
    out = []
    for _ in range(n):
        x0 = draw(st.floats(0, size - 2))
        y0 = draw(st.floats(0, size - 2))
        out.append([x0, y0, draw(st.floats(x0 + 1, size)), draw(st.floats(y0 + 1, size))])
    return torch.tensor(out, dtype=torch.float32)


@given(boxes(), boxes())
def test_iou_is_symmetric_and_bounded(a, b):
    ab, ba = iou(a, b), iou(b, a)
    assert torch.allclose(ab, ba.T, atol=1e-6)
    assert (ab >= 0).all() and (ab <= 1 + 1e-6).all()
    assert torch.allclose(torch.diag(iou(a, a)), torch.ones(len(a)), atol=1e-5)


def test_iou_by_hand_and_empty():
    a = torch.tensor([[0.0, 0.0, 2.0, 2.0]])
    b = torch.tensor([[1.0, 1.0, 3.0, 3.0]])
    assert float(iou(a, b)) == pytest.approx(1 / 7)
    assert iou(a, torch.zeros((0, 4))).shape == (1, 0)


@settings(max_examples=40)
@given(st.integers(0, 2**32 - 1), boxes(n_min=0, n_max=6, size=160.0))
def test_background_boxes_avoid_every_label(seed, gt):
    rng = np.random.default_rng(seed)
    out = random_background_boxes(rng, 160, 120, gt.numpy().clip(0, 120), count=50)
    assert len(out) == 50
    assert (out[:, 0] >= 0).all() and (out[:, 2] <= 160).all()
    assert (out[:, 1] >= 0).all() and (out[:, 3] <= 120).all()
    assert (out[:, 2] > out[:, 0]).all() and (out[:, 3] > out[:, 1]).all()
    if len(gt):
        assert (iou(out, gt.clip(0, 120)).max(dim=1).values < 0.5).all()


def _m(det, labels, scores, gt, gt_labels):
    return match(
        torch.tensor(det, dtype=torch.float32).reshape(-1, 4),
        torch.tensor(labels),
        torch.tensor(scores, dtype=torch.float32),
        torch.tensor(gt, dtype=torch.float32).reshape(-1, 4),
        torch.tensor(gt_labels),
    )


def test_matching_rule_cases():
    box = [0.0, 0.0, 10.0, 10.0]
    # no detections / no labels
    m = _m([], [], [], [box], [1])
    assert m.tp.numel() == 0 and m.false_negatives.tolist() == [True]
    assert _m([box], [1], [0.9], [], []).tp.tolist() == [False]
    # duplicates: the higher score takes the label, the other is a false positive
    m = _m([box, box], [1, 1], [0.6, 0.9], [box], [1])
    assert m.tp.tolist() == [False, True]
    # ties: the earlier detection wins
    assert _m([box, box], [1, 1], [0.5, 0.5], [box], [1]).tp.tolist() == [True, False]
    # wrong class, and IoU exactly 0.5 (the rule needs more)
    assert _m([box], [2], [0.9], [box], [1]).tp.tolist() == [False]
    half = [0.0, 0.0, 10.0, 5.0]
    assert _m([half], [1], [0.9], [box], [1]).tp.tolist() == [False]
    # a detection takes the highest-IoU unmatched label of its class
    m = _m([[0, 0, 10, 9]], [1], [0.9], [[0, 0, 10, 10], [0, 0, 10, 9]], [1, 1])
    assert m.gt_index.tolist() == [1]


@given(boxes(n_max=10), boxes(n_max=5), st.integers(0, 1000))
def test_matching_is_one_to_one(det, gt, seed):
    g = torch.Generator().manual_seed(seed)
    labels = torch.randint(1, 3, (len(det),), generator=g)
    gt_labels = torch.randint(1, 3, (len(gt),), generator=g)
    scores = torch.rand(len(det), generator=g)
    m = match(det, labels, scores, gt, gt_labels)
    taken = m.gt_index[m.tp]
    assert len(set(taken.tolist())) == len(taken) == int(m.matched_gt.sum())
    assert (labels[m.tp] == gt_labels[taken]).all()


@given(boxes(n_max=12), st.integers(0, 1000))
def test_nms_leaves_no_same_class_overlap(b, seed):
    g = torch.Generator().manual_seed(seed)
    probs = torch.rand(len(b), 12, generator=g).softmax(-1) * 3
    config = DetectorConfig(score_threshold=0.0, nms_iou=0.3)
    det = postprocess(b, probs, config)
    for c in set(det.labels.tolist()):
        kept = torch.from_numpy(det.boxes[det.labels == c])
        overlaps = iou(kept, kept) - torch.eye(len(kept))
        assert (overlaps <= 0.3 + 1e-5).all()
    assert (np.diff(det.scores) <= 1e-6).all()  # best first


def test_proposal_positives_take_the_label_they_overlap_and_respect_the_cap():
    from dfsu.core.sampling import proposal_positives

    gt = np.array([[0, 0, 10, 10], [50, 50, 70, 70]], np.float32)
    near_a = np.array([[0, 0, 10, 9], [0, 0, 9, 10], [1, 0, 10, 10], [0, 1, 10, 10]], np.float32)
    props = np.vstack([near_a, [[50, 50, 70, 69]], [[100, 100, 120, 120]]])
    boxes, labels = proposal_positives(props, gt, np.array([3, 7]))
    assert len(boxes) == 5 and labels.tolist() == [3, 3, 3, 3, 7]
    boxes, labels = proposal_positives(props, gt, np.array([3, 7]), per_label=2)
    assert sorted(labels.tolist()) == [3, 3, 7]
