"""Map readers and writers: round trips, the ROS conventions, and one clear MapError per bad input."""

import json
import math

import numpy as np
import pytest
import yaml
from PIL import Image

from activeslam.world.builtin import builtin_map, builtin_walls
from activeslam.world.generator import generate_maze, generate_rooms
from activeslam.world.io import (
    load_image_map,
    load_json_walls,
    load_map,
    load_ros_map,
    save_json_walls,
    save_ros_map,
)
from activeslam.world.maps import GridMap, MapError

ROS_KEYS = {"resolution": 0.05, "origin": [0.0, 0.0, 0.0], "negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196}


def write_pgm(path, pixels):
    """An 8-bit P5 PGM; ``pixels[0]`` is the image's top row."""
    pixels = np.asarray(pixels, np.uint8)
    path.write_bytes(b"P5\n%d %d\n255\n" % (pixels.shape[1], pixels.shape[0]) + pixels.tobytes())
    return path


def write_ros(tmp_path, pixels, stem="map", image=None, **keys):
    """A PGM plus its YAML (standard keys, overridden by ``keys``; None drops a key)."""
    write_pgm(tmp_path / f"{stem}.pgm", pixels)
    doc = {"image": image or f"{stem}.pgm", **ROS_KEYS, **keys}
    doc = {k: v for k, v in doc.items() if v is not None}
    path = tmp_path / f"{stem}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def room(n=40, value=254):
    """An n x n free image (2 m at 5 cm) with a 2-pixel black border."""
    img = np.full((n, n), value, np.uint8)
    img[:2], img[-2:], img[:, :2], img[:, -2:] = 0, 0, 0, 0
    return img


def expect_error(fn, filename, *words):
    """fn() raises one MapError whose message names the file and the problem."""
    with pytest.raises(MapError) as err:
        fn()
    msg = str(err.value)
    assert filename in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


# ----------------------------------------------------------------------------- round trips


@pytest.mark.parametrize(
    "grid",
    [builtin_map("env2"), generate_maze(3, size_m=(6.0, 5.0)), generate_rooms(1, size_m=(9.0, 8.0))],
    ids=["env2", "maze", "rooms"],
)
def test_ros_round_trip_keeps_grid_origin_resolution_and_start(tmp_path, grid):
    path = save_ros_map(grid, tmp_path / "out" / "saved.yaml")
    assert path == tmp_path / "out" / "saved.yaml" and (tmp_path / "out" / "saved.pgm").exists()
    back = load_ros_map(path)
    np.testing.assert_array_equal(back.occupancy, grid.occupancy)
    assert back.origin == grid.origin and back.resolution == grid.resolution
    assert back.start_pose == grid.start_pose
    assert back.name == "saved" and back.source == str(path)
    # The same file loads without the start_pose extension too (a map_server file).
    doc = yaml.safe_load(path.read_text())
    del doc["start_pose"]
    path.write_text(yaml.safe_dump(doc))
    assert load_ros_map(path, start_pose=grid.start_pose).origin == grid.origin


def test_saved_pgm_is_p5_black_occupied_white_free_top_row_first(tmp_path):
    occ = np.zeros((20, 30), bool)
    occ[0, :] = True  # the bottom row of the map
    grid = GridMap(occ, 0.1, (-1.0, -0.5), start_pose=(0.5, 0.5, 0.0))
    save_ros_map(grid, tmp_path / "m.yaml")
    raw = (tmp_path / "m.pgm").read_bytes()
    assert raw.startswith(b"P5\n30 20\n255\n")
    img = np.asarray(Image.open(tmp_path / "m.pgm"))
    assert img.shape == (20, 30)
    assert (img[-1] == 0).all() and (img[:-1] == 254).all()  # the image's last row is the map's bottom
    doc = yaml.safe_load((tmp_path / "m.yaml").read_text())
    assert doc["image"] == "m.pgm" and doc["origin"] == [-1.0, -0.5, 0.0] and doc["negate"] == 0
    assert {"resolution", "occupied_thresh", "free_thresh", "mode"} <= set(doc)


def test_json_round_trip_of_a_builtin_world_rasterises_identically(tmp_path):
    path = save_json_walls(builtin_walls("env3"), tmp_path / "env3.json")
    grid = load_json_walls(path)
    ref = builtin_map("env3")
    np.testing.assert_array_equal(grid.occupancy, ref.occupancy)
    assert grid.origin == ref.origin and grid.start_pose == ref.start_pose
    assert load_map(path).name == "env3"


# ----------------------------------------------------------------------------- ROS conventions


def test_ros_rows_are_flipped_and_origin_is_the_lower_left_corner(tmp_path):
    img = room()
    img[2, 2] = 0  # a dark pixel near the image's top-left
    path = write_ros(tmp_path, img, origin=[-1.0, -2.0, 0.0])
    grid = load_ros_map(path, start_pose=(0.0, -1.0, 0.0))
    assert grid.shape == (40, 40) and grid.origin == (-1.0, -2.0)
    assert grid.occupancy[37, 2] and not grid.occupancy[2, 2]
    assert grid.world_to_cell(-1.0 + 2.5 * 0.05, -2.0 + 37.5 * 0.05) == (37, 2)


def test_ros_thresholds_unknown_is_occupied_and_negate(tmp_path):
    img = room()
    # p = (255 - v) / 255: 0 -> 1 (occupied), 100 -> 0.61 and 200 -> 0.22 (unknown),
    # 230 -> 0.098 and 255 -> 0 (free).
    values = [0, 100, 200, 230, 255]
    img[3, 3:8] = values
    grid = load_ros_map(write_ros(tmp_path, img), start_pose=(1.0, 1.0, 0.0))
    np.testing.assert_array_equal(grid.occupancy[36, 3:8], [True, True, True, False, False])
    # negate: p = v / 255, the free room becomes occupied, so the test pixels sit in a dark room.
    inv = 255 - room()
    inv[3, 3:8] = values
    grid = load_ros_map(write_ros(tmp_path, inv, stem="neg", negate=1), start_pose=(1.0, 1.0, 0.0))
    np.testing.assert_array_equal(grid.occupancy[36, 3:8], [False, True, True, True, True])
    # trinary / scale agree on a boolean grid; raw reads percentages and > 100 as unknown.
    raw = np.zeros((40, 40), np.uint8)
    raw[:2], raw[-2:], raw[:, :2], raw[:, -2:] = 100, 100, 100, 100
    raw[3, 3:8] = [0, 10, 50, 100, 255]
    grid = load_ros_map(write_ros(tmp_path, raw, stem="raw", mode="raw"), start_pose=(1.0, 1.0, 0.0))
    np.testing.assert_array_equal(grid.occupancy[36, 3:8], [False, False, True, True, True])
    assert grid.occupancy[0].all()


def test_ros_reads_png_and_colour(tmp_path):
    rgb = np.stack([room()] * 3, axis=-1)
    rgb[3, 3] = (255, 0, 0)  # mean 85: p = 0.67 > 0.65, occupied
    Image.fromarray(rgb).save(tmp_path / "c.png")
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"image": "c.png", **ROS_KEYS}))
    grid = load_ros_map(path, start_pose=(1.0, 1.0, 0.0))
    assert grid.occupancy[36, 3] and not grid.occupancy[36, 4]


