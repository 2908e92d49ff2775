"""gmapping's scan matcher: endpoint score, likelihood and greedy hill climbing.

Score of a pose (gmapping ``ScanMatcher::score``): every usable beam's endpoint is
looked up in the grid; if an occupied cell lies in the 3x3 kernel around the endpoint's
cell, the beam contributes ``exp(-d² / sigma)`` with ``d`` the distance from the
endpoint to that cell's mean hit point (the kernel cell giving the smallest ``d``;
here: the one nearest to the endpoint cell's centre, precomputed in the grid's match
table, see ``grid.py``). sigma = 0.05.

Likelihood (``ScanMatcher::likelihoodAndScore``): ``l = Σ_beams -d² / lsigma`` over
matched beams plus ``null_likelihood / lsigma`` for each unmatched beam (lsigma 0.075,
null likelihood -0.5); it is the particle's log-weight increment.

Hill climbing (``ScanMatcher::optimize``): from the motion-model pose, try the six moves
±lstep in x, ±lstep in y (world frame), ±astep in theta; move to the best if it beats
the current score, otherwise halve both steps; stop after ``max_halvings`` halvings
once no move helps. The number of iterations is fixed (``SLAMConfig.matcher_iters``,
6 poses each) so that shapes stay static: a particle that converged early stops moving.

Proposal (``SLAMConfig.proposal``): gmapping's ROS node moves each particle to the matched
pose (``"mode"``). ``"gaussian"`` draws it instead from a Gaussian fitted to the scan
likelihood around that pose, the improved proposal of Grisetti, Stachniss and Burgard (2007,
"Improved techniques for grid mapping with Rao-Blackwellized particle filters", Sec. IV):
here a Laplace fit (:func:`laplace_proposal`), so that the particles keep the spread the
scan leaves them instead of collapsing onto the matcher's optimum.

Shapes: one particle's table, ``match: f32[H, W, 2]``; vmap over particles and environments.
Every lookup also takes ``slot``: the table may be a stack ``f32[S, H, W, 2]`` of many
particles' tables (of a whole batch of filters), of which the lookups read table ``slot``
without copying it (the filter's scheduled update matches a subset of a batch this way).
"""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.slam.types import NO_MATCH, SLAMConfig, SLAMParams

# The six moves of gmapping's optimize(): front, back, left, right, turn left, turn right.
_MOVES_X = (1.0, -1.0, 0.0, 0.0, 0.0, 0.0)
_MOVES_Y = (0.0, 0.0, -1.0, 1.0, 0.0, 0.0)
_MOVES_T = (0.0, 0.0, 0.0, 0.0, 1.0, -1.0)

# The 27 poses of a 3x3x3 stencil around a pose, in steps of (lstep, lstep, astep).
_STENCIL = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=3)), np.float32)


