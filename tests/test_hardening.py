"""Issue 13: no traceback, nothing silent, nothing half-written, and the rough edges of the
command line. The bad-input table BAD_INPUTS is also docs/errors.md: the messages in that file
are the ones these tests capture (regenerate it with SOFTRASTER_WRITE_ERRORS_DOC=1)."""

from __future__ import annotations

import argparse
import io
import json
import os
import pathlib
import re
import shutil
import time
import warnings
import zipfile

import numpy as np
import pytest

import softraster as sr
from softraster import cli, golden, golden_generate
from softraster.cli import build_parser, main
from softraster.commands.common import apply_overrides
from softraster.image_io import npz_bytes, read_png, save_arrays, save_image
from softraster.scene import Scene, fit_camera, load_scene

REPO = pathlib.Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"
MESHES = pathlib.Path(os.environ.get("SOFTRASTER_MESH_PATH", str(REPO.parent / "shared" / "meshes")).split(os.pathsep)[0])
TRIANGLE = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]


# --- the bad-input table (docs/errors.md) ------------------------------------------------------------

def _files(folder: pathlib.Path) -> None:
    """The bad files the table names, in ``folder``."""
    (folder / "binary.toml").write_bytes(b"\xff\xfe\x00\x01garbage")
    (folder / "latin1.toml").write_bytes('name = "caf\xe9"\n[mesh]\nbuiltin = "cube"\n'.encode("latin-1"))
    (folder / "garbage.stl").write_bytes(bytes(range(256)) * 3)
    (folder / "file.json").write_text("{}")
    (folder / "a_folder.obj").mkdir()
    for name, value in (("a.png", 1.0), ("b.png", 0.5)):  # two images to diff
        sr.save_png(np.full((4, 4, 4), value, np.float32), folder / name)
    (folder / "not_a_folder").write_text("x")
    (folder / "nolight.toml").write_text('light = []\n[mesh]\nbuiltin = "icosphere"\n')
    (folder / "double.toml").write_text('precision = "double"\n[mesh]\nbuiltin = "cube"\n')
    (folder / "eight.obj").write_text("v 0 0 0 1 2 3 4 5\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")


#: (id, what is wrong, how it is given: "cli" argv or "api" callable name, args, a fragment of the message).
#: {d} in an argument is the folder of the bad files; the docs show it as DIR.
BAD_INPUTS = [
    ("scene-binary", "a scene file of binary bytes", "cli", ["render", "{d}/binary.toml"], "not a UTF-8 text file"),
    ("scene-latin1", "a Latin-1 scene file (golden generate)", "cli", ["golden", "generate", "{d}/latin1.toml", "--out", "{d}/g"],
     "not a UTF-8 text file"),
    ("scene-latin1-compare", "a Latin-1 scene file (compare)", "cli", ["compare", "{d}/latin1.toml"], "not a UTF-8 text file"),
    ("light-far", "a light beyond 1e18, whose float32 squared distance would overflow", "cli",
     ["render", "icosphere", "--light", "1e20", "0", "0", "-o", "{d}/x.png"], "light.position: expected coordinates"),
    ("precision-scene", "a precision no shading computes in (scene file)", "cli", ["render", "{d}/double.toml"],
     "'precision' must be one of float32, float64, got 'double'"),
    ("precision-cli", "a precision no shading computes in (command line)", "cli", ["render", "cube", "--precision", "half"],
     "argument --precision: invalid choice: 'half'"),
    ("mesh-folder", "a folder given as a mesh", "cli", ["render", "{d}/a_folder.obj"], "is a folder, not a mesh file"),
    ("mesh-missing", "a mesh name found nowhere", "cli", ["render", "nowhere.obj"], "no such mesh file; searched"),
    ("stl-garbage", "a garbage .stl", "cli", ["render", "{d}/garbage.stl"], "garbage.stl"),
    ("builtin-parameter", "an unknown built-in parameter", "cli", ["render", "icosphere:subdiv=3"],
     "its parameters: subdivisions (default 3), radius (default 1.0)"),
    ("builtin-name", "an unknown built-in mesh in a scene", "api", "scene_with_unknown_builtin", [], "unknown built-in mesh"),
    ("output-format", "an output extension no image format has", "cli", ["render", "cube", "-o", "{d}/out.xyz"],
     "unknown image format '.xyz'"),
    ("output-unwritable", "an unwritable --save-arrays beside a fine -o", "cli",
     ["render", "cube", "-o", "{d}/ok.png", "--save-arrays", "{d}/not_a_folder/x.npz"], "is a file, not a folder"),
    ("output-device", "a device as the output image", "cli", ["render", "cube", "-o", "/dev/null"],
     "/dev/null: is a character device, not a regular file; expected a regular file to replace, or a new name"),
    ("separation-huge", "a separation beyond the coordinates softraster takes", "cli", ["depth", "--separation", "1e300"],
     "--separation: expected a finite distance in (0, 1e+18], got 1e+300"),
    ("near-alone", "--near beyond the scene's far plane", "cli", ["render", "cube", "--near", "30", "-o", "{d}/x.png"],
     "--near: expected a distance below far = 20 (the scene's camera; give --far too), got 30.0"),
    ("output-twice", "the same file as image and arrays", "cli", ["render", "cube", "-o", "{d}/x.png", "--save-arrays", "{d}/x.png"],
     "named twice as an output"),
    ("golden-check-file", "golden check of a file", "cli", ["golden", "check", "{d}/file.json"], "a file, not a golden folder"),
    ("figures-no-out", "figures without --out (and without --list)", "cli", ["figures", "--only", "fig10"],
     "--out: expected the output folder"),
    ("faces-strings", "faces of strings", "api", "mesh_faces_strings", [], "got strings"),
    ("faces-booleans", "faces of booleans", "api", "mesh_faces_booleans", [], "got booleans"),
    ("faces-uint64", "a uint64 face index of 2^63", "api", "mesh_faces_uint64", [], "found 0..9223372036854775808"),
    ("faces-fraction", "a fractional face index", "api", "mesh_faces_fraction", [], "found 1.5"),
    ("positions-complex", "complex positions", "api", "mesh_positions_complex", [], "got complex numbers"),
    ("positions-none", "None in positions", "api", "mesh_positions_none", [], "got objects (None"),
    ("load-mesh-int", "load_mesh(42)", "api", "load_mesh_int", [], "expected a file path"),
    ("save-png-jpg", "save_png to a .jpg name", "api", "save_png_jpg", ["{d}"], "save_png writes PNG"),
    ("golden-no-manifest", "golden check of a folder without manifest", "cli", ["golden", "check", "{d}"], "no manifest.json"),
    ("save-arrays-extension", "--save-arrays with a name not ending in .npz", "cli",
     ["render", "cube", "-o", "{d}/ok.png", "--save-arrays", "{d}/a.txt"], "a.txt: expected a file name ending in .npz"),
    ("depth-plot-extension", "depth --plot with a name not ending in .png", "cli", ["depth", "--plot", "{d}/x.txt"],
     "x.txt: expected a file name ending in .png"),
    ("builtin-value", "a built-in mesh parameter out of range", "cli", ["render", "cube:size=0", "-o", "{d}/c.png"],
     "cube size: expected a finite number > 0, got 0"),
    ("model-nan", "a NaN model matrix", "api", "render_nan_model", [], "got nan at model[0][0]"),
    ("figures-unknown", "figures --only a name close to none", "cli", ["figures", "--list", "--only", "nosuchfig"],
     "no figure named 'nosuchfig'; figures: blinn_phong,"),
    ("diff-ssim-nan", "golden diff --ssim-min nan", "cli", ["golden", "diff", "{d}/a.png", "{d}/b.png", "--ssim-min", "nan"],
     "--ssim-min: expected an SSIM in [-1, 1], got nan"),
    ("diff-heat-map-over-input", "golden diff --out naming one of its inputs", "cli",
     ["golden", "diff", "{d}/a.png", "{d}/b.png", "--out", "{d}/b.png"], "the heat map would overwrite the candidate"),
    ("diff-heat-map-not-png", "golden diff --out with a name that is not .png", "cli",
     ["golden", "diff", "{d}/a.png", "{d}/b.png", "--out", "{d}/heat.txt"],
     "heat.txt: expected a file name ending in .png (the heat map is written as PNG)"),
    ("tolerance-commas", "a --tolerance of commas only", "cli", ["golden", "check", "{d}", "--tolerance", ","],
     "tolerance: expected a profile (exact, shared, full) or KEY=VALUE, got ','"),
    ("background-beyond-float32", "a background colour beyond float32, in scientific notation", "cli",
     ["render", "cube", "-o", "{d}/bg.png", "--background", "-1e39", "0", "0", "1"],
     "background: expected an RGB or RGBA colour of finite numbers"),
    ("scheduler-no-port", "a scheduler address without a port", "cli",
     ["golden", "generate", "{d}/latin1.toml", "--out", "{d}/g2", "--scheduler", "tcp://host:"],
     "scheduler: expected tcp://HOST:PORT with a port from 1 to 65535"),
    ("diff-fraction", "golden diff --max-differing-fraction 2", "cli",
     ["golden", "diff", "{d}/a.png", "{d}/b.png", "--max-differing-fraction", "2"], "--max-differing-fraction: expected a fraction in [0, 1]"),
    ("diff-scale", "golden diff --scale 0", "cli", ["golden", "diff", "{d}/a.png", "{d}/b.png", "--scale", "0", "--out", "{d}/h.png"],
     "--scale: expected a finite number > 0"),
    ("tolerance-fraction", "a tolerance fraction above 1", "cli", ["golden", "check", "{d}", "--tolerance", "coverage_mismatch_fraction=2"],
     "tolerance coverage_mismatch_fraction: expected a fraction in [0, 1]"),
    ("depth-far-huge", "depth with a far plane beyond the analysis's domain", "cli", ["depth", "--near", "1", "--far", "1e200"],
     "--far: expected a distance in [1e-18, 1e18]"),
    ("depth-ratio", "depth with far/near above 1e12", "cli", ["depth", "--near", "1e-10", "--far", "1e10"],
     "far/near between 1.000001 and 1e12"),
    ("camera-eye-huge", "an eye whose view matrix would overflow", "cli", ["render", "icosphere", "--eye", "1e300", "0", "0",
                                                                         "-o", "{d}/e.png"],
     "eye: expected coordinates of magnitude at most 1e+18"),
    ("camera-far-huge", "a far plane whose projection would overflow", "cli", ["render", "icosphere", "--far", "1e308",
                                                                             "-o", "{d}/f.png"],
     "far: expected a distance of at most 1e+18"),
    ("size-strings", "a size of strings", "api", "render_size_strings", [], "size: expected two integers"),
    ("eye-strings", "camera coordinates as strings", "api", "camera_eye_strings", [], "eye: expected 3 numbers"),
    ("builtin-twice", "a built-in mesh parameter given twice", "cli",
     ["render", "icosphere:subdivisions=3,subdivisions=2", "-o", "{d}/t.png"], "given twice"),
    ("shader-builtin", "a shader registered under a built-in name", "api", "register_builtin_shader", [],
     "a name not taken by the built-in shadings"),
    ("scene-no-light", "an empty light list in a scene file", "cli", ["render", "{d}/nolight.toml", "-o", "{d}/n.png"],
     "got an empty list (leave the key out for the default light)"),
    ("obj-vertex-values", "an OBJ vertex of 8 values", "cli", ["render", "{d}/eight.obj", "-o", "{d}/s.png"],
     "expected 3 (x y z), 4 (x y z w), 6 (x y z r g b) or 7 (x y z r g b a)"),
    ("mesh-device", "a device given as a mesh", "api", "load_mesh_device", [], "is a character device, not a regular file"),
    ("tolerance-count-fraction", "a fractional count as a tolerance", "cli",
     ["golden", "check", "{d}", "--tolerance", "coverage_mismatches=1.5"], "coverage_mismatches"),
    ("scene-replace-unknown", "Scene.replace of a field a Scene has not", "api", "scene_replace_unknown", [],
     "Scene.replace(lights_=...): expected a field of Scene"),
    ("framebuffer-float-ids", "a Framebuffer of float triangle ids", "api", "framebuffer_float_ids", [], "triangle_id"),
    ("gl-mode-typo", "a GL input mode misspelt, with the numpy backend", "api", "render_gl_mode_typo", [],
     "gl_mode: expected one of full, shared"),
    ("face-normals-index", "face_normals of an index past the last vertex", "api", "face_normals_index", [],
     "faces: expected vertex indices in [0, 2] (found 0..3)"),
]


