"""Ground-truth coverage: which free cells the noise-free lidar has swept.

A cell counts as swept by a scan when its centre lies inside the scan's visibility fan:
within the field of view, and closer to the sensor than both beams that bracket its
bearing (the polygon through consecutive beam endpoints, the usual "seen area" of
exploration work). Coverage is the fraction of the free cells reachable from the start
(``MapData.reachable``) swept at least once this episode, measured on the true map and
never on the SLAM map; an episode succeeds above 95 % (the paper's SR).

The fan test is a dense per-cell computation (no scatter), which vectorises well; it is
still the most expensive part of a step, so the env can switch it off.
"""

from __future__ import annotations

import jax.numpy as jnp

from activeslam.world.maps import MapData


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


def scan_fan(
    map_data: MapData, pose: jnp.ndarray, true_ranges: jnp.ndarray, fov: float
) -> jnp.ndarray:
    """bool[H, W]: cells whose centre lies inside the visibility fan of one scan.

    Args:
      map_data: one map.
      pose: f32[3] sensor pose.
      true_ranges: f32[n_beams] noise-free ranges, beams evenly over ``fov`` (rad).
      fov: static field of view (rad).
    """
    h, w = map_data.reachable.shape
    n = true_ranges.shape[0]
    res = map_data.resolution
    xs = map_data.origin[0] + (jnp.arange(w, dtype=jnp.float32) + 0.5) * res - pose[0]
    ys = map_data.origin[1] + (jnp.arange(h, dtype=jnp.float32) + 0.5) * res - pose[1]
    # Cell centres in the sensor frame: the bearing needs no wrapping there.
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    fx = c * xs[None, :] + s * ys[:, None]
    fy = c * ys[:, None] - s * xs[None, :]
    r2 = fx * fx + fy * fy
    u = (_fast_atan2(fy, fx) + fov / 2) * ((n - 1) / fov)
    in_fov = (u >= 0) & (u <= n - 1)
    k = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, n - 2)
    # The fan between beams k and k + 1 reaches as far as the shorter of the two.
    sector_reach = jnp.minimum(true_ranges[:-1], true_ranges[1:])[k]
    return (in_fov & (r2 < sector_reach * sector_reach)) | (r2 < res * res)


def coverage_fraction(map_data: MapData, swept: jnp.ndarray) -> jnp.ndarray:
    """f32[]: swept reachable cells over reachable cells."""
    return jnp.sum(swept & map_data.reachable) / jnp.maximum(map_data.n_reachable, 1.0)
