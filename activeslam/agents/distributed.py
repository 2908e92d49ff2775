"""Multi-controller JAX: one training program over several processes (``jax.distributed``).

Every process runs the same script: it calls :func:`initialize` first, then builds the same
:class:`~activeslam.agents.trainer.Trainer`, whose run axis is then sharded over the global
devices (``jax.devices()``, all processes'), so each process steps only the runs on its own
devices. Arrays the trainer returns are *global*: a process holds only its shards, and
``np.asarray`` of one fails. :func:`host_array` reads the whole value on every process.

Example (two processes on one machine, CPU; the second passes ``process_id=1``)::

    from activeslam.agents import distributed
    distributed.initialize("127.0.0.1:12345", num_processes=2, process_id=0)
    runs, _ = trainer.init(keys)                       # jax.devices(): 2, one per process
    episodes = distributed.host_array(runs.episodes)   # i32[R] on both processes
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np
from jax.experimental import multihost_utils


def initialize(coordinator_address: str, num_processes: int, process_id: int) -> None:
    """Join the ``num_processes`` processes of one program (before any other JAX call).

    Args:
      coordinator_address: ``host:port`` where process 0 serves the coordination service.
      num_processes: processes of the program.
      process_id: this process's index, in ``[0, num_processes)``.

    CPU devices of different processes talk through gloo (the default of jax 0.10, set here
    so that an older default, no cross-process collectives at all, cannot creep back).
    """
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=coordinator_address, num_processes=num_processes,
                               process_id=process_id)


def host_array(x: Any) -> np.ndarray:
    """The whole value of ``x`` as a NumPy array on this host.

    A global array that spans other processes' devices is gathered from them
    (``process_allgather``): a collective, so every process must read the same arrays in
    the same order. Anything else (a fully addressable array, NumPy, a scalar) is
    ``np.asarray(x)``, the single-process behaviour unchanged.
    """
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
        return np.asarray(multihost_utils.process_allgather(x, tiled=True))
    return np.asarray(x)
