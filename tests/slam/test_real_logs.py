"""The filter on the Radish CARMEN logs in ../shared (skipped where they are absent; slow).

Odometry corrupted by 5 % translational and 5 % rotational noise plus a 0.02 rad/m yaw
bias (seed 0), 5 particles, 0.05 m cells. gmapping gets about 0.21 m ATE on Intel with
such a corruption, dead reckoning about 20 m (docs of shared/reference/anchors.md).
Run with ``pytest -m slow tests/slam/test_real_logs.py -s`` to see the figures.
"""

from pathlib import Path

import pytest

from activeslam.slam.offline import run_carmen_log

LOGS = Path(__file__).resolve().parents[3] / "shared" / "data" / "carmen"
CORRUPTION = (0.05, 0.05, 0.02)


def _run(name, tmp_path):
    path = LOGS / f"{name}-corrected.log.gz"
    if not path.exists():
        pytest.skip(f"{path} is absent")
    summary = run_carmen_log(path, tmp_path, odom_noise=CORRUPTION, noise_seed=0, seed=0)
    f, d = summary["ate_filter"], summary["ate_dead_reckoning"]
    print(
        f"\n{name}: filter ATE {f['rmse']:.3f} m (max {f['max']:.2f}), dead reckoning {d['rmse']:.2f} m, "
        f"{summary['resamples']} resamplings, {summary['scans_per_s']:.0f} scans/s"
    )
    assert (tmp_path / "trajectory.tum").exists() and (tmp_path / "map.pgm").exists()
    return summary


@pytest.mark.slow
@pytest.mark.skipif(not LOGS.exists(), reason="../shared/data/carmen is absent")
def test_intel_with_corrupted_odometry(tmp_path):
    summary = _run("intel", tmp_path)
    assert summary["ate_dead_reckoning"]["rmse"] > 10.0
    assert summary["ate_filter"]["rmse"] <= 0.4


@pytest.mark.slow
@pytest.mark.skipif(not LOGS.exists(), reason="../shared/data/carmen is absent")
@pytest.mark.parametrize("name", ["aces", "csail"])
def test_other_logs_are_reported(name, tmp_path):
    # Reported, not yet held to a bound: with 5 particles and this corruption the filter
    # still loses track on these (scans ~1 m apart, long corridors); it must at least
    # beat dead reckoning.
    summary = _run(name, tmp_path)
    assert summary["ate_filter"]["rmse"] < summary["ate_dead_reckoning"]["rmse"]
