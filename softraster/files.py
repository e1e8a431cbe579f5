"""What a path that should be a file to read is, when it is not one: a named pipe or a device
would block the reader or never end (``/dev/zero``), so every reader asks first.

    problem = irregular_file(path)   # None for a regular file, a folder, or nothing there
    refuse_irregular_file(path, "a scene file", SceneError)   # what every reader calls first
"""

from __future__ import annotations

import os
import stat


def irregular_file(path) -> str | None:
    """None when ``path`` (symbolic links followed) is a regular file, a folder, or cannot be
    found (the reader's own open says so); else what it is, as a phrase after the path: "is a
    named pipe (FIFO), not a regular file", "is a broken symbolic link (to 'x')", ..."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        if os.path.islink(path):
            return f"is a broken symbolic link (to {os.readlink(path)!r})"
        return None
    except (OSError, ValueError) as error:  # a loop of links, a name too long, a NUL byte
        return f"cannot be examined ({getattr(error, 'strerror', None) or error})"
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    for test, what in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return f"is {what}, not a regular file"
    return "is not a regular file"


def refuse_irregular_file(path, expected: str, error: type) -> None:
    """Raise ``error`` (a softraster exception class) "<path>: <what it is>; expected <expected>"
    when ``path`` is not a regular file, a folder or absent (:func:`irregular_file`): the check
    every reader of a file makes before it opens it."""
    problem = irregular_file(path)
    if problem:
        raise error(f"{os.fspath(path)}: {problem}; expected {expected}")
