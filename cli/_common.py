"""Options and helpers shared by the subcommands."""

from __future__ import annotations

import functools
import sys

import click


class FiniteRange(click.FloatRange):
    """``click.FloatRange`` that also refuses NaN and infinity (a range check alone lets NaN through)."""

    name = "float"

    def _describe_range(self) -> str:
        # unbounded: nothing to show in --help (click would print "x<=None")
        return "" if self.min is None and self.max is None else super()._describe_range()

    def convert(self, value, param, ctx):
        import math

        v = super().convert(value, param, ctx)
        if v is not None and not math.isfinite(v):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return v


#: any finite float (``type=FINITE`` instead of ``type=float``)
FINITE = FiniteRange()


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


def warn_lost_frames(names, status, into: str) -> None:
    """One :func:`warn` line for the frames that tracking lost (``status`` entries starting ``"lost"``);
    unreadable frames are left to the caller's error."""
    lost = [(nm, s) for nm, s in zip(names, status) if s.startswith("lost") and not s.startswith("lost: unreadable")]
    if lost:
        nm, s = lost[0]
        warn(f"{len(lost)} of {len(status)} frames lost, left out of the {into} (first: {nm}: {s[len('lost: '):]}); "
             "check the frames, --depth-scale and --voxel-size")


def bbox_option(help: str):
    """``--bbox X0 Y0 Z0 X1 Y1 Z1``: a scene box, given to the library as ``((x0, y0, z0), (x1, y1, z1))``."""
    return click.option("--bbox", nargs=6, type=FINITE, default=None, metavar="X0 Y0 Z0 X1 Y1 Z1", help=help,
                        callback=lambda ctx, p, v: (tuple(v[:3]), tuple(v[3:])) if v else None)


def _option_names(msg: str) -> str:
    """A library message that starts with a keyword's check (``min_disp must be at least 0``) named by the
    running command's option instead (``--min-disp must be at least 0``)."""
    ctx = click.get_current_context(silent=True)
    head = msg.split(" ", 1)[0]
    if ctx is None or not msg.startswith(f"{head} must "):
        return msg
    for p in ctx.command.params:
        longs = [o for o in getattr(p, "opts", ()) if o.startswith("--")]
        if isinstance(p, click.Option) and p.name == head and longs:
            return longs[0] + msg[len(head):]
    return msg


def handle_errors(f):
    """Turn library errors into a one-line message and exit code 1 (no traceback for user mistakes);
    an ``OSError`` (a file system refusing a read or a write) is one line too."""

    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        from stereo.errors import StereoError

        _terminate_as_interrupt()
        _announce_first_compile(not kwargs.get("quiet"))
        try:
            return f(*args, **kwargs)
        except StereoError as e:
            raise click.ClickException(_option_names(str(e).splitlines()[0]) if str(e) else type(e).__name__) from None
        except OSError as e:
            where = f": {e.filename!r}" if getattr(e, "filename", None) else ""
            raise click.ClickException(f"{e.strerror or e}{where}") from None
        except RecursionError:
            raise click.ClickException("input nested too deeply") from None
        except MemoryError as e:  # numpy says how much it asked for
            detail = str(e).splitlines()[0] if str(e) else ""
            detail = f" ({detail.split(' for an array')[0]})" if detail else ""
            raise click.ClickException(f"out of memory{detail}; use smaller images or settings that need less "
                                       "(e.g. the disparity range, the voxel size)") from None
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)

    return wrapper


_compile_notice = {"on": False}


def _say_compiling() -> None:
    if _compile_notice["on"]:
        clear = "\r\033[K" if sys.stderr.isatty() else ""  # over a progress bar being drawn
        click.echo(f"{clear}stereo: compiling the numba kernels this command needs, once (some seconds; later runs "
                   "load them from the cache)", err=True)


def _announce_first_compile(on: bool) -> None:
    """One line on stderr when this run compiles kernels (the first run after installing or upgrading), so
    that a first run that takes seconds longer does not look hung; ``--quiet`` silences it like the other
    summary lines. At most one line per process."""
    from stereo._config import on_first_compile

    _compile_notice["on"] = on
    on_first_compile(_say_compiling)


