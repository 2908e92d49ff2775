"""A training run's files: CSV rows per episode and per chunk, per-step npz logs, TensorBoard
scalars (tensorboardX), atomic text writes."""

from __future__ import annotations

import csv
import os
from typing import Any

import numpy as np

EPISODE_FIELDS = ["chunk", "run", "agent", "seed", "episode", "step", "env_steps", "return", "learn_return", "length",
                  "collision", "epsilon"]
CHUNK_FIELDS = ["chunk", "step", "wall_s", "episodes", "mean_return", "collision_rate", "eval_success_rate",
                "eval_return", "env_steps", "env_steps_per_s", "updates", "loss", "q", "epsilon"]


def atomic_write(path: str, text: str):
    tmp = f"{path}.tmp.{os.getpid()}"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def truncate_csv(path: str, fields: list[str], last_chunk: int):
    """Keep the header and the rows of chunks <= last_chunk (a resumed run redoes the rest)."""
    rows = []
    if os.path.exists(path):
        with open(path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if int(r["chunk"]) <= last_chunk]
    with open(path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fields)
        w.writeheader()
        w.writerows(rows)
    os.replace(path + ".tmp", path)


def append_csv(path: str, fields: list[str], rows: list[dict]):
    with open(path, "a", newline="") as f:
        csv.DictWriter(f, fields).writerows(rows)


def write_step_log(workdir: str, chunk: int, logs: Any):
    """The chunk's per-step info values [R, T, E] with the done [R, T, E] and active [R, T] masks."""
    os.makedirs(os.path.join(workdir, "steps"), exist_ok=True)
    path = os.path.join(workdir, "steps", f"chunk_{chunk:06d}.npz")
    arrays = {k: np.asarray(v) for k, v in logs.info.items()}
    tmp = path + ".tmp.npz"
    np.savez_compressed(tmp, done=np.asarray(logs.done), active=np.asarray(logs.active), **arrays)
    os.replace(tmp, path)


def truncate_step_logs(workdir: str, last_chunk: int):
    folder = os.path.join(workdir, "steps")
    if os.path.isdir(folder):
        for name in os.listdir(folder):
            if not name.startswith("chunk_") or int(name[6:12]) > last_chunk:
                os.remove(os.path.join(folder, name))


def load_step_logs(workdir: str, key: str = "entropy") -> list[list[np.ndarray]]:
    """Per run, per training episode (in order), the values of ``info[key]`` at its steps.

    Reads ``steps/chunk_*.npz`` (written when the SLAM runs in training). Environments of a
    run are taken one after the other; an episode still running at the end is dropped.
    """
    folder = os.path.join(workdir, "steps")
    names = sorted(n for n in os.listdir(folder) if n.startswith("chunk_") and n.endswith(".npz"))
    if not names:
        raise FileNotFoundError(f"{folder} holds no step logs")
    chunks = [np.load(os.path.join(folder, n)) for n in names]
    values = np.concatenate([c[key] for c in chunks], 1)  # [R, T, E]
    done = np.concatenate([c["done"] for c in chunks], 1)
    active = np.concatenate([c["active"] for c in chunks], 1)
    out = []
    for r in range(values.shape[0]):
        episodes = []
        for e in range(values.shape[2]):
            steps = np.nonzero(active[r])[0]
            ends = np.nonzero(done[r, steps, e])[0]
            start = 0
            for end in ends:
                episodes.append(values[r, steps[start : end + 1], e])
                start = end + 1
        out.append(episodes)
    return out


def tensorboard_writer(logdir: str, resume_step: int | None = None):
    """A tensorboardX ``SummaryWriter`` on a new ``events.out.tfevents.*`` file in ``logdir``.

    A resumed run passes the step of its checkpoint: the writer then records a
    ``SessionLog(START)`` there, which tells TensorBoard to drop the killed run's later points
    (the chunks the resumed run redoes). Flushed at every checkpoint by the caller.
    """
    import time

    from tensorboardX import SummaryWriter

    return SummaryWriter(logdir, purge_step=resume_step, flush_secs=3600,
                         filename_suffix=f".{os.getpid()}.{time.time_ns()}")


def tensorboard_scalars(tb, row: dict, episodes: list[dict]):
    """One chunk's row as ``train/*`` and ``eval/*`` scalars at its step, and every finished
    episode's return as ``run<r>/return`` at the step it ended."""
    scalars = {
        f"train/{k}": row[k]
        for k in ("mean_return", "collision_rate", "env_steps_per_s", "loss", "q", "epsilon", "episodes")
        if row[k] != ""
    }
    scalars.update({f"eval/{k}": row[k] for k in ("eval_success_rate", "eval_return") if row[k] != ""})
    for tag, value in scalars.items():
        tb.add_scalar(tag, float(value), int(row["step"]))
    for r, e in enumerate(episodes):
        for ret, s in zip(e["return"], e["step"]):
            tb.add_scalar(f"run{r}/return", float(ret), int(s))
