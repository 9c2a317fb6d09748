"""Point-based fusion: a map of surfels (Keller, Lefloch, Lambers, Izadi, Weyrich & Kolb, "Real-time 3D
reconstruction in dynamic scenes using point-based fusion", 3DV 2013; the map of Whelan et al.'s
ElasticFusion, RSS 2015).

A surfel is a small oriented disc: position, normal, radius, colour, confidence (the accumulated
measurement weight) and the frames in which it was created and last updated (its timestamp). Fusing a depth
frame at a known pose:

1. **association by index map**: the surfels are projected into the frame, each pixel keeping the nearest
   surfel whose centre falls into it; a measurement looks at the 3x3 pixels around it for surfels whose plane
   it lies on (within ``max_rel * z``), whose disc it touches, and whose normal agrees (20 degrees);
2. **merging**: the nearest such surfel (across its normal) takes the measurement as a confidence-weighted average of
   position, normal and colour; its confidence grows by the measurement's weight alpha (a Gaussian of the
   distance from the image centre, sigma 0.6 of the half diagonal) and its radius may only shrink (finer
   measurements refine it);
3. **new surfels** for measurements no surfel explains, with radius ``sqrt 2 z / (f cos theta)`` (the pixel's
   diagonal footprint at the viewing angle theta, cos clamped at 0.5, as in Whelan et al.'s ElasticFusion:
   neighbouring discs overlap, so the splats of another viewpoint leave no holes);
4. **removal** of unstable surfels: those still below ``c_stable`` confidence ``t_max`` frames after their
   creation, and unstable ones that a measurement sees through (free-space violation).

Rendering splats the stable surfels (and those younger than ``t_max`` frames) as discs into depth and normal
maps, the model prediction a tracker aligns to, as the TSDF's ray cast does. The discs within a depth band of
the nearest one are averaged by confidence (surface splatting, Zwicker et al. 2001): the nearest of several
noisy layers of one surface would bias the prediction toward the camera.

The fused depth is bilateral-filtered first (``smooth``), as KinectFusion filters its measurements: on the
7-Scenes frames at 2-4 m, normals of the raw depth fail the normal gate so often that most measurements
became duplicate surfels (``bench/bench_tracking.py``, the surfel ray-cast metric).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry.camera import Camera
from ..geometry.depthmap import bilateral_depth, depth_normals
from .tsdf import _cam_params, _check_camera, _check_depth

_BYTES_PER_SURFEL = 12 + 12 + 4 + 4 + 12 + 4 + 4  # pos, normal, radius, confidence, colour, seen, born


@dataclass
class SurfelArrays:
    """The surfels of a map as arrays of length N: ``positions``, ``normals`` float32 ``(N, 3)`` (world),
    ``radii``, ``confidence`` float32 ``(N,)``, ``colors`` uint8 ``(N, 3)``, ``timestamps`` int32 ``(N,)`` (frame
    of the last update) and ``born`` int32 ``(N,)`` (frame of creation)."""

    positions: np.ndarray
    normals: np.ndarray
    radii: np.ndarray
    confidence: np.ndarray
    colors: np.ndarray
    timestamps: np.ndarray
    born: np.ndarray


class SurfelMap:
    """A surfel map fused from posed depth frames (see the module docstring).

    Parameters
    ----------
    c_stable : float, default 3.0
        Confidence from which a surfel is stable (about three central measurements), > 0.
    t_max : int, default 10
        Frames an unstable surfel may live before it is removed, >= 1.
    max_rel : float, default 0.015
        Plane-distance gate of the association as a fraction of the depth, > 0 (about three times the noise
        of a structured-light sensor, Khoshelham & Elberink 2012).
    max_angle : float, default 20.0
        Normal-agreement gate in degrees, in [0, 90].
    max_depth : float, optional
        Measurements farther than this (world units, > 0) are ignored; default: none.
    initial_capacity : int, default 65536
        Surfels allocated up front (at least 16); the storage doubles when it fills.
    smooth : bool, default True
        Fuse the bilateral-filtered depth (:func:`stereo.geometry.depthmap.bilateral_depth`, KinectFusion's
        measurement filter) instead of the raw one, and take the normals from it when none are given: raw
        central-difference normals of a structured-light sensor are too noisy beyond about 2 m for the
        normal gate, and each rejected measurement becomes a duplicate surfel.
    blend : float, default None
        Depth band of :meth:`render`'s blending as a fraction of the depth (>= 0; 0 keeps the nearest disc
        only); default ``max_rel``, the association gate.

    Raises
    ------
    InputError
        For a parameter out of its range.
    ResourceError
        If the initial storage would not fit in the available memory.
    """

    def __init__(self, *, c_stable: float = 3.0, t_max: int = 10, max_rel: float = 0.015, max_angle: float = 20.0,
                 max_depth: float | None = None, initial_capacity: int = 1 << 16, smooth: bool = True,
                 blend: float | None = None):
        from .._validate import check_float, check_int

        self.c_stable = check_float(c_stable, "c_stable", minimum=0.0, strict_min=True)
        self.t_max = check_int(t_max, "t_max", minimum=1)
        self.max_rel = check_float(max_rel, "max_rel", minimum=0.0, strict_min=True)
        self.max_angle = check_float(max_angle, "max_angle", minimum=0.0, maximum=90.0)
        self.max_depth = np.inf if max_depth is None else check_float(max_depth, "max_depth", minimum=0.0,
                                                                      strict_min=True)
        self.smooth = bool(smooth)
        self.blend = self.max_rel if blend is None else check_float(blend, "blend", minimum=0.0)
        self.n = 0
        self.n_frames = 0
        self.has_color = False
        self._alloc(max(16, int(initial_capacity)))

    def _alloc(self, cap: int) -> None:
        from .._validate import check_memory

        check_memory(cap * _BYTES_PER_SURFEL, f"surfel map of {cap} surfels")
        n = self.n
        new = dict(pos=np.zeros((cap, 3), np.float32), nrm=np.zeros((cap, 3), np.float32),
                   rad=np.zeros(cap, np.float32), conf=np.zeros(cap, np.float32), col=np.zeros((cap, 3), np.float32),
                   seen=np.zeros(cap, np.int32), born=np.zeros(cap, np.int32))
        for k, a in new.items():
            if n:
                a[:n] = getattr(self, "_" + k)[:n]
            setattr(self, "_" + k, a)

    @property
    def capacity(self) -> int:
        """int: surfels the current storage holds before it grows (>= ``len(self)``)."""
        return self._pos.shape[0]

    def __len__(self) -> int:
        return self.n

    def memory_bytes(self) -> int:
        """Bytes of the surfels in use.

        Returns
        -------
        int
            ``len(self)`` times the bytes per surfel (52: position, normal, radius, confidence, colour and the
            two frame numbers); the allocated storage (:attr:`capacity`) may be larger.
        """
        return self.n * _BYTES_PER_SURFEL

    def surfels(self) -> SurfelArrays:
        """A copy of the surfels.

        Returns
        -------
        SurfelArrays
            All ``N = len(self)`` surfels, stable or not (world frame; colours rounded to uint8, zero when no
            frame had colour).
        """
        n = self.n
        return SurfelArrays(self._pos[:n].copy(), self._nrm[:n].copy(), self._rad[:n].copy(), self._conf[:n].copy(),
                            np.clip(np.rint(self._col[:n]), 0, 255).astype(np.uint8), self._seen[:n].copy(),
                            self._born[:n].copy())

    def n_stable(self) -> int:
        """The number of stable surfels.

        Returns
        -------
        int
            Surfels whose confidence is at least ``c_stable``.
        """
        return int((self._conf[: self.n] >= self.c_stable).sum())

    # ------------------------------------------------------------------ fusion
    def integrate(self, depth, camera: Camera, *, color=None, normals=None) -> int:
        """Fuse one depth map (camera z, NaN/0 = invalid) seen by ``camera``.

        Parameters
        ----------
        depth : numpy.ndarray, float or integer, shape (H, W)
            Camera z in world units; NaN, inf and values <= 0 are invalid, values beyond ``max_depth`` are
            ignored.
        camera : Camera
            Pose and intrinsics of the frame (its size must match ``depth``; no skew).
        color : numpy.ndarray, shape (H, W, 3) or (H, W), optional
            RGB (or gray) in [0, 255] registered to the depth.
        normals : numpy.ndarray, float32, shape (H, W, 3), optional
            Camera-frame unit normals (NaN = unknown), e.g. from a tracker's filtered depth; default
            :func:`depth_normals` of ``depth`` (smoothed first with ``smooth``).

        Returns
        -------
        int
            The number of surfels after the update (merged, added and removed).

        Raises
        ------
        InputError
            For a non-Camera, a skewed camera, or a depth, colour or normal map of the wrong shape.
        ResourceError
            If the grown storage would not fit in the available memory.
        """
        from . import _surfels_nb as S

        camera = _check_camera(camera)
        d = _check_depth(depth, camera)
        d[d > self.max_depth] = np.nan
        if self.smooth:
            d = bilateral_depth(d)
        h, w = d.shape
        K = camera.K
        if normals is None:
            nm = depth_normals(d, K)
        else:
            nm = np.asarray(normals, np.float32)
            if nm.shape != (h, w, 3):
                raise InputError(f"normals must have shape ({h}, {w}, 3) like the depth map, got {nm.shape}")
        use_color = color is not None
        if use_color:
            rgb = np.asarray(color, np.float32)
            if rgb.ndim == 2:
                rgb = np.repeat(rgb[:, :, None], 3, axis=2)
            if rgb.shape != (h, w, 3):
                raise InputError(f"color must have shape ({h}, {w}, 3) like the depth map, got {rgb.shape}")
            rgb = np.ascontiguousarray(rgb)
        else:
            rgb = np.zeros((1, 1, 3), np.float32)
        v, u = np.mgrid[0:h, 0:w].astype(np.float32)
        vmap = np.stack([(u - K[0, 2]) / K[0, 0] * d, (v - K[1, 2]) / K[1, 1] * d, d], axis=-1).astype(np.float32)
        vmap = np.ascontiguousarray(vmap)
        nm = np.ascontiguousarray(np.where(np.isfinite(d)[..., None], nm, np.nan), np.float32)
        cam = _cam_params(camera)
        idx = np.empty((h, w), np.int32)
        zbuf = np.empty((h, w), np.float32)
        S.index_map(self._pos, self.n, cam, idx, zbuf)
        remove = np.zeros(max(self.n, 1), np.uint8)
        new_flag = np.zeros((h, w), np.uint8)
        frame = self.n_frames
        S.fuse_frame(vmap, nm, rgb, use_color, cam, frame, self.max_rel, float(np.cos(np.radians(self.max_angle))),
                     self.c_stable, idx, self._pos, self._nrm, self._rad, self._conf, self._col, self._seen,
                     self._born, self.n, remove, new_flag)
        k = int(new_flag.sum())
        if self.n + k > self.capacity:
            self._alloc(max(2 * self.capacity, self.n + k))
        self.n = int(S.add_surfels(vmap, nm, rgb, use_color, cam, frame, new_flag, self._pos, self._nrm, self._rad,
                                   self._conf, self._col, self._seen, self._born, self.n))
        # removal: unstable for too long, or seen through
        m = self.n
        rm = np.zeros(m, bool)
        rm[: remove.shape[0]] = remove[: min(remove.shape[0], m)].astype(bool)
        rm |= (self._conf[:m] < self.c_stable) & (frame - self._born[:m] >= self.t_max)
        if rm.any():
            keep = ~rm
            nk = int(keep.sum())
            for name in ("_pos", "_nrm", "_rad", "_conf", "_col", "_seen", "_born"):
                a = getattr(self, name)
                a[:nk] = a[:m][keep]
            self.n = nk
        self.has_color = self.has_color or use_color
        self.n_frames += 1
        return self.n

    # ------------------------------------------------------------------ rendering
    def render(self, camera: Camera, *, stable_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Splat the surfels into a depth map and a normal map seen by ``camera``.

        Discs that meet a pixel's ray within ``blend * z`` of the nearest one are averaged, weighted by their
        confidence (the overlapping discs of one noisy surface give their mean, not the nearest of them).

        Parameters
        ----------
        camera : Camera
            The viewpoint (no skew); the maps have its size.
        stable_only : bool, default False
            Only surfels with confidence >= ``c_stable``; by default also those younger than ``t_max`` frames,
            so that a new map can be tracked against from frame 1.

        Returns
        -------
        depth : numpy.ndarray, float32, shape (H, W)
            Camera z of the splats (world units), NaN where no surfel.
        normals : numpy.ndarray, float32, shape (H, W, 3)
            Unit normals in the camera frame, facing the camera, NaN where no surfel.

        Raises
        ------
        InputError
            For a non-Camera or a skewed camera.
        """
        from . import _surfels_nb as S

        camera = _check_camera(camera)
        depth = np.full((camera.height, camera.width), np.nan, np.float32)
        normals = np.full((camera.height, camera.width, 3), np.nan, np.float32)
        born_after = np.iinfo(np.int32).max if stable_only else self.n_frames - 1 - self.t_max
        S.splat(self._pos, self._nrm, self._rad, self._conf, self._born, self.n, _cam_params(camera),
                self.c_stable, int(born_after), float(self.blend), depth, normals)
        return depth, normals

    def write_ply(self, path: str | os.PathLike, *, stable_only: bool = True, overwrite: bool = False) -> Path:
        """Write the surfels as a PLY point cloud, atomically.

        Vertex properties: ``x y z nx ny nz``, ``red green blue`` when a fused frame had colour, and the float
        scalars ``radius confidence timestamp`` (frame of the last update).

        Parameters
        ----------
        path : str or os.PathLike
            Output ``.ply`` file; its folder must exist.
        stable_only : bool, default True
            Drop the surfels below ``c_stable`` confidence.
        overwrite : bool, default False
            Replace an existing file.

        Returns
        -------
        pathlib.Path
            The path written.

        Raises
        ------
        FormatError
            For an unusable output path or an existing file without ``overwrite``.
        """
        from ..io.ply import write_ply

        s = self.surfels()
        keep = s.confidence >= self.c_stable if stable_only else np.ones(len(s.radii), bool)
        return write_ply(path, s.positions[keep], s.colors[keep] if self.has_color else None,
                         normals=s.normals[keep], overwrite=overwrite,
                         extra={"radius": s.radii[keep], "confidence": s.confidence[keep],
                                "timestamp": s.timestamps[keep].astype(np.float32)})


__all__ = ["SurfelMap", "SurfelArrays", "depth_normals"]
