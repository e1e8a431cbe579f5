"""Writing outputs: 8-bit images (GL's unorm conversion; PNG, or the format a file name's
extension names), and arrays as compressed, deterministic .npz files, always atomically.

A command's outputs are one :class:`OutputSet` (a transaction): every output folder and file is
declared and checked before any rendering (:meth:`OutputSet.folder`, :meth:`OutputSet.add`: the
folder exists or can be made and is writable, no file name is a folder, no two outputs are the
same file, the extension is the one written), each file is written to a temporary file beside its
target as soon as it is ready (:meth:`OutputSet.write`, through :func:`write_temporary`), and all are
renamed into place only when every one was written (:meth:`OutputSet.commit`). On any failure
(an OSError such as ENOSPC, a bad input found late, Ctrl-C) the temporary files are removed, the
folders the set made are removed again and the files that were there are left as they were.
The single-file writers (:func:`save_png`, :func:`save_image`, :func:`save_arrays`) are sets of
one file; :func:`atomic_write` streams one file the same way.
"""

from __future__ import annotations

import contextlib
import io
import os
import secrets
import struct
import tempfile
import warnings
import zipfile

import numpy as np

from .errors import OutputError, ParameterError, checked_path, warn
from .files import irregular_file, refuse_irregular_file

#: The date of every entry of the .npz zip archives written here (the earliest a zip can hold):
#: np.savez / np.savez_compressed take the current time, so their bytes differ run to run.
ZIP_DATE_TIME = (1980, 1, 1, 0, 0, 0)
#: zlib level of the .npz files: 6 is zlib's default (level 9 is slower for about 1 % smaller).
NPZ_COMPRESSION_LEVEL = 6
#: Prefix of every temporary file written beside an output (golden_store.TEMP_PATTERN knows it).
TEMP_PREFIX = ".tmp-"
#: At most this many characters of a target's name go into its temporary and backup names, so that
#: a legal long name (up to 255 bytes) gives legal temporary names (prefix and random part added).
TEMP_NAME_CHARS = 120


def to_unorm8(color: np.ndarray) -> np.ndarray:
    """GL's float-to-unorm8 conversion: round(clamp(c, 0, 1) * 255). (..., C) float -> (..., C) uint8.

    NaN becomes 0. ParameterError for anything but real numbers (strings, objects, complex).
    """
    array = _color_array(color)
    if array.dtype.kind not in "biuf":
        kind = type(color).__name__ if not isinstance(color, np.ndarray) else f"an array of {array.dtype.name}"
        raise ParameterError("color", "a numeric array (real numbers, float in [0, 1])", kind)
    with np.errstate(over="ignore", invalid="ignore"):  # beyond float32: +-inf, clamped like any other
        color = np.nan_to_num(np.asarray(array, dtype=np.float32), nan=0.0)
    return np.rint(np.clip(color, 0.0, 1.0) * np.float32(255.0)).astype(np.uint8)


def _color_array(color) -> np.ndarray:
    """``color`` as an array; ParameterError naming ``color`` for a ragged nested list (rows of
    different lengths), which numpy refuses with a bare ValueError."""
    if isinstance(color, np.ndarray):
        return color
    try:
        return np.asarray(color)
    except ValueError:
        raise ParameterError("color", "a rectangular array (every row of the same length)",
                             f"a ragged {type(color).__name__}") from None


# --- checking output paths -------------------------------------------------------------------------


def _folder_name(value, parameter: str) -> str:
    """``value`` as a folder path string: ParameterError naming ``parameter`` for a value that is
    no path (None, a number), OutputError when the name is empty."""
    if isinstance(value, bytes):
        value = os.fsdecode(value)
    if not isinstance(value, (str, os.PathLike)):
        raise ParameterError(parameter, "a folder path (str or os.PathLike)", type(value).__name__)
    folder = os.fspath(value)
    if isinstance(folder, bytes):
        folder = os.fsdecode(folder)
    if not folder:
        raise OutputError(f"{parameter}: the folder name is empty (expected the folder to write the files into)")
    if "\0" in folder:
        raise OutputError(f"{parameter}: expected a folder name, got {folder!r} (a NUL character)")
    return folder


