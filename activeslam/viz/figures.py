"""The paper's evaluation figures from an :func:`activeslam.evaluation.evaluate_workdirs` results dict.

* :func:`fig6_dopt` (Fig. 6): D-opt of the filter's Σ along the episode's steps, one colour
  per agent: the mean over the episodes alive at each step (bold), its 95 % confidence
  band (shaded) and, faintly, the individual episodes of the lowest seed.
* :func:`fig7_trajectory` (Fig. 7): the occupancy map with the start (red circle), the
  trajectory (red arrows every few steps), the resampling events (black stars: the loop
  closures) and the filter's 2-D position uncertainty (yellow 95 % ellipses of the xy block
  of Σ, centred on the filter's mean) every ``ellipse_every`` steps.
* :func:`fig6_grid` and :func:`fig7_grid`: the paper's layouts, one panel per map (and, for
  Fig. 7, one row per agent).

We draw the ground-truth occupancy map (``activeslam.world.io.load_map``), not the map the
filter built (the paper's Fig. 7): the results keep the filter's poses and Σ, not its grids.
The ellipses are drawn at their true size unless ``ellipse_scale`` magnifies them (the legend
then says so): at 0.05 m cells the filter's xy standard deviations are typically a few
centimetres.

Nothing touches pyplot's global state: every figure is a bare
:class:`matplotlib.figure.Figure` on an Agg canvas (thread-safe, no window, no leak).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse

from activeslam.viz import save_figure  # noqa: F401  (re-exported: figures.save_figure)
from activeslam.world.io import load_map
from activeslam.world.viewer import plot_world

CHI2_2DOF_95 = 5.991464547107979  # 95 % quantile of chi^2 with 2 degrees of freedom
# One colour per agent, in order (the paper: D3QN red, D3QN‡ blue).
AGENT_COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")
TRAJECTORY_RGB = (0.85, 0.05, 0.05)
ELLIPSE_RGB = (1.0, 0.85, 0.0)


def _new_axes(ax: Any, figsize: tuple[float, float]) -> tuple[Figure, Any]:
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, dpi=100)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def _map_entry(results: dict, map_name: str) -> dict:
    maps = results.get("maps", {})
    if map_name not in maps:
        raise KeyError(f"no results for map {map_name!r}; the results hold {sorted(maps)}")
    return maps[map_name]


def _as_float(values: list) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], np.float64)


def first_seed_curves(agent_entry: dict) -> list[list]:
    """D-opt per step of every evaluation episode of an agent's lowest seed (the episodes its
    ``trajectories`` hold), from an evaluation results' agent entry."""
    pe = agent_entry.get("per_episode")
    if not pe or not pe["seed"]:
        return []
    return pe["d_opt"][int(np.argmin(pe["seed"]))]


def fig6_dopt(
    results: dict,
    map_name: str,
    ax: Any = None,
    agents: list[str] | None = None,
    log: bool = True,
    background: bool = True,
    title: str | None = None,
) -> Figure:
    """Fig. 6: the evolution of D-opt along the episode's steps, per agent, on one map.

    Args:
      results: the dict of :func:`activeslam.evaluation.evaluate_workdirs` (or its JSON).
      map_name: a key of ``results["maps"]``.
      ax: draw into this Axes (default: a new Figure).
      agents: the agents to draw, in colour order (default: all of the map's).
      log: log-scaled y axis (D-opt spans decades).
      background: also draw the lowest seed's individual episodes, faintly.
      title: the Axes title (default: the map's name).

    Returns:
      the Figure.
    """
    entry = _map_entry(results, map_name)
    fig, ax = _new_axes(ax, (6.4, 4.0))
    names = agents if agents is not None else list(entry["agents"])
    for k, name in enumerate(names):
        a = entry["agents"][name]
        colour = AGENT_COLOURS[k % len(AGENT_COLOURS)]
        mean = _as_float(a["per_step"]["d_opt"]["mean"])
        ci = _as_float(a["per_step"]["d_opt"]["ci95"])
        steps = np.arange(1, mean.size + 1)
        if background:
            curves = first_seed_curves(a)
            alpha = min(0.1, 3.0 / max(len(curves), 1))  # 50 curves stay a haze behind the mean
            for curve in curves:
                c = _as_float(curve)
                ax.plot(np.arange(1, c.size + 1), c, color=colour, alpha=alpha, lw=0.6, zorder=1)
        low, high = mean - ci, mean + ci
        if log:  # a band reaching below zero is cut at the smallest positive value drawn
            floor = np.nanmin(np.where(mean > 0, mean, np.nan)) if np.any(mean > 0) else 1e-12
            low = np.maximum(low, 0.5 * floor)
        ax.fill_between(steps, low, high, color=colour, alpha=0.25, lw=0, zorder=2)
        ax.plot(steps, mean, color=colour, lw=2.0, zorder=3, label=f"{name} (n = {a['per_step']['n'][0]})")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("D-opt of Σ (mean, 95 % CI)")
    ax.set_title(title if title is not None else str(map_name))
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig


