"""A calibrated stereo rig: two pinhole cameras with lens distortion and their relative pose.

The convention is OpenCV's ``stereoCalibrate``: a point ``X1`` in the left (first) camera's frame is
``X2 = R @ X1 + T`` in the right camera's frame; ``K1``, ``K2`` are the 3x3 intrinsics, ``D1``, ``D2`` the
distortion coefficients of OpenCV's model (``k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]``),
``image_size = (width, height)`` in pixels. ``T`` has the units of the calibration target's square size
(metres for ``--square 0.025``), and every depth derived from the rig has these units.

A *rectified* rig (distortion-free, ``R = I``, ``T = (-B, 0, 0)``, equal focal lengths and rows of the
principal points) carries the disparity-to-depth matrix ``Q`` of OpenCV's ``stereoRectify`` /
``reprojectImageTo3D``: ``[X Y Z W]^T = Q [c r d 1]^T`` and the point is ``(X/W, Y/W, Z/W)`` in the left
camera's frame, with::

    Q = [[1, 0, 0,      -cx1],
         [0, 1, 0,      -cy ],
         [0, 0, 0,       f  ],
         [0, 0, 1/B, (cx2 - cx1)/B]]

so ``Z = f B / (d + cx2 - cx1)``: the Middlebury 2014 ``doffs = cx2 - cx1``, 0 for KITTI.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import InputError

__all__ = ["Rig", "rectified_q", "reproject"]


def _mat(a, shape, name, where) -> np.ndarray:
    try:
        m = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: {name} must be numbers, got {a!r}") from None
    if m.size != int(np.prod(shape)):
        raise InputError(f"{where}: {name} must have {int(np.prod(shape))} entries {shape}, got shape {m.shape}")
    m = m.reshape(shape)
    if not np.isfinite(m).all():
        raise InputError(f"{where}: {name} must be finite")
    return m


def _dist(a, name, where) -> np.ndarray:
    if a is None:
        return np.zeros(5)
    d = np.asarray(a, dtype=np.float64).reshape(-1)
    if d.size not in (0, 4, 5, 8, 12, 14):
        raise InputError(f"{where}: {name} must have 4, 5, 8, 12 or 14 coefficients (OpenCV's model), got {d.size}")
    if not np.isfinite(d).all():
        raise InputError(f"{where}: {name} must be finite")
    return d if d.size else np.zeros(5)


def rectified_q(f: float, cx1: float, cy: float, cx2: float, baseline: float) -> np.ndarray:
    """The 4x4 ``Q`` of a rectified pair (OpenCV's ``stereoRectify`` convention, see the module docstring).

    Parameters
    ----------
    f : float
        Focal length of both rectified cameras in pixels.
    cx1, cy : float
        Principal point of the rectified left camera.
    cx2 : float
        Principal point column of the rectified right camera.
    baseline : float
        Distance between the camera centres (> 0), in the units wanted for depth.

    Returns
    -------
    numpy.ndarray
        ``(4, 4)`` float64.
    """
    return np.array([[1.0, 0.0, 0.0, -cx1],
                     [0.0, 1.0, 0.0, -cy],
                     [0.0, 0.0, 0.0, f],
                     [0.0, 0.0, 1.0 / baseline, (cx2 - cx1) / baseline]])


@dataclass(frozen=True, eq=False)
class Rig:
    """Two calibrated cameras: ``X2 = R @ X1 + T`` (OpenCV's ``stereoCalibrate`` convention).

    ``Q`` is set for a rectified rig (by :func:`stereo.geometry.rectify.rectify_rig` or a reader of a
    rectified calibration, e.g. Middlebury ``calib.txt``, KITTI ``P_rect``); ``roi1``/``roi2`` are the
    rectified images' rectangles of valid pixels ``(x, y, w, h)`` when known. ``extra`` keeps anything else a
    file held (e.g. ``rms``, ``ndisp``, ``dyavg``).
    """

    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    image_size: tuple[int, int]
    Q: np.ndarray | None = None
    roi1: tuple[int, int, int, int] | None = None
    roi2: tuple[int, int, int, int] | None = None
    name: str = ""
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        where = f"rig {self.name!r}" if self.name else "rig"
        K1 = _mat(self.K1, (3, 3), "K1", where)
        K2 = _mat(self.K2, (3, 3), "K2", where)
        for nm, K in (("K1", K1), ("K2", K2)):
            if K[0, 0] <= 0 or K[1, 1] <= 0:
                raise InputError(f"{where}: {nm} focal lengths must be positive, got fx={K[0, 0]:g}, fy={K[1, 1]:g}")
        R = _mat(self.R, (3, 3), "R", where)
        if abs(np.linalg.det(R) - 1.0) > 1e-3 or np.abs(R @ R.T - np.eye(3)).max() > 1e-3:
            raise InputError(f"{where}: R must be a rotation matrix (orthonormal, det +1)")
        T = _mat(self.T, (3,), "T", where)
        if not np.linalg.norm(T) > 0:
            raise InputError(f"{where}: T must be non-zero (the cameras must be apart), got {T.tolist()}")
        try:
            w, h = (int(v) for v in self.image_size)
        except (TypeError, ValueError):
            raise InputError(f"{where}: image_size must be [width, height], got {self.image_size!r}") from None
        if w < 1 or h < 1:
            raise InputError(f"{where}: image_size must be positive [width, height], got [{w}, {h}]")
        object.__setattr__(self, "K1", K1)
        object.__setattr__(self, "K2", K2)
        object.__setattr__(self, "D1", _dist(self.D1, "D1", where))
        object.__setattr__(self, "D2", _dist(self.D2, "D2", where))
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "T", T)
        object.__setattr__(self, "image_size", (w, h))
        if self.Q is not None:
            object.__setattr__(self, "Q", _mat(self.Q, (4, 4), "Q", where))
        for nm in ("roi1", "roi2"):
            v = getattr(self, nm)
            if v is not None:
                object.__setattr__(self, nm, tuple(int(x) for x in _mat(v, (4,), nm, where)))

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return self.image_size[0]

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return self.image_size[1]

    @property
    def baseline(self) -> float:
        """Distance between the camera centres, ``|T|``, in the units of ``T``."""
        return float(np.linalg.norm(self.T))

    @property
    def focal(self) -> float:
        """Horizontal focal length of the left camera, ``K1[0, 0]`` (pixels)."""
        return float(self.K1[0, 0])

    def is_rectified(self, *, tol: float = 1e-6) -> bool:
        """Whether the rig is rectified: no distortion, ``R = I``, ``T`` along -x, equal focal lengths and rows.

        Parameters
        ----------
        tol : float
            Tolerance (absolute for distortion, rotation and skew; relative for the rest).

        Returns
        -------
        bool
        """
        s = self.baseline
        return bool(np.abs(self.D1).max() <= tol and np.abs(self.D2).max() <= tol
                    and np.abs(self.R - np.eye(3)).max() <= tol
                    and self.T[0] < 0 and abs(self.T[1]) <= tol * s and abs(self.T[2]) <= tol * s
                    and abs(self.K1[0, 0] - self.K2[0, 0]) <= tol * self.K1[0, 0]
                    and abs(self.K1[1, 1] - self.K2[1, 1]) <= tol * self.K1[1, 1]
                    and abs(self.K1[1, 2] - self.K2[1, 2]) <= tol * max(1.0, abs(self.K1[1, 2]))
                    and abs(self.K1[0, 1]) <= tol and abs(self.K2[0, 1]) <= tol)

    @property
    def doffs(self) -> float:
        """``cx2 - cx1`` of a rectified rig (Middlebury's ``doffs``): ``Z = f B / (d + doffs)``."""
        return float(self.K2[0, 2] - self.K1[0, 2])

    def disparity_to_depth_matrix(self) -> np.ndarray:
        """The disparity-to-depth matrix of the rig.

        Returns
        -------
        numpy.ndarray
            ``Q`` (4, 4): the stored one, else the one of a rectified rig (:func:`rectified_q`); an
            :class:`~stereo.errors.InputError` for an unrectified rig without ``Q``.
        """
        if self.Q is not None:
            return self.Q
        if not self.is_rectified(tol=1e-6):
            raise InputError("the rig is not rectified (distortion, rotation or vertical offset between the "
                             "cameras): rectify it first (stereo rectify / stereo.geometry.rectify_rig)")
        return rectified_q(self.focal, float(self.K1[0, 2]), float(self.K1[1, 2]), float(self.K2[0, 2]),
                           self.baseline)

    def check_horizontal(self, swap: str = "the left and right images") -> None:
        """Refuse a rig that is not a horizontal pair with the second camera on the right of the first.

        Parameters
        ----------
        swap : str
            What to swap, in the message for a second camera on the left (e.g. the command's options).

        Raises
        ------
        InputError
            When the baseline runs along the viewing direction or is mostly vertical, or when the second
            camera's centre lies on the left of the first (``x <= 0`` in the first camera's frame).
        """
        # where the second camera's centre lies in the first camera's frame (X2 = R X1 + T: C2 = -R^T T)
        cx, cy, cz = (-np.asarray(self.R, np.float64).T @ np.asarray(self.T, np.float64)).ravel()
        if abs(cz) > max(abs(cx), abs(cy)):
            raise InputError(f"the rig's second camera is in front of or behind the first (its centre at "
                             f"({cx:.3g}, {cy:.3g}, {cz:.3g}) in the first camera's frame: the baseline runs along "
                             "the viewing direction); such a pair cannot be rectified into horizontal stereo")
        if abs(cy) > abs(cx):
            raise InputError("the rig's cameras are above each other (the baseline is mostly vertical); horizontal "
                             "stereo needs the images rotated by 90 degrees and a rig calibrated that way")
        if cx <= 0:
            raise InputError(f"the rig's second camera is on the left of the first (its centre at x = {cx:.3g} in "
                             f"the first camera's frame): swap {swap}")

    def check_size(self, width: int, height: int, what: str = "images") -> None:
        """Refuse images of another size than the rig's.

        Parameters
        ----------
        width, height : int
            Size of the images.
        what : str
            Their name in the message.

        Raises
        ------
        InputError
            When ``(width, height)`` is not ``image_size``.
        """
        if (int(width), int(height)) != self.image_size:
            raise InputError(f"the rig is calibrated for {self.width}x{self.height} images, but the {what} are "
                             f"{int(width)}x{int(height)}")

    def scaled(self, factor: float) -> "Rig":
        """The rig of both images resized by ``factor`` (pixel centres kept consistent; ``Q`` recomputed).

        Parameters
        ----------
        factor : float
            Resize factor (> 0).

        Returns
        -------
        Rig
        """
        def sk(K):
            S = np.diag([factor, factor, 1.0])
            K2 = S @ K
            K2[0, 2] = (K[0, 2] + 0.5) * factor - 0.5
            K2[1, 2] = (K[1, 2] + 0.5) * factor - 0.5
            return K2

        out = replace(self, K1=sk(self.K1), K2=sk(self.K2), Q=None, roi1=None, roi2=None,
                      image_size=(round(self.width * factor), round(self.height * factor)))
        if self.Q is not None:
            object.__setattr__(out, "Q", out.disparity_to_depth_matrix())
        return out

    @classmethod
    def from_calib(cls, calib, *, units: float = 1.0) -> "Rig":
        """The rectified rig of a Middlebury 2014 calibration.

        Parameters
        ----------
        calib : stereo.io.calib.Calib
            With ``width`` and ``height``.
        units : float
            Factor on the baseline (millimetres in the file; 0.001 for metres).

        Returns
        -------
        Rig
            ``R = I``, ``T = (-baseline, 0, 0)``, ``Q`` set; ``extra`` holds ``ndisp``, ``dyavg`` ... when given.
        """
        if calib.width is None or calib.height is None:
            raise InputError("calib.txt has no width/height: the rig needs the image size")
        K1 = np.asarray(calib.cam0, dtype=np.float64)
        K2 = np.asarray(calib.cam1 if calib.cam1 is not None else calib.cam0, dtype=np.float64).copy()
        if calib.cam1 is None:
            K2[0, 2] = K1[0, 2] + calib.doffs
        B = float(calib.baseline) * units
        extra = {k: getattr(calib, k) for k in ("ndisp", "vmin", "vmax", "dyavg", "dymax", "isint")
                 if getattr(calib, k) is not None}
        return cls(K1, np.zeros(5), K2, np.zeros(5), np.eye(3), np.array([-B, 0.0, 0.0]),
                   (int(calib.width), int(calib.height)), Q=rectified_q(float(K1[0, 0]), float(K1[0, 2]),
                                                                       float(K1[1, 2]), float(K2[0, 2]), B),
                   extra=extra)


def reproject(disparity, Q) -> np.ndarray:
    """3-D points of a disparity map through ``Q`` (OpenCV's ``reprojectImageTo3D`` convention).

    ``[X Y Z W]^T = Q [c r d 1]^T`` for pixel (row ``r``, column ``c``) and the point is ``(X, Y, Z) / W``.
    Unlike ``cv2.reprojectImageTo3D`` invalid disparities (NaN) and points at or behind infinity
    (``W <= 0``) come out NaN rather than as a large sentinel depth.

    Parameters
    ----------
    disparity : numpy.ndarray
        ``(H, W)`` disparity, NaN = invalid.
    Q : numpy.ndarray
        ``(4, 4)`` disparity-to-depth matrix.

    Returns
    -------
    numpy.ndarray
        ``(H, W, 3)`` float32 points in the rectified left camera's frame.
    """
    d = np.asarray(disparity, dtype=np.float64)
    if d.ndim != 2:
        raise InputError(f"disparity must have shape (H, W), got {d.shape}")
    Q = _mat(Q, (4, 4), "Q", "reproject")
    h, w = d.shape
    r, c = np.mgrid[0:h, 0:w].astype(np.float64)
    hom = (c[..., None] * Q[:, 0] + r[..., None] * Q[:, 1] + d[..., None] * Q[:, 2] + Q[:, 3])
    with np.errstate(divide="ignore", invalid="ignore"):
        pts = hom[..., :3] / hom[..., 3:4]
    bad = ~np.isfinite(d) | ~(hom[..., 3] > 0) | ~np.isfinite(pts).all(axis=-1)
    pts[bad] = np.nan
    return pts.astype(np.float32)
