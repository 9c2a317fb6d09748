"""Multi-view stereo: the sweep's old and new defaults, the DTAM and PatchMatch roads and two-view matching.

Prints, in one run on this machine, side by side:

1. ``tsukuba``: Tsukuba's five views (scene1.row3.col1..5 as posed cameras on a line, col3 the reference),
   bad-1 nonocc (%) of the col3 -> col4 disparity f B / z (invalid pixels count as bad): the old defaults
   (zncc, sum, WTA, 128 planes), the presets ``fast`` / ``default`` / ``quality``, ``--optimizer tv``,
   ``--optimizer patchmatch``, the default command with col4 alone, and two-view ``stereo.match`` on
   col3/col4 (``--preset quality``, with and without filling).
2. ``7scenes``: 7-Scenes colour frames with their poses (frame 50, sources 40, 45, 55, 60), the colour
   camera taken as 525 px (Kinect v1 colour; the published 585 px is the depth camera's): AbsRel and % of
   pixels within 5 cm of the sensor depth (over pixels valid in both), and the share of valid pixels.
3. ``temple``: templeSparseRing / templeRing: ``sweep_all`` with the defaults, then point fusion
   (:func:`stereo.pipelines.fuse.fuse_points`, COLMAP defaults); the visual hull of the chroma-thresholded
   silhouettes (closing 2 px, holes filled); the share of fused points inside the hull (1 mm tolerance)
   and the share of the hull's surface voxels that some camera sees (outward normal facing it, inside its
   image) that have a fused point within 1 mm; ``cov box``: the same share over the seen surface voxels
   inside the box the points are cut to (the hull reaches below the object, under the ground); ``cov vis``:
   the same share over the surface voxels that some camera sees unoccluded by the hull itself (the voxel
   within two voxels of the hull's depth in that view, rendered from its mesh: the hull's underside and the
   columns' far sides drop out). Each set's second row fuses the same depth maps with ``--depth-normals`` (the normal test on
   the depth maps' own normals, opt-in).
4. ``speed``: seconds per view on templeRing at full size (640 x 480, 5 sources): the default sweep and
   PatchMatch MVS (default, and full size only with 3 iterations as before the pyramid), and the 47-view
   total they imply.
5. ``determinism``: the default sweep, the TV optimiser and PatchMatch MVS on Tsukuba with 1 and 2 numba
   threads: identical depth maps.
6. ``gate``: the texture gate (``min_texture``) on and off: on templeRing view 20 (half size) the share of
   the valid pixels that lie on the black background (off the chroma silhouette dilated 1 px, darker than
   10 grey levels) and the share of the object's pixels (silhouette eroded 2 px) that keep a depth; on
   textured scenes (Tsukuba's five views; Teddy, Venus and eight Middlebury 2005/2006 scenes as posed
   pairs) bad-1 (%) of the non-occluded pixels (2005/2006: pixels whose ground truth passes a left-right
   check), invalid pixels counted as bad.
7. ``synthetic``: a rendered scene with known geometry (a textured box with a sphere on top, 16 cameras on a
   ring; no data needed): the default ``sweep_all`` then point fusion, scored against the true surface
   (distance of the points to it; share of the visible surface with a point within 0.5 / 1 mm).

The machine is shared (up to 8 helpers on 2 cores): absolute times are slow and noisy.

Usage: python bench/bench_mvs.py [--data DIR] [--part all|tsukuba|7scenes|temple|speed|determinism|gate|synthetic]
       [--temple-scale S] [--temple-sets sparse,ring] [--save DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import data_dir  # noqa: E402
from bench_sweep import tsukuba  # noqa: E402

TEMPLE_BBOX = ((-0.023121, -0.038009, -0.091940), (0.078626, 0.121636, -0.017395))
#: the two sets have different world frames (each README gives its own tight box)
SPARSE_BBOX = ((-0.073568, 0.021728, -0.012445), (0.028855, 0.181892, 0.062736))
OLD_DEFAULTS = dict(cost="zncc", window=5, aggregate="sum", optimizer="wta", planes=128, min_texture=0.0, median=0,
                    weighted_median=False)


def part_tsukuba(root):
    from stereo.pipelines.match import match
    from stereo.pipelines.sweep import sweep

    imgs, cams, f, B, gt, nonocc = tsukuba(root)
    rng = (f * B / 16.0, f * B / 0.5)  # adjacent-view disparity 0.5 ... 16

    def bad1(d):
        return 100.0 * (~np.isfinite(d) | (np.abs(d - gt) > 1))[nonocc].mean()

    print("\n1. Tsukuba five views, col3 reference: bad-1 nonocc (%) of the adjacent-view disparity")
    print(f"   {'method':44s} {'views':>5s} {'bad-1':>6s} {'invalid':>7s} {'seconds':>7s}")
    rows = [("sweep, old defaults (zncc sum wta 128)", None, OLD_DEFAULTS),
            ("sweep --preset fast", None, dict(preset="fast")),
            ("sweep (default command)", None, {}),
            ("sweep --preset quality", None, dict(preset="quality")),
            ("sweep --optimizer tv", None, dict(optimizer="tv")),
            ("sweep --optimizer patchmatch", None, dict(optimizer="patchmatch")),
            ("sweep (default command), col3 + col4 only", ["col4"], {})]
    for label, src, kw in rows:
        t0 = time.perf_counter()
        r = sweep(imgs, cams, "col3", sources=src, depth_range=rng, **kw)
        d = r.disparity(f, B)
        print(f"   {label:44s} {1 + len(r.sources):5d} {bad1(d):6.2f} {100 * np.isnan(d)[nonocc].mean():6.2f}% "
              f"{time.perf_counter() - t0:7.1f}", flush=True)
    for label, kw in (("match --preset quality (col3/col4)", {}), ("match --preset quality --fill", dict(fill=True))):
        t0 = time.perf_counter()
        m = match(imgs["col3"], imgs["col4"], ndisp=16, preset="quality", **kw)
        d = m.disparity
        print(f"   {label:44s} {2:5d} {bad1(d):6.2f} {100 * np.isnan(d)[nonocc].mean():6.2f}% "
              f"{time.perf_counter() - t0:7.1f}", flush=True)


def part_7scenes(root):
    from stereo.geometry.camera import Camera
    from stereo.io.rgbd import read_7scenes
    from stereo.pipelines.sweep import sweep

    frames = {fr.name: fr for fr in read_7scenes(root / "7scenes_tsdf_fusion")}
    names = ["frame-000050", "frame-000040", "frame-000045", "frame-000055", "frame-000060"]
    cams, imgs = {}, {}
    for n in names:
        c = frames[n].camera
        K = c.K.copy()
        K[0, 0] = K[1, 1] = 525.0
        cams[n] = Camera(K, c.R, c.t, c.width, c.height, n)
        imgs[n] = frames[n].load_color()
    sensor = frames[names[0]].load_depth()
    ok_s = np.isfinite(sensor) & (sensor > 0)
    rng = (float(np.percentile(sensor[ok_s], 1)) * 0.8, float(np.percentile(sensor[ok_s], 99)) * 1.2)
    print(f"\n2. 7-Scenes frame 50 (colour, 525 px), sources 40/45/55/60, depth range {rng[0]:.2f} ... {rng[1]:.2f} m "
          f"(sensor 1st-99th percentile widened 20 %)")
    print(f"   {'method':44s} {'AbsRel':>6s} {'<5cm':>6s} {'valid':>6s} {'seconds':>7s}")
    rows = [("sweep, old defaults (zncc sum wta 128)", OLD_DEFAULTS),
            ("sweep census best-k sgm (the issue's figure)", dict(cost="census", aggregate="best-k", optimizer="sgm",
                                                                  planes=128, min_texture=0.0, median=0,
                                                                  weighted_median=False)),
            ("sweep (default command)", {}),
            ("sweep --optimizer tv", dict(optimizer="tv")),
            ("sweep --optimizer patchmatch", dict(optimizer="patchmatch"))]
    for label, kw in rows:
        t0 = time.perf_counter()
        r = sweep(imgs, cams, names[0], sources=names[1:], depth_range=rng, **kw)
        d = r.depth
        both = ok_s & np.isfinite(d)
        err = np.abs(d[both] - sensor[both])
        print(f"   {label:44s} {np.mean(err / sensor[both]):6.3f} {100 * np.mean(err < 0.05):5.1f}% "
              f"{100 * np.isfinite(d).mean():5.1f}% {time.perf_counter() - t0:7.1f}", flush=True)


def _hull(cams, imgs):
    from stereo.fusion.hull import refine_silhouettes, silhouettes_from_threshold, visual_hull

    sil = refine_silhouettes(silhouettes_from_threshold(imgs, 25.0, channel="chroma"), close=2, fill_holes=True)
    return visual_hull(cams, sil, resolution=192)


def _hull_scores(hres, cams, pts, tol=1e-3, bbox=None):
    """(share of points inside the hull dilated by tol, share of seen hull surface voxels with a point within tol,
    number of seen surface voxels, share of the seen surface voxels inside ``bbox`` that are covered, share of
    the surface voxels seen unoccluded that are covered).

    The hull of cameras on a ring above the ground reaches below the object (the silhouettes' cones go on
    under the ground, which the check of facing cameras does not see); the fused points are cut to the box,
    so the fourth figure counts only the surface voxels inside it. The last one counts a voxel as seen by a
    camera only where the hull itself does not hide it: its depth in the view is at most two voxels beyond
    the depth of the hull's mesh rendered there."""
    from scipy import ndimage

    from stereo.render.raster import render_mesh

    occ = hres.values >= 0
    h = hres.voxel_size
    dist_out = ndimage.distance_transform_edt(~occ) * h  # distance to the hull for outside grid points
    idx = np.rint((pts - hres.origin) / h).astype(np.int64)
    inb = np.all((idx >= 0) & (idx < np.array(occ.shape)), axis=1)
    inside = np.zeros(len(pts), bool)
    ii = idx[inb]
    inside[inb] = dist_out[ii[:, 0], ii[:, 1], ii[:, 2]] <= tol + 0.5 * h
    # surface voxels: inside, with an outside 6-neighbour; outward normal from the smoothed occupancy
    er = ndimage.binary_erosion(occ)
    surf = np.argwhere(occ & ~er)
    g = np.stack(np.gradient(ndimage.gaussian_filter(occ.astype(np.float32), 1.0)), -1)
    nrm = -g[surf[:, 0], surf[:, 1], surf[:, 2]]
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-9)
    X = hres.origin + surf * h
    seen = np.zeros(len(X), bool)
    visible = np.zeros(len(X), bool)
    for c in cams:
        uv, z = c.project(X)
        inimg = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < c.width) & (uv[:, 1] >= 0) & (uv[:, 1] < c.height)
        facing = np.sum(nrm * (c.center - X), axis=1) > 0
        ok = inimg & facing
        seen |= ok
        hull_z = render_mesh(hres.mesh.vertices, hres.mesh.faces, c, shading=False).depth
        zv = hull_z[uv[ok, 1].astype(np.int64), uv[ok, 0].astype(np.int64)]
        visible[np.flatnonzero(ok)[~(z[ok] > zv + 2.0 * h)]] = True  # a pixel off the rendered hull hides nothing
    # a point within tol of each seen surface voxel: distance transform of the point occupancy
    grid = np.ones(occ.shape, bool)
    grid[ii[:, 0], ii[:, 1], ii[:, 2]] = False
    dpt = ndimage.distance_transform_edt(grid) * h
    covered = dpt[surf[:, 0], surf[:, 1], surf[:, 2]] <= tol + 0.5 * h
    inbox = seen.copy()
    if bbox is not None:
        inbox &= np.all((X >= np.asarray(bbox[0])) & (X <= np.asarray(bbox[1])), axis=1)
    return (float(inside.mean()) if len(pts) else 0.0, float(covered[seen].mean()) if seen.any() else 0.0,
            int(seen.sum()), float(covered[inbox].mean()) if inbox.any() else 0.0,
            float(covered[visible].mean()) if visible.any() else 0.0)


