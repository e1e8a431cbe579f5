"""Writing outputs: 8-bit images (GL's unorm conversion; PNG, or the format a file name's
extension names), and arrays as compressed, deterministic .npz files, always atomically.

Every writer goes through :func:`atomic_write` (a temporary file beside the target, renamed
over it only when complete), and a command checks all its outputs first with
:func:`check_output_paths`, so a run either writes everything or leaves everything as it was.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import zipfile

import numpy as np

from .errors import OutputError, ParameterError, checked_path, warn

#: The date of every entry of the .npz zip archives written here (the earliest a zip can hold):
#: np.savez / np.savez_compressed take the current time, so their bytes differ run to run.
ZIP_DATE_TIME = (1980, 1, 1, 0, 0, 0)
#: zlib level of the .npz files: 6 is zlib's default (level 9 is slower for about 1 % smaller).
NPZ_COMPRESSION_LEVEL = 6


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


def output_path(value, what: str = "output") -> str:
    """``value`` as a path string (str, bytes or os.PathLike, not empty), else OutputError."""
    return checked_path(value, what, OutputError)


def check_output_path(path) -> str:
    """``path`` as a string if a file can be written there (its folder exists, it is not a
    folder itself), else OutputError: lets a command refuse before writing anything."""
    path = output_path(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        what = "is a file, not a folder" if os.path.exists(folder) else "does not exist"
        raise OutputError(f"{path}: the folder {folder} {what}")
    if os.path.isdir(path):
        raise OutputError(f"{path}: is a folder, not a file name")
    return path


def check_output_paths(*paths) -> list[str]:
    """Check every output of a command before any is written: each as :func:`check_output_path`,
    no two the same file, and each folder writable (a temporary file is created and removed
    there, the one test that holds for every user, file system and mount). None entries are
    skipped. Returns the paths as strings; OutputError naming the first that cannot be written."""
    checked, seen, probed = [], {}, set()
    for path in paths:
        if path is None:
            continue
        path = check_output_path(path)
        key = os.path.realpath(path)
        if key in seen:
            raise OutputError(f"{path}: named twice as an output (also as {seen[key]})")
        seen[key] = path
        folder = os.path.dirname(key)
        if folder not in probed:
            try:
                descriptor, probe = tempfile.mkstemp(prefix=".tmp-probe-", dir=folder)
                os.close(descriptor)
                os.unlink(probe)
            except OSError as error:
                raise OutputError(f"{path}: cannot write in {folder} ({error.strerror or error})") from None
            probed.add(folder)
        checked.append(path)
    return checked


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


def image_format(path) -> str:
    """The image format (Pillow's name, e.g. "PNG", "JPEG") that ``path``'s extension names, if
    Pillow can write it; OutputError otherwise, listing the extensions that can be written."""
    from PIL import Image

    path = output_path(path)
    extension = os.path.splitext(path)[1].lower()
    formats = Image.registered_extensions()
    writable = {ext: fmt for ext, fmt in formats.items() if fmt in Image.SAVE}
    if extension in writable:
        return writable[extension]
    known = ", ".join(sorted(e for e in writable if e in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp",
                                                            ".gif", ".tga", ".ppm")))
    if not extension:
        raise OutputError(f"{path}: no file extension to name the image format (e.g. {known})")
    if extension in formats:
        raise OutputError(f"{path}: Pillow cannot write {formats[extension]} images (writable: {known})")
    raise OutputError(f"{path}: unknown image format '{extension}' (writable: {known}, and Pillow's others)")


def _unorm8_image(color) -> np.ndarray:
    """(H, W, 3|4) uint8 of colour (H, W, 4|3) float or uint8, or (H, W) gray; warns
    (SoftrasterWarning) when float colour has NaN, written as 0."""
    array = np.asarray(color)
    if array.ndim == 2:
        array = array[..., None].repeat(3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4) or array.shape[0] < 1 or array.shape[1] < 1:
        raise ParameterError("color", "an (H, W, 4), (H, W, 3) or (H, W) array", array.shape)
    if array.dtype == np.uint8:
        return array
    if array.dtype.kind not in "iuf":
        raise ParameterError("color", "real numbers (float in [0, 1] or uint8)", array.dtype.name)
    nan = np.isnan(array).any(axis=2) if array.dtype.kind == "f" else None
    if nan is not None and nan.any():
        warn(f"color: {int(nan.sum())} pixel(s) with NaN written as 0 (black)")
    return to_unorm8(array)


def image_bytes(color: np.ndarray, format: str = "PNG") -> bytes:
    """Encode colour (H, W, 4|3) float (GL's unorm conversion) or uint8, or (H, W) gray, as
    ``format`` (a Pillow format name); deterministic. Formats without alpha (JPEG, BMP, ...) get
    the RGB channels."""
    from PIL import Image

    array = _unorm8_image(color)
    image = Image.fromarray(array, mode="RGBA" if array.shape[2] == 4 else "RGB")
    buffer = io.BytesIO()
    try:
        image.save(buffer, format=format)
    except (OSError, ValueError, KeyError):
        if image.mode != "RGBA":
            raise OutputError(f"Pillow cannot write this image as {format}") from None
        buffer = io.BytesIO()
        try:
            image.convert("RGB").save(buffer, format=format)
        except (OSError, ValueError, KeyError) as error:
            raise OutputError(f"Pillow cannot write this image as {format} ({error})") from None
    return buffer.getvalue()


def png_bytes(color: np.ndarray) -> bytes:
    """Encode (H, W, 4|3) float colour or (H, W) gray as PNG bytes (deterministic)."""
    return image_bytes(color, "PNG")


def save_png(color: np.ndarray, path) -> None:
    """Write colour (H, W, 4) float32 (row 0 = top) as an 8-bit PNG, atomically. A file name
    whose extension names another image format (``.jpg``) is refused: see :func:`save_image`."""
    path = output_path(path)
    extension = os.path.splitext(path)[1].lower()
    if extension and extension != ".png":
        from PIL import Image

        named = Image.registered_extensions().get(extension)
        if named is not None and named != "PNG":
            raise OutputError(f"{path}: the extension names {named}, but save_png writes PNG (use "
                              f"softraster.image_io.save_image for {named}, or a .png name)")
    data = png_bytes(color)
    with atomic_write(path) as stream:
        stream.write(data)


def save_image(color: np.ndarray, path) -> str:
    """Write colour as the 8-bit image format ``path``'s extension names (:func:`image_format`:
    .png, .jpg, .bmp, .tif, .webp, ...), atomically; returns the format written."""
    format = image_format(path)
    data = image_bytes(color, format)
    with atomic_write(path) as stream:
        stream.write(data)
    return format


def npz_bytes(arrays: dict) -> bytes:
    """An ``.npz`` (what np.load reads) of ``arrays`` {name: array}, compressed (deflate, level
    :data:`NPZ_COMPRESSION_LEVEL`) and byte for byte deterministic.

    np.savez_compressed takes each entry's date from the clock; here every entry has
    :data:`ZIP_DATE_TIME`, fixed permissions and the given order, so the same arrays always give
    the same bytes (golden files are content-addressed by them).
    """
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, mode="w", compression=zipfile.ZIP_DEFLATED,
                         compresslevel=NPZ_COMPRESSION_LEVEL) as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_DATE_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # unix
            info.external_attr = 0o644 << 16
            payload = io.BytesIO()
            np.lib.format.write_array(payload, np.ascontiguousarray(array), allow_pickle=False)
            archive.writestr(info, payload.getvalue(), compress_type=zipfile.ZIP_DEFLATED,
                             compresslevel=NPZ_COMPRESSION_LEVEL)
    return buffer.getvalue()


def save_arrays(path, **arrays: np.ndarray) -> None:
    """Write arrays to a compressed, deterministic ``.npz`` (:func:`npz_bytes`), atomically."""
    data = npz_bytes(arrays)
    with atomic_write(path) as stream:
        stream.write(data)


def read_png(path) -> np.ndarray:
    """Read a PNG as (H, W, C) uint8."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            return np.asarray(image.convert("RGBA" if image.mode in ("RGBA", "LA", "P") else "RGB"))
    except (OSError, UnidentifiedImageError) as error:
        raise OutputError(f"{path}: cannot be read as an image ({error})") from None
