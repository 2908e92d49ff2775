"""The machine line and the code's commit that reports and benchmarks state."""

import os
import re
import subprocess

from activeslam.runs.machine import cpu_name, machine_info, source_commit

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_machine_line_names_cores_jax_and_load():
    line = machine_info()
    assert f"{os.cpu_count()} cores" in line and "jax " in line
    assert re.search(r"load average \d+\.\d at start", line)


def test_the_cpu_is_named_with_its_family_model_and_vector_width():
    zen2 = ("processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 23\nmodel\t\t: 49\nmodel name\t: AMD EPYC\n"
            "flags\t\t: fpu sse2 avx avx2 fma\n\nprocessor\t: 1\nmodel name\t: other\n")
    assert cpu_name(zen2) == "AMD EPYC (x86 family 23 model 49, AVX2)"
    zen4 = zen2.replace("cpu family\t: 23", "cpu family\t: 25").replace("avx2", "avx2 avx512f")
    assert cpu_name(zen4) == "AMD EPYC (x86 family 25 model 49, AVX512F)"
    # No x86 fields (an ARM machine's cpuinfo): the name alone.
    assert "family" not in cpu_name("processor\t: 0\nBogoMIPS\t: 50.00\n")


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
