"""kitchen-sim demos: the scripted skills' successful episodes as a LeRobot dataset, read
back by LeRobot's own loader. LeRobot pins an older torch than the detector's, so these run
in its own environment (`make test` runs them with `.venv-lerobot/bin/pytest`)."""

import importlib.util
import json

import numpy as np
import pytest

from kitchen_sim import demos
from kitchen_sim.cli import main
from kitchen_sim.demos import PROGRESS, REPO_ID, DemoConfig, record_demos

HAS_LEROBOT = importlib.util.find_spec("lerobot") is not None
needs_lerobot = pytest.mark.skipif(not HAS_LEROBOT, reason="LeRobot's environment runs these")


@needs_lerobot
def test_recorded_demos_resume_and_load_with_lerobots_loader(tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = tmp_path / "demos"
    argv = ["demos", "--task", "act", "--family", "drawer", "--seed", "101",
            "--episodes", "2", "--out", str(out)]  # fmt: skip
    episode, tried = demos._episode, []

    def stopped_at_the_second(env, seed, noise):
        if tried:
            raise KeyboardInterrupt
        tried.append(seed)
        return episode(env, seed, noise)

    monkeypatch.setattr(demos, "_episode", stopped_at_the_second)
    assert main(argv) == 130  # Ctrl-C during the second episode
    stopped = json.loads((out / PROGRESS).read_text())
    assert stopped["seeds"] == [101] and not stopped["complete"]
    monkeypatch.setattr(demos, "_episode", episode)
    assert main(argv) == 0
    record = json.loads((out / PROGRESS).read_text())
    assert record["seeds"][0] == 101 and len(record["seeds"]) == 2 and record["complete"]
    more = [*argv[:-3], "3", "--out", str(out)]  # asking for one more: not complete until then
    monkeypatch.setattr(demos, "_episode", stopped_at_the_second)
    assert main(more) == 130
    assert not json.loads((out / PROGRESS).read_text())["complete"]

    dataset = LeRobotDataset(REPO_ID, root=out)
    assert dataset.num_episodes == 2 and dataset.fps == 50
    frame = dataset[0]
    assert tuple(frame["observation.images.head"].shape) == (3, 128, 128)  # the benchmark's
    assert tuple(frame["action"].shape) == (5,) and tuple(frame["observation.state"].shape) == (19,)
    seen = frame["observation.environment_state"].numpy()  # the target's point, box, offset
    assert seen.shape == (10,) and 0.3 < np.linalg.norm(seen[:3]) < 1.5 and seen[3] < seen[5]
    tip = frame["observation.state"].numpy()[14:17]
    assert np.allclose(seen[7:], seen[:3] - tip, atol=1e-5)
    assert "drawer" in frame["task"] or "open" in frame["task"]
    ends = dataset.meta.episodes["dataset_to_index"]
    for episode, end in enumerate(ends):  # each episode ends in its success, and only there
        success = [bool(dataset[i]["next.success"]) for i in range(end - 3, end)]
        assert success == [False, False, True], (episode, success)
    image = frame["observation.images.head"].numpy()
    assert image.std() > 0.01  # a real render, not a blank


@needs_lerobot
def test_a_resumed_run_asking_for_other_demos_is_refused(tmp_path, capsys):
    out = tmp_path / "demos"
    record_demos(out, DemoConfig(1, 101, "drawer"), progress=False)
    capsys.readouterr()  # LeRobot's own progress bars
    assert main(["demos", "--family", "door", "--seed", "101", "--episodes", "2",
                 "--out", str(out)]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "holds demos recorded with" in err and len(err.strip().splitlines()) == 1
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert main(["demos", "--episodes", "1", "--out", str(other)]) == 2
    assert "not a demos folder" in capsys.readouterr().err


def test_dart_demonstrations_record_the_skills_actions_and_send_them_with_noise():
    from kitchen_sim.envs import KitchenActEnv
    from kitchen_sim.policies import run_episode

    env = KitchenActEnv(image=False, family="drawer", **demos.ENV_SETTINGS)

    def recorded(noise, seed=101):
        recorder, sent = demos._Recorder(noise, seed), []
        act = recorder.act
        recorder.act = lambda obs: sent.append(act(obs)) or sent[-1]
        run_episode(env, recorder, seed)
        return np.array([f["action"] for f in recorder.frames]), np.array(sent)

    clean, sent = recorded(0.0)
    assert np.array_equal(clean, sent)  # no noise: what is recorded is what is sent
    asked, sent = recorded(0.3)
    assert np.array_equal(asked[:, -1], sent[:, -1])  # the grip as the skill asks
    assert np.abs(sent).max() <= 1.0  # in the action's box
    inside = np.abs(asked[:, :-1]) < 0.5  # where clipping takes nothing off
    assert 0.2 < np.std((sent - asked)[:, :-1][inside]) < 0.4
    assert np.array_equal(recorded(0.3)[0], asked)  # the same seed, the same demonstration
    assert len(asked) != len(clean) or not np.array_equal(asked, clean)  # the skill corrects
    env.close()


@pytest.mark.skipif(HAS_LEROBOT, reason="the main environment's check: LeRobot not installed")
def test_without_lerobot_demos_say_how_to_install_it(tmp_path, capsys):
    assert main(["demos", "--episodes", "1", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert "pip install -e '.[lerobot]'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "d").exists()


@needs_lerobot
def test_a_policy_lerobots_trainer_learns_from_demos_runs_on_the_benchmark(tmp_path, capsys):
    import subprocess
    import sys
    from pathlib import Path

    demos_dir, train = tmp_path / "demos", tmp_path / "train"
    record_demos(demos_dir, DemoConfig(2, 101, "drawer", images=False), progress=False)
    trainer = Path(sys.executable).with_name("lerobot-train")
    norm = '{"STATE": "MEAN_STD", "ENV": "MEAN_STD", "ACTION": "MEAN_STD"}'
    subprocess.run(
        [str(trainer), f"--dataset.repo_id={REPO_ID}", f"--dataset.root={demos_dir}",
         "--policy.type=act", "--policy.device=cpu", "--policy.push_to_hub=false",
         "--policy.chunk_size=10", "--policy.n_action_steps=5", "--policy.dim_model=32",
         "--policy.dim_feedforward=64", "--policy.n_heads=2", "--policy.n_encoder_layers=1",
         "--policy.n_vae_encoder_layers=1", f"--policy.normalization_mapping={norm}",
         "--batch_size=8", "--steps=4", "--save_freq=4", "--num_workers=0",
         "--wandb.enable=false", f"--output_dir={train}"],
        check=True, capture_output=True,
    )  # fmt: skip
    out = tmp_path / "learned.json"
    argv = ["benchmark", "act", "--lerobot-policy", str(train), "--task", "act-drawer",
            "--episodes", "1", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(out.read_text())
    assert result["policy_args"] == {"path": str(train)} and result["privileged"] is False
    episode = result["episodes"][0]
    assert episode["task"] == "act-drawer" and 0 < episode["steps"] <= 250
    policy = demos.LeRobotPolicy(train)  # the saved normalisation, the recorded features
    assert not policy.images and "| train |" in capsys.readouterr().out
