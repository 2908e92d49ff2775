"""Multi-controller training: 2 processes (``jax.distributed``, one CPU device each) give the
same numbers as 1 process, and each process holds only its own run."""

import json
import os
import socket
import subprocess
import sys
import textwrap

import jax.numpy as jnp
import numpy as np

from activeslam.agents.distributed import host_array

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# argv: process_id num_processes port. With one process, no jax.distributed at all.
SCRIPT = textwrap.dedent(
    """
    import json, sys
    import jax, jax.numpy as jnp, numpy as np
    from activeslam.agents import distributed
    from activeslam.agents.distributed import host_array
    from activeslam.agents.trainer import episodes_from_logs
    from tests.agents.test_trainer import small_trainer

    pid, n_proc, port = map(int, sys.argv[1:])
    if n_proc > 1:
        distributed.initialize(f"127.0.0.1:{port}", num_processes=n_proc, process_id=pid)
    assert (jax.process_count(), jax.device_count(), jax.local_device_count()) == (n_proc, n_proc, 1)
    t = small_trainer("d3qn")
    t.progress_every, ticks = 50, []
    t.on_progress = lambda step, eps: ticks.append((step, len(eps)))
    runs, _ = t.init(jnp.stack([jax.random.key(s) for s in (0, 1)]))
    # The train() loop of test_trainer, reading the global arrays through host_array.
    chunks, local = [], set()
    while not t.done(runs):
        before = host_array(runs.env_steps)
        runs, logs = t.run_chunk(runs)
        local |= {s.data.shape[0] for x in jax.tree.leaves((runs, logs.done)) for s in x.addressable_shards}
        chunks.append(episodes_from_logs(logs, before, t.config.num_envs))
    ev = t.evaluate(runs, jax.random.key(9))
    out = {
        "local_runs": sorted(local),  # leading dims of the shards this process holds
        "returns": [np.concatenate([c[r]["return"] for c in chunks]).tolist() for r in range(2)],
        "eval": ev["return"].tolist(),
        "params": [host_array(x).astype(np.float64).sum(axis=tuple(range(1, x.ndim))).tolist()
                   for x in jax.tree.leaves(runs.agent.params)],
        "episodes": host_array(runs.episodes).tolist(),
        "ticks": ticks[:3],  # progress reports of this process's runs, from inside the chunks
    }
    print(json.dumps(out))
    """
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _launch(n_proc: int, port: int) -> list[subprocess.Popen]:
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)  # one device per process
    return [subprocess.Popen([sys.executable, "-c", SCRIPT, str(i), str(n_proc), str(port)], env=env, cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(n_proc)]


def _results(procs: list[subprocess.Popen]) -> list[dict]:
    outs = []
    try:
        for p in procs:
            stdout, stderr = p.communicate(timeout=240)
            assert p.returncode == 0, stderr[-3000:]
            outs.append(json.loads(stdout.strip().splitlines()[-1]))
    finally:
        for p in procs:  # a process left waiting for its peer
            if p.poll() is None:
                p.kill()
                p.communicate()
    return outs


def test_two_processes_train_the_same_runs_as_one():
    port = _free_port()
    # All three at once: the two-process program and the one-process reference.
    two, one = _launch(2, port), _launch(1, port)
    (a, b), (ref,) = _results(two), _results(one)
    # Two global devices, one per process: each process stepped one run's shard only.
    assert a["local_runs"] == b["local_runs"] == [1] and ref["local_runs"] == [2]
    # Progress from inside the chunks reaches process 0 (where a bar is drawn) for both runs, every 50
    # steps of a 150-step chunk, as in one process.
    assert a["ticks"] == ref["ticks"] == [[50, 2], [100, 2], [150, 2]] and b["ticks"] == []
    # Every process read the same whole (gathered) values.
    assert {k: v for k, v in a.items() if k != "ticks"} == {k: v for k, v in b.items() if k != "ticks"}
    assert ref["episodes"] == a["episodes"] == [6, 6]
    # The same episodes, return for return, and the same greedy evaluation. A per-device batch
    # of one run can change XLA's fusion, hence the last bits of the parameters, nothing more.
    assert a["returns"] == ref["returns"]
    assert a["eval"] == ref["eval"]
    for x, y in zip(a["params"], ref["params"]):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6)


def test_host_array_of_local_values_is_numpy_asarray():
    x = np.arange(6, dtype=np.float32).reshape(2, 3)
    np.testing.assert_array_equal(host_array(x), x)
    np.testing.assert_array_equal(host_array(np.float32(2)), np.float32(2))
    y = host_array(jnp.asarray(x))
    assert isinstance(y, np.ndarray) and y.dtype == np.float32
    np.testing.assert_array_equal(y, x)
