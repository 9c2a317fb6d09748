"""``stereo match --rig``: rectify on the way, depth via Q, --frame original, --confidence, --mask/--roi."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from stereo.evaluate.metrics import evaluate_disparity
from stereo.geometry.synthetic_rig import unrectify_pair
from stereo.io.disparity import read_disparity, read_pfm
from stereo.io.images import read_image, write_image
from stereo.io.ply import read_ply
from stereo.io.rig import read_rig, write_rig


@pytest.fixture
def scene(shared_data, tmp_path):
    d = shared_data / "middlebury2014_evalQ" / "trainingQ" / "Motorcycle"
    L, R = read_image(d / "im0.png"), read_image(d / "im1.png")
    rig = read_rig(d / "calib.txt")
    R2, urig, H = unrectify_pair(L, R, rig, angles_deg=(2.0, -3.0, 2.0), principal_offset=(8.0, -6.0))
    write_image(tmp_path / "L.png", L)
    write_image(tmp_path / "R.png", R2)
    write_rig(tmp_path / "rig.yaml", urig)
    gt = read_disparity(d / "disp0GT.pfm")
    return tmp_path, rig, gt, H


def _inside(gt, H):
    h, w = gt.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    q = np.stack([u - np.nan_to_num(gt), v, np.ones_like(u)], -1) @ H.T
    xn, yn = q[..., 0] / q[..., 2], q[..., 1] / q[..., 2]
    return (xn >= 2) & (xn < w - 3) & (yn >= 2) & (yn < h - 3)


def test_match_rig_original_frame(scene, shared_data):
    tmp, rig, gt, H = scene
    args = ["match", str(tmp / "L.png"), str(tmp / "R.png"), "--rig", str(tmp / "rig.yaml"), "-o", str(tmp / "d.pfm"),
            "--depth", str(tmp / "z.pfm"), "--frame", "original", "--ply", str(tmp / "p.ply"),
            "--confidence", str(tmp / "c.pfm")]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert "rectification: calibrated" in r.output and "rows corrected" in r.output
    z = read_pfm(tmp / "z.pfm")[0]
    z[~np.isfinite(z)] = np.nan
    assert z.shape == gt.shape  # the original left grid
    d = rig.baseline * rig.focal / z - rig.doffs
    ok = _inside(gt, H)
    m = evaluate_disparity(np.where(ok, d, np.nan), np.where(ok, gt, np.nan))
    import stereo

    base = stereo.match(read_image(tmp / "L.png"), stereo.read_image(
        shared_data / "middlebury2014_evalQ" / "trainingQ" / "Motorcycle" / "im1.png"), ndisp=70)
    mb = evaluate_disparity(np.where(ok, base.disparity, np.nan), np.where(ok, gt, np.nan))
    assert m["bad-2"] < mb["bad-2"] + 2.0  # the per-scene bound against the original rectified pair
    ply = read_ply(tmp / "p.ply")
    assert ply.colors is not None and len(ply.points) == int(np.isfinite(z).sum())
    np.testing.assert_allclose(np.median(ply.points[:, 2]), np.nanmedian(z), rtol=1e-4)
    c = read_pfm(tmp / "c.pfm")[0]
    disp = read_pfm(tmp / "d.pfm")[0]
    valid = np.isfinite(disp)
    c[np.isinf(c)] = np.nan
    assert c.shape == disp.shape and (np.isfinite(c) == valid).all()
    assert c[valid].min() >= 0 and c[valid].max() <= 1


def test_match_rig_bad_inputs(scene, tmp_path):
    tmp, rig, gt, H = scene
    small = read_image(tmp / "L.png")[:200, :300]
    write_image(tmp / "S.png", small)
    r = CliRunner().invoke(main, ["match", str(tmp / "S.png"), str(tmp / "S.png"), "--rig", str(tmp / "rig.yaml"),
                                  "-o", str(tmp / "x.pfm")])
    assert r.exit_code == 1 and "741x497 images, but the images are 300x200" in r.output
    r = CliRunner().invoke(main, ["match", str(tmp / "L.png"), str(tmp / "R.png"), "--frame", "original",
                                  "-o", str(tmp / "x.pfm")])
    assert r.exit_code == 1 and "--frame original needs --rig" in r.output
    (tmp / "bad.yaml").write_text("%YAML:1.0\nK1: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n")
    r = CliRunner().invoke(main, ["match", str(tmp / "L.png"), str(tmp / "R.png"), "--rig", str(tmp / "bad.yaml"),
                                  "-o", str(tmp / "x.pfm")])
    assert r.exit_code == 1 and "missing keys D1, K2, D2, R, T, image_size" in r.output


def test_mask_and_roi(shared_data, tmp_path):
    import stereo

    d = shared_data / "middlebury2014_evalQ" / "trainingQ" / "Teddy"
    L, R = read_image(d / "im0.png"), read_image(d / "im1.png")
    full = stereo.match(L, R, ndisp=64)
    roi = (200, 100, 150, 120)
    res = stereo.match(L, R, ndisp=64, roi=roi)
    x, y, w, h = roi
    assert np.isnan(res.disparity[:y]).all() and np.isnan(res.disparity[:, x + w:]).all()
    inner = res.disparity[y + 10:y + h - 10, x + 10:x + w - 10]
    ref = full.disparity[y + 10:y + h - 10, x + 10:x + w - 10]
    both = np.isfinite(inner) & np.isfinite(ref)
    assert both.mean() > 0.7 and np.median(np.abs(inner[both] - ref[both])) < 0.05
    mask = np.zeros(L.shape[:2], bool)
    mask[50:150, 100:400] = True
    res = stereo.match(L, R, ndisp=64, mask=mask, confidence=True)
    assert np.isnan(res.disparity[~mask]).all() and np.isfinite(res.disparity[mask]).mean() > 0.7
    assert np.isnan(res.confidence[~mask]).all()


def test_eval_confidence(shared_data, tmp_path):
    d = shared_data / "middlebury2014_evalQ" / "trainingQ" / "Teddy"
    r = CliRunner().invoke(main, ["match", str(d / "im0.png"), str(d / "im1.png"), "--calib", str(d / "calib.txt"),
                                  "-o", str(tmp_path / "d.pfm"), "--confidence", str(tmp_path / "c.npy")])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["eval", str(tmp_path / "d.pfm"), str(d / "disp0GT.pfm"), "--confidence",
                                  str(tmp_path / "c.npy")])
    assert r.exit_code == 0, r.output
    line = [ln for ln in r.output.splitlines() if ln.startswith("confidence all bad-2")][0]
    auc, opt, rnd = (float(line.split(k)[1].split()[0].strip("(),")) for k in ("AUC", "optimal", "random"))
    assert opt < auc < rnd  # better than a random order, worse than the ideal one


def test_refine_rectification_on_a_nominally_rectified_pair(shared_data, tmp_path):
    d = shared_data / "middlebury2014_evalQ" / "trainingQ" / "Motorcycle"  # dyavg 0.23 in its calib.txt
    r = CliRunner().invoke(main, ["match", str(d / "im0.png"), str(d / "im1.png"), "--calib", str(d / "calib.txt"),
                                  "-o", str(tmp_path / "d.pfm"), "--refine-rectification", "--roi", "0", "0", "741",
                                  "400"])
    assert r.exit_code == 0, r.output
    assert "rows corrected from" in r.output
    disp = read_pfm(tmp_path / "d.pfm")[0]
    assert disp.shape == (497, 741) and not np.isfinite(disp[400:]).any()
