"""Left-right consistency check.

A left disparity ``dL(r, c)`` is kept when the right disparity at its match agrees:
``|dL(r, c) - dR(r, c - round(dL(r, c)))| <= max_diff`` (``round`` = floor(d + 0.5)); it becomes NaN when
they disagree, when either is NaN, or when the match ``c - round(dL)`` falls outside the image.

With ``classify=True`` the invalid pixels are also labelled, after Hirschmüller, "Stereo processing by
semiglobal matching and mutual information", IEEE TPAMI 30(2), 2008, section 3.4 (disparity refinement):
pixel ``p = (r, c)`` is *occluded* when no integer disparity ``d >= 0`` maps it consistently, i.e.
``|d - dR(r, c - d)| > tol`` for every ``d`` with ``c - d`` inside the image (no right pixel's match
lands on ``p``); otherwise it is a *mismatch* (some disparity would have been consistent, the chosen one
was not). Hirschmüller uses the check's threshold of 1 px as ``tol``; here ``tol = min(max_diff, 0.5)``,
because with 1 px the background pixel next to an occluder's edge, whose neighbour is seen, is called a
mismatch and later filled from the foreground. Pixels NaN in ``dL`` are
classified the same way. Occlusions are then filled from the background, mismatches from all
neighbours (:func:`stereo.refine.fill.fill_holes`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stereo._validate import check_float

from ._checks import as_disparity

#: labels of the ``classify=True`` map (uint8)
VALID = 0
OCCLUDED = 1
MISMATCH = 2


def lr_check(disp_left: Any, disp_right: Any, *, max_diff: float = 1.0, classify: bool = False):
    """Left-right consistency check (module docstring).

    Parameters
    ----------
    disp_left : (H, W) numeric array
        Left disparities, NaN = invalid.
    disp_right : (H, W) numeric array
        Right-view disparities of the same size (right pixel ``(r, x)`` matches left ``(r, x + dR)``), NaN =
        invalid.
    max_diff : float, default 1
        Largest accepted difference in pixels (>= 0).
    classify : bool, default False
        Also label the invalid pixels as occluded or mismatched.

    Returns
    -------
    disparity : (H, W) float32
        ``disp_left`` with NaN where the check fails.
    labels : (H, W) uint8
        Only with ``classify=True``: ``VALID`` (0), ``OCCLUDED`` (1), ``MISMATCH`` (2).

    Raises
    ------
    InputError
        For maps of another shape, inf values or a negative ``max_diff``.

    Examples
    --------
    >>> import numpy as np
    >>> dl = np.array([[1.0, 1.0, 1.0, 3.0, 0.0]], np.float32)
    >>> dr = np.array([[0.0, 1.0, 5.0, 0.0, 0.0]], np.float32)
    >>> lr_check(dl, dr)   # pixel 0 matches outside the image; pixel 3 matches right pixel 0 (|3 - 0| > 1)
    array([[nan,  1.,  1., nan,  0.]], dtype=float32)
    """
    dl = as_disparity(disp_left, "disp_left")
    dr = as_disparity(disp_right, "disp_right", shape=dl.shape)
    md = check_float(max_diff, "max_diff", minimum=0.0)
    classify = bool(classify)
    w = dl.shape[1]
    qlo_off, qhi_off = 0, 0
    tol = min(md, 0.5)
    if classify:
        fin = dr[~np.isnan(dr)]
        if fin.size:
            # d = c - q must lie in [min(dR) - tol, max(dR) + tol] to be consistent
            qlo_off = int(np.floor(float(fin.min()) - tol))
            qhi_off = int(np.ceil(float(fin.max()) + tol))
            qlo_off = max(min(qlo_off, w), -w)
            qhi_off = max(min(qhi_off, w), -w)
        else:
            qlo_off, qhi_off = w, -w  # empty range: everything occluded
    from .._parallel import row_threads
    from ._lrcheck_nb import _lr_check

    out = np.empty(dl.shape, np.float32)
    cls = np.empty(dl.shape, np.uint8)
    row_threads(_lr_check, dl.shape[0], dl, dr, np.float32(md), classify, np.float32(tol), qlo_off, qhi_off, out, cls)
    if classify:
        return out, cls
    return out
