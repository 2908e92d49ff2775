"""The exploration benchmark's program: map accuracy, the episode records and their budgets,
the size buckets (a map padded into a larger bucket records what it records alone), one
episode alone against the same episode in a batch, and ``python -m experiments.evaluate
--policies`` beside the trained agents' protocol."""

import gc
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.exploration import bench, metrics
from activeslam.slam import host
from activeslam.slam.types import FilterState
from activeslam.world.io import load_map
from experiments import evaluate as evaluate_cli


def _filter_with(counts_best: np.ndarray, n_particles: int = 3) -> FilterState:
    h, w, _ = counts_best.shape
    counts = np.zeros((n_particles, h, w, 4), np.float32)
    counts[1] = counts_best  # the best particle is 1
    z = jnp.zeros(())
    return FilterState(particles=jnp.zeros((n_particles, 3)), log_weights=jnp.asarray([-5.0, 0.0, -3.0]),
                       counts=jnp.asarray(counts), match=jnp.zeros((n_particles, h, w, 2)), origin=jnp.zeros(2),
                       step=z, n_resamples=z, n_updates=z, travel=z, turn=z, since=z)


def test_map_accuracy_counts_the_observed_cells_that_agree_with_the_true_map():
    m = host.MARGIN_CELLS
    occupancy = np.zeros((12, 14), bool)
    occupancy[5, :] = True
    h, w = 12 + 2 * m + 2, 14 + 2 * m + 2
    counts = np.zeros((h, w, 4), np.float32)
    # Observe rows 3..7 of the world map, correctly: walls hit, free cells only visited.
    for i in range(3, 8):
        for j in range(14):
            counts[i + m, j + m, 1] = 4.0
            counts[i + m, j + m, 0] = 4.0 if occupancy[i, j] else 0.0
    filt = _filter_with(counts)
    assert float(bench.map_accuracy(filt, jnp.asarray(occupancy), 0.1)) == pytest.approx(1.0)
    # Two wrong cells out of 5 * 14 observed.
    counts[5 + m, 0 + m, 0] = 0.0
    counts[3 + m, 2 + m, 0] = 3.0
    filt = _filter_with(counts)
    assert float(bench.map_accuracy(filt, jnp.asarray(occupancy), 0.1)) == pytest.approx(68 / 70, rel=1e-6)
    # A cell in the margin, outside the world map, counts as free.
    counts[1, 1, 1] = 2.0
    counts[1, 1, 0] = 2.0
    assert float(bench.map_accuracy(_filter_with(counts), jnp.asarray(occupancy), 0.1)) == pytest.approx(68 / 71)


def test_explore_records_every_map_and_cuts_each_episode_at_its_own_budget():
    grids = [load_map("env2"), load_map("env1")]
    rec = bench.explore(bench.make_policy("heuristic"), grids, episodes=2, seed=3, budgets=[25, 50], workers=3)
    assert rec["alive"].shape == (4, 50)
    np.testing.assert_array_equal(rec["alive"].sum(1), [25, 25, 50, 50])  # the heuristic does not crash here
    np.testing.assert_array_equal(rec["map"], [0, 0, 1, 1])
    np.testing.assert_allclose(rec["start_pose"], [grids[0].start_pose] * 2 + [grids[1].start_pose] * 2)
    cov = np.where(rec["alive"], rec["coverage"], np.nan)
    assert np.all(np.diff(cov[:, :25], axis=1) >= -1e-6)  # coverage never falls
    table = metrics.episode_table(rec, 50)
    assert np.all(table["distance"] > 1.0) and np.all(table["map_accuracy_final"] > 0.8)
    # Two episodes of one map differ only by their noise streams; the same seed gives the same
    # records, whether the episodes run three at a time (largest first) or one after another.
    again = bench.explore(bench.make_policy("heuristic"), grids, episodes=2, seed=3, budgets=[25, 50], workers=1)
    timings = {"wall_s", "compile_s", "run_s"}
    assert set(again) == set(rec) and {"pose", "slam_pose", "d_opt", "map_accuracy", "padded"} <= set(rec)
    for k in set(rec) - timings:
        np.testing.assert_array_equal(again[k], rec[k], err_msg=k)
    assert not np.array_equal(rec["slam_pose"][0], rec["slam_pose"][1])  # the two episodes' noise differs
    with pytest.raises(ValueError, match="workers"):
        bench.explore(bench.make_policy("heuristic"), grids, budgets=[25, 50], workers=0)


@pytest.mark.slow
def test_a_budget_past_the_tasks_time_limit_is_the_episodes_own():
    # The env's own time limit is the episode's budget (not the task's default 500).
    long = bench.explore(bench.make_policy("heuristic"), [load_map("env1")], episodes=1, seed=3, budgets=[600])
    assert long["alive"].sum() == 600


