"""The tiled visibility-fan test against the dense per-cell reference, and the coverage count."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.world.builtin import builtin_map
from activeslam.world.coverage import coverage_fraction, pack_cells, scan_fan, scan_fan_dense, sweep_scan, unpack_cells
from activeslam.world.generator import generate_maze
from activeslam.world.maps import to_map_data
from activeslam.world.raycast import beam_directions, cast_scan

from .conftest import sample_free_poses

MAX_RANGE = 10.0


def _poses(grid, n, seed):
    """n poses: a third in the free space, a third next to walls (centres a few cm off an
    occupied cell), a third anywhere around the map (edges, outside it, inside walls)."""
    rng = np.random.default_rng(seed)
    free = sample_free_poses(grid, n // 3, seed=seed, clearance=0.0)
    occ = np.argwhere(grid.occupancy)
    i, j = occ[rng.integers(len(occ), size=n // 3)].T
    wall = np.stack([grid.origin[0] + (j + 0.5) * grid.resolution + rng.uniform(-0.12, 0.12, len(j)),
                     grid.origin[1] + (i + 0.5) * grid.resolution + rng.uniform(-0.12, 0.12, len(i)),
                     rng.uniform(-np.pi, np.pi, len(i))], -1)
    xmin, xmax, ymin, ymax = grid.extent
    k = n - len(free) - len(wall)
    edge = np.stack([rng.uniform(xmin - 0.5, xmax + 0.5, k), rng.uniform(ymin - 0.5, ymax + 0.5, k),
                     rng.uniform(-np.pi, np.pi, k)], -1)
    return np.concatenate([free, wall, edge]).astype(np.float32)


def _scans(md, poses, fov, n_beams, seed):
    """Noise-free scans at ``poses``; in every fourth scan a random third of the beams read
    max range, and one scan is max range throughout."""
    cos, sin = beam_directions(n_beams, fov)
    ranges = np.array(jax.jit(jax.vmap(lambda p: cast_scan(md, p, cos, sin, MAX_RANGE, 64)))(jnp.asarray(poses)))
    rng = np.random.default_rng(seed)
    mask = (rng.random(ranges.shape) < 1 / 3) & (np.arange(len(ranges)) % 4 == 0)[:, None]
    ranges[mask] = MAX_RANGE
    ranges[0] = MAX_RANGE
    return ranges


def _is_tie(md, pose, ranges, fov, i, j):
    """Whether the reference's decision on cell (i, j) rests on float rounding: its centre
    within rounding (and _fast_atan2's 1e-5 rad) of a sector boundary, of the field of view's
    edge, or of its sector's reach; recomputed in float64."""
    res = float(md.resolution)
    x = float(md.origin[0]) + (j + 0.5) * res - float(pose[0])
    y = float(md.origin[1]) + (i + 0.5) * res - float(pose[1])
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    fx, fy = c * x + s * y, c * y - s * x
    n = len(ranges)
    u = (math.atan2(fy, fx) + fov / 2) * ((n - 1) / fov)
    r2 = fx * fx + fy * fy
    k = min(max(math.floor(u), 0), n - 2)
    reach2 = float(min(ranges[k], ranges[k + 1])) ** 2
    return (abs(u - round(u)) < 1e-3 or abs(r2 - reach2) <= 1e-5 * reach2 or abs(r2 - res * res) <= 1e-5 * res * res)


def _compare(md, poses, ranges, fov):
    fast = np.asarray(jax.jit(jax.vmap(lambda p, r: scan_fan(md, p, r, fov)))(poses, ranges))
    ref = np.asarray(jax.jit(jax.vmap(lambda p, r: scan_fan_dense(md, p, r, fov)))(poses, ranges))
    assert fast.shape == ref.shape == (len(poses),) + md.reachable.shape
    bad = np.argwhere(fast != ref)
    # Float ties only, and rare: a handful among millions of fan cells.
    assert len(bad) <= max(2, ref.sum() // 200_000), (len(bad), ref.sum())
    for e, i, j in bad:
        assert _is_tie(md, poses[e], ranges[e], fov, i, j), (e, i, j, poses[e])
    return ref


@pytest.mark.parametrize("name", ["env1", "env2", "env3", "maze", "wide maze"])
def test_tiled_fan_matches_the_dense_reference(name):
    # The wide maze (30 x 12 m: 76 tiles to a row, more than a 5-bit count holds) has
    # rows of more cut tiles than the small maps.
    grids = {"maze": lambda: generate_maze(4), "wide maze": lambda: generate_maze(5, size_m=(30.0, 12.0))}
    grid = grids[name]() if name in grids else builtin_map(name)
    md = to_map_data(grid)
    poses = _poses(grid, 120 if name == "wide maze" else 300, seed=len(name))
    ranges = _scans(md, poses, math.pi, 100, seed=1)
    ref = _compare(md, poses, ranges, math.pi)
    assert ref[: len(poses) // 3].sum((1, 2)).min() > 0  # a scan in the free space sees its own cell at least
    assert ref[0].sum() > ref.sum((1, 2)).mean()  # the max-range scan covers the most


@pytest.mark.parametrize("fov, n_beams", [(2 * math.pi, 100), (1.5 * math.pi, 37), (1.0, 2)])
def test_tiled_fan_matches_for_other_fields_of_view(fov, n_beams):
    grid = builtin_map("env1")
    md = to_map_data(grid, pad_to=(301, 216))  # uneven padding: tiles past the map's edge
    poses = _poses(grid, 90, seed=n_beams)
    _compare(md, poses, _scans(md, poses, fov, n_beams, seed=2), fov)


def test_tiled_fan_unbatched_matches():
    grid = builtin_map("env2")
    md = to_map_data(grid)
    poses = _poses(grid, 6, seed=5)
    ranges = _scans(md, poses, math.pi, 100, seed=3)
    fast = jax.jit(lambda p, r: scan_fan(md, p, r, math.pi))
    for p, r in zip(poses, ranges):
        got, want = np.asarray(fast(p, r)), np.asarray(scan_fan_dense(md, p, r, math.pi))
        bad = np.argwhere(got != want)
        assert all(_is_tie(md, p, r, math.pi, i, j) for i, j in bad)


def test_sweep_adds_the_fans_reachable_cells_and_skips_none():
    """Along a trajectory, sweep_scan's packed cells equal the union of the dense fans'
    reachable cells (ties aside), scan after scan, batched and per environment."""
    grid = builtin_map("env1")
    md = to_map_data(grid)
    n_env, n_steps = 8, 12
    poses = _poses(grid, n_env * n_steps, seed=7)[: n_env * n_steps].reshape(n_steps, n_env, 3)
    ranges = _scans(md, poses.reshape(-1, 3), math.pi, 100, seed=4).reshape(n_steps, n_env, -1)
    step = jax.jit(jax.vmap(lambda s, p, r: sweep_scan(md, s, p, r, math.pi)))
    dense = jax.jit(jax.vmap(lambda p, r: scan_fan_dense(md, p, r, math.pi)))
    reach = np.asarray(md.reachable)
    w = reach.shape[1]
    swept = jnp.zeros((n_env,) + md.reachable_bits.shape, jnp.uint8)
    union = np.zeros((n_env,) + reach.shape, bool)
    for t in range(n_steps):
        swept = step(swept, jnp.asarray(poses[t]), jnp.asarray(ranges[t]))
        union |= np.asarray(dense(jnp.asarray(poses[t]), jnp.asarray(ranges[t]))) & reach
        got = unpack_cells(np.asarray(swept), w)
        assert not (got & ~reach).any()  # only reachable cells
        bad = np.argwhere(got != union)
        assert len(bad) <= 2, (t, len(bad))
    # Unbatched, one environment: the same cells.
    one = jax.jit(lambda s, p, r: sweep_scan(md, s, p, r, math.pi))
    s0 = jnp.zeros(md.reachable_bits.shape, jnp.uint8)
    for t in range(n_steps):
        s0 = one(s0, jnp.asarray(poses[t, 0]), jnp.asarray(ranges[t, 0]))
    np.testing.assert_array_equal(np.asarray(s0), np.asarray(swept[0]))
    assert union.sum() > 10 * reach.sum() // 100  # the scans did sweep a good part of the map


def test_pack_and_unpack_round_trip():
    cells = np.random.default_rng(3).random((3, 5, 21)) < 0.5
    bits = np.asarray(pack_cells(jnp.asarray(cells)))
    assert bits.shape == (3, 5, 4) and bits.dtype == np.uint8 and not bits[..., 3:].any()  # whole 32-bit words
    np.testing.assert_array_equal(unpack_cells(bits, 21), cells)
    np.testing.assert_array_equal(np.asarray(unpack_cells(jnp.asarray(bits), 21)), cells)
    assert bits[0, 0, 0] == sum(int(cells[0, 0, j]) << j for j in range(8))  # bit b is column 8 j + b


@pytest.mark.parametrize("pad_to", [None, (300, 215)])
def test_coverage_fraction_counts_the_swept_reachable_cells(pad_to):
    grid = builtin_map("env1")
    md = to_map_data(grid, pad_to=pad_to)  # 215 columns: a part-filled last byte
    swept = np.random.default_rng(0).random((4,) + md.reachable.shape) < np.array([0.0, 0.3, 0.9, 1.0])[:, None, None]
    got = np.asarray(jax.jit(jax.vmap(lambda s: coverage_fraction(md, pack_cells(s))))(jnp.asarray(swept)))
    # Bit for bit the map-wide int32 sum over the same divisor (the former implementation).
    plain = jax.jit(jax.vmap(lambda s: jnp.sum(s & md.reachable) / jnp.maximum(md.n_reachable, 1.0)))
    np.testing.assert_array_equal(got, np.asarray(plain(jnp.asarray(swept))))
    reach = np.asarray(md.reachable)
    np.testing.assert_allclose(got, (swept & reach).sum((1, 2)) / reach.sum(), rtol=1e-6)
    assert got[0] == 0.0 and got[-1] == 1.0