def part_temple(root, scale, sets, save=None, optimizer=None):
    from stereo.io.cameras import read_cameras
    from stereo.io.images import read_image
    from stereo.pipelines.fuse import fuse_points
    from stereo.pipelines.sweep import sweep_all

    how = "defaults" if optimizer is None else f"--optimizer {optimizer}"
    print(f"\n3. Middlebury temple: sweep --all ({how}, --bbox, scale {scale:g}) then point fusion; visual hull "
          f"(chroma > 25, closing 2 px, holes filled, 192 voxels)")
    print(f"   {'set':17s} {'views':>5s} {'points':>8s} {'in hull':>8s} {'covered':>8s} {'seen vox':>8s} "
          f"{'cov box':>8s} {'cov vis':>8s} {'s/view':>7s} {'fuse s':>6s}")
    for key, (folder, par, bbox) in {"sparse": ("templeSparseRing", "templeSR_par.txt", SPARSE_BBOX),
                                     "ring": ("templeRing", "templeR_par.txt", TEMPLE_BBOX)}.items():
        if key not in sets:
            continue
        d = root / "middlebury_mview" / folder
        cams = read_cameras(d / par)
        names = list(cams)
        imgs_full = [read_image(d / n) for n in names]
        t0 = time.perf_counter()
        res = sweep_all(d, cams, bbox=bbox, scale=scale, **({} if optimizer is None else dict(optimizer=optimizer)))
        t_sweep = (time.perf_counter() - t0) / len(names)
        t0 = time.perf_counter()
        cloud = fuse_points([res[n].depth for n in names], [res[n].camera for n in names],
                            colors=[res[n].image for n in names], bbox=bbox)
        t_fuse = time.perf_counter() - t0
        if save:
            cloud.write(Path(save) / f"{folder}.ply", overwrite=True)
        hres = _hull([cams[n] for n in names], imgs_full)
        inside, covered, nseen, cov_box, cov_vis = _hull_scores(hres, [cams[n] for n in names], cloud.points.astype(np.float64),
                                                       bbox=bbox)
        print(f"   {folder:17s} {len(names):5d} {len(cloud.points):8d} {100 * inside:7.1f}% {100 * covered:7.1f}% "
              f"{nseen:8d} {100 * cov_box:7.1f}% {100 * cov_vis:7.1f}% {t_sweep:7.1f} {t_fuse:6.1f}", flush=True)
        # the same depth maps fused with the opt-in normal test on the depth maps' own normals
        t0 = time.perf_counter()
        cloud = fuse_points([res[n].depth for n in names], [res[n].camera for n in names],
                            colors=[res[n].image for n in names], bbox=bbox, depth_normals=True)
        t_fuse = time.perf_counter() - t0
        inside, covered, nseen, cov_box, cov_vis = _hull_scores(hres, [cams[n] for n in names],
                                                                cloud.points.astype(np.float64), bbox=bbox)
        print(f"   {'  --depth-normals':17s} {len(names):5d} {len(cloud.points):8d} {100 * inside:7.1f}% "
              f"{100 * covered:7.1f}% {nseen:8d} {100 * cov_box:7.1f}% {100 * cov_vis:7.1f}% {'':7s} {t_fuse:6.1f}",
              flush=True)


