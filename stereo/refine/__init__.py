"""stereo.refine: from integer labels to a clean disparity map.

- :func:`subpixel`, :func:`subpixel_right`: parabola / equiangular fits around the winning label.
- :func:`lr_check`: left-right consistency (with occlusion / mismatch classification).
- :func:`remove_speckles`: small connected regions to NaN (cv2.filterSpeckles).
- :func:`fill_holes`: dense map, occlusions filled from the background.
- :func:`segment_planes`, :func:`segment_labels`: disparities for invalid pixels from RANSAC planes of colour
  segments.
- :func:`median_filter` (NaN-aware), :func:`weighted_median` (cv2.ximgproc, guided by the left image).
- :func:`confidence_maps`, :func:`cost_measures`, :func:`sparsification`: confidence in [0, 1] and its AUC.

Loaded lazily: importing this package imports neither numba nor OpenCV.
"""

from __future__ import annotations

from .._lazy import lazy_getattr

_API = {
    "subpixel": "subpixel",
    "subpixel_right": "subpixel",
    "lr_check": "lrcheck",
    "VALID": "lrcheck",
    "OCCLUDED": "lrcheck",
    "MISMATCH": "lrcheck",
    "remove_speckles": "speckle",
    "fill_holes": "fill",
    "segment_planes": "segments",
    "segment_labels": "segments",
    "median_filter": "filters",
    "weighted_median": "filters",
    "cost_measures": "confidence",
    "confidence_maps": "confidence",
    "sparsification": "confidence",
}

__all__ = sorted(_API)


__getattr__ = lazy_getattr(__name__, _API, globals())


def __dir__():
    return __all__
