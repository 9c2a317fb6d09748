"""Planning the outputs of a run: check every output before any work, write them all at the end.

One run of a command (or of a script) usually writes several files: a disparity map, a depth map, a point
cloud, a preview. :class:`OutputPlan` collects all of them up front and refuses, before anything is computed,

* an output whose folder does not exist, is not a folder or is not writable (checked by creating and
  removing a probe file there, so read-only mounts and permissions are both caught);
* an output that is an input, or another output, under another spelling (``./d.pfm`` and ``d.pfm``, a
  symbolic or hard link: resolved paths and device/inode numbers are compared);
* an output that exists (a symbolic link counts, even one to a missing file), unless ``overwrite`` is
  given, and one that exists but is not a regular file (a folder, a device such as ``/dev/null``);
* an output whose extension is not one of the formats its writer produces.

At the end, :meth:`OutputPlan.commit` hands out temporary files next to the targets; when the body has
written all of them, they are renamed onto the targets one after the other with SIGINT/SIGTERM/SIGHUP
held back, so an interrupted run leaves either every new output or none (and never a half-written file).
Without ``overwrite`` each target is created exclusively (a hard link that fails if the name appeared in the
meantime, e.g. from a concurrent run), and the outputs already placed are removed again in that case.
Temporaries left behind by a killed run (their names are ``.<name>.<pid>-<token>.stereo-tmp<ext>``) are
removed by the next :meth:`OutputPlan.check` of the same folder once their process is gone. An ``OSError``
while writing (disk full, permissions changed) becomes one :class:`~stereo.errors.FormatError` naming the
output.

Example::

    from stereo.io import OutputPlan, write_disparity, DISPARITY_FORMATS

    plan = OutputPlan(overwrite=False, inputs=["im0.png", "im1.png"])
    disp = plan.add("disp.pfm", what="disparity", formats=DISPARITY_FORMATS)
    plan.check()                                  # every refusal happens here
    d = ...                                       # the long computation
    with plan.commit() as tmp:
        write_disparity(tmp[disp], d)             # writers get a temporary path with the same extension
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import signal
import stat
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Mapping

from ..errors import FormatError, InputError

__all__ = ["OutputPlan", "PlannedOutput", "temp_name", "remove_stale_temporaries"]

_SUFFIX = ".stereo-tmp"
_TMP_RE = re.compile(r"^\..+\.(?P<pid>\d+)-[A-Za-z0-9_-]+" + re.escape(_SUFFIX) + r"(\.[^./]*)?$")
# the naming of earlier versions (tempfile.mkstemp: ".NAME.<8 random>.tmp.EXT")
_OLD_TMP_RE = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp(\.[^./]*)?$")


def temp_name(target: str | os.PathLike) -> Path:
    """A fresh temporary path next to ``target``.

    Parameters
    ----------
    target : path
        The output file.

    Returns
    -------
    Path
        ``.<name>.<pid>-<token>.stereo-tmp<ext>`` in the target's folder, with the target's extension (so
        writers that choose the format by extension write the target's format).
    """
    p = Path(target)
    return p.with_name(f".{p.name}.{os.getpid()}-{secrets.token_hex(4)}{_SUFFIX}{p.suffix}")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def remove_stale_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporaries of our own naming in ``folder`` whose process no longer runs.

    Parameters
    ----------
    folder : path
        An output folder.

    Returns
    -------
    list of Path
        The files removed (also those of the earlier ``.NAME.<random>.tmp.EXT`` naming); errors are ignored.
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        name = e.name
        if not name.startswith("."):
            continue
        m = _TMP_RE.match(name)
        stale = (m is not None and not _pid_alive(int(m.group("pid")))) or (m is None and _OLD_TMP_RE.match(name))
        if not stale:
            continue
        try:
            if e.is_file(follow_symlinks=False):
                os.unlink(e.path)
                removed.append(Path(e.path))
        except OSError:
            pass
    return removed


def _identity(p: Path):
    """(resolved path, (dev, ino) or None) of a path that may not exist."""
    try:
        real = Path(os.path.realpath(p))
    except (OSError, ValueError):
        real = Path(os.path.abspath(p))
    try:
        st = os.stat(p)
        ino = (st.st_dev, st.st_ino)
    except (OSError, ValueError):
        ino = None
    return real, ino


@dataclass
class PlannedOutput:
    """One planned output: its target path, what it is (for messages) and the extensions allowed."""

    path: Path
    what: str
    formats: tuple[str, ...] | None
    required: bool = True


class OutputPlan:
    """All outputs of one run, checked before any work and written together at the end (see the module
    docstring for what is checked and how the files are written).

    Parameters
    ----------
    overwrite : bool
        Replace outputs that exist (default: refuse them in :meth:`check`).
    inputs : iterable of path-like
        Files (or folders) the run reads; no output may be one of them under any spelling or link.
    hint : str
        How a user allows overwriting, for the refusal message (the command line passes
        ``"pass --overwrite"``).

    Usage: :meth:`add` each output (and :meth:`add_folder` for folders created by the run), call
    :meth:`check` before the computation, then write every output inside ``with plan.commit() as tmp:``
    to ``tmp[path]``.
    """

    def __init__(self, *, overwrite: bool = False, inputs: Iterable[str | os.PathLike] = (),
                 hint: str = "pass overwrite=True"):
        self.overwrite = bool(overwrite)
        self.hint = hint
        self.outputs: list[PlannedOutput] = []
        self.folders: list[tuple[Path, str]] = []
        self.inputs: list[Path] = []
        self.add_input(*[i for i in inputs if i is not None])
        self._checked = False

    # ------------------------------------------------------------------------------------ planning

    def add_input(self, *paths: str | os.PathLike) -> None:
        """Declare more files the run reads (e.g. images named by a camera file).

        Parameters
        ----------
        *paths : path
            Input files or folders (None is skipped).
        """
        self.inputs.extend(Path(p) for p in paths if p is not None)
        self._checked = False

    def add(self, path: str | os.PathLike, *, what: str = "output",
            formats: Iterable[str] | None = None, required: bool = True) -> Path:
        """Plan an output file.

        Parameters
        ----------
        path : path
            The output file.
        what : str
            How messages name it (e.g. ``"--depth"``).
        formats : iterable of str, optional
            The extensions its writer produces, e.g. ``stereo.io.DISPARITY_FORMATS``; None = any.
        required : bool
            False for an output the run may leave out once it has computed (e.g. the pose file of a frame
            that turns out lost): checked like every output, placed only if its temporary was written.

        Returns
        -------
        Path
            ``path`` as a Path: the key of :meth:`commit`'s mapping.
        """
        p = Path(path)
        fm = None if formats is None else tuple(f.lower() for f in formats)
        self.outputs.append(PlannedOutput(p, what, fm, bool(required)))
        self._checked = False
        return p

    def add_folder(self, path: str | os.PathLike, *, what: str = "output folder") -> Path:
        """Plan a folder the run creates if missing (its outputs are :meth:`add`-ed separately).

        Parameters
        ----------
        path : path
            The folder; its parent must exist.
        what : str
            How messages name it.

        Returns
        -------
        Path
            ``path`` as a Path.
        """
        p = Path(path)
        self.folders.append((p, what))
        self._checked = False
        return p

    # ------------------------------------------------------------------------------------ checking

    def _pending_folders(self) -> set[Path]:
        return {_identity(p)[0] for p, _ in self.folders if not p.is_dir()}

    def _check_folder(self, folder: Path, what: str, target: Path, pending: set[Path], probed: dict) -> None:
        real = _identity(folder)[0]
        if real in pending and not folder.exists():
            return  # created by commit(); its own parent is checked below
        real = str(folder)  # probe each spelling: realpath hides a missing folder in "missing/.."
        if real in probed:
            if probed[real]:
                raise FormatError(probed[real].replace("{what}", what).replace("{target}", repr(str(target))))
            return
        msg = ""
        if not folder.exists():
            msg = f"{{what}} folder does not exist: {str(folder)!r} (for {{target}})"
        elif not folder.is_dir():
            msg = f"{{what}} folder {str(folder)!r} is not a folder (for {{target}})"
        else:
            try:
                fd, probe = tempfile.mkstemp(prefix=f".{os.getpid()}-probe{_SUFFIX}", dir=folder)
                os.close(fd)
                os.unlink(probe)
            except OSError as e:
                msg = f"{{what}} folder {str(folder)!r} is not writable ({e.strerror or e}; for {{target}})"
            else:
                remove_stale_temporaries(folder)
        probed[real] = msg
        if msg:
            raise FormatError(msg.replace("{what}", what).replace("{target}", repr(str(target))))

    def check(self) -> None:
        """Refuse, with one :class:`~stereo.errors.FormatError` or :class:`~stereo.errors.InputError`,
        any planned output that cannot be written (see the module docstring). Removes stale temporaries
        of our naming in the output folders."""
        pending = self._pending_folders()
        probed: dict = {}
        for folder, what in self.folders:
            if folder.exists() and not folder.is_dir():
                raise FormatError(f"{what} {str(folder)!r} is a file, expected a folder")
            if folder.is_dir():
                self._check_folder(folder, what, folder, set(), probed)
            else:
                parent = folder.parent if str(folder.parent) else Path(".")
                self._check_folder(parent, what, folder, set(), probed)
        ins = []
        for i in self.inputs:
            ins.append((i, *_identity(i)))
        seen: list[tuple[PlannedOutput, Path, object]] = []
        for o in self.outputs:
            p = o.path
            real, ino = _identity(p)
            for src, sreal, sino in ins:
                if real == sreal or (ino is not None and ino == sino):
                    raise FormatError(f"{o.what} {str(p)!r} is the input {str(src)!r}; choose another output name")
            if o.formats is not None and p.suffix.lower() not in o.formats:
                ext = p.suffix or "(no extension)"
                raise InputError(f"{o.what} {str(p)!r}: cannot write {ext} files; valid extensions: "
                                 f"{', '.join(o.formats)}")
            if not p.name or p.name in (".", ".."):
                raise FormatError(f"{o.what} {str(p)!r} is not a file name")
            for other, oreal, oino in seen:
                if real == oreal or (ino is not None and ino == oino):
                    raise FormatError(f"{o.what} {str(p)!r} and {other.what} {str(other.path)!r} are the same file; "
                                      f"give them different names")
            seen.append((o, real, ino))
            try:
                st = os.stat(p)
            except FileNotFoundError:
                st = None
                if os.path.lexists(p) and not self.overwrite:  # a symbolic link to a missing file
                    raise FormatError(f"{o.what} {str(p)!r} already exists (a symbolic link to a missing file); "
                                      f"{self.hint} to replace it") from None
            except OSError as e:
                raise FormatError(f"{o.what} {str(p)!r} cannot be checked: {e.strerror or e}") from None
            if st is not None:
                if stat.S_ISDIR(st.st_mode):
                    raise FormatError(f"{o.what} {str(p)!r} is a folder, expected a file name")
                if not stat.S_ISREG(st.st_mode):
                    raise FormatError(f"{o.what} {str(p)!r} exists and is not a regular file; refusing to replace it")
                if not self.overwrite:
                    raise FormatError(f"{o.what} {str(p)!r} already exists; {self.hint} to replace it")
            parent = p.parent if str(p.parent) else Path(".")
            self._check_folder(parent, o.what, p, pending, probed)
        self._checked = True

    # ------------------------------------------------------------------------------------- writing

    @contextlib.contextmanager
    def commit(self) -> Iterator[Mapping[Path, Path]]:
        """Context manager: temporaries for every planned output, renamed onto their targets at the end.

        If the body raises, or a target appeared meanwhile (without ``overwrite``), no target is created or
        replaced and the temporaries are removed; an ``OSError`` becomes a
        :class:`~stereo.errors.FormatError`. Calls :meth:`check` first if it has not run.

        Yields
        ------
        dict Path -> Path
            ``{target: temporary}``, keyed by the paths :meth:`add` returned; write each output to its
            temporary inside the ``with`` block.
        """
        if not self._checked:
            self.check()
        created: list[Path] = []
        temps: dict[Path, Path] = {}
        try:
            for folder, what in self.folders:
                if not folder.is_dir():
                    try:
                        folder.mkdir()
                    except OSError as e:
                        raise FormatError(f"cannot create {what} {str(folder)!r}: {e.strerror or e}") from None
                    created.append(folder)
            for o in self.outputs:
                temps[o.path] = temp_name(o.path)
            yield temps
            missing = [o for o in self.outputs if o.required and not temps[o.path].exists()]
            if missing:
                raise RuntimeError(f"{missing[0].what} {str(missing[0].path)!r} was planned but not written")
            self._rename_all(temps)
        except OSError as e:
            if isinstance(e, FormatError):
                raise
            raise FormatError(self._os_message(e, temps)) from None
        finally:
            for t in temps.values():
                with contextlib.suppress(OSError):
                    os.unlink(t)
            for folder in reversed(created):
                with contextlib.suppress(OSError):
                    folder.rmdir()  # only if it stayed empty

    def _os_message(self, e: OSError, temps: Mapping[Path, Path]) -> str:
        fname = str(e.filename) if e.filename else ""
        for o in self.outputs:
            if fname and (fname == str(temps.get(o.path)) or fname == str(o.path)
                          or os.path.basename(fname).startswith(f".{o.path.name}.")):
                return f"cannot write {o.what} {str(o.path)!r}: {e.strerror or e}"
        return f"cannot write the outputs: {e.strerror or e}{f' ({fname})' if fname else ''}"

    def _rename_all(self, temps: Mapping[Path, Path]) -> None:
        masked = threading.current_thread() is threading.main_thread() and hasattr(signal, "pthread_sigmask")
        sigs = {s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP")) if s is not None}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs) if masked else None
        placed: list[Path] = []
        try:
            for o in self.outputs:
                tmp, target = temps[o.path], o.path
                if not o.required and not os.path.lexists(tmp):
                    continue  # left out by the run
                if self.overwrite:
                    os.replace(tmp, target)
                    continue
                try:
                    os.link(tmp, target)  # exclusive: fails if the target appeared meanwhile
                except FileExistsError:
                    raise FormatError(f"{o.what} {str(target)!r} appeared while this run was computing (another "
                                      f"run?); nothing was written") from None
                except OSError as e:
                    if e.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV, errno.EMLINK,
                                       errno.ENOSYS):
                        raise
                    if os.path.lexists(target):  # no hard links here: check, then rename
                        raise FormatError(f"{o.what} {str(target)!r} appeared while this run was computing "
                                          f"(another run?); nothing was written") from None
                    os.replace(tmp, target)
                else:
                    os.unlink(tmp)
                placed.append(target)
        except BaseException:
            for t in placed:  # without overwrite nothing existed: undo the partial set
                with contextlib.suppress(OSError):
                    os.unlink(t)
            raise
        finally:
            if old is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)
