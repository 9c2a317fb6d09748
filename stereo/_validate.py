"""Input checks shared by all public wrappers.

Each check raises :class:`stereo.errors.InputError` (or :class:`~stereo.errors.ResourceError`) with a
message that names the parameter, what was expected and what was received.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from typing import Any, Iterator, Mapping

import numpy as np

from .errors import InputError, ResourceError

_TRUSTED = contextvars.ContextVar("stereo_trusted_inputs", default=False)


@contextlib.contextmanager
def trusted() -> Iterator[None]:
    """The internal entry of the wrappers for a pipeline that checked its inputs once at its edge.

    Inside the block, the full passes over already-converted arrays (finiteness of images, guides and
    float cost volumes) are skipped: a pipeline enters it after :func:`check_pair` & co. have run on its
    inputs, and everything it passes inward comes from those arrays or from the library's own builders
    (finite by construction). Shapes, dtypes, ranges and scalar knobs are still checked (cheap), and
    results are the same bits: the skipped checks only ever raise.
    """
    token = _TRUSTED.set(True)
    try:
        yield
    finally:
        _TRUSTED.reset(token)


def as_image(img: Any, name: str = "image") -> np.ndarray:
    """Return ``img`` as a C-contiguous float32 ``(H, W)`` or ``(H, W, 3)`` array.

    Accepts any real dtype; does not rescale (callers that read files scale to [0, 255] in ``stereo.io``).
    """
    a = np.asarray(img)
    if a.dtype == bool or not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise InputError(f"{name} must be a numeric array, got dtype {a.dtype}")
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim == 3 and a.shape[2] == 4:
        a = a[:, :, :3]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)):
        raise InputError(f"{name} must have shape (H, W) or (H, W, 3), got {a.shape}")
    if a.shape[0] < 1 or a.shape[1] < 1:
        raise InputError(f"{name} must not be empty, got shape {a.shape}")
    checked = _TRUSTED.get() and a.dtype == np.float32 and a.flags.c_contiguous
    a = np.ascontiguousarray(a, dtype=np.float32)
    if not checked and not np.isfinite(a).all():
        raise InputError(f"{name} must contain only finite values (found NaN or inf)")
    return a


def as_gray(img: np.ndarray) -> np.ndarray:
    """Luma of a float32 image (ITU-R BT.601 weights), C-contiguous float32 ``(H, W)``."""
    if img.ndim == 2:
        return np.ascontiguousarray(img, dtype=np.float32)
    if img.ndim == 3 and img.shape[2] == 3 and img.shape[0] * img.shape[1] >= 1 << 16:
        from ._nbmath import luma  # the same bits as the expression below, faster on large images

        out = np.empty(img.shape[:2], np.float32)
        luma(np.ascontiguousarray(img, dtype=np.float32), out)
        return out
    g = img[..., 0] * np.float32(0.299) + img[..., 1] * np.float32(0.587) + img[..., 2] * np.float32(0.114)
    return np.ascontiguousarray(g, dtype=np.float32)


def check_pair(left: Any, right: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate a rectified pair: same height and width, same number of channels."""
    lf = as_image(left, "left image")
    rt = as_image(right, "right image")
    if lf.shape[:2] != rt.shape[:2]:
        raise InputError(
            f"left and right images must have the same size, got {lf.shape[1]}x{lf.shape[0]} (left) "
            f"and {rt.shape[1]}x{rt.shape[0]} (right)"
        )
    if lf.ndim != rt.ndim:
        lf, rt = as_gray(lf), as_gray(rt)
    return lf, rt