def part_speed(root):
    from stereo.io.cameras import read_cameras
    from stereo.pipelines.sweep import sweep

    d = root / "middlebury_mview" / "templeRing"
    cams = read_cameras(d / "templeR_par.txt")
    ref = "templeR0020.png"
    print("\n4. Speed, templeRing full size (640 x 480), view 20, 5 sources (s per view; 47 views = 47 x)")
    for label, kw in (("sweep (default command)", {}), ("PatchMatch MVS (default: 3 scales)", dict(optimizer="patchmatch"))):
        t0 = time.perf_counter()
        r = sweep(d, cams, ref, bbox=TEMPLE_BBOX, num_sources=5, **kw)
        t = time.perf_counter() - t0
        print(f"   {label:36s} {t:7.1f} s per view -> {47 * t / 60:6.1f} min for 47 views "
              f"({r.timings.get('optimize', 0):.1f} s optimise, {r.timings.get('volume', 0):.1f} s volume)", flush=True)
    # the same front end on the same view, sources and depth range, at full size only with 3 iterations (its
    # setting before the pyramid): the optimiser alone
    from stereo.io.images import read_image
    from stereo.planes.views import patchmatch_views

    srcs = r.sources
    t0 = time.perf_counter()
    patchmatch_views(read_image(d / ref), [read_image(d / s) for s in srcs], cams[ref], [cams[s] for s in srcs],
                     depth_range=r.options["depth_range"], scales=1, iterations=3)
    t = time.perf_counter() - t0
    print(f"   {'PatchMatch MVS, full size only, 3 it':36s} {t:7.1f} s per view (optimiser alone) -> "
          f"{47 * t / 60:6.1f} min for 47 views", flush=True)


