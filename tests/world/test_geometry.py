"""Wall primitives: exact rasterisation and the exact NumPy ray caster, against hand-computed values."""

import math

import numpy as np
import pytest

from activeslam.world.geometry import (
    Box,
    Cylinder,
    WallSet,
    distance_to_walls,
    inside_walls,
    rasterize,
    ray_cast_walls,
    wall_extent,
)
from activeslam.world.maps import MapError


def test_rasterize_axis_aligned_box_gives_exactly_the_expected_cells():
    # A 1 m x 0.2 m wall on y = 0 at 0.1 m cells: its faces fall on cell edges.
    grid = rasterize([Box(0.0, 0.0, 1.0, 0.0, thickness=0.2)], resolution=0.1, margin=0.3, align="lattice")
    # extent x [0, 1] + 0.3 -> [-0.3, 1.3]: 16 columns; y [-0.1, 0.1] + 0.3 -> [-0.4, 0.4]: 8 rows.
    assert grid.shape == (8, 16)
    assert grid.origin == pytest.approx((-0.3, -0.4), abs=1e-12)
    expected = np.zeros((8, 16), bool)
    expected[3:5, 3:13] = True  # rows with centres -0.05, 0.05; columns with centres 0.05 ... 0.95
    np.testing.assert_array_equal(grid.occupancy, expected)


def test_rasterize_vertical_box_row_zero_is_the_bottom():
    # A wall from y = 0 to y = 0.5 on x = 0, 0.1 m thick, at 0.05 m cells: it covers the two
    # columns with centres -0.025 and 0.025 and the ten rows with centres 0.025 ... 0.475.
    grid = rasterize([Box(0.0, 0.0, 0.0, 0.5, thickness=0.1)], resolution=0.05, margin=0.1, align="lattice")
    assert grid.origin == pytest.approx((-0.15, -0.1), abs=1e-12)
    assert grid.shape == (14, 6)
    expected = np.zeros((14, 6), bool)
    expected[2:12, 2:4] = True  # row 0 (the bottom) has its centre at y = -0.075
    np.testing.assert_array_equal(grid.occupancy, expected)


def test_faces_on_cell_centres_are_half_open_and_endpoint_order_does_not_matter():
    # Faces at y = +-0.05 fall exactly on cell centres: [-0.05, 0.05) covers exactly one row.
    for box in (Box(0.0, 0.0, 1.0, 0.0, thickness=0.1), Box(1.0, 0.0, 0.0, 0.0, thickness=0.1)):
        grid = rasterize([box], resolution=0.1, margin=0.3, align="lattice")
        rows = np.nonzero(grid.occupancy.any(axis=1))[0]
        cols = np.nonzero(grid.occupancy.any(axis=0))[0]
        assert len(rows) == 1 and len(cols) == 10
        assert grid.origin[1] + (rows[0] + 0.5) * 0.1 == pytest.approx(-0.05)


def test_rasterize_cylinder_counts_the_cells_whose_centre_is_inside():
    # r = 0.5 m at 0.1 m cells centred on the origin: per quadrant, columns kx = 0..4 hold
    # 5, 5, 4, 4, 2 centres with (kx + 0.5)^2 + (ky + 0.5)^2 < 25, i.e. 20; 80 in all.
    grid = rasterize([Cylinder(0.0, 0.0, 0.5)], resolution=0.1, margin=0.2, align="lattice")
    assert grid.occupancy.sum() == 80
    assert grid.occupancy.sum() * 0.01 == pytest.approx(math.pi * 0.25, rel=0.02)


def test_rasterize_tilted_box_is_unbiased():
    # A 4 m x 0.5 m box at a generic angle (not 45 degrees, where the lattice aliases): the
    # centre rule keeps the area; an overlap test would add about a cell along the perimeter,
    # 0.05 * 9 m = 0.45 m^2 here.
    for a in (0.3, 0.5, 1.0, 1.2):
        box = Box(0.013, 0.021, 0.013 + 4 * math.cos(a), 0.021 + 4 * math.sin(a), thickness=0.5)
        grid = rasterize([box], resolution=0.05, margin=0.2, align="lattice")
        assert grid.occupancy.sum() * 0.05**2 == pytest.approx(2.0, rel=0.01)


