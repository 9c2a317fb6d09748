"""TSDF fusion on the 7-Scenes frames: ours next to Open3D's ScalableTSDFVolume, in one process.

Fuses every other frame (0, 2, 4, ...) of ../shared/data/7scenes_tsdf_fusion with the same voxel size and
truncation, ray-casts each mesh from the cameras of the left-out frames (1, 3, 5, ...) with Open3D's
RaycastingScene (the same renderer for both meshes; ours is also ray-cast from its own TSDF), and compares
with those frames' measured depth: the median absolute depth difference over pixels where both exist, and
the share of measured pixels that the mesh reproduces within 2 cm (missing = not reproduced). Also prints
integration time per 640x480 frame, meshing time and peak memory (resident-set growth) for both.

Memory and accuracy come from one pass of each method alone. The times come from ``--rounds`` further rounds
in which both build fresh volumes frame by frame in turn (who goes first alternates) and then mesh in turn, so
the load of a shared machine falls on both alike; the table gives the median over the rounds and the ratios
are those of the same rounds. OpenMP threads wait passively (``OMP_WAIT_POLICY=PASSIVE`` unless set): on a
busy machine spinning threads made Open3D's integration 10-20x slower (numba's omp layer shares the setting).

Open3D is optional (bench only): ``pip install open3d-cpu==0.19.*`` (it needs Debian's libusb-1.0-0).
open3d-cpu 0.19's ScalableTSDFVolume integrates on CPU; 0.20.0's does not.

    python bench/bench_fusion.py [--voxel 0.01] [--trunc 0.04] [--eval-step 1] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before numba's or Open3D's OpenMP starts


def rss_reset():
    """Reset the kernel's peak-RSS counter (Linux >= 4.0) and return the current RSS in bytes."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass
    return _status("VmRSS")


