"""The consistency figures of the filter: NEES, the rank correlation and its interval."""

import numpy as np
from scipy import stats

from activeslam.bench.slam_consistency import (
    CHI2_3_95,
    consistency,
    heuristic_runs,
    loop_closing_updates,
    nees,
    spearman_with_interval,
)


def test_nees_of_gaussian_errors_is_chi2_with_3_dof():
    rng = np.random.default_rng(0)
    n = 20000
    a = rng.normal(size=(n, 3, 3)) * [0.1, 0.1, 0.05]
    sigma = np.einsum("nij,nkj->nik", a, a) + 1e-4 * np.eye(3)
    err = np.einsum("nij,nj->ni", np.linalg.cholesky(sigma), rng.normal(size=(n, 3)))
    pose = rng.normal(size=(n, 3))
    runs = {"mu": (pose + err)[None], "pose": pose[None], "sigma": sigma[None]}
    e = nees(runs)[0]
    assert abs(e.mean() - 3.0) < 0.1
    assert abs(np.mean(e <= CHI2_3_95) - 0.95) < 0.01
    assert abs(CHI2_3_95 - stats.chi2.ppf(0.95, 3)) < 1e-9
    # Σ = 0 gives NaN, not a huge number; a slightly indefinite Σ is floored, never negative.
    runs["sigma"] = np.zeros((1, n, 3, 3))
    assert np.isnan(nees(runs)).all()
    runs["sigma"] = np.broadcast_to(np.diag([1e-2, 1e-2, -1e-9]), (1, n, 3, 3))
    assert (nees(runs) > 0).all()


def test_spearman_interval_covers_the_truth_and_excludes_zero_only_when_related():
    rng = np.random.default_rng(1)
    x = rng.lognormal(size=(40, 50))
    related = x * rng.lognormal(sigma=0.5, size=x.shape)
    unrelated = rng.lognormal(size=x.shape)
    mask = np.ones(x.shape, bool)
    rho, lo, hi = spearman_with_interval(x, related, mask, n_boot=300)
    assert lo > 0.5 and lo < rho < hi
    rho, lo, hi = spearman_with_interval(x, unrelated, mask, n_boot=300)
    assert lo < 0 < hi


def test_the_loop_closing_update_is_the_first_update_back_at_the_start():
    # Episode 0 drives 5 m out along x and back at 0.25 m a decision, updating every 3rd
    # decision; episode 1 turns back at 2 m (never 3 m away); episode 2 never comes back.
    t = np.arange(41)
    out_and_back = np.minimum(t, 40 - t) * 0.25
    x = np.stack([out_and_back, np.minimum(out_and_back, 2.0), t * 0.25])
    pose = np.zeros((3, 41, 3))
    pose[..., 0] = x + 1.0  # the start is not the origin
    updated = np.broadcast_to(t % 3 == 0, (3, 41)).copy()
    runs = {"pose": pose, "updated": updated, "alive": np.ones((3, 41), bool)}
    closing = loop_closing_updates(runs)
    # Back within 1 m from decision 36 on (x = 1.0 m); the first update there is decision 36.
    assert closing.tolist() == [36, -1, -1]
    runs["updated"][0, 36] = False
    assert loop_closing_updates(runs)[0] == 39
    runs["alive"][0, 37:] = False  # the episode ended before it came back
    assert loop_closing_updates(runs)[0] == -1


def test_heuristic_runs_report_the_filter_beside_the_truth():
    runs = heuristic_runs("env1", 3, 24)
    assert runs["mu"].shape == (3, 24, 3) and runs["sigma"].shape == (3, 24, 3, 3)
    assert runs["alive"].all()
    # 0.3 m a forward decision: an update within the first few decisions, not at every one.
    assert 0.1 < runs["updated"].mean() < 0.9
    # The filter starts at the known pose: its early error is small.
    assert np.linalg.norm(runs["mu"][:, 0, :2] - runs["pose"][:, 0, :2], axis=-1).max() < 0.1
    c = consistency(runs, percentile_episodes=2)
    assert c["episodes"] == 3 and c["percentile_episodes"] == 2
    assert 0 < c["d_opt_p5"] <= c["d_opt_p50"] <= c["d_opt_p95"]
    assert 0 <= c["tanh_above_099"] <= 1 and c["nees_median"] > 0
    # 24 decisions (7 m) round env1's circuit close no loop.
    assert c["loops"] == 0 and c["loop_resampled"] == 0


def test_set_reaches_every_run_and_names_its_own_section(tmp_path):
    from experiments import slam_consistency

    out = tmp_path / "SLAM.md"
    base = ["--maps", "env1", "--episodes", "2", "--steps", "30", "--schedule", "gmapping", "--out", str(out)]
    assert slam_consistency.main(base) == 0
    # N_eff < 1.0 * n at every update whose weights are not all equal: a resampling at every update.
    assert slam_consistency.main(base + ["--set", "filter.resample_threshold=1.0"]) == 0
    doc = out.read_text()
    name = "slam-consistency-filter.resample_threshold-1.0"
    assert name == slam_consistency.section_name("mode", {"filter.resample_threshold": 1.0})
    default = doc.split("<!-- slam-consistency:start -->")[1].split("<!-- slam-consistency:end -->")[0]
    changed = doc.split(f"<!-- {name}:start -->")[1].split(f"<!-- {name}:end -->")[0]
    assert "--set filter.resample_threshold=1.0" in changed

    def resamplings(section):  # the first table's "resamplings / episode" column
        header, _, row = [line for line in section.splitlines() if line.startswith("|")][:3]
        return float(row.split("|")[header.split("|").index(" resamplings / episode ")])

    updates = heuristic_runs("env1", 2, 30, static={"slam_proposal": "mode"})["updated"].sum(1).mean()
    assert resamplings(changed) >= updates - 1 > resamplings(default)


def test_set_refuses_the_schedule_the_proposal_and_unknown_fields(capsys):
    import pytest

    from experiments import slam_consistency

    for item, words in [("filter.linear_update=2", "--schedule"), ("config.slam_proposal=gaussian", "--proposal"),
                        ("filter.no_such=1", "no field")]:
        with pytest.raises(SystemExit) as e:
            slam_consistency.main(["--maps", "env1", "--set", item])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: ") and words in err and len(err.splitlines()) == 1


def test_with_gmappings_30_particles_sigma_is_consistent_and_tracks_the_error():
    # docs/SLAM.md, "How many particles Σ needs": the paper's 5 particles leave Σ tens of
    # standard deviations short of the error (NEES in the hundreds to thousands) and at most weakly
    # correlated with it; gmapping's 30 make it consistent and rank-correlated with the squared error
    # (measured on these 16 x 200 decisions: NEES medians 225 and 1.3, rho 0.14 and 0.62).
    few = consistency(heuristic_runs("env1", 16, 200, static={"slam_particles": 5}), percentile_episodes=4)
    many = consistency(heuristic_runs("env1", 16, 200, static={"slam_particles": 30}), percentile_episodes=4)
    assert few["nees_median"] > 50 > 10 > many["nees_median"]
    assert many["nees_within_95"] > 0.7 > 0.3 > few["nees_within_95"]
    assert many["spearman_lo"] > 0.1 and many["spearman"] > few["spearman_hi"]
