"""Built-in procedural meshes (no file needed). All faces counter-clockwise seen from outside.

Each function returns a :class:`~softraster.mesh.Mesh` with analytic normals where the
surface has them (sphere, torus, plane) and area-weighted normals otherwise (cube: shared
corners; use ``flat`` shading for crisp faces).
"""

from __future__ import annotations

import math

import numpy as np

from .conventions import checked_count, checked_number
from .errors import ParameterError
from .mesh import Mesh


# ``name`` is the built-in mesh and its parameter, "cube size", so that the message cannot be read
# as another option's (the frame's --size) and always says which mesh: one form wherever it is given
# (the API, a scene file's [mesh] table, the command line's cube:size=0).


def _positive(name: str, value) -> float:
    return checked_number(name, value, "a finite number > 0", 0.0, above=True)


def icosphere(subdivisions: int = 3, radius: float = 1.0) -> Mesh:
    """Icosahedron subdivided ``subdivisions`` times (20 * 4^s faces), projected on the sphere."""
    subdivisions = checked_count("icosphere subdivisions", subdivisions, 0, 8)
    radius = _positive("icosphere radius", radius)
    t = (1.0 + 5.0**0.5) / 2.0
    positions = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
        dtype=np.float64,
    )
    faces = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]],
        dtype=np.int64,
    )
    positions /= np.linalg.norm(positions, axis=1, keepdims=True)
    for _ in range(subdivisions):
        edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        unique_edges, edge_index = np.unique(edges, axis=0, return_inverse=True)
        midpoints = positions[unique_edges].mean(axis=1)
        midpoints /= np.linalg.norm(midpoints, axis=1, keepdims=True)
        mid = edge_index.reshape(-1, 3) + positions.shape[0]  # midpoints of edges (ab, bc, ca)
        positions = np.concatenate([positions, midpoints])
        a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
        ab, bc, ca = mid[:, 0], mid[:, 1], mid[:, 2]
        faces = np.stack(
            [np.stack([a, ab, ca], 1), np.stack([b, bc, ab], 1), np.stack([c, ca, bc], 1), np.stack([ab, bc, ca], 1)],
            axis=1,
        ).reshape(-1, 3)
    return Mesh(positions * radius, faces, positions.copy(), name=f"icosphere({subdivisions})")


def _sin_cos(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sin, cos) of a short 1-D array of angles (a ring's or a segment's, at most 4096) with
    Python's math, the C library's functions: numpy's float64 kernels may differ by CPU."""
    values = [float(a) for a in angles]
    return np.array([math.sin(a) for a in values]), np.array([math.cos(a) for a in values])


def uv_sphere(rows: int = 16, cols: int = 32, radius: float = 1.0) -> Mesh:
    """Latitude-longitude sphere: ``rows`` bands, ``cols`` segments, poles on +-y."""
    rows = checked_count("uv_sphere rows", rows, 2, 4096)
    cols = checked_count("uv_sphere cols", cols, 3, 4096)
    radius = _positive("uv_sphere radius", radius)
    theta = np.linspace(0.0, np.pi, rows + 1)[1:-1]  # inner latitude rings, from +y down
    phi = np.arange(cols) * (2.0 * np.pi / cols)
    sin_theta, cos_theta = _sin_cos(theta)
    sin_phi, cos_phi = _sin_cos(phi)
    ring = np.stack(
        [sin_theta[:, None] * sin_phi[None], np.repeat(cos_theta[:, None], cols, 1),
         sin_theta[:, None] * cos_phi[None]],
        axis=-1,
    ).reshape(-1, 3)
    positions = np.concatenate([[[0.0, 1.0, 0.0]], ring, [[0.0, -1.0, 0.0]]])
    top, bottom = 0, positions.shape[0] - 1
    j = np.arange(cols)
    j1 = (j + 1) % cols
    index = lambda r, c: 1 + r * cols + c  # noqa: E731
    cap_top = np.stack([np.full(cols, top), index(0, j), index(0, j1)], 1)
    r = np.arange(rows - 2)[:, None]
    quads_a = np.stack([index(r, j), index(r + 1, j), index(r + 1, j1)], -1).reshape(-1, 3)
    quads_b = np.stack([index(r, j), index(r + 1, j1), index(r, j1)], -1).reshape(-1, 3)
    band = np.stack([quads_a, quads_b], 1).reshape(-1, 3)
    cap_bottom = np.stack([np.full(cols, bottom), index(rows - 2, j1), index(rows - 2, j)], 1)
    faces = np.concatenate([cap_top, band, cap_bottom])
    return Mesh(positions * radius, faces, positions.copy(), name=f"uv_sphere({rows},{cols})")


