"""The filter on the real CARMEN logs (Radish): ATE over odometry-corruption seeds.

For each log of ``LOGS`` present in ``log_dir`` (``NAME-corrected.log.gz``), the odometry is
corrupted by ``CORRUPTION`` (5 % translational, 5 % rotational noise and a 0.02 rad/m yaw
bias) under each noise seed, and the filter (``particles`` particles, 0.05 m cells, the
offline runner's defaults: :func:`activeslam.slam.host.params_for_log`) runs over it. A row
per log gives the median and worst ATE (SE(2)-aligned RMSE, m) over the seeds, each seed's
ATE, the median ATE of dead reckoning and the median throughput.

Example::

    from activeslam.bench.real_logs import real_log_table, markdown
    rows = real_log_table("/work/shared/data/carmen")
    print(markdown(rows))
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

LOGS = ("intel", "aces", "csail", "freiburg-079")
"""The logs, in table order (file ``NAME-corrected.log.gz``)."""

CORRUPTION = (0.05, 0.05, 0.02)
"""Odometry corruption of every run (``activeslam.slam.offline.corrupt_odometry``)."""


def log_path(log_dir, name: str) -> Path:
    """The file of log ``name`` in ``log_dir``."""
    return Path(log_dir) / f"{name}-corrected.log.gz"


def real_log_table(
    log_dir,
    seeds=(0, 1, 2, 3, 4),
    particles: int = 5,
    *,
    logs=LOGS,
    corruption=CORRUPTION,
    filter_seed: int = 0,
    usable_range: float | None = None,
    proposal: str = "mode",
    on_run=None,
) -> list[dict]:
    """Run the filter over every present log under every noise seed.

    Args:
      log_dir: folder of the ``NAME-corrected.log.gz`` files; absent logs are skipped.
      seeds: the odometry-corruption seeds.
      particles: particles of the filter.
      logs: which logs (names), in row order.
      corruption: the odometry noise (``corrupt_odometry``).
      filter_seed: the filter's own PRNG seed (the same for every run).
      usable_range: the longest reading used (m); None: the offline runner's default
        (``activeslam.slam.host.LOG_USABLE_RANGE``).
      proposal: ``SLAMConfig.proposal`` (``"mode"``: gmapping's ROS node).
      on_run: optional ``f(name, seed, summary)`` called after each run (progress).
    Returns:
      one dict per present log: ``log``, ``scans``, ``beams``, ``seeds``, ``ate`` (per seed,
      m), ``median_ate``, ``worst_ate``, ``dead_reckoning`` (median dead-reckoning ATE),
      ``scans_per_s`` (median), ``resamples`` (per seed), ``nan`` (whether any run's
      trajectory or ATE was not finite).
    """
    from activeslam.slam.host import LOG_USABLE_RANGE
    from activeslam.slam.offline import run_carmen_log
    from activeslam.slam.types import SLAMConfig

    config = SLAMConfig(n_particles=particles, proposal=proposal)
    usable_range = LOG_USABLE_RANGE if usable_range is None else float(usable_range)
    rows = []
    for name in logs:
        path = log_path(log_dir, name)
        if not path.exists():
            continue
        ate, dead, speed, resamples, nan, scans, beams = [], [], [], [], False, 0, 0
        for s in seeds:
            summary, result, _ = run_carmen_log(
                path, None, config=config, odom_noise=corruption, noise_seed=int(s), seed=filter_seed,
                usable_range=usable_range, return_result=True,
            )
            a = float(summary["ate_filter"]["rmse"])
            nan = nan or not math.isfinite(a) or not np.isfinite(result.mu).all()
            ate.append(a)
            dead.append(float(summary["ate_dead_reckoning"]["rmse"]))
            speed.append(float(summary["scans_per_s"]))
            resamples.append(int(summary["resamples"]))
            scans, beams = summary["scans"], summary["beams"]
            if on_run is not None:
                on_run(name, s, summary)
        finite = [a for a in ate if math.isfinite(a)]
        rows.append(
            {
                "log": name,
                "scans": scans,
                "beams": beams,
                "particles": particles,
                "seeds": [int(s) for s in seeds],
                "ate": ate,
                "median_ate": float(np.median(ate)) if not nan else float(np.median(finite or [math.nan])),
                "worst_ate": float(max(ate)) if not nan else math.nan,
                "dead_reckoning": float(np.median(dead)),
                "scans_per_s": float(np.median(speed)),
                "resamples": resamples,
                "nan": bool(nan),
            }
        )
    return rows


def bias_split(corruption=CORRUPTION) -> dict:
    """The corruption split into its parts: ``{"both": (t, r, b), "noise only": (t, r, 0),
    "bias only": (0, 0, b)}`` (the runs of :func:`bias_markdown`'s columns)."""
    t, r, b = (float(c) for c in corruption)
    return {"both": (t, r, b), "noise only": (t, r, 0.0), "bias only": (0.0, 0.0, b)}


def bias_markdown(tables: dict) -> str:
    """A markdown table of the median (worst) ATE per log under each part of the corruption.

    Args:
      tables: column name -> ``real_log_table`` rows (``bias_split``'s keys, in that order),
        the same logs in each.
    """
    names = list(tables)
    lines = ["| log | " + " | ".join(f"{n}: median (worst) ATE" for n in names) + " |",
             "|---|" + "---:|" * len(names)]
    for k, row in enumerate(next(iter(tables.values()))):
        cells = []
        for n in names:
            r = tables[n][k]
            if r["log"] != row["log"]:
                raise ValueError(f"the tables must list the same logs in the same order: {r['log']} vs {row['log']}")
            flag = " (NaN)" if r["nan"] else ""
            cells.append(f"{r['median_ate']:.3f} m ({r['worst_ate']:.3f} m){flag}")
        lines.append(f"| {row['log']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown(rows: list[dict]) -> str:
    """A markdown table of ``real_log_table``'s rows: log | scans | median ATE | worst ATE |
    dead reckoning | scans/s (ATE in metres; a run with NaN is flagged)."""
    lines = [
        "| log | scans | median ATE | worst ATE | dead reckoning | scans/s |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        flag = " (NaN)" if r["nan"] else ""
        lines.append(
            f"| {r['log']} | {r['scans']} | {r['median_ate']:.3f} m{flag} | {r['worst_ate']:.3f} m | "
            f"{r['dead_reckoning']:.2f} m | {r['scans_per_s']:.0f} |"
        )
    return "\n".join(lines)
