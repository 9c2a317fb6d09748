"""Confidence measures and the sparsification AUC against direct NumPy definitions."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.refine.confidence import confidence_maps, cost_measures, sparsification


def test_cost_measures_reference(rng):
    vol = rng.integers(0, 50, (6, 7, 9)).astype(np.float32)
    lab = vol.argmin(axis=2)
    lab[0, 0] = -1
    m = cost_measures(vol, lab)
    for y in range(6):
        for x in range(7):
            k = lab[y, x]
            if k < 0:
                assert np.isnan(m[y, x]).all()
                continue
            c = vol[y, x]
            assert m[y, x, 0] == c[k]
            assert m[y, x, 1] == min(c[j] for j in range(9) if abs(j - k) > 1)
            if 0 < k < 8:
                assert m[y, x, 2] == c[k - 1] + c[k + 1] - 2 * c[k]
            else:
                assert np.isnan(m[y, x, 2])


def test_sgm_measures_match_materialised_volume(rng):
    from stereo.optimize import sgm, sgm_disparities, wta

    vol = rng.integers(0, 31, (20, 30, 16)).astype(np.uint8)
    meas = np.empty((20, 30, 3), np.float32)
    sgm_disparities(vol, paths=4, uniqueness=0.0, subpixel=None, right=True, measures_out=meas)
    S = sgm(vol, paths=4)
    ref = cost_measures(S, wta(S))
    np.testing.assert_array_equal(meas, ref)


def test_confidence_range_and_nan(rng):
    d = rng.uniform(0, 10, (8, 9)).astype(np.float32)
    d[2, 3] = np.nan
    meas = np.stack([rng.uniform(0, 10, (8, 9)), rng.uniform(10, 30, (8, 9)), rng.uniform(0, 5, (8, 9))],
                    -1).astype(np.float32)
    maps = confidence_maps(d, measures=meas, disparity_right=d)
    for k, m in maps.items():
        assert np.isnan(m[2, 3])
        v = m[np.isfinite(d)]
        assert np.isfinite(v).all() and v.min() >= 0 and v.max() <= 1, k


def test_sparsification_extremes():
    err = np.array([0.1, 5.0, 0.2, 3.0, 0.0, 0.3, 9.0, 0.4])
    good_first = np.where(err > 2, 0.0, 1.0) + 0.01 * np.arange(8)
    s = sparsification(good_first, err, threshold=2.0, points=4)
    e = 3 / 8
    assert s["random"] == pytest.approx(e)
    # the ideal order: mean over prefixes k = 1..8 of bad(k) / k
    bad = np.sort(err > 2).astype(float)
    ref = np.mean(np.cumsum(bad) / np.arange(1, 9))
    assert s["auc"] == pytest.approx(ref)
    const = sparsification(np.ones(8), err, threshold=2.0)
    assert const["auc"] == pytest.approx(e)  # ties count in expectation: a flat curve
    assert s["optimal"] == pytest.approx(e + (1 - e) * np.log(1 - e))
