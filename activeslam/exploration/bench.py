"""The exploration benchmark: every policy under one particle filter, one decision budget and
one evaluation, on map suites it was never tuned on.

:func:`explore` runs one policy's episodes on a list of maps. Each map is padded to the
shape of its *size bucket* (:func:`size_buckets`: a few padded shapes chosen so that little
is padded; every episode's cost grows with the padded grid) and each episode runs as its
own jitted program for its own budget, so a small map pays neither a large map's grid nor
its budget. One program is compiled per policy and bucket shape (:func:`benchmark` shares
the buckets, and so the programs, between the suites); padding with free, unreachable cells
beyond the map's own walls changes no record. Programs run several at a time, each from its
own host thread (``workers``; one episode's long chain of small operations leaves cores
idle), the largest first; the records are those of one at a time. Episode ``e`` of map ``m`` uses the key
``fold_in(fold_in(key(seed), m), e)`` (common random numbers: every policy sees the same
noise streams on the same map), the robot starts at the map's own start pose, and an episode
ends at a collision or at its own budget (:func:`~activeslam.world.suites.decision_budget`:
500 decisions at env1's reachable area, proportional to the area beyond). What a decision
records: the true and the filter's mean pose, ground-truth coverage, collision, D-opt and
the map accuracy of the best particle's map (the fraction of the cells it has observed whose
occupancy, gmapping's fullness rule, agrees with the true map).

:func:`benchmark` runs a list of policies on a list of suites and returns per (suite,
policy) the episode metrics of :func:`activeslam.exploration.metrics.episode_table` with
95 % bootstrap intervals resampled by map, then by episode within the map (an episode that
never reaches 90 % or 95 % coverage counts its budget: censored, not dropped), the paired
difference of every policy against the heuristic with its interval and verdict, and the
mean coverage curves against decisions and distance. :func:`markdown` writes the tables;
:func:`coverage_figure` draws the curves. :func:`release_programs` drops the kept programs.
"""

from __future__ import annotations

import functools
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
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
from activeslam.world.maps import GridMap, to_map_data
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


#: Size buckets (padded shapes) of :func:`explore` when none are given.
DEFAULT_BUCKETS = 4
# Episodes run this many at a time, each in its own host thread: one episode's program is a
# long chain of small operations that keeps about one core busy, and XLA runs the calls of
# different threads side by side (1.4-1.6x on 2 cores). The records do not depend on it.
DEFAULT_WORKERS = min(8, os.cpu_count() or 1)


def size_buckets(shapes: Sequence[tuple[int, int]], weights: Sequence[float] | None = None,
                 n_buckets: int = DEFAULT_BUCKETS) -> list[tuple[int, int]]:
    """At most ``n_buckets`` padded shapes for maps of ``shapes`` (rows, columns), smallest first.

    The maps, sorted by area, are split into contiguous groups, each padded to its largest
    rows and columns, so as to minimise the padded cells weighted by ``weights`` (an
    episode's decisions: its budget; default 1 each), by dynamic programming over the
    split points. Every map fits at least one of the shapes (:func:`bucket_of`).
    """
    shapes = [(int(h), int(w)) for h, w in shapes]
    if not shapes or n_buckets < 1:
        raise ValueError("size_buckets needs at least one shape and one bucket")
    weights = [1.0] * len(shapes) if weights is None else [float(x) for x in weights]
    order = sorted(range(len(shapes)), key=lambda i: (shapes[i][0] * shapes[i][1], shapes[i]))
    n = len(order)

    def group(i, j):  # maps order[i:j] in one bucket: (padded cost, shape)
        h = max(shapes[k][0] for k in order[i:j])
        w = max(shapes[k][1] for k in order[i:j])
        return h * w * sum(weights[k] for k in order[i:j]), (h, w)

    best = [[(0.0, [])] + [(float("inf"), [])] * n]  # best[b][j]: order[:j] in b buckets
    for b in range(1, min(n_buckets, n) + 1):
        row = [(0.0, [])] + [(float("inf"), [])] * n
        for j in range(1, n + 1):
            for i in range(b - 1, j):
                prev_cost, prev = best[b - 1][i]
                if prev_cost == float("inf") and i > 0:
                    continue
                cost, shape = group(i, j)
                if prev_cost + cost < row[j][0]:
                    row[j] = (prev_cost + cost, prev + [shape])
        best.append(row)
    _, chosen = min((best[b][n] for b in range(1, len(best))), key=lambda x: x[0])
    return sorted(set(chosen), key=lambda hw: (hw[0] * hw[1], hw))


