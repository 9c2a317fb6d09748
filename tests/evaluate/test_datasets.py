
import re

import cv2
import numpy as np
import pytest

from stereo.errors import FormatError
from stereo.evaluate.datasets import find_scenes, load_scene, read_mask


def _known_equal(a, b):
    return np.array_equal(np.isfinite(a), np.isfinite(b)) and np.allclose(a[np.isfinite(a)], b[np.isfinite(b)])


def test_v2_layout(tmp_path, writer):
    writer.v2(tmp_path / "teddy", scale=8)
    (sc,) = find_scenes(tmp_path)
    assert sc.name == "teddy" and sc.kind == "middlebury-v2" and sc.gt_scale == 8 and sc.metric == "bad-1"
    assert sc.left.dtype == np.float32 and sc.left.shape == writer.left.shape
    assert np.array_equal(sc.left, writer.left.astype(np.float32))
    assert _known_equal(sc.gt, writer.dl)
    assert set(sc.masks) == {"nonocc", "all", "disc"} and sc.derived == ()
    assert sc.masks["nonocc"].sum() == (40 - 4) * (64 - 10)
    assert sc.masks["disc"].sum() == 100  # 255 only; 128 = other non-occluded pixels
    assert sc.ndisp == 12  # info.txt line 2 covers the GT maximum 7 px
    assert sc.min_disp == 0


def test_v2_missing_disc_mask_is_derived(tmp_path, writer):
    d = writer.v2(tmp_path / "s", scale=8)
    (d / "disc.png").unlink()
    (sc,) = find_scenes(tmp_path)
    assert sc.derived == ("disc",) and sc.masks["disc"].any()
    assert not (sc.masks["disc"] & ~sc.masks["nonocc"]).any()


def test_2001_layout_named_and_photometric_scale(tmp_path, writer):
    writer.mb2001(tmp_path / "venus", scale=8)
    writer.mb2001(tmp_path / "unknown_a", scale=4, ext=".png")
    writer.mb2001(tmp_path / "unknown_b", scale=8, right_gt=False)
    scs = {s.name: s for s in find_scenes(tmp_path)}
    assert scs["venus"].gt_scale == 8 and scs["venus"].kind == "middlebury-2001"
    assert scs["unknown_a"].gt_scale == 4 and scs["unknown_a"].kind == "middlebury-2003"
    assert scs["unknown_b"].gt_scale == 8
    for s in scs.values():
        assert _known_equal(s.gt, writer.dl)
        assert s.derived == ("nonocc", "all", "disc")
        assert s.ndisp == 16  # ceil(7) + 1 rounded up to a multiple of 16
    # the background strip left of the square (starts at column 21; fg 7 - bg 3 = 4 px) is occluded: the
    # left-right GT check (venus) sees all 4 columns, the forward warp (unknown_b) counts the tie at column 17
    # (same right-view column as the square's first pixel) as visible
    occ_lr = scs["venus"].masks["all"] & ~scs["venus"].masks["nonocc"]
    occ_fw = scs["unknown_b"].masks["all"] & ~scs["unknown_b"].masks["nonocc"]
    assert np.flatnonzero(occ_lr[20, 4:40]).tolist() == [13, 14, 15, 16]
    assert np.flatnonzero(occ_fw[20, 4:40]).tolist() == [14, 15, 16]


def test_tsukuba_layout(tmp_path, writer):
    writer.tsukuba(tmp_path / "tsukuba")
    (sc,) = find_scenes(tmp_path)
    assert sc.kind == "middlebury-2001" and sc.gt_scale == 16 and sc.files["right"].name == "scene1.row3.col4.ppm"
    assert _known_equal(sc.gt, writer.dl)


def test_2005_layout(tmp_path, writer):
    writer.mb2005(tmp_path / "Books")
    (sc,) = find_scenes(tmp_path)
    assert sc.kind == "middlebury-2005-2006" and sc.gt_scale == 3
    assert np.allclose(sc.gt[np.isfinite(sc.gt)], np.rint(writer.dl * 3)[np.isfinite(sc.gt)] / 3)
    assert sc.gt_right is not None and sc.masks["nonocc"].sum() < sc.masks["all"].sum()


