"""Drawing the world: the occupancy map, the robot, its lidar beams, trajectory and coverage.

Two entry points share one drawing routine:

* :func:`plot_world` draws into a Matplotlib ``Axes`` you own (notebooks, figures), with
  world coordinates in metres on the axes;
* :func:`render_rgb` draws off-screen (Agg, no display needed) and returns the frame as
  ``uint8[H, W, 3]``; the map fills the whole frame, so a world point maps to a pixel
  by :func:`world_to_pixel` (what ``ActiveSLAMGymEnv.render`` returns, and what video
  recorders want).

Both follow the map conventions of :mod:`activeslam.world.maps`: row 0 of the occupancy
is the bottom of the map (the image is drawn with ``origin="lower"``) and ``origin`` is the
lower-left corner of cell ``[0, 0]``. Nothing here touches pyplot's global state: the
frame is a bare :class:`matplotlib.figure.Figure` on an Agg canvas, so rendering is
thread-safe, opens no window and leaks no figure.

Colours: occupied cells near-black, reachable free cells white, free cells the robot
can never reach light grey, swept (covered) cells light green, the trajectory blue, the
beams orange (their endpoints dots; no-return beams fainter, without a dot) and the robot
a red disc of the 0.2 m collision radius with a white heading line.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from activeslam.world.coverage import unpack_cells
from activeslam.world.maps import GridMap, MapData, MapError
from activeslam.world.sensors import beam_angles as lidar_beam_angles

ROBOT_RADIUS = 0.2  # m: the collision radius, drawn as the robot's body
DEFAULT_MAX_RANGE = 10.0  # m: beams at this range are no-returns (no endpoint dot)

# RGB in [0, 1].
OCCUPIED_RGB = (0.12, 0.12, 0.12)
FREE_RGB = (1.0, 1.0, 1.0)
UNREACHABLE_RGB = (0.86, 0.86, 0.86)
SWEPT_RGB = (0.72, 0.9, 0.72)
ROBOT_RGB = (0.85, 0.05, 0.05)
HEADING_RGB = (1.0, 1.0, 1.0)
BEAM_RGB = (1.0, 0.55, 0.0)
TRAJECTORY_RGB = (0.1, 0.3, 0.9)


def _grid_arrays(grid_or_map: GridMap | MapData) -> tuple[np.ndarray, np.ndarray, float, tuple[float, float]]:
    """(occupancy bool[H, W], reachable bool[H, W], resolution m, origin (x, y) m) on the host."""
    if isinstance(grid_or_map, GridMap):
        occ = grid_or_map.occupancy
        try:
            reach = grid_or_map.reachable()
        except MapError:  # a start in a wall: nothing is "unreachable" to show
            reach = ~occ
        return occ, reach, grid_or_map.resolution, grid_or_map.origin
    if isinstance(grid_or_map, MapData):
        occ = np.asarray(grid_or_map.occupancy, bool)
        if occ.ndim != 2:
            raise ValueError(f"draw one map at a time, got a batch of occupancy shape {occ.shape}")
        origin = np.asarray(grid_or_map.origin, float)
        return occ, np.asarray(grid_or_map.reachable, bool), float(grid_or_map.resolution), (origin[0], origin[1])
    raise TypeError(f"expected a GridMap or a MapData, got {type(grid_or_map).__name__}")


def _extent(occ: np.ndarray, resolution: float, origin: tuple[float, float]) -> tuple[float, float, float, float]:
    h, w = occ.shape
    return (origin[0], origin[0] + w * resolution, origin[1], origin[1] + h * resolution)


def map_image(grid_or_map: GridMap | MapData, swept: np.ndarray | None = None) -> np.ndarray:
    """f32[H, W, 3] RGB colours of the cells, row 0 = the map's bottom (draw with origin="lower").

    Args:
      grid_or_map: the map.
      swept: optional bool[H, W] covered cells, or ``EnvState.swept`` (uint8, packed), shaded
        green where free.
    """
    occ, reach, _, _ = _grid_arrays(grid_or_map)
    img = np.empty(occ.shape + (3,), np.float32)
    img[:] = UNREACHABLE_RGB
    img[reach] = FREE_RGB
    if swept is not None:
        swept = np.asarray(swept)
        if swept.dtype == np.uint8:  # EnvState.swept: packed eight cells to a byte
            swept = unpack_cells(swept, occ.shape[1])
        swept = swept.astype(bool)
        if swept.shape != occ.shape:
            raise ValueError(f"swept has shape {swept.shape}, the map {occ.shape}")
        img[swept & ~occ] = SWEPT_RGB
    img[occ] = OCCUPIED_RGB
    return img


def beam_endpoints(pose: np.ndarray, ranges: np.ndarray, beam_angles: np.ndarray | None = None) -> np.ndarray:
    """f64[n_beams, 2] world (x, y) of each beam's end, the sensor at the robot's centre.

    Args:
      pose: (x, y, theta) in metres and radians.
      ranges: f32[n_beams] ranges (m).
      beam_angles: f32[n_beams] angles relative to the heading (rad); default evenly over
        the front 180 degrees, right (-90 degrees) to left (+90), as in the paper's lidar.
    """
    x, y, theta = np.asarray(pose, float)[:3]
    ranges = np.asarray(ranges, float)
    if beam_angles is None:
        beam_angles = lidar_beam_angles(ranges.shape[0], xp=np)
    angles = theta + np.asarray(beam_angles, float)
    if angles.shape != ranges.shape:
        raise ValueError(f"{ranges.shape[0]} ranges but {angles.shape[0]} beam angles")
    return np.stack([x + ranges * np.cos(angles), y + ranges * np.sin(angles)], axis=-1)


def plot_world(
    ax: Any,
    grid_or_map: GridMap | MapData,
    pose: np.ndarray | None = None,
    ranges: np.ndarray | None = None,
    beam_angles: np.ndarray | None = None,
    trajectory: np.ndarray | None = None,
    swept: np.ndarray | None = None,
    max_range: float = DEFAULT_MAX_RANGE,
    title: str | None = None,
) -> Any:
    """Draw the map and, optionally, the robot, its scan, its path and the covered cells.

    Args:
      ax: a Matplotlib Axes (e.g. from ``plt.subplots()`` in a notebook).
      grid_or_map: a GridMap or a single (unbatched) MapData.
      pose: (x, y, theta) true pose (m, rad): the robot, a disc of the 0.2 m collision
        radius with a heading line.
      ranges: f32[n_beams] lidar ranges (m) measured at ``pose``; drawn as beams.
      beam_angles: f32[n_beams] beam angles relative to the heading (rad); default
        evenly over [-90, +90] degrees (``ActiveSLAMEnv.beam_angles``).
      trajectory: f32[T, 2] (or [T, 3]) positions (m) in visiting order.
      swept: bool[H, W] covered cells (``EnvState.swept``).
      max_range: beams reading at least this (m) are no-returns: fainter, no endpoint.
      title: the Axes title.
    Returns:
      the Axes, with x and y in metres and an equal aspect.
    """
    occ, _, resolution, origin = _grid_arrays(grid_or_map)
    extent = _extent(occ, resolution, origin)
    ax.imshow(map_image(grid_or_map, swept), origin="lower", extent=extent, interpolation="nearest", zorder=0)
    if trajectory is not None:
        path = np.asarray(trajectory, float)
        if path.ndim != 2 or path.shape[1] not in (2, 3):
            raise ValueError(f"trajectory must be [T, 2] or [T, 3], got shape {path.shape}")
        ax.plot(path[:, 0], path[:, 1], color=TRAJECTORY_RGB, lw=1.5, zorder=2)
    if ranges is not None:
        if pose is None:
            raise ValueError("ranges need the pose they were measured at")
        ends = beam_endpoints(pose, ranges, beam_angles)
        centre = np.broadcast_to(np.asarray(pose, float)[:2], ends.shape)
        hit = np.asarray(ranges) < max_range
        segments = np.stack([centre, ends], axis=1)  # [n_beams, 2 points, xy]
        colours = np.where(hit[:, None], (*BEAM_RGB, 0.7), (*BEAM_RGB, 0.25))
        ax.add_collection(LineCollection(segments, colors=colours, linewidths=0.8, zorder=3))
        ax.scatter(ends[hit, 0], ends[hit, 1], s=6, color=BEAM_RGB, zorder=4, linewidths=0)
    if pose is not None:
        x, y, theta = np.asarray(pose, float)[:3]
        ax.add_patch(Circle((x, y), ROBOT_RADIUS, facecolor=ROBOT_RGB, edgecolor="none", zorder=5))
        tip = (x + ROBOT_RADIUS * np.cos(theta), y + ROBOT_RADIUS * np.sin(theta))
        ax.plot([x, tip[0]], [y, tip[1]], color=HEADING_RGB, lw=1.5, solid_capstyle="butt", zorder=6)
    # The beams may reach past the map: keep the view on the map.
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title is not None:
        ax.set_title(title)
    return ax


def frame_shape(grid_or_map: GridMap | MapData, size_px: int = 480) -> tuple[int, int]:
    """(height, width) in pixels of :func:`render_rgb`'s frame: the longer side ``size_px``."""
    occ, _, _, _ = _grid_arrays(grid_or_map)
    h, w = occ.shape
    scale = size_px / max(h, w)
    return max(1, round(h * scale)), max(1, round(w * scale))


