"""The exploration benchmark: every policy under one particle filter, one decision budget and
one evaluation, on map suites it was never tuned on.

:func:`explore` runs one policy's episodes on a list of maps in one jitted program: the
maps are padded to a common shape and stacked (:func:`~activeslam.world.maps.stack_maps`),
episode ``e`` of map ``m`` uses the key ``fold_in(fold_in(key(seed), m), e)`` (common random
numbers: every policy sees the same noise streams on the same map), the robot starts at the
map's own start pose, and every episode runs to the largest budget of the stack while its
own budget (:func:`~activeslam.world.suites.decision_budget`: 500 decisions at env1's
reachable area, proportional to the area beyond) masks its records. What a decision records:
the true and the filter's mean pose, ground-truth coverage, collision, D-opt and the map
accuracy of the best particle's map (the fraction of the cells it has observed whose
occupancy, gmapping's fullness rule, agrees with the true map).

:func:`benchmark` runs a list of policies on a list of suites and returns per (suite,
policy) the episode metrics of :func:`activeslam.exploration.metrics.episode_table` with
95 % bootstrap intervals resampled by map, then by episode within the map (an episode that
never reaches 90 % or 95 % coverage counts its budget: censored, not dropped), the paired
difference of every policy against the heuristic with its interval and verdict, and the
mean coverage curves against decisions and distance. :func:`markdown` writes the tables;
:func:`coverage_figure` draws the curves.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.agents.rollout import policy_rollout
from activeslam.exploration import metrics
from activeslam.policies.base import ExplorationPolicy, make_policy
from activeslam.runs.checkpoints import Policy, load_policy
from activeslam.runs.machine import machine_info
from activeslam.slam import host
from activeslam.task.env import ActiveSLAMEnv, TaskConfig
from activeslam.world.maps import GridMap, stack_maps
from activeslam.world.suites import decision_budget, suite_maps

SCHEMA = "activeslam.exploration/1"
METRICS = ("success", "coverage_auc", "decisions_to_90", "decisions_to_95", "collision", "distance", "ate",
           "map_accuracy_final", "d_opt_median")
# Lower is better for these (the rest: higher); the paired differences are policy - heuristic.
LOWER_IS_BETTER = {"decisions_to_90", "decisions_to_95", "collision", "distance", "ate", "d_opt_median"}
DISTANCE_GRID_M = np.linspace(0.0, 150.0, 151)


def map_accuracy(filter_state, occupancy: jnp.ndarray, occ_threshold) -> jnp.ndarray:
    """f32[] the fraction of the best particle's observed cells (``visits > 0``) whose
    occupancy (``hits > occ_threshold * visits``) agrees with the true map (the filter's grid
    is the world map's plus :data:`~activeslam.slam.host.MARGIN_CELLS` on every side; cells
    outside the world map count as free)."""
    best = jnp.argmax(filter_state.log_weights)
    counts = filter_state.counts[best]
    hits, visits = counts[..., 0], counts[..., 1]
    h, w = visits.shape
    m = host.MARGIN_CELLS
    true = jnp.zeros((h, w), bool)
    true = jax.lax.dynamic_update_slice(true, occupancy[: h - m, : w - m], (m, m))
    seen = visits > 0
    agree = seen & ((hits > occ_threshold * visits) == true)
    return agree.sum() / jnp.maximum(seen.sum(), 1)


def _record(action, reward, terminated, truncated, info, state, params):
    return {"pose": info.pose, "slam_pose": info.slam_pose, "coverage": info.coverage, "collision": info.collision,
            "d_opt": info.criteria["d_opt"], "updated": info.updated,
            "map_accuracy": map_accuracy(state.slam, params.map.occupancy, params.filter.occ_threshold)}


def explore(policy: ExplorationPolicy, grids: Sequence[GridMap], episodes: int = 1, seed: int = 0,
            budgets: Sequence[int] | None = None, chunk_steps: int = 25) -> dict[str, np.ndarray]:
    """Episodes of ``policy`` on ``grids`` (see the module docstring), on the host.

    Returns the records with leaves [M, T] (M = maps x episodes, map-major; T the largest
    budget), ``alive`` cut at each episode's own budget, ``start_pose`` [M, 3], ``map`` [M]
    (the map's index), ``budget`` [M], and ``wall_s`` (compile included).
    """

    def act(memory, obs, state, key):
        return policy.act(memory, obs, state.slam, key)

    return _explore(lambda extra: act, policy.init, None, (), grids, episodes, seed, budgets, chunk_steps)


def explore_agent(trained: Policy, grids: Sequence[GridMap], episodes: int = 1, seed: int = 0,
                  budgets: Sequence[int] | None = None, chunk_steps: int = 25) -> dict[str, np.ndarray]:
    """As :func:`explore` for every trained run of a workdir (:func:`activeslam.runs.checkpoints.load_policy`),
    greedy: M = maps x runs x episodes (map-major, then run); episode ``e`` of a map has the
    same key for every run and for :func:`explore`'s policies (common random numbers).
    ``run`` [M] says which run drove."""
    runs = len(trained.labels)

    def make_act(states):
        def act(memory, obs, state, key):
            mine = jax.tree.map(lambda x: x[memory], states)  # only what greedy_action reads is kept
            return trained.agent.greedy_action(mine, obs[None])[0].astype(jnp.int32), memory
        return act

    run_of = np.tile(np.repeat(np.arange(runs), episodes), len(list(grids)))
    out = _explore(make_act, None, jnp.asarray(run_of, jnp.int32), trained.states, grids, episodes, seed, budgets,
                   chunk_steps, repeat=runs)
    out["run"] = run_of
    return out


def _explore(make_act, init, init_memory, extra, grids, episodes, seed, budgets, chunk_steps, repeat: int = 1):
    grids = list(grids)
    budgets = [decision_budget(g) for g in grids] if budgets is None else list(budgets)
    env = ActiveSLAMEnv(TaskConfig(slam=True, coverage=True))
    stacked = stack_maps(grids)
    params = env.make_params(stacked)
    n_maps, max_steps = len(grids), max(budgets)
    per_map = repeat * episodes
    params = jax.tree.map(lambda x: jnp.repeat(x, per_map, axis=0), params)
    budget = np.repeat(np.asarray(budgets), per_map)
    params = params.replace(max_steps=jnp.asarray(budget, jnp.int32))  # each episode's own time limit
    base = jax.random.key(seed)
    keys = jnp.stack([jax.random.fold_in(jax.random.fold_in(base, m), e)
                      for m in range(n_maps) for _ in range(repeat) for e in range(episodes)])
    program = jax.jit(lambda k, p, x, mem: policy_rollout(env, make_act(x), init, k, p, max_steps, _record,
                                                          chunk_steps=chunk_steps, batched_params=True,
                                                          init_memory=mem))
    t0 = time.perf_counter()
    alive, rec = jax.block_until_ready(program(keys, params, extra, init_memory))
    wall = time.perf_counter() - t0
    out = {k: np.asarray(v) for k, v in rec.items()}
    out["alive"] = np.asarray(alive) & (np.arange(max_steps)[None, :] < budget[:, None])
    out["start_pose"] = np.repeat(np.asarray([g.start_pose for g in grids], np.float64), per_map, axis=0)
    out["map"] = np.repeat(np.arange(n_maps), per_map)
    out["budget"] = budget
    out["wall_s"] = wall
    return out


def _summary(table: dict[str, np.ndarray], groups: np.ndarray, seed: int) -> dict[str, dict[str, float]]:
    out = {}
    for k in METRICS:
        mean, lo, hi = metrics.mean_ci(table[k], seed=seed, groups=groups)
        out[k] = {"mean": mean, "lo": lo, "hi": hi}
    return out


def benchmark(policies: Sequence[str | ExplorationPolicy], suites: dict[str, Sequence[GridMap]], episodes: int = 2,
              seed: int = 0, reference: str = "heuristic", progress: Callable[[str], None] | None = None,
              agents: dict[str, str] | None = None) -> dict:
    """Every policy, and every trained agent of ``agents`` (``{label: workdir}``, all its runs
    greedy), on every suite (see the module docstring); a JSON-able dict."""
    policies = [make_policy(p) if isinstance(p, str) else p for p in policies]
    agents = dict(agents or {})
    trained = {label: load_policy(w) for label, w in agents.items()}
    results: dict[str, Any] = {"schema": SCHEMA, "machine": machine_info(),
                               "config": {"policies": [p.name for p in policies], "agents": agents,
                                          "episodes": episodes, "seed": seed, "reference": reference}, "suites": {}}
    for suite, grids in suites.items():
        grids = list(grids)
        budgets = [decision_budget(g) for g in grids]
        entry = {"maps": [g.name for g in grids], "budgets": budgets, "policies": {}}
        tables, groups_of = {}, {}
        runners = [(p.name, lambda p=p: explore(p, grids, episodes, seed, budgets)) for p in policies]
        runners += [(label, lambda t=t: explore_agent(t, grids, episodes, seed, budgets)) for label, t in trained.items()]
        for name, run in runners:
            rec = run()
            table = metrics.episode_table(rec, max(budgets))
            for level in ("decisions_to_90", "decisions_to_95"):  # censored at the episode's budget
                table[level] = np.where(np.isnan(table[level]), rec["budget"], table[level])
            tables[name], groups_of[name] = table, rec["map"]
            curve = metrics.coverage_vs_decisions(rec["coverage"], rec["alive"], max(budgets))
            dist = metrics.coverage_vs_distance(rec["coverage"], rec["alive"], rec["pose"], rec["start_pose"],
                                                DISTANCE_GRID_M)
            env_steps = int(rec["alive"].sum())
            entry["policies"][name] = {
                "summary": _summary(table, rec["map"], seed),
                "episodes": {k: np.asarray(v, np.float64).tolist() for k, v in table.items()},
                "map": rec["map"].tolist(),
                "coverage_curve": curve.mean(0).tolist(),
                "coverage_distance": dist.mean(0).tolist(),
                "wall_s": rec["wall_s"], "env_steps": env_steps,
            }
            if progress is not None:
                s = entry["policies"][name]["summary"]
                progress(f"{suite} {name}: SR {s['success']['mean']:.2f}, decisions to 95 % "
                         f"{s['decisions_to_95']['mean']:.0f}, collisions {s['collision']['mean']:.2f} "
                         f"({rec['wall_s']:.0f} s, {env_steps} decisions)")
        if reference in tables:
            for name, table in tables.items():
                if name == reference:
                    continue
                diffs = {}
                for k in METRICS:
                    x, y, g = _paired(table[k], groups_of[name], tables[reference][k], groups_of[reference])
                    d, lo, hi = metrics.diff_ci(x, y, seed=seed, groups=g)
                    better = -1 if k in LOWER_IS_BETTER else +1
                    diffs[k] = {"diff": d, "lo": lo, "hi": hi, "better": metrics.verdict(lo, hi, better)}
                entry["policies"][name]["vs_reference"] = diffs
        results["suites"][suite] = entry
    add_agent_comparisons(results, seed)
    return results


def add_agent_comparisons(results: dict, seed: int = 0) -> None:
    """For every pair of the trained agents, the later-listed B against the earlier A, the
    paired difference B - A of every metric per suite (by map episode, each agent averaged
    over its runs first; bootstrap by map, then episode), under ``suite["agent_pairs"]``
    (list the baseline agent first: ``env1``, then ``procedural``)."""
    labels = list(results["config"].get("agents") or {})
    episodes = results["config"]["episodes"]
    for entry in results["suites"].values():
        pairs = {}
        for i, a in enumerate(labels):
            for b in labels[i + 1:]:
                pa, pb = entry["policies"][b], entry["policies"][a]
                diffs = {}
                for k in METRICS:
                    x, y, g = _paired_runs(pa["episodes"][k], pb["episodes"][k], len(entry["maps"]), episodes)
                    d, lo, hi = metrics.diff_ci(x, y, seed=seed, groups=g)
                    better = -1 if k in LOWER_IS_BETTER else +1
                    diffs[k] = {"diff": d, "lo": lo, "hi": hi, "better": metrics.verdict(lo, hi, better)}
                pairs[f"{b} − {a}"] = diffs
        entry["agent_pairs"] = pairs


def _paired_runs(x, y, n_maps: int, episodes: int):
    """Two trained agents' episodes (map-major, then run, then episode) averaged over their
    runs: one value per map episode each, with the map of each."""
    with np.errstate(all="ignore"):
        xm = np.nanmean(np.asarray(x, np.float64).reshape(n_maps, -1, episodes), axis=1).reshape(-1)
        ym = np.nanmean(np.asarray(y, np.float64).reshape(n_maps, -1, episodes), axis=1).reshape(-1)
    return xm, ym, np.repeat(np.arange(n_maps), episodes)


def _paired(x, gx, y, gy):
    """Episodes of two rows paired by map and episode. A trained agent's row holds R runs per
    map episode (map-major, then run, then episode): it is averaged over its runs first, so
    each map episode pairs with the reference's same episode (same keys)."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if len(x) != len(y):
        maps = len(np.unique(gy))
        r, episodes = len(x) // len(y), len(y) // maps
        with np.errstate(all="ignore"):
            x = np.nanmean(x.reshape(maps, r, episodes), axis=1).reshape(-1)
    return x, y, gy


def default_suites(names: Sequence[str], n_maps: int = 20, take: int | None = None) -> dict[str, list[GridMap]]:
    """The named suites (``builtin``, ``mazes``, ``rooms``: :func:`~activeslam.world.suites.suite_maps`),
    each of ``n_maps`` maps, the first ``take`` of each kept when given (the smallest: a
    suite's maps grow with their index)."""
    out = {}
    for name in names:
        grids = suite_maps(name, n_maps)
        out[name] = grids[:take] if take and name != "builtin" else grids
    return out


def _fmt(s: dict, digits: int) -> str:
    if s["mean"] is None or not np.isfinite(s["mean"]):
        return "–"
    return f"{s['mean']:.{digits}f} [{s['lo']:.{digits}f}, {s['hi']:.{digits}f}]"


DIGITS = {"success": 2, "coverage_auc": 3, "decisions_to_90": 0, "decisions_to_95": 0, "collision": 2, "distance": 1,
          "ate": 3, "map_accuracy_final": 3, "d_opt_median": 6}
LABELS = {"success": "SR", "coverage_auc": "coverage AUC", "decisions_to_90": "decisions to 90 %",
          "decisions_to_95": "decisions to 95 %", "collision": "collisions", "distance": "distance (m)",
          "ate": "ATE (m)", "map_accuracy_final": "map accuracy", "d_opt_median": "D-opt median"}


def markdown(results: dict) -> str:
    """One table per suite (mean and 95 % interval of every metric per policy), and one of the
    paired differences against the reference policy with their verdicts."""
    lines = []
    ref = results["config"]["reference"]
    for suite, entry in results["suites"].items():
        lines += [f"### {suite} ({len(entry['maps'])} maps, budgets {min(entry['budgets'])}–{max(entry['budgets'])} "
                  f"decisions, {results['config']['episodes']} episodes per map)", ""]
        lines.append("| policy | " + " | ".join(LABELS[k] for k in METRICS) + " |")
        lines.append("|---" * (len(METRICS) + 1) + "|")
        for name, p in entry["policies"].items():
            lines.append(f"| {name} | " + " | ".join(_fmt(p["summary"][k], DIGITS[k]) for k in METRICS) + " |")
        lines.append("")
        rows = [(n, p) for n, p in entry["policies"].items() if "vs_reference" in p]
        if rows:
            keys = ("success", "decisions_to_95", "coverage_auc", "collision", "ate")
            lines.append(f"Paired differences against {ref} (policy − {ref}, 95 % interval; "
                         "\"held\": the policy is better with the interval excluding zero):")
            lines.append("")
            lines.append("| policy | " + " | ".join(LABELS[k] for k in keys) + " |")
            lines.append("|---" * (len(keys) + 1) + "|")
            for name, p in rows:
                cells = []
                for k in keys:
                    d = p["vs_reference"][k]
                    if d["diff"] is None or not np.isfinite(d["diff"]):
                        cells.append("–")
                    else:
                        cells.append(f"{d['diff']:+.{DIGITS[k]}f} [{d['lo']:+.{DIGITS[k]}f}, {d['hi']:+.{DIGITS[k]}f}] "
                                     f"{d['better']}")
                lines.append(f"| {name} | " + " | ".join(cells) + " |")
            lines.append("")
        pairs = entry.get("agent_pairs") or {}
        if pairs:
            keys = ("success", "decisions_to_95", "coverage_auc", "collision", "ate")
            lines.append("Trained agents against each other (the later-listed minus the earlier, paired by map "
                         "episode, each averaged over its runs; \"held\": the later-listed is better with the "
                         "interval excluding zero):")
            lines.append("")
            lines.append("| pair | " + " | ".join(LABELS[k] for k in keys) + " |")
            lines.append("|---" * (len(keys) + 1) + "|")
            for pair, diffs in pairs.items():
                cells = []
                for k in keys:
                    d = diffs[k]
                    cells.append("–" if d["diff"] is None or not np.isfinite(d["diff"]) else
                                 f"{d['diff']:+.{DIGITS[k]}f} [{d['lo']:+.{DIGITS[k]}f}, {d['hi']:+.{DIGITS[k]}f}] "
                                 f"{d['better']}")
                lines.append(f"| {pair} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines)


def coverage_figure(results: dict, path: str) -> None:
    """Mean coverage against decisions and against distance, one row per suite."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    suites = list(results["suites"])
    fig = Figure(figsize=(10, 3.2 * len(suites)))
    FigureCanvasAgg(fig)
    for i, suite in enumerate(suites):
        entry = results["suites"][suite]
        ax1 = fig.add_subplot(len(suites), 2, 2 * i + 1)
        ax2 = fig.add_subplot(len(suites), 2, 2 * i + 2)
        for name, p in entry["policies"].items():
            c = np.asarray(p["coverage_curve"])
            ax1.plot(np.arange(1, len(c) + 1), c, label=name)
            ax2.plot(DISTANCE_GRID_M, p["coverage_distance"], label=name)
        ax1.set(xlabel="decisions", ylabel="coverage", title=f"{suite}: coverage vs decisions", ylim=(0, 1.02))
        ax2.set(xlabel="distance driven (m)", ylabel="coverage", title=f"{suite}: coverage vs distance", ylim=(0, 1.02))
        ax1.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
