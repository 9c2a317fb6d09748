"""Render docs/img/fusion_7scenes.png: the TSDF fusion of the 7-Scenes frames seen from a virtual camera.

Fuses every other frame at 1 cm voxels / 4 cm truncation (`stereo.pipelines.fuse.fuse`), meshes the volume,
and draws the mesh with `stereo.render.render_mesh` (the renderer behind `stereo render`) from a camera 0.6 m
behind and 0.25 m above frame 0's, tilted down by 12 degrees: the fused colours with headlight shading
(left) and the normals as colours (right). The same pictures from the command line:

    stereo fuse --rgbd ../shared/data/7scenes_tsdf_fusion --step 2 --voxel-size 0.01 --trunc 0.04 -o room.ply
    stereo render room.ply -o room.png --cameras view.json --antialias 2
    stereo render room.ply -o room_normals.png --cameras view.json --color normal

(`view.json`: the camera below, written with `stereo.io.cameras.write_cameras_json`.) Run from the
repository root:

    python docs/render_fusion.py [--half]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def view_camera(c0):
    """Frame 0's camera pulled back along its axis and up a little, tilted down a little."""
    from stereo.geometry.camera import Camera

    a = np.deg2rad(12)
    tilt = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    R = tilt @ c0.R
    C = c0.center - 0.6 * c0.R[2] - 0.25 * c0.R[1]
    K = c0.K.copy()
    K[0, 0] = K[1, 1] = 480.0
    return Camera(K, R, -R @ C, 640, 480, "view")


def main():
    import imageio.v3 as iio

    from stereo.pipelines.fuse import fuse
    from stereo.render import render_mesh

    data = ROOT.parent / "shared" / "data" / "7scenes_tsdf_fusion"
    res = fuse(rgbd=data, step=2, voxel_size=0.01, trunc=0.04)
    m = res.mesh
    from stereo.io.rgbd import read_7scenes

    cam = view_camera(read_7scenes(data, step=2)[0].camera)
    kw = dict(colors=m.colors, normals=m.normals, supersample=2)
    shaded = render_mesh(m.vertices, m.faces, cam, **kw)
    normals = render_mesh(m.vertices, m.faces, cam, color="normal", **kw)
    img = np.concatenate([shaded.image, np.full((cam.height, 8, 3), 255, np.uint8), normals.image], axis=1)
    if "--half" in sys.argv:
        img = img[::2, ::2]
    out = ROOT / "docs" / "img" / "fusion_7scenes.png"
    iio.imwrite(out, img)
    print(f"wrote {out.relative_to(ROOT)}: {m.n_faces} faces, {shaded.coverage:.0%} of pixels covered, "
          f"drawn in {shaded.timings['raster']:.2f} s")


if __name__ == "__main__":
    main()
