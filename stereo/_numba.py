"""Numba's side of :mod:`stereo._config`: imported on the first use of ``JIT`` / ``PJIT`` (that is, by the
first kernel module), never by ``import stereo``.

Fast loading of cached kernels
------------------------------
Loading a kernel from numba's cache is mostly work that machine code does not need. This package's kernels
are loaded by :func:`_load_overload`, which leaves out four such costs; the machine code and the function
called are numba's own, so the results are the same:

- Before numba loads a cached function it refreshes its whole target context: it imports and registers every
  typing and lowering table it has (``numba.np.arraymath``, which imports SciPy's BLAS wrappers, the
  ``numba.cpython`` modules, NumPy random, typed containers, ...), about as long as
  ``import numpy, cv2, numba`` itself. Only numba's runtime (NRT) is needed to run cached code.
- The runtime's own functions (reference counting, allocation) are compiled by LLVM when it starts (about
  0.05 s); here they are compiled once with their object code kept in the cache folder
  (:func:`_init_runtime`, keyed by the numba and llvmlite versions and the CPU), and loaded from there.
- A cached function's environment names the module whose globals it keeps (numba's own
  ``numba.np.arrayobj`` for the arrays a kernel allocates), and numba imports that module to rebuild it:
  0.03-0.1 s of imports (``numba.cpython.unicode``, ``charseq``, ...). Compiled nopython code never reads
  those globals (only object-mode code does), so a module not imported yet is not imported for it
  (:func:`_rebuild_env`).
- Each cached function carries, besides its object code, the LLVM bitcode of its whole module, used only to
  link it into another function compiled later. Numba parses it, and walks its symbols, on load; here that is
  done when (if ever) it is used (:class:`_LazySymbols`, :func:`_lazy_library`).

And numba's type of an array argument first asks whether it is a ``numpy.ma.MaskedArray``, which imports
``numpy.ma`` (0.02-0.04 s); no array can be one before ``numpy.ma`` is imported, so until then numba's
function runs with a ``numpy`` whose ``ma.MaskedArray`` nothing is an instance of (:func:`_typeof_ndarray`).

These paths are taken only on the numba versions they were tested with (:data:`TESTED_NUMBA`); any other
numba loads this package's kernels its own way. Numba still refreshes everything before it compiles anything, so a cache miss, or any other numba code in the
process, behaves as before. Functions of other packages keep numba's own path. Set
``STEREO_NUMBA_FAST_LOAD=0`` to use numba's path for this package too (the results are the same). Likewise
the cache folder's writability is tested once per folder, not once per kernel at import
(:func:`_ensure_cache_path`).

Kernels without aliasing
------------------------
:class:`NoAliasCompiler` is numba's nopython pipeline with its ``noalias`` flag set (the array arguments'
pointers are marked ``noalias`` for LLVM): ``stereo._config.JIT_NOALIAS``.

First-compile notice
--------------------
The first time a kernel of this package is not found in the cache (a first run after installing, or after an
upgrade), :data:`on_miss` runs: :mod:`stereo._config` sets it to run the callbacks registered with
:func:`stereo._config.on_first_compile` once per process (the command line prints one line that kernels
are being compiled).
"""

from __future__ import annotations

import os
import pickle
import sys
import tempfile
import threading

import types

import llvmlite
import llvmlite.binding as _ll
import numba
import numpy as np
from numba.core import caching as _caching
from numba.core import compiler as _compiler
from numba.core import environment as _environment
from numba.core.runtime import nrt as _nrt
from numba.core.runtime import nrtdynmod as _nrtdynmod
from numba.core.typing import typeof as _typeof

_PREFIX = __name__.split(".")[0] + "."
_PKG_DIR = os.path.dirname(os.path.abspath(__file__)) + os.sep
_numba_load_overload = _caching.Cache.load_overload


def _ours(cache) -> bool:
    return getattr(getattr(cache, "_py_func", None), "__module__", "").startswith(_PREFIX)


def _load_overload(self, sig, target_context):
    """``numba.core.caching.Cache.load_overload`` that loads this package's kernels by :func:`_fast_load`,
    and reports a miss (a compile follows)."""
    if not _ours(self):
        return _numba_load_overload(self, sig, target_context)
    if FAST_LOAD:
        with self._guard_against_spurious_io_errors():
            cres = _fast_load(self, sig, target_context)
    else:
        cres = _numba_load_overload(self, sig, target_context)
    if cres is None:
        on_miss()
    return cres