def check_int(value: Any, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer within ``[minimum, maximum]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            value = int(value)
        else:
            raise InputError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise InputError(f"{name} must be at least {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise InputError(f"{name} must be at most {maximum}, got {value}")
    return value


def check_float(value: Any, name: str, *, minimum: float | None = None, maximum: float | None = None,
                strict_min: bool = False) -> float:
    """A finite float within the given bounds (``strict_min``: strictly greater than ``minimum``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}")
    if minimum is not None and (v <= minimum if strict_min else v < minimum):
        raise InputError(f"{name} must be {'greater than' if strict_min else 'at least'} {minimum}, got {v:g}")
    if maximum is not None and v > maximum:
        raise InputError(f"{name} must be at most {maximum}, got {v:g}")
    return v


def check_window(size: Any, name: str = "window", *, maximum: int = 51) -> int:
    """An odd window size in ``[1, maximum]``."""
    k = check_int(size, name, minimum=1)
    if k % 2 == 0:
        raise InputError(f"{name} must be an odd number of pixels, got {k}")
    if k > maximum:
        raise InputError(f"{name} must be at most {maximum}, got {k}")
    return k


def check_disparity_range(min_disp: Any, ndisp: Any, width: int) -> tuple[int, int]:
    """``min_disp >= 0`` and ``1 <= ndisp``, with ``min_disp + ndisp <= width``."""
    md = check_int(min_disp, "min_disp", minimum=0)
    if md >= width:
        raise InputError(f"min_disp must be less than the image width {width}, got {md}")
    nd = check_int(ndisp, "ndisp")
    if nd < 1 or md + nd > width:
        raise InputError(
            f"ndisp must be a positive integer with min_disp + ndisp at most the image width {width}, "
            f"got ndisp={nd} (min_disp={md})"
        )
    return md, nd


def check_bbox(bbox: Any, name: str = "bbox") -> tuple[np.ndarray, np.ndarray]:
    """A scene box ``((xmin, ymin, zmin), (xmax, ymax, zmax))`` with finite ``min < max`` on every axis.

    Returns ``(lo, hi)``: float64 ``(3,)`` copies."""
    try:
        b = np.array(bbox, dtype=np.float64)
    except (TypeError, ValueError):
        b = None
    if b is None or b.shape != (2, 3) or not np.isfinite(b).all() or (b[1] <= b[0]).any():
        got = b.tolist() if b is not None else repr(bbox)
        raise InputError(f"{name} must be ((xmin, ymin, zmin), (xmax, ymax, zmax)) with finite min < max on every "
                         f"axis, got {got}")
    return b[0].copy(), b[1].copy()


def check_choice(value: Any, name: str, registry: Mapping[str, Any]) -> Any:
    """Resolve a string choice through ``registry``; the error lists the valid names."""
    if isinstance(value, str) and value.lower() in registry:
        return registry[value.lower()]
    names = ", ".join(sorted(registry))
    raise InputError(f"unknown {name} {value!r}; valid names: {names}")


def check_finite_array(a: Any, name: str, *, ndim: int | None = None, shape: tuple | None = None,
                       allow_nan: bool = False) -> np.ndarray:
    """A float32 array of the given rank/shape, finite (or NaN where ``allow_nan``)."""
    arr = np.asarray(a)
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"{name} must be a numeric array, got dtype {arr.dtype}")
    if ndim is not None and arr.ndim != ndim:
        raise InputError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    if shape is not None and arr.shape != tuple(shape):
        raise InputError(f"{name} must have shape {tuple(shape)}, got {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    bad = np.isinf(arr) if allow_nan else ~np.isfinite(arr)
    if bad.any():
        raise InputError(f"{name} must contain only finite values{' or NaN' if allow_nan else ''}")
    return arr


def check_volume(volume: Any, name: str = "cost volume") -> np.ndarray:
    """A C-contiguous ``(H, W, D)`` cost volume: uint8, uint16 or float32 kept as is, others to float32."""
    v = np.asarray(volume)
    if v.ndim != 3 or min(v.shape) < 1:
        raise InputError(f"{name} must have shape (H, W, D) with every size positive, got {v.shape}")
    if v.dtype not in (np.uint8, np.uint16, np.float32):
        if not (np.issubdtype(v.dtype, np.floating) or np.issubdtype(v.dtype, np.integer)):
            raise InputError(f"{name} must be numeric, got dtype {v.dtype}")
        v = v.astype(np.float32)
    checked = _TRUSTED.get() and v.flags.c_contiguous
    v = np.ascontiguousarray(v)
    if v.dtype == np.float32 and not checked and not np.isfinite(v).all():
        raise InputError(f"{name} must contain only finite costs (found NaN or inf)")
    return v


def available_memory() -> int:
    """Bytes of memory this process can reasonably use, read now.

    Returns
    -------
    int
        ``MemAvailable`` of ``/proc/meminfo``, else 80 % of the physical memory, else 8 GiB.
    """
    return _read_available_memory()


def _read_available_memory() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(0.8 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def check_memory(nbytes: float, what: str, *, hint: str = "", available: int | None = None) -> None:
    """Refuse, before allocating, work whose estimate exceeds the available memory (``available``: a
    reading of :func:`available_memory` the caller made for several decisions; default: read now)."""
    avail = available_memory() if available is None else available
    if nbytes > avail:
        msg = (f"{what} would need about {nbytes / 2**30:.1f} GiB of memory, more than the "
               f"{avail / 2**30:.1f} GiB available")
        if hint:
            msg += f"; {hint}"
        raise ResourceError(msg)
