"""Demonstrations for learning from them: the scripted skills' successful `KitchenAct-v1`
episodes as a LeRobot dataset, observed as the benchmark's acting tasks observe them, with
what a robot has: Baxter's own state, the seen target's point and box, and (unless
`images=False`) the head camera's frames; never the simulator's state. A policy that LeRobot's
trainer (`lerobot-train`) learns from them runs on the benchmark through `LeRobotPolicy`.

LeRobot (`pip install -e '.[lerobot]'`) pins an older torch than the detector's, so it goes
in an environment of its own (`make lerobot`: `.venv-lerobot`); nothing else here needs it.
The dataset is written one episode at a time, each finalised on disk before the next
begins, with `demos.json` beside it recording which seeds have been written: a run that is
stopped resumes where it stopped, and `demos.json` says `complete` only at the end.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path
from typing import Any

import numpy as np

from kitchen_sim.benchmark import ACT_OBSERVATION
from kitchen_sim.dataset import write_json
from kitchen_sim.policies import run_episode
from kitchen_sim.skills import SkillPolicy

PROGRESS = "demos.json"
REPO_ID = "local/kitchen-act"  # LeRobot's dataset name; the data live in the folder only
# the observation, in order: (key, size); Baxter's own state (joints, the tip in its base
# frame, the wrist's roll, the fingers' opening) ...
STATE = (
    ("joint_pos", 7),
    ("joint_vel", 7),
    ("gripper_pos", 3),
    ("roll", 1),
    ("gripper", 1),
)
# ... and what it sees of the target (LeRobot's environment state), with the seen point's
# offset from the tip (which a grasp needs to within a centimetre or two: given, so that a
# policy need not learn the difference of two inputs)
SEEN = (("target_point", 3), ("target_box", 4))
OFFSET = ("target_offset", 3)
ACTION = ("x", "y", "z", "roll", "grip")  # with "ee" control
MAX_TRIES = 20  # seeds per asked episode before giving up (the skills succeed in 80-100%)
# the environment's settings beside the image: the benchmark's acting tasks'
ENV_SETTINGS: dict[str, Any] = {
    k: v for k, v in ACT_OBSERVATION.items() if k not in ("image", "image_size")
}


@dataclasses.dataclass(frozen=True)
class DemoConfig:
    """What a demonstration set is recorded from; a resumed run must ask for the same."""

    episodes: int
    seed: int = 0
    family: str | None = None
    width: int = ACT_OBSERVATION["image_size"][0]  # the benchmark's: the same boxes' pixels
    height: int = ACT_OBSERVATION["image_size"][1]
    images: bool = True
    noise: float = 0.0  # DART: the arm's and wrist's actions sent with this much noise


def _names(keys: tuple[tuple[str, int], ...]) -> list[str]:
    return [f"{key}{i}" if n > 1 else key for key, n in keys for i in range(n)]


def features(config: DemoConfig) -> dict[str, dict[str, Any]]:
    """The LeRobot features of every frame."""
    state, seen = _names(STATE), _names((*SEEN, OFFSET))
    images = {
        "observation.images.head": {
            "dtype": "image",
            "shape": (config.height, config.width, 3),
            "names": ["height", "width", "channel"],
        }
    }
    return {
        **(images if config.images else {}),
        "observation.state": {"dtype": "float32", "shape": (len(state),), "names": state},
        "observation.environment_state": {"dtype": "float32", "shape": (len(seen),), "names": seen},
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


def observed(obs: dict[str, Any]) -> dict[str, np.ndarray]:
    """A benchmark observation's LeRobot features (images aside)."""

    def join(keys: tuple[tuple[str, int], ...]) -> np.ndarray:
        return np.concatenate([np.asarray(obs[key], np.float32).ravel() for key, _ in keys])

    offset = np.asarray(obs["target_point"], np.float32) - np.asarray(
        obs["gripper_pos"], np.float32
    )
    return {
        "observation.state": join(STATE),
        "observation.environment_state": np.concatenate([join(SEEN), offset]),
    }


class _Recorder:
    """The scripted skill (`SkillPolicy`), keeping what it saw and asked for at each step.

    With `noise`, the arm's and wrist's parts of what it asks for go to the environment
    with Gaussian noise of that standard deviation (in the action's units, clipped to its
    box) while the skill's own action is what is recorded: DART (Laskey et al., 2017), the
    demonstrations then show how the skill comes back from where a learner's errors take
    it, not only its own path. The noise is drawn from `seed`: the same seed, the same
    demonstration."""

    def __init__(self, noise: float = 0.0, seed: int = 0) -> None:
        self.skill = SkillPolicy()
        self.frames: list[dict[str, Any]] = []
        self.noise = noise
        self.rng = np.random.default_rng([seed, 0xDA])

    def reset(self, env: Any, obs: dict[str, Any]) -> None:
        self.frames = []
        self.skill.reset(env, obs)
        # the skill acts on the episode's first target: a demonstration where the target
        # seen is another of its category would teach to act on what is not seen
        self.seen_is_acted_on = bool(np.allclose(obs["target_box"], env.targets[0].bbox))

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        action = np.asarray(self.skill.act(obs), np.float32)
        frame = {**observed(obs), "action": action}
        if "image" in obs:
            frame["observation.images.head"] = obs["image"]
        self.frames.append(frame)
        if not self.noise:
            return action
        sent = action.copy()
        sent[:-1] += self.rng.normal(0.0, self.noise, len(action) - 1)  # not the grip
        return np.clip(sent, -1.0, 1.0)


