"""Golden images: reference renders stored with a manifest, and the checks against them.

A golden folder ``DIR`` holds, per scene, an 8-bit PNG and an ``.npz`` of the float arrays, and
one ``DIR/manifest.json`` that says what made them (see docs/golden.md for the format)::

    DIR/manifest.json                  written last, atomically: the only file that is ever replaced
    DIR/<name>.<sha256[:16]>.png       8-bit colour, GL's unorm conversion (image_io.to_unorm8)
    DIR/<name>.<sha256[:16]>.npz       color, depth, triangle_id, bary as rendered

Output files are *content-addressed*: the 16 hex digits in the name are the start of the file's
own sha256. A regeneration therefore never overwrites a file that the current manifest points
to (a file of the same name has the same bytes): it writes the new files beside the old ones,
replaces the manifest in one rename, and only then removes the files no manifest points to. A
crash or Ctrl-C at any moment leaves the previous manifest and every file it names intact.

Everything written is deterministic: PNGs from PIL carry no time chunk (IHDR, IDAT, IEND only),
``.npz`` files are zip archives written here with a fixed entry date (:func:`npz_bytes`), and the
manifest is sorted JSON with no timestamp. Output bytes do not depend on ``jobs``.

Comparisons reuse softraster.compare (:func:`~softraster.compare.compare_framebuffers`, the
tolerance check :func:`~softraster.compare.tolerance_failures`, :func:`~softraster.compare.difference_image`
and :func:`~softraster.compare.heat_map`, :func:`~softraster.compare.json_ready`); this module adds
what a golden needs on top: loading PNG / npz / arrays as something comparable
(:func:`as_comparable`), tolerance profiles (:data:`TOLERANCE_PROFILES`, :func:`parse_tolerances`)
and the fraction of pixels over a threshold (:func:`image_failures`, the semantics of
:func:`softraster.testing.assert_matches_golden`).

Scene sources are scene files and folders of them (:func:`find_scene_files`); a figure file
gives one golden per panel (:func:`softraster.compare.scene_file_scenes`), named ``<figure>#<k>``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import hashlib
import io
import json
import math
import multiprocessing
import os
import re
import signal
import tempfile
import warnings
import zipfile
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

import numpy as np

from .compare import COVERAGE_MISMATCH_COLOR  # noqa: F401  (re-exported: golden users look for it here)
from .compare import MAX_PIXELS_IN_JSON, compare_framebuffers, difference_image, heat_map, json_ready
from .compare import scene_file_scenes, summary, tolerance_failures
from .compare import DEFAULT_TOLERANCE, TOLERANCE_PROFILES, image_framebuffer, metric_keys, parse_tolerances  # noqa: F401
from .errors import GLUnavailableError, GoldenError, OutputError, ParameterError, SceneError, SoftrasterError
from .errors import SoftrasterWarning
from .figures import list_scene_files, slug
from .framebuffer import Framebuffer
from .image_io import ZIP_DATE_TIME, atomic_write, make_folder, npz_bytes, png_bytes, read_png, save_png, to_unorm8  # noqa: F401
from .scene import Scene, file_digest
from .version import __version__

# heat_map, json_ready, slug, COVERAGE_MISMATCH_COLOR and MAX_PIXELS_IN_JSON are defined once, in
# softraster.compare and softraster.figures, and importable from here too.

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

def _version() -> str:
    return __version__


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# --- deterministic files -----------------------------------------------------------------------


def load_arrays(path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file; GoldenError naming the file when it cannot be read."""
    path = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {name: archive[name] for name in archive.files}
    except FileNotFoundError:
        raise GoldenError(f"{path}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise GoldenError(f"{path}: cannot be read as an .npz ({error})") from None


def framebuffer_from_arrays(arrays: dict, source: str = "arrays") -> Framebuffer:
    """A Framebuffer from the four arrays of a golden .npz (``Framebuffer.arrays()``), with the
    optional ``object_id`` (a scene of several objects) and ``depth_code`` (a unorm depth buffer)."""
    missing = [name for name in ARRAY_NAMES if name not in arrays]
    if missing:
        raise GoldenError(f"{source}: lacks the array(s) {', '.join(missing)} (has {', '.join(sorted(arrays))})")
    color, depth = np.asarray(arrays["color"]), np.asarray(arrays["depth"])
    triangle_id, bary = np.asarray(arrays["triangle_id"]), np.asarray(arrays["bary"])
    if depth.ndim != 2 or color.shape != depth.shape + (4,) or triangle_id.shape != depth.shape or (
        bary.shape != depth.shape + (3,)
    ):
        raise GoldenError(f"{source}: inconsistent array shapes: color {color.shape}, depth {depth.shape}, "
                          f"triangle_id {triangle_id.shape}, bary {bary.shape}")
    extra = {}
    for name, dtype in (("object_id", np.int64), ("depth_code", np.uint32)):  # issue 14's optional arrays
        if name in arrays:
            value = np.asarray(arrays[name])
            if value.shape != depth.shape or value.dtype.kind not in "iu":
                raise GoldenError(f"{source}: {name} must be integers of shape {depth.shape}, got {value.dtype} "
                                  f"{value.shape}")
            extra[name] = value.astype(dtype, copy=False)
    info = {"objects": int(extra["object_id"].max(initial=-1)) + 1} if "object_id" in extra else {}
    return Framebuffer(color=color.astype(np.float32, copy=False), depth=depth.astype(np.float32, copy=False),
                       triangle_id=triangle_id.astype(np.int64, copy=False), bary=bary.astype(np.float32, copy=False),
                       info=info, **extra)


# --- comparing anything with anything ----------------------------------------------------------


@dataclass(frozen=True)
class Comparable:
    """Something to compare: a full Framebuffer (``kind`` "arrays") or colour only ("image").

    color: (H, W, 4) float32 for images (alpha 1 where the source had none);
    eight_bit: the colour is 8-bit (a PNG or a uint8 array); channels: 3 or 4 in the source.
    """

    kind: str
    source: str
    framebuffer: Framebuffer | None = None
    color: np.ndarray | None = None
    eight_bit: bool = False
    channels: int = 4

    @property
    def rgba(self) -> np.ndarray:
        return self.framebuffer.color if self.framebuffer is not None else self.color

    @property
    def size(self) -> tuple[int, int]:
        height, width = self.rgba.shape[:2]
        return width, height


def _color_comparable(color, source: str) -> Comparable:
    array = np.asarray(color)
    if array.ndim == 2:
        array = array[..., None].repeat(3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4) or array.shape[0] < 1 or array.shape[1] < 1:
        raise ParameterError(source, "an (H, W, 4), (H, W, 3) or (H, W) image", array.shape)
    channels = array.shape[2]
    eight_bit = array.dtype == np.uint8
    if eight_bit:
        rgba = array.astype(np.float32) / np.float32(255.0)
    elif np.issubdtype(array.dtype, np.floating):
        rgba = array.astype(np.float32)
    else:
        raise ParameterError(source, "a float or uint8 image", array.dtype)
    if channels == 3:
        rgba = np.concatenate([rgba, np.ones(rgba.shape[:2] + (1,), np.float32)], axis=2)
    return Comparable(kind="image", source=source, color=rgba, eight_bit=eight_bit, channels=channels)


def as_comparable(item, source: str | None = None) -> Comparable:
    """A Framebuffer, an (H, W, 3|4) float or uint8 array, a PNG path or an .npz path -> Comparable.

    An .npz with the four arrays of a softraster Framebuffer is compared as arrays; an .npz
    with only ``color`` as an image.
    """
    if isinstance(item, Comparable):
        return item
    if isinstance(item, Framebuffer):
        return Comparable(kind="arrays", source=source or "framebuffer", framebuffer=item)
    if isinstance(item, (str, os.PathLike)):
        path = os.fspath(item)
        source = path  # a file is named by its path
        if not os.path.exists(path):
            raise GoldenError(f"{path}: no such file")
        if path.lower().endswith(".npz"):
            arrays = load_arrays(path)
            if all(name in arrays for name in ARRAY_NAMES):
                return Comparable(kind="arrays", source=source, framebuffer=framebuffer_from_arrays(arrays, path))
            if "color" in arrays:
                return _color_comparable(arrays["color"], source)
            raise GoldenError(f"{path}: an .npz without a 'color' array (has {', '.join(sorted(arrays)) or 'nothing'})")
        try:
            return _color_comparable(read_png(path), source)
        except OutputError as error:
            raise GoldenError(str(error)) from None
    if isinstance(item, np.ndarray):
        return _color_comparable(item, source or "array")
    raise ParameterError(source or "image", "a Framebuffer, an (H, W, 4) array, or the path of a PNG or .npz",
                         type(item).__name__)


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` measured.

    kind: "arrays" (two Framebuffers: every metric of compare_framebuffers means what it says)
    or "image" (colour only: coverage, ids, depth and bary metrics are not measured);
    eight_bit: the colours were compared as 8-bit levels (one side was 8-bit);
    metrics: compare_framebuffers(reference, candidate);
    difference: (H, W) float64, the largest |colour difference| over the channels compared, per
    pixel (levels / 255 for 8-bit comparisons; NaN counts as a difference);
    coverage_mismatch: (H, W) bool (all False for images).
    """

    kind: str
    eight_bit: bool
    reference: str
    candidate: str
    size: tuple
    metrics: dict
    difference: np.ndarray
    coverage_mismatch: np.ndarray

    @property
    def max_abs(self) -> float:
        """Largest per-pixel colour difference over all pixels."""
        values = np.nan_to_num(self.difference, nan=np.inf)
        return float(values.max()) if values.size else 0.0

    def differing_count(self, max_abs: float = 0.0) -> int:
        """How many pixels have a colour that differs by more than ``max_abs`` (NaN differs)."""
        return int(np.count_nonzero(~(self.difference <= max_abs)))

    def differing_fraction(self, max_abs: float = 0.0) -> float:
        """Fraction of the pixels whose colour differs by more than ``max_abs``."""
        return self.differing_count(max_abs) / self.difference.size


def compare(reference, candidate) -> Comparison:
    """Compare ``candidate`` with ``reference`` (each anything :func:`as_comparable` takes).

    Two Framebuffers (or softraster .npz files) are compared as arrays. Otherwise the colours
    are compared, as 8-bit levels when either side is 8-bit (a PNG: the float side goes through
    GL's unorm conversion first), on RGB only when either side has no alpha. Sizes must agree
    (ComparisonError otherwise).
    """
    from .errors import ComparisonError

    ref, cand = as_comparable(reference, "reference"), as_comparable(candidate, "candidate")
    if ref.size != cand.size:
        raise ComparisonError(f"{cand.source} is {cand.size[0]}x{cand.size[1]} but {ref.source} is "
                              f"{ref.size[0]}x{ref.size[1]}")
    width, height = ref.size
    if ref.kind == "arrays" and cand.kind == "arrays":
        metrics = compare_framebuffers(ref.framebuffer, cand.framebuffer)
        difference = difference_image(ref.framebuffer.color, cand.framebuffer.color)
        mismatch = ref.framebuffer.coverage != cand.framebuffer.coverage
        return Comparison("arrays", False, ref.source, cand.source, (width, height), metrics, difference, mismatch)
    eight_bit = ref.eight_bit or cand.eight_bit
    colors = []
    for side in (ref, cand):
        color = side.rgba
        if eight_bit:
            color = to_unorm8(color).astype(np.float32) / np.float32(255.0)
        else:
            color = color.astype(np.float32)
        if ref.channels == 3 or cand.channels == 3:
            color = np.concatenate([color[..., :3], np.ones(color.shape[:2] + (1,), np.float32)], axis=2)
        colors.append(color)
    metrics = compare_framebuffers(image_framebuffer(colors[0]), image_framebuffer(colors[1]))
    difference = difference_image(colors[0], colors[1], eight_bit)  # 8-bit: whole levels, exactly
    mismatch = np.zeros((height, width), bool)
    return Comparison("image", eight_bit, ref.source, cand.source, (width, height), metrics, difference, mismatch)


def image_failures(comparison: Comparison, max_abs: float = 0.0, max_differing_fraction: float = 0.0,
                   ssim_min: float | None = None) -> list[str]:
    """The image tolerance of :func:`softraster.testing.assert_matches_golden`, as readable lines.

    A pixel *differs* when its colour differs by more than ``max_abs`` in some channel (colours
    in [0, 1]; an 8-bit level is 1/255). The comparison passes when at most
    ``max_differing_fraction`` of the pixels differ and, if ``ssim_min`` is given, the SSIM is
    at least ``ssim_min``. With the defaults (0, 0, None) the images must be identical.
    """
    for name, value in (("max_abs", max_abs), ("max_differing_fraction", max_differing_fraction)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
            raise ParameterError(name, "a number >= 0", value)
    failures = []
    count = comparison.differing_count(max_abs)
    fraction = count / comparison.difference.size
    if fraction > max_differing_fraction:
        failures.append(f"{count} of {comparison.difference.size} pixels ({fraction:.4%}) differ by more than "
                        f"max_abs={max_abs:.6g} (allowed: {max_differing_fraction:.4%}); largest difference "
                        f"{levels_text(comparison.max_abs, comparison.eight_bit)}")
    if ssim_min is not None:
        ssim = comparison.metrics.get("ssim")
        if ssim is None:
            failures.append(f"SSIM not measurable (scikit-image missing or an image under 3 pixels wide); "
                            f"ssim_min={ssim_min} cannot be checked")
        elif not ssim >= ssim_min:
            failures.append(f"SSIM {ssim:.6f} < ssim_min={ssim_min}")
    return failures


def levels_text(value: float, eight_bit: bool) -> str:
    """A colour difference as text: the value and its 8-bit levels ("inf (NaN colour)" for inf)."""
    if math.isinf(value):
        return "inf (NaN colour)"
    if eight_bit:
        return f"{value:.6g} ({int(round(value * 255))} levels)"
    return f"{value:.6g} ({value * 255:.3g} levels)"


def save_heat_map(comparison: Comparison, path, scale: float | None = None) -> float:
    """Write the heat map (:func:`softraster.compare.heat_map`) of ``comparison`` as a PNG,
    atomically; returns the scale used."""
    image, used = heat_map(comparison.difference, scale, comparison.coverage_mismatch)
    save_png(image, path)
    return used


# --- scenes ------------------------------------------------------------------------------------


def find_scene_files(sources) -> list[str]:
    """Scene files from files and folders (a folder: its ``*.toml`` files, not recursive), in
    the order given, each folder sorted by name; SceneError for what does not exist."""
    if isinstance(sources, (str, os.PathLike)):
        sources = [sources]
    files = []
    for source in sources:
        path = os.fspath(source)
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


def _relative(path: str, folder: str) -> str:
    try:
        relative = os.path.relpath(os.path.abspath(path), os.path.abspath(folder))
    except ValueError:  # another drive (Windows)
        relative = os.path.abspath(path)
    return relative.replace(os.sep, "/")


def _resolve(scene_file: str, folder: str) -> str:
    return os.path.normpath(os.path.join(folder, scene_file.replace("/", os.sep)))


def _json_parameters(scene: Scene) -> dict:
    return json.loads(json.dumps(scene.parameters()))


# --- manifest ----------------------------------------------------------------------------------


def manifest_path(folder) -> str:
    folder = os.fspath(folder)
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
    given = os.fspath(folder)
    if os.path.isfile(given) and os.path.basename(given) != MANIFEST_NAME:
        raise GoldenError(f"{given}: a file, not a golden folder (a folder holding {MANIFEST_NAME}) nor its "
                          f"{MANIFEST_NAME}")
    path = manifest_path(folder)
    where = os.path.dirname(path) or "."
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
    except FileNotFoundError:
        if not os.path.isdir(where):
            raise GoldenError(f"{where}: no such golden folder") from None
        raise GoldenError(f"{where}: no {MANIFEST_NAME}: not a golden folder (make one with "
                          f"'softraster golden generate SCENES --out {where}')") from None
    except NotADirectoryError:
        raise GoldenError(f"{where}: a file, not a golden folder") from None
    except OSError as error:
        raise GoldenError(f"{path}: cannot be read ({error.strerror})") from None
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise GoldenError(f"{path}: corrupt manifest: not valid JSON ({error})") from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise GoldenError(f"{path}: not a softraster golden manifest (no \"format\": \"{MANIFEST_FORMAT}\")")
    version, made_by = data.get("format_version"), data.get("softraster_version", "an unknown version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise GoldenError(f"{path}: corrupt manifest: format_version must be an integer, got {version!r}")
    if version not in READABLE_FORMAT_VERSIONS:
        readable = ", ".join(str(v) for v in READABLE_FORMAT_VERSIONS)
        advice = ("upgrade softraster to read it" if version > max(READABLE_FORMAT_VERSIONS)
                  else "regenerate it with 'softraster golden generate'")
        raise GoldenError(f"{path}: made by softraster {made_by} with manifest format version {version}; this "
                          f"softraster ({_version()}) reads format version {readable}: {advice}")
    scenes = data.get("scenes")
    if not isinstance(scenes, list):
        raise GoldenError(f"{path}: corrupt manifest: 'scenes' must be a list")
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
    return None


def manifest_bytes(entries) -> bytes:
    """The manifest of ``entries`` as written: sorted JSON, scenes sorted by name, no timestamp."""
    data = {
        "format": MANIFEST_FORMAT,
        "format_version": FORMAT_VERSION,
        "softraster_version": _version(),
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
    manifest = read_manifest(folder)
    for entry in manifest["scenes"]:
        if entry["name"] == name:
            return os.path.join(os.path.dirname(manifest_path(folder)), entry["outputs"][kind]["file"])
    names = [e["name"] for e in manifest["scenes"]]
    close = difflib.get_close_matches(name, names, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else f"; it has: {', '.join(names) or 'no scenes'}"
    raise GoldenError(f"{manifest_path(folder)}: no scene '{name}'{hint}")


# --- folders: writability, locking, cleanup ----------------------------------------------------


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


def _fsync_folder(folder: str) -> None:
    with contextlib.suppress(OSError, AttributeError):
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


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
    """Remove the output files no entry of ``entries`` names: those of the ``previous`` manifest,
    orphans of interrupted runs (content-addressed names, checked), and atomic_write's leftover
    temporary files of ours. Returns the names removed, sorted."""
    keep = {entry["outputs"][kind]["file"] for entry in entries for kind in ("png", "npz")}
    old = set()
    if previous is not None:
        old = {entry["outputs"][kind]["file"] for entry in previous["scenes"] for kind in ("png", "npz")}
    removed = []
    for name in sorted(os.listdir(folder)):
        if name in keep or name == MANIFEST_NAME:
            continue
        path = os.path.join(folder, name)
        if not os.path.isfile(path) or os.path.islink(path):
            continue
        if name in old or TEMP_PATTERN.match(name) or _content_addressed(path, name):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
                removed.append(name)
    return removed


# --- running over scenes, in parallel ----------------------------------------------------------


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C reaches the whole process group; the parent handles it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool_context():
    """forkserver where there is one (workers do not inherit the parent's locks or GL context),
    preloaded with this module so a worker starts in milliseconds; spawn elsewhere."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["softraster.golden"])
        return context
    return multiprocessing.get_context("spawn")


class ProcessExecutor:
    """Runs golden tasks on this machine: in this process (``jobs`` 1) or on a pool of ``jobs``
    processes. Its workers share the caller's file system (``shares_files``). The other executor is
    softraster.golden_cluster.DaskExecutor (``--scheduler``); :func:`task_executor` makes either."""

    shares_files = True

    def __init__(self, jobs: int = 1):
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ParameterError("jobs", "an integer >= 1", jobs)
        self.jobs = jobs
        self.workers = jobs

    def describe(self) -> dict:
        return {"executor": "processes", "scheduler": None, "workers": self.jobs}

    def __enter__(self) -> "ProcessExecutor":
        return self

    def __exit__(self, *exception) -> None:
        self.close()

    def close(self) -> None:
        """Nothing to release: a pool lives only while :meth:`map` runs."""

    def map(self, function, tasks: list, labels=None):
        """Yield ``(index, function(tasks[index]))`` as each task finishes. On a pool, Ctrl-C (or
        the caller closing the generator) cancels what has not started and stops the workers; a
        worker that dies is a GoldenError."""
        if self.jobs == 1 or len(tasks) <= 1:
            for index, task in enumerate(tasks):
                yield index, function(task)
            return
        executor = ProcessPoolExecutor(max_workers=min(self.jobs, len(tasks)), mp_context=_pool_context(),
                                       initializer=_ignore_sigint)
        try:
            pending = {executor.submit(function, task): index for index, task in enumerate(tasks)}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    index = pending.pop(future)
                    yield index, future.result()
        except BaseException as error:
            executor.shutdown(wait=False, cancel_futures=True)
            for process in list((getattr(executor, "_processes", None) or {}).values()):
                with contextlib.suppress(Exception):
                    process.terminate()
                    process.join(5)
            if isinstance(error, BrokenProcessPool):
                raise GoldenError(f"a worker process died abruptly (killed, out of memory, or a crash in a library) "
                                  f"while running {len(tasks)} task(s) on {self.jobs} processes; the golden folder's "
                                  f"manifest was not changed ({error})") from None
            raise
        executor.shutdown(wait=True)


def task_executor(jobs: int = 1, scheduler: str | None = None):
    """Where golden tasks run: :class:`ProcessExecutor` (``jobs`` processes on this machine), or with
    ``scheduler`` (``tcp://HOST:PORT`` of a running Dask scheduler, ``local`` or ``local:N``) a
    softraster.golden_cluster.DaskExecutor connected to it (the ``dask`` extra; GoldenError naming
    the address when it cannot be reached). A context manager."""
    if scheduler is None:
        return ProcessExecutor(jobs)
    if jobs != 1:
        raise ParameterError("jobs", "1 (the default) with a scheduler: the cluster's workers run the tasks", jobs)
    from .golden_cluster import connect

    return connect(scheduler)


def run_tasks(function, tasks: list, jobs: int = 1, progress=None, labels=None, *, executor=None, finish=None):
    """``[finish(i, function(task)) for i, task in enumerate(tasks)]`` in the order of ``tasks``,
    ``function`` running on ``executor`` (default ``ProcessExecutor(jobs)``) and ``finish`` (default:
    the result as it is) here, as each result arrives; ``progress`` (a ProgressBar) advances as each
    task finishes. Ctrl-C cancels what has not started and stops the workers, then re-raises
    KeyboardInterrupt."""
    executor = ProcessExecutor(jobs) if executor is None else executor
    labels = labels or [str(i) for i in range(len(tasks))]
    results = [None] * len(tasks)
    if progress is not None:
        progress.total = len(tasks)  # known here (a figure file is several scenes), not by the caller
    with contextlib.closing(executor.map(function, tasks, labels)) as finished:
        for index, result in finished:
            results[index] = result if finish is None else finish(index, result)
            if progress is not None:
                progress.step(labels[index])
    return results


# --- generate ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class GenerateResult:
    """What :func:`generate` did: the ``folder``, its ``manifest`` path, the manifest ``entries``
    (sorted by name), the files ``written`` and ``removed`` (names in the folder)."""

    folder: str
    manifest: str
    entries: list
    written: list = field(default_factory=list)
    removed: list = field(default_factory=list)


def _write_output(folder: str, name: str, data: bytes, digest: str) -> bool:
    """Write ``data`` to folder/name atomically unless that file already holds it; whether it wrote."""
    path = os.path.join(folder, name)
    with contextlib.suppress(OSError):
        if os.path.getsize(path) == len(data) and file_digest(path) == digest:
            return False
    with atomic_write(path) as stream:  # the permissions of a plain new file, as committed files should have
        stream.write(data)
    return True


def render_golden(scene: Scene, backend: str = "numpy") -> tuple[Framebuffer, list[str]]:
    """Render ``scene`` for a golden; returns the Framebuffer and the SoftrasterWarnings' messages."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SoftrasterWarning)
        framebuffer = scene.render(backend=backend)
    messages = sorted({str(w.message) for w in caught if issubclass(w.category, SoftrasterWarning)})
    for warning in caught:
        if not issubclass(warning.category, SoftrasterWarning):
            warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    return framebuffer, messages


def _generate_one(task: dict) -> dict:
    """Render one scene and encode its PNG and npz (worker function: it writes nothing). Returns
    its manifest entry and ``files`` [(name, bytes, sha256)], which :func:`_store_outputs` writes
    in the calling process."""
    scene, backend = task["scene"], task["backend"]
    framebuffer, messages = render_golden(scene, backend)
    outputs, files = {}, []
    for kind, data in (("png", png_bytes(framebuffer.color)), ("npz", npz_bytes(framebuffer.arrays()))):
        digest = sha256_bytes(data)
        name = output_file_name(scene.name, digest, kind)
        files.append((name, data, digest))
        outputs[kind] = {"file": name, "sha256": digest, "bytes": len(data)}
    info = framebuffer.info
    entry = {
        "name": scene.name,
        "scene_file": task["scene_file"],
        "scene_sha256": task["scene_sha256"],
        "backend": backend,
        "renderer": str(info.get("renderer", backend)),
        "softraster_version": _version(),
        "parameters": _json_parameters(scene),
        "outputs": outputs,
        "covered_pixels": int(np.count_nonzero(framebuffer.coverage)),
        "warnings": messages,
    }
    if task.get("label") is not None:  # a figure panel: its caption (check finds it by name)
        entry["label"] = task["label"]
    if backend == "gl":
        entry["gl"] = {"version": str(info.get("gl_version", "")), "vendor": str(info.get("gl_vendor", "")),
                       "mode": str(info.get("mode", ""))}
    return {"entry": entry, "files": files}


def _store_outputs(folder: str, result: dict) -> dict:
    """Write the files of a :func:`_generate_one` result into ``folder`` (content-addressed, each
    atomically, skipping a file that already holds them); its entry and the names ``written``."""
    written = [name for name, data, digest in result["files"] if _write_output(folder, name, data, digest)]
    return {"entry": result["entry"], "written": written}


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


def _removes_new_empty_folder(function):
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


@_removes_new_empty_folder
def generate(sources, out, *, backend: str = "numpy", jobs: int = 1, merge: bool = False, force: bool = False,
             progress=None, scheduler: str | None = None, executor=None) -> GenerateResult:
    """Render every scene of ``sources`` (scene files or folders of them; a figure file: each of its
    panels, see :func:`load_scenes`) into the golden folder ``out``.

    Writes each scene's PNG and npz under content-addressed names, then the manifest (last, in one
    rename), then removes the files no longer referenced. ``merge``: keep the entries of the
    existing manifest for scenes not rendered now. An existing manifest that cannot be read (or
    is of an incompatible version) is an error unless ``force``, which replaces it.

    The scenes render on ``jobs`` processes, or on the Dask cluster of ``scheduler`` (see
    :func:`task_executor`), or on an open ``executor`` (:func:`task_executor`'s); the bytes written
    are the same on all of them. Only this process writes into ``out``.
    """
    if backend not in BACKENDS:
        raise ParameterError("backend", "'numpy' or 'gl'", backend)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ParameterError("jobs", "an integer >= 1", jobs)
    if executor is None and scheduler is not None:  # connect first: an unreachable scheduler writes nothing
        with task_executor(jobs, scheduler) as executor:
            return generate(sources, out, backend=backend, merge=merge, force=force, progress=progress,
                            executor=executor)
    loaded = load_scenes(find_scene_files(sources))
    folder = prepare_folder(out)
    with folder_lock(folder, exclusive=True):
        previous = None
        if os.path.exists(os.path.join(folder, MANIFEST_NAME)):
            try:
                previous = read_manifest(folder)
            except GoldenError as error:
                if not force:
                    raise GoldenError(f"{error} (the folder's current goldens; pass --force / force=True to "
                                      f"replace them)") from None
        tasks = [{"scene": scene, "label": label, "backend": backend,
                  "scene_file": _relative(path, folder), "scene_sha256": digest}
                 for path, digest, scene, label in loaded]
        results = run_tasks(_generate_one, tasks, jobs, progress, [scene.name for _, _, scene, _ in loaded],
                            executor=executor, finish=lambda index, result: _store_outputs(folder, result))
        entries = {result["entry"]["name"]: result["entry"] for result in results}
        if merge and previous is not None:
            for entry in previous["scenes"]:
                entries.setdefault(entry["name"], entry)
        ordered = sorted(entries.values(), key=lambda e: e["name"])
        data = manifest_bytes(ordered)
        path = os.path.join(folder, MANIFEST_NAME)
        with atomic_write(path) as stream:
            stream.write(data)
        _fsync_folder(folder)
        removed = remove_unreferenced(folder, ordered, previous)
        written = sorted(name for result in results for name in result["written"])
    return GenerateResult(folder=folder, manifest=path, entries=ordered, written=written, removed=removed)


# --- check -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CheckReport:
    """What :func:`check` found: ``scenes`` (one dict per manifest entry, manifest order: name,
    scene_file, backend, renderer, passed, failures [{kind, message}], metrics or None),
    the manifest's ``format_version`` and ``made_by`` (softraster version), the ``tolerances``."""

    folder: str
    format_version: int
    made_by: str
    tolerances: dict
    scenes: list

    @property
    def passed(self) -> bool:
        return all(scene["passed"] for scene in self.scenes)

    @property
    def failed(self) -> list:
        return [scene for scene in self.scenes if not scene["passed"]]

    def to_json(self) -> dict:
        return json_ready({
            "folder": self.folder, "format_version": self.format_version, "made_by": self.made_by,
            "checked_by": _version(), "tolerances": self.tolerances, "passed": self.passed,
            "summary": {"scenes": len(self.scenes), "passed": len(self.scenes) - len(self.failed),
                        "failed": len(self.failed)},
            "scenes": self.scenes,
        }, MAX_PIXELS_IN_JSON)


def _flatten(value, path: str = "") -> dict:
    """{path: leaf value} of nested dicts and lists: 'camera.eye[2]', 'lights[0].color[1]'."""
    if isinstance(value, dict) and value:
        flat = {}
        for key, item in value.items():
            flat.update(_flatten(item, f"{path}.{key}" if path else str(key)))
        return flat
    if isinstance(value, list) and value:
        flat = {}
        for index, item in enumerate(value):
            flat.update(_flatten(item, f"{path}[{index}]"))
        return flat
    return {path: value}


#: Characters of a value shown in a parameter change before it is cut (with its length said).
CHANGE_VALUE_CHARS = 160


def parameter_changes(stored: dict, current: dict) -> list[str]:
    """'path: stored -> current' for every render parameter that differs: the full path of the
    leaf that changed (``lights[0].position[1]``, ``mesh``) and both values, sorted by path;
    a list that changed length is one change of the whole list."""
    old, new = _flatten(stored), _flatten(current)
    absent = object()
    changes, whole_lists = [], set()
    for key in sorted(set(old) | set(new)):
        before, after = old.get(key, absent), new.get(key, absent)
        if before == after:
            continue
        if before is absent or after is absent:  # a list or table that grew or shrank: show it whole
            top = re.split(r"\[\d+\]", key, maxsplit=1)[0] if "[" in key else key.rsplit(".", 1)[0]
            if top and top != key:
                if top not in whole_lists:
                    whole_lists.add(top)
                    changes.append(f"{top}: {_shown(_lookup(stored, top))} -> {_shown(_lookup(current, top))}")
                continue
        changes.append(f"{key}: {_shown(before)} -> {_shown(after)}")
    return changes


def _lookup(data, path: str):
    value = data
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        try:
            value = value[int(part[1:-1])] if part.startswith("[") else value[part]
        except (KeyError, IndexError, TypeError, ValueError):
            return "<absent>"
    return value


def _shown(value) -> str:
    if value is None or (isinstance(value, str) and value == "<absent>"):
        return "<absent>"
    text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    if len(text) <= CHANGE_VALUE_CHARS:
        return text
    return f"{text[:CHANGE_VALUE_CHARS - 20]}...{text[-12:]} ({len(text)} characters)"


def entry_scene(scene_file: str, name: str, scenes: list | None = None) -> Scene:
    """The scene of a manifest entry: the scene of a plain scene file, or the panel named ``name``
    of a figure file (SceneError when the figure has no such panel any more). scenes: the file's
    :func:`softraster.compare.scene_file_scenes`, when loaded already (None: load it)."""
    if scenes is None:
        scenes = scene_file_scenes(scene_file)
    if len(scenes) == 1 and scenes[0][0] is None:
        return scenes[0][1]
    for _, scene in scenes:
        if scene.name == name:
            return scene
    names = ", ".join(scene.name for _, scene in scenes)
    raise SceneError(f"{scene_file}: a figure file without the panel '{name}' (its panels: {names})")


def _check_one(task: dict) -> dict:
    """Check one manifest entry (worker function): scene file, stored outputs, re-render, metrics."""
    entry, folder, tolerances = task["entry"], task["folder"], task["tolerances"]
    backend = task["backend"] or entry["backend"]
    failures = []

    def fail(kind, message):
        failures.append({"kind": kind, "message": message})

    result = {"name": entry["name"], "scene_file": entry["scene_file"], "backend": backend,
              "renderer": entry["renderer"], "passed": False, "failures": failures, "metrics": None}
    scene_path = _resolve(entry["scene_file"], folder)
    scene = None
    if not os.path.isfile(scene_path):
        fail("scene_missing", f"scene file missing: {scene_path}")
    else:
        digest = file_digest(scene_path)
        if digest != entry["scene_sha256"]:
            fail("scene_changed", f"scene file changed: {scene_path} (sha256 {entry['scene_sha256'][:12]}... in the "
                                  f"manifest, {digest[:12]}... now)")
        if task.get("scene") is not None:  # loaded by check(), once per scene file
            scene = task["scene"]
        elif task.get("scene_error") is not None:
            fail("scene_error", f"scene cannot be loaded: {task['scene_error']}")
        else:
            try:
                scene = entry_scene(scene_path, entry["name"])
            except SoftrasterError as error:
                fail("scene_error", f"scene cannot be loaded: {error}")
    stored = None
    for kind in ("png", "npz"):
        output = entry["outputs"][kind]
        path = os.path.join(folder, output["file"])
        if not os.path.isfile(path):
            fail("output_missing", f"stored output missing: {path}")
            continue
        digest = file_digest(path)
        if digest != output["sha256"]:
            fail("output_changed", f"stored output changed: {path} (sha256 {digest[:12]}..., the manifest says "
                                   f"{output['sha256'][:12]}...)")
        elif kind == "npz":
            try:
                stored = framebuffer_from_arrays(load_arrays(path), path)
            except GoldenError as error:
                fail("output_corrupt", str(error))
    if scene is not None:
        changes = parameter_changes(entry["parameters"], _json_parameters(scene))
        if changes:
            shown = "; ".join(changes[:6]) + (f"; ... ({len(changes)} in all)" if len(changes) > 6 else "")
            fail("parameters_changed", f"render parameters changed: {shown}")
        if stored is not None:
            try:
                measured = _measured(task, scene, backend, stored)  # re-render and compare
            except GLUnavailableError as error:
                fail("render_error", f"cannot render with backend {backend}: {error}")
            except SoftrasterError as error:
                fail("render_error", f"render failed: {error}")
            else:
                if measured["metrics"] is None:
                    size = measured["size"]
                    fail("size_changed", f"size {size[0]}x{size[1]}, the golden is "
                                         f"{stored.size[0]}x{stored.size[1]}")
                else:
                    metrics = measured["metrics"]
                    result["metrics"] = metrics  # as measured; CheckReport.to_json makes it JSON
                    result["renderer"] = measured["renderer"] or result["renderer"]
                    for line in tolerance_failures(metrics, tolerances=tolerances):
                        fail("tolerance", line)
    result["passed"] = not failures
    return result


def _entry_scenes(entries, folder: str) -> list[tuple[Scene | None, str | None]]:
    """(Scene, None) or (None, why it cannot be loaded) per manifest entry, loading each scene file
    once (the entries of a figure's panels share their file); (None, None) for a missing file."""
    files, result = {}, []
    for entry in entries:
        path = _resolve(entry["scene_file"], folder)
        if path not in files:
            try:
                files[path] = scene_file_scenes(path) if os.path.isfile(path) else None
            except SoftrasterError as error:
                files[path] = error
        scenes = files[path]
        if scenes is None or isinstance(scenes, SoftrasterError):
            result.append((None, None if scenes is None else str(scenes)))
            continue
        try:
            result.append((entry_scene(path, entry["name"], scenes), None))
        except SoftrasterError as error:
            result.append((None, str(error)))
    return result


def _measure(scene: Scene, backend: str, stored: Framebuffer) -> dict:
    """Re-render ``scene`` and compare with the ``stored`` Framebuffer: {size (W, H) of the render,
    renderer (None when the backend names none), metrics (compare_framebuffers(stored, fresh);
    None when the sizes differ)}."""
    fresh, _ = render_golden(scene, backend)
    renderer = fresh.info.get("renderer")
    metrics = compare_framebuffers(stored, fresh) if fresh.depth.shape == stored.depth.shape else None
    return {"size": fresh.size, "renderer": None if renderer is None else str(renderer), "metrics": metrics}


def _measured(task: dict, scene: Scene, backend: str, stored: Framebuffer) -> dict:
    """The check's :func:`_measure` of ``scene`` against ``stored``: the one a cluster worker made
    (``task["measured"]``, from :func:`_check_measure`; its softraster error is raised here), or,
    without one, made here."""
    measured = task.get("measured")
    if measured is None:
        return _measure(scene, backend, stored)
    if isinstance(measured, BaseException):
        raise measured
    return measured


def _stored_npz(folder: str, entry: dict) -> bytes | None:
    """The bytes of an entry's stored .npz when the file holds what the manifest says (else None),
    for a cluster worker, which cannot read the folder."""
    output = entry["outputs"]["npz"]
    try:
        with open(os.path.join(folder, output["file"]), "rb") as handle:
            data = handle.read()
    except OSError:
        return None
    return data if sha256_bytes(data) == output["sha256"] else None


def _check_measure(task: dict):
    """A cluster worker's part of a check: decode the stored arrays the client sent
    (``task["stored_npz"]``), re-render and compare (:func:`_measure`). None without a scene or
    stored arrays (the client's own reading of the folder reports why); a softraster error is
    returned, not raised."""
    if task["scene"] is None or task.get("stored_npz") is None:
        return None
    try:
        with np.load(io.BytesIO(task["stored_npz"]), allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
        stored = framebuffer_from_arrays(arrays, task["entry"]["outputs"]["npz"]["file"])
        return _measure(task["scene"], task["backend"] or task["entry"]["backend"], stored)
    except SoftrasterError as error:
        return error
    except (OSError, ValueError, zipfile.BadZipFile, EOFError):
        return None


def _cluster_check(tasks: list, folder: str):
    """The function and finish of :func:`run_tasks` for a check on a cluster: each task takes its
    stored arrays' bytes to the worker, which re-renders and compares; here, :func:`_check_one`
    reads the folder and uses the worker's measurement."""
    for task in tasks:
        task["stored_npz"] = _stored_npz(folder, task["entry"]) if task["scene"] is not None else None

    def finish(index: int, measured) -> dict:
        tasks[index] = {**tasks[index], "stored_npz": None}  # sent: not kept for the rest of the run
        return _check_one({**tasks[index], "measured": measured})

    return _check_measure, finish


def check(folder, *, tolerances: dict | None = None, backend: str | None = None, jobs: int = 1,
          progress=None, scheduler: str | None = None, executor=None) -> CheckReport:
    """Re-render every scene of the golden folder's manifest and compare with the stored arrays.

    tolerances: bounds on compare_framebuffers' metrics (default: :func:`default_tolerances`,
    "exact" for numpy renders, "full" when OpenGL renders; see :func:`parse_tolerances`); backend: render with this backend instead of the one each
    golden was made with. A broken manifest raises GoldenError; everything wrong with one scene
    (missing or changed scene file, changed parameters, a stored file whose sha256 does not match,
    a tolerance exceeded) is a failure of that scene in the report.

    The scenes render on ``jobs`` processes, on the Dask cluster of ``scheduler`` or on an open
    ``executor`` (see :func:`task_executor`); on a cluster this process reads the folder and sends
    each worker the scene's parameters and the stored arrays, which the worker renders and compares.
    """
    if backend is not None and backend not in BACKENDS:
        raise ParameterError("backend", "'numpy' or 'gl'", backend)
    if executor is None and scheduler is not None:
        with task_executor(jobs, scheduler) as executor:
            return check(folder, tolerances=tolerances, backend=backend, progress=progress, executor=executor)
    folder = os.path.dirname(manifest_path(folder)) or "."
    with folder_lock(folder, exclusive=False):
        manifest = read_manifest(folder)
        if tolerances is None:
            tolerances = default_tolerances(backend, manifest["scenes"])
        tolerances = dict(tolerances)
        if any((backend or entry["backend"]) == "gl" for entry in manifest["scenes"]):
            from .gl import gl_context

            gl_context()  # no OpenGL is bad input (GLUnavailableError), as for softraster compare
        tasks = [{"entry": entry, "folder": folder, "tolerances": tolerances, "backend": backend, "scene": scene,
                  "scene_error": error}
                 for entry, (scene, error) in zip(manifest["scenes"], _entry_scenes(manifest["scenes"], folder))]
        function, finish = _check_one, None
        if executor is not None and not executor.shares_files:  # workers render and compare; the folder is read here
            function, finish = _cluster_check(tasks, folder)
        results = run_tasks(function, tasks, jobs, progress, [e["name"] for e in manifest["scenes"]],
                            executor=executor, finish=finish)
    return CheckReport(folder=folder, format_version=manifest["format_version"],
                       made_by=str(manifest.get("softraster_version", "?")), tolerances=tolerances, scenes=results)


def default_tolerances(backend: str | None, entries) -> dict:
    """The tolerances of a check given none: :data:`DEFAULT_TOLERANCE` ("exact") when every
    golden is re-rendered by numpy; the "full" profile (numpy against llvmpipe, issue 4) when
    any is rendered by OpenGL (``backend="gl"``, or goldens made with GL), whose output depends
    on the driver and its version."""
    uses_gl = backend == "gl" or (backend is None and any(entry.get("backend") == "gl" for entry in entries))
    return dict(TOLERANCE_PROFILES["full" if uses_gl else DEFAULT_TOLERANCE])


def ssim_text(metrics: dict) -> str:
    """'SSIM 0.999812', or why it is n/a: scikit-image missing (and how to install it), or an
    image too small for its 7 x 7 window."""
    ssim = metrics.get("ssim")
    if ssim is not None:
        return f"SSIM {ssim:.6f}"
    import importlib.util

    if importlib.util.find_spec("skimage") is None:
        return "SSIM n/a (needs scikit-image: pip install scikit-image)"
    return "SSIM n/a (image too small for SSIM's 7x7 window)"


def scene_line(result: dict) -> str:
    """One line for a checked scene: PASS/FAIL, the name, the renderer, the metrics
    (softraster.compare.summary), the failures."""
    status = "PASS" if result["passed"] else "FAIL"
    text = f"{status}  {result['name']}  [{result['backend']}: {result['renderer']}]"
    if result["metrics"] is not None:
        text += "  " + summary(result["metrics"])
    if result["failures"]:
        text += "  -- " + "; ".join(f["message"] for f in result["failures"])
    return text
