"""Environment benchmark: how fast the kitchens step, with and without pixels, in one process
and over worker processes, and where a step's time goes; then resident memory over resets
and the success of the scripted policies (unless `--steps-only`). One run, so its ratios
compare; absolute rates drift by a third on a shared 2-core machine.

- `render_levers`: milliseconds a head-camera frame (draw and read-back) at 64x64 and
  128x128 over the environments' first kitchens, for each render knob
  (`kitchen_sim.render.RenderSettings`) turned from the -v0 environments' settings
  (`FAST_RENDER`), one at a time and together, with the mean pixel difference it makes.
- `steps_per_s`: random-action steps per second over seeded episodes (resets not counted;
  the configurations take turns, an episode each) of `KitchenReach-v1` and
  `KitchenAct-v1`, state-only, 64x64 RGB ("coarse" and "exact" observations), 128x128 RGB
  and RGB-D; `before_rgb_64` steps the same episodes as the
  -v0 environments stepped (each step's 64x64 image drawn with FAST_RENDER), and
  `speedup_rgb_64` is the ratio to it.
- `cost_split`: a 64x64 RGB step's milliseconds by part (the profiler's own time of MuJoCo's
  scene update, render and read-back, physics, and the IK's cumulative time); with
  `--checkpoint`, `KitchenFind-v1`'s with the detector's looks too (`onnx_cost_split_ms`).
- `async_steps_per_s`: `gym.make_vec(..., vectorization_mode="async")` with 1, 2 and 4
  spawned workers, state-only and with 64x64 RGB (automatic resets included, as a training
  loop sees them), and each count's ratio to one worker.
- `find_with_detector_steps_per_s` (with `--checkpoint`): `KitchenFind-v1` steps per
  second with the learned detector in the loop (it looks again as the head turns), resets
  included, in the torch runtime and as its ONNX graph, beside the -v0 default's (torch,
  the view at 128x128), and as the graph in 1, 2 and 4 async workers (stepped in lockstep)
  and in as many processes stepping on their own.
Targets: 64x64 RGB at least 150 steps/s and 3x `before_rgb_64`, two async workers at least
1.7x one, 128x128 RGB-D within 1.3x of 64x64 RGB's time a step; state-only at least 500
steps/s; resident memory after 200 resets within 10% of that after 10; oracle success
>= 95%, detection-guided >= 80% with the quick-preset checkpoint; KitchenFind-v1's
search-then-reach >= 85% with ground-truth detections.

    python benchmarks/env_bench.py [--episodes 200] [--checkpoint CKPT] [--steps-only]
        [--out benchmarks/results/env.json]
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import json
import multiprocessing
import os
import platform
import pstats
import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import kitchen_sim  # noqa: F401  (sets MUJOCO_GL, registers the env)
from kitchen_sim.envs import KitchenActEnv, KitchenFindEnv, KitchenReachEnv
from kitchen_sim.policies import POLICIES, evaluate_policy
from kitchen_sim.render import FAST_RENDER, OBSERVATION_RENDERS, Renderer, RenderSettings

SMALL = (64, 64)
# each knob turned from the -v0 environments' settings, then together as the -v1 ones draw
LEVERS: dict[str, RenderSettings] = {
    "before (FAST_RENDER)": FAST_RENDER,
    "no reflections": dataclasses.replace(FAST_RENDER, reflection=False, cull=False),
    "no skybox": dataclasses.replace(FAST_RENDER, skybox=False),
    "no reflections, culled": dataclasses.replace(FAST_RENDER, reflection=False),
    "slices 12, stacks 6": dataclasses.replace(FAST_RENDER, slices=12, stacks=6),
    "quads 2": dataclasses.replace(FAST_RENDER, quads=2),
    "quads 1": dataclasses.replace(FAST_RENDER, quads=1),
    "exact (v1)": OBSERVATION_RENDERS["exact"],
    "coarse (v1 default)": OBSERVATION_RENDERS["coarse"],
    "coarse, quads 1": dataclasses.replace(OBSERVATION_RENDERS["coarse"], quads=1),
    "coarse, 1024 shadows": dataclasses.replace(OBSERVATION_RENDERS["coarse"], shadow_size=1024),
    "coarse, 4x MSAA": dataclasses.replace(OBSERVATION_RENDERS["coarse"], multisamples=4),
}


def render_levers(seeds: range = range(4), frames: int = 40) -> dict[str, Any]:
    """Per size and knob: mean ms a frame over the kitchens of `seeds` (best of two passes
    of `frames`, knobs interleaved) and the mean absolute RGB difference from FAST_RENDER."""
    env = KitchenReachEnv(image=False)
    out: dict[str, Any] = {}
    for width, height in (SMALL, (128, 128)):
        ms: dict[str, list[float]] = {k: [] for k in LEVERS}
        diff: dict[str, list[float]] = {k: [] for k in LEVERS}
        for seed in seeds:
            env.reset(seed=seed)
            renderers = {k: Renderer(env.model, width, height, s) for k, s in LEVERS.items()}
            camera = env.scene.camera
            before = renderers["before (FAST_RENDER)"].rgb(env.data, camera).astype(int)
            best = dict.fromkeys(LEVERS, np.inf)
            for _ in range(2):
                for k, r in renderers.items():
                    start = time.perf_counter()
                    for _ in range(frames):
                        r.rgb(env.data, camera)
                    best[k] = min(best[k], (time.perf_counter() - start) / frames)
            for k, r in renderers.items():
                ms[k].append(1e3 * best[k])
                diff[k].append(float(np.abs(r.rgb(env.data, camera).astype(int) - before).mean()))
                r.close()
        out[f"{width}x{height}"] = {
            k: {"ms": float(np.mean(ms[k])), "pixel_diff": float(np.mean(diff[k]))} for k in LEVERS
        }
    env.close()
    return out


def episode_steps(env: Any, seed: int) -> tuple[int, float]:
    """One seeded episode of random actions: its steps and the seconds they took (the reset
    not counted)."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    steps, spent, done = 0, 0.0, False
    while not done:
        action = rng.uniform(-1, 1, env.action_space.shape)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        spent += time.perf_counter() - start
        steps += 1
        done = terminated or truncated
    return steps, spent


