"""`stereo track` and `stereo fuse --track` on a small 7-Scenes-style folder of the synthetic room; bad inputs
give one-line errors."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from cli.track import MAP_NAMES
from stereo.io.ply import read_ply
from stereo.pipelines.track import MAPS
from stereo.tracking.trajectory import read_tum_trajectory, rpe

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tracking"))
from _scene import intrinsics, render, trajectory  # noqa: E402


def _run(*args):
    return CliRunner().invoke(main, ["track", *map(str, args)])


def _write_folder(d: Path, n=5, *, poses=True, color_size=None):
    K = intrinsics()
    P = trajectory(n)
    np.savetxt(d / "camera-intrinsics.txt", K)
    for i, T in enumerate(P):
        depth, col = render(T, K)
        raw = np.where(np.isfinite(depth), np.rint(depth * 1000), 0).astype(np.uint16)
        cv2.imwrite(str(d / f"frame-{i:06d}.depth.png"), raw)
        c = np.clip(col, 0, 255).astype(np.uint8)[..., ::-1]
        if color_size is not None:
            c = cv2.resize(c, color_size)
        cv2.imwrite(str(d / f"frame-{i:06d}.color.png"), c)
        if poses:
            np.savetxt(d / f"frame-{i:06d}.pose.txt", T)
    return P


@pytest.fixture(scope="module")
def room_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("room")
    return d, _write_folder(d)


def test_map_choices_match_the_registry():
    assert set(MAP_NAMES) == set(MAPS)


def test_track_writes_trajectory_mesh_and_pose_files(room_dir, tmp_path):
    d, P = room_dir
    r = _run("--rgbd", d, "-o", tmp_path / "poses.txt", "--mesh", tmp_path / "m.ply", "--voxel-size", 0.02,
             "--init-from-first-pose", "--poses-dir", tmp_path / "p")
    assert r.exit_code == 0, r.output
    ts, poses = read_tum_trajectory(tmp_path / "poses.txt")
    assert len(ts) == len(P)
    tr, deg = rpe(poses, P)
    assert tr < 2e-3 and deg < 0.1  # depth quantised to 1 mm
    np.testing.assert_allclose(poses[0], P[0], atol=1e-6)
    assert read_ply(tmp_path / "m.ply").faces.shape[0] > 100
    assert len(list((tmp_path / "p").glob("*.pose.txt"))) == len(P)
    # an existing output is refused without --overwrite
    r = _run("--rgbd", d, "-o", tmp_path / "poses.txt")
    assert r.exit_code == 1 and "exists" in r.output


def test_track_surfels_without_pose_files(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    _write_folder(d, 4, poses=False)
    r = _run("--rgbd", d, "-o", tmp_path / "poses.txt", "--map", "surfels", "--mesh", tmp_path / "s.ply")
    assert r.exit_code == 0, r.output
    ts, poses = read_tum_trajectory(tmp_path / "poses.txt")
    np.testing.assert_allclose(poses[0], np.eye(4), atol=1e-9)  # identity start without poses
    head = (tmp_path / "s.ply").read_bytes()[:500].decode("ascii", "replace")
    assert "property float radius" in head and "property float confidence" in head
    r = _run("--rgbd", d, "-o", tmp_path / "p2.txt", "--init-from-first-pose")
    assert r.exit_code == 1 and "has no pose" in r.output


def test_fuse_track(room_dir, tmp_path):
    d, _ = room_dir
    r = CliRunner().invoke(main, ["fuse", "--rgbd", str(d), "--track", "-o", str(tmp_path / "m.ply"),
                                  "--voxel-size", "0.03"])
    assert r.exit_code == 0, r.output
    assert read_ply(tmp_path / "m.ply").faces.shape[0] > 100
    r = CliRunner().invoke(main, ["fuse", "--depths", str(d), "--cameras", str(d / "camera-intrinsics.txt"),
                                  "--track", "-o", str(tmp_path / "x.ply")])
    assert r.exit_code != 0


def _one_line_error(r, *words):
    assert r.exit_code == 1, r.output
    msg = r.output.strip()
    assert msg.startswith("Error:") and "\n" not in msg and "Traceback" not in msg, msg
    for w in words:
        assert w in msg, msg


def test_bad_inputs(room_dir, tmp_path):
    d, _ = room_dir
    empty = tmp_path / "empty"
    empty.mkdir()
    _one_line_error(_run("--rgbd", empty, "-o", tmp_path / "p.txt"), "neither")
    _one_line_error(_run("--rgbd", d, "-o", tmp_path / "p.txt", "--depth-scale", 0), "depth-scale")
    # a voxel size (or a depth scale) that would need more memory than the machine has is refused at once
    _one_line_error(_run("--rgbd", d, "-o", tmp_path / "p.txt", "--voxel-size", 1e-9), "voxel size", "memory")
    _one_line_error(_run("--rgbd", d, "-o", tmp_path / "p.txt", "--voxel-size", 0.02, "--depth-scale", 1e-9),
                    "median depth", "--depth-scale")
    bad = tmp_path / "bad"
    bad.mkdir()
    _write_folder(bad, 2, color_size=(80, 60))
    _one_line_error(_run("--rgbd", bad, "-o", tmp_path / "p.txt"), "colour", "80x60")
    _one_line_error(_run("--rgbd", d, "-o", tmp_path / "nodir" / "p.txt"), "does not exist")
    _one_line_error(_run("--rgbd", d, "-o", tmp_path / "p.txt", "--mesh", tmp_path / "m.obj"), ".ply")
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            _one_line_error(_run("--rgbd", d, "-o", ro / "p.txt"), "not writable")
        finally:
            ro.chmod(0o700)
    assert not (tmp_path / "p.txt").exists()


def test_resized_frames_without_intrinsics_refused(tmp_path):
    """No camera-intrinsics.txt and frames that are not 640x480: the default 7-Scenes intrinsics' principal
    point lies outside them; refused in one line, no trajectory written."""
    d = tmp_path / "room"
    d.mkdir()
    _write_folder(d, 2)
    (d / "camera-intrinsics.txt").unlink()
    _one_line_error(_run("--rgbd", d, "-o", tmp_path / "t.txt"), "no camera-intrinsics.txt", "principal point",
                    "lies outside the")
    assert not (tmp_path / "t.txt").exists()


def test_lost_frames_are_a_warning_even_with_quiet(room_dir, tmp_path):
    """A depth scale that makes the frames untrackable loses all but the first: the run still writes the
    trajectory of the frames it tracked, and says so on stderr even with -q."""
    d, _ = room_dir
    out = tmp_path / "t.txt"
    r = _run("--rgbd", d, "-o", out, "--depth-scale", 1e-9, "-q")
    assert r.exit_code == 0, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: 4 of 5 frames lost, left out of the trajectory "
                                                   "(first: frame-000001: "), r.output
    assert "--depth-scale" in lines[0]
    assert len(read_tum_trajectory(out)[0]) == 1
    r = _run("--rgbd", d, "-o", tmp_path / "ok.txt", "-q", "--max-frames", 2)
    assert r.exit_code == 0 and r.output == "", r.output  # nothing lost: nothing said


def test_trajectory_output_must_be_text(room_dir, tmp_path):
    d, _ = room_dir
    for name in ("t.ply", "t", "t.json"):
        _one_line_error(_run("--rgbd", d, "-o", tmp_path / name), "trajectory output", "valid extensions: .txt")
        assert not (tmp_path / name).exists()
    assert "Trajectory output (.txt)" in _run("--help").output


def test_unreadable_frame_fails_the_run_after_the_others_are_written(tmp_path):
    d = tmp_path / "room"
    d.mkdir()
    _write_folder(d, 4)
    (d / "frame-000002.depth.png").write_bytes(b"not a png")
    out = tmp_path / "poses.txt"
    r = _run("--rgbd", d, "-o", out, "--voxel-size", 0.02, "--init-from-first-pose")
    assert r.exit_code == 1, r.output
    last = r.output.strip().splitlines()[-1]
    assert last.startswith("Error: 1 of 4 frames could not be read") and "frame-000002" in last, r.output
    t, _ = read_tum_trajectory(out)
    assert list(t) == [0, 1, 3]  # the trajectory of the frames that were read is still written


def test_fuse_track_warns_of_lost_frames_even_with_quiet(room_dir, tmp_path):
    import shutil

    d, _ = room_dir
    e = tmp_path / "room"
    shutil.copytree(d, e)
    depth = cv2.imread(str(e / "frame-000002.depth.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(e / "frame-000002.depth.png"), np.full_like(depth, 60))  # a wall 6 cm away: untrackable
    r = CliRunner().invoke(main, ["fuse", "--rgbd", str(e), "--track", "-o", str(tmp_path / "m.ply"),
                                  "--voxel-size", "0.03", "-q"])
    assert r.exit_code == 0, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: 1 of 5 frames lost, left out of the model "
                                                   "(first: frame-000002: "), r.output