def _status(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    return 0


def peak_since(base):
    return max(0, _status("VmHWM") - base)


def metrics(pred, truth):
    ok = np.isfinite(truth)
    e = np.abs(pred - truth)[ok]
    hit = np.isfinite(e)
    return e[hit], (e[hit] < 0.02).sum(), ok.sum()


def raycast_mesh(o3d, mesh_legacy, cams):
    """Depth maps of a triangle mesh seen by our cameras, via Open3D's RaycastingScene."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh_legacy))
    out = []
    for cam in cams:
        T = np.eye(4)
        T[:3, :3] = cam.R
        T[:3, 3] = cam.t
        rays = scene.create_rays_pinhole(o3d.core.Tensor(cam.K), o3d.core.Tensor(T), cam.width, cam.height)
        ans = scene.cast_rays(rays)
        t = ans["t_hit"].numpy()
        d = rays.numpy()[..., 3:6]
        depth = t * (d @ cam.R[2])
        out.append(np.where(np.isfinite(depth), depth, np.nan).astype(np.float32))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "7scenes_tsdf_fusion"))
    ap.add_argument("--voxel", type=float, default=0.01)
    ap.add_argument("--trunc", type=float, default=0.04)
    ap.add_argument("--eval-step", type=int, default=1, help="use every k-th left-out frame for the comparison")
    ap.add_argument("--mesh-out", default=None, help="write our mesh here (PLY)")
    ap.add_argument("--weighting", default="angle",
                    help="our per-measurement weights (as stereo fuse --weighting): constant, angle, depth or angle+depth")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved timing rounds (0: times of the memory pass)")
    args = ap.parse_args()

    from stereo.fusion.tsdf import TSDFVolume
    from stereo.io.rgbd import read_7scenes

    fused = read_7scenes(args.data, step=2)
    left = read_7scenes(args.data, start=1, step=2)[:: args.eval_step]
    print(f"7-Scenes: fuse {len(fused)} frames (every other), evaluate on {len(left)} left-out frames; "
          f"voxel {args.voxel} m, truncation {args.trunc} m")
    depths = [f.load_depth() for f in fused]
    colors = [f.load_color() for f in fused]
    truths = [f.load_depth() for f in left]
    lcams = [f.camera for f in left]

    # ---------------------------------------------------------------- ours
    warm = TSDFVolume(voxel_size=args.voxel, trunc=args.trunc)  # compile / load the numba cache outside the timing
    warm.integrate(depths[0][:48, :64], fused[0].camera.scaled(0.1), color=colors[0][:48, :64])
    warm.extract_mesh()
    warm.raycast(fused[0].camera.scaled(0.1))
    del warm

    def ours_new():
        return TSDFVolume(voxel_size=args.voxel, trunc=args.trunc)

    def ours_step(vol, i):
        vol.integrate(depths[i], fused[i].camera, color=colors[i], weighting=args.weighting)

    base = rss_reset()
    vol = ours_new()
    t_int = [timed(ours_step, vol, i) for i in range(len(fused))]
    t0 = time.perf_counter()
    mesh = vol.extract_mesh()
    t_mesh = time.perf_counter() - t0
    peak_ours = peak_since(base)
    mem = vol.memory()
    t0 = time.perf_counter()
    ours_tsdf = [vol.raycast(c) for c in lcams]
    t_ray = (time.perf_counter() - t0) / len(lcams)
    if args.mesh_out:
        mesh.write(args.mesh_out, overwrite=True)

    rows = []
    try:
        import open3d as o3d
    except Exception as e:  # noqa: BLE001 - any import failure (missing libusb, ...) means "not available"
        o3d = None
        print(f"(Open3D not available: {e}; pip install open3d-cpu==0.19.* for the comparison)")

    def add_row(name, preds, ti, tm, peak, extra=""):
        errs, good, total = [], 0, 0
        for p, t in zip(preds, truths):
            e, g, n = metrics(p, t)
            errs.append(e)
            good += g
            total += n
        e = np.concatenate(errs)
        rows.append((name, 1000 * np.median(e), good / total, 1000 * ti, tm, peak / 2**20, extra))

    ours_ti, ours_tm = float(np.mean(t_int)), t_mesh
    if o3d is not None:
        import cv2

        intr = o3d.camera.PinholeCameraIntrinsic(640, 480, *fused[0].camera.K[[0, 1, 0, 1], [0, 1, 2, 2]])
        raws = [(cv2.imread(str(f.depth_path), cv2.IMREAD_UNCHANGED),
                 np.ascontiguousarray(np.clip(f.load_color(), 0, 255).astype(np.uint8))) for f in fused]
        poses = []
        for f in fused:
            T = np.eye(4)
            T[:3, :3] = f.camera.R
            T[:3, 3] = f.camera.t
            poses.append(T)

        def o3d_new():
            return o3d.pipelines.integration.ScalableTSDFVolume(
                voxel_length=args.voxel, sdf_trunc=args.trunc,
                color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8)

        def o3d_step(tv, i):
            draw, col = raws[i]
            rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
                o3d.geometry.Image(col), o3d.geometry.Image(draw), depth_scale=1000.0, depth_trunc=100.0,
                convert_rgb_to_intensity=False)
            tv.integrate(rgbd, intr, poses[i])

        base = rss_reset()
        tv = o3d_new()
        t_o = [timed(o3d_step, tv, i) for i in range(len(fused))]
        t0 = time.perf_counter()
        om = tv.extract_triangle_mesh()
        t_om = time.perf_counter() - t0
        peak_o = peak_since(base)
        o3d_ti, o3d_tm = float(np.mean(t_o)), t_om

        # timing rounds: fresh volumes, frames in turn, then meshing in turn
        rounds = []
        for r in range(args.rounds):
            va, vb = ours_new(), o3d_new()
            ta, tb = [], []
            for i in range(len(fused)):
                pair = [(ta, ours_step, va), (tb, o3d_step, vb)]
                for ts, fn, v in (pair if (i + r) % 2 == 0 else pair[::-1]):
                    ts.append(timed(fn, v, i))
            pair = [(va.extract_mesh, []), (vb.extract_triangle_mesh, [])]
            for fn, ts in (pair if r % 2 == 0 else pair[::-1]):
                ts.append(timed(fn))
            rounds.append((np.mean(ta), pair[0][1][0], np.mean(tb), pair[1][1][0]))
            print(f"round {r + 1}: integration ours {1000 * rounds[-1][0]:.1f} / Open3D {1000 * rounds[-1][2]:.1f} ms "
                  f"per frame = {rounds[-1][0] / rounds[-1][2]:.2f}x; meshing {rounds[-1][1]:.3f} / "
                  f"{rounds[-1][3]:.3f} s = {rounds[-1][1] / rounds[-1][3]:.2f}x", flush=True)
            del va, vb
        if rounds:
            a = np.array(rounds)
            ours_ti, ours_tm, o3d_ti, o3d_tm = (float(x) for x in np.median(a, axis=0))
            r_int = float(np.median(a[:, 0] / a[:, 2]))
            r_mesh = float(np.median(a[:, 1] / a[:, 3]))
        else:
            r_int, r_mesh = ours_ti / o3d_ti, ours_tm / o3d_tm

    add_row("ours, TSDF ray cast", ours_tsdf, ours_ti, ours_tm, peak_ours, f"{1000 * t_ray:.0f} ms/view ray cast")
    if o3d is not None:
        ml = o3d.geometry.TriangleMesh()
        ml.vertices = o3d.utility.Vector3dVector(mesh.vertices.astype(np.float64))
        ml.triangles = o3d.utility.Vector3iVector(mesh.faces.astype(np.int32))
        add_row("ours, mesh ray cast", raycast_mesh(o3d, ml, lcams), ours_ti, ours_tm, peak_ours)
        add_row("Open3D ScalableTSDF, mesh ray cast", raycast_mesh(o3d, om, lcams), o3d_ti, o3d_tm, peak_o,
                f"{len(om.triangles)} faces")

    print(f"ours: {mesh.n_vertices} vertices, {mesh.n_faces} faces; {mem}")
    print()
    print(f"{'method':38s} {'median mm':>9s} {'<2cm':>6s} {'ms/frame':>9s} {'mesh s':>7s} {'peak MiB':>9s}")
    for name, med, cov, ti, tm, pk, extra in rows:
        print(f"{name:38s} {med:9.2f} {cov:6.3f} {ti:9.1f} {tm:7.2f} {pk:9.0f}  {extra}")
    if o3d is not None:
        how = f"median of {args.rounds} interleaved rounds" if args.rounds else "one pass each"
        print(f"\nratios ours/Open3D ({how}): integration {r_int:.2f}x time, meshing {r_mesh:.2f}x, "
              f"peak memory {rows[0][5] / max(rows[-1][5], 1e-9):.2f}x")


def timed(fn, *a):
    """Wall time of ``fn(*a)`` in seconds."""
    t0 = time.perf_counter()
    fn(*a)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
