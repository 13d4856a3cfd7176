"""Gymnasium environments in the kitchens, one module each, registered when `kitchen_sim` is
imported: `KitchenReach-v1` and `KitchenReachGoal-v1` (reach what detections point to),
`KitchenFind-v1` (look around, then reach), `KitchenAct-v1` and `KitchenActGoal-v1` (reach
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
