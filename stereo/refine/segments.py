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


def segment_labels(image: Any, *, scale: float = SEGMENT_SCALE, sigma: float = SEGMENT_SIGMA,
                   min_size: int = SEGMENT_MIN_SIZE) -> np.ndarray:
    """Colour segments of ``image`` (Felzenszwalb & Huttenlocher 2004, module docstring).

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
    if f > 1:
        yi = np.minimum(np.arange(H) * lab.shape[0] // H, lab.shape[0] - 1)
        xi = np.minimum(np.arange(W) * lab.shape[1] // W, lab.shape[1] - 1)
        lab = lab[yi[:, None], xi[None, :]]
    # ids 0 .. S - 1 in order of first appearance (felzenszwalb's are already dense; resampling may drop some)
    _, inv = np.unique(lab.ravel(), return_inverse=True)
    return inv.reshape(H, W).astype(np.int32)


def segment_planes(disp: Any, image: Any, *, threshold: float = SEGMENT_THRESHOLD,
                   min_inliers: float = SEGMENT_MIN_INLIERS, min_valid: int = SEGMENT_MIN_VALID,
                   iterations: int = 200, seed: int = 0, labels: np.ndarray | None = None,
                   lo: float | None = None, hi: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel disparities of the accepted segment planes at the invalid pixels of ``disp``.

    Parameters
    ----------
    disp : (H, W) array_like
        Disparity in pixels, NaN = invalid (e.g. after the left-right check).
    image : (H, W) or (H, W, 3) array_like
        The image ``disp`` belongs to (intensities in [0, 255]), segmented with :func:`segment_labels`.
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
        Segment ids ``0 .. S - 1`` to use instead of segmenting ``image``.
    lo, hi : float, optional
        Clip the planes' disparities to ``[lo, hi]`` (``abc`` is left as fitted).

    Returns
    -------
    values : (H, W) float32
        The plane's disparity at each invalid pixel of an accepted segment, NaN elsewhere.
    abc : (H, W, 3) float32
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
    lab = segment_labels(img) if labels is None else np.asarray(labels)
    if not np.issubdtype(lab.dtype, np.integer) or (lab.size and lab.min() < 0):
        raise InputError("labels must be non-negative integer segment ids")
    if lab.shape != d.shape:
        raise InputError(f"labels must be the disparity map's size {d.shape[1]}x{d.shape[0]}")
    flat = lab.ravel()
    order = np.argsort(flat, kind="stable").astype(np.int64)
    S = int(flat.max()) + 1 if flat.size else 0
    bounds = np.searchsorted(flat[order], np.arange(S + 1)).astype(np.int64)
    fits = np.zeros((S, 4), np.float64)
    fit_segments(order, bounds, np.ascontiguousarray(d, np.float32), thr, mv, mi, its, sd, fits)
    H, W = d.shape
    values = np.full((H, W), np.nan, np.float32)
    abc = np.full((H, W, 3), np.nan, np.float32)
    idx = np.flatnonzero(np.isnan(d))  # only the invalid pixels are computed (memory: large images)
    f = fits[flat[idx]]
    keep = f[:, 3] > 0
    idx, f = idx[keep], f[keep]
    v = f[:, 0] * (idx % W) + f[:, 1] * (idx // W) + f[:, 2]
    if lo is not None or hi is not None:
        v = np.clip(v, lo, hi)
    values.ravel()[idx] = v
    abc.reshape(-1, 3)[idx] = f[:, :3]
    return values, abc
