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

from .._validate import as_gray, as_image, check_choice, check_float, check_int, trusted
from ..errors import FormatError, InputError
from ..geometry.camera import Camera

__all__ = ["sweep", "sweep_all", "SweepResult", "SWEEP_OPTIMIZERS", "select_sources", "resolve_depth_range", "load_views",
           "bbox_depth_range"]

#: optimiser name -> itself (the one table of the choices; the CLI's --optimizer)
SWEEP_OPTIMIZERS = {"wta": "wta", "sgm": "sgm"}

#: SGM penalties for sweep volumes (float costs that sgm quantises to the full 8-bit range, R = 255):
#: P1 = 0.2 R, P2 = 1.5 R. Smoother than the pair default (0.4 R, 1.2 R): on Tsukuba's five views (bad-1
#: nonocc, zncc best-k) 3.99 % against 4.81 % with the pair default.
SWEEP_PENALTIES = (51, 382)


@dataclass
class SweepResult:
    """Result of :func:`sweep`.

    ``depth``: float32 ``(H, W)`` reference-camera depth, NaN = invalid. ``confidence``: float32 ``(H, W)``
    peak ratio in [0, 1] (:func:`stereo.optimize.wta_confidence`; 0 where invalid). ``depths``: the
    plane depths swept. ``camera``: the reference camera. ``labels``: int32 winning plane per pixel
    (-1 = invalid). ``options``: the settings used (depth range, sources, penalties resolved). ``timings``:
    seconds per stage (``load``, ``volume``, ``optimize``, ``refine``) and ``total``.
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

def select_sources(cameras: Mapping[str, Camera], ref: str, count: int, *, depth: float | None = None,
                   min_angle: float = 1.0, max_angle: float = 45.0) -> list[str]:
    """The ``count`` cameras nearest to ``ref`` (centre distance) with a sufficient baseline.

    Parameters
    ----------
    cameras : mapping name -> Camera
        The camera set.
    ref : str
        Name of the reference view.
    count : int
        Number of sources wanted.
    depth : float, optional
        A typical scene depth of the reference: a candidate must then see the point on the reference's
        principal ray at that depth, in front of it and inside its image, under a triangulation angle between
        ``min_angle`` and ``max_angle``. Without it only coincident centres are excluded.
    min_angle, max_angle : float, default 1, 45
        Triangulation angle bounds in degrees (with ``depth``).

    Returns
    -------
    list of str
        At most ``count`` names, nearest first.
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
          drop_ends: bool = True, scale: float = 1.0,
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
        ``progress(done, total, label)``: planes swept so far of all (0 first, ``total`` last).

    Returns
    -------
    SweepResult
        ``depth`` (H, W) float32 (NaN = invalid), ``confidence``, ``labels``, the planes and the cameras;
        ``options`` the settings used and ``timings`` seconds per stage.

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
    res = _sweep_view(cams, views, ref, t0=t0, sources=sources, num_sources=num_sources, depth_range=depth_range, bbox=bbox, planes=planes, spacing=spacing, cost=cost, window=window, aggregate=aggregate, k=k, min_views=min_views, normals=normals, optimizer=optimizer, paths=paths, p1=p1, p2=p2, subpixel=subpixel, min_confidence=min_confidence, min_texture=min_texture, drop_ends=drop_ends, progress=progress)
    res.options["scale"] = float(scale)
    return res


def _sweep_view(cams, views, ref, *, t0, sources, num_sources, depth_range, bbox, planes, spacing, cost, window,
                aggregate, k, min_views, normals, optimizer, paths, p1, p2, subpixel, min_confidence, min_texture,
                drop_ends, progress) -> SweepResult:
    """:func:`sweep` of one view of loaded views (``cams``, ``views`` from :func:`load_views`)."""
    from ..costs.sweep import sweep_max_cost, sweep_volume
    from ..optimize import wta_confidence
    from ..geometry.homography import depth_planes

    if not isinstance(ref, str) or ref not in cams:
        raise InputError(f"reference view {ref!r} is not in the camera set ({len(cams)} views, e.g. "
                         f"{', '.join(list(cams)[:3])})")
    opt = check_choice(optimizer, "optimizer", SWEEP_OPTIMIZERS)
    from ..costs.sweep import SWEEP_COSTS

    cost_info = check_choice(cost, "cost", SWEEP_COSTS)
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
    with trusted():  # the images were checked on loading (views.get); the inner wrappers skip it
        vol, cnt = sweep_volume(ref_img, src_imgs, rcam, [cams[s] for s in src], depths, cost=cost, window=window,
                                aggregate=aggregate, k=k, min_views=min_views, normals=normals, progress=progress)
        t2 = time.perf_counter()
        maxcost = sweep_max_cost(cost, 1 if cost.lower() == "ad" else window)
        if opt == "sgm":
            from ..optimize import sgm

            if p1 is None and p2 is None:
                p1, p2 = SWEEP_PENALTIES
            agg = sgm(vol, paths=paths, p1=p1, p2=p2, guide=as_gray(ref_img))
            p1, p2 = (None if p is None else int(p) for p in (p1, p2))
        else:
            agg = vol
        labels, conf = wta_confidence(agg)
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

            frac = fit(agg, labels, method=cost_info.subpixel).astype(np.float64)
        else:
            frac = labels.astype(np.float64)
        frac[bad] = np.nan
        depth = _labels_to_depth(frac, depths)
        labels = np.where(bad, -1, labels).astype(np.int32)
        conf = np.where(bad, 0.0, conf).astype(np.float32)
    t4 = time.perf_counter()
    options = dict(sources=list(src), depth_range=(float(near), float(far)), planes=planes, spacing=spacing,
                   cost=cost.lower(), window=int(window), aggregate=aggregate, k=k, min_views=min_views,
                   normals=None if not normals else [tuple(map(float, n)) for n in normals], optimizer=opt,
                   paths=paths if opt == "sgm" else None, p1=p1 if opt == "sgm" else None,
                   p2=p2 if opt == "sgm" else None, subpixel=bool(subpixel), min_confidence=min_confidence,
                   min_texture=min_texture, drop_ends=bool(drop_ends))
    return SweepResult(depth=depth, confidence=conf, depths=depths, camera=rcam, name=ref, sources=src,
                       labels=labels, image=ref_img, options=options,
                       timings={"load": t1 - t0, "volume": t2 - t1, "optimize": t3 - t2, "refine": t4 - t3,
                                "total": t4 - t0})


def sweep_all(images, cameras, *, refs: Sequence[str] | None = None,
              on_result: Callable[[SweepResult], None] | None = None, keep: bool = True,
              progress: Callable[[int, int, str], None] | None = None, **kwargs) -> dict[str, SweepResult]:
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
        if keep:
            out[r] = res
        if on_result is not None:
            on_result(res)
    if progress is not None:
        progress(len(names), len(names), "done")
    return out


#: the keywords of one view's sweep (sweep's keyword-only parameters but scale) with their defaults
_SWEEP_KNOBS = {n: p.default for n, p in inspect.signature(sweep).parameters.items()
                if p.kind is inspect.Parameter.KEYWORD_ONLY and n not in ("scale", "progress", "sources")}
_SWEEP_KNOBS.update(progress=None, sources=None)
