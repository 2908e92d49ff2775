"""Tabular Q-learning (Alg. 1): discretisation, the update by hand, terminal handling, ε-greedy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.agents.qlearning import QLearning, QLearningConfig
from activeslam.agents.types import Transition


def scan_with(readings, n_beams=100, fill=5.0):
    """A scan whose five state beams (0, 25, 50, 74, 99) read ``readings``."""
    obs = np.full(n_beams, fill, np.float32)
    obs[[0, 25, 50, 74, 99]] = readings
    return jnp.asarray(obs)


def test_five_readings_discretised_in_mixed_radix():
    agent = QLearning(QLearningConfig(), 3, 100)
    assert agent.config.num_states == 5**5 == 3125
    np.testing.assert_array_equal(np.asarray(agent.beams), [0, 25, 50, 74, 99])
    # Bins by edges 0.5 / 1.0 / 1.5 / 2.5 m: 0.3 -> 0, 0.7 -> 1, 1.2 -> 2, 2.0 -> 3, 9.0 -> 4.
    s = agent.discretise(scan_with([0.3, 0.7, 1.2, 2.0, 9.0]))
    assert int(s) == 0 + 1 * 5 + 2 * 25 + 3 * 125 + 4 * 625
    assert int(agent.discretise(scan_with([1.0, 0.0, 0.0, 0.0, 0.0]))) == 2  # an edge belongs to the upper bin
    batch = jnp.stack([scan_with([0.3] * 5), scan_with([9.0] * 5)])
    np.testing.assert_array_equal(np.asarray(agent.discretise(batch)), [0, 3124])


def test_update_matches_algorithm_1_by_hand():
    agent = QLearning(QLearningConfig(learning_rate=0.5, gamma=0.9), 3, 100)
    state = agent.init(jax.random.key(0), jnp.zeros(100))
    s, s2 = scan_with([9.0] * 5), scan_with([0.3] * 5)
    table = state.table.at[0].set(jnp.array([2.0, 4.0, 1.0]))  # Q(s', .) for s2 (state 0)
    table = table.at[3124, 1].set(10.0)
    state = state.replace(table=table)
    t = Transition(obs=jnp.stack([s, s]), action=jnp.array([1, 1]), reward=jnp.array([1.0, -100.0]),
                   next_obs=jnp.stack([s2, s2]), terminated=jnp.array([False, True]))
    new, metrics = agent.learn(state, t, jax.random.key(1), 0.0, jnp.array(True))
    # First: Q = 0.5 * 10 + 0.5 * (1 + 0.9 * 4) = 7.3; then, terminal: 0.5 * 7.3 + 0.5 * (-100) = -46.35.
    np.testing.assert_allclose(float(new.table[3124, 1]), -46.35, rtol=1e-6)
    assert int(new.updates) == 1 and bool(metrics["updated"])
    same, _ = agent.learn(state, t, jax.random.key(1), 0.0, jnp.array(False))
    np.testing.assert_array_equal(np.asarray(same.table), np.asarray(state.table))


def test_epsilon_greedy_and_random_tie_breaking():
    agent = QLearning(QLearningConfig(), 3, 100)
    state = agent.init(jax.random.key(0), jnp.zeros(100))
    obs = jnp.tile(scan_with([9.0] * 5), (3000, 1))  # one op (stacking 3,000 arrays takes seconds)
    act = jax.jit(agent.act)  # one program for the three calls
    # An all-zero table: greedy ties are broken uniformly.
    counts = np.bincount(np.asarray(act(state, obs, jax.random.key(1), 0.0)), minlength=3) / 3000
    np.testing.assert_allclose(counts, 1 / 3, atol=0.04)
    state = state.replace(table=state.table.at[3124, 2].set(1.0))
    assert np.all(np.asarray(act(state, obs, jax.random.key(2), 0.0)) == 2)
    assert int(agent.greedy_action(state, obs[:1])[0]) == 2
    explored = np.asarray(act(state, obs, jax.random.key(3), 0.3))
    # ε = 0.3: a random action (2 with prob. 1/3) 30 % of the time.
    np.testing.assert_allclose((explored != 2).mean(), 0.3 * 2 / 3, atol=0.03)


def test_config_is_checked():
    with pytest.raises(ValueError, match="increasing"):
        QLearningConfig(bin_edges=(1.0, 0.5))
    with pytest.raises(ValueError, match="readings"):
        QLearning(QLearningConfig(readings=8), 3, 5)
