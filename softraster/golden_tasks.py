"""Where golden tasks run: on this machine (:class:`ProcessExecutor`: in this process or on a
pool of processes) or on a Dask cluster (:func:`task_executor` with a scheduler:
:class:`softraster.golden_cluster.DaskExecutor`), and :func:`run_tasks`, which runs a list of
tasks on either and hands each result back, in order, as it arrives.

A task is a picklable function and a dict; the generate and check of this package are written as
such tasks, so that outputs do not depend on where or on how many workers they ran.

Ctrl-C on a pool of processes (a terminal sends SIGINT to the whole process group) stops the run
promptly and always in the same way, whatever moment it lands on:

* the processes the pool starts (multiprocessing's forkserver while it imports, each worker from
  its fork to its end) never see it: they are started with SIGINT blocked (:func:`_sigint_blocked`),
  so none dies half started (a traceback, a broken pool whose queue feeder then blocks for ever);
* in this process it is raised only outside concurrent.futures' own code
  (:class:`_InterruptGuard`): a KeyboardInterrupt raised inside ``wait`` or ``Future.result``
  can leave a future's lock held, and the pool's management thread, which Python joins at exit,
  then waits for that lock for ever;
* then the workers are stopped (terminated, killed if they have not ended within
  :data:`STOP_SECONDS`) and the management thread is waited for, within a bound, before the
  KeyboardInterrupt goes on (:func:`_stop_pool`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from .errors import GoldenError, ParameterError
from .golden_cluster import connect
from .workers import forget_threads_warning, give_threads_warning

#: How often (seconds) a wait for the pool's next result looks for a deferred Ctrl-C.
POLL_SECONDS = 0.05
#: Seconds the workers of a stopped pool get to end after SIGTERM (then SIGKILL), and the pool's
#: management thread to end after them.
STOP_SECONDS = 5.0


#: The signals a terminal sends to the whole process group that the parent alone handles: Ctrl-C
#: (SIGINT) and a closed terminal (SIGHUP; softraster.cli stops a command on it as on Ctrl-C).
#: SIGTERM is not among them: the pool stops its workers with it (:func:`_stop_pool`), and
#: multiprocessing's resource tracker ignores it itself.
PARENT_HANDLES = tuple(getattr(signal, name) for name in ("SIGINT", "SIGHUP") if hasattr(signal, name))


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C reaches the whole process group; the parent handles it. The
    worker was started with SIGINT blocked (:func:`_sigint_blocked`); once ignored it is unblocked
    again, so that what the task itself starts inherits a plain mask."""
    global STARTED_BLOCKED
    for number in PARENT_HANDLES:
        signal.signal(number, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        STARTED_BLOCKED = signal.SIGINT in signal.pthread_sigmask(signal.SIG_UNBLOCK, set(PARENT_HANDLES))


def _start_worker() -> None:
    """Worker initializer: :func:`_ignore_sigint`, and no SOFTRASTER_THREADS warning (the parent
    gave it: :func:`softraster.workers.forget_threads_warning`)."""
    _ignore_sigint()
    forget_threads_warning()


#: In a pool's worker: whether it started with SIGINT blocked (:func:`_sigint_blocked`), as the
#: initializer found it before unblocking it; None elsewhere.
STARTED_BLOCKED = None


def started_blocked(_=None):
    """A task: :data:`STARTED_BLOCKED` of the worker that runs it."""
    return STARTED_BLOCKED


@contextlib.contextmanager
def _sigint_blocked():
    """SIGINT (and SIGHUP, :data:`PARENT_HANDLES`) blocked in this thread (where the platform can): the processes and threads started
    meanwhile inherit the mask, so that the forkserver and the workers cannot be interrupted before
    they ignore SIGINT (the forkserver never unblocks it; nor, then, do the workers it forks). A
    SIGINT sent to this process meanwhile waits for the mask to be restored (or reaches another
    thread: Python's handler, in the main thread, runs either way, and :class:`_InterruptGuard`
    notes it)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    # multiprocessing's resource tracker unblocks SIGINT (SIG_UNBLOCK, not the mask that was
    # there) in the thread that starts it, which the first lock or queue of a pool does: start
    # it first (it protects itself the same way)
    from multiprocessing import resource_tracker

    others = set(PARENT_HANDLES) - {signal.SIGINT}  # SIGHUP: the tracker ignores SIGINT and SIGTERM only
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, others)
    resource_tracker.ensure_running()  # (started with SIGHUP blocked, which it leaves so)
    signal.pthread_sigmask(signal.SIG_BLOCK, set(PARENT_HANDLES))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class _InterruptGuard:
    """While a pool is made, used and stopped, a Ctrl-C (SIGINT) is noted, not raised, and
    :meth:`deliver` raises it (by the handler that was there before: KeyboardInterrupt) where that
    is safe; in :meth:`open` blocks (the caller's code, while the generator is suspended) it is
    raised at once, as it would be anyway. On leaving, a Ctrl-C still noted is raised, unless a
    KeyboardInterrupt is on its way already.

    Python runs signal handlers in the main thread only; in another thread (or where the handler is
    not Python's, e.g. SIG_IGN) nothing is changed."""

    def __init__(self):
        self.previous = None
        self.installed = False
        self.opened = False
        self.pending = None

    def __enter__(self) -> "_InterruptGuard":
        if threading.current_thread() is threading.main_thread():
            previous = signal.getsignal(signal.SIGINT)
            if callable(previous):
                self.previous = previous
                signal.signal(signal.SIGINT, self._handler)
                self.installed = True
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if self.installed:
            signal.signal(signal.SIGINT, self.previous)
            self.installed = False
        if kind is None or not issubclass(kind, KeyboardInterrupt):
            self.deliver()
        self.pending = None

    def _handler(self, number, frame) -> None:
        if self.opened:
            self.previous(number, frame)
        else:
            self.pending = (number, frame)

    def deliver(self) -> None:
        """Run the previous handler for a Ctrl-C noted meanwhile (raise KeyboardInterrupt)."""
        if self.pending is not None:
            pending, self.pending = self.pending, None
            self.previous(*pending)

    @contextlib.contextmanager
    def open(self):
        """A block that a Ctrl-C interrupts at once (one noted before is raised first)."""
        self.deliver()
        self.opened = True
        try:
            yield
        finally:
            self.opened = False


def _stop_pool(executor: ProcessPoolExecutor) -> None:
    """Stop a pool that will not be used again, within a bound: cancel what has not started, end
    the workers (SIGTERM, SIGKILL for those still there after :data:`STOP_SECONDS`), then wait
    (as long again at most) for the pool's management thread, which then ends: this process's
    write end of the results' pipe is closed, so that a read of a result that a worker was
    writing when it ended meets the end of the pipe instead of waiting for the rest for ever.
    Should the thread still not end (a state of concurrent.futures that this cannot foresee),
    it is no longer waited for at exit (:func:`_forget_at_exit`)."""
    # what shutdown(wait=False) lets go of, taken first
    processes = list((getattr(executor, "_processes", None) or {}).values())
    manager = getattr(executor, "_executor_manager_thread", None)
    call_queue = getattr(executor, "_call_queue", None)
    result_queue = getattr(executor, "_result_queue", None)
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    deadline = time.monotonic() + STOP_SECONDS
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(max(deadline - time.monotonic(), 0.0))
    for process in processes:
        with contextlib.suppress(Exception):
            if process.is_alive():
                process.kill()
                process.join(1.0)
    with contextlib.suppress(Exception):
        result_queue._writer.close()  # the parent never writes results
    if manager is None:
        return
    manager.join(STOP_SECONDS)
    if manager.is_alive():
        _forget_at_exit(manager, call_queue)


def _forget_at_exit(manager, call_queue) -> None:
    """The last resort of :func:`_stop_pool`: let the interpreter exit without joining the pool's
    management thread (concurrent.futures' exit handler and threading's join of non-daemon
    threads) or its call queue's feeder thread (multiprocessing's exit handler). Private state of
    the standard library, each step skipped where this Python has it otherwise."""
    import concurrent.futures.process as process_module

    with contextlib.suppress(Exception):
        if call_queue is not None:
            call_queue.cancel_join_thread()
    with contextlib.suppress(Exception):
        process_module._threads_wakeups.pop(manager, None)
    with contextlib.suppress(Exception):
        lock = getattr(manager, "_tstate_lock", None)
        if lock is not None:
            with threading._shutdown_locks_lock:
                threading._shutdown_locks.discard(lock)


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
        the caller closing the generator, or an error) cancels what has not started and stops the
        workers before it goes on (see the module's doc); a worker that dies is a GoldenError."""
        if self.jobs == 1 or len(tasks) <= 1:
            for index, task in enumerate(tasks):
                yield index, function(task)
            return
        with _InterruptGuard() as guard:
            yield from self._pool_map(function, tasks, guard)

    def _pool_map(self, function, tasks: list, guard: _InterruptGuard):
        """:meth:`map` on a pool, ``guard`` noting a Ctrl-C but where the caller's code runs (at
        ``yield``) and raising it only outside concurrent.futures' code."""
        executor = None
        try:
            with _sigint_blocked():  # the pool's processes and threads start with SIGINT blocked
                give_threads_warning()  # once, here: the workers inherit the environment and do not repeat it
                executor = ProcessPoolExecutor(max_workers=min(self.jobs, len(tasks)), mp_context=_pool_context(),
                                               initializer=_start_worker)
                pending = {executor.submit(function, task): index for index, task in enumerate(tasks)}
            while pending:
                guard.deliver()
                done, _ = wait(pending, timeout=POLL_SECONDS, return_when=FIRST_COMPLETED)
                for future in done:
                    index = pending.pop(future)
                    result = future.result()
                    with guard.open():
                        yield index, result
            executor.shutdown(wait=True)
        except BaseException as error:
            if executor is not None:  # a Ctrl-C meanwhile waits for the end of this (bounded) teardown
                _stop_pool(executor)
            if isinstance(error, BrokenProcessPool):
                raise GoldenError(f"a worker process died abruptly (killed, out of memory, or a crash in a library) "
                                  f"while running {len(tasks)} task(s) on {self.jobs} processes; the golden folder's "
                                  f"manifest was not changed ({error})") from None
            raise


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
