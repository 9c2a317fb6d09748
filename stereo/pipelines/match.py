"""``match()``: disparity of a rectified pair, composed from costs -> optimiser -> refinement.

Every stage is a public function of its layer; this module only chooses them (through named presets, each
setting overridable by keyword) and passes the ``(H, W, D)`` cost volume between them. :func:`match` reads
as the steps it runs::

    plan = plan_match(left, right, ...)      # every input checked once; the steps trust the plan
    plan_range(plan)                         # 1. disparity range (given, from calib, or estimated)
    volume = cost_volume(plan)               # 2. cost volume (only for methods with needs_volume)
    disp, disp_r, checked = METHODS[name].run(plan, volume)   # 3. optimiser (+ subpixel, right view)
    disp = refine_disparity(disp, disparity_right=disp_r, ...)  # 4. map-only refinement

A new method is one :data:`METHODS` entry; :func:`refine_disparity` runs on any disparity map.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import _arena
from .._validate import (as_gray, check_choice, check_disparity_range, check_float, check_int, check_memory,
                         check_pair, trusted)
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
#: ``patchmatch`` slanted-plane PatchMatch Stereo (Bleyer, Rhemann & Rother, BMVC 2011; :mod:`stereo.planes`):
#:              a plane per pixel scored by an adaptive-support-weight window of colour and gradient
#:              differences (plus a census term), coarse-to-fine, + left-right check; with ``fill`` the pixels
#:              that fail half the check's bound take the lower of the two nearest valid planes along the row
#:              (a pixel that passes the full bound keeps its own value where the fill lies farther than that),
#:              a weighted median smooths those pixels only; then a 5x5 median. ``default``'s checked map
#:              is a prior (``min(|d - d_SGM|, 1)`` added to the left view's plane costs: it decides where the
#:              images carry no horizontal texture). No cost volume in the search: memory and time per
#:              iteration do not grow with the disparity range. ``window`` is the odd support window,
#:              ``iterations`` and ``seed`` drive the search.
PRESETS: dict[str, dict[str, Any]] = {
    "fast": dict(cost="ad-census", window=(5, 5), optimizer="sgm", paths=4, uniqueness=5.0, lr_check=True,
                 subpixel=True, speckle_size=0, median=3, weighted_median=False, cost_filter=None, lambda_ad=30.0,
                 max_cost=31, segments=False),
    "default": dict(cost="ad-census", window=None, optimizer="sgm", paths=4, uniqueness=5.0, lr_check=True,
                    subpixel=True, speckle_size=100, median=3, weighted_median=False, cost_filter=None,
                    lambda_ad=30.0, max_cost=31, segments=False),
    "quality": dict(cost="ad-census", window=None, optimizer="sgm", paths=4, uniqueness=5.0, lr_check=True,
                    subpixel=True, speckle_size=100, median=3, weighted_median=True, cost_filter=None,
                    lambda_ad=30.0, max_cost=31, segments=True),
    "local": dict(cost="census", window=(7, 9), optimizer="wta", paths=8, uniqueness=0.0, lr_check=True,
                  subpixel=True, speckle_size=100, median=0, weighted_median=True, cost_filter="guided",
                  lambda_ad=None, max_cost=None, segments=False),
    "patchmatch": dict(cost="asw", window=None, optimizer="patchmatch", paths=4, uniqueness=0.0, lr_check=True,
                       subpixel=True, speckle_size=0, median=5, weighted_median=True, cost_filter=None,
                       lambda_ad=None, max_cost=None, segments=True),
}

@dataclass
class MatchResult:
    """Result of :func:`match`.

    ``disparity`` is the float32 ``(H, W)`` left disparity (NaN = invalid) and ``min_disp``, ``ndisp`` the
    range searched; ``options`` holds the settings actually used (preset resolved, estimated range, the
    left-right check as run); ``timings`` seconds per stage (``range`` when estimated, ``cost`` when the
    method builds a volume, ``optimize``, ``refine``) and ``total``. What needs a camera is a method:
    :meth:`depth`, :meth:`points`. ``confidence`` (with
    ``match(..., confidence=True)``) is float32 ``(H, W)`` in [0, 1], NaN where the disparity is invalid
    (:mod:`stereo.refine.confidence`), and ``confidence_measures`` the single measures it combines.

    With a rig (``match(..., rig=...)``) the disparity is in the *rectified* left frame: ``rig`` is the
    rectified rig (its ``Q`` gives depth, OpenCV's ``reprojectImageTo3D`` convention), ``rectification`` the
    way back to the original left image (``depth(frame="original")``), ``original_left`` that image and
    ``report`` what the rectification measured and corrected.

    Plane-based methods (``optimizer="patchmatch"``) also give the plane of every pixel: ``normals`` float32
    ``(H, W, 3)`` unit normals in (column, row, disparity) space and ``planes`` float32 ``(H, W, 3)``
    ``(a, b, c)`` with ``d = a * column + b * row + c`` (filled pixels carry the plane that filled them);
    None otherwise.
    """

    disparity: np.ndarray
    min_disp: int
    ndisp: int
    options: dict
    timings: dict = field(default_factory=dict)
    calib: Any = None
    left: np.ndarray | None = field(default=None, repr=False)
    confidence: np.ndarray | None = field(default=None, repr=False)
    confidence_measures: dict | None = field(default=None, repr=False)
    rig: Any = None
    rectification: Any = field(default=None, repr=False)
    original_left: np.ndarray | None = field(default=None, repr=False)
    report: dict = field(default_factory=dict)
    normals: np.ndarray | None = field(default=None, repr=False)
    planes: np.ndarray | None = field(default=None, repr=False)

    def depth(self, *, focal: float | None = None, baseline: float | None = None, doffs: float | None = None,
              frame: str = "rectified"):
        """Depth map ``Z = focal * baseline / (d + doffs)``, float32 (H, W), NaN = invalid.

        With a rig (``match(..., rig=...)``) Z comes from the rectified rig's ``Q``.

        Parameters
        ----------
        focal, baseline, doffs : float, optional
            Focal length (pixels), baseline (depth comes out in its units) and principal-point offset of
            the two views; default from the ``calib`` given to :func:`match` (millimetres for Middlebury)
            or from the rig.
        frame : {"rectified", "original"}
            With a rig: ``"original"`` gives Z in the original left camera's frame on the original left
            image's pixel grid (:meth:`original_frame`).

        Returns
        -------
        (H, W) float32
            Depth, NaN where the disparity is invalid.
        """
        from ..geometry.disparity import disparity_to_depth

        if self.rig is not None and focal is None and baseline is None:
            if _frame(frame) == "original":
                return self.original_frame()["depth"]
            from ..geometry.rig import reproject

            return reproject(self.disparity, self.rig.disparity_to_depth_matrix())[..., 2].copy()
        f, b, o = self._camera(focal, baseline, doffs)
        return disparity_to_depth(self.disparity, focal=f, baseline=b, doffs=o)

    def points(self, *, focal: float | None = None, baseline: float | None = None, doffs: float | None = None,
               cx: float | None = None, cy: float | None = None, frame: str = "rectified"):
        """Coloured point cloud of the valid pixels.

        Parameters
        ----------
        focal, baseline, doffs : float, optional
            As for :meth:`depth`.
        cx, cy : float, optional
            Principal point of the left view (default from ``calib``, else the image centre).
        frame : {"rectified", "original"}
            With a rig: points from ``Q`` in the rectified left camera's frame, or (``"original"``) in the
            original left camera's frame coloured from the original left image.

        Returns
        -------
        points : (N, 3) float32
            Left-camera coordinates of the valid pixels.
        colours : (N, 3) uint8
            Their colours in the left image.
        """
        from ..geometry.disparity import _colors, disparity_to_points

        if self.rig is not None and focal is None and baseline is None:
            if _frame(frame) == "original":
                pts, img = self.original_frame()["points"], self.original_left
            else:
                from ..geometry.rig import reproject

                pts, img = reproject(self.disparity, self.rig.disparity_to_depth_matrix()), self.left
            ok = np.isfinite(pts).all(axis=-1)
            cols = None if img is None else _colors(img, ok.shape, ok)
            return np.ascontiguousarray(pts[ok], dtype=np.float32), cols

        f, b, o = self._camera(focal, baseline, doffs)
        h, w = self.disparity.shape
        if self.calib is not None:
            cx = self.calib.cam0[0, 2] if cx is None else cx
            cy = self.calib.cam0[1, 2] if cy is None else cy
        cx = (w - 1) / 2 if cx is None else cx
        cy = (h - 1) / 2 if cy is None else cy
        return disparity_to_points(self.disparity, focal=f, baseline=b, doffs=o, cx=cx, cy=cy, image=self.left)

    def original_frame(self) -> dict:
        """The disparity resampled once onto the original left pixel grid, computed on first use and kept.

        Returns
        -------
        dict
            ``disparity`` (H, W) float32, and ``depth`` (H, W) / ``points`` (H, W, 3) float32 in the original
            left camera's frame (:meth:`stereo.geometry.rectify.Rectification.disparity_to_original`).
        """
        if self.rectification is None:
            if self.rig is None:
                raise InputError("frame='original' needs a match with a rig (match(..., rig=...))")
            from ..geometry.rig import reproject

            pts = reproject(self.disparity, self.rig.disparity_to_depth_matrix())
            return {"disparity": self.disparity, "points": pts, "depth": pts[..., 2].copy()}
        cache = self.report.setdefault("_original", {})
        if not cache:
            cache.update(self.rectification.disparity_to_original(self.disparity))
        return cache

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


_FRAMES = {"rectified": "rectified", "original": "original"}


def _frame(frame):
    return check_choice(frame, "frame", _FRAMES)



# ------------------------------------------------------------------------------------------- the plan

@dataclass
class MatchPlan:
    """Everything :func:`match` checked at its edge: the steps below trust it and check nothing again.

    ``left``/``right``: C-contiguous float32 ``(H, W)`` or ``(H, W, 3)`` (same rank), finite; an 8-bit pair
    stays uint8 until :func:`match` has decided whether to tile (the tiler converts tile by tile). ``min_disp``,
    ``ndisp``: the range, None until :func:`plan_range` sets it. ``options``: every setting resolved and
    checked (the keys of :data:`PRESETS` plus ``p1``, ``p2``, ``lr_max_diff``, ``speckle_range``,
    ``fill``, ``preset``).
    """

    left: np.ndarray
    right: np.ndarray
    options: dict
    min_disp: int | None = None
    ndisp: int | None = None
    calib: Any = None
    #: set ``confidence`` to make the method leave its cost measures (best cost, runner-up outside the
    #: minimum's neighbours, curvature; :func:`stereo.refine.cost_measures`) in ``measures``
    confidence: bool = False
    measures: np.ndarray | None = None
    #: plane-based methods leave their float32 ``(H, W, 4)`` plane map ``(nx, ny, nz, d)`` here, and with
    #: ``confidence`` the float32 ``(H, W)`` window cost of each pixel's plane in ``plane_costs``
    planes: np.ndarray | None = None
    plane_costs: np.ndarray | None = None
    #: set by :func:`match` (which gives the volume back after the optimiser): :func:`cost_volume` then
    #: builds the AD-census volume in a buffer of :mod:`stereo._arena`
    volume_buffer: bool = False

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the images (tuple of int)."""
        return self.left.shape[:2]


@dataclass(frozen=True)
class Method:
    """Registry entry of a matching method (an optimiser and what it needs).

    ``run(plan, volume)`` returns ``(disparity, disparity_right, lr_checked)``: float32 ``(H, W)`` maps
    (subpixel already fitted when ``options["subpixel"]``), the right view's map (None when the left-right
    check is off) and whether ``disparity`` is already left-right checked (fused passes). ``needs_volume``:
    whether :func:`cost_volume` is built first (``volume`` is None otherwise: a method that computes
    disparities from ``plan.left``/``plan.right`` directly, e.g. PatchMatch). ``memory_per_entry``: bytes
    per ``H * W * ndisp`` entry the method needs with its volume (the estimate checked up front).
    ``refine``: None for the common :func:`refine_disparity`, or the method's own
    ``refine(plan, disparity, disparity_right, lr_checked) -> disparity`` (e.g. PatchMatch's plane fill).
    ``memory_per_pixel``: bytes per pixel of a method without a volume. ``tiles``: whether
    :mod:`stereo.pipelines.tiled` may cut the pair for this method.
    """

    run: Callable[..., tuple]
    needs_volume: bool = True
    memory_per_entry: Callable[[dict], float] = lambda options: 5.0
    refine: Callable[..., np.ndarray] | None = None
    memory_per_pixel: float = 0.0
    tiles: bool = True


def _label_disparity(labels: np.ndarray, min_disp: int) -> np.ndarray:
    """Integer disparities ``min_disp + label`` as float32, NaN where the label is -1."""
    return np.where(labels >= 0, labels + np.float32(min_disp), np.float32(np.nan)).astype(np.float32)


def _labels_to_maps(volume, labels, labels_right, plan):
    """Left (and right) disparities of label maps: the subpixel fit of the cost's registry entry, or the
    integer labels."""
    from .. import refine
    from ..costs import COSTS

    md = plan.min_disp
    if not plan.options["subpixel"]:
        return (_label_disparity(labels, md),
                None if labels_right is None else _label_disparity(labels_right, md))
    method = COSTS[plan.options["cost"]].subpixel
    disp = refine.subpixel(volume, labels, method=method, min_disp=md)
    disp_r = None if labels_right is None else refine.subpixel_right(volume, labels_right, method=method,
                                                                      min_disp=md)
    return disp, disp_r


def _keep_measures(plan: MatchPlan, volume: np.ndarray, labels: np.ndarray) -> None:
    if plan.confidence:
        from ..refine import cost_measures

        plan.measures = cost_measures(volume, labels)


def _run_wta(plan: MatchPlan, volume: np.ndarray):
    from .. import optimize as opt

    o = plan.options
    labels = opt.wta(volume, uniqueness=o["uniqueness"])
    labels_r = opt.wta_right(volume, min_disp=plan.min_disp) if o["lr_check"] else None
    _keep_measures(plan, volume, labels)
    return _labels_to_maps(volume, labels, labels_r, plan) + (False,)


def _mirrored_right_volume(volume: np.ndarray, min_disp: int) -> np.ndarray:
    """The right view's volume, columns mirrored: ``M[r, x, k] = volume[r, W - 1 - x + min_disp + k, k]``
    (the volume's maximum where that left pixel is outside the image). Mirrored, the right view is a left
    view again (its match lies ``d`` columns to the left), so a left-view optimiser with an ordering or
    occlusion model (DP) applies unchanged."""
    H, W, D = volume.shape
    cols = (W - 1 - np.arange(W))[:, None] + min_disp + np.arange(D)[None, :]
    inside = cols < W
    out = volume[:, np.minimum(cols, W - 1), np.arange(D)[None, :]]
    out[:, ~inside] = volume.max()
    return np.ascontiguousarray(out)


def _run_dp(plan: MatchPlan, volume: np.ndarray):
    from .. import optimize as opt

    labels = opt.dp(volume)
    _keep_measures(plan, volume, labels)
    labels_r = None
    if plan.options["lr_check"]:
        labels_r = np.ascontiguousarray(opt.dp(_mirrored_right_volume(volume, plan.min_disp))[:, ::-1])
    return _labels_to_maps(volume, labels, labels_r, plan) + (False,)


def _run_sgm(plan: MatchPlan, volume: np.ndarray):
    # SGM + WTA (both views) + subpixel in one pass, without materialising the aggregated volume, with
    # the left-right check done row by row inside the fused pass
    from ..costs import COSTS
    from ..optimize import sgm_disparities

    o = plan.options
    lr = bool(o["lr_check"])
    if plan.confidence:  # the measures come out of the fused pass (no extra work without them)
        plan.measures = np.empty(volume.shape[:2] + (3,), np.float32)
    disp, disp_r = sgm_disparities(volume, paths=o["paths"], p1=o["p1"], p2=o["p2"], guide=as_gray(plan.left),
                                   uniqueness=o["uniqueness"], min_disp=plan.min_disp,
                                   subpixel=COSTS[o["cost"]].subpixel if o["subpixel"] else None, right=lr,
                                   lr_max_diff=o["lr_max_diff"] if lr else None, measures_out=plan.measures)
    return disp, disp_r, lr


def _run_patchmatch(plan: MatchPlan, volume: None):
    """Slanted-plane PatchMatch (:func:`stereo.planes.patchmatch_pair`): the plane maps of both views."""
    import dataclasses

    from .. import planes as pm

    o = plan.options
    settings = dataclasses.replace(pm.PAIR_SETTINGS, window=o["window"])
    census_fn = None
    if settings.census_weight > 0:
        census_fn = functools.partial(_census_codes, edge=settings.census_edge)
    kw = dict(pm.PAIR_DEFAULTS, iterations=o["iterations"])
    prior = _sgm_prior(plan) if settings.prior_weight > 0 else None
    res = pm.patchmatch_pair(plan.left, plan.right, min_disp=plan.min_disp, ndisp=plan.ndisp, seed=o["seed"],
                             settings=settings, census_fn=census_fn, prior=prior, **kw)
    res.options["prior"] = pm.PAIR_PRIOR_PRESET if prior is not None else None
    o.update({k: v for k, v in res.options.items() if k not in ("min_disp", "ndisp")})
    plan.planes = res.planes
    if plan.confidence:  # no cost volume: the left-right measure and the plane's window cost
        plan.plane_costs = res.costs
    return res.disparity, res.disparity_right if o["lr_check"] else None, False


def _sgm_prior(plan: MatchPlan) -> np.ndarray:
    """The disparity prior of PatchMatch: the left-right checked map of the :data:`stereo.planes.PAIR_PRIOR_PRESET`
    preset (no fill), NaN in the band ``x < min_disp + ndisp`` at the left edge, where part of the search range
    falls outside the right image and that map's values there are not checked against the whole range. The
    match runs within PatchMatch's own memory budget (in tiles when its cost volume would not fit). None for a
    pair smaller than that preset's window (PatchMatch then runs without a prior)."""
    from ..costs import COSTS
    from ..planes import PAIR_PRIOR_PRESET

    h, w = plan.shape
    p = PRESETS[PAIR_PRIOR_PRESET]
    win = np.broadcast_to(p["window"] or COSTS[p["cost"]].default_window, (2,))
    if h < win[0] or w < win[1]:
        return None
    budget = max(256 << 20, int((64 + METHODS["patchmatch"].memory_per_pixel) * h * w))
    d = match(plan.left, plan.right, preset=PAIR_PRIOR_PRESET, min_disp=plan.min_disp, ndisp=plan.ndisp,
              fill=False, max_memory=budget).disparity
    d[:, :max(0, min(w, plan.min_disp + plan.ndisp))] = np.nan
    return d


def _census_codes(img: np.ndarray, edge: float = 0.0):
    """The pair's census codes, and with ``edge > 0`` their edge masks (colour bound ``edge``)."""
    from ..costs.census import census_edge_mask, census_transform
    from ..planes import PAIR_CENSUS_WINDOW

    codes = census_transform(img, window=PAIR_CENSUS_WINDOW)
    if edge > 0:
        return codes, census_edge_mask(img, window=PAIR_CENSUS_WINDOW, bound=edge)
    return codes


def _refine_planes(plan: MatchPlan, disp: np.ndarray, disp_r: np.ndarray | None, checked: bool) -> np.ndarray:
    """PatchMatch's refinement (Bleyer et al. 2011): left-right check, then with ``fill`` the plane fill
    (:func:`stereo.planes.fill_from_planes`) and a weighted median kept on the filled pixels only, then the
    common median (:func:`refine_disparity` runs the shared steps).

    With ``fill`` the check that decides which pixels are filled is tighter than ``lr_max_diff``
    (:data:`stereo.planes.PAIR_FILL_CHECK` of it): a pixel that passes ``lr_max_diff`` but not the tighter
    bound takes the fill's value where that lies within ``lr_max_diff`` of its own plane, and keeps its own
    value otherwise (the neighbours' planes then belong to another surface). Without ``fill`` the check is
    ``lr_max_diff``."""
    from .. import planes as pm
    from .. import refine

    o = plan.options
    lr = o["lr_max_diff"]
    own = disp
    disp = refine_disparity(own, disparity_right=None if checked else disp_r, lr_max_diff=lr)
    if o["fill"]:
        passed = np.isfinite(disp)
        if not checked and disp_r is not None:
            tight = refine_disparity(own, disparity_right=disp_r, lr_max_diff=lr * pm.PAIR_FILL_CHECK)
            if np.isfinite(tight).any():  # else the full bound's pixels are all there is to fill from
                disp = tight
        valid = np.isfinite(disp)
        if valid.any():
            h = disp.shape[0]
            lo, hi = float(plan.min_disp), float(plan.min_disp + plan.ndisp - 1)
            checked_disp = disp
            own_planes = plan.planes
            disp, src = pm.fill_from_planes(plan.planes, valid, lo=lo, hi=hi, return_source=True)
            plan.planes = plan.planes[np.arange(h)[:, None], src]
            if o["segments"]:
                seg, abc = _segment_fill(checked_disp, plan.left, lo, hi, min_inliers=pm.PAIR_SEGMENT_MIN_INLIERS)
                if abc is not None:
                    use = ~np.isfinite(checked_disp) & np.isfinite(abc[..., 0])
                    disp = np.where(use, seg, disp).astype(np.float32)
                    a, b = abc[use, 0], abc[use, 1]
                    n = np.sqrt(a * a + b * b + 1.0)  # the plane's unit normal in (x, y, d) space
                    plan.planes[use] = np.stack([-a / n, -b / n, 1.0 / n, disp[use]], axis=1)
            if o["weighted_median"] and not valid.all():
                wm = refine.weighted_median(disp, plan.left, radius=pm.PAIR_WMF_RADIUS, sigma=pm.PAIR_WMF_SIGMA)
                disp = np.where(valid, disp, wm).astype(np.float32)
            keep = passed & ~valid & ~(np.abs(disp - own) <= lr)
            disp = np.where(keep, own, disp).astype(np.float32)
            plan.planes[keep] = own_planes[keep]
        if np.isnan(disp).any():
            disp = refine_disparity(disp, fill=True)
    return refine_disparity(disp, speckle_size=o["speckle_size"], speckle_range=o["speckle_range"],
                            median=o["median"])


#: matching method name -> :class:`Method`; the CLI's ``--optimizer`` choices. A new method is one entry.
METHODS: dict[str, Method] = {
    "wta": Method(_run_wta, memory_per_entry=lambda o: 5.0),
    "dp": Method(_run_dp, memory_per_entry=lambda o: 9.0 + (4.0 if o["lr_check"] else 0.0)),
    "sgm": Method(_run_sgm, memory_per_entry=lambda o: 1.0 + 4.0 + (2.0 if o["paths"] == 16 else 0.0) + 2.0),
    # no volume: a few plane maps of floats per pixel for both views and the pyramid
    "patchmatch": Method(_run_patchmatch, needs_volume=False, memory_per_entry=lambda o: 0.0,
                         refine=_refine_planes, memory_per_pixel=160.0, tiles=False),
}


def _load(img):
    if isinstance(img, (str, Path)):
        from ..io.images import read_image

        return read_image(img, keep_8bit=True)
    return img


def plan_options(preset: str = "default", **overrides: Any) -> dict[str, Any]:
    """The settings of :func:`match` for ``preset`` and ``overrides``, every value checked; what does not depend
    on the images (:func:`plan_match` adds those), so that a caller can refuse bad options before any image
    is read (e.g. a dataset run, before its first scene).

    Parameters
    ----------
    preset, **overrides
        As for :func:`match` (the preset keys and ``p1``, ``p2``, ``lr_max_diff``, ``speckle_range``,
        ``fill``, ``iterations``, ``seed``).

    Returns
    -------
    dict
        The resolved options (as ``MatchResult.options`` before the range is set).

    Raises
    ------
    InputError
        Naming the first bad option (unknown keyword, choice, value out of range, options that do not go
        together).
    """
    base = dict(check_choice(preset, "preset", PRESETS))
    given = {k: v for k, v in overrides.items() if k in PRESETS[preset.lower()] and v is not None}
    unknown = sorted(set(overrides) - set(PRESETS[preset.lower()]) - set(_EXTRA_DEFAULTS))
    if unknown:
        raise InputError(f"match got unknown keyword(s) {', '.join(unknown)}")
    base.update(given)
    for k, v in _EXTRA_DEFAULTS.items():
        base[k] = v if overrides.get(k) is None else overrides[k]
    o = base
    o["preset"] = preset.lower()
    o["optimizer"] = str(o["optimizer"]).lower()
    check_choice(o["optimizer"], "optimizer", METHODS)
    if o["optimizer"] == "patchmatch":
        _plan_planes(o, given, overrides)
    else:
        for name in ("iterations", "seed"):
            if overrides.get(name) is not None:
                raise InputError(f"{name} applies to optimizer patchmatch only, not to optimizer {o['optimizer']!r}")
    from ..costs import check_cost_window

    o["cost"] = str(o["cost"]).lower()
    o["window"] = check_cost_window(o["cost"], o["window"])  # the cost's default when None
    o["paths"] = check_int(o["paths"], "paths")
    if o["paths"] not in (4, 8, 16):
        raise InputError(f"paths must be 4, 8 or 16, got {o['paths']}")
    for name in ("p1", "p2"):
        if o[name] is not None:
            o[name] = check_int(o[name], name, minimum=0)
    o["uniqueness"] = check_float(o["uniqueness"], "uniqueness", minimum=0.0, maximum=100.0)
    o["lr_check"] = bool(o["lr_check"])
    o["subpixel"] = bool(o["subpixel"])
    o["lr_max_diff"] = check_float(o["lr_max_diff"], "lr_max_diff", minimum=0)
    o["speckle_size"] = check_int(o["speckle_size"], "speckle_size", minimum=0)
    o["speckle_range"] = check_float(o["speckle_range"], "speckle_range", minimum=0)
    o["median"] = check_int(o["median"], "median", minimum=0)
    o["weighted_median"] = bool(o["weighted_median"])
    o["fill"] = bool(o["fill"])
    o["segments"] = bool(o["segments"])
    if given.get("segments") and not o["fill"]:
        raise InputError("segments acts on the filled pixels: pass fill=True too")
    cf = o["cost_filter"]
    cf = None if (cf is False or cf is None or str(cf).lower() == "none") else str(cf).lower()
    if cf not in (None, "guided"):
        raise InputError(f"unknown cost_filter {o['cost_filter']!r}; valid names: guided, none")
    o["cost_filter"] = cf
    for name in ("lambda_ad", "max_cost"):
        if given.get(name) is not None and o["cost"] != "ad-census":
            raise InputError(f"{name} applies to the ad-census cost only, not to cost {o['cost']!r}")
    if o["cost"] == "ad-census":
        if o["lambda_ad"] is not None:
            o["lambda_ad"] = check_float(o["lambda_ad"], "lambda_ad", minimum=0, strict_min=True)
        if o["max_cost"] is not None:
            o["max_cost"] = check_int(o["max_cost"], "max_cost", minimum=1, maximum=255)
    else:
        o["lambda_ad"] = o["max_cost"] = None
    return o


def plan_match(left, right, *, ndisp: int | None = None, min_disp: int | None = None, preset: str = "default",
               calib: Any = None, **overrides: Any) -> MatchPlan:
    """Check every input of :func:`match` once and resolve the preset.

    Parameters
    ----------
    left, right, ndisp, min_disp, preset, calib, **overrides
        As for :func:`match` (without ``progress``). Images may be paths; ``calib`` may be a calib.txt path
        (its ``ndisp`` is used when ``ndisp`` is None).

    Returns
    -------
    MatchPlan
        The checked images and settings; the range is set when given or taken from ``calib`` (else
        :func:`plan_range` estimates it).

    Raises
    ------
    InputError
        Naming the first bad input (unknown keyword, choice, value out of range, image sizes that disagree
        with each other or with ``calib``).
    ResourceError
        When a given range would not fit in memory.
    """
    o = plan_options(preset, **overrides)

    if isinstance(calib, (str, Path)):
        from ..io.calib import read_calib

        calib = read_calib(calib)
    if calib is not None:
        from ..io.calib import Calib

        if not isinstance(calib, Calib):
            raise InputError(f"calib must be a calib.txt path or a stereo.io.Calib, got {type(calib).__name__}")
    from .tiled import compact_pair

    lf, rt = compact_pair(_load(left), _load(right))  # 8-bit pairs stay uint8 until the tiling decision
    h, w = lf.shape[:2]
    if calib is not None:
        cw, ch = getattr(calib, "width", None), getattr(calib, "height", None)
        if cw and ch and (int(cw), int(ch)) != (w, h):
            raise InputError(f"calib.txt is for {int(cw)}x{int(ch)} images, but the images are {w}x{h}")
        if ndisp is None and getattr(calib, "ndisp", None):
            ndisp = int(calib.ndisp)  # Middlebury's ndisp bounds disparities from 0
    plan = MatchPlan(lf, rt, o, calib=calib)
    if ndisp is not None:
        _set_range(plan, 0 if min_disp is None else min_disp, ndisp)
    elif min_disp is not None:
        plan.min_disp = check_int(min_disp, "min_disp", minimum=0)
    return plan


#: the arena key of the cost volume :func:`match` builds
_VOLUME_KEY = "match.volume"

#: settings of :func:`match` that are not preset keys, with their defaults
_EXTRA_DEFAULTS = dict(p1=None, p2=None, lr_max_diff=1.0, speckle_range=2.0, fill=False, iterations=None, seed=None)


def _plan_planes(o: dict, given: dict, overrides: dict) -> None:
    """Resolve the settings of ``optimizer="patchmatch"`` in ``o``: its own slanted ASW window cost (the cost
    settings of another preset's optimiser are ignored, given ones refused), the odd support window (given,
    else the ``patchmatch`` preset's, else :data:`stereo.planes.PAIR_SETTINGS`), ``iterations`` and ``seed``."""
    from .. import planes as pm

    if given.get("cost") is not None and str(given["cost"]).lower() != "asw":
        raise InputError(f"optimizer patchmatch scores planes with its own slanted adaptive-support-weight window "
                         f"(cost 'asw'), got cost {given['cost']!r}")
    for name in ("cost_filter", "lambda_ad", "max_cost"):
        v = given.get(name)
        if v not in (None, False) and str(v).lower() != "none":
            raise InputError(f"{name} does not apply to optimizer patchmatch, got {v!r}")
    win = given.get("window")
    if win is None and PRESETS[o["preset"]]["optimizer"] == "patchmatch":
        win = PRESETS[o["preset"]]["window"]
    if isinstance(win, (tuple, list)):
        if len(win) != 2 or win[0] != win[1]:
            raise InputError(f"window must be one odd size K (a square window) for optimizer patchmatch, got {win!r}")
        win = win[0]
    settings = pm.PAIR_SETTINGS
    if win is not None:
        import dataclasses

        settings = dataclasses.replace(settings, window=win).checked()
    its = overrides.get("iterations")
    o.update(cost="asw", cost_filter=None, lambda_ad=None, max_cost=None, window=settings.window,
             iterations=pm.check_iterations(pm.PAIR_DEFAULTS["iterations"] if its is None else its),
             seed=pm.check_seed(0 if overrides.get("seed") is None else overrides["seed"]))


def _set_range(plan: MatchPlan, min_disp, ndisp) -> None:
    plan.min_disp, plan.ndisp = check_disparity_range(min_disp, ndisp, plan.shape[1])


def _one_piece(plan: MatchPlan) -> None:
    """Refuse, before allocating, a one-piece match the memory cannot hold; the images become float32."""
    h, w = plan.shape
    method = METHODS[plan.options["optimizer"]]
    per_entry = method.memory_per_entry(plan.options)
    check_memory(h * w * plan.ndisp * per_entry + (64 + method.memory_per_pixel) * h * w,
                 f"matching {w}x{h} pixels over {plan.ndisp} disparities", hint="reduce ndisp or the image size")
    plan.left, plan.right = check_pair(plan.left, plan.right)


# ------------------------------------------------------------------------------------------- the steps

def plan_range(plan: MatchPlan) -> MatchPlan:
    """Step 1: the disparity range, estimated from the images (:func:`estimate_disparity_range`) when the plan
    has none; a ``min_disp`` given alone is kept.

    Parameters
    ----------
    plan : MatchPlan
        From :func:`plan_match`; updated in place.

    Returns
    -------
    MatchPlan
        ``plan``, with ``min_disp`` and ``ndisp`` set.

    Raises
    ------
    ResourceError
        When the range would not fit in memory.
    """
    if plan.ndisp is None:
        est_min, nd = estimate_disparity_range(plan.left, plan.right)
        _set_range(plan, est_min if plan.min_disp is None else plan.min_disp, nd)
    return plan


def cost_volume(plan: MatchPlan) -> np.ndarray:
    """Step 2: the cost volume of the plan's cost (then its cost filter).

    Parameters
    ----------
    plan : MatchPlan
        A plan with its range set (:func:`plan_range`).

    Returns
    -------
    (H, W, ndisp) array
        uint8 or float32 by cost (:data:`stereo.costs.COSTS`), lower = better; float32 after the guided
        cost filter.
    """
    from ..costs import build_volume

    o = plan.options
    kw = {k: o[k] for k in ("lambda_ad", "max_cost") if o[k] is not None}
    if o["cost"] == "ad-census" and plan.volume_buffer:
        # the arena's buffer of the last call of this size: no page faults on a fresh volume
        kw["out"] = _arena.take(_VOLUME_KEY, plan.shape + (plan.ndisp,), np.uint8)
    vol = build_volume(plan.left, plan.right, cost=o["cost"], min_disp=plan.min_disp, ndisp=plan.ndisp,
                       window=o["window"], **kw)
    if o["cost_filter"] == "guided":
        from ..costs.guided import guided_filter_volume

        vol = guided_filter_volume(vol, plan.left)
    return vol


def refine_disparity(disparity: np.ndarray, *, disparity_right: np.ndarray | None = None, left=None,
                     lr_max_diff: float = 1.0, speckle_size: int = 0, speckle_range: float = 2.0,
                     median: int = 0, fill: bool = False, weighted_median: bool = False,
                     segments: bool = False) -> np.ndarray:
    """Step 4: the refinements that need only disparity maps, in :func:`match`'s order.

    Callable on its own, e.g. on a map stitched from tiles.

    Parameters
    ----------
    disparity : (H, W) float32
        Left disparity, NaN = invalid.
    disparity_right : (H, W) float32, optional
        Right disparity: the left-right check (``lr_max_diff``) runs when given.
    left : (H, W) or (H, W, 3) array, optional
        The left image (needed by ``weighted_median`` and ``segments``).
    lr_max_diff, speckle_size, speckle_range, median, fill, weighted_median, segments
        As for :func:`match` (0 / False = off); ``segments`` acts with ``fill`` only.

    Returns
    -------
    (H, W) float32
        The refined disparity, NaN = invalid (none left with ``fill``).
    """
    from .. import refine

    disp = disparity
    if disparity_right is not None:
        disp = refine.lr_check(disp, disparity_right, max_diff=lr_max_diff)
    if speckle_size:
        disp = refine.remove_speckles(disp, max_size=int(speckle_size), max_diff=float(speckle_range))
    if median:
        disp = refine.median_filter(disp, size=int(median))
    if fill:
        if segments:
            if left is None:
                raise InputError("segments needs the left image (left=)")
            disp, _ = _segment_fill(disp, left, planes=False)
        disp = refine.fill_holes(disp, mode="background")
    if weighted_median:
        if left is None:
            raise InputError("weighted_median needs the left image (left=)")
        disp = refine.weighted_median(disp, left)
    return np.ascontiguousarray(disp, dtype=np.float32)


def _segment_fill(disp: np.ndarray, left, lo: float | None = None, hi: float | None = None, **kw):
    """``(disparity, abc)``: the invalid pixels of ``disp`` that lie in a colour segment with an accepted
    plane take the plane's disparity (:func:`stereo.refine.segment_planes` with ``kw``, clipped to
    ``[lo, hi]``, by default the range of the valid disparities); ``abc`` holds those planes (None when the
    map has no invalid or no valid pixel, or with ``planes=False`` in ``kw``)."""
    from .. import refine

    valid = np.isfinite(disp)
    if valid.all() or not valid.any():
        return disp, None
    a = float(np.min(disp[valid])) if lo is None else lo
    b = float(np.max(disp[valid])) if hi is None else hi
    vals, abc = refine.segment_planes(disp, left, lo=a, hi=b, **kw)
    return np.where(np.isfinite(vals), vals, disp).astype(np.float32), abc


def _volume_like(plan: MatchPlan, rng: np.random.Generator) -> np.ndarray:
    """A random volume of the dtype and value range that :func:`cost_volume` gives for the plan's options,
    every value of the range present (the SGM kernels are chosen by the dtype, the largest cost and the
    penalties derived from the cost range)."""
    o = plan.options
    shape = plan.shape + (plan.ndisp,)
    if o["cost_filter"] is None and o["cost"] in ("census", "ad-census"):
        if o["cost"] == "ad-census":
            top = o["max_cost"] if o["max_cost"] is not None else 255
        else:
            from ..costs.census import census_bits

            top = min(255, census_bits(o["window"]))
        vol = rng.integers(0, top + 1, shape, dtype=np.uint8)
        vol.reshape(-1)[: top + 1] = np.arange(top + 1, dtype=np.uint8)
        return vol
    return rng.random(shape, dtype=np.float32)


#: the steps of :func:`match` that :func:`warm_up` runs on random data
WARM_STAGES = ("cost", "optimize")


def warm_up(options: dict, *, ndisp: int, stage: str = "optimize", channels: int = 3,
            shape: tuple[int, int] = (24, 160)) -> None:
    """Run one step of :func:`match` with ``options`` on small random data, so that its kernels are compiled
    (and cached) before a real match needs them.

    On a first run (empty numba cache) ``stereo demo`` compiles the optimiser's kernels this way while a
    second process compiles the cost kernels this way and then the refinement kernels
    (``cli._common.background_compile``); the real match then loads them all from the cache.

    Parameters
    ----------
    options : dict
        Keywords of :func:`match` (``preset`` and overrides; no images, ``ndisp`` or ``progress``).
    ndisp : int
        Number of disparities (the optimiser's kernels are chosen by it).
    stage : {"cost", "optimize"}, default "optimize"
        ``"cost"``: the cost volume of two random images; ``"optimize"``: the optimiser on a random volume of
        the dtype and range the options' cost gives (:data:`WARM_STAGES`).
    channels : {1, 3}, default 3
        Gray or colour images (the cost kernels are chosen by it).
    shape : (int, int), default (24, 160)
        Size of the random images; widened to ``ndisp + 16`` columns when narrower.

    Returns
    -------
    None

    Raises
    ------
    InputError
        As :func:`plan_match` for bad options, an unknown stage or channel count, or an optimiser without a
        cost volume (patchmatch).
    """
    stage = check_choice(stage, "warm-up stage", {s: s for s in WARM_STAGES})
    if channels not in (1, 3):
        raise InputError(f"channels must be 1 or 3, got {channels!r}")
    rng = np.random.default_rng(0)
    h, w = int(shape[0]), max(int(shape[1]), int(ndisp) + 16)
    img = rng.uniform(0, 255, (h, w, 3) if channels == 3 else (h, w)).astype(np.float32)
    opts = {k: v for k, v in options.items() if v is not None}
    plan = plan_match(img, img[:, ::-1].copy(), ndisp=ndisp, **opts)
    method = METHODS[plan.options["optimizer"]]
    if not method.needs_volume:
        raise InputError(f"warm_up needs a cost-volume optimiser, got {plan.options['optimizer']}")
    with trusted():
        if stage == "cost":
            cost_volume(plan)
            if channels == 3:  # the luma kernel of images of 65536 pixels and more (stereo._validate.as_gray)
                from .._nbmath import luma

                luma(img, np.empty(img.shape[:2], np.float32))
        else:
            method.run(plan, _volume_like(plan, rng))


def warm_map() -> np.ndarray:
    """A small synthetic disparity map that takes the refinement steps' kernels (:func:`refine_disparity`)
    through their paths when refined: a ramp with a NaN hole and a one-pixel speckle.

    Returns
    -------
    (32, 48) float32
        The map (NaN = invalid).
    """
    d = np.tile(np.linspace(0, 20, 48, dtype=np.float32), (32, 1))
    d[5:9, 10:14] = np.nan
    d[20, 30] = 40.0
    return d


class _Stages:
    """Times the steps into ``timings`` and reports them as ``progress(done, total, label)``."""

    def __init__(self, progress, names):
        self.progress = progress
        self.names = list(names)
        self.timings: dict[str, float] = {}
        self.done = 0

    def run(self, name, fn, *args):
        if self.progress is not None:
            self.progress(self.done, len(self.names), name)
        t0 = time.perf_counter()
        out = fn(*args)
        self.timings[name] = time.perf_counter() - t0
        self.done += 1
        return out

    def finish(self, t_all):
        if self.progress is not None:
            self.progress(self.done, len(self.names), "done")
        self.timings["total"] = time.perf_counter() - t_all
        return self.timings


def match(left, right, *, ndisp: int | None = None, min_disp: int | None = None, preset: str = "default",
          cost: str | None = None, window: Any = None, optimizer: str | None = None, paths: int | None = None,
          p1: int | None = None, p2: int | None = None, uniqueness: float | None = None,
          lr_check: bool | None = None, lr_max_diff: float = 1.0, subpixel: bool | None = None,
          speckle_size: int | None = None, speckle_range: float = 2.0, median: int | None = None,
          weighted_median: bool | None = None, cost_filter: str | None = None, lambda_ad: float | None = None,
          max_cost: int | None = None, fill: bool = False, segments: bool | None = None,
          iterations: int | None = None, seed: int | None = None, tile: Any = None, max_memory: Any = None,
          scheduler: str = "threads", calib: Any = None,
          progress: Callable[[int, int, str], None] | None = None, confidence: bool = False,
          rig: Any = None, alpha: float = 1.0, refine_rectification: bool | None = None, mask: Any = None,
          roi: Any = None) -> MatchResult:
    """Disparity map of a rectified pair: range -> cost volume -> optimiser -> refinement.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array, or path
        The rectified pair, intensities in [0, 255] (files are read with :func:`stereo.io.read_image`).
    ndisp, min_disp : int, optional
        The disparity range ``[min_disp, min_disp + ndisp)``; default from ``calib`` (``ndisp``), else
        estimated from the images (:func:`estimate_disparity_range`); ``min_disp`` alone keeps it.
    preset : str
        The method, a key of :data:`PRESETS`; every keyword below that is None keeps the preset's setting.
    cost, window : str, int or (rows, cols)
        Matching cost (:data:`stereo.costs.COSTS`) and its window.
    optimizer : str
        A key of :data:`METHODS`: ``wta``, ``dp``, ``sgm`` or ``patchmatch`` (slanted-plane PatchMatch, no
        cost volume; its own cost, ``window`` = its odd support window; see :data:`PRESETS`).
    paths, p1, p2 : int
        SGM path directions (4, 8, 16) and penalties in 8-bit cost units (None = derived from the costs,
        :func:`stereo.optimize.default_penalties`).
    uniqueness : float
        WTA uniqueness margin in percent, 0..100 (0 = off).
    lr_check, lr_max_diff : bool, float
        Left-right consistency check (with every optimiser) and its tolerance in pixels.
    subpixel : bool
        Fit the costs around the winner (the fit of the cost's registry entry).
    speckle_size, speckle_range, median, weighted_median, fill
        Refinement (:func:`refine_disparity`); ``fill`` makes the map dense (background-favouring; with
        ``patchmatch`` the plane fill, and ``weighted_median`` then smooths the filled pixels only).
    segments : bool, optional
        With ``fill``: the invalid pixels of a colour segment whose valid disparities one plane explains take
        that plane's disparity before the fill (:func:`stereo.refine.segment_planes`); default: the preset's
        (on for ``quality`` and ``patchmatch``).
    cost_filter : str
        ``"guided"`` (Hosni et al. 2011) or ``"none"``/False.
    lambda_ad, max_cost : float, int
        AD-census only: scale of the AD term and top of the uint8 cost scale (255 = full precision).
    iterations, seed : int, optional
        ``patchmatch`` only: propagation iterations at full size (default 3) and the seed of the random
        search (default 0; the same seed gives the same map for any thread count).
    tile : str, (rows, cols), None or False
        None (default) matches in tiles when the memory estimate exceeds ``max_memory``; ``"HxW"`` or
        ``(rows, cols)`` forces tiles of that interior; False never tiles (see :mod:`stereo.pipelines.tiled`).
        ``patchmatch`` never tiles (it needs no volume) and refuses forced tiles.
    max_memory : int or str, optional
        Memory budget in bytes or as ``"3G"`` (default: half the available memory, at most 4 GiB).
    scheduler : str
        Where tiles run: ``threads`` (here), ``processes`` (a local Dask cluster) or a Dask scheduler address
        (:mod:`stereo.pipelines.schedule`); the result is the same.
    calib : :class:`stereo.io.calib.Calib` or path, optional
        Middlebury calib.txt: the range, and the camera for :meth:`MatchResult.depth`.
    progress : callable, optional
        ``progress(done, total, label)``: steps (or tiles) finished so far of all, label = what runs now.
    confidence : bool
        Also compute ``MatchResult.confidence`` in [0, 1] (:mod:`stereo.refine.confidence`).
    rig : :class:`stereo.geometry.rig.Rig` or path, optional
        The pair is unrectified: rectify it with this rig first (:func:`stereo.pipelines.rigmatch.match_rig`);
        the disparity is then in the rectified left frame and ``depth``/``points`` use the rig's ``Q``.
    alpha : float
        With ``rig``: 0 keeps only pixels valid in both rectified views, 1 every original pixel.
    refine_rectification : bool, optional
        Correct the residual vertical disparity from feature matches (default: on with ``rig``).
    mask : (H, W) bool array, optional
        Pixels of the left image to match; the others come out invalid.
    roi : (x, y, width, height), optional
        A rectangle of the left image to match (the same as a rectangular ``mask``).

    Returns
    -------
    MatchResult
        ``disparity`` float32 (H, W), NaN = invalid; ``options``; ``timings``; ``normals`` / ``planes``
        float32 (H, W, 3) with ``patchmatch``.

    Examples
    --------
    >>> from skimage import data
    >>> left, right, _ = data.stereo_motorcycle()
    >>> res = match(left[::4, ::4], right[::4, ::4], ndisp=64, preset="fast")
    >>> res.disparity.shape, res.disparity.dtype
    ((125, 186), dtype('float32'))
    >>> res.options["cost"], res.options["optimizer"], res.options["lr_check"]
    ('ad-census', 'sgm', True)
    """
    if rig is not None or mask is not None or roi is not None or refine_rectification:
        from .rigmatch import match_rig

        return match_rig(left, right, rig=rig, alpha=alpha, refine_rectification=refine_rectification, mask=mask,
                         roi=roi, ndisp=ndisp, min_disp=min_disp, preset=preset, cost=cost, window=window,
                         optimizer=optimizer, paths=paths, p1=p1, p2=p2, uniqueness=uniqueness, lr_check=lr_check,
                         lr_max_diff=lr_max_diff, subpixel=subpixel, speckle_size=speckle_size,
                         speckle_range=speckle_range, median=median, weighted_median=weighted_median,
                         cost_filter=cost_filter, lambda_ad=lambda_ad, max_cost=max_cost, fill=fill,
                         segments=segments, calib=calib, iterations=iterations, seed=seed, progress=progress,
                         confidence=confidence, tile=tile, max_memory=max_memory, scheduler=scheduler)
    if confidence:
        if tile not in (None, False):
            raise InputError("confidence is computed on the whole image, not per tile: drop tile= (or confidence)")
        tile = False  # the measures come from one fused pass over the whole image
    t_all = time.perf_counter()
    plan = plan_match(left, right, ndisp=ndisp, min_disp=min_disp, preset=preset, calib=calib, cost=cost,
                      window=window, optimizer=optimizer, paths=paths, p1=p1, p2=p2, uniqueness=uniqueness,
                      lr_check=lr_check, lr_max_diff=lr_max_diff, subpixel=subpixel, speckle_size=speckle_size,
                      speckle_range=speckle_range, median=median, weighted_median=weighted_median,
                      cost_filter=cost_filter, lambda_ad=lambda_ad, max_cost=max_cost, fill=fill,
                      segments=segments, iterations=iterations, seed=seed)
    o = plan.options
    plan.confidence = bool(confidence)
    method = METHODS[o["optimizer"]]
    if not method.tiles:
        if tile not in (None, False):
            raise InputError(f"optimizer {o['optimizer']} matches the whole image (no cost volume to bound): "
                             f"drop tile=")
        tile = False
    steps = _Stages(progress, (["range"] if plan.ndisp is None else []) + (["cost"] if method.needs_volume else [])
                    + ["optimize", "refine"])
    with trusted():  # the plan is checked: the wrappers below skip their full passes over the arrays
        if plan.ndisp is None:
            steps.run("range", plan_range, plan)
        if tile is not False:
            from .tiled import match_tiles

            res = match_tiles(plan, tile=tile, max_memory=max_memory, scheduler=scheduler, progress=progress,
                              files=(left, right), timings=dict(steps.timings), t_all=t_all)
            if res is not None:
                return res
        _one_piece(plan)
        plan.volume_buffer = True
        volume = steps.run("cost", cost_volume, plan) if method.needs_volume else None
        disp, disp_r, checked = steps.run("optimize", method.run, plan, volume)
        if volume is not None and volume.dtype == np.uint8:
            _arena.give(_VOLUME_KEY, volume)  # nothing refers to it any more: kept for the next call
        del volume
        if method.refine is not None:
            disp = steps.run("refine", method.refine, plan, disp, disp_r, checked)
        else:
            disp = steps.run("refine", lambda: refine_disparity(
                disp, disparity_right=None if checked else disp_r, left=plan.left, lr_max_diff=o["lr_max_diff"],
                speckle_size=o["speckle_size"], speckle_range=o["speckle_range"], median=o["median"],
                fill=o["fill"], weighted_median=o["weighted_median"], segments=o["segments"]))
    conf = None
    if confidence:
        from ..refine import confidence_maps

        t0 = time.perf_counter()
        conf = confidence_maps(disp, measures=plan.measures, disparity_right=disp_r)
        if plan.plane_costs is not None:  # the plane's window cost, lower = better: 1 - cost / max
            top = float(np.nanmax(plan.plane_costs)) if np.isfinite(plan.plane_costs).any() else 0.0
            conf["plane_cost"] = np.where(np.isfinite(disp), 1.0 - plan.plane_costs / max(top, 1e-12),
                                          np.nan).astype(np.float32)
        steps.timings["confidence"] = time.perf_counter() - t0
    o.update(min_disp=plan.min_disp, ndisp=plan.ndisp, confidence=bool(confidence))
    planes = {}
    if plan.planes is not None:
        from ..planes import disparity_planes

        planes = dict(normals=np.ascontiguousarray(plan.planes[:, :, :3]), planes=disparity_planes(plan.planes))
    return MatchResult(disparity=disp, min_disp=plan.min_disp, ndisp=plan.ndisp, options=o,
                       timings=steps.finish(t_all), calib=plan.calib, left=plan.left,
                       confidence=None if conf is None else conf["combined"], confidence_measures=conf, **planes)
