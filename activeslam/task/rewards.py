"""The rewards of the active-SLAM task (Placed & Castellanos 2020, Sec. 3.2).

* R_F (Eq. 11): −100 on a collision, +1 for a forward action (ω = 0), −0.05 for a turn.
* R_aug (Eq. 12): R_F plus ``tanh(η / f(Σ))`` on non-collision steps, ``f`` an optimality
  criterion of the filter's pose covariance (D-opt by default; any of
  :data:`activeslam.uncertainty.CRITERIA`, the entropy H as ``exp(H)``:
  :func:`activeslam.uncertainty.reward_form`).

A reward is a small frozen object (static under jit: which terms, which criterion) called
with the step's world info, the filter's criteria and the numbers in :class:`RewardParams`
(a pytree: vmap over ``eta`` to sweep it). This module is the one home of η's default.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import jax.numpy as jnp
from flax import struct

from activeslam import uncertainty
from activeslam.world.env import WorldInfo

ETA = 0.01
"""η of R_aug (Eq. 12) for the deep agents (paper Table 2)."""
ETA_QLEARNING = 1.0
"""η of the tabular Q-learning experiment, whose criterion is the entropy (paper Sec. 4.1)."""


@struct.dataclass
class RewardParams:
    """The rewards' numbers (pytree leaves)."""

    collision: float = -100.0  # Eq. 11
    forward: float = 1.0  # Eq. 11, omega = 0
    turn: float = -0.05  # Eq. 11, omega != 0
    eta: float = ETA  # Eq. 12


def extrinsic_reward(info: WorldInfo, params: RewardParams) -> jnp.ndarray:
    """R_F (Eq. 11) of one decision, on the commanded angular velocity: f32[]."""
    turn = jnp.where(info.command[1] == 0, params.forward, params.turn)
    return jnp.where(info.collision, params.collision, turn)


class RewardFn(Protocol):
    """``(world info, criteria {record key: f32[]} or None, params) -> f32[]``."""

    needs_filter: bool

    def __call__(self, info: WorldInfo, criteria: dict | None, params: RewardParams) -> jnp.ndarray: ...


@dataclasses.dataclass(frozen=True)
class ExtrinsicReward:
    """R_F (Eq. 11): driving without collisions, preferring straight motion."""

    name = "extrinsic"
    needs_filter = False

    def __call__(self, info: WorldInfo, criteria: dict | None, params: RewardParams) -> jnp.ndarray:
        return extrinsic_reward(info, params)


@dataclasses.dataclass(frozen=True)
class AugmentedReward:
    """R_aug (Eq. 12): R_F + tanh(η / f(Σ)) on non-collision steps, ``f`` = ``criterion`` in its
    positive reward form (:func:`activeslam.uncertainty.reward_form`)."""

    criterion: str = "d"
    name = "aug"
    needs_filter = True

    def __post_init__(self):
        uncertainty.criterion(self.criterion)  # raises, listing the valid names

    def __call__(self, info: WorldInfo, criteria: dict | None, params: RewardParams) -> jnp.ndarray:
        extrinsic = extrinsic_reward(info, params)
        f = uncertainty.reward_form(self.criterion, criteria[uncertainty.criterion_key(self.criterion)])
        return jnp.where(info.collision, extrinsic, extrinsic + jnp.tanh(params.eta / f))


REWARDS = {"extrinsic": ExtrinsicReward, "aug": AugmentedReward}
"""The rewards by the name the CLI and the Gymnasium adapter use."""


def make_reward(name: str, criterion: str | None = None) -> RewardFn:
    """The reward called ``name`` ("extrinsic" or "aug"); ``criterion`` only for "aug"."""
    if name not in REWARDS:
        raise ValueError(f"reward must be one of {', '.join(map(repr, REWARDS))}, got {name!r}")
    if name == "aug":
        return AugmentedReward(criterion or "d")
    if criterion is not None:
        raise ValueError("a criterion applies to reward 'aug' only (R_F has no uncertainty term)")
    return ExtrinsicReward()
