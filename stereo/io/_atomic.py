"""Atomic file output of one file: write to a temporary file in the target folder, then rename.

A run that writes several files plans them with :class:`stereo.io.OutputPlan` (all checked before any work,
all renamed together at the end); the writers of :mod:`stereo.io` use :func:`atomic_path` for each file.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

from ..errors import FormatError
from .outputs import temp_name


def check_output_path(path: str | os.PathLike, *, overwrite: bool = False, what: str = "output") -> Path:
    """Refuse an output whose folder does not exist, that is a folder, or that exists without ``overwrite``.

    Parameters
    ----------
    path : str or os.PathLike
        The output file to be written.
    overwrite : bool, default False
        Allow replacing an existing file.
    what : str, default "output"
        How the error messages name the output (e.g. ``"PLY output"``).

    Returns
    -------
    pathlib.Path
        ``path`` as a Path.

    Raises
    ------
    FormatError
        For a missing folder, a folder given as the file, or an existing file without ``overwrite``.
    """
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise FormatError(f"{what} folder does not exist: {str(parent)!r} (for {str(p)!r})")
    if p.is_dir():
        raise FormatError(f"{what} {str(p)!r} is a folder, expected a file name")
    if os.path.lexists(p) and not overwrite:  # a symbolic link counts, even one to a missing file
        raise FormatError(f"{what} {str(p)!r} already exists; pass overwrite=True to replace it")
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, overwrite: bool = True, what: str = "output") -> Iterator[Path]:
    """Context manager: a temporary path next to ``path`` (same suffix), renamed onto ``path`` on success.

    If the body raises (or the process is interrupted), the temporary file is removed and an existing
    ``path`` is left untouched. Without ``overwrite`` the target is created exclusively (an existing or
    concurrently created ``path`` is refused, never replaced). Temporaries are named as
    :func:`stereo.io.outputs.temp_name` says, so a killed run's leftovers are removed by the next
    :meth:`stereo.io.OutputPlan.check` of the folder.
    The temporary file gets the usual permissions (0666 minus the umask).

    Parameters
    ----------
    path : str or os.PathLike
        The final output file (checked with :func:`check_output_path` first).
    overwrite : bool, default True
        Allow replacing an existing file.
    what : str, default "output"
        How the error messages name the output.

    Yields
    ------
    pathlib.Path
        The temporary file to write to.

    Raises
    ------
    FormatError
        As :func:`check_output_path`.
    """
    p = check_output_path(path, overwrite=overwrite, what=what)
    tmp_path = temp_name(p)
    fd = os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # the umask applies
    os.close(fd)
    try:
        yield tmp_path
        if overwrite:
            os.replace(tmp_path, p)
        else:
            try:
                os.link(tmp_path, p)
            except FileExistsError:
                raise FormatError(f"{what} {str(p)!r} already exists; pass overwrite=True to replace it") from None
            except OSError:
                if os.path.lexists(p):
                    raise FormatError(f"{what} {str(p)!r} already exists; pass overwrite=True to replace it") from None
                os.replace(tmp_path, p)
            else:
                os.unlink(tmp_path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise
