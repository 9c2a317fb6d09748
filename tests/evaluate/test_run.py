import json
import math

import cv2
import numpy as np
import pytest

from stereo.errors import FormatError, InputError
from stereo.evaluate.datasets import find_scenes
from stereo.evaluate.errormap import INVALID, PALETTE, error_map, write_error_map
from stereo.evaluate.run import evaluate_dataset, evaluate_scene, method_table, select_scenes
from stereo.evaluate.tables import format_table, to_csv, to_json, wide_rows


def _oracle(scene_gt_by_shape):
    """A method that returns the ground truth (looked up by image content) with a few invalid pixels."""
    def oracle(left, right, *, ndisp, min_disp):
        gt = scene_gt_by_shape[left.shape[:2]].copy()
        gt[np.isnan(gt)] = 1.0
        gt[0, 0] = np.nan
        return gt
    return oracle


def _shift(left, right, *, ndisp, min_disp):
    return np.full(left.shape[:2], 2.5, np.float32)


def test_evaluate_scene_rows(tmp_path, writer):
    writer.v2(tmp_path / "s", scale=8)
    (sc,) = find_scenes(tmp_path)
    rows = evaluate_scene(sc, {"oracle": _oracle({sc.gt.shape: sc.gt}), "const": _shift})
    assert [(r["method"], r["region"]) for r in rows] == [
        ("oracle", "nonocc"), ("oracle", "all"), ("oracle", "disc"),
        ("const", "nonocc"), ("const", "all"), ("const", "disc")]
    o = {r["region"]: r for r in rows if r["method"] == "oracle"}
    assert o["nonocc"]["value"] == 0.0 and o["nonocc"]["metric"] == "bad-1" and o["nonocc"]["error"] == ""
    # pixel (0, 0) is outside every region of the synthetic v2 masks, so the oracle is perfect
    assert o["all"]["invalid"] == 0.0 and o["all"]["time_s"] >= 0
    c = {r["region"]: r for r in rows if r["method"] == "const"}
    gt, m = sc.gt, sc.masks["nonocc"]
    expect = 100 * np.mean(np.abs(2.5 - gt[m]) > 1)
    assert c["nonocc"]["value"] == pytest.approx(expect)


def test_failing_methods_are_reported(tmp_path, writer):
    writer.mb2005(tmp_path / "s")
    (sc,) = find_scenes(tmp_path)

    def boom(left, right, *, ndisp, min_disp):
        raise RuntimeError("kaput")

    def wrong_shape(left, right, *, ndisp, min_disp):
        return np.zeros((3, 3))

    rows = evaluate_scene(sc, {"boom": boom, "wrong": wrong_shape, "ok": _shift})
    errs = {r["method"]: r["error"] for r in rows if r["error"]}
    assert "kaput" in errs["boom"] and "shape" in errs["wrong"]
    assert all(not r["error"] for r in rows if r["method"] == "ok")
    assert math.isnan([r for r in rows if r["method"] == "boom"][0]["value"])


def test_dataset_with_one_bad_scene(tmp_path, writer):
    root = tmp_path / "data"
    writer.v2(root / "good")
    writer.mb2005(root / "also_good")
    bad = writer.middeval3(root / "broken")
    (bad / "disp0GT.pfm").write_bytes(b"Pf\n64 40\n-1.0\n" + b"\0" * 10)  # truncated PFM
    out = tmp_path / "out"
    seen = []
    rows = evaluate_dataset(root, [_shift], out=out, callback=lambda s, r: seen.append(s.name))
    assert seen == ["also_good", "broken", "good"]
    broken = [r for r in rows if r["scene"] == "broken"]
    assert len(broken) == 1 and broken[0]["error"].startswith("cannot read scene")
    assert {r["scene"] for r in rows if not r["error"]} == {"good", "also_good"}
    assert (out / "good" / "_shift.pfm").is_file() and (out / "good" / "_shift-error.png").is_file()
    assert not (out / "broken").exists()
    for f in ("results.csv", "results.json", "results.md"):
        assert (out / f).is_file()
    data = json.loads((out / "results.json").read_text())
    assert len(data) == len(rows) and data[0]["scene"] == "also_good"
    # existing outputs are refused before anything runs, unless overwrite
    with pytest.raises(FormatError, match="already exists"):
        evaluate_dataset(root, [_shift], out=out)
    evaluate_dataset(root, [_shift], out=out, overwrite=True)


