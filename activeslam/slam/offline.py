"""Run the filter over a recorded log (CARMEN or simulated) in one jitted ``lax.scan``.

The first scan is registered at the known start pose (the log's first odometry pose);
each later scan is processed with the odometry increment since the previous scan.
The grid is sized from the dead-reckoned trajectory plus a margin (the estimate stays
near the truth, dead reckoning may wander far: the grid covers both).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.slam import io, metrics
from activeslam.slam.carmen import read_carmen
from activeslam.slam.filter import filter_step, reset_filter
from activeslam.slam.host import grid_for_trajectory, params_for_log
from activeslam.slam.types import FilterState, SLAMConfig, SLAMParams
from activeslam.world.sensors import noisy_odometry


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
      (final FilterState, (mu f32[T, 3], sigma f32[T, 3, 3], n_eff f32[T],
      resampled bool[T], d_opt f32[T])).
    """
    k0, k_steps = jax.random.split(key)
    state = reset_filter(k0, config, params, start, origin, ranges[0], beam_angles)

    def body(state, x):
        k, u, r = x
        state, info = filter_step(k, state, u, r, beam_angles, params, config)
        return state, (info.mu, info.sigma, info.n_eff, info.resampled, info.criteria["d_opt"])

    keys = jax.random.split(k_steps, increments.shape[0])
    return jax.lax.scan(body, state, (keys, increments, ranges[1:]))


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
        dead-reckoned trajectory plus ``margin`` metres, and ``n_beams`` by the log's.
      seed: PRNG seed of the filter.
    """

    config = config or SLAMConfig()
    ranges = np.asarray(ranges, np.float32)
    increments = np.asarray(increments, np.float64)
    dr = metrics.dead_reckoning(np.asarray(start, np.float64), increments)
    shape, origin = grid_for_trajectory(dr, margin, config.resolution)
    config = dataclasses.replace(config, map_shape=shape, n_beams=ranges.shape[1])
    args = (
        jax.random.key(seed),
        jnp.asarray(start, jnp.float32),
        jnp.asarray(origin),
        jnp.asarray(increments, jnp.float32),
        jnp.asarray(ranges),
        jnp.asarray(beam_angles, jnp.float32),
        params,
    )
    t0 = time.perf_counter()
    compiled = run_filter_scan.lower(*args, config=config).compile()
    t1 = time.perf_counter()
    state, (mu, sigma, n_eff, resampled, d_opt) = jax.block_until_ready(compiled(*args))
    t2 = time.perf_counter()
    start_row = np.asarray(start, np.float64)[None]
    return LogResult(
        mu=np.concatenate([start_row, np.asarray(mu, np.float64)]),
        sigma=np.concatenate([np.zeros((1, 3, 3)), np.asarray(sigma, np.float64)]),
        n_eff=np.concatenate([[config.n_particles], np.asarray(n_eff, np.float64)]),
        resampled=np.concatenate([[False], np.asarray(resampled)]),
        d_opt=np.concatenate([[0.0], np.asarray(d_opt, np.float64)]),
        dead_reckoning=dr,
        state=state,
        seconds=t2 - t1,
        compile_seconds=t1 - t0,
    )


def best_particle(state: FilterState) -> int:
    """Index of the particle with the largest log-weight."""
    return int(np.argmax(np.asarray(state.log_weights)))


def run_carmen_log(
    log_path,
    out_dir=None,
    *,
    config: SLAMConfig | None = None,
    params: SLAMParams | None = None,
    odom_noise=None,
    noise_seed: int = 0,
    seed: int = 0,
    usable_range: float = 30.0,
    resample_threshold: float = 0.5,
    fov: float | None = None,
    max_scans: int | None = None,
    margin: float = 10.0,
    return_result: bool = False,
):
    """Read a CARMEN log, (optionally) corrupt its odometry, run the filter, write the results.

    Args:
      log_path: a CARMEN log (plain or .gz).
      out_dir: where to write ``trajectory.tum`` (one line per scan, the scan's own
        timestamp) and ``map.yaml`` + ``map.pgm`` (the best particle's grid); None writes
        nothing (``experiments.slam_log`` adds ``map.png``: :mod:`activeslam.viz.maps`).
      config: shapes (``n_beams`` and ``map_shape`` are set from the log).
      params: filter constants; default ``params_for_log`` (no-return at the log's
        largest reading, ``usable_range``, ``resample_threshold``).
      odom_noise: None (use the log's odometry) or the noise of ``corrupt_odometry``.
      noise_seed: seed of the odometry corruption; seed: the filter's seed.
      fov: the laser's field of view (rad); None: from the log (``CarmenLog.beam_angles``).
      max_scans: use only the first scans.
    Returns:
      a summary: scans, beams, map shape, seconds, scans_per_s, resamples, and the ATE
      (rmse, max, rot_rmse) of the filter and of dead reckoning against the logged poses;
      with ``return_result`` also ``(summary, LogResult, logged poses)``.
    """
    log = read_carmen(log_path)
    ranges, poses, odometry, stamps = log.ranges, log.poses, log.odometry, log.timestamps
    if max_scans:
        ranges, poses, odometry, stamps = ranges[:max_scans], poses[:max_scans], odometry[:max_scans], stamps[:max_scans]
    increments = metrics.relative_increments(odometry)
    if odom_noise is not None:
        increments = corrupt_odometry(increments, odom_noise, noise_seed)
    params = params or params_for_log(float(log.ranges.max()), usable_range, resample_threshold)
    result = run_filter_on_log(
        ranges, increments, odometry[0], log.beam_angles(fov), params, config, seed=seed, margin=margin
    )
    ate = result.ate(poses)
    shape = tuple(int(s) for s in result.state.counts.shape[1:3])
    resolution = (config or SLAMConfig()).resolution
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
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        best = best_particle(result.state)
        counts = np.asarray(result.state.counts[best])
        origin = np.asarray(result.state.origin)
        io.write_tum(out / "trajectory.tum", stamps, result.mu)
        io.save_slam_map(out / "map.yaml", counts, origin, resolution, float(params.occ_threshold))
    return (summary, result, poses) if return_result else summary
