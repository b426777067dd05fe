"""The one place numba is configured.

Every kernel in phyxel is decorated with :func:`njit` (serial) or :func:`njit_parallel`
(``prange`` loops). Both cache their machine code on disk (``cache=True``) so the second
run of a process does not compile again. ``NUMBA_DISABLE_JIT=1`` turns every kernel back
into plain Python, for debugging and coverage; numba honours that variable itself.

``PHYXEL_THREADS`` caps the number of threads the parallel kernels use.
"""

from __future__ import annotations

import os

import numba
from numba import prange

__all__ = ["njit", "njit_parallel", "prange", "set_threads"]

_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": False}


def njit(*args, **kwargs):
    """Serial kernel decorator (numba.njit with phyxel's caching policy)."""
    options = {**_OPTIONS, **kwargs}
    if args and callable(args[0]):
        return numba.njit(**options)(args[0])
    return numba.njit(*args, **options)


def njit_parallel(*args, **kwargs):
    """Parallel kernel decorator: like :func:`njit` with ``parallel=True`` for ``prange``."""
    options = {**_OPTIONS, "parallel": True, **kwargs}
    if args and callable(args[0]):
        return numba.njit(**options)(args[0])
    return numba.njit(*args, **options)


def set_threads(count: int | None) -> None:
    """Use ``count`` threads in parallel kernels (None: all cores)."""
    numba.set_num_threads(count or numba.config.NUMBA_NUM_THREADS)


if os.environ.get("PHYXEL_THREADS"):
    set_threads(int(os.environ["PHYXEL_THREADS"]))
