"""The machine a run or a benchmark ran on, in one line (its CPU, JAX and load), and the commit of the code."""

from __future__ import annotations

import os
import platform
import subprocess

import jax


def machine_info() -> str:
    """One line describing the CPU, core count, Python, JAX, its devices and the load."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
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
