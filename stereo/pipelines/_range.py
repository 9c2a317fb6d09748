"""Disparity range of a rectified pair guessed from the images themselves."""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_gray

#: width the pair is reduced to for the estimate (at most)
_SMALL_WIDTH = 200


def estimate_disparity_range(left: np.ndarray, right: np.ndarray) -> tuple[int, int]:
    """``(min_disp, ndisp)`` covering the disparities of a rectified pair, from a coarse match.

    The pair is reduced to about 200 pixels wide and matched over every disparity up to half that width
    with a 5x5 census cost, 4-path SGM and a left-right check; the disparities that survive the check, in
    connected regions larger than 1/400 of the coarse image (speckles removed), are the evidence. The range spans their 0.2nd..99.8th percentiles, scaled back to full size, with a margin of
    15 % of the span plus two coarse pixels above and twice that below, rounded outward to multiples of 16 (as most peers expect) and
    clipped to the image width. Sparse feature matches were tried first and missed the nearest surfaces
    (road and car fronts in KITTI, where few corners are found), which a dense coarse match sees.
    Falls back to ``(0, min(width - 1, width // 4 rounded to 16))`` when fewer than 1 % of the coarse pixels
    are consistent.
    """
    import cv2

    from ..costs.census import census_volume
    from ..optimize import sgm_disparities
    from ..refine import remove_speckles

    h, w = left.shape[:2]
    fallback = (0, int(min(w - 1, max(16, 16 * round(w / 4 / 16)))))
    factor = max(1, math.ceil(w / _SMALL_WIDTH))
    gl, gr = as_gray(left), as_gray(right)
    if factor > 1:
        size = (max(8, round(w / factor)), max(8, round(h / factor)))
        gl = cv2.resize(gl, size, interpolation=cv2.INTER_AREA)
        gr = cv2.resize(gr, size, interpolation=cv2.INTER_AREA)
    hs, ws = gl.shape
    nd = max(2, min(ws - 1, ws // 2))
    if ws < 8 or hs < 5:
        return fallback
    vol = census_volume(gl, gr, window=(5, 5), ndisp=nd)
    dl, _ = sgm_disparities(vol, paths=4, guide=gl, min_disp=0, subpixel=None, right=True, lr_max_diff=1.0)
    ok = np.isfinite(dl) & (dl > 0) & (dl < nd - 1)
    # isolated consistent matches are mostly chance agreements (e.g. under a change of lighting): keep
    # only regions of a few dozen coarse pixels
    kept = remove_speckles(np.where(ok, dl, np.nan).astype(np.float32), max_size=max(8, hs * ws // 400),
                           max_diff=1.0)
    ok = np.isfinite(kept)
    if ok.mean() < 0.01:
        return fallback
    d = dl[ok].astype(np.float64) * (w / ws)
    lo, hi = np.percentile(d, [0.2, 99.8])
    margin = 0.15 * (hi - lo) + 2 * factor
    # a wider margin below: a smaller min_disp only costs time, a too large one cuts the background
    lo = max(0, 16 * math.floor((lo - 2 * margin) / 16))
    hi = 16 * math.ceil((hi + margin) / 16)
    lo = min(lo, w - 2)
    nd_full = max(16, hi - lo)
    return int(lo), int(min(nd_full, w - lo))
