"""The fused SGM fast path equals the modular chain sgm -> wta / wta_right -> refine.subpixel(_right) bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from stereo import refine
from stereo.errors import InputError
from stereo.optimize import _sgm, sgm, sgm_disparities, wta, wta_right

SHAPES = [(5, 7, 6), (1, 9, 5), (8, 1, 4), (4, 6, 1), (3, 4, 2), (6, 11, 9)]
METHODS = ["equiangular", "parabola", None]


def _as_disp(labels, min_disp):
    return np.where(labels >= 0, labels + np.float32(min_disp), np.float32(np.nan)).astype(np.float32)


def chain(volume, *, min_disp=0, uniqueness=0.0, subpixel="equiangular", **kw):
    """The modular pipeline the fused path replaces."""
    S = sgm(volume, **kw)
    lab = wta(S, uniqueness=uniqueness)
    lab_r = wta_right(S, min_disp=min_disp)
    if subpixel is None:
        return _as_disp(lab, min_disp), _as_disp(lab_r, min_disp)
    return (refine.subpixel(S, lab, method=subpixel, min_disp=min_disp),
            refine.subpixel_right(S, lab_r, method=subpixel, min_disp=min_disp))


def assert_same(a, b):
    assert a.dtype == b.dtype == np.float32 and a.shape == b.shape
    assert a.tobytes() == b.tobytes(), f"differ at {np.argwhere(~((a == b) | (np.isnan(a) & np.isnan(b))))[:5]}"


@pytest.mark.parametrize("guided", [False, True], ids=["const-p2", "guided"])
@pytest.mark.parametrize("paths", [4, 8, 16])
def test_equals_modular_chain(paths, guided, rng):
    n = 0
    for shape in SHAPES:
        for min_disp in (0, 3):
            for uniq in (0.0, 10.0):
                for method in METHODS:
                    # few distinct costs: many ties, so the tie-breaking is exercised too
                    hi = 4 if n % 3 == 0 else 60
                    C = rng.integers(0, hi, shape).astype(np.uint8)
                    g = rng.integers(0, 256, shape[:2]).astype(np.float32) if guided else None
                    kw = dict(paths=paths, p1=int(rng.integers(1, 10)), p2=int(rng.integers(10, 60)), guide=g,
                              p2_gamma=12.0)
                    ref_l, ref_r = chain(C, min_disp=min_disp, uniqueness=uniq, subpixel=method, **kw)
                    got_l, got_r = sgm_disparities(C, min_disp=min_disp, uniqueness=uniq, subpixel=method, **kw)
                    assert_same(got_l, ref_l)
                    assert_same(got_r, ref_r)
                    n += 1
    assert n == len(SHAPES) * 2 * 2 * len(METHODS)


def test_default_penalties_and_float_volume(rng):
    # default p1/p2 (derived from the cost range) and a float volume that is quantised first
    C = rng.integers(0, 200, (9, 13, 10)).astype(np.uint8)
    for kw in (dict(), dict(uniqueness=5.0, min_disp=2, guide=rng.random((9, 13)) * 255)):
        ref = chain(C, **kw)
        got = sgm_disparities(C, **kw)
        assert_same(got[0], ref[0])
        assert_same(got[1], ref[1])
    Cf = rng.random((7, 12, 8)).astype(np.float32) * 5 + 1
    for kw in (dict(), dict(cost_scale=40.0, p1=3, p2=30)):
        ref = chain(Cf, subpixel="parabola", **kw)
        got = sgm_disparities(Cf, subpixel="parabola", **kw)
        assert_same(got[0], ref[0])
        assert_same(got[1], ref[1])


def test_sums_at_the_16_bit_bound(rng):
    # a cheap hypothesis (cost 0..3) among costs of 255, with p1 = p2 at the largest allowed value: far from
    # the borders every path cost of the expensive hypotheses reaches its cap 255 + p2, so S reaches the
    # documented bound paths * (255 + p2), just below 65536
    H, W, D = 70, 70, 5
    C = np.full((H, W, D), 255, np.uint8)
    xx = np.arange(W)[None, :].repeat(H, 0)
    cheap = np.where(xx < W // 2, 1, D - 2)
    C[np.arange(H)[:, None], xx, cheap] = rng.integers(0, 4, (H, W))
    C[np.arange(H)[:, None], xx, cheap + 1] = rng.integers(0, 8, (H, W))
    p2 = 65535 // 16 - 255
    S = sgm(C, paths=16, p1=p2, p2=p2)
    assert int(S.max()) == 16 * (255 + p2) > 65500
    for uniq in (0.0, 10.0):
        ref = chain(C, paths=16, p1=p2, p2=p2, uniqueness=uniq, min_disp=1)
        got = sgm_disparities(C, paths=16, p1=p2, p2=p2, uniqueness=uniq, min_disp=1)
        assert_same(got[0], ref[0])
        assert_same(got[1], ref[1])


def test_right_false_and_repeated_calls(rng):
    C1 = rng.integers(0, 60, (12, 20, 8)).astype(np.uint8)
    C2 = rng.integers(0, 60, (12, 20, 8)).astype(np.uint8)
    left, none = sgm_disparities(C1, uniqueness=10.0, right=False)
    assert none is None
    assert_same(left, chain(C1, uniqueness=10.0)[0])
    # a second volume of the same shape: the kept scratch halves hold nothing stale
    got = sgm_disparities(C2)
    ref = chain(C2)
    assert_same(got[0], ref[0])
    assert_same(got[1], ref[1])


def test_min_disp_beyond_width_gives_nan_right_view(rng):
    C = rng.integers(0, 60, (4, 5, 3)).astype(np.uint8)
    left, right = sgm_disparities(C, min_disp=7)
    assert np.isnan(right).all()
    assert np.nanmin(left) >= 7
    assert_same(right, chain(C, min_disp=7)[1])


def _one_thread(fn):
    """``fn()`` with numba limited to one thread (the two-thread stages then run one after the other)."""
    import numba

    n = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        return fn()
    finally:
        numba.set_num_threads(n)


def test_thread_count_and_memory_mode_independent(rng, monkeypatch):
    C = rng.integers(0, 120, (37, 29, 11)).astype(np.uint8)  # several row blocks, the last one partial
    g = rng.random((37, 29)) * 255
    kw = dict(paths=8, guide=g, uniqueness=5.0, min_disp=2)
    ref = sgm_disparities(C, **kw)
    one = _one_thread(lambda: sgm_disparities(C, **kw))
    # two threads without the rotated copy (the second pass through reversed indices)
    monkeypatch.setattr(_sgm, "_rotate", lambda *a: False)
    unrot = sgm_disparities(C, **kw)
    # the low-memory mode: both passes into one buffer, one thread
    monkeypatch.setattr(_sgm._Plan, "two_threads", lambda self: False)
    seq = sgm_disparities(C, **kw)
    for a, b in ((one, ref), (unrot, ref), (seq, ref)):
        assert_same(a[0], b[0])
        assert_same(a[1], b[1])


def test_errors(rng):
    C = rng.integers(0, 60, (4, 5, 6)).astype(np.uint8)
    with pytest.raises(InputError, match="subpixel method"):
        sgm_disparities(C, subpixel="cubic")
    with pytest.raises(InputError, match="min_disp"):
        sgm_disparities(C, min_disp=-1)
    with pytest.raises(InputError, match="uniqueness"):
        sgm_disparities(C, uniqueness=-5)
    with pytest.raises(InputError, match="paths"):
        sgm_disparities(C, paths=6)
    with pytest.raises(InputError):
        sgm_disparities(C[:, :, :0])


def test_every_subpixel_name_means_the_same_fit_in_both_layers(rng):
    from stereo._nbmath import SUBPIXEL_METHODS

    C = rng.integers(0, 60, (6, 12, 5)).astype(np.uint8)
    for name in SUBPIXEL_METHODS:
        ref_l, _ = chain(C, min_disp=1, uniqueness=0.0, subpixel=name)
        got_l, _ = sgm_disparities(C, min_disp=1, subpixel=name)
        assert_same(got_l, ref_l)
    for fn in (lambda m: sgm_disparities(C, subpixel=m), lambda m: refine.subpixel(C, np.zeros((6, 12), np.int32), method=m)):
        with pytest.raises(InputError, match="valid names: " + ", ".join(sorted(SUBPIXEL_METHODS))):
            fn("cubic")


@pytest.mark.parametrize("guided", [False, True], ids=["const-p2", "guided"])
def test_uint8_passes_equal_the_modular_chain(guided, rng, monkeypatch):
    """Small costs and 4 paths take the uint8 kernel; its result is the uint16 chain's, bit for bit,
    including costs and penalties right at the bound 2 * (max cost + P2) = 254."""
    calls = []
    from stereo.optimize import _sgm_nb

    monkeypatch.setattr(_sgm, "_split", lambda plan: False)  # the two-pass uint8 kernel, not the sweeps
    real = _sgm_nb.sgm_pass4_u8
    monkeypatch.setattr(_sgm_nb, "sgm_pass4_u8", lambda *a: (calls.append(1), real(*a))[1])
    # the last one has more than 128 hypotheses: uint8 passes, unpacked argmin
    for shape, cmax, p in [((23, 31, 13), 31, None), ((9, 40, 17), 60, (20, 67)), ((6, 8, 5), 2, None),
                           ((4, 150, 140), 20, None)]:
        C = rng.integers(0, cmax + 1, shape).astype(np.uint8)
        C[0, 0, 0] = cmax
        g = rng.random(shape[:2]) * 255 if guided else None
        kw = dict(paths=4, guide=g)
        if p is not None:
            kw.update(p1=p[0], p2=p[1])
        n = len(calls)
        got = sgm_disparities(C, uniqueness=5.0, min_disp=1, **kw)
        assert len(calls) > n  # the uint8 kernel ran
        ref = chain(C, uniqueness=5.0, min_disp=1, **kw)
        assert_same(got[0], ref[0])
        assert_same(got[1], ref[1])


@pytest.mark.parametrize("max_diff", [0.0, 1.0, 2.5])
@pytest.mark.parametrize("cmax", [30, 200], ids=["uint8-passes", "uint16-passes"])
def test_in_pass_lr_check_equals_refine_lr_check(rng, max_diff, cmax):
    C = rng.integers(0, cmax + 1, (13, 37, 9)).astype(np.uint8)
    g = rng.random((13, 37)) * 255
    kw = dict(paths=4, guide=g, uniqueness=5.0, min_disp=2)
    left, right = sgm_disparities(C, **kw)
    checked, right2 = sgm_disparities(C, lr_max_diff=max_diff, **kw)
    assert_same(right2, right)
    assert_same(checked, refine.lr_check(left, right, max_diff=max_diff))


def test_lr_check_needs_the_right_view(rng):
    C = rng.integers(0, 60, (4, 5, 3)).astype(np.uint8)
    with pytest.raises(InputError, match="lr_max_diff"):
        sgm_disparities(C, right=False, lr_max_diff=1.0)
    with pytest.raises(InputError, match="lr_max_diff"):
        sgm_disparities(C, lr_max_diff=-1.0)


def _spy_split(monkeypatch):
    calls = []
    real = _sgm._split_sweeps
    monkeypatch.setattr(_sgm, "_split_sweeps", lambda *a: (calls.append(1), real(*a))[1])
    return calls


@pytest.mark.parametrize("guided", [False, True], ids=["const-p2", "guided"])
def test_split_sweeps_equal_the_modular_chain(guided, rng, monkeypatch):
    """4 paths with 3 * (max cost + P2) <= 255 and D <= 128 take the two-stage sweeps (no rotated copy, no
    pass halves); bit for bit the uint16 chain's result, including costs and penalties right at the bound,
    heights of 1 and 2 (a stage of one thread empty), one column and one hypothesis, and hypothesis counts
    below, at and between multiples of the horizontal step's 32-lane chunks (the rest in the loop form)."""
    calls = _spy_split(monkeypatch)
    cases = [((23, 31, 13), 31, None), ((9, 40, 17), 40, (20, 45)), ((6, 8, 5), 2, None), ((1, 9, 5), 31, None),
             ((2, 7, 3), 31, None), ((8, 1, 4), 31, None), ((4, 6, 1), 31, None), ((7, 130, 128), 31, None),
             ((11, 17, 6), 60, (25, 25)), ((5, 23, 40), 31, None), ((6, 19, 70), 31, (10, 40)),
             ((3, 12, 32), 31, None)]
    n = 0
    for shape, cmax, p in cases:
        for min_disp in (0, 3):
            for uniq, method in ((0.0, "equiangular"), (5.0, "parabola"), (10.0, None)):
                C = rng.integers(0, cmax + 1, shape).astype(np.uint8)
                C.flat[0] = cmax
                g = rng.random(shape[:2]) * 255 if guided else None
                kw = dict(paths=4, guide=g)
                if p is not None:
                    kw.update(p1=p[0], p2=p[1])
                k = len(calls)
                got = sgm_disparities(C, uniqueness=uniq, min_disp=min_disp, subpixel=method, **kw)
                assert len(calls) == k + 1  # the sweeps ran
                ref = chain(C, uniqueness=uniq, min_disp=min_disp, subpixel=method, **kw)
                assert_same(got[0], ref[0])
                assert_same(got[1], ref[1])
                n += 1
    assert n == len(cases) * 6


