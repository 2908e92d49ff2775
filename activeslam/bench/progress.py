"""The progress bar of ``python -m experiments.train``: how often it moves, and what it costs.

The trainer reports each run's episodes to the host every few steps of a chunk
(``jax.debug.callback``) and every 25 decisions of a greedy evaluation, so the bar moves
inside a chunk. This runs the command twice in subprocesses, with the bar and with
``--no-progress``, and reports

* the longest wall-clock pause of the bar (the time between two redraws on stderr), from the
  end of the first chunk (the training program compiled) to the start of the final
  evaluation (which compiles its own programs), and over the final evaluation;
* the training throughput of both runs from their ``chunks.csv`` (chunks after the first),
  and the bar's cost as the ratio of the two.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import tempfile
import threading
import time


def _read_redraws(stream, stamps: list):
    # tqdm redraws with '\r'; each redraw (or line) gets the time it arrived.
    buf = b""
    while True:
        ch = stream.read(1)
        if not ch:
            break
        if ch in (b"\r", b"\n"):
            if buf.strip():
                stamps.append((time.perf_counter(), buf.decode(errors="replace")))
            buf = b""
        else:
            buf += ch


def _run(args: list[str], workdir: str, progress: bool) -> dict:
    cmd = [sys.executable, "-m", "experiments.train", *args, "--workdir", workdir]
    if not progress:
        cmd.append("--no-progress")
    stamps: list = []
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=dict(os.environ, COLUMNS="120"))
    reader = threading.Thread(target=_read_redraws, args=(proc.stderr, stamps), daemon=True)
    reader.start()
    rc = proc.wait()
    reader.join()
    if rc != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {rc}: {stamps[-1][1] if stamps else ''}")
    with open(os.path.join(workdir, "chunks.csv")) as f:
        chunks = list(csv.DictReader(f))
    steps = sum(int(c["env_steps"]) - int(p["env_steps"]) for p, c in zip(chunks, chunks[1:]))
    seconds = sum(float(c["wall_s"]) - float(p["wall_s"]) for p, c in zip(chunks, chunks[1:]))
    return {"wall_s": time.perf_counter() - t0, "chunks": len(chunks), "stamps": stamps,
            "train_env_steps_per_s": steps / seconds if seconds else float("nan")}


def _max_gap(stamps: list) -> float:
    return max((b - a for a, b in zip(stamps, stamps[1:])), default=float("nan"))


def benchmark_progress(args: list[str] | None = None) -> dict:
    """Train ``python -m experiments.train ARGS`` (default: no flags) with and without the bar."""
    args = list(args or [])
    with tempfile.TemporaryDirectory() as tmp:
        off = _run(args, os.path.join(tmp, "off"), progress=False)
        on = _run(args, os.path.join(tmp, "on"), progress=True)
    stamps = on["stamps"]
    # After chunk 1 the bar's postfix shows the chunk's env-steps/s; the final evaluation's names itself.
    first = next((i for i, (_, s) in enumerate(stamps) if "env-steps/s" in s), None)
    final = next((i for i, (_, s) in enumerate(stamps) if "final evaluation" in s), len(stamps))
    training = [t for t, _ in stamps[first:final]] if first is not None else []
    evaluation = [t for t, _ in stamps[final:]]
    return {
        "args": args, "chunks": on["chunks"], "redraws": len(stamps),
        "max_pause_training_s": _max_gap(training), "max_pause_final_evaluation_s": _max_gap(evaluation),
        "train_env_steps_per_s_on": on["train_env_steps_per_s"], "train_env_steps_per_s_off": off["train_env_steps_per_s"],
        "cost": off["train_env_steps_per_s"] / on["train_env_steps_per_s"] - 1,
        "wall_s_on": on["wall_s"], "wall_s_off": off["wall_s"],
    }
