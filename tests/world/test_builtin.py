"""The built-in gym-gazebo worlds: data, start clearance, extent, and the raster's faces."""

import math

import numpy as np
import pytest

from activeslam.world.builtin import BUILTIN_NAMES, builtin_map, builtin_walls, gazebo_world
from activeslam.world.geometry import distance_to_walls, face_aligned_offset, ray_intervals, wall_extent
from activeslam.world.maps import MapError, bilinear

# The extents printed in reference/worlds.md (x min, x max, y min, y max of the box
# endpoints), copied independently of the wall tables, so that a mistyped extreme wall shows.
DOCUMENTED_EXTENT = {
    "env1": (-4.73, 4.77, -8.53, 0.84),
    "env2": (-0.60, 5.40, -5.10, 0.90),
    "env3": (-2.06, 5.39, -5.08, 2.35),
    "round": (-1.70, 3.19, -5.90, 1.16),
}
COUNTS = {"env1": (12, 0), "env2": (9, 0), "env3": (12, 4), "round": (8, 1)}  # (boxes, cylinders)


def test_names_and_sources():
    assert BUILTIN_NAMES == ("env1", "env2", "env3", "round")
    assert [gazebo_world(n) for n in BUILTIN_NAMES] == ["Circuit2", "Circuit", "Maze", "Round"]
    for name in BUILTIN_NAMES:
        grid = builtin_map(name)
        assert grid.name == name and grid.source == f"builtin:{name}"
        assert grid.resolution == 0.05
        walls = builtin_walls(name)
        # The lattice is shifted to put the axis-aligned faces on cell boundaries.
        offset = face_aligned_offset(walls, 0.05)
        assert all(abs(((o - f) / 0.05 + 0.5) % 1.0 - 0.5) < 1e-9 for o, f in zip(grid.origin, offset))
        assert (len(walls.boxes), len(walls.cylinders)) == COUNTS[name]
        assert all(b.thickness == 0.15 for b in walls.boxes)


def test_unknown_name_lists_the_valid_names():
    with pytest.raises(MapError) as err:
        builtin_map("env4")
    msg = str(err.value)
    assert "env4" in msg and "env1, env2, env3, round" in msg
    with pytest.raises(MapError, match="env1, env2, env3, round"):
        builtin_walls("Circuit2")


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_start_pose_is_the_origin_with_clearance(name):
    grid = builtin_map(name)
    assert grid.start_pose == (0.0, 0.0, 0.0)
    exact = float(distance_to_walls(builtin_walls(name), 0.0, 0.0))
    assert exact >= 0.4  # the narrowest is env3, 0.415 m from Wall_11
    assert grid.distance_at(0.0, 0.0) >= 0.2
    # Faces are within half a cell; the 1 mm covers the tilted walls' step to the next column.
    assert abs(grid.distance_at(0.0, 0.0) - exact) <= 0.5 * grid.resolution + 1e-3
    grid.validate_start(0.2)


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_extent_matches_the_reference_table(name):
    walls = builtin_walls(name)
    ends = np.array([[(b.x0, b.y0), (b.x1, b.y1)] for b in walls.boxes]).reshape(-1, 2)
    endpoint_extent = (ends[:, 0].min(), ends[:, 0].max(), ends[:, 1].min(), ends[:, 1].max())
    np.testing.assert_allclose(endpoint_extent, DOCUMENTED_EXTENT[name], atol=1e-9)
    # The box solids reach at most half a thickness (plus the 0.2 degree tilts) past the endpoints.
    solid = wall_extent(walls.boxes)
    doc = DOCUMENTED_EXTENT[name]
    assert all(abs(s - d) <= 0.075 + 1e-3 for s, d in zip(solid, doc))
    # The raster's occupied cells span the solids' exact extent within a cell.
    grid = builtin_map(name)
    rows = np.nonzero(grid.occupancy.any(axis=1))[0]
    cols = np.nonzero(grid.occupancy.any(axis=0))[0]
    r, (ox, oy) = grid.resolution, grid.origin
    raster = (ox + cols[0] * r, ox + (cols[-1] + 1) * r, oy + rows[0] * r, oy + (rows[-1] + 1) * r)
    exact = wall_extent(walls)
    assert all(abs(a - b) <= r for a, b in zip(raster, exact))


