"""Numba kernels of winner-take-all (see :mod:`stereo.optimize._wta`)."""

from __future__ import annotations

import numba as nb
import numpy as np

from .._config import JIT, PJIT


@nb.njit(**JIT)
def best_label(vol, y, x):
    """``(k*, C[y, x, k*])``: the first argmin over k of ``vol[y, x, k]`` and its cost.

    A branch-free min-reduction (which vectorises for integer costs), then a short search for the first
    index of the minimum."""
    D = vol.shape[2]
    best = vol[y, x, 0]
    for k in range(1, D):
        best = min(best, vol[y, x, k])
    kb = 0
    while vol[y, x, kb] != best:
        kb += 1
    return kb, best


@nb.njit(**JIT)
def runner_up(vol, y, x, kb):
    """``(min_{|k - kb| > 1} vol[y, x, k], exists)``: the best cost outside the winner's neighbours (the
    second-minimum rule of the uniqueness test and of the peak-ratio confidence)."""
    D = vol.shape[2]
    other = vol[y, x, 0]
    has = False
    if kb >= 2:
        has = True
        for k in range(1, kb - 1):
            other = min(other, vol[y, x, k])
    if kb + 2 < D:
        o2 = vol[y, x, kb + 2]
        for k in range(kb + 3, D):
            o2 = min(o2, vol[y, x, k])
        other = min(other, o2) if has else o2
        has = True
    return other, has


@nb.njit(**PJIT)
def wta_left(vol, factor, out):
    """out[y, x] = first argmin_k vol[y, x, k]; -1 where ``factor > 0`` and
    ``best * factor >= min_{|k - k*| > 1} vol[y, x, k]`` (no such k: the test passes). Rows in parallel."""
    H, W, D = vol.shape
    for y in nb.prange(H):
        for x in range(W):
            kb, best = best_label(vol, y, x)
            lab = kb
            if factor > 0.0:
                other, has = runner_up(vol, y, x, kb)
                if has and np.float64(other) <= np.float64(best) * factor:
                    lab = -1
            out[y, x] = lab


@nb.njit(**PJIT)
def wta_confidence(vol, labels, conf):
    """labels[y, x] = first argmin_k vol[y, x, k]; conf[y, x] = ``(c2 - c1) / c2`` with ``c1`` the best
    cost and ``c2`` the runner-up outside ``k* +- 1`` (0 when there is none or ``c2 <= 0``). Rows in
    parallel."""
    H, W, D = vol.shape
    for y in nb.prange(H):
        for x in range(W):
            kb, best = best_label(vol, y, x)
            other, has = runner_up(vol, y, x, kb)
            labels[y, x] = kb
            c2 = np.float64(other)
            if not has or c2 <= 0.0:
                conf[y, x] = 0.0
            else:
                conf[y, x] = np.float32((c2 - np.float64(best)) / c2)


@nb.njit(**PJIT)
def wta_right(vol, min_disp, factor, out):
    """Right-view labels from the left-view volume: out[y, x] = first argmin_k vol[y, x + min_disp + k, k]
    over k with x + min_disp + k < W (-1 if none), uniqueness as :func:`wta_left` along that diagonal."""
    H, W, D = vol.shape
    for y in nb.prange(H):
        for x in range(W):
            kmax = min(D, W - x - min_disp)
            if kmax <= 0:
                out[y, x] = -1
                continue
            best = vol[y, x + min_disp, 0]
            kb = 0
            for k in range(1, kmax):
                c = vol[y, x + min_disp + k, k]
                if c < best:
                    best = c
                    kb = k
            lab = kb
            if factor > 0.0:
                lim = np.float64(best) * factor
                for k in range(kmax):
                    if (k < kb - 1 or k > kb + 1) and np.float64(vol[y, x + min_disp + k, k]) <= lim:
                        lab = -1
                        break
            out[y, x] = lab
