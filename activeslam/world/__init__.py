"""The 2D lidar world, the simulator only: maps, ray casting, robot, sensors, coverage and
:class:`WorldEnv` (it imports nothing of the filter, the task, the policies or the learners)."""

from activeslam.world.builtin import BUILTIN_NAMES, builtin_map, builtin_walls
from activeslam.world.env import EnvConfig, EnvParams, EnvState, WorldEnv, WorldInfo
from activeslam.world.generator import generate_maze, generate_rooms
from activeslam.world.io import load_map, save_ros_map
from activeslam.world.maps import GridMap, MapData, MapError, stack_maps, to_map_data

__all__ = [
    "BUILTIN_NAMES",
    "EnvConfig",
    "EnvParams",
    "EnvState",
    "GridMap",
    "MapData",
    "MapError",
    "WorldEnv",
    "WorldInfo",
    "builtin_map",
    "builtin_walls",
    "generate_maze",
    "generate_rooms",
    "load_map",
    "save_ros_map",
    "stack_maps",
    "to_map_data",
]
