"""The planners' geometry (:mod:`activeslam.policies.planning`) against independent references.

* :func:`planning.path_distance` against SciPy's Dijkstra on the 4-connected grid graph
  (an edge into a cell weighs that cell's cost; blocked cells are no vertices), on random
  obstacle grids with several sources, on a serpentine maze that needs many sweeps, and
  with one sweep only (not converged: an upper bound that is strictly above somewhere);
* :func:`planning.dilate` against ``scipy.ndimage.binary_dilation`` with a square;
* :func:`planning.plan_path` and :func:`planning.stored_waypoint` against the field they
  walk (each stored step goes to a 4-neighbour of lower cost) and :func:`planning.waypoint`;
* :func:`planning.path_clear` and :func:`planning.turn_clear` on scans of straight walls
  worked out by hand (the creep circle of a turn has radius ``turn_v / turn_omega``).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.ndimage
import scipy.sparse
from scipy.sparse.csgraph import dijkstra

from activeslam.policies import planning

N_BEAMS = 100
MAX_RANGE = 5.0
ANGLES = np.linspace(-math.pi / 2, math.pi / 2, N_BEAMS)  # right to left, as the lidar

path_distance = jax.jit(planning.path_distance, static_argnums=2)


# ----------------------------------------------------------------------------- references
def dijkstra_field(sources: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """f64[h, w] least cost of a 4-connected path from the nearest source (finite-cost
    sources only), an edge into a cell weighing that cell's cost; inf where none reaches."""
    h, w = cost.shape
    idx = np.arange(h * w).reshape(h, w)
    ok = np.isfinite(cost)
    rows, cols, data = [], [], []
    for di, dj in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        src = idx[max(0, -di): h - max(0, di), max(0, -dj): w - max(0, dj)]
        dst = idx[max(0, di): h - max(0, -di), max(0, dj): w - max(0, -dj)]
        keep = ok.reshape(-1)[src] & ok.reshape(-1)[dst]
        rows.append(src[keep])
        cols.append(dst[keep])
        data.append(cost.reshape(-1)[dst[keep]])
    graph = scipy.sparse.csr_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))),
                                    shape=(h * w, h * w))
    start = np.flatnonzero(sources & ok)
    if start.size == 0:
        return np.full((h, w), np.inf)
    return dijkstra(graph, directed=True, indices=start, min_only=True).reshape(h, w)


def random_grid(seed: int, shape=(30, 40), blocked=0.3, n_sources=3):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(1.0, 4.0, shape)
    cost[rng.random(shape) < blocked] = np.inf
    sources = np.zeros(shape, bool)
    free = np.argwhere(np.isfinite(cost))
    for i, j in free[rng.choice(len(free), n_sources, replace=False)]:
        sources[i, j] = True
    # One source on a blocked cell: it must not count.
    bi, bj = np.argwhere(~np.isfinite(cost))[0]
    sources[bi, bj] = True
    return sources, cost.astype(np.float32)


def serpentine(n_corridors: int = 40, width: int = 12, seed: int = 0):
    """A maze of horizontal corridors (even rows) joined by one gap at alternating ends of
    the wall rows between them: the only path from the lower-left corner turns twice per
    corridor; source at (0, 0)."""
    rng = np.random.default_rng(seed)
    h = 2 * n_corridors - 1
    cost = rng.uniform(1.0, 4.0, (h, width))
    for k in range(n_corridors - 1):
        row = 2 * k + 1
        gap = width - 1 if k % 2 == 0 else 0
        cost[row, :] = np.inf
        cost[row, gap] = cost[row - 1, gap]
    sources = np.zeros((h, width), bool)
    sources[0, 0] = True
    return sources, cost.astype(np.float32)


# ----------------------------------------------------------------------------- path_distance
@pytest.mark.parametrize("seed", range(5))
def test_path_distance_equals_dijkstra_on_random_obstacle_grids(seed):
    sources, cost = random_grid(seed)
    got = np.asarray(path_distance(jnp.asarray(sources), jnp.asarray(cost), 64))
    ref = dijkstra_field(sources, cost.astype(np.float64))
    assert np.isfinite(ref).sum() > 100  # a real field, not a boxed-in source
    np.testing.assert_allclose(got, ref, rtol=1e-5)  # inf where (and only where) the reference is
    assert np.all(np.isinf(got[~np.isfinite(cost)]))
    assert np.all(got[sources & np.isfinite(cost)] == 0)