# compiles kernels of `match` with the settings given as JSON in argv[1], run by background_compile in a second
# process: first (when asked) the cost kernels (stereo.pipelines.match.warm_up), then the refinement kernels on
# a small synthetic map (NaN holes, a speckle); prints the name of each stage when its kernels are cached
_WARMUP = """
import json, sys
from stereo.pipelines.match import refine_disparity, warm_map, warm_up
cfg = json.loads(sys.argv[1])
if cfg["cost"] is not None:
    warm_up(stage="cost", **cfg["cost"])
    print("cost", flush=True)
refine_disparity(warm_map(), **cfg["refine"])
print("refine", flush=True)
"""


class background_compile:
    """Context manager around a ``match`` that spreads a first run's compiling over two processes (two cores).

    When this run finds the numba cache cold (its first cache miss, i.e. a first run), a second process
    compiles the refinement kernels, and the refine stage waits for it, then loads them from the cache.
    With ``ndisp`` and ``channels`` known before matching (``stereo demo``), ``__enter__`` first compiles
    the optimiser's kernels here (:func:`stereo.pipelines.match.warm_up` on random data: the longest
    compile, started at once) and then the hole filling's, and a cache miss there starts the second process
    with the cost kernels first: the cost stage then waits for those, and the refine stage for the rest.
    (The second process had the longer share; with the hole filling here the cold ``stereo demo`` took a
    median 6.35-6.80 s against 7.21-7.27 s, interleaved runs of ``bench/bench_match.py --part startup``.)
    Without them, this process compiles the cost and optimiser kernels as the match reaches them.

    ``options`` are the ``stereo.match`` keywords the command passes (``preset`` and overrides); the
    refine settings are taken from them. ``progress`` is the command's progress callback (or None);
    ``__enter__`` returns the one to give ``stereo.match``. The second process is stopped on exit if it is
    still running."""

    #: seconds a stage waits for the second process before compiling by itself
    WAIT = 120.0

    def __init__(self, options: dict, progress, *, ndisp: int | None = None, channels: int | None = None):
        from stereo.pipelines.match import PRESETS

        o = dict(PRESETS.get(str(options.get("preset", "default")).lower(), PRESETS["default"]))
        o.update({k: v for k, v in options.items() if v is not None})
        self.enabled = o.get("optimizer") in ("sgm", "wta", "dp")  # the methods refined by refine_disparity
        self.settings = dict(speckle_size=int(o.get("speckle_size") or 0),
                             speckle_range=float(o.get("speckle_range", 2.0)),
                             median=int(o.get("median") or 0), fill=bool(o.get("fill")))
        self.warm = None if ndisp is None or channels is None else dict(
            options={k: v for k, v in options.items() if v is not None}, ndisp=int(ndisp), channels=int(channels))
        self.inner = progress
        self.proc = None
        self.cost_ahead = False  # whether the second process compiles the cost kernels
        self.done: set = set()  # the stages the second process has compiled (None: it has ended)
        self._warming = False
        import threading

        self._cv = threading.Condition()

    def _start(self):
        import json
        import os
        import subprocess

        import stereo

        root = os.path.dirname(os.path.dirname(os.path.abspath(stereo.__file__)))
        env = dict(os.environ)  # NUMBA_CACHE_DIR as settled by stereo._config
        env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
        self.cost_ahead = self._warming  # missed in the warm-up: the cost stage has not started
        # with the cost kernels ahead, the hole filling is compiled here after the warm-up (__enter__)
        refine = dict(self.settings, fill=False) if self.cost_ahead else self.settings
        cfg = dict(refine=refine, cost=self.warm if self.cost_ahead else None)
        try:
            self.proc = subprocess.Popen([sys.executable, "-c", _WARMUP, json.dumps(cfg)], env=env,
                                         stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                         stderr=subprocess.DEVNULL, text=True)
        except OSError:  # no second process: this one compiles everything, as without it
            self.proc = None
            return
        import threading

        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        """The second process's stage names as it prints them (None once it has ended)."""
        with self.proc.stdout:
            for line in self.proc.stdout:
                with self._cv:
                    self.done.add(line.strip())
                    self._cv.notify_all()
        self.proc.wait()
        with self._cv:
            self.done.add(None)
            self._cv.notify_all()

    def _wait_for(self, stage) -> None:
        """Until the second process reports ``stage`` (None: until it ends) or ends, at most :attr:`WAIT`
        seconds (then this stage compiles here, and the cache keeps whichever finishes)."""
        if self.proc is not None:
            with self._cv:
                self._cv.wait_for(lambda: stage in self.done or None in self.done, timeout=self.WAIT)

    def progress(self, done, total, label):
        if label == "refine":  # the last stage of the second process (its kernels are cached when it says so)
            self._wait_for("refine")
        elif label == "cost" and self.cost_ahead:
            self._wait_for("cost")
        if self.inner is not None:
            self.inner(done, total, label)

    def __enter__(self):
        if not self.enabled:
            return self.inner
        from stereo._config import on_first_compile

        on_first_compile(self._start)
        if self.warm is not None:
            from stereo.pipelines.match import warm_up

            self._warming = True
            try:
                warm_up(self.warm["options"], ndisp=self.warm["ndisp"], channels=self.warm["channels"])
            finally:
                self._warming = False
            if self.cost_ahead and self.settings["fill"]:
                from stereo.pipelines.match import warm_map
                from stereo.refine import fill_holes

                fill_holes(warm_map(), mode="background")
        return self.progress

    def __exit__(self, *exc):
        if self.enabled:
            from stereo._config import forget_first_compile

            forget_first_compile(self._start)
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.terminate()
            self.proc.wait()
        return False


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


