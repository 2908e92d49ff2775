"""Nearest-frontier exploration (Yamauchi 1997; explore_lite's greedy rule) on the filter's own map.

At every decision, on the best particle's planning grid (:mod:`activeslam.policies.planning`):

1. path costs from the robot over the traversable cells (a step costs 1, more near walls:
   :class:`~activeslam.policies.planning.PlanningConfig`'s ``wall_cost``);
2. the target is kept while it is still a frontier, still reachable, not yet reached and its
   time is not up; otherwise the nearest reachable frontier (by path cost, beyond the
   reach radius) becomes the target, and a
   target that timed out is banned (with its neighbourhood, ``ban_radius`` cells) for the
   next choice. A target's time is ``timeout_per_cell`` decisions per cell of its path
   length at the choice plus ``timeout_base``;
3. the waypoint where the path to the target enters a window round the robot, and the
   follower's action toward it.

With no reachable frontier (the map is explored, or the robot is boxed in by its own map),
the reactive rule drives. Nothing here reads the ground truth.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from activeslam.policies import planning
from activeslam.policies.base import ExplorationPolicy


@dataclasses.dataclass(frozen=True)
class TargetRule:
    """When a planner gives up on a target.

    Attributes:
      timeout_per_cell: decisions allowed per planning cell of path at the choice.
      timeout_base: decisions allowed on top.
      ban_radius: planning cells around a timed-out target excluded from the next choice.
      reach: a target this near (planning cells of path) counts as reached, and nearer
        frontiers are no candidates (the robot turns to see them on its way).
    """

    timeout_per_cell: float = 0.6
    timeout_base: int = 20
    ban_radius: int = 3
    reach: int = 3


def init_target_state() -> dict:
    """A planner's memory: its target cell, whether it has one, decisions left, the banned
    cell, and the follower's committed turn."""
    return {"target": jnp.zeros(2, jnp.int32), "has": jnp.bool_(False), "left": jnp.int32(0),
            "banned": jnp.full(2, -1000, jnp.int32), "turn": jnp.int32(0)}


def near_cell(cell: jnp.ndarray, shape: tuple[int, int], radius: int) -> jnp.ndarray:
    """bool[h, w] cells within ``radius`` (Chebyshev) of ``cell``."""
    ii, jj = jnp.arange(shape[0])[:, None], jnp.arange(shape[1])[None, :]
    return (jnp.abs(ii - cell[0]) <= radius) & (jnp.abs(jj - cell[1]) <= radius)


def keep_or_choose(state: dict, keep_ok: jnp.ndarray, score: jnp.ndarray, from_robot: jnp.ndarray,
                   rule: TargetRule) -> tuple[dict, jnp.ndarray]:
    """The target after this decision's rule: the old one while ``keep_ok``, else the
    candidate of least ``score`` (inf: not a candidate) outside the banned neighbourhood.

    Returns ``(state, has_target bool[])``.
    """
    shape = score.shape
    timed_out = state["has"] & (state["left"] <= 0)
    banned = jnp.where(timed_out, state["target"], state["banned"])
    keep = state["has"] & keep_ok & ~timed_out
    score = jnp.where(near_cell(banned, shape, rule.ban_radius), jnp.inf, score)
    flat = jnp.argmin(score)
    new = jnp.stack([flat // shape[1], flat % shape[1]]).astype(jnp.int32)
    found = jnp.isfinite(score.reshape(-1)[flat])
    target = jnp.where(keep, state["target"], new)
    has = keep | found
    length = from_robot[target[0], target[1]]
    budget = (rule.timeout_per_cell * jnp.where(jnp.isfinite(length), length, 0.0)).astype(jnp.int32) + rule.timeout_base
    left = jnp.where(keep, state["left"] - 1, budget)
    return {**state, "target": target, "has": has, "left": left, "banned": banned}, has


def frontier_policy(resolution: float = 0.05, occ_threshold: float = 0.1,
                    planning_config: planning.PlanningConfig | None = None,
                    rule: TargetRule | None = None) -> ExplorationPolicy:
    """Nearest-frontier exploration (see the module docstring)."""
    cfg = planning_config or planning.PlanningConfig(occ_threshold=occ_threshold)
    rule = rule or TargetRule()

    def act(state, obs, filter_state, key):
        b = planning.belief(filter_state, resolution, cfg)
        from_robot = planning.path_distance(planning.nearest_traversable(b), b.cost, cfg.max_sweeps)
        frontier = planning.frontier_cells(b)
        t = state["target"]
        dist = from_robot[t[0], t[1]]
        keep_ok = frontier[t[0], t[1]] & jnp.isfinite(dist) & (dist > rule.reach)
        score = jnp.where(frontier & (from_robot > rule.reach), from_robot, jnp.inf)
        state, has = keep_or_choose(state, keep_ok, score, from_robot, rule)
        cell, reachable = planning.waypoint(from_robot, state["target"], b.cell, cfg.window)
        action, turn = planning.follow(b, cell, has & reachable, obs, cfg, state["turn"])
        return action, {**state, "turn": turn}

    return ExplorationPolicy("frontier", init_target_state, act, True,
                             "nearest frontier by path length on the filter's map, followed on its free space")