def torus(major_radius: float = 1.0, minor_radius: float = 0.35, major_segments: int = 48, minor_segments: int = 24) -> Mesh:
    """Torus around the y axis (its outer radius major_radius + minor_radius must be finite)."""
    major_radius = _positive("torus major_radius", major_radius)
    minor_radius = _positive("torus minor_radius", minor_radius)
    if not math.isfinite(major_radius + minor_radius):  # the outermost ring's coordinates
        raise ParameterError("torus minor_radius", f"a radius whose sum with major_radius {major_radius:g} is finite",
                             minor_radius)
    major_segments = checked_count("torus major_segments", major_segments, 3, 4096)
    minor_segments = checked_count("torus minor_segments", minor_segments, 3, 4096)
    u = np.arange(major_segments) * (2 * np.pi / major_segments)
    v = np.arange(minor_segments) * (2 * np.pi / minor_segments)
    (sin_u, cos_u), (sin_v, cos_v) = _sin_cos(u), _sin_cos(v)
    shape = (major_segments, minor_segments)
    cos_U, sin_U = np.broadcast_to(cos_u[:, None], shape), np.broadcast_to(sin_u[:, None], shape)
    cos_V, sin_V = np.broadcast_to(cos_v[None, :], shape), np.broadcast_to(sin_v[None, :], shape)
    centre = np.stack([cos_U, np.zeros(shape), -sin_U], -1)
    normal = cos_V[..., None] * centre + sin_V[..., None] * np.array([0.0, 1.0, 0.0])
    positions = (major_radius * centre + minor_radius * normal).reshape(-1, 3)
    i = np.arange(major_segments)[:, None]
    j = np.arange(minor_segments)[None, :]
    idx = lambda a, b: (a % major_segments) * minor_segments + (b % minor_segments)  # noqa: E731
    tri_a = np.stack([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)], -1).reshape(-1, 3)
    tri_b = np.stack([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)], -1).reshape(-1, 3)
    faces = np.stack([tri_a, tri_b], 1).reshape(-1, 3)
    return Mesh(positions, faces, normal.reshape(-1, 3), name="torus")


def cube(size: float = 1.0) -> Mesh:
    """Axis-aligned cube of edge ``size`` centred on the origin; 8 shared corners, 12 faces."""
    half = _positive("cube size", size) / 2.0
    corners = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], dtype=np.float64) * half
    faces = np.array(
        [[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
         [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]],
        dtype=np.int64,
    )
    return Mesh(corners, faces, None, name="cube")


def plane(width: float = 2.0, height: float = 2.0, segments_x: int = 1, segments_y: int = 1) -> Mesh:
    """A grid in the z = 0 plane facing +z, centred on the origin."""
    width, height = _positive("plane width", width), _positive("plane height", height)
    segments_x = checked_count("plane segments_x", segments_x, 1, 4096)
    segments_y = checked_count("plane segments_y", segments_y, 1, 4096)
    xs = np.linspace(-width / 2, width / 2, segments_x + 1)
    ys = np.linspace(-height / 2, height / 2, segments_y + 1)
    X, Y = np.meshgrid(xs, ys, indexing="xy")
    positions = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    j, i = np.meshgrid(np.arange(segments_y), np.arange(segments_x), indexing="ij")
    v00 = j * (segments_x + 1) + i
    v10, v01, v11 = v00 + 1, v00 + segments_x + 1, v00 + segments_x + 2
    faces = np.stack([np.stack([v00, v10, v11], -1), np.stack([v00, v11, v01], -1)], 2).reshape(-1, 3)
    normals = np.tile([0.0, 0.0, 1.0], (positions.shape[0], 1))
    return Mesh(positions, faces, normals, name="plane")


#: name -> constructor, for scene files and the command line.
BUILTIN_MESHES = {"icosphere": icosphere, "uv_sphere": uv_sphere, "torus": torus, "cube": cube, "plane": plane}


def builtin_mesh(name: str, **parameters) -> Mesh:
    """A built-in mesh by name with keyword parameters; ParameterError for unknown names or parameters."""
    if not isinstance(name, str) or name not in BUILTIN_MESHES:
        raise ParameterError("mesh", f"a mesh file or one of the built-in meshes {', '.join(BUILTIN_MESHES)}", name)
    try:
        return BUILTIN_MESHES[name](**parameters)
    except TypeError as error:
        raise ParameterError(f"mesh {name}", f"its parameters only ({error})") from None
