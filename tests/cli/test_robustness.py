"""Hostile and careless inputs across the commands: one-line errors before any work, no lost file, no
silent wrong output (issue: hardening)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from stereo.io.disparity import write_pfm



def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line_error(r, *words):
    assert r.exit_code == 1, (r.exit_code, r.output, r.exception)
    assert isinstance(r.exception, SystemExit), repr(r.exception)
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error:"), r.output
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert "overwrite=True" not in lines[0]
    return lines[0]


@pytest.fixture
def pair(tmp_path):
    import imageio.v3 as iio

    g = np.random.default_rng(0)
    a = (g.random((40, 64)) * 255).astype(np.uint8)
    iio.imwrite(tmp_path / "left.png", a)
    iio.imwrite(tmp_path / "right.png", np.roll(a, -3, axis=1))
    return tmp_path / "left.png", tmp_path / "right.png"


@pytest.fixture
def no_compute(monkeypatch):
    """Fail the test if a command starts computing (every refusal must come before)."""
    import stereo

    def boom(*a, **k):
        raise AssertionError("the computation started")

    monkeypatch.setattr(stereo, "match", boom)
    import stereo.pipelines.sweep as ps

    monkeypatch.setattr(ps, "sweep", boom)
    import stereo.pipelines.fuse as pf

    monkeypatch.setattr(pf, "fuse", boom)


def listing(d):
    return sorted(p.name for p in Path(d).iterdir())


# ---------------------------------------------------------------- 1. unwritable folder, OSError at write time

def test_unwritable_output_folder_is_refused_before_matching(pair, tmp_path, unprivileged, package_env):
    lp, rp = pair
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    os.chmod(tmp_path, 0o755)
    try:
        cmd = unprivileged([sys.executable, "-m", "cli.main", "match", str(lp), str(rp), "-o", str(ro / "d.pfm"),
                            "--ndisp", "16"])
        env, cwd = package_env
        r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    finally:
        os.chmod(ro, 0o755)
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr and "not writable" in r.stderr
    assert "disparity range" not in r.stderr  # refused before matching
    assert listing(ro) == []


def test_oserror_while_writing_is_one_line_and_writes_nothing(pair, tmp_path, monkeypatch):
    import errno

    import stereo.io.outputs as outputs

    lp, rp = pair
    out = tmp_path / "out"
    out.mkdir()

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(a[1]))

    monkeypatch.setattr(outputs.os, "link", full)
    r = run("match", lp, rp, "-o", out / "d.pfm", "--ndisp", 16, "--preview", out / "p.png", "-q", "--preset", "fast")
    one_line_error(r, "No space left")
    assert listing(out) == []


# ----------------------------------------------------------- 2. an output that is an input or another output

def test_output_naming_an_input_is_refused(pair, tmp_path, no_compute, monkeypatch):
    lp, rp = pair
    before = lp.read_bytes()
    monkeypatch.chdir(tmp_path)
    one_line_error(run("match", lp, rp, "-o", "./left.png", "--ndisp", 16, "--overwrite"), "input")
    os.symlink(lp, tmp_path / "link.png")
    one_line_error(run("match", lp, rp, "-o", "link.png", "--ndisp", 16, "--overwrite"), "input")
    os.link(rp, tmp_path / "hard.png")
    one_line_error(run("match", lp, rp, "-o", "hard.png", "--ndisp", 16, "--overwrite"), "input")
    one_line_error(run("match", lp, rp, "-o", "d.pfm", "--depth", "./d.pfm", "--focal", 100, "--baseline", 1,
                       "--ndisp", 16), "same file")
    one_line_error(run("match", lp, rp, "-o", "d.pfm", "--preview", tmp_path / "sub" / ".." / "d.png",
                       "--ndisp", 16), "folder does not exist")
    assert lp.read_bytes() == before and not (tmp_path / "d.pfm").exists()


def test_dangling_symlink_output_is_refused_before_matching(pair, tmp_path, no_compute):
    lp, rp = pair
    out = tmp_path / "out"
    out.mkdir()
    os.symlink("/nonexistent/x.pfm", out / "dangling.pfm")
    os.symlink("/nonexistent/x.png", out / "dangling.png")
    one_line_error(run("match", lp, rp, "-o", out / "dangling.pfm", "--ndisp", 16), "dangling.pfm",
                   "already exists", "--overwrite")
    one_line_error(run("match", lp, rp, "-o", out / "d.pfm", "--preview", out / "dangling.png", "--ndisp", 16),
                   "--preview", "already exists")
    assert listing(out) == ["dangling.pfm", "dangling.png"] and (out / "dangling.pfm").is_symlink()


def test_fuse_points_and_mesh_the_same_file(tmp_path, no_compute):
    d = tmp_path / "depths"
    d.mkdir()
    write_pfm(d / "a.pfm", np.ones((4, 4), np.float32))
    (tmp_path / "cameras.json").write_text('{"cameras": []}')
    r = run("fuse", "--depths", d, "--cameras", tmp_path / "cameras.json", "-o", tmp_path / "m.ply",
            "--points", tmp_path / "m.ply")
    one_line_error(r, "same file")


# ----------------------------------------------------------------- 6, 7. late validation, silent wrong outputs

def test_options_are_validated_before_matching(pair, tmp_path, no_compute):
    lp, rp = pair
    o = tmp_path / "d.pfm"
    r = run("match", lp, rp, "-o", o, "--ndisp", 16, "--depth", tmp_path / "z.pfm", "--focal", 0, "--baseline", 1)
    assert r.exit_code == 2 and "--focal" in r.output
    one_line_error(run("match", lp, rp, "-o", o, "--ndisp", 16, "--preview", tmp_path / "x.pfm"), ".png")
    one_line_error(run("match", lp, rp, "-o", o, "--ndisp", 16, "--depth", tmp_path / "z.png", "--focal", 10,
                       "--baseline", 1), ".pfm")
    r = run("match", lp, rp, "-o", tmp_path / "d.png", "--ndisp", 320, "--scale", 256)
    assert r.exit_code == 2 and "--scale" in r.output
    r = run("match", lp, rp, "-o", o, "--ndisp", 16, "--p1", 10.5)
    assert r.exit_code == 2 and "--p1" in r.output
    r = run("match", lp, rp, "-o", o, "--ndisp", 16, "--p1", 10, "--p2", 5)
    assert r.exit_code == 2 and "--p2" in r.output
    (tmp_path / "calib.txt").write_text("cam0=[100 0 30; 0 100 20; 0 0 1]\nbaseline=10\n")
    r = run("match", lp, rp, "-o", o, "--ndisp", 16, "--calib", tmp_path / "calib.txt", "--focal", 10)
    assert r.exit_code == 2 and "--calib" in r.output
    assert listing(tmp_path) == ["calib.txt", "left.png", "right.png"]


def test_hull_writes_only_ply(tmp_path, no_compute):
    (tmp_path / "imgs").mkdir()
    (tmp_path / "c.json").write_text('{"cameras": []}')
    r = run("hull", "--cameras", tmp_path / "c.json", "--images", tmp_path / "imgs", "-o", tmp_path / "mesh.obj")
    assert r.exit_code == 1 and ".ply" in r.output


def test_degenerate_depth_warns(pair, tmp_path):
    lp, rp = pair
    (tmp_path / "calib.txt").write_text("cam0=[100 0 30; 0 100 20; 0 0 1]\nbaseline=10\ndoffs=-1000\n")
    r = CliRunner().invoke(main, ["match", str(lp), str(rp), "-o", str(tmp_path / "d.pfm"), "--ndisp", "16",
                                  "--calib", str(tmp_path / "calib.txt"), "--depth", str(tmp_path / "z.pfm"), "-q",
                                  "--preset", "fast"])
    assert r.exit_code == 0, r.output
    assert "warning: every depth is invalid" in r.output


def test_match_refuses_a_calib_it_would_ignore():
    import stereo
    from stereo.errors import InputError

    g = np.random.default_rng(1).random((20, 40)).astype(np.float32) * 255
    with pytest.raises(InputError, match="calib"):
        stereo.match(g, g, ndisp=8, calib={"baseline": 1.0})


def test_eval_over_no_pixel_is_an_error(tmp_path):
    write_pfm(tmp_path / "p.pfm", np.ones((4, 5), np.float32))
    write_pfm(tmp_path / "g.pfm", np.full((4, 5), np.inf, np.float32))
    one_line_error(run("eval", tmp_path / "p.pfm", tmp_path / "g.pfm"), "no pixel")


# ------------------------------------------------------------------------------ 9. unbounded reads

@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_devices_and_fifos_are_refused(pair, tmp_path, no_compute):
    lp, _ = pair
    one_line_error(run("match", lp, "/dev/zero", "-o", tmp_path / "d.pfm", "--ndisp", 16), "not a regular file")
    fifo = tmp_path / "fifo.png"
    os.mkfifo(fifo)
    one_line_error(run("match", lp, fifo, "-o", tmp_path / "d.pfm", "--ndisp", 16), "not a regular file")


def _png_declaring(path, w, h):
    import struct
    import zlib

    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xFFFFFFFF)

    raw = zlib.compress(b"\x00" * 1000)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
                     + chunk(b"IDAT", raw) + chunk(b"IEND", b""))


def test_huge_declared_image_is_refused_before_decoding(pair, tmp_path):
    import tracemalloc

    from stereo.errors import FormatError
    from stereo.io import read_image

    _png_declaring(tmp_path / "bomb.png", 30000, 30000)
    tracemalloc.start()
    with pytest.raises(FormatError, match="declares 30000x30000"):
        read_image(tmp_path / "bomb.png")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 50 * 2**20
    lp, _ = pair
    one_line_error(run("match", lp, tmp_path / "bomb.png", "-o", tmp_path / "d.pfm", "--ndisp", 16), "--max-pixels")
    r = run("match", lp, lp, "-o", tmp_path / "d.pfm", "--ndisp", 16, "--max-pixels", 100)
    one_line_error(r, "limit of 100")


# ------------------------------------------------------------------ 10. all outputs of a run, or none

def test_a_failed_rename_leaves_no_new_output(pair, tmp_path, monkeypatch):
    import stereo.io.outputs as outputs

    lp, rp = pair
    out = tmp_path / "out"
    out.mkdir()
    real_link = os.link
    calls = []

    def second_fails(src, dst, *a, **k):
        calls.append(dst)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_link(src, dst, *a, **k)

    monkeypatch.setattr(outputs.os, "link", second_fails)
    r = run("match", lp, rp, "-o", out / "d.pfm", "--preview", out / "p.png", "--ndisp", 16, "-q", "--preset", "fast")
    assert r.exit_code != 0 and len(calls) == 2
    assert listing(out) == []  # the first output was taken back, no temporary is left


def test_stale_temporaries_are_removed_and_concurrent_outputs_not_replaced(pair, tmp_path, monkeypatch):
    import stereo

    lp, rp = pair
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = out / f".d.pfm.{int(dead.stdout)}-abcd1234.stereo-tmp.pfm"
    stale.write_bytes(b"half")
    old_style = out / ".d.pfm.k3j4h5g6.tmp.pfm"
    old_style.write_bytes(b"half")
    real = stereo.match

    def concurrent(*a, **k):  # another run creates the output while this one computes
        (out / "d.pfm").write_bytes(b"theirs")
        return real(*a, **k)

    monkeypatch.setattr(stereo, "match", concurrent)
    r = run("match", lp, rp, "-o", out / "d.pfm", "--ndisp", 16, "-q", "--preset", "fast")
    one_line_error(r, "appeared while")
    assert (out / "d.pfm").read_bytes() == b"theirs"
    assert listing(out) == ["d.pfm"]


# ------------------------------------------------------------------------------------ 11. smaller items

def test_messages_name_the_option_not_the_keyword(pair, tmp_path):
    lp, rp = pair
    (tmp_path / "d.pfm").write_bytes(b"x")
    one_line_error(run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 16), "--overwrite")
    # a library check of a keyword is reported under the command's option name
    out = tmp_path / "e.pfm"
    assert one_line_error(run("match", lp, rp, "-o", out, "--min-disp", -20)).startswith("Error: --min-disp must be")
    assert one_line_error(run("match", lp, rp, "-o", out, "--ndisp", 16, "--preset", "patchmatch", "--iterations",
                              0)).startswith("Error: --iterations must be")


def test_denoise_lambda_does_not_depend_on_units(tmp_path):
    from stereo.io.disparity import read_disparity

    g = np.random.default_rng(3)
    clean = np.where(np.arange(48)[None] < 24, 1.0, 1.5) * np.ones((32, 1))
    noisy = (clean + g.normal(0, 0.01, clean.shape)).astype(np.float32)  # metres
    outs = []
    for unit, f in (("m", 1.0), ("mm", 1000.0)):
        write_pfm(tmp_path / f"{unit}.pfm", noisy * np.float32(f))
        r = run("denoise", tmp_path / f"{unit}.pfm", "-o", tmp_path / f"{unit}_tv.pfm", "--lambda", 0.5, "-q")
        assert r.exit_code == 0, r.output
        outs.append(read_disparity(tmp_path / f"{unit}_tv.pfm") / np.float32(f))
    np.testing.assert_allclose(outs[0], outs[1], rtol=1e-4, atol=1e-5)
    err = np.sqrt(np.mean((outs[0] - clean) ** 2))
    assert err < 0.6 * np.sqrt(np.mean((noisy - clean) ** 2))  # and it does denoise at that lambda
    r = run("denoise", tmp_path / "m.pfm", "-o", tmp_path / "x.pfm", "--lambda", 1, "--iterations", 10**9)
    assert r.exit_code == 2


# ------------------------------------------------------------- 4. sweep --all names, fuse by the same rule

@pytest.fixture(scope="module")
def nested_scene(tmp_path_factory):
    import imageio.v3 as iio

    from stereo.geometry.synthetic import make_scene
    from stereo.io.cameras import write_cameras_json

    d = tmp_path_factory.mktemp("nested")
    s = make_scene(views=3, width=96, height=72)
    names = {}
    for i, (k, img) in enumerate(s.images.items()):
        n = f"cam{i}/0001.png"  # every view has the same file name in its own folder
        (d / f"cam{i}").mkdir()
        iio.imwrite(d / n, np.clip(np.rint(img), 0, 255).astype(np.uint8))
        names[n] = s.cameras[k]
    write_cameras_json(d / "cameras.json", names)
    return d, s


def test_sweep_all_with_repeated_file_names_writes_every_view(nested_scene, tmp_path):
    from stereo.io.cameras import read_cameras

    d, s = nested_scene
    out = tmp_path / "depths"
    r = run("sweep", "--cameras", d / "cameras.json", "--images", d, "--all", "-o", out, "--depth-range", 5, 14,
            "--planes", 16, "-q")
    assert r.exit_code == 0, r.output
    assert listing(out) == ["cam0-0001.pfm", "cam1-0001.pfm", "cam2-0001.pfm", "cameras.json"]
    assert len(read_cameras(out / "cameras.json")) == 3
    from stereo.pipelines.fuse import load_frames

    frames = load_frames(str(out), str(out / "cameras.json"))
    assert sorted(f.name for f in frames) == ["cam0-0001", "cam1-0001", "cam2-0001"]
    cams = read_cameras(out / "cameras.json")
    for f in frames:  # each depth map got its own view's camera
        assert np.allclose(f.camera.t, cams[f.name.replace("-", "/") + ".png"].t)


def test_sweep_all_refuses_colliding_names_up_front(nested_scene, tmp_path, no_compute):
    from stereo.io.cameras import read_cameras, write_cameras_json

    d, s = nested_scene
    cams = list(read_cameras(d / "cameras.json").values())
    write_cameras_json(tmp_path / "c.json", {"a.png": cams[0], "a.jpg": cams[1]})
    import imageio.v3 as iio

    iio.imwrite(tmp_path / "a.png", np.zeros((72, 96), np.uint8))
    iio.imwrite(tmp_path / "a.jpg", np.zeros((72, 96), np.uint8))
    r = run("sweep", "--cameras", tmp_path / "c.json", "--images", tmp_path, "--all", "-o", tmp_path / "out",
            "--depth-range", 5, 14)
    one_line_error(r, "both be written")
    assert not (tmp_path / "out").exists()


def test_out_of_memory_is_one_line_with_the_size_asked_for():
    import click

    from cli._common import handle_errors

    @click.command()
    @handle_errors
    def greedy():
        raise MemoryError("Unable to allocate 112. GiB for an array with shape (9999800001, 3) and data type float32")

    r = CliRunner().invoke(greedy, [])
    one_line_error(r, "out of memory (Unable to allocate 112. GiB)", "smaller images")
    assert "shape" not in r.output


def test_roi_must_lie_inside_the_image():
    from stereo.errors import InputError
    from stereo.pipelines.rigmatch import roi_mask

    m = roi_mask((2, 1, 5, 3), (40, 30))
    assert m.sum() == 15 and m[1:4, 2:7].all()
    for roi in ((-5, 0, 10, 10), (35, 0, 10, 10), (0, 25, 10, 10)):
        with pytest.raises(InputError, match=r"reaches outside the 40x30 image"):
            roi_mask(roi, (40, 30))
    with pytest.raises(InputError, match="positive"):
        roi_mask((0, 0, 0, 5), (40, 30))


def test_every_float_option_refuses_nan_and_inf():
    import click

    from cli._common import FiniteRange

    checked = 0
    ctx = click.Context(main)
    for name in main.list_commands(ctx):
        cmd = main.get_command(ctx, name)
        for p in cmd.params:
            if not isinstance(p, click.Option) or not isinstance(p.type, (click.types.FloatParamType,
                                                                           click.FloatRange)):
                continue
            assert isinstance(p.type, FiniteRange), f"stereo {name} {p.opts[0]} takes a float without the finite check"
            for bad in ("nan", "inf"):
                r = CliRunner().invoke(main, [name, p.opts[0], *([bad] * p.nargs)])
                ok = "is not a finite number" in r.output or (bad == "inf" and "is not in the range" in r.output)
                assert r.exit_code == 2 and ok, (name, p.opts[0], r.output)
            checked += 1
        assert "None]" not in CliRunner().invoke(main, [name, "--help"]).output  # no "[x<=None]" in the help
    assert checked > 30  # the commands have that many float options


# ---------------------------------------------------------------- damaged images: the decoders' own messages

def test_damaged_images_give_one_line_on_stderr(pair, tmp_path, package_env):
    """libpng, libtiff and OpenCV's log print about a damaged file on the process's standard error; the
    command's one-line error is all the user sees."""
    import cv2

    lp, rp = pair
    data = Path(lp).read_bytes()
    (tmp_path / "trunc.png").write_bytes(data[: len(data) // 2])
    (tmp_path / "header.png").write_bytes(data[:8])
    ok, tif = cv2.imencode(".tif", (np.random.default_rng(1).random((40, 64)) * 255).astype(np.uint8))
    (tmp_path / "trunc.tif").write_bytes(tif.tobytes()[: int(len(tif) * 0.7)])
    env, cwd = package_env
    for bad in ("trunc.png", "header.png", "trunc.tif"):
        r = subprocess.run([sys.executable, "-m", "cli.main", "match", str(lp), str(tmp_path / bad), "-o",
                            str(tmp_path / "d.pfm"), "--ndisp", "16"], cwd=cwd, env=env, capture_output=True,
                           text=True, timeout=300)
        lines = [ln for ln in r.stderr.splitlines() + r.stdout.splitlines() if ln.strip()]
        assert r.returncode == 1, (bad, r.stderr)
        assert len(lines) == 1 and lines[0].startswith("Error:") and bad in lines[0], (bad, lines)
    assert not (tmp_path / "d.pfm").exists()


def test_quiet_decoding_restores_stderr(capfd):
    from stereo.io._files import quiet_decoding

    with quiet_decoding():
        os.write(2, b"hidden\n")
    os.write(2, b"shown\n")
    with pytest.raises(RuntimeError):
        with quiet_decoding():
            raise RuntimeError("boom")
    os.write(2, b"again\n")
    err = capfd.readouterr().err
    assert "hidden" not in err and "shown" in err and "again" in err


def test_rig_with_an_incomplete_opencv_matrix_is_one_line(pair, tmp_path, no_compute):
    """A ROS camera_info YAML given as --rig: rectify and match name the file and the entry (no traceback)."""
    left, right = pair
    rig = tmp_path / "ros.yaml"
    rig.write_text("image_width: 64\nimage_height: 40\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                   "  data: [70, 0, 32, 0, 70, 20, 0, 0, 1]\n")
    before = listing(tmp_path)
    one_line_error(run("rectify", left, right, "--rig", rig, "-o", tmp_path / "out"),
                   "ros.yaml", "camera_matrix is not a complete opencv-matrix")
    one_line_error(run("match", left, right, "--rig", rig, "-o", tmp_path / "d.pfm"),
                   "ros.yaml", "camera_matrix is not a complete opencv-matrix")
    assert listing(tmp_path) == before


def test_quiet_decoding_from_threads_restores_stderr(capfd):
    """Decoders on several threads at once leave standard error and the warning filters as they were."""
    import threading
    import warnings

    from stereo.io._files import quiet_decoding

    filters = list(warnings.filters)

    def work():
        for _ in range(50):
            with quiet_decoding():
                os.write(2, b"hidden\n")

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    os.write(2, b"shown\n")
    err = capfd.readouterr().err
    assert "hidden" not in err and "shown" in err
    assert list(warnings.filters) == filters
