"""Bootstrapped targets and TD losses for deep Q-learning (paper Eq. 9–10), and PPO's
advantages and clipped losses.

All functions are per-transition or per-batch pure functions:
``reward: f32[B]``, ``discount: f32[B]`` (γ, or 0 where the episode terminated: a
collision; truncation at the step limit keeps γ, so it is bootstrapped),
``q_next_*: f32[B, A]`` action values at the next observation.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def q_learning_target(q_next_target: jnp.ndarray, reward: jnp.ndarray, discount: jnp.ndarray) -> jnp.ndarray:
    """DQN target ``y = r + γ max_a Q(s', a | θ*)`` (Mnih et al. 2015). Returns f32[B]."""
    return reward + discount * q_next_target.max(-1)


def double_q_target(
    q_next_online: jnp.ndarray, q_next_target: jnp.ndarray, reward: jnp.ndarray, discount: jnp.ndarray
) -> jnp.ndarray:
    """Double-Q target, Eq. 10: ``y = r + γ Q(s', argmax_a Q(s', a | θ) | θ*)``. Returns f32[B]."""
    best = q_next_online.argmax(-1)
    return reward + discount * jnp.take_along_axis(q_next_target, best[..., None], -1)[..., 0]


def bootstrap_target(
    double_q: jnp.ndarray | bool,
    q_next_online: jnp.ndarray,
    q_next_target: jnp.ndarray,
    reward: jnp.ndarray,
    discount: jnp.ndarray,
) -> jnp.ndarray:
    """The double-Q target where ``double_q`` (bool[], may be traced), else the DQN target."""
    return jnp.where(
        double_q,
        double_q_target(q_next_online, q_next_target, reward, discount),
        q_learning_target(q_next_target, reward, discount),
    )


def huber(x: jnp.ndarray, delta: float = 1.0) -> jnp.ndarray:
    """Huber function: ``x²/2`` for ``|x| ≤ δ``, ``δ(|x| − δ/2)`` beyond."""
    a = jnp.abs(x)
    return jnp.where(a <= delta, 0.5 * x**2, delta * (a - 0.5 * delta))


def td_loss(
    td_error: jnp.ndarray, weights: jnp.ndarray | None = None, kind: str = "mse", huber_delta: float = 1.0
) -> jnp.ndarray:
    """Mean (importance-weighted) TD loss over the batch.

    ``kind="mse"`` is Eq. 9, ``(1/n) Σ w_i (y_i − ŷ_i)²``; ``kind="huber"`` replaces the
    square with :func:`huber`. ``td_error = y − ŷ: f32[B]``, ``weights: f32[B]`` (PER
    importance weights, 1 for uniform replay). Returns f32[].
    """
    if kind == "mse":
        per_item = td_error**2
    elif kind == "huber":
        per_item = huber(td_error, huber_delta)
    else:
        raise ValueError(f"unknown TD loss {kind!r}; expected 'mse' or 'huber'")
    if weights is not None:
        per_item = weights * per_item
    return per_item.mean()


def large_margin_loss(q: jnp.ndarray, expert_action: jnp.ndarray, margin: float) -> jnp.ndarray:
    """Large-margin imitation loss (Hester et al. 2018, DQfD Eq. 2), mean over the batch.

    ``max_a [Q(s, a) + m·1(a ≠ a_E)] − Q(s, a_E)`` is zero exactly when the expert's action
    ``a_E: i32[B]`` is greedy by at least ``m``. ``q: f32[B, A]``.
    """
    num_actions = q.shape[-1]
    is_expert = jnp.arange(num_actions) == expert_action[..., None]
    q_expert = jnp.take_along_axis(q, expert_action[..., None], -1)[..., 0]
    return (jnp.max(q + margin * (~is_expert), -1) - q_expert).mean()


# ---------------------------------------------------------------------------- PPO
def gae(
    reward: jnp.ndarray,
    value: jnp.ndarray,
    next_value: jnp.ndarray,
    terminated: jnp.ndarray,
    done: jnp.ndarray,
    gamma: float | jnp.ndarray,
    lam: float | jnp.ndarray,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Generalised advantage estimates (Schulman et al. 2016), time-major ``[T, ...]``.

    ``δ_t = r_t + γ (1 − terminated_t) V(s'_t) − V(s_t)`` with ``s'_t`` the observation the step
    produced *before* any reset (``next_value``), so a time-limit truncation is bootstrapped and
    a collision is not; ``A_t = δ_t + γ λ (1 − done_t) A_{t+1}`` with ``done = terminated |
    truncated`` cutting the sum at every episode end, and ``A_T = 0`` past the rollout (its last
    step bootstraps through ``next_value``). Returns ``(advantages, returns = A + V)``, f32[T, ...].
    """
    not_term = 1.0 - terminated.astype(jnp.float32)
    not_done = 1.0 - done.astype(jnp.float32)
    delta = reward + gamma * not_term * next_value - value

    def back(carry, x):
        d, nd = x
        a = d + gamma * lam * nd * carry
        return a, a

    _, adv = jax.lax.scan(back, jnp.zeros_like(delta[0]), (delta, not_done), reverse=True)
    return adv, adv + value


def clipped_surrogate(ratio: jnp.ndarray, advantage: jnp.ndarray, clip_eps: float | jnp.ndarray) -> jnp.ndarray:
    """PPO's clipped policy loss (Schulman et al. 2017, Eq. 7), to be minimised, mean over the batch:
    ``−mean min(ρ A, clip(ρ, 1 − ε, 1 + ε) A)`` with ``ρ = π(a|s) / π_old(a|s)``."""
    clipped = jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps)
    return -jnp.minimum(ratio * advantage, clipped * advantage).mean()


def value_loss(value: jnp.ndarray, old_value: jnp.ndarray, returns: jnp.ndarray,
               clip_eps: float | jnp.ndarray | None = None) -> jnp.ndarray:
    """``½ mean (V − R)²``; with ``clip_eps`` the clipped form of PPO's reference code,
    ``½ mean max((V − R)², (V_old + clip(V − V_old, −ε, ε) − R)²)``."""
    err = (value - returns) ** 2
    if clip_eps is not None:
        v_clip = old_value + jnp.clip(value - old_value, -clip_eps, clip_eps)
        err = jnp.maximum(err, (v_clip - returns) ** 2)
    return 0.5 * err.mean()
