"""Visual hull by volume intersection from posed silhouettes, refined coarse to fine.

Baumgart 1974; Martin & Aggarwal 1983; Laurentini, "The visual hull concept for silhouette-based image
understanding", PAMI 1994; octree refinement after Szeliski, "Rapid octree construction from image
sequences", CVGIP 1993.

Each silhouette becomes a signed pixel distance map (positive inside, zero on the outline). The hull is
the set where ``f(X) = min_views sd_v(project_v(X)) >= 0``. Cells of a pyramid of grids are classified by
projecting their corners (outside when some view proves the whole cell outside, inside when all views prove
it inside, else subdivided), so only cells on the hull's boundary reach the finest level; ``f`` is then
evaluated exactly at their corners and meshed with marching cubes, which places vertices by linear
interpolation of ``f`` (sub-voxel outlines).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .._validate import check_bbox, check_float, check_int, check_memory
from ..errors import InputError
from ..geometry.camera import Camera
from .mesh import Mesh, compact, marching_cubes_grid, vertex_normals

_BIG = np.float32(1e4)


@dataclass
class HullResult:
    """Result of :func:`visual_hull`.

    ``values``: ``f`` (pixels of signed silhouette distance, positive inside) on the float32
    ``(nx+1, ny+1, nz+1)`` grid points ``origin + (i, j, k) * voxel_size`` (exact near the surface, +-1e4
    deep inside / outside); ``mesh``: its zero level; ``origin``: float64 (3,) world position of grid point
    ``(0, 0, 0)``; ``voxel_size``: grid spacing (world units); ``bbox``: the grid's extent ``(lo, hi)``,
    float64 (3,) each; ``n_evaluated``: exact evaluations of ``f`` (the coarse-to-fine saving against
    ``values.size``); ``options``: the settings used (``resolution``, ``margin``, the resolved ``bbox`` and
    ``bbox_source`` ``"given"`` or ``"estimated"``); ``timings``: seconds of ``silhouettes`` (distance
    maps), ``bbox`` (the coarse pass that finds the box, 0 when given), ``carve`` (coarse-to-fine
    classification), ``mesh`` and ``total``.
    """

    mesh: Mesh
    values: np.ndarray
    origin: np.ndarray
    voxel_size: float
    bbox: tuple[np.ndarray, np.ndarray]
    n_evaluated: int          # exact evaluations of f (the coarse-to-fine saving vs values.size)
    options: dict = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def occupancy(self) -> np.ndarray:
        """bool, the shape of ``values``: grid point inside the hull (``values >= 0``)."""
        return self.values >= 0

    def volume(self) -> float:
        """Volume inside the hull.

        Returns
        -------
        float
            Grid points inside times the voxel volume ``voxel_size ** 3`` (world units cubed).
        """
        return float(self.occupancy.sum()) * self.voxel_size ** 3


def _pairs(cameras, silhouettes, what: str = "silhouettes") -> tuple[list[Camera], list[np.ndarray]]:
    if isinstance(cameras, Mapping):
        names = list(cameras)
        cams = [cameras[n] for n in names]
        if isinstance(silhouettes, Mapping):
            missing = [n for n in names if n not in silhouettes]
            if missing or len(silhouettes) != len(names):
                raise InputError(f"cameras and {what} do not match: {len(names)} cameras, {len(silhouettes)} "
                                 f"{what}; missing {', '.join(missing[:5]) or '-'}")
            sil = [silhouettes[n] for n in names]
        else:
            sil = list(silhouettes)
    else:
        cams = list(cameras)
        sil = list(silhouettes.values()) if isinstance(silhouettes, Mapping) else list(silhouettes)
    if len(cams) != len(sil):
        raise InputError(f"cameras and {what} must have the same count, got {len(cams)} cameras and "
                         f"{len(sil)} {what}")
    if not cams:
        raise InputError("at least one camera and silhouette is needed")
    out = []
    for i, (c, s) in enumerate(zip(cams, sil)):
        if not isinstance(c, Camera):
            raise InputError(f"cameras[{i}] must be a Camera, got {type(c).__name__}")
        m = np.asarray(s)
        if m.ndim == 3:
            m = m.mean(axis=2)
        if m.shape != (c.height, c.width):
            raise InputError(f"{what}[{i}] has size {m.shape[1] if m.ndim > 1 else '?'}x{m.shape[0]} but camera "
                             f"{c.name!r} is {c.width}x{c.height}")
        out.append(m.astype(bool) if m.dtype == bool else (m > 0))
    return cams, out


CHANNELS = ("luma", "max", "chroma")


def silhouettes_from_threshold(images: Sequence[np.ndarray], threshold: float = 40.0, *, channel: str = "luma",
                               min_luma: float = 0.0, min_area: int = 64) -> list[np.ndarray]:
    """Silhouettes of an object on a dark background: ``channel`` above ``threshold`` (grey levels).

    Parameters
    ----------
    images : sequence of (H, W) or (H, W, 3) arrays
        Images in [0, 255] (any numeric dtype; converted to float32). Sizes may differ between views.
    threshold : float, default 40
        Grey-level threshold in [0, 255]; a pixel is object when ``channel > threshold``.
    channel : {"luma", "max", "chroma"}, default "luma"
        ``"luma"`` (BT.601 grey), ``"max"`` (brightest of R, G, B) or ``"chroma"`` (max - min of R, G, B: a
        coloured object on a grey or black background, e.g. the Middlebury temple, whose dark grey backdrop
        cloth is brighter than its own shadows but nearly colourless: ``chroma > 25``). For grey images
        ``"max"`` is the grey level and ``"chroma"`` is zero everywhere.
    min_luma : float, default 0
        Additionally require a grey level above this (in [0, 255]; 0 = no extra test).
    min_area : int, default 64
        8-connected object specks smaller than this many pixels are removed and background holes smaller
        than it filled (0 = keep the raw threshold).

    Returns
    -------
    list of (H, W) bool
        One mask per image, True = object.

    Raises
    ------
    InputError
        For a threshold or ``min_luma`` outside [0, 255], a negative ``min_area`` or an unknown channel.
    """
    import cv2

    thr = check_float(threshold, "threshold", minimum=0.0, maximum=255.0)
    min_luma = check_float(min_luma, "min_luma", minimum=0.0, maximum=255.0)
    min_area = check_int(min_area, "min_area", minimum=0)
    if channel not in CHANNELS:
        raise InputError(f"unknown channel {channel!r}; valid names: {', '.join(CHANNELS)}")
    out = []
    for img in images:
        a = np.asarray(img, np.float32)
        luma = a if a.ndim == 2 else a[..., 0] * 0.299 + a[..., 1] * 0.587 + a[..., 2] * 0.114
        if channel == "luma":
            g = luma
        elif a.ndim == 2:
            g = a if channel == "max" else np.zeros_like(a)
        elif channel == "max":
            g = a.max(axis=2)
        else:
            g = a.max(axis=2) - a.min(axis=2)
        m = g > thr
        if min_luma > 0:
            m &= luma > min_luma
        if min_area > 0:
            for target in (True, False):
                sel = (m if target else ~m).astype(np.uint8)
                n, lab, stats, _ = cv2.connectedComponentsWithStats(sel, connectivity=8)
                small = np.zeros(n, bool)
                small[1:] = stats[1:, cv2.CC_STAT_AREA] < min_area
                if target:
                    m &= ~small[lab]
                else:
                    m |= small[lab]  # fill small holes (see-through gaps between parts are much larger)
        out.append(m)
    return out


#: enclosed holes up to this fraction of a silhouette's area are filled by ``fill_holes`` (shadows and
#: specular cut-outs inside the object); larger ones are kept (see-through gaps, e.g. between the columns of
#: the Middlebury temple: about 10 % of its silhouette each)
HOLE_FILL_FRACTION = 0.05


def _enclosed_holes(mask: np.ndarray):
    """Labels and areas of the background components of ``mask`` that do not touch the image border."""
    import cv2

    n, lab, stats, _ = cv2.connectedComponentsWithStats((~mask).astype(np.uint8), connectivity=4)
    border = np.zeros(n, bool)
    border[np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))] = True
    border[0] = True  # label 0 is the object itself
    return lab, stats[:, cv2.CC_STAT_AREA], border


def hole_fraction(mask: np.ndarray, *, max_fraction: float = HOLE_FILL_FRACTION) -> float:
    """Share of a silhouette's area in enclosed holes of at most ``max_fraction`` of that area each.

    Holes enclosed by the object are what a luma threshold cuts out of a dark object (its shadows); a clean
    silhouette of a solid object has none (large see-through gaps are not counted). Used as the silhouette
    quality check of ``stereo hull``.

    Parameters
    ----------
    mask
        Boolean ``(H, W)`` silhouette.
    max_fraction
        Largest hole (fraction of the silhouette's area) counted.

    Returns
    -------
    float in [0, 1]: summed area of those holes over the silhouette's area (0 for an empty silhouette).
    """
    m = np.asarray(mask, bool)
    area = int(m.sum())
    if area == 0:
        return 0.0
    _, areas, border = _enclosed_holes(m)
    small = ~border & (areas <= max_fraction * area)
    return float(areas[small].sum()) / area


def refine_silhouettes(masks: Sequence[np.ndarray], *, close: int = 0, fill_holes: bool = False,
                       max_fraction: float = HOLE_FILL_FRACTION) -> list[np.ndarray]:
    """Morphological closing and hole filling of silhouettes.

    Parameters
    ----------
    masks
        Boolean ``(H, W)`` silhouettes.
    close
        Radius in pixels of the closing (dilation then erosion with a disc of diameter ``2 close + 1``):
        joins the object across cracks and thin shadow lines up to ``2 close`` pixels wide; 0 = off.
    fill_holes
        Fill the enclosed holes of at most ``max_fraction`` of the silhouette's area.
    max_fraction
        See ``fill_holes``.

    Returns
    -------
    list of boolean ``(H, W)`` silhouettes.
    """
    import cv2

    close = check_int(close, "close", minimum=0, maximum=256)
    max_fraction = check_float(max_fraction, "max_fraction", minimum=0.0, maximum=1.0)
    out = []
    for m in masks:
        m = np.asarray(m, bool)
        if close > 0:
            k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * close + 1, 2 * close + 1))
            pad = close + 1  # closing near the border: pad with background so the border does not grow
            u8 = np.pad(m.astype(np.uint8), pad)
            u8 = cv2.morphologyEx(u8, cv2.MORPH_CLOSE, k)
            m = u8[pad:-pad, pad:-pad].astype(bool)
        if fill_holes and m.any():
            lab, areas, border = _enclosed_holes(m)
            small = ~border & (areas <= max_fraction * m.sum())
            m = m | small[lab]
        out.append(m)
    return out


def _distance_maps(masks: list[np.ndarray]):
    import cv2

    hmax = max(m.shape[0] for m in masks)
    wmax = max(m.shape[1] for m in masks)
    sd = np.full((len(masks), hmax, wmax), -1e4, np.float32)
    sizes = np.zeros((len(masks), 2), np.int64)
    for i, m in enumerate(masks):
        u8 = m.astype(np.uint8)
        din = cv2.distanceTransform(u8, cv2.DIST_L2, 5)
        dout = cv2.distanceTransform(1 - u8, cv2.DIST_L2, 5)
        # zero on the pixel edge between a silhouette pixel and a background pixel
        s = np.where(m, din - 0.5, -(dout - 0.5)).astype(np.float32)
        if not m.any():
            s[:] = -1e4
        elif m.all():
            s[:] = 1e4
        sd[i, : m.shape[0], : m.shape[1]] = s
        sizes[i] = m.shape
    return sd, sizes


def _cam_rows(cams: list[Camera]) -> np.ndarray:
    return np.stack([np.concatenate([[c.K[0, 0], c.K[1, 1], c.K[0, 2], c.K[1, 2]], c.R.reshape(-1), c.t])
                     for c in cams]).astype(np.float64)


def _initial_bbox(cams: list[Camera]) -> tuple[np.ndarray, np.ndarray]:
    """A box around the point nearest to all optical axes, as large as the smallest field of view there."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for c in cams:
        d = c.R[2]  # optical axis (world)
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ c.center
    if len(cams) < 2 or np.linalg.cond(A) > 1e8:
        raise InputError("cannot infer the object's bounds from the cameras (their optical axes do not "
                         "converge); pass bbox")
    x = np.linalg.solve(A, b)
    rad = np.inf
    for c in cams:
        dist = float(np.linalg.norm(x - c.center))
        half = math.hypot(c.width, c.height) / (2 * min(c.K[0, 0], c.K[1, 1]))
        rad = min(rad, dist * half)
    return x - rad, x + rad


#: bytes per cell on the finest level's boundary: the cell lists of the refinement (~60), the mesh of its
#: ~2 triangles (marching cubes output, compaction and normals, ~300); the corner evaluation works in chunks
_BOUNDARY_BYTES = 400
#: cells whose corners are evaluated together (bounds that stage to about 100 MB)
_CORNER_CHUNK = 1 << 18
#: bytes per grid point: the grid (float32), its padded copy for marching cubes and skimage's work arrays
_GRID_BYTES = 4 * 3
#: the surface assumed up front: twice the area of the box's faces, in cells (a convex hull has at most
#: that area once; the exact boundary is checked again before each allocation)
_SURFACE_FACTOR = 2.0


def _grid_dims(lo, hi, resolution: int) -> tuple[np.ndarray, float]:
    ext = np.asarray(hi, np.float64) - np.asarray(lo, np.float64)
    h = float(ext.max()) / resolution
    return np.maximum(1, np.ceil(ext / h - 1e-9).astype(np.int64)), h


def _hull_bytes(dims, n_cameras: int, image_pixels: int, boundary_cells: float | None = None) -> float:
    d = np.asarray(dims, np.float64) + 1
    if boundary_cells is None:
        boundary_cells = _SURFACE_FACTOR * 2 * (d[0] * d[1] + d[1] * d[2] + d[0] * d[2])
    return float(np.prod(d)) * _GRID_BYTES + boundary_cells * _BOUNDARY_BYTES + n_cameras * image_pixels * 12 \
        + _CORNER_CHUNK * 8 * 60


def estimate_hull_memory(cameras, *, resolution: int = 128, bbox=None) -> float:
    """Bytes of memory :func:`visual_hull` needs at most for these cameras (before any image is read).

    Parameters
    ----------
    cameras : sequence of Camera
        The views (their image sizes give the distance maps' memory).
    resolution : int
        Cells along the longest side of the box.
    bbox : ((xmin, ymin, zmin), (xmax, ymax, zmax)) or None
        The box carved; None = a cube of ``resolution`` cells (the largest grid an estimated box can give;
        :func:`visual_hull` checks its real grid again once the box is found, before allocating it).

    Returns
    -------
    float
        The estimate: grid points x 12 bytes (the grid, its padded copy, marching cubes' work) plus a surface
        of twice the box's face area in cells x 400 bytes (cell lists, mesh) plus the distance maps; the
        boundary found while carving is checked again before each allocation. ``bench/bench_memory.py hull``
        prints measured peaks against it.
    """
    res = check_int(resolution, "resolution", minimum=4, maximum=2048)
    cams = list(cameras.values()) if isinstance(cameras, Mapping) else list(cameras)
    if bbox is None:
        dims = np.array([res, res, res], np.int64)
    else:
        lo, hi = check_bbox(bbox)
        dims, _ = _grid_dims(lo, hi, res)
    pix = max((int(c.width) * int(c.height) for c in cams), default=0)
    return _hull_bytes(dims, len(cams), pix)


def check_hull_memory(cameras, *, resolution: int = 128, bbox=None) -> None:
    """Refuse before any work a visual hull that :func:`estimate_hull_memory` says does not fit.

    Parameters
    ----------
    cameras : sequence of Camera
        The views.
    resolution : int
        Cells along the longest side of the box.
    bbox : ((xmin, ymin, zmin), (xmax, ymax, zmax)) or None
        The box carved (None: a cube of ``resolution`` cells).

    Raises
    ------
    ResourceError
        With the estimate and the available memory.
    """
    res = check_int(resolution, "resolution", minimum=4, maximum=2048)
    check_memory(estimate_hull_memory(cameras, resolution=res, bbox=bbox),
                 f"the visual hull at resolution {res}", hint="use a smaller --resolution (resolution=)")


def _carve(cams, sd, sizes, lo, hi, resolution):
    """Coarse-to-fine classification on a grid of ``resolution`` cells along the longest side."""
    from . import _hull_nb as K

    dims, h = _grid_dims(lo, hi, resolution)
    what = f"visual hull grid {dims[0]}x{dims[1]}x{dims[2]}"
    hint = "use a smaller resolution"
    check_memory(_hull_bytes(dims, len(cams), int(sizes.prod(axis=1).max()) if len(sizes) else 0), what, hint=hint)
    grid = np.full(tuple(dims + 1), -_BIG, np.float32)
    camr = _cam_rows(cams)
    L = max(0, int(math.floor(math.log2(max(1, resolution / 8)))))
    scale = 1 << L
    cdims = -(-dims // scale)
    cells = np.stack(np.meshgrid(*[np.arange(n) for n in cdims], indexing="ij"), -1).reshape(-1, 3).astype(np.int64)
    boundary = cells
    for lev in range(L + 1):
        cs = h * scale
        centers = lo + (boundary + 0.5) * cs
        cls = np.empty(len(boundary), np.int8)
        if len(boundary):
            K.classify_cells(np.ascontiguousarray(centers), 0.5 * cs, camr, sd, sizes, cls)
        inside = boundary[cls == 2]
        if len(inside):
            K.fill_cells(grid, np.ascontiguousarray(inside), scale, _BIG)
        undecided = boundary[cls == 1]
        if scale == 1:
            boundary = undecided
            break
        scale //= 2
        # the finest boundary and its mesh are known to be at most 8x the cells left undecided here
        check_memory(float(len(undecided)) * 8 * _BOUNDARY_BYTES, what, hint=hint)
        kids = (undecided[:, None, :] * 2 + np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])[None])
        kids = kids.reshape(-1, 3)
        kids = kids[(kids * scale < dims).all(axis=1)]
        boundary = kids
    # exact f at the corners of the finest undecided cells
    n_eval = 0
    offsets = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])[None]
    flat = grid.reshape(-1)
    for s in range(0, len(boundary), _CORNER_CHUNK):  # in chunks: the corner lists stay ~100 MB
        corners = (boundary[s:s + _CORNER_CHUNK, None, :] + offsets).reshape(-1, 3)
        lin = np.unique(np.ravel_multi_index(corners.T, grid.shape))
        del corners
        pts = np.stack(np.unravel_index(lin, grid.shape), -1)
        vals = np.empty(len(pts), np.float64)
        K.evaluate_points(np.ascontiguousarray(lo + pts * h), camr, sd, sizes, vals)
        flat[lin] = np.clip(vals, -_BIG, _BIG).astype(np.float32)
        n_eval += len(pts)
    return grid, h, n_eval


