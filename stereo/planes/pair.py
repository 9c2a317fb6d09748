"""The rectified-pair front end of the plane engine: PatchMatch Stereo (Bleyer, Rhemann & Rother, BMVC 2011).

Both views get a plane map (disparity + unit normal in ``(x, y, d)`` space per pixel). Each iteration runs
the red and black checkerboard passes of the left view (with view propagation from the right map), then
those of the right view (from the left map). Post-processing (left-right check, filling by the planes,
weighted median) is composed by :func:`stereo.pipelines.match.match`; :func:`stereo.planes.engine
.fill_from_planes` is the plane-based fill.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .._validate import check_int, check_pair
from ..errors import InputError
from .engine import Geometry, Settings, features, halve, init_planes, iterate, plane_costs, plane_values, upsample_planes


#: defaults of :func:`patchmatch_pair` as ``stereo.match(..., optimizer="patchmatch")`` uses them
PAIR_DEFAULTS = dict(iterations=3, scales=3, coarse_iterations=3)
#: matching settings of ``stereo.match(..., optimizer="patchmatch")`` (census codes: 7 x 9 window; the bits from
#: neighbours more than 3 gamma = 30 away in colour count half; support weights from both views with
#: ``gamma_source`` 33: Middlebury v2 avg9 4.38, MiddEval3 7.70, 2005/2006 3.59, KITTI 4.02 against 4.33, 7.92,
#: 3.73, 3.80 without: docs/methods.md)
PAIR_SETTINGS = Settings(window=31, step=3, census_weight=0.1, census_edge=30.0, prior_weight=1.0, prior_tau=1.0,
                         gamma_source=33.0)
#: the preset of ``stereo.match`` whose disparity map is PatchMatch's prior (``Settings.prior_weight``; see
#: docs/methods.md for the measurements behind the weight and bound)
PAIR_PRIOR_PRESET = "default"
PAIR_CENSUS_WINDOW = (7, 9)
#: weighted median of the filled pixels (Bleyer et al. 2011): window radius and colour sigma. The radius is
#: smaller than the support window's half size (17) that the paper's weighted median takes: with the tighter
#: check of the fill (``PAIR_FILL_CHECK``) radius 17 / 9 / 5 / 3 gave Middlebury v2 avg9 4.36 / 4.37 / 4.33 /
#: 4.37, MiddEval3 7.98 / 7.94 / 7.92 / 7.94, 2005/2006 3.90 / 3.81 / 3.73 / 3.70, KITTI 3.96 / 3.79 / 3.80 /
#: 3.85, FlyingThings3D 5.62 / 5.50 / 5.44 / 5.45 (docs/methods.md)
PAIR_WMF_RADIUS = 5
PAIR_WMF_SIGMA = 10.0
#: segment planes of the fill (:func:`stereo.refine.segment_planes`): the share of a segment's valid pixels
#: its plane must explain. Lower than the SGM presets' 0.5: PatchMatch's valid pixels on weakly textured
#: walls are noisier (Middlebury 2005/2006 Midd1 29.1 % bad-1 at 0.5, 8.7 % at 0.35 and 0.25); at 0.5 /
#: 0.35 / 0.25 ``bench/bench_patchmatch.py``'s datasets gave (before the SGM prior) v2 avg9 4.78 / 4.78 /
#: 4.78, 2005/2006 5.41 / 4.40 / 4.42, MiddEval3 9.08 / 8.91 / 8.80, KITTI 4.30 / 4.23 / 4.22
PAIR_SEGMENT_MIN_INLIERS = 0.25
#: share of ``lr_max_diff`` that a pixel's left-right difference must stay within for the pixel to be kept
#: as it is when ``stereo.match`` fills (the others are filled, and keep their own value only where the fill
#: lies more than ``lr_max_diff`` from it): docs/methods.md has the measurements
PAIR_FILL_CHECK = 0.5


@dataclass
class PairPlanes:
    """Plane maps of a rectified pair (:func:`patchmatch_pair`).

    ``planes`` / ``planes_right``: float32 (H, W, 4) ``(nx, ny, nz, d)`` of the left / right view (unit
    normal in (x, y, disparity) space, disparity at the pixel); ``costs`` / ``costs_right``: float32 (H, W)
    window costs; ``disparity`` / ``disparity_right``: float32 (H, W) disparities of the planes (no check:
    every pixel has one); ``options``: the settings used; ``timings``: seconds per stage and ``"total"``.
    """

    planes: np.ndarray
    planes_right: np.ndarray
    costs: np.ndarray
    costs_right: np.ndarray
    options: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def disparity(self) -> np.ndarray:
        """float32 (H, W): disparity in pixels of the left view's planes (every pixel, no check)."""
        return plane_values(self.planes)

    @property
    def disparity_right(self) -> np.ndarray:
        """float32 (H, W): disparity in pixels of the right view's planes (every pixel, no check)."""
        return plane_values(self.planes_right)


