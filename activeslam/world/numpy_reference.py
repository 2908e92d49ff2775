"""A plain NumPy implementation of the world, one environment at a time.

It serves two purposes: the reference the JAX world is tested against (exact
Amanatides-Woo grid traversal, closed-form arcs), and the baseline that
``python -m experiments.benchmark env`` measures the vectorised world against.
It follows the same conventions as :mod:`activeslam.world.maps`.
"""

from __future__ import annotations

import math

import numpy as np

from activeslam.world.sensors import beam_angles


def grid_traversal_ranges(
    occupancy: np.ndarray,
    origin: tuple[float, float],
    resolution: float,
    x: float,
    y: float,
    angles: np.ndarray | None,
    max_range: float,
    directions: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Exact range to the first occupied cell along each ray (Amanatides & Woo 1987).

    Vectorised over rays; marches cell by cell, so it is exact and slow.

    Args:
      occupancy: bool[H, W] (row 0 at the bottom).
      origin: world (x, y) of the lower-left corner of cell [0, 0] (m).
      resolution: cell size (m).
      x, y: ray origin (m).
      angles: f64[n] world-frame directions (rad), or None when ``directions`` is given.
      max_range: range reported for no return (m).
      directions: optional (dx, dy) unit vectors instead of angles, to trace exactly the
        rays another implementation traces (a ray along a grid line depends on the sign
        of a cosine that is 6e-17 in float64 and -4e-8 in float32).
    Returns:
      f64[n] ranges (m).
    """
    occ = np.asarray(occupancy, bool)
    h, w = occ.shape
    if directions is None:
        angles = np.asarray(angles, np.float64)
        dx, dy = np.cos(angles), np.sin(angles)
    else:
        dx, dy = (np.asarray(d, np.float64) for d in directions)
    n = dx.shape[0]
    px = (x - origin[0]) / resolution
    py = (y - origin[1]) / resolution
    ix = np.full(n, math.floor(px), np.int64)
    iy = np.full(n, math.floor(py), np.int64)
    step_x = np.where(dx > 0, 1, -1)
    step_y = np.where(dy > 0, 1, -1)
    with np.errstate(divide="ignore"):
        inv_dx = np.where(dx != 0, 1.0 / np.abs(dx), np.inf)
        inv_dy = np.where(dy != 0, 1.0 / np.abs(dy), np.inf)
    next_x = np.where(dx > 0, ix + 1 - px, px - ix) * inv_dx
    next_y = np.where(dy > 0, iy + 1 - py, py - iy) * inv_dy
    t = np.zeros(n)
    max_t = max_range / resolution
    active = np.ones(n, bool)
    result = np.full(n, max_range)
    inside0 = (0 <= ix) & (ix < w) & (0 <= iy) & (iy < h)
    start_hit = inside0 & occ[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)]
    result[start_hit] = 0.0
    active &= ~start_hit
    while active.any():
        go_x = next_x < next_y
        t = np.where(active, np.where(go_x, next_x, next_y), t)
        ix = np.where(active & go_x, ix + step_x, ix)
        iy = np.where(active & ~go_x, iy + step_y, iy)
        next_x = np.where(active & go_x, next_x + inv_dx, next_x)
        next_y = np.where(active & ~go_x, next_y + inv_dy, next_y)
        inside = (0 <= ix) & (ix < w) & (0 <= iy) & (iy < h)
        beyond = t >= max_t
        active &= inside & ~beyond
        hit = active & occ[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)]
        result[hit] = t[hit] * resolution
        active &= ~hit
    return np.minimum(result, max_range)


def unicycle_arc(pose: np.ndarray, v: float, omega: float, dt: float) -> np.ndarray:
    """Closed-form unicycle motion for ``dt`` seconds at constant (v, omega)."""
    x, y, th = pose
    if abs(omega) < 1e-9:
        return np.array([x + v * dt * math.cos(th), y + v * dt * math.sin(th), th])
    th1 = th + omega * dt
    r = v / omega
    return np.array([x + r * (math.sin(th1) - math.sin(th)), y - r * (math.cos(th1) - math.cos(th)), th1])


class NumpyWorld:
    """One environment of the world in NumPy: exact ranges, arcs, collision on substeps.

    Mirrors :class:`activeslam.world.env.ActiveSLAMEnv` with coverage off (lidar noise,
    rounding, clipping, R_F reward, collision at ``collision_radius``).
    """

    ACTIONS = ((0.3, 0.0), (0.05, 0.3), (0.05, -0.3))

    def __init__(self, grid, n_beams=100, fov=math.pi, min_range=0.1, max_range=10.0, noise_std=0.01,
                 n_substeps=10, action_time=1.0, collision_radius=0.2, seed=0):
        from activeslam.world.maps import bilinear

        self.grid = grid
        self._bilinear = bilinear
        self.vdist = grid.vertex_distance()
        self.beam_angles = beam_angles(n_beams, fov, xp=np)
        self.min_range, self.max_range, self.noise_std = min_range, max_range, noise_std
        self.n_substeps, self.action_time, self.collision_radius = n_substeps, action_time, collision_radius
        self.rng = np.random.default_rng(seed)
        self.reset()

    def _observe(self):
        ranges = grid_traversal_ranges(self.grid.occupancy, self.grid.origin, self.grid.resolution,
                                       self.pose[0], self.pose[1], self.pose[2] + self.beam_angles, self.max_range)
        noisy = ranges + self.noise_std * self.rng.standard_normal(ranges.shape)
        return np.clip(np.round(noisy, 2), self.min_range, self.max_range).astype(np.float32)

    def reset(self):
        self.pose = np.array(self.grid.start_pose, np.float64)
        self.t = 0
        return self._observe()

    def step(self, action: int):
        v, omega = self.ACTIONS[action]
        dt = self.action_time / self.n_substeps
        collision = False
        for _ in range(self.n_substeps):
            self.pose = unicycle_arc(self.pose, v, omega, dt)
            if self._bilinear(self.vdist, self.grid.origin, self.grid.resolution, *self.pose[:2]) < self.collision_radius:
                collision = True
                break
        self.t += 1
        reward = -100.0 if collision else (1.0 if omega == 0 else -0.05)
        obs = self._observe()
        return obs, reward, collision, self.t >= 500
