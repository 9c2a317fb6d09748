"""Evaluate matchers over the scenes of one or more datasets: one row per scene x method x region.

A *method* is any callable ``f(left, right, *, ndisp, min_disp) -> disparity`` (a float (H, W) array with
NaN = invalid, or an object with a ``.disparity`` such array, e.g. a ``MatchResult``). The evaluate layer
does not know the matchers; :func:`stereo.pipelines.baselines.get_method` turns names (``default``,
``opencv-sgbm`` ...) into such callables::

    from stereo.evaluate import evaluate_dataset
    from stereo.pipelines.baselines import get_method
    rows = evaluate_dataset("../shared/data/middlebury_v2eval",
                            {"default": get_method("default", fill=True),
                             "opencv-sgbm": get_method("opencv-sgbm", fill=True)})

Each row is a dict: ``dataset`` (the scene's kind), ``scene``, ``method``, ``region``, ``metric`` (the
benchmark's headline metric: v2 / 2001-2006 ``bad-1``, MiddEval3 ``bad-2``, KITTI ``D1``), ``value`` (that
metric in this region), ``time_s`` (the method's wall time on the scene, seconds), every metric of
:func:`stereo.evaluate.metrics.evaluate_disparity` and ``error`` ("" when fine). A scene that cannot be read,
or a method that fails on it, gives rows with ``region = ""``, NaN values and the message in ``error``; the
other scenes and methods are still evaluated.
"""

from __future__ import annotations

import contextlib
import fnmatch
import os
import re
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ..errors import FormatError, InputError, StereoError
from .datasets import Scene, find_scenes
from .metrics import DEFAULT_THRESHOLDS, QUANTILES, bad_key, evaluate_regions

Method = Callable[..., Any]


def method_table(methods: Mapping[str, Method] | Sequence[Method]) -> dict[str, Method]:
    """Normalise ``methods`` to a name -> callable dict.

    Parameters
    ----------
    methods : mapping name -> callable, or sequence of callables
        Each ``f(left, right, *, ndisp, min_disp)`` returns a disparity map (or an object with a
        ``.disparity``); a sequence is named by the callables' ``__name__``.

    Returns
    -------
    dict name -> callable
        In the given order.

    Raises
    ------
    InputError
        For an empty table, a non-callable entry or an unusable ``methods``.
    """
    if isinstance(methods, Mapping):
        table = {str(k): v for k, v in methods.items()}
    else:
        try:
            table = {getattr(m, "__name__", f"method{i}"): m for i, m in enumerate(methods)}
        except TypeError:
            raise InputError(f"methods must be a dict name -> callable or a list of callables, got {methods!r}") from None
    if not table:
        raise InputError("methods must name at least one matcher, got none")
    for k, v in table.items():
        if not callable(v):
            raise InputError(f"method {k!r} must be callable(left, right, *, ndisp, min_disp), got {type(v).__name__}")
    return table


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+=,-]", "_", name) or "_"


def output_paths(scene: Scene, method: str, out: str | os.PathLike) -> dict[str, Path]:
    """Where a scene x method run writes.

    Parameters
    ----------
    scene : Scene
        The scene (its name gives the sub-folders, unsafe characters replaced by ``_``).
    method : str
        The method's name.
    out : str or os.PathLike
        The output folder.

    Returns
    -------
    dict
        ``disparity`` -> ``<out>/<scene name>/<method>.pfm``, ``error_map`` -> ``<method>-error.png``.
    """
    d = Path(out).joinpath(*[_safe(p) for p in scene.name.split("/")])
    m = _safe(method)
    return {"disparity": d / f"{m}.pfm", "error_map": d / f"{m}-error.png"}


TABLE_FILES = ("results.csv", "results.json", "results.md")


def check_outputs(scenes: Iterable[Scene], methods: Iterable[str], out: str | os.PathLike, *,
                  overwrite: bool = False) -> None:
    """Refuse up front (before any matching) outputs that exist without ``overwrite``.

    Parameters
    ----------
    scenes : iterable of Scene
        The scenes to be evaluated.
    methods : iterable of str
        The method names.
    out : str or os.PathLike
        The output folder (created later if missing; its parent must exist).
    overwrite : bool, default False
        Allow replacing existing outputs.

    Raises
    ------
    FormatError
        When ``out`` is a file, its parent is missing, or a planned output exists without ``overwrite``.
    """
    o = Path(out)
    if o.exists() and not o.is_dir():
        raise FormatError(f"output folder {str(o)!r} is a file")
    if not o.parent.is_dir() and not o.is_dir():
        raise FormatError(f"the parent folder of the output folder {str(o)!r} does not exist")
    if overwrite or not o.is_dir():
        return
    planned = [o / f for f in TABLE_FILES]
    for s in scenes:
        for m in methods:
            planned.extend(output_paths(s, m, o).values())
    existing = [p for p in planned if os.path.lexists(p)]  # a symbolic link counts, even a dangling one
    if existing:
        raise FormatError(f"output {str(existing[0])!r} already exists ({len(existing)} planned outputs exist); "
                          f"pass overwrite=True (--overwrite) to replace them")


