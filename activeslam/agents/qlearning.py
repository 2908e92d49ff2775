"""Tabular Q-learning on five discretised laser readings (paper Alg. 1, Sec. 4.1).

The state is five lidar beams evenly spread over the scan (−90°, −45°, 0°, 45°, 90° for the
paper's 100-beam 180° lidar), each binned by ``bin_edges`` (metres); with four edges that is
5⁵ = 3 125 states × 3 actions. The update is Algorithm 1's,
``Q(s, a) ← (1 − α) Q(s, a) + α (r + γ max_a' Q(s', a'))`` with ``Q_t = r`` at a terminal
(collision) step; the time limit is bootstrapped like everywhere else. The table starts at
zero ("arbitrary" in Alg. 1); ε-greedy breaks ties at random.

The paper gives no α, γ or bins: ours are α 0.2, γ 0.9 and edges 0.5/1.0/1.5/2.5 m. The
paper's entropy reward (Eq. 12 with f = entropy, η = 1) is the SLAM environment's
(``EnvConfig(slam=True, reward="aug", criterion="entropy")``, ``eta=1``); the entropy, negative
for this filter's Σ, enters it as ``exp(H)`` (:func:`activeslam.uncertainty.reward_form`), and
with η = 1 the term is then about constant: ``--eta calibrated`` scales η to the filter.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from activeslam.agents.types import Transition


@dataclasses.dataclass(frozen=True)
class QLearningConfig:
    """Attributes:
    readings: beams of the scan used as the state (paper: 5).
    bin_edges: increasing range thresholds (m) that bin each reading.
    learning_rate: α.
    gamma: γ.
    """

    readings: int = 5
    bin_edges: tuple[float, ...] = (0.5, 1.0, 1.5, 2.5)
    learning_rate: float = 0.2
    gamma: float = 0.9

    def __post_init__(self):
        if self.readings < 1:
            raise ValueError(f"readings must be >= 1, got {self.readings}")
        if list(self.bin_edges) != sorted(self.bin_edges) or not self.bin_edges:
            raise ValueError(f"bin_edges must be a non-empty increasing sequence, got {self.bin_edges}")
        if not 0 < self.learning_rate <= 1 or not 0 < self.gamma <= 1:
            raise ValueError("learning_rate and gamma must be in (0, 1]")

    @property
    def num_states(self) -> int:
        return (len(self.bin_edges) + 1) ** self.readings


@struct.dataclass
class QLearningHyper:
    learning_rate: jnp.ndarray  # f32[] α
    gamma: jnp.ndarray  # f32[] γ


@struct.dataclass
class QLearningState:
    """Fields: ``table: f32[num_states, num_actions]``, ``updates: i32[]``, ``hyper``."""

    table: jnp.ndarray
    updates: jnp.ndarray
    hyper: QLearningHyper


class QLearning:
    """Tabular Q-learning with the :class:`~activeslam.agents.types.Agent` interface.

    Args:
      config: :class:`QLearningConfig`.
      num_actions: actions.
      n_beams: beams in an observation (the readings are picked among them).
    """

    name = "qlearning"

    def __init__(self, config: QLearningConfig, num_actions: int, n_beams: int):
        if n_beams < config.readings:
            raise ValueError(f"cannot pick {config.readings} readings from {n_beams} beams")
        self.config = config
        self.num_actions = num_actions
        self.beams = jnp.asarray(np.round(np.linspace(0, n_beams - 1, config.readings)).astype(np.int32))
        self.edges = jnp.asarray(config.bin_edges, jnp.float32)

    def hyper(self) -> QLearningHyper:
        return QLearningHyper(
            learning_rate=jnp.asarray(self.config.learning_rate, jnp.float32),
            gamma=jnp.asarray(self.config.gamma, jnp.float32),
        )

    def discretise(self, obs: jnp.ndarray) -> jnp.ndarray:
        """State index i32[...] of ranges ``obs: f32[..., n_beams]`` (mixed radix over readings)."""
        bins = jnp.searchsorted(self.edges, obs[..., self.beams], side="right")  # [..., readings]
        radix = (len(self.config.bin_edges) + 1) ** jnp.arange(self.config.readings)
        return (bins * radix).sum(-1).astype(jnp.int32)

    def init(self, key: jax.Array, obs_example: jnp.ndarray, hyper: QLearningHyper | None = None) -> QLearningState:
        del key, obs_example
        return QLearningState(
            table=jnp.zeros((self.config.num_states, self.num_actions), jnp.float32),
            updates=jnp.zeros((), jnp.int32),
            hyper=hyper if hyper is not None else self.hyper(),
        )

    def transfer(self, state: QLearningState, source: QLearningState) -> QLearningState:
        """``state`` with ``source``'s table (pre-trained in another map: paper Sec. 4.1)."""
        if source.table.shape != state.table.shape:
            raise ValueError(f"cannot start from a Q-table of shape {source.table.shape}; expected {state.table.shape}")
        return state.replace(table=source.table)

    def pretrain(self, *args, **kwargs):
        raise ValueError("tabular Q-learning has no heuristic initialisation (use init='random')")

    def greedy_action(self, state: QLearningState, obs: jnp.ndarray) -> jnp.ndarray:
        return state.table[self.discretise(obs)].argmax(-1).astype(jnp.int32)

    def act(self, state: QLearningState, obs: jnp.ndarray, key: jax.Array, epsilon: jnp.ndarray) -> jnp.ndarray:
        k_explore, k_random, k_tie = jax.random.split(key, 3)
        q = state.table[self.discretise(obs)]  # [E, A]
        ties = jnp.where(q == q.max(-1, keepdims=True), 0.0, -jnp.inf)
        greedy = jax.random.categorical(k_tie, ties)
        random_action = jax.random.randint(k_random, greedy.shape, 0, self.num_actions)
        explore = jax.random.uniform(k_explore, greedy.shape) < epsilon
        return jnp.where(explore, random_action, greedy).astype(jnp.int32)

    def learn(
        self, state: QLearningState, transition: Transition, key: jax.Array, progress: jnp.ndarray, active: jnp.ndarray
    ) -> tuple[QLearningState, dict]:
        del key, progress
        alpha, gamma = state.hyper.learning_rate, state.hyper.gamma
        s = self.discretise(transition.obs)
        s_next = self.discretise(transition.next_obs)

        def one(table, x):  # Alg. 1, one transition at a time (envs in order)
            s, a, r, s_next, terminal = x
            target = r + jnp.where(terminal, 0.0, gamma * table[s_next].max())
            td = target - table[s, a]
            new = jnp.where(active, (1 - alpha) * table[s, a] + alpha * target, table[s, a])
            return table.at[s, a].set(new), td

        table, td = jax.lax.scan(
            one, state.table, (s, transition.action, transition.reward, s_next, transition.terminated)
        )
        new = state.replace(table=table, updates=state.updates + active.astype(jnp.int32))
        zero = jnp.zeros((), jnp.float32)
        return new, {"loss": jnp.where(active, (td**2).mean(), zero), "q": jnp.where(active, table[s].max(-1).mean(), zero), "updated": active}
