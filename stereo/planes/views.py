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
from .engine import Geometry, Settings, features, halve, init_planes, iterate, plane_costs, plane_values, upsample_planes
from .pair import check_iterations, check_seed

__all__ = ["patchmatch_views", "ViewPlanes", "MVS_SETTINGS", "VIEWS_DEFAULTS", "MIN_LEVEL_SIDE"]

#: defaults of :func:`patchmatch_views`: coarse to fine over three sizes (as ACMM: Xu & Tao, "Multi-Scale
#: Geometric Consistency Guided Multi-View Stereo", CVPR 2019), 2 iterations on each half-size level and 1 at
#: full size (docs/sweep.md has the measurements)
VIEWS_DEFAULTS = dict(iterations=1, scales=3, coarse_iterations=2)
#: a pyramid level is added only while the shorter side of the image it halves has at least this many
#: pixels (so that the 11 x 11 window still sees structure)
MIN_LEVEL_SIDE = 128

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


def patchmatch_views(ref_image, src_images: Sequence, ref_cam: Camera, src_cams: Sequence[Camera], *,
                     depth_range: tuple[float, float], iterations: int = VIEWS_DEFAULTS["iterations"],
                     topk: int | None = None, seed: int = 0, settings: Settings = MVS_SETTINGS,
                     init: np.ndarray | None = None, progress: Callable[[int, int, str], None] | None = None,
                     scales: int = VIEWS_DEFAULTS["scales"],
                     coarse_iterations: int = VIEWS_DEFAULTS["coarse_iterations"]) -> ViewPlanes:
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
        Red + black passes of propagation and refinement at full size, in [1, 1000] (without a pyramid 3 to
        5 suffice; Galliani et al. use 8 with fewer candidates).
    topk
        Source views averaged per pixel and plane (the best ones for that plane); default half of them,
        rounded up.
    seed
        Non-negative integer seed of the random initialisation and perturbations.
    settings
        :class:`stereo.planes.engine.Settings` (window, sampling step, cost parameters).
    init
        Optional ``(H, W, 4)`` starting planes of the full-size view (e.g. from a previous pass); default
        random (no pyramid is built then).
    progress
        ``progress(done, total, label)`` at the start (0), after the initialisation and every iteration.
    scales
        Pyramid levels in [1, 8] (1 = full size only): each coarser level halves the images and cameras
        (:meth:`Camera.scaled`), as long as the image it halves has a shorter side of at least
        :data:`MIN_LEVEL_SIDE` pixels; the coarsest level starts from random planes, every level runs its
        iterations and hands its planes up (:func:`stereo.planes.engine.upsample_planes`).
    coarse_iterations
        Iterations on each coarser level, in [1, 1000].

    Returns
    -------
    :class:`ViewPlanes`
    """
    t0 = time.perf_counter()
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
    nsc = check_int(scales, "scales", minimum=1, maximum=8)
    cits = check_iterations(coarse_iterations, "coarse_iterations")
    pyr = [(fr, stack, ref_cam, cams, geom)]  # features, source features, cameras, geometry per level
    small_ref, small_srcs = ref_image, srcs
    while init is None and len(pyr) < nsc and min(pyr[-1][2].height, pyr[-1][2].width) >= MIN_LEVEL_SIDE:
        rc2, sc2 = pyr[-1][2].scaled(0.5), [c.scaled(0.5) for c in pyr[-1][3]]
        small_ref = halve(small_ref, (rc2.width, rc2.height))
        small_srcs = [halve(im, (c.width, c.height)) for im, c in zip(small_srcs, sc2)]
        rel = [relative_pose(rc2, c) for c in sc2]
        g2 = Geometry.posed(rc2.K, [c.K for c in sc2], [p[0] for p in rel], [p[1] for p in rel], topk=k)
        pyr.append((features(small_ref), np.ascontiguousarray(np.stack([features(im) for im in small_srcs]),
                                                             dtype=np.float32), rc2, sc2, g2))
    total = its + cits * (len(pyr) - 1) + 1
    done = 0
    if progress is not None:
        progress(0, total, "patchmatch init")
    planes = None
    t1 = time.perf_counter()
    for level in range(len(pyr) - 1, -1, -1):
        lf, ls, lc, _, lg = pyr[level]
        if planes is None and init is None:
            planes, costs = init_planes(lf, ls, lg, lo=near, hi=far, seed=sd, view=0, settings=st)
            done += 1
        else:
            if planes is None:
                planes = np.ascontiguousarray(init, dtype=np.float32).copy()
                if planes.shape != (H, W, 4):
                    raise InputError(f"init must be a ({H}, {W}, 4) plane map, got {planes.shape}")
                done += 1
            else:
                planes = upsample_planes(planes, lf.shape[:2], K_from=pyr[level + 1][2].K, K_to=lc.K)
            np.clip(planes[:, :, 3], near, far, out=planes[:, :, 3])
            costs = plane_costs(lf, ls, lg, planes, settings=st)
        if level == len(pyr) - 1:
            t1 = time.perf_counter()
            if progress is not None:
                progress(done, total, "patchmatch propagation")
        for it in range(its if level == 0 else cits):
            iterate(lf, ls, lg, planes, costs, lo=near, hi=far, it=1000 * level + it, seed=sd, view=0, settings=st)
            done += 1
            if progress is not None:
                progress(done, total, "patchmatch propagation")
    t2 = time.perf_counter()
    worst = (1.0 - st.alpha) * st.tau_c + st.alpha * st.tau_g
    opts = dict(iterations=its, topk=k, seed=sd, window=st.window, step=st.step, gamma=st.gamma, alpha=st.alpha,
                tau_c=st.tau_c, tau_g=st.tau_g, n_refine=st.n_refine, depth_range=(near, far),
                init="given" if init is not None else "random", scales=len(pyr), coarse_iterations=cits)
    return ViewPlanes(planes=planes, costs=costs, worst=float(worst), options=opts,
                      timings={"init": t1 - t0, "propagate": t2 - t1, "total": t2 - t0})
