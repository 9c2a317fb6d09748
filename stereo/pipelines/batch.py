"""Batches of independent runs (dataset scenes, multi-view reference views) through one scheduler.

Each batch is a list of tasks for :func:`stereo.pipelines.schedule.run_tasks`: serial by default, or on a
Dask cluster with the same results. Inputs travel to Dask workers by path when the workers see the
client's files (a shared filesystem), else as pixels loaded here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

from ..errors import InputError


@dataclass
class _SceneTask:
    scene: Any
    methods: dict
    thresholds: tuple
    out: str | None
    overwrite: bool


def _methods(specs: Mapping[str, tuple[str, bool, dict]]) -> dict:
    from .baselines import get_method

    return {name: get_method(method, fill=fill, **options) for name, (method, fill, options) in specs.items()}


def _run_scene(task: _SceneTask) -> list[dict]:
    from ..evaluate.run import evaluate_scene

    return evaluate_scene(task.scene, _methods(task.methods), thresholds=task.thresholds, out=task.out,
                          overwrite=task.overwrite)


def evaluate_scenes(scenes: Sequence, methods: Mapping[str, tuple[str, bool, dict]], *,
                    thresholds: Iterable[float], out: str | os.PathLike | None = None, overwrite: bool = False,
                    scheduler: str = "processes",
                    progress: Callable[[int, int, str], None] | None = None) -> list[dict]:
    """:func:`stereo.evaluate.evaluate_dataset` of ``scenes`` with one task per scene on a scheduler.

    Parameters
    ----------
    scenes : sequence of Scene
        From :func:`stereo.evaluate.datasets.find_scenes`.
    methods : mapping
        Column name -> ``(method name, fill, options)`` for :func:`stereo.pipelines.baselines.get_method`
        (specifications rather than callables, so that Dask workers build the matchers themselves).
    thresholds : iterable of float
        Error thresholds of the bad-T columns.
    out : path, optional
        Folder receiving each disparity and error map (written by the worker that runs the scene, so the
        workers must share this filesystem) and the tables (written here; nothing when no scene could be
        evaluated).
    overwrite : bool
    scheduler : str
        ``processes``, a Dask scheduler address, or ``threads`` (one after the other, here).
    progress : callable, optional
        ``progress(done, total, "scene")``.

    Returns
    -------
    list of dict
        The rows of every scene in scene order (see :mod:`stereo.evaluate.run`), the same as
        :func:`stereo.evaluate.evaluate_dataset` gives but for the measured times.
    """
    from ..evaluate.run import check_outputs, write_results
    from .schedule import DaskSession, check_scheduler, run_tasks

    ts = tuple(float(t) for t in thresholds)
    specs = {str(k): (str(m), bool(f), dict(o)) for k, (m, f, o) in methods.items()}
    o = None if out is None else os.fspath(out)
    created = False
    if o is not None:
        check_outputs(scenes, specs, o, overwrite=overwrite)
        created = not os.path.isdir(o)
        os.makedirs(o, exist_ok=True)
    sched = check_scheduler(scheduler)
    if sched == "threads":
        results = run_tasks(_run_scene, [_SceneTask(s, specs, ts, o, overwrite) for s in scenes], progress=progress,
                            label="scene")
    else:
        with DaskSession(sched, workers=len(scenes)) as session:
            # a broken scene's missing file is reported by its task, it says nothing about the filesystem
            files = [p for s in scenes for p in s.files.values() if os.path.lexists(p)]
            shared = session.shares_files(files + ([o] if o else []))
            if o is not None and not shared:
                raise InputError(f"--out {o!r}: the Dask workers do not share this filesystem, so they cannot "
                                 f"write there; run without --out or on workers that see {o!r}")
            if not shared:
                for s in scenes:  # pixels travel with the task
                    s.load()
            tasks = [_SceneTask(s, specs, ts, o, overwrite) for s in scenes]
            results = run_tasks(_run_scene, tasks, session=session, progress=progress, label="scene")
    rows = [r for rs in results for r in rs]
    if o is not None:
        write_results(rows, o, overwrite=overwrite, created=created)
    return rows


@dataclass
class _ViewTask:
    images: Any        # folder path (shared filesystem) or name -> array
    cameras: dict
    ref: str
    kwargs: dict


def _run_view(task: _ViewTask):
    from .sweep import sweep

    return sweep(task.images, task.cameras, task.ref, **task.kwargs)


def sweep_views(images, cameras: Mapping, refs: Sequence[str], *, scheduler: str = "threads",
                progress: Callable[[int, int, str], None] | None = None, **kwargs) -> list:
    """:func:`stereo.pipelines.sweep.sweep` of each view in ``refs`` on a Dask scheduler, in order.

    Parameters
    ----------
    images : path or mapping
        Folder of the images, or name -> image array.
    cameras : mapping
        Name -> :class:`stereo.geometry.camera.Camera` (unscaled; ``scale=`` is applied per task).
    refs : sequence of str
        Reference views.
    scheduler : str
        ``processes`` or a scheduler address (``threads`` runs them here, one after the other).
    progress : callable, optional
        ``progress(done, total, "view")``.
    **kwargs
        Keywords of :func:`stereo.pipelines.sweep.sweep` (``num_sources``, ``planes``, ``scale`` ...).

    Returns
    -------
    list of SweepResult
    """
    from .schedule import DaskSession, check_scheduler, run_tasks
    from .sweep import load_views

    sched = check_scheduler(scheduler)
    if sched == "threads":
        return run_tasks(_run_view, [_ViewTask(images, dict(cameras), r, kwargs) for r in refs], progress=progress,
                         label="view")
    with DaskSession(sched, workers=len(refs)) as session:
        src = images
        if isinstance(images, (str, os.PathLike)):
            _, views = load_views(images, cameras)
            if not session.shares_files(list(views.files.values())):
                from ..io.images import read_image

                src = {n: read_image(p) for n, p in views.files.items()}  # pixels travel with the tasks
        tasks = [_ViewTask(src, dict(cameras), r, kwargs) for r in refs]
        return run_tasks(_run_view, tasks, session=session, progress=progress, label="view")
