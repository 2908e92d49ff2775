"""Nearest-frontier exploration (Yamauchi 1997; explore_lite's greedy rule) on the filter's own map.

At every plan (every ``replan_every`` decisions, and at once when the target is explored,
reached or timed out, or the robot has left its stored path or come to its end:
:func:`scheduled`), on the best particle's planning grid (:mod:`activeslam.policies.planning`):

1. path costs from the robot over the traversable cells (a step costs 1, more near walls:
   :class:`~activeslam.policies.planning.PlanningConfig`'s ``wall_cost``);
2. the target is kept while it is still a frontier, still reachable, not yet reached and its
   time is not up; otherwise the nearest reachable frontier (by path cost, beyond the
   reach radius) becomes the target, and a
   target that timed out is banned (with its neighbourhood, ``ban_radius`` cells) for the
   next choice. A target's time is ``timeout_per_cell`` decisions per cell of its path
   length at the choice plus ``timeout_base``;
3. the waypoint where the path to the target enters a window round the robot, and the
   follower's action toward it; the path up to the waypoint is stored, and until the next
   plan the follower drives toward the stored cell nearest the target that lies in the
   window round the robot (the target's time counts down at every decision).

With no reachable frontier (the map is explored, or the robot is boxed in by its own map),
the reactive rule drives. Nothing here reads the ground truth.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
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


def init_target_state(path_cells: int = planning.PlanningConfig.path_cells) -> dict:
    """A planner's memory: its target cell, whether it has one, decisions left, the banned
    cell, the follower's committed turn, and the stored path (``path`` i32[path_cells, 2],
    ``path_ok``: it leads to the target, ``next``: decisions until the next plan; 0 at the
    start: the first decision plans)."""
    return {"target": jnp.zeros(2, jnp.int32), "has": jnp.bool_(False), "left": jnp.int32(0),
            "banned": jnp.full(2, -1000, jnp.int32), "turn": jnp.int32(0),
            "path": jnp.zeros((path_cells, 2), jnp.int32), "path_ok": jnp.bool_(False), "next": jnp.int32(0)}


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


def scheduled(plan: Callable, resolution: float, cfg: planning.PlanningConfig, rule: TargetRule,
              watch_frontier: Callable[[dict], jnp.ndarray]) -> Callable:
    """A planner's ``act`` that plans every ``cfg.replan_every`` decisions, and at once when
    its target may be lost, and follows the stored path in between.

    ``plan(state, filter_state) -> (state, field, robot_cell)`` keeps or chooses the target
    (the state's ``target``, ``has``, ``left``) on a fresh planning grid and returns the path
    costs from the robot; the path to the target is walked on them and stored
    (:func:`~activeslam.policies.planning.plan_path`). A decision plans when the schedule
    is due, or when the target has to be looked at again: it is no longer a frontier cell
    (checked on the filter's cells around it, where ``watch_frontier(state)``), its time is
    up, the robot is within ``rule.reach`` cells of it (Chebyshev), or no stored cell lies in
    the window round the robot (it has left the path) or only the stored end, short of the
    target, does (it has come to the end). Otherwise it pools no grid: the waypoint is
    :func:`~activeslam.policies.planning.stored_waypoint` and the target's time counts down.
    Under ``vmap`` (a batched predicate) both branches run; a single environment
    (``policy_rollout`` with one episode) runs the one taken.
    """
    behind = min(cfg.window, cfg.path_cells - 1)

    def act(state, obs, filter_state, key):
        pose, cell, origin, res = planning.locate(filter_state, resolution, cfg)
        t = state["target"]
        stored, found, index = planning.stored_waypoint(state["path"], cell, cfg.window)
        at_end = (index == 0) & ~(state["path"][0] == t).all()
        lost = state["has"] & ((state["left"] <= 0) | (jnp.max(jnp.abs(cell - t)) <= rule.reach)
                               | (watch_frontier(state) & ~planning.frontier_at(filter_state, t, resolution, cfg)))
        due = (state["next"] <= 0) | lost | (state["path_ok"] & (~found | at_end))

        def replan(state):
            state, field, robot = plan(state, filter_state)
            wp, reachable, path = planning.plan_path(field, state["target"], robot, cfg.window, cfg.path_cells, behind)
            return {**state, "path": path, "path_ok": state["has"] & reachable,
                    "next": jnp.int32(cfg.replan_every - 1)}, wp

        def keep(state):
            return {**state, "left": state["left"] - 1, "next": state["next"] - 1}, stored

        state, wp = jax.lax.cond(due, replan, keep, state)
        action, turn = planning.follow(pose, origin, res, wp, state["path_ok"], obs, cfg, state["turn"])
        return action, {**state, "turn": turn}

    return act


def frontier_policy(resolution: float = 0.05, occ_threshold: float = 0.1,
                    planning_config: planning.PlanningConfig | None = None,
                    rule: TargetRule | None = None) -> ExplorationPolicy:
    """Nearest-frontier exploration (see the module docstring)."""
    cfg = planning_config or planning.PlanningConfig(occ_threshold=occ_threshold)
    rule = rule or TargetRule()

    def plan(state, filter_state):
        b = planning.belief(filter_state, resolution, cfg)
        from_robot = planning.path_distance(planning.nearest_traversable(b), b.cost, cfg.max_sweeps)
        frontier = planning.frontier_cells(b)
        t = state["target"]
        dist = from_robot[t[0], t[1]]
        keep_ok = frontier[t[0], t[1]] & jnp.isfinite(dist) & (dist > rule.reach)
        score = jnp.where(frontier & (from_robot > rule.reach), from_robot, jnp.inf)
        state, _ = keep_or_choose(state, keep_ok, score, from_robot, rule)
        return state, from_robot, b.cell

    act = scheduled(plan, resolution, cfg, rule, lambda state: jnp.bool_(True))
    return ExplorationPolicy("frontier", lambda: init_target_state(cfg.path_cells), act, True,
                             "nearest frontier by path length on the filter's map, followed on its free space")
