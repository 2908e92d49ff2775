"""The fused trainer: determinism, independence of runs, variants, bootstrapping, ε, devices."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.agents.dqn import DQN, dqn_config
from activeslam.agents.envs import CartPole
from activeslam.agents.schedules import linear_epsilon
from activeslam.agents.trainer import TrainConfig, Trainer, episodes_from_logs

ENV = CartPole()


def small_trainer(agent="dqn", episodes=6, chunk_steps=150, num_envs=1, **agent_overrides):
    over = dict(init="random", hidden=(16,) if agent == "d3qn" else (16, 16), buffer_size=512, batch_size=16,
                learning_starts=32, target_update_period=50)
    over.update(agent_overrides)
    agent = DQN(dqn_config(agent, **over), ENV.num_actions)
    cfg = TrainConfig(episodes=episodes, num_envs=num_envs, chunk_steps=chunk_steps, exploration_episodes=3, eval_episodes=2)
    return Trainer(ENV, ENV.default_params, agent, cfg)


def train(trainer, seeds, hypers=None):
    runs, _ = trainer.init(jnp.stack([jax.random.key(s) for s in seeds]), hypers)
    all_logs = []
    while not trainer.done(runs):
        before = np.asarray(runs.env_steps)
        runs, logs = trainer.run_chunk(runs)
        all_logs.append(episodes_from_logs(logs, before, trainer.config.num_envs))
    returns = [np.concatenate([chunk[r]["return"] for chunk in all_logs]) for r in range(len(seeds))]
    return runs, returns


def run_slice(runs, r):
    return jax.tree.map(lambda x: np.asarray(x[r]), runs)


def test_same_seed_twice_gives_identical_runs():
    a, ra = train(small_trainer("d3qn"), [3])
    b, rb = train(small_trainer("d3qn"), [3])
    chex.assert_trees_all_equal(run_slice(a, 0), run_slice(b, 0))
    np.testing.assert_array_equal(ra[0], rb[0])
    c, _ = train(small_trainer("d3qn"), [4])
    assert not np.array_equal(np.asarray(a.agent.params["params"]["value_out"]["kernel"]),
                              np.asarray(c.agent.params["params"]["value_out"]["kernel"]))


def test_a_run_depends_on_its_seed_only_not_on_neighbours_or_chunking():
    short, r_short = train(small_trainer("d3qn", chunk_steps=150), [5, 7, 9])
    long, r_long = train(small_trainer("d3qn", chunk_steps=400), [5, 7, 9])
    # Chunking changes nothing, bit for bit (finished runs are frozen, not stepped on).
    chex.assert_trees_all_equal(short, long)
    # A different batch of neighbours may change XLA's fusion, hence the last bits of the
    # floats, but not the run.
    alone, r_alone = train(small_trainer("d3qn", chunk_steps=150), [7])
    chex.assert_trees_all_close(run_slice(alone, 0).agent.params, run_slice(long, 1).agent.params, rtol=1e-4, atol=1e-6)
    np.testing.assert_array_equal(r_alone[0], r_long[1])
    together = long
    # Every run stopped at exactly its episode budget, whatever its neighbours did.
    np.testing.assert_array_equal(np.asarray(together.episodes), [6, 6, 6])
    assert len(set(np.asarray(together.env_steps).tolist())) > 1


def test_dqn_and_ddqn_share_one_program_and_match_separate_runs():
    t = small_trainer("dqn")
    hypers = [t.agent.hyper(dqn_config("dqn")), t.agent.hyper(dqn_config("ddqn"))]
    both, _ = train(t, [1, 1], hypers)
    dqn, _ = train(small_trainer("dqn"), [1])
    ddqn, _ = train(small_trainer("ddqn"), [1])
    chex.assert_trees_all_close(run_slice(both, 0).agent.params, run_slice(dqn, 0).agent.params, rtol=1e-6, atol=1e-7)
    chex.assert_trees_all_close(run_slice(both, 1).agent.params, run_slice(ddqn, 0).agent.params, rtol=1e-6, atol=1e-7)
    assert not np.allclose(np.asarray(both.agent.params["params"]["Dense_2"]["kernel"][0]),
                           np.asarray(both.agent.params["params"]["Dense_2"]["kernel"][1]))


def test_truncation_is_bootstrapped_and_next_obs_is_pre_reset():
    params = ENV.default_params.replace(max_steps=16)  # random play falls after ~20 steps
    agent = DQN(dqn_config("dqn", init="random", buffer_size=200, learning_starts=10**6), ENV.num_actions)
    trainer = Trainer(ENV, params, agent, TrainConfig(episodes=10**6, chunk_steps=200, epsilon_end=1.0))
    runs, _ = trainer.init(jax.random.split(jax.random.key(0), 1))
    runs, logs = trainer.run_chunk(runs)
    items = jax.tree.map(lambda x: np.asarray(x[0]), runs.agent.replay.items)
    done = np.asarray(logs.done[0, :, 0])
    term = np.asarray(logs.terminated[0, :, 0])
    truncated = done & ~term
    assert truncated.any() and term.any()
    np.testing.assert_array_equal(items.terminated, term)  # truncations are stored as non-terminal
    for t in range(199):
        same = np.array_equal(items.next_obs[t], items.obs[t + 1])
        assert same == (not done[t])  # at an episode end s' is the final obs, not the reset one


def test_epsilon_follows_the_per_episode_schedule():
    trainer = small_trainer("dqn", episodes=8, chunk_steps=300)
    runs, _ = trainer.init(jax.random.split(jax.random.key(2), 1))
    runs, logs = trainer.run_chunk(runs)
    done = np.asarray(logs.done[0, :, 0])
    completed = np.concatenate([[0], np.cumsum(done)[:-1]])  # episodes completed before each step
    expected = np.asarray([linear_epsilon(e, 1.0, 0.02, 3) for e in completed])
    np.testing.assert_allclose(np.asarray(logs.epsilon[0])[: len(expected)], expected, rtol=1e-6)


def test_several_envs_per_learner():
    trainer = small_trainer("d3qn", episodes=12, num_envs=4)
    runs, returns = train(trainer, [0, 1])
    assert np.all(np.asarray(runs.episodes) >= 12)
    assert int(runs.agent.replay.size[0]) == min(512, int(runs.env_steps[0]))
    assert all(len(r) >= 12 for r in returns)


def test_progress_reports_from_inside_a_chunk_change_no_number():
    quiet = small_trainer(chunk_steps=150)
    loud = small_trainer(chunk_steps=150)
    loud.progress_every = 25
    ticks = []
    loud.on_progress = lambda t, eps: ticks.append((t, sorted(eps.tolist())))
    runs_q, ret_q = train(quiet, [0, 1])
    runs_l, ret_l = train(loud, [0, 1])
    chex.assert_trees_all_equal(run_slice(runs_q, slice(None)), run_slice(runs_l, slice(None)))
    assert all(np.array_equal(a, b) for a, b in zip(ret_q, ret_l))
    chunks = len(ticks) // 6
    assert chunks >= 1 and len(ticks) == 6 * chunks  # one report per 25 steps of every 150-step chunk
    assert [t for t, _ in ticks[:6]] == [25, 50, 75, 100, 125, 150]
    # Episodes reported never decrease within a chunk and end at the chunk's count.
    per_run = np.asarray([eps for _, eps in ticks[:6]])
    assert (np.diff(per_run, axis=0) >= 0).all()


def test_a_budget_of_env_steps_ends_runs_and_schedules_epsilon_by_steps():
    over = dict(init="random", hidden=(16,), buffer_size=512, batch_size=16, learning_starts=32, target_update_period=50)
    agent = DQN(dqn_config("d3qn", **over), ENV.num_actions)
    cfg = TrainConfig(episodes=10**6, num_envs=4, chunk_steps=64, env_steps=1000, exploration_fraction=0.5)
    trainer = Trainer(ENV, ENV.default_params, agent, cfg)
    runs, _ = trainer.init(jnp.stack([jax.random.key(0), jax.random.key(1)]))
    chunks = []
    while not trainer.done(runs):
        runs, logs = trainer.run_chunk(runs)
        chunks.append(jax.device_get(logs))
    # 250 lockstep steps of 4 envs reach 1,000 env steps; the run holds from then on.
    np.testing.assert_array_equal(np.asarray(runs.env_steps), [1000, 1000])
    active = np.concatenate([c.active for c in chunks], axis=1)
    assert active.shape == (2, 256) and active[:, :250].all() and not active[:, 250:].any()
    # ε falls linearly over the first half of the budget (500 env steps = 125 steps), then stays.
    eps = np.concatenate([c.epsilon for c in chunks], axis=1)[0]
    want = [float(linear_epsilon(4 * t, 1.0, 0.02, 500)) for t in range(250)]
    np.testing.assert_allclose(eps[:250], want, rtol=1e-5)
    assert eps[130:250] == pytest.approx(0.02, rel=1e-5)


def test_an_annealed_step_size_scales_each_update_by_the_run_left():
    """``anneal_lr``: the update at progress p moves the parameters (1 - p) times as far as the
    un-annealed one (RMSProp's direction does not depend on the step size), and not at all at
    p = 1; without it, progress changes nothing."""
    over = dict(init="random", hidden=(16,), buffer_size=64, batch_size=16, learning_starts=16, prioritized=False)
    trainer = small_trainer("d3qn", chunk_steps=40, **over)
    runs, _ = trainer.init(jnp.stack([jax.random.key(0)]))
    runs, _ = trainer.run_chunk(runs)  # fills the replay
    state = jax.tree.map(lambda x: x[0], runs.agent)
    key = jax.random.key(7)

    def moved(agent, progress):
        new, _ = agent.update(state, key, jnp.float32(0.4), jnp.bool_(True), jnp.float32(progress))
        return jax.tree.map(lambda a, b: np.asarray(a - b), new.params, state.params)

    plain = trainer.agent
    annealed = DQN(dqn_config("d3qn", **dict(over, hidden=(16,), target_update_period=50, anneal_lr=True)),
                   ENV.num_actions)
    full = moved(plain, 0.0)
    assert max(float(np.abs(x).max()) for x in jax.tree.leaves(full)) > 0
    chex.assert_trees_all_close(moved(plain, 0.75), full)
    chex.assert_trees_all_close(moved(annealed, 0.0), full)
    chex.assert_trees_all_close(moved(annealed, 0.75), jax.tree.map(lambda x: 0.25 * x, full), rtol=1e-5, atol=1e-7)
    chex.assert_trees_all_close(moved(annealed, 1.0), jax.tree.map(np.zeros_like, full))


def test_starting_from_a_network_of_other_shapes_is_refused():
    from activeslam.agents.types import check_same_shapes

    tree = {"w": np.zeros((3, 4)), "b": np.zeros(4)}
    check_same_shapes(tree, {"w": np.ones((3, 4)), "b": np.ones(4)})  # values may differ
    with pytest.raises(ValueError, match="other shapes"):
        check_same_shapes(tree, {"w": np.zeros((3, 5)), "b": np.zeros(5)})
    with pytest.raises(ValueError, match="other shapes"):
        check_same_shapes(tree, {"w": np.zeros((3, 4))})
    narrow, wide = small_trainer("d3qn", hidden=(16,)), small_trainer("d3qn", hidden=(32,))
    a, _ = narrow.init(jnp.stack([jax.random.key(0)]))
    b, _ = wide.init(jnp.stack([jax.random.key(0)]))
    one = lambda runs: jax.tree.map(lambda x: x[0], runs.agent)  # noqa: E731
    with pytest.raises(ValueError, match="other shapes"):
        narrow.agent.transfer(one(a), one(b))
