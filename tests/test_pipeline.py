"""The public API end to end: depth test ties, bad input, determinism, mesh files, the CLI."""

import subprocess
import sys
import warnings

import numpy as np
import pytest

import softraster as sr
from softraster import rasterize as rasterize_module
from softraster.cli import COMMANDS, build_parser, main

CAMERA = sr.Camera(eye=(0, 0.5, 4), target=(0, 0, 0), near=1.5, far=20.0)


def test_framebuffer_layout_and_types():
    mesh = sr.primitives.icosphere(2)
    fb = sr.render(mesh, CAMERA, (64, 48), "depth", background=(0.2, 0.3, 0.4, 1.0))
    assert fb.color.shape == (48, 64, 4) and fb.color.dtype == np.float32
    assert fb.depth.shape == (48, 64) and fb.depth.dtype == np.float32
    assert fb.triangle_id.dtype == np.int64 and fb.bary.dtype == np.float32 and fb.bary.shape == (48, 64, 3)
    empty = ~fb.coverage
    assert np.all(fb.depth[empty] == 1.0) and np.all(fb.triangle_id[empty] == -1)
    np.testing.assert_array_equal(fb.color[empty], np.broadcast_to([0.2, 0.3, 0.4, 1.0], (empty.sum(), 4)).astype(np.float32))
    np.testing.assert_allclose(fb.bary[fb.coverage].sum(axis=1), 1.0, atol=1e-6)
    np.testing.assert_array_equal(fb.color[fb.coverage][:, 0], fb.depth[fb.coverage])


def _frame_arrays(height=4, width=5) -> dict:
    return {"color": np.zeros((height, width, 4), np.float32), "depth": np.ones((height, width), np.float32),
            "triangle_id": np.full((height, width), -1, np.int64), "bary": np.zeros((height, width, 3), np.float32)}


@pytest.mark.parametrize("field, value", [
    ("color", "x"), ("depth", "y"), ("triangle_id", 1), ("bary", None), ("color", np.zeros((4, 5, 3), np.float32)),
    ("color", np.zeros((1, 1, 4), np.float32)), ("depth", np.ones((4, 5, 1), np.float32)), ("depth", np.ones(20, np.float32)),
    ("triangle_id", np.zeros((1, 1), np.int64)), ("triangle_id", np.zeros((4, 5), np.float32)),
    ("bary", np.zeros((4, 5, 2), np.float32)), ("bary", np.zeros((4, 5, 3), complex)), ("color", [[[0.0] * 4] * 5] * 4),
    ("depth", np.full((4, 5), "a")), ("object_id", np.zeros((5, 4), np.int64)), ("object_id", np.zeros((4, 5))),
    ("depth_code", np.zeros((4, 5), np.float32)), ("depth_code", "codes"), ("info", None), ("info", [("backend", "numpy")]),
])
def test_a_framebuffer_is_made_of_consistent_arrays(field, value):
    """Framebuffer(...) checks its fields' shapes and dtypes (not their pixels) when it is made:
    ParameterError naming the field, not a wrong shape or a bare error in whatever reads it later."""
    arrays = {**_frame_arrays(), field: value}
    with pytest.raises(sr.ParameterError, match=rf"^framebuffer\.{field}: expected "):
        sr.Framebuffer(**arrays)


def test_every_framebuffer_the_backends_make_passes_its_checks():
    fb = sr.Framebuffer(**_frame_arrays(), object_id=np.zeros((4, 5), np.int64), depth_code=np.zeros((4, 5), np.uint32))
    assert fb.size == (5, 4) and fb.object_id.dtype == np.int64
    arrays = _frame_arrays()
    made = sr.Framebuffer(**arrays)
    assert all(made.arrays()[key] is arrays[key] for key in arrays)  # not copied
    objects = [sr.Object(sr.primitives.icosphere(1)), sr.Object(sr.primitives.cube(), sr.model_matrix(translate=(1, 0, 0)))]
    for render in (sr.render, sr.reference.render):
        for source in (sr.primitives.icosphere(1), objects):
            fb = render(source, CAMERA, (12, 10), "depth", depth_format="unorm24")
            assert fb.depth_code.dtype == np.uint32 and fb.object_id.shape == (10, 12)


