"""Read-only installs: when neither the package folder nor the user's cache folder is writable, kernels
still compile (cached in a temporary folder, or uncached with one warning line) instead of crashing."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest


CODE = ("import numpy as np, stereo.costs as c; "
        "v = c.build_volume(np.zeros((8, 12), np.float32), np.zeros((8, 12), np.float32), cost='ad', ndisp=4); "
        "print('ok', v.shape)")


@pytest.fixture
def readonly_install():
    """A copy of the package under test in a folder the test process cannot write to."""
    import stereo

    base = Path(tempfile.mkdtemp(prefix="stereo-ro-"))
    shutil.copytree(Path(stereo.__file__).resolve().parent, base / "stereo",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for root, dirs, files in os.walk(base):
        for n in dirs + files:
            os.chmod(os.path.join(root, n), 0o555 if n in dirs else 0o444)
    os.chmod(base, 0o555)
    yield base
    for root, dirs, _ in os.walk(base):
        for n in dirs:
            os.chmod(os.path.join(root, n), 0o755)
    os.chmod(base, 0o755)
    shutil.rmtree(base, ignore_errors=True)


def _run(install: Path, tmpdir: Path, unprivileged):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_", "STEREO_"))}
    env.update(PYTHONPATH=str(install), HOME=str(install), TMPDIR=str(tmpdir))  # a read-only home
    return subprocess.run(unprivileged([sys.executable, "-c", CODE]), cwd=str(install), env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX permissions")
def test_readonly_install_caches_in_a_temporary_folder(readonly_install, unprivileged):
    tmp = Path(tempfile.mkdtemp(prefix="stereo-tmp-"))
    os.chmod(tmp, 0o777)
    try:
        r = _run(readonly_install, tmp, unprivileged)
        assert r.returncode == 0, r.stderr[-2000:]
        assert "ok (8, 12, 4)" in r.stdout
        assert "Traceback" not in r.stderr
        caches = list(tmp.glob("stereo-numba-cache-*"))
        assert caches and any(p.suffix in (".nbi", ".nbc") for p in caches[0].rglob("*")), r.stderr
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def test_nothing_writable_runs_uncached_with_one_warning(monkeypatch, capsys):
    """No writable folder at all (the temporary folder included): no cache, one warning line."""
    import stereo._config as cfg

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(cfg, "_writable", lambda folder: False)
    assert cfg._cache_setting() is False
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "warning" in lines[0] and "cache" in lines[0]
    import numba as nb

    @nb.njit(**dict(cfg.JIT, cache=False))
    def add_one(x):
        return x + 1

    assert add_one(1) == 2


# a small kernel of the package (stereo.refine's left-right check), run in a new process; prints its result,
# whether numba's full target refresh happened (it imports numba.np.arraymath) and whether the first-compile
# callbacks ran; then a second kernel (stereo._nbmath.luma) called directly and from a function compiled in
# the same process (numba refreshes then, as it always does, and links the loaded kernel into the new one),
# whether the JIT engine knows every symbol the loaded kernel defines, whether numba.np.arrayobj (which
# only an object-mode caller would need, for the environments of numba's array functions) or numpy.ma (which
# numba's array typing imports to rule out masked arrays) was imported, and that masked arrays are still
# refused once numpy.ma is
FAST_CODE = """
import sys, numpy as np, numba as nb, llvmlite.binding as ll
import stereo._config as cfg
fired = []
cfg.on_first_compile(lambda: fired.append(1))
from stereo.refine import lr_check
rng = np.random.default_rng(3)
dl = rng.uniform(0, 5, (9, 14)).astype(np.float32); dl[2, 3] = np.nan
dr = rng.uniform(0, 5, (9, 14)).astype(np.float32)
out = lr_check(dl, dr, max_diff=1.0)
out = out[0] if isinstance(out, tuple) else out
from stereo._nbmath import luma
img = rng.uniform(0, 255, (5, 7, 3)).astype(np.float32)
g1 = np.empty((5, 7), np.float32)
luma(img, g1)
refreshed = 'numba.np.arraymath' in sys.modules
arrayobj = 'numba.np.arrayobj' in sys.modules or 'numpy.ma' in sys.modules
lib = next(iter(luma.overloads.values())).library
bitcode = getattr(lib, '_pending_bitcode', None)
mod = ll.parse_bitcode(bitcode) if bitcode is not None else lib._get_module_for_linking()
names = [g.name for g in list(mod.functions) + list(mod.global_variables) if not g.is_declaration]
known = bool(names) and all(lib.codegen._engine.is_symbol_defined(n) for n in names)
@nb.njit
def later(a):
    return a.sum()
assert later(np.arange(4.0)) == 6.0
@nb.njit
def calls_ours(img, g):
    luma(img, g)
    return g.sum()
