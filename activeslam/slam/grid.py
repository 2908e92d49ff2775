"""Per-particle occupancy grids: gmapping's hit/visit counts, updated scan by scan.

Every cell counts (as gmapping's ``PointAccumulator``) how many beams ended in it
(``hits``), how many beams saw it at all (``visits``: the hits plus the free-space
samples), and the sum of the hit points' offsets from the cell centre (in cells), so
that its mean hit point is known to sub-cell precision. A cell is *occupied* when
``hits > occ_threshold * visits`` (gmapping's fullness threshold 0.1), *unknown* when
never visited, *free* otherwise. Grid conventions are those of
``activeslam.world.maps``: ``[i, j]`` is row ``i`` (y, row 0 at the bottom) and column
``j`` (x); ``origin`` is the lower-left corner of cell ``[0, 0]``.

The map update of one scan (``register_scan``):

* **hits**: every beam with a return (``r < max_range`` and ``r <= usable_range``) adds
  (1 hit, 1 visit, its offset) to the cell of its endpoint;
* **free space**: ``n_free_samples`` points per beam, stratified along the beam from
  the sensor to one cell short of the endpoint (no-return beams: up to ``free_range``)
  and re-jittered every scan, add one visit each (the endpoint's own cell excluded).
  This bounds the cost of a beam whatever its length, where gmapping traces every cell
  (with ``generateMap`` on; its particles' maps store endpoints only). A cell is missed
  by some scans and sampled twice by others, so visits count in expectation;
* **match table**: the scan matcher does not search the 3x3 kernel itself. Instead, for
  every cell the grid keeps the mean hit point of the occupied cell of the cell's 3x3
  neighbourhood nearest to the cell's centre (``FilterState.match``), refreshed for the
  3x3 cells around every new hit once the counts are updated. A lookup then costs one
  gather per beam instead of nine (the kernel search is done once per hit, not once per
  beam and candidate pose). Cells whose occupancy changes only through free-space
  visits are refreshed at the next nearby hit.

Hits within two cells of the grid's border are dropped, so the border ring never holds
a match and clamped lookups read "no match".
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.slam.types import NO_MATCH, SLAMConfig, SLAMParams


def empty_counts(config: SLAMConfig) -> jnp.ndarray:
    """f32[P, H, W, 4] zero counts: every cell unknown."""
    h, w = config.map_shape
    return jnp.zeros((config.n_particles, h, w, 4), jnp.float32)


def empty_match(config: SLAMConfig) -> jnp.ndarray:
    """f32[P, H, W, 2] a match table with no occupied cell."""
    h, w = config.map_shape
    return jnp.full((config.n_particles, h, w, 2), NO_MATCH, jnp.float32)


def beam_classes(ranges: jnp.ndarray, params: SLAMParams) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Which beams are hits, and how far free space is traced along each.

    Args:
      ranges: f32[n_beams] readings (m).
      params: ``max_range`` (no-return value), ``usable_range``, ``free_range``.
    Returns:
      (hit: bool[n_beams], free_length: f32[n_beams] metres).
    """
    ok = jnp.isfinite(ranges) & (ranges > 0)
    no_return = ranges >= params.max_range
    hit = ok & ~no_return & (ranges <= params.usable_range)
    free_length = jnp.where(no_return, jnp.minimum(ranges, params.free_range), jnp.minimum(ranges, params.usable_range))
    return hit, jnp.where(ok, free_length, 0.0)


def _flat_cell(u: jnp.ndarray, v: jnp.ndarray, shape: tuple[int, int], margin: int) -> tuple[jnp.ndarray, ...]:
    """Cell (row, col) of grid coordinates (u, v) (cells) and its flat index, H * W when
    the cell lies within ``margin`` cells of the border or outside (dropped by scatters)."""
    h, w = shape
    j = jnp.floor(u).astype(jnp.int32)
    i = jnp.floor(v).astype(jnp.int32)
    inside = (i >= margin) & (i < h - margin) & (j >= margin) & (j < w - margin)
    return i, j, jnp.where(inside, i * w + j, h * w), inside


