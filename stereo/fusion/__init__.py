"""stereo.fusion: volumetric reconstruction from depth maps and silhouettes.

- :class:`TSDFVolume` (``stereo.fusion.tsdf``): sparse block-hashed TSDF fusion, ray casting, meshing.
- :func:`visual_hull`, :func:`space_carve` (``stereo.fusion.hull``, ``stereo.fusion.carve``).
- :class:`Mesh` (``stereo.fusion.mesh``).
- :class:`SurfelMap` (``stereo.fusion.surfels``): point-based fusion (Keller et al. 2013), splat rendering.

Names load lazily, so importing this package does not import numba.
"""

from __future__ import annotations

from .._lazy import lazy_getattr

_API = {
    "TSDFVolume": ("stereo.fusion.tsdf", "TSDFVolume"),
    "MemoryReport": ("stereo.fusion.tsdf", "MemoryReport"),
    "measurement_weights": ("stereo.fusion.tsdf", "measurement_weights"),
    "Mesh": ("stereo.fusion.mesh", "Mesh"),
    "SurfelMap": ("stereo.fusion.surfels", "SurfelMap"),
    "visual_hull": ("stereo.fusion.hull", "visual_hull"),
    "HullResult": ("stereo.fusion.hull", "HullResult"),
    "silhouettes_from_threshold": ("stereo.fusion.hull", "silhouettes_from_threshold"),
    "project_mesh_mask": ("stereo.fusion.hull", "project_mesh_mask"),
    "space_carve": ("stereo.fusion.carve", "space_carve"),
}

__all__ = sorted(_API)


__getattr__ = lazy_getattr(__name__, _API, globals())


def __dir__():
    return __all__
