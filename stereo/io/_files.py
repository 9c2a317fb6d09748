"""Reading input files: one mechanism for every reader of :mod:`stereo.io`.

* Only regular files are read (a device such as ``/dev/zero`` or a FIFO is refused before it is opened,
  so a read never runs until memory is exhausted or waits forever).
* Text files may start with a UTF-8 byte-order mark (as editors on Windows write them).
* Images are checked against a pixel limit from their declared size (file header) before they are
  decoded: :func:`set_max_pixels` (the command line's ``--max-pixels``), default :data:`DEFAULT_MAX_PIXELS`.
* Image names read from camera files are resolved inside their image folder (:func:`resolve_in_folder`):
  a name that leaves it (``../x.png``, an absolute path) is refused without saying what is there.
* Decoders run quietly (:func:`quiet_decoding`): what libpng, libtiff, OpenCV's log and Pillow print about
  a damaged file is not shown; the reader's own one-line error says what is wrong.
"""

from __future__ import annotations

import contextlib
import os
import stat
import sys
import threading
import warnings
from pathlib import Path, PurePath

import numpy as np

from ..errors import FormatError, InputError

from .._config import DEFAULT_MAX_PIXELS

_LIMIT = [DEFAULT_MAX_PIXELS]

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".ppm", ".pgm", ".pnm", ".tif", ".tiff", ".bmp")


def set_max_pixels(limit: int | None) -> int:
    """Set the largest image (width x height) the readers accept (checked from the header, before decoding).

    Parameters
    ----------
    limit : int or None
        Pixels; None restores :data:`DEFAULT_MAX_PIXELS`.

    Returns
    -------
    int
        The previous limit (to restore it).
    """
    old = _LIMIT[0]
    if limit is None:
        _LIMIT[0] = DEFAULT_MAX_PIXELS
    else:
        try:
            n = int(limit)
        except (TypeError, ValueError):
            raise InputError(f"max_pixels must be a positive integer, got {limit!r}") from None
        if n < 1 or n != limit:
            raise InputError(f"max_pixels must be a positive integer, got {limit!r}")
        _LIMIT[0] = n
    return old


def max_pixels() -> int:
    """The current pixel limit of the readers.

    Returns
    -------
    int
        Largest width x height decoded (see :func:`set_max_pixels`).
    """
    return _LIMIT[0]


def check_pixels(width: int, height: int, p, what: str) -> None:
    """Refuse an image whose declared size exceeds the pixel limit (before decoding it)."""
    n = int(width) * int(height)
    if n > _LIMIT[0]:
        raise FormatError(f"{what} {str(p)!r} declares {int(width)}x{int(height)} = {n} pixels, more than the "
                          f"limit of {_LIMIT[0]} (raise it with --max-pixels / stereo.io.set_max_pixels)")


