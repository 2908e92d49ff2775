"""Uniform and prioritized replay against NumPy references (Schaul et al. 2016)."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activeslam.agents.replay import (
    ReplayConfig,
    replay_add,
    replay_init,
    replay_sample,
    replay_update_priorities,
    sum_tree_find,
    sum_tree_get,
    sum_tree_init,
    sum_tree_set,
    sum_tree_total,
)
from tests.agents.reference import per_probabilities, per_weights

ITEM = {"obs": jnp.zeros(3), "action": jnp.zeros((), jnp.int32)}


def batch(values):
    values = jnp.asarray(values, jnp.float32)
    return {"obs": jnp.stack([values] * 3, -1), "action": values.astype(jnp.int32)}


def filled(cfg, n):
    buf = replay_init(cfg, ITEM)
    return replay_add(cfg, buf, batch(np.arange(n)))


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0.0, 50.0, width=32), min_size=1, max_size=40), st.data())
def test_sum_tree_find_matches_a_prefix_sum_search(values, data):
    width = data.draw(st.sampled_from([None, 1, 3, 64]))
    tree = sum_tree_init(len(values), width)
    tree = sum_tree_set(tree, jnp.arange(len(values)), jnp.asarray(values, jnp.float32))
    total = float(np.sum(np.asarray(values, np.float32), dtype=np.float64))
    np.testing.assert_allclose(float(sum_tree_total(tree)), total, rtol=1e-5, atol=1e-5)
    if total == 0:
        return
    cums = np.cumsum(np.asarray(values, np.float64))
    fracs = data.draw(st.lists(st.floats(0.0, 0.999), min_size=1, max_size=10))
    mass = np.asarray(fracs) * total
    found = np.asarray(sum_tree_find(tree, jnp.asarray(mass, jnp.float32)))
    for m, f in zip(mass, found):
        # The leaf's interval [cum_before, cum_after) holds m, up to float32 round-off.
        lo = cums[f] - values[f]
        assert lo - 1e-3 * total <= m <= cums[f] + 1e-3 * total
        assert values[f] > 0


def test_sum_tree_sums_are_recomputed_not_incremented():
    tree = sum_tree_init(8, width=2)
    for v in [1.0, 5.0, 2.0]:
        tree = sum_tree_set(tree, jnp.array([2, 2, 7]), jnp.array([v, v, 1.0]))
    np.testing.assert_allclose(np.asarray(tree.sums), [0, 2, 0, 1])
    np.testing.assert_allclose(np.asarray(sum_tree_get(tree, jnp.arange(8))), [0, 0, 2, 0, 0, 0, 0, 1])
    assert float(sum_tree_total(tree)) == 3.0


def test_uniform_ring_order_and_size():
    cfg = ReplayConfig(capacity=5)
    buf = filled(cfg, 3)
    assert int(buf.size) == 3 and int(buf.position) == 3
    buf = replay_add(cfg, buf, batch([10, 11, 12, 13]))
    assert int(buf.size) == 5 and int(buf.position) == 2
    np.testing.assert_array_equal(np.asarray(buf.items["action"]), [12, 13, 2, 10, 11])


def test_masked_add_is_a_no_op():
    cfg = ReplayConfig(capacity=8, prioritized=True)
    buf = filled(cfg, 3)
    same = replay_add(cfg, buf, batch([7, 7]), mask=False)
    chex.assert_trees_all_equal(same, buf)
    idx = jnp.array([0, 1])
    chex.assert_trees_all_equal(replay_update_priorities(cfg, buf, idx, jnp.array([9.0, 9.0]), mask=False), buf)


def test_uniform_sampling_frequencies():
    cfg = ReplayConfig(capacity=16)
    buf = filled(cfg, 10)
    keys = jax.random.split(jax.random.key(0), 2000)
    idx, items, w = jax.vmap(lambda k: replay_sample(cfg, buf, k, 32))(keys)
    np.testing.assert_array_equal(np.asarray(items["action"]), np.asarray(idx))
    freq = np.bincount(np.asarray(idx).ravel(), minlength=16) / idx.size
    assert freq[10:].sum() == 0
    np.testing.assert_allclose(freq[:10], 0.1, atol=0.005)
    assert np.all(np.asarray(w) == 1.0)


def test_per_sampling_frequencies_and_weights_match_numpy():
    cfg = ReplayConfig(capacity=12, prioritized=True)  # 4 nodes of 4 leaves, 2 unused
    n = 10
    buf = filled(cfg, n)
    td = np.array([0.0, 0.1, 0.5, 1.0, 2.0, 3.0, 0.05, 8.0, 0.3, 1.5], np.float32)
    buf = replay_update_priorities(cfg, buf, jnp.arange(n), jnp.asarray(td))
    probs = per_probabilities(td, cfg.alpha, cfg.priority_eps)

    beta = 0.4
    keys = jax.random.split(jax.random.key(1), 4000)
    idx, items, w = jax.jit(jax.vmap(lambda k: replay_sample(cfg, buf, k, 64, beta)))(keys)
    idx, w = np.asarray(idx), np.asarray(w)
    freq = np.bincount(idx.ravel(), minlength=16) / idx.size
    assert freq[n:].sum() == 0
    # 256 000 draws: the standard error of a frequency is below 0.001.
    np.testing.assert_allclose(freq[:n], probs, atol=0.004)
    # The smallest priority, (1e-6)^0.6, is sampled about as often as it should be.
    assert freq[0] < 0.002
    for b in range(5):
        np.testing.assert_allclose(w[b], per_weights(probs[idx[b]], n, beta), rtol=2e-4)


def test_new_items_enter_at_the_max_priority():
    cfg = ReplayConfig(capacity=8, prioritized=True)
    buf = filled(cfg, 2)
    np.testing.assert_allclose(np.asarray(sum_tree_get(buf.tree, jnp.arange(2))), [1.0, 1.0])
    buf = replay_update_priorities(cfg, buf, jnp.array([0, 1]), jnp.array([10.0, 0.0]))
    p_max = (10.0 + 1e-6) ** 0.6
    np.testing.assert_allclose(float(buf.max_priority), p_max, rtol=1e-6)
    buf = replay_add(cfg, buf, batch([5]))
    np.testing.assert_allclose(float(sum_tree_get(buf.tree, jnp.array([2]))[0]), p_max, rtol=1e-6)
    np.testing.assert_allclose(float(sum_tree_total(buf.tree)), 2 * p_max + 1e-6**0.6, rtol=1e-6)
    # A smaller later TD error does not lower the running max.
    buf = replay_update_priorities(cfg, buf, jnp.array([0]), jnp.array([0.5]))
    np.testing.assert_allclose(float(buf.max_priority), p_max, rtol=1e-6)


def test_priorities_are_not_truncated_to_integers():
    """flashbax 0.1.3's flaw: new priorities were cast to integers."""
    cfg = ReplayConfig(capacity=4, prioritized=True)
    buf = filled(cfg, 1)
    buf = replay_update_priorities(cfg, buf, jnp.array([0]), jnp.array([2.3]))
    buf = replay_add(cfg, buf, batch([1]))
    expected = (2.3 + 1e-6) ** 0.6  # 1.648..., not 1
    np.testing.assert_allclose(np.asarray(sum_tree_get(buf.tree, jnp.arange(2))), [expected, expected], rtol=1e-6)


@pytest.mark.parametrize("prioritized", [False, True])
def test_a_jitted_replay_step_compiles_once(prioritized):
    chex.clear_trace_counter()
    cfg = ReplayConfig(capacity=32, prioritized=prioritized)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def step(buf, key, value):
        buf = replay_add(cfg, buf, batch(jnp.full(2, value)))
        idx, _, _ = replay_sample(cfg, buf, key, 4, 0.5)
        return replay_update_priorities(cfg, buf, idx, jnp.full(4, value))

    buf = replay_init(cfg, ITEM)
    for i in range(4):
        buf = step(buf, jax.random.key(i), jnp.float32(i))
    assert int(buf.size) == 8
