"""One greedy episode drawn as a GIF (experiments/render.py, activeslam.evaluation.record_episode,
activeslam.viz.episode), checked against the evaluation's rollout of the same episode."""

import math

import numpy as np
import pytest
from PIL import Image

from activeslam.evaluation import evaluate_workdirs, record_episode
from activeslam.runs.checkpoints import load_policy
from activeslam.viz.episode import frame_size
from experiments import render

START = (1.0, 1.0, 0.0)
SEED = 3


def _room(path):
    """A 5 m x 7 m room with a pillar: tabular Q-learning after two episodes crosses it in a
    few dozen decisions, then hits a wall."""
    img = np.full((100, 140), 255, np.uint8)
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    img[40:60, 70:76] = 0
    Image.fromarray(img).save(path)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    from experiments.train import main

    root = tmp_path_factory.mktemp("render")
    _room(root / "room.png")
    work = root / "run"
    rc = main(["--agent", "qlearning", "--map", str(root / "room.png"), "--resolution", "0.05", "--start-pose",
               ",".join(map(str, START)), "--episodes", "2", "--seeds", "1", "--chunk-steps", "64",
               "--eval-episodes", "1", "--eval-every", "0", "--checkpoint-every", "2", "--no-progress",
               "--workdir", str(work)])
    assert rc == 0
    return str(work), str(root / "room.png")


@pytest.fixture(scope="module")
def record(workdir):
    """The episode render draws by default (the training map, run 0), every 2 decisions."""
    return record_episode(load_policy(workdir[0]), seed=SEED, every=2)


@pytest.mark.slow
def test_render_writes_one_frame_per_two_decisions_and_the_last(workdir, record, tmp_path, capsys):
    out = tmp_path / "sub" / "episode.gif"
    assert render.main([workdir[0], "--out", str(out), "--seed", str(SEED), "--every", "2", "--fps", "20"]) == 0
    assert f"{out}: {1 + math.ceil(record.steps / 2)} frames" in capsys.readouterr().out
    with Image.open(out) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == 1 + math.ceil(record.steps / 2) == len(record.frame_steps)
        h, w = frame_size(record)
        assert gif.size == (w, h) == (800, round(400 * 100 / 140) + 56)  # two 400 px panels, 100 x 140 cells
        assert gif.info["duration"] == 50 and gif.info["loop"] == 0


def test_the_recorded_episodes_are_the_evaluations_episodes(workdir, record):
    assert record.map_name.endswith("room.png") and record.grid.start_pose == START
    np.testing.assert_array_equal(record.pose[0], START)
    assert 3 <= record.steps < record.max_steps == 500  # the agent moves, then collides
    assert record.collision
    assert record.extrinsic_return == pytest.approx(record.extrinsic_reward.sum(), abs=1e-4)
    records = [record, record_episode(load_policy(workdir[0]), seed=SEED, episode=1, every=2)]
    # Episodes 0 and 1 of evaluate_workdirs' lockstep program (a while_loop over R x N episodes),
    # on the same map written in the per-map form: the same keys, the same episodes.
    spec = f"{workdir[1]}@0.05@{':'.join(map(str, START))}"
    results = evaluate_workdirs([workdir[0]], [spec], 2, seed=SEED, keep_trajectories=2, print_fn=None)
    entry = results["maps"][spec]
    assert entry["start_pose"] == list(START)
    agent = entry["agents"]["qlearning"]
    assert agent["seeds"][0]["steps"] == np.mean([r.steps for r in records])
    assert agent["seeds"][0]["return"] == pytest.approx(np.mean([r.extrinsic_return for r in records]), abs=1e-4)
    for r, traj in zip(records, agent["trajectories"]):
        assert traj["steps"] == r.steps and traj["collision"] == r.collision
        np.testing.assert_array_equal(r.action, traj["action"])
        np.testing.assert_allclose(r.pose[1:], traj["pose"], atol=1e-5)
        # The filter's numbers agree to float precision only: XLA compiles a batch of one
        # episode differently from a batch of two, and the scan matcher amplifies last bits.
        np.testing.assert_allclose(r.slam_pose[1:], traj["slam_pose"], atol=1e-4)
        np.testing.assert_allclose(r.sigma[1:].reshape(-1, 9), traj["sigma"], atol=1e-6)
    assert not np.array_equal(records[0].ranges, records[1].ranges)  # two episodes, two noise streams


def test_frames_hold_the_best_particles_growing_map(record):
    n = record.steps
    np.testing.assert_array_equal(record.frame_steps, np.minimum(np.arange(len(record.frame_steps)) * 2, n))
    assert record.frame_steps[-1] == n
    f = len(record.frame_steps)
    assert record.occupied.shape[0] == record.known.shape[0] == record.swept.shape[0] == f
    assert record.particles.shape == (n + 1, 5, 3) and record.sigma.shape == (n + 1, 3, 3)
    # The filter starts at the true start pose, every particle on it, Σ = 0.
    np.testing.assert_allclose(record.particles[0], np.broadcast_to(START, (5, 3)), atol=1e-6)
    np.testing.assert_array_equal(record.sigma[0], 0.0)
    known = record.known.sum((1, 2))
    assert known[0] > 0 and np.all(np.diff(known) >= 0)  # a visited cell stays known
    assert np.all(record.occupied <= record.known)
    assert np.all(np.diff(record.swept.sum((1, 2))) >= 0)
    assert np.all((0 <= record.best) & (record.best < 5))


@pytest.mark.parametrize("argv, words", [
    (["{missing}"], "WORKDIR {missing}: no such directory"),
    (["{empty}"], "holds no training run (no config.json)"),
    (["{work}", "--map", "env9"], "--map 'env9': "),
    (["{work}", "--map", "env1@0.05@1:2"], "--map 'env1@0.05@1:2': a start pose is one @X:Y:THETA"),
    (["{work}", "--map", "{png}"], "needs its resolution"),
    (["{work}", "--map", "{png}@1:1:0@0.1"], "the SLAM needs 0.05 m cells, the map has 0.1 m"),
    (["{work}", "--run", "1"], "--run 1: the workdir holds 1 run(s) (0: qlearning seed 0)"),
    (["{work}", "--out", "episode.mp4"], "--out episode.mp4: the animation is written as a GIF"),
    (["{work}", "--every", "0"], "--every must be >= 1"),
    (["{work}", "--fps", "0"], "--fps must be in (0, 50]"),
    (["{work}", "--set", "env.nope=1"], "nope"),
])
def test_bad_arguments_stop_with_one_line(workdir, tmp_path, capsys, argv, words):
    (tmp_path / "empty").mkdir()
    fill = dict(work=workdir[0], png=workdir[1], missing=str(tmp_path / "missing"), empty=str(tmp_path / "empty"))
    assert render.main([a.format(**fill) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert words.format(**fill) in err
