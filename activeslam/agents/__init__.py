"""Learners (paper Sec. 2-3): tabular Q-learning, DQN, DDQN and D3QN with prioritized replay,
and the fused, vmapped trainer. They know no world and no task: the trainer receives its env.

Modules: ``networks`` (Q-networks), ``replay`` (uniform / prioritized replay, sum tree),
``losses`` (Eq. 9-10 targets and losses), ``schedules`` (ε, β), ``dqn`` (the deep agents),
``pretrain`` (initialisation on a policy's demonstrations), ``qlearning`` (Alg. 1),
``trainer`` (fused training), ``rollout`` (greedy episodes), ``envs`` (CartPole-v1).
"""

from activeslam.agents.dqn import AGENTS, DQN, DQNConfig, DQNHyper, DQNState, dqn_config
from activeslam.agents.networks import DuelingQNetwork, MLPQNetwork, dueling_q_network, q_network
from activeslam.agents.pretrain import PretrainConfig
from activeslam.agents.qlearning import QLearning, QLearningConfig
from activeslam.agents.replay import (
    ReplayConfig,
    ReplayState,
    replay_add,
    replay_init,
    replay_sample,
    replay_update_priorities,
)
from activeslam.agents.rollout import greedy_rollout
from activeslam.agents.trainer import RunState, StepLog, TrainConfig, Trainer, episodes_from_logs
from activeslam.agents.types import Agent, Transition

__all__ = [
    "AGENTS",
    "DQN",
    "Agent",
    "DQNConfig",
    "DQNHyper",
    "DQNState",
    "DuelingQNetwork",
    "MLPQNetwork",
    "PretrainConfig",
    "QLearning",
    "QLearningConfig",
    "ReplayConfig",
    "ReplayState",
    "RunState",
    "StepLog",
    "TrainConfig",
    "Trainer",
    "Transition",
    "dqn_config",
    "dueling_q_network",
    "episodes_from_logs",
    "greedy_rollout",
    "q_network",
    "replay_add",
    "replay_init",
    "replay_sample",
    "replay_update_priorities",
]
