"""The machine line and the code's commit that reports and benchmarks state."""

import os
import re
import subprocess

from activeslam.runs.machine import machine_info, source_commit

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_machine_line_names_cores_jax_and_load():
    line = machine_info()
    assert f"{os.cpu_count()} cores" in line and "jax " in line
    assert re.search(r"load average \d+\.\d at start", line)


def test_the_commit_names_head_and_says_when_the_code_differs(tmp_path):
    assert source_commit(str(tmp_path)) == "unknown (not a git checkout)"
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(git + ["init", "-q"], check=True)
    (tmp_path / "activeslam").mkdir()
    (tmp_path / "activeslam" / "a.py").write_text("x = 1\n")
    subprocess.run(git + ["add", "-A"], check=True)
    subprocess.run(git + ["commit", "-qm", "one"], check=True)
    head = subprocess.run(git + ["rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    assert source_commit(str(tmp_path)) == head[:10]
    (tmp_path / "notes.txt").write_text("not code")  # outside activeslam/ and experiments/: still clean
    assert source_commit(str(tmp_path)) == head[:10]
    (tmp_path / "activeslam" / "a.py").write_text("x = 2\n")
    assert source_commit(str(tmp_path)) == head[:10] + " + uncommitted changes"
    # This checkout's own code: a commit of ten hex digits.
    if subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD"], capture_output=True).returncode == 0:
        assert re.fullmatch(r"[0-9a-f]{10}( \+ uncommitted changes)?", source_commit())