# ----------------------------------------------------------------------------- plain images and JSON


def test_plain_image_dark_is_occupied(tmp_path):
    img = room()
    img[3, 3], img[3, 4] = 100, 160  # darkness 0.61 (occupied), 0.37 (free)
    Image.fromarray(img).save(tmp_path / "p.png")
    grid = load_image_map(tmp_path / "p.png", resolution=0.1, origin=(-2.0, -2.0))
    assert grid.resolution == 0.1 and grid.origin == (-2.0, -2.0) and grid.start_pose == (0.0, 0.0, 0.0)
    assert grid.occupancy[36, 3] and not grid.occupancy[36, 4]
    assert not load_image_map(tmp_path / "p.png", 0.1, threshold=0.7, origin=(-2.0, -2.0)).occupancy[36, 3]
    dark_room = 255 - room()
    Image.fromarray(dark_room).save(tmp_path / "n.png")
    grid = load_image_map(tmp_path / "n.png", 0.1, origin=(-2.0, -2.0), negate=True)
    assert grid.occupancy[0].all() and not grid.occupancy[20, 20]
    via = load_map(tmp_path / "p.png", resolution=0.1, origin=(-2.0, -2.0))
    np.testing.assert_array_equal(via.occupancy, load_image_map(tmp_path / "p.png", 0.1, origin=(-2.0, -2.0)).occupancy)


