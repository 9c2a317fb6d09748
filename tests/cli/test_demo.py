"""`stereo demo` on the Motorcycle pair that scikit-image ships (real Middlebury 2014 data)."""

from __future__ import annotations

import re

from click.testing import CliRunner

from cli.main import main


def test_demo_writes_outputs_and_beats_opencv(tmp_path):
    out = tmp_path / "demo"
    r = CliRunner().invoke(main, ["demo", "--out", str(out), "-q"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    for name in ("disparity.pfm", "depth.pfm", "points.ply", "preview.png"):
        assert (out / name).stat().st_size > 0
    bad2 = [float(x) for x in re.findall(r"bad-2 ([0-9.]+)%", r.output)]
    assert len(bad2) == 2
    ours, opencv = bad2
    assert ours < 10.0 and ours < opencv
    from stereo.io.disparity import read_disparity

    z = read_disparity(out / "depth.pfm")
    import numpy as np

    valid = np.isfinite(z)
    # Motorcycle stands about 2 to 4 m from the camera (calibration of the scikit-image pair, mm)
    assert valid.mean() > 0.95 and 1000 < np.median(z[valid]) < 5000

    again = CliRunner().invoke(main, ["demo", "--out", str(out), "-q"])
    assert again.exit_code == 1 and "exists" in again.output


def test_motorcycle_is_scikit_images_pair():
    """The demo reads the pair and its ground truth from scikit-image's data folder: the same arrays as
    skimage.data.stereo_motorcycle."""
    import numpy as np
    from skimage import data

    from cli.demo import motorcycle

    for ours, theirs in zip(motorcycle(), data.stereo_motorcycle()):
        assert ours.dtype == theirs.dtype and ours.shape == theirs.shape
        assert np.array_equal(ours, theirs, equal_nan=True)
