"""Targets (Eq. 10), losses (Eq. 9), the large-margin loss and the schedules."""

import jax.numpy as jnp
import numpy as np

from activeslam.agents.losses import (
    bootstrap_target,
    double_q_target,
    huber,
    large_margin_loss,
    q_learning_target,
    td_loss,
)
from activeslam.agents.schedules import linear_beta, linear_epsilon
from tests.agents.reference import double_q_target as np_double_q_target

Q_ONLINE = np.array([[1.0, 5.0, 2.0], [0.0, -1.0, 3.0], [4.0, 4.5, 4.4]], np.float32)
Q_TARGET = np.array([[10.0, 2.0, 7.0], [1.0, 6.0, 0.5], [3.0, 1.0, 9.0]], np.float32)
REWARD = np.array([1.0, -0.05, -100.0], np.float32)
DISCOUNT = np.array([0.99, 0.99, 0.0], np.float32)  # the last one is a collision


def test_double_q_target_by_hand():
    # Row 0: argmax online = 1 -> target Q 2.0 -> 1 + 0.99 * 2 = 2.98.
    # Row 1: argmax online = 2 -> 0.5 -> -0.05 + 0.495 = 0.445.
    # Row 2: terminal -> -100.
    y = double_q_target(Q_ONLINE, Q_TARGET, REWARD, DISCOUNT)
    np.testing.assert_allclose(y, [2.98, 0.445, -100.0], rtol=1e-6)
    np.testing.assert_allclose(y, np_double_q_target(Q_ONLINE, Q_TARGET, REWARD, DISCOUNT), rtol=1e-6)


def test_dqn_target_by_hand_and_the_switch():
    y = q_learning_target(Q_TARGET, REWARD, DISCOUNT)
    np.testing.assert_allclose(y, [1 + 9.9, -0.05 + 5.94, -100.0], rtol=1e-6)
    np.testing.assert_allclose(bootstrap_target(True, Q_ONLINE, Q_TARGET, REWARD, DISCOUNT), [2.98, 0.445, -100.0], rtol=1e-6)
    np.testing.assert_allclose(bootstrap_target(jnp.bool_(False), Q_ONLINE, Q_TARGET, REWARD, DISCOUNT), y, rtol=1e-6)


def test_mse_and_huber():
    td = jnp.array([0.5, -2.0, 3.0])
    np.testing.assert_allclose(td_loss(td), (0.25 + 4 + 9) / 3, rtol=1e-6)
    np.testing.assert_allclose(td_loss(td, jnp.array([1.0, 0.5, 0.0])), (0.25 + 2) / 3, rtol=1e-6)
    np.testing.assert_allclose(huber(td), [0.125, 1.5, 2.5], rtol=1e-6)
    np.testing.assert_allclose(td_loss(td, kind="huber"), 4.125 / 3, rtol=1e-6)


def test_large_margin_loss_is_zero_only_when_the_expert_leads_by_the_margin():
    q = jnp.array([[3.0, 1.0, 0.0], [3.0, 2.5, 0.0]])
    expert = jnp.array([0, 0])
    # Row 0 leads by 2 >= 1: 0. Row 1 leads by 0.5: 2.5 + 1 - 3 = 0.5.
    np.testing.assert_allclose(large_margin_loss(q, expert, 1.0), 0.25, rtol=1e-6)
    np.testing.assert_allclose(large_margin_loss(q, jnp.array([2, 2]), 1.0), (4 + 4) / 2, rtol=1e-6)


def test_epsilon_decays_linearly_over_the_first_50_episodes():
    eps = np.asarray([linear_epsilon(e) for e in [0, 1, 25, 49, 50, 51, 400]])
    np.testing.assert_allclose(eps, [1.0, 1 - 0.98 / 50, 0.51, 1 - 0.98 * 49 / 50, 0.02, 0.02, 0.02], atol=1e-6)
    assert np.all(np.diff(eps) <= 0)


def test_beta_anneals_from_0_4_to_1():
    np.testing.assert_allclose([linear_beta(p) for p in [-1.0, 0.0, 0.5, 1.0, 2.0]], [0.4, 0.4, 0.7, 1.0, 1.0], rtol=1e-6)
