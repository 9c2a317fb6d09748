"""Numba's side of :mod:`stereo._config`: imported on the first use of ``JIT`` / ``PJIT`` (that is, by the
first kernel module), never by ``import stereo``.

Fast loading of cached kernels
------------------------------
Before numba loads a cached function it refreshes its whole target context: it imports and registers every
typing and lowering table it has (``numba.np.arraymath``, which imports SciPy's BLAS wrappers, the
``numba.cpython`` modules, NumPy random, typed containers, ...). That one-off refresh costs about as much as
``import numpy, cv2, numba`` itself, although loading machine code from the cache needs none of it: only
numba's runtime (NRT) has to be set up. So the kernels of this package load with the runtime alone
(:func:`_load_overload`); numba still refreshes everything before it compiles anything, so a cache miss, or
any other numba code in the process, behaves as before. Functions of other packages keep numba's own path.
Set ``STEREO_NUMBA_FAST_LOAD=0`` to use numba's path for this package too (the results are the same).
Likewise the cache folder's writability is tested once per folder, not once per kernel at import
(:func:`_ensure_cache_path`).

First-compile notice
--------------------
The first time a kernel of this package is not found in the cache (a first run after installing, or after an
upgrade), :data:`on_miss` runs: :mod:`stereo._config` sets it to run the callbacks registered with
:func:`stereo._config.on_first_compile` once per process (the command line prints one line that kernels
are being compiled).
"""

from __future__ import annotations

import os
import tempfile

from numba.core import caching as _caching
from numba.core.runtime import nrt as _nrt

_PREFIX = __name__.split(".")[0] + "."
_PKG_DIR = os.path.dirname(os.path.abspath(__file__)) + os.sep
_numba_load_overload = _caching.Cache.load_overload


def _ours(cache) -> bool:
    return getattr(getattr(cache, "_py_func", None), "__module__", "").startswith(_PREFIX)


def _load_overload(self, sig, target_context):
    """``numba.core.caching.Cache.load_overload`` that, for this package's kernels, initialises only numba's
    runtime instead of refreshing the whole target context, and reports a miss (a compile follows)."""
    if not _ours(self):
        return _numba_load_overload(self, sig, target_context)
    if FAST_LOAD:
        _nrt.rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            cres = self._load_overload(sig, target_context)
    else:
        cres = _numba_load_overload(self, sig, target_context)
    if cres is None:
        on_miss()
    return cres


def _fast_load_supported() -> bool:
    """Whether numba has the internals :func:`_load_overload` uses (else numba's own path is kept)."""
    return all((hasattr(_caching.Cache, "_load_overload"), hasattr(_caching.Cache, "_guard_against_spurious_io_errors"),
                hasattr(getattr(_nrt, "rtsys", None), "initialize")))


#: called when a kernel of this package is not in the cache (a compile follows); set by :mod:`stereo._config`
#: (this module sits below it and does not import it)
on_miss = lambda: None  # noqa: E731

#: whether this package's cached kernels load without numba's full refresh (see the module docstring)
FAST_LOAD = os.environ.get("STEREO_NUMBA_FAST_LOAD", "1") != "0" and _fast_load_supported()

_numba_ensure_cache_path = _caching._CacheLocator.ensure_cache_path
_writable_checked: set = set()


def _ensure_cache_path(self):
    """``numba.core.caching._CacheLocator.ensure_cache_path`` that, for this package's kernels, tests that
    the cache folder is writable (by creating a temporary file) once per folder and process instead of once
    per kernel as each module is imported (the folder is still created if it went missing)."""
    if not str(getattr(self, "_py_file", "")).startswith(_PKG_DIR):
        return _numba_ensure_cache_path(self)
    path = self.get_cache_path()
    os.makedirs(path, exist_ok=True)
    if path not in _writable_checked:
        tempfile.TemporaryFile(dir=path).close()
        _writable_checked.add(path)


if getattr(_caching.Cache.load_overload, "__module__", None) != __name__:
    _caching.Cache.load_overload = _load_overload
    _caching._CacheLocator.ensure_cache_path = _ensure_cache_path
