"""Space carving: a naive reference of one sweep, a textured tray whose cavity the visual hull cannot see,
a textured sphere it must not bore into, a uniform object it must keep, bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.fusion.carve import space_carve
from stereo.fusion.hull import _cam_rows, visual_hull
from stereo.fusion.synthetic import orbit_cameras, scene_depth
from stereo.geometry.camera import Camera

# ---------------------------------------------------------------- textured scenes with known geometry

_rng = np.random.default_rng(3)
_DIRS = _rng.normal(size=(3, 4, 3))
_DIRS /= np.linalg.norm(_DIRS, axis=-1, keepdims=True)
_PHASE = _rng.uniform(0, 2 * np.pi, (3, 4))


def _texture(P, wavelength):
    """A view-independent (Lambertian, unlit) colour of the 3D point: four plane waves per channel."""
    k = 2 * np.pi / wavelength
    out = np.empty(P.shape[:-1] + (3,))
    for c in range(3):
        out[..., c] = 128 + 30 * sum(np.sin(k * (P @ _DIRS[c, w]) + _PHASE[c, w]) for w in range(4))
    return out


def _render(cam, *, spheres=(), boxes=(), wavelength=0.4, noise=2.0, seed=0, ss=2):
    """Image (2x2 supersampled, Gaussian noise) and silhouette (pixel at least half covered)."""
    K2 = cam.K.copy()
    K2[:2, :2] *= ss
    K2[:2, 2] = ss * cam.K[:2, 2] + (ss - 1) / 2
    big = Camera(K2, cam.R, cam.t, cam.width * ss, cam.height * ss, cam.name)
    z = scene_depth(big, spheres=spheres, boxes=boxes).astype(np.float64)
    v, u = np.mgrid[0:big.height, 0:big.width].astype(np.float64)
    d = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K2).T @ cam.R
    P = cam.center + np.nan_to_num(z)[..., None] * d
    img = np.where(np.isfinite(z)[..., None], _texture(P, wavelength), 10.0)
    img = img.reshape(cam.height, ss, cam.width, ss, 3).mean(axis=(1, 3))
    sil = np.isfinite(z).reshape(cam.height, ss, cam.width, ss).mean(axis=(1, 3)) >= 0.5
    img += np.random.default_rng(seed).normal(0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.float32), sil


def _box_sdf(P, lo, hi):
    c = (np.asarray(lo) + np.asarray(hi)) / 2
    e = (np.asarray(hi) - np.asarray(lo)) / 2
    q = np.abs(P - c) - e
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0)


# a tray: a base and four walls around a 0.7 x 0.7 x 0.3 cavity open at the top; every silhouette of it is
# the silhouette of the solid box, so the visual hull fills the cavity
TRAY = [((-0.5, -0.5, -0.3), (0.5, 0.5, -0.1)),
        ((-0.5, -0.5, -0.1), (-0.35, 0.5, 0.2)), ((0.35, -0.5, -0.1), (0.5, 0.5, 0.2)),
        ((-0.35, -0.5, -0.1), (0.35, -0.35, 0.2)), ((-0.35, 0.35, -0.1), (0.35, 0.5, 0.2))]


def _grid_points(h):
    return h.origin + np.argwhere(np.ones(h.occupancy.shape, bool)) * h.voxel_size


def test_carving_recovers_the_cavity_the_hull_cannot_see():
    cams = orbit_cameras(12, radius=3.0, width=160, height=120, elevation=0.7)
    views = [_render(c, boxes=TRAY, seed=i) for i, c in enumerate(cams)]
    hull = visual_hull(cams, [s for _, s in views], resolution=40, bbox=((-0.6, -0.6, -0.4), (0.6, 0.6, 0.3)))
    vs = hull.voxel_size
    P = _grid_points(hull)
    sdf = np.min([_box_sdf(P, lo, hi) for lo, hi in TRAY], axis=0).reshape(hull.occupancy.shape)
    truth = sdf <= 0
    res = space_carve(cams, [im for im, _ in views], hull, threshold=10)
    occ = res.occupancy
    carved = hull.occupancy & ~occ
    assert res.carved == carved.sum() > 0 and not (occ & ~hull.occupancy).any()
    # never more than one voxel into the object
    assert sdf[carved].min() > -vs
    assert occ[sdf < -vs].all()
    # the cavity: the hull fills it, carving empties most of it
    P3 = P.reshape(occ.shape + (3,))
    cavity = ((np.abs(P3[..., 0]) < 0.35) & (np.abs(P3[..., 1]) < 0.35) & (P3[..., 2] > -0.1)
              & (P3[..., 2] < 0.2) & (sdf > 1.5 * vs))
    assert hull.occupancy[cavity].all()
    assert occ[cavity].mean() < 0.4
    # volume error (voxels wrong) at most 60% of the hull's
    assert (occ ^ truth).sum() < 0.6 * (hull.occupancy ^ truth).sum()
    # the mesh follows the carved grid
    assert res.mesh.n_faces > 0 and res.volume() < 0.75 * hull.volume()


@pytest.mark.parametrize("wavelength", [0.2, 0.5])
def test_carving_does_not_bore_into_a_textured_sphere(wavelength):
    c0 = np.array([0.05, -0.03, 0.02])
    r0 = 0.5
    cams = orbit_cameras(12, radius=3.0, width=160, height=120, elevation=0.4)
    views = [_render(c, spheres=[(c0, r0)], wavelength=wavelength, seed=i) for i, c in enumerate(cams)]
    hull = visual_hull(cams, [s for _, s in views], resolution=40)
    vs = hull.voxel_size
    sdf = (np.linalg.norm(_grid_points(hull) - c0, axis=1) - r0).reshape(hull.occupancy.shape)
    res = space_carve(cams, [im for im, _ in views], hull, threshold=10)
    carved = hull.occupancy & ~res.occupancy
    assert not carved.any() or sdf[carved].min() > -vs
    assert res.occupancy[sdf < -vs].all()
    assert sdf[res.occupancy].max() < vs                       # within a voxel of the surface
    truth = sdf <= 0
    assert (res.occupancy ^ truth).sum() <= (hull.occupancy ^ truth).sum()


def test_uniform_object_is_kept():
    cams = orbit_cameras(8, radius=3.0, width=160, height=120, elevation=0.4)
    views = [_render(c, spheres=[((0, 0, 0), 0.5)], seed=i) for i, c in enumerate(cams)]
    imgs = [np.where(s[..., None], np.float32(150), np.float32(10)) * np.ones(3, np.float32) for _, s in views]
    hull = visual_hull(cams, [s for _, s in views], resolution=32)
    res = space_carve(cams, imgs, hull, threshold=10)
    assert res.carved <= 0.01 * hull.occupancy.sum()


# ---------------------------------------------------------------- the kernel against a naive reference

def _ref_sweep(occ, origin, h, axis, direction, cams, imgs, thresh, spread_weight, min_views):
    """The documented rules of one sweep, written plainly (loops, lists, np.mean / np.std)."""
    n = occ.shape
    marks = [np.zeros((c.height, c.width), bool) for c in cams]
    carved = 0

    def surface(i, j, k):
        if min(i, j, k) == 0 or i == n[0] - 1 or j == n[1] - 1 or k == n[2] - 1:
            return True
        return not all(occ[i + a, j + b, k + c] for a, b, c in
                       ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)))

    def disc(cam, uv, r):
        ui, vi = math.floor(uv[0] + 0.5), math.floor(uv[1] + 0.5)
        rows = range(max(0, vi - math.ceil(r) - 1), min(cam.height, vi + math.ceil(r) + 2))
        cols = range(max(0, ui - math.ceil(r) - 1), min(cam.width, ui + math.ceil(r) + 2))
        return [(a, b) for a in rows for b in cols
                if (a - uv[1]) ** 2 + (b - uv[0]) ** 2 <= r * r or (a == vi and b == ui)]

    order = range(n[axis]) if direction > 0 else range(n[axis] - 1, -1, -1)
    for p in order:
        plane = [tuple(ix) for ix in np.argwhere(np.ones(n, bool)) if ix[axis] == p]
        for ijk in plane:
            if not occ[ijk] or not surface(*ijk):
                continue
            X = origin + np.array(ijk) * h
            means, spreads = [], []
            for v, cam in enumerate(cams):
                C = cam.center
                if (X[axis] - C[axis]) * direction < 0.5 * np.linalg.norm(X - C) or X[axis] == C[axis]:
                    continue
                uv, z = cam.project(X[None])
                uv, z = uv[0], z[0]
                if z <= 1e-12 or not (-0.5 <= uv[0] < cam.width - 0.5 and -0.5 <= uv[1] < cam.height - 0.5):
                    continue
                pix = disc(cam, uv, 0.5 * h * max(cam.K[0, 0], cam.K[1, 1]) / z)
                free = [imgs[v][a, b] for a, b in pix if not marks[v][a, b]]
                if not free or 2 * len(free) < len(pix):
                    continue
                free = np.array(free, np.float64)
                means.append(free.mean(0))
                spreads.append(np.sqrt(np.mean(free.var(0))))
            if len(means) < min_views:
                continue
            means = np.array(means)
            keep = np.ones(len(means), bool)
            if len(means) >= 3:
                keep[np.argmax(((means - means.mean(0)) ** 2).sum(1))] = False
            sigma = np.sqrt(np.mean(means[keep].var(0)))
            if sigma > thresh + spread_weight * np.mean(np.array(spreads)[keep]):
                occ[ijk] = False
                carved += 1
        for ijk in plane:
            if not occ[ijk] or not surface(*ijk):
                continue
            X = origin + np.array(ijk) * h
            for v, cam in enumerate(cams):
                uv, z = cam.project(X[None])
                if z[0] <= 1e-12:
                    continue
                for a, b in disc(cam, uv[0], 0.8660254 * h * max(cam.K[0, 0], cam.K[1, 1]) / z[0]):
                    marks[v][a, b] = True
    return carved


def test_sweep_kernel_matches_reference():
    from stereo.fusion import _hull_nb as K

    rng = np.random.default_rng(7)
    cams = orbit_cameras(5, radius=2.0, width=24, height=18, elevation=0.5, focal=40.0)
    imgs = [rng.uniform(0, 255, (18, 24, 3)).astype(np.float32) for _ in cams]
    # smooth the colours a little so that some voxels pass and some fail
    imgs = [(0.5 * im + 0.5 * im.mean(axis=(0, 1))).astype(np.float32) for im in imgs]
    occ0 = rng.uniform(size=(6, 5, 7)) < 0.8
    origin = np.array([-0.25, -0.2, -0.3])
    h = 0.09
    stack = np.stack(imgs)
    sizes = np.array([[c.height, c.width] for c in cams], np.int64)
    centers = np.stack([c.center for c in cams])
    total = 0
    for axis in range(3):
        for direction in (1, -1):
            a = occ0.copy()
            marks = np.zeros((len(cams), 18, 24), np.uint8)
            n = K.carve_sweep(a, origin, h, axis, direction, _cam_rows(cams), centers, stack, sizes, 25.0, 0.5, 2,
                              marks)
            b = occ0.copy()
            m = _ref_sweep(b, origin, h, axis, direction, cams, imgs, 25.0, 0.5, 2)
            assert n == m
            np.testing.assert_array_equal(a, b)
            total += n
            kept = a.sum()
    assert 0 < total and kept > 0


def test_space_carve_bad_inputs():
    cams = orbit_cameras(4, radius=3.0, width=40, height=30, elevation=0.4)
    sil = [np.isfinite(scene_depth(c, spheres=[((0, 0, 0), 0.5)])) for c in cams]
    imgs = [np.where(s[..., None], 100.0, 0.0).astype(np.float32) * np.ones(3, np.float32) for s in sil]
    hull = visual_hull(cams, sil, resolution=12)
    with pytest.raises(InputError, match="same count"):
        space_carve(cams, imgs[:3], hull)
    with pytest.raises(InputError, match="spread_weight"):
        space_carve(cams, imgs, hull, spread_weight=-1)
    with pytest.raises(InputError, match="size"):
        space_carve(cams, [im[:, :-1] for im in imgs], hull)
    with pytest.raises(InputError, match="HullResult"):
        space_carve(cams, imgs, hull.occupancy)
    # a bare grid with origin and voxel size works the same as the HullResult
    a = space_carve(cams, imgs, hull.occupancy, origin=hull.origin, voxel_size=hull.voxel_size)
    b = space_carve(cams, imgs, hull)
    np.testing.assert_array_equal(a.occupancy, b.occupancy)


def test_space_carve_options_and_timings():
    cams = orbit_cameras(4, radius=3.0, width=40, height=30, elevation=0.4)
    sil = [np.isfinite(scene_depth(c, spheres=[((0, 0, 0), 0.5)])) for c in cams]
    imgs = [np.where(s[..., None], 100.0, 0.0).astype(np.float32) * np.ones(3, np.float32) for s in sil]
    hull = visual_hull(cams, sil, resolution=12)
    res = space_carve(cams, imgs, hull, threshold=7, min_views=3, max_passes=2)
    assert res.options == dict(threshold=7.0, spread_weight=1.0, min_views=3, max_passes=2, start="hull")
    assert 1 <= res.passes <= 2
    grid = space_carve(cams, imgs, hull.occupancy, origin=hull.origin, voxel_size=hull.voxel_size)
    assert grid.options["start"] == "grid"
    for t in (res.timings, grid.timings):
        assert set(t) == {"prepare", "carve", "mesh", "total"} and all(v >= 0 for v in t.values())
        assert t["total"] >= t["prepare"] + t["carve"] + t["mesh"] - 1e-6
    assert not any(k.endswith("_seconds") for k in vars(res))
