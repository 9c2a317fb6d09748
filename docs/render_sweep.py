"""Render docs/img/temple_fused*.png: `stereo sweep --all` then `stereo fuse --points` on a Middlebury temple set.

Runs the documented road with the library calls of the two commands (default settings, the dataset
README's bounding box), then splats the fused coloured points into two virtual views (a camera of the set
and one 90 degrees around the object) with a z-buffer, side by side. Run from the repository root:

    python docs/render_sweep.py [--set templeSparseRing|templeRing] [--scale 0.5] [--cloud FILE] [--out PNG]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BBOXES = {"templeRing": ((-0.023121, -0.038009, -0.091940), (0.078626, 0.121636, -0.017395)),
          "templeSparseRing": ((-0.073568, 0.021728, -0.012445), (0.028855, 0.181892, 0.062736))}


def splat(points, colors, cam, radius=1):
    """Nearest-point z-buffer image of coloured points seen by ``cam`` (black background)."""
    uv, z = cam.project(points.astype(np.float64))
    img = np.zeros((cam.height, cam.width, 3), np.uint8)
    zbuf = np.full((cam.height, cam.width), np.inf)
    order = np.argsort(-z)  # far first, near overwrite
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            u = np.rint(uv[order, 0]).astype(int) + dx
            v = np.rint(uv[order, 1]).astype(int) + dy
            ok = (z[order] > 0) & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
            u, v, zz, c = u[ok], v[ok], z[order][ok], colors[order][ok]
            closer = zz < zbuf[v, u]
            img[v[closer], u[closer]] = c[closer]
            zbuf[v[closer], u[closer]] = zz[closer]
    return img


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", default="templeSparseRing", choices=["templeSparseRing", "templeRing"])
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--cloud", default=None, help="a fused cloud already computed (bench_mvs.py --save): render only")
    ap.add_argument("--out", default=None, help="the picture (default docs/img/temple_fused.png for templeSparseRing, "
                    "docs/img/temple_fused_ring.png for templeRing)")
    args = ap.parse_args()
    import imageio.v3 as iio

    from stereo.geometry.camera import Camera
    from stereo.geometry.synthetic import look_at
    from stereo.io.cameras import read_cameras
    from stereo.pipelines.fuse import fuse_points
    from stereo.pipelines.sweep import sweep_all

    d = ROOT.parent / "shared" / "data" / "middlebury_mview" / args.set
    par = "templeSR_par.txt" if args.set == "templeSparseRing" else "templeR_par.txt"
    cams = read_cameras(d / par)
    BBOX = BBOXES[args.set]
    names = list(cams)
    if args.cloud:
        from stereo.io.ply import read_ply

        cloud = read_ply(args.cloud)
        points, colors = cloud.points, cloud.colors
    else:
        res = sweep_all(d, cams, bbox=BBOX, scale=args.scale)
        cloud = fuse_points([res[n].depth for n in names], [res[n].camera for n in names],
                            colors=[res[n].image for n in names], bbox=BBOX)
        points, colors = cloud.points, cloud.colors
    print(f"{args.set}: {len(points)} fused points")
    c0 = cams[names[0]]
    centre = 0.5 * (np.array(BBOX[0]) + np.array(BBOX[1]))
    dist = float(np.linalg.norm(c0.center - centre))
    off = c0.center - centre
    rot = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)  # 90 degrees about the world y axis
    R1, t1 = look_at(centre + rot @ off, centre, up=-c0.R[1])
    K = c0.K.copy()
    views = [c0, Camera(K, R1, t1, c0.width, c0.height, "side")]
    del dist
    img = np.concatenate([splat(points, colors, v) for v in views], axis=1)
    out = Path(args.out) if args.out else ROOT / "docs" / "img" / (
        "temple_fused.png" if args.set == "templeSparseRing" else "temple_fused_ring.png")
    iio.imwrite(out, img[::2, ::2] if img.shape[1] > 1000 else img)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
