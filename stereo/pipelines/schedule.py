"""Run independent tasks (tiles, scenes, views) serially or on a Dask cluster, with the same results.

One entry point, :func:`run_tasks`, is shared by the tiled matcher (:mod:`stereo.pipelines.tiled`), dataset
evaluation and the multi-view sweep. Schedulers (:data:`SCHEDULERS`):

- ``threads`` (default): the tasks run one after the other in this process; each one uses the machine's
  cores through the kernels' own threads. No Dask is imported.
- ``processes``: a local ``distributed.LocalCluster`` is started for the call and closed after it: one
  single-threaded worker process per core (at most one per task), each running numba and OpenCV with
  ``cores // workers`` threads, so workers do not oversubscribe the cores.
- ``tcp://host:port`` (any address ``distributed.Client`` accepts): an existing scheduler. Each task sets numba
  and OpenCV to ``cores // threads`` of the worker that runs it.

Results come back in the order of the tasks, whatever order they finish in, and every kernel gives the same
bits for any thread count, so a Dask run equals the serial run byte for byte. Dask (``pip install
".[dask]"``) is imported only when a Dask scheduler is asked for.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Iterable, Sequence

from ..errors import InputError, StereoError

#: scheduler names; anything else must be a scheduler address such as ``tcp://host:8786``
SCHEDULERS = {"threads": "threads", "processes": "processes"}

#: seconds allowed to connect to a scheduler address before giving up
CONNECT_TIMEOUT = 5.0

_ADDRESS_PREFIXES = ("tcp://", "tls://", "inproc://", "ws://", "wss://", "ucx://")


class SchedulerError(StereoError):
    """A Dask scheduler cannot be used (not installed, unreachable, or a task failed on a worker)."""


def check_scheduler(scheduler: Any) -> str:
    """The scheduler name (``threads``, ``processes``) or address (``tcp://host:port``), validated.

    Parameters
    ----------
    scheduler : str or None
        None means ``threads``.

    Returns
    -------
    str
        ``"threads"``, ``"processes"`` or the address as given.
    """
    if scheduler is None:
        return "threads"
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise InputError(f"scheduler must be threads, processes or a scheduler address such as "
                         f"tcp://host:8786, got {scheduler!r}")
    s = scheduler.strip()
    if s.lower() in SCHEDULERS:
        return SCHEDULERS[s.lower()]
    if s.lower().startswith(_ADDRESS_PREFIXES):
        return s
    raise InputError(f"scheduler must be threads, processes or a scheduler address such as tcp://host:8786, "
                     f"got {scheduler!r}")


def is_dask(scheduler: Any) -> bool:
    """Whether ``scheduler`` needs Dask (anything but ``threads``).

    Parameters
    ----------
    scheduler : str
        ``threads``, ``processes`` or a scheduler address such as ``tcp://host:8786``.

    Returns
    -------
    bool
    """
    return check_scheduler(scheduler) != "threads"


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise SchedulerError('the Dask schedulers need the optional extra: pip install ".[dask]" '
                             '(dask[distributed])') from None
    return distributed


def _threads_for(workers_on_host: int) -> int:
    return max(1, (os.cpu_count() or 1) // max(1, workers_on_host))


def _run_on_worker(fn: Callable, task: Any, threads: int | None) -> Any:
    """Run one task on a Dask worker with numba and OpenCV limited to ``threads`` (or to the worker's share
    of its cores), so that the worker's tasks together use its cores once."""
    if threads is None:
        try:
            from distributed import get_worker

            threads = _threads_for(get_worker().state.nthreads)
        except Exception:  # noqa: BLE001 - not on a worker (e.g. a synchronous test): keep the defaults
            threads = None
    if threads is not None:
        import cv2
        import numba

        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        cv2.setNumThreads(threads)
    return fn(task)


class DaskSession:
    """A Dask client for one command: a local cluster started here (``processes``) or a connection to an
    existing scheduler (an address). Use as a context manager; closes what it started.

    Parameters
    ----------
    scheduler : str
        ``processes`` (a local cluster for this command) or a scheduler address (``tcp://host:8786``).
    workers : int, optional
        Number of local workers (``processes`` only); default one per core.
    memory_limit : int, optional
        Memory limit per local worker in bytes (``processes`` only).
    """

    def __init__(self, scheduler: str, *, workers: int | None = None, memory_limit: int | None = None):
        self.scheduler = check_scheduler(scheduler)
        if self.scheduler == "threads":
            raise InputError("DaskSession needs the processes scheduler or a scheduler address, got threads")
        self.workers = workers
        self.memory_limit = memory_limit
        self.cluster = None
        self.client = None

    def __enter__(self) -> "DaskSession":
        distributed = _import_distributed()
        import logging

        logging.getLogger("distributed").setLevel(logging.ERROR)
        if self.scheduler == "processes":
            n = max(1, min(os.cpu_count() or 1, self.workers or (os.cpu_count() or 1)))
            kw = {} if self.memory_limit is None else {"memory_limit": int(self.memory_limit)}
            # the scheduler's HTTP server on a free local port: its default, 8787, may belong to another
            # cluster (distributed then warns and moves), and nothing here needs a fixed one
            self.cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                    dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
                                                    **kw)
            self.client = distributed.Client(self.cluster, set_as_default=False)
            self.threads = _threads_for(n)
        else:
            try:
                self.client = distributed.Client(self.scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
            except (OSError, TimeoutError) as e:
                raise SchedulerError(f"cannot reach the Dask scheduler at {self.scheduler} within "
                                     f"{CONNECT_TIMEOUT:g} s ({type(e).__name__}); start one with "
                                     f"'dask scheduler' or use --scheduler threads|processes") from None
            self.threads = None  # each worker's own share, found on the worker
        return self

    def __exit__(self, *exc) -> bool:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False

    def shares_files(self, paths: Iterable[str | os.PathLike]) -> bool:
        """Whether every worker sees these files with the client's size and modification time (a shared
        filesystem), so tasks may send paths instead of pixels.

        Parameters
        ----------
        paths : iterable of str or os.PathLike
            Files the tasks read.

        Returns
        -------
        bool
        """
        paths = [os.fspath(p) for p in paths]
        if self.cluster is not None:
            return True
        try:
            mine = [_stat(p) for p in paths]
        except OSError:
            return False
        seen = self.client.run(_stats, paths)
        return all(v == mine for v in seen.values())

    def map(self, fn: Callable, tasks: Sequence, *, progress: Callable | None = None, label: str = "tasks",
            ) -> list:
        """``[fn(t) for t in tasks]`` on the workers, in task order; ``progress(done, total, label)``.

        At most two tasks per worker thread are in flight, and ``tasks[i]`` is read only when task ``i`` is
        submitted, so a sequence that builds its items on access (e.g. tile pixels) stays small here.

        Parameters
        ----------
        fn : callable
            Run on a worker with one task; must be importable by the workers (a module-level function).
        tasks : sequence
            The tasks, read one by one as they are submitted.
        progress : callable, optional
            ``progress(done, total, label)`` after each finished task.
        label : str, default "tasks"
            The label passed to ``progress``.

        Returns
        -------
        list
            The results in task order.
        """
        distributed = _import_distributed()
        total = len(tasks)
        window = max(2, 2 * sum(self.client.nthreads().values()))
        results: list = [None] * total
        pending: dict = {}
        nxt = done = 0
        with self.client.as_current():
            queue = distributed.as_completed()
        try:
            while done < total:
                while nxt < total and len(pending) < window:
                    fut = self.client.submit(_run_on_worker, fn, tasks[nxt], self.threads, pure=False)
                    pending[fut.key] = (nxt, fut)
                    queue.add(fut)
                    nxt += 1
                fut = next(queue)
                i, _ = pending.pop(fut.key)
                try:
                    results[i] = fut.result()
                except StereoError:
                    raise
                except Exception as e:  # noqa: BLE001 - a worker failure becomes one line for the user
                    raise SchedulerError(f"{label} {i + 1} of {total} failed on a Dask worker: "
                                         f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}") from e
                fut.release()
                done += 1
                if progress is not None:
                    progress(done, total, label)
        finally:
            for _, f in pending.values():
                f.cancel()
        return results


def _stat(path: str) -> tuple[int, int]:
    st = os.stat(path)
    return st.st_size, st.st_mtime_ns


def _stats(paths: list[str]) -> list | None:
    try:
        return [_stat(p) for p in paths]
    except OSError:
        return None


def run_tasks(fn: Callable[[Any], Any], tasks: Sequence, *, scheduler: str | None = "threads",
              progress: Callable[[int, int, str], None] | None = None, label: str = "tasks",
              session: DaskSession | None = None, workers: int | None = None) -> list:
    """``[fn(t) for t in tasks]`` on the chosen scheduler, results in task order.

    Parameters
    ----------
    fn : callable
        A module-level function (Dask workers import it by name) of one task.
    tasks : sequence
        Picklable task descriptions.
    scheduler : str
        ``threads``, ``processes`` or a scheduler address (see the module docstring).
    progress : callable, optional
        ``progress(done, total, label)``, called with ``done = 0`` first and after each finished task.
    label : str
        What a task is (``"tile"``, ``"scene"``, ...), passed to ``progress``.
    session : DaskSession, optional
        An open session to reuse (else one is opened for this call when the scheduler needs Dask).
    workers : int, optional
        Most local worker processes for ``processes`` (default: one per core, at most one per task).

    Returns
    -------
    list
        One result per task.
    """
    sched = check_scheduler(scheduler)
    total = len(tasks)
    if progress is not None:
        progress(0, total, label)
    if sched == "threads" and session is None:
        out = []
        for i, t in enumerate(tasks):
            out.append(fn(t))
            if progress is not None:
                progress(i + 1, total, label)
        return out
    if session is not None:
        return session.map(fn, tasks, progress=progress, label=label)
    with DaskSession(sched, workers=min(total, workers or total) or 1) as s:
        return s.map(fn, tasks, progress=progress, label=label)

