"""Disparity <-> depth for a rectified pair, and back-projection of a disparity map to a point cloud.

For rectified cameras with focal length ``f`` (pixels), baseline ``B`` and principal points ``cx0``, ``cx1``,
a left pixel at column ``c`` with disparity ``d`` (matching right column ``c - d``) lies at depth

    Z = B * f / (d + doffs),     doffs = cx1 - cx0

(Middlebury 2014 calib.txt convention, Scharstein et al., GCPR 2014; ``doffs = 0`` for KITTI and any pair
rectified with equal principal points). ``Z`` has the units of ``B`` (millimetres for Middlebury, metres
for KITTI). The point is ``X = (c - cx) Z / f``, ``Y = (r - cy) Z / f`` in the left camera's frame
(x right, y down, z forward; see stereo.geometry.camera).

Everything is NumPy (one pass over the image, memory bound): no numba kernel is needed here.
"""

from __future__ import annotations

import numpy as np

from .._validate import check_float
from ..errors import InputError


def _as_map(a, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 2 or arr.size == 0:
        raise InputError(f"{name} must have shape (H, W), got {arr.shape}")
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"{name} must be a numeric array, got dtype {arr.dtype}")
    return arr.astype(np.float64)


def _camera(focal, baseline, doffs) -> tuple[float, float, float]:
    f = check_float(focal, "focal", minimum=0.0, strict_min=True)
    b = check_float(baseline, "baseline", minimum=0.0, strict_min=True)
    o = check_float(doffs, "doffs")
    return f, b, o


def disparity_to_depth(disp, *, focal: float, baseline: float, doffs: float = 0.0) -> np.ndarray:
    """Depth ``Z = baseline * focal / (d + doffs)`` of a left disparity map.

    Parameters
    ----------
    disp : (H, W) numeric array
        Left disparities in pixels; NaN / inf = invalid.
    focal : float
        Focal length in pixels (> 0).
    baseline : float
        Distance between the camera centres (> 0); depth comes out in its units.
    doffs : float, default 0
        ``cx1 - cx0``, the difference of the principal points' columns (Middlebury calib.txt; 0 for KITTI).

    Returns
    -------
    (H, W) float32
        Depth in the units of ``baseline``; NaN where the disparity is invalid or ``d + doffs <= 0`` (a point at
        or beyond infinity).

    Raises
    ------
    InputError
        For a map that is not 2-D numeric, a non-positive focal or baseline, or a non-finite doffs.

    Examples
    --------
    >>> d = np.array([[10.0, 0.0, np.nan]], np.float32)
    >>> disparity_to_depth(d, focal=500.0, baseline=0.1)
    array([[ 5., nan, nan]], dtype=float32)
    """
    d = _as_map(disp, "disparity")
    f, b, o = _camera(focal, baseline, doffs)
    den = d + o
    ok = np.isfinite(den) & (den > 0)
    z = np.full(d.shape, np.nan, dtype=np.float32)
    z[ok] = (b * f / den[ok]).astype(np.float32)
    return z


def depth_to_disparity(depth, *, focal: float, baseline: float, doffs: float = 0.0) -> np.ndarray:
    """Disparity ``d = baseline * focal / Z - doffs``; the inverse of :func:`disparity_to_depth`.

    Parameters
    ----------
    depth : (H, W) numeric array
        Depth in the units of ``baseline``; NaN / inf = invalid.
    focal : float
        Focal length in pixels (> 0).
    baseline : float
        Distance between the camera centres (> 0); depth comes out in its units.
    doffs : float, default 0
        ``cx1 - cx0``, the difference of the principal points' columns (Middlebury calib.txt; 0 for KITTI).

    Returns
    -------
    (H, W) float32
        Left disparities in pixels, NaN where the depth is invalid or ``Z <= 0``.

    Raises
    ------
    InputError
        As :func:`disparity_to_depth`.
    """
    z = _as_map(depth, "depth")
    f, b, o = _camera(focal, baseline, doffs)
    ok = np.isfinite(z) & (z > 0)
    d = np.full(z.shape, np.nan, dtype=np.float32)
    d[ok] = (b * f / z[ok] - o).astype(np.float32)
    return d


