"""Figures: the paper's Figs. 3-7 (``figures``, ``training``), maps with trajectories
(``maps``), and the one helper that writes a figure to disk (:func:`save_figure`).

Figures are built on Matplotlib's object API (no pyplot state), so they draw in any thread
and in notebooks alike; world rendering (the map, the robot, its scan) is
:mod:`activeslam.world.viewer`'s.
"""

from __future__ import annotations

import os

from matplotlib.figure import Figure


def save_figure(fig: Figure, path: str, dpi: int = 150) -> str:
    """Write ``fig`` to ``path`` (format from the suffix, folders made, tight bounding box);
    returns the path."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path