def check_output_folder(path, parameter: str = "output folder") -> str:
    """``path`` as a string if it is a folder, or can be created (its nearest existing ancestor is
    a folder), else OutputError naming it; creates nothing. ParameterError (naming ``parameter``)
    for a value that is no path, OutputError for an empty name."""
    folder = _folder_name(path, parameter)
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise OutputError(f"{folder}: exists and is not a folder ({parameter})")
    ancestor = os.path.abspath(folder)
    while not os.path.exists(ancestor):
        parent = os.path.dirname(ancestor)
        if parent == ancestor:
            break
        ancestor = parent
    if os.path.exists(ancestor) and not os.path.isdir(ancestor):
        raise OutputError(f"{folder}: cannot create the folder: {ancestor} is a file, not a folder ({parameter})")
    return folder


def make_folder(path, what: str = "output folder") -> str:
    """Create the folder ``path`` (and its parents) if needed; OutputError naming it when it
    exists and is not a folder or cannot be created. Returns the path. The one place where
    softraster's commands and golden folders are created."""
    folder = _folder_name(path, what)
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


def check_output_path(path, what: str = "output") -> str:
    """``path`` as a string if a file can be written there (its folder exists, it is not a
    folder itself, nor a named pipe, a device, a socket or a broken symbolic link), else
    OutputError: lets a command refuse before writing anything. A symbolic link to a file is
    written through, as ``cp`` does (:func:`written_file`: the file it names is replaced, the link
    stays); the path returned, and named in messages, is the one given."""
    path = output_path(path, what)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        what = "is a file, not a folder" if os.path.exists(folder) else "does not exist"
        raise OutputError(f"{path}: the folder {folder} {what}")
    if os.path.isdir(path):
        raise OutputError(f"{path}: is a folder, not a file name")
    problem = irregular_file(path) if os.path.lexists(path) else None
    if problem:
        raise OutputError(f"{path}: {problem}; expected a regular file to replace, or a new name")
    return path


def written_file(path: str) -> str:
    """The file a write to ``path`` replaces: the file a symbolic link names (every link followed),
    else ``path`` itself. Where the temporary file is made and what it is renamed over."""
    return os.path.realpath(path) if os.path.islink(path) else path


def check_extension(path, extensions, written_as: str, parameter: str | None = None) -> str:
    """``path`` if its name ends in one of ``extensions`` (".npz", or a tuple; any case), else
    OutputError: ``[parameter ]path: expected a file name ending in .npz (written_as)``. The one
    check of a fixed output format (render --save-arrays, depth --plot, view --screenshot,
    save_arrays)."""
    path = output_path(path, parameter or "output")
    extensions = (extensions,) if isinstance(extensions, str) else tuple(extensions)
    if os.path.splitext(path)[1].lower() not in extensions:
        named = " or ".join(extensions)
        prefix = f"{parameter} " if parameter else ""
        raise OutputError(f"{prefix}{path}: expected a file name ending in {named} ({written_as})")
    return path


def _probe_folder(path: str, folder: str) -> None:
    """Create and remove a temporary file in ``folder``: the one test of writability that holds for
    every user, file system and mount. OutputError naming ``path`` when it fails."""
    try:
        descriptor, probe = tempfile.mkstemp(prefix=TEMP_PREFIX + "probe-", dir=folder)
        os.close(descriptor)
        os.unlink(probe)
    except OSError as error:
        raise OutputError(f"{path}: cannot write in {folder} ({error.strerror or error})") from None


def check_output_paths(*paths) -> list[str]:
    """Check every output of a command before any is written: each as :func:`check_output_path`,
    no two the same file, and each folder writable (a temporary file is created and removed
    there, the one test that holds for every user, file system and mount). None entries are
    skipped. Returns the paths as strings; OutputError naming the first that cannot be written.
    (An :class:`OutputSet` does the same with :meth:`OutputSet.add` and then writes them.)"""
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
            _probe_folder(path, folder)
            probed.add(folder)
        checked.append(path)
    return checked


# --- writing: the transaction ------------------------------------------------------------------------


def _write_data(stream, data) -> None:
    """Write ``data`` to the open temporary file ``stream``: the lowest level of every file an
    :class:`OutputSet` writes (tests replace it to simulate a full disk)."""
    stream.write(data)


def _os_reason(error: BaseException) -> str:
    return getattr(error, "strerror", None) or str(error) or type(error).__name__


