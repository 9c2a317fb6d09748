"""`stereo denoise`: a noisy step in a PFM, the three models, bad inputs."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from stereo.io.disparity import read_disparity, write_pfm


def _run(*args):
    return CliRunner().invoke(main, ["denoise", *map(str, args)])


@pytest.mark.parametrize("model", ["quadratic", "tv", "huber"])
def test_denoise_pfm(tmp_path, rng, model):
    clean = np.where(np.arange(40)[None] < 20, 10.0, 20.0) * np.ones((30, 1))
    noisy = (clean + rng.normal(0, 1, clean.shape)).astype(np.float32)
    noisy[5, 5] = np.nan
    write_pfm(tmp_path / "in.pfm", noisy)
    lam = 3.0 if model == "quadratic" else 0.3  # the quadratic prior blurs the step: keep it weak
    r = _run(tmp_path / "in.pfm", "-o", tmp_path / "out.pfm", "--model", model, "--lambda", lam)
    assert r.exit_code == 0, r.output
    out = read_disparity(tmp_path / "out.pfm")
    assert np.isfinite(out).all()
    assert np.sqrt(((out - clean) ** 2).mean()) < np.sqrt(np.nanmean((noisy - clean) ** 2))


def test_denoise_bad_inputs(tmp_path):
    write_pfm(tmp_path / "in.pfm", np.ones((4, 4), np.float32))
    assert _run(tmp_path / "in.pfm", "-o", tmp_path / "o.pfm", "--model", "l0", "--lambda", 1).exit_code == 2
    assert _run(tmp_path / "in.pfm", "-o", tmp_path / "o.pfm", "--lambda", 0).exit_code == 2
    assert _run(tmp_path / "in.pfm", "-o", tmp_path / "o.pfm").exit_code == 2   # --lambda is required
    write_pfm(tmp_path / "nan.pfm", np.full((4, 4), np.nan, np.float32))
    r = _run(tmp_path / "nan.pfm", "-o", tmp_path / "o.pfm", "--lambda", 1)
    assert r.exit_code == 1 and "no valid pixel" in r.output
    (tmp_path / "o.pfm").write_bytes(b"x")
    r = _run(tmp_path / "in.pfm", "-o", tmp_path / "o.pfm", "--lambda", 1)
    assert r.exit_code == 1 and "already exists" in r.output


def test_denoise_png_scale_errors_name_the_output_and_its_option(tmp_path):
    write_pfm(tmp_path / "in.pfm", np.full((6, 8), 300.0, np.float32))
    out = tmp_path / "o.png"
    out.write_bytes(b"keep")
    for scale, needle in ((1e6, "smaller scale"), (1e-9, "larger scale")):
        r = _run(tmp_path / "in.pfm", "-o", out, "--lambda", 1, "--out-scale", scale, "--overwrite")
        msg = r.output.strip()
        assert r.exit_code == 1 and "\n" not in msg, msg
        assert f"{str(out)!r}" in msg and needle in msg and "--out-scale on the command line" in msg, msg
        assert out.read_bytes() == b"keep"  # the failed write left the existing file alone
    import cv2

    cv2.imwrite(str(tmp_path / "d8.png"), np.full((6, 8), 40, np.uint8))
    r = _run(tmp_path / "d8.png", "-o", tmp_path / "o.pfm", "--lambda", 1)
    assert r.exit_code == 1 and "--scale S on the command line" in r.output and "--gt-scale" not in r.output
