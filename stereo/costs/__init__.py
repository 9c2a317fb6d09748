"""Cost-volume builders for rectified pairs (and, in :mod:`stereo.costs.sweep`, posed image sets).

Every builder returns a C-contiguous ``(H, W, D)`` volume, lower = better, hypothesis ``k`` = disparity
``min_disp + k`` (left ``(r, c)`` against right ``(r, c - d)``); hypotheses with ``c - d < 0`` get the
builder's maximum cost. The registry :data:`COSTS` names them for :func:`build_volume` (and the CLI's
``--cost``):

==========  =======  ==================================  =============================================
name        dtype    range (out-of-image value)          ``window`` (default)
==========  =======  ==================================  =============================================
ad          float32  [0, 255] (255)                      none: a pixel cost (``window`` must be None/1)
sd          float32  [0, 65025] (65025)                  none
bt          float32  [0, 255] (255)                      none (Birchfield-Tomasi)
census      uint8    [0, rows*cols-1] (rows*cols-1)      census window (rows, cols) or odd k = k x k,
                                                         at most 64 neighbours (default (7, 9): 62)
sad         float32  [0, 255] (255)                      aggregation window, odd k or (rows, cols) (9)
ssd         float32  [0, 65025] (65025)                  same (9)
ncc         float32  [0, 2] (2)                          same (9)
zncc        float32  [0, 2] (2)                          same (9)
ad-census   uint8    [0, 255] (255); float32 [0, 2) (2)  census window (default (7, 9))
asw         float32  [0, T] (T)                          square support window, odd k (35); truncated
                                                         AD aggregated with adaptive support weights
==========  =======  ==================================  =============================================

Window costs (sad ... zncc) are window *means* (SAD / area), computed in O(1) per pixel and hypothesis.
This package imports no numba: builders load their kernels on first use.
"""

from __future__ import annotations

import importlib
from typing import Any, NamedTuple

from .._validate import check_choice
from ..errors import InputError

__all__ = ["COSTS", "CostInfo", "build_volume"]


class CostInfo(NamedTuple):
    """Registry entry: builder location, its default ``window`` and what ``window`` means."""

    module: str
    function: str
    default_window: Any
    window_meaning: str


COSTS: dict[str, CostInfo] = {
    "ad": CostInfo("stereo.costs.pixel", "ad_volume", None, "none (pixel cost)"),
    "sd": CostInfo("stereo.costs.pixel", "sd_volume", None, "none (pixel cost)"),
    "bt": CostInfo("stereo.costs.pixel", "bt_volume", None, "none (pixel cost)"),
    "census": CostInfo("stereo.costs.census", "census_volume", (7, 9), "census window (rows, cols) or odd k"),
    "sad": CostInfo("stereo.costs.window", "sad_volume", 9, "aggregation window (odd k or (rows, cols))"),
    "ssd": CostInfo("stereo.costs.window", "ssd_volume", 9, "aggregation window (odd k or (rows, cols))"),
    "ncc": CostInfo("stereo.costs.window", "ncc_volume", 9, "correlation window (odd k or (rows, cols))"),
    "zncc": CostInfo("stereo.costs.window", "zncc_volume", 9, "correlation window (odd k or (rows, cols))"),
    "ad-census": CostInfo("stereo.costs.census", "ad_census_volume", (7, 9), "census window"),
    "asw": CostInfo("stereo.costs", "_asw_volume", 35, "square support window (odd k)"),
}

#: Yoon & Kweon's truncation T = 40 on the RGB sum, as a threshold on the channel mean used here
ASW_TRUNCATE = 40.0 / 3.0


def _asw_volume(left, right, *, min_disp=0, ndisp, window=35, truncate=ASW_TRUNCATE, gamma_c=None,
                gamma_p=17.5, progress=None):
    """Truncated AD (``truncate``, channel mean) aggregated with adaptive support weights (Yoon & Kweon).

    ``gamma_c=None`` uses :data:`stereo.costs.asw.GAMMA_C` (20; the paper's 5 is too selective with
    standard CIELab distances, see :mod:`stereo.costs.asw`)."""
    from .._validate import check_memory
    from .asw import GAMMA_C, asw_aggregate, estimate_asw_memory
    from .pixel import ad_volume

    if gamma_c is None:
        gamma_c = GAMMA_C
    import numpy as np

    h, w = np.shape(left)[:2]
    check_memory(estimate_asw_memory(h, w, int(ndisp), window=int(window) if isinstance(window, int) else 35),
                 f"the ASW cost volume of {w}x{h} pixels over {ndisp} disparities",
                 hint="reduce the disparity range or the image size")  # before the input volume exists
    vol = ad_volume(left, right, min_disp=min_disp, ndisp=ndisp, truncate=truncate)
    return asw_aggregate(vol, left, right, window=window, gamma_c=gamma_c, gamma_p=gamma_p, min_disp=min_disp,
                         progress=progress)


def build_volume(left: Any, right: Any, *, cost: str = "census", min_disp: int = 0, ndisp: int,
                 window: Any = None, **kw: Any):
    """Build the cost volume named ``cost`` (see the table above) for a rectified pair.

    ``window=None`` uses the cost's default; pixel costs (ad, sd, bt) accept only None or 1. Further
    keyword arguments go to the builder (e.g. ``truncate`` for ad/sd/bt/sad/ssd/asw, ``lambda_ad``,
    ``lambda_census``, ``dtype`` for ad-census, ``gamma_c``, ``gamma_p`` for asw). Unknown cost names
    raise :class:`~stereo.errors.InputError` listing the valid ones.
    """
    info = check_choice(cost, "cost", COSTS)
    name = cost.lower()
    if info.default_window is None:
        if window not in (None, 1):
            raise InputError(f"window: cost {name!r} is a pixel cost and takes no window (use sad/ssd or "
                             f"box_aggregate for windows), got {window!r}")
        args = {}
    else:
        args = {"window": info.default_window if window is None else window}
    fn = globals()[info.function] if info.module == __name__ else getattr(
        importlib.import_module(info.module), info.function)
    try:
        return fn(left, right, min_disp=min_disp, ndisp=ndisp, **args, **kw)
    except TypeError as exc:  # an unknown keyword for this builder
        if "unexpected keyword" in str(exc):
            raise InputError(f"cost {name!r} does not take the option(s) {sorted(kw)}: {exc}") from None
        raise
