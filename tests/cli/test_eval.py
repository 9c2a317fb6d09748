import json

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main


def _run(*args):
    return CliRunner().invoke(main, ["eval", *map(str, args)], catch_exceptions=False)


def _pfm(path, a):
    from stereo.io.disparity import write_pfm

    write_pfm(path, np.where(np.isfinite(a), a, np.inf).astype(np.float32))
    return path


@pytest.fixture
def maps(tmp_path):
    gt = np.full((4, 5), 2.0)
    gt[0, 0] = np.nan
    pred = gt.copy()
    pred[1, :] += 1.5  # 5 bad-1 pixels
    pred[2, 0] = np.nan  # 1 invalid
    mask = np.zeros((4, 5), np.uint8)
    mask[1:3, :] = 255
    cv2.imwrite(str(tmp_path / "nonocc.png"), mask)
    return _pfm(tmp_path / "pred.pfm", pred), _pfm(tmp_path / "gt.pfm", gt), tmp_path / "nonocc.png"


def test_single_map_table(maps):
    pred, gt, _ = maps
    r = _run(pred, gt)
    assert r.exit_code == 0, r.output
    head, row = r.stdout.splitlines()
    assert head.split()[:3] == ["region", "n", "bad-0.5"]
    vals = row.split()
    assert vals[0] == "all" and vals[1] == "19"
    assert float(vals[3]) == pytest.approx(100 * 6 / 19, abs=0.01)  # bad-1: 5 wrong + 1 invalid


def test_single_map_masks_thresholds_json(maps, tmp_path):
    pred, gt, mask = maps
    cv2.imwrite(str(tmp_path / "top.png"), np.pad(np.full((1, 5), 255, np.uint8), ((0, 3), (0, 0))))
    r = _run(pred, gt, "--mask", mask, "--mask", f"first={tmp_path / 'top.png'}", "--threshold", "1.25",
             "--format", "json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert [d["region"] for d in data] == ["nonocc", "first"]
    assert data[0]["n"] == 10 and data[0]["bad-1.25"] == pytest.approx(60.0) and data[0]["invalid"] == 10.0
    assert data[1]["n"] == 4 and data[1]["bad-1.25"] == 0.0
    assert "bad-1" not in data[0]
    r = _run(pred, gt, "--mask", mask, "--format", "csv")
    assert r.stdout.splitlines()[0].startswith("region,n,bad-0.5,bad-1,bad-2,bad-4,avg,rms")


def test_single_map_scales(tmp_path):
    gt = np.zeros((3, 4), np.uint8)
    gt[:, 1:] = 40  # 10 px at scale 4, column 0 unknown
    cv2.imwrite(str(tmp_path / "gt.pgm"), gt)
    pred = np.full((3, 4), 10 * 256, np.uint16)
    cv2.imwrite(str(tmp_path / "pred.png"), pred)
    r = _run(tmp_path / "pred.png", tmp_path / "gt.pgm", "--gt-scale", 4, "--format", "json")
    d = json.loads(r.stdout)[0]
    assert d["n"] == 9 and d["bad-0.5"] == 0.0
    r = _run(tmp_path / "pred.png", tmp_path / "gt.pgm", "--gt-scale", 4, "--pred-scale", 128, "--format", "json")
    assert json.loads(r.stdout)[0]["avg"] == pytest.approx(10.0)
    r = _run(tmp_path / "pred.png", tmp_path / "gt.pgm")  # 8-bit GT without a scale
    assert r.exit_code == 1 and "scale" in r.output


@pytest.mark.parametrize("case", ["missing_mask", "size", "corrupt_pfm", "missing_pred", "mask_size"])
def test_single_map_bad_input(maps, tmp_path, case):
    pred, gt, mask = maps
    args = [pred, gt]
    if case == "missing_mask":
        args += ["--mask", tmp_path / "nope.png"]
    elif case == "size":
        args = [_pfm(tmp_path / "small.pfm", np.zeros((2, 2))), gt]
    elif case == "corrupt_pfm":
        (tmp_path / "bad.pfm").write_bytes(b"Pf\n5 4\n-1.0\n\x00\x01")
        args = [tmp_path / "bad.pfm", gt]
    elif case == "missing_pred":
        args = [tmp_path / "none.pfm", gt]
    elif case == "mask_size":
        cv2.imwrite(str(tmp_path / "m.png"), np.zeros((9, 9), np.uint8))
        args += ["--mask", tmp_path / "m.png"]
    r = _run(*args)
    assert r.exit_code == 1, r.output
    assert r.output.startswith("Error: ") and len(r.output.strip().splitlines()) == 1
    assert "Traceback" not in r.output


def _one_line_error(r, *words):
    assert r.exit_code == 1, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), r.output  # nothing printed before the refusal
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def test_single_map_confidence(maps, tmp_path):
    pred, gt, _ = maps
    c = np.full((4, 5), 0.5, np.float32)
    c[0, 1] = 1.0
    np.save(tmp_path / "c.npy", c)
    r = _run(pred, gt, "--confidence", tmp_path / "c.npy")
    assert r.exit_code == 0, r.output
    assert r.stdout.splitlines()[-1].startswith("confidence all bad-2: AUC ") and "over 18 pixels" in r.stdout


