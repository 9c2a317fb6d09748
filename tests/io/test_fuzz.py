"""Fuzzing every parser: any byte string (random, or a valid file with flipped, inserted or cut bytes) gives
a result or a StereoError, within a time and a memory bound."""

from __future__ import annotations

import os
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from stereo.errors import StereoError  # noqa: E402

SECONDS = 5.0          # per parse (generous: the machines are shared)
MEMORY = 64 * 2**20    # per parse (Python and NumPy allocations)
#: examples per parser (STEREO_FUZZ_EXAMPLES=2000 for a longer search; derandomized unless that is set)
EXAMPLES = int(os.environ.get("STEREO_FUZZ_EXAMPLES", "120"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck),
                derandomize="STEREO_FUZZ_EXAMPLES" not in os.environ)


def _valid_files() -> dict[str, bytes]:
    """One small valid file per format, written by our writers or in the format's own layout."""
    with tempfile.TemporaryDirectory(prefix="stereo-fuzz-") as tmp:
        return _write_valid_files(Path(tmp))


def _write_valid_files(d: Path) -> dict[str, bytes]:
    import cv2

    from stereo.io.disparity import write_disparity, write_pfm
    from stereo.io.ply import write_ply

    g = np.random.default_rng(0)
    out = {}
    write_pfm(d / "a.pfm", g.uniform(0, 50, (6, 7)).astype(np.float32))
    write_disparity(d / "a.png", g.uniform(0, 50, (6, 7)).astype(np.float32))
    out["pfm"], out["png"] = (d / "a.pfm").read_bytes(), (d / "a.png").read_bytes()
    out["pgm"] = cv2.imencode(".pgm", g.integers(0, 255, (5, 6)).astype(np.uint8))[1].tobytes()
    import io

    buf = io.BytesIO()
    np.save(buf, g.uniform(0, 9, (4, 5)).astype(np.float32))
    out["npy"] = buf.getvalue()
    out["calib"] = (b"cam0=[3997.684 0 1176.728; 0 3997.684 1011.728; 0 0 1]\n"
                    b"cam1=[3997.684 0 1307.839; 0 3997.684 1011.728; 0 0 1]\ndoffs=131.111\nbaseline=193.001\n"
                    b"width=2964\nheight=1988\nndisp=280\nisint=0\nvmin=31\nvmax=257\n")
    out["par"] = (b"2\na.png 100 0 10 0 100 8 0 0 1 1 0 0 0 1 0 0 0 1 0 0 1\n"
                  b"b.png 100 0 10 0 100 8 0 0 1 1 0 0 0 1 0 0 0 1 0.1 0 1\n")
    out["cameras.txt"] = b"# c\n1 PINHOLE 20 16 100 100 10 8\n2 OPENCV 20 16 100 100 10 8 0.1 0 0 0\n"
    out["images.txt"] = (b"1 1 0 0 0 0 0 1 1 a.png\n1.0 2.0 7 3 4 -1\n"
                         b"2 0.9 0.1 0 0 0.1 0 1 2 b.png\n\n")
    out["points3D.txt"] = b"7 0.1 0.2 2.0 255 0 0 0.5 1 0\n8 0 0 3 1 2 3 0.1\n"
    out["json"] = (b'{"cameras": [{"name": "a.png", "K": [[100, 0, 10], [0, 100, 8], [0, 0, 1]], '
                   b'"R": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "t": [0, 0, 1], "width": 20, "height": 16, '
                   b'"depth_range": [0.5, 3], "distortion": {"model": "OPENCV", "coeffs": [0.1, 0, 0, 0]}}]}')
    out["tum"] = b"# depth\n1305031102.160407 depth/a.png\n1305031102.194330 depth/b.png\n"
    out["groundtruth"] = b"1305031102.1 1.3 0.6 1.6 0.65 0.61 -0.29 -0.32\n1305031102.2 1.3 0.6 1.6 0.65 0.61 -0.29 -0.32\n"
    out["pose"] = b"1 0 0 0.1\n0 1 0 0.2\n0 0 1 0.3\n0 0 0 1\n"
    pts = g.uniform(-1, 1, (5, 3)).astype(np.float32)
    write_ply(d / "a.ply", pts, (g.uniform(0, 255, (5, 3))).astype(np.uint8), faces=[[0, 1, 2], [2, 3, 4]])
    out["ply"] = (d / "a.ply").read_bytes()
    out["ply-ascii"] = (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                        b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                        b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    return out


VALID = _valid_files()


@st.composite
def mutated(draw, name):
    """The valid file ``name`` with a few bytes flipped, inserted, deleted, or cut short; or random bytes."""
    if draw(st.integers(0, 9)) == 0:
        return draw(st.binary(max_size=400))
    data = bytearray(VALID[name])
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "cut", "digit"]))
        i = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "flip" and data:
            data[i] = draw(st.integers(0, 255))
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=12))
        elif op == "delete" and data:
            del data[i:i + draw(st.integers(1, 8))]
        elif op == "cut":
            del data[i:]
        elif op == "digit":  # large or odd numbers where numbers are
            data[i:i] = draw(st.sampled_from([b"99999999999", b"-1", b"0", b"nan", b"1e400", b"-0", b"\xef\xbb\xbf"]))
    return bytes(data)