def _check_scheduler(ctx, param, value):
    from stereo.errors import InputError
    from stereo.pipelines.schedule import check_scheduler

    try:
        return check_scheduler(value)
    except InputError as e:
        raise click.BadParameter(str(e).replace("scheduler must be", "expected"), ctx=ctx, param=param) from None


def refuse_options(names, where: str) -> None:
    """Refuse, as a usage error, the options among ``names`` (parameter names) that were given on the command
    line although they do not apply here (``where`` says why, e.g. "to --dataset, not to PRED GT")."""
    ctx = click.get_current_context()
    given = [p.opts[0] for p in ctx.command.params if p.name in names
             and ctx.get_parameter_source(p.name) == click.core.ParameterSource.COMMANDLINE]
    if given:
        raise click.UsageError(f"{', '.join(given)} appl{'y' if len(given) > 1 else 'ies'} {where}")


def checked_by(parse, *args):
    """A click callback that checks an option's text with ``parse(value, *args)`` (a library parser) and passes
    the text on unchanged: a value the parser refuses is a usage error (exit 2), like the values click checks
    itself."""
    def callback(ctx, param, value):
        from stereo.errors import StereoError

        if value is not None:
            try:
                parse(value, *args)
            except StereoError as e:
                raise click.BadParameter(str(e).splitlines()[0], ctx=ctx, param=param) from None
        return value
    return callback


def scheduler_option(what: str):
    """``--scheduler threads|processes|tcp://host:8786``: where the independent tasks (``what``) run."""
    def deco(f):
        return click.option("--scheduler", default="threads", show_default=True, callback=_check_scheduler,
                            metavar="threads|processes|tcp://host:8786",
                            help=f"Where the {what} run: threads (here, no Dask), processes (a local Dask cluster "
                                 f"for this command) or the address of a running Dask scheduler. Same results "
                                 f'either way. Dask is the optional extra: pip install ".[dask]".')(f)
    return deco


def info(msg: str, quiet: bool) -> None:
    """A summary line on stderr unless quiet."""
    if not quiet:
        click.echo(msg, err=True)


class progress_bar:
    """Context manager giving the ``progress(done, total, label)`` callback every pipeline takes, drawn as
    a click progress bar on stderr when stderr is a terminal and not ``quiet``; None otherwise (the
    pipelines then skip reporting)."""

    def __init__(self, quiet: bool, label: str):
        self.quiet = quiet
        self.label = label
        self.bar = None

    def __enter__(self):
        if self.quiet or not sys.stderr.isatty():
            return None
        return self.update

    def update(self, done: int, total: int, label: str) -> None:
        if self.bar is None or self.bar.length != max(1, total):
            self._close(None)
            self.bar = click.progressbar(length=max(1, total), label=self.label, file=sys.stderr,
                                         item_show_func=lambda s: s)
            self.bar.__enter__()
        self.bar.update(max(0, done - self.bar.pos), label)

    def _close(self, exc):
        if self.bar is not None:
            self.bar.__exit__(*(exc or (None, None, None)))
            self.bar = None

    def __exit__(self, *exc):
        self._close(exc)
        return False
