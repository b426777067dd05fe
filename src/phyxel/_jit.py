"""The one place numba is configured.

Every kernel in phyxel is decorated with :func:`njit` (serial) or :func:`njit_parallel`
(``prange`` loops). Both cache their machine code on disk (``cache=True``) so the second
run of a process does not compile again. ``NUMBA_DISABLE_JIT=1`` turns every kernel back
into plain Python, for debugging and coverage; numba honours that variable itself.

``PHYXEL_THREADS`` caps the number of threads the parallel kernels use.

The parallel kernels run on numba's TBB threading layer (the ``tbb`` package). Its tasks
are taken by whichever thread is free, so when another process holds a core the caller
does the work itself. OpenMP, numba's fallback, splits a loop evenly and waits at the end
for its slowest thread: on a shared 2-core machine every parallel call then waits for a
scheduler time slice, and a plate step took 17× as long as on one thread (BENCHMARKS.md,
"Threads on a busy machine").

numba checks a cached kernel against its own source file only, not against the kernels it
calls from other files, so an edit to a shared helper could leave stale machine code in
use. The cache therefore lives in a folder named after a hash of all of phyxel's kernel sources
(under ``$XDG_CACHE_HOME/phyxel/numba``, or ``NUMBA_CACHE_DIR`` when that is set).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import sys
from pathlib import Path

import numba
from numba import prange

__all__ = ["njit", "njit_parallel", "prange", "set_threads"]

def _source_hash() -> str:
    digest = hashlib.sha1()
    for path in sorted(Path(__file__).resolve().parent.rglob("*.py")):
        text = path.read_bytes()
        if b"@njit" in text:  # the files with kernels; edits elsewhere keep the cache
            digest.update(text)
    return digest.hexdigest()[:16]


def _load_tbb() -> None:
    """Load the ``tbb`` package's library by path. pip puts it in the environment's lib
    folder, which the dynamic loader does not search, so numba would not find it by name
    and would fall back to OpenMP."""
    if not sys.platform.startswith("linux"):
        return
    for folder in dict.fromkeys((Path(sys.prefix) / "lib", Path(sys.base_prefix) / "lib")):
        library = folder / "libtbb.so.12"
        if library.exists():
            try:
                ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
            except OSError:
                continue
            return


_load_tbb()

if not os.environ.get("NUMBA_CACHE_DIR"):
    _home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    # through the environment, so numba's own re-reads of its configuration keep it
    os.environ["NUMBA_CACHE_DIR"] = str(_home / "phyxel" / "numba" / _source_hash())
    numba.config.reload_config()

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
