"""Promises of docstrings and docs that no other test held: found by a seventh round of planted
bugs (docs/testing.md), one test (or a small group) per surviving bug, in the modules the earlier
rounds covered least (transforms, primitives, lighting, shading, settings, objects, validate,
framebuffer, coverage, conventions, the reference pipeline). Each compares with an independent
truth: the documented contract or message, a closed form, exact arithmetic, a count by hand or a
brute-force computation; none with softraster's own earlier output."""

from __future__ import annotations

import math

import numpy as np
import pytest

import softraster as sr
from softraster.errors import ParameterError


# --------------------------------------------------------------------------- transforms


@pytest.mark.parametrize("near, far", [(2.0, 2.0), (1.0, 1.0)])
def test_perspective_refuses_far_equal_to_near_by_name(near, far):
    """validate_projection: 0 < near < far; far == near is a ParameterError naming far (not a
    ZeroDivisionError from (n + f) / (n - f))."""
    with pytest.raises(ParameterError) as error:
        sr.perspective(45.0, 1.0, near, far)
    assert error.value.parameter == "far"


def test_perspective_refuses_a_far_plane_beyond_the_coordinate_limit():
    """far at most COORDINATE_MAX (1e18): 1.5e18 is refused, naming far; 1e18 itself is taken."""
    with pytest.raises(ParameterError) as error:
        sr.perspective(45.0, 1.0, 1.0, 1.5e18)
    assert error.value.parameter == "far"
    assert np.isfinite(sr.perspective(45.0, 1.0, 1.0, 1e18)).all()


def test_perspective_refuses_a_near_plane_below_near_min():
    """near >= NEAR_MIN = 1e-18: 5e-19 is refused naming near; 1e-18 is taken."""
    with pytest.raises(ParameterError) as error:
        sr.perspective(45.0, 1.0, 5e-19, 1.0)
    assert error.value.parameter == "near"
    sr.perspective(45.0, 1.0, 1e-18, 1.0)


def test_an_aspect_of_zero_is_refused_as_not_positive():
    """validate_projection: aspect > 0; 0 is "a positive width / height ratio" expected, named aspect."""
    with pytest.raises(ParameterError, match=r"^aspect: expected a positive width / height ratio"):
        sr.perspective(45.0, 0.0, 1.0, 10.0)


def test_orthographic_refuses_far_equal_to_near_by_name():
    """orthographic: far == near is a ParameterError naming far ("a distance different from near")."""
    with pytest.raises(ParameterError) as error:
        sr.orthographic(-1.0, 1.0, -1.0, 1.0, 2.0, 2.0)
    assert error.value.parameter == "far"


@pytest.mark.parametrize("make", [
    lambda: sr.look_at((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    lambda: sr.Camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 0.0)),
])
def test_a_zero_up_vector_is_refused_by_name(make):
    """look_at: up must be "a non-zero vector" (not a NaN view matrix from up / |up| = 0 / 0)."""
    with pytest.raises(ParameterError) as error:
        make()
    assert error.value.parameter == "up"


@pytest.mark.parametrize("scale", [0.0, 0, (1.0, 0.0, 1.0), (0.0, 0.0, 0.0)])
def test_a_zero_scale_factor_is_refused(scale):
    """scaling: "no zero factor" -- a zero factor would make the model (and its normal matrix) singular."""
    with pytest.raises(ParameterError) as error:
        sr.model_matrix(scale=scale)
    assert error.value.parameter == "scale"


# --------------------------------------------------------------------------- primitives


def _face_normals(mesh):
    p = np.asarray(mesh.positions, dtype=np.float64)
    a, b, c = (p[mesh.faces[:, k]] for k in range(3))
    return np.cross(b - a, c - a), (a + b + c) / 3.0


def _directed_edges_once(mesh) -> bool:
    """A closed, consistently wound surface: every directed edge exactly once, and its reverse too."""
    f = np.asarray(mesh.faces)
    directed = {(int(u), int(v)) for u, v in np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])}
    return len(directed) == 3 * f.shape[0] and all((v, u) in directed for u, v in directed)


@pytest.mark.parametrize("make", [
    lambda: sr.primitives.icosphere(0), lambda: sr.primitives.icosphere(2), lambda: sr.primitives.uv_sphere(2, 3),
    lambda: sr.primitives.uv_sphere(5, 7), lambda: sr.primitives.cube(2.0),
])
def test_closed_convex_primitives_are_wound_counter_clockwise_from_outside(make):
    """primitives: "All faces counter-clockwise seen from outside" -- for a convex solid about the
    origin, every face normal cross(b - a, c - a) points away from the origin; and the surface is
    closed with one consistent winding (each directed edge once, its reverse once)."""
    mesh = make()
    normal, centroid = _face_normals(mesh)
    assert (np.einsum("ij,ij->i", normal, centroid) > 0).all()
    assert _directed_edges_once(mesh)


def test_the_torus_is_wound_counter_clockwise_from_outside():
    """The torus (around y, core circle of radius R in y = 0): each face normal points away from the
    core circle's nearest point."""
    mesh = sr.primitives.torus(1.0, 0.35, 12, 8)
    normal, centroid = _face_normals(mesh)
    radial = centroid * np.array([1.0, 0.0, 1.0])
    core = radial / np.linalg.norm(radial, axis=1, keepdims=True) * 1.0
    assert (np.einsum("ij,ij->i", normal, centroid - core) > 0).all()
    assert _directed_edges_once(mesh)


def test_the_plane_faces_plus_z_with_its_normals_and_its_extent():
    """plane: "a grid in the z = 0 plane facing +z, centred on the origin": faces counter-clockwise
    seen from +z, vertex normals (0, 0, 1), x in [-w/2, w/2], y in [-h/2, h/2], 2 sx sy faces."""
    mesh = sr.primitives.plane(4.0, 1.0, 3, 2)
    normal, _ = _face_normals(mesh)
    assert mesh.faces.shape[0] == 12 and (normal[:, 2] > 0).all() and np.allclose(normal[:, :2], 0.0)
    assert np.array_equal(mesh.normals, np.tile([0.0, 0.0, 1.0], (12, 1)))
    assert np.array_equal(mesh.positions.min(axis=0), [-2.0, -0.5, 0.0])
    assert np.array_equal(mesh.positions.max(axis=0), [2.0, 0.5, 0.0])


@pytest.mark.parametrize("make, name", [
    (lambda: sr.primitives.uv_sphere(rows=1), "uv_sphere rows"),
    (lambda: sr.primitives.uv_sphere(cols=2), "uv_sphere cols"),
    (lambda: sr.primitives.icosphere(radius=0.0), "icosphere radius"),
    (lambda: sr.primitives.cube(0.0), "cube size"),
    (lambda: sr.primitives.torus(1e308, 1e308), "torus minor_radius"),
])
def test_builtin_meshes_refuse_out_of_range_parameters_by_name(make, name):
    """uv_sphere: rows >= 2 bands, cols >= 3 segments (the smallest closed ones); radii and sizes > 0;
    the torus's outer radius R + r must be finite."""
    with pytest.raises(ParameterError) as error:
        make()
    assert error.value.parameter == name


