"""Rectification of a stereo pair, calibrated (a :class:`~stereo.geometry.rig.Rig`) or not, on OpenCV calib3d.

Calibrated: ``cv2.stereoRectify`` (Bouguet's method: each camera turned by half the relative rotation, then
both to put the baseline on the x axis; ``CALIB_ZERO_DISPARITY`` so that equal principal points make a
point at infinity have disparity 0), ``cv2.initUndistortRectifyMap`` and ``cv2.remap``. The canvas is sized
so that the rectified focal length equals the original one: no resolution is lost, and with ``alpha=1``
(the default) every original pixel is kept, so depth can be returned for every pixel of the photo taken.

Uncalibrated (no rig): SIFT matches with the ratio test (:mod:`stereo.geometry.features`), the fundamental
matrix by MAGSAC++ (``cv2.USAC_MAGSAC``; Barath et al., CVPR 2020), ``cv2.stereoRectifyUncalibrated``
(Hartley, "Theory and practice of projective rectification", IJCV 1999), then one similarity for both
images that keeps the left image's area and orientation and shifts the right image so that disparities are
non-negative. The pair is refused when the views do not overlap (too few matches) or when one homography
explains the matches (a pure rotation or a planar scene: no parallax, no depth).

A rectified pair obeys the toolkit's convention: left ``(r, c)`` matches right ``(r, c - d)``, ``d >= 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_image, check_choice, check_float
from ..errors import InputError
from .rig import Rig

__all__ = ["Rectification", "identity_rectification", "rectify_rig", "rectify_uncalibrated", "refine_rows", "INTERPOLATIONS"]

#: Image interpolation for the remap: name -> OpenCV flag name.
INTERPOLATIONS = {"linear": "INTER_LINEAR", "cubic": "INTER_CUBIC", "lanczos": "INTER_LANCZOS4",
                  "nearest": "INTER_NEAREST"}


@dataclass(eq=False)
class Rectification:
    """How to rectify one pair of cameras, and how to get back to the original left image.

    ``size`` is the rectified ``(width, height)``; ``map1``/``map2`` are ``(mapx, mapy)`` float32
    ``(height, width)`` giving, for every rectified pixel, its position in the original image (the
    ``cv2.remap`` convention). ``rig`` is the rectified rig (with ``Q``) of a calibrated rectification, None
    for an uncalibrated one; ``source`` the original rig. ``R1`` rotates the original left camera frame
    into the rectified one (``X_rect = R1 X_orig``; identity when uncalibrated), ``P1`` projects rectified
    points. ``H1``/``H2`` are the homographies of an uncalibrated rectification (original -> rectified).
    ``report`` holds what was measured: ``inliers``, ``matches``, ``residual_dy`` (median |vertical
    disparity| of the feature matches after rectification, pixels).
    """

    method: str
    size: tuple[int, int]
    original_size: tuple[int, int]
    map1: tuple[np.ndarray, np.ndarray]
    map2: tuple[np.ndarray, np.ndarray]
    rig: Rig | None = None
    source: Rig | None = None
    R1: np.ndarray = field(default_factory=lambda: np.eye(3))
    P1: np.ndarray | None = None
    H1: np.ndarray | None = None
    H2: np.ndarray | None = None
    roi1: tuple[int, int, int, int] | None = None
    roi2: tuple[int, int, int, int] | None = None
    report: dict = field(default_factory=dict)

    @property
    def Q(self) -> np.ndarray | None:
        """The 4x4 disparity-to-depth matrix of the rectified pair (None when uncalibrated)."""
        return None if self.rig is None else self.rig.disparity_to_depth_matrix()

    def apply(self, left, right, *, interpolation: str = "linear") -> tuple[np.ndarray, np.ndarray]:
        """The rectified pair (float32, same channels as the inputs; 0 outside the original images).

        Parameters
        ----------
        left, right : numpy.ndarray
            Original images ``(H, W[, 3])`` of ``original_size``.
        interpolation : {"linear", "cubic", "lanczos", "nearest"}
            Image interpolation (one resampling from the original pixels). Linear is the default: matching
            the rectified pair with ``default`` scored better after it than after cubic or Lanczos on 3 of 4
            synthetic unrectified pairs (MiddEval3 Adirondack 11.5 / 12.7 / 13.6 bad-2, Motorcycle
            9.9 / 10.7 / 11.0, KITTI 2012 000070 13.7 / 15.0 / 15.4; Piano 23.9 / 23.7 / 24.2).

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            ``(H', W'[, 3])`` float32 each, clipped to the input's value range.
        """
        import cv2

        flag = getattr(cv2, check_choice(interpolation, "interpolation", INTERPOLATIONS))
        out = []
        for img, (mx, my), name in ((left, self.map1, "left image"), (right, self.map2, "right image")):
            a = as_image(img, name)
            if (a.shape[1], a.shape[0]) != self.original_size:
                raise InputError(f"the rectification is for {self.original_size[0]}x{self.original_size[1]} "
                                 f"images, but the {name} is {a.shape[1]}x{a.shape[0]}")
            r = cv2.remap(a, mx, my, flag, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            lo, hi = float(a.min()), float(a.max())
            out.append(np.ascontiguousarray(np.clip(r, min(lo, 0.0), hi), dtype=np.float32))
        return out[0], out[1]

    def valid_masks(self) -> tuple[np.ndarray, np.ndarray]:
        """The rectified pixels that come from inside the original images.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            ``(H', W')`` bool masks of the left and right rectified images.
        """
        out = []
        w, h = self.original_size
        for mx, my in (self.map1, self.map2):
            out.append((mx >= -0.5) & (mx <= w - 0.5) & (my >= -0.5) & (my <= h - 0.5))
        return out[0], out[1]

    def left_to_rectified(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        """Rectified position of original left pixels.

        Parameters
        ----------
        u, v : numpy.ndarray
            Columns and rows of original left pixels (arrays of one shape).

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            ``(u', v')`` float64 of that shape in the rectified left image.
        """
        import cv2

        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        shape = u.shape
        pts = np.stack([u.ravel(), v.ravel()], axis=-1)
        if self.method == "identity":
            return u.copy(), v.copy()
        if self.method == "uncalibrated":
            q = np.column_stack([pts, np.ones(len(pts))]) @ self.H1.T
            out = q[:, :2] / q[:, 2:3]
        else:
            src = self.source
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)
            out = cv2.undistortPoints(pts.reshape(-1, 1, 2), src.K1, src.D1, None, self.R1, self.P1,
                                      crit).reshape(-1, 2)
        return out[:, 0].reshape(shape), out[:, 1].reshape(shape)

    def disparity_to_original(self, disparity) -> dict:
        """Resample a rectified left disparity map onto the original left pixel grid, once.

        Every original left pixel is mapped to its rectified position; the disparity there is bilinear
        when the four neighbours are valid and within 1 pixel of each other, else the nearest neighbour's
        (so depth edges are not smeared into ghost surfaces), NaN outside the rectified image. A calibrated
        rectification also gives the 3-D point of every pixel in the *original* left camera's frame:
        ``X_rect = Q (u', v', d, 1)`` (OpenCV's ``reprojectImageTo3D``), ``X = R1^T X_rect``.

        Parameters
        ----------
        disparity : numpy.ndarray
            ``(H', W')`` float32 rectified left disparity, NaN = invalid.

        Returns
        -------
        dict
            ``disparity`` ``(H, W)`` float32 (the rectified disparity sampled at each original pixel);
            when calibrated also ``points`` ``(H, W, 3)`` float32 (NaN where invalid) and ``depth``
            ``(H, W)`` float32 (camera-frame Z in the units of the rig's ``T``).
        """
        d = np.asarray(disparity, dtype=np.float32)
        if (d.shape[1], d.shape[0]) != self.size:
            raise InputError(f"disparity must be {self.size[0]}x{self.size[1]} (the rectified size), got "
                             f"{d.shape[1]}x{d.shape[0]}")
        w, h = self.original_size
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
        ur, vr = self.left_to_rectified(u, v)
        ds = _sample_disparity(d, ur, vr)
        out = {"disparity": ds}
        if self.rig is not None:
            Q = self.Q
            hom = np.stack([ur, vr, ds.astype(np.float64), np.ones_like(ur)], axis=-1) @ Q.T
            with np.errstate(divide="ignore", invalid="ignore"):
                Xr = hom[..., :3] / hom[..., 3:4]
            with np.errstate(invalid="ignore"):
                X = Xr @ self.R1  # R1^T applied to row vectors
            bad = ~np.isfinite(X).all(axis=-1) | (X[..., 2] <= 0)
            X[bad] = np.nan
            out["points"] = X.astype(np.float32)
            out["depth"] = X[..., 2].astype(np.float32)
        return out


def _sample_disparity(d: np.ndarray, ur: np.ndarray, vr: np.ndarray) -> np.ndarray:
    """Bilinear where the 4 neighbours agree within 1 px, nearest otherwise (see disparity_to_original)."""
    h, w = d.shape
    x0 = np.floor(ur).astype(np.int64)
    y0 = np.floor(vr).astype(np.int64)
    fx = (ur - x0).astype(np.float32)
    fy = (vr - y0).astype(np.float32)
    inside = (ur >= -0.5) & (ur <= w - 0.5) & (vr >= -0.5) & (vr <= h - 0.5)
    x0c, x1c = np.clip(x0, 0, w - 1), np.clip(x0 + 1, 0, w - 1)
    y0c, y1c = np.clip(y0, 0, h - 1), np.clip(y0 + 1, 0, h - 1)
    a, b, c, e = d[y0c, x0c], d[y0c, x1c], d[y1c, x0c], d[y1c, x1c]
    with np.errstate(invalid="ignore"):
        hi = np.maximum(np.maximum(a, b), np.maximum(c, e))  # NaN if any is NaN
        lo = np.minimum(np.minimum(a, b), np.minimum(c, e))
        agree = (hi - lo) <= 1.0
    bil = (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + e * fx) * fy
    xn = np.clip(np.rint(ur).astype(np.int64), 0, w - 1)
    yn = np.clip(np.rint(vr).astype(np.int64), 0, h - 1)
    near = d[yn, xn]
    out = np.where(agree, bil, near).astype(np.float32)
    out[~inside] = np.nan
    return out


def _canvas_size(fnew: float, fold: float, size: tuple[int, int]) -> tuple[int, int]:
    s = fold / fnew
    return max(8, int(round(size[0] * s))), max(8, int(round(size[1] * s)))


def rectify_rig(rig: Rig, *, alpha: float = 1.0, size: tuple[int, int] | None = None) -> Rectification:
    """Calibrated rectification of ``rig`` (``cv2.stereoRectify`` with ``CALIB_ZERO_DISPARITY``).

    Bouguet's split (each camera turned by half the relative rotation) was measured against keeping the
    left camera's orientation and turning only the right one (the left image then needs no resampling):
    the split scored better on all five synthetic unrectified pairs tried (MiddEval3 Adirondack 11.5 / 13.0
    bad-2, Jadeplant 21.4 / 57.0, Motorcycle 9.8 / 10.0, Piano 16.4 / 20.5, KITTI 2012 000070 15.1 / 16.2,
    without row refinement), so only it is offered.

    Parameters
    ----------
    rig : Rig
        The calibrated rig, left camera first (``T[0] < 0``: the second camera is on the right).
    alpha : float
        OpenCV's free scaling parameter in [0, 1]: 0 keeps only pixels valid in both rectified images
        (no black borders), 1 keeps every original pixel.
    size : (int, int), optional
        Rectified ``(width, height)``. Default: the canvas on which the rectified focal length equals
        the original left one (``alpha=1`` then enlarges the canvas instead of shrinking the image).

    Returns
    -------
    Rectification
        ``rig`` is the rectified rig (``K1 = P1[:, :3]``, ``T = (P2[0, 3] / f, 0, 0)``, ``Q``, ROIs).
    """
    import cv2

    alpha = check_float(alpha, "alpha", minimum=0.0, maximum=1.0)
    rig.check_horizontal(swap="LEFT and RIGHT (or use the rig with --left and --right exchanged)")
    w, h = rig.image_size
    flags = cv2.CALIB_ZERO_DISPARITY

    def run(new_size):
        return cv2.stereoRectify(rig.K1, rig.D1, rig.K2, rig.D2, (w, h), rig.R, rig.T.reshape(3, 1), flags=flags,
                                 alpha=alpha, newImageSize=new_size)

    if size is None:
        R1, R2, P1, P2, Q, roi1, roi2 = run((w, h))
        size = _canvas_size(P1[0, 0], float(rig.K1[0, 0]), (w, h))
    size = (int(size[0]), int(size[1]))
    R1, R2, P1, P2, Q, roi1, roi2 = run(size)
    if abs(P2[1, 3]) > abs(P2[0, 3]):
        raise InputError("stereoRectify made a vertical pair (the baseline is mostly vertical); horizontal "
                         "stereo needs the images rotated by 90 degrees")
    m1 = cv2.initUndistortRectifyMap(rig.K1, rig.D1, R1, P1, size, cv2.CV_32FC1)
    m2 = cv2.initUndistortRectifyMap(rig.K2, rig.D2, R2, P2, size, cv2.CV_32FC1)
    f = float(P1[0, 0])
    B = -float(P2[0, 3]) / float(P2[0, 0])
    rect = Rig(P1[:, :3], np.zeros(5), P2[:, :3], np.zeros(5), np.eye(3), np.array([-B, 0.0, 0.0]), size,
               Q=np.asarray(Q, dtype=np.float64), roi1=tuple(roi1), roi2=tuple(roi2),
               name=(rig.name + " rectified").strip(), extra={"alpha": alpha})
    return Rectification(method="calibrated", size=size, original_size=(w, h), map1=m1, map2=m2, rig=rect,
                         source=rig, R1=np.asarray(R1, np.float64), P1=np.asarray(P1, np.float64),
                         roi1=tuple(int(x) for x in roi1), roi2=tuple(int(x) for x in roi2),
                         report={"focal": f, "baseline": B})


def _homography_maps(H: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    w, h = size
    Hi = np.linalg.inv(H)
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    den = Hi[2, 0] * u + Hi[2, 1] * v + Hi[2, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        mx = (Hi[0, 0] * u + Hi[0, 1] * v + Hi[0, 2]) / den
        my = (Hi[1, 0] * u + Hi[1, 1] * v + Hi[1, 2]) / den
    bad = ~(np.isfinite(mx) & np.isfinite(my)) | (den <= 0)
    mx[bad] = -1e6
    my[bad] = -1e6
    return mx.astype(np.float32), my.astype(np.float32)


def _apply_h(H, pts):
    q = np.column_stack([pts, np.ones(len(pts))]) @ H.T
    return q[:, :2] / q[:, 2:3]


def _jacobian(H: np.ndarray, x: float, y: float) -> np.ndarray:
    q = _apply_h(H, np.array([[x, y], [x + 1.0, y], [x, y + 1.0]]))
    return np.column_stack([q[1] - q[0], q[2] - q[0]])


def _match_x_scale(H1: np.ndarray, H2: np.ndarray, size) -> np.ndarray:
    """``H2`` followed by the x-only scaling (about the image centre's image) that gives the right image the
    left one's aspect (x-column over y-column length of the Jacobian) at the centre."""
    w, h = size
    J1, J2 = _jacobian(H1, w / 2, h / 2), _jacobian(H2, w / 2, h / 2)
    a1 = np.linalg.norm(J1[:, 0]) / np.linalg.norm(J1[:, 1])
    a2 = np.linalg.norm(J2[:, 0]) / np.linalg.norm(J2[:, 1])
    k = a1 / a2
    x0 = _apply_h(H2, np.array([[w / 2, h / 2]]))[0, 0]
    S = np.array([[k, 0.0, x0 * (1 - k)], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    return S @ H2


def _shear_fix(H: np.ndarray, size) -> np.ndarray:
    """Loop & Zhang's shearing transform ("Computing rectifying homographies for stereo vision", CVPR
    1999, Section 5): ``x' = a x + b y``, rows unchanged (so a rectified pair stays rectified), chosen so
    that the image's two midlines stay perpendicular and keep their length ratio."""
    w, h = size
    pts = np.array([[(w - 1) / 2, 0], [w - 1, (h - 1) / 2], [(w - 1) / 2, h - 1], [0, (h - 1) / 2]], np.float64)
    a, b, c, d = _apply_h(H, pts)
    x = b - d
    y = c - a
    den = h * w * (x[1] * y[0] - x[0] * y[1])
    if abs(den) < 1e-12:
        return H
    sa = (h * h * x[1] ** 2 + w * w * y[1] ** 2) / den
    sb = (h * h * x[0] * x[1] + w * w * y[0] * y[1]) / -den
    if sa < 0:
        sa, sb = -sa, -sb
    S = np.array([[sa, sb, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    return S @ H


def rectify_uncalibrated(left, right, *, ratio: float = 0.75, threshold: float = 1.0, min_inliers: int = 30,
                         rotation_fraction: float = 0.9, pts=None) -> Rectification:
    """Rectification of a pair without calibration, from the fundamental matrix of feature matches.

    Parameters
    ----------
    left, right : numpy.ndarray
        ``(H, W[, 3])`` images of one size, values in [0, 255].
    ratio : float
        Lowe's ratio for the SIFT matches.
    threshold : float
        MAGSAC++ inlier threshold in pixels (distance to the epipolar line).
    min_inliers : int
        Fewer inliers than this: the views are refused as not overlapping.
    rotation_fraction : float
        When one homography (MAGSAC++, 2 px) explains at least this fraction of the fundamental matrix's
        inliers, the pair is refused: pure rotation or a planar scene leaves no parallax to measure.
    pts : (numpy.ndarray, numpy.ndarray), optional
        Precomputed matches (``(N, 2)`` each).

    Returns
    -------
    Rectification
        ``method="uncalibrated"``, ``rig=None``; ``report`` with ``matches``, ``inliers``, ``residual_dy``
        (median |vertical disparity| of the inliers after rectification), ``homography_fraction`` and the
        disparity range of the inliers (``disparity_min``, ``disparity_max``).

    Raises
    ------
    InputError
        For views that do not overlap or are (nearly) related by a homography.
    """
    import cv2

    from .features import match_features

    a, b = as_image(left, "left image"), as_image(right, "right image")
    if a.shape[:2] != b.shape[:2]:
        raise InputError(f"uncalibrated rectification needs images of one size, got {a.shape[1]}x{a.shape[0]} "
                         f"and {b.shape[1]}x{b.shape[0]}")
    h, w = a.shape[:2]
    pl, pr = match_features(a, b, ratio=ratio) if pts is None else (np.asarray(pts[0], float),
                                                                      np.asarray(pts[1], float))
    if len(pl) < min_inliers:
        raise InputError(f"the views do not overlap: only {len(pl)} feature matches (need {min_inliers}); check "
                         f"that LEFT and RIGHT show the same scene")
    F, mask = cv2.findFundamentalMat(pl, pr, cv2.USAC_MAGSAC, threshold, 0.9999, 20000)
    if F is None or F.shape != (3, 3):
        raise InputError(f"the views do not overlap: no fundamental matrix fits the {len(pl)} feature matches")
    inl = mask.ravel().astype(bool)
    n_in = int(inl.sum())
    if n_in < min_inliers:
        raise InputError(f"the views do not overlap: only {n_in} of {len(pl)} matches fit one epipolar geometry "
                         f"(need {min_inliers})")
    pl_i, pr_i = pl[inl], pr[inl]
    Hh, hmask = cv2.findHomography(pl_i, pr_i, cv2.USAC_MAGSAC, 2.0, maxIters=20000, confidence=0.9999)
    frac = float(hmask.mean()) if Hh is not None else 0.0
    if frac >= rotation_fraction:
        raise InputError(f"no parallax: one homography explains {100 * frac:.0f}% of the {n_in} matches (the camera "
                         f"turned without moving sideways, or the scene is one plane); depth needs the camera moved")
    ok, H1, H2 = cv2.stereoRectifyUncalibrated(pl_i, pr_i, F, (w, h), threshold=5.0)
    if not ok:
        raise InputError("stereoRectifyUncalibrated failed on these matches (epipoles inside the images?)")
    H1, H2 = np.asarray(H1, np.float64), np.asarray(H2, np.float64)
    c = np.array([[w / 2, h / 2], [w / 2 + 1, h / 2], [w / 2, h / 2 + 1]])
    # a homography is defined up to scale: make w > 0 at the image centre (points in front)
    H1 = H1 * np.sign(H1[2] @ [w / 2, h / 2, 1.0])
    H2 = H2 * np.sign(H2[2] @ [w / 2, h / 2, 1.0])
    # orientation: no mirror image (flip x of both), upright (turn both by 180 degrees). The sign of the
    # baseline cannot be read from F (it is defined up to sign, and the chirality of an essential matrix
    # with a guessed focal length flipped on KITTI pairs): LEFT is taken to be the left camera, as for a
    # rectified pair, and the right image is shifted below so that disparities are positive
    q = _apply_h(H1, c)
    if np.linalg.det(np.column_stack([q[1] - q[0], q[2] - q[0]])) < 0:
        flip = np.diag([-1.0, 1.0, 1.0])
        H1, H2 = flip @ H1, flip @ H2
    q = _apply_h(H1, c)
    if q[2, 1] < q[0, 1]:
        turn = np.diag([-1.0, -1.0, 1.0])
        H1, H2 = turn @ H1, turn @ H2
    H1, H2 = _shear_fix(H1, (w, h)), _shear_fix(H2, (w, h))
    # same horizontal scale in both images where they are looked at most (the centre): an x-only scaling
    # of the right image keeps the rows, and windows then cover the same surface in both views
    H2 = _match_x_scale(H1, H2, (w, h))
    # one similarity for both: the left image keeps its area and lands on a canvas of the original size
    corners = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], dtype=np.float64)
    cl = _apply_h(H1, corners)
    area = 0.5 * abs(np.dot(cl[:, 0], np.roll(cl[:, 1], 1)) - np.dot(cl[:, 1], np.roll(cl[:, 0], 1)))
    s = np.sqrt(w * h / max(area, 1e-9))
    S = np.diag([s, s, 1.0])
    cl = _apply_h(S @ H1, corners)
    S[0, 2] = -cl[:, 0].min()
    S[1, 2] = -cl[:, 1].min()
    H1, H2 = S @ H1, S @ H2
    cl = _apply_h(H1, corners)
    size = (int(np.ceil(cl[:, 0].max())) + 1, int(np.ceil(cl[:, 1].max())) + 1)
    size = (min(size[0], 2 * w), min(size[1], 2 * h))
    ql, qr = _apply_h(H1, pl_i), _apply_h(H2, pr_i)
    dx = ql[:, 0] - qr[:, 0]
    lo, hi = (float(v) for v in np.percentile(dx, [1, 99]))
    # the farthest surfaces may carry no feature (Jadeplant's background lay 40 px below the matches'
    # 1st percentile): leave room of the matches' whole span below them. The left image moves right on a
    # wider canvas (moving the right image left would push right pixels out of the canvas)
    margin = 2.0 + (hi - lo)
    if lo < margin:
        s_ = float(np.ceil(margin - lo))
        shift = np.eye(3)
        shift[0, 2] = s_
        H1 = shift @ H1
        size = (min(size[0] + int(s_), 3 * w), size[1])
        ql = _apply_h(H1, pl_i)
        dx = ql[:, 0] - qr[:, 0]
    dy = ql[:, 1] - qr[:, 1]
    report = {"matches": int(len(pl)), "inliers": n_in, "residual_dy": float(np.median(np.abs(dy))),
              "homography_fraction": frac, "disparity_min": float(np.percentile(dx, 1)),
              "disparity_max": float(np.percentile(dx, 99)), "F": F}
    return Rectification(method="uncalibrated", size=size, original_size=(w, h), map1=_homography_maps(H1, size),
                         map2=_homography_maps(H2, size), H1=H1, H2=H2, report=report)


def identity_rectification(size: tuple[int, int]) -> Rectification:
    """The do-nothing rectification of an already rectified pair (so that :func:`refine_rows` can correct
    its rows).

    Parameters
    ----------
    size : (int, int)
        ``(width, height)`` of the pair.

    Returns
    -------
    Rectification
        ``method="identity"``: maps that copy the images.
    """
    w, h = int(size[0]), int(size[1])
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    return Rectification(method="identity", size=(w, h), original_size=(w, h), map1=(u, v), map2=(u.copy(), v.copy()),
                         H1=np.eye(3), H2=np.eye(3))


#: the row models: (offset, tilt, vertical scale) columns of the fit used by each. Offset + tilt without
#: the scale term is not offered: on KITTI 2012 000070 (turned right camera, bench_rectify.py) the
#: cross-validation picked it and bad-2 rose from 14.4 (no correction) to 18.4, against 16.3 with the full
#: model; on the nine MiddEval3 scenes the full model was the best or within 0.1 of it.
_ROW_MODELS = {"none": (), "offset": (0,), "full": (0, 1, 2)}


def _row_design(pr: np.ndarray, size) -> np.ndarray:
    w, h = size
    return np.column_stack([np.ones(len(pr)), (pr[:, 0] - w / 2) / w, (pr[:, 1] - h / 2) / w])


def _fit_rows(A: np.ndarray, dy: np.ndarray, cols) -> np.ndarray:
    """Robust least squares of ``dy`` on the columns ``cols`` of ``A``: three rounds dropping residuals above
    3 scaled MADs; the coefficients of the other columns are 0."""
    c = np.zeros(3)
    if not cols:
        return c
    keep = np.ones(len(dy), bool)
    for _ in range(3):
        sol, *_ = np.linalg.lstsq(A[keep][:, list(cols)], dy[keep], rcond=None)
        c[:] = 0.0
        c[list(cols)] = sol
        res = dy - A @ c
        mad = 1.4826 * np.median(np.abs(res[keep] - np.median(res[keep]))) + 1e-3
        keep = np.abs(res) <= 3 * mad
    return c


def _choose_row_model(pr: np.ndarray, dy: np.ndarray, size) -> tuple[str, dict]:
    """The row model that best predicts matches it was not fitted to: 4-fold cross-validation over spatial
    blocks (a 4 x 4 grid of the image, folds interleaved), scored by the median absolute held-out residual.
    A model must beat the simpler one by 2 % to be chosen, so a correction is applied only when it is
    measurable."""
    w, h = size
    A = _row_design(pr, size)
    bx = np.clip((pr[:, 0] / w * 4).astype(int), 0, 3)
    by = np.clip((pr[:, 1] / h * 4).astype(int), 0, 3)
    fold = (bx + 2 * (by % 2) + by // 2) % 4
    scores = {}
    for name, cols in _ROW_MODELS.items():
        res = []
        for k in range(4):
            tr, te = fold != k, fold == k
            if te.sum() == 0 or tr.sum() < 10:
                continue
            c = _fit_rows(A[tr], dy[tr], cols)
            res.append(np.abs(dy[te] - A[te] @ c))
        scores[name] = float(np.median(np.concatenate(res))) if res else float("inf")
    best = "none"
    for name in ("offset", "full"):
        if scores[name] < 0.98 * scores[best]:
            best = name
    return best, scores


def refine_rows(rc: Rectification, left, right, *, interpolation: str = "linear", min_matches: int = 40,
                min_correction: float = 0.05, pts=None) -> dict:
    """Estimate and remove the residual vertical disparity of a rectified pair (in place, on ``rc.map2``).

    Feature matches on the rectified pair give ``dy = v_left - v_right``; a robust fit ``dy = c0 + c1 x' +
    c2 y'`` (``x' = (x - W/2) / W``, ``y' = (y - H/2) / W`` at the right pixel) models a row offset, a small
    in-plane rotation and a vertical scale of the right image. The right map is resampled so that
    ``right'(u, v) = right(u, v - dy(u, v))``: the images are still interpolated once, from the original
    pixels. Nothing changes when fewer than ``min_matches`` matches are found or the fitted correction
    stays below ``min_correction`` pixels everywhere. MiddEval3's ``calib.txt`` lists such residuals as
    ``dyavg``/``dymax`` (Scharstein et al., GCPR 2014).

    Parameters
    ----------
    rc : Rectification
        The rectification to correct (``rc.map2`` is replaced).
    left, right : numpy.ndarray
        The original pair.
    interpolation : str
        Interpolation of the trial rectification used for the matches.
    min_matches : int
        Fewest matches for a correction.
    min_correction : float
        Smallest correction (pixels, max over the image) worth applying.
    pts : (numpy.ndarray, numpy.ndarray), optional
        Matches on the rectified pair (skips the feature matching).

    Returns
    -------
    dict
        ``applied`` (bool), ``matches``, ``offset`` (px), ``rotation_deg``, ``scale`` (relative vertical
        scale change), ``max_correction`` (px), ``before``/``after`` (median |dy| of the matches, px),
        ``reason`` when not applied.
    """
    import cv2

    from .features import vertical_disparity

    a, b = rc.apply(left, right, interpolation=interpolation)
    vd = vertical_disparity(a, b, max_dy=3.0, pts=pts)
    n = vd["count"]
    out = {"applied": False, "matches": n, "before": vd["median_abs"]}
    if n < min_matches:
        out["reason"] = f"only {n} feature matches (need {min_matches})"
        return out
    w, h = rc.size
    model, scores = _choose_row_model(vd["pts_right"], vd["dy"], (w, h))
    A = _row_design(vd["pts_right"], (w, h))
    c = _fit_rows(A, vd["dy"], _ROW_MODELS[model])
    res = vd["dy"] - A @ c
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], dtype=np.float64)
    model_c = _row_design(corners, (w, h)) @ c
    # c1 pixels of row change over the width is a tilt of atan(c1 / W); c2 / W a relative vertical scale
    out.update(model=model, scores=scores, offset=float(c[0]), rotation_deg=float(np.degrees(np.arctan2(c[1], w))),
               scale=float(c[2] / w), max_correction=float(np.abs(model_c).max()),
               after=float(np.median(np.abs(res))), coefficients=c.tolist())
    if model == "none":
        out["reason"] = "no row model predicts held-out matches better than none"
        return out
    if out["max_correction"] < min_correction:
        out["reason"] = f"correction below {min_correction} px"
        return out
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    dy = c[0] + c[1] * (u - w / 2) / w + c[2] * (v - h / 2) / w
    su, sv = u.astype(np.float32), (v - dy).astype(np.float32)
    mx, my = rc.map2
    nx = cv2.remap(mx, su, sv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=-1e6)
    ny = cv2.remap(my, su, sv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=-1e6)
    rc.map2 = (nx, ny)
    out["applied"] = True
    return out
