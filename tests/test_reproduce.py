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
from activeslam.exploration import metrics
from activeslam.runs.machine import source_commit
from experiments import reproduce

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    t = time.perf_counter()
    assert reproduce.main(["--quick", "--out", str(out), "--sweep", str(tmp_path_factory.mktemp("no-sweep")),
                           "--no-progress"]) == 0
    return out, time.perf_counter() - t


@pytest.mark.slow
def test_quick_protocol_writes_every_table_and_figure(quick):
    out, _ = quick
    text = (out / "RESULTS.md").read_text()
    assert f"Commit: {source_commit()}  " in text.splitlines()
    for heading in ["## Protocol", "## Table 3", "## D-opt of D3QN‡ against D3QN", "## The paper's claims",
                    "## Does the uncertainty reward change behaviour beyond the survival bonus?",
                    "## The best η and criterion", "## Figures"]:
        assert heading in text
    # No sweep in --sweep: the report says so rather than naming a setting.
    assert text.split("## The best η and criterion")[1].split("##")[0].strip().startswith("Not measured: ")
    figures = re.findall(r"\]\((figures/[^)]+\.png)\)", text)
    assert sorted(os.path.basename(f)[:4] for f in figures) == ["fig3", "fig4", "fig5", "fig6", "fig7"]
    for f in figures:
        assert (out / f).stat().st_size > 10_000
    results = json.loads((out / "results.json").read_text())
    assert set(results["maps"]) == {"env1", "env2", "env3"}
    trained = {reproduce.LABELS[s["name"]] for s in reproduce.protocol(reproduce.QUICK) if s["name"] in reproduce.LABELS}
    assert trained == {"DQN", "DDQN", "D3QN", "D3QN‡", "D3QN+", "DQN†", "DQN (paper init)", "DDQN (paper init)",
                       "D3QN (paper init)"}
    assert set(results["agents"]) == trained | set(report.BASELINES)
    # Every Table 3 row of ours is in the report, with the paper's numbers beside those the paper has.
    for map_name, agents in report.PAPER_TABLE3.items():
        for label, (sr, steps, ret) in agents.items():
            row = next(line for line in text.splitlines() if line.startswith(f"| {map_name} | {label} |"))
            assert row.rstrip(" |").endswith(f"{sr:g} | {steps:g} | {ret:g}")
    # Every claim row states one of the three verdicts, in its own column.
    claims = [line for line in text.split("## The paper's claims")[1].split("##")[0].splitlines()
              if line.startswith("| ") and not line.startswith("| claim |")]
    verdicts = [row.split(" | ")[2].strip("* ") for row in claims]
    assert len(claims) == len(report.check_claims(results)) >= 1 + 3
    assert set(verdicts) <= {"held", "not held", "inconclusive"}, verdicts
    # The heuristic and random policies are rows of Table 3, on every map.
    for map_name in results["maps"]:
        for base in report.BASELINES:
            assert any(line.startswith(f"| {map_name} | {base} |") for line in text.splitlines())


@pytest.mark.slow
def test_rerunning_keeps_finished_steps(quick, capsys):
    out, _ = quick
    assert reproduce.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    # Every training step and the evaluation are kept; only the report is redrawn.
    assert printed.count("done before") == len(reproduce.protocol(reproduce.QUICK)) + 1
    assert "[evaluate] done before" in printed
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["episodes"] == reproduce.QUICK["eval_episodes"]


@pytest.mark.slow
def test_the_report_names_the_sweeps_best_setting(quick, sweep_quick):
    out, _ = quick
    assert reproduce.main(["--quick", "--out", str(out), "--sweep", str(sweep_quick), "--no-progress"]) == 0
    section = (out / "RESULTS.md").read_text().split("## The best η and criterion")[1].split("\n## ")[0]
    # The same setting, intervals and verdicts as the sweep's own report, by the same stated rule.
    best = next(line for line in (sweep_quick / "SWEEPS.md").read_text().splitlines() if line.startswith("Best setting, by "))
    rule, named = best.removeprefix("Best setting, by ").split(": ", 1)
    assert f"By {rule}, the best is {named}" in section
    assert re.search(r"\d+ greedy episodes per seed in env3", section)
    # A folder that holds another command's results is refused, not misread.
    with pytest.raises(SystemExit, match="holds no sweep's results"):
        reproduce.main(["--quick", "--out", str(out), "--sweep", str(out), "--no-progress"])


@pytest.mark.slow
def test_a_step_holding_another_run_is_refused(quick, tmp_path):
    out, _ = quick
    other = tmp_path / "other"
    (other / "dqn").mkdir(parents=True)
    config = json.loads((out / "dqn" / "config.json").read_text())
    (other / "dqn" / "config.json").write_text(json.dumps(dict(config, episodes=config["episodes"] + 1)))
    with pytest.raises(SystemExit, match="holds another run"):
        reproduce.main(["--quick", "--out", str(other), "--no-progress"])


