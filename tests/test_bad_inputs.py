"""Bad input through the command lines a user types: one line ``error: ...`` on stderr, exit
status 2, and the folder the command would write left exactly as it was (no partial output).

The cases are those a new user hit: maps that cannot be used, flags and constants out of
range or not finite (``--eta inf`` once reached config.json as ``Infinity``), CARMEN logs
with NaN poses or odometry, truncated or one-beam logs, an ``--out`` that is a file.
Deeper checks of each area sit beside its code: maps in tests/world/test_io.py, constants in
tests/task/test_env_slam.py and tests/runs/test_config.py, logs in tests/slam/test_log_inputs.py,
corrupt checkpoints and a second writer in tests/runs/test_faults.py.
"""

import gzip
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from activeslam.slam.carmen import write_carmen
from experiments import evaluate as evaluate_cli
from experiments import explore_bench as explore_bench_cli
from experiments import slam_log as slam_log_cli
from experiments import train as train_cli


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` with its bytes: what 'left as it was' compares."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def one_error_line(capsys, code) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def exit_code(fn, argv) -> int:
    try:
        return fn(argv)
    except SystemExit as e:  # argparse's errors, and slam_log's
        return e.code


@pytest.fixture
def inputs(tmp_path):
    """Input files in tmp/in (never written by the commands); tmp/out stays for outputs."""
    d = tmp_path / "in"
    d.mkdir()
    Image.fromarray(np.zeros((40, 40), np.uint8)).save(d / "walls.png")  # all occupied: no free space
    (d / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n not an image")
    free = np.full((40, 40), 255, np.uint8)
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = 0
    Image.fromarray(free).save(d / "room.png")
    n, t = 8, np.arange(6, dtype=float)
    poses = np.stack([0.1 * t, 0 * t, 0 * t], 1)
    ranges = np.full((6, n), 2.0)
    write_carmen(d / "good.log", ranges, poses, poses, t)
    bad_pose = poses.copy()
    bad_pose[3, 0] = np.nan
    write_carmen(d / "nan_pose.log", ranges, bad_pose, poses, t)
    write_carmen(d / "nan_odom.log", ranges, poses, bad_pose, t)
    write_carmen(d / "one_beam.log", ranges[:, :1], poses, poses, t)
    write_carmen(d / "good.log.gz", ranges, poses, poses, t)
    data = (d / "good.log.gz").read_bytes()
    (d / "truncated.log.gz").write_bytes(data[: len(data) // 2])
    with gzip.open(d / "good.log.gz") as f:
        assert f.read()  # the intact one reads
    (d / "a_file").write_text("taken")
    return d


TRAIN = [
    (["--map", "{in}/missing.yaml"], "missing.yaml"),
    (["--map", "{in}/broken.png", "--resolution", "0.05"], "broken.png"),
    (["--map", "{in}/walls.png", "--resolution", "0.05"], "no free space"),
    (["--map", "{in}/room.png"], "resolution"),
    (["--map", "{in}/room.png", "--resolution", "-0.05"], "resolution"),
    (["--map", "{in}/room.png", "--resolution", "0.05", "--start-pose", "0,0,0"], "start pose"),
    (["--map", "{in}/room.png", "--resolution", "0.05", "--start-pose", "1,1"], "X,Y,THETA"),
    (["--reward", "aug", "--eta", "inf"], "--eta"),
    (["--reward", "aug", "--eta", "-1"], "--eta"),
    (["--episodes", "0"], "--episodes"),
    (["--reward", "aug", "--eta", "big"], "'calibrated'"),
    (["--eta", "calibrated"], "only applies to --reward aug"),
    (["--reward", "aug", "--etas", "1e-3,x"], "--etas"),
    (["--reward", "aug", "--etas", "1e-3,1e-3"], "--etas"),
    (["--reward", "aug", "--etas", "1e-3", "--eta", "1e-3"], "both set eta"),
    (["--margin", "-1"], "--margin"),
    (["--agent", "qlearning", "--margin", "0"], "--margin"),
    (["--set", "env.lidar_noise_std=-0.1"], "lidar_noise_std"),
    (["--set", "env.lidar_noise_std=nan"], "lidar_noise_std"),
    (["--set", "filter.resample_threshold=2"], "resample_threshold"),
    (["--set", "env.nosuchfield=1"], "nosuchfield"),
]


@pytest.mark.parametrize("argv, words", TRAIN, ids=[" ".join(a) for a, _ in TRAIN])
def test_train_refuses_bad_maps_flags_and_constants_writing_nothing(argv, words, inputs, tmp_path, capsys,
                                                                    monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    argv = [a.replace("{in}", str(inputs)) for a in argv] + ["--workdir", str(tmp_path / "out")]
    line = one_error_line(capsys, exit_code(train_cli.main, argv))
    assert words in line
    assert snapshot(tmp_path) == before and not (tmp_path / "out").exists() and not (tmp_path / "runs").exists()


SLAM_LOG = [
    (["{in}/nan_pose.log"], "nan_pose.log:"),
    (["{in}/nan_odom.log"], "nan_odom.log:"),
    (["{in}/one_beam.log"], "one_beam.log:"),
    (["{in}/truncated.log.gz"], "truncated.log.gz"),
    (["{in}/missing.log"], "missing.log"),
    (["{in}/good.log", "--out", "{in}/a_file"], "a_file"),
    (["{in}/good.log", "--particles", "0"], "--particles"),
]


@pytest.mark.parametrize("argv, words", SLAM_LOG, ids=[" ".join(a) for a, _ in SLAM_LOG])
def test_slam_log_refuses_bad_logs_and_flags_writing_nothing(argv, words, inputs, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [a.replace("{in}", str(inputs)) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    before = snapshot(tmp_path)
    line = one_error_line(capsys, exit_code(slam_log_cli.main, argv))
    assert words in line
    assert snapshot(tmp_path) == before and not (tmp_path / "out").exists()
    assert not [p for p in os.listdir(tmp_path) if "partial" in p]


EVALUATE = [
    (["--workdir", "{tmp}/nowhere"], "nowhere"),
    (["--maps", "{in}/room.png@-1"], "room.png"),
    (["--maps", "{in}/broken.png@0.05"], "broken.png"),
    (["--episodes", "0"], "--episodes"),
    (["--policies", "heuristic", "--policy-seeds", "0,0"], "--policy-seeds"),
    (["--policies", "heuristic", "--policy-seeds", "a"], "--policy-seeds"),
]


@pytest.mark.parametrize("argv, words", EVALUATE, ids=[" ".join(a) for a, _ in EVALUATE])
def test_evaluate_refuses_bad_workdirs_maps_and_flags_writing_nothing(argv, words, inputs, tmp_path, capsys,
                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [a.replace("{in}", str(inputs)).replace("{tmp}", str(tmp_path)) for a in argv]
    if "--workdir" not in argv:
        (tmp_path / "run").mkdir()
        argv += ["--workdir", str(tmp_path / "run")]
    before = snapshot(tmp_path)
    line = one_error_line(capsys, exit_code(evaluate_cli.main, argv + ["--out", str(tmp_path / "out" / "r.json")]))
    assert words in line
    assert snapshot(tmp_path) == before and not (tmp_path / "out").exists()


EXPLORE_BENCH = [
    (["--policies", "toed@0"], "toed@0"),
    (["--policies", "heuristic@2"], "heuristic@2"),
    (["--policies", "frontier,frontier"], "twice"),
    (["--suites", "caves"], "caves"),
    (["--buckets", "0"], "--buckets"),
    (["--workers", "0"], "--workers"),
    (["--take", "0"], "--take"),
]


@pytest.mark.parametrize("argv, words", EXPLORE_BENCH, ids=[" ".join(a) for a, _ in EXPLORE_BENCH])
def test_explore_bench_refuses_bad_policies_suites_and_flags_writing_nothing(argv, words, tmp_path, capsys,
                                                                           monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    line = one_error_line(capsys, exit_code(explore_bench_cli.main, argv + ["--out", str(tmp_path / "out" / "E.md")]))
    assert words in line
    assert snapshot(tmp_path) == before and not (tmp_path / "out").exists()
