"""Sub-pixel disparity from the costs around the winning hypothesis.

For a pixel whose winning label is ``k`` (cost ``c1``) with neighbours ``c0`` at ``k - 1`` and ``c2`` at
``k + 1``, the disparity is ``min_disp + k + offset`` with

- ``"parabola"``: the vertex of the parabola through the three costs,
  ``offset = (c0 - c2) / (2 (c0 - 2 c1 + c2))``; suits squared or otherwise smooth costs (SSD, ZNCC,
  aggregated SGM sums).
- ``"equiangular"`` (alias ``"equal-angle"``): the crossing of two lines of equal and opposite slope
  (a symmetric V), ``offset = (c0 - c2) / (2 max(c0 - c1, c2 - c1))``; suits L1-like costs (SAD, census
  Hamming distances), whose minimum is a cusp. Shimizu & Okutomi, "Sub-pixel estimation error
  cancellation on area-based matching", IJCV 63(3), 2005.

The offset is clipped to ``[-0.5, 0.5]``; it is 0 where the fit is degenerate (curvature not positive,
i.e. ``k`` is not a strict local minimum) and at the first and last labels (no neighbour on one side).
Pixels with a negative label get NaN.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stereo._validate import check_choice, check_int, check_volume

from ._checks import as_labels

def _prepare(volume: Any, labels: Any, method: str, min_disp: Any):
    from stereo._nbmath import SUBPIXEL_METHODS

    vol = check_volume(volume)
    code = check_choice(method, "subpixel method", SUBPIXEL_METHODS)
    md = check_int(min_disp, "min_disp", minimum=0)
    lab = as_labels(labels, vol.shape[:2], vol.shape[2])
    return vol, lab, code, md


def subpixel(volume: Any, labels: Any, *, method: str = "parabola", min_disp: int = 0) -> np.ndarray:
    """Left-view sub-pixel disparity from a cost volume and integer labels (fits in the module docstring).

    Parameters
    ----------
    volume : (H, W, D) array
        Cost volume, lower = better (uint8, uint16 or float32 kept as is), hypothesis ``k`` = disparity
        ``min_disp + k``.
    labels : (H, W) int array
        Winning labels in ``[0, D)``; negative = invalid.
    method : {"parabola", "equiangular"}, default "parabola"
        The fit (``"equal-angle"`` is an alias of ``"equiangular"``).
    min_disp : int, default 0
        Disparity of hypothesis 0 (>= 0).

    Returns
    -------
    (H, W) float32
        ``min_disp + k + offset`` with ``offset`` in [-0.5, 0.5] (0 where the fit is degenerate or ``k`` is
        the first or last label); NaN where the label is negative.

    Raises
    ------
    InputError
        For a bad volume, labels of another shape or >= D, an unknown method or a negative ``min_disp``.

    Examples
    --------
    >>> import numpy as np
    >>> vol = np.array([[[4.0, 1.0, 2.0, 5.0]]], np.float32)       # one pixel, D = 4
    >>> subpixel(vol, np.array([[1]]), method="equiangular")        # 1 + (4 - 2) / (2 * 3)
    array([[1.3333334]], dtype=float32)
    """
    vol, lab, code, md = _prepare(volume, labels, method, min_disp)
    from ._subpixel_nb import _subpixel_left

    out = np.empty(lab.shape, np.float32)
    _subpixel_left(vol, lab, code, md, out)
    return out


def subpixel_right(volume: Any, labels_right: Any, *, method: str = "parabola", min_disp: int = 0) -> np.ndarray:
    """Right-view sub-pixel disparity from the LEFT view's cost volume.

    Right pixel ``(r, x)`` at label ``k`` matches left pixel ``(r, x + min_disp + k)``, so its costs are
    ``volume[r, x + min_disp + k, k]`` and its neighbours ``volume[r, x + min_disp + k -+ 1, k -+ 1]`` (the
    diagonal of the disparity-space image).

    Parameters
    ----------
    volume : (H, W, D) array
        The left view's cost volume, lower = better.
    labels_right : (H, W) int array
        Right-view labels (e.g. :func:`stereo.optimize.wta_right`) in ``[0, D)``; negative = invalid.
    method : {"parabola", "equiangular"}, default "parabola"
        The fit.
    min_disp : int, default 0
        Disparity of hypothesis 0 (>= 0).

    Returns
    -------
    (H, W) float32
        Right-view disparities; NaN for negative labels and labels whose left pixel falls outside the image;
        a neighbour outside the image gives offset 0.

    Raises
    ------
    InputError
        As :func:`subpixel`.
    """
    vol, lab, code, md = _prepare(volume, labels_right, method, min_disp)
    from ._subpixel_nb import _subpixel_right

    out = np.empty(lab.shape, np.float32)
    _subpixel_right(vol, lab, code, md, out)
    return out
