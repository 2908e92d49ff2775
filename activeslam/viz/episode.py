"""One recorded greedy episode as an animated GIF: the world beside the filter's belief.

Each frame has two panels at one decision of an :class:`activeslam.evaluation.EpisodeRecord`:

* **true map**: the ground-truth occupancy with the covered cells (green), the true
  trajectory so far, the robot and its scan (:func:`activeslam.world.viewer.plot_world`);
* **SLAM**: the grid of the particle of highest weight (occupied as the scan matcher sees it:
  ``hits > occ_threshold * visits``; unknown grey; ``activeslam.world.io.ros_image``'s
  colours), every particle's pose (the best one ringed), the filter's mean trajectory (Eq. 13)
  with its resamplings (stars, the loop closures of Fig. 7) and the 95 % ellipse of the xy
  block of its Σ (Eq. 14; chi² 5.991 for 2 degrees of freedom), drawn at ``ellipse_scale``
  times its true size (a few centimetres at 0.05 m cells).

Both panels show the true map's extent, so the two pictures line up. Frames are drawn off
screen on one Agg figure (no pyplot state) and written by Pillow::

    from activeslam.evaluation import record_episode
    from activeslam.runs.checkpoints import load_policy

    record = record_episode(load_policy("runs/d3qn"), "env1", every=2)
    save_episode_gif(record, "episode.gif", fps=10)
"""

from __future__ import annotations

import os
from typing import Any, Iterable, Iterator

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from activeslam.viz.figures import CHI2_2DOF_95, covariance_ellipse
from activeslam.world.io import ros_image
from activeslam.world.viewer import plot_world

DEFAULT_EVERY = 2  # decisions per frame: 251 frames for a 500-decision episode
DEFAULT_FPS = 10.0
PANEL_PX = 400  # width of one panel in pixels
_DPI = 100
_TITLE_PX = 56  # room for the titles and the axis labels under the square-ish maps
PARTICLE_RGB = (0.85, 0.05, 0.05)
ESTIMATE_RGB = (0.1, 0.3, 0.9)
ELLIPSE_RGB = (0.95, 0.75, 0.0)


def frame_size(record: Any, panel_px: int = PANEL_PX) -> tuple[int, int]:
    """(height, width) in pixels of every frame of ``record``: two panels ``panel_px`` wide,
    their height following the map's aspect (between 1:2 and 2:1)."""
    h, w = record.grid.shape
    aspect = min(max(h / w, 0.5), 2.0)
    return int(round(panel_px * aspect)) + _TITLE_PX, 2 * panel_px


def draw_frame(axes: tuple[Any, Any], record: Any, i: int, ellipse_scale: float = 1.0) -> None:
    """Draw frame ``i`` (decision ``record.frame_steps[i]``) into two Matplotlib Axes."""
    t = int(record.frame_steps[i])
    left, right = axes
    grid = record.grid
    plot_world(left, grid, pose=record.pose[t], ranges=record.ranges[t], beam_angles=record.beam_angles,
               trajectory=record.pose[: t + 1], swept=record.swept[i], max_range=record.max_range)
    left.set_title(f"{record.agent} (seed {record.train_seed}): decision {t}/{record.steps}, coverage "
                   f"{100 * record.coverage[t]:.0f} %", fontsize=9)

    h, w = record.known.shape[1:]
    x0, y0 = record.slam_origin
    res = record.slam_resolution
    right.imshow(ros_image(record.occupied[i], record.known[i]), cmap="gray", vmin=0, vmax=255,
                 extent=(x0, x0 + w * res, y0, y0 + h * res), interpolation="nearest", zorder=0)
    est = record.slam_pose[: t + 1]
    right.plot(est[:, 0], est[:, 1], color=ESTIMATE_RGB, lw=1.2, zorder=2)
    done = record.resampled[:t]
    if done.any():
        right.scatter(est[1:][done, 0], est[1:][done, 1], marker="*", s=40, color="black", zorder=3)
    right.add_patch(covariance_ellipse(record.slam_pose[t], record.sigma[t][:2, :2], CHI2_2DOF_95, ellipse_scale,
                                       facecolor=(*ELLIPSE_RGB, 0.35), edgecolor=ELLIPSE_RGB, lw=1.2, zorder=4))
    particles = record.particles[t]
    right.scatter(particles[:, 0], particles[:, 1], s=6, color=PARTICLE_RGB, zorder=5, linewidths=0)
    best = particles[record.best[t]]
    right.scatter([best[0]], [best[1]], s=40, facecolor="none", edgecolor=PARTICLE_RGB, linewidths=1.0, zorder=6)
    xmin, xmax, ymin, ymax = grid.extent
    right.set_xlim(xmin, xmax)
    right.set_ylim(ymin, ymax)
    right.set_aspect("equal")
    right.set_xlabel("x (m)")
    scale = "" if ellipse_scale == 1 else f" x{ellipse_scale:g}"
    right.set_title(f"SLAM: particle {record.best[t]}'s map, 95 % ellipse{scale}, resamplings: {int(done.sum())}",
                    fontsize=9)
    for ax in axes:
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)


