"""The match() pipeline on synthetic pairs with known disparity."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage as ndi

import stereo
from stereo.errors import InputError


def _interior_bad1(pred, gt, margin=12, jump_margin=4):
    """bad-1 (%) away from the image borders and from disparity jumps (by ``jump_margin`` pixels)."""
    h, w = gt.shape
    jump = (np.abs(np.diff(gt, axis=1, prepend=gt[:, :1])) > 1.5) | (np.abs(np.diff(gt, axis=0, prepend=gt[:1])) > 1.5)
    jumps = ndi.binary_dilation(jump, iterations=jump_margin)
    m = np.zeros_like(gt, bool)
    m[margin:h - margin, 24 + margin:w - margin] = True  # left border: no match for d up to ~20
    m &= ~jumps
    err = np.abs(pred - gt)
    bad = ~np.isfinite(pred) | (err > 1.0)
    return 100.0 * bad[m].mean()


# the local preset aggregates over a 19x19 guided-filter window: random dots give its guide no edge at the
# object boundary, so it fattens foregrounds by up to its radius there
@pytest.mark.parametrize("preset,jump_margin", [("fast", 4), ("default", 4), ("quality", 4), ("local", 10)])
def test_presets_recover_planes(planes_scene, preset, jump_margin):
    left, right, gt = planes_scene
    res = stereo.match(left, right, ndisp=32, preset=preset, fill=True)
    assert res.disparity.shape == gt.shape and res.disparity.dtype == np.float32
    assert np.isfinite(res.disparity).all()  # fill makes it dense
    assert _interior_bad1(res.disparity, gt, jump_margin=jump_margin) < 2.0


@pytest.mark.parametrize("cost,optimizer,window", [("zncc", "wta", 5), ("sad", "sgm", 5), ("census", "dp", 5),
                                                   ("bt", "sgm", None), ("ad-census", "dp", None)])
def test_any_cost_with_any_optimizer(planes_scene, cost, optimizer, window):
    left, right, gt = planes_scene
    res = stereo.match(left, right, ndisp=32, cost=cost, optimizer=optimizer, window=window, fill=True)
    assert _interior_bad1(res.disparity, gt) < 5.0


def test_min_disp_shifts_the_search(planes_scene):
    left, right, gt = planes_scene
    res = stereo.match(left, right, min_disp=4, ndisp=20, preset="fast")
    valid = np.isfinite(res.disparity)
    assert res.disparity[valid].min() >= 4 - 0.5
    assert _interior_bad1(np.where(valid, res.disparity, np.nan), gt) < 20  # invalid counted as bad


def test_subpixel_slanted_plane_accuracy(planes_scene):
    left, right, gt = planes_scene
    res = stereo.match(left, right, ndisp=32, preset="default")
    sub = stereo.match(left, right, ndisp=32, preset="default", subpixel=False)
    m = np.zeros(gt.shape, bool)
    m[30:66, 50:90] = True  # inside the slanted plane
    e_sub = np.nanmean(np.abs(res.disparity - gt)[m])
    e_int = np.nanmean(np.abs(sub.disparity - gt)[m])
    assert e_sub < e_int


def test_estimated_range_covers_the_truth(planes_scene):
    left, right, gt = planes_scene
    res = stereo.match(left, right, preset="fast")
    assert res.min_disp <= 8 and res.min_disp + res.ndisp > 20


def test_bad_ranges_are_refused(planes_scene):
    left, right, _ = planes_scene
    with pytest.raises(InputError, match="ndisp"):
        stereo.match(left, right, ndisp=0)
    with pytest.raises(InputError, match="ndisp"):
        stereo.match(left, right, ndisp=500)
    with pytest.raises(InputError, match="min_disp"):
        stereo.match(left, right, ndisp=16, min_disp=-3)
    with pytest.raises(InputError, match="preset"):
        stereo.match(left, right, ndisp=16, preset="best")
    with pytest.raises(InputError, match="same size"):
        stereo.match(left, right[:, :-1], ndisp=16)


def test_depth_needs_camera(planes_scene):
    left, right, _ = planes_scene
    res = stereo.match(left, right, ndisp=32, preset="fast")
    with pytest.raises(InputError, match="focal"):
        res.depth()
    z = res.depth(focal=100.0, baseline=10.0)
    ok = np.isfinite(res.disparity) & (res.disparity > 0)
    np.testing.assert_allclose(z[ok], 1000.0 / res.disparity[ok], rtol=1e-5)


def test_memory_estimate_refuses_before_allocating(planes_scene, monkeypatch):
    import stereo._validate as v

    left, right, _ = planes_scene
    monkeypatch.setattr(v, "available_memory", lambda: 1 << 20)
    with pytest.raises(InputError, match=r"iB.*--max-memory"):  # not even the smallest tiles fit
        stereo.match(left, right, ndisp=64)
    with pytest.raises(InputError, match=r"GiB of memory"):  # never tiled: the one-piece estimate
        stereo.match(left, right, ndisp=64, tile=False)


@pytest.mark.parametrize("kw", [dict(max_cost=0), dict(max_cost=300), dict(lambda_ad=0.0), dict(lambda_ad=-1.0)])
def test_bad_ad_census_options_are_refused(kw):
    left = np.random.default_rng(0).uniform(0, 255, (20, 30)).astype(np.float32)
    with pytest.raises(InputError, match=next(iter(kw))):
        stereo.match(left, left, ndisp=8, **kw)


def test_ad_census_options_with_another_cost_are_refused():
    left = np.random.default_rng(0).uniform(0, 255, (20, 30)).astype(np.float32)
    for kw in (dict(max_cost=31), dict(lambda_ad=10.0)):
        with pytest.raises(InputError, match="ad-census cost only"):
            stereo.match(left, left, ndisp=8, cost="census", **kw)
    # the presets' own settings do not get in the way of another cost
    assert stereo.match(left, left, ndisp=8, cost="census").disparity.shape == (20, 30)
