"""stereo.render against analytic pictures: squares and cubes whose silhouettes and depths are known by
ray casting in NumPy, near-plane clipping, perspective-correct colours, point splats of a known plane, the
z-buffer order, viewpoints and bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.geometry.camera import Camera
from stereo.io.ply import PlyData
from stereo.render import (fit_camera, look_at, orbit_camera, pick_camera, point_spacing, render,
                           render_mesh, render_points)

F, W, H = 100.0, 64, 48


def _cam(R=np.eye(3), C=(0, 0, 0), w=W, h=H, f=F):
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    R = np.asarray(R, float)
    return Camera(K, R, -R @ np.asarray(C, float), w, h, "c")


def _rays(cam):
    """Unit-z camera rays of every pixel centre, in world coordinates: X = C + s * dir."""
    v, u = np.mgrid[0:cam.height, 0:cam.width].astype(float)
    d_cam = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(cam.K).T  # z = 1
    return d_cam @ cam.R  # world direction whose camera z component is 1


def _cube_depth(cam, lo, hi):
    """Camera-frame z of the first hit of each pixel ray with the box [lo, hi] (slab method), NaN = miss."""
    d = _rays(cam)
    C = cam.center
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (np.asarray(lo) - C) / d
        t2 = (np.asarray(hi) - C) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (tmax >= tmin) & (tmin > 0)
    return np.where(hit, tmin, np.nan)  # d has camera z 1, so t is the depth


def _cube_mesh(lo=(-0.5, -0.5, -0.5), hi=(0.5, 0.5, 0.5)):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    v = lo + v * (hi - lo)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v, np.array(quads, np.int32)


def test_square_facing_the_camera_silhouette_and_depth():
    a, d = 0.2025, 1.0  # half side f a / d = 20.25 px: the outline lies between pixel centres
    v = np.array([[-a, -a, d], [a, -a, d], [a, a, d], [-a, a, d]])
    res = render_mesh(v, [[0, 1, 2], [0, 2, 3]], _cam())
    cu, cv = (W - 1) / 2, (H - 1) / 2
    vv, uu = np.mgrid[0:H, 0:W]
    inside = (np.abs(uu - cu) <= F * a / d) & (np.abs(vv - cv) <= F * a / d)
    np.testing.assert_array_equal(np.isfinite(res.depth), inside)
    np.testing.assert_allclose(res.depth[inside], d, rtol=1e-6)
    assert (res.image[~inside] == 255).all()
    # no crack along the shared diagonal: every inside pixel has the shade of the (equally lit) corners,
    # grey 200 times 0.3 + 0.7 cos(angle between the normal and the corner's ray)
    cos = d / np.linalg.norm([a, a, d])
    assert (res.image[inside] == round(200 * (0.3 + 0.7 * cos))).all()


@pytest.mark.parametrize("view", [(35.0, 25.0), (-120.0, -40.0), (200.0, 60.0)])
def test_cube_depth_matches_ray_casting(view):
    v, quads = _cube_mesh()
    cam = orbit_camera(v, azimuth=view[0], elevation=view[1], up="y", size=(96, 72), distance=3.0)
    res = render_mesh(v, quads, cam)
    ref = _cube_depth(cam, (-0.5,) * 3, (0.5,) * 3)
    hit, ref_hit = np.isfinite(res.depth), np.isfinite(ref)
    # silhouettes agree except where a pixel centre lies on the outline (rounding)
    assert (hit != ref_hit).sum() <= 2
    both = hit & ref_hit
    np.testing.assert_allclose(res.depth[both], ref[both], rtol=1e-6)


def test_floor_through_the_camera_is_clipped_at_the_near_plane():
    # a floor y = 1 (below: camera y is down) from z = -5 to z = 20, camera at the origin looking along +z
    v = np.array([[-8, 1, -5], [8, 1, -5], [8, 1, 20], [-8, 1, 20]], float)
    cam = _cam()
    res = render_mesh(v, [[0, 1, 2, 3]], cam)
    d = _rays(cam)
    with np.errstate(divide="ignore"):
        s = 1.0 / d[..., 1]  # y of C + s d equals 1
    X = s[..., None] * d
    ref = np.where((d[..., 1] > 0) & (np.abs(X[..., 0]) <= 8) & (X[..., 2] <= 20), s, np.nan)
    hit, ref_hit = np.isfinite(res.depth), np.isfinite(ref)
    assert (hit != ref_hit).sum() <= 2
    assert hit.sum() > 0.3 * hit.size
    both = hit & ref_hit
    np.testing.assert_allclose(res.depth[both], ref[both], rtol=1e-6)


def test_colours_are_interpolated_perspective_correctly():
    # a plane slanted in depth, red proportional to world x: the colour of a pixel is that of its 3D point
    v = np.array([[-1, -0.6, 1.0], [1, -0.6, 3.0], [1, 0.6, 3.0], [-1, 0.6, 1.0]])
    col = np.zeros((4, 3))
    col[:, 0] = (v[:, 0] + 1) / 2 * 255
    cam = _cam()
    res = render_mesh(v, [[0, 1, 2], [0, 2, 3]], cam, colors=col, shading=False)
    hit = np.isfinite(res.depth)
    X = _rays(cam) * res.depth[..., None]
    expect = (X[..., 0] + 1) / 2 * 255
    assert hit.sum() > 500
    assert np.abs(res.image[..., 0][hit] - expect[hit]).max() <= 0.51  # rounding to uint8 only
    # an affine-in-screen interpolation would be off by many levels in the middle of the slant
    assert np.ptp(res.image[..., 0][hit]) > 100


def test_zbuffer_keeps_the_nearest_surface_whatever_the_order():
    near = np.array([[-0.3, -0.3, 2], [0.3, -0.3, 2], [0.3, 0.3, 2], [-0.3, 0.3, 2]])
    far = near * [4, 4, 2]  # twice as far and twice as wide on screen (30 px half side)
    v = np.concatenate([near, far])
    col = np.array([[255, 0, 0]] * 4 + [[0, 0, 255]] * 4, float)
    f_near, f_far = [[0, 1, 2, 3]], [[4, 5, 6, 7]]
    a = render_mesh(v, f_near + f_far, _cam(), colors=col, shading=False)
    b = render_mesh(v, f_far + f_near, _cam(), colors=col, shading=False)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.depth, b.depth)
    c = (H // 2, W // 2)
    assert tuple(a.image[c]) == (255, 0, 0) and a.depth[c] == pytest.approx(2.0)
    assert tuple(a.image[H // 2, W // 2 + 22]) == (0, 0, 255)  # 22 px: outside the near square's 15 px


def test_headlight_shading_follows_the_angle():
    # a square turned by 60 degrees about y, seen head-on from its centre: shade 0.3 + 0.7 cos
    ang = np.deg2rad(60)
    rot = np.array([[np.cos(ang), 0, np.sin(ang)], [0, 1, 0], [-np.sin(ang), 0, np.cos(ang)]])
    sq = np.array([[-0.2, -0.2, 0], [0.2, -0.2, 0], [0.2, 0.2, 0], [-0.2, 0.2, 0]]) @ rot.T + [0, 0, 5]
    res = render_mesh(sq, [[0, 1, 2, 3]], _cam())
    centre = res.image[H // 2, W // 2, 0]
    to_cam = -sq.mean(0) / np.linalg.norm(sq.mean(0))
    n = rot @ [0, 0, 1.0]
    assert centre == pytest.approx(200 * (0.3 + 0.7 * abs(n @ to_cam)), abs=1.5)


def test_point_splats_of_a_plane_cover_it_without_holes():
    s, d = 0.01, 1.0  # grid spacing 1 px at depth 1 (f = 100)
    g = np.arange(-0.15, 0.15 + 1e-9, s)
    X, Y = np.meshgrid(g, g)
    pts = np.stack([X.ravel(), Y.ravel(), np.full(X.size, d)], 1)
    col = np.tile([[10, 200, 30]], (len(pts), 1))
    res = render_points(pts, _cam(), colors=col, supersample=1)
    assert 0.5 * s <= res.options["point_radius"] <= 1.5 * s
    cu, cv = (W - 1) / 2, (H - 1) / 2
    vv, uu = np.mgrid[0:H, 0:W]
    inner = (np.abs(uu - cu) <= 14) & (np.abs(vv - cv) <= 14)
    assert np.isfinite(res.depth[inner]).all()
    np.testing.assert_allclose(res.depth[inner], d, rtol=1e-6)
    assert (res.image[inner] == (10, 200, 30)).all()  # no normals: unshaded colours
    far = (np.abs(uu - cu) > 17) | (np.abs(vv - cv) > 17)
    assert not np.isfinite(res.depth[far]).any()


def test_one_splat_is_a_disc_of_the_projected_radius():
    res = render_points([[0.0, 0.0, 2.0]], _cam(w=65, h=65), radius=0.1)  # 100 * 0.1 / 2 = 5 px
    vv, uu = np.mgrid[0:65, 0:65]
    disc = (uu - 32) ** 2 + (vv - 32) ** 2 <= 25
    np.testing.assert_array_equal(np.isfinite(res.depth), disc)
    tiny = render_points([[0.0, 0.0, 2.0]], _cam(w=65, h=65), radius=1e-6)
    assert np.isfinite(tiny.depth).sum() == 1 and np.isfinite(tiny.depth[32, 32])


def test_results_do_not_depend_on_the_thread_count():
    import numba

    v, quads = _cube_mesh()
    cam = orbit_camera(v, azimuth=20, elevation=30, up="y", size=(80, 60))
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = render_mesh(v, quads, cam), render_points(v, cam, radius=0.3)
        numba.set_num_threads(max(before, 2) if numba.config.NUMBA_NUM_THREADS >= 2 else 1)
        b = render_mesh(v, quads, cam), render_points(v, cam, radius=0.3)
    finally:
        numba.set_num_threads(before)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.image, y.image)
        np.testing.assert_array_equal(x.depth, y.depth)


def test_supersampling_antialiases_edges_and_keeps_the_nearest_depth():
    v, quads = _cube_mesh()
    cam = orbit_camera(v, azimuth=30, elevation=20, up="y", size=(64, 48))
    one = render_mesh(v, quads, cam)
    four = render_mesh(v, quads, cam, supersample=4)
    assert four.image.shape == one.image.shape
    # edge pixels take in-between colours; interiors are unchanged
    grey = four.image.astype(int).sum(-1)
    assert ((grey > 3 * 200) & (grey < 3 * 255)).sum() > 20
    both = np.isfinite(one.depth) & np.isfinite(four.depth)
    assert (four.depth[both] <= one.depth[both] + 1e-6).all()


def test_orbit_camera_geometry():
    pts = np.array([[1, 2, 3], [3, 6, 5.0]])
    centre = pts.mean(0)
    cam = orbit_camera(pts, azimuth=0, elevation=30, distance=10, up="z", size="100x80")
    uv, z = cam.project(centre[None])
    np.testing.assert_allclose(uv[0], [49.5, 39.5], atol=1e-9)
    assert z[0] == pytest.approx(10)
    C = cam.center
    assert np.linalg.norm(C - centre) == pytest.approx(10)
    assert (C - centre)[2] == pytest.approx(10 * np.sin(np.deg2rad(30)))  # above, along up = z
    assert (C - centre)[0] > 0 and abs((C - centre)[1]) < 1e-9  # azimuth 0 with up z: from +x
    above, _ = cam.project((centre + [0, 0, 1])[None])
    assert above[0, 1] < 39.5  # up is up in the image
    corners = np.array([[x, y, z] for x in (1, 3) for y in (2, 6) for z in (3, 5)], float)
    uvc, _ = orbit_camera(corners, size=(100, 80)).project(corners)
    off = np.abs(uvc - [49.5, 39.5]) / [50, 40]  # the default distance: every point within 90 % ...
    assert off.max() == pytest.approx(0.9)        # ... and one on that limit


def test_fit_camera_keeps_the_view_and_centre():
    cam = _cam()
    big = fit_camera(cam, "128x128")  # factor 2 (width), letterboxed vertically
    X = np.array([[0.1, -0.05, 1.0], [-0.2, 0.1, 2.0]])
    uv, _ = cam.project(X)
    uv2, _ = big.project(X)
    np.testing.assert_allclose(uv2[:, 0], (uv[:, 0] + 0.5) * 2 - 0.5)
    np.testing.assert_allclose(uv2[:, 1], (uv[:, 1] + 0.5) * 2 - 0.5 + (128 - 96) / 2)


def test_look_at_refuses_degenerate_views():
    with pytest.raises(InputError, match="parallel to up"):
        look_at([0, 5, 0], [0, 0, 0], "y", width=10, height=10)
    with pytest.raises(InputError, match="must differ"):
        look_at([0, 0, 0], [0, 0, 0], "y", width=10, height=10)
    with pytest.raises(InputError, match="elevation"):
        orbit_camera([[0, 0, 0]], elevation=90)


def test_bad_inputs():
    cam = _cam()
    with pytest.raises(InputError, match="no vertices"):
        render_mesh(np.zeros((0, 3)), np.zeros((0, 3), int), cam)
    with pytest.raises(InputError, match="no vertices"):
        render(PlyData(np.zeros((0, 3), np.float32), None, None, None), cam)
    with pytest.raises(InputError, match="vertex colours"):
        render_points([[0, 0, 1.0]], cam, color="rgb")
    with pytest.raises(InputError, match="unknown color"):
        render_points([[0, 0, 1.0]], cam, color="purple")
    with pytest.raises(InputError, match="faces must index"):
        render_mesh([[0, 0, 1.0]], [[0, 1, 2]], cam)
    with pytest.raises(InputError, match="needs faces"):
        render(PlyData(np.zeros((3, 3), np.float32), None, None, None), cam, mode="mesh")
    with pytest.raises(InputError, match="width must be at least 1"):
        orbit_camera([[0, 0, 0]], size="0x10")
    with pytest.raises(InputError, match="WIDTHxHEIGHT"):
        orbit_camera([[0, 0, 0]], size="640")
    with pytest.raises(InputError, match="unknown camera 'nope'"):
        pick_camera({"a.png": cam, "b.png": cam}, "nope")
    assert pick_camera({"a.png": cam}, "a") is cam


def test_point_spacing_of_a_grid():
    g = np.arange(0, 1, 0.01)
    X, Y = np.meshgrid(g, g)
    pts = np.stack([X.ravel(), Y.ravel(), 0.3 * X.ravel()], 1)  # a slanted plane
    assert 0.008 < point_spacing(pts) < 0.016


def test_non_finite_vertices_and_normals_are_skipped():
    a, d = 0.2025, 1.0
    v = np.array([[-a, -a, d], [a, -a, d], [a, a, d], [-a, a, d], [np.nan, 0, 1]])
    n = np.array([[0, 0, -1.0]] * 4 + [[np.nan, 0, 0]])
    res = render_mesh(v, [[0, 1, 2], [0, 2, 3], [0, 1, 4]], _cam(), normals=n)
    ref = render_mesh(v[:4], [[0, 1, 2], [0, 2, 3]], _cam(), normals=n[:4])
    np.testing.assert_array_equal(res.image, ref.image)
    n[0] = np.nan  # an unusable normal leaves its vertex unlit (ambient), never NaN colours
    dark = render_mesh(v[:4], [[0, 1, 2], [0, 2, 3]], _cam(), normals=n[:4])
    assert dark.image.min() >= round(200 * 0.3) - 1
    pts = render_points(v, _cam(), radius=0.01)
    assert pts.options["points"] == 4