def visual_hull(cameras, silhouettes, *, resolution: int = 128, bbox=None, margin: float = 0.05) -> HullResult:
    """Visual hull of posed silhouettes, meshed with marching cubes.

    Parameters
    ----------
    cameras : sequence of Camera or mapping name -> Camera
        The views (:class:`~stereo.geometry.camera.Camera`, ``x_cam = R @ x_world + t``).
    silhouettes : sequence or mapping of (H, W) arrays
        One mask per camera, in the same order (or a mapping with the same names), of the camera's size;
        non-zero (or True) = object; a 3-channel mask is averaged first.
    resolution : int, default 128
        Cells along the longest side of the box, in [4, 2048]; the grid spacing is ``longest side /
        resolution`` (cubic voxels).
    bbox : ((xmin, ymin, zmin), (xmax, ymax, zmax)), optional
        Box to carve, world units. Default: found by a first pass at resolution 32 inside a box around the
        point the optical axes converge to, enlarged by two coarse cells and ``margin``.
    margin : float, default 0.05
        Fraction of the found box's size added on each side (only when ``bbox`` is None).

    Returns
    -------
    HullResult
        ``values`` float32 ``(nx+1, ny+1, nz+1)`` (``f`` in pixels, >= 0 inside), ``mesh`` (its zero level,
        vertices float32 (V, 3) in world units, outward normals), grid ``origin`` and ``voxel_size``,
        ``options`` and ``timings``.

    Raises
    ------
    InputError
        When cameras and silhouettes do not pair up (count, names, sizes), every silhouette is empty, the box
        cannot be inferred (fewer than two cameras or non-converging axes), or the hull is empty.
    ResourceError
        When the grid would not fit in the available memory.

    Examples
    --------
    >>> import numpy as np
    >>> from stereo.fusion.synthetic import orbit_cameras, sphere_depth
    >>> cams = orbit_cameras(4, radius=2.5, width=48, height=36)
    >>> sil = [np.isfinite(sphere_depth(c, (0, 0, 0), 0.5)) for c in cams]
    >>> hull = visual_hull(cams, sil, resolution=16)
    >>> bool(hull.volume() > 4 / 3 * np.pi * 0.5 ** 3)   # the hull contains the sphere
    True
    >>> sorted(hull.timings)
    ['bbox', 'carve', 'mesh', 'silhouettes', 'total']
    """
    t_all = time.perf_counter()
    res = check_int(resolution, "resolution", minimum=4, maximum=2048)
    cams, masks = _pairs(cameras, silhouettes)
    if not any(m.any() for m in masks):
        raise InputError("every silhouette is empty: nothing to reconstruct (check the masks or threshold)")
    sd, sizes = _distance_maps(masks)
    t_bbox = time.perf_counter()
    if bbox is None:
        lo, hi = _initial_bbox(cams)
        g, h, _ = _carve(cams, sd, sizes, lo, hi, 32)
        occ = np.argwhere(g >= 0)
        if len(occ) == 0:
            raise InputError("the visual hull is empty: the silhouettes have no common 3D region "
                             "(check cameras and masks)")
        lo2 = lo + occ.min(0) * h - 2 * h
        hi2 = lo + occ.max(0) * h + 2 * h
        pad = margin * (hi2 - lo2)
        lo, hi = lo2 - pad, hi2 + pad
    else:
        lo, hi = check_bbox(bbox)
    t_carve = time.perf_counter()
    grid, h, n_eval = _carve(cams, sd, sizes, lo, hi, res)
    if not (grid >= 0).any():
        raise InputError("the visual hull is empty: the silhouettes have no common 3D region inside the bbox")
    # marching cubes: a padded copy of the grid and its work arrays, a mesh of about 2 triangles per cell
    check_memory(grid.size * (_GRID_BYTES - 4) + n_eval * _BOUNDARY_BYTES, "meshing the visual hull",
                 hint="use a smaller resolution")
    t_mesh = time.perf_counter()
    mesh = hull_mesh(grid, lo, h)
    t_end = time.perf_counter()
    options = dict(resolution=res, margin=margin, bbox=(tuple(map(float, lo)), tuple(map(float, hi))),
                   bbox_source="given" if bbox is not None else "estimated", voxel_size=float(h))
    timings = {"silhouettes": t_bbox - t_all, "bbox": t_carve - t_bbox if bbox is None else 0.0,
               "carve": t_mesh - t_carve, "mesh": t_end - t_mesh, "total": t_end - t_all}
    return HullResult(mesh, grid, lo.copy(), h, (lo.copy(), lo + (np.array(grid.shape) - 1) * h), n_eval,
                      options, timings)


