"""Camera sets: Middlebury ``*_par.txt``, COLMAP text models, VGG ``*.P`` folders and a JSON format.

All readers return ``dict[name, Camera]`` (name = the image file name) with the conventions of
:mod:`stereo.geometry.camera`: ``x_cam = R @ x_world + t``, ``x_img ~ K @ x_cam``, the centre of the top-left
pixel at (0, 0), depth = camera-frame z in the units of ``t``.

Formats
-------
Middlebury multi-view (Seitz et al., CVPR 2006) ``*_par.txt``::

    N
    name k11 k12 k13 k21 k22 k23 k31 k32 k33 r11 r12 r13 r21 r22 r23 r31 r32 r33 t1 t2 t3
    ...

The file has no image size: it is read from the image next to the file (or in ``images_dir``), or given by
``size=(width, height)``; failing both it is estimated as ``2 * (c + 0.5)`` from the principal point and
``extra["size_estimated"]`` is set.

COLMAP text model (Schönberger & Frahm, CVPR 2016), a folder with ``cameras.txt``, ``images.txt`` and
optionally ``points3D.txt``:

* ``cameras.txt``: ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS...`` with models ``SIMPLE_PINHOLE`` (f cx cy),
  ``PINHOLE`` (fx fy cx cy), ``SIMPLE_RADIAL`` (f cx cy k), ``RADIAL`` (f cx cy k1 k2) and ``OPENCV``
  (fx fy cx cy k1 k2 p1 p2). COLMAP puts the centre of the top-left pixel at (0.5, 0.5): the principal
  point is shifted by -0.5 here. Distortion is kept in ``Camera.extra["distortion"]`` (OpenCV order
  ``k1 k2 p1 p2``) and removed from the images by :func:`undistort_image` (OpenCV ``cv2.undistort`` with the
  same ``K``, so the undistorted image is the pinhole image of ``Camera.K``).
* ``images.txt``: pairs of lines ``IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`` then the 2D points
  ``X Y POINT3D_ID ...``; the quaternion and translation are world-to-camera.
* ``points3D.txt``: ``POINT3D_ID X Y Z R G B ERROR TRACK...``. When present, each camera gets
  ``extra["depth_range"] = (near, far)``: the 1st and 99th percentiles of the depths of the points that
  image observes, widened by 10 %.

VGG multi-view folders (Oxford "Merton College I" and friends): ``2D/NNN.P`` (3x4 projection matrices) and
``images/NNN.jpg``; ``P`` is decomposed into ``K [R | t]`` (``cv2.decomposeProjectionMatrix``). If
``3D/p3d`` exists, its points give ``extra["depth_range"]`` as for COLMAP.

JSON (this project's own format; written by ``stereo sweep --all`` and read by ``stereo fuse``)::

    {"cameras": [
        {"name": "view.png",
         "K": [[fx, s, cx], [0, fy, cy], [0, 0, 1]],
         "R": [[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]],
         "t": [t1, t2, t3],
         "width": W, "height": H,
         "depth_range": [near, far],                          (optional)
         "distortion": {"model": "OPENCV", "coeffs": [k1, k2, p1, p2]}   (optional)
        }, ...]}

Every malformed line raises :class:`~stereo.errors.FormatError` naming the file and the line number.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from ..errors import FormatError, InputError
from ..geometry.camera import Camera, principal_point_outside
from ._atomic import atomic_path, check_output_path
from ._files import image_header_size, read_bytes, read_text, resolve_in_folder
from .images import find_image

__all__ = ["read_cameras", "read_par", "read_colmap", "read_vgg", "read_cameras_json", "write_cameras_json",
           "undistort_image", "view_stem", "view_stems", "COLMAP_MODELS"]

#: COLMAP camera model -> number of parameters
COLMAP_MODELS = {"SIMPLE_PINHOLE": 3, "PINHOLE": 4, "SIMPLE_RADIAL": 4, "RADIAL": 5, "OPENCV": 8}


# --------------------------------------------------------------------------------------------- helpers

def _floats(fields: list[str], where: str) -> list[float]:
    out = []
    for f in fields:
        try:
            v = float(f)
        except ValueError:
            raise FormatError(f"{where}: expected a number, got {f!r}") from None
        if not math.isfinite(v):
            raise FormatError(f"{where}: expected a finite number, got {f!r}")
        out.append(v)
    return out


def _make_camera(K, R, t, width, height, name, extra, where: str) -> Camera:
    try:
        return Camera(K, R, t, width, height, name, extra)
    except InputError as e:
        raise FormatError(f"{where}: {e}") from None


def _read_lines(path: Path, what: str = "camera file") -> list[str]:
    return read_text(path, what)[1].splitlines()


def _image_size(folder: Path, name: str) -> tuple[int, int] | None:
    """(width, height) of image ``name`` in ``folder`` from its header, or None (names that leave the
    folder are refused)."""
    path = resolve_in_folder(folder, name, "image name")
    if path is None:
        return None
    try:
        return image_header_size(read_bytes(path, "image file")[1])
    except FormatError:  # unreadable: the caller falls back
        return None


def _depth_range(depths: np.ndarray) -> tuple[float, float] | None:
    d = depths[np.isfinite(depths) & (depths > 0)]
    if d.size < 1:
        return None
    lo, hi = np.percentile(d, [1.0, 99.0])
    return float(lo / 1.1), float(hi * 1.1)


def _points_range(cam: Camera, X: np.ndarray) -> tuple[float, float] | None:
    """Depth range of the points ``X`` that project inside ``cam`` in front of it."""
    if X.size == 0:
        return None
    uv, z = cam.project(X)
    ok = (z > 0) & (uv[:, 0] >= -0.5) & (uv[:, 0] <= cam.width - 0.5) & (uv[:, 1] >= -0.5) & \
         (uv[:, 1] <= cam.height - 0.5)
    return _depth_range(z[ok])


# ------------------------------------------------------------------------------------------ view names

_STEM_EXTS = (".png", ".jpg", ".jpeg", ".ppm", ".pgm", ".pnm", ".tif", ".tiff", ".bmp", ".pfm", ".npy")


def view_stem(name: str) -> str:
    """The file stem under which per-view outputs of view ``name`` are written (``<stem>.pfm``, ``<stem>.png``),
    and by which :func:`stereo.fuse` finds a camera for a depth file.

    The rule: drop an image extension, join sub-folders with ``-`` (``cam0/0001.png`` -> ``cam0-0001``),
    drop ``.``/``..`` parts, replace characters other than letters, digits and ``._+-`` with ``_`` and a
    leading ``.`` with ``_`` (so every stem is a plain, visible file name inside the output folder). Use
    :func:`view_stems` for a set of views: it refuses names whose stems collide.

    Parameters
    ----------
    name : str
        A view (image) name of a camera set.

    Returns
    -------
    str
        The stem, never empty.
    """
    parts = [q for q in re.split(r"[\\/]+", str(name)) if q not in ("", ".", "..")]
    if parts and "." + parts[-1].rsplit(".", 1)[-1].lower() in _STEM_EXTS and "." in parts[-1]:
        parts[-1] = parts[-1].rsplit(".", 1)[0]
    stem = "-".join(p for p in parts if p)
    stem = re.sub(r"[^A-Za-z0-9._+-]", "_", stem)
    if not stem or stem.startswith("."):
        stem = "_" + stem
    return stem


def view_stems(names: Iterable[str]) -> dict[str, str]:
    """``{name: view_stem(name)}`` for a set of views; :class:`~stereo.errors.InputError` if two views would
    get the same stem (e.g. ``a.png`` and ``a.jpg``), so no per-view output can replace another.

    Parameters
    ----------
    names : iterable of str
        The view names.

    Returns
    -------
    dict
        name -> stem, injective.
    """
    out: dict[str, str] = {}
    by_stem: dict[str, str] = {}
    for n in names:
        s = view_stem(n)
        if s in by_stem and by_stem[s] != n:
            raise InputError(f"views {by_stem[s]!r} and {n!r} would both be written as {s!r}; rename one of the "
                             f"images (or compute only one with --ref)")
        by_stem[s] = n
        out[n] = s
    return out


# ------------------------------------------------------------------------------------------ Middlebury

def read_par(path: str | os.PathLike, *, images_dir: str | os.PathLike | None = None,
             size: tuple[int, int] | None = None) -> dict[str, Camera]:
    """Read a Middlebury multi-view ``*_par.txt`` file (format in the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The ``*_par.txt`` file.
    images_dir : str or os.PathLike, optional
        Folder of the images, to read their sizes; default the folder of ``path``.
    size : (width, height), optional
        Image size of every view; otherwise read from each image file, else estimated as
        ``2 * (c + 0.5)`` from the principal point (and ``extra["size_estimated"]`` set).

    Returns
    -------
    dict name -> Camera
        One camera per image, keyed by the image file name (see :mod:`stereo.geometry.camera`).

    Raises
    ------
    FormatError
        For a missing file, a wrong count, a line without 22 fields, non-numbers, a repeated name or an
        invalid camera (naming the line).
    """
    p = Path(path)
    lines = _read_lines(p)
    folder = Path(images_dir) if images_dir is not None else p.parent
    body = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise FormatError(f"{str(p)!r} is empty; expected a count line then one line per image")
    first_no, first = body[0]
    try:
        count = int(first.split()[0])
        if len(first.split()) != 1 or count < 0:
            raise ValueError
    except ValueError:
        raise FormatError(f"{p.name} line {first_no}: expected the number of images, got {first.strip()!r}") from None
    rows = body[1:]
    if len(rows) != count:
        raise FormatError(f"{p.name} line {first_no}: announces {count} images but {len(rows)} camera lines follow")
    cams: dict[str, Camera] = {}
    for no, ln in rows:
        where = f"{p.name} line {no}"
        f = ln.split()
        if len(f) != 22:
            raise FormatError(f"{where}: expected 22 fields (name, 9 K, 9 R, 3 t), got {len(f)}")
        name = f[0]
        v = _floats(f[1:], where)
        K = np.array(v[0:9]).reshape(3, 3)
        R = np.array(v[9:18]).reshape(3, 3)
        t = np.array(v[18:21])
        if name in cams:
            raise FormatError(f"{where}: image {name!r} appears twice")
        extra: dict = {}
        if size is not None:
            w, h = int(size[0]), int(size[1])
        else:
            wh = _image_size(folder, name)
            if wh is None:
                w, h = round(2 * (K[0, 2] + 0.5)), round(2 * (K[1, 2] + 0.5))
                extra["size_estimated"] = True
            else:
                w, h = wh
        if not extra.get("size_estimated"):
            why = principal_point_outside(K, w, h)
            if why is not None:
                raise FormatError(f"{where}: camera {name!r}: {why}")
        cams[name] = _make_camera(K, R, t, w, h, name, extra, where)
    return cams


# ---------------------------------------------------------------------------------------------- COLMAP

def _quat_to_R(qw: float, qx: float, qy: float, qz: float) -> np.ndarray:
    q = np.array([qw, qx, qy, qz], dtype=np.float64)
    n = np.linalg.norm(q)
    if n < 1e-12:
        raise ValueError("zero quaternion")
    w, x, y, z = q / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _colmap_intrinsics(model: str, params: list[float]) -> tuple[np.ndarray, list[float]]:
    """K (pixel centres at integers) and OpenCV distortion ``[k1, k2, p1, p2]`` of a COLMAP camera."""
    if model == "SIMPLE_PINHOLE":
        f, cx, cy = params
        fx = fy = f
        dist = [0.0, 0.0, 0.0, 0.0]
    elif model == "PINHOLE":
        fx, fy, cx, cy = params
        dist = [0.0, 0.0, 0.0, 0.0]
    elif model == "SIMPLE_RADIAL":
        f, cx, cy, k = params
        fx = fy = f
        dist = [k, 0.0, 0.0, 0.0]
    elif model == "RADIAL":
        f, cx, cy, k1, k2 = params
        fx = fy = f
        dist = [k1, k2, 0.0, 0.0]
    else:  # OPENCV
        fx, fy, cx, cy, k1, k2, p1, p2 = params
        dist = [k1, k2, p1, p2]
    K = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
    return K, dist


def _colmap_lines(path: Path) -> list[tuple[int, str]]:
    return [(i + 1, ln) for i, ln in enumerate(_read_lines(path))]


def read_colmap(folder: str | os.PathLike) -> dict[str, Camera]:
    """Read a COLMAP text model folder (``cameras.txt``, ``images.txt``, optional ``points3D.txt``).

    The principal point is shifted by -0.5 (COLMAP centres the top-left pixel at (0.5, 0.5)); distortion is
    kept in ``extra["distortion"]``; with ``points3D.txt`` each camera gets ``extra["depth_range"]``.

    Parameters
    ----------
    folder : str or os.PathLike
        The model folder (or a file inside it).

    Returns
    -------
    dict name -> Camera
        One camera per image, keyed by the image file name (see :mod:`stereo.geometry.camera`).

    Raises
    ------
    FormatError
        For missing files, unsupported camera models, malformed lines (naming file and line) or repeated
        image names.
    """
    d = Path(folder)
    if d.is_file():
        d = d.parent
    cpath, ipath, ppath = d / "cameras.txt", d / "images.txt", d / "points3D.txt"
    for q in (cpath, ipath):
        if not q.is_file():
            raise FormatError(f"COLMAP model {str(d)!r} has no {q.name}")

    intr: dict[int, tuple[str, int, int, np.ndarray, list[float]]] = {}
    for no, ln in _colmap_lines(cpath):
        s = ln.strip()
        if not s or s.startswith("#"):
            continue
        where = f"cameras.txt line {no}"
        f = s.split()
        if len(f) < 4:
            raise FormatError(f"{where}: expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS..., got {len(f)} fields")
        try:
            cid, w, h = int(f[0]), int(f[2]), int(f[3])
        except ValueError:
            raise FormatError(f"{where}: CAMERA_ID, WIDTH and HEIGHT must be integers, got {f[0]!r} {f[2]!r} {f[3]!r}") from None
        model = f[1].upper()
        if model not in COLMAP_MODELS:
            raise FormatError(f"{where}: unsupported camera model {f[1]!r}; supported: {', '.join(COLMAP_MODELS)}")
        if len(f) - 4 != COLMAP_MODELS[model]:
            raise FormatError(f"{where}: model {model} takes {COLMAP_MODELS[model]} parameters, got {len(f) - 4}")
        if w < 1 or h < 1:
            raise FormatError(f"{where}: width and height must be positive, got {w}x{h}")
        K, dist = _colmap_intrinsics(model, _floats(f[4:], where))
        intr[cid] = (model, w, h, K, dist)

    cams: dict[str, Camera] = {}
    observed: dict[str, np.ndarray] = {}
    lines = [(no, ln) for no, ln in _colmap_lines(ipath) if not ln.lstrip().startswith("#")]
    i = 0
    while i < len(lines):
        no, ln = lines[i]
        if not ln.strip():  # blank header line between images is not allowed; skip blank trailing lines
            i += 1
            continue
        where = f"images.txt line {no}"
        f = ln.split()
        if len(f) < 10:
            raise FormatError(f"{where}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, got {len(f)} fields")
        try:
            int(f[0])
            cid = int(f[8])
        except ValueError:
            raise FormatError(f"{where}: IMAGE_ID and CAMERA_ID must be integers, got {f[0]!r} and {f[8]!r}") from None
        q = _floats(f[1:5], where)
        t = _floats(f[5:8], where)
        name = " ".join(f[9:])
        if cid not in intr:
            raise FormatError(f"{where}: image {name!r} uses camera {cid}, which cameras.txt does not define")
        try:
            R = _quat_to_R(*q)
        except ValueError:
            raise FormatError(f"{where}: the quaternion must not be zero") from None
        model, w, h, K, dist = intr[cid]
        extra = {"colmap_camera_id": cid}
        if any(dist):
            extra["distortion"] = {"model": model, "coeffs": list(dist)}
        if name in cams:
            raise FormatError(f"{where}: image {name!r} appears twice")
        cams[name] = _make_camera(K, R, t, w, h, name, extra, where)
        # the POINTS2D line (may be empty)
        ids = np.empty(0, dtype=np.int64)
        if i + 1 < len(lines):
            no2, ln2 = lines[i + 1]
            f2 = ln2.split()
            if len(f2) % 3 != 0:
                raise FormatError(f"images.txt line {no2}: expected triples X Y POINT3D_ID, got {len(f2)} fields")
            if f2:
                try:
                    ids = np.array([int(v) for v in f2[2::3]], dtype=np.int64)
                except ValueError:
                    raise FormatError(f"images.txt line {no2}: POINT3D_ID must be an integer") from None
                _floats(f2[0::3] + f2[1::3], f"images.txt line {no2}")
        observed[name] = ids[ids >= 0]
        i += 2

    if ppath.is_file():
        pts: dict[int, np.ndarray] = {}
        for no, ln in _colmap_lines(ppath):
            s = ln.strip()
            if not s or s.startswith("#"):
                continue
            where = f"points3D.txt line {no}"
            f = s.split()
            if len(f) < 8 or (len(f) - 8) % 2 != 0:
                raise FormatError(f"{where}: expected POINT3D_ID X Y Z R G B ERROR then (IMAGE_ID, POINT2D_IDX) pairs, "
                                  f"got {len(f)} fields")
            try:
                pid = int(f[0])
            except ValueError:
                raise FormatError(f"{where}: POINT3D_ID must be an integer, got {f[0]!r}") from None
            pts[pid] = np.array(_floats(f[1:4], where))
        for name, cam in list(cams.items()):
            ids = [k for k in observed.get(name, ()) if int(k) in pts]
            X = np.array([pts[int(k)] for k in ids]).reshape(-1, 3)
            if X.shape[0] == 0:  # no track in images.txt: use every point that projects into the view
                X = np.array(list(pts.values())).reshape(-1, 3)
            rng = _points_range(cam, X)
            if rng is not None:
                cam.extra["depth_range"] = rng
    return cams


def undistort_image(image: np.ndarray, camera: Camera) -> np.ndarray:
    """Remove the lens distortion in ``camera.extra["distortion"]`` from ``image`` (``cv2.undistort``, same
    ``K``, so the result is the pinhole image of ``camera.K``).

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        The image as read.
    camera : Camera
        Its camera.

    Returns
    -------
    (H, W) or (H, W, 3) float32
        The undistorted image; ``image`` itself (unchanged, not converted) when the camera has no
        distortion.
    """
    dist = camera.extra.get("distortion") if camera.extra else None
    if not dist or not any(dist.get("coeffs", ())):
        return image
    import cv2

    coeffs = np.asarray(dist["coeffs"], dtype=np.float64)
    img = np.ascontiguousarray(image, dtype=np.float32)
    out = cv2.undistort(img, camera.K, coeffs, None, camera.K)
    return np.ascontiguousarray(out, dtype=np.float32)


# ------------------------------------------------------------------------------------------------- VGG

def read_vgg(folder: str | os.PathLike) -> dict[str, Camera]:
    """Read a VGG multi-view folder: ``2D/NNN.P`` projection matrices and ``images/NNN.*`` images.

    Each ``P`` is decomposed into ``K [R | t]`` with positive focal lengths; with ``3D/p3d`` each camera gets
    ``extra["depth_range"]``.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder (with ``2D/`` and ``images/``, or holding the ``*.P`` files directly).

    Returns
    -------
    dict name -> Camera
        One camera per image, keyed by the image file name (see :mod:`stereo.geometry.camera`).

    Raises
    ------
    FormatError
        For a folder without ``*.P`` files or malformed matrices.
    """
    d = Path(folder)
    pdir = d / "2D" if (d / "2D").is_dir() else d
    idir = d / "images" if (d / "images").is_dir() else d
    pfiles = sorted(pdir.glob("*.P"))
    if not pfiles:
        raise FormatError(f"{str(d)!r} holds no *.P projection matrices")
    import cv2

    cams: dict[str, Camera] = {}
    for pf in pfiles:
        vals = []
        for no, ln in enumerate(_read_lines(pf), start=1):
            if ln.strip():
                f = ln.split()
                if len(f) != 4:
                    raise FormatError(f"{pf.name} line {no}: expected 4 numbers of a 3x4 matrix, got {len(f)}")
                vals.append(_floats(f, f"{pf.name} line {no}"))
        if len(vals) != 3:
            raise FormatError(f"{pf.name}: expected 3 rows of a 3x4 projection matrix, got {len(vals)}")
        P = np.array(vals)
        K, R, C, *_ = cv2.decomposeProjectionMatrix(P)
        K = K / K[2, 2]
        # make the focal lengths positive (flip the matching axes of R)
        S = np.diag(np.sign(np.diag(K)))
        K, R = K @ S, S @ R
        if np.linalg.det(R) < 0:
            R = -R  # P was given up to a negative scale
        C = (C[:3] / C[3]).ravel()
        t = -R @ C
        img = find_image(idir, pf.stem)
        name = img.name if img is not None else pf.stem + ".jpg"
        wh = _image_size(idir, name)
        extra = {}
        if wh is None:
            wh = (round(2 * (K[0, 2] + 0.5)), round(2 * (K[1, 2] + 0.5)))
            extra["size_estimated"] = True
        else:
            why = principal_point_outside(K, wh[0], wh[1])
            if why is not None:
                raise FormatError(f"{pf.name}: camera {name!r}: {why}")
        cams[name] = _make_camera(K, R, t, wh[0], wh[1], name, extra, pf.name)
    p3d = d / "3D" / "p3d"
    if p3d.is_file():
        rows = []
        for no, ln in enumerate(_read_lines(p3d), start=1):
            f = ln.split()
            if f:
                if len(f) < 3:
                    raise FormatError(f"p3d line {no}: expected X Y Z, got {len(f)} fields")
                rows.append(_floats(f[:3], f"p3d line {no}"))
        X = np.array(rows).reshape(-1, 3)
        for cam in cams.values():
            rng = _points_range(cam, X)
            if rng is not None:
                cam.extra["depth_range"] = rng
    return cams


# ------------------------------------------------------------------------------------------------ JSON

def _mat(v, shape, where, what):
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise FormatError(f"{where}: {what} must be numbers, got {v!r}") from None
    if a.shape != shape:
        raise FormatError(f"{where}: {what} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise FormatError(f"{where}: {what} must be finite")
    return a


def read_cameras_json(path: str | os.PathLike) -> dict[str, Camera]:
    """Read the project's JSON camera format (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.json`` file.

    Returns
    -------
    dict name -> Camera
        One camera per image, keyed by the image file name (see :mod:`stereo.geometry.camera`).

    Raises
    ------
    FormatError
        For invalid JSON (naming the line), missing keys, wrong shapes, non-finite values or repeated names.
    """
    p, text = read_text(path, "cameras file")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise FormatError(f"{p.name} line {e.lineno}: invalid JSON ({e.msg})") from None
    except RecursionError:
        raise FormatError(f"{p.name}: JSON nested too deeply to be a camera file") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("cameras"), list):
        raise FormatError(f"{p.name}: expected an object with a list \"cameras\"")
    cams: dict[str, Camera] = {}
    for i, c in enumerate(doc["cameras"]):
        where = f"{p.name} camera {i}"
        if not isinstance(c, dict):
            raise FormatError(f"{where}: expected an object, got {type(c).__name__}")
        missing = [k for k in ("name", "K", "R", "t", "width", "height") if k not in c]
        if missing:
            raise FormatError(f"{where}: missing {', '.join(missing)}")
        name = str(c["name"])
        where = f"{p.name} camera {i} ({name})"
        K = _mat(c["K"], (3, 3), where, "K")
        R = _mat(c["R"], (3, 3), where, "R")
        t = _mat(c["t"], (3,), where, "t")
        try:
            w, h = int(c["width"]), int(c["height"])
        except (TypeError, ValueError, OverflowError):
            raise FormatError(f"{where}: width and height must be integers, got {c['width']!r}, {c['height']!r}") from None
        extra = {}
        if "depth_range" in c:
            dr = _mat(c["depth_range"], (2,), where, "depth_range")
            extra["depth_range"] = (float(dr[0]), float(dr[1]))
        if "distortion" in c:
            dist = c["distortion"]
            if not isinstance(dist, dict) or not isinstance(dist.get("coeffs"), list):
                raise FormatError(f"{where}: distortion must be an object with \"coeffs\"")
            co = _mat(dist["coeffs"], (len(dist["coeffs"]),), where, "distortion coeffs")
            extra["distortion"] = {"model": str(dist.get("model", "OPENCV")), "coeffs": co.tolist()}
        if name in cams:
            raise FormatError(f"{where}: image {name!r} appears twice")
        cams[name] = _make_camera(K, R, t, w, h, name, extra, where)
    return cams


def write_cameras_json(path: str | os.PathLike, cameras: Mapping[str, Camera] | Iterable[Camera], *,
                       overwrite: bool = False) -> Path:
    """Write cameras in the JSON format of the module docstring, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Output file.
    cameras : mapping name -> Camera or iterable of Camera
        The cameras (a sequence uses each camera's ``name``); ``depth_range`` and ``distortion`` from
        ``extra`` are written too.
    overwrite : bool, default False
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    items = list(cameras.items()) if isinstance(cameras, Mapping) else [(c.name, c) for c in cameras]
    p = check_output_path(path, overwrite=overwrite, what="cameras file")
    out = []
    for name, c in items:
        rec = {"name": name or c.name, "K": c.K.tolist(), "R": c.R.tolist(), "t": c.t.tolist(),
               "width": int(c.width), "height": int(c.height)}
        if c.extra and "depth_range" in c.extra:
            rec["depth_range"] = [float(v) for v in c.extra["depth_range"]]
        if c.extra and "distortion" in c.extra:
            rec["distortion"] = {"model": str(c.extra["distortion"].get("model", "OPENCV")),
                                 "coeffs": [float(v) for v in c.extra["distortion"]["coeffs"]]}
        out.append(rec)
    with atomic_path(p, overwrite=overwrite, what="cameras file") as tmp:
        tmp.write_text(json.dumps({"cameras": out}, indent=1) + "\n")
    return p


# ---------------------------------------------------------------------------------------------- detect

def read_cameras(path: str | os.PathLike, **kwargs) -> dict[str, Camera]:
    """Read a camera set, the format chosen from the path.

    * a ``.json`` file (or a folder with ``cameras.json``): the JSON format;
    * ``cameras.txt`` / ``images.txt`` or a folder holding them (also ``sparse/`` or ``sparse/0/`` below it):
      a COLMAP text model;
    * a ``*_par.txt`` file (or a ``.txt`` starting with an image count), or a folder holding exactly one
      ``*_par.txt``: Middlebury;
    * a folder with ``2D/*.P`` (or a ``.P`` file): VGG.

    Parameters
    ----------
    path : str or os.PathLike
        File or folder.
    **kwargs
        ``images_dir``, ``size`` for :func:`read_par` (Middlebury only).

    Returns
    -------
    dict name -> Camera
        One camera per image, keyed by the image file name (see :mod:`stereo.geometry.camera`).

    Raises
    ------
    FormatError
        For a missing path, a format that cannot be told, or the reader's errors.
    """
    p = Path(path)
    if not p.exists():
        raise FormatError(f"cameras file {str(p)!r} does not exist")
    if p.is_dir():
        for sub in (p, p / "sparse", p / "sparse" / "0"):
            if (sub / "cameras.txt").is_file() and (sub / "images.txt").is_file():
                return read_colmap(sub)
        pars = sorted(p.glob("*_par.txt"))
        if len(pars) == 1:
            return read_par(pars[0], **kwargs)
        if len(pars) > 1:
            raise FormatError(f"folder {str(p)!r} holds several *_par.txt files; name one")
        if (p / "2D").is_dir() or list(p.glob("*.P")):
            return read_vgg(p)
        if (p / "cameras.json").is_file():
            return read_cameras_json(p / "cameras.json")
        raise FormatError(f"folder {str(p)!r} holds no camera set (COLMAP text model, *_par.txt, 2D/*.P or cameras.json)")
    low = p.name.lower()
    if low.endswith(".json"):
        return read_cameras_json(p)
    if low in ("cameras.txt", "images.txt", "points3d.txt"):
        return read_colmap(p.parent)
    if low.endswith(".txt"):
        if low.endswith("_par.txt"):
            return read_par(p, **kwargs)
        first = next((ln for ln in _read_lines(p) if ln.strip()), "")
        if first.strip().isdigit():
            return read_par(p, **kwargs)
    if low.endswith(".p"):
        return read_vgg(p.parent.parent if p.parent.name == "2D" else p.parent)
    raise FormatError(f"cannot tell the format of cameras file {str(p)!r}; expected .json, *_par.txt, a COLMAP "
                      f"cameras.txt or folder, or a VGG folder")
