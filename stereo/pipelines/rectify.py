"""``rectify()``: a rectified pair from an unrectified one, with a rig (calibrated) or without (uncalibrated),
with an optional correction of the residual vertical disparity (:mod:`stereo.geometry.rectify`)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._validate import check_pair
from ..geometry.rectify import Rectification, rectify_rig, rectify_uncalibrated
from ..geometry.rig import Rig


@dataclass
class RectifyResult:
    """Result of :func:`rectify`.

    ``left``/``right`` the rectified images (float32, as the inputs' channels); ``rectification`` the maps
    and the way back to the original left image; ``rig`` the rectified rig with ``Q`` (None when
    uncalibrated); ``report`` what was measured (``method``, ``residual_dy`` and for uncalibrated pairs
    ``inliers``, ``matches``; ``row_correction`` when the rows were refined); ``options`` the settings used;
    ``timings`` seconds per stage and ``"total"``.
    """

    left: np.ndarray
    right: np.ndarray
    rectification: Rectification
    rig: Rig | None
    report: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)


def _load(img):
    if isinstance(img, (str, Path)):
        from ..io.images import read_image

        return read_image(img)
    return img


def _load_rig(rig, size):
    if isinstance(rig, (str, Path)):
        from ..io.rig import read_rig

        return read_rig(rig, image_size=size)
    return rig


def rectify(left, right, *, rig: Rig | str | Path | None = None, alpha: float = 1.0,
            interpolation: str = "linear", refine_rows: bool | None = None, measure: bool = True,
            progress: Callable[[int, int, str], None] | None = None) -> RectifyResult:
    """Rectify a stereo pair.

    Parameters
    ----------
    left, right : numpy.ndarray or path
        The original pair ``(H, W[, 3])`` in [0, 255], or image files.
    rig : Rig or path, optional
        The calibrated rig (a :class:`~stereo.geometry.rig.Rig` or a rig file); without it the pair is
        rectified from feature matches (uncalibrated; no metric depth).
    alpha : float
        Calibrated only: 0 keeps only pixels valid in both views, 1 every original pixel.
    interpolation : {"linear", "cubic", "lanczos", "nearest"}
        Image resampling.
    refine_rows : bool, optional
        Correct the residual vertical disparity (offset + rotation + scale of the right image's rows) measured
        from feature matches on the rectified pair (:func:`stereo.geometry.rectify.refine_rows`). Default
        (None): on for calibrated rectification when enough matches are found.
    measure : bool
        Measure the residual vertical disparity of feature matches after rectification (``report``).
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    RectifyResult
    """
    from ..geometry.rectify import refine_rows as _refine

    t_all = time.perf_counter()
    timings: dict[str, float] = {}
    lf, rt = check_pair(_load(left), _load(right))
    h, w = lf.shape[:2]
    rig = _load_rig(rig, (w, h))
    steps = 3
    if progress:
        progress(0, steps, "rectifying")
    t0 = time.perf_counter()
    if rig is not None:
        rig.check_size(w, h)
        rc = rectify_rig(rig, alpha=alpha)
    else:
        rc = rectify_uncalibrated(lf, rt)
    timings["rectify"] = time.perf_counter() - t0
    if progress:
        progress(1, steps, "refining rows")
    report: dict[str, Any] = {"method": rc.method, "size": rc.size}
    report.update({k: v for k, v in rc.report.items() if k != "F"})
    do_refine = (rig is not None) if refine_rows is None else bool(refine_rows)
    if do_refine:
        t0 = time.perf_counter()
        corr = _refine(rc, lf, rt, interpolation=interpolation)
        report["row_correction"] = corr
        timings["refine_rows"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    a, b = rc.apply(lf, rt, interpolation=interpolation)
    timings["remap"] = time.perf_counter() - t0
    if progress:
        progress(2, steps, "measuring")
    if measure:
        t0 = time.perf_counter()
        from ..geometry.features import vertical_disparity

        vd = vertical_disparity(a, b)
        report["residual_dy"] = vd["median_abs"]
        report["residual_matches"] = vd["count"]
        timings["measure"] = time.perf_counter() - t0
    if progress:
        progress(3, steps, "done")
    timings["total"] = time.perf_counter() - t_all
    return RectifyResult(left=a, right=b, rectification=rc, rig=rc.rig, report=report,
                         options=dict(alpha=alpha, interpolation=interpolation, refine_rows=do_refine,
                                      calibrated=rig is not None), timings=timings)
