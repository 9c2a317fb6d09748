"""Q of a rectified rig against OpenCV's stereoRectify and reprojectImageTo3D."""

from __future__ import annotations

import cv2
import numpy as np

from stereo.geometry.rectify import rectify_rig
from stereo.geometry.rig import Rig, reproject
from stereo.geometry.synthetic_rig import example_rig


def test_reproject_matches_opencv():
    rc = rectify_rig(example_rig())
    g = np.random.default_rng(0)
    w, h = rc.size
    disp = g.uniform(5, 60, (h, w)).astype(np.float32)
    ours = reproject(disp, rc.Q)
    cv = cv2.reprojectImageTo3D(disp, rc.Q)
    np.testing.assert_allclose(ours, cv, rtol=1e-5, atol=1e-6)
    disp[0, 0] = np.nan
    assert np.isnan(reproject(disp, rc.Q)[0, 0]).all()


def test_rectified_q_matches_fb_over_d():
    K1 = np.array([[700.0, 0, 300], [0, 700, 200], [0, 0, 1]])
    K2 = K1.copy()
    K2[0, 2] = 330
    rig = Rig(K1, None, K2, None, np.eye(3), [-0.5, 0, 0], (640, 400))
    assert rig.is_rectified()
    Q = rig.disparity_to_depth_matrix()
    d = np.full((400, 640), 20.0, np.float32)
    pts = reproject(d, Q)
    np.testing.assert_allclose(pts[..., 2], 700 * 0.5 / (20 + 30), rtol=1e-6)
    np.testing.assert_allclose(pts[10, 50], [(50 - 300) * 7 / 700, (10 - 200) * 7 / 700, 7], rtol=1e-5)