def test_rasterize_origin_is_on_the_resolution_lattice_and_covers_the_margin():
    walls = [Box(0.013, 0.027, 1.31, 0.027, thickness=0.15), Cylinder(2.0, 1.0, 0.33)]
    grid = rasterize(walls, resolution=0.05, margin=0.5, align="lattice")
    xmin, xmax, ymin, ymax = wall_extent(walls)
    for o in grid.origin:
        assert abs(o / 0.05 - round(o / 0.05)) < 1e-9
    ex = grid.extent
    assert xmin - 0.5 - 0.05 < ex[0] <= xmin - 0.5 and xmax + 0.5 <= ex[1] < xmax + 0.5 + 0.05
    assert ymin - 0.5 - 0.05 < ex[2] <= ymin - 0.5 and ymax + 0.5 <= ex[3] < ymax + 0.5 + 0.05


def test_rasterize_uses_the_wallset_start_and_rejects_bad_input():
    ws = WallSet((Box(-1.0, 1.0, 1.0, 1.0),), start_pose=(0.1, 0.2, 0.3))
    assert rasterize(ws).start_pose == (0.1, 0.2, 0.3)
    assert rasterize(ws, start_pose=(0, 0, 1)).start_pose == (0.0, 0.0, 1.0)
    with pytest.raises(MapError, match="resolution"):
        rasterize(ws, resolution=0.0, source="w.json")
    with pytest.raises(MapError, match="empty"):
        rasterize([], source="w.json")


def test_primitives_validate_their_values():
    with pytest.raises(ValueError, match="endpoints"):
        Box(1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="thickness"):
        Box(0.0, 0.0, 1.0, 0.0, thickness=0.0)
    with pytest.raises(ValueError, match="finite"):
        Box(0.0, float("nan"), 1.0, 0.0)
    with pytest.raises(ValueError, match="radius"):
        Cylinder(0.0, 0.0, -1.0)
    with pytest.raises(TypeError):
        WallSet(((0, 0, 1, 1),))
    assert Box(0, 0, 1, 0, name="a") == Box(0, 0, 1, 0, name="b")  # names are informational


# A vertical wall at x = 2 (faces 1.9 and 2.1, ends y = -1 and 1) and a pillar at (5, 0), r = 1.
WALL = Box(2.0, -1.0, 2.0, 1.0, thickness=0.2)
PILLAR = Cylinder(5.0, 0.0, 1.0)


def test_ray_cast_box_faces_and_end_caps_against_hand_computed_ranges():
    assert ray_cast_walls([WALL], 0.0, 0.0, 0.0, 10.0) == pytest.approx(1.9)
    assert ray_cast_walls([WALL], 0.0, 0.0, 0.4, 10.0) == pytest.approx(1.9 / math.cos(0.4))
    assert ray_cast_walls([WALL], 0.0, 0.0, math.pi, 10.0) == 10.0  # facing away
    assert ray_cast_walls([WALL], 0.0, 0.0, 0.6, 10.0) == 10.0  # passes above the end at y = 1
    assert ray_cast_walls([WALL], 2.0, 3.0, -math.pi / 2, 10.0) == pytest.approx(2.0)  # end cap
    assert ray_cast_walls([WALL], 4.0, 0.0, math.pi, 10.0) == pytest.approx(1.9)  # the +x face
    assert ray_cast_walls([WALL], 2.0, 0.0, 0.0, 10.0) == 0.0  # origin inside the wall
    assert ray_cast_walls([Box(20.0, -1.0, 20.0, 1.0)], 0.0, 0.0, 0.0, 10.0) == 10.0  # beyond range


