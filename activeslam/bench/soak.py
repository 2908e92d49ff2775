"""A soak of the training loop: millions of env steps of :func:`~activeslam.runs.experiment.run_experiment`
with the host's and the device's memory sampled throughout, to show neither grows.

A background thread samples, every ``sample_s`` seconds, the process's resident set size
(``/proc/self/statm``) and the bytes of every live JAX array (``jax.live_arrays()``: the
device memory the project holds, on any backend; the CPU backend reports no allocator
statistics of its own). The run is the real loop, CSV, TensorBoard and checkpoint writes
included; it stops after the chunks that make ``env_steps`` (``stop_after_chunks``).
"""

from __future__ import annotations

import os
import tempfile
import threading
import time

import jax
import numpy as np

from activeslam.runs.config import ExperimentConfig
from activeslam.runs.experiment import run_experiment

_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def rss_bytes() -> int:
    """The resident set size of this process (Linux ``/proc``; 0 where it is unavailable)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * _PAGE
    except OSError:
        return 0


def live_array_bytes() -> int:
    """Bytes held by live JAX arrays, over all devices."""
    return int(sum(x.nbytes for x in jax.live_arrays()))


class MemorySampler(threading.Thread):
    """Samples ``(seconds, rss bytes, live array bytes)`` every ``period`` s until :meth:`stop`."""

    def __init__(self, period: float = 1.0):
        super().__init__(daemon=True)
        self.period, self.samples, self._halt, self._t0 = period, [], threading.Event(), time.perf_counter()

    def sample(self):
        self.samples.append((time.perf_counter() - self._t0, rss_bytes(), live_array_bytes()))

    def run(self):
        while not self._halt.wait(self.period):
            self.sample()

    def stop(self) -> np.ndarray:
        self._halt.set()
        self.join()
        self.sample()
        return np.asarray(self.samples, np.float64)


def soak(env_steps: int = 10_000_000, *, workdir: str | None = None, sample_s: float = 1.0,
         **config) -> dict:
    """Train for at least ``env_steps`` env steps (all envs) and report the memory over time.

    ``config`` are :class:`ExperimentConfig` fields (default: the scaled preset, D3QN, random
    init, 1 seed, in env1, a checkpoint every 5,000 episodes). Returns the samples ``[t s, rss B, live B]`` and their summary: the
    first sample after the first chunk (compilation, buffers allocated) against the last, and
    a least-squares slope of each over the second half of the run, in bytes per million env steps.
    """
    cfg = ExperimentConfig(**{"agent": "d3qn", "preset": "scaled", "init": "random", "seeds": 1, "map": "env1",
                              "episodes": 10**8, "eval_every": 0, "checkpoint_every": 5_000, **config}).resolved()
    steps_per_chunk = cfg.chunk_steps * cfg.num_envs * cfg.seeds
    chunks = -(-env_steps // steps_per_chunk)
    sampler = MemorySampler(sample_s)
    with tempfile.TemporaryDirectory() as tmp:
        sampler.sample()
        sampler.start()
        t0 = time.perf_counter()
        out = run_experiment(cfg, workdir or os.path.join(tmp, "soak"), progress=False, stop_after_chunks=chunks,
                             print_fn=lambda s: None)
        wall = time.perf_counter() - t0
        samples = sampler.stop()
        steps = int(np.asarray(out["state"].env_steps).sum())
        with open(os.path.join(workdir or os.path.join(tmp, "soak"), "chunks.csv")) as f:
            chunk_wall = [float(r.split(",")[2]) for r in f.read().splitlines()[1:]]
    t, rss, live = samples.T
    # Warm: from the end of the first chunk (compiled, buffers allocated) on.
    t_warm = t[-1] - (chunk_wall[-1] - chunk_wall[0])
    warm = samples[t >= t_warm]
    half = samples[t >= (t_warm + t[-1]) / 2]

    def slope(col):
        if len(half) < 3:
            return 0.0
        per_s = np.polyfit(half[:, 0], half[:, col], 1)[0]
        return float(per_s * wall / steps * 1e6)

    return {
        "env_steps": steps, "chunks": chunks, "warm_s": float(t_warm), "wall_s": wall, "env_steps_per_s": steps / wall,
        "num_envs": cfg.num_envs, "seeds": cfg.seeds,
        "rss_start_mb": float(warm[0, 1] / 2**20), "rss_end_mb": float(rss[-1] / 2**20),
        "rss_max_mb": float(rss.max() / 2**20),
        "live_start_mb": float(warm[0, 2] / 2**20), "live_end_mb": float(live[-1] / 2**20),
        "live_max_mb": float(live.max() / 2**20),
        "rss_slope_mb_per_1e6": slope(1) / 2**20, "live_slope_mb_per_1e6": slope(2) / 2**20,
        "samples": samples.tolist(),
    }
