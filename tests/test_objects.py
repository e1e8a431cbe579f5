"""Scenes of several objects (issue 14, section 2): sr.Object(mesh, model, material, cull) lists
and [[object]] tables, drawn in order in one pass (ties to the object drawn first), each shaded
with its own material, against a brute-force composition of one-object renders, against GL (one
draw call per object) and against the reference pipeline.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import softraster as sr
import softraster.reference
from softraster.objects import Object
from softraster.scene import scene_from_dict

REPO = Path(__file__).resolve().parent.parent
CAMERA = sr.Camera(eye=(0.3, 0.4, 4.0), target=(0.0, 0.0, 0.0), near=1.5, far=20.0)
SIZE = (80, 64)


def _objects():
    """Three objects that overlap on screen, with different culls and materials: a sphere, a
    torus cutting through it, and a cube behind both (culled front faces: its inside shows)."""
    return [
        Object(sr.primitives.icosphere(2), sr.model_matrix(translate=(-0.3, 0.0, 0.0)),
               sr.Material(diffuse=(0.9, 0.2, 0.2)), "back"),
        Object(sr.primitives.torus(), sr.model_matrix(translate=(0.4, 0.1, 0.2), rotate_deg=(70, 0, 10), scale=0.9),
               sr.Material(diffuse=(0.2, 0.8, 0.3), specular=0.2, shininess=8.0), "none"),
        Object(sr.primitives.cube(), sr.model_matrix(translate=(0.0, -0.2, -1.0), scale=1.4),
               sr.Material(ambient=0.3, diffuse=(0.3, 0.3, 0.9), model="blinn_phong"), "front"),
    ]


def _alone(item: Object, **kw):
    """One object rendered on its own, with the one-mesh form of sr.render."""
    return sr.render(item.mesh, CAMERA, SIZE, model=item.model, material=item.material, cull=item.cull, **kw)


def test_bad_objects_get_clear_errors():
    mesh = sr.primitives.icosphere(1)
    with pytest.raises(sr.ParameterError, match="object.mesh"):
        Object("sphere.obj")
    with pytest.raises(sr.ParameterError, match="object.model"):
        Object(mesh, np.eye(3))
    with pytest.raises(sr.ParameterError, match="object.model"):
        Object(mesh, np.full((4, 4), np.nan))
    with pytest.raises(sr.ParameterError, match="object.material"):
        Object(mesh, material="shiny")
    with pytest.raises(sr.ParameterError, match="object.cull"):
        Object(mesh, cull="sideways")
    with pytest.raises(sr.ParameterError, match=r"mesh\[1\]"):
        sr.render([Object(mesh), mesh], CAMERA, (8, 8))
    with pytest.raises(sr.ParameterError, match="mesh"):
        sr.render([], CAMERA, (8, 8))
    for name, value in (("model", np.eye(4)), ("cull", "back"), ("material", sr.Material())):
        with pytest.raises(sr.ParameterError, match=name):
            sr.render([Object(mesh)], CAMERA, (8, 8), **{name: value})
        with pytest.raises(sr.ParameterError, match=name):
            softraster.reference.render([Object(mesh)], CAMERA, (8, 8), **{name: value})


def test_an_object_model_given_as_model_params_says_how_to_make_the_matrix():
    mesh = sr.primitives.icosphere(1)
    for model in ({"translate": (1, 0, 0)}, {"foo": 1}):
        with pytest.raises(sr.ParameterError, match=r"^object\.model: expected a finite 4x4 matrix of numbers, not a "
                                                    r"dict .*sr\.model_matrix\(\*\*params\)"):
            Object(mesh, model)
    with pytest.raises(sr.ParameterError, match=r"^model: expected .* not a dict"):
        sr.render(mesh, CAMERA, (8, 8), model={"scale": 2})
    assert np.array_equal(Object(mesh, sr.model_matrix(translate=(1, 0, 0))).model[:3, 3], [1, 0, 0])


def test_split_faces_checks_its_arguments():
    from softraster.objects import combine, split_faces

    combined = combine([Object(sr.primitives.icosphere(1))])
    for call, words in [(lambda: split_faces("x", combined), "combined_id: expected a numpy array of integer"),
                        (lambda: split_faces(np.zeros((2, 2)), combined), "combined_id: expected a numpy array of integer"),
                        (lambda: split_faces(np.zeros((2, 2), np.int64), None), "combined: expected a softraster.objects.Combined"),
                        (lambda: split_faces(np.array([[-1, 80]]), combined),  # past the last face: the last object's, silently
                         "combined_id: expected face indices in [0, 79], or -1 where empty (found -1..80)"),
                        (lambda: split_faces(np.array([[-2, 3]]), combined), "combined_id: expected face indices in [0, 79]")]:
        with pytest.raises(sr.ParameterError) as caught:
            call()
        assert str(caught.value).startswith(words), str(caught.value)
    triangle_id, object_id = split_faces(np.array([[-1, 3]]), combined)
    assert triangle_id.tolist() == [[-1, 3]] and object_id.tolist() == [[-1, 0]]


def test_one_object_is_the_one_mesh_render_bit_for_bit():
    item = _objects()[1]
    single = _alone(item, shading="phong")
    listed = sr.render([item], CAMERA, SIZE, "phong")
    for name in ("color", "depth", "triangle_id", "bary", "object_id"):
        assert getattr(single, name).tobytes() == getattr(listed, name).tobytes(), name
    assert np.array_equal(single.object_id, np.where(single.coverage, 0, -1))


@pytest.mark.parametrize("shading", ("gouraud", "phong", "flat", "depth"))
@pytest.mark.parametrize("fmt,mode", (("float32", "standard"), ("unorm16", "standard"), ("float32", "reversed")))
def test_objects_compose_as_one_object_renders_do(shading, fmt, mode):
    """Brute force: each object rendered alone gives, per pixel, its stored value; the scene's
    winner is the object with the least stored value (greatest for reversed Z), the first listed
    at a tie; its triangle id, depth, barycentrics and colour (its own material) are that
    one-object render's, bit for bit."""
    objects = _objects()
    kw = dict(shading=shading, depth_format=fmt, depth_mode=mode)
    alone = [_alone(item, **kw) for item in objects]
    scene = sr.render(objects, CAMERA, SIZE, **kw)
    if fmt == "float32":
        stored = np.stack([fb.depth.astype(np.float64) for fb in alone])
    else:
        stored = np.stack([fb.depth_code.astype(np.float64) for fb in alone])
    if mode != "standard":
        stored = -stored
    covered = np.stack([fb.coverage for fb in alone])
    stored[~covered] = np.inf
    winner = np.argmin(stored, axis=0)  # argmin takes the first of equal values: draw order
    winner[~covered.any(axis=0)] = -1
    np.testing.assert_array_equal(scene.object_id, winner)
    assert len(np.unique(winner)) == 4  # every object shows somewhere, and the background
    for k, fb in enumerate(alone):
        mine = winner == k
        for name in ("triangle_id", "depth", "bary", "color"):
            np.testing.assert_array_equal(getattr(scene, name)[mine], getattr(fb, name)[mine], err_msg=f"{k} {name}")
        if fmt != "float32":
            np.testing.assert_array_equal(scene.depth_code[mine], fb.depth_code[mine])
    assert np.all(scene.triangle_id[winner < 0] == -1)


