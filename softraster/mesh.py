"""Triangle meshes: the ``Mesh`` container, vertex normals and file loading."""

from __future__ import annotations

import math
import os
import pathlib
import re
from dataclasses import dataclass, field

import numpy as np

from .conventions import checked_count, checked_number
from .errors import MeshError, ParameterError, checked_path, shown
from .files import irregular_file, refuse_irregular_file

#: Environment variable: folders (os.pathsep-separated) searched for mesh files.
MESH_PATH_VARIABLE = "SOFTRASTER_MESH_PATH"

#: The project's shared mesh folder (``<repo>/../shared/meshes``), searched when
#: SOFTRASTER_MESH_PATH is unset. The only place this default is written.
DEFAULT_MESH_FOLDER = pathlib.Path(__file__).resolve().parent.parent.parent / "shared" / "meshes"

#: The largest index an int64 face array can hold.
_INT64_MAX = np.iinfo(np.int64).max


def mesh_search_path(scene_folder: str | None) -> list[str]:
    """Folders searched for a mesh file named by a relative path, in order: the scene's folder
    (when there is one), then the folders of SOFTRASTER_MESH_PATH (os.pathsep-separated); when
    that variable is unset or empty, the project's shared mesh folder :data:`DEFAULT_MESH_FOLDER`
    if it exists. The one search rule of scene files, :func:`load_mesh` and the command line."""
    if scene_folder is not None and not isinstance(scene_folder, (str, os.PathLike)):
        raise ParameterError("scene_folder", "None or a folder path (str or os.PathLike)", type(scene_folder).__name__)
    folders = [os.fspath(scene_folder)] if scene_folder else []
    configured = [os.path.expanduser(p) for p in os.environ.get(MESH_PATH_VARIABLE, "").split(os.pathsep) if p]
    if configured:
        folders += configured
    elif DEFAULT_MESH_FOLDER.is_dir():
        folders.append(str(DEFAULT_MESH_FOLDER))
    return folders


def mesh_file_path(value, what: str = "mesh file") -> str:
    """``value`` as a path string (str, bytes or os.PathLike, not empty), else MeshError."""
    return checked_path(value, what, MeshError)


#: The file name endings of the mesh files softraster lists in its search path (``softraster
#: meshes``, the "did you mean" of a misspelt mesh file); any format trimesh reads still loads.
MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def search_path_mesh_files(scene_folder: str | None = None) -> list[dict]:
    """[{folder, exists, files}] of :func:`mesh_search_path`, ``files`` the names of the folder's
    mesh files (:data:`MESH_EXTENSIONS`), sorted."""
    found = []
    for folder in mesh_search_path(scene_folder):
        exists = os.path.isdir(folder)
        try:
            names = os.listdir(folder) if exists else []
        except OSError:  # a folder that cannot be read lists no files (finding one in it fails by name later)
            names = []
        files = sorted(name for name in names if name.lower().endswith(MESH_EXTENSIONS)
                       and os.path.isfile(os.path.join(folder, name)))
        found.append({"folder": folder, "exists": exists, "files": files})
    return found


#: The longest file name and path a file system takes (Linux's NAME_MAX and PATH_MAX).
NAME_MAX, PATH_MAX = 255, 4096


def find_mesh_file(name, scene_folder: str | None = None) -> str:
    """Resolve a mesh file name: an absolute path as it is (``~`` and ``~user`` at its start are
    home folders, as in SOFTRASTER_MESH_PATH); a relative one in the working folder when no scene
    folder is given, then in :func:`mesh_search_path`. MeshError naming every place searched when
    it is nowhere, and saying so when the name is a folder."""
    name = mesh_file_path(name)
    if name.startswith("~"):
        name = os.path.expanduser(name)
    if len(name) > PATH_MAX or len(os.path.basename(name)) > NAME_MAX:
        what = (f"a path of {len(name)} characters" if len(name) > PATH_MAX
                else f"a file name of {len(os.path.basename(name))} characters")
        raise MeshError(f"{shown(name)!r}: no such mesh file: {what} is longer than a file system takes "
                        f"({NAME_MAX} a name, {PATH_MAX} a path)")
    if os.path.isabs(name):
        candidates = [name]
    else:
        candidates = ([] if scene_folder else [name]) + [os.path.join(f, name) for f in mesh_search_path(scene_folder)]
    for candidate in candidates:
        if os.path.isfile(candidate):
            return candidate
    folders = [c for c in candidates if os.path.isdir(c)]
    if folders:
        raise MeshError(f"{folders[0]}: is a folder, not a mesh file")
    others = [c for c in candidates if os.path.lexists(c)]  # a device, a FIFO, a broken link, ...
    if others:
        raise MeshError(f"{others[0]}: {_not_a_regular_file(others[0])}; expected a mesh file")
    if os.path.isabs(name):
        raise MeshError(f"{name}: no such mesh file")
    hint = "" if os.environ.get(MESH_PATH_VARIABLE) else f" (set {MESH_PATH_VARIABLE} to the folder that holds it)"
    configured = mesh_search_path(None) if os.environ.get(MESH_PATH_VARIABLE) else []
    not_folders = [p for p in configured if os.path.exists(p) and not os.path.isdir(p)]
    missing = [p for p in configured if not os.path.lexists(p)]
    if not_folders:
        hint = (f" ({MESH_PATH_VARIABLE} names {', '.join(not_folders)}, which is not a folder; expected folders "
                f"separated by '{os.pathsep}')")
    elif missing:
        hint = f" ({MESH_PATH_VARIABLE} names {', '.join(missing)}, which does not exist)"
    raise MeshError(f"{name}: no such mesh file; searched: {', '.join(candidates)}{hint}")


def _not_a_regular_file(path: str) -> str:
    """What ``path`` is, which exists (os.path.lexists) but is neither a regular file nor a folder."""
    return irregular_file(path) or "cannot be found"


#: What numpy made of a value that is not an array of real numbers, by dtype kind.
_NOT_REAL = {"b": "booleans", "c": "complex numbers", "O": "objects (None, or rows of different lengths)",
             "U": "strings", "S": "bytes"}


def _numeric_array(value, expected: str) -> np.ndarray:
    """``value`` as a numpy array of integers or reals, else MeshError("<expected>, got <what>"):
    booleans, complex numbers, None, strings (numpy would make NaN of None and drop the imaginary
    part of a complex number with only a ComplexWarning)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        raise MeshError(expected) from None
    if array.dtype.kind not in "iuf":
        raise MeshError(f"{expected}, got {_NOT_REAL.get(array.dtype.kind, f'dtype {array.dtype}')}")
    return array


def _real_array(value, name: str, what: str) -> np.ndarray:
    """``value`` as a float64 array of real numbers; MeshError otherwise (:func:`_numeric_array`)."""
    return _numeric_array(value, f"mesh '{name}': {what} must be real numbers of shape (V, 3)").astype(np.float64)


def _rows(name: str, value, kinds: str, words: str, columns: int = 3) -> np.ndarray:
    """``value`` itself when it is a numpy array (N, columns) of the dtype kinds ``kinds``, else
    ParameterError naming ``name``: the shape and dtype check of the mesh helpers' arrays (no copy,
    no pass over the values)."""
    if not (isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[1] == columns
            and value.dtype.kind in kinds):
        shown = f"an array of {value.dtype} of shape {value.shape}" if isinstance(value, np.ndarray) else type(value).__name__
        raise ParameterError(name, f"an (N, {columns}) numpy array of {words}", shown)
    return value


def _positions_and_faces(positions, faces) -> tuple[np.ndarray, np.ndarray]:
    """The mesh helpers' (V, 3) positions and (F, 3) faces (:func:`_rows`), the faces' indices in
    [0, V - 1] (one pass over them: a negative index would wrap around to the last vertices,
    silently), else ParameterError naming "faces"."""
    positions, faces = _rows("positions", positions, "iuf", "real numbers"), _rows("faces", faces, "iu", "integers")
    if faces.size:
        low, high = int(faces.min()), int(faces.max())
        if low < 0 or high >= positions.shape[0]:
            raise ParameterError("faces", f"vertex indices in [0, {positions.shape[0] - 1}] (found {low}..{high})")
    return positions, faces


def validate_faces(value, vertex_count: int, name: str = "mesh") -> np.ndarray:
    """Face indices as (F, 3) int64 in [0, vertex_count - 1], else MeshError.

    Accepted: integer arrays of any width and float arrays of whole numbers; rejected with a
    message: booleans, strings, None, complex numbers, fractions, NaN, indices out of range
    (reported as the values given, e.g. 2^63 of a uint64 array, not their int64 wrap-around).
    vertex_count: an integer >= 1 (ParameterError otherwise)."""
    vertex_count = checked_count("vertex_count", vertex_count, 1, _INT64_MAX)
    faces = _numeric_array(value, f"mesh '{name}': faces must be integer vertex indices of shape (F, 3)")
    if faces.size == 0:
        raise MeshError(f"mesh '{name}': has no faces")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError(f"mesh '{name}': faces must have shape (F, 3), got {faces.shape}")
    if faces.dtype.kind == "f":
        with np.errstate(invalid="ignore"):
            whole = np.isfinite(faces) & (np.mod(faces, 1) == 0)
        if not whole.all():
            bad = float(faces[~whole].flat[0])
            raise MeshError(f"mesh '{name}': faces must be integer vertex indices, found {bad!r}")
    low, high = faces.min(), faces.max()
    if low < 0 or high > vertex_count - 1:
        show = (lambda v: repr(int(v))) if faces.dtype.kind in "iu" else (lambda v: repr(float(v)))
        raise MeshError(f"mesh '{name}': face indices must lie in [0, {vertex_count - 1}], found "
                        f"{show(low)}..{show(high)}")
    return faces.astype(np.int64)


def face_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalised face normals ``cross(b - a, c - a)`` (length = twice the area).

    positions (V, 3) float64, faces (F, 3) int64 -> (F, 3) float64 (ParameterError for other shapes
    or dtypes, and for indices outside [0, V - 1]).
    """
    positions, faces = _positions_and_faces(positions, faces)
    a, b, c = (positions[faces[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


def area_weighted_vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per-vertex normals: the area-weighted average of the incident face normals.

    positions (V, 3) float64, faces (F, 3) int64 -> normals (V, 3) float64, unit length;
    (0, 0, 0) for a vertex with no face of non-zero area. The positions are first scaled by the
    power of two that brings the largest finite coordinate into [1/2, 1) (exact: the same normals,
    bit for bit), so that the cross products of a mesh of any finite size neither overflow (a
    cube of 1e200) nor underflow (one of 1e-170) to no normal. ParameterError as :func:`face_normals`.
    """
    positions, faces = _positions_and_faces(positions, faces)
    with np.errstate(over="ignore", invalid="ignore"):  # infinite corners: no normal
        largest = float(np.max(np.abs(positions), where=np.isfinite(positions), initial=0.0))
        exponent = math.frexp(largest)[1] if largest > 0 else 0
        weighted = face_normals(np.ldexp(positions, -exponent), faces)  # |n| = 2 area: the weight comes for free
        summed = np.zeros_like(positions, dtype=np.float64)
        for corner in range(3):
            np.add.at(summed, faces[:, corner], weighted)
        # scaled by the largest component first: no overflow in the squares for any finite sum
        largest = np.max(np.abs(summed), axis=1, keepdims=True)
        usable = np.isfinite(largest) & (largest > 0)
        scaled = np.divide(summed, largest, out=np.zeros_like(summed), where=usable)
        length = np.linalg.norm(scaled, axis=1, keepdims=True)
    return np.divide(scaled, length, out=np.zeros_like(summed), where=usable & (length > 0))


def bounding_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """(centre (3,) float64, radius float) of points (N, 3) float64, N >= 1, finite: the centre
    of their bounding box and the largest distance of a point from it (scaled before squaring,
    so no overflow for any finite coordinates; the radius is inf only where it is). ParameterError
    for anything else (no point, a non-finite one, another shape)."""
    points = _rows("points", points, "iuf", "real numbers")
    if points.shape[0] == 0 or not np.isfinite(points).all():
        raise ParameterError("points", "at least one point, all finite", f"{points.shape[0]} point(s), "
                             f"{int(np.count_nonzero(~np.isfinite(points).all(axis=1)))} not finite")
    low, high = points.min(axis=0), points.max(axis=0)
    centre = low / 2.0 + high / 2.0
    with np.errstate(over="ignore", invalid="ignore"):
        offsets = points - centre
        largest = float(np.max(np.abs(offsets)))
        if not np.isfinite(largest) or largest == 0.0:
            return centre, largest
        return centre, largest * float(np.max(np.linalg.norm(offsets / largest, axis=1)))


@dataclass(frozen=True)
class Mesh:
    """An indexed triangle mesh.

    positions (V, 3) float64: object-space vertex positions.
    faces (F, 3) int64: vertex indices of each triangle, counter-clockwise = front.
    normals (V, 3) float64: per-vertex normals; ``None`` at construction computes the
        area-weighted average of the incident face normals.
    name: a label for reports.

    Non-finite positions are allowed: the triangles that use them are dropped at
    render time and counted in a warning.
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    name: str = field(default="mesh", compare=False)

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise ParameterError("name", "a str (the mesh's label in reports)", type(self.name).__name__)
        positions = _real_array(self.positions, self.name, "positions")
        if positions.ndim != 2 or positions.shape[1] != 3 or positions.shape[0] == 0:
            raise MeshError(f"mesh '{self.name}': positions must have shape (V, 3) with V >= 1, got {positions.shape}")
        faces = validate_faces(self.faces, positions.shape[0], self.name)
        if self.normals is None:
            normals = area_weighted_vertex_normals(np.where(np.isfinite(positions), positions, 0.0), faces)
        else:
            normals = _real_array(self.normals, self.name, "normals")
            if normals.shape != positions.shape:
                raise MeshError(f"mesh '{self.name}': normals must have shape {positions.shape}, got {normals.shape}")
        for name, array in (("positions", positions), ("faces", faces), ("normals", normals)):
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def vertex_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def face_count(self) -> int:
        return int(self.faces.shape[0])

    def finite_positions(self) -> np.ndarray:
        """(V', 3) float64: the positions with no NaN or infinite coordinate."""
        return self.positions[np.all(np.isfinite(self.positions), axis=1)]

    def bounds(self) -> np.ndarray:
        """(2, 3) float64: the minimum and maximum corner of the finite positions; MeshError
        when no position is finite."""
        finite = self.finite_positions()
        if finite.shape[0] == 0:
            raise MeshError(f"mesh '{self.name}': no finite vertex position, so no bounds")
        return np.stack([finite.min(axis=0), finite.max(axis=0)])

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """:func:`bounding_sphere` of the finite positions; MeshError when there is none."""
        self.bounds()
        return bounding_sphere(self.finite_positions())

    def normalized(self, radius: float = 1.0) -> "Mesh":
        """A copy centred on its bounding-box centre and scaled to fit a sphere of ``radius`` (a
        finite number > 0, else ParameterError; MeshError for a mesh whose extent is so small that
        the scale overflows)."""
        number = checked_number("radius", radius, "a finite number > 0", 0.0, above=True)
        centre, extent = self.bounding_sphere()
        with np.errstate(over="ignore"):
            scale = number / extent if 0 < extent < np.inf else 1.0
        if not np.isfinite(scale):
            raise MeshError(f"mesh '{self.name}': extent {extent:g} too small to scale to radius {number:g}")
        return Mesh((self.positions - centre) * scale, self.faces, self.normals, name=self.name)


def fan_triangulate(polygons: list[np.ndarray]) -> np.ndarray:
    """Fan-triangulate polygons (v0, v1, v2), (v0, v2, v3), ... as GL_TRIANGLE_FAN does.

    polygons: arrays of corner indices, grouped by corner count (each (P, k) int64, k >= 3).
    Returns (F, 3) int64; the triangles of one polygon are consecutive, polygons keep their order
    when the groups are given in file order (see :func:`_read_obj`). ParameterError for anything else.
    """
    if not isinstance(polygons, (list, tuple)):
        raise ParameterError("polygons", "a list of (P, k) integer arrays of corner indices", type(polygons).__name__)
    pieces = []
    for index, group in enumerate(polygons):
        if not (isinstance(group, np.ndarray) and group.ndim == 2 and group.shape[1] >= 3 and group.dtype.kind in "iu"):
            shown = f"an array of {group.dtype} of shape {group.shape}" if isinstance(group, np.ndarray) else type(group).__name__
            raise ParameterError(f"polygons[{index}]", "a (P, k) integer array of corner indices, k >= 3", shown)
        corners = group.shape[1]
        fan = np.stack(
            [np.repeat(group[:, :1], corners - 2, axis=1), group[:, 1:-1], group[:, 2:]], axis=-1
        )  # (P, k - 2, 3)
        pieces.append(fan.reshape(-1, 3))
    return np.concatenate(pieces) if pieces else np.zeros((0, 3), np.int64)


# --- reading mesh files ------------------------------------------------------------------------------
# OBJ, OFF, PLY and STL are read here (file:line in every message, faces in file order, polygons
# fan-triangulated as fan_triangulate does); any other format trimesh reads goes through trimesh.

#: Leading bytes of compressed data: (magic, name, the command that decompresses it).
_COMPRESSED = ((b"\x1f\x8b", "gzip", "gunzip"), (b"BZh", "bzip2", "bunzip2"), (b"\xfd7zXZ\x00", "xz", "unxz"),
               (b"(\xb5/\xfd", "zstd", "unzstd"), (b"PK\x03\x04", "zip", "unzip"))


def _file_bytes(path: str, kind: str, size: int = -1) -> bytes:
    """The bytes of mesh file ``path`` (its first ``size``, all by default), which should be ``kind``
    ("an OBJ file"); MeshError when it cannot be read or is empty."""
    refuse_irregular_file(path, kind, MeshError)
    try:
        with open(path, "rb") as handle:
            data = handle.read(size)
    except OSError as error:
        raise MeshError(f"{path}: cannot be read ({error.strerror or error})") from None
    if not data:
        raise MeshError(f"{path}: is empty (0 bytes); expected {kind}")
    return data


def _refuse_compressed(path: str, data: bytes, kind: str) -> None:
    """MeshError when ``data`` starts as compressed data does (a gzip file named .obj)."""
    for magic, name, tool in _COMPRESSED:
        if data.startswith(magic):
            raise MeshError(f"{path}: is {name}-compressed data, not {kind}; decompress it first ({tool})")


def _text_lines(path: str, data: bytes, kind: str) -> list[str]:
    """The lines of a text mesh file: UTF-8 (a byte-order mark is skipped; other bytes that are not
    UTF-8 become U+FFFD, which matters only outside comments), lines ended by LF, CRLF or CR.
    MeshError for compressed or binary data (a NUL byte)."""
    _refuse_compressed(path, data, kind)
    nul = data.find(b"\0")
    if nul >= 0:
        raise MeshError(f"{path}: is not a text file (a NUL byte at offset {nul}); expected {kind}")
    text = data.decode("utf-8-sig", errors="replace")
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _parsed(token: str, convert):
    """``convert(token)`` (float or int) for the numbers and indices of a mesh file: no underscores,
    no non-ASCII digits (which Python's float() and int() accept); ValueError(token) otherwise."""
    if not token.isascii() or "_" in token:
        raise ValueError(token)
    try:
        return convert(token)
    except ValueError:
        raise ValueError(token) from None


def _shown(text: str) -> str:
    """How a message of a mesh file shows its token or record: :func:`softraster.errors.shown`'s
    ``repr`` (past 80 characters, its start and length: a message never repeats a line of megabytes)."""
    return repr(shown(text))


def _not_whole(token: str) -> str:
    """Why ``token`` is no index or count (:func:`_int` refused it): not a whole number, or one of
    more digits than Python reads (4,300) and than any index could have."""
    digits = token[1:] if token[:1] in "+-" else token
    if digits.isascii() and digits.isdigit():
        return f"{_shown(token)} is a whole number of {len(digits)} digits, far beyond any count or index"
    return f"{_shown(token)} is not a whole number"


def _float(token: str) -> float:
    """A number of a mesh file (:func:`_parsed`)."""
    return _parsed(token, float)


def _int(token: str) -> int:
    """An index or count of a mesh file: ASCII digits, an optional sign (:func:`_parsed`)."""
    return _parsed(token, int)


def _triangulate_in_file_order(polygons: list) -> np.ndarray:
    """(F, 3) int64: polygons (sequences of >= 3 corner indices) fan-triangulated
    (:func:`fan_triangulate`), the triangles of one polygon consecutive, polygons in their order."""
    sizes = np.fromiter((len(p) for p in polygons), np.int64, len(polygons))
    pieces, order = [], []
    for size in np.unique(sizes):
        members = np.flatnonzero(sizes == size)
        group = np.array([polygons[i] for i in members], dtype=np.int64).reshape(len(members), size)
        pieces.append(fan_triangulate([group]))
        order.append(np.repeat(members, size - 2))
    return np.concatenate(pieces)[np.argsort(np.concatenate(order), kind="stable")]


def _plural(count: int, word: str, many: str | None = None) -> str:
    """'1 face', '2 faces', '2 vertices' (``many``: the plural when it is not ``word`` + 's')."""
    return f"{count} {word if count == 1 else many or word + 's'}"


# --- OBJ -------------------------------------------------------------------------------------------

#: OBJ statements read and ignored: they group, name or dress the polygons, or belong to free-form
#: geometry (reported with its curv / surf statement), and change no triangle.
_OBJ_IGNORED = frozenset("vp o g s mg usemtl mtllib usemap maplib lod bevel c_interp d_interp ctech stech "
                         "shadow_obj trace_obj cstype deg bmat step parm trim hole scrt sp end con".split())
#: OBJ statements of what softraster does not draw: ignored with a warning (tag: what it is).
_OBJ_NOT_DRAWN = {"l": "line", "p": "point", "curv": "curve", "curv2": "2D curve", "surf": "surface",
                  "call": "file inclusion ('call')", "csh": "shell command ('csh')"}
_OBJ_KINDS = {"v": "positions", "vt": "texture coordinates", "vn": "normals"}


def _obj_index(token: str, count: int, where: str, tag: str) -> int:
    """The 0-based index of OBJ index ``token`` (1-based; negative: counted back from the last of the
    ``count`` ``tag`` records so far); MeshError naming the kind of index when it is out of range."""
    value = _int(token)
    index = value - 1 if value > 0 else count + value
    if value == 0 or not 0 <= index < count:
        detail = "; OBJ indices start at 1 (negative ones count back from the last record)" if value == 0 else ""
        raise MeshError(f"{where}: index {shown(value)} out of range for the {_OBJ_KINDS[tag]} "
                        f"({_plural(count, repr(tag) + ' record')} before this line){detail}")
    return index


def _obj_records(lines: list[str]):
    """(line number, tokens, plain) of the non-empty OBJ records: comments (from '#') removed, a
    line ending in a backslash joined to the next (numbered as its first line); plain: ASCII
    without underscores, so float() and int() read its numbers as OBJ means them."""
    pending, start = [], 0
    for number, line in enumerate(lines, 1):
        if "#" in line:
            line = line[:line.index("#")]
        if pending or line.rstrip().endswith("\\"):
            line = line.rstrip()
            if line.endswith("\\"):
                pending.append(line[:-1])
                start = start or number
                continue
            line = " ".join(pending + [line])
            number, pending, start = start, [], 0
        tokens = line.split()
        if tokens:
            yield number, tokens, line.isascii() and "_" not in line
    if pending and " ".join(pending).split():
        yield start, " ".join(pending).split(), False


class _ObjMalformed(Exception):
    """A record of an OBJ file is malformed: the detail of the message (see :func:`_read_obj`)."""


def _obj_floats(values: list[str], counts: tuple, expected: str, plain: bool) -> list[float]:
    if len(values) not in counts:
        raise _ObjMalformed(f"{len(values)} values; expected {expected}")
    if plain:
        try:
            return [float(v) for v in values]
        except ValueError:
            pass  # find the token, below
    try:
        return [_float(v) for v in values]
    except ValueError as error:
        raise _ObjMalformed(f"{_shown(error.args[0])} is not a number") from None


def _obj_indices(indices: list[int], count: int) -> list[int]:
    """0-based indices of OBJ indices (1-based or negative), all valid; else ValueError."""
    result = [i - 1 if i > 0 else count + i for i in indices]
    if 0 in indices or min(result) < 0 or max(result) >= count:
        raise ValueError
    return result


def _obj_face_fast(values: list[str], counts: dict) -> tuple[list[int], list[int] | None]:
    """:func:`_obj_face` of the usual forms (f v v v, f v/vt ..., f v/vt/vn ..., f v//vn ...), all valid;
    ValueError for anything else, which :func:`_obj_face` reads corner by corner."""
    if "/" not in values[0]:
        return _obj_indices([int(v) for v in values], counts["v"]), None
    fields = [v.split("/") for v in values]
    width = len(fields[0])
    if width not in (2, 3) or any(len(f) != width for f in fields):
        raise ValueError
    textures = [int(f[1]) for f in fields if f[1]]
    if textures:
        _obj_indices(textures, counts["vt"])
    elif width == 2:
        raise ValueError
    positions = _obj_indices([int(f[0]) for f in fields], counts["v"])
    return positions, (_obj_indices([int(f[2]) for f in fields], counts["vn"]) if width == 3 else None)


def _obj_face(values: list[str], counts: dict, where: str, plain: bool) -> tuple[list[int], list[int] | None]:
    """(0-based position indices, 0-based normal indices or None) of the corners of an 'f' record;
    counts: the number of 'v', 'vt' and 'vn' records before it; plain: see :func:`_obj_records`."""
    if plain:
        try:
            return _obj_face_fast(values, counts)
        except ValueError:
            pass  # read corner by corner, for the message
    corners, normals = [], []
    for corner in values:
        fields = corner.split("/")
        if len(fields) > 3 or not fields[0] or (len(fields) == 2 and not fields[1]) or \
                (len(fields) == 3 and not fields[2]):
            raise _ObjMalformed(f"corner {_shown(corner)}; expected v, v/vt, v/vt/vn or v//vn (whole numbers)")
        try:
            corners.append(_obj_index(fields[0], counts["v"], where, "v"))
            if len(fields) >= 2 and fields[1]:
                _obj_index(fields[1], counts["vt"], where, "vt")
            if len(fields) == 3:
                normals.append(_obj_index(fields[2], counts["vn"], where, "vn"))
        except MeshError:
            raise
        except ValueError as error:
            raise _ObjMalformed(f"corner {_shown(corner)}: {_not_whole(error.args[0])}") from None
    return corners, normals if len(normals) == len(corners) else None


def _read_obj(path: str, data: bytes) -> Mesh:
    """Read a Wavefront OBJ: v (x y z, x y z 1, or x y z r g b), vt, vn and f records (f v, v/vt,
    v/vt/vn or v//vn, 1-based or negative indices); grouping, material and smoothing records are
    ignored, lines, points and free-form geometry ignored with a warning; anything else is refused
    with the file and line.

    Polygons are fan-triangulated in file order; a vertex is split where faces use it with
    different normals (``f v//vn``); normals are kept when every face corner names one (a warning
    says so when only some do).
    """
    from .errors import warn

    positions, normals, polygons, normal_refs, face_lines = [], [], [], [], []
    counts, not_drawn, unknown = {"v": 0, "vt": 0, "vn": 0}, {}, {}
    for line_number, tokens, plain in _obj_records(_text_lines(path, data, "a text OBJ file")):
        tag, values = tokens[0], tokens[1:]
        try:
            if tag == "v":
                # x y z, then w (which weighs only the control points of rational curves and surfaces:
                # ignored for a polygon's vertex, as other readers do) or a colour r g b [a] (not used)
                xyz = _obj_floats(values, (3, 4, 6, 7), "3 (x y z), 4 (x y z w), 6 (x y z r g b) or 7 (x y z r g b a)",
                                  plain)
                positions.append(xyz[:3])
                counts["v"] += 1
            elif tag == "f":
                if len(values) < 3:
                    raise MeshError(f"{path}:{line_number}: a face needs at least 3 corners, got {len(values)}: "
                                    f"{_shown(' '.join(tokens))}")
                corners, corner_normals = _obj_face(values, counts, f"{path}:{line_number}", plain)
                polygons.append(corners)
                normal_refs.append(corner_normals)
                face_lines.append(line_number)
            elif tag == "vn":
                normals.append(_obj_floats(values, (3,), "3 (x y z)", plain))
                counts["vn"] += 1
            elif tag == "vt":
                _obj_floats(values, (1, 2, 3), "1 to 3 (u [v [w]])", plain)
                counts["vt"] += 1
            elif tag in _OBJ_NOT_DRAWN:
                not_drawn.setdefault(tag, [0, line_number])[0] += 1
            elif tag in _OBJ_IGNORED:
                pass
            elif tag.isascii() and tag.replace("_", "a").isalnum() and not tag[0].isdigit():
                # a statement of some exporter's own (or a misspelt one): no triangle changes; said once
                unknown.setdefault(tag, [0, line_number])[0] += 1
            else:
                hint = " (the line has bytes that are not UTF-8)" if "\ufffd" in tag else ""
                raise MeshError(f"{path}:{line_number}: unknown OBJ record {_shown(tag)}{hint}; expected v, vt, vn, f, "
                                "another OBJ statement (o, g, s, usemtl, mtllib, l, p, ...) or a comment (#)")
        except _ObjMalformed as error:
            record = " ".join(tokens)
            hint = " (the line has bytes that are not UTF-8)" if "\ufffd" in record else ""
            raise MeshError(f"{path}:{line_number}: malformed {_shown(tag)} record {_shown(record)}: {error}{hint}") from None
    if not positions:
        raise MeshError(f"{path}: no vertices ('v' records) found; expected an OBJ file of 'v' and 'f' records")
    if not polygons:
        only = "; its " + ", ".join(f"'{tag}'" for tag in not_drawn) + " records are not drawn" if not_drawn else ""
        raise MeshError(f"{path}: no faces ('f' records) found; softraster draws the polygons of 'f' records{only}")
    if unknown:
        listed = ", ".join(f"'{tag}' ({_plural(count, 'line')}, first at line {first})"
                           for tag, (count, first) in unknown.items())
        warn(f"{path}: ignored records OBJ does not define: {listed}; softraster reads v, vt, vn and f")
    if not_drawn:
        ignored = ", ".join(f"{_plural(count, _OBJ_NOT_DRAWN[tag] + ' record')} ('{tag}', first at line {first})"
                            for tag, (count, first) in not_drawn.items())
        warn(f"{path}: ignored {ignored}: softraster draws the polygons of 'f' records only")
    position_array = np.asarray(positions, dtype=np.float64)
    faces = _triangulate_in_file_order(polygons)
    name = os.path.basename(path)
    without = [line for line, ref in zip(face_lines, normal_refs) if ref is None]
    if without:
        if len(without) < len(polygons):
            warn(f"{path}: the file's normals are not used: {len(without)} of {len(polygons)} faces name none "
                 f"(first at line {without[0]}); vertex normals computed from the faces instead")
        return Mesh(position_array, faces, None, name=name)
    normal_faces = _triangulate_in_file_order(normal_refs)
    pairs = np.stack([faces.ravel(), normal_faces.ravel()], axis=1)
    unique_pairs, inverse = np.unique(pairs, axis=0, return_inverse=True)
    normal_array = np.asarray(normals, dtype=np.float64)[unique_pairs[:, 1]]
    return Mesh(position_array[unique_pairs[:, 0]], inverse.reshape(-1, 3), normal_array, name=name)


# --- OFF -------------------------------------------------------------------------------------------

#: The OFF header keyword: [ST][C][N][4][n]OFF (texture coordinates, colours, normals, 4-D, n-D).
_OFF_KEYWORD = re.compile(r"(ST)?(C)?(N)?(4)?(n)?OFF", re.ASCII)
_OFF_EXPECTED = "an OFF file: 'OFF', the counts 'vertex_count face_count edge_count', the vertices, the faces"


def _read_off(path: str, data: bytes) -> Mesh:
    """Read an Object File Format mesh (OFF, COFF, NOFF, CNOFF, STOFF...; the keyword is optional):
    one line of counts, one line a vertex (x y z, then nx ny nz for N, a colour of 3 or 4 values
    for C, s t for ST; plain OFF allows a colour of 3 or 4 values), one line a face (the corner
    count n >= 3, n indices from 0, then an optional colour of 1, 3 or 4 values). Comments (#) and
    blank lines are skipped; anything more or less than the counts declare is refused. Normals
    (NOFF) are kept."""
    lines = _text_lines(path, data, "a text OFF file")
    records = [(n, line.split("#", 1)[0].split()) for n, line in enumerate(lines, 1)]
    records = [(n, tokens) for n, tokens in records if tokens]
    if not records:
        raise MeshError(f"{path}: has only comments and blank lines; expected {_OFF_EXPECTED}")
    line, tokens = records[0]
    keyword = _OFF_KEYWORD.match(tokens[0])
    texture = colour = normal = False
    if keyword:
        texture, colour, normal, four, many = (bool(g) for g in keyword.groups())
        if four or many:
            raise MeshError(f"{path}:{line}: {tokens[0][:keyword.end()]!r}: vertices of 4 or n dimensions are "
                            "not read; expected 3-D vertices (OFF, COFF, NOFF, CNOFF, STOFF, ...)")
        rest = tokens[0][keyword.end():]
        tokens = ([rest] if rest else []) + tokens[1:]
        if tokens and tokens[0].upper() == "BINARY":
            raise MeshError(f"{path}:{line}: binary OFF is not read; expected a text OFF file")
        if not tokens:
            records = records[1:]
            if not records:
                raise MeshError(f"{path}: ends after the header; expected the counts 'vertex_count face_count "
                                "edge_count' next")
            line, tokens = records[0]
    elif not tokens[0][:1].isdigit():
        raise MeshError(f"{path}:{line}: expected the OFF header keyword ('OFF', 'COFF', 'NOFF', ...) or the "
                        f"counts 'vertex_count face_count edge_count', got {_shown(tokens[0])}")
    try:
        counts = [_int(t) for t in tokens]
        if len(counts) not in (2, 3) or min(counts) < 0:
            raise ValueError
    except ValueError:
        raise MeshError(f"{path}:{line}: expected the counts 'vertex_count face_count edge_count' (whole numbers "
                        f">= 0), got {_shown(' '.join(tokens))}") from None
    vertex_count, face_count, counts_line = counts[0], counts[1], line
    if vertex_count == 0 or face_count == 0:
        raise MeshError(f"{path}:{line}: declares {_plural(vertex_count, 'vertex', 'vertices')} "
                        f"and {_plural(face_count, 'face')}; expected a mesh with at least one face")
    base = 3 + 3 * normal + 2 * texture
    widths = [base + c for c in ((3, 4) if colour else (0, 3, 4))]
    expected = " or ".join(map(str, widths)) + " values (x y z" + (" nx ny nz" if normal else "") + \
        (" r g b [a]" if colour else " [r g b [a]]") + (" s t" if texture else "") + ")"
    body = records[1:]
    if len(body) < vertex_count + face_count:
        have = len(body)
        part = (f"{have} of the {vertex_count} vertices" if have < vertex_count
                else f"the vertices and {have - vertex_count} of the {face_count} faces")
        raise MeshError(f"{path}: ends after {part} its counts (line {counts_line}) declare; the file is "
                        "truncated, or a count is wrong")
    positions, normals = np.empty((vertex_count, 3)), np.empty((vertex_count, 3))
    for k, (line, tokens) in enumerate(body[:vertex_count]):
        if len(tokens) not in widths:
            raise MeshError(f"{path}:{line}: vertex {k + 1} of {vertex_count}: {len(tokens)} values; "
                            f"expected {expected}")
        try:
            values = [_float(t) for t in tokens]
        except ValueError as error:
            raise MeshError(f"{path}:{line}: vertex {k + 1}: {_shown(error.args[0])} is not a number") from None
        positions[k] = values[:3]
        if normal:
            normals[k] = values[3:6]
    polygons = []
    for k, (line, tokens) in enumerate(body[vertex_count:vertex_count + face_count]):
        where = f"{path}:{line}: face {k + 1} of {face_count}"
        try:
            corners = _int(tokens[0])
            indices = [_int(t) for t in tokens[1:corners + 1]]
        except ValueError as error:
            raise MeshError(f"{where}: {_not_whole(error.args[0])}; expected the corner count n, "
                            "n vertex indices, then an optional colour") from None
        if corners < 3:
            raise MeshError(f"{where}: {corners} corners; a face needs at least 3")
        if len(tokens) - 1 - corners not in (0, 1, 3, 4):
            raise MeshError(f"{where}: {len(tokens) - 1} values after the corner count {corners}; expected {corners} "
                            f"vertex indices, then an optional colour of 1, 3 or 4 values")
        bad = [i for i in indices if not 0 <= i < vertex_count]
        if bad:
            raise MeshError(f"{where}: vertex index {bad[0]} out of range (the file has "
                            f"{_plural(vertex_count, 'vertex', 'vertices')}, "
                            f"indices 0..{vertex_count - 1})")
        polygons.append(indices)
    extra = body[vertex_count + face_count:]
    if extra:
        raise MeshError(f"{path}:{extra[0][0]}: more lines than the counts (line {counts_line}) declare "
                        f"({_plural(vertex_count, 'vertex', 'vertices')}, {_plural(face_count, 'face')}); "
                        "expected the end of the file")
    return Mesh(positions, _triangulate_in_file_order(polygons), normals if normal else None,
                name=os.path.basename(path))


# --- STL -------------------------------------------------------------------------------------------

#: The bytes of text (tab, line ends, printable ASCII, UTF-8): an ASCII STL has no others.
_TEXT_BYTES = bytes([9, 10, 12, 13, *range(32, 127), *range(128, 256)])
_STL_BINARY = "a binary STL (an 80-byte header, a 4-byte triangle count, 50 bytes a triangle)"


def _read_stl(path: str, data: bytes) -> Mesh:
    """Read an STL, binary (when its size is what its triangle count says) or ASCII (solid, facet
    normal, outer loop, three vertex lines, endloop, endfacet, ..., endsolid). Three vertices a
    triangle, in file order, as trimesh reads them; the file's facet normals are not used."""
    count = int.from_bytes(data[80:84], "little") if len(data) >= 84 else None  # None: no header
    name = os.path.basename(path)
    if count is not None and len(data) == 84 + 50 * count:
        if count == 0:
            raise MeshError(f"{path}: contains no triangle faces (its binary STL header declares 0 triangles)")
        dtype = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
        triangles = np.frombuffer(data, dtype, count, 84)
        positions = triangles["corners"].reshape(-1, 3).astype(np.float64)
        return Mesh(positions, np.arange(3 * count, dtype=np.int64).reshape(count, 3), None, name=name)
    text = data[3:] if data.startswith(b"\xef\xbb\xbf") else data  # a byte-order mark before 'solid'
    if text.lstrip()[:5].lower() == b"solid" and not text.translate(None, _TEXT_BYTES):
        return _read_ascii_stl(path, data)
    _refuse_compressed(path, data, "an STL file")
    if len(data) < 84:
        raise MeshError(f"{path}: is {_plural(len(data), 'byte')}, too short for {_STL_BINARY}, and not an "
                        "ASCII STL (which starts with 'solid')")
    whole, extra = divmod(len(data) - 84, 50)
    holds = f"{_plural(whole, 'whole triangle')}" + (f" and {_plural(extra, 'byte')}" if extra else "")
    why = "truncated" if len(data) < 84 + 50 * count else "bytes after the last triangle"
    raise MeshError(f"{path}: is {_plural(len(data), 'byte')}: not {_STL_BINARY}, whose header here declares "
                    f"{_plural(count, 'triangle')} ({84 + 50 * count} bytes) where the file holds {holds} ({why}, "
                    "or not an STL), and not an ASCII STL (which starts with 'solid')")  # in docs/errors.md


def _read_ascii_stl(path: str, data: bytes) -> Mesh:
    """The ASCII STL reader of :func:`_read_stl`: every line checked, file:line in every message."""
    expect = {  # what each state expects next
        "outside": "'solid [name]'",
        "solid": "'facet normal nx ny nz' or 'endsolid'",
        "facet": "'outer loop'",
        "loop": "'vertex x y z' or 'endloop'",
        "endloop": "'endfacet'",
    }
    state, corners, loop, last = "outside", [], [], 0
    for number, line in enumerate(_text_lines(path, data, "an ASCII STL file"), 1):
        tokens = line.split()
        if not tokens:
            continue
        last, where, keyword = number, f"{path}:{number}", tokens[0].lower()

        def values(start: int, what: str) -> list[float]:
            if len(tokens) != start + 3:
                raise MeshError(f"{where}: {' '.join(tokens[:start])!r} with {len(tokens) - start} values; "
                                f"expected 3 ({what})")
            try:
                return [_float(t) for t in tokens[start:]]
            except ValueError as error:
                raise MeshError(f"{where}: {_shown(error.args[0])} is not a number") from None

        if state == "outside" and keyword == "solid":
            state = "solid"
        elif state == "solid" and keyword == "facet":  # its normal is not used (vertex normals come from the faces):
            state = "facet"  # not parsed, so "facet", or "-1.#IND00e+000" (MSVC's NaN) as a component, read
        elif state == "solid" and keyword == "endsolid":
            state = "outside"
        elif state == "facet" and [t.lower() for t in tokens] == ["outer", "loop"]:
            state, loop = "loop", []
        elif state == "loop" and keyword == "vertex":
            loop.append(values(1, "x y z"))
        elif state == "loop" and keyword == "endloop" and len(tokens) == 1:
            if len(loop) != 3:
                raise MeshError(f"{where}: a facet of {_plural(len(loop), 'vertex', 'vertices')}; expected 3 "
                                "(STL facets are triangles)")
            corners.extend(loop)
            state = "endloop"
        elif state == "endloop" and keyword == "endfacet" and len(tokens) == 1:
            state = "solid"
        else:
            raise MeshError(f"{where}: expected {expect[state]}, got {line.strip()[:60]!r}")
    if state != "outside":
        raise MeshError(f"{path}: ends (line {last}) before the solid is complete; expected {expect[state]} "
                        "and at last 'endsolid': the file is truncated?")
    if not corners:
        raise MeshError(f"{path}: contains no triangle faces (an ASCII STL without a 'facet')")
    positions = np.asarray(corners, dtype=np.float64)
    count = len(corners) // 3
    return Mesh(positions, np.arange(3 * count, dtype=np.int64).reshape(count, 3), None, name=os.path.basename(path))


# --- PLY -------------------------------------------------------------------------------------------

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_PLY_FACE_LISTS = ("vertex_indices", "vertex_index")


@dataclass
class _PlyElement:
    name: str
    count: int
    line: int
    #: (name, value type, list-length type or None)
    properties: list = field(default_factory=list)

    def declared(self) -> str:
        return f"line {self.line}: 'element {self.name} {self.count}'"


def _ply_header(path: str, data: bytes):
    """(format: None for ascii or the byte order, elements, the body's offset, its first line number);
    a UTF-8 byte-order mark before 'ply' is skipped."""
    position = 3 if data.startswith(b"\xef\xbb\xbfply") else 0
    if not data.startswith(b"ply", position):
        _refuse_compressed(path, data, "a PLY file")
        raise MeshError(f"{path}: is not a PLY file: expected 'ply' on its first line")
    order, elements, number = "?", [], 0
    while True:
        end = data.find(b"\n", position)
        if end < 0:
            raise MeshError(f"{path}: the PLY header has no 'end_header' line (a truncated file?)")
        number += 1
        tokens = data[position:end].decode("ascii", errors="replace").split()
        position, where = end + 1, f"{path}:{number}"
        if number == 1:
            if tokens != ["ply"]:
                raise MeshError(f"{where}: expected 'ply' alone on the first line, got {_shown(' '.join(tokens))}")
            continue
        if not tokens or tokens[0] in ("comment", "obj_info"):
            continue
        if tokens == ["end_header"]:
            break
        if tokens[0] == "format" and len(tokens) == 3 and tokens[1] in _PLY_FORMATS and order == "?":
            if tokens[2] not in ("1.0", "1"):  # the one version of PLY there is
                raise MeshError(f"{where}: PLY version {_shown(tokens[2])}; expected 1.0 (the only version of the format)")
            order = _PLY_FORMATS[tokens[1]]
        elif tokens[0] == "element" and len(tokens) == 3 and tokens[2].isascii() and tokens[2].isdigit():
            if any(e.name == tokens[1] for e in elements):
                raise MeshError(f"{where}: a second element '{tokens[1]}' (the first at line "
                                f"{next(e.line for e in elements if e.name == tokens[1])}); expected each element once")
            try:
                count = _int(tokens[2])
            except ValueError:  # digits past Python's 4,300
                raise MeshError(f"{where}: element {_shown(tokens[1])}: {_not_whole(tokens[2])}") from None
            elements.append(_PlyElement(tokens[1], count, number))
        elif tokens[0] == "property" and elements and tokens[-1] in {p[0] for p in elements[-1].properties}:
            raise MeshError(f"{where}: a second property {_shown(tokens[-1])} in element '{elements[-1].name}'; "
                            "expected each property of an element once")
        elif tokens[0] == "property" and elements and len(tokens) == 3 and tokens[1] in _PLY_TYPES:
            elements[-1].properties.append((tokens[2], _PLY_TYPES[tokens[1]], None))
        elif (tokens[0] == "property" and elements and len(tokens) == 5 and tokens[1] == "list"
              and tokens[2] in _PLY_TYPES and tokens[3] in _PLY_TYPES and _PLY_TYPES[tokens[2]][0] in "iu"):
            elements[-1].properties.append((tokens[4], _PLY_TYPES[tokens[3]], _PLY_TYPES[tokens[2]]))
        else:
            raise MeshError(f"{where}: unexpected PLY header line {_shown(' '.join(tokens))}; expected 'format ascii|"
                            "binary_little_endian|binary_big_endian 1.0' (once), 'element NAME COUNT', 'property "
                            "TYPE NAME', 'property list COUNT_TYPE TYPE NAME' (after an element), 'comment ...' "
                            "or 'end_header'")
    if order == "?":
        raise MeshError(f"{path}: the PLY header has no 'format' line; expected 'format ascii 1.0' (or "
                        "binary_little_endian / binary_big_endian)")
    return order, elements, position, number + 1


def _ply_ascii_rows(path: str, body: bytes, first_line: int, elements: list):
    """{element name: (rows: list of token lists, their line numbers)} of the vertex and face
    elements of an ASCII PLY body, every element's rows checked against its properties."""
    lines = body.decode("ascii", errors="replace").replace("\r\n", "\n").replace("\r", "\n").split("\n")
    rows = ((first_line + k, line.split()) for k, line in enumerate(lines))
    rows = ((n, tokens) for n, tokens in rows if tokens)
    kept = {}
    for element in elements:
        fixed = all(kind is None for _, _, kind in element.properties)
        names = " ".join(name if kind is None else f"{name}[]" for name, _, kind in element.properties)
        keep = element.name in ("vertex", "face")
        tokens_of, lines_of = [], []
        for index in range(element.count):
            number, tokens = next(rows, (None, None))
            if number is None:
                raise MeshError(f"{path}: the data ends in {element.name} {index + 1} of the {element.count} that "
                                f"the header declares ({element.declared()}): the file is truncated, or the count "
                                "is wrong")
            where = f"{path}:{number}: {element.name} {index + 1} of {element.count}"
            if fixed:
                if len(tokens) != len(element.properties):
                    raise MeshError(f"{where}: {len(tokens)} values; expected {len(element.properties)} ({names}) "
                                    "(a count in the header wrong?)")
            else:
                at = 0
                for name, _, kind in element.properties:
                    if kind is not None:
                        try:
                            length = _int(tokens[at]) if at < len(tokens) else -1
                        except ValueError:
                            length = -1
                        if length < 0:
                            raise MeshError(f"{where}: expected the length of list '{name}' (a whole number >= 0), "
                                            f"got {tokens[at] if at < len(tokens) else 'the end of the line'!r}")
                        at += length
                    at += 1
                if at != len(tokens):
                    raise MeshError(f"{where}: {len(tokens)} values; expected {at} ({names}, each list its length "
                                    "then its values) (a count in the header wrong?)")
            if keep:
                tokens_of.append(tokens)
                lines_of.append(number)
        kept[element.name] = (tokens_of, lines_of)
    number, tokens = next(rows, (None, None))
    if number is not None:
        declared = ", ".join(f"'element {e.name} {e.count}'" for e in elements)
        raise MeshError(f"{path}:{number}: data after the elements the header declares ({declared}); expected the "
                        "end of the file (a count in an 'element' line too small?)")
    return kept


def _ply_ascii_columns(path: str, element: _PlyElement, rows, lines, wanted: list[str]) -> dict:
    """{property: (N,) float64} of the fixed-size properties ``wanted`` of an ASCII element, each
    rounded to its declared type (a float property to float32, as a binary file stores it)."""
    def positions(tokens) -> dict:  # where each fixed-size property is in a row
        at, where = 0, {}
        for name, _, kind in element.properties:
            if kind is None:
                where[name], at = at, at + 1
            else:
                at += 1 + int(tokens[at])
        return where

    fixed = None if any(kind is not None for _, _, kind in element.properties) else positions([])
    columns = {}
    for name in wanted:
        declared = next(value for p, value, _ in element.properties if p == name)
        column = np.empty(len(rows))
        for k, tokens in enumerate(rows):
            position = fixed[name] if fixed else positions(tokens)[name]
            try:
                column[k] = _float(tokens[position])
            except ValueError:
                raise MeshError(f"{path}:{lines[k]}: {element.name} {k + 1}: property '{name}' is "
                                f"{tokens[position]!r}, not a number") from None
        if declared[0] in "iu":
            with np.errstate(invalid="ignore"):
                bad = ~(np.mod(column, 1) == 0) | (column < np.iinfo(declared).min) | (column > np.iinfo(declared).max)
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                value = rows[k][fixed[name] if fixed else positions(rows[k])[name]]
                raise MeshError(f"{path}:{lines[k]}: {element.name} {k + 1}: property '{name}' is {value!r}; "
                                "expected a whole number that fits its declared type")
        else:
            column = column.astype(declared).astype(np.float64)
        columns[name] = column
    return columns


def _ply_ascii_lists(path: str, element: _PlyElement, rows, lines, wanted: str) -> list:
    """The integer lists of the list property ``wanted`` of an ASCII element, one a row."""
    lists = []
    for k, tokens in enumerate(rows):
        at = 0
        for name, _, kind in element.properties:
            if kind is None:
                at += 1
                continue
            length = int(tokens[at])
            if name == wanted:
                try:
                    lists.append([_int(t) for t in tokens[at + 1:at + 1 + length]])
                except ValueError as error:
                    raise MeshError(f"{path}:{lines[k]}: {element.name} {k + 1}: {_not_whole(error.args[0])} (in list "
                                    f"'{name}')") from None
            at += 1 + length
    return lists


def _ply_binary(path: str, body: bytes, order: str, elements: list):
    """{element name: data} of a binary PLY body: a structured array for an element of fixed-size
    properties (or whose lists all have the first row's lengths), else a list of row dicts."""
    import struct

    codes = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f", "f8": "d"}
    offset, kept = 0, {}

    def truncated(element, index):
        raise MeshError(f"{path}: the binary data ends in {element.name} {index + 1} of the {element.count} that "
                        f"the header declares ({element.declared()}): the file is truncated, or the count is wrong")

    def negative(element, index, name, length):
        raise MeshError(f"{path}: {element.name} {index + 1} of {element.count}: list '{name}' has the length "
                        f"{length}; expected a length >= 0 (a corrupt file?)")

    for element in elements:
        lengths = {}
        if element.count == 0:
            kept[element.name] = []
            continue
        if any(kind is not None for _, _, kind in element.properties):
            at = offset  # the list lengths of the first row
            for name, value, kind in element.properties:
                if kind is None:
                    at += int(value[1])
                    continue
                if at + int(kind[1]) > len(body):
                    truncated(element, 0)
                lengths[name] = struct.unpack_from(order + codes[kind], body, at)[0]
                if lengths[name] < 0:
                    negative(element, 0, name, lengths[name])
                at += int(kind[1]) + lengths[name] * int(value[1])
                if at > len(body):  # the first row alone runs past the file (a huge list length: no dtype for it)
                    truncated(element, 0)
        fields = []
        for k, (name, value, kind) in enumerate(element.properties):
            if kind is not None:
                fields.append((f"n{k}", order + kind))
                fields.append((f"p{k}", order + value, (lengths[name],)) if lengths[name] != 1
                              else (f"p{k}", order + value))
            else:
                fields.append((f"p{k}", order + value))
        dtype = np.dtype(fields)
        uniform = len(body) - offset >= dtype.itemsize * element.count
        if uniform:
            array = np.frombuffer(body, dtype, element.count, offset)
            uniform = all(np.all(array[f"n{k}"] == lengths[name])
                          for k, (name, _, kind) in enumerate(element.properties) if kind is not None)
        if uniform:
            offset += dtype.itemsize * element.count
            kept[element.name] = {name: array[f"p{k}"].reshape(element.count, -1) if kind is not None
                                  else array[f"p{k}"] for k, (name, _, kind) in enumerate(element.properties)}
            continue
        rows = []  # lists of different lengths: row by row
        for index in range(element.count):
            row = {}
            for name, value, kind in element.properties:
                try:
                    if kind is None:
                        row[name] = struct.unpack_from(order + codes[value], body, offset)[0]
                        offset += int(value[1])
                    else:
                        length = struct.unpack_from(order + codes[kind], body, offset)[0]
                        if length < 0:
                            negative(element, index, name, length)
                        offset += int(kind[1])
                        row[name] = struct.unpack_from(f"{order}{length}{codes[value]}", body, offset)
                        offset += length * int(value[1])
                except struct.error:
                    truncated(element, index)
            rows.append(row)
        kept[element.name] = rows
    if offset != len(body):
        declared = ", ".join(f"'element {e.name} {e.count}'" for e in elements)
        raise MeshError(f"{path}: {_plural(len(body) - offset, 'byte')} after the elements the header declares "
                        f"({declared}); expected the end of the file (a count in an 'element' line too small?)")
    return kept


def _read_ply(path: str, data: bytes) -> Mesh:
    """Read a PLY file, ASCII or binary: the x y z (and nx ny nz, kept as the normals) of its
    'vertex' element, the vertex_indices (or vertex_index) lists of its 'face' element,
    fan-triangulated in file order; other elements and properties are checked and skipped. Every
    element must have exactly the rows the header declares."""
    order, elements, offset, first_line = _ply_header(path, data)
    by_name = {e.name: e for e in elements}
    vertex, face = by_name.get("vertex"), by_name.get("face")
    if vertex is None or face is None:
        raise MeshError(f"{path}: the PLY header declares no '{'vertex' if vertex is None else 'face'}' element; "
                        "expected a mesh of 'vertex' and 'face' elements")
    names = {name: kind for name, _, kind in vertex.properties}
    if not all(axis in names and names[axis] is None for axis in "xyz"):
        raise MeshError(f"{path}: the 'vertex' element ({vertex.declared()}) has no x, y and z properties")
    lists = [name for name, _, kind in face.properties if kind is not None and name in _PLY_FACE_LISTS]
    if not lists:
        raise MeshError(f"{path}: the 'face' element ({face.declared()}) has no list property 'vertex_indices' "
                        "(or 'vertex_index')")
    if vertex.count == 0 or face.count == 0:
        raise MeshError(f"{path}: the header declares {_plural(vertex.count, 'vertex', 'vertices')} and "
                        f"{_plural(face.count, 'face')}; expected a mesh with at least one face")
    with_normals = all(axis in names and names[axis] is None for axis in ("nx", "ny", "nz"))
    wanted = ["x", "y", "z"] + (["nx", "ny", "nz"] if with_normals else [])
    body = data[offset:]
    face_lines = None
    if order is None:
        kept = _ply_ascii_rows(path, body, first_line, elements)
        columns = _ply_ascii_columns(path, vertex, *kept["vertex"], wanted)
        polygons = _ply_ascii_lists(path, face, *kept["face"], lists[0])
        face_lines = kept["face"][1]
    else:
        kept = _ply_binary(path, body, order, elements)
        vertices, faces = kept["vertex"], kept["face"]
        if isinstance(vertices, list):
            columns = {name: np.array([row[name] for row in vertices], np.float64) for name in wanted}
        else:
            columns = {name: np.asarray(vertices[name], np.float64) for name in wanted}
        polygons = [row[lists[0]] for row in faces] if isinstance(faces, list) else faces[lists[0]]
        value_type = next(value for name, value, kind in face.properties if name == lists[0])
        if value_type.startswith("f"):  # float indices: whole numbers only, as the ASCII reader takes them
            _check_whole_indices(path, polygons, face.count, vertex.count, np.dtype(value_type))
        if isinstance(polygons, np.ndarray):
            polygons = polygons.astype(np.int64)
        else:
            polygons = [np.asarray(p).astype(np.int64) for p in polygons]
    positions = np.stack([columns[a] for a in "xyz"], axis=1)
    normals = np.stack([columns[a] for a in ("nx", "ny", "nz")], axis=1) if with_normals else None
    sizes = np.fromiter((len(p) for p in polygons), np.int64, len(polygons))
    if (sizes < 3).any():
        k = int(np.flatnonzero(sizes < 3)[0])
        where = f"{path}:{face_lines[k]}" if face_lines else path
        raise MeshError(f"{where}: face {k + 1} of {face.count}: {_plural(int(sizes[k]), 'corner')}; a face needs "
                        "at least 3")
    try:
        flat = np.concatenate([np.asarray(p, np.int64).ravel() for p in polygons]) if isinstance(polygons, list) \
            else polygons.ravel()
    except OverflowError:  # an ASCII index past int64: out of range of any vertex list
        k = next(k for k, p in enumerate(polygons) if any(not -2 ** 63 <= v < 2 ** 63 for v in p))
        value = next(v for v in polygons[k] if not -2 ** 63 <= v < 2 ** 63)
        where = f"{path}:{face_lines[k]}" if face_lines else path
        raise MeshError(f"{where}: face {k + 1} of {face.count}: vertex index {shown(value)} out of range (the "
                        f"file has {_plural(vertex.count, 'vertex', 'vertices')}, indices 0..{vertex.count - 1})") from None
    outside = (flat < 0) | (flat >= vertex.count)
    if outside.any():
        k = int(np.searchsorted(np.cumsum(sizes), int(np.flatnonzero(outside)[0]), side="right"))
        where = f"{path}:{face_lines[k]}" if face_lines else path
        raise MeshError(f"{where}: face {k + 1} of {face.count}: vertex index {int(flat[outside][0])} out of range "
                        f"(the file has {_plural(vertex.count, 'vertex', 'vertices')}, indices 0..{vertex.count - 1})")
    if isinstance(polygons, np.ndarray):
        faces = fan_triangulate([polygons])
    else:
        faces = _triangulate_in_file_order(polygons)
    return Mesh(positions, faces, normals, name=os.path.basename(path))


def _check_whole_indices(path: str, polygons, count: int, vertex_count: int, dtype) -> None:
    """MeshError naming the first face of a binary PLY whose float vertex index is not a whole
    number (2.7, NaN, inf) or is beyond int64 (out of range of any vertex list): the ASCII reader
    refuses the same text, and a cast would truncate 2.7 to 2 silently. polygons: (F, n) float
    array or F arrays of floats, of ``dtype`` (float32 or float64: how the value is shown)."""
    rows = list(polygons) if not isinstance(polygons, np.ndarray) else polygons.reshape(len(polygons), -1)
    flat = np.concatenate([np.ravel(row) for row in rows]).astype(np.float64)
    with np.errstate(invalid="ignore"):
        bad = ~(np.isfinite(flat) & (np.floor(flat) == flat) & (np.abs(flat) < 2.0 ** 63))
    if not bad.any():
        return
    first = int(np.flatnonzero(bad)[0])
    face = int(np.searchsorted(np.cumsum([np.size(row) for row in rows]), first, side="right"))
    value = dtype.type(flat[first])
    if np.isfinite(value) and np.floor(value) == value:  # a whole number beyond int64: past every vertex list
        raise MeshError(f"{path}: face {face + 1} of {count}: vertex index {str(value)} out of range (the file has "
                        f"{_plural(vertex_count, 'vertex', 'vertices')}, indices 0..{vertex_count - 1})")
    raise MeshError(f"{path}: face {face + 1} of {count}: vertex index {str(value)} is not a whole number "
                    "(a float list of vertex_indices must hold whole numbers)")


#: The formats read by softraster itself: extension -> (reader, what the file should be).
_OWN_READERS = {"obj": (_read_obj, "an OBJ file"), "off": (_read_off, "an OFF file"),
                "ply": (_read_ply, "a PLY file"), "stl": (_read_stl, "an STL file")}


def _file_normals(trimesh, path: str, vertex_count: int, face_count: int):
    """The per-vertex normals a file read by trimesh stores, or None.

    trimesh.load keeps vertices and faces in file order (process=False) but recomputes the
    normals, so they are read again from the format's own loader when it has one.
    """
    extension = _extension(path)
    loader = getattr(trimesh.exchange.load, "mesh_loaders", {}).get(extension)
    if loader is None:
        return None
    try:
        with open(path, "rb") as handle:
            fields = loader(handle, file_type=extension)
    except Exception:  # the geometry was read by trimesh.load already; normals are optional
        return None
    normals = fields.get("vertex_normals") if isinstance(fields, dict) else None
    if normals is None or np.shape(fields.get("faces")) != (face_count, 3):
        return None
    normals = np.asarray(normals, dtype=np.float64)
    return normals if normals.shape == (vertex_count, 3) else None


def _extension(path: str) -> str:
    """The lower-case extension of ``path`` without its dot ('obj', 'tar.gz'; '' for none)."""
    name = os.path.basename(path).lower()
    for double in ("tar.gz", "tar.bz2"):
        if name.endswith("." + double):
            return double
    return name.rpartition(".")[2] if "." in name else ""


def _trimesh_formats(trimesh) -> tuple[set, set]:
    """(the extensions trimesh is given: its mesh and archive loaders, less softraster's own
    formats; those of them it can read now, its optional packages for the others missing)."""
    load = trimesh.exchange.load
    loaders = set(getattr(load, "mesh_loaders", {})) | set(getattr(load, "compressed_loaders", {}))
    available = set(load.mesh_formats()) | set(getattr(load, "compressed_loaders", {}))
    ignored = set(_OWN_READERS) | {"stl_ascii"}
    return loaders - ignored, available - ignored


def _missing_package(error: ImportError) -> str:
    """The package an ImportError of trimesh's asks for: its name, or the one in its message
    ("missing `pip install pycollada`", "No module named 'lxml'")."""
    text = str(error)
    found = re.search(r"pip install ([\w.\-\[\]]+)", text) or re.search(r"No module named '([\w.]+)'", text)
    return found.group(1).split(".")[0] if found else (getattr(error, "name", None) or "")


#: What a file read by trimesh should be, by extension (the others: "a valid .EXT file").
_TRIMESH_EXPECTED = {"glb": "a binary glTF 2.0 (.glb) file", "gltf": "a glTF 2.0 file (JSON, its buffers beside it)",
                     "zip": "a zip archive of mesh files", "tar.gz": "a gzip-compressed tar archive of mesh files",
                     "tar.bz2": "a bzip2-compressed tar archive of mesh files", "bz2": "a bzip2-compressed mesh file"}


def _read_with_trimesh(path: str) -> Mesh:
    try:
        import trimesh
    except ImportError as error:  # pragma: no cover - trimesh is a runtime dependency
        raise MeshError(f"{path}: reading this format needs trimesh ({error})") from None
    extension = _extension(path)
    known, available = _trimesh_formats(trimesh)
    if extension not in known:
        listed = ", ".join("." + e for e in sorted(set(_OWN_READERS) | available))
        what = f"the extension '.{extension}'" if extension else "no extension"
        hint = ("; a compressed file: decompress it first" if extension in ("gz", "xz", "zst", "bz", "7z", "rar")
                else "")
        raise MeshError(f"{path}: has {what}, which names no mesh format{hint}; expected one of: {listed}")
    expected = _TRIMESH_EXPECTED.get(extension, f"a valid .{extension} file")
    start = _file_bytes(path, expected, 16)  # readable, not empty
    if extension not in ("zip", "tar.gz", "tar.bz2", "bz2"):
        _refuse_compressed(path, start, expected)
    try:
        loaded = trimesh.load(path, file_type=extension, process=False, force="mesh")
    except ImportError as error:  # an optional dependency of trimesh for this format
        package = _missing_package(error)
        needs = (f"the Python package '{package}', which trimesh uses for it (pip install {package.replace('_', '-')})"
                 if package else f"an optional package of trimesh ({error})")
        raise MeshError(f"{path}: reading .{extension} files needs {needs}") from None
    except Exception:  # trimesh raises many types for malformed files; its words are of its insides
        raise MeshError(f"{path}: cannot be read as {expected}: the file is malformed or truncated") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(f"{path}: contains no triangle faces")
    vertices, faces = np.asarray(loaded.vertices), np.asarray(loaded.faces)
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        bad = int(faces.min()) if faces.min() < 0 else int(faces.max())
        raise MeshError(f"{path}: a face index {bad} out of range (the file has "
                        f"{_plural(len(vertices), 'vertex', 'vertices')}, indices 0..{len(vertices) - 1})")
    normals = _file_normals(trimesh, path, len(vertices), len(faces))
    return Mesh(vertices, faces, normals, name=os.path.basename(path))


#: Archives whose one mesh member softraster's own readers read when its format is theirs (other
#: members and formats: trimesh, as before).
_ARCHIVES = ("zip", "tar.gz", "tar.bz2", "bz2")


def _archived_mesh(path: str) -> tuple[str, bytes] | None:
    """(label, bytes) of the one mesh an archive ``path`` holds, when softraster's own readers read
    its format (``archive.zip/mesh.obj``); None when it holds none of theirs, or meshes of other
    formats besides (trimesh reads it). A bzip2 file's member is its name without ``.bz2``; one
    that names no format is a MeshError, as is an archive that cannot be read or holds several of
    them."""
    import bz2
    import lzma
    import tarfile
    import zipfile
    import zlib

    extension = _extension(path)
    expected = _TRIMESH_EXPECTED[extension]
    _file_bytes(path, expected, 16)  # readable, not empty
    try:
        if extension == "bz2":
            inner = os.path.basename(path)[:-len(".bz2")]
            if _extension(inner) not in _OWN_READERS and _extension(inner) not in ("glb", "gltf"):
                raise MeshError(f"{path}: a bzip2-compressed file whose name ('{inner}' inside) names no mesh format; "
                                "expected NAME.obj.bz2, NAME.ply.bz2, NAME.off.bz2 or NAME.stl.bz2")
            if _extension(inner) not in _OWN_READERS:
                return None
            with bz2.open(path, "rb") as stream:
                return f"{path}/{inner}", stream.read()
        if extension == "zip":
            with zipfile.ZipFile(path) as archive:
                names = [info.filename for info in archive.infolist() if not info.is_dir()]
                meshes = [name for name in names if name.lower().endswith(MESH_EXTENSIONS) and not _archive_litter(name)]
                if len(meshes) != 1 or _extension(meshes[0]) not in _OWN_READERS:
                    return _several(path, meshes, names)
                return f"{path}/{meshes[0]}", archive.read(meshes[0])
        with tarfile.open(path, "r:gz" if extension == "tar.gz" else "r:bz2") as archive:
            members = [member for member in archive.getmembers() if member.isfile()]
            meshes = [member for member in members
                      if member.name.lower().endswith(MESH_EXTENSIONS) and not _archive_litter(member.name)]
            if len(meshes) != 1 or _extension(meshes[0].name) not in _OWN_READERS:
                return _several(path, [member.name for member in meshes], [member.name for member in members])
            return f"{path}/{meshes[0].name}", archive.extractfile(meshes[0]).read()
    except MeshError:
        raise
    except (OSError, EOFError, zipfile.BadZipFile, tarfile.TarError, ValueError, RuntimeError, zlib.error,
            lzma.LZMAError, NotImplementedError) as error:  # (a damaged member's stream, a compression zipfile lacks)
        raise MeshError(f"{path}: cannot be read as {expected} ({str(error) or type(error).__name__})") from None


def _archive_litter(name: str) -> bool:
    """Whether an archive member is what an archiver adds beside the files: macOS's resource forks
    (``__MACOSX/``, ``._NAME``, what Finder's Compress writes), not a mesh of its own."""
    parts = name.replace("\\", "/").split("/")
    return "__MACOSX" in parts or parts[-1].startswith("._")


def _several(path: str, meshes: list, names: list) -> None:
    """None for an archive trimesh reads (no mesh of the own formats, or one of another format);
    MeshError for one that holds several meshes (which of them would be drawn is not said), or
    whose files ``names`` (litter aside) include none of a mesh format trimesh knows (an empty
    archive too: trimesh would only say it found no faces)."""
    if len(meshes) > 1:
        shown_names = ", ".join(meshes[:5]) + (", ..." if len(meshes) > 5 else "")
        raise MeshError(f"{path}: holds {len(meshes)} mesh files ({shown_names}); expected an archive of one mesh")
    if not meshes:
        files = [name for name in names if not _archive_litter(name)]
        try:
            import trimesh
            known = _trimesh_formats(trimesh)[0] - set(_ARCHIVES)
        except ImportError:  # pragma: no cover - trimesh is a runtime dependency
            known = set()
        if not any(_extension(name.rsplit("/", 1)[-1]) in known for name in files):
            shown_names = ", ".join(files[:5]) + (", ..." if len(files) > 5 else "")
            held = f"holds no mesh file ({_plural(len(files), 'file')}: {shown_names})" if files else "holds no files"
            listed = ", ".join(MESH_EXTENSIONS)
            raise MeshError(f"{path}: {held}; expected an archive of one mesh ({listed})")
    return None


def load_mesh(path) -> Mesh:
    """Read a mesh file: OBJ, OFF, PLY (ASCII and binary) and STL (ASCII and binary) with
    softraster's own readers (polygons fan-triangulated in file order, the file's vertex normals
    kept: OBJ vn, PLY nx ny nz, NOFF), also as the one mesh of a .zip, .tar.gz, .tar.bz2 or of a
    NAME.obj.bz2 (errors name ``archive.zip/mesh.obj``); any other format trimesh reads (GLB,
    glTF, ...) through trimesh (the file's vertex normals kept where trimesh's loader for the
    format returns them).

    A relative path that is not a file in the working folder is looked up in the folders of
    SOFTRASTER_MESH_PATH (default: the project's ``../shared/meshes``), as scene files do
    (:func:`find_mesh_file`): ``load_mesh("suzanne.obj")``.

    Raises MeshError naming the file (and the line, for text formats) and what was expected for a
    missing, unreadable, empty, compressed, truncated or malformed file, or an unknown extension.
    """
    path = find_mesh_file(path)
    reader = _OWN_READERS.get(_extension(path))
    if reader is None and _extension(path) in _ARCHIVES:
        archived = _archived_mesh(path)
        if archived is not None:  # the one mesh of an archive, in one of the own formats
            label, data = archived
            read, kind = _OWN_READERS[_extension(label)]
            if not data:
                raise MeshError(f"{label}: is empty (0 bytes); expected {kind}")
            mesh = read(label, data)
            return Mesh(mesh.positions, mesh.faces, mesh.normals, name=os.path.basename(path))
    if reader is None:
        return _read_with_trimesh(path)
    read, kind = reader
    return read(path, _file_bytes(path, kind))
