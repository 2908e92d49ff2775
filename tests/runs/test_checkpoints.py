"""``load_policy``: a workdir's learners from its checkpoint and config.json, without envs."""

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.runs.checkpoints import load_policy
from activeslam.runs.config import ExperimentConfig
from activeslam.runs.experiment import restore_experiment, run_experiment


def test_load_policy_restores_exactly_the_trained_learners(tmp_path):
    cfg = ExperimentConfig(agent="dqn,ddqn", episodes=2, seeds=2, chunk_steps=200, eval_episodes=1)
    out = run_experiment(cfg, str(tmp_path), progress=False, print_fn=lambda s: None)
    policy = load_policy(str(tmp_path))
    assert policy.labels == [("dqn", 0), ("dqn", 1), ("ddqn", 0), ("ddqn", 1)]
    assert policy.config == cfg.resolved()
    trained = out["state"].agent
    same = jax.tree.map(lambda a, b: bool(np.array_equal(np.asarray(a), np.asarray(b))), policy.states, trained)
    assert jax.tree.all(same)
    # The greedy actions are the trained learners' (what evaluation runs).
    obs = jax.random.uniform(jax.random.key(0), (4, 7, 100), minval=0.1, maxval=10.0)
    act = jax.vmap(policy.agent.greedy_action)
    _, runs, _ = restore_experiment(str(tmp_path))
    np.testing.assert_array_equal(act(policy.states, obs), act(runs.agent, obs))
    assert jnp.asarray(act(policy.states, obs)).shape == (4, 7)
