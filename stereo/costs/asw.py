"""Adaptive support-weight aggregation of any pixel-cost volume.

K.-J. Yoon and I. S. Kweon, "Adaptive support-weight approach for correspondence search", IEEE TPAMI
28(4):650-656, 2006. The cost of left pixel ``p`` at disparity ``d`` is the weighted mean of the pixel
costs ``e(q, q_d)`` over the window, ``q_d`` the right pixel at the same offset from ``p_d = p - d``::

    E(p, d) = sum_q w(p, q) w(p_d, q_d) e(q, q_d) / sum_q w(p, q) w(p_d, q_d)
    w(p, q) = exp(-(dc(p, q) / gamma_c + dg(p, q) / gamma_p))

with ``dc`` the Euclidean colour distance in CIELab (L in [0, 100], skimage's ``rgb2lab`` of RGB in [0, 1])
and ``dg`` the Euclidean distance in pixels. The paper's experiments use ``gamma_c = 5``, ``gamma_p = 17.5``
(the window radius), a 35x35 window and truncated absolute difference (``T = 40`` on the sum of RGB
differences, i.e. ``ad_volume(..., truncate=40 / 3)`` here, whose cost is the channel mean, which gives the
same winner). Those are the defaults, except ``gamma_c`` (:data:`GAMMA_C`): with colour distances in
standard CIELab units, ``gamma_c = 5`` makes the product of the two images' weights so selective that
textured areas (e.g. print on Venus) aggregate almost only same-coloured pixels and lose their matching
evidence. ``GAMMA_C = 20`` was chosen on Middlebury 2001 Sawtooth, Barn1 and Barn2 (not in the v2
evaluation set), raw WTA nonocc bad-1 mean over the grid 5 / 7 / 10 / 14 / 20 / 30: 5.60 / 3.21 / 2.04 /
1.58 / 1.45 / 1.60 %; ``bench/bench_asw.py`` prints both settings on Tsukuba, Venus and Teddy.

Neighbours outside an image get weight 0 (windows are clipped at the image borders). The work is
O(window^2) per pixel and disparity by nature: the weights are computed once per image row and image (both
images' tables reused for every disparity), laid out so the innermost loop over disparities reads the right
weights, the costs and the accumulators contiguously, and blocks of rows run in parallel (each output row
is written by one thread, so results do not depend on the thread count).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import check_disparity_range, check_float, check_memory, check_pair, check_window
from ..errors import InputError
from ._common import alloc_volume, check_float_volume

__all__ = ["GAMMA_C", "asw_aggregate", "estimate_asw_memory", "lab_image"]

#: default colour bandwidth (see the module docstring; the paper uses 5)
GAMMA_C = 20.0


def lab_image(img: np.ndarray) -> np.ndarray:
    """CIELab (D65) of a float32 RGB or gray image in [0, 255], float32 ``(H, W, 3)``."""
    from skimage.color import rgb2lab

    rgb = img if img.ndim == 3 else np.repeat(img[:, :, None], 3, axis=2)
    lab = rgb2lab(np.clip(rgb, 0.0, 255.0) / 255.0)
    return np.ascontiguousarray(lab, dtype=np.float32)


def _threads() -> int:
    from ._asw_nb import num_threads

    return num_threads()


def estimate_asw_memory(height: int, width: int, ndisp: int, *, window: int = 35, threads: int | None = None,
                        input_volume: bool = True) -> float:
    """Bytes :func:`asw_aggregate` needs at most (with the pixel-cost volume it aggregates).

    Parameters
    ----------
    height, width, ndisp : int
        The volume's shape ``(H, W, D)``.
    window : int
        Odd side of the support window.
    threads : int or None
        numba threads (default: the current setting); each holds two weight tables of ``window**2 x W``
        and two ``W x D`` sums.
    input_volume : bool
        Count the float32 input volume too (it is alive while the output is filled).

    Returns
    -------
    float
        float32 output (+ input) volume, the Lab images with scikit-image's float64 temporaries, and the
        per-thread tables; ``bench/bench_memory.py asw`` prints measured peaks against it.
    """
    n = float(height) * width
    t = _threads() if threads is None else int(threads)
    vols = n * ndisp * 4 * (2 if input_volume else 1)
    lab = n * 3 * 4 * 2 + n * 3 * 8 * 4  # two planar Lab images; rgb2lab's float64 work arrays
    scratch = t * (2 * float(window) ** 2 * width * 4 + 2 * float(width) * ndisp * 4)
    return vols + lab + scratch + 64 * 2**20


def asw_aggregate(volume: Any, left: Any, right: Any, *, window: int = 35, gamma_c: float = GAMMA_C,
                  gamma_p: float = 17.5, min_disp: int = 0, progress=None) -> np.ndarray:
    """Aggregate a pixel-cost volume with Yoon & Kweon's adaptive support weights (both images' weights).

    ``volume``: ``(H, W, D)`` pixel costs of the pair (any builder of :mod:`stereo.costs`, hypothesis ``k`` =
    disparity ``min_disp + k``); ``left``/``right``: the pair the volume was built from (colour gives
    colour weights; gray uses lightness only); ``window``: odd side of the square support window (at most
    101); ``gamma_c``: colour bandwidth in CIELab units (:data:`GAMMA_C`; the paper's value is 5);
    ``gamma_p``: spatial bandwidth in pixels; ``progress``: ``progress(done_rows, total_rows, label)``
    called as bands of rows finish (the aggregation takes minutes on large images). Returns float32
    ``(H, W, D)``: weighted means of the input costs, so within the input's range; out-of-image hypotheses
    (``c - d < 0``) get the input volume's maximum cost. Refuses (ResourceError) before allocating when
    :func:`estimate_asw_memory` exceeds the available memory.
    """
    from ._asw_nb import _asw_kernel

    v = check_float_volume(volume)
    lf, rt = check_pair(left, right)
    H, W, D = v.shape
    if lf.shape[:2] != (H, W):
        raise InputError(f"cost volume must have the image size {lf.shape[1]}x{lf.shape[0]} (W x H), "
                         f"got {W}x{H}")
    md, _ = check_disparity_range(min_disp, D, W)
    win = check_window(window, "window", maximum=101)
    gc = check_float(gamma_c, "gamma_c", minimum=0.0, strict_min=True)
    gp = check_float(gamma_p, "gamma_p", minimum=0.0, strict_min=True)
    check_memory(estimate_asw_memory(H, W, D, window=win, input_volume=False),
                 f"ASW aggregation of a {W}x{H}x{D} cost volume", hint="reduce the disparity range or the image size")
    h = win // 2
    dy, dx = np.mgrid[-h:h + 1, -h:h + 1]
    spatial2 = np.exp(-2.0 * np.hypot(dy, dx) / gp).astype(np.float32).ravel()  # both windows' term
    labL = np.ascontiguousarray(lab_image(lf).transpose(2, 0, 1))
    labRrev = np.ascontiguousarray(lab_image(rt).transpose(2, 0, 1)[:, :, ::-1])
    out = alloc_volume(H, W, D, np.float32, "the ASW-aggregated cost volume")
    maxc = np.float32(v.max())
    nbands = max(1, min(H, 32))  # progress after each band of rows
    for i in range(nbands):
        r0, r1 = i * H // nbands, (i + 1) * H // nbands
        if progress is not None:
            progress(r0, H, "adaptive support weights")
        if r1 > r0:
            _asw_kernel(v, labL, labRrev, md, h, np.float32(1.0 / gc), spatial2, maxc, r0, r1,
                        min(r1 - r0, 2 * _threads()), out)
    if progress is not None:
        progress(H, H, "adaptive support weights")
    return out
