"""Disparity error metrics of the Middlebury and KITTI benchmarks, over regions (masks).

Protocol (also in docs/evaluation.md):

- The *evaluated* pixels of a region are those inside the mask whose ground truth is known (finite; the
  dataset readers turn every "unknown" code -- 0 in 8/16-bit PNGs, ``inf`` in PFM -- into NaN) and, if
  ``border > 0``, not within ``border`` pixels of the image edge. Every percentage is relative to that count
  ``n``.
- A prediction is *invalid* where it is not finite (NaN / inf, the in-memory "no match"). Invalid
  predictions count as **bad** for every threshold and for D1 (a method cannot improve its score by refusing
  to answer), are counted in ``invalid``, enter the quantiles as an infinite error, and are left out of
  ``avg`` and ``rms`` (which are the mean / root-mean-square absolute error over the *valid* evaluated
  predictions, so they stay finite and read as "how wrong are the answers given").
- ``bad-t`` = % of evaluated pixels with ``|d - d_gt| > t`` or invalid (Scharstein & Szeliski, IJCV 2002,
  "bad pixels"; v2 default t = 1, MiddEval3 default t = 2).
- ``D1`` = % of evaluated pixels with ``|d - d_gt| > 3`` px **and** ``> 5 %`` of ``|d_gt|``, or invalid
  (Menze & Geiger, CVPR 2015, the KITTI 2015 outlier rate).
- ``A50 / A90 / A95 / A99`` = error quantiles (MiddEval3 "A" metrics, Scharstein et al., GCPR 2014): the
  smallest error ``e`` such that at least q % of the evaluated pixels have error <= e (the inverted-CDF
  quantile: no interpolation, so an infinite error never turns into NaN). Invalid predictions are infinite
  errors, hence e.g. ``A99 = inf`` when more than 1 % of the pixels are invalid.
- A region with no evaluated pixel gives ``n = 0`` and NaN for every percentage and error.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

import numpy as np

from ..errors import InputError

DEFAULT_THRESHOLDS = (0.5, 1.0, 2.0, 4.0)
QUANTILES = {"A50": 0.50, "A90": 0.90, "A95": 0.95, "A99": 0.99}

#: benchmark -> (metric key, description): the number each benchmark ranks by
BENCHMARK_METRIC = {
    "middlebury-v2": "bad-1",
    "middlebury-2001": "bad-1",
    "middlebury-2003": "bad-1",
    "middlebury-2005-2006": "bad-1",
    "middeval3": "bad-2",
    "kitti-2012": "D1",
    "kitti-2015": "D1",
    "flyingthings3d": "bad-1",
}


def bad_key(t: float) -> str:
    """Metric key of a bad-pixel threshold.

    Parameters
    ----------
    t : float
        Threshold in pixels.

    Returns
    -------
    str
        ``bad-0.5``, ``bad-1``, ``bad-2`` ... (``%g`` formatting).
    """
    return f"bad-{float(t):g}"


def _as_map(a: Any, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"{name} must be a numeric array, got dtype {arr.dtype}")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim != 2:
        raise InputError(f"{name} must be a 2-D (H, W) disparity map, got shape {arr.shape}")
    return np.asarray(arr, dtype=np.float64)


def _as_mask(m: Any, shape: tuple, name: str) -> np.ndarray:
    arr = np.asarray(m)
    if arr.ndim == 3 and arr.shape[2] >= 1:
        arr = arr[:, :, 0]
    if arr.shape != tuple(shape):
        raise InputError(f"{name} must have the disparity map's shape {tuple(shape)}, got {arr.shape}")
    if arr.dtype != bool:
        if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
            raise InputError(f"{name} must be a boolean (H, W) array, got dtype {arr.dtype}")
        arr = arr != 0
    return arr


def _check_thresholds(thresholds: Iterable[float]) -> tuple[float, ...]:
    try:
        ts = tuple(float(t) for t in thresholds)
    except (TypeError, ValueError):
        raise InputError(f"thresholds must be numbers, got {thresholds!r}") from None
    for t in ts:
        if not np.isfinite(t) or t < 0:
            raise InputError(f"every threshold must be a finite number >= 0 pixels, got {t:g}")
    return ts


def evaluate_disparity(pred: Any, gt: Any, *, mask: Any = None, thresholds: Iterable[float] = DEFAULT_THRESHOLDS,
                       border: int = 0, d1_abs: float = 3.0, d1_rel: float = 0.05) -> dict:
    """Error metrics of the disparity map ``pred`` against the ground truth ``gt`` over ``mask``.

    Parameters
    ----------
    pred, gt : (H, W) arrays, disparity in pixels; NaN / inf in ``pred`` = invalid prediction, NaN / inf in
        ``gt`` = unknown ground truth (excluded).
    mask : (H, W) bool array (nonzero = evaluated) or None for every pixel with known ground truth.
    thresholds : error thresholds t in pixels for the ``bad-t`` percentages (any number of them).
    border : exclude this many pixels at each image edge (0 = none; the datasets' masks already do it).
    d1_abs, d1_rel : the KITTI outlier rule, error > ``d1_abs`` px and > ``d1_rel`` * |gt| (3 px, 5 %).

    Returns
    -------
    dict with ``n`` (evaluated pixels), ``bad-<t>`` for each threshold, ``avg``, ``rms``, ``A50``, ``A90``,
    ``A95``, ``A99``, ``invalid`` and ``D1``; percentages in [0, 100], errors in pixels. The conventions for
    invalid predictions are in this module's docstring and docs/evaluation.md.

    Examples
    --------
    >>> gt = np.full((4, 5), 10.0, np.float32)
    >>> pred = gt + np.float32(0.25)
    >>> pred[0, 0] = 13.0            # one pixel 3 px off
    >>> pred[1, 1] = np.nan          # one invalid prediction
    >>> m = evaluate_disparity(pred, gt, thresholds=(1.0,))
    >>> m["n"], round(m["bad-1"], 1), round(m["invalid"], 1)
    (20, 10.0, 5.0)
    """
    p = _as_map(pred, "predicted disparity")
    g = _as_map(gt, "ground-truth disparity")
    if p.shape != g.shape:
        raise InputError(
            f"predicted disparity and ground truth must have the same size, got {p.shape[1]}x{p.shape[0]} "
            f"(prediction) and {g.shape[1]}x{g.shape[0]} (ground truth)"
        )
    ts = _check_thresholds(thresholds)
    if isinstance(border, bool) or not isinstance(border, (int, np.integer)) or border < 0:
        raise InputError(f"border must be an integer >= 0 pixels, got {border!r}")
    sel = np.isfinite(g)
    if mask is not None:
        sel &= _as_mask(mask, g.shape, "mask")
    if border:
        b = np.zeros_like(sel)
        b[border:-border or None, border:-border or None] = True
        sel &= b
    gv = g[sel]
    pv = p[sel]
    n = int(gv.size)
    out: dict = {"n": n}
    if n == 0:
        for t in ts:
            out[bad_key(t)] = float("nan")
        for k in ("avg", "rms", *QUANTILES, "invalid", "D1"):
            out[k] = float("nan")
        return out
    valid = np.isfinite(pv)
    err = np.full(n, np.inf)
    err[valid] = np.abs(pv[valid] - gv[valid])
    scale = 100.0 / n
    for t in ts:
        out[bad_key(t)] = float(np.count_nonzero(err > t)) * scale  # inf > t: invalid counts as bad
    ev = err[valid]
    out["avg"] = float(ev.mean()) if ev.size else float("nan")
    out["rms"] = float(np.sqrt(np.mean(ev * ev))) if ev.size else float("nan")
    srt = np.sort(err)
    for k, q in QUANTILES.items():
        # inverted CDF: smallest e with at least q*n errors <= e
        idx = max(int(np.ceil(q * n)) - 1, 0)
        out[k] = float(srt[idx])
    out["invalid"] = float(np.count_nonzero(~valid)) * scale
    d1 = (err > d1_abs) & (err > d1_rel * np.abs(gv))
    out["D1"] = float(np.count_nonzero(d1)) * scale
    return out


def check_ground_truth(gt: Any, *, masks: Mapping[str, Any] | None = None, name: str = "ground truth") -> None:
    """Refuse a ground truth with no pixel to evaluate (before anything is matched or evaluated).

    Parameters
    ----------
    gt : (H, W) array
        Ground-truth disparity, NaN / inf = unknown.
    masks : mapping name -> (H, W) bool array, optional
        The regions to be evaluated (as for :func:`evaluate_regions`); None or empty means every pixel.
    name : str, default "ground truth"
        How the message names ``gt`` (e.g. ``"--gt 'gt.npy'"``).

    Returns
    -------
    None

    Raises
    ------
    InputError
        When no pixel of ``gt`` is known (inside any of ``masks``): every metric would be undefined.
    """
    g = _as_map(gt, "ground-truth disparity")
    known = np.isfinite(g)
    if masks:
        known = np.logical_or.reduce([known & _as_mask(m, g.shape, f"mask {k!r}") for k, m in masks.items()])
    if not known.any():
        raise InputError(f"no pixel to evaluate: {name} has no known disparity{' inside the masks' if masks else ''}")


def evaluate_regions(pred: Any, gt: Any, masks: Mapping[str, Any] | None = None, **kwargs) -> dict[str, dict]:
    """:func:`evaluate_disparity` for each named region.

    Parameters
    ----------
    pred, gt : (H, W) arrays
        As for :func:`evaluate_disparity`.
    masks : mapping name -> (H, W) bool array, optional
        Regions (``nonocc``, ``all``, ``disc`` ...); None or empty means one region ``all`` (every pixel with
        known ground truth).
    **kwargs
        Keywords of :func:`evaluate_disparity` (``thresholds``, ``border``, ``d1_abs``, ``d1_rel``).

    Returns
    -------
    dict name -> dict
        ``{region: metrics}``, regions in the order of ``masks``.

    Raises
    ------
    InputError
        For ``masks`` that is not a mapping, or the errors of :func:`evaluate_disparity`.
    """
    if not masks:
        return {"all": evaluate_disparity(pred, gt, **kwargs)}
    if not isinstance(masks, Mapping):
        raise InputError(f"masks must be a dict of region name -> bool array, got {type(masks).__name__}")
    return {str(name): evaluate_disparity(pred, gt, mask=m, **kwargs) for name, m in masks.items()}


# --------------------------------------------------------------------------------------------- mask files
def masks_from_v2(nonocc: np.ndarray, all_: np.ndarray, disc: np.ndarray) -> dict[str, np.ndarray]:
    """Middlebury v2 evaluation regions from its mask images.

    Parameters
    ----------
    nonocc, all_ : (H, W) or (H, W, C) arrays
        Channel 0 of ``nonocc.png`` and ``all.png``: 255 = evaluated, 0 = excluded.
    disc : (H, W) or (H, W, C) array
        Channel 0 of ``disc.png``: 255 = near a discontinuity (evaluated), 128 = other non-occluded pixels,
        0 = excluded.

    Returns
    -------
    dict
        ``nonocc``, ``all``, ``disc`` -> (H, W) bool (value 255).
    """
    return {"nonocc": _chan0(nonocc) == 255, "all": _chan0(all_) == 255, "disc": _chan0(disc) == 255}


def masks_from_middeval3(mask0nocc: np.ndarray) -> dict[str, np.ndarray]:
    """MiddEval3 regions from ``mask0nocc.png`` (255 = non-occluded, 128 = occluded with known GT, 0 = no GT).

    Parameters
    ----------
    mask0nocc : (H, W) or (H, W, C) array
        The mask image (channel 0 used).

    Returns
    -------
    dict
        ``nonocc`` (255) and ``all`` (255 or 128) -> (H, W) bool.
    """
    m = _chan0(mask0nocc)
    return {"nonocc": m == 255, "all": (m == 255) | (m == 128)}


def masks_from_kitti(gt_noc: np.ndarray | None, gt_occ: np.ndarray) -> dict[str, np.ndarray]:
    """KITTI regions from the two ground truths (NaN = no GT).

    Parameters
    ----------
    gt_noc : (H, W) float array or None
        ``disp_noc`` ground truth (non-occluded pixels only).
    gt_occ : (H, W) float array
        ``disp_occ`` ground truth (all pixels).

    Returns
    -------
    dict
        ``nonocc`` (known in ``disp_noc``; absent when ``gt_noc`` is None) and ``all`` (known in
        ``disp_occ``) -> (H, W) bool.
    """
    out = {}
    if gt_noc is not None:
        out["nonocc"] = np.isfinite(gt_noc)
    out["all"] = np.isfinite(gt_occ)
    return out


def mask_from_values(values: np.ndarray) -> np.ndarray:
    """A region from a generic mask image: channel 0 equal to the full-scale value (255 for 8-bit, 65535 for
    16-bit; a float or 0/1 mask: nonzero).

    Parameters
    ----------
    values : (H, W) or (H, W, C) array
        Raw mask values.

    Returns
    -------
    (H, W) bool
        True inside the region.
    """
    v = _chan0(values)
    if v.dtype == bool:
        return v.copy()
    vmax = float(v.max()) if v.size else 0.0
    if np.issubdtype(v.dtype, np.integer) and vmax > 1:
        full = 65535 if (v.dtype.itemsize >= 2 and vmax > 255) else 255
        return v == full
    return v != 0


def _chan0(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    return a[:, :, 0] if a.ndim == 3 else a
