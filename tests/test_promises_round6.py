"""Promises of docstrings and docs that no other test held: found by a sixth round of planted
bugs (docs/testing.md), one test per surviving bug. Each compares with an independent truth: the
docstring's closed form written out again, exact arithmetic, a count by hand, the documented
message, or a brute-force computation; none with softraster's own earlier output."""

from __future__ import annotations

import math

import numpy as np
import pytest

import softraster as sr
from softraster import depth as D
from softraster.errors import ParameterError


# --------------------------------------------------------------------------- depth mappings


@pytest.mark.parametrize("function", [
    lambda v: D.window_depth(v, 1.0, 10.0),
    lambda v: D.linearize(v, 1.0, 10.0),
    lambda v: D.reversed_window_depth(v, 1.0, 10.0),
])
@pytest.mark.parametrize("value", [True, np.array([True, False])])
def test_the_depth_mappings_refuse_booleans_as_numbers(function, value):
    """depth_array: "real numbers" -- a bool (numpy's kind 'b') is not one (it would be read as 1.0)."""
    with pytest.raises(ParameterError, match="expected real numbers"):
        function(value)


@pytest.mark.parametrize("function", [D.window_depth, D.window_depth_derivative, D.reversed_window_depth])
def test_a_distance_of_zero_is_refused_not_divided_by(function):
    """Distances are positive (d = -z_eye > 0): d = 0 is named, not turned into -inf with a warning."""
    with pytest.raises(ParameterError, match=r"^distance: expected positive distances"):
        function(np.array([1.0, 0.0]), 1.0, 10.0)


def test_the_infinite_projection_still_validates_far():
    """to_depth / to_distance: "far is ignored by 'infinite' but still validated"."""
    assert D.to_depth(2.0, 1.0, 5.0, "infinite") == pytest.approx(1.0 - 1.0 / 2.0)  # far ignored: 1 - n / d
    for call in (D.to_depth, D.to_distance, D.depth_derivative, D.distance_derivative):
        with pytest.raises(ParameterError, match=r"^far: expected a distance greater than near"):
            call(0.5, 1.0, 0.5, "infinite")


def test_validate_planes_takes_near_zero_for_orthographic_only():
    """validate_planes: "0 < near < far (0 <= near for 'orthographic')"."""
    assert D.validate_planes(0.0, 10.0, "orthographic") == (0.0, 10.0)
    for projection in ("perspective", "infinite"):
        with pytest.raises(ParameterError, match=r"^near: expected a positive distance"):
            D.validate_planes(0.0, 10.0, projection)


def test_limit_distance_takes_at_least_two_grid_points():
    """limit_distance: samples "a whole number of grid points from 2 to 1,048,576"."""
    assert D.limit_distance(1e-3, 1.5, 20.0, "unorm16", samples=2) > 0
    with pytest.raises(ParameterError, match=r"^samples: expected a whole number of grid points from 2"):
        D.limit_distance(1e-3, 1.5, 20.0, "unorm16", samples=1)


def test_precision_summary_counts_every_code_of_a_unorm_format():
    """codes_total = 2^b: the codes 0 .. 2^b - 1 (docs/depth.md: 16,777,216 codes of unorm24)."""
    formats = D.precision_summary(1.5, 20.0)["formats"]
    assert {fmt: formats[fmt]["codes_total"] for fmt in ("unorm8", "unorm16", "unorm24")} == {
        "unorm8": 256, "unorm16": 65536, "unorm24": 16777216}


def test_the_printed_matrix_divides_by_u_x():
    """report_printed_matrix: the second row has ``aspect tan(fov/2) / u_x`` in the x column."""
    printed = D.report_printed_matrix(60.0, 2.0, 1.5, 20.0, u_x=4.0)
    assert printed[1, 0] == pytest.approx(2.0 * math.tan(math.radians(30.0)) / 4.0, rel=1e-15)
    assert printed[1, 1] == pytest.approx(1.0 / math.tan(math.radians(30.0)), rel=1e-15)


def test_the_camera_defaults_are_the_reports_viewer():
    """Camera: "as the report's viewer had" -- the README writes it out: eye (0, 0, 5), target 0,
    up +y, fov_y 45, near 1.5, far 20 (docs/depth.md: the report's planes, near 1.5, far 20)."""
    assert sr.Camera() == sr.Camera(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), fov_y=45.0, near=1.5, far=20.0)
    assert (sr.Camera().near, sr.Camera().far, sr.Camera().fov_y) == (1.5, 20.0, 45.0)


# --------------------------------------------------------------------------- scenes


def test_a_scene_of_objects_refuses_a_change_of_the_one_mesh_cull():
    """Scene.replace: a scene of objects has no one-mesh field to change (ONE_MESH_FIELDS: mesh,
    mesh_spec, mesh_path, model_params, material, cull): each sr.Object has its own cull."""
    scene = sr.Scene(mesh=sr.primitives.cube(), objects=[sr.Object(sr.primitives.cube())])
    for field, value in (("cull", "back"), ("material", sr.Material(diffuse=0.2))):
        with pytest.raises(ParameterError, match=rf"^Scene\.replace\({field}=\.\.\.\): expected no change of the one-mesh"):
            scene.replace(**{field: value})
    assert scene.replace(cull=scene.cull).cull == scene.cull  # the same value is no change


