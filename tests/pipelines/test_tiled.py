"""Tiled matching: stitching against an untiled run, automatic tiling under a memory budget, refusals, and the
Dask scheduler (a real LocalCluster of two workers; skipped without dask[distributed])."""

from __future__ import annotations

import time

import numpy as np
import pytest

import stereo
from stereo.errors import InputError, ResourceError, StereoError
from stereo.pipelines import tiled
from stereo.pipelines.schedule import SchedulerError, check_scheduler, run_tasks

from ..conftest import random_dot_pair


@pytest.fixture(scope="module")
def steps_pair():
    """A 96x160 random-dot pair of three fronto-parallel steps (disparities 6, 11 and 17)."""
    d = np.full((96, 160), 6.0, np.float32)
    d[:, 60:] = 11.0
    d[30:70, 100:] = 17.0
    left, right = random_dot_pair(d, seed=3)
    return left, right, d


def _agree(a, b, tol):
    both = np.isnan(a) & np.isnan(b)
    return np.mean((np.abs(a - b) <= tol) | both)


def test_local_method_in_tiny_tiles_equals_untiled_exactly(steps_pair):
    """WTA over census is local: with margins of the window (and the range, across columns) every tile's
    interior is the untiled map's, and the whole-map steps (speckles, median) run on the stitched map."""
    left, right, _ = steps_pair
    kw = dict(ndisp=24, cost="census", window=5, optimizer="wta", speckle_size=20, median=3)
    whole = stereo.match(left, right, tile=False, **kw)
    tiles = stereo.match(left, right, tile="20x36", **kw)
    assert tiles.options["tiles"] == 5 * 5 and tiles.options["tile"] == (20, 32)  # near-equal, at most 20x36
    np.testing.assert_array_equal(tiles.disparity, whole.disparity)


def test_sgm_in_tiny_tiles_stays_close_to_untiled(steps_pair):
    left, right, gt = steps_pair
    whole = stereo.match(left, right, ndisp=24, tile=False)
    tiles = stereo.match(left, right, ndisp=24, tile="16x32")
    assert tiles.options["tiles"] > 20
    assert _agree(tiles.disparity, whole.disparity, 1.0) > 0.995
    inner = (slice(8, -8), slice(30, -8))
    err = np.abs(tiles.disparity[inner] - gt[inner])
    assert np.nanmean(err > 1) < 0.02


def test_full_width_bands_equal_untiled_for_dp(steps_pair):
    """Scanline DP sees one row at a time: bands (full width) with window margins change nothing."""
    left, right, _ = steps_pair
    kw = dict(ndisp=24, optimizer="dp", cost="census", window=5)
    whole = stereo.match(left, right, tile=False, **kw)
    bands = stereo.match(left, right, tile=(10, 160), **kw)
    np.testing.assert_array_equal(bands.disparity, whole.disparity)
    with pytest.raises(InputError, match="full-width bands"):
        stereo.match(left, right, tile=(10, 40), **kw)


def test_memory_budget_triggers_tiling():
    d = np.full((640, 96), 5.0, np.float32)
    d[200:400, 40:] = 9.0
    left, right = random_dot_pair(d, seed=5)
    opts = dict(stereo.pipelines.match.PRESETS["default"], optimizer="sgm", paths=4)
    one_piece = tiled.estimate_memory(640, 96, 16, opts)
    budget = one_piece * 3 // 4
    res = stereo.match(left, right, ndisp=16, max_memory=budget)
    assert res.options["tiles"] > 1 and res.options["tile"][1] == 96  # full-width bands
    assert tiled.estimate_memory(*_outer(res), 16, opts) <= budget
    whole = stereo.match(left, right, ndisp=16, max_memory=2 * one_piece)
    assert "tiles" not in whole.options
    assert _agree(res.disparity, whole.disparity, 1.0) > 0.995


def _outer(res):
    th, tw = res.options["tile"]
    my, _ = res.options["margin"]
    return th + 2 * my, tw


def test_too_small_budget_is_refused_with_the_option_that_fits(steps_pair):
    left, right, _ = steps_pair
    with pytest.raises(ResourceError, match=r"iB.*--max-memory [0-9.]+[MG] "):
        stereo.match(left, right, ndisp=24, max_memory="64K")


@pytest.mark.parametrize("tile,msg", [("0x32", "positive"), ("-4x8", "positive"), ("abc", "HxW"),
                                      ("97x32", "larger than the image"), ((16, 161), "larger than the image")])
def test_bad_tiles_are_refused(steps_pair, tile, msg):
    left, right, _ = steps_pair
    with pytest.raises(InputError, match=msg):
        stereo.match(left, right, ndisp=24, tile=tile)


