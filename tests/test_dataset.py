import json

import numpy as np
import pytest
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO

from kitchen_sim import dataset
from kitchen_sim.labels import _pixel_boxes


def test_box_convention_agrees_with_pycocotools():
    # a segment covering pixel columns 3..5 and rows 2..5
    seg = np.full((10, 12), -1)
    seg[2:6, 3:6] = 0
    counts, boxes = _pixel_boxes(seg, 1)
    assert counts[0] == 12
    assert boxes[0].tolist() == [3, 2, 6, 6]  # xyxy: x1 is one past the last column
    rle = mask_utils.encode(np.asfortranarray((seg == 0).astype(np.uint8)))
    assert mask_utils.toBbox(rle).tolist() == dataset.xyxy_to_xywh(boxes[0]) == [3, 2, 3, 4]
    assert mask_utils.area(rle) == counts[0]
    # and a COCO box rasterised by pycocotools covers the same pixels
    rle = mask_utils.frPyObjects(np.array([[3.0, 2.0, 3.0, 4.0]]), 10, 12)
    decoded = mask_utils.decode(rle)[..., 0]
    assert np.array_equal(decoded.astype(bool), seg == 0)


@pytest.mark.parametrize("box", [[0, 0, 1, 1], [3.5, 2.25, 10, 7.75], [100, 50, 100, 50]])
def test_box_conversions_round_trip(box):
    assert dataset.xywh_to_xyxy(dataset.xyxy_to_xywh(box)) == pytest.approx(box)


def test_atomic_writes_leave_no_partial_files(tmp_path):
    target = tmp_path / "a.json"
    dataset.write_json(target, {"x": 1})
    with pytest.raises(TypeError):
        dataset.write_json(target, {"x": object()})  # fails mid-write
    assert json.loads(target.read_text()) == {"x": 1}  # the old file is intact
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]  # no temporary left behind


def test_coco_document_loads_in_pycocotools(tmp_path, views):
    view = views[0]
    image = dataset.coco_image(1, "rgb.png", 640, 480)
    anns = [dataset.coco_annotation(i + 1, 1, lb) for i, lb in enumerate(view.labels)]
    dataset.write_json(
        tmp_path / "annotations.json", dataset.coco_document([image], anns, {"label_params": {}})
    )
    coco = COCO(str(tmp_path / "annotations.json"))
    assert len(coco.getAnnIds(imgIds=[1])) == len(view.labels)
    assert len(coco.getCatIds()) == 11
    ann = coco.loadAnns(coco.getAnnIds())[0]
    assert {"visibility", "full_bbox", "truncated", "instance_id"} <= set(ann)
