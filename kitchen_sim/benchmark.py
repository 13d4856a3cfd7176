"""DFSU-Kitchen's benchmark protocol, version 1.3: what a reported figure was measured on.

The detection track's splits (`DETECTION_SPLITS`) are `GenerateConfig`s: a fresh clone
generates them (`kitchen-sim benchmark generate`), and `kitchen-sim verify` compares what it
made with the digests recorded in `benchmark-1.3.json` beside this module, per image
(decoded pixels; the image's COCO record and annotations), naming the images that differ.
The digests were recorded with the MuJoCo version and OpenGL renderer the file names: other
versions may draw other pixels. The acting track's tasks (`TASKS`) fix each task's
environment, settings and evaluation episodes. Any change that could move a result is a
new protocol version, as Gymnasium bumps an environment's `-vN` (docs/benchmark.md); a
track's results compare across the versions that left it unchanged (`TRACK_SINCE`).
"""

from __future__ import annotations

import hashlib
import json
import platform
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from inspect import signature
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from kitchen_sim import dataset
from kitchen_sim.envs.act import FAMILIES
from kitchen_sim.generate import GenerateConfig

VERSIONS = ("1.0", "1.1", "1.2", "1.3")
VERSION = VERSIONS[-1]
# the first version whose results of each track compare with this one's: since then the
# track's splits or episodes, what it observes and how it is scored have not changed
TRACK_SINCE = {"detect": "1.2", "act": "1.1"}
CHECKSUMS = Path(__file__).with_name(f"benchmark-{VERSION}.json")
WIDTH, HEIGHT = 320, 240


def _split(split: str, images: int, seed: int = 0) -> GenerateConfig:
    return GenerateConfig(split, images, seed=seed, width=WIDTH, height=HEIGHT)


# the reproduction's quick splits (dfsu reproduce --preset quick), a larger training set
# whose first 150 images are `train`'s, and a validation set of kitchen-train's next base seed
DETECTION_SPLITS: dict[str, GenerateConfig] = {
    "train": _split("kitchen-train", 150),
    "train-large": _split("kitchen-train", 540),
    "val": _split("kitchen-train", 40, seed=1),
    "kitchen-test": _split("kitchen-test", 40),
    "indoor-test": _split("indoor-test", 40),
}
TEST_SPLITS = ("kitchen-test", "indoor-test")

# Evaluation episodes are seeded from here on; no development run used these seeds.
FIRST_EPISODE_SEED = 7_000_000
EPISODES = 50  # a task, as RoboCasa's and LIBERO's
TRUE_BOXES = "true boxes"  # what feeds the tasks' detections unless a detector does


@dataclass(frozen=True)
class Task:
    """One acting task: its environment, settings and fixed evaluation episodes."""

    name: str
    env_id: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    index: int = 0  # its block of seeds: FIRST_EPISODE_SEED + 1000 * index + episode

    @property
    def seeds(self) -> list[int]:
        first = FIRST_EPISODE_SEED + 1000 * self.index
        return list(range(first, first + EPISODES))

    def to_dict(self) -> dict[str, Any]:
        return {"env_id": self.env_id, "kwargs": self.kwargs, "seeds": self.seeds}


# What every task observes (true boxes feed it): the head camera's RGB, positions in Baxter's
# base frame (so that what is learnt carries from one kitchen's layout to the next) and the
# target as Baxter sees it (the best reachable box of its category, lifted by the head's
# depth); the acting tasks leave out the target joint's `progress`, the simulator's state.
# The head's view (labels, boxes, lifting) is drawn at the image's 128x128 and the image as
# exactly as that view: the -v0 environments' episodes and pixels, which 1.1 and 1.2 had.
OBSERVATION: dict[str, Any] = {
    "image_size": [128, 128],
    "view_size": [128, 128],
    "observation_render": "exact",
    "image": True,
    "depth": False,
    "frame": "base",
    "seen_target": True,
}
ACT_OBSERVATION: dict[str, Any] = {**OBSERVATION, "observe_progress": False}
TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task("reach", "KitchenReach-v1", {**OBSERVATION, "max_steps": 150}, 0),
        Task("find", "KitchenFind-v1", {**OBSERVATION}, 1),
        *(
            Task(f"act-{family}", "KitchenAct-v1", {**ACT_OBSERVATION, "family": family}, 2 + i)
            for i, family in enumerate(FAMILIES)
        ),
    )
}