def _fast_load(cache, sig, target_context):
    """What numba's ``Cache._load_overload`` does, with the runtime alone instead of the refreshed target
    context, the environments' modules not imported and the linking bitcode parsed lazily (module
    docstring). Returns the ``CompileResult``, or None when the cache does not hold ``sig``."""
    _init_runtime(target_context, cache.cache_path)
    if not cache._enabled:
        return None
    codegen = target_context.codegen()
    files = cache._cache_file
    name = files._load_index().get(cache._index_key(sig, codegen))
    if name is None:
        return None
    try:
        with open(files._data_path(name), "rb") as fh:
            payload = _CacheUnpickler(fh).load()
    except OSError:  # removed while the index still names it (as numba)
        return None
    libdata, fndesc = payload[0], payload[1]
    if isinstance(libdata, tuple) and len(libdata) == 3 and libdata[1] == "object":
        _install_unserialize(codegen)
        # the wrapper numba looks up right after loading (get_executable), known without the bitcode
        names = (fndesc.llvm_cpython_wrapper_name, fndesc.llvm_func_name)
        payload = (_ObjectCode(libdata, names),) + tuple(payload[1:])
    return cache._impl.rebuild(target_context, payload)


class _CacheUnpickler(pickle.Unpickler):
    """Unpickles a cache entry as numba does, with :func:`_rebuild_env` for numba's ``_rebuild_env``."""

    def find_class(self, module, name):
        if module == "numba.core.environment" and name == "_rebuild_env":
            return _rebuild_env
        return super().find_class(module, name)


def _rebuild_env(modname, consts, env_name):
    """``numba.core.environment._rebuild_env`` that does not import a module only to give a nopython
    function's environment its globals: when ``modname`` is not imported yet, the environment gets a
    dictionary holding only ``__name__`` (object-mode code reads the globals; nopython code, all this package
    compiles, never does)."""
    if modname in sys.modules:
        return _environment._rebuild_env(modname, consts, env_name)
    env = _environment.lookup_environment(env_name)
    if env is not None:
        return env
    env = _environment.Environment({"__name__": modname})
    env.consts[:] = consts
    env.env_name = env_name
    _environment.Environment._memo[env_name] = env
    return env


class _ObjectCode:
    """A cached library's state (numba's ``(name, "object", (object code, bitcode))``) with the symbol names
    needed at once; recognised by :func:`_unserialize_library`."""

    __slots__ = ("state", "names")

    def __init__(self, state, names):
        self.state = state
        self.names = names


def _install_unserialize(codegen) -> None:
    """Give ``codegen`` (numba's CPU code generator) an ``unserialize_library`` that builds
    :class:`_ObjectCode` states lazily and hands every other state to numba's method."""
    if "unserialize_library" not in vars(codegen):
        numba_unserialize = codegen.unserialize_library

        def unserialize_library(state):
            if isinstance(state, _ObjectCode):
                return _unserialize_library(codegen, state)
            return numba_unserialize(state)

        codegen.unserialize_library = unserialize_library


_lazy_classes: dict = {}
_parse_lock = threading.RLock()


def _lazy_library(base: type) -> type:
    """A subclass of numba's code library ``base`` whose module for linking (``_shared_module``) is parsed
    from its bitcode on first use and its symbols recorded then (as numba does on load)."""
    cls = _lazy_classes.get(base)
    if cls is not None:
        return cls

    class LazyCodeLibrary(base):
        _pending_bitcode = None
        _shared_value = None

        @property
        def _shared_module(self):
            if self._pending_bitcode is not None:
                with _parse_lock:
                    if self._pending_bitcode is not None:
                        mod = _ll.parse_bitcode(self._pending_bitcode)
                        self._codegen._engine._load_defined_symbols(mod)
                        self._shared_value, self._pending_bitcode = mod, None
            return self._shared_value

        @_shared_module.setter
        def _shared_module(self, mod):
            self._shared_value, self._pending_bitcode = mod, None

    LazyCodeLibrary.__name__ = LazyCodeLibrary.__qualname__ = "Lazy" + base.__name__
    _lazy_classes[base] = LazyCodeLibrary
    return LazyCodeLibrary


class _LazySymbols(set):
    """The set of symbol names numba's JIT engine knows are defined (``JitEngine._defined_symbols``), with the
    symbols of lazily loaded libraries added when a name is not found: membership answers as numba's eager
    set would."""

    def __init__(self, names=()):
        super().__init__(names)
        self.pending: list = []

    def __contains__(self, name):
        if set.__contains__(self, name):
            return True
        with _parse_lock:
            pending, self.pending = self.pending, []
            for lib in pending:
                lib._shared_module  # noqa: B018  (parses, records its symbols)
        return set.__contains__(self, name)


def _unserialize_library(codegen, code: _ObjectCode):
    """numba's ``CPUCodeLibrary._unserialize`` for object code, without parsing the linking bitcode."""
    name, _, (object_code, shared_bitcode) = code.state
    lib = _lazy_library(codegen._library_class)(codegen, name)
    lib.enable_object_caching()
    lib._set_compiled_object(object_code)
    lib._pending_bitcode = shared_bitcode
    lib._finalize_final_module()
    engine = codegen._engine
    with _parse_lock:
        if not isinstance(engine._defined_symbols, _LazySymbols):
            engine._defined_symbols = _LazySymbols(engine._defined_symbols)
        engine._defined_symbols.update(code.names)
        engine._defined_symbols.pending.append(lib)
    return lib