@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="counts the process's memory maps (Linux)")
def test_released_programs_give_back_their_memory_maps_and_compile_again():
    def maps():
        with open("/proc/self/maps") as f:
            return sum(1 for _ in f)

    grid, policy = [load_map("env1")], bench.make_policy("heuristic")
    first = bench.explore(policy, grid, episodes=1, seed=1, budgets=[10], workers=1)
    assert bench.explore(policy, grid, episodes=1, seed=1, budgets=[10], workers=1)["compile_s"] == 0.0  # kept
    held = maps()
    bench.release_programs()
    jax.clear_caches()
    gc.collect()
    # The program's kernels held hundreds of maps; they are unmapped once nothing holds it.
    assert maps() < held - 300
    again = bench.explore(policy, grid, episodes=1, seed=1, budgets=[10], workers=1)
    assert again["compile_s"] > 0.0
    for k in ("alive", "pose", "coverage", "d_opt"):
        np.testing.assert_array_equal(again[k], first[k], err_msg=k)


def test_size_buckets_hold_every_map_and_pad_least():
    shapes = [(100, 100), (110, 100), (300, 300), (310, 290)]
    assert bench.size_buckets(shapes, n_buckets=1) == [(310, 300)]
    assert bench.size_buckets(shapes, n_buckets=2) == [(110, 100), (310, 300)]
    # As many buckets as maps: none padded (smallest area first).
    assert bench.size_buckets(shapes, n_buckets=4) == [(100, 100), (110, 100), (310, 290), (300, 300)]
    assert bench.size_buckets(shapes, n_buckets=9) == bench.size_buckets(shapes, n_buckets=4)
    # The weights (budgets) weigh the padded cells: a heavy 200 x 200 map is not padded to
    # 210 x 210 (the light 100 x 100 one is, instead); unweighted, it would be.
    three = [(100, 100), (200, 200), (210, 210)]
    assert bench.size_buckets(three, [1, 50, 1], n_buckets=2) == [(200, 200), (210, 210)]
    assert bench.size_buckets(three, n_buckets=2) == [(100, 100), (210, 210)]
    for n in range(1, 5):
        buckets = bench.size_buckets(shapes, n_buckets=n)
        assert len(buckets) <= n
        for shape in shapes:
            b = bench.bucket_of(shape, buckets)
            assert b[0] >= shape[0] and b[1] >= shape[1]
    assert bench.bucket_of((100, 100), [(310, 300), (110, 100)]) == (110, 100)  # the smallest that holds it
    with pytest.raises(ValueError, match="no bucket"):
        bench.bucket_of((400, 10), [(310, 300)])


@pytest.mark.parametrize("name", ["heuristic", pytest.param("frontier", marks=pytest.mark.slow)])
def test_a_map_padded_into_a_larger_bucket_records_what_it_records_alone(name):
    grids = [load_map("env2"), load_map("env1")]
    p = bench.make_policy(name)
    shared = bench.explore(p, grids, episodes=2, seed=3, budgets=[40, 30], buckets=[grids[1].shape])
    own = bench.explore(p, grids, episodes=2, seed=3, budgets=[40, 30], buckets=2)
    alone = bench.explore(p, grids[:1], episodes=2, seed=3, budgets=[40])
    np.testing.assert_array_equal(shared["padded"], [grids[1].shape] * 4)
    np.testing.assert_array_equal(own["padded"], [grids[0].shape] * 2 + [grids[1].shape] * 2)
    assert shared["alive"].shape == (4, 40) and alone["alive"].shape == (2, 40)
    assert shared["alive"][:2].sum() == 80  # neither policy collides in 40 decisions here
    for k in metrics.RECORD_KEYS + ("map_accuracy", "updated", "budget", "map"):
        np.testing.assert_array_equal(shared[k], own[k], err_msg=k)  # same records, padded or not
        if k != "map":
            np.testing.assert_array_equal(shared[k][:2], alone[k], err_msg=k)  # same keys as the map alone
    if name == "heuristic":  # a longer horizon (a program shared with larger budgets) changes nothing
        longer = bench.explore(p, grids[:1], episodes=2, seed=3, budgets=[40], horizon=75)
        for k in metrics.RECORD_KEYS:
            np.testing.assert_array_equal(longer[k], alone[k], err_msg=k)
    assert shared["compile_s"] >= 0 and shared["run_s"] > 0 and shared["wall_s"] >= shared["run_s"]


@pytest.mark.slow
def test_one_episode_alone_drives_as_it_does_in_a_batch():
    # One episode runs its policy unbatched (a lax.cond takes one branch); in a batch the
    # same episode, with the same key, takes the same decisions (the same true poses).
    from activeslam.agents.rollout import policy_rollout

    env = bench._env()
    params = env.make_params("env1")
    p = bench.make_policy("frontier")
    act = bench._policy_make_act(p)(())
    keys = jax.random.split(jax.random.key(4), 2)
    run = jax.jit(lambda k: policy_rollout(env, act, p.init, k, params, 30, bench._record))
    alive2, rec2 = run(keys)
    alive1, rec1 = run(keys[:1])
    np.testing.assert_array_equal(alive1[0], alive2[0])
    for k in ("pose", "coverage", "collision"):
        np.testing.assert_array_equal(rec1[k][0], rec2[k][0], err_msg=k)
    # The filter's mean in a batch of one and of two differs in the last float bits only.
    np.testing.assert_allclose(rec1["slam_pose"][0], rec2["slam_pose"][0], rtol=0, atol=1e-5)