def render_size_strings(): sr.render(sr.primitives.cube(), sr.Camera(), ("64", "64"))
def camera_eye_strings(): sr.Camera(eye=("0", "0", "5"))
def register_builtin_shader(): sr.register_shader("phong", lambda fragments, context: None)
def load_mesh_device(): sr.load_mesh("/dev/null")
def render_gl_mode_typo(): sr.render(sr.primitives.cube(), sr.Camera(), (8, 8), gl_mode="shraed")
def face_normals_index(): sr.mesh.face_normals(np.array(TRIANGLE, float), np.array([[0, 1, 3]]))
def scene_replace_unknown():
    Scene(mesh=sr.primitives.cube(), mesh_spec=sr.scene.MeshSpec(builtin="cube")).replace(lights_=())
def framebuffer_float_ids():
    sr.Framebuffer(color=np.zeros((2, 2, 4), np.float32), depth=np.ones((2, 2), np.float32),
                   triangle_id=np.zeros((2, 2)), bary=np.zeros((2, 2, 3), np.float32))


def mesh_faces_strings(): sr.Mesh(TRIANGLE, [["0", "1", "2"]])
def mesh_faces_booleans(): sr.Mesh(TRIANGLE, [[True, False, True]])
def mesh_faces_uint64(): sr.Mesh(TRIANGLE, np.array([[0, 1, 2**63]], np.uint64))
def mesh_faces_fraction(): sr.Mesh(TRIANGLE, [[0, 1.5, 2]])
def mesh_positions_complex(): sr.Mesh([(0, 0, 1j), (1, 0, 0), (0, 1, 0)], [[0, 1, 2]])
def mesh_positions_none(): sr.Mesh([(0, 0, None), (1, 0, 0), (0, 1, 0)], [[0, 1, 2]])
def load_mesh_int(): sr.load_mesh(42)
def save_png_jpg(folder): sr.save_png(np.zeros((2, 2, 4), np.float32), os.path.join(folder, "x.jpg"))
def render_nan_model():
    sr.render(sr.primitives.cube(), sr.Camera(), (8, 8), model=np.full((4, 4), np.nan))


def scene_with_unknown_builtin():
    from softraster.scene import scene_from_dict

    scene_from_dict({"mesh": {"builtin": "icosphre"}})


def run_case(case, folder: pathlib.Path, capsys) -> tuple[int, str]:
    """(exit status or -1 for the API, the one-line message) of a bad input."""
    kind = case[2]
    target, args = (None, case[3]) if kind == "cli" else (case[3], case[4])
    args = [a.replace("{d}", str(folder)) for a in args]
    if kind == "cli":
        capsys.readouterr()
        try:
            status = main(args + (["--no-progress"] if args[0] in ("compare", "golden")
                                  and args[1:2] not in (["check"], ["diff"]) else []))
        except SystemExit as exit:  # the command line's own errors (argparse's, one line: cli.Parser.error)
            status = exit.code
        return status, capsys.readouterr().err.strip()
    with pytest.raises(sr.SoftrasterError) as error:
        globals()[target](*args)
    return -1, f"{type(error.value).__name__}: {error.value}"


@pytest.fixture(scope="module")
def bad_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bad")
    _files(folder)
    return folder


@pytest.mark.parametrize("case", BAD_INPUTS, ids=[c[0] for c in BAD_INPUTS])
def test_bad_input_gets_one_clear_line(case, bad_folder, capsys):
    status, message = run_case(case, bad_folder, capsys)
    assert case[-1] in message
    assert "Traceback" not in message and "\n" not in message.strip()
    if case[2] == "cli":
        assert status == 2 and message.startswith("softraster ")
        assert re.match(r"softraster [a-z ]+: error: ", message), message


def errors_doc(messages: dict) -> str:
    lines = ["# Bad inputs and their messages", "",
             "Every bad input gets one line from softraster's exception hierarchy (softraster/errors.py): on the",
             "command line `softraster <subcommand>: error: ...` and exit status 2, in the API the exception",
             "named. This table is generated from `tests/test_hardening.py::BAD_INPUTS` (the messages are",
             "the ones that test captures; `DIR` is its folder of bad files, `MESHES` the folder of",
             "SOFTRASTER_MESH_PATH) and checked by",
             "`test_errors_doc_is_current`, so it cannot drift; regenerate it with",
             "`SOFTRASTER_WRITE_ERRORS_DOC=1 python -m pytest tests/test_hardening.py -k errors_doc`.",
             "The fuzz tests (tests/test_fuzz.py) feed random bytes and token soups as scene files and",
             "OBJ / PLY / STL files and check that nothing but these errors comes out.", "",
             "| bad input | given as | message | test |", "|---|---|---|---|"]
    for case in BAD_INPUTS:
        key, what, kind = case[:3]
        target, args = (None, case[3]) if kind == "cli" else (case[3], case[4])
        given = "`softraster " + " ".join(a.replace("{d}", "DIR") for a in args) + "`" if kind == "cli" else f"`{target}`"
        message = messages[key].replace("|", "\\|")
        lines.append(f"| {what} | {given} | `{message}` | `test_bad_input_gets_one_clear_line[{key}]` |")
    return "\n".join(lines) + "\n"


def test_errors_doc_is_current(bad_folder, capsys, monkeypatch):
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", str(MESHES))
    messages = {}
    for case in BAD_INPUTS:
        _, message = run_case(case, bad_folder, capsys)
        messages[case[0]] = message.replace(str(bad_folder), "DIR").replace(str(MESHES), "MESHES")
    text = errors_doc(messages)
    path = REPO / "docs" / "errors.md"
    if os.environ.get("SOFTRASTER_WRITE_ERRORS_DOC"):
        path.write_text(text)
    assert path.read_text() == text, "docs/errors.md is stale: regenerate it (see its first paragraph)"


# --- wording (trial F6) ---------------------------------------------------------------------------


@pytest.mark.parametrize("source, message", [
    ("cube:size=0", "cube size: expected a finite number > 0, got 0"),
    ("icosphere:subdivisions=-1", "icosphere subdivisions: expected an integer in [0, 8], got -1"),
    ("icosphere:subdivisions=abc", "icosphere subdivisions: expected a number, got 'abc'"),
    ("torus:minor_radius=nan", "torus minor_radius: expected a finite number > 0, got nan"),
    ("plane:segments_x", "plane parameters: expected key=value items"),
])
def test_builtin_parameter_errors_name_the_mesh_always(source, message, tmp_path, capsys):
    """Trial F6: 'size: expected ...' read like the frame's --size, and the mesh name came only
    with some errors (subdivisions=abc, not subdivisions=-1)."""
    assert main(["render", source, "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"softraster render: error: {message}"), err
    assert err.count("\n") == 1 and not list(tmp_path.iterdir())


def test_builtin_parameter_errors_read_the_same_in_scene_files_and_the_api(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[mesh]\nbuiltin = "cube"\nsize = 0\n')
    with pytest.raises(sr.SoftrasterError, match=r"c.toml: cube size: expected a finite number > 0, got 0"):
        load_scene(path)
    with pytest.raises(sr.ParameterError, match=r"^icosphere subdivisions: expected an integer in \[0, 8\], got 9$"):
        sr.primitives.icosphere(9)
    with pytest.raises(sr.ParameterError, match="cube size"):
        sr.primitives.cube(True)


@pytest.mark.parametrize("model, fragment", [
    (np.full((4, 4), np.nan), "got nan at model[0][0] (16 of 16 entries not finite)"),
    (np.diag([1.0, 1.0, np.inf, 1.0]), "got inf at model[2][2] (1 of 16 entries not finite)"),
    (np.eye(3), "got one of shape (3, 3)"),
    ("abc", "a finite 4x4 matrix of numbers, got 'str'"),
])
def test_bad_model_matrix_reports_the_offending_value(model, fragment):
    """Trial F6: a NaN model was reported as 'got (4, 4)', its (right) shape."""
    with pytest.raises(sr.ParameterError) as error:
        sr.render(sr.primitives.cube(), sr.Camera(), (8, 8), model=model)
    assert error.value.parameter == "model" and fragment in str(error.value), str(error.value)
    with pytest.raises(sr.ParameterError) as error:  # an Object's model: the same check, its own name
        sr.Object(sr.primitives.cube(), model=model)
    assert error.value.parameter == "object.model" and fragment.replace("model[", "object.model[") in str(error.value)


def test_figures_suggest_only_close_names(capsys):
    """Trial F6: --only nosuchfig suggested lowpoly_shading; now only close matches are
    suggested, else the names are listed."""
    assert main(["figures", "--list", "--only", "nosuchfig"]) == 2
    err = capsys.readouterr().err
    assert "did you mean" not in err and "figures: blinn_phong, fig01_aspect" in err
    assert main(["figures", "--list", "--only", "lowpoly_shadng"]) == 2
    assert "did you mean lowpoly_shading?" in capsys.readouterr().err
    assert main(["figures", "--list", "--only", "monky"]) == 2
    assert "did you mean fig10_monkey_shading?" in capsys.readouterr().err


# --- tracebacks ---------------------------------------------------------------------------------------


def test_a_bom_scene_file_is_read(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbfsize = [8, 8]\n[mesh]\nbuiltin = \"cube\"\n")
    assert load_scene(path).size == (8, 8)


def test_figures_skip_a_non_utf8_file_when_another_is_named(tmp_path, capsys):
    shutil.copy(SCENES / "blinn_phong.toml", tmp_path / "blinn_phong.toml")
    (tmp_path / "broken.toml").write_bytes(b"\xff\xfe garbage")
    assert main(["figures", "--scenes", str(tmp_path), "--only", "blinn_phong", "--list"]) == 0
    assert "blinn_phong" in capsys.readouterr().out


def test_huge_and_infinite_vertices_give_no_numpy_warning():
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1e300, 1e300, 0], [np.inf, 0, 0]], float)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        mesh = sr.Mesh(positions, [[0, 1, 2], [0, 1, 3], [0, 1, 4]])
        assert np.all(np.isfinite(mesh.normals))
        scene = Scene(mesh=mesh, mesh_spec=sr.scene.MeshSpec(builtin="cube"), size=(16, 16))
        with pytest.warns(sr.SoftrasterWarning, match="NaN or infinite"):
            scene.render()


