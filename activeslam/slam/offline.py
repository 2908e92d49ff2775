"""Run the filter over a recorded log (CARMEN or simulated): jitted ``lax.scan``s over its scans.

The first scan is registered at the known start pose (the log's first odometry pose);
each later scan is processed with the odometry increment since the previous scan.
The grid starts as the dead-reckoned trajectory plus a margin and grows as the filter
needs it, as gmapping's map does (``ScanMatcher::computeActiveArea``): the log runs in
chunks of ``GROW_CHUNK`` scans, and before each the grid is extended, by whole cells and
with the maps kept, to cover every particle's poses and usable scan endpoints over the
chunk (each particle's pose composed with the chunk's odometry) plus the margin, gmapping's
``enlargeStep``. Dead reckoning under a yaw bias bends away from the path the filter
tracks, so a grid fixed from it can end where the robot still drives: on ACES and csail
under a 0.02 rad/m bias the scans fell off the grid, the matcher scored nothing and the
filter was lost.

A CARMEN run (``run_carmen_log``) checks everything before the filter starts: the output
folder, the log (:func:`~activeslam.slam.carmen.read_carmen`), at least 2 scans, a grid the
filter can index. Range readings that are NaN, infinite, zero or negative become
no-returns and are counted. Its outputs are written all or nothing (``atomic_output_dir``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import secrets
import shutil
import time
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.slam import io, metrics
from activeslam.slam.carmen import CarmenError, read_carmen
from activeslam.slam.filter import filter_step, reset_filter
from activeslam.slam.host import LOG_MOTION_NOISE, LOG_USABLE_RANGE, grid_for_trajectory, params_for_log
from activeslam.slam.scan_matcher import usable_beams
from activeslam.slam.types import NO_MATCH, FilterState, SLAMConfig, SLAMParams
from activeslam.world.sensors import noisy_odometry

MIN_SCANS = 2
"""Fewest scans a run takes: the first registered at the start pose, one or more tracked."""

MAX_GRID_CELLS = 2**31 - 1
"""Most cells one particle's grid may have: the filter indexes cells with int32."""

EXACT_ODOMETRY_ATE = 1e-3
"""Dead reckoning's ATE (m) below which a log's odometry is taken to equal its logged poses
(a "corrected" log: nothing for the filter to correct unless the odometry is corrupted)."""


def corrupt_odometry(increments: np.ndarray, noise, seed: int = 0) -> np.ndarray:
    """Corrupt odometry increments with the world's odometry noise model, seeded.

    Args:
      increments: f[T, 3] (dx, dy, dθ) each in the previous pose's frame.
      noise: 5 numbers (trans_per_m, trans_per_rad, rot_per_rad, rot_per_m,
        yaw_bias_per_m), as ``activeslam.world.sensors.noisy_odometry``; or 3 numbers
        (trans_per_m, rot_per_rad, yaw_bias_per_m). "5 % translational, 5 % rotational
        noise and a 0.02 rad/m yaw bias" is ``(0.05, 0.05, 0.02)``.
    Returns:
      f64[T, 3] corrupted increments.
    """
    noise = np.asarray(noise, np.float32).reshape(-1)
    if noise.shape == (3,):
        noise = np.asarray([noise[0], 0.0, noise[1], 0.0, noise[2]], np.float32)
    if noise.shape != (5,):
        raise ValueError(f"odometry noise needs 3 or 5 numbers, got {noise.tolist()}")
    keys = jax.random.split(jax.random.key(seed), len(increments))
    out = jax.vmap(noisy_odometry, in_axes=(0, 0, None))(keys, jnp.asarray(increments, jnp.float32), jnp.asarray(noise))
    return np.asarray(out, np.float64)


