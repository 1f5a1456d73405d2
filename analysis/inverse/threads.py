"""One BLAS thread for numpy: the inverse search's small matrix products lose badly to OpenBLAS's thread pool.

Measured on the loaded 2-core development machine: ranking the GPS table for a sweep batch (33 decisions x 22k
gaits, one (33, 6) x (6, 22k) product) took 33 ms per request with OpenBLAS's default two threads and 4.8 ms with
one; the whole sweep chunk ran ~3.5x faster. The sweep's workers and the benchmarks call `single_thread_blas()`;
a vehicle process should too (or export OPENBLAS_NUM_THREADS=1 before it starts). numpy has no API for this
(threadpoolctl does; it is not a dependency), so the OpenBLAS libraries already loaded are found in
/proc/self/maps and their set_num_threads entry point is called through ctypes; anything else is a quiet no-op.
"""

from __future__ import annotations

import ctypes
import os

_SYMBOLS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
            "openblas_set_num_threads")


def single_thread_blas() -> int:
    """Limit every loaded OpenBLAS to one thread; returns how many libraries were set (0: none found or no /proc)."""
    os.environ["OPENBLAS_NUM_THREADS"] = "1"  # for processes started from this one
    import numpy  # noqa: F401  (its OpenBLAS must be loaded to be found)

    try:
        with open("/proc/self/maps") as fh:
            paths = {parts[-1] for line in fh
                     if (parts := line.split()) and "openblas" in parts[-1].lower() and ".so" in parts[-1]}
    except OSError:
        return 0
    done = 0
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SYMBOLS:
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(ctypes.c_int(1))
                done += 1
                break
    return done


def decision_threads(torch_threads: int = 1) -> None:
    """Threads for a process that decides gaits: one BLAS thread, and `torch_threads` intra-op threads for torch
    when it is loaded (torch's default, one per core, let single LSTM decisions stall for seconds on a loaded
    2-core machine: the device watchdog tripped; issue 16). Imports nothing that is not loaded already."""
    import sys

    if torch_threads < 1:
        raise ValueError(f"--threads must be at least 1, got {torch_threads}")
    single_thread_blas()
    os.environ["OMP_NUM_THREADS"] = str(torch_threads)  # for processes started from this one
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(torch_threads)