@pytest.mark.gl
def test_every_framebuffer_the_gl_backend_makes_passes_its_checks():
    """The GL backend's Framebuffers (read back from its targets) pass Framebuffer's check too."""
    objects = [sr.Object(sr.primitives.icosphere(1)), sr.Object(sr.primitives.cube(), sr.model_matrix(translate=(1, 0, 0)))]
    try:
        for source in (sr.primitives.icosphere(1), objects):
            for depth_format in ("float32", "unorm24"):
                fb = sr.render(source, CAMERA, (12, 10), "phong", backend="gl", depth_format=depth_format)
                assert fb.color.shape == (10, 12, 4) and fb.object_id.shape == (10, 12)
                assert (fb.depth_code is None) == (depth_format == "float32")
    except sr.GLUnavailableError as error:
        pytest.skip(f"no OpenGL: {error}")  # conftest turns a skip into a failure in CI


@pytest.mark.parametrize("backend", [["numpy"], None, 3, "vulkan"])
def test_an_unknown_backend_is_refused_by_name(backend):
    mesh = sr.primitives.icosphere(1)
    with pytest.raises(sr.ParameterError, match=r"^backend: expected 'numpy' or 'gl'"):
        sr.render(mesh, CAMERA, (8, 8), backend=backend)
    with pytest.raises(sr.ParameterError, match=r"^backend: expected 'numpy' or 'gl'"):
        sr.scene.Scene(mesh=mesh, mesh_spec=sr.scene.MeshSpec(builtin="icosphere"), size=(8, 8)).render(backend=backend)


@pytest.mark.parametrize("mode", ["Full", "bogus", None, ["full"]])
def test_an_unknown_gl_mode_is_refused_by_name_whatever_the_backend(mode):
    """A typo in gl_mode (Scene.render's mode) was ignored by the numpy backend: the same call
    with backend="gl" failed only then."""
    mesh = sr.primitives.icosphere(1)
    with pytest.raises(sr.ParameterError, match=r"^gl_mode: expected one of full, shared"):
        sr.render(mesh, CAMERA, (8, 8), gl_mode=mode)
    with pytest.raises(sr.ParameterError, match=r"^mode: expected one of full, shared"):
        sr.scene.Scene(mesh=mesh, mesh_spec=sr.scene.MeshSpec(builtin="icosphere"), size=(8, 8)).render(mode=mode)


def test_row_zero_is_the_top_of_the_image():
    # a triangle in the upper half of the view must land in the first rows
    mesh = sr.Mesh([(-1, 0.5, 0), (1, 0.5, 0), (0, 1.5, 0)], [[0, 1, 2]])
    fb = sr.render(mesh, sr.Camera(eye=(0, 0, 5)), (32, 32))
    rows = np.nonzero(fb.coverage)[0]
    assert rows.max() < 16


def test_equal_depth_goes_to_the_earlier_triangle():
    quad = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    faces = [[0, 1, 2], [0, 2, 3], [0, 1, 2], [0, 2, 3]]  # the same two triangles drawn twice
    fb = sr.render(sr.Mesh(quad, faces), CAMERA, (40, 40))
    assert set(np.unique(fb.triangle_id)) == {-1, 0, 1}
    fb_reversed = sr.render(sr.Mesh(quad, faces[::-1]), CAMERA, (40, 40))
    assert set(np.unique(fb_reversed.triangle_id)) == {-1, 0, 1}  # now faces 0, 1 are the other copies