def _init_runtime(target_context, folder: str) -> None:
    """Start numba's runtime (``rtsys.initialize``) with its LLVM-compiled functions loaded from the object
    code kept in ``folder`` (compiled and kept there the first time, or when numba, llvmlite or the CPU
    changed)."""
    rtsys = _nrt.rtsys
    if rtsys._init:
        return
    path = os.path.join(folder, f"stereo-nrt.py{sys.version_info[0]}{sys.version_info[1]}.nbc")

    def compile_nrt_functions(ctx):
        codegen = ctx.codegen()
        key = (numba.__version__, llvmlite.__version__, codegen.magic_tuple())
        try:
            with open(path, "rb") as fh:
                saved_key, state = pickle.load(fh)
            if saved_key == key:
                return codegen.unserialize_library(state)
        except Exception:  # missing, unreadable or from another version: compile
            pass
        ir_mod, library = _nrtdynmod.create_nrt_module(ctx)
        library.enable_object_caching()
        library.add_ir_module(ir_mod)
        library.finalize()
        if not library.has_dynamic_globals:
            _write_atomically(path, pickle.dumps((key, library.serialize_using_object_code()), protocol=-1))
        return library

    numba_compile = _nrtdynmod.compile_nrt_functions
    _nrtdynmod.compile_nrt_functions = compile_nrt_functions  # called by rtsys.initialize (compiler lock held)
    try:
        rtsys.initialize(target_context)
    finally:
        _nrtdynmod.compile_nrt_functions = numba_compile


def _write_atomically(path: str, data: bytes) -> None:
    """``data`` into ``path`` by a rename (readers see the old file or the new one); failures are ignored (the
    runtime is then compiled again next time)."""
    try:
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".stereo-nrt-")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
    except OSError:
        pass


class _NumpyBeforeMa:
    """``numpy`` as seen by numba's array typing before ``numpy.ma`` is imported: ``ma.MaskedArray`` is a class
    of which nothing is an instance; every other attribute is numpy's."""

    ma = types.SimpleNamespace(MaskedArray=type("NoMaskedArray", (), {}))

    def __getattr__(self, name):
        return getattr(np, name)


def _without_ma(fn):
    """``fn`` (numba's typeof of ``np.ndarray``) with the global ``np`` replaced by :class:`_NumpyBeforeMa`."""
    g = dict(fn.__globals__, np=_NumpyBeforeMa())
    out = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
    out.__kwdefaults__, out.__doc__ = fn.__kwdefaults__, fn.__doc__
    return out


_numba_typeof_ndarray = _typeof.typeof_impl.dispatch(np.ndarray)
_typeof_ndarray_before_ma = _without_ma(_numba_typeof_ndarray)


def _typeof_ndarray(val, c):
    """numba's type of an array, without importing ``numpy.ma`` to rule out a masked array while none can
    exist (see the module docstring)."""
    if "numpy.ma" in sys.modules:
        return _numba_typeof_ndarray(val, c)
    return _typeof_ndarray_before_ma(val, c)


class NoAliasCompiler(_compiler.CompilerBase):
    """numba's nopython pipeline for a function none of whose array arguments overlap in memory: with the
    ``noalias`` flag, which numba otherwise sets only on the outlined body of a ``prange`` loop (when its
    alias analysis finds no overlap), LLVM may assume a store into one array leaves the others unchanged
    and vectorises without run-time overlap checks. Used through ``stereo._config.JIT_NOALIAS``."""

    def define_pipelines(self):
        self.state.flags.noalias = True
        return [_compiler.DefaultPassBuilder.define_nopython_pipeline(self.state)]


#: numba minor versions whose internals :func:`_fast_load` was written and tested against; any other keeps
#: numba's own loading path
TESTED_NUMBA = ((0, 68),)


def _fast_load_supported() -> bool:
    """Whether numba is a tested version (:data:`TESTED_NUMBA`) with the internals :func:`_fast_load` uses
    (else numba's own path is kept)."""
    try:
        version = tuple(int(x) for x in numba.__version__.split(".")[:2])
    except ValueError:
        return False
    if version not in TESTED_NUMBA:
        return False
    cache, files = _caching.Cache, _caching.IndexDataCacheFile
    return all((hasattr(cache, "_guard_against_spurious_io_errors"), hasattr(cache, "_index_key"),
                hasattr(files, "_load_index"), hasattr(files, "_data_path"),
                hasattr(getattr(_nrt, "rtsys", None), "initialize"), hasattr(_nrtdynmod, "create_nrt_module"),
                hasattr(_nrtdynmod, "compile_nrt_functions"), hasattr(_environment, "_rebuild_env"),
                hasattr(_environment, "lookup_environment")))


#: called when a kernel of this package is not in the cache (a compile follows); set by :mod:`stereo._config`
#: (this module sits below it and does not import it)
on_miss = lambda: None  # noqa: E731

#: whether this package's cached kernels load by :func:`_fast_load` (see the module docstring)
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
    if FAST_LOAD and "np" in getattr(_numba_typeof_ndarray, "__globals__", {}):
        _typeof.typeof_impl.register(np.ndarray)(_typeof_ndarray)
