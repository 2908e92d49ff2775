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
    # tqdm redraws as "\r" + the bar in one write: each redraw is stamped with the time its "\r"
    # (or the newline before it) arrived, and keeps the text that follows.
    buf, start = b"", time.perf_counter()
    while True:
        ch = stream.read(1)
        if ch in (b"\r", b"\n", b""):
            if buf.strip():
                stamps.append((start, buf.decode(errors="replace")))
            if not ch:
                break
            buf, start = b"", time.perf_counter()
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


def _gaps(stamps: list) -> tuple[float, float]:
    """(longest pause between redraws, the starts of evaluations aside; longest such start).

    A greedy evaluation's first report ("decision 25 of ...") ends the pause in which, the first
    time, its program compiled (the chunk's one-episode check, the final evaluation, the
    heuristic's baseline)."""
    other, starts = [0.0], [0.0]
    for (a, _), (b, text) in zip(stamps, stamps[1:]):
        (starts if "decision 25 of" in text else other).append(b - a)
    return max(other), max(starts)


def benchmark_progress(args: list[str] | None = None) -> dict:
    """Train ``python -m experiments.train ARGS`` (default: no flags) with and without the bar."""
    args = list(args or [])
    with tempfile.TemporaryDirectory() as tmp:
        off = _run(args, os.path.join(tmp, "off"), progress=False)
        on = _run(args, os.path.join(tmp, "on"), progress=True)
    stamps = on["stamps"]
    # From the end of chunk 1 (the training program compiled: the bar's postfix shows its env-steps/s).
    first = next((i for i, (_, s) in enumerate(stamps) if "env-steps/s" in s), len(stamps))
    pause, start = _gaps(stamps[first:])
    return {
        "args": args, "chunks": on["chunks"], "redraws": len(stamps), "max_pause_s": pause, "max_eval_start_s": start,
        "train_env_steps_per_s_on": on["train_env_steps_per_s"], "train_env_steps_per_s_off": off["train_env_steps_per_s"],
        "cost": off["train_env_steps_per_s"] / on["train_env_steps_per_s"] - 1,
        "wall_s_on": on["wall_s"], "wall_s_off": off["wall_s"],
    }
