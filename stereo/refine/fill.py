"""Hole filling: make a disparity map dense, favouring the background.

Pixels invalidated by the left-right check are mostly occlusions: surfaces seen by the left camera only,
which lie behind (at a lower disparity than) their occluder. So, along its row, an invalid pixel gets the
**lower** of the nearest valid disparities to its left and to its right (``mode="background"``), or the
nearer of the two (``mode="nearest"``; a tie takes the lower). With only one side valid (image borders),
that side is used.

When ``occlusion_mask`` is given (e.g. ``labels == OCCLUDED`` from :func:`stereo.refine.lrcheck.lr_check`
with ``classify=True``), only the occluded invalid pixels follow that row rule; the other invalid pixels
(mismatches) get the lower median of the nearest valid disparities found in the 8 directions, as in
Hirschmüller, "Stereo processing by semiglobal matching and mutual information", IEEE TPAMI 30(2), 2008,
section 3.4 (which uses 16 directions).

Rows without any valid pixel are filled from the nearest filled pixels above and below in the same
column (lower / nearer of the two, as ``mode``); a map without any valid pixel becomes ``fallback``.
``median_size`` > 1 then smooths the filled pixels only, with a NaN-free ``median_size`` square median
of the dense map (valid input pixels keep their values). All candidates come from the valid input pixels.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stereo._validate import check_choice, check_float, check_window

from ._checks import as_disparity, as_mask

#: mode name -> kernel code
MODES = {"background": 0, "nearest": 1}


def fill_holes(disp: Any, *, mode: str = "background", occlusion_mask: Any = None, median_size: int = 1,
               fallback: float = 0.0) -> np.ndarray:
    """Dense disparity: every NaN of ``disp`` replaced, favouring the background (module docstring).

    Parameters
    ----------
    disp : (H, W) numeric array
        Disparity map in pixels, NaN = invalid (inf is refused).
    mode : {"background", "nearest"}, default "background"
        Along a row an invalid pixel gets the lower (``"background"``) or the nearer (``"nearest"``; a tie
        takes the lower) of the nearest valid disparities to its left and right.
    occlusion_mask : (H, W) bool array, optional
        True where an invalid pixel is occluded; the other invalid pixels (mismatches) get the lower median
        of the nearest valid disparities in 8 directions. Default: every invalid pixel is treated as occluded.
    median_size : int, default 1
        Odd window of a median applied to the filled pixels only (1 = off).
    fallback : float, default 0
        The value of every pixel of a map with no valid pixel.

    Returns
    -------
    (H, W) float32
        Without NaN; valid input pixels keep their values.

    Raises
    ------
    InputError
        For a bad map, mask, mode or window.
    """
    from ._fill_nb import _directional_median, _fill_cols, _fill_rows

    d = as_disparity(disp, "disparity")
    code = check_choice(mode, "fill mode", MODES)
    msize = check_window(median_size, "median_size")
    fb = check_float(fallback, "fallback")
    invalid = np.isnan(d)
    if occlusion_mask is not None:
        occ = as_mask(occlusion_mask, d.shape, "occlusion_mask") & invalid
    else:
        occ = invalid
    if not invalid.any():
        return d.copy()
    if not (~invalid).any():
        return np.full(d.shape, fb, np.float32)
    out = d.copy()
    _fill_rows(d, occ, code, out)
    if occlusion_mask is not None:
        rows, cols = np.nonzero(invalid & ~occ)
        if rows.size:
            _directional_median(d, rows.astype(np.int64), cols.astype(np.int64), out)
    if np.isnan(out).any():
        dense = np.empty_like(out)
        _fill_cols(out, code, dense)
        out = dense
    if msize > 1:
        from .filters import median_filter

        out[invalid] = median_filter(out, size=msize)[invalid]
    return out
