"""The learner target's section formatter: fake rows in, the fused/SB3 ratios out."""

import pytest

from experiments.benchmark import learner_ratios, learner_section, slam_section


def _fused(n, mode, agent, env_steps_per_s, updates_per_s=2_000.0):
    n_runs = n if mode == "runs" else 1
    return {
        "n": n,
        "mode": mode,
        "agent": agent,
        "updates_per_s": updates_per_s,
        "env_steps_per_s": env_steps_per_s,
        "learner_steps_per_s": env_steps_per_s / n_runs,
        "compile_s": 1.0,
    }


ROWS = [
    _fused(1, "runs", "dqn", 3_000.0, updates_per_s=8_000.0),
    _fused(5, "runs", "dqn", 10_000.0),
    _fused(64, "envs", "dqn", 40_000.0),
    _fused(1, "runs", "d3qn", 900.0),  # another agent: not compared with SB3's DQN
    _fused(10, "runs", "d3qn", 5_000.0),
]
SB3 = {
    "impl": "sb3", "agent": "dqn", "n": 1, "env_steps_per_s": 500.0, "updates_per_s": 1_000.0,
    "gym_env_steps_per_s": 1_500.0, "setup_s": 3.0, "threads": 1, "learning_starts": 1_000,
    "epsilon": 0.02, "sb3_version": "2.9.2", "torch_version": "2.13.0+cpu",
}


def test_ratios_compare_the_same_agent_and_setting():
    r = learner_ratios(ROWS, SB3)
    assert r["single"] == pytest.approx(6.0)  # 3 000 / 500
    assert r["updates"] == pytest.approx(8.0)  # 8 000 / 1 000
    assert r["seeds"] == pytest.approx(20.0) and r["seeds_n"] == 5  # 10 000 / 500, DQN's largest N
    assert learner_ratios(ROWS, None) == {}


def test_section_prints_rows_and_ratio_lines():
    text = learner_section(ROWS, SB3, "test machine", "python -m experiments.benchmark learner")
    assert "| fused JAX trainer | DQN | 1 | 64 | 1.00 | 2,000 | 40,000 | 40,000 |" in text
    assert "| fused JAX trainer | DQN | 5 | 1 | 1.00 | 2,000 | 10,000 | 2,000 |" in text
    assert "| SB3 2.9.2 (PyTorch 2.13.0+cpu, 1 thread) | DQN | 1 | 1 | — | 1,000 | 500 | 500 |" in text
    assert "one learner on one env, one update per step: ×6.0 decisions/s (updates alone: ×8.0)" in text
    assert "5 seeds vmapped in one program against one SB3 process: ×20.0 env-steps/s" in text
    assert "Machine: test machine" in text and "1,000-step warm-up" in text


def test_slam_section_puts_the_training_rate_beside_its_ceiling_without_the_filter():
    rows = [dict(n_envs=16, particles=5, beams=100, resolution=0.05, matcher_iters=18, map_shape=(232, 232),
                 compile_s=9.5, steps_per_s=4321.0)]
    training = dict(map="env2", seeds=5, steps=200, slam=True, compile_s=18.0, env_steps_per_s=1100.0)
    learner = dict(map="env2", seeds=5, steps=200, slam=False, compile_s=6.0, env_steps_per_s=2500.0)
    text = slam_section(rows, None, "m", "cmd", training, learner)
    assert "| 16 | 5 | 100 | 0.05 m | 18 | 232×232 | 9.50 | 4,321 |" in text
    assert "Best: 4,321 SLAM env-steps/s at N = 16." in text
    assert "one env each, 200-step chunks after the first): 1,100 env-steps/s" in text
    assert "without the filter (the learner's and the world's share, the ceiling of training with it): 2,500" in text
    assert "without the filter" not in slam_section(rows, None, "m", "cmd", training)


def test_section_without_sb3_carries_the_note():
    note = "torch not installed: skipping the Stable-Baselines3 DQN reference (pip install -e '.[bench]')"
    text = learner_section(ROWS[:1], None, "m", "cmd", note)
    assert note in text and "×" not in text and "SB3 2." not in text


def test_sections_go_to_runs_unless_docs_and_are_replaced_in_place(tmp_path):
    from experiments import benchmark

    assert benchmark.DEFAULT_OUT.parts[0] == "runs" and benchmark.DOC.parent.name == "docs"
    path = tmp_path / "B.md"
    benchmark.write_section("env", "old env", path)
    benchmark.write_section("slam", "slam table", path)
    benchmark.write_section("env", "new env", path)
    text = path.read_text()
    assert "old env" not in text and text.count("<!-- env:start -->") == 1
    assert text.index("new env") < text.index("slam table")  # replaced where it stood
    assert not list(tmp_path.glob("*.tmp"))


def test_first_reach_uses_the_trailing_100_episode_mean():
    from activeslam.bench.sb3_reference import _first_reach

    times = [float(i) for i in range(250)]
    steps = [10 * i for i in range(250)]
    returns = [0.0] * 150 + [100.0] * 100  # the trailing mean passes 50 at episode 200 (index 199)
    assert _first_reach(times, steps, returns, 50.0) == (199.0, 1990)
    assert _first_reach(times, steps, returns, 100.0) == (249.0, 2490)  # exactly at the end: reached
    assert _first_reach(times, steps, returns, 100.5) == (None, None)
    assert _first_reach(times[:99], steps[:99], [500.0] * 99, 3.0) == (None, None)  # no full window yet
    assert _first_reach(times, steps, [500.0] + [0.0] * 249, 3.0) == (99.0, 990)  # one lucky episode, in its window
    assert _first_reach([], [], [], 0.0) == (None, None)


def _ppo_result(fused_s):
    sb3 = {"sb3_version": "2.9.2", "torch_version": "2.13.0+cpu", "threads": 1, "env_steps": 2_000_000,
           "train_s": 1_800.0, "final_return": 250.0}
    fused = {"num_envs": 4096, "train_s": 60.0, "compile_s": 12.0, "episode_return": [240.0, 260.0]}
    return {"target": 250.0, "sb3": sb3, "fused": fused, "sb3_s": 1_500.0, "fused_s": fused_s,
            "sb3_env_steps_to": 1_700_000, "fused_env_steps_to": None if fused_s is None else 900_000,
            "ratio": None if fused_s is None else 1_500.0 / fused_s}


def test_ppo_section_states_the_ratio_or_that_there_is_none():
    from experiments.benchmark import ppo_section

    text = ppo_section(_ppo_result(50.0), "test machine", "python -m experiments.benchmark ppo")
    assert "| SB3 PPO | 1 | 1,500 | 1,700,000 | 1,800 | 250.0 |" in text
    assert "| fused PPO | 4,096 | 50 | 900,000 | 60 (compile 12) | 250.0 |" in text
    assert "SB3 / fused: **×30.0**" in text and "2,000,000 env steps" in text and "**250.0**" in text
    never = ppo_section(_ppo_result(None), "m", "cmd")
    assert "| fused PPO | 4,096 | never | never |" in never and "no ratio" in never and "×" not in never
    note = "torch not installed"
    assert note in ppo_section(None, "m", "cmd", note)
