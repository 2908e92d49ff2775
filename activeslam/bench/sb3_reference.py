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
