"""A background worker whose newest request wins: one daemon thread, at most one job waiting.

The viewer renders on such workers so that the UI thread never waits on numpy or on
softraster's headless GL context (an EGL context made current on the GUI thread would replace
the window's: the issue's blank window). A job submitted while another is waiting replaces it
(the stale one is dropped, counted in ``dropped``); the job running finishes, its result is
still delivered and the caller decides by its key whether it is current.
"""

from __future__ import annotations

import os
import sys
import threading
import time
import traceback
import warnings
from dataclasses import dataclass
from typing import Any, Callable

from ..errors import SoftrasterError, SoftrasterWarning


def lower_priority(nice: int) -> bool:
    """Make the calling thread ``nice`` steps nicer (Linux: threads are tasks, and a thread it starts
    later, such as llvmpipe's, inherits the value); False where that cannot be done. 0 does nothing."""
    if nice <= 0 or not sys.platform.startswith("linux"):  # elsewhere a thread's id is no process id
        return False
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
        return True
    except OSError:
        return False


_COLLECTING = threading.local()
_HOOK_LOCK = threading.Lock()


def _show_warning_hook() -> None:
    """Route the SoftrasterWarnings given on a worker's thread during a job into that job's
    Result (the window shows them) instead of stderr; every other warning goes where it went.
    The hook wraps ``warnings.showwarning`` again if something (a test's catch_warnings) put
    another one back, and an ``always`` filter for SoftrasterWarning (unless a filter names that
    category already) makes a warning that repeats (the same "nothing covered" in the next
    render) come again rather than once a process."""
    with _HOOK_LOCK:
        if not any(isinstance(f[2], type) and issubclass(f[2], SoftrasterWarning) for f in warnings.filters):
            warnings.filterwarnings("always", category=SoftrasterWarning)  # (a filter of the user's stays)
        previous = warnings.showwarning
        if getattr(previous, "_softraster_worker_hook", False):
            return

        def show(message, category, filename, lineno, file=None, line=None):
            bucket = getattr(_COLLECTING, "bucket", None)
            if bucket is not None and issubclass(category, SoftrasterWarning):
                bucket.append(str(message))
                return
            previous(message, category, filename, lineno, file, line)

        show._softraster_worker_hook = True
        warnings.showwarning = show


@dataclass(frozen=True)
class Result:
    """A finished job: its ``key``, its ``value`` (None on error), ``error`` (a message, None when
    it succeeded), the ``seconds`` it ran and the ``warnings`` (SoftrasterWarning messages, in
    order, each once) it gave."""

    key: Any
    value: Any
    error: str | None
    seconds: float
    warnings: tuple = ()


class LatestWorker:
    """Run submitted callables one at a time on a thread of its own; newest request wins."""

    def __init__(self, name: str, nice: int = 0):
        self.name = name
        self.nice = int(nice)
        self.dropped = 0
        self._condition = threading.Condition()
        self._pending: tuple | None = None
        self._running_key = None
        self._results: list[Result] = []
        self._calls: list = []
        self._closed = False
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def submit(self, key, job: Callable[[], Any]) -> None:
        """Queue ``job`` under ``key``, replacing a job that has not started yet."""
        with self._condition:
            if self._closed:
                raise SoftrasterError(f"worker '{self.name}' is closed")
            if self._pending is not None:
                self.dropped += 1
            self._pending = (key, job)
            self._condition.notify()

    def call(self, job: Callable[[], Any], timeout: float = 120.0):
        """Run ``job`` on this worker's thread (before any waiting request, never dropped) and
        return its value; its exception is raised here, and the SoftrasterWarnings it gave are
        given again here (on the calling thread). For what must run on the thread that owns a
        resource (softraster's GL context on the viewer's GL worker)."""
        done = threading.Event()
        outcome = {}

        def wrapped():
            _show_warning_hook()
            _COLLECTING.bucket = given = []
            try:
                outcome["value"] = job()
            except BaseException as error:  # handed to the caller
                outcome["error"] = error
            finally:
                _COLLECTING.bucket = None
                outcome["warnings"] = given
                done.set()

        with self._condition:
            if self._closed:
                raise SoftrasterError(f"worker '{self.name}' is closed")
            self._calls.append(wrapped)
            self._condition.notify()
        if not done.wait(timeout):
            raise SoftrasterError(f"worker '{self.name}': the call did not finish within {timeout:g} s")
        for message in dict.fromkeys(outcome["warnings"]):
            warnings.warn(message, SoftrasterWarning, stacklevel=2)
        if "error" in outcome:
            raise outcome["error"]
        return outcome["value"]

    def poll(self) -> list[Result]:
        """The results finished since the last poll, oldest first."""
        with self._condition:
            results, self._results = self._results, []
        return results

    @property
    def idle(self) -> bool:
        """Nothing running, nothing waiting, nothing undelivered."""
        with self._condition:
            return self._pending is None and self._running_key is None and not self._results

    def wait_idle(self, timeout: float) -> bool:
        """Block until nothing runs or waits (results may be undelivered); False on timeout."""
        deadline = time.monotonic() + timeout
        with self._condition:
            while self._pending is not None or self._running_key is not None:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._condition.wait(left)
        return True

    def close(self, timeout: float = 10.0) -> None:
        """Drop the waiting job, let the running one finish (up to ``timeout`` s), stop the thread."""
        with self._condition:
            self._closed = True
            self._pending = None
            self._condition.notify_all()
        self._thread.join(timeout)

    def _loop(self) -> None:
        lower_priority(self.nice)
        while True:
            with self._condition:
                while self._pending is None and not self._calls and not self._closed:
                    self._condition.wait()
                if self._closed:
                    return
                if self._calls:
                    call = self._calls.pop(0)
                else:
                    call = None
                    key, job = self._pending
                    self._pending = None
                    self._running_key = key
            if call is not None:
                call()
                continue
            start = time.perf_counter()
            value, error = None, None
            _show_warning_hook()
            _COLLECTING.bucket = given = []
            try:
                value = job()
            except SoftrasterError as exc:
                error = str(exc)
            except Exception as exc:  # a bug must reach the window as a message, not kill the thread
                error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}"
            finally:
                _COLLECTING.bucket = None
            seconds = time.perf_counter() - start
            with self._condition:
                self._results.append(Result(key, value, error, seconds, tuple(dict.fromkeys(given))))
                self._running_key = None
                self._condition.notify_all()
