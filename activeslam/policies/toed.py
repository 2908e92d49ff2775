"""A TOED planner: candidates scored by the predicted D-optimality of Σ after reaching them,
the expected information gain there, and the path cost (the theory of optimal experimental
design applied to active SLAM, as in Carrillo et al. 2012 and the paper's Sec. 2).

Candidates are reachable traversable cells of the best particle's planning grid
(:mod:`activeslam.policies.planning`): the frontier cells, and revisits: places at least
``revisit_min`` away that re-observe mapped structure (``rho >= revisit_structure``; the
loop closures of the paper's Fig. 7). For a candidate ``c`` at path length ``l(c)`` (m)
from the robot (the path cost of :mod:`~activeslam.policies.planning` times the cell size: a
step near a wall counts more than its length):

* **information gain** ``IG(c)`` in [0, 1]: the frontier cells within the sensor
  footprint, a square of half-side ``footprint`` (m) around ``c``, over two footprint
  sides (unknown space that free space borders: unknown cells inside walls, which no
  scan will ever see, do not count);
* **structure** ``rho(c)`` in [0, 1]: the mapped occupied planning cells in that footprint
  over ``structure_ref`` footprint-side lengths of wall (two walls across the square: 1);
* **predicted Σ** (Appendix A's growth, reduced by a re-observation):
  ``Σ'(c) = (1 - rho) Σ_n + rho Σ_obs``, where ``Σ_n`` composes the filter's current
  covariance (Eq. 14) with the motion noise of the ``n = l / step`` forward decisions of the
  path by Eq. A14 (:func:`straight_drive_covariances`: the path taken straight, gmapping's
  ``srr``/``srt`` per metre), and ``Σ_obs = diag(obs_std²)`` what a match against mapped
  structure leaves;
* **utility** ``U(c) = w_ig IG(c) - w_unc log(D(Σ'(c)) / D(Σ)) - w_path l(c) / 10 m``,
  D the D-optimality criterion (Eq. 3).

The candidate of greatest utility becomes the target; it is kept while it is reachable,
not yet reached (path length > the rule's ``reach`` cells), still informative if it was chosen as a
frontier, and its time (the frontier planner's :class:`~activeslam.policies.frontier.TargetRule`)
is not up. The follower drives to it. All this runs at a plan, on the frontier planner's
schedule (:func:`~activeslam.policies.frontier.scheduled`: every ``replan_every``
decisions, and at once when a frontier target is explored, the target is reached or timed
out, or the robot leaves its stored path or comes to its end); in between the robot
follows the stored path. The weights are stated in :class:`ToedWeights`.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from activeslam.policies import planning
from activeslam.policies.base import ExplorationPolicy
from activeslam.policies.frontier import TargetRule, init_target_state, keep_or_choose, scheduled
from activeslam.se2 import compose_covariance, se2_adjoint
from activeslam.slam.filter import normalised_weights, pose_mean_and_covariance
from activeslam.uncertainty import EIGENVALUE_FLOOR, d_optimality


@dataclasses.dataclass(frozen=True)
class ToedWeights:
    """The TOED planner's constants (see the module docstring).

    Attributes:
      w_ig: weight of the information gain (a fraction in [0, 1]).
      w_unc: weight of the log-ratio of predicted to current D-opt.
      w_path: weight of the path length per 10 m.
      footprint: half-side (m) of the sensor footprint square.
      structure_ref: footprint sides of mapped wall that make ``rho = 1``.
      srr, srt: the motion model's translation and rotation noise per metre (gmapping's
        defaults, as the filter's).
      step: metres per forward decision (the paper's 0.3 m/s for 1 s).
      obs_std: (m, m, rad) standard deviations left by a match against mapped structure.
      revisit_structure: the least ``rho`` of a revisit candidate.
      revisit_min: the least path length (m) of a revisit candidate.
      ogain: the filter's weight gain (``SLAMParams.ogain``), for its normalised weights.
    """

    w_ig: float = 1.0
    w_unc: float = 0.03
    w_path: float = 1.0
    footprint: float = 2.0
    structure_ref: float = 1.0
    srr: float = 0.1
    srt: float = 0.2
    step: float = 0.3
    obs_std: tuple[float, float, float] = (0.025, 0.025, 0.025)
    revisit_structure: float = 0.5
    revisit_min: float = 3.0
    ogain: float = 3.0


def _cumsum_rows(x: jnp.ndarray) -> jnp.ndarray:
    """The cumulative sum down the rows, one vector add per row (on a CPU about twice as fast
    as ``jnp.cumsum``'s associative scan; exact for counts below 2^24)."""
    return jax.lax.scan(lambda total, row: (total + row, total + row), jnp.zeros(x.shape[1:], x.dtype), x)[1]


def box_sum(x: jnp.ndarray, r: int) -> jnp.ndarray:
    """f32[h, w] the sum of ``x`` over the (2r+1)^2 square around each cell (zero outside)."""
    h, w = x.shape
    c = _cumsum_rows(_cumsum_rows(jnp.pad(x.astype(jnp.float32), ((r + 1, r), (r + 1, r)))).T).T
    k = 2 * r + 1
    return c[k:k + h, k:k + w] - c[:h, k:k + w] - c[k:k + h, :w] + c[:h, :w]


def straight_drive_covariances(sigma: jnp.ndarray, weights: ToedWeights, n_max: int) -> jnp.ndarray:
    """f32[n_max + 1, 3, 3] Σ after n = 0..n_max forward decisions (Appendix A, Eq. A14).

    The robot frame at the start is the reference; decision k composes the mean motion
    ``U = (step, 0, 0)`` with a body-frame perturbation ``Q = diag((srr step)², (srr step)²,
    (srt step)²)`` (gmapping's motion noise for a translation of ``step``):
    ``Σ_{k+1} = Σ_k + Ad_{U^k} Q Ad_{U^k}ᵀ`` (:func:`activeslam.se2.compose_covariance`), so
    heading noise grows the lateral variance with the square of the distance driven since.
    """
    d = weights.step
    q = jnp.diag(jnp.asarray([(weights.srr * d) ** 2, (weights.srr * d) ** 2, (weights.srt * d) ** 2], jnp.float32))

    def body(sig, k):
        transform = jnp.asarray([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).at[0, 2].set(k * d)
        nxt = compose_covariance(sig, q, se2_adjoint(transform))
        return nxt, nxt

    _, grown = jax.lax.scan(body, sigma.astype(jnp.float32), jnp.arange(n_max, dtype=jnp.float32))
    return jnp.concatenate([sigma[None].astype(jnp.float32), grown])


def to_robot_frame(sigma: jnp.ndarray, theta: jnp.ndarray) -> jnp.ndarray:
    """f32[3, 3] a world-frame (x, y, θ) covariance seen in the frame of a robot heading ``theta``."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    rot = jnp.asarray([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    rot = rot.at[0, 0].set(c).at[0, 1].set(-s).at[1, 0].set(s).at[1, 1].set(c)
    return rot.T @ sigma @ rot


def d_opt_3x3(m: jnp.ndarray) -> jnp.ndarray:
    """f32[...] det(m)^(1/3) of symmetric positive definite 3 x 3 matrices, floored as the criteria
    floor eigenvalues (Eq. 3 without an eigendecomposition per candidate cell)."""
    det = (m[..., 0, 0] * (m[..., 1, 1] * m[..., 2, 2] - m[..., 1, 2] * m[..., 2, 1])
           - m[..., 0, 1] * (m[..., 1, 0] * m[..., 2, 2] - m[..., 1, 2] * m[..., 2, 0])
           + m[..., 0, 2] * (m[..., 1, 0] * m[..., 2, 1] - m[..., 1, 1] * m[..., 2, 0]))
    return jnp.cbrt(jnp.maximum(det, EIGENVALUE_FLOOR**3))


def predicted_d_opt(grown: jnp.ndarray, length: jnp.ndarray, rho: jnp.ndarray, weights: ToedWeights) -> jnp.ndarray:
    """f32[h, w] D-opt of ``Σ'(c) = (1 - rho) Σ_n + rho Σ_obs`` with ``Σ_n`` the composed
    covariance (``grown``: :func:`straight_drive_covariances`) after the ``n = round(l / step)``
    decisions of a path of length ``length`` (m)."""
    n = jnp.clip(jnp.round(length / weights.step).astype(jnp.int32), 0, grown.shape[0] - 1)
    obs = jnp.diag(jnp.asarray(weights.obs_std, jnp.float32) ** 2)
    sig = grown[n]
    blend = (1 - rho)[..., None, None] * sig + rho[..., None, None] * obs
    return d_opt_3x3(blend)


def toed_policy(resolution: float = 0.05, occ_threshold: float = 0.1,
                planning_config: planning.PlanningConfig | None = None, weights: ToedWeights | None = None,
                rule: TargetRule | None = None) -> ExplorationPolicy:
    """The TOED planner (see the module docstring)."""
    cfg = planning_config or planning.PlanningConfig(occ_threshold=occ_threshold)
    wts = weights or ToedWeights()
    rule = rule or TargetRule()

    def init():
        return {**init_target_state(cfg.path_cells), "frontier": jnp.bool_(False)}

    def plan(state, filter_state):
        b = planning.belief(filter_state, resolution, cfg)
        shape = b.traversable.shape
        res = b.resolution
        from_robot = planning.path_distance(planning.nearest_traversable(b), b.cost, cfg.max_sweeps)
        r = max(1, round(wts.footprint / (resolution * cfg.factor)))
        # Paths longer than the grid's half-perimeter are rare; they read the last entry.
        n_max = int(math.ceil((shape[0] + shape[1]) * resolution * cfg.factor / wts.step))
        frontier = planning.frontier_cells(b)
        ig = jnp.clip(box_sum(frontier, r) / (2 * (2 * r + 1)), 0.0, 1.0)
        rho = jnp.clip(box_sum(b.occupied, r) / (wts.structure_ref * 2 * (2 * r + 1)), 0.0, 1.0)
        length = jnp.where(jnp.isfinite(from_robot), from_robot, 0.0) * res
        mu, sigma = pose_mean_and_covariance(filter_state.particles,
                                             normalised_weights(filter_state.log_weights,
                                                                1.0 / (wts.ogain * filter_state.particles.shape[0])))
        d_now = d_optimality(sigma)
        sigma = to_robot_frame(sigma, mu[2])
        grown = straight_drive_covariances(sigma, wts, n_max)
        d_pred = predicted_d_opt(grown, length, rho, wts)
        utility = wts.w_ig * ig - wts.w_unc * jnp.log(d_pred / d_now) - wts.w_path * length / 10.0
        revisit = (rho >= wts.revisit_structure) & (length >= wts.revisit_min)
        candidate = jnp.isfinite(from_robot) & (from_robot > rule.reach) & (frontier | revisit)
        t = state["target"]
        reached = from_robot[t[0], t[1]] <= rule.reach
        informative = ~state["frontier"] | frontier[t[0], t[1]]
        keep_ok = jnp.isfinite(from_robot[t[0], t[1]]) & ~reached & informative
        score = jnp.where(candidate, -utility, jnp.inf)
        chosen, _ = keep_or_choose(state, keep_ok, score, from_robot, rule)
        kept = state["has"] & keep_ok & (chosen["target"] == t).all()
        is_frontier = jnp.where(kept, state["frontier"], frontier[chosen["target"][0], chosen["target"][1]])
        return {**chosen, "frontier": is_frontier}, from_robot, b.cell

    return ExplorationPolicy("toed", init, scheduled(plan, resolution, cfg, rule, lambda state: state["frontier"]), True,
                             "TOED: predicted D-opt after reaching a candidate, information gain, path cost")
