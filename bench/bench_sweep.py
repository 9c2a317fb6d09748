"""Plane sweep: accuracy of Tsukuba's five views against two, and sweep throughput against OpenCV.

Prints, in one run on this machine:

1. Tsukuba (Middlebury 2001, scene1.row3.col1..5): the five views as posed cameras on a line (equal
   spacing B, same K, R = I, built here), swept with col3 as the reference; the depth turned back into the
   col3 -> col4 disparity f B / z and scored with bad-1 on the v2 ``nonocc`` mask, for col3 + col4 alone and
   for all five views, for a few settings.
2. Throughput of the cost volume, ``pixels x planes x source views / s``, of
   :func:`stereo.costs.sweep.sweep_volume` against a plain implementation in the same process, written as a
   user of OpenCV would: for every plane and view, ``cv2.warpPerspective`` of the source (bilinear,
   ``WARP_INVERSE_MAP``, constant border 0) and of an all-ones image (nearest, the validity mask), the
   per-pixel term in NumPy (``|ref - w| * m``; for ZNCC ``m``, ``m ref``, ``m ref^2``, ``w``, ``w^2``,
   ``w ref`` in float64), window sums with ``cv2.boxFilter`` (unnormalised, constant border), the same cost
   (windowed mean AD over the seen samples, or 1 - ZNCC with the reference statistics over the seen
   samples, flat windows scoring 1) and masking, averaged over the views that see a pixel. Settings: SAD and
   ZNCC 5x5, 2 and 4 source views, 64 and 128 planes, on Tsukuba (384 x 288) and on Tsukuba resized to
   640 x 480 (K scaled with it). Tsukuba's cameras lie on a rectified line (geometry ``line``: the plane
   homographies are row shifts, which :mod:`stereo.costs.sweep` warps as such); rows ``rotated`` turn each
   source camera by 1-2 degrees about a different axis, so that every homography is a general one (the
   volumes then mean nothing for accuracy, only for speed). Ours and the peer run alternately ``--repeat``
   times; each line gives the median of the per-repeat speed ratios (the machine is shared and noisy, so
   only a ratio measured side by side means anything) and the share of identical WTA labels, which shows
   the two compute the same volume.

Usage: python bench/bench_sweep.py [--data DIR] [--repeat N] [--part all|accuracy|speed] [--quick] [--threads N]
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import data_dir  # noqa: E402


def tsukuba(root: Path):
    from stereo.geometry.camera import Camera
    from stereo.io.images import read_image

    d = root / "middlebury2001" / "tsukuba"
    imgs = {f"col{k}": read_image(d / f"scene1.row3.col{k}.ppm") for k in range(1, 6)}
    h, w = imgs["col3"].shape[:2]
    f, B = 400.0, 0.1
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    cams = {n: Camera(K, np.eye(3), -np.array([(int(n[3]) - 3) * B, 0, 0]), w, h, n) for n in imgs}
    ev = root / "middlebury_v2eval" / "tsukuba"
    gt = read_image(ev / "groundtruth.png", gray=True) / 16.0
    nonocc = read_image(ev / "nonocc.png", gray=True) > 128
    return imgs, cams, f, B, gt, nonocc


def opencv_sweep_sad(ref, srcs, ref_cam, src_cams, depths, window):
    """The plain peer: cv2.warpPerspective per plane and view, cv2.boxFilter for the windowed mean AD."""
    import cv2

    from stereo.geometry.camera import relative_pose
    from stereo.geometry.homography import plane_homography

    H, W = ref.shape
    D = len(depths)
    vol = np.empty((H, W, D), np.float32)
    n = np.array([0.0, 0.0, 1.0])
    poses = [relative_pose(ref_cam, c) for c in src_cams]
    ones = [np.ones_like(s) for s in srcs]
    for k, z in enumerate(depths):
        acc = np.zeros((H, W), np.float32)
        cnt = np.zeros((H, W), np.float32)
        for s, cam, (R, t), one in zip(srcs, src_cams, poses, ones):
            Hm = plane_homography(ref_cam.K, cam.K, R, t, n, z)  # ref pixel -> src pixel
            flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
            w = cv2.warpPerspective(s, Hm, (W, H), flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            m = cv2.warpPerspective(one, Hm, (W, H), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            num = cv2.boxFilter(np.abs(ref - w) * m, -1, (window, window), normalize=False,
                                borderType=cv2.BORDER_CONSTANT)
            den = cv2.boxFilter(m, -1, (window, window), normalize=False, borderType=cv2.BORDER_CONSTANT)
            ok = (m > 0) & (den > 0)
            acc += np.where(ok, num / np.maximum(den, 1e-6), 0)
            cnt += ok
        vol[:, :, k] = np.where(cnt > 0, acc / np.maximum(cnt, 1), 255.0)
    return vol


def opencv_sweep_zncc(ref, srcs, ref_cam, src_cams, depths, window):
    """The plain peer for 1 - ZNCC: cv2.warpPerspective per plane and view, cv2.boxFilter window sums.

    The reference statistics are restricted to the seen samples (box sums of m, m ref, m ref^2 per plane and
    view), flat windows (variance below 1e-3 per sample) score 1, as in :mod:`stereo.costs.sweep`.
    """
    import cv2

    from stereo.geometry.camera import relative_pose
    from stereo.geometry.homography import plane_homography

    H, W = ref.shape
    D = len(depths)
    vol = np.empty((H, W, D), np.float32)
    n = np.array([0.0, 0.0, 1.0])
    poses = [relative_pose(ref_cam, c) for c in src_cams]
    ones = [np.ones_like(s) for s in srcs]
    ref64 = ref.astype(np.float64)
    box = dict(ddepth=cv2.CV_64F, ksize=(window, window), normalize=False, borderType=cv2.BORDER_CONSTANT)
    for k, z in enumerate(depths):
        acc = np.zeros((H, W), np.float64)
        cnt = np.zeros((H, W), np.float64)
        for s, cam, (R, t), one in zip(srcs, src_cams, poses, ones):
            Hm = plane_homography(ref_cam.K, cam.K, R, t, n, z)
            w = cv2.warpPerspective(s, Hm, (W, H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(np.float64)
            m = cv2.warpPerspective(one, Hm, (W, H), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(np.float64)
            w *= m
            rm = ref64 * m
            bn = cv2.boxFilter(m, **box)
            bsr = cv2.boxFilter(rm, **box)
            bsrr = cv2.boxFilter(rm * ref64, **box)
            bsw = cv2.boxFilter(w, **box)
            bsww = cv2.boxFilter(w * w, **box)
            bswr = cv2.boxFilter(w * ref64, **box)
            nn = np.maximum(bn, 1.0)
            vr = bsrr - bsr * bsr / nn
            vw = bsww - bsw * bsw / nn
            cov = bswr - bsr * bsw / nn
            flat = (vr <= 1e-3 * nn) | (vw <= 1e-3 * nn)
            zz = np.where(flat, 0.0, np.clip(cov / np.sqrt(np.maximum(vr * vw, 1e-300)), -1.0, 1.0))
            ok = (m > 0) & (bn > 0)
            acc += np.where(ok, 1.0 - zz, 0.0)
            cnt += ok
        vol[:, :, k] = np.where(cnt > 0, acc / np.maximum(cnt, 1), 2.0)
    return vol


def _resized(imgs, cams, width, height):
    """The images resized to width x height and their cameras with K scaled to match (pixel centres kept)."""
    import cv2

    from stereo.geometry.camera import Camera

    out_i, out_c = {}, {}
    for n, im in imgs.items():
        c = cams[n]
        sx, sy = width / c.width, height / c.height
        S = np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1]])
        out_i[n] = np.ascontiguousarray(cv2.resize(im, (width, height), interpolation=cv2.INTER_LINEAR))
        out_c[n] = Camera(S @ c.K, c.R, c.t, width, height, n)
    return out_i, out_c


def _rotated(cam, i):
    """``cam`` turned about its centre by 1 + i/2 degrees about the x, y or z axis (by ``i``): a general pose."""
    from stereo.geometry.camera import Camera

    a = np.deg2rad(1.0 + 0.5 * i)
    c, s = np.cos(a), np.sin(a)
    p, q = [(1, 2), (0, 2), (0, 1)][i % 3]
    Rx = np.eye(3)
    Rx[p, p] = Rx[q, q] = c
    Rx[p, q], Rx[q, p] = -s, s
    C = -cam.R.T @ cam.t
    R = Rx @ cam.R
    return Camera(cam.K, R, -R @ C, cam.width, cam.height, cam.name)


def speed(imgs, cams, f, B, repeat, quick, threads=None):
    """Part 2: throughput of sweep_volume against the cv2.warpPerspective peer, side by side.

    Our kernel runs on all numba threads, the peer mostly in single-threaded NumPy: on a shared machine a
    competing process slows the parallel side more; ``threads=1`` compares one core against one core.
    """
    import cv2
    import numba

    if threads is not None:
        numba.set_num_threads(threads)
        cv2.setNumThreads(threads)

    from stereo._validate import as_gray
    from stereo.costs.sweep import sweep_volume
    from stereo.geometry.homography import depth_planes

    print(f"\n2. Cost-volume throughput (pixels x planes x source views / s), window 5x5, col3 reference; "
          f"numba threads {numba.get_num_threads()}, OpenCV threads {cv2.getNumThreads()}; "
          f"median of {repeat} side-by-side ratios")
    peers = {"sad": opencv_sweep_sad, "zncc": opencv_sweep_zncc}
    sets = {4: ["col1", "col2", "col4", "col5"], 2: ["col2", "col4"]}
    sizes = [(384, 288), (640, 480)]
    configs = [(sz, S, D, "line") for sz in sizes for S, D in ((4, 64), (4, 128), (2, 64))]
    configs += [((384, 288), 4, 64, "rotated"), ((640, 480), 2, 64, "rotated")]
    if quick:
        configs = [((384, 288), 4, 64, "line"), ((640, 480), 2, 128, "line"), ((384, 288), 4, 64, "rotated")]
    print(f"   {'cost':4s} {'image':>7s} {'views':>5s} {'planes':>6s} {'geometry':>8s} {'stereo M/s':>10s} "
          f"{'cv2 M/s':>8s} {'ratio':>6s} {'(min-max)':>11s} {'same WTA':>8s}")
    ratios = {"line": [], "rotated": []}
    for (w, h), S, D, geom in configs:
        im, cm = (imgs, cams) if (w, h) == (384, 288) else _resized(imgs, cams, w, h)
        ref = as_gray(im["col3"])
        srcs = [as_gray(im[n]) for n in sets[S]]
        scams = [cm[n] for n in sets[S]]
        if geom == "rotated":
            scams = [_rotated(c, i) for i, c in enumerate(scams)]
        depths = depth_planes(f * B / 16.0, f * B / 0.5, D)
        work = h * w * D * S
        for cost in ("sad", "zncc"):
            args = (ref, srcs, cm["col3"], scams, depths)
            ours = functools.partial(lambda a, c: sweep_volume(*a, cost=c, window=5)[0], args, cost)
            peer = functools.partial(peers[cost], *args, 5)

            same = np.mean(ours().argmin(2) == peer().argmin(2))  # also warms up (compilation, caches)
            t_o, t_p = [], []
            for _ in range(max(1, repeat)):
                for fn, ts in ((ours, t_o), (peer, t_p)):
                    t0 = time.perf_counter()
                    fn()
                    ts.append(time.perf_counter() - t0)
            r = sorted(p / o for p, o in zip(t_p, t_o))
            ratio = r[len(r) // 2]
            ratios[geom].append(ratio)
            print(f"   {cost:4s} {w:3d}x{h:3d} {S:5d} {D:6d} {geom:>8s} {work / np.median(t_o) / 1e6:10.1f} "
                  f"{work / np.median(t_p) / 1e6:8.1f} {ratio:5.2f}x {r[0]:5.2f}-{r[-1]:4.2f}x {100 * same:7.1f}%",
                  flush=True)
    for geom, rs in ratios.items():
        if rs:
            print(f"   median ratio over the {geom} settings {sorted(rs)[len(rs) // 2]:.2f}x "
                  f"(> 1: stereo.costs.sweep.sweep_volume is faster)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--part", choices=["all", "accuracy", "speed"], default="all")
    ap.add_argument("--quick", action="store_true", help="speed part on two settings only")
    ap.add_argument("--threads", type=int, default=None,
                    help="speed part: numba and OpenCV threads (default: numba's and OpenCV's own)")
    args = ap.parse_args()
    root = data_dir(args.data)

    import numba

    imgs, cams, f, B, gt, nonocc = tsukuba(root)
    print(f"numba threads {numba.get_num_threads()}")
    if args.part in ("all", "accuracy"):
        accuracy(imgs, cams, f, B, gt, nonocc)
    if args.part in ("all", "speed"):
        speed(imgs, cams, f, B, args.repeat, args.quick, args.threads)


def accuracy(imgs, cams, f, B, gt, nonocc):
    """Part 1: Tsukuba, five views against two."""
    from stereo.pipelines.sweep import sweep

    print("\n1. Tsukuba, col3 reference, bad-1 nonocc (%) of the adjacent-view disparity f B / z "
          "(63 planes, disparity 0.5 ... 16)")
    kw = dict(depth_range=(f * B / 16.0, f * B / 0.5), planes=63)
    settings = [dict(cost="zncc", window=5, aggregate="sum", optimizer="wta"),
                dict(cost="zncc", window=5, aggregate="best-k", optimizer="wta"),
                dict(cost="sad", window=5, aggregate="sum", optimizer="wta"),
                dict(cost="zncc", window=5, aggregate="sum", optimizer="sgm"),
                dict(cost="zncc", window=5, aggregate="best-k", optimizer="sgm"),
                dict(cost="census", window=5, aggregate="best-k", optimizer="sgm")]
    print(f"   {'cost':7s} {'win':>3s} {'aggregate':9s} {'opt':4s} {'col3+col4':>10s} {'5 views':>8s}")
    for s in settings:
        row = []
        for src in (["col4"], None):
            r = sweep(imgs, cams, "col3", sources=src, **kw, **s)
            d = r.disparity(f, B)
            bad = ~np.isfinite(d) | (np.abs(d - gt) > 1)
            row.append(100 * bad[nonocc].mean())
        print(f"   {s['cost']:7s} {s['window']:3d} {s['aggregate']:9s} {s['optimizer']:4s} {row[0]:10.2f} {row[1]:8.2f}")



if __name__ == "__main__":
    main()