def protocol() -> dict[str, Any]:
    """The whole protocol as JSON holds it (what a result file refers to by version)."""
    return {
        "version": VERSION,
        "results_since": TRACK_SINCE,
        "detection": {
            "image_size": [WIDTH, HEIGHT],
            "splits": {name: c.to_dict() for name, c in DETECTION_SPLITS.items()},
            "test_splits": list(TEST_SPLITS),
            "match": "IoU > 0.5 with the right category",
        },
        "acting": {
            "tasks": {name: t.to_dict() for name, t in TASKS.items()},
            "success": ["success_once", "success_at_end"],
        },
    }


# -- the detection track's bytes ---------------------------------------------------------
def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def image_digests(folder: Path) -> dict[str, list[str]]:
    """Per image of the dataset in `folder`: the digest of its decoded pixels (whatever the
    PNG encoder) and of its COCO record and annotations (ids aside)."""
    coco = dataset.read_annotations(folder)
    anns: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for a in coco["annotations"]:
        anns[a["image_id"]].append({k: v for k, v in a.items() if k != "id"})
    digests = {}
    for im in coco["images"]:
        with Image.open(Path(folder) / im["file_name"]) as png:
            pixels = np.asarray(png.convert("RGB"))
        shape = json.dumps(pixels.shape).encode()
        labels = json.dumps({"image": im, "annotations": anns[im["id"]]}, sort_keys=True)
        digests[im["file_name"]] = [_digest(shape + pixels.tobytes()), _digest(labels.encode())]
    return digests


def renderer() -> str:
    """The OpenGL renderer MuJoCo draws with here (e.g. Mesa's llvmpipe and its LLVM)."""
    from OpenGL import GL

    from kitchen_sim.render import _gl_context

    _gl_context().make_current()
    name, version = GL.glGetString(GL.GL_RENDERER), GL.glGetString(GL.GL_VERSION)
    return f"{name.decode()}; OpenGL {version.decode()}"


def made_with() -> dict[str, str]:
    import mujoco

    return {
        "mujoco": mujoco.__version__,
        "renderer": renderer(),
        "python": platform.python_version(),
    }


Splits = dict[str, GenerateConfig]


def record(folders: dict[str, Path], splits: Splits = DETECTION_SPLITS) -> dict[str, Any]:
    """The checksum file's content for generated splits (`folders`: split name -> folder),
    recorded with this machine's MuJoCo and renderer."""
    book = {}
    for name, folder in folders.items():
        if (found := split_of(folder, splits)) != name:
            raise VerifyError(f"{folder} is benchmark split {found!r}, not {name!r}")
        digests = image_digests(folder)
        book[name] = {"digest": _digest(json.dumps(digests).encode()), "images": digests}
    return {"version": VERSION, "made_with": made_with(), "splits": book}


def recorded() -> dict[str, Any]:
    return json.loads(CHECKSUMS.read_text())


class VerifyError(ValueError):
    """A folder that is no split of this protocol."""


def split_of(folder: Path, splits: Splits = DETECTION_SPLITS) -> str:
    """The protocol split a generated dataset folder is (by its recorded configuration)."""
    try:
        config = dataset.read_annotations(folder)["info"]["generate"]
    except (FileNotFoundError, KeyError, json.JSONDecodeError) as exc:
        raise VerifyError(f"{folder}: not a generated dataset ({exc})") from None
    for name, c in splits.items():
        if c.to_dict() == config:
            return name
    raise VerifyError(
        f"{folder}: its configuration is none of benchmark {VERSION}'s splits "
        f"({', '.join(splits)}); make them with `kitchen-sim benchmark generate`"
    )


