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

    schema: "activeslam.evaluation/2"
    config: {workdirs, policies, policy_seeds, maps, episodes, seed, keep_trajectories, slam: true,
             policy: "greedy", overrides}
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
            per_episode: {seed [R], success | collision | steps | return | d_opt_mean [R][N],
                          d_opt [R][N][steps]}   # episode by episode: the claims' bootstrap, Fig. 6
            trajectories: [{map, seed, episode, steps, success, collision, pose [steps, 3],
                            slam_pose [steps, 3], sigma_xy [steps, 3] (sxx, sxy, syy),
                            sigma [steps, 9], resampled [steps], coverage [steps], action [steps]}]
            wall_s, compile_s (included in wall_s), cpu_s (process CPU time, all threads),
            program [labels evaluated in the same program], env_steps (episode steps)}}}}

Step ``t`` of every per-step list is decision ``t + 1`` of the episode (after its action);
the start pose is ``start_pose``.

A map is a built-in name or a map file, optionally with its resolution and a start pose:
``MAP[@RES][@X:Y:THETA]`` (:func:`parse_map_spec`; ``room.png@0.05@1:1:0``), the item as
given being its key in the results. :func:`record_episode` records one of these episodes
decision by decision, with the particles and the best particle's map, for
:mod:`activeslam.viz.episode` to animate (``python -m experiments.render``, ``--video``).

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
from typing import Any, Callable, Iterator, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.agents.rollout import fold_in_keys, greedy_rollout, policy_rollout
from activeslam.policies.base import make_policy, parse_policy_name
from activeslam.runs.checkpoints import Policy, load_policy
from activeslam.runs.config import has_checkpoint
from activeslam.runs.machine import machine_info
from activeslam.slam import SLAMConfig
from activeslam.slam.filter import pose_mean_and_covariance
from activeslam.slam.grid import occupied_cells
from activeslam.task.env import ActiveSLAMEnv, TaskConfig
from activeslam.uncertainty import CRITERION_KEYS
from activeslam.world.coverage import unpack_cells
from activeslam.world.io import load_map
from activeslam.world.maps import GridMap

