"""Colourised error maps: where a disparity map is wrong, and by how much, relative to the threshold.

Colours (RGB uint8):

- known ground truth, valid prediction: the absolute error ``e`` in eight bins of ``log2(e / threshold)``
  (``< -3, -3..-2, -2..-1, -1..0 | 0..1, 1..2, 2..3, > 3``) on the ColorBrewer RdYlBu diverging scale
  (Harrower & Brewer 2003): the four blues are errors within the threshold (good), the four yellow-to-red
  ones beyond it (bad: up to 2x, 4x, 8x and more than 8x the threshold);
- known ground truth, invalid prediction (NaN / inf): magenta;
- unknown ground truth: black;
- outside the evaluated region (``mask``), when one is given: the same colours at 35 % brightness.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import _as_map, _as_mask
from ..errors import InputError

PALETTE = np.array([
    (0x45, 0x75, 0xb4), (0x74, 0xad, 0xd1), (0xab, 0xd9, 0xe9), (0xe0, 0xf3, 0xf8),  # within the threshold
    (0xfe, 0xe0, 0x90), (0xfd, 0xae, 0x61), (0xf4, 0x6d, 0x43), (0xd7, 0x30, 0x27),  # beyond it
], dtype=np.uint8)
INVALID = np.array((255, 0, 255), dtype=np.uint8)
UNKNOWN = np.array((0, 0, 0), dtype=np.uint8)
DIM = 0.35


def error_map(pred: Any, gt: Any, *, mask: Any = None, threshold: float = 1.0) -> np.ndarray:
    """Colourised ``|pred - gt|`` (colours in the module docstring).

    Parameters
    ----------
    pred : (H, W) numeric array
        Predicted disparity, NaN / inf = invalid.
    gt : (H, W) numeric array
        Ground truth, NaN / inf = unknown.
    mask : (H, W) bool array, optional
        Evaluated region; pixels outside it are dimmed to 35 %.
    threshold : float, default 1
        Error threshold in pixels (> 0) separating the blue (within) from the red (beyond) bins.

    Returns
    -------
    (H, W, 3) uint8
        RGB image.

    Raises
    ------
    InputError
        For maps of different shapes, a bad mask or a non-positive threshold.
    """
    p = _as_map(pred, "predicted disparity")
    g = _as_map(gt, "ground-truth disparity")
    if p.shape != g.shape:
        raise InputError(f"predicted disparity and ground truth must have the same size, got "
                         f"{p.shape[1]}x{p.shape[0]} and {g.shape[1]}x{g.shape[0]}")
    t = float(threshold)
    if not (np.isfinite(t) and t > 0):
        raise InputError(f"threshold must be a positive number of pixels, got {threshold!r}")
    known = np.isfinite(g)
    valid = known & np.isfinite(p)
    out = np.zeros(g.shape + (3,), dtype=np.uint8)
    err = np.abs(np.where(valid, p, 0.0) - np.where(known, g, 0.0))
    with np.errstate(divide="ignore"):
        lv = np.log2(np.maximum(err, 1e-12) / t)
    idx = np.clip(np.floor(lv) + 4, 0, 7).astype(np.int64)
    out[valid] = PALETTE[idx[valid]]
    out[known & ~valid] = INVALID
    out[~known] = UNKNOWN
    if mask is not None:
        m = _as_mask(mask, g.shape, "mask")
        out[~m] = (out[~m].astype(np.float32) * DIM).astype(np.uint8)
    return out


def write_error_map(path: str | os.PathLike, pred: Any, gt: Any, *, mask: Any = None, threshold: float = 1.0,
                    overwrite: bool = False) -> Path:
    """:func:`error_map` written atomically to an image file (PNG recommended).

    Parameters
    ----------
    path : str or os.PathLike
        Output image.
    pred, gt, mask, threshold
        As for :func:`error_map`.
    overwrite : bool, default False
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    from ..io.images import write_image

    return write_image(path, error_map(pred, gt, mask=mask, threshold=threshold), overwrite=overwrite)
