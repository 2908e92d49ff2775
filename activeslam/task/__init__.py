"""The active-SLAM task: the world, a particle filter beside it and a reward (R_F, R_aug),
behind the gymnax-style API the learners train on, and behind Gymnasium's (``gym_adapter``)."""

from activeslam.task.env import ActiveSLAMEnv, StepInfo, TaskAutoReset, TaskConfig, TaskParams, TaskState
from activeslam.task.rewards import (
    ETA,
    REWARDS,
    AugmentedReward,
    ExtrinsicReward,
    RewardFn,
    RewardParams,
    extrinsic_reward,
    make_reward,
)

__all__ = [
    "ETA",
    "REWARDS",
    "ActiveSLAMEnv",
    "AugmentedReward",
    "ExtrinsicReward",
    "RewardFn",
    "RewardParams",
    "StepInfo",
    "TaskAutoReset",
    "TaskConfig",
    "TaskParams",
    "TaskState",
    "extrinsic_reward",
    "make_reward",
]
