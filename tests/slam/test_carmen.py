"""CARMEN logs: reading and writing, and the offline pipeline on a log made by the simulator."""

import gzip
import math

import jax
import numpy as np
import pytest

from activeslam.bench.synthetic_logs import simulate_drive, write_drive_log
from activeslam.slam import io
from activeslam.slam.carmen import CarmenError, CarmenLog, read_carmen, write_carmen
from activeslam.slam.offline import corrupt_odometry
from activeslam.world import WorldEnv


def test_round_trip_plain_and_gzip(tmp_path):
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.1, 10, (4, 7)).round(3)
    poses = rng.normal(size=(4, 3))
    odom = rng.normal(size=(4, 3))
    t = np.arange(4) * 0.5 + 10
    for name in ("a.log", "a.log.gz"):
        path = write_carmen(tmp_path / name, ranges, poses, odom, t)
        log = read_carmen(path)
        np.testing.assert_allclose(log.ranges, ranges, atol=1e-3)
        np.testing.assert_allclose(log.poses, poses, atol=1e-6)
        np.testing.assert_allclose(log.odometry, odom, atol=1e-6)
        np.testing.assert_allclose(log.timestamps, t)
        assert log.odom_messages.shape == (4, 4)
    with gzip.open(tmp_path / "a.log.gz", "rt") as f:
        assert "FLASER 7" in f.read()


def test_reads_a_radish_style_log(tmp_path):
    text = (
        "# message formats defined: PARAM SYNC ODOM FLASER\n"
        "PARAM robot_frontlaser_offset 0.0 nohost 0\n"
        "ODOM 0 0 0 0 0 0 0.000246 pippo 0.000246\n"
        "FLASER 3 1.5 2.0 81.83 0.6 -0.03 -0.35 0.6 -0.03 -0.35 32.9068 pippo 32.9068\n"
        "NEFF 15\n"
    )
    (tmp_path / "r.log").write_text(text)
    log = read_carmen(tmp_path / "r.log")
    assert log.n_scans == 1 and log.n_beams == 3
    np.testing.assert_allclose(log.ranges[0], [1.5, 2.0, 81.83], rtol=1e-6)
    np.testing.assert_allclose(log.poses[0], [0.6, -0.03, -0.35])
    assert log.timestamps[0] == pytest.approx(32.9068)


@pytest.mark.parametrize(
    "line, message",
    [("FLASER 3 1 2 0 0 0 0 0 0 1 h 1", "malformed FLASER"), ("ODOM 1 2", "malformed ODOM"), ("FLASER x", "malformed")],
)
def test_malformed_lines_name_the_file_and_line(tmp_path, line, message):
    path = tmp_path / "bad.log"
    path.write_text("# c\n" + line + "\n")
    with pytest.raises(CarmenError, match=rf"bad.log:2: {message}"):
        read_carmen(path)


def test_no_scan_is_an_error(tmp_path):
    (tmp_path / "e.log").write_text("ODOM 0 0 0 0 0 0 0 h 0\n")
    with pytest.raises(CarmenError, match="no FLASER"):
        read_carmen(tmp_path / "e.log")


def beam_angles(n_beams):
    empty = np.zeros((0, 3))
    return CarmenLog(np.zeros((1, n_beams), np.float32), empty, empty, np.zeros(0), np.zeros((0, 4))).beam_angles()


def test_beam_angles_for_even_and_odd_counts():
    a = beam_angles(180)
    assert a[1] - a[0] == pytest.approx(math.radians(1.0), rel=1e-5) and a[0] == pytest.approx(-math.radians(89.5), rel=1e-6)
    b = beam_angles(361)
    assert b[0] == pytest.approx(-math.pi / 2, rel=1e-6) and b[-1] == pytest.approx(math.pi / 2, rel=1e-6)
    assert b[1] - b[0] == pytest.approx(math.radians(0.5), rel=1e-5)


def test_odometry_corruption_is_seeded_and_biased():
    inc = np.tile([0.5, 0.0, 0.0], (2000, 1))
    a = corrupt_odometry(inc, (0.05, 0.05, 0.02), seed=3)
    np.testing.assert_array_equal(a, corrupt_odometry(inc, (0.05, 0.05, 0.02), seed=3))
    assert not np.array_equal(a, corrupt_odometry(inc, (0.05, 0.05, 0.02), seed=4))
    assert a[:, 2].mean() == pytest.approx(0.02 * 0.5, abs=1e-4)  # yaw bias, no rotation noise on a straight line
    assert a[:, 0].std() == pytest.approx(0.05 * 0.5, rel=0.1)


@pytest.fixture(scope="module")
def simulated_log(tmp_path_factory):
    """A 150-decision env1 drive written as a CARMEN log (its odometry: the env's noisy one)."""
    drive = simulate_drive(jax.random.key(7), 150, "env1", env=WorldEnv(coverage=False))
    assert not drive.collided
    path = write_drive_log(tmp_path_factory.mktemp("log") / "env1.log.gz", drive)
    return path, drive


def test_simulated_log_reads_back(simulated_log):
    path, drive = simulated_log
    log = read_carmen(path)
    assert log.n_scans == 151 and log.n_beams == 100
    np.testing.assert_allclose(log.ranges, drive.ranges, atol=1e-3)
    np.testing.assert_allclose(log.beam_angles(), drive.beam_angles, atol=1e-6)


def test_slam_log_pipeline_on_the_simulated_log(simulated_log, tmp_path):
    from experiments.slam_log import main

    path, drive = simulated_log
    summary = main([str(path), "--out", str(tmp_path), "--usable-range", "9.99"])
    # One TUM line per scan, with the scans' own timestamps.
    stamps, poses = io.read_tum(tmp_path / "trajectory.tum")
    assert len(stamps) == 151
    np.testing.assert_allclose(stamps, np.arange(151) * drive.action_time, atol=1e-6)
    assert np.hypot(*(poses[0, :2] - drive.poses[0, :2])) < 1e-6
    # The map: a map_server YAML + PGM whose walls are where the world's are.
    import yaml

    doc = yaml.safe_load((tmp_path / "map.yaml").read_text())
    assert doc["image"] == "map.pgm" and doc["resolution"] == pytest.approx(0.05)
    raw = (tmp_path / "map.pgm").read_bytes()
    assert raw.startswith(b"P5\n")
    assert (tmp_path / "map.png").stat().st_size > 10_000
    # The filter beats dead reckoning on this log.
    assert summary["ate_filter"]["rmse"] < 0.7 * summary["ate_dead_reckoning"]["rmse"]
    # 0.161 m with the log motion model (srr = srt = str = stt = 0.05, params_for_log); it was
    # just under 0.15 m with the ROS defaults (0.1 0.2 0.1 0.2). One short drive, one seed.
    assert summary["ate_filter"]["rmse"] < 0.2
