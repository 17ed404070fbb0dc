"""One BLAS thread: the learner's matrices are tiny (4 × 4, L × 4, N × 4), so extra BLAS threads only
cost — they spin and fight the learner for the cores (a 10 000-step curve of 8 seeds took 2.4× as
long with OpenBLAS's default threads on 2 cores). `one_blas_thread()` limits this process's BLAS to
one thread, once; the command line, the app and every `Learner` call it. VMC_BLAS_THREADS=n sets
another limit, VMC_BLAS_THREADS=0 leaves BLAS alone.
"""

from __future__ import annotations

import os

_limiter = None  # the threadpoolctl limiter, kept so the limit holds; None until set


def one_blas_thread() -> None:
    """Limit BLAS to one thread (or VMC_BLAS_THREADS) for the rest of this process (idempotent)."""
    global _limiter
    if _limiter is not None:
        return
    threads = int(os.environ.get("VMC_BLAS_THREADS", "1") or 1)
    if threads <= 0:
        _limiter = False
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # threadpoolctl is a dependency; without it, BLAS keeps its threads
        _limiter = False
        return
    _limiter = threadpool_limits(limits=threads, user_api="blas")
