"""Pictures of meshes and point clouds: z-buffered triangles (shaded) or splatted points, from any camera.

Meshes are drawn as triangles with perspective-correct interpolation of depth and vertex colour, and
points as flat discs facing the camera (their world radius projected: ``r f / z`` pixels, at least the
nearest pixel). Shading is a headlight (a light at the camera centre): ``ambient + (1 - ambient) |n . l|``
with ``l`` the unit vector from the vertex to the camera (two-sided: meshes whose faces are wound either
way look alike), evaluated at the vertices and interpolated (Gouraud shading; Gouraud, IEEE Trans.
Computers 20(6), 1971). Vertex normals come from the PLY file or, for meshes without them, from the
area-weighted face normals. The z-buffer is Catmull's (PhD thesis, Utah, 1974); the rasteriser uses edge
functions over each triangle's bounding box (Pineda, SIGGRAPH 1988).

Colour modes (:data:`COLOR_MODES`): ``auto`` (the file's vertex colours if it has them, else grey),
``rgb`` (the vertex colours; refused when the file has none), ``gray`` (grey, shaded), ``normal`` (the
camera-frame normal as a colour, unshaded: red = right, green = up, blue = towards the viewer).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import check_choice, check_float, check_int, check_memory
from ..errors import InputError
from ..geometry.camera import Camera

#: colour mode -> description
COLOR_MODES = {
    "auto": "vertex colours if the model has them, else grey; shaded",
    "rgb": "vertex colours (the model must have them); shaded",
    "gray": "grey, shaded",
    "normal": "camera-frame normals as colours (red right, green up, blue towards the viewer), unshaded",
}
#: primitive -> description
MODES = {
    "auto": "triangles when the model has faces, else points",
    "mesh": "triangles (the model must have faces)",
    "points": "splatted vertices",
}
GRAY = 200.0
AMBIENT = 0.3


@dataclass
class RenderResult:
    """A rendered view.

    Attributes
    ----------
    image : ndarray, (H, W, 3) uint8
        RGB picture; the background colour where nothing was drawn.
    depth : ndarray, (H, W) float32
        Camera-frame z of the nearest surface (world units), NaN where nothing was drawn.
    camera : Camera
        The camera of the picture.
    options : dict
        Settings used: ``mode`` (mesh / points), ``color``, ``point_radius`` (world units, points only),
        ``supersample``, ``background``, ``shading`` and the counts drawn.
    timings : dict of str to float
        Seconds: ``prepare`` (projection, shading), ``raster``, ``total``.
    """

    image: np.ndarray
    depth: np.ndarray
    camera: Camera
    options: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def coverage(self) -> float:
        """Share of the pixels where something was drawn."""
        return float(np.isfinite(self.depth).mean())


# ------------------------------------------------------------------------------------------- checks
def _as_points(a: Any, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name} must have shape (N, 3), got {arr.shape}")
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"{name} must be numeric, got dtype {arr.dtype}")
    return arr.astype(np.float64)


def _check_model(vertices, colors, normals):
    v = _as_points(vertices, "vertices")
    if v.shape[0] == 0:
        raise InputError("the model has no vertices")
    n = v.shape[0]
    c = None if colors is None else _as_points(colors, "colors")
    if c is not None and c.shape[0] != n:
        raise InputError(f"colors must have one row per vertex ({n}), got {c.shape[0]}")
    nr = None if normals is None else _as_points(normals, "normals")
    if nr is not None and nr.shape[0] != n:
        raise InputError(f"normals must have one row per vertex ({n}), got {nr.shape[0]}")
    return v, c, nr


def _background(bg) -> np.ndarray:
    b = np.asarray(bg, dtype=np.float64).reshape(-1)
    if b.size == 1:
        b = np.repeat(b, 3)
    if b.size != 3 or not np.isfinite(b).all() or b.min() < 0 or b.max() > 255:
        raise InputError(f"background must be an RGB triple (or one grey level) in [0, 255], got {bg!r}")
    return b


def _check_common(vertices, colors, normals, camera, color, supersample, background):
    """The checks both drawing functions share: model arrays, camera, colour mode, supersampling, background."""
    v, c, nr = _check_model(vertices, colors, normals)
    if not isinstance(camera, Camera):
        raise InputError(f"camera must be a stereo.geometry.camera.Camera, got {type(camera).__name__}")
    color_mode = check_choice(color, "color", {k: k for k in COLOR_MODES})
    ss = check_int(supersample, "supersample", minimum=1, maximum=8)
    return v, c, nr, camera, color_mode, ss, _background(background)


# ------------------------------------------------------------------------------------------ shading
def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals of a triangle mesh (unit length; zero for unused vertices).

    Parameters
    ----------
    vertices : ndarray, (N, 3)
    faces : ndarray, (F, 3) int

    Returns
    -------
    ndarray, (N, 3) float64
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = twice the area
    idx = f.T.ravel()  # the faces' first, second, third vertices
    n = np.stack([np.bincount(idx, weights=np.tile(fn[:, j], 3), minlength=len(v)) for j in range(3)], axis=1)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)


def _vertex_rgb(v, colors, normals, camera: Camera, color: str, shading: bool) -> np.ndarray:
    """Per-vertex RGB (float64 0..255) after the colour mode and headlight shading."""
    if color == "rgb" and colors is None:
        raise InputError("color 'rgb' needs vertex colours, and the model has none; use auto, gray or normal")
    if color == "normal" and normals is None:
        raise InputError("color 'normal' needs normals, and the model has none (points without normals)")
    n = None
    if normals is not None:
        nf = np.where(np.isfinite(normals).all(axis=1, keepdims=True), normals, 0.0)  # bad normals: unlit
        ln = np.linalg.norm(nf, axis=1, keepdims=True)
        n = np.divide(nf, ln, out=np.zeros_like(nf), where=ln > 0)
        to_cam = camera.center - v
        lt = np.linalg.norm(to_cam, axis=1, keepdims=True)
        to_cam = np.divide(to_cam, lt, out=np.zeros_like(to_cam), where=lt > 0)
        cos = np.einsum("ij,ij->i", n, to_cam)
    if color == "normal":
        facing = np.where(cos < 0, -1.0, 1.0)[:, None]
        nc = (n * facing) @ camera.R.T  # camera frame: x right, y down, z forward
        return (nc * np.array([1.0, -1.0, -1.0]) * 0.5 + 0.5) * 255.0
    if color in ("auto", "rgb") and colors is not None:
        rgb = np.clip(colors, 0, 255).astype(np.float64)
    else:
        rgb = np.full(v.shape, GRAY)
    if shading and n is not None:
        rgb = rgb * (AMBIENT + (1.0 - AMBIENT) * np.abs(cos))[:, None]
    return rgb


def point_spacing(points: Any) -> float:
    """Typical distance between neighbouring points of a sampled surface, from voxel occupancy.

    With voxels of side ``h`` much larger than the spacing ``s``, a surface crosses about ``A / h^2``
    voxels and holds ``A / s^2`` points, so ``s = h sqrt(occupied / N)``. ``h`` is ``8 / sqrt(N)`` (at most
    1/4) of the largest extent between the 1st and 99th percentiles (robust to stray points): about 64
    points per occupied voxel on a surface.

    Parameters
    ----------
    points : array_like, (N, 3)

    Returns
    -------
    float
        In world units; at most ``h`` (so sparse clouds get discs of at most one voxel).
    """
    p = _as_points(points, "points")
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) < 2:
        return 1.0
    lo, hi = np.percentile(p, [1.0, 99.0], axis=0)
    frac = min(0.25, 8.0 / math.sqrt(len(p)))
    h = float((hi - lo).max()) * frac
    if not h > 0:
        h = float((p.max(axis=0) - p.min(axis=0)).max()) * frac
    if not h > 0:
        return 1.0
    keys = np.floor((p - p.min(axis=0)) / h).astype(np.int64)
    occ = len(np.unique(keys, axis=0))
    return min(h, h * math.sqrt(occ / len(p)))


# ----------------------------------------------------------------------------------------- drawing
def _triangles(faces: np.ndarray, n: int) -> np.ndarray:
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] < 3:
        raise InputError(f"faces must have shape (F, K) with K >= 3, got {f.shape}")
    if f.size and not np.issubdtype(f.dtype, np.integer):
        raise InputError(f"faces must hold integer vertex indices, got dtype {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= n):
        raise InputError(f"faces must index vertices in [0, {n}), got indices {f.min()}..{f.max()}")
    k = f.shape[1]
    if k > 3:  # fan: (0, j, j + 1)
        f = np.concatenate([f[:, [0, j, j + 1]] for j in range(1, k - 1)])
    return np.ascontiguousarray(f, dtype=np.int32)


def clip_near(xyz: np.ndarray, attr: np.ndarray, faces: np.ndarray, near: float):
    """Clip triangles against the plane ``z = near`` of the camera frame (Sutherland & Hodgman, CACM 1974,
    with one plane): a triangle with one vertex behind becomes a quad (two triangles), one with two behind a
    smaller triangle, one with three is dropped. New vertices lie on the cut edges, with their attributes
    interpolated linearly along them (exact for attributes linear in space).

    Parameters
    ----------
    xyz : ndarray, (N, 3)
        Camera-frame vertices.
    attr : ndarray, (N, A)
        Per-vertex attributes (e.g. colours).
    faces : ndarray, (F, 3) int
    near : float

    Returns
    -------
    tuple
        ``(xyz (N', 3), attr (N', A), faces (F', 3) int32)``: the input vertices followed by the new ones,
        every face with all its vertices at ``z >= near``.
    """
    f = np.asarray(faces, dtype=np.int64)
    front = xyz[f, 2] >= near
    nf = front.sum(axis=1)
    parts = [f[nf == 3]]
    new_x, new_a = [xyz], [attr]
    count = [len(xyz)]

    def cut(p, q):  # vertices on the edges p -> q (p, q index arrays), at z = near
        zp, zq = xyz[p, 2], xyz[q, 2]
        t = ((near - zp) / (zq - zp))[:, None]
        idx = count[0] + np.arange(len(p))
        new_x.append(xyz[p] + t * (xyz[q] - xyz[p]))
        new_a.append(attr[p] + t * (attr[q] - attr[p]))
        count[0] += len(p)
        return idx

    for n_front, pick in ((2, np.argmin), (1, np.argmax)):
        sel = f[nf == n_front]
        if not len(sel):
            continue
        k = pick(xyz[sel, 2] >= near, axis=1)  # the lone vertex: behind (2 in front) or in front (1)
        rows = np.arange(len(sel))
        a, b, c = sel[rows, k], sel[rows, (k + 1) % 3], sel[rows, (k + 2) % 3]  # a -> b -> c keeps the winding
        ab, ca = cut(a, b), cut(c, a)
        if n_front == 2:  # a behind: the quad ab, b, c, ca
            parts += [np.stack([ab, b, c], 1), np.stack([ab, c, ca], 1)]
        else:  # only a in front: the triangle a, ab, ca
            parts.append(np.stack([a, ab, ca], 1))
    return (np.concatenate(new_x), np.concatenate(new_a),
            np.ascontiguousarray(np.concatenate(parts), dtype=np.int32))


def _near(xyz: np.ndarray) -> float:
    finite = xyz[np.isfinite(xyz).all(axis=1)]
    if len(finite) == 0:
        return 1e-9
    ext = float(np.abs(finite).max())
    return max(1e-6 * ext, 1e-12)


def _finish(depth, image, bg, ss, camera, options, timings, t0) -> RenderResult:
    hit = np.isfinite(depth)
    img = np.where(hit[..., None], image, bg.astype(np.float32))
    if ss > 1:
        import cv2

        h, w = camera.height, camera.width
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        d = np.where(hit, depth, np.inf).reshape(h, ss, w, ss).min(axis=(1, 3))
    else:
        d = np.where(hit, depth, np.inf)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    dep = np.where(np.isfinite(d), d, np.nan).astype(np.float32)
    timings["total"] = time.perf_counter() - t0
    return RenderResult(out, dep, camera, options, timings)


def _buffers(camera: Camera):
    h, w = camera.height, camera.width
    check_memory(h * w * 28.0, f"a {w}x{h} render", hint="use a smaller size or supersample")
    depth = np.full((h, w), np.inf)
    image = np.zeros((h, w, 3), np.float32)
    return depth, image


def render_mesh(vertices: Any, faces: Any, camera: Camera, *, colors: Any = None, normals: Any = None,
                color: str = "auto", shading: bool = True, background: Any = (255, 255, 255),
                supersample: int = 1) -> RenderResult:
    """Draw a triangle (or polygon) mesh seen by ``camera``, with a z-buffer.

    Parameters
    ----------
    vertices : array_like, (N, 3)
        World coordinates; faces touching a non-finite vertex are skipped.
    faces : array_like, (F, K) int
        Vertex indices; polygons (K > 3) are split into fans of triangles.
    camera : Camera
        The viewpoint and image size.
    colors : array_like, (N, 3), optional
        Vertex colours, 0..255.
    normals : array_like, (N, 3), optional
        Vertex normals; default: area-weighted face normals.
    color : str
        One of :data:`COLOR_MODES`.
    shading : bool
        Headlight shading (see the module docstring).
    background : sequence of 3 floats or float
        RGB (or grey) of the pixels nothing covers.
    supersample : int
        Draw at ``supersample`` times the size and average the colours down (anti-aliasing); the depth
        of a pixel is then the nearest of its samples.

    Returns
    -------
    RenderResult
        ``image`` (H, W, 3) uint8, ``depth`` (H, W) float32 (NaN = background).
    """
    t0 = time.perf_counter()
    v, c, nr, cam, color_mode, ss, bg = _check_common(vertices, colors, normals, camera, color, supersample,
                                                      background)
    f = _triangles(faces, len(v))
    finite = np.isfinite(v).all(axis=1)
    if not finite.all():
        f = f[finite[f].all(axis=1)]
        v = np.where(finite[:, None], v, 0.0)
    if nr is None and len(f):
        nr = vertex_normals(v, f)
    rgb = _vertex_rgb(v, c, nr, cam, color_mode, shading)
    rc = cam.scaled(ss) if ss > 1 else cam
    xyz = rc.world_to_camera(v)
    xyz, rgb, f = clip_near(xyz, rgb, f, _near(xyz))
    z = np.ascontiguousarray(xyz[:, 2])
    with np.errstate(divide="ignore", invalid="ignore"):
        uvw = xyz @ rc.K.T
        uv = np.ascontiguousarray(uvw[:, :2] / uvw[:, 2:3])
    uv[~np.isfinite(uv)] = 0.0  # vertices of no remaining face (behind the camera)
    depth, image = _buffers(rc)
    t1 = time.perf_counter()
    from ._raster_nb import raster_mesh

    raster_mesh(uv, z, np.ascontiguousarray(rgb), f, depth, image)
    t2 = time.perf_counter()
    options = {"mode": "mesh", "color": color_mode, "shading": bool(shading), "supersample": ss,
               "background": tuple(float(x) for x in bg), "faces": int(len(f)), "vertices": int(len(v))}
    return _finish(depth, image, bg, ss, cam, options, {"prepare": t1 - t0, "raster": t2 - t1}, t0)


def render_points(points: Any, camera: Camera, *, colors: Any = None, normals: Any = None,
                  radius: float | None = None, color: str = "auto", shading: bool = True,
                  background: Any = (255, 255, 255), supersample: int = 1) -> RenderResult:
    """Draw a point cloud seen by ``camera``: each point a flat disc facing the camera, z-buffered.

    Parameters
    ----------
    points : array_like, (N, 3)
        World coordinates; non-finite points are skipped.
    camera : Camera
        The viewpoint and image size.
    colors : array_like, (N, 3), optional
        Point colours, 0..255.
    normals : array_like, (N, 3), optional
        Point normals (for shading and ``color="normal"``); without them points are not shaded.
    radius : float, optional
        Disc radius in world units; default: the :func:`point_spacing` of the cloud (discs of
        neighbouring points overlap, so a sampled surface shows no holes).
    color, shading, background, supersample
        As in :func:`render_mesh`.

    Returns
    -------
    RenderResult
        ``image`` (H, W, 3) uint8, ``depth`` (H, W) float32 (NaN = background); ``options["point_radius"]``
        is the radius used.
    """
    t0 = time.perf_counter()
    v, c, nr, cam, color_mode, ss, bg = _check_common(points, colors, normals, camera, color, supersample,
                                                      background)
    finite = np.isfinite(v).all(axis=1)
    if not finite.all():
        v, c = v[finite], None if c is None else c[finite]
        nr = None if nr is None else nr[finite]
    if len(v) == 0:
        raise InputError("the model has no finite vertex")
    r = point_spacing(v) if radius is None else check_float(radius, "radius", minimum=0.0, strict_min=True)
    rgb = np.ascontiguousarray(_vertex_rgb(v, c, nr, cam, color_mode, shading))
    rc = cam.scaled(ss) if ss > 1 else cam
    xyz = rc.world_to_camera(v)
    z = np.ascontiguousarray(xyz[:, 2])
    near = _near(xyz)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv, _ = rc.project(v)
        rad = r * rc.K[0, 0] / z
    ok = z >= near
    uv = np.ascontiguousarray(np.where(ok[:, None], uv, 0.0))
    rad = np.ascontiguousarray(np.where(ok, rad, 0.0))
    depth, image = _buffers(rc)
    t1 = time.perf_counter()
    from ._raster_nb import splat_points

    splat_points(uv, z, rad, rgb, near, depth, image)
    t2 = time.perf_counter()
    options = {"mode": "points", "color": color_mode, "shading": bool(shading and nr is not None),
               "supersample": ss, "background": tuple(float(x) for x in bg), "point_radius": float(r),
               "points": int(len(v))}
    return _finish(depth, image, bg, ss, cam, options, {"prepare": t1 - t0, "raster": t2 - t1}, t0)


def load_model(path: str | os.PathLike):
    """Read a PLY model for rendering; refuses files without vertices.

    Parameters
    ----------
    path : str or path-like
        PLY file (as written by ``stereo fuse``, ``stereo hull``, ``stereo sweep --ply``).

    Returns
    -------
    stereo.io.ply.PlyData
        ``points`` (N, 3) float32, ``colors`` (N, 3) uint8 or None, ``normals`` or None, ``faces`` or None.
    """
    from ..io.ply import read_ply

    model = read_ply(path)
    if len(model.points) == 0:
        raise InputError(f"PLY file {str(Path(path))!r} has no vertices: nothing to render")
    return model


def render(model: Any, camera: Camera, *, mode: str = "auto", **kwargs) -> RenderResult:
    """Render a model (a PLY path or :class:`~stereo.io.ply.PlyData`) as a mesh or as points.

    Parameters
    ----------
    model : str, path-like or PlyData
        The model; a path is read with :func:`load_model`.
    camera : Camera
        Viewpoint and image size (e.g. from :func:`stereo.render.orbit_camera` or a camera file).
    mode : str
        One of :data:`MODES`.
    **kwargs
        ``color``, ``shading``, ``background``, ``supersample`` and, for points, ``radius``: see
        :func:`render_mesh` and :func:`render_points`.

    Returns
    -------
    RenderResult

    Examples
    --------
    >>> import numpy as np
    >>> from stereo.render import orbit_camera, render
    >>> from stereo.io.ply import PlyData
    >>> square = PlyData(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32), None, None,
    ...                  np.array([[0, 1, 2, 3]], np.int32))
    >>> res = render(square, orbit_camera(square.points, azimuth=0, elevation=0, up="y", size=(64, 48),
    ...                                   distance=3))
    >>> res.image.shape, bool(np.isfinite(res.depth[24, 32]))
    ((48, 64, 3), True)
    """
    from ..io.ply import PlyData

    m = model if isinstance(model, PlyData) else load_model(model)
    if len(m.points) == 0:
        raise InputError("the model has no vertices: nothing to render")
    kind = check_choice(mode, "mode", {k: k for k in MODES})
    has_faces = m.faces is not None and len(m.faces) > 0
    if kind == "mesh" and not has_faces:
        raise InputError("mode 'mesh' needs faces, and the model has none (a point cloud); use points")
    if kind == "mesh" or (kind == "auto" and has_faces):
        if kwargs.pop("radius", None) is not None:
            raise InputError("radius applies to points, and the model is drawn as a mesh; use mode='points'")
        return render_mesh(m.points, m.faces, camera, colors=m.colors, normals=m.normals, **kwargs)
    return render_points(m.points, camera, colors=m.colors, normals=m.normals, **kwargs)