def beam_directions(pose: jnp.ndarray, beam_angles: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(cos, sin) of each beam's world angle ``pose[..., 2] + beam_angles`` (broadcast over
    leading axes: poses f[..., 3], angles f[..., n_beams])."""
    angle = pose[..., 2:3] + beam_angles
    return jnp.cos(angle), jnp.sin(angle)


def scan_cells(
    key: jax.Array,
    origin: jnp.ndarray,
    pose: jnp.ndarray,
    ranges: jnp.ndarray,
    beam_angles: jnp.ndarray,
    params: SLAMParams,
    config: SLAMConfig,
    directions: tuple[jnp.ndarray, jnp.ndarray] | None = None,
) -> tuple[jnp.ndarray, ...]:
    """The cells one scan updates in one particle's grid (no grid read: index math only).

    Args: as :func:`register_scan`'s; ``directions`` optionally gives the beams'
    :func:`beam_directions` (f32[n_beams] each), computed by the caller.
    Returns:
      (free_index i32[n_beams * n_free_samples], hit_index i32[n_beams], hit_update
      f32[n_beams, 4], hit_rows i32[n_beams], hit_cols i32[n_beams], hit bool[n_beams]):
      flat cell indices ``i * W + j`` (``H * W`` where nothing is written) of the free-space
      visits and of the hits, each hit's (1, 1, offset u, offset v), and the hit cells.
    """
    h, w = config.map_shape
    res = config.resolution
    inv_res = 1.0 / res
    hit, free_length = beam_classes(ranges, params)
    dx, dy = beam_directions(pose, beam_angles) if directions is None else directions
    # Grid coordinates (cells) of the sensor and the endpoints.
    su = (pose[0] - origin[0]) * inv_res
    sv = (pose[1] - origin[1]) * inv_res
    eu = su + ranges * inv_res * dx
    ev = sv + ranges * inv_res * dy
    hi, hj, hit_index, inside = _flat_cell(eu, ev, (h, w), 2)
    hit = hit & inside
    hit_index = jnp.where(hit, hit_index, h * w)
    # Free space: stratified samples over [0, L - res], one visit each.
    k = config.n_free_samples
    if k:
        jitter = jax.random.uniform(key, (ranges.shape[0], k), jnp.float32)
        span = jnp.maximum(free_length * inv_res - 1.0, 0.0)  # cells
        t = (jnp.arange(k, dtype=jnp.float32) + jitter) / k * span[:, None]
        _, _, free_index, _ = _flat_cell(su + t * dx[:, None], sv + t * dy[:, None], (h, w), 0)
        skip = (free_index == hit_index[:, None]) | (span[:, None] <= 0.0)
        free_index = jnp.where(skip, h * w, free_index).reshape(-1)
    else:
        free_index = jnp.zeros((0,), jnp.int32)
    # Hits: (1, 1, offset u, offset v) with the offsets from the cell centre in cells.
    update = jnp.stack([jnp.ones_like(eu), jnp.ones_like(eu), eu - hj - 0.5, ev - hi - 0.5], -1)
    return free_index, hit_index, update, hi, hj, hit


def register_scan(
    key: jax.Array,
    counts: jnp.ndarray,
    match: jnp.ndarray,
    origin: jnp.ndarray,
    pose: jnp.ndarray,
    ranges: jnp.ndarray,
    beam_angles: jnp.ndarray,
    params: SLAMParams,
    config: SLAMConfig,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Add one scan to one particle's grid (hits, free space, match table).

    Args:
      key: PRNG key for the free-space jitter.
      counts: f32[H, W, 4] this particle's counts.
      match: f32[H, W, 2] this particle's match table.
      origin: f32[2] grid origin (m).
      pose: f32[3] sensor pose (x, y, theta).
      ranges: f32[n_beams] readings (m).
      beam_angles: f32[n_beams] beam angles relative to the heading (rad).
      params, config: see ``types.py``.
    Returns:
      (counts, match) updated.
    """
    h, w = config.map_shape
    free_index, hit_index, update, hi, hj, hit = scan_cells(key, origin, pose, ranges, beam_angles, params, config)
    flat = counts.reshape(h * w * 4)
    if config.n_free_samples:
        flat = flat.at[free_index * 4 + 1].add(1.0, mode="drop")
    counts = flat.reshape(h * w, 4).at[hit_index].add(update, mode="drop").reshape(h, w, 4)
    match = refresh_match(counts, match, origin, hi, hj, hit, params, config)
    return counts, match


