"""The learner benchmark returns sensible rows."""

import numpy as np
import pytest

from activeslam.bench.learner import benchmark_learner


@pytest.mark.slow
def test_rows_for_each_n():
    rows = benchmark_learner([2], agent="dqn", mode="runs", steps=100, updates=50, repeats=1)
    (row,) = rows
    assert row["n"] == 2 and row["mode"] == "runs" and row["agent"] == "dqn"
    assert row["updates_per_s"] > 0 and row["env_steps_per_s"] > 0 and row["compile_s"] > 0
    # Two learners of one env each: twice the decisions of one learner.
    assert row["env_steps_per_s"] == pytest.approx(2 * row["learner_steps_per_s"])
    with pytest.raises(ValueError, match="mode"):
        benchmark_learner([1], mode="seeds")


@pytest.mark.slow
def test_the_soak_runs_the_training_loop_and_samples_memory():
    from activeslam.bench.soak import soak
    from experiments.benchmark import soak_section

    r = soak(3 * 32 * 16, num_envs=32, chunk_steps=16, sample_s=0.05)
    assert r["chunks"] == 3 and r["env_steps"] == 3 * 32 * 16
    t = np.asarray(r["samples"])[:, 0]
    assert (np.diff(t) >= 0).all() and len(t) >= 3
    assert 0 <= r["warm_s"] <= t[-1]
    assert r["rss_end_mb"] > 100  # JAX and XLA alone are bigger than this
    # The replay buffer (scaled preset, 200,000 transitions of 2 x 100 floats) is live on the device.
    assert r["live_start_mb"] > 200_000 * 2 * 100 * 4 / 2**20
    text = soak_section(r, "test machine", "python -m experiments.benchmark soak")
    assert f"{r['env_steps']:,} env steps in 3 chunks" in text and "| host (RSS) |" in text
