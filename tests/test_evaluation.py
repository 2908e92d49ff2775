"""Greedy evaluation with the SLAM on (activeslam.evaluation), its CLI and the Fig. 6/7 drawings."""

import csv
import json
import os

import jax
import numpy as np
import pytest

from activeslam.evaluation import (
    EvaluationError,
    episode_keys,
    episode_metrics,
    evaluate_workdirs,
    markdown_tables,
    per_step_stats,
    write_results,
)
from activeslam.runs.config import ExperimentConfig
from activeslam.runs.experiment import run_experiment
from activeslam.viz.figures import first_seed_curves
from experiments import evaluate as evaluate_cli

EPISODES = 2
# Tabular Q-learning after 8 episodes: cheap to train, and it collides within about 20 steps,
# not always at the same one (the alive mask and the early exit get exercised).
TINY = dict(agent="qlearning", map="env1", episodes=8, seeds=2, chunk_steps=64, eval_episodes=1, eval_every=0,
            checkpoint_every=8)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    work = tmp_path_factory.mktemp("train") / "dqn"
    run_experiment(ExperimentConfig(**TINY), str(work), progress=False, print_fn=lambda s: None)
    return str(work)


@pytest.fixture(scope="module")
def results(workdir):
    return evaluate_workdirs([workdir], ["env1"], EPISODES, seed=0, keep_trajectories=EPISODES,
                             names={workdir: "Q*"}, print_fn=None)


def _strip_timing(r):
    r = json.loads(json.dumps(r))
    r.pop("machine")
    for m in r["maps"].values():
        for a in m["agents"].values():
            for k in ("wall_s", "compile_s", "cpu_s"):
                a.pop(k)
    return r


def test_same_seed_gives_identical_results(workdir, results):
    again = evaluate_workdirs([workdir], ["env1"], EPISODES, seed=0, keep_trajectories=EPISODES,
                              names={workdir: "Q*"}, print_fn=None)
    assert _strip_timing(again) == _strip_timing(results)


def test_episode_keys_depend_on_seed_train_seed_and_episode_only():
    data = lambda k: np.asarray(jax.random.key_data(k))  # noqa: E731
    k = data(episode_keys(0, [0, 1], 4))
    assert k.shape[:2] == (2, 4)
    # A batch of episodes 2..3 holds the same keys as episodes 2..3 of the full set.
    np.testing.assert_array_equal(data(episode_keys(0, [0, 1], [2, 3])), k[:, 2:])
    # The run's trained seed picks the stream, not its position among the runs.
    np.testing.assert_array_equal(data(episode_keys(0, [1], 4))[0], k[1])
    assert not np.array_equal(data(episode_keys(1, [0, 1], 4)), k)
    assert len({tuple(x) for x in k.reshape(-1, k.shape[-1])}) == 8


def test_layout_labels_and_per_seed_rows(results, workdir):
    entry = results["maps"]["env1"]
    assert list(entry["agents"]) == ["Q*"]
    a = entry["agents"]["Q*"]
    assert results["agents"]["Q*"] == {"workdir": workdir, "agent": "qlearning", "seeds": [0, 1]}
    assert [row["seed"] for row in a["seeds"]] == [0, 1]
    assert all(row["episodes"] == EPISODES for row in a["seeds"])
    for k, s in a["summary"].items():
        values = [row[k] for row in a["seeds"]]
        np.testing.assert_allclose(s["mean"], np.mean(values), rtol=1e-12)
        np.testing.assert_allclose(s["std"], np.std(values), rtol=1e-12, atol=1e-15)  # population std


def test_per_episode_values_add_up_to_the_seed_rows(results):
    a = results["maps"]["env1"]["agents"]["Q*"]
    pe = a["per_episode"]
    assert pe["seed"] == [row["seed"] for row in a["seeds"]]
    for r, row in enumerate(a["seeds"]):
        assert len(pe["success"][r]) == len(pe["d_opt"][r]) == EPISODES
        assert np.mean(pe["success"][r]) == pytest.approx(row["success_rate"])
        assert np.mean(pe["return"][r]) == pytest.approx(row["return"])
        assert [len(c) for c in pe["d_opt"][r]] == pe["steps"][r]
        np.testing.assert_allclose([np.mean(c) for c in pe["d_opt"][r]], pe["d_opt_mean"][r], rtol=1e-5)


@pytest.mark.slow
def test_policies_run_the_episodes_of_every_policy_seed():
    one = evaluate_workdirs([], ["env1"], 2, seed=3, policies=["heuristic"], print_fn=None)
    two = evaluate_workdirs([], ["env1"], 2, seed=3, policies=["heuristic"], policy_seeds=[4, 0], print_fn=None)
    pe1 = one["maps"]["env1"]["agents"]["heuristic"]["per_episode"]
    pe2 = two["maps"]["env1"]["agents"]["heuristic"]["per_episode"]
    assert pe1["seed"] == [0] and pe2["seed"] == [4, 0] and two["agents"]["heuristic"]["seeds"] == [4, 0]
    # Seed 0's episodes are the same episodes whichever other seeds run beside them (its keys).
    for k in ("steps", "return"):
        assert pe2[k][1] == pe1[k][0]
    np.testing.assert_allclose(pe2["d_opt_mean"][1], pe1["d_opt_mean"][0], rtol=1e-4)
    assert pe2["d_opt_mean"][0] != pe2["d_opt_mean"][1]
    with pytest.raises(EvaluationError, match="policy_seeds"):
        evaluate_workdirs([], ["env1"], 2, policies=["heuristic"], policy_seeds=[1, 1], print_fn=None)


