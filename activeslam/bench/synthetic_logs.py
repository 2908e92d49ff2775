"""Simulated drives for the filter, and CARMEN logs made from them.

A drive runs the world (``activeslam.world``) under the reactive heuristic
(``activeslam.policies.heuristic.reactive_action``) and records, per decision, the scan,
the true pose, the noisy odometry increment and the dead-reckoned pose. The first record
is the reset's scan at the start pose. ``write_drive_log`` stores a drive as a CARMEN log
(FLASER ``x y theta`` = the true pose, ``odom_*`` = the dead-reckoned pose) so that the
log pipeline can be tested without the real logs.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.policies.heuristic import reactive_action
from activeslam.slam.carmen import write_carmen
from activeslam.world.env import WorldEnv


@dataclasses.dataclass(frozen=True)
class Drive:
    """One recorded drive (host arrays).

    Attributes:
      ranges: f32[T + 1, n_beams] scans (the first at the start pose).
      poses: f64[T + 1, 3] true poses.
      odom_poses: f64[T + 1, 3] dead-reckoned poses (the environment's odometry).
      increments: f64[T, 3] odometry increments (``WorldInfo.odom_delta``).
      collided: bool[] whether the drive ended in a collision (then shorter than asked).
      beam_angles: f32[n_beams] (rad).
      action_time: seconds per decision (the log's time step).
    """

    ranges: np.ndarray
    poses: np.ndarray
    odom_poses: np.ndarray
    increments: np.ndarray
    collided: bool
    beam_angles: np.ndarray
    action_time: float


@functools.partial(jax.jit, static_argnames=("env", "n_steps"))
def _drive(key, params, env, n_steps):
    k_reset, k_steps = jax.random.split(key)
    obs, state = env.reset(k_reset, params)

    def body(carry, k):
        obs, state, alive = carry
        obs, state, info = env.step(k, state, reactive_action(obs), params)
        alive_after = alive & ~info.collision
        return (obs, state, alive_after), (obs, info.pose, info.odom_pose, info.odom_delta, alive_after)

    _, out = jax.lax.scan(body, (obs, state, jnp.ones((), bool)), jax.random.split(k_steps, n_steps))
    return obs, state.pose, out


def simulate_drive(key: jax.Array, n_steps: int = 500, map_name: str = "env1", env=None, **param_overrides) -> Drive:
    """Drive ``n_steps`` decisions under the reactive heuristic and record them.

    Args:
      key: PRNG key (lidar and odometry noise).
      n_steps: decisions.
      map_name: a built-in map or map file.
      env: a :class:`~activeslam.world.env.WorldEnv` (default: one without coverage tracking).
      param_overrides: ``EnvParams`` fields (e.g. ``odom_noise``).
    """
    env = env or WorldEnv(coverage=False)
    params = env.make_params(map_name, **param_overrides)
    obs0, _, (obs, pose, odom_pose, delta, alive) = _drive(key, params, env, n_steps)
    alive = np.asarray(alive)
    n = int(alive.sum()) if not alive.all() else n_steps
    start = np.asarray(params.map.start_pose, np.float64)[None]
    return Drive(
        ranges=np.concatenate([np.asarray(obs0)[None], np.asarray(obs)[:n]]).astype(np.float32),
        poses=np.concatenate([start, np.asarray(pose, np.float64)[:n]]),
        odom_poses=np.concatenate([start, np.asarray(odom_pose, np.float64)[:n]]),
        increments=np.asarray(delta, np.float64)[:n],
        collided=not bool(alive.all()),
        beam_angles=np.asarray(env.beam_angles, np.float32),
        action_time=float(params.action_time),
    )


def write_drive_log(path: str | Path, drive: Drive) -> Path:
    """Write a drive as a CARMEN log (ODOM + FLASER per scan, 1 decision = ``action_time`` s).

    The beam geometry goes into ``laser_front_laser_fov`` / ``_resolution`` PARAM lines
    (degrees), which ``CarmenLog.beam_angles`` reads back.
    """
    t = np.arange(len(drive.ranges)) * drive.action_time
    a = np.asarray(drive.beam_angles, np.float64)
    fov, step = math.degrees(a[-1] - a[0]), math.degrees((a[-1] - a[0]) / (len(a) - 1))
    extra = [
        f"PARAM laser_front_laser_fov {fov:.9f} activeslam 0",
        f"PARAM laser_front_laser_resolution {step:.9f} activeslam 0",
    ]
    return write_carmen(path, drive.ranges, drive.poses, drive.odom_poses, t, extra=extra)
