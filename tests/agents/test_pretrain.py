"""Heuristic initialisation: Monte-Carlo targets, and a network that acts like the heuristic."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.agents.dqn import DQN, dqn_config
from activeslam.agents.envs import CartPole
from activeslam.agents.pretrain import PretrainConfig, heuristic_rollouts
from activeslam.agents.trainer import TrainConfig, Trainer

ENV = CartPole()


def lean_policy(obs):
    """Push toward the side the pole falls to: keeps CartPole up for a while."""
    return (obs[2] + 0.5 * obs[3] > 0).astype(jnp.int32)


def test_rollout_returns_are_discounted_and_cut_at_terminals():
    cfg = PretrainConfig(num_envs=3, horizon=300, tail=100, behaviour_epsilon=0.3)
    data = jax.jit(lambda k: heuristic_rollouts(k, ENV, ENV.default_params, lean_policy, cfg, 0.9))(jax.random.key(0))
    data = jax.tree.map(np.asarray, data)
    assert data["ret"].shape == (3 * 200,)
    assert data["terminated"].any()  # ε-random pushes topple it now and then
    full = heuristic_rollouts(jax.random.key(0), ENV, ENV.default_params, lean_policy,
                              PretrainConfig(num_envs=3, horizon=300, tail=0, behaviour_epsilon=0.3), 0.9)
    reward = np.asarray(full["reward"]).reshape(3, 300)
    term = np.asarray(full["terminated"]).reshape(3, 300)
    expected = np.zeros((3, 300))
    for e in range(3):
        g = 0.0
        for t in reversed(range(300)):
            g = reward[e, t] + 0.9 * (1 - term[e, t]) * g
            expected[e, t] = g
    np.testing.assert_allclose(data["ret"].reshape(3, 200), expected[:, :200], rtol=1e-5)
    # The expert label is the heuristic's action, whatever was taken.
    np.testing.assert_array_equal(data["expert"], np.asarray(jax.vmap(lean_policy)(jnp.asarray(data["obs"]))))
    assert 0.05 < (data["action"] != data["expert"]).mean() < 0.25


def test_pretrained_network_acts_like_the_heuristic():
    pre = PretrainConfig(num_envs=4, horizon=600, tail=200, updates=1500)
    agent = DQN(dqn_config("d3qn", hidden=(32,), pretrain=pre), ENV.num_actions)
    trainer = Trainer(ENV, ENV.default_params, agent, TrainConfig(episodes=1, eval_episodes=5), init_policy=lean_policy)
    runs, metrics = trainer.init(jax.random.split(jax.random.key(0), 2))
    assert np.all(np.asarray(metrics["pretrain_agreement"]) > 0.8)
    np.testing.assert_array_equal(np.asarray(runs.agent.params["params"]["value_out"]["kernel"]),
                                  np.asarray(runs.agent.target_params["params"]["value_out"]["kernel"]))
    random_runs, _ = Trainer(ENV, ENV.default_params, agent, TrainConfig(episodes=1, eval_episodes=5)).init(
        jax.random.split(jax.random.key(0), 2))
    pretrained = trainer.evaluate(runs, jax.random.key(1))["return"].mean()
    untrained = trainer.evaluate(random_runs, jax.random.key(1))["return"].mean()
    assert pretrained > 100 and pretrained > 3 * untrained


@pytest.mark.slow
def test_pretrained_d3qn_drives_env1_like_the_heuristic():
    from activeslam.policies.heuristic import reactive_action
    from activeslam.task import ActiveSLAMEnv, TaskConfig

    env = ActiveSLAMEnv(TaskConfig(coverage=False))
    eval_env = ActiveSLAMEnv(TaskConfig(coverage=True))
    agent = DQN(dqn_config("d3qn"), env.num_actions, input_scale=0.1)
    trainer = Trainer(env, env.make_params("env1"), agent, TrainConfig(episodes=1, eval_episodes=3),
                      eval_env=eval_env, eval_params=eval_env.make_params("env1"), init_policy=reactive_action)
    runs, metrics = trainer.init(jax.random.split(jax.random.key(0), 5))
    assert np.all(np.asarray(metrics["pretrain_agreement"]) > 0.85)
    ev = trainer.evaluate(runs, jax.random.key(1))
    # Most pre-trained seeds already cover env1 without a collision, before any RL.
    assert (ev["success"].all(1) & ~ev["collision"].any(1)).sum() >= 3


def test_demonstrations_are_kept_and_their_margin_loss_is_added_during_rl():
    """DQfD's J = J_TD + λ J_E: the demonstrations of the pre-training stay in the state and the
    update's loss exceeds the TD loss by exactly λ times the large-margin loss on them."""
    from activeslam.agents.losses import large_margin_loss
    from activeslam.agents.types import Transition

    pre = PretrainConfig(num_envs=2, horizon=60, tail=20, updates=50, batch_size=32)
    cfg = dqn_config("d3qn", hidden=(8,), pretrain=pre, demo_margin_weight=0.5, batch_size=16)
    assert cfg.demo_size == 2 * 40 and dqn_config("d3qn", init="random").demo_size == 0
    assert dqn_config("d3qn", demo_margin_weight=0.0).demo_size == 0
    agent = DQN(cfg, ENV.num_actions)
    state = agent.init(jax.random.key(0), jnp.zeros(4))
    state, _ = agent.pretrain(state, jax.random.key(1), ENV, ENV.default_params, lean_policy)
    assert state.demo_obs.shape == (80, 4)
    np.testing.assert_array_equal(state.demo_action, np.asarray(jax.vmap(lean_policy)(state.demo_obs)))
    rng = np.random.default_rng(0)
    batch = Transition(obs=jnp.asarray(rng.normal(size=(16, 4)), jnp.float32), action=jnp.asarray(rng.integers(0, 2, 16)),
                       reward=jnp.ones(16), next_obs=jnp.asarray(rng.normal(size=(16, 4)), jnp.float32),
                       terminated=jnp.zeros(16, bool))
    demo = (state.demo_obs[:16], state.demo_action[:16])
    w = jnp.ones(16)
    with_demo, _ = agent.loss(state.params, state.target_params, batch, w, state.hyper, demo)
    without, _ = agent.loss(state.params, state.target_params, batch, w, state.hyper)
    margin = large_margin_loss(agent.network.apply(state.params, demo[0]), demo[1], pre.margin)
    assert float(margin) > 0  # a real difference to detect
    np.testing.assert_allclose(float(with_demo - without), 0.5 * float(margin), rtol=1e-5, atol=1e-6)