def bucket_of(shape: tuple[int, int], buckets: Sequence[tuple[int, int]]) -> tuple[int, int]:
    """The smallest (by area) of ``buckets`` that holds a map of ``shape``."""
    fits = [b for b in buckets if b[0] >= shape[0] and b[1] >= shape[1]]
    if not fits:
        raise ValueError(f"no bucket of {list(buckets)} holds a {shape[0]}x{shape[1]} map")
    return min(fits, key=lambda b: (b[0] * b[1], b))


def explore(policy: ExplorationPolicy, grids: Sequence[GridMap], episodes: int = 1, seed: int = 0,
            budgets: Sequence[int] | None = None, chunk_steps: int = 25,
            buckets: int | Sequence[tuple[int, int]] = DEFAULT_BUCKETS, horizon: int | None = None,
            workers: int | None = None) -> dict[str, np.ndarray]:
    """Episodes of ``policy`` on ``grids`` (see the module docstring), on the host, each
    episode its own program.

    Args:
      buckets: the padded shapes (rows, columns) maps are padded to (each map to the
        smallest that holds it), or how many :func:`size_buckets` to form from ``grids``.
      horizon: decisions a program can run at most (static; default the largest budget):
        a larger one lets programs be shared with other calls (:func:`benchmark`) and changes
        no record.
      workers: programs run at a time, each from its own host thread, the largest first
        (default ``DEFAULT_WORKERS``); it changes no record.
    Returns:
      the records with leaves [M, T] (M = maps x episodes, map-major; T the largest
      budget), ``alive`` cut at each episode's own budget, ``start_pose`` [M, 3], ``map`` [M]
      (the map's index), ``budget`` [M], ``padded`` [M, 2] (the bucket shape each ran in),
      ``wall_s`` (compile included), ``compile_s`` (the programs compiled by this call) and
      ``run_s`` (the programs' runs alone).
    """
    return _explore(_policy_make_act(policy), policy.init, None, (), grids, episodes, seed, budgets, chunk_steps,
                    buckets=buckets, horizon=horizon, workers=workers)


def explore_agent(trained: Policy, grids: Sequence[GridMap], episodes: int = 1, seed: int = 0,
                  budgets: Sequence[int] | None = None, chunk_steps: int = 25,
                  buckets: int | Sequence[tuple[int, int]] = DEFAULT_BUCKETS, horizon: int | None = None,
                  workers: int | None = None) -> dict[str, np.ndarray]:
    """As :func:`explore` for every trained run of a workdir (:func:`activeslam.runs.checkpoints.load_policy`),
    greedy: M = maps x runs x episodes (map-major, then run); episode ``e`` of a map has the
    same key for every run and for :func:`explore`'s policies (common random numbers). The
    runs and episodes of one map run as one program (a network's decision is cheap beside
    the filter's). ``run`` [M] says which run drove."""
    runs = len(trained.labels)
    run_of = np.tile(np.repeat(np.arange(runs), episodes), len(list(grids)))
    out = _explore(_agent_make_act(trained), None, run_of, trained.states, grids, episodes, seed, budgets,
                   chunk_steps, repeat=runs, per_call=runs * episodes, buckets=buckets, horizon=horizon,
                   workers=workers)
    out["run"] = run_of
    return out


@functools.cache
def _env() -> ActiveSLAMEnv:
    return ActiveSLAMEnv(TaskConfig(slam=True, coverage=True))


@functools.cache
def _policy_make_act(policy: ExplorationPolicy):
    """One ``make_act`` per policy (the programs are cached by it)."""

    def act(memory, obs, state, key):
        return policy.act(memory, obs, state.slam, key)

    return lambda extra: act


