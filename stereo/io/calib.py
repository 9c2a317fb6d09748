"""Middlebury 2014 ``calib.txt`` (Scharstein et al., "High-resolution stereo datasets with
subpixel-accurate ground truth", GCPR 2014).

A file of ``key=value`` lines::

    cam0=[3997.684 0 1176.728; 0 3997.684 1011.728; 0 0 1]
    cam1=[3997.684 0 1307.839; 0 3997.684 1011.728; 0 0 1]
    doffs=131.111
    baseline=193.001
    width=2964
    height=1988
    ndisp=280
    isint=0
    vmin=31
    vmax=257
    dyavg=0.918
    dymax=1.516

``cam0``/``cam1`` are the intrinsics of the rectified left/right cameras, ``doffs = cx1 - cx0`` (pixels),
``baseline`` in millimetres, so that depth ``Z = baseline * f / (d + doffs)`` is in millimetres.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import numpy as np

from ._files import read_text
from ..errors import FormatError

_INT_KEYS = ("width", "height", "ndisp", "isint")
_FLOAT_KEYS = ("doffs", "baseline", "vmin", "vmax", "dyavg", "dymax")
_MATRIX_KEYS = ("cam0", "cam1")
_LINE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*?)\s*$")


@dataclass(frozen=True, eq=False)
class Calib:
    """The content of a Middlebury 2014 ``calib.txt``; optional keys absent from the file are ``None``.

    ``doffs`` defaults to ``cam1[0, 2] - cam0[0, 2]`` when the file has ``cam1`` but no ``doffs``, else 0.
    Unknown keys are kept (as strings) in ``extra``.
    """

    cam0: np.ndarray
    baseline: float
    cam1: np.ndarray | None = None
    doffs: float = 0.0
    width: int | None = None
    height: int | None = None
    ndisp: int | None = None
    isint: int | None = None
    vmin: float | None = None
    vmax: float | None = None
    dyavg: float | None = None
    dymax: float | None = None
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def focal(self) -> float:
        """Focal length in pixels of the rectified left camera, ``cam0[0, 0]``."""
        return float(self.cam0[0, 0])

    @property
    def cx(self) -> float:
        """Principal point column of the left camera, ``cam0[0, 2]``."""
        return float(self.cam0[0, 2])

    @property
    def cy(self) -> float:
        """Principal point row of the left camera, ``cam0[1, 2]``."""
        return float(self.cam0[1, 2])

    @property
    def cx1(self) -> float | None:
        """Principal point column of the right camera, ``cam1[0, 2]`` (None without ``cam1``)."""
        return None if self.cam1 is None else float(self.cam1[0, 2])


def _parse_matrix(text: str, where: str) -> np.ndarray:
    t = text.strip()
    if not (t.startswith("[") and t.endswith("]")):
        raise FormatError(f"{where}: expected a 3x3 matrix like [f 0 cx; 0 f cy; 0 0 1], got {text!r}")
    rows = [r.split() for r in t[1:-1].split(";")]
    if len(rows) != 3 or any(len(r) != 3 for r in rows):
        raise FormatError(f"{where}: expected a 3x3 matrix like [f 0 cx; 0 f cy; 0 0 1], got {text!r}")
    try:
        m = np.array([[float(v) for v in r] for r in rows], dtype=np.float64)
    except ValueError:
        raise FormatError(f"{where}: matrix entries must be numbers, got {text!r}") from None
    if not np.isfinite(m).all():
        raise FormatError(f"{where}: matrix entries must be finite, got {text!r}")
    if m[0, 0] <= 0 or m[1, 1] <= 0:
        raise FormatError(f"{where}: focal lengths must be positive, got fx={m[0, 0]:g}, fy={m[1, 1]:g}")
    return m


def _parse_number(text: str, where: str, integer: bool):
    try:
        v = float(text)
    except ValueError:
        raise FormatError(f"{where}: expected a{'n integer' if integer else ' number'}, got {text!r}") from None
    if not np.isfinite(v):
        raise FormatError(f"{where}: expected a finite number, got {text!r}")
    if integer:
        if not v.is_integer():
            raise FormatError(f"{where}: expected an integer, got {text!r}")
        return int(v)
    return v


def read_calib(path: str | os.PathLike) -> Calib:
    """Read a Middlebury 2014 ``calib.txt``.

    Parameters
    ----------
    path : str or os.PathLike
        The file; ``cam0`` and ``baseline`` are required, every other key is optional (``#`` comment lines
        and blank lines are skipped).

    Returns
    -------
    Calib
        ``cam0`` / ``cam1`` float64 (3, 3), ``baseline`` (millimetres), ``doffs`` (pixels; from
        ``cam1[0, 2] - cam0[0, 2]`` when the file has no ``doffs``, else 0), the optional integer and float
        keys (None when absent) and unknown keys as strings in ``extra``.

    Raises
    ------
    FormatError
        For a missing or non-text file, a malformed line (naming its number), a repeated key, or values out of
        range (baseline, width, height, ndisp must be positive).
    """
    p, text = read_text(path, "calib file")
    values: dict = {}
    extra: dict = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        where = f"calib file {str(p)!r}, line {lineno}"
        m = _LINE.match(line)
        if m is None:
            shown = line.strip()
            raise FormatError(f"{where}: expected 'key=value', got {shown[:60]!r}")
        key, val = m.group(1), m.group(2)
        if key in values or key in extra:
            raise FormatError(f"{where}: key {key!r} appears twice")
        if val == "":
            raise FormatError(f"{where}: key {key!r} has no value")
        if key in _MATRIX_KEYS:
            values[key] = _parse_matrix(val, f"{where} ({key})")
        elif key in _INT_KEYS:
            values[key] = _parse_number(val, f"{where} ({key})", integer=True)
        elif key in _FLOAT_KEYS:
            values[key] = _parse_number(val, f"{where} ({key})", integer=False)
        else:
            extra[key] = val
    for key in ("cam0", "baseline"):
        if key not in values:
            raise FormatError(f"calib file {str(p)!r} has no {key!r} line (required)")
    if values["baseline"] <= 0:
        raise FormatError(f"calib file {str(p)!r}: baseline must be positive, got {values['baseline']:g}")
    for key in ("width", "height", "ndisp"):
        if key in values and values[key] < 1:
            raise FormatError(f"calib file {str(p)!r}: {key} must be a positive integer, got {values[key]}")
    if "doffs" not in values:
        values["doffs"] = float(values["cam1"][0, 2] - values["cam0"][0, 2]) if "cam1" in values else 0.0
    return Calib(extra=extra, **values)