def test_icosphere_radius_and_uv_sphere_rings():
    """icosphere(s, r): 20 * 4^s faces on the sphere of radius r; uv_sphere(rows, cols): rows - 1
    inner rings of cols vertices plus two poles, all on the sphere of radius r."""
    ico = sr.primitives.icosphere(1, radius=2.5)
    assert ico.faces.shape[0] == 80
    np.testing.assert_allclose(np.linalg.norm(ico.positions, axis=1), 2.5, rtol=1e-15)
    uv = sr.primitives.uv_sphere(4, 6, radius=3.0)
    assert uv.positions.shape[0] == 3 * 6 + 2
    np.testing.assert_allclose(np.linalg.norm(uv.positions, axis=1), 3.0, rtol=1e-15)
    ys = sorted({round(float(y), 12) for y in uv.positions[:, 1]})
    np.testing.assert_allclose(ys, [3.0 * math.cos(math.pi * k / 4) for k in range(4, -1, -1)], atol=1e-12)


def test_an_unknown_builtin_parameter_is_a_parameter_error():
    """builtin_mesh: "ParameterError for unknown names or parameters" (not a bare TypeError)."""
    with pytest.raises(ParameterError):
        sr.primitives.builtin_mesh("cube", sides=3)


# --------------------------------------------------------------------------- settings, objects, validate


