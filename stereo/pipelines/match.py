"""``match()``: disparity of a rectified pair, composed from costs -> optimiser -> refinement.

Every stage is a public function of its layer; this module only chooses them (through named presets, each
setting overridable by keyword) and passes the ``(H, W, D)`` cost volume between them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._validate import (as_gray, check_choice, check_disparity_range, check_float, check_int, check_memory,
                         check_pair)
from ..errors import InputError
from ._range import estimate_disparity_range

#: Named presets. Every key is a keyword of :func:`match` and can be overridden there. SGM penalties are
#: derived from the cost range (:func:`stereo.optimize.default_penalties`) unless ``p1``/``p2`` are given.
#:
#: ``fast``     AD + census hybrid (Mei et al. 2011) over a 5x5 census window + 4-path SGM + left-right check
#:              + subpixel + 3x3 median: the quickest setting that still beats OpenCV's StereoBM.
#: ``default``  AD + census hybrid over a 7x9 census window + 4-path SGM with P2 adapted to the image
#:              gradient (Hirschmüller 2008) + left-right check + subpixel + speckle removal + 3x3 median: the
#:              balance of accuracy and speed.
#: ``quality``  ``default`` followed by a weighted median guided by the left image (opencv-contrib ximgproc,
#:              Ma et al. 2013): the most accurate.
#:
#: ``lambda_ad`` is the AD term's scale in the AD + census cost (``rho(c) = 1 - exp(-c / lambda)``). Mei et
#: al. use 10; the presets use 30, which weakens the AD term: on the shared Middlebury 2005/2006, MiddEval3
#: and KITTI scenes (radiometric differences between the views) it lowered the error of ``default`` from
#: 9.0 to 6.5 (bad-1), 13.2 to 11.2 (bad-2), 7.1 / 9.7 to 4.9 / 7.8 (D1), at a small cost on the clean
#: Middlebury v2 images (where 10 is best: pass ``lambda_ad=10`` there).
#:
#: ``paths=4`` (horizontal and vertical paths) rather than 8: with the same penalty rule it was the more
#: accurate on three of the four shared benchmarks (``default``, dense: Middlebury v2 bad-1 average of nine
#: cells 7.28 against 8.31 with 8 paths, MiddEval3 bad-2 11.02 / 11.21, KITTI D1 5.34 / 5.84; Middlebury
#: 2005/2006 bad-1 6.76 / 6.52) and it is twice as fast. ``max_cost=31`` quantises the AD + census cost to
#: 5 bits, which lets 4-path SGM run in 8-bit arithmetic (1.4x faster); accuracy moved by at most 0.1 point
#: on those benchmarks.
#: ``local``    a purely local method: 7x9 census filtered by a guided filter (Hosni et al. 2011) +
#:              winner-take-all + left-right check + subpixel + weighted median.
PRESETS: dict[str, dict[str, Any]] = {
    "fast": dict(cost="ad-census", window=(5, 5), optimizer="sgm", paths=4, uniqueness=5.0, lr_check=True,
                 subpixel=True, speckle_size=0, median=3, weighted_median=False, cost_filter=None, lambda_ad=30.0,
                 max_cost=31),
    "default": dict(cost="ad-census", window=None, optimizer="sgm", paths=4, uniqueness=5.0, lr_check=True,
                    subpixel=True, speckle_size=100, median=3, weighted_median=False, cost_filter=None,
                    lambda_ad=30.0, max_cost=31),
    "quality": dict(cost="ad-census", window=None, optimizer="sgm", paths=4, uniqueness=5.0, lr_check=True,
                    subpixel=True, speckle_size=100, median=3, weighted_median=True, cost_filter=None,
                    lambda_ad=30.0, max_cost=31),
    "local": dict(cost="census", window=(7, 9), optimizer="wta", paths=8, uniqueness=0.0, lr_check=True,
                  subpixel=True, speckle_size=100, median=0, weighted_median=True, cost_filter="guided",
                  lambda_ad=None, max_cost=None),
}

_OPTIMIZERS = {"wta": "wta", "dp": "dp", "sgm": "sgm"}
_SUBPIXEL_METHOD = {"census": "equiangular", "ad": "equiangular", "sad": "equiangular", "bt": "equiangular",
                    "ad-census": "equiangular"}


@dataclass
class MatchResult:
    """Result of :func:`match`.

    ``disparity`` is the float32 ``(H, W)`` left disparity (NaN = invalid); ``timings`` holds seconds per
    stage; ``options`` the settings actually used (preset resolved).
    """

    disparity: np.ndarray
    min_disp: int
    ndisp: int
    options: dict
    timings: dict = field(default_factory=dict)
    calib: Any = None
    left: np.ndarray | None = field(default=None, repr=False)

    def depth(self, *, focal: float | None = None, baseline: float | None = None, doffs: float | None = None):
        """Depth map (units of the baseline; millimetres for Middlebury calib.txt), NaN = invalid."""
        from ..geometry.disparity import disparity_to_depth

        f, b, o = self._camera(focal, baseline, doffs)
        return disparity_to_depth(self.disparity, focal=f, baseline=b, doffs=o)

    def points(self, *, focal: float | None = None, baseline: float | None = None, doffs: float | None = None,
               cx: float | None = None, cy: float | None = None):
        """Coloured point cloud ``(points (N, 3) float32, colours (N, 3) uint8)`` of the valid pixels."""
        from ..geometry.disparity import disparity_to_points

        f, b, o = self._camera(focal, baseline, doffs)
        h, w = self.disparity.shape
        if self.calib is not None:
            cx = self.calib.cam0[0, 2] if cx is None else cx
            cy = self.calib.cam0[1, 2] if cy is None else cy
        cx = (w - 1) / 2 if cx is None else cx
        cy = (h - 1) / 2 if cy is None else cy
        return disparity_to_points(self.disparity, focal=f, baseline=b, doffs=o, cx=cx, cy=cy, image=self.left)

    def _camera(self, focal, baseline, doffs):
        if self.calib is not None:
            focal = self.calib.focal if focal is None else focal
            baseline = self.calib.baseline if baseline is None else baseline
            doffs = self.calib.doffs if doffs is None else doffs
        if focal is None or baseline is None:
            raise InputError("depth needs the focal length and the baseline: pass calib (calib.txt) or focal= and "
                             "baseline=")
        return (check_float(focal, "focal", minimum=0, strict_min=True),
                check_float(baseline, "baseline", minimum=0, strict_min=True),
                check_float(0.0 if doffs is None else doffs, "doffs"))


def _load(img, name):
    if isinstance(img, (str, Path)):
        from ..io.images import read_image

        return read_image(img)
    return img


def _label_disparity(labels: np.ndarray, min_disp: int) -> np.ndarray:
    """Integer disparities ``min_disp + label`` as float32, NaN where the label is -1."""
    return np.where(labels >= 0, labels + np.float32(min_disp), np.float32(np.nan)).astype(np.float32)


def _resolve(preset: str, overrides: dict) -> dict:
    base = dict(check_choice(preset, "preset", PRESETS))
    for k, v in overrides.items():
        if v is not None:
            base[k] = v
    return base


def match(left, right, *, ndisp: int | None = None, min_disp: int | None = None, preset: str = "default",
          cost: str | None = None, window: Any = None, optimizer: str | None = None, paths: int | None = None,
          p1: float | None = None, p2: float | None = None, uniqueness: float | None = None,
          lr_check: bool | None = None, lr_max_diff: float = 1.0, subpixel: bool | None = None,
          speckle_size: int | None = None, speckle_range: float = 2.0, median: int | None = None,
          weighted_median: bool | None = None, cost_filter: str | None = None, lambda_ad: float | None = None,
          max_cost: int | None = None, fill: bool = False,
          calib: Any = None, progress: Callable[[str], None] | None = None) -> MatchResult:
    """Disparity map of a rectified pair.

    ``left``, ``right``: arrays ``(H, W)`` / ``(H, W, 3)`` with intensities in [0, 255], or image paths.
    ``ndisp``/``min_disp``: the disparity range ``[min_disp, min_disp + ndisp)``; taken from ``calib``
    (a :class:`stereo.io.calib.Calib` or a calib.txt path) when given, else estimated from the images
    (:func:`estimate_disparity_range`). ``preset`` picks the method (see :data:`PRESETS`); every other
    keyword overrides one setting of it (None keeps the preset's; ``cost_filter="none"`` or False switches
    the preset's cost filter off; ``max_cost`` is the top of the uint8 AD-census scale, 255 for full
    precision). ``fill`` makes the map dense (background-favouring hole filling).
    ``progress`` is called with the name of each stage as it starts (and with ``"cost NN%"`` while the slow
    asw cost runs).
    """
    t_all = time.perf_counter()
    timings: dict[str, float] = {}
    opts = _resolve(preset, dict(cost=cost, window=window, optimizer=optimizer, paths=paths, uniqueness=uniqueness,
                                 lr_check=lr_check, subpixel=subpixel, speckle_size=speckle_size, median=median,
                                 weighted_median=weighted_median, cost_filter=cost_filter, lambda_ad=lambda_ad,
                                 max_cost=max_cost))
    opts.update(p1=p1, p2=p2, lr_max_diff=lr_max_diff, speckle_range=speckle_range, fill=bool(fill))
    opt_name = check_choice(opts["optimizer"], "optimizer", _OPTIMIZERS)

    if isinstance(calib, (str, Path)):
        from ..io.calib import read_calib

        calib = read_calib(calib)
    from ..io.calib import Calib

    if calib is not None and not isinstance(calib, Calib):
        raise InputError(f"calib must be a calib.txt path or a stereo.io.Calib, got {type(calib).__name__}")
    lf, rt = check_pair(_load(left, "left image"), _load(right, "right image"))
    h, w = lf.shape[:2]
    if calib is not None:
        cw, ch = getattr(calib, "width", None), getattr(calib, "height", None)
        if cw and ch and (int(cw), int(ch)) != (w, h):
            raise InputError(f"calib.txt is for {int(cw)}x{int(ch)} images, but the images are {w}x{h}")
        if ndisp is None and getattr(calib, "ndisp", None):
            ndisp = int(calib.ndisp)  # Middlebury's ndisp bounds disparities from 0
    if ndisp is None:
        t0 = time.perf_counter()
        est_min, ndisp = estimate_disparity_range(lf, rt)
        if min_disp is None:
            min_disp = est_min
        timings["range"] = time.perf_counter() - t0
    if min_disp is None:
        min_disp = 0
    min_disp, ndisp = check_disparity_range(min_disp, ndisp, w)
    paths_ = check_int(opts["paths"], "paths")
    if paths_ not in (4, 8, 16):
        raise InputError(f"paths must be 4, 8 or 16, got {paths_}")
    lr_max = check_float(opts["lr_max_diff"], "lr_max_diff", minimum=0)
    # cost volume + aggregated volume (uint16) + labels/maps; estimate before allocating anything large
    per_px = {"wta": 5, "dp": 9, "sgm": 1 + 4 + (2 if paths_ == 16 else 0) + 2}[opt_name]
    check_memory(h * w * ndisp * per_px + 64 * h * w, f"matching {w}x{h} pixels over {ndisp} disparities",
                 hint="reduce ndisp or the image size")

    def stage(name):
        if progress is not None:
            progress(name)
        return time.perf_counter()

    from ..costs import build_volume

    t0 = stage("cost")
    cost_kw = {}
    for name, given in (("lambda_ad", lambda_ad), ("max_cost", max_cost)):
        if given is not None and str(opts["cost"]).lower() != "ad-census":
            raise InputError(f"{name} applies to the ad-census cost only, not to cost {opts['cost']!r}")
    if str(opts["cost"]).lower() == "ad-census":
        if opts.get("lambda_ad") is not None:
            cost_kw["lambda_ad"] = check_float(opts["lambda_ad"], "lambda_ad", minimum=0, strict_min=True)
        if opts.get("max_cost") is not None:
            cost_kw["max_cost"] = check_int(opts["max_cost"], "max_cost", minimum=1)
    if str(opts["cost"]).lower() == "asw" and progress is not None:  # minutes on large images: report rows
        cost_kw["progress"] = lambda done, total, label: progress(f"cost {100 * done // max(total, 1)}%")
    vol = build_volume(lf, rt, cost=opts["cost"], min_disp=min_disp, ndisp=ndisp, window=opts["window"], **cost_kw)
    guide = as_gray(lf)
    cfilter = opts["cost_filter"]
    if cfilter and str(cfilter).lower() != "none":
        if str(cfilter).lower() != "guided":
            raise InputError(f"unknown cost_filter {cfilter!r}; valid names: guided, none")
        from ..costs.guided import guided_filter_volume

        vol = guided_filter_volume(vol, lf)
    timings["cost"] = time.perf_counter() - t0

    from .. import optimize as opt
    from .. import refine

    method = _SUBPIXEL_METHOD.get(str(opts["cost"]).lower(), "parabola")
    use_lr = bool(opts["lr_check"]) and opt_name != "dp"
    t0 = stage("optimize")
    agg = labels = disp_r = None
    if opt_name == "sgm":
        # SGM + WTA (both views) + subpixel in one pass, without materialising the aggregated volume
        # with the left-right check done row by row inside the fused pass
        disp, disp_r = opt.sgm_disparities(vol, paths=paths_, p1=opts["p1"], p2=opts["p2"], guide=guide,
                                           uniqueness=float(opts["uniqueness"]), min_disp=min_disp,
                                           subpixel=method if opts["subpixel"] else None, right=use_lr,
                                           lr_max_diff=lr_max if use_lr else None)
        del vol
    elif opt_name == "dp":
        agg = vol
        labels = opt.dp(agg)
    else:
        agg = vol
        labels = opt.wta(agg, uniqueness=float(opts["uniqueness"]))
    timings["optimize"] = time.perf_counter() - t0

    t0 = stage("refine")
    if labels is not None:
        if opts["subpixel"]:
            disp = refine.subpixel(agg, labels, method=method, min_disp=min_disp)
        else:
            disp = _label_disparity(labels, min_disp)
        if use_lr:
            labels_r = opt.wta_right(agg, min_disp=min_disp)
            if opts["subpixel"]:
                disp_r = refine.subpixel_right(agg, labels_r, method=method, min_disp=min_disp)
            else:
                disp_r = _label_disparity(labels_r, min_disp)
    if use_lr and opt_name != "sgm":
        disp = refine.lr_check(disp, disp_r, max_diff=lr_max)
    del agg
    if opts["speckle_size"]:
        disp = refine.remove_speckles(disp, max_size=int(opts["speckle_size"]), max_diff=float(opts["speckle_range"]))
    if opts["median"]:
        disp = refine.median_filter(disp, size=int(opts["median"]))
    if opts["fill"]:
        disp = refine.fill_holes(disp, mode="background")
    if opts["weighted_median"]:
        disp = refine.weighted_median(disp, lf)
    timings["refine"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all
    opts.update(min_disp=min_disp, ndisp=ndisp, preset=preset, optimizer=opt_name, paths=paths_)
    return MatchResult(disparity=np.ascontiguousarray(disp, dtype=np.float32), min_disp=min_disp, ndisp=ndisp,
                       options=opts, timings=timings, calib=calib, left=lf)
