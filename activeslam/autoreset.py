"""Auto-reset for any gymnax-style environment (the learners' training loop needs one).

``env.reset(key, params) -> (obs, state)`` and
``env.step(key, state, action, params) -> (obs, state, reward, terminated, truncated, info)``;
:class:`AutoResetWrapper` starts a new episode inside ``step`` wherever the old one ended,
and reports the observation that ended it (:class:`AutoResetInfo`: a learner bootstraps
from it on truncation). An environment whose reset can be cheaper than a full ``where``
over its state (the task's particle maps) subclasses the wrapper and overrides
:meth:`AutoResetWrapper.reset_done`, and says so by an ``auto_reset()`` method
(:func:`auto_reset`).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class AutoResetInfo:
    """What an auto-resetting step reports.

    Fields:
      final_obs: the observation the step produced, before any reset (where the episode
        ended, the returned observation is the new episode's first one instead).
      step: the environment's own step info.
    """

    final_obs: jnp.ndarray
    step: Any


class AutoResetWrapper:
    """Resets ``env`` inside ``step`` where it terminated or truncated (jit- and vmap-able)."""

    def __init__(self, env: Any):
        self.env = env

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, key: jax.Array, params: Any):
        return self.env.reset(key, params)

    def step(self, key: jax.Array, state: Any, action: Any, params: Any):
        k_step, k_reset, k_spare = jax.random.split(key, 3)
        obs, next_state, reward, terminated, truncated, info = self.env.step(k_step, state, action, params)
        done = terminated | truncated
        reset_obs, state = self.reset_done(k_reset, k_spare, done, next_state, params)
        return (
            jnp.where(done, reset_obs, obs),
            state,
            reward,
            terminated,
            truncated,
            AutoResetInfo(final_obs=obs, step=info),
        )

    def step_held(self, key: jax.Array, state: Any, action: Any, params: Any, hold: jnp.ndarray):
        """``step``, except that where ``hold`` (bool[]) the state comes back unchanged (a
        trainer's finished runs). An override may do it without reading the whole state."""
        obs, new_state, reward, terminated, truncated, info = self.step(key, state, action, params)
        new_state = jax.tree.map(lambda n, o: jnp.where(hold, o, n), new_state, state)
        return obs, new_state, reward, terminated, truncated, info

    def reset_done(self, key: jax.Array, spare_key: jax.Array, done: jnp.ndarray, state: Any, params: Any):
        """(first observation, state) of a new episode where ``done``; ``state`` elsewhere.

        ``spare_key`` is an independent key for what an override resets beside ``env.reset``."""
        del spare_key
        reset_obs, reset_state = self.env.reset(key, params)
        return reset_obs, jax.tree.map(lambda r, s: jnp.where(done, r, s), reset_state, state)


def auto_reset(env: Any) -> Any:
    """``env.auto_reset()`` where the environment provides its own wrapper, else
    :class:`AutoResetWrapper` around it."""
    own = getattr(env, "auto_reset", None)
    return own() if own is not None else AutoResetWrapper(env)
