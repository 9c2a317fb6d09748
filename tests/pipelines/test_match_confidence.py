"""MatchResult.confidence for every optimiser: in [0, 1], NaN exactly where the disparity is invalid,
and higher on correct pixels than on wrong ones."""

from __future__ import annotations

import numpy as np
import pytest

import stereo


@pytest.fixture(scope="module")
def pair():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from conftest import random_dot_pair

    h, w = 60, 90
    d = np.full((h, w), 6.0, np.float32)
    d[15:45, 30:60] = 12.0
    L, R = random_dot_pair(d, seed=3, noise=2.0)
    return L, R, d


@pytest.mark.parametrize("kw", [dict(preset="default"), dict(preset="local"), dict(optimizer="wta"),
                                dict(optimizer="dp"), dict(preset="fast")])
def test_confidence_every_optimizer(pair, kw):
    L, R, d = pair
    res = stereo.match(L, R, ndisp=24, confidence=True, **kw)
    c = res.confidence
    valid = np.isfinite(res.disparity)
    assert c.shape == res.disparity.shape
    assert (np.isfinite(c) == valid).all()
    assert c[valid].min() >= 0.0 and c[valid].max() <= 1.0
    assert "combined" in res.confidence_measures
    err = np.abs(res.disparity - d)
    good, bad = valid & (err <= 1), valid & (err > 1)
    if bad.sum() >= 20:
        assert np.mean(c[good]) > np.mean(c[bad])


def test_confidence_off_by_default(pair):
    L, R, _ = pair
    res = stereo.match(L, R, ndisp=24)
    assert res.confidence is None and res.options["confidence"] is False