class Before:
    """A state-only environment whose steps each draw a `size` RGB image with FAST_RENDER,
    as the -v0 environments' image steps did (on the same episodes: -v0 labelled the
    head's view at the image's size, and at 64x64 some KitchenAct-v0 seeds found no
    target in 2000 kitchens)."""

    def __init__(self, env: KitchenReachEnv, size: tuple[int, int]) -> None:
        self.env, self.size = env, size
        self.action_space = env.action_space
        self._renderer: Renderer | None = None

    def reset(self, seed: int) -> Any:
        if self._renderer is not None:  # before its kitchen goes
            self._renderer.close()
        out = self.env.reset(seed=seed)
        self._renderer = Renderer(self.env.model, *self.size, FAST_RENDER)
        return out

    def step(self, action: np.ndarray) -> Any:
        out = self.env.step(action)
        assert self._renderer is not None and self.env.scene is not None
        self._renderer.rgb(self.env.data, self.env.scene.camera)
        return out

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.env.close()


def cost_split(env: KitchenReachEnv, steps: int = 300) -> dict[str, float]:
    """Milliseconds a step of `env` (built with `max_steps` beyond `steps`) spends per part
    (cProfile), random actions from seed 0's episode; the detector's part where it has one
    (its looks, `_detect`: the network and the placing of the boxes' motion). Closes `env`."""
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    for _ in range(steps):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
    profile.disable()
    total = time.perf_counter() - start
    env.close()
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    own: dict[str, float] = {}  # each function's own time
    whole: dict[str, float] = {}  # and with what it calls
    for (_, _, name), (_, _, tottime, cumtime, _) in stats.items():
        own[name] = own.get(name, 0.0) + tottime
        whole[name] = whole.get(name, 0.0) + cumtime
    parts = {
        "scene_update": own.get("<built-in method mujoco._functions.mjv_updateScene>", 0.0),
        "render": own.get("<built-in method mujoco._render.mjr_render>", 0.0),
        "read_back": own.get("<built-in method mujoco._render.mjr_readPixels>", 0.0),
        "physics": own.get("<built-in method mujoco._functions.mj_step>", 0.0),
        "ik": whole.get("solve", 0.0),  # ArmIK.solve: mink's QP and its Python
    }
    if env.detector is not None:
        parts["detector"] = whole.get("_detect", 0.0)  # its looks
    out = {k: 1e3 * v / steps for k, v in parts.items()}
    out["other"] = 1e3 * total / steps - sum(out.values())
    out["total"] = 1e3 * total / steps
    return out


