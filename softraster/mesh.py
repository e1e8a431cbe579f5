"""Triangle meshes: the ``Mesh`` container, vertex normals and file loading."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from .errors import MeshError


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
    weighted = face_normals(positions, faces)  # |n| = 2 area: the weight comes for free
    summed = np.zeros_like(positions, dtype=np.float64)
    for corner in range(3):
        np.add.at(summed, faces[:, corner], weighted)
    length = np.linalg.norm(summed, axis=1, keepdims=True)
    return np.divide(summed, length, out=np.zeros_like(summed), where=length > 0)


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
        try:
            positions = np.array(self.positions, dtype=np.float64)
        except (TypeError, ValueError):
            raise MeshError(f"mesh '{self.name}': positions must be numbers of shape (V, 3)") from None
        if positions.ndim != 2 or positions.shape[1] != 3 or positions.shape[0] == 0:
            raise MeshError(f"mesh '{self.name}': positions must have shape (V, 3) with V >= 1, got {positions.shape}")
        faces_in = np.asarray(self.faces)
        if faces_in.size and not np.issubdtype(faces_in.dtype, np.integer):
            if not np.all(np.mod(faces_in, 1) == 0):
                raise MeshError(f"mesh '{self.name}': faces must be integer vertex indices")
        if faces_in.size == 0:
            raise MeshError(f"mesh '{self.name}': has no faces")
        if faces_in.ndim != 2 or faces_in.shape[1] != 3:
            raise MeshError(f"mesh '{self.name}': faces must have shape (F, 3), got {faces_in.shape}")
        faces = faces_in.astype(np.int64)
        low, high = int(faces.min()), int(faces.max())
        if low < 0 or high >= positions.shape[0]:
            raise MeshError(
                f"mesh '{self.name}': face indices must lie in [0, {positions.shape[0] - 1}], found {low}..{high}"
            )
        if self.normals is None:
            normals = area_weighted_vertex_normals(np.nan_to_num(positions), faces)
        else:
            try:
                normals = np.array(self.normals, dtype=np.float64)
            except (TypeError, ValueError):
                raise MeshError(f"mesh '{self.name}': normals must be numbers of shape {positions.shape}") from None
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

    def bounds(self) -> np.ndarray:
        """(2, 3) float64: the minimum and maximum corner of the finite positions."""
        finite = self.positions[np.all(np.isfinite(self.positions), axis=1)]
        return np.stack([finite.min(axis=0), finite.max(axis=0)])

    def normalized(self, radius: float = 1.0) -> "Mesh":
        """A copy centred on its bounding-box centre and scaled to fit a sphere of ``radius``."""
        low, high = self.bounds()
        centre = (low + high) / 2.0
        extent = np.max(np.linalg.norm(self.positions - centre, axis=1))
        scale = radius / extent if extent > 0 else 1.0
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

    Raises MeshError naming the file for a missing, unreadable or malformed file.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MeshError(f"{path}: no such mesh file")
    if path.lower().endswith(".obj"):
        try:
            return _read_obj(path)
        except OSError as error:
            raise MeshError(f"{path}: cannot be read ({error})") from None
    return _read_with_trimesh(path)
