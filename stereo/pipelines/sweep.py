"""``sweep()``: depth map of a reference view from posed images by plane sweeping (Collins 1996).

images + cameras -> source views (nearest cameras with a sufficient baseline) -> depth range and planes
(uniform in inverse depth) -> :func:`stereo.costs.sweep.sweep_volume` -> WTA or SGM -> sub-pixel fit in
inverse depth -> invalidation (too few views, low confidence, swept range ends) -> depth map.

Depth is the reference camera's z in the units of the cameras' translation; NaN marks invalid pixels.
"""

from __future__ import annotations

import inspect
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from .. import _arena
from .._validate import as_gray, as_image, check_choice, check_float, check_int, trusted
from ..errors import FormatError, InputError
from ..geometry.camera import Camera

__all__ = ["sweep", "sweep_all", "SweepResult", "SWEEP_OPTIMIZERS", "PRESETS", "select_sources", "source_scores",
           "SourceScore", "resolve_depth_range", "load_views", "bbox_depth_range", "texture_gate", "MAX_AUTO_SOURCES",
           "geometric_filter"]

#: stereo._arena keys of the sweep volume, its view counts and the SGM sums, kept between the views of a set
_VOLUME_KEY, _COUNT_KEY, _SGM_KEY = "sweep.volume", "sweep.count", "sweep.sgm"

#: optimiser name -> itself (the one table of the choices; the CLI's --optimizer)
SWEEP_OPTIMIZERS = {"wta": "wta", "sgm": "sgm", "tv": "tv", "patchmatch": "patchmatch"}

#: Named presets of :func:`sweep` (every key is a keyword of it and can be overridden there); the figures
#: of each on Tsukuba's five views are printed by ``bench/bench_mvs.py`` (docs/sweep.md).
#:
#: ``fast``     ZNCC 5x5, best-k over the sources, 4-path SGM, planes 1 px apart in the widest source.
#: ``default``  AD-census 7x7 (Mei et al. 2011, the two-view matcher's cost, per source view), best-k, 4-path
#:              SGM, the sub-plane offset fitted on the matching costs (``subpixel_costs``), planes 0.5 px
#:              apart, 3x3 median and a weighted median of the inverse depth guided by the reference image.
#:              Against the previous default (ZNCC 5x5, 8 paths, fit on the path sums): Tsukuba's five views
#:              bad-1 nonocc 2.33 against 3.00 (at depth edges, Middlebury's disc mask, 7.7 % against
#:              12.8 %: the pixel term stops the foreground from spreading); rendered five-view scenes
#:              (320 x 240, a line and an arc of cameras) 2.3 / 4.0 % of the pixels off by more than 0.25 px
#:              against 10.3 / 10.6 %; 7-Scenes frame 50 AbsRel 0.127 against 0.142 (26.2 % against 26.4 %
#:              within 5 cm); templeSparseRing fused 93.8 % inside the hull, 63.5 % covered, against 93.6 %
#:              and 61.3 %; about 1.5 x the time. 8 paths: 2.65 on Tsukuba, 4.9 % on the arc; a 5x5 window
#:              2.67, 9x9 2.58; planes 0.25 px apart 3.33; census alone (5x5, 8 paths) 3.50.
#:              With AD-census's own SGM penalty (P2 650, :data:`SWEEP_COST_PENALTIES`) Tsukuba scores 1.91.
#: ``quality``  the ``default`` settings: no slower setting measured better (above).
#: All three gate large black regions of the reference (``min_texture``, :func:`texture_gate`).
PRESETS = {
    "fast": dict(cost="zncc", window=5, aggregate="best-k", optimizer="sgm", paths=4, plane_step=1.0,
                 min_texture=2.0, median=0, weighted_median=False, tv_lambda=0.2, subpixel_costs=False),
    "default": dict(cost="ad-census", window=7, aggregate="best-k", optimizer="sgm", paths=4, plane_step=0.5,
                    min_texture=2.0, median=3, weighted_median=True, tv_lambda=0.2, subpixel_costs=True),
    "quality": dict(cost="ad-census", window=7, aggregate="best-k", optimizer="sgm", paths=4, plane_step=0.5,
                    min_texture=2.0, median=3, weighted_median=True, tv_lambda=0.2, subpixel_costs=True),
}
#: planes chosen automatically: at least / at most
MIN_PLANES, MAX_PLANES = 16, 256
#: the texture gate (:func:`texture_gate`): patches with an intensity standard deviation below ``min_texture``
#: grey levels (2 in the presets: flat up to 8-bit quantisation and sensor noise) whose mean lies within
#: ``TEXTURE_GATE_DARK * min_texture`` of the image's black level, in connected regions of at least
#: ``TEXTURE_GATE_AREA`` of the image
TEXTURE_GATE_AREA = 0.01
TEXTURE_GATE_DARK = 4.0

#: SGM penalties for sweep volumes (float costs that sgm quantises to the full 8-bit range, R = 255):
#: P1 = 0.2 R, P2 = 1.5 R. Smoother than the pair default (0.4 R, 1.2 R): on Tsukuba's five views (bad-1
#: nonocc, zncc best-k) 3.99 % against 4.81 % with the pair default.
SWEEP_PENALTIES = (51, 382)
#: per cost, where another P2 measured better: AD-census (the default cost) P2 = 650 (2.5 R). Bad-1 (%) of
#: ten Middlebury pairs (Teddy, Venus, eight 2005/2006 scenes) swept as posed pairs, summed: P2 382 110.6,
#: 500 107.4, 600 105.4, 650 104.8, 700 104.9, 750 105.1, 900 105.9 (better on 9 of the 10 at 650, Moebius
#: 0.5 worse); Tsukuba's five views 2.33 -> 1.91 (its integer ground truth makes it jump: 2.94 at 500, 1.98
#: at 600, 2.10 at 750); 7-Scenes frame 50 AbsRel 0.127 -> 0.124; rendered line / arc scenes unchanged.
SWEEP_COST_PENALTIES = {"ad-census": (51, 650)}


