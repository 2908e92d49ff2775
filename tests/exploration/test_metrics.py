"""Exploration metrics against numbers worked out by hand on tiny rollouts, and the bootstrap."""

import numpy as np
import pytest

from activeslam.exploration.metrics import (
    alive_mask,
    area_under,
    area_under_distance,
    ate,
    coverage_vs_decisions,
    coverage_vs_distance,
    decisions_to,
    diff_ci,
    diff_replicates,
    distance_driven,
    episode_table,
    held,
    holm,
    interval,
    mean_ci,
    p_value,
    verdict,
)


def _straight(steps=3, T=5, dx=0.3):
    """One episode driving +x by ``dx`` per decision for ``steps`` decisions of ``T``."""
    pose = np.zeros((1, T, 3))
    pose[0, :, 0] = dx * np.arange(1, T + 1)  # keeps driving in the records after the end
    alive = np.zeros((1, T), bool)
    alive[0, :steps] = True
    return pose, alive


def _records():
    """Two episodes of 4 decisions: the first runs 3, the second all 4."""
    pose, alive = _straight(3, 4)
    pose = np.concatenate([pose, np.zeros((1, 4, 3))])
    pose[1, :, 1] = [0.5, 1.0, 1.0, 1.5]  # +y: 0.5, 0.5, 0 (a turn in place), 0.5
    alive = np.concatenate([alive, np.ones((1, 4), bool)])
    slam = pose.copy()
    slam[0, :, :2] += [0.3, 0.4]
    return {
        "alive": alive,
        "pose": pose,
        "slam_pose": slam,
        "start_pose": np.zeros(3),
        "coverage": np.array([[0.2, 0.5, 0.92, 0.99], [0.1, 0.3, 0.96, 0.97]]),
        "collision": np.array([[False, False, False, True], [False, True, False, False]]),
        "d_opt": np.array([[3.0, 1.0, 2.0, 100.0], [4.0, 4.0, 1.0, 3.0]]),
        "map_accuracy": np.array([[0.6, 0.7, 0.8, 0.0], [0.5, 0.6, 0.7, 0.9]]),
    }


def test_a_straight_drive_adds_its_step_lengths_and_holds_them():
    pose, alive = _straight(3, 5)
    np.testing.assert_allclose(distance_driven(pose, alive, np.zeros(3)), [[0.3, 0.6, 0.9, 0.9, 0.9]])
    # f[M, 3] start pose, and the start counts: from x = -0.1 the first step is 0.4.
    np.testing.assert_allclose(distance_driven(pose, alive, np.array([[-0.1, 0.0, 1.0]])), [[0.4, 0.7, 1.0, 1.0, 1.0]])


def test_held_keeps_the_last_alive_value_and_is_zero_when_never_alive():
    values = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]])
    alive = np.array([[True, True, False], [False, False, False], [True, False, True]])
    # The third episode ended at its first False: its later True is ignored.
    np.testing.assert_array_equal(alive_mask(alive)[2], [True, False, False])
    np.testing.assert_array_equal(held(values, alive), [[1, 2, 2], [0, 0, 0], [7, 7, 7]])


def test_decisions_to_a_level():
    coverage = np.array([[0.1, 0.5, 0.9, 0.95], [0.1, 0.2, 0.3, 0.4], [0.1, 0.2, 0.3, 0.99]])
    alive = np.array([[True] * 4, [True] * 4, [True, True, True, False]])
    np.testing.assert_array_equal(decisions_to(coverage, alive, 0.9), [3, np.nan, np.nan])
    np.testing.assert_array_equal(decisions_to(coverage, alive, 0.5), [2, np.nan, np.nan])
    np.testing.assert_array_equal(decisions_to(coverage, alive, 0.1), [1, 1, 1])


def test_ate_of_a_constant_offset():
    pose, alive = _straight(3, 5)
    slam = pose.copy()
    slam[..., :2] += [0.3, 0.4]
    slam[0, 3:, :2] += 10.0  # after the end: ignored
    assert ate(pose, slam, alive) == pytest.approx([0.5])
    assert np.isnan(ate(pose, slam, np.zeros_like(alive))[0])


def test_area_under_a_linear_ramp():
    budget = 10
    ramp = np.arange(1, budget + 1)[None, :] / budget  # 0.1 .. 1.0 over decisions 1..10
    assert area_under(ramp) == pytest.approx([0.55])
    assert area_under(np.linspace(0, 1, 11)[None, :], x=np.linspace(0, 5, 11)) == pytest.approx([0.5])
    # Padded to the budget with the held coverage: 0.2, 0.4 then 0.4 held over 4 decisions.
    curve = coverage_vs_decisions(np.array([[0.2, 0.4, 0.9]]), np.array([[True, True, False]]), 4)
    np.testing.assert_allclose(curve, [[0.2, 0.4, 0.4, 0.4]])
    assert area_under(curve) == pytest.approx([0.35])
    np.testing.assert_allclose(coverage_vs_decisions(np.array([[0.2, 0.4, 0.9]]), np.ones((1, 3), bool), 2), [[0.2, 0.4]])