@dataclass
class Verdict:
    """How a generated split compares with the protocol's bytes."""

    split: str
    images: int
    pixels_differ: list[str]
    labels_differ: list[str]
    missing: list[str]
    made_with: dict[str, str]

    @property
    def identical(self) -> bool:
        return not (self.pixels_differ or self.labels_differ or self.missing)

    def lines(self) -> Iterator[str]:
        if self.identical:
            yield f"{self.split}: identical to benchmark {VERSION} ({self.images} images)"
            return
        yield (
            f"{self.split}: differs from benchmark {VERSION}: pixels of "
            f"{len(self.pixels_differ)}, labels of {len(self.labels_differ)}, "
            f"{len(self.missing)} missing, of {self.images} images"
        )
        for what, names in (("pixels", self.pixels_differ), ("labels", self.labels_differ)):
            if names:
                more = f" and {len(names) - 10} more" if len(names) > 10 else ""
                yield f"  {what} differ: {', '.join(names[:10])}{more}"
        if self.missing:
            yield f"  missing: {', '.join(self.missing[:10])}"
        here = made_with()
        for key in ("mujoco", "renderer"):
            if here[key] != self.made_with[key]:
                yield f"  recorded with {key} {self.made_with[key]!r}, here {here[key]!r}"


def verify(
    folder: Path, book: dict[str, Any] | None = None, splits: Splits = DETECTION_SPLITS
) -> Verdict:
    """Compare the generated split in `folder` with the recorded digests (`book`: the
    protocol's checksum file's)."""
    name = split_of(folder, splits)
    book = book or recorded()
    want = book["splits"][name]["images"]
    have = image_digests(folder)
    differ = [(f, have[f]) for f in want if f in have and have[f] != want[f]]
    return Verdict(
        name,
        len(want),
        [f for f, d in differ if d[0] != want[f][0]],
        [f for f, d in differ if d[1] != want[f][1]],
        [f for f in want if f not in have],
        book["made_with"],
    )


# -- results -----------------------------------------------------------------------------
TRACKS = ("detect", "act")


def _version(package: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return None


def commit() -> str | None:
    """The project's git commit (with `-dirty` for uncommitted changes), None outside a
    checkout."""
    import subprocess

    here = Path(__file__).parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("-dirty" if dirty else "")


def machine() -> dict[str, Any]:
    """The CPU (its model name and core count) a result was measured on."""
    import os

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "arch": platform.machine()}


def result_header(track: str, name: str, privileged: bool) -> dict[str, Any]:
    """What every result file carries before its metrics."""
    import time

    versions = {p: _version(p) for p in ("dfsu-kitchen", "mujoco", "torch", "gymnasium")}
    return {
        "benchmark": "DFSU-Kitchen",
        "protocol_version": VERSION,
        "track": track,
        "name": name,
        "privileged": privileged,
        "commit": commit(),
        "versions": {**versions, "python": platform.python_version()},
        "machine": machine(),
        "date": time.strftime("%Y-%m-%d"),
    }


class ResultError(ValueError):
    """A result file that is not one of this protocol's."""


def comparable(track: str) -> tuple[str, ...]:
    """The protocol versions whose results of `track` compare with this version's."""
    return VERSIONS[VERSIONS.index(TRACK_SINCE[track]) :]


def read_result(path: Path) -> dict[str, Any]:
    """A result file, refused (`ResultError`, one line) where it is not a result that
    compares with this protocol version's (`comparable`)."""
    try:
        result = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ResultError(f"cannot read result {str(path)!r}: {exc}") from None
    if not isinstance(result, dict) or result.get("benchmark") != "DFSU-Kitchen":
        raise ResultError(f"{path}: not a DFSU-Kitchen result file")
    track = result.get("track")
    if track not in TRACKS or not isinstance(result.get("metrics"), dict):
        raise ResultError(f"{path}: expected track one of {TRACKS} and per-split metrics")
    if result.get("protocol_version") not in comparable(track):
        raise ResultError(
            f"{path}: a {track} result of protocol {result.get('protocol_version')!r}; "
            f"{VERSION}'s {track} rows compare only with those of "
            f"{', '.join(comparable(track))}"
        )
    return result


