"""Scanline dynamic programming on the disparity-space image of each row.

In the spirit of Ohta & Kanade (1985), Bobick & Intille (1999) and the DP of Scharstein & Szeliski's
taxonomy (IJCV 2002): every row is labelled independently by the exact minimum of a 1-D energy.

State model. Each pixel x of a row gets a label ``l_x`` in ``0 .. D-1`` (matched at hypothesis k) or
``-1`` (occluded). The energy of a row is::

    E(l) = sum_{x: l_x >= 0} C[x, l_x]  +  occlusion * #{x : l_x = -1}
           + sum_{x: l_x >= 0 and l_{x+1} >= 0} V(l_x, l_{x+1})

    V(a, b) = 0 if a == b,  p1 if |a - b| == 1,  p2 otherwise        (smoothness = (p1, p2))

i.e. an occluded pixel costs a constant and cuts the smoothness chain (no V across it).

Ordering constraint (``ordering=True``, the default): for consecutive matched pixels x < x' (only
occluded pixels between them) ``l_x' - l_x <= x' - x``, i.e. the matched right-image columns
``x - l_x`` never decrease (the monotonic ordering constraint; two left pixels may share a right column,
so slanted surfaces need no occlusions). The hypothesis offset ``min_disp`` cancels, so the volume alone
defines it. Going left to right, the label may drop by any amount (the right image skips the pixels that
the left view does not see), but may rise by more than one only across a run of occluded pixels at least
(rise - 1) long, which is where left-occluded background lies in the left image. ``ordering=False``: no
constraint (a chain model with an occlusion label).

It is solved exactly per row with O(W * D) states (matched at k; occluded with the largest label the
ordering allows next) in O(W * D) time using prefix/suffix minima, rows in parallel (results do not depend
on the thread count). Ties are broken deterministically.

Defaults, from the cost range ``R = max(C) - min(C)`` (1 if the volume is constant):
``occlusion = R``, ``smoothness = (R / 4, 2 R)`` (chosen on Middlebury Teddy with a 9x7 census cost,
where this gives about 8.4 % bad-1 nonocc against 31 % for WTA); a scalar ``smoothness = s`` means
``(s / 8, s)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import check_float, check_volume
from ..errors import InputError

__all__ = ["dp", "dp_energy", "default_dp_penalties"]


def default_dp_penalties(volume: np.ndarray) -> tuple[float, float, float]:
    """Default DP penalties derived from the cost range ``R = max(C) - min(C)`` of ``volume`` (1 if constant).

    Parameters
    ----------
    volume : (H, W, D) array
        The cost volume.

    Returns
    -------
    occlusion, p1, p2 : float
        ``(R, R / 4, 2 R)``.
    """
    r = float(volume.max()) - float(volume.min())
    if r <= 0:
        r = 1.0
    return r, r / 4.0, 2.0 * r


def _smoothness(smoothness: Any, default: tuple[float, float]) -> tuple[float, float]:
    if smoothness is None:
        return default
    if np.ndim(smoothness) == 0:
        s = check_float(smoothness, "smoothness", minimum=0.0)
        return s / 8.0, s
    vals = list(np.asarray(smoothness, dtype=np.float64).ravel())
    if len(vals) != 2:
        raise InputError(f"smoothness must be a number or a pair (p1, p2), got {smoothness!r}")
    return (check_float(vals[0], "smoothness p1", minimum=0.0), check_float(vals[1], "smoothness p2", minimum=0.0))


def dp(volume: Any, *, occlusion: float | None = None, smoothness: Any = None, ordering: bool = True) -> np.ndarray:
    """Labels of minimum row energy, every row solved exactly (module docstring).

    Parameters
    ----------
    volume : (H, W, D) array
        Cost volume, lower = better (uint8, uint16 or float32 kept, other numeric dtypes converted to
        float32; float costs must be finite).
    occlusion : float, optional
        Cost of an occluded pixel (>= 0); default the cost range ``R``.
    smoothness : float or (p1, p2), optional
        Penalties of a label change of 1 and of more than 1 between neighbouring matched pixels (>= 0); a
        scalar ``s`` means ``(s / 8, s)``; default ``(R / 4, 2 R)``.
    ordering : bool, default True
        Enforce the monotonic ordering constraint (module docstring).

    Returns
    -------
    (H, W) int32
        Labels in [0, D), -1 = occluded.

    Raises
    ------
    InputError
        For a bad volume or negative penalties.
    """
    from . import _dp_nb

    v = check_volume(volume)
    d_occ, d_p1, d_p2 = default_dp_penalties(v)
    occ = d_occ if occlusion is None else check_float(occlusion, "occlusion", minimum=0.0)
    p1, p2 = _smoothness(smoothness, (d_p1, d_p2))
    out = np.empty(v.shape[:2], np.int32)
    _dp_nb.dp_rows(v, float(occ), float(p1), float(p2), bool(ordering), out)
    return out


def dp_energy(costs: np.ndarray, labels: np.ndarray, *, occlusion: float, p1: float, p2: float,
              ordering: bool = True) -> float:
    """Energy of one row's labels under the model (for checks and tests; slow, pure Python).

    Parameters
    ----------
    costs : (W, D) array
        The row of the cost volume.
    labels : (W,) int array
        Labels in [0, D), -1 = occluded.
    occlusion, p1, p2 : float
        The penalties (module docstring).
    ordering : bool, default True
        Apply the ordering constraint.

    Returns
    -------
    float
        The row energy; ``inf`` when ``ordering`` is on and the labels violate it.
    """
    e = 0.0
    last = None  # (x, label) of the last matched pixel
    prev = -1
    for x, lab in enumerate(np.asarray(labels).tolist()):
        if lab < 0:
            e += occlusion
        else:
            e += float(costs[x, lab])
            if prev >= 0:
                e += 0.0 if lab == prev else (p1 if abs(lab - prev) == 1 else p2)
            if ordering and last is not None and lab - last[1] > x - last[0]:
                return float("inf")
            last = (x, lab)
        prev = lab
    return e