def _camera(**changes):
    values = dict(eye=(0.0, 0.0, 4.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_y=45.0, near=1.0, far=10.0)
    values.update(changes)
    return sr.Camera(**values)


def test_the_default_shading_of_render_is_the_depth_view():
    """settings: sr.render's defaults are RenderSettings' (shading "depth", the report's Z-buffer):
    gray = window depth, alpha 1, on a float32 buffer exactly the stored depth."""
    fb = sr.render(sr.primitives.icosphere(1), _camera(), size=(24, 24))
    covered = fb.triangle_id >= 0
    assert covered.sum() > 100
    for c in range(3):
        assert np.array_equal(fb.color[..., c][covered], fb.depth[covered])
    assert (fb.color[..., 3][covered] == 1.0).all()


@pytest.mark.parametrize("model", [np.ones((4, 3)), np.ones((3, 4)), np.eye(4)[None]])
def test_a_model_matrix_of_another_shape_is_refused_by_name(model):
    """validated_model: anything but a finite 4x4 matrix is a ParameterError naming model."""
    from softraster.validate import validated_model
    with pytest.raises(ParameterError) as error:
        validated_model(model)
    assert error.value.parameter == "model" and str(np.shape(model)) in str(error.value)
    with pytest.raises(ParameterError):
        sr.render(sr.primitives.cube(), _camera(), size=(8, 8), model=model)


def test_a_non_finite_model_counts_its_non_finite_entries():
    """validated_model: the message gives the first bad entry and how many of the 16 are not finite."""
    from softraster.validate import validated_model
    model = np.eye(4)
    model[1, 2], model[3, 0], model[2, 2] = np.nan, np.inf, -np.inf
    with pytest.raises(ParameterError, match=r"at model\[1\]\[2\] \(3 of 16 entries not finite\)"):
        validated_model(model)


@pytest.mark.parametrize("background", [(np.inf, 0.0, 0.0), (0.0, np.nan, 0.0, 1.0), (1e39, 0.0, 0.0),
                                        (0.0, 0.0, 0.0, -np.inf)])
def test_a_non_finite_background_is_refused_by_name(background):
    """validate.background_color: "RGB or RGBA of finite numbers" (beyond float32, inf: refused)."""
    with pytest.raises(ParameterError) as error:
        sr.render(sr.primitives.cube(), _camera(), size=(8, 8), background=background)
    assert error.value.parameter == "background"


@pytest.mark.parametrize("camera", ["camera", 5, (0.0, 0.0, 4.0), {"eye": (0, 0, 4)}])
def test_a_camera_that_is_not_a_camera_is_refused_by_name(camera):
    """check_camera: ParameterError unless camera is a softraster.Camera (render, the record, the
    reference pipeline)."""
    for render in (lambda: sr.render(sr.primitives.cube(), camera, size=(8, 8)),
                   lambda: sr.reference.render(sr.primitives.cube(), camera, size=(8, 8))):
        with pytest.raises(ParameterError) as error:
            render()
        assert error.value.parameter == "camera"


# --------------------------------------------------------------------------- files


def test_irregular_file_names_what_a_path_is(tmp_path):
    """files.irregular_file: None for a regular file, a folder or nothing there; else what it is
    ("is a named pipe (FIFO), not a regular file", "is a broken symbolic link (to 'x')")."""
    import os
    from softraster.files import irregular_file
    regular = tmp_path / "a.obj"
    regular.write_text("v 0 0 0\n")
    assert irregular_file(regular) is None and irregular_file(tmp_path) is None
    assert irregular_file(tmp_path / "missing.obj") is None
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert irregular_file(fifo) == "is a named pipe (FIFO), not a regular file"
    link = tmp_path / "broken"
    os.symlink("nowhere.obj", link)
    assert irregular_file(link) == "is a broken symbolic link (to 'nowhere.obj')"
    assert irregular_file("/dev/null") == "is a character device, not a regular file"


def test_refuse_irregular_file_raises_the_given_class_with_path_and_expectation(tmp_path):
    """files.refuse_irregular_file: raise ``error`` "<path>: <what it is>; expected <expected>"."""
    import os
    from softraster.files import refuse_irregular_file
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(sr.SceneError) as error:
        refuse_irregular_file(fifo, "a scene file", sr.SceneError)
    assert str(error.value) == f"{fifo}: is a named pipe (FIFO), not a regular file; expected a scene file"
    refuse_irregular_file(tmp_path, "a scene file", sr.SceneError)  # a folder: the reader's own open says so


# --------------------------------------------------------------------------- lighting


@pytest.mark.parametrize("make, name", [
    (lambda: sr.Material(diffuse=1e39), "material.diffuse"),
    (lambda: sr.Material(ambient=(0.1, 4e38, 0.1)), "material.ambient"),
    (lambda: sr.PointLight(color=4e38), "light.color"),
    (lambda: sr.PointLight(position=(2e18, 0.0, 0.0)), "light.position"),
    (lambda: sr.PointLight(position=(0.0, -1e19, 0.0)), "light.position"),
])
def test_light_and_material_numbers_beyond_their_limits_are_refused(make, name):
    """lighting: intensities and coefficients at most INTENSITY_MAX (float32's largest, as GL's
    uniforms); a light's coordinates at most COORDINATE_MAX (1e18)."""
    with pytest.raises(ParameterError) as error:
        make()
    assert error.value.parameter == name
    sr.Material(diffuse=float(np.finfo(np.float32).max))  # the limits themselves are taken
    sr.PointLight(position=(1e18, 0.0, 0.0))


def test_phong_lighting_checks_the_shape_of_points_and_its_dtype():
    """phong_lighting: position and normal (N, 3) real numbers, dtype float (float64) or np.float32
    (ParameterError naming the bad one)."""
    from softraster.lighting import phong_lighting
    good = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    light, material = sr.PointLight(), sr.Material()
    with pytest.raises(ParameterError) as error:
        phong_lighting(np.zeros((2, 4)), np.ones((2, 4)), (0.0, 0.0, 5.0), light, material)
    assert error.value.parameter == "position"
    for dtype in (np.float16, np.int32, "float16"):
        with pytest.raises(ParameterError) as error:
            phong_lighting(good, good, (0.0, 0.0, 5.0), light, material, dtype)
        assert error.value.parameter == "dtype"


def test_non_integer_shininess_powers_are_accurate_in_float64():
    """specular_power: any n but a small integer is 2^(n log2 cosine) from the deterministic log2 and
    exp2 (each relative error below 1e-16): within a few ulps of the exact power, also for cosines
    whose mantissa is near 1/2 (the log2 reduces m to [sqrt(1/2), sqrt(2)))."""
    from softraster.lighting import specular_power
    cosine = np.array([0.5000001, 0.25000003, 0.7, 0.99, 0.5, 0.125000001, 0.9999, 0.0])  # 0^n = 0 for n > 0
    for n in (2.5, 0.37, 17.25):
        got = specular_power(cosine, n)
        exact = np.array([math.pow(float(c), n) for c in cosine])
        np.testing.assert_allclose(got, exact, rtol=4e-15, atol=0)


def test_float32_integer_powers_above_256_are_rounded_once():
    """specular_power: float32 raises integer n by squaring only up to SQUARING_MAX = 256 (error about
    (n - 1) ulps); above it the float64 polynomial, rounded once to float32: within one float32 ulp
    of the exact power."""
    from softraster.lighting import specular_power
    cosine = np.array([0.999, 0.9991, 0.9987, 0.99951, 0.9979], np.float32)
    for n in (300, 400, 512):
        got = specular_power(cosine, n)
        assert got.dtype == np.float32
        exact = np.array([math.pow(float(c), n) for c in cosine])
        ulp = np.spacing(exact.astype(np.float32)).astype(np.float64)
        assert (np.abs(got.astype(np.float64) - exact) <= ulp).all(), (n, got, exact)


def test_normalize_of_integer_vectors_is_float64():
    """lighting.normalize: "float32 in, float32 out; anything else gives float64"."""
    from softraster.lighting import normalize
    unit, bad = normalize(np.array([[3, 4, 0], [0, 0, 0]], np.int32))
    assert unit.dtype == np.float64
    assert unit.tolist() == [[0.6, 0.8, 0.0], [0.0, 0.0, 0.0]] and bad.tolist() == [False, True]


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_the_normals_view_is_the_normalised_interpolated_normal_halved_and_shifted(precision):
    """lighting_shaders: normals = normalize(interpolated world normal) * 0.5 + 0.5, alpha 1, in the
    render's precision (float32: the barycentrics and corner normals each rounded once to float32,
    as GL's varyings), with interpolate_attribute's sum (b_0 v_0 + b_1 v_1) + b_2 v_2 and normalize's
    dot (x x + y y) + z z. The identity model leaves the mesh's normals as they are. Written out
    here from the framebuffer's barycentrics (float32: exactly the ones rounded once)."""
    mesh = sr.primitives.icosphere(1)
    fb = sr.render(mesh, _camera(), size=(32, 32), shading="normals", precision=precision)
    covered = fb.triangle_id >= 0
    assert covered.sum() > 200
    dtype = np.float32 if precision == "float32" else np.float64
    face = mesh.faces[fb.triangle_id[covered]]  # (N, 3) vertex indices
    normals = np.asarray(mesh.normals, dtype=dtype)
    if precision == "float32":
        bary = fb.bary[covered].astype(np.float32)
    else:  # the framebuffer keeps float32 barycentrics: compare within float32's rounding instead
        bary = fb.bary[covered].astype(np.float64)
    n = [(bary[:, 0] * normals[face[:, 0], c] + bary[:, 1] * normals[face[:, 1], c]) + bary[:, 2] * normals[face[:, 2], c]
         for c in range(3)]
    length = np.sqrt((n[0] * n[0] + n[1] * n[1]) + n[2] * n[2])
    expected = np.stack([(component / length) * dtype(0.5) + dtype(0.5) for component in n], axis=1)
    got = fb.color[covered]
    if precision == "float32":
        assert np.array_equal(got[:, :3], expected.astype(np.float32))
    else:
        np.testing.assert_allclose(got[:, :3], expected, rtol=0, atol=1e-6)
    assert (got[:, 3] == 1.0).all()


def test_flat_shading_counts_its_degenerate_faces_as_faces():
    """ShadingContext.warnings: "<count> <where> with a zero-length or non-finite normal shaded with the
    ambient term only": flat shading counts faces (a zero-area face has no normal), gouraud vertices."""
    positions = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0], [2.0, 2.0, 0.0], [4.0, 3.0, 0.0]])
    faces = np.array([[0, 1, 2], [2, 3, 4]])  # the second is collinear: zero area
    mesh = sr.Mesh(positions, faces, None, name="sliver")
    with pytest.warns(sr.SoftrasterWarning, match=r"^1 faces with a zero-length or non-finite normal shaded with the "
                                                  r"ambient term only"):
        sr.render(mesh, _camera(), size=(16, 16), shading="flat")


# --------------------------------------------------------------------------- shading registry


def test_an_unknown_shading_name_suggests_the_closest():
    """get_shader: "ParameterError listing the names", with the closest one suggested."""
    with pytest.raises(ParameterError, match=r"did you mean 'phong'\?"):
        sr.render(sr.primitives.cube(), _camera(), size=(8, 8), shading="phogn")


def test_re_registering_a_shader_without_a_geometry_stage_drops_it():
    """register_shader(name, shader, geometry_stage): whether *its* GL twin runs a geometry shader;
    registering the name again with geometry_stage=False makes uses_geometry_stage False again."""
    from softraster import shading
    name = "round7_geometry_toggle"
    try:
        sr.register_shader(name, shading.depth_shader, geometry_stage=True)
        assert shading.uses_geometry_stage(name)
        sr.register_shader(name, shading.depth_shader)
        assert not shading.uses_geometry_stage(name)
    finally:
        shading._SHADERS.pop(name, None)
        shading._GEOMETRY_STAGE.discard(name)


