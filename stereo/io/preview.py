"""Colour previews of disparity and depth maps.

Values are mapped linearly from ``[vmin, vmax]`` onto a perceptual colour map (Turbo by default:
A. Mikhailov, "Turbo, an improved rainbow colormap for visualization", Google AI blog, 2019; or the
matplotlib maps viridis, plasma, cividis, inferno, magma of van der Walt & Smith, 2015), as tabulated by
OpenCV's ``applyColorMap``. Invalid pixels (NaN/inf) are black; Turbo and viridis have no black, so
invalid pixels stay distinguishable (inferno and magma start near black).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._validate import check_choice, check_float
from ..errors import InputError
from .images import write_image

# name -> OpenCV colour map attribute
CMAPS = {
    "turbo": "COLORMAP_TURBO",
    "viridis": "COLORMAP_VIRIDIS",
    "plasma": "COLORMAP_PLASMA",
    "cividis": "COLORMAP_CIVIDIS",
    "inferno": "COLORMAP_INFERNO",
    "magma": "COLORMAP_MAGMA",
}

_LUTS: dict = {}


def _lut(attr: str) -> np.ndarray:
    """The (256, 3) RGB table of an OpenCV colour map."""
    if attr not in _LUTS:
        import cv2

        ramp = np.arange(256, dtype=np.uint8).reshape(256, 1)
        bgr = cv2.applyColorMap(ramp, getattr(cv2, attr)).reshape(256, 3)
        _LUTS[attr] = np.ascontiguousarray(bgr[:, ::-1])
    return _LUTS[attr]


def colorize(disp, *, vmin: float | None = None, vmax: float | None = None,
             cmap: str = "turbo") -> tuple[np.ndarray, float, float]:
    """Colour a disparity or depth map with a perceptual colour map.

    Parameters
    ----------
    disp : (H, W) numeric array
        The map; NaN / inf = invalid (drawn black).
    vmin, vmax : float, optional
        Range mapped linearly onto the colour map; values outside are clipped to its ends. Default: the 1st
        and 99th percentiles of the valid values, so a few outliers do not flatten the preview.
    cmap : {"turbo", "viridis", "plasma", "cividis", "inferno", "magma"}, default "turbo"
        The colour map (OpenCV's tables).

    Returns
    -------
    rgb : (H, W, 3) uint8
        The preview.
    vmin, vmax : float
        The range used; ``nan`` for an end that was not given when no pixel is valid (the image is then
        black).

    Raises
    ------
    InputError
        For a bad shape or dtype, an unknown colour map or ``vmax < vmin``.

    Examples
    --------
    >>> rgb, lo, hi = colorize(np.array([[0.0, 1.0], [2.0, np.nan]]), vmin=0, vmax=2)
    >>> rgb.shape, rgb.dtype, (lo, hi), rgb[1, 1].tolist()      # invalid = black
    ((2, 2, 3), dtype('uint8'), (0.0, 2.0), [0, 0, 0])
    """
    attr = check_choice(cmap, "cmap", CMAPS)
    d = np.asarray(disp)
    if d.ndim == 3 and d.shape[2] == 1:
        d = d[:, :, 0]
    if d.ndim != 2 or d.size == 0:
        raise InputError(f"map to colour must have shape (H, W), got {d.shape}")
    if d.dtype == bool or not (np.issubdtype(d.dtype, np.floating) or np.issubdtype(d.dtype, np.integer)):
        raise InputError(f"map to colour must be numeric, got dtype {d.dtype}")
    d = d.astype(np.float64)
    valid = np.isfinite(d)
    lo = None if vmin is None else check_float(vmin, "vmin")
    hi = None if vmax is None else check_float(vmax, "vmax")
    if (lo is None or hi is None) and valid.any():
        p1, p99 = np.percentile(d[valid], [1.0, 99.0])
        lo = float(p1) if lo is None else lo
        hi = float(p99) if hi is None else hi
    rgb = np.zeros(d.shape + (3,), dtype=np.uint8)
    if lo is None or hi is None:
        return rgb, float("nan") if lo is None else lo, float("nan") if hi is None else hi
    if hi < lo:
        raise InputError(f"vmax must be at least vmin, got vmin={lo:g}, vmax={hi:g}")
    span = hi - lo
    t = np.zeros(d.shape) if span == 0 else (np.where(valid, d, lo) - lo) / span
    idx = np.rint(np.clip(t, 0.0, 1.0) * 255.0).astype(np.uint8)
    rgb[valid] = _lut(attr)[idx[valid]]
    return rgb, float(lo), float(hi)

#: extensions :func:`write_preview` writes (8-bit colour formats)
WRITE_FORMATS = (".png", ".ppm", ".pnm", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp")


def write_preview(path: str | os.PathLike, disp, *, vmin: float | None = None, vmax: float | None = None,
                  cmap: str = "turbo", overwrite: bool = False) -> tuple[float, float]:
    """Write the :func:`colorize` preview of ``disp`` as an 8-bit RGB image (by extension, e.g. PNG),
    atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Output image file.
    disp : (H, W) numeric array
        The map; NaN / inf = invalid.
    vmin, vmax, cmap
        As for :func:`colorize`.
    overwrite : bool, default False
        Replace an existing file.

    Returns
    -------
    vmin, vmax : float
        The range used, so callers can print it.
    """
    rgb, lo, hi = colorize(disp, vmin=vmin, vmax=vmax, cmap=cmap)
    write_image(Path(path), rgb, overwrite=overwrite)
    return lo, hi
