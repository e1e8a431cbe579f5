"""Golden folders on disk: the manifest and the content-addressed output files.

What a golden folder holds (docs/golden.md gives the format)::

    DIR/manifest.json                  written last, atomically: the only file that is ever replaced
    DIR/<name>.<sha256[:16]>.png       8-bit colour, GL's unorm conversion (image_io.to_unorm8)
    DIR/<name>.<sha256[:16]>.npz       color, depth, triangle_id, bary as rendered

This module reads and writes that: the manifest (:func:`read_manifest`, :func:`manifest_bytes`,
:func:`golden_file`), output names (:func:`output_file_name`), the stored arrays
(:func:`load_arrays`, :func:`framebuffer_from_arrays`), the folder itself (:func:`prepare_folder`,
:func:`folder_lock`, :func:`remove_unreferenced`, the cleanup of folders a failed run made) and
the scene sources (:func:`find_scene_files`, :func:`load_scenes`). It renders nothing.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import tempfile
import zipfile

import numpy as np

from .compare import scene_file_scenes
from .errors import GoldenError, OutputError, ParameterError, SceneError, checked_path, closest_name, shown
from .files import refuse_irregular_file
from .figures import list_scene_files, slug
from .framebuffer import ARRAY_RULES, Framebuffer
from .image_io import make_folder
from .scene import Scene, file_digest
from .version import __version__


#: The manifest's file name inside a golden folder.
MANIFEST_NAME = "manifest.json"


#: The manifest's ``format`` value: what says a JSON file is a golden manifest.
MANIFEST_FORMAT = "softraster-golden"


#: The manifest format this softraster writes; bump on any incompatible change.
FORMAT_VERSION = 1


#: The manifest format versions this softraster reads.
READABLE_FORMAT_VERSIONS = (1,)


#: The arrays of a golden .npz, in this order.
ARRAY_NAMES = ("color", "depth", "triangle_id", "bary")


#: Hex digits of the content hash in an output file name.
NAME_DIGITS = 16


#: Output file names: <slug>.<16 hex>.<png|npz>.
OUTPUT_PATTERN = re.compile(r"^[A-Za-z0-9_\-]+\.(?P<digest>[0-9a-f]{%d})\.(png|npz)$" % NAME_DIGITS)


#: Temporary files of ours that a killed run can leave behind: image_io.atomic_write's (SIGKILL,
#: or Ctrl-C in the instant between creating the file and guarding it) and the writability probe.
TEMP_PATTERN = re.compile(r"^\.tmp-(probe-.*|.+(\.[0-9a-f]{%d}\.(png|npz)|%s))$" % (NAME_DIGITS, re.escape(MANIFEST_NAME)))


BACKENDS = ("numpy", "gl")


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def load_arrays(path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file; GoldenError naming the file when it cannot be read."""
    path = checked_path(path, ".npz file", GoldenError)
    refuse_irregular_file(path, "an .npz file", GoldenError)
    try:
        with open(path, "rb") as handle:
            magic = handle.read(6)
        if not magic.startswith((b"PK\x03\x04", b"PK\x05\x06")):  # a zip (or an empty one); np.load reads a .npy as one array, anything else as a pickle
            what = "a single .npy array" if magic == b"\x93NUMPY" else "not a zip archive"
            raise GoldenError(f"{path}: cannot be read as an .npz ({what}; expected the zip archive of named "
                              "arrays that numpy.savez writes)")
        with np.load(path, allow_pickle=False) as archive:
            return {name: archive[name] for name in archive.files}
    except FileNotFoundError:
        raise GoldenError(f"{path}: no such file") from None
    except GoldenError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise GoldenError(f"{path}: cannot be read as an .npz ({error})") from None