def test_ties_between_objects_go_to_the_object_drawn_first():
    """The same plane twice, different materials: every pixel is a depth tie, and the first
    listed object keeps all of them (GL_LESS fails the second draw call); swapping the order
    swaps the winner."""
    plane = sr.primitives.plane(3.0, 3.0)
    red, blue = Object(plane, material=sr.Material(diffuse=(1, 0, 0))), Object(plane, material=sr.Material(diffuse=(0, 0, 1)))
    for fmt in ("float32", "unorm24"):
        first = sr.render([red, blue], CAMERA, SIZE, "phong", depth_format=fmt)
        second = sr.render([blue, red], CAMERA, SIZE, "phong", depth_format=fmt)
        assert first.coverage.any()
        assert np.all(first.object_id[first.coverage] == 0) and np.all(second.object_id[second.coverage] == 0)
        assert np.all(first.color[first.coverage][:, 0] > first.color[first.coverage][:, 2])
        assert np.all(second.color[second.coverage][:, 2] > second.color[second.coverage][:, 0])


@pytest.mark.parametrize("fmt,mode", (("float32", "standard"), ("unorm24", "reversed")))
def test_reference_pipeline_renders_objects_as_the_engine_does(fmt, mode):
    objects = _objects()
    size = (36, 28)
    for shading in ("gouraud", "flat"):
        engine = sr.render(objects, CAMERA, size, shading, depth_format=fmt, depth_mode=mode)
        reference = softraster.reference.render(objects, CAMERA, size, shading, depth_format=fmt, depth_mode=mode)
        for name in ("color", "depth", "triangle_id", "bary", "object_id"):
            assert getattr(engine, name).tobytes() == getattr(reference, name).tobytes(), (shading, name)