def test_a_sweep_cannot_vary_the_object_tables():
    """_check_parameter: the [[object]] tables are a list, which no dotted key names a value in."""
    from softraster.errors import SceneError
    from softraster.scene import validate_figure

    for parameter in ("object.cull", "object.mesh"):
        with pytest.raises(SceneError, match=r"the \[\[object\]\] tables are a list, which a sweep cannot vary"):
            validate_figure({"sweep": {"parameter": parameter, "values": ["back"]}}, "f.toml")
    assert validate_figure({"sweep": {"parameter": "cull", "values": ["back"]}}, "f.toml")["sweep"]["parameter"] == "cull"


@pytest.mark.parametrize("text", ["[camera]\neye = [0, true, 5]\n", "size = [true, 64]\n",
                                  "[[light]]\nposition = [1, 2, false]\n", "background = [0, 0, true]\n"])
def test_a_scene_files_list_of_numbers_refuses_booleans(text):
    """_numbers: a TOML true is no number (float(True) would be 1.0)."""
    from softraster.errors import SceneError
    from softraster.scene import scene_from_dict, parse_scene_text

    data = parse_scene_text((text + '\n[mesh]\nbuiltin = "cube"\n').encode())
    with pytest.raises(SceneError, match=r"must be a list of \d numbers, got \["):
        scene_from_dict(data, "s.toml")


def test_a_scene_file_without_a_name_is_named_after_its_stem(tmp_path):
    """load_scene: the scene's name is the file's name without its extension (golden outputs are named by it)."""
    path = tmp_path / "my.scene.toml"
    path.write_text('[mesh]\nbuiltin = "cube"\n')
    assert sr.load_scene(path).name == "my.scene"
    path.write_text('name = "given"\n[mesh]\nbuiltin = "cube"\n')
    assert sr.load_scene(path).name == "given"


def test_parameters_name_the_optional_settings_only_when_they_are_not_their_defaults():
    """Scene._extra_parameters: precision, depth_format, depth_mode appear only when they differ from
    OPTIONAL_PARAMETERS (the manifests of golden sets made before them stay valid)."""
    plain = sr.Scene(mesh=sr.primitives.cube()).parameters()
    assert not {"precision", "depth_format", "depth_mode"} & set(plain)
    changed = sr.Scene(mesh=sr.primitives.cube(), depth_format="unorm24").parameters()
    assert changed["depth_format"] == "unorm24" and not {"precision", "depth_mode"} & set(changed)


def test_an_object_table_is_named_by_its_number_from_one(tmp_path):
    """_scene_objects: a bad [[object]] table is named ``[[object]] #k``, k counted from 1 in file order."""
    from softraster.errors import SceneError

    path = tmp_path / "objects.toml"
    path.write_text('[[object]]\n[object.mesh]\nbuiltin = "cube"\n\n[[object]]\ncull = "sideways"\n'
                    '[object.mesh]\nbuiltin = "cube"\n')
    with pytest.raises(SceneError, match=r"\[\[object\]\] #2: 'cull' must be one of"):
        sr.load_scene(path)


def test_a_panel_replaces_the_mesh_and_light_tables_whole():
    """merge_scene_data: tables merge key by key, except mesh and light, which are replaced whole."""
    from softraster.scene import merge_scene_data

    base = {"mesh": {"file": "a.obj", "normalize": True}, "light": {"position": [1, 2, 3], "color": [0.5, 0.5, 0.5]},
            "camera": {"fov_y": 30, "near": 2}}
    merged = merge_scene_data(base, {"mesh": {"builtin": "cube"}, "light": {"position": [4, 5, 6]},
                                     "camera": {"fov_y": 60}})
    assert merged["mesh"] == {"builtin": "cube"} and merged["light"] == {"position": [4, 5, 6]}
    assert merged["camera"] == {"fov_y": 60, "near": 2}
    assert base["light"] == {"position": [1, 2, 3], "color": [0.5, 0.5, 0.5]}  # base not changed


# --------------------------------------------------------------------------- compare


def test_the_heat_map_ramp_passes_red_and_yellow_on_its_way_to_white():
    """heat_map: black (no difference) through red and yellow to white at the scale: thirds of
    the scale are pure red and pure yellow, half of it is between them (orange)."""
    from softraster.compare import heat_map

    image, scale = heat_map(np.array([[0.0, 1.0, 1.5, 2.0, 3.0]]), scale=3.0)
    assert scale == 3.0
    assert image[0].tolist() == [[0, 0, 0], [255, 0, 0], [255, 128, 0], [255, 255, 0], [255, 255, 255]]


def _framebuffer(ids, objects, color):
    from softraster.framebuffer import Framebuffer

    ids = np.asarray(ids, np.int64)
    return Framebuffer(color=np.asarray(color, np.float32), depth=np.full(ids.shape, 0.5, np.float32),
                       triangle_id=ids, bary=np.zeros(ids.shape + (3,), np.float32),
                       object_id=np.asarray(objects, np.int64))


def test_a_face_of_another_object_is_not_the_same_triangle():
    """Same-triangle pixels show the same face of the same object: face 0 of object 0 and face 0 of
    object 1 are different faces (hand count: 1 pixel of each kind)."""
    gray, white = [0.5, 0.5, 0.5, 1.0], [1.0, 1.0, 1.0, 1.0]
    reference = _framebuffer([[0, 0]], [[0, 0]], [[gray, gray]])
    candidate = _framebuffer([[0, 0]], [[0, 1]], [[gray, white]])
    metrics = sr.compare.compare_framebuffers(reference, candidate)
    assert (metrics["same_triangle"], metrics["object_id_mismatches"], metrics["triangle_id_mismatches"]) == (1, 1, 1)
    assert metrics["color_max_abs"] == 0.0  # the white pixel shows another face: not compared


