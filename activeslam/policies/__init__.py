"""Policies that do not learn: ``(obs f32[n_beams]) -> i32[] action``, jit- and vmap-able.

Today the reactive lidar heuristic (``heuristic``), the paper's "reasonable policy" that
initialises the deep agents, and a baseline.
"""

from activeslam.policies.heuristic import reactive_action

__all__ = ["reactive_action"]
