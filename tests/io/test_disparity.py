"""Disparity files: PFM, 16-bit PNG (KITTI), 8-bit Middlebury ground truth, NPY; round trips and bad input."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from stereo.errors import FormatError, InputError
from stereo.io.disparity import read_disparity, read_pfm, write_disparity, write_pfm


def _disp(rng, shape=(11, 13), hi=60.0):
    d = rng.uniform(0.5, hi, shape).astype(np.float32)
    d[rng.random(shape) < 0.2] = np.nan
    return d


def _pfm_bytes(arr, *, little=True, scale=1.0, header_sep=b"\n"):
    """A PFM written independently of the code under test (bottom-to-top rows)."""
    a = np.asarray(arr, dtype=np.float32)
    magic = b"PF" if a.ndim == 3 else b"Pf"
    h, w = a.shape[:2]
    s = -scale if little else scale
    body = np.ascontiguousarray(a[::-1], dtype="<f4" if little else ">f4").tobytes()
    return magic + header_sep + f"{w} {h}".encode() + header_sep + f"{s}".encode() + b"\n" + body


# ------------------------------------------------------------------------------------------- PFM


@pytest.mark.parametrize("little", [True, False])
def test_read_pfm_hand_written_file(tmp_path, rng, little):
    a = rng.normal(size=(5, 7)).astype(np.float32)
    (tmp_path / "a.pfm").write_bytes(_pfm_bytes(a, little=little, scale=2.5))
    r, s = read_pfm(tmp_path / "a.pfm")
    assert s == 2.5
    assert r.dtype == np.float32 and r.dtype.isnative and r.flags.c_contiguous
    np.testing.assert_array_equal(r, a)  # top row first: the reader flips the bottom-to-top rows


def test_read_pfm_row_order_is_flipped(tmp_path):
    # hand-made: stored rows are (bottom) [1, 2] then (top) [3, 4]
    body = struct.pack("<4f", 1, 2, 3, 4)
    (tmp_path / "r.pfm").write_bytes(b"Pf\n2 2\n-1.0\n" + body)
    r, _ = read_pfm(tmp_path / "r.pfm")
    np.testing.assert_array_equal(r, [[3, 4], [1, 2]])


def test_read_pfm_colour_and_odd_headers(tmp_path, rng):
    a = rng.normal(size=(4, 3, 3)).astype(np.float32)
    (tmp_path / "c.pfm").write_bytes(_pfm_bytes(a))
    r, _ = read_pfm(tmp_path / "c.pfm")
    assert r.shape == (4, 3, 3)
    np.testing.assert_array_equal(r, a)
    # SceneFlow writes "Pf \n960 540 \n-1.0\n"; some writers use CRLF
    g = rng.normal(size=(3, 4)).astype(np.float32)
    (tmp_path / "s.pfm").write_bytes(_pfm_bytes(g, header_sep=b" \n"))
    np.testing.assert_array_equal(read_pfm(tmp_path / "s.pfm")[0], g)
    (tmp_path / "crlf.pfm").write_bytes(b"Pf\r\n4 3\r\n-1\r\n" + np.ascontiguousarray(g[::-1], "<f4").tobytes())
    np.testing.assert_array_equal(read_pfm(tmp_path / "crlf.pfm")[0], g)


@pytest.mark.parametrize("shape", [(6, 9), (6, 9, 3)])
def test_write_read_pfm_round_trip(tmp_path, rng, shape):
    a = rng.normal(size=shape).astype(np.float32)
    a.flat[3] = np.inf
    write_pfm(tmp_path / "a.pfm", a, scale=1.0)
    raw = (tmp_path / "a.pfm").read_bytes()
    assert raw.startswith(b"Pf\n" if len(shape) == 2 else b"PF\n")
    assert b"\n-1\n" in raw[:20]  # little-endian
    r, s = read_pfm(tmp_path / "a.pfm")
    assert s == 1.0
    np.testing.assert_array_equal(r, a)
    # and our file is the same bytes an independent writer produces
    assert raw[-a.size * 4:] == _pfm_bytes(a)[-a.size * 4:]


def test_pfm_with_opencv_agrees_on_pixels(tmp_path, rng):
    cv2 = pytest.importorskip("cv2")
    a = rng.uniform(1, 50, (8, 10)).astype(np.float32)
    write_pfm(tmp_path / "a.pfm", a)
    b = cv2.imread(str(tmp_path / "a.pfm"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(b, a)


@pytest.mark.parametrize("content, msg", [
    (b"", "truncated"),
    (b"P6\n2 2\n255\n" + bytes(12), "not a PFM"),
    (b"Pf\n2 x\n-1\n" + bytes(16), "corrupt header"),
    (b"Pf\n0 2\n-1\n", "invalid size"),
    (b"Pf\n2 2\n0\n" + bytes(16), "scale"),
    (b"Pf\n2 2\n-1\n" + bytes(15), "truncated"),
    (b"PF\n2 2\n-1\n" + bytes(16), "truncated"),
    (b"Pf\n2 2", "truncated"),
    (b"Pf\n2 2\n-1", "truncated"),
])
def test_read_pfm_bad_files(tmp_path, content, msg):
    f = tmp_path / "bad.pfm"
    f.write_bytes(content)
    with pytest.raises(FormatError, match=msg) as e:
        read_pfm(f)
    assert "bad.pfm" in str(e.value)


def test_read_pfm_missing(tmp_path):
    with pytest.raises(FormatError, match="not found"):
        read_pfm(tmp_path / "none.pfm")


def test_real_middlebury2014_gt(shared_data):
    f = shared_data / "middlebury2014_evalQ" / "trainingQ" / "Motorcycle" / "disp0GT.pfm"
    d = read_disparity(f)
    raw, _ = read_pfm(f)
    assert d.shape == (497, 741) and d.dtype == np.float32
    np.testing.assert_array_equal(np.isnan(d), np.isinf(raw))  # inf = unknown -> NaN
    valid = ~np.isnan(d)
    assert 0.8 < valid.mean() < 1.0
    assert 5 < np.nanmin(d) and np.nanmax(d) < 70  # calib.txt: vmin 7, vmax 65 (ndisp 70)


def test_real_sceneflow_pfm(shared_data):
    files = sorted((shared_data / "flyingthings3d_samples" / "disparity").rglob("*.pfm"))
    if not files:
        pytest.skip("no FlyingThings3D pfm")
    d = read_disparity(files[0])
    assert d.shape == (540, 960) and not np.isnan(d).any() and d.min() > 0  # dense, positive


# ------------------------------------------------------------------------------- disparity files


@pytest.mark.parametrize("ext", [".pfm", ".npy"])
def test_float_formats_round_trip_exactly(tmp_path, rng, ext):
    d = _disp(rng)
    write_disparity(tmp_path / f"d{ext}", d)
    r = read_disparity(tmp_path / f"d{ext}")
    assert r.dtype == np.float32 and r.shape == d.shape
    np.testing.assert_array_equal(r, d)  # NaN positions and values


def test_pfm_stores_invalid_as_inf(tmp_path, rng):
    d = _disp(rng)
    d[0, 0] = np.inf
    write_disparity(tmp_path / "d.pfm", d)
    raw, _ = read_pfm(tmp_path / "d.pfm")
    assert np.isposinf(raw[~np.isfinite(d)]).all() and not np.isnan(raw).any()


def test_npy_with_inf_reads_as_nan(tmp_path):
    np.save(tmp_path / "d.npy", np.array([[1.0, np.inf], [-np.inf, np.nan]]))
    r = read_disparity(tmp_path / "d.npy")
    assert r.dtype == np.float32
    np.testing.assert_array_equal(np.isnan(r), [[False, True], [True, True]])


@pytest.mark.parametrize("scale", [256.0, 64.0, 1.0])
def test_png_16bit_round_trip(tmp_path, rng, scale):
    d = _disp(rng, hi=min(200.0, 65535.0 / scale - 1))
    write_disparity(tmp_path / "d.png", d, scale=scale)
    r = read_disparity(tmp_path / "d.png", scale=scale)
    np.testing.assert_array_equal(np.isnan(r), np.isnan(d))
    v = ~np.isnan(d)
    assert np.abs(r[v] - d[v]).max() <= 0.5 / scale + 1e-4  # quantised to 1/scale


def test_png_16bit_encoding_is_kitti(tmp_path):
    cv2 = pytest.importorskip("cv2")
    d = np.array([[1.0, np.nan, 10.5, 255.99]], dtype=np.float32)
    write_disparity(tmp_path / "d.png", d)
    raw = cv2.imread(str(tmp_path / "d.png"), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16
    np.testing.assert_array_equal(raw, [[256, 0, 2688, round(255.99 * 256)]])
    r = read_disparity(tmp_path / "d.png")  # default scale 256
    np.testing.assert_allclose(r, [[1.0, np.nan, 10.5, round(255.99 * 256) / 256]])


def test_png_too_large_for_scale(tmp_path):
    d = np.array([[300.0, 2.0]], dtype=np.float32)
    with pytest.raises(InputError, match=r"max 300.*scale 256.*smaller scale, e\.g\. 128 \(--scale"):
        write_disparity(tmp_path / "d.png", d)
    assert not (tmp_path / "d.png").exists()
    write_disparity(tmp_path / "d.png", d, scale=128)
    np.testing.assert_allclose(read_disparity(tmp_path / "d.png", scale=128), d)


def test_png_scale_that_zeroes_every_value_refused(tmp_path):
    d = np.array([[3.0, np.nan, 40.0]], dtype=np.float32)
    # 40 * 0.001 rounds to 0, and 0 means invalid: the file would hold no disparity at all
    with pytest.raises(InputError, match=r"all zeros.*largest value 40 rounds to 0.*larger scale.*--scale"):
        write_disparity(tmp_path / "d.png", d, scale=0.001)
    assert not (tmp_path / "d.png").exists()
    write_disparity(tmp_path / "d.png", d, scale=0.05)  # 40 -> 2: kept (3 -> 0 becomes invalid, as KITTI's format)
    np.testing.assert_allclose(read_disparity(tmp_path / "d.png", scale=0.05), [[np.nan, np.nan, 40.0]])


def test_png_messages_name_the_label_and_option(tmp_path):
    d = np.array([[300.0, 2.0]], dtype=np.float32)
    with pytest.raises(InputError, match=r"to 'out\.png' has max 300.*\(--out-scale on the command line"):
        write_disparity(tmp_path / ".tmp-out.png", d, label="out.png", scale_option="--out-scale")
    with pytest.raises(InputError) as e:
        write_disparity(tmp_path / "d.png", d, scale_option=None)
    assert "use .pfm" in str(e.value) and "--scale" not in str(e.value) and "smaller scale" not in str(e.value)


def test_png_negative_refused(tmp_path):
    with pytest.raises(InputError, match="negative"):
        write_disparity(tmp_path / "d.png", np.array([[-1.0, 2.0]]))


def test_8bit_middlebury_needs_scale(tmp_path, rng):
    cv2 = pytest.importorskip("cv2")
    raw = rng.integers(1, 256, (6, 8), dtype=np.uint8)
    raw[0, :3] = 0
    for ext in (".png", ".pgm"):
        cv2.imwrite(str(tmp_path / f"gt{ext}"), raw)
        with pytest.raises(InputError, match=r"scale.*--gt-scale.*Tsukuba 16.*Venus 8.*Teddy/Cones 4.*third size 3"):
            read_disparity(tmp_path / f"gt{ext}")
        with pytest.raises(InputError, match=r"\(--scale S on the command line"):
            read_disparity(tmp_path / f"gt{ext}", scale_option="--scale")
        r = read_disparity(tmp_path / f"gt{ext}", scale=4)
        np.testing.assert_array_equal(np.isnan(r), raw == 0)
        np.testing.assert_allclose(r[raw > 0], raw[raw > 0] / 4.0)


def test_3channel_gray_png_reads_channel_0_and_colour_is_refused(tmp_path, rng):
    cv2 = pytest.importorskip("cv2")
    raw = rng.integers(1, 256, (6, 8), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "g3.png"), np.dstack([raw, raw, raw]))
    np.testing.assert_allclose(read_disparity(tmp_path / "g3.png", scale=8), raw / 8.0)
    cv2.imwrite(str(tmp_path / "col.png"), np.dstack([raw, raw // 2, raw]))
    with pytest.raises(FormatError, match="colour"):
        read_disparity(tmp_path / "col.png", scale=8)


def test_real_middlebury_8bit_gt(shared_data):
    ts = read_disparity(shared_data / "middlebury2001" / "tsukuba" / "truedisp.row3.col3.pgm", scale=16)
    assert np.isnan(ts).sum() == 22896 and np.nanmax(ts) == 14.0  # data README: 18 px border, 0..14 px
    te = read_disparity(shared_data / "middlebury_v2eval" / "teddy" / "groundtruth.png", scale=4)  # 3-channel
    te2 = read_disparity(shared_data / "middlebury2003" / "teddy" / "disp2.pgm", scale=4)
    np.testing.assert_array_equal(te, te2)
    assert np.nanmax(te) == 52.75


def test_real_kitti_png(shared_data):
    d = read_disparity(shared_data / "kitti2015" / "training" / "disp_occ_0" / "000000_10.png")
    assert d.shape[0] == 375 and 0.05 < np.mean(~np.isnan(d)) < 0.5  # sparse LiDAR GT
    assert 0 < np.nanmin(d) and np.nanmax(d) < 256


def test_scale_applies_to_float_formats(tmp_path):
    d = np.array([[2.0, 4.0]], dtype=np.float32)
    write_disparity(tmp_path / "d.pfm", d)
    np.testing.assert_array_equal(read_disparity(tmp_path / "d.pfm", scale=2), [[1.0, 2.0]])


# ------------------------------------------------------------------------------------- bad input


def test_unknown_write_extension_lists_valid(tmp_path):
    with pytest.raises(InputError, match=r"unknown extension '\.tif'.*\.pfm, \.png, \.npy"):
        write_disparity(tmp_path / "d.tif", np.zeros((2, 2)))


def test_unknown_read_extension(tmp_path):
    (tmp_path / "d.txt").write_text("1 2 3")
    with pytest.raises(FormatError, match=r"unknown extension.*\.pfm"):
        read_disparity(tmp_path / "d.txt")


def test_missing_and_folder(tmp_path):
    with pytest.raises(FormatError, match="not found"):
        read_disparity(tmp_path / "none.png")
    (tmp_path / "dir.pfm").mkdir()
    with pytest.raises(FormatError, match="folder"):
        read_disparity(tmp_path / "dir.pfm")


@pytest.mark.parametrize("name, content", [("bad.png", b"not a png"), ("bad.pgm", b""), ("bad.npy", b"garbage")])
def test_corrupt_files(tmp_path, name, content):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(FormatError, match=name):
        read_disparity(tmp_path / name, scale=4)


def test_wrong_contents(tmp_path, rng):
    np.save(tmp_path / "d3.npy", np.zeros((2, 3, 4)))
    with pytest.raises(FormatError, match="2-D"):
        read_disparity(tmp_path / "d3.npy")
    write_pfm(tmp_path / "c.pfm", rng.normal(size=(3, 3, 3)))
    with pytest.raises(FormatError, match="3-channel"):
        read_disparity(tmp_path / "c.pfm")


def test_bad_scale_and_shapes(tmp_path):
    (tmp_path / "d.npy").write_bytes(b"")
    with pytest.raises(InputError, match="scale"):
        read_disparity(tmp_path / "d.npy", scale=0)
    with pytest.raises(InputError, match="scale"):
        write_disparity(tmp_path / "d.png", np.ones((2, 2)), scale=-1)
    with pytest.raises(InputError, match=r"\(H, W\)"):
        write_disparity(tmp_path / "d.pfm", np.ones((2, 2, 3)))
    with pytest.raises(InputError, match="positive"):
        write_pfm(tmp_path / "d.pfm", np.ones((2, 2)), scale=0)


def test_existing_output_is_kept(tmp_path, rng):
    for ext in (".pfm", ".png", ".npy"):
        d = _disp(rng)
        write_disparity(tmp_path / f"d{ext}", d)
        before = (tmp_path / f"d{ext}").read_bytes()
        with pytest.raises(FormatError, match="already exists"):
            write_disparity(tmp_path / f"d{ext}", d * 0.5)
        assert (tmp_path / f"d{ext}").read_bytes() == before
        write_disparity(tmp_path / f"d{ext}", d * 0.5, overwrite=True)
        assert (tmp_path / f"d{ext}").read_bytes() != before
    assert len(list(tmp_path.iterdir())) == 3  # no temporary files left behind
