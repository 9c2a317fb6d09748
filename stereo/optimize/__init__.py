"""stereo.optimize: label selection on (H, W, D) cost volumes.

- :func:`wta`, :func:`wta_right`: winner-take-all labels of the left / right view (OpenCV-style uniqueness);
  :func:`wta_confidence`: left labels with the peak-ratio confidence (the same runner-up rule).
- :func:`dp`: scanline dynamic programming with an occlusion state (and :func:`dp_energy`).
- :func:`sgm`: semi-global matching; returns the aggregated volume ``S``, which :func:`optimize` turns into
  labels with :func:`wta`.
- :func:`sgm_disparities`: SGM + left/right WTA + subpixel in one pass over the aggregated costs, without
  materialising ``S`` (the fast path of the pipelines; equal to the modular chain bit for bit).
- :func:`tv`: DTAM's Huber-TV energy (Newcombe et al. 2011), primal-dual / exhaustive-search alternation;
  returns a :class:`TVResult` with sub-plane labels.
- :func:`quantize_volume`, :func:`default_penalties`, :data:`P2_GAMMA`: the SGM cost and penalty conventions.

The implementations live in private modules (``_wta``, ``_dp``, ``_sgm``; their numba kernels in
``_*_nb``) and are loaded lazily on first access: importing this package does not import numba.
"""

from __future__ import annotations

import importlib
from typing import Any

from .._lazy import lazy_getattr

#: optimiser name -> (module, function)
OPTIMIZERS = {
    "wta": ("stereo.optimize._wta", "wta"),
    "dp": ("stereo.optimize._dp", "dp"),
    "sgm": ("stereo.optimize._sgm", "sgm"),
}

#: public name -> private module that defines it
_API = {
    "wta": "_wta",
    "wta_right": "_wta",
    "wta_confidence": "_wta",
    "dp": "_dp",
    "dp_energy": "_dp",
    "default_dp_penalties": "_dp",
    "sgm": "_sgm",
    "sgm_disparities": "_sgm",
    "quantize_volume": "_sgm",
    "default_penalties": "_sgm",
    "P2_GAMMA": "_sgm",
    "tv": "_tv",
    "TVResult": "_tv",
    "edge_weights": "_tv",
}

__all__ = ["OPTIMIZERS", "optimize"] + sorted(_API)


def optimize(volume: Any, *, optimizer: str = "wta", **kw: Any):
    """Labels of ``volume`` with the named optimiser.

    Parameters
    ----------
    volume : (H, W, D) array
        Cost volume, lower = better (uint8, uint16 or float32 kept, other numeric dtypes converted to
        float32; float costs must be finite).
    optimizer : {"wta", "dp", "sgm"}, default "wta"
        A name of :data:`OPTIMIZERS`.
    **kw
        Keywords of the optimiser: :func:`wta` and :func:`dp` take their own; ``sgm`` takes those of
        :func:`sgm` plus ``uniqueness`` for the WTA on the aggregated volume.

    Returns
    -------
    (H, W) int32
        Labels in [0, D), -1 = invalid (failed uniqueness, or occluded for ``dp``).

    Raises
    ------
    InputError
        For an unknown optimiser (listing the valid ones) or the optimiser's own errors.
    """
    from .._validate import check_choice

    mod, attr = check_choice(optimizer, "optimizer", OPTIMIZERS)
    fn = getattr(importlib.import_module(mod), attr)
    if attr == "sgm":
        from ._wta import wta

        uniq = kw.pop("uniqueness", 0.0)
        return wta(fn(volume, **kw), uniqueness=uniq)
    return fn(volume, **kw)


__getattr__ = lazy_getattr(__name__, _API, globals())


def __dir__():
    return __all__