def test_json_formats_and_defaults(tmp_path):
    square = [
        {"type": "box", "x0": -1, "y0": -1, "x1": 1, "y1": -1},
        {"type": "box", "x0": 1, "y0": -1, "x1": 1, "y1": 1, "T": 0.15},
        {"type": "box", "x0": 1, "y0": 1, "x1": -1, "y1": 1, "thickness": 0.15, "name": "top", "L": 2.0},
        {"type": "segment", "x0": -1, "y0": 1, "x1": -1, "y1": -1},
        {"type": "cylinder", "cx": 0.5, "cy": 0.5, "r": 0.1},
    ]
    (tmp_path / "bare.json").write_text(json.dumps(square))
    bare = load_json_walls(tmp_path / "bare.json")
    assert bare.resolution == 0.05 and bare.start_pose == (0.0, 0.0, 0.0) and bare.name == "bare"
    doc = {"walls": square, "start_pose": [-0.5, -0.5, 1.0], "resolution": 0.1, "margin": 0.0}
    (tmp_path / "full.json").write_text(json.dumps(doc))
    full = load_json_walls(tmp_path / "full.json")
    assert full.resolution == 0.1 and full.start_pose == (-0.5, -0.5, 1.0)
    assert full.extent == pytest.approx((-1.1, 1.1, -1.1, 1.1))
    assert load_json_walls(tmp_path / "full.json", resolution=0.05).resolution == 0.05
    assert load_map(tmp_path / "full.json", start_pose=(0.0, 0.0, 0.0)).start_pose == (0.0, 0.0, 0.0)
    # The walls close the square: nothing reachable touches the margin.
    assert bare.reachable().sum() * 0.05**2 == pytest.approx(1.85**2 - math.pi * 0.01, rel=0.03)


def test_load_map_dispatch(tmp_path):
    assert load_map("env1") is builtin_map("env1")
    assert load_map("env2", resolution=0.1).resolution == 0.1
    assert load_map("env3", start_pose=(0.0, -1.0, 0.5)).start_pose == (0.0, -1.0, 0.5)
    path = save_ros_map(builtin_map("round"), tmp_path / "r.yaml")
    assert load_map(path).shape == builtin_map("round").shape
    yml = tmp_path / "r2.yml"
    yml.write_text(path.read_text())
    assert load_map(str(yml)).shape == builtin_map("round").shape


# ----------------------------------------------------------------------------- errors


def test_missing_files(tmp_path):
    for name in ("none.yaml", "none.json", "none.png"):
        resolution = 0.05 if name.endswith(".png") else None
        expect_error(lambda: load_map(tmp_path / name, resolution=resolution), name, "not found")
    path = write_ros(tmp_path, room(), image="elsewhere.pgm")
    expect_error(lambda: load_ros_map(path), "map.yaml", "elsewhere.pgm", "not found")


