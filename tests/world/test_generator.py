"""Procedural maps: determinism, connectivity at robot clearance, start clearance, and parameter errors."""

import math

import numpy as np
import pytest
from scipy import ndimage

from activeslam.world.generator import (
    ROBOT_CLEARANCE,
    START_CLEARANCE,
    generate_maze,
    generate_rooms,
    maze_walls,
    rooms_layout,
)
from activeslam.world.geometry import inside_walls, ray_cast_walls, wall_extent

MAZE_CASES = [
    dict(),
    dict(size_m=(8.0, 5.0), corridor_width=0.8, loop_density=0.0),
    dict(size_m=(12.0, 6.0), corridor_width=1.0, wall_thickness=0.1, loop_density=0.5, resolution=0.1),
]
ROOMS_CASES = [
    dict(),
    dict(size_m=(16.0, 9.0), room_size=(1.5, 3.0), corridor_width=0.8, loop_density=0.6),
    dict(size_m=(10.0, 10.0), n_rooms=3, loop_density=0.0, resolution=0.1),
]
SEEDS = (0, 1, 7, 123)


def cell_centres(grid):
    h, w = grid.shape
    x = grid.origin[0] + (np.arange(w) + 0.5) * grid.resolution
    y = grid.origin[1] + (np.arange(h) + 0.5) * grid.resolution
    return x[None, :], y[:, None]


def check_connected_at_clearance(grid):
    """Every cell whose centre is ROBOT_CLEARANCE from the walls is connected to the start.

    Independent of the generator's own check: the distance from a free cell's centre to the
    nearest occupied cell's centre, less half a cell, is the distance to the (axis-aligned)
    faces of the generated walls.
    """
    free = ~grid.occupancy
    d = ndimage.distance_transform_edt(np.pad(free, 1, constant_values=False))[1:-1, 1:-1] * grid.resolution
    ok = free & (d - 0.5 * grid.resolution >= ROBOT_CLEARANCE)
    labels, _ = ndimage.label(ok)
    i, j = grid.world_to_cell(*grid.start_pose[:2])
    assert ok[i, j], "the start itself lacks clearance"
    assert (labels[ok] == labels[i, j]).all(), "some places with clearance are cut off from the start"


def check_start(grid):
    x, y, theta = grid.start_pose
    assert (x, y) == (0.0, 0.0)
    assert grid.distance_at(0.0, 0.0) >= START_CLEARANCE
    assert math.isclose(theta / (math.pi / 2), round(theta / (math.pi / 2)), abs_tol=1e-12)
    # Facing the longest free axis direction: count free cells along each of the four.
    i, j = grid.world_to_cell(0.0, 0.0)
    runs = {}
    for k, (di, dj) in enumerate(((0, 1), (1, 0), (0, -1), (-1, 0))):
        n = 0
        while not grid.occupancy[i + (n + 1) * di, j + (n + 1) * dj]:
            n += 1
        runs[k] = n
    facing = int(round(theta / (math.pi / 2))) % 4
    assert runs[facing] >= max(runs.values()) - 1
    assert runs[facing] * grid.resolution >= START_CLEARANCE


# ----------------------------------------------------------------------------- maze