def test_alive_mask_matches_the_steps(results):
    a = results["maps"]["env1"]["agents"]["Q*"]
    n = np.asarray(a["per_step"]["n"])
    assert np.all(np.diff(n) <= 0) and n[0] == 2 * EPISODES
    # Sum over steps of the episodes alive = total steps of all episodes.
    total = sum(row["steps"] * row["episodes"] for row in a["seeds"])
    assert n.sum() == pytest.approx(total)
    for traj in a["trajectories"]:
        assert len(traj["pose"]) == len(traj["resampled"]) == len(traj["sigma_xy"]) == traj["steps"]
    for traj, curve in zip(a["trajectories"], first_seed_curves(a)):
        assert len(curve) == traj["steps"]
        # An episode ends on a collision or at the step limit, never in between.
        assert traj["collision"] or traj["steps"] == results["maps"]["env1"]["max_steps"]
    # The per-step arrays stop at the longest episode.
    assert n[-1] >= 1 and len(n) >= max(t["steps"] for t in a["trajectories"])


def test_success_is_max_coverage_above_95_percent(results):
    a = results["maps"]["env1"]["agents"]["Q*"]
    threshold = results["maps"]["env1"]["success_coverage"]
    assert threshold == pytest.approx(0.95)
    successes = [max(t["coverage"]) > threshold for t in a["trajectories"]]
    assert [t["success"] for t in a["trajectories"]] == successes
    # The kept trajectories are every episode of seed 0 here.
    assert a["seeds"][0]["success_rate"] == pytest.approx(np.mean(successes))
    cov = np.asarray(a["per_step"]["coverage"])
    assert np.all(np.diff(cov) >= -1e-6) and np.all((0 <= cov) & (cov <= 1))


def test_confidence_interval_is_finite_and_zero_where_one_episode_is_alive(results):
    a = results["maps"]["env1"]["agents"]["Q*"]
    n = np.asarray(a["per_step"]["n"])
    for c in ("d_opt", "a_opt", "t_opt", "e_opt", "entropy"):
        mean, ci = (np.asarray(a["per_step"][c][k], float) for k in ("mean", "ci95"))
        assert mean.shape == ci.shape == n.shape
        assert np.all(np.isfinite(mean)) and np.all(np.isfinite(ci)) and np.all(ci >= 0)
        assert np.all(ci[n == 1] == 0)


def test_per_step_stats_against_a_hand_computation():
    values = np.array([[1.0, 2.0, 3.0], [3.0, 6.0, 9.0]])
    alive = np.array([[True, True, False], [True, False, False]])
    st = per_step_stats(values, alive)
    assert st["n"].tolist() == [2, 1, 0]
    np.testing.assert_allclose(st["mean"][:2], [2.0, 2.0])
    assert np.isnan(st["mean"][2])
    np.testing.assert_allclose(st["ci95"], [1.959963984540054 * np.sqrt(2.0) / np.sqrt(2.0), 0.0, 0.0])


def test_episode_metrics_on_hand_made_records():
    alive = np.array([[True, True, True, True, False], [True, True, False, False, False]])
    rec = {
        "alive": alive,
        "coverage": np.array([[0.5, 0.9, 0.96, 0.97, 0.99], [0.2, 0.3, 0.99, 0.99, 0.99]]),
        "extrinsic_reward": np.array([[1.0, 1.0, -0.05, 1.0, 7.0], [1.0, -100.0, 5.0, 5.0, 5.0]]),
        "collision": np.array([[False] * 5, [False, True, True, True, True]]),
        "resampled": np.array([[False, True, False, True, True], [True, False, True, True, True]]),
        "d_opt": np.array([[1.0, 2.0, 3.0, 6.0, 100.0], [4.0, 2.0, 100.0, 100.0, 100.0]]),
    }
    m = episode_metrics(rec, 0.95)
    assert m["steps"].tolist() == [4, 2]
    assert m["success"].tolist() == [True, False]  # the second passes 95 % only after it ended
    np.testing.assert_allclose(m["return"], [2.95, -99.0])
    assert m["collision"].tolist() == [False, True]
    assert m["resamples"].tolist() == [2, 1]
    np.testing.assert_allclose(m["d_opt_mean"], [3.0, 3.0])
    np.testing.assert_allclose(m["coverage_final"], [0.97, 0.3])


def _numpy_d_opt(sigma, eps=1e-12):
    lam = np.maximum(np.linalg.eigvalsh(np.asarray(sigma, np.float64)), eps)
    return np.exp(np.log(lam).mean(-1))


