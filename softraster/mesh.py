"""Triangle meshes: the ``Mesh`` container, vertex normals and file loading."""

from __future__ import annotations

import os
import pathlib
from dataclasses import dataclass, field

import numpy as np

from .errors import MeshError, checked_path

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
    folders = [scene_folder] if scene_folder else []
    configured = [p for p in os.environ.get(MESH_PATH_VARIABLE, "").split(os.pathsep) if p]
    if configured:
        folders += configured
    elif DEFAULT_MESH_FOLDER.is_dir():
        folders.append(str(DEFAULT_MESH_FOLDER))
    return folders


def mesh_file_path(value, what: str = "mesh file") -> str:
    """``value`` as a path string (str, bytes or os.PathLike, not empty), else MeshError."""
    return checked_path(value, what, MeshError)


def find_mesh_file(name, scene_folder: str | None = None) -> str:
    """Resolve a mesh file name: an absolute path as it is; a relative one in the working folder
    when no scene folder is given, then in :func:`mesh_search_path`. MeshError naming every place
    searched when it is nowhere, and saying so when the name is a folder."""
    name = mesh_file_path(name)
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
    if os.path.isabs(name):
        raise MeshError(f"{name}: no such mesh file")
    hint = "" if os.environ.get(MESH_PATH_VARIABLE) else f" (set {MESH_PATH_VARIABLE} to the folder that holds it)"
    raise MeshError(f"{name}: no such mesh file; searched: {', '.join(candidates)}{hint}")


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


def validate_faces(value, vertex_count: int, name: str = "mesh") -> np.ndarray:
    """Face indices as (F, 3) int64 in [0, vertex_count - 1], else MeshError.

    Accepted: integer arrays of any width and float arrays of whole numbers; rejected with a
    message: booleans, strings, None, complex numbers, fractions, NaN, indices out of range
    (reported as the values given, e.g. 2^63 of a uint64 array, not their int64 wrap-around)."""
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

    positions (V, 3) float64, faces (F, 3) int64 -> (F, 3) float64.
    """
    a, b, c = (positions[faces[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


def area_weighted_vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per-vertex normals: the area-weighted average of the incident face normals.

    positions (V, 3) float64, faces (F, 3) int64 -> normals (V, 3) float64, unit length;
    (0, 0, 0) for a vertex with no face of non-zero area.
    """
    with np.errstate(over="ignore", invalid="ignore"):  # huge or infinite corners: no normal
        weighted = face_normals(positions, faces)  # |n| = 2 area: the weight comes for free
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
    so no overflow for any finite coordinates; the radius is inf only where it is)."""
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
        """A copy centred on its bounding-box centre and scaled to fit a sphere of ``radius``."""
        centre, extent = self.bounding_sphere()
        scale = radius / extent if 0 < extent < np.inf else 1.0
        return Mesh((self.positions - centre) * scale, self.faces, self.normals, name=self.name)


def fan_triangulate(polygons: list[np.ndarray]) -> np.ndarray:
    """Fan-triangulate polygons (v0, v1, v2), (v0, v2, v3), ... as GL_TRIANGLE_FAN does.

    polygons: arrays of corner indices, grouped by corner count (each (P, k) int64, k >= 3).
    Returns (F, 3) int64; the triangles of one polygon are consecutive, polygons keep their order
    when the groups are given in file order (see :func:`_read_obj`).
    """
    pieces = []
    for group in polygons:
        corners = group.shape[1]
        fan = np.stack(
            [np.repeat(group[:, :1], corners - 2, axis=1), group[:, 1:-1], group[:, 2:]], axis=-1
        )  # (P, k - 2, 3)
        pieces.append(fan.reshape(-1, 3))
    return np.concatenate(pieces) if pieces else np.zeros((0, 3), np.int64)


def _obj_index(token: str, count: int, path: str, line_number: int) -> int:
    value = int(token)
    index = value - 1 if value > 0 else count + value  # OBJ: 1-based, negative = relative to the end
    if not 0 <= index < count:
        raise MeshError(f"{path}:{line_number}: index {value} out of range (have {count})")
    return index


def _read_obj(path: str) -> Mesh:
    """Read a Wavefront OBJ: v, vn and f records (other records ignored).

    Polygons are fan-triangulated in file order; a vertex is split where faces use it with
    different normals (``f v//vn``); normals are kept when every face corner names one.
    """
    positions, normals, corners, normal_refs = [], [], [], []
    with open(path, "r", encoding="utf-8", errors="replace") as handle:
        for line_number, line in enumerate(handle, 1):
            parts = line.split()
            if not parts:
                continue
            tag = parts[0]
            try:
                if tag == "v":
                    positions.append([float(x) for x in parts[1:4]])
                    if len(parts) < 4:
                        raise ValueError
                elif tag == "vn":
                    normals.append([float(x) for x in parts[1:4]])
                    if len(parts) < 4:
                        raise ValueError
                elif tag == "f":
                    if len(parts) < 4:
                        raise MeshError(f"{path}:{line_number}: a face needs at least 3 corners")
                    fields = [p.split("/") for p in parts[1:]]
                    corners.append([_obj_index(f[0], len(positions), path, line_number) for f in fields])
                    if all(len(f) >= 3 and f[2] for f in fields):
                        normal_refs.append([_obj_index(f[2], len(normals), path, line_number) for f in fields])
                    else:
                        normal_refs.append(None)
            except MeshError:
                raise
            except ValueError:
                raise MeshError(f"{path}:{line_number}: malformed '{tag}' record: {line.strip()!r}") from None
    if not positions:
        raise MeshError(f"{path}: no vertices ('v' records) found")
    if not corners:
        raise MeshError(f"{path}: no faces ('f' records) found")
    position_array = np.asarray(positions, dtype=np.float64)
    has_normals = all(ref is not None for ref in normal_refs)
    # Triangulate per polygon size, then restore file order with a stable sort on polygon number.
    order, faces_by_size, normal_faces_by_size = [], [], []
    sizes = np.array([len(c) for c in corners])
    for size in np.unique(sizes):
        members = np.flatnonzero(sizes == size)
        group = np.array([corners[i] for i in members], dtype=np.int64)
        faces_by_size.append(fan_triangulate([group]))
        if has_normals:
            normal_faces_by_size.append(fan_triangulate([np.array([normal_refs[i] for i in members], np.int64)]))
        order.append(np.repeat(members, size - 2))
    polygon_of_face = np.concatenate(order)
    file_order = np.argsort(polygon_of_face, kind="stable")
    faces = np.concatenate(faces_by_size)[file_order]
    name = os.path.basename(path)
    if not has_normals:
        return Mesh(position_array, faces, None, name=name)
    normal_faces = np.concatenate(normal_faces_by_size)[file_order]
    pairs = np.stack([faces.ravel(), normal_faces.ravel()], axis=1)
    unique_pairs, inverse = np.unique(pairs, axis=0, return_inverse=True)
    normal_array = np.asarray(normals, dtype=np.float64)[unique_pairs[:, 1]]
    return Mesh(position_array[unique_pairs[:, 0]], inverse.reshape(-1, 3), normal_array, name=name)


def _file_normals(trimesh, path: str, vertex_count: int, face_count: int):
    """The per-vertex normals a file stores (PLY and OFF with nx ny nz), or None.

    trimesh.load keeps vertices and faces in file order (process=False) but recomputes the
    normals, so they are read again from the format's own loader when it has one.
    """
    extension = os.path.splitext(path)[1].lower().lstrip(".")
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


def _read_with_trimesh(path: str) -> Mesh:
    try:
        import trimesh
    except ImportError as error:  # pragma: no cover - trimesh is a runtime dependency
        raise MeshError(f"{path}: reading this format needs trimesh ({error})") from None
    try:
        loaded = trimesh.load(path, process=False, force="mesh")
    except ImportError as error:  # an optional dependency of trimesh for this format
        extension = os.path.splitext(path)[1] or "this format"
        package = getattr(error, "name", None) or str(error)
        raise MeshError(f"{path}: reading {extension} files needs the Python package '{package}', which trimesh "
                        f"uses for it (pip install {package.replace('_', '-')})") from None
    except Exception as error:  # trimesh raises many types for malformed files
        raise MeshError(f"{path}: cannot be read as a mesh ({type(error).__name__}: {error})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(f"{path}: contains no triangle faces")
    normals = _file_normals(trimesh, path, len(loaded.vertices), len(loaded.faces))
    return Mesh(np.asarray(loaded.vertices), np.asarray(loaded.faces), normals, name=os.path.basename(path))


def load_mesh(path) -> Mesh:
    """Read a mesh file: OBJ with softraster's own reader (fan triangulation, file normals kept),
    any other format trimesh reads (PLY, STL, OFF, GLB, ...) through trimesh (the file's vertex
    normals kept where trimesh's loader for the format returns them, as for PLY).

    A relative path that is not a file in the working folder is looked up in the folders of
    SOFTRASTER_MESH_PATH (default: the project's ``../shared/meshes``), as scene files do
    (:func:`find_mesh_file`): ``load_mesh("suzanne.obj")``.

    Raises MeshError naming the file for a missing, unreadable or malformed file.
    """
    path = find_mesh_file(path)
    if path.lower().endswith(".obj"):
        try:
            return _read_obj(path)
        except OSError as error:
            raise MeshError(f"{path}: cannot be read ({error.strerror or error})") from None
    return _read_with_trimesh(path)
