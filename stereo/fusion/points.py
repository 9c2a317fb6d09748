"""Consistency-checked fusion of depth maps into a point cloud.

In the manner of COLMAP's ``stereo_fusion`` (Schönberger, Zheng, Pollefeys & Frahm, "Pixelwise view
selection for unstructured multi-view stereo", ECCV 2016, section 5) and of the depth-map merging of
Merrell et al. ("Real-time visibility-based fusion of depth maps", ICCV 2007): a pixel of a depth map
becomes a point only where at least ``min_views`` *other* depth maps confirm it. View ``j`` confirms pixel
``p`` of view ``i`` (depth ``z``, world point ``X``) when, at the pixel ``q`` of ``j`` nearest the
projection of ``X``,

* the depth of ``j`` agrees with the depth of ``X`` in ``j`` within ``max_depth_error`` (relative; COLMAP
  default 1 %),
* ``q`` back-projected with that depth projects into ``i`` within ``max_reproj_error`` pixels of ``p``
  (COLMAP default 2 px),
* and, with normals (given, or estimated with ``depth_normals``), the two normals differ by at most
  ``max_normal_error`` degrees (COLMAP default 10) plus the angle between the two views' rays at ``X``.

The normal test applies to given normals, or, with ``depth_normals=True``, to those of the depth maps
themselves (central differences of the back-projected 4-neighbours, as
:func:`stereo.geometry.depthmap.depth_normals`). A pixel whose normal cannot be estimated (on the image
border, next to an invalid pixel, or across a depth jump of more than 5 %) then neither emits nor confirms a
point, and a view sees through a point only where its 4-neighbours do too: at depth edges, where a pixel's
depth mixes two surfaces and a calibration error of a pixel turns a point on the surface into a see-through,
nothing counts. Normals estimated from depth maps that were smoothed toward fronto-parallel planes (SGM, plane
sweeps) lean toward their own camera's line of sight, so two views' estimates of one surface differ by up to
the angle between their rays; hence that angle is added to the tolerance (with a fixed 10 degrees, without the
see-through rule and with the confirming pixels used up, as before, the 16 views of templeSparseRing, 22.5
degrees apart, kept 62.5 % of the visible surface covered instead of 70.6 %). ``max_normal_error`` 180 turns
the test off. Measured on the default sweep's depth maps of ``bench/bench_mvs.py --part temple``, with its
scoring: ``depth_normals`` takes templeRing from 98.0 % inside the visual hull / 80.2 % of its visible surface
covered to 98.1 % / 80.6 %, and templeSparseRing from 98.5 % / 71.5 % to 98.6 % / 71.1 %;
but on 13 frames of 7-Scenes, whose sweep depth maps are far noisier (about 12 % mean relative error), the
normals disagree, and the cloud keeps 37.5 % of the sensor's points within 5 cm instead of 57.3 %. So it is off
by default: for clean depth maps of a well-calibrated set.

View ``j`` contradicts ``p`` when its depth at ``q`` lies beyond the depth of ``X`` in ``j`` by more than
``max_depth_error``: ``j`` saw through ``X``, so ``X`` lies in space that ``j`` observed as empty (a
free-space violation, in Merrell et al.'s terms). A point is kept only when its confirming views are at least
``free_space`` times its contradicting ones (default 1: no more views against than for; 0 = no test).
Wrong depths that some views confirm by chance (more often, the more views there are) are contradicted by
the views that see the true surface behind them. On templeRing (47 views) the test takes the fused cloud
inside the visual hull from 93.1 % to 95.9 % of the points, at 1.2 points of coverage
(``bench/bench_mvs.py --part temple``). Pixels without depth that saw *no* surface (``empty``, e.g. an
unlit black background) are free space along their whole ray: they contradict every point that projects
into them. Before, such points lay in front of nothing that any view measured, and so nothing contradicted
them (templeRing: the columns' gaps, the points fattened into them).

The emitted point, colour and normal are the means over ``p`` and its confirming pixels. Those pixels are
not used up: each pixel that passes the tests emits its own point, so the cloud holds a surface point about once
per view that sees and confirms it, and does not depend on the order of the views. Using the confirming pixels
up, as COLMAP's fusion does (and this one did), merges the cloud but made it depend on that order and moved
points off the surface: on templeRing (47 views) the cloud now lies 98.0 % inside the visual hull and covers
80.2 % of its visible surface, against 97.0 % / 79.1 % with the pixels used up; templeSparseRing 98.5 % / 71.5 %
against 98.1 % / 70.6 %; 13 frames of 7-Scenes 6.3 cm median distance to the sensor's points against 6.4 cm,
the same completeness. The clouds have 2-6 times the points (templeRing 3.5 M against 0.58 M), and fusion
takes longer (every pixel is tested).
Masks (per view, True = keep) and a world bounding box restrict the result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .._validate import check_bbox, check_float, check_int, check_memory
from ..errors import InputError
from ..geometry.camera import Camera
from ..geometry.depthmap import NORMAL_MAX_REL

__all__ = ["fuse_depth_points", "PointCloud", "FUSION_DEFAULTS"]

#: COLMAP stereo_fusion's defaults (max_reproj_error, max_depth_error, max_normal_error), min_views and the
#: free-space test's ratio (module docstring). One confirming view is enough once the free-space test is on:
#: the default sweep's depth maps of templeSparseRing (16 views) fuse to 98.5 % inside the visual hull and
#: 71.5 % of its visible surface covered with ``min_views`` 1, against 98.7 % / 69.6 % with 2; templeRing
#: (47 views) 98.0 % / 80.2 % against 98.1 % / 80.2 % (``bench/bench_mvs.py --part temple``)
FUSION_DEFAULTS = dict(min_views=1, max_reproj_error=2.0, max_depth_error=0.01, max_normal_error=10.0,
                       free_space=1.0)


@dataclass
class PointCloud:
    """Result of :func:`fuse_depth_points`.

    ``points``: float32 ``(N, 3)`` world points. ``colors``: uint8 ``(N, 3)`` or None. ``normals``: float32
    ``(N, 3)`` world unit normals or None. ``support``: int32 ``(N,)`` number of pixels averaged into each
    point (the confirming views plus one). ``views``: int32 ``(N,)`` index of the view that emitted it.
    ``options``: the settings used; ``timings``: seconds per stage and ``"total"``.
    """

    points: np.ndarray
    colors: np.ndarray | None
    normals: np.ndarray | None
    support: np.ndarray
    views: np.ndarray
    options: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def write(self, path, *, overwrite: bool = False) -> None:
        """Write the cloud as a binary PLY (colours and normals when present).

        Parameters
        ----------
        path
            Output ``.ply`` path (written atomically).
        overwrite
            Replace an existing file.
        """
        from ..io.ply import write_ply

        write_ply(path, self.points, self.colors, normals=self.normals, overwrite=overwrite)


def _cam_row(c: Camera) -> np.ndarray:
    K = c.K
    return np.concatenate([[K[0, 0], K[1, 1], K[0, 2], K[1, 2], K[0, 1]], c.R.reshape(-1), c.t])


def _view_mask(seq, what: str, i: int, shape: tuple, name) -> np.ndarray | None:
    """Entry ``i`` of a per-view mask sequence as bool ``shape`` (a 3-channel mask: any channel), None when
    absent; a mask of another size is refused."""
    if seq is None or list(seq)[i] is None:
        return None
    m = np.asarray(list(seq)[i])
    if m.ndim == 3:
        m = m.any(axis=2)
    if m.shape != shape:
        raise InputError(f"{what}[{i}] is {m.shape[1] if m.ndim > 1 else '?'}x{m.shape[0]} but depth map "
                         f"{i} ({name!r}) is {shape[1]}x{shape[0]}")
    return m.astype(bool)


def fuse_depth_points(depths: Sequence[np.ndarray], cameras: Sequence[Camera], *, images=None, masks=None,
                      empty=None, normals=None, depth_normals: bool = False, bbox=None,
                      min_views: int = FUSION_DEFAULTS["min_views"],
                      max_reproj_error: float = FUSION_DEFAULTS["max_reproj_error"],
                      max_depth_error: float = FUSION_DEFAULTS["max_depth_error"],
                      max_normal_error: float = FUSION_DEFAULTS["max_normal_error"],
                      free_space: float = FUSION_DEFAULTS["free_space"],
                      progress: Callable[[int, int, str], None] | None = None) -> PointCloud:
    """Fuse depth maps into one point cloud, keeping only points confirmed by other views (module docstring).

    Parameters
    ----------
    depths
        One float ``(H_v, W_v)`` depth map (camera z, NaN / inf / <= 0 = invalid) per view.
    cameras
        One :class:`~stereo.geometry.camera.Camera` per depth map, of the depth map's size.
    images
        Optional colour (or grey) images ``(H_v, W_v[, 3])`` in [0, 255], one per view.
    masks
        Optional boolean masks ``(H_v, W_v)`` (True = keep), one per view (None entries keep all).
    empty
        Optional boolean masks ``(H_v, W_v)``, one per view (None entries: none): True where a pixel without
        depth saw no surface at all (free space along its whole ray, as an unlit background), so that it
        contradicts every point projecting into it (with ``free_space`` > 0). Pixels with a valid depth, or
        outside the view's ``masks``, are not affected.
    normals
        Optional camera-frame unit normals ``(H_v, W_v, 3)`` per view (NaN = unknown, agrees with none), enabling
        the normal test.
    depth_normals
        Without ``normals``: estimate them from the depth maps, with the edge rules of the module docstring
        (off by default: it helps clean depth maps and costs noisy ones much of their completeness).
    bbox
        Optional world box ``((xmin, ymin, zmin), (xmax, ymax, zmax))``: points outside are dropped.
    min_views
        Other depth maps that must confirm a point (at most the number of maps minus one).
    max_reproj_error, max_depth_error, max_normal_error
        Pixels, relative depth, degrees (COLMAP's defaults 2, 0.01, 10; the normal tolerance grows by the angle
        between the two views' rays; 180 = no normal test).
    free_space
        Keep a point only when the views confirming it are at least this many times the views that see
        through it (module docstring); 0 turns the test off.
    progress
        ``progress(done, total, label)`` called before each view (done = views finished) and at the end.

    Returns
    -------
    :class:`PointCloud`
    """
    from . import _points_nb as K

    t0 = time.perf_counter()
    dl = list(depths)
    cl = list(cameras)
    V = len(dl)
    if V != len(cl):
        raise InputError(f"depths and cameras must have the same count, got {len(dl)} depth maps and {len(cl)} cameras")
    if V < 2:
        raise InputError(f"point fusion needs at least 2 depth maps, got {V}")
    min_views = check_int(min_views, "min_views", minimum=1)
    if min_views > V - 1:
        raise InputError(f"min_views must be at most the number of other depth maps ({V - 1} for {V} maps), "
                         f"got {min_views}")
    rep = check_float(max_reproj_error, "max_reproj_error", minimum=0.0, strict_min=True)
    rel = check_float(max_depth_error, "max_depth_error", minimum=0.0, strict_min=True)
    ang = check_float(max_normal_error, "max_normal_error", minimum=0.0, maximum=180.0)
    fsr = check_float(free_space, "free_space", minimum=0.0)
    box = check_bbox(bbox) if bbox is not None else None
    if not isinstance(depth_normals, (bool, np.bool_)):
        raise InputError(f"depth_normals must be True or False, got {depth_normals!r}")
    shapes = []
    for i, (d, c) in enumerate(zip(dl, cl)):
        if not isinstance(c, Camera):
            raise InputError(f"cameras[{i}] must be a Camera, got {type(c).__name__}")
        a = np.asarray(d)
        if a.ndim != 2:
            raise InputError(f"depths[{i}] must be a 2-D depth map, got shape {a.shape}")
        if a.shape != (c.height, c.width):
            raise InputError(f"depths[{i}] is {a.shape[1]}x{a.shape[0]} but its camera {c.name!r} is "
                             f"{c.width}x{c.height}")
        shapes.append(a.shape)
    for what, seq in (("images", images), ("masks", masks), ("empty", empty), ("normals", normals)):
        if seq is not None and len(list(seq)) != V:
            raise InputError(f"{what} must have one entry per depth map ({V}), got {len(list(seq))}")
    Hm = max(s[0] for s in shapes)
    Wm = max(s[1] for s in shapes)
    has_colors = images is not None
    has_normals = normals is not None
    per_px = 4 + 1 + (3 if has_colors else 0) + (12 if has_normals else 0)
    check_memory(float(V) * Hm * Wm * per_px + Hm * Wm * 40, f"point fusion of {V} depth maps of {Wm}x{Hm}",
                 hint="fuse fewer or smaller depth maps")
    stack = np.full((V, Hm, Wm), np.nan, np.float32)
    sizes = np.zeros((V, 2), np.int64)
    cols = np.zeros((V, Hm, Wm, 3) if has_colors else (1, 1, 1, 3), np.uint8)
    nrm = np.zeros((V, Hm, Wm, 3) if has_normals else (1, 1, 1, 3), np.float32)
    for i, d in enumerate(dl):
        h, w = shapes[i]
        a = np.asarray(d, np.float32)
        a = np.where(np.isfinite(a) & (a > 0), a, np.nan)
        e = _view_mask(empty, "empty", i, a.shape, cl[i].name)
        if e is not None:
            a = np.where(e & np.isnan(a), np.float32(np.inf), a)  # +inf: the kernel's "saw nothing"
        m = _view_mask(masks, "masks", i, a.shape, cl[i].name)
        if m is not None:
            a = np.where(m, a, np.nan)
        stack[i, :h, :w] = a
        sizes[i] = (h, w)
        if has_colors:
            img = np.asarray(list(images)[i], np.float32)
            if img.shape[:2] != (h, w):
                raise InputError(f"images[{i}] is {img.shape[1]}x{img.shape[0]} but depth map {i} is {w}x{h}")
            if img.ndim == 2:
                img = np.repeat(img[..., None], 3, axis=2)
            cols[i, :h, :w] = np.clip(np.rint(img[..., :3]), 0, 255).astype(np.uint8)
        if has_normals:
            n = np.asarray(list(normals)[i], np.float32)
            if n.shape != (h, w, 3):
                raise InputError(f"normals[{i}] must be {h}x{w}x3, got {'x'.join(map(str, n.shape))}")
            nrm[i, :h, :w] = np.nan_to_num(n)
    camr = np.stack([_cam_row(c) for c in cl]).astype(np.float64)
    centres = np.stack([c.center for c in cl]).astype(np.float64)
    estimate = bool(depth_normals) and not has_normals and ang < 180.0  # the normals of the depth maps
    with_normals = has_normals or estimate
    out_xyz = np.empty((Hm, Wm, 3), np.float64)
    out_nrm = np.empty((Hm, Wm, 3), np.float64)
    out_rgb = np.empty((Hm, Wm, 3), np.float64)
    out_n = np.empty((Hm, Wm), np.int32)
    cos0, sin0 = float(np.cos(np.radians(ang))), float(np.sin(np.radians(ang)))
    pts, rgbs, nrms, sup, vid = [], [], [], [], []
    t1 = time.perf_counter()
    for i in range(V):
        if progress is not None:
            progress(i, V, f"fusing {cl[i].name or i}")
        K.fuse_view(i, stack, sizes, camr, centres, nrm, has_normals, estimate, NORMAL_MAX_REL, cols, has_colors,
                    min_views, fsr, rep, rel, cos0, sin0, out_xyz, out_nrm, out_rgb, out_n)
        h, w = shapes[i]
        keep = out_n[:h, :w] > 0
        X = out_xyz[:h, :w][keep]
        if box is not None:
            inside = np.all((X >= box[0]) & (X <= box[1]), axis=1)
        else:
            inside = np.ones(len(X), bool)
        pts.append(X[inside].astype(np.float32))
        sup.append(out_n[:h, :w][keep][inside])
        vid.append(np.full(int(inside.sum()), i, np.int32))
        if has_colors:
            rgbs.append(np.clip(np.rint(out_rgb[:h, :w][keep][inside]), 0, 255).astype(np.uint8))
        if with_normals:
            nrms.append(out_nrm[:h, :w][keep][inside].astype(np.float32))
    if progress is not None:
        progress(V, V, "fused")
    t2 = time.perf_counter()
    opts = dict(min_views=min_views, max_reproj_error=rep, max_depth_error=rel, max_normal_error=ang,
                normals="given" if has_normals else ("estimated" if estimate else None),
                free_space=fsr, empty=empty is not None,
                bbox=None if box is None else (tuple(box[0]), tuple(box[1])), views=V)
    return PointCloud(points=np.concatenate(pts) if pts else np.zeros((0, 3), np.float32),
                      colors=np.concatenate(rgbs) if has_colors else None,
                      normals=np.concatenate(nrms) if with_normals else None,
                      support=np.concatenate(sup).astype(np.int32), views=np.concatenate(vid),
                      options=opts, timings={"prepare": t1 - t0, "fuse": t2 - t1, "total": t2 - t0})
