"""Plane-sweep cost volume over posed views (Collins 1996; Okutomi & Kanade 1993; Kang, Szeliski & Chai 2001;
Gallup et al. 2007).

For every sweep plane ``k`` (depth ``depths[k]`` in the reference camera) each source image is warped into the
reference view through the plane-induced homography (:func:`stereo.geometry.homography.plane_homography`)
with bilinear sampling, scored against the reference over a window, and the scores of the views are
combined. The result is an ``(H, W, D)`` float32 volume, lower = better, fed to WTA / SGM unchanged.

Costs (grey images, intensities in [0, 255]; window samples that fall outside a source are left out, not
taken as zero):

* ``"ad"``: absolute difference of the single pixel (the window is ignored); maximum 255.
* ``"sad"``: mean absolute difference over the valid window samples; maximum 255.
* ``"ssd"``: mean squared difference over the valid window samples; maximum 65025.
* ``"zncc"``: ``1 - ZNCC`` over the valid window samples (the reference statistics restricted to the same
  samples), in [0, 2]; a flat window (variance below 1e-3 grey levels^2) scores 1; maximum 2.
* ``"census"``: census Hamming distance (Zabih & Woodfill 1994) over the valid neighbours, scaled to the
  ``window^2 - 1`` bits of a full window; maximum ``window^2 - 1``.
* ``"ad-census"``: the hybrid of Mei et al. (2011) that the two-view matcher uses
  (:func:`stereo.costs.census.ad_census_volume`), per source view: ``rho(census, lambda_census) +
  rho(AD, lambda_ad)`` with ``rho(c, lam) = 1 - exp(-c / lam)``, the census distance above and the absolute
  difference of the centre samples, with that function's scales (``lambda_ad`` 10, ``lambda_census`` 30);
  in [0, 2), maximum 2. The pixel term keeps the foreground from spreading over the background at depth
  edges (the window terms of ZNCC or census alone win there).

A view *sees* a hypothesis when the centre sample lies inside the source image (within half a pixel of
its border pixels) and the plane point is in front of both cameras.

Aggregation over the views that see a hypothesis:

* ``"sum"``: the multi-baseline SSSD of Okutomi & Kanade (1993), normalised by the number of contributing
  views (their mean), so hypotheses seen by fewer views are not favoured.
* ``"best-k"``: the mean of the ``k`` lowest costs (default ``ceil(N / 2)`` of the ``N`` sources): the
  occlusion-robust "shiftable/temporal selection" of Kang, Szeliski & Chai (2001).

Hypotheses seen by fewer than ``min_views`` views get the cost's maximum (above).

Several sweeping directions (Gallup et al. 2007): ``normals`` adds plane families ``n^T X = d`` with the
given normals (reference frame). Each family is swept with offsets whose planes cross one anchor ray (the
image point whose ray is most nearly along ``n``) at the depths ``depths``, and each of its planes is folded, pixel by pixel, into the fronto-parallel label of the
nearest inverse depth, keeping the lowest cost. So label ``k`` always means depth ``depths[k]`` at every
pixel; the slanted families only add evidence from windows aligned with slanted surfaces.
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple, Sequence

import numpy as np

from .._validate import as_gray, as_image, check_choice, check_int, check_memory, check_window
from ..errors import InputError
from ..geometry.camera import Camera, relative_pose
from ..geometry.homography import sweep_homographies

__all__ = ["sweep_volume", "SWEEP_COSTS", "SweepCost", "SWEEP_AGGREGATES", "sweep_max_cost"]

class SweepCost(NamedTuple):
    """Registry entry of a sweep cost: the kernel code and the subpixel fit that suits the cost's shape
    around its minimum (see :mod:`stereo.refine.subpixel`)."""

    code: int
    subpixel: str


#: cost name -> entry (see the module docstring); the one table of the sweep costs (the CLI's choices too)
SWEEP_COSTS = {"zncc": SweepCost(2, "parabola"), "sad": SweepCost(0, "equiangular"),
               "ad": SweepCost(0, "equiangular"), "ssd": SweepCost(1, "parabola"),
               "census": SweepCost(3, "equiangular"), "ad-census": SweepCost(4, "equiangular")}
#: aggregation name -> kernel code
SWEEP_AGGREGATES = {"sum": 0, "best-k": 1, "bestk": 1}


def sweep_max_cost(cost: str, window: int) -> float:
    """The largest value of a sweep cost (given to hypotheses seen by too few views).

    Parameters
    ----------
    cost : str
        A name of :data:`SWEEP_COSTS`.
    window : int
        The cost's window side (used by census: ``window^2 - 1`` bits).

    Returns
    -------
    float
        255 (ad, sad), 65025 (ssd), 2 (zncc, ad-census) or ``window^2 - 1`` (census).

    Raises
    ------
    InputError
        For an unknown cost.
    """
    code = check_choice(cost, "cost", SWEEP_COSTS).code
    return [255.0, 65025.0, 2.0, float(window * window - 1), 2.0][code]


def _check_camera(cam, name):
    if not isinstance(cam, Camera):
        raise InputError(f"{name} must be a stereo.geometry.camera.Camera, got {type(cam).__name__}")
    return cam


def _check_depths(depths) -> np.ndarray:
    d = np.asarray(depths, dtype=np.float64).reshape(-1)
    if d.size < 1:
        raise InputError("depths must hold at least one plane depth, got none")
    if not np.isfinite(d).all() or (d <= 0).any():
        raise InputError("depths must be finite and positive")
    if d.size > 1:
        df = np.diff(d)
        if not ((df > 0).all() or (df < 0).all()):
            raise InputError("depths must be strictly monotonic (increasing or decreasing)")
    if d.size > 65535:
        raise InputError(f"depths must hold at most 65535 planes, got {d.size}")
    return d


def _family(ref_cam: Camera, n, depths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normal and plane offsets of a slanted family.

    The anchor pixel is the one of the image centre, edge midpoints and corners whose ray is closest to
    the normal's direction; ``n`` is oriented towards the camera side so that its planes lie in front of it,
    and plane ``k`` crosses the anchor's ray at depth ``depths[k]``.
    """
    n = np.asarray(n, dtype=np.float64).reshape(-1)
    if n.shape != (3,) or not np.isfinite(n).all() or np.linalg.norm(n) < 1e-12:
        raise InputError(f"each normal must be a finite non-zero 3-vector, got {n.tolist()}")
    n = n / np.linalg.norm(n)
    w, h = ref_cam.width - 1.0, ref_cam.height - 1.0
    pts = np.array([[u, v, 1.0] for u in (0.0, w / 2, w) for v in (0.0, h / 2, h)])
    rays = pts @ np.linalg.inv(ref_cam.K).T
    cos = rays @ n / np.linalg.norm(rays, axis=1)
    i = int(np.argmax(np.abs(cos)))
    if abs(cos[i]) < 0.1:
        raise InputError(f"normal {n.round(3).tolist()} is seen edge-on from the whole image (within 6 degrees "
                         f"of perpendicular to every viewing ray); such planes cannot be swept")
    if cos[i] < 0:
        n = -n
    return n, depths * float(n @ rays[i])


