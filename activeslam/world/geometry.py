"""Wall primitives, their exact geometry, and their rasterisation into a :class:`GridMap`.

Worlds that are given as geometry (the built-in gym-gazebo worlds, JSON wall lists, the
procedural maze) are made of two solid primitives:

* :class:`Box`: a straight wall. Its length runs between the two endpoints ``(x0, y0)`` and
  ``(x1, y1)`` (it does not extend past them) and its thickness straddles that segment,
  half on each side. A Gazebo box wall of length ``L`` centred at ``c`` with yaw ``psi`` is
  ``Box(c - L/2 u, c + L/2 u)`` with ``u = (cos psi, sin psi)``.
* :class:`Cylinder`: a solid disc (a pillar).

Everything is in metres and radians, NumPy on the host. Two operations matter:

* :func:`rasterize` turns a wall set into an occupancy grid. A cell is occupied iff its
  *centre* lies inside a primitive (not iff the cell overlaps one): a wall face then falls
  within half a cell of the raster's face on either side, so the raster is unbiased; an
  overlap test would fatten every wall by up to a cell on each side. Ties (a centre exactly
  on a face) are broken half-open, like the cells themselves (``[a, b)``): for an
  axis-aligned box the faces towards -x and -y are inside, those towards +x and +y are not,
  so a box exactly ``k`` cells thick on cell centres covers exactly ``k`` cells.
* :func:`ray_cast_walls` is the exact reference ray caster (ray/rectangle by slabs,
  ray/circle by the quadratic) against which the grid ray caster is tested.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence, Union

import numpy as np

from activeslam.world.maps import GridMap, MapError

DEFAULT_WALL_THICKNESS = 0.15  # metres, every wall of the gym-gazebo worlds
ROBOT_CLEARANCE = 0.2  # metres: the collision distance (paper Sec. 3.1); loaders refuse nearer starts
_TIE_EPS = 1e-9  # metres: a cell centre this close to a face counts as on it (float noise)


def _canonical(vx: float, vy: float) -> tuple[float, float]:
    """The unit vector +-(vx, vy) whose first nonzero component is positive.

    Used so that the half-open tie rule of :func:`inside_walls` does not depend on the
    order in which a box's endpoints were written.
    """
    n = math.hypot(vx, vy)
    vx, vy = vx / n, vy / n
    if vx < -1e-15 or (abs(vx) <= 1e-15 and vy < 0):
        vx, vy = -vx, -vy
    return vx, vy


@dataclasses.dataclass(frozen=True)
class Box:
    """A straight wall of thickness ``thickness`` between two endpoints (metres).

    The solid is the rectangle ``{c + s u + t n : |s| <= length/2, |t| <= thickness/2}``
    with ``c`` the midpoint, ``u`` the unit direction of the segment and ``n`` its normal.
    ``name`` is informational (the source's wall name) and is ignored by ``==``.
    """

    x0: float
    y0: float
    x1: float
    y1: float
    thickness: float = DEFAULT_WALL_THICKNESS
    name: str = dataclasses.field(default="", compare=False)

    def __post_init__(self):
        vals = (self.x0, self.y0, self.x1, self.y1, self.thickness)
        if not all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in vals):
            raise ValueError(f"box coordinates and thickness must be numbers, got {vals!r}")
        for f in ("x0", "y0", "x1", "y1", "thickness"):
            object.__setattr__(self, f, float(getattr(self, f)))
        if not all(math.isfinite(getattr(self, f)) for f in ("x0", "y0", "x1", "y1", "thickness")):
            raise ValueError(f"box coordinates must be finite, got {vals!r}")
        if not self.thickness > 0:
            raise ValueError(f"box thickness must be > 0 m, got {self.thickness!r}")
        if self.length <= 0:
            raise ValueError(f"box endpoints must differ, got ({self.x0}, {self.y0}) twice")

    @property
    def length(self) -> float:
        """Distance between the endpoints (m)."""
        return math.hypot(self.x1 - self.x0, self.y1 - self.y0)

    @property
    def center(self) -> tuple[float, float]:
        return (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))

    def frame(self) -> tuple[float, float, float, float]:
        """(ux, uy, nx, ny): canonical unit direction and normal of the box."""
        ux, uy = _canonical(self.x1 - self.x0, self.y1 - self.y0)
        nx, ny = _canonical(-uy, ux)
        return ux, uy, nx, ny

    def corners(self) -> np.ndarray:
        """f64[4, 2]: the rectangle's corners (m), counter-clockwise or clockwise."""
        ux, uy, nx, ny = self.frame()
        cx, cy = self.center
        h, t = 0.5 * self.length, 0.5 * self.thickness
        signs = ((-1, -1), (1, -1), (1, 1), (-1, 1))
        return np.array([[cx + a * h * ux + b * t * nx, cy + a * h * uy + b * t * ny] for a, b in signs])

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the solid (m)."""
        c = self.corners()
        return (float(c[:, 0].min()), float(c[:, 0].max()), float(c[:, 1].min()), float(c[:, 1].max()))


@dataclasses.dataclass(frozen=True)
class Cylinder:
    """A solid disc of radius ``r`` centred at ``(cx, cy)`` (metres)."""

    cx: float
    cy: float
    r: float
    name: str = dataclasses.field(default="", compare=False)

    def __post_init__(self):
        vals = (self.cx, self.cy, self.r)
        if not all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in vals):
            raise ValueError(f"cylinder needs numbers, got {vals!r}")
        for f in ("cx", "cy", "r"):
            object.__setattr__(self, f, float(getattr(self, f)))
        if not all(math.isfinite(v) for v in (self.cx, self.cy, self.r)):
            raise ValueError(f"cylinder values must be finite, got {vals!r}")
        if not self.r > 0:
            raise ValueError(f"cylinder radius must be > 0 m, got {self.r!r}")

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the solid (m)."""
        return (self.cx - self.r, self.cx + self.r, self.cy - self.r, self.cy + self.r)


Primitive = Union[Box, Cylinder]


@dataclasses.dataclass(frozen=True)
class WallSet:
    """A world given as geometry: solid primitives plus, optionally, its start pose.

    Attributes:
      walls: the primitives (boxes and cylinders); the solid is their union.
      start_pose: (x, y, theta) in metres and radians, or None when the world has none.
    """

    walls: tuple[Primitive, ...]
    start_pose: tuple[float, float, float] | None = None

    def __post_init__(self):
        walls = tuple(self.walls)
        for w in walls:
            if not isinstance(w, (Box, Cylinder)):
                raise TypeError(f"a WallSet holds Box and Cylinder primitives, got {type(w).__name__}")
        object.__setattr__(self, "walls", walls)
        if self.start_pose is not None:
            sp = tuple(float(v) for v in self.start_pose)
            if len(sp) != 3:
                raise ValueError(f"start_pose must be (x, y, theta), got {self.start_pose!r}")
            object.__setattr__(self, "start_pose", sp)

    def __len__(self) -> int:
        return len(self.walls)

    def __iter__(self):
        return iter(self.walls)

    @property
    def boxes(self) -> tuple[Box, ...]:
        return tuple(w for w in self.walls if isinstance(w, Box))

    @property
    def cylinders(self) -> tuple[Cylinder, ...]:
        return tuple(w for w in self.walls if isinstance(w, Cylinder))


Walls = Union[WallSet, Sequence[Primitive]]


def _primitives(walls: Walls | Primitive) -> tuple[Primitive, ...]:
    if isinstance(walls, (Box, Cylinder)):
        return (walls,)
    prims = tuple(walls.walls if isinstance(walls, WallSet) else walls)
    for w in prims:
        if not isinstance(w, (Box, Cylinder)):
            raise TypeError(f"expected Box or Cylinder primitives, got {type(w).__name__}")
    return prims


def wall_extent(walls: Walls) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) in metres of the union of the solids (thickness included)."""
    prims = _primitives(walls)
    if not prims:
        raise ValueError("an empty wall set has no extent")
    b = np.array([p.bounds() for p in prims])
    return (float(b[:, 0].min()), float(b[:, 1].max()), float(b[:, 2].min()), float(b[:, 3].max()))


def _inside_one(p: Primitive, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """bool[...]: points inside one primitive, half-open on the canonical +u and +n faces."""
    if isinstance(p, Cylinder):
        return (x - p.cx) ** 2 + (y - p.cy) ** 2 < p.r * p.r
    ux, uy, nx, ny = p.frame()
    cx, cy = p.center
    dx, dy = x - cx, y - cy
    s = dx * ux + dy * uy
    t = dx * nx + dy * ny
    h, w = 0.5 * p.length, 0.5 * p.thickness
    # [-h, h) x [-w, w), with float noise on exact ties resolved towards "on the face".
    return (s >= -h - _TIE_EPS) & (s < h - _TIE_EPS) & (t >= -w - _TIE_EPS) & (t < w - _TIE_EPS)


def inside_walls(walls: Walls, x, y) -> np.ndarray:
    """bool[...]: whether each point lies inside the solid (the rasteriser's test).

    Args:
      walls: a WallSet or a sequence of primitives.
      x, y: world coordinates (m), any broadcastable shapes.
    Returns:
      bool array of the broadcast shape.
    """
    x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    out = np.zeros(x.shape, bool)
    for p in _primitives(walls):
        out |= _inside_one(p, x, y)
    return out


def distance_to_walls(walls: Walls, x, y) -> np.ndarray:
    """f64[...]: signed distance (m) from each point to the solid.

    Exact Euclidean distance to the union for points outside it; for points inside, the
    most negative of the per-primitive signed distances (``<= 0``).

    Args:
      walls: a WallSet or a sequence of primitives.
      x, y: world coordinates (m), any broadcastable shapes.
    """
    x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    best = np.full(x.shape, np.inf)
    for p in _primitives(walls):
        if isinstance(p, Cylinder):
            d = np.hypot(x - p.cx, y - p.cy) - p.r
        else:
            ux, uy, nx, ny = p.frame()
            cx, cy = p.center
            dx, dy = x - cx, y - cy
            qs = np.abs(dx * ux + dy * uy) - 0.5 * p.length
            qt = np.abs(dx * nx + dy * ny) - 0.5 * p.thickness
            d = np.hypot(np.maximum(qs, 0.0), np.maximum(qt, 0.0)) + np.minimum(np.maximum(qs, qt), 0.0)
        np.minimum(best, d, out=best)
    return best


def face_aligned_offset(walls: Walls, resolution: float, steps: int = 20) -> tuple[float, float]:
    """Per-axis sub-cell lattice offsets (m) that best align axis-aligned faces to cell edges.

    Collects the x positions of the faces of boxes within 1 degree of vertical (their two
    long faces) and of horizontal boxes (their two end faces), likewise for y, and picks,
    among ``steps`` offsets in [0, resolution), the one minimising the squared distance
    of those faces to the nearest cell boundary, weighted by the faces' lengths (a long
    wall is hit by more beams than a wall end); the smallest offset wins ties. Axes with
    no such face get offset 0.
    """
    xs: list[tuple[float, float]] = []  # (position, face length)
    ys: list[tuple[float, float]] = []
    tol = math.sin(math.radians(1.0))
    for p in _primitives(walls):
        if not isinstance(p, Box):
            continue
        ux, uy, _, _ = p.frame()
        cx, cy = p.center
        h, t = 0.5 * p.length, 0.5 * p.thickness
        if abs(uy) < tol:  # horizontal: long faces in y, end faces in x
            ys += [(cy - t, p.length), (cy + t, p.length)]
            xs += [(cx - h, p.thickness), (cx + h, p.thickness)]
        elif abs(ux) < tol:  # vertical
            xs += [(cx - t, p.length), (cx + t, p.length)]
            ys += [(cy - h, p.thickness), (cy + h, p.thickness)]

    def best(faces: list[tuple[float, float]]) -> float:
        if not faces:
            return 0.0
        f = np.asarray([pos for pos, _ in faces]) / resolution
        weight = np.asarray([length for _, length in faces])
        offsets = np.arange(steps) / steps
        frac = (f[None, :] - offsets[:, None]) % 1.0
        cost = (np.minimum(frac, 1.0 - frac) ** 2 * weight).sum(1)
        return float(offsets[int(np.argmin(cost + 1e-12 * np.arange(steps)))] * resolution)

    return best(xs), best(ys)


def rasterize(
    walls: Walls,
    resolution: float = 0.05,
    margin: float = 0.5,
    start_pose: Sequence[float] | None = None,
    name: str = "walls",
    source: str = "<walls>",
    bounds: tuple[float, float, float, float] | None = None,
    align: str = "faces",
) -> GridMap:
    """Rasterise a wall set into a boolean occupancy grid (cell occupied iff centre inside).

    The grid covers the walls' extent grown by ``margin`` on every side (or ``bounds``
    when given), rounded outwards to whole cells. With ``align="lattice"`` its origin is
    an integer multiple of ``resolution``. With ``align="faces"`` (the default) the cell
    lattice is shifted, per axis, by the sub-cell offset that puts the faces of the
    axis-aligned walls closest to cell boundaries (:func:`face_aligned_offset`): a face
    that falls on a row of cell centres is otherwise rasterised half a cell off, which a
    beam hitting it obliquely reads as several centimetres. The start pose is not
    validated here: loaders call :meth:`GridMap.validate_start`.

    Args:
      walls: a WallSet or a sequence of Box/Cylinder primitives.
      resolution: cell size (m).
      margin: free space added around the walls' extent (m).
      start_pose: (x, y, theta); defaults to the WallSet's own, else (0, 0, 0).
      name, source: copied into the GridMap (source names it in error messages).
      bounds: (xmin, xmax, ymin, ymax) in metres to cover instead of extent + margin.
      align: "faces" or "lattice" (see above).
    Returns:
      GridMap with ``occupancy: bool[H, W]``, row 0 at the bottom.
    """
    if not (isinstance(resolution, (int, float, np.number)) and math.isfinite(resolution) and resolution > 0):
        raise MapError(source, f"resolution must be a positive number of metres, got {resolution!r}")
    if not (math.isfinite(margin) and margin >= 0):
        raise MapError(source, f"margin must be >= 0 m, got {margin!r}")
    prims = _primitives(walls)
    if start_pose is None:
        own = walls.start_pose if isinstance(walls, WallSet) else None
        start_pose = own if own is not None else (0.0, 0.0, 0.0)
    if bounds is None:
        if not prims:
            raise MapError(source, "the wall set is empty: nothing to rasterise")
        xmin, xmax, ymin, ymax = wall_extent(prims)
        xmin, xmax, ymin, ymax = xmin - margin, xmax + margin, ymin - margin, ymax + margin
    else:
        xmin, xmax, ymin, ymax = (float(v) for v in bounds)
        if not (xmax > xmin and ymax > ymin):
            raise MapError(source, f"bounds {bounds} are empty")
    r = float(resolution)
    if align == "faces":
        ox, oy = face_aligned_offset(prims, r)
    elif align == "lattice":
        ox, oy = 0.0, 0.0
    else:
        raise ValueError(f"align must be 'faces' or 'lattice', got {align!r}")
    # Whole cells, origin on the (shifted) resolution lattice; the epsilon keeps an extent
    # that is already on the lattice (up to float noise) from gaining a spurious cell.
    j0, j1 = math.floor((xmin - ox) / r + 1e-9), math.ceil((xmax - ox) / r - 1e-9)
    i0, i1 = math.floor((ymin - oy) / r + 1e-9), math.ceil((ymax - oy) / r - 1e-9)
    w, h = max(j1 - j0, 1), max(i1 - i0, 1)
    origin = (round(j0 * r + ox, 12), round(i0 * r + oy, 12))
    occ = np.zeros((h, w), bool)
    for p in prims:
        # Only the cells under the primitive's bounding box need the test.
        bx0, bx1, by0, by1 = p.bounds()
        ja = max(math.floor((bx0 - origin[0]) / r - 0.5) - 1, 0)
        jb = min(math.ceil((bx1 - origin[0]) / r - 0.5) + 2, w)
        ia = max(math.floor((by0 - origin[1]) / r - 0.5) - 1, 0)
        ib = min(math.ceil((by1 - origin[1]) / r - 0.5) + 2, h)
        if ja >= jb or ia >= ib:
            continue
        xs = origin[0] + (np.arange(ja, jb) + 0.5) * r
        ys = origin[1] + (np.arange(ia, ib) + 0.5) * r
        occ[ia:ib, ja:jb] |= _inside_one(p, xs[None, :], ys[:, None])
    return GridMap(occupancy=occ, resolution=r, origin=origin, start_pose=tuple(start_pose), name=name, source=source)


def _slab(o: np.ndarray, d: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Parameter interval [lo, hi] where o + t d lies in [-h, h] (empty when lo > hi)."""
    parallel = d == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-h - o) / d
        t2 = (h - o) / d
    inside = np.abs(o) <= h
    lo = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    hi = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    return lo, hi


