"""Reward hooks: what the learner optimises, computed from the env's reward and info.

A hook is ``reward_fn(reward: f32[E], info: dict) -> f32[E]``, passed to the trainer; the
env's own reward (R_F, Eq. 11) is still logged as the extrinsic return.
"""

from __future__ import annotations

from typing import Callable

import jax.numpy as jnp

from activeslam.uncertainty import criterion as uncertainty_criterion

PAPER_ETA = 0.01  # Table 2 (η = 1 for tabular Q-learning, Sec. 4.1)


def augmented_reward(
    criterion: str = "d", eta: float = PAPER_ETA, covariance_key: str = "covariance"
) -> Callable[[jnp.ndarray, dict], jnp.ndarray]:
    """R_aug (Eq. 12): ``R_F + tanh(η / f(Σ))`` on non-collision steps, ``R_F`` on collisions.

    ``f`` is one of the criteria of :mod:`activeslam.uncertainty` (``t``, ``a``, ``d``,
    ``e``, ``entropy``); ``Σ = info[covariance_key]: f32[E, 3, 3]`` is the SLAM's pose
    covariance, and ``info["collision"]`` marks collisions. Needs an environment that puts
    the SLAM posterior in its info (not available yet).
    """
    f = uncertainty_criterion(criterion)

    def reward_fn(reward: jnp.ndarray, info: dict) -> jnp.ndarray:
        if covariance_key not in info:
            raise KeyError(f"R_aug needs info[{covariance_key!r}] (the SLAM's pose covariance)")
        bonus = jnp.tanh(eta / f(info[covariance_key]))
        return jnp.where(info["collision"], reward, reward + bonus)

    return reward_fn