def test_nearer_triangle_wins_regardless_of_order():
    near_tri = [(-1, -1, 0.5), (1, -1, 0.5), (0, 1, 0.5)]
    far_tri = [(-1, -1, -0.5), (1, -1, -0.5), (0, 1, -0.5)]
    fb = sr.render(sr.Mesh(far_tri + near_tri, [[0, 1, 2], [3, 4, 5]]), CAMERA, (40, 40))
    assert np.all(fb.triangle_id[fb.coverage] == 1)


def test_nan_vertices_are_dropped_and_counted_in_a_warning():
    positions = np.array(sr.primitives.icosphere(1).positions)
    positions[0] = np.nan
    mesh = sr.Mesh(positions, sr.primitives.icosphere(1).faces)
    with pytest.warns(sr.SoftrasterWarning, match=r"5 triangle\(s\) with NaN"):
        fb = sr.render(mesh, CAMERA, (32, 32))
    assert fb.coverage.any() and np.all(np.isfinite(fb.color))
    used = np.any(mesh.faces == 0, axis=1)
    assert not np.isin(fb.triangle_id, np.flatnonzero(used)).any()


def test_degenerate_triangles_cover_nothing_and_raise_nothing():
    mesh = sr.Mesh([(0, 0, 0), (1, 1, 0), (2, 2, 0), (0, 0, 0)], [[0, 1, 2], [0, 3, 1], [1, 1, 1]])
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        fb = sr.render(mesh, CAMERA, (32, 32))
    assert not fb.coverage.any()
    # no numpy warning and no error: only softraster's own word that nothing was covered, and why
    assert [w.category for w in record] == [sr.SoftrasterWarning]
    assert "nothing covered" in str(record[0].message) and "2 have zero area on screen" in str(record[0].message)


@pytest.mark.parametrize(
    "call, parameter",
    [
        (lambda m, c: sr.render(m, c, (0, 10)), "size"),
        (lambda m, c: sr.render(m, c, (20000, 10)), "size"),
        (lambda m, c: sr.render(m, c, (16384, 16384)), "size"),
        (lambda m, c: sr.render(m, c, (10.5, 10)), "size"),
        (lambda m, c: sr.render(m, c, "big"), "size"),
        (lambda m, c: sr.render(m, c, (8, 8), shading="toon"), "shading"),
        (lambda m, c: sr.render(m, c, (8, 8), cull="sideways"), "cull"),
        (lambda m, c: sr.render(m, c, (8, 8), background=(1, 2)), "background"),
        (lambda m, c: sr.render(m, c, (8, 8), model=np.eye(3)), "model"),
        (lambda m, c: sr.render(m, c, (8, 8), backend="vulkan"), "backend"),
        (lambda m, c: sr.render("mesh.obj", c, (8, 8)), "mesh"),
        (lambda m, c: sr.render(m, None, (8, 8)), "camera"),
    ],
)
def test_bad_render_parameters_raise_parameter_errors(call, parameter):
    with pytest.raises(sr.ParameterError) as error:
        call(sr.primitives.cube(), CAMERA)
    assert error.value.parameter == parameter


@pytest.mark.parametrize(
    "positions, faces, message",
    [
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], np.zeros((0, 3), int), "no faces"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, 1, 3]], "must lie in"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, -1, 2]], "must lie in"),
        ([(0, 0), (1, 0), (0, 1)], [[0, 1, 2]], "shape"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, 1]], "shape"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, 1, 1.5]], "integer"),
    ],
)
def test_bad_meshes_raise_mesh_errors(positions, faces, message):
    with pytest.raises(sr.MeshError, match=message):
        sr.Mesh(positions, faces)


def test_bad_mesh_files(tmp_path):
    with pytest.raises(sr.MeshError, match="no such mesh file"):
        sr.load_mesh(tmp_path / "missing.obj")
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 zero 0\nf 1 2 3\n")
    with pytest.raises(sr.MeshError, match=r"bad.obj:2: malformed 'v'"):
        sr.load_mesh(bad)
    out_of_range = tmp_path / "range.obj"
    out_of_range.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")
    with pytest.raises(sr.MeshError, match=r"range.obj:4: index 4 out of range"):
        sr.load_mesh(out_of_range)
    no_faces = tmp_path / "points.obj"
    no_faces.write_text("v 0 0 0\n")
    with pytest.raises(sr.MeshError, match="no faces"):
        sr.load_mesh(no_faces)
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(b"\x00\x01 not a ply file")
    with pytest.raises(sr.MeshError, match="garbage.ply"):
        sr.load_mesh(garbage)


