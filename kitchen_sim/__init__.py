"""DFSU Kitchen simulation: procedural MuJoCo rooms seen from Baxter's head camera, with every
functional area of the paper's ontology labelled automatically.

What a user imports stands here: the environments (`from kitchen_sim import KitchenActEnv`),
their policies and the detections type; `import kitchen_sim` registers the environments
with Gymnasium."""

import os
from typing import Any

# MuJoCo picks its OpenGL backend when it is first imported; default to headless EGL.
os.environ.setdefault("MUJOCO_GL", "egl")
# Mesa's llvmpipe rasterises in the drawing thread rather than handing each frame to
# threads of its own (read when Mesa starts): a 64x64 observation step runs 15-30% faster
# so, parallel work is processes (vector-env workers, dataset workers), and the pixels are
# the same (benchmarks/env_bench.py; the datasets' bytes are checked)
os.environ.setdefault("LP_NUM_THREADS", "0")

__version__ = "0.1.0"

_PUBLIC = {
    "kitchen_sim.envs": (
        "KitchenReachEnv",
        "KitchenReachGoalEnv",
        "KitchenFindEnv",
        "KitchenActEnv",
        "KitchenActGoalEnv",
    ),
    "kitchen_sim.policies": ("OraclePolicy", "DetectionPolicy", "FindPolicy", "RandomPolicy"),
    "kitchen_sim.skills": ("SkillPolicy", "DetectionSkillPolicy"),
    "kitchen_sim.detections": ("Detections",),
}
__all__ = [name for names in _PUBLIC.values() for name in names]


def __getattr__(name: str) -> Any:  # lazily: `import kitchen_sim` builds no environment
    import importlib

    for module, names in _PUBLIC.items():
        if name in names:
            return getattr(importlib.import_module(module), name)
    raise AttributeError(f"module 'kitchen_sim' has no attribute {name!r}")


def _register() -> None:
    from gymnasium.envs.registration import register, registry

    if "KitchenReach-v1" not in registry:
        register(id="KitchenReach-v1", entry_point="kitchen_sim.envs:KitchenReachEnv")
    if "KitchenReachGoal-v1" not in registry:  # for hindsight relabelling (HER)
        register(id="KitchenReachGoal-v1", entry_point="kitchen_sim.envs:KitchenReachGoalEnv")
    if "KitchenFind-v1" not in registry:  # look around, then reach
        register(id="KitchenFind-v1", entry_point="kitchen_sim.envs:KitchenFindEnv")
    if "KitchenAct-v1" not in registry:  # reach, then open, turn or switch
        register(id="KitchenAct-v1", entry_point="kitchen_sim.envs:KitchenActEnv")
    if "KitchenActGoal-v1" not in registry:  # the same, for hindsight relabelling (HER)
        register(id="KitchenActGoal-v1", entry_point="kitchen_sim.envs:KitchenActGoalEnv")


_register()