def vector_steps_per_second(
    workers: int, steps: int = 2400, env_id: str = "KitchenReach-v1", **kwargs: Any
) -> float:
    """Steps per second of `workers` async worker processes (spawned) of `env_id`, random
    actions, `steps` environment steps in all after a warm-up; automatic resets included."""
    envs = gym.make_vec(
        env_id,
        num_envs=workers,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
        **kwargs,
    )
    envs.reset(seed=0)
    envs.action_space.seed(0)
    for _ in range(10):
        envs.step(envs.action_space.sample())
    start = time.perf_counter()
    for _ in range(steps // workers):
        envs.step(envs.action_space.sample())
    rate = steps // workers * workers / (time.perf_counter() - start)
    envs.close()
    return rate


def resets_per_second(env: KitchenReachEnv, n: int = 5) -> float:
    start = time.perf_counter()
    for seed in range(n):
        env.reset(seed=seed)
    return n / (time.perf_counter() - start)


def resident_mb() -> float:
    """This process's resident memory, MB (Linux)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory_over_resets(marks: tuple[int, ...] = (10, 200)) -> dict[str, float]:
    """Resident memory after each of `marks` resets of one environment (320x240 view)."""
    env = KitchenReachEnv(image=False)
    out = {}
    for seed in range(max(marks)):
        env.reset(seed=seed)
        if seed + 1 in marks:
            out[f"after_{seed + 1}_resets"] = resident_mb()
    env.close()
    return out


def speed(results: dict[str, Any], episodes: int) -> None:
    """The steps-per-second sections, into `results`. The configurations take turns, an
    episode each (seed 0, then 1, ...), so the machine's drift falls on all alike."""
    configs: dict[str, Any] = {
        "state_only": KitchenReachEnv(image=False),
        "rgb_64": KitchenReachEnv(image_size=SMALL),
        "rgb_64_exact": KitchenReachEnv(image_size=SMALL, observation_render="exact"),
        "rgb_128": KitchenReachEnv(image_size=(128, 128)),
        "rgbd_128": KitchenReachEnv(image_size=(128, 128), depth=True),
        "before_rgb_64": Before(KitchenReachEnv(image=False), SMALL),
        "act_state_only": KitchenActEnv(image=False),
        "act_rgb_64": KitchenActEnv(image_size=SMALL),
        "act_before_rgb_64": Before(KitchenActEnv(image=False), SMALL),
    }
    steps = dict.fromkeys(configs, 0)
    spent = dict.fromkeys(configs, 0.0)
    for seed in tqdm(range(episodes), desc="steps/s", unit="round"):
        for name, env in configs.items():
            n, t = episode_steps(env, seed)
            steps[name] += n
            spent[name] += t
    rates = {name: steps[name] / spent[name] for name in configs}
    for env in configs.values():
        env.close()
    rates["speedup_rgb_64"] = rates["rgb_64"] / rates["before_rgb_64"]
    rates["act_speedup_rgb_64"] = rates["act_rgb_64"] / rates["act_before_rgb_64"]
    rates["rgbd_128_time_over_rgb_64"] = rates["rgb_64"] / rates["rgbd_128"]
    rates["act_over_reach"] = rates["act_state_only"] / rates["state_only"]
    results["steps_per_s"] = rates
    results["cost_split_ms"] = cost_split(KitchenReachEnv(image_size=SMALL, max_steps=10**6))
    vector: dict[str, Any] = {}
    for label, kwargs in (("state_only", {"image": False}), ("rgb_64", {"image_size": SMALL})):
        one = vector_steps_per_second(1, **kwargs)
        vector[label] = {"workers_1": one}
        for w in (2, 4):
            vector[label][f"workers_{w}"] = vector_steps_per_second(w, **kwargs)
            vector[label][f"ratio_{w}"] = vector[label][f"workers_{w}"] / one
    results["async_steps_per_s"] = vector


def find_with_detector(checkpoint: Path, episodes: int = 4) -> dict[str, float]:
    """KitchenFind-v1's steps per second with the learned detector in the loop, resets
    included (its first look is at reset, and it looks again as the head turns): in the
    torch runtime and as its ONNX graph, and as the -v0 default stepped (torch, the head's
    view at the image's 128x128), the runs taking turns an episode each."""
    from dfsu.cli import REACH_THRESHOLD
    from dfsu.core.detector import Detector

    runs = {
        "before_torch_128": ("torch", {"view_size": (128, 128)}),
        "torch": ("torch", {}),
        "onnx": ("onnx", {}),
    }
    envs = {
        name: KitchenFindEnv(
            image=False,
            detector=Detector.from_checkpoint(
                checkpoint, score_threshold=REACH_THRESHOLD, runtime=runtime
            ),
            **kwargs,
        )
        for name, (runtime, kwargs) in runs.items()
    }
    steps, spent = dict.fromkeys(runs, 0), dict.fromkeys(runs, 0.0)
    for seed in tqdm(range(episodes), desc="find with detector", unit="round"):
        for name, env in envs.items():
            start = time.perf_counter()
            env.reset(seed=seed)
            rng = np.random.default_rng(seed)
            done = False
            while not done:
                _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 4))
                steps[name] += 1
                done = terminated or truncated
            spent[name] += time.perf_counter() - start
    out = {name: steps[name] / spent[name] for name in runs}
    for env in envs.values():
        env.close()
    out["onnx_over_torch"] = out["onnx"] / out["torch"]
    out["onnx_over_before"] = out["onnx"] / out["before_torch_128"]
    # the same in async workers, each with its own session of the graph, and in as many
    # processes stepping on their own (as `kitchen-sim benchmark act --workers` runs)
    onnx = Detector.from_checkpoint(checkpoint, score_threshold=REACH_THRESHOLD, runtime="onnx")
    find = KitchenFindEnv(image=False, detector=onnx, max_steps=10**6)
    out["onnx_cost_split_ms"] = cost_split(find)  # closes it
    for workers in (1, 2, 4):
        out[f"onnx_workers_{workers}"] = vector_steps_per_second(
            workers, 1200, "KitchenFind-v1", image=False, detector=onnx
        )
        out[f"onnx_processes_{workers}"] = processes_steps_per_second(workers, 1200, onnx)
        for how in ("workers", "processes"):
            key = f"onnx_{how}_{workers}"
            out[f"{key}_over_before"] = out[key] / out["before_torch_128"]
    return out


