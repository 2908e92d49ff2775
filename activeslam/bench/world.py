"""Timing helpers behind ``python -m experiments.benchmark``: each returns table rows.

Timings are wall-clock on whatever machine runs them: every figure in docs/BENCHMARKS.md
comes from these functions and carries the machine description of :func:`machine_info`.
"""

from __future__ import annotations

import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np


def best_time(fn: Callable[[], object], repeats: int) -> float:
    """Best wall-clock seconds of ``repeats`` calls of ``fn`` (its result awaited)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def benchmark_env(
    map_name: str = "env1",
    sizes: tuple[int, ...] = (1, 64, 1024, 4096),
    coverage_sizes: tuple[int, ...] = (1, 64, 1024, 4096),
    steps: int = 50,
    coverage_steps: int = 10,
    repeats: int = 3,
    numpy_steps: int = 300,
) -> list[dict]:
    """Env-steps/s of the vectorised world against the NumPy single-environment world.

    Each timed call runs ``steps`` (``coverage_steps`` with coverage on) decisions of ``N``
    environments in one jitted ``lax.scan`` (random actions, auto-reset, the observations consumed so nothing is
    optimised away). Compile time is measured separately (lower + compile).

    Returns:
      rows with keys impl, coverage, n_envs, compile_s, steps_per_s.
    """
    from activeslam.autoreset import auto_reset
    from activeslam.task.env import ActiveSLAMEnv
    from activeslam.world.builtin import builtin_map
    from activeslam.world.numpy_reference import NumpyWorld

    rows = []
    for coverage, ns in ((False, sizes), (True, coverage_sizes)):
        env = auto_reset(ActiveSLAMEnv(coverage=coverage))
        params = env.make_params(map_name)
        t_steps = coverage_steps if coverage else steps
        for n in ns:
            step = jax.vmap(env.step, in_axes=(0, 0, 0, None))

            def rollout(key, states, n=n, step=step, t_steps=t_steps):
                def body(carry, k):
                    states, acc = carry
                    k_act, k_env = jax.random.split(k)
                    actions = jax.random.randint(k_act, (n,), 0, 3)
                    obs, states, reward, _, _, _ = step(jax.random.split(k_env, n), states, actions, params)
                    return (states, acc + obs.sum() + reward.sum()), None

                (states, acc), _ = jax.lax.scan(body, (states, jnp.zeros(())), jax.random.split(key, t_steps))
                return states, acc

            _, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), n), params)
            t0 = time.perf_counter()
            compiled = jax.jit(rollout).lower(jax.random.key(1), states).compile()
            compile_s = time.perf_counter() - t0
            jax.block_until_ready(compiled(jax.random.key(2), states))  # warm-up
            t = best_time(lambda: compiled(jax.random.key(3), states), repeats)
            rows.append(dict(impl="jax", coverage=coverage, n_envs=n, compile_s=compile_s, steps_per_s=n * t_steps / t))

    world = NumpyWorld(builtin_map(map_name), seed=0)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(numpy_steps):
        _, _, terminated, truncated = world.step(int(rng.integers(3)))
        if terminated or truncated:
            world.reset()
    rows.append(
        dict(impl="numpy", coverage=False, n_envs=1, compile_s=0.0, steps_per_s=numpy_steps / (time.perf_counter() - t0))
    )
    return rows


def raycast_accuracy(n_poses: int = 300, seed: int = 3) -> list[dict]:
    """Accuracy of the JAX ray caster on every built-in world (noise-free, 100 beams, 10 m).

    Poses are uniform over the free space reachable from the start with at least 0.2 m
    clearance. Two references: the exact cell-by-cell traversal of the same grid (NumPy),
    and exact ray casting on the true wall geometry (rectangles and circles), whose gap
    to the grid traversal is the 5 cm raster's own error.

    Returns:
      rows with keys map, grid_2cm, grid_5cm, walls_median_m, walls_5cm, raster_walls_5cm,
      lattice_walls_5cm (the raster limit without face alignment).
    """
    import math

    from activeslam.world.builtin import BUILTIN_NAMES, builtin_map, builtin_walls
    from activeslam.world.geometry import rasterize, ray_cast_walls
    from activeslam.world.maps import bilinear, to_map_data
    from activeslam.world.numpy_reference import grid_traversal_ranges
    from activeslam.world.raycast import beam_directions, cast_scan
    from activeslam.world.sensors import beam_angles

    beams = beam_angles(100, xp=np)
    cos, sin = beam_directions(100, math.pi)
    rows = []
    for name in BUILTIN_NAMES:
        grid = builtin_map(name)
        rng = np.random.default_rng(seed)
        reach, vd = grid.reachable(), grid.vertex_distance()
        xmin, xmax, ymin, ymax = grid.extent
        poses = []
        while len(poses) < n_poses:
            x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
            i, j = grid.world_to_cell(x, y)
            if reach[i, j] and bilinear(vd, grid.origin, grid.resolution, x, y) >= 0.2:
                poses.append((x, y, rng.uniform(-math.pi, math.pi)))
        poses = np.asarray(poses)
        md = to_map_data(grid)
        ours = np.asarray(jax.jit(jax.vmap(lambda p: cast_scan(md, p, cos, sin, 10.0)))(jnp.asarray(poses, jnp.float32)))
        ref = np.stack(
            [grid_traversal_ranges(grid.occupancy, grid.origin, grid.resolution, x, y, t + beams, 10.0) for x, y, t in poses]
        )
        walls = ray_cast_walls(builtin_walls(name), poses[:, :1], poses[:, 1:2], poses[:, 2:3] + beams[None], 10.0)
        e_grid, e_walls, e_raster = np.abs(ours - ref), np.abs(ours - walls), np.abs(ref - walls)
        # The same world rasterised on the plain lattice (no face alignment), for contrast.
        plain = rasterize(builtin_walls(name), resolution=grid.resolution, margin=0.5, align="lattice")
        ref_plain = np.stack(
            [grid_traversal_ranges(plain.occupancy, plain.origin, plain.resolution, x, y, t + beams, 10.0) for x, y, t in poses]
        )
        rows.append(
            dict(
                map=name,
                grid_2cm=(e_grid <= 0.02).mean(),
                grid_5cm=(e_grid <= 0.05).mean(),
                walls_median_m=float(np.median(e_walls)),
                walls_5cm=(e_walls <= 0.05).mean(),
                raster_walls_5cm=(e_raster <= 0.05).mean(),
                lattice_walls_5cm=(np.abs(ref_plain - walls) <= 0.05).mean(),
            )
        )
    return rows
