"""PPO (Schulman et al. 2017): clipped surrogate, GAE, minibatch epochs, an orthogonally
initialised actor-critic, for the same environments and the same fused trainer family as the
deep Q-learners (:class:`~activeslam.agents.trainer.RolloutTrainer`).

The shape is PureJaxRL's (Lu et al. 2022): every iteration the run's ``num_envs`` environments
step ``num_steps`` times in lockstep under the current policy, the rollout's advantages are
computed (:func:`~activeslam.agents.losses.gae`, bootstrapped through time-limit truncations
and cut at collisions), and ``epochs`` passes over it in ``minibatches`` shuffled minibatches
update the networks with Adam (ε 1e-5) after clipping the gradient's global norm. The
defaults are CleanRL's and PureJaxRL's for discrete actions, except the rollout length:
``num_steps`` environment steps per iteration (short, because thousands of environments give
a large batch anyway).

Example (CartPole)::

    from activeslam.agents.envs import CartPole
    from activeslam.agents.ppo import PPO, PPOConfig
    from activeslam.agents.trainer import RolloutTrainer, TrainConfig
    env = CartPole()
    agent = PPO(PPOConfig(num_steps=32), env.num_actions)
    trainer = RolloutTrainer(env, env.default_params, agent, TrainConfig(episodes=2000, num_envs=64, chunk_steps=320))
    runs, _ = trainer.init(jax.random.split(jax.random.key(0), 5))   # 5 seeds
    runs, logs = trainer.run_chunk(runs)
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import optax
from flax import struct

from activeslam.agents.losses import clipped_surrogate, gae, value_loss
from activeslam.agents.networks import actor_critic
from activeslam.agents.schedules import annealed_step_size
from activeslam.agents.types import check_same_shapes


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Static configuration of PPO (defaults: CleanRL / PureJaxRL for discrete actions).

    Attributes:
      hidden: widths of the tanh layers of the policy and of the value network.
      learning_rate: Adam's step size (a per-run value, :class:`PPOHyper`).
      gamma, gae_lambda: discount and GAE's λ (per-run values).
      num_steps: environment steps per iteration of every environment (the rollout length).
      epochs: passes over each rollout.
      minibatches: minibatches per pass (``num_envs * num_steps`` must divide by it).
      clip_eps: ε of the clipped surrogate.
      clip_value: clip the value loss with the same ε (PPO's reference code does; SB3's default
        does not, and returns of hundreds make a clip of 0.2 slow the value fit).
      vf_coef, ent_coef: weights of the value loss and of the entropy bonus.
      max_grad_norm: the gradient's global norm is clipped to it.
      normalize_advantage: advantages standardised per minibatch.
      anneal_lr: the step size falls linearly to 0 as the run completes its episodes (CleanRL and
        PureJaxRL anneal over the env steps; a run's length here is its episodes, and the early
        ones are short, so it is off by default, as in SB3).
    """

    hidden: tuple[int, ...] = (64, 64)
    learning_rate: float = 2.5e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    num_steps: int = 128
    epochs: int = 4
    minibatches: int = 4
    clip_eps: float = 0.2
    clip_value: bool = False
    vf_coef: float = 0.5
    ent_coef: float = 0.01
    max_grad_norm: float = 0.5
    normalize_advantage: bool = True
    anneal_lr: bool = False

    def __post_init__(self):
        for name in ("num_steps", "epochs", "minibatches"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if not 0 <= self.gae_lambda <= 1:
            raise ValueError(f"gae_lambda must be in [0, 1], got {self.gae_lambda}")
        for name in ("learning_rate", "clip_eps", "max_grad_norm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("vf_coef", "ent_coef"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

    @property
    def updates_per_iteration(self) -> int:
        """Gradient steps per rollout."""
        return self.epochs * self.minibatches


@struct.dataclass
class PPOHyper:
    """Per-run values (vmappable across variants of one shape)."""

    learning_rate: jnp.ndarray  # f32[]
    gamma: jnp.ndarray  # f32[]
    gae_lambda: jnp.ndarray  # f32[]


@struct.dataclass
class PPOState:
    """Everything PPO changes while learning.

    Fields:
      params: the actor-critic's parameters.
      opt_state: Adam's state (behind the gradient clip).
      updates: i32[] gradient steps done.
      hyper: :class:`PPOHyper`.
    """

    params: Any
    opt_state: Any
    updates: jnp.ndarray
    hyper: PPOHyper


@struct.dataclass
class Rollout:
    """One iteration's experience of a run, time-major ``[T, E, ...]``.

    ``next_value`` is V of the observation each step produced before any reset (the bootstrap
    of a truncated episode and of the rollout's last step); ``done = terminated | truncated``.
    """

    obs: jnp.ndarray
    action: jnp.ndarray
    log_prob: jnp.ndarray
    value: jnp.ndarray
    reward: jnp.ndarray
    terminated: jnp.ndarray
    done: jnp.ndarray
    next_value: jnp.ndarray


class PPO:
    """PPO with a discrete action set, environment-agnostic.

    Args:
      config: :class:`PPOConfig`.
      num_actions: size of the discrete action set.
      input_scale: observations are multiplied by it before the networks (1 / max range for
        the lidar, as the Q-networks do).
      name: label for logs.
    """

    def __init__(self, config: PPOConfig, num_actions: int, input_scale: float = 1.0, name: str = "ppo"):
        self.config = config
        self.num_actions = num_actions
        self.name = name
        self.network = actor_critic(num_actions, config.hidden, input_scale)
        self.optimizer = optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.adam(1.0, eps=1e-5))

    def hyper(self, config: PPOConfig | None = None) -> PPOHyper:
        c = config or self.config
        return PPOHyper(learning_rate=jnp.asarray(c.learning_rate, jnp.float32), gamma=jnp.asarray(c.gamma, jnp.float32),
                        gae_lambda=jnp.asarray(c.gae_lambda, jnp.float32))

    # ------------------------------------------------------------------ state
    def init(self, key: jax.Array, obs_example: jnp.ndarray, hyper: PPOHyper | None = None) -> PPOState:
        params = self.network.init(key, jnp.asarray(obs_example, jnp.float32))
        return PPOState(params=params, opt_state=self.optimizer.init(params), updates=jnp.zeros((), jnp.int32),
                        hyper=hyper if hyper is not None else self.hyper())

    def pretrain(self, state: PPOState, key: jax.Array, env: Any, env_params: Any,
                 policy: Callable[[jnp.ndarray], jnp.ndarray]) -> tuple[PPOState, dict]:
        raise ValueError("PPO starts from a random initialisation (no heuristic pre-training)")

    def transfer(self, state: PPOState, source: PPOState) -> PPOState:
        """``state`` with ``source``'s parameters and Adam statistics (training on)."""
        check_same_shapes(state.params, source.params)
        return state.replace(params=source.params, opt_state=source.opt_state)

    # ------------------------------------------------------------------ acting
    def logits_and_value(self, state: PPOState, obs: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
        return self.network.apply(state.params, obs)

    def value(self, state: PPOState, obs: jnp.ndarray) -> jnp.ndarray:
        return self.logits_and_value(state, obs)[1]

    def greedy_action(self, state: PPOState, obs: jnp.ndarray) -> jnp.ndarray:
        """The policy's most probable action (test time)."""
        return self.logits_and_value(state, obs)[0].argmax(-1).astype(jnp.int32)

    def sample(self, state: PPOState, obs: jnp.ndarray, key: jax.Array) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
        """(action i32[E] drawn from π(·|s), its log-probability f32[E], V(s) f32[E])."""
        logits, value = self.logits_and_value(state, obs)
        action = jax.random.categorical(key, logits).astype(jnp.int32)
        log_prob = jnp.take_along_axis(jax.nn.log_softmax(logits), action[..., None], -1)[..., 0]
        return action, log_prob, value

    def act(self, state: PPOState, obs: jnp.ndarray, key: jax.Array, epsilon: jnp.ndarray) -> jnp.ndarray:
        """Actions drawn from the policy (``epsilon`` is not used: PPO explores by its entropy)."""
        del epsilon
        return self.sample(state, obs, key)[0]

    def learn(self, *args, **kwargs):
        raise TypeError("PPO learns from whole rollouts: train it with activeslam.agents.trainer.RolloutTrainer")

    # ------------------------------------------------------------------ learning
    def loss(self, params: Any, batch: dict) -> tuple[jnp.ndarray, dict]:
        """The clipped surrogate + ``vf_coef`` × value loss − ``ent_coef`` × entropy on a minibatch
        (``obs, action, log_prob, value, advantage, returns``: [B, ...]); returns (loss, metrics)."""
        cfg = self.config
        logits, value = self.network.apply(params, batch["obs"])
        log_pi = jax.nn.log_softmax(logits)
        log_prob = jnp.take_along_axis(log_pi, batch["action"][:, None], -1)[:, 0]
        log_ratio = log_prob - batch["log_prob"]
        ratio = jnp.exp(log_ratio)
        adv = batch["advantage"]
        if cfg.normalize_advantage:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        policy_loss = clipped_surrogate(ratio, adv, cfg.clip_eps)
        v_loss = value_loss(value, batch["value"], batch["returns"], cfg.clip_eps if cfg.clip_value else None)
        entropy = -(jnp.exp(log_pi) * log_pi).sum(-1).mean()
        loss = policy_loss + cfg.vf_coef * v_loss - cfg.ent_coef * entropy
        metrics = {"policy_loss": policy_loss, "value_loss": v_loss, "entropy": entropy,
                   "approx_kl": ((ratio - 1.0) - log_ratio).mean(),
                   "clip_fraction": (jnp.abs(ratio - 1.0) > cfg.clip_eps).mean()}
        return loss, metrics

    def update(self, state: PPOState, rollout: Rollout, key: jax.Array, active: jnp.ndarray,
               progress: jnp.ndarray | float = 0.0) -> tuple[PPOState, dict]:
        """``epochs`` × ``minibatches`` gradient steps on one rollout (a no-op where ``active`` is
        False); ``progress`` is the fraction of the run's episodes done (for ``anneal_lr``).
        Returns the state and the metrics, means over the gradient steps."""
        cfg = self.config
        lr = state.hyper.learning_rate
        if cfg.anneal_lr:
            lr = annealed_step_size(lr, progress)
        adv, returns = gae(rollout.reward, rollout.value, rollout.next_value, rollout.terminated, rollout.done,
                           state.hyper.gamma, state.hyper.gae_lambda)
        flat = lambda x: x.reshape((-1,) + x.shape[2:])  # noqa: E731  [T, E, ...] -> [T*E, ...]
        data = {"obs": flat(rollout.obs), "action": flat(rollout.action), "log_prob": flat(rollout.log_prob),
                "value": flat(rollout.value), "advantage": flat(adv), "returns": flat(returns)}
        n = data["action"].shape[0]
        if n % cfg.minibatches:
            raise ValueError(f"a rollout of {n} steps does not split into {cfg.minibatches} minibatches")

        def grad_step(params_opt, batch):
            params, opt_state = params_opt
            (loss, metrics), grads = jax.value_and_grad(self.loss, has_aux=True)(params, batch)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            params = optax.apply_updates(params, jax.tree.map(lambda u: lr * u, updates))
            return (params, opt_state), dict(metrics, loss=loss)

        def epoch(params_opt, k):
            order = jax.random.permutation(k, n)
            batches = jax.tree.map(lambda x: x[order].reshape((cfg.minibatches, -1) + x.shape[1:]), data)
            return jax.lax.scan(grad_step, params_opt, batches)

        (params, opt_state), metrics = jax.lax.scan(epoch, (state.params, state.opt_state),
                                                    jax.random.split(key, cfg.epochs))
        keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(active, a, b), new, old)  # noqa: E731
        new = state.replace(params=keep(params, state.params), opt_state=keep(opt_state, state.opt_state),
                            updates=state.updates + jnp.where(active, cfg.updates_per_iteration, 0).astype(jnp.int32))
        metrics = jax.tree.map(lambda m: jnp.where(active, m.mean(), 0.0), metrics)
        return new, dict(metrics, value=jnp.where(active, rollout.value.mean(), 0.0), learning_rate=lr)