def hull_mesh(values: np.ndarray, origin, spacing: float, *, level: float = 0.0) -> Mesh:
    """Marching cubes of an inside-positive grid, padded so the surface is closed at the grid's border.

    Parameters
    ----------
    values : (nx, ny, nz) array
        Samples at ``origin + (i, j, k) * spacing``; above ``level`` = inside.
    origin : (3,) array_like
        World position of sample ``(0, 0, 0)``.
    spacing : float
        Grid spacing (world units).
    level : float, default 0
        Iso-level of the surface.

    Returns
    -------
    Mesh
        Vertices float32 (V, 3) in world units, faces int32 (F, 3) wound counter-clockwise seen from
        outside, unit outward normals float32 (V, 3), no colours; empty when ``values`` never crosses
        ``level``.
    """
    v = np.pad(values, 1, constant_values=-_BIG)
    verts, faces = marching_cubes_grid(v, None, level=level, spacing=spacing,
                                       origin=np.asarray(origin, np.float64) - spacing, inside_positive=True)
    verts, faces, _ = compact(verts, faces)
    return Mesh(verts.astype(np.float32), faces.astype(np.int32), None, vertex_normals(verts, faces))


def project_mesh_mask(mesh: Mesh, camera: Camera) -> np.ndarray:
    """Pixels whose centres the mesh's projected triangles cover.

    Parameters
    ----------
    mesh : Mesh
        Triangle mesh in world coordinates; triangles with a vertex at or behind the camera plane (z <= 0)
        are skipped.
    camera : Camera
        The view to project into.

    Returns
    -------
    (camera.height, camera.width) bool
        True where a triangle covers the pixel centre (all False for a mesh without faces).
    """
    from . import _hull_nb as K

    out = np.zeros((camera.height, camera.width), np.uint8)
    if mesh.n_faces == 0:
        return out.astype(bool)
    uv, z = camera.project(mesh.vertices.astype(np.float64))
    tri = np.ascontiguousarray(mesh.faces[(z[mesh.faces] > 0).all(axis=1)].astype(np.int64))
    K.rasterize_triangles(np.ascontiguousarray(uv), tri, out)
    return out.astype(bool)


def silhouette_iou(mesh: Mesh, cameras: Sequence[Camera], silhouettes: Sequence[np.ndarray]) -> np.ndarray:
    """Intersection over union of each view's silhouette and the projected mesh.

    Parameters
    ----------
    mesh : Mesh
        The reconstructed surface (world coordinates).
    cameras : sequence of Camera or mapping name -> Camera
        The views.
    silhouettes : sequence or mapping of (H, W) arrays
        One mask per camera (non-zero = object), paired with the cameras as in :func:`visual_hull`.

    Returns
    -------
    (n_views,) float64
        IoU in [0, 1] per view (1 when both the silhouette and the projection are empty).
    """
    cams, masks = _pairs(cameras, silhouettes)
    out = []
    for c, m in zip(cams, masks):
        p = project_mesh_mask(mesh, c)
        union = (p | m).sum()
        out.append((p & m).sum() / union if union else 1.0)
    return np.array(out)


__all__ = ["visual_hull", "HullResult", "estimate_hull_memory", "check_hull_memory", "silhouettes_from_threshold",
           "project_mesh_mask", "silhouette_iou", "refine_silhouettes", "hole_fraction", "HOLE_FILL_FRACTION",
           "hull_mesh"]