def framebuffer_from_arrays(arrays: dict, source: str = "arrays") -> Framebuffer:
    """A Framebuffer from the four arrays of a golden .npz (``Framebuffer.arrays()``), with the
    optional ``object_id`` (a scene of several objects) and ``depth_code`` (a unorm depth buffer)."""
    if not isinstance(arrays, dict):
        raise ParameterError("arrays", "a dict {name: array} (softraster.golden.load_arrays)", type(arrays).__name__)
    missing = [name for name in ARRAY_NAMES if name not in arrays]
    if missing:
        raise GoldenError(f"{source}: lacks the array(s) {', '.join(missing)} (has {', '.join(sorted(arrays))})")
    arrays = {name: np.asarray(value) for name, value in arrays.items() if name in ARRAY_RULES}
    for name, array in arrays.items():
        if array.dtype.kind not in "biuf":  # strings, objects, complex numbers: no numbers to cast
            raise GoldenError(f"{source}: {name} must be real numbers, got {array.dtype}")
    types = {"color": np.float32, "depth": np.float32, "bary": np.float32, "triangle_id": np.int64,
             "object_id": np.int64, "depth_code": np.uint32}
    cast = {name: (array.astype(types[name], copy=False) if array.dtype.kind != "f" or types[name] == np.float32
                   else array) for name, array in arrays.items()}  # float ids stay float: refused below, not truncated
    info = {"objects": int(cast["object_id"].max(initial=-1)) + 1} if cast.get("object_id") is not None else {}
    try:  # the Framebuffer's own check of its shapes and types (framebuffer.check_arrays)
        return Framebuffer(info=info, **cast)
    except ParameterError as error:
        raise GoldenError(f"{source}: {error}") from None


def find_scene_files(sources) -> list[str]:
    """Scene files from files and folders (a folder: its ``*.toml`` files, not recursive), in
    the order given, each folder sorted by name; SceneError for what does not exist."""
    if isinstance(sources, (str, bytes, os.PathLike)):
        sources = [sources]
    if not isinstance(sources, (list, tuple)):
        raise SceneError(f"scene files: expected a path or a list of paths, got {type(sources).__name__}")
    files = []
    for source in sources:
        path = checked_path(source, "scene file or folder", SceneError)
        if os.path.isdir(path):
            found = list_scene_files(path)
            if not found:
                raise SceneError(f"{path}: a folder without scene files (.toml)")
            files += found
        elif os.path.isfile(path):
            files.append(path)
        else:
            raise SceneError(f"{path}: no such scene file or folder")
    if not files:
        raise SceneError("no scene files given")
    seen, unique = set(), []
    for path in files:
        key = os.path.realpath(path)
        if key not in seen:
            seen.add(key)
            unique.append(path)
    return unique


def output_file_name(name: str, digest: str, extension: str) -> str:
    return f"{slug(name)}.{digest[:NAME_DIGITS]}.{extension}"


def path_in_manifest(path: str, folder: str) -> str:
    """How the manifest names a scene file: relative to the golden folder, with "/"."""
    try:
        relative = os.path.relpath(os.path.abspath(path), os.path.abspath(folder))
    except ValueError:  # another drive (Windows)
        relative = os.path.abspath(path)
    return relative.replace(os.sep, "/")


def scene_file_path(scene_file: str, folder: str) -> str:
    """The scene file a manifest names (a path relative to the golden folder, with "/"), on this system."""
    return os.path.normpath(os.path.join(folder, scene_file.replace("/", os.sep)))


def json_parameters(scene: Scene) -> dict:
    """A scene's parameters as the manifest stores them (what JSON makes of them)."""
    return json.loads(json.dumps(scene.parameters()))


def manifest_path(folder) -> str:
    folder = checked_path(folder, "golden folder", GoldenError)
    return folder if os.path.basename(folder) == MANIFEST_NAME and not os.path.isdir(folder) else os.path.join(
        folder, MANIFEST_NAME)


def _hex64(value) -> bool:
    return isinstance(value, str) and re.fullmatch(r"[0-9a-f]{64}", value) is not None


def _safe_file_name(value) -> bool:
    return (isinstance(value, str) and value not in ("", ".", "..") and "/" not in value and "\\" not in value
            and os.sep not in value and "\0" not in value)