def test_unreachable_free_cells_are_inf():
    # Seeds whose 30 % obstacles leave free pockets no source reaches: inf in both fields.
    pockets = 0
    for seed in range(5):
        sources, cost = random_grid(seed)
        got = np.asarray(path_distance(jnp.asarray(sources), jnp.asarray(cost), 64))
        ref = dijkstra_field(sources, cost.astype(np.float64))
        cut_off = np.isfinite(cost) & np.isinf(ref)
        pockets += cut_off.sum()
        assert np.all(np.isinf(got[cut_off]))
    assert pockets > 0


def test_path_distance_with_unit_costs_on_an_open_grid_is_manhattan():
    shape = (30, 40)
    sources = np.zeros(shape, bool)
    sources[7, 11] = sources[25, 33] = True
    got = np.asarray(path_distance(jnp.asarray(sources), jnp.ones(shape, jnp.float32), 64))
    ii, jj = np.indices(shape)
    manhattan = np.minimum(np.abs(ii - 7) + np.abs(jj - 11), np.abs(ii - 25) + np.abs(jj - 33))
    np.testing.assert_array_equal(got, manhattan)


def test_no_finite_source_gives_an_all_inf_field():
    sources, cost = random_grid(0)
    only_blocked = sources & ~np.isfinite(cost)
    got = np.asarray(path_distance(jnp.asarray(only_blocked), jnp.asarray(cost), 64))
    assert np.all(np.isinf(got))


def test_a_serpentine_maze_converges_with_the_default_sweeps_and_not_with_few():
    sources, cost = serpentine(40)
    ref = dijkstra_field(sources, cost.astype(np.float64))
    assert np.all(np.isfinite(ref[np.isfinite(cost)]))  # one connected corridor
    got = np.asarray(planning.path_distance(jnp.asarray(sources), jnp.asarray(cost)))  # default 64
    np.testing.assert_allclose(got, ref, rtol=1e-5)
    # One iteration of the four sweeps carries the field along one corridor and through one
    # gap: 20 iterations leave the far half of the maze unreached.
    few = np.asarray(path_distance(jnp.asarray(sources), jnp.asarray(cost), 20))
    assert np.isinf(few[-1]).all() and np.isfinite(ref[-1]).all()
    reached = np.isfinite(few)
    np.testing.assert_allclose(few[reached], ref[reached], rtol=1e-5)


@pytest.mark.parametrize("seed", range(3))
def test_one_sweep_is_an_upper_bound_strictly_above_somewhere(seed):
    sources, cost = random_grid(seed)
    ref = dijkstra_field(sources, cost.astype(np.float64))
    one = np.asarray(path_distance(jnp.asarray(sources), jnp.asarray(cost), 1))
    full = np.asarray(path_distance(jnp.asarray(sources), jnp.asarray(cost), 64))
    np.testing.assert_allclose(full, ref, rtol=1e-5)
    # Every value of an unconverged field is the cost of some path: never below the optimum.
    assert np.all(one >= ref * (1 - 1e-5))  # inf where the reference is inf
    assert np.any(one > ref * (1 + 1e-4))
    # ... including cells it reached, by a longer path than the best.
    reached = np.isfinite(one)
    assert np.any(one[reached] > ref[reached] * (1 + 1e-4))


# ----------------------------------------------------------------------------- dilate
@pytest.mark.parametrize("radius", [0, 1, 2, 3])
@pytest.mark.parametrize("seed", range(3))
def test_dilate_equals_binary_dilation_with_a_square(seed, radius):
    rng = np.random.default_rng(seed)
    mask = rng.random((17, 23)) < 0.06
    mask[0, 0] = mask[-1, -1] = mask[0, -1] = True  # corners: the border counts as False
    got = np.asarray(planning.dilate(jnp.asarray(mask), radius))
    ref = scipy.ndimage.binary_dilation(mask, structure=np.ones((2 * radius + 1,) * 2, bool), border_value=0)
    assert got.dtype == bool
    np.testing.assert_array_equal(got, ref)
    # Grown one from another, the dilations by increasing radii are the same squares.
    radii = (radius, radius + 1, radius + 3)
    for r, grown in zip(radii, planning.dilations(jnp.asarray(mask), radii)):
        want = scipy.ndimage.binary_dilation(mask, structure=np.ones((2 * r + 1,) * 2, bool), border_value=0)
        np.testing.assert_array_equal(np.asarray(grown), want)


