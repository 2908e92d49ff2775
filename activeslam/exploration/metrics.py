"""Per-episode metrics of exploration rollouts, and bootstrap intervals to compare them.

Host-side NumPy only. The records of a rollout are arrays with a leading episode axis
``[M, T]`` (``M`` episodes, ``T`` decisions): entry ``t`` is the state *after* decision
``t + 1``. ``alive`` (bool[M, T]) is True while the episode was still running before that
decision; an episode runs for a prefix of the decisions, so everything from an episode's first
False on is ignored (even a later True), and nothing a record holds there changes any metric.
An episode's *steps* are its number of alive decisions.

Inputs, as named throughout:
  pose: f[M, T, 3] the true pose (x m, y m, θ rad) after each decision.
  slam_pose: f[M, T, 3] the filter's mean pose after each decision, in the same world frame.
  start_pose: f[M, 3] (or f[3], shared) the true pose before the first decision.
  coverage: f[M, T] the ground-truth explored fraction of the map, in [0, 1].
  collision: bool[M, T] the decision ended in a collision.
  d_opt: f[M, T] the filter's D-optimality criterion after each decision.
  map_accuracy: f[M, T] the map's accuracy against the ground truth after each decision.
"""

from __future__ import annotations

import numpy as np

#: The keys of the records :func:`episode_table` reads.
RECORD_KEYS = ("alive", "pose", "slam_pose", "start_pose", "coverage", "collision", "d_opt", "map_accuracy")
#: The two-sided confidence of :func:`mean_ci` and :func:`diff_ci`.
CONFIDENCE = 0.95
_CHUNK = 1 << 22  # random draws per chunk of bootstrap replicates (bounds the memory)


# ---------------------------------------------------------------------------- masks
def alive_mask(alive: np.ndarray) -> np.ndarray:
    """bool[M, T] ``alive`` cut at each episode's first False (a prefix of its decisions)."""
    alive = np.asarray(alive, bool)
    if alive.ndim != 2:
        raise ValueError(f"alive must be bool[M, T], got shape {alive.shape}")
    return np.logical_and.accumulate(alive, axis=-1)


def episode_steps(alive: np.ndarray) -> np.ndarray:
    """int[M] the number of alive decisions of each episode."""
    return alive_mask(alive).sum(-1)


