"""The task on a pool of maps: each reset draws a map, each step runs on the episode's map,
and the auto-reset draws a new one with the new episode."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.task.env import ActiveSLAMEnv
from activeslam.task.pool import MapPoolEnv
from activeslam.world.io import load_map


@pytest.mark.slow
def test_each_episode_runs_on_the_map_its_reset_drew():
    grids = [load_map("env1"), load_map("env2"), load_map("env3")]
    base = ActiveSLAMEnv()
    pool = MapPoolEnv(base)
    params = pool.make_params(grids)
    assert pool.pool_size(params) == 3 and params.max_steps.shape == ()  # the constants stay shared
    keys = jax.random.split(jax.random.key(0), 24)
    obs, state = jax.vmap(pool.reset, in_axes=(0, None))(keys, params)
    drawn = np.asarray(state.map_index)
    assert set(drawn.tolist()) == {0, 1, 2}  # 24 draws from 3 maps hit all of them
    # Each env's first scan and a few steps equal the same env on its own map alone.
    actions = jnp.asarray([0, 0, 1, 0, 2])
    for i in range(4):
        single = base.make_params(grids[drawn[i]])
        k_map, k_reset = jax.random.split(keys[i])
        o1, s1 = base.reset(k_reset, single)
        np.testing.assert_array_equal(o1, obs[i])
        s_pool = jax.tree.map(lambda x: x[i], state)
        for t, a in enumerate(actions):
            k = jax.random.fold_in(keys[i], t)
            o1, s1, r1, *_ = base.step(k, s1, a, single)
            o2, s_pool, r2, *_ = pool.step(k, s_pool, a, params)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_allclose(s1.pose, s_pool.task.pose)
            assert float(r1) == float(r2)


def test_the_auto_reset_draws_a_new_map_for_a_new_episode():
    grids = [load_map("env1"), load_map("env2")]
    pool = MapPoolEnv(ActiveSLAMEnv())
    params = pool.make_params(grids)
    env = pool.auto_reset()
    keys = jax.random.split(jax.random.key(1), 64)
    _, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    # Drive straight until every env has crashed at least once: the new episodes' maps are drawn anew.
    step = jax.jit(jax.vmap(env.step, in_axes=(0, 0, None, None)))
    before = np.asarray(state.map_index)
    second = np.full(64, -1)
    for t in range(60):
        _, state, _, term, trunc, _ = step(jax.random.split(jax.random.fold_in(keys[0], t), 64), state, 0, params)
        first_end = np.asarray(term | trunc) & (second < 0)
        second = np.where(first_end, np.asarray(state.map_index), second)
    assert (second >= 0).all()  # every env crashed and started a second episode
    # The second episode's map is drawn anew: the other map for about half (64 draws, p = 1/2).
    changed = (second != before).sum()
    assert 15 <= changed <= 49


def test_train_maps_names_a_pool_of_training_seeds_and_refuses_a_bad_spec():
    import pytest

    from activeslam.runs.config import ConfigError, ExperimentConfig
    from activeslam.world.suites import HELDOUT_SEED_BASE

    grids = ExperimentConfig(train_maps="mixed:4").validate().train_grids()
    assert [g.name for g in grids] == ["maze-0", "rooms-1", "maze-2", "rooms-3"]
    assert all("training:" in g.source for g in grids) and HELDOUT_SEED_BASE > 4
    for bad in ("maze", "maze:0", "caves:3", "rooms:-1", "rooms:two"):
        with pytest.raises(ConfigError, match="--train-maps must be KIND:N"):
            ExperimentConfig(train_maps=bad).validate()