def test_obj_polygons_are_fan_triangulated_in_file_order_with_normals(tmp_path):
    path = tmp_path / "poly.obj"
    path.write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nvn 0 0 1\nvn 0 0 -1\n"
        "f 1//1 2//1 3//1 4//1\nf 2//2 5//2 3//2\nf 1 2 3 4 5\n"
    )
    with pytest.warns(sr.SoftrasterWarning, match=r"poly\.obj: the file's normals are not used: 1 of 3 faces name none "
                                                  r"\(first at line 10\)"):
        mesh = sr.load_mesh(path)
    # last face has no normals, so the file's normals cannot be used: positions stay as in the file
    assert mesh.faces.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 2], [0, 1, 2], [0, 2, 3], [0, 3, 4]]
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nvn 0 0 1\nvn 0 0 -1\n"
                    "f 1//1 2//1 3//1 4//1\nf 2//2 5//2 3//2\n")
    mesh = sr.load_mesh(path)
    assert mesh.face_count == 3
    # vertices 2 and 3 are used with two different normals: split into 7 (vertex, normal) pairs
    assert mesh.vertex_count == 7
    normals = mesh.normals[mesh.faces]
    np.testing.assert_array_equal(normals[:2, :, 2], 1.0)
    np.testing.assert_array_equal(normals[2, :, 2], -1.0)


def test_trimesh_formats_load(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    box.export(tmp_path / "box.stl")
    mesh = sr.load_mesh(tmp_path / "box.stl")
    assert mesh.face_count == 12
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)


def test_area_weighted_normals():
    # two triangles sharing vertex 0: one of area 2 facing +z, one of area 0.5 facing +x
    positions = [(0, 0, 0), (2, 0, 0), (0, 2, 0), (0, 0, 1), (0, 1, 0)]
    mesh = sr.Mesh(positions, [[0, 1, 2], [0, 4, 3]])
    expected = np.array([0.5, 0.0, 2.0]) / np.linalg.norm([0.5, 0.0, 2.0])
    np.testing.assert_allclose(mesh.normals[0], expected)


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat", "normals", "linear_depth"])
def test_render_is_deterministic_and_independent_of_block_sizes(monkeypatch, shading):
    from softraster import fragments as fragments_module

    mesh = sr.primitives.torus()
    first = sr.render(mesh, CAMERA, (96, 80), shading)
    second = sr.render(mesh, CAMERA, (96, 80), shading)
    monkeypatch.setattr(rasterize_module, "BLOCK_SAMPLES", 257)
    monkeypatch.setattr(rasterize_module, "TILE", 8)
    monkeypatch.setattr(rasterize_module, "EXACT_SIDE", 2)
    monkeypatch.setattr(rasterize_module, "JOIN_BELOW", 100)
    monkeypatch.setattr(fragments_module, "INTERPOLATION_BLOCK", 300)
    monkeypatch.setattr(fragments_module, "SHADING_BLOCK", 257)
    third = sr.render(mesh, CAMERA, (96, 80), shading)
    assert first.coverage.sum() > 3 * 300  # several interpolation and shading blocks
    for name, array in first.arrays().items():
        assert array.tobytes() == second.arrays()[name].tobytes() == third.arrays()[name].tobytes(), name


