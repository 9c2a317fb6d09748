"""`--tile`, `--max-memory` and `--scheduler` on the commands: one-line errors, tiled output, and the Dask
runs (a local cluster of worker processes) equal to the serial ones. Dask tests skip without dask[distributed]."""

from __future__ import annotations

import csv
import io
import time

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main

from ..conftest import random_dot_pair


@pytest.fixture(scope="module")
def pair_files(tmp_path_factory):
    from stereo.io.images import write_image

    d = np.full((80, 120), 5.0, np.float32)
    d[20:60, 50:] = 12.0
    left, right = random_dot_pair(d, seed=7)
    folder = tmp_path_factory.mktemp("pair")
    lp = write_image(folder / "l.png", np.rint(left).astype(np.uint8))
    rp = write_image(folder / "r.png", np.rint(right).astype(np.uint8))
    return lp, rp


def _run(*args):
    return CliRunner().invoke(main, [*map(str, args)])


def _usage_error(r, option, msg):
    """A value the option's parser refuses: click's usage error (exit 2) naming the option and the reason."""
    assert r.exit_code == 2 and f"Invalid value for '{option}'" in r.output and msg in r.output, r.output
    assert r.output.strip().splitlines()[-1].startswith("Error:"), r.output


@pytest.mark.parametrize("tile,code,msg", [("0x32", 2, "positive"), ("-8x8", 2, "positive"),
                                           ("81x32", 1, "larger than the image"),
                                           ("32x121", 1, "larger than the image"), ("big", 2, "HxW")])
def test_bad_tile(pair_files, tmp_path, tile, code, msg):
    lp, rp = pair_files
    r = _run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 16, "--tile", tile)
    if code == 2:  # malformed: refused while the command line is read
        _usage_error(r, "--tile", msg)
    else:  # well-formed, but not for this image: a one-line error
        assert r.exit_code == 1 and msg in r.output and len(r.output.strip().splitlines()) == 1, r.output
    assert not (tmp_path / "d.pfm").exists()


@pytest.mark.parametrize("size", ["0", "-3G", "much"])
def test_bad_max_memory_is_a_usage_error(pair_files, tmp_path, size):
    lp, rp = pair_files
    r = _run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 16, "--max-memory", size)
    _usage_error(r, "--max-memory", "--max-memory")


def test_tiled_match_writes_the_library_result(pair_files, tmp_path):
    import stereo
    from stereo.io.disparity import read_pfm

    lp, rp = pair_files
    r = _run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 16, "--tile", "24x40")
    assert r.exit_code == 0, r.output
    assert "12 tiles of 20x40" in r.output  # 80x120 in near-equal tiles of at most 24x40
    got, _ = read_pfm(tmp_path / "d.pfm")
    want = stereo.match(str(lp), str(rp), ndisp=16, tile=(24, 40)).disparity
    np.testing.assert_array_equal(np.where(np.isfinite(got), got, np.nan), want)


def test_too_small_memory_is_refused_with_the_option(pair_files, tmp_path):
    lp, rp = pair_files
    r = _run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 16, "--max-memory", "100K")
    assert r.exit_code == 1 and "--max-memory" in r.output and "iB" in r.output, r.output


def test_bad_scheduler_is_a_usage_error(pair_files, tmp_path):
    lp, rp = pair_files
    r = _run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 16, "--scheduler", "cluster")
    assert r.exit_code == 2 and "--scheduler" in r.output


def test_unreachable_scheduler_is_one_line_within_seconds(pair_files, tmp_path):
    pytest.importorskip("distributed")
    lp, rp = pair_files
    t0 = time.perf_counter()
    r = _run("match", lp, rp, "-o", tmp_path / "d.pfm", "--ndisp", 16, "--tile", "40x120", "--scheduler",
             "tcp://127.0.0.1:9")
    assert time.perf_counter() - t0 < 20
    assert r.exit_code == 1 and "cannot reach the Dask scheduler" in r.output, r.output
    assert len(r.output.strip().splitlines()) == 1


def test_match_on_local_processes_equals_serial(pair_files, tmp_path):
    pytest.importorskip("distributed")
    lp, rp = pair_files
    a, b = tmp_path / "a.pfm", tmp_path / "b.pfm"
    assert _run("match", lp, rp, "-o", a, "--ndisp", 16, "--tile", "40x120").exit_code == 0
    r = _run("match", lp, rp, "-o", b, "--ndisp", 16, "--tile", "40x120", "--scheduler", "processes")
    assert r.exit_code == 0, r.output
    assert a.read_bytes() == b.read_bytes()


def _no_times(text):
    rows = list(csv.reader(io.StringIO(text)))
    keep = [i for i, h in enumerate(rows[0]) if h != "time_s"]
    return [[r[i] for i in keep] for r in rows]


def test_eval_on_local_processes_equals_serial(shared_data):
    pytest.importorskip("distributed")
    root = shared_data / "middlebury2005_2006"
    args = ("eval", "--dataset", root, "--scene", "Cloth1", "--scene", "Rocks2", "--preset", "fast", "--format", "csv",
            "-q")
    serial = _run(*args)
    dask = _run(*args, "--scheduler", "processes")
    assert serial.exit_code == 0 and dask.exit_code == 0, dask.output
    assert len(_no_times(serial.stdout)) > 2
    assert _no_times(serial.stdout) == _no_times(dask.stdout)


def test_sweep_all_on_local_processes_equals_serial(tmp_path):
    pytest.importorskip("distributed")
    import imageio.v3 as iio

    from stereo.geometry.synthetic import make_scene
    from stereo.io.cameras import write_cameras_json

    s = make_scene(views=3, width=64, height=48)
    for k, img in s.images.items():
        iio.imwrite(tmp_path / k, np.clip(np.rint(img), 0, 255).astype(np.uint8))
    write_cameras_json(tmp_path / "cameras.json", s.cameras)
    outs = {}
    for sched in ("threads", "processes"):
        outs[sched] = tmp_path / sched
        r = _run("sweep", "--cameras", tmp_path / "cameras.json", "--all", "-o", outs[sched], "--depth-range", 5, 14,
                 "--planes", 16, "--scheduler", sched, "-q")
        assert r.exit_code == 0, r.output
    for k in s.images:
        name = k.rsplit(".", 1)[0] + ".pfm"
        assert (outs["threads"] / name).read_bytes() == (outs["processes"] / name).read_bytes()
