"""Winner-take-all label selection on a cost volume, with OpenCV-style uniqueness.

The label of a pixel is the hypothesis of lowest cost, ``k* = argmin_k C[y, x, k]`` (the lowest k on
ties). With ``uniqueness = u > 0`` (percent) the label is kept only if

    best * (1 + u / 100)  <  min { C[y, x, k] : |k - k*| > 1 }

(the runner-up outside the immediate neighbours must be more than u % worse); otherwise it is -1. When no
hypothesis lies outside ``k*-1 .. k*+1`` the test passes. ``u = 0`` disables the test. OpenCV's
``uniquenessRatio`` keeps a label when ``min_other * (1 - u/100) >= best``; the two agree to first order
(a ratio of 10 here rejects slightly fewer pixels than OpenCV's 10).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import check_float, check_int, check_volume

__all__ = ["wta", "wta_right", "wta_confidence"]


def _factor(uniqueness: float) -> float:
    u = check_float(uniqueness, "uniqueness", minimum=0.0, maximum=100.0)
    return 0.0 if u == 0 else 1.0 + u / 100.0


def wta(volume: Any, *, uniqueness: float = 0.0) -> np.ndarray:
    """Left-view winner-take-all labels, ``k* = argmin_k C[y, x, k]`` (the lowest k on ties).

    Parameters
    ----------
    volume : (H, W, D) array
        Cost volume, lower = better (uint8, uint16 or float32 kept, other numeric dtypes converted to
        float32; float costs must be finite).
    uniqueness : float, default 0
        Percent in [0, 100]: keep a label only when the runner-up outside ``k*-1 .. k*+1`` is more than
        ``uniqueness`` % worse (module docstring); 0 disables the test.

    Returns
    -------
    (H, W) int32
        Labels in [0, D), -1 where the uniqueness test fails.

    Raises
    ------
    InputError
        For a bad volume or a uniqueness outside [0, 100].

    Examples
    --------
    >>> import numpy as np
    >>> vol = np.array([[[3, 1, 2], [5, 5, 4]]], np.float32)       # H = 1, W = 2, D = 3
    >>> wta(vol)
    array([[1, 2]], dtype=int32)
    """
    from . import _wta_nb

    v = check_volume(volume)
    f = _factor(uniqueness)
    out = np.empty(v.shape[:2], np.int32)
    _wta_nb.wta_left(v, f, out)
    return out


def wta_right(volume: Any, *, uniqueness: float = 0.0, min_disp: int = 0) -> np.ndarray:
    """Right-view labels from the LEFT view's volume.

    Hypothesis k at left pixel (y, c) is disparity ``min_disp + k`` and pairs it with right pixel
    (y, c - min_disp - k); so right pixel (y, x) sees the costs ``C[y, x + min_disp + k, k]`` over the k with
    ``x + min_disp + k < W``. The volume does not know ``min_disp``: pass the one it was built with.

    Parameters
    ----------
    volume : (H, W, D) array
        Cost volume, lower = better (uint8, uint16 or float32 kept, other numeric dtypes converted to
        float32; float costs must be finite).
    uniqueness : float, default 0
        Percent in [0, 100]: keep a label only when the runner-up outside ``k*-1 .. k*+1`` is more than
        ``uniqueness`` % worse (module docstring); 0 disables the test.
        Applied along the diagonal the right pixel sees.
    min_disp : int, default 0
        Disparity of hypothesis 0 (>= 0).

    Returns
    -------
    (H, W) int32
        The argmin along that diagonal (lowest k on ties), -1 where there is no such k (the rightmost
        ``min_disp`` columns) or the uniqueness test fails.

    Raises
    ------
    InputError
        For a bad volume, uniqueness or ``min_disp``.
    """
    from . import _wta_nb

    v = check_volume(volume)
    f = _factor(uniqueness)
    md = check_int(min_disp, "min_disp", minimum=0)
    out = np.empty(v.shape[:2], np.int32)
    _wta_nb.wta_right(v, md, f, out)
    return out



def wta_confidence(volume: Any) -> tuple[np.ndarray, np.ndarray]:
    """Winner-take-all labels with the peak-ratio confidence of each winner.

    The confidence is ``(c2 - c1) / c2`` with ``c1`` the lowest cost of a pixel and ``c2`` the lowest cost
    outside the winner's neighbours ``k - 1 ... k + 1`` (the runner-up of the uniqueness test of :func:`wta`;
    Hu & Mordohai 2012 review such measures); 0 where there is no such hypothesis or ``c2 <= 0``.

    Parameters
    ----------
    volume : (H, W, D) uint8, uint16 or float32 array
        Cost volume, lower = better, costs non-negative (true of every builder's costs and of SGM sums).

    Returns
    -------
    labels : (H, W) int32
        The first argmin over k (as :func:`wta` without uniqueness).
    confidence : (H, W) float32
        Peak ratio in [0, 1].
    """
    from . import _wta_nb

    v = check_volume(volume)
    labels = np.empty(v.shape[:2], np.int32)
    conf = np.empty(v.shape[:2], np.float32)
    _wta_nb.wta_confidence(v, labels, conf)
    return labels, conf
