"""stereo.io: image, disparity/depth, calibration, PLY and preview files.

Outputs of a run are planned with :class:`OutputPlan` (checked before any work, written together at the end);
the ``*_FORMATS`` tuples are the extensions each writer produces, for :meth:`OutputPlan.add`. Readers accept
regular files only and refuse images larger than :func:`max_pixels` (see :func:`set_max_pixels`).

Light to import (NumPy only; OpenCV is imported inside the functions that need it, numba never).
"""

from .._lazy import lazy_getattr

# public name -> submodule defining it, or (module, attribute); loaded on first use, so that a command pays
# only for the readers and writers it calls
_API = {
    "atomic_path": "_atomic", "check_output_path": "_atomic",
    "DEFAULT_MAX_PIXELS": "_files", "max_pixels": "_files", "resolve_in_folder": "_files", "set_max_pixels": "_files",
    "Calib": "calib", "read_calib": "calib",
    "DISPARITY_FORMATS": ("stereo.io.disparity", "WRITE_FORMATS"),
    "read_disparity": "disparity", "read_pfm": "disparity", "write_disparity": "disparity", "write_pfm": "disparity",
    "IMAGE_FORMATS": ("stereo.io.images", "WRITE_FORMATS"), "read_image": "images", "write_image": "images",
    "OutputPlan": "outputs",
    "PLY_FORMATS": ("stereo.io.ply", "WRITE_FORMATS"), "PlyData": "ply", "read_ply": "ply", "write_ply": "ply",
    "PREVIEW_FORMATS": ("stereo.io.preview", "WRITE_FORMATS"), "colorize": "preview", "write_preview": "preview",
    "read_rig": "rig", "write_rig": "rig",
}

__getattr__ = lazy_getattr(__name__, _API, globals())

__all__ = [
    "Calib", "DEFAULT_MAX_PIXELS", "DISPARITY_FORMATS", "IMAGE_FORMATS", "OutputPlan", "PLY_FORMATS",
    "PREVIEW_FORMATS", "PlyData", "atomic_path", "check_output_path", "colorize", "max_pixels", "read_calib",
    "read_disparity", "read_image", "read_pfm", "read_ply", "read_rig", "resolve_in_folder", "set_max_pixels",
    "write_disparity", "write_image", "write_pfm", "write_ply", "write_preview", "write_rig",
]


def __dir__():
    return __all__
