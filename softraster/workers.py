"""The threads of a numpy render (issue 12: llvmpipe, the GL path's rasterizer, uses both cores too).

sr.render hands two kinds of work to a pool of :data:`THREADS` threads, each piece of which writes
only its own memory, so that every output is the same bit for bit whatever the number of threads:

* the depth test's key of every fragment chunk (:func:`softraster.depth_buffer.fold_chunks`, which both passes of
  :func:`softraster.occlusion.occlusion_depth_test` and ``depth_buffer.depth_test`` use), while
  the calling thread rasterizes the next chunks and folds the keys into the depth buffer;
* the interpolation, shading and writing of each block of visible pixels
  (:func:`softraster.pipeline.assemble_framebuffer`), each block's pixels its own.

numpy releases the GIL inside its loops, gathers and scatters, which are most of that work.
``THREADS = 1`` (or the environment variable ``SOFTRASTER_THREADS=1``) does everything in the
calling thread. Measured in docs/performance.md.
"""

from __future__ import annotations

import contextvars
import os
import threading
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor

from .errors import warn


#: The most threads SOFTRASTER_THREADS may ask for (more is capped to it, with a warning).
THREADS_MAX = 256


def _default_threads() -> tuple[int, str | None]:
    """(threads, the warning to give or None) of SOFTRASTER_THREADS: a whole number 1 ..
    THREADS_MAX; unset or empty: 1; more than THREADS_MAX: THREADS_MAX; anything else: 1. The
    warning names the variable (never silently ignored) and is given at the first render
    (:func:`pool`), not at import, so that warning filters apply and it points at the caller."""
    value = os.environ.get("SOFTRASTER_THREADS", "").strip()
    if not value:
        return 1, None
    if value.isascii() and value.isdigit() and int(value) >= 1:
        if int(value) <= THREADS_MAX:
            return int(value), None
        return THREADS_MAX, f"SOFTRASTER_THREADS={value!r}: at most {THREADS_MAX}; using {THREADS_MAX} threads"
    return 1, f"SOFTRASTER_THREADS={value!r}: expected a whole number from 1 to {THREADS_MAX}; using 1 thread"


#: Threads of a render (1: none besides the caller's). Default: the environment variable
#: SOFTRASTER_THREADS, else 1: on the 2-core machine of docs/performance.md, shared with other
#: processes, a second thread measured slower, not faster (the handing over costs more than it
#: gains while the other core is busy).
THREADS, _THREADS_WARNING = _default_threads()

_POOLS: dict = {}
_LOCK = threading.Lock()


class Workers:
    """A pool of threads whose tasks run in a copy of the submitting thread's context, so that
    numpy's error state (np.errstate, a context variable) is the caller's there too."""

    def __init__(self, executor: ThreadPoolExecutor):
        self.executor = executor

    def submit(self, function, *args) -> Future:
        return self.executor.submit(contextvars.copy_context().run, function, *args)


def give_threads_warning() -> None:
    """SOFTRASTER_THREADS's warning, if it has one and it was not given yet in this process (the
    first render gives it: :func:`pool`). softraster golden gives it before its renders, so that
    it is not recorded as a scene's warning."""
    global _THREADS_WARNING
    if _THREADS_WARNING is not None:
        message, _THREADS_WARNING = _THREADS_WARNING, None
        warn(message)


def forget_threads_warning() -> None:
    """Never give SOFTRASTER_THREADS's warning in this process: a worker process of softraster
    golden, whose parent gave it once for all (the workers inherit its environment)."""
    global _THREADS_WARNING
    _THREADS_WARNING = None


def pool() -> Workers | None:
    """The process's pool of :data:`THREADS` worker threads (made once, reused by every frame),
    or None when THREADS is 1. The first call gives SOFTRASTER_THREADS's warning, if it has one."""
    give_threads_warning()
    threads = THREADS
    if threads <= 1:
        return None
    with _LOCK:
        if threads not in _POOLS:
            _POOLS[threads] = Workers(ThreadPoolExecutor(max_workers=threads, thread_name_prefix="softraster"))
        return _POOLS[threads]


def run_in_order(workers: Workers | None, function, items, consume, in_flight: int) -> None:
    """``consume(item, function(*item))`` for each tuple ``item`` of ``items``, in their order.

    With ``workers`` (:func:`pool`), ``function`` runs on the pool's threads, at most ``in_flight``
    items ahead of ``consume``, which runs in the calling thread (as does the iteration of
    ``items``: the rasterizer, say); with None, everything runs in the calling thread. An error is
    raised here, in order; when this returns or raises, no call of ``function`` is still running
    (the rest are cancelled or waited for), so nothing writes into the caller's arrays afterwards."""
    if workers is None:
        for item in items:
            consume(item, function(*item))
        return
    pending: deque = deque()
    try:
        for item in items:
            pending.append((item, workers.submit(function, *item)))
            if len(pending) > in_flight:  # a bounded number of items in flight
                done, future = pending.popleft()
                consume(done, future.result())
        while pending:
            done, future = pending.popleft()
            consume(done, future.result())
    finally:
        for _, future in pending:
            future.cancel()
        for _, future in pending:
            if not future.cancelled():
                future.exception()  # wait for it