@dataclasses.dataclass
class LogResult:
    """What ``run_filter_on_log`` returns (host arrays).

    Attributes:
      mu: f64[T, 3] posterior mean pose at every scan (the first: the start pose).
      sigma: f64[T, 3, 3] posterior covariances.
      n_eff: f64[T]; resampled: bool[T]; d_opt: f64[T].
      updated: bool[T] whether the filter updated at each scan (the first: registered).
      dead_reckoning: f64[T, 3] the composed odometry increments.
      state: the final FilterState (device arrays: maps and particles).
      seconds: wall time of the run (compilation excluded).
      compile_seconds: compilation time.
    """

    mu: np.ndarray
    sigma: np.ndarray
    n_eff: np.ndarray
    resampled: np.ndarray
    d_opt: np.ndarray
    updated: np.ndarray
    dead_reckoning: np.ndarray
    state: FilterState
    seconds: float
    compile_seconds: float

    def ate(self, reference: np.ndarray) -> dict:
        """SE(2)-aligned ATE of the filter and of dead reckoning against reference f[T, 3]."""
        return {
            "filter": metrics.absolute_trajectory_error(self.mu, reference),
            "dead_reckoning": metrics.absolute_trajectory_error(self.dead_reckoning, reference),
        }


@functools.partial(jax.jit, static_argnames=("config",))
def run_filter_scan(key, start, origin, increments, ranges, beam_angles, params, config):
    """The filter over a whole recording in one ``lax.scan`` (jitted; vmap it over seeds).

    Args:
      key: PRNG key; start: f32[3] known start pose; origin: f32[2] grid origin.
      increments: f32[T, 3] odometry increments; ranges: f32[T + 1, n_beams] scans (the
        first registered at the start pose); beam_angles: f32[n_beams].
    Returns:
      (final FilterState, trace): ``trace`` a dict of per-scan arrays: ``mu`` f32[T, 3],
      ``sigma`` f32[T, 3, 3], ``n_eff`` f32[T], ``updated`` bool[T], ``resampled`` bool[T],
      ``d_opt`` f32[T], ``weights`` f32[T, P], ``particles`` f32[T, P, 3] (after the step),
      and the matcher's ``score``, ``likelihood`` f32[T, P], ``matched`` bool[T, P],
      ``evaluations`` i32[T, P] (0 / False at a step without update).
    """
    k0, k_steps = jax.random.split(key)
    state = reset_filter(k0, config, params, start, origin, ranges[0], beam_angles)

    def body(state, x):
        k, u, r = x
        state, info = filter_step(k, state, u, r, beam_angles, params, config)
        return state, _trace(info)

    keys = jax.random.split(k_steps, increments.shape[0])
    return jax.lax.scan(body, state, (keys, increments, ranges[1:]))


GROW_CHUNK = 8
"""Scans per jitted call of ``run_filter_on_log``; between calls the grid grows where needed."""


def _trace(info) -> dict:
    """The per-scan record of ``run_filter_scan`` from one step's FilterInfo."""
    return dict(mu=info.mu, sigma=info.sigma, n_eff=info.n_eff, updated=info.updated, resampled=info.resampled,
                d_opt=info.criteria["d_opt"], weights=info.weights, particles=info.particles, score=info.score,
                likelihood=info.likelihood, matched=info.matched, evaluations=info.evaluations)


@functools.partial(jax.jit, static_argnames=("config",))
def _reset(key, start, origin, first_ranges, beam_angles, params, config):
    return reset_filter(key, config, params, start, origin, first_ranges, beam_angles)


@functools.partial(jax.jit, static_argnames=("config",), donate_argnames=("state",))
def _scan_chunk(state, keys, increments, ranges, active, beam_angles, params, config):
    """``run_filter_scan``'s steps over one chunk; where ``active`` is False (the padding of
    a last, shorter chunk) the filter is held."""

    def body(state, x):
        k, u, r, a = x
        state, info = filter_step(k, state, u, r, beam_angles, params, config, active=a)
        return state, _trace(info)

    return jax.lax.scan(body, state, (keys, increments, ranges, active))


def _round_up(n: np.ndarray, multiple: int = 8) -> np.ndarray:
    return (np.ceil(n / multiple) * multiple).astype(int)


