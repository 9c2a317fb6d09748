"""The posed-views front end of the plane engine: PatchMatch multi-view stereo.

Every pixel of the reference view holds a plane (camera-frame unit normal and depth at the pixel). A plane
is scored in each source view through the homography it induces (the pixel's own slanted plane, not a
fronto-parallel one: :class:`stereo.planes.engine.Geometry` ``.posed``), with the engine's
adaptive-support-weight window cost, and the costs of the source views are aggregated by per-pixel view
selection: the mean of the ``topk`` best views for that plane (best-k; Kang, Szeliski & Chai 2001, as in
Galliani, Lasinger & Schindler, "Massively parallel multiview stereopsis by surface normal diffusion",
ICCV 2015, and in the spirit of the pixelwise view selection of Schönberger et al., ECCV 2016). The red-black
checkerboard propagation, the plane perturbations and the sub-pixel sampling are the engine's (one copy
for both front ends), so the result is the same for any thread count.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .._validate import check_int
from ..errors import InputError
from ..geometry.camera import Camera, relative_pose
from .engine import Geometry, Settings, features, init_planes, iterate, plane_costs, plane_values
from .pair import check_iterations, check_seed

__all__ = ["patchmatch_views", "ViewPlanes", "MVS_SETTINGS", "upsample_planes"]

#: half-size levels solved before the full-size image (coarse to fine, as ACMM: Xu & Tao, "Multi-Scale
#: Geometric Consistency Guided Multi-View Stereo", CVPR 2019), and the fewest pixels a level's shorter
#: side may have. Measured (bench/bench_mvs.py): Tsukuba five views bad-1 4.99 -> 4.50, 7-Scenes frame 50
#: AbsRel 0.184 -> 0.179, templeRing view 20 in about half the time
PYRAMID = 2
PYRAMID_MIN_SIDE = 64

#: engine settings of the multi-view front end: an 11 x 11 window sampled every other pixel (COLMAP and
#: Gipuma use 11 x 11 windows), weaker colour weights and a larger colour share than the pair's: on a
#: rendered five-view scene (120 x 90) the true depth is the cost minimum of a fronto-parallel window at
#: 45 of 60 sample pixels against 27 with the pair settings, and 79 % of the pixels come within 2 % of the
#: true depth after 4 iterations against 58 %
MVS_SETTINGS = Settings(window=11, step=2, gamma=30.0, alpha=0.3, tau_c=30.0, tau_g=10.0)


@dataclass
class ViewPlanes:
    """Plane map of one reference view (:func:`patchmatch_views`).

    ``planes``: float32 ``(H, W, 4)`` camera-frame unit normal (facing the camera) and depth per pixel;
    ``costs``: float32 ``(H, W)`` aggregated window cost of each pixel's plane; ``worst``: the cost of a
    window that no source sees (the truncation cost); ``options``: the settings used; ``timings``: seconds
    per stage and ``"total"``.
    """

    planes: np.ndarray
    costs: np.ndarray
    worst: float
    options: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def depth(self) -> np.ndarray:
        """float32 ``(H, W)`` depth of every pixel's plane."""
        return plane_values(self.planes)

    @property
    def normals(self) -> np.ndarray:
        """float32 ``(H, W, 3)`` camera-frame unit normals."""
        return np.ascontiguousarray(self.planes[:, :, :3])


def _halved(img, cam: Camera) -> np.ndarray:
    """An image resized to the size of ``cam`` (a halved camera) by pixel-area averaging."""
    import cv2

    a = np.ascontiguousarray(img, np.float32)
    return cv2.resize(a, (cam.width, cam.height), interpolation=cv2.INTER_AREA)


