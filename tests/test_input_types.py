"""Values of the wrong type or beyond what the arithmetic holds: one ParameterError (or one line
of the command line) naming the parameter, never a raw numpy / Python exception, a numpy
RuntimeWarning or a silently wrong render (issue "hardening": strings and bools where numbers
are expected, complex matrices, extreme camera values, shaders registered by users)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import softraster as sr
from softraster import shading
from softraster.cli import main
from softraster.errors import ParameterError, SceneError

from helpers import refused

MESH = sr.primitives.icosphere(1)


@pytest.mark.parametrize("size", [("64", "64"), (True, 64), (64, False), "64", "64x64", (64,), (64, 64, 1), (64.5, 64),
                                  (np.bool_(True), 8), None, 64])
def test_a_size_is_two_whole_numbers(size):
    refused(lambda: sr.render(MESH, sr.Camera(), size=size), "size")


def test_a_size_may_be_numpy_integers_or_whole_floats():
    for size in ((np.int32(8), np.uint16(6)), (8.0, 6.0), np.array([8, 6])):
        assert sr.render(MESH, sr.Camera(), size=size).color.shape == (6, 8, 4)


@pytest.mark.parametrize("field, value", [("eye", ("0", "0", "5")), ("eye", (True, False, True)), ("target", (0, 0, "1")),
                                          ("up", [0, 1, None]), ("eye", np.array(["0", "0", "5"])),
                                          ("eye", np.array([0, 0, 5 + 1j])), ("eye", [[0, 0, 5]])])
def test_camera_vectors_are_three_real_numbers(field, value):
    refused(lambda: sr.Camera(**{field: value}), field)


@pytest.mark.parametrize("arguments, name", [({"scale": "2"}, "scale"), ({"scale": True}, "scale"),
                                             ({"translate": (True, 0, 0)}, "translate"),
                                             ({"rotate_deg": ("0", 0, 0)}, "rotate_deg"),
                                             ({"scale": (1, 2, 1j)}, "scale")])
def test_model_matrix_arguments_are_real_numbers(arguments, name):
    refused(lambda: sr.model_matrix(**arguments), name)


def test_a_complex_or_string_model_matrix_is_refused_not_truncated():
    refused(lambda: sr.render(MESH, sr.Camera(), size=(8, 8), model=np.eye(4) * (1 + 5j)), "model", "complex128")
    refused(lambda: sr.render(MESH, sr.Camera(), size=(8, 8), model=np.eye(4).astype(str)), "model")
    refused(lambda: sr.normal_matrix("x"), "model")
    refused(lambda: sr.normal_matrix(np.eye(3)), "model", "4x4")
    assert np.array_equal(sr.normal_matrix(np.eye(4).tolist()), np.eye(3))  # lists of numbers stay fine
    assert np.array_equal(sr.normal_matrix(np.eye(4, dtype=np.float32)), np.eye(3))


@pytest.mark.parametrize("arguments, name, words", [
    ({"eye": (1e300, 0, 0)}, "eye", "magnitude at most 1e+18"),
    ({"target": (0, -1e19, 0)}, "target", "magnitude"),
    ({"up": (0, 1e300, 0)}, "up", "magnitude"),
    ({"eye": (0, 0, 1e-300)}, "target", "at least 1e-18 from eye"),
    ({"far": 1e308}, "far", "at most 1e+18"),
    ({"near": 1e-300, "far": 1.0}, "near", "at least 1e-18"),
    ({"fov_y": 1e-300}, "fov_y", "at least 1e-06 degrees"),
])
def test_extreme_camera_values_name_their_parameter(arguments, name, words):
    """Values whose matrices overflow: the parameter at fault, not a later one (eye 1e300 used to
    overflow in look_at's dot product and blame ``up``) and not a blank render with a NaN warning."""
    message = refused(lambda: sr.Camera(**arguments), words)
    assert message.startswith(f"{name}:"), message


def test_the_bounds_keep_the_camera_values_people_use():
    for arguments in ({"near": 1e-6, "far": 1e9}, {"fov_y": 0.01}, {"fov_y": 179.9}, {"eye": (0, 0, 1e12)}):
        sr.Camera(**arguments)


def test_extreme_eye_on_the_command_line_is_one_line(capsys):
    status = main(["render", "icosphere", "--eye", "1e300", "0", "0", "-o", "unused.png"])
    error = capsys.readouterr().err.strip()
    assert status == 2 and error.count("\n") == 0, error
    assert "eye: expected coordinates of magnitude" in error and "RuntimeWarning" not in error, error


def test_register_shader_refuses_bad_names_shaders_and_built_ins():
    refused(lambda: sr.register_shader("phong", None), "built-in")
    refused(lambda: sr.register_shader("phong", lambda f, c: None), "built-in")
    refused(lambda: sr.register_shader(5, lambda f, c: None), "shading name")
    refused(lambda: sr.register_shader("my toon", lambda f, c: None), "shading name")
    refused(lambda: sr.register_shader("", lambda f, c: None), "shading name")
    refused(lambda: sr.register_shader("  ", lambda f, c: None), "shading name")
    refused(lambda: sr.register_shader("caf\u00e9", lambda f, c: None), "shading name")
    refused(lambda: sr.register_shader("toon_x", None), "callable")
    refused(lambda: sr.register_shader("toon_x", lambda f, c: None, geometry_stage="yes"), "geometry_stage")
    refused(lambda: sr.register_shader("toon_x", lambda f, c: None, geometry_stage=1), "geometry_stage: expected True or False")  # as every flag
    assert "toon_x" not in sr.shading_names() and shading.get_shader("phong") is not None
    assert sr.shading_names() == tuple(sorted(sr.shading_names()))  # still sortable: no int name got in


@pytest.fixture
def custom_shaders():
    names = []

    def register(name, shader):
        sr.register_shader(name, shader)
        names.append(name)

    yield register
    for name in names:
        shading._SHADERS.pop(name, None)  # the registry's own table: tests leave no shader behind


def test_a_registered_shader_renders_and_bad_colours_are_refused(custom_shaders):
    custom_shaders("constant_test", lambda fragments, context: np.full((fragments.count, 4), 0.25, np.float32))
    fb = sr.render(MESH, sr.Camera(eye=(0, 0, 3)), size=(24, 24), shading="constant_test")
    assert fb.coverage.any() and np.all(fb.color[fb.coverage] == np.float32(0.25))
    custom_shaders("complex_test", lambda fragments, context: np.ones((fragments.count, 4), complex))
    custom_shaders("text_test", lambda fragments, context: np.full((fragments.count, 4), "x"))
    custom_shaders("shape_test", lambda fragments, context: np.ones((fragments.count, 3)))
    for name, words in (("complex_test", "real numbers"), ("text_test", "real numbers"), ("shape_test", "RGBA")):
        refused(lambda: sr.render(MESH, sr.Camera(eye=(0, 0, 3)), size=(24, 24), shading=name), f"shading '{name}'", words)


def test_library_entry_points_refuse_wrong_types():
    refused(lambda: sr.load_scene(None), "path", "NoneType")
    refused(lambda: sr.load_scene(5), "path")
    refused(lambda: sr.explain.format_report({}), "report", "explain_pixel")
    refused(lambda: sr.explain.format_report("text"), "report")
    refused(lambda: sr.explain_pixel("suzanne", (0, 0)), "scene_or_mesh", "sr.load_scene")


def test_scene_file_light_list_must_not_be_empty(tmp_path):
    path = tmp_path / "nolight.toml"
    path.write_text('light = []\n[mesh]\nbuiltin = "icosphere"\n')
    with pytest.raises(SceneError, match="empty list"):
        sr.load_scene(path)
    with pytest.raises(ParameterError, match="light"):  # the library says the same of light=[]
        sr.render(MESH, sr.Camera(), size=(8, 8), light=[])


@pytest.mark.parametrize("arguments, words", [
    (["render", "icosphere:subdivisions=3,subdivisions=2", "-o", "x.png"], "given twice"),
    (["compare", "icosphere", "--tolerance", ""], "tolerance"),
    (["depth", "--plot", ""], "--plot"),
])
def test_command_line_values_that_were_accepted_silently(arguments, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status = main(arguments)
    error = capsys.readouterr().err.strip()
    assert status == 2 and words in error and error.count("\n") == 0, error
    assert list(tmp_path.iterdir()) == []


def test_out_of_memory_is_one_line(capsys, monkeypatch, tmp_path):
    """numpy's MemoryError ("Unable to allocate ...") on input that passed every check (a mesh of
    tens of millions of faces on a small machine): one line with the size, not a traceback."""
    from softraster import scene as scene_module

    def exhausted(self, *args, **kwargs):
        raise MemoryError("Unable to allocate 1.12 GiB for an array with shape (3, 3, 33554432) and data type float64")

    monkeypatch.setattr(scene_module.Scene, "render", exhausted)
    status = main(["render", "icosphere", "-o", str(tmp_path / "x.png")])
    error = capsys.readouterr().err.strip()
    assert status == 2 and error.count("\n") == 0, error
    assert error.startswith("softraster render: error: out of memory (Unable to allocate 1.12 GiB") and "--size" in error
    assert not (tmp_path / "x.png").exists()


def test_camera_numbers_take_what_its_vectors_take():
    """fov_y, near and far take the numbers eye, target and up take (a 0-d numpy array, a Fraction,
    a Decimal: checked_number and real_array agree), and refuse bools, NaN and 1-element arrays."""
    from decimal import Decimal
    from fractions import Fraction

    plain = sr.Camera(eye=(0.0, 0.0, 5.0), fov_y=45.0, near=1.5, far=20.0)
    for fov_y, near, far, eye in ((np.array(45.0), np.array(1.5), np.array(20), (np.array(0.0), 0, 5)),
                                  (Fraction(45), Fraction(3, 2), Fraction(20), (Fraction(0), 0, 5)),
                                  (Decimal("45"), Decimal("1.5"), Decimal(20), (Decimal(0), 0, 5))):
        camera = sr.Camera(eye=eye, fov_y=fov_y, near=near, far=far)
        assert camera == plain and all(type(getattr(camera, key)) is float for key in ("fov_y", "near", "far"))
    assert np.array_equal(sr.perspective(np.array(45.0), Fraction(4, 3), Decimal("1.5"), 20),
                          sr.perspective(45.0, 4 / 3, 1.5, 20.0))
    assert sr.depth.horizontal_fov(Decimal(45), Decimal(2)) == sr.depth.horizontal_fov(45.0, 2.0)
    for value in (np.array(True), True, np.bool_(True), Decimal("nan"), np.array([45.0]), np.array(45 + 0j), "45"):
        refused(lambda: sr.Camera(fov_y=value), "fov_y: expected a finite number")
    assert "got 45.0" not in refused(lambda: sr.Camera(fov_y=np.array(200.0)), "fov_y: expected degrees in")


@pytest.mark.parametrize("background", [(True, False, 0, 1), [np.bool_(True), 0, 0], ("1", "0", "0"),
                                        np.array([True, False, True]), {"r": 1}])
def test_a_background_is_real_numbers_not_bools_or_strings(background):
    refused(lambda: sr.render(MESH, sr.Camera(), size=(8, 8), background=background), "background: expected")


def test_builtin_meshes_refuse_sizes_whose_coordinates_overflow():
    refused(lambda: sr.primitives.torus(1e308, 1e308), "torus minor_radius", "finite")
    assert np.isfinite(sr.primitives.torus(1.7e308).positions).all()  # its outer radius is still finite
    refused(lambda: sr.primitives.builtin_mesh(["cube"]), "mesh: expected a mesh file or one of the built-in")
    for value in (True, "2", None, np.nan, -1.0, 0.0):
        refused(lambda: sr.primitives.torus(value), "torus major_radius")


@pytest.mark.parametrize("size", [1e200, 1e-170, 1e-320, 1e308])
def test_a_built_in_mesh_of_any_finite_size_has_its_normals(size):
    """The area-weighted normals of a mesh whose cross products overflow (1e200) or underflow
    (1e-170) in float64 were (0, 0, 0): silently unlit. Scaled by a power of two first, exactly."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        normals = sr.primitives.cube(size).normals
    assert np.array_equal(normals, sr.primitives.cube().normals)


def test_the_mesh_helpers_check_their_arguments():
    from softraster import mesh as M

    positions, faces = MESH.positions, MESH.faces
    refused(lambda: M.face_normals("x", faces), "positions: expected an (N, 3) numpy array of real numbers")
    refused(lambda: M.face_normals(positions, faces.astype(float)), "faces: expected an (N, 3) numpy array of integers")
    refused(lambda: M.area_weighted_vertex_normals(positions[:, :2], faces), "positions: expected an (N, 3)")
    top = positions.shape[0] - 1
    for bad, shown in [(-1, f"-1..{top}"), (top + 1, f"0..{top + 1}")]:  # -1 used to wrap to the last vertex
        wrong = faces.copy()
        wrong[0, 0] = bad
        for helper in (M.face_normals, M.area_weighted_vertex_normals):
            refused(lambda: helper(positions, wrong), f"faces: expected vertex indices in [0, {top}] (found {shown})")
    refused(lambda: M.bounding_sphere(np.zeros((0, 3))), "points: expected at least one point")
    refused(lambda: M.bounding_sphere(np.array([[0.0, np.nan, 0.0]])), "points: expected at least one point, all finite")
    refused(lambda: M.bounding_sphere("x"), "points: expected an (N, 3)")
    refused(lambda: M.fan_triangulate("x"), "polygons: expected a list")
    refused(lambda: M.fan_triangulate([np.zeros((2, 2), np.int64)]), "polygons[0]: expected a (P, k) integer array")
    refused(lambda: M.validate_faces([[0, 1, 2]], "3"), "vertex_count: expected an integer")
    refused(lambda: M.find_mesh_file("x.obj", 3), "scene_folder: expected None or a folder path")
    refused(lambda: sr.Mesh(positions, faces, name=3), "name: expected a str")


def test_a_size_of_exactly_the_pixel_bound_is_accepted_and_one_row_more_refused():
    """W * H <= MAX_PIXELS (2^26) with sides up to MAX_SIDE: 8192 x 8192 and 16384 x 4096 are
    exactly the bound, 16384 x 4097 one row over it."""
    from softraster.conventions import MAX_PIXELS, MAX_SIDE, validate_size

    assert validate_size((8192, 8192)) == (8192, 8192) and 8192 * 8192 == MAX_PIXELS
    assert validate_size((MAX_SIDE, MAX_PIXELS // MAX_SIDE)) == (MAX_SIDE, MAX_PIXELS // MAX_SIDE)
    with pytest.raises(sr.ParameterError, match=f"at most {MAX_PIXELS} pixels"):
        validate_size((MAX_SIDE, MAX_PIXELS // MAX_SIDE + 1))
    with pytest.raises(sr.ParameterError, match=f"between 1 and {MAX_SIDE}"):
        validate_size((MAX_SIDE + 1, 1))