@pytest.mark.parametrize("argv, needle", [
    (["render", "cube", "--size", "10"], "softraster render: error: argument --size: expected WIDTHxHEIGHT"),
    (["render", "cube", "--size", "-5x10"], "softraster render: error: size: expected width and height"),
    (["render", "cube", "--cull", "sideways"], "softraster render: error: argument --cull: invalid choice"),
    (["meshes", "--bogus"], "softraster meshes: error: unrecognized arguments: --bogus"),
    (["golden", "diff", "a.png"], "softraster golden diff: error:"),
    (["nosuch"], "softraster: error: argument COMMAND: invalid choice"),
])
def test_argument_errors_are_one_line_naming_the_subcommand(tmp_path, capsys, argv, needle):
    """argparse's own errors read as softraster's: one line, the whole subcommand named, exit 2,
    no usage block (argparse prints one first); a negative WxH after --size is its value."""
    out = tmp_path / "never.png"
    try:
        code = main(argv + (["-o", str(out)] if argv[0] == "render" else []))
    except SystemExit as stop:  # argparse exits by itself
        code = stop.code
    error = capsys.readouterr().err
    assert code == 2 and error.startswith(needle) and error.count("\n") == 1 and "usage:" not in error, error
    assert not out.exists()


def test_cli_warnings_are_one_line_with_the_command_prefix():
    text = cli.format_warning("softraster render")("2 triangle(s) dropped", sr.SoftrasterWarning, "/x/scene.py", 158)
    assert text == "softraster render: warning: 2 triangle(s) dropped\n"
    assert "scene.py" not in text


# --- silent results -------------------------------------------------------------------------------------


def _fates(scene):
    with pytest.warns(sr.SoftrasterWarning, match="nothing covered") as record:
        scene.render()
    return str(record[0].message)


@pytest.mark.parametrize("camera, cull, mesh, expected", [
    (sr.Camera(eye=(0, 0, -5), target=(0, 0, -10)), "none", "cube", "12 lie behind the camera"),
    (sr.Camera(far=2.0), "none", "cube", "12 lie beyond the far plane"),
    (sr.Camera(eye=(0, 0, 0.6), target=(0, 0, 0)), "none", "plane_far", "lie between the camera and the near plane"),
    (sr.Camera(eye=(0, 0, 5), target=(3, 0, 0)), "none", "cube", "12 lie outside the field of view"),
    (sr.Camera(eye=(5, 0, 0)), "none", "plane", "2 have zero area on screen"),
    (sr.Camera(), "front", "plane", "2 are culled"),
    (sr.Camera(fov_y=179.9), "none", "cube", "12 have zero area on screen"),
    (sr.Camera(fov_y=120), "none", "tiny_cube", "cover no pixel centre"),
])
def test_nothing_covered_warns_with_the_reason(camera, cull, mesh, expected):
    if mesh == "tiny_cube":
        base = sr.primitives.cube()
        built = sr.Mesh(base.positions * 0.05 + (0.0031, 0.0031, 0), base.faces)
    elif mesh == "plane_far":
        base = sr.primitives.plane()
        built = sr.Mesh(base.positions * 0.01, base.faces)
    else:
        built = getattr(sr.primitives, mesh)()
    scene = Scene(mesh=built, mesh_spec=sr.scene.MeshSpec(builtin="cube"), camera=camera, cull=cull, size=(32, 32))
    assert expected in _fates(scene)


def test_nothing_covered_because_every_fragment_failed_the_depth_test_says_so():
    """A near plane of 1e-8 with far 100: the cube's window depth rounds to 1.0 in float32 and
    fails GL_LESS against the cleared 1.0 everywhere. The warning says that (not a framing
    problem, no --fit), and the independent check agrees: reversed Z, whose float32 keeps the
    precision there, covers the same frame."""
    camera = sr.Camera(near=1e-8, far=100.0)
    cube = sr.primitives.cube()
    with pytest.warns(sr.SoftrasterWarning) as record:
        empty = sr.render(cube, camera, (48, 48))
    message = str(record[0].message)
    assert not empty.coverage.any()
    assert "12 cover pixel centres but every fragment failed the depth test" in message
    assert "--depth-mode reversed" in message and "--fit" not in message and "far/near = 1e+10" in message
    with warnings.catch_warnings():
        warnings.simplefilter("error", sr.SoftrasterWarning)
        assert sr.render(cube, camera, (48, 48), depth_mode="reversed").coverage.sum() > 100
    # a face that reaches no pixel centre still counts as such beside one that failed the depth test
    from softraster.coverage import face_fates, nothing_covered_message

    fates = face_fates(sr.clip_coordinates(cube, camera, (48, 48)), cube.faces, (48, 48))
    assert fates["depth_failed"] == fates["drawn"] == 12
    assert "cover no pixel centre" not in nothing_covered_message(fates)


def test_sr_render_warns_once_at_the_callers_line_whatever_the_entry_point(gl_context):
    """The library's front door warns too (the README's example with an off-centre mesh), once,
    pointing at the caller's line, with either backend; a scene's render warns once as well."""
    off_centre = sr.Mesh(sr.primitives.cube().positions + (0, 0, 10), sr.primitives.cube().faces, name="far_cube")
    for backend in ("numpy", "gl"):
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            sr.render(off_centre, sr.Camera(), size=(16, 16), backend=backend)
        messages = [w for w in record if issubclass(w.category, sr.SoftrasterWarning)]
        assert len(messages) == 1 and "12 lie behind the camera" in str(messages[0].message), backend
        assert messages[0].filename == __file__, backend
    scene = Scene(mesh=off_centre, mesh_spec=sr.scene.MeshSpec(builtin="cube"), camera=sr.Camera(), size=(16, 16))
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        scene.render()
    assert [str(w.message).count("nothing covered") for w in record] == [1]
    with pytest.warns(sr.SoftrasterWarning, match="none of the 2 object"):
        sr.render([sr.Object(off_centre), sr.Object(off_centre)], sr.Camera(), size=(16, 16))


def test_huge_and_infinite_vertices_through_sr_render_give_only_softraster_warnings_at_the_callers_line(gl_context):
    """No numpy RuntimeWarning leaks from the library's front door either (vertex stage, lighting),
    and every softraster warning points at the caller's line, whatever its depth inside softraster."""
    base = sr.primitives.icosphere(1)
    positions = base.positions.copy()
    positions[0], positions[1] = 1e30, np.inf
    mesh = sr.Mesh(positions, base.faces)
    for shading, backend in (("phong", "numpy"), ("flat", "numpy"), ("gouraud", "gl")):
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            sr.render(mesh, sr.Camera(), size=(32, 32), shading=shading, backend=backend)
        assert record and all(issubclass(w.category, sr.SoftrasterWarning) for w in record), \
            [(w.category.__name__, str(w.message)) for w in record]
        assert {w.filename for w in record} == {__file__}
        assert any("NaN or infinite vertices dropped" in str(w.message) for w in record)


def test_face_fates_match_a_per_face_count():
    """Each face counted once: the fates of a mixed mesh add up to its faces, against a per-face loop."""
    from softraster.coverage import face_fates
    from softraster.backends import clip_coordinates

    mesh = sr.primitives.icosphere(2)
    camera = sr.Camera(eye=(0, 0, 1.8), near=0.5, far=2.2, fov_y=40)
    clip = clip_coordinates(mesh, camera, (24, 24))
    fates = face_fates(clip, mesh.faces, (24, 24), "back")
    reasons = [k for k in fates if k not in ("faces", "drawn")]
    assert sum(fates[k] for k in reasons if k not in ("between_pixels", "depth_failed")) + fates["drawn"] == mesh.face_count
    behind = sum(all(clip[v, 3] <= 0 for v in face) for face in mesh.faces)
    far = sum(all(clip[v, 2] > clip[v, 3] for v in face) and not all(clip[v, 2] < -clip[v, 3] for v in face)
              for face in mesh.faces)
    assert fates["behind_camera"] == behind and fates["beyond_far"] == far and far > 0
    assert fates["culled"] > 0