def write_results(rows: Sequence[dict], out: str | os.PathLike, *, overwrite: bool = False,
                  created: bool = False) -> list[Path]:
    """The tables of a dataset run (:func:`stereo.evaluate.tables.write_tables`), written only when at least
    one scene x method was evaluated: when every row is an error, nothing is written, and ``out`` is removed
    again if this run created it (nothing else was written there).

    Parameters
    ----------
    rows : sequence of dict
        The rows of the run.
    out : str or os.PathLike
        The output folder (it exists).
    overwrite : bool, default False
        Replace existing tables.
    created : bool, default False
        Whether this run created ``out``.

    Returns
    -------
    list of pathlib.Path
        The tables written (none when no scene could be evaluated).
    """
    if all(r.get("error") for r in rows):
        if created:
            with contextlib.suppress(OSError):
                Path(out).rmdir()  # only if it stayed empty
        return []
    from .tables import write_tables

    return write_tables(rows, out, overwrite=overwrite)


def _metric_keys(thresholds) -> list[str]:
    return ["n", *[bad_key(t) for t in thresholds], "avg", "rms", *QUANTILES, "invalid", "D1"]


def _error_rows(scene_name, kind, metric, methods, msg, thresholds, time_s=float("nan")):
    rows = []
    for m in methods:
        row = {"dataset": kind, "scene": scene_name, "method": m, "region": "", "metric": metric,
               "value": float("nan"), "time_s": time_s}
        row.update({k: (0 if k == "n" else float("nan")) for k in _metric_keys(thresholds)})
        row["error"] = msg
        rows.append(row)
    return rows


def _message(e: BaseException) -> str:
    if isinstance(e, StereoError):
        return str(e).splitlines()[0] if str(e) else type(e).__name__
    return f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}".rstrip(": ")


def evaluate_scene(scene: Scene, methods: Mapping[str, Method] | Sequence[Method], *,
                   thresholds: Iterable[float] = DEFAULT_THRESHOLDS, out: str | os.PathLike | None = None,
                   overwrite: bool = False) -> list[dict]:
    """Run every method on one scene and evaluate it in every region of the scene (see module docstring).

    Parameters
    ----------
    scene : Scene
        The scene.
    methods : mapping name -> callable, or sequence of callables
        Each ``f(left, right, *, ndisp, min_disp)`` returns a disparity map (or an object with a
        ``.disparity``); a sequence is named by the callables' ``__name__``.
    thresholds : iterable of float, default DEFAULT_THRESHOLDS
        Bad-pixel thresholds in pixels.
    out : str or os.PathLike, optional
        Write each disparity (PFM) and a colourised error map (PNG, at the benchmark's threshold, dimmed
        outside ``nonocc``) under this folder (sub-folders created as needed).
    overwrite : bool, default False
        Replace existing outputs.

    Returns
    -------
    list of dict
        One row per method x region; a scene that cannot be read or a method that fails gives rows with
        ``region = ""``, NaN values and the message in ``error`` (no exception).
    """
    table = method_table(methods)
    ts = tuple(float(t) for t in thresholds)
    kind = scene.kind
    metric = scene.metric
    try:
        scene.load()
        left, right, gt, masks = scene.left, scene.right, scene.gt, scene.masks
        ndisp, min_disp = scene.ndisp, scene.min_disp
    except (StereoError, OSError, ValueError) as e:
        return _error_rows(scene.name, kind, metric, table, f"cannot read scene: {_message(e)}", ts)
    thr = {"bad-0.5": 0.5, "bad-1": 1.0, "bad-2": 2.0, "bad-4": 4.0, "D1": 3.0}.get(metric, 1.0)
    rows: list[dict] = []
    for name, fn in table.items():
        t0 = time.perf_counter()
        try:
            res = fn(left, right, ndisp=ndisp, min_disp=min_disp)
            elapsed = time.perf_counter() - t0
            disp = np.asarray(getattr(res, "disparity", res))
            if disp.shape != gt.shape:
                raise InputError(f"method {name!r} returned a disparity map of shape {disp.shape}, expected {gt.shape}")
            per_region = evaluate_regions(disp, gt, masks, thresholds=ts)
        except Exception as e:  # noqa: BLE001 - one failing method must not stop the run; reported in the row
            rows.extend(_error_rows(scene.name, kind, metric, [name], f"{name} failed: {_message(e)}", ts,
                                    time.perf_counter() - t0))
            continue
        for region, m in per_region.items():
            row = {"dataset": kind, "scene": scene.name, "method": name, "region": region, "metric": metric,
                   "value": m[metric], "time_s": elapsed}
            row.update(m)
            row["error"] = ""
            rows.append(row)
        if out is not None:
            from ..io.disparity import write_disparity
            from .errormap import write_error_map

            paths = output_paths(scene, name, out)
            paths["disparity"].parent.mkdir(parents=True, exist_ok=True)
            write_disparity(paths["disparity"], disp, overwrite=overwrite)
            write_error_map(paths["error_map"], disp, gt, mask=masks.get("nonocc"), threshold=thr,
                            overwrite=overwrite)
    return rows


