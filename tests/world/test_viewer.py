"""The viewer: frames are uint8 RGB, the map is drawn row 0 at the bottom, the robot where its pose is."""

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

from activeslam.world.builtin import builtin_map
from activeslam.world.maps import to_map_data
from activeslam.world.viewer import (
    ROBOT_RADIUS,
    beam_endpoints,
    frame_shape,
    plot_world,
    render_rgb,
    world_to_pixel,
)


def expected_pixel(grid, x, y, frame):
    """(row, col) of world (x, y) in a frame filling the map's extent, computed here by hand."""
    xmin, xmax, ymin, ymax = grid.extent
    h, w = frame.shape[:2]
    return int((ymax - y) / (ymax - ymin) * h), int((x - xmin) / (xmax - xmin) * w)


def is_red(rgb):
    rgb = np.asarray(rgb, int)
    return (rgb[..., 0] > 150) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)


def test_frame_is_uint8_rgb_of_the_requested_size():
    grid = builtin_map("env2")
    img = render_rgb(grid, grid.start_pose, size_px=300)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[:2] == frame_shape(grid, 300)
    assert max(img.shape[:2]) == 300
    h, w = grid.shape  # the frame keeps the map's aspect ratio
    assert abs(img.shape[0] / img.shape[1] - h / w) < 0.01


def test_map_is_drawn_with_row_zero_at_the_bottom():
    grid = builtin_map("env3")
    h, w = grid.shape
    img = render_rgb(grid, grid.start_pose, size_px=3 * max(h, w))  # 3 pixels per cell
    rng = np.random.default_rng(0)
    ii, jj = rng.integers(0, h, 2000), rng.integers(0, w, 2000)
    # Skip the robot's disc so that only the map is compared.
    x = grid.origin[0] + (jj + 0.5) * grid.resolution
    y = grid.origin[1] + (ii + 0.5) * grid.resolution
    away = np.hypot(x - grid.start_pose[0], y - grid.start_pose[1]) > ROBOT_RADIUS + 0.1
    dark = []
    for xc, yc in zip(x[away], y[away]):
        r, c = expected_pixel(grid, xc, yc, img)
        dark.append(img[r, c].mean() < 80)
    np.testing.assert_array_equal(np.asarray(dark), grid.occupancy[ii[away], jj[away]])


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (-3.7, -5.0, np.pi / 2), (3.9, -2.0, -2.5)])
def test_robot_is_drawn_at_its_pose(pose):
    grid = builtin_map("env1")
    img = render_rgb(grid, pose, size_px=600)
    x, y, theta = pose
    red = is_red(img)
    # Behind the centre (the heading line runs forwards) the disc is red ...
    r, c = expected_pixel(grid, x - 0.1 * np.cos(theta), y - 0.1 * np.sin(theta), img)
    assert red[r, c]
    # ... ahead of it the heading line is white ...
    r, c = expected_pixel(grid, x + 0.12 * np.cos(theta), y + 0.12 * np.sin(theta), img)
    assert img[r, c].min() > 200
    # ... and no red pixel lies outside the disc of the collision radius.
    rows, cols = np.nonzero(red)
    r0, c0 = expected_pixel(grid, x, y, img)
    px_per_m = img.shape[1] / (grid.extent[1] - grid.extent[0])
    assert np.hypot(rows - r0, cols - c0).max() <= ROBOT_RADIUS * px_per_m + 2
    assert red.sum() > 0.5 * np.pi * (ROBOT_RADIUS * px_per_m) ** 2


def test_world_to_pixel_matches_the_frame():
    grid = builtin_map("round")
    img = render_rgb(grid, (0.0, 0.0, 0.0), size_px=400)
    for x, y in [(0.0, 0.0), (-1.0, -3.0), (2.5, 0.7)]:
        r, c = world_to_pixel(grid, x, y, 400)
        assert (int(r), int(c)) == expected_pixel(grid, x, y, img)


