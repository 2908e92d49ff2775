"""A reactive lidar heuristic: drive forward while the front is clear, else turn to the freer side.

It is the "reasonable policy" the paper initialises its networks with (Sec. 3.3), the
README's default job until a learner is trained, and a baseline.
"""

from __future__ import annotations

import jax.numpy as jnp


def reactive_action(ranges: jnp.ndarray, front_clearance: float = 0.9, front_width: float = 0.35) -> jnp.ndarray:
    """Action index of the paper's set (0 forward, 1 turn left, 2 turn right).

    Args:
      ranges: f32[n_beams] lidar ranges (m), beams evenly from -90 to +90 degrees (right
        to left).
      front_clearance: the robot goes forward while every beam in the front sector reads
        more than this (m).
      front_width: half-width of the front sector as a fraction of the beams' half-span
        (0.35 of 90 degrees, about +-31 degrees).
    Returns:
      i32[] the action; vmap it over a batch of scans.
    """
    n = ranges.shape[-1]
    centre = (n - 1) / 2
    offset = jnp.abs(jnp.arange(n) - centre) / centre
    front = jnp.where(offset <= front_width, ranges, jnp.inf).min(-1)
    right = ranges[..., : n // 2].mean(-1)
    left = ranges[..., n - n // 2 :].mean(-1)
    turn = jnp.where(left >= right, 1, 2)
    return jnp.where(front > front_clearance, 0, turn).astype(jnp.int32)
