"""TSDF fusion: kernels against NumPy references, synthetic sphere/box accuracy, ray casting, memory."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from stereo.errors import InputError, ResourceError
from stereo.fusion.synthetic import box_depth, look_at, orbit_cameras, sphere_depth
from stereo.fusion.tsdf import BLOCK, TSDFVolume, measurement_weights

C0 = np.array([0.05, -0.03, 0.02])
R0 = 0.5
VOX = 0.02


def _voxel_world(vol):
    """World positions (N*512, 3), pool rows and local indices of all allocated voxels."""
    n = vol.n_blocks
    a, b, c = np.meshgrid(np.arange(BLOCK), np.arange(BLOCK), np.arange(BLOCK), indexing="ij")
    local = np.stack([a.ravel(), b.ravel(), c.ravel()], 1)
    ijk = vol.coords[:n, None, :] * BLOCK + local[None]
    return ijk.reshape(-1, 3) * vol.voxel_size


def _ref_depth_at(depth, uf, vf, mu):
    """NumPy reference of the kernel's depth lookup: bilinear inside one surface, else nearest."""
    h, w = depth.shape
    ui = np.floor(uf + 0.5).astype(int)
    vi = np.floor(vf + 0.5).astype(int)
    inside = (ui >= 0) & (vi >= 0) & (ui < w) & (vi < h)
    d = np.full(uf.shape, np.nan)
    d[inside] = depth[vi[inside], ui[inside]]
    u0 = np.floor(uf).astype(int)
    v0 = np.floor(vf).astype(int)
    ok4 = (u0 >= 0) & (v0 >= 0) & (u0 + 1 < w) & (v0 + 1 < h)
    u0c, v0c = np.clip(u0, 0, w - 2), np.clip(v0, 0, h - 2)
    q = np.stack([depth[v0c, u0c], depth[v0c, u0c + 1], depth[v0c + 1, u0c], depth[v0c + 1, u0c + 1]])
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ok4 &= (q > 0).all(0) & (np.nanmax(q, 0) - np.nanmin(q, 0) < mu)
        fu, fv = uf - u0, vf - v0
        bil = (q[0] * (1 - fu) + q[1] * fu) * (1 - fv) + (q[2] * (1 - fu) + q[3] * fu) * fv
    return np.where(ok4, bil, d)


def test_integrate_matches_numpy_reference(rng):
    cam = look_at([0.013, -1.5, 0.31], [0.007, 0.0023, 0.001], width=24, height=18)
    depth = sphere_depth(cam, C0, R0)
    depth[rng.random(depth.shape) < 0.1] = np.nan
    rgb = rng.uniform(0, 255, depth.shape + (3,)).astype(np.float32)
    vol = TSDFVolume(voxel_size=0.05, trunc=0.12, weight_cap=1.5)
    wm = rng.uniform(0.2, 1.0, depth.shape).astype(np.float32)
    vol.integrate(depth, cam, color=rgb, weights=wm)
    touched1 = vol.stamp[: vol.n_blocks] == 0
    vol.integrate(depth + 0.01, cam, color=rgb, weights=wm)
    touched = [np.repeat(np.r_[touched1, np.zeros(vol.n_blocks - touched1.size, bool)], BLOCK ** 3),
               np.repeat(vol.stamp[: vol.n_blocks] == 1, BLOCK ** 3)]
    X = _voxel_world(vol)
    uv, z = cam.project(X)
    with np.errstate(invalid="ignore"):
        d = _ref_depth_at(depth.astype(np.float64), uv[:, 0], uv[:, 1], vol.trunc)
    ui = np.clip(np.floor(uv[:, 0] + 0.5).astype(int), 0, cam.width - 1)
    vi = np.clip(np.floor(uv[:, 1] + 0.5).astype(int), 0, cam.height - 1)
    w_m = wm[vi, ui]
    # reference: two updates of the running average (the second depth map shifted by 1 cm), each on the
    # blocks that frame touched
    s_ref = np.ones(len(X))
    w_ref = np.zeros(len(X))
    for shift, tb in zip((0.0, 0.01), touched):
        with np.errstate(invalid="ignore"):
            sdf = d + shift - z
            upd = tb & (z > 0) & np.isfinite(sdf) & (sdf >= -vol.trunc)
        s_m = np.minimum(1.0, sdf / vol.trunc)
        wn = w_ref + w_m
        s_ref = np.where(upd, (w_ref * s_ref + w_m * s_m) / wn, s_ref)
        w_ref = np.where(upd, np.minimum(wn, 1.5), w_ref)
    # leave out voxels at a decision boundary (pixel rounding, the -mu cut, the one-surface test), where
    # float rounding may legitimately go either way
    def near_int(x):
        return np.abs(x - np.round(x)) < 1e-6
    with np.errstate(invalid="ignore"):
        amb = near_int(uv[:, 0] + 0.5) | near_int(uv[:, 1] + 0.5) | near_int(uv[:, 0]) | near_int(uv[:, 1])
        for shift in (0.0, 0.01):
            amb |= np.abs(d + shift - z + vol.trunc) < 1e-5
    keep = ~amb
    got_s = vol.tsdf[: vol.n_blocks].reshape(-1)
    got_w = vol.weight[: vol.n_blocks].reshape(-1)
    np.testing.assert_allclose(got_w[keep], w_ref[keep], atol=1e-5)
    np.testing.assert_allclose(got_s[keep], s_ref[keep], atol=1e-4)
    assert keep.mean() > 0.99
    assert (got_w > 0).sum() > 100 and got_w.max() == pytest.approx(1.5)


