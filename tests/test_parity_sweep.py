"""tools/parity_sweep.py: random scenes against GL (docs/compare.md, "Where the default bounds do not hold")."""

from __future__ import annotations

import importlib.util
import io
import json
from pathlib import Path

import numpy as np
import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "parity_sweep.py"


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("parity_sweep", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_seed_remakes_its_scene_and_the_seeds_cover_every_choice(tool):
    first, params = tool.random_scene(7)
    again, params_again = tool.random_scene(7)
    assert params == params_again and json.loads(json.dumps(params)) == params  # JSON-ready, reproducible
    assert np.array_equal(first.mesh.positions, again.mesh.positions) and first.camera == again.camera
    drawn = [tool.random_scene(seed)[1] for seed in range(60)]
    for key, expected in (("shading", {"depth", "flat", "gouraud", "phong", "normals", "linear_depth"}),
                          ("depth_format", {"float32", "unorm24", "unorm16"}),
                          ("depth_mode", {"standard", "reversed", "reversed_infinite"}),
                          ("cull", {"none", "back", "front"})):
        assert {p[key] for p in drawn} == expected, key
    assert {p["mesh"].split("+")[0].split("(")[0] for p in drawn} >= {"icosphere", "torus", "soup5", "soup6"}
    for p in drawn:  # the camera's rules: 0 < near < far, far / near in the drawn ratios
        assert 0 < p["near"] < p["far"] and round(p["far"] / p["near"], 6) in (1.5, 10.0, 100.0, 1e4)


def test_slivers_are_a_hair_off_their_line(tool):
    for seed in range(200):
        scene, params = tool.random_scene(seed)
        if params["mesh"].startswith("soup6") and "jitter" not in params["mesh"]:
            corners = scene.mesh.positions[scene.mesh.faces].astype(np.float64)  # (n, 3, 3)
            base = corners[:, 1] - corners[:, 0]
            offset = np.cross(base, corners[:, 2] - corners[:, 0])
            distance = np.linalg.norm(offset, axis=1) / np.linalg.norm(base, axis=1)  # the third corner off the line
            assert np.median(distance) < 1e-3 and np.median(np.linalg.norm(base, axis=1)) > 0.1
            return
    pytest.fail("no plain sliver soup among seeds 0 to 199")


@pytest.mark.gl
def test_shared_mode_passes_random_scenes(tool):
    out = io.StringIO()
    assert tool.sweep(0, 6, ("shared",), out=out) == [] and out.getvalue() == ""


@pytest.mark.gl
def test_a_full_mode_failure_is_reported_with_its_parameters(tool):
    out = io.StringIO()
    problems = tool.sweep(183, 1, ("full",), out=out)  # docs/compare.md: slivers, depth 9.4e-5 > 1e-5
    assert len(problems) == 1 and problems[0]["seed"] == 183 and problems[0]["mesh"] == "soup6"
    assert any(line.startswith("depth_max_abs") for line in problems[0]["failures"])
    assert json.loads(out.getvalue()) == problems[0]


def test_bad_options_are_refused_by_name(tool, capsys):
    for argv, text in ((["--modes", "x"], "--modes: expected"), (["--modes", ""], "--modes: expected"),
                       (["--count", "-1"], "--count: expected")):
        with pytest.raises(SystemExit) as stop:
            tool.main(argv)
        assert stop.value.code == 2 and text in capsys.readouterr().err


@pytest.mark.gl
def test_scenes_of_several_objects(tool):
    """Shared mode on random scenes of several objects; seed 176 (four objects, one a copy of the
    first: the whole frame may fight) raised in full mode before the floors were kept >= 0."""
    scene, params = tool.random_objects_scene(176)
    assert len(scene.objects) == 4 and params["objects"][-1] == {"copy_of": 0}
    assert tool.sweep(0, 4, ("shared",), out=io.StringIO(), objects=True) == []
    assert tool.sweep(176, 1, ("shared", "full"), out=io.StringIO(), objects=True) == []


def _same_arrays(first, second) -> list[str]:
    """The Framebuffer arrays that differ in dtype, shape or any bit."""
    differ = []
    for field in ("color", "depth", "triangle_id", "bary", "object_id", "depth_code"):
        a, b = getattr(first, field), getattr(second, field)
        if (a is None) != (b is None) or (a is not None and (a.dtype != b.dtype or a.shape != b.shape
                                                                 or a.tobytes() != b.tobytes())):
            differ.append(field)
    return differ


@pytest.mark.parametrize("objects", [False, True], ids=["one-mesh", "objects"])
def test_the_reference_pipeline_draws_the_random_scenes_bit_for_bit(tool, objects):
    """The readable pipeline (softraster.reference) against the engine on the sweep's scenes
    (300 measured: 200 of one mesh, 100 of several, every array identical)."""
    import warnings

    from softraster.reference.pipeline import render as reference_render

    for seed in range(4 if objects else 8):  # (the reference takes a pixel at a time: a few seconds here)
        scene, _ = (tool.random_objects_scene if objects else tool.random_scene)(seed)
        arguments = dict(size=scene.size, shading=scene.shading, background=scene.background, light=list(scene.lights),
                         depth_format=scene.depth_format, depth_mode=scene.depth_mode, precision=scene.precision)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "nothing covered" and the like, said alike by both
            engine = scene.render()
            if objects:
                reference = reference_render(list(scene.objects), scene.camera, **arguments)
            else:
                reference = reference_render(scene.mesh, scene.camera, model=scene.model, cull=scene.cull,
                                             material=scene.material, **arguments)
        assert _same_arrays(engine, reference) == [], seed


def test_explain_agrees_with_the_render_on_the_random_scenes(tool):
    """explain_pixel's triangle, object, depth, code, colour and barycentrics are the render's, at
    covered and uncovered pixels of the sweep's scenes (1,394 pixels of 450 scenes measured)."""
    import warnings

    from softraster.explain import explain_pixel

    checked = 0
    for seed in range(12):
        scene, _ = (tool.random_objects_scene if seed % 3 == 2 else tool.random_scene)(seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            frame = scene.render()
            rng = np.random.default_rng(seed)
            rows, columns = np.nonzero(frame.triangle_id >= 0)
            picks = [(int(columns[i]), int(rows[i])) for i in rng.integers(0, len(rows), 3)] if len(rows) else []
            picks.append((int(rng.integers(0, scene.size[0])), int(rng.integers(0, scene.size[1]))))
            for x, y in picks:
                report = explain_pixel(scene, (x, y))
                assert report["triangle_id"] == frame.triangle_id[y, x] and report["object_id"] == frame.object_id[y, x]
                assert np.float32(report["depth"]).tobytes() == frame.depth[y, x].tobytes()
                assert np.asarray(report["color"], np.float32).tobytes() == frame.color[y, x].tobytes()
                assert np.asarray(report["bary"], np.float32).tobytes() == frame.bary[y, x].tobytes()
                if frame.depth_code is not None:
                    assert report["depth_code"] == frame.depth_code[y, x]
                checked += 1
    assert checked >= 30
