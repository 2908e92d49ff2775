"""A short training run's numbers, recorded before the package was re-layered: the same
seeds give the same episodes, evaluations and updates. The augmented run's R_aug numbers
were recorded again when the filter took gmapping's update schedule (its Σ changed; its R_F
episodes did not).

XLA's CPU numerics differ between CPU models (another vector width, another summation
order), and learning amplifies the last bit: on two AMD EPYC machines of this project the
training episodes, the first update's loss and every episode before it agree, while after
500 and 1,000 updates the loss differs by 0.8 and 2.8 %, the mean Q by 0.1 and 0.5 %, the
next episodes' return by tens of points, and a 500-step greedy R_aug return (a sum of
tanh(eta / D-opt) terms) by 0.3 %. On a third (2026-12-20), the augmented run's greedy
evaluation after its 27 updates turned one decision the other way and collided at step 289,
after reaching 95 % coverage (return 80.9 against 307.9; its training episodes agreed). So
what comes before the learning is pinned exactly (or to 1e-4 for a loss), what comes after
it to the stated tolerances, and a greedy episode's length and return after learning not at
all (only whether it succeeded)."""

from __future__ import annotations

import csv
import os

import numpy as np
import pytest

from activeslam.runs.config import ExperimentConfig
from activeslam.runs.experiment import run_experiment

RF_RUNS = [{"success_rate": 1.0, "return": 367.70025634765625, "steps": 500.0, "env_steps": 105}, {"success_rate": 1.0, "return": 367.70025634765625, "steps": 500.0, "env_steps": 162}]
RF_EPISODES = [["-96.5999984741211", "-96.5999984741211", "17"], ["-96.94999694824219", "-96.94999694824219", "24"], ["-99.5999984741211", "-99.5999984741211", "14"], ["-97.5", "-97.5", "14"], ["-94.0", "-94.0", "28"], ["-97.19999694824219", "-97.19999694824219", "8"], ["-88.95000457763672", "-88.95000457763672", "32"], ["-94.80000305175781", "-94.80000305175781", "23"], ["-95.25", "-95.25", "11"], ["-93.44999694824219", "-93.44999694824219", "17"], ["-96.75", "-96.75", "20"], ["-88.20000457763672", "-88.20000457763672", "59"]]
AUG_RUNS = [{"success_rate": 1.0, "return": 307.85009765625, "steps": 500.0, "env_steps": 37}]
AUG_EPISODES = [["-96.5999984741211", "-80.60404968261719", "17"], ["-99.4000015258789", "-90.4000015258789", "10"], ["-99.4000015258789", "-90.4000015258789", "10"]]
LEARN_CHUNKS = [["0", "", "", "-93.91000366210938"], ["1", "328.5482177734375", "19.741165161132812", "-80.9222183227539"], ["500", "191.972412109375", "13.986371040344238", "-41.025081634521484"], ["500", "123.11620330810547", "13.400818824768066", "12.649795532226562"]]




def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_a_short_extrinsic_run_gives_the_recorded_numbers(tmp_path):
    s = run_experiment(ExperimentConfig(agent="d3qn", map="env1", episodes=6, seeds=2, chunk_steps=400, eval_episodes=2,
                                        checkpoint_every=100), str(tmp_path), progress=False, print_fn=lambda s: None)
    assert [{k: r[k] for k in ("success_rate", "return", "steps", "env_steps")} for r in s["runs"]] == RF_RUNS
    rows = _csv(os.path.join(tmp_path, "episodes.csv"))
    assert [[r["return"], r["learn_return"], r["length"]] for r in rows] == RF_EPISODES


def test_a_short_augmented_run_gives_the_recorded_numbers(tmp_path):
    s = run_experiment(ExperimentConfig(agent="dqn", map="env2", reward="aug", episodes=3, seeds=1, chunk_steps=300,
                                        eval_episodes=1, checkpoint_every=100), str(tmp_path), progress=False,
                       print_fn=lambda s: None)
    # The greedy evaluation after learning: its success only (see the module docstring).
    assert [{k: r[k] for k in ("success_rate", "env_steps")} for r in s["runs"]] == [
        {k: r[k] for k in ("success_rate", "env_steps")} for r in AUG_RUNS]
    rows = _csv(os.path.join(tmp_path, "episodes.csv"))
    got = [[float(r["return"]), float(r["learn_return"]), int(r["length"])] for r in rows]
    want = [[float(a), float(b), int(c)] for a, b, c in AUG_EPISODES]
    assert [g[::2] for g in got] == [w[::2] for w in want]  # R_F and lengths exactly
    np.testing.assert_allclose([g[1] for g in got], [w[1] for w in want], rtol=1e-6)  # R_aug's tanh(eta / D-opt)


def test_the_first_updates_give_the_recorded_losses(tmp_path):
    run_experiment(ExperimentConfig(agent="d3qn", map="env1", episodes=70, seeds=1, chunk_steps=500, eval_episodes=1,
                                    checkpoint_every=100), str(tmp_path), progress=False, print_fn=lambda s: None,
                   stop_after_chunks=4)
    rows = _csv(os.path.join(tmp_path, "chunks.csv"))
    assert [int(r["updates"]) for r in rows] == [int(c[0]) for c in LEARN_CHUNKS]
    for i, (r, c) in enumerate(zip(rows, LEARN_CHUNKS)):
        learned = int(c[0]) > 1  # after 500 updates: the loss to 5 %, Q to 2 %, the return not compared
        for key, want in zip(("loss", "q", "mean_return"), c[1:]):
            if want == "":
                assert r[key] == ""
            elif not learned:
                assert float(r[key]) == pytest.approx(float(want), rel=1e-4), (i, key)
            elif key != "mean_return":
                assert float(r[key]) == pytest.approx(float(want), rel=5e-2 if key == "loss" else 2e-2), (i, key)