def test_dataset_where_no_scene_can_be_evaluated_writes_nothing(tmp_path, writer):
    writer.v2(tmp_path / "data" / "good")

    def boom(left, right, *, ndisp, min_disp):
        raise InputError("no")

    out = tmp_path / "out"
    rows = evaluate_dataset(tmp_path / "data", [boom], out=out)
    assert rows and all(r["error"] for r in rows)
    assert not out.exists()  # created for the run, removed again: nothing was written
    out.mkdir()
    evaluate_dataset(tmp_path / "data", [boom], out=out)
    assert list(out.iterdir()) == []


def test_select_scenes_and_method_table(tmp_path, writer):
    writer.v2(tmp_path / "a")
    writer.mb2005(tmp_path / "b")
    scs = find_scenes(tmp_path)
    assert [s.name for s in select_scenes(scs, ["a"])] == ["a"]
    assert [s.name for s in select_scenes(scs, ["middlebury-2005*"])] == ["b"]
    assert len(select_scenes(scs, None)) == 2
    with pytest.raises(InputError, match="no scene matches"):
        select_scenes(scs, ["zzz*"])
    with pytest.raises(InputError, match="at least one"):
        method_table({})
    with pytest.raises(InputError, match="callable"):
        method_table({"x": 3})


def _rows():
    base = dict(dataset="middlebury-v2", metric="bad-1", error="")
    return [
        dict(base, scene="a", method="m", region="nonocc", value=1.0, time_s=0.5),
        dict(base, scene="a", method="m", region="all", value=2.0, time_s=0.5),
        dict(base, scene="b", method="m", region="nonocc", value=3.0, time_s=1.5),
        dict(base, scene="b", method="m", region="all", value=float("inf"), time_s=1.5),
        dict(base, scene="c", method="m", region="", value=float("nan"), time_s=float("nan"), error="cannot read"),
    ]


def test_tables():
    header, lines = wide_rows(_rows())
    assert header == ["dataset", "scene", "method", "metric", "nonocc", "all", "time_s"]
    assert lines[0][4:] == [1.0, 2.0, 0.5]
    assert lines[2][4] == "error"
    mean = lines[3]
    assert mean[1] == "mean (2)" and mean[4] == 2.0 and mean[5] == 2.0 and mean[6] == 1.0  # inf skipped
    text = format_table(_rows())
    assert "error: c / m: cannot read" in text and "mean (2)" in text
    md = format_table(_rows(), markdown=True)
    assert md.startswith("| dataset | scene |") and "|---|" in md
    csv_text = to_csv(_rows())
    assert csv_text.splitlines()[0].startswith("dataset,scene,method,region,metric,value,time_s")
    assert len(csv_text.splitlines()) == 6
    js = json.loads(to_json(_rows()))
    assert js[3]["value"] is None and js[0]["value"] == 1.0


def test_error_map_colours(tmp_path):
    gt = np.array([[1.0, 1.0, 1.0, np.nan, 1.0]])
    pred = np.array([[1.0, 1.75, 2.5, 1.0, np.nan]])
    img = error_map(pred, gt, threshold=1.0)
    assert img.dtype == np.uint8 and img.shape == (1, 5, 3)
    assert (img[0, 0] == PALETTE[0]).all()  # no error: darkest blue
    assert (img[0, 1] == PALETTE[3]).all()  # 0.75 x threshold: last blue
    assert (img[0, 2] == PALETTE[4]).all()  # 1.5 x threshold: first warm colour
    assert (img[0, 3] == 0).all() and (img[0, 4] == INVALID).all()
    dim = error_map(pred, gt, threshold=1.0, mask=np.array([[True, False, True, True, True]]))
    assert (dim[0, 1] < img[0, 1]).all() and (dim[0, 0] == img[0, 0]).all()
    p = write_error_map(tmp_path / "e.png", pred, gt)
    back = cv2.imread(str(p))[:, :, ::-1]
    assert np.array_equal(back, img)
    with pytest.raises(InputError, match="same size"):
        error_map(pred, gt[:, :3])
    with pytest.raises(InputError, match="threshold"):
        error_map(pred, gt, threshold=0)