def test_d_opt_matches_a_numpy_recomputation_from_the_recorded_sigma(results):
    a = results["maps"]["env1"]["agents"]["Q*"]
    for traj, curve in zip(a["trajectories"], first_seed_curves(a)):
        sigma = np.asarray(traj["sigma"]).reshape(-1, 3, 3)
        ref = _numpy_d_opt(sigma)
        got = np.asarray(curve)
        # float32 eigenvalues: relative error about 1e-6 of the largest eigenvalue.
        lam = np.linalg.eigvalsh(sigma)
        well = lam[:, 0] > 1e-3 * lam[:, -1]
        # Σ is rank-deficient where the weights rest on two or three particles (docs/SLAM.md);
        # the comparison needs some well-conditioned steps in every episode.
        assert well.sum() >= min(3, len(well)), well
        np.testing.assert_allclose(got[well], ref[well], rtol=2e-3)
        np.testing.assert_allclose(np.log(got), np.log(ref), atol=2.0)
        xy = np.asarray(traj["sigma_xy"])
        np.testing.assert_allclose(xy, np.stack([sigma[:, 0, 0], sigma[:, 0, 1], sigma[:, 1, 1]], -1))


def test_written_files(results, tmp_path):
    paths = write_results(results, str(tmp_path / "out" / "results.json"))
    with open(paths["json"]) as f:
        loaded = json.load(f)
    assert loaded["schema"] == results["schema"] and set(loaded["maps"]) == {"env1"}
    with open(paths["csv"], newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["map"], r["agent"], r["seed"]) for r in rows] == [("env1", "Q*", "0"), ("env1", "Q*", "1")]
    with open(paths["markdown"]) as f:
        table = f.read()
    assert table.strip() == markdown_tables(results) and "| env1 | Q* | 2 |" in table


def test_figures_render_to_png(results, tmp_path):
    from matplotlib.figure import Figure

    from activeslam.viz.figures import fig6_dopt, fig7_trajectory, save_figure

    f6 = fig6_dopt(results, "env1")
    f7 = fig7_trajectory(results, "env1", "Q*", episode=1, arrow_every=2, ellipse_every=5, ellipse_scale=3)
    assert isinstance(f6, Figure) and isinstance(f7, Figure)
    for fig, name in [(f6, "fig6.png"), (f7, "fig7.png")]:
        path = save_figure(fig, str(tmp_path / name))
        with open(path, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"
        assert os.path.getsize(path) > 1000
    with pytest.raises(KeyError, match="no agent"):
        fig7_trajectory(results, "env1", "nobody")
    with pytest.raises(KeyError, match="no results for map"):
        fig6_dopt(results, "env9")


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--workdir", "{missing}"], "no such directory"),
        (["--workdir", "{empty}"], "no training run"),
        (["--workdir", "{nockpt}"], "no checkpoint"),
        (["--workdir", "{work}", "--maps", "env9"], "--maps 'env9'"),
        (["--workdir", "{work}", "--episodes", "0"], "--episodes must be an integer >= 1"),
        (["--workdir", "{work}", "--names", "{work}"], "is not DIR=NAME"),
        (["--workdir", "{work}", "--names", "elsewhere=X"], "not one of the --workdir"),
        (["--workdir", "{work}", "--out", "{tmp}"], "is a directory"),
    ],
)
def test_cli_refuses_bad_input_at_once(flags, message, workdir, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    (tmp_path / "nockpt").mkdir()
    (tmp_path / "nockpt" / "config.json").write_text("{}")
    subs = dict(missing=str(tmp_path / "missing"), empty=str(tmp_path / "empty"), nockpt=str(tmp_path / "nockpt"),
                work=workdir, tmp=str(tmp_path))
    out = tmp_path / "res" / "results.json"
    argv = [f.format(**subs) for f in flags]
    if "--out" not in argv:
        argv += ["--out", str(out)]
    before = sorted(os.listdir(tmp_path))
    assert evaluate_cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]
    assert sorted(os.listdir(tmp_path)) == before and not out.exists()


def test_library_refuses_bad_episodes(workdir):
    with pytest.raises(EvaluationError, match="episodes"):
        evaluate_workdirs([workdir], ["env1"], 0, print_fn=None)


def test_cli_end_to_end(workdir, tmp_path, capsys):
    out = tmp_path / "r" / "results.json"
    figs = tmp_path / "figs"
    argv = ["--workdir", workdir, "--maps", "env1", "--episodes", str(EPISODES), "--out", str(out),
            "--names", f"{workdir}=Q*", "--figures", str(figs), "--trajectories", "2"]
    assert evaluate_cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "| env1 | Q* |" in text and "env-steps" in text and str(out) in text
    assert out.exists() and out.with_suffix(".csv").exists() and out.with_suffix(".md").exists()
    assert sorted(os.listdir(figs)) == ["fig6.png", "fig6_env1.png", "fig7.png", "fig7_env1_Q_.png"]