def upsample_planes(planes: np.ndarray, cam_from: Camera, cam_to: Camera) -> np.ndarray:
    """A plane map of one camera carried to another size of it (:meth:`Camera.scaled`).

    Each pixel takes the plane of the nearest pixel of ``planes`` (the camera-frame normal is the same at
    every size) with that plane's depth along its own viewing ray; the source pixel's depth where the plane
    is seen edge-on there.

    Parameters
    ----------
    planes : numpy.ndarray, float32, shape (h, w, 4)
        Normal and depth per pixel of ``cam_from``.
    cam_from, cam_to : Camera
        The camera of ``planes`` and the camera of the result (same pose, another size).

    Returns
    -------
    numpy.ndarray, float32, shape (cam_to.height, cam_to.width, 4)
    """
    h, w = planes.shape[:2]
    H, W = cam_to.height, cam_to.width
    xs = np.clip(np.rint((np.arange(W) + 0.5) * (w / W) - 0.5), 0, w - 1).astype(np.int64)
    ys = np.clip(np.rint((np.arange(H) + 0.5) * (h / H) - 0.5), 0, h - 1).astype(np.int64)
    P = planes[ys[:, None], xs[None, :]].astype(np.float64)
    n = P[..., :3]
    ones = np.ones((H, W))
    ray_from = np.stack([np.broadcast_to(xs[None, :], (H, W)), np.broadcast_to(ys[:, None], (H, W)), ones], -1)
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    ray_to = np.stack([u, v, ones], -1)
    d0 = P[..., 3] * np.einsum("hwc,hwc->hw", n, ray_from @ np.linalg.inv(cam_from.K).T)  # n . X0
    den = np.einsum("hwc,hwc->hw", n, ray_to @ np.linalg.inv(cam_to.K).T)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = d0 / den
    bad = ~((den < 0) & (d0 < 0) & np.isfinite(depth))
    depth[bad] = P[..., 3][bad]
    out = P.astype(np.float32)
    out[..., 3] = depth
    return out


