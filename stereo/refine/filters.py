"""Edge-preserving post-filters of disparity maps: NaN-aware median and guided weighted median."""

from __future__ import annotations

from typing import Any

import numpy as np

from stereo._validate import as_image, check_choice, check_float, check_int, check_window
from stereo.errors import InputError

from ._checks import as_disparity


def median_filter(disp: Any, *, size: int = 3, fill_invalid: bool = False) -> np.ndarray:
    """NaN-aware square median.

    Each output pixel is the median of the valid (non-NaN) values in the ``size`` x ``size`` window around it,
    clipped at the image border (an even count gives the mean of the two middle values, as
    ``numpy.nanmedian``).

    Parameters
    ----------
    disp : (H, W) numeric array
        Disparity map in pixels, NaN = invalid (inf is refused).
    size : int, default 3
        Odd window side, 1..51 (1 returns a copy).
    fill_invalid : bool, default False
        Invalid pixels take the median of their valid neighbours (NaN only when the window has none);
        otherwise they stay NaN.

    Returns
    -------
    (H, W) float32
        The filtered map.

    Raises
    ------
    InputError
        For a bad map or window.
    """
    d = as_disparity(disp, "disparity")
    k = check_window(size, "size")
    if k == 1:
        return d.copy()
    fill_invalid = bool(fill_invalid)
    out = np.empty_like(d)
    if k == 3:
        from .._parallel import row_threads
        from ._filters_nb import _nan_median3

        row_threads(_nan_median3, d.shape[0], d, fill_invalid, out)
        return out
    if k <= 5 and min(d.shape) > k:
        return _median_small(d, k, fill_invalid)
    from ._filters_nb import _nan_median

    _nan_median(d, k // 2, fill_invalid, out)
    return out


def _median_small(d: np.ndarray, k: int, fill_invalid: bool) -> np.ndarray:
    """5x5: cv2.medianBlur (float32 supports these sizes) where the whole window is valid and inside
    the image, the NaN-aware kernel at the other pixels; same result as the kernel everywhere."""
    import cv2

    from ._filters_nb import _nan_median_at

    rad = k // 2
    invalid = np.isnan(d)
    out = cv2.medianBlur(np.where(invalid, np.float32(0), d), k)
    redo = np.ones(d.shape, bool)
    redo[rad:-rad, rad:-rad] = False
    if invalid.any():
        near = cv2.boxFilter(invalid.astype(np.float32), -1, (k, k), normalize=False,
                             borderType=cv2.BORDER_CONSTANT)
        redo |= near > 0.5
        if not fill_invalid:
            redo &= ~invalid
    rows, cols = np.nonzero(redo)
    _nan_median_at(d, rad, rows.astype(np.int64), cols.astype(np.int64), out)
    if not fill_invalid:
        out[invalid] = np.nan
    return out


#: seed of OpenCV's random generator set before a weighted median with a colour guide
_WMF_SEED = 20140623

#: weight name -> cv2.ximgproc.WMFWeightType attribute
WMF_WEIGHTS = {"exp": "WMF_EXP", "iv1": "WMF_IV1", "iv2": "WMF_IV2", "cos": "WMF_COS", "jac": "WMF_JAC",
               "off": "WMF_OFF"}


def weighted_median(disp: Any, guide: Any, *, radius: int = 5, sigma: float = 25.5, weight: str = "exp",
                    fill_invalid: bool = False) -> np.ndarray:
    """Guided weighted median (``cv2.ximgproc.weightedMedianFilter``; Zhang, Xu & Jia, "100+ times faster
    weighted median filter", CVPR 2014).

    Each pixel takes the weighted median of the disparities in its ``(2 radius + 1)^2`` window, weighted by
    the similarity of ``guide`` to the centre pixel; with ``weight="exp"``
    ``exp(-|I(p) - I(q)|^2 / (2 sigma^2))``. Output values are taken from the input's values. With an RGB guide
    OpenCV quantises its colours with its random generator; the generator of the calling thread is reseeded
    (``cv2.setRNGSeed``) before each call, so the result is the same on every call.

    Parameters
    ----------
    disp : (H, W) numeric array
        Disparity map in pixels, NaN = invalid (inf is refused).
        Invalid pixels are excluded through OpenCV's mask (they do not vote).
    guide : (H, W) or (H, W, 3) array
        The left image, gray or RGB in [0, 255] (rounded to 8 bits), of the map's size.
    radius : int, default 5
        Window radius in pixels, 1..100.
    sigma : float, default 25.5
        Similarity bandwidth in intensity units (> 0).
    weight : {"exp", "iv1", "iv2", "cos", "jac", "off"}, default "exp"
        OpenCV's weight type (``WMF_*``).
    fill_invalid : bool, default False
        Give invalid pixels the weighted median of their valid neighbours; otherwise they stay NaN. A pixel
        whose window holds no valid pixel is NaN either way.

    Returns
    -------
    (H, W) float32
        The filtered map.

    Raises
    ------
    InputError
        For a bad map, a guide of another size, or bad knobs.
    """
    import cv2

    d = as_disparity(disp, "disparity")
    g = as_image(guide, "guide")
    if g.shape[:2] != d.shape:
        raise InputError(f"guide must have the disparity's size {d.shape[1]}x{d.shape[0]}, "
                         f"got {g.shape[1]}x{g.shape[0]}")
    r = check_int(radius, "radius", minimum=1, maximum=100)
    s = check_float(sigma, "sigma", minimum=0.0, strict_min=True)
    wt = getattr(cv2.ximgproc, check_choice(weight, "weighted-median weight", WMF_WEIGHTS))
    joint = np.ascontiguousarray(np.clip(np.rint(g), 0, 255).astype(np.uint8))
    if joint.ndim == 3:
        # ximgproc clusters the colours of a 3-channel guide with OpenCV's random generator, so the same
        # call gave different results (on ~5 % of Teddy's pixels, OpenCV 5.1): fix the seed of the calling
        # thread's generator first
        cv2.setRNGSeed(_WMF_SEED)
    invalid = np.isnan(d)
    if invalid.all():
        return d.copy()
    if not invalid.any():
        return cv2.ximgproc.weightedMedianFilter(joint, d, r, sigma=s, weightType=wt)
    src = np.where(invalid, np.float32(d[~invalid].min()), d).astype(np.float32)
    mask = (~invalid).astype(np.uint8)
    out = cv2.ximgproc.weightedMedianFilter(joint, src, r, sigma=s, weightType=wt, mask=mask)
    # a window with no valid pixel yields a placeholder: mark it invalid
    count = cv2.boxFilter(mask.astype(np.float32), -1, (2 * r + 1, 2 * r + 1), normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    out[count < 0.5] = np.nan
    if not fill_invalid:
        out[invalid] = np.nan
    return out
