"""PPO: GAE and the clipped losses against hand values, the rollout trainer (one compilation,
learning CartPole), and PPO through the experiment runner (resume equals an uninterrupted run)."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.agents.envs import CartPole
from activeslam.agents.losses import clipped_surrogate, gae, value_loss
from activeslam.agents.networks import actor_critic, orthonormal_columns
from activeslam.agents.ppo import PPO, PPOConfig
from activeslam.agents.trainer import RolloutTrainer, TrainConfig, episodes_from_logs
from activeslam.runs.config import ConfigError, ExperimentConfig
from activeslam.runs.experiment import restore_experiment, run_experiment


def test_gae_by_hand_cut_at_collisions_and_bootstrapped_through_truncation():
    # One env: step 1 collides (no bootstrap, and the sum stops there), step 2 is truncated by the
    # time limit (bootstrapped from the final observation's value, the sum stops), step 3 is the
    # rollout's last step (bootstrapped).
    reward = jnp.array([1.0, 2.0, 3.0, 4.0])
    value = jnp.array([0.5, 1.0, 1.5, 2.0])
    next_value = jnp.array([1.0, 1.5, 7.0, 3.0])
    terminated = jnp.array([False, True, False, False])
    done = jnp.array([False, True, True, False])
    adv, ret = gae(reward, value, next_value, terminated, done, 0.9, 0.5)
    # delta = [1 + 0.9 - 0.5, 2 - 1, 3 + 6.3 - 1.5, 4 + 2.7 - 2] = [1.4, 1.0, 7.8, 4.7]
    np.testing.assert_allclose(adv, [1.4 + 0.45 * 1.0, 1.0, 7.8, 4.7], rtol=1e-6)
    np.testing.assert_allclose(ret, np.asarray(adv) + np.asarray(value), rtol=1e-6)


def test_gae_matches_a_numpy_loop_per_env():
    rng = np.random.default_rng(0)
    t, e, gamma, lam = 7, 3, 0.97, 0.8
    r, v, nv = (rng.normal(size=(t, e)).astype(np.float32) for _ in range(3))
    term = rng.random((t, e)) < 0.2
    done = term | (rng.random((t, e)) < 0.2)
    adv, _ = gae(jnp.asarray(r), jnp.asarray(v), jnp.asarray(nv), jnp.asarray(term), jnp.asarray(done), gamma, lam)
    want = np.zeros((t, e))
    for j in range(e):
        a = 0.0
        for i in reversed(range(t)):
            delta = r[i, j] + gamma * (1 - term[i, j]) * nv[i, j] - v[i, j]
            a = delta + gamma * lam * (1 - done[i, j]) * a
            want[i, j] = a
    np.testing.assert_allclose(adv, want, rtol=1e-5, atol=1e-6)


def test_clipped_surrogate_by_hand():
    ratio = jnp.array([0.5, 1.0, 1.5, 1.5])
    adv = jnp.array([1.0, -1.0, 2.0, -2.0])
    # min(rA, clip(r, 0.8, 1.2) A) = [min(0.5, 0.8), -1, min(3, 2.4), min(-3, -2.4)] = [0.5, -1, 2.4, -3]
    assert float(clipped_surrogate(ratio, adv, 0.2)) == pytest.approx(-(0.5 - 1.0 + 2.4 - 3.0) / 4, rel=1e-6)
    # The clip takes no gradient where it binds: d/dr at r = 1.5, A = 2 is 0; at r = 1.5, A = -2 it is -A/4.
    g = jax.grad(lambda r: clipped_surrogate(r, adv, 0.2))(ratio)
    np.testing.assert_allclose(g, [-0.25, 0.25, 0.0, 0.5], rtol=1e-6)


def test_value_loss_by_hand_plain_and_clipped():
    value, old, ret = jnp.array([1.0, 3.0]), jnp.array([2.0, 2.0]), jnp.array([0.0, 0.0])
    assert float(value_loss(value, old, ret)) == pytest.approx(0.5 * (1 + 9) / 2)
    # clipped V = [2 - 0.5, 2 + 0.5]; max([1, 9], [2.25, 6.25]) = [2.25, 9]
    assert float(value_loss(value, old, ret, 0.5)) == pytest.approx(0.5 * (2.25 + 9) / 2)


def test_actor_critic_orthogonal_init_and_shapes():
    net = actor_critic(3, (64, 64), input_scale=0.1)
    params = net.init(jax.random.key(0), jnp.zeros(100))
    logits, value = net.apply(params, jnp.ones((5, 100)))
    assert logits.shape == (5, 3) and value.shape == (5,)
    w = np.asarray(params["params"]["policy_hidden_0"]["kernel"])  # 100 x 64: orthonormal columns, scale sqrt 2
    np.testing.assert_allclose(w.T @ w, 2.0 * np.eye(64), atol=1e-4)
    head = np.asarray(params["params"]["policy_out"]["kernel"])
    np.testing.assert_allclose(head.T @ head, 1e-4 * np.eye(3), atol=1e-8)
    assert all(not np.any(np.asarray(p["bias"])) for p in params["params"].values())


def test_orthonormal_columns_match_numpys_qr_with_a_positive_diagonal():
    a = np.random.default_rng(0).normal(size=(100, 64)).astype(np.float32)
    q, r = np.linalg.qr(a.astype(np.float64))
    q = q * np.sign(np.diag(r))
    np.testing.assert_allclose(orthonormal_columns(jnp.asarray(a)), q, atol=2e-5)


def test_the_actor_critic_initialises_batched_over_runs():
    # LAPACK's QR as batched custom calls in one program deadlocked XLA's CPU pool here (2 cores).
    net = actor_critic(3, (64, 64), input_scale=0.1)
    params = jax.jit(jax.vmap(lambda k: net.init(k, jnp.zeros(100))))(jax.random.split(jax.random.key(0), 3))
    w = np.asarray(params["params"]["value_hidden_1"]["kernel"])
    np.testing.assert_allclose(w[1].T @ w[1], 2.0 * np.eye(64), atol=1e-4)
    assert not np.allclose(w[0], w[1])  # each run its own draw


def _cartpole_trainer(episodes=400, num_envs=8, steps=64, **kw):
    env = CartPole()
    agent = PPO(PPOConfig(num_steps=steps, **kw), env.num_actions)
    return RolloutTrainer(env, env.default_params, agent,
                          TrainConfig(episodes=episodes, num_envs=num_envs, chunk_steps=4 * steps, eval_episodes=5))


def test_the_rollout_update_compiles_once_and_a_finished_run_stops():
    trainer = _cartpole_trainer(episodes=30)
    traces = []
    update = trainer.agent.update
    trainer.agent.update = lambda *a, **k: (traces.append(1), update(*a, **k))[1]
    runs, _ = trainer.init(jax.random.split(jax.random.key(0), 2))
    before = None
    for _ in range(3):
        runs, logs = trainer.run_chunk(runs)
        if before is None:
            before = jax.device_get(runs.agent.updates)
    assert len(traces) == 1  # traced once (under vmap and scan), then reused
    assert trainer.done(runs)  # 30 short random episodes of 8 envs end within the first chunk
    updates = np.asarray(runs.agent.updates)
    np.testing.assert_array_equal(updates, before)  # nothing learns once its episodes are done
    assert np.all(updates % PPOConfig().updates_per_iteration == 0)
    logged = np.asarray(logs.updated)
    assert logged.shape == (2, 4 * 64) and not logged.any()


def test_ppo_learns_cartpole():
    trainer = _cartpole_trainer(episodes=600, num_envs=8, steps=128)
    runs, _ = trainer.init(jax.random.split(jax.random.key(1), 2))
    history = [[], []]
    while not trainer.done(runs):
        before = np.asarray(runs.env_steps)
        runs, logs = trainer.run_chunk(runs)
        for r, e in enumerate(episodes_from_logs(logs, before, 8)):
            history[r].extend(e["return"].tolist())
    for h in history:
        first, last = np.mean(h[:50]), np.mean(h[550:600])
        assert first < 40 and last > 100, (first, last)  # random play lasts about 22 steps


def test_rollout_trainer_checks_its_shapes():
    env = CartPole()
    with pytest.raises(ValueError, match="multiple of the rollout length"):
        RolloutTrainer(env, env.default_params, PPO(PPOConfig(num_steps=64), 2), TrainConfig(chunk_steps=100))
    with pytest.raises(ValueError, match="minibatches"):
        RolloutTrainer(env, env.default_params, PPO(PPOConfig(num_steps=5, minibatches=4), 2),
                       TrainConfig(chunk_steps=10, num_envs=3))
    with pytest.raises(ValueError, match="gae_lambda"):
        PPOConfig(gae_lambda=1.5)


PPO_TINY = dict(agent="ppo", preset="scaled", num_envs=8, map="env1", episodes=40, seeds=2, chunk_steps=20,
                eval_episodes=1, eval_every=3, checkpoint_every=1)


@pytest.mark.parametrize("flags, message", [
    (dict(init="heuristic"), "random initialisation"),
    (dict(updates_per_step=2), "once per rollout"),
    (dict(loss="huber"), "not to ppo"),
    (dict(chunk_steps=30), "multiple of ppo's rollout length 20"),
    (dict(agent="ppo,d3qn"), "ppo trains alone"),
])
def test_ppo_flags_are_checked(flags, message):
    with pytest.raises(ConfigError, match=message):
        ExperimentConfig(**{**PPO_TINY, **flags}).validate()


@pytest.mark.slow
def test_a_resumed_ppo_run_ends_exactly_like_an_uninterrupted_one(tmp_path):
    cfg = ExperimentConfig(**PPO_TINY)
    full = run_experiment(cfg, str(tmp_path / "full"), progress=False, print_fn=lambda s: None)
    part = tmp_path / "part"
    stopped = run_experiment(cfg, str(part), progress=False, stop_after_chunks=2, print_fn=lambda s: None)
    assert stopped["stopped_at_chunk"] == 2
    resumed = run_experiment(cfg, str(part), resume=True, progress=False, print_fn=lambda s: None)
    chex.assert_trees_all_equal(jax.device_get(full["state"]), jax.device_get(resumed["state"]))
    assert [r["return"] for r in full["runs"]] == [r["return"] for r in resumed["runs"]]
    assert all(r["updates"] > 0 and r["updates"] % 16 == 0 for r in full["runs"])
    _, restored, labels = restore_experiment(str(part))
    assert labels == [("ppo", 0), ("ppo", 1)]
    chex.assert_trees_all_equal(jax.device_get(restored.agent.params), jax.device_get(full["state"].agent.params))
