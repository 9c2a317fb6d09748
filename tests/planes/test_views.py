"""The posed-views front end of the plane engine (PatchMatch MVS): the plane-induced homography against an
independent reference, a rendered synthetic scene recovered (depth and normals), thread-count independence,
the sweep pipeline's patchmatch optimiser and the geometric pass, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.geometry.camera import relative_pose
from stereo.geometry.homography import plane_homography
from stereo.geometry.synthetic import make_scene
from stereo.planes.engine import Geometry, Settings
from stereo.planes.engine import upsample_planes
from stereo.planes.views import patchmatch_views

FAST = Settings(window=7, step=2, gamma=30.0, alpha=0.3, tau_c=30.0, tau_g=10.0)


@pytest.fixture(scope="module")
def scene():
    return make_scene(layout="line", views=5, width=120, height=90, baseline=0.4)


def _rng(scene):
    d = scene.depths[scene.ref]
    return float(np.nanmin(d)) * 0.9, float(np.nanmax(d)) * 1.1


def test_slanted_plane_homography_matches_reference(scene):
    """The engine's ``A + b n^T K^-1 / d0`` (Geometry.posed) equals ``K_s (R + t n^T / d) K_r^-1`` computed
    independently (stereo.geometry.homography), for a slanted plane through a pixel at a given depth."""
    ref = scene.cameras[scene.ref]
    src = scene.cameras["view0.png"]
    R, t = relative_pose(ref, src)
    g = Geometry.posed(ref.K, [src.K], [R], [t])
    n = np.array([0.3, -0.2, -0.93])
    n /= np.linalg.norm(n)
    x0, y0, depth = 23.0, 31.0, 7.5
    X0 = depth * np.linalg.inv(ref.K) @ np.array([x0, y0, 1.0])
    d0 = float(n @ X0)  # plane n . X = d0
    m = n @ g.kinv / d0
    H_engine = g.A[0] + np.outer(g.b[0], m)
    H_ref = plane_homography(ref.K, src.K, R, t, n, d0)
    np.testing.assert_allclose(H_engine / H_engine[2, 2], H_ref / H_ref[2, 2], rtol=1e-9, atol=1e-9)
    # and a point of the plane maps where its projection is
    Xq = np.linalg.inv(ref.K) @ np.array([40.0, 10.0, 1.0])
    Xq *= d0 / (n @ Xq)
    p = src.K @ (R @ Xq + t)
    q = H_engine @ np.array([40.0, 10.0, 1.0])
    np.testing.assert_allclose(q[:2] / q[2], p[:2] / p[2], atol=1e-9)


def test_synthetic_scene_recovered(scene):
    names = [n for n in scene.cameras if n != scene.ref]
    res = patchmatch_views(scene.images[scene.ref], [scene.images[n] for n in names], scene.cameras[scene.ref],
                           [scene.cameras[n] for n in names], depth_range=_rng(scene), iterations=4)
    gt = scene.depths[scene.ref]
    rel = np.abs(res.depth - gt) / gt
    assert res.depth.dtype == np.float32 and res.planes.shape == (90, 120, 4)
    assert np.nanmean(rel < 0.05) > 0.85, np.nanmean(rel < 0.05)
    nz = res.normals[..., 2]
    assert np.all(np.abs(np.linalg.norm(res.normals, axis=2) - 1) < 1e-3) and np.median(nz) < -0.8  # facing the camera
    assert res.options["topk"] == 2 and res.timings["total"] > 0


def test_upsample_planes_keeps_a_slanted_plane():
    """A plane map of the half-size camera, carried to the full size, gives every full-size pixel the
    depth of the same world plane along its own ray (independent truth: ray-plane intersection)."""
    from stereo.geometry.camera import Camera

    full = Camera(np.array([[100.0, 0, 59.5], [0, 100.0, 44.5], [0, 0, 1]]), np.eye(3), np.zeros(3), 120, 90)
    half = full.scaled(0.5)
    n = np.array([0.2, -0.3, -0.9])
    n /= np.linalg.norm(n)
    c = -6.0  # plane n . X = c (camera frame)

    def depth_map(cam):
        v, u = np.mgrid[0:cam.height, 0:cam.width].astype(np.float64)
        rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(cam.K).T
        return c / (rays @ n) * rays[..., 2]  # camera z of the intersection

    coarse = np.empty((half.height, half.width, 4), np.float32)
    coarse[..., :3] = n
    coarse[..., 3] = depth_map(half)
    up = upsample_planes(coarse, (full.height, full.width), K_from=half.K, K_to=full.K)
    assert up.shape == (90, 120, 4)
    np.testing.assert_allclose(up[..., 3], depth_map(full), rtol=1e-5)
    np.testing.assert_allclose(up[..., :3], np.broadcast_to(n, (90, 120, 3)), atol=1e-6)
    with pytest.raises(InputError, match="both K_from and K_to"):
        upsample_planes(coarse, (full.height, full.width), K_from=half.K)


def test_pyramid_recovers_the_scene_and_is_thread_independent():
    """Coarse to fine (one half-size level for a 256 x 192 image: the 96 rows of that level are fewer than
    MIN_LEVEL_SIDE, so it is not halved again): the scene is recovered nearly as well as by 3 iterations at
    full size only (measured: 91.3 % against 94.5 % of the pixels within 2 % of the true depth, in about half
    the time), and the planes are the same for 1 and 2 threads."""
    import numba

    big = make_scene(layout="line", views=3, width=256, height=192, baseline=0.4)
    names = [n for n in big.cameras if n != big.ref]
    args = (big.images[big.ref], [big.images[n] for n in names], big.cameras[big.ref], [big.cameras[n] for n in names])
    rng = _rng(big)
    gt = big.depths[big.ref]
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = patchmatch_views(*args, depth_range=rng, settings=FAST)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = patchmatch_views(*args, depth_range=rng, settings=FAST)
    finally:
        numba.set_num_threads(before)
    assert a.options["scales"] == 2 and a.options["init"] == "random"
    assert np.array_equal(a.planes, b.planes) and np.array_equal(a.costs, b.costs, equal_nan=True)
    full = patchmatch_views(*args, depth_range=rng, settings=FAST, scales=1, iterations=3)
    assert full.options["scales"] == 1
    ok_pyr = np.nanmean(np.abs(a.depth - gt) / gt < 0.02)
    ok_full = np.nanmean(np.abs(full.depth - gt) / gt < 0.02)
    assert ok_pyr > 0.88 and ok_pyr >= ok_full - 0.05, (ok_pyr, ok_full)


def test_same_planes_for_one_and_two_threads(scene):
    import numba

    names = [n for n in scene.cameras if n != scene.ref][:2]
    args = (scene.images[scene.ref], [scene.images[n] for n in names], scene.cameras[scene.ref],
            [scene.cameras[n] for n in names])
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = patchmatch_views(*args, depth_range=_rng(scene), iterations=2, settings=FAST)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = patchmatch_views(*args, depth_range=_rng(scene), iterations=2, settings=FAST)
    finally:
        numba.set_num_threads(before)
    assert np.array_equal(a.planes, b.planes) and np.array_equal(a.costs, b.costs, equal_nan=True)


def test_sweep_patchmatch_and_geometric_pass(scene):
    from stereo.pipelines.sweep import geometric_filter, sweep, sweep_all

    rng = _rng(scene)
    cams = {k: c for k, c in scene.cameras.items()}
    r = sweep(scene.images, cams, scene.ref, depth_range=rng, optimizer="patchmatch", num_sources=4)
    gt = scene.depths[scene.ref]
    assert r.normals.shape == (90, 120, 3) and r.options["optimizer"] == "patchmatch"
    assert np.nanmean(np.abs(r.depth - gt) / gt < 0.05) > 0.8
    # geometric pass: a wrong view (depths scaled by 1.2) loses its pixels, the others keep most of theirs
    out = sweep_all(scene.images, cams, depth_range=rng, preset="fast", keep=True)
    bad = out["view0.png"]
    bad.depth = (bad.depth * 1.2).astype(np.float32)
    keep_bad = geometric_filter(out, "view0.png")
    keep_ref = geometric_filter(out, scene.ref)
    assert keep_bad.mean() < 0.05
    assert keep_ref.mean() > 0.6 * np.isfinite(out[scene.ref].depth).mean()
    geo = sweep_all(scene.images, cams, depth_range=rng, preset="fast", geometric=True)
    assert all(res.options["geometric"] for res in geo.values())
    assert np.isfinite(geo[scene.ref].depth).sum() <= np.isfinite(out[scene.ref].depth).sum()


def test_bad_inputs(scene):
    names = [n for n in scene.cameras if n != scene.ref]
    ref, rc = scene.images[scene.ref], scene.cameras[scene.ref]
    srcs, scs = [scene.images[n] for n in names], [scene.cameras[n] for n in names]
    with pytest.raises(InputError, match="near < far"):
        patchmatch_views(ref, srcs, rc, scs, depth_range=(5.0, 5.0))
    with pytest.raises(InputError, match="topk must be between 1"):
        patchmatch_views(ref, srcs, rc, scs, depth_range=(4.0, 9.0), topk=9)
    with pytest.raises(InputError, match="same positive number"):
        patchmatch_views(ref, srcs, rc, scs[:-1], depth_range=(4.0, 9.0))
    with pytest.raises(InputError, match="camera says"):
        patchmatch_views(ref[::2, ::2], srcs, rc, scs, depth_range=(4.0, 9.0))
    with pytest.raises(InputError, match="scales must be at least 1"):
        patchmatch_views(ref, srcs, rc, scs, depth_range=(4.0, 9.0), scales=0)
    with pytest.raises(InputError, match="coarse_iterations must be an integer"):
        patchmatch_views(ref, srcs, rc, scs, depth_range=(4.0, 9.0), coarse_iterations=1.5)
