"""gmapping's odometry motion model (``MotionModel::drawFromMotion``).

The odometry increment ``u = (dx, dy, dtheta)`` is expressed in the frame of the previous
odometry pose (gmapping's ``absoluteDifference(pnew, pold)``; the environment's
``WorldInfo.odom_delta``). Each particle draws a noisy copy of it and composes it onto its
own pose (``absoluteSum``)::

    sxy = 0.3 srr
    dx'     = dx     + N(0, (srr |dx| + str |dtheta| + sxy |dy|)^2)
    dy'     = dy     + N(0, (srr |dy| + str |dtheta| + sxy |dx|)^2)
    dtheta' = dtheta + N(0, (stt |dtheta| + srt sqrt(dx^2 + dy^2))^2)

This is the code of openslam_gmapping ``motionmodel.cpp`` (whose ``str`` multiplies the
rotation in the translation noise and ``srt`` the translation in the rotation noise,
whatever the ROS documentation says); ROS defaults srr 0.1, srt 0.2, str 0.1, stt 0.2.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from activeslam.se2 import compose, wrap_angle
from activeslam.slam.types import SLAMParams


def motion_noise_std(delta: jnp.ndarray, params: SLAMParams) -> jnp.ndarray:
    """f32[3] standard deviations of the noise on (dx, dy, dtheta) (m, m, rad).

    Args:
      delta: f32[3] odometry increment in the previous pose's frame (m, m, rad).
      params: the motion-model constants srr, srt, str, stt.
    """
    ax, ay, at = jnp.abs(delta[0]), jnp.abs(delta[1]), jnp.abs(delta[2])
    sxy = 0.3 * params.srr
    return jnp.stack(
        [
            params.srr * ax + params.str * at + sxy * ay,
            params.srr * ay + params.str * at + sxy * ax,
            params.stt * at + params.srt * jnp.hypot(delta[0], delta[1]),
        ]
    )


def draw_from_motion(key: jax.Array, poses: jnp.ndarray, delta: jnp.ndarray, params: SLAMParams) -> jnp.ndarray:
    """Sample every particle's new pose from the odometry increment (gmapping).

    Args:
      key: PRNG key.
      poses: f32[P, 3] particle poses (x, y, theta).
      delta: f32[3] odometry increment (dx, dy, dtheta) in the previous pose's frame.
      params: motion-model constants.
    Returns:
      f32[P, 3] new poses, theta wrapped to [-pi, pi).
    """
    std = motion_noise_std(delta, params)
    noise = jax.random.normal(key, poses.shape, poses.dtype) * std
    noisy = delta + noise
    noisy = noisy.at[:, 2].set(wrap_angle(noisy[:, 2]))
    return jax.vmap(compose)(poses, noisy)
