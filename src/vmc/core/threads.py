"""Threads: one for BLAS, and several for independent networks.

One BLAS thread: the learner's matrices are tiny (4 × 4, L × 4, N × 4), so extra BLAS threads only
cost — they spin and fight the learner for the cores (a 10 000-step curve of 8 seeds took 2.4× as
long with OpenBLAS's default threads on 2 cores). `one_blas_thread()` limits this process's BLAS to
one thread, once; the command line, the app and every `Learner` call it. VMC_BLAS_THREADS=n sets
another limit, VMC_BLAS_THREADS=0 leaves BLAS alone. (The 2.4× is the issue's measurement on a
quiet machine; re-measure with `VMC_BLAS_THREADS=0 vmc curve ...` against `vmc curve ...`.)

Networks are independent, so `per_network` splits many of them among threads, each taking some
networks whole: the compiled rule and evaluation (vmc.model.kernel, rapid learning's step with it)
release the GIL, and each thread writes only its own networks' rows (rapid learning's self-model
fits too, in NumPy, each network from its own moves and generator), so the results are bit for bit
those of one thread. VMC_THREADS=n sets the number of threads (1: none),
by default the cores this process may use.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

_limiter = None  # the threadpoolctl limiter, kept so the limit holds; None until set
_pool: ThreadPoolExecutor | None = None  # the threads of per_network, made when first needed
_pool_size = 0
_pool_lock = threading.Lock()


def one_blas_thread() -> None:
    """Limit BLAS to one thread (or VMC_BLAS_THREADS) for the rest of this process.

    Each call also limits the BLAS libraries loaded since the last (SciPy's comes with the URDF
    loader, after NumPy's); it costs about a millisecond.
    """
    global _limiter
    threads = int(os.environ.get("VMC_BLAS_THREADS", "1") or 1)
    if threads <= 0:
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # threadpoolctl is a dependency; without it, BLAS keeps its threads
        return
    _limiter = threadpool_limits(limits=threads, user_api="blas")


def threads() -> int:
    """Threads for independent networks: VMC_THREADS, else the cores this process may use."""
    value = os.environ.get("VMC_THREADS", "")
    if value.strip():
        try:
            return max(1, int(value))
        except ValueError:
            raise ValueError(f"VMC_THREADS must be a whole number of threads, got {value!r}") from None
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def per_network(K: int, big: bool, run) -> None:
    """run(networks: slice) for all K networks: in one call, or (big enough work, several threads)
    in contiguous parts, the first in this thread and the others in the pool's threads."""
    parts = min(K, threads()) if big and K > 1 else 1
    if parts <= 1:
        run(slice(None))
        return
    global _pool, _pool_size
    with _pool_lock:
        if _pool_size < parts - 1:  # (the old pool's threads end when idle)
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool, _pool_size = ThreadPoolExecutor(parts - 1, thread_name_prefix="vmc-networks"), parts - 1
        pool = _pool
    bounds = [round(K * i / parts) for i in range(parts + 1)]
    futures = [pool.submit(run, slice(a, b)) for a, b in zip(bounds[1:-1], bounds[2:])]
    try:
        run(slice(bounds[0], bounds[1]))
    finally:
        for f in futures:
            f.result()