def read_manifest(folder) -> dict:
    """The validated manifest of a golden folder (or of the manifest.json path given).

    GoldenError: no manifest, unreadable, not JSON, not a golden manifest, an incompatible
    format version (saying which softraster made it), or a malformed scene entry.
    """
    given = checked_path(folder, "golden folder", GoldenError)
    if os.path.isfile(given) and os.path.basename(given) != MANIFEST_NAME:
        raise GoldenError(f"{given}: a file, not a golden folder (a folder holding {MANIFEST_NAME}) nor its "
                          f"{MANIFEST_NAME}")
    path = manifest_path(folder)
    where = os.path.dirname(path) or "."
    refuse_irregular_file(path, "a golden manifest", GoldenError)
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
    except FileNotFoundError:
        if not os.path.isdir(where):
            raise GoldenError(f"{where}: no such golden folder") from None
        raise GoldenError(f"{where}: no {MANIFEST_NAME}: not a golden folder (make one with "
                          f"'softraster golden generate SCENES --out GOLDEN_FOLDER', then check GOLDEN_FOLDER)") from None
    except NotADirectoryError:
        raise GoldenError(f"{where}: a file, not a golden folder") from None
    except OSError as error:
        raise GoldenError(f"{path}: cannot be read ({error.strerror})") from None
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise GoldenError(f"{path}: corrupt manifest: not valid JSON ({error})") from None
    except RecursionError:
        raise GoldenError(f"{path}: corrupt manifest: not valid JSON (nested too deeply)") from None
    except ValueError as error:  # an integer of more digits than Python converts
        raise GoldenError(f"{path}: corrupt manifest: not valid JSON ({error})") from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise GoldenError(f"{path}: not a softraster golden manifest (no \"format\": \"{MANIFEST_FORMAT}\")")
    version, made_by = data.get("format_version"), data.get("softraster_version", "an unknown version")
    if not isinstance(made_by, str):
        raise GoldenError(f"{path}: corrupt manifest: softraster_version must be a string, got {made_by!r}")
    if isinstance(version, bool) or not isinstance(version, int):
        raise GoldenError(f"{path}: corrupt manifest: format_version must be an integer, got {version!r}")
    if version not in READABLE_FORMAT_VERSIONS:
        readable = ", ".join(str(v) for v in READABLE_FORMAT_VERSIONS)
        advice = ("upgrade softraster to read it" if version > max(READABLE_FORMAT_VERSIONS)
                  else "regenerate it with 'softraster golden generate'")
        raise GoldenError(f"{path}: made by softraster {made_by} with manifest format version {version}; this "
                          f"softraster ({__version__}) reads format version {readable}: {advice}")
    scenes = data.get("scenes")
    if not isinstance(scenes, list):
        raise GoldenError(f"{path}: corrupt manifest: 'scenes' must be a list")
    if not scenes:  # golden generate never writes one: a check of it would pass, checking nothing
        raise GoldenError(f"{path}: corrupt manifest: 'scenes' is empty (a golden folder holds at least one scene)")
    names = set()
    for index, entry in enumerate(scenes, 1):
        problem = _entry_problem(entry)
        if problem:
            label = entry.get("name") if isinstance(entry, dict) and isinstance(entry.get("name"), str) else f"#{index}"
            raise GoldenError(f"{path}: corrupt manifest: scene {label}: {problem}")
        if entry["name"] in names:
            raise GoldenError(f"{path}: corrupt manifest: scene '{entry['name']}' appears twice")
        names.add(entry["name"])
    return data


def _entry_problem(entry) -> str | None:
    if not isinstance(entry, dict):
        return "not an object"
    for key, kind in (("name", str), ("scene_file", str), ("backend", str), ("renderer", str),
                      ("parameters", dict), ("outputs", dict)):
        if not isinstance(entry.get(key), kind):
            return f"'{key}' missing or not a {kind.__name__}"
    if not _hex64(entry.get("scene_sha256")):
        return "'scene_sha256' missing or not a sha256"
    if entry["backend"] not in BACKENDS:
        return f"unknown backend {entry['backend']!r}"
    for kind in ("png", "npz"):
        output = entry["outputs"].get(kind)
        if not isinstance(output, dict) or not _safe_file_name(output.get("file")) or not _hex64(output.get("sha256")):
            return f"outputs.{kind} must be {{\"file\": a file name in the folder, \"sha256\": ...}}"
        if not _count(output.get("bytes")):
            return (f"outputs.{kind}.bytes missing or not the file's size (a whole number >= 0): "
                    f"{shown(output.get('bytes'))!r}")
    if not _count(entry.get("covered_pixels")):
        return f"'covered_pixels' missing or not a whole number >= 0: {shown(entry.get('covered_pixels'))!r}"
    return None