def episode_frames(record: Any, panel_px: int = PANEL_PX, ellipse_scale: float = 1.0) -> Iterator[np.ndarray]:
    """Every frame of ``record`` as ``uint8[H, W, 3]`` RGB (:func:`frame_size`), in order."""
    hp, wp = frame_size(record, panel_px)
    fig = Figure(figsize=(wp / _DPI, hp / _DPI), dpi=_DPI)
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.06, right=0.99, bottom=32 / hp, top=1 - 22 / hp, wspace=0.12)
    # The axes (limits, ticks, labels) are those of every frame: draw them once, then only
    # what changes on top (blitting; laying out the ticks costs more than the frame itself).
    draw_frame(axes, record, 0, ellipse_scale)
    _remove_content(axes)
    titles = [ax.title.get_text() for ax in axes]
    for ax in axes:
        ax.set_title("")
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    for ax, title in zip(axes, titles):
        ax.set_title(title, fontsize=9)
    for i in range(len(record.frame_steps)):
        canvas.restore_region(background)
        draw_frame(axes, record, i, ellipse_scale)
        for ax in axes:
            for artist in sorted(_content(ax), key=lambda a: a.get_zorder()):
                ax.draw_artist(artist)
            for artist in [*ax.spines.values(), ax.title]:
                ax.draw_artist(artist)
        _remove_content(axes)
        rgba = np.asarray(canvas.buffer_rgba())
        if rgba.shape[:2] != (hp, wp):  # figsize * dpi is rounded by Agg: never by more than a pixel
            raise RuntimeError(f"Agg drew {rgba.shape[:2]}, expected {(hp, wp)}")
        yield np.array(rgba[..., :3], dtype=np.uint8)


def _content(ax: Any) -> list:
    return [*ax.images, *ax.lines, *ax.collections, *ax.patches]


def _remove_content(axes: Iterable[Any]) -> None:
    for ax in axes:
        for artist in _content(ax):
            artist.remove()


def save_gif(frames: Iterable[np.ndarray], path: str, fps: float = DEFAULT_FPS) -> str:
    """Write RGB frames ``uint8[H, W, 3]`` as a looping GIF (folders made, written atomically);
    returns the path. Each frame gets its own 256-colour palette."""
    images = [Image.fromarray(f).quantize(256) for f in frames]
    if not images:
        raise ValueError("no frames to write")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = f"{path}.tmp.{os.getpid()}"
    # GIF durations are whole centiseconds (Pillow takes milliseconds).
    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=max(20, round(1000 / fps)),
                   loop=0)
    os.replace(tmp, path)
    return path


def save_episode_gif(record: Any, path: str, fps: float = DEFAULT_FPS, panel_px: int = PANEL_PX,
                     ellipse_scale: float = 1.0) -> str:
    """The animation of ``record`` (an :class:`activeslam.evaluation.EpisodeRecord`) as a GIF."""
    return save_gif(episode_frames(record, panel_px, ellipse_scale), path, fps)