def _bounded(fn):
    """Run the parse: it returns or raises StereoError, within the time and memory bounds."""
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        fn()
    except StereoError:
        pass
    finally:
        dt = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert dt < SECONDS, f"took {dt:.2f} s"
    assert peak < MEMORY, f"allocated {peak / 2**20:.0f} MiB"


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory(prefix="stereo-fuzz-") as d:
        yield Path(d)


@pytest.mark.parametrize("name,ext", [("pfm", ".pfm"), ("png", ".png"), ("pgm", ".pgm"), ("npy", ".npy")])
def test_disparity_files(folder, name, ext):
    from stereo.io.disparity import read_disparity

    @FUZZ
    @given(mutated(name))
    def check(data):
        p = folder / f"d{ext}"
        p.write_bytes(data)
        _bounded(lambda: read_disparity(p, scale=4.0))

    check()


def test_calib(folder):
    from stereo.io.calib import read_calib

    @FUZZ
    @given(mutated("calib"))
    def check(data):
        (folder / "calib.txt").write_bytes(data)
        _bounded(lambda: read_calib(folder / "calib.txt"))

    check()


def test_par(folder):
    from stereo.io.cameras import read_par

    @FUZZ
    @given(mutated("par"))
    def check(data):
        (folder / "x_par.txt").write_bytes(data)
        _bounded(lambda: read_par(folder / "x_par.txt"))

    check()


@pytest.mark.parametrize("part", ["cameras.txt", "images.txt", "points3D.txt"])
def test_colmap(folder, part):
    from stereo.io.cameras import read_colmap

    m = folder / f"colmap-{part}"
    m.mkdir(exist_ok=True)

    @FUZZ
    @given(mutated(part))
    def check(data):
        for k in ("cameras.txt", "images.txt", "points3D.txt"):
            (m / k).write_bytes(data if k == part else VALID[k])
        _bounded(lambda: read_colmap(m))

    check()


def test_json_cameras(folder):
    from stereo.io.cameras import read_cameras_json

    @FUZZ
    @given(mutated("json"))
    def check(data):
        (folder / "c.json").write_bytes(data)
        _bounded(lambda: read_cameras_json(folder / "c.json"))

    check()


@pytest.mark.parametrize("part", ["tum", "groundtruth"])
def test_tum_lists(folder, part):
    import cv2

    from stereo.io.rgbd import read_tum

    t = folder / f"tum-{part}"
    (t / "depth").mkdir(parents=True, exist_ok=True)
    for n in ("a", "b"):
        cv2.imwrite(str(t / "depth" / f"{n}.png"), np.full((6, 8), 5000, np.uint16))
    np.savetxt(t / "camera-intrinsics.txt", [[10.0, 0, 3.5], [0, 10, 2.5], [0, 0, 1]])  # fits the 8x6 frames

    @FUZZ
    @given(mutated(part))
    def check(data):
        (t / "depth.txt").write_bytes(data if part == "tum" else VALID["tum"])
        (t / "groundtruth.txt").write_bytes(data if part == "groundtruth" else VALID["groundtruth"])
        _bounded(lambda: read_tum(t))

    check()


def test_seven_scenes_pose(folder):
    from stereo.io.rgbd import read_pose_file

    K = np.array([[585.0, 0, 320], [0, 585, 240], [0, 0, 1]])

    @FUZZ
    @given(mutated("pose"))
    def check(data):
        (folder / "frame-000000.pose.txt").write_bytes(data)
        _bounded(lambda: read_pose_file(folder / "frame-000000.pose.txt", K=K, width=640, height=480))

    check()


@pytest.mark.parametrize("name", ["ply", "ply-ascii"])
def test_ply(folder, name):
    from stereo.io.ply import read_ply

    @FUZZ
    @given(mutated(name))
    def check(data):
        (folder / "m.ply").write_bytes(data)
        _bounded(lambda: read_ply(folder / "m.ply"))

    check()