SCHEMA = "activeslam.evaluation/2"  # 2: per-episode values of every seed (per_episode), policy_seeds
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
    ``updated`` (the filter's update schedule), ``resampled``, ground-truth ``coverage``,
    ``collision`` and ``extrinsic_reward`` (R_F)."""
    return dict(action=action, pose=info.pose, slam_pose=info.slam_pose, sigma=info.sigma, **info.criteria,
                n_eff=info.n_eff, updated=info.updated, resampled=info.resampled, coverage=info.coverage, collision=info.collision,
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


# ---------------------------------------------------------------------------- maps
@dataclasses.dataclass(frozen=True)
class MapSpec:
    """One map of ``--maps``, written ``MAP[@RES][@X:Y:THETA]`` (:func:`parse_map_spec`).

    Attributes:
      text: the item as given (the key of the results' ``maps``).
      map: a built-in name or a map file (:func:`activeslam.world.io.load_map`).
      resolution: metres per pixel, or None: a PNG/PGM map needs one, a built-in or JSON map
        may take one, a ROS YAML sets its own.
      start_pose: (x m, y m, theta rad) replacing the map's own start, or None: the map's
        (a ROS YAML's or a JSON map's ``start_pose`` key, else (0, 0, 0)).
    """

    text: str
    map: str
    resolution: float | None = None
    start_pose: tuple[float, float, float] | None = None

    def grid(self) -> GridMap:
        return load_map(self.map, start_pose=self.start_pose, resolution=self.resolution)


MAP_SPEC_HELP = ("MAP[@RES][@X:Y:THETA]: a built-in name (env1, env2, env3, round) or a map file (ROS YAML, "
                 "PNG/PGM, JSON walls), then optionally @ the resolution in "
                 "metres per pixel (needed by a PNG/PGM map: room.png@0.05) and @ a start pose X:Y:THETA in "
                 "metres and radians replacing the map's own (env1@-2:0:1.57, room.png@0.05@1:1:0); without one, "
                 "a ROS YAML's start_pose key or the map's own start is used")


def parse_map_spec(text: str, flag: str = "--maps") -> MapSpec:
    """The :class:`MapSpec` of ``MAP[@RES][@X:Y:THETA]`` (raises :class:`EvaluationError`, one line).

    A part after an ``@`` holding ``:`` is the start pose (three numbers), any other the
    resolution (one number > 0); each at most once, in either order. A file whose name itself
    holds an ``@`` is taken whole when it exists.
    """
    text = text.strip()
    if not text:
        raise EvaluationError(f"{flag}: an empty map")
    if "@" not in text or os.path.exists(text):
        return MapSpec(text, text)
    name, *parts = text.split("@")
    if not name:
        raise EvaluationError(f"{flag} {text!r}: no map before '@' (write MAP[@RES][@X:Y:THETA])")
    resolution, pose = None, None
    for part in parts:
        if ":" in part:
            values = _finite_numbers(part.split(":"))
            if pose is not None or values is None or len(values) != 3:
                raise EvaluationError(f"{flag} {text!r}: a start pose is one @X:Y:THETA (three numbers, metres and "
                                      f"radians), got @{part}")
            pose = tuple(values)
        else:
            values = _finite_numbers([part])
            if resolution is not None or values is None or values[0] <= 0:
                raise EvaluationError(f"{flag} {text!r}: a resolution is one @RES (metres per pixel, a number > 0), "
                                      f"got @{part}")
            resolution = values[0]
    return MapSpec(text, name, resolution, pose)


def _finite_numbers(texts: list[str]) -> list[float] | None:
    try:
        values = [float(t) for t in texts]
    except ValueError:
        return None
    return values if all(math.isfinite(v) for v in values) else None


def load_grid(map: str | MapSpec | GridMap, flag: str = "--maps") -> GridMap:
    """The :class:`~activeslam.world.maps.GridMap` of a map item (:func:`parse_map_spec`),
    checked for the filter's resolution; raises :class:`EvaluationError` (one line)."""
    if isinstance(map, GridMap):
        grid, text = map, map.source
    else:
        spec = map if isinstance(map, MapSpec) else parse_map_spec(map, flag)
        text = spec.text
        try:
            grid = spec.grid()
        except Exception as err:  # noqa: BLE001 - any failure to load is a bad map item
            raise EvaluationError(f"{flag} {text!r}: {' '.join(str(err).split())}") from None
    if not math.isclose(grid.resolution, SLAMConfig().resolution, abs_tol=1e-6):
        raise EvaluationError(
            f"{flag} {text!r}: the SLAM needs {SLAMConfig().resolution} m cells, the map has {grid.resolution} m"
        )
    return grid


# ---------------------------------------------------------------------------- the host side
# Compiled rollouts, reused by later calls with the same policy function, env and shapes.
_COMPILED: dict[Any, Any] = {}


def release_compiled() -> None:
    """Drop the compiled rollouts kept for later calls (their code holds memory maps: see
    :func:`activeslam.exploration.bench.release_programs`); later calls compile again."""
    _COMPILED.clear()


@dataclasses.dataclass
class _Source:
    workdir: str
    policy: Policy
    display: dict[str, str]  # agent name -> display label

    @property
    def labels(self) -> list[tuple[str, int]]:
        return self.policy.labels

    @property
    def greedy_states(self) -> Any:
        """The learners' states as the greedy rollout reads them (the agent's ``greedy_view``)."""
        view = getattr(self.policy.agent, "greedy_view", None)
        return self.policy.states if view is None else view(self.policy.states)


def _norm(path: str) -> str:
    return os.path.normpath(os.path.abspath(path))


def check_inputs(workdirs: Sequence[str], maps: Sequence[str], episodes: int,
                 names: dict[str, str] | None = None, policies: Sequence[str] = ()) -> None:
    """Raise :class:`EvaluationError` (one line) before anything is computed or written."""
    if not workdirs and not policies:
        raise EvaluationError("--workdir: give at least one training workdir (or --policies)")
    for p in policies:
        try:
            parse_policy_name(p)
        except ValueError as err:
            raise EvaluationError(f"--policies: {err}") from None
    if len(set(policies)) != len(policies):
        raise EvaluationError(f"--policies: {','.join(policies)} lists a policy twice")
    if not maps:
        raise EvaluationError("--maps: give at least one map")
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise EvaluationError(f"--episodes must be an integer >= 1, got {episodes!r}")
    if len(set(maps)) != len(maps):
        raise EvaluationError(f"--maps: {','.join(maps)} lists a map twice")
    for m in maps:  # before the workdirs: a typo in a map item needs no training run to be found
        load_grid(m)
    seen = set()
    for w in workdirs:
        check_workdir(w)
        if _norm(w) in seen:
            raise EvaluationError(f"--workdir {w}: given twice")
        seen.add(_norm(w))
    for name in names or {}:
        if _norm(name) not in seen:
            raise EvaluationError(f"--names: {name} is not one of the --workdir directories")


def check_workdir(workdir: str, flag: str = "--workdir") -> None:
    """Raise :class:`EvaluationError` unless ``workdir`` holds a checkpointed training run."""
    if not os.path.isdir(workdir):
        raise EvaluationError(f"{flag} {workdir}: no such directory")
    if not os.path.exists(os.path.join(workdir, "config.json")):
        raise EvaluationError(f"{flag} {workdir}: holds no training run (no config.json)")
    if not has_checkpoint(workdir):
        raise EvaluationError(f"{flag} {workdir}: holds no checkpoint to evaluate")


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
    view = source.greedy_states
    leaves = tuple((tuple(x.shape[1:]), str(x.dtype)) for x in jax.tree.leaves(view))
    # Every run is evaluated on R_F with the filter on, so D3QN and D3QN‡ (R_aug) share a program; a
    # learner with a greedy view (the network's parameters alone) shares it whatever its training
    # settings (initialisation, margin term, replay).
    config = getattr(agent, "config", None)
    shape = None if hasattr(agent, "greedy_view") else config.shape_key() if hasattr(config, "shape_key") else config
    return (type(agent).__name__, repr(shape), repr(getattr(agent, "network", None)),
            jax.tree.structure(view), leaves, repr(_eval_config(source, {})))


def _eval_config(source: _Source, static: dict) -> TaskConfig:
    """The evaluation env's static config: the training world's, with the filter and coverage on."""
    trained = source.policy.config.env_settings()[0]
    return TaskConfig(**{**trained, **static, "slam": True, "coverage": True})


def _eval_env(source: _Source, grid: GridMap, overrides: dict | None) -> tuple[ActiveSLAMEnv, Any]:
    """(env, params) of the evaluation in ``grid``: the training run's world and ``--set``
    values with ``overrides`` on top, the filter and coverage on."""
    trained = dataclasses.replace(source.policy.config, overrides={**source.policy.config.overrides,
                                                                   **(overrides or {})})
    static, values = trained.env_settings()
    env = ActiveSLAMEnv(_eval_config(source, static))
    try:
        params = env.make_params(grid, **values)
    except (TypeError, ValueError) as err:
        raise EvaluationError(f"--set: {err}") from None
    return env, params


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
    fn = functools.partial(rollout, env, source.policy.agent.greedy_action, max_steps=max_steps,
                           chunk_steps=chunk_steps)
    return _compiled(("rollout", _group_key(source), repr(env.config), max_steps, chunk_steps), fn,
                     (states, keys, params))


def _compiled(key: tuple, fn: Callable, args: tuple):
    """``jit(fn)`` compiled ahead of time for ``args``' shapes, cached under ``key`` and them."""
    signature = tuple((tuple(np.shape(x)), str(getattr(x, "dtype", type(x)))) for x in jax.tree.leaves(args))
    key = key + (jax.tree.structure(args), signature)
    try:
        hash(key)
    except TypeError:
        key = None
    if key is None or key not in _COMPILED:
        compiled = jax.jit(fn).lower(*args).compile()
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
    policies: Sequence[str] = (),
    policy_seeds: Sequence[int] = (0,),
) -> dict:
    """Greedy evaluation of every agent of ``workdirs`` on every map, with the SLAM on, and of
    every policy that does not learn named in ``policies`` (:data:`~activeslam.policies.base.POLICY_NAMES`).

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
      policies: policies that do not learn (``random``, ``heuristic``, ``frontier``, ``toed``),
        evaluated in the default task (with ``overrides``): their rows sit beside the agents' in
        every table.
      policy_seeds: the policies' run seeds: ``episodes`` episodes under the keys of each, the
        keys of the agents trained with that seed (common random numbers: a policy's episode
        and an agent's with the same seed and index start alike). Default one, seed 0.

    Returns:
      the JSON-able results dict (its keys: the module docstring).
    """
    policies = list(policies)
    check_inputs(workdirs, maps, episodes, names, policies)
    policy_seeds = list(policy_seeds)
    if (not policy_seeds or len(set(policy_seeds)) != len(policy_seeds)
            or not all(isinstance(sd, (int, np.integer)) and not isinstance(sd, bool) and sd >= 0 for sd in policy_seeds)):
        raise EvaluationError(f"policy_seeds must be distinct integers >= 0, got {policy_seeds!r}")
    if keep_trajectories < 0 or max_envs < 1 or chunk_steps < 1:
        raise EvaluationError("keep_trajectories must be >= 0, max_envs and chunk_steps >= 1")
    sources = _load_sources(workdirs, names)
    groups = _groups(sources)
    results: dict[str, Any] = {
        "schema": SCHEMA,
        "config": {"workdirs": list(workdirs), "policies": policies, "policy_seeds": [int(sd) for sd in policy_seeds],
                   "maps": list(maps), "episodes": int(episodes),
                   "seed": int(seed),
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
    for name in policies:
        if name in results["agents"]:
            raise EvaluationError(f"--policies: {name} is also the label of a trained agent; name it apart (--names)")
        results["agents"][name] = {"workdir": None, "agent": name, "seeds": [int(sd) for sd in policy_seeds]}
    for map_name in maps:
        grid = load_grid(map_name)
        map_entry: dict[str, Any] = {"agents": {}}
        results["maps"][map_name] = map_entry
        for group in groups:
            env, params = _eval_env(group[0], grid, overrides)
            max_steps = int(params.max_steps)
            map_entry.update(max_steps=max_steps, success_coverage=float(params.success_coverage),
                             start_pose=_rounded(np.asarray(params.map.start_pose)))
            labels = [(s, a, sd) for s in group for a, sd in s.labels]
            states = jax.tree.map(lambda *x: jnp.concatenate(x), *[s.greedy_states for s in group])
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
        for name in policies:
            entry = _policy_entry(name, grid, map_name, episodes, seed, keep_trajectories, max_envs, chunk_steps,
                                  overrides, policy_seeds)
            map_entry.setdefault("max_steps", entry.pop("max_steps"))
            map_entry.setdefault("success_coverage", entry.pop("success_coverage"))
            map_entry.setdefault("start_pose", entry.pop("start_pose"))
            map_entry["agents"][name] = entry
            if print_fn is not None:
                print_fn(f"{map_name}: {name}: {len(policy_seeds)} x {episodes} episodes, {entry['env_steps']:,} env-steps in "
                         f"{entry['wall_s']:.1f} s (compile {entry['compile_s']:.1f} s)")
    return results


def _policy_record(action, reward, terminated, truncated, info, state, params):
    return step_record(action, reward, terminated, truncated, info)


def _policy_entry(name: str, grid: GridMap, map_name: str, episodes: int, seed: int, keep_trajectories: int,
                  max_envs: int, chunk_steps: int, overrides: dict | None, seeds: Sequence[int] = (0,)) -> dict:
    """One policy's results on one map (as :func:`_agent_entry`), ``episodes`` under the keys of
    each run seed in ``seeds`` (those of the agents trained with that seed)."""
    from activeslam.runs.config import ExperimentConfig

    static, values = ExperimentConfig(overrides=dict(overrides or {})).env_settings()
    env = ActiveSLAMEnv(TaskConfig(**{**static, "slam": True, "coverage": True}))
    try:
        params = env.make_params(grid, **values)
    except (TypeError, ValueError) as err:
        raise EvaluationError(f"--set: {err}") from None
    policy = make_policy(name, occ_threshold=float(params.filter.occ_threshold))
    max_steps = int(params.max_steps)

    def act(memory, obs, state, key):
        return policy.act(memory, obs, state.slam, key)

    fn = functools.partial(policy_rollout, env, act, policy.init, max_steps=max_steps, record=_policy_record,
                           chunk_steps=chunk_steps)
    t0, cpu0 = time.perf_counter(), time.process_time()
    # Every seed's episodes in one batch of R * N (in chunks of max_envs, the last padded to it).
    all_keys = episode_keys(seed, list(seeds), episodes).reshape(-1)
    total = all_keys.shape[0]
    batch = max(1, min(total, max_envs))
    parts, compile_s = [], 0.0
    for start in range(0, total, batch):
        keys = all_keys[np.minimum(np.arange(start, start + batch), total - 1)]
        if start == 0:
            compiled = _compiled(("policy", name, repr(env.config), max_steps, chunk_steps), fn, (keys, params))
            compile_s = time.perf_counter() - t0
        alive, rec = jax.device_get(compiled(keys, params))
        parts.append({"alive": alive, **rec})
    rec = {k: np.concatenate([p[k] for p in parts], axis=0)[:total] for k in parts[0]}
    rec = {k: v.reshape((len(seeds), episodes) + v.shape[1:]) for k, v in rec.items()}
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    entry = _agent_entry(rec, list(seeds), map_name, name, None, float(params.success_coverage), keep_trajectories)
    entry.update(wall_s=wall, compile_s=compile_s, cpu_s=cpu, program=[name], env_steps=int(rec["alive"].sum()),
                 max_steps=max_steps, success_coverage=float(params.success_coverage),
                 start_pose=_rounded(np.asarray(params.map.start_pose)))
    return entry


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
    per_episode = {
        "seed": [int(sd) for sd in seeds],
        **{k: m[k].astype(bool if m[k].dtype == bool else np.float64).tolist()
           for k in ("success", "collision", "steps", "return", "d_opt_mean")},
        "d_opt": [[_rounded(rec["d_opt"][r, i][rec["alive"][r, i]]) for i in range(rec["alive"].shape[1])]
                  for r in range(len(seeds))],
    }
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
            "per_episode": per_episode, "trajectories": trajectories}


# ---------------------------------------------------------------------------- one episode, frame by frame
@dataclasses.dataclass(frozen=True)
class EpisodeRecord:
    """One greedy episode with the filter on, decision by decision (host NumPy arrays): what
    :mod:`activeslam.viz.episode` animates.

    Row ``t`` of the per-decision arrays is the state after decision ``t``; row 0 is the
    reset (the start pose, the first scan registered by every particle), so they hold
    ``steps + 1`` rows. The maps are kept at the frames only, decisions ``frame_steps``.

    Attributes:
      map_name, agent: the map item (or the grid's source) and the agent's name.
      train_seed, seed, episode: the trained run's seed, the evaluation seed and the episode
        index: the episode is :func:`evaluate_workdirs`' episode ``episode`` of that run.
      grid: the true map.
      steps: decisions taken; extrinsic_return: sum of R_F (Eq. 11); collision, success:
        as :func:`episode_metrics` defines them; max_steps: the decision limit it ran under.
      action: i32[steps]; extrinsic_reward: f32[steps]; resampled: bool[steps] (decision t+1).
      pose: f32[steps+1, 3] true poses (x m, y m, theta rad); slam_pose: f32[steps+1, 3] the
        filter's mean (Eq. 13); sigma: f32[steps+1, 3, 3] its covariance (Eq. 14);
        d_opt: f32[steps+1] D-opt of sigma (Eq. 3); particles: f32[steps+1, P, 3];
        best: i32[steps+1] the particle of highest accumulated weight (the first after a
        resampling, when all weigh the same); ranges: f32[steps+1, n_beams] the scan;
        coverage: f32[steps+1] ground-truth coverage.
      frame_steps: i32[F] the decision of each frame: 0, every, 2 every, ..., steps.
      occupied, known: bool[F, H', W'] the best particle's grid at each frame: occupied as the
        scan matcher sees it (``hits > occ_threshold * visits``) and ever visited.
      swept: bool[F, H, W] the cells of the true map covered by then.
      slam_origin: f32[2] the lower-left corner of the filter's grid (m); slam_resolution (m).
      beam_angles: f32[n_beams] (rad, relative to the heading); max_range: no-return range (m).
    """

    map_name: str
    agent: str
    train_seed: int
    seed: int
    episode: int
    grid: GridMap
    steps: int
    extrinsic_return: float
    collision: bool
    success: bool
    max_steps: int
    action: np.ndarray
    extrinsic_reward: np.ndarray
    resampled: np.ndarray
    pose: np.ndarray
    slam_pose: np.ndarray
    sigma: np.ndarray
    d_opt: np.ndarray
    particles: np.ndarray
    best: np.ndarray
    ranges: np.ndarray
    coverage: np.ndarray
    frame_steps: np.ndarray
    occupied: np.ndarray
    known: np.ndarray
    swept: np.ndarray
    slam_origin: np.ndarray
    slam_resolution: float
    beam_angles: np.ndarray
    max_range: float


def record_rollout(env: Any, greedy_action: Callable, agent_state: Any, key: jax.Array, params: Any, max_steps: int,
                   every: int = 1) -> tuple[dict, dict, dict]:
    """One greedy episode of one learner with the filter on, its maps every ``every`` decisions
    (pure; jit it with ``env``, ``greedy_action``, ``max_steps``, ``every`` static).

    The same episode as :func:`rollout`'s for the same episode key (reset, step keys
    ``fold_in(step key, t)``, the greedy action on the observation), one decision per step of
    a ``lax.scan`` nested in chunks of ``every``, whose ends keep the best particle's grid. A
    ``lax.cond`` skips the steps after the episode's end, which freezes the state there: the
    chunk in which the episode ends keeps its last decision's map.

    Args:
      agent_state: one learner's state (no run axis).
      key: the episode's typed key (:func:`episode_keys`).

    Returns:
      ``(start, steps, frames)``: ``start`` the reset's fields (those of both others, no
      ``alive``, ``action`` nor rewards, and ``slam_origin``); ``steps`` with
      leaves [C * every, ...] (C = ceil(max_steps / every)): ``alive`` (before the step),
      :func:`step_record`'s fields, ``particles``, ``best``, ``ranges``; ``frames`` with leaves
      [C, ...]: ``occupied``, ``known``, ``swept`` at each chunk's end.
    """
    n_chunks = -(-max_steps // every)
    k_reset, k_steps = jax.random.split(key)
    obs, state = env.reset(k_reset, params)
    keys = fold_in_keys(k_steps, max_steps)

    def particles_of(state, obs):
        return dict(particles=state.slam.particles, best=jnp.argmax(state.slam.log_weights).astype(jnp.int32),
                    ranges=obs)

    def frame_of(state):
        best = jnp.argmax(state.slam.log_weights)
        counts = state.slam.counts[best]
        return dict(occupied=occupied_cells(counts, params.filter.occ_threshold), known=counts[..., 1] > 0,
                    swept=unpack_cells(state.swept, params.map.reachable.shape[-1]))

    n = state.slam.particles.shape[0]
    mu, sigma = pose_mean_and_covariance(state.slam.particles, jnp.full((n,), 1.0 / n))
    # Every particle starts at the start pose: Σ = 0, and so is its D-opt.
    start = dict(pose=state.pose, slam_pose=mu, sigma=sigma, d_opt=jnp.zeros(()), coverage=state.coverage,
                 slam_origin=state.slam.origin, **particles_of(state, obs), **frame_of(state))

    def live(carry, t):
        obs, state, alive = carry
        action = greedy_action(agent_state, obs[None].astype(jnp.float32))[0]
        obs, state, reward, terminated, truncated, info = env.step(keys[jnp.minimum(t, max_steps - 1)], state,
                                                                   action, params)
        rec = {**step_record(action, reward, terminated, truncated, info), **particles_of(state, obs)}
        return (obs, state, ~(terminated | truncated) & (t + 1 < max_steps)), rec

    live = jax.jit(live)  # traced once, for eval_shape and the cond (JAX's trace cache)

    def one_step(carry, t):
        example = jax.eval_shape(live, carry, t)[1]
        frozen = lambda c, t: (c[:2] + (jnp.zeros((), bool),), jax.tree.map(jnp.zeros_like, example))  # noqa: E731
        new, rec = jax.lax.cond(carry[2], live, frozen, carry, t)
        return new, {"alive": carry[2], **rec}

    def one_chunk(carry, c):
        carry, recs = jax.lax.scan(one_step, carry, c * every + jnp.arange(every))
        return carry, (recs, frame_of(carry[1]))

    _, (steps, frames) = jax.lax.scan(one_chunk, (obs, state, jnp.ones((), bool)), jnp.arange(n_chunks))
    steps = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), steps)  # [C, every, ...] -> [C * every, ...]
    return start, steps, frames


def _run_index(policy: Policy, run: int) -> int:
    labels = policy.labels
    if isinstance(run, bool) or not isinstance(run, (int, np.integer)) or not 0 <= run < len(labels):
        runs = ", ".join(f"{i}: {a} seed {s}" for i, (a, s) in enumerate(labels))
        raise EvaluationError(f"--run {run!r}: the workdir holds {len(labels)} run(s) ({runs})")
    return int(run)


def record_episode(policy: Policy, map: str | MapSpec | GridMap | None = None, *, run: int = 0, seed: int = 0,
                   episode: int = 0, every: int = 1, max_steps: int | None = None,
                   overrides: dict | None = None) -> EpisodeRecord:
    """One greedy episode of run ``run`` of ``policy`` (:func:`activeslam.runs.checkpoints.load_policy`)
    with the filter on, recorded decision by decision (:func:`record_rollout`).

    It is :func:`evaluate_workdirs`' episode ``episode`` of that run with the same ``seed``
    and ``overrides``: the same keys, hence the same actions, true trajectory, steps and
    return. The filter's numbers (Σ, resamplings) agree to float precision only: XLA compiles
    a batch of one episode differently from a larger one, and over hundreds of decisions the
    scan matcher can amplify last-bit differences into another resampling history.

    Args:
      map: a map item (``MAP[@RES][@X:Y:THETA]``: :func:`parse_map_spec`), a GridMap, or None
        for the run's training map (its resolution, threshold and start pose).
      run: index into ``policy.labels``.
      every: decisions between two frames' maps (the poses are kept at every decision).
      max_steps: stop after this many decisions (default: the env's limit, 500).
      overrides: ``{"SCOPE.FIELD": value}`` on top of the training run's own (``--set``).
    """
    run = _run_index(policy, run)
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise EvaluationError(f"--every must be an integer >= 1, got {every!r}")
    if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer))
                                  or max_steps < 1):
        raise EvaluationError(f"--steps must be an integer >= 1, got {max_steps!r}")
    if isinstance(episode, bool) or not isinstance(episode, (int, np.integer)) or episode < 0:
        raise EvaluationError(f"--episode must be an integer >= 0, got {episode!r}")
    if map is None:
        grid, map_name = load_grid(policy.config.grid(), "--map"), policy.config.map
    else:
        grid = load_grid(map, "--map")
        map_name = map.text if isinstance(map, MapSpec) else map if isinstance(map, str) else grid.source
    source = _Source("", policy, {})
    env, params = _eval_env(source, grid, overrides)
    limit = int(params.max_steps) if max_steps is None else min(int(max_steps), int(params.max_steps))
    agent, train_seed = policy.labels[run]
    state = jax.tree.map(lambda x: x[run], policy.states)
    key = episode_keys(seed, [train_seed], [episode])[0, 0]
    fn = functools.partial(record_rollout, env, policy.agent.greedy_action, max_steps=limit, every=int(every))
    compiled = _compiled(("record", _group_key(source), repr(env.config), limit, int(every)), fn, (state, key, params))
    start, steps, frames = jax.device_get(compiled(state, key, params))
    m = episode_metrics({k: v[:limit] for k, v in steps.items()}, float(params.success_coverage))
    n = int(m["steps"])
    per = lambda k: np.concatenate([np.asarray(start[k])[None], steps[k][:n]])  # noqa: E731 - rows 0..n
    n_frames = -(-n // every)
    frame = lambda k: np.concatenate([np.asarray(start[k])[None], frames[k][:n_frames]])  # noqa: E731
    return EpisodeRecord(
        map_name=str(map_name), agent=agent, train_seed=int(train_seed), seed=int(seed), episode=int(episode),
        grid=grid, steps=n, extrinsic_return=float(m["return"]), collision=bool(m["collision"]),
        success=bool(m["success"]), max_steps=limit, action=steps["action"][:n],
        extrinsic_reward=steps["extrinsic_reward"][:n], resampled=steps["resampled"][:n], pose=per("pose"),
        slam_pose=per("slam_pose"), sigma=per("sigma"), d_opt=per("d_opt"), particles=per("particles"),
        best=per("best"), ranges=per("ranges"), coverage=per("coverage"),
        frame_steps=np.minimum(np.arange(n_frames + 1) * every, n).astype(np.int32), occupied=frame("occupied"),
        known=frame("known"), swept=frame("swept"),
        slam_origin=np.asarray(start["slam_origin"]), slam_resolution=float(grid.resolution),
        beam_angles=np.asarray(env.beam_angles), max_range=float(params.lidar_max_range),
    )


def first_episodes(workdirs: Sequence[str], maps: Sequence[str], seed: int = 0, names: dict[str, str] | None = None,
                   *, every: int = 1, overrides: dict | None = None) -> Iterator[tuple[str, str, EpisodeRecord]]:
    """``(map, agent label, record)`` for every map and agent of ``workdirs``: episode 0 of the
    agent's lowest trained seed (the first trajectory :func:`evaluate_workdirs` keeps, Fig. 7),
    recorded by :func:`record_episode` with the labels of :func:`evaluate_workdirs`."""
    check_inputs(workdirs, maps, 1, names)
    sources = _load_sources(workdirs, names)
    for map_name in maps:
        for s in sources:
            for a, label in s.display.items():
                run = min((i for i, (aa, _) in enumerate(s.labels) if aa == a), key=lambda i: s.labels[i][1])
                yield map_name, label, record_episode(s.policy, map_name, run=run, seed=seed, every=every,
                                                      overrides=overrides)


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
