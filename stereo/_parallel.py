"""Two-thread stages on Python threads: :func:`run_pair` (two jobs) and :func:`row_threads` (two row halves).

A kernel that releases the GIL (``nogil=True``, as ``stereo._config.JIT`` sets) run on two Python threads
does the work of a numba parallel loop on two cores. The second thread is one persistent helper. Serial
kernels compile faster than parallel ones (a numba parallel region costs a second or more on the first run
of a command); a kernel that does use ``prange`` over its row range is run with numba limited to each
calling thread, so no OpenMP worker is woken (see :func:`row_threads`). Results do not depend on the
number of threads: each call writes only its rows.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Callable

_POOL_NAME = "stereo-worker"
_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def _second_thread() -> ThreadPoolExecutor | None:
    """The one persistent helper thread (starting a thread per call costs about 0.1 ms), or None when
    called from that thread itself (work is then done serially, never queued behind itself)."""
    global _pool
    if threading.current_thread().name.startswith(_POOL_NAME):
        return None
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix=_POOL_NAME)
    return _pool


def run_pair(first: Callable[[], object], second: Callable[[], object]) -> None:
    """Run ``first()`` here and ``second()`` on the helper thread at the same time (one after the other
    when numba is limited to one thread); exceptions of either are re-raised here."""
    import numba

    pool = _second_thread() if numba.get_num_threads() >= 2 else None
    if pool is None:
        first()
        second()
        return
    fut: Future = pool.submit(second)
    try:
        first()
    finally:
        err = fut.exception()
    if err is not None:
        raise err


def _one_numba_thread(kernel: Callable, *args) -> None:
    """``kernel(*args)`` with numba limited to this thread (the setting is per thread), so that a kernel
    with a ``prange`` over its row range runs as a team of one and wakes no OpenMP worker."""
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        kernel(*args)
    finally:
        numba.set_num_threads(n)


def row_threads(kernel: Callable, rows: int, *args) -> None:
    """``kernel(*args, y0, y1)`` over two halves of ``range(rows)`` on two threads (one thread when numba
    is limited to one, e.g. ``NUMBA_NUM_THREADS=1``, or for a single row).

    The kernel may be serial or loop with ``numba.prange(y0, y1)``: each thread runs it with numba limited
    to that thread. A prange kernel is sometimes the faster code (numba outlines the loop body into its own
    function, which LLVM optimises better: 14 ms against 17 ms for the AD-census volume on one core), and
    run this way it leaves no OpenMP worker spinning after it: those spin for milliseconds after a parallel
    loop and took a core from the next two-thread stage (SGM's passes ran 1.5x slower)."""
    if rows < 2:
        kernel(*args, 0, rows)
        return
    half = rows // 2
    run_pair(lambda: _one_numba_thread(kernel, *args, 0, half),
             lambda: _one_numba_thread(kernel, *args, half, rows))