def test_allocated_blocks_cover_the_truncation_band():
    cam = look_at([0.0, -1.5, 0.3], [0, 0, 0], width=32, height=24)
    depth = sphere_depth(cam, C0, R0)
    vol = TSDFVolume(voxel_size=0.02, trunc=0.06)
    vol.integrate(depth, cam)
    # every back-projected sample of every band [d - mu, d + mu] lies in an allocated block
    have = {tuple(c) for c in vol.block_coords()}
    edge = BLOCK * vol.voxel_size
    for frac in np.linspace(-1, 1, 9):
        X = cam.backproject(depth + frac * vol.trunc).reshape(-1, 3)
        X = X[np.isfinite(X).all(1)]
        need = {tuple(b) for b in np.floor(X / edge).astype(int)}
        assert need <= have
    assert len(have) == vol.n_blocks  # no duplicates in the hash


def _fused_sphere(weighting="angle", n=12, initial_blocks=4096):
    cams = orbit_cameras(n, radius=2.0, width=160, height=120)
    vol = TSDFVolume(voxel_size=VOX, trunc=4 * VOX, initial_blocks=initial_blocks)
    for cam in cams:
        vol.integrate(sphere_depth(cam, C0, R0), cam, color=np.full((120, 160, 3), (200.0, 100.0, 50.0)),
                      weighting=weighting)
    return vol, cams


def test_sphere_mesh_within_half_a_voxel():
    vol, _ = _fused_sphere()
    m = vol.extract_mesh()
    assert m.n_faces > 5000
    err = np.abs(np.linalg.norm(m.vertices - C0, axis=1) - R0)
    assert err.max() < 0.5 * VOX
    assert np.median(err) < 0.1 * VOX
    # closed surface: bounds of the whole sphere, normals point outward, faces wound outward
    lo, hi = m.bbox()
    np.testing.assert_allclose(lo, C0 - R0, atol=0.5 * VOX)
    np.testing.assert_allclose(hi, C0 + R0, atol=0.5 * VOX)
    out = m.vertices - C0
    assert ((out * m.normals).sum(1) > 0).mean() > 0.99
    v0, v1, v2 = (m.vertices[m.faces[:, k]].astype(np.float64) for k in range(3))
    fn = np.cross(v1 - v0, v2 - v0)
    assert (((v0 - C0) * fn).sum(1) > 0).mean() > 0.99
    # colours averaged from the images
    assert np.abs(m.colors.astype(int) - [200, 100, 50]).max() <= 1


def test_box_mesh_within_half_a_voxel_away_from_edges():
    cams = orbit_cameras(12, radius=2.0, width=160, height=120, elevation=0.5, phase=0.3)
    cams += [look_at([0.1, 0.2, 2.0], [0, 0, 0], up=(0, 1, 0)), look_at([0.1, 0.2, -2.0], [0, 0, 0], up=(0, 1, 0))]
    lo, hi = np.array([-0.4, -0.3, -0.25]), np.array([0.35, 0.3, 0.3])
    vol = TSDFVolume(voxel_size=VOX, trunc=4 * VOX)
    for cam in cams:
        vol.integrate(box_depth(cam, lo, hi), cam, weighting="angle")
    V = vol.extract_mesh().vertices.astype(np.float64)
    q = np.maximum(lo - V, V - hi)
    dist = np.where((q > 0).any(1), np.linalg.norm(np.maximum(q, 0), axis=1),
                    np.minimum((V - lo).min(1), (hi - V).min(1)))
    # distance to the second-nearest face plane: small near an edge, where the truncation band of one face
    # is seen "through" the neighbouring face (a known TSDF artefact reaching mu from convex edges)
    edge = np.sort(np.minimum(np.abs(V - lo), np.abs(V - hi)), axis=1)[:, 1]
    far = edge > vol.trunc
    assert far.sum() > 0.5 * len(V)
    assert dist[far].max() < 0.5 * VOX
    assert np.median(dist) < 0.1 * VOX
    assert dist.max() < 3 * VOX