def test_clip_coordinates_are_float32_and_match_the_matrices():
    mesh = sr.primitives.cube()
    model = sr.model_matrix(translate=(0.1, 0.2, 0.3), rotate_deg=(10, 20, 30), scale=0.7)
    clip = sr.clip_coordinates(mesh, CAMERA, (64, 32), model=model)
    assert clip.dtype == np.float32 and clip.shape == (8, 4)
    P = sr.perspective(CAMERA.fov_y, 2.0, CAMERA.near, CAMERA.far)
    V = sr.look_at(CAMERA.eye, CAMERA.target, CAMERA.up)
    expected = (P @ V @ model @ np.c_[mesh.positions, np.ones(8)].T).T
    np.testing.assert_array_equal(clip, expected.astype(np.float32))


def test_save_png_is_gl_unorm_conversion(tmp_path):
    color = np.array([[[-0.5, 0.0, 0.5, 1.0], [1.0 / 510, 3.0 / 510, 2.0, np.nan]]], np.float32)
    with pytest.warns(sr.SoftrasterWarning, match=r"^color: 1 pixel\(s\) with NaN written as 0 \(black\)"):
        sr.save_png(color, tmp_path / "x.png")
    image = sr.read_png(tmp_path / "x.png")
    assert image.tolist() == [[[0, 0, 128, 255], [0, 2, 255, 0]]]


def test_every_subcommand_has_help(capsys):
    parser = build_parser()
    for name in COMMANDS:
        with pytest.raises(SystemExit) as exit_info:
            parser.parse_args([name, "--help"])
        assert exit_info.value.code == 0
        assert "usage: softraster " + name in capsys.readouterr().out


def test_render_command_writes_png_and_arrays(tmp_path):
    png, npz = tmp_path / "out.png", tmp_path / "out.npz"
    status = main(["render", "icosphere:subdivisions=2", "--size", "40x30", "--shading", "depth", "-o", str(png),
                   "--save-arrays", str(npz), "--eye", "0", "0", "4"])
    assert status == 0
    arrays = np.load(npz)
    assert sorted(arrays.files) == ["bary", "color", "depth", "triangle_id"]
    assert arrays["color"].shape == (30, 40, 4)
    expected = sr.render(sr.primitives.icosphere(2), sr.Camera(eye=(0, 0, 4)), (40, 30), "depth")
    np.testing.assert_array_equal(arrays["depth"], expected.depth)
    np.testing.assert_array_equal(sr.read_png(png), sr.to_unorm8(expected.color))


def test_render_command_reports_bad_input_in_one_line(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "softraster", "render", "torus", "--near", "0", "-o", str(tmp_path / "x.png")],
        capture_output=True, text=True,
    )
    assert result.returncode == 2
    assert result.stderr.strip() == "softraster render: error: --near: expected a positive distance (near > 0), got 0.0"
    assert not (tmp_path / "x.png").exists()


def test_fma32_is_one_correct_rounding():
    from fractions import Fraction

    from softraster.conventions import fma32

    # a case where adding in float64 then rounding to float32 rounds twice
    assert fma32(np.float32(16519105 * 2.0**-55), np.float32(65), np.float32(0.75)) == np.float32(0.75000006)
    rng = np.random.default_rng(7)
    a = (rng.standard_normal(3000) * 10.0 ** rng.integers(-9, 3, 3000)).astype(np.float32)
    b = rng.integers(0, 4096, 3000).astype(np.float32)
    c = rng.random(3000).astype(np.float32)
    result = fma32(a, b, c)
    for x, y, z, r in zip(a, b, c, result):  # exact rationals; ties to even
        exact = Fraction(float(x)) * Fraction(float(y)) + Fraction(float(z))
        error = abs(Fraction(float(r)) - exact)
        for neighbour in (np.nextafter(r, np.float32(-np.inf)), np.nextafter(r, np.float32(np.inf))):
            other = abs(Fraction(float(neighbour)) - exact)
            assert error < other or (error == other and int(r.view(np.int32)) % 2 == 0)


def test_depth_keys_order_negative_zero_and_nan_as_gl_less():
    from softraster.depth_buffer import depth_keys

    keys = depth_keys(np.array([0.0, -0.0, np.nan, 0.5, 1.0], np.float32), np.array([3, 1, 0, 2, 4]))
    assert keys[1] < keys[0]  # -0.0 == +0.0: the earlier face (1) wins
    assert keys[2] > keys[4] and keys[2] > keys[3]  # NaN loses against everything
    assert keys[0] < keys[3] < keys[4]


