"""From a camera pair to metric depth: calibration, rectification (calibrated and not), --frame original,
confidence AUC and Q clouds, against the targets of the rig issue.

Sections (``--only calib,rig,conf,q``; all by default):

calib  15 chessboard views (9x6, 25 mm) rendered through a known distorted rig (640x480): corners detected
       in the images (1 grey level of noise), and the exact projections with 0.2 px Gaussian noise; three
       seeds each. Focal and baseline errors, RMS reprojection error.
rig    Synthetic unrectified pairs from the shared MiddEval3 quarter-size and KITTI 2012 pairs: the right
       camera turned by 2-5 degrees about each axis (signs and sizes from a seeded generator per scene), its
       principal point moved by 5-15 px, the right image warped by the induced homography, the rig written.
       (a) ``match(rig=...)`` -> ``depth(frame="original")`` -> disparity of the original pair, bad-2 nonocc on
       the pixels whose true match stays inside the turned right image, against ``match`` of the original
       rectified pair (``default``) on the same pixels; with and without the row refinement.
       (b) the same pair rectified without the rig (uncalibrated): the correspondences found are mapped back
       through the known homographies and scored the same way. Residual vertical disparity of SIFT matches
       on each rectified pair.
conf   Sparsification AUC (Hu & Mordohai 2012) of ``default`` and ``quality`` on MiddEval3-Q (bad-2, nonocc)
       and KITTI (3 px, pixels with ground truth): combined and single measures, optimal and random.
q      A KITTI 2012 pair with its P2/P3 calibration: the Q cloud against Z = f B / d.

    PYTHONPATH=. python bench/bench_rectify.py [--only rig] [--scenes Motorcycle,Piano]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import data_dir  # noqa: E402


def section_calib():
    from stereo.geometry.calibration import Board, calibrate_rig, calibrate_rig_points
    from stereo.geometry.synthetic_rig import board_poses, example_rig, project_board, render_board_views

    rig = example_rig()
    board = Board(9, 6, 0.025)
    print("\n## Calibration: 15 views, 9x6 board, 640x480 (target: focal within 0.3 %, baseline within 0.5 %)")
    print(f"{'input':<34} {'seed':>4} {'fx1 %':>8} {'fy1 %':>8} {'fx2 %':>8} {'fy2 %':>8} {'B %':>8} {'RMS px':>8}")
    worst_f = worst_b = 0.0
    for seed in (1, 2, 3):
        poses = board_poses(rig, board, 15, seed=seed)
        runs = []
        left, right = render_board_views(rig, board, poses, supersample=2, noise=1.0, seed=seed)
        runs.append(("rendered images, detected corners", calibrate_rig(left, right, board)))
        obj, lp, rp = project_board(rig, board, poses)
        g = np.random.default_rng(seed)
        lp = [p + g.normal(0, 0.2, p.shape).astype(np.float32) for p in lp]
        rp = [p + g.normal(0, 0.2, p.shape).astype(np.float32) for p in rp]
        runs.append(("projections + 0.2 px noise", calibrate_rig_points(obj, lp, rp, rig.image_size)))
        for name, res in runs:
            r = res.rig
            e = [100 * (r.K1[0, 0] / rig.K1[0, 0] - 1), 100 * (r.K1[1, 1] / rig.K1[1, 1] - 1),
                 100 * (r.K2[0, 0] / rig.K2[0, 0] - 1), 100 * (r.K2[1, 1] / rig.K2[1, 1] - 1),
                 100 * (r.baseline / rig.baseline - 1)]
            worst_f = max(worst_f, max(abs(v) for v in e[:4]))
            worst_b = max(worst_b, abs(e[4]))
            print(f"{name:<34} {seed:>4} " + " ".join(f"{v:+8.3f}" for v in e) + f" {res.rms:8.3f}")
    print(f"worst |focal error| {worst_f:.3f} % ({'met' if worst_f < 0.3 else 'MISSED'} < 0.3 %), worst |baseline "
          f"error| {worst_b:.3f} % ({'met' if worst_b < 0.5 else 'MISSED'} < 0.5 %)")


def _scene_transform(i):
    g = np.random.default_rng(100 + i)
    angles = g.uniform(2.0, 5.0, 3) * g.choice([-1.0, 1.0], 3)
    offset = g.uniform(5.0, 15.0, 2) * g.choice([-1.0, 1.0], 2)
    return tuple(angles), tuple(offset)


def _inside(gt, H, w, h):
    v, u = np.mgrid[0:gt.shape[0], 0:gt.shape[1]].astype(np.float64)
    q = np.stack([u - np.nan_to_num(gt), v, np.ones_like(u)], -1) @ H.T
    xn, yn = q[..., 0] / q[..., 2], q[..., 1] / q[..., 2]
    return (xn >= 2) & (xn < w - 3) & (yn >= 2) & (yn < h - 3)


def _bad(pred, gt, mask, t=2.0):
    ok = mask & np.isfinite(gt)
    e = np.abs(pred[ok] - gt[ok])
    return 100.0 * float(np.mean(~(e <= t))), int(ok.sum())


def _uncal_disparity(rc, disp_rect, H):
    """Disparity of the original rectified pair implied by correspondences found on an uncalibrated
    rectification (left p -> H1 p, right = q - (d, 0) -> H2^-1 -> H^-1 into the original right image)."""
    h, w = rc.original_size[1], rc.original_size[0]
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    ur, vr = rc.left_to_rectified(u, v)
    d = rc.disparity_to_original(disp_rect)["disparity"].astype(np.float64)
    q = np.stack([ur - d, vr, np.ones_like(u)], -1)
    r_new = q @ np.linalg.inv(rc.H2).T
    r_new = r_new[..., :2] / r_new[..., 2:3]
    r_old = np.concatenate([r_new, np.ones_like(u)[..., None]], -1) @ np.linalg.inv(H).T
    x_old = r_old[..., 0] / r_old[..., 2]
    return (u - x_old).astype(np.float32)


def _pairs(data, names):
    from stereo.io.disparity import read_disparity
    from stereo.io.images import read_image
    from stereo.io.rig import read_rig

    root = data / "middlebury2014_evalQ" / "trainingQ"
    out = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        if names and d.name not in names:
            continue
        if d.name.endswith(("E", "L")) and d.name[:-1] in {p.name for p in root.iterdir()}:
            continue  # same geometry as the base scene
        L, R = read_image(d / "im0.png"), read_image(d / "im1.png")
        gt = read_disparity(d / "disp0GT.pfm")
        nocc = read_image(d / "mask0nocc.png", gray=True) == 255
        out.append((d.name, L, R, gt, nocc, read_rig(d / "calib.txt"), 2.0))
    k = data / "kitti2012" / "training"
    if (not names or "kitti2012-000070" in names) and (k / "calib" / "000070.txt").exists():
        L, R = read_image(k / "colored_0" / "000070_10.png"), read_image(k / "colored_1" / "000070_10.png")
        gt = read_disparity(k / "disp_noc" / "000070_10.png")
        rig = read_rig(k / "calib" / "000070.txt", image_size=(L.shape[1], L.shape[0]), cameras=(2, 3))
        out.append(("kitti2012-000070", L, R, gt, np.isfinite(gt), rig, 2.0))
    return out


def section_rig(data, names):
    import stereo
    from stereo.geometry.features import vertical_disparity
    from stereo.geometry.synthetic_rig import unrectify_pair
    from stereo.pipelines.rectify import rectify

    print("\n## Unrectified pairs (right camera turned 2-5 deg per axis, principal point moved 5-15 px)")
    print("bad-2 % nonocc on pixels whose true match stays in the turned right image; dy = median |vertical "
          "disparity| of SIFT matches on the rectified pair")
    hdr = (f"{'scene':<18} {'orig':>6} {'rig':>6} {'d':>6} {'rig-nr':>6} {'uncal':>6} {'u-rig':>6} "
           f"{'dy orig':>7} {'dy rig':>7} {'dy r-nr':>7} {'dy unc':>7} {'inl':>5}")
    print(hdr)
    rows = []
    for i, (name, L, R, gt, nocc, rig, thr) in enumerate(_pairs(data, names)):
        angles, offset = _scene_transform(i)
        R2, urig, H = unrectify_pair(L, R, rig, angles_deg=angles, principal_offset=offset)
        h, w = gt.shape
        mask = nocc & _inside(gt, H, w, h)
        ndisp = rig.extra.get("ndisp")
        base = stereo.match(L, R, ndisp=int(ndisp) if ndisp else None)
        b0, n = _bad(base.disparity, gt, mask)
        out = {}
        for tag, ref in (("rig", None), ("rig-nr", False)):
            res = stereo.match(L, R2, rig=urig, refine_rectification=ref)
            z = res.depth(frame="original")
            with np.errstate(divide="ignore", invalid="ignore"):
                d = (rig.baseline * rig.focal / z - rig.doffs).astype(np.float32)
            out[tag] = _bad(d, gt, mask)[0]
            rr = rectify(L, R2, rig=urig, refine_rows=ref)
            out["dy " + tag] = rr.report["residual_dy"]
        try:
            ru = rectify(L, R2)
            m = stereo.match(ru.left, ru.right)
            du = _uncal_disparity(ru.rectification, m.disparity, H)
            out["uncal"] = _bad(du, gt, mask)[0]
            out["dy unc"] = ru.report["residual_dy"]
            out["inl"] = ru.report["inliers"]
        except stereo.StereoError as e:
            out.update({"uncal": float("nan"), "dy unc": float("nan"), "inl": 0})
            print(f"  {name}: uncalibrated refused: {e}")
        dy0 = vertical_disparity(L, R)["median_abs"]
        row = dict(scene=name, orig=b0, n=n, dy0=dy0, **out)
        rows.append(row)
        print(f"{name:<18} {b0:6.2f} {out['rig']:6.2f} {out['rig'] - b0:+6.2f} {out['rig-nr']:6.2f} {out['uncal']:6.2f} "
              f"{out['uncal'] - out['rig']:+6.2f} {dy0:7.3f} {out['dy rig']:7.3f} {out['dy rig-nr']:7.3f} "
              f"{out['dy unc']:7.3f} {out['inl']:5d}")
    mid = [r for r in rows if not r["scene"].startswith("kitti")]
    for label, sel in (("MiddEval3-Q", mid), ("all", rows)):
        if not sel:
            continue
        dd = np.array([r["rig"] - r["orig"] for r in sel])
        du = np.array([r["uncal"] - r["rig"] for r in sel])
        print(f"{label}: rig - orig mean {dd.mean():+.2f} (target <= 1.0: {'met' if dd.mean() <= 1.0 else 'MISSED'}), "
              f"max {dd.max():+.2f} (target <= 2.0: {'met' if dd.max() <= 2.0 else 'MISSED'}); median dy rig "
              f"{np.median([r['dy rig'] for r in sel]):.3f} px (target < 0.2), uncal {np.nanmedian([r['dy unc'] for r in sel]):.3f} "
              f"px (target < 0.5); uncal - rig mean {np.nanmean(du):+.2f}, max {np.nanmax(du):+.2f} (target <= 3.0)")


def _conf_scenes(data):
    from stereo.io.calib import read_calib
    from stereo.io.disparity import read_disparity
    from stereo.io.images import read_image

    root = data / "middlebury2014_evalQ" / "trainingQ"
    out = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        gt = read_disparity(d / "disp0GT.pfm")
        out.append(("MiddEval3-Q", d.name, d / "im0.png", d / "im1.png", gt,
                    read_image(d / "mask0nocc.png", gray=True) == 255, 2.0, read_calib(d / "calib.txt").ndisp))
    k12, k15 = data / "kitti2012" / "training", data / "kitti2015" / "training"
    for f in sorted((k12 / "colored_0").glob("*.png")):
        out.append(("KITTI", "2012/" + f.stem, f, k12 / "colored_1" / f.name, read_disparity(k12 / "disp_occ" / f.name),
                    None, 3.0, None))
    for f in sorted((k15 / "image_2").glob("*.png")):
        out.append(("KITTI", "2015/" + f.stem, f, k15 / "image_3" / f.name, read_disparity(k15 / "disp_occ_0" / f.name),
                    None, 3.0, None))
    return out


def section_conf(data):
    import stereo
    from stereo.refine.confidence import sparsification

    print("\n## Confidence: sparsification AUC x 100 (lower is better; Hu & Mordohai 2012)")
    print(f"{'set':<12} {'scene':<16} {'preset':<8} {'combined':>9} {'lr':>7} {'peak':>7} {'curv':>7} {'optimal':>8} "
          f"{'random':>7}")
    agg: dict = {}
    for kind, name, lp, rp, gt, mask, thr, ndisp in _conf_scenes(data):
        for preset in ("default", "quality"):
            res = stereo.match(lp, rp, preset=preset, ndisp=ndisp, confidence=True)
            err = np.abs(res.disparity.astype(np.float64) - gt)
            vals = {}
            for k, m in res.confidence_measures.items():
                s = sparsification(m, err, threshold=thr, mask=mask)
                vals[k] = s["auc"]
                vals["optimal"], vals["random"] = s["optimal"], s["random"]
            agg.setdefault((kind, preset), []).append(vals)
            print(f"{kind:<12} {name:<16} {preset:<8} {100 * vals['combined']:9.2f} {100 * vals['lr']:7.2f} "
                  f"{100 * vals['peak']:7.2f} {100 * vals['curvature']:7.2f} {100 * vals['optimal']:8.2f} "
                  f"{100 * vals['random']:7.2f}")
    print("mean:")
    for (kind, preset), lst in agg.items():
        mean = {k: float(np.mean([v[k] for v in lst])) for k in lst[0]}
        best_single = min(mean["lr"], mean["peak"], mean["curvature"])
        print(f"{kind:<12} {'(' + str(len(lst)) + ' scenes)':<16} {preset:<8} {100 * mean['combined']:9.2f} "
              f"{100 * mean['lr']:7.2f} {100 * mean['peak']:7.2f} {100 * mean['curvature']:7.2f} "
              f"{100 * mean['optimal']:8.2f} {100 * mean['random']:7.2f}   combined better than each single: "
              f"{'met' if mean['combined'] < best_single else 'MISSED'}")
    # the cost of asking for confidence (same process, same inputs)
    from bench._common import median_time

    kind, name, lp, rp, gt, mask, thr, ndisp = _conf_scenes(data)[0]
    L, R = stereo.read_image(lp), stereo.read_image(rp)
    t0 = median_time(lambda: stereo.match(L, R, ndisp=ndisp), 5)
    t1 = median_time(lambda: stereo.match(L, R, ndisp=ndisp, confidence=True), 5)
    print(f"time of default on {name}: {1000 * t0:.1f} ms, with confidence {1000 * t1:.1f} ms ({t1 / t0:.2f}x)")


def section_q(data):
    import stereo
    from stereo.geometry.disparity import disparity_to_points
    from stereo.io.rig import read_rig

    k = data / "kitti2012" / "training"
    L = stereo.read_image(k / "colored_0" / "000070_10.png")
    R = stereo.read_image(k / "colored_1" / "000070_10.png")
    rig = read_rig(k / "calib" / "000070.txt", image_size=(L.shape[1], L.shape[0]), cameras=(2, 3))
    res = stereo.match(L, R, rig=rig, refine_rectification=False)
    pq, _ = res.points()
    pf, _ = disparity_to_points(res.disparity, focal=rig.focal, baseline=rig.baseline, cx=rig.K1[0, 2],
                                cy=rig.K1[1, 2])
    rel = np.abs(pq.astype(np.float64) - pf) / np.maximum(np.linalg.norm(pf, axis=1, keepdims=True), 1e-9)
    print(f"\n## Q cloud vs Z = f B / d (KITTI 2012 000070, P2/P3): {len(pq)} points, max relative difference "
          f"{rel.max():.2e} (target < 1e-4: {'met' if rel.max() < 1e-4 else 'MISSED'})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--only", default="calib,rig,conf,q")
    ap.add_argument("--scenes", default="", help="comma-separated scene names for the rig section")
    a = ap.parse_args()
    data = data_dir(a.data)
    only = set(a.only.split(","))
    names = {s for s in a.scenes.split(",") if s}
    t = time.perf_counter()
    if "calib" in only:
        section_calib()
    if "rig" in only:
        section_rig(data, names)
    if "conf" in only:
        section_conf(data)
    if "q" in only:
        section_q(data)
    print(f"\n({time.perf_counter() - t:.0f} s)")


if __name__ == "__main__":
    main()
