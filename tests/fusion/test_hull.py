"""Visual hull: containment, shrinking with views, coarse-to-fine exactness, the temple; space carving."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.fusion.hull import (_cam_rows, _distance_maps, silhouette_iou, silhouettes_from_threshold,
                                visual_hull)
from stereo.fusion.synthetic import orbit_cameras, sphere_depth

C0 = np.array([0.05, -0.03, 0.02])
R0 = 0.5


def _views(n, elevation=0.4):
    cams = orbit_cameras(n, radius=2.5, width=96, height=72, elevation=elevation)
    return cams, [np.isfinite(sphere_depth(c, C0, R0)) for c in cams]


def test_hull_contains_the_object_and_shrinks_with_views():
    vols = []
    for n in (3, 6, 12):
        cams, sil = _views(n)
        h = visual_hull(cams, sil, resolution=48)
        pts = h.origin + np.argwhere(np.ones(h.values.shape, bool)) * h.voxel_size
        dist = np.linalg.norm(pts - C0, axis=1) - R0
        inside = h.values.reshape(-1) >= 0
        assert inside[dist < -0.5 * h.voxel_size].all()                     # contains the sphere
        assert (np.linalg.norm(h.mesh.vertices - C0, axis=1) - R0).min() > -0.6 * h.voxel_size
        assert silhouette_iou(h.mesh, cams, sil).min() > 0.98
        vols.append(h.volume())
    true = 4 / 3 * np.pi * R0 ** 3
    assert vols[0] > vols[1] > vols[2] > 0.97 * true
    assert vols[2] < 1.1 * true


def test_coarse_to_fine_equals_brute_force():
    from stereo.fusion import _hull_nb as K

    cams, sil = _views(5)
    h = visual_hull(cams, sil, resolution=24)
    sd, sizes = _distance_maps(sil)
    pts = h.origin + np.argwhere(np.ones(h.values.shape, bool)) * h.voxel_size
    full = np.empty(len(pts))
    K.evaluate_points(np.ascontiguousarray(pts), _cam_rows(cams), sd, sizes, full)
    np.testing.assert_array_equal(full.reshape(h.values.shape) >= 0, h.values >= 0)
    assert h.n_evaluated < 0.5 * h.values.size  # only the boundary cells were evaluated exactly


def test_silhouettes_from_threshold():
    img = np.zeros((40, 50, 3), np.float32)
    img[10:30, 10:40] = (200, 150, 60)      # a yellow object
    img[15:17, 20:22] = 5                   # a small dark spot on it: filled
    img[:, 45:] = (40, 40, 40)              # a grey backdrop: bright, colourless
    img[2, 2] = 255                         # a speck: removed
    luma = silhouettes_from_threshold([img], 30, min_area=8)[0]
    assert luma[20, 20] and luma[16, 21] and not luma[2, 2] and luma[20, 47]
    chroma = silhouettes_from_threshold([img], 25, channel="chroma", min_area=8)[0]
    assert chroma[20, 20] and not chroma[20, 47]
    with pytest.raises(InputError, match="channel"):
        silhouettes_from_threshold([img], 25, channel="hue")


def test_hull_bad_inputs():
    cams, sil = _views(4)
    with pytest.raises(InputError, match="same count.*4 cameras and 3"):
        visual_hull(cams, sil[:3])
    with pytest.raises(InputError, match="empty"):
        visual_hull(cams, [np.zeros_like(s) for s in sil])
    with pytest.raises(InputError, match="size"):
        visual_hull(cams, [s[:, :-1] for s in sil])
    # silhouettes that do not agree on any 3D region
    shifted = [np.zeros_like(s) for s in sil]
    shifted[0][:5, :5] = True
    shifted[1][-5:, -5:] = True
    with pytest.raises(InputError, match="empty"):
        visual_hull(cams[:2], shifted[:2], bbox=((-1, -1, -1), (1, 1, 1)))


def test_space_carve_stays_inside_the_hull():
    from stereo.fusion.carve import space_carve

    cams, sil = _views(6)
    h = visual_hull(cams, sil, resolution=24)
    imgs = [np.where(s[..., None], 128.0, 0.0).astype(np.float32) * np.ones(3) for s in sil]
    res = space_carve(cams, imgs, h, threshold=10)
    assert not (res.occupancy & ~h.occupancy).any()
    # a uniformly coloured object is photo-consistent everywhere: only hull voxels on the outline whose
    # nearest pixel is background may go
    assert res.carved <= 0.01 * h.occupancy.sum()


def test_temple_sparse_ring(shared_data):
    root = shared_data / "middlebury_mview" / "templeSparseRing"
    if not root.is_dir():
        pytest.skip("templeSparseRing not present")
    from stereo.io.cameras import read_cameras
    from stereo.io.images import read_image

    cams = read_cameras(root / "templeSR_par.txt")
    names = list(cams)
    imgs = [read_image(root / n) for n in names]
    sil = silhouettes_from_threshold(imgs, 25, channel="chroma", min_luma=10)
    h = visual_hull([cams[n] for n in names], sil, resolution=128)
    iou = silhouette_iou(h.mesh, [cams[n] for n in names], sil)
    assert iou.min() >= 0.95, iou
    lo, hi = h.mesh.bbox()
    bb_lo = np.array([-0.073568, 0.021728, -0.012445])
    bb_hi = np.array([0.028855, 0.181892, 0.062736])
    tol = 2 * h.voxel_size
    assert (lo <= bb_lo + tol).all() and (hi >= bb_hi - tol).all()   # contains the tight box
    assert (lo >= bb_lo - 0.15 * (bb_hi - bb_lo)).all() and (hi <= bb_hi + 0.15 * (bb_hi - bb_lo)).all()


def test_hull_result_options_and_timings():
    cams, sil = _views(4)
    est = visual_hull(cams, sil, resolution=16)
    assert est.options["bbox_source"] == "estimated" and est.options["resolution"] == 16
    assert est.options["voxel_size"] == est.voxel_size
    lo, hi = est.options["bbox"]
    np.testing.assert_allclose(lo, est.origin)                 # the box the grid was built in
    assert (np.asarray(hi) <= est.bbox[1] + 1e-9).all()
    given = visual_hull(cams, sil, resolution=16, bbox=(lo, hi))
    assert given.options["bbox_source"] == "given" and given.timings["bbox"] == 0.0
    np.testing.assert_array_equal(given.values, est.values)    # the resolved box reproduces the hull
    for t in (est.timings, given.timings):
        assert set(t) == {"silhouettes", "bbox", "carve", "mesh", "total"}
        assert all(v >= 0 for v in t.values())
        assert t["total"] >= t["silhouettes"] + t["bbox"] + t["carve"] + t["mesh"] - 1e-6
    assert not any(k.endswith("_seconds") for k in vars(est))
