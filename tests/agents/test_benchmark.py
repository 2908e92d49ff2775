"""The learner benchmark returns sensible rows."""

import pytest

from activeslam.bench.learner import benchmark_learner


def test_rows_for_each_n():
    rows = benchmark_learner([2], agent="dqn", mode="runs", steps=100, updates=50, repeats=1)
    (row,) = rows
    assert row["n"] == 2 and row["mode"] == "runs" and row["agent"] == "dqn"
    assert row["updates_per_s"] > 0 and row["env_steps_per_s"] > 0 and row["compile_s"] > 0
    # Two learners of one env each: twice the decisions of one learner.
    assert row["env_steps_per_s"] == pytest.approx(2 * row["learner_steps_per_s"])
    with pytest.raises(ValueError, match="mode"):
        benchmark_learner([1], mode="seeds")
