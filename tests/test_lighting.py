"""Lighting: the report's equations, checked against values computed by hand (not by
softraster.lighting), and the three shading models against what the report says of them."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import softraster as sr
from softraster import lighting
from softraster.primitives import icosphere, plane, torus

from helpers import refused

EYE = np.array([0.0, 0.0, 5.0])
FOV = 45.0


# --- helpers written from the equations, independently of softraster.lighting ---------------


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def report_colour(P, N, light, eye, ka=0.1, kd=0.7, ks=0.5, n=32.0, light_colour=1.0, blinn=False):
    """k_a + c (max(N.L, 0) k_d + max(R.V, 0)^n k_s), R = 2 (N.L) N - L; P, N (..., 3) -> (..., 3)."""
    P = np.asarray(P, dtype=np.float64)
    N = unit(np.broadcast_to(N, P.shape))
    L = unit(np.asarray(light) - P)
    V = unit(np.asarray(eye) - P)
    NL = np.sum(N * L, axis=-1)
    if blinn:
        cosine = np.sum(N * unit(L + V), axis=-1)
    else:
        R = 2.0 * NL[..., None] * N - L
        cosine = np.sum(R * V, axis=-1)
    rgb = lambda k: np.broadcast_to(np.asarray(k, dtype=np.float64), (3,))  # noqa: E731
    I_d = np.maximum(NL, 0.0)[..., None] * rgb(kd)
    I_s = (np.maximum(cosine, 0.0) ** n)[..., None] * rgb(ks)
    return rgb(ka) + rgb(light_colour) * (I_d + I_s)


def pixel_on_plane(column, row, size, eye_distance=5.0, fov=FOV):
    """World point (x, y, 0) seen at image pixel (row from the top) with the camera on +z."""
    width, height = size
    j = height - 1 - row
    x_ndc = (column + 0.5) * 2.0 / width - 1.0
    y_ndc = (j + 0.5) * 2.0 / height - 1.0
    half = eye_distance * math.tan(math.radians(fov) / 2.0)
    return np.array([x_ndc * half * width / height, y_ndc * half, 0.0])


def plane_points(size):
    rows, columns = np.mgrid[0 : size[1], 0 : size[0]]
    return np.stack([pixel_on_plane(c, r, size) for r, c in zip(rows.ravel(), columns.ravel())]).reshape(
        size[1], size[0], 3
    )


def render_plane(shading, light, material=None, size=(65, 65), segments=1, normals=None):
    mesh = plane(width=8.0, height=8.0, segments_x=segments, segments_y=segments)
    if normals is not None:
        mesh = sr.Mesh(mesh.positions, mesh.faces, normals)
    return sr.render(mesh, sr.Camera(eye=tuple(EYE), fov_y=FOV), size, shading, light=light, material=material)


# --- the pure functions ------------------------------------------------------------------------


def test_reflect_is_glsl_reflect_and_mirrors_about_the_normal():
    N = unit([[0.0, 0.0, 1.0], [1.0, 1.0, 0.0]])
    L = unit([[0.0, 0.6, 0.8], [1.0, 0.0, 0.0]])
    R = lighting.reflect(-L, N)
    np.testing.assert_allclose(R, 2 * np.sum(N * L, 1)[:, None] * N - L)
    np.testing.assert_allclose(R[0], [0.0, -0.6, 0.8])
    np.testing.assert_allclose(R[1], [0.0, 1.0, 0.0], atol=1e-15)


def test_normalize_flags_zero_and_non_finite_vectors_instead_of_nan():
    unit_vectors, bad = lighting.normalize(np.array([[3.0, 0, 4], [0, 0, 0], [np.nan, 0, 1], [np.inf, 0, 0]]))
    np.testing.assert_allclose(unit_vectors[0], [0.6, 0, 0.8])
    assert bad.tolist() == [False, True, True, True]
    assert np.all(unit_vectors[1:] == 0) and np.all(np.isfinite(unit_vectors))


@pytest.mark.parametrize("model", ["phong", "blinn_phong"])
def test_lighting_terms_broadcast_like_numpy_rows(model):
    """dot, normalize, reflect, diffuse and specular on one vector (3,), on rows (N, 3) in either
    memory layout, and on stacks (A, B, 3): each output row is the single-vector result."""
    material = sr.Material(diffuse=(0.7, 0.5, 0.3), specular=(0.2, 0.4, 0.6), model=model)
    rng = np.random.default_rng(3)
    normal, light, view = (lighting.normalize(rng.normal(size=(4, 5, 3)))[0] for _ in range(3))
    single = [[(lighting.diffuse(normal[a, b], light[a, b], material),
                lighting.specular(normal[a, b], light[a, b], view[a, b], material),
                lighting.reflect(-light[a, b], normal[a, b])) for b in range(5)] for a in range(4)]
    assert single[0][0][0].shape == single[0][0][1].shape == single[0][0][2].shape == (3,)
    expected = [np.array([[row[t] for row in block] for block in single]) for t in range(3)]
    for stack in ((normal, light, view), tuple(np.asfortranarray(x.reshape(20, 3)) for x in (normal, light, view))):
        n, l, v = stack
        got = (lighting.diffuse(n, l, material), lighting.specular(n, l, v, material), lighting.reflect(-l, n))
        for value, want in zip(got, expected):
            np.testing.assert_array_equal(value, want.reshape(value.shape))
    # a (3,) vector against rows, and plain lists
    np.testing.assert_array_equal(lighting.reflect(-light[0, 0], normal[0]),
                                  np.array([lighting.reflect(-light[0, 0], row) for row in normal[0]]))
    assert lighting.dot([1, 2, 3], [4, 5, 6]) == 32
    np.testing.assert_array_equal(lighting.normalize([[3.0, 0.0, 4.0]])[0], [[0.6, 0.0, 0.8]])


def test_terms_by_hand():
    material = sr.Material(ambient=0.1, diffuse=0.7, specular=0.5, shininess=32)
    N, L, V = np.array([[0.0, 0, 1]]), np.array([[0.0, 0.6, 0.8]]), np.array([[0.0, 0, 1]])
    np.testing.assert_allclose(lighting.ambient(material), [0.1] * 3)
    np.testing.assert_allclose(lighting.diffuse(N, L, material), [[0.56] * 3])  # 0.8 * 0.7
    np.testing.assert_allclose(lighting.specular(N, L, V, material), [[0.5 * 0.8**32] * 3])  # R.V = 0.8
    # N.L < 0 clamps the diffuse term to 0
    np.testing.assert_allclose(lighting.diffuse(N, -L, material), [[0.0] * 3])


def test_specular_is_not_gated_by_n_dot_l_as_in_the_report():
    """Light below the surface (N.L = -0.8), eye on the mirror direction: I_d = 0 but R.V = 1."""
    material = sr.Material(ambient=0.0, diffuse=0.7, specular=0.5, shininess=8)
    N = np.array([[0.0, 0, 1]])
    L = np.array([[0.6, 0, -0.8]])
    R = lighting.reflect(-L, N)
    np.testing.assert_allclose(R, [[-0.6, 0, -0.8]])
    np.testing.assert_allclose(lighting.diffuse(N, L, material), [[0.0] * 3])
    np.testing.assert_allclose(lighting.specular(N, L, R, material), [[0.5] * 3])


def test_blinn_phong_uses_the_half_vector():
    N, L, V = np.array([[0.0, 0, 1]]), np.array([[0.0, 0.6, 0.8]]), np.array([[0.0, 0, 1]])
    blinn = sr.Material(shininess=32, model="blinn_phong")
    n_dot_h = 1.8 / math.sqrt(0.6**2 + 1.8**2)  # H = normalize(L + V) = normalize(0, 0.6, 1.8)
    np.testing.assert_allclose(lighting.specular(N, L, V, blinn), [[0.5 * n_dot_h**32] * 3])
    # both models agree when L = V (R = V and H = N), and Blinn-Phong is the larger elsewhere
    phong = sr.Material(shininess=32)
    np.testing.assert_allclose(lighting.specular(N, V, V, blinn), lighting.specular(N, V, V, phong))
    assert lighting.specular(N, L, V, blinn)[0, 0] > 100 * lighting.specular(N, L, V, phong)[0, 0]


def test_phong_lighting_sums_lights_and_keeps_ambient_once():
    P = np.array([[0.0, 0, 0], [0.5, -0.2, 0.1]])
    N = np.array([[0.0, 0, 2], [0.1, 0.2, 1.0]])  # not unit: renormalised
    a, b = sr.PointLight((0, 3, 4), (1.0, 0.5, 0.25)), sr.PointLight((-2, 1, 3), 0.5)
    material = sr.Material(ambient=[0.1, 0.2, 0.3], diffuse=0.6, specular=[0.2, 0.4, 0.6], shininess=10)
    both, degenerate = lighting.phong_lighting(P, N, EYE, [a, b], material)
    args = dict(ka=[0.1, 0.2, 0.3], kd=0.6, ks=[0.2, 0.4, 0.6], n=10)
    expected = (report_colour(P, N, a.position, EYE, light_colour=a.color, **args)
                + report_colour(P, N, b.position, EYE, light_colour=b.color, **args) - np.array([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(both[:, :3], expected, rtol=1e-12)
    assert np.all(both[:, 3] == 1.0) and not degenerate.any()


def test_phong_lighting_is_unclamped_and_never_nan():
    P = np.array([[0.0, 0, 0], [0.0, 0, 0], [7.5, 5.0, 4.5]])
    N = np.array([[0.0, 0, 1], [0.0, 0, 0], [0.0, 0, 1]])  # a zero normal; a point on the light
    color, degenerate = lighting.phong_lighting(P, N, (0, 0, 5), sr.PointLight((0, 0, 3)), sr.Material())
    np.testing.assert_allclose(color[0, :3], [1.3] * 3)  # 0.1 + 0.7 + 0.5, not clamped
    np.testing.assert_allclose(color[1, :3], [0.1] * 3)  # zero normal: the ambient term only
    assert degenerate.tolist() == [False, True, False]
    assert np.all(np.isfinite(color))


# --- validation ---------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, field", [
    (dict(position=(np.inf, 0, 0)), "light.position"),
    (dict(position=(np.nan, 0, 0)), "light.position"),
    (dict(position=(1, 2)), "light.position"),
    (dict(color=(1, -0.5, 1)), "light.color"),
    (dict(color="white"), "light.color"),
    (dict(color=(1, np.nan, 1)), "light.color"),
])
def test_point_light_rejects(kwargs, field):
    with pytest.raises(sr.ParameterError, match=field):
        sr.PointLight(**kwargs)


@pytest.mark.parametrize("kwargs, field", [
    (dict(shininess=-1.0), "material.shininess"),
    (dict(shininess=math.inf), "material.shininess"),
    (dict(shininess=True), "material.shininess"),
    (dict(shininess="32"), "material.shininess"),
    (dict(diffuse=-0.1), "material.diffuse"),
    (dict(ambient=(0.1, 0.2)), "material.ambient"),
    (dict(specular=math.nan), "material.specular"),
    (dict(model="cook_torrance"), "material.model"),
])
def test_material_rejects(kwargs, field):
    with pytest.raises(sr.ParameterError, match=field):
        sr.Material(**kwargs)


def test_material_defaults_and_rgb():
    m = sr.Material()
    assert (m.ambient, m.diffuse, m.specular, m.shininess, m.model) == ((0.1,) * 3, (0.7,) * 3, (0.5,) * 3, 32.0, "phong")
    assert sr.PointLight().position == (7.5, 5.0, 4.5) and sr.PointLight().color == (1.0, 1.0, 1.0)
    assert sr.Material(diffuse=[0.1, 0.2, 0.3]).diffuse == (0.1, 0.2, 0.3)


def test_render_rejects_bad_light_and_material():
    with pytest.raises(sr.ParameterError, match="light"):
        sr.render(icosphere(1), sr.Camera(), (16, 16), "phong", light=(7.5, 5.0, 4.5))
    with pytest.raises(sr.ParameterError, match="material"):
        sr.render(icosphere(1), sr.Camera(), (16, 16), "phong", material={"shininess": 3})


# --- rendered pixels against the equations ------------------------------------------------------


def test_phong_pixels_equal_the_equations_on_a_plane():
    """Every pixel of a plane facing the camera: colour = the report's formula at the point
    seen there (unprojected by hand), N = +z, known L and V."""
    size = (33, 29)
    light = sr.PointLight((1.0, 3.0, 4.0), (1.0, 0.8, 0.6))
    fb = render_plane("phong", light, size=size)
    P = plane_points(size)
    expected = report_colour(P, np.broadcast_to([0.0, 0, 1], P.shape), light.position, EYE, light_colour=light.color)
    assert fb.coverage.all()
    np.testing.assert_allclose(fb.color[..., :3], expected, atol=2e-5)
    assert np.all(fb.color[..., 3] == 1.0)


def test_centre_pixel_by_hand():
    """Centre pixel of an odd framebuffer sees P = 0: N = (0,0,1), L = (0,0.6,0.8), V = (0,0,1),
    so N.L = 0.8, R = (0,-0.6,0.8), R.V = 0.8: 0.1 + 0.7 * 0.8 + 0.5 * 0.8^32."""
    fb = render_plane("phong", sr.PointLight((0.0, 3.0, 4.0)))
    np.testing.assert_allclose(fb.color[32, 32, :3], 0.1 + 0.7 * 0.8 + 0.5 * 0.8**32, rtol=1e-6)
    blinn = render_plane("phong", sr.PointLight((0.0, 3.0, 4.0)), sr.Material(model="blinn_phong"))
    n_dot_h = 1.8 / math.sqrt(0.6**2 + 1.8**2)
    np.testing.assert_allclose(blinn.color[32, 32, :3], 0.1 + 0.7 * 0.8 + 0.5 * n_dot_h**32, rtol=1e-6)
    # no clamp in fb.color: a light on the axis gives 0.1 + 0.7 + 0.5 at the centre
    on_axis = render_plane("phong", sr.PointLight((0.0, 0.0, 3.0)))
    np.testing.assert_allclose(on_axis.color[32, 32, :3], 1.3, rtol=1e-6)


def test_specular_peak_is_where_r_equals_v():
    """Specular only, light at (2, 1, 5), eye at (0, 0, 5): the mirror point of the plane z = 0
    is (1, 0.5, 0) (the eye's ray to the light's mirror image (2, 1, -5) crosses z = 0 halfway)."""
    size = (129, 129)
    fb = render_plane("phong", sr.PointLight((2.0, 1.0, 5.0)),
                      sr.Material(ambient=0.0, diffuse=0.0, specular=1.0, shininess=400.0), size=size)
    brightness = fb.color[..., 0]
    row, column = np.unravel_index(np.argmax(brightness), brightness.shape)
    peak = pixel_on_plane(column, row, size)
    pixel = 2 * 5.0 * math.tan(math.radians(FOV) / 2) / size[0]
    assert np.linalg.norm(peak[:2] - [1.0, 0.5]) < 0.75 * pixel
    assert brightness.max() > 0.99
    # and R . V = 1 there, by hand
    L, V = unit(np.array([2.0, 1, 5]) - [1.0, 0.5, 0]), unit(EYE - [1.0, 0.5, 0])
    R = 2 * L[2] * np.array([0.0, 0, 1]) - L
    assert R @ V == pytest.approx(1.0)


def test_gouraud_equals_phong_at_a_vertex_pixel_with_constant_normal():
    """The plane's 3x3 grid has a vertex at the origin, seen by the centre pixel: there both
    models evaluate the same equation at the same point; elsewhere they differ."""
    light = sr.PointLight((3.0, 1.0, 4.0))
    gouraud = render_plane("gouraud", light, segments=2)
    phong = render_plane("phong", light, segments=2)
    expected = report_colour(np.zeros(3), [0.0, 0, 1], light.position, EYE)
    np.testing.assert_allclose(gouraud.color[32, 32, :3], expected, rtol=1e-6)
    np.testing.assert_allclose(phong.color[32, 32, :3], expected, rtol=1e-6)
    assert np.abs(gouraud.color - phong.color).max() > 1e-3


def test_phong_equals_gouraud_on_a_plane_under_a_far_light():
    """A far (directional-like) light makes N.L constant over the plane, hence linear, so
    interpolating colours (Gouraud) or normals (Phong) give the same diffuse image. A near
    light does not."""
    diffuse_only = sr.Material(ambient=0.1, diffuse=0.7, specular=0.0)
    far = sr.PointLight(tuple(1e7 * unit([1.0, 2.0, 3.0])))
    gouraud = render_plane("gouraud", far, diffuse_only)
    phong = render_plane("phong", far, diffuse_only)
    np.testing.assert_allclose(gouraud.color, phong.color, atol=1e-6)
    np.testing.assert_allclose(phong.color[..., 0], 0.1 + 0.7 * 3 / math.sqrt(14), atol=1e-6)
    near = sr.PointLight((0.0, 0.0, 1.5))
    gap = np.abs(render_plane("gouraud", near, diffuse_only).color - render_plane("phong", near, diffuse_only).color)
    assert gap.max() > 0.05


def test_multiple_lights_sum_in_every_lit_model():
    mesh = torus(major_segments=24, minor_segments=12)
    camera = sr.Camera(eye=(0.0, 2.5, 3.5))
    a, b = sr.PointLight((7.5, 5.0, 4.5)), sr.PointLight((-4.0, 3.0, -2.0), (0.2, 0.4, 0.9))
    material = sr.Material(ambient=0.05)
    for shading in ("gouraud", "phong", "flat"):
        one, two, both = (sr.render(mesh, camera, (48, 48), shading, light=lights, material=material)
                          for lights in ([a], [b], [a, b]))
        drawn = both.coverage
        assert drawn.sum() > 200
        lit = lambda fb: fb.color[drawn][:, :3] - 0.05  # noqa: E731  (the lights' part: colour - k_a)
        np.testing.assert_allclose(lit(both), lit(one) + lit(two), atol=1e-6)
        assert lit(two).max() > 0.1  # the second light does contribute


def test_blinn_phong_renders_a_wider_highlight():
    mesh = sr.primitives.uv_sphere(24, 48)
    camera = sr.Camera(eye=(0.0, 0.0, 3.5))
    spec = dict(ambient=0.0, diffuse=0.0, specular=1.0, shininess=64.0)
    phong = sr.render(mesh, camera, (64, 64), "phong", material=sr.Material(**spec)).color[..., 0]
    blinn = sr.render(mesh, camera, (64, 64), "phong", material=sr.Material(model="blinn_phong", **spec)).color[..., 0]
    assert (blinn > 0.5).sum() > 2 * (phong > 0.5).sum() > 0


# --- flat shading ---------------------------------------------------------------------------------


def test_flat_triangle_has_one_colour_the_formula_at_the_centroid():
    a, b, c = np.array([-1.2, -1.0, 0.0]), np.array([1.0, -0.6, 0.4]), np.array([0.1, 1.1, -0.3])
    normals = unit([[1.0, 0, 1], [0, 1, 1], [-1, -1, 1]])  # vertex normals: ignored by flat
    mesh = sr.Mesh(np.stack([a, b, c]), [[0, 1, 2]], normals)
    light = sr.PointLight((2.0, 3.0, 4.0), (1.0, 0.9, 0.8))
    fb = sr.render(mesh, sr.Camera(), (64, 64), "flat", light=light)
    drawn = fb.color[fb.coverage][:, :3]
    assert drawn.shape[0] > 500
    assert np.all(drawn == drawn[0])
    face_normal = np.cross(b - a, c - a)
    expected = report_colour((a + b + c) / 3, face_normal, light.position, (0, 0, 5), light_colour=light.color)
    np.testing.assert_allclose(drawn[0], expected, rtol=1e-6)


def test_flat_pieces_of_a_clipped_triangle_keep_the_original_colour():
    """A triangle crossing the near plane (eye at z = 5, near 1.5): the visible pieces are lit
    at the original centroid, which is itself clipped away."""
    a, b, c = np.array([-2.0, -1.5, 4.5]), np.array([2.0, -1.5, 4.5]), np.array([0.0, 1.5, -3.0])
    mesh = sr.Mesh(np.stack([a, b, c]), [[0, 1, 2]])
    camera = sr.Camera(fov_y=90.0)
    fb = sr.render(mesh, camera, (64, 64), "flat")
    drawn = fb.color[fb.coverage][:, :3]
    assert drawn.shape[0] > 300 and np.all(drawn == drawn[0])
    expected = report_colour((a + b + c) / 3, np.cross(b - a, c - a), (7.5, 5.0, 4.5), (0, 0, 5))
    np.testing.assert_allclose(drawn[0], expected, rtol=1e-6)


def _within_face_spread(fb):
    ids = fb.triangle_id[fb.coverage]
    values = fb.color[fb.coverage][:, 0].astype(np.float64)
    spread = {}
    for face in np.unique(ids):  # a few dozen faces: summary statistics only
        v = values[ids == face]
        if v.size >= 20:
            spread[int(face)] = float(v.max() - v.min())
    return spread


def test_low_poly_sphere_flat_versus_gouraud_and_phong():
    """The report: flat is one colour per triangle (a discontinuous surface), Gouraud and Phong
    vary smoothly inside each triangle."""
    mesh = icosphere(1)
    camera = sr.Camera(eye=(0.0, 0.0, 3.5))
    diffuse_only = sr.Material(specular=0.0)  # no highlight: smooth models have small gradients
    renders = {s: sr.render(mesh, camera, (96, 96), s, material=diffuse_only) for s in ("flat", "gouraud", "phong")}
    flat = _within_face_spread(renders["flat"])
    assert len(flat) > 20 and max(flat.values()) == 0.0
    for smooth in ("gouraud", "phong"):
        spread = _within_face_spread(renders[smooth])
        assert np.median(list(spread.values())) > 0.01
    # jumps across edges: neighbouring pixels in the middle of the sphere (radius ~33 pixels,
    # away from the foreshortened rim) differ much more under flat shading
    middle = (slice(30, 66), slice(30, 66))
    assert renders["flat"].coverage[middle].all()
    jump = {s: np.abs(np.diff(fb.color[middle][..., 0], axis=1)).max() for s, fb in renders.items()}
    assert jump["flat"] > 3 * jump["phong"]
    assert jump["flat"] > 3 * jump["gouraud"]


def test_phong_catches_a_highlight_between_vertices_that_gouraud_misses():
    """Eye and light on the axis through a face's centroid of an 80-triangle icosphere: at the
    centroid R = V exactly, so Phong shows the full specular k_s there; Gouraud only
    interpolates the vertices' values, computed here by hand (tiny for n = 64)."""
    mesh = icosphere(1)
    face = mesh.faces[0]
    corners = mesh.positions[face]
    d = unit(corners.mean(axis=0))
    eye, light = 4.0 * d, 40.0 * d
    up = (0.0, 1.0, 0.0) if abs(d[1]) < 0.9 else (1.0, 0.0, 0.0)
    camera = sr.Camera(eye=tuple(eye), target=(0.0, 0.0, 0.0), up=up)
    material = sr.Material(ambient=0.0, diffuse=0.0, specular=1.0, shininess=64.0)
    size = (129, 129)
    phong = sr.render(mesh, camera, size, "phong", light=sr.PointLight(tuple(light)), material=material)
    gouraud = sr.render(mesh, camera, size, "gouraud", light=sr.PointLight(tuple(light)), material=material)
    assert phong.triangle_id[64, 64] == 0 and gouraud.triangle_id[64, 64] == 0
    assert phong.color[64, 64, 0] == pytest.approx(1.0, abs=1e-4)
    at_vertices = report_colour(corners, corners, light, eye, ka=0.0, kd=0.0, ks=1.0, n=64.0)[:, 0]
    expected_gouraud = float(np.dot(gouraud.bary[64, 64], at_vertices))
    assert gouraud.color[64, 64, 0] == pytest.approx(expected_gouraud, rel=1e-4)
    assert expected_gouraud < 0.1
    assert phong.color[..., 0].max() > 0.99 > 5 * gouraud.color[..., 0].max()