def test_the_zero_normal_warning_counts_every_pixel_of_every_block():
    """ShadingContext.note_degenerate adds each block's count: a frame of 128 x 288 = 36,864 pixels
    (more than one shading block of 2^15), every one shaded from a zero normal, says 36864 pixels."""
    positions = np.array([[-8.0, -8.0, 0.0], [8.0, -8.0, 0.0], [8.0, 8.0, 0.0], [-8.0, 8.0, 0.0]])
    mesh = sr.Mesh(positions, np.array([[0, 1, 2], [0, 2, 3]]), np.zeros((4, 3)), name="zero normals")
    with pytest.warns(sr.SoftrasterWarning, match=r"^36864 pixels with a zero-length or non-finite normal"):
        fb = sr.render(mesh, _camera(), size=(128, 288), shading="phong")
    assert (fb.triangle_id >= 0).all()


def test_shading_names_are_sorted_and_hold_the_built_ins():
    """shading_names: "The registered shading names, sorted" (registration order is not)."""
    names = sr.shading_names()
    assert list(names) == sorted(names)
    assert {"depth", "linear_depth", "gouraud", "phong", "flat", "normals"} <= set(names)


# --------------------------------------------------------------------------- framebuffer


def _framebuffer(triangle_id, **extra):
    height, width = triangle_id.shape
    return sr.Framebuffer(color=np.zeros((height, width, 4), np.float32), depth=np.ones((height, width), np.float32),
                          triangle_id=triangle_id, bary=np.zeros((height, width, 3), np.float32), **extra)


@pytest.mark.parametrize("width, height", [(16384, 3), (8192, 5), (4096, 9), (1000, 40), (7, 1)])
def test_covers_any_finds_a_pixel_in_any_row(width, height):
    """Framebuffer.covers_any is coverage.any(), whatever row the one covered pixel is in (the
    bands of rows, from the middle outwards, reach the first and the last row too)."""
    ids = np.full((height, width), -1, np.int64)
    assert not _framebuffer(ids).covers_any()
    for row in range(height):
        ids[:] = -1
        ids[row, (row * 7) % width] = 0
        assert _framebuffer(ids).covers_any(), row


@pytest.mark.parametrize("render", [sr.render, sr.reference.render], ids=["engine", "reference"])
def test_framebuffer_arrays_add_object_id_for_objects_and_depth_code_for_unorm(render):
    """Framebuffer.arrays: color, depth, triangle_id, bary; object_id too for a render of several
    objects (info["objects"]: their count), depth_code for a unorm depth buffer; exactly the four
    for a one-mesh float32 render. The engine and the reference pipeline alike."""
    camera, size = _camera(), (16, 16)
    one = render(sr.primitives.icosphere(1), camera, size=size)
    assert list(one.arrays()) == ["color", "depth", "triangle_id", "bary"]
    objects = [sr.Object(sr.primitives.icosphere(1), sr.model_matrix(translate=(-0.7, 0.0, 0.0), scale=0.5)),
               sr.Object(sr.primitives.cube(), sr.model_matrix(translate=(0.7, 0.0, 0.0), scale=0.5))]
    several = render(objects, camera, size=size)
    assert several.info["objects"] == 2
    arrays = several.arrays()
    assert list(arrays) == ["color", "depth", "triangle_id", "bary", "object_id"]
    assert set(np.unique(arrays["object_id"]).tolist()) == {-1, 0, 1}
    unorm = render(sr.primitives.icosphere(1), camera, size=size, depth_format="unorm16")
    arrays = unorm.arrays()
    assert list(arrays) == ["color", "depth", "triangle_id", "bary", "depth_code"]
    covered = unorm.triangle_id >= 0  # depth = code / (2^16 - 1) rounded once to float32; empty: the clear code
    assert np.array_equal(unorm.depth[covered], (arrays["depth_code"][covered] / 65535.0).astype(np.float32))
    assert (arrays["depth_code"][~covered] == 65535).all()


def test_a_depth_of_another_shape_than_the_other_arrays_is_named_as_depth():
    """check_arrays: when every other array agrees on (H, W) and depth does not, depth is the one named."""
    with pytest.raises(ParameterError) as error:
        sr.Framebuffer(color=np.zeros((4, 5, 4), np.float32), depth=np.ones((3, 3), np.float32),
                       triangle_id=np.full((4, 5), -1, np.int64), bary=np.zeros((4, 5, 3), np.float32))
    assert error.value.parameter == "framebuffer.depth"
    assert "H, W = 4, 5: the other arrays' shape" in str(error.value)


# --------------------------------------------------------------------------- coverage (why nothing is covered)


def test_face_fates_count_degenerate_and_culled_faces_apart():
    """coverage.face_fates: each face counted once, under the first stage that removes it: a zero-area
    face is "degenerate", a clockwise one with cull="back" is "culled" (not both counted as culled)."""
    from softraster.coverage import face_fates
    clip = np.array([[-0.5, -0.5, 0.0, 1.0], [0.5, -0.5, 0.0, 1.0], [0.0, 0.5, 0.0, 1.0],  # counter-clockwise
                     [-0.5, -0.5, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0], [0.5, 0.5, 0.0, 1.0]], np.float32)  # collinear
    faces = np.array([[3, 4, 5], [0, 2, 1], [0, 1, 2]])  # degenerate, clockwise, counter-clockwise
    fates = face_fates(clip, faces, (16, 16), cull="back")
    assert (fates["faces"], fates["degenerate"], fates["culled"], fates["drawn"]) == (3, 1, 1, 1)
    assert fates["depth_failed"] == 1  # the drawn one reaches pixel centres


def test_the_nothing_covered_message_says_each_fate_once_in_stage_order():
    """coverage.nothing_covered_message: 'mesh 'x': nothing covered: of N face(s), ...' with each
    reason once, in the order the stages remove faces; of the faces drawn, those that reach no pixel
    centre (drawn - depth_failed) and those whose every fragment failed the depth test."""
    from softraster.coverage import REASONS, nothing_covered_message
    fates = {"faces": 6, "nonfinite": 0, "behind_camera": 1, "before_near": 0, "beyond_far": 0, "outside_sides": 1,
             "degenerate": 1, "culled": 0, "between_pixels": 0, "depth_failed": 1, "drawn": 3}
    expected = (f"mesh 'm': nothing covered: of 6 face(s), 1 {REASONS['behind_camera']}, 1 {REASONS['outside_sides']}, "
                f"1 {REASONS['degenerate']}, 2 {REASONS['between_pixels']}, 1 {REASONS['depth_failed']}")
    assert nothing_covered_message(fates, "m") == expected