@contextlib.contextmanager
def _temporary_file(path: str, mode: str = "wb"):
    """A new temporary file beside ``path`` (named ``.tmp-<random><name>``) with the permissions of
    a plain new file (0666 less the umask; mkstemp's own is 0600): yields (stream, its name), and
    flushes and syncs it when the block ends. On any failure (or Ctrl-C) the temporary file is
    removed, and an OSError is raised as OutputError naming ``path``."""
    folder = os.path.dirname(os.path.abspath(written_file(path)))  # beside the file a link names
    try:
        handle, temporary = tempfile.mkstemp(prefix=TEMP_PREFIX, suffix=os.path.basename(path)[-TEMP_NAME_CHARS:],
                                             dir=folder)
    except OSError as error:
        raise OutputError(f"{path}: cannot write in {folder} ({_os_reason(error)})") from None
    try:
        with contextlib.suppress(OSError, AttributeError):  # AttributeError: no fchmod (Windows)
            os.fchmod(handle, _new_file_mode())
        with os.fdopen(handle, mode) as stream:
            yield stream, temporary
            stream.flush()
            os.fsync(stream.fileno())
    except BaseException as error:
        _failed_write(temporary, path, error)
        raise


def _failed_write(temporary: str, path: str, error: BaseException) -> None:
    """After a failed write or rename: remove ``temporary``; an OSError is raised again as the
    OutputError naming ``path`` (anything else is the caller's to raise again)."""
    with contextlib.suppress(OSError):
        os.unlink(temporary)
    if isinstance(error, OSError) and not isinstance(error, OutputError):
        raise OutputError(f"{path}: cannot be written ({_os_reason(error)})") from None


def write_temporary(path: str, data: bytes | str) -> str:
    """Write ``data`` (bytes, or str as UTF-8) to a new temporary file beside ``path``
    (:func:`_temporary_file`: flushed, synced, removed on failure); returns its name. ParameterError
    for data of another type (checked before the temporary file is made)."""
    if not isinstance(data, (bytes, bytearray, memoryview, str)):
        raise ParameterError("data", "the file's contents: bytes, or str (written as UTF-8)", type(data).__name__)
    with _temporary_file(path) as (stream, temporary):
        _write_data(stream, data.encode("utf-8") if isinstance(data, str) else data)
    return temporary