_AGENT_ACTS: dict[int, tuple[Any, Callable]] = {}


def _agent_make_act(trained: Policy):
    """One ``make_act`` per loaded workdir: the greedy action of the run ``memory`` names."""
    if id(trained) not in _AGENT_ACTS:
        def make_act(states):
            def act(memory, obs, state, key):
                mine = jax.tree.map(lambda x: x[memory], states)  # only what greedy_action reads is kept
                return trained.agent.greedy_action(mine, obs[None])[0].astype(jnp.int32), memory
            return act
        _AGENT_ACTS[id(trained)] = (trained, make_act)  # the entry keeps the workdir alive: its id stays its own
    return _AGENT_ACTS[id(trained)][1]


_PROGRAMS: dict[tuple, Any] = {}
_COMPILE = threading.Lock()  # one compilation at a time: two threads never build one program twice


def release_programs() -> None:
    """Drop the compiled programs kept for later calls (and the loaded agents they act for).

    XLA's CPU code takes a few memory maps per kernel and a planner's program has hundreds
    of kernels, so a process that keeps every program it ever ran can pass the kernel's
    limit on memory maps (``vm.max_map_count``, 65,530 by default), and the next
    compilation then fails with a segmentation fault. Call this between independent runs in
    one process (a notebook, a test suite); later calls compile again.
    """
    with _COMPILE:
        _PROGRAMS.clear()
        _AGENT_ACTS.clear()


def _program(make_act, init, horizon: int, chunk_steps: int, args: tuple) -> tuple[Any, float]:
    """The compiled rollout for these arguments' shapes, and the seconds compiling it took
    (0 when an earlier call compiled it)."""
    leaves, tree = jax.tree.flatten(args)
    key = (make_act, init, horizon, chunk_steps, tree, tuple((x.shape, str(x.dtype)) for x in leaves))
    with _COMPILE:
        if key in _PROGRAMS:
            return _PROGRAMS[key], 0.0
        env = _env()

        def run(k, p, x, mem):
            return policy_rollout(env, make_act(x), init, k, p, horizon, _record, chunk_steps=chunk_steps,
                                  batched_params=True, init_memory=mem)

        t0 = time.perf_counter()
        _PROGRAMS[key] = jax.jit(run).lower(*args).compile()
        return _PROGRAMS[key], time.perf_counter() - t0


