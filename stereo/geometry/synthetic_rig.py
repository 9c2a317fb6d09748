"""Synthetic data with known rigs: rendered calibration-board views and unrectified pairs made from
rectified ones. Used by the tests and by ``bench/bench_rectify.py``; every number a test checks against
comes from the rig given here, not from the code under test.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_image, check_int
from ..errors import InputError
from .rig import Rig

__all__ = ["example_rig", "board_poses", "project_board", "render_board_views", "rotation", "unrectify_pair"]


def rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues).

    Parameters
    ----------
    rx, ry, rz : float
        The rotation vector, radians.

    Returns
    -------
    numpy.ndarray
        ``(3, 3)`` float64.
    """
    import cv2

    return cv2.Rodrigues(np.array([rx, ry, rz], dtype=np.float64))[0]


def example_rig(width: int = 640, height: int = 480, *, baseline: float = 0.1) -> Rig:
    """A plausible unrectified rig: two slightly different lenses with radial/tangential distortion, the
    right camera turned by about a degree and offset a little off the x axis (metres).

    Parameters
    ----------
    width, height : int
        Image size.
    baseline : float
        Distance between the cameras (metres).

    Returns
    -------
    Rig
    """
    K1 = np.array([[600.0, 0, width / 2 + 2.0], [0, 602.0, height / 2 - 2.0], [0, 0, 1]])
    K2 = np.array([[606.0, 0, width / 2 - 4.0], [0, 607.5, height / 2 + 3.0], [0, 0, 1]])
    D1 = np.array([-0.12, 0.06, 0.0008, -0.0005, 0.0])
    D2 = np.array([-0.10, 0.04, -0.0004, 0.0007, 0.0])
    return Rig(K1, D1, K2, D2, rotation(0.004, -0.012, 0.006), np.array([-baseline, 0.002, 0.001]),
               (width, height))


