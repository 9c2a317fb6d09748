"""stereo.tracking: camera tracking against a model (KinectFusion's ICP, RGB-D odometry).

- :mod:`stereo.tracking.icp`: bilateral-filtered depth, vertex/normal pyramids, point-to-plane ICP with
  projective data association and an optional photometric term, failure detection.
- :mod:`stereo.tracking.trajectory`: TUM trajectory files, ATE (Umeyama alignment) and RPE.

Tracking works on vertex/normal maps only; which map renders them (TSDF ray cast, surfel splats) is the
pipeline's business (:func:`stereo.pipelines.track.track`). Names load lazily (no numba on import).
"""

from __future__ import annotations

from .._lazy import lazy_getattr

_API = {
    "align": "icp", "AlignResult": "icp", "Pyramid": "icp", "Level": "icp", "depth_pyramid": "icp",
    "model_pyramid": "icp", "bilateral_depth": "icp", "normal_equations": "icp", "se3_exp": "icp",
    "write_tum": "trajectory", "read_tum_trajectory": "trajectory", "ate_rmse": "trajectory", "rpe": "trajectory",
    "umeyama": "trajectory",
}

__all__ = sorted(_API)

__getattr__ = lazy_getattr(__name__, _API, globals())


def __dir__():
    return __all__
