"""Greedy evaluation of trained agents with the SLAM on (Table 3, Fig. 6 and Fig. 7 data).

:func:`evaluate_workdirs` is what ``python -m experiments.evaluate`` calls. For every map and
every agent of the given training workdirs (:func:`activeslam.runs.checkpoints.load_policy`)
it runs ``episodes`` greedy episodes per trained seed in :class:`~activeslam.task.env.ActiveSLAMEnv`
with ``slam=True`` and ground-truth coverage, and reports

* per seed (one trained run): success rate (coverage > 95 % at least once, the paper's SR),
  mean steps, mean extrinsic return R_F (Eq. 11, what Table 3 reports), collision rate,
  resampling events per episode (the loop closures of Fig. 7), mean D-opt over the episode
  and final coverage;
* over seeds: the mean and the population standard deviation (``ddof=0``) of each;
* per step (Fig. 6): the mean of every criterion over all (seed, episode) pairs still alive
  at that step, its 95 % confidence half-width ``1.96 sd / sqrt(n)`` (normal approximation,
  ``sd`` with ``ddof=1``; 0 where ``n = 1``), ``n`` itself, and the mean coverage (an ended
  episode keeps the coverage it reached); the arrays stop at the longest episode;
* for Fig. 7, the first ``keep_trajectories`` episodes of the lowest seed: true and SLAM
  poses, the filter's xy covariance block and the resampling flags per step.

The rollout (:func:`rollout`, over :func:`activeslam.agents.rollout.greedy_rollout`) is one jitted program per (agent group, map): every run of the
group and every episode in lockstep (``vmap``), stepping in chunks of ``chunk_steps``
decisions (a ``lax.scan``) inside a ``lax.while_loop`` that stops once every episode of the
batch has ended, so that early collisions (env3) do not pay for 500 steps. Agents whose
learner states have the same shapes (``dqn`` and ``ddqn``) share one program.

Randomness: episode ``i`` of the run trained with seed ``s`` uses
``fold_in(fold_in(key(seed), s), i)``, and step ``t`` of it ``fold_in(episode_key, t)``: the
results are a deterministic function of ``seed``, and agents trained with the same seed see
the same reset and sensor-noise streams (common random numbers), whatever the batching.

Results (a JSON-able dict; NaN is written as null)::

    schema: "activeslam.evaluation/1"
    config: {workdirs, maps, episodes, seed, keep_trajectories, slam: true, policy: "greedy"}
    machine: activeslam.runs.machine.machine_info()
    agents: {label: {workdir, agent (the trained agent's name), seeds [trained seeds]}}
    maps: {map (as given: a name or a path): {
        max_steps, success_coverage, start_pose [x, y, theta],
        agents: {label: {
            agent, workdir,
            seeds: [{map, agent, workdir, seed, episodes, success_rate, steps, return,
                     collision_rate, resamples, d_opt_mean, coverage_final}]   # one per trained seed
            summary: {success_rate | steps | return | collision_rate | resamples | d_opt_mean |
                      coverage_final: {mean, std}}                           # over seeds, ddof=0
            per_step: {n [T] episodes alive, coverage [T],
                       d_opt | a_opt | t_opt | e_opt | entropy: {mean [T], ci95 [T]}}
            d_opt_episodes: [[D-opt per step] per episode of the lowest seed]   # Fig. 6 background
            trajectories: [{map, seed, episode, steps, success, collision, pose [steps, 3],
                            slam_pose [steps, 3], sigma_xy [steps, 3] (sxx, sxy, syy),
                            sigma [steps, 9], resampled [steps], coverage [steps], action [steps]}]
            wall_s, compile_s (included in wall_s), cpu_s (process CPU time, all threads),
            program [labels evaluated in the same program], env_steps (episode steps)}}}}

Step ``t`` of every per-step list is decision ``t + 1`` of the episode (after its action);
the start pose is ``start_pose``.

Example::

    results = evaluate_workdirs(["runs/d3qn", "runs/d3qn_aug"], ["env1", "env3"], episodes=50,
                                names={"runs/d3qn_aug": "D3QN‡"})
    write_results(results, "results.json")   # + results.csv and results.md
    print(markdown_tables(results))
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
import os
import time
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.agents.rollout import fold_in_keys, greedy_rollout
from activeslam.runs.checkpoints import Policy, load_policy
from activeslam.runs.config import has_checkpoint
from activeslam.runs.machine import machine_info
from activeslam.slam import SLAMConfig
from activeslam.task.env import ActiveSLAMEnv, TaskConfig
from activeslam.uncertainty import CRITERION_KEYS
from activeslam.world.io import load_map

SCHEMA = "activeslam.evaluation/1"
Z95 = 1.959963984540054  # two-sided 95 % quantile of the standard normal
SEED_FIELDS = ["map", "agent", "workdir", "seed", "episodes", "success_rate", "steps", "return", "collision_rate",
               "resamples", "d_opt_mean", "coverage_final"]
SUMMARY_FIELDS = SEED_FIELDS[5:]


class EvaluationError(ValueError):
    """An invalid workdir, map, episode count or name (its message is one line, for the CLI)."""


# ---------------------------------------------------------------------------- the rollout
def step_record(action, reward, terminated, truncated, info) -> dict:
    """What one decision of one greedy episode records (``info``: the task's StepInfo with the
    filter on): ``action`` i32[], true ``pose`` and the filter's ``slam_pose`` f32[3], its
    ``sigma`` f32[3, 3] (Eq. 13-14), every criterion of it (``d_opt``, ...: Eq. 1-5), ``n_eff``,
    ``resampled``, ground-truth ``coverage``, ``collision`` and ``extrinsic_reward`` (R_F)."""
    return dict(action=action, pose=info.pose, slam_pose=info.slam_pose, sigma=info.sigma, **info.criteria,
                n_eff=info.n_eff, resampled=info.resampled, coverage=info.coverage, collision=info.collision,
                extrinsic_reward=info.extrinsic_reward)


def episode_keys(seed: int, train_seeds: Sequence[int], episodes: Sequence[int] | int) -> jax.Array:
    """Typed keys [R, N]: ``fold_in(fold_in(key(seed), train_seeds[r]), episodes[n])``."""
    idx = jnp.arange(episodes) if isinstance(episodes, int) else jnp.asarray(episodes)
    base = jax.random.key(seed)
    per_run = jax.vmap(lambda s: jax.random.fold_in(base, s))(jnp.asarray(train_seeds))
    return jax.vmap(lambda k: jax.vmap(lambda i: jax.random.fold_in(k, i))(idx))(per_run)


def rollout(env: Any, greedy_action: Callable, agent_states: Any, keys: jax.Array, params: Any, max_steps: int,
            chunk_steps: int = 25) -> dict:
    """Greedy episodes of R agents, N episodes each (keys [R, N]: :func:`episode_keys`), with
    the filter on: ``{"alive", **step_record}`` with leaves [R, N, max_steps, ...] (pure; jit it).
    Step ``t`` of an episode uses the key ``fold_in(episode_key's step key, t)``."""
    alive, rec = greedy_rollout(env, greedy_action, agent_states, keys, params, max_steps, step_record,
                                step_keys=fold_in_keys, chunk_steps=chunk_steps)
    return {"alive": alive, **rec}


# ---------------------------------------------------------------------------- statistics
def episode_metrics(rec: dict[str, np.ndarray], success_coverage: float) -> dict[str, np.ndarray]:
    """Per-episode numbers from host records with leaves [..., T, ...] (``alive`` masks).

    Returns arrays [...]: ``steps``, ``success`` (max coverage over the episode >
    ``success_coverage``), ``return`` (sum of R_F), ``collision``, ``resamples``,
    ``d_opt_mean`` (mean D-opt over the episode's steps) and ``coverage_final``.
    """
    alive = rec["alive"]
    steps = alive.sum(-1)
    safe = np.maximum(steps, 1)
    cov = np.where(alive, rec["coverage"], 0.0)
    last = np.take_along_axis(cov, np.maximum(steps - 1, 0)[..., None], -1)[..., 0]
    return {
        "steps": steps,
        "success": cov.max(-1) > success_coverage,
        "return": np.where(alive, rec["extrinsic_reward"], 0.0).sum(-1),
        "collision": (alive & rec["collision"]).any(-1),
        "resamples": (alive & rec["resampled"]).sum(-1),
        "d_opt_mean": np.where(alive, rec["d_opt"], 0.0).sum(-1) / safe,
        "coverage_final": last,
    }


def per_step_stats(values: np.ndarray, alive: np.ndarray) -> dict[str, np.ndarray]:
    """Mean and 95 % CI half-width at each step over the episodes alive at that step.

    Args:
      values: f[M, T] one row per episode.
      alive: bool[M, T] the mask.

    Returns:
      ``n`` i[T] episodes alive, ``mean`` f[T] (NaN where ``n = 0``), ``ci95`` f[T]
      ``1.96 sd / sqrt(n)`` with the sample sd (``ddof=1``), 0 where ``n <= 1``.
    """
    values = np.asarray(values, np.float64)
    n = alive.sum(0)
    total = np.where(alive, values, 0.0).sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, total / np.maximum(n, 1), np.nan)
        sq = np.where(alive, (values - mean) ** 2, 0.0).sum(0)
        sd = np.sqrt(sq / np.maximum(n - 1, 1))
    ci = np.where(n > 1, Z95 * sd / np.sqrt(np.maximum(n, 1)), 0.0)
    return {"n": n, "mean": mean, "ci95": ci}


