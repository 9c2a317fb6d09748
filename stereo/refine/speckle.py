"""Speckle removal: small connected regions of similar disparity become invalid.

Two pixels are connected when they are 4-neighbours, both valid and their disparities differ by at most
``max_diff``; a connected region of at most ``max_size`` pixels is a speckle and becomes NaN. This is the
rule of OpenCV's ``cv2.filterSpeckles`` (and StereoSGBM's ``speckleWindowSize`` / ``speckleRange``), which
does the work here: the map is converted to OpenCV's fixed-point int16 with 1/16 pixel steps
(``round(16 (d - min d))``, NaN -> a reserved value OpenCV skips), so disparities closer than 1/32 px to a
``max_diff`` boundary may fall either side of it. Maps spanning more than 2047 px use a coarser step.
The kept pixels keep their exact float values.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stereo._validate import check_float, check_int

from ._checks import as_disparity

_INVALID = -32768  # int16 value OpenCV treats as already invalid (newVal)
_TOP = 32767


def remove_speckles(disp: Any, *, max_size: int = 100, max_diff: float = 2.0) -> np.ndarray:
    """Set connected regions of at most ``max_size`` pixels to NaN (``cv2.filterSpeckles``, module docstring).

    Parameters
    ----------
    disp : (H, W) numeric array
        Disparity map in pixels, NaN = invalid (inf is refused).
    max_size : int, default 100
        Largest speckle in pixels (>= 0; 0 leaves the map unchanged).
    max_diff : float, default 2
        Largest disparity step in pixels (>= 0) between 4-neighbours of one region.

    Returns
    -------
    (H, W) float32
        A copy with the speckles NaN; kept pixels keep their exact values.

    Raises
    ------
    InputError
        For a bad map or negative knobs.
    """
    import cv2

    d = as_disparity(disp, "disparity")
    size = check_int(max_size, "max_size", minimum=0)
    md = check_float(max_diff, "max_diff", minimum=0.0)
    from ._filters_nb import _clear_marked, _to_fixed, _valid_range

    out = d.copy()
    lo, hi = _valid_range(d)
    if size == 0 or lo > hi:
        return out
    span = float(hi) - float(lo)
    scale = 16.0
    if span * scale > _TOP - 1:
        scale = (_TOP - 1) / span
    fixed = np.empty(d.shape, np.int16)
    _to_fixed(d, np.float32(lo), np.float32(scale), np.int16(_INVALID), fixed)  # float32 arithmetic
    diff = int(np.floor(md * scale + 1e-6))
    cv2.filterSpeckles(fixed, _INVALID, size, diff)
    _clear_marked(out, fixed, np.int16(_INVALID))
    return out