def test_coverage_vs_distance_is_a_step_function():
    pose, alive = _straight(3, 5)  # cumulative distances 0.3, 0.6, 0.9
    coverage = np.array([[0.1, 0.4, 0.7, 0.9, 1.0]])
    grid = np.array([0.0, 0.29, 0.3, 0.5, 0.61, 0.95, 5.0])
    got = coverage_vs_distance(coverage, alive, pose, np.zeros(3), grid)
    np.testing.assert_allclose(got, [[0.0, 0.0, 0.1, 0.1, 0.4, 0.7, 0.7]])
    # Exact area over [0, 1.2]: 0 to 0.3, 0.1 to 0.6, 0.4 to 0.9, then 0.7 held to 1.2.
    area = area_under_distance(coverage, alive, pose, np.zeros(3), 1.2)
    assert area == pytest.approx([(0.1 * 0.3 + 0.4 * 0.3 + 0.7 * 0.3) / 1.2])
    assert area_under_distance(coverage, alive, pose, np.zeros(3), 0.45) == pytest.approx([0.1 * 0.15 / 0.45])
    # A turn in place first (distance 0) counts from d = 0.
    turn = np.zeros((1, 2, 3))
    turn[0, 1, 0] = 1.0
    got = coverage_vs_distance(np.array([[0.2, 0.5]]), np.ones((1, 2), bool), turn, np.zeros(3), np.array([0.0, 0.9, 1.0]))
    np.testing.assert_allclose(got, [[0.2, 0.2, 0.5]])


def test_episode_table_by_hand():
    table = episode_table(_records(), budget=5)
    expected = {
        "success": [0, 1],  # max alive coverage 0.92 (its 0.99 came after the end), 0.97
        "steps": [3, 4],
        "collision": [0, 1],  # the first one's collision came after the end
        "coverage_final": [0.92, 0.97],
        "coverage_auc": [(0.2 + 0.5 + 0.92 * 3) / 5, (0.1 + 0.3 + 0.96 + 0.97 * 2) / 5],
        "decisions_to_90": [3, 3],
        "decisions_to_95": [np.nan, 3],
        "distance": [0.9, 1.5],
        "ate": [0.5, 0.0],
        "map_accuracy_final": [0.8, 0.9],
        "d_opt_mean": [2.0, 3.0],
        "d_opt_median": [2.0, 3.5],
    }
    assert set(table) == set(expected)
    for key, want in expected.items():
        np.testing.assert_allclose(table[key], want, err_msg=key)


def test_records_after_the_end_change_no_metric():
    records = _records()
    before = episode_table(records, budget=6)
    grid = np.linspace(0, 2, 9)
    curve = coverage_vs_distance(records["coverage"], records["alive"], records["pose"], records["start_pose"], grid)
    dead = ~records["alive"]
    changed = {k: np.array(v, copy=True) for k, v in records.items()}
    changed["pose"][dead] = 7.0
    changed["slam_pose"][dead] = -3.0
    changed["coverage"][dead] = 1.0
    changed["collision"][dead] = True
    changed["d_opt"][dead] = np.nan
    changed["map_accuracy"][dead] = 1.0
    after = episode_table(changed, budget=6)
    for key in before:
        np.testing.assert_array_equal(after[key], before[key], err_msg=key)
    np.testing.assert_array_equal(
        coverage_vs_distance(changed["coverage"], changed["alive"], changed["pose"], changed["start_pose"], grid), curve)


def test_the_bootstrap_interval_of_a_normal_mean():
    rng = np.random.default_rng(1)
    n, mu, sd = 2000, 3.0, 2.0
    x = rng.normal(mu, sd, n)
    x_nan = np.concatenate([x, [np.nan] * 5])
    mean, lo, hi = mean_ci(x_nan, n_boot=2000, seed=0)
    assert mean == pytest.approx(x.mean())
    assert lo < mu < hi
    assert hi - lo == pytest.approx(2 * 1.96 * sd / np.sqrt(n), rel=0.2)
    assert mean_ci(x_nan, n_boot=2000, seed=0) == (mean, lo, hi)  # deterministic given the seed
    assert mean_ci(x, n_boot=2000, seed=1) != (mean, lo, hi)
    assert all(np.isnan(mean_ci(np.full(3, np.nan))))


