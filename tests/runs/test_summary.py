"""The training summary's baseline row and update counts, curves.png, and own maps from the CLI."""

import json

import numpy as np
import pytest
from PIL import Image

from activeslam.runs.config import ConfigError, ExperimentConfig
from activeslam.runs.experiment import HEURISTIC_LABEL, format_summary, run_experiment


def test_summary_has_the_heuristic_on_the_same_episodes_update_counts_and_a_warning(tmp_path):
    lines = []
    out = run_experiment(ExperimentConfig(episodes=2, seeds=2, eval_episodes=2, chunk_steps=200), str(tmp_path),
                         progress=False, print_fn=lines.append)
    assert [r["updates"] for r in out["runs"]] == [0, 0]  # fewer env steps than learning_starts
    base = out["baseline"]
    assert base["agent"] == HEURISTIC_LABEL and 0 <= base["success_rate"] <= 1 and base["steps"] > 0
    table = lines[-1]
    assert HEURISTIC_LABEL in table and "| updates |" in table
    assert table.count("made 0 gradient updates") == 2
    stored = json.loads((tmp_path / "summary.json").read_text())
    assert stored["baseline"] == base
    with Image.open(tmp_path / "curves.png") as png:
        assert png.format == "PNG" and min(png.size) > 100


def test_the_table_prints_the_baseline_row_and_warns_only_at_zero_updates():
    """format_summary on hand-made numbers: the baseline row shows the baseline's numbers, not
    the run's, and a run with updates gets no warning."""
    summary = {"map": "env1", "episodes": 1, "eval_episodes": 1, "wall_s": 0.0,
               "runs": [{"agent": "dqn", "seed": 0, "success_rate": 0.0, "return": -5.0, "steps": 100.0,
                         "collision_rate": 0.0, "train_episodes": 1, "env_steps": 10, "updates": 7}],
               "baseline": {"agent": HEURISTIC_LABEL, "success_rate": 1.0, "return": 361.9, "steps": 500.0,
                            "collision_rate": 0.0}}
    text = format_summary(summary)
    assert "| heuristic (no learning) | same episodes | 100.0 | 500 | 361.9 | 0 |" in text
    assert "gradient updates" not in text  # 7 updates: no warning


def _room(path):
    img = np.full((60, 80), 255, np.uint8)
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    img[20:40, 40:44] = 0
    Image.fromarray(img).save(path)


@pytest.mark.slow
def test_train_on_an_own_image_map_with_resolution_and_start_pose(tmp_path):
    from experiments.train import main

    _room(tmp_path / "room.png")
    work = tmp_path / "run"
    rc = main(["--map", str(tmp_path / "room.png"), "--resolution", "0.05", "--start-pose", "1,1,0", "--episodes", "1",
               "--seeds", "1", "--eval-episodes", "1", "--chunk-steps", "200", "--no-progress", "--workdir", str(work)])
    assert rc == 0
    stored = json.loads((work / "config.json").read_text())
    assert stored["resolution"] == 0.05 and stored["start_pose"] == [1.0, 1.0, 0.0]
    grid = ExperimentConfig(**stored).grid()
    assert grid.occupancy.shape == (60, 80) and tuple(grid.start_pose) == (1.0, 1.0, 0.0)


@pytest.mark.parametrize("kw, words", [
    (dict(map="ROOM"), "needs its resolution"),
    (dict(map="ROOM", resolution=0.05, start_pose=(0.05, 1.0, 0.0)), "closer than the robot's clearance"),
    (dict(map="ROOM", resolution=-1.0), "--resolution must be"),
    (dict(map="ROOM", resolution=0.05, threshold=1.5), "--threshold must be in [0, 1)"),
    (dict(start_pose=(0.0, float("nan"), 0.0)), "--start-pose needs three finite numbers"),
])
def test_own_map_flags_are_checked(tmp_path, kw, words):
    _room(tmp_path / "room.png")
    if kw.get("map") == "ROOM":
        kw = dict(kw, map=str(tmp_path / "room.png"))
    with pytest.raises(ConfigError) as err:
        ExperimentConfig(**kw).validate()
    assert words in str(err.value) and "\n" not in str(err.value)
