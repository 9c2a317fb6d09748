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


def test_hull_dangling_symlink_output_is_refused_up_front(views, tmp_path, monkeypatch):
    import os

    import stereo.fusion.hull as fh

    def boom(*a, **k):
        raise AssertionError("the computation started")

    monkeypatch.setattr(fh, "visual_hull", boom)
    os.symlink("/nonexistent/x.ply", tmp_path / "dangling.ply")
    r = _run("--cameras", views / "cameras.json", "--images", views / "img", "-o", tmp_path / "dangling.ply")
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), (r.output, r.exception)
    assert r.output.count("\n") == 1 and "dangling.ply' already exists" in r.output and "--overwrite" in r.output
    assert (tmp_path / "dangling.ply").is_symlink()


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
    # options of another mode are refused, not ignored
    r = _run("--cameras", views / "cameras.json", "--images", views / "img", "-o", tmp_path / "x.ply",
             "--carve-threshold", 5)
    assert r.exit_code == 2 and "--carve-threshold applies to --carve" in r.output, r.output
    r = _run("--cameras", views / "cameras.json", "--images", views / "img", "-o", tmp_path / "x.ply",
             "--masks", views / "mask", "--threshold", 200, "--channel", "max")
    assert r.exit_code == 2 and "--threshold, --channel apply to silhouettes from the images" in r.output, r.output
    assert not (tmp_path / "x.ply").exists()
    small = tmp_path / "small_masks"
    small.mkdir()
    for f in (views / "mask").iterdir():
        iio.imwrite(small / f.name, np.full((10, 12), 255, np.uint8))
    r = _run("--cameras", views / "cameras.json", "--images", views / "img", "-o", tmp_path / "x.ply", "--masks", small)
    assert r.exit_code == 1 and "is 12x10 but camera" in r.output and str(small) in r.output, r.output


@pytest.fixture(scope="module")
def shadowed(tmp_path_factory):
    """The sphere at twice the resolution, its images with dark shadow blobs (radius 5 px, 81 px: larger than
    the specks the threshold fills by itself) inside the object."""
    d = tmp_path_factory.mktemp("shadowed")
    (d / "img").mkdir()
    (d / "clean").mkdir()
    cams = orbit_cameras(8, radius=2.5, width=192, height=144, elevation=0.4)
    named = {}
    rng = np.random.default_rng(3)
    yy, xx = np.ogrid[:144, :192]
    for c in cams:
        s = np.isfinite(sphere_depth(c, (0, 0, 0), 0.5))
        img = np.where(s, 180, 5).astype(np.uint8)
        iio.imwrite(d / "clean" / f"{c.name}.png", img[..., None] * np.ones(3, np.uint8))
        ys, xs = np.nonzero(s)
        cy, cx, rad = ys.mean(), xs.mean(), np.sqrt(s.sum() / np.pi)
        for _ in range(3):
            while True:
                k = rng.integers(len(ys))
                if np.hypot(ys[k] - cy, xs[k] - cx) < 0.6 * rad:
                    break
            img[((yy - ys[k]) ** 2 + (xx - xs[k]) ** 2 <= 25) & s] = 10
        iio.imwrite(d / "img" / f"{c.name}.png", img[..., None] * np.ones(3, np.uint8))
        named[f"{c.name}.png"] = c
    write_cameras_json(d / "cameras.json", named)
    return d


def test_hull_shadow_holes_filled_and_checked(shadowed, views, tmp_path):
    args = ["--cameras", shadowed / "cameras.json", "--images", shadowed / "img", "--resolution", 40,
            "--threshold", 50]
    r = _run(*args, "-o", tmp_path / "raw.ply", "--close", 0, "--no-fill-holes")
    assert r.exit_code == 1 and "silhouette check failed" in r.output.strip().splitlines()[-1]
    assert not (tmp_path / "raw.ply").exists()
    r = _run(*args, "-o", tmp_path / "fixed.ply")
    assert r.exit_code == 0, r.output
    assert "small enclosed holes before" in r.output and "after 0.00 %" in r.output
    clean = _run("--cameras", shadowed / "cameras.json", "--images", shadowed / "clean", "-o", tmp_path / "clean.ply",
                 "--resolution", 40, "--threshold", 50)
    assert clean.exit_code == 0, clean.output
    a = read_ply(tmp_path / "fixed.ply").points
    b = read_ply(tmp_path / "clean.ply").points
    # no tunnels: the repaired hull's vertices lie on the clean hull's outer surface (radius ~0.5)
    assert np.percentile(np.linalg.norm(a, axis=1), 1) > 0.9 * np.percentile(np.linalg.norm(b, axis=1), 1)


def test_refine_silhouettes_and_hole_fraction():
    from stereo.fusion.hull import hole_fraction, refine_silhouettes

    m = np.zeros((60, 80), bool)
    m[10:50, 10:70] = True           # 2400 px object
    m[20:23, 20:23] = False          # a 9 px shadow hole
    m[25:45, 40:65] = False          # a 500 px see-through gap (> 5 % of the area): kept
    m[30, 11:39] = False             # a 1 px crack from the gap ... not enclosed alone
    assert 0 < hole_fraction(m) < 0.02
    filled = refine_silhouettes([m], fill_holes=True)[0]
    assert filled[21, 21] and not filled[35, 50]
    assert hole_fraction(filled) == 0.0
    closed = refine_silhouettes([m], close=1)[0]
    assert closed[30, 20] and not closed[35, 50] and not closed[0, 0]
