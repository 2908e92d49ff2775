"""Occupancy-grid maps: the host-side `GridMap` and the device-side `MapData` pytree.

Conventions (used everywhere in the project):

* ``occupancy[i, j]`` is the cell in row ``i`` (y axis, growing upwards) and column ``j``
  (x axis). Row 0 is the *bottom* of the map, unlike an image, whose row 0 is the top;
  the readers and writers in :mod:`activeslam.world.io` flip images accordingly.
* ``origin = (x0, y0)`` is the world position, in metres, of the lower-left corner of
  cell ``[0, 0]`` (the ROS map_server convention). Cell ``[i, j]`` spans
  ``[x0 + j r, x0 + (j + 1) r) x [y0 + i r, y0 + (i + 1) r)`` with ``r`` the resolution.
* Outside the grid is free space with no return: a ray leaving the grid reads max range.

Distance fields are computed once per map with SciPy (exact Euclidean distance
transforms), then live on the device inside :class:`MapData`:

* ``vertex_dist: f32[H+1, W+1]``: the exact distance in metres from every cell *corner*
  to the union of occupied cells (squares). Bilinear interpolation of it is exact along
  flat wall faces and within about 2 mm near corners; collision checks use it.
* ``ray_table: f32[H+2, W+2]``: for a free cell, a lower bound, in *cells*, on the
  distance from any point of the cell to the occupied set (min over its corners minus
  half a diagonal); ``-1`` for occupied cells; a one-cell border of huge values stands
  for the open space outside. The ray caster steps by it (sphere tracing).
* ``run_table: f32[4, H+2, W+2]``: from each cell, the number of free cells in a row
  along +x, -x, +y and -y (0 for an occupied cell; huge on the border). The ray caster
  crosses such runs in one step.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Sequence

import jax.numpy as jnp
import numpy as np
from flax import struct
from scipy import ndimage

# Clearance (cells) of the space outside the grid: any ray reaching it leaves for good.
_OPEN_SPACE = 1e6


# Above this many cells a map is accepted with a LargeMapWarning: the per-step work that scans
# the grid (random starts, coverage, the particle maps) grows with it.
LARGE_MAP_CELLS = 1_000_000


class LargeMapWarning(UserWarning):
    """A map so large that training and evaluation slow down (see :func:`large_map_note`)."""


def large_map_note(grid: "GridMap") -> str | None:
    """One line on a map above :data:`LARGE_MAP_CELLS` cells and the speed to expect, else None.

    Measured with ``python -m experiments.train`` (D3QN, one env, 2-core CPU; docs/WORLD.md):
    env1 (209 x 211 cells) trains at about 2,500 env-steps/s, a 2000 x 2000-cell box at about 400.
    """
    h, w = grid.occupancy.shape
    if h * w <= LARGE_MAP_CELLS:
        return None
    return (f"{grid.source}: {h} x {w} = {h * w:,} cells, above {LARGE_MAP_CELLS:,}: training slows with the cell "
            "count (measured on two CPU cores, one env: env1's 44,100 cells about 2,500 env-steps/s, 4,000,000 cells "
            "about 400); a coarser resolution or a crop trains faster")


class MapError(ValueError):
    """A map file or map definition that cannot be used; the message names the source."""

    def __init__(self, source: str, problem: str):
        self.source = source
        self.problem = problem
        super().__init__(f"{source}: {problem}")


@dataclasses.dataclass(frozen=True)
class GridMap:
    """A boolean occupancy grid with its geometry and start pose (host side, NumPy).

    Attributes:
      occupancy: bool[H, W], True where a cell is an obstacle; row 0 at the bottom.
      resolution: cell size in metres.
      origin: (x, y) in metres of the lower-left corner of cell [0, 0].
      start_pose: (x, y, theta) in metres and radians.
      name: a short name ("env1", a file stem, ...).
      source: where the map came from (a path or "builtin:env1"), used in error messages.
    """

    occupancy: np.ndarray
    resolution: float
    origin: tuple[float, float]
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "map"
    source: str = "<memory>"

    def __post_init__(self):
        occ = np.asarray(self.occupancy)
        if occ.ndim != 2 or occ.size == 0:
            raise MapError(self.source, f"occupancy must be a non-empty 2-D array, got shape {occ.shape}")
        object.__setattr__(self, "occupancy", occ.astype(bool))
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise MapError(self.source, f"resolution must be a positive number of metres, got {self.resolution!r}")
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "start_pose", tuple(float(v) for v in self.start_pose))
        if occ.all():
            raise MapError(self.source, "the map has no free space")

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupancy.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) in metres."""
        h, w = self.shape
        x0, y0 = self.origin
        return (x0, x0 + w * self.resolution, y0, y0 + h * self.resolution)

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding the world point (x, y); may lie outside the grid."""
        return (
            int(math.floor((y - self.origin[1]) / self.resolution)),
            int(math.floor((x - self.origin[0]) / self.resolution)),
        )

    def vertex_distance(self) -> np.ndarray:
        """f32[H+1, W+1]: exact distance (m) from each cell corner to the occupied set."""
        return vertex_distance_field(self.occupancy, self.resolution)

    def distance_at(self, x: float, y: float) -> float:
        """Distance (m) from a world point to the nearest obstacle (bilinear on corners)."""
        return float(bilinear(self.vertex_distance(), self.origin, self.resolution, x, y))

    def reachable(self) -> np.ndarray:
        """bool[H, W]: free cells 4-connected to the start cell."""
        return reachable_free(self.occupancy, self.world_to_cell(*self.start_pose[:2]), self.source)

    def with_start(self, start_pose: Sequence[float]) -> "GridMap":
        return dataclasses.replace(self, start_pose=tuple(float(v) for v in start_pose))

    def validate_start(self, min_clearance: float = 0.2) -> None:
        """Raise MapError when the start pose is outside, inside or too near a wall."""
        x, y, theta = self.start_pose
        if not all(np.isfinite([x, y, theta])):
            raise MapError(self.source, f"start pose {self.start_pose} is not finite")
        i, j = self.world_to_cell(x, y)
        h, w = self.shape
        if not (0 <= i < h and 0 <= j < w):
            raise MapError(self.source, f"start pose ({x:.3f}, {y:.3f}) lies outside the map extent {self.extent}")
        if self.occupancy[i, j]:
            raise MapError(self.source, f"start pose ({x:.3f}, {y:.3f}) lies inside an obstacle")
        d = self.distance_at(x, y)
        if d < min_clearance:
            raise MapError(
                self.source,
                f"start pose ({x:.3f}, {y:.3f}) is {d:.3f} m from the nearest wall, "
                f"closer than the robot's clearance of {min_clearance} m",
            )


def vertex_distance_field(occupancy: np.ndarray, resolution: float) -> np.ndarray:
    """Exact Euclidean distance from every cell corner to the union of occupied squares.

    A corner is at distance zero when any of its four cells is occupied. For an integer
    lattice point, the nearest point of a union of unit squares with integer corners is
    itself a lattice point (a corner of an occupied square), so the exact field is the
    Euclidean distance transform of the corner lattice.

    Args:
      occupancy: bool[H, W].
      resolution: metres per cell.
    Returns:
      f32[H+1, W+1] distances in metres (``inf`` is replaced by a large finite value when
      the map has no obstacle at all).
    """
    occ = np.asarray(occupancy, bool)
    h, w = occ.shape
    corner_occ = np.zeros((h + 1, w + 1), bool)
    corner_occ[:-1, :-1] |= occ
    corner_occ[1:, :-1] |= occ
    corner_occ[:-1, 1:] |= occ
    corner_occ[1:, 1:] |= occ
    if not corner_occ.any():
        return np.full((h + 1, w + 1), 1e6, np.float32)
    d = ndimage.distance_transform_edt(~corner_occ)
    return (d * resolution).astype(np.float32)


def cell_clearance_bound(vertex_dist: np.ndarray, occupancy: np.ndarray, resolution: float) -> np.ndarray:
    """f32[H, W]: a lower bound on the obstacle distance over each free cell; -1 if occupied.

    The distance function is 1-Lipschitz and every point of a cell lies within half a
    diagonal of one of the cell's corners, so ``min(corner distances) - r / sqrt(2)`` bounds
    it from below over the whole cell (clamped at zero).
    """
    vd = np.asarray(vertex_dist, np.float32)
    corner_min = np.minimum(np.minimum(vd[:-1, :-1], vd[1:, :-1]), np.minimum(vd[:-1, 1:], vd[1:, 1:]))
    bound = np.maximum(corner_min - resolution / math.sqrt(2.0), 0.0).astype(np.float32)
    return np.where(np.asarray(occupancy, bool), np.float32(-1.0), bound)


def free_runs(free: np.ndarray) -> np.ndarray:
    """f32[4, H, W]: consecutive free cells from each cell along +x, -x, +y, -y.

    The count includes the cell itself (0 when it is occupied). The outermost ring of
    ``free`` is treated as open space with an unbounded run (the ray table's border).
    """
    free = np.asarray(free, bool)

    def forward_runs(f: np.ndarray) -> np.ndarray:  # along +axis 1
        out = np.zeros(f.shape, np.float32)
        acc = np.zeros(f.shape[0], np.float32)
        for j in range(f.shape[1] - 1, -1, -1):
            acc = np.where(f[:, j], acc + 1, 0)
            out[:, j] = acc
        return out

    runs = np.stack(
        [
            forward_runs(free),
            forward_runs(free[:, ::-1])[:, ::-1],
            forward_runs(free.T).T,
            forward_runs(free.T[:, ::-1])[:, ::-1].T,
        ]
    )
    runs[:, 0, :] = runs[:, -1, :] = _OPEN_SPACE
    runs[:, :, 0] = runs[:, :, -1] = _OPEN_SPACE
    return runs


def reachable_free(occupancy: np.ndarray, start_cell: tuple[int, int], source: str = "<memory>") -> np.ndarray:
    """bool[H, W]: the free cells 4-connected to ``start_cell``."""
    occ = np.asarray(occupancy, bool)
    i, j = start_cell
    h, w = occ.shape
    if not (0 <= i < h and 0 <= j < w) or occ[i, j]:
        raise MapError(source, f"start cell {start_cell} is outside the grid or occupied")
    labels, _ = ndimage.label(~occ)  # default structure: 4-connectivity
    return labels == labels[i, j]


def bilinear(field: np.ndarray, origin, resolution: float, x: float, y: float) -> float:
    """Bilinear interpolation of a corner-sampled field at world point (x, y) (NumPy)."""
    u = (x - origin[0]) / resolution
    v = (y - origin[1]) / resolution
    hp, wp = field.shape
    u = min(max(u, 0.0), wp - 1.0)
    v = min(max(v, 0.0), hp - 1.0)
    j0, i0 = min(int(u), wp - 2), min(int(v), hp - 2)
    fu, fv = u - j0, v - i0
    f = field
    return float(
        (1 - fv) * ((1 - fu) * f[i0, j0] + fu * f[i0, j0 + 1]) + fv * ((1 - fu) * f[i0 + 1, j0] + fu * f[i0 + 1, j0 + 1])
    )


def packed_width(width: int) -> int:
    """Bytes per row of a grid of ``width`` cells packed eight to a byte, rounded up to
    whole 32-bit words (a population count over words is several times faster on XLA:CPU
    than over bytes); the bytes past the last cell are zero."""
    return 4 * -(-width // 32)


def pack_rows(cells: np.ndarray) -> np.ndarray:
    """uint8[..., H, packed_width(W)]: bool[..., H, W] eight cells to a byte, bit b of byte j
    the cell of column 8 j + b (NumPy; ``activeslam.world.coverage.pack_cells`` on the device)."""
    bits = np.packbits(cells, axis=-1, bitorder="little")
    pad = packed_width(cells.shape[-1]) - bits.shape[-1]
    return np.pad(bits, [(0, 0)] * (bits.ndim - 1) + [(0, pad)])


@struct.dataclass
class MapData:
    """A map on the device: what the jitted world needs, as a pytree of arrays.

    Several maps of the same padded shape stack along a leading axis (see
    :func:`stack_maps`) so that each of a batch of environments can hold its own map.

    Fields (shapes for one map of padded size H x W):
      occupancy: bool[H, W] obstacles.
      ray_table: f32[H+2, W+2] clearance lower bound per cell, in cells; -1 when occupied;
        a border of huge values around the grid (cell [i, j] is at [i + 1, j + 1]).
      run_table: f32[4, H+2, W+2] free-run lengths along +x, -x, +y, -y (same layout).
      vertex_dist: f32[H+1, W+1] exact obstacle distance at cell corners (m).
      reachable: bool[H, W] free cells connected to the start (coverage denominator).
      reachable_bits: uint8[H, packed_width(W)] the same, eight cells to a byte (bit b of
        byte j is column 8 j + b, :func:`pack_rows`), the layout of the swept cells.
      n_reachable: f32[] number of reachable cells.
      resolution: f32[] metres per cell.
      origin: f32[2] world (x, y) of the lower-left corner of cell [0, 0].
      start_pose: f32[3] (x, y, theta).
    """

    occupancy: jnp.ndarray
    ray_table: jnp.ndarray
    run_table: jnp.ndarray
    vertex_dist: jnp.ndarray
    reachable: jnp.ndarray
    reachable_bits: jnp.ndarray
    n_reachable: jnp.ndarray
    resolution: jnp.ndarray
    origin: jnp.ndarray
    start_pose: jnp.ndarray


def to_map_data(grid: GridMap, pad_to: tuple[int, int] | None = None) -> MapData:
    """Convert a GridMap to device arrays, padding with free cells up to ``pad_to`` (H, W).

    Padding is added at the top and right, so the origin and every cell index are kept.
    The padded region is free, unreachable and reads as open space. A map above
    :data:`LARGE_MAP_CELLS` cells warns (:class:`LargeMapWarning`).
    """
    note = large_map_note(grid)
    if note is not None:
        warnings.warn(note, LargeMapWarning, stacklevel=2)
    occ = grid.occupancy
    h, w = occ.shape
    if pad_to is not None:
        ph, pw = pad_to
        if ph < h or pw < w:
            raise MapError(grid.source, f"cannot pad a {h}x{w} map to the smaller shape {ph}x{pw}")
        occ = np.pad(occ, ((0, ph - h), (0, pw - w)), constant_values=False)
    vd = vertex_distance_field(occ, grid.resolution)
    clearance = cell_clearance_bound(vd, occ, grid.resolution)
    clearance = np.where(clearance < 0, clearance, clearance / grid.resolution)
    ray_table = np.pad(clearance, 1, constant_values=_OPEN_SPACE).astype(np.float32)
    reach = np.zeros(occ.shape, bool)
    reach[:h, :w] = grid.reachable()
    return MapData(
        occupancy=jnp.asarray(occ),
        ray_table=jnp.asarray(ray_table),
        run_table=jnp.asarray(free_runs(ray_table >= 0)),
        vertex_dist=jnp.asarray(vd),
        reachable=jnp.asarray(reach),
        reachable_bits=jnp.asarray(pack_rows(reach)),
        n_reachable=jnp.asarray(float(reach.sum()), jnp.float32),
        resolution=jnp.asarray(grid.resolution, jnp.float32),
        origin=jnp.asarray(grid.origin, jnp.float32),
        start_pose=jnp.asarray(grid.start_pose, jnp.float32),
    )


def stack_maps(grids: Sequence[GridMap]) -> MapData:
    """Pad every map to the largest shape and stack them: each leaf gets a leading axis."""
    if not grids:
        raise ValueError("stack_maps needs at least one map")
    h = max(g.shape[0] for g in grids)
    w = max(g.shape[1] for g in grids)
    datas = [to_map_data(g, (h, w)) for g in grids]
    return MapData(*[jnp.stack([getattr(d, f.name) for d in datas]) for f in dataclasses.fields(MapData)])