def test_the_two_forms_of_the_y_flip_agree():
    from softraster.conventions import window_pixels_to_image, window_rows_to_image

    width, height = 7, 5
    window = np.arange(width * height).reshape(height, width)  # value = window index j * W + i
    image = window_rows_to_image(window)
    pixel = np.arange(width * height)
    np.testing.assert_array_equal(image.reshape(-1)[window_pixels_to_image(pixel, (width, height))], pixel)
    assert image[0, 0] == (height - 1) * width  # the top-left pixel is the window's top row


def test_ply_file_normals_are_kept(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    inward = -np.asarray(box.vertex_normals)
    trimesh.Trimesh(box.vertices, box.faces, vertex_normals=inward, process=False).export(
        tmp_path / "box.ply", vertex_normal=True
    )
    mesh = sr.load_mesh(tmp_path / "box.ply")
    np.testing.assert_allclose(mesh.positions, box.vertices, atol=1e-6)
    np.testing.assert_allclose(mesh.normals, inward, atol=1e-6)  # the file's, not recomputed (outward)


def test_the_shadings_with_a_geometry_stage_are_the_gl_programs_with_a_geometry_shader():
    # the viewport rounding follows the GL program (see docs/conventions.md): the two lists must agree
    from softraster.gl.programs import PROGRAMS
    from softraster.shading import uses_geometry_stage

    assert set(PROGRAMS) == set(sr.shading_names())
    for shading, (_, geometry, _) in PROGRAMS.items():
        assert uses_geometry_stage(shading) == (geometry is not None), shading


def test_render_command_refuses_bad_outputs_before_writing_any(tmp_path, capsys):
    png = tmp_path / "half.png"
    status = main(["render", "torus", "--size", "16x16", "-o", str(png), "--save-arrays", str(tmp_path / "no" / "x.npz")])
    assert status == 2 and "does not exist" in capsys.readouterr().err
    assert not png.exists()
    status = main(["render", "torus", "--size", "16x16", "-o", str(tmp_path)])
    assert status == 2 and "is a folder" in capsys.readouterr().err
    with pytest.raises(sr.OutputError, match="is a folder"):
        sr.save_png(np.zeros((2, 2, 4), np.float32), tmp_path)


@pytest.mark.parametrize("width", [1, 3, 5])
def test_a_shader_returning_the_wrong_shape_is_a_parameter_error(monkeypatch, width):
    from softraster import shading

    monkeypatch.setitem(shading._SHADERS, "wrong_width", lambda fragments, context: np.ones((fragments.count, width)))
    with pytest.raises(sr.ParameterError, match=r"shading 'wrong_width': expected a shader returning \(\d+, 4\) RGBA colours"):
        sr.render(sr.primitives.icosphere(1), CAMERA, (16, 16), "wrong_width")


def test_barycentrics_have_no_negative_zeros_with_or_without_clipped_faces():
    """The perspective-correct barycentrics of pixel centres exactly on an edge can come out as
    -0.0; softraster hands on +0.0 there, the same whether or not another face in the frame was
    clipped (the pieces' barycentrics are mapped to their face, the others are not touched)."""
    mesh = sr.primitives.icosphere(4)
    for camera in (sr.Camera(eye=(0, 0, 1.2), near=0.5), sr.Camera(eye=(0, 0, 3.0))):  # clipped, not clipped
        fragments, _ = sr.rasterize_clip(sr.clip_coordinates(mesh, camera, (257, 131)), mesh.faces, (257, 131))
        zero = fragments.bary == 0
        assert zero.any() and not np.signbit(fragments.bary[zero]).any()
        np.testing.assert_allclose(fragments.bary.sum(axis=1), 1.0, rtol=1e-12)
