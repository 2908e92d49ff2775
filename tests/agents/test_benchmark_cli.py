"""The learner target's section formatter: fake rows in, the fused/SB3 ratios out."""

import pytest

from experiments.benchmark import learner_ratios, learner_section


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
