"""Per-particle grids: hit and free-space updates, and the scan matcher's lookup table."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.slam import NO_MATCH, SLAMConfig, SLAMParams, grid

ORIGIN = np.array([-2.7, -3.1], np.float32)


def _register(config, params, pose, ranges, angles, counts=None, match=None, key=0):
    counts = grid.empty_counts(config)[0] if counts is None else counts
    match = grid.empty_match(config)[0] if match is None else match
    f = jax.jit(grid.register_scan, static_argnames="config")
    return f(jax.random.key(key), counts, match, jnp.asarray(ORIGIN), pose, ranges, angles, params, config=config)


def test_hits_land_in_the_endpoint_cells_with_their_offsets(env1_scan):
    _, pose, ranges, angles = env1_scan
    config = SLAMConfig(map_shape=(120, 120), n_free_samples=0)
    params = SLAMParams()
    counts, _ = _register(config, params, pose, ranges, angles)
    counts = np.asarray(counts, np.float64)
    r, a, p = np.asarray(ranges, np.float64), np.asarray(angles, np.float64), np.asarray(pose, np.float64)
    hit = r < params.max_range
    u = (p[0] + r * np.cos(p[2] + a) - ORIGIN[0]) / config.resolution
    v = (p[1] + r * np.sin(p[2] + a) - ORIGIN[1]) / config.resolution
    inside = (u >= 2) & (u < 118) & (v >= 2) & (v < 118)
    keep = hit & inside
    assert keep.sum() > 50  # the scan sees walls within the grid
    expected = np.zeros((120, 120, 4))
    for uu, vv in zip(u[keep], v[keep]):
        i, j = int(np.floor(vv)), int(np.floor(uu))
        expected[i, j] += (1, 1, uu - j - 0.5, vv - i - 0.5)
    np.testing.assert_allclose(counts, expected, atol=2e-4)


def test_no_return_beams_mark_no_hit_and_free_space_stops_short(env1_scan):
    _, pose, ranges, angles = env1_scan
    config = SLAMConfig(map_shape=(120, 120), n_free_samples=8)
    params = SLAMParams(free_range=2.0)
    no_return = jnp.full_like(ranges, params.max_range)
    counts, match = _register(config, params, pose, no_return, angles)
    counts = np.asarray(counts)
    assert counts[..., 0].sum() == 0 and np.all(np.asarray(match) == NO_MATCH)
    assert counts[..., 1].sum() == 100 * 8
    ii, jj = np.nonzero(counts[..., 1])
    cx = ORIGIN[0] + (jj + 0.5) * config.resolution
    cy = ORIGIN[1] + (ii + 0.5) * config.resolution
    assert np.max(np.hypot(cx - float(pose[0]), cy - float(pose[1]))) < 2.0


def test_free_samples_lie_on_the_beams_and_skip_the_hit_cells(env1_scan):
    _, pose, ranges, angles = env1_scan
    config = SLAMConfig(map_shape=(120, 120), n_free_samples=16)
    params = SLAMParams()
    counts, _ = _register(config, params, pose, ranges, angles)
    counts = np.asarray(counts)
    hits, visits = counts[..., 0], counts[..., 1]
    free = visits - hits
    assert free.sum() > 0.8 * 100 * 16  # most samples fall inside the grid
    # Every freely visited cell is crossed by some beam segment short of its endpoint.
    ii, jj = np.nonzero(free)
    res = config.resolution
    cx, cy = ORIGIN[0] + (jj + 0.5) * res, ORIGIN[1] + (ii + 0.5) * res
    p = np.asarray(pose, np.float64)
    d = np.stack([np.cos(p[2] + np.asarray(angles)), np.sin(p[2] + np.asarray(angles))], -1)
    rel = np.stack([cx - p[0], cy - p[1]], -1)
    t = np.clip(rel @ d.T, 0, np.asarray(ranges)[None])  # [cells, beams]
    dist = np.hypot(rel[:, None, 0] - t * d[None, :, 0], rel[:, None, 1] - t * d[None, :, 1]).min(1)
    assert np.all(dist <= res * 0.75)
    # The walls stay occupied: free samples never reach a beam's own endpoint cell.
    assert np.all(grid.occupied_cells(counts)[hits > 0])


def test_rebuilt_table_matches_the_numpy_reference():
    rng = np.random.default_rng(0)
    h, w = 24, 30
    config = SLAMConfig(map_shape=(h, w))
    params = SLAMParams()
    hits = rng.integers(0, 4, (h, w)) * (rng.random((h, w)) < 0.3)
    visits = hits + rng.integers(0, 30, (h, w))
    offsets = rng.uniform(-0.5, 0.5, (h, w, 2)) * hits[..., None]
    counts = np.concatenate([hits[..., None], visits[..., None], offsets], -1).astype(np.float32)
    got = np.asarray(grid.rebuild_match(jnp.asarray(counts), jnp.asarray(ORIGIN), params, config))
    ref = grid.match_table_reference(counts, ORIGIN, config.resolution, params.occ_threshold)
    ref[[0, -1], :] = NO_MATCH
    ref[:, [0, -1]] = NO_MATCH
    np.testing.assert_allclose(got, ref, atol=1e-4)
    assert (got[..., 0] < NO_MATCH).mean() > 0.3


def test_incremental_table_follows_the_rebuilt_one(env1_scan):
    _, pose, ranges, angles = env1_scan
    config = SLAMConfig(map_shape=(120, 120), n_free_samples=16)
    params = SLAMParams()
    counts, match = None, None
    rng = np.random.default_rng(1)
    for k in range(6):
        noisy = ranges + jnp.asarray(rng.normal(0, 0.01, ranges.shape), jnp.float32)
        moved = pose + jnp.asarray([0.03 * k, 0.0, 0.02 * k], jnp.float32)
        counts, match = _register(config, params, moved, noisy, angles, counts, match, key=k)
    full = np.asarray(grid.rebuild_match(counts, jnp.asarray(ORIGIN), params, config))
    inc = np.asarray(match)
    has_full, has_inc = full[..., 0] < NO_MATCH, inc[..., 0] < NO_MATCH
    assert has_full.sum() > 300
    # The same cells have an entry ...
    assert (has_full == has_inc).mean() > 0.995
    # ... every entry is the current mean hit point of an occupied cell of its 3x3
    # neighbourhood (never a stale one) ...
    c = np.asarray(counts, np.float64)
    occ = np.asarray(grid.occupied_cells(c))
    n = np.maximum(c[..., 0], 1.0)
    jj, ii = np.meshgrid(np.arange(120), np.arange(120))
    mx = ORIGIN[0] + (jj + 0.5 + c[..., 2] / n) * config.resolution
    my = ORIGIN[1] + (ii + 0.5 + c[..., 3] / n) * config.resolution
    for i, j in zip(*np.nonzero(has_inc)):
        assert any(
            occ[i + a, j + b] and abs(mx[i + a, j + b] - inc[i, j, 0]) < 1e-4 and abs(my[i + a, j + b] - inc[i, j, 1]) < 1e-4
            for a in (-1, 0, 1)
            for b in (-1, 0, 1)
        )
    # ... and mostly the nearest one (hits improving the same cell in one scan race).
    both = has_full & has_inc
    assert np.all(np.abs(full - inc) < 1e-4, -1)[both].mean() > 0.7


def test_occupancy_probability_marks_unknown():
    counts = jnp.zeros((2, 2, 4)).at[0, 0].set(jnp.asarray([1.0, 4.0, 0.0, 0.0])).at[1, 1, 1].set(3.0)
    p = np.asarray(grid.occupancy_probability(counts))
    assert p[0, 0] == pytest.approx(0.25) and p[1, 1] == 0.0 and p[0, 1] == -1.0
