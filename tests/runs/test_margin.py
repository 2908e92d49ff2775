"""``--margin``: the weight of the DQfD margin term a heuristic-initialised deep agent keeps during
RL (the paper has none), inherited along ``--init-from`` and refused where no demonstrations are kept."""

import pytest

from activeslam.runs.build import build_agent
from activeslam.runs.config import ConfigError, ExperimentConfig
from activeslam.runs.experiment import run_experiment

TINY = dict(agent="dqn", map="env1", episodes=1, seeds=1, chunk_steps=200, eval_episodes=1, eval_every=0)


@pytest.mark.slow
def test_margin_reaches_the_learner_and_follows_init_from(tmp_path):
    assert build_agent(ExperimentConfig(**TINY))[0].config.demo_margin_weight == 1.0  # the default
    paper = ExperimentConfig(**TINY, margin=0.0)
    assert build_agent(paper)[0].config.demo_margin_weight == 0.0
    run_experiment(paper, str(tmp_path / "paper"), progress=False, print_fn=lambda s: None)
    on = ExperimentConfig(**dict(TINY, init_from=str(tmp_path / "paper")))
    assert on.effective_margin() == 0.0 and build_agent(on)[0].config.demo_margin_weight == 0.0
    with pytest.raises(ConfigError, match="keeps no heuristic demonstrations"):
        ExperimentConfig(**dict(TINY, init_from=str(tmp_path / "paper"), margin=1.0)).validate()
