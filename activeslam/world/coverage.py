"""Ground-truth coverage: which free cells the noise-free lidar has swept.

A cell counts as swept by a scan when its centre lies inside the scan's visibility fan:
within the field of view, and closer to the sensor than both beams that bracket its
bearing (the polygon through consecutive beam endpoints, the usual "seen area" of
exploration work). Coverage is the fraction of the free cells reachable from the start
(``MapData.reachable``) swept at least once this episode, measured on the true map and
never on the SLAM map; an episode succeeds above 95 % (the paper's SR).

Swept cells are kept packed, eight to a byte (``EnvState.swept``: uint8[H, packed_width(W)],
bit b of byte j the cell of column 8 j + b; :func:`pack_cells`, :func:`unpack_cells`), and
only reachable cells are ever set. Two implementations of the same per-cell test:

* :func:`scan_fan_dense`, the reference: the test evaluated for every cell of the H x W
  map (bearing by :func:`_fast_atan2`, sector reach by a gather).
* :func:`scan_fan_bits` and :func:`sweep_scan` (the environment's update), tiled: the map
  is cut into 8 x 8-cell tiles, one byte per tile row. Each tile is classified from its
  box alone (distance to the sensor, angular span, the shortest and longest sector reach
  over the sectors it spans, from sparse tables): wholly inside the fan (its bytes set
  whole), wholly outside, or cut by the fan's boundary; :func:`sweep_scan` also skips
  every tile whose reachable cells are all swept already. Under ``vmap`` the cut tiles of
  the whole batch are listed in one sequence (ranks by triangular products) and get the
  reference's per-cell test 4 tiles a scan per pass of a ``lax.while_loop``, so the work
  is the batch's total of cut tiles (about 50 a scan on env1), not its largest.

  The classification's margins (1e-4 rad on angles, 1e-5 relative on distances) are wide
  of :func:`_fast_atan2`'s 1e-5 rad error and of float rounding, so a tile called inside
  or outside is so for every cell centre; a cut tile's cells are tested by the very
  expression of the reference. The two agree on every cell except where the reference's
  own decision rests on float rounding (a centre on a sector's boundary ray or on its arc
  to within an ulp), which XLA rounds differently in the two programs: 3 cells in 11.8
  million over 4,096 scans on env1 (tests/world/test_coverage.py checks the agreement on
  env1-3 and a maze, other fields of view and padded maps, and that each disagreeing
  cell is such a tie).

What XLA:CPU made of the alternatives (4,096 scans on env1, per scan): the dense test,
~270 us on one core; ``jnp.cumsum`` over the batch's 3 million tile flags, 6 us (the
triangular products: under 1); a classification with two outputs is computed twice (so
it returns one uint8 class); a population count over bytes, 21 us, over 32-bit words, 3
(so a packed row is rounded up to whole words); the sector tables read as one gather of
(min, max) pairs, as complex64 or as packed 16-bit integers were all slower than four
f32 gathers, because XLA fuses the table's construction into the gather.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.custom_batching import custom_vmap

from activeslam.world.maps import MapData, packed_width

_TILE = 8  # cells per tile side: one tile row is one byte
_ANGLE_MARGIN = 1e-4  # rad: >> _fast_atan2's 1e-5 rad error and float rounding
_SECTOR_MARGIN = 0.01  # in units of the beam spacing (3e-4 rad at 100 beams over 180 deg)
_DIST_TOL = 1 + 1e-5  # relative, on squared distances
_NEAR = 1e-3  # m: a tile box this close to the sensor is cut


def _fast_atan2(y: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
    """atan2 by a minimax polynomial on [0, 1] plus octant folding; error < 1e-5 rad.

    Three times faster than ``jnp.arctan2`` on XLA:CPU for the dense fan test, and far
    finer than the 1.8 degree beam spacing it is used to resolve.
    """
    ax, ay = jnp.abs(x), jnp.abs(y)
    a = jnp.minimum(ax, ay) / jnp.maximum(jnp.maximum(ax, ay), 1e-30)
    s = a * a
    r = (((-0.0464964749 * s + 0.15931422) * s - 0.327622764) * s) * a + a
    r = jnp.where(ay > ax, 1.57079637 - r, r)
    r = jnp.where(x < 0, 3.14159274 - r, r)
    return jnp.where(y < 0, -r, r)


@custom_vmap
def _lookup(table: jnp.ndarray, index: jnp.ndarray) -> jnp.ndarray:
    """``table[index]`` (rows of ``table`` [L, ...]) for in-range ``index``.

    Under ``vmap`` with a batched table, XLA:CPU's gather appends the batch index to every
    index (an s32[..., 2] array as large as the lookup) and runs several times slower; this
    rule looks up the flattened tables at ``b * L + index`` instead.
    """
    return jnp.take(table, index, axis=0, mode="clip")


@_lookup.def_vmap
def _lookup_vmap(axis_size: int, in_batched: tuple[bool, bool], table: jnp.ndarray, index: jnp.ndarray):
    table_batched, index_batched = in_batched
    if not table_batched:
        return _lookup(table, index), index_batched
    if not index_batched:
        index = jnp.broadcast_to(index, (axis_size,) + index.shape)
    offset = jnp.arange(axis_size, dtype=index.dtype) * table.shape[1]
    flat = table.reshape((-1,) + table.shape[2:])
    return _lookup(flat, index + offset.reshape((axis_size,) + (1,) * (index.ndim - 1))), True


def _fan_test(xs, ys, c, s, reach_of, n: int, fov: float, res) -> jnp.ndarray:
    """The per-cell fan test on broadcastable cell-centre offsets ``xs``, ``ys`` (world
    frame, metres from the sensor), the sensor heading's ``c = cos``, ``s = sin``, and
    ``reach_of(k)``: the reach of sector ``k`` (between beams ``k`` and ``k + 1``)."""
    # Cell centres in the sensor frame: the bearing needs no wrapping there.
    fx = c * xs + s * ys
    fy = c * ys - s * xs
    r2 = fx * fx + fy * fy
    u = (_fast_atan2(fy, fx) + fov / 2) * ((n - 1) / fov)
    in_fov = (u >= 0) & (u <= n - 1)
    k = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, n - 2)
    sector_reach = reach_of(k)
    return (in_fov & (r2 < sector_reach * sector_reach)) | (r2 < res * res)


def _sector_reach(true_ranges: jnp.ndarray) -> jnp.ndarray:
    """f32[..., n - 1]: the fan between beams k and k + 1 reaches as far as the shorter."""
    return jnp.minimum(true_ranges[..., :-1], true_ranges[..., 1:])


def scan_fan_dense(
    map_data: MapData, pose: jnp.ndarray, true_ranges: jnp.ndarray, fov: float
) -> jnp.ndarray:
    """bool[H, W]: cells whose centre lies inside the visibility fan of one scan, by the
    per-cell test on every cell (the reference for :func:`scan_fan_bits`).

    Args:
      map_data: one map.
      pose: f32[3] sensor pose.
      true_ranges: f32[n_beams] noise-free ranges, beams evenly over ``fov`` (rad).
      fov: static field of view (rad).
    """
    h, w = map_data.reachable.shape
    res = map_data.resolution
    xs = map_data.origin[0] + (jnp.arange(w, dtype=jnp.float32) + 0.5) * res - pose[0]
    ys = map_data.origin[1] + (jnp.arange(h, dtype=jnp.float32) + 0.5) * res - pose[1]
    reach = _sector_reach(true_ranges)
    return _fan_test(xs[None, :], ys[:, None], jnp.cos(pose[2]), jnp.sin(pose[2]),
                     lambda k: _lookup(reach, k), true_ranges.shape[0], fov, res)


def _wrap(a: jnp.ndarray) -> jnp.ndarray:
    return a - 2 * math.pi * jnp.round(a * (0.5 / math.pi))


_OUTSIDE, _INSIDE, _CUT = 0, 1, 2  # tile classes
_EXACT = lax.Precision.HIGHEST  # f32 products on every backend: the counts below are integers


def _classify_tiles(
    map_data: MapData, pose: jnp.ndarray, true_ranges: jnp.ndarray, fov: float
) -> jnp.ndarray:
    """uint8[Th, Tw]: each tile's class, ``_INSIDE`` when every cell centre is in the fan,
    ``_CUT`` when it may hold cells of both kinds, ``_OUTSIDE`` when it holds none. (One
    output: XLA:CPU computes a fusion with two outputs twice.)

    A tile's box runs over the cell centres of its own cells and the next tile's first row
    and column (so that neighbouring tiles share corners), a superset of its centres.
    """
    h, w = map_data.reachable.shape
    n = true_ranges.shape[0]
    m = n - 1  # sectors
    th, tw = -(-h // _TILE), packed_width(w)
    res = map_data.resolution
    pi = math.pi
    # Sparse tables of the sector reach: level L holds the min (max) over sectors k ... k + 2^L - 1.
    reach = _sector_reach(true_ranges)
    mins, maxs = [reach], [reach]
    for level in range(1, max(1, (m - 1).bit_length()) + 1):
        step = 1 << (level - 1)
        mins.append(jnp.minimum(mins[-1], jnp.concatenate([mins[-1][step:], jnp.full((step,), jnp.inf)])))
        maxs.append(jnp.maximum(maxs[-1], jnp.concatenate([maxs[-1][step:], jnp.zeros((step,))])))
    table_min, table_max = jnp.concatenate(mins), jnp.concatenate(maxs)
    # Box corners relative to the sensor, their bearings in the sensor frame.
    cx = map_data.origin[0] + (jnp.arange(tw + 1) * _TILE + 0.5) * res - pose[0]
    cy = map_data.origin[1] + (jnp.arange(th + 1) * _TILE + 0.5) * res - pose[1]
    beta = _fast_atan2(cy[:, None], cx[None, :]) - pose[2]
    b00, b01, b10, b11 = beta[:-1, :-1], beta[:-1, 1:], beta[1:, :-1], beta[1:, 1:]
    # The sensor outside the box: the box spans less than pi, so its bearings relative to
    # one corner wrap to (-pi, pi) and their extremes bound it.
    d1, d2, d3 = _wrap(b01 - b00), _wrap(b10 - b00), _wrap(b11 - b00)
    base = _wrap(b00)
    lo = base + jnp.minimum(jnp.minimum(d1, d2), jnp.minimum(d3, 0.0))
    hi = base + jnp.maximum(jnp.maximum(d1, d2), jnp.maximum(d3, 0.0))
    shift = jnp.where(lo <= -pi, 2 * pi, 0.0)
    lo, hi = lo + shift, hi + shift  # lo in (-pi, pi], hi < lo + pi
    straddle = hi > pi  # the span crosses the bearing +-pi (straight behind)
    xlo, xhi, ylo, yhi = cx[:-1], cx[1:], cy[:-1], cy[1:]
    near = ((xlo < _NEAR) & (xhi > -_NEAR))[None, :] & ((ylo < _NEAR) & (yhi > -_NEAR))[:, None]
    nx = jnp.maximum(jnp.maximum(xlo, -xhi), 0.0)
    ny = jnp.maximum(jnp.maximum(ylo, -yhi), 0.0)
    fx = jnp.maximum(jnp.abs(xlo), jnp.abs(xhi))
    fy = jnp.maximum(jnp.abs(ylo), jnp.abs(yhi))
    dmin2 = nx[None, :] ** 2 + ny[:, None] ** 2
    dmax2 = fx[None, :] ** 2 + fy[:, None] ** 2
    half, mb = fov / 2, _ANGLE_MARGIN
    in_fov = ~straddle & (lo >= -half + mb) & (hi <= half - mb)
    if fov >= 2 * pi - 1e-3:
        out_fov = jnp.zeros_like(straddle)
    else:
        out_fov = jnp.where(
            straddle, (lo > half + mb) & (hi - 2 * pi < -half - mb), (hi < -half - mb) | (lo > half + mb)
        )
    scale = m / fov
    klo = jnp.clip(jnp.floor((lo + half) * scale - _SECTOR_MARGIN), 0, m - 1).astype(jnp.int32)
    khi = jnp.clip(jnp.floor((hi + half) * scale + _SECTOR_MARGIN), 0, m - 1).astype(jnp.int32)
    klo = jnp.where(straddle, 0, klo)
    khi = jnp.where(straddle, m - 1, jnp.maximum(khi, klo))
    # Shortest and longest reach over sectors klo ... khi: two overlapping power-of-two runs.
    level = 31 - lax.clz(khi - klo + 1)
    first, last = level * m + klo, level * m + khi - (1 << level) + 1
    first, last = lax.optimization_barrier((first, last))
    rmin = jnp.minimum(_lookup(table_min, first), _lookup(table_min, last))
    rmax = jnp.maximum(_lookup(table_max, first), _lookup(table_max, last))
    inside = in_fov & ~near & (dmax2 * _DIST_TOL < rmin * rmin)
    outside = ~near & (dmin2 > res * res * _DIST_TOL) & (out_fov | (dmin2 > rmax * rmax * _DIST_TOL))
    return jnp.where(inside, jnp.uint8(_INSIDE), jnp.where(outside, jnp.uint8(_OUTSIDE), jnp.uint8(_CUT)))


def pack_cells(cells: jnp.ndarray) -> jnp.ndarray:
    """uint8[..., H, packed_width(W)]: bool[..., H, W] eight cells to a byte (bit b of byte j
    is column 8 j + b; :func:`~activeslam.world.maps.pack_rows` on the host), the layout of
    ``EnvState.swept``."""
    bits = jnp.packbits(cells, axis=-1, bitorder="little")
    pad = packed_width(cells.shape[-1]) - bits.shape[-1]
    return jnp.pad(bits, [(0, 0)] * (bits.ndim - 1) + [(0, pad)])


def unpack_cells(bits, width: int):
    """bool[..., H, width] from :func:`pack_cells`'s layout (NumPy in, NumPy out; else JAX)."""
    if isinstance(bits, np.ndarray):
        return np.unpackbits(bits, axis=-1, count=width, bitorder="little").astype(bool)
    return jnp.unpackbits(bits, axis=-1, count=width, bitorder="little").astype(bool)