def test_ray_cast_circle_against_hand_computed_ranges():
    # Range to a unit circle at distance 5 along a ray at angle a: 5 cos a - sqrt(1 - 25 sin^2 a).
    for s in (0.0, 0.1, 0.19):
        a = math.asin(s)
        expected = 5 * math.cos(a) - math.sqrt(1 - 25 * s * s)
        assert ray_cast_walls([PILLAR], 0.0, 0.0, a, 10.0) == pytest.approx(expected, abs=1e-12)
    assert ray_cast_walls([PILLAR], 0.0, 0.0, math.asin(0.21), 10.0) == 10.0  # misses
    assert ray_cast_walls([PILLAR], 5.0, 0.5, 1.0, 10.0) == 0.0  # inside
    # The nearest of several primitives wins: the wall shadows the pillar.
    assert ray_cast_walls([PILLAR, WALL], 0.0, 0.0, 0.0, 10.0) == pytest.approx(1.9)
    assert ray_cast_walls([PILLAR, WALL], 3.0, 0.0, 0.0, 10.0) == pytest.approx(1.0)


def test_ray_cast_broadcasts_over_poses_and_beams():
    x = np.array([0.0, 3.0, 8.0])
    beams = np.array([0.0, math.pi])
    ranges = ray_cast_walls([PILLAR, WALL], x[:, None], np.zeros((3, 1)), beams[None, :], 10.0)
    assert ranges.shape == (3, 2)
    np.testing.assert_allclose(ranges, [[1.9, 10.0], [1.0, 0.9], [10.0, 2.0]], atol=1e-12)


def test_ray_cast_agrees_with_marching_the_inside_test():
    # A different algorithm: step along each ray and stop at the first point inside.
    walls = [WALL, PILLAR, Box(-3.0, -2.0, 1.0, 3.0, thickness=0.3), Cylinder(-2.0, 2.0, 0.4)]
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-1.0, 1.0, 200), rng.uniform(-1.5, 1.5, 200)
    a = rng.uniform(-math.pi, math.pi, 200)
    exact = ray_cast_walls(walls, x, y, a, 8.0)
    step = 1e-3
    t = np.arange(0.0, 8.0 + step, step)
    inside = inside_walls(walls, x[:, None] + t * np.cos(a)[:, None], y[:, None] + t * np.sin(a)[:, None])
    marched = np.where(inside.any(axis=1), t[np.argmax(inside, axis=1)], 8.0)
    assert np.all(marched >= exact - 1e-9)
    assert np.max(marched - exact) <= step + 1e-9
    assert (exact < 8.0).sum() > 100  # most rays hit something: the comparison means something


def test_distance_to_walls_against_hand_computed_values():
    assert distance_to_walls([WALL], 0.0, 0.0) == pytest.approx(1.9)
    assert distance_to_walls([WALL], 1.9 - 3.0, 1.0 + 4.0) == pytest.approx(5.0)  # to the corner
    assert distance_to_walls([PILLAR], 0.0, 0.0) == pytest.approx(4.0)
    assert distance_to_walls([WALL, PILLAR], 3.0, 0.0) == pytest.approx(0.9)
    assert distance_to_walls([WALL], 2.0, 0.0) == pytest.approx(-0.1)  # inside: minus the depth


def test_face_alignment_puts_axis_aligned_faces_on_cell_boundaries():
    # The faces y = -0.075 / 0.075 fall on cell centres of the 5 cm lattice, where the
    # centre rule rasterises them half a cell off; aligned, cell edges pass through them.
    box = Box(0.0, 0.0, 1.05, 0.0, thickness=0.15)

    def occupied_y_span(grid):
        rows = np.nonzero(grid.occupancy.any(1))[0]
        return grid.origin[1] + rows[0] * 0.05, grid.origin[1] + (rows[-1] + 1) * 0.05

    aligned = rasterize([box], resolution=0.05, margin=0.2)
    assert occupied_y_span(aligned) == pytest.approx((-0.075, 0.075), abs=1e-9)
    lattice = rasterize([box], resolution=0.05, margin=0.2, align="lattice")
    lo, hi = occupied_y_span(lattice)
    assert abs(lo + 0.075) == pytest.approx(0.025, abs=1e-9) or abs(hi - 0.075) == pytest.approx(0.025, abs=1e-9)
    with pytest.raises(ValueError, match="align"):
        rasterize([box], align="nope")
