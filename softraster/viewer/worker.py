"""A background worker whose newest request wins: one daemon thread, at most one job waiting.

The viewer renders on such workers so that the UI thread never waits on numpy or on
softraster's headless GL context (an EGL context made current on the GUI thread would replace
the window's: the issue's blank window). A job submitted while another is waiting replaces it
(the stale one is dropped, counted in ``dropped``); the job running finishes, its result is
still delivered and the caller decides by its key whether it is current.
"""

from __future__ import annotations

import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable

from ..errors import SoftrasterError


@dataclass(frozen=True)
class Result:
    """A finished job: its ``key``, its ``value`` (None on error), ``error`` (a message, None when
    it succeeded) and the ``seconds`` it ran."""

    key: Any
    value: Any
    error: str | None
    seconds: float


class LatestWorker:
    """Run submitted callables one at a time on a thread of its own; newest request wins."""

    def __init__(self, name: str):
        self.name = name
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
        return its value; its exception is raised here. For what must run on the thread that owns
        a resource (softraster's GL context on the viewer's GL worker)."""
        done = threading.Event()
        outcome = {}

        def wrapped():
            try:
                outcome["value"] = job()
            except BaseException as error:  # handed to the caller
                outcome["error"] = error
            finally:
                done.set()

        with self._condition:
            if self._closed:
                raise SoftrasterError(f"worker '{self.name}' is closed")
            self._calls.append(wrapped)
            self._condition.notify()
        if not done.wait(timeout):
            raise SoftrasterError(f"worker '{self.name}': the call did not finish within {timeout:g} s")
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
            try:
                value = job()
            except SoftrasterError as exc:
                error = str(exc)
            except Exception as exc:  # a bug must reach the window as a message, not kill the thread
                error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}"
            seconds = time.perf_counter() - start
            with self._condition:
                self._results.append(Result(key, value, error, seconds))
                self._running_key = None
                self._condition.notify_all()
