import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from kitchen_sim.detections import Detections

boxes = st.lists(
    st.tuples(
        st.floats(0, 300, width=32),
        st.floats(0, 200, width=32),
        st.floats(1, 40, width=32),
        st.floats(1, 40, width=32),
        st.integers(1, 11),
        st.floats(0, 1, width=32),
    ),
    max_size=12,
)


def _detections(rows) -> Detections:
    return Detections(
        np.array([[x, y, x + w, y + h] for x, y, w, h, _, _ in rows]).reshape(-1, 4),
        np.array([r[4] for r in rows]),
        np.array([r[5] for r in rows]),
    )


@given(boxes, st.integers(1, 16))
def test_padded_array_keeps_the_best_and_round_trips(rows, top_k):
    det = _detections(rows)
    array = det.to_array(top_k)
    assert array.shape == (top_k, 6) and array.dtype == np.float32
    back = Detections.from_array(array)
    best = det.sorted()[:top_k]
    assert np.array_equal(back.boxes, best.boxes) and np.array_equal(back.labels, best.labels)
    assert np.array_equal(back.scores, best.scores)
    assert (array[len(best) :] == -1).all()
    assert (np.diff(back.scores) <= 0).all()


@given(boxes)
def test_coco_results_round_trip_through_json(rows):
    det = _detections(rows)
    coco = json.loads(json.dumps(det.coco_results(7)))
    assert all(r["image_id"] == 7 for r in coco)
    back = Detections.from_coco(coco)
    assert np.allclose(back.boxes, det.boxes, atol=1e-4)
    assert np.array_equal(back.labels, det.labels) and np.array_equal(back.scores, det.scores)


def test_coco_boxes_are_xywh_in_the_box_convention():
    det = Detections(np.array([[3.0, 4.0, 6.0, 10.0]]), np.array([2]), np.array([0.9]))
    assert det.coco_results(1)[0]["bbox"] == [3.0, 4.0, 3.0, 6.0]


def test_true_labels_become_detections_of_score_one(views):
    labels = views[0].labels
    det = Detections.from_labels(labels)
    assert len(det) == len(labels) and (det.scores == 1).all()
    assert np.array_equal(det.boxes[0], np.asarray(labels[0].bbox, np.float32))


def test_mismatched_lengths_are_refused():
    with pytest.raises(ValueError, match="as many boxes, labels and scores"):
        Detections(np.zeros((2, 4)), np.array([1]), np.array([0.5, 0.4]))
