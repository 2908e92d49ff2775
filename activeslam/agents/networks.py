"""Q-networks of the paper (Sec. 3.3): the DQN multilayer perceptron and the dueling network;
and PPO's actor-critic.

Both map an observation ``obs: f32[..., n_in]`` to action values ``q: f32[..., n_actions]``.
Inputs are multiplied by ``input_scale`` first: for the lidar, ``1 / max_range`` (10 m), so the
ranges enter in [0.01, 1]; for other environments 1.

Example::

    import jax, jax.numpy as jnp
    net = q_network(num_actions=3, input_scale=0.1)          # DQN / DDQN
    params = net.init(jax.random.key(0), jnp.zeros(100))
    q = net.apply(params, jnp.ones(100))                     # f32[3]
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

LEAKY_SLOPE = 0.01  # Sec. 3.3: LeakyReLU with negative slope 0.01


class MLPQNetwork(nn.Module):
    """DQN/DDQN network: ``len(hidden)`` LeakyReLU layers and a linear head (paper: 2 × 24)."""

    num_actions: int
    hidden: Sequence[int] = (24, 24)
    input_scale: float = 1.0
    negative_slope: float = LEAKY_SLOPE

    @nn.compact
    def __call__(self, obs: jnp.ndarray) -> jnp.ndarray:
        x = obs * self.input_scale
        for width in self.hidden:
            x = nn.leaky_relu(nn.Dense(width)(x), self.negative_slope)
        return nn.Dense(self.num_actions)(x)


class DuelingQNetwork(nn.Module):
    """Dueling network (Wang et al. 2016; paper Sec. 3.3).

    Two streams read the input: V (hidden LeakyReLU layers, then a linear 1) and A (hidden
    layers, then a linear ``num_actions``); ``Q = V + A - mean_a A``. The paper gives each
    stream one hidden layer of 24.
    """

    num_actions: int
    hidden: Sequence[int] = (24,)
    input_scale: float = 1.0
    negative_slope: float = LEAKY_SLOPE

    @nn.compact
    def __call__(self, obs: jnp.ndarray) -> jnp.ndarray:
        x = obs * self.input_scale

        def stream(out: int, name: str) -> jnp.ndarray:
            h = x
            for i, width in enumerate(self.hidden):
                h = nn.leaky_relu(nn.Dense(width, name=f"{name}_hidden_{i}")(h), self.negative_slope)
            return nn.Dense(out, name=f"{name}_out")(h)

        value = stream(1, "value")
        advantage = stream(self.num_actions, "advantage")
        return value + advantage - advantage.mean(-1, keepdims=True)


def q_network(num_actions: int, hidden: Sequence[int] = (24, 24), input_scale: float = 1.0) -> MLPQNetwork:
    """The paper's DQN network (defaults: 2 × 24, LeakyReLU 0.01, linear head)."""
    return MLPQNetwork(num_actions=num_actions, hidden=tuple(hidden), input_scale=input_scale)


def dueling_q_network(num_actions: int, hidden: Sequence[int] = (24,), input_scale: float = 1.0) -> DuelingQNetwork:
    """The paper's dueling network (defaults: one hidden layer of 24 per stream)."""
    return DuelingQNetwork(num_actions=num_actions, hidden=tuple(hidden), input_scale=input_scale)


def orthonormal_columns(a: jnp.ndarray) -> jnp.ndarray:
    """The Q of ``a = QR`` with R's diagonal positive (``a: f32[n, k]``, n ≥ k, full rank), by
    Gram-Schmidt with one re-orthogonalisation ("twice is enough"), in matrix products only.

    LAPACK's QR (``jnp.linalg.qr``) is a custom call on the CPU, and several batched ones in one
    program (an actor-critic's initialisation under ``vmap`` over runs) can deadlock XLA's CPU
    thread pool; this has no custom call."""
    n, k = a.shape

    def column(j, q):
        v = a[:, j]
        for _ in range(2):  # the columns of q from j on are still zero
            v = v - q @ (q.T @ v)
        return q.at[:, j].set(v / jnp.linalg.norm(v))

    return jax.lax.fori_loop(0, k, column, jnp.zeros((n, k), a.dtype))


def orthogonal(gain: float = 1.0):
    """Orthogonal initialisation (Saxe et al. 2014) of a kernel ``[..., out]``, as
    ``jax.nn.initializers.orthogonal(gain)`` defines it (orthonormal columns, or rows where there
    are more columns than rows, times ``gain``), computed by :func:`orthonormal_columns`."""

    def init(key, shape, dtype=jnp.float32):
        rows, cols = int(np.prod(shape[:-1])), shape[-1]
        a = jax.random.normal(key, (max(rows, cols), min(rows, cols)), dtype)
        q = orthonormal_columns(a)
        q = q if rows >= cols else q.T
        return (gain * q).reshape(shape).astype(dtype)

    return init


class ActorCritic(nn.Module):
    """PPO's policy and value networks, two separate MLPs on the same input (as PureJaxRL and
    CleanRL build them): ``len(hidden)`` tanh layers each, orthogonal weights (gain √2 in the
    hidden layers, 0.01 on the policy's logits, 1 on the value), zero biases.

    Returns ``(logits f32[..., num_actions], value f32[...])``.
    """

    num_actions: int
    hidden: Sequence[int] = (64, 64)
    input_scale: float = 1.0

    @nn.compact
    def __call__(self, obs: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
        x = obs * self.input_scale

        def dense(width: int, gain: float, name: str) -> nn.Dense:
            return nn.Dense(width, kernel_init=orthogonal(gain),
                            bias_init=nn.initializers.zeros, name=name)

        def mlp(name: str) -> jnp.ndarray:
            h = x
            for i, width in enumerate(self.hidden):
                h = nn.tanh(dense(width, np.sqrt(2.0), f"{name}_hidden_{i}")(h))
            return h

        logits = dense(self.num_actions, 0.01, "policy_out")(mlp("policy"))
        value = dense(1, 1.0, "value_out")(mlp("value"))[..., 0]
        return logits, value


def actor_critic(num_actions: int, hidden: Sequence[int] = (64, 64), input_scale: float = 1.0) -> ActorCritic:
    """PPO's actor-critic (defaults: two tanh layers of 64 per network)."""
    return ActorCritic(num_actions=num_actions, hidden=tuple(hidden), input_scale=input_scale)
