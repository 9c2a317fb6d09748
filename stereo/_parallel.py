"""Two-thread stages on Python threads: :func:`run_pair` (two jobs) and :func:`row_threads` (two row halves).

A kernel that releases the GIL (``nogil=True``, as ``stereo._config.JIT`` sets) run on two Python threads
does the work of a numba parallel loop on two cores. The second thread is one persistent helper. Serial
kernels compile faster than parallel ones (a numba parallel region costs a second or more on the first run
of a command); a kernel that does use ``prange`` over its row range is run with numba limited to each
calling thread, so no OpenMP worker is woken (see :func:`row_threads`). Results do not depend on the
number of threads: each call writes only its rows.
"""

from __future__ import annotations

import os
import threading
from typing import Callable

_POOL_NAME = "stereo-worker"


class _Job:
    """A call handed to the helper thread, with its outcome."""

    __slots__ = ("fn", "done", "error")

    def __init__(self, fn: Callable[[], object]):
        self.fn = fn
        self.done = threading.Event()
        self.error: BaseException | None = None


class _Helper:
    """The one persistent helper thread (starting a thread per call costs about 0.1 ms; a
    ``concurrent.futures`` pool would cost its import, 0.01 s of a command's start-up). Jobs run one at a
    time in the order given."""

    def __init__(self):
        self._jobs: list[_Job] = []
        self._cv = threading.Condition()
        threading.Thread(target=self._loop, name=_POOL_NAME + "_0", daemon=True).start()

    def submit(self, fn: Callable[[], object]) -> _Job:
        job = _Job(fn)
        with self._cv:
            self._jobs.append(job)
            self._cv.notify()
        return job

    def _loop(self):
        while True:
            with self._cv:
                while not self._jobs:
                    self._cv.wait()
                job = self._jobs.pop(0)
            try:
                job.fn()
            except BaseException as e:  # handed to the caller, which re-raises it
                job.error = e
            finally:
                job.done.set()


_pool: _Helper | None = None
_pool_lock = threading.Lock()


def _forget_pool() -> None:
    """In a forked child the helper thread does not exist: the next call starts one."""
    global _pool, _pool_lock
    _pool, _pool_lock = None, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def _second_thread() -> _Helper | None:
    """The helper thread, or None when called from that thread itself (work is then done serially, never
    queued behind itself)."""
    global _pool
    if threading.current_thread().name.startswith(_POOL_NAME):
        return None
    with _pool_lock:
        if _pool is None:
            _pool = _Helper()
    return _pool


def run_pair(first: Callable[[], object], second: Callable[[], object]) -> None:
    """Run ``first()`` here and ``second()`` on the helper thread at the same time (one after the other
    when numba is limited to one thread); exceptions of either are re-raised here (``first``'s when both
    fail), after both have finished."""
    import numba

    pool = _second_thread() if numba.get_num_threads() >= 2 else None
    if pool is None:
        first()
        second()
        return
    job = pool.submit(second)
    try:
        first()
    finally:
        job.done.wait()
    if job.error is not None:
        raise job.error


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
    to that thread. A prange kernel can be the faster code (numba compiles the outlined loop body with its
    ``noalias`` flag, which a serial kernel gets from ``stereo._config.JIT_NOALIAS`` without the parallel
    region's compile time), and run this way it leaves no OpenMP worker spinning after it: those spin for
    milliseconds after a parallel loop and took a core from the next two-thread stage (SGM's passes ran
    1.5x slower)."""
    if rows < 2:
        kernel(*args, 0, rows)
        return
    half = rows // 2
    run_pair(lambda: _one_numba_thread(kernel, *args, 0, half),
             lambda: _one_numba_thread(kernel, *args, half, rows))
