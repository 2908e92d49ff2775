"""Types shared by the learners."""

from __future__ import annotations

from typing import Any, Callable, Protocol

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class Transition:
    """A batch of transitions ``(s, a, r, s', e)`` (paper Alg. 2), leading axis ``[E]``.

    Fields:
      obs: f32[E, *obs_shape] observation s_t.
      action: i32[E] action a_t.
      reward: f32[E] reward r_t the learner optimises (the env's, or a reward hook's).
      next_obs: f32[E, *obs_shape] observation s_{t+1} *before* any auto-reset.
      terminated: bool[E] e_t: s_{t+1} is terminal (a collision). A time-limit truncation is
        not terminal: the learner bootstraps through it.
    """

    obs: jnp.ndarray
    action: jnp.ndarray
    reward: jnp.ndarray
    next_obs: jnp.ndarray
    terminated: jnp.ndarray


class Agent(Protocol):
    """What the trainer needs from a learner; every method is pure and per run (vmap outside).

    ``state`` holds everything that changes while learning (and the run's hyper-parameters
    that may differ between vmapped variants of the same shape).
    """

    name: str

    def hyper(self) -> Any:
        """The default per-run hyper-parameters (a pytree: runs vmapped side by side may differ)."""

    def init(self, key: jax.Array, obs_example: jnp.ndarray, hyper: Any = None) -> Any:
        """A fresh learner state for observations shaped like ``obs_example`` f32[E, ...]."""

    def pretrain(self, state: Any, key: jax.Array, env: Any, env_params: Any,
                 policy: Callable[[jnp.ndarray], jnp.ndarray]) -> tuple[Any, dict]:
        """``state`` fitted to ``policy`` (obs -> i32[] action) on rollouts of ``env``, and the
        fit's metrics (the paper's non-random initialisation)."""

    def act(self, state: Any, obs: jnp.ndarray, key: jax.Array, epsilon: jnp.ndarray) -> jnp.ndarray:
        """ε-greedy actions i32[E] for observations [E, ...]."""

    def greedy_action(self, state: Any, obs: jnp.ndarray) -> jnp.ndarray:
        """Greedy actions i32[E] (test time)."""

    def transfer(self, state: Any, source: Any) -> Any:
        """``state`` with the learned parts of ``source`` (an earlier run's state, same shapes)."""

    def learn(
        self, state: Any, transition: Transition, key: jax.Array, progress: jnp.ndarray, active: jnp.ndarray
    ) -> tuple[Any, dict]:
        """Store a batch of transitions and update; a no-op where ``active`` is False.
        ``progress`` is the fraction of the run's episodes done (for β annealing)."""


def check_same_shapes(mine: Any, theirs: Any) -> None:
    """Raise ``ValueError`` unless two parameter pytrees have one structure and equal leaf shapes
    (a learner starting from another run's network: ``--init-from``)."""
    a = jax.tree.map(lambda x: tuple(x.shape), mine)
    b = jax.tree.map(lambda x: tuple(x.shape), theirs)
    if jax.tree.structure(mine) != jax.tree.structure(theirs) or a != b:
        raise ValueError("cannot start from a network of other shapes (another agent or widths)")