@pytest.mark.parametrize("text,expected", [("3G", 3 << 30), ("512MiB", 512 << 20), ("2.5e9", 2_500_000_000),
                                           (1024, 1024), ("1.5 GB", int(1.5 * 2**30))])
def test_parse_size(text, expected):
    assert tiled.parse_size(text) == expected


@pytest.mark.parametrize("text", ["0", "-1G", "lots", "nanG"])
def test_parse_size_refuses(text):
    with pytest.raises(InputError, match="max_memory"):
        tiled.parse_size(text)


def test_tiles_cover_the_image_once():
    opts = dict(stereo.pipelines.match.PRESETS["default"], optimizer="sgm", paths=4)
    plan = tiled.plan_tiles(301, 517, 3, 40, opts, tile="64x100")
    cover = np.zeros((301, 517), int)
    for t in plan.tiles:
        cover[t.rows[0]:t.rows[1], t.cols[0]:t.cols[1]] += 1
        assert t.outer_rows[0] <= t.rows[0] and t.outer_rows[1] >= t.rows[1]
        assert t.outer_cols[0] <= t.cols[0] and t.outer_cols[1] >= t.cols[1]
    assert (cover == 1).all()


def test_progress_counts_tiles(steps_pair):
    left, right, _ = steps_pair
    seen = []
    stereo.match(left, right, ndisp=24, tile="48x160", progress=lambda d, t, lab: seen.append((d, t, lab)))
    assert seen[0] == (0, 2, "tile") and seen[-1] == (2, 2, "tile")


def test_uint8_pair_gives_the_float_result(steps_pair):
    left, right, _ = steps_pair
    l8, r8 = np.rint(left).astype(np.uint8), np.rint(right).astype(np.uint8)
    a = stereo.match(l8, r8, ndisp=24, tile="32x160").disparity
    b = stereo.match(l8.astype(np.float32), r8.astype(np.float32), ndisp=24, tile="32x160").disparity
    np.testing.assert_array_equal(a, b)


# ------------------------------------------------------------------------------------------ scheduler

@pytest.mark.parametrize("bad", ["thread", "", "http://x", 3])
def test_bad_scheduler_names(bad):
    with pytest.raises(InputError, match="scheduler"):
        check_scheduler(bad)


def test_serial_run_tasks_keeps_order_and_reports():
    seen = []
    assert run_tasks(abs, [-3, 2, -1], progress=lambda d, t, lab: seen.append(d)) == [3, 2, 1]
    assert seen == [0, 1, 2, 3]


def test_unreachable_scheduler_is_one_error_within_seconds():
    pytest.importorskip("distributed")
    t0 = time.perf_counter()
    with pytest.raises(SchedulerError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        run_tasks(abs, [1, 2], scheduler="tcp://127.0.0.1:9")
    assert time.perf_counter() - t0 < 15


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    import logging

    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                 dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    yield c
    c.close()


def test_local_cluster_tiles_equal_serial_bytes(steps_pair, cluster, tmp_path):
    """A real LocalCluster of two worker processes, tiles sent as pixels (arrays) and by path (files the
    workers see): the same bytes as the serial run."""
    from stereo.io.images import write_image

    left, right, _ = steps_pair
    l8, r8 = np.rint(left).astype(np.uint8), np.rint(right).astype(np.uint8)
    serial = stereo.match(l8, r8, ndisp=24, tile="24x64")
    dask = stereo.match(l8, r8, ndisp=24, tile="24x64", scheduler=cluster.scheduler_address)
    assert dask.options["images"] == "pixels"
    assert serial.disparity.tobytes() == dask.disparity.tobytes()
    lp, rp = write_image(tmp_path / "l.png", l8), write_image(tmp_path / "r.png", r8)
    by_path = stereo.match(str(lp), str(rp), ndisp=24, tile="24x64", scheduler=cluster.scheduler_address)
    assert by_path.options["images"] == "path"
    assert serial.disparity.tobytes() == by_path.disparity.tobytes()


def test_dask_worker_errors_are_stereo_errors(cluster):
    # the task function must be importable by the workers: test modules are not (--import-mode=importlib),
    # so a standard-library function that raises on this input (math.log(0): ValueError) stands in
    import math

    with pytest.raises(StereoError):
        run_tasks(math.log, [0], scheduler=cluster.scheduler_address)


def test_without_dask_the_error_names_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(SchedulerError, match=r'pip install "\.\[dask\]"'):
        run_tasks(abs, [1], scheduler="processes")
    assert run_tasks(abs, [-1]) == [1]  # the default needs no Dask
