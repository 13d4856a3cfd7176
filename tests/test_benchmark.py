"""The benchmark protocol (kitchen_sim.benchmark, dfsu.benchmark): splits whose bytes verify,
result files that carry their version, and the leaderboard built from them."""

import json
import shutil
from typing import ClassVar

import numpy as np
import pytest
from PIL import Image

from dfsu.cli import main as dfsu_main
from kitchen_sim import benchmark, dataset
from kitchen_sim.cli import main
from kitchen_sim.generate import GenerateConfig, generate
from kitchen_sim.render import FAST_RENDER

TINY = {"tiny": GenerateConfig("kitchen-test", 3, width=96, height=72, render=FAST_RENDER)}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "tiny"
    generate(out, TINY["tiny"], progress=False)
    return out, benchmark.record({"tiny": out}, TINY)


@pytest.fixture(scope="module")
def test_splits(tmp_path_factory):
    """The protocol's own test splits, generated here as a user's clone generates them."""
    root = tmp_path_factory.mktemp("protocol")
    splits = [arg for split in benchmark.TEST_SPLITS for arg in ("--split", split)]
    assert main(["benchmark", "generate", "--out", str(root), *splits, "--quiet"]) == 0
    assert sorted(p.name for p in root.iterdir()) == sorted(benchmark.TEST_SPLITS)
    return root


def test_a_split_verifies_and_a_changed_image_or_label_is_named(tiny, tmp_path):
    folder, book = tiny
    assert book["version"] == benchmark.VERSION and book["made_with"]["renderer"]
    assert benchmark.verify(folder, book, TINY).identical
    copy = tmp_path / "tiny"
    shutil.copytree(folder, copy)
    png = copy / "images" / "000001.png"
    pixels = np.asarray(Image.open(png)).copy()
    pixels[0, 0, 0] ^= 1  # one bit of one pixel
    Image.fromarray(pixels).save(png)
    coco = json.loads((copy / "annotations.json").read_text())
    coco["annotations"][-1]["bbox"][0] += 1  # one box of the last image
    last = coco["images"][-1]["file_name"]
    (copy / "annotations.json").write_text(json.dumps(coco))
    verdict = benchmark.verify(copy, book, TINY)
    assert not verdict.identical
    assert verdict.pixels_differ == ["images/000001.png"] and verdict.labels_differ == [last]
    assert "images/000001.png" in "\n".join(verdict.lines())


def test_a_changed_sampler_fails_verify_naming_the_images_it_moved(tiny, tmp_path, monkeypatch):
    _, book = tiny
    seed = dataset.Split.scene_seed
    # a sampler that draws image 2's scene from another seed
    monkeypatch.setattr(dataset.Split, "scene_seed", lambda s, b, i: seed(s, b, i) + (i == 2))
    again = tmp_path / "again"
    generate(again, TINY["tiny"], progress=False)
    verdict = benchmark.verify(again, book, TINY)
    assert verdict.pixels_differ == verdict.labels_differ == ["images/000002.png"]


def test_the_recorded_protocol_covers_every_split_and_a_fresh_kitchen_test_is_its_bytes(
    test_splits, capsys
):
    book = benchmark.recorded()
    assert book["version"] == benchmark.VERSION
    assert set(book["splits"]) == set(benchmark.DETECTION_SPLITS)
    for name, config in benchmark.DETECTION_SPLITS.items():
        assert len(book["splits"][name]["images"]) == config.num_images, name
    # the larger training set begins with the smaller one's images
    small, large = book["splits"]["train"]["images"], book["splits"]["train-large"]["images"]
    assert all(large[f] == d for f, d in small.items())
    here = benchmark.made_with()
    if (here["mujoco"], here["renderer"]) != (
        book["made_with"]["mujoco"],
        book["made_with"]["renderer"],
    ):
        pytest.skip(f"bytes recorded with {book['made_with']}, here {here}")
    assert main(["verify", str(test_splits)]) == 0
    out = capsys.readouterr().out
    assert f"kitchen-test: identical to benchmark {benchmark.VERSION} (40 images)" in out


