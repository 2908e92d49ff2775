"""An η sweep in one program (``ExperimentConfig.etas``): one run per η and seed, each on its own
env params, the runs of a seed under one key, and ``--init-from`` tiled over the η values."""

import csv

import numpy as np
import pytest

from activeslam.runs.build import build
from activeslam.runs.config import ConfigError, ExperimentConfig
from activeslam.runs.experiment import run_experiment

ETAS = (1e-6, 1e-2)
TINY = dict(agent="dqn", map="env1", reward="aug", episodes=2, seeds=2, chunk_steps=200, eval_episodes=1,
            eval_every=0, init="random")


def _episodes(workdir):
    with open(workdir / "episodes.csv") as f:
        return list(csv.DictReader(f))


def test_runs_order_labels_and_params():
    cfg = ExperimentConfig(**dict(TINY, etas=ETAS))
    assert cfg.run_etas() == [1e-6, 1e-6, 1e-2, 1e-2]
    trainer, keys, hypers, labels = build(cfg)
    assert labels == [("dqn η=1e-06", 0), ("dqn η=1e-06", 1), ("dqn η=0.01", 0), ("dqn η=0.01", 1)]
    assert trainer.run_params
    np.testing.assert_allclose(np.asarray(trainer.env_params.reward.eta), [1e-6, 1e-6, 1e-2, 1e-2], rtol=1e-6)
    # Runs of one seed share its key: common random numbers across the η values.
    import jax

    data = np.asarray(jax.random.key_data(keys))
    np.testing.assert_array_equal(data[0], data[2])
    assert not np.array_equal(data[0], data[1])
    assert ExperimentConfig(**dict(TINY, etas=ETAS)).resolved().eta is None


def test_each_run_earns_its_own_eta(tmp_path):
    run_experiment(ExperimentConfig(**dict(TINY, etas=ETAS)), str(tmp_path / "sweep"), progress=False,
                   print_fn=lambda s: None)
    eps = _episodes(tmp_path / "sweep")
    first = {(e["agent"], e["seed"]): e for e in eps if e["episode"] == "1"}
    for seed in ("0", "1"):
        small, large = first[("dqn η=1e-06", seed)], first[("dqn η=0.01", seed)]
        # Before the first update (1,000 replay items) both runs of a seed act alike: the same R_F...
        assert small["return"] == large["return"] and small["length"] == large["length"]
        # ...and R_aug's term, tanh(eta / D-opt), is larger on every step with the larger eta.
        bonus = lambda e: float(e["learn_return"]) - float(e["return"])  # noqa: E731
        steps = int(small["length"]) - int(small["collision"])
        assert 0 <= bonus(small) < bonus(large) <= steps + 1e-3


@pytest.mark.slow
def test_init_from_gives_every_eta_the_seeds_source(tmp_path):
    base = dict(TINY, reward="extrinsic", episodes=1)
    run_experiment(ExperimentConfig(**base), str(tmp_path / "base"), progress=False, print_fn=lambda s: None)
    cfg = ExperimentConfig(**dict(TINY, init=None, init_from=str(tmp_path / "base"), etas=ETAS, episodes=1))
    assert cfg.run_source() == [0, 1, 0, 1]
    s = run_experiment(cfg, str(tmp_path / "sweep"), progress=False, print_fn=lambda s: None)
    assert [(r["agent"], r["seed"]) for r in s["runs"]] == [("dqn η=1e-06", 0), ("dqn η=1e-06", 1),
                                                              ("dqn η=0.01", 0), ("dqn η=0.01", 1)]


@pytest.mark.parametrize("fields, match", [
    (dict(etas=ETAS, reward="extrinsic"), "only applies to --reward aug"),
    (dict(etas=ETAS, eta=0.01), "both set eta"),
    (dict(etas=(1e-3, 1e-3)), "distinct finite"),
    (dict(etas=(1e-3, -1.0)), "distinct finite"),
    (dict(etas=(1.0001e-3, 1.0002e-3)), "print alike"),
    (dict(etas=ETAS, train_maps="maze:2"), "cannot share a program"),
])
def test_bad_sweeps_are_refused(fields, match):
    with pytest.raises(ConfigError, match=match):
        ExperimentConfig(**dict(TINY, **fields)).validate()
