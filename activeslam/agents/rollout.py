"""Greedy episodes of trained learners in lockstep: the one rollout that the trainer's
evaluations and :mod:`activeslam.evaluation` share.

R learners (a leading run axis on their states), N episodes each, on any gymnax-style env;
what is kept of each step is the caller's ``record`` function. Episodes end at
``terminated | truncated`` or after ``max_steps`` decisions; a ``lax.while_loop`` over chunks
of ``chunk_steps`` decisions stops once every episode has ended, so the records do not
depend on ``chunk_steps``.
"""

from __future__ import annotations

import functools
from typing import Any, Callable

import jax
import jax.numpy as jnp


def fold_in_keys(key: jax.Array, n: int) -> jax.Array:
    """Step keys ``fold_in(key, t)``, t < n (what :mod:`activeslam.evaluation` uses)."""
    return jax.vmap(lambda t: jax.random.fold_in(key, t))(jnp.arange(n))


def split_keys(key: jax.Array, n: int) -> jax.Array:
    """Step keys ``split(key, n)`` (what the trainer's evaluations use)."""
    return jax.random.split(key, n)


def greedy_rollout(
    env: Any,
    greedy_action: Callable[[Any, jnp.ndarray], jnp.ndarray],
    agent_states: Any,
    keys: jax.Array,
    params: Any,
    max_steps: int,
    record: Callable[..., Any],
    step_keys: Callable[[jax.Array, int], jax.Array] = fold_in_keys,
    chunk_steps: int = 25,
    on_chunk: Callable[[jnp.ndarray], None] | None = None,
) -> tuple[jnp.ndarray, Any]:
    """Greedy episodes of R agents, N episodes each, in lockstep (pure; jit it).

    Args:
      env: ``reset(key, params)`` and ``step(key, state, action, params) -> (obs, state,
        reward, terminated, truncated, info)`` (static).
      greedy_action: ``(agent_state, obs f32[N, *obs_shape]) -> i32[N]`` (static).
      agent_states: the learners' states, leaves with a leading run axis [R, ...].
      keys: typed PRNG keys [R, N], one per episode: each is split into a reset key and
        the key from which ``step_keys`` draws the episode's step keys.
      params: the env's params (shared by every episode).
      max_steps: decisions per episode at most (static).
      record: ``(action, reward, terminated, truncated, info) -> pytree`` of one
        environment's step (static), e.g. the extrinsic reward and the success flag.
      step_keys: ``(key, max_steps) -> keys[max_steps]`` (static).
      chunk_steps: decisions per ``lax.scan`` chunk between the checks that every
        episode has ended (static).
      on_chunk: called on the host (``jax.debug.callback``) after each chunk with the number
        of decisions made so far (i32[]), e.g. to move a progress bar (static).

    Returns:
      ``(alive bool[R, N, max_steps], records)`` with record leaves [R, N, max_steps, ...];
      ``alive`` is whether the episode was still running *before* that step. Records where
      ``alive`` is False are the env's continued steps: mask them.
    """
    n_chunks = -(-max_steps // chunk_steps)
    padded = n_chunks * chunk_steps
    r, n = keys.shape

    def reset_one(key):
        k_reset, k_steps = jax.random.split(key)
        obs, state = env.reset(k_reset, params)
        return obs, state, step_keys(k_steps, max_steps)

    obs, state, all_keys = jax.vmap(jax.vmap(reset_one))(keys)  # all_keys [R, N, max_steps]

    def env_step(key, state, action):
        obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)
        return obs, state, terminated | truncated, record(action, reward, terminated, truncated, info)

    batched_step = jax.vmap(jax.vmap(env_step))

    def one_step(carry, t):
        obs, state, alive = carry
        action = jax.vmap(lambda a, o: greedy_action(a, o.astype(jnp.float32)))(agent_states, obs)
        k = all_keys[:, :, jnp.minimum(t, max_steps - 1)]
        obs, state, done, rec = batched_step(k, state, action)
        return (obs, state, alive & ~done & (t + 1 < max_steps)), (alive, rec)

    one_step = jax.jit(one_step)  # traced once, for eval_shape and the scan (as in policy_rollout)
    example = jax.eval_shape(lambda c: one_step(c, jnp.zeros((), jnp.int32))[1], (obs, state, jnp.ones((r, n), bool)))
    buffer = jax.tree.map(lambda s: jnp.zeros((padded,) + s.shape, s.dtype), example)

    def cond(carry):
        c, _, _, alive, _ = carry
        return (c < n_chunks) & jnp.any(alive)

    def body(carry):
        c, obs, state, alive, buffer = carry
        t0 = c * chunk_steps
        (obs, state, alive), recs = jax.lax.scan(one_step, (obs, state, alive), t0 + jnp.arange(chunk_steps))
        buffer = jax.tree.map(lambda b, x: jax.lax.dynamic_update_slice_in_dim(b, x, t0, 0), buffer, recs)
        if on_chunk is not None:
            jax.debug.callback(on_chunk, t0 + chunk_steps)
        return c + 1, obs, state, alive, buffer

    init = (jnp.zeros((), jnp.int32), obs, state, jnp.ones((r, n), bool), buffer)
    *_, buffer = jax.lax.while_loop(cond, body, init)
    # Time-major [T, R, N, ...] -> [R, N, T, ...]; steps never run keep alive = False.
    alive, records = jax.tree.map(lambda b: jnp.moveaxis(b[:max_steps], 0, 2), buffer)
    return alive, records


