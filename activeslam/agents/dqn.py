"""DQN, DDQN and D3QN with prioritized replay (paper Sec. 2.2, 3.3; Alg. 2; Table 2).

One :class:`DQN` class covers the three agents of the paper, selected by
:class:`DQNConfig` (see :func:`dqn_config`):

=========  ==================  ===============  ===========
agent      network             target           replay
=========  ==================  ===============  ===========
``dqn``    2 × 24 MLP          max (Mnih 2015)  uniform
``ddqn``   2 × 24 MLP          double (Eq. 10)  uniform
``d3qn``   dueling, 24/stream  double (Eq. 10)  PER
=========  ==================  ===============  ===========

Every agent: RMSProp (lr 0.00025, decay 0.9, eps 1e-6; ε inside the square root, as
optax and TF1 do), γ 0.99, buffer 20 000, batch 64, one update per environment step,
hard target update every 10 000 updates, MSE loss (Eq. 9) or Huber by flag. The paper is
silent on a warm-up: learning starts once the buffer holds ``learning_starts`` (1 000) items.

The learning rate, γ and the double-Q switch are per-run values (:class:`DQNHyper`) kept in
the state, so that DQN and DDQN (same shapes) can be vmapped side by side in one program.

Example::

    agent = DQN(dqn_config("d3qn"), num_actions=3, input_scale=0.1)
    state = agent.init(jax.random.key(0), jnp.zeros(100))
    a = agent.act(state, obs_batch, key, epsilon=0.1)
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import optax
from flax import struct

from activeslam.agents.losses import bootstrap_target, large_margin_loss, td_loss
from activeslam.agents.networks import dueling_q_network, q_network
from activeslam.agents.pretrain import PretrainConfig, heuristic_rollouts, pretrain_q_network
from activeslam.agents.replay import (
    ReplayConfig,
    ReplayState,
    replay_add,
    replay_init,
    replay_sample,
    replay_update_priorities,
)
from activeslam.agents.schedules import annealed_step_size, linear_beta
from activeslam.agents.types import Transition, check_same_shapes

AGENTS = ("dqn", "ddqn", "d3qn")


@dataclasses.dataclass(frozen=True)
class DQNConfig:
    """Static configuration of a deep Q-learner (defaults: paper Table 2 and Sec. 3.3).

    Attributes:
      network: ``"mlp"`` (DQN/DDQN) or ``"dueling"`` (D3QN).
      hidden: hidden widths: the MLP's layers, or each dueling stream's layers.
      double_q: double-Q target (Eq. 10) instead of DQN's max.
      prioritized: proportional PER instead of uniform replay.
      learning_rate, rms_decay, rms_eps: RMSProp.
      gamma: discount.
      buffer_size, batch_size: replay memory and minibatch.
      learning_starts: replay items before the first update.
      updates_per_step: gradient updates per environment step (all envs of a run together).
      target_update_period: updates between hard copies θ* ← θ.
      loss: ``"mse"`` (Eq. 9) or ``"huber"``.
      huber_delta: Huber threshold.
      per_alpha, per_eps, per_beta_start, per_beta_end: PER (β annealed over the run).
      init: ``"random"`` or ``"heuristic"`` (pre-train on a reactive policy; see pretrain.py).
      pretrain: how the heuristic initialisation is done.
      demo_margin_weight: λ of a large-margin loss on the heuristic's demonstrations kept
        during RL (DQfD, Hester et al. 2018: J = J_TD + λ J_E on a demonstration minibatch of
        ``batch_size`` each update; λ = 1 as in DQfD); 0 turns it off. Only with
        ``init="heuristic"``. Without it, RL in the first, ε ≈ 1 episodes undoes the
        initialisation and the greedy policy swings between driving well and crashing
        (docs/LEARNERS.md).
      anneal_lr: the step size falls linearly to 0 over the run (its episodes, or its env steps
        with an env-step budget), as CleanRL anneals its learners; off in the paper's Table 2.
    """

    network: str = "mlp"
    hidden: tuple[int, ...] = (24, 24)
    double_q: bool = False
    prioritized: bool = False
    learning_rate: float = 0.00025
    rms_decay: float = 0.9
    rms_eps: float = 1e-6
    gamma: float = 0.99
    buffer_size: int = 20_000
    batch_size: int = 64
    learning_starts: int = 1_000
    updates_per_step: int = 1
    target_update_period: int = 10_000
    loss: str = "mse"
    huber_delta: float = 1.0
    per_alpha: float = 0.6
    per_eps: float = 1e-6
    per_beta_start: float = 0.4
    per_beta_end: float = 1.0
    init: str = "heuristic"
    pretrain: PretrainConfig = PretrainConfig()
    demo_margin_weight: float = 1.0
    anneal_lr: bool = False

    def __post_init__(self):
        if self.network not in ("mlp", "dueling"):
            raise ValueError(f"network must be 'mlp' or 'dueling', got {self.network!r}")
        if self.loss not in ("mse", "huber"):
            raise ValueError(f"loss must be 'mse' or 'huber', got {self.loss!r}")
        if self.init not in ("random", "heuristic"):
            raise ValueError(f"init must be 'random' or 'heuristic', got {self.init!r}")
        for name in ("buffer_size", "batch_size", "updates_per_step", "target_update_period"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if self.demo_margin_weight < 0:
            raise ValueError(f"demo_margin_weight must be >= 0, got {self.demo_margin_weight}")

    @property
    def demo_size(self) -> int:
        """Demonstrations kept for the margin loss during RL (0 when it is off)."""
        if self.demo_margin_weight == 0 or self.init != "heuristic":
            return 0
        return self.pretrain.num_envs * (self.pretrain.horizon - self.pretrain.tail)

    @property
    def replay(self) -> ReplayConfig:
        return ReplayConfig(self.buffer_size, self.prioritized, self.per_alpha, self.per_eps)

    def shape_key(self) -> "DQNConfig":
        """The config with its per-run values blanked: equal keys can share one vmapped program."""
        return dataclasses.replace(self, learning_rate=0.0, gamma=1.0, double_q=False)


def dqn_config(agent: str = "dqn", **overrides: Any) -> DQNConfig:
    """The paper's configuration of ``agent`` in ``AGENTS``, with keyword overrides."""
    presets = {
        "dqn": dict(network="mlp", hidden=(24, 24), double_q=False, prioritized=False),
        "ddqn": dict(network="mlp", hidden=(24, 24), double_q=True, prioritized=False),
        "d3qn": dict(network="dueling", hidden=(24,), double_q=True, prioritized=True),
    }
    if agent not in presets:
        raise ValueError(f"unknown agent {agent!r}; expected one of {AGENTS}")
    return DQNConfig(**{**presets[agent], **overrides})


