"""ATE after SE(2) alignment against a known transform."""

import numpy as np
import pytest

from activeslam.slam.metrics import (
    absolute_trajectory_error,
    align_se2,
    apply_se2,
    dead_reckoning,
    relative_increments,
)


def _trajectory(n=200, seed=0):
    rng = np.random.default_rng(seed)
    inc = np.stack([rng.uniform(0, 0.3, n), rng.normal(0, 0.02, n), rng.normal(0, 0.2, n)], -1)
    return dead_reckoning(np.array([0.5, -1.0, 0.3]), inc)


def test_alignment_recovers_a_known_rigid_motion():
    est = _trajectory()
    phi, t = 2.1, np.array([3.0, -7.5])
    ref = apply_se2(phi, t, est)
    got_phi, got_t = align_se2(est, ref)
    assert got_phi == pytest.approx(phi - 2 * np.pi if phi > np.pi else phi, abs=1e-9)
    np.testing.assert_allclose(got_t, t, atol=1e-9)
    ate = absolute_trajectory_error(est, ref)
    assert ate["rmse"] < 1e-9 and ate["rot_rmse"] < 1e-9


def test_ate_is_the_rmse_of_the_residual_noise():
    est = _trajectory(2000, seed=1)
    rng = np.random.default_rng(2)
    noise = rng.normal(0, 0.05, (len(est), 2))
    ref = apply_se2(-0.7, np.array([1.0, 2.0]), est)
    ref[:, :2] += noise
    ate = absolute_trajectory_error(est, ref)
    # The alignment can only lower the error; with 2000 points it removes little.
    expected = np.sqrt(np.mean(np.sum(noise**2, -1)))
    assert expected * 0.98 < ate["rmse"] <= expected
    assert ate["max"] >= ate["rmse"] >= ate["mean"] * 0.99


def test_dead_reckoning_and_increments_round_trip():
    poses = _trajectory(50, seed=3)
    again = dead_reckoning(poses[0], relative_increments(poses))
    np.testing.assert_allclose(again, poses, atol=1e-9)


def test_batched_inputs():
    a, b = _trajectory(30, 4), _trajectory(30, 5)
    est = np.stack([a, b])
    ref = np.stack([apply_se2(0.3, np.array([1.0, 0.0]), a), b])
    ate = absolute_trajectory_error(est, ref)
    assert ate["rmse"].shape == (2,)
    assert ate["rmse"][0] < 1e-9 and ate["rmse"][1] < 1e-9


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError, match="must both be"):
        absolute_trajectory_error(np.zeros((5, 3)), np.zeros((6, 3)))