def covariance_ellipse(center: np.ndarray, sigma_xy: np.ndarray, quantile: float = CHI2_2DOF_95,
                       scale: float = 1.0, **kw: Any) -> Ellipse:
    """The ``quantile`` confidence ellipse of a 2-D Gaussian as a Matplotlib patch.

    Args:
      center: (x, y) in metres.
      sigma_xy: f[2, 2] covariance (m²), or its upper triangle ``(sxx, sxy, syy)``.
      quantile: chi² value (default: 95 % with 2 degrees of freedom).
      scale: extra magnification of the axes (1 = true size).
    """
    s = np.asarray(sigma_xy, np.float64)
    if s.shape == (3,):
        s = np.array([[s[0], s[1]], [s[1], s[2]]])
    lam, vec = np.linalg.eigh(0.5 * (s + s.T))
    lam = np.maximum(lam, 0.0)
    width, height = 2 * scale * np.sqrt(quantile * lam[::-1])
    angle = np.degrees(np.arctan2(vec[1, 1], vec[0, 1]))  # the major axis (largest eigenvalue)
    return Ellipse(tuple(np.asarray(center, float)[:2]), width, height, angle=angle, **kw)


def fig7_trajectory(
    results: dict,
    map_name: str,
    agent: str,
    ax: Any = None,
    episode: int = 0,
    arrow_every: int = 5,
    ellipse_every: int = 20,
    ellipse_scale: float = 1.0,
    title: str | None = None,
) -> Figure:
    """Fig. 7: one greedy episode on the map, with start, trajectory, loop closures and Σ.

    Args:
      results: the dict of :func:`activeslam.evaluation.evaluate_workdirs`; the episode must
        be among its ``trajectories`` (``keep_trajectories``).
      map_name: a key of ``results["maps"]`` (a built-in name or a map file, loaded again).
      agent: an agent label of that map.
      ax: draw into this Axes (default: a new Figure).
      episode: index into the agent's kept trajectories.
      arrow_every: one arrow per this many steps, along the true trajectory.
      ellipse_every: one ellipse per this many steps, at the filter's mean pose.
      ellipse_scale: magnification of the ellipses (1 = the true 95 % region).
      title: the Axes title (default: map, agent, seed, steps).

    Returns:
      the Figure.
    """
    entry = _map_entry(results, map_name)
    if agent not in entry["agents"]:
        raise KeyError(f"no agent {agent!r} on map {map_name!r}; there are {sorted(entry['agents'])}")
    kept = entry["agents"][agent]["trajectories"]
    if not 0 <= episode < len(kept):
        raise IndexError(f"{agent} on {map_name} kept {len(kept)} trajectories, asked for episode {episode}")
    traj = kept[episode]
    grid = load_map(traj.get("map", map_name))
    fig, ax = _new_axes(ax, (6.0, 6.0))
    plot_world(ax, grid)
    start = np.asarray(entry.get("start_pose", grid.start_pose), float)
    pose = np.concatenate([start[None, :3], np.asarray(traj["pose"], float).reshape(-1, 3)])
    slam = np.asarray(traj["slam_pose"], float).reshape(-1, 3)
    ax.plot(pose[:, 0], pose[:, 1], color=TRAJECTORY_RGB, lw=0.8, alpha=0.6, zorder=3)
    idx = np.arange(0, len(pose) - 1, max(1, arrow_every))
    if idx.size:
        d = pose[np.minimum(idx + max(1, arrow_every), len(pose) - 1), :2] - pose[idx, :2]
        moving = np.hypot(d[:, 0], d[:, 1]) > 1e-6
        ax.quiver(pose[idx[moving], 0], pose[idx[moving], 1], d[moving, 0], d[moving, 1], color=TRAJECTORY_RGB,
                  angles="xy", scale_units="xy", scale=1.0, width=0.004, zorder=4)
    sig = np.asarray(traj["sigma_xy"], float).reshape(-1, 3)
    for t in range(max(0, ellipse_every - 1), len(sig), max(1, ellipse_every)):
        ax.add_patch(covariance_ellipse(slam[t, :2], sig[t], scale=ellipse_scale, facecolor=(*ELLIPSE_RGB, 0.35),
                                        edgecolor=ELLIPSE_RGB, lw=1.2, zorder=5))
    res = np.asarray(traj["resampled"], bool)
    if res.any():
        ax.scatter(pose[1:][res, 0], pose[1:][res, 1], marker="*", s=140, color="black", zorder=7)
    ax.scatter([start[0]], [start[1]], s=90, facecolor="none", edgecolor="red", linewidths=2.0, zorder=8)
    handles = [
        Line2D([], [], marker="o", ls="", markerfacecolor="none", markeredgecolor="red", label="start"),
        Line2D([], [], color=TRAJECTORY_RGB, marker=">", label="trajectory"),
        Line2D([], [], marker="*", ls="", color="black", markersize=10, label=f"resampling ({int(res.sum())})"),
        Ellipse((0, 0), 1, 1, facecolor=(*ELLIPSE_RGB, 0.35), edgecolor=ELLIPSE_RGB,
                label="95 % xy" + (f" (× {ellipse_scale:g})" if ellipse_scale != 1 else "")),
    ]
    # Below the map, where it hides nothing.
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=4, fontsize=7, frameon=False,
              handlelength=1.5, columnspacing=1.0)
    ax.set_title(title if title is not None else
                 f"{map_name}: {agent}, seed {traj['seed']}, episode {traj['episode']} ({traj['steps']} steps)")
    return fig


