"""``--set SCOPE.FIELD=VALUE``: parsed against the config dataclasses, applied to the envs a
run builds, recorded in config.json, and refused with one clear line when wrong."""

from __future__ import annotations

import json
import os

import pytest

from activeslam.runs.build import build_envs
from activeslam.runs.config import ConfigError, ExperimentConfig, defaults, parse_overrides
from activeslam.task.rewards import ETA


def test_overrides_are_coerced_to_their_fields_types():
    got = parse_overrides(["env.lidar_noise_std=0.02", "config.slam_particles=10", "filter.resample_threshold=0.5",
                           "env.odom_noise=0.1,0.0,0.1,0.0,0.0", "config.coverage=false", "env.max_steps=300"])
    assert got == {"env.lidar_noise_std": 0.02, "config.slam_particles": 10, "filter.resample_threshold": 0.5,
                   "env.odom_noise": [0.1, 0.0, 0.1, 0.0, 0.0], "config.coverage": False, "env.max_steps": 300}
    assert isinstance(got["config.slam_particles"], int) and isinstance(got["env.lidar_noise_std"], float)


@pytest.mark.parametrize("item, words", [
    ("env.lidar_noise=0.02", ["env.lidar_noise", "no field 'lidar_noise'", "lidar_noise_std"]),
    ("world.lidar_noise_std=0.02", ["unknown scope 'world'", "env.", "filter.", "config."]),
    ("env.lidar_noise_std=abc", ["env.lidar_noise_std", "finite number", "'abc'"]),
    ("env.lidar_noise_std=nan", ["env.lidar_noise_std", "finite number"]),
    ("env.lidar_noise_std=-0.1", ["env.lidar_noise_std", ">= 0"]),
    ("config.slam_particles=2.5", ["config.slam_particles", "integer"]),
    ("config.slam_particles=0", ["slam_particles must be >= 1"]),
    ("env.odom_noise=0.1,0.2", ["env.odom_noise", "5 comma-separated numbers"]),
    ("config.coverage=1", ["config.coverage", "true or false"]),
    ("lidar_noise_std=0.1", ["unknown scope"]),
    ("env.lidar_noise_std", ["SCOPE.FIELD=VALUE"]),
])
def test_a_bad_override_is_one_clear_error_naming_it(item, words):
    with pytest.raises(ConfigError) as err:
        parse_overrides([item])
    message = str(err.value)
    assert "\n" not in message
    for w in words:
        assert w in message


def test_overrides_reach_the_envs_a_run_builds():
    cfg = ExperimentConfig(log_uncertainty=True, overrides=parse_overrides(
        ["env.lidar_noise_std=0.02", "config.slam_particles=10", "filter.resample_threshold=0.5", "env.eta=0.003"]))
    env, params, eval_env, eval_params = build_envs(cfg.validate())
    assert env.config.slam and env.config.slam_particles == 10 and not env.config.coverage
    assert float(params.lidar_noise_std) == pytest.approx(0.02) and float(eval_params.lidar_noise_std) == pytest.approx(0.02)
    assert float(params.filter.resample_threshold) == 0.5
    assert float(params.reward.eta) == pytest.approx(0.003)
    # The filter's no-return range still follows the lidar's.
    assert float(params.filter.max_range) == float(params.lidar_max_range)
    assert eval_env.config.coverage and eval_env.config.slam_particles == 10
    default_env, default_params, _, _ = build_envs(ExperimentConfig())
    assert float(default_params.lidar_noise_std) == pytest.approx(0.01) and float(default_params.reward.eta) == ETA


def test_eta_is_given_once():
    with pytest.raises(ConfigError, match="both set eta"):
        ExperimentConfig(reward="aug", eta=0.1, overrides={"env.eta": 0.2}).validate()
    with pytest.raises(ConfigError, match="finite"):
        ExperimentConfig(reward="aug", eta=float("inf")).validate()


def test_the_cli_defaults_are_the_configs():
    from experiments.train import DEFAULTS, parser

    assert DEFAULTS == defaults()
    assert defaults()["episodes"] == ExperimentConfig().episodes
    assert "--set" in parser().format_help()


@pytest.mark.slow
def test_train_records_overrides_in_config_json_and_refuses_a_bad_one(tmp_path, capsys):
    from experiments.train import main

    bad = main(["--set", "env.lidar_noise=0.1", "--workdir", str(tmp_path / "bad")])
    assert bad == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "env.lidar_noise" in err[0]
    assert not os.path.exists(tmp_path / "bad")
    rc = main(["--episodes", "1", "--seeds", "1", "--eval-episodes", "1", "--chunk-steps", "200", "--no-progress",
               "--set", "env.lidar_noise_std=0.02", "--set", "config.slam_particles=10", "--workdir", str(tmp_path / "ok")])
    assert rc == 0
    stored = json.loads((tmp_path / "ok" / "config.json").read_text())
    assert stored["overrides"] == {"env.lidar_noise_std": 0.02, "config.slam_particles": 10}
    # A resume with other overrides is refused, naming the flag.
    again = main(["--resume", "--workdir", str(tmp_path / "ok"), "--set", "env.lidar_noise_std=0.03"])
    assert again == 2
    assert "overrides" in capsys.readouterr().err


def test_evaluate_refuses_a_bad_override(tmp_path, capsys):
    from experiments.evaluate import main

    assert main(["--workdir", str(tmp_path), "--set", "filter.nope=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "filter.nope" in err[0] and "resample_threshold" in err[0]