g2 = np.empty((5, 7), np.float32)
total = calls_ours(img, g2)
linked = np.array_equal(g1, g2) and abs(total - float(g1.sum(dtype=np.float64))) < 1e-3 * abs(total)
import numpy.ma
try:
    nb.typeof(np.ma.array([1.0, 2.0]))
    linked = False  # numba refuses masked arrays
except nb.core.errors.NumbaTypeError:
    pass
print(out.tobytes().hex(), refreshed, len(fired), g1.tobytes().hex(), arrayobj, known, linked)
"""


def _fast(cache_dir, **env):
    e = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "STEREO_"))}
    e.update(NUMBA_CACHE_DIR=str(cache_dir), **env)
    r = subprocess.run([sys.executable, "-c", FAST_CODE], env=e, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    out, refreshed, fired, gray, arrayobj, known, linked = r.stdout.split()
    assert known == "True" and linked == "True", r.stdout  # every path: symbols known, the kernel links
    return out + gray, refreshed == "True", int(fired), arrayobj == "True"


def test_cached_kernels_load_without_numba_refresh(tmp_path):
    """A cold run compiles (numba refreshes, the first-compile callbacks run once); a warm run loads the
    kernels without numba's full refresh, without importing numba's array module for their environments or
    numpy.ma for their arguments' types, and without the callbacks, with the same results; numba's own path
    (STEREO_NUMBA_FAST_LOAD=0) gives the same results too; in every case a function compiled afterwards, also
    one calling a loaded kernel, works, the JIT engine knows the loaded kernel's symbols and masked arrays are
    refused. The runtime's object code is kept in the cache folder; a damaged copy of it is compiled again."""
    cold, cold_refreshed, cold_fired, _ = _fast(tmp_path)
    nrt = list(tmp_path.rglob("stereo-nrt.*.nbc"))
    assert len(nrt) == 1
    warm, warm_refreshed, warm_fired, warm_arrayobj = _fast(tmp_path)
    slow, slow_refreshed, slow_fired, _ = _fast(tmp_path, STEREO_NUMBA_FAST_LOAD="0")
    assert cold_refreshed and cold_fired == 1
    assert not warm_refreshed and warm_fired == 0 and not warm_arrayobj
    assert slow_refreshed and slow_fired == 0
    assert warm == cold == slow
    nrt[0].write_bytes(b"damaged")
    again, again_refreshed, again_fired, _ = _fast(tmp_path)
    assert again == cold and not again_refreshed and again_fired == 0
    assert nrt[0].read_bytes() != b"damaged"  # compiled and kept again


@pytest.mark.compile_notice
def test_first_compile_notice_once_and_not_quiet(capsys):
    from cli._common import _announce_first_compile

    import stereo._config as cfg

    saved = list(cfg._first_compile)
    try:
        cfg._first_compile.clear()
        _announce_first_compile(False)  # --quiet
        cfg.notify_first_compile()
        assert capsys.readouterr().err == ""
        _announce_first_compile(True)
        _announce_first_compile(True)  # a second command in the same process registers nothing new
        cfg.notify_first_compile()
        cfg.notify_first_compile()
        lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "compiling" in lines[0] and "cache" in lines[0]
    finally:
        cfg._first_compile[:] = saved


def test_background_compile_fills_the_cache(tmp_path, monkeypatch):
    """On a cold cache the CLI compiles the refinement kernels in a second process: it leaves them in the
    cache the run uses; the progress callback the command gets passes every call on, waiting for that
    process when the refine stage starts; nothing is started for a method refined otherwise, or when no
    kernel had to be compiled."""
    from cli._common import background_compile as background_refine_compile

    import stereo._config as cfg

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    saved = list(cfg._first_compile)
    calls = []
    try:
        cfg._first_compile.clear()
        with background_refine_compile(dict(preset="patchmatch", fill=True), None) as p:
            assert p is None and cfg._first_compile == []
        with background_refine_compile(dict(preset="default"), None) as p:
            pass  # no compile happened: nothing started, the callback is dropped
        assert cfg._first_compile == []
        bg = background_refine_compile(dict(preset="default", fill=True), lambda *a: calls.append(a))
        with bg as p:
            assert bg.settings == dict(speckle_size=100, speckle_range=2.0, median=3, fill=True)
            cfg.notify_first_compile()  # what stereo._numba does on the first cache miss
            assert bg.proc is not None
            p(0, 3, "cost")
            assert bg.proc.poll() is None or bg.proc.returncode == 0
            p(2, 3, "refine")
            # the stage goes on once the second process reports its kernels cached (not at its exit)
            assert "refine" in bg.done
            names = {p.name.split("-")[0] for p in tmp_path.rglob("*.nbi")}
            assert {"_filters_nb._nan_median3", "_fill_nb._fill_rows", "_filters_nb._valid_range"} <= names, names
        assert calls == [(0, 3, "cost"), (2, 3, "refine")]
    finally:
        cfg._first_compile[:] = saved
    assert not any(n.startswith("_census_nb.") for n in names), names  # the cost kernels stay here