# --- zero-length normals --------------------------------------------------------------------------


@pytest.mark.parametrize("shading, expected, where", [
    ("phong", 0.1, "pixels"), ("gouraud", 0.1, "vertices"), ("normals", 0.5, "pixels"),
])
def test_zero_length_normals_get_a_defined_colour_and_a_warning(shading, expected, where):
    mesh = plane(width=8.0, height=8.0)
    zero = np.zeros_like(mesh.positions)
    with pytest.warns(sr.SoftrasterWarning, match=rf"(\d+) {where} with a zero-length or non-finite normal") as record:
        fb = render_plane(shading, sr.PointLight((0.0, 3.0, 4.0)), size=(17, 17), normals=zero)
    assert np.all(np.isfinite(fb.color))
    np.testing.assert_allclose(fb.color[..., :3], expected)
    count = int(str(record[0].message).split()[0])
    assert count == (17 * 17 if where == "pixels" else 4)


def test_nan_normals_do_not_leak_nan():
    mesh = icosphere(1)
    normals = mesh.normals.copy()
    normals[::3] = np.nan
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        for shading in ("gouraud", "phong", "normals", "flat"):
            fb = sr.render(sr.Mesh(mesh.positions, mesh.faces, normals), sr.Camera(), (32, 32), shading)
            assert np.all(np.isfinite(fb.color)), shading
    assert any("zero-length or non-finite normal" in str(w.message) for w in record)