class OutputSet:
    """All the output files of one command, written all or nothing (a transaction).

    1. :meth:`folder` and :meth:`add` declare and check every output before any rendering (a folder
       is created here, and removed again if the set fails);
    2. :meth:`write` writes each file, when it is ready, to a temporary file beside its target;
    3. :meth:`commit` renames them all into place; :meth:`abort` (or any exception, Ctrl-C
       included, leaving a ``with OutputSet() as outputs:`` block) removes the temporary files and
       the folders this set made, and leaves every file that was there as it was.

    A commit that fails half-way (a rename refused) puts back the files it had replaced (they
    are kept as hard links until the commit is done) and removes the new ones.
    """

    def __init__(self):
        self._declared: dict[str, str] = {}  # realpath -> path as given
        self._staged: dict[str, tuple[str, str]] = {}  # realpath -> (temporary, path)
        self._created: list[str] = []  # folders this set made, parents first
        self._probed: set[str] = set()
        self.state = "open"  # "open", "committed" or "aborted"

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, kind, error, traceback) -> bool:
        if kind is None:
            self.commit()
        else:
            self.abort()
        return False

    def _check_open(self) -> None:
        if self.state != "open":
            raise OutputError(f"this output set is {self.state}: nothing more can be written with it")

    def _probe(self, path: str, folder: str) -> None:
        if folder not in self._probed:
            _probe_folder(path, folder)
            self._probed.add(folder)

    @property
    def paths(self) -> tuple:
        """The declared and written paths, in the order they were named."""
        return tuple(self._declared.values())

    def folder(self, path, parameter: str = "output folder") -> str:
        """Check the output folder ``path`` (:func:`check_output_folder`), create it (and its
        parents) if missing, remembering what it made, and check that files can be written in it.
        Declaring the same folder again is harmless. Returns the path as a string."""
        self._check_open()
        folder = check_output_folder(path, parameter)
        missing, ancestor = [], os.path.abspath(folder)
        while not os.path.exists(ancestor):
            missing.append(ancestor)
            ancestor = os.path.dirname(ancestor)
        for made in reversed(missing):
            try:
                os.mkdir(made)
            except FileExistsError:
                if not os.path.isdir(made):
                    raise OutputError(f"{folder}: cannot create the folder ({made} is a file) ({parameter})") from None
                continue
            except OSError as error:
                raise OutputError(f"{folder}: cannot create the folder ({_os_reason(error)}) ({parameter})") from None
            self._created.append(made)
        self._probe(folder, os.path.realpath(folder))
        return folder

    def add(self, path, *, parameter: str | None = None, extension=None, written_as: str = "",
            image: bool = False) -> str:
        """Declare the output file ``path`` and check it, before anything is rendered: its folder
        exists and is writable, it is not a folder, no other output of the set is the same file,
        its name ends in ``extension`` (with ``written_as`` saying why; :func:`check_extension`), and
        with ``image`` its extension names an image format Pillow writes (:func:`check_image_path`).
        OutputError naming the file (and ``parameter``, the option that gave it) otherwise.
        Returns the path as a string."""
        self._check_open()
        path = check_output_path(path, parameter or "output")
        key = os.path.realpath(path)
        if key in self._declared:
            raise OutputError(f"{path}: named twice as an output (also as {self._declared[key]})")
        if extension is not None:
            check_extension(path, extension, written_as, parameter)
        if image:
            check_image_path(path)
        self._probe(path, os.path.dirname(os.path.abspath(path)))  # where the temporary file goes (a link's folder)
        self._declared[key] = path
        return path

    def add_all(self, paths, **options) -> list[str]:
        """:meth:`add` each of ``paths`` (a list, a tuple or another iterable of paths; None entries
        skipped), with the same options."""
        if isinstance(paths, (str, bytes, os.PathLike)) or not hasattr(paths, "__iter__"):  # a str: one letter a file
            raise ParameterError("paths", "a list of output paths", type(paths).__name__)
        return [self.add(p, **options) for p in paths if p is not None]

    def write(self, path, data: bytes | str) -> str:
        """Write ``data`` (bytes, or str as UTF-8) for ``path`` to a temporary file beside it,
        renamed into place by :meth:`commit`. ``path`` need not have been declared (it is then
        checked now), but no file can be written twice. Returns the path as a string."""
        self._check_open()
        path = check_output_path(path)
        key = os.path.realpath(path)
        if key in self._staged:
            raise OutputError(f"{path}: written twice in one output set (also as {self._staged[key][1]})")
        self._declared.setdefault(key, path)
        temporary = write_temporary(path, data)
        self._staged[key] = (temporary, path)
        return path

    def _backup(self, path: str) -> str | None:
        """A hard link to the file at ``path`` beside it (what a failed commit puts back); None
        when there is no file or the file system makes no hard links (then it cannot be put back)."""
        if not os.path.lexists(path) or os.path.isdir(path):
            return None
        folder, name = os.path.split(os.path.abspath(path))
        for _ in range(8):
            backup = os.path.join(folder, f"{TEMP_PREFIX}old-{secrets.token_hex(4)}{name[-TEMP_NAME_CHARS:]}")
            try:
                os.link(path, backup, follow_symlinks=False)
                return backup
            except FileExistsError:
                continue
            except (OSError, NotImplementedError):
                return None
        return None

    def commit(self) -> list[str]:
        """Rename every written file into place (only now are the targets touched); returns the
        paths. On a failure, the files replaced so far are put back and the set is aborted."""
        self._check_open()
        done = []  # (path, the file replaced, backup or None, whether a file was there)
        current = None
        try:
            for temporary, path in self._staged.values():
                current = path
                target = written_file(path)  # a link is written through: the file it names is replaced
                existed = os.path.lexists(target)
                backup = self._backup(target) if existed else None
                try:
                    os.replace(temporary, target)
                except BaseException:
                    if backup is not None:
                        with contextlib.suppress(OSError):
                            os.unlink(backup)
                    raise
                done.append((path, target, backup, existed))
        except BaseException as error:
            for _, target, backup, existed in reversed(done):
                with contextlib.suppress(OSError):
                    if backup is not None:
                        os.replace(backup, target)
                    elif not existed:
                        os.unlink(target)
            self.abort()
            if isinstance(error, OSError) and not isinstance(error, OutputError):
                raise OutputError(f"{current}: cannot be written ({_os_reason(error)})") from None
            raise
        for _, _, backup, _ in done:
            if backup is not None:
                with contextlib.suppress(OSError):
                    os.unlink(backup)
        self.state = "committed"
        self._created = []
        return [path for path, _, _, _ in done]

    def abort(self) -> None:
        """Remove every temporary file and the folders this set made (when empty); leave every
        target as it was. Harmless after a commit or a previous abort."""
        if self.state != "open":
            return
        self.state = "aborted"
        for temporary, _ in self._staged.values():
            with contextlib.suppress(OSError):
                os.unlink(temporary)
        self._staged = {}
        for folder in reversed(self._created):
            with contextlib.suppress(OSError):
                os.rmdir(folder)
        self._created = []


