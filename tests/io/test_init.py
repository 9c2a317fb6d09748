"""stereo.io and stereo.geometry re-export their public API and stay light (no numba, no OpenCV)."""

from __future__ import annotations

import subprocess
import sys


def test_reexports():
    import stereo.geometry as g
    import stereo.io as io

    for name in io.__all__:
        v = getattr(io, name)
        if name.isupper():  # constants: the formats tables and the default pixel limit
            assert isinstance(v, (tuple, int)) and v, name
        else:
            assert callable(v), name
    for name in ("read_image", "write_image", "read_disparity", "write_disparity", "read_pfm", "write_pfm",
                 "read_calib", "Calib", "read_ply", "write_ply", "colorize", "write_preview"):
        assert name in io.__all__
    for name in ("disparity_to_depth", "depth_to_disparity", "disparity_to_points"):
        assert name in g.__all__ and callable(getattr(g, name))


def test_import_is_light():
    code = ("import sys, stereo.io, stereo.geometry; "
            "bad = [m for m in ('numba', 'cv2', 'skimage') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
