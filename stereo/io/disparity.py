"""Disparity (and depth) map files.

In memory a disparity map is float32 ``(H, W)`` with NaN = invalid. On disk (format by extension):

* ``.pfm``  float32 Portable Float Map, ``inf`` = unknown (Middlebury 2014 ground truth, SceneFlow).
  Rows are stored bottom-to-top; a negative scale field means little-endian data.
* ``.png``  16-bit: ``disparity = value / scale`` with scale 256 by default (KITTI), ``0`` = invalid.
  8-bit PNG/PGM: Middlebury 2001/2003/2005 ground truth, ``disparity = value / scale`` with a scale that
  depends on the data set (Tsukuba 16, Venus 8, Teddy/Cones 4, 2005/2006 third size 3), ``0`` = invalid.
* ``.npy``  float array, NaN/inf = invalid.

The same files hold depth maps (e.g. depth in millimetres in a PFM); only the meaning differs.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ._files import check_pixels, decode_image_bytes, existing_file, read_bytes
from ..errors import FormatError, InputError
from ._atomic import atomic_path, check_output_path

READ_FORMATS = (".pfm", ".png", ".pgm", ".npy")
WRITE_FORMATS = (".pfm", ".png", ".npy")

_SCALE_HINT = ("give its scale ({option} S on the command line, scale= in Python): Middlebury 2001 Tsukuba 16, "
               "Venus 8, 2003 Teddy/Cones 4, 2005/2006 third size 3")


# ----------------------------------------------------------------------------------------------- PFM


def _read_file(p: Path, what: str) -> bytes:
    return read_bytes(p, what)[1]


_TOKEN = re.compile(rb"\s*(\S+)")


def _log_spread(values: np.ndarray) -> float:
    """Standard deviation of log2 |v| over (a sample of) the finite non-zero float32 values: a few units
    for real maps, about 70 for values read in the wrong byte order (their exponent bits are random)."""
    s = values[:: max(1, values.size // 65536)]
    with np.errstate(all="ignore"):
        m = np.abs(s.astype(np.float64))
        m = m[np.isfinite(m) & (m > 0)]
        if m.size < 16:
            return 0.0
        return float(np.std(np.log2(m)))


def read_pfm(path: str | os.PathLike) -> tuple[np.ndarray, float]:
    """Read a Portable Float Map.

    Parameters
    ----------
    path : str or os.PathLike
        A ``Pf`` (one channel) or ``PF`` (three channels) file.

    Returns
    -------
    array : (H, W) or (H, W, 3) float32
        C-contiguous, rows in the usual top-to-bottom order (the file stores them bottom-to-top); values as
        stored (``inf`` stays ``inf``).
    scale : float
        The absolute value of the header's scale field (its sign only gives the byte order: negative =
        little-endian).

    Raises
    ------
    FormatError
        For a missing, truncated or corrupt file.
    """
    p = existing_file(path, "PFM file")
    data = _read_file(p, "PFM file")
    pos = 0
    tokens = []
    for _ in range(4):  # magic, width, height, scale
        m = _TOKEN.match(data, pos)
        if m is None:
            raise FormatError(f"PFM file {str(p)!r} is truncated: incomplete header")
        tokens.append(m.group(1))
        pos = m.end()
    magic, w_tok, h_tok, s_tok = tokens
    if magic not in (b"PF", b"Pf"):
        raise FormatError(f"PFM file {str(p)!r} is not a PFM file: header starts with {magic[:8]!r}, expected PF or Pf")
    try:
        width, height, scale = int(w_tok), int(h_tok), float(s_tok)
    except ValueError:
        raise FormatError(f"PFM file {str(p)!r} has a corrupt header: size {w_tok[:16]!r} x {h_tok[:16]!r}, "
                          f"scale {s_tok[:16]!r}") from None
    if width < 1 or height < 1:
        raise FormatError(f"PFM file {str(p)!r} has an invalid size {width}x{height}")
    check_pixels(width, height, p, "PFM file")
    if scale == 0 or not np.isfinite(scale):
        raise FormatError(f"PFM file {str(p)!r} has an invalid scale field {scale!r} (must be non-zero)")
    if pos >= len(data) or data[pos:pos + 1] not in (b"\n", b"\r", b" ", b"\t"):
        raise FormatError(f"PFM file {str(p)!r} is truncated: no pixel data after the header")
    pos += 1
    channels = 3 if magic == b"PF" else 1
    count = width * height * channels
    if data[pos - 1:pos + 1] == b"\r\n" and len(data) - pos > 4 * count:  # a CRLF header
        pos += 1
    if len(data) - pos < 4 * count:
        raise FormatError(
            f"PFM file {str(p)!r} is truncated: {width}x{height}x{channels} floats need {4 * count} bytes, "
            f"found {len(data) - pos}"
        )
    dtype = np.dtype("<f4") if scale < 0 else np.dtype(">f4")
    arr = np.frombuffer(data, dtype=dtype, count=count, offset=pos)
    if _log_spread(arr) > 20 and _log_spread(arr.byteswap().view(arr.dtype)) < 10:
        order = "little" if scale < 0 else "big"
        raise FormatError(f"PFM file {str(p)!r} looks byte-swapped: its scale field {s_tok.decode(errors='replace')} "
                          f"says {order}-endian, but the values read that way span hundreds of orders of magnitude while "
                          f"the other byte order gives plausible values; the sign of the scale field is probably wrong")
    shape = (height, width, 3) if channels == 3 else (height, width)
    arr = np.ascontiguousarray(arr.reshape(shape)[::-1], dtype=np.float32)
    return arr, abs(scale)


def write_pfm(path: str | os.PathLike, array, *, scale: float = 1.0, overwrite: bool = False) -> Path:
    """Write a float32 PFM atomically (little-endian, rows bottom-to-top as the format requires).

    Parameters
    ----------
    path : str or os.PathLike
        Output file.
    array : (H, W) or (H, W, 3) numeric array
        Written as ``Pf`` or ``PF``; values as given (NaN and inf included).
    scale : float, default 1
        The positive header scale (1 for pixel units).
    overwrite : bool, default False
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    InputError
        For a bad shape, a non-numeric array or a non-positive scale.
    FormatError
        For an unusable output path (see :func:`~stereo.io.check_output_path`).
    """
    a = np.asarray(array)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)) or a.size == 0:
        raise InputError(f"PFM array must have shape (H, W) or (H, W, 3), got {a.shape}")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)) or a.dtype == bool:
        raise InputError(f"PFM array must be numeric, got dtype {a.dtype}")
    s = float(scale)
    if not (np.isfinite(s) and s > 0):
        raise InputError(f"PFM scale must be a positive finite number, got {scale!r}")
    p = check_output_path(path, overwrite=overwrite, what="PFM output")
    h, w = a.shape[:2]
    header = f"{'PF' if a.ndim == 3 else 'Pf'}\n{w} {h}\n{-s:g}\n".encode("ascii")
    body = np.ascontiguousarray(a[::-1], dtype="<f4").tobytes()
    with atomic_path(p, overwrite=overwrite, what="PFM output") as tmp:
        tmp.write_bytes(header + body)
    return p


# ------------------------------------------------------------------------------------------ reading


def _check_scale(scale, name: str = "scale") -> float:
    try:
        s = float(scale)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a positive number, got {scale!r}") from None
    if not (np.isfinite(s) and s > 0):
        raise InputError(f"{name} must be a positive number, got {scale!r}")
    return s


def _npy_header(p: Path):
    """(shape, dtype) declared by a .npy header, read with a bounded read; FormatError if the header is
    malformed or the file is shorter than the array it declares."""
    import io

    size = p.stat().st_size
    with open(p, "rb") as f:
        head = f.read(min(size, 1 << 16))
    fmt = np.lib.format
    b = io.BytesIO(head)
    version = fmt.read_magic(b)
    if version not in ((1, 0), (2, 0), (3, 0)):
        raise FormatError(f"disparity file {str(p)!r} is not a valid .npy file (format version {version})")
    reader = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
    shape, _, dtype = reader(b)
    if int(np.prod(shape, dtype=object)) * dtype.itemsize > size - b.tell():
        raise FormatError(f"disparity file {str(p)!r} is truncated: its header declares shape {shape}")
    return shape, dtype


def _single_channel(a: np.ndarray, p: Path) -> np.ndarray:
    """Disparity images are sometimes stored as 3-channel PNGs with equal channels: keep channel 0."""
    if a.ndim == 3 and a.shape[2] in (3, 4):
        c = a[:, :, :3]
        if not (np.array_equal(c[:, :, 0], c[:, :, 1]) and np.array_equal(c[:, :, 0], c[:, :, 2])):
            raise FormatError(f"disparity file {str(p)!r} is a colour image (its channels differ); "
                              "expected a single-channel disparity map")
        a = c[:, :, 0]
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim != 2:
        raise FormatError(f"disparity file {str(p)!r} must hold one channel, got shape {a.shape}")
    return a


def read_disparity(path: str | os.PathLike, *, scale: float | None = None,
                   scale_option: str = "--gt-scale") -> np.ndarray:
    """Read a disparity (or depth) map; the format follows the extension (``.pfm .png .pgm .npy``).

    In every case ``disparity = value / scale``:

    * ``.pfm``, ``.npy``: ``scale`` defaults to 1; ``inf`` and NaN become NaN.
    * 16-bit ``.png``/``.pgm``: ``scale`` defaults to 256 (KITTI); value 0 = invalid.
    * 8-bit ``.png``/``.pgm`` (Middlebury 2001-2006 ground truth): ``scale`` is required, as it depends on the
      data set (Tsukuba 16, Venus 8, Teddy/Cones 4, 2005/2006 third size 3); value 0 = invalid.

    Parameters
    ----------
    path : str or os.PathLike
        The map file (a 3-channel PNG with equal channels is read as one channel).
    scale : float, optional
        Positive divisor of the stored values (defaults above).
    scale_option : str, default "--gt-scale"
        The command-line option that gives ``scale``, named in the error for an 8-bit file without one.

    Returns
    -------
    (H, W) float32
        C-contiguous disparities in pixels (or the depth in the file's units), NaN = invalid.

    Raises
    ------
    InputError
        For a missing 8-bit scale or a bad scale.
    FormatError
        For missing, unreadable or malformed files, colour images, 3-channel PFMs and unknown extensions.
    """
    p = existing_file(path, "disparity file")
    ext = p.suffix.lower()
    if scale is not None:
        scale = _check_scale(scale)
    if ext == ".pfm":
        arr, _ = read_pfm(p)
        if arr.ndim != 2:
            raise FormatError(f"disparity file {str(p)!r} is a 3-channel PFM; expected a single-channel (Pf) map")
        d = arr.astype(np.float32, copy=True)
        d[~np.isfinite(d)] = np.nan
        if scale is not None and scale != 1.0:
            d /= np.float32(scale)
        return d
    if ext == ".npy":
        try:
            shape, dtype = _npy_header(p)
            if len(shape) in (2, 3):
                check_pixels(shape[1], shape[0], p, "disparity file")
            arr = np.load(p, allow_pickle=False)
        except FormatError:
            raise
        except Exception as e:  # NumPy raises many types for corrupt headers (SyntaxError, TokenError, ...)
            raise FormatError(f"disparity file {str(p)!r} is not a valid .npy file: "
                              f"{str(e).splitlines()[0][:100] if str(e) else type(e).__name__}") from None
        if not isinstance(arr, np.ndarray):
            raise FormatError(f"disparity file {str(p)!r} is not a .npy array file")
        if arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[:, :, 0]
        if arr.ndim != 2 or arr.size == 0:
            raise FormatError(f"disparity file {str(p)!r} must hold a 2-D array, got shape {arr.shape}")
        if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
            raise FormatError(f"disparity file {str(p)!r} must hold a numeric array, got dtype {arr.dtype}")
        d = np.array(arr, dtype=np.float32, order="C")
        d[~np.isfinite(d)] = np.nan
        if scale is not None and scale != 1.0:
            d /= np.float32(scale)
        return d
    if ext in (".png", ".pgm"):
        data = _read_file(p, "disparity file")
        raw = decode_image_bytes(p, data, "disparity file")
        if raw is None:
            raise FormatError(f"cannot decode disparity file {str(p)!r}: not an image or corrupt")
        raw = _single_channel(raw, p)
        if raw.dtype == np.uint16:
            s = 256.0 if scale is None else scale
        elif raw.dtype == np.uint8:
            if scale is None:
                raise InputError(f"disparity file {str(p)!r} is an 8-bit image whose scale is not stored in the "
                                 f"file; {_SCALE_HINT.format(option=scale_option)}")
            s = scale
        else:
            raise FormatError(f"disparity file {str(p)!r} has pixel type {raw.dtype}; expected 8- or 16-bit")
        d = raw.astype(np.float32) / np.float32(s)
        d[raw == 0] = np.nan
        return np.ascontiguousarray(d)
    raise FormatError(f"disparity file {str(p)!r}: unknown extension {p.suffix!r}; valid: {', '.join(READ_FORMATS)}")


# ------------------------------------------------------------------------------------------ writing


def _suggest_scale(max_value: float) -> float:
    """The largest power of two (down to 1/1024) at which ``max_value`` still fits in 16 bits."""
    s = 2.0 ** np.floor(np.log2(65535.0 / max_value)) if max_value > 0 else 256.0
    return float(max(s, 2.0 ** -10))


def write_disparity(path: str | os.PathLike, disp, *, scale: float = 256.0, overwrite: bool = False,
                    label: str | os.PathLike | None = None, scale_option: str | None = "--scale") -> Path:
    """Write a disparity (or depth) map atomically; the format follows the extension.

    * ``.pfm``: float32, invalid (NaN/inf) written as ``inf``; ``scale`` is ignored (values in pixels).
    * ``.png``: 16-bit, ``value = round(d * scale)``, 0 for invalid; values must be >= 0 and fit in
      ``65535 / scale`` (KITTI uses scale 256, i.e. at most 255.99 px), and a scale at which every valid
      value would round to 0 (= invalid) is refused.
    * ``.npy``: float32 with NaN for invalid.

    Parameters
    ----------
    path : str or os.PathLike
        Output file (``.pfm``, ``.png`` or ``.npy``).
    disp : (H, W) numeric array
        The map; NaN / inf = invalid.
    scale : float, default 256
        PNG scale (positive).
    overwrite : bool, default False
        Replace an existing file (otherwise refused).
    label : str or os.PathLike, optional
        The name the error messages give the output (default ``path``; e.g. the final name when ``path`` is
        a temporary file that replaces it).
    scale_option : str or None, default "--scale"
        The command-line option that sets ``scale``, named in the messages (None: the scale is fixed; the
        messages then suggest .pfm only).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    InputError
        For an unknown extension, a bad shape or dtype, or values a 16-bit PNG cannot hold (the message
        suggests a scale).
    FormatError
        For an unusable output path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = np.array([[1.5, np.nan], [0.25, 3.0]], np.float32)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = write_disparity(pathlib.Path(tmp) / "d.png", d)
    ...     read_disparity(p)                       # 16-bit PNG at scale 256, 0 = invalid
    array([[1.5 ,  nan],
           [0.25, 3.  ]], dtype=float32)
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in WRITE_FORMATS:
        raise InputError(f"disparity output {str(p)!r}: unknown extension {p.suffix!r}; "
                         f"valid: {', '.join(WRITE_FORMATS)}")
    a = np.asarray(disp)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim != 2 or a.size == 0:
        raise InputError(f"disparity to write must have shape (H, W), got {a.shape}")
    if a.dtype == bool or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise InputError(f"disparity to write must be numeric, got dtype {a.dtype}")
    d = np.asarray(a, dtype=np.float32)
    valid = np.isfinite(d)
    check_output_path(p, overwrite=overwrite, what="disparity output")
    if ext == ".pfm":
        out = np.where(valid, d, np.float32(np.inf)).astype(np.float32)
        return write_pfm(p, out, scale=1.0, overwrite=overwrite)
    if ext == ".npy":
        out = np.where(valid, d, np.float32(np.nan)).astype(np.float32)
        with atomic_path(p, overwrite=overwrite, what="disparity output") as tmp:
            with open(tmp, "wb") as f:
                np.save(f, out, allow_pickle=False)
        return p
    # 16-bit PNG
    import cv2

    s = _check_scale(scale)
    if valid.any():
        name = str(p if label is None else label)
        how = "" if scale_option is None else f" ({scale_option} on the command line, scale= in Python)"
        vals = d[valid].astype(np.float64)
        lo, hi = float(vals.min()), float(vals.max())
        if lo < 0:
            raise InputError(f"map to write to {name!r} has negative values (min {lo:g}); "
                             "16-bit PNG stores only values >= 0 (use .pfm or .npy)")
        if np.rint(hi * s) > 65535:
            fix = "use .pfm" if scale_option is None else f"use a smaller scale, e.g. {_suggest_scale(hi):g}{how}, or .pfm"
            raise InputError(f"map to write to {name!r} has max {hi:g}, more than a 16-bit PNG holds at scale "
                             f"{s:g} (at most {65535 / s:g}); {fix}")
        if hi > 0 and np.rint(hi * s) == 0:
            fix = "use .pfm" if scale_option is None else f"use a larger scale, e.g. {_suggest_scale(hi):g}{how}, or .pfm"
            raise InputError(f"map to write to {name!r} would be all zeros (= invalid) in a 16-bit PNG at scale "
                             f"{s:g}: its largest value {hi:g} rounds to 0; {fix}")
    q = np.zeros(d.shape, dtype=np.uint16)
    q[valid] = np.rint(d[valid].astype(np.float64) * s).astype(np.uint16)
    ok, buf = cv2.imencode(".png", q)
    if not ok:
        raise FormatError(f"could not encode disparity PNG for {str(p)!r}")
    with atomic_path(p, overwrite=overwrite, what="disparity output") as tmp:
        tmp.write_bytes(buf.tobytes())
    return p