@contextlib.contextmanager
def joined(outputs: OutputSet | None):
    """``outputs`` as it is (its owner commits it), or a new :class:`OutputSet` committed when the
    block ends without an error (aborted otherwise): how a library writer takes part in its
    caller's set or writes all or nothing on its own. ParameterError naming ``outputs`` for
    anything else (checked before anything is rendered or written)."""
    if outputs is not None and not isinstance(outputs, OutputSet):
        raise ParameterError("outputs", "an OutputSet (softraster.image_io.OutputSet) or None", type(outputs).__name__)
    if outputs is not None:
        yield outputs
        return
    with OutputSet() as own:
        yield own


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb"):
    """Open a temporary file beside ``path``; on success it replaces ``path`` in one rename.

    The file gets the permissions a plain ``open`` would give it, set before the rename. On any
    error (or Ctrl-C) the temporary file is removed and ``path`` is left as it was; an OSError while
    writing, syncing or renaming is raised as :class:`OutputError` naming ``path``
    (:func:`_temporary_file`). ``mode``: "wb" (bytes) or "w" (text, UTF-8 by the locale), else
    ParameterError.
    """
    if mode not in ("wb", "w"):
        raise ParameterError("mode", "'wb' or 'w' (a new file, written from the start)", mode)
    path = check_output_path(path)
    with _temporary_file(path, mode) as (stream, temporary):
        yield stream
    try:
        os.replace(temporary, written_file(path))
    except BaseException as error:
        _failed_write(temporary, path, error)
        raise


# --- images and arrays -------------------------------------------------------------------------------


#: Extensions of the Netpbm family whose images are not 8-bit colour: Pillow takes them for PPM and
#: would write a colour PPM (P6) under them.
NOT_COLOUR_EXTENSIONS = {".pbm": "a 1-bit bitmap (PBM)", ".pgm": "a gray image (PGM)",
                         ".pfm": "a float image (PFM)"}


def image_format(path) -> str:
    """The image format (Pillow's name, e.g. "PNG", "JPEG") that ``path``'s extension names, if
    Pillow can write it; OutputError otherwise, listing the extensions that can be written."""
    from PIL import Image

    path = output_path(path)
    extension = os.path.splitext(path)[1].lower()
    formats = Image.registered_extensions()
    writable = {ext: fmt for ext, fmt in formats.items() if fmt in Image.SAVE}
    if extension in NOT_COLOUR_EXTENSIONS:  # Pillow would write a colour PPM under a name that says otherwise
        raise OutputError(f"{path}: '{extension}' names {NOT_COLOUR_EXTENSIONS[extension]}, but softraster's images "
                          "are 8-bit colour (Pillow would write a colour PPM under this name); use .ppm or .png")
    if extension in writable:
        return writable[extension]
    known = ", ".join(sorted(e for e in writable if e in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp",
                                                            ".gif", ".tga", ".ppm")))
    if not extension:
        raise OutputError(f"{path}: no file extension to name the image format (e.g. {known})")
    if extension in formats:
        raise OutputError(f"{path}: Pillow cannot write {formats[extension]} images (writable: {known})")
    raise OutputError(f"{path}: unknown image format '{extension}' (writable: {known}, and Pillow's others)")


