"""Numba kernels of :mod:`stereo.refine.filters` (the wrappers validate; these never raise)."""

import math

import numba as nb
import numpy as np

from .._config import JIT, PJIT


@nb.njit(**JIT)
def _window_median(disp, r, c, radius, buf):
    # median of the valid values of the window clipped at the borders (insertion into buf[:m]; measured
    # faster here than rank counting or a fixed compare-exchange network); NaN when none is valid
    h, w = disp.shape
    m = 0
    for rr in range(max(0, r - radius), min(h, r + radius + 1)):
        for cc in range(max(0, c - radius), min(w, c + radius + 1)):
            v = disp[rr, cc]
            if not math.isnan(v):
                j = m
                while j > 0 and buf[j - 1] > v:
                    buf[j] = buf[j - 1]
                    j -= 1
                buf[j] = v
                m += 1
    if m == 0:
        return np.float32(np.nan)
    if m % 2 == 1:
        return buf[m // 2]
    return np.float32(0.5) * (buf[m // 2 - 1] + buf[m // 2])


@nb.njit(**PJIT)
def _nan_median(disp, radius, fill_invalid, out):
    # median of the valid (non-NaN) values of the (2 radius + 1)^2 window clipped at the borders;
    # even counts give the mean of the two middle values (as numpy.nanmedian)
    h, w = disp.shape
    n = (2 * radius + 1) * (2 * radius + 1)
    for r in nb.prange(h):
        buf = np.empty(n, np.float32)
        for c in range(w):
            if math.isnan(disp[r, c]) and not fill_invalid:
                out[r, c] = np.nan
            else:
                out[r, c] = _window_median(disp, r, c, radius, buf)


@nb.njit(**JIT)
def _sort2(a, b):
    return min(a, b), max(a, b)


@nb.njit(**JIT)
def _median9(p0, p1, p2, p3, p4, p5, p6, p7, p8):
    """Median of nine numbers by a 19 compare-exchange network (Paeth, Graphics Gems 1990)."""
    p1, p2 = _sort2(p1, p2)
    p4, p5 = _sort2(p4, p5)
    p7, p8 = _sort2(p7, p8)
    p0, p1 = _sort2(p0, p1)
    p3, p4 = _sort2(p3, p4)
    p6, p7 = _sort2(p6, p7)
    p1, p2 = _sort2(p1, p2)
    p4, p5 = _sort2(p4, p5)
    p7, p8 = _sort2(p7, p8)
    p3 = max(p0, p3)
    p5 = min(p5, p8)
    p4, p7 = _sort2(p4, p7)
    p6 = max(p3, p6)
    p4 = max(p1, p4)
    p2 = min(p2, p5)
    p4 = min(p4, p7)
    p4, p2 = _sort2(p4, p2)
    p4 = max(p6, p4)
    return min(p4, p2)


@nb.njit(**JIT)
def _inf_for_nan(v, j, n):
    """(v, j) with a NaN ``v`` replaced by -inf if it is one of the first ``n`` NaNs seen, else +inf
    (``j`` counts the NaNs seen so far)."""
    if math.isnan(v):
        return (-np.inf if j < n else np.inf), j + 1
    return v, j


@nb.njit(**JIT)
def _median9_nan(a0, a1, a2, a3, a4, a5, a6, a7, a8, n):
    """Median of nine values whose NaNs are replaced by -inf (the first ``n``) and +inf (the others)."""
    j = 0
    a0, j = _inf_for_nan(a0, j, n)
    a1, j = _inf_for_nan(a1, j, n)
    a2, j = _inf_for_nan(a2, j, n)
    a3, j = _inf_for_nan(a3, j, n)
    a4, j = _inf_for_nan(a4, j, n)
    a5, j = _inf_for_nan(a5, j, n)
    a6, j = _inf_for_nan(a6, j, n)
    a7, j = _inf_for_nan(a7, j, n)
    a8, j = _inf_for_nan(a8, j, n)
    return _median9(np.float32(a0), np.float32(a1), np.float32(a2), np.float32(a3), np.float32(a4),
                    np.float32(a5), np.float32(a6), np.float32(a7), np.float32(a8))


@nb.njit(**JIT)
def _median3_row(disp, r, out, bad):
    """The compare-exchange network on every interior pixel of row ``r`` (``out[r, 1:w-1]``), branch-free so
    that it vectorises over the columns, and ``bad[c]`` = whether pixel c's window holds a NaN (its ``out``
    value is then meaningless and is replaced by the caller)."""
    w = disp.shape[1]
    up = disp[r - 1]
    mid = disp[r]
    dn = disp[r + 1]
    o = out[r]
    for c in range(1, w - 1):
        a0 = up[c - 1]
        a1 = up[c]
        a2 = up[c + 1]
        a3 = mid[c - 1]
        a4 = mid[c]
        a5 = mid[c + 1]
        a6 = dn[c - 1]
        a7 = dn[c]
        a8 = dn[c + 1]
        s = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8
        bad[c] = s != s
        o[c] = _median9(a0, a1, a2, a3, a4, a5, a6, a7, a8)


@nb.njit(**JIT)
def _nan_median3(disp, fill_invalid, out, y0, y1):
    """``_nan_median`` with radius 1: interior pixels go through the compare-exchange network (a whole row at
    a time, vectorised; windows with invalid values are redone, twice at most, see below), border pixels
    through the general routine."""
    h, w = disp.shape
    buf = np.empty(9, np.float32)
    bad = np.zeros(w, np.bool_)
    for r in range(y0, y1):
        interior = 0 < r < h - 1
        if interior:
            _median3_row(disp, r, out, bad)
        for c in range(w):
            if not interior or c == 0 or c == w - 1:
                if math.isnan(disp[r, c]) and not fill_invalid:
                    out[r, c] = np.nan
                else:
                    out[r, c] = _window_median(disp, r, c, 1, buf)
                continue
            if not bad[c]:
                continue
            a0 = disp[r - 1, c - 1]
            a1 = disp[r - 1, c]
            a2 = disp[r - 1, c + 1]
            a3 = disp[r, c - 1]
            a4 = disp[r, c]
            a5 = disp[r, c + 1]
            a6 = disp[r + 1, c - 1]
            a7 = disp[r + 1, c]
            a8 = disp[r + 1, c + 1]
            if math.isnan(a4) and not fill_invalid:
                out[r, c] = np.nan
                continue
            k = (math.isnan(a0) + math.isnan(a1) + math.isnan(a2) + math.isnan(a3) + math.isnan(a4)
                 + math.isnan(a5) + math.isnan(a6) + math.isnan(a7) + math.isnan(a8))
            if k == 9:
                out[r, c] = np.nan
                continue
            # k invalid values: with n of them as -inf and k - n as +inf, the median of the nine is the
            # (4 - n)-th smallest valid value; n = k/2 gives the median of the 9 - k valid values when k
            # is even, n = (k -+ 1)/2 the two middle ones (averaged) when k is odd
            lo = _median9_nan(a0, a1, a2, a3, a4, a5, a6, a7, a8, (k + 1) // 2)
            if k % 2 == 0:
                out[r, c] = lo
            else:
                hi = _median9_nan(a0, a1, a2, a3, a4, a5, a6, a7, a8, (k - 1) // 2)
                out[r, c] = np.float32(0.5) * (lo + hi)


@nb.njit(**JIT)
def _nan_median_at(disp, radius, rows, cols, out):
    # _nan_median at the listed pixels only (serial: few pixels, and a parallel kernel compiles slower)
    n = (2 * radius + 1) * (2 * radius + 1)
    buf = np.empty(n, np.float32)
    for i in range(rows.shape[0]):
        out[rows[i], cols[i]] = _window_median(disp, rows[i], cols[i], radius, buf)


@nb.njit(**JIT)
def _valid_range(d):
    """(min, max) of the non-NaN values of the 2-D ``d`` ((inf, -inf) when there is none)."""
    lo = np.inf
    hi = -np.inf
    for r in range(d.shape[0]):  # 2-D loops: ``ravel`` costs a first run about 0.1 s of compiling per use
        for c in range(d.shape[1]):
            v = d[r, c]
            if not math.isnan(v):
                lo = min(lo, v)
                hi = max(hi, v)
    return lo, hi


@nb.njit(**JIT)
def _to_fixed(d, lo, scale, invalid, out):
    """``out = rint((d - lo) * scale)`` as int16, ``invalid`` where d is NaN."""
    for r in range(d.shape[0]):
        for c in range(d.shape[1]):
            v = d[r, c]
            out[r, c] = invalid if math.isnan(v) else np.int16(np.rint((v - lo) * scale))


@nb.njit(**JIT)
def _clear_marked(d, fixed, invalid):
    """``d[fixed == invalid] = NaN`` in place."""
    for r in range(d.shape[0]):
        for c in range(d.shape[1]):
            if fixed[r, c] == invalid:
                d[r, c] = np.nan
