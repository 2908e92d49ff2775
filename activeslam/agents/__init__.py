"""Learners (paper Sec. 2-3): tabular Q-learning, DQN, DDQN and D3QN with prioritized replay,
a reactive heuristic, and the fused, vmapped trainer behind ``python -m experiments.train``.

Modules: ``networks`` (Q-networks), ``replay`` (uniform / prioritized replay, sum tree),
``losses`` (Eq. 9-10 targets and losses), ``schedules`` (ε, β), ``dqn`` (the deep agents),
``pretrain`` (heuristic initialisation), ``qlearning`` (Alg. 1),
``trainer`` (fused training), ``experiment`` (workdir, logs, checkpoints, resume),
``tensorboard`` (event files), ``benchmark`` (throughput), ``envs`` (CartPole-v1).
"""

import importlib

# Lazy exports: ``import activeslam.agents.heuristic`` (used by the world and the SLAM) stays
# free of the learners' imports, and no import cycle can form through this package.
_EXPORTS = {
    "dqn": ["AGENTS", "DQN", "DQNConfig", "DQNHyper", "DQNState", "dqn_config"],
    "heuristic": ["reactive_action"],
    "networks": ["DuelingQNetwork", "MLPQNetwork", "dueling_q_network", "q_network"],
    "pretrain": ["PretrainConfig"],
    "qlearning": ["QLearning", "QLearningConfig"],
    "replay": ["ReplayConfig", "ReplayState", "replay_add", "replay_init", "replay_sample", "replay_update_priorities"],
    "trainer": ["RunState", "StepLog", "TrainConfig", "Trainer", "episodes_from_logs"],
    "types": ["Agent", "Transition"],
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name):
    if name in _WHERE:
        return getattr(importlib.import_module(f"activeslam.agents.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'activeslam.agents' has no attribute {name!r}")
