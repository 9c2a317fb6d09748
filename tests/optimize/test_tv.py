"""DTAM's Huber-TV optimiser: energy decreases at fixed theta, noisy synthetic surfaces are recovered better
than by winner-take-all, bad input named."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.optimize import tv


def _volume(seed=0, H=40, W=56, D=24, noise=0.6):
    """Costs |k - k_true| / D plus strong noise; k_true a slanted plane with a raised square."""
    rng = np.random.default_rng(seed)
    rr, cc = np.indices((H, W))
    truth = 4.0 + 8.0 * cc / W
    truth[10:30, 15:35] += 8.0
    k = np.arange(D)[None, None, :]
    vol = np.abs(k - truth[..., None]) / D + noise * rng.random((H, W, D))
    guide = np.where((rr >= 10) & (rr < 30) & (cc >= 15) & (cc < 35), 200.0, 60.0).astype(np.float32)
    return vol.astype(np.float32), truth, guide


def test_energy_decreases_monotonically_at_fixed_theta():
    vol, _, guide = _volume()
    r = tv(vol, guide, lam=0.5, theta_start=0.01, theta_end=0.01, anneal=0.0, max_iter=60, inner=5)
    e = r.energy
    assert len(e) == 60 and np.all(r.thetas == 0.01)
    assert e[-1] < 0.97 * e[0]
    assert np.all(np.diff(e) <= 1e-9 * abs(e[0])), np.diff(e).max()


def test_recovers_noisy_surface_better_than_wta():
    vol, truth, guide = _volume(seed=1, noise=0.3)
    r = tv(vol, guide)
    wta = vol.argmin(axis=2)
    err_tv = np.abs(r.labels - truth)
    err_wta = np.abs(wta - truth)
    assert r.labels.dtype == np.float32 and r.labels.shape == truth.shape
    assert (err_tv > 1).mean() < 0.5 * (err_wta > 1).mean()
    assert np.median(err_tv) < 0.6
    assert r.options["iterations"] == len(r.energy) > 10 and r.thetas[-1] >= 1e-4


def test_same_result_on_repeat_and_labels_in_range():
    vol, _, guide = _volume(seed=2, D=12)
    a = tv(vol, guide, max_iter=40)
    b = tv(vol, guide, max_iter=40)
    assert np.array_equal(a.labels, b.labels)
    assert a.labels.min() >= 0 and a.labels.max() <= 11


def test_bad_inputs():
    vol, _, guide = _volume(D=6)
    with pytest.raises(InputError, match="at least 2 hypotheses"):
        tv(vol[..., :1])
    bad = vol.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(InputError, match="finite"):
        tv(bad)
    with pytest.raises(InputError, match="lam"):
        tv(vol, lam=0)
    with pytest.raises(InputError, match="theta_end must be at most theta_start"):
        tv(vol, theta_start=0.1, theta_end=0.2)
    with pytest.raises(InputError, match="guide must have the volume's size"):
        tv(vol, guide[:-1])