def test_a_planning_cell_is_known_when_half_its_fine_cells_are_visited():
    rng = np.random.default_rng(4)
    for f in (2, 3):
        shape = (5 * f + 1, 4 * f + f - 1)  # ragged edges: the partial blocks are dropped
        visits = rng.integers(0, 3, shape).astype(np.float32) * (rng.random(shape) < 0.5)
        got = np.asarray(planning._pool_known(jnp.asarray(visits), f))
        seen = (visits[: 5 * f, : 4 * f] > 0).reshape(5, f, 4, f).mean((1, 3))
        np.testing.assert_array_equal(got, seen >= 0.5)
        assert got.any() and not got.all()


# ----------------------------------------------------------------------------- lidar checks
def wall_ahead(distance: float) -> jnp.ndarray:
    """Ranges of a wall across the heading at x = ``distance`` (no return: MAX_RANGE)."""
    c = np.cos(ANGLES)
    with np.errstate(divide="ignore"):
        r = np.where(c > 1e-9, distance / np.maximum(c, 1e-9), MAX_RANGE)
    return jnp.asarray(np.minimum(r, MAX_RANGE), jnp.float32)


def wall_beside(lateral: float) -> jnp.ndarray:
    """Ranges of a wall along the heading at y = ``lateral`` (> 0: left, < 0: right)."""
    s = np.sin(ANGLES) * np.sign(lateral)
    r = np.where(s > 1e-9, abs(lateral) / np.maximum(s, 1e-9), MAX_RANGE)
    return jnp.asarray(np.minimum(r, MAX_RANGE), jnp.float32)


def test_path_clear_on_walls_ahead_and_beside():
    clear = lambda ranges: bool(planning.path_clear(ranges, 0.9, 0.3))  # noqa: E731
    assert not clear(wall_ahead(0.5))
    assert clear(wall_ahead(1.0))
    assert not clear(wall_ahead(0.85))
    assert clear(jnp.full(N_BEAMS, MAX_RANGE))
    # A wall alongside at 0.35 m is outside the 0.3 m band on either side; at 0.25 m it is in.
    assert clear(wall_beside(0.35)) and clear(wall_beside(-0.35))
    assert not clear(wall_beside(0.25)) and not clear(wall_beside(-0.25))


def test_path_clear_sees_a_single_post_only_inside_the_band():
    def post(x, y):
        r = np.full(N_BEAMS, MAX_RANGE)
        k = np.argmin(np.abs(ANGLES - math.atan2(y, x)))
        r[k] = math.hypot(x, y)
        return jnp.asarray(r, jnp.float32), ANGLES[k]

    ranges, a = post(0.6, 0.2)
    assert abs(ranges[np.argmin(np.abs(ANGLES - a))] * math.sin(a)) < 0.3
    assert not bool(planning.path_clear(ranges, 0.9, 0.3))
    ranges, _ = post(0.6, 0.45)
    assert bool(planning.path_clear(ranges, 0.9, 0.3))
    ranges, _ = post(-0.1, 0.0)  # a return behind the robot (x < 0) never blocks
    assert bool(planning.path_clear(ranges, 0.9, 0.3))


def test_turn_clear_for_a_wall_close_on_one_side():
    cfg = planning.PlanningConfig()
    radius = cfg.turn_v / cfg.turn_omega  # 0.167 m
    phi = cfg.turn_omega * np.arange(1, cfg.turn_lookahead + 1)
    lateral = radius * (1 - np.cos(phi))  # 0.0075 ... 0.155 m toward the side turned to
    wall = 0.3
    # Worked out: turning left creeps to within wall - 0.155 = 0.145 m of a wall at 0.3 m on
    # the left (< the 0.25 m margin); turning right keeps at least 0.3 + 0.0075 m from it.
    assert wall - lateral.max() < cfg.turn_margin < wall + lateral.min()
    left_wall = wall_beside(wall)
    assert not bool(planning.turn_clear(left_wall, True, cfg))
    assert bool(planning.turn_clear(left_wall, False, cfg))
    right_wall = wall_beside(-wall)  # the mirror image
    assert bool(planning.turn_clear(right_wall, True, cfg))
    assert not bool(planning.turn_clear(right_wall, False, cfg))
    # Far enough (0.5 - 0.155 > 0.25) both turns are safe ...
    assert bool(planning.turn_clear(wall_beside(0.5), True, cfg))
    assert bool(planning.turn_clear(wall_beside(0.5), False, cfg))
    # ... and one turn of look-ahead only creeps 0.0075 m sideways: the left turn is safe too.
    one = planning.PlanningConfig(turn_lookahead=1)
    assert bool(planning.turn_clear(left_wall, True, one))