#: largest deviation (pixels, anywhere on the reference image and its window margin) of a plane homography
#: from a pure row shift for the kernel to warp it as one (:func:`row_shift_flags`)
ROW_SHIFT_TOL = 1e-7


def row_shift_flags(homs: np.ndarray, avec: np.ndarray, height: int, width: int, rad: int) -> np.ndarray:
    """Which plane homographies the kernel may warp as pure row shifts (``x' = u + sx``, ``y' = v + sy``).

    With ``N = H / H[2, 2]``, ``u' - (u + sx) = ((N00 - 1) u + N01 v - (u + sx)(N20 u + N21 v)) / (1 + N20 u + N21 v)``
    (and likewise for ``v'``); a homography qualifies when ``H[2, 2] > 0``, the plane's ``a[0]`` is 0 (the
    front test is one per row) and this bound over the reference image plus ``rad`` pixels stays within
    :data:`ROW_SHIFT_TOL`: fronto-parallel planes seen by a rectified camera line with one ``K``.

    Parameters
    ----------
    homs : float64 ``(S, D, 3, 3)``
        Plane homographies (reference pixel -> source pixel) per source view and plane.
    avec : float64 ``(D, 3)``
        Inverse depth of plane ``k`` at pixel ``(u, v)`` is ``avec[k] . (u, v, 1)``.
    height, width, rad : int
        Reference image size and window radius.

    Returns
    -------
    uint8 ``(S, D)``
        1 where the shift warp applies.
    """
    h22 = homs[..., 2, 2]
    ok = h22 > 0
    N = homs / np.where(ok, h22, 1.0)[..., None, None]
    U = width - 1.0 + rad
    V = height - 1.0 + rad
    den = 1.0 - np.abs(N[..., 2, 0]) * U - np.abs(N[..., 2, 1]) * V
    proj = np.abs(N[..., 2, 0]) * U + np.abs(N[..., 2, 1]) * V
    ex = np.abs(N[..., 0, 0] - 1.0) * U + np.abs(N[..., 0, 1]) * V + (U + np.abs(N[..., 0, 2])) * proj
    ey = np.abs(N[..., 1, 0]) * U + np.abs(N[..., 1, 1] - 1.0) * V + (V + np.abs(N[..., 1, 2])) * proj
    ok &= (den > 0.5) & (np.maximum(ex, ey) <= ROW_SHIFT_TOL * np.maximum(den, 0.5))
    ok &= (avec[:, 0] == 0.0)[None, :]
    return ok.astype(np.uint8)


