"""stereo.refine.filters: NaN-aware median and guided weighted median against slow references."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.refine import median_filter, weighted_median


def _median_ref(d, size, fill_invalid):
    r = size // 2
    pad = np.pad(d, r, constant_values=np.nan)
    out = np.empty_like(d)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows
        for y in range(d.shape[0]):
            for x in range(d.shape[1]):
                out[y, x] = np.nanmedian(pad[y:y + size, x:x + size])
    if not fill_invalid:
        out[np.isnan(d)] = np.nan
    return out


@pytest.mark.parametrize("size", [1, 3, 5, 7])  # 3 and 5 take the OpenCV path, 7 the kernel only
@pytest.mark.parametrize("fill_invalid", [False, True])
def test_median_matches_nanmedian(rng, size, fill_invalid):
    d = rng.random((9, 12)).astype(np.float32) * 20
    d[rng.random(d.shape) < 0.35] = np.nan
    d[6:9, 0:4] = np.nan  # a 3x4 hole: its inner pixels have no valid 3x3 neighbour
    got = median_filter(d, size=size, fill_invalid=fill_invalid)
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, _median_ref(d, size, fill_invalid), rtol=1e-6, equal_nan=True)


@pytest.mark.parametrize("shape", [(3, 4), (5, 9), (1, 7)])
def test_median_on_maps_smaller_than_the_window(rng, shape):
    d = rng.random(shape).astype(np.float32)
    d[rng.random(shape) < 0.3] = np.nan
    for size in (3, 5):
        np.testing.assert_allclose(median_filter(d, size=size, fill_invalid=True), _median_ref(d, size, True),
                                   rtol=1e-6, equal_nan=True)


def test_median_removes_an_outlier_and_keeps_an_edge():
    d = np.full((7, 8), 5.0, np.float32)
    d[:, 4:] = 20.0
    d[3, 1] = 90.0
    got = median_filter(d, size=3)
    assert got[3, 1] == 5.0
    np.testing.assert_array_equal(got[:, 4:], d[:, 4:])
    np.testing.assert_array_equal(got[:, :4][d[:, :4] == 5.0], 5.0)


def _wmf_ref(d, g, r, sigma, fill_invalid):
    h, w = d.shape
    out = np.full((h, w), np.nan, np.float32)
    for y in range(h):
        for x in range(w):
            if np.isnan(d[y, x]) and not fill_invalid:
                continue
            ys, xs = slice(max(0, y - r), y + r + 1), slice(max(0, x - r), x + r + 1)
            v = d[ys, xs].ravel()
            wt = np.exp(-(g[ys, xs].ravel().astype(float) - float(g[y, x])) ** 2 / (2 * sigma**2))
            ok = ~np.isnan(v)
            if not ok.any():
                continue
            v, wt = v[ok], wt[ok]
            order = np.argsort(v, kind="stable")
            cw = np.cumsum(wt[order])
            out[y, x] = v[order][np.searchsorted(cw, cw[-1] / 2)]
    return out


@pytest.mark.parametrize("fill_invalid", [False, True])
@pytest.mark.parametrize("with_nan", [False, True])
def test_weighted_median_matches_reference_with_gray_guide(rng, with_nan, fill_invalid):
    g = rng.integers(0, 256, (16, 21)).astype(np.float32)
    d = rng.integers(0, 9, g.shape).astype(np.float32) * 1.5
    if with_nan:
        d[rng.random(d.shape) < 0.2] = np.nan
        d[10:16, 0:6] = np.nan  # inner pixels see no valid pixel with radius 1
    got = weighted_median(d, g, radius=1, sigma=20.0, fill_invalid=fill_invalid)
    ref = _wmf_ref(d, g, 1, 20.0, fill_invalid)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(ref))
    np.testing.assert_array_equal(got, ref)


def test_weighted_median_follows_the_guide_edge(rng):
    h, w = 20, 24
    g = np.zeros((h, w, 3), np.float32)
    g[:, 12:] = 200.0  # colour edge at column 12
    d = np.where(np.arange(w) < 12, 4.0, 16.0).astype(np.float32)[None].repeat(h, 0)
    noisy = d.copy()
    noisy[rng.random(d.shape) < 0.1] = 30.0  # outliers
    got = weighted_median(noisy, g, radius=3)
    assert np.mean(got == d) > 0.98


def test_weighted_median_bad_input():
    d = np.ones((5, 6), np.float32)
    with pytest.raises(InputError):
        weighted_median(d, np.ones((5, 7)))
    with pytest.raises(InputError):
        weighted_median(d, np.ones((5, 6)), radius=0)
    with pytest.raises(InputError):
        weighted_median(d, np.ones((5, 6)), sigma=0)
    with pytest.raises(InputError):
        weighted_median(d, np.ones((5, 6)), weight="gauss")
    with pytest.raises(InputError):
        weighted_median(d[0], np.ones((5, 6)))


@pytest.mark.parametrize("kwargs,arr", [
    ({"size": 2}, np.ones((3, 3))),
    ({"size": -1}, np.ones((3, 3))),
    ({}, np.ones((3, 3, 2))),
    ({}, np.array([[1.0, np.inf]])),
])
def test_median_bad_input(kwargs, arr):
    with pytest.raises(InputError):
        median_filter(arr, **kwargs)


def test_weighted_median_with_colour_guide_is_repeatable(rng):
    # OpenCV clusters a colour guide's colours with its random generator; the filter reseeds it
    d = rng.uniform(0, 40, (60, 80)).astype(np.float32)
    d[rng.random(d.shape) < 0.1] = np.nan
    guide = rng.integers(0, 256, (60, 80, 3)).astype(np.float32)
    first = weighted_median(d, guide)
    for _ in range(3):
        np.testing.assert_array_equal(weighted_median(d, guide), first)
