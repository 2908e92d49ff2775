"""Ray casting on an occupancy grid, accelerated by its distance field.

Each ray advances by the larger of two steps, neither of which can skip an occupied cell:

* the cell's clearance bound (``MapData.ray_table``): no obstacle lies closer than that
  to any point of the cell, so the ray may jump that far (sphere tracing);
* a run step: the ray stays in its current row (for rays closer to the x axis; column
  otherwise) until it crosses the next row boundary, and the row is free along its
  direction for ``MapData.run_table`` cells, so it may jump to whichever comes first:
  the row exit or the first occupied cell of the row (nudged past the boundary by
  ``_NUDGE_CELLS``). This is an exact grid-traversal step (Amanatides & Woo 1987) that
  crosses a whole free run at once, which is what rays grazing a wall need: sphere
  tracing alone crawls along walls.

Entering a cell therefore happens exactly at its boundary, and a ray stops at the exact
entry point of the first occupied cell it meets: the result is the grid's exact
traversal range (to ``_NUDGE_CELLS``). The iteration count is fixed (static shapes, no
data-dependent loop); a ray still travelling when it runs out (a beam grazing a diagonal
wall crosses one row per step) reports how far it got, clipped at max range (exact
whenever it had passed max range).
``tests/world/test_raycast.py`` measures how many beams miss the budget.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from activeslam.world.maps import MapData
from activeslam.world.sensors import beam_angles

# How far past a cell boundary a traversal step lands (m): enough to leave the cell in
# float32 at 10 m, small against the 1 cm rounding of the lidar.
_NUDGE_CELLS = 2e-3

# Iterations per ray: enough for >= 99.9 % of beams to reach their hit exactly in the
# built-in worlds (measured in tests/world/test_raycast.py).
DEFAULT_ITERS = 32
# Budget for scans computed once and cached (the start scan of a map): enough for any
# beam of the built-in worlds, including ones grazing a diagonal wall for 40 rows.
LONG_ITERS = 256


def cast_ray(
    table: jnp.ndarray,
    runs: jnp.ndarray,
    px: jnp.ndarray,
    py: jnp.ndarray,
    dx: jnp.ndarray,
    dy: jnp.ndarray,
    max_t: jnp.ndarray,
    n_iters: int,
) -> jnp.ndarray:
    """Distance, in cells, from a point to the first occupied cell along a direction.

    Scalar in every argument but the tables: vmap it over beams, poses and environments.
    Coordinates are separate scalars on purpose: XLA:CPU runs the loop several times
    faster on separate x/y arrays than on stacked (..., 2) vectors.

    Args:
      table: f32[H + 2, W + 2] ``MapData.ray_table``: per-cell clearance lower bound in
        cells, -1 for occupied cells, and a border of huge values (open space).
      runs: f32[4, H + 2, W + 2] ``MapData.run_table``: free cells in a row from each
        cell along +x, -x, +y, -y.
      px, py: f32[] start in cell units relative to the table's lower-left corner (the
        map's origin minus one cell).
      dx, dy: f32[] unit direction.
      max_t: f32[] max range in cells.
      n_iters: static iteration budget.
    Returns:
      f32[] distance in cells, at most ``max_t``.
    """
    h, w = table.shape
    flat = table.reshape(-1)
    flat_runs = runs.reshape(-1)
    # One sign per axis, zero counted as positive, used consistently below: an exactly
    # axis-parallel ray then never "exits" through the boundary it runs along.
    neg_x = (dx < 0).astype(px.dtype)
    neg_y = (dy < 0).astype(py.dtype)
    sx, sy = 1.0 - 2.0 * neg_x, 1.0 - 2.0 * neg_y
    tiny = 1e-9
    inv_dx = 1.0 / jnp.where(jnp.abs(dx) < tiny, sx * tiny, dx)
    inv_dy = 1.0 / jnp.where(jnp.abs(dy) < tiny, sy * tiny, dy)
    # Rays closer to the x axis walk along rows, the others along columns. "major" is the
    # walking axis, "minor" the one whose boundary ends the run step.
    x_major = jnp.abs(dx) >= jnp.abs(dy)
    forward = jnp.where(x_major, neg_x == 0, neg_y == 0)
    run_offset = jnp.where(x_major, jnp.where(neg_x == 0, 0, 1), jnp.where(neg_y == 0, 2, 3)) * (h * w)
    inv_major = jnp.where(x_major, inv_dx, inv_dy)
    inv_minor = jnp.where(x_major, inv_dy, inv_dx)
    up_minor = 1.0 - jnp.where(x_major, neg_y, neg_x)

    def body(_, t):
        x = px + t * dx
        y = py + t * dy
        # Points outside the grid clamp onto the border, whose huge clearance sends the
        # ray past max range: no bounds test is needed.
        # Direction-aware floor: a point exactly on a cell boundary belongs to the cell the
        # ray is entering. Rays almost parallel to a grid line need it, as float32 cannot
        # move them off the line.
        cx = jnp.clip(sx * jnp.floor(sx * x) - neg_x, 0, w - 1)
        cy = jnp.clip(sy * jnp.floor(sy * y) - neg_y, 0, h - 1)
        index = (cy * w + cx).astype(jnp.int32)
        c = flat[index]
        run = flat_runs[run_offset + index]
        cell_major = jnp.where(x_major, cx, cy)
        pos_major = jnp.where(x_major, x, y)
        cell_minor = jnp.where(x_major, cy, cx)
        pos_minor = jnp.where(x_major, y, x)
        run_end = jnp.where(forward, cell_major + run, cell_major - run + 1)
        t_run = jnp.minimum((run_end - pos_major) * inv_major, (cell_minor + up_minor - pos_minor) * inv_minor)
        # An occupied cell (c < 0) stops the ray for good: its position no longer moves.
        # Rays past max_t may go on; the result is clipped to max_t.
        return t + jnp.where(c < 0, 0.0, jnp.maximum(c, t_run + _NUDGE_CELLS))

    return jnp.minimum(jax.lax.fori_loop(0, n_iters, body, jnp.zeros_like(px)), max_t)


def cast_scan(
    map_data: MapData,
    pose: jnp.ndarray,
    beam_cos: jnp.ndarray,
    beam_sin: jnp.ndarray,
    max_range: float | jnp.ndarray,
    n_iters: int = DEFAULT_ITERS,
) -> jnp.ndarray:
    """Noise-free ranges of a scan taken at ``pose``.

    Args:
      map_data: one map (unbatched leaves).
      pose: f32[3] sensor pose (x, y, theta) in the world (m, rad).
      beam_cos, beam_sin: f32[n_beams] cosine and sine of the beam angles relative to
        the heading (precomputed once, so a step needs one sin/cos pair per pose).
      max_range: range for no return (m).
      n_iters: static iteration budget per ray.
    Returns:
      f32[n_beams] ranges in metres, max_range where nothing was hit.
    """
    res = map_data.resolution
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    dx = c * beam_cos - s * beam_sin
    dy = s * beam_cos + c * beam_sin
    # +1: the ray table's border cell.
    px = (pose[0] - map_data.origin[0]) / res + 1.0
    py = (pose[1] - map_data.origin[1]) / res + 1.0
    t = jax.vmap(cast_ray, in_axes=(None, None, None, None, 0, 0, None, None))(
        map_data.ray_table, map_data.run_table, px, py, dx, dy, max_range / res, n_iters
    )
    return t * res


def beam_directions(n_beams: int, fov: float) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(cos, sin) of the lidar's ``n_beams`` angles over ``fov`` radians (``sensors.beam_angles``)."""
    angles = beam_angles(n_beams, fov)
    return jnp.cos(angles), jnp.sin(angles)