def _find_steps(detector: Any, seed: int, steps: int, done: Any) -> None:
    env = KitchenFindEnv(image=False, detector=detector)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 4))
        if terminated or truncated:
            env.reset(seed=seed + i + 1)
    done.put(time.perf_counter() - start)


def processes_steps_per_second(processes: int, steps: int, detector: Any) -> float:
    """Steps per second of `processes` spawned processes, each stepping its own
    `KitchenFind-v1` with `detector` (random actions, resets included) for `steps` /
    `processes` steps after its first reset, none waiting for another."""
    context = multiprocessing.get_context("spawn")
    done = context.Queue()
    share = steps // processes
    runs = [
        context.Process(target=_find_steps, args=(detector, 1000 * i, share, done))
        for i in range(processes)
    ]
    for run in runs:
        run.start()
    slowest = max(done.get() for _ in runs)
    for run in runs:
        run.join()
    return share * processes / slowest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--speed-episodes", type=int, default=6, help="episodes per steps/s")
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/env.json"))
    parser.add_argument(
        "--steps-only",
        action="store_true",
        help="only the speed sections (render knobs, steps/s, cost split, async workers)",
    )
    args = parser.parse_args()
    results: dict = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "render_levers": render_levers(),
    }
    speed(results, args.speed_episodes)
    if args.checkpoint is not None:
        results["find_with_detector_steps_per_s"] = find_with_detector(args.checkpoint)
    if args.steps_only:
        _write(results, args.out)
        return
    state = KitchenReachEnv(image=False)
    results["resets_per_s"] = resets_per_second(state)
    rss = memory_over_resets()
    results["rss_mb"] = {**rss, "ratio": rss["after_200_resets"] / rss["after_10_resets"]}
    detector = None
    if args.checkpoint is not None:
        from dfsu.cli import REACH_THRESHOLD
        from dfsu.core.detector import Detector

        # a fresh proposal cache: every reset pays for its selective search, as a new
        # kitchen would (the user cache would serve these seeds' images from disk)
        cache = Path(tempfile.mkdtemp())
        detector = Detector.from_checkpoint(
            args.checkpoint, proposal_cache=cache, score_threshold=REACH_THRESHOLD
        )
        with_det = KitchenReachEnv(image=False, detector=detector)
        results["resets_per_s_with_detector"] = resets_per_second(with_det, 3)
    print(json.dumps(results, indent=1))
    results["checkpoint"] = str(args.checkpoint) if args.checkpoint else None
    results["policies"] = {}
    reach, find = KitchenReachEnv, KitchenFindEnv
    runs_of = [("oracle", reach, "oracle", None), ("detector", reach, "detector", detector)]
    if detector is not None:  # the same policy on true boxes: what detection errors cost
        runs_of.append(("detector_true_labels", reach, "detector", None))
    runs_of.append(("random", reach, "random", None))
    runs_of.append(("find", find, "find", None))  # KitchenFind-v1: look, then reach
    if detector is not None:
        runs_of.append(("find_checkpoint", find, "find", detector))
    for name, env_class, policy, det in runs_of:
        env = env_class(image=False, detector=det)
        run = evaluate_policy(env, POLICIES[policy](), args.episodes)
        env.close()
        summary = run["summary"]["all"]
        results["policies"][name] = {
            "env": env_class.__name__,
            "episodes": summary["episodes"],
            "success_rate": summary["success_rate"],
            "final_distance_mean": summary["final_distance"],
            "detector": "checkpoint" if det is not None else "ground truth",
        }
        if env_class is find:
            calls = [e["detector_calls"] for e in run["episodes"]]
            results["policies"][name]["detector_calls_mean"] = float(np.mean(calls))
        print(f"{name}: success {summary['success_rate']:.1%} over {args.episodes} episodes")
    _write(results, args.out)


def _write(results: dict, out: Path) -> None:
    print(json.dumps(results, indent=1))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
