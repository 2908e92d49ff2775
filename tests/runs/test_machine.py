"""The machine line and the code's commit that reports and benchmarks state."""

import os
import re
import subprocess

import pytest

from activeslam.runs.machine import machine_info, source_commit

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_machine_line_names_cores_jax_and_load():
    line = machine_info()
    assert f"{os.cpu_count()} cores" in line and "jax " in line
    assert re.search(r"load average \d+\.\d at start", line)


def test_the_commit_is_this_checkout_and_says_when_the_code_differs():
    head = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short=10", "HEAD"], capture_output=True, text=True)
    if head.returncode != 0:
        pytest.skip("not a git checkout")
    dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--", "activeslam", "experiments"],
                           capture_output=True, text=True).stdout.strip()
    assert source_commit() == head.stdout.strip() + (" + uncommitted changes" if dirty else "")
    assert re.fullmatch(r"[0-9a-f]{10}( \+ uncommitted changes)?", source_commit())