def _count(value) -> bool:
    """Whether ``value`` is a JSON whole number >= 0 (not a bool, not a float)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def manifest_bytes(entries) -> bytes:
    """The manifest of ``entries`` as written: sorted JSON, scenes sorted by name, no timestamp."""
    data = {
        "format": MANIFEST_FORMAT,
        "format_version": FORMAT_VERSION,
        "softraster_version": __version__,
        "scenes": sorted(entries, key=lambda e: e["name"]),
    }
    try:
        return (json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n").encode("utf-8")
    except ValueError as error:
        raise GoldenError(f"a render parameter is not finite, cannot be stored ({error})") from None


def golden_file(folder, name: str, kind: str = "npz") -> str:
    """The path of scene ``name``'s stored ``kind`` ("png" or "npz") in a golden folder."""
    if kind not in ("png", "npz"):
        raise ParameterError("kind", "'png' or 'npz'", kind)
    if not isinstance(name, str):
        raise ParameterError("name", "a scene name of the manifest (str)", name)
    manifest = read_manifest(folder)
    for entry in manifest["scenes"]:
        if entry["name"] == name:
            return os.path.join(os.path.dirname(manifest_path(folder)), entry["outputs"][kind]["file"])
    names = [e["name"] for e in manifest["scenes"]]
    close = closest_name(name, names)
    hint = f"; did you mean '{close}'?" if close else f"; it has: {', '.join(names) or 'no scenes'}"
    raise GoldenError(f"{manifest_path(folder)}: no scene '{name}'{hint}")


def prepare_folder(out) -> str:
    """Create the output folder if needed (image_io.make_folder) and make sure files can be
    written there (OutputError)."""
    folder = make_folder(out, "golden folder")
    try:
        descriptor, probe = tempfile.mkstemp(prefix=".tmp-probe-", dir=folder)
        try:
            os.close(descriptor)
        finally:
            os.unlink(probe)
    except OSError as error:
        raise OutputError(f"{folder}: the golden folder is not writable ({getattr(error, 'strerror', None) or error})") from None
    return folder


