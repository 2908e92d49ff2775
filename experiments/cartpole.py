"""The learner on CartPole-v1: ``python -m experiments.cartpole [--agent d3qn|ppo] [--seeds K]``.

A sanity check that the fused trainer is environment-agnostic: the same D3QN (dueling network,
double-Q target, proportional PER, RMSProp, hard target updates) that drives the lidar robot,
trained on the pure-JAX CartPole-v1 (:mod:`activeslam.agents.envs.cartpole`), several seeds
vmapped in one program. CartPole counts as solved at a mean return of 475 (of 500) over
100 episodes; we report Gym's criterion on the training episodes and the final greedy return
over ``--eval-episodes`` episodes per seed.

Only the problem-size hyper-parameters differ from the paper's Table 2 (CartPole needs no
100-beam input and learns on a shorter horizon): 128 units per stream, learning rate 5e-4
falling linearly to 0 over the run, target copy every 200 updates, a 50 000-item replay,
random initialisation; MSE loss, PER, β annealing as in the paper. A run is
:data:`D3QN_ENV_STEPS` env steps per seed, ε over their first 10 % (see :data:`CARTPOLE`);
``--episodes N`` counts episodes instead (ε over the first 20 %).
``--agent ppo`` trains PPO instead (:data:`CARTPOLE_PPO`: 8 envs per seed, rollouts of 128 steps,
:data:`PPO_ENV_STEPS` env steps per seed).
"""

from __future__ import annotations

import sys
import time

from experiments.cli import ArgumentParser

CARTPOLE = dict(hidden=(128,), learning_rate=5e-4, buffer_size=50_000, batch_size=64, learning_starts=1_000,
                target_update_period=200, init="random", anneal_lr=True)
D3QN_ENV_STEPS = 500_000
# PPO: PureJaxRL's CartPole settings (8 envs here, 4 there; the step size annealed over the run's env
# steps), the defaults of PPOConfig otherwise; a run is PPO_ENV_STEPS env steps per seed.
CARTPOLE_PPO = dict(num_envs=8, num_steps=128, anneal_lr=True)
PPO_ENV_STEPS = 2_000_000
AGENTS = ("d3qn", "ppo")
SOLVED = 475.0


