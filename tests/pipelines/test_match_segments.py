"""Segment planes in the match pipeline (``segments`` with ``fill``): known planes recovered in holes."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

import stereo
from cli.main import main
from stereo.errors import InputError
from stereo.pipelines.match import PRESETS, refine_disparity


def _map(seed=0, h=80, w=120):
    """Two colour regions, each one disparity plane; noisy valid pixels (10 % gross outliers) and a wide hole
    in the left region."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
    right = cols > 70
    img = np.where(right[..., None], np.array([210.0, 200.0, 60.0]), np.array([40.0, 70.0, 160.0]))
    img = (img + rng.normal(0, 1.0, img.shape)).astype(np.float32)
    truth = np.where(right, 30.0 - 0.02 * rows, 10.0 + 0.05 * cols - 0.03 * rows)
    d = truth + rng.normal(0, 0.1, truth.shape)
    bad = rng.random(truth.shape) < 0.1
    d[bad] = rng.uniform(0, 40, bad.sum())
    hole = (rows > 20) & (rows < 60) & (cols > 30) & (cols < 64)
    d[hole] = np.nan
    return img, d.astype(np.float32), truth, hole


def test_refine_fills_holes_from_the_segment_plane():
    img, d, truth, hole = _map()
    plain = refine_disparity(d, left=img, fill=True)
    seg = refine_disparity(d, left=img, fill=True, segments=True)
    assert np.abs(seg[hole] - truth[hole]).max() < 0.15
    assert np.median(np.abs(plain[hole] - truth[hole])) > 0.5  # the row fill extrapolates neighbours instead
    np.testing.assert_array_equal(seg[~hole], plain[~hole])  # valid pixels and other holes untouched
    with pytest.raises(InputError, match="left image"):
        refine_disparity(d, fill=True, segments=True)


def test_presets_and_refusals():
    assert PRESETS["quality"]["segments"] and PRESETS["patchmatch"]["segments"]
    assert not PRESETS["default"]["segments"] and not PRESETS["fast"]["segments"]
    rng = np.random.default_rng(1)
    left = rng.uniform(0, 255, (40, 64)).astype(np.float32)
    right = np.roll(left, -4, axis=1)
    r = stereo.match(left, right, ndisp=16, preset="quality", fill=True)
    assert r.options["segments"] is True
    r = stereo.match(left, right, ndisp=16, preset="quality", fill=True, segments=False)
    assert r.options["segments"] is False
    with pytest.raises(InputError, match="fill=True"):
        stereo.match(left, right, ndisp=16, segments=True)


def test_cli_segments_needs_fill(tmp_path):
    from stereo.io.images import write_image

    rng = np.random.default_rng(2)
    left = rng.uniform(0, 255, (40, 64)).astype(np.uint8)
    lp, rp = tmp_path / "l.png", tmp_path / "r.png"
    write_image(lp, left)
    write_image(rp, np.roll(left, -4, axis=1))
    out = tmp_path / "d.pfm"
    r = CliRunner().invoke(main, ["match", str(lp), str(rp), "-o", str(out), "--ndisp", "16", "--segments"])
    assert r.exit_code == 2 and "--fill" in r.output and not out.exists()
    r = CliRunner().invoke(main, ["match", str(lp), str(rp), "-o", str(out), "--ndisp", "16", "--fill",
                                  "--segments", "--quiet"])
    assert r.exit_code == 0, r.output
    assert out.exists()