def _census_pair(census_fn: Callable, img) -> tuple:
    """(codes, () or (edge masks,)) from a ``census_fn`` that returns codes or (codes, edge masks)."""
    r = census_fn(img)
    if isinstance(r, tuple):
        return r[0], (r[1],)
    return r, ()


def _level_prior(prior, shape: tuple, f: float):
    """The full-size prior brought to a pyramid level of ``shape`` at scale ``f``: the nearest sample, its
    disparity times ``f`` (NaN stays NaN)."""
    if prior is None or f == 1.0:
        return prior
    ys = np.minimum((np.arange(shape[0]) / f).astype(np.int64), prior.shape[0] - 1)
    xs = np.minimum((np.arange(shape[1]) / f).astype(np.int64), prior.shape[1] - 1)
    return prior[np.ix_(ys, xs)] * np.float32(f)


def check_iterations(iterations, name: str = "iterations") -> int:
    """A positive iteration count.

    Parameters
    ----------
    iterations : int
        Iterations asked for (an integral float is accepted).
    name : str, default "iterations"
        The parameter's name in the error message.

    Returns
    -------
    int
        ``iterations`` as an int, in [1, 1000].

    Raises
    ------
    InputError
        For a non-integer or a value outside [1, 1000].
    """
    return check_int(iterations, name, minimum=1, maximum=1000)


def check_seed(seed) -> int:
    """A seed of the plane engine's random stream.

    Parameters
    ----------
    seed : int
        An integer in [0, 2**63) (Python or NumPy integer; bool, float and strings are refused).

    Returns
    -------
    int
        ``seed`` as a Python int.

    Raises
    ------
    InputError
        For a non-integer or a value out of range.
    """
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    if not 0 <= int(seed) < 2 ** 63:
        raise InputError(f"seed must be a non-negative integer below 2**63, got {seed}")
    return int(seed)