def world_to_pixel(grid_or_map: GridMap | MapData, x: float, y: float, size_px: int = 480) -> tuple[float, float]:
    """(row, col) pixel coordinates of the world point (x, y) m in :func:`render_rgb`'s frame.

    Row 0 is the frame's top (the map's top edge); ``int()`` of each gives the pixel.
    """
    occ, _, resolution, origin = _grid_arrays(grid_or_map)
    xmin, xmax, ymin, ymax = _extent(occ, resolution, origin)
    hp, wp = frame_shape(grid_or_map, size_px)
    return (ymax - y) / (ymax - ymin) * hp, (x - xmin) / (xmax - xmin) * wp


def render_rgb(
    grid_or_map: GridMap | MapData,
    pose: np.ndarray,
    ranges: np.ndarray | None = None,
    beam_angles: np.ndarray | None = None,
    trajectory: np.ndarray | None = None,
    swept: np.ndarray | None = None,
    size_px: int = 480,
    max_range: float = DEFAULT_MAX_RANGE,
) -> np.ndarray:
    """One frame of the world, off-screen: ``uint8[H, W, 3]`` RGB.

    The map fills the frame edge to edge (no axes, no margins), its longer side
    ``size_px`` pixels, so the pixel of a world point is :func:`world_to_pixel`.
    Arguments as in :func:`plot_world`.
    """
    hp, wp = frame_shape(grid_or_map, size_px)
    dpi = 100
    fig = Figure(figsize=(wp / dpi, hp / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    plot_world(ax, grid_or_map, pose, ranges, beam_angles, trajectory, swept, max_range)
    # Fill the frame exactly: rounding the size to pixels may change the aspect a hair.
    ax.set_aspect("auto")
    ax.set_axis_off()
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    if rgba.shape[:2] != (hp, wp):  # figsize * dpi is rounded by Agg: never by more than a pixel
        raise RuntimeError(f"Agg drew {rgba.shape[:2]}, expected {(hp, wp)}")
    return np.array(rgba[..., :3], dtype=np.uint8)