def test_verify_refuses_what_is_no_benchmark_split_in_one_line(tiny, tmp_path, capsys):
    folder, _ = tiny
    assert main(["verify", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"none of benchmark {benchmark.VERSION}'s splits" in err[0]
    assert main(["verify", str(tmp_path)]) == 2
    assert "holds no benchmark split" in capsys.readouterr().err


def _perfect_detections(root, out):
    """Every true box of each test split as a detection of score 1 (COCO results)."""
    out.mkdir()
    for split in benchmark.TEST_SPLITS:
        coco = dataset.read_annotations(root / split)
        rows = [
            {
                "image_id": a["image_id"],
                "category_id": a["category_id"],
                "bbox": a["bbox"],
                "score": 1.0,
            }
            for a in coco["annotations"]
        ]
        (out / f"{split}.json").write_text(json.dumps(rows))
    return out


def test_outside_detections_score_over_every_test_split_into_a_versioned_result(
    test_splits, tmp_path, capsys
):
    detections = _perfect_detections(test_splits, tmp_path / "perfect")
    result_path = tmp_path / "results" / "truth.json"
    args = ["benchmark", "detect", "--detections", str(detections), "--data", str(test_splits)]
    assert dfsu_main([*args, "--name", "truth", "--out", str(result_path)]) == 0
    assert "| truth | 1.000 | 1.000 | 1.000 | 1.000 |" in capsys.readouterr().out
    result = benchmark.read_result(result_path)
    assert result["protocol_version"] == benchmark.VERSION and result["track"] == "detect"
    assert set(result["versions"]) >= {"mujoco", "torch", "python", "dfsu-kitchen"}
    assert result["machine"]["kernels"] in ("DEFAULT", "AVX2", "AVX512", "NEON", "SVE256")
    assert result["privileged"] is False and result["commit"]
    for split in benchmark.TEST_SPLITS:
        m = result["metrics"][split]
        assert m["images"] == 40 and m["f1"] == 1.0 and m["ap50"] == pytest.approx(1.0)
        assert (tmp_path / "results" / "truth" / split / "metrics.json").is_file()
    # the table of that one result file, and results of another version refused
    assert main(["benchmark", "table", str(result_path.parent)]) == 0
    assert "| truth |" in capsys.readouterr().out
    old = tmp_path / "old.json"
    old.write_text(json.dumps({**result, "protocol_version": "1.1"}))  # splits of other bytes
    assert main(["benchmark", "table", str(result_path), str(old)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a detect result of protocol '1.1'" in err[0], err
    assert benchmark.comparable("act") == ("1.1", "1.2", "1.3")  # acting as it was in 1.1


def test_missing_or_malformed_detections_are_refused_in_one_line(test_splits, tmp_path, capsys):
    base = ["benchmark", "detect", "--data", str(test_splits), "--out", str(tmp_path / "r.json")]
    (tmp_path / "empty").mkdir()
    assert dfsu_main([*base, "--detections", str(tmp_path / "empty")]) == 2
    assert "expected one COCO results file per split" in capsys.readouterr().err
    bad = tmp_path / "bad"
    bad.mkdir()
    for split in benchmark.TEST_SPLITS:
        (bad / f"{split}.json").write_text('[{"image_id": 1}]')
    assert dfsu_main([*base, "--detections", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected a COCO results list" in err[0]


def test_the_leaderboard_page_is_its_committed_result_files():
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    results = sorted((root / "benchmarks" / "leaderboard").glob("*.json"))
    assert results, "no committed result files"
    rows = [benchmark.read_result(p) for p in results]
    page = (root / "docs" / "leaderboard.md").read_text()
    for track in benchmark.TRACKS:  # each track's table, as `kitchen-sim benchmark table` prints it
        table = benchmark.leaderboard([r for r in rows if r["track"] == track])
        assert table.strip() and table in page, f"docs/leaderboard.md: rebuild the {track} table"


class _Watcher:
    """An outside policy: zero actions, and it counts what it was handed."""

    seen: ClassVar[list] = []
    stop_after: ClassVar[int | None] = None

    def __init__(self, observation_space, action_space, task):
        self.space, self.task = action_space, task

    def reset(self, observation, info):  # no env: the contract's two arguments
        if _Watcher.stop_after is not None and len(_Watcher.seen) >= _Watcher.stop_after:
            raise KeyboardInterrupt
        _Watcher.seen.append((self.task, sorted(observation), sorted(info)))

    def act(self, observation):
        return np.zeros(self.space.shape, self.space.dtype)


def watcher(observation_space, action_space, task):
    return _Watcher(observation_space, action_space, task)


def test_a_policy_from_module_factory_runs_the_fixed_episodes_and_resumes(tmp_path, monkeypatch):
    monkeypatch.setattr(_Watcher, "seen", [])
    monkeypatch.setattr(_Watcher, "stop_after", 1)
    out = tmp_path / "watcher.json"
    spec = f"{__name__}:watcher"
    kw = {"tasks": ("reach",), "episodes": 2, "progress": False}
    with pytest.raises(KeyboardInterrupt):  # stopped in the second episode
        benchmark.run_act(spec, out, "watcher", **kw)
    parts = sorted(p.name for p in (tmp_path / "watcher.json.parts").glob("reach-*.json"))
    assert parts == [f"reach-{benchmark.TASKS['reach'].seeds[0]}.json"] and not out.exists()
    monkeypatch.setattr(_Watcher, "stop_after", None)
    result = benchmark.run_act(spec, out, "watcher", **kw)  # the first episode is kept
    assert len(_Watcher.seen) == 2 and _Watcher.seen[0][0] == "reach"
    assert "image" in _Watcher.seen[0][1] and _Watcher.seen[0][2] == ["target", "task"]
    assert [e["seed"] for e in result["episodes"]] == benchmark.TASKS["reach"].seeds[:2]
    assert result["privileged"] is False and result["complete"] is False
    assert set(result["metrics"]) == {"reach", "all"}
    assert result["protocol_version"] == benchmark.VERSION
    assert not (tmp_path / "watcher.json.parts").exists()
    assert benchmark.read_result(out)["metrics"]["reach"]["episodes"] == 2
    with pytest.raises(ValueError, match="another configuration"):
        (tmp_path / "watcher.json.parts").mkdir()
        benchmark.dataset.write_json(tmp_path / "watcher.json.parts" / "config.json", {})
        benchmark.run_act(spec, out, "watcher", **kw)


def test_a_policy_from_a_file_takes_its_arguments_from_the_command_line(tmp_path, capsys):
    (tmp_path / "mine.py").write_text(
        "import numpy as np\n"
        "class Still:\n"
        "    def __init__(self, space, speed):\n"
        "        self.action = np.full(space.shape, float(speed), space.dtype)\n"
        "    def reset(self, observation, info):\n"
        "        pass\n"
        "    def act(self, observation):\n"
        "        return self.action\n"
        "def make(observation_space, action_space, task, speed):\n"
        "    return Still(action_space, speed)\n"
    )
    out = tmp_path / "mine.json"
    args = ["benchmark", "act", "--policy", f"{tmp_path / 'mine.py'}:make", "--task", "reach"]
    assert main([*args, "--policy-arg", "speed=0", "--episodes", "1", "--out", str(out)]) == 0
    result = benchmark.read_result(out)
    assert result["policy_args"] == {"speed": "0"} and result["episodes"][0]["steps"] == 150


def test_the_acting_tasks_observe_baxters_sensors_and_the_seen_target_only():
    import gymnasium as gym

    t = benchmark.TASKS["act-drawer"]
    env = gym.make(t.env_id, **t.kwargs)
    obs, _ = env.reset(seed=t.seeds[0])
    assert set(obs) == {
        "image", "joint_pos", "joint_vel", "gripper_pos", "roll", "gripper",  # Baxter's own
        "target_category", "detections", "target_point", "target_box",  # what it sees
    }  # fmt: skip
    inner = env.unwrapped
    box = obs["target_box"]
    assert any(np.allclose(box, d) for d in inner.detections.boxes)  # one of the seen boxes
    true = inner.to_frame(inner.closest_target_point()[1])  # base frame, as the observation
    assert np.linalg.norm(obs["target_point"] - true) < 0.15  # the depth's point on that part
    moved, *_ = env.step(np.array([1, 0, 0, 0, 0], np.float32))
    assert np.array_equal(moved["target_point"], obs["target_point"])  # fixed at reset
    env.close()


def _first_episode(out, factory, task, **kw):
    """The result of `kitchen_sim.benchmark:FACTORY` on `task`'s first episode."""
    spec = f"kitchen_sim.benchmark:{factory}"
    return benchmark.run_act(spec, out, factory, tasks=(task,), episodes=1, progress=False, **kw)


def test_the_scripted_baseline_is_privileged_and_handed_the_environment(tmp_path):
    result = _first_episode(tmp_path / "scripted.json", "scripted_policy", "act-drawer")
    assert result["privileged"] is True
    assert result["episodes"][0]["success_once"] is True  # drawers: 100% from true positions


def test_acting_on_the_detections_motion_is_no_privilege(tmp_path):
    """`detection_policy` with `motion=predicted` is handed a `RobotView`, not the
    environment: its acting result is not privileged (the true boxes' motion feeds it)."""
    result = _first_episode(
        tmp_path / "seen.json",
        "detection_policy",
        "act-drawer",
        policy_args={"motion": "predicted"},
    )
    assert result["privileged"] is False and result["policy_args"] == {"motion": "predicted"}
    assert result["episodes"][0]["success_once"] is True
    with pytest.raises(ValueError, match="motion 'guessed'"):
        benchmark.detection_policy(None, None, "act-drawer", motion="guessed")


class _Blind:
    """A detector that sees nothing, and keeps what it was shown."""

    def __init__(self):
        self.images = []

    def __call__(self, image):
        from kitchen_sim.detections import Detections

        self.images.append(image.shape)
        return Detections.empty()


def test_a_detector_feeds_the_episodes_in_place_of_the_true_boxes(tmp_path):
    blind = _Blind()
    result = _first_episode(
        tmp_path / "blind.json",
        "detection_policy",
        "reach",
        detector=lambda: blind,
        detections="nothing seen",
    )
    assert blind.images == [(128, 128, 3)]  # the head's view at reset, at the task's size
    (episode,) = result["episodes"]
    assert episode["steps"] == 150 and not episode["success_once"]  # nothing seen: it holds
    assert result["detections"] == "nothing seen" and result["privileged"] is True
    # the same policy and episode from the true boxes
    seen = _first_episode(tmp_path / "true.json", "detection_policy", "reach")
    assert seen["episodes"][0]["success_once"] and seen["detections"] == benchmark.TRUE_BOXES


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--policy", "no_such_module:make"], "cannot import 'no_such_module'"),
        (["--policy", "kitchen_sim.benchmark"], "expected MODULE:FACTORY"),
        (["--policy", "kitchen_sim.benchmark:nothing"], "has no callable 'nothing'"),
        (
            ["--policy", "kitchen_sim.benchmark:random_policy", "--task", "fly"],
            "unknown task 'fly'",
        ),
        (["--lerobot-policy", "no/such/folder"], "no LeRobot policy for reach"),
        (
            ["--lerobot-policy", "no/such/folder", "--task", "act-door"],
            "no LeRobot policy for act-door (in no/such/folder/act-door",
        ),
        (["--lerobot-policy", "no/such/folder", "--task", "fly"], "unknown task 'fly'"),
        (["--lerobot-policy", "d", "--policy-arg", "a=b"], "--policy-arg goes with --policy"),
        (["--policy", "no/such.py:make"], "no Python file no/such.py"),
        (["--policy", "kitchen_sim.benchmark:random_policy", "--policy-arg", "x"], "KEY=VALUE"),
        (
            ["--policy", "kitchen_sim.benchmark:random_policy", "--policy-arg", "x=1"],
            "unexpected keyword argument 'x'",
        ),
    ],
)
def test_a_bad_policy_or_task_is_refused_in_one_line(args, message, tmp_path, capsys):
    assert main(["benchmark", "act", *args, "--out", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_a_checkpoint_scores_over_the_test_splits_and_real_photo_sets(
    test_splits, tiny_dataset, as_foreign, tmp_path, capsys
):
    from dfsu.core.data import load_detection_data
    from dfsu.learned.rcnn import RcnnParams, RcnnTrainConfig, train_rcnn

    config = RcnnTrainConfig(
        epochs=1, val_images=0, params=RcnnParams(fpn_channels=16, min_size=120, max_size=160)
    )
    checkpoint = train_rcnn(load_detection_data(tiny_dataset), tmp_path / "run", config)
    photos = as_foreign(tiny_dataset, tmp_path / "photos")
    out = tmp_path / "tiny.json"
    args = ["benchmark", "detect", "--checkpoint", str(checkpoint), "--data", str(test_splits)]
    photo_map = ["--photos", str(photos), "--category-map", "bar handle=wrap_grasp_open"]
    more = [*photo_map, "--out", str(out)]
    assert dfsu_main([*args, *more]) == 0
    assert "| run |" in capsys.readouterr().out  # named after the run's folder
    result = benchmark.read_result(out)
    assert set(result["metrics"]) == {*benchmark.TEST_SPLITS, "photos:photos"}
    assert result["metrics"]["photos:photos"]["images"] == 8
    assert result["metrics"]["kitchen-test"]["seconds_per_image"] > 0
    assert result["detector"] == {"checkpoint": str(checkpoint)}
    act = ["benchmark", "act", "--checkpoint", str(checkpoint), "--task", "act-drawer"]
    assert dfsu_main([*act, "--episodes", "1", "--quiet", "--out", str(tmp_path / "a.json")]) == 0
    acted = benchmark.read_result(tmp_path / "a.json")
    assert acted["track"] == "act" and acted["privileged"] is True  # the skills read joints
    # in its ONNX graph: the acting loop's default runtime, auto, where the extra is installed
    assert acted["detections"].startswith(f"dfsu checkpoint {checkpoint} (onnx")
    assert acted["metrics"]["act-drawer"]["episodes"] == 1
    capsys.readouterr()
    assert dfsu_main(["benchmark", "act", "--checkpoint", str(tmp_path / "none.safetensors")]) == 2
    assert "no checkpoint at" in capsys.readouterr().err
    assert dfsu_main([*args, "--photos", str(photos)]) == 2  # photos without a map
    assert "go with a checkpoint and a --category-map" in capsys.readouterr().err