def train_cartpole(seeds: int = 5, episodes: int = 600, eval_episodes: int = 100, seed: int = 0,
                   chunk_steps: int = 10_000, agent: str = "d3qn", env_steps: int | None = None, **overrides) -> dict:
    """Train D3QN (or PPO, ``agent="ppo"``) on CartPole-v1 for ``seeds`` vmapped seeds; returns
    per-seed greedy returns. Each run's length is ``env_steps`` env steps (None: the agent's
    default, :data:`D3QN_ENV_STEPS` or :data:`PPO_ENV_STEPS`), or ``episodes`` episodes when
    ``env_steps`` is 0. ``overrides`` replace :data:`CARTPOLE` (or :data:`CARTPOLE_PPO`) values.

    Returns ``{"returns": f32[seeds] mean greedy return of the final network, "solved": bool[seeds]
    (greedy mean >= 475), "solved_at": per seed the first training episode at which the mean of the
    last 100 training returns reached 475 (Gym's definition; -1 if never), "best_avg100": per seed
    the best such mean, "train_s", "episodes", "config": the DQNConfig overrides, "env_steps"}``.
    """
    import jax
    import jax.numpy as jnp
    import numpy as np

    from activeslam.agents import DQN, TrainConfig, Trainer, dqn_config, episodes_from_logs
    from activeslam.agents.envs import CartPole
    from activeslam.agents.ppo import PPO, PPOConfig
    from activeslam.agents.trainer import RolloutTrainer
    from activeslam.viz.training import moving_average

    if env_steps is None:
        env_steps = PPO_ENV_STEPS if agent == "ppo" else D3QN_ENV_STEPS
    env = CartPole()
    if agent == "ppo":
        settings = {**CARTPOLE_PPO, **overrides}
        num_envs = settings.pop("num_envs")
        learner = PPO(PPOConfig(**settings), env.num_actions, name="ppo")
        chunk_steps = settings["num_steps"] * max(1, chunk_steps // (settings["num_steps"] * num_envs))
        trainer = RolloutTrainer(env, env.default_params, learner,
                                 TrainConfig(episodes=episodes, num_envs=num_envs, chunk_steps=chunk_steps,
                                             eval_episodes=eval_episodes, eval_steps=500, env_steps=env_steps))
    else:
        settings = {**CARTPOLE, **overrides}
        num_envs = settings.pop("num_envs", 1)
        learner = DQN(dqn_config("d3qn", **settings), env.num_actions)
        trainer = Trainer(env, env.default_params, learner,
                          TrainConfig(episodes=episodes, num_envs=num_envs, chunk_steps=chunk_steps,
                                      exploration_episodes=max(1, episodes // 5), eval_episodes=eval_episodes,
                                      eval_steps=500, env_steps=env_steps))
    settings["num_envs"] = num_envs
    t0 = time.time()
    runs, _ = trainer.init(jnp.stack([jax.random.key(seed + s) for s in range(seeds)]))
    history = [[] for _ in range(seeds)]
    while not trainer.done(runs):
        before = np.asarray(runs.env_steps)
        runs, logs = trainer.run_chunk(runs)
        for r, e in enumerate(episodes_from_logs(logs, before, num_envs)):
            history[r].extend(e["return"].tolist())
    jax.block_until_ready(runs)
    train_s = time.time() - t0
    ev = trainer.evaluate(runs, jax.random.key(seed + 10_007))
    returns = ev["return"].mean(1)
    solved_at, best = [], []
    for h in history:
        avg = moving_average(np.asarray(h if env_steps else h[:episodes]), 100)[99:]  # full windows only
        hit = np.nonzero(avg >= SOLVED)[0]
        solved_at.append(int(hit[0]) + 100 if hit.size else -1)
        best.append(float(avg.max()) if avg.size else float("nan"))
    return {"returns": returns, "solved": returns >= SOLVED, "solved_at": np.asarray(solved_at),
            "best_avg100": np.asarray(best), "train_s": train_s, "episodes": episodes, "config": settings,
            "env_steps": np.asarray(runs.env_steps)}


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m experiments.cartpole", description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=5, help="seeds trained side by side (default 5)")
    p.add_argument("--episodes", type=int, default=None, help="each seed's length in training episodes instead of "
                   "env steps")
    p.add_argument("--eval-episodes", type=int, default=100, help="greedy episodes per seed (default 100)")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--agent", default="d3qn", choices=AGENTS, help="d3qn (one env per seed) or ppo (8 envs per seed, "
                   f"rollouts of 128 steps, {PPO_ENV_STEPS:,} env steps per seed) (default d3qn)")
    p.add_argument("--env-steps", type=int, default=None, help="each seed's length in env steps (default: "
                   f"{D3QN_ENV_STEPS:,} for d3qn, {PPO_ENV_STEPS:,} for ppo)")
    args = p.parse_args(argv)
    if args.env_steps is not None and args.episodes is not None:
        print("error: give --env-steps or --episodes, not both", file=sys.stderr)
        return 2
    if args.episodes is not None:
        env_steps, episodes = 0, args.episodes
    else:
        env_steps = args.env_steps if args.env_steps is not None else (PPO_ENV_STEPS if args.agent == "ppo" else D3QN_ENV_STEPS)
        episodes = 1
        if env_steps < 1:
            print("error: --env-steps must be >= 1", file=sys.stderr)
            return 2
    for name in ("seeds", "episodes", "eval_episodes"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            print(f"error: --{name.replace('_', '-')} must be >= 1", file=sys.stderr)
            return 2
    from activeslam.runs.machine import machine_info

    out = train_cartpole(args.seeds, episodes, args.eval_episodes, args.seed, agent=args.agent, env_steps=env_steps)
    length = f"{env_steps:,} env steps" if env_steps else f"{episodes} episodes"
    print(f"{args.agent.upper()} on CartPole-v1, {length} x {args.seeds} seeds in {out['train_s']:.0f} s "
          f"({machine_info()})")
    print(f"| seed | solved at episode (100-episode mean >= {SOLVED:.0f}) | best 100-episode mean | "
          f"final greedy return (mean of {args.eval_episodes}) | env steps |")
    print("|---|---|---|---|---|")
    for s in range(args.seeds):
        at = out["solved_at"][s]
        print(f"| {args.seed + s} | {at if at >= 0 else 'not solved'} | {out['best_avg100'][s]:.1f} | "
              f"{out['returns'][s]:.1f} | {int(out['env_steps'][s]):,} |")
    print(f"solved (Gym's criterion) in {int((out['solved_at'] >= 0).sum())} of {args.seeds} seeds; final greedy "
          f"policy >= {SOLVED:.0f} in {int(out['solved'].sum())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
