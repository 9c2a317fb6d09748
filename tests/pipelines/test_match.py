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


@pytest.mark.parametrize("kw, msg", [(dict(window=4), "census window sizes must be odd"),
                                     (dict(cost="zncc", window=(3, 6)), "window sizes must be odd"),
                                     (dict(cost="bt", window=3), "pixel cost")])
def test_windows_are_checked_by_the_plan_before_any_image_work(kw, msg):
    from stereo.pipelines.match import plan_match

    tiny = np.zeros((2, 2), np.float32)  # the window's fit in the image is the builder's check, not this one
    with pytest.raises(InputError, match=msg):
        plan_match(tiny, tiny, **kw)
    assert plan_match(tiny, tiny, cost="zncc", window=(3, 5)).options["window"] == (3, 5)


def test_ad_census_options_with_another_cost_are_refused():
    left = np.random.default_rng(0).uniform(0, 255, (20, 30)).astype(np.float32)
    for kw in (dict(max_cost=31), dict(lambda_ad=10.0)):
        with pytest.raises(InputError, match="ad-census cost only"):
            stereo.match(left, left, ndisp=8, cost="census", **kw)
    # the presets' own settings do not get in the way of another cost
    assert stereo.match(left, left, ndisp=8, cost="census").disparity.shape == (20, 30)


def test_dp_runs_the_left_right_check(planes_scene):
    """dp with the left-right check: the right view's DP on the mirrored volume agrees with the left one
    on the visible surfaces and removes pixels; the options say what ran."""
    left, right, gt = planes_scene
    on = stereo.match(left, right, ndisp=32, cost="census", window=5, optimizer="dp", lr_check=True,
                      speckle_size=0, median=0)
    off = stereo.match(left, right, ndisp=32, cost="census", window=5, optimizer="dp", lr_check=False,
                       speckle_size=0, median=0)
    assert on.options["lr_check"] is True and off.options["lr_check"] is False
    kept = np.isfinite(on.disparity)
    assert kept.sum() < np.isfinite(off.disparity).sum()  # the check removed some pixels
    assert kept.mean() > 0.8
    np.testing.assert_array_equal(on.disparity[kept], off.disparity[kept])  # and changed none
    assert _interior_bad1(on.disparity, gt) < 5.0


def test_mirrored_right_volume_against_a_loop(rng):
    from stereo.pipelines.match import _mirrored_right_volume

    C = rng.integers(0, 50, (3, 9, 4)).astype(np.uint8)
    md = 2
    M = _mirrored_right_volume(C, md)
    H, W, D = C.shape
    for y in range(H):
        for x in range(W):
            for k in range(D):
                xl = (W - 1 - x) + md + k  # the left pixel of right pixel W - 1 - x at label k
                assert M[y, x, k] == (C[y, xl, k] if xl < W else C.max())


def test_refine_steps_run_on_any_map(planes_scene):
    """refine_disparity is match's refinement, callable on its own: the same bits as inside match."""
    from stereo.pipelines.match import refine_disparity

    left, right, _ = planes_scene
    raw = stereo.match(left, right, ndisp=32, preset="default", lr_check=False, speckle_size=0, median=0)
    full = stereo.match(left, right, ndisp=32, preset="default", lr_check=False, fill=True)
    got = refine_disparity(raw.disparity, left=left, speckle_size=100, median=3, fill=True)
    np.testing.assert_array_equal(got, full.disparity)


def test_progress_reports_every_step(planes_scene):
    left, right, _ = planes_scene
    seen = []
    stereo.match(left, right, preset="fast", progress=lambda *a: seen.append(a))
    assert seen == [(0, 4, "range"), (1, 4, "cost"), (2, 4, "optimize"), (3, 4, "refine"), (4, 4, "done")]


def test_options_tell_the_truth(planes_scene):
    left, right, _ = planes_scene
    res = stereo.match(left, right, ndisp=32, cost="census")
    o = res.options
    assert o["window"] == (7, 9) and o["lambda_ad"] is None and o["max_cost"] is None  # census ignores them
    assert set(res.timings) == {"cost", "optimize", "refine", "total"}
    with pytest.raises(InputError, match="uniqueness"):
        stereo.match(left, right, ndisp=32, uniqueness=150)
    with pytest.raises(InputError, match="p1 must be an integer"):
        stereo.match(left, right, ndisp=32, p1=2.5)


def test_every_method_is_a_cli_choice():
    import click

    from cli.match import match as cmd
    from stereo.costs import COSTS
    from stereo.pipelines.match import METHODS, PRESETS

    choices = {p.name: p.type.choices for p in cmd.params if isinstance(p.type, click.Choice)}
    assert list(choices["optimizer"]) == list(METHODS)
    assert list(choices["cost"]) == list(COSTS) and list(choices["preset"]) == list(PRESETS)
