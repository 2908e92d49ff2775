"""Throughput of the fused learner: gradient updates/s and end-to-end env-steps/s.

:func:`benchmark_learner` returns one row per ``N`` (environments per learner, or learners
vmapped side by side), for ``python -m experiments.benchmark learner``. Every timing is the
best of ``repeats`` calls after a compiling (and replay-filling) warm-up call.

Example::

    rows = benchmark_learner([1, 64, 1024], agent="d3qn", mode="envs")
    rows = benchmark_learner([1, 5, 10], agent="d3qn", mode="runs")   # seeds
"""

from __future__ import annotations

import time

import jax
import numpy as np

from activeslam.agents.dqn import DQN, dqn_config
from activeslam.agents.trainer import TrainConfig, Trainer
from activeslam.bench.world import best_time
from activeslam.task.env import ActiveSLAMEnv, TaskConfig


def benchmark_learner(
    ns: list[int],
    *,
    agent: str = "d3qn",
    map: str = "env1",
    mode: str = "envs",
    steps: int = 500,
    updates: int = 500,
    updates_per_step: int = 1,
    repeats: int = 3,
    **agent_overrides,
) -> list[dict]:
    """Time the learner for each ``N`` in ``ns``.

    Args:
      ns: environments per learner (``mode="envs"``) or learners vmapped in one program,
        one env each (``mode="runs"``).
      agent: ``dqn``, ``ddqn`` or ``d3qn`` (paper networks and replay, random init).
      map: the world (coverage off, as in training).
      steps: environment steps per timed chunk (each steps all N envs once).
      updates: updates per timed update-only call.
      updates_per_step: gradient updates per environment step in the end-to-end chunk.
      agent_overrides: any :class:`~activeslam.agents.dqn.DQNConfig` field.
    Returns:
      One dict per N: ``n``, ``mode``, ``agent``, ``updates_per_s`` (gradient updates per
      second, all learners), ``env_steps_per_s`` (end to end: acting, env, replay, updates),
      ``learner_steps_per_s`` (decisions/s of a single learner), ``compile_s`` (the first chunk).
    """
    if mode not in ("envs", "runs"):
        raise ValueError(f"mode must be 'envs' or 'runs', got {mode!r}")
    env = ActiveSLAMEnv(TaskConfig(coverage=False))
    params = env.make_params(map)
    rows = []
    for n in ns:
        n_envs, n_runs = (n, 1) if mode == "envs" else (1, n)
        overrides = dict(init="random", updates_per_step=updates_per_step)
        overrides.update(agent_overrides)
        cfg = dqn_config(agent, **overrides)
        cfg = dqn_config(agent, **dict(overrides, learning_starts=cfg.batch_size,
                                       buffer_size=max(cfg.buffer_size, n_envs)))
        learner = DQN(cfg, env.num_actions, input_scale=1.0 / float(params.lidar_max_range))
        trainer = Trainer(env, params, learner, TrainConfig(episodes=2**30, num_envs=n_envs, chunk_steps=steps))
        runs, _ = trainer.init(jax.random.split(jax.random.key(0), n_runs))
        t = time.perf_counter()
        runs, _ = trainer.run_chunk(runs)  # compiles, fills the replay past learning_starts
        jax.block_until_ready(runs)
        compile_s = time.perf_counter() - t
        state = {"runs": runs}

        def chunk():
            state["runs"], logs = trainer.run_chunk(state["runs"])
            return logs.loss

        chunk_s = best_time(chunk, repeats)
        k = jax.random.key(1)

        def update_only(agent_state):
            def body(s, key):
                s, m = learner.update(s, key, 0.4, np.bool_(True))
                return s, m["loss"]

            # Return the whole state: XLA would drop the updates themselves if only the counter lived.
            return jax.lax.scan(body, agent_state, jax.random.split(k, updates))[0]

        update_fn = jax.jit(jax.vmap(update_only))
        jax.block_until_ready(update_fn(state["runs"].agent))
        update_s = best_time(lambda: update_fn(state["runs"].agent), repeats)
        rows.append({
            "n": n,
            "mode": mode,
            "agent": agent,
            "updates_per_s": n_runs * updates / update_s,
            "env_steps_per_s": n_runs * n_envs * steps / chunk_s,
            "learner_steps_per_s": steps / chunk_s,
            "compile_s": compile_s,
        })
    return rows