def test_a_half_level_tie_needs_every_differing_channel_on_a_half_level():
    """unorm8_half_level_ties: a pixel whose 8-bit channels differ only where the reference is a
    rounding tie. Red 1e-5 level below 100.5 levels (a tie) and green 51 levels (not one), both
    one level off in the candidate: no tie; with only red off: a tie (levels by hand)."""
    below, above = (100.5 - 1e-5) / 255.0, (100.5 + 1e-5) / 255.0
    ids, objects = [[0]], [[0]]
    reference = _framebuffer(ids, objects, [[[below, 51 / 255.0, 0.0, 1.0]]])
    both_off = _framebuffer(ids, objects, [[[above, 52 / 255.0, 0.0, 1.0]]])
    metrics = sr.compare.compare_framebuffers(reference, both_off)
    assert metrics["unorm8_max_level_diff"] == 1 and metrics["unorm8_half_level_ties"] == 0
    only_red = _framebuffer(ids, objects, [[[above, 51 / 255.0, 0.0, 1.0]]])
    assert sr.compare.compare_framebuffers(reference, only_red)["unorm8_half_level_ties"] == 1


def test_a_metric_is_shown_with_at_least_one_digit():
    """compare.number: digits "a whole number >= 1 (significant digits)"."""
    from softraster.compare import number

    assert number(0.123456, 1) == "0.1"
    with pytest.raises(ParameterError, match=r"^digits: expected a whole number >= 1"):
        number(0.5, 0)


def test_full_mode_lowers_the_eight_bit_floors_by_the_share_of_pixels_that_may_fight():
    """scene_allowances: in "full" mode the 8-bit floors drop by the share of predicted z-fighting.
    Two copies of one plane filling the frame are coplanar (separation 0) at every pixel: share 1,
    and the floor 0.999 - 1 is kept at 0 (it was -0.001, which the check then refused as a bound)."""
    from softraster.compare import scene_allowances

    plane = sr.primitives.plane(20.0, 20.0)
    scene = sr.Scene(mesh=plane, objects=[sr.Object(plane), sr.Object(plane)], size=(8, 6),
                     camera=sr.Camera(eye=(0, 0, 3)))
    floors = {"unorm8_identical_fraction_min": 0.999, "color_max_abs": 2e-4}
    assert scene_allowances(floors, scene, "full") == {"unorm8_identical_fraction_min": 0.0,
                                                       "color_max_abs": 2e-4}
    assert scene_allowances(floors, scene, "shared") == floors


def test_a_bound_typed_with_a_decimal_point_stays_a_float():
    """parse_tolerances: a bound is a whole number only for a count or when typed without '.' or 'e'
    (so ``color_max_abs=1.0`` is reported as 1.0, the float that was typed)."""
    from softraster.compare import parse_tolerances

    bounds = parse_tolerances(["exact", "color_max_abs=1.0", "depth_max_abs=2", "coverage_mismatches=3.0",
                               "bary_max_abs=1e0"])
    assert type(bounds["color_max_abs"]) is float and bounds["color_max_abs"] == 1.0
    assert type(bounds["bary_max_abs"]) is float
    assert type(bounds["depth_max_abs"]) is int and type(bounds["coverage_mismatches"]) is int


def test_a_bound_dropped_as_none_in_any_case_is_not_named():
    """named_bounds: ``KEY=none`` (parse_tolerances reads none in any case) sets no bound by name."""
    from softraster.compare import named_bounds, parse_tolerances

    specs = ["exact,ssim_min=NONE", "depth_max_abs=None", "color_max_abs=1e-3"]
    assert named_bounds(specs) == ["color_max_abs"]
    assert "depth_max_abs" not in parse_tolerances(specs)


# --------------------------------------------------------------------------- images


def test_a_gray_image_is_written_as_rgb():
    """image_bytes: an (H, W) gray image is written with its value in R, G and B (and no alpha):
    decoded by Pillow, not by softraster."""
    import io

    from PIL import Image

    from softraster.image_io import png_bytes

    gray = np.array([[0.0, 0.5], [1.0, 0.25]])
    with Image.open(io.BytesIO(png_bytes(gray))) as image:
        assert image.mode == "RGB"
        pixels = np.asarray(image)
    levels = np.array([[0, 128], [255, 64]])  # rint(v * 255) of float32 v, by hand
    assert pixels.tolist() == np.repeat(levels[..., None], 3, axis=2).tolist()


def test_image_extensions_are_read_in_any_case():
    """image_format / check_png_path: the extension names the format whatever its case (Pillow's
    table is lower case): .PNG is PNG, .JPG is JPEG, which save_png refuses to write PNG under."""
    from softraster.errors import OutputError
    from softraster.image_io import check_png_path, image_format

    assert image_format("a.PNG") == "PNG" and image_format("b.JpG") == "JPEG"
    assert check_png_path("c.PNG") == "c.PNG"
    with pytest.raises(OutputError, match=r"d\.JPG: the extension names JPEG, but save_png writes PNG"):
        check_png_path("d.JPG")


