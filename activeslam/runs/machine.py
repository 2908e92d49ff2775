"""The machine a run or a benchmark ran on, in one line (its CPU, JAX and load)."""

from __future__ import annotations

import os
import platform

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
