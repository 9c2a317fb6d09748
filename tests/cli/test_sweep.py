"""`stereo sweep`: outputs on a rendered scene written to disk, --all with cameras.json, bad input exit codes."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from stereo.geometry.camera import Camera
from stereo.geometry.synthetic import make_scene
from stereo.io.cameras import read_cameras, write_cameras_json
from stereo.io.disparity import read_pfm


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    import imageio.v3 as iio

    d = tmp_path_factory.mktemp("scene")
    s = make_scene(views=3, width=96, height=72)
    for k, img in s.images.items():
        iio.imwrite(d / k, np.clip(np.rint(img), 0, 255).astype(np.uint8))
    write_cameras_json(d / "cameras.json", s.cameras)
    return d, s


def _run(*args):
    return CliRunner().invoke(main, ["sweep", *map(str, args)])


def test_single_view_outputs(scene_dir, tmp_path):
    d, s = scene_dir
    out = tmp_path / "depth.pfm"
    r = _run("--cameras", d / "cameras.json", "--ref", s.ref, "-o", out, "--depth-range", 5, 14, "--planes", 64,
             "--ply", tmp_path / "p.ply", "--preview", tmp_path / "p.png", "--confidence", tmp_path / "c.pfm")
    assert r.exit_code == 0, r.output
    depth, _ = read_pfm(out)
    gt = s.depths[s.ref]
    f, B = s.cameras[s.ref].K[0, 0], s.baseline
    ok = np.isfinite(depth)
    assert ok.mean() > 0.9
    assert np.mean(np.abs(f * B / depth[ok] - f * B / gt[ok]) > 1) < 0.05
    for name in ("p.ply", "p.png", "c.pfm"):
        assert (tmp_path / name).stat().st_size > 0
    # existing output refused without --overwrite (exit 1, one line), accepted with it
    r = _run("--cameras", d / "cameras.json", "--ref", s.ref, "-o", out, "--depth-range", 5, 14)
    assert r.exit_code == 1 and "already exists" in r.output
    r = _run("--cameras", d / "cameras.json", "--ref", s.ref, "-o", out, "--depth-range", 5, 14, "--planes", 16,
             "--sources", "view0.png,view2.png", "--cost", "sad", "--aggregate", "best-k", "--optimizer", "sgm",
             "--overwrite", "-q")
    assert r.exit_code == 0, r.output


def test_all_views(scene_dir, tmp_path):
    d, s = scene_dir
    out = tmp_path / "depths"
    r = _run("--cameras", d / "cameras.json", "--all", "-o", out, "--depth-range", 5, 14, "--planes", 32,
             "--ply", tmp_path / "all.ply", "--preview", tmp_path / "prev")
    assert r.exit_code == 0, r.output
    for k in s.images:
        depth, _ = read_pfm(out / (k[:-4] + ".pfm"))
        assert depth.shape == (72, 96) and np.isfinite(depth).mean() > 0.8
        assert (tmp_path / "prev" / (k[:-4] + ".png")).is_file()
    cams = read_cameras(out / "cameras.json")
    assert sorted(cams) == sorted(s.images)
    np.testing.assert_allclose(cams[s.ref].K, s.cameras[s.ref].K)
    lo, hi = cams[s.ref].extra["depth_range"]
    assert lo == pytest.approx(5) and hi == pytest.approx(14)
    # again: refused before any work
    r = _run("--cameras", d / "cameras.json", "--all", "-o", out, "--depth-range", 5, 14)
    assert r.exit_code == 1 and "already exists" in r.output
    # a folder inside a missing folder: one line naming the option and the missing folder, nothing written
    deep = tmp_path / "nodir" / "depths"
    r = _run("--cameras", d / "cameras.json", "--all", "-o", deep, "--depth-range", 5, 14)
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert f"--output folder does not exist: {str(tmp_path / 'nodir')!r}" in r.output, r.output
    assert not (tmp_path / "nodir").exists()


def _emptied(monkeypatch, names):
    """Make stereo.pipelines.sweep.sweep_all hand out the views ``names`` without any valid depth."""
    import dataclasses

    import stereo.pipelines.sweep as ps

    real = ps.sweep_all

    def fake(*a, on_result=None, **k):
        def hook(res):
            if res.name in names:
                res = dataclasses.replace(res, depth=np.full_like(res.depth, np.nan))
            on_result(res)
        return real(*a, on_result=hook, **k)

    monkeypatch.setattr(ps, "sweep_all", fake)


def test_all_views_leaves_out_views_without_depth(scene_dir, tmp_path, monkeypatch):
    d, s = scene_dir
    out = tmp_path / "depths"
    _emptied(monkeypatch, {"view0.png"})
    r = _run("--cameras", d / "cameras.json", "--all", "-o", out, "--depth-range", 5, 14, "--planes", 16, "-q")
    assert r.exit_code == 0, r.output
    assert "warning: 1 view(s) without any valid depth left out: view0.png" in r.output, r.output
    assert not (out / "view0.pfm").exists() and (out / "view1.pfm").is_file()
    assert sorted(read_cameras(out / "cameras.json")) == sorted(k for k in s.images if k != "view0.png")


def test_all_views_without_depth_write_nothing(scene_dir, tmp_path, monkeypatch):
    d, s = scene_dir
    out = tmp_path / "depths"
    _emptied(monkeypatch, set(s.images))
    r = _run("--cameras", d / "cameras.json", "--all", "-o", out, "--depth-range", 5, 14, "--planes", 16, "-q")
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 1 and len(lines) == 1 and "no view has valid depth (nothing written)" in lines[0], r.output
    assert not out.exists()


@pytest.mark.parametrize("extra,code,msg", [
    (["--ref", "nope.png", "--depth-range", 5, 14], 1, "reference view 'nope.png' is not in the camera set"),
    (["--ref", "view1.png", "--depth-range", 14, 5], 2, "near < far"),
    (["--ref", "view1.png", "--depth-range", 0, 5], 2, "near must be positive"),
    (["--ref", "view1.png"], 1, "no depth range"),
    (["--ref", "view1.png", "--ref", "view0.png", "--depth-range", 5, 14], 2, "exactly one --ref"),
    (["--depth-range", 5, 14], 2, "exactly one --ref"),
    (["--ref", "view1.png", "--depth-range", 5, 14, "--window", 4], 1, "odd"),
    (["--ref", "view1.png", "--depth-range", 5, 14, "--cost", "mi"], 2, "Invalid value for '--cost'"),
])
def test_bad_input(scene_dir, tmp_path, extra, code, msg):
    d, _ = scene_dir
    r = _run("--cameras", d / "cameras.json", "-o", tmp_path / "x.pfm", *extra)
    assert r.exit_code == code, r.output
    assert msg in r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "x.pfm").exists()


def test_malformed_par_file_and_missing_image(tmp_path, scene_dir):
    d, s = scene_dir
    par = tmp_path / "x_par.txt"
    c = s.cameras[s.ref]
    good = " ".join(["view1.png"] + [repr(float(v)) for v in np.concatenate([c.K.ravel(), c.R.ravel(), c.t])])
    par.write_text(f"2\n{good}\nview0.png 1 2 3\n")
    r = _run("--cameras", par, "--images", d, "--ref", "view1.png", "-o", tmp_path / "x.pfm", "--depth-range", 5, 14)
    assert r.exit_code == 1 and "line 3" in r.output and len(r.output.strip().splitlines()) == 1
    # a camera whose image is not in the folder
    cams = dict(s.cameras)
    cams["ghost.png"] = Camera(c.K, c.R, c.t + 0.1, c.width, c.height, "ghost.png")
    write_cameras_json(tmp_path / "cams.json", cams)
    r = _run("--cameras", tmp_path / "cams.json", "--images", d, "--ref", "view1.png", "-o", tmp_path / "x.pfm",
             "--depth-range", 5, 14)
    assert r.exit_code == 1 and "image missing for camera 'ghost.png'" in r.output


def test_help_lists_options():
    r = CliRunner().invoke(main, ["sweep", "--help"])
    assert r.exit_code == 0
    for opt in ("--cameras", "--images", "--ref", "--sources", "--num-sources", "--depth-range", "--planes", "--cost",
                "--window", "--aggregate", "--optimizer", "--ply", "--preview", "--confidence", "--overwrite", "--all"):
        assert opt in r.output


def test_presets_sources_printed_and_geometric(scene_dir, tmp_path):
    d, s = scene_dir
    r = _run("--cameras", d / "cameras.json", "--ref", s.ref, "-o", tmp_path / "f.pfm", "--depth-range", 5, 14,
             "--preset", "fast")
    assert r.exit_code == 0, r.output
    assert "sources view0.png (" in r.output and "deg)" in r.output and "view2.png" in r.output
    r = _run("--cameras", d / "cameras.json", "--ref", s.ref, "-o", tmp_path / "g.pfm", "--depth-range", 5, 14,
             "--geometric")
    assert r.exit_code == 2 and "--geometric" in r.output and "needs --all" in r.output
    r = _run("--cameras", d / "cameras.json", "--all", "-o", tmp_path / "all", "--depth-range", 5, 14,
             "--preset", "fast", "--geometric")
    assert r.exit_code == 0, r.output
    depth, _ = read_pfm(tmp_path / "all" / f"{s.ref}".replace(".png", ".pfm"))
    assert 0.5 < np.isfinite(depth).mean() <= 1.0
    r = _run("--cameras", d / "cameras.json", "--ref", s.ref, "-o", tmp_path / "x.pfm", "--preset", "best")
    assert r.exit_code == 2 and "best" in r.output
