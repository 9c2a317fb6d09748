import cv2
import numpy as np
import pytest

from stereo.errors import InputError
from stereo.evaluate.metrics import evaluate_disparity
from stereo.pipelines.baselines import BASELINES, get_method, opencv_bm, opencv_sgbm, opencv_sgbm3way


def _pair(h=60, w=120, d=6, seed=3):
    """Random texture shifted by d px (left (r, c) = right (r, c - d)); GT d inside, NaN at the left edge."""
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + d)).astype(np.float32), (3, 3), 0.7)
    left = base[:, :w].copy()
    right = base[:, d:d + w].copy()
    gt = np.full((h, w), float(d))
    gt[:, :d] = np.nan
    return left, right, gt


@pytest.mark.parametrize("fn, mode", [(opencv_sgbm, cv2.STEREO_SGBM_MODE_HH),
                                      (opencv_sgbm3way, cv2.STEREO_SGBM_MODE_SGBM_3WAY)])
def test_sgbm_equals_direct_opencv_call(fn, mode):
    left, right, _ = _pair()
    out = fn(left, right, ndisp=20)  # rounded up to 32
    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=32, blockSize=5, P1=200, P2=800, disp12MaxDiff=1,
                                 preFilterCap=63, uniquenessRatio=10, speckleWindowSize=100, speckleRange=2,
                                 mode=mode)
    raw = sgbm.compute(np.rint(left).astype(np.uint8), np.rint(right).astype(np.uint8))
    ref = raw.astype(np.float32) / 16
    ref[raw < 0] = np.nan
    assert out.dtype == np.float32 and out.shape == left.shape
    assert np.array_equal(np.isnan(out), np.isnan(ref)) and np.allclose(out[~np.isnan(out)], ref[~np.isnan(ref)])


@pytest.mark.parametrize("fn", [opencv_sgbm, opencv_sgbm3way, opencv_bm])
def test_recovers_a_shift(fn):
    left, right, gt = _pair()
    d = fn(left, right, ndisp=16)
    inner = np.zeros(gt.shape, bool)
    inner[8:-8, 30:-8] = True
    m = evaluate_disparity(d, gt, mask=inner)
    assert m["bad-1"] < 5.0
    assert np.isnan(d).any()  # the left border has no match


def test_fill_makes_dense_and_colour_input_works():
    left, right, gt = _pair()
    rgb_l, rgb_r = np.dstack([left] * 3), np.dstack([right] * 3)
    d = opencv_sgbm(rgb_l, rgb_r, ndisp=16, fill=True)
    assert np.isfinite(d).all()
    assert np.allclose(opencv_sgbm(rgb_l, rgb_r, ndisp=16), opencv_sgbm(left, right, ndisp=16), equal_nan=True)


def test_min_disp():
    left, right, gt = _pair(d=10)
    d = opencv_sgbm(left, right, ndisp=16, min_disp=4)
    assert np.nanmin(d) >= 4 and np.nanmedian(d[:, 40:]) == pytest.approx(10, abs=0.25)


def test_bad_input_and_registry():
    left, right, _ = _pair()
    with pytest.raises(InputError, match="ndisp"):
        opencv_sgbm(left, right, ndisp=0)
    with pytest.raises(InputError, match="multiple of 16"):
        opencv_bm(left, right, ndisp=115)
    with pytest.raises(InputError, match="same size"):
        opencv_sgbm(left, right[:, :-1], ndisp=16)
    assert set(BASELINES) == {"opencv-sgbm", "opencv-sgbm3way", "opencv-bm"}
    for name in ("OpenCV-SGBM", "opencv-sgbm3way"):
        f = get_method(name, fill=True)
        assert np.isfinite(f(left, right, ndisp=16, min_disp=0)).all()
    with pytest.raises(InputError, match="unknown method"):
        get_method("nope")
    with pytest.raises(InputError, match="no options"):
        get_method("opencv-bm", cost="census")


def test_preset_options_match_refuses_are_refused_when_the_method_is_built():
    for kw, msg in ((dict(window=4), "census window sizes must be odd"), (dict(iterations=3), "patchmatch only"),
                    (dict(cost="sad", window=53), "at most 51"), (dict(paths=5), "paths must be 4, 8 or 16")):
        with pytest.raises(InputError, match=msg):
            get_method("fast", **kw)
    assert get_method("fast", window=(5, 7)).__name__ == "fast"
    assert get_method("fast", tile=False).__name__ == "fast"  # a run option of match, not a setting to plan
    with pytest.raises(InputError, match="unknown keyword"):
        get_method("fast", windw=5)
