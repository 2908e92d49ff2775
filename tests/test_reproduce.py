"""``python -m experiments.reproduce --quick`` end to end, its report, and notebook 03 on its output."""

import json
import os
import re
import time
from pathlib import Path

import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient

from activeslam import report
from experiments import reproduce

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    t = time.perf_counter()
    assert reproduce.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    return out, time.perf_counter() - t


def test_quick_protocol_writes_every_table_and_figure(quick):
    out, _ = quick
    text = (out / "RESULTS.md").read_text()
    for heading in ["## Protocol", "## Table 3", "## D-opt of D3QN‡ against D3QN", "## The paper's claims", "## Figures"]:
        assert heading in text
    figures = re.findall(r"\]\((figures/[^)]+\.png)\)", text)
    assert sorted(os.path.basename(f)[:4] for f in figures) == ["fig3", "fig4", "fig5", "fig6", "fig7"]
    for f in figures:
        assert (out / f).stat().st_size > 10_000
    results = json.loads((out / "results.json").read_text())
    assert set(results["maps"]) == {"env1", "env2", "env3"}
    trained = {reproduce.LABELS[s["name"]] for s in reproduce.protocol(reproduce.QUICK) if s["name"] in reproduce.LABELS}
    assert set(results["agents"]) == trained == {"DQN", "DDQN", "D3QN", "D3QN‡", "D3QN+", "DQN†"}
    # Every Table 3 row of ours is in the report, with the paper's numbers beside those the paper has.
    for map_name, agents in report.PAPER_TABLE3.items():
        for label, (sr, steps, ret) in agents.items():
            row = next(line for line in text.splitlines() if line.startswith(f"| {map_name} | {label} |"))
            assert row.rstrip(" |").endswith(f"{sr:g} | {steps:g} | {ret:g}")
    # Each claim is stated held or not held.
    claims = [line for line in text.split("## The paper's claims")[1].split("##")[0].splitlines() if line.startswith("| ")]
    assert len(claims) == 1 + 3 and all(("held" in c) for c in claims[1:])


def test_rerunning_keeps_finished_steps(quick, capsys):
    out, _ = quick
    assert reproduce.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    # Every training step and the evaluation are kept; only the report is redrawn.
    assert printed.count("done before") == len(reproduce.protocol(reproduce.QUICK)) + 1
    assert "[evaluate] done before" in printed
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["episodes"] == reproduce.QUICK["eval_episodes"]


def test_a_step_holding_another_run_is_refused(quick, tmp_path):
    out, _ = quick
    other = tmp_path / "other"
    (other / "dqn").mkdir(parents=True)
    config = json.loads((out / "dqn" / "config.json").read_text())
    (other / "dqn" / "config.json").write_text(json.dumps(dict(config, episodes=config["episodes"] + 1)))
    with pytest.raises(SystemExit, match="holds another run"):
        reproduce.main(["--quick", "--out", str(other), "--no-progress"])


def test_claims_follow_the_numbers():
    def entry(sr, dopt, n=10):
        s = {k: {"mean": 0.0, "std": 0.0} for k in ("steps", "return", "collision_rate", "resamples", "coverage_final")}
        s.update(success_rate={"mean": sr, "std": 0.0}, d_opt_mean={"mean": dopt, "std": 0.0})
        return {"summary": s, "per_step": {"n": [n] * 5, "d_opt": {"mean": [dopt] * 5, "ci95": [0.0] * 5}}}

    results = {"agents": {}, "maps": {
        "env1": {"agents": {"DQN": entry(1.0, 1.0), "DDQN": entry(1.0, 1.0), "D3QN": entry(0.9, 1.0)}},
        "env3": {"agents": {"DQN": entry(0.0, 1.0), "DDQN": entry(0.1, 1.0), "D3QN": entry(0.2, 1e-4),
                            "D3QN‡": entry(0.3, 0.66e-4)}}}}
    claims = report.check_claims(results)
    assert [c["held"] for c in claims] == [False, True, True]
    _, red = report.dopt_table(results)
    np.testing.assert_allclose(red["env3"]["step_matched"], 0.34)
    results["maps"]["env3"]["agents"]["D3QN‡"] = entry(0.2, 2e-4)
    assert [c["held"] for c in report.check_claims(results)] == [False, False, False]


def test_notebook_03_draws_the_results(quick):
    out, _ = quick
    path = REPO_ROOT / "notebooks" / "03_results.ipynb"
    nb = nbformat.read(path, as_version=4)
    os.environ["ACTIVESLAM_RESULTS"] = str(out)
    try:
        NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(REPO_ROOT)}}).execute()
    finally:
        del os.environ["ACTIVESLAM_RESULTS"]
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(images) == 5
    assert not [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
