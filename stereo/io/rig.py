"""Stereo rig files: read and write a :class:`stereo.geometry.rig.Rig`.

Formats (chosen by extension, then by content for ``.txt``):

* OpenCV FileStorage YAML (``.yaml``/``.yml``) or XML (``.xml``) with the keys ``K1``, ``D1``, ``K2``,
  ``D2``, ``R``, ``T`` (``!!opencv-matrix`` or plain sequences) and ``image_size: [width, height]``; optional
  ``Q`` (4x4) and ``roi1``/``roi2`` (``[x, y, w, h]``) of a rectified rig, and any other scalar (``rms``...).
  ``cv2.FileStorage`` reads what :func:`write_rig` writes, and a file written by hand in that form::

      %YAML:1.0
      K1: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 700., 0., 320., 0., 700., 240., 0., 0., 1. ]
      D1: [ 0., 0., 0., 0., 0. ]
      K2: ...
      R: !!opencv-matrix {rows: 3, cols: 3, dt: d, data: [...]}
      T: [ -0.12, 0., 0. ]
      image_size: [ 640, 480 ]

* JSON (``.json``): an object with the same keys, matrices as nested lists (or flat lists).
* Middlebury 2014 ``calib.txt`` (``cam0=[...]`` lines; :mod:`stereo.io.calib`): a rectified rig, baseline in
  millimetres.
* KITTI ``calib_cam_to_cam.txt`` (``K_02:``, ``P_rect_02:``, ...): by default the rectified rig of cameras 2
  and 3 from ``P_rect_02``/``P_rect_03`` and ``S_rect_02`` (the benchmark's images are rectified);
  ``kitti="raw"`` gives the unrectified rig from ``K_0i``, ``D_0i``, ``R_0i``, ``T_0i``, ``S_0i``.
* KITTI per-frame ``calib/NNNNNN.txt`` (``P0:`` ... ``P3:``): the rectified rig of ``P2``/``P3`` (``cameras``
  chooses another pair, e.g. ``(0, 1)`` for the grey cameras of KITTI 2012). These files hold no image size:
  pass ``image_size``.

For KITTI's rectified rigs the baseline is the x part of the projection matrices' offsets,
``B = (P_a[0, 3] - P_b[0, 3]) / f``, so ``Z = f B / d`` as in KITTI's development kit; their sub-millimetre
y/z offsets are kept in ``extra["T_full"]``. Metres.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np

from ..errors import FormatError, InputError
from ..geometry.rig import Rig, rectified_q
from ._atomic import atomic_path
from ._files import read_bytes

__all__ = ["read_rig", "write_rig", "RIG_KEYS"]

#: The keys every rig file has (OpenCV's stereoCalibrate names).
RIG_KEYS = ("K1", "D1", "K2", "D2", "R", "T", "image_size")
_OPTIONAL = ("Q", "roi1", "roi2")
_KITTI_MODES = ("rectified", "raw")


def _fail(p, msg):
    raise FormatError(f"rig file {str(p)!r}: {msg}")


def _build(p, values: dict, extra: dict) -> Rig:
    missing = [k for k in RIG_KEYS if k not in values]
    if missing:
        _fail(p, f"missing key{'s' if len(missing) > 1 else ''} {', '.join(missing)} (a rig needs "
                 f"{', '.join(RIG_KEYS)})")
    try:
        return Rig(values["K1"], values["D1"], values["K2"], values["D2"], values["R"], values["T"],
                   tuple(np.asarray(values["image_size"], dtype=np.float64).reshape(-1)[:3]),
                   Q=values.get("Q"), roi1=values.get("roi1"), roi2=values.get("roi2"), name=Path(p).name,
                   extra=extra)
    except InputError as e:
        raise FormatError(f"rig file {str(p)!r}: {str(e).split(': ', 1)[-1]}") from None


def _check_size(p, size):
    s = np.asarray(size, dtype=np.float64).reshape(-1)
    if s.size != 2 or not np.isfinite(s).all() or not (s == np.round(s)).all():
        _fail(p, f"image_size must be two integers [width, height], got {np.asarray(size).tolist()}")


# ---------------------------------------------------------------- OpenCV FileStorage

def _matrix_problem(node) -> str:
    """What an opencv-matrix map ``node`` that ``cv2.FileNode.mat`` refuses lacks, in words."""
    missing = [k for k in ("rows", "cols", "dt", "data") if node.getNode(k).empty()]
    if missing:
        return f"no {', '.join(missing)}"
    rows, cols, data = node.getNode("rows"), node.getNode("cols"), node.getNode("data")
    if not (rows.isInt() and cols.isInt()):
        return "rows and cols must be integers"
    if data.size() != int(rows.real()) * int(cols.real()):
        return f"data has {data.size()} numbers for {int(rows.real())}x{int(cols.real())}"
    return f"dt {node.getNode('dt').string()!r} is not an OpenCV element type such as d or f"


def _read_fs(p: Path) -> Rig:
    import cv2

    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_AUTO)
    except (cv2.error, SystemError) as e:  # a parse error surfaces as SystemError from the constructor
        msg = " ".join(str(getattr(e, "__cause__", None) or e).split())
        # OpenCV's text: "OpenCV(x) <source>:<line>: error: (-212:Parsing error) <where>: <what> in function ..."
        what = msg.split("error: ", 1)[-1] if "error: " in msg else (msg or type(e).__name__)
        empty = p.stat().st_size == 0 if p.is_file() else False
        _fail(p, "the file is empty" if empty else f"not a valid OpenCV FileStorage YAML/XML file ({what[:200]})")
    if not fs.isOpened():
        _fail(p, "cannot be opened by cv2.FileStorage")
    values, extra = {}, {}
    try:
        for key in fs.root().keys():
            node = fs.getNode(key)
            if node.isSeq():
                vals = [node.at(i) for i in range(node.size())]
                if not all(v.isReal() or v.isInt() for v in vals):
                    _fail(p, f"{key} must be a list of numbers")
                val = np.array([v.real() for v in vals], dtype=np.float64)
            elif node.isMap():
                try:
                    val = node.mat()
                except cv2.error:  # OpenCV asserts on an incomplete opencv-matrix (e.g. a ROS camera_info entry)
                    _fail(p, f"{key} is not a complete opencv-matrix ({_matrix_problem(node)}; it needs rows, "
                             f"cols, dt and rows x cols numbers in data)")
                if val is None:
                    _fail(p, f"{key} is a map but not an opencv-matrix")
                val = np.asarray(val, dtype=np.float64)
            elif node.isReal() or node.isInt():
                val = float(node.real())
            elif node.isString():
                val = node.string()
            else:
                continue
            if key in RIG_KEYS or key in _OPTIONAL:
                if isinstance(val, (float, str)):
                    _fail(p, f"{key} must be a matrix or a list of numbers, got {val!r}")
                values[key] = val
            else:
                extra[key] = val
    finally:
        fs.release()
    if "image_size" in values:
        _check_size(p, values["image_size"])
    return _build(p, values, extra)


def _write_fs(path: Path, rig: Rig) -> None:
    import cv2

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if not fs.isOpened():
        raise FormatError(f"cannot write rig file {str(path)!r}")
    try:
        for key in ("K1", "D1", "K2", "D2", "R"):
            v = np.asarray(getattr(rig, key), dtype=np.float64)
            fs.write(key, v.reshape(1, -1) if key.startswith("D") else v)
        fs.write("T", rig.T.reshape(3, 1))
        for key, vals in (("image_size", rig.image_size), ("roi1", rig.roi1), ("roi2", rig.roi2)):
            if vals is None:
                continue
            fs.startWriteStruct(key, cv2.FileNode_SEQ | cv2.FileNode_FLOW)
            for v in vals:
                fs.write("", int(v))
            fs.endWriteStruct()
        if rig.Q is not None:
            fs.write("Q", rig.Q)
        for k, v in rig.extra.items():
            if isinstance(v, (int, float, np.integer, np.floating)) and np.isfinite(v):
                fs.write(str(k), float(v))
            elif isinstance(v, str):
                fs.write(str(k), v)
            elif isinstance(v, np.ndarray) and v.dtype.kind in "fiu" and v.ndim <= 2 and v.size:
                fs.write(str(k), np.atleast_2d(v.astype(np.float64)))
    finally:
        fs.release()


# ---------------------------------------------------------------- JSON

def _read_json(p: Path, data: bytes) -> Rig:
    try:
        obj = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        _fail(p, f"not valid JSON ({e})")
    if not isinstance(obj, dict):
        _fail(p, "expected a JSON object with keys " + ", ".join(RIG_KEYS))
    values, extra = {}, {}
    for k, v in obj.items():
        if k in RIG_KEYS or k in _OPTIONAL:
            if v is None and k in _OPTIONAL:
                continue
            try:
                values[k] = np.asarray(v, dtype=np.float64)
            except (TypeError, ValueError):
                _fail(p, f"{k} must be numbers (a nested list), got {str(v)[:60]!r}")
        else:
            extra[k] = v
    if "image_size" in values:
        _check_size(p, values["image_size"])
    return _build(p, values, extra)


def _write_json(path: Path, rig: Rig) -> None:
    obj = {k: np.asarray(getattr(rig, k)).tolist() for k in ("K1", "D1", "K2", "D2", "R", "T")}
    obj["image_size"] = list(rig.image_size)
    if rig.Q is not None:
        obj["Q"] = rig.Q.tolist()
    for k in ("roi1", "roi2"):
        if getattr(rig, k) is not None:
            obj[k] = list(getattr(rig, k))
    for k, v in rig.extra.items():
        if isinstance(v, (int, float, str, bool)) or v is None:
            obj[k] = v
        elif isinstance(v, (np.integer, np.floating)):
            obj[k] = v.item()
        elif isinstance(v, np.ndarray):
            obj[k] = v.tolist()
    path.write_text(json.dumps(obj, indent=2) + "\n")


# ---------------------------------------------------------------- KITTI

_KITTI_LINE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*:\s*(.*?)\s*$")


def _kitti_values(p: Path, text: str) -> dict:
    out = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        m = _KITTI_LINE.match(line)
        if m is None:
            _fail(p, f"line {lineno}: expected 'KEY: values', got {line.strip()[:60]!r}")
        key, val = m.group(1), m.group(2)
        if key == "calib_time":
            continue
        try:
            out[key] = np.array([float(v) for v in val.split()], dtype=np.float64)
        except ValueError:
            _fail(p, f"line {lineno} ({key}): expected numbers, got {val[:60]!r}")
    return out


def _need(p, vals, key, n):
    if key not in vals:
        _fail(p, f"missing key {key} (a KITTI calibration needs it for this pair)")
    if vals[key].size != n:
        _fail(p, f"{key} must have {n} numbers, got {vals[key].size}")
    return vals[key]


def _rectified_from_p(p, Pa, Pb, size, extra) -> Rig:
    Pa, Pb = Pa.reshape(3, 4), Pb.reshape(3, 4)
    K1, K2 = Pa[:, :3].copy(), Pb[:, :3].copy()
    f = K1[0, 0]
    if f <= 0 or K2[0, 0] <= 0:
        _fail(p, "projection matrices must have positive focal lengths")
    ta = np.linalg.solve(K1, Pa[:, 3])
    tb = np.linalg.solve(K2, Pb[:, 3])
    B = float((Pa[0, 3] - Pb[0, 3]) / f)
    if not B > 0:
        _fail(p, f"the second camera must be right of the first (baseline {B:g} <= 0)")
    extra = dict(extra, T_full=(tb - ta))
    Q = rectified_q(float(f), float(K1[0, 2]), float(K1[1, 2]), float(K2[0, 2]), B)
    try:
        return Rig(K1, np.zeros(5), K2, np.zeros(5), np.eye(3), np.array([-B, 0.0, 0.0]), size, Q=Q,
                   name=p.name, extra=extra)
    except InputError as e:
        raise FormatError(f"rig file {str(p)!r}: {str(e).split(': ', 1)[-1]}") from None


def _read_kitti(p: Path, text: str, *, cameras, kitti: str, image_size) -> Rig:
    vals = _kitti_values(p, text)
    a, b = (2, 3) if cameras is None else (int(cameras[0]), int(cameras[1]))
    if any(k.startswith("P_rect_") or k.startswith("K_0") for k in vals):  # calib_cam_to_cam.txt
        if kitti not in _KITTI_MODES:
            raise InputError(f"kitti must be one of {', '.join(_KITTI_MODES)}, got {kitti!r}")
        if kitti == "raw":
            Ka, Kb = _need(p, vals, f"K_{a:02d}", 9), _need(p, vals, f"K_{b:02d}", 9)
            Da, Db = _need(p, vals, f"D_{a:02d}", 5), _need(p, vals, f"D_{b:02d}", 5)
            Ra = _need(p, vals, f"R_{a:02d}", 9).reshape(3, 3)
            Rb = _need(p, vals, f"R_{b:02d}", 9).reshape(3, 3)
            Ta, Tb = _need(p, vals, f"T_{a:02d}", 3), _need(p, vals, f"T_{b:02d}", 3)
            size = _need(p, vals, f"S_{a:02d}", 2)
            R = Rb @ Ra.T
            return _build(p, dict(K1=Ka, D1=Da, K2=Kb, D2=Db, R=R, T=Tb - R @ Ta, image_size=size), {})
        Pa, Pb = _need(p, vals, f"P_rect_{a:02d}", 12), _need(p, vals, f"P_rect_{b:02d}", 12)
        size = _need(p, vals, f"S_rect_{a:02d}", 2)
        return _rectified_from_p(p, Pa, Pb, tuple(size), {})
    Pa, Pb = _need(p, vals, f"P{a}", 12), _need(p, vals, f"P{b}", 12)
    if image_size is None:
        _fail(p, "a KITTI P0..P3 file has no image size: pass image_size=(width, height) (the CLI takes it "
                 "from the images)")
    from ..geometry.camera import principal_point_outside

    for P, cam in ((Pa, a), (Pb, b)):
        why = principal_point_outside(P.reshape(3, 4)[:, :3], int(image_size[0]), int(image_size[1]))
        if why is not None:
            _fail(p, f"camera P{cam}: {why}")
    return _rectified_from_p(p, Pa, Pb, tuple(image_size), {})


# ---------------------------------------------------------------- entry points

def read_rig(path: str | os.PathLike, *, image_size: tuple[int, int] | None = None,
             cameras: tuple[int, int] | None = None, kitti: str = "rectified") -> Rig:
    """Read a stereo rig from OpenCV YAML/XML, JSON, Middlebury ``calib.txt`` or a KITTI calibration.

    Parameters
    ----------
    path : str or os.PathLike
        The file; its format comes from the extension (``.yaml``, ``.yml``, ``.xml``, ``.json``) or, for
        other names, from its content (``cam0=`` lines: Middlebury; ``P_rect_02:`` / ``P2:`` lines: KITTI).
    image_size : (int, int), optional
        ``(width, height)``, used only for formats that do not store it (KITTI ``P0..P3`` files).
    cameras : (int, int), optional
        KITTI camera indices of the left and right camera (default ``(2, 3)``, the colour pair).
    kitti : {"rectified", "raw"}
        For ``calib_cam_to_cam.txt``: the rectified rig (``P_rect``) or the raw cameras (``K``, ``D``, ``R``, ``T``).

    Returns
    -------
    Rig
        ``X2 = R X1 + T``; ``Q`` set for the rectified formats.

    Raises
    ------
    FormatError
        For a missing or unreadable file, or missing keys (named in the message).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    p, data = read_bytes(p, "rig file")
    if suffix in (".yaml", ".yml", ".xml"):
        return _read_fs(p)
    if suffix == ".json":
        return _read_json(p, data)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        _fail(p, "not a text file (expected .yaml, .yml, .xml, .json, calib.txt or a KITTI calibration)")
    head = text.lstrip()
    if head.startswith("%YAML") or head.startswith("<?xml"):
        return _read_fs(p)
    if head.startswith("{"):
        return _read_json(p, data)
    if re.search(r"^\s*cam0\s*=", text, re.M):
        from .calib import read_calib

        cal = read_calib(p)
        try:
            return Rig.from_calib(cal)
        except InputError as e:
            raise FormatError(f"rig file {str(p)!r}: {e}") from None
    if re.search(r"^\s*(P_rect_0\d|P\d|K_0\d)\s*:", text, re.M):
        return _read_kitti(p, text, cameras=cameras, kitti=kitti, image_size=image_size)
    _fail(p, "unknown rig format: expected OpenCV YAML/XML (keys " + ", ".join(RIG_KEYS)
             + "), JSON, a Middlebury calib.txt or a KITTI calibration")


def write_rig(path: str | os.PathLike, rig: Rig, *, overwrite: bool = False) -> Path:
    """Write ``rig`` atomically as OpenCV FileStorage YAML/XML (by extension) or JSON (``.json``).

    Parameters
    ----------
    path : str or os.PathLike
        Output file: ``.yaml``, ``.yml``, ``.xml`` or ``.json``.
    rig : Rig
        The rig; ``Q`` and ``roi1``/``roi2`` are written when set, scalars of ``rig.extra`` as extra keys.
    overwrite : bool
        Replace an existing file (default: refuse).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".yaml", ".yml", ".xml", ".json"):
        raise InputError(f"rig output {str(p)!r}: unknown format {suffix or '(no extension)'}; valid extensions: "
                         f".yaml, .yml, .xml, .json")
    with atomic_path(p, overwrite=overwrite, what="rig output") as tmp:
        if suffix == ".json":
            _write_json(tmp, rig)
        else:
            _write_fs(tmp, rig)
    return p
