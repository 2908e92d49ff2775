"""What every test module shares: its compiled programs are released when it ends.

XLA's CPU code takes a few memory maps per kernel, and the suite compiles hundreds of
programs; kept all at once in one process they pass the kernel's limit on memory maps
(``vm.max_map_count``, 65,530 by default) and a later compilation dies with a segmentation
fault. Each module compiles what it needs again, from XLA's persistent compilation cache: the
suite shares one cache folder for the session (its child processes too, notebooks and CLIs),
so a program any module compiled before is read back instead of compiled again.
"""

import gc
import os
import shutil
import tempfile

import jax
import pytest

from activeslam import evaluation
from activeslam.exploration import bench

MIN_COMPILE_S = 0.5  # programs that compile faster are not worth a file


def pytest_configure(config):
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):  # the caller chose a cache: keep it
        return
    folder = tempfile.mkdtemp(prefix="activeslam-xla-cache-")
    config._activeslam_xla_cache = folder
    # In the environment for the subprocesses tests start (CLIs, notebook kernels), and here.
    os.environ.update(JAX_COMPILATION_CACHE_DIR=folder, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=str(MIN_COMPILE_S))
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_S)


def pytest_unconfigure(config):
    folder = getattr(config, "_activeslam_xla_cache", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    yield
    bench.release_programs()
    evaluation.release_compiled()
    jax.clear_caches()
    gc.collect()


@pytest.fixture(scope="session")
def sweep_quick(tmp_path_factory):
    """``python -m experiments.sweep --quick`` run once for the session (its tests and the
    reproduction's report, which cites it)."""
    from experiments import sweep

    out = tmp_path_factory.mktemp("sweep")
    assert sweep.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    return out

