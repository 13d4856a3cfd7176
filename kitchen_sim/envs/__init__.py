"""Gymnasium environments in the kitchens, one module each, registered when `kitchen_sim` is
imported: `KitchenReach-v0` and `KitchenReachGoal-v0` (reach what detections point to),
`KitchenFind-v0` (look around, then reach), `KitchenAct-v0` and `KitchenActGoal-v0` (reach
and do what the area affords: open, turn, switch). `base` holds what they share."""

from kitchen_sim.envs.act import ACT_GOAL_OBSERVATION, FAMILIES, KitchenActEnv, KitchenActGoalEnv
from kitchen_sim.envs.find import KitchenFindEnv
from kitchen_sim.envs.goal import GOAL_OBSERVATION, KitchenReachGoalEnv
from kitchen_sim.envs.reach import KitchenReachEnv

__all__ = [
    "ACT_GOAL_OBSERVATION",
    "FAMILIES",
    "GOAL_OBSERVATION",
    "KitchenActEnv",
    "KitchenActGoalEnv",
    "KitchenFindEnv",
    "KitchenReachEnv",
    "KitchenReachGoalEnv",
]
