"""KinectFusion tracking on the 7-Scenes frames: ours next to Open3D 0.19's, in one process.

Tracks frames 0..N-1 of ../shared/data/7scenes_tsdf_fusion without their poses (the first frame starts at
its given pose, as Open3D's anchor does) with 1 cm voxels and scores the trajectories against the given
poses: ATE RMSE after a rigid Umeyama alignment, RPE per frame (translation mm, rotation degrees), lost
frames and ms per frame (tracking + integration + ray cast / splatting). Peers, run on the same frames in
this process: Open3D's ``t.pipelines.slam.Model`` (frame to model, 1 cm) and its chained frame-to-frame
RGB-D odometry (hybrid term), with the settings of Open3D's own examples.

Then, as bench_fusion.py does, the model of every other frame fused at the estimated poses and at the given
poses is rendered at the left-out frames and compared with their measured depth (median |error| in mm and
the share of measured pixels reproduced within 2 cm), for the TSDF (mesh ray cast by Open3D's
RaycastingScene) and the surfel map (our splat renderer), with the memory of each model. Robustness runs:
every 5th frame's depth zeroed, and frames 40-44 dropped.

    python bench/bench_tracking.py [--frames 100] [--voxel 0.01] [--photometric W ...] [--skip-open3d]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench._common import data_dir  # noqa: E402


def _score(poses, gt, ok=None):
    from stereo.tracking.trajectory import ate_rmse, rpe

    ok = np.ones(len(poses), bool) if ok is None else np.asarray(ok)
    ate = ate_rmse(poses[ok], gt[ok])
    idx = np.flatnonzero(ok)
    tr, rot = rpe(poses[idx], gt[idx])  # consecutive tracked frames
    return 1e3 * ate, 1e3 * tr, rot


def run_ours(frames, gt, args, *, map="tsdf", photometric=None, color_K=None, label=None):
    from stereo.pipelines.track import DEFAULT_PHOTOMETRIC, track

    pw = DEFAULT_PHOTOMETRIC if photometric is None else photometric
    t0 = time.perf_counter()
    arrays = not isinstance(frames, (str, Path))
    res = track(frames, K=args.K if arrays else None, colors=args.colors if arrays else None, map=map,
                max_frames=None if arrays else args.frames, voxel_size=args.voxel,
                trunc=args.trunc, photometric=pw, color_K=color_K, init_pose=gt[0])
    ms = 1e3 * (time.perf_counter() - t0) / len(res.status)
    ate, tr, rot = _score(res.poses, gt, res.tracked)
    name = label or f"ours {map}" + (f", photometric {pw:g}" if pw else "")
    return res, (name, ate, tr, rot, res.n_lost, ms)


def open3d_slam(o3d, names, K, T0, voxel):
    dev = o3d.core.Device("CPU:0")
    intr = o3d.core.Tensor(K, o3d.core.Dtype.Float64)
    T = o3d.core.Tensor(T0, o3d.core.Dtype.Float64)
    d0 = o3d.t.io.read_image(names[0])
    model = o3d.t.pipelines.slam.Model(voxel, 16, 40000, T, dev)
    inp = o3d.t.pipelines.slam.Frame(d0.rows, d0.columns, intr, dev)
    ray = o3d.t.pipelines.slam.Frame(d0.rows, d0.columns, intr, dev)
    poses = []
    t0 = time.perf_counter()
    for i, p in enumerate(names):
        inp.set_data_from_image("depth", o3d.t.io.read_image(p))
        inp.set_data_from_image("color", o3d.t.io.read_image(p.replace(".depth.png", ".color.jpg")))
        if i > 0:
            res = model.track_frame_to_model(inp, ray, 1000.0, 4.0, 0.07)
            T = T @ res.transformation
        poses.append(T.cpu().numpy())
        model.update_frame_pose(i, T)
        model.integrate(inp, 1000.0, 4.0, 8.0)
        model.synthesize_model_frame(ray, 1000.0, 0.1, 4.0, 8.0, False)
    return np.array(poses), 1e3 * (time.perf_counter() - t0) / len(names)


def open3d_odometry(o3d, names, K, T0):
    intr = o3d.camera.PinholeCameraIntrinsic(640, 480, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    opt = o3d.pipelines.odometry.OdometryOption()

    def rgbd(p):
        c = o3d.io.read_image(p.replace(".depth.png", ".color.jpg"))
        d = o3d.io.read_image(p)
        return o3d.geometry.RGBDImage.create_from_color_and_depth(c, d, 1000.0, 4.0, convert_rgb_to_intensity=True)

    prev = rgbd(names[0])
    T = T0.copy()
    poses = [T.copy()]
    fails = 0
    t0 = time.perf_counter()
    for p in names[1:]:
        cur = rgbd(p)
        ok, Tcp, _ = o3d.pipelines.odometry.compute_rgbd_odometry(
            cur, prev, intr, np.eye(4), o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm(), opt)
        if not ok:
            fails += 1
            Tcp = np.eye(4)
        T = T @ Tcp
        poses.append(T.copy())
        prev = cur
    return np.array(poses), 1e3 * (time.perf_counter() - t0) / len(names), fails


def _metrics(preds, truths):
    errs, good, total = [], 0, 0
    for p, t in zip(preds, truths):
        ok = np.isfinite(t)
        e = np.abs(p - t)[ok]
        hit = np.isfinite(e)
        errs.append(e[hit])
        good += int((e[hit] < 0.02).sum())
        total += int(ok.sum())
    e = np.concatenate(errs)
    return 1e3 * float(np.median(e)), good / max(total, 1)


def fusion_metric(args, poses, o3d, *, map="tsdf", render_poses=None):
    """Fuse frames 0, 2, 4, ... at ``poses`` (camera-to-world, all frames) and render the left-out frames
    1, 3, 5, ... at ``render_poses`` (default the same trajectory); returns (median mm, share within 2 cm,
    memory MiB)."""
    from stereo.io.rgbd import camera_from_pose

    K, (w, h) = args.K, (640, 480)
    fused = range(0, args.frames, 2)
    left = range(1, args.frames, 2)
    truths = [args.depths[i] for i in left]
    rp = poses if render_poses is None else render_poses
    lcams = [camera_from_pose(rp[i], K, w, h) for i in left]
    if map == "tsdf":
        from stereo.fusion.tsdf import TSDFVolume

        vol = TSDFVolume(voxel_size=args.voxel, trunc=args.trunc)
        for i in fused:
            vol.integrate(args.depths[i], camera_from_pose(poses[i], K, w, h), color=args.colors[i],
                          weighting="angle")
        mesh = vol.extract_mesh()
        mem = vol.memory().blocks_bytes / 2**20
        if o3d is not None:
            from bench.bench_fusion import raycast_mesh

            ml = o3d.geometry.TriangleMesh()
            ml.vertices = o3d.utility.Vector3dVector(mesh.vertices.astype(np.float64))
            ml.triangles = o3d.utility.Vector3iVector(mesh.faces.astype(np.int32))
            preds = raycast_mesh(o3d, ml, lcams)
        else:
            preds = [vol.raycast(c) for c in lcams]
    else:
        from stereo.fusion.surfels import SurfelMap

        sm = SurfelMap()
        for i in fused:
            sm.integrate(args.depths[i], camera_from_pose(poses[i], K, w, h), color=args.colors[i])
        preds = [sm.render(c, stable_only=True)[0] for c in lcams]
        mem = sm.memory_bytes() / 2**20
    med, cov = _metrics(preds, truths)
    return med, cov, mem


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--voxel", type=float, default=0.01)
    ap.add_argument("--trunc", type=float, default=0.04)
    ap.add_argument("--photometric", type=float, nargs="*", default=[],
                    help="extra runs with these photometric weights (colour resampled with f = 525 px)")
    ap.add_argument("--skip-open3d", action="store_true")
    ap.add_argument("--skip-fusion", action="store_true", help="skip the mesh / surfel ray-cast metric")
    ap.add_argument("--skip-robustness", action="store_true")
    ap.add_argument("--skip-surfels", action="store_true")
    args = ap.parse_args()

    from stereo.io.rgbd import read_7scenes

    root = data_dir(args.data) / "7scenes_tsdf_fusion"
    frames = read_7scenes(root, max_frames=args.frames)
    args.frames = len(frames)
    from stereo.pipelines.track import given_poses

    gt = given_poses(root, max_frames=args.frames)  # the pose files as stored (as Open3D's anchor reads them)
    args.gt = gt
    args.K = frames[0].camera.K
    args.depths = [f.load_depth() for f in frames]
    args.colors = [f.load_color() for f in frames]
    print(f"7-Scenes frames 0-{args.frames - 1}: voxel {args.voxel} m, truncation {args.trunc} m (our runs and "
          f"Open3D's read the frames from disk)")

    try:
        import open3d as o3d
    except Exception as e:  # noqa: BLE001 - any import failure means "not available"
        o3d = None
        print(f"(Open3D not available: {e})")
    if args.skip_open3d:
        o3d = None

    # warm the numba caches outside the timings
    from stereo.pipelines.track import track

    track(args.depths[:3], K=args.K, colors=args.colors[:3], voxel_size=0.04)
    if not args.skip_surfels:
        track(args.depths[:3], K=args.K, colors=args.colors[:3], voxel_size=0.04, map="surfels")

    rows = []
    depth_frames = root
    res_tsdf, row = run_ours(depth_frames, gt, args)
    rows.append(row)
    K_color = np.array([[525.0, 0, 320.0], [0, 525.0, 240.0], [0, 0, 1]])
    for pw in args.photometric:
        _, row = run_ours(depth_frames, gt, args, photometric=pw, color_K=K_color)
        rows.append(row)
    res_surf = None
    if not args.skip_surfels:
        res_surf, row = run_ours(depth_frames, gt, args, map="surfels")
        rows.append(row)
    if o3d is not None:
        names = [str(f.depth_path) for f in frames]
        p, ms = open3d_slam(o3d, names, args.K, gt[0], args.voxel)
        rows.append(("Open3D slam.Model frame-to-model", *_score(p, gt), 0, ms))
        p, ms, fails = open3d_odometry(o3d, names, args.K, gt[0])
        rows.append(("Open3D RGB-D odometry (hybrid, f2f)", *_score(p, gt), fails, ms))

    print()
    print(f"{'tracker':40s} {'ATE mm':>7s} {'RPE mm':>7s} {'RPE deg':>8s} {'lost':>5s} {'ms/frame':>9s}")
    for name, ate, tr, rot, lost, ms in rows:
        print(f"{name:40s} {ate:7.2f} {tr:7.2f} {rot:8.3f} {lost:5d} {ms:9.0f}")
    o3d_ms = next((r[5] for r in rows if r[0].startswith("Open3D slam")), None)
    if o3d_ms:
        print(f"\nspeed ours tsdf / Open3D slam.Model: {rows[0][5] / o3d_ms:.2f}x time per frame")
    print(f"ours tsdf stage ms/frame: " + ", ".join(f"{k} {1e3 * v / args.frames:.0f}"
                                                   for k, v in res_tsdf.timings.items()))

    if not args.skip_robustness:
        print("\nrobustness (ours, tsdf):")
        zeroed = [np.zeros_like(d) if i % 5 == 4 else d for i, d in enumerate(args.depths)]
        r1 = track(zeroed, K=args.K, colors=args.colors, voxel_size=args.voxel, trunc=args.trunc, init_pose=gt[0])
        a1 = _score(r1.poses, gt, r1.tracked)
        lost1 = [i for i, s in enumerate(r1.status) if s.startswith("lost")]
        print(f"  every 5th depth zeroed: lost {len(lost1)} frames {lost1[:6]}{'...' if len(lost1) > 6 else ''}; "
              f"ATE {a1[0]:.2f} mm over tracked frames (clean {rows[0][1]:.2f}), RPE {a1[1]:.2f} mm / {a1[2]:.3f} deg")
        keep = [i for i in range(args.frames) if not 40 <= i <= 44]
        r2 = track([args.depths[i] for i in keep], K=args.K, colors=[args.colors[i] for i in keep],
                   voxel_size=args.voxel, trunc=args.trunc, init_pose=gt[0])
        a2 = _score(r2.poses, gt[keep], r2.tracked)
        print(f"  frames 40-44 dropped (a jump): lost {r2.n_lost}; ATE {a2[0]:.2f} mm (clean {rows[0][1]:.2f}), "
              f"RPE {a2[1]:.2f} mm / {a2[2]:.3f} deg (the jump pair included)")

    if not args.skip_fusion:
        print("\nfusion of frames 0, 2, ... rendered at the left-out frames 1, 3, ... (bench_fusion's metric; the "
              "left-out frames at the poses of the same trajectory unless said):")
        print(f"{'model':44s} {'median mm':>9s} {'<2cm':>6s} {'MiB':>7s}")
        fr_rows = [("TSDF mesh, given poses", *fusion_metric(args, gt, o3d)),
                   ("TSDF mesh, estimated poses", *fusion_metric(args, res_tsdf.poses, o3d)),
                   ("  (left-out frames at the given poses)", *fusion_metric(args, res_tsdf.poses, o3d,
                                                                          render_poses=gt))]
        if not args.skip_surfels:
            fr_rows.append(("surfels, given poses", *fusion_metric(args, gt, o3d, map="surfels")))
            fr_rows.append(("surfels, estimated poses (surfel tracking)",
                            *fusion_metric(args, res_surf.poses, o3d, map="surfels")))
        for name, med, cov, mem in fr_rows:
            print(f"{name:44s} {med:9.2f} {cov:6.3f} {mem:7.1f}")
        g = fr_rows[0]
        print(f"estimated/given poses (TSDF): median {fr_rows[1][1] / g[1]:.3f}x, coverage {fr_rows[1][2] / g[2]:.3f}x")
        if not args.skip_surfels:
            sg = fr_rows[3]
            print(f"surfels/TSDF (given poses): median {sg[1] / g[1]:.3f}x, coverage {sg[2] / g[2]:.3f}x, "
                  f"memory {sg[3] / g[3]:.2f}x")


if __name__ == "__main__":
    main()
