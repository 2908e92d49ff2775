"""Non-random initialisation: pre-train a Q-network on a reactive heuristic (paper Sec. 3.3).

The paper initialises D3QN "to known values that encode a reasonable policy" without saying
how. We do it in the spirit of DQfD (Hester et al. 2018):

1. **Rollouts.** ``num_envs`` environments follow the heuristic, taking a uniformly random
   action with probability ``behaviour_epsilon`` (so the data also holds states just off
   the heuristic's path, and what happens after a wrong action), for ``horizon`` steps;
   a collision resets the environment, the time limit does not (the learner bootstraps
   through it, so the value it will see is the infinite-horizon one).
2. **Targets.** The discounted Monte-Carlo return ``G_t`` of each step; the last ``tail``
   steps are dropped, so the return missing beyond the horizon is at most
   ``γ^tail · |V|`` (0.0066 · 100 for γ 0.99, tail 500). Every state is labelled with the
   heuristic's action ``a_h = h(s)`` (the heuristic is a function of the observation).
3. **Fit.** Adam on ``(Q(s, a_t) − G_t)² + λ · [max_a (Q(s, a) + m·1(a ≠ a_h)) − Q(s, a_h)]``:
   the action values of the behaviour on the right scale (so RL's first Bellman targets agree
   with them), and the heuristic's action greedy by a margin ``m`` in every visited state.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import optax

from activeslam.agents.losses import large_margin_loss


@dataclasses.dataclass(frozen=True)
class PretrainConfig:
    """How the heuristic initialisation is fitted (our choices; the paper is silent)."""

    num_envs: int = 8
    horizon: int = 1500
    tail: int = 500
    behaviour_epsilon: float = 0.2
    updates: int = 4000
    batch_size: int = 256
    learning_rate: float = 1e-3
    margin: float = 1.0
    margin_weight: float = 20.0

    def __post_init__(self):
        if not 0 <= self.tail < self.horizon:
            raise ValueError(f"pretrain tail must be in [0, horizon), got {self.tail} for horizon {self.horizon}")


def heuristic_rollouts(
    key: jax.Array,
    env: Any,
    env_params: Any,
    policy: Callable[[jnp.ndarray], jnp.ndarray],
    config: PretrainConfig,
    gamma: jnp.ndarray | float,
) -> dict:
    """ε-perturbed rollouts of ``policy`` (obs -> i32[] action) with Monte-Carlo returns.

    Returns a dict of flat arrays over ``num_envs · (horizon − tail)`` steps (env-major):
    ``obs``, ``action`` (taken), ``expert`` (the policy's action), ``reward``,
    ``terminated`` and ``ret`` (the discounted return from that step).
    """
    cfg = config
    num_actions = env.num_actions
    k_reset, k_roll = jax.random.split(key)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, cfg.num_envs), env_params)

    def step(carry, k):
        obs, state = carry
        k_eps, k_rand, k_step, k_reset = jax.random.split(k, 4)
        expert = jax.vmap(policy)(obs).astype(jnp.int32)
        random_action = jax.random.randint(k_rand, expert.shape, 0, num_actions)
        action = jnp.where(jax.random.uniform(k_eps, expert.shape) < cfg.behaviour_epsilon, random_action, expert)
        keys = jax.random.split(k_step, cfg.num_envs)
        next_obs, next_state, reward, terminated, _, _ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
            keys, state, action, env_params
        )
        reset_obs, reset_state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, cfg.num_envs), env_params)
        pick = lambda r, s: jnp.where(terminated.reshape(terminated.shape + (1,) * (s.ndim - 1)), r, s)  # noqa: E731
        next_state = jax.tree.map(pick, reset_state, next_state)
        next_obs = pick(reset_obs, next_obs)
        return (next_obs, next_state), (obs, action, expert, reward.astype(jnp.float32), terminated)

    _, (obs_t, action_t, expert_t, reward_t, term_t) = jax.lax.scan(
        step, (obs, state), jax.random.split(k_roll, cfg.horizon)
    )

    def backward(g, x):
        r, term = x
        g = r + gamma * (1.0 - term.astype(jnp.float32)) * g
        return g, g

    _, ret_t = jax.lax.scan(backward, jnp.zeros(cfg.num_envs), (reward_t, term_t), reverse=True)
    keep = cfg.horizon - cfg.tail
    flat = lambda x: jnp.swapaxes(x[:keep], 0, 1).reshape((keep * cfg.num_envs,) + x.shape[2:])  # noqa: E731
    return {"obs": flat(obs_t), "action": flat(action_t), "expert": flat(expert_t), "reward": flat(reward_t),
            "terminated": flat(term_t), "ret": flat(ret_t)}


def pretrain_q_network(
    apply_fn: Callable, params: Any, key: jax.Array, data: dict, config: PretrainConfig
) -> tuple[Any, dict]:
    """Fit ``apply_fn(params, obs) -> Q`` to the rollouts (module docstring, step 3).

    Returns the parameters and ``{"pretrain_loss", "pretrain_agreement"}`` (the fraction of
    the data's states where the greedy action is the heuristic's).
    """
    cfg = config
    optimizer = optax.adam(cfg.learning_rate)
    n = data["ret"].shape[0]

    def loss_fn(p, idx):
        q = apply_fn(p, data["obs"][idx])
        q_taken = jnp.take_along_axis(q, data["action"][idx][:, None], -1)[:, 0]
        value = ((q_taken - data["ret"][idx]) ** 2).mean()
        return value + cfg.margin_weight * large_margin_loss(q, data["expert"][idx], cfg.margin)

    def step(carry, k):
        p, opt_state = carry
        idx = jax.random.randint(k, (cfg.batch_size,), 0, n)
        loss, grads = jax.value_and_grad(loss_fn)(p, idx)
        updates, opt_state = optimizer.update(grads, opt_state, p)
        return (optax.apply_updates(p, updates), opt_state), loss

    (params, _), losses = jax.lax.scan(step, (params, optimizer.init(params)), jax.random.split(key, cfg.updates))
    agreement = (apply_fn(params, data["obs"]).argmax(-1) == data["expert"]).mean()
    return params, {"pretrain_loss": losses[-100:].mean(), "pretrain_agreement": agreement}
