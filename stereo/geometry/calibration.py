"""Stereo calibration from views of a planar target (chessboard or ChArUco), on OpenCV's calib3d.

Zhang's method ("A flexible new technique for camera calibration", PAMI 2000): each camera is calibrated
alone (``cv2.calibrateCamera``) from the target's corners, then both jointly with their relative pose
(``cv2.stereoCalibrateExtended``, which also returns per-view reprojection errors). Chessboard corners come
from ``cv2.findChessboardCornersSB`` (the localised-radon detector of Duda & Frese, BMVC 2018, sub-pixel
by construction), else ``cv2.findChessboardCorners`` refined by ``cv2.cornerSubPix``; ChArUco corners from
opencv-contrib's ``cv2.aruco.CharucoDetector`` (Garrido-Jurado et al., Pattern Recognition 2014).

Board sizes follow OpenCV: a chessboard ``9x6`` has 9 x 6 *inner corners* (10 x 7 squares); a ChArUco
board ``9x6`` has 9 x 6 *squares* (8 x 5 inner corners).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_gray, as_image, check_choice, check_float
from ..errors import InputError
from .rig import Rig

__all__ = ["Board", "CalibrationResult", "board_points", "calibrate_rig", "calibrate_rig_points", "find_corners",
           "parse_board"]

#: Target kinds: name -> description.
BOARD_KINDS = {"chessboard": "chessboard (inner corners)", "charuco": "ChArUco board (squares)"}

#: ArUco dictionaries accepted for ChArUco boards (name -> OpenCV constant name).
ARUCO_DICTS = {n.lower(): n for n in ("DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_4X4_1000",
                                      "DICT_5X5_50", "DICT_5X5_100", "DICT_5X5_250", "DICT_5X5_1000",
                                      "DICT_6X6_50", "DICT_6X6_100", "DICT_6X6_250", "DICT_6X6_1000",
                                      "DICT_7X7_50", "DICT_7X7_100", "DICT_7X7_250", "DICT_7X7_1000",
                                      "DICT_ARUCO_ORIGINAL")}


#: the square sizes a board may have, in the user's length unit (``Board.square``, ``--square``): no real board
#: is outside (1e-6 is a micrometre in metres, 1e3 a metre in millimetres); OpenCV's calibration fails or
#: overflows float32 far outside
SQUARE_RANGE = (1e-6, 1e3)

#: the smallest square side (pixels) in which a board's corners can be found; a board with more squares than
#: the image holds at this size is refused before the detector allocates for it
MIN_SQUARE_PIXELS = 4


@dataclass(frozen=True)
class Board:
    """A planar calibration target.

    ``cols`` x ``rows``: inner corners of a chessboard, squares of a ChArUco board; ``square`` is the side of
    a square in the units wanted for the rig's ``T`` (e.g. metres), within :data:`SQUARE_RANGE`; ``marker``
    the ArUco marker side (ChArUco only, default 0.7 ``square``).
    """

    cols: int
    rows: int
    square: float
    kind: str = "chessboard"
    marker: float | None = None
    dictionary: str = "DICT_5X5_100"

    def __post_init__(self):
        kind = check_choice(self.kind, "board kind", BOARD_KINDS) and str(self.kind).lower()
        object.__setattr__(self, "kind", kind)
        lo = 2 if kind == "chessboard" else 3
        if int(self.cols) < lo or int(self.rows) < lo:
            raise InputError(f"a {kind} board must be at least {lo}x{lo}, got {self.cols}x{self.rows}")
        object.__setattr__(self, "cols", int(self.cols))
        object.__setattr__(self, "rows", int(self.rows))
        sq = check_float(self.square, "square size", minimum=0.0, strict_min=True)
        lo, hi = SQUARE_RANGE
        if not lo <= sq <= hi:
            raise InputError(f"square size must be between {lo:g} and {hi:g} (the side of one square in your length "
                             f"unit, e.g. 0.025 for 25 mm in metres), got {sq:g}")
        object.__setattr__(self, "square", sq)
        if kind == "charuco":
            m = 0.7 * sq if self.marker is None else check_float(self.marker, "marker size", minimum=0.0,
                                                                 strict_min=True)
            if not m < sq:
                raise InputError(f"marker size must be smaller than the square size {sq:g}, got {m:g}")
            object.__setattr__(self, "marker", m)
            check_choice(self.dictionary, "ArUco dictionary", ARUCO_DICTS)

    @property
    def corner_count(self) -> int:
        """Number of corners a full detection yields."""
        return self.cols * self.rows if self.kind == "chessboard" else (self.cols - 1) * (self.rows - 1)

    def _charuco(self):
        import cv2

        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, ARUCO_DICTS[self.dictionary.lower()]))
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square, self.marker, d)


def parse_board(text: str) -> tuple[int, int]:
    """Parse a board size.

    Parameters
    ----------
    text : str
        ``COLSxROWS``, e.g. ``"9x6"``.

    Returns
    -------
    (int, int)
        ``(cols, rows)``; an :class:`~stereo.errors.InputError` for anything else.
    """
    try:
        a, b = str(text).lower().replace(" ", "").split("x")
        c, r = int(a), int(b)
    except ValueError:
        raise InputError(f"board must be COLSxROWS like 9x6, got {text!r}") from None
    if c < 2 or r < 2:
        raise InputError(f"board must be at least 2x2, got {text!r}")
    return c, r


def board_points(board: Board) -> np.ndarray:
    """3-D corner positions on the board plane ``z = 0``, in OpenCV's detection order.

    Parameters
    ----------
    board : Board
        The target.

    Returns
    -------
    numpy.ndarray
        ``(N, 3)`` float32, in the units of ``board.square``.
    """
    if board.kind == "charuco":
        return np.asarray(board._charuco().getChessboardCorners(), dtype=np.float32).reshape(-1, 3)
    g = np.zeros((board.rows * board.cols, 3), np.float32)
    g[:, :2] = np.mgrid[0:board.cols, 0:board.rows].T.reshape(-1, 2) * board.square
    return g


def _uint8(img) -> np.ndarray:
    g = as_gray(as_image(img))
    return np.clip(np.rint(g), 0, 255).astype(np.uint8)


def find_corners(image, board: Board) -> tuple[np.ndarray, np.ndarray] | None:
    """Sub-pixel corners of ``board`` in ``image``, or None when the board is not found.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)`` or ``(H, W, 3)``, values in [0, 255].
    board : Board
        The target.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray) or None
        ``(corners (N, 2) float32 as (u, v), ids (N,) int32)``: the ids index :func:`board_points`.
    """
    import cv2

    g = _uint8(image)
    if board.kind == "charuco":
        det = cv2.aruco.CharucoDetector(board._charuco())
        corners, ids, _, _ = det.detectBoard(g)
        if ids is None or len(ids) < 6:
            return None
        return corners.reshape(-1, 2).astype(np.float32), ids.reshape(-1).astype(np.int32)
    size = (board.cols, board.rows)
    ok, corners = cv2.findChessboardCornersSB(g, size, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    if not ok:
        ok, corners = cv2.findChessboardCorners(g, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH
                                                | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not ok:
            return None
        corners = cv2.cornerSubPix(g, corners, (5, 5), (-1, -1),
                                   (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3))
    c = corners.reshape(-1, 2).astype(np.float32)
    return c, np.arange(len(c), dtype=np.int32)


@dataclass
class CalibrationResult:
    """Result of :func:`calibrate_rig`.

    ``rig`` the calibrated rig (``extra["rms"]`` set); ``rms`` the joint RMS reprojection error (pixels);
    ``rms_left``/``rms_right`` those of the single-camera calibrations; ``view_errors`` ``(N, 2)`` RMS error
    per used view (left, right); ``views`` the names of the used views; ``skipped`` the names of the views
    where the board was not found in both images, with the reason; ``options`` the settings used;
    ``timings`` seconds per stage and ``"total"``.
    """

    rig: Rig
    rms: float
    rms_left: float
    rms_right: float
    view_errors: np.ndarray
    views: list
    skipped: list = field(default_factory=list)
    options: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def worst_views(self, count: int = 3) -> list[tuple[str, float]]:
        """The views with the largest reprojection error (max of left and right), worst first.

        Parameters
        ----------
        count : int
            How many views.

        Returns
        -------
        list of (str, float)
            ``(view name, RMS error in pixels)``.
        """
        e = self.view_errors.max(axis=1)
        order = np.argsort(-e)[:count]
        return [(self.views[i], float(e[i])) for i in order]


def _orient(c_left, c_right, board):
    """Chessboard detections may run in opposite orders in the two images: align the right one to the left."""
    if board.kind != "chessboard":
        return c_right
    a = c_left[-1] - c_left[0]
    b = c_right[-1] - c_right[0]
    if float(a @ b) < 0:
        return c_right[::-1].copy()
    return c_right


def _calibrate(call, what: str, extent: float, *args, **kwargs):
    """``call(*args, **kwargs)`` (an OpenCV calibration function of ``what``); its ``cv2.error`` becomes an
    InputError naming ``what`` and the likely cause (a target of an absurd size in its units, else views
    that do not constrain the cameras)."""
    import cv2

    try:
        return call(*args, **kwargs)
    except cv2.error as e:
        why = " ".join(str(e).split()).split("error: ", 1)[-1].split(" in function")[0]
        lo, hi = SQUARE_RANGE
        if not lo <= extent <= 1e3 * hi:
            cause = (f"the target is {extent:.3g} units across: give the square size in a length unit "
                     f"({lo:g} to {hi:g} per square)")
        else:
            cause = ("the views do not constrain the cameras: show the whole board at several tilts and distances, "
                     "not all at one pose")
        raise InputError(f"calibration of the {what} failed in OpenCV ({why}); likely cause: {cause}") from None


def calibrate_rig_points(object_points, left_points, right_points, image_size, *, fix_k3: bool = True,
                         rational: bool = False, names=None, progress=None) -> CalibrationResult:
    """Stereo calibration from corresponding target points (Zhang 2000; OpenCV's stereoCalibrate).

    Parameters
    ----------
    object_points : list of numpy.ndarray
        Per view ``(N_i, 3)`` float32 target points (``z = 0``), in the target's units.
    left_points, right_points : list of numpy.ndarray
        Per view ``(N_i, 2)`` float32 pixel positions ``(u, v)`` in the left and right image.
    image_size : (int, int)
        ``(width, height)``.
    fix_k3 : bool
        Keep the 6th-order radial coefficient at 0 (recommended unless the lens is a wide angle).
    rational : bool
        Use OpenCV's rational model (``k4 k5 k6``; 8 coefficients).
    names : list of str, optional
        View names, for :meth:`CalibrationResult.worst_views`.
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        For fewer than 3 views, when OpenCV's calibration fails (the message names the likely cause), when
        the two cameras come out at one position (a baseline below 1/1000 of the target's extent: e.g. the
        same images given for both), or when the rig is not one that rectification accepts
        (:meth:`Rig.check_horizontal`: e.g. the right camera's views given as the left ones).
    """
    import time

    import cv2

    t_all = time.perf_counter()
    n = len(object_points)
    if n < 3:
        raise InputError(f"calibration needs the board found in both images of at least 3 views, got {n}")
    w, h = (int(v) for v in image_size)
    obj = [np.asarray(o, np.float32).reshape(-1, 1, 3) for o in object_points]
    lp = [np.asarray(p, np.float32).reshape(-1, 1, 2) for p in left_points]
    rp = [np.asarray(p, np.float32).reshape(-1, 1, 2) for p in right_points]
    flags = 0
    if fix_k3 and not rational:
        flags |= cv2.CALIB_FIX_K3
    if rational:
        flags |= cv2.CALIB_RATIONAL_MODEL
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 200, 1e-12)
    pts = np.concatenate([o.reshape(-1, 3) for o in obj]).astype(np.float64)
    extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    if progress:
        progress(0, 3, "left camera")
    timings = {}
    t0 = time.perf_counter()
    rms1, K1, D1, _, _ = _calibrate(cv2.calibrateCamera, "left camera", extent, obj, lp, (w, h), None, None,
                                    flags=flags, criteria=crit)
    if progress:
        progress(1, 3, "right camera")
    rms2, K2, D2, _, _ = _calibrate(cv2.calibrateCamera, "right camera", extent, obj, rp, (w, h), None, None,
                                    flags=flags, criteria=crit)
    timings["cameras"] = time.perf_counter() - t0
    if progress:
        progress(2, 3, "stereo")
    t0 = time.perf_counter()
    R0 = np.eye(3)
    T0 = np.zeros((3, 1))
    rms, K1, D1, K2, D2, R, T, _, _, _, _, errs = _calibrate(
        cv2.stereoCalibrateExtended, "stereo rig", extent, obj, lp, rp, K1, D1, K2, D2, (w, h), R0, T0,
        flags=flags | cv2.CALIB_USE_INTRINSIC_GUESS, criteria=crit)
    timings["stereo"] = time.perf_counter() - t0
    baseline = float(np.linalg.norm(T))
    if not baseline > 1e-3 * extent:
        raise InputError(f"the left and right views give one camera position (baseline {baseline:.3g} against a "
                         f"target {extent:.3g} across, in its units): the left and right images must come from "
                         "two cameras (the same files given twice?)")
    if progress:
        progress(3, 3, "done")
    names = list(names) if names is not None else [f"view {i}" for i in range(n)]
    rig = Rig(K1, D1.ravel(), K2, D2.ravel(), R, T.ravel(), (w, h), extra={"rms": float(rms)})
    rig.check_horizontal(swap="the left and right images (--left and --right)")
    timings["total"] = time.perf_counter() - t_all
    return CalibrationResult(rig=rig, rms=float(rms), rms_left=float(rms1), rms_right=float(rms2),
                             view_errors=np.asarray(errs, dtype=np.float64).reshape(n, 2), views=names,
                             options=dict(fix_k3=fix_k3, rational=rational, views=n), timings=timings)


def calibrate_rig(left_images, right_images, board: Board, *, names=None, right_names=None, fix_k3: bool = True,
                  rational: bool = False, progress=None) -> CalibrationResult:
    """Detect ``board`` in every pair of views and calibrate the rig (:func:`calibrate_rig_points`).

    Parameters
    ----------
    left_images, right_images : sequence of numpy.ndarray
        Views of the target, pair ``i`` taken at the same time; ``(H, W)`` or ``(H, W, 3)`` in [0, 255],
        all of one size.
    board : Board
        The target (size, square size, kind).
    names : sequence of str, optional
        A name per pair (e.g. the left file name) for the report.
    right_names : sequence of str, optional
        A name per right image (e.g. its file name), for errors about a right image (default ``names``).
    fix_k3, rational : bool
        Distortion model (see :func:`calibrate_rig_points`).
    progress : callable, optional
        ``progress(done, total, label)`` over the detections.

    Returns
    -------
    CalibrationResult
        ``skipped`` lists the pairs where the board was not found in both views.

    Raises
    ------
    InputError
        When the image counts or sizes differ, or the board is found in fewer than 3 pairs (a board found
        in no image at all is named as such: check its size).
    """
    import time

    t0 = time.perf_counter()
    nl, nr = len(left_images), len(right_images)
    if nl != nr:
        raise InputError(f"calibration needs as many left as right images, got {nl} left and {nr} right")
    if nl == 0:
        raise InputError("calibration needs at least 3 pairs of views, got none")
    names = list(names) if names is not None else [f"pair {i}" for i in range(nl)]
    right_names = list(right_names) if right_names is not None else names
    size = None
    obj, lp, rp, used, skipped = [], [], [], [], []
    first = as_image(left_images[0], "left image")
    w0, h0 = first.shape[1], first.shape[0]
    n_big, n_small = max(board.cols, board.rows) + 1, min(board.cols, board.rows) + 1
    if n_big * MIN_SQUARE_PIXELS > max(w0, h0) or n_small * MIN_SQUARE_PIXELS > min(w0, h0):
        raise InputError(f"a {board.cols}x{board.rows} board cannot be seen in a {w0}x{h0} image (squares of at "
                         f"least {MIN_SQUARE_PIXELS} px): check --board")
    ref = board_points(board)
    found_any = 0
    for i, (a, b) in enumerate(zip(left_images, right_images)):
        if progress:
            progress(i, nl, f"corners {names[i]}")
        a, b = as_image(a, "left image"), as_image(b, "right image")
        for img, side, name in ((a, "left", names[i]), (b, "right", right_names[i])):
            s = (img.shape[1], img.shape[0])
            if size is None:
                size = s
            elif s != size:
                raise InputError(f"all calibration images must have one size: {name} ({side}) is "
                                 f"{s[0]}x{s[1]}, the first is {size[0]}x{size[1]}")
        cl, cr = find_corners(a, board), find_corners(b, board)
        found_any += (cl is not None) + (cr is not None)
        if cl is None or cr is None:
            side = "both images" if cl is None and cr is None else ("left image" if cl is None else "right image")
            skipped.append((names[i], f"board not found in the {side}"))
            continue
        common, il, ir = np.intersect1d(cl[1], cr[1], return_indices=True)
        if len(common) < 6:
            skipped.append((names[i], f"only {len(common)} corners seen in both images"))
            continue
        pl, pr = cl[0][il], cr[0][ir]
        pr = _orient(pl, pr, board)
        obj.append(ref[common])
        lp.append(pl)
        rp.append(pr)
        used.append(names[i])
    if progress:
        progress(nl, nl, "calibrating")
    if found_any == 0:
        what = (f"{board.cols}x{board.rows} chessboard (inner corners)" if board.kind == "chessboard"
                else f"{board.cols}x{board.rows} ChArUco board ({board.dictionary})")
        raise InputError(f"no {what} found in any of the {2 * nl} images; check --board (a chessboard 9x6 has "
                         f"9x6 inner corners, i.e. 10x7 squares)")
    if len(used) < 3:
        raise InputError(f"the board was found in both images of only {len(used)} of {nl} pairs; calibration "
                         f"needs at least 3 (better 10-20 views at varied angles)")
    res = calibrate_rig_points(obj, lp, rp, size, fix_k3=fix_k3, rational=rational, names=used)
    res.skipped = skipped
    res.options.update(board=f"{board.cols}x{board.rows}", square=board.square, kind=board.kind, pairs=nl)
    res.timings["corners"] = time.perf_counter() - t0 - res.timings["total"]
    res.timings["total"] = time.perf_counter() - t0
    return res