def test_split_sweeps_measures_and_lr_check(rng, monkeypatch):
    """The sweeps' confidence measures and in-pass left-right check equal the two-pass kernels'."""
    calls = _spy_split(monkeypatch)
    C = rng.integers(0, 32, (19, 41, 12)).astype(np.uint8)
    g = rng.random((19, 41)) * 255
    kw = dict(paths=4, guide=g, uniqueness=5.0, min_disp=2, lr_max_diff=1.0)
    m_split = np.empty((19, 41, 3), np.float32)
    got = sgm_disparities(C, measures_out=m_split, **kw)
    assert len(calls) == 1
    monkeypatch.setattr(_sgm, "_split", lambda plan: False)
    m_ref = np.empty((19, 41, 3), np.float32)
    ref = sgm_disparities(C, measures_out=m_ref, **kw)
    assert len(calls) == 1
    assert_same(got[0], ref[0])
    assert_same(got[1], ref[1])
    assert m_split.tobytes() == m_ref.tobytes()
    left, none = sgm_disparities(C, right=False, uniqueness=5.0, guide=g, paths=4)
    assert none is None
    assert_same(left, chain(C, uniqueness=5.0, guide=g, paths=4)[0])


def test_split_sweeps_thread_count_independent(rng, monkeypatch):
    calls = _spy_split(monkeypatch)
    C = rng.integers(0, 32, (37, 29, 11)).astype(np.uint8)  # odd height: the halves differ by one row
    g = rng.random((37, 29)) * 255
    kw = dict(paths=4, guide=g, uniqueness=5.0, min_disp=2, lr_max_diff=1.0)
    two = sgm_disparities(C, **kw)
    one = _one_thread(lambda: sgm_disparities(C, **kw))
    assert len(calls) == 2
    assert_same(one[0], two[0])
    assert_same(one[1], two[1])
