"""Evaluation regions derived from the ground truth, for datasets that ship no masks.

- Occlusion (left view): with a right ground truth, a left pixel is occluded when its match ``c - d`` falls
  outside the right image or the right ground truth there disagrees by more than ``tol`` px (left-right
  consistency of the two ground truths). Where the right ground truth is unknown (or absent altogether) the
  forward-warp test decides: the pixel is occluded when some pixel further right in the same row (larger disparity)
  lands left of its match ``c - d`` in the right view, i.e. it is hidden by a larger disparity (the ordering
  argument of Scharstein & Szeliski, IJCV 2002).
- Discontinuity (Middlebury v2 "disc", Scharstein & Szeliski 2002, section 5.1): pixels whose 4-neighbour
  ground-truth disparity jumps by more than ``gap`` px (2 px), together with the edges of the occluded
  regions, dilated with a ``width`` x ``width`` square (9), restricted to the non-occluded pixels. On the v2
  evaluation package, derived entirely from ``groundtruth.png`` (forward-warp occlusion), this matches the
  published ``disc.png`` masks with an intersection-over-union of 0.83 (Teddy), 0.88 (Tsukuba), 0.79 (Venus);
  0.87-0.89 with the published occlusions; 0.75-0.83 without the occlusion edges.

All operate on float ground truths with NaN = unknown; pixels of unknown ground truth are never in a region.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def _gt(a, name):
    g = np.asarray(a, dtype=np.float64)
    if g.ndim != 2:
        raise InputError(f"{name} must be a 2-D disparity map, got shape {g.shape}")
    return np.where(np.isfinite(g), g, np.nan)


def occlusion_forward_warp(gt_left: np.ndarray) -> np.ndarray:
    """Left pixels hidden in the right view by a larger disparity, or whose match leaves the image.

    Pixel ``c`` (disparity ``d``) is occluded when ``min over c2 > c of (c2 - d2) < c - d`` or ``c - d < 0``. A
    tie (both land on the same column) counts as visible, so that 1 px steps of an integer ground truth are not
    occlusions; this agrees best with the v2 masks (99.4 % on Tsukuba, strict vs 99.2 % with ties).

    Parameters
    ----------
    gt_left : (H, W) float array
        Left ground truth in pixels; NaN / inf = unknown.

    Returns
    -------
    (H, W) bool
        True where occluded; unknown ground truth neither occludes nor is occluded (False).
    """
    g = _gt(gt_left, "left ground truth")
    h, w = g.shape
    cols = np.arange(w, dtype=np.float64)[None, :]
    x = cols - g  # match column in the right view; NaN where unknown
    xv = np.where(np.isnan(x), np.inf, x)
    # suffix minimum over c2 > c
    suf = np.minimum.accumulate(xv[:, ::-1], axis=1)[:, ::-1]
    after = np.full_like(xv, np.inf)
    after[:, :-1] = suf[:, 1:]
    known = np.isfinite(g)
    return known & ((after < xv) | (xv < 0))


def occlusion_lr(gt_left: np.ndarray, gt_right: np.ndarray | None = None, *, tol: float = 1.0) -> np.ndarray:
    """Occluded left pixels from the left-right consistency of the ground truths (see module docstring).

    Parameters
    ----------
    gt_left : (H, W) float array
        Left ground truth in pixels; NaN / inf = unknown.
    gt_right : (H, W) float array, optional
        Right ground truth; without it this is :func:`occlusion_forward_warp`.
    tol : float, default 1
        Largest disagreement in pixels of a consistent pair.

    Returns
    -------
    (H, W) bool
        True where occluded (False where the left ground truth is unknown).

    Raises
    ------
    InputError
        For maps that are not 2-D or of different shapes.
    """
    g = _gt(gt_left, "left ground truth")
    fw = occlusion_forward_warp(g)
    if gt_right is None:
        return fw
    gr = _gt(gt_right, "right ground truth")
    if gr.shape != g.shape:
        raise InputError(f"right ground truth must have the left one's shape {g.shape}, got {gr.shape}")
    h, w = g.shape
    known = np.isfinite(g)
    xr = np.rint(np.arange(w)[None, :] - np.where(known, g, 0)).astype(np.int64)
    inside = known & (xr >= 0) & (xr < w)
    rows = np.broadcast_to(np.arange(h)[:, None], (h, w))
    dr = np.full(g.shape, np.nan)
    dr[inside] = gr[rows[inside], xr[inside]]
    right_known = inside & np.isfinite(dr)
    occ = known & ~inside
    occ |= right_known & (np.abs(np.where(right_known, dr, 0) - np.where(known, g, 0)) > tol)
    occ |= inside & ~right_known & fw
    return occ


def discontinuities(gt: np.ndarray, *, gap: float = 2.0, width: int = 9,
                    occluded: np.ndarray | None = None) -> np.ndarray:
    """Pixels near a ground-truth discontinuity (Middlebury v2 "disc" rule, module docstring).

    Parameters
    ----------
    gt : (H, W) float array
        Ground truth in pixels; NaN = unknown.
    gap : float, default 2
        A jump between 4-neighbours (both known) larger than this many pixels is a discontinuity.
    width : int, default 9
        Odd side of the square the jumps are dilated with (1 = no dilation).
    occluded : (H, W) bool array, optional
        Occluded pixels; visible pixels bordering them count as discontinuities too.

    Returns
    -------
    (H, W) bool
        Restricted to known ground truth (the caller intersects with ``nonocc`` for the v2 region).

    Raises
    ------
    InputError
        For a bad width or an ``occluded`` mask of another shape.
    """
    import cv2

    g = _gt(gt, "ground truth")
    if width < 1 or width % 2 == 0:
        raise InputError(f"discontinuity width must be a positive odd number of pixels, got {width}")
    jump = np.zeros(g.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        dx = np.abs(np.diff(g, axis=1)) > gap  # NaN compares False
        dy = np.abs(np.diff(g, axis=0)) > gap
    jump[:, :-1] |= dx
    jump[:, 1:] |= dx
    jump[:-1, :] |= dy
    jump[1:, :] |= dy
    if occluded is not None:
        occ = np.asarray(occluded, dtype=bool)
        if occ.shape != g.shape:
            raise InputError(f"occluded must have the ground truth's shape {g.shape}, got {occ.shape}")
        edge = cv2.dilate(occ.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        jump |= edge & ~occ & np.isfinite(g)
    if width > 1:
        k = np.ones((width, width), np.uint8)
        jump = cv2.dilate(jump.astype(np.uint8), k) > 0
    return jump & np.isfinite(g)


def derive_masks(gt_left: np.ndarray, gt_right: np.ndarray | None = None, *, tol: float = 1.0,
                 gap: float = 2.0, width: int = 9, disc: bool = True) -> dict[str, np.ndarray]:
    """Evaluation regions from the ground truth alone.

    Parameters
    ----------
    gt_left : (H, W) float array
        Left ground truth in pixels; NaN / inf = unknown.
    gt_right : (H, W) float array, optional
        Right ground truth (left-right occlusion test; else the forward warp).
    tol, gap, width
        As for :func:`occlusion_lr` and :func:`discontinuities`.
    disc : bool, default True
        Also derive the ``disc`` region.

    Returns
    -------
    dict
        ``nonocc`` (known and not occluded), ``all`` (known) and ``disc`` (within ``nonocc``) -> (H, W) bool.
    """
    g = _gt(gt_left, "left ground truth")
    known = np.isfinite(g)
    occ = occlusion_lr(g, gt_right, tol=tol)
    out = {"nonocc": known & ~occ, "all": known}
    if disc:
        out["disc"] = discontinuities(g, gap=gap, width=width, occluded=occ) & out["nonocc"]
    return out
