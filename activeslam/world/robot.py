"""Unicycle (differential-drive) kinematics, integrated exactly, and collision checks.

The robot state is a pose (x, y, theta) in metres and radians. One decision applies an
action (v, omega) for ``action_time`` seconds (paper Table 2: t_a = 0.1 s at Gazebo's
real-time factor 10, i.e. 1.0 s of simulated time). The motion is the exact arc of a
unicycle at constant (v, omega); it is evaluated at ``n_substeps`` points so that the
clearance can be checked along the path (collision when the centre comes closer than
``collision_radius`` to an obstacle at any of them).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from activeslam.world.maps import MapData
from activeslam.world.raycast import obstacle_distance

# The paper's actions (Sec. 3.1): forward, turn left, turn right, as (v m/s, omega rad/s).
PAPER_ACTIONS = ((0.3, 0.0), (0.05, 0.3), (0.05, -0.3))


def unicycle_arc(pose: jnp.ndarray, v: jnp.ndarray, omega: jnp.ndarray, dt: jnp.ndarray) -> jnp.ndarray:
    """Exact unicycle motion for ``dt`` seconds at constant (v, omega).

    The displacement in the start frame is the chord of the arc,
    ``v dt (sin(w dt) / (w dt), (1 - cos(w dt)) / (w dt))``, written with series
    expansions near ``omega = 0`` so that the straight line is its exact limit.

    Args:
      pose: f32[3] (x, y, theta).
      v: linear velocity (m/s); omega: angular velocity (rad/s); dt: duration (s).
    Returns:
      f32[3] the pose after ``dt`` (theta not wrapped).
    """
    phi = omega * dt
    small = jnp.abs(phi) < 1e-3
    phi_safe = jnp.where(small, 1.0, phi)
    # sin(phi)/phi and (1 - cos(phi))/phi, with Taylor series for small phi.
    s = jnp.where(small, 1.0 - phi**2 / 6.0, jnp.sin(phi_safe) / phi_safe)
    c = jnp.where(small, phi / 2.0 - phi**3 / 24.0, (1.0 - jnp.cos(phi_safe)) / phi_safe)
    dist = v * dt
    lx, ly = dist * s, dist * c
    th = pose[2]
    ct, st = jnp.cos(th), jnp.sin(th)
    return jnp.stack([pose[0] + ct * lx - st * ly, pose[1] + st * lx + ct * ly, th + phi])


def integrate_action(
    pose: jnp.ndarray, v: jnp.ndarray, omega: jnp.ndarray, duration: jnp.ndarray, n_substeps: int
) -> jnp.ndarray:
    """Poses at the end of each of ``n_substeps`` equal substeps of one decision.

    Each substep pose is computed in closed form from the start pose (no accumulation of
    integration error), so the last one is the exact arc for the whole ``duration``.

    Returns:
      f32[n_substeps, 3].
    """
    fractions = jnp.arange(1, n_substeps + 1, dtype=pose.dtype) / n_substeps
    return jax.vmap(lambda f: unicycle_arc(pose, v, omega, duration * f))(fractions)


def path_collision(map_data: MapData, path: jnp.ndarray, radius: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """First substep at which the robot centre is closer than ``radius`` to an obstacle.

    Args:
      map_data: one map.
      path: f32[n_substeps, 3] poses along the motion.
      radius: collision clearance (m), 0.2 in the paper.
    Returns:
      (collided: bool[], index: i32[]) where index is the first colliding substep, or the
      last substep when there is no collision.
    """
    d = obstacle_distance(map_data, path[:, :2])
    hits = d < radius
    collided = hits.any()
    index = jnp.where(collided, jnp.argmax(hits), path.shape[0] - 1)
    return collided, index
