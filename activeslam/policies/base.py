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
``frontier`` and ``toed``; the last two need the filter (``needs_filter``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp

POLICY_NAMES = ("random", "heuristic", "frontier", "toed")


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
      name: ``random``, ``heuristic``, ``frontier`` or ``toed``.
      resolution: the filter's cell size (m), for the planners.
      occ_threshold: the filter's fullness threshold, for the planners (a ``planning_config``
        given in ``kwargs`` brings its own).
      kwargs: the policy's own constants (e.g. ``planning_config=PlanningConfig(...)``).
    Raises:
      ValueError: an unknown name (one line, listing the valid ones).
    """
    if name == "random":
        return random_policy(**kwargs)
    if name == "heuristic":
        return heuristic_policy(**kwargs)
    if name == "frontier":
        from activeslam.policies.frontier import frontier_policy

        return frontier_policy(resolution, occ_threshold, **kwargs)
    if name == "toed":
        from activeslam.policies.toed import toed_policy

        return toed_policy(resolution, occ_threshold, **kwargs)
    raise ValueError(f"unknown policy {name!r}; valid: {', '.join(POLICY_NAMES)}")