def test_reactive_turn_goes_to_the_freer_half():
    assert int(planning.reactive_turn(wall_beside(0.3))) == 2  # wall on the left: turn right
    assert int(planning.reactive_turn(wall_beside(-0.3))) == 1
    assert int(planning.reactive_turn(jnp.full(N_BEAMS, MAX_RANGE))) == 1  # ties turn left


def test_point_cell_and_cell_centre_round_trip():
    origin = jnp.asarray([-5.75, -9.5675], jnp.float32)
    res = jnp.float32(0.1)
    cells = np.array([[0, 0], [3, 7], [95, 57], [115, 115]], np.int32)
    for c in cells:
        xy = planning.cell_centre(jnp.asarray(c), origin, res)
        np.testing.assert_allclose(xy, np.asarray(origin) + (c[::-1] + 0.5) * 0.1, atol=1e-5)
        np.testing.assert_array_equal(planning.point_cell(xy, origin, res, (116, 116)), c)
    # Points off the grid clip to its edge cells.
    far = planning.point_cell(jnp.asarray([1e3, -1e3]), origin, res, (116, 116))
    np.testing.assert_array_equal(far, [0, 115])


# ----------------------------------------------------------------------------- hand-made geometry
def _belief_of(occupied: np.ndarray, unknown: np.ndarray, robot_cell, inflation: int = 0) -> planning.Belief:
    free = ~occupied & ~unknown
    traversable = free & ~np.asarray(planning.dilate(jnp.asarray(occupied), inflation))
    cost = np.where(traversable, 1.0, np.inf).astype(np.float32)
    return planning.Belief(jnp.asarray(occupied), jnp.asarray(free), jnp.asarray(unknown), jnp.asarray(traversable),
                           jnp.asarray(cost), jnp.zeros(2), jnp.zeros(3), jnp.asarray(robot_cell, jnp.int32),
                           jnp.float32(0.1))


def test_frontier_cells_of_a_known_small_grid():
    # A 6 x 7 room: walls along the bottom, top and left, its right two columns unknown
    # (rows 1-4), one wall cell inside.
    occupied = np.zeros((6, 7), bool)
    occupied[0, :] = occupied[-1, :] = occupied[:, 0] = True
    occupied[2, 2] = True
    unknown = np.zeros((6, 7), bool)
    unknown[1:5, 5:7] = True
    b = _belief_of(occupied, unknown, (1, 1))
    got = np.asarray(planning.frontier_cells(b, reach=1))
    want = np.zeros((6, 7), bool)
    want[1:5, 4] = True  # the free column beside the unknown block (Chebyshev neighbours)
    np.testing.assert_array_equal(got, want)


def test_the_path_to_the_nearest_frontier_goes_round_one_obstacle():
    # 7 x 9 free grid, a wall segment at column 4 (rows 0-4), unknown cells at the far right.
    occupied = np.zeros((7, 9), bool)
    occupied[0:5, 4] = True
    unknown = np.zeros((7, 9), bool)
    unknown[:, 8] = True
    b = _belief_of(occupied, unknown, (0, 0))
    d = np.asarray(planning.path_distance(planning.one_hot_cell(b.cell, (7, 9)), planning.unit_cost(b)))
    frontier = np.asarray(planning.frontier_cells(b))
    np.testing.assert_array_equal(np.flatnonzero(frontier.any(0)), [7])
    # Round the wall: up to row 5 (5 steps), across 7 columns, back down: the nearest frontier
    # cell by path is (5, 7) at 5 + 7 = 12 steps (Manhattan round the wall's top).
    dist = np.where(frontier, d, np.inf)
    assert dist.min() == 12.0
    assert np.unravel_index(np.argmin(dist), dist.shape) == (5, 7)
    # Straight through the wall it would be 7: the obstacle matters.
    assert d[0, 7] == 5 + 7 + 5