def test_bare_mesh_files_are_framed_and_scene_files_keep_their_camera(tmp_path, capsys):
    out = tmp_path / "s.png"
    assert main(["render", str(MESHES / "suzanne.obj"), "-o", str(out), "--size", "64x64", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["covered_pixels"] > 0.15 * 64 * 64 and report["warnings"] == []
    assert (report["depth_format"], report["depth_mode"], report["objects"]) == ("float32", "standard", None)
    assert main(["render", str(MESHES / "suzanne.obj"), "-o", str(out), "--size", "64x64", "--json",
                 "--depth-format", "unorm16", "--depth-mode", "reversed"]) == 0
    assert json.loads(capsys.readouterr().out)["depth_format"] == "unorm16"
    assert report["outputs"] == {"image": str(out), "format": "PNG"}
    with pytest.warns(sr.SoftrasterWarning, match="nothing covered"):
        assert main(["render", str(MESHES / "suzanne.obj"), "-o", str(out), "--size", "64x64", "--no-fit"]) == 0
    capsys.readouterr()
    scene = load_scene(SCENES / "torus_two_lights.toml")
    assert main(["render", str(SCENES / "torus_two_lights.toml"), "-o", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["camera"]["eye"] == list(scene.camera.eye)


def test_fit_camera_puts_the_whole_bounding_sphere_in_view():
    mesh = sr.Mesh(sr.primitives.icosphere(2).positions * 40 + (100, -7, 3), sr.primitives.icosphere(2).faces)
    for size in ((64, 64), (96, 32), (32, 96)):
        camera = fit_camera(sr.Camera(), mesh, size)
        clip = sr.clip_coordinates(mesh, camera, size)
        ndc = clip[:, :3] / clip[:, 3:]
        assert np.all(np.abs(ndc) <= 1) and np.abs(ndc[:, :2]).max() > 0.7  # all in, and not tiny
    assert np.allclose(camera.target, (100, -7, 3))


@pytest.mark.parametrize("scale, why", [(1e-19, "the framing camera is refused (near: expected a distance of at least"),
                                        (0.0, "its extent is a single point")])
def test_a_fit_that_cannot_frame_the_mesh_says_so(scale, why, tmp_path, capsys):
    """``--fit`` on a mesh of radius 1e-19 (near would be 1e-19, below the least near of a Camera)
    kept the camera silently, and the "nothing covered" warning then advised --fit. Now the fit
    warns, naming the mesh, its radius and why; a mesh it can frame gives no warning."""
    sphere = sr.primitives.icosphere(1)
    mesh = sr.Mesh(sphere.positions * scale, sphere.faces, name="small")
    camera = sr.Camera()
    with pytest.warns(sr.SoftrasterWarning, match=r"fit: mesh 'small' \(bounding sphere radius .*\) cannot be framed: "
                      + re.escape(why)):
        assert fit_camera(camera, mesh, (32, 32)) is camera
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert fit_camera(camera, sphere, (32, 32)) != camera
        assert fit_camera(camera, sr.Mesh(np.full((3, 3), np.nan), [[0, 1, 2]]), (32, 32)) is camera  # no finite point
    _write_obj(tmp_path / "small.obj", mesh)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["render", str(tmp_path / "small.obj"), "--fit", "--size", "16x16", "-o", str(tmp_path / "s.png")]) == 0
    texts = [str(warning.message) for warning in caught]
    assert any(text.startswith("fit: mesh 'small.obj'") for text in texts), texts
    assert any("nothing covered" in text for text in texts), texts  # and the render says what it drew


def _write_obj(path, mesh):
    path.write_text("".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in mesh.positions)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces))


def test_a_mesh_file_on_its_own_is_lit_as_its_centred_copy(tmp_path):
    """A bare mesh file is framed (--fit); its default light used to stay at world (7.5, 5, 4.5),
    so an off-centre mesh (the report's Suzanne file is centred near (-2.5, 1.3, 4.1)) was lit from
    the side: about 40 % darker than its figures. The light now moves with the view
    (Scene.fitted(carry_lights=True)): the render has the numbers of the centred, normalised copy's,
    up to roundings. A given --light, and a scene file's lights, stay where they are."""
    sphere = sr.primitives.icosphere(3)
    _write_obj(tmp_path / "off.obj", sr.Mesh(sphere.positions * 3.0 + (40.0, -12.0, 25.0), sphere.faces))
    _write_obj(tmp_path / "centred.obj", sphere)
    means = {}
    for name, extra in (("off", []), ("centred", []), ("off_lit", ["--light", "7.5", "5", "4.5"])):
        stem = name.split("_")[0]
        out = tmp_path / f"{name}.npz"
        assert main(["render", str(tmp_path / f"{stem}.obj"), "--size", "64x64", *extra, "-o", str(tmp_path / f"{name}.png"),
                     "--save-arrays", str(out)]) == 0
        with np.load(out) as arrays:
            covered = arrays["triangle_id"] >= 0
            means[name] = (int(covered.sum()), float(arrays["color"][..., :3][covered].mean()))
    assert means["off"][0] == means["centred"][0] > 1000
    assert means["off"][1] == pytest.approx(means["centred"][1], rel=1e-4)
    assert means["off_lit"][1] < 0.8 * means["off"][1]  # the light where it was given: from the side
    scene = load_scene(str(SCENES / "fig10_monkey_shading.toml")) if MESHES.joinpath("suzanne.obj").exists() else None
    plain = Scene(mesh=sr.Mesh(sphere.positions + (9.0, 0.0, 0.0), sphere.faces), mesh_spec=sr.scene.MeshSpec(builtin="icosphere"))
    assert plain.fitted().lights == plain.lights  # by default a fit moves only the camera
    carried = plain.fitted(carry_lights=True)
    assert np.allclose(carried.lights[0].position, np.array(carried.camera.target)
                       + np.array((7.5, 5.0, 4.5)) * (np.linalg.norm(np.subtract(carried.camera.eye, carried.camera.target)) / 5.0))
    if scene is not None:  # a scene file's lights stay, even with --fit
        assert apply_overrides(scene, build_parser().parse_args(["render", "x", "--fit"])).lights == scene.lights


def test_output_format_is_the_extension(tmp_path):
    from PIL import Image

    color = np.random.default_rng(1).random((8, 8, 4)).astype(np.float32)
    for name, fmt in (("x.jpg", "JPEG"), ("x.bmp", "BMP"), ("x.png", "PNG"), ("x.webp", "WEBP")):
        assert save_image(color, tmp_path / name) == fmt
        with Image.open(tmp_path / name) as image:
            assert image.format == fmt


def test_webp_is_lossless_pdf_has_no_clock_and_gif_says_what_it_loses(monkeypatch):
    """Pillow's WebP is lossy by default (a render came back up to 43 levels off), its PDF carries
    the wall clock's date (two writes of one image differed), and GIF's palette changes what does
    not fit it silently. Now WebP is lossless and exact, a PDF's bytes do not depend on the clock,
    and a GIF that cannot hold the image warns how many pixels changed."""
    import time

    from PIL import Image

    from softraster.image_io import image_bytes

    rng = np.random.default_rng(5)
    color = rng.integers(0, 256, (24, 40, 4), dtype=np.uint8)  # 960 colours and 256 alphas
    with Image.open(io.BytesIO(image_bytes(color, "WEBP"))) as image:
        assert np.array_equal(np.asarray(image.convert("RGBA")), color)
    first = image_bytes(color, "PDF")
    monkeypatch.setattr(time, "gmtime", lambda *args: time.struct_time((2001, 2, 3, 4, 5, 6, 5, 34, 0)))
    assert image_bytes(color, "PDF") == first and b"CreationDate" not in first
    with pytest.warns(sr.SoftrasterWarning, match=r"GIF holds a palette of 256 colours and 1-bit transparency: "
                      r"\d+ of 960 pixels are stored with other values \(up to \d+ levels off\)"):
        image_bytes(color, "GIF")
    two = np.zeros((4, 4, 4), np.uint8)
    two[..., 3] = 255
    two[:2, :, 0] = 200  # two opaque colours: a GIF holds them exactly, no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with Image.open(io.BytesIO(image_bytes(two, "GIF"))) as image:
            assert np.array_equal(np.asarray(image.convert("RGBA")), two)


def test_16_bit_gray_is_read_scaled_and_32_bit_images_are_refused(tmp_path, capsys):
    """``golden diff`` of a 16-bit gray PNG against the same levels in 8 bits said 229 levels off:
    read_png converted mode I;16 with convert("RGB"), which clips at 255. Now 16-bit gray is
    scaled (v * 255 / 65535, rounded), and 32-bit integer or float images are refused by name."""
    from PIL import Image

    from softraster.image_io import read_png

    levels = np.random.default_rng(2).integers(0, 256, (6, 9), dtype=np.uint8)
    Image.fromarray(levels.astype(np.uint16) * 257).save(tmp_path / "g16.png")
    Image.fromarray(np.full((6, 9), 32896, np.uint16)).save(tmp_path / "half.png")  # 128.0 of 255 levels: 128.00 -> 128
    Image.fromarray(levels).save(tmp_path / "g8.png")
    assert Image.open(tmp_path / "g16.png").mode in ("I;16", "I")  # ("I" before Pillow 10.3)
    assert np.array_equal(read_png(tmp_path / "g16.png"), np.repeat(levels[..., None], 3, axis=2))
    assert np.all(read_png(tmp_path / "half.png") == 128)
    for name, array, words in (("i.tif", levels.astype(np.int32) * 1000, "a 32-bit integer gray image"),
                               ("f.tif", levels.astype(np.float32), "a floating-point gray image")):
        Image.fromarray(array).save(tmp_path / name)
        with pytest.raises(sr.OutputError, match=f"{name}: {words}; expected an image of 8 or 16 bits per channel"):
            read_png(tmp_path / name)
    assert main(["golden", "diff", str(tmp_path / "g8.png"), str(tmp_path / "g16.png"), "--max-abs", "0"]) == 0
    capsys.readouterr()


def test_save_png_warns_about_nan(tmp_path):
    color = np.zeros((2, 2, 4), np.float32)
    color[0, 0, 1] = np.nan
    with pytest.warns(sr.SoftrasterWarning, match="1 pixel"):
        sr.save_png(color, tmp_path / "x.png")


# --- half-written results ---------------------------------------------------------------------------


def test_unwritable_arrays_leave_no_image(tmp_path):
    (tmp_path / "f").write_text("x")
    assert main(["render", "cube", "-o", str(tmp_path / "ok.png"), "--save-arrays", str(tmp_path / "f" / "a.npz")]) == 2
    assert sorted(os.listdir(tmp_path)) == ["f"]


@pytest.mark.parametrize("failure", [KeyboardInterrupt, sr.GLUnavailableError])
def test_failed_generate_removes_the_folder_it_made_and_keeps_existing_goldens(tmp_path, monkeypatch, failure):
    scene = str(SCENES / "cube_normals.toml")
    kept = tmp_path / "kept"
    golden.generate([scene], kept)
    before = {name: (kept / name).read_bytes() for name in os.listdir(kept)}

    def fail(*args, **kwargs):
        raise failure("no OpenGL here") if failure is not KeyboardInterrupt else failure()

    monkeypatch.setattr(golden_generate, "render_golden", fail)  # where generate's tasks call it
    for target in (tmp_path / "new" / "deeper", kept):
        with pytest.raises(failure):
            golden.generate([scene], target)
    assert not (tmp_path / "new").exists()
    assert {name: (kept / name).read_bytes() for name in os.listdir(kept)} == before


def test_npz_is_compressed_and_deterministic(tmp_path, monkeypatch):
    arrays = sr.render(sr.primitives.icosphere(2), sr.Camera(), (64, 64), "phong").arrays()
    first = npz_bytes(arrays)
    real = time.localtime
    monkeypatch.setattr(time, "localtime", lambda *a: real(1_000_000_000))  # np.savez's zip entries take the clock
    assert npz_bytes(arrays) == first
    save_arrays(tmp_path / "a.npz", **arrays)
    assert (tmp_path / "a.npz").read_bytes() == first
    raw = sum(a.nbytes for a in arrays.values())
    assert len(first) < raw / 3
    with zipfile.ZipFile(io.BytesIO(first)) as archive:
        assert {i.date_time for i in archive.infolist()} == {(1980, 1, 1, 0, 0, 0)}
        assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in archive.infolist())
    with np.load(tmp_path / "a.npz") as loaded:
        assert np.array_equal(loaded["depth"], arrays["depth"])


