"""Surfel map: association and merging, new surfels, removal of unstable ones, splat rendering, PLY."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.fusion.surfels import SurfelMap, depth_normals
from stereo.geometry.camera import Camera

W, H, F = 64, 48, 60.0
K = np.array([[F, 0, (W - 1) / 2], [0, F, (H - 1) / 2], [0, 0, 1.0]])


def cam(t=(0.0, 0.0, 0.0)):
    return Camera(K, np.eye(3), np.asarray(t, float), W, H)


def plane(z=1.0):
    return np.full((H, W), z, np.float32)


def test_depth_normals_of_a_slanted_plane():
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    # plane z = 1 + 0.5 x  ->  normal ~ (0.5, 0, -1) normalised, toward the camera
    x_over_z = (u - K[0, 2]) / F
    z = 1.0 / (1.0 - 0.5 * x_over_z)
    n = depth_normals(z.astype(np.float32), K)
    want = np.array([0.5, 0.0, -1.0]) / np.linalg.norm([0.5, 0.0, -1.0])
    inner = n[1:-1, 1:-1].reshape(-1, 3)
    assert np.isnan(n[0]).all() and np.isfinite(inner).all()
    np.testing.assert_allclose(inner, np.broadcast_to(want, inner.shape), atol=1e-4)


def test_same_view_twice_merges_instead_of_adding():
    m = SurfelMap()
    n1 = m.integrate(plane(1.0), cam())
    assert n1 == (H - 2) * (W - 2)  # every pixel with a normal (the border has none)
    c1 = m.surfels().confidence.copy()
    n2 = m.integrate(plane(1.002), cam())
    s = m.surfels()
    assert n2 == n1
    np.testing.assert_allclose(s.confidence, 2 * c1, rtol=1e-5)
    # equal weights: the average of 1.000 and 1.002
    np.testing.assert_allclose(s.positions[:, 2], 1.001, atol=1e-5)
    np.testing.assert_allclose(s.normals, np.broadcast_to([0, 0, -1.0], s.normals.shape), atol=1e-5)
    assert (s.timestamps == 1).all() and (s.born == 0).all()


def test_measurements_off_the_surface_make_new_surfels():
    m = SurfelMap()
    n1 = m.integrate(plane(1.0), cam())
    d = plane(1.0)
    d[:, W // 2:] = 0.7  # an object in front of the right half, far beyond the gate: a new surface
    n2 = m.integrate(d, cam())
    s = m.surfels()
    assert n2 > n1
    assert (np.abs(s.positions[:, 2] - 0.7) < 1e-6).sum() >= (H - 2) * (W // 2 - 2)
    assert (np.abs(s.positions[:, 2] - 1.0) < 1e-6).sum() == n1  # the hidden wall is kept


def test_radius_follows_depth_and_only_shrinks():
    m = SurfelMap()
    m.integrate(plane(2.0), cam())
    s = m.surfels()
    centre = np.argmin(np.linalg.norm(s.positions[:, :2], axis=1))  # viewed head-on
    r_far = s.radii[centre]
    np.testing.assert_allclose(r_far, np.sqrt(2) * 2.0 / F, rtol=1e-3)  # the pixel diagonal at z = 2
    m.integrate(plane(1.5), cam((0, 0, -0.5)))  # the same wall from closer (z 1.5 in this camera)
    s = m.surfels()
    assert len(s.radii) == (H - 2) * (W - 2)
    assert s.radii[centre] < r_far


def test_unstable_surfels_are_removed_after_t_max_frames():
    m = SurfelMap(c_stable=1.5, t_max=3)
    m.integrate(plane(1.0), cam())
    assert len(m) > 0
    empty = np.full((H, W), np.nan, np.float32)
    m.integrate(empty, cam())
    m.integrate(empty, cam())
    assert len(m) > 0  # two frames old: still kept
    m.integrate(empty, cam())
    assert len(m) == 0  # three frames old and never confirmed


def test_confirmed_surfels_stay():
    m = SurfelMap(c_stable=1.5, t_max=3)
    for _ in range(3):
        m.integrate(plane(1.0), cam())
    stable = m.n_stable()
    assert stable > 0.5 * len(m)
    empty = np.full((H, W), np.nan, np.float32)
    for _ in range(5):
        m.integrate(empty, cam())
    assert m.n_stable() == stable and len(m) == stable


def test_free_space_violation_removes_an_unstable_floater():
    m = SurfelMap(c_stable=5.0, t_max=100)
    d = np.full((H, W), np.nan, np.float32)
    d[20:28, 28:36] = 0.5  # a small floater in front
    m.integrate(d, cam())
    n_float = len(m)
    assert n_float > 0
    m.integrate(plane(1.0), cam())  # the wall behind is seen through the floater
    z = m.surfels().positions[:, 2]
    assert (np.abs(z - 0.5) < 1e-6).sum() == 0
    assert (np.abs(z - 1.0) < 1e-6).sum() > 0


def test_render_reproduces_the_plane():
    m = SurfelMap(c_stable=0.5)
    m.integrate(plane(1.0), cam())
    d, n = m.render(cam())
    inner = d[2:-2, 2:-2]
    assert np.isfinite(inner).all()
    np.testing.assert_allclose(inner, 1.0, atol=1e-5)
    np.testing.assert_allclose(n[2:-2, 2:-2].reshape(-1, 3), np.broadcast_to([0, 0, -1.0], (inner.size, 3)),
                               atol=1e-5)
    # from a shifted camera the splats still cover the wall without holes
    d2, _ = m.render(cam((0.05, 0.0, 0.2)))  # x_cam = x + 0.05, z_cam = z + 0.2: the wall spans u 8..60
    assert np.isfinite(d2[6:-6, 10:-5]).all()
    np.testing.assert_allclose(d2[6:-6, 10:-5], 1.2, atol=1e-5)


def test_write_ply_with_surfel_properties(tmp_path):
    from stereo.io.ply import read_ply

    m = SurfelMap(c_stable=0.1)
    rgb = np.zeros((H, W, 3), np.float32) + [10, 200, 30]
    m.integrate(plane(1.0), cam(), color=rgb)
    p = m.write_ply(tmp_path / "s.ply")
    head = p.read_bytes()[:400].decode("ascii", "replace")
    for prop in ("radius", "confidence", "timestamp", "nx", "red"):
        assert f"property float {prop}" in head or f"property uchar {prop}" in head
    ply = read_ply(p)
    assert ply.points.shape == (len(m), 3)
    assert (ply.colors == [10, 200, 30]).all()
    with pytest.raises(Exception, match="exists"):
        m.write_ply(tmp_path / "s.ply")


def test_bad_inputs():
    m = SurfelMap()
    with pytest.raises(ValueError, match="normals"):
        m.integrate(plane(), cam(), normals=np.zeros((H, W), np.float32))
    with pytest.raises(ValueError, match="color"):
        m.integrate(plane(), cam(), color=np.zeros((H, W + 1, 3), np.float32))
    with pytest.raises(ValueError):
        SurfelMap(c_stable=0)
    with pytest.raises(ValueError, match="blend"):
        SurfelMap(blend=-0.01)
    with pytest.raises(ValueError, match="blend"):
        SurfelMap(blend=float("nan"))


def test_render_blends_the_layers_within_the_band_by_confidence():
    # two layers of one wall 1 cm apart: a tight association gate keeps them apart
    m = SurfelMap(max_rel=0.005, c_stable=1.0, blend=0.015)
    m.integrate(plane(1.0), cam())
    m.integrate(plane(1.0), cam())  # confidence 2 alpha
    m.integrate(plane(1.01), cam())  # a second layer, confidence alpha
    m.integrate(plane(1.3), cam())  # far outside the band: never blended in
    d, n = m.render(cam())
    c = d[H // 2 - 2:H // 2 + 2, W // 2 - 2:W // 2 + 2]
    np.testing.assert_allclose(c, (2 * 1.0 + 1.01) / 3, atol=2e-4)
    np.testing.assert_allclose(n[H // 2, W // 2], [0, 0, -1.0], atol=1e-5)
    m.blend = 0.0  # nearest disc only
    np.testing.assert_allclose(m.render(cam())[0][H // 2 - 2:H // 2 + 2, W // 2 - 2:W // 2 + 2], 1.0, atol=1e-6)


def test_smoothing_keeps_a_noisy_far_wall_one_layer():
    # a wall at 3 m with 1 cm sensor noise and a Kinect's focal length (a 5 mm pixel footprint), seen twice:
    # raw central-difference normals scatter by tens of degrees there, fail the 20-degree gate, and the
    # second frame mostly adds duplicates
    rng = np.random.default_rng(3)
    kinect = Camera(np.array([[585.0, 0, (W - 1) / 2], [0, 585.0, (H - 1) / 2], [0, 0, 1]]), np.eye(3),
                    np.zeros(3), W, H)
    frames = [plane(3.0) + rng.normal(0, 0.01, (H, W)).astype(np.float32) for _ in range(2)]
    counts = {}
    for smooth in (True, False):
        m = SurfelMap(smooth=smooth)
        n1 = m.integrate(frames[0], kinect)
        counts[smooth] = m.integrate(frames[1], kinect) / n1
        if smooth:
            s = m.surfels()
            assert np.abs(s.positions[:, 2] - 3.0).mean() < 0.006  # averaged toward the true wall
    assert counts[True] < 1.1
    assert counts[False] > 1.3  # measured 1.05 against 1.52
