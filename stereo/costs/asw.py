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

__all__ = ["ASW_TRUNCATE", "GAMMA_C", "asw_aggregate", "asw_volume", "estimate_asw_memory", "lab_image"]

#: default colour bandwidth (see the module docstring; the paper uses 5)
GAMMA_C = 20.0

#: Yoon & Kweon's truncation T = 40 on the RGB sum, as a threshold on the channel mean used here
ASW_TRUNCATE = 40.0 / 3.0


def lab_image(img: np.ndarray) -> np.ndarray:
    """CIELab (D65) of an image (skimage's ``rgb2lab`` of the RGB clipped to [0, 255] and scaled to [0, 1]).

    Parameters
    ----------
    img : (H, W) or (H, W, 3) float array
        RGB or gray (replicated to RGB) in [0, 255].

    Returns
    -------
    (H, W, 3) float32
        L in [0, 100], a and b in their usual ranges.
    """
    from skimage.color import rgb2lab

    rgb = img if img.ndim == 3 else np.repeat(img[:, :, None], 3, axis=2)
    lab = rgb2lab(np.clip(rgb, 0.0, 255.0) / 255.0)
    return np.ascontiguousarray(lab, dtype=np.float32)


def _check_window(window: Any) -> int:
    """The support window (odd k, at most 101), also for :func:`stereo.costs.check_cost_window`."""
    return check_window(window, "window", maximum=101)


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

    Parameters
    ----------
    volume : (H, W, D) array
        Pixel costs of the pair (any builder of :mod:`stereo.costs`, hypothesis ``k`` = disparity
        ``min_disp + k``; converted to float32).
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255] (computed as float32; a gray/colour mix is compared in
        gray). Must be finite and of the same size.
        The pair the volume was built from: colour gives colour weights, gray uses lightness only.
    window : int, default 35
        Odd side of the square support window (at most 101).
    gamma_c : float, default GAMMA_C
        Colour bandwidth in CIELab units (> 0; :data:`GAMMA_C` = 20, the paper's value is 5).
    gamma_p : float, default 17.5
        Spatial bandwidth in pixels (> 0).
    min_disp : int, default 0
        Disparity of hypothesis 0 (``min_disp + D`` at most the width).
    progress : callable, optional
        ``progress(done_rows, total_rows, label)``, called as bands of rows finish (the aggregation takes
        minutes on large images).

    Returns
    -------
    (H, W, D) float32
        Weighted means of the input costs, so within the input's range; out-of-image hypotheses
        (``c - d < 0``) get the input volume's maximum cost.

    Raises
    ------
    InputError
        For a volume of another size than the images, a bad window, range or bandwidth.
    ResourceError
        Before allocating, when :func:`estimate_asw_memory` exceeds the available memory.
    """
    from ._asw_nb import _asw_kernel

    v = check_float_volume(volume)
    lf, rt = check_pair(left, right)
    H, W, D = v.shape
    if lf.shape[:2] != (H, W):
        raise InputError(f"cost volume must have the image size {lf.shape[1]}x{lf.shape[0]} (W x H), "
                         f"got {W}x{H}")
    md, _ = check_disparity_range(min_disp, D, W)
    win = _check_window(window)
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


def asw_volume(left: Any, right: Any, *, min_disp: int = 0, ndisp: int, window: int = 35,
               truncate: float = ASW_TRUNCATE, gamma_c: float = GAMMA_C, gamma_p: float = 17.5,
               progress=None) -> np.ndarray:
    """Truncated AD aggregated with adaptive support weights (Yoon & Kweon 2006): the ``asw`` cost.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        The rectified pair, intensities in [0, 255].
    min_disp, ndisp : int
        Hypothesis ``k`` is disparity ``min_disp + k``, ``0 <= k < ndisp``.
    window : int
        Odd side of the square support window (the paper's 35).
    truncate : float
        Truncation of the absolute difference (channel mean; :data:`ASW_TRUNCATE` = the paper's 40 on the
        RGB sum).
    gamma_c, gamma_p : float
        Colour (CIELab units, :data:`GAMMA_C`) and spatial (pixels) bandwidths of the weights.
    progress : callable, optional
        As for :func:`asw_aggregate`.

    Returns
    -------
    (H, W, ndisp) float32
        Weighted means of the truncated AD, lower = better; out-of-image hypotheses get ``truncate``.

    Raises
    ------
    ResourceError
        Before anything is allocated, when :func:`estimate_asw_memory` (input and output volumes, Lab
        images, per-thread tables) exceeds the available memory.
    """
    from .pixel import ad_volume

    h, w = np.shape(left)[:2]
    check_memory(estimate_asw_memory(h, w, int(ndisp), window=int(window) if isinstance(window, int) else 35),
                 f"the ASW cost volume of {w}x{h} pixels over {ndisp} disparities",
                 hint="reduce the disparity range or the image size")  # before the input volume exists
    vol = ad_volume(left, right, min_disp=min_disp, ndisp=ndisp, truncate=truncate)
    return asw_aggregate(vol, left, right, window=window, gamma_c=gamma_c, gamma_p=gamma_p, min_disp=min_disp,
                         progress=progress)
