"""The reference learner of the learner benchmark: Stable-Baselines3's DQN (PyTorch).

:func:`benchmark_sb3_dqn` times SB3's DQN with the paper's network and Table 2
hyper-parameters on the Gymnasium adapter (``activeslam/ActiveSLAM-v0``, coverage off, as
the fused trainer trains), one environment, one gradient update per environment step.
SB3 and PyTorch are an optional extra (``pip install -e '.[bench]'``); they are imported
only when the function runs, and :func:`sb3_missing` says which one is absent.

Example::

    note = sb3_missing()
    if note is None:
        row = benchmark_sb3_dqn("env1", steps=2_000)
        print(row["env_steps_per_s"], row["updates_per_s"])

What SB3 runs differs from the fused DQN in ways that cost next to nothing: the Huber loss
(SB3 has no MSE option), PyTorch's RMSprop (ε outside the square root), the observation
unscaled (metres, as the adapter returns them) and gradient clipping left on but set so
high that it never clips.
"""

from __future__ import annotations

import importlib.util
import os
import time

import numpy as np

#: The optional extra that brings in SB3 and PyTorch (pyproject.toml).
EXTRA = "bench"


def sb3_missing() -> str | None:
    """None when SB3 and PyTorch import; otherwise a one-line note naming the extra to install."""
    absent = [name for name in ("torch", "stable_baselines3") if importlib.util.find_spec(name) is None]
    if not absent:
        return None
    return (
        f"{' and '.join(absent)} not installed: skipping the Stable-Baselines3 DQN reference "
        f"(pip install -e '.[{EXTRA}]')"
    )


def benchmark_sb3_dqn(
    map: str = "env1",
    *,
    steps: int = 5_000,
    updates: int = 1_000,
    env_steps: int = 2_000,
    repeats: int = 1,
    epsilon: float = 0.02,
    learning_starts: int = 1_000,
    threads: int = 1,
    seed: int = 0,
) -> dict:
    """Time SB3's DQN on the Gymnasium adapter in ``map``, one env, one update per step.

    The model is SB3's ``DQN("MlpPolicy")`` with two hidden layers of 24 LeakyReLU(0.01)
    units, lr 0.00025, RMSprop (decay 0.9, eps 1e-6), γ 0.99, buffer 20 000, batch 64,
    ``train_freq=1``, ``gradient_steps=1`` and a hard target update every 10 000 steps.
    A first ``learn`` call of ``learning_starts`` steps fills the replay (random actions,
    no updates; untimed); the timed ``learn`` call then runs ``steps`` more, each one
    acting (ε-greedy with ε fixed at ``epsilon``: the network's forward pass on almost
    every step, as after the paper's annealing), stepping the env, storing the transition
    and doing one gradient update.

    Args:
      map: the adapter's ``map`` (coverage off).
      steps: environment steps of each timed ``learn`` call (after the warm-up).
      updates: gradient updates of each timed update-only call (``model.train``).
      env_steps: environment steps of the adapter-only timing (random actions).
      repeats: timed calls of each kind; the best is kept.
      epsilon: exploration rate during the timed steps (fixed, not annealed).
      learning_starts: SB3's warm-up (environment steps before the first update).
      threads: PyTorch's intra-op threads, at most the machine's cores; restored after.
        Default 1: a 24-unit network gains nothing from more, and PyTorch's spinning
        OpenMP workers run some 20 times slower when another process holds a core.
      seed: SB3's and the environment's seed.
    Returns:
      ``impl`` ("sb3"), ``agent`` ("dqn"), ``n`` (1), ``env_steps_per_s`` (end to end:
      acting, env, replay, one update per step; environment steps per second),
      ``updates_per_s`` (``model.train`` alone: replay sampling and the gradient step;
      updates per second), ``gym_env_steps_per_s`` (the adapter alone, random actions),
      ``setup_s`` (construction and warm-up, seconds), ``threads``, ``learning_starts``,
      ``epsilon``, ``sb3_version`` and ``torch_version``.
    Raises:
      ModuleNotFoundError: SB3 or PyTorch is missing (see :func:`sb3_missing`).
    """
    import gymnasium
    import stable_baselines3
    import torch
    from stable_baselines3 import DQN

    from activeslam.task.gym_adapter import ENV_ID

    if steps < 1 or updates < 1 or env_steps < 1 or repeats < 1:
        raise ValueError("steps, updates, env_steps and repeats must be positive")
    previous_threads = torch.get_num_threads()
    n_threads = max(1, min(int(threads), os.cpu_count() or 1))
    torch.set_num_threads(n_threads)
    try:
        t0 = time.perf_counter()
        env = gymnasium.make(ENV_ID, map=map, coverage=False)
        model = DQN(
            "MlpPolicy",
            env,
            learning_rate=0.00025,
            buffer_size=20_000,
            learning_starts=learning_starts,
            batch_size=64,
            gamma=0.99,
            train_freq=1,
            gradient_steps=1,
            target_update_interval=10_000,
            exploration_initial_eps=epsilon,
            exploration_final_eps=epsilon,
            max_grad_norm=1e30,  # SB3 always clips; the paper does not
            policy_kwargs=dict(
                net_arch=[24, 24],
                activation_fn=torch.nn.LeakyReLU,  # negative slope 0.01, as our networks
                optimizer_class=torch.optim.RMSprop,
                optimizer_kwargs=dict(alpha=0.9, eps=1e-6),
            ),
            seed=seed,
            device="cpu",
            verbose=0,
        )
        model.learn(total_timesteps=learning_starts)  # fills the replay; no update yet
        model.learn(total_timesteps=min(steps, 100), reset_num_timesteps=False)  # first updates
        setup_s = time.perf_counter() - t0

        learn_s = []
        for _ in range(repeats):
            t = time.perf_counter()
            model.learn(total_timesteps=steps, reset_num_timesteps=False)
            learn_s.append(time.perf_counter() - t)

        train_s = []
        for _ in range(repeats):
            t = time.perf_counter()
            model.train(gradient_steps=updates, batch_size=model.batch_size)
            train_s.append(time.perf_counter() - t)

        probe = gymnasium.make(ENV_ID, map=map, coverage=False)
        probe.reset(seed=seed)
        probe.step(0)  # compiled already; one step for the env checker's first-call checks
        env_s = []
        for _ in range(repeats):
            t = time.perf_counter()
            for i in range(env_steps):
                _, _, terminated, truncated, _ = probe.step(i % 3)
                if terminated or truncated:
                    probe.reset()
            env_s.append(time.perf_counter() - t)
        probe.close()
        env.close()
    finally:
        torch.set_num_threads(previous_threads)
    return {
        "impl": "sb3",
        "agent": "dqn",
        "n": 1,
        "env_steps_per_s": steps / min(learn_s),
        "updates_per_s": updates / min(train_s),
        "gym_env_steps_per_s": env_steps / min(env_s),
        "setup_s": setup_s,
        "threads": n_threads,
        "learning_starts": learning_starts,
        "epsilon": epsilon,
        "sb3_version": stable_baselines3.__version__,
        "torch_version": torch.__version__,
    }