def _cut_ranks(code: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(inside bool[B, R, C], rank int32[B, R, C]) from tile classes ``code`` [B, R, C]:
    whether each tile is inside, and the number of cut tiles up to and including each, in
    row-major order over the whole array.

    One product reads the classes once: with ``x = cut + m inside`` (``m`` the least power
    of two above the row's C tiles, at least 32) and the matrix ``[upper-triangular ones |
    identity]``, its first half is the prefix of ``x`` along each row (whose remainder mod
    ``m`` counts the cut tiles, at most C to a row) and its second half ``x`` itself. Read
    by two consumers, the classification would be computed for each (XLA:CPU fuses it into both), and ``jnp.cumsum`` over the flattened array is
    several times slower (an associative scan over millions of elements). Rows then add up
    by a second triangular product and scans by a cumulative sum over B; every count stays
    an exact integer in f32 (below 2^24).
    """
    b, r, c = code.shape
    m = max(32, 1 << c.bit_length())  # > c: the cut count of a row never reaches it
    if c * (m + 1) >= 1 << 24:
        raise ValueError(f"a tile row of {c} tiles is too wide for exact f32 counts (at most 4,095 tiles)")
    x = (code == _CUT).astype(jnp.float32) + m * (code == _INSIDE).astype(jnp.float32)
    both = jnp.concatenate([jnp.triu(jnp.ones((c, c), jnp.float32)), jnp.eye(c, dtype=jnp.float32)], axis=1)
    out = jnp.matmul(x, both, precision=_EXACT).astype(jnp.int32)  # [B, R, 2C]
    within_row, x = out[..., :c] % m, out[..., c:]
    row_total = within_row[..., -1].astype(jnp.float32)  # [B, R]
    rows_before = jnp.matmul(row_total, jnp.triu(jnp.ones((r, r), jnp.float32), 1), precision=_EXACT)
    rows_before = rows_before.astype(jnp.int32)  # [B, R], exclusive
    per_scan = rows_before[:, -1] + within_row[:, -1, -1]  # [B]
    scans_before = jnp.cumsum(per_scan) - per_scan
    return x >= m, within_row + rows_before[..., None] + scans_before[:, None, None]


def _fan_bits_batched(map_data: MapData, map_batched, pose: jnp.ndarray, true_ranges: jnp.ndarray,
                      fov: float, swept: jnp.ndarray | None = None) -> jnp.ndarray:
    """uint8[B, H, packed_width(W)]: the fans of B scans (``pose`` [B, 3], ``true_ranges``
    [B, n]) on one map or on B maps (``map_batched``: which leaves of ``map_data`` carry
    the batch axis), packed; with ``swept`` [B, H, packed_width(W)], ``swept`` with each fan's
    reachable cells added.

    Every scan's tiles are classified; the cut tiles of the whole batch are then listed
    in one sequence and tested ``chunk`` at a time, so the work is the batch's total of cut
    tiles rather than B times the largest count. With ``swept``, a tile whose reachable
    cells are all swept already (or that holds none) is skipped.
    """
    b_size, n = true_ranges.shape
    t = _TILE
    h, w = map_data.reachable.shape[-2:]
    th, tw = -(-h // t), packed_width(w)  # tile columns: the packed row's bytes
    n_tiles = th * tw
    axes = jax.tree.map(lambda batched: 0 if batched else None, map_batched)
    code = jax.vmap(lambda m, p, r: _classify_tiles(m, p, r, fov), in_axes=(axes, 0, 0))(map_data, pose, true_ranges)
    if swept is not None:
        reach = map_data.reachable_bits
        todo = (swept | ~reach) != 255  # [B, H, Tw]: a byte with a reachable cell not yet swept
        todo = jnp.pad(todo, ((0, 0), (0, th * t - h), (0, 0)))
        done = ~jnp.any(todo.reshape(b_size, th, t, tw), axis=2)
        code = jnp.where(done, jnp.uint8(_OUTSIDE), code)
    inside, rank = _cut_ranks(code)
    inside, rank = inside.reshape(-1), rank.reshape(-1)  # [B * Th * Tw], scan-major
    n_cut = rank[-1]
    chunk = max(32, 4 * b_size)  # 4 tiles a scan per pass: a few passes, little waste in the last
    reach = _sector_reach(true_ranges).reshape(-1)  # [B * (n - 1)]
    per_scan = lambda x: x if x.ndim == 2 else jnp.broadcast_to(x, (b_size,) + x.shape)  # noqa: E731
    origin = per_scan(map_data.origin)
    res = map_data.resolution if map_data.resolution.ndim else jnp.broadcast_to(map_data.resolution, (b_size,))
    cos, sin = jnp.cos(pose[:, 2]), jnp.sin(pose[:, 2])
    bits = jnp.arange(t, dtype=jnp.uint8)
    span = jnp.arange(t)

    def body(carry):
        c, rows_bytes = carry
        # The cut tiles c * chunk ... (c + 1) * chunk - 1 of the batch, in order.
        nth = c * chunk + jnp.arange(1, chunk + 1, dtype=jnp.int32)
        flat = jnp.searchsorted(rank, nth, side="left").astype(jnp.int32)
        valid = nth <= n_cut
        flat = jnp.where(valid, flat, 0)
        scan, tile = flat // n_tiles, flat % n_tiles
        rows = (tile // tw)[:, None] * t + span
        cols = (tile % tw)[:, None] * t + span
        r = res[scan][:, None]
        xs = origin[scan, 0][:, None] + (cols.astype(jnp.float32) + 0.5) * r - pose[scan, 0][:, None]
        ys = origin[scan, 1][:, None] + (rows.astype(jnp.float32) + 0.5) * r - pose[scan, 1][:, None]
        base = (scan * (n - 1))[:, None, None]
        cells = _fan_test(xs[:, None, :], ys[:, :, None], cos[scan][:, None, None], sin[scan][:, None, None],
                          lambda k: jnp.take(reach, base + k, mode="clip"), n, fov, r[:, :, None])
        row_bytes = jnp.sum((cells & (cols < w)[:, None, :]).astype(jnp.uint8) << bits, axis=-1, dtype=jnp.uint8)
        rows_bytes = rows_bytes.at[jnp.where(valid, flat, b_size * n_tiles)].set(row_bytes, mode="drop")
        return c + 1, rows_bytes

    init = (jnp.int32(0), jnp.zeros((b_size * n_tiles, t), jnp.uint8))
    _, rows_bytes = lax.while_loop(lambda carry: carry[0] * chunk < n_cut, body, init)
    # A tile wholly inside is every cell of the map it holds.
    col_mask = jnp.asarray(np.minimum(w - t * np.arange(tw), t).clip(0), jnp.uint8)
    full = jnp.left_shift(jnp.uint16(1), col_mask.astype(jnp.uint16)) - 1
    full = jnp.tile(full.astype(jnp.uint8), th)  # [Th * Tw]: the bits of the map's columns
    rows_bytes = rows_bytes.reshape(b_size, n_tiles, t)
    rows_bytes = jnp.where(inside.reshape(b_size, n_tiles, 1), full[None, :, None], rows_bytes)
    packed = rows_bytes.reshape(b_size, th, tw, t).transpose(0, 1, 3, 2).reshape(b_size, th * t, tw)[:, :h]
    return packed if swept is None else swept | (packed & map_data.reachable_bits)


def _make_fan_bits(fov: float):
    """(fan_bits(map, pose, ranges), sweep(map, swept, pose, ranges)) for one field of view,
    whose ``vmap`` rules run :func:`_fan_bits_batched` on the whole batch."""
    per_scan = lambda x, batched, size: x if batched else jnp.broadcast_to(x, (size,) + x.shape)  # noqa: E731

    @custom_vmap
    def fan_bits(map_data, pose, true_ranges):
        unbatched = jax.tree.map(lambda _: False, map_data)
        return _fan_bits_batched(map_data, unbatched, pose[None], true_ranges[None], fov)[0]

    @fan_bits.def_vmap
    def _fan_rule(axis_size, in_batched, map_data, pose, true_ranges):
        map_batched, pose_batched, ranges_batched = in_batched
        pose, true_ranges = per_scan(pose, pose_batched, axis_size), per_scan(true_ranges, ranges_batched, axis_size)
        return _fan_bits_batched(map_data, map_batched, pose, true_ranges, fov), True

    @custom_vmap
    def sweep(map_data, swept, pose, true_ranges):
        unbatched = jax.tree.map(lambda _: False, map_data)
        return _fan_bits_batched(map_data, unbatched, pose[None], true_ranges[None], fov, swept[None])[0]

    @sweep.def_vmap
    def _sweep_rule(axis_size, in_batched, map_data, swept, pose, true_ranges):
        map_batched, swept_batched, pose_batched, ranges_batched = in_batched
        swept = per_scan(swept, swept_batched, axis_size)
        pose, true_ranges = per_scan(pose, pose_batched, axis_size), per_scan(true_ranges, ranges_batched, axis_size)
        return _fan_bits_batched(map_data, map_batched, pose, true_ranges, fov, swept), True

    return fan_bits, sweep


_FAN_BITS: dict[float, tuple] = {}


def _fan_functions(fov: float):
    fov = float(fov)
    if fov not in _FAN_BITS:
        _FAN_BITS[fov] = _make_fan_bits(fov)
    return _FAN_BITS[fov]


def scan_fan_bits(
    map_data: MapData, pose: jnp.ndarray, true_ranges: jnp.ndarray, fov: float
) -> jnp.ndarray:
    """uint8[H, packed_width(W)]: :func:`scan_fan_dense`'s cells packed eight to a byte, by the
    tiled test (agrees with the reference up to float ties, see the module). Under
    ``vmap`` the scans of the batch share one list of cut tiles.

    Args:
      map_data: one map.
      pose: f32[3] sensor pose.
      true_ranges: f32[n_beams] noise-free ranges, beams evenly over ``fov`` (rad).
      fov: static field of view (rad).
    """
    return _fan_functions(fov)[0](map_data, pose, true_ranges)


def sweep_scan(
    map_data: MapData, swept: jnp.ndarray, pose: jnp.ndarray, true_ranges: jnp.ndarray, fov: float
) -> jnp.ndarray:
    """uint8[H, packed_width(W)]: the packed cells ``swept`` plus the reachable cells of one
    scan's fan (the environment's coverage update). Equal to
    ``swept | (scan_fan_bits(...) & map_data.reachable_bits)``, cheaper: the tiles whose
    reachable cells are all swept already are not tested.
    """
    return _fan_functions(fov)[1](map_data, swept, pose, true_ranges)


def scan_fan(
    map_data: MapData, pose: jnp.ndarray, true_ranges: jnp.ndarray, fov: float
) -> jnp.ndarray:
    """bool[H, W]: :func:`scan_fan_bits` unpacked."""
    return unpack_cells(scan_fan_bits(map_data, pose, true_ranges, fov), map_data.reachable.shape[-1])


def coverage_fraction(map_data: MapData, swept: jnp.ndarray) -> jnp.ndarray:
    """f32[]: swept reachable cells over reachable cells (``swept`` packed, as
    :func:`pack_cells`)."""
    bytes_ = swept & map_data.reachable_bits
    words = lax.bitcast_convert_type(bytes_.reshape(bytes_.shape[:-1] + (-1, 4)), jnp.uint32)
    return jnp.sum(lax.population_count(words), dtype=jnp.int32) / jnp.maximum(map_data.n_reachable, 1.0)
