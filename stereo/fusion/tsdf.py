"""Truncated signed distance fusion of depth maps in a sparse, block-hashed voxel volume.

Curless & Levoy, "A volumetric method for building complex models from range images", SIGGRAPH 1996
(weighted running average of signed distances); Newcombe et al., "KinectFusion: real-time dense surface
mapping and tracking", ISMAR 2011 (projective truncated distance, weight cap, ray casting the volume);
Niessner, Zollhoefer, Izadi & Stamminger, "Real-time 3D reconstruction at scale using voxel hashing",
SIGGRAPH Asia 2013 (allocate 8^3 voxel blocks only near observed surfaces, found through a hash table).

Conventions. Voxel ``(i, j, k)`` is the sample at world point ``(i, j, k) * voxel_size``; blocks of 8^3
voxels are allocated where a depth sample's truncation band ``[d - mu, d + mu]`` passes. The signed distance
of a voxel seen by a camera is ``sdf = d - z`` (measured depth at its pixel minus its camera-frame depth,
positive in front of the surface), truncated to ``tsdf = min(1, sdf / mu)`` and ignored when
``sdf < -mu`` (hidden behind the surface). Per voxel: ``s <- (w s + w_m s_m) / (w + w_m)``,
``w <- min(w + w_m, weight_cap)``; colour is averaged with the same weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._parallel import row_threads
from .._validate import available_memory, check_bbox, check_float, check_memory
from ..errors import InputError
from ..geometry.camera import Camera
from .mesh import Mesh, empty_mesh

BLOCK = 8
_BYTES_PER_VOXEL = 4 + 4 + 3  # tsdf float32, weight float32, colour 3 x uint8
_RAY_TILE = 8  # pixels per side of the tiles of the ray cast's block depth-range map

WEIGHTINGS = ("constant", "angle", "depth", "angle+depth")


def _cam_params(camera: Camera) -> np.ndarray:
    K = camera.K
    return np.concatenate([[K[0, 0], K[1, 1], K[0, 2], K[1, 2]], camera.R.reshape(-1), camera.t]).astype(np.float64)


def _check_camera(camera) -> Camera:
    if not isinstance(camera, Camera):
        raise InputError(f"camera must be a stereo.geometry.camera.Camera, got {type(camera).__name__}")
    if abs(camera.K[0, 1]) > 1e-9 * camera.K[0, 0]:
        raise InputError(f"camera {camera.name!r}: skewed intrinsics (K[0, 1] = {camera.K[0, 1]:g}) are not supported")
    return camera


def _check_depth(depth, camera: Camera, name: str = "depth") -> np.ndarray:
    d = np.asarray(depth)
    if d.ndim != 2 or not (np.issubdtype(d.dtype, np.floating) or np.issubdtype(d.dtype, np.integer)):
        raise InputError(f"{name} must be a numeric (H, W) depth map, got shape {d.shape} dtype {d.dtype}")
    if d.shape != (camera.height, camera.width):
        raise InputError(f"{name} has size {d.shape[1]}x{d.shape[0]} but camera {camera.name!r} is "
                         f"{camera.width}x{camera.height}")
    d = np.ascontiguousarray(d, dtype=np.float32)
    d = np.where(np.isfinite(d) & (d > 0), d, np.float32(np.nan)).astype(np.float32)
    return d


def measurement_weights(depth: np.ndarray, camera: Camera, *, model: str = "angle") -> np.ndarray:
    """Per-pixel measurement weights ``w_m`` for :meth:`TSDFVolume.integrate`.

    Parameters
    ----------
    depth : (H, W) numeric array
        Camera-frame z (world units); NaN, inf and values <= 0 are invalid.
    camera : Camera
        The view of ``depth`` (its size must match; no skew).
    model : {"constant", "angle", "depth", "angle+depth"}, default "angle"
        ``"constant"``: 1 where the depth is valid. ``"angle"``: ``cos`` of the angle between the surface
        normal (from depth-map finite differences) and the viewing ray, so grazing measurements count less.
        ``"depth"``: ``(z_ref / z)^2`` with ``z_ref`` the median depth, the inverse of the quadratic growth of
        structured-light / stereo depth noise (Khoshelham & Elberink 2012; Nguyen et al. 2012).
        ``"angle+depth"``: the product.

    Returns
    -------
    (H, W) float32
        Weights >= 0, 0 where the depth is invalid (unused).

    Raises
    ------
    InputError
        For an unknown model, a depth map of the wrong shape or dtype, or a skewed camera.
    """
    if model not in WEIGHTINGS:
        raise InputError(f"unknown weighting {model!r}; valid names: {', '.join(WEIGHTINGS)}")
    camera = _check_camera(camera)
    return _weights(_check_depth(depth, camera), camera, model)


def _weights(d: np.ndarray, camera: Camera, model: str) -> np.ndarray:
    """:func:`measurement_weights` of a checked depth map (float32, NaN where invalid)."""
    valid = np.isfinite(d)
    w = valid.astype(np.float32)
    if not valid.any() or model == "constant":
        return w
    if "angle" in model:
        from ._tsdf_nb import angle_weights

        K = camera.K
        cosw = np.empty(d.shape, np.float32)
        row_threads(angle_weights, d.shape[0], d, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]),
                    cosw)
        if model == "angle":
            return cosw  # already 0 where the depth is invalid
        w = w * cosw
    if "depth" in model:
        zref = float(np.nanmedian(d))
        w = w * np.where(valid, (zref / np.where(valid, d, zref)) ** 2, 0.0).astype(np.float32)
    return np.where(valid, w, 0.0).astype(np.float32)


def _next_pow2(n: int) -> int:
    return 1 << max(4, int(math.ceil(math.log2(max(n, 1)))))


@dataclass
class MemoryReport:
    """Memory of the block volume next to a dense grid over the same bounds (bytes)."""

    n_blocks: int
    blocks_bytes: int   # allocated pool entries in use + hash table
    pool_bytes: int     # reserved pool (capacity) + hash table
    dense_bytes: int    # a dense grid over the bounding box of the allocated blocks, same voxel layout
    dense_shape: tuple[int, int, int]
    voxel_size: float

    def __str__(self):
        return (f"{self.n_blocks} blocks of {BLOCK}^3 voxels at {self.voxel_size:g}: "
                f"{self.blocks_bytes / 2**20:.1f} MiB used ({self.pool_bytes / 2**20:.1f} MiB reserved) vs dense "
                f"{'x'.join(map(str, self.dense_shape))} grid {self.dense_bytes / 2**20:.1f} MiB")


class TSDFVolume:
    """A sparse TSDF volume with colour: 8^3-voxel blocks allocated where depth maps see surfaces.

    Memory grows with the observed surface: the block pool doubles when full, each growth checked against the
    available memory first (:class:`~stereo.errors.ResourceError` with the estimate otherwise).

    Parameters
    ----------
    voxel_size : float
        Voxel edge (world units, > 0); voxel ``(i, j, k)`` is the sample at ``(i, j, k) * voxel_size``.
    trunc : float, optional
        Truncation distance mu (world units, at least one voxel); default 4 voxels.
    weight_cap : float, default 64
        Cap of the running weight (> 0), so the volume keeps adapting.
    bbox : ((xmin, ymin, zmin), (xmax, ymax, zmax)), optional
        Clip the volume to this box; default unbounded (whatever the depth maps see).
    max_depth : float, optional
        Ignore measurements farther than this (> 0); default none.
    initial_blocks : int, default 4096
        Initial capacity of the block pool (at least 16).

    Raises
    ------
    InputError
        For a non-positive voxel size, trunc, weight cap or max depth, a trunc below one voxel, or a bad bbox.
    """

    def __init__(self, *, voxel_size: float, trunc: float | None = None, weight_cap: float = 64.0,
                 bbox=None, max_depth: float | None = None, initial_blocks: int = 4096):
        self.voxel_size = check_float(voxel_size, "voxel_size", minimum=0.0, strict_min=True)
        mu = 4.0 * self.voxel_size if trunc is None else check_float(trunc, "trunc", minimum=0.0, strict_min=True)
        if mu < self.voxel_size:
            raise InputError(f"trunc must be at least one voxel ({self.voxel_size:g}), got {mu:g}")
        self.trunc = mu
        self.weight_cap = check_float(weight_cap, "weight_cap", minimum=0.0, strict_min=True)
        self.max_depth = np.inf if max_depth is None else check_float(max_depth, "max_depth", minimum=0.0,
                                                                      strict_min=True)
        if bbox is None:
            self.lo = np.full(3, -np.inf)
            self.hi = np.full(3, np.inf)
        else:
            self.lo, self.hi = check_bbox(bbox)
        self.bounded = bbox is not None
        self.n_frames = 0
        self.has_color = False
        self._n_used = np.zeros(1, np.int64)
        cap0 = max(16, int(initial_blocks))
        self._alloc_pool(cap0)
        self._alloc_table(_next_pow2(4 * cap0))

    # ------------------------------------------------------------------ storage
    @property
    def block_bytes(self) -> int:
        """Bytes of one block in the pool (int): 8^3 voxels of TSDF, weight and colour, plus its coordinates and
        stamp.
        """
        return BLOCK ** 3 * _BYTES_PER_VOXEL + 3 * 4 + 4

    def _alloc_pool(self, cap: int) -> None:
        check_memory(cap * self.block_bytes, f"TSDF block pool of {cap} blocks at voxel size {self.voxel_size:g}",
                     hint="use a larger voxel size (--voxel-size) or a tighter bbox")
        n = int(self._n_used[0]) if hasattr(self, "tsdf") else 0
        tsdf = np.ones((cap, BLOCK ** 3), np.float32)
        weight = np.zeros((cap, BLOCK ** 3), np.float32)
        color = np.zeros((cap, BLOCK ** 3, 3), np.uint8)
        coords = np.zeros((cap, 3), np.int32)
        stamp = np.full(cap, -1, np.int64)
        if n:
            tsdf[:n] = self.tsdf[:n]
            weight[:n] = self.weight[:n]
            color[:n] = self.color[:n]
            coords[:n] = self.coords[:n]
            stamp[:n] = self.stamp[:n]
        self.tsdf, self.weight, self.color, self.coords, self.stamp = tsdf, weight, color, coords, stamp

    def _alloc_table(self, cap: int) -> None:
        from . import _tsdf_nb as K

        self.keys = np.zeros((cap, 3), np.int32)
        self.vals = np.full(cap, -1, np.int32)
        K.rehash(self.coords, int(self._n_used[0]), self.keys, self.vals)

    @property
    def n_blocks(self) -> int:
        """Number of allocated blocks (int)."""
        return int(self._n_used[0])

    def block_coords(self) -> np.ndarray:
        """Block coordinates of the allocated blocks.

        Returns
        -------
        (N, 3) int32
            A copy; block ``b`` covers voxels ``8 b .. 8 b + 7`` along each axis.
        """
        return self.coords[: self.n_blocks].copy()

    def observed_bbox(self) -> tuple[np.ndarray, np.ndarray] | None:
        """World box of the allocated blocks.

        Returns
        -------
        (lo, hi) of (3,) float64, or None
            Corners of the union of the allocated blocks' extents; None when nothing was observed.
        """
        if self.n_blocks == 0:
            return None
        c = self.coords[: self.n_blocks]
        e = BLOCK * self.voxel_size
        return c.min(axis=0) * e, (c.max(axis=0) + 1) * e

    def memory(self) -> MemoryReport:
        """Memory in use next to that of a dense grid over the bounding box of the allocated blocks.

        Returns
        -------
        MemoryReport
            Blocks, bytes used and reserved (pool + hash table), the dense grid's bytes and shape.
        """
        n = self.n_blocks
        table = self.keys.nbytes + self.vals.nbytes
        if n:
            c = self.coords[:n]
            shape = tuple(int(s) for s in (c.max(axis=0) - c.min(axis=0) + 1) * BLOCK)
        else:
            shape = (0, 0, 0)
        dense = int(np.prod(shape, dtype=np.float64) * _BYTES_PER_VOXEL)
        return MemoryReport(n, n * self.block_bytes + table, self.coords.shape[0] * self.block_bytes + table,
                            dense, shape, self.voxel_size)

    # ------------------------------------------------------------------ integration
    def integrate(self, depth, camera: Camera, *, color=None, weights=None, weighting: str = "constant") -> int:
        """Fuse one depth map seen by ``camera``.

        Parameters
        ----------
        depth : (H, W) numeric array
            Camera-frame z in world units; NaN, inf and values <= 0 are invalid.
        camera : Camera
            The view of ``depth`` (same size; no skew).
        color : (H, W, 3) or (H, W) array, optional
            RGB in [0, 255] registered to the depth map (grey is replicated).
        weights : (H, W) array, optional
            Per-pixel measurement weights (finite, >= 0); otherwise ``weighting`` computes them.
        weighting : {"constant", "angle", "depth", "angle+depth"}, default "constant"
            Model of :func:`measurement_weights` when ``weights`` is None.

        Returns
        -------
        int
            The number of blocks updated by this frame.

        Raises
        ------
        InputError
            For shapes that do not match the camera, bad weights or an unknown weighting.
        ResourceError
            When the block pool would need to grow beyond the available memory.
        """
        from . import _tsdf_nb as K

        camera = _check_camera(camera)
        d = _check_depth(depth, camera)
        h, w = d.shape
        use_color = color is not None
        if use_color:
            rgb = np.asarray(color)
            if rgb.ndim == 2:
                rgb = np.repeat(rgb[:, :, None], 3, axis=2)
            if rgb.shape != (h, w, 3):
                raise InputError(f"color must have shape ({h}, {w}, 3) like the depth map, got {rgb.shape}")
            rgb = np.ascontiguousarray(rgb, dtype=np.float32)
        else:
            rgb = np.zeros((1, 1, 3), np.float32)
        if weights is not None:
            wm = np.asarray(weights, dtype=np.float32)
            if wm.shape != (h, w):
                raise InputError(f"weights must have shape ({h}, {w}) like the depth map, got {wm.shape}")
            if not np.isfinite(wm).all() or (wm < 0).any():
                raise InputError("weights must be finite and non-negative")
            wm = np.ascontiguousarray(wm)
        elif weighting != "constant":
            if weighting not in WEIGHTINGS:
                raise InputError(f"unknown weighting {weighting!r}; valid names: {', '.join(WEIGHTINGS)}")
            wm = _weights(d, camera, weighting)
        else:
            wm = None
        cam = _cam_params(camera)
        fid = self.n_frames
        touched = np.empty(self.coords.shape[0], np.int32)
        n_t = np.zeros(1, np.int64)
        while True:
            if touched.shape[0] < self.coords.shape[0]:
                t2 = np.empty(self.coords.shape[0], np.int32)
                t2[: n_t[0]] = touched[: n_t[0]]
                touched = t2
            status = K.alloc_frame(d, cam, self.trunc, self.voxel_size, self.max_depth, self.lo, self.hi, 1,
                                   self.keys, self.vals, self.coords, self._n_used, self.stamp, fid, touched, n_t)
            if status == 0:
                break
            # grow: the pool when full, the table when more than half full
            if self.n_blocks >= self.coords.shape[0]:
                self._alloc_pool(2 * self.coords.shape[0])
            if 2 * (self.n_blocks + 1) > self.vals.shape[0]:
                self._alloc_table(2 * self.vals.shape[0])
        tl = np.ascontiguousarray(touched[: n_t[0]])
        if tl.size:
            K.integrate_blocks(d, rgb, wm if wm is not None else np.zeros((1, 1), np.float32), cam, self.trunc,
                               self.voxel_size, self.weight_cap, self.max_depth, tl, self.coords,
                               self.tsdf, self.weight, self.color, use_color, wm is not None)
        self.has_color = self.has_color or use_color
        self.n_frames += 1
        return int(tl.size)

    # ------------------------------------------------------------------ queries
    def sample(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Trilinear TSDF, observed mask and colour at world points.

        Parameters
        ----------
        points : (N, 3) array_like
            World points (any shape reshaped to (N, 3); converted to float64).

        Returns
        -------
        tsdf : (N,) float64
            TSDF in units of the truncation mu (in [-1, 1]), NaN where a corner is unobserved.
        observed : (N,) bool
            All eight corners observed (weight > 0).
        color : (N, 3) uint8
            Colour, weighted over the observed corners (0 where none is).
        """
        from . import _tsdf_nb as K

        p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        n = p.shape[0]
        t = np.empty(n, np.float64)
        ok = np.empty(n, np.bool_)
        c = np.empty((n, 3), np.uint8)
        K.sample_points(self.keys, self.vals, self.tsdf, self.weight, self.color, p, 1.0 / self.voxel_size, t, ok, c)
        return t, ok, c

    def raycast(self, camera: Camera, *, near: float = 0.0, far: float | None = None,
                step: float = 0.8, min_weight: float = 0.0, normals: bool = False):
        """Depth map of the fused surface seen by ``camera`` (KinectFusion's surface prediction).

        Rays march in steps of ``step * trunc`` with trilinear interpolation; the first crossing from positive to
        negative is refined by regula falsi.

        Parameters
        ----------
        camera : Camera
            The view to render.
        near : float, default 0
            Start of the rays (camera-frame z, world units).
        far : float, optional
            End of the rays (> 0); default unlimited (the rays stop when they leave the observed blocks).
        step : float, default 0.8
            Step as a fraction of the truncation, in (0, 1].
        min_weight : float, default 0
            Voxels with weight at most this count as unobserved.
        normals : bool, default False
            Also return the surface normals (unit TSDF gradients, toward free space).

        Returns
        -------
        depth : (camera.height, camera.width) float32
            Camera-frame z of the surface, NaN where no surface is hit.
        normals : (camera.height, camera.width, 3) float32
            Only with ``normals=True`` (then the return value is the pair ``(depth, normals)``): unit normals in
            the camera frame, NaN where unknown.
        """
        from . import _tsdf_nb as K

        camera = _check_camera(camera)
        step = check_float(step, "step", minimum=0.0, strict_min=True)
        if step > 1.0:
            raise InputError(f"step must be at most 1 (a fraction of the truncation), got {step:g}")
        out = np.full((camera.height, camera.width), np.nan, np.float32)
        nout = np.full((camera.height, camera.width, 3) if normals else (1, 1, 3), np.nan, np.float32)
        ob = self.observed_bbox()
        if ob is None:
            return (out, nout) if normals else out
        lo, hi = ob
        far = 1e30 if far is None else check_float(far, "far", minimum=0.0, strict_min=True)
        cam = _cam_params(camera)
        tile = _RAY_TILE
        zmin = np.empty(((camera.height + tile - 1) // tile, (camera.width + tile - 1) // tile), np.float64)
        zmax = np.empty_like(zmin)
        K.ray_ranges(self.coords, self.n_blocks, cam, BLOCK * self.voxel_size, tile, zmin, zmax)
        K.raycast(cam, camera.height, camera.width, self.keys, self.vals, self.tsdf, self.weight,
                  self.voxel_size, self.trunc, step, max(float(near), 1e-9), far, lo.astype(np.float64),
                  hi.astype(np.float64), float(min_weight), zmin, zmax, tile, out, nout, bool(normals))
        return (out, nout) if normals else out

    # ------------------------------------------------------------------ meshing
    def extract_mesh(self, *, min_weight: float = 0.0, color: bool | None = None) -> Mesh:
        """Marching cubes on the zero level of the TSDF where weights exceed ``min_weight``.

        Works on the allocated blocks only (no dense copy): one vertex per crossed voxel edge, shared by every
        cube and block that uses it, face ambiguities resolved by the asymptotic decider so that neighbouring
        cubes agree (a crack-free surface); see :mod:`stereo.fusion._blockmesh_nb`. A triangle is kept when each
        of its vertices lies on an edge with both ends observed.

        Parameters
        ----------
        min_weight : float, default 0
            Only voxels with a larger weight count as observed.
        color : bool, optional
            Vertex colours (interpolated along the voxel edge); default: when a frame was integrated with colour.

        Returns
        -------
        Mesh
            Vertices float32 (V, 3) in world units (clipped to ``bbox`` when the volume has one), faces int32
            (F, 3) wound counter-clockwise seen from free space, colours uint8 (V, 3) or None, unit normals
            float32 (V, 3) pointing toward free space (central differences of the trilinear TSDF, half a voxel
            either side).
        """
        from . import _blockmesh_nb as M

        want_color = self.has_color if color is None else bool(color)
        n = self.n_blocks
        if n == 0:
            return empty_mesh(want_color)
        mw = float(min_weight)
        nbr = np.empty((n, 27), np.int32)
        row_threads(M.block_neighbours, n, self.keys, self.vals, self.coords, nbr)
        mask = np.empty((n, BLOCK ** 3), np.uint8)
        ntri = np.empty((n, BLOCK ** 3), np.uint8)
        vcnt = np.empty(n, np.int64)
        ccnt = np.empty(n, np.int64)
        fcnt = np.empty(n, np.int64)
        tcount, ttri = _case_tables()
        row_threads(M.mesh_counts, n, self.tsdf, self.weight, nbr, mw, tcount, mask, vcnt, ccnt, ntri, fcnt)
        voff = np.zeros(n + 1, np.int64)
        np.cumsum(vcnt, out=voff[1:])
        foff = np.zeros(n + 1, np.int64)
        np.cumsum(fcnt, out=foff[1:])
        if foff[-1] == 0:
            return empty_mesh(want_color)
        nv = int(voff[-1])
        pre = np.empty((n, BLOCK ** 3), np.uint16)
        verts = np.empty((nv, 3), np.float64)
        colors = np.empty((nv if want_color else 0, 3), np.uint8)
        normals = np.empty((nv, 3), np.float32)
        row_threads(M.place_vertices, n, self.tsdf, self.weight, self.color, self.coords, nbr, mask, voff,
                    self.voxel_size, want_color, pre, verts, colors, normals)
        faces = np.empty((int(foff[-1]), 3), np.int32)
        row_threads(M.fill_triangles, n, self.tsdf, self.weight, nbr, mw, tcount, ttri, mask, pre, voff, ccnt, ntri,
                    foff, want_color, faces, verts, colors, normals)
        del nbr, mask, pre, ntri
        if self.bounded:
            inside = ((verts >= self.lo) & (verts <= self.hi)).all(axis=1)
            if not inside.all():
                faces = faces[inside[faces].all(axis=1)]
        used = np.zeros(nv, np.bool_)
        used[faces] = True
        if not used.all():  # vertices only on dropped triangles (unobserved edges, bbox)
            remap = np.cumsum(used, dtype=np.int64) - 1
            faces = remap[faces]
            verts, normals = verts[used], normals[used]
            colors = colors[used] if want_color else colors
        return Mesh(verts.astype(np.float32), faces.astype(np.int32), colors if want_color else None, normals)


_CASES: tuple[np.ndarray, np.ndarray] | None = None


def _case_tables() -> tuple[np.ndarray, np.ndarray]:
    """The marching-cubes case tables of :func:`stereo.fusion._blockmesh_nb.case_tables`, built once."""
    global _CASES
    if _CASES is None:
        from . import _blockmesh_nb as M

        tcount = np.empty(256, np.int64)
        ttri = np.zeros((256, 12, 3), np.int64)
        M.case_tables(tcount, ttri)
        _CASES = (tcount, ttri)
    return _CASES


def estimate_blocks(depth: np.ndarray, camera: Camera, voxel_size: float, trunc: float) -> float:
    """A quick estimate of the blocks one depth map allocates: its surface area (pixel footprints ``(z / f)^2``)
    over the block face area, times the blocks the truncation band spans.

    Parameters
    ----------
    depth : (H, W) float array
        Camera-frame z (world units); NaN and values <= 0 are ignored.
    camera : Camera
        Its view (the focal lengths are used).
    voxel_size, trunc : float
        Voxel edge and truncation distance (world units).

    Returns
    -------
    float
        Estimated number of 8^3-voxel blocks (0 for an empty map).
    """
    d = depth[np.isfinite(depth) & (depth > 0)]
    if d.size == 0:
        return 0.0
    f2 = camera.K[0, 0] * camera.K[1, 1]
    area = float((d.astype(np.float64) ** 2).sum() / f2)
    e = BLOCK * voxel_size
    return area / (e * e) * (1.0 + 2.0 * trunc / e)


def check_fusion_memory(depth: np.ndarray, camera: Camera, voxel_size: float, trunc: float,
                        n_frames: int = 1) -> float:
    """Refuse a voxel size whose blocks for the first frame alone would not fit in memory.

    Parameters
    ----------
    depth : (H, W) float array
        The first depth map (camera-frame z, world units).
    camera : Camera
        Its view.
    voxel_size, trunc : float
        Voxel edge and truncation distance (world units).
    n_frames : int, default 1
        Not used by the estimate (the first frame decides).

    Returns
    -------
    float
        The estimated bytes for that frame (blocks of :func:`estimate_blocks`, 25% headroom).

    Raises
    ------
    ResourceError
        When the estimate exceeds the available memory (the message gives it).
    """
    nb = estimate_blocks(depth, camera, voxel_size, trunc)
    nbytes = nb * (BLOCK ** 3 * _BYTES_PER_VOXEL + 16) * 1.25
    d = np.asarray(depth)
    ok = np.isfinite(d) & (d > 0)
    med = f", median depth {float(np.median(d[ok])):.3g}" if ok.any() else ""
    check_memory(nbytes, f"TSDF fusion at voxel size {voxel_size:g} (about {nb:.3g} blocks of {BLOCK}^3 voxels "
                 f"for the first frame{med})", hint="use a larger voxel size (--voxel-size) or check the depth "
                 "scale (--depth-scale)")
    return nbytes


__all__ = ["TSDFVolume", "MemoryReport", "measurement_weights", "estimate_blocks", "check_fusion_memory",
           "available_memory"]