def test_pcx_images_may_be_higher_than_wide():
    """IMAGE_SIDE_LIMITS: PCX holds at most 65534 pixels across but 65536 down (Pillow's writer
    reads the image back at that size here); a wider one is refused before Pillow."""
    import io

    from PIL import Image

    from softraster.errors import OutputError
    from softraster.image_io import image_bytes

    tall = image_bytes(np.zeros((65535, 1, 3), np.uint8), "PCX")
    with Image.open(io.BytesIO(tall)) as image:
        assert image.size == (1, 65535)
    with pytest.raises(OutputError, match="PCX images are at most 65534 pixels wide and 65536 high"):
        image_bytes(np.zeros((1, 65535, 3), np.uint8), "PCX")


# --------------------------------------------------------------------------- mesh files


def _mesh_file(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content.encode())
    return str(path)


def test_an_obj_record_continued_with_a_backslash_is_numbered_by_its_first_line(tmp_path):
    """_obj_records: a line ending in a backslash joins the next, the record numbered as its first line."""
    path = _mesh_file(tmp_path, "c.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 \\\n  9\n")
    with pytest.raises(sr.MeshError, match=r"c\.obj:4: index 9 out of range for the positions"):
        sr.load_mesh(path)
    good = sr.load_mesh(_mesh_file(tmp_path, "d.obj", "v 0 0 0\nv 1 0 \\\n 0\nv 0 1 0\nf 1 \\\n 2 3\n"))
    assert good.positions.tolist() == [[0, 0, 0], [1, 0, 0], [0, 1, 0]] and good.faces.tolist() == [[0, 1, 2]]


def test_an_off_face_may_end_with_a_colour_index(tmp_path):
    """_read_off: a face is n, n indices, then an optional colour of 1, 3 or 4 values."""
    for colour in ("7", "0.5 0.5 0.5", "1 0 0 1"):
        mesh = sr.load_mesh(_mesh_file(tmp_path, "f.off", f"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 {colour}\n"))
        assert mesh.faces.tolist() == [[0, 1, 2]]
    with pytest.raises(sr.MeshError, match="5 values after the corner count 3"):
        sr.load_mesh(_mesh_file(tmp_path, "g.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 1 1\n"))


def test_an_ascii_stl_facet_of_four_vertices_is_refused(tmp_path):
    """_read_ascii_stl: STL facets are triangles; a loop of four vertices is named with its line."""
    text = ("solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\n"
            "endloop\nendfacet\nendsolid q\n")
    with pytest.raises(sr.MeshError, match=r"q\.stl:8: a facet of 4 vertices; expected 3"):
        sr.load_mesh(_mesh_file(tmp_path, "q.stl", text))


PLY_TRIANGLE = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"


