"""Viewpoints for :mod:`stereo.render`: an orbit around a model, or a camera of a camera file at another size.

Cameras follow the toolkit convention (``x_cam = R x_world + t``, ``x_img ~ K x_cam``, camera x right,
y down, z forward; the centre of the top-left pixel at (0, 0)).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._validate import check_float, check_int
from ..errors import InputError
from ..geometry.camera import Camera

#: name of an "up" direction -> world vector
UP_AXES = {
    "x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
    "-x": (-1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "-z": (0.0, 0.0, -1.0),
}

#: largest image side and pixel count a render accepts
MAX_SIDE = 16384
MAX_PIXELS = 64 << 20


def check_size(size: Any, name: str = "size") -> tuple[int, int]:
    """``(width, height)`` from a pair or a ``"WxH"`` string; both positive, at most :data:`MAX_SIDE`.

    Parameters
    ----------
    size : tuple of int or str
        ``(width, height)`` or ``"640x480"``.
    name : str
        Parameter name for error messages.

    Returns
    -------
    tuple of int
        ``(width, height)``.
    """
    if isinstance(size, str):
        parts = size.lower().replace(" ", "").split("x")
        try:
            if len(parts) != 2:
                raise ValueError
            size = (int(parts[0]), int(parts[1]))
        except ValueError:
            raise InputError(f"{name} must be WIDTHxHEIGHT in pixels (e.g. 640x480), got {size!r}") from None
    try:
        w, h = size
    except (TypeError, ValueError):
        raise InputError(f"{name} must be (width, height), got {size!r}") from None
    w = check_int(w, f"{name} width", minimum=1, maximum=MAX_SIDE)
    h = check_int(h, f"{name} height", minimum=1, maximum=MAX_SIDE)
    if w * h > MAX_PIXELS:
        raise InputError(f"{name} must have at most {MAX_PIXELS} pixels, got {w}x{h}")
    return w, h


def _up_vector(up: Any) -> np.ndarray:
    if isinstance(up, str):
        key = up.strip().lower().lstrip("+")
        if key not in UP_AXES:
            raise InputError(f"unknown up {up!r}; valid names: {', '.join(UP_AXES)} (or a 3-vector)")
        return np.array(UP_AXES[key])
    u = np.asarray(up, dtype=np.float64).reshape(-1)
    if u.shape != (3,) or not np.isfinite(u).all() or np.linalg.norm(u) == 0:
        raise InputError(f"up must be a nonzero finite 3-vector or one of {', '.join(UP_AXES)}, got {up!r}")
    return u / np.linalg.norm(u)


def look_at(eye: Any, target: Any, up: Any, *, width: int, height: int, fov: float = 40.0,
            name: str = "view") -> Camera:
    """A pinhole camera at ``eye`` looking at ``target``, with ``up`` pointing up in the image.

    Parameters
    ----------
    eye, target : array_like, shape (3,)
        Camera centre and the point seen at the image centre (world coordinates).
    up : str or array_like, shape (3,)
        World direction shown upwards (``"y"``, ``"-y"``, ... or a vector; not parallel to the view).
    width, height : int
        Image size in pixels.
    fov : float
        Field of view across the shorter image side, degrees (0 < fov < 180).
    name : str
        Camera name.

    Returns
    -------
    Camera
        Square pixels, principal point at the image centre.
    """
    e = np.asarray(eye, dtype=np.float64).reshape(3)
    g = np.asarray(target, dtype=np.float64).reshape(3)
    fov = check_float(fov, "fov", minimum=0.0, maximum=179.0, strict_min=True)
    z = g - e
    if not (np.isfinite(z).all() and np.linalg.norm(z) > 0):
        raise InputError(f"the camera centre {e.tolist()} must differ from the point it looks at {g.tolist()}")
    z /= np.linalg.norm(z)
    down = -_up_vector(up)
    y = down - (down @ z) * z
    if np.linalg.norm(y) < 1e-9:
        raise InputError("the view direction is parallel to up; choose another elevation or up")
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    R = np.stack([x, y, z])
    f = 0.5 * min(width, height) / math.tan(math.radians(fov) / 2)
    K = np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])
    return Camera(K, R, -R @ e, width, height, name)


def orbit_camera(points: Any, *, azimuth: float = 30.0, elevation: float = 20.0, distance: float | None = None,
                 up: Any = "-y", size: Any = (640, 480), fov: float = 40.0) -> Camera:
    """A camera on a sphere around the centre of ``points`` (the middle of their bounding box), looking at it.

    Azimuth turns about ``up``; azimuth 0, elevation 0 looks along the world axis that follows ``up`` in
    x -> y -> z order, from its positive side (``up`` y: from +z; ``up`` z: from +x; ``up`` x: from +y).
    Positive elevation looks down from above.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Model vertices (finite).
    azimuth, elevation : float
        Degrees; ``-90 < elevation < 90``.
    distance : float, optional
        From the centre, in world units; default: the nearest at which every point projects within 90 %
        of the picture's half width and height.
    up : str or array_like
        World direction shown upwards: ``"x" "y" "z" "-x" "-y" "-z"`` (default ``"-y"``: camera frames
        have y down, so a model made in a camera's frame stands upright) or a vector.
    size : tuple of int or str
        ``(width, height)`` or ``"WxH"``.
    fov : float
        Field of view across the shorter side, degrees.

    Returns
    -------
    Camera
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        raise InputError(f"points must have shape (N, 3) with N >= 1, got {pts.shape}")
    w, h = check_size(size)
    az = math.radians(check_float(azimuth, "azimuth"))
    el_deg = check_float(elevation, "elevation")
    if not -90.0 < el_deg < 90.0:
        raise InputError(f"elevation must be strictly between -90 and 90 degrees, got {el_deg:g}")
    el = math.radians(el_deg)
    fov = check_float(fov, "fov", minimum=0.0, maximum=179.0, strict_min=True)
    if not np.isfinite(pts).all():
        raise InputError("points must be finite")
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    if distance is not None:
        distance = check_float(distance, "distance", minimum=0.0, strict_min=True)
    u = _up_vector(up)
    axis = int(np.argmax(np.abs(u)))
    a0 = np.zeros(3)
    a0[(axis + 1) % 3] = 1.0
    a0 -= (a0 @ u) * u
    a0 /= np.linalg.norm(a0)
    a1 = np.cross(u, a0)
    direction = math.cos(el) * (math.cos(az) * a0 + math.sin(az) * a1) + math.sin(el) * u
    if distance is None:
        distance = _fit_distance(pts - centre, look_at(direction, np.zeros(3), u, width=w, height=h, fov=fov))
    return look_at(centre + distance * direction, centre, u, width=w, height=h, fov=fov, name="orbit")


def _fit_distance(rel: np.ndarray, cam: Camera, margin: float = 0.9) -> float:
    """The smallest distance along ``cam``'s axis at which every point of ``rel`` (relative to the point
    looked at) projects within ``margin`` of the image's half sizes."""
    p = rel @ cam.R.T  # camera axes; the camera then sits at -d along its own z
    tx = margin * (cam.width / 2) / cam.K[0, 0]
    ty = margin * (cam.height / 2) / cam.K[1, 1]
    need = np.maximum(np.abs(p[:, 0]) / tx, np.abs(p[:, 1]) / ty) - p[:, 2]
    ext = float(np.abs(rel).max())
    d = max(float(need.max()), float((-p[:, 2]).max()) + 0.05 * ext)
    return d if d > 0 else max(ext, 1.0)


def fit_camera(camera: Camera, size: Any) -> Camera:
    """``camera`` for an image of another size: focal lengths scaled by one factor (the largest that keeps
    the whole original view), the original image centre kept at the new image's centre.

    Parameters
    ----------
    camera : Camera
    size : tuple of int or str
        ``(width, height)`` or ``"WxH"``.

    Returns
    -------
    Camera
    """
    w, h = check_size(size)
    k = min(w / camera.width, h / camera.height)
    K = camera.K.copy()
    K[0, :2] *= k
    K[1, :2] *= k
    K[0, 2] = (camera.K[0, 2] + 0.5) * k - 0.5 + (w - camera.width * k) / 2
    K[1, 2] = (camera.K[1, 2] + 0.5) * k - 0.5 + (h - camera.height * k) / 2
    return Camera(K, camera.R, camera.t, w, h, camera.name, camera.extra)


def pick_camera(cameras: dict, name: str | None) -> Camera:
    """The camera called ``name`` in a camera set (the file name, or its stem), or the first one.

    Parameters
    ----------
    cameras : dict of str to Camera
        As returned by :func:`stereo.io.cameras.read_cameras`.
    name : str, optional
        Camera (image) name; default: the first camera.

    Returns
    -------
    Camera
    """
    if not cameras:
        raise InputError("the camera file holds no camera")
    if name is None:
        return next(iter(cameras.values()))
    if name in cameras:
        return cameras[name]
    from pathlib import PurePath

    by_stem = {PurePath(k).stem: v for k, v in cameras.items()}
    stem = PurePath(name).stem
    if stem in by_stem:
        return by_stem[stem]
    names = list(cameras)
    shown = ", ".join(names[:5]) + (f", ... ({len(names)} cameras)" if len(names) > 5 else "")
    raise InputError(f"unknown camera {name!r}; the camera file has {shown}")
