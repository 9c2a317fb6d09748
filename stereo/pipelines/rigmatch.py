"""``match_rig()``: :func:`stereo.pipelines.match.match` on a pair that needs preparing first: rectified with
a rig, its residual vertical disparity corrected, restricted to a mask or a region of interest.

Steps: rectify once (:func:`stereo.geometry.rectify.rectify_rig`; an already rectified rig such as a
Middlebury ``calib.txt`` or KITTI ``P2``/``P3`` is used as it is), refine the rows
(:func:`stereo.geometry.rectify.refine_rows`), crop to the bounding box of the mask / ROI (plus the
disparity range to its left, so that every match stays inside the crop), match, paste back and set the
pixels outside the mask and outside the original left image to NaN. The disparity is in the rectified
left frame; ``MatchResult.depth(frame="original")`` resamples it once onto the original left image.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import check_int, check_pair
from ..errors import InputError


def _load(img):
    if isinstance(img, (str, Path)):
        from ..io.images import read_image

        return read_image(img)
    return img


def roi_mask(roi, size: tuple[int, int]) -> np.ndarray:
    """The mask of a rectangle.

    Parameters
    ----------
    roi : (int, int, int, int)
        ``(x, y, width, height)`` in pixels.
    size : (int, int)
        ``(width, height)`` of the image.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` bool; an :class:`~stereo.errors.InputError` for an empty rectangle or one that is not wholly
        inside the image.
    """
    try:
        x, y, w, h = (check_int(v, "roi") for v in roi)
    except TypeError:
        raise InputError(f"roi must be (x, y, width, height), got {roi!r}") from None
    W, H = size
    if w < 1 or h < 1:
        raise InputError(f"roi width and height must be positive, got {w}x{h}")
    if x < 0 or y < 0 or x + w > W or y + h > H:
        raise InputError(f"roi ({x}, {y}, {w}, {h}) reaches outside the {W}x{H} image (it needs x, y >= 0, "
                         f"x + width <= {W} and y + height <= {H})")
    m = np.zeros((H, W), bool)
    m[y:y + h, x:x + w] = True
    return m


def match_rig(left, right, *, rig: Any = None, alpha: float = 1.0, refine_rectification: bool | None = None,
              mask: Any = None, roi: Any = None, ndisp: int | None = None, min_disp: int | None = None,
              calib: Any = None, progress=None, **kwargs):
    """Rectify (with ``rig``), refine the rows, restrict to ``mask`` / ``roi``, then match.

    Parameters
    ----------
    left, right : numpy.ndarray or path
        The original pair.
    rig : Rig or path, optional
        Calibrated rig (:func:`stereo.io.rig.read_rig` formats).
    alpha : float
        Rectification's free scaling (1: every original pixel kept).
    refine_rectification : bool, optional
        Correct the residual vertical disparity from feature matches. Default: on with a rig.
    mask : numpy.ndarray, optional
        ``(H, W)`` bool on the original left image: pixels outside are not matched (the pair is cropped to
        the mask's bounding box) and invalid in the output.
    roi : (int, int, int, int), optional
        ``(x, y, width, height)`` on the original left image; the same as a rectangular mask.
    ndisp, min_disp, calib, progress, **kwargs
        As for :func:`stereo.pipelines.match.match` (applied to the prepared pair).

    Returns
    -------
    MatchResult
        Full-size (rectified) maps; ``rig``, ``rectification``, ``original_left``, ``report`` set.
    """
    from ..geometry.rectify import identity_rectification, rectify_rig, refine_rows
    from .match import MatchResult, match

    t_all = time.perf_counter()
    timings: dict[str, float] = {}
    L, R = check_pair(_load(left), _load(right))
    h, w = L.shape[:2]
    if isinstance(rig, (str, Path)):
        from ..io.rig import read_rig

        rig = read_rig(rig, image_size=(w, h))
    if isinstance(calib, (str, Path)):
        from ..io.calib import read_calib

        calib = read_calib(calib)
    if calib is not None:
        cw, ch = getattr(calib, "width", None), getattr(calib, "height", None)
        if cw and ch and (int(cw), int(ch)) != (w, h):
            raise InputError(f"calib.txt is for {int(cw)}x{int(ch)} images, but the images are {w}x{h}")
        if ndisp is None and getattr(calib, "ndisp", None):
            ndisp = int(calib.ndisp)  # the inner match sees a crop: it gets the range, not the calib
    report: dict[str, Any] = {}
    t0 = time.perf_counter()
    rc = None
    rect_rig = None
    if rig is not None:
        rig.check_size(w, h)
        if rig.is_rectified():
            rect_rig = rig if rig.Q is not None else _with_q(rig)
            report["rectification"] = "none (the rig is rectified)"
            if ndisp is None and rig.extra.get("ndisp"):
                ndisp = int(rig.extra["ndisp"])
        else:
            rc = rectify_rig(rig, alpha=alpha)
            rect_rig = rc.rig
            report["rectification"] = f"calibrated, {rc.size[0]}x{rc.size[1]}"
    do_refine = (rig is not None) if refine_rectification is None else bool(refine_rectification)
    if do_refine:
        if rc is None:
            rc = identity_rectification((w, h))
            rc.rig = rect_rig
        report["row_correction"] = refine_rows(rc, L, R)
    timings["rectify"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if rc is not None:
        a, b = rc.apply(L, R)
        valid_l, _ = rc.valid_masks()
    else:
        a, b, valid_l = L, R, np.ones((h, w), bool)
    region = None
    if mask is not None:
        m = np.asarray(mask)
        if m.shape != (h, w):
            raise InputError(f"mask must have the left image's shape {(h, w)}, got {m.shape}")
        region = m.astype(bool)
    if roi is not None:
        r = roi_mask(roi, (w, h))
        region = r if region is None else region & r
    if region is not None and not region.any():
        raise InputError("the mask selects no pixel")
    if region is not None and rc is not None and rc.method != "identity":
        import cv2

        mx, my = rc.map1
        region = cv2.remap(region.astype(np.uint8), mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                           borderValue=0).astype(bool)
    keep = valid_l if region is None else (valid_l & region)
    timings["remap"] = time.perf_counter() - t0
    H2, W2 = a.shape[:2]
    if ndisp is None:
        from ._range import estimate_disparity_range

        t0 = time.perf_counter()
        est_min, ndisp = estimate_disparity_range(a, b)
        min_disp = est_min if min_disp is None else min_disp
        timings["range"] = time.perf_counter() - t0
    min_disp = 0 if min_disp is None else min_disp
    rows, cols = np.nonzero(keep.any(axis=1))[0], np.nonzero(keep.any(axis=0))[0]
    if rows.size == 0:
        raise InputError("no pixel of the left image is left to match")
    y0, y1 = int(rows[0]), int(rows[-1]) + 1
    x1 = int(cols[-1]) + 1
    x0 = max(0, int(cols[0]) - int(min_disp) - int(ndisp))
    crop = (slice(y0, y1), slice(x0, x1))
    full = (y0, y1, x0, x1) == (0, H2, 0, W2)
    ac, bc = (a, b) if full else (np.ascontiguousarray(a[crop]), np.ascontiguousarray(b[crop]))
    nd = min(int(ndisp), ac.shape[1] - int(min_disp)) if ac.shape[1] > int(min_disp) else int(ndisp)
    res = match(ac, bc, ndisp=nd, min_disp=min_disp, progress=progress, **kwargs)
    disp = np.full((H2, W2), np.nan, np.float32)
    disp[crop] = res.disparity
    disp[~keep] = np.nan
    conf = None
    meas = None
    if res.confidence is not None:
        conf = np.full((H2, W2), np.nan, np.float32)
        conf[crop] = res.confidence
        conf[~np.isfinite(disp)] = np.nan
        meas = {}
        for k, v in res.confidence_measures.items():
            full_m = np.full((H2, W2), np.nan, np.float32)
            full_m[crop] = v
            full_m[~np.isfinite(disp)] = np.nan
            meas[k] = full_m
        meas["combined"] = conf
    t = dict(res.timings)
    t.update(timings)
    t["total"] = time.perf_counter() - t_all
    opts = dict(res.options)
    opts.update(rig=rig is not None, alpha=alpha, refine_rectification=do_refine, mask=mask is not None,
                roi=None if roi is None else tuple(int(v) for v in roi), crop=(x0, y0, x1 - x0, y1 - y0))
    return MatchResult(disparity=disp, min_disp=res.min_disp, ndisp=res.ndisp, options=opts, timings=t, calib=calib,
                       left=a, confidence=conf, confidence_measures=meas, rig=rect_rig,
                       rectification=rc if (rc is not None and rc.method != "identity") else None,
                       original_left=L, report=report)


def _with_q(rig):
    from dataclasses import replace

    return replace(rig, Q=rig.disparity_to_depth_matrix())
