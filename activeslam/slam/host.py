"""How a host sets the filter up: its grid, shapes and constants for a world map, a lidar or a log.

The task (the filter beside the simulated world), the SLAM benchmark and the offline
runner (a CARMEN log) all derive the filter's :class:`SLAMConfig`, grid origin and
:class:`SLAMParams` here, then call :func:`~activeslam.slam.filter.reset_filter`,
:func:`~activeslam.slam.filter.filter_step` and :func:`~activeslam.slam.filter.reset_where`.

Example (a world map at the filter's resolution)::

    shape, origin = grid_for_map(map.occupancy.shape, map.origin, map.resolution)
    config = SLAMConfig(n_beams=100, map_shape=shape)
    params = params_for_lidar(max_range=10.0)
    state = reset_filter(key, config, params, start_pose, origin, first_scan, beam_angles)
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from activeslam.slam.types import SLAMParams

MARGIN_CELLS = 10
"""Cells of margin on each side of a world map in the filter's grid (0.5 m at 0.05 m): the
filter knows the world's extent, not its walls."""


def grid_for_map(
    map_shape: tuple[int, int], map_origin: jnp.ndarray, map_resolution, margin_cells: int = MARGIN_CELLS
) -> tuple[tuple[int, int], jnp.ndarray]:
    """(map_shape (H', W'), origin f32[2]) of a filter grid covering a world map plus a margin.

    The grid has the map's resolution (the task checks that it is the filter's), its sides
    rounded up to multiples of 8 cells.

    Args:
      map_shape: (H, W) cells of the world map (static).
      map_origin: f32[2] its lower-left corner (m); may be traced (a vmapped map).
      map_resolution: its cell size (m); may be traced.
      margin_cells: cells added on every side.
    """
    h, w = (8 * int(math.ceil((n + 2 * margin_cells) / 8)) for n in map_shape)
    return (h, w), map_origin - margin_cells * map_resolution


def grid_for_trajectory(poses: np.ndarray, margin: float, resolution: float, multiple: int = 8):
    """(map_shape (H, W), origin f32[2]) of a grid covering ``poses`` f[T, 3] plus ``margin`` metres
    (for a log, whose map is unknown: the dead-reckoned trajectory gives the first grid, which
    the offline runner grows as the filter needs, ``activeslam.slam.offline.grow_grid``)."""
    lo = np.asarray(poses)[:, :2].min(0) - margin
    hi = np.asarray(poses)[:, :2].max(0) + margin
    w, h = (np.ceil((hi - lo) / resolution / multiple).astype(int) * multiple).tolist()
    return (int(h), int(w)), lo.astype(np.float32)


def params_for_lidar(max_range, base: SLAMParams | None = None) -> SLAMParams:
    """``base`` (gmapping's constants by default) for a lidar whose no-return reads ``max_range``:
    such readings mark no hit but trace free space up to it (the simulated lidar)."""
    base = base or SLAMParams()
    return base.replace(max_range=max_range, usable_range=max_range, free_range=max_range)


LOG_MOTION_NOISE = 0.05
"""Motion-model noise (srr = srt = str = stt) for the real logs (``params_for_log``)."""

LOG_USABLE_RANGE = 80.0
"""Longest reading matched and mapped in a real log (m): gmapping's ``maxUrange`` default,
capped by the log's no-return value (``params_for_log``)."""


def params_for_log(
    max_reading: float,
    usable_range: float = LOG_USABLE_RANGE,
    resample_threshold: float = 0.5,
    motion_noise: float = LOG_MOTION_NOISE,
) -> SLAMParams:
    """Params for a real log: gmapping's defaults for offline logs.

    * no-return at the log's largest reading (81.83 m on Intel), readings beyond
      ``usable_range`` (gmapping's ``maxUrange``, 80 m: every return of these logs) neither
      matched nor marked. A 30 m cap (this runner's earlier default) cut ACES's corridor
      ends (its lidar reads up to 50 m): its median ATE over 5 noise seeds was 5.47 m
      against 2.79 m uncapped (4 of the 5 seeds better);
    * no-return beams trace no free space (gmapping skips readings beyond its max range;
      through a window or an open door a no-return says little);
    * resampling at ``N_eff < n/2``: gmapping's own default. The paper's ``n/4`` (used in
      the environment) resamples less often; on Intel with 5 particles and the corrupted
      odometry it loses track on most seeds (median ATE ~3 m against ~0.13 m at n/2, 4 seeds);
    * a motion model (srr = srt = str = stt = ``motion_noise``, 0.05) that covers the
      odometry's error between two updates without dwarfing it. The ROS defaults (0.1, 0.2,
      0.1, 0.2) spread the particles over 6-9 times the error of 5 %-corrupted odometry
      (ACES, measured per update interval: |error| / model std 0.16 in x, 0.11 in theta),
      far outside the hill climber's basin (from perturbations of that size it recovered the
      pose 0 times in 20 at a scan of ACES); with 5 particles too few land inside it and the
      filter loses track (ACES median ATE 16.5 m). At 0.05 the model's std is still about
      twice the odometry's error (ratio 0.31 in x, 0.42 in theta).
    """
    max_range = float(max_reading) - 1e-3
    usable = min(usable_range, max_range)
    m = float(motion_noise)
    return SLAMParams(max_range=max_range, usable_range=usable, free_range=0.0, resample_threshold=resample_threshold,
                      srr=m, srt=m, str=m, stt=m)