def _fates(**counts):
    fates = dict.fromkeys(("nonfinite", "behind_camera", "before_near", "beyond_far", "outside_sides", "degenerate",
                           "culled", "between_pixels", "depth_failed", "drawn"), 0)
    fates.update(counts)
    return fates


def test_framing_hints_follow_what_removed_the_faces():
    """coverage.framing_hint: the near and far planes alone removed the faces -> where the mesh lies
    (it reaches the eye's plane when some w <= 0; else its view depths, the nearest rounded down and
    the farthest up to 3 digits; w all 1, orthographic: lower near / raise far); anything else removed
    some -> FRAMING_HINT; coordinates that vanish in float32 (0 < extent < 1e-30) -> scale it up."""
    from softraster.coverage import FRAMING_HINT, framing_hint
    faces = np.array([[0, 1, 2]])
    positions = np.ones((3, 3))

    def clip(w):
        return np.array([[0.0, 0.0, 0.0, value] for value in w], np.float32)

    assert "reaches the eye's plane" in framing_hint(_fates(faces=1, before_near=1), clip([0.0, 2.0, 3.0]), faces,
                                                      positions)
    depths = framing_hint(_fates(faces=1, beyond_far=1), clip([1.7438, 5.0, 25.123]), faces, positions)
    assert "view depths 1.74 to 25.2 from the eye: a near plane below 1.74 and a far plane beyond 25.2" in depths
    assert framing_hint(_fates(faces=1, beyond_far=1), clip([1.0, 1.0, 1.0]), faces, positions).startswith(
        " (lower the near plane or raise the far plane")
    two = np.array([[0, 1, 2], [0, 2, 1]])
    assert framing_hint(_fates(faces=2, beyond_far=1, outside_sides=1), clip([1.7, 5.0, 25.0]), two,
                        positions) == FRAMING_HINT
    assert framing_hint(_fates(faces=1, outside_sides=1), clip([1.0, 2.0, 3.0]), faces, np.zeros((3, 3))) == FRAMING_HINT
    assert "vanish in float32" in framing_hint(_fates(faces=1, outside_sides=1), clip([1.0, 2.0, 3.0]), faces,
                                               np.full((3, 3), 1e-31))


def test_numbers_in_the_nothing_covered_message_are_not_rounded_into_other_values():
    """coverage._number: 6 digits when they give the value back, else all its digits (a fov_y of
    179.9999 is not shown as 180)."""
    from softraster.coverage import _number
    assert _number(45.0) == "45" and _number(0.1) == "0.1"
    assert _number(179.9999) == "179.9999" and float(_number(1.0000001)) == 1.0000001


@pytest.mark.parametrize("axis, sign", [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)])
def test_a_face_beyond_any_one_side_lies_outside_the_field_of_view(axis, sign):
    """coverage.face_fates: a face wholly beyond one of the four side planes (x or y beyond +-w),
    in front of the camera and between near and far, is counted under outside_sides."""
    from softraster.coverage import face_fates
    clip = np.array([[0.0, 0.0, 0.0, 1.0], [0.2, 0.0, 0.0, 1.0], [0.0, 0.2, 0.0, 1.0]], np.float32)
    clip[:, axis] += sign * 2.0
    fates = face_fates(clip, np.array([[0, 1, 2]]), (16, 16))
    assert fates["outside_sides"] == 1 and fates["faces"] == 1
    assert sum(fates[k] for k in ("nonfinite", "behind_camera", "before_near", "beyond_far", "degenerate", "drawn")) == 0


def test_a_face_clipped_into_pieces_counts_once_when_it_fails_the_depth_test():
    """coverage.face_fates: "each face counted once": a face the near plane cuts into two pieces,
    both reaching pixel centres, is one face drawn and one depth_failed."""
    from softraster.coverage import face_fates
    clip = np.array([[-0.8, -0.8, 0.0, 1.0], [0.8, -0.8, 0.0, 1.0], [0.0, 0.8, -3.0, 1.0]], np.float32)  # z < -w: cut
    fates = face_fates(clip, np.array([[0, 1, 2]]), (32, 32))
    assert (fates["drawn"], fates["depth_failed"]) == (1, 1)


# --------------------------------------------------------------------------- conventions


def test_vector_length_is_nan_for_a_nan_component_wherever_it_is():
    """conventions.vector_length: "NaN when a component is NaN" (also when it is not the first)."""
    from softraster.conventions import vector_length
    for vector in ((math.nan, 0.0, 0.0), (0.0, math.nan, 0.0), (0.0, 0.0, math.nan), (3.0, math.nan, 4.0)):
        assert math.isnan(vector_length(vector)), vector
    assert vector_length((3e300, 4e300, 0.0)) == pytest.approx(5e300, rel=1e-15)  # no square overflows
    assert vector_length((3e-300, 0.0, 4e-300)) == pytest.approx(5e-300, rel=1e-15)  # nor underflows


def test_checked_number_and_count_take_both_ends_of_their_ranges_and_refuse_bools():
    """checked_number: finite and in [low, high] (``above``: strictly above low); checked_count: an
    integer (not a bool) in [low, high]."""
    from softraster.conventions import checked_count, checked_number
    assert checked_number("x", 1.0, "e", 0.0, 1.0) == 1.0 and checked_number("x", 0.0, "e", 0.0, 1.0) == 0.0
    with pytest.raises(ParameterError):
        checked_number("x", 0.0, "e", 0.0, 1.0, above=True)
    with pytest.raises(ParameterError):
        checked_number("x", math.nextafter(1.0, 2.0), "e", 0.0, 1.0)
    assert checked_count("n", 8, 0, 8) == 8 and checked_count("n", 0, 0, 8) == 0
    for value in (True, False, np.bool_(True), 9, -1, 2.0):
        with pytest.raises(ParameterError):
            checked_count("n", value, 0, 8)
    with pytest.raises(ParameterError) as error:
        sr.primitives.icosphere(True)
    assert error.value.parameter == "icosphere subdivisions"


def test_a_signalling_nan_decimal_is_refused_as_a_parameter_error():
    """conventions._real_number: a Decimal counts as a real number only when finite (float() of a
    signalling NaN raises a bare ValueError, which must not escape as such)."""
    from decimal import Decimal
    from softraster.conventions import checked_number
    for value in (Decimal("sNaN"), Decimal("NaN"), Decimal("Infinity")):
        with pytest.raises(ParameterError) as error:
            checked_number("x", value)
        assert error.value.parameter == "x"
    assert checked_number("x", Decimal("2.5")) == 2.5


def test_validate_size_bounds_both_sides():
    """validate_size: 1 <= W, H <= MAX_SIDE (16384) each, W * H <= MAX_PIXELS."""
    from softraster.conventions import MAX_SIDE, validate_size
    assert validate_size((MAX_SIDE, 1)) == (MAX_SIDE, 1) and validate_size((1, MAX_SIDE)) == (1, MAX_SIDE)
    for size in ((1, MAX_SIDE + 1), (MAX_SIDE + 1, 1)):
        with pytest.raises(ParameterError) as error:
            validate_size(size)
        assert error.value.parameter == "size"


@pytest.mark.parametrize("pixel", ["+3,4", "03,4", "3,1_0", "3.0,4", (True, 0), (0, False), (1.5, 2), (3, 4.25)])
def test_validate_pixel_takes_whole_numbers_only(pixel):
    """validate_pixel: a pair of whole numbers or the text 'X,Y' (each as int() writes it back:
    no sign, leading zero or underscore); not bools, not fractions."""
    from softraster.conventions import validate_pixel
    with pytest.raises(ParameterError) as error:
        validate_pixel(pixel)
    assert error.value.parameter == "pixel"


def test_validate_pixel_reads_what_it_takes():
    from softraster.conventions import validate_pixel
    assert validate_pixel("3,4") == (3, 4) and validate_pixel(" 3 , 4 ") == (3, 4)
    assert validate_pixel((1.0, np.int64(2))) == (1, 2) and validate_pixel([0, 0], (1, 1)) == (0, 0)


def test_float32_toward_is_the_nearest_float32_on_the_safe_side():
    """float32_toward(values, upward): the least float32 >= each value (upward) or the greatest <= it,
    checked in exact rationals against the float32 neighbours."""
    from fractions import Fraction
    from softraster.conventions import float32_toward
    rng = np.random.default_rng(7)
    values = np.concatenate([rng.standard_normal(200) * 10.0 ** rng.integers(-30, 30, 200),
                             [1.0, -1.0, 0.1, 1.0 + 2.0 ** -30, 3.0e38]])
    for upward in (True, False):
        got = float32_toward(values, upward)
        assert got.dtype == np.float32
        for value, bound in zip(values, got):
            v, b = Fraction(float(value)), Fraction(float(bound))
            beyond = Fraction(float(np.nextafter(bound, np.float32(-np.inf if upward else np.inf))))
            if upward:
                assert b >= v and beyond < v, (value, bound)
            else:
                assert b <= v and beyond > v, (value, bound)


def test_the_clip_range_is_one_of_the_two_gl_modes():
    """ndc_depth_min: -1 for negative_one_to_one, 0 for zero_to_one, ParameterError naming clip_range
    otherwise; depth_viewport: (1/2, 1/2) and (1, 0)."""
    from softraster.conventions import depth_viewport, ndc_depth_min
    assert ndc_depth_min("negative_one_to_one") == -1.0 and ndc_depth_min("zero_to_one") == 0.0
    assert depth_viewport() == (0.5, 0.5) and depth_viewport("zero_to_one") == (1.0, 0.0)
    for bogus in ("zero-to-one", "", "ZERO_TO_ONE"):
        with pytest.raises(ParameterError) as error:
            ndc_depth_min(bogus)
        assert error.value.parameter == "clip_range"


def test_matrix_product_refuses_shapes_that_do_not_chain():
    """conventions.matrix_product: a (..., K) times b (K, M); other shapes are a ValueError naming them."""
    from softraster.conventions import matrix_product
    with pytest.raises(ValueError, match=r"matrix_product of shapes \(2, 3\) and \(4, 4\)"):
        matrix_product(np.ones((2, 3)), np.eye(4))
    assert matrix_product(np.ones((2, 4)), np.eye(4)).tolist() == [[1.0] * 4] * 2


# --------------------------------------------------------------------------- the reference pipeline


@pytest.mark.parametrize("render", [sr.render, sr.reference.render], ids=["engine", "reference"])
@pytest.mark.parametrize("depth_format", ["float32", "unorm16", "unorm24"])
def test_reversed_z_buffers_are_cleared_to_zero_where_nothing_is_drawn(render, depth_format):
    """Reversed Z: glClearDepth(0) -- the depth image is 0.0 where empty (1.0 for the standard mode),
    a unorm buffer's clear code 0 (2^b - 1 for the standard mode): Framebuffer.depth and depth_code."""
    mesh, camera = sr.primitives.icosphere(0, radius=0.6), _camera()
    for mode, clear_depth in (("reversed", 0.0), ("standard", 1.0)):
        fb = render(mesh, camera, size=(10, 10), depth_format=depth_format, depth_mode=mode)
        empty = fb.triangle_id < 0
        assert 10 < empty.sum() < 100
        assert (fb.depth[empty] == clear_depth).all()
        if depth_format == "float32":
            assert fb.depth_code is None
        else:
            top = (1 << int(depth_format[5:])) - 1
            assert (fb.depth_code[empty] == (0 if mode == "reversed" else top)).all()


def test_the_reference_pipeline_hands_on_no_negative_zero_barycentrics():
    """interpolate.no_negative_zeros: "the barycentrics softraster returns have no negative zeros,
    clipped or not" -- the reference pipeline's too (a near plane through the sphere: its pieces'
    barycentrics mapped to their face come out -0.0 at centres on an edge)."""
    mesh, camera = sr.primitives.icosphere(2), sr.Camera(eye=(0.0, 0.0, 1.2), near=0.5)
    fb = sr.reference.render(mesh, camera, size=(33, 17))
    bary = fb.bary[fb.triangle_id >= 0]
    zero = bary == 0
    assert zero.sum() >= 10 and not np.signbit(bary[zero]).any()


@pytest.mark.parametrize("render", [sr.render, sr.reference.render], ids=["engine", "reference"])
def test_a_list_of_objects_refuses_a_per_render_model_cull_or_material(render):
    """check_object_arguments: with a list of objects the per-render model, cull and material stay
    unset (each Object has its own): ParameterError naming the one given."""
    objects = [sr.Object(sr.primitives.cube())]
    for name, value in (("model", np.eye(4)), ("cull", "back"), ("material", sr.Material())):
        with pytest.raises(ParameterError) as error:
            render(objects, _camera(), size=(8, 8), **{name: value})
        assert error.value.parameter == name


@pytest.mark.parametrize("render", [sr.render, sr.reference.render], ids=["engine", "reference"])
def test_info_names_the_depth_format_and_mode_only_when_not_the_defaults(render):
    """Framebuffer.info: depth_format and depth_mode "when not the defaults" (float32, standard)."""
    mesh, camera = sr.primitives.icosphere(0, radius=0.6), _camera()
    standard = render(mesh, camera, size=(8, 8))
    assert "depth_format" not in standard.info and "depth_mode" not in standard.info
    other = render(mesh, camera, size=(8, 8), depth_format="unorm16", depth_mode="reversed")
    assert (other.info["depth_format"], other.info["depth_mode"]) == ("unorm16", "reversed")