def test_the_waypoint_lies_on_a_shortest_path_where_it_enters_the_window():
    occupied = np.zeros((7, 9), bool)
    occupied[0:5, 4] = True
    b = _belief_of(occupied, np.zeros((7, 9), bool), (0, 0))
    cost = planning.unit_cost(b)
    from_robot = planning.path_distance(planning.one_hot_cell(b.cell, (7, 9)), cost)
    target = jnp.asarray([0, 8], jnp.int32)
    to_target = np.asarray(planning.path_distance(planning.one_hot_cell(target, (7, 9)), cost))
    for window in (1, 2, 3):
        cell, ok = planning.waypoint(from_robot, target, b.cell, window)
        i, j = np.asarray(cell)
        assert bool(ok) and max(abs(i), abs(j)) == window  # where the path enters the window
        total = float(np.asarray(from_robot)[0, 8])
        assert float(np.asarray(from_robot)[i, j]) + to_target[i, j] == total  # on a shortest path
    # A target the robot cannot reach gives no path.
    walled = occupied.copy()
    walled[:, 4] = True
    b = _belief_of(walled, np.zeros((7, 9), bool), (0, 0))
    field = planning.path_distance(planning.one_hot_cell(b.cell, (7, 9)), planning.unit_cost(b))
    _, ok = planning.waypoint(field, target, b.cell, 2)
    assert not bool(ok)


def test_the_stored_path_runs_down_the_field_through_the_waypoint_and_past_it():
    occupied = np.zeros((7, 9), bool)
    occupied[0:5, 4] = True
    b = _belief_of(occupied, np.zeros((7, 9), bool), (0, 0))
    from_robot = planning.path_distance(planning.one_hot_cell(b.cell, (7, 9)), planning.unit_cost(b))
    field = np.asarray(from_robot)
    target = jnp.asarray([0, 8], jnp.int32)
    window, behind, n = 2, 2, 10
    cell, ok, path = planning.plan_path(from_robot, target, b.cell, window, n, behind)
    want_cell, want_ok = planning.waypoint(from_robot, target, b.cell, window)
    np.testing.assert_array_equal(cell, want_cell)
    assert bool(ok) == bool(want_ok)
    path = np.asarray(path)
    assert path.shape == (n, 2)
    np.testing.assert_array_equal(path[n - 1 - behind], cell)  # the waypoint, then `behind` cells past it
    steps = np.abs(np.diff(path, axis=0)).sum(1)
    assert np.all(steps == 1)  # a 4-connected walk (the 20-step path is longer than n)
    values = field[path[:, 0], path[:, 1]]
    assert np.all(np.diff(values) < 0)  # down the cost field toward the robot
    # A walk shorter than the store: the target repeated in front.
    cell, _, long = planning.plan_path(from_robot, target, b.cell, window, 40, behind)
    long = np.asarray(long)
    first = int(np.argmax(~(long == [0, 8]).all(1)))  # the first stored cell past the target
    assert first >= 1 and (long[:first] == [0, 8]).all()
    assert np.all(np.abs(np.diff(long[first - 1:], axis=0)).sum(1) == 1)
    np.testing.assert_array_equal(long[-n:], path)
    # From the robot's cell at the plan, the stored waypoint is the plan's; farther along the
    # path it moves on toward the target; away from the path there is none.
    got, found, index = planning.stored_waypoint(jnp.asarray(path), b.cell, window)
    np.testing.assert_array_equal(got, cell)
    assert bool(found) and int(index) == n - 1 - behind
    ahead = jnp.asarray(path[n - 1 - behind - 2])  # the robot moved two cells along it
    got, found, index = planning.stored_waypoint(jnp.asarray(path), ahead, window)
    assert bool(found) and int(index) < n - 1 - behind
    assert max(abs(np.asarray(got) - np.asarray(ahead))) == window
    _, found, _ = planning.stored_waypoint(jnp.asarray(path), jnp.asarray([6, 0], jnp.int32), window)
    assert not bool(found)
