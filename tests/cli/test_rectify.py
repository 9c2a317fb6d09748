"""``stereo rectify`` end to end: a Middlebury pair made unrectified by turning the right camera."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from stereo.geometry.features import vertical_disparity
from stereo.geometry.synthetic_rig import unrectify_pair
from stereo.io.images import read_image, write_image
from stereo.io.rig import read_rig, write_rig


@pytest.fixture
def pair(shared_data, tmp_path):
    d = shared_data / "middlebury2014_evalQ" / "trainingQ" / "Motorcycle"
    L, R = read_image(d / "im0.png"), read_image(d / "im1.png")
    rig = read_rig(d / "calib.txt")
    R2, urig, _ = unrectify_pair(L, R, rig, angles_deg=(2.0, -3.0, 2.0))
    write_image(tmp_path / "L.png", L)
    write_image(tmp_path / "R.png", R2)
    write_rig(tmp_path / "rig.yaml", urig)
    return tmp_path


def test_rectify_with_rig(pair):
    out = pair / "rect"
    r = CliRunner().invoke(main, ["rectify", str(pair / "L.png"), str(pair / "R.png"), "--rig", str(pair / "rig.yaml"),
                                  "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "residual vertical disparity" in r.output and "rows corrected" in r.output
    a, b = read_image(out / "left.png"), read_image(out / "right.png")
    vd = vertical_disparity(a, b)
    assert vd["count"] > 200 and vd["median_abs"] < 0.25
    fs = cv2.FileStorage(str(out / "rig.yaml"), cv2.FILE_STORAGE_READ)
    Q = fs.getNode("Q").mat()
    fs.release()
    assert Q.shape == (4, 4) and Q[3, 2] > 0
    rect = read_rig(out / "rig.yaml")
    assert rect.is_rectified() and rect.roi1 is not None
    # refuses to overwrite
    r = CliRunner().invoke(main, ["rectify", str(pair / "L.png"), str(pair / "R.png"), "--rig", str(pair / "rig.yaml"),
                                  "-o", str(out)])
    assert r.exit_code == 1 and "already exists" in r.output


def test_rectify_uncalibrated(pair):
    out = pair / "u"
    r = CliRunner().invoke(main, ["rectify", str(pair / "L.png"), str(pair / "R.png"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "uncalibrated:" in r.output
    vd = vertical_disparity(read_image(out / "left.png"), read_image(out / "right.png"))
    assert vd["median_abs"] < 0.5
    assert (out / "rectification.yaml").exists()
    r = CliRunner().invoke(main, ["rectify", str(pair / "L.png"), str(pair / "R.png"), "-o", str(pair / "u2"),
                                  "--alpha", "0"])
    assert r.exit_code == 2 and "--alpha applies to calibrated rectification" in r.output, r.output


def test_rectify_size_mismatch(pair):
    small = read_image(pair / "L.png")[:100, :100]
    write_image(pair / "S.png", small)
    r = CliRunner().invoke(main, ["rectify", str(pair / "S.png"), str(pair / "S.png"), "--rig", str(pair / "rig.yaml"),
                                  "-o", str(pair / "x")])
    assert r.exit_code == 1
    assert "the rig is calibrated for 741x497 images, but the images are 100x100" in r.output


def test_rectify_keeps_16_bits(pair):
    L = read_image(pair / "L.png")
    R = read_image(pair / "R.png")
    to16 = lambda a: np.clip(np.rint(a * 257.0), 0, 65535).astype(np.uint16)  # noqa: E731
    write_image(pair / "L16.png", to16(L))
    write_image(pair / "R16.png", to16(R))
    out = pair / "r16"
    r = CliRunner().invoke(main, ["rectify", str(pair / "L16.png"), str(pair / "R16.png"), "--rig",
                                  str(pair / "rig.yaml"), "-o", str(out), "--no-refine-rectification"])
    assert r.exit_code == 0, r.output
    a = cv2.imread(str(out / "left.png"), cv2.IMREAD_UNCHANGED)
    assert a.dtype == np.uint16 and a.max() > 255