def test_middeval3_layout(tmp_path, writer):
    writer.middeval3(tmp_path / "trainingQ" / "Toy", ndisp=24)
    (sc,) = find_scenes(tmp_path)
    assert sc.name == "trainingQ/Toy" and sc.kind == "middeval3" and sc.metric == "bad-2"
    assert np.isnan(sc.gt[0]).all() and np.allclose(sc.gt[1:], writer.dl[1:])
    assert sc.ndisp == 24 and sc.calib.ndisp == 24
    assert sc.masks["nonocc"].sum() == 39 * 56 and sc.masks["all"].sum() == 39 * 64
    assert sc.derived == ("disc",)


def test_middeval3_without_mask_derives_regions(tmp_path, writer):
    writer.middeval3(tmp_path / "Toy", mask=False)
    (sc,) = find_scenes(tmp_path)
    assert sc.derived == ("nonocc", "all", "disc")


@pytest.mark.parametrize("year", [2012, 2015])
def test_kitti_layouts(tmp_path, writer, year):
    writer.kitti(tmp_path / f"kitti{year}" / "training", year=year)
    scs = find_scenes(tmp_path)
    assert [s.name for s in scs] == [f"kitti{year}/training/000000", f"kitti{year}/training/000001"]
    sc = scs[0]
    assert sc.kind == f"kitti-{year}" and sc.metric == "D1" and sc.gt_scale == 256
    assert set(sc.masks) == {"nonocc", "all"}
    assert np.isnan(sc.gt[::3]).all() and np.allclose(sc.gt[1::3], writer.dl[1::3])
    if year == 2012:
        assert sc.derived == () and not sc.masks["nonocc"][:, :6].any()
    else:
        assert sc.derived == ("nonocc",)


def test_find_scenes_recurses_over_mixed_layouts(tmp_path, writer):
    writer.v2(tmp_path / "v2" / "a")
    writer.mb2005(tmp_path / "2005" / "b")
    writer.kitti(tmp_path / "k" / "training", frames=("000003",))
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "readme.txt").write_text("nothing here")
    scs = find_scenes(tmp_path)
    assert [(s.name, s.kind) for s in scs] == [("2005/b", "middlebury-2005-2006"),
                                              ("k/training/000003", "kitti-2012"), ("v2/a", "middlebury-v2")]
    assert load_scene(tmp_path / "v2" / "a").kind == "middlebury-v2"


def test_no_recognisable_scene(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "im2.png").write_bytes(b"")
    with pytest.raises(FormatError, match="no recognisable stereo scene"):
        find_scenes(tmp_path)
    with pytest.raises(FormatError, match="not found"):
        find_scenes(tmp_path / "missing")
    with pytest.raises(FormatError, match="not a folder"):
        find_scenes(tmp_path / "x" / "im2.png")
    with pytest.raises(FormatError, match="not a single stereo scene"):
        load_scene(tmp_path / "x")


@pytest.mark.parametrize("layout, remove, kind", [("v2", "imR.png", "middlebury-v2"),
                                                   ("v2", "groundtruth.png", "middlebury-v2"),
                                                   ("middeval3", "im0.png", "middeval3"),
                                                   ("mb2005", "view5.png", "middlebury-2005-2006"),
                                                   ("mb2001", "im2.ppm", "middlebury-2001"),
                                                   ("tsukuba", "scene1.row3.col4.ppm", "middlebury-2001")])
def test_incomplete_scene_folder_is_a_broken_scene(tmp_path, writer, layout, remove, kind):
    writer.v2(tmp_path / "good")
    d = getattr(writer, layout)(tmp_path / "part")
    (d / remove).unlink()
    scs = find_scenes(tmp_path)
    assert [(s.name, s.kind) for s in scs] == [("good", "middlebury-v2"), ("part", kind)]
    stem = remove.split(".")[0] if layout != "tsukuba" else "scene1.row3.col4"
    with pytest.raises(FormatError, match=rf"not found: .*part/{re.escape(stem)}\."):
        scs[1].load()
    assert load_scene(d).name == "part"


def test_folders_without_ground_truth_are_not_scenes(tmp_path, writer):
    d = writer.middeval3(tmp_path / "test_split")  # a benchmark's test scene: images, no ground truth
    for f in ("disp0GT.pfm", "mask0nocc.png"):
        (d / f).unlink()
    writer.v2(tmp_path / "good")
    (tmp_path / "masks").mkdir()
    cv2.imwrite(str(tmp_path / "masks" / "all.png"), np.zeros((4, 4), np.uint8))  # a mask alone is no scene
    assert [s.name for s in find_scenes(tmp_path)] == ["good"]


