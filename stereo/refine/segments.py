"""Segment planes: disparities for invalid pixels from robust planes fitted per colour segment.

A weakly textured surface (a bare wall, a lampshade) fails the left-right check over large regions, and
the few pixels of it that pass are noisy. Filling along rows from the nearest valid pixels then extrapolates
whatever lies at the region's border. Segment-based stereo (Tao, Sawhney & Kumar, "A global matching
framework for stereo computation", ICCV 2001; Klaus, Sormann & Karner, "Segment-based stereo matching using
belief propagation and a self-adapting dissimilarity measure", ICPR 2006) assumes instead that a region of
homogeneous colour is one plane in disparity space:

1. the image is cut into segments of homogeneous colour with the graph-based method of Felzenszwalb &
   Huttenlocher ("Efficient graph-based image segmentation", IJCV 59(2), 2004; scikit-image's
   ``felzenszwalb``), on a reduced copy for images above :data:`MAX_SEGMENT_PIXELS`;
2. in each segment a plane ``d = a x + b y + c`` is fitted to the valid disparities by RANSAC (Fischler &
   Bolles, CACM 24(6), 1981: random triples, inliers within ``threshold`` pixels) and refitted by least
   squares on its inliers;
3. a segment's plane is accepted when it explains at least ``min_inliers`` of the segment's valid pixels
   (and the segment has ``min_valid`` of them); its invalid pixels then take the plane's disparity.

Pixels of other segments are left to the caller's fill. Random triples are drawn from a hash of (seed,
segment, draw), so results do not depend on the number of threads.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import check_float, check_int
from ..errors import InputError
from ._checks import as_disparity

#: images with more pixels are segmented on a copy reduced by an integer factor to at most this many
MAX_SEGMENT_PIXELS = 1 << 19
#: Felzenszwalb-Huttenlocher parameters: the scale of the merging threshold ``k`` (intensities in [0, 1]),
#: the Gaussian pre-smoothing and the smallest segment (pixels at full size)
SEGMENT_SCALE = 100.0
SEGMENT_SIGMA = 0.8
SEGMENT_MIN_SIZE = 50
#: RANSAC inlier distance (pixels of disparity), share of a segment's valid pixels its plane must explain, and
#: the valid pixels a fit needs. The distance is the one of 0.5, 0.75 and 1 px with which no dataset of
#: ``bench/bench_patchmatch.py`` (Middlebury v2, 2005/2006, MiddEval3, KITTI) nor v2 scene got worse for
#: ``quality`` and ``patchmatch`` (docs/methods.md)
SEGMENT_THRESHOLD = 0.75
SEGMENT_MIN_INLIERS = 0.5
SEGMENT_MIN_VALID = 20


def _small_labels(image: Any, scale: float, sigma: float, min_size: int) -> np.ndarray:
    """Segment ids ``0 .. S - 1`` of ``image``, on a copy reduced by an integer factor when it has more than
    :data:`MAX_SEGMENT_PIXELS` pixels (full pixel ``(y, x)`` belongs to reduced ``(y * h // H, x * w // W)``)."""
    from skimage.segmentation import felzenszwalb
    from skimage.transform import resize

    img = np.asarray(image, np.float32)
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3)):
        raise InputError(f"image must be (H, W) or (H, W, 3), got shape {img.shape}")
    H, W = img.shape[:2]
    f = int(np.ceil(np.sqrt(H * W / MAX_SEGMENT_PIXELS)))
    small = img if f <= 1 else resize(img, (max(1, H // f), max(1, W // f)), order=1, anti_aliasing=True,
                                      preserve_range=True).astype(np.float32)
    lab = felzenszwalb(np.clip(small / 255.0, 0.0, 1.0), scale=scale, sigma=sigma,
                       min_size=max(1, int(min_size) // (f * f)), channel_axis=-1 if small.ndim == 3 else None)
    _, inv = np.unique(lab.ravel(), return_inverse=True)  # dense ids
    return inv.reshape(lab.shape).astype(np.int32)


def _label_at(small: np.ndarray, shape, idx: np.ndarray) -> np.ndarray:
    """The reduced label of the full-size flat pixel indices ``idx`` (``shape`` = full (H, W))."""
    H, W = shape
    h, w = small.shape
    return small[(idx // W) * h // H, (idx % W) * w // W]


def segment_labels(image: Any, *, scale: float = SEGMENT_SCALE, sigma: float = SEGMENT_SIGMA,
                   min_size: int = SEGMENT_MIN_SIZE) -> np.ndarray:
    """Colour segments of ``image`` (Felzenszwalb & Huttenlocher 2004, module docstring), at full size.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array_like
        Intensities in [0, 255].
    scale, sigma, min_size
        Merging threshold scale, Gaussian smoothing (pixels), smallest segment (pixels).

    Returns
    -------
    (H, W) int32
        Segment ids ``0 .. S - 1``.
    """
    small = _small_labels(image, scale, sigma, min_size)
    H, W = np.asarray(image).shape[:2]
    return _label_at(small, (H, W), np.arange(H * W)).reshape(H, W)


def segment_planes(disp: Any, image: Any, *, threshold: float = SEGMENT_THRESHOLD,
                   min_inliers: float = SEGMENT_MIN_INLIERS, min_valid: int = SEGMENT_MIN_VALID,
                   iterations: int = 200, seed: int = 0, labels: np.ndarray | None = None,
                   lo: float | None = None, hi: float | None = None,
                   planes: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Per-pixel disparities of the accepted segment planes at the invalid pixels of ``disp``.

    Parameters
    ----------
    disp : (H, W) array_like
        Disparity in pixels, NaN = invalid (e.g. after the left-right check).
    image : (H, W) or (H, W, 3) array_like
        The image ``disp`` belongs to (intensities in [0, 255]), segmented as by :func:`segment_labels`.
        Above :data:`MAX_SEGMENT_PIXELS` pixels the planes are fitted to the valid pixels of a regular
        subsample (every f-th row and column, f the segmentation's reduction) and evaluated at every invalid
        pixel, so memory stays a few bytes per invalid pixel beyond the outputs.
    threshold : float, default :data:`SEGMENT_THRESHOLD`
        RANSAC inlier distance in pixels of disparity.
    min_inliers : float, default :data:`SEGMENT_MIN_INLIERS`
        Share of a segment's valid pixels its plane must explain to be accepted, in (0, 1].
    min_valid : int, default :data:`SEGMENT_MIN_VALID`
        Valid pixels a segment needs for a fit (at least 3).
    iterations : int, default 200
        RANSAC triples per segment.
    seed : int, default 0
        Seed of the random triples.
    labels : (H, W) int array, optional
        Segment ids ``0 .. S - 1`` to use instead of segmenting ``image`` (no subsampling then).
    lo, hi : float, optional
        Clip the planes' disparities to ``[lo, hi]`` (``abc`` is left as fitted).
    planes : bool, default True
        Also return the planes; False returns None in their place (saves 12 bytes per pixel).

    Returns
    -------
    values : (H, W) float32
        The plane's disparity at each invalid pixel of an accepted segment, NaN elsewhere.
    abc : (H, W, 3) float32 or None
        That plane ``(a, b, c)`` (``d = a * column + b * row + c``) at those pixels, NaN elsewhere.
    """
    from ._segments_nb import fit_segments

    d = as_disparity(disp, "disparity")
    thr = check_float(threshold, "threshold", minimum=0.0, strict_min=True)
    mi = check_float(min_inliers, "min_inliers", minimum=0.0, maximum=1.0, strict_min=True)
    mv = check_int(min_valid, "min_valid", minimum=3)
    its = check_int(iterations, "iterations", minimum=1)
    sd = check_int(seed, "seed", minimum=0)
    img = np.asarray(image)
    if img.shape[:2] != d.shape:
        raise InputError(f"image is {img.shape[1]}x{img.shape[0]} but the disparity map is {d.shape[1]}x{d.shape[0]}")
    H, W = d.shape
    if labels is None:
        small = _small_labels(img, SEGMENT_SCALE, SEGMENT_SIGMA, SEGMENT_MIN_SIZE)
        f = max(1, H // small.shape[0])
    else:
        small = np.asarray(labels)
        if small.shape != d.shape:
            raise InputError(f"labels must be the disparity map's size {d.shape[1]}x{d.shape[0]}")
        if not np.issubdtype(small.dtype, np.integer) or (small.size and small.min() < 0):
            raise InputError("labels must be non-negative integer segment ids")
        f = 1
    # the pixels the planes are fitted to: all (f = 1) or every f-th row and column, as flat indices
    sample = np.arange(H * W) if f == 1 else (np.arange(0, H, f)[:, None] * W + np.arange(0, W, f)[None, :]).ravel()
    lab = _label_at(small, (H, W), sample)
    order = sample[np.argsort(lab, kind="stable")].astype(np.int64)
    S = int(small.max()) + 1 if small.size else 0
    bounds = np.searchsorted(np.sort(lab, kind="stable"), np.arange(S + 1)).astype(np.int64)
    idx = np.flatnonzero(np.isnan(d))  # only the invalid pixels are evaluated
    li = _label_at(small, (H, W), idx)
    need = np.bincount(li, minlength=S) > 0  # segments with an invalid pixel
    fits = np.zeros((S, 4), np.float64)
    fit_segments(order, bounds, need, np.ascontiguousarray(d, np.float32), thr, mv, mi, its, sd, fits)
    values = np.full((H, W), np.nan, np.float32)
    abc = np.full((H, W, 3), np.nan, np.float32) if planes else None
    fv = fits[li]
    keep = fv[:, 3] > 0
    idx, fv = idx[keep], fv[keep]
    v = fv[:, 0] * (idx % W) + fv[:, 1] * (idx // W) + fv[:, 2]
    if lo is not None or hi is not None:
        v = np.clip(v, lo, hi)
    values.ravel()[idx] = v
    if planes:
        abc.reshape(-1, 3)[idx] = fv[:, :3]
    return values, abc
