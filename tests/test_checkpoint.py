import json
import pickle

import numpy as np
import pytest
import torch

from dfsu.core.checkpoint import CheckpointError, CheckpointMeta, save_checkpoint
from dfsu.core.detector import load_checkpoint
from dfsu.paper.models import build_model
from kitchen_sim.ontology import CATEGORIES


def test_round_trip(tmp_path):
    model = build_model("small").eval()
    path = tmp_path / "m.safetensors"
    save_checkpoint(path, model, CheckpointMeta("small", 64, "crop", round=2, extra={"a": 1}))
    loaded, meta = load_checkpoint(path)
    assert meta.round == 2 and meta.mode == "crop" and meta.extra == {"a": 1}
    x = torch.rand(3, 3, 64, 64)
    with torch.no_grad():
        assert torch.equal(model(x), loaded(x))


def _saved(tmp_path):
    path = tmp_path / "m.safetensors"
    save_checkpoint(path, build_model("small"), CheckpointMeta("small", 64, "crop"))
    return path


def test_truncated_file_is_refused(tmp_path):
    path = _saved(tmp_path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(CheckpointError, match=r"truncated|cannot be read"):
        load_checkpoint(path)


class _Payload:
    def __reduce__(self):
        return (open, ("/tmp/dfsu-pwned", "w"))


def test_a_pickle_is_refused_without_running_it(tmp_path):
    import os

    path = tmp_path / "evil.safetensors"
    path.write_bytes(pickle.dumps(_Payload()))
    with pytest.raises(CheckpointError, match="not a readable safetensors"):
        load_checkpoint(path)
    assert not os.path.exists("/tmp/dfsu-pwned")


def test_foreign_and_mismatched_files(tmp_path):
    from safetensors.torch import save_file

    foreign = tmp_path / "foreign.safetensors"
    save_file({"w": torch.zeros(2)}, str(foreign))
    with pytest.raises(CheckpointError, match="not a dfsu checkpoint"):
        load_checkpoint(foreign)
    path = tmp_path / "m.safetensors"
    save_checkpoint(path, build_model("small"), CheckpointMeta("vgg_f", 64, "crop"))
    with pytest.raises(CheckpointError, match="does not fit"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "missing.safetensors")


def test_inference_settings_are_typed_metadata_and_format_1_still_loads(tmp_path):
    import json

    from safetensors.torch import load_file, save_file

    from dfsu.core.checkpoint import DetectorConfig, read_meta
    from dfsu.core.proposals import ProposalParams

    path = tmp_path / "m.safetensors"
    proposals = ProposalParams(mode="fast", max_proposals=300)
    meta = CheckpointMeta("small", 64, "crop", proposals, DetectorConfig(score_threshold=0.3))
    save_checkpoint(path, build_model("small"), meta)
    assert read_meta(path) == meta
    # format 1 kept the settings in the training configuration
    old = {k: v for k, v in json.loads(json.dumps(meta.__dict__, default=vars)).items()}
    train = {"proposals": old.pop("proposals"), "detector": old.pop("detector")}
    old["extra"] = {"train": train}
    header = {"format": "dfsu-region-classifier", "format_version": "1", "meta": json.dumps(old)}
    save_file(load_file(str(path)), str(path), metadata=header)
    assert read_meta(path).proposals == proposals
    assert read_meta(path).detector.score_threshold == 0.3


# Headers and (key, shape) digests of checkpoints written by dfsu before its modules moved into
# core / paper / learned (the flat layout), one per pipeline.
_PROPOSALS = (
    '{"mode": "quality", "min_size_fraction": 0.01, "sigma": 0.8, "base_k": 150, "inc_k": 150,'
    ' "max_proposals": 2000, "min_box": 4}'
)
_DETECTOR = (
    '{"score_threshold": 0.3, "nms_iou": 0.3, "max_detections": 100, "batch": 256,'
    ' "shared_scale": 1.0}'
)
_CATEGORIES = json.dumps([c.name for c in CATEGORIES])
_FLAT_LAYOUT = {
    "small": (
        '{"backbone": "small", "crop_size": 32, "mode": "crop", "proposals": '
        + _PROPOSALS
        + ', "detector": '
        + _DETECTOR
        + ', "rcnn": null, "categories": '
        + _CATEGORIES
        + ', "round": 1, "extra": {}}',
        "815a21a38a09dad1",
    ),
    "rcnn": (
        '{"backbone": "efficientnet_lite0", "crop_size": 0, "mode": "rcnn", "proposals": '
        + _PROPOSALS
        + ', "detector": '
        + _DETECTOR
        + ', "rcnn": {"fpn_channels": 32, "anchor_sizes": [8, 16, 32, 64, 128], '
        '"anchor_scales": [1.0, 1.5], "aspect_ratios": [0.5, 1.0, 2.0], "box_head": 256, '
        '"roi_samples": 256, "min_size": 120, "max_size": 160, "train_sizes": [120], '
        '"rpn_train_proposals": 500, "rpn_proposals": 200, "roi_sampling": 1, '
        '"pretrained": false}, "categories": ' + _CATEGORIES + ', "round": 1, "extra": {}}',
        "032b2e5e9b15d451",
    ),
}


@pytest.mark.parametrize("kind", sorted(_FLAT_LAYOUT))
def test_checkpoints_written_before_the_layering_load_and_detect(kind, tmp_path):
    import hashlib

    from safetensors.torch import save

    from dfsu.core.detector import Detector
    from dfsu.learned.rcnn import RcnnParams, build_rcnn
    from dfsu.paper.models import build_model

    meta, digest = _FLAT_LAYOUT[kind]
    torch.manual_seed(0)
    if kind == "small":
        model = build_model("small", 32, pretrained=False)
    else:
        model = build_rcnn(RcnnParams.from_dict(json.loads(meta)["rcnn"]))
    state = model.state_dict()
    rows = sorted((k, tuple(v.shape)) for k, v in state.items())
    assert hashlib.sha256(json.dumps(rows).encode()).hexdigest()[:16] == digest  # same tensors
    header = {"format": "dfsu-region-classifier", "format_version": "2", "meta": meta}
    path = tmp_path / "old.safetensors"
    path.write_bytes(save({k: v.contiguous() for k, v in state.items()}, metadata=header))
    detector = Detector.from_checkpoint(path)
    assert detector.mode == ("crop" if kind == "small" else "rcnn")
    assert detector.config.score_threshold == 0.3
    image = np.random.default_rng(0).integers(0, 255, (60, 80, 3), dtype=np.uint8)
    det = detector(image, proposals=np.array([[0, 0, 40, 30], [10, 10, 70, 50]], np.float32))
    assert len(det.boxes) == len(det.labels) == len(det.scores)