@pytest.mark.slow
def test_the_benchmark_pairs_a_planners_schedule_with_its_default(monkeypatch):
    # Stand-ins with the planners' names (the heuristic and random, cheap to run) exercise the
    # pairing: "frontier" and "frontier@1" drive alike (the same keys), so every paired
    # difference is exactly zero; "toed" (the heuristic) covers more than "toed@2" (random).
    import dataclasses

    monkeypatch.setattr(bench, "decision_budget", lambda grid: 25)
    heuristic, rand = bench.make_policy("heuristic"), bench.make_policy("random")
    named = [dataclasses.replace(heuristic, name="frontier"), dataclasses.replace(heuristic, name="frontier@1"),
             dataclasses.replace(heuristic, name="toed"), dataclasses.replace(rand, name="toed@2"), heuristic]
    results = bench.benchmark(named, {"builtin": [load_map("env1"), load_map("env2")]}, episodes=2, seed=1)
    entry = results["suites"]["builtin"]
    assert set(entry["schedule_pairs"]) == {"frontier − frontier@1", "toed − toed@2"}
    same = entry["schedule_pairs"]["frontier − frontier@1"]
    for k in bench.METRICS:
        if same[k]["diff"] is not None and np.isfinite(same[k]["diff"]):
            assert same[k]["diff"] == 0 and same[k]["lo"] == 0 and same[k]["hi"] == 0, k
    assert entry["schedule_pairs"]["toed − toed@2"]["coverage_auc"]["diff"] > 0
    assert set(entry["policies"]) == {"frontier", "frontier@1", "toed", "toed@2", "heuristic"}
    assert "vs_reference" in entry["policies"]["toed@2"] and "vs_reference" not in entry["policies"]["heuristic"]
    text = bench.markdown(results)
    assert "The planners' schedule" in text and "| frontier − frontier@1 | +0.00 [+0.00, +0.00]" in text
    assert "Paired differences against heuristic" in text


def test_evaluate_runs_policies_without_a_workdir_and_refuses_an_unknown_one(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert evaluate_cli.main(["--policies", "random", "--maps", "env2", "--episodes", "2", "--out", str(out)]) == 0
    results = json.loads(out.read_text())
    entry = results["maps"]["env2"]["agents"]["random"]
    assert entry["seeds"][0]["episodes"] == 2
    assert entry["summary"]["collision_rate"]["mean"] == 1.0  # random driving hits a wall within 500 decisions
    assert results["agents"]["random"] == {"workdir": None, "agent": "random", "seeds": [0]}
    bad = tmp_path / "bad.json"
    assert evaluate_cli.main(["--policies", "random,astar", "--maps", "env2", "--out", str(bad)]) == 2
    assert "unknown policy 'astar'" in capsys.readouterr().err and not bad.exists()
    assert evaluate_cli.main(["--maps", "env2", "--out", str(bad)]) == 2
    assert not bad.exists()


@pytest.mark.slow
def test_a_trained_workdirs_runs_drive_the_same_episodes_as_a_policy_of_each_run(tmp_path):
    from activeslam.policies.base import ExplorationPolicy
    from activeslam.runs.checkpoints import load_policy
    from activeslam.runs.config import ExperimentConfig
    from activeslam.runs.experiment import run_experiment

    work = tmp_path / "q"
    run_experiment(ExperimentConfig(agent="qlearning", map="env1", episodes=8, seeds=2, chunk_steps=64, eval_episodes=1,
                                    eval_every=0), str(work), progress=False, print_fn=lambda s: None)
    trained = load_policy(str(work))
    grids = [load_map("env2")]
    rec = bench.explore_agent(trained, grids, episodes=1, seed=5, budgets=[25])
    np.testing.assert_array_equal(rec["run"], [0, 1])
    np.testing.assert_array_equal(rec["map"], [0, 0])
    for r in range(2):
        state = jax.tree.map(lambda x: x[r], trained.states)
        policy = ExplorationPolicy(f"run{r}", lambda: (), lambda m, o, f, k, s=state: (
            trained.agent.greedy_action(s, o[None])[0].astype(jnp.int32), m), False, "one run")
        alone = bench.explore(policy, grids, episodes=1, seed=5, budgets=[25])
        np.testing.assert_array_equal(alone["pose"][0], rec["pose"][r])  # same keys, same agent: same episode
