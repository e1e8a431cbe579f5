"""A text progress bar on stderr, shared by the commands (figures, demo, golden); no dependency."""

from __future__ import annotations

import sys


class ProgressBar:
    """A text progress bar on a stream (stderr by default); no dependency.

    On a terminal the bar is redrawn in place (carriage return); elsewhere (logs, pipes) one
    line is written per step. ``enabled=False`` writes nothing.
    """

    def __init__(self, total: int, stream=None, width: int = 24, enabled: bool = True, label: str = "rendering"):
        self.total = max(int(total), 0)
        self.count = 0
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self.enabled = enabled
        self.label = label
        self._last = 0
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.tty = False

    def line(self, text: str = "") -> str:
        """The bar as text, e.g. 'rendering [######------]  3/6  fig10: Phong'."""
        filled = self.width if not self.total else round(self.width * self.count / self.total)
        digits = len(str(self.total))
        return f"{self.label} [{'#' * filled}{'-' * (self.width - filled)}] {self.count:>{digits}}/{self.total}  {text}".rstrip()

    def step(self, text: str = "") -> None:
        """Advance by one and show ``text`` (what was just done)."""
        self.count = min(self.count + 1, self.total) if self.total else self.count + 1
        if not self.enabled:
            return
        line = self.line(text)
        if self.tty:
            self.stream.write("\r" + line + " " * max(0, self._last - len(line)))
            self._last = len(line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar (a newline after an in-place bar)."""
        if self.enabled and self.tty and self._last:
            self.stream.write("\n")
            self.stream.flush()
            self._last = 0