def _components(walls, x, y, angle):
    """Sorted disjoint intervals of the line (x, y) + t (cos a, sin a) inside the solid."""
    spans = []
    for p in walls:
        lo, hi = ray_intervals(p, x, y, angle)
        if lo <= hi:
            spans.append((float(lo), float(hi)))
    out = []
    for lo, hi in sorted(spans):
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], hi))
        else:
            out.append((lo, hi))
    return out


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_raster_faces_lie_within_half_a_cell_of_the_true_faces(name):
    """Cross every wall at 9 places along the grid line nearest its normal; compare faces.

    Crossings within two cells of another solid (junctions, the pillar through env3's wall)
    are skipped: a gap narrower than a cell may legitimately vanish from the raster.
    """
    walls, grid = builtin_walls(name), builtin_map(name)
    r, (ox, oy) = grid.resolution, grid.origin
    tested = total = 0
    for box in walls.boxes:
        ux, uy, _, _ = box.frame()
        for f in np.linspace(0.1, 0.9, 9):
            px, py = box.x0 + f * (box.x1 - box.x0), box.y0 + f * (box.y1 - box.y0)
            i, j = grid.world_to_cell(px, py)
            if abs(ux) >= abs(uy):  # a rather horizontal wall: walk up the cell column
                comps = _components(walls, ox + (j + 0.5) * r, 0.0, math.pi / 2)
                line, k, o, p = grid.occupancy[:, j], i, oy, py
            else:
                comps = _components(walls, 0.0, oy + (i + 0.5) * r, 0.0)
                line, k, o, p = grid.occupancy[i, :], j, ox, px
            total += 1
            (m,) = [m for m, (lo, hi) in enumerate(comps) if lo <= p <= hi]
            lo, hi = comps[m]
            if (m > 0 and lo - comps[m - 1][1] < 2 * r) or (m + 1 < len(comps) and comps[m + 1][0] - hi < 2 * r):
                continue
            assert line[k], f"{box.name}: the cell under the wall is free"
            a = k
            while a > 0 and line[a - 1]:
                a -= 1
            b = k
            while b + 1 < len(line) and line[b + 1]:
                b += 1
            assert abs(o + a * r - lo) <= 0.5 * r + 1e-9, f"{box.name} at {f:.1f}: low face"
            assert abs(o + (b + 1) * r - hi) <= 0.5 * r + 1e-9, f"{box.name} at {f:.1f}: high face"
            tested += 1
    assert tested >= 0.9 * total


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_worlds_are_closed_and_the_distance_field_matches_the_geometry(name):
    grid, walls = builtin_map(name), builtin_walls(name)
    reach = grid.reachable()
    assert not (reach[0].any() or reach[-1].any() or reach[:, 0].any() or reach[:, -1].any())
    assert reach.sum() * grid.resolution**2 > 10.0  # square metres: the start is not in a pocket
    # At random points of the reachable space the raster's distance field (bilinear on the
    # corners) is within a cell of the exact distance to the walls, and unbiased on average.
    rng = np.random.default_rng(0)
    cells = np.argwhere(reach)[rng.choice(int(reach.sum()), 500)]
    x = grid.origin[0] + (cells[:, 1] + rng.random(500)) * grid.resolution
    y = grid.origin[1] + (cells[:, 0] + rng.random(500)) * grid.resolution
    vd = grid.vertex_distance()
    raster = np.array([bilinear(vd, grid.origin, grid.resolution, a, b) for a, b in zip(x, y)])
    diff = raster - distance_to_walls(walls, x, y)
    assert np.max(np.abs(diff)) < grid.resolution
    assert abs(np.mean(diff)) < 0.25 * grid.resolution


def test_builtin_map_is_cached_read_only_and_resolution_aware():
    a, b = builtin_map("env1"), builtin_map("env1", resolution=0.05)
    assert a is b
    with pytest.raises(ValueError):
        a.occupancy[0, 0] = True
    coarse = builtin_map("env1", resolution=0.1)
    assert coarse.resolution == 0.1
    assert abs(coarse.shape[0] * 0.1 - a.shape[0] * 0.05) <= 0.1 + 1e-9
    assert abs(coarse.shape[1] * 0.1 - a.shape[1] * 0.05) <= 0.1 + 1e-9
    # A start moved elsewhere gets a fresh, writable copy; the cache is untouched.
    moved = a.with_start((1.0, -1.0, 0.0))
    moved.occupancy[0, 0] = True
    assert not builtin_map("env1").occupancy[0, 0]
