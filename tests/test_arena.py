"""The per-process arena of large scratch buffers (stereo._arena) and its use by match()."""

from __future__ import annotations

import time

import numpy as np
import pytest

from stereo import _arena


@pytest.fixture(autouse=True)
def _empty_arena():
    _arena.release()
    yield
    _arena.release()


def test_take_give_reuses_the_same_pages():
    a = _arena.take("t", (4, 5, 6), np.uint8)
    assert a.shape == (4, 5, 6) and a.dtype == np.uint8 and a.flags.c_contiguous
    ptr = a.ctypes.data
    _arena.give("t", a)
    assert _arena.kept_bytes() == 120
    b = _arena.take("t", (4, 5, 6), np.uint8)
    assert b.ctypes.data == ptr  # the same buffer
    assert _arena.kept_bytes() == 0  # lent out: a second taker gets a new one
    c = _arena.take("t", (4, 5, 6), np.uint8)
    assert c.ctypes.data != ptr
    _arena.give("t", b)
    # another dtype over the same bytes, and a size that does not fit: a new buffer
    d = _arena.take("t", (4, 5, 3), np.uint16)
    assert d.ctypes.data == ptr and d.dtype == np.uint16
    _arena.give("t", d)
    e = _arena.take("t", (40, 5, 6), np.uint8)
    assert e.ctypes.data != ptr and e.shape == (40, 5, 6)


def test_only_whole_contiguous_buffers_are_kept():
    a = np.zeros((10, 10), np.uint8)
    _arena.give("t", a[:, ::2])  # not contiguous
    _arena.give("u", a[1:])  # not from the start of its buffer
    assert _arena.kept_bytes() == 0
    _arena.give("t", a)
    assert _arena.kept_bytes() == 100


def test_released_when_idle_and_capped(monkeypatch):
    monkeypatch.setattr(_arena, "IDLE_SECONDS", 0.05)
    _arena.give("t", np.empty(1000, np.uint8))
    assert _arena.kept_bytes() == 1000
    t0 = time.perf_counter()
    while _arena.kept_bytes() and time.perf_counter() - t0 < 5.0:
        time.sleep(0.01)
    assert _arena.kept_bytes() == 0
    monkeypatch.setattr(_arena, "IDLE_SECONDS", 60.0)
    monkeypatch.setattr(_arena, "MAX_KEEP", 1500)
    _arena.give("a", np.empty(1000, np.uint8))
    _arena.give("b", np.empty(2000, np.uint8))  # larger than the cap: freed
    assert _arena.kept_bytes() == 1000
    _arena.give("b", np.empty(1000, np.uint8))  # both would exceed the cap: the older ones are dropped
    assert _arena.kept_bytes() == 1000


def test_match_keeps_its_volume_and_gives_the_same_result(rng):
    import stereo

    left = rng.random((40, 64)).astype(np.float32) * 255
    right = np.roll(left, -3, axis=1)
    first = stereo.match(left, right, ndisp=16, preset="fast")
    assert _arena._kept["match.volume"].nbytes == 40 * 64 * 16  # the uint8 cost volume, kept for the next call
    assert _arena._kept["sgm.S0"].nbytes == 40 * 64 * 16  # and SGM's uint8 sum of three paths
    ptr = _arena._kept["match.volume"].ctypes.data
    again = stereo.match(left, right, ndisp=16, preset="fast")
    assert _arena._kept["match.volume"].ctypes.data == ptr  # built in the kept buffer
    assert first.disparity.tobytes() == again.disparity.tobytes()
    _arena.release()
    fresh = stereo.match(left, right, ndisp=16, preset="fast")
    assert fresh.disparity.tobytes() == first.disparity.tobytes()


_HEAP_PATTERN = """
import resource, sys
import numpy as np
from stereo import _arena

def faults():
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(20):  # what a match does: buffers of a few megabytes, allocated and freed again
        a = np.ones(2 << 20, np.uint8)
        b = np.ones(3 << 20, np.uint8)
        c = np.ones(3 << 20, np.uint8)
        del a, b, c
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0

faults()
before = faults()
applied = _arena.keep_heap()
faults()
print(before, faults(), applied, _arena.keep_heap())
"""


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="glibc mallopt")
def test_keep_heap_stops_page_faults_of_repeated_buffers():
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    env.pop("STEREO_KEEP_HEAP", None)
    out = subprocess.run([sys.executable, "-c", _HEAP_PATTERN], env=env, capture_output=True, text=True, check=True)
    before, after, applied, again = out.stdout.split()
    if applied != "True":
        pytest.skip("the C library has no mallopt (not glibc)")
    assert again == "False"  # once per process
    assert int(before) > 1000  # 20 rounds of fresh pages (the test's premise)
    assert int(after) < int(before) // 10
    env["STEREO_KEEP_HEAP"] = "0"
    out = subprocess.run([sys.executable, "-c", _HEAP_PATTERN], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split()[2] == "False"
