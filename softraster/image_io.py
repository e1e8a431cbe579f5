"""Writing outputs: 8-bit PNGs (GL's unorm conversion) and arrays, always atomically."""

from __future__ import annotations

import contextlib
import io
import os
import tempfile

import numpy as np

from .errors import OutputError, ParameterError


def to_unorm8(color: np.ndarray) -> np.ndarray:
    """GL's float-to-unorm8 conversion: round(clamp(c, 0, 1) * 255). (..., C) float -> (..., C) uint8.

    NaN becomes 0.
    """
    color = np.nan_to_num(np.asarray(color, dtype=np.float32), nan=0.0)
    return np.rint(np.clip(color, 0.0, 1.0) * np.float32(255.0)).astype(np.uint8)


def make_folder(path, what: str = "output folder") -> str:
    """Create the folder ``path`` (and its parents) if needed; OutputError naming it when it
    exists and is not a folder or cannot be created. Returns the path. The one place where
    softraster's commands and golden folders are created."""
    folder = os.fspath(path)
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise OutputError(f"{folder}: exists and is not a folder")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as error:
        raise OutputError(f"{folder}: cannot create the {what} ({error.strerror})") from None
    return folder


def _new_file_mode() -> int:
    """The permissions ``open(path, "w")`` gives a new file: 0666 less the process's umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def check_output_path(path) -> str:
    """``path`` as a string if a file can be written there (its folder exists, it is not a
    folder itself), else OutputError: lets a command refuse before writing anything."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise OutputError(f"{path}: the folder {folder} does not exist")
    if os.path.isdir(path):
        raise OutputError(f"{path}: is a folder, not a file name")
    return path


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb"):
    """Open a temporary file beside ``path``; on success it replaces ``path`` in one rename.

    The file gets the permissions a plain ``open`` would give it (0666 less the umask; the
    temporary file of ``tempfile.mkstemp`` is 0600), set before the rename. On any error (or
    Ctrl-C) the temporary file is removed and ``path`` is left as it was; an OSError while
    writing, syncing or renaming is raised as :class:`OutputError` naming ``path``.
    """
    path = check_output_path(path)
    folder = os.path.dirname(os.path.abspath(path))
    try:
        handle, temporary = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.basename(path), dir=folder)
    except OSError as error:
        raise OutputError(f"{path}: cannot write in {folder} ({error.strerror})") from None
    try:
        with contextlib.suppress(OSError, AttributeError):  # AttributeError: no fchmod (Windows)
            os.fchmod(handle, _new_file_mode())
        with os.fdopen(handle, mode) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException as error:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        if isinstance(error, OSError) and not isinstance(error, OutputError):
            reason = error.strerror or str(error)
            raise OutputError(f"{path}: cannot be written ({reason})") from None
        raise


def png_bytes(color: np.ndarray) -> bytes:
    """Encode (H, W, 4|3) float colour or (H, W) gray as PNG bytes (deterministic)."""
    from PIL import Image

    array = np.asarray(color)
    if array.ndim == 2:
        array = array[..., None].repeat(3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4):
        raise ParameterError("color", "an (H, W, 4), (H, W, 3) or (H, W) array", array.shape)
    if array.dtype != np.uint8:
        array = to_unorm8(array)
    buffer = io.BytesIO()
    Image.fromarray(array, mode="RGBA" if array.shape[2] == 4 else "RGB").save(buffer, format="PNG")
    return buffer.getvalue()


def save_png(color: np.ndarray, path) -> None:
    """Write colour (H, W, 4) float32 (row 0 = top) as an 8-bit PNG, atomically."""
    data = png_bytes(color)
    with atomic_write(path) as stream:
        stream.write(data)


def save_arrays(path, **arrays: np.ndarray) -> None:
    """Write arrays to an uncompressed ``.npz``, atomically."""
    with atomic_write(path) as stream:
        np.savez(stream, **arrays)


def read_png(path) -> np.ndarray:
    """Read a PNG as (H, W, C) uint8."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            return np.asarray(image.convert("RGBA" if image.mode in ("RGBA", "LA", "P") else "RGB"))
    except (OSError, UnidentifiedImageError) as error:
        raise OutputError(f"{path}: cannot be read as an image ({error})") from None