def board_poses(rig: Rig, board, count: int = 15, *, seed: int = 0, margin: float = 15.0,
                distance: tuple[float, float] = (0.4, 0.8)) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random board poses with every corner inside both images.

    Parameters
    ----------
    rig : Rig
        The cameras.
    board : stereo.geometry.calibration.Board
        The target.
    count : int
        Number of poses.
    seed : int
        Random seed.
    margin : float
        Distance of every corner from the image borders (pixels).
    distance : (float, float)
        Range of the board's distance from the left camera (units of the square size).

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        ``(R, t)``: board -> left camera, ``X_cam = R X_board + t``.
    """
    g = np.random.default_rng(seed)
    pts = _board_object_points(board)
    centre = pts.mean(axis=0)
    out = []
    tries = 0
    while len(out) < count:
        tries += 1
        if tries > 20000:
            raise InputError("could not place the board inside both images; use a smaller board or square")
        R = rotation(*(g.uniform(-1, 1, 3) * np.radians([35.0, 35.0, 20.0])))
        z = g.uniform(*distance)
        t = np.array([g.uniform(-0.25, 0.25) * z - rig.T[0] / 2, g.uniform(-0.18, 0.18) * z, z]) - R @ centre
        ok = True
        for K, D, Rc, tc in ((rig.K1, rig.D1, np.eye(3), np.zeros(3)), (rig.K2, rig.D2, rig.R, rig.T)):
            uv, zc = _project(pts, R, t, K, D, Rc, tc)
            if (zc <= 0.05).any() or uv[:, 0].min() < margin or uv[:, 1].min() < margin \
                    or uv[:, 0].max() > rig.width - 1 - margin or uv[:, 1].max() > rig.height - 1 - margin:
                ok = False
                break
        if ok:
            out.append((R, t))
    return out


def _board_object_points(board) -> np.ndarray:
    from .calibration import board_points

    return board_points(board).astype(np.float64)


def _project(pts, R, t, K, D, Rc, tc):
    import cv2

    Xc = (pts @ R.T + t) @ Rc.T + tc
    uv, _ = cv2.projectPoints(Xc.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    return uv.reshape(-1, 2), Xc[:, 2]


def project_board(rig: Rig, board, poses) -> tuple[list, list, list]:
    """Exact corner projections through the rig (distortion included).

    Parameters
    ----------
    rig : Rig
        The cameras.
    board : stereo.geometry.calibration.Board
        The target.
    poses : list of (numpy.ndarray, numpy.ndarray)
        Board poses (:func:`board_poses`).

    Returns
    -------
    (list, list, list)
        ``(object_points, left_points, right_points)``: per pose ``(N, 3)`` float32 and ``(N, 2)`` float32.
    """
    pts = _board_object_points(board)
    obj, lp, rp = [], [], []
    for R, t in poses:
        obj.append(pts.astype(np.float32))
        lp.append(_project(pts, R, t, rig.K1, rig.D1, np.eye(3), np.zeros(3))[0].astype(np.float32))
        rp.append(_project(pts, R, t, rig.K2, rig.D2, rig.R, rig.T)[0].astype(np.float32))
    return obj, lp, rp


def _normalised_grid(K, D, size, ss):
    """Undistorted normalised coordinates of ``ss x ss`` sub-samples of every pixel: ``(H*W*ss*ss, 2)``."""
    import cv2

    w, h = size
    o = (np.arange(ss) + 0.5) / ss - 0.5
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    uu = (u[..., None, None] + o[None, None, None, :]).repeat(ss, axis=2)
    vv = (v[..., None, None] + o[None, None, :, None]).repeat(ss, axis=3)
    pix = np.stack([uu.ravel(), vv.ravel()], axis=-1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
    n = cv2.undistortPoints(pix, K, D, None, None, None, crit)
    return np.ascontiguousarray(n.reshape(-1, 2).T)


def _checker(X, Y, board):
    sq = board.square
    i = np.floor(np.nan_to_num(X / sq, nan=-1e6, posinf=1e6, neginf=-1e6)).astype(np.float32)
    j = np.floor(np.nan_to_num(Y / sq, nan=-1e6, posinf=1e6, neginf=-1e6)).astype(np.float32)
    inside = (i >= -1) & (i < board.cols) & (j >= -1) & (j < board.rows)
    black = inside & (np.mod(i + j, np.float32(2)) == 0)
    frame = (i >= -2) & (i <= board.cols) & (j >= -2) & (j <= board.rows)
    val = np.where(frame, np.float32(235.0), np.float32(110.0))
    val[black] = 20.0
    return val


def render_board_views(rig: Rig, board, poses, *, supersample: int = 3, noise: float = 0.0,
                       seed: int = 0) -> tuple[list, list]:
    """Images of a chessboard at ``poses`` rendered through the rig's lenses (distortion included).

    Parameters
    ----------
    rig : Rig
        The cameras.
    board : stereo.geometry.calibration.Board
        A chessboard.
    poses : list of (numpy.ndarray, numpy.ndarray)
        Board poses (:func:`board_poses`).
    supersample : int
        ``supersample^2`` rays per pixel (box filter).
    noise : float
        Standard deviation of Gaussian noise, grey levels.
    seed : int
        Noise seed.

    Returns
    -------
    (list, list)
        Left and right images, float32 ``(H, W)`` in [0, 255].
    """
    if board.kind != "chessboard":
        raise InputError("render_board_views renders chessboards only")
    ss = check_int(supersample, "supersample", minimum=1)
    g = np.random.default_rng(seed)
    w, h = rig.image_size
    grids = [(_normalised_grid(rig.K1, rig.D1, (w, h), ss), np.eye(3), np.zeros(3)),
             (_normalised_grid(rig.K2, rig.D2, (w, h), ss), rig.R, rig.T)]
    left, right = [], []
    for R, t in poses:
        for (n, Rc, tc), dst in zip(grids, (left, right)):
            # board plane z = 0 -> camera: X = Rc (R [x y 0] + t) + tc, so x_n ~ H [x y 1]
            A = Rc @ R
            H = np.column_stack([A[:, 0], A[:, 1], Rc @ t + tc])
            Hi = np.linalg.inv(H)
            x, y = n[0], n[1]
            wz = x * Hi[2, 0] + y * Hi[2, 1] + Hi[2, 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                X = (x * Hi[0, 0] + y * Hi[0, 1] + Hi[0, 2]) / wz
                Y = (x * Hi[1, 0] + y * Hi[1, 1] + Hi[1, 2]) / wz
            val = _checker(X, Y, board)
            img = val.reshape(h, w, ss * ss).mean(axis=2)
            if noise > 0:
                img = img + g.normal(0.0, noise, img.shape)
            dst.append(np.clip(img, 0, 255).astype(np.float32))
    return left, right


def unrectify_pair(left, right, rig: Rig, *, angles_deg=(3.0, -4.0, 2.5), principal_offset=(12.0, -9.0),
                   scale: float = 1.0) -> tuple[np.ndarray, Rig, np.ndarray]:
    """An unrectified version of a rectified pair: the right camera turned about its centre.

    The rectified right image is warped by the rotation's homography ``H = K2' R K2^-1`` (a pure rotation
    about the camera centre induces a homography for every depth), where ``K2'`` is ``K2`` with its
    principal point moved by ``principal_offset`` (pixels, (x, y)) and its focal scaled by ``scale``. The
    left image and camera are unchanged.

    Parameters
    ----------
    left, right : numpy.ndarray
        The rectified pair, ``(H, W[, 3])``.
    rig : Rig
        Its rectified rig (``R = I``, ``T = (-B, 0, 0)``).
    angles_deg : (float, float, float)
        Rotation vector of the new right camera relative to the old one, in degrees.
    principal_offset : (float, float)
        Shift of the right principal point.
    scale : float
        Factor on the right focal length.

    Returns
    -------
    (numpy.ndarray, Rig, numpy.ndarray)
        ``(new right image, new rig, H)``; pixels of the new right image with no source are 0, and a right
        pixel ``x_old`` of the rectified pair maps to ``x_new ~ H x_old``.
    """
    import cv2

    r = as_image(right, "right image")
    Rn = rotation(*np.radians(angles_deg))
    K2 = rig.K2
    K2n = K2.copy()
    K2n[0, 0] *= scale
    K2n[1, 1] *= scale
    K2n[0, 2] += principal_offset[0]
    K2n[1, 2] += principal_offset[1]
    H = K2n @ Rn @ np.linalg.inv(K2)
    w, h = rig.image_size
    out = cv2.warpPerspective(r, H, (w, h), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    out = np.clip(out, 0, 255).astype(np.float32)
    # X2_new = Rn X2_old = Rn (X1 + T_old)
    new = Rig(rig.K1, rig.D1, K2n, np.zeros(5), Rn @ rig.R, Rn @ rig.T, rig.image_size, name=rig.name + " (unrectified)")
    return out, new, H
