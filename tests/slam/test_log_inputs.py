"""``experiments.slam_log`` on bad input: one line ``error: ...`` naming the file (and line), exit
status 2, the filter never started and ``--out`` untouched; bad range readings read as no-returns."""

import dataclasses
import gzip
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from activeslam.bench.synthetic_logs import simulate_drive, write_drive_log
from activeslam.slam import io, offline
from activeslam.slam.carmen import write_carmen
from activeslam.slam.offline import atomic_output_dir
from activeslam.world import WorldEnv
from experiments.slam_log import main

ROOT = Path(__file__).resolve().parents[2]
NO_RETURN = 10.0  # the simulated lidar's max range: the fixture's logs hold one such reading
FAST = ["--particles", "2", "--matcher-iters", "4", "--free-samples", "4", "--usable-range", "9.99"]
BAD_READINGS = {(3, 10): np.nan, (5, 20): np.inf, (7, 30): -1.0, (9, 40): 0.0}


@pytest.fixture(scope="module")
def drive():
    """A 20-decision env1 drive; scan 0 beam 0 set to the no-return value."""
    d = simulate_drive(jax.random.key(3), 20, "env1", env=WorldEnv(coverage=False))
    assert not d.collided and d.ranges.max() < NO_RETURN
    ranges = d.ranges.copy()
    ranges[0, 0] = NO_RETURN
    return dataclasses.replace(d, ranges=ranges)


@pytest.fixture(scope="module")
def corrected_log(drive, tmp_path_factory):
    """The drive as a "corrected" log: its odometry equals its poses."""
    path = tmp_path_factory.mktemp("logs") / "env1-corrected.log"
    return write_drive_log(path, dataclasses.replace(drive, odom_poses=drive.poses))


@pytest.fixture
def no_filter(monkeypatch):
    """Fail loudly if the filter starts: every check must come before it."""

    def run_filter_on_log(*args, **kwargs):
        raise AssertionError("the filter ran")

    monkeypatch.setattr(offline, "run_filter_on_log", run_filter_on_log)