def part_determinism(root):
    import numba

    from stereo.pipelines.sweep import sweep

    imgs, cams, f, B, gt, nonocc = tsukuba(root)
    rng = (f * B / 16.0, f * B / 0.5)
    print("\n5. Determinism (Tsukuba col3): depth maps with 1 and 2 numba threads")
    before = numba.get_num_threads()
    for label, kw in (("sweep default", {}), ("sweep --optimizer tv", dict(optimizer="tv")),
                      ("sweep --optimizer patchmatch", dict(optimizer="patchmatch"))):
        out = []
        for n in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(n)
            out.append(sweep(imgs, cams, "col3", depth_range=rng, **kw).depth)
        numba.set_num_threads(before)
        same = np.array_equal(out[0], out[1], equal_nan=True)
        print(f"   {label:32s} {'identical' if same else 'DIFFERENT'}", flush=True)


def _pair_scene(left, right):
    """Two rectified images as posed cameras on a line (f = 400 px, baseline 0.1): disparity = f B / depth."""
    from stereo.geometry.camera import Camera

    h, w = left.shape[:2]
    f, B = 400.0, 0.1
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    cams = {"L": Camera(K, np.eye(3), np.zeros(3), w, h, "L"), "R": Camera(K, np.eye(3), -np.array([B, 0, 0]), w, h, "R")}
    return {"L": left, "R": right}, cams, f, B