def test_masks_are_checked_against_the_pixel_limit_and_named(tmp_path, writer):
    from stereo.io import set_max_pixels

    d = writer.v2(tmp_path / "s")
    old = set_max_pixels(1000)
    try:
        with pytest.raises(FormatError, match=r"^mask file .*nonocc\.png' declares 64x40 = 2560 pixels"):
            read_mask(d / "nonocc.png")
    finally:
        set_max_pixels(old)
    cv2.imwrite(str(d / "small.png"), np.zeros((5, 5), np.uint8))
    with pytest.raises(FormatError, match=r"^mask .*small\.png' is 5x5 but the ground truth is 10x10$"):
        read_mask(d / "small.png", shape=(10, 10))  # a mask given by itself belongs to no scene


def test_gt_of_another_size(tmp_path, writer):
    d = writer.mb2005(tmp_path / "s")
    cv2.imwrite(str(d / "disp1.png"), np.full((10, 12), 9, np.uint8))
    (sc,) = find_scenes(tmp_path)
    with pytest.raises(FormatError, match=r"ground truth .* is 12x10 but the left image is 64x40"):
        sc.load()


def test_right_image_of_another_size(tmp_path, writer):
    d = writer.mb2005(tmp_path / "s")
    cv2.imwrite(str(d / "view5.png"), np.zeros((40, 60, 3), np.uint8))
    (sc,) = find_scenes(tmp_path)
    with pytest.raises(FormatError, match="right image"):
        sc.load()