def _episode(
    env: Any, seed: int, noise: float = 0.0
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """One episode of the scripted skill from `seed` (with `noise`: `_Recorder`): its
    frames (success, which ends an episode, after the last one only) and `run_episode`'s
    result, a success only where the skill acted on the target seen."""
    recorder = _Recorder(noise, seed)
    result = run_episode(env, recorder, seed)
    result["success"] = result["success"] and recorder.seen_is_acted_on
    last = len(recorder.frames) - 1
    for i, frame in enumerate(recorder.frames):
        frame["next.success"] = np.array([result["success"] and i == last])
    return recorder.frames, result


def record_demos(out: Path, config: DemoConfig, progress: bool = True) -> dict[str, Any]:
    """Record `config.episodes` successful scripted-skill episodes of `KitchenAct-v1` (seeds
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
    env = KitchenActEnv(
        image=config.images, image_size=(config.width, config.height), family=config.family,
        **ENV_SETTINGS,
    )  # fmt: skip
    bar = tqdm(total=config.episodes, initial=len(record["seeds"]), disable=not progress,
               desc="demos", unit="episode")  # fmt: skip
    try:
        while len(record["seeds"]) < config.episodes:
            seed = record["next_seed"]
            frames, result = _episode(env, seed, config.noise)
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


# -- a policy LeRobot learned, on the benchmark -------------------------------------------
def pretrained_folder(path: Path, task: str | None = None) -> Path:
    """The saved policy in `path` for `task`: in `path/TASK` where that is a folder (one
    policy a task, as RoboCasa trains its BC baselines), else in `path` itself; either a
    `pretrained_model` folder or `lerobot-train`'s output folder (its last checkpoint's).
    `ValueError`, one line, where there is none."""
    path = Path(path)
    if task is not None and (path / task).is_dir():
        path = path / task
    for folder in (path, path / "pretrained_model", path / "checkpoints/last/pretrained_model"):
        if (folder / "config.json").is_file() and (folder / "model.safetensors").is_file():
            return folder
    where = f" for {task} (in {path / task} or {path} itself)" if task is not None else ""
    raise ValueError(
        f"{path}: no LeRobot policy{where}: config.json and model.safetensors, as "
        "lerobot-train saves under checkpoints/last/pretrained_model"
    )


class LeRobotPolicy:
    """A policy LeRobot's trainer learnt from these demonstrations (`path`, for `task`:
    `pretrained_folder`), on the benchmark's contract: it sees what the demonstrations
    recorded of each observation (`observed`, and the head camera's frames where it was
    trained on them), through the policy's own saved normalisation; never the environment."""

    def __init__(self, path: Path, task: str | None = None) -> None:
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        folder = pretrained_folder(path, task)  # a local folder: nothing is downloaded
        config = PreTrainedConfig.from_pretrained(folder, local_files_only=True)
        config.device = "cpu"
        policy_class = get_policy_class(config.type)
        self.policy = policy_class.from_pretrained(folder, config=config, local_files_only=True)
        self.policy.eval()
        self.pre, self.post = make_pre_post_processors(config, pretrained_path=str(folder))
        self.images = "observation.images.head" in config.input_features
        self.torch = torch

    def reset(self, observation: dict[str, Any], info: dict[str, Any]) -> None:
        self.policy.reset()

    def act(self, observation: dict[str, Any]) -> np.ndarray:
        torch = self.torch
        batch = {k: torch.from_numpy(v)[None] for k, v in observed(observation).items()}
        if self.images:
            image = torch.from_numpy(np.ascontiguousarray(observation["image"]))
            batch["observation.images.head"] = image.permute(2, 0, 1)[None].float() / 255.0
        with torch.inference_mode():
            action = self.post(self.policy.select_action(self.pre(batch)))
        return action[0].numpy().astype(np.float32)


def lerobot_policy(
    observation_space: Any, action_space: Any, task: str, path: str = ""
) -> LeRobotPolicy:
    """`kitchen-sim benchmark act --lerobot-policy DIR`'s factory: the task's policy in
    `path` (`pretrained_folder`), loaded once a worker (the benchmark asks for a policy an
    episode, and `reset` clears its action queue)."""
    return _loaded(path, task)


@functools.cache
def _loaded(path: str, task: str) -> LeRobotPolicy:
    return LeRobotPolicy(Path(path), task)