def held_coverage(coverage: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """f[M, T] coverage with each episode's last value held after it ended."""
    steps = alive.sum(-1)
    t = np.arange(coverage.shape[-1])
    idx = np.minimum(t[None, :], np.maximum(steps - 1, 0)[:, None])
    held = np.take_along_axis(coverage, idx, -1)
    return np.where(steps[:, None] > 0, held, 0.0)


def _mean_std(x) -> dict[str, float]:
    x = np.asarray(x, np.float64)
    return {"mean": float(x.mean()), "std": float(x.std())}  # population std, as Table 3


# ---------------------------------------------------------------------------- the host side
# Compiled rollouts, reused by later calls with the same policy function, env and shapes.
_COMPILED: dict[Any, Any] = {}

@dataclasses.dataclass
class _Source:
    workdir: str
    policy: Policy
    display: dict[str, str]  # agent name -> display label

    @property
    def labels(self) -> list[tuple[str, int]]:
        return self.policy.labels


def _norm(path: str) -> str:
    return os.path.normpath(os.path.abspath(path))


def check_inputs(workdirs: Sequence[str], maps: Sequence[str], episodes: int,
                 names: dict[str, str] | None = None) -> None:
    """Raise :class:`EvaluationError` (one line) before anything is computed or written."""
    if not workdirs:
        raise EvaluationError("--workdir: give at least one training workdir")
    if not maps:
        raise EvaluationError("--maps: give at least one map")
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise EvaluationError(f"--episodes must be an integer >= 1, got {episodes!r}")
    seen = set()
    for w in workdirs:
        if not os.path.isdir(w):
            raise EvaluationError(f"--workdir {w}: no such directory")
        if not os.path.exists(os.path.join(w, "config.json")):
            raise EvaluationError(f"--workdir {w}: holds no training run (no config.json)")
        if not has_checkpoint(w):
            raise EvaluationError(f"--workdir {w}: holds no checkpoint to evaluate")
        if _norm(w) in seen:
            raise EvaluationError(f"--workdir {w}: given twice")
        seen.add(_norm(w))
    for name in names or {}:
        if _norm(name) not in seen:
            raise EvaluationError(f"--names: {name} is not one of the --workdir directories")
    if len(set(maps)) != len(maps):
        raise EvaluationError(f"--maps: {','.join(maps)} lists a map twice")
    for m in maps:
        try:
            grid = load_map(m)
        except Exception as err:  # noqa: BLE001 - any failure to load is a bad --maps entry
            raise EvaluationError(f"--maps {m!r}: {' '.join(str(err).split())}") from None
        if not math.isclose(grid.resolution, SLAMConfig().resolution, abs_tol=1e-6):
            raise EvaluationError(
                f"--maps {m!r}: the SLAM needs {SLAMConfig().resolution} m cells, the map has {grid.resolution} m"
            )


def _load_sources(workdirs: Sequence[str], names: dict[str, str] | None) -> list[_Source]:
    names = {_norm(k): v for k, v in (names or {}).items()}
    sources = []
    for w in workdirs:
        policy = load_policy(w)
        labels = policy.labels
        agents = list(dict.fromkeys(a for a, _ in labels))
        override = names.get(_norm(w))
        if override is not None and len(agents) > 1:
            display = {a: f"{override} {a}" for a in agents}
        elif override is not None:
            display = {agents[0]: override}
        else:
            display = {a: a for a in agents}
        sources.append(_Source(w, policy, display))
    # Two workdirs of the same agent without names: tell them apart by the workdir's name.
    counts: dict[str, int] = {}
    for s in sources:
        for label in s.display.values():
            counts[label] = counts.get(label, 0) + 1
    for s in sources:
        s.display = {a: (f"{d} ({os.path.basename(_norm(s.workdir))})" if counts[d] > 1 else d)
                     for a, d in s.display.items()}
    final = [d for s in sources for d in s.display.values()]
    if len(set(final)) != len(final):
        raise EvaluationError(f"--names: two agents share the label {sorted(final)}; name them apart")
    return sources


def _group_key(source: _Source):
    """Sources whose greedy policy is the same function of a same-shaped state share a program."""
    agent = source.policy.agent
    config = getattr(agent, "config", None)
    shape = config.shape_key() if hasattr(config, "shape_key") else config
    leaves = tuple((tuple(x.shape[1:]), str(x.dtype)) for x in jax.tree.leaves(source.policy.states))
    # Every run is evaluated on R_F with the filter on, so D3QN and D3QN‡ (R_aug) share a program.
    return (type(agent).__name__, repr(shape), repr(getattr(agent, "network", None)),
            jax.tree.structure(source.policy.states), leaves, repr(_eval_config(source, {})))


def _eval_config(source: _Source, static: dict) -> TaskConfig:
    """The evaluation env's static config: the training world's, with the filter and coverage on."""
    trained = source.policy.config.env_settings()[0]
    return TaskConfig(**{**trained, **static, "slam": True, "coverage": True})


def _groups(sources: list[_Source]) -> list[list[_Source]]:
    groups: dict[Any, list[_Source]] = {}
    for s in sources:
        try:
            key = _group_key(s)
            hash(key)
        except TypeError:
            key = id(s)
        groups.setdefault(key, []).append(s)
    return list(groups.values())


def _compiled_rollout(source: _Source, env: Any, max_steps: int, chunk_steps: int, states: Any, keys: jax.Array,
                      params: Any):
    """The AOT-compiled :func:`rollout` for these argument shapes (cached across calls)."""
    args = (states, keys, params)
    signature = tuple((tuple(np.shape(x)), str(getattr(x, "dtype", type(x)))) for x in jax.tree.leaves(args))
    key = (_group_key(source), repr(env.config), max_steps, chunk_steps, jax.tree.structure(args), signature)
    try:
        hash(key)
    except TypeError:
        key = None
    if key is None or key not in _COMPILED:
        fn = jax.jit(functools.partial(rollout, env, source.policy.agent.greedy_action, max_steps=max_steps,
                                       chunk_steps=chunk_steps))
        compiled = fn.lower(states, keys, params).compile()
        if key is None:
            return compiled
        _COMPILED[key] = compiled
    return _COMPILED[key]


def _rounded(x, digits: int = 6) -> list:
    """A nested JSON list of ``x`` with ``digits`` significant digits (NaN and inf -> None)."""
    x = np.asarray(x, np.float64)
    flat = [float(f"{v:.{digits}g}") if math.isfinite(v) else None for v in x.ravel().tolist()]
    return np.array(flat, dtype=object).reshape(x.shape).tolist()


def evaluate_workdirs(
    workdirs: Sequence[str],
    maps: Sequence[str],
    episodes: int,
    seed: int = 0,
    keep_trajectories: int = 1,
    names: dict[str, str] | None = None,
    *,
    max_envs: int = 256,
    chunk_steps: int = 25,
    overrides: dict | None = None,
    print_fn: Callable[[str], None] | None = print,
) -> dict:
    """Greedy evaluation of every agent of ``workdirs`` on every map, with the SLAM on.

    Args:
      workdirs: training workdirs (``python -m experiments.train --workdir``).
      maps: built-in names (``env1``...) or map files (``activeslam.world.io.load_map``).
      episodes: greedy episodes per trained seed (paper: 50).
      seed: evaluation seed (see the module docstring for how keys derive from it).
      keep_trajectories: episodes of the lowest seed kept in full for Fig. 7.
      names: optional display labels, ``{workdir: label}`` (e.g. ``{"runs/d3qn_aug": "D3QN‡"}``).
      max_envs: environments stepped together at most (memory: about 6.5 MB of particle
        maps per environment in env1); episodes run in batches of ``max_envs // runs``.
      chunk_steps: decisions per scan chunk between early-exit checks.
      overrides: ``{"SCOPE.FIELD": value}`` (``--set``, :func:`activeslam.runs.config.parse_overrides`)
        applied to the evaluation env on top of each training run's own.
      print_fn: where the progress lines go (None: silent).

    Returns:
      the JSON-able results dict (its keys: the module docstring).
    """
    check_inputs(workdirs, maps, episodes, names)
    if keep_trajectories < 0 or max_envs < 1 or chunk_steps < 1:
        raise EvaluationError("keep_trajectories must be >= 0, max_envs and chunk_steps >= 1")
    sources = _load_sources(workdirs, names)
    groups = _groups(sources)
    results: dict[str, Any] = {
        "schema": SCHEMA,
        "config": {"workdirs": list(workdirs), "maps": list(maps), "episodes": int(episodes), "seed": int(seed),
                   "keep_trajectories": int(keep_trajectories), "slam": True, "policy": "greedy",
                   "overrides": dict(overrides or {})},
        "machine": machine_info(),
        "agents": {},
        "maps": {},
    }
    for s in sources:
        for a, label in s.display.items():
            results["agents"][label] = {"workdir": s.workdir, "agent": a,
                                        "seeds": [sd for aa, sd in s.labels if aa == a]}
    for map_name in maps:
        map_entry: dict[str, Any] = {"agents": {}}
        results["maps"][map_name] = map_entry
        for group in groups:
            trained = dataclasses.replace(group[0].policy.config, overrides={**group[0].policy.config.overrides,
                                                                               **(overrides or {})})
            static, values = trained.env_settings()
            env = ActiveSLAMEnv(_eval_config(group[0], static))
            try:
                params = env.make_params(map_name, **values)
            except (TypeError, ValueError) as err:
                raise EvaluationError(f"--set: {err}") from None
            max_steps = int(params.max_steps)
            map_entry.update(max_steps=max_steps, success_coverage=float(params.success_coverage),
                             start_pose=_rounded(np.asarray(params.map.start_pose)))
            labels = [(s, a, sd) for s in group for a, sd in s.labels]
            states = jax.tree.map(lambda *x: jnp.concatenate(x), *[s.policy.states for s in group])
            n_runs = len(labels)
            batch = max(1, min(episodes, max_envs // n_runs))
            t0, cpu0 = time.perf_counter(), time.process_time()
            parts = []
            for start in range(0, episodes, batch):
                keys = episode_keys(seed, [sd for _, _, sd in labels], np.arange(start, start + batch))
                if start == 0:
                    compiled = _compiled_rollout(group[0], env, max_steps, chunk_steps, states, keys, params)
                    compile_s = time.perf_counter() - t0
                parts.append(jax.device_get(compiled(states, keys, params)))
            rec = {k: np.concatenate([p[k] for p in parts], axis=1)[:, :episodes] for k in parts[0]}
            wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
            env_steps = int(rec["alive"].sum())
            group_names = sorted({s.display[a] for s, a, _ in labels})
            for s in group:
                for a, label in s.display.items():
                    rows = [i for i, (ss, aa, _) in enumerate(labels) if ss is s and aa == a]
                    sub = {k: v[rows] for k, v in rec.items()}
                    entry = _agent_entry(sub, [labels[i][2] for i in rows], map_name, label, s.workdir,
                                         float(params.success_coverage), keep_trajectories)
                    entry.update(wall_s=wall, compile_s=compile_s, cpu_s=cpu, program=group_names, env_steps=env_steps)
                    map_entry["agents"][label] = entry
            if print_fn is not None:
                print_fn(f"{map_name}: {', '.join(group_names)}: {n_runs} runs x {episodes} episodes, "
                         f"{env_steps:,} env-steps in {wall:.1f} s (compile {compile_s:.1f} s, CPU {cpu:.0f} s, "
                         f"{env_steps / max(wall - compile_s, 1e-9):,.0f} env-steps/s)")
    return results


def _agent_entry(rec: dict, seeds: list[int], map_name: str, label: str, workdir: str, success_coverage: float,
                 keep_trajectories: int) -> dict:
    """One agent's results on one map from its records [R, N, T, ...]."""
    m = episode_metrics(rec, success_coverage)
    per_seed = []
    for r, sd in enumerate(seeds):
        per_seed.append({
            "map": map_name, "agent": label, "workdir": workdir, "seed": int(sd), "episodes": int(m["steps"].shape[1]),
            "success_rate": float(m["success"][r].mean()), "steps": float(m["steps"][r].mean()),
            "return": float(m["return"][r].mean()), "collision_rate": float(m["collision"][r].mean()),
            "resamples": float(m["resamples"][r].mean()), "d_opt_mean": float(m["d_opt_mean"][r].mean()),
            "coverage_final": float(m["coverage_final"][r].mean()),
        })
    summary = {k: _mean_std([row[k] for row in per_seed]) for k in SUMMARY_FIELDS}
    flat = lambda x: x.reshape((-1,) + x.shape[2:])  # noqa: E731 - [R, N, T] -> [R*N, T]
    alive = flat(rec["alive"])
    t_max = int(alive.sum(-1).max())
    per_step: dict[str, Any] = {}
    for c in CRITERION_KEYS:
        st = per_step_stats(flat(rec[c])[:, :t_max], alive[:, :t_max])
        per_step["n"] = [int(v) for v in st["n"]]
        per_step[c] = {"mean": _rounded(st["mean"]), "ci95": _rounded(st["ci95"])}
    per_step["coverage"] = _rounded(held_coverage(flat(rec["coverage"]), alive)[:, :t_max].mean(0))
    first = int(np.argmin(seeds))
    d_curves = [_rounded(rec["d_opt"][first, i][rec["alive"][first, i]]) for i in range(rec["alive"].shape[1])]
    trajectories = []
    for i in range(min(keep_trajectories, rec["alive"].shape[1])):
        a = rec["alive"][first, i]
        sig = rec["sigma"][first, i][a]
        trajectories.append({
            "map": map_name, "seed": int(seeds[first]), "episode": i, "steps": int(a.sum()),
            "success": bool(m["success"][first, i]), "collision": bool(m["collision"][first, i]),
            "pose": _rounded(rec["pose"][first, i][a]), "slam_pose": _rounded(rec["slam_pose"][first, i][a]),
            "sigma_xy": _rounded(np.stack([sig[:, 0, 0], sig[:, 0, 1], sig[:, 1, 1]], -1), 8),
            "sigma": _rounded(sig.reshape(-1, 9), 8),
            "resampled": [bool(v) for v in rec["resampled"][first, i][a]],
            "coverage": _rounded(rec["coverage"][first, i][a]),
            "action": [int(v) for v in rec["action"][first, i][a]],
        })
    return {"agent": label, "workdir": workdir, "seeds": per_seed, "summary": summary, "per_step": per_step,
            "d_opt_episodes": d_curves, "trajectories": trajectories}


# ---------------------------------------------------------------------------- output
def _clean(x):
    """NaN and infinities -> None, so the JSON is strict."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


def seed_rows(results: dict) -> list[dict]:
    """Every per-seed row of every map and agent (the CSV's rows)."""
    return [row for m in results["maps"].values() for a in m["agents"].values() for row in a["seeds"]]


def markdown_tables(results: dict) -> str:
    """Table 3 style: one row per map and agent, mean (std over seeds)."""
    cfg = results["config"]
    lines = [f"Greedy evaluation with the SLAM on: {cfg['episodes']} episodes per seed, evaluation seed {cfg['seed']}",
             "", "| map | agent | seeds | SR % | steps | R (extrinsic) | collisions % | resamples / ep. | mean D-opt |",
             "|---|---|---|---|---|---|---|---|---|"]
    for map_name, m in results["maps"].items():
        for label, a in m["agents"].items():
            s = a["summary"]
            f = lambda k, fmt, scale=1.0: (f"{scale * s[k]['mean']:{fmt}} ({scale * s[k]['std']:{fmt}})")  # noqa: E731
            lines.append(f"| {map_name} | {label} | {len(a['seeds'])} | {f('success_rate', '.1f', 100)} | "
                         f"{f('steps', '.0f')} | {f('return', '.1f')} | {f('collision_rate', '.0f', 100)} | "
                         f"{f('resamples', '.1f')} | {s['d_opt_mean']['mean']:.3g} ({s['d_opt_mean']['std']:.2g}) |")
    return "\n".join(lines)


def write_results(results: dict, out_path: str) -> dict[str, str]:
    """Write ``out_path`` (JSON), its ``.csv`` (per-seed rows) and ``.md`` (tables) siblings.

    Returns the three paths, under keys ``json``, ``csv`` and ``markdown``.
    """
    stem = out_path[:-5] if out_path.endswith(".json") else out_path
    paths = {"json": out_path if out_path.endswith(".json") else out_path + ".json", "csv": stem + ".csv",
             "markdown": stem + ".md"}
    parent = os.path.dirname(os.path.abspath(paths["json"]))
    os.makedirs(parent, exist_ok=True)

    def atomic(path, write):
        tmp = f"{path}.tmp.{os.getpid()}"
        with open(tmp, "w", newline="") as f:
            write(f)
        os.replace(tmp, path)

    atomic(paths["json"], lambda f: f.write(json.dumps(_clean(results), separators=(",", ":"), allow_nan=False) + "\n"))

    def write_csv(f):
        w = csv.DictWriter(f, SEED_FIELDS)
        w.writeheader()
        w.writerows(seed_rows(results))

    atomic(paths["csv"], write_csv)
    atomic(paths["markdown"], lambda f: f.write(markdown_tables(results) + "\n"))
    return paths


def load_results(path: str) -> dict:
    with open(path) as f:
        return json.load(f)