def _cell(value: float | None, percent: bool = False) -> str:
    if value is None:
        return ""
    return f"{100 * value:.1f}%" if percent else f"{value:.3f}"


def leaderboard(results: list[dict[str, Any]]) -> str:
    """The leaderboard's Markdown tables, one per track, rows as the results are ordered."""
    out = []
    detect = [r for r in results if r["track"] == "detect"]
    if detect:
        head = [
            "detector",
            *(f"F1 {s}" for s in TEST_SPLITS),
            *(f"AP@0.5 {s}" for s in TEST_SPLITS),
            f"motion {TEST_SPLITS[0]}: +MA / +MAO / +MAOD",
        ]
        rows = [[*head, "s / image", *PROVENANCE]]
        for r in detect:
            m = r["metrics"]
            rows.append(
                [
                    r["name"],
                    *(_cell(m[s]["f1"]) for s in TEST_SPLITS),
                    *(_cell(m[s]["ap50"]) for s in TEST_SPLITS),
                    _motion_cell(m[TEST_SPLITS[0]].get("motion")),
                    _seconds([m[s]["seconds_per_image"] for s in TEST_SPLITS]),
                    *_provenance(r),
                ]
            )
        out.append(_markdown(rows))
    act = [r for r in results if r["track"] == "act"]
    if act:
        rows = [["policy", *TASKS, "all", *PROVENANCE]]
        for r in act:
            m = r["metrics"]
            name = r["name"] + (" (privileged)" if r["privileged"] else "")
            rows.append(
                [
                    name,
                    *(_cell(m[t]["success_once"], True) if t in m else "" for t in TASKS),
                    # the mean over every task; a result of some tasks has none
                    _cell(m["all"]["success_once"], True) if set(TASKS) <= set(m) else "",
                    *_provenance(r),
                ]
            )
        out.append(_markdown(rows))
    return "\n\n".join(out) + "\n"


def _motion_cell(motion: dict[str, Any] | None) -> str:
    """A detector's motion AP@0.5 at OPD's +MA and +MAO and at +MAOD ("" where it predicts
    none: every level past PDet is 0)."""
    if not motion or not motion.get("predicted"):
        return ""
    return " / ".join(_cell(motion[level]) for level in ("ma", "mao", "maod"))


def _seconds(values: list[float | None]) -> str:
    """The mean seconds per image over the test splits ("" for outside detections)."""
    known = [v for v in values if v is not None]
    return f"{np.mean(known):.2f}" if len(known) == len(values) else ""


PROVENANCE = ("machine", "protocol", "commit")


def _provenance(result: dict[str, Any]) -> list[str]:
    m = result["machine"]
    kernels = f", {m['kernels']} kernels" if m.get("kernels") else ""
    commit = (result["commit"] or "")[:7]
    return [f"{m['cores']}-core {m['cpu']}{kernels}", result["protocol_version"], commit]


