"""The experiment runner and its CLI: files, resume, validation, help, TensorBoard files."""

import csv
import glob
import json
import os
import shutil

import chex
import jax
import numpy as np
import pytest

from activeslam.runs.config import ConfigError, ExperimentConfig
from activeslam.runs.experiment import restore_experiment, run_experiment
from activeslam.runs.logs import tensorboard_writer
from experiments import train as train_cli

TINY = dict(agent="d3qn", map="env1", episodes=5, seeds=2, init="random", chunk_steps=16, eval_episodes=1,
            eval_every=3, checkpoint_every=1)


def rows(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("wall_s", "env_steps_per_s")} for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    work = tmp_path_factory.mktemp("full")
    return work, run_experiment(ExperimentConfig(**TINY), str(work), progress=False, print_fn=lambda s: None)


def test_a_resumed_run_ends_exactly_like_an_uninterrupted_one(full_run, tmp_path):
    cfg = ExperimentConfig(**TINY)
    full_dir, full = full_run
    part = tmp_path / "part"
    stopped = run_experiment(cfg, str(part), progress=False, stop_after_chunks=3, print_fn=lambda s: None)
    assert stopped["stopped_at_chunk"] == 3
    with open(part / "chunks.csv") as f:
        assert len(f.readlines()) == 1 + 3
    assert not (part / "summary.json").exists()
    # As if killed after logging the third chunk but before its checkpoint was complete:
    # the resumed run must drop that chunk's rows and redo it.
    saved = sorted(int(d) for d in os.listdir(part / "checkpoints") if d.isdigit())
    if saved[-1] == 3 and len(saved) > 1:
        shutil.rmtree(part / "checkpoints" / "3")
    assert max(int(d) for d in os.listdir(part / "checkpoints") if d.isdigit()) < 3
    resumed = run_experiment(cfg, str(part), resume=True, progress=False, print_fn=lambda s: None)
    chex.assert_trees_all_equal(jax.device_get(full["state"]), jax.device_get(resumed["state"]))
    assert rows(full_dir / "episodes.csv") == rows(part / "episodes.csv")
    assert rows(full_dir / "chunks.csv") == rows(part / "chunks.csv")
    assert [r["success_rate"] for r in full["runs"]] == [r["success_rate"] for r in resumed["runs"]]
    # The stored checkpoint restores to the same parameters.
    _, restored, labels = restore_experiment(str(part))
    assert labels == [("d3qn", 0), ("d3qn", 1)]
    chex.assert_trees_all_equal(jax.device_get(restored.agent.params), jax.device_get(full["state"].agent.params))


def test_workdir_contents(full_run):
    work, summary = full_run
    episodes = rows(work / "episodes.csv")
    assert sorted({(int(r["run"]), int(r["episode"])) for r in episodes}) == [(r, e) for r in (0, 1) for e in range(1, 6)]
    assert all(float(r["return"]) <= 500 for r in episodes)
    with open(work / "summary.json") as f:
        stored = json.load(f)
    assert [r["seed"] for r in stored["runs"]] == [0, 1] and stored["episodes"] == 5
    assert summary["state"].episodes.tolist() == [5, 5]
    assert "| d3qn | 0 |" in (work / "summary.md").read_text()
    (events,) = glob.glob(str(work / "tb" / "events.out.tfevents.*"))
    decoded = read_events(events)
    assert decoded[0]["file_version"] == "brain.Event:2"
    tags = {t for e in decoded for t in e["scalars"]}
    assert {"train/mean_return", "train/env_steps_per_s", "eval/eval_success_rate", "run0/return"} <= tags
    assert {json.dumps(sorted(os.listdir(work)))} == {json.dumps(sorted(
        ["checkpoints", "chunks.csv", "config.json", "curves.png", "episodes.csv", "learning.png", "summary.json",
         "summary.md", "tb"]))}


def read_events(path):
    """The events of a TensorBoard file, decoded with tensorboardX's own protos (TFRecord framing:
    u64 length, u32 CRC, payload, u32 CRC)."""
    import struct

    from tensorboardX.proto import event_pb2

    with open(path, "rb") as f:
        data = f.read()
    events, pos = [], 0
    while pos < len(data):
        (n,) = struct.unpack("<Q", data[pos : pos + 8])
        e = event_pb2.Event.FromString(data[pos + 12 : pos + 12 + n])
        events.append({"step": e.step, "file_version": e.file_version or None, "session_start": e.session_log.status == 1,
                       "scalars": {v.tag: v.simple_value for v in e.summary.value}})
        pos += 16 + n
    assert pos == len(data), "a truncated record"
    return events


