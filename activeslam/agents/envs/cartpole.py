"""CartPole-v1 in pure JAX, with the gymnax-1.0 API (Barto, Sutton & Anderson 1983).

The dynamics, constants, start distribution, termination (|x| > 2.4 m, |θ| > 12°) and the
500-step limit are Gymnasium's ``CartPole-v1`` (Euler integration, τ = 0.02 s). Reward 1 per
step, the terminating one included; "solved" is a mean return of 475 over 100 episodes.

Example::

    env = CartPole()
    obs, state = env.reset(jax.random.key(0), env.default_params)
    obs, state, reward, terminated, truncated, info = env.step(key, state, 1, env.default_params)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class CartPoleParams:
    gravity: float = 9.8
    masscart: float = 1.0
    masspole: float = 0.1
    length: float = 0.5  # half the pole's length (m)
    force_mag: float = 10.0
    tau: float = 0.02  # s per step
    theta_threshold: float = 12 * 2 * jnp.pi / 360
    x_threshold: float = 2.4
    max_steps: int = 500


@struct.dataclass
class CartPoleState:
    x: jnp.ndarray
    x_dot: jnp.ndarray
    theta: jnp.ndarray
    theta_dot: jnp.ndarray
    time: jnp.ndarray


class CartPole:
    """CartPole-v1 (2 actions: push left, push right; 4 observations)."""

    num_actions = 2
    observation_shape = (4,)

    @property
    def default_params(self) -> CartPoleParams:
        return CartPoleParams()

    def reset(self, key: jax.Array, params: CartPoleParams) -> tuple[jnp.ndarray, CartPoleState]:
        x = jax.random.uniform(key, (4,), minval=-0.05, maxval=0.05)
        state = CartPoleState(x=x[0], x_dot=x[1], theta=x[2], theta_dot=x[3], time=jnp.zeros((), jnp.int32))
        return self.observe(state), state

    def step(self, key: jax.Array, state: CartPoleState, action, params: CartPoleParams):
        del key  # deterministic dynamics
        p = params
        force = jnp.where(action == 1, p.force_mag, -p.force_mag)
        total_mass = p.masscart + p.masspole
        polemass_length = p.masspole * p.length
        cos, sin = jnp.cos(state.theta), jnp.sin(state.theta)
        temp = (force + polemass_length * state.theta_dot**2 * sin) / total_mass
        theta_acc = (p.gravity * sin - cos * temp) / (p.length * (4.0 / 3.0 - p.masspole * cos**2 / total_mass))
        x_acc = temp - polemass_length * theta_acc * cos / total_mass
        new = CartPoleState(
            x=state.x + p.tau * state.x_dot,
            x_dot=state.x_dot + p.tau * x_acc,
            theta=state.theta + p.tau * state.theta_dot,
            theta_dot=state.theta_dot + p.tau * theta_acc,
            time=state.time + 1,
        )
        terminated = (jnp.abs(new.x) > p.x_threshold) | (jnp.abs(new.theta) > p.theta_threshold)
        truncated = (new.time >= p.max_steps) & ~terminated
        reward = jnp.ones((), jnp.float32)
        return self.observe(new), new, reward, terminated, truncated, {}

    @staticmethod
    def observe(state: CartPoleState) -> jnp.ndarray:
        return jnp.stack([state.x, state.x_dot, state.theta, state.theta_dot]).astype(jnp.float32)