def test_lit_renders_are_deterministic():
    mesh = torus(major_segments=16, minor_segments=8)
    first = sr.render(mesh, sr.Camera(), (40, 40), "phong").color
    second = sr.render(mesh, sr.Camera(), (40, 40), "phong").color
    assert np.array_equal(first, second)


@pytest.mark.parametrize("field, value", [("position", ("1", "2", "3")), ("position", (True, False, True)),
                                          ("color", ("1", "2", "3")), ("color", (True, False, True)),
                                          ("color", np.array([True, True, True]))])
def test_light_numbers_are_real_numbers_not_strings_or_bools(field, value):
    refused(lambda: sr.PointLight(**{field: value}), f"light.{field}: expected")


@pytest.mark.parametrize("field", ["ambient", "diffuse", "specular"])
def test_material_coefficients_are_real_numbers_not_strings_or_bools(field):
    for value in (("1", "2", "3"), [True, 0, 0], "0.5"):
        refused(lambda: sr.Material(**{field: value}), f"material.{field}: expected")
    assert sr.Material(**{field: np.float32(0.25)}) == sr.Material(**{field: 0.25})


def test_specular_power_checks_its_shininess_and_cosine():
    cosine = np.array([0.0, 0.5, 1.0])
    for shininess in ("x", None, math.inf, math.nan, -1.0, True):
        refused(lambda: lighting.specular_power(cosine, shininess), "shininess: expected a finite number >= 0")
    refused(lambda: lighting.specular_power(np.array(["x"]), 2.0), "cosine: expected real numbers")
    assert np.array_equal(lighting.specular_power(cosine, np.array(2.0)), lighting.specular_power(cosine, 2.0))