def grow_grid(state: FilterState, config: SLAMConfig, lo, hi, enlarge: float = 0.0):
    """The filter with its grid extended to cover the box ``[lo, hi]`` (world m, f[2] each).

    Each side that does not cover the box grows by what it lacks plus ``enlarge`` metres
    (gmapping's ``enlargeStep``), in multiples of 8 cells. The particles' maps are kept cell
    for cell: counts are zero and the match table empty in the new cells, the table's
    entries are world points, and the origin moves by the cells added below and left of it.

    Returns:
      (state, config, grown: bool).
    Raises:
      RuntimeError: the grid would exceed ``MAX_GRID_CELLS`` cells.
    """
    res = config.resolution
    h, w = config.map_shape
    origin = np.asarray(state.origin, np.float64)
    top = origin + np.array([w, h], np.float64) * res
    need_lo = np.ceil((origin - np.asarray(lo, np.float64)) / res)
    need_hi = np.ceil((np.asarray(hi, np.float64) - top) / res)
    if not (need_lo > 0).any() and not (need_hi > 0).any():
        return state, config, False
    extra = enlarge / res
    add_lo = np.where(need_lo > 0, _round_up(need_lo + extra), 0)
    add_hi = np.where(need_hi > 0, _round_up(need_hi + extra), 0)
    new_w, new_h = (int(v) for v in np.array([w, h]) + add_lo + add_hi)
    if new_w * new_h > MAX_GRID_CELLS:
        raise RuntimeError(f"the filter's grid would grow to {new_h} x {new_w} cells, more than it indexes "
                           f"({MAX_GRID_CELLS}): the estimate has run off")
    pad = ((0, 0), (int(add_lo[1]), int(add_hi[1])), (int(add_lo[0]), int(add_hi[0])), (0, 0))
    state = state.replace(
        counts=jnp.pad(state.counts, pad),
        match=jnp.pad(state.match, pad, constant_values=NO_MATCH),
        origin=jnp.asarray(origin - add_lo * res, jnp.float32),
    )
    return state, dataclasses.replace(config, map_shape=(new_h, new_w)), True


def chunk_extent(particles: np.ndarray, increments: np.ndarray, bx: np.ndarray, by: np.ndarray):
    """(lo, hi) f[2] each: the box of every particle's poses and scan endpoints over a chunk.

    Each particle's pose is composed with the chunk's odometry increments in turn (the
    motion model's mean), and each scan's usable endpoints are placed at those poses.

    Args:
      particles: f[P, 3] poses at the chunk's start.
      increments: f[C, 3] the chunk's odometry increments.
      bx, by: f[C, n_beams] the chunk's scans' endpoints in the sensor frame, NaN where unusable.
    """
    poses = np.stack([metrics.dead_reckoning(p, increments) for p in np.asarray(particles, np.float64)])  # [P, C+1, 3]
    x, y, t = (poses[:, 1:, i, None] for i in range(3))
    ex = x + np.cos(t) * bx - np.sin(t) * by  # [P, C, n_beams]
    ey = y + np.sin(t) * bx + np.cos(t) * by
    lo = np.minimum(poses[..., :2].min((0, 1)), [np.nanmin(ex, initial=np.inf), np.nanmin(ey, initial=np.inf)])
    hi = np.maximum(poses[..., :2].max((0, 1)), [np.nanmax(ex, initial=-np.inf), np.nanmax(ey, initial=-np.inf)])
    return lo, hi