def test_a_ply_header_of_version_1_is_read(tmp_path):
    """_ply_header: the one version of PLY, written 1.0 or 1."""
    text = ("ply\nformat ascii 1\n" + PLY_TRIANGLE + "element face 1\nproperty list uchar int vertex_indices\n"
            "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    assert sr.load_mesh(_mesh_file(tmp_path, "v.ply", text)).faces.tolist() == [[0, 1, 2]]
    with pytest.raises(sr.MeshError, match=r"PLY version '1\.1'; expected 1\.0"):
        sr.load_mesh(_mesh_file(tmp_path, "w.ply", text.replace("ascii 1\n", "ascii 1.1\n")))


def test_a_ply_list_with_a_float_length_is_refused(tmp_path):
    """_ply_header: a list's length type is an integer type ('property list COUNT_TYPE TYPE NAME')."""
    text = ("ply\nformat ascii 1.0\n" + PLY_TRIANGLE + "element face 1\nproperty list float int vertex_indices\n"
            "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    with pytest.raises(sr.MeshError, match=r"f\.ply:8: unexpected PLY header line 'property list float int vertex_indices'"):
        sr.load_mesh(_mesh_file(tmp_path, "f.ply", text))


def test_an_ascii_ply_integer_coordinate_must_fit_its_type(tmp_path):
    """_ply_ascii_columns: an integer property holds a whole number that fits its declared type (uchar: 0..255)."""
    head = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty uchar x\nproperty uchar y\nproperty uchar z\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n")
    assert sr.load_mesh(_mesh_file(tmp_path, "a.ply", head + "0 0 0\n255 0 0\n0 1 0\n3 0 1 2\n")).positions[1, 0] == 255
    with pytest.raises(sr.MeshError, match=r"b\.ply:11: vertex 2: property 'x' is '256'; expected a whole number that fits"):
        sr.load_mesh(_mesh_file(tmp_path, "b.ply", head + "0 0 0\n256 0 0\n0 1 0\n3 0 1 2\n"))


def test_a_ply_index_out_of_range_names_its_own_face(tmp_path):
    """_read_ply: the face holding the first bad index is named (here its first corner, in face 2)."""
    text = ("ply\nformat ascii 1.0\n" + PLY_TRIANGLE + "element face 2\nproperty list uchar int vertex_indices\n"
            "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 7 1 2\n")
    with pytest.raises(sr.MeshError, match=r"i\.ply:14: face 2 of 2: vertex index 7 out of range"):
        sr.load_mesh(_mesh_file(tmp_path, "i.ply", text))


# --------------------------------------------------------------------------- z-fighting


def test_a_depth_equal_to_the_clear_value_never_wins_for_certain():
    """certain_winner: an object wins certainly only when its largest order is below the clear
    value (GL_LESS against the cleared buffer); at the clear value itself the buffer keeps the pixel."""
    from softraster.zfight import certain_winner

    low = np.array([[[1.0, 0.5, 0.25]]])
    high = np.array([[[1.0, 0.5, 1.0]]])
    assert certain_winner(low, high, 1.0).tolist() == [[-1, 0, -2]]  # -2: UNDECIDED (0.25 .. 1.0 straddles it)


def test_beyond_is_a_resolution_larger_than_the_separation():
    """Prediction.beyond: ratio > 1 (a ratio of exactly 1 still tells the two surfaces apart)."""
    import dataclasses

    from softraster.zfight import Prediction

    fields = {field.name: None for field in dataclasses.fields(Prediction)}
    prediction = Prediction(**{**fields, "ratio": np.array([[0.5, 1.0, np.nextafter(1.0, 2.0), np.nan]])})
    assert prediction.beyond().tolist() == [[False, False, True, False]]


def test_axis_distances_reach_coordinate_max_inclusive():
    """_axis_distances: eye depths in (0, COORDINATE_MAX] (1e18 itself is a camera's far at most)."""
    from softraster import zfight
    from softraster.conventions import COORDINATE_MAX

    assert zfight.may_fight_at(COORDINATE_MAX, 0.0, 1.0, COORDINATE_MAX, "float32").shape == (1,)
    with pytest.raises(ParameterError, match="^distance: expected distances of at most 1e"):
        zfight.may_fight_at(np.nextafter(COORDINATE_MAX, np.inf), 0.0, 1.0, COORDINATE_MAX, "float32")


# --------------------------------------------------------------------------- explain


def test_the_line_of_sight_meets_a_triangle_in_front_of_the_eye_on_its_edges_too():
    """sight_line_hits: hit where every b_k >= 0 (a corner or an edge counts) and w > 0 (the eye's
    plane, w = 0, is not in front of it); barycentrics solved by hand."""
    from softraster.explain import sight_line_hits

    corners = np.array([
        [[1.0, 0, 0, 1], [-1, 1, 0, 1], [-1, -1, 0, 1]],    # the centre at b = (0.5, 0.25, 0.25), w = 1
        [[1.0, 0, 0, 0], [-1, 1, 0, 0], [-1, -1, 0, 0]],    # the same at w = 0: on the eye's plane
        [[0.0, 0, 0, 1], [1, 0, 0, 1], [0, 1, 0, 1]],       # the centre is corner 0: b = (1, 0, 0)
        [[0.0, -1, 0, 1], [1, 1, 0, 1], [-1, 1, 0, 1]],     # inside: b = (0.5, 0.25, 0.25)
        [[1.0, 0, 0, 1], [1, 1, 0, 1], [0, 1, 0, 1]],       # outside: b = (1, -1, 1)
    ])
    b, hit = sight_line_hits(corners, 0.0, 0.0)
    np.testing.assert_allclose(b[0], [0.5, 0.25, 0.25], atol=1e-15)
    np.testing.assert_allclose(b[2], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(b[3], [0.5, 0.25, 0.25], atol=1e-15)
    assert hit.tolist() == [True, False, True, True, False]


def test_the_float32_bits_are_eight_hex_digits():
    """explain: float32 bit patterns as 0x and eight hex digits (struct's packing, by hand)."""
    import struct

    from softraster.explain import _bits32

    for value in (0.0, 1e-45, 2.0 ** -126, 0.5, 1.0):
        expected = "0x" + struct.pack(">f", value).hex()
        assert _bits32(np.float32(value)) == expected and len(expected) == 10


def test_explain_numbers_are_json_ready_without_infinities():
    """_floats: JSON-ready numbers, NaN and infinities as None (to_json refuses NaN and inf)."""
    from softraster.explain import _floats

    assert _floats(np.array([1.5, np.inf, -np.inf, np.nan])) == [1.5, None, None, None]
    assert _floats(np.float32(np.inf)) is None and _floats(np.float64(2.0)) == 2.0


def test_explain_says_the_depth_test_failed_before_it_says_culled():
    """A pixel whose front face failed the depth test (near 1e-8, far 100: the cube's depth rounds
    to 1.0, GL_LESS fails against the cleared 1.0) and whose back face was culled: the reason is
    the depth test, as the render's warning says (tests/test_hardening.py)."""
    camera = sr.Camera(near=1e-8, far=100.0)
    report = sr.explain_pixel(sr.primitives.cube(), (24, 24), camera=camera, size=(48, 48), cull="back")
    assert any(c["culled"] for c in report["candidates"]) and report["depth_test"]
    assert report["reason"] == "every fragment failed the depth test"


# --------------------------------------------------------------------------- figures


def test_a_figure_without_columns_takes_the_fewest_rows_of_at_most_five_evenly():
    """_default_columns: up to DEFAULT_MAX_COLUMNS (5) a row, in the fewest rows, the panels spread
    evenly over them (7 panels: 4 + 3, not 3 + 3 + 1); brute force over the grid shapes."""
    from softraster.figures import DEFAULT_MAX_COLUMNS, _default_columns

    assert DEFAULT_MAX_COLUMNS == 5
    for count in range(1, 40):
        rows = next(r for r in range(1, count + 1) if 5 * r >= count)
        columns = next(c for c in range(1, 6) if c * rows >= count)
        assert _default_columns(count) == columns, count
    assert _default_columns(7) == 4 and _default_columns(11) == 4


def test_captions_spell_booleans_as_toml_does():
    """format_value: true / false (the scene file's spelling), not Python's 1 / True."""
    from softraster.figures import format_value, sweep_label

    assert format_value(True) == "true" and format_value([False, 1.5]) == "(false, 1.5)"
    assert sweep_label("mesh.normalize", True, None) == "mesh.normalize = true"


def test_a_panels_mesh_table_is_one_override_in_its_caption():
    """panel_label: a panel's mesh table is replaced whole (REPLACED_TABLES), so its caption names
    it as one override, ``mesh = builtin = torus, ...``; other tables by their dotted keys."""
    from softraster.figures import panel_label

    assert panel_label({"mesh": {"builtin": "torus", "major": 2}, "camera": {"fov_y": 30}}) == \
        "mesh = builtin = torus, major = 2, camera.fov_y = 30"


# --------------------------------------------------------------------------- viewer


@pytest.mark.parametrize("pitch", [200.0, -200.0, 89.9, -89.9])
def test_orbit_stops_short_of_both_poles(pitch):
    """viewer.state.orbit: the elevation stays ORBIT_POLE_MARGIN degrees from either pole, so that
    up never becomes parallel to the view direction (elevation measured from the eye, by hand)."""
    from softraster.viewer.state import ORBIT_POLE_MARGIN, orbit

    moved = orbit(sr.Camera(eye=(0, 0, 5)), 0.0, pitch)
    offset = np.asarray(moved.eye) - np.asarray(moved.target)
    elevation = math.degrees(math.asin(offset[1] / np.linalg.norm(offset)))
    assert elevation == pytest.approx(math.copysign(90.0 - ORBIT_POLE_MARGIN, pitch), abs=1e-9)
    assert np.linalg.norm(offset) == pytest.approx(5.0, rel=1e-12)


def test_the_onset_is_looked_for_only_where_both_surfaces_lie_before_far():
    """onset_distance: the least d in [near, far - S] at which surfaces S apart may fight, inf if
    none. unorm16, near 0.1, far 100, S = 1.6: they may fight only past d = 98.4, where the
    farther surface lies beyond far, so inf (may_fight_at on a fine grid of [near, far - S] agrees)."""
    from softraster import zfight

    grid = np.geomspace(0.1, 100.0 - 1.6, 20001)
    assert not zfight.may_fight_at(grid, 1.6, 0.1, 100.0, "unorm16").any()
    assert zfight.onset_distance(1.6, 0.1, 100.0, "unorm16") == math.inf
    onset = zfight.onset_distance(1.4, 0.1, 100.0, "unorm16")
    assert onset <= 100.0 - 1.4 and zfight.may_fight_at(np.array([onset]), 1.4, 0.1, 100.0, "unorm16")[0]


def test_the_reduced_size_factor_is_a_whole_number_of_at_least_one():
    """reduced_size: factor "a whole number >= 1" (0 is named, not divided by)."""
    from softraster.viewer.state import reduced_size

    assert reduced_size((64, 48), 1) == (64, 48) and reduced_size((64, 48), 3) == (21, 16)
    for factor in (0, -2):
        with pytest.raises(ParameterError, match=r"^reduced size factor: expected a whole number >= 1"):
            reduced_size((64, 48), factor)


# --------------------------------------------------------------------------- setup, clipping, fragments


def test_corners_up_to_two_to_the_21_pixels_are_usable():
    """usable_corners: finite window x, y within 2^21 pixels (the far-corner drop), on either axis."""
    from softraster.triangle_setup import usable_corners

    limit = float(1 << 21)
    window = np.array([[0, 1.5e6, 0], [limit, -limit, 0], [-1.5e6, 3, 0], [np.nextafter(limit, np.inf, dtype=np.float32), 0, 0],
                       [0, -2.2e6, 0], [np.nan, 0, 0], [0, np.inf, 0]], np.float32)
    assert usable_corners(window).tolist() == [True, True, True, False, False, False, False]


@pytest.mark.parametrize("prev, cur, base_is_cur, t", [(1.0, -1.0, False, 0.5), (-1.0, 1.0, True, 0.5),
                                                        (3.0, -1.0, True, 0.25), (-1.0, 3.0, False, 0.25)])
def test_the_clipper_interpolates_from_the_inside_corner_on_a_tie(prev, cur, base_is_cur, t):
    """intersection: the base is the corner nearer the plane, the inside one on a tie (Mesa 22.3's
    draw_pipe_clip.c); t = dist_cur / (dist_cur - dist_prev) from cur, -dist_prev / (...) from prev."""
    from softraster.clipping import intersection

    got_base, got_t = intersection(np.array([prev], np.float32), np.array([cur], np.float32))
    assert got_base.tolist() == [base_is_cur] and got_t.tolist() == [t]


def test_the_pieces_of_a_clipped_face_are_drawn_in_fan_order():
    """clip_triangles: draw order = face order, fan order within a face. Faces alternate between one
    inside the volume and one the left, right and top planes cut into two fan triangles; each cut
    face keeps its fan triangles in order (their corner rows increase), whatever the number of
    faces (an unstable sort of the face numbers reorders the equal ones)."""
    from softraster.clipping import clip_triangles

    count = 200
    cut = [[-3.0, -0.5, 0, 1], [3.0, -0.5, 0, 1], [0.0, 3.0, 0, 1]]
    inside = [[-0.1, -0.1, 0, 1], [0.1, -0.1, 0, 1], [0.0, 0.1, 0, 1]]
    clip = np.array([cut, inside] * count, np.float32).reshape(-1, 4)
    faces = np.arange(6 * count).reshape(2 * count, 3)
    clipped = clip_triangles(clip, faces)
    assert np.all(np.diff(clipped.face) >= 0)
    rows = clipped.corners[:, 0]
    for face in range(0, 2 * count, 2):
        mine = rows[clipped.face == face]
        assert mine.size >= 2 and np.all(np.diff(mine) > 0), face
    assert rows[clipped.face == 1].tolist() == [3]  # the whole face keeps its own corners


def _fragments(count=5, with_fragcoord=True):
    from softraster.fragments import Fragments

    pixel = np.array([0, 3, 4, 9, 11][:count], np.int64)  # window indices of a 4 x 3 frame, row 0 at the bottom
    return Fragments((4, 3), pixel, np.arange(count), np.full((count, 3), 1 / 3), np.linspace(0, 1, count, dtype=np.float32),
                     np.ones(count, bool), np.arange(count, dtype=np.uint32),
                     np.linspace(-0.5, 1.5, count, dtype=np.float32) if with_fragcoord else None)


def test_a_subset_of_fragments_takes_every_field_alike():
    """Fragments.subset: every field taken alike, the optional depth_code and fragcoord_z too."""
    fragments = _fragments()
    part = fragments.subset(np.array([1, 3]))
    assert part.pixel.tolist() == [3, 9] and part.depth_code.tolist() == [1, 3]
    assert part.fragcoord_z.tolist() == fragments.fragcoord_z[[1, 3]].tolist() and part.frag_z.shape == (2,)


def test_chunks_of_fragments_scatter_to_their_own_pixels():
    """Fragments.chunks: each piece's image_pixel is its own fragments' (row flip by hand: window
    index j W + i goes to (H - 1 - j) W + i), also when the whole one was computed first."""
    fragments = _fragments()
    assert fragments.image_pixel.tolist() == [8, 11, 4, 1, 3]  # W = 4, H = 3
    pieces = list(fragments.chunks(2))
    assert [piece.image_pixel.tolist() for piece in pieces] == [[8, 11], [4, 1], [3]]
    image = np.full((3, 4), -1)
    for piece in pieces:
        piece.image(piece.face, -1, out=image)
    assert image.ravel().tolist() == [-1, 3, -1, 4, 2, -1, -1, -1, 0, -1, -1, 1]


# --------------------------------------------------------------------------- golden sets


def test_an_absent_optional_parameter_is_its_default_in_a_change_list():
    """parameter_changes: an absent optional parameter (OPTIONAL_PARAMETERS: precision float32, depth
    float32 standard) is its default on either side: no change, unless the value differs."""
    from softraster.golden_check import parameter_changes

    stored = {"size": [8, 8]}
    assert parameter_changes(stored, {"size": [8, 8], "precision": "float32", "depth_mode": "standard"}) == []
    assert parameter_changes({"size": [8, 8], "depth_format": "float32"}, stored) == []
    assert parameter_changes(stored, {"size": [8, 8], "precision": "float64"}) == ["precision: float32 -> float64"]


def test_a_changed_value_of_160_characters_is_shown_whole():
    """_shown: values up to CHANGE_VALUE_CHARS (160) characters whole, longer ones cut with their length."""
    from softraster.golden_check import CHANGE_VALUE_CHARS, parameter_changes

    assert CHANGE_VALUE_CHARS == 160
    whole, cut = "a" * 160, "b" * 161
    assert parameter_changes({"name": "x"}, {"name": whole}) == [f"name: x -> {whole}"]
    (line,) = parameter_changes({"name": "x"}, {"name": cut})
    assert line.endswith("(161 characters)") and cut not in line


def test_a_stored_png_whose_alpha_differs_from_the_arrays_is_not_the_same_golden(tmp_path):
    """png_disagreement: the PNG must be the arrays' colour in 8 bits, all four channels (Pillow
    writes the PNG here, by hand)."""
    from PIL import Image

    from softraster.framebuffer import Framebuffer
    from softraster.golden_check import png_disagreement

    color = np.zeros((2, 3, 4), np.float32)
    color[..., 3] = 1.0
    stored = Framebuffer(color=color, depth=np.ones((2, 3), np.float32), triangle_id=np.full((2, 3), -1),
                         bary=np.zeros((2, 3, 3), np.float32))
    pixels = np.zeros((2, 3, 4), np.uint8)
    pixels[..., 3] = 255
    Image.fromarray(pixels, "RGBA").save(tmp_path / "same.png")
    assert png_disagreement(str(tmp_path / "same.png"), stored) is None
    pixels[1, 2, 3] = 128
    Image.fromarray(pixels, "RGBA").save(tmp_path / "alpha.png")
    assert "differs from the stored arrays' colour at 1 of 6 pixels" in png_disagreement(str(tmp_path / "alpha.png"), stored)


def test_a_golden_framebuffer_counts_its_objects_from_the_ids():
    """framebuffer_from_arrays: info["objects"] is the highest object_id + 1 (0 when every pixel is empty)."""
    from softraster.golden_store import framebuffer_from_arrays

    arrays = {"color": np.zeros((1, 3, 4), np.float32), "depth": np.ones((1, 3), np.float32),
              "triangle_id": np.array([[0, 5, -1]]), "bary": np.zeros((1, 3, 3), np.float32)}
    assert framebuffer_from_arrays({**arrays, "object_id": np.array([[0, 2, -1]])}).info["objects"] == 3
    assert framebuffer_from_arrays({**arrays, "object_id": np.array([[-1, -1, -1]])}).info["objects"] == 0
    assert "objects" not in framebuffer_from_arrays(arrays).info


def test_a_scene_file_named_twice_is_taken_once(tmp_path):
    """find_scene_files: files from files and folders, each once, however it is named (realpath)."""
    from softraster.golden_store import find_scene_files

    (tmp_path / "s.toml").write_text('[mesh]\nbuiltin = "cube"\n')
    (tmp_path / "link.toml").symlink_to(tmp_path / "s.toml")
    found = find_scene_files([str(tmp_path / "s.toml"), str(tmp_path / "." / "s.toml"), str(tmp_path / "link.toml")])
    assert found == [str(tmp_path / "s.toml")]


def test_a_manifest_naming_the_parent_folder_as_an_output_is_corrupt(tmp_path):
    """read_manifest: an output's file is a file name in the golden folder: not '', '.' or '..'."""
    import json

    from softraster.errors import GoldenError
    from softraster.golden_store import FORMAT_VERSION, MANIFEST_FORMAT, read_manifest

    digest = "0" * 64
    entry = {"name": "s", "scene_file": "s.toml", "backend": "numpy", "renderer": "softraster", "parameters": {},
             "scene_sha256": digest, "covered_pixels": 0,
             "outputs": {"png": {"file": "s.png", "sha256": digest, "bytes": 0},
                         "npz": {"file": "..", "sha256": digest, "bytes": 0}}}
    manifest = {"format": MANIFEST_FORMAT, "format_version": FORMAT_VERSION, "softraster_version": sr.__version__,
                "scenes": [entry]}
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(GoldenError, match=r"scene s: outputs\.npz must be"):
        read_manifest(str(tmp_path))
    entry["outputs"]["npz"]["file"] = "s.npz"
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    assert read_manifest(str(tmp_path))["scenes"][0]["outputs"]["npz"]["file"] == "s.npz"


def test_an_empty_zip_is_an_npz_without_arrays(tmp_path):
    """load_arrays: a zip archive, an empty one too, is read as the arrays it holds (none), which a
    golden framebuffer then names as missing; zipfile writes the empty archive here."""
    import zipfile

    from softraster.errors import GoldenError
    from softraster.golden_store import framebuffer_from_arrays, load_arrays

    path = tmp_path / "empty.npz"
    zipfile.ZipFile(path, "w").close()
    assert path.read_bytes()[:4] == b"PK\x05\x06"
    assert load_arrays(str(path)) == {}
    with pytest.raises(GoldenError, match="lacks the array"):
        framebuffer_from_arrays(load_arrays(str(path)), str(path))


def test_float_face_ids_in_a_golden_are_refused_not_truncated():
    """framebuffer_from_arrays: float ids stay float, so the Framebuffer's check refuses them (a cast
    to int64 would truncate 0.5 to face 0)."""
    from softraster.errors import GoldenError
    from softraster.golden_store import framebuffer_from_arrays

    arrays = {"color": np.zeros((1, 2, 4), np.float32), "depth": np.ones((1, 2), np.float32),
              "triangle_id": np.array([[0.5, -1.0]]), "bary": np.zeros((1, 2, 3), np.float32)}
    with pytest.raises(GoldenError, match="triangle_id"):
        framebuffer_from_arrays(arrays, "g.npz")
    with pytest.raises(GoldenError, match="object_id"):
        framebuffer_from_arrays({**arrays, "triangle_id": np.array([[0, -1]]), "object_id": np.array([[0.0, -1.0]])}, "g.npz")


def test_reversed_float32_of_the_per_distance_predictions_is_reversed_z_with_a_finite_far():
    """zfight's per-distance functions take softraster.depth's format names: reversed_float32 is the
    reversed-Z buffer of the finite perspective, r = n (f - d) / ((f - n) d) (written out here), with
    the bound E of depth mode "reversed" (axis_error); near 1, far 2, where the infinite far's r = n / d
    has half the gap between surfaces S apart."""
    from softraster import zfight

    n, f, separation = 1.0, 2.0, 5e-7
    d = np.geomspace(1.4, 1.8, 50)
    r = n * (f - d) / ((f - n) * d)
    np.testing.assert_allclose(zfight.axis_window(d, n, f, "reversed"), r, rtol=1e-14)
    # (share_predicted_at is all False here in every format, so it would not tell the formats apart:
    # may_fight_at is the check; it gives 14 True of these 50 distances with plain float32)
    error = zfight.axis_error(d, n, f, "reversed") + zfight.axis_error(d + separation, n, f, "reversed")
    r2 = n * (f - d - separation) / ((f - n) * (d + separation))
    fight = np.abs(r2 - r) <= error
    assert zfight.may_fight_at(d, separation, n, f, "reversed_float32").tolist() == fight.tolist()
    assert not fight.any()  # a gap of 2 S / d^2 here; with r = n / d it would be S / d^2, inside the bound
    assert zfight.may_fight_at(d, separation, n, f, "float32").any()  # the formats differ on these distances
