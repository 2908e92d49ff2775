"""``python -m experiments.sweep --quick`` end to end: its protocol, the η runs in one program,
the tables, verdicts and figures of SWEEPS.md, and the best-setting rule on hand-made rows."""

import json
import re

import pytest

from activeslam.runs.calibration import SWEEP_PERCENTILES
from experiments import sweep

VERDICTS = {"held", "not held", "inconclusive"}


@pytest.fixture()
def quick(sweep_quick):
    return sweep_quick


@pytest.mark.slow
def test_quick_sweep_writes_both_tables_with_verdicts_and_figures(quick):
    text = (quick / "SWEEPS.md").read_text()
    assert "<!-- sweep:start -->" in text
    # Evaluated where the sweep reports, env3 only.
    assert list(json.loads((quick / "results.json").read_text())["maps"]) == [sweep.MAP]
    tables = re.split(r"\*\*(?:η sweep|Criterion sweep)", text)
    assert len(tables) == 3
    eta_rows = [r for r in tables[1].splitlines() if re.match(r"\| \d+ % \|", r)]
    crit_rows = [r for r in tables[2].splitlines() if r.split(" | ")[0][2:] in sweep.CRITERION_LABELS.values()]
    assert [int(r.split(" %")[0][2:]) for r in eta_rows] == list(SWEEP_PERCENTILES)
    assert [r.split(" | ")[0][2:] for r in crit_rows] == ["T-opt", "A-opt", "E-opt", "exp(entropy)", "D-opt"]
    for row in eta_rows + crit_rows:
        cells = row.split(" | ")
        assert cells[7] in VERDICTS, row
        assert re.search(r"\((held|not held|inconclusive)\)", cells[5]), row
    assert "Best setting, by the largest step-matched D-opt reduction" in text
    for name in ("sweep_eta.png", "sweep_criterion.png"):
        assert (quick / "figures" / name).stat().st_size > 10_000


@pytest.mark.slow
def test_the_eta_runs_share_one_program_and_each_seed_its_key(quick):
    cfg = json.loads((quick / "eta" / "config.json").read_text())
    assert len(cfg["etas"]) == len(SWEEP_PERCENTILES) and cfg["etas"] == sorted(cfg["etas"])
    assert cfg["eta_rule"].startswith("calibrated:")
    summary = json.loads((quick / "eta" / "summary.json").read_text())
    assert len(summary["runs"]) == len(cfg["etas"]) * sweep.QUICK["seeds"]
    for c in sweep.OTHER_CRITERIA:
        crit = json.loads((quick / f"crit_{c}" / "config.json").read_text())
        assert crit["criterion"] == c and crit["eta"] > 0 and crit["eta_rule"].startswith("calibrated:")


def test_best_setting_skips_those_that_lose_success():
    def row(red, sr_verdict):
        return {"reduction": (red, red - 0.1, red + 0.1), "sr_verdict": sr_verdict}

    rows = [row(0.5, "not held"), row(0.2, "inconclusive"), row(0.3, "held"), row(0.9, "inconclusive")]
    # The last row repeats an earlier one (D-opt in the criterion sweep) and is not a candidate.
    assert sweep.best(rows)["reduction"][0] == 0.3
    assert sweep.best([row(0.5, "not held"), row(0.1, "not held"), row(0.0, "held")]) is None
