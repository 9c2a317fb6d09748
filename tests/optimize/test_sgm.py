"""SGM against the literal path recursion (tests/optimize/_ref.py), bounds, options and errors."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.optimize import quantize_volume, sgm

_spec = importlib.util.spec_from_file_location("_opt_ref", Path(__file__).with_name("_ref.py"))
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)

SHAPES = [(5, 7, 6), (1, 9, 5), (8, 1, 4), (4, 6, 1), (3, 4, 2), (6, 5, 9)]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: "x".join(map(str, s)))
@pytest.mark.parametrize("paths", [4, 8, 16])
def test_sgm_equals_reference(shape, paths, rng):
    C = rng.integers(0, 60, shape).astype(np.uint8)
    p1, p2 = int(rng.integers(1, 10)), int(rng.integers(10, 60))
    S = sgm(C, paths=paths, p1=p1, p2=p2)
    assert S.dtype == np.uint16 and S.shape == shape
    np.testing.assert_array_equal(S, ref.sgm_ref(C, paths, p1, p2))


@pytest.mark.parametrize("paths", [4, 8, 16])
def test_sgm_guided_equals_reference(paths, rng):
    C = rng.integers(0, 255, (6, 8, 7)).astype(np.uint8)
    g = rng.integers(0, 256, (6, 8)).astype(np.float32)
    S = sgm(C, paths=paths, p1=7, p2=80, guide=g, p2_gamma=10.0)
    np.testing.assert_array_equal(S, ref.sgm_ref(C, paths, 7, 80, guide=g.astype(np.int64), gamma=10.0))


def test_sgm_bounds_and_out_reuse(rng):
    C = rng.integers(0, 256, (7, 9, 12)).astype(np.uint8)
    out = np.full(C.shape, 7, np.uint16)
    S = sgm(C, paths=16, p1=10, p2=200, out=out)
    assert S is out
    assert int(S.max()) <= 16 * (255 + 200)
    np.testing.assert_array_equal(S, ref.sgm_ref(C, 16, 10, 200))


def test_sgm_float_volume_is_quantised(rng):
    Cf = rng.random((4, 6, 5)).astype(np.float32) * 3.0 + 1.0
    q, off, scale = quantize_volume(Cf)
    assert q.dtype == np.uint8 and q.min() == 0 and q.max() == 255
    np.testing.assert_array_equal(q, np.clip(np.rint((Cf - off) * scale), 0, 255).astype(np.uint8))
    np.testing.assert_array_equal(sgm(Cf, p1=5, p2=30), ref.sgm_ref(q, 8, 5, 30))
    # uint16 volumes with small values are used as they are
    C16 = rng.integers(0, 200, (4, 6, 5)).astype(np.uint16)
    np.testing.assert_array_equal(sgm(C16, p1=3, p2=20), ref.sgm_ref(C16, 8, 3, 20))


def test_sgm_errors(rng):
    C = rng.integers(0, 256, (4, 5, 6)).astype(np.uint8)
    with pytest.raises(InputError, match="paths"):
        sgm(C, paths=6)
    with pytest.raises(InputError, match="p2 must be at most"):
        sgm(C, paths=16, p2=5000)
    with pytest.raises(InputError, match="out"):
        sgm(C, out=np.empty((4, 5, 6), np.uint8))
    with pytest.raises(InputError, match="guide"):
        sgm(C, guide=np.zeros((3, 3), np.float32))
    with pytest.raises(InputError, match="cost volume"):
        sgm(np.zeros((4, 5), np.uint8))


def test_sgm_thread_count_does_not_matter(rng, monkeypatch):
    import numba

    from stereo.optimize import _sgm

    C = rng.integers(0, 256, (9, 11, 8)).astype(np.uint8)
    g = rng.integers(0, 256, (9, 11)).astype(np.float32)
    n = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = sgm(C, paths=8, guide=g)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = sgm(C, paths=8, guide=g)
    finally:
        numba.set_num_threads(n)
    np.testing.assert_array_equal(a, b)
    # without the rotated copy of the volume, and in the one-buffer low-memory mode
    monkeypatch.setattr(_sgm, "_rotate", lambda *a: False)
    np.testing.assert_array_equal(sgm(C, paths=8, guide=g), a)
    monkeypatch.setattr(_sgm._Plan, "two_threads", lambda self: False)
    np.testing.assert_array_equal(sgm(C, paths=8, guide=g), a)


def test_sweep_scratch_starts_from_the_kernels_zero_state():
    """The split sweeps' scratch carved in NumPy: both row buffers equal the kernel module's zeroed path-cost
    row, the minima are zero, the horizontal vectors' ends hold ``pad``, ``Z`` is zero, ``lane`` counts 0 .. D - 1,
    the parts are C-contiguous and do not overlap."""
    from stereo.optimize import _sgm, _sgm_nb

    for W, D, pad in ((10, 5, np.uint8(248)), (3, 64, np.uint8(200))):
        P, MP, Q, MQ, A, B, T, A2, B2, U, Z, R, lane, best = parts = _sgm._sweep_scratch(W, D, pad)
        for b in (P, Q):
            assert b.dtype == np.uint8 and np.array_equal(b, _sgm_nb._row_buffer(W, D, pad))
        assert not MP.any() and not MQ.any() and MP.shape == MQ.shape == (W + 4,)
        for v in (A, B, A2, B2):
            assert v.shape == (D + 2,) and v[0] == pad and v[-1] == pad
        assert Z.shape == (D,) and not Z.any()
        assert T.shape == U.shape == (W, D) and T.dtype == U.dtype == np.uint8
        assert R.shape == (W, D) and R.dtype == np.uint16
        assert np.array_equal(lane, np.arange(D)) and lane.dtype == np.uint16
        assert best.dtype == np.uint16 and best.shape == (_sgm_nb.diagonal_scratch(W, D),)
        spans = sorted((p.__array_interface__["data"][0], p.nbytes) for p in parts)
        assert all(p.flags.c_contiguous for p in parts)
        assert all(a + n <= b for (a, n), (b, _) in zip(spans, spans[1:]))
