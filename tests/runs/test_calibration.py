"""η calibrated to the filter (activeslam.runs.calibration): the rule, the term it gives along a
heuristic rollout it was not computed from, and ``--eta calibrated`` on the train CLI."""

import json
import math

import numpy as np
import pytest

from activeslam.runs.calibration import RULE, calibrate, calibrate_config, heuristic_runs, term
from activeslam.runs.config import ConfigError, ExperimentConfig
from activeslam.uncertainty import CRITERIA, criterion_key, reward_form
from experiments import calibrate as calibrate_cli
from experiments import train as train_cli


@pytest.fixture(scope="module")
def rollouts():
    """Heuristic episodes in env1 to calibrate on (seed 0) and others to check on (seed 1)."""
    return heuristic_runs("env1", 4, 300, seed=0), heuristic_runs("env1", 4, 300, seed=1)


@pytest.mark.parametrize("criterion", list(CRITERIA))
def test_the_calibrated_term_varies_along_a_fresh_heuristic_rollout(rollouts, criterion):
    fit, check = rollouts
    c = calibrate("env1", criterion, runs=fit)
    f_fit = np.asarray(reward_form(criterion, fit[criterion_key(criterion)][fit["alive"]]), np.float64)
    assert c["eta"] == pytest.approx(math.atanh(0.5) * np.median(f_fit), rel=1e-9)
    t = term(c["eta"], f_fit)  # the rule: 0.5 at the median decision, above it on half the decisions
    assert (t > 0.5 + 1e-9).mean() <= 0.5 <= (t >= 0.5 - 1e-9).mean()
    assert c["rule"] == RULE and c["decisions"] == int(fit["alive"].sum())
    # Along every episode of the rollout it was not computed from, the term spans at least
    # 0.3 between its 5 % and 95 % percentiles: it carries information, it is not a constant.
    for e in range(check["alive"].shape[0]):
        f = reward_form(criterion, check[criterion_key(criterion)][e][check["alive"][e]])
        t = term(c["eta"], f)
        assert np.percentile(t, 95) - np.percentile(t, 5) >= 0.3, (criterion, e)


def test_at_the_papers_eta_the_d_opt_term_is_a_constant(rollouts):
    fit, _ = rollouts
    t = term(0.01, fit["d_opt"][fit["alive"]])
    assert (t > 0.99).mean() > 0.9  # why the calibration exists


def test_entropy_enters_as_exp_h(rollouts):
    fit, _ = rollouts
    h = fit["entropy"][fit["alive"]]
    assert (h < 0).all()  # this filter's Σ: a negative entropy, so tanh(eta / H) would not be in [0, 1]
    np.testing.assert_allclose(np.asarray(reward_form("entropy", h)), np.exp(h), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(reward_form("d", h)), h)  # a variance enters as it is


def test_calibrate_config_refuses_runs_it_cannot_measure():
    with pytest.raises(ConfigError, match="only applies to --reward aug"):
        calibrate_config(ExperimentConfig(agent="dqn"))
    with pytest.raises(ConfigError, match="not --train-maps"):
        calibrate_config(ExperimentConfig(agent="dqn", reward="aug", train_maps="maze:2"))
    with pytest.raises(ConfigError, match="eta_rule"):
        ExperimentConfig(reward="aug", eta_rule="by hand").validate()
    with pytest.raises(ConfigError, match="finite number"):
        ExperimentConfig(reward="aug", eta="large").validate()


@pytest.mark.slow
def test_train_cli_records_the_calibrated_eta_and_its_rule(tmp_path, capsys):
    workdir = tmp_path / "run"
    rc = train_cli.main(["--agent", "qlearning", "--reward", "aug", "--eta", "calibrated", "--episodes", "2",
                         "--seeds", "1", "--eval-episodes", "1", "--workdir", str(workdir), "--no-progress"])
    assert rc == 0
    cfg = json.loads((workdir / "config.json").read_text())
    c = calibrate_config(ExperimentConfig(agent="qlearning", reward="aug"))
    assert cfg["eta"] == pytest.approx(c["eta"], rel=1e-9) and cfg["criterion"] == "entropy"
    assert cfg["eta_rule"].startswith("calibrated: " + RULE)
    assert "eta calibrated:" in capsys.readouterr().out


def test_train_cli_refuses_a_bad_eta(capsys):
    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--reward", "aug", "--eta", "big"])
    assert exc.value.code == 2
    assert "expected a number or 'calibrated'" in capsys.readouterr().err
    assert train_cli.main(["--eta", "calibrated"]) == 2  # R_F has no uncertainty term
    assert "only applies to --reward aug" in capsys.readouterr().err


def test_calibrate_cli_writes_its_table(tmp_path, capsys):
    out = tmp_path / "SWEEPS.md"
    assert calibrate_cli.main(["--criteria", "d,entropy", "--episodes", "2", "--steps", "50", "--out", str(out)]) == 0
    text = out.read_text()
    assert "<!-- calibration:start -->" in text and RULE in text
    rows = [line for line in text.splitlines() if line.startswith("| env1 |")]
    assert [r.split(" | ")[1] for r in rows] == ["d", "entropy"]
    with pytest.raises(SystemExit):
        calibrate_cli.main(["--criteria", "x"])
    assert "unknown 'x'" in capsys.readouterr().err
