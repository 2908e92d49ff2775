"""Policies that do not learn, all with one signature (:mod:`activeslam.policies.base`):
``init() -> state`` and ``act(state, obs, filter_state, key) -> (action, state)``, jit- and
vmap-able, seeing what a robot sees (its lidar and its particle filter), never the ground truth.

``random``; ``heuristic``, the reactive lidar rule the paper initialises its networks with
(:func:`reactive_action`); ``frontier``, nearest-frontier exploration on the filter's own map
(:mod:`~activeslam.policies.frontier`); ``toed``, a planner that scores candidates by the
predicted D-optimality of Σ, the information gain and the path cost
(:mod:`~activeslam.policies.toed`). :func:`make_policy` builds one by name.
"""

from activeslam.policies.base import POLICY_NAMES, ExplorationPolicy, make_policy
from activeslam.policies.heuristic import reactive_action

__all__ = ["POLICY_NAMES", "ExplorationPolicy", "make_policy", "reactive_action"]
