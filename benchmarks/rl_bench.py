"""Reinforcement-learning baseline: SAC with hindsight relabelling (Stable-Baselines3's
`HerReplayBuffer`, "future" goals) on a goal-conditioned kitchen environment with the
ground-truth detector: `KitchenReachGoal-v1` (the default) or `KitchenActGoal-v1` (one
action family with `--family`). Success rate of the deterministic policy on held-out seeded
episodes against environment steps, as JSON and as a learning-curve figure. Needs
`pip install -e '.[rl]'`.

    python benchmarks/rl_bench.py [--env KitchenReachGoal-v1|KitchenActGoal-v1]
        [--benchmark] [--family drawer] [--steps 50000] [--eval-every 5000] [--eval-episodes 50]
        [--gamma 0.95] [--reward-type sparse|dense] [--net 64] [--gradient-steps 1]
        [--model AGENT.zip]
        [--out benchmarks/results/rl.json] [--figure benchmarks/results/rl_curve.png]

`--benchmark` trains on the benchmark's reach task as it is observed and stepped
(`kitchen_sim.benchmark.TASKS["reach"]`: 2 cm steps, 150 a episode; the observation holds
Baxter's tip and joints, the goal is the seen target's point): save the agent with
`--model`, then score it on the benchmark's episodes through the policy contract,

    kitchen-sim benchmark act --policy benchmarks/rl_bench.py:benchmark_policy \
        --policy-arg model=AGENT.zip --task reach

Target (issue "Reaching that agents can learn"): >= 80% success on 50 held-out seeds
within 50,000 environment steps on 2 cores, for reaching (the dashed line of the figure);
acting has none yet. Training episodes draw their kitchens from the environment's generator
seeded with `--seed`; the held-out episodes are seeded from `HELD_OUT` up, kitchens that
training never sees.
"""

from __future__ import annotations

import argparse
import copy
import functools
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import kitchen_sim  # noqa: F401  (sets MUJOCO_GL, registers the envs)
from kitchen_sim import benchmark
from kitchen_sim.dataset import write_json
from kitchen_sim.envs.act import FAMILIES
from kitchen_sim.envs.goal import SENSOR_OBSERVATION
from kitchen_sim.policies import evaluate_policy
from kitchen_sim.visualize import pyplot, save_figure

HELD_OUT = 1_000_000  # first held-out episode seed
# `--benchmark`: KitchenReachGoal-v1 stepped as the benchmark's reach task, observing of it
# what that task observes (its image aside)
_REACH = benchmark.TASKS["reach"].kwargs
BENCHMARK_REACH = {
    "max_step": 0.02,  # KitchenReach-v1's, which the task keeps
    "frame_skip": 10,
    "max_steps": _REACH["max_steps"],
    "frame": _REACH["frame"],
    "view_size": tuple(_REACH["view_size"]),  # the labels' size: the same episodes
    "layout": "sensors",
    "goal": "seen",
}
ENVS = ("KitchenReachGoal-v1", "KitchenActGoal-v1")


class Agent:
    """A trained SB3 model's deterministic policy behind `kitchen_sim.policies.Policy`, so
    that `evaluate_policy` runs its held-out episodes as it runs the scripted ones."""

    def __init__(self, model: Any) -> None:
        self.model = model

    def reset(self, env: Any, obs: dict[str, Any]) -> None:
        pass

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        return self.model.predict(obs, deterministic=True)[0]


class BenchmarkAgent:
    """An agent trained with `--benchmark`, behind the benchmark's policy contract: its goal
    observation rebuilt from what the reach task observes (Baxter's tip and joints, the
    seen target's point); it is never handed the environment."""

    def __init__(self, model: Any) -> None:
        self.model = model

    def reset(self, observation: dict[str, Any], info: dict[str, Any]) -> None:
        pass

    def act(self, observation: dict[str, Any]) -> np.ndarray:
        goal = {
            "observation": np.concatenate([observation[k] for k, _ in SENSOR_OBSERVATION]),
            "achieved_goal": observation["gripper_pos"],
            "desired_goal": observation["target_point"],
        }
        return self.model.predict(goal, deterministic=True)[0]


@functools.cache
def _load_sac(path: str) -> Any:
    from stable_baselines3 import SAC
    from stable_baselines3.common.buffers import DictReplayBuffer

    if not Path(path).is_file():
        raise ValueError(f"no agent at {path!r}: expected rl_bench.py --benchmark --model's .zip")
    torch.set_num_threads(1)
    # acting needs no replay: a plain, one-slot buffer in place of HER's (which needs an env)
    loaded = {"replay_buffer_class": DictReplayBuffer, "replay_buffer_kwargs": {}}
    return SAC.load(path, device="cpu", custom_objects={**loaded, "buffer_size": 1})


def benchmark_policy(
    observation_space: Any, action_space: Any, task: str, model: str
) -> BenchmarkAgent:
    """`kitchen-sim benchmark act --policy benchmarks/rl_bench.py:benchmark_policy
    --policy-arg model=AGENT.zip --task reach`: the reach task only."""
    if task != "reach":
        raise ValueError(f"an agent of rl_bench.py --benchmark reaches; it has no {task!r}")
    return BenchmarkAgent(_load_sac(model))