def _explore(make_act, init, memory_of, extra, grids, episodes, seed, budgets, chunk_steps, repeat: int = 1,
             per_call: int = 1, buckets: int | Sequence[tuple[int, int]] = DEFAULT_BUCKETS, horizon: int | None = None,
             workers: int | None = None):
    """Episodes in map-major order (map, then ``repeat``, then episode), ``per_call`` of one
    map per program call, ``workers`` calls at a time (largest first; default
    ``DEFAULT_WORKERS``); ``memory_of`` int[M] the first memory of each (or None: ``init``)."""
    grids = list(grids)
    budgets = [decision_budget(g) for g in grids] if budgets is None else list(budgets)
    if len(budgets) != len(grids):
        raise ValueError(f"{len(budgets)} budgets for {len(grids)} maps")
    workers = DEFAULT_WORKERS if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if isinstance(buckets, int):
        buckets = size_buckets([g.shape for g in grids], budgets, buckets)
    steps = max(budgets)
    horizon = steps if horizon is None else int(horizon)
    if horizon < steps:
        raise ValueError(f"horizon {horizon} is below the largest budget {steps}")
    env = _env()
    per_map = repeat * episodes
    base = jax.random.key(seed)
    t_start = time.perf_counter()
    calls = []  # (rows, padded shape, budget, program arguments), in record order
    for m, grid in enumerate(grids):
        shape = bucket_of(grid.shape, buckets)
        data = jax.tree.map(lambda x: x[None], to_map_data(grid, shape))
        params = env.make_params(data).replace(max_steps=jnp.full((1,), budgets[m], jnp.int32))
        params = jax.tree.map(lambda x: jnp.repeat(x, per_call, axis=0), params)
        keys = [jax.random.fold_in(jax.random.fold_in(base, m), e) for _ in range(repeat) for e in range(episodes)]
        for c in range(0, per_map, per_call):
            rows = slice(m * per_map + c, m * per_map + c + per_call)
            mem = None if memory_of is None else jnp.asarray(memory_of[rows], jnp.int32)
            calls.append((rows, shape, budgets[m], (jnp.stack(keys[c:c + per_call]), params, extra, mem)))

    def call(i):
        args = calls[i][3]
        program, took = _program(make_act, init, horizon, chunk_steps, args)
        t0 = time.perf_counter()
        alive, rec = jax.block_until_ready(program(*args))
        return np.asarray(alive), jax.tree.map(np.asarray, rec), took, time.perf_counter() - t0

    # The longest calls first (padded cells x budget), so that none is left to run alone at the end.
    order = sorted(range(len(calls)), key=lambda i: -calls[i][1][0] * calls[i][1][1] * calls[i][2])
    if workers == 1:
        done = {i: call(i) for i in order}
    else:
        with ThreadPoolExecutor(min(workers, len(calls))) as pool:
            done = dict(zip(order, pool.map(call, order)))
    records: dict[str, np.ndarray] = {}
    alive_all = np.zeros((len(grids) * per_map, steps), bool)
    padded = np.zeros((len(grids) * per_map, 2), np.int64)
    compile_s = run_s = 0.0
    for i, (rows, shape, budget, _) in enumerate(calls):
        alive, rec, took, ran = done[i]
        compile_s += took
        run_s += ran
        alive_all[rows] = alive[:, :steps] & (np.arange(steps) < budget)[None, :]
        for k, v in rec.items():
            v = v[:, :steps]
            if k not in records:
                records[k] = np.zeros((len(alive_all),) + v.shape[1:], v.dtype)
            records[k][rows] = v
        padded[rows] = shape
    wall = time.perf_counter() - t_start
    out = dict(records)
    out["alive"] = alive_all
    out["start_pose"] = np.repeat(np.asarray([g.start_pose for g in grids], np.float64), per_map, axis=0)
    out["map"] = np.repeat(np.arange(len(grids)), per_map)
    out["budget"] = np.repeat(np.asarray(budgets), per_map)
    out["padded"] = padded
    out["wall_s"] = wall
    out["compile_s"] = compile_s
    out["run_s"] = run_s
    return out


def _summary(table: dict[str, np.ndarray], groups: np.ndarray, seed: int) -> dict[str, dict[str, float]]:
    out = {}
    for k in METRICS:
        mean, lo, hi = metrics.mean_ci(table[k], seed=seed, groups=groups)
        out[k] = {"mean": mean, "lo": lo, "hi": hi}
    return out


