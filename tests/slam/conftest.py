"""Shared fixtures of the SLAM tests: a small room map and a scan taken in it."""

import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.world.builtin import builtin_map
from activeslam.world.maps import to_map_data
from activeslam.world.raycast import beam_directions, cast_scan


@pytest.fixture(scope="session")
def env1_scan():
    """(map GridMap, pose f32[3], ranges f32[100], beam_angles f32[100]) in env1, noise-free."""
    grid = builtin_map("env1")
    data = to_map_data(grid)
    pose = jnp.asarray([0.3, -0.1, 0.2], jnp.float32)
    cos, sin = beam_directions(100, np.pi)
    ranges = cast_scan(data, pose, cos, sin, 10.0)
    angles = jnp.linspace(-np.pi / 2, np.pi / 2, 100)
    return grid, pose, ranges, angles
