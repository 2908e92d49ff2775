"""Seeded procedural maps: mazes and rooms-and-corridors, for training and testing on unseen layouts.

Both generators take an integer seed (a NumPy ``default_rng``): the same seed and
parameters give the same map, bit for bit (for a given NumPy version). Their maps share
the conventions of the built-in worlds:

* the robot starts at the world origin, ``start_pose = (0, 0, theta)``, with
  ``theta`` (a multiple of pi/2) facing the longest free straight run from the start, and
  at least :data:`START_CLEARANCE` (0.3 m) from every wall;
* every free cell is reachable from the start: space the robot can never reach (outside
  the outer walls, between rooms) is filled as occupied, so that ``free == reachable``;
* every place with :data:`ROBOT_CLEARANCE` (0.2 m, the collision distance) is connected
  to the start through places with that clearance (checked on the raster before the map
  is returned), so any free pose can be driven to;
* impossible parameters raise a ``ValueError`` that says which and why.

**Maze** (:func:`generate_maze`, geometry :func:`maze_walls`): a lattice of square-ish
cells whose walls (boxes of ``wall_thickness`` centred on the lattice lines) are carved by
a randomized depth-first search into a perfect maze (a spanning tree: exactly one path
between any two cells), after which a fraction ``loop_density`` of the remaining interior
walls is removed at random to create loops. The lattice fills ``size_m``: the number of
cells per axis is the largest whose clear corridor is at least ``corridor_width``, and
the cells are stretched to fill the size exactly, so corridors are ``corridor_width`` or
slightly wider.

**Rooms and corridors** (:func:`generate_rooms`, layout :func:`rooms_layout`):
rectangular rooms of random clear size in ``room_size`` are placed one by one at uniformly
random free positions inside ``size_m`` (until ``n_rooms``, or until not even the smallest
room fits), at least a corridor plus two walls apart; their centres are joined by L-shaped
corridors of clear width ``corridor_width`` along a Euclidean minimum spanning tree, plus a
fraction ``loop_density`` of the links from each room to its three nearest rooms that the
tree does not use (loops). The free space is the
union of the rooms and corridors; everything else is solid (the space between rooms is
unreachable, so solid or thin walls look the same to the robot and its lidar). Layout
coordinates are snapped to :data:`LAYOUT_UNIT` (5 cm) so that the geometry does not
depend on the grid resolution.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
from scipy import ndimage

from activeslam.world.geometry import ROBOT_CLEARANCE, Box, WallSet, rasterize, ray_cast_walls
from activeslam.world.maps import GridMap, MapError, vertex_distance_field

START_CLEARANCE = 0.3  # metres: every generated start is at least this far from a wall
LAYOUT_UNIT = 0.05  # metres: the rooms generator's layout lattice
_MAX_LAYOUTS = 20  # rooms layouts drawn before giving up on the clearance checks
_TIE_EPS = 1e-9  # metres, as in geometry: half-open rectangles robust to float noise
_HEADINGS = (0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi)  # +x, +y, -x, -y: ties go to the first


# ----------------------------------------------------------------------------- checks


def _rng(seed) -> np.random.Generator:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng(int(seed))


def _positive(name: str, value) -> float:
    is_number = isinstance(value, (int, float, np.number)) and not isinstance(value, bool)
    if not (is_number and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number of metres, got {value!r}")
    return float(value)


def _size(name: str, value) -> tuple[float, float]:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (x, y) of metres, got {value!r}") from None
    return _positive(f"{name}[0]", a), _positive(f"{name}[1]", b)


def _fraction(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must lie in [0, 1], got {value!r}")
    return float(value)


def _check_raster(resolution: float, wall_thickness: float, corridor_width: float, min_corridor: float) -> None:
    """Parameters the grid must be able to represent."""
    if wall_thickness < resolution - 1e-12:
        raise ValueError(
            f"wall_thickness {wall_thickness} m is thinner than a cell ({resolution} m): "
            "the raster could lose walls; use thicker walls or a finer resolution"
        )
    if corridor_width < min_corridor - 1e-12:
        raise ValueError(
            f"corridor_width {corridor_width} m is too narrow: it must be at least {min_corridor:.3f} m "
            f"at resolution {resolution} m (twice the clearance the robot needs, plus a cell for the raster)"
        )


def fill_unreachable(grid: GridMap) -> GridMap:
    """The same map with every free cell that is not 4-connected to the start made occupied."""
    return dataclasses.replace(grid, occupancy=grid.occupancy | ~grid.reachable())


def clearance_connected(grid: GridMap, clearance: float = ROBOT_CLEARANCE) -> bool:
    """Whether all cells whose centre has ``clearance`` (m) form one 4-connected region with the start.

    The distance at a cell centre is the bilinear value of the exact corner distance field
    (the mean of its four corners), as :meth:`GridMap.distance_at` computes it.
    """
    vd = vertex_distance_field(grid.occupancy, grid.resolution)
    centre = 0.25 * (vd[:-1, :-1] + vd[1:, :-1] + vd[:-1, 1:] + vd[1:, 1:])
    ok = ~grid.occupancy & (centre >= clearance)
    _, n_regions = ndimage.label(ok)
    i, j = grid.world_to_cell(*grid.start_pose[:2])
    return n_regions == 1 and bool(ok[i, j])


def _finish(grid: GridMap) -> GridMap:
    """Fill the unreachable space and check the guarantees (MapError if one fails)."""
    grid = fill_unreachable(grid)
    grid.validate_start(START_CLEARANCE)
    if not clearance_connected(grid):
        raise MapError(grid.source, "the places with robot clearance are not all connected to the start")
    return grid


def _describe(kind: str, **params) -> str:
    return f"generated:{kind}(" + ", ".join(f"{k}={v!r}" for k, v in params.items()) + ")"


# ----------------------------------------------------------------------------- maze


def maze_walls(
    seed: int,
    size_m: Sequence[float] = (10.0, 10.0),
    corridor_width: float = 1.5,
    wall_thickness: float = 0.15,
    loop_density: float = 0.1,
) -> WallSet:
    """The geometry of :func:`generate_maze` (same arguments but the resolution).

    Returns:
      WallSet of boxes (collinear wall pieces merged; each piece extends ``wall_thickness
      / 2`` past its lattice nodes so that corners close) whose outer faces span ``size_m``,
      shifted so that the start (the centre of a random lattice cell) is the origin;
      ``start_pose = (0, 0, theta)`` faces the longest free axis direction.
    """
    rng = _rng(seed)
    w_m, h_m = _size("size_m", size_m)
    cw = _positive("corridor_width", corridor_width)
    t = _positive("wall_thickness", wall_thickness)
    loops = _fraction("loop_density", loop_density)
    nx = int(math.floor((w_m - t) / (cw + t) + 1e-9))
    ny = int(math.floor((h_m - t) / (cw + t) + 1e-9))
    if nx < 1 or ny < 1:
        raise ValueError(
            f"size_m {tuple(size_m)} cannot hold one maze cell: each axis needs at least "
            f"corridor_width + 2 * wall_thickness = {cw + 2 * t:.3f} m"
        )
    px, py = (w_m - t) / nx, (h_m - t) / ny  # lattice pitch: cells stretched to fill the size

    # Randomized depth-first search from the start cell. v_wall[i, j]: the wall between
    # cells (i, j) and (i + 1, j) (x neighbours); h_wall[i, j]: between (i, j) and (i, j + 1).
    v_wall = np.ones((max(nx - 1, 0), ny), bool)
    h_wall = np.ones((nx, max(ny - 1, 0)), bool)
    start = (int(rng.integers(nx)), int(rng.integers(ny)))
    visited = np.zeros((nx, ny), bool)
    visited[start] = True
    stack = [start]
    while stack:
        i, j = stack[-1]
        nbrs = [(a, b) for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)) if 0 <= a < nx and 0 <= b < ny]
        nbrs = [c for c in nbrs if not visited[c]]
        if not nbrs:
            stack.pop()
            continue
        a, b = nbrs[int(rng.integers(len(nbrs)))]
        if a != i:
            v_wall[min(a, i), j] = False
        else:
            h_wall[i, min(b, j)] = False
        visited[a, b] = True
        stack.append((a, b))

    # Loops: knock down a fraction of the interior walls the tree kept.
    remaining = [("v", i, j) for i, j in zip(*np.nonzero(v_wall))] + [("h", i, j) for i, j in zip(*np.nonzero(h_wall))]
    n_remove = int(round(loops * len(remaining)))
    for k in rng.choice(len(remaining), size=n_remove, replace=False) if n_remove else ():
        kind, i, j = remaining[int(k)]
        (v_wall if kind == "v" else h_wall)[i, j] = False

    # Boxes along each lattice line, one per run of consecutive wall pieces.
    sx, sy = 0.5 * t + (start[0] + 0.5) * px, 0.5 * t + (start[1] + 0.5) * py  # start, layout frame
    xs = 0.5 * t + np.arange(nx + 1) * px - sx  # lattice lines in the world frame
    ys = 0.5 * t + np.arange(ny + 1) * py - sy
    walls: list[Box] = []

    def runs(present: np.ndarray):
        edges = np.diff(np.concatenate([[0], present.astype(np.int8), [0]]))
        return zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0])

    for i in range(nx + 1):
        present = np.ones(ny, bool) if i in (0, nx) else v_wall[i - 1]
        for a, b in runs(present):
            walls.append(Box(xs[i], ys[a] - 0.5 * t, xs[i], ys[b] + 0.5 * t, t))
    for j in range(ny + 1):
        present = np.ones(nx, bool) if j in (0, ny) else h_wall[:, j - 1]
        for a, b in runs(present):
            walls.append(Box(xs[a] - 0.5 * t, ys[j], xs[b] + 0.5 * t, ys[j], t))
    ranges = ray_cast_walls(walls, 0.0, 0.0, np.array(_HEADINGS), 1e6)
    return WallSet(tuple(walls), (0.0, 0.0, _HEADINGS[int(np.argmax(ranges))]))


def generate_maze(
    seed: int,
    size_m: Sequence[float] = (10.0, 10.0),
    corridor_width: float = 1.5,
    wall_thickness: float = 0.15,
    loop_density: float = 0.1,
    resolution: float = 0.05,
) -> GridMap:
    """A random maze (randomized DFS, then loops) as an occupancy grid.

    Args:
      seed: non-negative integer; the same seed and arguments give the same map.
      size_m: (width, height) in metres of the maze's outer faces.
      corridor_width: minimum clear corridor width (m); at least 2 * START_CLEARANCE plus
        a cell, so that the start (a cell centre) has its 0.3 m.
      wall_thickness: wall thickness (m), at least one cell.
      loop_density: fraction in [0, 1] of the perfect maze's interior walls removed.
      resolution: cell size (m).
    Returns:
      GridMap (``name`` "maze-<seed>") with the start at (0, 0, theta), every free cell
      reachable from it.
    Raises:
      ValueError on impossible parameters.
    """
    r = _positive("resolution", resolution)
    t = _positive("wall_thickness", wall_thickness)
    cw = _positive("corridor_width", corridor_width)
    _check_raster(r, t, cw, 2 * START_CLEARANCE + r)
    walls = maze_walls(seed, size_m, cw, t, loop_density)
    source = _describe(
        "maze", seed=seed, size_m=tuple(size_m), corridor_width=cw, wall_thickness=t, loop_density=loop_density
    )
    grid = rasterize(walls, resolution=r, margin=0.0, name=f"maze-{seed}", source=source)
    # The lattice guarantees the checks; _finish keeps them honest (and fills outside the walls).
    return _finish(grid)


# ----------------------------------------------------------------------------- rooms


Rect = tuple[float, float, float, float]  # (x0, y0, x1, y1) metres, half-open [x0, x1) x [y0, y1)


@dataclasses.dataclass(frozen=True)
class RoomsLayout:
    """The geometry of a rooms-and-corridors map: free space = union of rectangles.

    Attributes:
      rooms: clear room rectangles (x0, y0, x1, y1) in metres, world frame.
      corridors: clear corridor rectangles (two per L-shaped corridor).
      bounds: (xmin, xmax, ymin, ymax) of the whole map (m); outside the rectangles is solid.
      start_pose: (0, 0, theta): the centre of the start room is the world origin.
    """

    rooms: tuple[Rect, ...]
    corridors: tuple[Rect, ...]
    bounds: tuple[float, float, float, float]
    start_pose: tuple[float, float, float]

    @property
    def rects(self) -> tuple[Rect, ...]:
        return self.rooms + self.corridors

    def free_at(self, x, y) -> np.ndarray:
        """bool[...]: whether each point (m) lies in free space (half-open rectangles)."""
        x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
        out = np.zeros(x.shape, bool)
        for rect in self.rects:
            out |= _in_rect(rect, x, y)
        return out

    def rasterize(self, resolution: float = 0.05, name: str = "rooms", source: str = "<rooms>") -> GridMap:
        """GridMap over ``bounds`` (origin on the resolution lattice): free iff centre is free."""
        r = float(resolution)
        xmin, xmax, ymin, ymax = self.bounds
        j0, j1 = math.floor(xmin / r + 1e-9), math.ceil(xmax / r - 1e-9)
        i0, i1 = math.floor(ymin / r + 1e-9), math.ceil(ymax / r - 1e-9)
        origin = (round(j0 * r, 12), round(i0 * r, 12))
        free = np.zeros((i1 - i0, j1 - j0), bool)
        for rect in self.rects:
            ja = max(math.floor((rect[0] - origin[0]) / r) - 1, 0)
            jb = min(math.ceil((rect[2] - origin[0]) / r) + 1, free.shape[1])
            ia = max(math.floor((rect[1] - origin[1]) / r) - 1, 0)
            ib = min(math.ceil((rect[3] - origin[1]) / r) + 1, free.shape[0])
            xs = origin[0] + (np.arange(ja, jb) + 0.5) * r
            ys = origin[1] + (np.arange(ia, ib) + 0.5) * r
            free[ia:ib, ja:jb] |= _in_rect(rect, xs[None, :], ys[:, None])
        return GridMap(
            occupancy=~free, resolution=r, origin=origin, start_pose=self.start_pose, name=name, source=source
        )


def _in_rect(rect: Rect, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    x0, y0, x1, y1 = rect
    return (x >= x0 - _TIE_EPS) & (x < x1 - _TIE_EPS) & (y >= y0 - _TIE_EPS) & (y < y1 - _TIE_EPS)


def _free_run(rects: Sequence[Rect], dx: int, dy: int) -> float:
    """Length (m) of the free straight run from the origin along an axis direction (dx, dy)."""
    t = 0.0
    while True:
        px, py = t * dx, t * dy
        # The farthest exit, along the ray, of the rectangles holding the current point.
        reach = max(
            [t]
            + [
                (x1 if dx > 0 else -x0) if dx else (y1 if dy > 0 else -y0)
                for x0, y0, x1, y1 in rects
                if x0 <= px <= x1 and y0 <= py <= y1
            ]
        )
        if reach <= t + 1e-12:
            return t
        t = reach


def _spanning_tree(c: np.ndarray) -> list[tuple[int, int]]:
    """Prim's minimum spanning tree over points c: f64[n, 2]; edges (i, j), i < j."""
    n = len(c)
    d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    in_tree = np.zeros(n, bool)
    in_tree[0] = True
    best, parent = d[0].copy(), np.zeros(n, int)
    edges = []
    for _ in range(n - 1):
        k = int(np.argmin(np.where(in_tree, np.inf, best)))
        edges.append((min(k, int(parent[k])), max(k, int(parent[k]))))
        in_tree[k] = True
        closer = d[k] < best
        best, parent = np.where(closer, d[k], best), np.where(closer, k, parent)
    return edges


