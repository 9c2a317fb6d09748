"""OpenCV peers, one call each, in the toolkit's conventions (float32 disparity, NaN = invalid).

They are the reference every accuracy and speed figure is compared with (bench/, ``stereo eval
--compare``). All run on the gray (BT.601 luma) image rounded to uint8, so that OpenCV's penalties mean
what they say for one channel.

- :func:`opencv_sgbm`: ``cv2.StereoSGBM`` (Hirschmüller, "Stereo processing by semiglobal matching and mutual
  information", PAMI 2008; OpenCV's block-matching variant with Birchfield-Tomasi costs) with exactly
  ``mode=MODE_HH`` (full 8 paths), ``blockSize=5``, ``P1=8*25``, ``P2=32*25`` (8/32 x channels x
  blockSize^2 with one channel), ``uniquenessRatio=10``, ``speckleWindowSize=100``, ``speckleRange=2``,
  ``disp12MaxDiff=1``, ``preFilterCap=63``.
- :func:`opencv_sgbm3way`: the same ``cv2.StereoSGBM`` with the same parameters in ``mode=MODE_SGBM_3WAY``
  (OpenCV's fastest SGM mode: costs aggregated along fewer directions in one pass per row band); a user
  who wants speed from OpenCV picks this one, so it is the speed peer.
- :func:`opencv_bm`: ``cv2.StereoBM`` (Konolige's block matcher) with ``blockSize=9``, X-Sobel pre-filter
  (``preFilterCap=31``), ``textureThreshold=10``, ``uniquenessRatio=15``, ``speckleWindowSize=100``,
  ``speckleRange=2``, ``disp12MaxDiff=1``.

``numDisparities`` is ``ndisp`` rounded up to a multiple of 16 (OpenCV's requirement); the fixed-point
output is divided by 16; pixels OpenCV marks invalid (value ``(minDisparity - 1) * 16``) become NaN.
``fill=True`` makes the map dense with :func:`stereo.refine.fill_holes` (``mode="background"``), the same
filling our ``match(..., fill=True)`` uses, so dense comparisons are like for like.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .._validate import as_gray, check_disparity_range, check_pair
from ..errors import InputError

SGBM_PARAMS = dict(blockSize=5, P1=8 * 25, P2=32 * 25, disp12MaxDiff=1, preFilterCap=63, uniquenessRatio=10,
                   speckleWindowSize=100, speckleRange=2)
BM_PARAMS = dict(blockSize=9, preFilterCap=31, textureThreshold=10, uniquenessRatio=15, speckleWindowSize=100,
                 speckleRange=2, disp12MaxDiff=1)


def _prepare(left, right, ndisp, min_disp):
    lf, rt = check_pair(left, right)
    h, w = lf.shape[:2]
    md, nd = check_disparity_range(min_disp, ndisp, w)
    num = int(-(-nd // 16) * 16)
    if md + num >= w:
        raise InputError(f"ndisp rounded up to a multiple of 16 ({num}) plus min_disp ({md}) must be less than "
                         f"the image width {w} for OpenCV's matchers, got ndisp={nd}")
    g_l = np.clip(np.rint(as_gray(lf)), 0, 255).astype(np.uint8)
    g_r = np.clip(np.rint(as_gray(rt)), 0, 255).astype(np.uint8)
    return g_l, g_r, md, num


def _finish(raw: np.ndarray, md: int, fill: bool) -> np.ndarray:
    disp = raw.astype(np.float32) / np.float32(16.0)
    disp[raw < md * 16] = np.nan  # OpenCV's invalid value is (minDisparity - 1) * 16
    if fill:
        from ..refine import fill_holes

        if np.isfinite(disp).any():
            disp = fill_holes(disp, mode="background")
    return np.ascontiguousarray(disp, dtype=np.float32)


def opencv_sgbm(left: Any, right: Any, *, ndisp: int, min_disp: int = 0, fill: bool = False) -> np.ndarray:
    """Disparity of a rectified pair by OpenCV StereoSGBM, MODE_HH, with the parameters of the module docstring.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair in [0, 255] (matched as 8-bit luma).
    ndisp : int
        Disparities searched; rounded up to a multiple of 16 for OpenCV (``min_disp`` plus that must stay
        below the width).
    min_disp : int, default 0
        Smallest disparity.
    fill : bool, default False
        Make the map dense with :func:`stereo.refine.fill_holes` (``mode="background"``).

    Returns
    -------
    (H, W) float32
        Disparity in pixels (OpenCV's 1/16 steps), NaN = invalid (none with ``fill`` when any pixel is valid).

    Raises
    ------
    InputError
        For a bad pair or range.
    """
    import cv2

    return _sgbm(left, right, ndisp, min_disp, fill, cv2.STEREO_SGBM_MODE_HH)


def opencv_sgbm3way(left: Any, right: Any, *, ndisp: int, min_disp: int = 0, fill: bool = False) -> np.ndarray:
    """Disparity of a rectified pair by OpenCV StereoSGBM, MODE_SGBM_3WAY, with the parameters of :func:`opencv_sgbm`.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair in [0, 255] (matched as 8-bit luma).
    ndisp : int
        Disparities searched; rounded up to a multiple of 16 for OpenCV (``min_disp`` plus that must stay
        below the width).
    min_disp : int, default 0
        Smallest disparity.
    fill : bool, default False
        Make the map dense with :func:`stereo.refine.fill_holes` (``mode="background"``).

    Returns
    -------
    (H, W) float32
        Disparity in pixels (OpenCV's 1/16 steps), NaN = invalid (none with ``fill`` when any pixel is valid).

    Raises
    ------
    InputError
        For a bad pair or range.
    """
    import cv2

    return _sgbm(left, right, ndisp, min_disp, fill, cv2.STEREO_SGBM_MODE_SGBM_3WAY)


def _sgbm(left, right, ndisp, min_disp, fill, mode):
    import cv2

    g_l, g_r, md, num = _prepare(left, right, ndisp, min_disp)
    sgbm = cv2.StereoSGBM_create(minDisparity=md, numDisparities=num, mode=mode, **SGBM_PARAMS)
    return _finish(sgbm.compute(g_l, g_r), md, fill)


def opencv_bm(left: Any, right: Any, *, ndisp: int, min_disp: int = 0, fill: bool = False) -> np.ndarray:
    """Disparity of a rectified pair by OpenCV StereoBM with the parameters of the module docstring.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair in [0, 255] (matched as 8-bit luma), at least 9x9 pixels.
    ndisp : int
        Disparities searched; rounded up to a multiple of 16 for OpenCV.
    min_disp : int, default 0
        Smallest disparity.
    fill : bool, default False
        Make the map dense with :func:`stereo.refine.fill_holes`.

    Returns
    -------
    (H, W) float32
        Disparity in pixels, NaN = invalid.

    Raises
    ------
    InputError
        For a bad pair or range, or images smaller than the block.
    """
    import cv2

    g_l, g_r, md, num = _prepare(left, right, ndisp, min_disp)
    bs = BM_PARAMS["blockSize"]
    if min(g_l.shape) < bs:
        raise InputError(f"images must be at least {bs}x{bs} pixels for StereoBM, got {g_l.shape[1]}x{g_l.shape[0]}")
    bm = cv2.StereoBM_create(numDisparities=num, blockSize=bs)
    bm.setMinDisparity(md)
    bm.setPreFilterType(cv2.STEREO_BM_PREFILTER_XSOBEL)
    bm.setPreFilterCap(BM_PARAMS["preFilterCap"])
    bm.setTextureThreshold(BM_PARAMS["textureThreshold"])
    bm.setUniquenessRatio(BM_PARAMS["uniquenessRatio"])
    bm.setSpeckleWindowSize(BM_PARAMS["speckleWindowSize"])
    bm.setSpeckleRange(BM_PARAMS["speckleRange"])
    bm.setDisp12MaxDiff(BM_PARAMS["disp12MaxDiff"])
    return _finish(bm.compute(g_l, g_r), md, fill)


#: name -> function(left, right, *, ndisp, min_disp=0, fill=False) -> float32 disparity
BASELINES: dict[str, Callable[..., np.ndarray]] = {"opencv-sgbm": opencv_sgbm, "opencv-sgbm3way": opencv_sgbm3way,
                                                   "opencv-bm": opencv_bm}


def get_method(name: str, *, fill: bool = False, **options) -> Callable[..., np.ndarray]:
    """A matcher for :func:`stereo.evaluate.evaluate_dataset`.

    Parameters
    ----------
    name : str
        An OpenCV baseline (:data:`BASELINES`: ``opencv-sgbm``, ``opencv-sgbm3way``, ``opencv-bm``) or one of our presets
        (``stereo.pipelines.match.PRESETS``: ``fast``, ``default``, ``quality`` ...); case-insensitive.
    fill : bool, default False
        Dense output (background hole filling, the same for every method).
    **options
        Keywords of :func:`stereo.pipelines.match.match` (``cost=``, ``optimizer=``, ...); presets only.

    Returns
    -------
    callable
        ``f(left, right, *, ndisp, min_disp=0) -> (H, W) float32 disparity`` (NaN = invalid), named
        ``name.lower()``.

    Raises
    ------
    InputError
        For an unknown name (listing the valid ones), options given to a baseline, or options
        :func:`stereo.pipelines.match.match` refuses whatever the images (checked here by its
        :func:`~stereo.pipelines.match.plan_options`, so that a dataset run refuses them before any scene).
    """
    if not isinstance(name, str):
        raise InputError(f"method name must be a string, got {name!r}")
    key = name.lower()
    if key in BASELINES:
        if options:
            raise InputError(f"method {name!r} takes no options, got {', '.join(sorted(options))}")
        fn = BASELINES[key]

        def run_baseline(left, right, *, ndisp, min_disp=0):
            return fn(left, right, ndisp=ndisp, min_disp=min_disp, fill=fill)

        run_baseline.__name__ = key
        return run_baseline
    import inspect

    from .match import _EXTRA_DEFAULTS, PRESETS, match, plan_options

    if key not in PRESETS:
        valid = ", ".join(sorted(set(PRESETS) | set(BASELINES)))
        raise InputError(f"unknown method {name!r}; valid names: {valid}")
    # the settings match refuses whatever the images, before any scene (its run options, such as tile=, are
    # checked when it runs)
    run_only = set(inspect.signature(match).parameters) - set(PRESETS[key]) - set(_EXTRA_DEFAULTS)
    plan_options(key, fill=fill, **{k: v for k, v in options.items() if k not in run_only})

    def run_preset(left, right, *, ndisp, min_disp=0):
        return match(left, right, ndisp=ndisp, min_disp=min_disp, preset=key, fill=fill, **options).disparity

    run_preset.__name__ = key
    return run_preset
