"""The one input reader: regular files only, BOMs, image names that leave their folder, byte-swapped PFM,
deeply nested JSON, the pixel limit."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from stereo.errors import FormatError
from stereo.io import read_calib, read_disparity, read_image, set_max_pixels
from stereo.io.cameras import read_cameras, read_cameras_json, read_colmap, read_par, view_stem, view_stems
from stereo.io.disparity import read_pfm, write_pfm

K = "100 0 10 0 100 8 0 0 1"
R = "1 0 0 0 1 0 0 0 1"


def test_bom_is_accepted(tmp_path):
    (tmp_path / "calib.txt").write_bytes(b"\xef\xbb\xbfcam0=[100 0 30; 0 100 20; 0 0 1]\nbaseline=10\n")
    assert read_calib(tmp_path / "calib.txt").baseline == 10
    (tmp_path / "x_par.txt").write_bytes(f"\ufeff1\na.png {K} {R} 0 0 1\n".encode("utf-8"))
    assert list(read_par(tmp_path / "x_par.txt", size=(20, 16))) == ["a.png"]
    (tmp_path / "c.json").write_bytes(b"\xef\xbb\xbf" + json.dumps({"cameras": []}).encode())
    assert read_cameras_json(tmp_path / "c.json") == {}


def test_non_regular_files_are_refused(tmp_path):
    for name, reader in (("f.png", read_image), ("f.pfm", read_disparity), ("calib.txt", read_calib),
                         ("c.json", read_cameras), ("x_par.txt", read_cameras)):
        os.mkfifo(tmp_path / name)
        with pytest.raises(FormatError, match="not a regular file"):
            reader(tmp_path / name)
    if os.path.exists("/dev/zero"):
        with pytest.raises(FormatError, match="not a regular file"):
            read_image("/dev/zero")


def test_deep_json_is_a_format_error(tmp_path):
    (tmp_path / "c.json").write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(FormatError, match="nested too deeply"):
        read_cameras_json(tmp_path / "c.json")


def test_byte_swapped_pfm_is_detected(tmp_path):
    d = np.random.default_rng(0).uniform(1, 60, (20, 30)).astype(np.float32)
    d[3, 4] = np.inf
    write_pfm(tmp_path / "ok.pfm", d)
    np.testing.assert_array_equal(read_pfm(tmp_path / "ok.pfm")[0], d)
    data = (tmp_path / "ok.pfm").read_bytes()
    (tmp_path / "bad.pfm").write_bytes(data.replace(b"\n-1\n", b"\n1\n", 1))  # claims big-endian
    with pytest.raises(FormatError, match="byte-swapped"):
        read_pfm(tmp_path / "bad.pfm")
    zeros = np.zeros((4, 4), np.float32)
    write_pfm(tmp_path / "z.pfm", zeros)  # all zero: any byte order is plausible
    np.testing.assert_array_equal(read_pfm(tmp_path / "z.pfm")[0], zeros)


def test_image_names_must_stay_in_their_folder(tmp_path):
    import imageio.v3 as iio

    img = tmp_path / "imgs"
    img.mkdir()
    iio.imwrite(tmp_path / "secret.png", np.zeros((16, 20), np.uint8))
    iio.imwrite(img / "a.png", np.zeros((16, 20), np.uint8))
    for name in ("../secret.png", str(tmp_path / "secret.png")):
        (tmp_path / "x_par.txt").write_text(f"1\n{name} {K} {R} 0 0 1\n")
        with pytest.raises(FormatError, match="outside the image folder") as e:
            read_par(tmp_path / "x_par.txt", images_dir=img)
        msg = str(e.value).replace(str(tmp_path), "")  # the temporary folder's name may hold digits
        assert "16" not in msg and "exist" not in msg  # says nothing about the file
    os.symlink(tmp_path / "secret.png", img / "link.png")
    (tmp_path / "x_par.txt").write_text(f"1\nlink.png {K} {R} 0 0 1\n")
    with pytest.raises(FormatError, match="outside the image folder"):
        read_par(tmp_path / "x_par.txt", images_dir=img)
    # COLMAP and JSON names reach the same check when the images are looked up
    from stereo.pipelines.sweep import load_views

    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "cameras.txt").write_text("1 PINHOLE 20 16 100 100 10 8\n")
    (tmp_path / "m" / "images.txt").write_text("1 1 0 0 0 0 0 1 1 ../secret.png\n\n")
    cams = read_colmap(tmp_path / "m")
    with pytest.raises(FormatError, match="outside the image folder"):
        load_views(img, cams)
    # the same name given as a folder the user chose is fine
    assert read_par(tmp_path / "x_par.txt", size=(20, 16))


def test_pixel_limit(tmp_path):
    import imageio.v3 as iio

    iio.imwrite(tmp_path / "a.png", np.zeros((30, 40), np.uint8))
    old = set_max_pixels(1000)
    try:
        with pytest.raises(FormatError, match="declares 40x30"):
            read_image(tmp_path / "a.png")
        write_pfm(tmp_path / "d.pfm", np.zeros((30, 40), np.float32))
        with pytest.raises(FormatError, match="declares 40x30"):
            read_disparity(tmp_path / "d.pfm")
    finally:
        set_max_pixels(old)
    assert read_image(tmp_path / "a.png").shape == (30, 40)


def test_view_stems_are_one_injective_rule():
    assert view_stem("a.png") == "a" and view_stem("cam0/0001.png") == "cam0-0001"
    assert view_stem("../../etc/passwd") == "etc-passwd" and not view_stem(".x.png").startswith(".")
    assert len(set(view_stems(["cam0/0001.png", "cam1/0001.png"]).values())) == 2
    from stereo.errors import InputError

    with pytest.raises(InputError, match="both be written"):
        view_stems(["a.png", "a.jpg"])


def test_png_header_size_read_without_pillow_agrees_with_pillow(tmp_path):
    """PNG sizes come from the IHDR chunk without importing Pillow; they agree with Pillow's, and a PNG whose
    IHDR checksum is wrong is left to Pillow (which refuses it) as before."""
    import io

    import imageio.v3 as iio
    from PIL import Image

    from stereo.io._files import image_header_size

    rng = np.random.default_rng(5)
    for shape, dtype in [((7, 13), np.uint8), ((20, 3, 3), np.uint8), ((5, 300), np.uint16), ((1, 1), np.uint8)]:
        img = rng.integers(0, 200, shape).astype(dtype)
        data = iio.imwrite("<bytes>", img, extension=".png")
        with Image.open(io.BytesIO(data)) as im:
            assert image_header_size(data) == im.size == (shape[1], shape[0])
        bad = bytearray(data)
        bad[17] ^= 0x40  # the width changes, the checksum does not
        assert image_header_size(bytes(bad)) is None