def test_background_compile_with_the_range_known_compiles_the_cost_kernels_ahead(tmp_path, monkeypatch):
    """With the disparity count and channels known (stereo demo), the optimiser's kernels compile in this
    process first (warm_up); a cache miss there starts the second process with the cost kernels, the cost
    stage waits for them (their cache files exist then) and the refine stage for the rest (likewise), except
    the hole filling, which this process compiles after its warm-up."""
    import stereo.pipelines.match as pm
    from cli._common import background_compile

    import stereo._config as cfg

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    warmed = []

    def warm_up(options, **kw):  # the first cache miss happens in the warm-up
        warmed.append((options, kw))
        cfg.notify_first_compile()

    monkeypatch.setattr(pm, "warm_up", warm_up)
    import stereo.refine as refine

    filled, fill_holes = [], refine.fill_holes
    monkeypatch.setattr(refine, "fill_holes", lambda d, **kw: filled.append(kw) or fill_holes(d, **kw))
    saved = list(cfg._first_compile)
    try:
        cfg._first_compile.clear()
        bg = background_compile(dict(preset="default", fill=True), None, ndisp=32, channels=3)
        with bg as p:
            assert warmed == [(dict(preset="default", fill=True), dict(ndisp=32, channels=3))]
            assert bg.proc is not None and bg.cost_ahead
            assert filled == [dict(mode="background")]  # the hole filling compiles here
            p(0, 3, "cost")
            assert "cost" in bg.done
            names = {q.name.split("-")[0] for q in tmp_path.rglob("*.nbi")}
            assert {"_census_nb._ad_census_kernel", "_census_nb._census_kernel"} <= names, names
            p(2, 3, "refine")
            assert "refine" in bg.done
            names = {q.name.split("-")[0] for q in tmp_path.rglob("*.nbi")}
            assert {"_filters_nb._nan_median3", "_filters_nb._valid_range"} <= names, names
            assert "_fill_nb._fill_rows" not in names, names  # not in the second process
    finally:
        cfg._first_compile[:] = saved


@pytest.mark.parametrize("channels", [3, 1])
def test_warm_up_compiles_what_match_runs(channels):
    """After warm_up of the cost and optimise steps and the refinement, a match with the same options and
    disparity count on images of another size compiles nothing more (the same kernels and types)."""
    import numpy as np
    from numba.core import event

    import stereo
    from stereo.pipelines.match import refine_disparity, warm_map, warm_up

    opts = dict(preset="default", fill=True)
    for stage in ("cost", "optimize"):
        warm_up(opts, ndisp=48, stage=stage, channels=channels)
    refine_disparity(warm_map(), speckle_size=100, speckle_range=2.0, median=3, fill=True)
    rng = np.random.default_rng(1)
    shape = (256, 260, 3) if channels == 3 else (256, 260)  # >= 65536 pixels: the luma kernel too
    left = rng.uniform(0, 255, shape).astype(np.float32)
    right = np.roll(left, -4, axis=1)
    compiled = []

    class Listener(event.Listener):
        def on_start(self, e):
            compiled.append(getattr(e.data["dispatcher"], "py_func", None))

        def on_end(self, e):
            pass

    with event.install_listener("numba:compile", Listener()):
        stereo.match(left, right, ndisp=48, **opts)
    assert compiled == [], [getattr(f, "__qualname__", f) for f in compiled]


@pytest.mark.compile_notice
def test_match_says_once_that_it_compiles_unless_quiet(tmp_path, monkeypatch, planes_scene):
    """`stereo match` prints the notice once when kernels compile during the run (simulated: the first cache
    miss is reported as stereo._numba reports it), and nothing with --quiet."""
    import imageio.v3 as iio
    import numpy as np
    from click.testing import CliRunner

    import stereo
    import stereo._config as cfg
    from cli.main import main

    left, right, _ = planes_scene
    lp, rp = tmp_path / "l.png", tmp_path / "r.png"
    iio.imwrite(lp, left.astype(np.uint8))
    iio.imwrite(rp, right.astype(np.uint8))
    real = stereo.match

    def compiling_match(*a, **k):
        cfg.notify_first_compile()
        cfg.notify_first_compile()  # a second kernel missing: still one line
        return real(*a, **k)

    monkeypatch.setattr(stereo, "match", compiling_match)
    saved = list(cfg._first_compile)
    try:
        for quiet, expected in ((False, 1), (True, 0)):
            cfg._first_compile.clear()
            args = ["match", str(lp), str(rp), "-o", str(tmp_path / "d.pfm"), "--ndisp", "16", "--preset", "fast",
                    "--overwrite"] + (["-q"] if quiet else [])
            r = CliRunner().invoke(main, args, catch_exceptions=False)
            assert r.exit_code == 0, r.output
            assert r.output.count("compiling the numba kernels") == expected, r.output
    finally:
        cfg._first_compile[:] = saved
