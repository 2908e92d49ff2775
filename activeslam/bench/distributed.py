"""The fused trainer across processes (``jax.distributed``) on one machine, against one process.

Two D3QN learners (seeds 0 and 1) on the pure-JAX CartPole train ``chunks`` chunks of 500
steps (a fixed amount of work: the episode target is never reached) in three set-ups:
one process with one device; two processes (``jax.distributed``, gloo collectives, one
CPU device each, one run per process); one process with two forced host devices. Each
set-up runs in fresh subprocesses; the figures are process 0's.

Run a worker by hand with ``python -m activeslam.bench.distributed PID NPROC PORT CHUNKS``.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import numpy as np


def _trainer():
    from activeslam.agents.dqn import DQN, dqn_config
    from activeslam.agents.envs import CartPole
    from activeslam.agents.trainer import TrainConfig, Trainer

    env = CartPole()
    agent = DQN(dqn_config("d3qn", init="random", hidden=(16,), buffer_size=512, batch_size=16, learning_starts=32,
                           target_update_period=50), env.num_actions)
    return Trainer(env, env.default_params, agent, TrainConfig(episodes=10**6, chunk_steps=500, exploration_episodes=3))


def worker(pid: int, n_proc: int, port: int, chunks: int) -> dict:
    """Train the two runs in this process (one of ``n_proc``); process 0's timings."""
    import jax
    import jax.numpy as jnp

    from activeslam.agents import distributed
    from activeslam.agents.distributed import host_array

    if n_proc > 1:
        distributed.initialize(f"127.0.0.1:{port}", num_processes=n_proc, process_id=pid)
    t0 = time.perf_counter()
    trainer = _trainer()
    runs, _ = trainer.init(jnp.stack([jax.random.key(s) for s in (0, 1)]))
    times = []
    for _ in range(chunks):
        s = time.perf_counter()
        runs, logs = trainer.run_chunk(runs)
        host_array(logs.done)  # the host loop's read: the chunk is over
        times.append(time.perf_counter() - s)
    episodes = host_array(runs.episodes).tolist()  # a collective: every process reads
    return {"processes": n_proc, "devices": jax.device_count(), "total_s": time.perf_counter() - t0,
            "first_chunk_s": times[0], "steady_chunk_s": float(np.mean(times[1:])), "episodes": episodes}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _setup(n_proc: int, chunks: int, forced_devices: int = 1) -> dict:
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)
    if forced_devices > 1:
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={forced_devices}"
    port = _free_port()
    cmd = lambda i: [sys.executable, "-m", "activeslam.bench.distributed", str(i), str(n_proc), str(port), str(chunks)]  # noqa: E731
    procs = [subprocess.Popen(cmd(i), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(n_proc)]
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (_, err) in zip(procs, outs):
        if p.returncode != 0:
            raise RuntimeError(f"worker exited {p.returncode}: {err[-2000:]}")
    return json.loads(outs[0][0].strip().splitlines()[-1])


def benchmark_processes(chunks: int = 100, repeats: int = 2) -> list[dict]:
    """The three set-ups, ``repeats`` times each (alternating); the faster of each."""
    rows = {}
    for _ in range(repeats):
        for name, n_proc, forced in [("1 process, 1 device", 1, 1), ("2 processes, 1 device each", 2, 1),
                                     ("1 process, 2 forced host devices", 1, 2)]:
            r = dict(_setup(n_proc, chunks, forced), setup=name, chunks=chunks)
            if name not in rows or r["total_s"] < rows[name]["total_s"]:
                rows[name] = r
    return list(rows.values())


if __name__ == "__main__":
    pid, n_proc, port, chunks = map(int, sys.argv[1:5])
    out = worker(pid, n_proc, port, chunks)
    if pid == 0:
        print(json.dumps(out))
