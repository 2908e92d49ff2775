"""The paper's Q-networks: sizes, LeakyReLU, dueling aggregation, input scaling."""

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.agents.networks import dueling_q_network, q_network


def n_params(params):
    return sum(x.size for x in jax.tree.leaves(params))


def test_dqn_is_two_by_24_with_a_linear_head_of_3():
    net = q_network(3)
    params = net.init(jax.random.key(0), jnp.zeros(100))
    # 100*24+24 + 24*24+24 + 24*3+3
    assert n_params(params) == 2424 + 600 + 75
    assert net.apply(params, jnp.ones((7, 100))).shape == (7, 3)


def test_widths_are_params():
    net = q_network(2, hidden=(64, 32, 16))
    params = net.init(jax.random.key(0), jnp.zeros(4))
    assert n_params(params) == (4 * 64 + 64) + (64 * 32 + 32) + (32 * 16 + 16) + (16 * 2 + 2)


def test_leaky_relu_slope_is_0_01():
    net = q_network(1, hidden=(1,))
    params = net.init(jax.random.key(0), jnp.zeros(1))
    p = jax.tree.map(jnp.zeros_like, params)
    p["params"]["Dense_0"]["kernel"] = jnp.ones((1, 1))
    p["params"]["Dense_1"]["kernel"] = jnp.ones((1, 1))
    np.testing.assert_allclose(net.apply(p, jnp.array([-3.0])), [-0.03], rtol=1e-6)
    np.testing.assert_allclose(net.apply(p, jnp.array([2.0])), [2.0], rtol=1e-6)


def test_dueling_aggregation_q_is_v_plus_centred_advantage():
    net = dueling_q_network(3)
    params = net.init(jax.random.key(1), jnp.zeros(100))
    # Two streams of one hidden layer of 24: V 100*24+24 + 24+1, A 100*24+24 + 24*3+3.
    assert n_params(params) == (2424 + 25) + (2424 + 75)
    obs = jax.random.uniform(jax.random.key(2), (5, 100))
    q = net.apply(params, obs)
    p = params["params"]
    h_v = jax.nn.leaky_relu(obs @ p["value_hidden_0"]["kernel"] + p["value_hidden_0"]["bias"], 0.01)
    v = h_v @ p["value_out"]["kernel"] + p["value_out"]["bias"]
    h_a = jax.nn.leaky_relu(obs @ p["advantage_hidden_0"]["kernel"] + p["advantage_hidden_0"]["bias"], 0.01)
    a = h_a @ p["advantage_out"]["kernel"] + p["advantage_out"]["bias"]
    np.testing.assert_allclose(q, v + a - a.mean(-1, keepdims=True), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(q.mean(-1), v[:, 0], rtol=1e-5, atol=1e-6)


def test_inputs_are_scaled_by_the_max_range():
    scaled = q_network(3, input_scale=0.1)
    plain = q_network(3)
    params = scaled.init(jax.random.key(0), jnp.zeros(100))
    ranges = jax.random.uniform(jax.random.key(3), (4, 100), minval=0.1, maxval=10.0)
    np.testing.assert_allclose(scaled.apply(params, ranges), plain.apply(params, ranges / 10.0), rtol=1e-5, atol=1e-6)
