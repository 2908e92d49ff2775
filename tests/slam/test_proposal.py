"""The Gaussian proposal: the Laplace fit of a log-likelihood, and what it does in the filter."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.slam import SLAMConfig, SLAMParams, grid, scan_matcher

H = jnp.asarray([0.05, 0.05, 0.05], jnp.float32)


def _quadratic(mean, cov):
    prec = jnp.asarray(np.linalg.inv(cov), jnp.float32)
    mean = jnp.asarray(mean, jnp.float32)
    return lambda q: -0.5 * (q - mean) @ prec @ (q - mean) - 7.0


def test_the_fit_of_a_quadratic_is_its_gaussian():
    # A correlated covariance, every direction tighter than one step (std 1-3 cm, 0.01 rad).
    a = np.array([[1.0, 0.4, 0.1], [0.0, 1.0, -0.3], [0.0, 0.0, 1.0]])
    cov = a @ np.diag([0.03, 0.012, 0.01]) ** 2 @ a.T
    mean = np.array([1.0, -2.0, 0.3])
    scale, sigma, log_ev = scan_matcher.laplace_fit(_quadratic(mean, cov), jnp.asarray(mean, jnp.float32), H)
    np.testing.assert_allclose(np.asarray(sigma), cov, rtol=2e-3, atol=1e-8)
    np.testing.assert_allclose(np.asarray(scale @ scale.T), np.asarray(sigma), rtol=1e-5, atol=1e-9)
    # loglik(mode) + ½ log det Σ (the Gaussian's integral up to a constant).
    assert float(log_ev) == pytest.approx(-7.0 + 0.5 * np.log(np.linalg.det(cov)), abs=2e-3)


def test_an_unconstrained_direction_gets_one_step():
    # Flat along x (a corridor's axis), tight in y and theta.
    cov = np.diag([1e6, 0.01**2, 0.004**2])
    _, sigma, _ = scan_matcher.laplace_fit(_quadratic([0, 0, 0], cov), jnp.zeros(3), H)
    np.testing.assert_allclose(np.sqrt(np.diag(np.asarray(sigma))), [0.05, 0.01, 0.004], rtol=2e-3)
    # A log-likelihood that curves the wrong way (the stencil's centre is no maximum) is floored too.
    _, sigma, _ = scan_matcher.laplace_fit(lambda q: 50.0 * q[0] ** 2 - 1e4 * q[1] ** 2 - 1e4 * q[2] ** 2, jnp.zeros(3), H)
    assert float(sigma[0, 0]) == pytest.approx(0.05**2, rel=1e-3)
    assert float(jnp.linalg.eigvalsh(sigma)[0]) > 0


def test_the_scan_likelihood_fit_at_the_true_pose(env1_scan):
    """In env1, with the map built at the true pose, the fit's position std follows gmapping's
    likelihood: about sqrt(lsigma / 2 / (beams constraining a direction))."""
    _, pose, ranges, angles = env1_scan
    config, params = SLAMConfig(map_shape=(120, 120), n_free_samples=8), SLAMParams()
    origin = jnp.asarray([-2.7, -3.1], jnp.float32)
    counts, match = grid.empty_counts(config)[0], grid.empty_match(config)[0]
    counts, match = grid.register_scan(jax.random.key(0), counts, match, origin, pose, ranges, angles, params, config)
    usable = scan_matcher.usable_beams(ranges, params)
    bx, by = scan_matcher.beam_points(ranges, angles, usable)
    _, sigma, _ = scan_matcher.laplace_proposal(match, origin, pose, bx, by, usable, params, config)
    std = np.sqrt(np.diag(np.asarray(sigma)))
    n = float(usable.sum())
    tightest = np.sqrt(params.lsigma / 2 / n)  # every usable beam constraining one direction fully
    assert np.all(std[:2] >= 0.9 * tightest) and np.all(std[:2] < 0.05), std
    assert 0 < std[2] < 0.05, std


def test_drawn_particles_add_the_likelihoods_width_to_the_matched_spread():
    """Down a straight corridor, at the updates, the particles' lateral variance (before
    resampling) with the Gaussian proposal exceeds the mode's by the scan likelihood's width."""
    from activeslam.slam.offline import run_filter_scan
    from tests.slam.test_schedule import corridor_drives

    n_seeds = 16
    env, params, ranges, deltas = corridor_drives(n_seeds, 16)
    origin = jnp.asarray([-0.4, -0.4])
    lateral = {}
    for proposal in ("mode", "gaussian"):
        config = SLAMConfig(map_shape=(64, 624), n_free_samples=8, proposal=proposal)
        run = jax.jit(jax.vmap(lambda k, u, r: run_filter_scan(  # noqa: B023
            k, params.map.start_pose, origin, u, r, env.beam_angles, SLAMParams(), config=config)))
        _, trace = run(jax.random.split(jax.random.key(5), n_seeds), deltas, ranges)
        updated = np.asarray(trace["updated"])
        assert updated.sum() >= 3 * n_seeds
        lateral[proposal] = float(np.asarray(trace["sigma"])[..., 1, 1][updated].mean())
    # The draw adds the likelihood's lateral width across 2.4 m of corridor, about a
    # centimetre, to what the matcher leaves of the motion model's spread (1.3 cm here).
    added = lateral["gaussian"] - lateral["mode"]
    assert 0.005**2 < added < 0.03**2, lateral


def test_an_unknown_proposal_is_refused():
    from activeslam.task import TaskConfig

    with pytest.raises(ValueError, match="proposal must be one of"):
        SLAMConfig(proposal="laplace")
    with pytest.raises(ValueError, match="slam_proposal must be one of"):
        TaskConfig(slam=True, slam_proposal="Gaussian")
    assert TaskConfig(slam=True, slam_proposal="gaussian").slam_config((100, 100)).proposal == "gaussian"


def test_the_proposal_is_settable_from_the_command_line_and_checked():
    from activeslam.runs.config import ConfigError, parse_overrides
    from activeslam.slam.types import PROPOSALS
    from experiments.cli import PROPOSALS as FLAG_CHOICES

    assert FLAG_CHOICES == PROPOSALS  # --proposal's choices mirror the filter's

    assert parse_overrides(["config.slam_proposal=gaussian"]) == {"config.slam_proposal": "gaussian"}
    with pytest.raises(ConfigError, match="slam_proposal must be one of"):
        parse_overrides(["config.slam_proposal=laplace"])
