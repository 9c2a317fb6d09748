"""Every command plans its outputs: an output that is one of its inputs (here through a hard link, under another
name) is refused before any work, and an output in a folder the user cannot write to is a one-line error
with nothing written (track, fuse --track, fuse --points, calibrate, rectify, render, match --confidence)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main


def _boom(*a, **k):
    raise AssertionError("the computation started")


def _rgbd(d: Path) -> Path:
    d.mkdir()
    K = np.array([[50.0, 0, 32], [0, 50.0, 24], [0, 0, 1]])
    np.savetxt(d / "camera-intrinsics.txt", K)
    for i in range(2):
        cv2.imwrite(str(d / f"frame-{i:06d}.depth.png"), np.full((48, 64), 1000 + 10 * i, np.uint16))
        cv2.imwrite(str(d / f"frame-{i:06d}.color.png"), np.full((48, 64, 3), 128, np.uint8))
    return d


def _depths(root: Path) -> tuple[Path, Path]:
    from stereo.geometry.camera import Camera
    from stereo.io.cameras import write_cameras_json
    from stereo.io.disparity import write_pfm

    d = root / "depths"
    d.mkdir()
    K = np.array([[50.0, 0, 16], [0, 50.0, 12], [0, 0, 1]])
    cams = {}
    for i, name in enumerate(("a.png", "b.png")):
        cams[name] = Camera(K, np.eye(3), np.array([-0.1 * i, 0.0, 0.0]), 32, 24, name)
        write_pfm(d / f"{Path(name).stem}.pfm", np.ones((24, 32), np.float32))
    write_cameras_json(root / "cameras.json", cams)
    return d, root / "cameras.json"


def _pair(root: Path, left="left.png", right="right.png") -> tuple[Path, Path]:
    g = np.random.default_rng(0)
    a = (g.random((40, 64)) * 255).astype(np.uint8)
    cv2.imwrite(str(root / left), a)
    cv2.imwrite(str(root / right), np.roll(a, -3, axis=1))
    return root / left, root / right


def _cube(path: Path) -> Path:
    from stereo.io.ply import write_ply

    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int32)
    write_ply(path, v, faces=f)
    return path


def _link(src: Path, name: str) -> Path:
    dst = src.parent / name
    os.link(src, dst)
    return dst


# name -> (module, attribute) of the computation that must not start, and a builder
# root -> (args with an output that is an input, args with every output inside the folder ``out``)
def _track(root):
    d = _rgbd(root / "rgbd")
    return (["track", "--rgbd", d, "-o", d / "camera-intrinsics.txt", "--overwrite"],
            lambda out: ["track", "--rgbd", d, "-o", out / "poses.txt", "--mesh", out / "m.ply"])


def _fuse_track(root):
    d = _rgbd(root / "rgbd")
    return (["fuse", "--rgbd", d, "--track", "-o", _link(d / "frame-000000.depth.png", "mesh.ply"), "--overwrite"],
            lambda out: ["fuse", "--rgbd", d, "--track", "-o", out / "m.ply"])


def _fuse_points(root):
    d, cams = _depths(root)
    return (["fuse", "--depths", d, "--cameras", cams, "--points", "-o", _link(cams, "cloud.ply"), "--overwrite"],
            lambda out: ["fuse", "--depths", d, "--cameras", cams, "--points", "-o", out / "cloud.ply"])


def _calibrate(root):
    (root / "cal").mkdir()
    lp, rp = _pair(root / "cal", "L0.png", "R0.png")
    pat = (str(root / "cal" / "L*.png"), str(root / "cal" / "R*.png"))
    return (["calibrate", "--left", pat[0], "--right", pat[1], "--square", 0.025, "-o", _link(lp, "rig.yaml"),
             "--overwrite"],
            lambda out: ["calibrate", "--left", pat[0], "--right", pat[1], "--square", 0.025, "-o", out / "rig.yaml"])


def _rectify(root):
    lp, rp = _pair(root)
    return (["rectify", lp, rp, "-o", root, "--overwrite"],  # root/left.png is the input
            lambda out: ["rectify", lp, rp, "-o", out / "rect"])


def _render(root):
    m = _cube(root / "cube.ply")
    return (["render", m, "-o", _link(m, "view.png"), "--overwrite"],
            lambda out: ["render", m, "-o", out / "view.png", "--depth", out / "view.pfm"])


def _match_confidence(root):
    lp, rp = _pair(root)
    return (["match", lp, rp, "-o", root / "d.pfm", "--ndisp", 16, "--confidence", _link(lp, "left.npy"),
             "--overwrite"],
            lambda out: ["match", lp, rp, "-o", out / "d.pfm", "--ndisp", 16, "--confidence", out / "c.pfm"])


CASES = {
    "track": (_track, [("stereo.pipelines.track", "track")]),
    "fuse --track": (_fuse_track, [("stereo.pipelines.track", "track"), ("stereo.pipelines.fuse", "fuse")]),
    "fuse --points": (_fuse_points, [("stereo.pipelines.fuse", "fuse_points")]),
    "calibrate": (_calibrate, [("stereo.pipelines.calibrate", "calibrate")]),
    "rectify": (_rectify, [("stereo.pipelines.rectify", "rectify")]),
    "render": (_render, [("stereo.render", "load_model"), ("stereo.render", "render")]),
    "match --confidence": (_match_confidence, [("stereo", "match"), ("stereo.pipelines.match", "match")]),
}


def _one_line(text: str, *words) -> str:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error:"), text
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("name", list(CASES))
def test_output_naming_an_input_is_refused_before_any_work(name, tmp_path, monkeypatch):
    import importlib

    build, compute = CASES[name]
    root = tmp_path / "w"
    root.mkdir()
    args, _ = build(root)
    for mod, attr in compute:
        monkeypatch.setattr(importlib.import_module(mod), attr, _boom)
    before = _files(root)
    r = CliRunner().invoke(main, [str(a) for a in args])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), (r.output, r.exception)
    _one_line(r.output, "is the input")
    assert _files(root) == before  # nothing replaced, nothing added


@pytest.mark.parametrize("name", list(CASES))
def test_unwritable_output_folder_is_one_line_error(name, tmp_path, unprivileged, package_env):
    root = tmp_path / "w"
    root.mkdir()
    _, unwritable = CASES[name][0](root)
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(tmp_path, 0o755)
    os.chmod(ro, 0o555)
    try:
        cmd = unprivileged([sys.executable, "-m", "cli.main", *[str(a) for a in unwritable(ro)]])
        env, cwd = package_env
        r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    finally:
        os.chmod(ro, 0o755)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    _one_line(r.stderr, "not writable")
    assert list(ro.iterdir()) == []