# --------------------------------------------------------------------------- depth buffer


def test_a_negative_zero_depth_is_stored_and_ordered_as_positive_zero():
    """depth_buffer.stored_depth: -0.0 is stored as +0.0, so GL_LESS sees -0.0 == +0.0: of two
    fragments at depth 0, the one drawn first keeps the pixel, whichever zero each has."""
    from softraster.depth_buffer import stored_keys, stored_value
    stored = stored_value(np.array([-0.0, 0.0], np.float32))
    assert stored.dtype == np.float32 and not np.signbit(stored).any()
    keys = stored_keys(stored, np.array([1, 0]))  # the -0.0 fragment is triangle 1, drawn after triangle 0
    assert keys[1] < keys[0]


# --------------------------------------------------------------------------- the command line's arguments


def test_a_background_on_the_command_line_is_three_or_four_numbers():
    """commands.common.colour_argument: 'R G B' or 'R G B A' (spaces or commas), alpha 1 when left
    out; one number, two or five are refused."""
    import argparse
    from softraster.commands.common import colour_argument
    assert colour_argument("1,0,0") == (1.0, 0.0, 0.0, 1.0) and colour_argument("1 0 0 0.5") == (1.0, 0.0, 0.0, 0.5)
    for text in ("0.5", "1 0", "1 0 0 1 1", ""):
        with pytest.raises(argparse.ArgumentTypeError):
            colour_argument(text)


def test_a_builtin_parameter_keeps_the_type_it_is_written_in():
    """commands.common.parse_builtin: 'subdivisions=3' is the integer 3, 'subdivisions=3.0' the float
    3.0 (which a count then refuses, as sr.primitives.icosphere(3.0) does)."""
    from softraster.commands.common import parse_builtin
    assert parse_builtin("icosphere:subdivisions=3").parameters == {"subdivisions": 3}
    written = parse_builtin("cube:size=2.0").parameters["size"]
    assert type(written) is float and written == 2.0
    with pytest.raises(ParameterError):
        sr.primitives.builtin_mesh("icosphere", **parse_builtin("icosphere:subdivisions=3.0").parameters)


def test_positive_int_refuses_zero():
    """commands.common.positive_int: "a whole number >= 1"."""
    import argparse
    from softraster.commands.common import positive_int
    assert positive_int("1") == 1 and positive_int("12") == 12
    for text in ("0", "-3", "1.5"):
        with pytest.raises(argparse.ArgumentTypeError):
            positive_int(text)


def test_a_near_or_far_of_zero_is_passed_on_not_dropped():
    """commands.common.plane_overrides: --near / --far as camera fields when given ({} when neither):
    a given 0 is passed on (to be refused by the camera), not taken as "not given"."""
    import argparse
    from softraster.commands.common import plane_overrides
    assert plane_overrides(argparse.Namespace(near=None, far=None)) == {}
    assert plane_overrides(argparse.Namespace(near=0.0, far=None)) == {"near": 0.0}
    assert plane_overrides(argparse.Namespace(near=None, far=0.0)) == {"far": 0.0}


def test_a_mesh_file_is_framed_unless_the_command_line_places_the_camera(tmp_path):
    """commands.common.wants_fit: --fit / --no-fit when given, else a bare mesh file is framed unless
    --eye or --target places the camera."""
    import argparse
    from softraster.commands.common import scene_from_source, wants_fit
    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = scene_from_source(str(path))
    given = dict(fit=None, eye=None, target=None)
    assert wants_fit(scene, argparse.Namespace(**given))
    assert not wants_fit(scene, argparse.Namespace(**{**given, "target": (0.0, 0.0, 0.0)}))
    assert not wants_fit(scene, argparse.Namespace(**{**given, "eye": (0.0, 0.0, 5.0)}))
    assert not wants_fit(scene, argparse.Namespace(**{**given, "fit": False}))
    assert not wants_fit(scene_from_source("cube"), argparse.Namespace(**given))  # a built-in: not a bare file


def test_register_shader_refuses_anything_not_callable():
    """register_shader: ParameterError naming shader unless it is "a callable shader(fragments, context)"."""
    for shader in (5, "depth", (lambda f, c: None,)):
        with pytest.raises(ParameterError) as error:
            sr.register_shader("round7_not_callable", shader)
        assert error.value.parameter == "shader"
    assert "round7_not_callable" not in sr.shading_names()


# --------------------------------------------------------------------------- comparing images


def test_a_gray_image_is_compared_as_rgb_without_alpha():
    """golden_images: an (H, W) image is gray: its value in R, G and B, no alpha of its own, so that
    it matches the RGBA image of that gray (any alpha: on RGB only when either side has no alpha)."""
    from softraster.golden_images import compare
    gray = np.full((2, 3), 0.25, np.float32)
    rgba = np.dstack([np.full((2, 3, 3), 0.25, np.float32), np.full((2, 3), 0.5, np.float32)])
    assert compare(gray, rgba).max_abs == 0.0
    other = rgba.copy()
    other[1, 2, 1] = 0.75
    comparison = compare(gray, other)
    assert comparison.max_abs == 0.5 and comparison.differing_count() == 1


@pytest.mark.parametrize("image", [np.zeros((0, 5, 4), np.float32), np.zeros((5, 0, 3), np.float32),
                                   np.zeros((2, 2, 4), np.int32), np.zeros((2, 2, 4), np.int64)])
def test_empty_and_integer_images_are_refused(image):
    """golden_images: "an (H, W, 4), (H, W, 3) or (H, W) image" of at least one pixel, "a float or
    uint8 image" (an int32 image's scale is unknown): ParameterError naming the side."""
    from softraster.golden_images import compare
    ok = np.zeros((2, 2, 4), np.float32)
    with pytest.raises(ParameterError) as error:
        compare(image, ok)
    assert error.value.parameter == "reference"


def test_an_rgb_image_gets_alpha_one():
    """golden_images.Comparable.color: "(H, W, 4) float32 for images (alpha 1 where the source had none)"."""
    from softraster.golden_images import as_comparable
    for image in (np.full((2, 3, 3), 0.25, np.float32), np.full((2, 3, 3), 64, np.uint8), np.zeros((2, 3))):
        comparable = as_comparable(image)
        assert comparable.color.shape == (2, 3, 4) and comparable.color.dtype == np.float32
        assert (comparable.color[..., 3] == 1.0).all()


