"""Rectification round trips on synthetic rigs, and refusals of degenerate uncalibrated pairs."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stereo.errors import InputError
from stereo.geometry.rectify import rectify_rig, rectify_uncalibrated
from stereo.geometry.rig import Rig
from stereo.geometry.synthetic_rig import example_rig, rotation


def _points(n=200, seed=0):
    g = np.random.default_rng(seed)
    return np.column_stack([g.uniform(-1.5, 1.5, n), g.uniform(-1, 1, n), g.uniform(2.0, 8.0, n)])


def _project(X, K, D, R=np.eye(3), T=np.zeros(3)):
    uv, _ = cv2.projectPoints((X @ R.T + T).reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    return uv.reshape(-1, 2)


@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_known_points_land_on_one_row(alpha):
    rig = example_rig()
    rc = rectify_rig(rig, alpha=alpha)
    X = _points()
    pl = _project(X, rig.K1, rig.D1)
    pr = _project(X, rig.K2, rig.D2, rig.R, rig.T)
    keep = (pl > 5).all(1) & (pl[:, 0] < 635) & (pl[:, 1] < 475) & (pr > 5).all(1) & (pr[:, 0] < 635) & (pr[:, 1] < 475)
    X, pl, pr = X[keep], pl[keep], pr[keep]
    src = rc.source
    ql = cv2.undistortPoints(pl.reshape(-1, 1, 2), src.K1, src.D1, None, rc.R1, rc.P1).reshape(-1, 2)
    R2, P2 = _right_rect(rig, rc)
    qr = cv2.undistortPoints(pr.reshape(-1, 1, 2), src.K2, src.D2, None, R2, P2).reshape(-1, 2)
    assert np.abs(ql[:, 1] - qr[:, 1]).max() < 1e-3  # same row
    d = ql[:, 0] - qr[:, 0]
    assert (d > 0).all()
    # Q gives the point back in the rectified frame; R1^T takes it to the original left frame
    hom = np.column_stack([ql, d, np.ones(len(d))]) @ rc.Q.T
    Xr = hom[:, :3] / hom[:, 3:]
    np.testing.assert_allclose(Xr @ rc.R1, X, rtol=1e-4, atol=1e-4)
    # the rectified focal equals the original one (no resolution lost)
    assert abs(rc.rig.focal - rig.focal) < 0.02 * rig.focal
    # the maps send rectified positions back to the original pixels
    mx, my = rc.map1
    iu, iv = np.rint(ql[:, 0]).astype(int), np.rint(ql[:, 1]).astype(int)
    ok = (iu >= 0) & (iv >= 0) & (iu < rc.size[0]) & (iv < rc.size[1])
    back = np.column_stack([mx[iv[ok], iu[ok]], my[iv[ok], iu[ok]]])
    assert np.abs(back - pl[ok]).max() < 1.5
    u, v = rc.left_to_rectified(pl[:, 0], pl[:, 1])
    np.testing.assert_allclose(np.column_stack([u, v]), ql, atol=1e-3)


def _right_rect(rig, rc):
    # the right rectifying rotation and projection, recomputed the way rectify_rig does
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(rig.K1, rig.D1, rig.K2, rig.D2, rig.image_size, rig.R,
                                                rig.T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY,
                                                alpha=rc.rig.extra["alpha"], newImageSize=rc.size)
    np.testing.assert_allclose(P1, rc.P1)
    return R2, P2


def test_disparity_to_original_depth():
    rig = example_rig()
    rc = rectify_rig(rig)
    # a fronto-parallel plane in the original left frame at Z = 3: its rectified disparity map
    w, h = rc.size
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    # rectified ray -> original frame -> intersect Z = 3 -> rectified depth -> disparity
    Pi = np.linalg.inv(rc.P1[:, :3])
    rays_r = np.stack([u, v, np.ones_like(u)], -1) @ Pi.T
    rays_o = rays_r @ rc.R1  # R1^T
    t = 3.0 / rays_o[..., 2]
    zr = rays_r[..., 2] * t
    f, B = rc.rig.focal, rc.rig.baseline
    disp = (f * B / zr).astype(np.float32)
    out = rc.disparity_to_original(disp)
    z = out["depth"]
    assert np.isfinite(z).mean() > 0.99
    np.testing.assert_allclose(z[np.isfinite(z)], 3.0, rtol=1e-3)


def test_rig_checks():
    rig = example_rig()
    swapped = Rig(rig.K2, rig.D2, rig.K1, rig.D1, rig.R.T, -rig.R.T @ rig.T, rig.image_size)
    with pytest.raises(InputError, match="swap LEFT and RIGHT"):
        rectify_rig(swapped)
    vertical = Rig(rig.K1, rig.D1, rig.K2, rig.D2, np.eye(3), [0.0, -0.1, 0.0], rig.image_size)
    with pytest.raises(InputError, match="above each other"):
        rectify_rig(vertical)
    forward = Rig(rig.K1, rig.D1, rig.K2, rig.D2, np.eye(3), [0.0, 0.0, -0.1], rig.image_size)
    with pytest.raises(InputError, match="in front of or behind the first"):
        rectify_rig(forward)
    # the second camera rolled by 180 degrees, its centre 0.1 to the left of the first: a swapped pair
    roll = np.diag([-1.0, -1.0, 1.0])
    rolled = Rig(rig.K1, rig.D1, rig.K2, rig.D2, roll, [-0.1, 0.0, 0.0], rig.image_size)
    with pytest.raises(InputError, match=r"on the left of the first \(its centre at x = -0\.1"):
        rectify_rig(rolled)
    with pytest.raises(InputError, match="alpha"):
        rectify_rig(rig, alpha=2)


def _textured(h=300, w=400, seed=0):
    g = np.random.default_rng(seed)
    img = cv2.GaussianBlur(g.uniform(0, 255, (h, w)).astype(np.float32), (0, 0), 1.5)
    return cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX)


def test_uncalibrated_refuses_pure_rotation():
    img = _textured()
    K = np.array([[400.0, 0, 200], [0, 400, 150], [0, 0, 1]])
    H = K @ rotation(0.02, 0.05, 0.01) @ np.linalg.inv(K)
    other = cv2.warpPerspective(img, H, (400, 300))
    with pytest.raises(InputError, match="no parallax"):
        rectify_uncalibrated(img, other)


def test_uncalibrated_refuses_no_overlap():
    with pytest.raises(InputError, match="do not overlap"):
        rectify_uncalibrated(_textured(seed=1), _textured(seed=2))


def test_uncalibrated_on_rendered_scene():
    from stereo.geometry.synthetic import make_scene

    sc = make_scene(views=2, width=320, height=240, layout="line")
    names = list(sc.images)
    L, R = sc.images[names[0]], sc.images[names[1]]
    rc = rectify_uncalibrated(L, R, min_inliers=20)
    a, b = rc.apply(L, R)
    ql = rc.report
    assert ql["residual_dy"] < 0.5 and ql["inliers"] >= 20
