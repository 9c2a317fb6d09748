"""Numba kernel of :mod:`stereo.refine.lrcheck` (the wrapper validates; this never raises).

A serial kernel over a row range: ``stereo._parallel.row_threads`` runs it on two threads (a numba
parallel region compiled about 1 s slower cold)."""

import math

import numba as nb
import numpy as np

from .._config import JIT
from .._nbmath import lr_consistent

VALID = 0
OCCLUDED = 1
MISMATCH = 2


@nb.njit(**JIT)
def _lr_check(dl, dr, max_diff, classify, tol, qlo_off, qhi_off, out, cls, y0, y1):
    # out/cls are written for every pixel. For classification, right pixels q in
    # [c - qhi_off, c - qlo_off] are the only ones whose disparity can be within tol of c - q.
    h, w = dl.shape
    for r in range(y0, y1):
        for c in range(w):
            d = dl[r, c]
            if lr_consistent(d, dr, r, c, max_diff):
                out[r, c] = d
                cls[r, c] = VALID
                continue
            out[r, c] = np.nan
            if not classify:
                cls[r, c] = MISMATCH
                continue
            lab = OCCLUDED
            q0 = max(0, c - qhi_off)
            q1 = min(c, c - qlo_off)  # d = c - q >= 0
            for q in range(q0, q1 + 1):
                e = dr[r, q]
                if not math.isnan(e) and abs(np.float32(c - q) - e) <= tol:
                    lab = MISMATCH
                    break
            cls[r, c] = lab