def _grid(rows: int, cols: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(size[0] * cols, size[1] * rows), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, np.atleast_2d(np.asarray(fig.subplots(rows, cols, squeeze=False)))


def fig6_grid(results: dict, maps: list[str] | None = None, **kw: Any) -> Figure:
    """Fig. 6 for several maps side by side (default: every map of the results), one panel each.

    Keyword arguments go to :func:`fig6_dopt`.
    """
    maps = maps if maps is not None else list(results["maps"])
    fig, axes = _grid(1, len(maps), (5.0, 3.6))
    for ax, m in zip(axes[0], maps):
        fig6_dopt(results, m, ax=ax, **kw)
    return fig


def fig7_grid(results: dict, agents: list[str] | None = None, maps: list[str] | None = None, **kw: Any) -> Figure:
    """Fig. 7 as in the paper: one row per agent, one column per map (first kept episode).

    ``agents`` default: every agent evaluated on the first map. Keyword arguments go to
    :func:`fig7_trajectory`.
    """
    maps = maps if maps is not None else list(results["maps"])
    agents = agents if agents is not None else list(_map_entry(results, maps[0])["agents"])
    fig, axes = _grid(len(agents), len(maps), (4.2, 4.2))
    for i, agent in enumerate(agents):
        for j, m in enumerate(maps):
            fig7_trajectory(results, m, agent, ax=axes[i, j], **kw)
    return fig


def sweep_panels(x: list, panels: dict[str, list[tuple[float, float, float]]], *, xlabel: str, log_x: bool = False,
                 baselines: dict[str, dict[str, float]] | None = None) -> Figure:
    """One panel per measured quantity against a swept setting, mean and 95 % interval as error bars.

    Args:
      x: the settings (numbers, drawn on a log axis with ``log_x``, or names, drawn in order).
      panels: ``{panel title: [(mean, lo, hi) per setting]}``.
      xlabel: the settings' axis label.
      baselines: ``{panel title: {label: value}}`` drawn as horizontal lines (the control, the heuristic).
    """
    fig, axes = _grid(1, len(panels), (4.2, 3.4))
    pos = np.asarray(x, float) if log_x else np.arange(len(x))
    for ax, (title, values) in zip(axes[0], panels.items()):
        v = np.asarray(values, float).reshape(-1, 3)
        # A point estimate may sit outside its percentile interval (a skewed bootstrap): no negative bars.
        err = np.clip(np.stack([v[:, 0] - v[:, 1], v[:, 2] - v[:, 0]]), 0.0, None)
        ax.errorbar(pos, v[:, 0], yerr=np.where(np.isfinite(err), err, 0.0), fmt="o-", color=AGENT_COLOURS[1],
                    capsize=3, lw=1.2)
        for j, (label, value) in enumerate((baselines or {}).get(title, {}).items()):
            ax.axhline(value, color=AGENT_COLOURS[(j + 2) % len(AGENT_COLOURS)], ls="--", lw=1.0, label=label)
        if (baselines or {}).get(title):
            ax.legend(fontsize=7, frameon=False)
        if log_x:
            ax.set_xscale("log")
        else:
            ax.set_xticks(pos, [str(s) for s in x])
        ax.set_xlabel(xlabel)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    return fig