@struct.dataclass
class DQNHyper:
    """Per-run values (vmappable across variants of one shape)."""

    learning_rate: jnp.ndarray  # f32[]
    gamma: jnp.ndarray  # f32[]
    double_q: jnp.ndarray  # bool[]


@struct.dataclass
class DQNState:
    """Everything a deep Q-learner changes while learning.

    Fields:
      params, target_params: network parameters θ and θ*.
      opt_state: RMSProp state.
      replay: the replay memory of :class:`Transition` items.
      updates: i32[] gradient updates done.
      hyper: :class:`DQNHyper`.
      demo_obs, demo_action: f32[D, *obs], i32[D] the heuristic's demonstrations (observation,
        heuristic action) for the margin loss during RL; D = ``config.demo_size``; None when off.
    """

    params: Any
    target_params: Any
    opt_state: Any
    replay: ReplayState
    updates: jnp.ndarray
    hyper: DQNHyper
    demo_obs: jnp.ndarray | None = None
    demo_action: jnp.ndarray | None = None


class DQN:
    """A deep Q-learner (DQN, DDQN or D3QN), environment-agnostic.

    Args:
      config: :class:`DQNConfig`.
      num_actions: size of the discrete action set.
      input_scale: observations are multiplied by it before the network (1 / max range
        for the lidar).
      name: label for logs.
    """

    def __init__(self, config: DQNConfig, num_actions: int, input_scale: float = 1.0, name: str = "dqn"):
        self.config = config
        self.num_actions = num_actions
        self.name = name
        if config.network == "mlp":
            self.network = q_network(num_actions, config.hidden, input_scale)
        else:
            self.network = dueling_q_network(num_actions, config.hidden, input_scale)
        self.optimizer = optax.rmsprop(1.0, decay=config.rms_decay, eps=config.rms_eps)

    def hyper(self, config: DQNConfig | None = None) -> DQNHyper:
        c = config or self.config
        return DQNHyper(
            learning_rate=jnp.asarray(c.learning_rate, jnp.float32),
            gamma=jnp.asarray(c.gamma, jnp.float32),
            double_q=jnp.asarray(c.double_q),
        )

    # ------------------------------------------------------------------ state
    def init(self, key: jax.Array, obs_example: jnp.ndarray, hyper: DQNHyper | None = None) -> DQNState:
        params = self.network.init(key, jnp.asarray(obs_example, jnp.float32))
        example = Transition(
            obs=jnp.asarray(obs_example, jnp.float32),
            action=jnp.zeros((), jnp.int32),
            reward=jnp.zeros((), jnp.float32),
            next_obs=jnp.asarray(obs_example, jnp.float32),
            terminated=jnp.zeros((), bool),
        )
        return DQNState(
            params=params,
            target_params=params,
            opt_state=self.optimizer.init(params),
            replay=replay_init(self.config.replay, example),
            updates=jnp.zeros((), jnp.int32),
            hyper=hyper if hyper is not None else self.hyper(),
            demo_obs=jnp.zeros((d,) + jnp.shape(obs_example), jnp.float32) if (d := self.config.demo_size) else None,
            demo_action=jnp.zeros((d,), jnp.int32) if d else None,
        )

    def pretrain(
        self, state: DQNState, key: jax.Array, env: Any, env_params: Any, policy: Callable[[jnp.ndarray], jnp.ndarray]
    ) -> tuple[DQNState, dict]:
        """Non-random initialisation: fit the network to a reactive ``policy`` (obs -> action).

        See :mod:`activeslam.agents.pretrain`. θ* is set to the result, RMSProp restarts.
        """
        cfg = self.config.pretrain
        k_roll, k_fit = jax.random.split(key)
        data = heuristic_rollouts(k_roll, env, env_params, policy, cfg, state.hyper.gamma)
        params, metrics = pretrain_q_network(self.network.apply, state.params, k_fit, data, cfg)
        state = state.replace(params=params, target_params=params, opt_state=self.optimizer.init(params))
        if self.config.demo_size:
            state = state.replace(demo_obs=data["obs"].astype(jnp.float32), demo_action=data["expert"].astype(jnp.int32))
        return state, metrics

    def transfer(self, state: DQNState, source: DQNState) -> DQNState:
        """``state`` with the learned parts of ``source`` (an earlier run of the same network):
        θ, θ* and the RMSProp statistics, so training goes on as it was; the replay, the update
        counter and the hyper-parameters stay ``state``'s (a new reward or map fills a new memory).
        """
        check_same_shapes(state.params, source.params)
        demos = {}
        if state.demo_obs is not None and source.demo_obs is not None:  # the same margin loss goes on
            demos = dict(demo_obs=source.demo_obs, demo_action=source.demo_action)
        return state.replace(params=source.params, target_params=source.target_params, opt_state=source.opt_state,
                             **demos)

    # ------------------------------------------------------------------ acting
    def q_values(self, state: DQNState, obs: jnp.ndarray) -> jnp.ndarray:
        return self.network.apply(state.params, obs)

    def greedy_action(self, state: DQNState, obs: jnp.ndarray) -> jnp.ndarray:
        return self.q_values(state, obs).argmax(-1).astype(jnp.int32)

    def greedy_view(self, state: DQNState) -> DQNState:
        """The state with only what :meth:`greedy_action` reads (the online parameters): a greedy
        rollout neither carries the replay memory nor depends on how the learner was trained."""
        return state.replace(target_params=None, opt_state=None, replay=None, updates=None, hyper=None,
                             demo_obs=None, demo_action=None)

    def act(self, state: DQNState, obs: jnp.ndarray, key: jax.Array, epsilon: jnp.ndarray) -> jnp.ndarray:
        k_explore, k_action = jax.random.split(key)
        n = obs.shape[0]
        random_action = jax.random.randint(k_action, (n,), 0, self.num_actions)
        explore = jax.random.uniform(k_explore, (n,)) < epsilon
        return jnp.where(explore, random_action, self.greedy_action(state, obs)).astype(jnp.int32)

    # ------------------------------------------------------------------ learning
    def loss(self, params: Any, target_params: Any, batch: Transition, weights: jnp.ndarray, hyper: DQNHyper,
             demo: tuple[jnp.ndarray, jnp.ndarray] | None = None):
        """Eq. 9 on the Eq. 10 (or DQN) target, plus ``λ J_E`` on ``demo = (obs, action)`` if
        given; returns ``(loss, (td_error f32[B], mean Q))``."""
        b = batch.action.shape[0]
        # One forward pass of the online net on s, s' (and the demonstrations) together
        # (overhead-bound on CPU).
        inputs = [batch.obs, batch.next_obs] + ([demo[0]] if demo is not None else [])
        q_all = self.network.apply(params, jnp.concatenate(inputs))
        q, q_next_online = q_all[:b], q_all[b : 2 * b]
        q_next_target = self.network.apply(target_params, batch.next_obs)
        discount = hyper.gamma * (1.0 - batch.terminated.astype(jnp.float32))
        target = bootstrap_target(hyper.double_q, q_next_online, q_next_target, batch.reward, discount)
        q_taken = jnp.take_along_axis(q, batch.action[:, None], -1)[:, 0]
        td = jax.lax.stop_gradient(target) - q_taken
        loss = td_loss(td, weights, self.config.loss, self.config.huber_delta)
        if demo is not None:
            loss = loss + self.config.demo_margin_weight * large_margin_loss(
                q_all[2 * b :], demo[1], self.config.pretrain.margin
            )
        return loss, (td, q_taken.mean())

    def update(self, state: DQNState, key: jax.Array, beta: jnp.ndarray, active: jnp.ndarray,
               progress: jnp.ndarray | float = 0.0) -> tuple[DQNState, dict]:
        """One minibatch update (a no-op where ``active`` is False); ``progress`` is the fraction of
        the run done (for ``anneal_lr``)."""
        cfg = self.config
        lr = annealed_step_size(state.hyper.learning_rate, progress) if cfg.anneal_lr else state.hyper.learning_rate
        k_sample, k_demo = jax.random.split(key)
        indices, batch, weights = replay_sample(cfg.replay, state.replay, k_sample, cfg.batch_size, beta)
        demo = None
        if cfg.demo_size:
            pick = jax.random.randint(k_demo, (cfg.batch_size,), 0, cfg.demo_size)
            demo = (state.demo_obs[pick], state.demo_action[pick])
        (loss, (td, q_mean)), grads = jax.value_and_grad(self.loss, has_aux=True)(
            state.params, state.target_params, batch, weights, state.hyper, demo
        )
        updates, opt_state = self.optimizer.update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, jax.tree.map(lambda u: lr * u, updates))
        keep = lambda new, old: jax.tree.map(lambda n, o: jnp.where(active, n, o), new, old)  # noqa: E731
        params, opt_state = keep(params, state.params), keep(opt_state, state.opt_state)
        n_updates = state.updates + active.astype(jnp.int32)
        refresh = active & (n_updates % cfg.target_update_period == 0)
        target_params = jax.tree.map(lambda p, t: jnp.where(refresh, p, t), params, state.target_params)
        replay = replay_update_priorities(cfg.replay, state.replay, indices, td, mask=active)
        new = state.replace(params=params, target_params=target_params, opt_state=opt_state, replay=replay, updates=n_updates)
        zero = jnp.zeros((), jnp.float32)
        metrics = {"loss": jnp.where(active, loss, zero), "q": jnp.where(active, q_mean, zero), "updated": active}
        return new, metrics

    def learn(
        self, state: DQNState, transition: Transition, key: jax.Array, progress: jnp.ndarray, active: jnp.ndarray
    ) -> tuple[DQNState, dict]:
        cfg = self.config
        state = state.replace(replay=replay_add(cfg.replay, state.replay, transition, mask=active))
        can_learn = active & (state.replay.size >= max(cfg.learning_starts, 1))
        beta = linear_beta(progress, cfg.per_beta_start, cfg.per_beta_end)
        if cfg.updates_per_step == 1:
            return self.update(state, key, beta, can_learn, progress)

        def body(s, k):
            s, m = self.update(s, k, beta, can_learn, progress)
            return s, m

        state, metrics = jax.lax.scan(body, state, jax.random.split(key, cfg.updates_per_step))
        return state, {"loss": metrics["loss"].mean(), "q": metrics["q"].mean(), "updated": can_learn}
