"""Confidence of a disparity map in [0, 1], from measures with a documented meaning, and its evaluation by
sparsification (Hu & Mordohai, "A quantitative evaluation of confidence measures for stereo vision",
IEEE TPAMI 34(11), 2012).

Measures (each mapped to [0, 1], 1 = trusted; NaN where the disparity is invalid):

``lr``
    Left-right consistency (Hu & Mordohai's LRC): ``delta = |d_L(r, c) - d_R(r, c - d_L)|`` with the right
    map sampled at the nearest column; ``exp(-delta^2 / (2 sigma^2))`` with ``sigma = 0.5`` pixel (half the
    usual 1-pixel tolerance of the check). Needs the right-view map.
``peak``
    Peak ratio of the aggregated cost (their PKRN, with the runner-up taken outside ``kb-1 .. kb+1`` so that
    the slope of the one minimum does not count as a second peak): ``1 - (C1 + 1) / (C2 + 1)`` for the best
    cost ``C1`` and the runner-up ``C2`` (cost units; the 1 keeps a zero-cost pair finite). A clear single
    minimum gives a value near 1, two equal minima 0.
``curvature``
    Curvature of the cost at the minimum (their CUR), ``C(kb-1) - 2 C(kb) + C(kb+1)``, as
    ``1 - exp(-cur / s)`` with ``s`` the median curvature of the image (of a regular subsample of about
    20000 valid pixels on large images; a scale derived from the data, so the measure does not depend on
    the cost's units).

``combined`` is the geometric mean of the available measures: a pixel is trusted only when every measure
trusts it. On the shared MiddEval3 and KITTI pairs its sparsification AUC is below that of each single
measure on average (``bench/bench_rectify.py`` prints the table).
"""

from __future__ import annotations

import numpy as np

from .._validate import check_float
from ..errors import InputError

__all__ = ["cost_measures", "confidence_maps", "sparsification", "MEASURES"]

#: The confidence measures and what they mean (see the module docstring).
MEASURES = {
    "lr": "left-right consistency of the two views' disparities",
    "peak": "ratio of the best to the second-best aggregated cost outside the minimum's neighbours",
    "curvature": "curvature of the aggregated cost at its minimum",
}

_LR_SIGMA = 0.5


