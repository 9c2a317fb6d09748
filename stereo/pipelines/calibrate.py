"""``calibrate()``: a stereo rig from image files of a calibration target (geometry.calibration on files)."""

from __future__ import annotations

import glob
import os
from pathlib import Path
from typing import Callable, Sequence

from ..errors import InputError
from ..geometry.calibration import Board, CalibrationResult, calibrate_rig


def expand_images(pattern: str | os.PathLike | Sequence, what: str) -> list[Path]:
    """Files matching a glob ``pattern`` (or the given list of paths), sorted by name.

    Parameters
    ----------
    pattern : str, os.PathLike or sequence of them
        A shell-style pattern like ``'L*.png'``, or the files themselves.
    what : str
        Name for the error message (``"--left"``).

    Returns
    -------
    list of pathlib.Path
    """
    if isinstance(pattern, (str, os.PathLike)):
        files = sorted(glob.glob(str(pattern)))
        if not files:
            raise InputError(f"{what}: no file matches {str(pattern)!r}")
    else:
        files = [str(p) for p in pattern]
        if not files:
            raise InputError(f"{what}: no files given")
    return [Path(f) for f in files if not Path(f).is_dir()]


def calibrate(left, right, *, board: str | tuple[int, int] = (9, 6), square: float, kind: str = "chessboard",
              marker: float | None = None, dictionary: str = "DICT_5X5_100", fix_k3: bool = True,
              rational: bool = False, progress: Callable[[int, int, str], None] | None = None) -> CalibrationResult:
    """Calibrate a stereo rig from pairs of views of a chessboard or ChArUco board.

    Parameters
    ----------
    left, right : str or sequence of paths
        Glob patterns (``'L*.png'``) or lists of the left and right images; pairs are formed in sorted
        name order.
    board : str or (int, int)
        ``"9x6"`` or ``(9, 6)``: inner corners of a chessboard, squares of a ChArUco board.
    square : float
        Side of a square (> 0), in the units wanted for the rig's ``T`` (e.g. metres).
    kind : {"chessboard", "charuco"}
        The target.
    marker, dictionary
        ChArUco only: marker side (default 0.7 ``square``) and ArUco dictionary.
    fix_k3, rational : bool
        Distortion model (see :func:`stereo.geometry.calibration.calibrate_rig_points`).
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    CalibrationResult
    """
    from ..io.images import read_image

    cols, rows = board if not isinstance(board, str) else _parse(board)
    b = Board(cols, rows, square, kind=kind, marker=marker, dictionary=dictionary)
    lf = expand_images(left, "--left")
    rt = expand_images(right, "--right")
    if len(lf) != len(rt):
        raise InputError(f"--left matches {len(lf)} files but --right matches {len(rt)}; they must pair up")
    n = len(lf)
    imgs_l, imgs_r = [], []
    for i, (a, c) in enumerate(zip(lf, rt)):
        if progress:
            progress(i, 2 * n, f"reading {a.name}")
        imgs_l.append(read_image(a, gray=True))
        imgs_r.append(read_image(c, gray=True))

    def prog(done, total, label):
        if progress:
            progress(n + done, n + total, label)

    res = calibrate_rig(imgs_l, imgs_r, b, names=[p.name for p in lf], right_names=[p.name for p in rt],
                        fix_k3=fix_k3, rational=rational, progress=prog)
    res.options.update(left=[str(p) for p in lf], right=[str(p) for p in rt])
    return res


def _parse(text):
    from ..geometry.calibration import parse_board

    return parse_board(text)
