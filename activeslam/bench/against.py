"""One measurement of this checkout against an earlier commit, interleaved on one machine.

A 2-core virtual machine's speed drifts by up to 2x within minutes, so a figure measured
one day cannot be divided by one measured another. ``compare`` checks the earlier commit out
into a temporary git worktree and runs the same measurement alternately in a fresh process
against each tree (the order swapped every pair), then reports both medians and the ratio
of medians with a 95 % bootstrap interval.

A measurement is a self-contained Python program that prints one line ``RESULT <number>``;
the two in ``MEASUREMENTS`` use only APIs that every commit since the SLAM benchmark landed
has (``Trainer``, ``ActiveSLAMEnv``, ``benchmark_slam``), so they measure old and new code
alike.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[2]

_TRAINING = """
import time, jax
from activeslam.agents.dqn import DQN, dqn_config
from activeslam.agents.trainer import TrainConfig, Trainer
from activeslam.task import ActiveSLAMEnv
seeds, steps = 5, 200
env = ActiveSLAMEnv(slam=True, reward="aug", coverage=False)
params = env.make_params("env2")
cfg = dqn_config("d3qn", init="random")
cfg = dqn_config("d3qn", init="random", learning_starts=cfg.batch_size)
learner = DQN(cfg, env.num_actions, input_scale=1.0 / float(params.lidar_max_range))
trainer = Trainer(env, params, learner, TrainConfig(episodes=2**30, num_envs=1, chunk_steps=steps))
runs, _ = trainer.init(jax.random.split(jax.random.key(0), seeds))
runs, _ = trainer.run_chunk(runs)
jax.block_until_ready(runs)
best = float("inf")
for _ in range(2):
    t0 = time.perf_counter()
    runs, logs = trainer.run_chunk(runs)
    jax.block_until_ready(logs.loss)
    best = min(best, time.perf_counter() - t0)
print("RESULT", seeds * steps / best)
"""

_SLAM = """
from activeslam.bench.slam import benchmark_slam
rows = benchmark_slam((16, 64, 256), steps=40)
print("RESULT", max(r["steps_per_s"] for r in rows))
"""

MEASUREMENTS = {
    # benchmark_slam_training's measurement: D3QN on R_aug, env2, 5 seeds vmapped, one env
    # each, the best of two 200-step chunks after the first.
    "training": ("SLAM training env-steps/s (D3QN on R_aug, env2, 5 seeds, one env each, best of two 200-step "
                 "chunks)", _TRAINING),
    # benchmark_slam's rows at N = 16, 64, 256 (40 decisions a call), the best N.
    "slam": ("SLAM env-steps/s at the best of N = 16, 64, 256 (40-decision calls)", _SLAM),
}


def resolve_commit(commit: str, repo: pathlib.Path = REPO) -> str:
    """The full hash of ``commit`` in ``repo``; a ValueError naming it if there is none."""
    out = subprocess.run(["git", "-C", str(repo), "rev-parse", "--verify", "--quiet", f"{commit}^{{commit}}"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise ValueError(f"{commit!r} is not a commit of the git repository at {repo}")
    return out.stdout.strip()


@contextlib.contextmanager
def worktree(commit: str, repo: pathlib.Path = REPO):
    """A temporary detached worktree of ``commit`` (removed afterwards, also on interruption)."""
    sha = resolve_commit(commit, repo)
    with tempfile.TemporaryDirectory(prefix="activeslam-against-") as tmp:
        path = pathlib.Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach", "--quiet", str(path), sha], check=True)
        try:
            yield path
        finally:
            subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(path)], check=False)


def measure(tree: pathlib.Path, program: str, timeout: float = 1800) -> float:
    """Run ``program`` in a fresh Python process importing the package from ``tree``; its
    ``RESULT`` number."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", program], cwd=tree, env=env, capture_output=True, text=True,
                         timeout=timeout)
    for line in out.stdout.splitlines()[::-1]:
        if line.startswith("RESULT "):
            return float(line.split()[1])
    tail = (out.stderr or out.stdout).strip().splitlines()[-5:]
    raise RuntimeError(f"the measurement in {tree} printed no RESULT line (exit {out.returncode}): " + " | ".join(tail))


def ratio_of_medians(new: np.ndarray, old: np.ndarray, draws: int = 10_000, seed: int = 0) -> tuple[float, float, float]:
    """median(new) / median(old) and its 95 % percentile-bootstrap interval, each side
    resampled on its own."""
    new, old = np.asarray(new, float), np.asarray(old, float)
    rng = np.random.default_rng(seed)
    a = np.median(rng.choice(new, (draws, new.size)), axis=1)
    b = np.median(rng.choice(old, (draws, old.size)), axis=1)
    lo, hi = np.percentile(a / b, [2.5, 97.5])
    return float(np.median(new) / np.median(old)), float(lo), float(hi)


def compare(commit: str, what: str = "training", pairs: int = 12, repo: pathlib.Path = REPO,
            new_tree: pathlib.Path | None = None, on_pair=None) -> dict:
    """``pairs`` interleaved measurements ``what`` of ``commit`` and of ``new_tree`` (default:
    this checkout's working tree). Pair i runs the old tree first when i is even.

    Returns:
      ``{"commit", "what", "label", "old", "new", "ratio", "lo", "hi", "faster"}``: the two
      lists of results in pair order, the ratio of medians with its interval, and in how many
      pairs the new tree measured higher.
    """
    if what not in MEASUREMENTS:
        raise ValueError(f"unknown measurement {what!r}; choose from {sorted(MEASUREMENTS)}")
    if pairs < 2:
        raise ValueError(f"pairs must be >= 2, got {pairs}")
    label, program = MEASUREMENTS[what]
    sha = resolve_commit(commit, repo)
    new_tree = pathlib.Path(new_tree or repo)
    old, new = [], []
    with worktree(sha, repo) as old_tree:
        for i in range(pairs):
            order = [(old_tree, old), (new_tree, new)]
            for tree, into in order if i % 2 == 0 else order[::-1]:
                into.append(measure(tree, program))
            if on_pair is not None:
                on_pair(i, old[-1], new[-1])
    ratio, lo, hi = ratio_of_medians(np.array(new), np.array(old))
    return {"commit": sha, "what": what, "label": label, "old": old, "new": new,
            "ratio": ratio, "lo": lo, "hi": hi, "faster": int(np.sum(np.array(new) > np.array(old)))}


__all__ = ["MEASUREMENTS", "compare", "measure", "ratio_of_medians", "resolve_commit", "worktree"]