def _first_reach(times: list[float], steps: list[int], returns: list[float], target: float, window: int = 100):
    """(seconds, env steps) at the first episode end where the mean of the last ``window``
    episode returns reaches ``target``, counting full windows only (an early lucky episode
    is not a learned return); (None, None) if it never does."""
    r = np.asarray(returns, dtype=np.float64)
    if r.size < window:
        return None, None
    total = np.concatenate([[0.0], np.cumsum(r)])
    means = (total[window:] - total[:-window]) / window  # means[i]: episodes i .. i + window - 1
    hit = np.nonzero(means >= target - 1e-6 * max(1.0, abs(target)))[0]  # the summation order's rounding
    if not hit.size:
        return None, None
    end = int(hit[0]) + window - 1
    return float(times[end]), int(steps[end])


def sb3_ppo_curve(map: str = "env1", *, env_steps: int = 2_000_000, threads: int = 1, seed: int = 0) -> dict:
    """Train SB3's PPO with its defaults (``PPO("MlpPolicy", env)``: 2,048-step rollouts,
    minibatches of 64, 10 epochs, lr 3e-4, two 64-unit tanh layers per head, observations
    unscaled) for ``env_steps`` on an SB3 VecEnv (``make_vec_env``, one env, SB3's default)
    over the Gymnasium adapter in ``map`` (coverage off, as the fused trainer trains).

    Returns ``episode_s`` (seconds from the model's construction at each episode's end),
    ``episode_env_steps``, ``episode_return`` (lists, one entry per finished episode),
    ``final_return`` (the mean of the last 100 episode returns: SB3's ``ep_rew_mean`` at the
    end), ``env_steps`` (trained), ``train_s``, ``threads``, ``sb3_version``, ``torch_version``.
    """
    import stable_baselines3
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    from activeslam.task.gym_adapter import ENV_ID

    if env_steps < 1:
        raise ValueError(f"env_steps must be >= 1, got {env_steps}")
    curve = {"episode_s": [], "episode_env_steps": [], "episode_return": []}

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:  # the Monitor wrapper's summary at an episode's end
                    curve["episode_s"].append(time.perf_counter() - t0)
                    curve["episode_env_steps"].append(int(self.num_timesteps))
                    curve["episode_return"].append(float(info["episode"]["r"]))
            return True

    previous_threads = torch.get_num_threads()
    n_threads = max(1, min(int(threads), os.cpu_count() or 1))
    torch.set_num_threads(n_threads)
    try:
        t0 = time.perf_counter()
        env = make_vec_env(ENV_ID, n_envs=1, seed=seed, env_kwargs=dict(map=map, coverage=False))
        model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
        model.learn(total_timesteps=env_steps, callback=Record())
        train_s = time.perf_counter() - t0
        env.close()
    finally:
        torch.set_num_threads(previous_threads)
    returns = curve["episode_return"]
    return {**curve, "final_return": float(np.mean(returns[-100:])) if returns else float("nan"),
            "env_steps": int(model.num_timesteps), "train_s": train_s, "threads": n_threads, "sb3_version": stable_baselines3.__version__,
            "torch_version": torch.__version__}


