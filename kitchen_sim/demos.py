"""Demonstrations for learning from them: the scripted skills' successful `KitchenAct-v0`
episodes (head-camera frames, state, action, success) as a LeRobot dataset.

LeRobot (`pip install -e '.[lerobot]'`) pins an older torch than the detector's, so it goes
in an environment of its own (`make lerobot`: `.venv-lerobot`); nothing else here needs it.
The dataset is written one episode at a time, each finalised on disk before the next
begins, with `demos.json` beside it recording which seeds have been written: a run that is
stopped resumes where it stopped, and `demos.json` says `complete` only at the end.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from kitchen_sim.dataset import write_json
from kitchen_sim.policies import run_episode
from kitchen_sim.skills import SkillPolicy

PROGRESS = "demos.json"
REPO_ID = "local/kitchen-act"  # LeRobot's dataset name; the data live in the folder only
# the observation's state, in order: (key, size)
STATE = (
    ("joint_pos", 7),
    ("joint_vel", 7),
    ("gripper_pos", 3),
    ("roll", 1),
    ("gripper", 1),
    ("progress", 1),
)
ACTION = ("x", "y", "z", "roll", "grip")  # with "ee" control
MAX_TRIES = 20  # seeds per asked episode before giving up (the skills succeed in 80-100%)


@dataclasses.dataclass(frozen=True)
class DemoConfig:
    """What a demonstration set is recorded from; a resumed run must ask for the same."""

    episodes: int
    seed: int = 0
    family: str | None = None
    width: int = 160
    height: int = 120


def features(config: DemoConfig) -> dict[str, dict[str, Any]]:
    """The LeRobot features of every frame."""
    names = [f"{key}{i}" if n > 1 else key for key, n in STATE for i in range(n)]
    return {
        "observation.images.head": {
            "dtype": "image",
            "shape": (config.height, config.width, 3),
            "names": ["height", "width", "channel"],
        },
        "observation.state": {"dtype": "float32", "shape": (len(names),), "names": names},
        "action": {"dtype": "float32", "shape": (len(ACTION),), "names": list(ACTION)},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
    }


def _lerobot() -> Any:
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError:
        raise ImportError(
            "recording demos needs LeRobot: pip install -e '.[lerobot]' in an environment of "
            "its own (LeRobot 0.4 pins torch < 2.11), e.g. make lerobot"
        ) from None
    return LeRobotDataset


def _state(obs: dict[str, Any]) -> np.ndarray:
    return np.concatenate([np.asarray(obs[key], np.float32).ravel() for key, _ in STATE])


class _Recorder:
    """The scripted skill (`SkillPolicy`), keeping what it saw and sent at each step."""

    def __init__(self) -> None:
        self.skill = SkillPolicy()
        self.frames: list[dict[str, Any]] = []

    def reset(self, env: Any, obs: dict[str, Any]) -> None:
        self.frames = []
        self.skill.reset(env, obs)

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        action = np.asarray(self.skill.act(obs), np.float32)
        self.frames.append(
            {"observation.images.head": obs["image"], "observation.state": _state(obs),
             "action": action}
        )  # fmt: skip
        return action


def _episode(env: Any, seed: int) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """One episode of the scripted skill from `seed`: its frames (success, which ends an
    episode, after the last one only) and `run_episode`'s result."""
    recorder = _Recorder()
    result = run_episode(env, recorder, seed)
    last = len(recorder.frames) - 1
    for i, frame in enumerate(recorder.frames):
        frame["next.success"] = np.array([result["success"] and i == last])
    return recorder.frames, result


def record_demos(out: Path, config: DemoConfig, progress: bool = True) -> dict[str, Any]:
    """Record `config.episodes` successful scripted-skill episodes of `KitchenAct-v0` (seeds
    from `config.seed` up; failed episodes are passed over) into the LeRobot dataset `out`,
    resuming a run that stopped. Returns `demos.json`'s record."""
    from tqdm import tqdm

    from kitchen_sim.envs import KitchenActEnv

    dataset_class = _lerobot()
    out = Path(out)
    record_path = out / PROGRESS
    asked = dataclasses.asdict(config)
    if record_path.exists():
        record = json.loads(record_path.read_text())
        if {**record["config"], "episodes": config.episodes} != asked:  # more may be asked
            raise ValueError(
                f"{out} holds demos recorded with {record['config']}, not {asked}: "
                "resume with the same options or record into a new folder"
            )
        record["config"], record["complete"] = asked, False
    elif out.exists() and any(out.iterdir()):
        raise ValueError(f"{out} exists and is not a demos folder (no {PROGRESS}): use a new one")
    else:
        record = {"config": asked, "seeds": [], "next_seed": config.seed, "complete": False}
    if record.get("pending") is not None:  # stopped between an episode's write and this file's
        written = dataset_class(REPO_ID, root=out).num_episodes
        if written == len(record["seeds"]) + 1:
            record["seeds"].append(record["pending"])
        record["pending"] = None
    if record["seeds"]:  # a resumed run: not complete until it ends
        write_json(record_path, record)
    env = KitchenActEnv(image=True, image_size=(config.width, config.height), family=config.family)
    bar = tqdm(total=config.episodes, initial=len(record["seeds"]), disable=not progress,
               desc="demos", unit="episode")  # fmt: skip
    try:
        while len(record["seeds"]) < config.episodes:
            seed = record["next_seed"]
            frames, result = _episode(env, seed)
            record["next_seed"] = seed + 1
            if result["success"]:
                if record["seeds"]:
                    dataset = dataset_class(REPO_ID, root=out)
                else:  # frames at the environment's control rate
                    fps = round(1.0 / (env.frame_skip * env.model.opt.timestep))
                    dataset = dataset_class.create(
                        REPO_ID, fps=fps, features=features(config), root=out,
                        robot_type="baxter", use_videos=False,
                    )  # fmt: skip
                task = f"{result['target']}: {result['part']}"
                for frame in frames:
                    dataset.add_frame({**frame, "task": task})
                record["pending"] = seed
                write_json(record_path, record)
                dataset.save_episode()
                dataset.finalize()
                record["seeds"].append(seed)
                record["pending"] = None
                bar.update(1)
            elif record["next_seed"] - config.seed >= MAX_TRIES * config.episodes:
                raise RuntimeError(
                    f"{len(record['seeds'])} of {config.episodes} scripted episodes succeeded "
                    f"in {MAX_TRIES * config.episodes} seeds from {config.seed}"
                )
            if record["seeds"]:  # the dataset's folder is LeRobot's to create
                write_json(record_path, record)
    finally:
        bar.close()
        env.close()
    record["complete"] = True
    write_json(record_path, record)
    return record
