"""``sweep()``: depth map of a reference view from posed images by plane sweeping (Collins 1996).

images + cameras -> source views (nearest cameras with a sufficient baseline) -> depth range and planes
(uniform in inverse depth) -> :func:`stereo.costs.sweep.sweep_volume` -> WTA or SGM -> sub-pixel fit in
inverse depth -> invalidation (too few views, low confidence, swept range ends) -> depth map.

Depth is the reference camera's z in the units of the cameras' translation; NaN marks invalid pixels.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from .._validate import as_gray, as_image, check_choice, check_float, check_int
from ..errors import FormatError, InputError
from ..geometry.camera import Camera

__all__ = ["sweep", "sweep_all", "SweepResult", "select_sources", "resolve_depth_range", "load_views",
           "bbox_depth_range"]

_OPTIMIZERS = {"wta": "wta", "sgm": "sgm"}

#: SGM penalties for sweep volumes (float costs that sgm quantises to the full 8-bit range, R = 255):
#: P1 = 0.2 R, P2 = 1.5 R. Smoother than the pair default (0.4 R, 1.2 R): on Tsukuba's five views (bad-1
#: nonocc, zncc best-k) 3.99 % against 4.81 % with the pair default.
SWEEP_PENALTIES = (51, 382)
_SUBPIXEL = {"ad": "equiangular", "sad": "equiangular", "census": "equiangular", "ssd": "parabola",
             "zncc": "parabola"}
_IMAGE_EXT = (".png", ".jpg", ".jpeg", ".ppm", ".pgm", ".pnm", ".tif", ".tiff", ".bmp")


@dataclass
class SweepResult:
    """Result of :func:`sweep`.

    ``depth``: float32 ``(H, W)`` reference-camera depth, NaN = invalid. ``confidence``: float32 ``(H, W)``
    peak ratio in [0, 1] (:func:`stereo.costs.sweep.sweep_confidence`; 0 where invalid). ``depths``: the
    plane depths swept. ``camera``: the reference camera. ``labels``: int32 winning plane per pixel
    (-1 = invalid). ``timings``: seconds per stage.
    """

    depth: np.ndarray
    confidence: np.ndarray
    depths: np.ndarray
    camera: Camera
    name: str
    sources: list[str]
    labels: np.ndarray
    image: np.ndarray | None = field(default=None, repr=False)
    timings: dict[str, float] = field(default_factory=dict)

    def points(self) -> tuple[np.ndarray, np.ndarray | None]:
        """World points ``(N, 3)`` of the valid pixels and their colours ``(N, 3)`` uint8 (or None)."""
        X = self.camera.backproject(self.depth)
        ok = np.isfinite(self.depth)
        cols = None
        if self.image is not None:
            img = self.image if self.image.ndim == 3 else np.repeat(self.image[..., None], 3, axis=2)
            cols = np.clip(np.rint(img[ok]), 0, 255).astype(np.uint8)
        return X[ok], cols

    def disparity(self, focal: float, baseline: float) -> np.ndarray:
        """Disparity-equivalent ``focal * baseline / depth`` (NaN where invalid)."""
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


def _find_image(folder: Path, name: str) -> Path | None:
    from ..io import resolve_in_folder

    return resolve_in_folder(folder, name, "image name", exts=_IMAGE_EXT)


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
            self.files = {}
            for name in cameras:
                p = _find_image(folder, name)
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
    """Check images against cameras (both ways); returns the (scaled) cameras and a lazy image accessor.

    ``scale`` resizes every image (``cv2.INTER_AREA`` when shrinking) and its camera (``Camera.scaled``).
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
    """Depth range of an axis-aligned world box ``((x0, y0, z0), (x1, y1, z1))`` seen from ``camera``.

    The depths of its 8 corners, widened by ``margin`` (relative); the near end is kept in front of the camera.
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
    """The depth range: ``depth_range`` if given, else the camera's ``extra["depth_range"]`` (COLMAP / VGG
    3D points seen by the view, or the JSON file), else the range of ``bbox``."""
    if depth_range is not None:
        return _check_range(depth_range)
    if camera.extra and camera.extra.get("depth_range") is not None:
        return _check_range(camera.extra["depth_range"])
    if bbox is not None:
        return bbox_depth_range(camera, bbox)
    raise InputError(f"no depth range for view {camera.name!r}: pass depth_range=(near, far) (--depth-range), "
                     f"a bounding box (--bbox), or a camera set with 3D points (COLMAP points3D.txt)")


# ------------------------------------------------------------------------------------- source views

def select_sources(cameras: Mapping[str, Camera], ref: str, count: int, *, depth: float | None = None,
                   min_angle: float = 1.0, max_angle: float = 45.0) -> list[str]:
    """The ``count`` cameras nearest to ``ref`` (centre distance) with a sufficient baseline.

    With ``depth`` (a typical scene depth of the reference), a candidate must see the scene point on the
    reference's principal ray at that depth, in front of it and inside its image, under a triangulation
    angle between ``min_angle`` and ``max_angle`` degrees. Without ``depth`` only coincident centres are
    excluded.
    """
    rc = cameras[ref]
    C0 = rc.center
    cand = []
    if depth is not None:
        ray = np.linalg.inv(rc.K) @ np.array([rc.K[0, 2], rc.K[1, 2], 1.0])
        X = rc.R.T @ (ray * depth - rc.t)
    for name, cam in cameras.items():
        if name == ref:
            continue
        dist = float(np.linalg.norm(cam.center - C0))
        if dist < 1e-9:
            continue
        if depth is not None:
            uv, z = cam.project(X[None])
            u, v = uv[0]
            if not (z[0] > 0 and -0.5 <= u <= cam.width - 0.5 and -0.5 <= v <= cam.height - 0.5):
                continue
            a = X - C0
            b = X - cam.center
            ang = math.degrees(math.acos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)))
            if ang < min_angle or ang > max_angle:
                continue
        cand.append((dist, name))
    cand.sort()
    return [n for _, n in cand[:count]]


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


def sweep(images, cameras, ref: str, *, sources: Sequence[str] | None = None, num_sources: int = 4,
          depth_range=None, bbox=None, planes: int = 128, spacing: str = "inverse", cost: str = "zncc",
          window: int = 5, aggregate: str = "sum", k: int | None = None, min_views: int = 1,
          normals: Sequence | None = None, optimizer: str = "wta", paths: int = 8, p1: int | None = None,
          p2: int | None = None, subpixel: bool = True, min_confidence: float = 0.0, min_texture: float = 0.0,
          drop_ends: bool = True, scale: float = 1.0, progress: Callable[[int], None] | None = None,
          _views=None) -> SweepResult:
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
    sources, num_sources
        Source views; default the ``num_sources`` nearest cameras with a triangulation angle of 1 ... 45
        degrees at mid-range depth (:func:`select_sources`).
    depth_range, bbox
        ``(near, far)`` in the units of the cameras' ``t``; default from the camera set's 3D points, else
        from the world box ``bbox`` (:func:`resolve_depth_range`).
    planes, spacing
        Number of sweep planes, ``"inverse"`` (uniform in inverse depth = in disparity) or ``"linear"``.
    cost, window, aggregate, k, min_views, normals
        See :func:`stereo.costs.sweep.sweep_volume`.
    optimizer, paths, p1, p2
        ``"wta"`` or ``"sgm"`` (:func:`stereo.optimize.sgm` with ``paths`` and penalties, P2 adapted to
        the reference image's gradient; both None: :data:`SWEEP_PENALTIES`).
    subpixel
        Fit the costs around the winner (parabola for SSD/ZNCC, equiangular for AD/SAD/census) and
        interpolate the depth in inverse depth.
    min_confidence
        Invalidate pixels whose peak-ratio confidence is below this (0 = keep all).
    min_texture
        Invalidate pixels whose reference window (``window`` x ``window``) has an intensity standard
        deviation below this many grey levels (e.g. a black background; 0 = keep all).
    drop_ends
        Invalidate pixels won by the first or last plane (the surface is probably outside the range).
    scale
        Resize the images (and cameras) by this factor first (e.g. 0.5 for a quick run); the depth map and
        ``result.camera`` are then at that size.
    progress
        Called with the number of planes finished (increments).
    """
    t0 = time.perf_counter()
    from ..costs.sweep import sweep_confidence, sweep_max_cost, sweep_volume
    from ..geometry.homography import depth_planes

    if _views is None:
        cams, views = load_views(images, cameras, scale=scale)
    else:
        cams, views = _views
    if not isinstance(ref, str) or ref not in cams:
        raise InputError(f"reference view {ref!r} is not in the camera set ({len(cams)} views, e.g. "
                         f"{', '.join(list(cams)[:3])})")
    opt = check_choice(optimizer, "optimizer", _OPTIMIZERS)
    from ..costs.sweep import SWEEP_COSTS

    check_choice(cost, "cost", SWEEP_COSTS)
    planes = check_int(planes, "planes", minimum=2, maximum=65535)
    min_confidence = check_float(min_confidence, "min_confidence", minimum=0.0, maximum=1.0)
    min_texture = check_float(min_texture, "min_texture", minimum=0.0)
    rcam = cams[ref]
    near, far = resolve_depth_range(rcam, depth_range=depth_range, bbox=bbox)
    if sources is None:
        num_sources = check_int(num_sources, "num_sources", minimum=1)
        src = select_sources(cams, ref, num_sources, depth=2.0 / (1.0 / near + 1.0 / far))
        if not src:
            raise InputError(f"no source view for {ref!r}: no other camera sees its principal ray at mid-range "
                             f"depth with a triangulation angle of 1 to 45 degrees; name sources explicitly")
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
    depths = depth_planes(near, far, planes, spacing=spacing)
    ref_img = views.get(ref)
    src_imgs = [views.get(s) for s in src]
    t1 = time.perf_counter()
    vol, cnt = sweep_volume(ref_img, src_imgs, rcam, [cams[s] for s in src], depths, cost=cost, window=window,
                            aggregate=aggregate, k=k, min_views=min_views, normals=normals, progress=progress)
    t2 = time.perf_counter()
    maxcost = sweep_max_cost(cost, 1 if cost.lower() == "ad" else window)
    if opt == "sgm":
        from ..optimize import sgm

        if p1 is None and p2 is None:
            p1, p2 = SWEEP_PENALTIES
        agg = sgm(vol, paths=paths, p1=p1, p2=p2, guide=as_gray(ref_img))
    else:
        agg = vol
    labels, conf = sweep_confidence(agg)
    t3 = time.perf_counter()
    H, W = labels.shape
    rr, cc = np.indices((H, W))
    unseen = vol[rr, cc, labels] >= np.float32(maxcost)
    bad = unseen | (conf < min_confidence)
    if drop_ends:
        bad |= (labels == 0) | (labels == planes - 1)
    if min_texture > 0:
        bad |= _local_std(as_gray(ref_img), max(3, int(window))) < min_texture
    if subpixel:
        from ..refine.subpixel import subpixel as fit

        frac = fit(agg, labels, method=_SUBPIXEL[cost.lower()]).astype(np.float64)
    else:
        frac = labels.astype(np.float64)
    frac[bad] = np.nan
    depth = _labels_to_depth(frac, depths)
    labels = np.where(bad, -1, labels).astype(np.int32)
    conf = np.where(bad, 0.0, conf).astype(np.float32)
    t4 = time.perf_counter()
    return SweepResult(depth=depth, confidence=conf, depths=depths, camera=rcam, name=ref, sources=src,
                       labels=labels, image=ref_img,
                       timings={"load": t1 - t0, "volume": t2 - t1, "optimize": t3 - t2, "refine": t4 - t3})


def sweep_all(images, cameras, *, refs: Sequence[str] | None = None,
              on_result: Callable[[SweepResult], None] | None = None, **kwargs) -> dict[str, SweepResult]:
    """:func:`sweep` of every view (or of ``refs``), each against its own nearest sources.

    ``on_result`` is called with each result as it is finished (e.g. to write it and free memory; the
    returned dict then still holds every result). Other keywords go to :func:`sweep`; ``sources`` is not
    allowed (each view picks its own).
    """
    if "sources" in kwargs and kwargs["sources"] is not None:
        raise InputError("sweep_all chooses the sources of each view; do not pass sources")
    kwargs.pop("sources", None)
    cams, views = load_views(images, cameras, scale=kwargs.pop("scale", 1.0))
    names = list(cams) if refs is None else [str(r) for r in refs]
    for r in names:
        if r not in cams:
            raise InputError(f"reference view {r!r} is not in the camera set")
    out: dict[str, SweepResult] = {}
    for r in names:
        res = sweep(None, None, r, _views=(cams, views), **kwargs)
        views.drop(set())
        out[r] = res
        if on_result is not None:
            on_result(res)
    return out