def test_a_nan_colour_is_an_infinite_difference_that_counts():
    """golden_images.Comparison: NaN counts as a difference -- max_abs is inf ("inf (NaN colour)"),
    and the pixel is counted by differing_count whatever max_abs."""
    from softraster.golden_images import compare, image_failures
    reference = np.full((2, 2, 4), 0.5, np.float32)
    candidate = reference.copy()
    candidate[0, 1, 2] = np.nan
    comparison = compare(reference, candidate)
    assert comparison.max_abs == math.inf
    assert comparison.differing_count() == 1 and comparison.differing_count(0.9) == 1
    failures = image_failures(comparison, max_abs=0.9)
    assert len(failures) == 1 and "1 of 4 pixels" in failures[0] and "inf (NaN colour)" in failures[0]


def test_an_unmeasured_nan_ssim_fails_an_ssim_bound():
    """golden_images.image_failures: the comparison passes only if the SSIM "is at least ssim_min":
    a NaN SSIM is not."""
    import dataclasses
    from softraster.golden_images import compare, image_failures
    image = np.full((4, 4, 4), 0.5, np.float32)
    comparison = compare(image, image)
    nan_ssim = dataclasses.replace(comparison, metrics={**comparison.metrics, "ssim": math.nan})
    assert image_failures(dataclasses.replace(comparison, metrics={**comparison.metrics, "ssim": 1.0}), ssim_min=0.9) == []
    failures = image_failures(nan_ssim, ssim_min=0.9)
    assert len(failures) == 1 and "SSIM nan" in failures[0]


def test_a_difference_in_levels_is_rounded_to_the_nearest_level():
    """golden_images.levels_text: the value and its 8-bit levels, round(value * 255) for 8-bit ones."""
    from softraster.golden_images import levels_text
    assert levels_text(1.99 / 255, True).endswith("(2 levels)")
    assert levels_text(3 / 255, True).endswith("(3 levels)") and levels_text(math.inf, True) == "inf (NaN colour)"


def test_image_failures_refuses_what_is_not_a_comparison():
    """golden_images.checked_comparison: ParameterError naming comparison unless it is a Comparison."""
    from softraster.golden_images import image_failures
    for value in ("a.png", np.zeros((2, 2, 4)), 3):
        with pytest.raises(ParameterError) as error:
            image_failures(value)
        assert error.value.parameter == "comparison"


# --------------------------------------------------------------------------- pipeline, setup, interpolation


def test_the_precision_warning_is_only_for_the_shadings_it_changes():
    """pipeline.warn_if_precision_unused: float64 asked of the GL backend warns for the shadings the
    precision changes (PRECISION_SHADINGS: the lit ones and linear_depth), not for the depth view."""
    import warnings
    from softraster.pipeline import warn_if_precision_unused
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_if_precision_unused("float64", "gl", "depth")
        warn_if_precision_unused("float32", "gl", "phong")
        warn_if_precision_unused("float64", "numpy", "phong")
    for shading in ("phong", "gouraud", "flat", "normals", "linear_depth"):
        with pytest.warns(sr.SoftrasterWarning, match=r"^precision 'float64' is the numpy backend's"):
            warn_if_precision_unused("float64", "gl", shading)


def test_objects_out_of_view_say_so():
    """render_with: a render that covers no pixel warns; for objects, that none is in view."""
    behind = sr.model_matrix(translate=(0.0, 0.0, 20.0))
    objects = [sr.Object(sr.primitives.cube(), behind), sr.Object(sr.primitives.icosphere(0), behind)]
    with pytest.warns(sr.SoftrasterWarning, match=r"^nothing covered: none of the 2 object\(s\) is in view$"):
        fb = sr.render(objects, _camera(), size=(8, 8))
    assert (fb.triangle_id == -1).all()


def test_a_shader_returning_complex_colours_is_refused():
    """assemble_framebuffer: a shader must return real numbers (float or integer RGBA)."""
    from softraster import shading
    name = "round7_complex"
    sr.register_shader(name, lambda fragments, context: np.ones((fragments.count, 4), np.complex64))
    try:
        with pytest.raises(ParameterError, match=r"expected a shader returning real numbers") as error:
            sr.render(sr.primitives.cube(), _camera(), size=(8, 8), shading=name)
        assert error.value.parameter == f"shading {name!r}"
    finally:
        shading._SHADERS.pop(name, None)


def test_setup_keeps_one_over_w_in_float64_and_checks_per_face_cull_modes():
    """triangle_setup.SetupTriangles.inv_w: 1 / w_clip of the corners in float64 (of the float32 w);
    setup_triangles: an (F,) array of cull modes is checked like one mode."""
    from softraster.clipping import clip_triangles
    from softraster.triangle_setup import setup_triangles
    clip = np.array([[-1.0, -1.0, 0.0, 3.0], [2.0, -1.0, 0.0, 7.0], [0.0, 1.5, 0.0, 2.9]], np.float32)
    clipped = clip_triangles(clip, np.array([[0, 1, 2]]))
    triangles = setup_triangles(clipped, (16, 16))
    w = clip[:, 3].astype(np.float64)
    assert triangles.inv_w.dtype == np.float64 and triangles.inv_w[0].tolist() == (1.0 / w).tolist()
    with pytest.raises(ParameterError) as error:
        setup_triangles(clipped, (16, 16), cull=np.array(["bogus"]))
    assert error.value.parameter == "cull"


def test_interpolate_attribute_sums_in_the_documented_order():
    """interpolate.interpolate_attribute: "(b_0 v_0 + b_1 v_1) + b_2 v_2", each operation rounded once
    (so 1 + 2^-53 + 2^-53 is 1, where the other order would give 1 + 2^-52)."""
    from softraster.interpolate import interpolate_attribute
    tiny = 2.0 ** -53
    bary = np.array([[1.0, 1.0, 1.0], [0.5, 0.25, 0.25]])
    values = np.array([[[1.0], [tiny], [tiny]], [[3.0], [5.0], [7.0]]])
    got = interpolate_attribute(bary, values)
    assert got[:, 0].tolist() == [(1.0 + tiny) + tiny, (0.5 * 3.0 + 0.25 * 5.0) + 0.25 * 7.0] == [1.0, 4.5]


def test_interpolate_attribute_in_float32_rounds_the_corner_values_first():
    """interpolate.interpolate_attribute(dtype=float32): "bary and the corner values are rounded to
    it first", then every product and sum in float32 (as GLSL interpolates)."""
    from softraster.interpolate import interpolate_attribute
    rng = np.random.default_rng(3)
    bary = rng.dirichlet((1.0, 1.0, 1.0), 200)
    values = rng.standard_normal((200, 3, 3)) * 10.0 ** rng.integers(-3, 4, (200, 3, 3))
    got = interpolate_attribute(bary, values, np.float32)
    assert got.dtype == np.float32
    b, v = bary.astype(np.float32), values.astype(np.float32)
    expected = (b[:, 0, None] * v[:, 0] + b[:, 1, None] * v[:, 1]) + b[:, 2, None] * v[:, 2]  # float32 throughout
    assert expected.dtype == np.float32 and np.array_equal(got, expected)
