import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dfsu.core.evaluate import (
    MOTION_LEVELS,
    ImageResult,
    coco_ap50,
    confusion_matrix,
    motion_ap,
    precision_recall_f1,
    pycocotools_ap,
    score_curves,
    steady_threshold,
)
from kitchen_sim.detections import Detections
from kitchen_sim.motion import BoxMotions


def _det(boxes, labels, scores):
    return Detections(
        np.array(boxes, np.float32).reshape(-1, 4),
        np.array(labels, np.int64),
        np.array(scores, np.float32),
    )


def _img(i, gt, gl, boxes, labels, scores):
    return ImageResult(
        i,
        np.array(gt, np.float32).reshape(-1, 4),
        np.array(gl, np.int64),
        _det(boxes, labels, scores),
    )


A = [0, 0, 10, 10]
B = [20, 20, 30, 40]


def test_prf_by_hand():
    results = [
        _img(1, [A, B], [1, 2], [A, A, B], [1, 1, 3], [0.9, 0.8, 0.7]),  # 1 TP, dup, wrong class
        _img(2, [A], [4], [], [], []),  # a missed label
    ]
    m = precision_recall_f1(results, 0.5)
    assert (m["tp"], m["detections"], m["labels"]) == (1, 3, 3)
    assert m["precision"] == pytest.approx(1 / 3) and m["recall"] == pytest.approx(1 / 3)
    assert m["f1"] == pytest.approx(1 / 3)  # 2PR/(P+R)
    assert m["per_category"]["spherical_grasp_open"]["precision"] == pytest.approx(0.5)
    above = precision_recall_f1(results, 0.85)
    assert (above["tp"], above["detections"]) == (1, 1) and above["precision"] == 1.0


def test_no_detections_and_no_labels():
    assert precision_recall_f1([_img(1, [], [], [], [], [])], 0.5)["f1"] == 0.0
    none = precision_recall_f1([_img(1, [A], [1], [], [], [])], 0.5)
    assert none["recall"] == 0.0 and none["precision"] == 0.0
    only = precision_recall_f1([_img(1, [], [], [A], [1], [0.9])], 0.5)
    assert only["precision"] == 0.0 and only["detections"] == 1


def test_curves_agree_with_thresholded_counts():
    results = [_img(1, [A, B], [1, 2], [A, B, [50, 50, 60, 60]], [1, 2, 2], [0.9, 0.6, 0.3])]
    c = score_curves(results)
    for t, p, r in zip(c["threshold"], c["precision"], c["recall"], strict=True):
        m = precision_recall_f1(results, t)
        assert (m["precision"], m["recall"]) == pytest.approx((p, r))
    assert c["fp_per_image"][-1] == 1.0


def test_the_steady_threshold_is_the_middle_of_the_near_best_scores():
    gt = [[20 * k, 0, 20 * k + 10, 10] for k in range(4)]
    far = [[20 * k, 50, 20 * k + 10, 60] for k in range(3)]  # false positives
    boxes = [gt[0], gt[1], far[0], gt[2], gt[3], far[1], far[2]]
    scores = [0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3]
    curves = score_curves([_img(1, gt, [1] * 4, boxes, [1] * 7, scores)])
    # F1 by threshold: 0.9 .40, 0.8 .67, 0.7 .57, 0.6 .75, 0.5 .89, 0.4 .80, 0.3 .73
    assert steady_threshold(curves, 0.0) == pytest.approx(0.5)
    assert steady_threshold(curves, 0.1) == pytest.approx(0.45)  # 0.5 and 0.4
    assert steady_threshold(curves, 0.2) == pytest.approx(0.45)  # 0.6 down to 0.3
    assert steady_threshold(score_curves([_img(1, gt, [1] * 4, [], [], [])]), 0.1) is None


def test_confusion_rule():
    results = [_img(1, [A, B], [1, 2], [A, [50, 50, 60, 60]], [3, 5], [0.9, 0.8])]
    cm = confusion_matrix(results, 0.5)
    assert cm[1, 3] == 1  # a knob taken for a stove knob
    assert cm[2, 0] == 1  # a handle missed
    assert cm[0, 5] == 1  # an outlet where there is nothing
    assert cm.sum() == 3


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_our_ap50_equals_pycocotools(seed):
    rng = np.random.default_rng(seed)
    results = []
    for i in range(1, 5):
        n_gt, n_det = rng.integers(0, 6), rng.integers(0, 12)
        xy = rng.uniform(0, 150, (n_gt, 2))
        gt = np.hstack([xy, xy + rng.uniform(5, 60, (n_gt, 2))])
        gl = rng.integers(1, 4, n_gt)
        # detections near labels (jittered) and random ones, with tied scores now and then
        near = gt[rng.integers(0, max(n_gt, 1), n_det)] if n_gt else rng.uniform(0, 150, (n_det, 4))
        jitter = rng.normal(0, 4, (n_det, 4))
        boxes = np.sort((near + jitter).reshape(n_det, 2, 2), axis=1).reshape(n_det, 4)
        boxes[:, 2:] = np.maximum(boxes[:, 2:], boxes[:, :2] + 1)
        labels = rng.integers(1, 4, n_det)
        scores = np.round(rng.uniform(0, 1, n_det), 1)
        results.append(_img(i, gt, gl, boxes, labels, scores))
    if not any(len(r.gt_labels) for r in results):
        return
    theirs = pycocotools_ap(results, 256, 256)["ap50"]
    ours = coco_ap50(results)
    if theirs < 0:  # pycocotools' -1: nothing to score
        return
    assert ours == pytest.approx(theirs, abs=1e-6)