def run_filter_on_log(
    ranges: np.ndarray,
    increments: np.ndarray,
    start: np.ndarray,
    beam_angles: np.ndarray,
    params: SLAMParams,
    config: SLAMConfig | None = None,
    *,
    seed: int = 0,
    margin: float = 10.0,
) -> LogResult:
    """Run the filter over recorded scans.

    Args:
      ranges: f[T, n_beams] scans.
      increments: f[T - 1, 3] odometry increments from scan k to scan k + 1.
      start: f[3] known start pose (the first scan's).
      beam_angles: f[n_beams] (rad).
      params: filter constants (``max_range`` must be the log's no-return value or less).
      config: shapes; its ``map_shape`` is replaced by a grid covering the
        dead-reckoned trajectory plus ``margin`` metres, grown where a chunk's scans
        would leave it (``chunk_extent``, ``grow_grid``: by what they lack plus
        ``margin``), and ``n_beams`` by the log's.
      seed: PRNG seed of the filter.
    """

    config = config or SLAMConfig()
    ranges = np.asarray(ranges, np.float32)
    increments = np.asarray(increments, np.float64)
    dr = metrics.dead_reckoning(np.asarray(start, np.float64), increments)
    shape, origin = grid_for_trajectory(dr, margin, config.resolution)
    config = dataclasses.replace(config, map_shape=shape, n_beams=ranges.shape[1])
    n, chunk = len(increments), GROW_CHUNK
    n_chunks = -(-n // chunk)
    # The steps' keys are run_filter_scan's; the last chunk is padded with held steps.
    k0, k_steps = jax.random.split(jax.random.key(seed))
    keys = jax.random.split(k_steps, n_chunks * chunk)
    pad = n_chunks * chunk - n
    inc = np.concatenate([increments, np.zeros((pad, 3))]).astype(np.float32)
    scans = np.concatenate([ranges[1:], np.repeat(ranges[-1:], pad, 0)])
    active = np.arange(n_chunks * chunk) < n
    r = np.where(np.asarray(usable_beams(jnp.asarray(scans), params)), scans, np.nan)
    bx, by = r * np.cos(np.asarray(beam_angles)), r * np.sin(np.asarray(beam_angles))
    beams = jnp.asarray(beam_angles, jnp.float32)
    t0 = time.perf_counter()
    state = _reset(k0, jnp.asarray(start, jnp.float32), jnp.asarray(origin), jnp.asarray(ranges[0]), beams, params,
                   config=config)
    compile_seconds, compiled, traces = time.perf_counter() - t0, {}, []
    for c in range(n_chunks):
        sl = slice(c * chunk, (c + 1) * chunk)
        real = active[sl]
        lo, hi = chunk_extent(np.asarray(state.particles), inc[sl][real], bx[sl][real], by[sl][real])
        state, config, _ = grow_grid(state, config, lo, hi, enlarge=margin)
        args = (state, keys[sl], jnp.asarray(inc[sl]), jnp.asarray(scans[sl]), jnp.asarray(active[sl]), beams, params)
        if config not in compiled:
            t = time.perf_counter()
            compiled[config] = _scan_chunk.lower(*args, config=config).compile()
            compile_seconds += time.perf_counter() - t
        state, trace = compiled[config](*args)
        traces.append(trace)
    jax.block_until_ready(state)
    trace = {k: np.concatenate([np.asarray(t[k]) for t in traces])[:n] for k in traces[0]}
    mu, sigma, n_eff, resampled, d_opt = (trace[k] for k in ("mu", "sigma", "n_eff", "resampled", "d_opt"))
    seconds = time.perf_counter() - t0 - compile_seconds
    start_row = np.asarray(start, np.float64)[None]
    return LogResult(
        mu=np.concatenate([start_row, np.asarray(mu, np.float64)]),
        sigma=np.concatenate([np.zeros((1, 3, 3)), np.asarray(sigma, np.float64)]),
        n_eff=np.concatenate([[config.n_particles], np.asarray(n_eff, np.float64)]),
        resampled=np.concatenate([[False], np.asarray(resampled)]),
        updated=np.concatenate([[True], np.asarray(trace["updated"])]),
        d_opt=np.concatenate([[0.0], np.asarray(d_opt, np.float64)]),
        dead_reckoning=dr,
        state=state,
        seconds=seconds,
        compile_seconds=compile_seconds,
    )


def best_particle(state: FilterState) -> int:
    """Index of the particle with the largest log-weight."""
    return int(np.argmax(np.asarray(state.log_weights)))


def valid_readings(ranges: np.ndarray) -> np.ndarray:
    """bool[...] readings that are finite and positive (a return, or the log's no-return value);
    NaN, infinite, zero and negative readings are the laser driver's error codes."""
    ranges = np.asarray(ranges)
    return np.isfinite(ranges) & (ranges > 0)


def invalid_as_no_return(ranges: np.ndarray, no_return: float) -> tuple[np.ndarray, int]:
    """Readings that are not ``valid_readings`` set to the no-return value.

    A bad reading says the laser saw nothing usable along the beam: read as a no-return, it
    marks no hit and traces free space only up to ``SLAMParams.free_range`` (none for a
    real log, ``params_for_log``), as the log's own out-of-range readings.

    Args:
      ranges: f[T, n_beams] readings (m).
      no_return: a reading the filter takes for a no-return (``>= params.max_range``).
    Returns:
      (f32[T, n_beams] the readings, int how many were replaced).
    """
    ranges = np.asarray(ranges, np.float32)
    valid = valid_readings(ranges)
    return np.where(valid, ranges, np.float32(no_return)), int((~valid).sum())


def check_output_dir(out_dir, overwrite: bool = False) -> Path:
    """Refuse an output folder before a run rather than after it.

    Raises:
      FileExistsError: ``out_dir`` is a file, or a non-empty folder and ``overwrite`` is
        False (with it, a run replaces the files of its names there and keeps the others).
      PermissionError: its nearest existing parent is not a writable folder.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out}: is a file, not an output folder")
    if out.is_dir() and not overwrite and any(out.iterdir()):
        raise FileExistsError(f"{out}: folder is not empty (--overwrite replaces the run's files in it)")
    parent = out.resolve()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"{out}: cannot be written ({parent} is not a writable folder)")
    return out


@contextlib.contextmanager
def atomic_output_dir(out_dir, overwrite: bool = False):
    """Write a run's files all or nothing.

    Yields a new hidden folder beside ``out_dir`` to write into. When the block ends, its
    files move into ``out_dir`` (the folder renamed into place if ``out_dir`` is absent,
    else file by file with ``os.replace``); on an error or an interrupt it is deleted, and
    ``out_dir`` is left as it was (absent if it was).
    """
    out = check_output_dir(out_dir, overwrite).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.partial-{secrets.token_hex(4)}"
    tmp.mkdir()
    try:
        yield tmp
        if out.exists():
            for f in sorted(tmp.iterdir()):
                os.replace(f, out / f.name)
            tmp.rmdir()
        else:
            os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _check_grid(source: str, dead_reckoning: np.ndarray, margin: float, resolution: float) -> None:
    """Refuse a trajectory whose grid the filter cannot index (absurd or over-corrupted odometry)."""
    span = np.ptp(dead_reckoning[:, :2], axis=0) + 2 * margin
    cells = float(np.prod(np.ceil(span / resolution)))
    if not cells <= MAX_GRID_CELLS:
        raise CarmenError(
            f"{source}: the dead-reckoned trajectory spans {span[0]:.3g} x {span[1]:.3g} m, a grid of "
            f"{cells:.3g} cells at {resolution} m, more than the filter indexes ({MAX_GRID_CELLS}); "
            "check the odometry and its corruption"
        )


def run_carmen_log(
    log_path,
    out_dir=None,
    *,
    config: SLAMConfig | None = None,
    params: SLAMParams | None = None,
    odom_noise=None,
    noise_seed: int = 0,
    seed: int = 0,
    usable_range: float = LOG_USABLE_RANGE,
    resample_threshold: float = 0.5,
    motion_noise: float = LOG_MOTION_NOISE,
    fov: float | None = None,
    max_scans: int | None = None,
    margin: float = 10.0,
    overwrite: bool = False,
    extra_outputs: Callable | None = None,
    return_result: bool = False,
):
    """Read a CARMEN log, (optionally) corrupt its odometry, run the filter, write the results.

    Every check comes before the filter: the output folder (``check_output_dir``), the log
    (``read_carmen``), at least ``MIN_SCANS`` scans and one valid reading, a grid of at most
    ``MAX_GRID_CELLS`` cells. Invalid readings (``valid_readings``) become no-returns.

    Args:
      log_path: a CARMEN log (plain or .gz).
      out_dir: where to write ``trajectory.tum`` (one line per scan, the scan's own
        timestamp) and ``map.yaml`` + ``map.pgm`` (the best particle's grid), all or nothing
        (``atomic_output_dir``); None writes nothing.
      config: shapes (``n_beams`` and ``map_shape`` are set from the log).
      params: filter constants; default ``params_for_log`` (no-return at the log's
        largest valid reading, ``usable_range``, ``resample_threshold``, ``motion_noise``).
      odom_noise: None (use the log's odometry) or the noise of ``corrupt_odometry``.
      noise_seed: seed of the odometry corruption; seed: the filter's seed.
      fov: the laser's field of view (rad); None: from the log (``CarmenLog.beam_angles``).
      max_scans: use only the first scans.
      overwrite: write into a non-empty ``out_dir`` (replacing the files of the same names).
      extra_outputs: ``f(folder, summary, result, logged_poses)`` writing more files into the
        output within the same all-or-nothing step (``experiments.slam_log`` draws
        ``map.png``: :mod:`activeslam.viz.maps`).
    Returns:
      a summary: scans, beams, map shape, seconds, scans_per_s, resamples, the ATE
      (rmse, max, rot_rmse) of the filter and of dead reckoning against the logged poses,
      ``invalid_ranges`` (readings read as no-returns) and ``odometry_equals_poses``
      (dead reckoning's ATE below ``EXACT_ODOMETRY_ATE``); with ``return_result`` also
      ``(summary, LogResult, logged poses)``.
    Raises:
      CarmenError: a log that cannot be read or run (the message names the file).
      FileExistsError, PermissionError: an ``out_dir`` that cannot be written.
    """
    if out_dir is not None:
        check_output_dir(out_dir, overwrite)
    log = read_carmen(log_path)
    valid = valid_readings(log.ranges)
    if not valid.any():
        raise CarmenError(f"{log.source}: no range reading is finite and positive")
    ranges, poses, odometry, stamps = log.ranges, log.poses, log.odometry, log.timestamps
    if max_scans:
        ranges, poses, odometry, stamps = ranges[:max_scans], poses[:max_scans], odometry[:max_scans], stamps[:max_scans]
    if len(ranges) < MIN_SCANS:
        raise CarmenError(f"{log.source}: only {len(ranges)} scan to run; the filter needs at least {MIN_SCANS}")
    largest = float(log.ranges[valid].max())
    params = params or params_for_log(largest, usable_range, resample_threshold, motion_noise)
    ranges, n_invalid = invalid_as_no_return(ranges, max(largest, float(params.max_range)))
    increments = metrics.relative_increments(odometry)
    if odom_noise is not None:
        increments = corrupt_odometry(increments, odom_noise, noise_seed)
    resolution = (config or SLAMConfig()).resolution
    _check_grid(log.source, metrics.dead_reckoning(odometry[0], increments), margin, resolution)
    beam_angles = log.beam_angles(fov)
    result = run_filter_on_log(ranges, increments, odometry[0], beam_angles, params, config, seed=seed, margin=margin)
    ate = result.ate(poses)
    shape = tuple(int(s) for s in result.state.counts.shape[1:3])
    summary = {
        "log": str(log_path),
        "scans": int(len(ranges)),
        "beams": int(ranges.shape[1]),
        "particles": int(result.state.particles.shape[0]),
        "map_shape": shape,
        "resolution": resolution,
        "seconds": result.seconds,
        "compile_seconds": result.compile_seconds,
        "scans_per_s": len(ranges) / result.seconds,
        "resamples": int(result.resampled.sum()),
        "ate_filter": {k: float(ate["filter"][k]) for k in ("rmse", "max", "rot_rmse")},
        "ate_dead_reckoning": {k: float(ate["dead_reckoning"][k]) for k in ("rmse", "max", "rot_rmse")},
        "invalid_ranges": n_invalid,
        "odometry_equals_poses": bool(ate["dead_reckoning"]["rmse"] < EXACT_ODOMETRY_ATE),
    }
    if out_dir is not None:
        with atomic_output_dir(out_dir, overwrite) as folder:
            best = best_particle(result.state)
            counts = np.asarray(result.state.counts[best])
            origin = np.asarray(result.state.origin)
            io.write_tum(folder / "trajectory.tum", stamps, result.mu)
            io.save_slam_map(folder / "map.yaml", counts, origin, resolution, float(params.occ_threshold))
            if extra_outputs is not None:
                extra_outputs(folder, summary, result, poses)
    return (summary, result, poses) if return_result else summary