def _check_out(out: Any, shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The ``out`` buffers of :func:`sweep_volume`: float32 and uint8 arrays of ``shape``, writeable and
    C-contiguous."""
    try:
        vol, cnt = out
    except (TypeError, ValueError):
        raise InputError("out must be a pair (volume, valid_count) of arrays") from None
    for a, dt, name in ((vol, np.float32, "volume"), (cnt, np.uint8, "valid_count")):
        if not (isinstance(a, np.ndarray) and a.dtype == dt and a.shape == shape and a.flags.c_contiguous
                and a.flags.writeable):
            raise InputError(f"out's {name} must be a writeable C-contiguous {np.dtype(dt).name} array of shape "
                             f"{shape}, got {getattr(a, 'dtype', type(a).__name__)} {getattr(a, 'shape', '')}")
    return vol, cnt


def sweep_volume(ref_image, src_images: Sequence, ref_cam: Camera, src_cams: Sequence[Camera], depths, *,
                 cost: str = "zncc", window: int = 5, aggregate: str = "sum", k: int | None = None,
                 min_views: int = 1, normals: Sequence | None = None,
                 progress: Callable[[int, int, str], None] | None = None,
                 out: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Plane-sweep cost volume of the reference view.

    Parameters
    ----------
    ref_image, src_images
        Reference image and the source images (grey or RGB; RGB is converted to luma). Each image's size
        must match its camera's ``width`` x ``height``.
    ref_cam, src_cams
        :class:`~stereo.geometry.camera.Camera` of the reference and of each source.
    depths
        ``(D,)`` plane depths in the reference camera (units of the cameras' ``t``), strictly monotonic;
        see :func:`stereo.geometry.homography.depth_planes`.
    cost, window
        Matching cost and odd window size in pixels (module docstring).
    aggregate, k
        ``"sum"`` or ``"best-k"`` (with ``k`` of the sources, default ``ceil(N / 2)``).
    min_views
        Hypotheses seen by fewer source views get the maximum cost :func:`sweep_max_cost`.
    normals
        Extra plane families (reference-frame normals), besides fronto-parallel planes.
    progress
        ``progress(done, total, label)``: called with 0 first, then after each block of planes with the
        planes finished so far of ``total = D * (1 + len(normals))``.
    out : (volume, valid_count), optional
        Writeable C-contiguous float32 and uint8 ``(H, W, D)`` arrays to write the result into (returned),
        e.g. buffers kept between the views of a set (their pages are then not faulted in again).

    Returns
    -------
    volume : float32 ``(H, W, D)``
        ``volume[r, c, k]`` = cost of depth ``depths[k]`` at pixel (r, c); lower is better.
    valid_count : uint8 ``(H, W, D)``
        Number of source views that see each hypothesis (of the winning plane family).
    """
    from . import _sweep_nb as K

    code = check_choice(cost, "cost", SWEEP_COSTS).code
    agg = check_choice(aggregate, "aggregate", SWEEP_AGGREGATES)
    win = check_window(window, "window")
    if cost.lower() == "ad":
        win = 1
    if code in (K.COST_CENSUS, K.COST_AD_CENSUS) and win < 3:
        raise InputError(f"window must be at least 3 for the {cost.lower()} cost, got {win}")
    ref_cam = _check_camera(ref_cam, "ref_cam")
    ref = as_gray(as_image(ref_image, "ref_image"))
    if ref.shape != (ref_cam.height, ref_cam.width):
        raise InputError(f"ref_image must have the size of its camera {ref_cam.width}x{ref_cam.height}, "
                         f"got {ref.shape[1]}x{ref.shape[0]}")
    src_images = list(src_images)
    src_cams = list(src_cams)
    if len(src_images) != len(src_cams):
        raise InputError(f"src_images and src_cams must have the same length, got {len(src_images)} and {len(src_cams)}")
    S = len(src_images)
    if S < 1:
        raise InputError("src_images must hold at least one source view, got none")
    if S > 255:
        raise InputError(f"at most 255 source views are supported, got {S}")
    srcs = []
    for i, (img, cam) in enumerate(zip(src_images, src_cams)):
        cam = _check_camera(cam, f"src_cams[{i}]")
        g = as_gray(as_image(img, f"src_images[{i}]"))
        if g.shape != (cam.height, cam.width):
            raise InputError(f"src_images[{i}] must have the size of its camera {cam.width}x{cam.height}, "
                             f"got {g.shape[1]}x{g.shape[0]}")
        srcs.append(g)
    min_views = check_int(min_views, "min_views", minimum=1, maximum=S)
    kbest = S
    if agg == K.AGG_BESTK:
        kbest = math.ceil(S / 2) if k is None else check_int(k, "k", minimum=1, maximum=S)
    d = _check_depths(depths)
    D = d.size
    H, W = ref.shape
    maxcost = np.float32(sweep_max_cost(cost, win))
    from .census import AD_CENSUS_LAMBDAS

    lam_ad, lam_census = (float(v) for v in AD_CENSUS_LAMBDAS)

    nthreads = K.num_threads()
    rad = win // 2
    # per task (tile buffers, a few hundred kB at most) and the reference statistics of ZNCC (20 B a pixel)
    per_thread = (K.TILE_H + 2 * rad) * (K.TILE_W + 2 * rad) * 12 + K.TILE_H * K.TILE_W * S * 5 + 4096
    fam_list = [(np.array([0.0, 0.0, 1.0]), d)] + [_family(ref_cam, n, d) for n in (normals or [])]
    check_memory(H * W * D * 5 * (2 if len(fam_list) > 1 else 1) + nthreads * per_thread
                 + (H * W * 20 if code == K.COST_ZNCC else 0),
                 f"a sweep volume of {W}x{H}x{D} planes", hint="use fewer planes or smaller images")

    hs = max(2, max(g.shape[0] for g in srcs))  # at least 2 x 2: the bilinear reads of the kernel
    ws = max(2, max(g.shape[1] for g in srcs))
    stack = np.zeros((S, hs, ws), dtype=np.float32)
    sizes = np.zeros((S, 2), dtype=np.int64)
    for i, g in enumerate(srcs):
        stack[i, : g.shape[0], : g.shape[1]] = g
        sizes[i] = g.shape
    flat = stack.reshape(S, hs * ws)  # row-major, row stride ws (the kernel reads cells by flat index)
    Kinv_T = np.linalg.inv(ref_cam.K).T

    if code == K.COST_ZNCC:  # reference window statistics, once for all planes and views
        nfull = np.empty((H, W), dtype=np.float32)
        rsum = np.empty((H, W), dtype=np.float64)
        rvar = np.empty((H, W), dtype=np.float64)
        K._ref_stats(ref, rad, nfull, rsum, rvar)
    else:
        nfull = np.zeros((1, 1), dtype=np.float32)
        rsum = np.zeros((1, 1), dtype=np.float64)
        rvar = np.zeros((1, 1), dtype=np.float64)

    if out is None:
        vol = np.empty((H, W, D), dtype=np.float32)
        cnt = np.empty((H, W, D), dtype=np.uint8)
    else:
        vol, cnt = _check_out(out, (H, W, D))
    done = 0
    # blocks of planes between progress reports: multiples of 8 (half a cache line of the volume)
    block = D if progress is None else 8 * max(1, -(-D // 128))
    total = D * len(fam_list)
    if progress is not None:
        progress(0, total, "sweeping planes")
    for fi, (n, off) in enumerate(fam_list):
        homs = np.empty((S, D, 3, 3), dtype=np.float64)
        for i, cam in enumerate(src_cams):
            R_rel, t_rel = relative_pose(ref_cam, cam)
            homs[i] = sweep_homographies(ref_cam.K, cam.K, R_rel, t_rel, n, off)
        avec = np.ascontiguousarray((Kinv_T @ n)[None, :] / off[:, None])  # 1/z = a . (u, v, 1)
        shift = row_shift_flags(homs, avec, H, W, rad)
        if fi == 0:
            tv, tc = vol, cnt
        else:
            tv = np.empty((H, W, D), dtype=np.float32)
            tc = np.empty((H, W, D), dtype=np.uint8)
        for k0 in range(0, D, block):
            k1 = min(D, k0 + block)
            K._sweep_tiles(ref, flat, ws, sizes, homs, shift, avec, k0, k1, code, rad, agg, kbest, min_views, maxcost,
                           nfull, rsum, rvar, tv, tc, lam_ad, lam_census)
            done += k1 - k0
            if progress is not None:
                progress(done, total, "sweeping planes")
        if fi > 0:
            K._merge_direction(vol, cnt, tv, tc, avec, np.ascontiguousarray(1.0 / d), maxcost)
    return vol, cnt
