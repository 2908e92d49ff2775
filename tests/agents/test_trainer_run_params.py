"""Runs of one program may step different env params (a sweep over any params leaf): each run
then matches the same run trained alone on its own params."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.agents.dqn import DQN, dqn_config
from activeslam.agents.envs import CartPole
from activeslam.agents.trainer import TrainConfig, Trainer, episodes_from_logs

ENV = CartPole()


def trainer(params, run_params=False):
    agent = DQN(dqn_config("dqn", init="random", hidden=(16, 16), buffer_size=512, batch_size=16, learning_starts=32,
                           target_update_period=50), ENV.num_actions)
    cfg = TrainConfig(episodes=5, chunk_steps=200, exploration_episodes=3, eval_episodes=2)
    return Trainer(ENV, params, agent, cfg, eval_params=ENV.default_params, run_params=run_params)


def lengths(t, seeds):
    runs, _ = t.init(jnp.stack([jax.random.key(s) for s in seeds]))
    out = [[] for _ in seeds]
    while not t.done(runs):
        before = np.asarray(runs.env_steps)
        runs, logs = t.run_chunk(runs)
        for r, ep in enumerate(episodes_from_logs(logs, before, 1)):
            out[r] += ep["length"].tolist()
    return runs, out


def test_each_run_steps_its_own_params_and_matches_training_alone():
    # A pole twice as heavy and a weaker push: the episodes differ between the two params.
    light, heavy = ENV.default_params, ENV.default_params.replace(masspole=0.3, force_mag=6.0)
    batch = jax.tree.map(lambda a, b: jnp.stack([jnp.asarray(a), jnp.asarray(b)]), light, heavy)
    together, l_together = lengths(trainer(batch, run_params=True), [1, 1])
    alone_light, l_light = lengths(trainer(light), [1])
    alone_heavy, l_heavy = lengths(trainer(heavy), [1])
    assert l_together[0] == l_light[0] and l_together[1] == l_heavy[0]
    assert l_light[0] != l_heavy[0]  # same seed, other physics: the params did reach the env
    chex.assert_trees_all_close(jax.tree.map(lambda x: x[1], together.agent.params), jax.tree.map(lambda x: x[0],
                                alone_heavy.agent.params), rtol=1e-4, atol=1e-6)


def test_run_params_need_one_set_per_run_and_shared_eval_params():
    batch = jax.tree.map(lambda a: jnp.stack([jnp.asarray(a)] * 3), ENV.default_params)
    with pytest.raises(ValueError, match="3 runs' params for 2 runs"):
        trainer(batch, run_params=True).init(jax.random.split(jax.random.key(0), 2))
    with pytest.raises(ValueError, match="eval_params"):
        Trainer(ENV, batch, DQN(dqn_config("dqn", init="random"), ENV.num_actions), TrainConfig(), run_params=True)