def patchmatch_pair(left, right, *, min_disp: int, ndisp: int, iterations: int = 3, seed: int = 0,
                    settings: Settings | None = None, window: int | None = None, step: int | None = None,
                    scales: int = 1, coarse_iterations: int = 3, census_fn: Callable | None = None,
                    progress: Callable[[int, int, str], None] | None = None, prior=None) -> PairPlanes:
    """Slanted-plane PatchMatch on a rectified pair.

    Parameters
    ----------
    left, right : array_like, shape (H, W) or (H, W, 3)
        The rectified pair, intensities in [0, 255], same size.
    min_disp, ndisp : int
        Disparities are searched in ``[min_disp, min_disp + ndisp - 1]`` (continuous, pixels).
    iterations : int, default 3
        Propagation iterations at full size (each: red + black pass of both views), in [1, 1000]; Bleyer
        et al. use 3.
    seed : int, default 0
        Non-negative seed of the random initialisation and perturbations (same seed, same result).
    settings : Settings, optional
        :class:`stereo.planes.engine.Settings` (window, sampling step, cost parameters); the window must be
        at most ``2 * min(H, W) + 1``.
    window, step : int, optional
        Replace the support window and sampling step of ``settings``.
    scales : int, default 1
        Pyramid levels in [1, 8] (1 = full size only; levels stop below 16 pixels); each coarser level
        halves the image, runs ``coarse_iterations`` iterations and hands its planes up
        (:func:`upsample_planes`) as the next level's starting point.
    coarse_iterations : int, default 3
        Iterations on each coarser level, in [1, 1000].
    census_fn : callable, optional
        ``f(image) -> (H, W) uint64`` census codes (e.g. :func:`stereo.costs.census.census_transform`), or
        ``-> (codes, edge masks)`` (:func:`stereo.costs.census.census_edge_mask`, bits across a colour edge
        count half); with ``settings.census_weight > 0`` the window cost also compares the codes of each
        level's images.
    progress : callable, optional
        ``progress(done, total, label)`` at the start (0), after the initialisation and every iteration.
    prior : array_like, shape (H, W), optional
        A disparity map of the left view from another method (NaN where it has none, e.g.
        ``stereo.match(..., preset="default").disparity``). With ``settings.prior_weight > 0`` the left view's
        plane costs gain ``prior_weight * min(|d - prior|, prior_tau)`` (d: the plane's disparity at the
        pixel) on every level (the prior sampled to the level's size, disparities scaled). The right view
        has none. The returned costs include the term.

    Returns
    -------
    PairPlanes
        Plane maps and costs of both views, the settings used and timings per pyramid level.

    Raises
    ------
    InputError
        For images of different sizes, a bad ``iterations``, ``coarse_iterations``, ``scales``, ``seed`` or
        ``settings``, or a window larger than the image allows.
    """
    t_all = time.perf_counter()
    lf, rt = check_pair(left, right)
    its = check_iterations(iterations)
    sd = check_seed(seed)
    st = Settings() if settings is None else settings
    if window is not None or step is not None:
        import dataclasses

        st = dataclasses.replace(st, **{k: v for k, v in (("window", window), ("step", step)) if v is not None})
    st = st.checked()
    H, W = lf.shape[:2]
    if st.window > 2 * min(H, W) + 1:
        raise InputError(f"window must be at most 2 * min(H, W) + 1 = {2 * min(H, W) + 1} for a {W}x{H} image, "
                         f"got {st.window}")
    if prior is not None:
        prior = np.asarray(prior, np.float32)
        if prior.shape != (H, W):
            raise InputError(f"prior must be an (H, W) = ({H}, {W}) disparity map of the left view, got shape "
                             f"{prior.shape}")
    lo = float(min_disp)
    hi = float(min_disp + max(ndisp, 1) - 1)
    nsc = check_int(scales, "scales", minimum=1, maximum=8)
    cits = check_iterations(coarse_iterations, "coarse_iterations")
    timings = {}
    pyr = [(lf, rt)]
    for _ in range(nsc - 1):
        a, b = pyr[-1]
        if min(a.shape[:2]) < 16:
            break
        pyr.append((halve(a), halve(b)))
    total = its + cits * (len(pyr) - 1) + 1
    done = 0
    if progress is not None:
        progress(0, total, "patchmatch init")
    gl, gr = Geometry.rectified(-1.0), Geometry.rectified(+1.0)
    pl = pr = None
    t0 = time.perf_counter()
    for level in range(len(pyr) - 1, -1, -1):
        a, b = pyr[level]
        f = 0.5 ** level
        llo, lhi = lo * f, hi * f
        fl, fr = features(a), features(b)
        ckl = ckr = None
        if census_fn is not None and st.census_weight > 0:
            (cl_, ml), (cr_, mr) = _census_pair(census_fn, a), _census_pair(census_fn, b)
            ckl, ckr = (cl_, cr_) + ml, (cr_, cl_) + mr
        pvl = _level_prior(prior, a.shape[:2], f)
        if pl is None:
            pl, cl = init_planes(fl, fr, gl, lo=llo, hi=lhi, seed=sd, view=0, settings=st, codes=ckl, prior=pvl)
            pr, cr = init_planes(fr, fl, gr, lo=llo, hi=lhi, seed=sd, view=1, settings=st, codes=ckr)
            done += 1
        else:
            pl = upsample_planes(pl, a.shape[:2])
            pr = upsample_planes(pr, b.shape[:2])
            np.clip(pl[:, :, 3], llo, lhi, out=pl[:, :, 3])
            np.clip(pr[:, :, 3], llo, lhi, out=pr[:, :, 3])
            cl = plane_costs(fl, fr, gl, pl, settings=st, codes=ckl, prior=pvl)
            cr = plane_costs(fr, fl, gr, pr, settings=st, codes=ckr)
        n_it = its if level == 0 else cits
        for it in range(n_it):
            k = 1000 * level + it
            iterate(fl, fr, gl, pl, cl, lo=llo, hi=lhi, it=k, seed=sd, view=0, settings=st, other=pr, codes=ckl,
                    prior=pvl)
            iterate(fr, fl, gr, pr, cr, lo=llo, hi=lhi, it=k, seed=sd, view=1, settings=st, other=pl, codes=ckr)
            done += 1
            if progress is not None:
                progress(done, total, "patchmatch propagation")
        timings[f"level{level}"] = time.perf_counter() - t0
        t0 = time.perf_counter()
    timings["total"] = time.perf_counter() - t_all
    opts = dict(min_disp=int(min_disp), ndisp=int(ndisp), iterations=its, seed=sd, window=st.window, step=st.step,
                gamma=st.gamma, alpha=st.alpha, tau_c=st.tau_c, tau_g=st.tau_g,
                census_weight=st.census_weight if census_fn is not None else 0.0,
                census_edge=st.census_edge if census_fn is not None else 0.0, n_refine=st.n_refine, scales=len(pyr),
                coarse_iterations=cits, prior_weight=st.prior_weight if prior is not None else 0.0,
                prior_tau=st.prior_tau)
    return PairPlanes(planes=pl, planes_right=pr, costs=cl, costs_right=cr, options=opts, timings=timings)