def _colors(image, shape, ok) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 4:
        img = img[:, :, :3]
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.shape[:2] != shape or not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3)):
        raise InputError(f"image must have shape {shape} or {shape + (3,)} like the disparity map, got {img.shape}")
    if img.dtype == bool or not (np.issubdtype(img.dtype, np.floating) or np.issubdtype(img.dtype, np.integer)):
        raise InputError(f"image must be a numeric array, got dtype {img.dtype}")
    sel = img[ok]
    if sel.dtype != np.uint8:
        sel = sel.astype(np.float64)
        sel = np.clip(np.rint(np.nan_to_num(sel, nan=0.0)), 0, 255).astype(np.uint8)
    if sel.ndim == 1:
        sel = np.repeat(sel[:, None], 3, axis=1)
    return np.ascontiguousarray(sel, dtype=np.uint8)


def disparity_to_points(disp, *, focal: float, baseline: float, doffs: float = 0.0,
                        cx: float | None = None, cy: float | None = None, cx1: float | None = None,
                        image=None) -> tuple[np.ndarray, np.ndarray | None]:
    """Back-project the valid pixels of a left disparity map to 3-D points in the left camera frame.

    ``points[i] = ((c - cx) Z / f, (r - cy) Z / f, Z)`` with ``Z`` from :func:`disparity_to_depth`, for every
    pixel ``(r, c)`` with a finite depth, in row-major order (x right, y down, z forward).

    Parameters
    ----------
    disp : (H, W) numeric array
        Left disparities in pixels; NaN / inf = invalid.
    focal : float
        Focal length in pixels (> 0).
    baseline : float
        Distance between the camera centres (> 0); depth comes out in its units.
    doffs : float, default 0
        ``cx1 - cx0``, the difference of the principal points' columns (Middlebury calib.txt; 0 for KITTI).
    cx, cy : float, optional
        Principal point of the left view; default the image centre ``((W - 1) / 2, (H - 1) / 2)``, so
        KITTI-style use needs only ``focal`` and ``baseline``.
    cx1 : float, optional
        The right camera's principal point column: sets ``doffs = cx1 - cx`` (a different non-zero ``doffs``
        given with it is an error).
    image : (H, W) or (H, W, 3) array, optional
        Colours of the left view (uint8, or values in [0, 255], rounded and clipped; an alpha channel is
        dropped).

    Returns
    -------
    points : (N, 3) float32
        Left-camera coordinates, in the units of ``baseline``.
    colors : (N, 3) uint8 or None
        Per-point RGB (grey replicated), None without ``image``.

    Raises
    ------
    InputError
        For bad maps or camera values, an image of another size, or ``doffs`` disagreeing with ``cx1``.
    """
    d = _as_map(disp, "disparity")
    h, w = d.shape
    cx = (w - 1) / 2.0 if cx is None else check_float(cx, "cx")
    cy = (h - 1) / 2.0 if cy is None else check_float(cy, "cy")
    if cx1 is not None:
        cx1 = check_float(cx1, "cx1")
        o1 = cx1 - cx
        if float(doffs) != 0.0 and abs(float(doffs) - o1) > 1e-6 * max(1.0, abs(o1)):
            raise InputError(f"doffs={float(doffs):g} disagrees with cx1 - cx = {o1:g}; give one of them")
        doffs = o1
    f, b, o = _camera(focal, baseline, doffs)
    den = d + o
    ok = np.isfinite(den) & (den > 0)
    r, c = np.nonzero(ok)
    z = b * f / den[ok]
    pts = np.empty((z.size, 3), dtype=np.float32)
    pts[:, 0] = (c - cx) * z / f
    pts[:, 1] = (r - cy) * z / f
    pts[:, 2] = z
    cols = None if image is None else _colors(image, (h, w), ok)
    return pts, cols
