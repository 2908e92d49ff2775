"""The per-map form of ``--maps``: ``MAP[@RES][@X:Y:THETA]`` (activeslam.evaluation.parse_map_spec,
load_grid; experiments/evaluate.py), checked before anything is evaluated."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from activeslam.evaluation import EvaluationError, MapSpec, load_grid, parse_map_spec
from activeslam.runs.config import ExperimentConfig
from activeslam.world.io import load_map, save_ros_map
from experiments import evaluate as evaluate_cli


@pytest.fixture
def room(tmp_path):
    img = np.full((60, 80), 255, np.uint8)
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    img[20:40, 40:44] = 0
    path = tmp_path / "room.png"
    Image.fromarray(img).save(path)
    return str(path)


@pytest.mark.parametrize("text, map_, resolution, pose", [
    ("env1", "env1", None, None),
    ("room.png@0.05", "room.png", 0.05, None),
    ("room.png@0.05@1:1:0", "room.png", 0.05, (1.0, 1.0, 0.0)),
    ("room.png@1:1:-1.5e-1@0.05", "room.png", 0.05, (1.0, 1.0, -0.15)),  # either order
    ("env1@-2:0:1.57", "env1", None, (-2.0, 0.0, 1.57)),  # the --help example
    (" maps/a b.yaml@1:2:3 ", "maps/a b.yaml", None, (1.0, 2.0, 3.0)),
])
def test_the_form_parses(text, map_, resolution, pose):
    assert parse_map_spec(text) == MapSpec(text.strip(), map_, resolution, pose)


def test_an_image_map_with_its_resolution_is_the_training_flags_map(room, tmp_path):
    # Without a start pose the start is (0, 0, 0), the image's lower-left corner: a map without
    # a wall there, to load room.png@0.05 as such.
    img = np.full((60, 80), 255, np.uint8)
    img[20:40, 40:44] = 0
    Image.fromarray(img).save(tmp_path / "open.png")
    open_map = str(tmp_path / "open.png")
    for spec, flags in [(f"{open_map}@0.05", dict(resolution=0.05)),
                        (f"{room}@0.05@1:1:0", dict(resolution=0.05, start_pose=(1.0, 1.0, 0.0))),
                        (f"{room}@1.5:1:3.14@0.05", dict(resolution=0.05, start_pose=(1.5, 1.0, 3.14)))]:
        got = load_grid(spec)
        # --map room.png --resolution 0.05 [--start-pose X,Y,THETA] of experiments.train
        want = ExperimentConfig(map=parse_map_spec(spec).map, **flags).grid()
        np.testing.assert_array_equal(got.occupancy, want.occupancy)
        fields = [f.name for f in dataclasses.fields(want) if f.name != "occupancy"]
        assert [getattr(got, f) for f in fields] == [getattr(want, f) for f in fields]


def test_a_start_pose_replaces_a_builtin_or_a_yaml_maps_own(room, tmp_path):
    assert load_grid("env1@-2:0:1.57").start_pose == (-2.0, 0.0, 1.57)
    np.testing.assert_array_equal(load_grid("env1@-2:0:1.57").occupancy, load_map("env1").occupancy)
    # A ROS YAML's start_pose key (an activeslam extension) is the start unless the item gives one.
    yaml = str(save_ros_map(load_map(room, resolution=0.05, start_pose=(1.0, 1.0, 0.5)), tmp_path / "room.yaml"))
    assert load_grid(yaml).start_pose == (1.0, 1.0, 0.5)
    assert load_grid(f"{yaml}@3:1:0").start_pose == (3.0, 1.0, 0.0)


def test_a_file_whose_name_holds_an_at_is_taken_whole(tmp_path, room):
    odd = tmp_path / "room@2.png"
    odd.write_bytes(Path(room).read_bytes())
    assert parse_map_spec(str(odd)) == MapSpec(str(odd), str(odd))


@pytest.mark.parametrize("item, words", [
    ("{room}@abc", "a resolution is one @RES (metres per pixel, a number > 0), got @abc"),
    ("{room}@0", "a resolution is one @RES"),
    ("{room}@-0.05", "a resolution is one @RES"),
    ("{room}@inf", "a resolution is one @RES"),
    ("{room}@0.05@0.05", "a resolution is one @RES"),
    ("{room}@0.05@1:2", "a start pose is one @X:Y:THETA (three numbers, metres and radians), got @1:2"),
    ("{room}@0.05@1:1:x", "a start pose is one @X:Y:THETA"),
    ("env1@nan:0:0", "a start pose is one @X:Y:THETA"),
    ("env1@1:1:0@1:1:0", "a start pose is one @X:Y:THETA"),
    ("env1@", "a resolution is one @RES"),
    ("@0.05", "no map before '@'"),
    ("{room}", "needs its resolution in metres per pixel"),
    ("{room}@0.1@1:1:0", "the SLAM needs 0.05 m cells, the map has 0.1 m"),
    ("{room}@0.05@0:0:0", "start pose (0.000, 0.000) lies inside an obstacle"),
    ("{yaml}@0.05", "a ROS map's resolution is set by its YAML file"),
])
def test_bad_items_stop_evaluate_with_one_line_before_anything_runs(room, tmp_path, capsys, item, words):
    yaml = str(save_ros_map(load_map(room, resolution=0.05, start_pose=(1.0, 1.0, 0.0)), tmp_path / "r.yaml"))
    item = item.format(room=room, yaml=yaml)
    out = tmp_path / "results.json"
    # No training run is needed to find a bad map item: maps are checked first.
    argv = ["--workdir", str(tmp_path / "no_run"), "--maps", f"env1,{item}", "--out", str(out)]
    assert evaluate_cli.main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and not out.exists()
    assert captured.err.startswith(f"error: --maps {item!r}: ") and captured.err.count("\n") == 1
    assert words in captured.err
    with pytest.raises(EvaluationError, match="^--map "):
        load_grid(item, "--map")


def test_the_form_is_in_the_help_and_in_file_names(room):
    text = " ".join(evaluate_cli.parser().format_help().split())
    assert "MAP[@RES][@X:Y:THETA]" in text and "room.png@0.05" in text and "start_pose" in text
    assert "--video DIR" in text
    assert evaluate_cli._safe_map("env1") == "env1"
    assert evaluate_cli._safe_map("maps/room.png@0.05@1:1:-0.5") == "room_0_05_1_1_-0_5"
    assert evaluate_cli._safe_map(f"{room}@0.05") == "room_0_05"
