"""stereo.io: image, disparity/depth, calibration, PLY and preview files.

Outputs of a run are planned with :class:`OutputPlan` (checked before any work, written together at the end);
the ``*_FORMATS`` tuples are the extensions each writer produces, for :meth:`OutputPlan.add`. Readers accept
regular files only and refuse images larger than :func:`max_pixels` (see :func:`set_max_pixels`).

Light to import (NumPy only; OpenCV is imported inside the functions that need it, numba never).
"""

from ._atomic import atomic_path, check_output_path
from ._files import DEFAULT_MAX_PIXELS, max_pixels, resolve_in_folder, set_max_pixels
from .calib import Calib, read_calib
from .disparity import WRITE_FORMATS as DISPARITY_FORMATS
from .disparity import read_disparity, read_pfm, write_disparity, write_pfm
from .images import WRITE_FORMATS as IMAGE_FORMATS
from .images import read_image, write_image
from .outputs import OutputPlan
from .ply import WRITE_FORMATS as PLY_FORMATS
from .ply import PlyData, read_ply, write_ply
from .preview import WRITE_FORMATS as PREVIEW_FORMATS
from .preview import colorize, write_preview
from .rig import read_rig, write_rig

__all__ = [
    "Calib", "DEFAULT_MAX_PIXELS", "DISPARITY_FORMATS", "IMAGE_FORMATS", "OutputPlan", "PLY_FORMATS",
    "PREVIEW_FORMATS", "PlyData", "atomic_path", "check_output_path", "colorize", "max_pixels", "read_calib",
    "read_disparity", "read_image", "read_pfm", "read_ply", "read_rig", "resolve_in_folder", "set_max_pixels",
    "write_disparity", "write_image", "write_pfm", "write_ply", "write_preview", "write_rig",
]