def obstacle_distance(map_data: MapData, xy: jnp.ndarray) -> jnp.ndarray:
    """Distance (m) from world points to the nearest obstacle, bilinear on the corner field.

    Exact along flat wall faces (the field is linear there) and within a few millimetres
    near corners. Points outside the grid get the value at the nearest border.

    Args:
      map_data: one map.
      xy: f32[..., 2] world points (m).
    Returns:
      f32[...] distances in metres.
    """
    vd = map_data.vertex_dist
    hp, wp = vd.shape
    uv = (xy - map_data.origin) / map_data.resolution
    u = jnp.clip(uv[..., 0], 0.0, wp - 1.0)
    v = jnp.clip(uv[..., 1], 0.0, hp - 1.0)
    j0 = jnp.minimum(jnp.floor(u), wp - 2).astype(jnp.int32)
    i0 = jnp.minimum(jnp.floor(v), hp - 2).astype(jnp.int32)
    fu = u - j0
    fv = v - i0
    flat = vd.reshape(-1)
    base = i0 * wp + j0
    f00 = flat[base]
    f01 = flat[base + 1]
    f10 = flat[base + wp]
    f11 = flat[base + wp + 1]
    return (1 - fv) * ((1 - fu) * f00 + fu * f01) + fv * ((1 - fu) * f10 + fu * f11)