def test_corrupt_pfm(tmp_path, writer):
    d = writer.middeval3(tmp_path / "s")
    data = (d / "disp0GT.pfm").read_bytes()
    (d / "disp0GT.pfm").write_bytes(data[:len(data) // 2])
    (sc,) = find_scenes(tmp_path)
    with pytest.raises(FormatError):
        sc.load()


def test_mask_file_errors(tmp_path, writer):
    d = writer.v2(tmp_path / "s")
    with pytest.raises(FormatError, match="mask file not found"):
        read_mask(d / "missing.png")
    (d / "bad.png").write_bytes(b"not a png")
    with pytest.raises(FormatError, match="cannot decode"):
        read_mask(d / "bad.png")
    with pytest.raises(FormatError, match="is 64x40"):
        read_mask(d / "nonocc.png", shape=(10, 10))
    cv2.imwrite(str(d / "disc.png"), np.zeros((5, 5), np.uint8))
    (sc,) = find_scenes(tmp_path)
    with pytest.raises(FormatError, match="mask"):
        sc.load()


def test_bad_info_txt(tmp_path, writer):
    d = writer.v2(tmp_path / "s")
    (d / "info.txt").write_text("four\n")
    with pytest.raises(FormatError, match="info.txt"):
        find_scenes(tmp_path)


# ------------------------------------------------------------------------------------ real data
def _photometric_error(sc):
    """Mean |left - right(c - d)| (gray levels) over nonocc: small only with the right GT scale."""
    from stereo._validate import as_gray

    lf, rt = as_gray(sc.left), as_gray(sc.right)
    h, w = lf.shape
    g = sc.gt
    m = sc.masks["nonocc"]
    xr = np.rint(np.arange(w)[None, :] - np.where(m, g, 0)).astype(int)
    ok = m & (xr >= 0) & (xr < w)
    rows = np.broadcast_to(np.arange(h)[:, None], (h, w))
    return float(np.abs(lf[ok] - rt[rows[ok], xr[ok]]).mean())


def test_shared_data_scenes(shared_data):
    scs = find_scenes(shared_data)
    kinds = {}
    for s in scs:
        kinds[s.kind] = kinds.get(s.kind, 0) + 1
    assert kinds.get("middlebury-v2") == 3 and kinds.get("middeval3", 0) >= 10
    assert kinds.get("middlebury-2005-2006", 0) >= 20 and kinds.get("kitti-2012") == 2 and kinds.get("kitti-2015") == 1
    by = {s.name: s for s in scs}
    tsu = by["middlebury_v2eval/tsukuba"]
    assert tsu.gt_scale == 16 and np.nanmax(tsu.gt) == 14 and tsu.ndisp == 15
    assert np.isnan(tsu.gt).sum() == 22896  # the 18-pixel border without GT
    teddy = by["middlebury2003/teddy"]
    assert teddy.gt_scale == 4 and np.nanmax(teddy.gt) == 52.75
    assert by["middlebury2001/venus"].gt_scale == 8
    me = by["middlebury2014_evalQ/trainingQ/Teddy"]
    assert me.ndisp == 64 and me.calib.baseline == 80
    kt = by["kitti2012/training/000070"]
    assert kt.calib["P1"].shape == (3, 4) and kt.derived == ()
    for name in ("middlebury_v2eval/teddy", "middlebury2001/tsukuba", "middlebury2005_2006/Books",
                 "middlebury2014_evalQ/trainingQ/Motorcycle", "kitti2012/training/000000",
                 "kitti2015/training/000000"):
        err = _photometric_error(by[name])
        assert err < 12, (name, err)


def _flyingthings(root, writer, seq="TRAIN/A/0000", frame="0006", right_gt=False):
    from stereo.io.disparity import write_pfm

    for view, img in (("left", writer.left), ("right", writer.right)):
        d = root / "frames_cleanpass" / seq / view
        d.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(d / f"{frame}.png"), img[:, :, ::-1])
    g = root / "disparity" / seq / "left"
    g.mkdir(parents=True, exist_ok=True)
    write_pfm(g / f"{frame}.pfm", np.where(np.isfinite(writer.dl), writer.dl, np.inf).astype(np.float32))
    if right_gt:
        (g.parent / "right").mkdir(exist_ok=True)
        write_pfm(g.parent / "right" / f"{frame}.pfm",
                  np.where(np.isfinite(writer.dr), writer.dr, np.inf).astype(np.float32))


def test_flyingthings3d_layout(tmp_path, writer):
    root = tmp_path / "ft3d"
    _flyingthings(root, writer)
    _flyingthings(root, writer, seq="TRAIN/B/0749", frame="0015", right_gt=True)
    (root / "frames_cleanpass" / "TRAIN" / "B" / "0749" / "right" / "0015.png").rename(
        root / "frames_cleanpass" / "TRAIN" / "B" / "0749" / "right" / "0016.png")  # one view missing: no scene
    _flyingthings(root, writer, seq="TEST/C/0001", frame="0007", right_gt=True)
    scs = find_scenes(tmp_path)
    assert [s.name for s in scs] == ["ft3d/TEST/C/0001/0007", "ft3d/TRAIN/A/0000/0006"]
    a, b = scs[1], scs[0]
    assert a.kind == "flyingthings3d" and a.metric == "bad-1" and a.gt_scale == 1
    assert np.array_equal(a.left, writer.left.astype(np.float32))
    assert np.array_equal(a.right, writer.right.astype(np.float32))
    assert _known_equal(a.gt, writer.dl)
    assert "gt_right" not in a.files and b.files["gt_right"].name == "0007.pfm"
    assert set(a.masks) == {"nonocc", "all", "disc"} and a.derived == ("nonocc", "all", "disc")
    # the square at 7 px hides the background to its left in the right view (4 px; the one whose match
    # lands exactly on the square's edge pixel counts as visible in the forward warp): occluded in both
    occ = writer.dl.shape[1] // 3 - 3, writer.dl.shape[1] // 3
    rows = slice(writer.dl.shape[0] // 4 + 1, 3 * writer.dl.shape[0] // 4 - 1)
    for s in (a, b):
        assert not s.masks["nonocc"][rows, occ[0]:occ[1]].any()
        assert s.masks["nonocc"][rows, occ[1]:occ[1] + 10].all()
    assert a.ndisp == 16 and a.min_disp == 0


def test_shared_flyingthings3d(shared_data):
    scs = find_scenes(shared_data / "flyingthings3d_samples")
    assert [s.name for s in scs] == ["flyingthings3d_samples/TRAIN/A/0000/0006",
                                     "flyingthings3d_samples/TRAIN/B/0749/0015"]
    for s in scs:
        assert s.left.shape == (540, 960, 3) and np.isfinite(s.gt).all() and s.gt.min() > 0
        assert 0.7 < s.masks["nonocc"].mean() < 0.95
        assert _photometric_error(s) < 12
    assert scs[0].ndisp == 160 and scs[1].ndisp == 96  # GT maxima 152.1 and 94.9 px
