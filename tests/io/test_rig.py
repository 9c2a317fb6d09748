"""Rig readers against hand-written files, writers read back by cv2.FileStorage."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from stereo.errors import FormatError, InputError
from stereo.geometry.rig import Rig
from stereo.io.rig import read_rig, write_rig

HAND_YAML = """%YAML:1.0
---
K1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 700., 0., 320., 0., 701., 240., 0., 0., 1. ]
D1: [ -0.1, 0.01, 0., 0., 0. ]
K2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 705., 0., 318., 0., 706., 243., 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.12, 0.02, 0.001, 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T: [ -0.12, 0.001, 0.002 ]
image_size: [ 640, 480 ]
rms: 0.25
"""

HAND_XML = """<?xml version="1.0"?>
<opencv_storage>
<K1 type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>
  <data>700. 0. 320. 0. 701. 240. 0. 0. 1.</data></K1>
<D1>-0.1 0.01 0. 0. 0.</D1>
<K2 type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>
  <data>705. 0. 318. 0. 706. 243. 0. 0. 1.</data></K2>
<D2>-0.12 0.02 0.001 0. 0.</D2>
<R type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt><data>1. 0. 0. 0. 1. 0. 0. 0. 1.</data></R>
<T>-0.12 0.001 0.002</T>
<image_size>640 480</image_size>
</opencv_storage>
"""


def _check_hand(rig):
    assert rig.image_size == (640, 480)
    np.testing.assert_allclose(rig.K1, [[700, 0, 320], [0, 701, 240], [0, 0, 1]])
    np.testing.assert_allclose(rig.K2[1, 2], 243)
    np.testing.assert_allclose(rig.D1, [-0.1, 0.01, 0, 0, 0])
    np.testing.assert_allclose(rig.D2[2], 0.001)
    np.testing.assert_allclose(rig.T, [-0.12, 0.001, 0.002])
    assert abs(rig.baseline - np.linalg.norm([0.12, 0.001, 0.002])) < 1e-12
    assert not rig.is_rectified()


def test_hand_written_yaml(tmp_path):
    p = tmp_path / "rig.yaml"
    p.write_text(HAND_YAML)
    rig = read_rig(p)
    _check_hand(rig)
    assert rig.extra["rms"] == pytest.approx(0.25)


def test_hand_written_xml(tmp_path):
    p = tmp_path / "rig.xml"
    p.write_text(HAND_XML)
    _check_hand(read_rig(p))


def _rotation(rx, ry, rz):
    return cv2.Rodrigues(np.array([rx, ry, rz], dtype=np.float64))[0]


@pytest.mark.parametrize("ext", ["yaml", "xml", "json"])
def test_write_then_read_back(tmp_path, ext):
    rig = Rig(np.array([[800.0, 0, 330], [0, 805, 250], [0, 0, 1]]), [0.1, -0.2, 0.001, 0.002, 0.05],
              np.array([[810.0, 0, 320], [0, 812, 245], [0, 0, 1]]), [0.0, 0.01, 0, 0, 0],
              _rotation(0.01, -0.03, 0.02), [-0.2, 0.003, -0.001], (700, 500), extra={"rms": 0.31})
    p = tmp_path / f"r.{ext}"
    write_rig(p, rig)
    back = read_rig(p)
    for k in ("K1", "D1", "K2", "D2", "R", "T"):
        np.testing.assert_allclose(getattr(back, k), getattr(rig, k), rtol=0, atol=1e-12)
    assert back.image_size == (700, 500)
    if ext != "json":
        # OpenCV users can read our file directly
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
        np.testing.assert_allclose(fs.getNode("K1").mat(), rig.K1)
        np.testing.assert_allclose(fs.getNode("R").mat(), rig.R)
        np.testing.assert_allclose(fs.getNode("T").mat().ravel(), rig.T)
        np.testing.assert_allclose(fs.getNode("D1").mat().ravel(), rig.D1)
        n = fs.getNode("image_size")
        assert [int(n.at(i).real()) for i in range(n.size())] == [700, 500]
        assert fs.getNode("rms").real() == pytest.approx(0.31)
        fs.release()
    with pytest.raises(FormatError, match="already exists"):
        write_rig(p, rig)


def test_json_hand_written(tmp_path):
    p = tmp_path / "rig.json"
    p.write_text(json.dumps({"K1": [[700, 0, 320], [0, 701, 240], [0, 0, 1]], "D1": [-0.1, 0.01, 0, 0, 0],
                             "K2": [705, 0, 318, 0, 706, 243, 0, 0, 1], "D2": [-0.12, 0.02, 0.001, 0, 0],
                             "R": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "T": [-0.12, 0.001, 0.002],
                             "image_size": [640, 480]}))
    _check_hand(read_rig(p))


def test_middlebury_calib(tmp_path):
    p = tmp_path / "calib.txt"
    p.write_text("cam0=[999.421 0 294.182; 0 999.421 252.932; 0 0 1]\ncam1=[999.421 0 326.96; 0 999.421 252.932; "
                 "0 0 1]\ndoffs=32.778\nbaseline=193.001\nwidth=741\nheight=497\nndisp=70\n")
    rig = read_rig(p)
    assert rig.is_rectified() and rig.image_size == (741, 497)
    assert rig.baseline == pytest.approx(193.001)
    Q = rig.disparity_to_depth_matrix()
    d = 20.0
    X = Q @ np.array([100.0, 50.0, d, 1.0])
    assert X[2] / X[3] == pytest.approx(193.001 * 999.421 / (d + 32.778), rel=1e-12)
    assert X[0] / X[3] == pytest.approx((100 - 294.182) * X[2] / X[3] / 999.421, rel=1e-12)
    assert rig.extra["ndisp"] == 70


KITTI_P = """P0: 7.188560e+02 0.000000e+00 6.071928e+02 0.000000e+00 0.000000e+00 7.188560e+02 1.852157e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00
P1: 7.188560e+02 0.000000e+00 6.071928e+02 -3.861448e+02 0.000000e+00 7.188560e+02 1.852157e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00
P2: 7.188560e+02 0.000000e+00 6.071928e+02 4.538225e+01 0.000000e+00 7.188560e+02 1.852157e+02 -1.130887e-01 0.000000e+00 0.000000e+00 1.000000e+00 3.779761e-03
P3: 7.188560e+02 0.000000e+00 6.071928e+02 -3.372877e+02 0.000000e+00 7.188560e+02 1.852157e+02 2.369057e+00 0.000000e+00 0.000000e+00 1.000000e+00 4.915215e-03
"""


def test_kitti_p_file(tmp_path):
    p = tmp_path / "000070.txt"
    p.write_text(KITTI_P)
    with pytest.raises(FormatError, match="image_size"):
        read_rig(p)
    rig = read_rig(p, image_size=(1226, 370), cameras=(0, 1))
    assert rig.baseline == pytest.approx(386.1448 / 718.856)
    assert rig.is_rectified()
    rig23 = read_rig(p, image_size=(1226, 370))
    assert rig23.baseline == pytest.approx((45.38225 + 337.2877) / 718.856)
    # images too small to hold the principal point (607, 185) do not belong to this calibration
    with pytest.raises(FormatError, match=r"camera P2: its principal point \(607\.2, 185\.2\) lies outside the 40x30"):
        read_rig(p, image_size=(40, 30))


CAM_TO_CAM = """calib_time: 09-Jan-2012 13:57:47
corner_dist: 9.950000e-02
S_02: 1.392000e+03 5.120000e+02
K_02: 9.597910e+02 0.000000e+00 6.960217e+02 0.000000e+00 9.569251e+02 2.241806e+02 0.000000e+00 0.000000e+00 1.000000e+00
D_02: -3.691481e-01 1.968681e-01 1.353473e-03 5.677587e-04 -6.770705e-02
R_02: 9.999758e-01 -5.267463e-03 -4.552439e-03 5.251945e-03 9.999804e-01 -3.413835e-03 4.570332e-03 3.389843e-03 9.999838e-01
T_02: 5.956621e-02 2.900141e-04 2.577209e-03
S_rect_02: 1.242000e+03 3.750000e+02
R_rect_02: 9.998817e-01 1.511453e-02 -2.841595e-03 -1.511724e-02 9.998853e-01 -9.338510e-04 2.827154e-03 9.766976e-04 9.999955e-01
P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03
S_03: 1.392000e+03 5.120000e+02
K_03: 9.037596e+02 0.000000e+00 6.957519e+02 0.000000e+00 9.019653e+02 2.242509e+02 0.000000e+00 0.000000e+00 1.000000e+00
D_03: -3.639558e-01 1.788651e-01 6.029694e-04 -3.922424e-04 -5.382460e-02
R_03: 9.995599e-01 1.699522e-02 -2.431313e-02 -1.704422e-02 9.998531e-01 -1.809756e-03 2.427880e-02 2.223358e-03 9.997028e-01
T_03: -4.731050e-01 5.551470e-03 -5.250882e-03
S_rect_03: 1.242000e+03 3.750000e+02
R_rect_03: 9.998321e-01 -7.193136e-03 1.685599e-02 7.232804e-03 9.999712e-01 -2.293585e-03 -1.683901e-02 2.415116e-03 9.998553e-01
P_rect_03: 7.215377e+02 0.000000e+00 6.095593e+02 -3.395242e+02 0.000000e+00 7.215377e+02 1.728540e+02 2.199936e+00 0.000000e+00 0.000000e+00 1.000000e+00 2.729905e-03
"""


def test_kitti_cam_to_cam(tmp_path):
    p = tmp_path / "calib_cam_to_cam.txt"
    p.write_text(CAM_TO_CAM)
    rig = read_rig(p)
    assert rig.image_size == (1242, 375) and rig.is_rectified()
    assert rig.baseline == pytest.approx((44.85728 + 339.5242) / 721.5377)
    raw = read_rig(p, kitti="raw")
    assert raw.image_size == (1392, 512) and not raw.is_rectified()
    R2 = np.array([9.999758e-01, -5.267463e-03, -4.552439e-03, 5.251945e-03, 9.999804e-01, -3.413835e-03,
                   4.570332e-03, 3.389843e-03, 9.999838e-01]).reshape(3, 3)
    # X3 = R X2 + T must hold for a point given in the camera-0 frame
    X0 = np.array([1.0, -0.5, 10.0])
    X2 = R2 @ X0 + np.array([5.956621e-02, 2.900141e-04, 2.577209e-03])
    R3 = np.array([9.995599e-01, 1.699522e-02, -2.431313e-02, -1.704422e-02, 9.998531e-01, -1.809756e-03,
                   2.427880e-02, 2.223358e-03, 9.997028e-01]).reshape(3, 3)
    X3 = R3 @ X0 + np.array([-4.731050e-01, 5.551470e-03, -5.250882e-03])
    np.testing.assert_allclose(raw.R @ X2 + raw.T, X3, atol=1e-5)


def test_missing_keys_named(tmp_path):
    p = tmp_path / "rig.yaml"
    p.write_text(HAND_YAML.replace("T: [ -0.12, 0.001, 0.002 ]\n", "").replace("image_size: [ 640, 480 ]\n", ""))
    with pytest.raises(FormatError, match=r"missing keys T, image_size"):
        read_rig(p)
    p2 = tmp_path / "calib.txt"
    p2.write_text("cam0=[999.421 0 294.182; 0 999.421 252.932; 0 0 1]\nbaseline=193\n")
    with pytest.raises(FormatError, match="width/height"):
        read_rig(p2)
    p3 = tmp_path / "c.txt"
    p3.write_text(KITTI_P.splitlines()[0] + "\n")
    with pytest.raises(FormatError, match="missing key P2"):
        read_rig(p3, image_size=(100, 100))
    with pytest.raises(FormatError, match="not found"):
        read_rig(tmp_path / "nope.yaml")


def test_bad_values(tmp_path):
    p = tmp_path / "rig.yaml"
    p.write_text(HAND_YAML.replace("image_size: [ 640, 480 ]", "image_size: [ 640 ]"))
    with pytest.raises(FormatError, match="image_size"):
        read_rig(p)
    p.write_text(HAND_YAML.replace("data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]",
                                   "data: [ 2., 0., 0., 0., 1., 0., 0., 0., 1. ]"))
    with pytest.raises(FormatError, match="rotation"):
        read_rig(p)
    p.write_text("K1: [1, 2\n")
    with pytest.raises(FormatError):
        read_rig(p)
    with pytest.raises(InputError, match="extension"):
        write_rig(tmp_path / "x.txt", read_rig(tmp_path / "nope.yaml") if False else _simple())


def test_incomplete_opencv_matrix_is_a_format_error(tmp_path):
    """A map that is not a complete opencv-matrix (a ROS camera_info entry, a matrix without cols, an XML matrix
    with too few numbers) is a FormatError naming the file and the entry, not OpenCV's assertion."""
    cases = {
        "ros.yaml": ("image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                     "  data: [700, 0, 320, 0, 700, 240, 0, 0, 1]\n", "camera_matrix", "no dt"),
        "k1.yaml": ("%YAML:1.0\nK1: !!opencv-matrix\n   rows: 3\n", "K1", "no cols, dt, data"),
        "k1.xml": ('<?xml version="1.0"?>\n<opencv_storage>\n<K1 type_id="opencv-matrix"><rows>3</rows><cols>3</cols>'
                   "<dt>d</dt><data>1 2 3</data></K1>\n</opencv_storage>\n", "K1", "data has 3 numbers for 3x3"),
    }
    for name, (text, key, why) in cases.items():
        p = tmp_path / name
        p.write_text(text)
        with pytest.raises(FormatError) as e:
            read_rig(p)
        msg = str(e.value)
        assert msg.startswith(f"rig file {str(p)!r}: {key} is not a complete opencv-matrix ({why};"), msg
        assert "\n" not in msg and "OpenCV(" not in msg


def _simple():
    return Rig(np.eye(3) * [100, 100, 1], None, np.eye(3) * [100, 100, 1], None, np.eye(3), [-1, 0, 0], (10, 10))


def test_size_check():
    rig = _simple()
    rig.check_size(10, 10)
    with pytest.raises(InputError, match="10x10 images, but the images are 12x10"):
        rig.check_size(12, 10)