def test_raycast_reproduces_depth():
    vol, cams = _fused_sphere(weighting="constant")
    # an input camera and a novel one between two ring cameras (the poles are seen only at grazing angles)
    for cam in (cams[0], look_at([1.35, 1.2, 0.15], C0, width=120, height=90)):
        truth = sphere_depth(cam, C0, R0)
        got = vol.raycast(cam)
        both = np.isfinite(truth) & np.isfinite(got)
        assert both.sum() >= 0.97 * np.isfinite(truth).sum()
        assert not (np.isfinite(got) & ~np.isfinite(truth)).sum() > 0.01 * np.isfinite(truth).sum()
        e = np.abs(got - truth)[both]
        assert np.median(e) < 0.1 * VOX
        assert np.percentile(e, 95) < 0.5 * VOX


def test_pool_growth_gives_identical_volume():
    big, _ = _fused_sphere("constant", n=4)
    small, _ = _fused_sphere("constant", n=4, initial_blocks=16)
    assert small.n_blocks == big.n_blocks and small.coords.shape[0] < big.coords.shape[0] * 4
    ib = {tuple(c): i for i, c in enumerate(big.block_coords())}
    order = np.array([ib[tuple(c)] for c in small.block_coords()])
    np.testing.assert_array_equal(small.tsdf[: small.n_blocks], big.tsdf[order])
    np.testing.assert_array_equal(small.weight[: small.n_blocks], big.weight[order])


def test_memory_report_blocks_smaller_than_dense():
    vol, _ = _fused_sphere("constant", n=4)
    rep = vol.memory()
    assert rep.n_blocks == vol.n_blocks
    assert rep.blocks_bytes < rep.dense_bytes
    assert "blocks" in str(rep) and "dense" in str(rep)


def test_bbox_clips_the_volume_and_mesh():
    cams = orbit_cameras(6, radius=2.0, width=120, height=90)
    vol = TSDFVolume(voxel_size=VOX, trunc=3 * VOX, bbox=((-1, -1, 0.0), (1, 1, 1)))
    for cam in cams:
        vol.integrate(sphere_depth(cam, C0, R0), cam)
    m = vol.extract_mesh()
    assert m.vertices[:, 2].min() >= 0.0 and m.n_faces > 100
    assert vol.observed_bbox()[0][2] >= -BLOCK * VOX


def test_measurement_weights():
    cam = look_at([0.0, -2.0, 0.0], [0, 0, 0], width=80, height=60)
    d = sphere_depth(cam, (0, 0, 0), 0.5)
    w = measurement_weights(d, cam, model="angle")
    assert np.all(w[~np.isfinite(d)] == 0)
    cy, cx = 30, 40  # centre: facing the camera; rim: grazing
    assert w[cy - 1:cy + 2, cx - 1:cx + 2].min() > 0.95
    rim = np.isfinite(d) & (np.abs(np.arange(80) - 39.5)[None, :] > 12)
    assert w[rim].mean() < w[np.isfinite(d)].mean()
    wd = measurement_weights(d, cam, model="depth")
    assert wd[cy, cx] == pytest.approx(wd[np.isfinite(d)].max()) and wd[cy, cx] > wd[rim].mean()  # nearest weighs most
    with pytest.raises(InputError, match="weighting"):
        measurement_weights(d, cam, model="cosine")


def test_bad_inputs():
    cam = look_at([0.0, -2.0, 0.0], [0, 0, 0], width=20, height=10)
    with pytest.raises(InputError, match="voxel_size"):
        TSDFVolume(voxel_size=0)
    with pytest.raises(InputError, match="trunc"):
        TSDFVolume(voxel_size=0.1, trunc=0.05)
    with pytest.raises(InputError, match="bbox"):
        TSDFVolume(voxel_size=0.1, bbox=((0, 0, 0), (1, -1, 1)))
    vol = TSDFVolume(voxel_size=0.1)
    with pytest.raises(InputError, match="size"):
        vol.integrate(np.ones((11, 20)), cam)
    with pytest.raises(InputError, match="color"):
        vol.integrate(np.ones((10, 20)), cam, color=np.zeros((10, 20, 4)))
    with pytest.raises(InputError, match="weights"):
        vol.integrate(np.ones((10, 20)), cam, weights=-np.ones((10, 20)))
    assert vol.extract_mesh().n_faces == 0
    assert np.isnan(vol.raycast(cam)).all()


def test_pool_growth_checks_memory(monkeypatch):
    import stereo._validate as v

    monkeypatch.setattr(v, "available_memory", lambda: 1 << 20)
    with pytest.raises(ResourceError, match="GiB"):
        TSDFVolume(voxel_size=0.01, initial_blocks=4096)