@pytest.mark.parametrize("case, words", [("all_nan", ("no pixel with a confidence",)),
                                         ("size", ("is 3x2 but GT is 5x4",)),
                                         ("negative", ("from -0.5 to 0.5", "[0, 1]")),
                                         ("above_one", ("from 0.5 to 2", "[0, 1]")),
                                         ("no_prediction", ("no pixel has a confidence, a disparity in PRED",))])
def test_single_map_confidence_bad_input(maps, tmp_path, case, words):
    pred, gt, _ = maps
    c = np.full((4, 5), 0.5, np.float32)
    if case == "all_nan":
        c[:] = np.nan
    elif case == "size":
        c = np.full((2, 3), 0.5, np.float32)
    elif case == "negative":
        c[0, 0] = -0.5
    elif case == "above_one":
        c[1, 1] = 2.0
    elif case == "no_prediction":
        pred = _pfm(tmp_path / "none.pfm", np.full((4, 5), np.nan))
    np.save(tmp_path / "c.npy", c)
    _one_line_error(_run(pred, gt, "--confidence", tmp_path / "c.npy"), "--confidence", *words)


def test_single_map_mask_is_checked_against_the_pixel_limit_before_decoding(maps, tmp_path):
    import struct
    import zlib

    pred, gt, _ = maps

    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xFFFFFFFF)

    bomb = tmp_path / "bomb.png"  # declares 20000x20000 8-bit gray pixels (400 MB decoded) in a few bytes
    bomb.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 20000, 20000, 8, 0, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(b"\x00" * 1000)) + chunk(b"IEND", b""))
    line = _one_line_error(_run(pred, gt, "--mask", bomb), "mask file", "declares 20000x20000", "--max-pixels")
    assert "scene" not in line
    # --max-pixels applies to PRED GT too, and to the masks
    cv2.imwrite(str(tmp_path / "big.png"), np.zeros((10, 10), np.uint8))
    line = _one_line_error(_run(pred, gt, "--mask", tmp_path / "big.png", "--max-pixels", 50),
                           "mask file", "declares 10x10 = 100 pixels", "limit of 50")
    assert _run(pred, gt, "--max-pixels", 50).exit_code == 0


def test_usage_errors(maps, tmp_path):
    pred, gt, _ = maps
    assert _run().exit_code == 2
    assert _run(pred).exit_code == 2
    assert _run(pred, gt, "--dataset", tmp_path).exit_code == 2
    assert _run("--dataset", tmp_path, "--only-compare").exit_code == 2
    assert _run("--dataset", tmp_path, "--compare", "opencv-xyz").exit_code == 2
    for bad in (",,", "", "opencv-bm,", "opencv-bm,,opencv-sgbm"):
        r = _run("--dataset", tmp_path, "--compare", bad)
        assert r.exit_code == 2 and "Invalid value for --compare: empty method name" in r.output, r.output
    for bad in ("=m.png", "name="):
        r = _run(pred, gt, "--mask", bad)
        assert r.exit_code == 2 and "Invalid value for --mask: expected NAME=FILE or FILE" in r.output, r.output
    # the options of a dataset run are refused with one map, not ignored
    for extra, named in ((["--out", tmp_path / "o"], "--out"), (["--compare", "opencv-bm"], "--compare"),
                         (["--scene", "x*"], "--scene"), (["--preset", "fast", "--window", "5"], "--preset, --window")):
        r = _run(pred, gt, *extra)
        assert r.exit_code == 2 and f"{named} appl" in r.output and "to --dataset, not to PRED GT" in r.output, r.output
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------------------ datasets
def _scene_pair(h=48, w=96, d=5, seed=0):
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + d, 3)).astype(np.float32), (3, 3), 0.7)
    left = np.rint(base[:, :w]).astype(np.uint8)
    right = np.rint(base[:, d:d + w]).astype(np.uint8)
    gt = np.full((h, w), float(d))
    return left, right, gt