@contextlib.contextmanager
def folder_lock(folder: str, exclusive: bool):
    """flock on the folder itself: one generate at a time, and no check while one writes."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no locking
        yield
        return
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        yield
        return
    try:
        try:
            fcntl.flock(descriptor, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
        except BlockingIOError:
            raise GoldenError(f"{folder}: in use by another 'softraster golden generate' (or a check while one "
                              f"runs); try again when it has finished") from None
        yield
    finally:
        os.close(descriptor)


def fsync_folder(folder: str) -> None:
    """Make a rename in ``folder`` durable (fsync of the folder; nothing where that is not possible)."""
    with contextlib.suppress(OSError, AttributeError):
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def _holds(path: str, digest) -> bool:
    """Whether the file ``path`` has the sha256 ``digest`` (a manifest's record of an output)."""
    try:
        return isinstance(digest, str) and file_digest(path) == digest
    except OSError:
        return False


def _content_addressed(path: str, name: str) -> bool:
    """Whether ``name`` (matching OUTPUT_PATTERN) really is a file of ours: its sha256 starts
    with the digits in its name (a user's file that merely looks like one is left alone)."""
    match = OUTPUT_PATTERN.match(name)
    if not match:
        return False
    try:
        return file_digest(path).startswith(match.group("digest"))
    except OSError:
        return False


def remove_unreferenced(folder: str, entries, previous: dict | None) -> list[str]:
    """Remove the output files no entry of ``entries`` names: those of the ``previous`` manifest
    whose content is still what it records (its sha256: a file a hand-edited manifest names, a
    scene file or a user's notes, is never removed), orphans of interrupted runs
    (content-addressed names, checked), and atomic_write's leftover temporary files of ours.
    Returns the names removed, sorted."""
    keep = {entry["outputs"][kind]["file"] for entry in entries for kind in ("png", "npz")}
    old = {}  # name -> the sha256 the previous manifest records for it
    if previous is not None:
        old = {entry["outputs"][kind]["file"]: entry["outputs"][kind].get("sha256")
               for entry in previous["scenes"] for kind in ("png", "npz")}
    removed = []
    for name in sorted(os.listdir(folder)):
        if name in keep or name == MANIFEST_NAME:
            continue
        path = os.path.join(folder, name)
        if not os.path.isfile(path) or os.path.islink(path):
            continue
        if (name in old and _holds(path, old[name])) or TEMP_PATTERN.match(name) or _content_addressed(path, name):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
                removed.append(name)
    return removed


def load_scenes(files) -> list[tuple[str, str, Scene, str | None]]:
    """(path, sha256, Scene, label) of each scene of the scene files: a plain scene file gives
    its scene (label None), a figure file each of its panels (:func:`softraster.compare.scene_file_scenes`:
    scenes named ``<figure>#<k>``, the panel's caption as label). Every problem is collected into
    one SceneError; two scenes of one name are a GoldenError."""
    loaded, problems = [], []
    for path in files:
        try:
            digest = file_digest(path)
            loaded += [(path, digest, scene, label) for label, scene in scene_file_scenes(path)]
        except SceneError as error:
            problems.append(str(error))
        except OSError as error:
            problems.append(f"{path}: cannot be read ({error.strerror})")
    if len(problems) == 1:
        raise SceneError(problems[0])
    if problems:
        raise SceneError(f"{len(problems)} scene(s) cannot be loaded:\n  " + "\n  ".join(problems))
    by_name = {}
    for path, _, scene, _ in loaded:
        if scene.name in by_name:
            raise GoldenError(f"two scenes are named '{scene.name}': {by_name[scene.name]} and {path} (scene names "
                              f"must be unique in a golden folder; set 'name' in one of them)")
        by_name[scene.name] = path
    return loaded


def _new_folders(path: str) -> list[str]:
    """The folders that creating ``path`` (with its parents) would create, deepest first."""
    created, current = [], os.path.abspath(path)
    while not os.path.exists(current):
        created.append(current)
        parent = os.path.dirname(current)
        if parent == current:
            break
        current = parent
    return created


def remove_new_folders(created: list[str]) -> None:
    """Undo the folders a failed run created (deepest first): each one is emptied of what this
    module writes (content-addressed outputs, temporary files; never a manifest or anyone else's
    file) and removed if that leaves it empty; a folder that still holds something stays."""
    for folder in created:
        if not os.path.isdir(folder) or os.path.exists(os.path.join(folder, MANIFEST_NAME)):
            return
        for name in os.listdir(folder):
            path = os.path.join(folder, name)
            if os.path.isfile(path) and not os.path.islink(path) and (
                    TEMP_PATTERN.match(name) or _content_addressed(path, name)):
                with contextlib.suppress(OSError):
                    os.unlink(path)
        try:
            os.rmdir(folder)
        except OSError:  # not empty: someone else's file, or a folder of theirs
            return


def removes_new_empty_folder(function):
    """generate(sources, out, ...) that, when it fails (an error, Ctrl-C, no OpenGL), removes
    the golden folder it created (:func:`remove_new_folders`); an existing folder and its
    goldens are never touched."""
    import functools

    @functools.wraps(function)
    def wrapper(sources, out, *args, **kwargs):
        created = _new_folders(os.fspath(out)) if isinstance(out, (str, os.PathLike)) else []
        try:
            return function(sources, out, *args, **kwargs)
        except BaseException:
            remove_new_folders(created)
            raise

    return wrapper
