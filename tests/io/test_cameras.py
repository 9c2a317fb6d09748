"""Camera readers on small written files: Middlebury par, COLMAP text, VGG .P, JSON; bad input with line numbers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from stereo.errors import FormatError
from stereo.geometry.camera import Camera
from stereo.io.cameras import (read_cameras, read_cameras_json, read_colmap, read_par, read_vgg, undistort_image,
                               write_cameras_json)


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


K1 = np.array([[500.0, 0.0, 319.5], [0.0, 505.0, 239.5], [0.0, 0.0, 1.0]])
R1 = _rz(0.3) @ _rx(0.2)
T1 = np.array([0.1, -0.2, 0.6])


def _par_line(name, K, R, t):
    return " ".join([name] + [f"{v:.17g}" for v in np.concatenate([K.ravel(), R.ravel(), t])])


def _write_par(path, lines, count=None):
    path.write_text(f"{len(lines) if count is None else count}\n" + "\n".join(lines) + "\n")


# ------------------------------------------------------------------------------------------------ par

def test_par_round_trip(tmp_path):
    p = tmp_path / "scene_par.txt"
    _write_par(p, [_par_line("a.png", K1, R1, T1), _par_line("b.png", K1, np.eye(3), np.zeros(3))])
    cams = read_par(p, size=(640, 480))
    assert list(cams) == ["a.png", "b.png"]
    a = cams["a.png"]
    np.testing.assert_allclose(a.K, K1)
    np.testing.assert_allclose(a.R, R1)
    np.testing.assert_allclose(a.t, T1)
    assert (a.width, a.height) == (640, 480)
    # P = K [R | t] maps world to image
    X = np.array([[0.05, 0.02, 0.3]])
    uv, _ = a.project(X)
    x = K1 @ (R1 @ X[0] + T1)
    np.testing.assert_allclose(uv[0], x[:2] / x[2])


def test_par_size_from_image_or_estimated(tmp_path):
    import imageio.v3 as iio

    p = tmp_path / "s_par.txt"
    _write_par(p, [_par_line("a.png", K1, R1, T1), _par_line("b.png", K1, R1, T1)])
    iio.imwrite(tmp_path / "a.png", np.zeros((500, 700), np.uint8))
    cams = read_cameras(p)
    assert (cams["a.png"].width, cams["a.png"].height) == (700, 500)
    assert not cams["a.png"].extra.get("size_estimated")
    assert (cams["b.png"].width, cams["b.png"].height) == (640, 480)
    assert cams["b.png"].extra["size_estimated"]
    # an image whose size cannot hold the principal point (a crop, or another picture) does not match
    iio.imwrite(tmp_path / "a.png", np.zeros((30, 40), np.uint8))
    with pytest.raises(FormatError, match=r"camera 'a\.png': its principal point \(.*\) lies outside the 40x30 image"):
        read_cameras(p)


@pytest.mark.parametrize("lines,count,line_no,msg", [
    (["a.png 1 2 3"], None, 2, "expected 22 fields"),
    ([_par_line("a.png", K1, R1, T1), _par_line("b.png", K1, R1, T1).replace(" 500 ", " x5 ", 1)], None, 3,
     "expected a number"),
    ([_par_line("a.png", K1, 2 * R1, T1)], None, 2, "rotation"),
    ([_par_line("a.png", K1, R1, T1), _par_line("a.png", K1, R1, T1)], None, 3, "twice"),
    ([_par_line("a.png", K1, R1, T1)], 3, 1, "announces 3 images"),
])
def test_par_malformed_line_numbers(tmp_path, lines, count, line_no, msg):
    p = tmp_path / "bad_par.txt"
    _write_par(p, lines, count)
    with pytest.raises(FormatError, match=f"line {line_no}: .*{msg}"):
        read_par(p, size=(640, 480))


def test_par_bad_count_line(tmp_path):
    p = tmp_path / "bad_par.txt"
    p.write_text("two\n" + _par_line("a.png", K1, R1, T1) + "\n")
    with pytest.raises(FormatError, match="line 1: expected the number of images"):
        read_par(p)


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(FormatError, match="does not exist"):
        read_cameras(tmp_path / "nope_par.txt")
    (tmp_path / "e_par.txt").write_text("")
    with pytest.raises(FormatError, match="empty"):
        read_cameras(tmp_path / "e_par.txt")
    (tmp_path / "x.yaml").write_text("a: 1")
    with pytest.raises(FormatError, match="cannot tell the format"):
        read_cameras(tmp_path / "x.yaml")


# --------------------------------------------------------------------------------------------- COLMAP

def _quat(R):
    """Quaternion (w, x, y, z) of a rotation matrix (trace > 0 branch suffices for the test rotations)."""
    w = np.sqrt(1.0 + np.trace(R)) / 2
    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])


def _write_colmap(d, cam_lines, img_lines, pts_lines=None):
    d.mkdir(exist_ok=True)
    (d / "cameras.txt").write_text("# Camera list\n" + "\n".join(cam_lines) + "\n")
    (d / "images.txt").write_text("# Image list\n# two lines each\n" + "\n".join(img_lines) + "\n")
    if pts_lines is not None:
        (d / "points3D.txt").write_text("# 3D points\n" + "\n".join(pts_lines) + "\n")


def test_colmap_models_and_quaternions(tmp_path):
    d = tmp_path / "sparse"
    R = _rz(0.4) @ _rx(-0.1)
    q = _quat(R)
    cam_lines = ["1 SIMPLE_PINHOLE 100 80 90 50 40", "2 PINHOLE 100 80 90 95 50.5 40.5",
                 "3 SIMPLE_RADIAL 100 80 90 50 40 0.01", "4 RADIAL 100 80 90 50 40 0.01 -0.002",
                 "5 OPENCV 100 80 90 95 50 40 0.01 -0.002 0.001 0.0005"]
    img_lines = []
    for i in range(1, 6):
        img_lines += [f"{i} {q[0]} {q[1]} {q[2]} {q[3]} 0.1 0.2 {i} {i} im{i}.png", "10 20 -1 30.5 40.5 7"]
    pts = ["7 0.0 0.0 5.0 255 0 0 0.5 1 1 2 1", "8 0.5 0.1 6.0 0 255 0 0.3 2 0"]
    _write_colmap(d, cam_lines, img_lines, pts)
    cams = read_cameras(d)
    assert list(cams) == [f"im{i}.png" for i in range(1, 6)]
    for c in cams.values():
        np.testing.assert_allclose(c.R, R, atol=1e-12)
        assert (c.width, c.height) == (100, 80)
    np.testing.assert_allclose(cams["im1.png"].K, [[90, 0, 49.5], [0, 90, 39.5], [0, 0, 1]])
    np.testing.assert_allclose(cams["im2.png"].K, [[90, 0, 50], [0, 95, 40], [0, 0, 1]])
    np.testing.assert_allclose(cams["im3.png"].t, [0.1, 0.2, 3])
    assert "distortion" not in cams["im1.png"].extra and "distortion" not in cams["im2.png"].extra
    assert cams["im3.png"].extra["distortion"]["coeffs"] == [0.01, 0, 0, 0]
    assert cams["im4.png"].extra["distortion"]["coeffs"] == [0.01, -0.002, 0, 0]
    assert cams["im5.png"].extra["distortion"]["coeffs"] == [0.01, -0.002, 0.001, 0.0005]
    # depth range from the points seen (point 7 is observed by im1): contains its depth
    z7 = cams["im1.png"].world_to_camera(np.array([[0.0, 0.0, 5.0]]))[0, 2]
    lo, hi = cams["im1.png"].extra["depth_range"]
    assert lo < z7 < hi
    # a file path inside the model folder and the folder above (sparse/) also work
    assert list(read_cameras(d / "cameras.txt")) == list(cams)
    assert list(read_cameras(tmp_path)) == list(cams)


def test_colmap_pixel_convention(tmp_path):
    """COLMAP pixel (0.5, 0.5) is the centre of the top-left pixel; ours is (0, 0)."""
    d = tmp_path / "m"
    _write_colmap(d, ["1 PINHOLE 64 48 100 100 32 24"], ["1 1 0 0 0 0 0 0 1 a.png", ""])
    cam = read_colmap(d)["a.png"]
    uv, _ = cam.project(np.array([[0.0, 0.0, 2.0]]))
    np.testing.assert_allclose(uv[0], [31.5, 23.5])  # COLMAP says (32, 24)


@pytest.mark.parametrize("cams,imgs,pts,where", [
    (["1 PINHOLE 64 48 100 100 32 24", "2 FISHEYE 64 48 1 2 3"], ["1 1 0 0 0 0 0 0 1 a.png", ""], None,
     "cameras.txt line 3: unsupported camera model"),
    (["1 PINHOLE 64 48 100 100 32"], ["1 1 0 0 0 0 0 0 1 a.png", ""], None,
     "cameras.txt line 2: model PINHOLE takes 4 parameters, got 3"),
    (["1 PINHOLE 64 x 100 100 32 24"], ["1 1 0 0 0 0 0 0 1 a.png", ""], None, "cameras.txt line 2: CAMERA_ID"),
    (["1 PINHOLE 64 48 100 100 32 24"], ["1 1 0 0 0 0 0 0 3 a.png", ""], None,
     "images.txt line 3: image 'a.png' uses camera 3"),
    (["1 PINHOLE 64 48 100 100 32 24"], ["1 1 0 zz 0 0 0 0 1 a.png", ""], None, "images.txt line 3: expected a number"),
    (["1 PINHOLE 64 48 100 100 32 24"], ["1 1 0 0 0 0 0 0 1", ""], None, "images.txt line 3: expected IMAGE_ID"),
    (["1 PINHOLE 64 48 100 100 32 24"], ["1 0 0 0 0 0 0 0 1 a.png", ""], None, "images.txt line 3: the quaternion"),
    (["1 PINHOLE 64 48 100 100 32 24"], ["1 1 0 0 0 0 0 0 1 a.png", "1 2"], None, "images.txt line 4: expected triples"),
    (["1 PINHOLE 64 48 100 100 32 24"], ["1 1 0 0 0 0 0 0 1 a.png", ""], ["5 1 2"], "points3D.txt line 2"),
])
def test_colmap_malformed(tmp_path, cams, imgs, pts, where):
    d = tmp_path / "m"
    _write_colmap(d, cams, imgs, pts)
    with pytest.raises(FormatError, match=where):
        read_cameras(d)


def test_colmap_missing_file(tmp_path):
    d = tmp_path / "m"
    d.mkdir()
    (d / "cameras.txt").write_text("1 PINHOLE 64 48 100 100 32 24\n")
    with pytest.raises(FormatError, match="images.txt"):
        read_colmap(d)


def test_undistort_moves_a_dot_back():
    """A dot drawn at the distorted position of a point ends up at its undistorted position."""
    K = np.array([[120.0, 0, 63.5], [0, 120.0, 47.5], [0, 0, 1]])
    k1, k2, p1, p2 = -0.25, 0.05, 0.001, -0.002
    cam = Camera(K, np.eye(3), np.zeros(3), 128, 96, "a", {"distortion": {"model": "OPENCV", "coeffs": [k1, k2, p1, p2]}})
    x, y = 0.35, -0.25  # normalised undistorted coordinates
    r2 = x * x + y * y
    rad = 1 + k1 * r2 + k2 * r2 * r2
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    ud, vd = K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]
    uu, vu = K[0, 0] * x + K[0, 2], K[1, 1] * y + K[1, 2]
    vv, uu_g = np.mgrid[0:96, 0:128].astype(float)
    img = (255 * np.exp(-((uu_g - ud) ** 2 + (vv - vd) ** 2) / (2 * 1.5 ** 2))).astype(np.float32)
    out = undistort_image(img, cam)
    w = np.clip(out, 0, None)
    cu = (w * uu_g).sum() / w.sum()
    cv = (w * vv).sum() / w.sum()
    assert abs(cu - uu) < 0.3 and abs(cv - vu) < 0.3
    # no distortion: unchanged
    plain = Camera(K, np.eye(3), np.zeros(3), 128, 96, "b")
    assert undistort_image(img, plain) is img


# ------------------------------------------------------------------------------------------------ VGG

def test_vgg_projection_matrices(tmp_path):
    (tmp_path / "2D").mkdir()
    (tmp_path / "3D").mkdir()
    K = np.array([[1100.0, 0.0, 512.0], [0.0, 1090.0, 380.0], [0.0, 0.0, 1.0]])
    R = _rz(0.2) @ _rx(1.9)
    t = np.array([0.5, -1.0, 20.0])
    P = -3.0 * K @ np.hstack([R, t[:, None]])  # any (also negative) scale
    np.savetxt(tmp_path / "2D" / "001.P", P)
    np.savetxt(tmp_path / "3D" / "p3d", np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.5, 0.2, -0.3], [0.1, 0.1, 0.1]]))
    cam = read_vgg(tmp_path)["001.jpg"]
    np.testing.assert_allclose(cam.K, K, atol=1e-6)
    np.testing.assert_allclose(cam.R, R, atol=1e-9)
    np.testing.assert_allclose(cam.t, t, atol=1e-6)
    assert "depth_range" in cam.extra
    (tmp_path / "2D" / "002.P").write_text("1 2 3\n4 5 6 7\n8 9 10 11\n")
    with pytest.raises(FormatError, match="002.P line 1"):
        read_cameras(tmp_path)


# ----------------------------------------------------------------------------------------------- JSON

def test_json_round_trip_and_overwrite(tmp_path):
    cams = {"a.png": Camera(K1, R1, T1, 640, 480, "a.png", {"depth_range": (0.4, 0.7)}),
            "b.png": Camera(K1, np.eye(3), np.zeros(3), 640, 480, "b.png",
                            {"distortion": {"model": "OPENCV", "coeffs": [0.1, 0, 0, 0]}})}
    p = tmp_path / "cameras.json"
    write_cameras_json(p, cams)
    back = read_cameras(p)
    assert list(back) == list(cams)
    for k in cams:
        np.testing.assert_allclose(back[k].K, cams[k].K)
        np.testing.assert_allclose(back[k].R, cams[k].R)
        np.testing.assert_allclose(back[k].t, cams[k].t)
    assert back["a.png"].extra["depth_range"] == (0.4, 0.7)
    assert back["b.png"].extra["distortion"]["coeffs"] == [0.1, 0, 0, 0]
    doc = json.loads(p.read_text())
    assert set(doc["cameras"][0]) >= {"name", "K", "R", "t", "width", "height"}
    with pytest.raises(FormatError, match="already exists"):
        write_cameras_json(p, cams)
    write_cameras_json(p, list(cams.values()), overwrite=True)
    assert list(read_cameras(tmp_path)) == list(cams)  # a folder with cameras.json


@pytest.mark.parametrize("text,msg", [
    ('{"cameras": [\n {"name": "a", "K": [[1,0,0],[0,1,0],[0,0,1]],\n "R": oops}]}', "line 3: invalid JSON"),
    ('{"cams": []}', 'list "cameras"'),
    ('{"cameras": [{"name": "a", "K": [[1,0,0],[0,1,0],[0,0,1]], "R": [[1,0,0],[0,1,0],[0,0,1]], "t": [0,0,0]}]}',
     "camera 0: missing width, height"),
    ('{"cameras": [{"name": "a", "K": [[1,0,0],[0,1,0]], "R": [[1,0,0],[0,1,0],[0,0,1]], "t": [0,0,0], '
     '"width": 4, "height": 3}]}', r"K must have shape \(3, 3\)"),
    ('{"cameras": [{"name": "a", "K": [[1,0,0],[0,1,0],[0,0,1]], "R": [[2,0,0],[0,1,0],[0,0,1]], "t": [0,0,0], '
     '"width": 4, "height": 3}]}', "rotation"),
])
def test_json_malformed(tmp_path, text, msg):
    p = tmp_path / "c.json"
    p.write_text(text)
    with pytest.raises(FormatError, match=msg):
        read_cameras_json(p)


# ------------------------------------------------------------------------------------------ real data

def test_real_par_and_vgg(shared_data):
    cams = read_cameras(shared_data / "middlebury_mview" / "templeRing" / "templeR_par.txt")
    assert len(cams) == 47
    c = cams["templeR0001.png"]
    assert (c.width, c.height) == (640, 480)
    # the README's bounding-box centre projects inside every image, in front of the camera
    centre = np.array([[(-0.023121 + 0.078626) / 2, (-0.038009 + 0.121636) / 2, (-0.091940 - 0.017395) / 2]])
    for cam in cams.values():
        uv, z = cam.project(centre)
        assert z[0] > 0 and 0 <= uv[0, 0] < 640 and 0 <= uv[0, 1] < 480
    m = read_cameras(shared_data / "oxford_merton1")
    assert sorted(m) == ["001.jpg", "002.jpg", "003.jpg"]
    P = np.loadtxt(shared_data / "oxford_merton1" / "2D" / "001.P")
    X = np.loadtxt(shared_data / "oxford_merton1" / "3D" / "p3d")[:20, :3]
    x = np.c_[X, np.ones(len(X))] @ P.T
    uv, _ = m["001.jpg"].project(X)
    np.testing.assert_allclose(uv, x[:, :2] / x[:, 2:], atol=1e-6)