def fused_ppo_curve(map: str = "env1", *, env_steps: int = 3_000_000, target: float | None = None,
                    chunk_steps: int = 20, seed: int = 0) -> dict:
    """Train the fused PPO of ``python -m experiments.train --agent ppo --preset scaled`` (one
    seed, 4,096 envs) for ``env_steps`` in ``map``, timing every chunk from the trainer's
    construction (compilation included); a chunk of ``chunk_steps`` lockstep steps (20: one
    rollout and its update) is the timing's resolution. With ``target``, stops at the first chunk end where
    the mean of the last 100 finished training episodes reaches it.

    Returns ``episode_s`` (the wall time of the chunk in which each episode ended),
    ``episode_env_steps``, ``episode_return``, ``compile_s`` (the first chunk, compiling
    included), ``train_s``, ``num_envs``.
    """
    import jax

    from activeslam.agents.trainer import episodes_from_logs
    from activeslam.runs.build import build
    from activeslam.runs.config import ExperimentConfig

    t0 = time.perf_counter()
    config = ExperimentConfig(agent="ppo", preset="scaled", map=map, seeds=1, seed=seed, env_steps=env_steps,
                              chunk_steps=chunk_steps)
    trainer, keys, hypers, _ = build(config)
    runs, _ = trainer.init(keys, hypers)
    curve = {"episode_s": [], "episode_env_steps": [], "episode_return": []}
    compile_s = None
    while not trainer.done(runs):
        before = np.asarray(runs.env_steps)
        runs, logs = trainer.run_chunk(runs)
        episodes = episodes_from_logs(logs, before, trainer.config.num_envs)[0]
        now = time.perf_counter() - t0  # the logs are on the host: the chunk has finished
        compile_s = now if compile_s is None else compile_s
        curve["episode_s"].extend([now] * len(episodes["return"]))
        curve["episode_env_steps"].extend(episodes["env_steps"].tolist())
        curve["episode_return"].extend(episodes["return"].tolist())
        if target is not None and len(curve["episode_return"]) >= 100 and \
                np.mean(curve["episode_return"][-100:]) >= target:
            break
    jax.block_until_ready(runs)
    return {**curve, "compile_s": compile_s, "train_s": time.perf_counter() - t0,
            "num_envs": trainer.config.num_envs}


def ppo_wall_clock_ratio(map: str = "env1", *, sb3_env_steps: int = 2_000_000, fused_env_steps: int = 20_000_000,
                         threads: int = 1, seed: int = 0, save_to: str | os.PathLike | None = None) -> dict:
    """Wall-clock to SB3 PPO's final return, SB3 against the fused PPO, measured in one call.

    SB3's PPO trains first (:func:`sb3_ppo_curve`, its defaults, ``sb3_env_steps``); its
    final return (the mean of its last 100 training episodes) is the target. The fused PPO
    (:func:`fused_ppo_curve`) then trains until the mean of its last 100 training episodes
    reaches the target (or ``fused_env_steps`` run out). Each side's time to the target is
    the first episode end where its 100-episode mean reaches it, from the learner's
    construction (the fused side's compilation included).

    Returns ``target``, ``sb3`` and ``fused`` (the curves), ``sb3_s`` / ``fused_s`` and
    ``sb3_env_steps_to`` / ``fused_env_steps_to`` (time and env steps to the target; None
    if never), and ``ratio`` (``sb3_s / fused_s``; None if the fused PPO never reached it).
    With ``save_to``, SB3's curve is written there as JSON as soon as it is in (an hour of
    training is not lost if the fused half fails), and the whole result at the end.
    """
    import json
    import pathlib

    def save(result: dict) -> None:
        if save_to is not None:
            path = pathlib.Path(save_to)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(result))

    sb3 = sb3_ppo_curve(map, env_steps=sb3_env_steps, threads=threads, seed=seed)
    save({"sb3": sb3})
    target = sb3["final_return"]
    fused = fused_ppo_curve(map, env_steps=fused_env_steps, target=target, seed=seed)
    sb3_s, sb3_to = _first_reach(sb3["episode_s"], sb3["episode_env_steps"], sb3["episode_return"], target)
    fused_s, fused_to = _first_reach(fused["episode_s"], fused["episode_env_steps"], fused["episode_return"], target)
    result = {"target": target, "sb3": sb3, "fused": fused, "sb3_s": sb3_s, "fused_s": fused_s,
              "sb3_env_steps_to": sb3_to, "fused_env_steps_to": fused_to,
              "ratio": (sb3_s / fused_s) if fused_s else None}
    save(result)
    return result
