"""Decision latency of every policy, one environment and batched, beside a DQN forward pass.

The filter states come from the reactive heuristic driving env1 for ``warmup`` decisions with
the filter on (maps as a planner meets them mid-episode). For each policy and batch size B,
``jit(vmap(act))`` over B such states is compiled, then timed ``repeats`` times; the
figure is the median seconds per call divided by nothing (the latency of one batched
decision) and by B (per environment). The DQN row is the forward pass of the paper's
dueling network (one hidden layer of 24) on B scans, the learned agents' decision.
"""

from __future__ import annotations

import time
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.agents.networks import dueling_q_network
from activeslam.policies.base import POLICY_NAMES, make_policy
from activeslam.policies.heuristic import reactive_action
from activeslam.task.env import ActiveSLAMEnv, TaskConfig


def _states(map_name: str, batch: int, warmup: int, seed: int):
    env = ActiveSLAMEnv(TaskConfig(slam=True))
    params = env.make_params(map_name)
    keys = jax.random.split(jax.random.key(seed), batch)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)

    def body(carry, k):
        obs, state = carry
        action = jax.vmap(reactive_action)(obs)
        obs, state, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(jax.random.split(k, batch), state, action, params)
        return (obs, state), None

    (obs, state), _ = jax.jit(lambda c: jax.lax.scan(body, c, jax.random.split(jax.random.key(seed + 1), warmup)))(
        (obs, state))
    return obs, state.slam


def _median_time(fn, args, repeats: int) -> float:
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def benchmark_policies(sizes: Sequence[int] = (1, 64), map_name: str = "env1", warmup: int = 60, repeats: int = 20,
                       seed: int = 0, policies: Sequence[str] = POLICY_NAMES) -> list[dict]:
    """Rows ``{policy, batch, latency_ms, per_env_ms, compile_s}`` (see the module docstring)."""
    rows = []
    for b in sizes:
        obs, filt = _states(map_name, b, warmup, seed)
        keys = jax.random.split(jax.random.key(seed + 2), b)
        for name in policies:
            policy = make_policy(name)
            memory = jax.vmap(lambda _: policy.init())(jnp.arange(b))
            fn = jax.jit(jax.vmap(policy.act))
            t0 = time.perf_counter()
            compiled = fn.lower(memory, obs, filt, keys).compile()
            compile_s = time.perf_counter() - t0
            t = _median_time(compiled, (memory, obs, filt, keys), repeats)
            rows.append({"policy": name, "batch": b, "latency_ms": 1e3 * t, "per_env_ms": 1e3 * t / b,
                         "compile_s": compile_s})
        net = dueling_q_network(3)
        net_params = net.init(jax.random.key(0), obs[:1])
        forward = jax.jit(lambda p, o: jnp.argmax(net.apply(p, o), -1))
        t0 = time.perf_counter()
        compiled = forward.lower(net_params, obs).compile()
        compile_s = time.perf_counter() - t0
        t = _median_time(compiled, (net_params, obs), repeats)
        rows.append({"policy": "D3QN forward", "batch": b, "latency_ms": 1e3 * t, "per_env_ms": 1e3 * t / b,
                     "compile_s": compile_s})
    return rows