def _write_dataset(root, bad=False):
    left, right, gt = _scene_pair()
    for name in ("one", "two"):
        f = root / "v2" / name
        f.mkdir(parents=True)
        cv2.imwrite(str(f / "imL.png"), left[:, :, ::-1])
        cv2.imwrite(str(f / "imR.png"), right[:, :, ::-1])
        cv2.imwrite(str(f / "groundtruth.png"), (gt * 8).astype(np.uint8))
        (f / "info.txt").write_text("8\n16\n")
    if bad:
        f = root / "mid" / "broken"
        f.mkdir(parents=True)
        cv2.imwrite(str(f / "im0.png"), left)
        cv2.imwrite(str(f / "im1.png"), right)
        (f / "disp0GT.pfm").write_bytes(b"Pf\n96 48\n-1.0\n" + b"\x00" * 32)
    return root


def test_dataset_with_baselines(tmp_path):
    root = _write_dataset(tmp_path / "data")
    out = tmp_path / "out"
    r = _run("--dataset", root, "--compare", "opencv-sgbm,opencv-bm", "--only-compare", "--fill", "--out", out)
    assert r.exit_code == 0, r.output
    lines = [ln.split() for ln in r.stdout.splitlines() if ln.strip()]
    assert lines[0] == ["dataset", "scene", "method", "metric", "nonocc", "all", "disc", "time_s"]
    body = lines[1:]
    assert [tuple(ln[1:3]) for ln in body[:4]] == [("v2/one", "opencv-sgbm"), ("v2/one", "opencv-bm"),
                                                  ("v2/two", "opencv-sgbm"), ("v2/two", "opencv-bm")]
    assert [tuple(ln[1:4]) for ln in body[4:]] == [("mean", "(2)", "opencv-sgbm"), ("mean", "(2)", "opencv-bm")]
    sgbm_all = float(body[0][5])
    assert sgbm_all < 15.0  # dense SGBM on a constant 5 px shift (the filled left border is the error)
    for f in ("results.csv", "results.json", "results.md"):
        assert (out / f).is_file()
    for m in ("opencv-sgbm", "opencv-bm"):
        assert (out / "v2" / "one" / f"{m}.pfm").is_file() and (out / "v2" / "one" / f"{m}-error.png").is_file()
    rows = json.loads((out / "results.json").read_text())
    assert {r["method"] for r in rows} == {"opencv-sgbm", "opencv-bm"} and len(rows) == 2 * 2 * 3
    # a second run refuses to overwrite, before matching anything
    r = _run("--dataset", root, "--compare", "opencv-bm", "--only-compare", "--out", out)
    assert r.exit_code == 1 and "exist already" in r.output and "--overwrite" in r.output
    r = _run("--dataset", root, "--compare", "opencv-bm", "--only-compare", "--out", out, "--overwrite",
             "--format", "csv", "--scene", "v2/two")
    assert r.exit_code == 0 and r.stdout.splitlines()[0].startswith("dataset,scene,method,region")
    assert {ln.split(",")[1] for ln in r.stdout.splitlines()[1:]} == {"v2/two"}