def test_a_finished_stage_closes_its_progress_bar_and_the_next_job_starts_afresh(capsys):
    from dfsu.core.progress import progress_bar

    update = progress_bar()
    update("detecting", 1, 2)
    update("detecting", 2, 2)
    err = capsys.readouterr().err
    # closed now, not when the garbage collector gets to it amid later output
    assert "2/2" in err and err.endswith("\n")
    update("detecting", 1, 3)  # the next dataset's detection: a bar of its own
    assert "0/3" in capsys.readouterr().err


# -- motion, as OPD scores it -------------------------------------------------------------
DOOR = BoxMotions.from_dicts(
    [{"type": "rotation", "axis": [0, -1, 0], "origin": [0.5, 0, 2.0], "diagonal": 0.8}]
)


def _moving(det_motion, gt_motion=DOOR, label=2):
    """One image, one door handle's label and one detection on its box."""
    det = Detections(np.array([A], np.float32), np.array([label]), np.array([0.9]), det_motion)
    return ImageResult(1, np.array([A], np.float32), np.array([2]), det, gt_motion)


def _levels(*results):
    scores = motion_ap(results)
    return [scores[level] for level in MOTION_LEVELS]


def _motion(axis, origin, kind="rotation"):
    return BoxMotions.from_dicts([{"type": kind, "axis": axis, "origin": origin}])


def test_motion_levels_by_hand():
    assert _levels(_moving(_motion([0, -1, 0], [0.5, 0.7, 2.0]))) == [1.0] * 5  # along the axis
    # 9 degrees off, origin 0.19 m from the axis line (0.25 x 0.8 = 0.2): right at every level
    tilted = [np.sin(np.radians(9)), -np.cos(np.radians(9)), 0]
    assert _levels(_moving(_motion(tilted, [0.69, 0.0, 2.0]))) == [1.0] * 5
    # the axis flipped: the same line (+MA, +MAO), the door pushed the wrong way (+MAOD)
    assert _levels(_moving(_motion([0, 1, 0], [0.5, 0, 2.0]))) == [1, 1, 1, 1, 0]
    # an origin 0.21 m off the axis line fails +MAO, and +MAOD with it
    assert _levels(_moving(_motion([0, -1, 0], [0.71, 0, 2.0]))) == [1, 1, 1, 0, 0]
    assert _levels(_moving(_motion([0, -1, 0], [0.5, 0, 2.0], "translation"))) == [1, 0, 0, 0, 0]
    assert _levels(_moving(_motion([1, 0, 0], [0.5, 0, 2.0]))) == [1, 1, 0, 0, 0]  # 90 degrees
    assert _levels(_moving(None)) == [1, 0, 0, 0, 0]  # a detector without motion: PDet alone
    assert _levels(_moving(_motion([0, -1, 0], [0.5, 0, 2.0]), label=1)) == [0] * 5  # wrong class


def test_a_translation_needs_no_origin_and_still_area_labels_are_ignored():
    drawer = BoxMotions.from_dicts([{"type": "translation", "axis": [0, 0, -1], "diagonal": 0.9}])
    right = BoxMotions.from_dicts([{"type": "translation", "axis": [0, 0.1, -1]}])
    assert _levels(_moving(right, drawer)) == [1.0] * 5
    # an outlet among switches: a label of a moving category whose part moves nothing; a
    # detection on it is neither right nor wrong, at every level
    outlet = _moving(_motion([0, -1, 0], [0.5, 0, 2.0]), BoxMotions.none(1))
    assert _levels(_moving(_motion([0, -1, 0], [0.5, 0, 2.0])), outlet) == [1.0] * 5
    scores = motion_ap([_moving(right, drawer)])
    assert scores["categories"] == ["wrap_grasp_open"] and scores["labels"] == 1
    assert motion_ap([_img(1, [A], [2], [A], [2], [0.9])]) is None  # no motion labels
