"""One signature for every policy that does not learn, and the registry of them by name.

A policy is two pure functions over one environment (vmap them for a batch):

* ``init() -> policy_state``: its memory at the start of an episode (a pytree of arrays,
  e.g. a frontier target; ``()`` for a memoryless policy);
* ``act(policy_state, obs, filter_state, key) -> (action, policy_state)``: the action
  (i32[], the paper's 0 forward, 1 turn left, 2 turn right) from what a robot knows: its
  lidar ranges ``obs`` f32[n_beams] (m), the particle filter's state ``filter_state``
  (:class:`~activeslam.slam.FilterState`: its particles, weights and maps; None when the
  task runs without the filter) and a PRNG key. A policy never sees the ground truth.

:func:`make_policy` builds one by name (:data:`POLICY_NAMES`): ``random``, ``heuristic``,
``frontier`` and ``toed``; the last two need the filter (``needs_filter``) and plan on a
schedule (every 4th decision, and at once when the target may be lost): ``frontier@K`` and
``toed@K`` plan every K decisions instead (``@1``: at every decision), a control for the
schedule.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp

POLICY_NAMES = ("random", "heuristic", "frontier", "toed")
#: The policies that plan on a schedule (``NAME@K``: every K decisions).
PLANNERS = ("frontier", "toed")


def parse_policy_name(name: str) -> tuple[str, int | None]:
    """``(base, K)`` of a policy name: ``("toed", 1)`` for ``toed@1``, ``("heuristic", None)``
    for ``heuristic``.

    Raises:
      ValueError: an unknown base, a schedule on a policy that does not plan, or a K that is
        not a whole number >= 1 (one line, listing the valid names).
    """
    base, at, k = name.partition("@")
    valid = f"valid: {', '.join(POLICY_NAMES)}, or {' / '.join(PLANNERS)}@K (plan every K >= 1 decisions)"
    if base not in POLICY_NAMES or (at and (base not in PLANNERS or not k.isdigit() or int(k) < 1)):
        raise ValueError(f"unknown policy {name!r}; {valid}")
    return base, int(k) if at else None


@dataclasses.dataclass(frozen=True)
class ExplorationPolicy:
    """A named policy (see the module docstring).

    Attributes:
      name: its registry name.
      init: ``() -> policy_state``.
      act: ``(policy_state, obs, filter_state, key) -> (i32[] action, policy_state)``.
      needs_filter: whether ``act`` reads the filter (a planner); False when it reads only
        the lidar and the key.
      description: one line for tables and ``--help``.
    """

    name: str
    init: Callable[[], Any]
    act: Callable[[Any, jnp.ndarray, Any, jax.Array], tuple[jnp.ndarray, Any]]
    needs_filter: bool
    description: str


def random_policy(n_actions: int = 3) -> ExplorationPolicy:
    """Uniformly random actions (a floor every table carries)."""

    def act(state, obs, filter_state, key):
        return jax.random.randint(key, (), 0, n_actions, jnp.int32), state

    return ExplorationPolicy("random", lambda: (), act, False, "uniformly random actions")


def heuristic_policy(front_clearance: float = 0.9, front_width: float = 0.35) -> ExplorationPolicy:
    """The reactive lidar heuristic (:func:`~activeslam.policies.heuristic.reactive_action`)."""
    from activeslam.policies.heuristic import reactive_action

    def act(state, obs, filter_state, key):
        return reactive_action(obs, front_clearance, front_width), state

    return ExplorationPolicy("heuristic", lambda: (), act, False,
                             "reactive: forward while the front is clear, else turn to the freer side")


def make_policy(name: str, resolution: float = 0.05, occ_threshold: float = 0.1, **kwargs) -> ExplorationPolicy:
    """The policy called ``name`` (one of :data:`POLICY_NAMES`).

    Args:
      name: ``random``, ``heuristic``, ``frontier`` or ``toed``; ``frontier@K`` or ``toed@K``
        plans every K decisions (its ``planning_config``'s ``replan_every``).
      resolution: the filter's cell size (m), for the planners.
      occ_threshold: the filter's fullness threshold, for the planners (a ``planning_config``
        given in ``kwargs`` brings its own).
      kwargs: the policy's own constants (e.g. ``planning_config=PlanningConfig(...)``).
    Raises:
      ValueError: an unknown name (one line, listing the valid ones).
    """
    base, every = parse_policy_name(name)
    if base == "random":
        return random_policy(**kwargs)
    if base == "heuristic":
        return heuristic_policy(**kwargs)
    from activeslam.policies.frontier import frontier_policy
    from activeslam.policies.planning import PlanningConfig
    from activeslam.policies.toed import toed_policy

    if every is not None:
        cfg = kwargs.get("planning_config") or PlanningConfig(occ_threshold=occ_threshold)
        kwargs = {**kwargs, "planning_config": dataclasses.replace(cfg, replan_every=every)}
    build = frontier_policy if base == "frontier" else toed_policy
    return dataclasses.replace(build(resolution, occ_threshold, **kwargs), name=name)
