"""η of R_aug calibrated to the filter's Σ: ``tanh(η / f)`` is 0.5 at the median heuristic step.

R_aug (Eq. 12) adds ``tanh(η / f(Σ))`` to R_F. The paper's η = 0.01 suits gmapping's Σ in ROS;
with this project's filter, D-opt sits around 1e-5 along an episode and the term is above 0.99
on nearly every step: a constant survival bonus. The rule here puts the term in tanh's
sensitive range for *this* filter, from a distribution measured by a command, not tuned:

    η = atanh(0.5) · median of f over the decisions of heuristic episodes in the training map

(:data:`RULE`). The reactive heuristic (:func:`~activeslam.policies.heuristic.reactive_action`)
drives ``episodes`` episodes of ``steps`` decisions with the filter on (its update schedule
as configured), from the training map's start, under ``seed``; ``f`` is the criterion's reward
form (:func:`activeslam.uncertainty.reward_form`: the entropy enters as ``exp(H)``). Half the
heuristic's decisions then earn more than 0.5, half less; :func:`calibrate` also reports how
often the term is above 0.99 and below 0.01 at that η.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from activeslam import uncertainty
from activeslam.policies.heuristic import reactive_action
from activeslam.runs.config import ConfigError, ExperimentConfig
from activeslam.task.env import ActiveSLAMEnv, TaskConfig

TERM_AT_MEDIAN = 0.5
"""The value of ``tanh(η / f)`` at the median heuristic decision under :data:`RULE`."""
RULE = "eta = atanh(0.5) x the median of f over the decisions of heuristic episodes in the training map"
"""The calibration rule, as ``config.json`` and the docs state it."""
SWEEP_PERCENTILES = (5, 25, 50, 75, 95)
"""An η sweep spanning f's distribution: at the ``q``-th value, ``tanh(η / f)`` is 0.5 at the
``q``-th percentile of f (the 50th is the calibrated η)."""


def heuristic_runs(map_name, episodes: int, steps: int | None = 500, seed: int = 0, static: dict | None = None,
                   **filter_overrides) -> dict:
    """``episodes`` heuristic episodes of ``steps`` decisions in ``map_name``, in one jitted scan.

    Args:
      map_name: a built-in map name or a :class:`~activeslam.world.maps.GridMap`.
      steps: decisions recorded (None: the task's ``max_steps``).
      static: TaskConfig fields (``--set config.FIELD=V``), the filter always on.
      filter_overrides: TaskParams fields by name, the filter's included (e.g.
        ``linear_update=0.0`` for an update at every decision).
    Returns:
      host arrays [episodes, steps, ...]: ``mu``, ``sigma``, every criterion by its record key
      (``d_opt``, ..., ``entropy``), ``pose`` (the truth), ``updated``, ``resampled``, ``alive``
      (before the episode's end).
    """
    config = TaskConfig(**{**(static or {}), "slam": True, "coverage": False})
    params = ActiveSLAMEnv(config).make_params(map_name, **filter_overrides)
    _, run = _program(config, episodes, int(params.max_steps) if steps is None else steps)
    return {k: np.asarray(v) for k, v in run(jax.random.key(seed), params).items()}


@functools.lru_cache(maxsize=8)
def _program(config: TaskConfig, episodes: int, steps: int):
    """The env and the jitted scan of :func:`heuristic_runs` (one compilation per shape)."""
    env = ActiveSLAMEnv(config)

    @jax.jit
    def run(key, params):
        k_reset, k_steps = jax.random.split(key)
        obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, episodes), params)

        def body(carry, k):
            obs, state, alive = carry
            action = jax.vmap(reactive_action)(obs)
            obs, state, _, term, trunc, info = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(k, episodes), state, action, params)
            out = dict(mu=info.slam_pose, sigma=info.sigma, **info.criteria, pose=state.pose,
                       updated=info.updated, resampled=info.resampled, alive=alive)
            return (obs, state, alive & ~(term | trunc)), out

        init = (obs, state, jnp.ones(episodes, bool))
        _, out = jax.lax.scan(body, init, jax.random.split(k_steps, steps))
        return jax.tree.map(lambda a: jnp.swapaxes(a, 0, 1), out)

    return env, run


def term(eta: float, f: np.ndarray) -> np.ndarray:
    """R_aug's uncertainty term ``tanh(η / f)`` of reward-form values ``f`` (host NumPy)."""
    return np.tanh(eta / np.maximum(np.asarray(f, np.float64), 1e-300))


def calibrate(map_name, criterion: str = "d", episodes: int = 8, steps: int | None = None, seed: int = 0,
              runs: dict | None = None, label: str | None = None, static: dict | None = None,
              **filter_overrides) -> dict:
    """η for R_aug with ``criterion`` in ``map_name`` by :data:`RULE`, and what it gives.

    Args:
      map_name: the training map (built-in name or GridMap).
      criterion: a name of :data:`activeslam.uncertainty.CRITERIA`.
      episodes, steps, seed: the heuristic episodes measured (steps None: the task's max_steps).
      runs: :func:`heuristic_runs` output to reuse (all criteria are in one rollout).
      label: the map's name in the result (default ``str(map_name)``).
      static, filter_overrides: as :func:`heuristic_runs`, as the training run sets them.
    Returns:
      ``{"eta", "etas" (:data:`SWEEP_PERCENTILES`), "rule", "map", "criterion", "episodes", "steps", "seed", "decisions", "f_p5",
      "f_median", "f_p95", "term_p5", "term_p95", "above_0.99", "below_0.01"}``: the percentiles
      of ``f`` over the decisions, the term's 5 % and 95 % percentiles at η, and the shares of
      decisions where the term is above 0.99 and below 0.01.
    """
    key = uncertainty.criterion_key(criterion)  # raises on an unknown name
    if runs is None:
        runs = heuristic_runs(map_name, episodes, steps, seed, static, **filter_overrides)
    alive = runs["alive"]
    f = np.asarray(uncertainty.reward_form(criterion, runs[key][alive]), np.float64)
    if f.size == 0 or not np.all(np.isfinite(f)):
        raise ValueError(f"calibrate: no finite {key} values from the heuristic episodes in {map_name}")
    p5, median, p95 = np.percentile(f, [5, 50, 95])
    eta = math.atanh(TERM_AT_MEDIAN) * float(median)
    etas = [math.atanh(TERM_AT_MEDIAN) * float(v) for v in np.percentile(f, SWEEP_PERCENTILES)]
    t = term(eta, f)
    return {"eta": eta, "etas": etas, "rule": RULE, "map": label or str(map_name), "criterion": criterion, "episodes": int(alive.shape[0]),
            "steps": int(alive.shape[1]), "seed": int(seed), "decisions": int(f.size), "f_p5": float(p5),
            "f_median": float(median), "f_p95": float(p95), "term_p5": float(np.percentile(t, 5)),
            "term_p95": float(np.percentile(t, 95)), "above_0.99": float((t > 0.99).mean()),
            "below_0.01": float((t < 0.01).mean())}


def rule_text(c: dict, sweep: bool = False) -> str:
    """One line for ``config.json``'s ``eta_rule``: the rule and what it was computed from
    (``sweep``: the η sweep's, at f's percentiles :data:`SWEEP_PERCENTILES` in place of the median)."""
    rule = c["rule"]
    if sweep:
        rule = rule.replace("the median", "the " + "/".join(map(str, SWEEP_PERCENTILES)) + " % percentiles")
    return (f"calibrated: {rule} ({c['episodes']} episodes x {c['steps']} decisions, seed {c['seed']}, "
            f"map {c['map']}, f = {c['criterion']}: median {c['f_median']:.4g})")


def calibrate_config(config: ExperimentConfig, episodes: int = 8, steps: int | None = None) -> dict:
    """:func:`calibrate` for a training run: its map, criterion, ``--set`` values and seed.

    Raises:
      ConfigError: the run has no uncertainty term (not ``--reward aug``) or trains on a pool
        of maps (``--train-maps``: no one training map to measure).
    """
    cfg = config.resolved()
    if cfg.reward != "aug":
        raise ConfigError("--eta calibrated only applies to --reward aug (the scale of its uncertainty term)")
    if cfg.train_maps is not None:
        raise ConfigError("--eta calibrated needs one training map (--map), not --train-maps")
    static, values = cfg.env_settings()
    static = {k: v for k, v in static.items() if k != "coverage"}
    values = {k: v for k, v in values.items() if k != "eta"}
    try:
        return calibrate(cfg.grid(), cfg.criterion, episodes, steps, cfg.seed, label=cfg.map, static=static, **values)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"--eta calibrated: {err}") from None
