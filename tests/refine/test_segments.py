"""stereo.refine.segments: RANSAC planes per colour segment, against a NumPy reference and known planes."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.refine import segment_labels, segment_planes

M64 = (1 << 64) - 1


def _mix(z):
    z &= M64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M64
    return z ^ (z >> 31)


def _fit_ref(xs, ys, ds, seg, seed, iterations, threshold, min_inliers, min_valid, n_invalid):
    """Slow reference of one segment's fit: the same hashed triples, np.linalg for the algebra."""
    nv = len(ds)
    if nv < min_valid or n_invalid == 0:
        return None
    key = _mix(seed * 0x9E3779B97F4A7C15 + seg)
    best, bp = -1, None
    for t in range(iterations):
        h = _mix(key + t * 0xD1B54A32D192ED03)
        j = [h % nv, (h >> 21) % nv, (h >> 42) % nv]
        A = np.stack([xs[j], ys[j], np.ones(3)], 1)
        if abs(np.linalg.det(A)) < 1e-6:
            continue
        p = np.linalg.solve(A, ds[j])
        n = int(np.sum(np.abs(xs * p[0] + ys * p[1] + p[2] - ds) <= threshold))
        if n > best:
            best, bp = n, p
    if bp is None:
        return None
    inl = np.abs(xs * bp[0] + ys * bp[1] + bp[2] - ds) <= threshold
    A = np.stack([xs[inl], ys[inl], np.ones(inl.sum())], 1)
    p = np.linalg.lstsq(A, ds[inl], rcond=None)[0]
    ok = np.sum(np.abs(xs * p[0] + ys * p[1] + p[2] - ds) <= threshold) >= min_inliers * nv
    return p, bool(ok)


def _scene(seed=0, h=60, w=80):
    """Two colour regions (left: dark, right: bright, split at a slanted line), each one plane of disparity,
    with noise, 20 % gross outliers and a large invalid hole in each region."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
    split = cols > 35 + 0.2 * rows
    img = np.where(split[..., None], np.array([200.0, 180.0, 40.0]), np.array([30.0, 60.0, 150.0]))
    img = img + rng.normal(0, 1.0, img.shape)
    truth = np.where(split, 0.05 * cols - 0.03 * rows + 20.0, -0.02 * cols + 0.04 * rows + 8.0)
    disp = truth + rng.normal(0, 0.1, truth.shape)
    out = rng.random(truth.shape) < 0.2
    disp[out] = rng.uniform(0, 40, out.sum())
    hole = ((rows - 30) ** 2 + (cols - 15) ** 2 < 81) | ((rows - 20) ** 2 + (cols - 65) ** 2 < 64)
    disp[hole] = np.nan
    return img.astype(np.float32), disp.astype(np.float32), truth, hole


def test_planes_recovered_in_holes():
    img, disp, truth, hole = _scene()
    vals, abc = segment_planes(disp, img)
    assert np.isfinite(vals[hole]).all()
    assert np.abs(vals[hole] - truth[hole]).max() < 0.1
    assert np.isnan(vals[~hole]).all() and np.isnan(abc[~hole]).all()
    rows, cols = np.nonzero(hole)
    pred = abc[rows, cols, 0] * cols + abc[rows, cols, 1] * rows + abc[rows, cols, 2]
    np.testing.assert_allclose(pred, vals[hole], atol=1e-3)


def test_against_reference():
    img, disp, truth, hole = _scene(seed=3, h=40, w=50)
    labels = (np.arange(40 * 50).reshape(40, 50) // 200).astype(np.int64)  # ten stripes of 4 rows
    vals, abc = segment_planes(disp, img, labels=labels, iterations=50, seed=7, threshold=1.0)
    accepted = 0
    for s in range(labels.max() + 1):
        m = labels == s
        r, c = np.nonzero(m & np.isfinite(disp))
        ref = _fit_ref(c.astype(float), r.astype(float), disp[r, c].astype(float), s, 7, 50, 1.0, 0.5, 20,
                       int((m & np.isnan(disp)).sum()))
        got = m & np.isnan(disp)
        if ref is None or not ref[1]:
            assert np.isnan(vals[got]).all()
            continue
        p = ref[0]
        rr, cc = np.nonzero(got)
        np.testing.assert_allclose(vals[got], p[0] * cc + p[1] * rr + p[2], atol=1e-3)
        accepted += 1
    assert 0 < accepted < labels.max() + 1  # both outcomes are compared


def test_rejects_segments_without_a_plane():
    rng = np.random.default_rng(1)
    img = np.full((40, 40), 100.0, np.float32)
    disp = rng.uniform(0, 50, (40, 40)).astype(np.float32)
    disp[10:20, 10:20] = np.nan
    vals, _ = segment_planes(disp, img)
    assert np.isnan(vals).all()  # no plane explains half of uniform noise within 1 px


def test_threads_and_runs_agree():
    import numba

    img, disp, _, _ = _scene(seed=5)
    n0 = numba.get_num_threads()
    try:
        res = []
        for k in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(k)
            res.append(segment_planes(disp, img)[0])
    finally:
        numba.set_num_threads(n0)
    np.testing.assert_array_equal(res[0], res[1])
    np.testing.assert_array_equal(res[0], segment_planes(disp, img)[0])


def test_large_maps_fit_on_a_subsample():
    # 1.2 MP: segmented at half size, planes fitted on every second row and column, evaluated everywhere
    img, disp, truth, hole = _scene(seed=4, h=1200, w=1000)
    vals, abc = segment_planes(disp, img, planes=False)
    assert abc is None
    assert np.isfinite(vals[hole]).all() and np.isnan(vals[~hole]).all()
    assert np.abs(vals[hole] - truth[hole]).max() < 0.1


def test_large_images_are_segmented_reduced():
    img = np.zeros((1200, 1000, 3), np.float32)
    img[:, 500:] = 200.0
    lab = segment_labels(img)
    assert lab.shape == (1200, 1000)
    assert len(np.unique(lab[:, :490])) == 1 and len(np.unique(lab[:, 510:])) == 1
    assert lab[0, 0] != lab[0, -1]


@pytest.mark.parametrize("kw, msg", [(dict(threshold=0), "threshold"), (dict(min_inliers=1.5), "min_inliers"),
                                     (dict(min_valid=2), "min_valid"), (dict(iterations=0), "iterations"),
                                     (dict(seed=-1), "seed")])
def test_bad_arguments(kw, msg):
    img, disp, _, _ = _scene()
    with pytest.raises(InputError, match=msg):
        segment_planes(disp, img, **kw)


def test_bad_shapes():
    img, disp, _, _ = _scene()
    with pytest.raises(InputError, match="image is"):
        segment_planes(disp, img[:-1])
    with pytest.raises(InputError, match="labels"):
        segment_planes(disp, img, labels=np.zeros((3, 3), np.int64))