def test_diff_ci_of_identical_paired_inputs_is_exactly_zero():
    x = np.random.default_rng(0).normal(0, 1, 50)
    assert diff_ci(x, x, n_boot=500, seed=0) == (0.0, 0.0, 0.0)
    assert diff_ci(x, x, n_boot=500, seed=0, groups=np.arange(50) % 5) == (0.0, 0.0, 0.0)
    # A shift of 1 on the same episodes: the paired interval is the point, the unpaired is wide.
    d, lo, hi = diff_ci(x + 1, x, n_boot=500, seed=0)
    assert (d, lo, hi) == pytest.approx((1.0, 1.0, 1.0))
    d, lo, hi = diff_ci(x + 1, x, n_boot=500, seed=0, paired=False)
    assert d == pytest.approx(1.0) and lo < 1.0 < hi and hi - lo > 0.5


def test_the_hierarchical_bootstrap_is_wider_for_clustered_groups():
    rng = np.random.default_rng(3)
    groups = np.repeat(np.arange(6), 30)
    x = rng.normal(0, 3, 6)[groups] + rng.normal(0, 0.1, len(groups))  # the spread is between groups
    _, flat_lo, flat_hi = mean_ci(x, n_boot=1000, seed=0)
    mean, lo, hi = mean_ci(x, n_boot=1000, seed=0, groups=groups)
    assert lo < mean < hi
    assert hi - lo > 3 * (flat_hi - flat_lo)
    d, dlo, dhi = diff_ci(x, np.zeros_like(x), n_boot=1000, seed=0, groups=groups)
    assert (d, dlo, dhi) == pytest.approx((mean, lo, hi))


def test_verdict():
    assert verdict(0.1, 0.5) == "held"
    assert verdict(-0.5, -0.1) == "not held"
    assert verdict(-0.1, 0.5) == "inconclusive"
    assert verdict(0.0, 0.5) == "inconclusive"
    assert verdict(-0.5, -0.1, direction=-1) == "held"
    assert verdict(0.1, 0.5, direction=-1) == "not held"
    assert verdict(-0.1, 0.1, direction=-1) == "inconclusive"
    assert verdict(np.nan, np.nan) == "inconclusive"
    with pytest.raises(ValueError):
        verdict(0.1, 0.2, direction=0)


def _reps(share_below: float, n: int = 10_000, direction: int = +1) -> np.ndarray:
    """Replicates with exactly ``share_below`` of them on the far side of zero from ``direction``."""
    k = round(share_below * n)
    return direction * np.concatenate([-np.ones(k), np.ones(n - k)])


def test_p_value_and_interval_agree():
    r = _reps(0.005)
    assert p_value(r) == pytest.approx(0.01)
    assert interval(r, 0.98)[0] > 0  # 1 % in each tail: the 50 negatives sit below it
    assert interval(r, 0.995)[0] < 0  # 0.25 % tails reach them
    assert p_value(np.zeros(100)) == 1.0 and p_value(np.empty(0)) == 1.0
    assert p_value(-r) == p_value(r)


def test_diff_replicates_give_diff_ci():
    rng = np.random.default_rng(3)
    x, y, g = rng.normal(1, 1, 40), rng.normal(0, 1, 40), np.arange(40) % 4
    for paired in (True, False):
        d, reps = diff_replicates(x, y, 500, 7, groups=g, paired=paired)
        assert (d, *interval(reps)) == diff_ci(x, y, 500, 7, groups=g, paired=paired)


def test_holm_three_verdicts_and_its_step_down():
    # p = 0.001, 0.03, 0.04 at levels 0.05/3, 0.05/2, 0.05: the first rejects, the second not,
    # so the third is inconclusive too although its own 95 % interval excludes zero.
    claims = holm([{"replicates": _reps(0.0005), "direction": +1, "name": "a"},
                   {"replicates": _reps(0.015), "direction": +1, "name": "b"},
                   {"replicates": _reps(0.02), "direction": +1, "name": "c"}])
    assert [c["name"] for c in claims] == ["a", "b", "c"]
    assert [c["rank"] for c in claims] == [1, 2, 3]
    assert [c["verdict"] for c in claims] == ["held", "inconclusive", "inconclusive"]
    assert claims[2]["lo"] > 0  # excluded zero at its own level; Holm's step-down stops it
    np.testing.assert_allclose([c["p_holm"] for c in claims], [0.003, 0.06, 0.06])
    np.testing.assert_allclose([c["confidence"] for c in claims], [1 - 0.05 / 3, 1 - 0.05 / 2, 0.95])
    # Without correction each would be held at 95 %; Holm also passes all three when each p is low enough.
    claims = holm([{"replicates": _reps(0.005), "direction": +1}, {"replicates": _reps(0.01), "direction": +1},
                   {"replicates": _reps(0.02, direction=-1), "direction": +1}])
    assert [c["verdict"] for c in claims] == ["held", "held", "not held"]
    # An effect claimed negative and measured negative is held; zero is inconclusive.
    claims = holm([{"replicates": -np.ones(100), "direction": -1}, {"replicates": np.zeros(100), "direction": -1}])
    assert [c["verdict"] for c in claims] == ["held", "inconclusive"]
