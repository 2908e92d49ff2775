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
cells from a set of sources (a step costs 1, more near walls: ``wall_cost``), by alternating
sweeps along the four axis directions, each a min-plus prefix scan along rows or columns
(a sequential loop over the rows, one vector op per row: on a CPU several times faster
than ``lax.associative_scan``, and the same values; only the rows and columns that hold a
traversable cell are swept, the rest staying unreached), until nothing changes. A sweep
carries a distance along a whole straight run at once, so the number of iterations follows
the number of turns of the longest shortest path, not its length. The
metric is Manhattan (cells), a stated simplification of the Euclidean path length; with the
wall-averse costs a path keeps off walls where there is room.

**Frontiers** (:func:`frontier_cells`): traversable cells with an unknown cell within
``reach`` cells (Chebyshev: the square dilation of the unknown set).

**Follower** (:func:`waypoint`, :func:`plan_path`, :func:`follow`): the path from the robot to
the target is walked back from the target over the cost field from the robot, to the cell
where it enters a small window around the robot: the waypoint (one field serves both the
choice of the target and the path). A plan keeps ``path_cells`` cells of the path round
that waypoint (up to it from the target's side, and ``window`` past it); until the next plan
the waypoint is the stored cell nearest the target that lies in the window round the
robot's new cell (:func:`stored_waypoint`). The planners plan every ``replan_every``
decisions, and at once when the target may be lost or the robot has left its stored path
(no stored cell in the window) or come to its end
(:func:`activeslam.policies.frontier.scheduled`); in between a decision pools no grid.
The robot turns toward the waypoint while its bearing is off by more than ``heading_tol``,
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
      replan_every: decisions between two plans (belief grid, path costs, the target's
        choice, the path); 1 plans at every decision. In between, the robot follows the
        stored path (see the module docstring).
      path_cells: planning cells of the path a plan stores: the waypoint, those before it
        toward the target and ``window`` past it toward the robot (a forward decision
        advances about 3: enough for ``replan_every`` decisions).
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
    replan_every: int = 4
    path_cells: int = 32

    def __post_init__(self):
        if (self.factor < 1 or self.inflation < 0 or self.max_sweeps < 1 or self.window < 1
                or self.replan_every < 1 or self.path_cells < 1):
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


def _pool_known(visits: jnp.ndarray, f: int) -> jnp.ndarray:
    """bool: at least half the fine cells of each f x f block visited (``visits > 0``), by an
    integer count (on a CPU several times faster than a float mean; the same test)."""
    h, w = visits.shape
    seen = (visits[: h - h % f, : w - w % f] > 0).reshape(h // f, f, w // f, f)
    return 2 * seen.astype(jnp.int32).sum((1, 3)) >= f * f


def _shift_or(mask: jnp.ndarray, radius: int, axis: int) -> jnp.ndarray:
    """OR of ``mask`` shifted by -radius .. radius along ``axis`` (False shifted in)."""
    n = mask.shape[axis]
    pad = [(0, 0)] * mask.ndim
    pad[axis] = (radius, radius)
    padded = jnp.pad(mask, pad)
    out = jax.lax.slice_in_dim(padded, 0, n, axis=axis)
    for i in range(1, 2 * radius + 1):
        out = out | jax.lax.slice_in_dim(padded, i, i + n, axis=axis)
    return out


def dilate(mask: jnp.ndarray, radius: int) -> jnp.ndarray:
    """bool[h, w] cells within ``radius`` (Chebyshev) of a True cell (static radius).

    The square window is separable: shifted ORs along the columns, then along the rows
    (on a CPU 2-5x faster than ``lax.reduce_window``)."""
    if radius <= 0:
        return mask
    return _shift_or(_shift_or(mask, radius, 0), radius, 1)


def dilations(mask: jnp.ndarray, radii: tuple[int, ...]) -> list[jnp.ndarray]:
    """:func:`dilate` of ``mask`` by each of the increasing ``radii``, each grown from the one
    before (a square of radius a dilated by b is the square of radius a + b)."""
    out, done, grown = [], 0, mask
    for r in radii:
        if r < done:
            raise ValueError(f"dilations needs increasing radii, got {radii}")
        grown = dilate(grown, r - done)
        out.append(grown)
        done = r
    return out


def belief(filter_state: FilterState, resolution: float, config: PlanningConfig) -> Belief:
    """The best particle's planning grid (see the module docstring)."""
    best = jnp.argmax(filter_state.log_weights)
    counts = filter_state.counts[best]
    hits, visits = counts[..., 0], counts[..., 1]
    occ = (visits > 0) & (hits > config.occ_threshold * visits)
    f = config.factor
    occupied = _pool_any(occ, f)
    known = _pool_known(visits, f)
    free = known & ~occupied
    unknown = ~known & ~occupied
    near, *rings = dilations(occupied, tuple(config.inflation + k for k in range(len(config.wall_cost) + 1)))
    traversable = free & ~near
    cost = jnp.ones(occupied.shape, jnp.float32)
    for ring, extra in zip(rings, config.wall_cost):
        cost = cost + extra * ring
    cost = jnp.where(traversable, cost, INF)
    res = jnp.float32(resolution * f)
    pose = filter_state.particles[best]
    cell = point_cell(pose[:2], filter_state.origin, res, occupied.shape)
    return Belief(occupied, free, unknown, traversable, cost, filter_state.origin, pose, cell, res)


def locate(filter_state: FilterState, resolution: float, config: PlanningConfig
           ) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """``(pose f32[3], cell i32[2], origin f32[2], planning resolution f32[])`` of the best
    particle, as :func:`belief` has them, without pooling any grid."""
    best = jnp.argmax(filter_state.log_weights)
    h, w = filter_state.counts.shape[1:3]
    shape = (h // config.factor, w // config.factor)
    res = jnp.float32(resolution * config.factor)
    pose = filter_state.particles[best]
    return pose, point_cell(pose[:2], filter_state.origin, res, shape), filter_state.origin, res


def point_cell(xy: jnp.ndarray, origin: jnp.ndarray, resolution, shape: tuple[int, int]) -> jnp.ndarray:
    """i32[2] (row, column) of the planning cell holding world point ``xy``, clipped to the grid."""
    j = jnp.floor((xy[0] - origin[0]) / resolution).astype(jnp.int32)
    i = jnp.floor((xy[1] - origin[1]) / resolution).astype(jnp.int32)
    return jnp.stack([jnp.clip(i, 0, shape[0] - 1), jnp.clip(j, 0, shape[1] - 1)])


def cell_centre(cell: jnp.ndarray, origin: jnp.ndarray, resolution) -> jnp.ndarray:
    """f32[2] world (x, y) of a planning cell's centre."""
    return origin + (cell[::-1].astype(jnp.float32) + 0.5) * resolution


def _sweep_span(d: jnp.ndarray, step: jnp.ndarray, lo: jnp.ndarray, hi: jnp.ndarray, reverse: bool) -> jnp.ndarray:
    """The min-plus prefix scan down (or up) rows ``lo .. hi - 1`` of ``d`` [..., h, w] (rows
    on axis -2): ``out[i] = min(d[i], out[i -+ 1] + step[i])``, one vector op per row. Rows
    outside the span must be all ``inf`` in ``step`` (nothing passes them; they keep ``d``)."""

    def relax(k, carry):
        d, prev = carry
        i = hi - 1 - (k - lo) if reverse else k
        row = jnp.minimum(jax.lax.dynamic_index_in_dim(d, i, -2, False),
                          prev + jax.lax.dynamic_index_in_dim(step, i, -2, False))
        return jax.lax.dynamic_update_index_in_dim(d, row, i, -2), row

    prev = jnp.full(d.shape[:-2] + d.shape[-1:], INF, d.dtype)
    return jax.lax.fori_loop(lo, hi, relax, (d, prev))[0]


def _span(ok: jnp.ndarray, axis: int) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(first, last + 1) index along ``axis`` (-2 or -1) of the lines of ``ok`` [..., h, w]
    that hold a True cell in any leading index; (0, 0) when none does."""
    other = -1 if axis == -2 else -2
    lines = ok.any(axis=other).reshape(-1, ok.shape[axis]).any(0)
    n = lines.shape[0]
    lo = jnp.argmax(lines).astype(jnp.int32)
    hi = (n - jnp.argmax(lines[::-1])).astype(jnp.int32)
    return jnp.where(lines.any(), lo, 0), jnp.where(lines.any(), hi, 0)


@jax.custom_batching.custom_vmap
def _relax(d: jnp.ndarray, step: jnp.ndarray) -> jnp.ndarray:
    """One iteration of the four sweeps over ``d`` [..., h, w] (leading axes: fields side by
    side), along each row then down each column, each over the span of lines holding a
    traversable cell in any of them (the rest stay ``inf``: skipping them changes nothing)."""
    ok = jnp.isfinite(step)
    r_lo, r_hi = _span(ok, -2)
    c_lo, c_hi = _span(ok, -1)
    d_t, step_t = jnp.swapaxes(d, -1, -2), jnp.swapaxes(step, -1, -2)
    d_t = _sweep_span(_sweep_span(d_t, step_t, c_lo, c_hi, False), step_t, c_lo, c_hi, True)
    d = jnp.swapaxes(d_t, -1, -2)
    return _sweep_span(_sweep_span(d, step, r_lo, r_hi, False), step, r_lo, r_hi, True)


@_relax.def_vmap
def _relax_vmap(axis_size, in_batched, d, step):
    # Under vmap the batch is one more leading axis and the spans their union, so the loops'
    # bounds stay unbatched (a batched bound would gather and scatter every row).
    d, step = (x if b else jnp.broadcast_to(x, (axis_size,) + x.shape) for x, b in zip((d, step), in_batched))
    return _relax(d, step), True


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
        new = _relax(d, step)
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
    cell, reachable, _ = plan_path(field, target, robot, window, 1)
    return cell, reachable


def plan_path(field: jnp.ndarray, target: jnp.ndarray, robot: jnp.ndarray, window: int, n_cells: int,
              behind: int = 0) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """:func:`waypoint`'s walk, then ``behind`` more steps of it toward the robot's sources,
    and the last ``n_cells`` cells the walk visited.

    Returns ``(cell i32[2], reachable bool[], path i32[n_cells, 2])``: ``cell`` is the
    waypoint; ``path`` runs from the target's side toward the robot and ends ``behind``
    cells past the waypoint (fewer where a source comes first); ``path[0]`` is the stored
    cell nearest the target (the target itself repeated where the walk is shorter than
    ``n_cells``).
    """
    h, w = field.shape
    padded = jnp.pad(field, 1, constant_values=INF)
    moves = jnp.asarray([[-1, 0], [1, 0], [0, -1], [0, 1]], jnp.int32)
    limit = 2 * (h + w) * 4

    def near(c):
        return jnp.max(jnp.abs(c - robot)) <= window

    def step(carry):
        c, k, ring = carry
        nb = c[None, :] + moves
        vals = padded[nb[:, 0] + 1, nb[:, 1] + 1]
        nxt = nb[jnp.argmin(vals)]
        return nxt, k + 1, ring.at[(k + 1) % n_cells].set(nxt)

    def to_window(carry):
        c, k, _ = carry
        return ~near(c) & (field[c[0], c[1]] > 0) & (k < limit)

    reachable = jnp.isfinite(field[target[0], target[1]])
    start = jnp.where(reachable, target, robot).astype(jnp.int32)
    ring = jnp.broadcast_to(start, (n_cells, 2))  # ring[k % n_cells]: the walk's k-th cell
    cell, k_entry, ring = jax.lax.while_loop(to_window, step, (start, jnp.int32(0), ring))

    def past(carry):
        c, k, _ = carry
        return (k < k_entry + behind) & (field[c[0], c[1]] > 0) & (k < limit)

    _, k, ring = jax.lax.while_loop(past, step, (cell, k_entry, ring))
    return cell, reachable, jnp.roll(ring, -((k + 1) % n_cells), axis=0)


def frontier_at(filter_state: FilterState, cell: jnp.ndarray, resolution: float, config: PlanningConfig,
                reach: int = 1) -> jnp.ndarray:
    """bool[] whether planning ``cell`` is a frontier cell (:func:`frontier_cells` of the
    :func:`belief`), from the best particle's cells around it alone: the same answer
    without pooling the whole grid."""
    radius = max(config.inflation, reach)
    k, f = 2 * radius + 1, config.factor
    best = jnp.argmax(filter_state.log_weights)
    h, w = filter_state.counts.shape[1] // f, filter_state.counts.shape[2] // f
    corner = jnp.clip(cell - radius, 0, jnp.asarray([max(h - k, 0), max(w - k, 0)]))
    size = (min(k, h), min(k, w))
    counts = jax.lax.dynamic_slice(filter_state.counts, (best, corner[0] * f, corner[1] * f, 0),
                                   (1, size[0] * f, size[1] * f, filter_state.counts.shape[3]))[0]
    hits, visits = counts[..., 0], counts[..., 1]
    occupied = _pool_any((visits > 0) & (hits > config.occ_threshold * visits), f)
    known = _pool_known(visits, f)
    traversable = known & ~occupied & ~dilate(occupied, config.inflation)
    frontier = traversable & dilate(~known & ~occupied, reach)
    at = cell - corner
    return frontier[at[0], at[1]]


def stored_waypoint(path: jnp.ndarray, robot: jnp.ndarray, window: int) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """The waypoint on a stored path (:func:`plan_path`) for the robot's cell now: the stored
    cell nearest the target within ``window`` of ``robot``.

    Returns ``(cell i32[2], found bool[], index i32[])``; ``found`` False: no stored cell is in
    the window (the robot has left the path); ``index`` 0: the path's stored end is in it.
    """
    inside = jnp.max(jnp.abs(path - robot[None, :]), axis=-1) <= window
    index = jnp.argmax(inside).astype(jnp.int32)
    return path[index], inside.any(), index


def follow(pose: jnp.ndarray, origin: jnp.ndarray, resolution, waypoint_cell: jnp.ndarray, has_path: jnp.ndarray,
           ranges: jnp.ndarray, config: PlanningConfig, committed: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """The action that moves the robot (the best particle's ``pose`` on the planning grid of
    ``origin`` and ``resolution``: :func:`locate`) toward ``waypoint_cell`` (:func:`waypoint`),
    and the turn it is committed to (i32[]: 0 none, 1 left, 2 right; keep it in the policy's state).

    While the band ahead is blocked, the robot keeps turning the way it chose when it first
    became blocked (its freer side): turning toward the waypoint and away from the wall in
    turn would creep it into the wall. Without a path, the reactive rule decides.
    """
    target_xy = cell_centre(waypoint_cell, origin, resolution)
    bearing = jnp.arctan2(target_xy[1] - pose[1], target_xy[0] - pose[0])
    err = wrap_angle(bearing - pose[2])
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
