"""Window costs in O(1) work per pixel and hypothesis: SAD, SSD, NCC, ZNCC and box aggregation.

All window sums are running sums (a float64 prefix sum along each row, a running sum over a ring of rows),
so a 25x25 window costs about as much as a 5x5 one (``bench/bench_windows.py`` prints the ratio).

Windows: an odd int ``k`` (a ``k x k`` square) or a pair ``(rows, cols)`` of odd ints, each at most 51 and
not larger than the image. Image borders are extended by replication (as ``cv2.BORDER_REPLICATE``): the
window of left pixel ``(r, c)`` covers virtual pixels ``(r + i, c + j)``, ``|i| <= rows // 2``,
``|j| <= cols // 2``, read at ``L[clamp(r + i), clamp(c + j)]`` and matched against
``R[clamp(r + i), clamp(c + j - d)]``, so every window has the full area.

Volumes are float32 ``(H, W, ndisp)``, hypothesis ``k`` = disparity ``min_disp + k``; hypotheses whose
centre falls outside the right image (``c - d < 0``) get the builder's maximum cost (listed per builder).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import check_float
from ._common import alloc_volume, check_float_volume, check_window2, check_window_fits, gray_pair, prepare_pair

__all__ = ["box_aggregate", "sad_volume", "ssd_volume", "ncc_volume", "zncc_volume"]

#: a window whose intensity variance (ZNCC) or mean square (NCC) per pixel is at most this is "constant"
CONSTANT_EPS = 1e-4

_DUMMY3 = None


def _check_window(window: Any) -> tuple[int, int]:
    """The window of this module's costs (odd k, or (rows, cols) of odd sizes, at most 51), also for
    :func:`stereo.costs.check_cost_window`."""
    return check_window2(window)


def _dummy3() -> np.ndarray:
    global _DUMMY3
    if _DUMMY3 is None:
        _DUMMY3 = np.zeros((1, 1, 1), dtype=np.float32)
    return _DUMMY3


def _strip(rows: int) -> int:
    """Rows per strip: depends only on the window, so results do not depend on the thread count; priming
    a strip costs ``rows - 1`` extra row sums, about 1/8 of the strip."""
    return max(8 * rows, 32)


def _run(L, R, vol, mode, md, rows, cols, trunc, fin, scale, oob, maxc, eps, statL, statR, out):
    from ._window_nb import _box_kernel

    _box_kernel(L, R, vol, mode, md, rows // 2, cols // 2, np.float32(trunc), _strip(rows), fin,
                float(scale), oob, np.float32(maxc), float(eps), statL, statR, out)
    return out


def box_aggregate(volume: Any, window: Any = 5, *, normalize: bool = True) -> np.ndarray:
    """Box-filter every hypothesis slice of a cost volume over ``window`` (O(1) per element).

    Border pixels of the volume are replicated; hypotheses already carrying an out-of-image cost are averaged
    like any other.

    Parameters
    ----------
    volume : (H, W, D) array
        Any cost volume (uint8 / uint16 / float32 ...; converted to float32).
    window : int or (rows, cols), default 5
        Odd window size(s), each at most 51 and not larger than the volume's image size.
    normalize : bool, default True
        Return the window mean (same range as the input) instead of the window sum.

    Returns
    -------
    (H, W, D) float32
        The window means (or sums).

    Raises
    ------
    InputError
        For a volume that is not 3-D numeric and finite, or a bad window.
    """
    v = check_float_volume(volume)
    rows, cols = _check_window(window)
    H, W, D = v.shape
    check_window_fits(rows, cols, H, W)
    out = alloc_volume(H, W, D, np.float32, "the aggregated cost volume")
    scale = 1.0 / (rows * cols) if normalize else 1.0
    d3 = _dummy3()
    return _run(d3, d3, v, 3, 0, rows, cols, np.inf, 0, scale, False, 0.0, 0.0, d3.astype(np.float64),
                d3.astype(np.float64), out)


def _pixel_window(left, right, min_disp, ndisp, window, truncate, squared):
    L, R, md, nd = prepare_pair(left, right, min_disp, ndisp)
    rows, cols = _check_window(window)
    H, W = L.shape[:2]
    check_window_fits(rows, cols, H, W)
    maxc = 255.0 ** 2 if squared else 255.0
    if truncate is None:
        trunc = maxc
    else:
        trunc = min(check_float(truncate, "truncate", minimum=0.0, strict_min=True), maxc)
    out = alloc_volume(H, W, nd, np.float32, "the window cost volume")
    d3 = _dummy3()
    d64 = np.zeros((1, 1, 1), dtype=np.float64)
    return _run(L, R, d3, 1 if squared else 0, md, rows, cols, trunc, 0, 1.0 / (rows * cols), True, trunc,
                0.0, d64, d64, out)


def sad_volume(left: Any, right: Any, *, min_disp: int = 0, ndisp: int, window: Any = 9,
               truncate: float | None = None) -> np.ndarray:
    """Mean absolute difference over ``window`` (SAD divided by the window area, so the range does not depend
    on the window): ``mean_window min(mean_ch |L - R|, truncate)``.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255] (computed as float32; a gray/colour mix is compared in
        gray). Must be finite and of the same size.
    min_disp : int, default 0
        Smallest disparity (>= 0); hypothesis ``k`` is disparity ``min_disp + k``.
    ndisp : int
        Number of hypotheses (>= 1, ``min_disp + ndisp <=`` the image width).
    window : int or (rows, cols), default 9
        Odd window size(s), each at most 51 and not larger than the image.
    truncate : float, optional
        Cap of the per-pixel cost (> 0); default none (the largest possible cost).

    Returns
    -------
    (H, W, ndisp) float32
        In ``[0, truncate or 255]``; out-of-image hypotheses get ``truncate`` (or 255).

    Raises
    ------
    InputError
        For mismatched or non-finite images, a bad range or window, or a bad knob.
    ResourceError
        When the volume would not fit in the available memory.
    """
    return _pixel_window(left, right, min_disp, ndisp, window, truncate, False)


def ssd_volume(left: Any, right: Any, *, min_disp: int = 0, ndisp: int, window: Any = 9,
               truncate: float | None = None) -> np.ndarray:
    """Mean squared difference over ``window`` (SSD divided by the window area):
    ``mean_window min(mean_ch (L - R)^2, truncate)``.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255] (computed as float32; a gray/colour mix is compared in
        gray). Must be finite and of the same size.
    min_disp : int, default 0
        Smallest disparity (>= 0); hypothesis ``k`` is disparity ``min_disp + k``.
    ndisp : int
        Number of hypotheses (>= 1, ``min_disp + ndisp <=`` the image width).
    window : int or (rows, cols), default 9
        Odd window size(s), each at most 51 and not larger than the image.
    truncate : float, optional
        Cap of the per-pixel cost (> 0); default none (the largest possible cost).

    Returns
    -------
    (H, W, ndisp) float32
        In ``[0, truncate or 65025]``; out-of-image hypotheses get ``truncate`` (or 65025).

    Raises
    ------
    InputError
        For mismatched or non-finite images, a bad range or window, or a bad knob.
    ResourceError
        When the volume would not fit in the available memory.
    """
    return _pixel_window(left, right, min_disp, ndisp, window, truncate, True)


def _window_sums(img: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """float64 (H, W, 2): window sums of I and I^2 with border replication (integral images)."""
    hr, hc = rows // 2, cols // 2
    p = np.pad(img.astype(np.float64), ((hr, hr), (hc, hc)), mode="edge")
    H, W = img.shape
    out = np.empty((H, W, 2), dtype=np.float64)
    for i, q in enumerate((p, p * p)):
        ii = np.zeros((q.shape[0] + 1, q.shape[1] + 1), dtype=np.float64)
        np.cumsum(np.cumsum(q, axis=0), axis=1, out=ii[1:, 1:])
        out[:, :, i] = ii[rows:rows + H, cols:cols + W] - ii[:H, cols:cols + W] - ii[rows:rows + H, :W] + ii[:H, :W]
    return out


def _correlation(left, right, min_disp, ndisp, window, zero_mean: bool):
    lg, rg, md, nd = gray_pair(left, right, min_disp, ndisp)
    rows, cols = _check_window(window)
    H, W = lg.shape
    check_window_fits(rows, cols, H, W)
    out = alloc_volume(H, W, nd, np.float32, "the correlation cost volume")
    n = rows * cols
    eps = CONSTANT_EPS * n
    stats = []
    for img in (lg, rg):
        st = _window_sums(img, rows, cols)
        ss = st[:, :, 1] - st[:, :, 0] ** 2 / n if zero_mean else st[:, :, 1]
        with np.errstate(divide="ignore"):
            st[:, :, 1] = np.where(ss > eps, 1.0 / np.sqrt(np.maximum(ss, eps)), 0.0)
        stats.append(st)
    statL, statR = stats
    d3 = _dummy3()
    return _run(np.ascontiguousarray(lg[:, :, None]), np.ascontiguousarray(rg[:, :, None]), d3, 2, md, rows,
                cols, np.inf, 2 if zero_mean else 1, 1.0, True, 2.0, eps, statL, statR, out)


def ncc_volume(left: Any, right: Any, *, min_disp: int = 0, ndisp: int, window: Any = 9) -> np.ndarray:
    """Normalised cross-correlation cost ``1 - sum(L R) / sqrt(sum(L^2) sum(R^2))`` over ``window``, on gray
    images (BT.601 luma of colour input).

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255] (computed as float32; a gray/colour mix is compared in
        gray). Must be finite and of the same size.
    min_disp : int, default 0
        Smallest disparity (>= 0); hypothesis ``k`` is disparity ``min_disp + k``.
    ndisp : int
        Number of hypotheses (>= 1, ``min_disp + ndisp <=`` the image width).
    window : int or (rows, cols), default 9
        Odd window size(s), each at most 51 and not larger than the image.

    Returns
    -------
    (H, W, ndisp) float32
        In ``[0, 2]`` (``[0, 1]`` for non-negative images). A window with mean square at most
        ``CONSTANT_EPS`` (black) in either image has no defined correlation and gets the neutral cost 1;
        out-of-image hypotheses get 2.

    Raises
    ------
    InputError
        For mismatched or non-finite images, a bad range or window, or a bad knob.
    ResourceError
        When the volume would not fit in the available memory.
    """
    return _correlation(left, right, min_disp, ndisp, window, False)


def zncc_volume(left: Any, right: Any, *, min_disp: int = 0, ndisp: int, window: Any = 9) -> np.ndarray:
    """Zero-mean normalised cross-correlation cost ``1 - cov(L, R) / sqrt(var(L) var(R))`` over ``window``, on
    gray images (BT.601 luma of colour input); invariant to gain and offset.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255] (computed as float32; a gray/colour mix is compared in
        gray). Must be finite and of the same size.
    min_disp : int, default 0
        Smallest disparity (>= 0); hypothesis ``k`` is disparity ``min_disp + k``.
    ndisp : int
        Number of hypotheses (>= 1, ``min_disp + ndisp <=`` the image width).
    window : int or (rows, cols), default 9
        Odd window size(s), each at most 51 and not larger than the image.

    Returns
    -------
    (H, W, ndisp) float32
        In ``[0, 2]`` (0 = perfectly correlated, 2 = anti-correlated). A constant window (intensity variance
        per pixel at most ``CONSTANT_EPS``) in either image has no defined correlation and gets the neutral
        cost 1; out-of-image hypotheses get 2.

    Raises
    ------
    InputError
        For mismatched or non-finite images, a bad range or window, or a bad knob.
    ResourceError
        When the volume would not fit in the available memory.
    """
    return _correlation(left, right, min_disp, ndisp, window, True)
