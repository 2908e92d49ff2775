"""A trainer's finished runs are held: the task's auto-reset step leaves their state as it was."""

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.task import ActiveSLAMEnv


def _leaves_equal(a, b):
    return all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def test_step_held_holds_where_asked_and_steps_as_step_elsewhere():
    env = ActiveSLAMEnv(slam=True, coverage=False, slam_matcher_iters=4, slam_free_samples=4)
    params = env.make_params("env1")
    wrapped = env.auto_reset()
    n = 3
    obs, state = jax.vmap(wrapped.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), n), params)
    step = jax.jit(jax.vmap(wrapped.step, in_axes=(0, 0, 0, None)))
    held = jax.jit(jax.vmap(wrapped.step_held, in_axes=(0, 0, 0, None, 0)))
    hold = jnp.asarray([False, True, False])
    for t in range(8):  # past the first filter update (0.3 m a decision: the fourth)
        keys = jax.random.split(jax.random.key(t + 1), n)
        actions = jnp.zeros(n, jnp.int32)
        _, ref, *_ = step(keys, state, actions, params)
        _, new, *_ = held(keys, state, actions, params, hold)
        for e in (0, 2):  # not held: exactly what step gives
            assert _leaves_equal(jax.tree.map(lambda x: x[e], new), jax.tree.map(lambda x: x[e], ref))
        # Held: every leaf as it was, the particle maps included.
        assert _leaves_equal(jax.tree.map(lambda x: x[1], new), jax.tree.map(lambda x: x[1], state))
        state = jax.tree.map(lambda n_, r: jnp.where(hold.reshape((-1,) + (1,) * (n_.ndim - 1)), n_, r), new, ref)
    assert int(state.slam.n_updates[0]) >= 1 and int(state.slam.n_updates[1]) == 0