def policy_rollout(
    env: Any,
    act: Callable[[Any, jnp.ndarray, Any, jax.Array], tuple[jnp.ndarray, Any]],
    init: Callable[[], Any],
    keys: jax.Array,
    params: Any,
    max_steps: int,
    record: Callable[..., Any],
    step_keys: Callable[[jax.Array, int], jax.Array] = fold_in_keys,
    chunk_steps: int = 25,
    on_chunk: Callable[[jnp.ndarray], None] | None = None,
    batched_params: bool = False,
    init_memory: Any = None,
) -> tuple[jnp.ndarray, Any]:
    """Episodes of a policy with memory, N of them in lockstep (pure; jit it).

    As :func:`greedy_rollout` for one policy and keys [N], with ``act(policy_state, obs,
    env_state, key) -> (i32[] action, policy_state)`` for one environment (static; vmapped
    here) and ``init() -> policy_state`` its memory at the reset. Step ``t``'s env key is
    the same as :func:`greedy_rollout`'s; the policy's key is ``fold_in`` of it with 1.
    ``record`` may also read the env state after the step: it is called as
    ``record(action, reward, terminated, truncated, info, state, params)``. With
    ``batched_params`` every leaf of ``params`` has a leading [N] axis (episode ``i`` runs
    with its own params, e.g. its own map: ``stack_maps``). ``init_memory`` (leaves [N, ...]),
    when given, replaces ``init()`` as the episodes' first memory (e.g. which trained run drives).
    With a single episode (N = 1) the policy acts without ``vmap``: a ``lax.cond`` in it then
    runs only the branch taken (under ``vmap`` a batched predicate runs both), and a
    ``lax.while_loop`` only the iterations this episode needs (the env steps as a batch of one).

    Returns:
      ``(alive bool[N, max_steps], records)`` with record leaves [N, max_steps, ...].
    """
    n_chunks = -(-max_steps // chunk_steps)
    padded = n_chunks * chunk_steps
    (n,) = keys.shape

    p_axis = 0 if batched_params else None

    def reset_one(key, prm):
        k_reset, k_steps = jax.random.split(key)
        obs, state = env.reset(k_reset, prm)
        return obs, state, (init() if init_memory is None else ()), step_keys(k_steps, max_steps)

    obs, state, memory, all_keys = jax.vmap(reset_one, in_axes=(0, p_axis))(keys, params)
    if init_memory is not None:
        memory = init_memory

    def policy_step(key, obs, state, memory):
        return act(memory, obs.astype(jnp.float32), state, jax.random.fold_in(key, 1))

    def world_step(key, state, action, prm):
        obs, state, reward, terminated, truncated, info = env.step(key, state, action, prm)
        return obs, state, terminated | truncated, record(action, reward, terminated, truncated, info, state, prm)

    batched_world = jax.vmap(world_step, in_axes=(0, 0, 0, p_axis))
    if n == 1:
        # The policy unbatched (its conds and loops are its own); the env as a batch of one.
        def batched_policy(key, obs, state, memory):
            first = functools.partial(jax.tree.map, lambda x: x[0])
            return jax.tree.map(lambda x: x[None], policy_step(key[0], obs[0], first(state), first(memory)))
    else:
        batched_policy = jax.vmap(policy_step)

    def batched_step(key, obs, state, memory, prm):
        action, memory = batched_policy(key, obs, state, memory)
        obs, state, done, rec = batched_world(key, state, action, prm)
        return obs, state, memory, done, rec

    def one_step(carry, t):
        obs, state, memory, alive = carry
        k = all_keys[:, jnp.minimum(t, max_steps - 1)]
        obs, state, memory, done, rec = batched_step(k, obs, state, memory, params)
        return (obs, state, memory, alive & ~done & (t + 1 < max_steps)), (alive, rec)

    # Jitted, the step is traced once: by eval_shape (the records' shapes, for the buffer) and
    # reused from JAX's trace cache by the scan below (an env step with its filter and a
    # planning policy takes seconds to trace).
    one_step = jax.jit(one_step)
    example = jax.eval_shape(lambda c: one_step(c, jnp.zeros((), jnp.int32))[1], (obs, state, memory, jnp.ones(n, bool)))
    buffer = jax.tree.map(lambda s: jnp.zeros((padded,) + s.shape, s.dtype), example)

    def cond(carry):
        c, *_, alive, _ = carry
        return (c < n_chunks) & jnp.any(alive)

    def body(carry):
        c, obs, state, memory, alive, buffer = carry
        t0 = c * chunk_steps
        (obs, state, memory, alive), recs = jax.lax.scan(one_step, (obs, state, memory, alive),
                                                         t0 + jnp.arange(chunk_steps))
        buffer = jax.tree.map(lambda b, x: jax.lax.dynamic_update_slice_in_dim(b, x, t0, 0), buffer, recs)
        if on_chunk is not None:
            jax.debug.callback(on_chunk, t0 + chunk_steps)
        return c + 1, obs, state, memory, alive, buffer

    init_carry = (jnp.zeros((), jnp.int32), obs, state, memory, jnp.ones(n, bool), buffer)
    *_, buffer = jax.lax.while_loop(cond, body, init_carry)
    alive, records = jax.tree.map(lambda b: jnp.moveaxis(b[:max_steps], 0, 1), buffer)
    return alive, records
