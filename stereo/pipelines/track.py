"""``track()``: an RGB-D sequence without poses -> camera trajectory and a model (KinectFusion).

Each frame is aligned to the model rendered at the previous pose (frame-to-model point-to-plane ICP,
:mod:`stereo.tracking.icp`) and then fused into it at the estimated pose (Newcombe et al., ISMAR 2011). The
model is a TSDF volume (:class:`stereo.fusion.tsdf.TSDFVolume`, ray cast for the prediction) or a surfel map
(:class:`stereo.fusion.surfels.SurfelMap`, splatted; Keller et al., 3DV 2013).

A frame whose alignment is not trusted (too few correspondences, an ill-conditioned system, an implausible
jump, no depth at all) is reported as lost: it is not fused, and the next frame is aligned to the model
rendered at the last good pose.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .._validate import check_float
from ..errors import FormatError, InputError
from ..geometry.camera import Camera
from ..tracking import icp

#: map representations: name -> one-line description (the CLI's --map choices)
MAPS = {
    "tsdf": "sparse TSDF volume (Curless & Levoy 1996), ray cast for tracking",
    "surfels": "surfel map (Keller et al. 2013), splatted for tracking",
}

#: default photometric weight (see stereo.tracking.icp.align); chosen from bench/bench_tracking.py
DEFAULT_PHOTOMETRIC = 0.0


@dataclass
class TrackFrame:
    """One input frame: a name, a timestamp, loaders for depth (metres, NaN = invalid) and colour, and the
    pose the dataset gives (4x4 camera-to-world) or None."""

    name: str
    timestamp: float
    load_depth: Callable[[], np.ndarray]
    load_color: Callable[[], np.ndarray | None] = lambda: None
    given_pose: np.ndarray | None = None


@dataclass
class TrackResult:
    """A tracked RGB-D sequence.

    ``poses``: float64 ``(N, 4, 4)`` camera-to-world per frame (a lost frame keeps the last good pose);
    ``status``: per frame ``"first"``, ``"tracked"`` or ``"lost: <reason>"``; ``rmse`` (metres) and
    ``inliers`` of the final ICP step per frame (NaN / 0 when not aligned); ``names``, ``timestamps``;
    ``model``: the TSDF volume or surfel map; ``K``: 3x3 intrinsics; ``size``: (width, height);
    ``options``: the settings used; ``timings``: seconds per stage (``load``, ``track``, ``integrate``,
    ``render``) and ``total``.
    """

    poses: np.ndarray
    status: list[str]
    rmse: np.ndarray
    inliers: np.ndarray
    names: list[str]
    timestamps: np.ndarray
    model: object
    K: np.ndarray
    size: tuple[int, int]
    options: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def tracked(self) -> np.ndarray:
        """Boolean ``(N,)``: frames with an estimated pose (not lost)."""
        return np.array([not s.startswith("lost") for s in self.status])

    @property
    def n_lost(self) -> int:
        """int: the number of lost frames (``status`` starting with ``"lost"``)."""
        return int((~self.tracked).sum())

    def cameras(self) -> list[Camera]:
        """The frames' cameras (world-to-camera) at the estimated poses.

        Returns
        -------
        list of Camera
            One per frame (lost frames included, at the last good pose), named like the frames, with the
            depth camera's ``K`` and ``size``.
        """
        from ..io.rgbd import camera_from_pose

        w, h = self.size
        return [camera_from_pose(T, self.K, w, h, n) for T, n in zip(self.poses, self.names)]

    def mesh(self, **kwargs):
        """The model as a triangle mesh (TSDF) or None for a surfel map (see :meth:`SurfelMap.write_ply`).

        Parameters
        ----------
        **kwargs
            Passed to :meth:`stereo.fusion.tsdf.TSDFVolume.extract_mesh` (``min_weight``, ``color``).

        Returns
        -------
        Mesh or None
            The marching-cubes mesh of the TSDF (world units, metres), None when the model is a surfel map.
        """
        if hasattr(self.model, "extract_mesh"):
            return self.model.extract_mesh(**kwargs)
        return None

    def write_tum(self, path, *, overwrite: bool = False, lost: bool = False) -> Path:
        """Write the trajectory in the TUM format (``timestamp tx ty tz qx qy qz qw``), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            Output text file; its folder must exist.
        overwrite : bool, default False
            Replace an existing file.
        lost : bool, default False
            Also write the lost frames (at the last good pose); by default they are left out.

        Returns
        -------
        pathlib.Path
            The path written.

        Raises
        ------
        FormatError
            For an unusable output path or an existing file without ``overwrite``.
        """
        from ..tracking.trajectory import write_tum

        keep = np.ones(len(self.status), bool) if lost else self.tracked
        return write_tum(path, self.timestamps[keep], self.poses[keep], overwrite=overwrite)

    def write_pose_files(self, folder, *, overwrite: bool = False) -> int:
        """One 7-Scenes-style ``<name>.pose.txt`` (4x4 camera-to-world) per tracked frame into ``folder``.

        Each file is written atomically; lost frames get no file.

        Parameters
        ----------
        folder : str or os.PathLike
            Output folder, created (with its parents) if missing.
        overwrite : bool, default False
            Replace existing pose files; without it the first existing one stops the writing (the files
            written before it stay).

        Returns
        -------
        int
            The number of files written (the tracked frames, ``"first"`` included).

        Raises
        ------
        FormatError
            If ``folder`` is a file, or a pose file exists without ``overwrite``.
        """
        from ..io.rgbd import write_pose_file

        root = Path(folder)
        if root.exists() and not root.is_dir():
            raise FormatError(f"pose folder {str(root)!r} is a file, expected a folder")
        root.mkdir(parents=True, exist_ok=True)
        n = 0
        for name, T, ok in zip(self.names, self.poses, self.tracked):
            if ok:
                write_pose_file(root / f"{name}.pose.txt", T, overwrite=overwrite)
                n += 1
        return n


# ---------------------------------------------------------------------------------------------- inputs
def _seven_scenes_frames(root: Path, step: int, max_frames: int | None, depth_scale: float) -> tuple:
    from ..io.rgbd import _read_matrix, read_depth_png, seven_scenes_intrinsics

    depths = sorted(root.glob("frame-*.depth.png"))
    if not depths:
        raise FormatError(f"RGB-D folder {str(root)!r} holds no frame-*.depth.png (7-Scenes layout)")
    depths = depths[:: int(step)]
    if max_frames is not None:
        depths = depths[: int(max_frames)]
    import cv2

    raw = cv2.imread(str(depths[0]), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.ndim != 2 or raw.dtype != np.uint16:
        raise FormatError(f"depth file {str(depths[0])!r} must be a single-channel 16-bit PNG")
    h, w = raw.shape
    K = seven_scenes_intrinsics(root, w, h)
    frames = []
    for i, dp in enumerate(depths):
        stem = dp.name[: -len(".depth.png")]
        color = next((root / f"{stem}{e}" for e in (".color.jpg", ".color.png") if (root / f"{stem}{e}").is_file()),
                     None)
        pose = root / f"{stem}.pose.txt"
        given = _read_matrix(pose, (4, 4), "pose file") if pose.is_file() else None
        num = stem.split("-")[-1]
        ts = float(int(num)) if num.isdigit() else float(i)
        frames.append(TrackFrame(stem, ts, (lambda p=dp: read_depth_png(p, scale=depth_scale, shape=(h, w))),
                                 _color_loader(color, (h, w)), given))
    return frames, K, (w, h)


def _color_loader(path: Path | None, shape: tuple[int, int]):
    if path is None:
        return lambda: None

    def load():
        from ..io.images import read_image

        img = read_image(path)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        if img.shape[:2] != shape:
            raise InputError(f"colour image {str(path)!r} is {img.shape[1]}x{img.shape[0]} but the depth maps "
                              f"are {shape[1]}x{shape[0]}")
        return np.ascontiguousarray(img, np.float32)

    return load


def load_track_frames(frames, *, K=None, colors=None, step: int = 1, max_frames: int | None = None,
                      depth_scale: float | None = None) -> tuple[list[TrackFrame], np.ndarray, tuple[int, int]]:
    """The frames :func:`track` will use, their intrinsics and image size.

    Nothing is read but the first depth file of a 7-Scenes folder (for the size): the frames carry loaders.

    Parameters
    ----------
    frames : str, os.PathLike or sequence
        An RGB-D folder (7-Scenes layout ``frame-*.depth.png`` with optional ``*.pose.txt`` and
        ``camera-intrinsics.txt``, or TUM RGB-D), a sequence of :class:`stereo.io.rgbd.RGBDFrame`, or a
        sequence of depth arrays ``(H, W)`` in metres (NaN/0 = invalid), all of one size.
    K : array_like, shape (3, 3), optional
        Intrinsics of depth arrays (required for them; ignored for folders and RGBDFrames). Finite, with
        positive focal lengths.
    colors : sequence of array_like, optional
        One colour image ``(H, W, 3)`` (RGB in [0, 255]) or None per depth array.
    step : int, default 1
        Use every ``step``-th frame (>= 1).
    max_frames : int, optional
        Use at most this many frames (>= 1), counted after ``step``.
    depth_scale : float, optional
        Raw depth-PNG units per metre (> 0); default the dataset's (1000 for 7-Scenes, 5000 for TUM).

    Returns
    -------
    frames : list of TrackFrame
        The selected frames, in order.
    K : numpy.ndarray, float64, shape (3, 3)
        Depth-camera intrinsics.
    size : tuple of int
        ``(width, height)`` of the depth maps.

    Raises
    ------
    InputError
        For a bad ``step``, ``max_frames``, ``depth_scale`` or ``K``, an empty sequence, depth arrays that
        are not 2-D or differ in size, or colours whose count or size does not match.
    FormatError
        For a folder that does not exist, has neither layout, or whose first depth PNG is not 16-bit.
    """
    from ..io.rgbd import RGBDFrame, detect_rgbd_layout, read_tum

    if int(step) < 1:
        raise InputError(f"step must be a positive integer, got {step}")
    if max_frames is not None and int(max_frames) < 1:
        raise InputError(f"max_frames must be a positive integer, got {max_frames}")
    if depth_scale is not None and not (float(depth_scale) > 0):
        raise InputError(f"depth_scale must be positive (raw depth units per metre), got {depth_scale}")
    if isinstance(frames, (str, os.PathLike)):
        root = Path(frames)
        layout = detect_rgbd_layout(root)
        if layout == "7scenes":
            return _seven_scenes_frames(root, step, max_frames, 1000.0 if depth_scale is None else float(depth_scale))
        kw = {} if depth_scale is None else {"depth_scale": float(depth_scale)}
        frames = read_tum(root, step=step, max_frames=max_frames, **kw)
        step, max_frames = 1, None
    seq = list(frames)
    if not seq:
        raise InputError("frames is empty: nothing to track")
    if all(isinstance(f, RGBDFrame) for f in seq):
        seq = seq[:: int(step)][: max_frames]
        cam = seq[0].camera
        out = []
        for i, f in enumerate(seq):
            T = np.eye(4)
            T[:3, :3] = f.camera.R.T
            T[:3, 3] = f.camera.center
            out.append(TrackFrame(f.name, f.timestamp if f.timestamp is not None else float(i), f.load_depth,
                                  f.load_color, T))
        return out, cam.K, (cam.width, cam.height)
    if K is None:
        raise InputError("K (3x3 intrinsics) is required when frames are depth arrays")
    Km = np.asarray(K, np.float64)
    if Km.shape != (3, 3) or not np.isfinite(Km).all() or Km[0, 0] <= 0 or Km[1, 1] <= 0:
        raise InputError(f"K must be a finite 3x3 intrinsic matrix with positive focal lengths, got {Km.tolist()}")
    cols = [None] * len(seq) if colors is None else list(colors)
    if len(cols) != len(seq):
        raise InputError(f"colors must have one image per depth map ({len(seq)}), got {len(cols)}")
    shape = None
    out = []
    for i, (d, c) in enumerate(zip(seq, cols)):
        a = np.asarray(d)
        if a.ndim != 2 or not np.issubdtype(a.dtype, np.number):
            raise InputError(f"frames[{i}] must be a numeric (H, W) depth map, got shape {a.shape}")
        shape = a.shape if shape is None else shape
        if a.shape != shape:
            raise InputError(f"frames[{i}] is {a.shape[1]}x{a.shape[0]}, frames[0] is {shape[1]}x{shape[0]}")
        if c is not None and np.asarray(c).shape[:2] != shape:
            raise InputError(f"colors[{i}] has size {np.asarray(c).shape[:2]} but the depth maps are {shape}")
        out.append(TrackFrame(f"frame{i:06d}", float(i), (lambda a=a: np.asarray(a, np.float32)),
                              (lambda c=c: None if c is None else np.asarray(c, np.float32))))
    out = out[:: int(step)][: max_frames]
    return out, Km, (shape[1], shape[0])


# ---------------------------------------------------------------------------------------------- maps
class _TSDFMap:
    def __init__(self, voxel_size, trunc, max_depth):
        from ..fusion.tsdf import TSDFVolume

        self.model = TSDFVolume(voxel_size=voxel_size, trunc=trunc, max_depth=max_depth)

    def check(self, depth, camera):
        """Refuse a voxel size whose blocks for the first frame would not fit in memory."""
        from ..fusion.tsdf import check_fusion_memory

        check_fusion_memory(depth, camera, self.model.voxel_size, self.model.trunc)

    def integrate(self, depth, camera, color, level):
        # KinectFusion integrates the raw depth; the filtered one (``level``) is for tracking
        self.model.integrate(depth, camera, color=color, weighting="angle")

    def render(self, camera):
        return self.model.raycast(camera, normals=True)


class _SurfelMap:
    def __init__(self, voxel_size, trunc, max_depth):
        from ..fusion.surfels import SurfelMap

        # the tracker's pyramid has filtered the depth already (the same bilateral filter the map would apply)
        self.model = SurfelMap(max_depth=max_depth, smooth=False)

    def check(self, depth, camera):
        """Nothing to check: a surfel map grows with the pixels, not with a grid."""

    def integrate(self, depth, camera, color, level):
        self.model.integrate(level.vmap[:, :, 2], camera, color=color, normals=level.nmap)

    def render(self, camera):
        return self.model.render(camera)


_MAP_CLASSES = {"tsdf": _TSDFMap, "surfels": _SurfelMap}


def _gray(color: np.ndarray | None) -> np.ndarray | None:
    if color is None:
        return None
    c = np.asarray(color, np.float32)
    g = (0.299 * c[..., 0] + 0.587 * c[..., 1] + 0.114 * c[..., 2]) / 255.0
    return np.ascontiguousarray(g, np.float32)


def resample_color(color: np.ndarray, K_depth: np.ndarray, K_color: np.ndarray) -> np.ndarray:
    """Colour seen by a camera with ``K_color`` resampled onto the depth camera's pixel grid, for two cameras
    at the same centre and orientation (the baseline between them is ignored, which is exact only far away).

    Parameters
    ----------
    color : numpy.ndarray, float32, shape (H, W, 3)
        Colour image in [0, 255], of the depth map's size.
    K_depth : numpy.ndarray, shape (3, 3)
        Intrinsics of the depth camera (pixels).
    K_color : numpy.ndarray, shape (3, 3)
        Intrinsics of the colour camera (pixels, for an image of the same size).

    Returns
    -------
    numpy.ndarray, float32, shape (H, W, 3)
        The colour on the depth grid, bilinear, edge pixels replicated.
    """
    import cv2

    h, w = color.shape[:2]
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    x = (u - K_depth[0, 2]) / K_depth[0, 0]
    y = (v - K_depth[1, 2]) / K_depth[1, 1]
    mx = (K_color[0, 0] * x + K_color[0, 2]).astype(np.float32)
    my = (K_color[1, 1] * y + K_color[1, 2]).astype(np.float32)
    return cv2.remap(np.ascontiguousarray(color, np.float32), mx, my, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def track(frames, *, K=None, colors=None, map: str = "tsdf", voxel_size: float | None = None,
          trunc: float | None = None, photometric: float = DEFAULT_PHOTOMETRIC, color_K=None,
          max_frames: int | None = None, step: int = 1, init_pose=None, init_from_first_pose: bool = False,
          max_depth: float | None = None, depth_scale: float | None = None, levels: int = 3,
          iterations=icp.ITERATIONS, dist_max: float = 0.1, max_angle: float = 20.0,
          min_conditioning: float = 1e-3, max_translation: float = 0.2, max_rotation: float = 20.0,
          noise_weights: bool = True, huber: float = icp.HUBER,
          progress: Callable[[int, int, str], None] | None = None) -> TrackResult:
    """Track an RGB-D sequence frame to model and fuse it (KinectFusion without given poses).

    Parameters
    ----------
    frames : str, os.PathLike or sequence
        An RGB-D folder (7-Scenes ``frame-*.depth.png`` in mm with optional ``*.pose.txt``, or TUM RGB-D), a
        sequence of :class:`stereo.io.rgbd.RGBDFrame`, or depth arrays ``(H, W)`` in metres (NaN/0 =
        invalid); see :func:`load_track_frames`.
    K : array_like, shape (3, 3), optional
        Intrinsics of depth arrays (required for them; folders and RGBDFrames carry their own).
    colors : sequence of array_like, optional
        One colour image float ``(H, W, 3)`` in [0, 255] (or None) per depth array.
    map : {"tsdf", "surfels"}, default "tsdf"
        The model representation (see :data:`MAPS`).
    voxel_size : float, optional
        TSDF voxel edge in metres; default three median pixel footprints of the first usable frame
        (:func:`stereo.pipelines.fuse.default_voxel_size`). Not used by the surfel map.
    trunc : float, optional
        TSDF truncation distance in metres; default 4 voxels.
    photometric : float, default DEFAULT_PHOTOMETRIC
        Weight (>= 0) of the photometric term (0 = point-to-plane ICP only; see
        :func:`stereo.tracking.icp.align`); the colour is turned to gray in [0, 1].
    color_K : array_like, shape (3, 3), optional
        Intrinsics of the colour camera when it differs from the depth camera (the colour is then resampled
        onto the depth grid, see :func:`resample_color`); default: registered.
    max_frames : int, optional
        Use at most this many frames (after ``step``).
    step : int, default 1
        Use every ``step``-th frame.
    init_pose : array_like, shape (4, 4), optional
        Camera-to-world pose of the first frame (finite, rigid); default identity.
    init_from_first_pose : bool, default False
        Take the first pose from the dataset's first pose file instead (the trajectory is then in the
        dataset's world frame).
    max_depth : float, optional
        Ignore depth beyond this (metres).
    depth_scale : float, optional
        Raw units per metre of the depth PNGs; default the dataset's.
    levels : int, default 3
        Pyramid levels of the ICP.
    iterations : sequence of int, default ITERATIONS
        Gauss-Newton steps per level, finest first.
    dist_max : float, default 0.1
        Correspondence distance gate in metres.
    max_angle : float, default 20.0
        Correspondence normal-angle gate in degrees.
    min_conditioning : float, default 1e-3
        Below it the alignment is ill-conditioned and the frame lost.
    max_translation : float, default 0.2
        A larger motion (metres) between consecutive frames is implausible (frame lost).
    max_rotation : float, default 20.0
        A larger rotation (degrees) between consecutive frames is implausible (frame lost).
    noise_weights : bool, default True
        Weight the ICP residuals by the inverse variance of the depth sensor's axial noise at each point's
        depth (Nguyen et al. 2012; see :func:`stereo.tracking.icp.normal_equations`).
    huber : float, default HUBER (1.345)
        Huber threshold of the ICP residuals in units of that noise; 0 = plain least squares.
    progress : callable, optional
        ``progress(done, total, label)`` called with 0 at the start and after every frame (``total`` =
        frames); the label names the frame and its ICP residual and inliers.

    Returns
    -------
    TrackResult
        Poses float64 ``(N, 4, 4)`` camera-to-world per frame, status, ICP residuals, the model, the settings
        used and timings.

    Raises
    ------
    InputError
        For an unknown ``map``, a negative or non-finite ``photometric`` or ``huber``, a bad ``init_pose``,
        ``init_from_first_pose`` without a first pose, bad frames (:func:`load_track_frames`), or when no frame
        has enough valid depth (at least 1% of the pixels, 500 at least).
    FormatError
        For an unreadable folder (:func:`load_track_frames`); an unreadable single frame is reported as lost
        instead (status ``"lost: unreadable (...)"``; ``stereo track`` then writes its outputs and exits 1).
    """
    from ..io.rgbd import camera_from_pose
    from .fuse import default_voxel_size

    if map not in MAPS:
        raise InputError(f"unknown map {map!r}; valid names: {', '.join(MAPS)}")
    photometric = float(photometric)
    if not np.isfinite(photometric) or photometric < 0:
        raise InputError(f"photometric must be a non-negative weight, got {photometric}")
    huber = check_float(huber, "huber", minimum=0.0)  # before the frames are read (align checks it too)
    t_all = time.perf_counter()
    timings = {"load": 0.0, "track": 0.0, "integrate": 0.0, "render": 0.0}
    seq, Km, (w, h) = load_track_frames(frames, K=K, colors=colors, step=step, max_frames=max_frames,
                                        depth_scale=depth_scale)
    Kc = None if color_K is None else np.asarray(color_K, np.float64).reshape(3, 3)
    if init_from_first_pose:
        if seq[0].given_pose is None:
            raise InputError(f"init_from_first_pose: the first frame {seq[0].name!r} has no pose in the folder")
        T0 = np.asarray(seq[0].given_pose, np.float64)
    elif init_pose is not None:
        T0 = np.asarray(init_pose, np.float64)
        if T0.shape != (4, 4) or not np.isfinite(T0).all():
            raise InputError(f"init_pose must be a finite 4x4 camera-to-world matrix, got shape {T0.shape}")
    else:
        T0 = np.eye(4)
    camera_from_pose(T0, Km, w, h, "init_pose")  # validates the rotation
    n = len(seq)
    poses = np.repeat(T0[None], n, axis=0)
    status = ["lost: not reached"] * n
    rmse = np.full(n, np.nan)
    inl = np.zeros(n, np.int64)
    gmap = None
    ref = None
    T_ref = T0.copy()
    ref_gray = None
    min_valid = max(500, int(0.01 * w * h))
    if progress is not None:
        progress(0, n, "tracking")
    for i, fr in enumerate(seq):
        t0 = time.perf_counter()
        try:
            d = np.asarray(fr.load_depth(), np.float32)
            if d.shape != (h, w):
                raise FormatError(f"depth frame {fr.name!r} is {d.shape[1]}x{d.shape[0]}, expected {w}x{h}")
            col = fr.load_color()
        except FormatError as e:
            status[i] = f"lost: unreadable ({str(e).splitlines()[0]})"
            poses[i] = T_ref
            timings["load"] += time.perf_counter() - t0
            if progress is not None:
                progress(i + 1, n, f"{fr.name}: lost (unreadable)")
            continue
        if col is not None and Kc is not None:
            col = resample_color(col, Km, Kc)
        d = np.where(np.isfinite(d) & (d > 0), d, np.nan).astype(np.float32)
        if max_depth is not None:
            d[d > max_depth] = np.nan
        gray = _gray(col) if photometric > 0 else None
        timings["load"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        nvalid = int(np.isfinite(d).sum())
        if nvalid < min_valid:
            status[i] = "lost: no depth" if nvalid == 0 else "lost: too little depth"
            poses[i] = T_ref
            if progress is not None:
                progress(i + 1, n, f"{fr.name}: {status[i]}")
            continue
        pyr = icp.depth_pyramid(d, Km, levels=levels, gray=gray)
        label = ""
        if gmap is None:
            cam0 = camera_from_pose(T0, Km, w, h, fr.name)
            if voxel_size is None:
                voxel_size = default_voxel_size(d, cam0)
            gmap = _MAP_CLASSES[map](voxel_size, trunc, max_depth)
            gmap.check(d, cam0)
            T = T_ref
            status[i] = "first"
            label = f"{fr.name}: first frame"
        else:
            res = icp.align(pyr, ref, np.eye(4), iterations=iterations, dist_max=dist_max, max_angle=max_angle,
                            photometric=photometric, min_conditioning=min_conditioning,
                            noise_weights=noise_weights, huber=huber,
                            max_translation=max_translation, max_rotation=max_rotation)
            rmse[i] = res.rmse
            inl[i] = res.inliers
            label = f"{fr.name}: ICP rmse {1000 * res.rmse:.2f} mm, {res.inliers} inliers"
            if not res.ok:
                status[i] = f"lost: {res.status}"
                poses[i] = T_ref
                timings["track"] += time.perf_counter() - t0
                if progress is not None:
                    progress(i + 1, n, label + f" ({res.status})")
                continue
            T = T_ref @ res.T
            status[i] = "tracked"
        poses[i] = T
        timings["track"] += time.perf_counter() - t0
        cam = camera_from_pose(T, Km, w, h, fr.name)
        t0 = time.perf_counter()
        gmap.integrate(d, cam, col, pyr.levels[0])
        timings["integrate"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        rd, rn = gmap.render(cam)
        ref = icp.model_pyramid(rd, rn, Km, levels=levels, gray=gray)
        T_ref = T
        timings["render"] += time.perf_counter() - t0
        if progress is not None:
            progress(i + 1, n, label)
    if gmap is None:
        raise InputError(f"no frame of the {n} has enough valid depth (at least {min_valid} pixels): check the "
                         f"depth files and the depth scale")
    timings["total"] = time.perf_counter() - t_all
    opts = dict(map=map, voxel_size=float(voxel_size), trunc=getattr(gmap.model, "trunc", None),
                photometric=photometric, levels=levels, iterations=tuple(iterations), dist_max=dist_max,
                max_angle=max_angle, min_conditioning=min_conditioning, noise_weights=bool(noise_weights),
                huber=float(huber), max_translation=max_translation,
                max_rotation=max_rotation, step=step, max_frames=max_frames, init_from_first_pose=init_from_first_pose,
                color_K=None if Kc is None else Kc.tolist())
    return TrackResult(poses, status, rmse, inl, [f.name for f in seq], np.array([f.timestamp for f in seq]),
                       gmap.model, Km, (w, h), opts, timings)


def given_poses(frames, **kwargs) -> np.ndarray | None:
    """The dataset's camera-to-world poses of the frames :func:`track` would use.

    Parameters
    ----------
    frames : str, os.PathLike or sequence
        As in :func:`load_track_frames`.
    **kwargs
        ``K``, ``colors``, ``step``, ``max_frames``, ``depth_scale``: as in :func:`load_track_frames`.

    Returns
    -------
    numpy.ndarray, float64, shape (N, 4, 4), or None
        One camera-to-world pose per selected frame (metres), or None when any frame has no pose (depth
        arrays never have one).

    Raises
    ------
    InputError, FormatError
        As :func:`load_track_frames`.
    """
    seq, _, _ = load_track_frames(frames, **kwargs)
    if any(f.given_pose is None for f in seq):
        return None
    return np.array([f.given_pose for f in seq])


__all__ = ["track", "TrackResult", "TrackFrame", "MAPS", "load_track_frames", "given_poses", "resample_color",
           "DEFAULT_PHOTOMETRIC"]
