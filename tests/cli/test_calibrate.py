"""``stereo calibrate`` end to end on rendered views."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from stereo.geometry.calibration import Board
from stereo.geometry.synthetic_rig import board_poses, example_rig, render_board_views
from stereo.io.images import write_image


def test_calibrate_cli(tmp_path):
    rig = example_rig(400, 300)
    board = Board(7, 5, 0.02)
    poses = board_poses(rig, board, 8, seed=5, distance=(0.25, 0.5))
    left, right = render_board_views(rig, board, poses, supersample=2, noise=1.0)
    for i, (a, b) in enumerate(zip(left, right)):
        write_image(tmp_path / f"L{i:02d}.png", a)
        write_image(tmp_path / f"R{i:02d}.png", b)
    out = tmp_path / "rig.yaml"
    r = CliRunner().invoke(main, ["calibrate", "--left", str(tmp_path / "L*.png"), "--right", str(tmp_path / "R*.png"),
                                  "--board", "7x5", "--square", "0.02", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "worst views: L" in r.output and "RMS reprojection error" in r.output
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)
    K1 = fs.getNode("K1").mat()
    T = fs.getNode("T").mat().ravel()
    fs.release()
    assert abs(K1[0, 0] / rig.K1[0, 0] - 1) < 0.01
    assert abs(np.linalg.norm(T) / rig.baseline - 1) < 0.02
    # the existing output is not replaced without --overwrite
    r = CliRunner().invoke(main, ["calibrate", "--left", str(tmp_path / "L*.png"), "--right", str(tmp_path / "R*.png"),
                                  "--square", "0.02", "-o", str(out)])
    assert r.exit_code == 1 and "already exists" in r.output


@pytest.mark.parametrize("args,msg", [
    (["--square", "0"], "--square must be positive"),
    (["--square", "-0.1"], "--square must be positive"),
    (["--square", "1e-20"], "--square must be between 1e-06 and 1000"),
    (["--square", "1e40"], "--square must be between 1e-06 and 1000"),
    (["--square", "0.02", "--left", "nothing*.png"], "no file matches"),
])
def test_calibrate_bad_input(tmp_path, args, msg):
    write_image(tmp_path / "L0.png", np.zeros((20, 20), np.float32))
    write_image(tmp_path / "R0.png", np.zeros((20, 20), np.float32))
    base = {"--left": str(tmp_path / "L*.png"), "--right": str(tmp_path / "R*.png")}
    for i in range(0, len(args), 2):
        base[args[i]] = args[i + 1]
    cmd = ["calibrate", "-o", str(tmp_path / "rig.yaml")]
    for k, v in base.items():
        cmd += [k, v]
    r = CliRunner().invoke(main, cmd)
    assert r.exit_code == 1, r.output
    assert msg in r.output and len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "rig.yaml").exists()


def test_calibrate_malformed_board_is_a_usage_error(tmp_path):
    r = CliRunner().invoke(main, ["calibrate", "--left", "L*.png", "--right", "R*.png", "--square", "0.02",
                                  "--board", "9", "-o", str(tmp_path / "rig.yaml")])
    assert r.exit_code == 2 and "Invalid value for '--board'" in r.output and "COLSxROWS" in r.output, r.output


def test_calibrate_board_not_found(tmp_path):
    for i in range(3):
        write_image(tmp_path / f"L{i}.png", np.full((40, 60), 128, np.float32))
        write_image(tmp_path / f"R{i}.png", np.full((40, 60), 128, np.float32))
    r = CliRunner().invoke(main, ["calibrate", "--left", str(tmp_path / "L*.png"), "--right", str(tmp_path / "R*.png"),
                                  "--square", "0.02", "-o", str(tmp_path / "rig.yaml")])
    assert r.exit_code == 1 and "no 9x6 chessboard" in r.output
    r = CliRunner().invoke(main, ["calibrate", "--left", "L*.png", "--right", "R*.png", "--square", "0.02",
                                  "--marker", "0.01", "-o", str(tmp_path / "rig.yaml")])
    assert r.exit_code == 2 and "--marker applies to --pattern charuco" in r.output, r.output


def test_calibrate_size_error_names_the_right_file(tmp_path):
    for i in range(3):
        write_image(tmp_path / f"L{i}.png", np.full((40, 60), 128, np.float32))
        write_image(tmp_path / f"R{i}.png", np.full((30, 50) if i == 1 else (40, 60), 128, np.float32))
    r = CliRunner().invoke(main, ["calibrate", "--left", str(tmp_path / "L*.png"), "--right", str(tmp_path / "R*.png"),
                                  "--square", "0.02", "-o", str(tmp_path / "rig.yaml")])
    assert r.exit_code == 1 and len(r.output.strip().splitlines()) == 1, r.output
    assert "R1.png (right) is 50x30, the first is 60x40" in r.output, r.output
    assert not (tmp_path / "rig.yaml").exists()


def test_calibrate_refuses_swapped_left_and_right(tmp_path):
    """The globs exchanged give a rig with the second camera on the left, which rectify refuses: calibrate
    refuses it the same way (one line telling to swap --left and --right) and writes nothing."""
    rig = example_rig(400, 300)
    board = Board(7, 5, 0.02)
    left, right = render_board_views(rig, board, board_poses(rig, board, 6, seed=5, distance=(0.25, 0.5)),
                                     supersample=2, noise=1.0)
    for i, (a, b) in enumerate(zip(left, right)):
        write_image(tmp_path / f"L{i:02d}.png", a)
        write_image(tmp_path / f"R{i:02d}.png", b)
    out = tmp_path / "rig.yaml"
    r = CliRunner().invoke(main, ["calibrate", "--left", str(tmp_path / "R*.png"), "--right", str(tmp_path / "L*.png"),
                                  "--board", "7x5", "--square", "0.02", "-o", str(out), "-q"])
    assert r.exit_code == 1 and len(r.output.strip().splitlines()) == 1, r.output
    assert "second camera is on the left of the first" in r.output and "swap" in r.output
    assert "--left and --right" in r.output
    assert not out.exists()
