"""SLAM env-steps/s: the world and the particle filter stepped together, vmapped.

``benchmark_slam`` is what ``python -m experiments.benchmark slam`` prints: one env-step
is one decision of one environment (the world's step with its 100-beam scan and noisy
odometry, the reactive heuristic's action) plus one full filter step (motion model,
hill-climbing scan matcher with its whole iteration budget on every particle, weights,
resampling when due, posterior Σ and criteria, map update).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp

from activeslam.bench.world import best_time
from activeslam.policies.heuristic import reactive_action
from activeslam.slam.filter import filter_step, reset_filter
from activeslam.slam.host import grid_for_map, params_for_lidar
from activeslam.slam.types import SLAMConfig, SLAMParams
from activeslam.world.env import WorldEnv


def benchmark_slam(
    n_envs_list=(1, 16, 256),
    map_name: str = "env1",
    steps: int = 20,
    repeats: int = 3,
    config: SLAMConfig | None = None,
    params: SLAMParams | None = None,
) -> list[dict]:
    """Time ``steps`` decisions of N environments, each with its own filter, in one jit.

    Each timed call is one jitted ``lax.scan`` over ``steps`` decisions of
    ``vmap(env.step)`` and ``vmap(filter_step)`` (the filter states donated, so the maps
    are updated in place); the best of ``repeats`` calls is kept (the machine may be
    shared). Compile time is measured separately (lower + compile).

    Args:
      n_envs_list: batch sizes N.
      map_name: the world map.
      steps: decisions per timed call.
      config: filter shapes (default: 5 particles, the world's beams, a 0.05 m grid
        covering the map plus 0.5 m); params: filter constants (gmapping's).
    Returns:
      rows with keys n_envs, particles, beams, resolution, matcher_iters, map_shape,
      compile_s, steps_per_s.
    """
    env = WorldEnv(coverage=False)
    env_params = env.make_params(map_name)
    m = env_params.map
    shape, origin = grid_for_map(m.occupancy.shape, m.origin, m.resolution)
    config = config or SLAMConfig(n_beams=env.config.n_beams, map_shape=shape)
    params = params or params_for_lidar(env_params.lidar_max_range)
    angles = env.beam_angles
    rows = []
    for n in n_envs_list:
        env_step = jax.vmap(env.step, in_axes=(0, 0, 0, None))
        slam_step = jax.vmap(filter_step, in_axes=(0, 0, 0, 0, None, None, None))

        def start(key, n=n):
            k_env, k_slam = jax.random.split(key)
            obs, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_env, n), env_params)
            filters = jax.vmap(lambda k, o: reset_filter(k, config, params, m.start_pose, origin, o, angles))(
                jax.random.split(k_slam, n), obs
            )
            return obs, states, filters

        def rollout(key, obs, states, filters, n=n, env_step=env_step, slam_step=slam_step):
            def body(carry, k):
                obs, states, filters, acc = carry
                k_env, k_slam = jax.random.split(k)
                actions = jax.vmap(reactive_action)(obs)
                obs, states, info = env_step(jax.random.split(k_env, n), states, actions, env_params)
                filters, slam_info = slam_step(jax.random.split(k_slam, n), filters, info.odom_delta, obs, angles, params, config)
                return (obs, states, filters, acc + slam_info.criteria["d_opt"].sum()), None

            (obs, states, filters, acc), _ = jax.lax.scan(body, (obs, states, filters, jnp.zeros(())), jax.random.split(key, steps))
            return obs, states, filters, acc

        obs, states, filters = jax.jit(start)(jax.random.key(0))
        run = jax.jit(rollout, donate_argnums=(1, 2, 3))
        t0 = time.perf_counter()
        compiled = run.lower(jax.random.key(1), obs, states, filters).compile()
        compile_s = time.perf_counter() - t0
        carry = [obs, states, filters]

        def call():
            out = compiled(jax.random.key(2), *carry)
            carry[:] = out[:3]
            return out[3]

        call()  # warm-up
        seconds = best_time(call, repeats)
        rows.append(
            {
                "n_envs": n,
                "particles": config.n_particles,
                "beams": config.n_beams,
                "resolution": config.resolution,
                "matcher_iters": config.matcher_iters,
                "map_shape": config.map_shape,
                "compile_s": compile_s,
                "steps_per_s": n * steps / seconds,
            }
        )
    return rows


__all__ = ["benchmark_slam"]
