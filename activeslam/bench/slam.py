"""SLAM env-steps/s: the world and the particle filter stepped together, vmapped.

``benchmark_slam`` is what ``python -m experiments.benchmark slam`` prints: one env-step
is one decision of one environment (the world's step with its 100-beam scan and noisy
odometry, the reactive heuristic's action) plus one filter step: the motion model, Σ and
the criteria at every decision, and, at the decisions the update schedule makes updates
(every 1 m or 0.5 rad of odometry), the hill-climbing scan matcher with its whole
iteration budget on every particle, weights, resampling when due and the map update.
``benchmark_slam_training`` times the D3QN trainer on R_aug (the filter in every env).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp

from activeslam.agents.dqn import DQN, dqn_config
from activeslam.agents.trainer import TrainConfig, Trainer
from activeslam.bench.world import best_time
from activeslam.policies.heuristic import reactive_action
from activeslam.slam.filter import filter_step, reset_filter
from activeslam.slam.host import grid_for_map, params_for_lidar
from activeslam.slam.types import SLAMConfig, SLAMParams
from activeslam.task import ActiveSLAMEnv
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


def benchmark_slam_training(seeds: int = 5, map_name: str = "env2", steps: int = 200, repeats: int = 2,
                            agent: str = "d3qn", slam: bool = True, **filter_overrides) -> dict:
    """Training env-steps/s of ``seeds`` D3QN runs vmapped in one program, one env each, on
    R_aug (Eq. 12: the filter in every env), after a first chunk that compiles and fills
    the replay: the paper's D3QN‡ setting (random init: the throughput does not depend on it).
    With ``slam=False`` the same runs train on R_F (Eq. 11) without the filter: the learner's
    and the world's share of the time, the ceiling of training with the filter.

    Returns:
      ``{"seeds", "map", "steps", "slam", "compile_s", "env_steps_per_s"}``.
    """
    env = ActiveSLAMEnv(slam=slam, reward="aug" if slam else "extrinsic", coverage=False)
    params = env.make_params(map_name, **filter_overrides)
    cfg = dqn_config(agent, init="random")
    cfg = dqn_config(agent, init="random", learning_starts=cfg.batch_size)
    learner = DQN(cfg, env.num_actions, input_scale=1.0 / float(params.lidar_max_range))
    trainer = Trainer(env, params, learner, TrainConfig(episodes=2**30, num_envs=1, chunk_steps=steps))
    runs, _ = trainer.init(jax.random.split(jax.random.key(0), seeds))
    t = time.perf_counter()
    runs, _ = trainer.run_chunk(runs)
    jax.block_until_ready(runs)
    compile_s = time.perf_counter() - t
    state = {"runs": runs}

    def chunk():
        state["runs"], logs = trainer.run_chunk(state["runs"])
        return logs.loss

    seconds = best_time(chunk, repeats)
    return {"seeds": seeds, "map": map_name, "steps": steps, "slam": slam, "compile_s": compile_s,
            "env_steps_per_s": seeds * steps / seconds}


__all__ = ["benchmark_slam", "benchmark_slam_training"]