@pytest.mark.parametrize("kw", MAZE_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_maze_is_connected_fills_the_interior_and_starts_well(seed, kw):
    grid = generate_maze(seed, **kw)
    walls = maze_walls(seed, **{k: v for k, v in kw.items() if k != "resolution"})
    check_start(grid)
    check_connected_at_clearance(grid)
    # Every free cell is reachable, and the reachable set is the whole interior of the outer
    # wall except the wall cells: nothing inside was lost, nothing outside is free.
    reach = grid.reachable()
    np.testing.assert_array_equal(reach, ~grid.occupancy)
    t = kw.get("wall_thickness", 0.15)
    xmin, xmax, ymin, ymax = wall_extent(walls)
    x, y = cell_centres(grid)
    e = 1e-9  # half-open like the raster: a centre on the inner face of the left wall is free
    inner_x, inner_y = (x >= xmin + t - e) & (x < xmax - t - e), (y >= ymin + t - e) & (y < ymax - t - e)
    interior = inner_x & inner_y & ~inside_walls(walls, x, y)
    np.testing.assert_array_equal(reach, interior)
    # The outer faces span size_m, within a cell of rasterisation.
    w, h = kw.get("size_m", (10.0, 10.0))
    assert xmax - xmin == pytest.approx(w) and ymax - ymin == pytest.approx(h)
    assert w <= grid.extent[1] - grid.extent[0] <= w + 2 * grid.resolution + 1e-9


@pytest.mark.parametrize("kw", MAZE_CASES)
def test_maze_is_deterministic(kw):
    a, b, c = generate_maze(5, **kw), generate_maze(5, **kw), generate_maze(6, **kw)
    np.testing.assert_array_equal(a.occupancy, b.occupancy)
    assert a.origin == b.origin and a.start_pose == b.start_pose and a.name == "maze-5"
    assert a.shape != c.shape or not np.array_equal(a.occupancy, c.occupancy)


def test_maze_corridors_are_at_least_the_requested_width():
    for seed in SEEDS:
        walls = maze_walls(seed, corridor_width=1.2)
        # The start is a cell centre: the nearest wall is half a clear corridor away.
        d = ray_cast_walls(walls, 0.0, 0.0, np.array([0.0, 0.5, 1.0, 1.5]) * math.pi, 100.0)
        assert d.min() >= 0.6 - 1e-9
        assert generate_maze(seed, corridor_width=1.2).distance_at(0.0, 0.0) >= 0.6 - 0.5 * 0.05 - 1e-6


def test_perfect_maze_has_no_loops_and_loop_density_adds_them():
    # A perfect maze's walls form one tree hanging off the outer wall; a loop round a block
    # of cells leaves an island of walls inside it.
    def wall_islands(grid):
        return ndimage.label(grid.occupancy, structure=np.ones((3, 3)))[1] - 1

    assert all(wall_islands(generate_maze(s, loop_density=0.0)) == 0 for s in SEEDS)
    assert any(wall_islands(generate_maze(s, size_m=(12.0, 12.0), loop_density=0.5)) > 0 for s in SEEDS)
    # loop_density = 1 removes every interior wall: only the four outer walls remain.
    assert len(maze_walls(3, loop_density=1.0)) == 4
    perfect = maze_walls(3, size_m=(10.0, 10.0), corridor_width=1.5, loop_density=0.0)
    assert len(perfect) > 4


# ----------------------------------------------------------------------------- rooms


@pytest.mark.parametrize("kw", ROOMS_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_rooms_are_connected_cover_the_layout_and_start_well(seed, kw):
    grid = generate_rooms(seed, **kw)
    layout = rooms_layout(seed, **kw)
    check_start(grid)
    check_connected_at_clearance(grid)
    reach = grid.reachable()
    np.testing.assert_array_equal(reach, ~grid.occupancy)
    np.testing.assert_array_equal(reach, layout.free_at(*cell_centres(grid)))
    # The layout honours the sizes it was asked for.
    rmin, rmax = kw.get("room_size", (2.5, 4.5))
    for x0, y0, x1, y1 in layout.rooms:
        assert rmin - 1e-9 <= x1 - x0 <= rmax + 1e-9 and rmin - 1e-9 <= y1 - y0 <= rmax + 1e-9
    cw = kw.get("corridor_width", 1.2)
    assert all(min(x1 - x0, y1 - y0) >= cw - 1e-9 for x0, y0, x1, y1 in layout.corridors)
    assert len(layout.rooms) == kw.get("n_rooms", len(layout.rooms)) >= 1
    for a, ra in enumerate(layout.rooms):  # rooms never touch: walls and a corridor between
        for rb in layout.rooms[a + 1 :]:
            gap = max(rb[0] - ra[2], ra[0] - rb[2], rb[1] - ra[3], ra[1] - rb[3])
            assert gap >= cw
    w, h = kw.get("size_m", (12.0, 12.0))
    xmin, xmax, ymin, ymax = layout.bounds
    assert xmax - xmin == pytest.approx(w) and ymax - ymin == pytest.approx(h)


@pytest.mark.parametrize("kw", ROOMS_CASES)
def test_rooms_are_deterministic(kw):
    a, b, c = generate_rooms(11, **kw), generate_rooms(11, **kw), generate_rooms(12, **kw)
    np.testing.assert_array_equal(a.occupancy, b.occupancy)
    assert a.origin == b.origin and a.start_pose == b.start_pose and a.name == "rooms-11"
    assert a.shape != c.shape or not np.array_equal(a.occupancy, c.occupancy)
    assert rooms_layout(11, **kw) == rooms_layout(11, **kw)


def test_rooms_default_map_has_several_rooms_and_loops_add_corridors():
    counts = [len(rooms_layout(s).rooms) for s in SEEDS]
    assert min(counts) >= 2
    few = sum(len(rooms_layout(s, loop_density=0.0).corridors) for s in SEEDS)
    many = sum(len(rooms_layout(s, loop_density=1.0).corridors) for s in SEEDS)
    assert many > few


# ----------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "fn, kw, words",
    [
        (generate_maze, dict(corridor_width=0.6), ["corridor_width", "too narrow"]),
        (generate_maze, dict(corridor_width=0.0), ["corridor_width"]),
        (generate_maze, dict(wall_thickness=0.02), ["wall_thickness", "thinner than a cell"]),
        (generate_maze, dict(loop_density=1.5), ["loop_density"]),
        (generate_maze, dict(size_m=(1.5, 10.0)), ["size_m", "cannot hold"]),
        (generate_maze, dict(size_m=10.0), ["size_m"]),
        (generate_maze, dict(resolution=-0.05), ["resolution"]),
        (generate_rooms, dict(corridor_width=0.4), ["corridor_width", "too narrow"]),
        (generate_rooms, dict(room_size=(4.0, 3.0)), ["room_size", "min <= max"]),
        (generate_rooms, dict(room_size=(1.0, 3.0), corridor_width=1.2), ["smallest room", "corridor"]),
        (generate_rooms, dict(room_size=(0.5, 3.0), corridor_width=0.5), ["rooms must be at least"]),
        (generate_rooms, dict(size_m=(2.0, 12.0)), ["size_m", "cannot hold"]),
        (generate_rooms, dict(n_rooms=40), ["n_rooms=40", "fit"]),
        (generate_rooms, dict(n_rooms=0), ["n_rooms"]),
        (generate_rooms, dict(loop_density=-0.1), ["loop_density"]),
    ],
)
def test_impossible_parameters_raise_clear_errors(fn, kw, words):
    with pytest.raises(ValueError) as err:
        fn(0, **kw)
    for w in words:
        assert w in str(err.value), str(err.value)


def test_bad_seeds():
    for seed in (-1, 1.5, "3", True):
        with pytest.raises(ValueError, match="seed"):
            generate_maze(seed)
        with pytest.raises(ValueError, match="seed"):
            generate_rooms(seed)
