"""The parallel kernels run on numba's TBB layer where the tbb package is installed
(``phyxel._jit``): OpenMP's even split waits at every call for its slowest thread, which on
a busy machine made a step many times slower than on one thread."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import subprocess
import sys

import pytest

_CHILD = """
import numpy as np, numba
from phyxel.integrate import _kernels
x = np.zeros((64, 3)); v = np.ones((64, 3))
_kernels.drift(x, v, 0.5)
assert np.all(x == 0.5)
print(numba.threading_layer())
"""


def _has_tbb() -> bool:
    try:
        importlib.metadata.version("tbb")
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


@pytest.mark.skipif(not (sys.platform.startswith("linux") and platform.machine() == "x86_64"),
                    reason="the tbb wheels phyxel depends on are for x86-64 Linux here")
@pytest.mark.skipif(not _has_tbb(), reason="the tbb package is not installed")
def test_parallel_kernels_use_the_tbb_layer():
    # a fresh process: the layer is chosen once, at the first parallel call
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True,
                         check=True, env={**env, "PHYXEL_THREADS": "2"})
    assert out.stdout.strip().splitlines()[-1] == "tbb"
