"""Numba options and input limits in one place.

This module must not import numba: ``import stereo`` stays light. Kernel modules do::

    import numba as nb
    from stereo._config import JIT, PJIT

    @nb.njit(**JIT)
    def _kernel(...): ...

``fastmath`` is set without ``nnan``/``ninf`` because NaN marks invalid disparities and must survive.

Compiled kernels are cached (``cache=True``) so that the second run of a command does not compile again.
Numba writes its cache next to the package (``__pycache__``) or in the user's cache folder
(``$NUMBA_CACHE_DIR``, else ``~/.cache/numba``); when neither is writable (a read-only install run by a
service account or in a container) numba would refuse to decorate the kernels. Then the cache goes to a
folder in the system's temporary directory (``stereo-numba-cache-<uid>``), and if that is not writable
either, kernels are compiled without a cache and one warning line says so.
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading

#: default largest image (declared width x height) that the readers of :mod:`stereo.io` decode:
#: 100 megapixels, about 1.2 GB as float32 RGB (``stereo.io.set_max_pixels``, ``--max-pixels``)
DEFAULT_MAX_PIXELS = 100_000_000

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}  # a set: numba rejects frozenset


def _writable(folder: str) -> bool:
    """Whether files can be created in ``folder`` (created if missing), tested by creating one."""
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
        return True
    except OSError:
        return False


def _user_cache_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "numba")


def _cache_setting() -> bool:
    """Choose where numba caches (see the module docstring); False = compile without a cache."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        if _writable(os.environ["NUMBA_CACHE_DIR"]):
            return True
    else:
        pkg = os.path.dirname(os.path.abspath(__file__))
        if _writable(os.path.join(pkg, "__pycache__")) or _writable(_user_cache_dir()):
            return True
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    fallback = os.path.join(tempfile.gettempdir(), f"stereo-numba-cache-{uid}")
    if _writable(fallback):
        os.environ["NUMBA_CACHE_DIR"] = fallback
        numba_config = sys.modules.get("numba.core.config")
        if numba_config is not None:  # numba already read its environment
            numba_config.CACHE_DIR = fallback
        return True
    sys.stderr.write("stereo: warning: no writable folder for numba's cache (package folder, user cache, "
                     "temporary folder); kernels are compiled on every run\n")
    return False


_NUMBA_OPTIONS = ("CACHE", "JIT", "PJIT", "JIT_NOALIAS")


def __getattr__(name: str):
    """``CACHE``, ``JIT``, ``PJIT`` and ``JIT_NOALIAS`` are computed on first use, by the first kernel module:
    that is when numba is imported anyway, so :mod:`stereo._numba` (fast loading of cached kernels,
    first-compile notice) is set up then, and a process that never runs a kernel never probes the cache
    folders."""
    if name not in _NUMBA_OPTIONS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    g = globals()
    with _lock:
        if name in g:  # another thread got here first
            return g[name]
        _set_numba_options(g)
        from . import _numba  # after NUMBA_CACHE_DIR is settled

        _numba.on_miss = notify_first_compile
        #: options for serial kernels none of whose array arguments overlap in memory: numba's ``noalias``
        #: flag (as numba gives the outlined body of a parallel loop), so that LLVM need not guard its
        #: vectorised loops against a store into one array changing another. A serial kernel with it runs
        #: at the speed of the same loop under ``prange`` and compiles in less than half the time (no
        #: parallel region); passing overlapping arrays to such a kernel is undefined
        g["JIT_NOALIAS"] = dict(g["JIT"], pipeline_class=_numba.NoAliasCompiler)
    return g[name]


_lock = threading.Lock()


def _set_numba_options(g: dict) -> None:
    #: whether compiled kernels are cached on disk (see the module docstring)
    g["CACHE"] = cache = _cache_setting()
    #: options for serial kernels. ``no_cfunc_wrapper``: numba would also compile (and optimise) a C-callable
    #: wrapper of every kernel, needed only to pass a kernel as a first-class function value, which this
    #: package does not do (7% less compile time on the first run; the kernels' code is unchanged)
    g["JIT"] = jit = dict(cache=cache, nogil=True, fastmath=FASTMATH, error_model="numpy", no_cfunc_wrapper=True)
    #: options for kernels that use ``numba.prange`` (only over disjoint outputs: results do not depend
    #: on the thread count)
    g["PJIT"] = dict(jit, parallel=True)


_first_compile: list = []


def on_first_compile(callback) -> None:
    """Call ``callback()`` (once per process) when a kernel of this package is about to be compiled because
    the cache does not hold it: the first run after installing takes seconds longer, and the command line
    says so (:mod:`stereo._numba`). Registering the same callback again does nothing."""
    if callback not in _first_compile:
        _first_compile.append(callback)


def forget_first_compile(callback) -> None:
    """Drop a callback of :func:`on_first_compile` that has not run (its context is over)."""
    if callback in _first_compile:
        _first_compile.remove(callback)


def notify_first_compile() -> None:
    """Run the :func:`on_first_compile` callbacks once (called by :mod:`stereo._numba` on a cache miss)."""
    while _first_compile:
        _first_compile.pop(0)()
