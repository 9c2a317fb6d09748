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


def max_pixels_option(f):
    """``--max-pixels N``: the largest image (width x height) the readers decode (checked from the file
    header before decoding); sets :func:`stereo.io.set_max_pixels` for the run."""

    def set_limit(ctx, param, value):
        from stereo.io import set_max_pixels

        set_max_pixels(value)  # None: the default (every run starts from it)
        return value

    from stereo._config import DEFAULT_MAX_PIXELS

    return click.option("--max-pixels", type=click.IntRange(min=1), default=None, expose_value=False,
                        callback=set_limit, is_eager=True,
                        help=f"Refuse images larger than this many pixels before decoding them "
                             f"(default {DEFAULT_MAX_PIXELS}).")(f)


def output_plan(overwrite: bool, inputs=()):
    """A :class:`stereo.io.OutputPlan` whose messages speak command-line options."""
    from stereo.io import OutputPlan

    return OutputPlan(overwrite=overwrite, inputs=inputs, hint="pass --overwrite")


def warn(msg: str) -> None:
    """A one-line warning on stderr (shown even with --quiet: the result is degenerate)."""
    click.echo(f"warning: {msg}", err=True)


def handle_errors(f):
    """Turn library errors into a one-line message and exit code 1 (no traceback for user mistakes);
    an ``OSError`` (a file system refusing a read or a write) is one line too."""

    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        from stereo.errors import StereoError

        _terminate_as_interrupt()
        try:
            return f(*args, **kwargs)
        except StereoError as e:
            raise click.ClickException(str(e).splitlines()[0] if str(e) else type(e).__name__) from None
        except OSError as e:
            where = f": {e.filename!r}" if getattr(e, "filename", None) else ""
            raise click.ClickException(f"{e.strerror or e}{where}") from None
        except RecursionError:
            raise click.ClickException("input nested too deeply") from None
        except MemoryError:
            raise click.ClickException("out of memory; reduce the image size or the disparity range") from None
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)

    return wrapper


def _terminate_as_interrupt() -> None:
    """SIGTERM (kill, a service manager stopping us) unwinds like Ctrl-C, so temporaries are removed and no
    output is left half-written; during the final renames it is held back (stereo.io.OutputPlan)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):  # not available here
        pass


def progress(iterable, *, label: str, quiet: bool, length: int | None = None):
    """A click progress bar on stderr when stderr is a terminal and not quiet; else the bare iterable."""
    if quiet or not sys.stderr.isatty():
        return _NullBar(iterable)
    return click.progressbar(iterable, label=label, length=length, file=sys.stderr)


class _NullBar:
    def __init__(self, iterable):
        self.iterable = iterable

    def __enter__(self):
        return self.iterable

    def __exit__(self, *exc):
        return False

    def update(self, n):
        pass


def info(msg: str, quiet: bool) -> None:
    """A summary line on stderr unless quiet."""
    if not quiet:
        click.echo(msg, err=True)


class stage_bar:
    """Context manager giving a ``progress(stage_name)`` callback for :func:`stereo.match`-like pipelines:
    a progress bar over the stages on a terminal, nothing otherwise."""

    STAGES = ("cost", "optimize", "refine")

    def __init__(self, quiet: bool, stages=STAGES, label: str = "matching"):
        self.quiet = quiet
        self.stages = list(stages)
        self.label = label
        self.bar = None
        self.done = 0
        self.current = None

    def __enter__(self):
        if self.quiet or not sys.stderr.isatty():
            return None
        self.bar = click.progressbar(length=len(self.stages), label=self.label, file=sys.stderr,
                                     item_show_func=lambda s: s)
        self.bar.__enter__()

        def on_stage(name):
            if self.current and name.split()[0] == self.current:  # "cost 40%": progress within the stage
                self.bar.update(0, name)
                return
            self.current = name.split()[0] if name else name
            if self.done:
                self.bar.update(1, name)
            else:
                self.bar.update(0, name)
            self.done += 1

        return on_stage

    def __exit__(self, *exc):
        if self.bar is not None:
            if exc[0] is None:
                self.bar.update(len(self.stages) - self.bar.pos)
            self.bar.__exit__(*exc)
        return False
