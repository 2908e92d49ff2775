"""Shared fixtures for the world tests."""

import numpy as np
import pytest

from activeslam.world.builtin import BUILTIN_NAMES, builtin_map


def sample_free_poses(grid, n, seed=0, clearance=0.2):
    """n random poses in the reachable free space with at least ``clearance`` (m)."""
    rng = np.random.default_rng(seed)
    reach = grid.reachable()
    vd = grid.vertex_distance()
    from activeslam.world.maps import bilinear

    xmin, xmax, ymin, ymax = grid.extent
    poses = []
    while len(poses) < n:
        x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        i, j = grid.world_to_cell(x, y)
        if reach[i, j] and bilinear(vd, grid.origin, grid.resolution, x, y) >= clearance:
            poses.append((x, y, rng.uniform(-np.pi, np.pi)))
    return np.asarray(poses)


@pytest.fixture(params=BUILTIN_NAMES)
def builtin(request):
    return builtin_map(request.param)
