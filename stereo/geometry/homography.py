"""Plane-induced homographies and sweep planes (Collins 1996; Hartley & Zisserman 2004, result 13.1).

For a plane ``n^T X = d`` in the reference camera frame (``d > 0`` for a plane in front of the camera with
``n`` pointing away from it, e.g. ``n = (0, 0, 1)``, ``d = depth`` for a fronto-parallel plane) and the pose of
the source relative to the reference, ``X_src = R X_ref + t`` (:func:`stereo.geometry.camera.relative_pose`),
every point on the plane satisfies ``n^T X / d = 1``, so ``X_src = (R + t n^T / d) X_ref`` and the pixels map
by::

    x_src ~ H x_ref,   H = K_src (R + t n^T / d) K_ref^-1.

(Written with the plane as ``n^T X + d = 0``, as in Hartley & Zisserman, this is the familiar
``K_src (R - t n^T / d) K_ref^-1``.) The third homogeneous coordinate of ``H x_ref`` equals
``z_src / z_ref``: positive exactly when the plane point is in front of both cameras (for ``z_ref > 0``).
"""

from __future__ import annotations

import numpy as np

from .._validate import check_choice, check_float, check_int
from ..errors import InputError

__all__ = ["plane_homography", "sweep_homographies", "depth_planes", "fronto_parallel_normal",
           "plane_depth", "plane_through_depth"]


def _m(a, shape, name):
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"{name} must be finite")
    return arr


def plane_homography(K_ref, K_src, R_rel, t_rel, n, d) -> np.ndarray:
    """Homography mapping reference pixels to source pixels through the plane ``n^T X = d``.

    Parameters
    ----------
    K_ref, K_src : (3, 3) array_like
        Intrinsics of the reference and the source view.
    R_rel : (3, 3) array_like
        Rotation with ``X_src = R_rel X_ref + t_rel`` (:func:`~stereo.geometry.camera.relative_pose`).
    t_rel : (3,) array_like
        Translation of that pose.
    n : (3,) array_like
        Plane normal in the reference frame (need not be unit length: the plane is ``n^T X = d`` as given).
    d : float
        Plane offset, non-zero.

    Returns
    -------
    (3, 3) float64
        ``H = K_src (R + t n^T / d) K_ref^-1``; pixels are ``(u, v, 1)`` = (column, row, 1).

    Raises
    ------
    InputError
        For wrong shapes, non-finite values or ``d == 0``.

    Examples
    --------
    >>> K = np.array([[100.0, 0, 50], [0, 100.0, 40], [0, 0, 1]])
    >>> H = plane_homography(K, K, np.eye(3), [-0.1, 0, 0], [0, 0, 1], 2.0)
    >>> x = H @ [60.0, 40.0, 1.0]
    >>> x[:2] / x[2]            # 100 * 0.1 / 2 = 5 pixels of disparity at depth 2
    array([55., 40.])
    """
    K_ref = _m(K_ref, (3, 3), "K_ref")
    K_src = _m(K_src, (3, 3), "K_src")
    R = _m(R_rel, (3, 3), "R_rel")
    t = _m(t_rel, (3,), "t_rel")
    n = _m(n, (3,), "n")
    d = check_float(d, "d")
    if d == 0.0:
        raise InputError("d must be non-zero (a plane through the reference centre induces no homography)")
    return K_src @ (R + np.outer(t, n) / d) @ np.linalg.inv(K_ref)


def sweep_homographies(K_ref, K_src, R_rel, t_rel, n, offsets) -> np.ndarray:
    """Homographies of the planes ``n^T X = offsets[k]`` (a vectorised :func:`plane_homography`).

    Parameters
    ----------
    K_ref, K_src : (3, 3) array_like
        Intrinsics of the reference and the source view.
    R_rel : (3, 3) array_like
        Rotation with ``X_src = R_rel X_ref + t_rel``.
    t_rel : (3,) array_like
        Translation of that pose.
    n : (3,) array_like
        Common plane normal in the reference frame.
    offsets : (D,) array_like
        Plane offsets, finite and non-zero.

    Returns
    -------
    (D, 3, 3) float64
        One reference-to-source homography per plane.
    """
    K_ref = _m(K_ref, (3, 3), "K_ref")
    K_src = _m(K_src, (3, 3), "K_src")
    R = _m(R_rel, (3, 3), "R_rel")
    t = _m(t_rel, (3,), "t_rel")
    n = _m(n, (3,), "n")
    off = np.asarray(offsets, dtype=np.float64).reshape(-1)
    if not np.isfinite(off).all() or (off == 0).any():
        raise InputError("plane offsets must be finite and non-zero")
    Ki = np.linalg.inv(K_ref)
    A = R[None] + np.outer(t, n)[None] / off[:, None, None]
    return np.einsum("ij,kjl,lm->kim", K_src, A, Ki)


