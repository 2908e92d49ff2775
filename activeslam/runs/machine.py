"""The machine a run or a benchmark ran on, in one line (its CPU, JAX and load), and the commit of the code."""

from __future__ import annotations

import os
import platform
import subprocess

import jax


def cpu_name(cpuinfo: str | None = None) -> str:
    """The CPU's model name and, on x86, its family, model and widest vector extension (XLA
    compiles for what the CPU has: two machines both named "AMD EPYC" can differ threefold in
    speed, and in numerics); ``cpuinfo`` is the text of /proc/cpuinfo (default: read it)."""
    if cpuinfo is None:
        try:
            with open("/proc/cpuinfo") as f:
                cpuinfo = f.read()
        except OSError:
            cpuinfo = ""
    fields: dict[str, str] = {}
    for line in cpuinfo.splitlines():
        key, sep, value = line.partition(":")
        if not sep:
            if fields:
                break  # the first processor is enough
            continue
        fields.setdefault(key.strip(), value.strip())
    name = fields.get("model name") or platform.processor() or platform.machine()
    if "cpu family" not in fields:
        return name
    flags = set(fields.get("flags", "").split())
    simd = next((f.upper() for f in ("avx512f", "avx2", "avx") if f in flags), "no AVX")
    return f"{name} (x86 family {fields['cpu family']} model {fields.get('model', '?')}, {simd})"


def machine_info() -> str:
    """One line describing the CPU (:func:`cpu_name`), core count, Python, JAX, its devices and
    the load."""
    cpu = cpu_name()
    devices = ", ".join(sorted({d.device_kind for d in jax.devices()}))
    # The load average says whether other work shared the machine during the run.
    load = "load average {:.1f} at start".format(os.getloadavg()[0]) if hasattr(os, "getloadavg") else ""
    return (
        f"{cpu}; {os.cpu_count()} cores; Python {platform.python_version()}; "
        f"jax {jax.__version__} on {jax.default_backend()} ({devices}); {load}"
    )


def source_commit(root: str | None = None) -> str:
    """The git commit of the checkout at ``root`` (default: this code's), with " + uncommitted
    changes" when its ``activeslam/`` or ``experiments/`` differ from it; "unknown" outside a
    git checkout."""
    root = root or os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", "-C", root, *args], capture_output=True, text=True, timeout=30)

    try:
        head = git("rev-parse", "--short=10", "HEAD")
        if head.returncode != 0:
            return "unknown (not a git checkout)"
        dirty = git("status", "--porcelain", "--", "activeslam", "experiments").stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (git not available)"
    return head.stdout.strip() + (" + uncommitted changes" if dirty else "")