def test_dataset_compare_sgbm3way_and_unknown_peer(tmp_path):
    root = _write_dataset(tmp_path / "data")
    r = _run("--dataset", root, "--compare", "opencv-sgbm3way", "--only-compare", "--fill", "--format", "json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert {x["method"] for x in rows} == {"opencv-sgbm3way"}
    per_scene = [x for x in rows if x["region"] == "all" and x["scene"].startswith("v2/")]
    assert len(per_scene) == 2 and all(x["value"] < 15.0 for x in per_scene)  # constant 5 px shift, dense
    r = _run("--dataset", root, "--compare", "opencv-sgbm4way", "--only-compare")
    assert r.exit_code != 0 and "opencv-sgbm4way" in r.output and "opencv-sgbm3way" in r.output


def test_dataset_one_bad_scene_reported(tmp_path):
    root = _write_dataset(tmp_path / "data", bad=True)
    r = _run("--dataset", root, "--compare", "opencv-bm", "--only-compare", "--format", "json")
    # the other scenes are still scored and printed, but the run fails with one line naming the broken scene
    assert r.exit_code == 1, r.output
    err = [ln for ln in r.stderr.splitlines() if ln.startswith("Error:")]
    assert len(err) == 1 and r.stderr.strip().splitlines()[-1] == err[0], r.stderr
    assert "1 of 3 scene(s) could not be evaluated" in err[0] and "mid/broken" in err[0]
    rows = json.loads(r.stdout)
    bad = [x for x in rows if x["scene"] == "mid/broken"]
    assert len(bad) == 1 and "cannot read scene" in bad[0]["error"]
    assert sum(1 for x in rows if not x["error"]) == 2 * 3  # both good scenes, 3 regions each


def test_dataset_incomplete_scene_is_reported(tmp_path):
    root = _write_dataset(tmp_path / "data")
    (root / "v2" / "two" / "imR.png").unlink()
    r = _run("--dataset", root, "--compare", "opencv-bm", "--only-compare", "--format", "json")
    assert r.exit_code == 1, r.output  # like a corrupt ground truth: an error row, and the run fails
    err = [ln for ln in r.stderr.splitlines() if ln.startswith("Error:")]
    assert len(err) == 1 and "1 of 2 scene(s) could not be evaluated" in err[0] and "imR.png" in err[0], r.stderr
    rows = json.loads(r.stdout)
    bad = [x for x in rows if x["scene"] == "v2/two"]
    assert len(bad) == 1 and "cannot read scene" in bad[0]["error"] and "imR.png" in bad[0]["error"]
    assert sum(1 for x in rows if not x["error"]) == 3


def test_dataset_refuses_bad_match_options_before_any_scene(tmp_path):
    root = _write_dataset(tmp_path / "data")
    out = tmp_path / "out"
    for opts, words in ((["--window", 4], ("census window", "odd", "4")),
                        (["--preset", "fast", "--window", "5x4"], ("census window", "odd")),
                        (["--cost", "sad", "--window", 53], ("window", "at most 51")),
                        (["--iterations", 3], ("iterations", "patchmatch"))):
        _one_line_error(_run("--dataset", root, *opts, "--out", out), *words)
        assert not out.exists()
    out.mkdir()
    (out / "results.csv").write_text("good results")
    _one_line_error(_run("--dataset", root, "--window", 4, "--out", out, "--overwrite"), "census window")
    assert [p.name for p in out.iterdir()] == ["results.csv"] and (out / "results.csv").read_text() == "good results"


def test_dataset_where_no_scene_can_be_evaluated_writes_nothing(tmp_path):
    root = _write_dataset(tmp_path / "data", bad=True)
    out = tmp_path / "out"
    args = ("--dataset", root, "--compare", "opencv-bm", "--only-compare", "--scene", "mid/*", "--out", out)
    r = _run(*args)
    assert r.exit_code == 1 and "no scene could be evaluated" in r.output and "wrote" not in r.output, r.output
    assert not out.exists()
    out.mkdir()
    r = _run(*args)
    assert r.exit_code == 1 and list(out.iterdir()) == []


def test_dataset_dangling_symlink_output_is_refused_up_front(tmp_path):
    import os

    root = _write_dataset(tmp_path / "data")
    out = tmp_path / "out"
    out.mkdir()
    os.symlink("/nonexistent/results.csv", out / "results.csv")
    _one_line_error(_run("--dataset", root, "--compare", "opencv-bm", "--only-compare", "--out", out),
                    "exist already", "results.csv", "--overwrite")
    assert [p.name for p in out.iterdir()] == ["results.csv"] and (out / "results.csv").is_symlink()


def test_dataset_without_scenes(tmp_path):
    (tmp_path / "empty").mkdir()
    r = _run("--dataset", tmp_path / "empty", "--compare", "opencv-bm", "--only-compare")
    assert r.exit_code == 1 and "no recognisable stereo scene" in r.output
    r = _run("--dataset", tmp_path / "missing", "--compare", "opencv-bm", "--only-compare")
    assert r.exit_code == 1 and "not found" in r.output


def _match_works():
    try:
        import stereo

        left, right, _ = _scene_pair(h=24, w=48)
        stereo.match(left.astype(np.float32), right.astype(np.float32), ndisp=8, preset="fast")
        return True
    except (ImportError, AttributeError, NotImplementedError):
        return False


def test_dataset_with_our_preset(tmp_path):
    if not _match_works():
        pytest.skip("stereo.pipelines.match is not usable yet")
    root = _write_dataset(tmp_path / "data")
    r = _run("--dataset", root, "--preset", "fast", "--compare", "opencv-sgbm", "--fill", "--format", "json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert {x["method"] for x in rows} == {"fast", "opencv-sgbm"}
    ours = [x for x in rows if x["method"] == "fast" and x["region"] == "all"]
    assert all(not x["error"] for x in ours) and all(x["value"] < 20 for x in ours)
