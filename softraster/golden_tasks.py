"""Where golden tasks run: on this machine (:class:`ProcessExecutor`: in this process or on a
pool of processes) or on a Dask cluster (:func:`task_executor` with a scheduler:
:class:`softraster.golden_cluster.DaskExecutor`), and :func:`run_tasks`, which runs a list of
tasks on either and hands each result back, in order, as it arrives.

A task is a picklable function and a dict; the generate and check of this package are written as
such tasks, so that outputs do not depend on where or on how many workers they ran.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from .errors import GoldenError, ParameterError
from .golden_cluster import connect


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C reaches the whole process group; the parent handles it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool_context():
    """forkserver where there is one (workers do not inherit the parent's locks or GL context),
    preloaded with this module so a worker starts in milliseconds; spawn elsewhere."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["softraster.golden"])
        return context
    return multiprocessing.get_context("spawn")


class ProcessExecutor:
    """Runs golden tasks on this machine: in this process (``jobs`` 1) or on a pool of ``jobs``
    processes. Its workers share the caller's file system (``shares_files``). The other executor is
    softraster.golden_cluster.DaskExecutor (``--scheduler``); :func:`task_executor` makes either."""

    shares_files = True

    def __init__(self, jobs: int = 1):
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ParameterError("jobs", "an integer >= 1", jobs)
        self.jobs = jobs
        self.workers = jobs

    def describe(self) -> dict:
        return {"executor": "processes", "scheduler": None, "workers": self.jobs}

    def __enter__(self) -> "ProcessExecutor":
        return self

    def __exit__(self, *exception) -> None:
        self.close()

    def close(self) -> None:
        """Nothing to release: a pool lives only while :meth:`map` runs."""

    def map(self, function, tasks: list, labels=None):
        """Yield ``(index, function(tasks[index]))`` as each task finishes. On a pool, Ctrl-C (or
        the caller closing the generator) cancels what has not started and stops the workers; a
        worker that dies is a GoldenError."""
        if self.jobs == 1 or len(tasks) <= 1:
            for index, task in enumerate(tasks):
                yield index, function(task)
            return
        executor = ProcessPoolExecutor(max_workers=min(self.jobs, len(tasks)), mp_context=_pool_context(),
                                       initializer=_ignore_sigint)
        try:
            pending = {executor.submit(function, task): index for index, task in enumerate(tasks)}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    index = pending.pop(future)
                    yield index, future.result()
        except BaseException as error:
            executor.shutdown(wait=False, cancel_futures=True)
            for process in list((getattr(executor, "_processes", None) or {}).values()):
                with contextlib.suppress(Exception):
                    process.terminate()
                    process.join(5)
            if isinstance(error, BrokenProcessPool):
                raise GoldenError(f"a worker process died abruptly (killed, out of memory, or a crash in a library) "
                                  f"while running {len(tasks)} task(s) on {self.jobs} processes; the golden folder's "
                                  f"manifest was not changed ({error})") from None
            raise
        executor.shutdown(wait=True)


def task_executor(jobs: int = 1, scheduler: str | None = None):
    """Where golden tasks run: :class:`ProcessExecutor` (``jobs`` processes on this machine), or with
    ``scheduler`` (``tcp://HOST:PORT`` of a running Dask scheduler, ``local`` or ``local:N``) a
    softraster.golden_cluster.DaskExecutor connected to it (the ``dask`` extra; GoldenError naming
    the address when it cannot be reached). A context manager."""
    if scheduler is None:
        return ProcessExecutor(jobs)
    if jobs != 1:
        raise ParameterError("jobs", "1 (the default) with a scheduler: the cluster's workers run the tasks", jobs)

    return connect(scheduler)


def run_tasks(function, tasks: list, jobs: int = 1, progress=None, labels=None, *, executor=None, finish=None):
    """``[finish(i, function(task)) for i, task in enumerate(tasks)]`` in the order of ``tasks``,
    ``function`` running on ``executor`` (default ``ProcessExecutor(jobs)``) and ``finish`` (default:
    the result as it is) here, as each result arrives; ``progress`` (a ProgressBar) advances as each
    task finishes. Ctrl-C cancels what has not started and stops the workers, then re-raises
    KeyboardInterrupt."""
    executor = ProcessExecutor(jobs) if executor is None else executor
    labels = labels or [str(i) for i in range(len(tasks))]
    results = [None] * len(tasks)
    if progress is not None:
        progress.total = len(tasks)  # known here (a figure file is several scenes), not by the caller
    with contextlib.closing(executor.map(function, tasks, labels)) as finished:
        for index, result in finished:
            results[index] = result if finish is None else finish(index, result)
            if progress is not None:
                progress.step(labels[index])
    return results
