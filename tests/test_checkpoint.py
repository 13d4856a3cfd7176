import pickle

import pytest
import torch

from dfsu.core.checkpoint import CheckpointError, CheckpointMeta, save_checkpoint
from dfsu.core.detector import load_checkpoint
from dfsu.paper.models import build_model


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