def held(values: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """Each episode's values with its last alive value held after it ended.

    Args:
      values: f[M, T] a per-decision record.
      alive: bool[M, T].
    Returns:
      f[M, T] (float64): ``values[m, t]`` while alive, then ``values[m, steps - 1]`` for every
      later ``t``; all 0 for an episode with no alive decision.
    """
    values = np.asarray(values, np.float64)
    mask = alive_mask(alive)
    if values.shape != mask.shape:
        raise ValueError(f"values must be f[M, T] matching alive {mask.shape}, got shape {values.shape}")
    steps = mask.sum(-1)
    t = np.arange(values.shape[-1])
    idx = np.minimum(t[None, :], np.maximum(steps - 1, 0)[:, None])
    out = np.take_along_axis(values, idx, -1)
    return np.where(steps[:, None] > 0, out, 0.0)


def _last_alive(values: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """f[M] the value at each episode's last alive decision, NaN with none."""
    steps = episode_steps(alive)
    out = held(values, alive)[:, -1] if np.asarray(values).shape[-1] else np.zeros(len(steps))
    return np.where(steps > 0, out, np.nan)


def _masked_mean(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """f[M] the mean of ``values`` over ``mask`` per episode, NaN where the mask is empty."""
    n = mask.sum(-1)
    total = np.where(mask, values, 0.0).sum(-1)
    return np.divide(total, n, out=np.full(len(n), np.nan), where=n > 0)


# ---------------------------------------------------------------------------- distance, coverage
def distance_driven(pose: np.ndarray, alive: np.ndarray, start_pose: np.ndarray) -> np.ndarray:
    """Cumulative path length of the true trajectory.

    Args:
      pose: f[M, T, 3] the true pose after each decision.
      alive: bool[M, T].
      start_pose: f[M, 3] or f[3] the true pose before the first decision.
    Returns:
      f[M, T] metres: after decision ``t + 1``, the sum over ``k <= t`` of the xy step lengths
      ``|pose[k, :2] - pose[k - 1, :2]|`` with ``pose[-1] = start_pose``; steps after the
      episode ended add nothing, so the total is held. Rotation in place adds nothing.
    """
    pose = np.asarray(pose, np.float64)
    mask = alive_mask(alive)
    if pose.ndim != 3 or pose.shape[:2] != mask.shape or pose.shape[-1] < 2:
        raise ValueError(f"pose must be f[M, T, 3] matching alive {mask.shape}, got shape {pose.shape}")
    start = np.broadcast_to(np.asarray(start_pose, np.float64), (len(pose), np.shape(start_pose)[-1]))
    xy = np.concatenate([start[:, None, :2], pose[..., :2]], axis=1)
    step = np.linalg.norm(np.diff(xy, axis=1), axis=-1)
    return np.cumsum(np.where(mask, step, 0.0), axis=-1)


def decisions_to(coverage: np.ndarray, alive: np.ndarray, level: float) -> np.ndarray:
    """f[M] the first decision count ``t + 1`` whose alive coverage is ``>= level``, NaN if never."""
    coverage = np.asarray(coverage, np.float64)
    hit = alive_mask(alive) & (coverage >= level)
    first = np.argmax(hit, axis=-1) + 1.0
    return np.where(hit.any(-1), first, np.nan)


def coverage_vs_decisions(coverage: np.ndarray, alive: np.ndarray, budget: int) -> np.ndarray:
    """The coverage curve over a decision budget.

    Args:
      coverage: f[M, T].
      alive: bool[M, T].
      budget: the number of decisions of the curve.
    Returns:
      f[M, budget]: column ``k`` is the coverage after decision ``k + 1``, held after the episode
      ended (:func:`held`) and past ``T`` (the last column of the records held), decisions
      beyond the budget cut off; all 0 for an episode with no alive decision.
    """
    if budget < 1:
        raise ValueError(f"budget must be >= 1, got {budget}")
    h = held(coverage, alive)
    if h.shape[-1] == 0:
        return np.zeros((len(h), budget))
    if h.shape[-1] >= budget:
        return h[:, :budget]
    return np.concatenate([h, np.repeat(h[:, -1:], budget - h.shape[-1], axis=-1)], axis=-1)


def area_under(curve: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
    """Normalised area under a curve over its x range.

    Args:
      curve: f[M, K] values (a coverage curve: in [0, 1]).
      x: f[K] increasing abscissae, or None for the decisions ``1..K``.
    Returns:
      f[M]: with ``x`` None the mean of the curve over its ``K`` samples (the exact area of the
      per-decision step curve of :func:`coverage_vs_decisions` divided by the budget ``K``);
      otherwise the trapezoidal area divided by ``x[-1] - x[0]``. Either way a coverage curve
      gives a value in [0, 1].
    """
    curve = np.asarray(curve, np.float64)
    if x is None:
        return curve.mean(-1)
    x = np.asarray(x, np.float64)
    if x.ndim != 1 or len(x) != curve.shape[-1] or len(x) < 2 or not np.all(np.diff(x) > 0):
        raise ValueError("x must be f[K], K >= 2, strictly increasing, matching the curve")
    return np.trapezoid(curve, x, axis=-1) / (x[-1] - x[0])


def coverage_vs_distance(coverage: np.ndarray, alive: np.ndarray, pose: np.ndarray, start_pose: np.ndarray,
                         grid_m: np.ndarray) -> np.ndarray:
    """The coverage reached by the time the robot has driven each distance.

    Args:
      coverage, alive, pose, start_pose: the records (module docstring).
      grid_m: f[G] distances in metres.
    Returns:
      f[M, G]: for each ``d`` of ``grid_m``, the coverage at the last alive decision whose
      cumulative distance (:func:`distance_driven`) is ``<= d``; 0 for ``d`` below the
      distance of the first decision (no decision yet counts, not even one that turns in
      place: its distance is 0, so it counts from ``d = 0``). Past an episode's total distance
      the curve holds its last alive coverage. A step function, right-continuous in ``d``.
    """
    coverage = np.asarray(coverage, np.float64)
    grid = np.asarray(grid_m, np.float64)
    if grid.ndim != 1:
        raise ValueError(f"grid_m must be f[G], got shape {grid.shape}")
    dist = distance_driven(pose, alive, start_pose)
    steps = episode_steps(alive)
    out = np.zeros((len(dist), len(grid)))
    for m, n in enumerate(steps):
        count = np.searchsorted(dist[m, :n], grid, side="right")  # non-decreasing: a prefix is <= d
        out[m] = np.where(count > 0, coverage[m, np.maximum(count - 1, 0)] if n else 0.0, 0.0)
    return out


def area_under_distance(coverage: np.ndarray, alive: np.ndarray, pose: np.ndarray, start_pose: np.ndarray,
                        max_distance_m: float) -> np.ndarray:
    """f[M] the exact normalised area under :func:`coverage_vs_distance` over ``[0, max_distance_m]``.

    The step curve integrated exactly (no grid) and divided by ``max_distance_m``: each alive
    decision's coverage weighs the distance from its own cumulative distance to the next
    decision's (the last alive one's up to ``max_distance_m``), clipped to the range. In
    [0, 1] for a coverage; 0 for an episode with no alive decision.
    """
    if not max_distance_m > 0:
        raise ValueError(f"max_distance_m must be > 0, got {max_distance_m}")
    coverage = np.asarray(coverage, np.float64)
    mask = alive_mask(alive)
    dist = distance_driven(pose, alive, start_pose)
    steps = mask.sum(-1)
    nxt = np.concatenate([dist[:, 1:], np.full((len(dist), 1), np.inf)], axis=-1)
    rows = np.flatnonzero(steps > 0)
    nxt[rows, steps[rows] - 1] = np.inf  # the last alive decision's coverage holds to the end
    width = np.minimum(nxt, max_distance_m) - np.minimum(dist, max_distance_m)
    return np.where(mask, coverage * width, 0.0).sum(-1) / max_distance_m


# ---------------------------------------------------------------------------- SLAM
def ate(pose: np.ndarray, slam_pose: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """Absolute trajectory error of the filter's mean, without alignment.

    Both poses are in the same world frame (the filter starts at the true start pose), so no
    rigid alignment is fitted (unlike ``activeslam.slam.metrics.absolute_trajectory_error``).

    Returns:
      f[M] metres: ``sqrt(mean_t |slam_pose[t, :2] - pose[t, :2]|²)`` over the alive
      decisions; NaN for an episode with no alive decision. Headings are not scored.
    """
    pose = np.asarray(pose, np.float64)
    slam_pose = np.asarray(slam_pose, np.float64)
    if pose.shape != slam_pose.shape:
        raise ValueError(f"pose {pose.shape} and slam_pose {slam_pose.shape} differ")
    mask = alive_mask(alive)
    sq = np.sum((slam_pose[..., :2] - pose[..., :2]) ** 2, axis=-1)
    return np.sqrt(_masked_mean(sq, mask))


# ---------------------------------------------------------------------------- the table
def episode_table(records: dict, budget: int, success_coverage: float = 0.95) -> dict[str, np.ndarray]:
    """One row per episode of the metrics of a rollout.

    Args:
      records: the arrays named by :data:`RECORD_KEYS` (module docstring); extra keys ignored.
      budget: the decision budget of ``coverage_auc``.
      success_coverage: the coverage an episode must exceed to succeed.
    Returns:
      f[M] columns (float64; flags as 0/1):
        success: 1 if the maximum alive coverage is ``> success_coverage``.
        steps: the number of alive decisions.
        collision: 1 if any alive decision collided.
        coverage_final: the last alive coverage (0 with no alive decision).
        coverage_auc: :func:`area_under` of :func:`coverage_vs_decisions` over ``budget``.
        decisions_to_90, decisions_to_95: :func:`decisions_to` coverage 0.90 and 0.95 (NaN if never).
        distance: the total path length in metres (:func:`distance_driven`).
        ate: :func:`ate` in metres (NaN with no alive decision).
        map_accuracy_final: the last alive map accuracy (NaN with no alive decision).
        d_opt_mean, d_opt_median: the mean and median of D-opt over the alive decisions (NaN
          with none).
    """
    missing = [k for k in RECORD_KEYS if k not in records]
    if missing:
        raise KeyError(f"episode_table: records lack {missing}")
    mask = alive_mask(records["alive"])
    steps = mask.sum(-1)
    coverage = np.asarray(records["coverage"], np.float64)
    collision = np.asarray(records["collision"], bool)
    d_opt = np.asarray(records["d_opt"], np.float64)
    dist = distance_driven(records["pose"], mask, records["start_pose"])
    max_cov = np.where(mask, coverage, -np.inf).max(-1, initial=-np.inf)
    median = np.full(len(steps), np.nan)
    for m, n in enumerate(steps):
        if n:
            median[m] = np.median(d_opt[m, :n])
    return {
        "success": (max_cov > success_coverage).astype(np.float64),
        "steps": steps.astype(np.float64),
        "collision": (mask & collision).any(-1).astype(np.float64),
        "coverage_final": np.nan_to_num(_last_alive(coverage, mask), nan=0.0),
        "coverage_auc": area_under(coverage_vs_decisions(coverage, mask, budget)),
        "decisions_to_90": decisions_to(coverage, mask, 0.90),
        "decisions_to_95": decisions_to(coverage, mask, 0.95),
        "distance": dist[:, -1] if dist.shape[-1] else np.zeros(len(steps)),
        "ate": ate(records["pose"], records["slam_pose"], mask),
        "map_accuracy_final": _last_alive(records["map_accuracy"], mask),
        "d_opt_mean": _masked_mean(d_opt, mask),
        "d_opt_median": median,
    }


# ---------------------------------------------------------------------------- bootstrap
def _finite(x: np.ndarray, groups: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    x = np.asarray(x, np.float64).ravel()
    if groups is not None:
        groups = np.asarray(groups).ravel()
        if groups.shape != x.shape:
            raise ValueError(f"groups {groups.shape} must match the values {x.shape}")
    keep = ~np.isnan(x)
    return x[keep], (None if groups is None else groups[keep])


def _boot_means(x: np.ndarray, groups: np.ndarray | None, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """f[n_boot] the means of bootstrap resamples of the (NaN-free) values.

    Flat: ``len(x)`` values drawn with replacement. Hierarchical (``groups``): as many groups
    as there are drawn with replacement, then within each drawn group as many of its values
    as it holds drawn with replacement; the replicate is the mean of all values drawn.
    """
    n = len(x)
    out = np.empty(n_boot)
    if groups is None:
        chunk = max(1, _CHUNK // n)
        for b in range(0, n_boot, chunk):
            k = min(chunk, n_boot - b)
            out[b:b + k] = x[rng.integers(n, size=(k, n))].mean(-1)
        return out
    order = np.argsort(groups, kind="stable")
    x = x[order]
    _, start, size = np.unique(groups[order], return_index=True, return_counts=True)
    g, width = len(size), int(size.max())
    chunk = max(1, _CHUNK // (g * width))
    for b in range(0, n_boot, chunk):
        k = min(chunk, n_boot - b)
        pick = rng.integers(g, size=(k, g))
        n_pick = size[pick]
        within = np.floor(rng.random((k, g, width)) * n_pick[..., None]).astype(np.int64)
        used = np.arange(width) < n_pick[..., None]
        drawn = np.where(used, x[start[pick][..., None] + within], 0.0)
        out[b:b + k] = drawn.sum((1, 2)) / n_pick.sum(-1)
    return out


def mean_ci(x: np.ndarray, n_boot: int = 2000, seed: int = 0,
            groups: np.ndarray | None = None) -> tuple[float, float, float]:
    """The mean and its 95 % percentile-bootstrap interval, NaN values ignored.

    Args:
      x: f[M] one value per episode (NaN: no value, dropped with its group label).
      n_boot: bootstrap replicates.
      seed: seed of ``np.random.default_rng``: the same inputs and seed give the same interval.
      groups: int[M] a cluster label per episode (e.g. the map index), or None. With it the
        bootstrap is hierarchical: groups are resampled with replacement first, then the
        episodes within each drawn group; the interval then reflects the spread between
        groups, not only between episodes.
    Returns:
      (mean, lo, hi): the mean of the non-NaN values and the 2.5 % and 97.5 % percentiles of
      the bootstrap means; all NaN when no value is left.
    """
    x, groups = _finite(x, groups)
    if len(x) == 0:
        return float("nan"), float("nan"), float("nan")
    means = _boot_means(x, groups, n_boot, np.random.default_rng(seed))
    return (float(x.mean()), *interval(means))


def diff_replicates(x: np.ndarray, y: np.ndarray, n_boot: int = 2000, seed: int = 0, groups=None,
                    paired: bool = True) -> tuple[float, np.ndarray]:
    """The difference of means ``mean(x) - mean(y)`` and its bootstrap replicates f[n_boot].

    The resampling of :func:`diff_ci` (its arguments), exposed so that an interval at another
    level (:func:`interval`) and a p-value (:func:`p_value`) come from the same replicates.
    ``(nan, [])`` when a side has no value.
    """
    if paired:
        x, y = np.asarray(x, np.float64).ravel(), np.asarray(y, np.float64).ravel()
        if x.shape != y.shape:
            raise ValueError(f"paired x {x.shape} and y {y.shape} must match")
        d, g = _finite(x - y, groups)
        if len(d) == 0:
            return float("nan"), np.empty(0)
        return float(d.mean()), _boot_means(d, g, n_boot, np.random.default_rng(seed))
    gx, gy = groups if isinstance(groups, tuple) else (groups, groups)
    x, gx = _finite(x, gx)
    y, gy = _finite(y, gy)
    if len(x) == 0 or len(y) == 0:
        return float("nan"), np.empty(0)
    rng = np.random.default_rng(seed)
    return float(x.mean() - y.mean()), _boot_means(x, gx, n_boot, rng) - _boot_means(y, gy, n_boot, rng)


def diff_ci(x: np.ndarray, y: np.ndarray, n_boot: int = 2000, seed: int = 0, groups=None,
            paired: bool = True) -> tuple[float, float, float]:
    """The difference of means ``mean(x) - mean(y)`` and its 95 % percentile-bootstrap interval.

    Args:
      x, y: f[M] values per episode (NaN ignored).
      n_boot, seed: as :func:`mean_ci`.
      groups: as :func:`mean_ci`; unpaired, either one int[M] for both (equal lengths) or a
        pair ``(groups_x, groups_y)``.
      paired: x and y score the same episodes (the same map and start, under common random
        numbers): the per-episode differences ``x - y`` are resampled (:func:`mean_ci`), a
        pair dropped when either value is NaN. Unpaired: x and y are resampled independently
        (each as :func:`mean_ci`, from one generator) and the replicate is the difference of
        their means.
    Returns:
      (diff, lo, hi); identical paired inputs give exactly (0, 0, 0). All NaN when a side has
      no value.
    """
    d, reps = diff_replicates(x, y, n_boot, seed, groups, paired)
    if len(reps) == 0:
        return float("nan"), float("nan"), float("nan")
    return (d, *interval(reps))


def interval(replicates: np.ndarray, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The two-sided percentile interval of bootstrap replicates at ``confidence``
    (NaN, NaN when there are none)."""
    if len(replicates) == 0:
        return float("nan"), float("nan")
    tail = 100 * (1 - confidence) / 2
    lo, hi = np.percentile(replicates, [tail, 100 - tail])
    return float(lo), float(hi)


def p_value(replicates: np.ndarray) -> float:
    """Two-sided bootstrap p-value of "the effect is zero": twice the smaller share of replicates
    at or beyond zero on either side, at most 1 (1 when there are none, or all are zero).

    It agrees with :func:`interval`: the interval at confidence ``1 - a`` excludes zero when
    ``p_value < a`` (up to the percentiles' interpolation between two replicates).
    """
    r = np.asarray(replicates, np.float64)
    if len(r) == 0:
        return 1.0
    return float(min(1.0, 2 * min((r <= 0).mean(), (r >= 0).mean())))


def holm(claims: list[dict], alpha: float = 1 - CONFIDENCE) -> list[dict]:
    """Verdicts of several claims at once, Holm-corrected (family-wise error ``alpha``).

    Args:
      claims: each ``{"replicates": f[B] bootstrap replicates of the effect, "direction": +1
        (claims it positive) or -1}``; other keys are kept.
      alpha: the family-wise error rate (0.05: 95 % intervals for a single claim).
    Returns:
      copies of the claims, in their order, each with ``p`` (:func:`p_value`), ``rank`` (1 =
      smallest p), ``confidence`` ``1 - alpha / (m - rank + 1)`` (Holm's level for its rank),
      ``lo``, ``hi`` (the interval at that confidence), ``p_holm`` (Holm's adjusted p-value) and
      ``verdict``: :func:`verdict` of that interval when every claim ranked before it excluded
      zero too (Holm's step-down), else "inconclusive". ``p_holm <= alpha`` exactly when the
      verdict is not "inconclusive" (up to the interpolation noted in :func:`p_value`).
    """
    m = len(claims)
    out = [dict(c) for c in claims]
    for c in out:
        c["p"] = p_value(c["replicates"])
    order = sorted(range(m), key=lambda i: out[i]["p"])
    running, open_ = 0.0, True
    for rank, i in enumerate(order, start=1):
        c = out[i]
        c["rank"] = rank
        c["confidence"] = 1 - alpha / (m - rank + 1)
        c["lo"], c["hi"] = interval(c["replicates"], c["confidence"])
        running = max(running, min(1.0, (m - rank + 1) * c["p"]))
        c["p_holm"] = running
        v = verdict(c["lo"], c["hi"], c["direction"])
        open_ = open_ and v != "inconclusive"
        c["verdict"] = v if open_ else "inconclusive"
    return out


def verdict(lo: float, hi: float, direction: int = +1) -> str:
    """Whether an interval supports a claimed sign of an effect.

    Args:
      lo, hi: the interval (e.g. of :func:`diff_ci`).
      direction: +1 claims the effect is positive, -1 negative.
    Returns:
      "held" when the interval excludes zero on the claimed side (``lo > 0`` for +1,
      ``hi < 0`` for -1), "not held" when it excludes zero on the other side, else
      "inconclusive" (zero inside or on the boundary, or a NaN bound).
    """
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction}")
    lo, hi = (lo, hi) if direction == 1 else (-hi, -lo)
    if lo > 0:
        return "held"
    if hi < 0:
        return "not held"
    return "inconclusive"
