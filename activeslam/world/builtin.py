"""The built-in worlds: the gym-gazebo TurtleBot lidar worlds the paper trained and tested in.

Source: gym-gazebo (erlerobot/gym-gazebo), the TurtleBot lidar worlds ``circuit2``,
``circuit``, ``maze`` and ``round``, whose SDF box walls were read as
``(centre, yaw, length)`` and turned into endpoints (rounded to 0.01 m). The numbers below
are copied from the project's reference table of those worlds; nothing is read from disk.

==========  =================  ==============================================================
name        gym-gazebo world   what it is
==========  =================  ==============================================================
``env1``    Circuit2           a 1.5 m wide loop with 90 degree turns only (training map)
``env2``    Circuit            a loop round an island, with stubs and a diagonal wall
``env3``    Maze               dead ends, diagonal walls and four pillars
``round``   Round              a loop round a large pillar, corners cut diagonally
==========  =================  ==============================================================

Every box wall is 0.15 m thick; its length runs between the two endpoints and its
thickness straddles the segment (see :class:`activeslam.world.geometry.Box`). The walls
tilted by +-0.2 degrees in the source are snapped to the axes (their mean line kept), and
the grid's cell lattice is shifted so that the axis-aligned faces fall on cell
boundaries (``rasterize(align="faces")``). The robot
starts at the world origin facing +x in every world, as in gym-gazebo; every start is at
least 0.4 m from the nearest wall (env3: 0.415 m; checked in the tests).
"""

from __future__ import annotations

import functools
import math

from activeslam.world.geometry import DEFAULT_WALL_THICKNESS, ROBOT_CLEARANCE, Box, Cylinder, WallSet, rasterize
from activeslam.world.maps import GridMap, MapError

BUILTIN_NAMES = ("env1", "env2", "env3", "round")
WALL_THICKNESS = DEFAULT_WALL_THICKNESS  # 0.15 m, every gym-gazebo wall
START_POSE = (0.0, 0.0, 0.0)  # the world origin, facing +x

# name -> (gym-gazebo world, box walls (name, x0, y0, x1, y1), cylinders (cx, cy, r)); metres.
_BoxRow = tuple[str, float, float, float, float]
_CylinderRow = tuple[float, float, float]
_WORLDS: dict[str, tuple[str, tuple[_BoxRow, ...], tuple[_CylinderRow, ...]]] = {
    "env1": (
        "Circuit2",
        (
            ("Wall_0", -4.62, -8.43, 1.13, -8.45),
            ("Wall_1", 1.06, -8.53, 1.07, -4.53),
            ("Wall_11", -2.70, -6.88, -0.45, -6.88),
            ("Wall_12", -0.52, -6.96, -0.51, -2.96),
            ("Wall_13", -0.58, -3.03, 3.17, -3.05),
            ("Wall_14", 3.09, -3.09, 3.10, -0.84),
            ("Wall_15", 3.18, -0.85, -2.81, -0.81),
            ("Wall_16", -2.73, -0.76, -2.75, -6.96),
            ("Wall_2", 1.02, -4.60, 4.72, -4.62),
            ("Wall_3", 4.67, -4.69, 4.69, 0.81),
            ("Wall_7", 4.77, 0.73, -4.73, 0.77),
            ("Wall_9", -4.66, 0.84, -4.69, -8.41),
        ),
        (),
    ),
    "env2": (
        "Circuit",
        (
            ("Wall_10", 5.40, 0.82, -0.60, 0.83),
            ("Wall_11", -0.53, 0.90, -0.53, -5.10),
            ("Wall_13", 2.23, -5.09, 2.23, -3.59),
            ("Wall_13_clone", 3.73, -3.62, 3.73, -2.12),
            ("Wall_15", 0.88, -3.64, 0.88, -0.64),
            ("Wall_15_clone", 0.81, -2.19, 3.81, -2.20),
            ("Wall_15_clone_0", 0.92, -0.70, 3.78, -2.19),
            ("Wall_6", -0.60, -5.03, 5.40, -5.03),
            ("Wall_7", 5.32, -5.10, 5.32, 0.90),
        ),
        (),
    ),
    "env3": (
        "Maze",
        (
            ("Wall_10", 1.31, 0.82, -0.56, 0.82),
            ("Wall_11", -0.49, 0.90, -0.49, -3.72),
            ("Wall_11_clone", -2.04, 2.35, -2.04, -5.08),
            ("Wall_14", 3.17, -3.65, 0.81, -3.65),
            ("Wall_15", 0.87, -3.65, 0.87, -1.58),
            ("Wall_19", 3.90, -2.09, 2.57, -2.09),
            ("Wall_20", 2.62, -2.15, 1.21, 0.75),
            ("Wall_24", 3.14, 2.23, 5.34, -0.84),
            ("Wall_24_clone", 0.86, -2.56, 1.90, -3.64),
            ("Wall_6", -2.06, -4.99, 5.29, -4.99),
            ("Wall_6_clone", -2.03, 2.27, 5.39, 2.27),
            ("Wall_7", 5.30, -5.07, 5.30, 2.35),
        ),
        ((3.40, -3.55, 0.50), (2.90, 1.90, 0.50), (2.40, -0.54, 0.50), (4.95, -0.52, 0.50)),
    ),
    "round": (
        "Round",
        (
            ("Wall_10", 3.19, 1.12, -1.70, 1.13),
            ("Wall_11", -1.57, 1.14, -1.57, -5.90),
            ("Wall_6", -1.68, -5.79, 3.15, -5.79),
            ("Wall_6_clone", -1.59, -4.18, -0.14, -5.80),
            ("Wall_6_clone_clone", 1.64, 1.10, 3.09, -0.52),
            ("Wall_6_clone_clone_0", -0.07, 1.12, -1.59, -0.43),
            ("Wall_6_clone_clone_0_clone", 3.09, -4.26, 1.56, -5.81),
            ("Wall_7", 3.12, -5.72, 3.12, 1.16),
        ),
        ((0.83, -2.29, 1.07),),
    ),
}


