"""Progress on stderr, shared by the commands (render, figures, demo, golden, compare, ...).

On a terminal the bar is tqdm's (redrawn in place, with the rate and the time left, fitted to
the terminal's width); elsewhere (logs, pipes, CI) one plain line is written per step, which
tqdm's carriage returns would garble. ``enabled=False`` writes nothing.

:class:`Elapsed` is the progress of one long operation whose steps are not known in advance
(a single render): nothing for the first ``delay`` seconds, then tqdm's elapsed-time display
refreshed by a background thread until it ends.
"""

from __future__ import annotations

import sys
import threading


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class ProgressBar:
    """A progress bar of ``total`` steps on ``stream`` (stderr by default).

    ``step(text)`` advances by one and shows ``text``; ``close()`` ends the bar. ``total`` may
    be changed before the first step (golden sets it once it knows the number of scenes).
    """

    def __init__(self, total: int, stream=None, width: int = 24, enabled: bool = True, label: str = "rendering"):
        self.total = max(int(total), 0)
        self.count = 0
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self.enabled = enabled
        self.label = label
        self.tty = _is_terminal(self.stream)
        self._bar = None

    def line(self, text: str = "") -> str:
        """The plain bar as text, e.g. 'rendering [######------]  3/6  fig10: Phong'."""
        filled = self.width if not self.total else round(self.width * self.count / self.total)
        digits = len(str(self.total))
        return f"{self.label} [{'#' * filled}{'-' * (self.width - filled)}] {self.count:>{digits}}/{self.total}  {text}".rstrip()

    def _terminal_bar(self):
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total or None, desc=self.label, file=self.stream, leave=True,
                             dynamic_ncols=True, mininterval=0, unit="")  # tqdm: rate and time left shown
        return self._bar

    def step(self, text: str = "") -> None:
        """Advance by one and show ``text`` (what was just done)."""
        self.count = min(self.count + 1, self.total) if self.total else self.count + 1
        if not self.enabled:
            return
        if self.tty:
            bar = self._terminal_bar()
            bar.set_postfix_str(text, refresh=False)
            bar.update(1)
            return
        self.stream.write(self.line(text) + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar (the terminal bar's last state stays on its line)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class Elapsed:
    """The elapsed time of one operation, shown on a terminal once it has run ``delay`` seconds.

    Use as a context manager; ``stage(text)`` names what is being done now. Off a terminal, or
    with ``enabled=False``, nothing is written (a log gets the command's own result lines).
    """

    def __init__(self, label: str, stream=None, enabled: bool = True, delay: float = 1.0, interval: float = 0.5):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled and _is_terminal(self.stream)
        self.delay = delay
        self.interval = interval
        self._stage = ""
        self._bar = None
        self._stop = threading.Event()
        self._thread = None

    def stage(self, text: str) -> None:
        self._stage = text
        if self._bar is not None:
            self._bar.set_postfix_str(text)

    def _run(self) -> None:
        if self._stop.wait(self.delay):
            return
        from tqdm import tqdm

        self._bar = tqdm(total=None, desc=self.label, file=self.stream, leave=False, dynamic_ncols=True,
                         bar_format="{desc}: {elapsed} {postfix}", postfix=self._stage)
        while not self._stop.wait(self.interval):
            self._bar.refresh()

    def __enter__(self) -> "Elapsed":
        if self.enabled:
            self._thread = threading.Thread(target=self._run, name="softraster-progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self._bar is not None:
            self._bar.close()
            self._bar = None
