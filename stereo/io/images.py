"""Image files: 8- and 16-bit PNG, PPM/PGM, JPEG, TIFF (and whatever else OpenCV or imageio decodes).

Images are returned in the toolkit's layout: C-contiguous float32, ``(H, W)`` gray or ``(H, W, 3)`` RGB,
intensities in ``[0, 255]`` (16-bit files are scaled by 255/65535). Alpha channels are dropped, palette
images are expanded to RGB, gray+alpha PNGs stay gray. Pixels are returned as stored (an EXIF
orientation tag is not applied, so a pair keeps the geometry its calibration refers to).

Decoding is done by OpenCV (``cv2.imdecode`` with ``IMREAD_UNCHANGED``) on the file's bytes: it reads
16-bit PNG, PGM/PPM and (LZW-compressed) TIFF losslessly, where imageio returns 16-bit PPM as 8-bit and
needs extra codecs for LZW TIFF. imageio (its Pillow plugin) is the fallback for formats OpenCV cannot decode (e.g. GIF).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._validate import as_gray
from ._files import IMAGE_EXTS, decode_image_bytes, quiet_decoding, read_bytes, resolve_in_folder
from ..errors import FormatError, InputError
from ._atomic import atomic_path, check_output_path

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: file extensions of the image formats this package reads, in the order :func:`find_image` tries them
IMAGE_EXTENSIONS = IMAGE_EXTS


def find_image(folder: str | os.PathLike, name: str) -> Path | None:
    """The image file of view ``name`` in ``folder``, or None.

    Parameters
    ----------
    folder : path
        Folder to look in.
    name : str
        A file name (``"im0.png"``) or a stem (``"im0"``).

    Returns
    -------
    Path or None
        ``folder / name`` when it is a file, else the first ``folder / (stem + ext)`` that is a file, ``ext``
        taken from :data:`IMAGE_EXTENSIONS` in order (``stem`` is ``name`` without an image extension).

    Raises
    ------
    FormatError
        When ``name`` (read from a camera file) is absolute or resolves outside ``folder`` (see
        :func:`stereo.io.resolve_in_folder`).
    """
    return resolve_in_folder(folder, name, "image name", exts=IMAGE_EXTENSIONS)

# extensions write_image accepts -> (supports 16 bit, supports colour)
_WRITE_FORMATS = {
    ".png": (True, True),
    ".pgm": (True, False),
    ".ppm": (True, True),
    ".pnm": (True, True),
    ".tif": (True, True),
    ".tiff": (True, True),
    ".jpg": (False, True),
    ".jpeg": (False, True),
    ".bmp": (False, True),
}

#: extensions :func:`write_image` writes
WRITE_FORMATS = tuple(_WRITE_FORMATS)


def _read_bytes(path: str | os.PathLike, what: str) -> tuple[Path, bytes]:
    """The whole content of an existing, non-empty regular file, or a FormatError naming it."""
    return read_bytes(path, what, allow_empty=False)


def _decode(p: Path, data: bytes) -> np.ndarray:
    """Decode image bytes to an integer (or float) array in RGB(A) / gray order, unscaled."""
    img = decode_image_bytes(p, data, "image file")
    if img is not None:
        if img.ndim == 3 and img.shape[2] == 3:
            img = img[:, :, ::-1]
        elif img.ndim == 3 and img.shape[2] == 4:
            # gray+alpha PNG (colour type 4): OpenCV expands it to BGRA with equal channels
            if data[:8] == _PNG_SIGNATURE and len(data) > 25 and data[25] == 4:
                img = img[:, :, 0]
            else:
                img = img[:, :, 2::-1]
        return img
    try:  # formats OpenCV does not decode
        import imageio.v3 as iio

        with quiet_decoding():
            img = np.asarray(iio.imread(data, index=0, plugin="pillow"))
    except Exception:  # imageio raises many unrelated types for undecodable data
        raise FormatError(f"cannot decode image file {str(p)!r}: not an image, corrupt or unsupported format") from None
    if img.ndim == 3 and img.shape[2] == 4:
        img = img[:, :, :3]
    elif img.ndim == 3 and img.shape[2] == 2:
        img = img[:, :, 0]
    return img


def read_image(path: str | os.PathLike, *, gray: bool = False, keep_8bit: bool = False) -> np.ndarray:
    """Read an image file in the toolkit's layout.

    8-bit files keep their values, 16-bit files are scaled by 255/65535, 1-bit files map to {0, 255};
    floating-point files (e.g. float TIFF) are returned unchanged. RGBA loses its alpha channel and palette
    images are expanded to RGB. The EXIF orientation is not applied.

    Parameters
    ----------
    path : str or os.PathLike
        Any format OpenCV decodes (PNG, PPM/PGM, JPEG, TIFF, BMP), or imageio/Pillow as a fallback (GIF).
    gray : bool, default False
        Convert colour to luma (ITU-R BT.601 weights).
    keep_8bit : bool, default False
        Return 8-bit files (without ``gray``) as uint8 with the same values, a quarter of the memory (the
        tiled matcher converts them tile by tile).

    Returns
    -------
    (H, W) or (H, W, 3) float32 (uint8 with ``keep_8bit`` for 8-bit files)
        C-contiguous, gray or RGB, intensities in [0, 255].

    Raises
    ------
    FormatError
        For a missing or empty file, a folder, a file that is not a decodable image, an unsupported layout,
        NaN/inf pixels, or integer values outside 0..65535.
    """
    p, data = _read_bytes(path, "image file")
    img = _decode(p, data)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3)) or img.size == 0:
        raise FormatError(f"image file {str(p)!r} has an unsupported layout {img.shape}; expected gray or RGB")
    if img.dtype == np.uint8:
        if keep_8bit and not gray:
            return np.ascontiguousarray(img)
        out = img.astype(np.float32)
    elif img.dtype == np.uint16:
        out = img.astype(np.float32) * np.float32(255.0 / 65535.0)
    elif img.dtype == bool:
        out = img.astype(np.float32) * np.float32(255.0)
    elif np.issubdtype(img.dtype, np.floating):
        out = img.astype(np.float32)
        if not np.isfinite(out).all():
            raise FormatError(f"image file {str(p)!r} contains NaN or inf pixels")
    elif np.issubdtype(img.dtype, np.integer):
        # e.g. imageio's int32 for 16-bit netpbm: decide the bit depth from the value range
        top = int(img.max()) if img.size else 0
        if img.min() < 0 or top > 65535:
            raise FormatError(f"image file {str(p)!r} has pixel values outside 0..65535 (dtype {img.dtype})")
        out = img.astype(np.float32) * np.float32(255.0 / 65535.0 if top > 255 else 1.0)
    else:
        raise FormatError(f"image file {str(p)!r} has an unsupported pixel type {img.dtype}")
    if gray:
        out = as_gray(out)
    return np.ascontiguousarray(out, dtype=np.float32)


def _to_storable(img, p: Path) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim == 3 and a.shape[2] == 4:
        a = a[:, :, :3]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)) or a.size == 0:
        raise InputError(f"image to write to {str(p)!r} must have shape (H, W) or (H, W, 3), got {a.shape}")
    if a.dtype in (np.uint8, np.uint16):
        return np.ascontiguousarray(a)
    if a.dtype == bool:
        return np.ascontiguousarray(a.astype(np.uint8) * np.uint8(255))
    if not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise InputError(f"image to write to {str(p)!r} must be numeric, got dtype {a.dtype}")
    f = a.astype(np.float64)
    if not np.isfinite(f).all():
        raise InputError(f"image to write to {str(p)!r} contains NaN or inf")
    return np.ascontiguousarray(np.clip(np.rint(f), 0, 255).astype(np.uint8))


def write_image(path: str | os.PathLike, img, *, overwrite: bool = False) -> Path:
    """Write an image atomically; the format follows the extension (.png .pgm .ppm .pnm .tif .tiff .jpg .bmp).

    uint16 arrays are written as 16-bit files (PNG, PGM/PPM, TIFF); uint8 arrays as is; bool as {0, 255};
    anything else as 8-bit after rounding and clipping to [0, 255]. JPEG quality is 95.

    Parameters
    ----------
    path : str or os.PathLike
        Output file.
    img : (H, W) or (H, W, 3) array
        Gray or RGB (an alpha channel is dropped); ``.pgm`` needs a gray image, gray written to ``.ppm``
        becomes three equal channels.
    overwrite : bool, default False
        Replace an existing file (otherwise refused).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    InputError
        For an unknown extension, a bad shape or dtype, NaN/inf values, 16-bit data for an 8-bit format or
        colour for ``.pgm``.
    FormatError
        For an unusable output path or a failed encoding.
    """
    import cv2

    p = Path(path)
    ext = p.suffix.lower()
    if ext not in _WRITE_FORMATS:
        raise InputError(
            f"image output {str(p)!r}: unknown extension {p.suffix!r}; valid: {', '.join(sorted(_WRITE_FORMATS))}"
        )
    check_output_path(p, overwrite=overwrite, what="image output")
    a = _to_storable(img, p)
    bits16, colour = _WRITE_FORMATS[ext]
    if a.dtype == np.uint16 and not bits16:
        raise InputError(f"image output {str(p)!r}: {ext} cannot store 16-bit images; use .png or .tif")
    if a.ndim == 3 and not colour:
        raise InputError(f"image output {str(p)!r}: {ext} stores gray images only, got a colour image; use .ppm or .png")
    if a.ndim == 3:
        a = np.ascontiguousarray(a[:, :, ::-1])
    elif ext == ".ppm":  # PPM is colour only: store gray as three equal channels
        a = np.ascontiguousarray(np.repeat(a[:, :, None], 3, axis=2))
    params = [cv2.IMWRITE_JPEG_QUALITY, 95] if ext in (".jpg", ".jpeg") else []
    ok, buf = cv2.imencode(ext, a, params)
    if not ok:
        raise FormatError(f"could not encode image for {str(p)!r}")
    with atomic_path(p, overwrite=overwrite, what="image output") as tmp:
        tmp.write_bytes(buf.tobytes())
    return p