def _check_name(name: str) -> None:
    if name not in _WORLDS:
        raise MapError(repr(name), f"unknown built-in map; the built-in maps are {', '.join(BUILTIN_NAMES)}")


def gazebo_world(name: str) -> str:
    """The gym-gazebo world a built-in map was taken from ("Circuit2" for "env1", ...)."""
    _check_name(name)
    return _WORLDS[name][0]


# Walls within this angle of an axis are snapped to it (worlds.md allows it): their
# +-0.2 degree tilt comes from rounding in the source SDF, and a tilted face crosses
# rows of cells over a few metres, which a 5 cm raster reads as a centimetres step.
SNAP_ANGLE_DEG = 0.5


def _snapped(x0: float, y0: float, x1: float, y1: float) -> tuple[float, float, float, float]:
    """Endpoints with a near-axis wall made exactly axis-aligned (its mean line kept)."""
    angle = abs(math.degrees(math.atan2(y1 - y0, x1 - x0))) % 180.0
    if min(angle, 180.0 - angle) < SNAP_ANGLE_DEG:
        y = round(0.5 * (y0 + y1), 4)
        return x0, y, x1, y
    if abs(angle - 90.0) < SNAP_ANGLE_DEG:
        x = round(0.5 * (x0 + x1), 4)
        return x, y0, x, y1
    return x0, y0, x1, y1


def builtin_walls(name: str) -> WallSet:
    """The geometry of a built-in world: 0.15 m box walls, cylinders, start pose at the origin.

    Walls within ``SNAP_ANGLE_DEG`` of an axis are snapped to it (see ``_snapped``); this
    snapped geometry is the world's ground truth, rasterised by :func:`builtin_map`.
    Raises MapError (listing the valid names) for an unknown name.
    """
    _check_name(name)
    _, boxes, cylinders = _WORLDS[name]
    walls = tuple(Box(*_snapped(x0, y0, x1, y1), WALL_THICKNESS, name=wall) for wall, x0, y0, x1, y1 in boxes)
    walls += tuple(Cylinder(cx, cy, r, name=f"Cylinder_{k}") for k, (cx, cy, r) in enumerate(cylinders))
    return WallSet(walls, START_POSE)


def builtin_map(name: str, resolution: float = 0.05) -> GridMap:
    """The occupancy grid of a built-in world (cached per name and resolution).

    The grid covers the walls with a 0.5 m free margin, its origin on the resolution
    lattice; ``GridMap.name`` is the world name and ``GridMap.source`` is
    ``"builtin:<name>"``. The cached occupancy array is read-only: copy it to edit.

    Args:
      name: one of :data:`BUILTIN_NAMES`.
      resolution: cell size in metres.
    """
    _check_name(name)
    return _builtin_map(name, float(resolution))


@functools.lru_cache(maxsize=None)
def _builtin_map(name: str, resolution: float) -> GridMap:
    walls = builtin_walls(name)
    grid = rasterize(walls, resolution=resolution, margin=0.5, name=name, source=f"builtin:{name}")
    grid.validate_start(ROBOT_CLEARANCE)
    occ = grid.occupancy
    occ.flags.writeable = False  # shared by every caller through the cache
    return grid