def benchmark(policies: Sequence[str | ExplorationPolicy], suites: dict[str, Sequence[GridMap]], episodes: int = 2,
              seed: int = 0, reference: str = "heuristic", progress: Callable[[str], None] | None = None,
              agents: dict[str, str] | None = None, buckets: int = DEFAULT_BUCKETS,
              workers: int | None = None) -> dict:
    """Every policy, and every trained agent of ``agents`` (``{label: workdir}``, all its runs
    greedy), on every suite (see the module docstring); a JSON-able dict. The ``buckets``
    size buckets are formed over the maps of all suites together."""
    policies = [make_policy(p) if isinstance(p, str) else p for p in policies]
    agents = dict(agents or {})
    trained = {label: load_policy(w) for label, w in agents.items()}
    results: dict[str, Any] = {"schema": SCHEMA, "machine": machine_info(),
                               "config": {"policies": [p.name for p in policies], "agents": agents,
                                          "episodes": episodes, "seed": seed, "reference": reference}, "suites": {}}
    suites = {name: list(grids) for name, grids in suites.items()}
    every = [g for grids in suites.values() for g in grids]
    every_budget = [decision_budget(g) for g in every]
    # One set of size buckets and one horizon for every suite: a policy compiles once per bucket.
    shapes = size_buckets([g.shape for g in every], every_budget, buckets)
    horizon = max(every_budget)
    results["config"]["buckets"] = [list(b) for b in shapes]
    for suite, grids in suites.items():
        budgets = [decision_budget(g) for g in grids]
        entry = {"maps": [g.name for g in grids], "budgets": budgets, "policies": {}}
        tables, groups_of = {}, {}
        runners = [(p.name, lambda p=p: explore(p, grids, episodes, seed, budgets, buckets=shapes, horizon=horizon,
                                                      workers=workers))
                   for p in policies]
        runners += [(label, lambda t=t: explore_agent(t, grids, episodes, seed, budgets, buckets=shapes,
                                                      horizon=horizon, workers=workers)) for label, t in trained.items()]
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
                "wall_s": rec["wall_s"], "compile_s": rec["compile_s"], "env_steps": env_steps,
            }
            if progress is not None:
                s = entry["policies"][name]["summary"]
                progress(f"{suite} {name}: SR {s['success']['mean']:.2f}, decisions to 95 % "
                         f"{s['decisions_to_95']['mean']:.0f}, collisions {s['collision']['mean']:.2f} "
                         f"({rec['wall_s']:.0f} s, {rec['compile_s']:.0f} s of it compiling, {env_steps} decisions)")
        if reference in tables:
            for name in tables:
                if name != reference:
                    entry["policies"][name]["vs_reference"] = _diffs(tables, groups_of, name, reference, seed)
        # The planners' schedule controls: the default schedule against planning every K decisions.
        schedule = {}
        for name in tables:
            base = name.partition("@")[0]
            if base != name and base in tables:
                schedule[f"{base} − {name}"] = _diffs(tables, groups_of, base, name, seed)
        if schedule:
            entry["schedule_pairs"] = schedule
        results["suites"][suite] = entry
    add_agent_comparisons(results, seed)
    return results


def _diffs(tables: dict, groups_of: dict, a: str, b: str, seed: int) -> dict:
    """Every metric's paired difference ``a - b`` (by map episode), its 95 % interval and verdict."""
    diffs = {}
    for k in METRICS:
        x, y, g = _paired(tables[a][k], groups_of[a], tables[b][k], groups_of[b])
        d, lo, hi = metrics.diff_ci(x, y, seed=seed, groups=g)
        better = -1 if k in LOWER_IS_BETTER else +1
        diffs[k] = {"diff": d, "lo": lo, "hi": hi, "better": metrics.verdict(lo, hi, better)}
    return diffs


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
        rows = [(n, p["vs_reference"]) for n, p in entry["policies"].items() if "vs_reference" in p]
        lines += _diff_table(f"Paired differences against {ref} (policy − {ref}, 95 % interval; \"held\": the "
                             "policy is better with the interval excluding zero):", "policy", rows)
        lines += _diff_table("The planners' schedule (the default, every 4th decision and at once when the target "
                             "may be lost, minus planning every K decisions, paired by map episode; \"held\": the "
                             "default is better with the interval excluding zero):", "pair",
                             list((entry.get("schedule_pairs") or {}).items()))
        lines += _diff_table("Trained agents against each other (the later-listed minus the earlier, paired by map "
                             "episode, each averaged over its runs; \"held\": the later-listed is better with the "
                             "interval excluding zero):", "pair", list((entry.get("agent_pairs") or {}).items()))
    return "\n".join(lines)


def _diff_table(title: str, first: str, rows: list[tuple[str, dict]]) -> list[str]:
    """Markdown lines of a table of paired differences (``rows``: label, :func:`_diffs`);
    none when there are no rows."""
    if not rows:
        return []
    keys = ("success", "decisions_to_95", "coverage_auc", "collision", "ate")
    lines = [title, "", f"| {first} | " + " | ".join(LABELS[k] for k in keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for label, diffs in rows:
        cells = []
        for k in keys:
            d = diffs[k]
            cells.append("–" if d["diff"] is None or not np.isfinite(d["diff"]) else
                         f"{d['diff']:+.{DIGITS[k]}f} [{d['lo']:+.{DIGITS[k]}f}, {d['hi']:+.{DIGITS[k]}f}] {d['better']}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines + [""]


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