SCENE = {
    "size": [64, 48], "shading": "phong",
    "camera": {"eye": [0.3, 0.4, 4.0], "near": 1.5, "far": 20.0},
    "object": [
        {"mesh": {"builtin": "icosphere", "subdivisions": 2}, "model": {"translate": [-0.3, 0, 0]},
         "material": {"diffuse": [0.9, 0.2, 0.2]}, "cull": "back"},
        {"mesh": {"builtin": "torus"}, "model": {"translate": [0.4, 0.1, 0.2], "rotate_deg": [70, 0, 10], "scale": 0.9},
         "material": {"diffuse": [0.2, 0.8, 0.3], "specular": 0.2, "shininess": 8.0}},
    ],
}


def test_scene_object_tables_render_their_objects():
    scene = scene_from_dict(SCENE, name="two")
    assert len(scene.objects) == 2 and scene.objects[0].cull == "back"
    expected = sr.render(_objects()[:2], CAMERA, (64, 48), "phong")
    fb = scene.render()
    for name in ("color", "depth", "triangle_id", "object_id"):
        np.testing.assert_array_equal(getattr(fb, name), getattr(expected, name))
    assert fb.arrays()["object_id"] is fb.object_id
    parameters = scene.parameters()
    assert [o["cull"] for o in parameters["objects"]] == ["back", "none"]


@pytest.mark.parametrize("change,message", (
    ({"mesh": {"builtin": "cube"}}, "per object"),
    ({"cull": "back"}, "per object"),
    ({"object": []}, "one or more"),
    ({"object": [{"model": {"translate": [0, 0, 0]}}]}, "object.mesh"),
    ({"object": [{"mesh": {"builtin": "cube"}, "colour": 1}]}, "colour"),
    ({"object": [{"mesh": {"builtin": "cube"}, "cull": "side"}]}, "cull"),
    ({"object": [{"mesh": {"builtin": "cube"}, "model": {"scale": "big"}}]}, "scale"),
    ({"object": [{"mesh": {"builtin": "cube"}, "material": {"shininess": -1}}]}, "shininess"),
    ({"object": [{"mesh": {"file": "no_such_mesh.obj"}}]}, "no_such_mesh"),
))
def test_bad_object_tables_get_scene_errors(change, message):
    with pytest.raises(sr.SceneError, match=message):
        scene_from_dict({**SCENE, **change}, path="bad.toml")


def test_cli_save_arrays_writes_object_id(tmp_path):
    scene = REPO / "scenes" / "zfight_planes.toml"
    out, arrays = tmp_path / "zf.png", tmp_path / "zf.npz"
    done = subprocess.run([sys.executable, "-m", "softraster", "render", str(scene), "-o", str(out),
                           "--save-arrays", str(arrays), "--size", "64x48"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    saved = np.load(arrays)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        expected = sr.scene.load_scene(scene).replace(size=(64, 48)).render()
    np.testing.assert_array_equal(saved["object_id"], expected.object_id)
    np.testing.assert_array_equal(saved["depth_code"], expected.depth_code)
    shown = set(np.unique(saved["object_id"]).tolist())
    assert {1, 3, 5} <= shown and 0 not in shown  # near quads win the near pairs in unorm24 ...
    assert shown & {18, 20, 22}  # ... and far quads show through in the far ones (z-fighting)


@pytest.mark.gl
@pytest.mark.parametrize("mode", ("shared", "full"))
@pytest.mark.parametrize("shading", ("gouraud", "phong", "flat"))
def test_gl_draws_objects_one_call_each_with_their_materials(mode, shading):
    """GL (one draw call per object, its own model, material and cull): shared mode has identical
    coverage, object and triangle ids; both modes are within softraster.compare's tolerances."""
    from softraster.compare import check_comparison, tolerances_for

    objects = _objects()
    numpy_fb = sr.render(objects, CAMERA, SIZE, shading)
    gl_fb = sr.render(objects, CAMERA, SIZE, shading, backend="gl", gl_mode=mode)
    if mode == "shared":
        np.testing.assert_array_equal(numpy_fb.object_id, gl_fb.object_id)
        np.testing.assert_array_equal(numpy_fb.triangle_id, gl_fb.triangle_id)
    result = check_comparison("objects", shading, mode, numpy_fb, gl_fb, resolved=tolerances_for(shading, mode))
    assert not result.failures, result.failures
    assert result.metrics["object_id_mismatches"] <= (0 if mode == "shared" else 0.001 * numpy_fb.coverage.sum())
