"""`stereo render`: a mesh and a point cloud from an orbit and from a camera file, depth output, and every
bad input as a one-line error without touching existing files."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from stereo.geometry.camera import Camera
from stereo.io.cameras import write_cameras_json
from stereo.io.disparity import read_disparity
from stereo.io.ply import write_ply


def _run(*args):
    return CliRunner().invoke(main, ["render", *map(str, args)])


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("render")
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32) - 0.5
    quads = np.array([(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
    write_ply(d / "cube.ply", v, faces=quads)
    g = np.linspace(-0.5, 0.5, 41)
    X, Y = np.meshgrid(g, g)
    pts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    write_ply(d / "plane.ply", pts, np.tile([[200, 40, 40]], (len(pts), 1)))
    write_ply(d / "empty.ply", np.zeros((0, 3)))
    K = np.array([[200.0, 0, 39.5], [0, 200.0, 29.5], [0, 0, 1]])
    write_cameras_json(d / "cams.json", {"front.png": Camera(K, np.eye(3), [0, 0, 4.0], 80, 60, "front.png"),
                                         "back.png": Camera(K, np.eye(3), [0, 0, -4.0], 80, 60, "back.png")})
    return d


def test_mesh_orbit_and_depth(files, tmp_path):
    out, dep = tmp_path / "cube.png", tmp_path / "cube.pfm"
    r = _run(files / "cube.ply", "-o", out, "--azimuth", 30, "--elevation", 25, "--up", "y", "--size", "120x90",
             "--depth", dep)
    assert r.exit_code == 0, r.output
    img = iio.imread(out)
    assert img.shape == (90, 120, 3)
    d = read_disparity(dep)
    hit = np.isfinite(d)
    assert 0.1 < hit.mean() < 0.9
    assert ((img[hit[..., None].repeat(3, -1)] < 255).mean()) > 0.9  # the cube is shaded grey
    assert (img[~hit] == 255).all()


def test_points_from_a_camera_file(files, tmp_path):
    out, dep = tmp_path / "plane.png", tmp_path / "plane.npy"
    r = _run(files / "plane.ply", "-o", out, "--cameras", files / "cams.json", "--view", "front", "--depth", dep,
             "--antialias", 1)
    assert r.exit_code == 0, r.output
    img, d = iio.imread(out), np.load(dep)
    assert img.shape == (60, 80, 3)
    # the plane z = 0 seen from 4 units: a 25 px half side square at depth 4, covered without holes
    np.testing.assert_allclose(d[30 - 24:30 + 24, 40 - 24:40 + 24], 4.0, rtol=1e-6)
    assert (img[30 - 24:30 + 24, 40 - 24:40 + 24] == (200, 40, 40)).all()
    assert not np.isfinite(d[:, :10]).any()


def test_bad_inputs(files, tmp_path):
    out = tmp_path / "x.png"
    cases = [
        ((tmp_path / "missing.ply", "-o", out), 1, "missing.ply"),
        ((files / "cube.ply", "-o", out, "--cameras", tmp_path / "none.json"), 1, "does not exist"),
        ((tmp_path, "-o", out), 2, "is a directory"),
        ((files / "empty.ply", "-o", out), 1, "no vertices"),
        ((files / "cube.ply", "-o", out, "--cameras", files / "cams.json", "--view", "side"), 1, "unknown camera 'side'"),
        ((files / "cube.ply", "-o", out, "--size", "0x10"), 2, "width must be at least 1"),
        ((files / "cube.ply", "-o", out, "--size", "big"), 2, "WIDTHxHEIGHT"),
        ((files / "cube.ply", "-o", out, "--cameras", files / "cams.json", "--azimuth", 3), 2,
         "--azimuth applies to an orbit, not to --cameras"),
        ((files / "cube.ply", "-o", out, "--cameras", files / "cams.json", "--up", "z", "--fov", 30), 2,
         "--up, --fov apply to an orbit, not to --cameras"),
        ((files / "cube.ply", "-o", out, "--view", "front"), 1, "give the camera file"),
        ((files / "cube.ply", "-o", out, "--point-radius", 0.1), 1, "add --points"),
        ((files / "cube.ply", "-o", out, "--color", "rgb"), 1, "vertex colours"),
        ((files / "cube.ply", "-o", files / "cube.ply", "--overwrite"), 1, "is the input"),
        ((files / "cube.ply", "-o", out, "--depth", tmp_path / "d.png"), 1, "valid extensions: .pfm, .npy"),
        ((files / "cube.ply", "-o", tmp_path / "nodir" / "x.png"), 1, "folder does not exist"),
        ((files / "cube.ply", "-o", out, "--elevation", 90), 2, "elevation"),
        ((files / "plane.ply", "-o", out, "--cameras", files / "cams.json", "--view", "back"), 1,
         "nothing of the model is in view of camera 'back.png'"),
    ]
    for args, code, msg in cases:
        r = _run(*args)
        assert r.exit_code == code, (args, r.output)
        assert msg in r.output, (args, r.output)
        assert "Traceback" not in r.output
        if code == 1:
            assert len(r.output.strip().splitlines()) == 1, r.output
    assert not out.exists()
    out.write_bytes(b"keep")
    r = _run(files / "cube.ply", "-o", out)
    assert r.exit_code == 1 and "already exists" in r.output
    assert out.read_bytes() == b"keep"
    r = _run(files / "cube.ply", "-o", out, "--overwrite", "-q")
    assert r.exit_code == 0 and iio.imread(out).shape == (600, 800, 3)
