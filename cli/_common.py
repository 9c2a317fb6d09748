"""Options and helpers shared by the subcommands."""

from __future__ import annotations

import functools
import sys

import click


def overwrite_option(f):
    return click.option("--overwrite", is_flag=True, default=False,
                        help="Replace output files that already exist (default: refuse).")(f)


def quiet_option(f):
    return click.option("--quiet", "-q", is_flag=True, default=False,
                        help="No progress bar and no summary lines on stderr.")(f)


def handle_errors(f):
    """Turn library errors into a one-line message and exit code 1 (no traceback for user mistakes)."""

    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        from stereo.errors import StereoError

        try:
            return f(*args, **kwargs)
        except StereoError as e:
            raise click.ClickException(str(e).splitlines()[0] if str(e) else type(e).__name__) from None
        except MemoryError:
            raise click.ClickException("out of memory; reduce the image size or the disparity range") from None
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)

    return wrapper


def _check_scheduler(ctx, param, value):
    from stereo.errors import InputError
    from stereo.pipelines.schedule import check_scheduler

    try:
        return check_scheduler(value)
    except InputError as e:
        raise click.BadParameter(str(e).replace("scheduler must be", "expected"), ctx=ctx, param=param) from None


def scheduler_option(what: str):
    """``--scheduler threads|processes|tcp://host:8786``: where the independent tasks (``what``) run."""
    def deco(f):
        return click.option("--scheduler", default="threads", show_default=True, callback=_check_scheduler,
                            metavar="threads|processes|tcp://host:8786",
                            help=f"Where the {what} run: threads (here, no Dask), processes (a local Dask cluster "
                                 f"for this command) or the address of a running Dask scheduler. Same results "
                                 f'either way. Dask is the optional extra: pip install ".[dask]".')(f)
    return deco


def show_progress(quiet: bool) -> bool:
    """Whether progress bars are drawn: stderr is a terminal and not ``--quiet``."""
    return not quiet and sys.stderr.isatty()


class ProgressBar:
    """The one progress display of the commands: a click progress bar on stderr (with an ETA) fed by a
    pipeline's ``progress(done, total, label)`` callback; nothing when quiet or stderr is not a terminal.

    Use as a context manager; the object itself is the callback::

        with ProgressBar(quiet, "matching") as bar:
            stereo.match(left, right, progress=bar)
    """

    def __init__(self, quiet: bool, label: str):
        self.enabled = show_progress(quiet)
        self.label = label
        self.bar = None
        self.done = 0

    def __enter__(self) -> "ProgressBar":
        return self

    def __call__(self, done: int, total: int, label: str = "") -> None:
        if not self.enabled:
            return
        if self.bar is None or self.bar.length != total:
            self._close()
            self.bar = click.progressbar(length=max(1, int(total)), label=self.label, file=sys.stderr,
                                         item_show_func=lambda s: s, show_eta=True)
            self.bar.__enter__()
            self.done = 0
        step = int(done) - self.done
        self.done = int(done)
        self.bar.update(max(0, step), f"{label} {done}/{total}" if label else None)

    def advance(self, n: int, total: int, label: str = "") -> None:
        """Move on by ``n`` units out of ``total`` (for pipelines that report increments)."""
        self(self.done + int(n), total, label)

    def _close(self):
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None

    def __exit__(self, *exc):
        self._close()
        return False


def info(msg: str, quiet: bool) -> None:
    """A summary line on stderr unless quiet."""
    if not quiet:
        click.echo(msg, err=True)
