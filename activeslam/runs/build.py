"""Building a training experiment from its :class:`~activeslam.runs.config.ExperimentConfig`:
the envs (``--set`` applied), the learner and the fused trainer."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.agents.dqn import DQN, dqn_config
from activeslam.agents.ppo import PPO, PPOConfig
from activeslam.agents.qlearning import QLearning, QLearningConfig
from activeslam.agents.trainer import RolloutTrainer, TrainConfig, Trainer
from activeslam.policies.heuristic import reactive_action
from activeslam.runs.config import SCALED, STEP_INFO, ConfigError, ExperimentConfig, load_config
from activeslam.task.env import ActiveSLAMEnv, TaskConfig
from activeslam.task.pool import MapPoolEnv
from activeslam.world.env import EnvParams


def build_envs(config: ExperimentConfig) -> tuple[ActiveSLAMEnv, Any, ActiveSLAMEnv, Any]:
    """(training env, its params, evaluation env, its params) of a config, ``--set`` applied.

    Training runs without coverage tracking (10x cheaper per step) and with the filter only
    where the reward or ``--log-uncertainty`` needs it; the greedy evaluations, which
    measure success (coverage > 95 %), track coverage and run no filter.
    """
    cfg = config.resolved()
    static, values = cfg.env_settings()
    static = {k: v for k, v in static.items() if k != "coverage"}
    grid = cfg.grid()
    # With --train-maps, training runs on a pool of procedural maps, a new one per episode.
    train_on = cfg.train_grids() if cfg.train_maps is not None else grid
    wrap = MapPoolEnv if cfg.train_maps is not None else (lambda e: e)
    try:
        if cfg.reward == "aug":  # R_aug (Eq. 12) is the SLAM env's own reward; R_F is logged beside it
            env = wrap(ActiveSLAMEnv(TaskConfig(**{**static, "coverage": False, "slam": True}), reward="aug",
                                     criterion=cfg.criterion))
            if cfg.etas:  # one params set per run, its own η (the trainer's run_params)
                per_run = [env.make_params(train_on, **{**values, "eta": e}) for e in cfg.run_etas()]
                params = jax.tree.map(lambda *xs: jnp.stack(xs), *per_run)
            else:
                params = env.make_params(train_on, **{"eta": cfg.eta, **values})
        else:  # R_F; with --log-uncertainty the filter runs alongside to record its uncertainty
            env = wrap(ActiveSLAMEnv(TaskConfig(**{**static, "coverage": False, "slam": cfg.log_uncertainty})))
            params = env.make_params(train_on, **values)
        eval_env = ActiveSLAMEnv(TaskConfig(**{**static, "coverage": True}))
        eval_params = eval_env.make_params(grid, **values)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"--set: {err}") from None
    return env, params, eval_env, eval_params


def build_agent(config: ExperimentConfig) -> tuple[Any, list | None, list[tuple[str, int]], Any]:
    """The learner, the runs' hyper-parameters, each run's ``(agent, seed)`` and the
    pre-training policy (or None), from the config alone (no environment is built)."""
    cfg = config.resolved()
    static, values = cfg.env_settings()
    n_beams = TaskConfig(**static).n_beams
    # The network sees ranges / lidar_max_range: the float32 params value, as the env holds it.
    max_range = float(np.float32(values.get("lidar_max_range", EnvParams.__dataclass_fields__["lidar_max_range"].default)))
    n_eta = len(cfg.etas) if cfg.etas else 1
    bases = [a for a in cfg.agents for _ in range(n_eta) for _ in range(cfg.seeds)]
    labels = [(a if eta is None else f"{a} η={eta:.3g}", cfg.seed + s % cfg.seeds)
              for s, (a, eta) in enumerate(zip(bases, cfg.run_etas()))]
    init_policy = None
    if cfg.agents == ("qlearning",):
        return QLearning(QLearningConfig(), ActiveSLAMEnv.num_actions, n_beams), None, labels, None
    if cfg.on_policy:
        agent = PPO(PPOConfig(num_steps=cfg.ppo_preset["num_steps"]), ActiveSLAMEnv.num_actions,
                    input_scale=1.0 / max_range, name=cfg.agent)
        return agent, [agent.hyper()] * len(labels), labels, None
    # Training on (--init-from) keeps the source's initialisation setting, so its loss (the
    # margin term on the heuristic's demonstrations) goes on; nothing is pre-trained again.
    source = load_config(cfg.init_from).resolved() if cfg.init_from else None
    overrides = dict(init=cfg.init or (source and source.init) or "random", loss=cfg.loss,
                     updates_per_step=cfg.updates_per_step)
    margin = cfg.effective_margin()
    if margin is not None:
        overrides["demo_margin_weight"] = float(margin)
    if cfg.preset == "scaled":
        overrides.update({k: SCALED[k] for k in ("buffer_size", "batch_size", "learning_starts", "target_update_period")})
    configs = {a: dqn_config(a, **overrides) for a in cfg.agents}
    agent = DQN(configs[cfg.agents[0]], ActiveSLAMEnv.num_actions, input_scale=1.0 / max_range, name=cfg.agent)
    hypers = [agent.hyper(configs[a]) for a in bases]
    if cfg.init == "heuristic" and not cfg.init_from:
        init_policy = reactive_action
    return agent, hypers, labels, init_policy


def build(config: ExperimentConfig) -> tuple[Trainer, jax.Array, list | None, list[tuple[str, int]]]:
    """The trainer, the runs' keys and hyper-parameters, and each run's ``(agent, seed)``."""
    cfg = config.resolved()
    env, params, eval_env, eval_params = build_envs(cfg)
    agent, hypers, labels, init_policy = build_agent(cfg)
    scaled = cfg.preset == "scaled"
    train_cfg = TrainConfig(
        episodes=cfg.episodes,
        num_envs=cfg.num_envs,
        chunk_steps=cfg.chunk_steps,
        exploration_episodes=max(1.0, cfg.episodes / 10) if scaled else 50,
        env_steps=cfg.env_steps or 0,
        # Training on from a trained run: its exploration is over, ε stays at its final value.
        epsilon_start=TrainConfig.epsilon_end if cfg.init_from else TrainConfig.epsilon_start,
        eval_episodes=cfg.eval_episodes,
        eval_steps=int(eval_params.max_steps),  # shared by the runs (params may hold one set per run)
    )
    record_info = (lambda info: {k: info.criteria[k] for k in STEP_INFO}) if cfg.uses_slam else None
    keys = jnp.stack([jax.random.key(seed) for _, seed in labels])
    kind = RolloutTrainer if cfg.on_policy else Trainer
    trainer = kind(env, params, agent, train_cfg, eval_env=eval_env, eval_params=eval_params,
                   record_info=record_info, init_policy=init_policy, run_params=bool(cfg.etas))
    return trainer, keys, hypers, labels
