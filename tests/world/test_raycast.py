"""The ray caster against an exact grid traversal and against the true walls."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.world.builtin import BUILTIN_NAMES, builtin_map, builtin_walls
from activeslam.world.generator import generate_maze, generate_rooms
from activeslam.world.geometry import ray_cast_walls
from activeslam.world.maps import GridMap, to_map_data
from activeslam.world.numpy_reference import grid_traversal_ranges
from activeslam.world.raycast import DEFAULT_ITERS, LONG_ITERS, beam_directions, cast_scan, obstacle_distance

from .conftest import sample_free_poses

BEAMS = np.linspace(-np.pi / 2, np.pi / 2, 100)
MAX_RANGE = 10.0


def jax_scans(grid, poses, n_iters=DEFAULT_ITERS):
    md = to_map_data(grid)
    cos, sin = beam_directions(100, math.pi)
    f = jax.jit(jax.vmap(lambda p: cast_scan(md, p, cos, sin, MAX_RANGE, n_iters)))
    return np.asarray(f(jnp.asarray(poses, jnp.float32)))


def grid_reference(grid, poses):
    return np.stack(
        [
            grid_traversal_ranges(grid.occupancy, grid.origin, grid.resolution, x, y, th + BEAMS, MAX_RANGE)
            for x, y, th in poses
        ]
    )


@pytest.mark.parametrize(
    "make",
    [lambda: builtin_map(n) for n in BUILTIN_NAMES] + [lambda: generate_maze(3), lambda: generate_rooms(4)],
    ids=list(BUILTIN_NAMES) + ["maze", "rooms"],
)
def test_matches_exact_grid_traversal(make):
    grid = make()
    poses = sample_free_poses(grid, 150, seed=1)
    err = np.abs(jax_scans(grid, poses) - grid_reference(grid, poses))
    assert (err <= 0.02).mean() >= 0.995, (err <= 0.02).mean()
    assert (err <= 0.05).mean() >= 0.999, (err <= 0.05).mean()


def test_budget_is_what_makes_it_exact():
    # With too few iterations the grazing beams stop short: the test above can fail.
    grid = builtin_map("env3")
    poses = sample_free_poses(grid, 100, seed=2)
    err = np.abs(jax_scans(grid, poses, n_iters=8) - grid_reference(grid, poses))
    assert (err <= 0.05).mean() < 0.99


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_start_scans_are_exact(name):
    # The start scan is cached and reused at every reset: no beam of it may be cut short
    # (env2's start sees a beam grazing its diagonal wall for 40 rows), hence LONG_ITERS.
    grid = builtin_map(name)
    x, y, th = grid.start_pose
    # Trace the very rays the float32 caster traces (see grid_traversal_ranges).
    cos, sin = (np.asarray(v, np.float64) for v in beam_directions(100, math.pi))
    dirs = (math.cos(th) * cos - math.sin(th) * sin, math.sin(th) * cos + math.cos(th) * sin)
    ref = grid_traversal_ranges(grid.occupancy, grid.origin, grid.resolution, x, y, None, MAX_RANGE, dirs)
    np.testing.assert_allclose(jax_scans(grid, np.asarray([grid.start_pose]), LONG_ITERS)[0], ref, atol=0.02)
    from activeslam.world import WorldEnv

    params = WorldEnv().make_params(name)
    np.testing.assert_allclose(params.start_ranges, ref, atol=0.02)


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_matches_true_walls(name):
    grid = builtin_map(name)
    poses = sample_free_poses(grid, 150, seed=3)
    ours = jax_scans(grid, poses)
    exact = ray_cast_walls(builtin_walls(name), poses[:, :1], poses[:, 1:2], poses[:, 2:3] + BEAMS[None], MAX_RANGE)
    err = np.abs(ours - exact)
    assert np.median(err) <= 0.02, np.median(err)
    assert (err <= 0.05).mean() >= 0.95, (err <= 0.05).mean()


def test_known_geometry_axis_aligned():
    # A single vertical wall occupying column 60 (x in [3.0, 3.05)) of a 5 cm grid.
    occ = np.zeros((100, 100), bool)
    occ[:, 60] = True
    grid = GridMap(occ, 0.05, (0.0, 0.0), (1.0, 2.5, 0.0))
    md = to_map_data(grid)
    cos, sin = jnp.cos(jnp.asarray([0.0, math.pi / 4, math.pi / 2, math.pi])), jnp.sin(
        jnp.asarray([0.0, math.pi / 4, math.pi / 2, math.pi])
    )
    r = np.asarray(cast_scan(md, jnp.asarray([1.0, 2.5, 0.0]), cos, sin, 10.0))
    np.testing.assert_allclose(r[0], 2.0, atol=1e-3)  # straight at the wall face x = 3.0
    np.testing.assert_allclose(r[1], 2.0 * math.sqrt(2), atol=1e-3)
    # Up and back: the rays leave the grid and read max range.
    np.testing.assert_allclose(r[2:], 10.0)


def test_obstacle_distance_is_exact_on_flat_faces():
    occ = np.zeros((80, 80), bool)
    occ[:, 40:43] = True  # wall face at x = 2.0
    grid = GridMap(occ, 0.05, (0.0, 0.0), (1.0, 2.0, 0.0))
    md = to_map_data(grid)
    xs = jnp.asarray([[1.0, 2.0], [1.8, 1.0], [1.8013, 3.1], [1.9999, 0.7]])
    np.testing.assert_allclose(obstacle_distance(md, xs), 2.0 - xs[:, 0], atol=1e-5)


def test_vmaps_over_different_maps():
    from activeslam.world.maps import stack_maps

    grids = [builtin_map("env1"), builtin_map("env3"), generate_maze(0)]
    stacked = stack_maps(grids)
    cos, sin = beam_directions(100, math.pi)
    poses = jnp.asarray([g.start_pose for g in grids], jnp.float32)
    batched = jax.vmap(lambda m, p: cast_scan(m, p, cos, sin, 10.0))(stacked, poses)
    for k, g in enumerate(grids):
        single = cast_scan(to_map_data(g), poses[k], cos, sin, 10.0)
        np.testing.assert_allclose(batched[k], single, atol=1e-4)
