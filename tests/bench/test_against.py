"""The interleaved comparison against an earlier commit: its statistics, its trees, its CLI."""

import pathlib
import subprocess

import numpy as np
import pytest

from activeslam.bench import against
from experiments import benchmark

REPO = against.REPO
in_git = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True).returncode == 0
needs_git = pytest.mark.skipif(not in_git, reason="not a git checkout")


def test_ratio_of_medians_is_exact_for_constant_sides_and_covers_a_known_ratio():
    assert against.ratio_of_medians(np.full(5, 300.0), np.full(7, 100.0)) == (3.0, 3.0, 3.0)
    rng = np.random.default_rng(1)
    old = rng.lognormal(np.log(500), 0.2, 200)
    new = 3.5 * rng.lognormal(np.log(500), 0.2, 200)
    ratio, lo, hi = against.ratio_of_medians(new, old)
    assert lo < ratio < hi and lo < 3.5 < hi and hi - lo < 0.5
    # Few, spread pairs: a wide interval that still holds the point estimate.
    r2, lo2, hi2 = against.ratio_of_medians(new[:6], old[:6])
    assert lo2 <= r2 <= hi2 and hi2 - lo2 > hi - lo


def test_measure_imports_the_package_of_the_tree_it_is_given(tmp_path):
    (tmp_path / "activeslam").mkdir()
    (tmp_path / "activeslam" / "__init__.py").write_text("VALUE = 42.5\n")
    program = "import activeslam, os\nprint('RESULT', activeslam.VALUE if activeslam.__file__.startswith(os.getcwd()) else -1)"
    assert against.measure(tmp_path, program) == 42.5
    with pytest.raises(RuntimeError, match="no RESULT line.*boom"):
        against.measure(tmp_path, "raise SystemExit('boom')")


@needs_git
def test_worktree_checks_out_the_commit_and_is_removed_afterwards():
    head = against.resolve_commit("HEAD")
    assert len(head) == 40
    committed = subprocess.run(["git", "-C", str(REPO), "show", "HEAD:pyproject.toml"], capture_output=True,
                               text=True, check=True).stdout
    with against.worktree("HEAD") as tree:
        assert (tree / "pyproject.toml").read_text() == committed
        kept = tree
    assert not kept.exists()
    listed = subprocess.run(["git", "-C", str(REPO), "worktree", "list"], capture_output=True, text=True).stdout
    assert str(kept) not in listed


@needs_git
def test_bad_commits_and_measurements_are_refused(capsys):
    with pytest.raises(ValueError, match="not a commit"):
        against.resolve_commit("no-such-ref-anywhere")
    with pytest.raises(ValueError, match="unknown measurement"):
        against.compare("HEAD", "speed")
    for argv, message in [(["against"], "needs --commit"),
                          (["against", "--commit", "no-such-ref-anywhere"], "not a commit"),
                          (["against", "--commit", "HEAD", "--measure", "training,speed"], "unknown speed"),
                          (["against", "--commit", "HEAD", "--pairs", "1"], "pairs must be >= 2")]:
        with pytest.raises(SystemExit) as e:
            benchmark.main(argv)
        assert e.value.code == 2
        assert message in capsys.readouterr().err


def test_against_section_reports_pairs_medians_and_interval():
    r = {"commit": "802d2515f94aec546bd706998edb2a0a5f4ac7c4", "what": "training", "label": "SLAM training",
         "old": [500.0, 600.0, 550.0], "new": [2000.0, 1900.0, 2100.0], "ratio": 2000 / 550, "lo": 3.2, "hi": 4.1,
         "faster": 3}
    text = benchmark.against_section([r], "test machine", "python -m experiments.benchmark against --commit 802d251")
    assert text.startswith("### Against commit 802d251, interleaved: training\n")
    assert "500 / 2,000, 600 / 1,900, 550 / 2,100" in text
    assert "| training | 3 | 550 | 2,000 | ×3.64 [3.20, 4.10] | 3 of 3 |" in text
    assert pathlib.Path(benchmark.DOC).name == "BENCHMARKS.md"


@pytest.mark.parametrize("what", sorted(against.MEASUREMENTS))
def test_each_measurement_is_a_program_whose_imports_this_package_has(what):
    import ast
    import importlib

    label, program = against.MEASUREMENTS[what]
    tree = ast.parse(program)  # a syntax error fails here
    imports = [node for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
    assert imports and label
    for node in imports:
        module = importlib.import_module(node.module)
        for alias in node.names:
            assert hasattr(module, alias.name), f"{node.module}.{alias.name}"
    assert 'print("RESULT"' in program
