"""Figures of training runs (paper Figs. 3-5), drawn from training workdirs.

* :func:`fig3_entropy_occurrence`: the occurrence of the filter's entropy along training
  episodes, as a heat-map of log counts (traditional vs uncertainty-based Q-learning).
* :func:`fig4_training_curves`: the return of every training episode (light) and its moving
  average (bold), mean over seeds, one colour per agent.
* :func:`fig5_retraining`: the return along DQN†'s retraining episodes in env2, beside the
  greedy test returns of the agents trained in env1 only.

Every function takes workdirs (see :mod:`activeslam.runs.experiment`) and returns a
:class:`matplotlib.figure.Figure` (no pyplot state).
"""

from __future__ import annotations

import csv
import os
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

COLOURS = {"dqn": "tab:blue", "ddqn": "tab:red", "d3qn": "tab:green", "DQN†": "tab:orange", "D3QN‡": "tab:purple",
           "ppo": "tab:brown"}


def read_episodes(workdir: str) -> dict[tuple[str, int], dict[str, np.ndarray]]:
    """``episodes.csv`` of a workdir: per ``(agent, seed)``, arrays ``return``, ``learn_return``,
    ``length``, ``collision`` in episode order."""
    out: dict[tuple[str, int], dict[str, list]] = {}
    with open(os.path.join(workdir, "episodes.csv"), newline="") as f:
        for row in csv.DictReader(f):
            d = out.setdefault((row["agent"], int(row["seed"])), {k: [] for k in ("return", "learn_return", "length", "collision")})
            for k in d:
                d[k].append(float(row[k]))
    return {k: {f: np.asarray(v) for f, v in d.items()} for k, d in out.items()}


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over up to ``window`` values (the first values average what exists)."""
    x = np.asarray(x, np.float64)
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(1, len(x) + 1)
    lo = np.maximum(0, i - window)
    return (c[i] - c[lo]) / (i - lo)


def _seed_matrix(runs: dict, agent: str, key: str = "return") -> np.ndarray:
    series = [v[key] for (a, _), v in sorted(runs.items()) if a == agent]
    n = min(len(s) for s in series)
    return np.stack([s[:n] for s in series])


def fig4_training_curves(workdirs: dict[str, str], window: int = 25, title: str = "",
                         baseline: tuple[str, float] | None = None) -> Figure:
    """Return per training episode for each ``label -> workdir`` (mean over seeds, light) and its
    ``window``-episode moving average (bold), with ±1 std over seeds shaded around the average;
    ``baseline`` = (label, return) draws a dashed horizontal reference line."""
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    for label, wd in workdirs.items():
        runs = read_episodes(wd)
        agents = list(dict.fromkeys(a for a, _ in runs))
        for agent in agents:  # a workdir of several agents (dqn,ddqn): one curve each
            name = label if len(agents) == 1 else agent
            m = _seed_matrix(runs, agent)
            colour = COLOURS.get(name, None)
            ep = np.arange(1, m.shape[1] + 1)
            ax.plot(ep, m.mean(0), color=colour, alpha=0.25, lw=0.8)
            smooth = np.stack([moving_average(r, window) for r in m])
            ax.plot(ep, smooth.mean(0), color=colour, lw=2, label=f"{name} ({m.shape[0]} seeds)")
            ax.fill_between(ep, smooth.mean(0) - smooth.std(0), smooth.mean(0) + smooth.std(0), color=colour, alpha=0.12)
    if baseline is not None:
        ax.axhline(baseline[1], color="0.3", ls="--", lw=1.2, label=f"{baseline[0]}: {baseline[1]:.1f}")
    ax.set_xlabel("training episode")
    ax.set_ylabel("return per episode (R_F)")
    ax.set_title(title or "Training curves in env1 (moving average over %d episodes)" % window)
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def fig5_retraining(retrain_workdir: str, baselines: dict[str, tuple[float, float]], window: int = 10,
                    label: str = "DQN†") -> Figure:
    """DQN†'s return along its retraining episodes (mean over seeds, moving average bold, ±1 std),
    beside ``baselines``: ``name -> (mean, std)`` greedy test returns in the same map."""
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    runs = read_episodes(retrain_workdir)
    agent = next(iter(runs))[0]
    m = _seed_matrix(runs, agent)
    ep = np.arange(1, m.shape[1] + 1)
    smooth = np.stack([moving_average(r, window) for r in m])
    colour = COLOURS.get(label)
    ax.plot(ep, m.mean(0), color=colour, alpha=0.3, lw=0.8)
    ax.plot(ep, smooth.mean(0), color=colour, lw=2, label=f"{label}: retraining in env2 ({m.shape[0]} seeds)")
    ax.fill_between(ep, smooth.mean(0) - smooth.std(0), smooth.mean(0) + smooth.std(0), color=colour, alpha=0.15)
    for name, (mean, std) in baselines.items():
        c = COLOURS.get(name)
        ax.axhline(mean, color=c, lw=1.5, ls="--", label=f"{name}: greedy test in env2")
        ax.axhspan(mean - std, mean + std, color=c, alpha=0.08)
    ax.set_xlabel("retraining episode")
    ax.set_ylabel("return per episode (R_F)")
    ax.set_title("Retraining DQN in env2")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def entropy_occurrence(episodes: Sequence[np.ndarray], bins: np.ndarray, group: int = 1) -> np.ndarray:
    """Counts ``[n_groups, len(bins) - 1]`` of per-step entropy values in ``bins``, episodes taken
    ``group`` at a time (in order)."""
    n_groups = len(episodes) // group
    counts = np.zeros((n_groups, len(bins) - 1))
    for g in range(n_groups):
        values = np.concatenate([np.asarray(e) for e in episodes[g * group : (g + 1) * group]])
        counts[g] = np.histogram(np.clip(values, bins[0], bins[-1]), bins)[0]
    return counts


def fig3_entropy_occurrence(traditional: Sequence[np.ndarray], uncertainty: Sequence[np.ndarray],
                            n_bins: int = 40, group: int = 1,
                            titles: tuple[str, str] = ("traditional (R_F)", "uncertainty-based (R_aug, entropy)")) -> Figure:
    """Two heat-maps of log(1 + occurrences) of the entropy per step along training episodes (one
    run each: per-episode arrays of the filter's entropy, e.g. from
    :func:`activeslam.runs.experiment.load_step_logs`); the same bins for both."""
    both = np.concatenate([np.concatenate([np.asarray(e) for e in s]) for s in (traditional, uncertainty)])
    lo, hi = np.percentile(both, [0.5, 99.5])
    bins = np.linspace(lo, hi, n_bins + 1)
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2, sharey=True)
    counts = [entropy_occurrence(s, bins, group) for s in (traditional, uncertainty)]
    vmax = max(np.log1p(c).max() for c in counts)
    for ax, c, title in zip(axes, counts, titles):
        im = ax.imshow(np.log1p(c).T, origin="lower", aspect="auto", cmap="viridis", vmin=0, vmax=vmax,
                       extent=(0, c.shape[0] * group, bins[0], bins[-1]))
        ax.set_title(title)
        ax.set_xlabel("training episode (env2)")
    axes[0].set_ylabel("entropy of Σ (nats)")
    fig.colorbar(im, ax=list(axes), label="log(1 + occurrences)")
    return fig


def read_chunks(workdir: str) -> dict[str, np.ndarray]:
    """``chunks.csv`` of a workdir as float columns (empty cells: NaN), with ``env_steps_per_run``
    (the column ``env_steps`` sums every run's) from ``config.json``'s seeds and agents."""
    import json

    with open(os.path.join(workdir, "chunks.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    out = {k: np.array([float(r[k]) if r[k] != "" else np.nan for r in rows]) for k in (rows[0] if rows else {})}
    with open(os.path.join(workdir, "config.json")) as f:
        cfg = json.load(f)
    n_runs = cfg["seeds"] * len(str(cfg["agent"]).split(","))
    if rows:
        out["env_steps_per_run"] = out["env_steps"] / n_runs
    return out


def learning_curves(workdirs: dict[str, str], title: str = "", baseline: tuple[str, float] | None = None) -> Figure:
    """Greedy success and return during training against env steps per run and wall-clock time, for
    each ``label -> workdir``: the mean over seeds of the one greedy episode per run and chunk
    (``--eval-every``), and the mean return of the chunk's training episodes (thin). ``baseline`` =
    (label, return) draws a dashed reference on the return panels."""
    fig = Figure(figsize=(10, 6))
    axes = fig.subplots(2, 2, sharex="col")
    for label, wd in workdirs.items():
        c = read_chunks(wd)
        if "chunk" not in c:
            continue
        colour = COLOURS.get(label, None)
        for col, x in enumerate((c["env_steps_per_run"], c["wall_s"])):
            sr = c["eval_success_rate"]
            keep = ~np.isnan(sr)
            axes[0, col].plot(x[keep], 100 * sr[keep], color=colour, lw=1.5, marker=".", label=label)
            axes[1, col].plot(x[keep], c["eval_return"][keep], color=colour, lw=1.5, marker=".", label=f"{label}, greedy")
            axes[1, col].plot(x, c["mean_return"], color=colour, lw=0.8, alpha=0.5, label=f"{label}, training episodes")
    for col, name in enumerate(("env steps per run", "wall-clock time (s)")):
        if baseline is not None:
            axes[1, col].axhline(baseline[1], color="0.3", ls="--", lw=1.2, label=f"{baseline[0]}: {baseline[1]:.1f}")
        axes[0, col].set_ylabel("greedy success (% of seeds)")
        axes[1, col].set_ylabel("return per episode (R_F)")
        axes[1, col].set_xlabel(name)
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylim(-5, 105)
    axes[0, 1].set_ylim(-5, 105)
    axes[1, 1].legend(loc="lower right", fontsize=7)
    fig.suptitle(title or "Learning curves: one greedy episode per run and chunk")
    fig.tight_layout()
    return fig