def fronto_parallel_normal() -> np.ndarray:
    """The normal of planes of constant depth in the reference frame.

    Returns
    -------
    (3,) float64
        ``(0, 0, 1)``.
    """
    return np.array([0.0, 0.0, 1.0])


def plane_depth(K, n, d, u, v) -> np.ndarray:
    """Depth (camera z) where the rays of pixels ``(u, v)`` meet the plane ``n^T X = d``.

    Parameters
    ----------
    K : (3, 3) array_like
        Intrinsics.
    n : (3,) array_like
        Plane normal (camera frame).
    d : float
        Plane offset.
    u, v : array_like
        Pixel columns and rows (broadcast together).

    Returns
    -------
    ndarray of float64 (the broadcast shape of ``u`` and ``v``)
        ``z = d / (n^T K^-1 (u, v, 1))``; ``inf`` where the ray is parallel to the plane, negative where the
        plane is behind the camera.
    """
    K = _m(K, (3, 3), "K")
    n = _m(n, (3,), "n")
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    a = np.linalg.inv(K).T @ n  # n^T K^-1 p = a . p
    den = a[0] * u + a[1] * v + a[2]
    with np.errstate(divide="ignore"):
        return float(d) / den


def plane_through_depth(K, n, depth, u, v) -> float:
    """Offset ``d`` of the plane with normal ``n`` through the point at ``depth`` on the ray of ``(u, v)``.

    Parameters
    ----------
    K : (3, 3) array_like
        Intrinsics.
    n : (3,) array_like
        Plane normal (camera frame).
    depth : float
        Camera-frame z of the point.
    u, v : float
        Pixel column and row.

    Returns
    -------
    float
        ``depth * n^T K^-1 (u, v, 1)``.
    """
    K = _m(K, (3, 3), "K")
    n = _m(n, (3,), "n")
    ray = np.linalg.inv(K) @ np.array([float(u), float(v), 1.0])
    return float(depth) * float(n @ ray)


#: plane spacing name -> itself (the one table of the choices; the CLI's --spacing)
SPACINGS = {"inverse": "inverse", "linear": "linear"}


def depth_planes(near, far, count, *, spacing: str = "inverse") -> np.ndarray:
    """``count`` depths from ``near`` to ``far`` (increasing; the ends exact).

    Parameters
    ----------
    near, far : float
        Nearest and farthest depth, ``0 < near < far``.
    count : int
        Number of planes (>= 2).
    spacing : {"inverse", "linear"}, default "inverse"
        ``"inverse"``: uniform in inverse depth, i.e. uniform in disparity for any source view, so distant
        planes are sparser (Collins 1996; Okutomi & Kanade 1993). ``"linear"``: uniform in depth.

    Returns
    -------
    (count,) float64
        The plane depths.

    Raises
    ------
    InputError
        For ``near >= far``, non-positive depths, ``count < 2`` or an unknown spacing.

    Examples
    --------
    >>> depth_planes(1.0, 4.0, 4)              # inverse depths 1, 0.75, 0.5, 0.25
    array([1.        , 1.33333333, 2.        , 4.        ])
    """
    near = check_float(near, "near", minimum=0.0, strict_min=True)
    far = check_float(far, "far", minimum=0.0, strict_min=True)
    if not near < far:
        raise InputError(f"depth range must have near < far, got near={near:g}, far={far:g}")
    count = check_int(count, "planes", minimum=2)
    sp = check_choice(spacing, "spacing", SPACINGS)
    if sp == "linear":
        return np.linspace(near, far, count)
    inv = np.linspace(1.0 / near, 1.0 / far, count)
    z = 1.0 / inv
    z[0], z[-1] = near, far
    return z
