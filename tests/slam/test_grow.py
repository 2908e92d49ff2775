"""The offline runner's grid grows where the filter goes, as gmapping's map does.

A grid fixed from dead reckoning ends where a yaw bias bends dead reckoning away from the
path the filter tracks: there the scans fall off the grid, the matcher scores nothing and
the filter is lost (ACES and csail under a 0.02 rad/m bias did so).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.bench.synthetic_logs import simulate_drive
from activeslam.slam import metrics, offline, scan_matcher
from activeslam.slam.filter import init_filter
from activeslam.slam.host import grid_for_trajectory
from activeslam.slam.types import NO_MATCH, SLAMConfig, SLAMParams

RES = 0.05


def _random_state(config, origin, seed=0):
    rng = np.random.default_rng(seed)
    (h, w), p = config.map_shape, config.n_particles
    state = init_filter(config, jnp.zeros(3), jnp.asarray(origin, jnp.float32))
    return state.replace(counts=jnp.asarray(rng.random((p, h, w, 4)), jnp.float32),
                         match=jnp.asarray(rng.random((p, h, w, 2)), jnp.float32))


def _box(state, config):
    origin = np.asarray(state.origin, np.float64)
    h, w = config.map_shape
    return origin, origin + np.array([w, h]) * config.resolution


def test_grow_grid_keeps_every_cell_where_it_was_in_the_world():
    config = SLAMConfig(n_particles=2, n_beams=8, map_shape=(16, 24), resolution=RES)
    origin = np.float32([1.0, -2.0])
    state = _random_state(config, origin)
    lo, hi = _box(state, config)
    want_lo, want_hi = lo + np.array([-0.33, 0.1]), hi + np.array([0.01, 0.6])
    grown, cfg, did = offline.grow_grid(state, config, want_lo, want_hi)
    assert did
    new_lo, new_hi = _box(grown, cfg)
    assert np.all(new_lo <= want_lo) and np.all(new_hi >= want_hi)
    assert cfg.map_shape[0] % 8 == 0 and cfg.map_shape[1] % 8 == 0
    # Cells added, in multiples of 8: left 0.33 m = 7 cells -> 8; right 1 cell -> 8; bottom
    # none; top 12 cells -> 16. With 0.2 m to enlarge by (4 cells): 16, 8, 0, 16.
    assert cfg.map_shape == (16 + 16, 24 + 8 + 8)
    assert offline.grow_grid(state, config, want_lo, want_hi, enlarge=0.2)[1].map_shape == (16 + 16, 24 + 16 + 8)
    shift = np.round((lo - new_lo) / RES).astype(int)
    np.testing.assert_array_equal(shift, [8, 0])
    np.testing.assert_allclose(new_lo, lo - shift * RES, atol=1e-6)
    counts, match = np.asarray(grown.counts), np.asarray(grown.match)
    inner = (slice(None), slice(0, 16), slice(8, 32))
    np.testing.assert_array_equal(counts[inner], np.asarray(state.counts))
    np.testing.assert_array_equal(match[inner], np.asarray(state.match))
    outside = np.ones(cfg.map_shape, bool)
    outside[inner[1:]] = False
    assert np.all(counts[:, outside] == 0.0) and np.all(match[:, outside] == NO_MATCH)
    # The matcher reads the same entry for any point of the old grid, through either table.
    rng = np.random.default_rng(1)
    bx = jnp.asarray(rng.uniform(0.1, 0.9, 64) * (hi[0] - lo[0]), jnp.float32)
    by = jnp.asarray(rng.uniform(0.1, 0.9, 64) * (hi[1] - lo[1]), jnp.float32)
    x, y, c, s = (jnp.float32(v) for v in (lo[0], lo[1], 1.0, 0.0))
    for k in range(2):
        before = scan_matcher.endpoint_sq_distance(state.match[k], state.origin, x, y, c, s, bx, by, config)
        after = scan_matcher.endpoint_sq_distance(grown.match[k], grown.origin, x, y, c, s, bx, by, cfg)
        np.testing.assert_array_equal(np.asarray(after), np.asarray(before))


def test_grow_grid_leaves_a_grid_that_covers_the_box_alone():
    config = SLAMConfig(n_particles=2, n_beams=8, map_shape=(16, 24), resolution=RES)
    state = _random_state(config, [0.0, 0.0])
    same, cfg, did = offline.grow_grid(state, config, np.array([0.1, 0.1]), np.array([1.1, 0.7]))
    assert not did and cfg == config and same is state


def test_grow_grid_refuses_a_grid_the_filter_cannot_index():
    config = SLAMConfig(n_particles=1, n_beams=8, map_shape=(8, 8), resolution=RES)
    state = _random_state(config, [0.0, 0.0])
    with pytest.raises(RuntimeError, match="more than it indexes"):
        offline.grow_grid(state, config, np.array([-1e4, -1e4]), np.array([1e4, 1e4]))


def test_chunk_extent_holds_the_poses_and_endpoints_of_every_particle():
    particles = np.array([[0.0, 0.0, 0.0], [0.0, -1.0, np.pi]])
    increments = np.array([[1.0, 0.0, np.pi / 2], [0.5, 0.0, 0.0]])
    # One beam straight ahead: 2 m at the first step, unusable (NaN) at the second.
    bx, by = np.array([[2.0], [np.nan]]), np.array([[0.0], [np.nan]])
    lo, hi = offline.chunk_extent(particles, increments, bx, by)
    # Particle 0: (0, 0) -> (1, 0) facing +y, endpoint (1, 2) -> (1, 0.5).
    # Particle 1: (0, -1) -> (-1, -1) facing -y, endpoint (-1, -3) -> (-1, -1.5).
    np.testing.assert_allclose(lo, [-1.0, -3.0], atol=1e-12)
    np.testing.assert_allclose(hi, [1.0, 2.0], atol=1e-12)


@pytest.fixture(scope="module")
def bent_drive():
    """An env1 drive whose odometry carries a 0.2 rad/m yaw bias: dead reckoning curls away."""
    d = simulate_drive(jax.random.key(6), 80, "env1")
    assert not d.collided
    inc = d.increments.copy()
    inc[:, 2] += 0.2 * np.hypot(inc[:, 0], inc[:, 1])
    return d, inc


def test_a_log_whose_dead_reckoning_bends_away_is_tracked_on_the_grown_grid(bent_drive):
    d, inc = bent_drive
    margin = 0.5
    params, config = SLAMParams(), SLAMConfig(n_beams=d.ranges.shape[1])
    dr = metrics.dead_reckoning(d.poses[0], inc)
    (h, w), origin = grid_for_trajectory(dr, margin, RES)
    top = origin + np.array([w, h]) * RES
    off_grid = np.any((d.poses[:, :2] < origin) | (d.poses[:, :2] > top), axis=1)
    assert off_grid.sum() > 30  # the premise: the true path leaves the dead-reckoned grid

    result = offline.run_filter_on_log(d.ranges, inc, d.poses[0], d.beam_angles, params, config, margin=margin)
    grown_config = dataclasses.replace(config, map_shape=tuple(int(n) for n in result.state.counts.shape[1:3]))
    lo, hi = _box(result.state, grown_config)
    assert np.all(d.poses[:, :2] > lo) and np.all(d.poses[:, :2] < hi)
    grown_ate = metrics.absolute_trajectory_error(result.mu, d.poses)["rmse"]
    dr_ate = metrics.absolute_trajectory_error(dr, d.poses)["rmse"]

    # The same filter on the fixed dead-reckoned grid (the runner before it grew its grid).
    fixed_config = SLAMConfig(n_beams=d.ranges.shape[1], map_shape=(h, w))
    _, trace = offline.run_filter_scan(jax.random.key(0), jnp.asarray(d.poses[0], jnp.float32), jnp.asarray(origin),
                                       jnp.asarray(inc, jnp.float32), jnp.asarray(d.ranges),
                                       jnp.asarray(d.beam_angles), params, config=fixed_config)
    fixed_mu = np.concatenate([d.poses[:1], np.asarray(trace["mu"], np.float64)])
    fixed_ate = metrics.absolute_trajectory_error(fixed_mu, d.poses)["rmse"]
    print(f"ATE grown {grown_ate:.3f} m, fixed {fixed_ate:.3f} m, dead reckoning {dr_ate:.3f} m")
    assert grown_ate < 0.25 * dr_ate
    assert grown_ate < 0.5 * fixed_ate
