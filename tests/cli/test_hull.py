"""`stereo hull`: masks and threshold silhouettes of a synthetic sphere, --carve, bad inputs."""

from __future__ import annotations

import re

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from stereo.fusion.synthetic import orbit_cameras, sphere_depth
from stereo.io.cameras import write_cameras_json
from stereo.io.ply import read_ply


def _run(*args):
    return CliRunner().invoke(main, ["hull", *map(str, args)])


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    d = tmp_path_factory.mktemp("views")
    (d / "img").mkdir()
    (d / "mask").mkdir()
    cams = orbit_cameras(8, radius=2.5, width=96, height=72, elevation=0.4)
    named = {}
    for c in cams:
        s = np.isfinite(sphere_depth(c, (0, 0, 0), 0.5))
        iio.imwrite(d / "img" / f"{c.name}.png", np.where(s[..., None], 180, 5).astype(np.uint8) * np.ones(3, np.uint8))
        iio.imwrite(d / "mask" / f"{c.name}.png", (s * 255).astype(np.uint8))
        named[f"{c.name}.png"] = c
    write_cameras_json(d / "cameras.json", named)
    return d


@pytest.mark.parametrize("how", ["masks", "threshold"])
def test_hull_sphere(views, tmp_path, how):
    extra = ["--masks", views / "mask"] if how == "masks" else ["--threshold", 50]
    out = tmp_path / "hull.ply"
    r = _run("--cameras", views / "cameras.json", "--images", views / "img", "-o", out, "--resolution", 40, *extra)
    assert r.exit_code == 0, r.output
    assert "IoU" in r.output and re.search(r"mean [\d.]+ \([\d.]+ s\)", r.output), r.output
    m = read_ply(out)
    rad = np.linalg.norm(m.points, axis=1)
    assert rad.min() > 0.5 - 0.04 and np.median(rad) < 0.56


def test_hull_carve_and_bad_inputs(views, tmp_path):
    r = _run("--cameras", views / "cameras.json", "--images", views / "img", "-o", tmp_path / "c.ply",
             "--resolution", 24, "--carve")
    assert r.exit_code == 0, r.output
    assert re.search(r"space carving removed \d+ voxels in \d+ passes .*; [\d.]+ s\)", r.output), r.output
    r = _run("--cameras", views / "cameras.json", "--images", views / "img", "-o", tmp_path / "e.ply",
             "--threshold", 250)
    assert r.exit_code == 1 and "empty" in r.output
    r = _run("--cameras", views / "cameras.json", "--images", tmp_path, "-o", tmp_path / "x.ply")
    assert r.exit_code == 1 and "no image" in r.output
