"""Does the filter's Σ behave like pose uncertainty? Heuristic episodes with the filter on.

:func:`heuristic_runs` drives N episodes of the reactive heuristic in one map with the
filter beside the world (the task's own filter: 5 particles, 100 beams, 0.05 m cells, the
update schedule of ``SLAMParams``) and records, per decision, the filter's mean pose μ and
covariance Σ (Eq. 13-14), D-opt, whether it updated or resampled, and the true pose.
:func:`consistency` turns them into:

* the **NEES** of the mean pose, ``(μ − x)ᵀ Σ⁻¹ (μ − x)`` over (x, y, θ) (θ wrapped): 3 on
  average for a consistent filter, above 7.81 on 5 % of the decisions (χ²₃, 95 %);
* the **rank correlation** (Spearman) between D-opt and the squared position error of μ
  over the decisions after the episode's first update, with a 95 % interval from a
  bootstrap over episodes (decisions of one episode are not independent);
* the 5/50/95 % **percentiles of D-opt** over decisions and the fraction of decisions where
  R_aug's uncertainty term ``tanh(η / D-opt)`` (η = 0.01, Eq. 12) exceeds 0.99;
* **loop closures**: the episodes that come back to their start (:func:`loop_closing_updates`)
  and how many of them resampled at the loop-closing update (the paper's Fig. 7).
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from activeslam.runs.calibration import heuristic_runs  # noqa: F401  (re-exported: the episodes measured)
from activeslam.task.rewards import ETA
from activeslam.uncertainty import EIGENVALUE_FLOOR

CHI2_3_95 = 7.814727903251178
"""The 95 % quantile of χ² with 3 degrees of freedom (NEES bound of a consistent filter)."""

EVERY_DECISION = {"linear_update": 0.0, "angular_update": 0.0}
"""The schedule that updates at every decision (the filter before gmapping's schedule)."""


def _after_first_update(runs: dict) -> np.ndarray:
    """bool[E, T]: alive decisions at or after the episode's first update."""
    return runs["alive"] & (np.cumsum(runs["updated"], axis=1) > 0)


def nees(runs: dict) -> np.ndarray:
    """f64[E, T] NEES of the mean pose, with Σ's eigenvalues floored as the criteria floor them
    (:data:`~activeslam.uncertainty.EIGENVALUE_FLOOR`: a float32 Σ may be slightly indefinite);
    NaN where Σ vanishes (every eigenvalue at the floor)."""
    err = runs["mu"].astype(np.float64) - runs["pose"].astype(np.float64)
    err[..., 2] = (err[..., 2] + np.pi) % (2 * np.pi) - np.pi
    sigma = runs["sigma"].astype(np.float64)
    lam, vec = np.linalg.eigh(0.5 * (sigma + np.swapaxes(sigma, -1, -2)))
    lam = np.maximum(lam, EIGENVALUE_FLOOR)
    proj = np.einsum("...ji,...j->...i", vec, err)
    out = np.sum(proj**2 / lam, -1)
    return np.where(lam[..., -1] > EIGENVALUE_FLOOR, out, np.nan)


def spearman_with_interval(d_opt: np.ndarray, sq_err: np.ndarray, mask: np.ndarray, n_boot: int = 1000,
                           seed: int = 0) -> tuple[float, float, float]:
    """Spearman's ρ between D-opt and the squared error over the masked decisions, and a 95 %
    percentile-bootstrap interval resampling whole episodes (rows)."""
    rows = [np.nonzero(m)[0] for m in mask]

    def rho(episodes):
        d = np.concatenate([d_opt[e, rows[e]] for e in episodes])
        s = np.concatenate([sq_err[e, rows[e]] for e in episodes])
        return stats.spearmanr(d, s).statistic

    every = np.arange(len(rows))
    rng = np.random.default_rng(seed)
    boot = [rho(rng.choice(every, len(every))) for _ in range(n_boot)]
    lo, hi = np.nanpercentile(boot, [2.5, 97.5])
    return float(rho(every)), float(lo), float(hi)


def loop_closing_updates(runs: dict, away: float = 3.0, near: float = 1.0) -> np.ndarray:
    """i64[E]: each episode's loop-closing update, -1 where the episode closes no loop.

    It is the first update (``updated``) at which the robot, having been at least ``away``
    metres from where the episode started, is back within ``near`` metres of it (true
    positions): there its scan sees again what the filter mapped first.
    """
    start = runs["pose"][:, :1, :2]
    dist = np.linalg.norm(runs["pose"][..., :2] - start, axis=-1)
    been_away = np.maximum.accumulate(dist >= away, axis=1)
    closing = been_away & (dist <= near) & runs["updated"] & runs["alive"]
    return np.where(closing.any(1), np.argmax(closing, axis=1), -1)


def consistency(runs: dict, percentile_episodes: int = 10) -> dict:
    """The figures of the module docstring from :func:`heuristic_runs`' arrays."""
    mask = _after_first_update(runs)
    sq = np.sum((runs["mu"][..., :2].astype(np.float64) - runs["pose"][..., :2]) ** 2, -1)
    e = nees(runs)[mask]
    e = e[np.isfinite(e)]
    rho, lo, hi = spearman_with_interval(runs["d_opt"].astype(np.float64), sq, mask)
    first = runs["alive"][:percentile_episodes]
    d10 = runs["d_opt"][:percentile_episodes][first].astype(np.float64)
    closing = loop_closing_updates(runs)
    closed = np.nonzero(closing >= 0)[0]
    return {
        "loops": int(closed.size),
        "loop_resampled": int(runs["resampled"][closed, closing[closed]].sum()),
        "episodes": int(mask.shape[0]),
        "decisions": int(mask.sum()),
        "updates_per_decision": float(runs["updated"][runs["alive"]].mean()),
        "resamples_per_episode": float((runs["resampled"] & runs["alive"]).sum(1).mean()),
        "rmse_position": float(np.sqrt(sq[mask].mean())),
        "nees_median": float(np.median(e)),
        "nees_p90": float(np.percentile(e, 90)),
        "nees_within_95": float(np.mean(e <= CHI2_3_95)),
        "spearman": rho,
        "spearman_lo": lo,
        "spearman_hi": hi,
        "d_opt_p5": float(np.percentile(d10, 5)),
        "d_opt_p50": float(np.percentile(d10, 50)),
        "d_opt_p95": float(np.percentile(d10, 95)),
        "tanh_above_099": float(np.mean(np.tanh(ETA / d10) > 0.99)),
        "percentile_episodes": int(min(percentile_episodes, mask.shape[0])),
    }


def markdown(rows: list[dict], machine: str, command: str) -> str:
    """Two tables (consistency; D-opt percentiles) of rows with ``map`` and ``schedule`` keys."""
    lines = [
        f"Command: `{command}`. Machine: {machine}.",
        "",
        "| map | schedule | episodes | updates / decision | resamplings / episode | position RMSE | NEES median | "
        "NEES 90 % | NEES ≤ 7.81 | Spearman ρ(D-opt, error²) [95 % CI] | held (ρ > 0) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        held = "yes" if r["spearman_lo"] > 0 else "no"
        lines.append(
            f"| {r['map']} | {r['schedule']} | {r['episodes']} | {r['updates_per_decision']:.2f} | "
            f"{r['resamples_per_episode']:.1f} | {r['rmse_position']:.3f} m | {r['nees_median']:.3g} | "
            f"{r['nees_p90']:.3g} | {100 * r['nees_within_95']:.0f} % | {r['spearman']:.2f} "
            f"[{r['spearman_lo']:.2f}, {r['spearman_hi']:.2f}] | {held} |")
    lines += [
        "",
        "| map | schedule | episodes | D-opt 5 % | D-opt 50 % | D-opt 95 % | tanh(0.01 / D-opt) > 0.99 |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['map']} | {r['schedule']} | {r['percentile_episodes']} | {r['d_opt_p5']:.2e} | "
                     f"{r['d_opt_p50']:.2e} | {r['d_opt_p95']:.2e} | {100 * r['tanh_above_099']:.0f} % |")
    lines += [
        "",
        "| map | schedule | episodes | episodes closing a loop | resampled at the loop-closing update |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        share = f" ({100 * r['loop_resampled'] / r['loops']:.0f} %)" if r["loops"] else ""
        lines.append(f"| {r['map']} | {r['schedule']} | {r['episodes']} | {r['loops']} | {r['loop_resampled']}{share} |")
    return "\n".join(lines)


__all__ = ["CHI2_3_95", "EVERY_DECISION", "consistency", "heuristic_runs", "loop_closing_updates", "markdown", "nees",
           "spearman_with_interval"]