@dataclass
class SweepResult:
    """Result of :func:`sweep`.

    ``depth``: float32 ``(H, W)`` reference-camera depth, NaN = invalid. ``confidence``: float32 ``(H, W)``
    peak ratio in [0, 1] (:func:`stereo.optimize.wta_confidence`; 0 where invalid). ``depths``: the
    plane depths swept. ``camera``: the reference camera. ``labels``: int32 winning plane per pixel
    (-1 = invalid). ``options``: the settings used (depth range, sources, penalties resolved). ``timings``:
    seconds per stage (``load``, ``volume``, ``optimize``, ``refine``) and ``total``. ``normals``: float32
    ``(H, W, 3)`` camera-frame normals (PatchMatch only, else None).
    """

    depth: np.ndarray
    confidence: np.ndarray
    depths: np.ndarray
    camera: Camera
    name: str
    sources: list[str]
    labels: np.ndarray
    image: np.ndarray | None = field(default=None, repr=False)
    options: dict = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    normals: np.ndarray | None = field(default=None, repr=False)

    def points(self) -> tuple[np.ndarray, np.ndarray | None]:
        """Back-projected valid pixels of the depth map.

        Returns
        -------
        points : (N, 3) float64
            World coordinates of the pixels with a finite depth, in row-major order.
        colors : (N, 3) uint8 or None
            Their colours in the reference image (grey replicated), None without an image.
        """
        X = self.camera.backproject(self.depth)
        ok = np.isfinite(self.depth)
        cols = None
        if self.image is not None:
            img = self.image if self.image.ndim == 3 else np.repeat(self.image[..., None], 3, axis=2)
            cols = np.clip(np.rint(img[ok]), 0, 255).astype(np.uint8)
        return X[ok], cols

    def disparity(self, focal: float, baseline: float) -> np.ndarray:
        """Disparity-equivalent of the depth map, ``focal * baseline / depth``.

        Parameters
        ----------
        focal : float
            Focal length in pixels.
        baseline : float
            Baseline in the units of the depth.

        Returns
        -------
        (H, W) float32
            NaN where the depth is invalid.
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            return (float(focal) * float(baseline) / self.depth).astype(np.float32)


# ---------------------------------------------------------------------------------------------- inputs

def _as_cameras(cameras) -> dict[str, Camera]:
    if isinstance(cameras, (str, os.PathLike)):
        from ..io.cameras import read_cameras

        return read_cameras(cameras)
    if isinstance(cameras, Mapping):
        out = {}
        for k, v in cameras.items():
            if not isinstance(v, Camera):
                raise InputError(f"cameras[{k!r}] must be a Camera, got {type(v).__name__}")
            out[str(k)] = v
        if not out:
            raise InputError("cameras must not be empty")
        return out
    raise InputError(f"cameras must be a mapping name -> Camera or a camera file, got {type(cameras).__name__}")


class _Views:
    """Lazy access to the (undistorted) images of the camera set, checked against the cameras."""

    def __init__(self, images, cameras: dict[str, Camera], scale: float = 1.0):
        self.original = cameras
        self.scale = scale
        self.cameras = cameras if scale == 1.0 else {k: c.scaled(scale) for k, c in cameras.items()}
        self._cache: dict[str, np.ndarray] = {}
        if isinstance(images, (str, os.PathLike)):
            folder = Path(images)
            if not folder.is_dir():
                raise FormatError(f"images folder {str(folder)!r} does not exist")
            from ..io.images import find_image

            self.files = {}
            for name in cameras:
                p = find_image(folder, name)
                if p is None:
                    raise FormatError(f"image missing for camera {name!r}: no such file in {str(folder)!r}")
                self.files[name] = p
            self.arrays = {}
        elif isinstance(images, Mapping):
            extra = [k for k in images if k not in cameras]
            if extra:
                raise InputError(f"camera missing for image {extra[0]!r} (the camera set has no such view)")
            missing = [k for k in cameras if k not in images]
            if missing:
                raise InputError(f"image missing for camera {missing[0]!r}")
            self.files = {k: Path(v) for k, v in images.items() if isinstance(v, (str, os.PathLike))}
            self.arrays = {k: v for k, v in images.items() if not isinstance(v, (str, os.PathLike))}
        else:
            raise InputError(f"images must be a mapping name -> image (array or path) or a folder, got "
                             f"{type(images).__name__}")

    def get(self, name: str) -> np.ndarray:
        if name in self._cache:
            return self._cache[name]
        cam = self.original[name]
        if name in self.arrays:
            img = as_image(self.arrays[name], f"image {name!r}")
        else:
            from ..io.images import read_image

            img = read_image(self.files[name])
        if img.shape[:2] != (cam.height, cam.width):
            if cam.extra.get("size_estimated"):
                raise InputError(f"image {name!r} is {img.shape[1]}x{img.shape[0]} but its camera's size was "
                                 f"estimated as {cam.width}x{cam.height} from the principal point (the camera file has no "
                                 f"image size: keep the images next to it or name their folder)")
            raise InputError(f"image {name!r} is {img.shape[1]}x{img.shape[0]}, its camera says "
                             f"{cam.width}x{cam.height}")
        from ..io.cameras import undistort_image

        img = undistort_image(img, cam)
        if self.scale != 1.0:
            import cv2

            sc = self.cameras[name]
            interp = cv2.INTER_AREA if self.scale < 1 else cv2.INTER_LINEAR
            img = np.ascontiguousarray(cv2.resize(img, (sc.width, sc.height), interpolation=interp), dtype=np.float32)
        self._cache[name] = img
        return img

    def drop(self, keep: set[str]) -> None:
        for k in list(self._cache):
            if k not in keep:
                del self._cache[k]


def load_views(images, cameras, *, scale: float = 1.0) -> tuple[dict[str, Camera], "_Views"]:
    """Check images against cameras (both ways) and give lazy access to the images.

    Parameters
    ----------
    images : str, os.PathLike or mapping name -> image
        A folder with the images named in the camera set, or a mapping of arrays or paths with the cameras'
        names.
    cameras : str, os.PathLike or mapping name -> Camera
        A camera file (:func:`stereo.io.cameras.read_cameras`) or the cameras.
    scale : float, default 1
        Resize every image (``cv2.INTER_AREA`` when shrinking) and its camera (``Camera.scaled``), in
        (0, 4].

    Returns
    -------
    cameras : dict name -> Camera
        The (scaled) cameras.
    views : _Views
        Lazy accessor: ``views.get(name)`` gives the (undistorted, scaled) float32 image.

    Raises
    ------
    InputError
        For views without image or images without camera, or a bad scale.
    FormatError
        For missing folders or image files.
    """
    scale = check_float(scale, "scale", minimum=0.0, strict_min=True, maximum=4.0)
    cams = _as_cameras(cameras)
    views = _Views(images, cams, scale)
    return views.cameras, views


# ------------------------------------------------------------------------------------- depth range

def _check_range(depth_range) -> tuple[float, float]:
    try:
        near, far = depth_range
    except (TypeError, ValueError):
        raise InputError(f"depth_range must be a pair (near, far), got {depth_range!r}") from None
    near = check_float(near, "depth_range near")
    far = check_float(far, "depth_range far")
    if near <= 0:
        raise InputError(f"depth_range near must be positive, got {near:g}")
    if near >= far:
        raise InputError(f"depth_range must have near < far, got near={near:g}, far={far:g}")
    return near, far


def bbox_depth_range(camera: Camera, bbox, *, margin: float = 0.05) -> tuple[float, float]:
    """Depth range of an axis-aligned world box seen from ``camera``: the depths of its 8 corners, widened by
    ``margin``; the near end is kept in front of the camera.

    Parameters
    ----------
    camera : Camera
        The reference view.
    bbox : ((x0, y0, z0), (x1, y1, z1))
        The box, finite, min < max on every axis.
    margin : float, default 0.05
        Relative widening of both ends.

    Returns
    -------
    near, far : float
        Camera-frame depths, ``0 < near < far``.

    Raises
    ------
    InputError
        For a bad box or a box entirely behind the camera.
    """
    try:
        lo, hi = (np.asarray(b, dtype=np.float64).reshape(3) for b in bbox)
    except (TypeError, ValueError):
        raise InputError(f"bbox must be two 3-vectors (min corner, max corner), got {bbox!r}") from None
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or (hi <= lo).any():
        raise InputError(f"bbox must have finite min < max on every axis, got {lo.tolist()} and {hi.tolist()}")
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    z = camera.world_to_camera(corners)[:, 2]
    if z.max() <= 0:
        raise InputError(f"bbox lies behind camera {camera.name!r}")
    far = z.max() * (1 + margin)
    near = max(z.min() * (1 - margin), far * 1e-3)
    return float(near), float(far)


def resolve_depth_range(camera: Camera, *, depth_range=None, bbox=None) -> tuple[float, float]:
    """The depth range of a reference view: ``depth_range`` if given, else the camera's
    ``extra["depth_range"]`` (COLMAP / VGG 3D points seen by the view, or the JSON file), else the range of
    ``bbox``.

    Parameters
    ----------
    camera : Camera
        The reference view.
    depth_range : (near, far), optional
        Explicit range, ``0 < near < far``.
    bbox : ((x0, y0, z0), (x1, y1, z1)), optional
        Scene box (:func:`bbox_depth_range`).

    Returns
    -------
    near, far : float

    Raises
    ------
    InputError
        For a bad range or box, or when none of the three is available.
    """
    if depth_range is not None:
        return _check_range(depth_range)
    if camera.extra and camera.extra.get("depth_range") is not None:
        return _check_range(camera.extra["depth_range"])
    if bbox is not None:
        return bbox_depth_range(camera, bbox)
    raise InputError(f"no depth range for view {camera.name!r}: pass depth_range=(near, far) (--depth-range), "
                     f"a bounding box (--bbox), or a camera set with 3D points (COLMAP points3D.txt)")


# ------------------------------------------------------------------------------------- source views

#: view-selection score (:func:`source_scores`): the angle weight rises linearly up to ``_ANGLE_LOW``
#: degrees (Goesele et al. 2007 prefer triangulation angles of about 10 degrees), is flat up to
#: ``_ANGLE_HIGH`` and falls off as a Gaussian of width ``_ANGLE_SIGMA`` beyond (wide angles distort the
#: matching windows); candidates scoring below ``_MIN_RELATIVE_SCORE`` of the best are left out when the
#: number of sources is chosen automatically.
_ANGLE_LOW, _ANGLE_HIGH, _ANGLE_SIGMA = 5.0, 20.0, 15.0
_MIN_RELATIVE_SCORE = 0.05
#: the automatic number of sources: every useful view, up to this many
MAX_AUTO_SOURCES = 8


@dataclass
class SourceScore:
    """One candidate source view of :func:`source_scores`.

    ``overlap``: fraction of the reference's frustum samples the view sees (in front, inside its image);
    ``angle``: median triangulation angle (degrees) over those samples; ``baseline``: centre distance;
    ``score``: ``overlap`` times the angle weight.
    """

    name: str
    score: float
    overlap: float
    angle: float
    baseline: float


def _angle_weight(a: np.ndarray) -> np.ndarray:
    lo = np.minimum(1.0, a / _ANGLE_LOW)
    hi = np.exp(-0.5 * (np.maximum(0.0, a - _ANGLE_HIGH) / _ANGLE_SIGMA) ** 2)
    return lo * hi


def source_scores(cameras: Mapping[str, Camera], ref: str, *, depth_range=None, depth: float | None = None,
                  grid: tuple[int, int] = (9, 7)) -> list[SourceScore]:
    """Score every other camera as a source view of ``ref``, best first.

    The reference frustum is sampled at ``grid`` (columns x rows) pixels times three depths (the quartiles
    of ``depth_range`` in inverse depth, or ``depth`` alone). For each candidate: the fraction of samples it
    sees (overlap), the median triangulation angle ``a`` at the seen samples, and the score
    ``overlap * min(1, a / 5) * exp(-((a - 20)+ / 15)^2 / 2)`` (angles in degrees): a score of overlap and
    angle in the spirit of Goesele et al., "Multi-view stereo for community photo collections", ICCV 2007,
    and COLMAP's selection by shared points and triangulation angle, computed from the cameras alone (no
    sparse points needed). Cameras at the reference's centre score 0.

    Parameters
    ----------
    cameras
        Mapping name -> :class:`~stereo.geometry.camera.Camera`.
    ref
        The reference view's name.
    depth_range, depth
        ``(near, far)`` of the reference, or one typical depth; one of them is required.
    grid
        Sample pixels along the width and the height.

    Returns
    -------
    list of :class:`SourceScore`
        One per other camera, sorted by decreasing score (ties: nearer centre first).
    """
    rc = cameras[ref]
    if depth_range is not None:
        near, far = _check_range(depth_range)
        inv = 1.0 / near + (1.0 / far - 1.0 / near) * np.array([0.25, 0.5, 0.75])
        zs = 1.0 / inv
    elif depth is not None:
        zs = np.array([check_float(depth, "depth", minimum=0.0, strict_min=True)])
    else:
        raise InputError("source_scores needs depth_range=(near, far) or depth")
    gw, gh = grid
    us = (np.arange(gw) + 0.5) * rc.width / gw - 0.5
    vs = (np.arange(gh) + 0.5) * rc.height / gh - 0.5
    uu, vv = np.meshgrid(us, vs)
    rays = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], 1) @ np.linalg.inv(rc.K).T
    Xc = (rays[None] * zs[:, None, None]).reshape(-1, 3)
    X = (Xc - rc.t) @ rc.R  # world points of the samples
    C0 = rc.center
    out = []
    for name, cam in cameras.items():
        if name == ref:
            continue
        dist = float(np.linalg.norm(cam.center - C0))
        if dist < 1e-9 * max(1.0, float(np.linalg.norm(C0))):
            out.append(SourceScore(name, 0.0, 0.0, 0.0, dist))
            continue
        uv, z = cam.project(X)
        with np.errstate(invalid="ignore"):
            seen = ((z > 0) & (uv[:, 0] >= -0.5) & (uv[:, 0] <= cam.width - 0.5) & (uv[:, 1] >= -0.5)
                    & (uv[:, 1] <= cam.height - 0.5))
        overlap = float(seen.mean())
        if not seen.any():
            out.append(SourceScore(name, 0.0, 0.0, 0.0, dist))
            continue
        a = X[seen] - C0
        b = X[seen] - cam.center
        cos = np.sum(a * b, 1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        ang = float(np.median(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))))
        out.append(SourceScore(name, overlap * float(_angle_weight(np.array(ang))), overlap, ang, dist))
    out.sort(key=lambda s: (-s.score, s.baseline))
    return out


def select_sources(cameras: Mapping[str, Camera], ref: str, count: int | None = None, *, depth_range=None,
                   depth: float | None = None) -> list[str]:
    """Source views of ``ref`` chosen by :func:`source_scores`, with the baselines spread around the reference.

    Candidates are taken greedily by score; each pick halves the score of the remaining candidates whose
    baseline points the same way (as seen from the scene: cosine of the angle between the directions from
    the frustum's centre point to the two cameras, projected onto the reference's image plane, above 0.5), so
    that a rig with views on both sides of the reference gets sources on both sides (occlusions differ
    between sides; Kang, Szeliski & Chai 2001).

    Parameters
    ----------
    cameras, ref, depth_range, depth
        As for :func:`source_scores`. Without ``depth_range`` and ``depth`` the cameras are ranked by
        centre distance alone (nearest first).
    count
        Number of sources. ``None``: every candidate scoring at least 5 % of the best one, at most
        :data:`MAX_AUTO_SOURCES`. An explicit ``count`` is honoured as long as that many cameras see the
        reference's frustum (score > 0).

    Returns
    -------
    list of str
        The chosen views, in the order they were picked (best first).
    """
    if count is not None:
        count = check_int(count, "num_sources", minimum=1)
    if depth_range is None and depth is None:
        C0 = cameras[ref].center
        cand = sorted((float(np.linalg.norm(c.center - C0)), n) for n, c in cameras.items() if n != ref)
        cand = [n for d, n in cand if d > 1e-9]
        return cand[: (MAX_AUTO_SOURCES if count is None else count)]
    scores = [s for s in source_scores(cameras, ref, depth_range=depth_range, depth=depth) if s.score > 0]
    if not scores:
        return []
    if count is None:
        best = scores[0].score
        scores = [s for s in scores if s.score >= _MIN_RELATIVE_SCORE * best]
        count = MAX_AUTO_SOURCES
    rc = cameras[ref]
    if depth_range is not None:
        near, far = _check_range(depth_range)
        zmid = 2.0 / (1.0 / near + 1.0 / far)
    else:
        zmid = float(depth)
    Xc = np.linalg.inv(rc.K) @ np.array([rc.K[0, 2], rc.K[1, 2], 1.0]) * zmid
    Xw = rc.R.T @ (Xc - rc.t)

    def direction(name):  # baseline direction seen from the scene point, in the reference image plane
        d = rc.R @ (cameras[name].center - Xw)
        d = d[:2]
        n = np.linalg.norm(d)
        return d / n if n > 0 else d

    dirs = {s.name: direction(s.name) for s in scores}
    eff = {s.name: s.score for s in scores}
    order = [s.name for s in scores]
    picked: list[str] = []
    while order and len(picked) < count:
        best = max(order, key=lambda n: (eff[n], -order.index(n)))
        picked.append(best)
        order.remove(best)
        for n in order:
            if float(dirs[n] @ dirs[best]) > 0.5:
                eff[n] *= 0.5
    return picked


# ----------------------------------------------------------------------------------------- the sweep

def _labels_to_depth(frac: np.ndarray, depths: np.ndarray) -> np.ndarray:
    """Fractional plane index -> depth, interpolating in inverse depth between adjacent planes."""
    inv = 1.0 / depths
    D = depths.size
    ok = np.isfinite(frac)
    f = np.clip(np.where(ok, frac, 0.0), 0.0, D - 1.0)
    invz = np.interp(f, np.arange(D, dtype=np.float64), inv)
    z = (1.0 / invz).astype(np.float32)
    z[~ok] = np.nan
    return z


def _local_std(gray: np.ndarray, size: int) -> np.ndarray:
    """Standard deviation of ``gray`` over ``size`` x ``size`` windows (edges replicated)."""
    import cv2

    g = gray.astype(np.float64)
    m = cv2.blur(g, (size, size), borderType=cv2.BORDER_REPLICATE)
    m2 = cv2.blur(g * g, (size, size), borderType=cv2.BORDER_REPLICATE)
    return np.sqrt(np.maximum(m2 - m * m, 0.0))


def _plane_count(cams: Mapping[str, Camera], ref: str, sources: Sequence[str], near: float, far: float,
                 step: float) -> int:
    """Planes (uniform in inverse depth) so that one plane moves a sample of the reference frustum by at most
    ``step`` pixels in every source view (from the projections of a 5 x 5 grid of pixels at ``near`` and
    ``far``), within ``[MIN_PLANES, MAX_PLANES]``."""
    rc = cams[ref]
    us = np.linspace(0, rc.width - 1, 5)
    vs = np.linspace(0, rc.height - 1, 5)
    uu, vv = np.meshgrid(us, vs)
    rays = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], 1) @ np.linalg.inv(rc.K).T
    span = 0.0
    for s in sources:
        cam = cams[s]
        a, za = cam.project((rays * near - rc.t) @ rc.R)
        b, zb = cam.project((rays * far - rc.t) @ rc.R)
        ok = (za > 0) & (zb > 0)
        if ok.any():
            span = max(span, float(np.nanmax(np.hypot(*(a[ok] - b[ok]).T))))
    n = int(math.ceil(span / step)) + 1
    return int(min(MAX_PLANES, max(MIN_PLANES, n)))


def texture_gate(gray: np.ndarray, window: int, threshold: float, *, min_area: float = TEXTURE_GATE_AREA,
                 dark: float = TEXTURE_GATE_DARK) -> np.ndarray:
    """Pixels of large black regions of an image (an unlit background), to be left without depth.

    A ``window`` x ``window`` patch is *black* when its intensity standard deviation is below ``threshold``
    grey levels (flat up to noise) and its mean lies within ``dark * threshold`` of the image's black level
    (its lowest grey level): it is indistinguishable from no light, so it carries no match. A pixel is gated
    when it lies in some black patch (the patch need not be centred on it, as with shiftable windows:
    Kang, Szeliski & Chai 2001), so the black pixels next to an object's edge, whose centred window holds
    the edge and whose match copies the object's depth (foreground fattening), are gated too, and when its
    connected region of such pixels covers at least ``min_area`` of the image. Flat but lit surfaces (a
    white wall, a poster) are not gated: the optimiser fills them from their edges, and on Middlebury's
    textured scenes that depth is right (gating every flat region cost Teddy 2.3 and Lampshade1 28 points
    of bad-1 with two views).

    Parameters
    ----------
    gray : (H, W) float array
        Image in [0, 255].
    window : int
        Patch size (at least 3).
    threshold : float
        Flatness: patch standard deviation below this (grey levels); 0 gates nothing.
    min_area : float
        Only connected gated regions of at least this fraction of the image are kept as gated (dark specks
        inside textured surfaces are matched from their surroundings).
    dark : float
        Black: patch mean below the image's minimum plus ``dark * threshold`` grey levels.

    Returns
    -------
    (H, W) bool
        True = gated.
    """
    import cv2

    w = max(3, int(window))
    g = np.asarray(gray, np.float64)
    if threshold <= 0:
        return np.zeros(g.shape, bool)
    mean = cv2.blur(g, (w, w), borderType=cv2.BORDER_REPLICATE)
    std = _local_std(g, w)
    black = (std < threshold) & (mean < float(g.min()) + dark * threshold)
    if not black.any():
        return black
    gated = cv2.dilate(black.astype(np.uint8), np.ones((w, w), np.uint8), borderType=cv2.BORDER_CONSTANT,
                       borderValue=0).astype(bool)
    if min_area <= 0:
        return gated
    n, lab, stats, _ = cv2.connectedComponentsWithStats(gated.astype(np.uint8), connectivity=4)
    big = np.zeros(n, bool)
    big[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area * g.size
    return big[lab]


def _resolve_preset(preset: str, overrides: dict) -> dict:
    base = dict(check_choice(preset, "preset", PRESETS))
    for key, v in overrides.items():
        if v is not None:
            base[key] = v
    return base


def sweep(images, cameras, ref: str, *, preset: str = "default", sources: Sequence[str] | None = None,
          num_sources: int | None = None, depth_range=None, bbox=None, planes: int | None = None,
          plane_step: float | None = None, spacing: str = "inverse", cost: str | None = None,
          window: int | None = None, aggregate: str | None = None, k: int | None = None, min_views: int = 1,
          normals: Sequence | None = None, optimizer: str | None = None, paths: int | None = None,
          p1: int | None = None, p2: int | None = None, tv_lambda: float | None = None, subpixel: bool = True,
          subpixel_costs: bool | None = None,
          min_confidence: float = 0.0, min_texture: float | None = None, drop_ends: bool = True,
          median: int | None = None, weighted_median: bool | None = None, scale: float = 1.0,
          progress: Callable[[int, int, str], None] | None = None) -> SweepResult:
    """Plane-sweep depth map of view ``ref``.

    Parameters
    ----------
    images
        Mapping name -> image (array in [0, 255] or file path), or a folder holding the images named as in
        the camera set. Every camera needs an image and every image a camera. Lens distortion recorded in
        the cameras (COLMAP) is removed on loading.
    cameras
        Mapping name -> :class:`~stereo.geometry.camera.Camera`, or a camera file / folder
        (:func:`stereo.io.cameras.read_cameras`).
    ref
        Name of the reference view.
    preset
        ``"fast"``, ``"default"`` or ``"quality"`` (:data:`PRESETS`); every keyword left at None takes the
        preset's value.
    sources, num_sources
        Source views; default the ``num_sources`` best cameras by a score of overlap and triangulation
        angle, spread around the reference (:func:`select_sources`; ``None``: every useful view, at most
        :data:`MAX_AUTO_SOURCES`).
    depth_range, bbox
        ``(near, far)`` in the units of the cameras' ``t``; default from the camera set's 3D points, else
        from the world box ``bbox`` (:func:`resolve_depth_range`).
    planes, plane_step, spacing
        Number of sweep planes; default enough planes that one plane step moves the reference's frustum by
        at most ``plane_step`` pixels in every source (between :data:`MIN_PLANES` and :data:`MAX_PLANES`).
        ``spacing``: ``"inverse"`` (uniform in inverse depth = in disparity) or ``"linear"``.
    cost, window, aggregate, k, min_views, normals
        See :func:`stereo.costs.sweep.sweep_volume`.
    optimizer, paths, p1, p2, tv_lambda
        ``"wta"``, ``"sgm"`` (:func:`stereo.optimize.sgm` with ``paths`` and penalties, P2 adapted to the
        reference image's gradient; both None: :data:`SWEEP_COST_PENALTIES` of the cost, else :data:`SWEEP_PENALTIES`) or ``"tv"`` (DTAM's Huber-TV
        energy, :func:`stereo.optimize.tv`, with data weight ``tv_lambda``).
    subpixel, subpixel_costs
        Fit the costs around the winner (parabola for SSD/ZNCC, equiangular for AD/SAD/census/AD-census) and
        interpolate the depth in inverse depth (the TV optimiser refines its labels itself). With SGM the
        fit is over SGM's path sums, or with ``subpixel_costs`` over the matching costs around SGM's
        winner (the path sums' P1 steps pull the vertex towards the plane: on the rendered five-view scene
        the mean error of the pixels within 1 px is 0.065 px against 0.084 with ZNCC; on Tsukuba ZNCC
        scores 3.18 against 3.00, AD-census 2.65 against 2.96 with 8 paths; off in ``fast``, whose planes
        1 px apart it left worse on Tsukuba, 5.38 against 4.00); None = the preset's.
    min_confidence
        Invalidate pixels whose peak-ratio confidence is below this (0 = keep all).
    min_texture
        Invalidate the pixels of large black regions of the reference (:func:`texture_gate` with this
        flatness threshold in grey levels; an unlit background); 0 = keep all; None = the preset's (2).
    drop_ends
        Invalidate pixels won by the first or last plane (the surface is probably outside the range).
    median, weighted_median
        Post-filters of the inverse depth: a ``median`` x ``median`` median (0 = off) and a weighted median
        guided by the reference image (:func:`stereo.refine.weighted_median`).
    scale
        Resize the images (and cameras) by this factor first (e.g. 0.5 for a quick run); the depth map and
        ``result.camera`` are then at that size.
    progress
        ``progress(done, total, label)``: planes swept so far of all (0 first, ``total`` last).

    Returns
    -------
    SweepResult
        ``depth`` (H, W) float32 (NaN = invalid), ``confidence``, ``labels``, the planes and the cameras;
        ``options`` the settings used (preset resolved) and ``timings`` seconds per stage.

    Examples
    --------
    >>> from stereo.geometry.synthetic import make_scene
    >>> scene = make_scene(views=3, width=64, height=48)
    >>> near, far = 0.9 * float(np.nanmin(scene.depths[scene.ref])), 1.1 * float(np.nanmax(scene.depths[scene.ref]))
    >>> res = sweep(scene.images, scene.cameras, scene.ref, depth_range=(near, far), planes=32)
    >>> res.depth.shape, res.depth.dtype
    ((48, 64), dtype('float32'))
    >>> bool(np.isfinite(res.depth).mean() > 0.8)
    True
    """
    t0 = time.perf_counter()
    cams, views = load_views(images, cameras, scale=scale)
    knobs = {n: v for n, v in locals().items() if n in _SWEEP_KNOBS}
    res = _sweep_view(cams, views, ref, t0=t0, **knobs)
    res.options["scale"] = float(scale)
    return res


def _sweep_view(cams, views, ref, *, t0, preset, sources, num_sources, depth_range, bbox, planes, plane_step,
                spacing, cost, window, aggregate, k, min_views, normals, optimizer, paths, p1, p2, tv_lambda,
                subpixel, subpixel_costs, min_confidence, min_texture, drop_ends, median, weighted_median,
                progress) -> SweepResult:
    """:func:`sweep` of one view of loaded views (``cams``, ``views`` from :func:`load_views`)."""
    from ..costs.sweep import SWEEP_COSTS, sweep_max_cost, sweep_volume
    from ..geometry.homography import depth_planes
    from ..optimize import wta_confidence

    opts = _resolve_preset(preset, dict(cost=cost, window=window, aggregate=aggregate, optimizer=optimizer,
                                        paths=paths, plane_step=plane_step, min_texture=min_texture,
                                        median=median, weighted_median=weighted_median, tv_lambda=tv_lambda,
                                        subpixel_costs=subpixel_costs))
    cost, window, aggregate = opts["cost"], opts["window"], opts["aggregate"]
    if not isinstance(ref, str) or ref not in cams:
        raise InputError(f"reference view {ref!r} is not in the camera set ({len(cams)} views, e.g. "
                         f"{', '.join(list(cams)[:3])})")
    opt = check_choice(opts["optimizer"], "optimizer", SWEEP_OPTIMIZERS)
    cost_info = check_choice(cost, "cost", SWEEP_COSTS)
    min_confidence = check_float(min_confidence, "min_confidence", minimum=0.0, maximum=1.0)
    min_tex = check_float(opts["min_texture"], "min_texture", minimum=0.0)
    med = check_int(opts["median"], "median", minimum=0)
    if med not in (0, 1, 3, 5):
        raise InputError(f"median must be 0 (off), 3 or 5, got {med}")
    rcam = cams[ref]
    near, far = resolve_depth_range(rcam, depth_range=depth_range, bbox=bbox)
    if sources is None:
        src = select_sources(cams, ref, num_sources, depth_range=(near, far))
        if not src:
            raise InputError(f"no source view for {ref!r}: no other camera sees the scene in front of it (its depth "
                             f"range {near:.4g} ... {far:.4g}); check the cameras or name sources explicitly")
    else:
        src = [str(s) for s in sources]
        if not src:
            raise InputError("sources must name at least one view, got none")
        for s in src:
            if s not in cams:
                raise InputError(f"source view {s!r} is not in the camera set")
            if s == ref:
                raise InputError(f"source view {s!r} is the reference view")
        if len(set(src)) != len(src):
            raise InputError(f"sources must be distinct, got {src}")
    if opt == "patchmatch":
        return _patchmatch_view(cams, views, ref, src, near, far, t0=t0, opts=opts, preset=preset,
                                min_tex=min_tex, med=med, progress=progress)
    step = None
    if planes is None:
        step = check_float(opts["plane_step"], "plane_step", minimum=0.0, strict_min=True)
        planes = _plane_count(cams, ref, src, near, far, step)
    planes = check_int(planes, "planes", minimum=2, maximum=65535)
    depths = depth_planes(near, far, planes, spacing=spacing)
    ref_img = views.get(ref)
    src_imgs = [views.get(s) for s in src]
    t1 = time.perf_counter()
    with trusted():  # the images were checked on loading (views.get); the inner wrappers skip it
        shape = (rcam.height, rcam.width, planes)
        # buffers of the last view of this size (stereo._arena): the views of a set do not fault in fresh pages
        vol, cnt = sweep_volume(ref_img, src_imgs, rcam, [cams[s] for s in src], depths, cost=cost, window=window,
                                aggregate=aggregate, k=k, min_views=min_views, normals=normals, progress=progress,
                                out=(_arena.take(_VOLUME_KEY, shape, np.float32), _arena.take(_COUNT_KEY, shape, np.uint8)))
        _arena.give(_COUNT_KEY, cnt)
        del cnt
        t2 = time.perf_counter()
        maxcost = sweep_max_cost(cost, 1 if cost.lower() == "ad" else window)
        gray = as_gray(ref_img)
        frac = None
        if opt == "sgm":
            from ..optimize import sgm

            if p1 is None and p2 is None:
                p1, p2 = SWEEP_COST_PENALTIES.get(cost.lower(), SWEEP_PENALTIES)
            agg = sgm(vol, paths=int(opts["paths"]), p1=p1, p2=p2, guide=gray,
                      out=_arena.take(_SGM_KEY, shape, np.uint16))
            p1, p2 = (None if p is None else int(p) for p in (p1, p2))
        elif opt == "tv":
            from ..optimize import tv

            frac = tv(vol, ref_img, lam=float(opts["tv_lambda"])).labels.astype(np.float64)
            agg = vol
        else:
            agg = vol
        labels, conf = wta_confidence(agg)
        if frac is not None:
            labels = np.clip(np.rint(frac), 0, planes - 1).astype(np.int32)
        t3 = time.perf_counter()
        H, W = labels.shape
        rr, cc = np.indices((H, W))
        unseen = vol[rr, cc, labels] >= np.float32(maxcost)
        bad = unseen | (conf < min_confidence)
        if drop_ends:
            bad |= (labels == 0) | (labels == planes - 1)
        gate = None
        if min_tex > 0:
            gate = texture_gate(gray, window, min_tex)
            bad |= gate
        if frac is None:
            if subpixel:
                from ..refine import subpixel as fit  # the function (importing the module would shadow it)

                frac = fit(vol if opts["subpixel_costs"] else agg, labels,
                           method=cost_info.subpixel).astype(np.float64)
            else:
                frac = labels.astype(np.float64)
        if agg is not vol:
            _arena.give(_SGM_KEY, agg)
        _arena.give(_VOLUME_KEY, vol)
        del agg, vol
        frac[bad] = np.nan
        depth = _labels_to_depth(frac, depths)
        depth = _postfilter(depth, ref_img, gate, med, bool(opts["weighted_median"]))
        ok = np.isfinite(depth)
        labels = np.where(ok, labels, -1).astype(np.int32)
        conf = np.where(ok, conf, 0.0).astype(np.float32)
    t4 = time.perf_counter()
    angles = {sc.name: round(sc.angle, 2) for sc in source_scores(cams, ref, depth_range=(near, far)) if sc.name in src}
    options = dict(preset=preset, sources=list(src), source_angles=angles, depth_range=(float(near), float(far)),
                   planes=planes,
                   plane_step=step,
                   spacing=spacing, cost=cost.lower(), window=int(window), aggregate=aggregate, k=k,
                   min_views=min_views, normals=None if not normals else [tuple(map(float, n)) for n in normals],
                   optimizer=opt, paths=int(opts["paths"]) if opt == "sgm" else None,
                   p1=p1 if opt == "sgm" else None, p2=p2 if opt == "sgm" else None,
                   tv_lambda=float(opts["tv_lambda"]) if opt == "tv" else None, subpixel=bool(subpixel),
                   subpixel_costs=bool(opts["subpixel_costs"]) if opt == "sgm" else None,
                   min_confidence=min_confidence, min_texture=min_tex, drop_ends=bool(drop_ends), median=med,
                   weighted_median=bool(opts["weighted_median"]))
    return SweepResult(depth=depth, confidence=conf, depths=depths, camera=rcam, name=ref, sources=src,
                       labels=labels, image=ref_img, options=options,
                       timings={"load": t1 - t0, "volume": t2 - t1, "optimize": t3 - t2, "refine": t4 - t3,
                                "total": t4 - t0})


def _postfilter(depth, ref_img, gate, med, weighted):
    """Median / weighted median of the inverse depth (NaN = invalid), the gated pixels kept invalid."""
    if med > 1 or weighted:
        from .. import refine

        with np.errstate(divide="ignore", invalid="ignore"):
            inv = (1.0 / depth).astype(np.float32)
        if med > 1:
            inv = refine.median_filter(inv, size=med)
        if weighted:
            inv = refine.weighted_median(inv, ref_img)
        if gate is not None:
            inv[gate] = np.nan
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = (1.0 / inv).astype(np.float32)
        depth[~(depth > 0)] = np.nan
    return depth


def _patchmatch_view(cams, views, ref, src, near, far, *, t0, opts, preset, min_tex, med, progress) -> SweepResult:
    """One view by the posed-views front end of the plane engine (:func:`stereo.planes.patchmatch_views`)."""
    from ..planes.views import patchmatch_views

    rcam = cams[ref]
    ref_img = views.get(ref)
    src_imgs = [views.get(s) for s in src]
    t1 = time.perf_counter()
    with trusted():
        pm = patchmatch_views(ref_img, src_imgs, rcam, [cams[s] for s in src], depth_range=(near, far),
                              progress=progress)
    t2 = time.perf_counter()
    depth = pm.depth.copy()
    bad = ~(pm.costs < np.float32(pm.worst))  # no source view sees the window
    gate = None
    if min_tex > 0:
        gate = texture_gate(as_gray(ref_img), int(opts["window"]), min_tex)
        bad |= gate
    depth[bad] = np.nan
    depth = _postfilter(depth, ref_img, gate, med, bool(opts["weighted_median"]))
    ok = np.isfinite(depth)
    conf = np.where(ok, np.clip(1.0 - pm.costs / np.float32(pm.worst), 0.0, 1.0), 0.0).astype(np.float32)
    t3 = time.perf_counter()
    angles = {sc.name: round(sc.angle, 2) for sc in source_scores(cams, ref, depth_range=(near, far)) if sc.name in src}
    options = dict(preset=preset, sources=list(src), source_angles=angles, depth_range=(float(near), float(far)),
                   optimizer="patchmatch", patchmatch=pm.options, min_texture=min_tex, median=med,
                   weighted_median=bool(opts["weighted_median"]))
    return SweepResult(depth=depth, confidence=conf, depths=np.array([near, far]), camera=rcam, name=ref,
                       sources=list(src), labels=np.where(ok, 0, -1).astype(np.int32), image=ref_img,
                       options=options, normals=pm.normals,
                       timings={"load": t1 - t0, "volume": 0.0, "optimize": t2 - t1, "refine": t3 - t2,
                                "total": t3 - t0})


def sweep_all(images, cameras, *, refs: Sequence[str] | None = None,
              on_result: Callable[[SweepResult], None] | None = None, keep: bool = True,
              geometric: bool = False, progress: Callable[[int, int, str], None] | None = None,
              **kwargs) -> dict[str, SweepResult]:
    """:func:`sweep` of every view (or of ``refs``), each against its own nearest sources.

    Parameters
    ----------
    images, cameras
        As for :func:`sweep` (the images are loaded once and dropped after each view).
    refs : sequence of str, optional
        The views to compute (default: every camera), checked before any work.
    on_result : callable, optional
        Called with each :class:`SweepResult` as it is finished (e.g. to write it).
    keep : bool
        Keep the results in the returned dict; False hands them only to ``on_result`` (memory stays that
        of one view).
    geometric : bool
        A second pass of geometric consistency: once every view has its depth map, each view keeps only
        the pixels that at least one of its source views' depth maps confirms (:func:`geometric_filter`;
        the forward-backward test of COLMAP's ``geom_consistency``, applied as a filter). The results are
        then handed to ``on_result`` after all views are computed (memory: every depth map).
    progress : callable, optional
        ``progress(done, total, label)``: views finished so far of all, label = the view being computed.
    **kwargs
        Any keyword of :func:`sweep` except ``sources`` (each view picks its own) and ``progress``.

    Returns
    -------
    dict
        View name -> :class:`SweepResult` in the order computed (empty when ``keep`` is false).
    """
    if kwargs.get("sources") is not None:
        raise InputError("sweep_all chooses the sources of each view; do not pass sources")
    kwargs.pop("sources", None)
    unknown = sorted(set(kwargs) - set(_SWEEP_KNOBS) - {"scale"})
    if unknown:
        raise InputError(f"sweep_all got unknown keyword(s) {', '.join(unknown)}; valid: "
                         f"{', '.join(sorted(set(_SWEEP_KNOBS) | {'scale'}))}")
    scale = kwargs.pop("scale", 1.0)
    settings = dict(_SWEEP_KNOBS, **kwargs)
    cams, views = load_views(images, cameras, scale=scale)
    names = list(cams) if refs is None else [str(r) for r in refs]
    for r in names:
        if r not in cams:
            raise InputError(f"reference view {r!r} is not in the camera set")
    out: dict[str, SweepResult] = {}
    for i, r in enumerate(names):
        if progress is not None:
            progress(i, len(names), r)
        res = _sweep_view(cams, views, r, t0=time.perf_counter(), **settings)
        res.options["scale"] = float(scale)
        views.drop(set())
        if keep or geometric:
            out[r] = res
        if on_result is not None and not geometric:
            on_result(res)
    if geometric:
        t0 = time.perf_counter()
        masks = {r: geometric_filter(out, r) for r in out}
        for r, res in out.items():
            keep_px = masks[r]
            res.depth = np.where(keep_px, res.depth, np.float32(np.nan)).astype(np.float32)
            res.labels = np.where(keep_px, res.labels, -1).astype(np.int32)
            res.confidence = np.where(keep_px, res.confidence, 0.0).astype(np.float32)
            res.options["geometric"] = True
            res.timings["geometric"] = (time.perf_counter() - t0) / max(1, len(out))
            if on_result is not None:
                on_result(res)
        if not keep:
            out = {}
    if progress is not None:
        progress(len(names), len(names), "done")
    return out


def geometric_filter(results: Mapping[str, SweepResult], name: str, *, max_reproj_error: float = 1.0,
                     max_depth_error: float = 0.01, min_agree: int = 1) -> np.ndarray:
    """Pixels of view ``name`` whose depth the depth maps of its source views confirm.

    For each valid pixel ``p`` (depth ``z``, world point ``X``) and each source ``s`` of ``name`` that has a
    result: the pixel ``q`` of ``s`` nearest the projection of ``X``; ``q`` back-projected with the depth of
    ``s`` must land within ``max_reproj_error`` pixels of ``p`` in view ``name`` and within
    ``max_depth_error`` (relative) of ``z`` (the forward-backward test of COLMAP's geometric consistency,
    Schönberger et al. 2016).

    Parameters
    ----------
    results
        Mapping view name -> :class:`SweepResult` (same scale).
    name
        The view to filter.
    max_reproj_error, max_depth_error, min_agree
        Pixels, relative depth, and the number of source views that must agree.

    Returns
    -------
    bool ``(H, W)``: True = confirmed (invalid pixels are False).
    """
    res = results[name]
    cam = res.camera
    d = res.depth
    H, W = d.shape
    valid = np.isfinite(d)
    X = cam.backproject(np.where(valid, d, 1.0)).reshape(-1, 3)
    vv, uu = np.indices((H, W))
    agree = np.zeros(H * W, np.int32)
    for s in res.sources:
        if s not in results or s == name:
            continue
        o = results[s]
        oc = o.camera
        uv, z = oc.project(X)
        with np.errstate(invalid="ignore"):
            ok = valid.ravel() & (z > 0) & np.isfinite(uv).all(axis=1)
        qu = np.rint(np.where(ok, uv[:, 0], -1)).astype(np.int64)
        qv = np.rint(np.where(ok, uv[:, 1], -1)).astype(np.int64)
        ok &= (qu >= 0) & (qu < oc.width) & (qv >= 0) & (qv < oc.height)
        zq = np.full(H * W, np.nan)
        zq[ok] = o.depth[qv[ok], qu[ok]]
        ok &= np.isfinite(zq)
        if not ok.any():
            continue
        idx = np.nonzero(ok)[0]
        rays = np.stack([qu[idx], qv[idx], np.ones(len(idx))], 1) @ np.linalg.inv(oc.K).T
        Y = ((rays * zq[idx, None]) - oc.t) @ oc.R
        back, zb = cam.project(Y)
        err = np.hypot(back[:, 0] - uu.ravel()[idx], back[:, 1] - vv.ravel()[idx])
        zr = d.ravel()[idx]
        good = (zb > 0) & (err <= max_reproj_error) & (np.abs(zb - zr) <= max_depth_error * zr)
        agree[idx[good]] += 1
    return (agree >= int(min_agree)).reshape(H, W) & valid


#: the keywords of one view's sweep (sweep's keyword-only parameters but scale) with their defaults
_SWEEP_KNOBS = {n: p.default for n, p in inspect.signature(sweep).parameters.items()
                if p.kind is inspect.Parameter.KEYWORD_ONLY and n not in ("scale", "progress", "sources")}
_SWEEP_KNOBS.update(progress=None, sources=None)