def select_scenes(scenes: Sequence[Scene], patterns: Iterable[str] | None) -> list[Scene]:
    """Scenes whose name (or kind) matches any of the shell ``patterns``.

    Parameters
    ----------
    scenes : sequence of Scene
        Candidates.
    patterns : iterable of str or None
        Shell patterns (``fnmatch``; names also matched case-insensitively); None or empty keeps all.

    Returns
    -------
    list of Scene
        The matching scenes, in the given order.

    Raises
    ------
    InputError
        When no scene matches (the message lists some names).
    """
    pats = [p for p in (patterns or []) if p]
    if not pats:
        return list(scenes)
    keep = [s for s in scenes if any(fnmatch.fnmatch(s.name, p) or fnmatch.fnmatch(s.name.lower(), p.lower())
                                     or fnmatch.fnmatch(s.kind, p) for p in pats)]
    if not keep:
        raise InputError(f"no scene matches {', '.join(pats)!s}; scenes found: "
                         f"{', '.join(s.name for s in scenes[:8])}{' ...' if len(scenes) > 8 else ''}")
    return keep


def evaluate_dataset(root: str | os.PathLike | Sequence[Scene], methods: Mapping[str, Method] | Sequence[Method],
                     *, thresholds: Iterable[float] = DEFAULT_THRESHOLDS, scenes: Iterable[str] | None = None,
                     out: str | os.PathLike | None = None, overwrite: bool = False,
                     callback: Callable[[Scene, list[dict]], None] | None = None,
                     progress: Callable[[int, int, str], None] | None = None) -> list[dict]:
    """Evaluate ``methods`` on every scene under ``root`` (a folder, or a list of :class:`Scene`).

    Parameters
    ----------
    root : path or sequence of Scene
        A dataset folder (:func:`find_scenes`) or the scenes themselves.
    methods : mapping name -> method, or sequence of methods
        Each method maps ``(left, right, ndisp)`` to a disparity map (see :func:`method_table`).
    thresholds : iterable of float
        The bad-pixel thresholds of the metrics.
    scenes : iterable of str, optional
        Shell patterns selecting scenes by name or kind (e.g. ``"middlebury_v2eval/*"``, ``"kitti-*"``).
    out : path, optional
        Folder for the disparities, error maps and ``results.csv/json/md`` (refused up front if any exists,
        unless ``overwrite``); nothing is written there when no scene could be evaluated
        (:func:`write_results`).
    overwrite : bool, default False
        Replace existing outputs under ``out``.
    callback : callable, optional
        ``callback(scene, rows)`` after each scene.
    progress : callable, optional
        ``progress(done, total, label)``: scenes finished so far of all, label = the scene now running.

    Returns
    -------
    list of dict
        The rows described in the module docstring (scenes in sorted order, methods in given order).
    """
    table = method_table(methods)
    found = list(root) if isinstance(root, (list, tuple)) else find_scenes(root)
    chosen = select_scenes(found, scenes)
    created = False
    if out is not None:
        check_outputs(chosen, table, out, overwrite=overwrite)
        created = not Path(out).is_dir()
        Path(out).mkdir(exist_ok=True)
    rows: list[dict] = []
    for i, sc in enumerate(chosen):
        if progress is not None:
            progress(i, len(chosen), sc.name)
        r = evaluate_scene(sc, table, thresholds=thresholds, out=out, overwrite=overwrite)
        rows.extend(r)
        if callback is not None:
            callback(sc, r)
    if progress is not None:
        progress(len(chosen), len(chosen), "done")
    if out is not None:
        write_results(rows, out, overwrite=overwrite, created=created)
    return rows
