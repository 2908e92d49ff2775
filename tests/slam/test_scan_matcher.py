"""gmapping's scan matcher: the score peaks at the true pose and hill climbing finds it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.slam import SLAMConfig, SLAMParams, grid, scan_matcher

ORIGIN = jnp.asarray([-2.7, -3.1], jnp.float32)
CONFIG = SLAMConfig(map_shape=(120, 120), n_free_samples=8, matcher_iters=30)
PARAMS = SLAMParams()


@pytest.fixture(scope="module")
def built(env1_scan):
    """A grid built from three noisy scans at the true pose."""
    _, pose, ranges, angles = env1_scan
    counts, match = grid.empty_counts(CONFIG)[0], grid.empty_match(CONFIG)[0]
    rng = np.random.default_rng(0)
    reg = jax.jit(grid.register_scan, static_argnames="config")
    for k in range(3):
        noisy = ranges + jnp.asarray(rng.normal(0, 0.01, ranges.shape), jnp.float32)
        counts, match = reg(jax.random.key(k), counts, match, ORIGIN, pose, noisy, angles, PARAMS, config=CONFIG)
    return match, pose, ranges, angles


def _climb(match, pose, ranges, angles, config=CONFIG):
    usable = scan_matcher.usable_beams(ranges, PARAMS)
    bx, by = scan_matcher.beam_points(ranges, angles, usable)
    f = jax.jit(scan_matcher.hill_climb, static_argnames="config")
    return f(match, ORIGIN, pose, bx, by, usable, PARAMS, config=config)


@pytest.mark.parametrize("offset", [(0.06, -0.04, 0.04), (-0.08, 0.05, -0.06), (0.0, 0.1, 0.0), (0.03, 0.0, 0.08)])
def test_hill_climbing_recovers_the_pose(built, offset):
    match, pose, ranges, angles = built
    start = pose + jnp.asarray(offset, jnp.float32)
    found, score, evaluations = _climb(match, start, ranges, angles)
    err = np.asarray(found - pose)
    assert np.hypot(err[0], err[1]) < 0.015
    assert abs(err[2]) < 0.005
    assert 1 < int(evaluations) <= 1 + 6 * CONFIG.matcher_iters
    usable = scan_matcher.usable_beams(ranges, PARAMS)
    bx, by = scan_matcher.beam_points(ranges, angles, usable)
    start_score = scan_matcher.pose_score(match, ORIGIN, start, bx, by, usable, PARAMS, CONFIG)
    assert float(score) > float(start_score)
    # As good as the true pose (within the sub-centimetre noise of the map).
    true_score = scan_matcher.pose_score(match, ORIGIN, pose, bx, by, usable, PARAMS, CONFIG)
    assert float(score) > 0.99 * float(true_score) and float(true_score) > 0.75 * float(usable.sum())


def test_no_budget_no_move(built):
    match, pose, ranges, angles = built
    start = pose + jnp.asarray([0.05, 0.0, 0.0])
    found, _, _ = _climb(match, start, ranges, angles, config=SLAMConfig(map_shape=(120, 120), matcher_iters=0))
    np.testing.assert_allclose(np.asarray(found), np.asarray(start))


def test_likelihood_of_an_empty_map_is_the_null_likelihood(env1_scan):
    _, pose, ranges, angles = env1_scan
    usable = scan_matcher.usable_beams(ranges, PARAMS)
    bx, by = scan_matcher.beam_points(ranges, angles, usable)
    empty = grid.empty_match(CONFIG)[0]
    d2 = scan_matcher.endpoint_sq_distance(empty, ORIGIN, pose[0], pose[1], jnp.cos(pose[2]), jnp.sin(pose[2]), bx, by, CONFIG)
    lik = float(scan_matcher.scan_likelihood(d2, usable, PARAMS))
    assert lik == pytest.approx(float(usable.sum()) * PARAMS.null_likelihood / PARAMS.lsigma, rel=1e-5)
    assert float(scan_matcher.scan_score(d2, usable, PARAMS)) == 0.0


def test_likelihood_prefers_the_true_pose(built):
    match, pose, ranges, angles = built
    usable = scan_matcher.usable_beams(ranges, PARAMS)
    bx, by = scan_matcher.beam_points(ranges, angles, usable)

    def lik(p):
        d2 = scan_matcher.endpoint_sq_distance(match, ORIGIN, p[0], p[1], jnp.cos(p[2]), jnp.sin(p[2]), bx, by, CONFIG)
        return float(scan_matcher.scan_likelihood(d2, usable, PARAMS))

    assert lik(pose) > lik(pose + jnp.asarray([0.05, 0.0, 0.0])) > lik(pose + jnp.asarray([0.3, 0.0, 0.0]))


def test_lookups_read_their_slot_of_a_stack_and_clamp_to_the_grid():
    """Each endpoint reads the entry of its cell (clamped to the grid) in table ``slot`` of a
    stack: NumPy reference on random tables, endpoints inside and outside the grid."""
    rng = np.random.default_rng(3)
    h, w = 12, 9
    config = SLAMConfig(map_shape=(h, w), resolution=0.5)
    stack = rng.uniform(-5.0, 5.0, (4, h, w, 2)).astype(np.float32)
    origin = np.asarray([-1.0, 2.0], np.float32)
    bx = rng.uniform(-8.0, 8.0, 50).astype(np.float32)
    by = rng.uniform(-8.0, 8.0, 50).astype(np.float32)
    x, y, theta = 1.3, 4.1, 0.7
    c, s = np.cos(theta), np.sin(theta)
    ex, ey = x + c * bx - s * by, y + s * bx + c * by
    j = np.clip(np.floor((ex - origin[0]) / 0.5), 0, w - 1).astype(int)
    i = np.clip(np.floor((ey - origin[1]) / 0.5), 0, h - 1).astype(int)
    assert (j == 0).any() and (j == w - 1).any() and (i == 0).any() and (i == h - 1).any()
    f = jax.jit(scan_matcher.endpoint_sq_distance, static_argnames="config")
    for slot in range(4):
        d2 = f(jnp.asarray(stack), jnp.asarray(origin), x, y, jnp.float32(c), jnp.float32(s), jnp.asarray(bx),
               jnp.asarray(by), config=config, slot=slot)
        m = stack[slot, i, j]
        np.testing.assert_allclose(np.asarray(d2), (ex - m[:, 0]) ** 2 + (ey - m[:, 1]) ** 2, rtol=1e-4, atol=1e-4)