def part_gate(root):
    import cv2

    from stereo._validate import as_gray
    from stereo.io.images import read_image
    from stereo.pipelines.sweep import PRESETS, sweep

    t_def = PRESETS["default"]["min_texture"]
    print(f"\n6. Texture gate: default (min_texture {t_def:g}) against off (0)")
    d = root / "middlebury_mview" / "templeRing"
    print(f"   {'templeRing view 20, half size':32s} {'gate':8s} {'valid':>7s} {'on black':>8s} {'object kept':>11s}")
    for label, kw in (("default", {}), ("off", dict(min_texture=0.0))):
        r = sweep(d, d / "templeR_par.txt", "templeR0020.png", bbox=TEMPLE_BBOX, scale=0.5, **kw)
        img = r.image
        obj = (img.max(axis=2) - img.min(axis=2)) > 25
        black = ~cv2.dilate(obj.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & (as_gray(img) < 10)
        core = cv2.erode(obj.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        v = np.isfinite(r.depth)
        print(f"   {'':32s} {label:8s} {v.sum():7d} {100 * (v & black).sum() / v.sum():7.1f}% {100 * v[core].mean():10.1f}%",
              flush=True)

    def bad1(d, gt, m):
        return 100.0 * (~np.isfinite(d) | (np.abs(d - gt) > 1))[m].mean()

    scenes = []
    imgs, cams, f, B, gt, nonocc = tsukuba(root)
    scenes.append(("Tsukuba (5 views)", imgs, cams, "col3", f, B, gt, nonocc, 16.0))
    for sc, div, nd in (("teddy", 4, 60), ("venus", 8, 20)):
        ev = root / "middlebury_v2eval" / sc
        im, cm, f, B = _pair_scene(read_image(ev / "imL.png"), read_image(ev / "imR.png"))
        scenes.append((sc, im, cm, "L", f, B, read_image(ev / "groundtruth.png", gray=True) / div,
                       read_image(ev / "nonocc.png", gray=True) > 128, nd))
    for sc in ("Baby1", "Books", "Bowling1", "Flowerpots", "Lampshade1", "Midd1", "Moebius", "Wood2"):
        dd = root / "middlebury2005_2006" / sc
        g1 = read_image(dd / "disp1.png", gray=True) / 3.0
        g5 = read_image(dd / "disp5.png", gray=True) / 3.0
        h, w = g1.shape
        cc = np.arange(w)[None, :] - np.rint(g1).astype(int)
        ok = (g1 > 0) & (cc >= 0)
        nonocc = ok & (np.abs(np.where(ok, g5[np.arange(h)[:, None], np.clip(cc, 0, w - 1)], 0) - g1) <= 1.0)
        im, cm, f, B = _pair_scene(read_image(dd / "view1.png"), read_image(dd / "view5.png"))
        scenes.append((sc, im, cm, "L", f, B, g1, nonocc, float(g1.max()) + 4))
    print(f"   {'textured scene':32s} {'gate':>8s} {'off':>7s}  (bad-1 nonocc %)")
    for name, im, cm, ref, f, B, gt, m, nd in scenes:
        row = []
        for kw in ({}, dict(min_texture=0.0)):
            r = sweep(im, cm, ref, depth_range=(f * B / nd, f * B / 0.5), **kw)
            row.append(bad1(r.disparity(f, B), gt, m))
        print(f"   {name:32s} {row[0]:8.2f} {row[1]:7.2f}", flush=True)


def _synthetic_scene(seed=1):
    """A textured box (80 x 60 x 60 mm) with a sphere (radius 25 mm) on top, as a triangle mesh with vertex
    colours (each vertex the mean colour of its 3 nearest of 60000 random seeds: blobs of about 1.5 mm), and
    its signed distance function."""
    from scipy.spatial import cKDTree

    def grid(o, a, b, n):
        u, v = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
        idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
        f = np.concatenate([np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:]], -1).reshape(-1, 3),
                            np.stack([idx[:-1, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 3)])
        return (o + u[..., None] * a + v[..., None] * b).reshape(-1, 3), f

    bc, bs = np.array([0.0, 0.0, 0.03]), np.array([0.08, 0.06, 0.06])
    sc, sr = np.array([0.0, 0.0, 0.085]), 0.025
    x, y, z = np.eye(3)
    lo = bc - bs / 2
    parts = [grid(o, a, b, 120) for o, a, b in [
        (lo, bs[0] * x, bs[1] * y), (lo + bs[2] * z, bs[1] * y, bs[0] * x), (lo, bs[2] * z, bs[0] * x),
        (lo + bs[1] * y, bs[0] * x, bs[2] * z), (lo, bs[1] * y, bs[2] * z), (lo + bs[0] * x, bs[2] * z, bs[1] * y)]]
    th, ph = np.meshgrid(np.linspace(0, np.pi, 161), np.linspace(0, 2 * np.pi, 321), indexing="ij")
    P = sc + sr * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1)
    idx = np.arange(P.shape[0] * P.shape[1]).reshape(P.shape[:2])
    parts.append((P.reshape(-1, 3), np.concatenate([
        np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:]], -1).reshape(-1, 3),
        np.stack([idx[:-1, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 3)])))
    verts, faces, off = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + off)
        off += len(v)
    V, F = np.concatenate(verts), np.concatenate(faces)
    rng = np.random.default_rng(seed)
    seeds, cols = rng.uniform(-0.06, 0.12, (60000, 3)), rng.uniform(20, 235, (60000, 3))
    C = cols[cKDTree(seeds).query(V, k=3)[1]].mean(axis=1)

    def sdf(X):
        q = np.abs(X - bc) - bs / 2
        db = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
        return np.minimum(db, np.linalg.norm(X - sc, axis=1) - sr)

    return V, F, C, sdf


