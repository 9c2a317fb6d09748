"""Pinhole cameras: ``x_cam = R @ x_world + t``, ``x_img ~ K @ x_cam`` (Middlebury par files, COLMAP).

Depth is the camera-frame z, in the units of ``t``. Pixel ``(u, v)`` = (column, row), the centre of the
top-left pixel at (0, 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Camera:
    """A calibrated pinhole camera (no distortion: images are undistorted on reading).

    ``x_cam = R @ x_world + t``, ``x_img ~ K @ x_cam``; pixel ``(u, v)`` = (column, row), the centre of the
    top-left pixel at (0, 0). ``K``, ``R`` are stored as float64 (3, 3), ``t`` as float64 (3,); ``width``,
    ``height`` in pixels; ``extra`` holds format-specific data (e.g. distortion read from a file). Construction
    raises :class:`~stereo.errors.InputError` for non-finite matrices, non-positive focal lengths, an ``R``
    that is not a rotation or a non-positive size.
    """

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int
    name: str = ""
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        R = np.asarray(self.R, dtype=np.float64).reshape(3, 3)
        t = np.asarray(self.t, dtype=np.float64).reshape(3)
        if not (np.isfinite(K).all() and np.isfinite(R).all() and np.isfinite(t).all()):
            raise InputError(f"camera {self.name!r}: K, R and t must be finite")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(f"camera {self.name!r}: focal lengths must be positive, got fx={K[0, 0]}, fy={K[1, 1]}")
        if abs(np.linalg.det(R) - 1.0) > 1e-2 or np.abs(R @ R.T - np.eye(3)).max() > 1e-2:
            raise InputError(f"camera {self.name!r}: R must be a rotation matrix")
        if int(self.width) < 1 or int(self.height) < 1:
            raise InputError(f"camera {self.name!r}: width and height must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates, ``C = -R^T t``: float64 (3,)."""
        return -self.R.T @ self.t

    @property
    def P(self) -> np.ndarray:
        """Projection matrix ``K [R | t]``: float64 (3, 4)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    def world_to_camera(self, X: np.ndarray) -> np.ndarray:
        """World points to camera coordinates, ``R @ X + t``.

        Parameters
        ----------
        X : (N, 3) array_like
            World points.

        Returns
        -------
        (N, 3) float64
            Camera-frame points (z = depth).
        """
        return np.asarray(X, dtype=np.float64) @ self.R.T + self.t

    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points into the image.

        Parameters
        ----------
        X : (N, 3) array_like
            World points.

        Returns
        -------
        uv : (N, 2) float64
            Pixel coordinates (u, v) = (column, row); inf or NaN for points on the camera plane (z = 0).
        z : (N,) float64
            Camera-frame depths (negative behind the camera: check ``z > 0`` before using ``uv``).
        """
        Xc = self.world_to_camera(X)
        z = Xc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uvw = Xc @ self.K.T
            uv = uvw[:, :2] / uvw[:, 2:3]
        return uv, z

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """World points of a depth map seen by this camera.

        Parameters
        ----------
        depth : (H, W) array_like
            Camera-frame z per pixel (in the units of ``t``); NaN stays NaN.

        Returns
        -------
        (H, W, 3) float64
            World coordinates of each pixel's point.
        """
        d = np.asarray(depth, dtype=np.float64)
        h, w = d.shape
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
        rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(self.K).T
        Xc = rays * d[..., None]
        return ((Xc - self.t) @ self.R).astype(np.float64)

    def scaled(self, factor: float) -> "Camera":
        """The camera of the image resized by ``factor`` (pixel centres kept consistent).

        Parameters
        ----------
        factor : float
            Resize factor (0.5 = half size).

        Returns
        -------
        Camera
            Focal lengths times ``factor``, principal point ``(c + 0.5) * factor - 0.5``, size
            ``round(width * factor) x round(height * factor)``; same pose, name and extra.
        """
        S = np.diag([factor, factor, 1.0])
        K = S @ self.K
        K[0, 2] = (self.K[0, 2] + 0.5) * factor - 0.5
        K[1, 2] = (self.K[1, 2] + 0.5) * factor - 0.5
        return Camera(K, self.R, self.t, round(self.width * factor), round(self.height * factor), self.name, self.extra)


def principal_point_outside(K, width: int, height: int) -> str | None:
    """Why intrinsics ``K`` cannot belong to a ``width`` x ``height`` image, or None: a principal point
    outside the image (for files that store no image size, where the size comes from the image itself; a
    cropped or resized image no longer matches its ``K``).

    Parameters
    ----------
    K : (3, 3) array_like
        Intrinsics.
    width, height : int
        The image size.

    Returns
    -------
    str or None
        The problem in words, or None when the principal point lies in ``[0, width] x [0, height]``.
    """
    K = np.asarray(K, np.float64)
    cx, cy = float(K[0, 2]), float(K[1, 2])
    if 0.0 <= cx <= width and 0.0 <= cy <= height:
        return None
    return (f"its principal point ({cx:.1f}, {cy:.1f}) lies outside the {width}x{height} image: the image does not "
            "match these intrinsics (cropped or resized?)")


def relative_pose(ref: Camera, src: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Pose of ``src`` relative to ``ref``: ``x_src = R_rel @ x_ref + t_rel`` (camera frames).

    Parameters
    ----------
    ref, src : Camera
        The reference and the source camera.

    Returns
    -------
    R_rel : (3, 3) float64
        Rotation from the reference to the source camera frame.
    t_rel : (3,) float64
        Translation, in the units of the cameras' ``t``.
    """
    R_rel = src.R @ ref.R.T
    t_rel = src.t - R_rel @ ref.t
    return R_rel, t_rel