def existing_file(path: str | os.PathLike, what: str) -> Path:
    """``path`` as a Path if it is an existing regular file (links followed), else a FormatError."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise FormatError(f"{what} not found: {str(p)!r}") from None
    except (OSError, ValueError) as e:
        raise FormatError(f"cannot open {what} {str(p)!r}: {getattr(e, 'strerror', None) or e}") from None
    if stat.S_ISDIR(st.st_mode):
        raise FormatError(f"{what} {str(p)!r} is a folder, expected a file")
    if not stat.S_ISREG(st.st_mode):
        raise FormatError(f"{what} {str(p)!r} is not a regular file (a device, FIFO or socket); expected a file")
    return p


def read_bytes(path: str | os.PathLike, what: str, *, allow_empty: bool = True) -> tuple[Path, bytes]:
    """The whole content of an existing regular file, or a FormatError naming it."""
    p = existing_file(path, what)
    try:
        with open(p, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):  # replaced between the checks
                raise FormatError(f"{what} {str(p)!r} is not a regular file")
            data = f.read()
    except OSError as e:
        if isinstance(e, FormatError):
            raise
        raise FormatError(f"cannot read {what} {str(p)!r}: {e.strerror or e}") from None
    if not data and not allow_empty:
        raise FormatError(f"{what} {str(p)!r} is empty")
    return p, data


def read_text(path: str | os.PathLike, what: str) -> tuple[Path, str]:
    """The content of a UTF-8 text file (a leading byte-order mark is dropped), or a FormatError."""
    p, data = read_bytes(path, what)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise FormatError(f"{what} {str(p)!r} is not a text file (not UTF-8)") from None
    if "\x00" in text:
        raise FormatError(f"{what} {str(p)!r} is not a text file (it holds NUL bytes)")
    return p, text


def image_header_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) declared by an image file's header, read without decoding the pixels; None when
    the format is not recognised."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR" and len(data) >= 33:
        # a PNG's first chunk, read here (as Pillow reads it, CRC checked): Pillow's import and plugin set-up
        # cost more than a command's whole start-up budget allows
        import struct
        import zlib

        (length,) = struct.unpack(">I", data[8:12])
        w, h = struct.unpack(">II", data[16:24])
        if length == 13 and w > 0 and h > 0 and zlib.crc32(data[12:29]) == struct.unpack(">I", data[29:33])[0]:
            return int(w), int(h)
    import io
    import warnings

    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow comes with imageio
        return None
    old = Image.MAX_IMAGE_PIXELS
    try:
        Image.MAX_IMAGE_PIXELS = None  # our own limit applies, not Pillow's
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with Image.open(io.BytesIO(data)) as im:
                w, h = im.size
    except Exception:  # Pillow raises many types for unknown or corrupt headers
        return None
    finally:
        Image.MAX_IMAGE_PIXELS = old
    return int(w), int(h)


_QUIET_LOCK = threading.RLock()


@contextlib.contextmanager
def quiet_decoding():
    """Run an image decoder without its own messages: the native libraries under OpenCV (libpng, libtiff)
    and OpenCV's log write to the process's standard error (file descriptor 2) directly, and Pillow warns
    about damaged metadata; a reader's error already names the file and the problem, in one line. Standard
    error is restored afterwards, also when the decoder raises.

    Decoders run one at a time under it (the descriptor and the warning filters are process-wide; two
    threads swapping them at once could leave them swapped). Another thread's own writes to standard error
    during a decode (a few milliseconds) are lost."""
    with _QUIET_LOCK, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError):  # no usable descriptor 2 (e.g. a detached process): nothing to hide
            yield
            return
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(null)


def decode_image_bytes(p, data: bytes, what: str):
    """OpenCV's decoding (``IMREAD_UNCHANGED``, BGR order) of an image file's bytes after checking its
    declared size against the pixel limit; None if OpenCV cannot decode it."""
    import cv2

    wh = image_header_size(data)
    if wh is not None:
        check_pixels(wh[0], wh[1], p, what)
    if not data:
        return None
    try:
        with quiet_decoding():
            img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        return None
    if img is not None and wh is None:
        check_pixels(img.shape[1], img.shape[0], p, what)
    return img


def resolve_in_folder(folder: str | os.PathLike, name: str, what: str, *, exts=IMAGE_EXTS) -> Path | None:
    """The file for image ``name`` (read from a camera file) inside ``folder``.

    Parameters
    ----------
    folder : path
        The image folder.
    name : str
        A file name or stem from a camera file (par, COLMAP, JSON, TUM lists).
    what : str
        How messages name it (e.g. ``"image name"``).
    exts : tuple of str
        Extensions tried, in order, for ``<stem><ext>`` when ``folder/name`` is not a file.

    Returns
    -------
    Path or None
        ``folder/name`` if it is a file, else ``folder/<stem><ext>`` for the first existing ``ext``; None if
        none exists.

    Raises
    ------
    FormatError
        When ``name`` is absolute or resolves outside ``folder`` (``..``, links pointing out); the message
        does not reveal whether such a file exists.
    """
    d = Path(folder)
    pure = PurePath(name)
    bad = pure.is_absolute() or bool(pure.drive) or ".." in pure.parts or "\x00" in name
    if not bad:
        root = os.path.realpath(d)
        target = os.path.realpath(d / name)
        bad = os.path.commonpath([root, target]) != root
    if bad:
        raise FormatError(f"{what} {name!r} points outside the image folder {str(d)!r}; image names in camera "
                          f"files must stay inside it")
    p = d / name
    if p.is_file():
        return p
    stem = pure.stem if pure.suffix.lower() in exts else pure.name
    for ext in exts:
        q = p.with_name(stem + ext)
        if q.is_file():
            if os.path.commonpath([os.path.realpath(d), os.path.realpath(q)]) != os.path.realpath(d):
                raise FormatError(f"{what} {name!r} points outside the image folder {str(d)!r}; image names in "
                                  f"camera files must stay inside it")
            return q
    return None
