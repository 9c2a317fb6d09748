"""Sparse feature matches between two images (OpenCV SIFT + Lowe's ratio test), and the vertical
disparity they show: the measure of how well a pair is rectified.

SIFT: D. G. Lowe, "Distinctive image features from scale-invariant keypoints", IJCV 60(2), 2004; the
ratio test (nearest / second-nearest descriptor distance < 0.75) is from the same paper (Section 7.1).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_gray, as_image, check_float, check_int

__all__ = ["match_features", "vertical_disparity"]


def _u8(img, name):
    g = as_gray(as_image(img, name))
    top = float(g.max()) if g.size else 0.0
    if top > 255.0:  # data of another scale (e.g. raw 16-bit counts): SIFT wants 8 bits
        g = g * np.float32(255.0 / top)
    return np.clip(np.rint(g), 0, 255).astype(np.uint8)


def match_features(left, right, *, ratio: float = 0.75, max_features: int = 6000, mask_left=None,
                   mask_right=None) -> tuple[np.ndarray, np.ndarray]:
    """SIFT keypoints matched from ``left`` to ``right`` with the ratio test and a mutual check.

    Parameters
    ----------
    left, right : numpy.ndarray
        ``(H, W)`` or ``(H, W, 3)`` images, values in [0, 255].
    ratio : float
        Lowe's ratio (0 < ratio < 1): a match is kept when its descriptor distance is below ``ratio`` times
        that of the second-best candidate.
    max_features : int
        Keypoints detected per image (the strongest).
    mask_left, mask_right : numpy.ndarray, optional
        ``(H, W)`` bool: detect only where True.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``(pts_left (N, 2), pts_right (N, 2))`` float64 pixel positions ``(u, v)``.
    """
    import cv2

    ratio = check_float(ratio, "ratio", minimum=0.0, maximum=1.0, strict_min=True)
    n = check_int(max_features, "max_features", minimum=8)
    a, b = _u8(left, "left image"), _u8(right, "right image")
    sift = cv2.SIFT_create(nfeatures=n)
    ma = None if mask_left is None else np.asarray(mask_left, dtype=np.uint8) * 255
    mb = None if mask_right is None else np.asarray(mask_right, dtype=np.uint8) * 255
    ka, da = sift.detectAndCompute(a, ma)
    kb, db = sift.detectAndCompute(b, mb)
    empty = (np.zeros((0, 2)), np.zeros((0, 2)))
    if da is None or db is None or len(ka) < 2 or len(kb) < 2:
        return empty
    bf = cv2.BFMatcher(cv2.NORM_L2)
    fwd = bf.knnMatch(da, db, k=2)
    back = {m[0].queryIdx: m[0].trainIdx for m in bf.knnMatch(db, da, k=1) if m}
    pa, pb = [], []
    for m in fwd:
        if len(m) < 2:
            continue
        best, second = m
        if best.distance < ratio * second.distance and back.get(best.trainIdx) == best.queryIdx:
            pa.append(ka[best.queryIdx].pt)
            pb.append(kb[best.trainIdx].pt)
    if not pa:
        return empty
    return np.asarray(pa, dtype=np.float64), np.asarray(pb, dtype=np.float64)


def vertical_disparity(left, right, *, max_disparity: float | None = None, max_dy: float = 4.0,
                       pts=None) -> dict:
    """Vertical disparity ``v_left - v_right`` of feature matches on a (nominally) rectified pair.

    Parameters
    ----------
    left, right : numpy.ndarray
        The rectified pair.
    max_disparity : float, optional
        Matches with horizontal disparity outside ``[-2, max_disparity]`` are dropped (default: the width).
    max_dy : float
        Matches with ``|dy|`` above this are treated as mismatches and dropped.
    pts : (numpy.ndarray, numpy.ndarray), optional
        Precomputed matches (skips :func:`match_features`).

    Returns
    -------
    dict
        ``median_abs`` (median ``|dy|``, pixels; NaN without matches), ``mean``, ``count``, and the arrays
        ``pts_left``, ``pts_right``, ``dy`` of the matches kept.
    """
    pl, pr = match_features(left, right) if pts is None else pts
    w = as_image(left).shape[1]
    md = float(w) if max_disparity is None else float(max_disparity)
    if len(pl):
        d = pl[:, 0] - pr[:, 0]
        dy = pl[:, 1] - pr[:, 1]
        keep = (d >= -2) & (d <= md) & (np.abs(dy) <= max_dy)
        pl, pr, dy = pl[keep], pr[keep], dy[keep]
    else:
        dy = np.zeros(0)
    return {"median_abs": float(np.median(np.abs(dy))) if dy.size else float("nan"),
            "mean": float(dy.mean()) if dy.size else float("nan"), "count": int(dy.size),
            "pts_left": pl, "pts_right": pr, "dy": dy}
