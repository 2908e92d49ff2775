"""The real-log tables: the corruption's split into noise and bias, and its markdown (hand-made rows)."""

import math

import pytest

from activeslam.bench.real_logs import CORRUPTION, bias_markdown, bias_split, markdown


def _row(log, ates, nan=False):
    return {"log": log, "scans": 10, "median_ate": float(sorted(ates)[len(ates) // 2]), "worst_ate": max(ates),
            "dead_reckoning": 20.0, "scans_per_s": 100.0, "nan": nan}


def test_the_split_keeps_each_part_of_the_corruption_alone():
    parts = bias_split((0.05, 0.04, 0.02))
    assert list(parts) == ["both", "noise only", "bias only"]
    assert parts["both"] == (0.05, 0.04, 0.02)
    assert parts["noise only"] == (0.05, 0.04, 0.0)
    assert parts["bias only"] == (0.0, 0.0, 0.02)
    assert bias_split()["both"] == tuple(CORRUPTION)


def test_the_bias_table_gives_median_and_worst_per_part():
    tables = {"both": [_row("aces", [0.3, 2.8, 9.8]), _row("intel", [0.1, 0.2, 0.3])],
              "noise only": [_row("aces", [0.2, 0.7, 2.0]), _row("intel", [0.1, 0.1, 0.2])],
              "bias only": [_row("aces", [14.1, 14.1, 14.1]), _row("intel", [0.11, 0.11, 0.11], nan=True)]}
    lines = bias_markdown(tables).splitlines()
    assert lines[0] == "| log | both: median (worst) ATE | noise only: median (worst) ATE | bias only: median (worst) ATE |"
    assert lines[2] == "| aces | 2.800 m (9.800 m) | 0.700 m (2.000 m) | 14.100 m (14.100 m) |"
    assert lines[3].endswith("| 0.110 m (0.110 m) (NaN) |")
    with pytest.raises(ValueError, match="same logs"):
        bias_markdown({"both": [_row("aces", [1.0])], "noise only": [_row("intel", [1.0])]})


def test_the_main_table_flags_nan():
    text = markdown([_row("csail", [1.0, math.nan, 2.0], nan=True)])
    assert "(NaN)" in text.splitlines()[2]


@pytest.mark.parametrize("bad", [["-0.1", "0", "0"], ["nan", "0", "0"], ["0.05", "0.05"]])
def test_a_bad_corruption_is_refused(bad, tmp_path, capsys):
    from experiments.real_logs import main

    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path), "--corruption", *bad])
    assert exc.value.code == 2
    assert "--corruption" in capsys.readouterr().err


@pytest.mark.parametrize("bad", ["0", "-3", "inf"])
def test_a_bad_usable_range_is_refused(bad, tmp_path, capsys):
    from experiments.real_logs import main

    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path), "--usable-range", bad])
    assert exc.value.code == 2
    assert "--usable-range" in capsys.readouterr().err


def test_the_log_runners_defaults_are_the_hosts():
    """``slam_log``'s literal defaults (kept light for --help) equal the values the library uses."""
    from activeslam.slam.host import LOG_MOTION_NOISE, LOG_USABLE_RANGE
    from experiments.slam_log import _parser

    parser = _parser()
    assert parser.get_default("usable_range") == LOG_USABLE_RANGE
    assert parser.get_default("motion_noise") == LOG_MOTION_NOISE


def test_a_run_with_other_settings_writes_its_own_sections():
    from experiments.real_logs import section_suffix

    assert section_suffix("mode", 5, CORRUPTION, None) == ""
    assert section_suffix("gaussian", 5, CORRUPTION, None) == "-gaussian"
    assert section_suffix("mode", 30, CORRUPTION, None) == "-particles-30"
    assert section_suffix("gaussian", 30, (0.05, 0.05, 0.0), 30.0) == "-gaussian-particles-30-corruption-0.05-0.05-0-usable-range-30"