def cost_measures(volume, labels) -> np.ndarray:
    """Best cost, runner-up outside ``kb-1 .. kb+1`` and curvature at ``kb`` of a materialised volume.

    The same three numbers :func:`stereo.optimize.sgm_disparities` writes to ``measures_out`` in its fused
    pass, for the optimisers that keep the volume (WTA, DP).

    Parameters
    ----------
    volume : numpy.ndarray
        ``(H, W, D)`` cost volume (any real dtype), lower = better.
    labels : numpy.ndarray
        ``(H, W)`` integer labels ``kb`` (``-1`` = none).

    Returns
    -------
    numpy.ndarray
        ``(H, W, 3)`` float32: ``C(kb)``, the runner-up (NaN when ``D <= 3`` leaves none), the curvature
        (NaN at the ends of the range); all NaN where the label is ``-1``.
    """
    v = np.asarray(volume)
    lab = np.asarray(labels).astype(np.int64)
    H, W, D = v.shape
    out = np.full((H, W, 3), np.nan, np.float32)
    ok = lab >= 0
    kb = np.clip(lab, 0, D - 1)
    step = max(1, (1 << 22) // max(1, W * D))
    ks = np.arange(D)[None, None, :]
    for r0 in range(0, H, step):
        sl = slice(r0, r0 + step)
        c = v[sl].astype(np.float32)
        k = kb[sl]
        best = np.take_along_axis(c, k[..., None], axis=2)[..., 0]
        band = np.abs(ks - k[..., None]) <= 1
        other = np.where(band, np.float32(np.inf), c).min(axis=2)
        other[~np.isfinite(other)] = np.nan
        lo = np.take_along_axis(c, np.clip(k - 1, 0, D - 1)[..., None], axis=2)[..., 0]
        hi = np.take_along_axis(c, np.clip(k + 1, 0, D - 1)[..., None], axis=2)[..., 0]
        cur = lo + hi - 2 * best
        cur[(k == 0) | (k == D - 1)] = np.nan
        o = out[sl]
        o[..., 0], o[..., 1], o[..., 2] = best, other, cur
        o[~ok[sl]] = np.nan
    return out


def confidence_maps(disparity, *, measures=None, disparity_right=None) -> dict[str, np.ndarray]:
    """Every available confidence measure in [0, 1] and their combination (see the module docstring).

    Parameters
    ----------
    disparity : numpy.ndarray
        ``(H, W)`` float32 left disparity, NaN = invalid.
    measures : numpy.ndarray, optional
        ``(H, W, 3)`` cost measures (:func:`cost_measures` or ``sgm_disparities(measures_out=...)``).
    disparity_right : numpy.ndarray, optional
        ``(H, W)`` right-view disparity, for the ``lr`` measure.

    Returns
    -------
    dict
        ``{"lr"?, "peak"?, "curvature"?, "combined"}``: float32 ``(H, W)`` maps in [0, 1], NaN where the
        disparity is invalid (``combined`` is 1 where valid when no measure is available).
    """
    d = np.asarray(disparity, np.float32)
    if d.ndim != 2:
        raise InputError(f"disparity must have shape (H, W), got {d.shape}")
    if measures is not None and np.shape(measures) != d.shape + (3,):
        raise InputError(f"measures must have shape {d.shape + (3,)}, got {np.shape(measures)}")
    if disparity_right is not None and np.shape(disparity_right) != d.shape:
        raise InputError(f"disparity_right must have shape {d.shape}, got {np.shape(disparity_right)}")
    valid = np.isfinite(d)
    maps: dict[str, np.ndarray] = {}
    if disparity_right is not None:
        dr = np.asarray(disparity_right, np.float32)
        h, w = d.shape
        cols = np.arange(w)[None, :]
        xr = np.rint(cols - np.nan_to_num(d)).astype(np.int64)
        inside = (xr >= 0) & (xr < w)
        vr = np.take_along_axis(dr, np.clip(xr, 0, w - 1), axis=1)
        delta = np.abs(d - vr)
        lr = np.exp(-(delta ** 2) / (2 * _LR_SIGMA ** 2)).astype(np.float32)
        lr[~inside | ~np.isfinite(vr)] = 0.0
        maps["lr"] = lr
    if measures is not None:
        m = np.asarray(measures, np.float32)
        best, other, cur = m[..., 0], m[..., 1], m[..., 2]
        with np.errstate(invalid="ignore", divide="ignore"):
            peak = 1.0 - (best + 1.0) / (other + 1.0)
        peak = np.where(np.isfinite(peak), np.clip(peak, 0.0, 1.0), 0.0).astype(np.float32)
        maps["peak"] = peak
        cv = cur[valid & np.isfinite(cur)]
        if cv.size > 40000:  # the scale only: a median of a regular subsample is as good and 10x cheaper
            cv = cv[:: cv.size // 20000]
        s = float(np.median(cv)) if cv.size else 1.0
        s = s if s > 0 else 1.0
        with np.errstate(invalid="ignore", over="ignore"):
            curv = 1.0 - np.exp(-np.maximum(cur, 0.0) / s)
        maps["curvature"] = np.where(np.isfinite(curv), curv, 0.0).astype(np.float32)
    if maps:
        comb = None
        for m in maps.values():
            comb = m.copy() if comb is None else np.multiply(comb, m, out=comb)
        if len(maps) > 1:
            np.power(comb, np.float32(1.0 / len(maps)), out=comb)
    else:
        comb = np.ones(d.shape, np.float32)
    maps["combined"] = comb
    for k in maps:
        mk = maps[k]
        mk[~valid] = np.nan
        np.clip(mk, 0.0, 1.0, out=mk)
    return maps


def sparsification(confidence, error, *, threshold: float = 2.0, mask=None, points: int = 20) -> dict:
    """Sparsification curve and its area (AUC) for a confidence map (Hu & Mordohai, TPAMI 2012).

    The pixels with a disparity and ground truth are sorted by decreasing confidence; at density ``p`` the
    most confident fraction ``p`` is kept and its error rate (``|d - d_gt| > threshold``) measured. The AUC
    is the mean error rate over densities ``(0, 1]``, computed exactly (pixels of equal confidence count in
    expectation, i.e. in random order among themselves). ``optimal`` is the AUC of the ideal ordering
    (all correct pixels first): ``e + (1 - e) ln(1 - e)`` for an overall error rate ``e``; a random
    ordering gives ``e``. Lower is better.

    Parameters
    ----------
    confidence : numpy.ndarray
        ``(H, W)`` confidence (higher = more trusted), NaN where the disparity is invalid.
    error : numpy.ndarray
        ``(H, W)`` absolute disparity error ``|d - d_gt|``, NaN where either is unknown.
    threshold : float
        Error above which a pixel is bad (pixels).
    mask : numpy.ndarray, optional
        ``(H, W)`` bool: evaluate only there (e.g. non-occluded pixels).
    points : int
        Densities of the returned curve (``1/points .. 1``).

    Returns
    -------
    dict
        ``auc``, ``optimal``, ``random`` (= the error rate), ``count`` (pixels), ``density`` and ``curve``
        (arrays of ``points``).
    """
    thr = check_float(threshold, "threshold", minimum=0.0)
    c = np.asarray(confidence, np.float64)
    e = np.asarray(error, np.float64)
    ok = np.isfinite(c) & np.isfinite(e)
    if mask is not None:
        ok &= np.asarray(mask, bool)
    c, bad = c[ok], (e[ok] > thr).astype(np.float64)
    n = c.size
    if n == 0:
        nan = float("nan")
        return {"auc": nan, "optimal": nan, "random": nan, "count": 0, "density": np.zeros(0), "curve": np.zeros(0)}
    order = np.argsort(-c, kind="stable")
    cs, bs = c[order], bad[order]
    # tie groups: the expected bad count at every prefix length is linear inside a group
    starts = np.flatnonzero(np.r_[True, cs[1:] != cs[:-1]])
    ends = np.r_[starts[1:], n]
    gbad = np.add.reduceat(bs, starts)
    cum_end = np.cumsum(gbad)
    cum_start = cum_end - gbad
    k = np.arange(1, n + 1, dtype=np.float64)
    grp = np.repeat(np.arange(len(starts)), ends - starts)
    frac = (k - starts[grp]) / (ends - starts)[grp]
    exp_bad = cum_start[grp] + frac * gbad[grp]
    rate = exp_bad / k
    auc = float(rate.mean())
    eps = float(bad.mean())
    optimal = float(eps + (1 - eps) * np.log(1 - eps)) if eps < 1 else 1.0
    dens = np.arange(1, points + 1) / points
    idx = np.clip(np.ceil(dens * n).astype(np.int64) - 1, 0, n - 1)
    return {"auc": auc, "optimal": optimal, "random": eps, "count": int(n), "density": dens, "curve": rate[idx]}
