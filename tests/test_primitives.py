"""The built-in meshes: closed ones face outwards (counter-clockwise seen from outside, as GL's
front faces), enclose their analytic volume, and carry normals that point out of the solid; the
bounding sphere holds every point. Checked by the divergence theorem and by hand, not by a render
(GL would be given the same wrong mesh)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softraster import primitives
from softraster.mesh import bounding_sphere


def signed_volume(mesh) -> float:
    """(1/6) sum over faces of a . (b x c): the enclosed volume, positive when every face is
    counter-clockwise seen from outside."""
    a, b, c = (mesh.positions[mesh.faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def from_centre(points: np.ndarray, mesh) -> np.ndarray:
    """Outward directions of a solid centred on the origin: the points themselves."""
    return points


def from_core_circle(points: np.ndarray, mesh) -> np.ndarray:
    """Outward directions of a torus of major radius 1 about the mesh's axis of least extent:
    each point minus the nearest point of the core circle."""
    axis = int(np.argmin(mesh.positions.max(axis=0) - mesh.positions.min(axis=0)))
    flat = points.copy()
    flat[:, axis] = 0.0
    return points - flat / np.linalg.norm(flat, axis=1, keepdims=True)


CLOSED = [
    ("cube", lambda: primitives.cube(2.0), 8.0, 0.0, from_centre),
    ("icosphere", lambda: primitives.icosphere(4), 4 / 3 * math.pi, 0.01, from_centre),
    ("uv_sphere", lambda: primitives.uv_sphere(48, 96), 4 / 3 * math.pi, 0.01, from_centre),
    ("torus", lambda: primitives.torus(1.0, 0.35, 96, 48), 2 * math.pi ** 2 * 1.0 * 0.35 ** 2, 0.01, from_core_circle),
]


@pytest.mark.parametrize("name, make, volume, tolerance, outward", CLOSED, ids=[c[0] for c in CLOSED])
def test_closed_primitives_face_outwards_with_outward_normals(name, make, volume, tolerance, outward):
    mesh = make()
    assert signed_volume(mesh) == pytest.approx(volume, rel=tolerance, abs=1e-12)
    a, b, c = (mesh.positions[mesh.faces[:, k]] for k in range(3))
    face_normal = np.cross(b - a, c - a)
    centre_out = outward((a + b + c) / 3.0, mesh)
    assert (np.einsum("ij,ij->i", face_normal, centre_out) > 0).all()  # every face, not only the sum
    assert (np.einsum("ij,ij->i", mesh.normals, outward(mesh.positions, mesh)) > 0).all()
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, rtol=1e-9)


def test_the_bounding_sphere_is_the_box_centre_and_the_farthest_point():
    generator = np.random.default_rng(5)
    for scale in (1e-3, 1.0, 1e6):
        points = generator.normal(size=(200, 3)) * scale + generator.normal(size=3) * scale
        centre, radius = bounding_sphere(points)
        np.testing.assert_allclose(centre, (points.min(axis=0) + points.max(axis=0)) / 2, rtol=1e-12)
        distances = np.sqrt(((points - centre) ** 2).sum(axis=1))  # brute force
        assert radius == pytest.approx(distances.max(), rel=1e-12)
    centre, radius = bounding_sphere(np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]]))
    assert centre.tolist() == [1.5, 2.0, 0.0] and radius == 2.5


# --- round five of planted bugs: the survivors' tests ---------------------------------------------


@pytest.mark.parametrize("width, height, sx, sy", [(4.0, 2.0, 1, 1), (3.0, 5.0, 3, 2), (2.0, 2.0, 4, 4)])
def test_the_plane_spans_its_width_and_height_and_faces_plus_z(width, height, sx, sy):
    """plane(width, height): the grid [-w/2, w/2] x [-h/2, h/2] at z = 0 (sides given separately),
    every face counter-clockwise seen from +z (cross(b - a, c - a) along +z, so front facing for a
    camera on +z), the faces tiling the rectangle (their areas sum to w h), normals +z."""
    mesh = primitives.plane(width, height, sx, sy)
    np.testing.assert_allclose(mesh.positions.min(axis=0), [-width / 2, -height / 2, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(mesh.positions.max(axis=0), [width / 2, height / 2, 0.0], rtol=0, atol=1e-15)
    a, b, c = (mesh.positions[mesh.faces[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    assert (cross[:, 2] > 0).all() and np.allclose(cross[:, :2], 0.0)
    assert cross[:, 2].sum() / 2.0 == pytest.approx(width * height, rel=1e-12)
    assert mesh.faces.shape == (2 * sx * sy, 3)
    np.testing.assert_array_equal(mesh.normals, np.tile([0.0, 0.0, 1.0], (mesh.vertex_count, 1)))


@pytest.mark.parametrize("rows, cols", [(4, 3), (8, 12), (16, 32)])
def test_uv_sphere_longitudes_are_evenly_spaced_all_around(rows, cols):
    """The cols meridians of uv_sphere(rows, cols) lie at longitudes 2 pi j / cols (atan2(x, z) of
    each ring vertex): evenly spaced over the whole turn, so the last segment is as wide as the
    others; the latitudes are pi i / rows from the +y pole."""
    mesh = primitives.uv_sphere(rows, cols)
    ring = mesh.positions[1:-1].reshape(rows - 1, cols, 3)
    longitude = np.mod(np.arctan2(ring[..., 0], ring[..., 2]), 2 * math.pi)
    expected = 2 * math.pi * np.arange(cols) / cols
    np.testing.assert_allclose(longitude, np.broadcast_to(expected, longitude.shape), rtol=0, atol=1e-12)
    latitude = np.arccos(np.clip(ring[:, 0, 1], -1.0, 1.0))
    np.testing.assert_allclose(latitude, math.pi * np.arange(1, rows) / rows, rtol=0, atol=1e-12)