def _entry(success, dopt, steps=100, seeds=(0, 1, 2, 3, 4)):
    """A hand-made evaluation entry: ``success[r][i]`` per seed and episode, D-opt ``dopt``
    constant along every episode of ``steps`` decisions."""
    success = [[bool(v) for v in run] for run in success]
    rates = [float(np.mean(run)) for run in success]
    s = {k: {"mean": 0.0, "std": 0.0} for k in ("steps", "return", "collision_rate", "resamples", "coverage_final")}
    s.update(success_rate={"mean": float(np.mean(rates)), "std": float(np.std(rates))},
             d_opt_mean={"mean": dopt, "std": 0.0})
    return {"summary": s,
            "seeds": [{"seed": sd, "success_rate": r} for sd, r in zip(seeds, rates)],
            "per_episode": {"seed": list(seeds), "success": success,
                            "d_opt": [[[dopt] * steps for _ in run] for run in success]}}


def _rate(k, seeds=5, n=10):
    """k successes in each seed's n episodes."""
    return [[i < k for i in range(n)] for _ in range(seeds)]


def test_claims_follow_the_numbers():
    results = {"agents": {}, "maps": {
        "env1": {"agents": {"DQN": _entry(_rate(10), 1.0), "DDQN": _entry(_rate(10), 1.0),
                            "D3QN": _entry([[True] * 10, [True] * 10, [True] * 9 + [False], [True] * 10, [True] * 10],
                                           1.0)}},
        "env3": {"agents": {"DQN": _entry(_rate(0), 1e-4), "DDQN": _entry(_rate(1), 1e-4),
                            "D3QN": _entry(_rate(2), 1e-4), "D3QN‡": _entry(_rate(8), 0.66e-4),
                            "D3QN+": _entry(_rate(8), 0.5e-4), "heuristic": _entry(_rate(10), 1e-4),
                            "random": _entry(_rate(0), 1e-4)}}}}
    claims = {c["claim"]: c for c in report.check_claims(results)}
    verdicts = {k: c["verdict"] for k, c in claims.items()}
    first = "All R_F agents (DQN, DDQN, D3QN) reach 100 % success in env1"
    assert verdicts[first] == "not held" and "D3QN seed 2 90 %" in claims[first]["note"]
    assert verdicts["D3QN‡ has lower D-opt than D3QN in env3 (paper: about 34 %)"] == "held"
    assert "+34.0 %" in claims["D3QN‡ has lower D-opt than D3QN in env3 (paper: about 34 %)"]["effect"]
    for a in ("DQN", "DDQN", "D3QN"):
        assert verdicts[f"D3QN‡'s success rate in env3 is above {a}'s"] == "held"
    # The control is more certain still: the paper's D-opt claim does not hold against it.
    assert verdicts["D3QN‡ has lower D-opt than the control D3QN+ in env3"] == "not held"
    assert verdicts["D3QN‡'s success rate in env3 is above the control D3QN+'s"] == "inconclusive"
    assert verdicts["D3QN's success rate in env3 is above the heuristic policy's"] == "not held"
    assert verdicts["D3QN‡'s success rate in env3 is above the random policy's"] == "held"
    assert set(verdicts.values()) == {"held", "not held", "inconclusive"}
    answer = report.survival_answer(list(claims.values()), {"D3QN‡": 1.0})
    assert answer.startswith("No, not shown: ") and "above 0.99 on 100 % of training steps" in answer
    assert report.survival_answer([dict(c, verdict="held") for c in claims.values()], {}).startswith("Yes, in part")
    tested = [c for c in claims.values() if c["kind"] != "threshold"]
    assert sorted(c["rank"] for c in tested) == list(range(1, len(tested) + 1))
    # Every seed at 100 %: the threshold claim holds.
    results["maps"]["env1"]["agents"]["D3QN"] = _entry(_rate(10), 1.0)
    assert report.check_claims(results)[0]["verdict"] == "held"
    # One seed of D3QN‡ far better, the others as D3QN: resampling by seed keeps it inconclusive,
    # where resampling the 50 episodes alone would call it held.
    lucky = [[True] * 10] + [[i < 2 for i in range(10)] for _ in range(4)]
    results["maps"]["env3"]["agents"]["D3QN‡"] = _entry(lucky, 1e-4)
    claims = {c["claim"]: c for c in report.check_claims(results)}
    assert claims["D3QN‡'s success rate in env3 is above D3QN's"]["verdict"] == "inconclusive"
    flat = np.ravel(lucky).astype(float) - np.ravel(_rate(2)).astype(float)
    assert metrics.diff_ci(flat, np.zeros_like(flat), n_boot=report.N_BOOT)[1] > 0
    _, red = report.dopt_table(results)
    np.testing.assert_allclose(red["env3"]["step_matched"], 0.0, atol=1e-12)


@pytest.mark.slow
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
