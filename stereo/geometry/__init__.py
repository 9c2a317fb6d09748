"""stereo.geometry: pinhole cameras, disparity <-> depth, back-projection (NumPy only, no numba)."""

from .camera import Camera, relative_pose
from .rig import Rig, rectified_q
from .disparity import depth_to_disparity, disparity_to_depth, disparity_to_points

__all__ = ["Camera", "depth_to_disparity", "disparity_to_depth", "disparity_to_points", "rectified_q", "relative_pose", "Rig"]
