"""Exploration, importance-sampling and step-size schedules (paper Sec. 3.3, Table 2)."""

from __future__ import annotations

import jax.numpy as jnp


def linear_epsilon(
    episode: jnp.ndarray, start: float = 1.0, end: float = 0.02, decay_episodes: float = 50
) -> jnp.ndarray:
    """ε-greedy rate after ``episode`` completed episodes: linear ``start → end`` over the first
    ``decay_episodes`` episodes (``U_e`` = 50), ``end`` afterwards. Returns f32[]."""
    frac = jnp.clip(jnp.asarray(episode, jnp.float32) / max(float(decay_episodes), 1e-9), 0.0, 1.0)
    return jnp.asarray(start + (end - start) * frac, jnp.float32)


def linear_beta(progress: jnp.ndarray, start: float = 0.4, end: float = 1.0) -> jnp.ndarray:
    """PER importance exponent β, linear ``start → end`` as ``progress`` goes 0 → 1 (Schaul et
    al. 2016: annealed to 1 at the end of learning). Returns f32[]."""
    frac = jnp.clip(jnp.asarray(progress, jnp.float32), 0.0, 1.0)
    return jnp.asarray(start + (end - start) * frac, jnp.float32)


def annealed_step_size(learning_rate: jnp.ndarray, progress: jnp.ndarray) -> jnp.ndarray:
    """``learning_rate`` falling linearly to 0 as ``progress`` (the fraction of the run done) goes
    0 → 1, as CleanRL and PureJaxRL anneal PPO's and DQN's step sizes. Returns f32[]."""
    return learning_rate * jnp.clip(1.0 - jnp.asarray(progress, jnp.float32), 0.0, 1.0)
