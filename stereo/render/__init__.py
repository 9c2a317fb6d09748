"""stereo.render: pictures of meshes and point clouds (what ``fuse``, ``hull`` and ``sweep --ply`` write).

- :func:`render` (a PLY path or :class:`~stereo.io.ply.PlyData`), :func:`render_mesh`, :func:`render_points`,
  :class:`RenderResult` (``raster``): z-buffered, shaded triangles or splatted points, numba kernels.
- :func:`orbit_camera`, :func:`look_at`, :func:`fit_camera`, :func:`pick_camera` (``view``): viewpoints.

Names load lazily, so importing this package does not import numba.
"""

from __future__ import annotations

from .._lazy import lazy_getattr

_API = {
    "render": "raster",
    "render_mesh": "raster",
    "render_points": "raster",
    "load_model": "raster",
    "point_spacing": "raster",
    "vertex_normals": "raster",
    "RenderResult": "raster",
    "COLOR_MODES": "raster",
    "MODES": "raster",
    "orbit_camera": "view",
    "look_at": "view",
    "fit_camera": "view",
    "pick_camera": "view",
    "check_size": "view",
    "UP_AXES": "view",
}

__all__ = sorted(_API)


__getattr__ = lazy_getattr(__name__, _API, globals())


def __dir__():
    return __all__
