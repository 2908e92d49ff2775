"""The lidar and the odometry the SLAM sees.

Lidar (paper Sec. 3.1): ``n_beams`` rays evenly over the front field of view, ranges
clipped to [min_range, max_range], additive Gaussian noise, rounded to
``range_resolution`` (two-digit decimal precision: 0.01 m). A beam with no return reads
exactly ``max_range`` (no noise is added to it).

Odometry: the robot's true motion over one decision, expressed in the frame of the pose
it started from, ``u = (dx, dy, dtheta)``, corrupted by noise whose standard deviation
grows with the motion (in the style of Thrun et al.'s odometry model and gmapping's
srr/srt/str/stt)::

    d = |(dx, dy)|
    sigma_trans = trans_per_m * d + trans_per_rad * |dtheta|      (metres)
    sigma_rot   = rot_per_rad * |dtheta| + rot_per_m * d          (radians)
    dx' = dx + sigma_trans * n1,  dy' = dy + sigma_trans * n2
    dtheta' = dtheta + sigma_rot * n3 + yaw_bias_per_m * d

with n1, n2, n3 standard normal. Defaults (``EnvParams``): trans_per_m 0.05 m/m,
trans_per_rad 0.01 m/rad, rot_per_rad 0.05 rad/rad, rot_per_m 0.02 rad/m, no yaw bias.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp


def beam_angles(n_beams: int, fov: float = math.pi, xp=jnp):
    """f32[n_beams] beam angles relative to the heading (rad), evenly over [-fov/2, fov/2],
    right to left (the paper's lidar: 100 beams over the front 180 degrees).

    The one definition of the beam layout: the ray caster, the filter, the viewer, the
    NumPy reference and the CARMEN reader all take their angles from here. ``xp=numpy``
    gives the same layout in float64 (for drawing and for the NumPy references)."""
    return xp.linspace(-fov / 2, fov / 2, n_beams)


def lidar_reading(
    key: jax.Array,
    true_ranges: jnp.ndarray,
    noise_std: jnp.ndarray,
    min_range: jnp.ndarray,
    max_range: jnp.ndarray,
    range_resolution: jnp.ndarray,
) -> jnp.ndarray:
    """Noisy, rounded, clipped ranges from noise-free ones.

    Args:
      key: PRNG key.
      true_ranges: f32[n_beams] noise-free ranges (m), ``max_range`` for no return.
      noise_std: Gaussian noise (m). min_range, max_range (m). range_resolution (m).
    Returns:
      f32[n_beams] ranges (m) as the sensor reports them.
    """
    noisy = true_ranges + noise_std * jax.random.normal(key, true_ranges.shape, true_ranges.dtype)
    rounded = jnp.round(noisy / range_resolution) * range_resolution
    reading = jnp.clip(rounded, min_range, max_range)
    return jnp.where(true_ranges >= max_range, max_range, reading)


def noisy_odometry(key: jax.Array, true_delta: jnp.ndarray, noise: jnp.ndarray) -> jnp.ndarray:
    """Corrupt a true motion increment (see the module docstring for the model).

    Args:
      key: PRNG key.
      true_delta: f32[3] (dx, dy, dtheta) in the start frame (m, m, rad).
      noise: f32[5] (trans_per_m, trans_per_rad, rot_per_rad, rot_per_m, yaw_bias_per_m).
    Returns:
      f32[3] the odometry increment.
    """
    d = jnp.hypot(true_delta[0], true_delta[1])
    a = jnp.abs(true_delta[2])
    sigma_t = noise[0] * d + noise[1] * a
    sigma_r = noise[2] * a + noise[3] * d
    n = jax.random.normal(key, (3,), true_delta.dtype)
    return true_delta + jnp.stack([sigma_t * n[0], sigma_t * n[1], sigma_r * n[2] + noise[4] * d])