def test_phong_lighting_and_normalize_check_their_arguments():
    position, normal = np.zeros((2, 3)), np.ones((2, 3))
    light, material = sr.PointLight(), sr.Material()
    refused(lambda: lighting.phong_lighting(position, normal, (0, 0, 5), light, "x"), "material: expected a softraster.Material")
    refused(lambda: lighting.phong_lighting(position, normal, (0, 0, 5), "x", material), "lights: expected a PointLight")
    refused(lambda: lighting.phong_lighting(position, normal, (0, 0, 5), [], material), "lights: expected a PointLight")
    refused(lambda: lighting.phong_lighting(position[:, :2], normal, (0, 0, 5), light, material), "position: expected an (N, 3)")
    refused(lambda: lighting.phong_lighting(position, normal[:1], (0, 0, 5), light, material), "normal: expected one normal")
    refused(lambda: lighting.phong_lighting(position, normal, "abc", light, material), "eye: expected 3 numbers")
    refused(lambda: lighting.phong_lighting(position, normal, (0, np.nan, 5), light, material), "eye: expected finite")
    refused(lambda: lighting.phong_lighting(position, normal, (0, 0, 5), light, material, dtype=np.int32), "dtype: expected")
    refused(lambda: lighting.phong_lighting(position, normal, (0, 0, 5), light, material, dtype="x"), "dtype: expected")
    refused(lambda: lighting.normalize("x"), "vectors: expected an (..., 3) array of real numbers")
    refused(lambda: lighting.normalize(np.ones((2, 2))), "vectors: expected an (..., 3)")
    rgba, _ = lighting.phong_lighting(position, normal, np.array([0, 0, 5]), [light], material, dtype=np.float32)
    assert rgba.dtype == np.float32 and rgba.shape == (2, 4)


