"""One exception hierarchy for everything softraster rejects.

Every error names the parameter or the file at fault and what was expected.
``SoftrasterError`` is the root; the subclasses also derive from the builtin
type a Python user would expect (``ValueError``, ``OSError``), so both
``except sr.SoftrasterError`` and ``except ValueError`` work.
"""

from __future__ import annotations

import contextlib
import difflib


def closest_name(given, names) -> str | None:
    """The one of ``names`` closest to ``given`` (difflib's ratio of at least 0.6, letter case
    ignored: 'Cube' finds 'cube'), or None: the "did you mean" of every message that names a
    misspelt key, choice, option, mesh or scene."""
    names = [str(name) for name in names]
    lowered = {name.lower(): name for name in reversed(names)}  # the first of names equal but for case
    close = difflib.get_close_matches(str(given).lower(), list(lowered), n=1)
    return lowered[close[0]] if close else None


def did_you_mean(given, names) -> str:
    """"; did you mean 'X'?" with X the :func:`closest_name` of ``given`` among ``names``, or "" when
    none is close: the ending of the messages that have nothing else to list."""
    close = closest_name(given, names)
    return f"; did you mean '{close}'?" if close else ""


class SoftrasterError(Exception):
    """Root of every error softraster raises on purpose."""


class _HugeInteger:
    """How a message shows an integer too long to print whole (Python refuses str() of one of more
    than 4300 digits): by its size."""

    def __init__(self, value: int):
        self.bits = int(value).bit_length()

    def __repr__(self) -> str:
        return f"an integer of {self.bits} bits"


#: Integers of more bits than this are shown by their size (:class:`_HugeInteger`), not their digits.
SHOWN_INTEGER_BITS = 256
#: Strings of more characters than this are shown by their start and length (:func:`shown`).
SHOWN_CHARACTERS = 80
#: Lists and tuples of more items than this are shown by their first items and length.
SHOWN_ITEMS = 16


