"""Pixel-wise matching costs: absolute difference, squared difference, Birchfield-Tomasi.

Every builder takes a rectified pair ``(left, right)`` of float32 images in [0, 255] (gray ``(H, W)`` or
RGB ``(H, W, 3)``; a gray/colour mix is compared in gray) and returns a C-contiguous float32 volume
``(H, W, ndisp)`` where hypothesis ``k`` is the disparity ``d = min_disp + k``: left pixel ``(r, c)`` against
right pixel ``(r, c - d)``. Colour costs are the mean over the three channels, so every cost is on the
intensity scale of one channel. Hypotheses with ``c - d < 0`` (outside the right image) get the builder's
maximum cost: ``truncate`` when given, else the largest possible cost (255 for AD and BT, 255**2 for SD).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import check_float
from ._common import alloc_volume, prepare_pair

__all__ = ["ad_volume", "sd_volume", "bt_volume"]


def _truncation(truncate, maxc: float) -> tuple[float, float]:
    if truncate is None:
        return maxc, maxc
    t = check_float(truncate, "truncate", minimum=0.0, strict_min=True)
    return t, min(t, maxc)


def _ad_sd(left, right, min_disp, ndisp, truncate, squared: bool, what: str) -> np.ndarray:
    from ._pixel_nb import _ad_sd_kernel

    L, R, md, nd = prepare_pair(left, right, min_disp, ndisp)
    maxc = 255.0 ** 2 if squared else 255.0
    trunc, maxv = _truncation(truncate, maxc)
    H, W = L.shape[:2]
    out = alloc_volume(H, W, nd, np.float32, what)
    _ad_sd_kernel(L, R, md, squared, np.float32(trunc), np.float32(maxv), out)
    return out


def ad_volume(left: Any, right: Any, *, min_disp: int = 0, ndisp: int, truncate: float | None = None) -> np.ndarray:
    """Absolute-difference cost volume ``min(mean_ch |L(r, c) - R(r, c - d)|, truncate)``.

    Costs are the *mean* over RGB channels, so a truncation ``T`` given for a channel *sum* (Yoon & Kweon 2006
    use T = 40 on the sum) corresponds to ``truncate = T / 3``.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255] (computed as float32; a gray/colour mix is compared in
        gray). Must be finite and of the same size.
    min_disp : int, default 0
        Smallest disparity (>= 0); hypothesis ``k`` is disparity ``min_disp + k``.
    ndisp : int
        Number of hypotheses (>= 1, ``min_disp + ndisp <=`` the image width).
    truncate : float, optional
        Cap of the per-pixel cost (> 0); default none (the largest possible cost).

    Returns
    -------
    (H, W, ndisp) float32
        In ``[0, truncate or 255]``; out-of-image hypotheses (``c - d < 0``) get ``truncate`` (or 255).

    Raises
    ------
    InputError
        For mismatched or non-finite images, a bad range or window, or a bad knob.
    ResourceError
        When the volume would not fit in the available memory.
    """
    return _ad_sd(left, right, min_disp, ndisp, truncate, False, "the AD cost volume")


def sd_volume(left: Any, right: Any, *, min_disp: int = 0, ndisp: int, truncate: float | None = None) -> np.ndarray:
    """Squared-difference cost volume ``min(mean_ch (L(r, c) - R(r, c - d))**2, truncate)``.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255] (computed as float32; a gray/colour mix is compared in
        gray). Must be finite and of the same size.
    min_disp : int, default 0
        Smallest disparity (>= 0); hypothesis ``k`` is disparity ``min_disp + k``.
    ndisp : int
        Number of hypotheses (>= 1, ``min_disp + ndisp <=`` the image width).
    truncate : float, optional
        Cap of the per-pixel cost (> 0); default none (the largest possible cost).

    Returns
    -------
    (H, W, ndisp) float32
        In ``[0, truncate or 65025]``; out-of-image hypotheses get ``truncate`` (or 255**2 = 65025).

    Raises
    ------
    InputError
        For mismatched or non-finite images, a bad range or window, or a bad knob.
    ResourceError
        When the volume would not fit in the available memory.
    """
    return _ad_sd(left, right, min_disp, ndisp, truncate, True, "the SD cost volume")


def _half_sample_range(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel min and max of ``I(x)``, ``(I(x) + I(x-1)) / 2`` and ``(I(x) + I(x+1)) / 2`` along rows
    (at the first / last column the missing half-sample is the pixel itself)."""
    prev = np.concatenate([img[:, :1], img[:, :-1]], axis=1)
    nxt = np.concatenate([img[:, 1:], img[:, -1:]], axis=1)
    im = np.float32(0.5) * (img + prev)
    ip = np.float32(0.5) * (img + nxt)
    lo = np.minimum(np.minimum(im, ip), img)
    hi = np.maximum(np.maximum(im, ip), img)
    return np.ascontiguousarray(lo), np.ascontiguousarray(hi)


def bt_volume(left: Any, right: Any, *, min_disp: int = 0, ndisp: int, truncate: float | None = None) -> np.ndarray:
    """Birchfield-Tomasi sampling-insensitive dissimilarity (symmetric form), mean over channels.

    S. Birchfield and C. Tomasi, "A pixel dissimilarity measure that is insensitive to image sampling", IEEE
    TPAMI 20(4):401-406, 1998. With ``I^-``/``I^+`` the linearly interpolated half-samples to the left and
    right of a pixel along its row, ``I_min``/``I_max`` the min/max of ``{I^-, I, I^+}``:
    ``d_LR = max(0, L(c) - R_max(c-d), R_min(c-d) - L(c))``, ``d_RL`` the same with the images swapped, and the
    cost is ``min(d_LR, d_RL)`` (then ``min(., truncate)``).

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255] (computed as float32; a gray/colour mix is compared in
        gray). Must be finite and of the same size.
    min_disp : int, default 0
        Smallest disparity (>= 0); hypothesis ``k`` is disparity ``min_disp + k``.
    ndisp : int
        Number of hypotheses (>= 1, ``min_disp + ndisp <=`` the image width).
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
    from ._pixel_nb import _bt_kernel

    L, R, md, nd = prepare_pair(left, right, min_disp, ndisp)
    trunc, maxv = _truncation(truncate, 255.0)
    Lmin, Lmax = _half_sample_range(L)
    Rmin, Rmax = _half_sample_range(R)
    H, W = L.shape[:2]
    out = alloc_volume(H, W, nd, np.float32, "the BT cost volume")
    _bt_kernel(L, R, Lmin, Lmax, Rmin, Rmax, md, np.float32(trunc), np.float32(maxv), out)
    return out
