"""What the planners share: the belief grid of the filter's best particle, shortest paths on
its free space, frontiers, and a follower that turns a path into the three actions.

Everything is jit- and vmap-able with static shapes; nothing here sees the ground truth.

**Belief grid.** The planners plan on the map of the particle with the largest weight, in
its own frame (its pose and its grid agree with each other even when both are off). The
filter's cells (0.05 m) are pooled ``factor`` x ``factor`` into planning cells (0.1 m by
default): a planning cell is *occupied* when any of its cells is (gmapping's fullness rule,
``hits > occ_threshold * visits``), *unknown* when fewer than half of its cells were ever
visited, *free* otherwise. *Traversable* cells are the free ones farther than
``inflation`` planning cells (Chebyshev) from every occupied one: with 0.1 m cells and
inflation 2, every traversable cell centre is at least about 0.2 m (the collision radius)
from the nearest occupied cell's edge.

**Shortest paths** (:func:`path_distance`): least-cost 4-connected paths on the traversable
cells from a set of sources (a step costs 1, more near walls: ``wall_cost``), by alternating sweeps along the four axis directions, each a
min-plus prefix scan (``lax.associative_scan``) along rows or columns, until nothing
changes. A sweep carries a distance along a whole straight run at once, so the number of
iterations follows the number of turns of the longest shortest path, not its length. The
metric is Manhattan (cells), a stated simplification of the Euclidean path length; with the
wall-averse costs a path keeps off walls where there is room.

**Frontiers** (:func:`frontier_cells`): traversable cells with an unknown cell within
``reach`` cells (Chebyshev: the square dilation of the unknown set).

**Follower** (:func:`waypoint`, :func:`follow`): the path from the robot to the target is
walked back from the target over the cost field from the robot, to the cell where it enters
a small window around the robot: the waypoint (one field per decision serves both the
choice of the target and the path);
the robot turns toward the waypoint while its bearing is off by more than ``heading_tol``,
and drives forward otherwise when no lidar return lies in the band a forward decision
would sweep. A blocked band turns the robot to its freer side (the reactive rule), and it
keeps turning that way until the band is clear: a turn creeps forward along a small
circle, and turning toward the waypoint and away from the wall in turn would creep it
into the wall. A waypoint behind the robot also turns it to its freer side. A turn whose
creep over the next few turns would come near a lidar return gives way to the other turn. The paper's actions: 0 forward, 1 turn
left, 2 turn right.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from activeslam.se2 import wrap_angle
from activeslam.slam.types import FilterState
from activeslam.world.sensors import beam_angles

INF = jnp.inf


@dataclasses.dataclass(frozen=True)
class PlanningConfig:
    """Static constants of the belief grid, the paths and the follower.

    Attributes:
      factor: filter cells pooled per planning cell along each axis (2: 0.1 m cells).
      inflation: planning cells (Chebyshev) kept clear of occupied cells.
      occ_threshold: gmapping's fullness threshold (the filter's ``SLAMParams.occ_threshold``).
      max_sweeps: iterations of the four directional sweeps at most.
      window: half-width (planning cells) of the window round the robot where the path's
        waypoint is taken.
      heading_tol: bearing error (rad) under which the robot drives forward (about the
        0.3 rad of one turn decision).
      clear_ahead: the follower drives forward only while no lidar return lies within this
        distance (m) ahead in its swept band: the 0.3 m of a forward decision, then room
        for a whole turn (a turn creeps along a circle of about 0.17 m radius: 0.33 m
        across) beyond the 0.2 m collision radius.
      clear_half_width: the half-width (m) of that band: the collision radius and a margin.
      behind: a bearing error (rad) beyond which the robot turns to its freer side.
      turn_v, turn_omega: the speed (m/s) and turn rate (rad/s) of a turn decision (the
        paper's actions, one second each).
      turn_lookahead: turns ahead whose creep is checked against the lidar.
      turn_margin: the least distance (m) from a return that checked creep keeps.
      wall_cost: extra path cost of entering a cell within ``inflation + 1``,
        ``inflation + 2``, ... cells of an occupied one (paths keep off walls where there is room).
    """

    factor: int = 2
    inflation: int = 2
    occ_threshold: float = 0.1
    max_sweeps: int = 64
    window: int = 5
    heading_tol: float = 0.3
    clear_ahead: float = 0.9
    clear_half_width: float = 0.3
    behind: float = 1.6
    turn_v: float = 0.05
    turn_omega: float = 0.3
    turn_lookahead: int = 5
    turn_margin: float = 0.25
    wall_cost: tuple[float, ...] = (3.0, 1.0)

    def __post_init__(self):
        if self.factor < 1 or self.inflation < 0 or self.max_sweeps < 1 or self.window < 1:
            raise ValueError(f"invalid planning config {self}")


@jax.tree_util.register_dataclass
@dataclasses.dataclass
class Belief:
    """The planning grid of one filter (leaves of one environment).

    Fields:
      occupied, free, unknown, traversable: bool[h, w] planning cells.
      origin: f32[2] world (x, y) of the lower-left corner of planning cell [0, 0] (m).
      pose: f32[3] the best particle's pose (m, rad).
      cell: i32[2] the planning cell (row, column) of that pose.
      resolution: f32[] planning cell size (m).
    """

    occupied: jnp.ndarray
    free: jnp.ndarray
    unknown: jnp.ndarray
    traversable: jnp.ndarray
    cost: jnp.ndarray
    origin: jnp.ndarray
    pose: jnp.ndarray
    cell: jnp.ndarray
    resolution: jnp.ndarray


def _pool_any(x: jnp.ndarray, f: int) -> jnp.ndarray:
    h, w = x.shape
    return x[: h - h % f, : w - w % f].reshape(h // f, f, w // f, f).any((1, 3))


def _pool_mean(x: jnp.ndarray, f: int) -> jnp.ndarray:
    h, w = x.shape
    return x[: h - h % f, : w - w % f].reshape(h // f, f, w // f, f).mean((1, 3))


def dilate(mask: jnp.ndarray, radius: int) -> jnp.ndarray:
    """bool[h, w] cells within ``radius`` (Chebyshev) of a True cell (static radius)."""
    if radius <= 0:
        return mask
    k = 2 * radius + 1
    return jax.lax.reduce_window(mask, False, jax.lax.bitwise_or, (k, k), (1, 1), "SAME")


def belief(filter_state: FilterState, resolution: float, config: PlanningConfig) -> Belief:
    """The best particle's planning grid (see the module docstring)."""
    best = jnp.argmax(filter_state.log_weights)
    counts = filter_state.counts[best]
    hits, visits = counts[..., 0], counts[..., 1]
    occ = (visits > 0) & (hits > config.occ_threshold * visits)
    f = config.factor
    occupied = _pool_any(occ, f)
    known = _pool_mean((visits > 0).astype(jnp.float32), f) >= 0.5
    free = known & ~occupied
    unknown = ~known & ~occupied
    traversable = free & ~dilate(occupied, config.inflation)
    cost = jnp.ones(occupied.shape, jnp.float32)
    for k, extra in enumerate(config.wall_cost):
        cost = cost + extra * dilate(occupied, config.inflation + 1 + k)
    cost = jnp.where(traversable, cost, INF)
    res = jnp.float32(resolution * f)
    pose = filter_state.particles[best]
    cell = point_cell(pose[:2], filter_state.origin, res, occupied.shape)
    return Belief(occupied, free, unknown, traversable, cost, filter_state.origin, pose, cell, res)


def point_cell(xy: jnp.ndarray, origin: jnp.ndarray, resolution, shape: tuple[int, int]) -> jnp.ndarray:
    """i32[2] (row, column) of the planning cell holding world point ``xy``, clipped to the grid."""
    j = jnp.floor((xy[0] - origin[0]) / resolution).astype(jnp.int32)
    i = jnp.floor((xy[1] - origin[1]) / resolution).astype(jnp.int32)
    return jnp.stack([jnp.clip(i, 0, shape[0] - 1), jnp.clip(j, 0, shape[1] - 1)])


def cell_centre(cell: jnp.ndarray, origin: jnp.ndarray, resolution) -> jnp.ndarray:
    """f32[2] world (x, y) of a planning cell's centre."""
    return origin + (cell[::-1].astype(jnp.float32) + 0.5) * resolution


def _compose(e1, e2):
    # Element (a, b) is the map x -> min(x + a, b); e1 then e2.
    a1, b1 = e1
    a2, b2 = e2
    return a1 + a2, jnp.minimum(b1 + a2, b2)


def _sweep(d: jnp.ndarray, step: jnp.ndarray, axis: int, reverse: bool) -> jnp.ndarray:
    return jax.lax.associative_scan(_compose, (step, d), reverse=reverse, axis=axis)[1]


def path_distance(sources: jnp.ndarray, cost: jnp.ndarray, max_sweeps: int = 64) -> jnp.ndarray:
    """f32[h, w] least 4-connected path cost from the nearest source.

    Args:
      sources: bool[h, w] cells at cost 0 (only those of finite ``cost`` count).
      cost: f32[h, w] the cost of a step into each cell (> 0; inf: not traversable). With
        unit costs the result is the path length in cells.
      max_sweeps: iterations of the four directional sweeps at most (static).
    Returns:
      the cost field; ``inf`` where no path reaches.
    """
    step = cost.astype(jnp.float32)
    d0 = jnp.where(sources & jnp.isfinite(step), 0.0, INF).astype(jnp.float32)

    def body(carry):
        d, _, k = carry
        new = _sweep(d, step, 1, False)
        new = _sweep(new, step, 1, True)
        new = _sweep(new, step, 0, False)
        new = _sweep(new, step, 0, True)
        return new, jnp.any(new < d), k + 1

    def cond(carry):
        _, changed, k = carry
        return changed & (k < max_sweeps)

    d, _, _ = jax.lax.while_loop(cond, body, (d0, jnp.bool_(True), jnp.int32(0)))
    return d


def unit_cost(b: Belief) -> jnp.ndarray:
    """f32[h, w] 1 on traversable cells, inf elsewhere (path lengths in cells)."""
    return jnp.where(b.traversable, 1.0, INF).astype(jnp.float32)


def frontier_cells(b: Belief, reach: int = 1) -> jnp.ndarray:
    """bool[h, w] traversable cells within ``reach`` planning cells of an unknown cell."""
    return b.traversable & dilate(b.unknown, reach)


def one_hot_cell(cell: jnp.ndarray, shape: tuple[int, int]) -> jnp.ndarray:
    """bool[h, w] True at ``cell`` only."""
    return jnp.zeros(shape, bool).at[cell[0], cell[1]].set(True)


def nearest_traversable(b: Belief, radius: int = 3) -> jnp.ndarray:
    """bool[h, w] the robot's cell if traversable, else the traversable cells within
    ``radius`` of it (a robot near a wall, or a pose error, starts its paths from there)."""
    h, w = b.traversable.shape
    ii, jj = jnp.arange(h)[:, None], jnp.arange(w)[None, :]
    near = (jnp.abs(ii - b.cell[0]) <= radius) & (jnp.abs(jj - b.cell[1]) <= radius)
    here = one_hot_cell(b.cell, (h, w)) & b.traversable
    return jnp.where(here.any(), here, near & b.traversable)


def reactive_turn(ranges: jnp.ndarray) -> jnp.ndarray:
    """i32[] 1 (left) when the left half of the scan is freer on average, else 2 (right)."""
    n = ranges.shape[-1]
    return jnp.where(ranges[n - n // 2 :].mean() >= ranges[: n // 2].mean(), 1, 2).astype(jnp.int32)


def path_clear(ranges: jnp.ndarray, length: float, half_width: float, fov: float = math.pi) -> jnp.ndarray:
    """bool[] no lidar return lies in the rectangle the robot would sweep driving ``length``
    metres straight ahead with ``half_width`` (its radius plus a margin) to either side.

    The beams are evenly spread over ``fov`` from right to left (the simulator's lidar).
    """
    angles = beam_angles(ranges.shape[-1], fov)
    x, y = ranges * jnp.cos(angles), ranges * jnp.sin(angles)
    return ~jnp.any((x > 0) & (x < length) & (jnp.abs(y) < half_width))


def turn_clear(ranges: jnp.ndarray, left: bool, config: "PlanningConfig", fov: float = math.pi) -> jnp.ndarray:
    """bool[] the next ``turn_lookahead`` turns to one side keep the robot ``turn_margin``
    metres from every lidar return (a turn drives ``turn_v`` m/s while turning at
    ``turn_omega`` rad/s for one second: the robot creeps along a circle of radius
    ``turn_v / turn_omega``, toward the side it turns to)."""
    radius = config.turn_v / config.turn_omega
    phi = config.turn_omega * jnp.arange(1, config.turn_lookahead + 1)
    side = 1.0 if left else -1.0
    px, py = radius * jnp.sin(phi), side * radius * (1 - jnp.cos(phi))
    angles = beam_angles(ranges.shape[-1], fov)
    x, y = ranges * jnp.cos(angles), ranges * jnp.sin(angles)
    d2 = (x[:, None] - px[None]) ** 2 + (y[:, None] - py[None]) ** 2
    return jnp.all(d2 > config.turn_margin**2)


def waypoint(field: jnp.ndarray, target: jnp.ndarray, robot: jnp.ndarray, window: int) -> tuple[jnp.ndarray, jnp.ndarray]:
    """The path's cell where it enters the ``window`` (Chebyshev) around the robot.

    Walks the least-cost path back from ``target`` to the robot: ``field`` is the cost field
    from the robot's cells (:func:`path_distance`), and each step goes to the 4-neighbour of
    least cost (the path's predecessor), until the cell is within ``window`` of ``robot`` or
    a source. Returns ``(cell i32[2], reachable bool[])``.
    """
    h, w = field.shape
    padded = jnp.pad(field, 1, constant_values=INF)
    moves = jnp.asarray([[-1, 0], [1, 0], [0, -1], [0, 1]], jnp.int32)

    def near(c):
        return jnp.max(jnp.abs(c - robot)) <= window

    def cond(carry):
        c, k = carry
        return ~near(c) & (field[c[0], c[1]] > 0) & (k < 2 * (h + w) * 4)

    def body(carry):
        c, k = carry
        nb = c[None, :] + moves
        vals = padded[nb[:, 0] + 1, nb[:, 1] + 1]
        return nb[jnp.argmin(vals)], k + 1

    reachable = jnp.isfinite(field[target[0], target[1]])
    cell, _ = jax.lax.while_loop(cond, body, (jnp.where(reachable, target, robot).astype(jnp.int32), jnp.int32(0)))
    return cell, reachable


def follow(b: Belief, waypoint_cell: jnp.ndarray, has_path: jnp.ndarray, ranges: jnp.ndarray, config: PlanningConfig,
           committed: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """The action that moves the robot toward ``waypoint_cell`` (:func:`waypoint`), and the
    turn it is committed to (i32[]: 0 none, 1 left, 2 right; keep it in the policy's state).

    While the band ahead is blocked, the robot keeps turning the way it chose when it first
    became blocked (its freer side): turning toward the waypoint and away from the wall in
    turn would creep it into the wall. Without a path, the reactive rule decides.
    """
    target_xy = cell_centre(waypoint_cell, b.origin, b.resolution)
    bearing = jnp.arctan2(target_xy[1] - b.pose[1], target_xy[0] - b.pose[0])
    err = wrap_angle(bearing - b.pose[2])
    clear = path_clear(ranges, config.clear_ahead, config.clear_half_width)
    freer = reactive_turn(ranges)
    # A turn also creeps forward (0.05 m along a circle of about 0.17 m radius, toward the
    # side it turns to): a waypoint behind the robot turns it to its freer side.
    toward = jnp.where(jnp.abs(err) > config.behind, freer, jnp.where(err > 0, 1, 2))
    steer = jnp.where(jnp.abs(err) <= config.heading_tol, 0, toward)
    free_action = jnp.where(has_path, steer, 0)
    blocked_turn = jnp.where(committed > 0, committed, freer)
    action = jnp.where(clear, free_action, blocked_turn).astype(jnp.int32)
    # A turn whose creep would touch a wall gives way to the other turn when that one is safe.
    safe_left, safe_right = turn_clear(ranges, True, config), turn_clear(ranges, False, config)
    action = jnp.where((action == 1) & ~safe_left & safe_right, 2, action)
    action = jnp.where((action == 2) & ~safe_right & safe_left, 1, action).astype(jnp.int32)
    turning = (~clear) & (action > 0)
    return action, jnp.where(turning, action, 0).astype(jnp.int32)