def _markdown(rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    lines += ["| " + " | ".join(row) + " |" for row in rows[1:]]
    return "\n".join(lines)


# -- the acting track --------------------------------------------------------------------
# The policy contract: FACTORY(observation_space, action_space, task) returns an object with
# reset(observation, info) and act(observation) -> action; `info` holds the task's name and
# instruction (the target category, the action family), and the policy is never handed the
# environment. A policy that reads the simulator beyond Baxter's own sensors declares
# `privileged = True` and is then reset with reset(observation, info, env); one that needs
# more of Baxter's own sensors than the observation holds (the head camera's depth and pose,
# the detections' motion) declares `sensors = True` and is reset with reset(observation,
# info, view), `view` a `kitchen_sim.envs.view.RobotView`: no privilege.
INSTRUCTION = ("target", "family")  # what a policy's reset `info` holds beside the task


def _import(module: str) -> Any:
    """A module by its name, or by its file's path where `module` ends in `.py`."""
    import importlib
    import importlib.util
    import sys

    if not module.endswith(".py"):
        return importlib.import_module(module)
    path = Path(module)
    name = f"_policy_{path.stem}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None or not path.is_file():
            raise ImportError(f"no Python file {module}")
        sys.modules[name] = loaded = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(loaded)
        except BaseException:
            del sys.modules[name]
            raise
    return sys.modules[name]


def load_factory(spec: str) -> Any:
    """The policy factory `MODULE:FACTORY` (or `PATH.py:FACTORY`) names (`ValueError`, one
    line, if none)."""
    module, _, name = spec.partition(":")
    if not module or not name:
        raise ValueError(
            f"policy {spec!r}: expected MODULE:FACTORY, e.g. kitchen_sim.benchmark:random_policy"
        )
    try:
        factory = getattr(_import(module), name, None)
    except ImportError as exc:
        raise ValueError(f"policy {spec!r}: cannot import {module!r} ({exc})") from None
    if not callable(factory):
        raise ValueError(f"policy {spec!r}: {module} has no callable {name!r}")
    return factory


def task(name: str) -> Task:
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; expected one of: {', '.join(TASKS)}")
    return TASKS[name]


class Episodes:
    """A task's episodes from any seed, as the benchmark runs them: one worker's
    environments (one per task, made at first use) and policies, made by the factory
    `spec` with the keyword arguments `policy_args`; `detector` (a callable, called once
    here, that makes one: image -> `Detections`) feeds the environments in place of the true
    boxes, on the same episodes. `run_act` runs the protocol's seeds;
    seeds of one's own (development, validation) run here, and are no benchmark result."""

    def __init__(
        self, spec: str, policy_args: dict[str, Any], detector: Callable[[], Any] | None = None
    ) -> None:
        self.factory = load_factory(spec)
        self.policy_args = policy_args
        self.detector = None if detector is None else detector()
        self.envs: dict[str, Any] = {}

    def run(self, name: str, seed: int, frames: list[np.ndarray] | None = None) -> dict[str, Any]:
        import gymnasium as gym

        import kitchen_sim  # noqa: F401  (registers the environments)

        t = TASKS[name]
        if name not in self.envs:
            fed = {} if self.detector is None else {"detector": self.detector}
            self.envs[name] = gym.make(t.env_id, **t.kwargs, **fed)
        env = self.envs[name]
        policy = self.factory(env.observation_space, env.action_space, name, **self.policy_args)
        privileged = bool(getattr(policy, "privileged", False))
        obs, info = env.reset(seed=seed)
        # the instruction only: the rest of `info` (the distance to the true target, the
        # scene's seed) is the simulator's
        told = {"task": name, **{k: info[k] for k in INSTRUCTION if k in info}}
        if privileged:
            policy.reset(obs, told, env.unwrapped)
        elif getattr(policy, "sensors", False):
            from kitchen_sim.envs.view import RobotView

            policy.reset(obs, told, RobotView(env.unwrapped))
        else:
            policy.reset(obs, told)
        steps, once = 0, False
        while True:
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            steps += 1
            once = once or bool(info["is_success"])
            if frames is not None and "image" in obs:
                frames.append(obs["image"])
            if terminated or truncated:
                break
        return {
            "task": name,
            "seed": seed,
            "success_once": once,
            "success_at_end": bool(info["is_success"]),
            "steps": steps,
            "privileged": privileged,
        }


_worker: Episodes | None = None


def _start_worker(
    spec: str, policy_args: dict[str, Any], detector: Callable[[], Any] | None
) -> None:
    global _worker
    _worker = Episodes(spec, policy_args, detector)


def _run_one(item: tuple[str, int]) -> dict[str, Any]:
    assert _worker is not None
    return _worker.run(*item)


def act_metrics(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Per task and over all tasks (the mean of the tasks'): success once and at the end."""
    by_task: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for e in episodes:
        by_task[e["task"]].append(e)
    metrics: dict[str, Any] = {}
    for name in (n for n in TASKS if n in by_task):
        es = by_task[name]
        metrics[name] = {
            "episodes": len(es),
            "success_once": float(np.mean([e["success_once"] for e in es])),
            "success_at_end": float(np.mean([e["success_at_end"] for e in es])),
            "steps": float(np.mean([e["steps"] for e in es])),
        }
    metrics["all"] = {
        k: float(np.mean([m[k] for m in metrics.values()]))
        for k in ("success_once", "success_at_end")
    }
    return metrics


def run_act(
    spec: str,
    out: Path,
    name: str,
    *,
    tasks: tuple[str, ...] = tuple(TASKS),
    episodes: int = EPISODES,
    workers: int = 1,
    videos: Path | None = None,
    progress: bool = True,
    policy_args: dict[str, Any] | None = None,
    detector: Callable[[], Any] | None = None,
    detections: str = TRUE_BOXES,
) -> dict[str, Any]:
    """Run the policy `spec` (MODULE:FACTORY, called with the keyword arguments
    `policy_args` beside the contract's) over each task's first `episodes` evaluation
    episodes with `workers` processes; every finished episode is kept in `OUT.parts/`, so a
    run stopped midway resumes there; the result file `out` is written at the end. `videos`:
    a folder for the first episode of each task as a GIF of the head camera's frames.
    `detector` (a picklable callable that makes a detector in each worker) feeds the
    environments' `detections` and seen target in place of the true boxes; `detections`
    says what fed them, in the result."""
    import multiprocessing as mp

    from tqdm import tqdm

    for t in tasks:
        task(t)
    if not 1 <= episodes <= EPISODES:
        raise ValueError(f"episodes must be in [1, {EPISODES}], got {episodes}")
    policy_args = policy_args or {}
    try:  # fails here, in one line, not in a worker
        signature(load_factory(spec)).bind(None, None, tasks[0], **policy_args)
    except TypeError as exc:
        raise ValueError(f"policy {spec!r} with arguments {policy_args}: {exc}") from None
    parts = out.with_name(out.name + ".parts")
    config = {
        "policy": spec,
        **({"policy_args": policy_args} if policy_args else {}),
        "detections": detections,
        "protocol_version": VERSION,
        "tasks": list(tasks),
        "episodes": episodes,
    }
    if (parts / "config.json").is_file():
        if json.loads((parts / "config.json").read_text()) != config:
            raise ValueError(f"{parts} holds a run of another configuration; use another --out")
    else:
        parts.mkdir(parents=True, exist_ok=True)
        dataset.write_json(parts / "config.json", config)
    todo = [(t, s) for t in tasks for s in TASKS[t].seeds[:episodes]]
    done = {
        (p.stem.rsplit("-", 1)[0], int(p.stem.rsplit("-", 1)[1])) for p in parts.glob("*-*.json")
    }
    if videos is not None:
        _videos(Episodes(spec, policy_args, detector), tasks, videos)
    left = [item for item in todo if item not in done]
    bar = tqdm(total=len(todo), initial=len(todo) - len(left), desc=name, disable=not progress)

    def keep(episode: dict[str, Any]) -> None:
        dataset.write_json(parts / f"{episode['task']}-{episode['seed']}.json", episode)
        bar.update(1)

    if workers == 1:
        _start_worker(spec, policy_args, detector)
        for item in left:
            keep(_run_one(item))
    else:
        context = mp.get_context("spawn")  # Mesa cannot render in a child forked after GL
        with context.Pool(workers, _start_worker, (spec, policy_args, detector)) as pool:
            for episode in pool.imap_unordered(_run_one, left):
                keep(episode)
    bar.close()
    results = [json.loads((parts / f"{t}-{s}.json").read_text()) for t, s in todo]
    result = {
        **result_header("act", name, any(e["privileged"] for e in results)),
        "policy": spec,
        **({"policy_args": policy_args} if policy_args else {}),
        "detections": detections,
        "complete": set(tasks) == set(TASKS) and episodes == EPISODES,
        "metrics": act_metrics(results),
        "episodes": results,
    }
    dataset.write_json(out, result)
    import shutil

    shutil.rmtree(parts)
    return result


def _videos(runner: Episodes, tasks: tuple[str, ...], folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for t in tasks:
        if (folder / f"{t}.gif").is_file():
            continue
        frames: list[np.ndarray] = []
        runner.run(t, TASKS[t].seeds[0], frames)
        if frames:
            images = [Image.fromarray(f) for f in frames]
            buf = folder / f".{t}.gif"
            images[0].save(buf, save_all=True, append_images=images[1:], duration=40, loop=0)
            buf.replace(folder / f"{t}.gif")


# -- the acting track's baselines (FACTORY(observation_space, action_space, task)) -------
class _RandomPolicy:
    """Uniform random actions, the same sequence every episode."""

    def __init__(self, action_space: Any) -> None:
        self.space = action_space

    def reset(self, observation: Any, info: dict[str, Any]) -> None:
        self.rng = np.random.default_rng(0)

    def act(self, observation: Any) -> np.ndarray:
        low, high = self.space.low, self.space.high
        return self.rng.uniform(low, high).astype(self.space.dtype)


def random_policy(observation_space: Any, action_space: Any, task: str) -> _RandomPolicy:
    return _RandomPolicy(action_space)


class _Scripted:
    """The project's scripted controllers, handed the environment: privileged (they read
    how the target's joint moves, and without `seeing` where the true target is). With
    `seeing`, they see, choose, reach and act from the `detections` (whatever feeds them:
    the true boxes, or a detector with `dfsu benchmark act --checkpoint`): the target
    category's best reachable detection lifted by the head camera's depth, then the skill
    its category chooses. Acting with `motion` "predicted" or "felt" (the detections'
    motion; corrected from the hand's path), they read Baxter's own sensors alone (a
    `RobotView`): no privilege on the acting tasks."""

    def __init__(self, task: str, seeing: bool, motion: str = "privileged") -> None:
        from kitchen_sim.skills import MOTION_MODES

        if motion not in MOTION_MODES or (motion != "privileged" and not seeing):
            raise ValueError(
                f"motion {motion!r}: expected one of {MOTION_MODES} (any but privileged "
                "needs the seeing policy, kitchen_sim.benchmark:detection_policy)"
            )
        self.task, self.seeing, self.motion = task, seeing, motion
        self.privileged = motion == "privileged" or not task.startswith("act-")
        self.sensors = not self.privileged

    def reset(self, observation: Any, info: dict[str, Any], env: Any) -> None:
        from kitchen_sim.policies import DetectionPolicy, FindPolicy, OraclePolicy
        from kitchen_sim.skills import DetectionSkillPolicy, SkillPolicy

        reach: type = DetectionPolicy if self.seeing else OraclePolicy
        if not self.task.startswith("act-"):
            self.policy: Any = {"reach": reach, "find": FindPolicy}[self.task]()
        elif self.seeing:
            self.policy = DetectionSkillPolicy(self.motion)
        else:
            self.policy = SkillPolicy()
        self.policy.reset(env, observation)

    def act(self, observation: Any) -> np.ndarray:
        return self.policy.act(observation)


def scripted_policy(observation_space: Any, action_space: Any, task: str) -> _Scripted:
    return _Scripted(task, seeing=False)


def detection_policy(
    observation_space: Any, action_space: Any, task: str, motion: str = "privileged"
) -> _Scripted:
    return _Scripted(task, seeing=True, motion=motion)