def beam_points(ranges: jnp.ndarray, beam_angles: jnp.ndarray, usable: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Endpoints in the sensor frame (m); unusable beams are parked at the origin.

    Args:
      ranges: f32[n_beams]; beam_angles: f32[n_beams] (rad); usable: bool[n_beams].
    Returns:
      (bx, by): f32[n_beams] each.
    """
    r = jnp.where(usable, ranges, 0.0)
    return r * jnp.cos(beam_angles), r * jnp.sin(beam_angles)


def usable_beams(ranges: jnp.ndarray, params: SLAMParams) -> jnp.ndarray:
    """bool[n_beams]: beams the matcher uses (a return within the usable range)."""
    return jnp.isfinite(ranges) & (ranges > 0) & (ranges < params.max_range) & (ranges <= params.usable_range)


def endpoint_sq_distance(
    match: jnp.ndarray,
    origin: jnp.ndarray,
    x: jnp.ndarray,
    y: jnp.ndarray,
    cos_t: jnp.ndarray,
    sin_t: jnp.ndarray,
    bx: jnp.ndarray,
    by: jnp.ndarray,
    config: SLAMConfig,
    slot: jnp.ndarray | int = 0,
) -> jnp.ndarray:
    """Squared distance (m²) from each endpoint to its matched mean hit point.

    Args:
      match: f32[H, W, 2] match table of one particle, or f32[S, H, W, 2] a stack of them.
      origin: f32[2].
      x, y, cos_t, sin_t: f32[] the pose.
      bx, by: f32[n_beams] endpoints in the sensor frame.
      slot: i32[] which table of the stack (0 for a single table).
    Returns:
      f32[n_beams]; about NO_MATCH² (1e8) where no occupied cell is in the kernel.
    """
    h, w = config.map_shape
    inv_res = 1.0 / config.resolution
    ex = x + cos_t * bx - sin_t * by
    ey = y + sin_t * bx + cos_t * by
    j = jnp.clip(jnp.floor((ex - origin[0]) * inv_res), 0, w - 1).astype(jnp.int32)
    i = jnp.clip(jnp.floor((ey - origin[1]) * inv_res), 0, h - 1).astype(jnp.int32)
    # Two scalar gathers from the flat table, not one gather of (x, y) pairs: the same values,
    # and on XLA's CPU backend a faster kernel (docs/BENCHMARKS.md: the matcher's lookups).
    flat = match.reshape(-1)
    k = 2 * (slot * (h * w) + i * w + j)
    mx, my = flat[k], flat[k + 1]
    return (ex - mx) ** 2 + (ey - my) ** 2


def scan_score(d2: jnp.ndarray, usable: jnp.ndarray, params: SLAMParams) -> jnp.ndarray:
    """gmapping score Σ exp(-d² / sigma) over usable beams (f32[])."""
    return jnp.sum(jnp.where(usable, jnp.exp(-d2 / params.sigma), 0.0))


def scan_likelihood(d2: jnp.ndarray, usable: jnp.ndarray, params: SLAMParams) -> jnp.ndarray:
    """gmapping log-likelihood: Σ -d² / lsigma (matched) or null_likelihood / lsigma (f32[])."""
    found = d2 < 0.25 * NO_MATCH**2
    per_beam = jnp.where(found, -d2 / params.lsigma, params.null_likelihood / params.lsigma)
    return jnp.sum(jnp.where(usable, per_beam, 0.0))


def pose_score(match, origin, pose, bx, by, usable, params: SLAMParams, config: SLAMConfig, slot=0) -> jnp.ndarray:
    """Score of one pose f32[3] (see ``scan_score``)."""
    d2 = endpoint_sq_distance(match, origin, pose[0], pose[1], jnp.cos(pose[2]), jnp.sin(pose[2]), bx, by, config, slot)
    return scan_score(d2, usable, params)


def hill_climb(
    match: jnp.ndarray,
    origin: jnp.ndarray,
    pose: jnp.ndarray,
    bx: jnp.ndarray,
    by: jnp.ndarray,
    usable: jnp.ndarray,
    params: SLAMParams,
    config: SLAMConfig,
    slot: jnp.ndarray | int = 0,
) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """gmapping's greedy optimisation of one particle's pose against its own map.

    Args:
      match: f32[H, W, 2] the particle's match table (or a stack, of which table ``slot``);
        origin: f32[2].
      pose: f32[3] initial pose (the motion model's sample).
      bx, by: f32[n_beams] endpoints in the sensor frame; usable: bool[n_beams].
    Returns:
      (pose f32[3], score f32[], evaluations i32[]) the optimised pose, its score and
      how many poses were scored before convergence (gmapping's ``c_iterations``).
    """
    dxs = jnp.asarray(_MOVES_X, pose.dtype)
    dys = jnp.asarray(_MOVES_Y, pose.dtype)
    dts = jnp.asarray(_MOVES_T, pose.dtype)
    score_many = jax.vmap(
        lambda x, y, t: scan_score(
            endpoint_sq_distance(match, origin, x, y, jnp.cos(t), jnp.sin(t), bx, by, config, slot), usable, params
        )
    )

    def body(_, carry):
        x, y, t, current, best, ldelta, adelta, refinements, done, evaluations = carry
        # gmapping: an iteration that did not improve halves the steps.
        stalled = best >= current
        refinements = refinements + stalled.astype(jnp.int32)
        ldelta = jnp.where(stalled, 0.5 * ldelta, ldelta)
        adelta = jnp.where(stalled, 0.5 * adelta, adelta)
        best = current
        cx, cy, ct = x + dxs * ldelta, y + dys * ldelta, t + dts * adelta
        scores = score_many(cx, cy, ct)
        k = jnp.argmax(scores)  # first of equal scores, as gmapping's sequential strict >
        better = (scores[k] > current) & ~done
        x, y, t = jnp.where(better, cx[k], x), jnp.where(better, cy[k], y), jnp.where(better, ct[k], t)
        current = jnp.where(better, scores[k], current)
        evaluations = evaluations + jnp.where(done, 0, 6)
        # do { ... } while (currentScore > bestScore || refinement < optRecursiveIterations)
        done = done | ~((current > best) | (refinements < params.max_halvings))
        return x, y, t, current, best, ldelta, adelta, refinements, done, evaluations

    start = pose_score(match, origin, pose, bx, by, usable, params, config, slot)
    init = (
        pose[0],
        pose[1],
        pose[2],
        start,
        jnp.asarray(-1.0, start.dtype),
        jnp.asarray(params.lstep, pose.dtype),
        jnp.asarray(params.astep, pose.dtype),
        jnp.zeros((), jnp.int32),
        jnp.zeros((), bool),
        jnp.ones((), jnp.int32),
    )
    x, y, t, current, *_, evaluations = jax.lax.fori_loop(0, config.matcher_iters, body, init)
    return jnp.stack([x, y, t]), current, evaluations


def laplace_fit(loglik, pose: jnp.ndarray, h: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """Gaussian (Laplace) fit of a log-likelihood around ``pose`` from a 3x3x3 stencil.

    ``loglik`` is evaluated at ``pose + k * h`` for k in {-1, 0, 1}³; its Hessian by central
    differences (exact for a quadratic), in units of the steps ``h``, gives the precision
    ``-H``, whose eigenvalues are floored at 1: along a direction that the log-likelihood
    does not constrain within the stencil the standard deviation is one step, never more.

    Args:
      loglik: f(f32[3]) -> f32[]; pose: f32[3]; h: f32[3] the steps (all > 0).
    Returns:
      (scale f32[3, 3], sigma f32[3, 3], log_evidence f32[]): ``pose + scale @ n`` with
      ``n ~ N(0, I)`` draws from the fit, ``sigma = scale @ scale.T`` is its covariance,
      and ``log_evidence = loglik(pose) + ½ log det sigma`` is the log of the likelihood's
      integral under the fit up to a constant.
    """
    offsets = jnp.asarray(_STENCIL, pose.dtype) * h
    grid = jax.vmap(loglik)(pose + offsets).reshape(3, 3, 3)  # index 0, 1, 2: step -1, 0, +1 per axis
    centre = grid[1, 1, 1]
    eye = np.eye(3, dtype=int)

    def at(i, si, j=None, sj=0):
        k = 1 + si * eye[i] + (0 if j is None else sj * eye[j])
        return grid[tuple(k)]

    rows = []
    for i in range(3):
        rows.append(jnp.stack([
            at(i, 1) - 2.0 * centre + at(i, -1) if i == j else
            0.25 * (at(i, 1, j, 1) - at(i, 1, j, -1) - at(i, -1, j, 1) + at(i, -1, j, -1))
            for j in range(3)]))
    precision = -jnp.stack(rows)
    precision = 0.5 * (precision + precision.T)
    lam, vec = jnp.linalg.eigh(precision)
    lam = jnp.maximum(lam, 1.0)
    scale = h[:, None] * (vec / jnp.sqrt(lam))
    sigma = scale @ scale.T
    log_evidence = centre - 0.5 * jnp.sum(jnp.log(lam)) + jnp.sum(jnp.log(h))
    return scale, sigma, log_evidence


def laplace_proposal(
    match: jnp.ndarray,
    origin: jnp.ndarray,
    pose: jnp.ndarray,
    bx: jnp.ndarray,
    by: jnp.ndarray,
    usable: jnp.ndarray,
    params: SLAMParams,
    config: SLAMConfig,
    slot: jnp.ndarray | int = 0,
) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """:func:`laplace_fit` of the scan log-likelihood (:func:`scan_likelihood`) around a
    matched pose, with steps ``(lstep, lstep, astep)``.

    Args: as :func:`hill_climb`; ``pose`` f32[3] is the matched pose.
    Returns:
      (scale, sigma, log_evidence) as :func:`laplace_fit` (sigma in m, m, rad); the
      evidence is the particle's weight increment when it is drawn from the fit and the
      motion prior is flat across the likelihood's peak.
    """

    def loglik(q):
        d2 = endpoint_sq_distance(match, origin, q[0], q[1], jnp.cos(q[2]), jnp.sin(q[2]), bx, by, config, slot)
        return scan_likelihood(d2, usable, params)

    h = jnp.stack([params.lstep, params.lstep, params.astep]).astype(pose.dtype)
    return laplace_fit(loglik, pose, h)