def match_offers(
    counts: jnp.ndarray,
    match: jnp.ndarray,
    origin: jnp.ndarray,
    rows: jnp.ndarray,
    cols: jnp.ndarray,
    valid: jnp.ndarray,
    params: SLAMParams,
    config: SLAMConfig,
    slot: jnp.ndarray | int = 0,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """The match-table entries that :func:`refresh_match` writes, without writing them.

    ``counts`` and ``match`` are one particle's grids, or stacks ``[S, H, W, ...]`` of which
    grid ``slot`` is read (no copy).

    Returns:
      (index i32[n * 9] flat cells ``i * W + j`` of grid ``slot``, ``H * W`` where nothing is
      written; values f32[n * 9, 2]).
    """
    h, w = config.map_shape
    res = config.resolution
    base = slot * (h * w)
    cell = rows * w + cols
    # Scalar gathers from the flat arrays, not gathers of 4-vectors and pairs: the same values,
    # and on XLA's CPU backend a faster kernel (as in ``scan_matcher.endpoint_sq_distance``).
    flat_counts = counts.reshape(-1)
    kc = 4 * (base + jnp.where(valid, cell, 0))
    hits, visits, sum_u, sum_v = (flat_counts[kc + f] for f in range(4))  # [n] each
    occupied = (hits > 0) & (hits > params.occ_threshold * visits)
    inv_hits = 1.0 / jnp.maximum(hits, 1.0)
    # c's mean hit point and c's lower-left corner, world metres.
    x0 = origin[0] + cols * res
    y0 = origin[1] + rows * res
    mx = x0 + (sum_u * inv_hits + 0.5) * res
    my = y0 + (sum_v * inv_hits + 0.5) * res
    di = jnp.asarray([-1, -1, -1, 0, 0, 0, 1, 1, 1], jnp.int32)
    dj = jnp.asarray([-1, 0, 1, -1, 0, 1, -1, 0, 1], jnp.int32)
    q = cell[:, None] + di * w + dj  # [n, 9]
    flat_match = match.reshape(-1)
    km = 2 * (base + jnp.where(valid[:, None], q, 0))
    ex, ey = flat_match[km], flat_match[km + 1]  # [n, 9] each
    qx = (x0 + 0.5 * res)[:, None] + dj * res  # q's centre
    qy = (y0 + 0.5 * res)[:, None] + di * res
    from_c = (ex >= x0[:, None]) & (ex < (x0 + res)[:, None]) & (ey >= y0[:, None]) & (ey < (y0 + res)[:, None])
    nearer = (mx[:, None] - qx) ** 2 + (my[:, None] - qy) ** 2 <= (ex - qx) ** 2 + (ey - qy) ** 2
    take = occupied[:, None] & (from_c | nearer)
    clear = ~occupied[:, None] & from_c
    nx = jnp.where(take, mx[:, None], NO_MATCH)
    ny = jnp.where(take, my[:, None], NO_MATCH)
    # Only changed entries are written: an offer that leaves q alone must not race a
    # concurrent offer that changes it.
    index = jnp.where(valid[:, None] & (take | clear), q, h * w).reshape(-1)
    return index, jnp.stack([nx, ny], -1).reshape(-1, 2)


def refresh_match(
    counts: jnp.ndarray,
    match: jnp.ndarray,
    origin: jnp.ndarray,
    rows: jnp.ndarray,
    cols: jnp.ndarray,
    valid: jnp.ndarray,
    params: SLAMParams,
    config: SLAMConfig,
) -> jnp.ndarray:
    """Offer each freshly hit cell's mean hit point to the match table around it.

    For each of the 3x3 cells q around a hit cell c, the entry becomes c's mean hit
    point when c is occupied and its mean lies nearer to q's centre than q's current
    entry (or as near), or when q's entry already came from c (a cell's mean lies inside the cell, so
    the entry's position tells which cell it came from); when c is no longer occupied,
    an entry that came from c is cleared. Each entry thus holds the nearest occupied
    neighbour's mean (``rebuild_match``) up to two approximations: an entry from c is not
    replaced by another neighbour when c's mean moves away (or c turns free), and when
    several hit cells improve the same q in one scan, one of them wins, not
    necessarily the nearest.

    Args:
      counts: f32[H, W, 4] counts (already updated with the scan).
      match: f32[H, W, 2] match table.
      origin: f32[2] grid origin (m).
      rows, cols: i32[n] hit cells (at least 2 cells from the border where ``valid``).
      valid: bool[n] which of them to offer.
    Returns:
      f32[H, W, 2] the updated match table.
    """
    h, w = config.map_shape
    index, values = match_offers(counts, match, origin, rows, cols, valid, params, config)
    return match.reshape(h * w, 2).at[index].set(values, mode="drop").reshape(h, w, 2)


def rebuild_match(counts: jnp.ndarray, origin: jnp.ndarray, params: SLAMParams, config: SLAMConfig) -> jnp.ndarray:
    """The whole match table of one grid recomputed from its counts (dense, H x W x 9).

    ``register_scan`` keeps the table up to date around every hit; this rebuilds it
    everywhere (after editing counts by hand, or to check the incremental table).

    Args:
      counts: f32[H, W, 4].
      origin: f32[2].
    Returns:
      f32[H, W, 2] (the border ring is ``NO_MATCH``, as in the incremental table).
    """
    h, w = config.map_shape
    res = config.resolution
    hits, visits = counts[..., 0], counts[..., 1]
    occ = (hits > 0) & (hits > params.occ_threshold * visits)
    inv = 1.0 / jnp.maximum(hits, 1.0)
    off_u = counts[..., 2] * inv + 0.5  # mean hit point relative to the cell's lower-left corner
    off_v = counts[..., 3] * inv + 0.5
    pad = lambda a, v: jnp.pad(a, 1, constant_values=v)
    occ_p, u_p, v_p = pad(occ, False), pad(off_u, 0.0), pad(off_v, 0.0)
    best = jnp.full((h, w), jnp.inf)
    bu = jnp.zeros((h, w))
    bv = jnp.zeros((h, w))
    for a in (-1, 0, 1):
        for b in (-1, 0, 1):
            o = occ_p[1 + a : 1 + a + h, 1 + b : 1 + b + w]
            nu = u_p[1 + a : 1 + a + h, 1 + b : 1 + b + w] + b  # relative to the query cell
            nv = v_p[1 + a : 1 + a + h, 1 + b : 1 + b + w] + a
            d2 = jnp.where(o, (nu - 0.5) ** 2 + (nv - 0.5) ** 2, jnp.inf)
            better = d2 < best
            best = jnp.where(better, d2, best)
            bu = jnp.where(better, nu, bu)
            bv = jnp.where(better, nv, bv)
    jj, ii = jnp.meshgrid(jnp.arange(w, dtype=jnp.float32), jnp.arange(h, dtype=jnp.float32))
    mx = origin[0] + (jj + bu) * res
    my = origin[1] + (ii + bv) * res
    table = jnp.where(jnp.isfinite(best)[..., None], jnp.stack([mx, my], -1), NO_MATCH)
    border = (ii < 1) | (ii > h - 2) | (jj < 1) | (jj > w - 2)
    return jnp.where(border[..., None], NO_MATCH, table)


def occupancy_probability(counts: jnp.ndarray) -> jnp.ndarray:
    """f32[..., H, W] hits / visits per cell, -1 where never visited (gmapping's value).

    Args:
      counts: f32[..., H, W, 4] counts.
    """
    hits, visits = counts[..., 0], counts[..., 1]
    return jnp.where(visits > 0, hits / jnp.maximum(visits, 1.0), -1.0)


def occupied_cells(counts: jnp.ndarray, occ_threshold: float = 0.1) -> jnp.ndarray:
    """bool[..., H, W] cells the scan matcher treats as occupied."""
    hits, visits = counts[..., 0], counts[..., 1]
    return (hits > 0) & (hits > occ_threshold * visits)


def match_table_reference(counts: np.ndarray, origin, resolution: float, occ_threshold: float = 0.1) -> np.ndarray:
    """NumPy reference of the full match table of one grid (for tests): every cell's entry.

    Args:
      counts: f32[H, W, 4].
    Returns:
      f32[H, W, 2], ``NO_MATCH`` where no occupied cell is in the 3x3 neighbourhood.
      Border cells are included (the filter never writes them).
    """
    counts = np.asarray(counts, np.float64)
    h, w, _ = counts.shape
    hits, visits = counts[..., 0], counts[..., 1]
    occ = (hits > 0) & (hits > occ_threshold * visits)
    n = np.maximum(hits, 1.0)
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    mu = jj + 0.5 + counts[..., 2] / n
    mv = ii + 0.5 + counts[..., 3] / n
    out = np.full((h, w, 2), NO_MATCH, np.float64)
    for i in range(h):
        for j in range(w):
            best = np.inf
            for a in (-1, 0, 1):
                for b in (-1, 0, 1):
                    p, q = i + a, j + b
                    if 0 <= p < h and 0 <= q < w and occ[p, q]:
                        d2 = (mu[p, q] - (j + 0.5)) ** 2 + (mv[p, q] - (i + 0.5)) ** 2
                        if d2 < best:
                            best = d2
                            out[i, j] = (origin[0] + mu[p, q] * resolution, origin[1] + mv[p, q] * resolution)
    return out.astype(np.float32)
