"""Q-networks of the paper (Sec. 3.3): the DQN multilayer perceptron and the dueling network.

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
import jax.numpy as jnp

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