def test_tensorboard_resume_drops_the_redone_steps(tmp_path):
    tb = tensorboard_writer(str(tmp_path), resume_step=7)
    tb.add_scalar("a", 1.5, 10)
    tb.add_scalar("b/c", -2.0, 10)
    tb.add_scalar("a", 3.25, 2**40)
    tb.close()
    (path,) = glob.glob(str(tmp_path / "events.out.tfevents.*"))
    events = [e for e in read_events(path) if e["scalars"] or e["session_start"]]
    assert [e["step"] for e in events] == [7, 10, 10, 2**40]
    assert events[0]["session_start"] and not events[1]["session_start"]
    assert events[1]["scalars"] == {"a": 1.5} and events[2]["scalars"] == {"b/c": -2.0}
    assert events[3]["scalars"] == {"a": 3.25}


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--agent", "a2c"], "--agent: unknown agent 'a2c'"),
        (["--eta", "0.1"], "--eta only applies to --reward aug"),
        (["--eta", "0", "--reward", "aug"], "--eta must be a finite number > 0"),
        (["--init-from", "nowhere"], "--init-from 'nowhere': no checkpointed training run there"),
        (["--criterion", "d"], "--criterion only applies to --reward aug"),
        (["--criterion", "x", "--reward", "aug"], "--criterion: unknown criterion 'x'"),
        (["--map", "nowhere.yaml"], "--map 'nowhere.yaml'"),
        (["--episodes", "0"], "--episodes must be >= 1"),
        (["--num-envs", "8"], "--num-envs needs --preset scaled"),
        (["--agent", "qlearning", "--init", "heuristic"], "--init applies to the deep agents"),
        (["--agent", "dqn,d3qn"], "cannot share one program"),
        (["--init", "zeros"], "--init: unknown initialisation 'zeros'"),
        (["--preset", "huge"], "--preset: unknown preset 'huge'"),
        (["--resume"], "--resume needs --workdir"),
    ],
)
def test_invalid_flags_fail_at_once_with_one_line_and_write_nothing(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    work = tmp_path / "w"
    code = train_cli.main(argv + (["--workdir", str(work)] if "--resume" not in argv else []))
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and message in err
    assert list(tmp_path.iterdir()) == []


def test_unparseable_values_and_existing_runs(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--episodes", "many"])
    assert exc.value.code == 2
    work = tmp_path / "w"
    work.mkdir()
    (work / "config.json").write_text("{}")
    assert train_cli.main(["--workdir", str(work)]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert train_cli.main(["--workdir", str(tmp_path / "empty"), "--resume"]) == 2
    assert "holds no run to resume" in capsys.readouterr().err


def test_resume_rejects_different_flags(full_run, capsys):
    work, _ = full_run
    assert train_cli.main(["--workdir", str(work), "--resume", "--episodes", "9"]) == 2
    assert "--episodes=9 differs from the run" in capsys.readouterr().err


def test_help_documents_every_flag(capsys):
    with pytest.raises(SystemExit):
        train_cli.main(["--help"])
    text = capsys.readouterr().out
    for flag in ["--agent", "--reward", "--criterion", "--map", "--episodes", "--seeds", "--seed", "--workdir",
                 "--preset", "--num-envs", "--updates-per-step", "--init", "--loss", "--chunk-steps",
                 "--eval-episodes", "--eval-every", "--checkpoint-every", "--resume", "--no-progress", "--eta",
                 "--init-from"]:
        assert flag in text
    for action in train_cli.parser()._actions:
        assert action.help, action.dest


def test_config_validation_names_the_problem():
    with pytest.raises(ConfigError, match="--seeds must be >= 1"):
        ExperimentConfig(seeds=0).validate()
    cfg = ExperimentConfig(agent="dqn,ddqn", preset="scaled").validate().resolved()
    assert cfg.num_envs == 1024 and cfg.updates_per_step == 4 and cfg.init == "heuristic"
    assert ExperimentConfig(agent="qlearning").resolved().init is None


def test_training_on_starts_from_the_source_and_checks_it(full_run, tmp_path, capsys):
    src, full = full_run
    base = dict(TINY, init=None, episodes=2, init_from=str(src))
    # The same agents and seed count are required; --init contradicts --init-from.
    for bad, message in [(dict(agent="dqn"), "holds d3qn, not dqn"), (dict(seeds=3), "pass --seeds 2"),
                         (dict(init="random"), "exclude each other")]:
        with pytest.raises(ConfigError, match=message):
            ExperimentConfig(**{**base, **bad}).validate()
    cfg = ExperimentConfig(**base)
    assert cfg.resolved().init is None
    from activeslam.runs.build import build

    trainer, keys, hypers, _ = build(cfg)
    runs, _ = trainer.init(keys, hypers, full["state"].agent)
    # Parameters and optimiser statistics come from the source; the replay starts empty.
    chex.assert_trees_all_equal(jax.device_get(runs.agent.params), jax.device_get(full["state"].agent.params))
    chex.assert_trees_all_equal(jax.device_get(runs.agent.opt_state), jax.device_get(full["state"].agent.opt_state))
    assert np.all(np.asarray(runs.agent.replay.size) == 0) and np.all(np.asarray(runs.agent.updates) == 0)
    assert trainer.config.epsilon_start == trainer.config.epsilon_end  # exploration is over
    work = tmp_path / "on"
    assert train_cli.main(["--agent", "d3qn", "--map", "env2", "--episodes", "2", "--seeds", "2", "--chunk-steps",
                           "16", "--eval-episodes", "1", "--init-from", str(src), "--workdir", str(work),
                           "--no-progress"]) == 0
    assert json.loads((work / "config.json").read_text())["init_from"] == str(src)
    with open(work / "episodes.csv") as f:
        epsilons = [float(r["epsilon"]) for r in csv.DictReader(f)]
    assert epsilons and np.allclose(epsilons, 0.02)


@pytest.mark.slow
def test_aug_reward_trains_on_the_slam_env_and_logs_rf_beside_it(tmp_path):
    cfg = ExperimentConfig(agent="qlearning", reward="aug", map="env1", episodes=3, seeds=1, chunk_steps=64,
                           eval_episodes=1, eval_every=0)
    r = cfg.resolved()
    assert (r.criterion, r.eta) == ("entropy", 1.0)  # the paper's Sec. 4.1 for tabular Q-learning
    assert ExperimentConfig(reward="aug").resolved().criterion == "d"
    assert ExperimentConfig(reward="aug").resolved().eta == 0.01
    run_experiment(cfg, str(tmp_path / "aug"), progress=False, print_fn=lambda s: None)
    with open(tmp_path / "aug" / "episodes.csv") as f:
        eps = list(csv.DictReader(f))
    assert len(eps) >= 3
    for e in eps:
        ret, learn, n = float(e["return"]), float(e["learn_return"]), int(e["length"])
        # R_F alone takes values in {1, -0.05, -100}; the learner's return adds tanh(1 / exp(H)) on
        # each non-collision step, so the two differ by at most one per such step.
        steps_ok = n - int(e["collision"])
        assert abs(learn - ret) <= steps_ok + 1e-3
        assert learn != ret
    # The filter's entropy at every step, per episode, and R_aug's term recomputed from it.
    from activeslam.runs.logs import load_step_logs

    per_episode = load_step_logs(str(tmp_path / "aug"), "entropy")[0]
    assert [len(v) for v in per_episode] == [int(e["length"]) for e in eps]
    for e, h in zip(eps, per_episode):
        bonus = np.tanh(1.0 / np.exp(h.astype(np.float64)))  # the entropy's reward form, exp(H)
        if int(e["collision"]):
            bonus = bonus[:-1]
        np.testing.assert_allclose(float(e["learn_return"]) - float(e["return"]), bonus.sum(), rtol=1e-3, atol=1e-2)


@pytest.mark.slow
def test_the_progress_bar_moves_inside_chunks_and_evaluations_and_changes_nothing(full_run, tmp_path, capsys):
    # Chunks of 600 steps: the trainer reports every 256 env steps inside each.
    cfg = ExperimentConfig(**dict(TINY, chunk_steps=600, eval_every=1))
    out = run_experiment(cfg, str(tmp_path / "bar"), progress=True, print_fn=lambda s: None)
    err = capsys.readouterr().err
    redraws = [r for r in err.replace("\n", "\r").split("\r") if r.strip()]
    chunks = len(rows(tmp_path / "bar" / "chunks.csv"))
    assert len(redraws) > 2 * chunks
    assert "evaluating: decision 25 of 500" in err and "final evaluation: decision" in err
    # The run's numbers do not depend on the chunk length nor on the reports.
    chex.assert_trees_all_equal(jax.device_get(out["state"].agent.params), jax.device_get(full_run[1]["state"].agent.params))
