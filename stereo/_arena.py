"""Large scratch buffers kept between calls: a per-process arena, released when idle.

A fresh array of hundreds of MB costs a page fault per 4 KiB page on its first touch, which on these
machines took longer than the kernel that fills it (matching at 4 MP slowed down by a third relative to
OpenCV). A kernel wrapper that needs a large buffer only for the duration of a call :func:`take` s it and
:func:`give` s it back; the next call of the same size reuses the same pages. A buffer is lent to one caller
at a time (taking removes it from the arena), so concurrent calls never share one. Everything kept is
dropped after :data:`IDLE_SECONDS` without a :func:`give`, or at once by :func:`release`, and never more
than :data:`MAX_KEEP` bytes are kept (larger buffers are simply freed).

The first :func:`take` also asks the C library (glibc) to keep freed heap memory in the process
(:func:`keep_heap`): the buffers of about a megabyte that every call allocates and frees (census codes,
padded images, disparity maps) were otherwise handed back to the system and faulted in again, about 1300
page faults per Teddy match (4-5 ms of 40 on these virtual machines).

No numba here: any layer may use it.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from typing import Any

import numpy as np

__all__ = ["take", "give", "release", "kept_bytes", "keep_heap", "IDLE_SECONDS", "MAX_KEEP"]

#: seconds without a :func:`give` after which the kept buffers are freed
IDLE_SECONDS = 10.0
#: most bytes kept in all
MAX_KEEP = 1 << 30

_lock = threading.Lock()
_kept: dict[str, np.ndarray] = {}  # key -> flat uint8 buffer
_timer: threading.Timer | None = None  # one timer per idle period, re-armed while buffers are in use
_last_give = 0.0
_heap_kept = False

#: glibc ``mallopt`` settings of :func:`keep_heap`: blocks below 32 MiB come from the heap (not a fresh
#: mapping), and up to 128 MiB of free memory at its top stays in the process
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
HEAP_MMAP_THRESHOLD = 32 << 20
HEAP_TRIM_THRESHOLD = 128 << 20


def keep_heap() -> bool:
    """Once per process, on Linux with glibc: keep freed memory of up to :data:`HEAP_TRIM_THRESHOLD` bytes in
    the heap and serve blocks below :data:`HEAP_MMAP_THRESHOLD` from it, so that repeated calls reuse pages
    instead of faulting fresh ones in (``mallopt`` ``M_TRIM_THRESHOLD`` / ``M_MMAP_THRESHOLD``; glibc's own
    defaults adapt the same thresholds at run time, up to 32 MiB, but trim the heap in between).
    ``STEREO_KEEP_HEAP=0`` in the environment leaves the C library as it is.

    Returns
    -------
    bool
        Whether the settings were applied by this call.
    """
    global _heap_kept
    if _heap_kept:
        return False
    _heap_kept = True
    if not sys.platform.startswith("linux") or os.environ.get("STEREO_KEEP_HEAP", "1") == "0":
        return False
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's C library
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, HEAP_MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD,
                                                                                  HEAP_TRIM_THRESHOLD))


def take(key: str, shape: tuple, dtype: Any) -> np.ndarray:
    """A C-contiguous array of ``shape`` and ``dtype`` (uninitialised): the buffer kept under ``key`` when it
    has room (between 1 and 1.25 times the bytes needed), else a new one.

    Parameters
    ----------
    key : str
        Name of the buffer (one per purpose, e.g. ``"match.volume"``).
    shape : tuple of int
        Shape of the array.
    dtype : numpy dtype
        Its element type.

    Returns
    -------
    ndarray
        Owned by the caller until it is given back with :func:`give`.
    """
    if not _heap_kept:
        keep_heap()
    dt = np.dtype(dtype)
    nbytes = int(np.prod(shape, dtype=np.int64)) * dt.itemsize
    with _lock:
        buf = _kept.pop(key, None)
    if buf is not None and nbytes <= buf.nbytes <= nbytes + nbytes // 4 and nbytes > 0:
        return buf[:nbytes].view(dt).reshape(shape)
    return np.empty(shape, dt)


def _base(arr: np.ndarray) -> np.ndarray | None:
    """The flat uint8 buffer behind ``arr`` (its own bytes when it owns them), or None when ``arr`` is not a
    C-contiguous array of whole bytes from the start of its buffer."""
    if not isinstance(arr, np.ndarray) or not arr.flags.c_contiguous:
        return None
    base = arr
    while isinstance(base.base, np.ndarray):
        base = base.base
    if base.ctypes.data != arr.ctypes.data or not base.flags.c_contiguous:
        return None
    return base.reshape(-1).view(np.uint8)


def give(key: str, arr: np.ndarray) -> None:
    """Keep ``arr``'s buffer under ``key`` for the next :func:`take` (the caller must not use ``arr`` any more).

    Parameters
    ----------
    key : str
        The name it was taken under.
    arr : ndarray
        An array from :func:`take` (or any C-contiguous array the caller owns).
    """
    flat = _base(arr)
    if flat is None or flat.nbytes > MAX_KEEP:
        return
    global _last_give
    with _lock:
        _kept.pop(key, None)
        total = sum(b.nbytes for b in _kept.values())
        if total + flat.nbytes > MAX_KEEP:
            _kept.clear()
        _kept[key] = flat
        _last_give = time.monotonic()
        if _timer is None:
            _arm(IDLE_SECONDS)


def _arm(seconds: float) -> None:
    global _timer
    _timer = threading.Timer(seconds, _expire)
    _timer.daemon = True
    _timer.start()


def _expire() -> None:
    """The timer: free the buffers when nothing was given back for :data:`IDLE_SECONDS`, else wait for the
    rest of that time."""
    global _timer
    with _lock:
        if _timer is not threading.current_thread():
            return  # released meanwhile
        left = _last_give + IDLE_SECONDS - time.monotonic()
        if left > 0 and _kept:
            _arm(left)
            return
        _kept.clear()
        _timer = None


def release() -> None:
    """Free every kept buffer now."""
    global _timer
    with _lock:
        _kept.clear()
        if _timer is not None:
            _timer.cancel()
        _timer = None


def kept_bytes() -> int:
    """Bytes kept in the arena now (int)."""
    with _lock:
        return sum(b.nbytes for b in _kept.values())
