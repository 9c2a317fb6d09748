"""Synthetic posed depth maps of simple shapes (spheres, boxes) with exact geometry, for tests and demos.

Ray casting of analytic primitives: the depth of pixel ``(u, v)`` is the smallest ``z > 0`` at which the ray
``C + z R^T K^-1 [u, v, 1]`` meets a primitive (the camera-frame z, the toolkit's depth convention).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..geometry.camera import Camera


def look_at(eye, target, *, up=(0.0, 0.0, 1.0), K=None, width: int = 160, height: int = 120,
            name: str = "") -> Camera:
    """A camera at ``eye`` looking at ``target`` (image y axis roughly along ``-up``).

    Parameters
    ----------
    eye, target : (3,) array_like
        Camera centre and the point it looks at (world units; must differ).
    up : (3,) array_like, default (0, 0, 1)
        World up direction; when parallel to the viewing direction another axis is used.
    K : (3, 3) array_like, optional
        Intrinsics; default focal ``width`` pixels, principal point at the image centre.
    width, height : int, default 160, 120
        Image size in pixels.
    name : str, default ""
        The camera's name.

    Returns
    -------
    Camera
        ``x_cam = R @ x_world + t`` with ``t = -R @ eye``.
    """
    eye = np.asarray(eye, np.float64)
    z = np.asarray(target, np.float64) - eye
    if np.linalg.norm(z) == 0:
        raise InputError("look_at: eye and target must differ")
    z /= np.linalg.norm(z)
    upv = np.asarray(up, np.float64)
    x = np.cross(z, -upv)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    if K is None:
        f = 1.0 * width
        K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1]])
    return Camera(K, R, -R @ eye, width, height, name)


def orbit_cameras(n: int, *, radius: float = 2.0, target=(0.0, 0.0, 0.0), elevation: float = 0.3,
                  width: int = 160, height: int = 120, focal: float | None = None, alternate: bool = True,
                  phase: float = 0.0) -> list[Camera]:
    """``n`` cameras on a ring around ``target``, all looking at it.

    Parameters
    ----------
    n : int
        Number of cameras.
    radius : float, default 2
        Distance from ``target`` (world units).
    target : (3,) array_like, default (0, 0, 0)
        The point every camera looks at.
    elevation : float, default 0.3
        Elevation above the ring's plane (radians); alternately +/- when ``alternate``.
    width, height : int, default 160, 120
        Image size (pixels).
    focal : float, optional
        Focal length (pixels); default ``width``.
    alternate : bool, default True
        Alternate the sign of the elevation from one camera to the next.
    phase : float, default 0
        Azimuth of the first camera (radians); camera ``i`` sits at ``phase + 2 pi i / n``.

    Returns
    -------
    list of Camera
        Named ``view000``, ``view001``, ...
    """
    t = np.asarray(target, np.float64)
    f = float(width) if focal is None else float(focal)
    K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1]])
    cams = []
    for i in range(n):
        a = phase + 2 * np.pi * i / n
        e = elevation * (1 if (not alternate or i % 2 == 0) else -1)
        eye = t + radius * np.array([np.cos(a) * np.cos(e), np.sin(a) * np.cos(e), np.sin(e)])
        cams.append(look_at(eye, t, K=K, width=width, height=height, name=f"view{i:03d}"))
    return cams


def _rays(camera: Camera):
    h, w = camera.height, camera.width
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    d_cam = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(camera.K).T  # z = 1
    return camera.center, d_cam @ camera.R  # world directions, camera-frame z = 1


def sphere_depth(camera: Camera, center, radius: float) -> np.ndarray:
    """Depth map of a sphere.

    Parameters
    ----------
    camera : Camera
        The view (its size gives the map's shape).
    center : (3,) array_like
        Sphere centre (world units).
    radius : float
        Sphere radius.

    Returns
    -------
    (H, W) float32
        Camera-frame z of the nearest intersection in front of the camera, NaN where the ray misses.
    """
    C, d = _rays(camera)
    oc = C - np.asarray(center, np.float64)
    a = (d * d).sum(-1)
    b = 2 * (d @ oc)
    c = oc @ oc - radius * radius
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore"):
        z = (-b - np.sqrt(disc)) / (2 * a)
    z = np.where((disc >= 0) & (z > 0), z, np.nan)
    return z.astype(np.float32)


def box_depth(camera: Camera, lo, hi) -> np.ndarray:
    """Depth map of an axis-aligned box.

    Parameters
    ----------
    camera : Camera
        The view (its size gives the map's shape).
    lo, hi : (3,) array_like
        Minimum and maximum corner (world units).

    Returns
    -------
    (H, W) float32
        Camera-frame z of the entry point, NaN where the ray misses (or starts inside the box).
    """
    C, d = _rays(camera)
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (lo - C) / d
        tb = (hi - C) / d
    t0 = np.nanmax(np.minimum(ta, tb), axis=-1)
    t1 = np.nanmin(np.maximum(ta, tb), axis=-1)
    z = np.where((t1 >= t0) & (t0 > 0), t0, np.nan)
    return z.astype(np.float32)


def scene_depth(camera: Camera, *, spheres=(), boxes=()) -> np.ndarray:
    """Nearest depth over several spheres and boxes.

    Parameters
    ----------
    camera : Camera
        The view (its size gives the map's shape).
    spheres : sequence of (center, radius), default ()
        Spheres as for :func:`sphere_depth`.
    boxes : sequence of (lo, hi), default ()
        Boxes as for :func:`box_depth`.

    Returns
    -------
    (H, W) float32
        The smallest depth over all primitives, NaN where every ray misses.
    """
    out = np.full((camera.height, camera.width), np.inf)
    for c, r in spheres:
        out = np.fmin(out, sphere_depth(camera, c, r))
    for lo, hi in boxes:
        out = np.fmin(out, box_depth(camera, lo, hi))
    return np.where(np.isfinite(out), out, np.nan).astype(np.float32)