def check_image_path(path) -> str:
    """The format of ``path`` (:func:`image_format`) if softraster's colour images can be written in
    it, found before rendering by encoding a 1x1 image; OutputError naming the file otherwise (XBM,
    for one, takes only 1-bit images)."""
    format = image_format(path)
    _encoded(np.zeros((1, 1, 4), np.uint8), format, f"{path}: ")  # (a size limit or a rescaling: the image's own)
    return format


def _unorm8_image(color) -> np.ndarray:
    """(H, W, 3|4) uint8 of colour (H, W, 4|3) float or uint8, or (H, W) gray; warns
    (SoftrasterWarning) when float colour has NaN, written as 0."""
    array = _color_array(color)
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


#: The largest (width, height) of the image formats that have one: beyond it their Pillow writers
#: fail with an OverflowError (16-bit sizes: GIF, TGA, SGI, PCX), a RuntimeError (AVIF) or a message
#: of libjpeg on stderr (JPEG, and PDF, which holds a JPEG). PNG, TIFF, BMP and PPM have none that
#: softraster's sizes reach.
IMAGE_SIDE_LIMITS = {"JPEG": (65500, 65500), "MPO": (65500, 65500), "PDF": (65500, 65500), "WEBP": (16383, 16383),
                     "GIF": (65535, 65535), "TGA": (65535, 65535), "SGI": (65535, 65535), "PCX": (65534, 65536),
                     "AVIF": (65536, 65536)}
#: Formats whose Pillow writer may store another size than the image's (ICO: its icon sizes, at most
#: 256x256; ICNS: 1024x1024): the size written is read back, and another one refused.
RESCALING_FORMATS = ("ICO", "ICNS")
#: Options of Pillow's writers, per format: WebP lossless and exact (Pillow's default is lossy,
#: quality 80: a render came back up to 43 levels off), PDF without its creation and modification
#: dates (the wall clock: two writes of one image differed), so that every image is deterministic.
SAVE_OPTIONS = {"WEBP": {"lossless": True, "exact": True}, "PDF": {"creationDate": None, "modDate": None}}
#: Formats that cannot hold every 8-bit image exactly, with what they lose: the image is read back
#: and a warning says how many pixels changed (JPEG, and PDF, which holds a JPEG, are lossy by name).
APPROXIMATE_FORMATS = {"GIF": "a palette of 256 colours and 1-bit transparency"}
#: What Pillow's writers raise for an image they cannot write.
_ENCODE_ERRORS = (OSError, ValueError, KeyError, OverflowError, RuntimeError, struct.error)


def image_bytes(color: np.ndarray, format: str = "PNG", path=None) -> bytes:
    """Encode colour (H, W, 4|3) float (GL's unorm conversion) or uint8, or (H, W) gray, as
    ``format`` (a Pillow format name); deterministic. Formats without alpha (JPEG, BMP, ...) get
    the RGB channels. ``path``, when given, is the file the error names. OutputError for an image
    the format cannot hold: beyond its size limit (:data:`IMAGE_SIDE_LIMITS`), or one its writer
    would store at another size (:data:`RESCALING_FORMATS`)."""
    from PIL import Image

    if not isinstance(format, str) or not format:
        raise ParameterError("format", "a Pillow image format name such as 'PNG' (str)", format)
    array = _unorm8_image(color)
    prefix = f"{os.fspath(path)}: " if path is not None else ""
    height, width = array.shape[:2]
    limit = IMAGE_SIDE_LIMITS.get(format.upper())
    if limit is not None and (width > limit[0] or height > limit[1]):
        raise OutputError(f"{prefix}{format} images are at most {limit[0]} pixels wide and {limit[1]} high; this one "
                          f"is {width}x{height} (PNG or TIFF hold it)")
    data = _encoded(array, format, prefix)
    if format.upper() in APPROXIMATE_FORMATS:
        _warn_if_changed(array, data, format, prefix)
    if format.upper() in RESCALING_FORMATS:
        with Image.open(io.BytesIO(data)) as written:
            stored = written.size
        if stored != (width, height):
            raise OutputError(f"{prefix}Pillow's {format} writer would store this {width}x{height} image as "
                              f"{stored[0]}x{stored[1]} (it rescales to its own sizes); name another format, "
                              f"such as .png")
    return data