def test_unreadable_and_corrupt_images(tmp_path):
    (tmp_path / "junk.pgm").write_bytes(b"this is not an image at all")
    path = write_ros(tmp_path, room(), image="junk.pgm")
    expect_error(lambda: load_ros_map(path), "junk.pgm", "cannot read the image")
    Image.fromarray(room()).save(tmp_path / "t.png")
    data = (tmp_path / "t.png").read_bytes()
    (tmp_path / "t.png").write_bytes(data[: len(data) // 2])
    expect_error(lambda: load_image_map(tmp_path / "t.png", 0.05, origin=(-1, -1)), "t.png", "cannot read the image")
    Image.fromarray(np.full((40, 40), 60000, np.uint16)).save(tmp_path / "deep.png")
    expect_error(lambda: load_image_map(tmp_path / "deep.png", 0.05), "deep.png", "not supported")
    (tmp_path / "d.yaml").mkdir()
    expect_error(lambda: load_ros_map(tmp_path / "d.yaml"), "d.yaml", "directory")


def test_yaml_shape_and_keys(tmp_path):
    bad = tmp_path / "list.yaml"
    bad.write_text("- image: a.pgm\n- resolution: 0.05\n")
    expect_error(lambda: load_ros_map(bad), "list.yaml", "mapping")
    broken = tmp_path / "broken.yaml"
    broken.write_text("image: [a.pgm\nresolution: 0.05\n")
    expect_error(lambda: load_ros_map(broken), "broken.yaml", "not valid YAML")
    path = write_ros(tmp_path, room(), stem="nokeys", resolution=None, free_thresh=None)
    msg = expect_error(lambda: load_ros_map(path), "nokeys.yaml", "missing", "resolution", "free_thresh")
    assert "origin" not in msg


@pytest.mark.parametrize(
    "keys, words",
    [
        ({"resolution": 0.0}, ["resolution", "> 0"]),
        ({"resolution": -0.05}, ["resolution", "> 0"]),
        ({"resolution": "0.05"}, ["resolution", "number"]),
        ({"occupied_thresh": 1.5}, ["occupied_thresh", "[0, 1]"]),
        ({"free_thresh": -0.1}, ["free_thresh", "[0, 1]"]),
        ({"free_thresh": 0.9}, ["free_thresh", "exceeds"]),
        ({"origin": [0.0, 0.0, 0.5]}, ["yaw", "not supported"]),
        ({"origin": "0 0 0"}, ["origin"]),
        ({"negate": 2}, ["negate"]),
        ({"mode": "fancy"}, ["mode", "trinary"]),
        ({"image": 3}, ["image"]),
        ({"start_pose": [1.0]}, ["start_pose"]),
    ],
)
def test_yaml_bad_values(tmp_path, keys, words):
    path = write_ros(tmp_path, room(), stem="badval", **keys)
    start = None if "start_pose" in keys else (1.0, 1.0, 0.0)
    expect_error(lambda: load_ros_map(path, start_pose=start), "badval.yaml", *words)


def test_no_free_space_and_bad_start_poses(tmp_path):
    path = write_ros(tmp_path, np.zeros((20, 20), np.uint8), stem="black")
    expect_error(lambda: load_ros_map(path), "black.yaml", "no free space")
    path = write_ros(tmp_path, room(), stem="box")  # 2 m x 2 m from (0, 0), walls 0.1 m thick
    expect_error(lambda: load_ros_map(path), "box.yaml", "inside an obstacle")  # (0, 0): the corner wall
    expect_error(lambda: load_ros_map(path, start_pose=(5.0, 1.0, 0.0)), "box.yaml", "outside the map")
    expect_error(lambda: load_ros_map(path, start_pose=(0.05, 1.0, 0.0)), "box.yaml", "inside an obstacle")
    expect_error(lambda: load_ros_map(path, start_pose=(0.2, 1.0, 0.0)), "box.yaml", "closer than")
    assert load_ros_map(path, start_pose=(1.0, 1.0, 0.0)).start_pose == (1.0, 1.0, 0.0)
    expect_error(lambda: load_ros_map(path, start_pose=(1.0, "a", 0.0)), "box.yaml", "start_pose")
    Image.fromarray(room()).save(tmp_path / "img.png")
    # (0, 0) lies 0.05 m right of the left wall's face.
    expect_error(lambda: load_image_map(tmp_path / "img.png", 0.05, origin=(-0.15, -1.0)), "img.png", "closer than")
    walls = [{"type": "box", "x0": 0.0, "y0": 0.2, "x1": 1.0, "y1": 0.2}]  # face at y = 0.125
    (tmp_path / "near.json").write_text(json.dumps(walls))
    expect_error(lambda: load_json_walls(tmp_path / "near.json"), "near.json", "closer than")
    expect_error(lambda: load_map("env1", start_pose=(0.0, 0.55, 0.0)), "builtin:env1", "closer than")


def test_plain_image_bad_values(tmp_path):
    Image.fromarray(room()).save(tmp_path / "v.png")
    expect_error(lambda: load_image_map(tmp_path / "v.png", 0.0), "v.png", "resolution", "> 0")
    expect_error(lambda: load_image_map(tmp_path / "v.png", 0.05, threshold=1.2), "v.png", "threshold", "[0, 1]")
    expect_error(lambda: load_map(tmp_path / "v.png"), "v.png", "needs its resolution")


@pytest.mark.parametrize(
    "text, words",
    [
        ("{not json", ["not valid JSON", "line 1"]),
        ('"walls"', ["list of walls"]),
        ('{"wall": []}', ["'walls'", "wall"]),
        ('{"walls": [], "startpose": [0, 0, 0]}', ["unknown key", "startpose"]),
        ('{"walls": []}', ["empty"]),
        ('{"walls": {"type": "box"}}', ["'walls' must be a list"]),
        ('[{"type": "box", "x0": 0, "y0": 0}]', ["walls[0]", "x1", "y1"]),
        ('[{"type": "cylinder", "cx": 0}]', ["walls[0]", "cy", "r"]),
        ('[{"type": "triangle"}]', ["walls[0]", "unknown type", "triangle"]),
        ('[{"type": "box", "x0": "a", "y0": 0, "x1": 1, "y1": 0}]', ["walls[0].x0", "number"]),
        ('[{"type": "box", "x0": 1, "y0": 1, "x1": 1, "y1": 1}]', ["walls[0]", "endpoints"]),
        ('[{"type": "cylinder", "cx": 1, "cy": 1, "r": -1}]', ["walls[0]", "radius"]),
        ('[{"type": "box", "x0": 0, "y0": 1, "x1": 1, "y1": 1, "T": 0.1, "thickness": 0.2}]', ["two different"]),
        ('{"walls": [{"x0": 0, "y0": 1, "x1": 1, "y1": 1}], "resolution": 0}', ["resolution", "> 0"]),
        ('{"walls": [{"x0": 0, "y0": 1, "x1": 1, "y1": 1}], "margin": -1}', ["margin"]),
        ('{"walls": [{"x0": 0, "y0": 1, "x1": 1, "y1": 1}], "start_pose": "origin"}', ["start_pose"]),
    ],
)
def test_json_bad_inputs(tmp_path, text, words):
    (tmp_path / "bad.json").write_text(text)
    expect_error(lambda: load_json_walls(tmp_path / "bad.json"), "bad.json", *words)


def test_unknown_suffix_and_unknown_name(tmp_path):
    (tmp_path / "map.txt").write_text("hello")
    expect_error(lambda: load_map(tmp_path / "map.txt"), "map.txt", "unknown map file suffix", ".yaml", "env1")
    expect_error(lambda: load_map("env9"), "env9", "built-in", "env1, env2, env3, round")
    path = save_ros_map(builtin_map("env1"), tmp_path / "e.yaml")
    expect_error(lambda: load_map(path, resolution=0.1), "e.yaml", "resolution")


def test_a_map_above_the_stated_size_warns_once_with_the_speed_to_expect():
    import warnings

    from activeslam.world.maps import LARGE_MAP_CELLS, LargeMapWarning, large_map_note, to_map_data

    side = int(LARGE_MAP_CELLS**0.5) + 1
    occ = np.zeros((side, side), bool)
    occ[0, :] = True
    big = GridMap(occupancy=occ, resolution=0.05, origin=(0.0, 0.0), start_pose=(1.0, 1.0, 0.0), source="big.png")
    note = large_map_note(big)
    assert note.startswith(f"big.png: {side} x {side} = {side * side:,} cells") and "env-steps/s" in note
    small = GridMap(occupancy=occ[: side // 2], resolution=0.05, origin=(0.0, 0.0), start_pose=(1.0, 1.0, 0.0))
    assert large_map_note(small) is None
    with pytest.warns(LargeMapWarning, match="big.png"):
        to_map_data(big)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        to_map_data(small)
