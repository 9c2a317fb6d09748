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

__all__ = ["COSTS", "CostInfo", "build_volume", "check_cost_window"]


class CostInfo(NamedTuple):
    """Registry entry: builder location, its default ``window``, what ``window`` means and the subpixel
    fit that suits the cost's shape around its minimum (``"equiangular"`` for L1-like costs with a cusp,
    ``"parabola"`` for squared or otherwise smooth ones; see :mod:`stereo.refine.subpixel`)."""

    module: str
    function: str
    default_window: Any
    window_meaning: str
    subpixel: str


COSTS: dict[str, CostInfo] = {
    "ad": CostInfo("stereo.costs.pixel", "ad_volume", None, "none (pixel cost)", "equiangular"),
    "sd": CostInfo("stereo.costs.pixel", "sd_volume", None, "none (pixel cost)", "parabola"),
    "bt": CostInfo("stereo.costs.pixel", "bt_volume", None, "none (pixel cost)", "equiangular"),
    "census": CostInfo("stereo.costs.census", "census_volume", (7, 9), "census window (rows, cols) or odd k",
                       "equiangular"),
    "sad": CostInfo("stereo.costs.window", "sad_volume", 9, "aggregation window (odd k or (rows, cols))",
                    "equiangular"),
    "ssd": CostInfo("stereo.costs.window", "ssd_volume", 9, "aggregation window (odd k or (rows, cols))",
                    "parabola"),
    "ncc": CostInfo("stereo.costs.window", "ncc_volume", 9, "correlation window (odd k or (rows, cols))",
                    "parabola"),
    "zncc": CostInfo("stereo.costs.window", "zncc_volume", 9, "correlation window (odd k or (rows, cols))",
                     "parabola"),
    "ad-census": CostInfo("stereo.costs.census", "ad_census_volume", (7, 9), "census window", "equiangular"),
    "asw": CostInfo("stereo.costs.asw", "asw_volume", 35, "square support window (odd k)", "parabola"),
}


def check_cost_window(cost: str, window: Any = None) -> Any:
    """Check ``window`` for the cost ``cost`` as its builder does, before any image is read (whether the window
    fits in the image is checked by the builder).

    Parameters
    ----------
    cost : str
        A name of :data:`COSTS` (case-insensitive).
    window : int or (rows, cols), optional
        The cost's window; None means the cost's default.

    Returns
    -------
    int, (rows, cols) or None
        ``window``, or the cost's default when it is None (None for a pixel cost).

    Raises
    ------
    InputError
        For an unknown cost, a window given to a pixel cost, or a window the cost's builder refuses (e.g. an
        even size).
    """
    info = check_choice(cost, "cost", COSTS)
    if info.default_window is None:
        if window not in (None, 1):
            raise InputError(f"window: cost {cost.lower()!r} is a pixel cost and takes no window (use sad/ssd or "
                             f"box_aggregate for windows), got {window!r}")
        return window
    win = info.default_window if window is None else window
    importlib.import_module(info.module)._check_window(win)
    return win


def build_volume(left: Any, right: Any, *, cost: str = "census", min_disp: int = 0, ndisp: int,
                 window: Any = None, **kw: Any):
    """Build the cost volume named ``cost`` (see the table above) for a rectified pair.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255] (computed as float32; a gray/colour mix is compared in
        gray). Must be finite and of the same size.
    cost : str, default "census"
        A name of :data:`COSTS` (case-insensitive).
    min_disp : int, default 0
        Smallest disparity (>= 0); hypothesis ``k`` is disparity ``min_disp + k``.
    ndisp : int
        Number of hypotheses (>= 1, ``min_disp + ndisp <=`` the image width).
    window : int or (rows, cols), optional
        The cost's window; None uses the cost's default. Pixel costs (ad, sd, bt) accept only None or 1.
    **kw
        Further keywords of the builder (e.g. ``truncate`` for ad/sd/bt/sad/ssd/asw, ``lambda_ad``,
        ``lambda_census``, ``dtype``, ``max_cost`` for ad-census, ``gamma_c``, ``gamma_p`` for asw).

    Returns
    -------
    (H, W, ndisp) array
        C-contiguous, lower = better; dtype and range per cost as in the table (uint8 for census and the
        default ad-census, float32 otherwise).

    Raises
    ------
    InputError
        For an unknown cost (listing the valid ones), a window given to a pixel cost, an option the builder
        does not take, or the builder's own errors.

    Examples
    --------
    >>> import numpy as np
    >>> left = np.tile(np.arange(12, dtype=np.float32) * 20, (4, 1))
    >>> right = np.roll(left, -2, axis=1)          # the scene shifted by 2 pixels
    >>> vol = build_volume(left, right, cost="ad", ndisp=4)
    >>> vol.shape, vol.dtype, vol[2, 6].tolist()    # pixel (2, 6) matches at d = 2
    ((4, 12, 4), dtype('float32'), [40.0, 20.0, 0.0, 20.0])
    """
    info = check_choice(cost, "cost", COSTS)
    name = cost.lower()
    window = check_cost_window(name, window)
    args = {} if info.default_window is None else {"window": window}
    fn = getattr(importlib.import_module(info.module), info.function)
    try:
        return fn(left, right, min_disp=min_disp, ndisp=ndisp, **args, **kw)
    except TypeError as exc:  # an unknown keyword for this builder
        if "unexpected keyword" in str(exc):
            raise InputError(f"cost {name!r} does not take the option(s) {sorted(kw)}: {exc}") from None
        raise