def test_beam_endpoints_by_hand():
    ends = beam_endpoints((1.0, 2.0, np.pi / 2), np.array([1.0, 2.0, 3.0]), np.array([-np.pi / 2, 0.0, np.pi / 2]))
    np.testing.assert_allclose(ends, [[2.0, 2.0], [1.0, 4.0], [-2.0, 2.0]], atol=1e-12)
    # The default beams span the front 180 degrees, right to left.
    ends = beam_endpoints((0.0, 0.0, 0.0), np.ones(3))
    np.testing.assert_allclose(ends, [[0.0, -1.0], [1.0, 0.0], [0.0, 1.0]], atol=1e-12)


def test_beams_trajectory_and_swept_cells_are_drawn():
    grid = builtin_map("env1")
    pose = (0.0, 0.0, 0.0)
    # One beam ahead hitting at 2 m, one to the left that reads max range (no dot).
    img = render_rgb(grid, pose, ranges=np.array([2.0, 10.0]), beam_angles=np.array([0.0, np.pi / 2]), size_px=600)
    r, c = expected_pixel(grid, 2.0, 0.0, img)
    assert img[r, c, 0] > 200 and 80 < img[r, c, 1] < 200 and img[r, c, 2] < 80  # orange dot
    r, c = expected_pixel(grid, 1.0, 0.0, img)  # along the beam: a thin antialiased line
    assert img[r - 1 : r + 2, c, 2].min() < 200  # not white
    r, c = expected_pixel(grid, 1.0, 0.5, img)  # between the two beams: white
    assert img[r, c].min() > 240

    swept = np.zeros(grid.shape, bool)
    i, j = grid.world_to_cell(-3.7, -4.0)  # a free cell in the west corridor
    swept[i, j] = True
    img = render_rgb(grid, pose, swept=swept, size_px=600)
    r, c = expected_pixel(grid, grid.origin[0] + (j + 0.5) * grid.resolution, grid.origin[1] + (i + 0.5) * grid.resolution, img)
    g = img[r, c].astype(int)
    assert g[1] > g[0] + 20 and g[1] > g[2] + 20  # green
    img = render_rgb(grid, pose, trajectory=np.array([[0.5, -0.3], [3.5, -0.3]]), size_px=600)
    r, c = expected_pixel(grid, 2.0, -0.3, img)
    b = img[r, c].astype(int)
    assert b[2] > 150 and b[0] < 100  # blue


def test_plot_world_uses_metres_and_accepts_map_data():
    grid = builtin_map("env2")
    fig = Figure()
    for data in (grid, to_map_data(grid)):
        ax = fig.add_subplot()
        plot_world(ax, data, pose=grid.start_pose, ranges=np.full(100, 3.0), trajectory=np.zeros((4, 3)), title="env2")
        np.testing.assert_allclose(ax.get_xlim(), grid.extent[:2], atol=1e-5)
        np.testing.assert_allclose(ax.get_ylim(), grid.extent[2:], atol=1e-5)
        assert ax.get_xlabel() == "x (m)" and ax.get_title() == "env2"
        fig.delaxes(ax)


def test_bad_inputs_are_refused():
    grid = builtin_map("env1")
    with pytest.raises(ValueError, match="swept"):
        render_rgb(grid, grid.start_pose, swept=np.zeros((3, 3), bool))
    with pytest.raises(ValueError, match="beam angles"):
        render_rgb(grid, grid.start_pose, ranges=np.ones(4), beam_angles=np.zeros(3))
    with pytest.raises(ValueError, match="pose"):
        plot_world(Figure().add_subplot(), grid, ranges=np.ones(4))
    with pytest.raises(TypeError, match="GridMap"):
        render_rgb(np.zeros((4, 4)), (0, 0, 0))


def test_rendering_never_touches_pyplot():
    # pyplot's global state (and a GUI backend) must stay out of library code.
    code = (
        "import sys, numpy as np\n"
        "from activeslam.world.builtin import builtin_map\n"
        "from activeslam.world.viewer import render_rgb\n"
        "render_rgb(builtin_map('env1'), (0.0, 0.0, 0.0), ranges=np.ones(100))\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-W", "error", "-c", code], check=True, timeout=120)