def part_synthetic(views=16):
    """Rendered scene with known geometry: the default ``sweep_all`` then ``fuse_points``, scored against the
    true surface (distance of the fused points to it, and the share of the visible surface, the rendered
    depth maps back-projected, that has a fused point within 0.5 / 1 mm)."""
    from scipy.spatial import cKDTree

    from stereo.geometry.camera import Camera
    from stereo.pipelines.fuse import fuse_points
    from stereo.pipelines.sweep import sweep_all
    from stereo.render.raster import render_mesh

    print(f"\n7. Synthetic ring: a textured box with a sphere on top, {views} cameras on a ring (0.6 m, 30 degrees "
          f"up, 1500 px, 640 x 480), rendered without shading; the default sweep --all then fuse --points")
    V, F, C, sdf = _synthetic_scene()
    cams, imgs, truth = {}, {}, {}
    for i in range(views):
        a, e = 2 * np.pi * i / views, np.radians(30.0)
        c = np.array([0.6 * np.cos(e) * np.cos(a), 0.6 * np.cos(e) * np.sin(a), 0.04 + 0.6 * np.sin(e)])
        zc = (np.array([0, 0, 0.04]) - c) / np.linalg.norm(np.array([0, 0, 0.04]) - c)
        xc = np.cross(zc, [0, 0, 1.0])
        xc /= np.linalg.norm(xc)
        R = np.stack([xc, np.cross(zc, xc), zc])
        K = np.array([[1500.0, 0, 319.5], [0, 1500.0, 239.5], [0, 0, 1]])
        n = f"v{i:02d}"
        cams[n] = Camera(K, R, -R @ c, 640, 480, n)
        r = render_mesh(V, F, cams[n], colors=C, shading=False, background=0, supersample=2)
        imgs[n], truth[n] = r.image, r.depth
    t = time.perf_counter()
    res = sweep_all(imgs, cams, bbox=((-0.06, -0.05, -0.005), (0.06, 0.05, 0.12)))
    ts = (time.perf_counter() - t) / views
    errs = [np.abs(res[n].depth - truth[n])[np.isfinite(res[n].depth) & np.isfinite(truth[n])] for n in cams]
    cl = fuse_points([res[n].depth for n in cams], list(cams.values()), colors=[imgs[n] for n in cams])
    P = cl.points.astype(np.float64)
    e = np.abs(sdf(P))
    S = np.concatenate([cams[n].backproject(truth[n])[::2, ::2][np.isfinite(truth[n][::2, ::2])] for n in cams])
    dd = cKDTree(P).query(S, distance_upper_bound=0.01)[0]
    print(f"   depth maps: median |z - z_true| {1e3 * np.median(np.concatenate(errs)):.3f} mm, "
          f"{ts:.1f} s per view")
    print(f"   fused: {len(P)} points; distance to the surface median {1e3 * np.median(e):.3f} mm, "
          f"90th percentile {1e3 * np.percentile(e, 90):.2f} mm, within 0.5 mm {100 * np.mean(e < 5e-4):.1f} %; "
          f"visible surface with a point within 0.5 / 1 mm {100 * np.mean(dd < 5e-4):.1f} / "
          f"{100 * np.mean(dd < 1e-3):.1f} %", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--part", default="all", choices=["all", "tsukuba", "7scenes", "temple", "speed", "determinism", "gate",
                                                   "synthetic"])
    ap.add_argument("--temple-scale", type=float, default=1.0)
    ap.add_argument("--temple-sets", default="sparse,ring")
    ap.add_argument("--save", default=None, help="folder receiving the fused temple clouds (<set>.ply)")
    ap.add_argument("--temple-optimizer", default=None, help="sweep optimizer of the temple part (default: the "
                    "default command's)")
    args = ap.parse_args()
    root = data_dir(args.data)
    import numba

    print(f"numba threads {numba.get_num_threads()} (machine shared: timings are slow and noisy)")
    if args.part in ("all", "tsukuba"):
        part_tsukuba(root)
    if args.part in ("all", "7scenes"):
        part_7scenes(root)
    if args.part in ("all", "temple"):
        part_temple(root, args.temple_scale, args.temple_sets.split(","), args.save, args.temple_optimizer)
    if args.part in ("all", "speed"):
        part_speed(root)
    if args.part in ("all", "determinism"):
        part_determinism(root)
    if args.part in ("all", "gate"):
        part_gate(root)
    if args.part in ("all", "synthetic"):
        part_synthetic()


if __name__ == "__main__":
    main()