def patchmatch_views(ref_image, src_images: Sequence, ref_cam: Camera, src_cams: Sequence[Camera], *,
                     depth_range: tuple[float, float], iterations: int = 3, topk: int | None = None,
                     seed: int = 0, settings: Settings = MVS_SETTINGS, init: np.ndarray | None = None,
                     progress: Callable[[int, int, str], None] | None = None, pyramid: int = PYRAMID,
                     fine_iterations: int = 1) -> ViewPlanes:
    """Slanted-plane PatchMatch depth and normals of a reference view against posed source views.

    Parameters
    ----------
    ref_image, src_images
        ``(H, W)`` / ``(H, W, 3)`` images in [0, 255]; the source images must share one size.
    ref_cam, src_cams
        Their :class:`~stereo.geometry.camera.Camera`.
    depth_range
        ``(near, far)``: depths are drawn and kept in this range.
    iterations
        Red + black passes of propagation and refinement (3 to 5 suffice; Galliani et al. use 8 with
        fewer candidates).
    topk
        Source views averaged per pixel and plane (the best ones for that plane); default half of them,
        rounded up.
    seed
        Non-negative integer seed of the random initialisation and perturbations.
    settings
        :class:`stereo.planes.engine.Settings` (window, sampling step, cost parameters).
    init
        Optional ``(H, W, 4)`` starting planes (e.g. from a previous pass); default random.
    progress
        ``progress(done, total, label)`` after the initialisation and every iteration (of the full-size
        level).
    pyramid
        Coarse to fine: the images (and cameras, :meth:`Camera.scaled`) are halved up to ``pyramid`` times,
        as long as the shorter side keeps :data:`PYRAMID_MIN_SIDE` pixels; the coarsest level runs the random
        initialisation and ``iterations``, each finer level starts from the planes of the level below
        (:func:`upsample_planes`) and runs ``fine_iterations``. 0 = full size only. Ignored with ``init``.
    fine_iterations
        Iterations of every level above the coarsest (>= 1).

    Returns
    -------
    :class:`ViewPlanes`
    """
    t0 = time.perf_counter()
    given = init is not None
    if not isinstance(ref_cam, Camera) or any(not isinstance(c, Camera) for c in src_cams):
        raise InputError("ref_cam and src_cams must be stereo.geometry.camera.Camera objects")
    srcs = list(src_images)
    cams = list(src_cams)
    if not srcs or len(srcs) != len(cams):
        raise InputError(f"src_images and src_cams must hold the same positive number of views, got {len(srcs)} "
                         f"and {len(cams)}")
    near, far = (float(v) for v in depth_range)
    if not (near > 0 and far > near and math.isfinite(far)):
        raise InputError(f"depth_range must have 0 < near < far, got near={near:g}, far={far:g}")
    its = check_iterations(iterations)
    sd = check_seed(seed)
    st = settings.checked()
    fr = features(ref_image)
    H, W = fr.shape[:2]
    if (H, W) != (ref_cam.height, ref_cam.width):
        raise InputError(f"ref_image is {W}x{H}, its camera says {ref_cam.width}x{ref_cam.height}")
    fs = [features(s) for s in srcs]
    shp = {f.shape for f in fs}
    if len(shp) != 1:
        raise InputError(f"the source images must share one size, got {sorted({(s[1], s[0]) for s in shp})}")
    for i, (f, c) in enumerate(zip(fs, cams)):
        if f.shape[:2] != (c.height, c.width):
            raise InputError(f"src_images[{i}] is {f.shape[1]}x{f.shape[0]}, its camera says {c.width}x{c.height}")
    S = len(fs)
    k = (S + 1) // 2 if topk is None else int(topk)
    if not 1 <= k <= S:
        raise InputError(f"topk must be between 1 and the number of source views {S}, got {topk}")
    poses = [relative_pose(ref_cam, c) for c in cams]
    geom = Geometry.posed(ref_cam.K, [c.K for c in cams], [p[0] for p in poses], [p[1] for p in poses], topk=k)
    stack = np.ascontiguousarray(np.stack(fs), dtype=np.float32)
    levels = check_int(pyramid, "pyramid", minimum=0, maximum=8)
    fits = check_int(fine_iterations, "fine_iterations", minimum=1, maximum=100)
    level = 0
    if init is None and levels > 0 and min(H, W) // 2 >= PYRAMID_MIN_SIDE:
        rc2 = ref_cam.scaled(0.5)
        sc2 = [c.scaled(0.5) for c in cams]
        low = patchmatch_views(_halved(ref_image, rc2), [_halved(im, c) for im, c in zip(srcs, sc2)], rc2, sc2,
                               depth_range=(near, far), iterations=its, topk=k, seed=sd, settings=st,
                               pyramid=levels - 1, fine_iterations=fits)
        init = upsample_planes(low.planes, rc2, ref_cam)
        level = low.options["levels"]
        its = fits
    total = its + 1
    if progress is not None:
        progress(0, total, "patchmatch init")
    if init is None:
        planes, costs = init_planes(fr, stack, geom, lo=near, hi=far, seed=sd, view=level, settings=st)
    else:
        planes = np.ascontiguousarray(init, dtype=np.float32).copy()
        if planes.shape != (H, W, 4):
            raise InputError(f"init must be a ({H}, {W}, 4) plane map, got {planes.shape}")
        np.clip(planes[:, :, 3], near, far, out=planes[:, :, 3])
        costs = plane_costs(fr, stack, geom, planes, settings=st)
    t1 = time.perf_counter()
    if progress is not None:
        progress(1, total, "patchmatch propagation")
    for it in range(its):
        iterate(fr, stack, geom, planes, costs, lo=near, hi=far, it=it, seed=sd, view=level, settings=st)
        if progress is not None:
            progress(it + 2, total, "patchmatch propagation")
    t2 = time.perf_counter()
    worst = (1.0 - st.alpha) * st.tau_c + st.alpha * st.tau_g
    opts = dict(iterations=its, topk=k, seed=sd, window=st.window, step=st.step, gamma=st.gamma, alpha=st.alpha,
                tau_c=st.tau_c, tau_g=st.tau_g, n_refine=st.n_refine, depth_range=(near, far),
                init="random" if level == 0 and not given else ("coarse" if level else "given"),
                levels=level + 1, fine_iterations=fits)
    return ViewPlanes(planes=planes, costs=costs, worst=float(worst), options=opts,
                      timings={"init": t1 - t0, "propagate": t2 - t1, "total": t2 - t0})
