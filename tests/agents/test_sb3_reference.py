"""The Stable-Baselines3 reference of the learner benchmark times a real, short run."""

import math

import pytest

from activeslam.bench.sb3_reference import sb3_missing


def test_missing_note_names_the_extra_or_is_none():
    note = sb3_missing()
    assert note is None or ("'.[bench]'" in note and "\n" not in note)


@pytest.mark.slow
def test_tiny_timing_gives_positive_finite_rates():
    pytest.importorskip("stable_baselines3")
    from activeslam.bench.sb3_reference import benchmark_sb3_dqn

    row = benchmark_sb3_dqn("env1", steps=200, updates=50, env_steps=50, learning_starts=100)
    for key in ("env_steps_per_s", "updates_per_s", "gym_env_steps_per_s"):
        assert math.isfinite(row[key]) and row[key] > 0, key
    assert row["impl"] == "sb3" and row["agent"] == "dqn" and row["threads"] == 1
