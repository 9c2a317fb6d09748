"""7-Scenes and TUM RGB-D readers: layouts, depth scaling, pose conversion, timestamp association."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stereo.errors import FormatError, InputError
from stereo.io.rgbd import camera_from_pose, detect_rgbd_layout, read_7scenes, read_rgbd, read_tum


def _pose(angle: float, t) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = t
    return T


def _write_7scenes(root, n=3, w=16, h=12):
    K = np.array([[20.0, 0, 7.5], [0, 20.0, 5.5], [0, 0, 1]])
    np.savetxt(root / "camera-intrinsics.txt", K)
    for i in range(n):
        d = np.full((h, w), 1000 + 100 * i, np.uint16)
        d[0, 0] = 0
        d[1, 1] = 65535
        cv2.imwrite(str(root / f"frame-{i:06d}.depth.png"), d)
        cv2.imwrite(str(root / f"frame-{i:06d}.color.png"), np.full((h, w, 3), (10, 20, 30 + i), np.uint8))  # BGR
        np.savetxt(root / f"frame-{i:06d}.pose.txt", _pose(0.1 * i, [0.1 * i, 0.2, -0.3]))
    return K


def test_7scenes_layout(tmp_path):
    K = _write_7scenes(tmp_path)
    assert detect_rgbd_layout(tmp_path) == "7scenes"
    frames = read_rgbd(tmp_path)
    assert [f.name for f in frames] == ["frame-000000", "frame-000001", "frame-000002"]
    f = frames[2]
    np.testing.assert_allclose(f.camera.K, K)
    # camera-to-world pose -> world-to-camera: the centre is the pose's translation, and a point on the
    # optical axis at depth 1 maps to T @ (0, 0, 1)
    T = _pose(0.2, [0.2, 0.2, -0.3])
    np.testing.assert_allclose(f.camera.center, T[:3, 3], atol=1e-12)
    X = (T @ [0, 0, 1.0, 1])[:3]
    uv, z = f.camera.project(X[None])
    np.testing.assert_allclose(uv[0], [7.5, 5.5], atol=1e-9)
    assert z[0] == pytest.approx(1.0)
    d = f.load_depth()
    assert d.dtype == np.float32 and d[5, 5] == pytest.approx(1.2)
    assert np.isnan(d[0, 0]) and np.isnan(d[1, 1])
    c = f.load_color()
    assert c.shape == (12, 16, 3) and tuple(c[0, 0]) == (32.0, 20.0, 10.0)  # RGB
    assert [f.name for f in read_7scenes(tmp_path, step=2)] == ["frame-000000", "frame-000002"]
    assert [f.name for f in read_7scenes(tmp_path, start=1, max_frames=1)] == ["frame-000001"]


def test_7scenes_errors(tmp_path):
    with pytest.raises(FormatError, match="neither"):
        detect_rgbd_layout(tmp_path)
    _write_7scenes(tmp_path, n=2)
    (tmp_path / "frame-000001.pose.txt").unlink()
    with pytest.raises(FormatError, match="pose"):
        read_7scenes(tmp_path)
    with pytest.raises(InputError, match="step"):
        read_7scenes(tmp_path, step=0)
    with pytest.raises(InputError, match="layout"):
        read_rgbd(tmp_path, layout="kinect")
    bad = np.eye(4)
    bad[:3, :3] *= 2
    with pytest.raises(FormatError, match="rotation"):
        camera_from_pose(bad, np.eye(3), 4, 4)


def _quat(angle):  # rotation about y, as qx qy qz qw
    return [0.0, np.sin(angle / 2), 0.0, np.cos(angle / 2)]


def test_tum_layout_association_and_interpolation(tmp_path):
    (tmp_path / "depth").mkdir()
    (tmp_path / "rgb").mkdir()
    w, h = 640, 480  # the size of the ROS default intrinsics used below
    dl, rl = ["# depth maps", "# file"], ["# colour"]
    for i, ts in enumerate([1.000, 1.033, 1.066, 5.0]):
        cv2.imwrite(str(tmp_path / f"depth/{ts:.6f}.png"), np.full((h, w), 5000 + 500 * i, np.uint16))
        dl.append(f"{ts:.6f} depth/{ts:.6f}.png")
        rts = ts + 0.005
        cv2.imwrite(str(tmp_path / f"rgb/{rts:.6f}.png"), np.full((h, w, 3), 100, np.uint8))
        rl.append(f"{rts:.6f} rgb/{rts:.6f}.png")
    (tmp_path / "depth.txt").write_text("\n".join(dl) + "\n")
    (tmp_path / "rgb.txt").write_text("\n".join(rl) + "\n")
    # ground truth at 0.99 and 1.09 s only: frames at 1.000..1.066 are interpolated, 5.0 s has none near
    gt = ["# timestamp tx ty tz qx qy qz qw",
          " ".join(map(str, [0.99, 0.0, 0.0, 0.0] + _quat(0.0))),
          " ".join(map(str, [1.09, 1.0, 0.0, 0.0] + _quat(0.5)))]
    (tmp_path / "groundtruth.txt").write_text("\n".join(gt) + "\n")
    assert detect_rgbd_layout(tmp_path) == "tum"
    with pytest.raises(FormatError, match="ground-truth"):
        read_tum(tmp_path, max_time_diff=0.001)
    frames = read_tum(tmp_path, max_time_diff=0.06)
    assert len(frames) == 3  # the 5.0 s frame has no pose
    f = frames[1]
    a = (1.033 - 0.99) / 0.1
    np.testing.assert_allclose(f.camera.center, [a, 0, 0], atol=1e-9)
    # world-to-camera rotation = transpose of the interpolated camera-to-world rotation (0.5 a about y)
    ang = 0.5 * a
    Rcw = np.array([[np.cos(ang), 0, np.sin(ang)], [0, 1, 0], [-np.sin(ang), 0, np.cos(ang)]])
    np.testing.assert_allclose(f.camera.R, Rcw.T, atol=1e-9)
    assert f.load_depth()[0, 0] == pytest.approx(1.1)  # 5500 / 5000
    assert f.color_path is not None and f.color_path.name == "1.038000.png"
    np.testing.assert_allclose(f.camera.K[0, 0], 525.0)  # ROS default when the folder names no sensor


def test_default_intrinsics_must_fit_the_frames(tmp_path):
    """Frames resized from 640x480 without a camera-intrinsics.txt: the default intrinsics' principal point
    lies outside them, and the readers refuse them (7-Scenes and TUM), naming the folder and the fix."""
    seven = tmp_path / "seven"
    seven.mkdir()
    _write_7scenes(seven, n=2, w=160, h=120)
    (seven / "camera-intrinsics.txt").unlink()
    with pytest.raises(FormatError, match=r"'.*seven' has no camera-intrinsics.txt, and the default 7-Scenes "
                                          r"\(640x480\) intrinsics do not fit its frames: its principal point "
                                          r"\(320.0, 240.0\) lies outside the 160x120 image.*camera-intrinsics.txt"):
        read_rgbd(seven)
    np.savetxt(seven / "camera-intrinsics.txt", [[150.0, 0, 80], [0, 150, 60], [0, 0, 1]])
    assert read_rgbd(seven)[0].camera.K[0, 2] == 80
    np.savetxt(seven / "camera-intrinsics.txt", [[150.0, 0, 320], [0, 150, 240], [0, 0, 1]])
    with pytest.raises(FormatError, match=r"intrinsics file .*: its principal point \(320.0, 240.0\) lies outside"):
        read_7scenes(seven)
    tum = tmp_path / "tum"
    (tum / "depth").mkdir(parents=True)
    cv2.imwrite(str(tum / "depth/1.0.png"), np.full((120, 160), 5000, np.uint16))
    (tum / "depth.txt").write_text("1.0 depth/1.0.png\n")
    (tum / "groundtruth.txt").write_text(" ".join(map(str, [1.0, 0.0, 0.0, 0.0] + _quat(0.0))) + "\n")
    with pytest.raises(FormatError, match=r"no camera-intrinsics.txt, and the ROS default \(640x480\) intrinsics "
                                          r"do not fit its frames: its principal point \(319.5, 239.5\)"):
        read_tum(tum)
    with pytest.raises(FormatError, match=r"the intrinsics K: its principal point \(500.0, 60.0\) lies outside.*"
                                          r"resized\?\)$"):
        read_tum(tum, K=[[150.0, 0, 500], [0, 150, 60], [0, 0, 1]])
    assert len(read_tum(tum, K=[[150.0, 0, 80], [0, 150, 60], [0, 0, 1]])) == 1


def test_7scenes_real_reprojection(shared_data):
    root = shared_data / "7scenes_tsdf_fusion"
    if not root.is_dir():
        pytest.skip("7scenes_tsdf_fusion not present")
    f0, f20 = read_7scenes(root, step=20, max_frames=2)
    np.testing.assert_allclose(f0.camera.K, [[585, 0, 320], [0, 585, 240], [0, 0, 1]])
    d0 = f0.load_depth()
    assert 0.5 < np.nanmedian(d0) < 4.0
    X = f0.camera.backproject(d0)[::4, ::4].reshape(-1, 3)
    X = X[np.isfinite(X).all(1)]
    uv, z = f20.camera.project(X)
    ui, vi = np.round(uv).astype(int).T
    ok = (ui >= 0) & (vi >= 0) & (ui < 640) & (vi < 480) & (z > 0)
    d20 = f20.load_depth()
    diff = np.abs(d20[vi[ok], ui[ok]] - z[ok])
    diff = diff[np.isfinite(diff)]
    assert diff.size > 5000 and np.median(diff) < 0.01  # README: 5.8 mm