def success_rate(model: Any, env: Any, episodes: int) -> tuple[float, float]:
    """The deterministic policy's success rate over `episodes` held-out seeded episodes, and
    the mean final distance to the target surface (metres)."""
    summary = evaluate_policy(env, Agent(model), episodes, HELD_OUT)["summary"]["all"]
    return summary["success_rate"], summary["final_distance"]


def plot(curve: list[dict[str, float]], path: Path, title: str, target: bool) -> None:
    fig, ax = pyplot().subplots(figsize=(6, 3.6))
    steps = [c["steps"] for c in curve]
    ax.plot(steps, [100 * c["success_rate"] for c in curve], marker="o")
    if target:
        ax.axhline(80, color="grey", linestyle="--", linewidth=1, label="target 80%")
    ax.set(xlabel="environment steps", ylabel="held-out success (%)", ylim=(0, 100), title=title)
    ax.grid(alpha=0.3)
    if target:
        ax.legend(loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--env", choices=ENVS, default=ENVS[0])
    parser.add_argument(
        "--benchmark",
        action="store_true",
        help="KitchenReachGoal-v1 as the benchmark's reach task steps and observes it",
    )
    parser.add_argument("--family", choices=FAMILIES, default=None, help="KitchenActGoal-v1's")
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--eval-every", type=int, default=5_000)
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--gamma", type=float, default=0.95)
    parser.add_argument("--reward-type", choices=("sparse", "dense"), default="sparse")
    parser.add_argument("--net", type=int, default=64, help="units in each of 2 layers")
    parser.add_argument("--gradient-steps", type=int, default=1, help="updates per env step")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/rl.json"))
    parser.add_argument("--figure", type=Path, default=Path("benchmarks/results/rl_curve.png"))
    parser.add_argument("--model", type=Path, default=None, help="save the trained agent (.zip)")
    args = parser.parse_args()
    if args.family is not None and args.env != "KitchenActGoal-v1":
        parser.error("--family is KitchenActGoal-v1's: add --env KitchenActGoal-v1")
    if args.benchmark and args.env != ENVS[0]:
        parser.error("--benchmark trains for the benchmark's reach task: KitchenReachGoal-v1")
    try:
        from stable_baselines3 import SAC, HerReplayBuffer
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError:
        raise SystemExit("rl_bench: needs Stable-Baselines3: pip install -e '.[rl]'") from None

    torch.set_num_threads(1)  # small networks: threads cost more than they give on 2 cores
    options: dict[str, Any] = {"reward_type": args.reward_type}
    if args.family is not None:
        options["family"] = args.family
    if args.benchmark:
        options.update(BENCHMARK_REACH)
    env = gym.make(args.env, **options)
    held_out = gym.make(args.env, **options)
    hyper: dict[str, Any] = {
        "learning_rate": 1e-3,
        "buffer_size": args.steps,
        "learning_starts": 1_000,
        "batch_size": 256,
        "gradient_steps": args.gradient_steps,
        "gamma": args.gamma,
        "policy_kwargs": {"net_arch": [args.net, args.net]},
        "replay_buffer_kwargs": {"n_sampled_goal": 4, "goal_selection_strategy": "future"},
    }
    model = SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        seed=args.seed,
        verbose=0,
        **copy.deepcopy(hyper),  # SB3 adds its own keys to the dicts it is given
    )
    curve: list[dict[str, float]] = []
    start = time.perf_counter()
    evaluating = [0.0]  # seconds spent on held-out episodes, not training

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % args.eval_every == 0:
                t = time.perf_counter()
                rate, distance = success_rate(self.model, held_out, args.eval_episodes)
                evaluating[0] += time.perf_counter() - t
                train_s = time.perf_counter() - start - evaluating[0]
                curve.append(
                    {
                        "steps": self.num_timesteps,
                        "success_rate": rate,
                        "final_distance_mean": distance,
                        "train_s": train_s,
                    }
                )
                print(
                    f"{self.num_timesteps:>7} steps  held-out success {rate:6.1%}  "
                    f"distance {distance:.3f} m  training {train_s / 60:.1f} min",
                    flush=True,
                )
            return True

    model.learn(args.steps, callback=Evaluate())
    total = time.perf_counter() - start
    if args.model is not None:
        model.save(args.model)
    reached = next((c["steps"] for c in curve if c["success_rate"] >= 0.8), None)
    results = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "env": f"{args.env} (ground-truth detector, {args.reward_type} reward)",
        "env_kwargs": options,
        "family": args.family,
        "algorithm": "SAC + HerReplayBuffer (Stable-Baselines3)",
        "hyperparameters": hyper,
        "seed": args.seed,
        "held_out_episodes": args.eval_episodes,
        "curve": curve,
        "final_success_rate": curve[-1]["success_rate"] if curve else None,
        "steps_to_80_percent": reached,
        "training_s": total - evaluating[0],
        "wall_s": total,
    }
    write_json(args.out, results)
    name = args.env if args.family is None else f"{args.env}, {args.family}s"
    if args.benchmark:
        name += " as the benchmark's reach"
    plot(
        curve,
        args.figure,
        f"SAC + HER on {name}",
        target=args.env == ENVS[0] and not args.benchmark,
    )
    print(json.dumps({k: v for k, v in results.items() if k != "curve"}, indent=1))
    print(f"wrote {args.out} and {args.figure}")


if __name__ == "__main__":
    main()