def _encoded(array: np.ndarray, format: str, prefix: str) -> bytes:
    """(H, W, 3|4) uint8 encoded by Pillow as ``format`` (RGB when the format takes no alpha);
    OutputError "<prefix>Pillow cannot write this image as <format>" when it cannot."""
    from PIL import Image

    image = Image.fromarray(array, mode="RGBA" if array.shape[2] == 4 else "RGB")
    buffer = io.BytesIO()
    options = SAVE_OPTIONS.get(format.upper(), {})
    try:
        image.save(buffer, format=format, **options)
    except _ENCODE_ERRORS:
        if image.mode != "RGBA":
            raise OutputError(f"{prefix}Pillow cannot write this image as {format}") from None
        buffer = io.BytesIO()
        try:
            image.convert("RGB").save(buffer, format=format, **options)
        except _ENCODE_ERRORS as error:
            raise OutputError(f"{prefix}Pillow cannot write this image as {format} ({error})") from None
    return buffer.getvalue()


def _warn_if_changed(array: np.ndarray, data: bytes, format: str, prefix: str) -> None:
    """A warning when ``data`` (``array`` (H, W, 3|4) uint8 encoded as ``format``, one of
    :data:`APPROXIMATE_FORMATS`) reads back as other pixels: how many, and by how many levels."""
    from PIL import Image

    with Image.open(io.BytesIO(data)) as written:
        back = np.asarray(written.convert("RGBA" if array.shape[2] == 4 else "RGB"))
    if back.shape != array.shape or np.array_equal(back, array):
        return
    changed = np.any(back != array, axis=2)
    if array.shape[2] == 4:  # a pixel transparent in both shows nothing, whatever its RGB
        changed &= ~((array[..., 3] == 0) & (back[..., 3] == 0))
    if not changed.any():
        return
    levels = int(np.abs(back.astype(np.int16) - array)[changed].max())
    warn(f"{prefix}{format} holds {APPROXIMATE_FORMATS[format.upper()]}: {int(changed.sum())} of {changed.size} "
         f"pixels are stored with other values (up to {levels} levels off); .png stores the image exactly")


def png_bytes(color: np.ndarray) -> bytes:
    """Encode (H, W, 4|3) float colour or (H, W) gray as PNG bytes (deterministic)."""
    return image_bytes(color, "PNG")


def check_png_path(path) -> str:
    """``path`` as a string unless its extension names another image format than PNG (``.jpg``):
    OutputError pointing at :func:`save_image`."""
    path = output_path(path)
    extension = os.path.splitext(path)[1].lower()
    if extension and extension != ".png":
        from PIL import Image

        named = Image.registered_extensions().get(extension)
        if named is not None and named != "PNG":
            raise OutputError(f"{path}: the extension names {named}, but save_png writes PNG (use "
                              f"softraster.image_io.save_image for {named}, or a .png name)")
    return path


def save_png(color: np.ndarray, path, *, outputs: OutputSet | None = None) -> None:
    """Write colour (H, W, 4) float32 (row 0 = top) as an 8-bit PNG, atomically (into
    ``outputs``, an :class:`OutputSet`, when given). A file name whose extension names another
    image format (``.jpg``) is refused: see :func:`save_image`."""
    path = check_png_path(path)
    data = png_bytes(color)
    with joined(outputs) as out:
        out.write(path, data)


def save_image(color: np.ndarray, path, *, outputs: OutputSet | None = None) -> str:
    """Write colour as the 8-bit image format ``path``'s extension names (:func:`image_format`:
    .png, .jpg, .bmp, .tif, .webp, ...), atomically (into ``outputs`` when given); returns the
    format written."""
    format = image_format(path)
    data = image_bytes(color, format, path=path)
    with joined(outputs) as out:
        out.write(path, data)
    return format