def _free_positions(taken: np.ndarray, w: int, h: int, border: int, gap: int) -> np.ndarray:
    """bool[nx, ny]: lower-left corners (offset by ``border``) where a w x h room keeps ``gap`` from every room.

    ``taken`` is the summed-area table (f[wu + 1, hu + 1]) of the unit cells rooms cover.
    """
    wu, hu = taken.shape[0] - 1, taken.shape[1] - 1
    xs = np.arange(border, wu - border - w + 1)
    ys = np.arange(border, hu - border - h + 1)
    x0, x1 = np.clip(xs - gap, 0, wu), np.clip(xs + w + gap, 0, wu)
    y0, y1 = np.clip(ys - gap, 0, hu), np.clip(ys + h + gap, 0, hu)
    s = taken[x1][:, y1] - taken[x0][:, y1] - taken[x1][:, y0] + taken[x0][:, y0]
    return s == 0


def _draw_rooms_layout(rng, w_m, h_m, room_size, cw, t, n_rooms, loops) -> RoomsLayout:
    u = LAYOUT_UNIT
    wu, hu = int(math.floor(w_m / u + 1e-9)), int(math.floor(h_m / u + 1e-9))
    border = int(math.ceil(t / u - 1e-9))  # solid round the map (units)
    wc = int(math.ceil(cw / u - 1e-9))
    gap = wc + 2 * border  # between rooms: room for a corridor with a wall on each side
    lo, hi = int(math.ceil(room_size[0] / u - 1e-9)), int(math.floor(room_size[1] / u + 1e-9))
    if lo > min(wu, hu) - 2 * border:
        raise ValueError(f"size_m ({w_m}, {h_m}) cannot hold a {room_size[0]} m room inside {t} m walls")
    rooms: list[tuple[int, int, int, int]] = []  # (x, y, w, h) in units
    taken = np.zeros((wu + 1, hu + 1), np.int64)  # summed-area table of the rooms' unit cells
    while n_rooms is None or len(rooms) < n_rooms:
        # A random size, else the smallest room; then a uniformly random free position.
        w = int(rng.integers(lo, min(hi, wu - 2 * border) + 1))
        h = int(rng.integers(lo, min(hi, hu - 2 * border) + 1))
        ok = _free_positions(taken, w, h, border, gap)
        if not ok.any():
            w = h = lo
            ok = _free_positions(taken, w, h, border, gap)
            if not ok.any():
                break  # saturated: not even the smallest room fits
        xs, ys = np.nonzero(ok)
        k = int(rng.integers(len(xs)))
        x, y = border + int(xs[k]), border + int(ys[k])
        rooms.append((x, y, w, h))
        cells = np.zeros((wu, hu), np.int64)
        for rx, ry, rw, rh in rooms:
            cells[rx : rx + rw, ry : ry + rh] = 1
        taken[1:, 1:] = cells.cumsum(0).cumsum(1)
    if n_rooms is not None and len(rooms) < n_rooms:
        raise ValueError(
            f"only {len(rooms)} of n_rooms={n_rooms} rooms of size {tuple(room_size)} m fit in {w_m} x {h_m} m; "
            "ask for fewer or smaller rooms, or a larger map"
        )
    centres = np.array([(x + w // 2, y + h // 2) for x, y, w, h in rooms], float)
    links = _spanning_tree(centres)
    if len(rooms) > 2:
        d = np.hypot(*(centres[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
        near = np.argsort(d, axis=1, kind="stable")[:, 1:4]
        tree = set(links)
        extra = sorted({(min(a, int(b)), max(a, int(b))) for a in range(len(rooms)) for b in near[a]} - tree)
        n_extra = int(round(loops * len(extra)))
        if n_extra:
            links += [extra[int(k)] for k in sorted(rng.choice(len(extra), size=n_extra, replace=False))]
    corridors: list[tuple[int, int, int, int]] = []  # (x0, y0, x1, y1) in units
    half = wc // 2
    for a, b in links:
        (ax, ay), (bx, by) = centres[a].astype(int), centres[b].astype(int)
        if rng.integers(2):  # which leg comes first: the elbow at (bx, ay) or at (ax, by)
            (ax, ay), (bx, by) = (bx, by), (ax, ay)
        corridors.append((min(ax, bx) - half, ay - half, max(ax, bx) - half + wc, ay - half + wc))
        corridors.append((bx - half, min(ay, by) - half, bx - half + wc, max(ay, by) - half + wc))
    k = int(rng.integers(len(rooms)))
    x, y, w, h = rooms[k]
    sx, sy = (x + 0.5 * w) * u, (y + 0.5 * h) * u  # the start room's centre becomes the origin

    def world(rect) -> Rect:
        return (float(rect[0] * u - sx), float(rect[1] * u - sy), float(rect[2] * u - sx), float(rect[3] * u - sy))

    room_rects = tuple(world((x, y, x + w, y + h)) for x, y, w, h in rooms)
    corridor_rects = tuple(world(c) for c in corridors)
    rects = room_rects + corridor_rects
    runs = [_free_run(rects, dx, dy) for dx, dy in ((1, 0), (0, 1), (-1, 0), (0, -1))]
    return RoomsLayout(
        rooms=room_rects,
        corridors=corridor_rects,
        bounds=(-sx, wu * u - sx, -sy, hu * u - sy),
        start_pose=(0.0, 0.0, _HEADINGS[int(np.argmax(runs))]),
    )


def _generate_rooms(
    seed, size_m, room_size, corridor_width, n_rooms, loop_density, wall_thickness, resolution
) -> tuple[RoomsLayout, GridMap]:
    rng = _rng(seed)
    w_m, h_m = _size("size_m", size_m)
    rmin, rmax = _size("room_size", room_size)
    cw = _positive("corridor_width", corridor_width)
    t = _positive("wall_thickness", wall_thickness)
    r = _positive("resolution", resolution)
    loops = _fraction("loop_density", loop_density)
    if n_rooms is not None and (isinstance(n_rooms, bool) or not isinstance(n_rooms, (int, np.integer)) or n_rooms < 1):
        raise ValueError(f"n_rooms must be a positive integer or None, got {n_rooms!r}")
    _check_raster(r, t, cw, 2 * ROBOT_CLEARANCE + r)
    if rmin > rmax:
        raise ValueError(f"room_size must be (min, max) with min <= max, got {tuple(room_size)}")
    if rmin < cw:
        raise ValueError(f"the smallest room ({rmin} m) must be at least as wide as a corridor ({cw} m)")
    if rmin < 2 * START_CLEARANCE + r:
        raise ValueError(
            f"rooms must be at least {2 * START_CLEARANCE + r:.3f} m wide (the start's clearance), got {rmin}"
        )
    if int(math.floor(rmax / LAYOUT_UNIT + 1e-9)) < int(math.ceil(rmin / LAYOUT_UNIT - 1e-9)):
        raise ValueError(f"room_size {tuple(room_size)} holds no multiple of the {LAYOUT_UNIT} m layout unit")
    if min(w_m, h_m) < rmin + 2 * t:
        raise ValueError(
            f"size_m {tuple(size_m)} cannot hold a room of {rmin} m plus a {t} m wall on each side "
            f"(needs {rmin + 2 * t:.3f} m per axis)"
        )
    source = _describe(
        "rooms",
        seed=seed,
        size_m=tuple(size_m),
        room_size=tuple(room_size),
        corridor_width=cw,
        n_rooms=n_rooms,
        loop_density=loops,
        wall_thickness=t,
    )
    for _ in range(_MAX_LAYOUTS):
        layout = _draw_rooms_layout(rng, w_m, h_m, (rmin, rmax), cw, t, n_rooms, loops)
        grid = layout.rasterize(r, name=f"rooms-{seed}", source=source)
        try:
            return layout, _finish(grid)
        except MapError:
            continue  # a corridor grazed a room and left a pocket: draw the next layout
    raise ValueError(
        f"no rooms layout passed the clearance checks in {_MAX_LAYOUTS} draws for {source}; "
        "widen the corridors or the rooms"
    )


def rooms_layout(
    seed: int,
    size_m: Sequence[float] = (12.0, 12.0),
    room_size: Sequence[float] = (2.5, 4.5),
    corridor_width: float = 1.2,
    n_rooms: int | None = None,
    loop_density: float = 0.2,
    wall_thickness: float = 0.15,
    resolution: float = 0.05,
) -> RoomsLayout:
    """The geometry behind :func:`generate_rooms` with the same arguments (same seed, same layout)."""
    args = (seed, size_m, room_size, corridor_width, n_rooms, loop_density, wall_thickness, resolution)
    return _generate_rooms(*args)[0]


def generate_rooms(
    seed: int,
    size_m: Sequence[float] = (12.0, 12.0),
    room_size: Sequence[float] = (2.5, 4.5),
    corridor_width: float = 1.2,
    n_rooms: int | None = None,
    loop_density: float = 0.2,
    wall_thickness: float = 0.15,
    resolution: float = 0.05,
) -> GridMap:
    """A random rooms-and-corridors map as an occupancy grid.

    Args:
      seed: non-negative integer; the same seed and arguments give the same map.
      size_m: (width, height) of the map in metres.
      room_size: (min, max) clear side of a room (m), each side drawn uniformly.
      corridor_width: clear corridor width (m), at least 2 * ROBOT_CLEARANCE plus a cell
        and at most the smallest room.
      n_rooms: how many rooms; None places rooms until not even the smallest fits.
      loop_density: fraction in [0, 1] of the non-tree links to nearby rooms that get a corridor.
      wall_thickness: the least solid between two rooms and round the map (m), >= a cell.
      resolution: cell size (m).
    Returns:
      GridMap (``name`` "rooms-<seed>") with the start at the centre of a random room,
      (0, 0, theta), every free cell reachable from it.
    Raises:
      ValueError on impossible parameters (also when ``n_rooms`` rooms do not fit).
    """
    args = (seed, size_m, room_size, corridor_width, n_rooms, loop_density, wall_thickness, resolution)
    return _generate_rooms(*args)[1]
