"""`stereo match` end to end with CliRunner, including every bad input of the foundation issue."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main


@pytest.fixture
def pair_files(tmp_path, planes_scene):
    import imageio.v3 as iio

    left, right, gt = planes_scene
    lp, rp = tmp_path / "left.png", tmp_path / "right.png"
    iio.imwrite(lp, left.astype(np.uint8))
    iio.imwrite(rp, right.astype(np.uint8))
    gp = tmp_path / "gt.pfm"
    from stereo.io.disparity import write_pfm

    write_pfm(gp, gt)
    return lp, rp, gp, gt


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_match_writes_all_outputs_and_metrics(tmp_path, pair_files):
    lp, rp, gp, gt = pair_files
    out = tmp_path / "d.pfm"
    r = run("match", lp, rp, "-o", out, "--ndisp", 32, "--preset", "fast", "--fill", "--focal", 100,
            "--baseline", 10, "--depth", tmp_path / "z.pfm", "--ply", tmp_path / "p.ply",
            "--preview", tmp_path / "v.png", "--gt", gp, "--quiet")
    assert r.exit_code == 0, r.output
    from stereo.io.disparity import read_disparity

    d = read_disparity(out)
    assert d.shape == gt.shape and np.isfinite(d).all()
    z = read_disparity(tmp_path / "z.pfm")
    ok = d > 0
    np.testing.assert_allclose(z[ok], 1000.0 / d[ok], rtol=1e-4)
    assert (tmp_path / "p.ply").stat().st_size > 1000
    assert (tmp_path / "v.png").exists()
    assert "bad-1" in r.output


def test_png_output_with_scale(tmp_path, pair_files):
    lp, rp, _, gt = pair_files
    out = tmp_path / "d.png"
    r = run("match", lp, rp, "-o", out, "--ndisp", 32, "--preset", "fast", "--scale", 64, "-q")
    assert r.exit_code == 0, r.output
    from stereo.io.disparity import read_disparity

    d = read_disparity(out, scale=64)
    assert np.nanmax(d) < 32


@pytest.mark.parametrize("args,needle", [
    (["--ndisp", "0"], "ndisp"),
    (["--ndisp", "-4"], "ndisp"),
    (["--ndisp", "4000"], "ndisp"),
    (["--ndisp", "16", "--window", "4", "--cost", "sad"], "odd"),
    (["--ndisp", "16", "--window", "301", "--cost", "sad"], "window"),
])
def test_bad_parameters_exit_1_with_one_line(tmp_path, pair_files, args, needle):
    lp, rp, _, _ = pair_files
    r = run("match", lp, rp, "-o", tmp_path / "d.pfm", *args)
    assert r.exit_code == 1
    assert needle in r.output and r.output.strip().count("\n") == 0
    assert "Traceback" not in r.output
    assert not (tmp_path / "d.pfm").exists()


@pytest.mark.parametrize("kind", ["nan_npy", "zero_png16"])
def test_gt_without_known_pixel_is_refused_before_matching(tmp_path, pair_files, monkeypatch, kind):
    import cv2

    import stereo

    lp, rp, _, gt = pair_files
    g = tmp_path / ("gt.npy" if kind == "nan_npy" else "gt.png")
    if kind == "nan_npy":
        np.save(g, np.full(gt.shape, np.nan, np.float32))
    else:
        cv2.imwrite(str(g), np.zeros(gt.shape, np.uint16))  # 0 = unknown in a 16-bit PNG

    def boom(*a, **k):
        raise AssertionError("the computation started")

    monkeypatch.setattr(stereo, "match", boom)
    r = CliRunner().invoke(main, ["match", str(lp), str(rp), "-o", str(tmp_path / "d.pfm"), "--ndisp", "16",
                                  "--gt", str(g)])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), (r.output, r.exception)
    assert r.output.strip().count("\n") == 0 and "no pixel to evaluate" in r.output and g.name in r.output
    assert not (tmp_path / "d.pfm").exists()


def test_png_scale_that_zeroes_the_map_is_refused(tmp_path, pair_files):
    lp, rp, _, _ = pair_files
    out = tmp_path / "d.png"
    r = run("match", lp, rp, "-o", out, "--ndisp", 16, "--preset", "fast", "--scale", 0.001, "-q")
    assert r.exit_code == 1 and r.output.strip().count("\n") == 0, r.output
    assert "all zeros" in r.output and "--scale" in r.output and f"{str(out)!r}" in r.output
    assert not out.exists()


def test_unknown_cost_is_a_usage_error(tmp_path, pair_files):
    lp, rp, _, _ = pair_files
    r = run("match", lp, rp, "-o", tmp_path / "d.pfm", "--cost", "sadd")
    assert r.exit_code == 2 and "sadd" in r.output


def test_missing_and_non_image_files(tmp_path, pair_files):
    lp, rp, _, _ = pair_files
    r = run("match", tmp_path / "nope.png", rp, "-o", tmp_path / "d.pfm")
    assert r.exit_code == 1 and "nope.png" in r.output
    junk = tmp_path / "junk.png"
    junk.write_text("this is not an image")
    r = run("match", junk, rp, "-o", tmp_path / "d.pfm")
    assert r.exit_code == 1 and "junk.png" in r.output


def test_images_of_different_sizes(tmp_path, pair_files):
    import imageio.v3 as iio

    lp, rp, _, _ = pair_files
    small = tmp_path / "small.png"
    iio.imwrite(small, np.zeros((50, 60), np.uint8))
    r = run("match", lp, small, "-o", tmp_path / "d.pfm", "--ndisp", 16)
    assert r.exit_code == 1 and "same size" in r.output


def test_malformed_calib(tmp_path, pair_files):
    lp, rp, _, _ = pair_files
    cal = tmp_path / "calib.txt"
    cal.write_text("cam0=[1 0 0; 0 1\nbaseline=abc\n")
    r = run("match", lp, rp, "-o", tmp_path / "d.pfm", "--calib", cal)
    assert r.exit_code == 1 and "calib" in r.output.lower()


def test_existing_output_kept_without_overwrite(tmp_path, pair_files):
    lp, rp, _, _ = pair_files
    out = tmp_path / "d.pfm"
    out.write_bytes(b"precious")
    r = run("match", lp, rp, "-o", out, "--ndisp", 16, "-q")
    assert r.exit_code == 1 and "exists" in r.output
    assert out.read_bytes() == b"precious"
    r = run("match", lp, rp, "-o", out, "--ndisp", 16, "-q", "--overwrite", "--preset", "fast")
    assert r.exit_code == 0 and out.read_bytes() != b"precious"


def test_missing_output_folder(tmp_path, pair_files):
    lp, rp, _, _ = pair_files
    r = run("match", lp, rp, "-o", tmp_path / "nodir" / "d.pfm", "--ndisp", 16)
    assert r.exit_code == 1 and "does not exist" in r.output


def test_unknown_output_extension(tmp_path, pair_files):
    lp, rp, _, _ = pair_files
    r = run("match", lp, rp, "-o", tmp_path / "d.tif", "--ndisp", 16)
    assert r.exit_code == 1 and ".pfm" in r.output


def test_depth_without_camera(tmp_path, pair_files):
    lp, rp, _, _ = pair_files
    r = run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 16, "--depth", tmp_path / "z.pfm")
    assert r.exit_code == 1 and "--calib" in r.output


def test_interrupted_write_keeps_the_old_file(tmp_path, pair_files, monkeypatch):
    """An interruption after the temporary file is written but before the rename leaves the old file."""
    import stereo.io._atomic as atomic

    lp, rp, _, _ = pair_files
    out = tmp_path / "d.pfm"
    out.write_bytes(b"precious")

    def interrupted(src, dst):
        assert src != dst and __import__("os").path.getsize(src) > 0  # the new file was being written
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic.os, "replace", interrupted)
    r = CliRunner().invoke(main, ["match", str(lp), str(rp), "-o", str(out), "--ndisp", "16", "-q", "--overwrite",
                                  "--preset", "fast"])
    assert r.exit_code != 0
    assert out.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.pfm", "gt.pfm", "left.png", "right.png"]


def test_help_and_version():
    r = run("--version")
    assert r.exit_code == 0 and "stereo" in r.output
    r = run("match", "--help")
    assert r.exit_code == 0 and "--ndisp" in r.output and "--fill" in r.output


def test_help_does_not_import_numba():
    import subprocess
    import sys

    code = ("import sys; from cli.main import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "assert 'numba' not in sys.modules, 'numba imported'\n"
            "import stereo; assert 'numba' not in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_program_exits_with_the_command_status_and_complete_outputs(tmp_path, pair_files):
    """`python -m cli.main` (as the console script, cli.main:run): a match writes the same map as the library
    and exits 0, a bad input exits 1 with its one-line error, and the quick exit (gc.freeze) happens only in
    the program, not when main is called in-process."""
    import gc
    import subprocess
    import sys

    import stereo
    from stereo.io.disparity import read_disparity

    lp, rp, _, _ = pair_files
    out = tmp_path / "d.pfm"
    cmd = [sys.executable, "-m", "cli.main", "match", str(lp), str(rp), "-o", str(out), "--ndisp", "32",
           "--preset", "fast", "-q"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    want = stereo.match(str(lp), str(rp), ndisp=32, preset="fast").disparity
    got = read_disparity(out)
    assert np.array_equal(np.isnan(got), np.isnan(want)) and np.array_equal(got[~np.isnan(got)], want[~np.isnan(want)])
    r = subprocess.run(cmd[:5] + [str(tmp_path / "missing.png")] + cmd[6:] + ["--overwrite"], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 1 and "missing.png" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    frozen = gc.get_freeze_count()
    assert run("--version").exit_code == 0
    assert gc.get_freeze_count() == frozen


def test_match_patchmatch_writes_normals(tmp_path, pair_files):
    lp, rp, gp, gt = pair_files
    out, npng, nnpy = tmp_path / "d.pfm", tmp_path / "n.png", tmp_path / "n.npy"
    r = run("match", lp, rp, "-o", out, "--ndisp", 32, "--optimizer", "patchmatch", "--cost", "asw", "--window", 11,
            "--iterations", 2, "--seed", 3, "--fill", "--normals", npng, "--quiet")
    assert r.exit_code == 0, r.output
    import imageio.v3 as iio

    img = iio.imread(npng)
    assert img.shape == gt.shape + (3,) and img.dtype == np.uint8
    r = run("match", lp, rp, "-o", tmp_path / "d2.pfm", "--ndisp", 32, "--optimizer", "patchmatch", "--cost", "asw",
            "--window", 11, "--iterations", 2, "--seed", 3, "--fill", "--normals", nnpy, "--quiet")
    assert r.exit_code == 0, r.output
    n = np.load(nnpy)
    assert n.shape == gt.shape + (3,) and n.dtype == np.float32
    assert np.allclose((n + 1) * 127.5, img, atol=0.51)
    npre = tmp_path / "n_preset.npy"
    r = run("match", lp, rp, "-o", tmp_path / "d3.pfm", "--ndisp", 32, "--preset", "patchmatch", "--window", 11,
            "--iterations", 2, "--seed", 3, "--fill", "--no-segments", "--normals", npre, "--quiet")
    assert r.exit_code == 0, r.output
    n = np.load(npre)
    assert n.shape == gt.shape + (3,) and np.allclose(np.linalg.norm(n, axis=2), 1, atol=1e-4)


@pytest.mark.parametrize("args, words", [
    (["--preset", "patchmatch", "--iterations", "0"], "iterations"),
    (["--preset", "patchmatch", "--window", "8"], "window"),
    (["--preset", "default", "--normals", "n.png"], "--normals"),
    (["--preset", "patchmatch", "--normals", "n.txt"], "--normals"),
    (["--preset", "default", "--iterations", "3"], "patchmatch"),
])
def test_match_patchmatch_bad_options(tmp_path, pair_files, args, words):
    lp, rp, _, _ = pair_files
    args = [a if a != "n.png" and a != "n.txt" else str(tmp_path / a) for a in args]
    r = run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 32, *args, "--quiet")
    assert r.exit_code == 1 and words in r.output and len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "d.pfm").exists()


def test_progress_bar_draws_the_pipeline_callback(monkeypatch):
    """The one CLI helper turns progress(done, total, label) into a click bar on a terminal, and gives
    None (no reporting) otherwise."""
    import io
    import sys

    from cli._common import progress_bar

    with progress_bar(False, "x") as cb:  # CliRunner / pytest: stderr is not a terminal
        assert cb is None
    buf = io.StringIO()
    buf.isatty = lambda: True
    monkeypatch.setattr(sys, "stderr", buf)
    pb = progress_bar(False, "matching")
    with pb as cb:
        for i in range(4):
            cb(i, 4, f"step{i}")
            assert pb.bar.pos == i and pb.bar.length == 4
        cb(4, 4, "done")
        assert pb.bar.pos == 4
    assert "matching" in buf.getvalue()
    with progress_bar(True, "x") as cb:
        assert cb is None


def test_match_patchmatch_confidence(tmp_path, pair_files):
    """--confidence with PatchMatch: the left-right measure (no cost volume), in [0, 1] where valid."""
    lp, rp, _, gt = pair_files
    conf = tmp_path / "c.npy"
    r = run("match", lp, rp, "-o", tmp_path / "d.npy", "--ndisp", 32, "--preset", "patchmatch", "--window", 11,
            "--iterations", 1, "--confidence", conf, "--quiet")
    assert r.exit_code == 0, r.output
    c = np.load(conf)
    d = np.load(tmp_path / "d.npy")
    assert c.shape == gt.shape and np.array_equal(np.isfinite(c), np.isfinite(d))
    assert np.nanmin(c) >= 0 and np.nanmax(c) <= 1 and np.nanmean(c) > 0.5


def test_match_patchmatch_refuses_tiles(tmp_path, pair_files):
    lp, rp, _, _ = pair_files
    r = run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 32, "--preset", "patchmatch", "--tile", "32x32",
            "--quiet")
    assert r.exit_code == 1 and "tile" in r.output and len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "d.pfm").exists()
