"""Maps with trajectories: a SLAM grid with the filter's mean path, the logged (aligned) and
dead-reckoned ones, and the resampling steps (the loop closures of the paper's Fig. 7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from activeslam.slam.io import slam_map_image
from activeslam.slam.metrics import align_se2, apply_se2
from activeslam.viz import save_figure
from activeslam.world.io import PGM_OCCUPIED


def plot_map_and_trajectory(
    png_path: str | Path,
    counts: np.ndarray,
    origin,
    resolution: float,
    estimate: np.ndarray,
    reference: np.ndarray | None = None,
    dead_reckoning: np.ndarray | None = None,
    resampled: np.ndarray | None = None,
    title: str = "",
    occ_threshold: float = 0.1,
) -> Path:
    """A PNG of the map with the estimated (and reference / dead-reckoned) trajectory.

    Resampling steps are marked with stars (the loop closures of the paper's Fig. 7).
    Trajectories are f[T, 3]; ``reference`` is drawn after aligning it to the estimate.
    """
    img = slam_map_image(counts, occ_threshold)
    h, w = img.shape
    extent = (origin[0], origin[0] + w * resolution, origin[1], origin[1] + h * resolution)
    fig = Figure(figsize=(8, 8 * h / max(w, 1) + 0.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.imshow(img, cmap="gray", vmin=0, vmax=255, extent=extent, interpolation="nearest")
    est = np.asarray(estimate)
    if reference is not None:
        phi, t = align_se2(np.asarray(reference), est)
        ref = apply_se2(phi, t, np.asarray(reference))
        ax.plot(ref[:, 0], ref[:, 1], "-", color="tab:green", lw=1.0, label="logged (aligned)")
    if dead_reckoning is not None:
        dr = np.asarray(dead_reckoning)
        ax.plot(dr[:, 0], dr[:, 1], "-", color="tab:orange", lw=0.8, alpha=0.7, label="dead reckoning", scalex=False, scaley=False)
    ax.plot(est[:, 0], est[:, 1], "-", color="tab:blue", lw=1.0, label="filter mean")
    ax.plot(est[0, 0], est[0, 1], "o", color="tab:blue", ms=6)
    if resampled is not None and np.any(resampled):
        r = np.asarray(resampled, bool)
        ax.plot(est[r, 0], est[r, 1], "*", color="tab:red", ms=6, label="resampling")
    # Frame the walls and the trajectory, not the empty margin of the grid.
    occ = np.flipud(img == PGM_OCCUPIED)
    ii, jj = np.nonzero(occ)
    xs = np.concatenate([origin[0] + (jj + 0.5) * resolution, est[:, 0]])
    ys = np.concatenate([origin[1] + (ii + 0.5) * resolution, est[:, 1]])
    pad = 20 * resolution
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(ys.min() - pad, ys.max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    return Path(save_figure(fig, str(png_path), dpi=120))