def ray_intervals(p: Primitive, x, y, angles) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit parameters (m) of rays through one primitive.

    The ray is ``(x, y) + t (cos a, sin a)`` for ``t`` in R (both directions). Returns
    ``(t_in, t_out)`` of the broadcast shape, with ``t_in > t_out`` (``inf, -inf``) where
    the line misses the solid.
    """
    x, y, a = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (x, y, angles)))
    dx, dy = np.cos(a), np.sin(a)
    if isinstance(p, Cylinder):
        ox, oy = x - p.cx, y - p.cy
        b = ox * dx + oy * dy
        disc = b * b - (ox * ox + oy * oy - p.r * p.r)
        hit = disc >= 0
        s = np.sqrt(np.where(hit, disc, 0.0))
        return np.where(hit, -b - s, np.inf), np.where(hit, -b + s, -np.inf)
    ux, uy, nx, ny = p.frame()
    cx, cy = p.center
    ox, oy = x - cx, y - cy
    lo_s, hi_s = _slab(ox * ux + oy * uy, dx * ux + dy * uy, 0.5 * p.length)
    lo_t, hi_t = _slab(ox * nx + oy * ny, dx * nx + dy * ny, 0.5 * p.thickness)
    t_in, t_out = np.maximum(lo_s, lo_t), np.minimum(hi_s, hi_t)
    miss = t_in > t_out
    return np.where(miss, np.inf, t_in), np.where(miss, -np.inf, t_out)


def ray_cast_walls(walls: Walls, x, y, angles, max_range: float) -> np.ndarray:
    """Exact range (m) along each ray to the first solid point, ``max_range`` if none.

    ``x``, ``y`` and ``angles`` broadcast together (NumPy rules), so one call casts a scan
    from one pose (``x, y`` scalars, ``angles: f[n_beams]``) or from many
    (``x[:, None], y[:, None], theta[:, None] + beams[None, :]``). Angles are world-frame
    radians. A ray whose origin lies inside a primitive reads 0. Closed solids: a ray that
    grazes a face or a corner hits it.

    Args:
      walls: a WallSet or a sequence of Box/Cylinder primitives.
      x, y: ray origins (m).
      angles: ray directions (rad, world frame).
      max_range: the reading when nothing is hit (m); ranges are clipped to it.
    Returns:
      f64[broadcast shape] ranges in [0, max_range].
    """
    x, y, a = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (x, y, angles)))
    best = np.full(x.shape, np.inf)
    for p in _primitives(walls):
        t_in, t_out = ray_intervals(p, x, y, a)
        hit = t_out >= 0.0  # the forward half-line meets the solid (t_in <= t_out holds on hits)
        np.minimum(best, np.where(hit, np.maximum(t_in, 0.0), np.inf), out=best)
    return np.minimum(best, float(max_range))