# --- messages ---------------------------------------------------------------------------------------


def test_parameter_changes_show_the_path_and_both_values():
    stored = {"mesh": "icosphere(radius=1.0, subdivisions=2)", "lights": [{"color": [1, 1, 1], "position": [7.5, 5, 4.5]}]}
    current = {"mesh": "icosphere(radius=1.0, subdivisions=3)", "lights": [{"position": [7.5, 6, 4.5], "color": [1, 1, 1]}]}
    assert golden.parameter_changes(stored, current) == [
        "lights[0].position[1]: 5 -> 6",
        "mesh: icosphere(radius=1.0, subdivisions=2) -> icosphere(radius=1.0, subdivisions=3)",
    ]
    grown = {"lights": current["lights"] + [{"position": [0, 0, 1], "color": [1, 1, 1]}]}
    (change,) = golden.parameter_changes({"lights": current["lights"]}, grown)
    assert change.startswith("lights: [{") and change.count("position") == 3


def test_golden_diff_names_a_first_and_says_why_ssim_is_missing(tmp_path, capsys, monkeypatch):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    sr.save_png(np.zeros((16, 16, 4), np.float32), a)
    sr.save_png(np.ones((16, 16, 4), np.float32), b)
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *r: None if name == "skimage" else real(name, *r))
    assert golden.ssim_text({"ssim": None}) == "SSIM n/a (needs scikit-image: pip install scikit-image)"
    assert main(["golden", "diff", str(a), str(b)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.index(str(a)) < first.index(str(b))


def test_gl_checks_default_to_the_full_profile():
    assert golden.default_tolerances("gl", [{"backend": "numpy"}]) == golden.TOLERANCE_PROFILES["full"]
    assert golden.default_tolerances(None, [{"backend": "gl"}]) == golden.TOLERANCE_PROFILES["full"]
    assert golden.default_tolerances(None, [{"backend": "numpy"}]) == golden.TOLERANCE_PROFILES["exact"]


def test_assert_matches_golden_hides_its_source_and_gives_the_box(tmp_path):
    from softraster.testing import assert_matches_golden

    reference = np.zeros((20, 30, 4), np.float32)
    path = tmp_path / "g.png"
    sr.save_png(reference, path)
    actual = reference.copy()
    actual[3:6, 10:14] = 1.0
    with pytest.raises(sr.ComparisonError) as error:
        assert_matches_golden(actual, path, save_on_failure=False)
    assert "rows 3..5, columns 10..13" in str(error.value)
    assert "__tracebackhide__" in assert_matches_golden.__code__.co_varnames


# --- the command line ---------------------------------------------------------------------------------


def _parsers(parser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _parsers(sub)


def test_help_has_one_style_and_no_empty_defaults():
    parsers = list(_parsers(cli.build_parser()))
    assert len(parsers) > 8
    for parser in parsers:
        text = parser.format_help()
        assert "(default: None)" not in text and "(default: False)" not in text, parser.prog
        assert not re.search(r"\(default[^)]*\)\s*\(default", text), parser.prog


def test_errors_name_the_whole_subcommand(tmp_path, capsys):
    assert main(["golden", "generate", str(tmp_path / "none.toml"), "--out", str(tmp_path / "g")]) == 2
    assert capsys.readouterr().err.startswith("softraster golden generate: error: ")


def test_meshes_lists_builtins_with_parameters(capsys):
    assert main(["meshes", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    names = {item["name"]: item["parameters"] for item in listing["builtin"]}
    assert names["icosphere"] == {"subdivisions": 3, "radius": 1.0} and set(names) == set(sr.primitives.BUILTIN_MESHES)
    assert any("suzanne.obj" in entry["files"] for entry in listing["search_path"])


def test_load_mesh_and_bare_names_search_the_mesh_path(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", str(MESHES))
    assert sr.load_mesh("suzanne.obj").face_count > 0
    assert main(["render", "suzanne.obj", "-o", "s.png", "--size", "16x16"]) == 0


def test_elapsed_progress_shows_on_a_terminal_after_the_delay():
    from softraster.progress import Elapsed

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    with Elapsed("render x", stream=term, delay=0.0, interval=0.01) as progress:
        progress.stage("writing out.png")
        time.sleep(0.1)
    assert "render x" in term.getvalue()
    quiet = Terminal()
    with Elapsed("render y", stream=quiet, delay=5.0):
        pass
    assert quiet.getvalue() == ""


def test_depth_is_exact_at_the_planes():
    assert sr.depth.window_depth(1.5, 1.5, 20.0) == 0.0 and sr.depth.window_depth(20.0, 1.5, 20.0) == 1.0


def test_demo_folder_is_ignored():
    assert "/demo/" in (REPO / ".gitignore").read_text().split()


# --- the docs' examples run as written -------------------------------------------------------------


def _python_blocks(path: pathlib.Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


DOC_BLOCKS = [(path.name, index, block) for path in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
              for index, block in enumerate(_python_blocks(path))]


@pytest.fixture(scope="module")
def doc_goldens(tmp_path_factory):
    """The golden folder the docs' examples name (tests/goldens, the scene cube_normals)."""
    folder = tmp_path_factory.mktemp("doc_goldens")
    golden.generate([str(SCENES / "cube_normals.toml")], folder)
    return folder


@pytest.mark.parametrize("name, index, block", DOC_BLOCKS, ids=[f"{n}-{i}" for n, i, _ in DOC_BLOCKS])
def test_doc_examples_run(name, index, block, tmp_path, monkeypatch, doc_goldens):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", str(MESHES))
    (tmp_path / "scenes").symlink_to(SCENES)
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "goldens").symlink_to(doc_goldens)
    # the names a fragment of the docs may use without defining them (explain.md's signatures)
    namespace = {"__name__": f"doc_{index}", "scene": load_scene(SCENES / "cube_normals.toml"),
                 "mesh": sr.primitives.icosphere(2), "camera": sr.Camera(), "W": 64, "H": 48, "x": 32, "y": 24,
                 "model": sr.model_matrix(), "lights": [sr.PointLight()], "material": sr.Material()}
    with warnings.catch_warnings():
        warnings.simplefilter("error", sr.SoftrasterWarning)  # an example that draws nothing is broken
        exec(compile(block, f"{name} block {index}", "exec"), namespace)
        for key, value in list(namespace.items()):
            if key.startswith("test_") and callable(value):
                import inspect

                arguments = {}
                if "gl" in inspect.signature(value).parameters:
                    from softraster.gl import gl_context

                    arguments["gl"] = gl_context()
                value(**arguments)
    assert len(DOC_BLOCKS) >= 4


@pytest.mark.parametrize("flags", [["--cull", "front"], ["--rotate", "0", "90", "0"], ["--scale", "2"],
                                   ["--translate", "1", "0", "0"], ["--normalize"]])
def test_one_mesh_overrides_on_a_scene_of_objects_are_refused_not_dropped(tmp_path, capsys, flags):
    out = tmp_path / "z.png"
    assert main(["render", str(SCENES / "zfight_planes.toml"), "-o", str(out), *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"softraster render: error: {flags[0]}: expected no ") and "[[object]]" in err
    assert not out.exists()


@pytest.mark.parametrize("make, name", [
    (lambda v: sr.primitives.icosphere(2, radius=v), "icosphere radius"),
    (lambda v: sr.Material(shininess=v), "material.shininess"),
    (lambda v: sr.depth.linearize(0.5, v, 100.0), "near"),
    (lambda v: sr.compare.checked_scale("--scale", v), "--scale"),
    (lambda v: sr.compare.checked_bound("--ssim-min", "ssim", v), "--ssim-min"),
    (lambda v: sr.transforms.perspective(v, 1.0, 0.1, 10.0), "fov_y"),
])
@pytest.mark.parametrize("value", [10 ** 400, -(10 ** 400), float("nan"), float("inf"), True, np.bool_(False), "1",
                                   None, [1.0]])
def test_every_finite_number_in_a_range_is_checked_by_one_rule(make, name, value):
    """conventions.checked_number serves every "finite number in a range": huge ints (float()
    overflows), NaN, infinities, bools and non-numbers are one-line ParameterErrors naming the
    parameter, never a traceback."""
    with pytest.raises(sr.ParameterError) as caught:
        make(value)
    assert str(caught.value).startswith(f"{name}: expected ")
    assert "\n" not in str(caught.value)


# --- mesh files: the problems a new user reported (the readers' own tests: tests/test_mesh_files.py) ----

_TRIANGLE_OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"
MESH_FILE_PROBLEMS = [
    ("bom.obj", b"\xef\xbb\xbf" + _TRIANGLE_OBJ + b"f 1 2 3\n", None),
    ("eight.obj", b"v 0 0 0 1 2 3 4 5\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
     "eight.obj:1: malformed 'v' record 'v 0 0 0 1 2 3 4 5': 8 values; "
     "expected 3 (x y z), 4 (x y z w), 6 (x y z r g b) or 7 (x y z r g b a)"),
    ("weight.obj", b"v 0 0 0 2\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", None),  # w weighs only curves: ignored
    ("texture.obj", _TRIANGLE_OBJ + b"f 1/1 2/1 3/1\n",
     "texture.obj:4: index 1 out of range for the texture coordinates (0 'vt' records before this line)"),
    ("normal.obj", _TRIANGLE_OBJ + b"f 1//1 2//1 3//1\n",
     "normal.obj:4: index 1 out of range for the normals (0 'vn' records before this line)"),
    ("empty.off", b"", "empty.off: is empty (0 bytes); expected an OFF file"),
    ("gzip.obj", b"\x1f\x8b\x08\x00" + bytes(20),
     "gzip.obj: is gzip-compressed data, not a text OBJ file; decompress it first (gunzip)"),
    ("no_extension", _TRIANGLE_OBJ + b"f 1 2 3\n",
     "no_extension: has no extension, which names no mesh format; expected one of: "),
]


@pytest.mark.parametrize("name, content, message", MESH_FILE_PROBLEMS, ids=[p[0] for p in MESH_FILE_PROBLEMS])
def test_reported_mesh_file_problems_give_one_line_or_the_right_mesh(tmp_path, capsys, name, content, message):
    path = tmp_path / name
    path.write_bytes(content)
    out = tmp_path / "o.png"
    status = main(["render", str(path), "-o", str(out), "--size", "16x16"])
    err = capsys.readouterr().err
    if message is None:
        assert status == 0 and out.exists() and err == "", err
        mesh = sr.load_mesh(path)
        np.testing.assert_array_equal(mesh.positions, TRIANGLE)  # the BOM no longer hides the first vertex
        np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])
        return
    assert status == 2 and not out.exists()
    assert err.startswith(f"softraster render: error: {tmp_path / message}") and err.count("\n") == 1, err
    with pytest.raises(sr.MeshError) as caught:
        sr.load_mesh(path)
    assert type(caught.value) is sr.MeshError and str(caught.value).startswith(str(tmp_path / message))


@pytest.mark.parametrize("make, what", [(lambda folder: "/dev/null", "is a character device, not a regular file"),
                                        (lambda folder: os.mkfifo(folder / "pipe.obj") or folder / "pipe.obj",
                                         "is a named pipe (FIFO), not a regular file")])
def test_a_mesh_that_is_not_a_regular_file_is_named_so(tmp_path, capsys, make, what):
    path = make(tmp_path)
    assert main(["render", str(path), "-o", str(tmp_path / "o.png")]) == 2
    assert capsys.readouterr().err == f"softraster render: error: {path}: {what}; expected a mesh file\n"


def _special_file(folder, kind: str, name: str):
    """A named pipe at folder/name, or a link there to the character device /dev/zero (a reader
    that opens either without asking first blocks, or reads forever)."""
    path = folder / name
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")
    return path


SPECIAL = {"fifo": "is a named pipe (FIFO), not a regular file", "zero": "is a character device, not a regular file"}


@pytest.mark.timeout(60)
@pytest.mark.parametrize("kind", sorted(SPECIAL))
def test_scene_image_npz_and_manifest_files_that_are_not_regular_are_named_so(tmp_path, capsys, kind):
    """Every file softraster reads is asked first whether it is a regular file: a named pipe or a
    device as a scene, an image or an .npz to diff, or a golden manifest gives one line, status 2,
    instead of blocking (a FIFO) or filling the memory (/dev/zero)."""
    what = SPECIAL[kind]
    scene = _special_file(tmp_path, kind, "scene.toml")
    assert main(["render", str(scene), "-o", str(tmp_path / "o.png")]) == 2
    assert capsys.readouterr().err == f"softraster render: error: {scene}: {what}; expected a scene file\n"
    assert not (tmp_path / "o.png").exists()
    sr.save_png(np.ones((4, 4, 4), np.float32), tmp_path / "a.png")
    for name, expected in (("b.png", "an image file"), ("b.npz", "an .npz file")):
        other = _special_file(tmp_path, kind, name)
        assert main(["golden", "diff", str(tmp_path / "a.png"), str(other)]) == 2
        assert capsys.readouterr().err == f"softraster golden diff: error: {other}: {what}; expected {expected}\n"
    folder = tmp_path / "goldens"
    folder.mkdir()
    manifest = _special_file(folder, kind, "manifest.json")
    assert main(["golden", "check", str(folder)]) == 2
    assert capsys.readouterr().err.endswith(f"{manifest}: {what}; expected a golden manifest\n")


@pytest.mark.parametrize("text, reason", [("[" * 100000 + "]" * 100000, "nested too deeply"),
                                          ('{"format": ' + "9" * 5000 + "}", "digits")])
def test_a_manifest_too_deep_or_with_a_huge_integer_is_corrupt_not_a_traceback(tmp_path, capsys, text, reason):
    folder = tmp_path / "goldens"
    folder.mkdir()
    (folder / "manifest.json").write_text(text)
    assert main(["golden", "check", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "corrupt manifest: not valid JSON" in err and reason in err and err.count("\n") == 1, err


def test_golden_diff_never_writes_its_heat_map_over_an_input(tmp_path, capsys):
    sr.save_png(np.ones((4, 4, 4), np.float32), tmp_path / "a.png")
    sr.save_png(np.zeros((4, 4, 4), np.float32), tmp_path / "b.png")
    before = {name: (tmp_path / name).read_bytes() for name in ("a.png", "b.png")}
    (tmp_path / "link.png").symlink_to(tmp_path / "b.png")
    for out, side in (("a.png", "reference"), ("b.png", "candidate"), ("link.png", "candidate")):
        assert main(["golden", "diff", str(tmp_path / "a.png"), str(tmp_path / "b.png"), "--out", str(tmp_path / out)]) == 2
        err = capsys.readouterr().err
        assert f"the heat map would overwrite the {side} it was made from" in err and err.count("\n") == 1, err
    assert {name: (tmp_path / name).read_bytes() for name in ("a.png", "b.png")} == before
    assert main(["golden", "diff", str(tmp_path / "a.png"), str(tmp_path / "b.png"), "--out", str(tmp_path / "h.png")]) == 0  # no bound given
    assert (tmp_path / "h.png").exists()


@pytest.mark.parametrize("value, threads, warning", [
    ("abc", 1, "expected a whole number from 1 to 256; using 1 thread"), ("0", 1, "expected a whole number"),
    ("-2", 1, "expected a whole number"), ("99999", 256, "at most 256; using 256 threads"), ("2", 2, None), ("", 1, None)])
def test_a_bad_softraster_threads_is_named_not_ignored(value, threads, warning):
    """SOFTRASTER_THREADS must be a whole number from 1 to workers.THREADS_MAX (more is capped):
    anything else runs on one thread. The warning names the variable and its value, once, at the
    caller's first render (not at import: ``python -W error -c "import softraster"`` works)."""
    import subprocess
    import sys

    env = {**{k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}, "SOFTRASTER_THREADS": value}
    code = ("import softraster as sr, softraster.workers as w\n"
            "m = sr.primitives.icosphere(1)\n"
            "sr.render(m, sr.Camera(), (16, 16))\n"
            "sr.render(m, sr.Camera(), (16, 16))\n"
            "print(w.THREADS)\n")
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip() == str(threads), run.stderr
    assert "Traceback" not in run.stderr
    if warning is None:
        assert "SOFTRASTER_THREADS" not in run.stderr
    else:
        assert run.stderr.count(f"SOFTRASTER_THREADS={value!r}: {warning}"[:60]) == 1, run.stderr
        assert run.stderr.startswith("<string>:3: SoftrasterWarning"), run.stderr  # the first render's line
    strict = subprocess.run([sys.executable, "-W", "error", "-c", "import softraster"], env=env, capture_output=True,
                            text=True)
    assert strict.returncode == 0, strict.stderr


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_softraster_golden_gives_a_bad_softraster_threads_once_not_as_a_scene_warning(tmp_path, jobs):
    """softraster golden gives SOFTRASTER_THREADS's warning once, before its renders: not once per
    worker process, and not recorded in the manifest as the warning of whichever scene came first."""
    import subprocess
    import sys

    env = {**{k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}, "SOFTRASTER_THREADS": "x"}
    scenes = [str(SCENES / name) for name in ("torus_two_lights.toml", "cube_normals.toml", "blinn_phong.toml")]
    for command in (["generate", *scenes, "--out", str(tmp_path / "g")], ["check", str(tmp_path / "g")]):
        run = subprocess.run([sys.executable, "-m", "softraster", "golden", *command, "--jobs", jobs, "--no-progress"],
                             env=env, capture_output=True, text=True)
        assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
        assert run.stderr.count("SOFTRASTER_THREADS='x'") == 1, run.stderr
    assert "SOFTRASTER_THREADS" not in (tmp_path / "g" / "manifest.json").read_text()


@pytest.mark.parametrize("changes, name", [
    ({"lights": None}, "lights"), ({"lights": 5}, "lights"), ({"lights": []}, "lights"),
    ({"model_params": None}, "model_params"), ({"model_params": {"bogus": 1}}, "model_params"),
    ({"model_params": {"scale": "a"}}, "scale"), ({"mesh": None}, "mesh"), ({"mesh_spec": None}, "mesh_spec"),
    ({"camera": None}, "camera"), ({"bogus": 1}, "Scene.replace(bogus=...)"), ({"size": (0, 4)}, "size"),
    ({"shading": "nope"}, "shading"), ({"depth_format": "unorm8"}, "depth_format"), ({"precision": 64}, "precision"),
])
def test_scene_replace_checks_what_it_changes(changes, name):
    """Scene.replace refuses an unknown field or a bad value with a ParameterError naming it, when
    it is called (not later, as a TypeError deep in render, parameters, fitted or explain)."""
    scene = Scene(mesh=sr.primitives.icosphere(1), mesh_spec=sr.scene.MeshSpec(builtin="icosphere"), size=(16, 16))
    with pytest.raises(sr.ParameterError) as caught:
        scene.replace(**changes)
    assert str(caught.value).startswith(f"{name}: expected"), str(caught.value)
    with pytest.raises(sr.ParameterError, match=r"^Camera.replace\(bogus=...\): expected a field of Camera"):
        scene.camera.replace(bogus=1)
    good = scene.replace(lights=sr.PointLight(position=(1, 2, 3)), model_params={"scale": 2.0})
    assert good.lights == (sr.PointLight(position=(1, 2, 3)),) and good.model_params["scale"] == 2.0
    assert good.model_params["translate"] == (0.0, 0.0, 0.0) and good.render().color.shape == (16, 16, 4)


def test_a_scene_stores_its_background_as_python_floats():
    """A background of numpy scalars or a numpy array was stored as given: parameters() (what the
    golden manifest and --json record) could not be written as JSON. Stored as the Python floats
    of the values given, the same numbers; replace keeps them."""
    import json
    from fractions import Fraction

    spec = sr.scene.MeshSpec(builtin="icosphere")
    for given, stored in [((np.float32(0.5), 0, np.float64(0.1), 1), (0.5, 0.0, 0.1, 1.0)),
                          (np.array([0.25, 0.5, 1.0]), (0.25, 0.5, 1.0)), ([Fraction(1, 4), 0, 0], (0.25, 0.0, 0.0))]:
        scene = Scene(mesh=sr.primitives.icosphere(1), mesh_spec=spec, size=(8, 8), background=given)
        assert scene.background == stored and all(type(v) is float for v in scene.background)
        assert json.loads(json.dumps(scene.parameters()))["background"] == list(stored)
        assert scene.replace(shading="flat").background == stored
    with pytest.raises(sr.ParameterError, match="^background: expected"):
        Scene(mesh=sr.primitives.icosphere(1), mesh_spec=spec, background=(0, 0))


@pytest.mark.parametrize("figure, message", [
    ('panels = [{label = "' + "x" * 10_001 + '"}]', "panel #1: 'label' is 10,001 characters; expected at most 10,000"),
    ('title = "' + "t" * 20_000 + '"\npanels = [{label = "a"}]', "'title' is 20,000 characters"),
    ('caption = "' + "c" * 20_000 + '"\npanels = [{label = "a"}]', "'caption' is 20,000 characters"),
    ('sweep = {parameter = "camera.near", values = [0.5, 1.0], label = "{value:>100000000}"}',
     "'sweep.label' asks for a field 100,000,000 characters wide"),
    ('sweep = {parameter = "camera.near", values = [0.5], label = "{value:>9999}{value:>9999}"}',
     "'sweep.label' for the value 0.5 is 19,998 characters"),
])
def test_figure_texts_longer_than_a_sheet_shows_are_refused_by_name(tmp_path, capsys, figure, message):
    """Titles, captions and panel labels (sweep labels once formatted) of at most 10,000
    characters: longer ones are a SceneError naming the key (Pillow refused a million with a
    traceback, and a format width of 10^8 made a 100 MB string first)."""
    folder = tmp_path / "figs"
    folder.mkdir()
    (folder / "f.toml").write_text('size = [8, 8]\nmesh = {builtin = "icosphere"}\n[figure]\n' + figure + "\n")
    assert main(["figures", "--scenes", str(folder), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert not (tmp_path / "out").exists()


def _arrays(**changes):
    arrays = dict(color=np.zeros((4, 4, 4), np.float32), depth=np.ones((4, 4), np.float32),
                  triangle_id=np.full((4, 4), -1, np.int64), bary=np.zeros((4, 4, 3), np.float32))
    return {**arrays, **changes}


@pytest.mark.parametrize("call, error, start", [
    (lambda: golden.generate(None, "o"), sr.SceneError, "scene files: expected a path or a list of paths"),
    (lambda: golden.find_scene_files([5]), sr.SceneError, "scene file or folder: expected a file path"),
    (lambda: golden.check(None), sr.GoldenError, "golden folder: expected a file path"),
    (lambda: golden.load_arrays(None), sr.GoldenError, ".npz file: expected a file path"),
    (lambda: golden.render_golden(None), sr.ParameterError, "scene: expected a softraster Scene"),
    (lambda: golden.parse_tolerances(["exact"], base="x"), sr.ParameterError, "base: expected a dict"),
    (lambda: golden.framebuffer_from_arrays(_arrays(color=np.zeros((4, 4, 4), "U1"))), sr.GoldenError,
     "arrays: color must be real numbers, got <U1"),
    (lambda: sr.depth.precision_summary(1, 2, step="x"), sr.ParameterError, "step: expected a finite number"),
    (lambda: sr.depth.roundtrip_bound(1.5, 1, 2, dtype="x"), sr.ParameterError, "dtype: expected float32 or float64"),
    (lambda: sr.depth.roundtrip_bound(1.5, 1, 2, dtype=np.int8), sr.ParameterError, "dtype: expected float32"),
    (lambda: sr.orthographic("a", 1, -1, 1, 1, 2), sr.ParameterError, "left: expected a finite number"),
    (lambda: sr.orthographic(float("nan"), 1, -1, 1, 1, 2), sr.ParameterError, "left: expected a finite number"),
    (lambda: sr.orthographic(-1e308, 1e308, -1, 1, 1, 2), sr.ParameterError, "orthographic box: expected sides"),
    (lambda: sr.perspective(45, 1e-308, 1, 2), sr.ParameterError, "aspect: expected a width / height ratio"),
])
def test_library_functions_refuse_bad_arguments_by_name(call, error, start):
    """Bad arguments of the golden, depth and transform functions are softraster errors naming the
    argument, not TypeErrors, KeyErrors or ValueErrors from deep inside (or a silent NaN matrix)."""
    with pytest.raises(error) as caught:
        call()
    assert str(caught.value).startswith(start), str(caught.value)
    assert golden.framebuffer_from_arrays(_arrays()).triangle_id.dtype == np.int64
    assert np.isfinite(sr.orthographic(-1, 1, -1, 1, 1, 2)).all() and np.isfinite(sr.perspective(45, 1.5, 1, 2)).all()


@pytest.mark.parametrize("flags, message", [
    (["--eye", "-1e1", "0", "5"], None), (["--eye", "-2.5E+0", "1e-1", "5"], None),
    (["--background", "-1e39", "0", "0", "1"], "background: expected an RGB or RGBA colour of finite numbers"),
    (["--eye", "-inf", "0", "5"], "--eye: expected finite numbers"),
])
def test_negative_numbers_in_scientific_notation_are_values_not_options(tmp_path, capsys, flags, message):
    """'--eye -1e1 0 5': argparse's own pattern of negative numbers knows only -5 and -.5, and took
    -1e1 for an option ('expected 3 arguments'). A value refused is refused by name, with no
    numpy warning before it."""
    out = tmp_path / "o.png"
    status = main(["render", "icosphere", "-o", str(out), "--size", "16x16", *flags])
    err = capsys.readouterr().err
    if message is None:
        assert status == 0 and out.exists(), err
    else:
        assert status == 2 and err == f"softraster render: error: {message}, got {err.split(', got ')[1]}", err
        assert "RuntimeWarning" not in err and not out.exists()


def test_sizes_with_underscores_or_signs_and_pixels_as_sets_are_refused(tmp_path, capsys):
    """'--size 1_6x16' is not 16x16 (Python's int() reads '1_6' as 16, '+5' as 5), and a pixel
    given as a set has no order to be (column, row)."""
    for text in ("1_6x16", "+5x5", "16x1e1"):
        with pytest.raises(SystemExit) as caught:  # argparse's type error: status 2
            main(["render", "icosphere", "-o", str(tmp_path / "s.png"), "--size", text])
        assert caught.value.code == 2
        assert capsys.readouterr().err == (f"softraster render: error: argument --size: expected WIDTHxHEIGHT "
                                           f"such as 640x480, got {text!r}\n")
    assert not (tmp_path / "s.png").exists()
    from softraster.conventions import validate_pixel

    for pixel in ({1, 2}, frozenset((3, 4)), {1: 2, 3: 4}, b"1,2"):
        with pytest.raises(sr.ParameterError, match="^pixel: expected two whole numbers"):
            validate_pixel(pixel)
    assert validate_pixel((1, 2)) == (1, 2) and validate_pixel(" 3, 4") == (3, 4)


def test_one_figure_that_cannot_be_built_is_one_line(tmp_path, capsys):
    folder = tmp_path / "figs"
    folder.mkdir()
    (folder / "f.toml").write_text('size = [8, 8]\nmesh = {builtin = "icosphere"}\n[figure]\npanels = [{label = 5}]\n')
    assert main(["figures", "--scenes", str(folder), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == f"softraster figures: error: {folder / 'f.toml'}: [figure] panel #1: 'label' must be a string, got 5\n", err
    (folder / "g.toml").write_text('size = [8, 8]\nmesh = {builtin = "icosphere"}\n[figure]\npanels = [{label = 6}]\n')
    assert main(["figures", "--scenes", str(folder), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("softraster figures: error: 2 figure(s) cannot be built:\n  ") and err.count("\n") == 3, err


def _png_header_only(width: int, height: int) -> bytes:
    """A PNG of a width x height 8-bit gray image whose pixel data is missing (an empty IDAT):
    enough for Pillow to read the size (and refuse a decompression bomb) on opening."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b""))


@pytest.mark.parametrize("side", [10_000, 30_000])  # 10^8 pixels: Pillow's warning; 9 x 10^8: its error
def test_an_image_too_large_to_read_is_named_not_a_pillow_traceback(tmp_path, capsys, side):
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(_png_header_only(side, side))
    with pytest.raises(sr.OutputError, match=f"^{re.escape(str(bomb))}: an image too large to read"):
        read_png(bomb)
    assert main(["golden", "diff", str(bomb), str(bomb)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"softraster golden diff: error: {bomb}: an image too large to read") and err.count("\n") == 1


@pytest.mark.parametrize("call, name", [
    (lambda: sr.render(sr.primitives.icosphere(1), sr.Camera(), size=(10 ** 400, 4)), "size"),
    (lambda: sr.Material(ambient=10 ** 400), "material.ambient"), (lambda: sr.Material(specular=10 ** 400), "material.specular"),
    (lambda: sr.PointLight(color=10 ** 400), "light.color"), (lambda: sr.PointLight(position=(10 ** 400, 0, 0)), "light.position"),
    (lambda: sr.render(sr.primitives.icosphere(1), sr.Camera(), size=(4, 4), background=(10 ** 400, 0, 0)), "background"),
])
def test_integers_beyond_float_are_refused_by_name(call, name):
    """Python ints beyond float64's range: numpy's conversion raises OverflowError, which the
    checks now read as what it is, a number out of range."""
    with pytest.raises(sr.ParameterError, match=f"^{re.escape(name)}: expected"):
        call()


@pytest.mark.parametrize("radius", ["1", 10 ** 400, float("nan"), float("inf"), -1, 0, True])
def test_normalized_refuses_a_radius_that_is_not_a_positive_number(radius):
    with pytest.raises(sr.ParameterError, match="^radius: expected a finite number > 0"):
        sr.primitives.icosphere(1).normalized(radius)


def test_normalizing_a_mesh_of_subnormal_extent_is_a_mesh_error():
    with pytest.raises(sr.MeshError, match="too small to scale to radius 1"):
        sr.Mesh(np.eye(3) * 1e-320, [[0, 1, 2]]).normalized()
    assert np.abs(sr.primitives.icosphere(1).normalized(2.0).positions).max() == pytest.approx(2.0)


@pytest.mark.parametrize("entry", ["render", "render-gl", "reference", "explain"])
def test_huge_vertices_give_softraster_warnings_not_numpy_ones(entry):
    """Vertices near 1e30 (and 1e308) overflow in the transforms: the clipper drops or keeps their
    triangles and softraster warns as it does, without numpy's RuntimeWarning, from every entry."""
    if entry == "render-gl":
        pytest.importorskip("moderngl")
    calls = {"render": lambda m: sr.render(m, sr.Camera(), (8, 8)),
             "render-gl": lambda m: sr.render(m, sr.Camera(), (8, 8), backend="gl"),
             "reference": lambda m: sr.reference.render(m, sr.Camera(), (8, 8)),
             "explain": lambda m: sr.explain_pixel(m, (4, 4), camera=sr.Camera(), size=(8, 8))}
    for far in (1e30, 1e308):
        mesh = sr.Mesh([[0, 0, 0], [far, 0, 0], [0, far, 0]], [[0, 1, 2]])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sr.SoftrasterWarning)
            warnings.simplefilter("error", RuntimeWarning)
            try:
                calls[entry](mesh)
            except sr.GLUnavailableError:
                if os.environ.get("CI"):
                    raise
                pytest.skip("no OpenGL")


def test_compare_framebuffers_takes_framebuffers_of_consistent_shapes():
    from softraster.compare import compare_framebuffers

    fb = sr.render(sr.primitives.icosphere(1), sr.Camera(), (5, 4))
    for reference, candidate, name in ((fb, "x", "candidate"), (None, fb, "reference"), (fb, np.zeros((4, 5)), "candidate")):
        with pytest.raises(sr.ParameterError, match=f"^{name}: expected a softraster Framebuffer"):
            compare_framebuffers(reference, candidate)
    with pytest.raises(sr.ParameterError, match=r"^framebuffer\.triangle_id: expected an \(H, W\) numpy array"):
        sr.Framebuffer(fb.color, fb.depth, np.zeros((1, 1), np.int64), fb.bary)  # would broadcast in the comparison
    with pytest.raises(sr.ParameterError, match=r"^candidate: expected a framebuffer of size \(5, 4\)"):
        compare_framebuffers(fb, sr.render(sr.primitives.icosphere(1), sr.Camera(), (4, 5)))
    assert compare_framebuffers(fb, fb)["coverage_mismatches"] == 0


def test_combine_difference_image_and_to_unorm8_take_bad_input_without_bare_errors():
    from softraster.compare import difference_image
    from softraster.image_io import to_unorm8
    from softraster.objects import combine

    mesh = sr.primitives.icosphere(1)
    for value in ((), [], None, [mesh], mesh):
        with pytest.raises(sr.ParameterError):
            combine(value)
    assert combine([sr.Object(mesh)]).faces.shape == mesh.faces.shape
    for reference, candidate in ((np.zeros((4, 4, 4)), np.zeros((3, 4, 4))), (np.zeros(3), np.zeros(3)), ("x", "y")):
        with pytest.raises(sr.ParameterError):
            difference_image(reference, candidate)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # beyond float32: clamped, without numpy's overflow warning
        assert (to_unorm8(np.full((1, 1, 4), 1e300)) == 255).all() and (to_unorm8(np.full((1, 1, 4), -1e300)) == 0).all()


@pytest.mark.parametrize("argv, hint", [
    (["rendr", "cube"], "did you mean 'render'?"),
    (["Render", "cube"], "did you mean 'render'?"),
    (["golden", "generat", "x.toml"], "did you mean 'generate'?"),
    (["render", "cube", "--cull", "bakc"], "did you mean 'back'?"),
    (["render", "cube", "--shadng", "phong"], "unrecognized arguments: --shadng phong; did you mean '--shading'?"),
    (["explain", "cube", "--pixel", "1,1", "--jsno"], "did you mean '--json'?"),
    (["render", "icosphre"], "did you mean 'icosphere'?"),
    (["render", "Cube:size=2"], "did you mean 'cube:size=2'?"),
    (["render", "cube", "--shading", "Phong"], "(did you mean 'phong'?)"),
])
def test_a_misspelt_name_gets_the_closest_one(argv, hint, capsys):
    """Subcommands, choices, options, built-in meshes and shadings name the closest valid one,
    letter case ignored (errors.closest_name): they were listed, or only 'unrecognized'."""
    try:
        status = main(argv)
    except SystemExit as exit:  # argparse's own errors (cli.Parser.error, one line)
        status = exit.code
    assert status == 2
    err = capsys.readouterr().err
    assert hint in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


def test_a_misspelt_mesh_file_gets_the_closest_of_the_search_path(tmp_path, monkeypatch, capsys):
    (tmp_path / "suzanne.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", str(tmp_path))
    assert main(["render", "Suzane.obj", "-o", str(tmp_path / "x.png")]) == 2
    assert "no such mesh file" in (err := capsys.readouterr().err) and err.rstrip().endswith("did you mean 'suzanne.obj'?")
    assert main(["render", "zzz.obj", "-o", str(tmp_path / "x.png")]) == 2
    assert "did you mean" not in capsys.readouterr().err  # nothing close: no guess


def test_the_nothing_covered_warning_shows_the_camera_numbers_it_was_given():
    """fov_y 179.9999 was shown as 180 (6 digits), the value the open interval refuses."""
    with pytest.warns(sr.SoftrasterWarning, match=r"near 1\.5, far 20, fov_y 179\.9999 "):
        sr.render(sr.primitives.cube(), sr.Camera(fov_y=179.9999), (16, 16))


@pytest.mark.parametrize("argv, background", [
    (["--background", "1", "0", "0", "cube"], (1.0, 0.0, 0.0, 1.0)),  # RGB, as a scene file's [r, g, b]
    (["--background", "0", "0.5", "1", "0.25", "cube"], (0.0, 0.5, 1.0, 0.25)),
    (["cube", "--background", "-0", "1e-1", "0"], (0.0, 0.1, 0.0, 1.0)),
])
def test_background_takes_rgb_or_rgba_and_leaves_the_source_alone(tmp_path, argv, background):
    """--background took exactly 4 numbers (RGB was 'expected 4 arguments', where sr.render and
    scene files take 3); with a run of 3 or 4 the source after it is still the source."""
    out = tmp_path / "b.npz"
    assert main(["render", *argv, "--size", "8x8", "-o", str(tmp_path / "b.png"), "--save-arrays", str(out)]) == 0
    with np.load(out) as arrays:
        assert tuple(arrays["color"][0, 0]) == pytest.approx(background)  # a corner pixel is background


@pytest.mark.parametrize("values, message", [(["1", "0"], "expected 3 or 4 numbers (R G B, or R G B A), got '1 0'"),
                                            (["1", "0", "0", "0", "0"], "expected 3 or 4 numbers"),
                                            ([], "expected one argument")])
def test_background_of_another_count_is_refused_by_name(tmp_path, capsys, values, message):
    with pytest.raises(SystemExit) as caught:
        main(["render", "cube", "--background", *values, "-o", str(tmp_path / "b.png")])
    err = capsys.readouterr().err
    assert caught.value.code == 2 and f"argument --background: {message}" in err, err
    assert not (tmp_path / "b.png").exists()


@pytest.mark.parametrize("argv", [["--backg", "1", "0", "0", "cube"], ["cube", "--background", "1,0,0"],
                                  ["cube", "--background", "1 0 0"], ["cube", "--background=1 0 0 1"]])
def test_background_abbreviated_or_as_one_token(tmp_path, argv):
    """An abbreviation argparse takes ('--backg') and one token ('1,0,0', '1 0 0') are the same
    colour: the run of numbers is joined by the parser that has the option (cli.join_number_runs)."""
    out = tmp_path / "b.npz"
    assert main(["render", *argv, "--size", "8x8", "-o", str(tmp_path / "b.png"), "--save-arrays", str(out)]) == 0
    with np.load(out) as arrays:
        assert tuple(arrays["color"][0, 0]) == (1.0, 0.0, 0.0, 1.0)


def test_numbers_after_an_option_of_another_subcommand_are_left_as_given(capsys):
    assert main(["meshes", "--background", "1", "0", "0"]) == 2
    assert capsys.readouterr().err.strip() == "softraster meshes: error: unrecognized arguments: --background 1 0 0"
    with pytest.raises(SystemExit):  # '--back' names --backend and --background: argparse's own refusal
        main(["render", "cube", "--back", "1", "0", "0"])
    assert "ambiguous option: --back could match --backend, --background" in capsys.readouterr().err


def test_an_unreadable_folder_of_the_search_path_lists_no_files(tmp_path, monkeypatch, capsys):
    """The did-you-mean of a missing mesh file lists the search path's folders: one that cannot be
    read raised PermissionError out of the command (a traceback) instead of the missing file's error."""
    import softraster.mesh as M

    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.listdir
    monkeypatch.setattr(M.os, "listdir", lambda path: (_ for _ in ()).throw(PermissionError(13, "denied", path))
                        if os.path.samefile(path, locked) else real(path))
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", str(locked))
    assert main(["render", "suzane.obj", "-o", str(tmp_path / "x.png")]) == 2
    assert "no such mesh file" in capsys.readouterr().err
    assert M.search_path_mesh_files(None) == [{"folder": str(locked), "exists": True, "files": []}]
