"""match(..., optimizer="patchmatch") / preset="patchmatch" on a synthetic scene, and its bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

import stereo
from stereo.errors import InputError
from tests.pipelines.test_match import _interior_bad1

FAST = dict(window=11, iterations=2)


def test_patchmatch_preset_recovers_planes_and_carries_the_plane_map(planes_scene):
    left, right, gt = planes_scene
    res = stereo.match(left, right, ndisp=32, preset="patchmatch", fill=True, **FAST)
    assert res.disparity.dtype == np.float32 and np.isfinite(res.disparity).all()
    assert _interior_bad1(res.disparity, gt, jump_margin=6) < 2.0
    assert res.normals.shape == gt.shape + (3,) and res.normals.dtype == np.float32
    assert np.allclose(np.linalg.norm(res.normals, axis=2), 1, atol=1e-4)
    assert res.planes.shape == gt.shape + (3,)
    a = res.planes[..., 0]
    # the slanted front plane: d grows by 6 px over 60 columns
    inner = np.zeros(gt.shape, bool)
    inner[32:64, 60:90] = True
    assert np.median(a[inner]) == pytest.approx(0.1, abs=0.02)
    assert res.options["optimizer"] == "patchmatch" and res.options["iterations"] == 2
    assert {"optimize", "refine", "total"} <= set(res.timings)


def test_patchmatch_prior_is_the_default_presets_checked_map_outside_the_left_band(planes_scene, monkeypatch):
    import stereo.planes as pm

    left, right, gt = planes_scene
    seen = {}
    run = pm.patchmatch_pair

    def spy(*args, prior=None, **kw):
        seen["prior"] = prior
        return run(*args, prior=prior, **kw)

    monkeypatch.setattr(pm, "patchmatch_pair", spy)
    res = stereo.match(left, right, ndisp=32, preset="patchmatch", **FAST)
    ref = stereo.match(left, right, ndisp=32, min_disp=res.min_disp, preset=pm.PAIR_PRIOR_PRESET).disparity
    band = res.min_disp + res.ndisp
    p = seen["prior"]
    assert p.shape == gt.shape and np.isnan(p[:, :band]).all()
    assert np.array_equal(p[:, band:], ref[:, band:], equal_nan=True) and np.isfinite(p[:, band:]).mean() > 0.8
    assert res.options["prior"] == pm.PAIR_PRIOR_PRESET and res.options["prior_weight"] == 1.0


def test_patchmatch_fill_refills_loosely_consistent_pixels_only_where_the_fill_agrees(planes_scene, monkeypatch):
    """With fill: pixels within PAIR_FILL_CHECK * lr_max_diff of the right view keep their plane's value; those
    that pass lr_max_diff but not the tighter bound end within lr_max_diff of their own value (the fill's, or
    their own where the fill lies farther); the rest are filled."""
    import stereo.planes as pm
    from stereo.refine import lr_check

    left, right, gt = planes_scene
    seen = {}
    run = pm.patchmatch_pair

    def spy(*args, **kw):
        seen["res"] = r = run(*args, **kw)
        return r

    monkeypatch.setattr(pm, "patchmatch_pair", spy)
    res = stereo.match(left, right, ndisp=32, preset="patchmatch", fill=True, median=0, **FAST)
    own, own_r = seen["res"].disparity, seen["res"].disparity_right
    lr = res.options["lr_max_diff"]
    tight = np.isfinite(lr_check(own, own_r, max_diff=lr * pm.PAIR_FILL_CHECK))
    loose = np.isfinite(lr_check(own, own_r, max_diff=lr)) & ~tight
    d = res.disparity
    assert np.isfinite(d).all() and tight.mean() > 0.8 and loose.sum() >= 10
    assert np.array_equal(d[tight], own[tight])
    assert (np.abs(d[loose] - own[loose]) <= lr + 1e-6).all()
    assert (d[loose] != own[loose]).any()  # some of them took the fill
    assert _interior_bad1(d, gt, jump_margin=6) < 2.0


def test_optimizer_patchmatch_without_fill_marks_inconsistent_pixels(planes_scene):
    left, right, gt = planes_scene
    res = stereo.match(left, right, ndisp=32, optimizer="patchmatch", cost="asw", median=0, **FAST)
    d = res.disparity
    assert np.isnan(d).any() and np.isfinite(d).mean() > 0.8
    # the plane map reproduces the disparity: d = a x + b y + c at every valid pixel
    yy, xx = np.mgrid[0:gt.shape[0], 0:gt.shape[1]]
    a, b, c = (res.planes[..., k] for k in range(3))
    ok = np.isfinite(d)
    assert np.allclose((a * xx + b * yy + c)[ok], d[ok], atol=1e-3)
    same = stereo.match(left, right, ndisp=32, optimizer="patchmatch", cost="asw", median=0, **FAST)
    assert np.array_equal(d, same.disparity, equal_nan=True)


@pytest.mark.parametrize("kw, words", [
    (dict(iterations=0), "iterations"), (dict(window=10), "window"), (dict(window=999), "window"),
    (dict(seed=2.5), "seed"), (dict(seed="a"), "seed"), (dict(cost="census"), "cost"),
    (dict(window=(5, 7)), "window"),
])
def test_patchmatch_bad_inputs(planes_scene, kw, words):
    left, right, _ = planes_scene
    with pytest.raises(InputError) as e:
        stereo.match(left, right, ndisp=32, preset="patchmatch", **kw)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_iterations_and_seed_are_refused_for_other_optimizers(planes_scene):
    left, right, _ = planes_scene
    for kw in (dict(iterations=3), dict(seed=1)):
        with pytest.raises(InputError, match="patchmatch"):
            stereo.match(left, right, ndisp=32, preset="default", **kw)


def test_patchmatch_is_a_methods_entry_with_the_common_progress_and_confidence(planes_scene):
    from stereo.pipelines.match import METHODS

    assert not METHODS["patchmatch"].needs_volume
    left, right, gt = planes_scene
    calls = []
    res = stereo.match(left, right, ndisp=32, preset="patchmatch", confidence=True,
                       progress=lambda done, total, label: calls.append((done, total, label)), **FAST)
    assert [c[0] for c in calls] == list(range(len(calls))) and calls[-1] == (calls[-1][1], calls[-1][1], "done")
    assert {"lr", "plane_cost", "combined"} <= set(res.confidence_measures)
    c, d = res.confidence, res.disparity
    assert c.shape == gt.shape and np.array_equal(np.isfinite(c), np.isfinite(d))
    assert np.nanmin(c) >= 0 and np.nanmax(c) <= 1
    err = np.abs(d - gt)
    ok = np.isfinite(d)
    hi = ok & (c >= np.nanmedian(c))
    assert err[hi].mean() < 0.9 * err[ok].mean()  # the confident half is the more accurate


def test_patchmatch_refuses_forced_tiles(planes_scene):
    left, right, _ = planes_scene
    with pytest.raises(InputError, match="tile"):
        stereo.match(left, right, ndisp=32, preset="patchmatch", tile=(32, 32), **FAST)


def test_patchmatch_on_a_pair_smaller_than_the_priors_window_runs_without_it():
    rng = np.random.default_rng(0)
    left = rng.uniform(0, 255, (6, 8)).astype(np.float32)
    right = np.roll(left, -2, axis=1)
    res = stereo.match(left, right, ndisp=4, preset="patchmatch", fill=True, window=3)
    assert np.isfinite(res.disparity).all() and res.options["prior"] is None
