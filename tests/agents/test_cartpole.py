"""The pure-JAX CartPole-v1 against Gymnasium's equations, and the learner solving it (slow)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.agents.envs import CartPole
from activeslam.agents.envs.cartpole import CartPoleState


def gymnasium_step(s, action):
    """Gymnasium 1.0 CartPoleEnv.step (euler), written out."""
    x, x_dot, theta, theta_dot = s
    force = 10.0 if action == 1 else -10.0
    cos, sin = math.cos(theta), math.sin(theta)
    temp = (force + 0.05 * theta_dot**2 * sin) / 1.1
    theta_acc = (9.8 * sin - cos * temp) / (0.5 * (4.0 / 3.0 - 0.1 * cos**2 / 1.1))
    x_acc = temp - 0.05 * theta_acc * cos / 1.1
    return (x + 0.02 * x_dot, x_dot + 0.02 * x_acc, theta + 0.02 * theta_dot, theta_dot + 0.02 * theta_acc)


def test_dynamics_match_gymnasium():
    env = CartPole()
    params = env.default_params
    rng = np.random.default_rng(0)
    step = jax.jit(env.step)
    for _ in range(20):
        s = tuple(rng.uniform(-0.2, 0.2, 4))
        a = int(rng.integers(2))
        state = CartPoleState(*[jnp.float32(v) for v in s], time=jnp.int32(0))
        obs, _, reward, terminated, truncated, _ = step(jax.random.key(0), state, a, params)
        np.testing.assert_allclose(obs, gymnasium_step(s, a), rtol=1e-5, atol=1e-6)
        assert float(reward) == 1.0 and not bool(truncated)


def test_reset_termination_and_time_limit():
    env = CartPole()
    params = env.default_params
    obs, state = env.reset(jax.random.key(3), params)
    assert obs.shape == (4,) and np.all(np.abs(obs) <= 0.05)
    tipped = state.replace(theta=jnp.float32(0.21))
    assert bool(env.step(jax.random.key(0), tipped, 1, params)[3])
    late = state.replace(time=jnp.int32(499))
    _, _, _, terminated, truncated, _ = env.step(jax.random.key(0), late, 1, params)
    assert bool(truncated) and not bool(terminated)


def test_cli_takes_one_length_and_rejects_bad_ones(capsys):
    from experiments.cartpole import main

    assert main(["--episodes", "5", "--env-steps", "1000"]) == 2
    assert "not both" in capsys.readouterr().err
    assert main(["--env-steps", "0"]) == 2
    assert main(["--episodes", "0"]) == 2
    assert main(["--seeds", "0"]) == 2
    assert "must be >= 1" in capsys.readouterr().err


@pytest.mark.slow
def test_d3qn_solves_cartpole():
    """The lidar robot's D3QN (dueling, double-Q, PER, RMSProp) on CartPole-v1 with the defaults of
    ``python -m experiments.cartpole`` (500,000 env steps per seed, the step size annealed): Gym's
    criterion (a 100-episode training mean >= 475) and a final greedy mean >= 475 in at least 4 of 5
    seeds (measured on seeds 0-9: Gym's criterion in 10 of 10, the final greedy policy in 9 of 10,
    docs/LEARNERS.md)."""
    from experiments.cartpole import SOLVED, train_cartpole

    out = train_cartpole(seeds=5, eval_episodes=20)
    assert int((out["solved_at"] >= 0).sum()) >= 4, out
    assert int((out["returns"] >= SOLVED).sum()) >= 4, out["returns"]


@pytest.mark.slow
def test_ppo_solves_cartpole():
    """PPO, 8 envs per seed, 2 M env steps: the final greedy policy scores >= 475 in at least 4 of
    5 seeds (``python -m experiments.cartpole --agent ppo --seeds 5`` measured 5 of 5, docs/LEARNERS.md)."""
    from experiments.cartpole import PPO_ENV_STEPS, SOLVED, train_cartpole

    out = train_cartpole(seeds=5, agent="ppo", env_steps=PPO_ENV_STEPS, eval_episodes=20)
    assert int((out["returns"] >= SOLVED).sum()) >= 4, out["returns"]
