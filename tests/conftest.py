"""What every test module shares: its compiled programs are released when it ends.

XLA's CPU code takes a few memory maps per kernel, and the suite compiles hundreds of
programs; kept all at once in one process they pass the kernel's limit on memory maps
(``vm.max_map_count``, 65,530 by default) and a later compilation dies with a segmentation
fault. Each module compiles what it needs again.
"""

import gc

import jax
import pytest

from activeslam import evaluation
from activeslam.exploration import bench


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    yield
    bench.release_programs()
    evaluation.release_compiled()
    jax.clear_caches()
    gc.collect()
