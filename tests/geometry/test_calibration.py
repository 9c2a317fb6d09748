"""Stereo calibration on chessboard views rendered through a known rig (distortion included)."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.geometry.calibration import Board, board_points, calibrate_rig, calibrate_rig_points, parse_board
from stereo.geometry.synthetic_rig import board_poses, example_rig, project_board, render_board_views


@pytest.fixture(scope="module")
def views():
    rig = example_rig(640, 480, baseline=0.1)
    board = Board(9, 6, 0.025)
    poses = board_poses(rig, board, 15, seed=1)
    left, right = render_board_views(rig, board, poses, supersample=2, noise=1.0, seed=1)
    return rig, board, poses, left, right


def test_rendered_views_recover_the_rig(views):
    rig, board, poses, left, right = views
    res = calibrate_rig(left, right, board)
    assert res.skipped == [] and len(res.views) == 15
    r = res.rig
    assert abs(r.K1[0, 0] / rig.K1[0, 0] - 1) < 0.003
    assert abs(r.K2[1, 1] / rig.K2[1, 1] - 1) < 0.003
    assert abs(r.baseline / rig.baseline - 1) < 0.005
    assert np.degrees(np.arccos((np.trace(r.R @ rig.R.T) - 1) / 2)) < 0.1
    assert res.rms < 0.5 and res.view_errors.shape == (15, 2)
    worst = res.worst_views(2)
    assert worst[0][1] >= worst[1][1] and worst[0][0] in res.views
    # the detected corners are where the true rig projects them (independent of the detector's order)
    _, lp, _ = project_board(rig, board, poses[:1])
    from stereo.geometry.calibration import find_corners

    c = find_corners(left[0], board)[0]
    d = np.sqrt(((c[:, None, :] - lp[0][None, :, :]) ** 2).sum(-1)).min(axis=1)
    assert np.median(d) < 0.15


def test_points_with_noise():
    rig = example_rig()
    board = Board(9, 6, 0.025)
    poses = board_poses(rig, board, 15, seed=2)
    obj, lp, rp = project_board(rig, board, poses)
    g = np.random.default_rng(0)
    lp = [p + g.normal(0, 0.2, p.shape).astype(np.float32) for p in lp]
    rp = [p + g.normal(0, 0.2, p.shape).astype(np.float32) for p in rp]
    res = calibrate_rig_points(obj, lp, rp, rig.image_size)
    assert abs(res.rig.focal / rig.focal - 1) < 0.003
    assert abs(res.rig.baseline / rig.baseline - 1) < 0.005
    assert 0.15 < res.rms < 0.3  # the noise we added, less the fitted degrees of freedom


def test_same_images_for_both_cameras_refused():
    rig = example_rig()
    board = Board(9, 6, 0.025)
    obj, lp, _ = project_board(rig, board, board_poses(rig, board, 8, seed=3))
    with pytest.raises(InputError, match=r"one camera position \(baseline .*the same files given twice"):
        calibrate_rig_points(obj, lp, lp, rig.image_size)


def test_opencv_failures_are_input_errors_naming_the_cause():
    """cv2.error from the calibration calls becomes an InputError naming the likely cause (a target of an absurd
    size in its units; views that do not constrain the cameras), and Board refuses absurd square sizes."""
    rig = example_rig()
    board = Board(9, 6, 0.025)
    obj, lp, rp = project_board(rig, board, board_poses(rig, board, 8, seed=3))
    with pytest.raises(InputError, match=r"calibration of the left camera failed in OpenCV \(.*\); likely cause: "
                                         r"the target is 2.36e-19 units across: give the square size in a length unit"):
        calibrate_rig_points([o * 1e-18 for o in obj], lp, rp, rig.image_size)
    line = np.c_[np.linspace(0, 0.2, 10), np.zeros(10), np.zeros(10)].astype(np.float32)
    uv = np.c_[np.linspace(100, 500, 10), np.full(10, 240.0)].astype(np.float32)
    with pytest.raises(InputError, match=r"left camera failed in OpenCV .*likely cause: the views do not constrain"):
        calibrate_rig_points([line] * 3, [uv] * 3, [uv - 20] * 3, rig.image_size)
    for square in (1e-20, 1e40, 2e3):
        with pytest.raises(InputError, match=r"square size must be between 1e-06 and 1000 .*got"):
            Board(9, 6, square)
    assert Board(9, 6, 1e-6).square == 1e-6 and Board(9, 6, 1e3).square == 1e3


def test_size_error_names_the_image_of_its_side():
    img, small = np.full((40, 60), 128.0), np.full((30, 50), 128.0)
    with pytest.raises(InputError, match=r"R1.png \(right\) is 50x30, the first is 60x40"):
        calibrate_rig([img] * 3, [img, small, img], Board(9, 6, 0.02), names=["L0.png", "L1.png", "L2.png"],
                      right_names=["R0.png", "R1.png", "R2.png"])
    with pytest.raises(InputError, match=r"L1.png \(left\) is 50x30"):
        calibrate_rig([img, small, img], [img] * 3, Board(9, 6, 0.02), names=["L0.png", "L1.png", "L2.png"],
                      right_names=["R0.png", "R1.png", "R2.png"])


def test_swapped_cameras_refused():
    """Left and right exchanged give a rig that rectification refuses: calibration refuses it by the same check."""
    rig = example_rig()
    board = Board(9, 6, 0.025)
    obj, lp, rp = project_board(rig, board, board_poses(rig, board, 8, seed=3))
    calibrate_rig_points(obj, lp, rp, rig.image_size).rig.check_horizontal()
    with pytest.raises(InputError, match=r"second camera is on the left of the first .*swap the left and right "
                                         r"images \(--left and --right\)"):
        calibrate_rig_points(obj, rp, lp, rig.image_size)


def test_board_too_large_for_the_images_refused(views):
    _, _, _, left, right = views  # 640x480
    with pytest.raises(InputError, match=r"a 99999x99999 board cannot be seen in a 640x480 image"):
        calibrate_rig(left[:3], right[:3], Board(99999, 99999, 0.02))


def test_board_not_found_named(views):
    rig, board, poses, left, right = views
    with pytest.raises(InputError, match="no 7x5 chessboard .* found in any of the 8 images"):
        calibrate_rig(left[:4], right[:4], Board(7, 5, 0.025))


def test_bad_inputs():
    with pytest.raises(InputError, match="square size must be"):
        Board(9, 6, 0.0)
    with pytest.raises(InputError, match="square size must be"):
        Board(9, 6, -1)
    with pytest.raises(InputError, match="COLSxROWS"):
        parse_board("9by6")
    assert parse_board("9x6") == (9, 6)
    with pytest.raises(InputError, match="as many left as right"):
        calibrate_rig([np.zeros((10, 10))], [], Board(9, 6, 0.02))
    assert board_points(Board(9, 6, 0.5)).shape == (54, 3)


def test_charuco_detected():
    import cv2

    board = Board(7, 5, 0.04, kind="charuco")
    img = board._charuco().generateImage((700, 500), marginSize=20)
    H = np.array([[0.8, 0.1, 40], [-0.05, 0.85, 30], [1e-5, 2e-5, 1]])
    warped = cv2.warpPerspective(img, H, (640, 480), borderValue=255).astype(np.float32)
    from stereo.geometry.calibration import find_corners

    c, ids = find_corners(warped, board)
    assert len(ids) == 24  # every inner corner of a 7x5-square board
    assert board_points(board).shape == (24, 3)