def npz_bytes(arrays: dict) -> bytes:
    """An ``.npz`` (what np.load reads) of ``arrays`` {name: array}, compressed (deflate, level
    :data:`NPZ_COMPRESSION_LEVEL`) and byte for byte deterministic.

    np.savez_compressed takes each entry's date from the clock; here every entry has
    :data:`ZIP_DATE_TIME`, fixed permissions and the given order, so the same arrays always give
    the same bytes (golden files are content-addressed by them). ParameterError naming the array
    for object arrays (they would need pickle) and values that are no array.
    """
    if not isinstance(arrays, dict):
        raise ParameterError("arrays", "a dict {name: array}", type(arrays).__name__)
    checked = {}
    for name, array in arrays.items():
        try:
            value = np.ascontiguousarray(array)
        except (ValueError, TypeError) as error:
            raise ParameterError(f"array '{name}'", "an array of numbers (a rectangular, numeric array)",
                                 str(error).split("\n")[0]) from None
        if value.dtype.hasobject:
            raise ParameterError(f"array '{name}'", "an array of numbers, booleans or strings (object arrays "
                                 "cannot be saved: they would need pickle)", f"an array of {value.dtype.name}")
        checked[name] = value
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, mode="w", compression=zipfile.ZIP_DEFLATED,
                         compresslevel=NPZ_COMPRESSION_LEVEL) as archive:
        for name, array in checked.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_DATE_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # unix
            info.external_attr = 0o644 << 16
            payload = io.BytesIO()
            np.lib.format.write_array(payload, array, allow_pickle=False)
            archive.writestr(info, payload.getvalue(), compress_type=zipfile.ZIP_DEFLATED,
                             compresslevel=NPZ_COMPRESSION_LEVEL)
    return buffer.getvalue()


#: Why an arrays file must end in .npz (the message of :func:`check_extension`).
NPZ_WRITTEN_AS = "the arrays are written as a compressed NumPy .npz"


def save_arrays(path, *, outputs: OutputSet | None = None, **arrays: np.ndarray) -> None:
    """Write arrays to a compressed, deterministic ``.npz`` (:func:`npz_bytes`), atomically (into
    ``outputs`` when given). The name must end in .npz (OutputError otherwise); ParameterError
    when no array is given (an empty .npz holds nothing to read back)."""
    path = check_extension(output_path(path), ".npz", NPZ_WRITTEN_AS)
    if not arrays:
        raise ParameterError("arrays", "at least one array, by name: save_arrays(path, color=..., depth=...)",
                             "none")
    data = npz_bytes(arrays)
    with joined(outputs) as out:
        out.write(path, data)


def read_png(path) -> np.ndarray:
    """Read a PNG (or any image Pillow reads) as (H, W, C) uint8. ``path``: a file path or an
    open binary file; ParameterError for anything else. 16-bit gray is scaled to 8 bits
    (round(v 255 / 65535)); 32-bit integer or float images are an OutputError."""
    import struct

    from PIL import Image, UnidentifiedImageError

    if not hasattr(path, "read"):
        if isinstance(path, bytes):
            path = os.fsdecode(path)
        if not isinstance(path, (str, os.PathLike)):
            raise ParameterError("path", "an image file path (str or os.PathLike) or an open binary file",
                                 type(path).__name__)
        if not os.fspath(path):
            raise ParameterError("path", "an image file path, not an empty string")
        refuse_irregular_file(path, "an image file", OutputError)
    try:
        with warnings.catch_warnings():  # Pillow warns above 89 M pixels and refuses above twice that
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as image:
                sixteen = image.mode.startswith("I;16") or (image.mode == "I" and image.format == "PNG")
                if sixteen:  # 16-bit gray (Pillow before 10.3 opens a PNG's as "I"): scaled to 8 bits, not clipped
                    levels = np.asarray(image).astype(np.float64) * (255.0 / 65535.0)
                    gray = np.floor(levels + 0.5).astype(np.uint8)
                    return np.repeat(gray[..., None], 3, axis=2)
                if image.mode in ("I", "F"):  # 32-bit integer or float samples: no 8-bit scale to read them by
                    raise OutputError(f"{path}: a {'32-bit integer' if image.mode == 'I' else 'floating-point'} "
                                      "gray image; expected an image of 8 or 16 bits per channel")
                return np.asarray(image.convert("RGBA" if image.mode in ("RGBA", "LA", "P", "PA") else "RGB"))
    except OutputError:  # (an OSError too: said as it is)
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning) as error:
        raise OutputError(f"{path}: an image too large to read ({error})") from None
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError, EOFError, IndexError, struct.error) as error:
        # Pillow's plugins raise more than OSError for a malformed file: ValueError (a PPM cut short
        # in its header, a bad maxval, an SGI or FTEX header), SyntaxError, EOFError, struct.error
        raise OutputError(f"{path}: cannot be read as an image ({str(error) or type(error).__name__})") from None