@pytest.mark.parametrize("shading", ["phong", "gouraud"])
def test_zero_normals_give_exactly_the_ambient_colour_with_the_light_behind(shading):
    """Zero-length normals give the ambient colour k_a, never more (lighting_shaders, lighting.phong_lighting):
    with N = 0 the diffuse term is 0, but R = reflect(-L, N) = -L, and with the light behind the
    plane, across from the eye, R . V = -L . V is about 1: the specular term would light the pixel
    unless the degenerate normal is replaced by the ambient colour."""
    positions = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    mesh = sr.Mesh(positions, np.array([[0, 1, 2], [0, 2, 3]]), normals=np.zeros((4, 3)))
    camera = sr.Camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0))
    material = sr.Material(ambient=0.1, diffuse=0.7, specular=0.5, shininess=8.0)
    light = sr.PointLight((0.0, 0.0, -5.0))  # behind the plane, on the eye's axis
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)  # the zero-length normals' warning
        fb = sr.render(mesh, camera, (33, 33), shading, light=light, material=material)
    drawn = fb.coverage
    assert drawn.sum() > 100
    np.testing.assert_allclose(fb.color[drawn][:, :3], 0.1, atol=1e-6)  # (gouraud: b_0 + b_1 + b_2 rounded)
    np.testing.assert_allclose(fb.color[drawn][:, 3], 1.0, atol=1e-6)


