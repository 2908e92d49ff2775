"""The filter on simulated drives in env1: ATE against dead reckoning, Σ at resampling."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.bench.synthetic_logs import simulate_drive
from activeslam.slam import SLAMConfig, SLAMParams
from activeslam.slam.metrics import absolute_trajectory_error
from activeslam.slam.offline import run_filter_scan
from activeslam.world import WorldEnv

N_SEEDS, N_STEPS = 16, 500


@pytest.fixture(scope="module")
def env1_runs():
    """16 drives of 500 decisions in env1 (default odometry noise) and the filter on each."""
    env = WorldEnv(coverage=False)
    drives = [simulate_drive(jax.random.key(seed), N_STEPS, "env1", env=env) for seed in range(N_SEEDS)]
    assert not any(d.collided for d in drives)
    params = env.make_params("env1")
    origin = params.map.origin - 0.5
    config = SLAMConfig(map_shape=(232, 232))
    increments = jnp.asarray(np.stack([d.increments for d in drives]), jnp.float32)
    ranges = jnp.asarray(np.stack([d.ranges for d in drives]))
    run = jax.jit(
        jax.vmap(
            lambda k, u, r: run_filter_scan(k, params.map.start_pose, origin, u, r, env.beam_angles, SLAMParams(), config=config)
        )
    )
    _, trace = run(jax.random.split(jax.random.key(100), N_SEEDS), increments, ranges)
    mu, sigma, n_eff, resampled, d_opt = (trace[k] for k in ("mu", "sigma", "n_eff", "resampled", "d_opt"))
    return drives, np.asarray(mu), np.asarray(resampled), np.asarray(d_opt), np.asarray(n_eff)


def test_filter_ate_is_at_most_half_of_dead_reckoning(env1_runs):
    drives, mu, *_ = env1_runs
    truth = np.stack([d.poses[1:] for d in drives])
    filt = absolute_trajectory_error(mu, truth)["rmse"]
    dead = absolute_trajectory_error(np.stack([d.odom_poses[1:] for d in drives]), truth)["rmse"]
    assert dead.mean() > 0.2  # the odometry does drift
    assert filt.mean() <= 0.5 * dead.mean(), (filt.mean(), dead.mean())
    # Not only on average: the filter beats dead reckoning on most drives.
    assert np.mean(filt < dead) >= 0.8


def test_resampling_lowers_d_opt(env1_runs):
    _, _, resampled, d_opt, n_eff = env1_runs
    events = [(i, t) for i, t in zip(*np.nonzero(resampled)) if t > 0]
    assert len(events) >= 5
    # Resampling happens exactly when N_eff fell below n/4.
    np.testing.assert_array_equal(resampled, n_eff < 0.25 * 5)
    log_change = np.array([np.log(d_opt[i, t]) - np.log(d_opt[i, t - 1]) for i, t in events])
    assert np.mean(log_change < 0) >= 0.9
    assert np.median(log_change) < -1.0
