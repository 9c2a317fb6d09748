"""stereo.io: image, disparity/depth, calibration, PLY and preview files.

Light to import (NumPy only; OpenCV is imported inside the functions that need it, numba never).
"""

from ._atomic import atomic_path, check_output_path
from .calib import Calib, read_calib
from .disparity import read_disparity, read_pfm, write_disparity, write_pfm
from .images import read_image, write_image
from .ply import PlyData, read_ply, write_ply
from .rig import read_rig, write_rig
from .preview import colorize, write_preview

__all__ = [
    "Calib", "PlyData", "atomic_path", "check_output_path", "colorize", "read_calib", "read_disparity",
    "read_image", "read_pfm", "read_ply", "read_rig", "write_disparity", "write_image", "write_pfm", "write_ply",
    "write_preview", "write_rig",
]
