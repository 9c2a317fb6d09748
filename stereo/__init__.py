"""stereo: classical stereo and multi-view stereo.

The public API is loaded lazily so that ``import stereo`` does not import numba::

    import stereo
    res = stereo.match("im0.png", "im1.png", ndisp=64)
    res.disparity          # float32 (H, W), NaN = invalid

Subpackages: ``stereo.io``, ``stereo.geometry``, ``stereo.costs``, ``stereo.optimize``, ``stereo.refine``,
``stereo.evaluate``, ``stereo.fusion``, ``stereo.render``, ``stereo.tracking``, ``stereo.pipelines``.
"""

from __future__ import annotations

import importlib

from ._lazy import lazy_getattr

__version__ = "0.1.0"

# public name -> (module, attribute)
_API = {
    "match": ("stereo.pipelines.match", "match"),
    "MatchResult": ("stereo.pipelines.match", "MatchResult"),
    "PRESETS": ("stereo.pipelines.match", "PRESETS"),
    "sweep": ("stereo.pipelines.sweep", "sweep"),
    "SweepResult": ("stereo.pipelines.sweep", "SweepResult"),
    "fuse": ("stereo.pipelines.fuse", "fuse"),
    "track": ("stereo.pipelines.track", "track"),
    "TrackResult": ("stereo.pipelines.track", "TrackResult"),
    "read_image": ("stereo.io.images", "read_image"),
    "write_image": ("stereo.io.images", "write_image"),
    "read_disparity": ("stereo.io.disparity", "read_disparity"),
    "write_disparity": ("stereo.io.disparity", "write_disparity"),
    "read_calib": ("stereo.io.calib", "read_calib"),
    "Rig": ("stereo.geometry.rig", "Rig"),
    "read_rig": ("stereo.io.rig", "read_rig"),
    "write_rig": ("stereo.io.rig", "write_rig"),
    "StereoError": ("stereo.errors", "StereoError"),
    "InputError": ("stereo.errors", "InputError"),
    "FormatError": ("stereo.errors", "FormatError"),
}

_SUBPACKAGES = {"io", "geometry", "costs", "optimize", "refine", "evaluate", "fusion", "render", "tracking",
                "pipelines", "errors"}

__all__ = sorted(_API) + sorted(_SUBPACKAGES) + ["__version__"]

_api_getattr = lazy_getattr(__name__, _API, globals())


def __getattr__(name: str):
    if name in _SUBPACKAGES:
        value = importlib.import_module(f"stereo.{name}")
        globals()[name] = value
        return value
    return _api_getattr(name)


def __dir__():
    return __all__