# --- round five of planted bugs: the survivors' tests ---------------------------------------------


@pytest.mark.parametrize("huge", [3e38, 1e30])
def test_a_normal_whose_length_overflows_float32_gets_exactly_the_ambient_colour(huge):
    """A float32 normal (h, h, 0) with h^2 beyond float32 has an infinite length: it is a
    non-finite normal (docs: such points get exactly k_a, never NaN, and are counted), in the
    per-pixel shaders' component form as in phong_lighting; a unit normal beside it is lit."""
    position = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], np.float32)
    normal = np.array([[huge, huge, 0.0], [0.0, 0.0, 1.0]], np.float32)
    material = sr.Material(ambient=0.25, diffuse=0.5, specular=0.5, shininess=4.0)
    light = sr.PointLight((1.0, 2.0, 3.0))
    eye = (0.0, 1.0, 4.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rows, degenerate = lighting.phong_lighting_components(position.T.copy(), normal.T.copy(), eye, light, material)
    assert degenerate.tolist() == [True, False]
    np.testing.assert_array_equal(rows.T[0], np.float32([0.25, 0.25, 0.25, 1.0]))
    assert rows.T[1, 0] > 0.25
    with np.errstate(over="ignore"):  # (called directly: its squares overflow, as on the GPU)
        mask = lighting.normalize_in_place(normal.T.copy(), np.empty(2, np.float32))
    assert mask.tolist() == [True, False]


def test_gouraud_counts_only_the_zero_normals_of_vertices_a_face_uses():
    """The warning counts the vertices shaded with a zero-length normal: a vertex no face uses is
    never shaded (by hand: 0 vertices), so a mesh whose only zero normal is on an unused vertex
    renders without the warning."""
    mesh = plane(width=8.0, height=8.0)
    positions = np.concatenate([mesh.positions, [[100.0, 100.0, 0.0]]])
    normals = np.concatenate([mesh.normals, [[0.0, 0.0, 0.0]]])
    lonely = sr.Mesh(positions, mesh.faces, normals)
    with warnings.catch_warnings():
        warnings.simplefilter("error", sr.SoftrasterWarning)
        fb = sr.render(lonely, sr.Camera(eye=tuple(EYE), fov_y=FOV), (17, 17), "gouraud")
    assert fb.coverage.any()