class _Shortened:
    """How a message shows a value too long to print whole: its start and its length."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text


def shown(value):
    """``value`` as a message shows it (its ``repr`` is what the message prints): a string past
    :data:`SHOWN_CHARACTERS` by its start and length; a list or tuple past :data:`SHOWN_ITEMS` by
    its first items and length (shorter ones item by item); a dict or set whose repr is long by
    its start and length; a numpy array of several dimensions or many items by its dtype and
    shape; an integer past :data:`SHOWN_INTEGER_BITS` bits by its size; numpy scalars as Python
    numbers; anything else as it is. A message never repeats a megabyte of its input."""
    if isinstance(value, str) and len(value) > SHOWN_CHARACTERS:
        return _Shortened(f"{value[:SHOWN_CHARACTERS // 2]!r}... ({len(value)} characters)")
    if type(value).__name__ == "ndarray" and (value.ndim > 1 or value.size > SHOWN_ITEMS):  # (numpy not imported here)
        return _Shortened(f"an array of {value.dtype} of shape {value.shape}")
    if isinstance(value, (dict, set, frozenset)):  # a TOML table, a set: its repr, capped
        text = repr(value)
        if len(text) > SHOWN_CHARACTERS or len(value) > SHOWN_ITEMS:
            return _Shortened(f"a {type(value).__name__} of {len(value)} items ({text[:SHOWN_CHARACTERS // 2]}...)")
        return value
    if isinstance(value, (list, tuple)) and len(value) > SHOWN_ITEMS:
        first = ", ".join(repr(shown(v)) for v in value[:4])
        return _Shortened(f"a {type(value).__name__} of {len(value)} items ({first}, ...)")
    return _plain(value)


def _plain(value):
    """:func:`shown` of what is not long: numpy scalars as Python numbers, so messages read ``0.0``,
    not ``np.float64(0.0)``; the items of tuples and lists each :func:`shown`; integers of more
    than :data:`SHOWN_INTEGER_BITS` bits by their size."""
    if isinstance(value, tuple):
        return tuple(shown(v) for v in value)
    if isinstance(value, list):
        return [shown(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > SHOWN_INTEGER_BITS:
        return _HugeInteger(value)
    return value.item() if hasattr(value, "item") and getattr(value, "ndim", None) == 0 else value


class ParameterError(SoftrasterError, ValueError):
    """A scene, camera, size, shading or other parameter is out of range."""

    def __init__(self, parameter: str, expected: str, *got: object):
        """``got``: the value given, if any (None too is shown: ``got None``)."""
        if len(got) > 1:
            raise TypeError("ParameterError(parameter, expected[, got])")
        self.parameter = parameter
        self.expected = expected
        self.got = got[0] if got else None
        message = f"{parameter}: expected {expected}"
        if got:
            message += f", got {shown(got[0])!r}"
        super().__init__(message)
        self._given = bool(got)

    def renamed(self, parameter: str) -> "ParameterError":
        """The same error naming ``parameter`` instead (a command-line option for the field it sets)."""
        return type(self)(parameter, self.expected, *((self.got,) if self._given else ()))

    def __reduce__(self):
        # the default (type, self.args) would call __init__ with the one formatted message:
        # a worker process's ParameterError could not be unpickled in the parent
        return (type(self), (self.parameter, self.expected) + ((self.got,) if self._given else ()))


class MeshError(SoftrasterError, ValueError):
    """A mesh (array or file) is malformed, unreadable or empty."""


class SceneError(SoftrasterError, ValueError):
    """A scene file is malformed: unknown key, wrong type, missing mesh."""


class OutputError(SoftrasterError, OSError):
    """An output file or folder cannot be written."""


class GLUnavailableError(SoftrasterError, RuntimeError):
    """No OpenGL 4.5 context can be created (moderngl or EGL missing)."""


class ComparisonError(SoftrasterError, AssertionError):
    """Two renders differ by more than the stated tolerance."""


class GoldenError(SoftrasterError, ValueError):
    """A golden-image folder or manifest is missing, corrupt or incompatible."""


def checked_path(value, what: str, error: type[SoftrasterError]) -> str:
    """``value`` as a path string (str, bytes or os.PathLike, not empty, no NUL), else ``error``
    naming ``what``: the one check of a path argument (mesh files, scene files, outputs)."""
    import os

    if isinstance(value, bytes):
        value = os.fsdecode(value)
    if not isinstance(value, (str, os.PathLike)):
        raise error(f"{what}: expected a file path (str or os.PathLike), got {type(value).__name__} {value!r:.60}")
    path = os.fspath(value)
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    if not path or "\0" in path:
        raise error(f"{what}: expected a file path, got {path!r}")
    return path


class SoftrasterWarning(UserWarning):
    """Something was dropped or replaced (NaN vertices, zero-length normals); the render goes on."""


def warn(message: str) -> None:
    """Warn (SoftrasterWarning) at the first caller outside the softraster package: the user's
    line, however deep inside softraster the warning is found (one rule for every warning)."""
    import os
    import sys
    import warnings

    package = os.path.dirname(os.path.abspath(__file__)) + os.sep
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(package):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, SoftrasterWarning, stacklevel=level + 1)


def warn_dropped_nonfinite(mesh_name: str, count: int) -> None:
    """Warn (SoftrasterWarning, at the user's line) that ``count`` triangles of mesh
    ``mesh_name`` had NaN or infinite vertices and were dropped; nothing when ``count`` is 0."""
    if count:
        warn(f"mesh '{mesh_name}': {count} triangle(s) with NaN or infinite vertices dropped (in clip space, after "
             f"the float32 vertex transform: a NaN or infinite position, or one beyond float32's range, about 3.4e38, "
             f"once transformed)")


@contextlib.contextmanager
def warnings_named(prefix: str, empty_on_purpose: bool = False):
    """Within the block, softraster's warnings (SoftrasterWarning) are given again with ``prefix``
    first ('fig03_near, panel 'near = 3.8': mesh ...'), so that a run of many scenes says which
    one each comes from; other warnings pass as they are. empty_on_purpose: a "nothing covered"
    warning keeps its reason and drops the mesh's extent and the framing advice (a figure's panel
    may be empty on purpose, as the report's near-plane sweep is; its scene file is the figure)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    for item in caught:
        message = str(item.message)
        if not issubclass(item.category, SoftrasterWarning):
            warnings.warn(item.message, item.category, stacklevel=3)
            continue
        if empty_on_purpose and "nothing covered" in message:
            message = message.split("; the mesh spans")[0]
        warn(f"{prefix}: {message}")