def refused(capsys, argv) -> str:
    """The one stderr line of a run that must exit with status 2."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def flaser(n, ranges="1.0", pose="0 0 0", odom="0 0 0", t="1.0"):
    return f"FLASER {n} {' '.join([ranges] * n)} {pose} {odom} {t} host {t}"


SCAN = flaser(3)
BAD_LOGS = {
    # name: (file text, line number named in the message or None, words in the message)
    "empty": ("", None, "no FLASER line"),
    "odom only": ("# c\nODOM 0 0 0 0 0 0 0 h 0\n", None, "no FLASER line"),
    "one beam": (f"{flaser(2)}\n{flaser(1)}\n", 2, "at least 2 beams"),
    "beam counts": (f"{SCAN}\n{SCAN}\n\n{flaser(4)}\n", 4, "4 readings where line 1 has 3"),
    "cut line": (f"{SCAN}\n{SCAN[:-12]}\n", 2, "malformed FLASER"),
    "bare FLASER": (f"{SCAN}\nFLASER\n", 2, "malformed FLASER"),
    "nan odometry": (f"{SCAN}\n{flaser(3, odom='0.1 nan 0')}\n", 2, "not finite"),
    "inf pose": (f"PARAM a b\n{SCAN}\n{flaser(3, pose='inf 0 0')}\n", 3, "not finite"),
    "nan timestamp": (f"{SCAN}\n{flaser(3, t='nan')}\n", 2, "not finite"),
    "nan ODOM": (f"{SCAN}\nODOM 0 nan 0 0 0 0 1 h 1\n{SCAN}\n", 2, "malformed ODOM"),
    "absurd odometry": (f"{SCAN}\n{flaser(3, odom='1e9 0 0')}\n", None, "dead-reckoned trajectory spans 1e+09"),
    "one scan": (f"{SCAN}\n", None, "needs at least 2"),
    "no valid reading": (f"{flaser(3, ranges='nan')}\n{flaser(3, ranges='-1')}\n", None, "no range reading"),
    "bad fov PARAM": (f"PARAM laser_front_laser_fov 0 h 0\n{SCAN}\n{SCAN}\n", None, "laser_front_laser_fov"),
}


@pytest.mark.parametrize("name", sorted(BAD_LOGS))
def test_bad_logs_are_refused_in_one_line(name, tmp_path, capsys, no_filter):
    text, line, words = BAD_LOGS[name]
    path = tmp_path / "bad.log"
    path.write_text(text)
    out = tmp_path / "out"
    message = refused(capsys, [str(path), "--out", str(out)])
    assert message.startswith(f"error: {path}:{line}: " if line else f"error: {path}: ")
    assert words in message
    assert not out.exists()


def test_missing_and_truncated_logs_are_named(drive, tmp_path, capsys, no_filter):
    out = tmp_path / "out"
    missing = tmp_path / "missing.log"
    assert (
        refused(capsys, [str(missing), "--out", str(out)])
        == f"error: {missing}: cannot be read (No such file or directory)"
    )
    full = write_drive_log(tmp_path / "full.log.gz", drive)
    cut = tmp_path / "cut.log.gz"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    message = refused(capsys, [str(cut), "--out", str(out)])
    assert message.startswith(f"error: {cut}:") and "truncated or corrupt (EOFError" in message
    # The line named is past the lines that could be read, within the file's.
    with gzip.open(full, "rt") as f:
        n_lines = len(f.read().splitlines())
    assert 1 < int(message.split(":")[2]) <= n_lines
    assert not out.exists()


FLAGS = {
    "--particles": ["0"],
    "--resolution": ["-0.05"],
    "--usable-range": ["0"],
    "--resample-threshold": ["1.5"],
    "--max-scans": ["1"],
    "--fov": ["361"],
    "--matcher-iters": ["-1"],
    "--odom-noise": ["0.05", "0.05"],
}


@pytest.mark.parametrize(
    "flag, values",
    [
        *FLAGS.items(),
        ("--resolution", ["nan"]),
        ("--resample-threshold", ["0"]),
        ("--fov", ["0"]),
        ("--odom-noise", ["-0.1", "0", "0"]),
    ],
)
def test_bad_flags_are_refused_in_one_line(flag, values, corrected_log, tmp_path, capsys, no_filter):
    out = tmp_path / "out"
    message = refused(capsys, [str(corrected_log), "--out", str(out), flag, *values])
    assert flag in message
    assert not out.exists()


def test_out_must_be_absent_or_empty_unless_overwrite(corrected_log, tmp_path, capsys, no_filter):
    a_file = tmp_path / "a_file"
    a_file.write_text("keep")
    assert (
        refused(capsys, [str(corrected_log), "--out", str(a_file)])
        == f"error: {a_file}: is a file, not an output folder"
    )
    assert a_file.read_text() == "keep"
    full = tmp_path / "full"
    full.mkdir()
    (full / "trajectory.tum").write_text("old")
    message = refused(capsys, [str(corrected_log), "--out", str(full)])
    assert message.startswith(f"error: {full}: folder is not empty") and "--overwrite" in message
    assert [p.name for p in full.iterdir()] == ["trajectory.tum"] and (full / "trajectory.tum").read_text() == "old"


def test_main_exits_with_status_2_and_one_line(tmp_path):
    """The module as a script (``python -m``): its status and its whole stderr."""
    path = tmp_path / "bad.log"
    path.write_text(f"{SCAN}\n{flaser(3, odom='nan 0 0')}\n")
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "experiments.slam_log", str(path), "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"error: {path}:2: malformed FLASER line (pose, odometry or timestamp not finite: 0 0 0 nan 0 0 1.0)"
    ]
    assert done.stdout == "" and not out.exists()


def test_bad_readings_are_no_returns(drive, tmp_path, capsys):
    """NaN, inf, negative and zero readings give the run of the same log with no-returns there."""
    bad, good = drive.ranges.copy(), drive.ranges.copy()
    for (k, j), value in BAD_READINGS.items():
        bad[k, j], good[k, j] = value, NO_RETURN
    with_bad = write_drive_log(tmp_path / "bad.log", dataclasses.replace(drive, ranges=bad))
    with_good = write_drive_log(tmp_path / "good.log", dataclasses.replace(drive, ranges=good))
    a = main([str(with_bad), *FAST])
    assert f"note: {len(BAD_READINGS)} range readings NaN, infinite or <= 0" in capsys.readouterr().out
    b = main([str(with_good), *FAST])
    assert "range readings" not in capsys.readouterr().out
    assert a["invalid_ranges"] == len(BAD_READINGS) and b["invalid_ranges"] == 0
    for key in ("ate_filter", "ate_dead_reckoning"):
        for stat in ("rmse", "max", "rot_rmse"):
            assert a[key][stat] == pytest.approx(b[key][stat], rel=1e-6, abs=1e-9)
    assert np.isfinite(a["ate_filter"]["rmse"]) and a["ate_filter"]["rmse"] < 0.2
    # The drive's own (noisy) odometry: no note about exact dead reckoning.
    assert a["ate_dead_reckoning"]["rmse"] > 0.01 and not a["odometry_equals_poses"]


def test_corrected_log_notes_exact_dead_reckoning(corrected_log, capsys):
    summary = main([str(corrected_log), *FAST])
    assert summary["ate_dead_reckoning"]["rmse"] < 1e-3 and summary["odometry_equals_poses"]
    out = capsys.readouterr().out
    assert "note: dead reckoning ATE is 0: this log's odometry equals its corrected poses" in out
    assert "--odom-noise TRANS ROT BIAS" in out


def test_a_failed_write_leaves_out_as_it_was(corrected_log, tmp_path, capsys, monkeypatch):
    def save_slam_map(yaml_path, *args, **kwargs):
        raise OSError(f"[Errno 28] No space left on device: '{yaml_path}'")

    monkeypatch.setattr(io, "save_slam_map", save_slam_map)
    absent = tmp_path / "absent" / "out"
    message = refused(capsys, [str(corrected_log), "--out", str(absent), *FAST])
    assert "No space left on device" in message and "map.yaml" in message
    assert not absent.exists()
    assert not list((tmp_path / "absent").iterdir())  # no partial folder left beside it
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "trajectory.tum").write_text("old")
    refused(capsys, [str(corrected_log), "--out", str(kept), "--overwrite", *FAST])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["absent", "kept"]
    assert [p.name for p in kept.iterdir()] == ["trajectory.tum"] and (kept / "trajectory.tum").read_text() == "old"


def test_overwrite_replaces_the_run_files_only(corrected_log, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "trajectory.tum").write_text("old")
    (out / "notes.txt").write_text("mine")
    main([str(corrected_log), "--out", str(out), "--overwrite", *FAST])
    assert sorted(p.name for p in out.iterdir()) == ["map.pgm", "map.png", "map.yaml", "notes.txt", "trajectory.tum"]
    assert (out / "notes.txt").read_text() == "mine"
    stamps, _ = io.read_tum(out / "trajectory.tum")
    assert len(stamps) == 21
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no partial folder left


def test_atomic_output_dir_on_interrupt(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        with atomic_output_dir(out) as folder:
            write_carmen(folder / "half.log", np.ones((1, 2)), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1))
            raise KeyboardInterrupt
    assert not out.exists() and not list(tmp_path.iterdir())
    with atomic_output_dir(out) as folder:
        (folder / "a.txt").write_text("a")
    assert [p.name for p in out.iterdir()] == ["a.txt"] and sorted(p.name for p in tmp_path.iterdir()) == ["out"]
