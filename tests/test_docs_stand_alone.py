"""The README, docs/, notebooks and every --help text speak of the project alone: no pointer to
a specification, an issue tracker or files outside the repository that a user does not have."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = re.compile(r"\bSPEC\b|\.\./shared|anchors\.md|(?i:\bissue\b|\bissues?\s+\d)")
CLIS = ["train", "evaluate", "render", "reproduce", "sweep", "calibrate", "cartpole", "benchmark", "slam_log"]


def hits(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if FORBIDDEN.search(line)]


def test_readme_docs_and_notebooks():
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "notebooks").glob("*.ipynb"))]
    found = {str(f.relative_to(ROOT)): hits(f.read_text()) for f in files}
    assert {k: v for k, v in found.items() if v} == {}


def test_docstrings_of_the_package():
    files = sorted((ROOT / "activeslam").rglob("*.py")) + sorted((ROOT / "experiments").glob("*.py"))
    found = {str(f.relative_to(ROOT)): hits(f.read_text()) for f in files}
    assert {k: v for k, v in found.items() if v} == {}


@pytest.mark.parametrize("cli", CLIS)
def test_help_texts(cli):
    out = subprocess.run([sys.executable, "-m", f"experiments.{cli}", "--help"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "usage:" in out.stdout and hits(out.stdout) == []


def test_the_pattern_catches_what_it_must():
    assert hits("see SPEC §6") and hits("the issue's bound") and hits("../shared/data") and hits("(issue 5)")
    assert not hits("a MapSpec of the map") and not hits("spec = map") and not hits("tissue")
