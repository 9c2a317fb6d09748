"""fuse(): sweep-style folders, arrays, bad inputs, memory refusal, and the 7-Scenes frames."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import InputError, ResourceError
from stereo.fusion.synthetic import orbit_cameras, sphere_depth
from stereo.pipelines.fuse import fuse, read_render_camera

C0 = np.array([0.0, 0.0, 0.0])


def _scene(n=6, w=96, h=72):
    cams = orbit_cameras(n, radius=2.0, width=w, height=h)
    return cams, [sphere_depth(c, C0, 0.5) for c in cams]


def test_fuse_arrays():
    cams, depths = _scene()
    res = fuse(depths, cams, voxel_size=0.03, weighting="angle")
    assert res.frames == [c.name for c in cams]
    assert set(res.timings) == {"load", "integrate", "mesh", "total"} and res.options["voxel_size"] == 0.03
    err = np.abs(np.linalg.norm(res.mesh.vertices, axis=1) - 0.5)
    assert np.median(err) < 0.1 * 0.03 and np.percentile(err, 99) < 0.03
    assert res.memory.blocks_bytes < res.memory.dense_bytes


def test_fuse_sweep_folder(tmp_path):
    from stereo.io.cameras import write_cameras_json
    from stereo.io.disparity import write_pfm

    cams, depths = _scene(n=4)
    d = tmp_path / "sweep"
    d.mkdir()
    for c, z in zip(cams, depths):
        write_pfm(d / f"{c.name}.pfm", z)
    write_cameras_json(d / "cameras.json", {f"{c.name}.png": c for c in cams})
    seen = []
    res = fuse(d, d / "cameras.json", voxel_size=0.03, progress=lambda i, n, name: seen.append((i, n, name)))
    assert seen == [(i, 4, c.name) for i, c in enumerate(cams)] + [(4, 4, "mesh"), (4, 4, "done")]
    assert res.mesh.n_faces > 500
    # a camera file for --render: the first camera of cameras.json
    cam = read_render_camera(d / "cameras.json", like=cams[0])
    np.testing.assert_allclose(cam.center, cams[0].center)
    got = res.volume.raycast(cam)
    ok = np.isfinite(got) & np.isfinite(depths[0])
    assert ok.sum() > 0.85 * np.isfinite(depths[0]).sum()  # 4 views at 96x72: the rim is seen by one
    assert np.median(np.abs(got - depths[0])[ok]) < 0.003


def test_fuse_bad_inputs(tmp_path):
    cams, depths = _scene(n=3)
    with pytest.raises(InputError, match="same count.*3 depth maps and 2 cameras"):
        fuse(depths, cams[:2], voxel_size=0.03)
    with pytest.raises(InputError, match="either rgbd"):
        fuse(depths, cams, rgbd=tmp_path)
    with pytest.raises(InputError, match="empty volume"):
        fuse(depths, cams, voxel_size=0.03, bbox=((5, 5, 5), (6, 6, 6)))
    with pytest.raises(InputError, match="depth map 'view000' has no valid depth"):
        fuse([np.full((72, 96), np.nan, np.float32)] * 3, cams, voxel_size=0.03)
    # every map is checked, not only the first (which the default voxel size needs)
    for bad in (np.full((72, 96), np.nan, np.float32), -np.abs(np.nan_to_num(depths[1], nan=1.0))):
        with pytest.raises(InputError, match=r"depth map 'view001' has no valid depth \(every value is NaN"):
            fuse([depths[0], bad, depths[2]], cams, voxel_size=0.03)
    with pytest.raises(InputError, match="weighting"):
        fuse(depths, cams, weighting="cos")
    # a voxel size that would need more memory than the machine has: refused with the estimate
    with pytest.raises(ResourceError, match=r"would need about [0-9.]+ GiB"):
        fuse(depths, cams, voxel_size=1e-5)
    from stereo.io.cameras import write_cameras_json
    from stereo.io.disparity import write_pfm

    d = tmp_path / "sweep"
    d.mkdir()
    for c, z in zip(cams, depths):
        write_pfm(d / f"{c.name}.pfm", z)
    write_cameras_json(d / "cameras.json", cams[:2])
    with pytest.raises(InputError, match="3 depth maps, 2 cameras; no camera for view002"):
        fuse(d, d / "cameras.json")


def test_fuse_7scenes_subset(shared_data):
    """Every other frame of the first 24, then ray-cast from three left-out frames (at half resolution)."""
    from stereo.io.rgbd import read_7scenes

    root = shared_data / "7scenes_tsdf_fusion"
    if not root.is_dir():
        pytest.skip("7scenes_tsdf_fusion not present")
    res = fuse(rgbd=root, step=2, max_frames=12, voxel_size=0.02, trunc=0.06)
    assert res.mesh.n_faces > 10000 and res.mesh.colors is not None
    errs = []
    for f in read_7scenes(root, start=5, step=8, max_frames=3):
        cam = f.camera.scaled(0.5)
        truth = f.load_depth()[::2, ::2]
        got = res.volume.raycast(cam)
        e = np.abs(got - truth)[np.isfinite(truth)]
        errs.append(np.where(np.isfinite(e), e, np.inf))
    e = np.concatenate(errs)
    assert np.median(e) < 0.012
    assert (e < 0.02).mean() > 0.75
