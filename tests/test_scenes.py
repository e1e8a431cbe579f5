"""Scene files: every file of scenes/ renders; the loader's errors for bad input name the key,
the file and a close match; meshes are searched where the docs say."""

from __future__ import annotations

import glob
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import softraster as sr
from softraster import scene as scene_module
from softraster.cli import main
from softraster.figures import load_figure
from softraster.image_io import read_png
from softraster.scene import load_scene, merge_scene_data, mesh_search_path, set_scene_parameter

REPO = pathlib.Path(__file__).resolve().parent.parent
SCENES = sorted(glob.glob(str(REPO / "scenes" / "*.toml")))
BUILTIN_ONLY = ["lowpoly_shading", "blinn_phong", "torus_two_lights", "icosphere_flat", "cube_normals"]


def load_or_skip(path):
    """Load a scene; skip (not fail) when it needs a mesh of ../shared/meshes that is absent."""
    try:
        return load_scene(path)
    except sr.SceneError as error:
        if "not found; searched" in str(error):
            pytest.skip(f"mesh not available: {error}")
        raise


def write(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


PROBE = """import os

import pytest
from hypothesis import settings


def test_needs_a_mesh():
    pytest.skip("spot_triangulated.obj not found")


@pytest.mark.xfail(reason="a known bug", strict=True)
def test_known_bug():
    assert False


def test_hypothesis_profile():
    if os.environ["CI"] == "true":  # (recent Hypothesis versions load a "ci" profile of their own
        assert settings().derandomize and settings().database is None  # whenever CI is set at all)
"""


@pytest.mark.parametrize("ci", ["true", "false"])
def test_no_test_skips_in_ci(tmp_path, ci):
    """tests/conftest.py under CI=true: a skip (here: a missing mesh, as load_or_skip does) is a
    failure naming the reason, an xfail stays an xfail, Hypothesis is derandomized. CI=false is no CI."""
    shutil.copy(REPO / "tests" / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_probe.py").write_text(PROBE)
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rA", str(tmp_path)],
                            cwd=tmp_path, env={**os.environ, "CI": ci}, capture_output=True, text=True, timeout=120)
    out = result.stdout + result.stderr
    if ci == "true":
        assert result.returncode == 1, out
        assert "1 failed, 1 passed, 1 xfailed" in out, out
        assert "tests must not skip in CI" in out and "spot_triangulated.obj not found" in out
    else:
        assert result.returncode == 0, out
        assert "1 passed, 1 skipped, 1 xfailed" in out, out


# --- every scene renders ---------------------------------------------------------------------


def test_scenes_folder_has_the_report_figures_and_builtin_scenes():
    names = {pathlib.Path(p).stem for p in SCENES}
    for prefix in ("fig01", "fig02", "fig03", "fig04", "fig07", "fig08", "fig09", "fig10", "fig11"):
        assert any(n.startswith(prefix) for n in names), prefix
    assert set(BUILTIN_ONLY) <= names


@pytest.mark.parametrize("path", SCENES, ids=[pathlib.Path(p).stem for p in SCENES])
def test_every_scene_renders(path):
    scene = load_or_skip(path)
    width, height = scene.size
    small = scene.replace(size=(max(8, width // 4), max(8, height // 4)))
    with np.errstate(all="raise"):
        fb = small.render()
    assert fb.color.shape == (small.size[1], small.size[0], 4)
    assert np.all(np.isfinite(fb.color))
    assert fb.coverage.mean() > 0.02, "the object should be in view"
    drawn = fb.color[fb.coverage][:, :3]
    assert drawn.min() >= 0.0 and drawn.max() > 0.05
    if scene.shading in ("depth", "linear_depth"):
        assert drawn.max() <= 1.0


@pytest.mark.parametrize("name", BUILTIN_ONLY)
def test_builtin_scenes_need_no_mesh_file(name, monkeypatch):
    monkeypatch.setattr(sr.mesh, "DEFAULT_MESH_FOLDER", pathlib.Path("/nonexistent"))  # the search rule lives in mesh.py
    monkeypatch.delenv(scene_module.MESH_PATH_VARIABLE, raising=False)
    scene = load_scene(REPO / "scenes" / f"{name}.toml")
    assert scene.mesh_path is None and scene.mesh_spec.builtin is not None


def test_render_command_renders_a_scene_file(tmp_path, capsys):
    out = tmp_path / "torus.png"
    assert main(["render", str(REPO / "scenes" / "torus_two_lights.toml"), "-o", str(out), "--size", "80x60"]) == 0
    image = read_png(out)
    assert image.shape[:2] == (60, 80)
    assert "torus_two_lights" in capsys.readouterr().out
    # the two lights of the file are used: overriding them with one changes the image
    out2 = tmp_path / "one_light.png"
    assert main(["render", str(REPO / "scenes" / "torus_two_lights.toml"), "-o", str(out2), "--size", "80x60",
                 "--light", "7.5", "5", "4.5"]) == 0
    assert not np.array_equal(read_png(out2), image)


def test_scene_values_reach_the_scene():
    scene = load_scene(REPO / "scenes" / "torus_two_lights.toml")
    assert scene.size == (320, 240) and scene.shading == "phong"
    assert [l.position for l in scene.lights] == [(7.5, 5.0, 4.5), (-6.0, -2.0, 3.0)]
    assert scene.lights[1].color == (0.15, 0.2, 0.4)
    assert scene.material.diffuse == (0.85, 0.5, 0.2) and scene.material.shininess == 40.0
    assert scene.model_params["rotate_deg"] == (55.0, 0.0, 20.0)


# --- mesh search -------------------------------------------------------------------------------


TRIANGLE_OBJ = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n"


def test_mesh_found_beside_the_scene_then_in_the_mesh_path(tmp_path, monkeypatch):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "tri.obj").write_text(TRIANGLE_OBJ)
    scene_path = write(tmp_path, '[mesh]\nfile = "tri.obj"\n')
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", os.pathsep.join([str(tmp_path / "empty"), str(meshes)]))
    scene = load_scene(scene_path)
    assert scene.mesh_path == str(meshes / "tri.obj") and scene.mesh.face_count == 1
    (tmp_path / "tri.obj").write_text(TRIANGLE_OBJ + "v 0 0 1\nf 1 2 4\n")  # beside the scene wins
    assert load_scene(scene_path).mesh.face_count == 2


def test_missing_mesh_error_names_every_place_searched(tmp_path, monkeypatch):
    scene_path = write(tmp_path, '[mesh]\nfile = "nowhere.obj"\n')
    first, second = tmp_path / "a", tmp_path / "b"
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", os.pathsep.join([str(first), str(second)]))
    with pytest.raises(sr.SceneError) as error:
        load_scene(scene_path)
    message = str(error.value)
    assert str(scene_path) in message and "nowhere.obj" in message
    for folder in (tmp_path, first, second):
        assert str(folder / "nowhere.obj") in message


def test_mesh_path_defaults_to_the_shared_meshes_folder(tmp_path, monkeypatch):
    shared = tmp_path / "shared_meshes"
    shared.mkdir()
    (shared / "tri.obj").write_text(TRIANGLE_OBJ)
    monkeypatch.setattr(sr.mesh, "DEFAULT_MESH_FOLDER", shared)  # the search rule lives in mesh.py
    monkeypatch.delenv("SOFTRASTER_MESH_PATH", raising=False)
    assert mesh_search_path(str(tmp_path / "s")) == [str(tmp_path / "s"), str(shared)]
    scene_path = write(tmp_path, '[mesh]\nfile = "tri.obj"\n')
    assert load_scene(scene_path).mesh_path == str(shared / "tri.obj")
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", str(tmp_path / "other"))  # the variable replaces it
    assert mesh_search_path(None) == [str(tmp_path / "other")]
    with pytest.raises(sr.SceneError, match="searched"):
        load_scene(scene_path)


def test_default_mesh_folder_is_beside_the_repository():
    assert scene_module.DEFAULT_MESH_FOLDER == REPO.parent / "shared" / "meshes"


# --- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize("text, key, close", [
    ('shadng = "flat"\n[mesh]\nbuiltin = "cube"\n', "shadng", "shading"),
    ('[mesh]\nbuiltin = "cube"\n[camera]\nfovy = 30\n', "fovy", "fov_y"),
    ('[mesh]\nbuiltin = "cube"\n[[light]]\npositon = [1, 2, 3]\n', "positon", "position"),
    ('[mesh]\nbuiltin = "cube"\n[material]\nshinyness = 3\n', "shinyness", "shininess"),
    ('[mesh]\nbuiltin = "icosphere"\nsubdivision = 2\n', "subdivision", "subdivisions"),
    ('[mesh]\nfile = "x.obj"\nnormalise = true\n', "normalise", "normalize"),
    ('[mesh]\nbuiltin = "cube"\n[model]\nrotate = [0, 1, 0]\n', "rotate", "rotate_deg"),
])
def test_unknown_keys_name_the_key_the_file_and_a_close_match(tmp_path, text, key, close):
    path = write(tmp_path, text)
    with pytest.raises(sr.SceneError) as error:
        load_scene(path)
    message = str(error.value)
    assert str(path) in message and f"'{key}'" in message and f"did you mean '{close}'" in message


@pytest.mark.parametrize("text, fragment", [
    ('[mesh]\nbuiltin = "cube"\n[camera]\neye = [0, 0]\n', "camera.eye' must be a list of 3 numbers"),
    ('[mesh]\nbuiltin = "cube"\n[camera]\neye = [0, "a", 5]\n', "camera.eye"),
    ('size = "big"\n[mesh]\nbuiltin = "cube"\n', "'size' must be a list of 2 numbers"),
    ('size = [64, 64, 3]\n[mesh]\nbuiltin = "cube"\n', "'size' must be a list of 2 numbers"),
    ('background = [1, 0]\n[mesh]\nbuiltin = "cube"\n', "background"),
    ('[mesh]\nbuiltin = "cube"\n[material]\nshininess = "shiny"\n', "material.shininess"),
    ('[mesh]\nbuiltin = "cube"\n[material]\ndiffuse = [0.5, 0.5]\n', "material.diffuse"),
    ('[mesh]\nbuiltin = "cube"\nnormalize = "yes"\n', "mesh.normalize"),
    ('[mesh]\nbuiltin = 3\n', "mesh.builtin"),
    ('[mesh]\nbuiltin = "sphere"\n', "did you mean"),
    ('[mesh]\nbuiltin = "icosphere"\nsubdivisions = "many"\n', "subdivisions"),
    ('mesh = "cube"\n', "'mesh' must be a table"),
    ('size = [64, 64]\n', "[mesh] table"),
    ('[mesh]\nbuiltin = "cube"\nfile = "a.obj"\n', "exactly one of"),
    ('shading = "toon"\n[mesh]\nbuiltin = "cube"\n', "shading"),
    ('cull = "sideways"\n[mesh]\nbuiltin = "cube"\n', "cull"),
    ('light = 3\n[mesh]\nbuiltin = "cube"\n', "[[light]]"),
    ('[mesh]\nbuiltin = "cube"\n[camera]\nnear = 5\nfar = 2\n', "far"),
    ('[mesh]\nbuiltin = "cube"\n[model]\nscale = 0\n', "scale"),
    ('name = 3\n[mesh]\nbuiltin = "cube"\n', "'name' must be a string"),
    ('name = ""\n[mesh]\nbuiltin = "cube"\n', "'name' must be a string that is not empty"),  # golden's listing was blank
    # a top-level key written below a table header is TOML's key of that table: the message says how to mend it
    ('[mesh]\nbuiltin = "cube"\ndepth_mode = "reversed"\n', "('depth_mode' is a top-level key: in TOML a key written "
                                                            "below a [table] header belongs to that table; move it above"),
    ('[camera]\nfov_y = 30\nshading = "flat"\n[mesh]\nbuiltin = "cube"\n', "unknown key 'shading' in [camera]; known "
                                                                           "keys: eye, far, fov_y, near, target, up ('shading' is a top-level key"),
    ('name = "  "\n[mesh]\nbuiltin = "cube"\n', "'name' must be a string that is not empty"),
    ('[mesh]\nbuiltin = "cube"\n[material]\nshininess = -4.0\n', "material.shininess: expected a finite number >= 0"),
    ('[mesh]\nbuiltin = "cube"\n[material]\nmodel = "toon"\n', "material.model"),
    ('[mesh]\nbuiltin = "cube"\n[[light]]\nposition = [inf, 0, 0]\n', "light.position: expected 3 finite numbers"),
    ('[mesh]\nbuiltin = "cube"\n[[light]]\nposition = [0, nan, 0]\n', "light.position: expected 3 finite numbers"),
    ('[mesh]\nbuiltin = "cube"\n[[light]]\ncolor = -1.0\n', "light.color"),
    ('[mesh]\nbuiltin = "cube"\n[[light]]\nposition = [1, 2]\n', "'light.position' must be a list of 3 numbers"),
    ('[mesh\nbuiltin = "cube"\n', "not valid TOML"),
])
def test_bad_values_are_scene_errors_naming_the_file(tmp_path, text, fragment):
    path = write(tmp_path, text)
    with pytest.raises(sr.SceneError) as error:
        load_scene(path)
    assert str(path) in str(error.value)
    assert fragment in str(error.value)


def test_missing_scene_file_and_folder(tmp_path):
    with pytest.raises(sr.SceneError, match="no such scene file"):
        load_scene(tmp_path / "absent.toml")
    folder = tmp_path / "dir.toml"
    folder.mkdir()
    with pytest.raises(sr.SceneError, match="folder"):
        load_scene(folder)


def test_cli_reports_scene_errors_in_one_line(tmp_path, capsys):
    path = write(tmp_path, '[mesh]\nbuiltin = "cube"\n[camera]\nfovy = 30\n')
    assert main(["render", str(path), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fovy" in err and "fov_y" in err
    assert not (tmp_path / "x.png").exists()


# --- the [figure] table --------------------------------------------------------------------------

BASE = '[mesh]\nbuiltin = "icosphere"\nsubdivisions = 1\n'


@pytest.mark.parametrize("figure, fragment", [
    ('[figure]\ntitle = "t"\n', "needs 'panels'"),
    ('[figure]\npanel = [{ shading = "flat" }]\n', "did you mean 'panels'"),
    ('[figure]\npanels = []\n', "non-empty list"),
    ('[figure]\npanels = [{ shadin = "flat" }]\n', "'shadin' in [figure] panel #1; did you mean 'shading'"),
    ('[figure]\npanels = [{ label = 3 }]\n', "'label' must be a string"),
    ('[figure]\npanels = [{ camera = { fovy = 3 } }]\n', "'fovy' in [camera] of [figure] panel #1; did you mean 'fov_y'"),
    ('[figure]\npanels = [{ camera = 3 }]\n', "'camera' must be a table"),
    ('[figure]\npanels = [{ name = "x" }]\n', "unknown key 'name'"),
    ('[figure]\ncolumns = 0\npanels = [{}]\n', "'columns' must be an integer >= 1"),
    ('[figure]\ntitle = 3\npanels = [{}]\n', "'title' must be a string"),
    ('[figure]\nsweep = { parameter = "camera.fovy", values = [1] }\n', "unknown key 'fovy' in [camera]; did you mean 'fov_y'"),
    ('[figure]\nsweep = { parameter = "camra.fov_y", values = [1] }\n', "unknown key 'camra'; did you mean 'camera'"),
    ('[figure]\nsweep = { parameter = "camera", values = [1] }\n', "must be 'table.key'"),
    ('[figure]\nsweep = { parameter = "size.x", values = [1] }\n', "is a value, not a table"),
    ('[figure]\nsweep = { parameter = "shading" }\n', "needs 'parameter' and 'values'"),
    ('[figure]\nsweep = { parameter = "shading", values = [] }\n', "non-empty list"),
    ('[figure]\nsweep = { parameter = "shading", values = ["flat"], label = "{valeu}" }\n', "cannot format"),
    ('[figure]\nsweep = { parameter = "shading", values = ["flat"], lable = "x" }\n', "did you mean 'label'"),
    ('figure = 3\n', "'figure' must be a table"),
])
def test_figure_table_is_validated(tmp_path, figure, fragment):
    path = write(tmp_path, BASE + figure if figure.startswith("[") else figure + BASE)
    with pytest.raises(sr.SceneError) as error:
        load_scene(path)
    assert str(path) in str(error.value) and fragment in str(error.value)


@pytest.mark.parametrize("figure, fragment", [
    ('[figure]\npanels = [{ label = "ok" }, { label = "bad", camera = { near = 30.0 } }]\n', "panel #2 (bad)"),
    ('[figure]\nsweep = { parameter = "camera.fov_y", values = [30, 200] }\n', "fov_y"),
    ('[figure]\nsweep = { parameter = "shading", values = ["flat", "toon"] }\n', "shading"),
    ('[figure]\npanels = [{ mesh = { builtin = "icosphere", subdivision = 2 } }]\n', "did you mean 'subdivisions'"),
])
def test_figure_panels_are_validated_like_scene_files(tmp_path, figure, fragment):
    path = write(tmp_path, BASE + figure)
    load_scene(path)  # the base scene itself is fine
    with pytest.raises(sr.SceneError) as error:
        load_figure(path)
    assert str(path) in str(error.value) and fragment in str(error.value)


def test_panel_overrides_merge_tables_but_replace_mesh_and_lights():
    base = {"mesh": {"builtin": "torus", "minor_radius": 0.3}, "camera": {"eye": [0, 0, 5], "near": 1.5},
            "light": [{"position": [1, 2, 3]}, {"position": [4, 5, 6]}]}
    merged = merge_scene_data(base, {"label": "x", "mesh": {"builtin": "cube"}, "camera": {"near": 2.0},
                                     "light": [{"position": [0, 0, 9]}]})
    assert merged == {"mesh": {"builtin": "cube"}, "camera": {"eye": [0, 0, 5], "near": 2.0},
                      "light": [{"position": [0, 0, 9]}]}
    assert base["camera"] == {"eye": [0, 0, 5], "near": 1.5}  # unchanged
    swept = set_scene_parameter(base, "light.position", [9, 9, 9])
    assert [l["position"] for l in swept["light"]] == [[9, 9, 9], [9, 9, 9]]
    assert set_scene_parameter({}, "light.color", 0.5) == {"light": [{"color": 0.5}]}
    assert set_scene_parameter(base, "camera.fov_y", 30)["camera"] == {"eye": [0, 0, 5], "near": 1.5, "fov_y": 30}
    assert set_scene_parameter(base, "size", [10, 20])["size"] == [10, 20]


# --- a Scene made in code: every field checked when it is made -----------------------------------

MESH = sr.primitives.icosphere(1)
SPEC = scene_module.MeshSpec(builtin="icosphere", parameters={"subdivisions": 1})


def _scene(**fields):
    return scene_module.Scene(**{"mesh": MESH, "mesh_spec": SPEC, "size": (8, 8), **fields})


@pytest.mark.parametrize("fields, name", [
    ({"model_params": {"foo": 1}}, "model_params"), ({"model_params": 3}, "model_params"),
    ({"model_params": {"scale": "x"}}, "scale"), ({"name": 3}, "name"), ({"mesh_spec": "x"}, "mesh_spec"),
    ({"mesh": "x"}, "mesh"), ({"figure": "x"}, "figure"), ({"camera": "x"}, "camera"), ({"lights": "x"}, "lights"),
    ({"lights": None}, "lights"), ({"material": "x"}, "material"), ({"material": None}, "material"),
    ({"path": 3}, "path"), ({"mesh_path": b"x"}, "mesh_path"), ({"background": (True, False, 0, 1)}, "background"),
    ({"objects": "x"}, "objects"), ({"object_specs": ({"mesh": SPEC, "model": {}},)}, "object_specs"),
    ({"objects": (sr.Object(MESH),), "object_specs": "x"}, "object_specs"),
    ({"objects": (sr.Object(MESH),), "object_specs": ({"mesh": SPEC, "model": {}},) * 2}, "object_specs"),
])
def test_a_scene_made_in_code_checks_its_fields(fields, name):
    """Scene(...) refuses a bad field when it is made, naming it (model_params with its keys), not
    later as a TypeError in Scene.model, an AttributeError in parameters() or fitted()."""
    with pytest.raises(sr.ParameterError) as caught:
        _scene(**fields)
    assert str(caught.value).startswith(f"{name}: expected"), str(caught.value)
    if fields == {"model_params": {"foo": 1}}:
        assert "translate, rotate_deg, scale" in str(caught.value)


def test_a_scene_made_in_code_is_stored_in_its_full_forms():
    scene = _scene(model_params={"scale": 2.0}, lights=sr.PointLight(position=(1, 2, 3)), objects=[sr.Object(MESH)])
    assert scene.model_params == {"translate": (0.0, 0.0, 0.0), "rotate_deg": (0.0, 0.0, 0.0), "scale": 2.0}
    assert scene.lights == (sr.PointLight(position=(1, 2, 3)),)
    assert isinstance(scene.objects, tuple) and scene.objects[0].mesh is MESH
    described = scene.parameters()["objects"][0]  # objects made in code: no specs, described by themselves
    assert described["mesh"] == MESH.name and described["model"] == {"matrix": np.eye(4).tolist()}
    assert scene.fitted().render().info["objects"] == 1


def test_scene_replace_of_the_objects_drops_the_specs_of_the_old_ones(tmp_path):
    path = write(tmp_path, '[[object]]\n[object.mesh]\nbuiltin = "cube"\n\n[[object]]\n[object.mesh]\nbuiltin = "icosphere"\n')
    scene = load_scene(path)
    assert [o["mesh"] for o in scene.parameters()["objects"]] == ["cube()", "icosphere()"]
    three = scene.replace(objects=list(scene.objects) + [sr.Object(MESH)])
    assert three.object_specs is None and len(three.parameters()["objects"]) == 3  # not 2, zipped with the old specs
    assert scene.replace(size=(8, 8)).object_specs == scene.object_specs


@pytest.mark.parametrize("fields, name", [({"parameters": {"radius": 2}}, "mesh_spec.parameters"),  # none: in code
                                          ({"file": "a.obj", "builtin": "cube"}, "mesh_spec"),
                                          ({"builtin": 3}, "mesh_spec.builtin"), ({"file": b"a.obj"}, "mesh_spec.file"),
                                          ({"builtin": "cube", "parameters": "x"}, "mesh_spec.parameters"),
                                          ({"builtin": "cube", "normalize": "yes"}, "mesh_spec.normalize")])
def test_a_mesh_spec_checks_its_fields(fields, name):
    with pytest.raises(sr.ParameterError) as caught:
        scene_module.MeshSpec(**fields)
    assert str(caught.value).startswith(f"{name}: expected"), str(caught.value)


def test_the_scene_helpers_check_their_arguments():
    camera = sr.Camera()
    for call, words in [
        (lambda: scene_module.fit_camera("x", MESH), "camera: expected a softraster.Camera"),
        (lambda: scene_module.fit_camera(camera, "x"), "mesh: expected a softraster.Mesh"),
        (lambda: scene_module.fit_camera(camera, MESH, (8, 8), "x"), "model: expected a finite 4x4 matrix"),
        (lambda: scene_module.fit_camera(camera, MESH, (8, 8), np.eye(3)), "model: expected a finite 4x4 matrix"),
        (lambda: scene_module.fit_camera(camera, MESH, (8, 8), np.full((4, 4), np.nan)), "model: expected a finite"),
        (lambda: scene_module.mesh_digest("x"), "mesh: expected a softraster Mesh"),
        (lambda: scene_module.load_scene_mesh("x", None), "spec: expected a softraster.scene.MeshSpec"),
        (lambda: merge_scene_data("x", {}), "base: expected a scene's data"),
        (lambda: merge_scene_data({}, None), "override: expected a scene's data"),
        (lambda: set_scene_parameter({}, "a.b.c", 1), "parameter: expected a key or a dotted table.key"),
        (lambda: set_scene_parameter({}, 3, 1), "parameter: expected a key"),
        (lambda: set_scene_parameter({}, "camera.", 1), "parameter: expected a key"),
        (lambda: set_scene_parameter(None, "size", 1), "data: expected a scene's data"),
        (lambda: scene_module.parse_scene_text("x = 1"), "raw: expected the bytes of a scene file"),
    ]:
        with pytest.raises(sr.ParameterError) as caught:
            call()
        assert str(caught.value).startswith(words), str(caught.value)
    for call, words in [(lambda: scene_module.builtin_parameters("x"), "unknown built-in mesh 'x'"),
                        (lambda: scene_module.check_builtin_parameters("cube", None), "parameters must be a table"),
                        (lambda: scene_module.scene_from_dict(None), "<scene>: a scene is a table of keys")]:
        with pytest.raises(sr.SceneError, match=words):
            call()
    assert scene_module.builtin_parameters("cube") == {"size": 1.0}


def test_scene_paths_may_be_pathlib_paths_and_are_stored_as_str():
    """A Scene's path and mesh_path and a MeshSpec's file take a str or a pathlib.Path (stored as
    the str); anything else is a ParameterError naming the field."""
    from softraster.scene import MeshSpec, Scene, load_scene_data, scene_from_dict

    path = REPO / "scenes" / "torus_two_lights.toml"
    loaded = scene_from_dict(load_scene_data(str(path)), path=path)  # a Path where the file's name goes
    assert loaded.path == str(path) and isinstance(loaded.path, str)
    assert loaded.replace(path=pathlib.Path("x.toml")).path == "x.toml"
    assert MeshSpec(file=pathlib.Path("a") / "suzanne.obj").file == os.path.join("a", "suzanne.obj")
    scene = Scene(mesh=sr.primitives.cube(), mesh_spec=MeshSpec(builtin="cube"), mesh_path=pathlib.Path("m.obj"))
    assert scene.mesh_path == "m.obj"
    for field, value in (("path", b"x.toml"), ("mesh_path", 5), ("path", pathlib.PurePath)):
        with pytest.raises(sr.ParameterError, match=f"^{field}: expected None or a path"):
            scene.replace(**{field: value})
    with pytest.raises(sr.ParameterError, match="^mesh_spec.file: expected None or a path"):
        MeshSpec(file=b"suzanne.obj")


def test_scene_model_is_made_once_and_handed_out_as_a_copy():
    """Scene.model is model_matrix(**model_params), made when the scene is; changing the array it
    returns changes nothing of the scene."""
    from softraster.scene import MeshSpec, Scene

    scene = Scene(mesh=sr.primitives.cube(), mesh_spec=MeshSpec(builtin="cube"),
                  model_params={"rotate_deg": (10.0, 20.0, 30.0), "scale": 2.0})
    expected = sr.model_matrix(**scene.model_params)
    model = scene.model
    assert np.array_equal(model, expected)
    model[:] = 0.0
    assert np.array_equal(scene.model, expected)
    moved = scene.replace(model_params={"translate": (1.0, 0.0, 0.0)})
    assert np.array_equal(moved.model, sr.model_matrix(translate=(1.0, 0.0, 0.0)))


def test_a_scene_of_a_mesh_made_in_code(tmp_path):
    """sr.Scene(mesh=m) needed a MeshSpec of a file or a built-in, so a mesh made in code could be
    rendered and explained but not staged, compared or viewed as a Scene. Its default MeshSpec()
    says so: it renders as sr.render does, stages and the viewer's catalogue take it, and what would
    need its source (loading it again, a scene file of it) is refused by name."""
    from softraster.stages import write_stages
    from softraster.viewer.state import ViewerState, scene_toml

    mesh = sr.Mesh([(-1, -1, 0), (1, -1, 0), (0, 1, 0)], [[0, 1, 2]])
    scene = scene_module.Scene(mesh=mesh, size=(32, 24))
    assert scene.mesh_spec.in_memory and scene.parameters()["mesh"] == "(a mesh made in code)"
    assert np.array_equal(scene.render().color, sr.render(mesh, scene.camera, (32, 24), "phong").color)
    assert scene.replace(shading="flat").mesh_spec.in_memory
    write_stages(scene, tmp_path / "st", (16, 12))
    assert (tmp_path / "st" / "03_coverage.png").exists()
    state = ViewerState(scene)
    assert state.choices[0].label == "mesh made in code" and state.select_model(3) and state.select_model(0)
    assert state.scene.mesh is mesh and state.scene.mesh_spec.in_memory
    with pytest.raises(sr.ParameterError, match="^spec: expected a MeshSpec of a file or a built-in mesh"):
        scene_module.load_scene_mesh(scene_module.MeshSpec(), None)
    with pytest.raises(sr.ParameterError, match="^scene: expected a mesh from a file or a built-in"):
        scene_toml(scene)


def _toml_blocks(path) -> list[str]:
    text = pathlib.Path(path).read_text()
    return [block.split("```", 1)[0] for block in text.split("```toml\n")[1:]]


def test_the_scene_file_reference_loads_and_shows_the_defaults(tmp_path):
    """docs/scenes.md: its complete file loads, and every value it shows but the name and the mesh is
    the default a Scene made in code has (the table's defaults); its [[object]] example, with a
    camera, is a scene of two objects; its [figure] example, under a scene, a figure of 2 panels."""
    from softraster.figures import load_figure

    docs = pathlib.Path(__file__).resolve().parents[1] / "docs" / "scenes.md"
    complete, objects, figure = _toml_blocks(docs)
    path = tmp_path / "complete.toml"
    path.write_text(complete.replace('file = "suzanne.obj"', 'builtin = "cube"').replace("normalize = true", ""))
    scene = sr.load_scene(str(path))
    default = sr.Scene(mesh=scene.mesh)
    assert scene.name == "monkey_phong"
    for field in ("size", "shading", "cull", "background", "precision", "depth_format", "depth_mode", "camera",
                  "lights", "material", "model_params"):
        assert getattr(scene, field) == getattr(default, field), field
    two = tmp_path / "objects.toml"
    two.write_text("[camera]\neye = [0.4, 0.1, 3.1]\n" + objects.replace('file = "suzanne.obj", normalize = true',
                                                                         'builtin = "icosphere"'))
    assert len(sr.load_scene(str(two)).objects) == 2
    panels = tmp_path / "figure.toml"
    panels.write_text('size = [16, 16]\n[mesh]\nbuiltin = "cube"\n' + figure)  # (its overlay line is a comment)
    assert [p.label for p in load_figure(str(panels)).panels] == ["Gouraud", "near 2.5"]
