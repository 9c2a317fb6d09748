"""Guided cost-volume filtering.

A. Hosni, C. Rhemann, M. Bleyer, C. Rother and M. Gelautz, "Fast cost-volume filtering for visual
correspondence and beyond", IEEE TPAMI 35(2):504-511, 2013 (CVPR 2011): every hypothesis slice of the
cost volume is smoothed with the guided filter of K. He, J. Sun and X. Tang ("Guided image filtering",
ECCV 2010 / TPAMI 2013) using the left image as guide, an edge-preserving aggregation in O(1) per pixel
and hypothesis. The paper uses a colour guide, radius 9 and eps = 0.0001 on intensities in [0, 1] (the
defaults here).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import as_image, check_choice, check_float, check_int, check_memory
from ..errors import InputError
from ._common import alloc_volume, check_float_volume

__all__ = ["guided_filter_volume"]

_METHODS = {"numba": "numba", "opencv": "opencv"}

#: hypotheses filtered together by the numba method (bounds the temporary memory to ~8 such slices)
_CHUNK = 32


def _box(q: np.ndarray, size: int) -> np.ndarray:
    from .window import box_aggregate

    return box_aggregate(q, size)


def _inverse(S: np.ndarray) -> np.ndarray:
    """Inverse of a stack of symmetric positive definite 1x1 or 3x3 matrices (closed form)."""
    if S.shape[-1] == 1:
        return 1.0 / S
    a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 0, 2]
    d, e, f = S[..., 1, 1], S[..., 1, 2], S[..., 2, 2]
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    E, F, I_ = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * A + b * B + c * C
    inv = np.stack([A, B, C, B, E, F, C, F, I_], axis=-1) / det[..., None]
    return inv.reshape(S.shape)


def _guided_numba(v: np.ndarray, G: np.ndarray, radius: int, eps: float) -> np.ndarray:
    from ._guided_nb import _gf_coeffs, _gf_output, _gf_stack

    H, W, D = v.shape
    C = G.shape[2]
    size = 2 * radius + 1
    out = alloc_volume(H, W, D, np.float32, "the guided-filtered cost volume", extra=0.5)
    # guide statistics: window means of I and the (regularised) inverse covariance of I
    G64 = G.astype(np.float64)
    meanI = _box(G, size).astype(np.float64)
    prods = np.stack([G64[:, :, i] * G64[:, :, j] for i in range(C) for j in range(C)], axis=2)
    meanII = _box(prods.astype(np.float32), size).astype(np.float64).reshape(H, W, C, C)
    S = meanII - meanI[:, :, :, None] * meanI[:, :, None, :] + eps * np.eye(C)
    Sinv = np.ascontiguousarray(_inverse(S), dtype=np.float32)
    meanI32 = np.ascontiguousarray(meanI, dtype=np.float32)
    for k0 in range(0, D, _CHUNK):
        n = min(_CHUNK, D - k0)
        Q = np.empty((H, W, (C + 1) * n), dtype=np.float32)
        _gf_stack(v, k0, G, Q)
        M = _box(Q, size)
        _gf_coeffs(M, meanI32, Sinv, Q)
        MAB = _box(Q, size)
        _gf_output(MAB, G, k0, out)
    return out


def _guided_opencv(v: np.ndarray, G: np.ndarray, radius: int, eps: float) -> np.ndarray:
    import cv2

    H, W, D = v.shape
    out = alloc_volume(H, W, D, np.float32, "the guided-filtered cost volume", extra=1.0)
    gf = cv2.ximgproc.createGuidedFilter(G if G.shape[2] == 3 else G[:, :, 0], radius, eps)
    for k0 in range(0, D, 512):  # OpenCV matrices hold at most 512 channels
        k1 = min(D, k0 + 512)
        res = gf.filter(np.ascontiguousarray(v[:, :, k0:k1]))
        out[:, :, k0:k1] = res.reshape(H, W, k1 - k0)
    return out


def guided_filter_volume(volume: Any, guide: Any, *, radius: int = 9, eps: float = 1e-4,
                         method: str = "numba") -> np.ndarray:
    """Filter every hypothesis slice of ``volume`` with the guided filter steered by ``guide``.

    Measured on Teddy (64 disparities, ad-census, r = 9): opencv is 1.4-3.4x faster
    (``bench/bench_windows.py``), but numba's output gives the better disparities (WTA bad-1 nonocc 7.9 % vs
    11.3 %), hence the default.

    Parameters
    ----------
    volume : (H, W, D) array
        Costs (any numeric dtype; computed in float32).
    guide : (H, W) or (H, W, 3) array
        The left image, in [0, 255]; RGB uses the colour guided filter.
    radius : int, default 9
        Window radius in pixels, in [1, 25] (window ``2 radius + 1``, no larger than the image).
    eps : float, default 1e-4
        Regularisation (> 0) on the guide's intensity scale [0, 1] (larger = smoother, less edge-aware).
    method : {"numba", "opencv"}, default "numba"
        ``"numba"``: He et al.'s formulas with O(1) running box sums in float64 and border replication;
        ``"opencv"``: ``cv2.ximgproc`` guided filter (its own border handling and float32 statistics).

    Returns
    -------
    (H, W, D) float32
        Filtering is linear in the costs, so out-of-image hypotheses keep about their (maximum) cost far from
        the left border; the output may slightly over- or undershoot the input range near edges.

    Raises
    ------
    InputError
        For a guide of another size, a bad radius, eps or method.
    ResourceError
        When the temporaries would not fit in memory.
    """
    m = check_choice(method, "method", _METHODS)
    v = check_float_volume(volume)
    g = as_image(guide, "guide")
    H, W, D = v.shape
    if g.shape[:2] != (H, W):
        raise InputError(f"guide must have the cost volume's size {W}x{H} (W x H), got {g.shape[1]}x{g.shape[0]}")
    r = check_int(radius, "radius", minimum=1, maximum=25)
    if 2 * r + 1 > min(H, W):
        raise InputError(f"radius must give a window (2 radius + 1) no larger than the image {H}x{W}, got {r}")
    e = check_float(eps, "eps", minimum=0.0, strict_min=True)
    G = np.ascontiguousarray((g if g.ndim == 3 else g[:, :, None]) / np.float32(255.0), dtype=np.float32)
    check_memory(float(H) * W * min(D, _CHUNK) * 4 * 16, "guided filtering temporaries")
    if m == "opencv":
        return _guided_opencv(v, G, r, e)
    return _guided_numba(v, G, r, e)
