"""The 2D lidar world: maps, ray casting, robot, sensors, coverage and the environment."""

from activeslam.world.builtin import BUILTIN_NAMES, builtin_map, builtin_walls
from activeslam.world.env import ActiveSLAMEnv, AutoResetWrapper, EnvConfig, EnvParams, EnvState
from activeslam.world.generator import generate_maze, generate_rooms
from activeslam.world.io import load_map, save_ros_map
from activeslam.world.maps import GridMap, MapData, MapError, stack_maps, to_map_data

__all__ = [
    "BUILTIN_NAMES",
    "ActiveSLAMEnv",
    "AutoResetWrapper",
    "EnvConfig",
    "EnvParams",
    "EnvState",
    "GridMap",
    "MapData",
    "MapError",
    "builtin_map",
    "builtin_walls",
    "generate_maze",
    "generate_rooms",
    "load_map",
    "save_ros_map",
    "stack_maps",
    "to_map_data",
]
