"""softraster view (issue 10): the viewer's state and logic without a display, its background
renders, the headless command under Xvfb, and the window driven by the Dear ImGui Test Engine.

The window runs in subprocesses (a crash of GLFW or GL cannot take pytest down), on a display
from the ``xvfb_display`` fixture: $DISPLAY when set, else an Xvfb server started for the
session; without either the GUI tests skip on a user's machine and fail in CI (conftest).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import softraster as sr
from softraster.compare import compare_scene
from softraster.depth import linearize, window_depth
from softraster.errors import ParameterError, SoftrasterError
from softraster.image_io import read_png, to_unorm8
from softraster.scene import MeshSpec, Scene, load_scene, load_scene_mesh
from softraster.viewer.analysis import (RENDER_KEYS, STATE_KEYS, compare_panels, depth_curves, display_image, pixel_at,
                                        pixel_values, state_document)
from softraster.viewer.session import ViewerSession
from softraster.viewer.state import (FAR_RANGE, FOV_RANGE, NEAR_RANGE, ViewerState, fit_size, orbit, panel_size,
                                     reduced_size, scene_toml, shadings, zoom)
from softraster.viewer.worker import LatestWorker, Result

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def sphere_scene(size=(160, 120), shading="phong", subdivisions=3) -> Scene:
    spec = MeshSpec(builtin="icosphere", parameters={"subdivisions": subdivisions})
    mesh, _ = load_scene_mesh(spec, None)
    return Scene(mesh=mesh, mesh_spec=spec, camera=sr.Camera(eye=(0.0, 0.0, 3.0)), size=size, shading=shading,
                 name="sphere")


def monkey_available() -> bool:
    try:
        load_scene_mesh(MeshSpec(file="suzanne.obj", normalize=True), None)
        return True
    except SoftrasterError:
        return False


# --- the state: controls that can never make an invalid camera ----------------------------------------


def test_near_far_refused_with_message_scene_kept():
    state = ViewerState(sphere_scene())
    before, revision = state.scene, state.revision
    assert not state.set_camera(near=25.0)  # far is 20
    assert state.scene is before and state.revision == revision
    assert state.message.startswith("refused: near") and "below far" in state.message
    assert not state.set_camera(far=1.0)  # near is 1.5
    assert state.message.startswith("refused: far")
    assert not state.set_camera(fov_y=180.0)
    assert "fov" in state.message
    assert state.set_camera(near=0.5) and state.message is None and state.revision == revision + 1
    assert state.scene.camera.near == 0.5


def test_every_slider_value_is_a_valid_camera():
    state = ViewerState(sphere_scene())
    for fov in np.linspace(*FOV_RANGE, 7):
        assert state.set_camera(fov_y=float(fov)), state.message
    for near in np.geomspace(NEAR_RANGE[0], NEAR_RANGE[1], 9):
        state.set_camera(far=FAR_RANGE[1])
        assert state.set_camera(near=float(near)), state.message
    for far in np.geomspace(max(FAR_RANGE[0], state.scene.camera.near * 1.01), FAR_RANGE[1], 9):
        assert state.set_camera(far=float(far)), state.message


def test_refused_values_for_every_control_leave_the_scene():
    state = ViewerState(sphere_scene())
    before = state.scene
    for refused in (lambda: state.set_model_params(scale=0.0), lambda: state.set_model_params(translate=(0, math.nan, 0)),
                    lambda: state.set_light(color=(-1, 0, 0)), lambda: state.set_material(shininess=-1.0),
                    lambda: state.set_material(model="toon"), lambda: state.set_shading("cartoon"),
                    lambda: state.set_size((0, 10)), lambda: state.set_camera(eye=(0.0, 0.0, 0.0), target=(0, 0, 0))):
        assert not refused()
        assert state.scene is before and state.message.startswith("refused")


def test_default_scene_is_the_monkey_else_an_icosphere(tmp_path, monkeypatch):
    from softraster.viewer.state import default_scene

    if monkey_available():
        scene = default_scene()
        assert scene.mesh_spec.file == "suzanne.obj" and scene.mesh_spec.normalize and scene.name == "monkey"
        assert ViewerState(scene).choices[0].label == "monkey"
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", str(tmp_path))  # no meshes there
    scene = default_scene()
    assert scene.mesh_spec.builtin == "icosphere" and scene.mesh.face_count > 0
    state = ViewerState(scene)
    assert [c.label for c in state.choices][:3] == ["icosphere subdivisions=3", "monkey", "cow"]
    assert not state.select_model(1)  # suzanne.obj is not found: message, model kept
    assert state.scene is scene and "suzanne.obj" in state.message


def test_shading_combo_lists_the_report_programs_and_normals():
    assert shadings()[:6] == ("depth", "linear_depth", "gouraud", "phong", "flat", "normals")


def test_panel_size_gives_the_aspect_and_fit_never_squashes():
    assert panel_size(320.7, 160.2) == (320, 160)
    assert panel_size(0.3, 0.2) == (1, 1)
    with pytest.raises(ParameterError):
        panel_size(math.inf, 10)
    assert reduced_size((640, 480)) == (160, 120)
    w, h = fit_size((640, 480), (300, 500))
    assert w == pytest.approx(300) and w / h == pytest.approx(640 / 480)


def test_a_fitted_opening_view_is_fitted_again_for_the_panel_and_later_resizes_crop():
    """A bare mesh is fitted for the scene's 4:3 size, which crops it in a tall panel (three panels
    side by side): the first panel size fits it again (the narrower field of view frames it),
    keeping the command line's near plane; later sizes never move the camera (the report's Fig. 1:
    the image crops), reset goes back to the fitted view, and a scene's own camera is never moved."""
    wide = sphere_scene(size=(160, 120)).fitted()
    with_plain_camera = wide.replace(size=(60, 120)).render().coverage
    assert with_plain_camera[:, 0].any() and with_plain_camera[:, -1].any()  # the precondition: it is cropped
    state = ViewerState(wide, refit=True, planes={"near": 0.5})
    assert state.set_size((60, 120))
    framed = state.scene
    covered = framed.render().coverage
    columns = np.flatnonzero(covered.any(axis=0))
    assert columns.size and columns[0] > 0 and columns[-1] < 59  # the whole width inside the frame
    assert covered.sum() > 0.3 * math.pi / 4 * 60 * 60  # and not lost in the distance
    assert framed.camera.near == 0.5 and framed.camera == wide.replace(size=(60, 120)).fitted().camera.replace(near=0.5)
    camera = framed.camera
    assert state.set_size((40, 120)) and state.scene.camera == camera  # a later resize crops, no move
    state.reset()
    assert state.scene.camera == camera and state.scene.size == (40, 120)
    own = ViewerState(wide)  # a scene's camera (refit False): kept, cropped as the report's Fig. 1
    assert own.set_size((60, 120)) and own.scene.camera == wide.camera


def test_the_refit_of_a_bare_mesh_carries_its_default_light_with_the_view():
    """The command line carries a bare mesh file's default light with the fitted view
    (Scene.fitted(carry_lights=True)); the viewer's refit for the first panel does the same from
    that view, so the light ends where one fit of the original scene for the panel puts it."""
    from softraster.scene import carried_lights

    original = sphere_scene(size=(160, 120)).replace(model_params={"translate": (6.0, -2.0, 1.0)})
    wide = original.fitted(carry_lights=True)
    assert wide.lights != original.lights
    state = ViewerState(wide, refit=True, carry_lights=True)
    assert state.set_size((60, 120))
    direct = original.replace(size=(60, 120)).fitted(carry_lights=True)
    assert state.scene.camera == direct.camera
    assert np.allclose(state.scene.lights[0].position, direct.lights[0].position, rtol=1e-12, atol=1e-12)
    assert carried_lights(original.lights, original.camera, original.camera) == original.lights
    kept = ViewerState(wide, refit=True)  # a scene's own lights (carry_lights False): where they are
    assert kept.set_size((60, 120)) and kept.scene.lights == wide.lights


def test_orbit_keeps_distance_and_target_zoom_scales_it():
    camera = sr.Camera(eye=(0.0, 0.0, 3.0))
    turned = orbit(camera, 90.0, 0.0)
    assert np.allclose(turned.eye, (3.0, 0.0, 0.0), atol=1e-12) or np.allclose(turned.eye, (-3.0, 0.0, 0.0), atol=1e-12)
    high = orbit(camera, 0.0, 500.0)  # clamped short of the pole: up never parallel to the view
    assert np.linalg.norm(high.eye) == pytest.approx(3.0)
    assert math.degrees(math.asin(high.eye[1] / 3.0)) == pytest.approx(89.0)
    assert np.linalg.norm(zoom(camera, 0.5).eye) == pytest.approx(1.5)
    with pytest.raises(ParameterError):
        zoom(camera, 0.0)


def test_a_drag_turns_the_model_with_the_cursor_both_ways():
    """Dragging a panel right moved the model's front to the left while dragging it down moved it
    down: the yaw ran against the cursor. Now the surface under the cursor follows the drag both
    ways (the front point of the sphere, projected before and after), and orbit's yaw is
    right-handed about up."""
    assert np.allclose(orbit(sr.Camera(eye=(0.0, 0.0, 3.0)), 90.0, 0.0).eye, (3.0, 0.0, 0.0), atol=1e-12)
    front = np.array([0.0, 0.0, 1.0, 1.0])

    def on_screen(camera):  # NDC x right, y up
        clip = camera.projection_matrix(1.0) @ camera.view_matrix() @ front
        return clip[:2] / clip[3]

    for dx, dy, moved in ((12, 0, (1, 0)), (-12, 0, (-1, 0)), (0, 12, (0, -1)), (0, -12, (0, 1))):
        state = ViewerState(sphere_scene())
        before = on_screen(state.scene.camera)
        assert state.drag(dx, dy)
        shift = on_screen(state.scene.camera) - before
        assert np.allclose(np.sign(np.round(shift, 9)), moved), (dx, dy, shift)


def test_failed_model_load_keeps_the_model(tmp_path):
    state = ViewerState(sphere_scene())
    before = state.scene
    broken = tmp_path / "broken.obj"
    broken.write_text("v 0 0 0\nf 1 2 3\n")
    assert not state.load_file(str(broken))
    assert state.scene is before and "not loaded" in state.message and "keeping 'sphere'" in state.message
    assert not state.load_file(str(tmp_path / "missing.obj"))
    assert state.scene is before and state.model == 0
    torus = [c.label for c in state.choices].index("torus")
    assert state.select_model(torus) and state.scene.mesh_spec.builtin == "torus" and state.model == torus


def test_reset_returns_to_the_opened_scene():
    state = ViewerState(sphere_scene())
    state.set_camera(fov_y=80.0)
    state.set_shading("flat")
    state.set_size((200, 100))
    state.reset()
    assert state.scene.camera == state.base.camera and state.scene.shading == "phong"
    assert state.scene.size == (200, 100)  # the size is the panel's


# --- saving: a scene file that softraster render reproduces --------------------------------------------


def saved_states():
    sphere = ViewerState(sphere_scene())
    sphere.set_camera(fov_y=33.3, near=0.123456789, far=7.7, eye=(0.3, 0.4, 2.9))
    sphere.set_model_params(translate=(0.1, -0.2, 0.05), rotate_deg=(10.0, 20.0, 30.0), scale=0.9)
    sphere.set_light(position=(-3.0, 2.0, 5.0), color=(0.9, 0.8, 0.7))
    sphere.set_material(ambient=(0.2, 0.1, 0.05), shininess=7.5, model="blinn_phong")
    sphere.set_shading("gouraud")
    torus = ViewerState(sphere_scene(size=(96, 64), shading="linear_depth"))
    torus.select_model([c.label for c in torus.choices].index("torus"))
    torus.orbit(30.0, 20.0)
    yield "sphere", sphere
    yield "torus", torus
    if monkey_available():
        monkey = ViewerState(sphere_scene(size=(80, 60), shading="flat"))
        monkey.select_model([c.label for c in monkey.choices].index("cow"))
        yield "cow", monkey


@pytest.mark.parametrize("name", ["sphere", "torus", "cow"])
def test_saved_scene_renders_identical_arrays(name, tmp_path):
    states = dict(saved_states())
    if name not in states:
        pytest.skip("the cow (spot_triangulated.obj) is not in SOFTRASTER_MESH_PATH")
    state = states[name]
    path = tmp_path / "scene.toml"
    path.write_text(scene_toml(state.scene))
    loaded = load_scene(path)
    saved, shown = loaded.parameters(), state.scene.replace(name=loaded.name).parameters()
    assert saved.pop("mesh") == (loaded.mesh_path or shown["mesh"])  # files as absolute paths, built-ins as they are
    shown.pop("mesh")
    assert saved == shown  # mesh_sha256 included
    out = tmp_path / "arrays.npz"
    result = subprocess.run([sys.executable, "-m", "softraster", "render", str(path), "-o", str(tmp_path / "r.png"),
                             "--save-arrays", str(out)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    expected = state.scene.render()
    with np.load(out) as arrays:
        for key, value in expected.arrays().items():
            assert np.array_equal(arrays[key], value), key


# --- the inspector, the depth curves, the state document ------------------------------------------------


def test_inspector_values_of_a_plane_at_a_known_distance():
    spec = MeshSpec(builtin="plane", parameters={"width": 4.0, "height": 4.0})
    mesh, _ = load_scene_mesh(spec, None)
    near, far = 0.5, 10.0
    scene = Scene(mesh=mesh, mesh_spec=spec, camera=sr.Camera(eye=(0.0, 0.0, 3.0), near=near, far=far),
                  size=(64, 48), shading="gouraud", name="plane")
    fb = scene.render()
    values = pixel_values(fb, 32, 24, near, far)
    assert values["covered"] and values["triangle_id"] == fb.triangle_id[24, 32]
    # the plane z = 0 seen from z = 3: distance 3 along the axis (float32 depth: ~1e-6 relative)
    assert values["distance"] == pytest.approx(3.0, rel=1e-5)
    assert values["z_prime"] == pytest.approx(3.0 / far, rel=1e-5)
    assert values["depth"] == pytest.approx(float(window_depth(3.0, near, far)), abs=1e-6)
    assert values["color8"] == tuple(int(c) for c in to_unorm8(fb.color[24, 32]))
    empty = pixel_values(sphere_scene().render(), 0, 0, 1.5, 20.0)
    assert not empty["covered"] and empty["triangle_id"] == -1 and empty["z_prime"] == pytest.approx(1.0)
    with pytest.raises(ParameterError):
        pixel_values(fb, 64, 0, near, far)


def test_eye_distance_and_curves_of_reversed_depth():
    from softraster.depth import reversed_window_depth
    from softraster.viewer.analysis import eye_distance

    distances = np.array([0.5, 1.0, 3.0, 9.5])
    for mode, infinite in (("reversed", False), ("reversed_infinite", True)):
        stored = reversed_window_depth(distances, 0.5, 10.0, infinite=infinite)
        assert np.allclose(eye_distance(stored, 0.5, 10.0, mode), distances, rtol=1e-12)
        curves = depth_curves(0.5, 10.0, 20, depth_mode=mode)
        assert np.all(np.diff(curves["depth"]) < 0)  # reversed: 1 at near, falling
        assert np.allclose(curves["z_prime"], curves["distance"] / 10.0, rtol=1e-12)
    assert np.allclose(eye_distance(window_depth(distances, 0.5, 10.0), 0.5, 10.0), distances, rtol=1e-12)
    with pytest.raises(ParameterError):
        eye_distance(0.5, 0.5, 10.0, "sideways")


def test_depth_buffer_control_rerenders_with_the_format_and_is_saved(tmp_path):
    """The depth buffer combos (state.set_depth): the scene renders with the format, the inspector
    reads sr.render's stored code and object id, bad names are refused, the saved scene keeps them."""
    state = ViewerState(sphere_scene(size=(64, 48)))
    scene = state.scene
    for depth_format, bits in (("unorm24", 24), ("unorm16", 16)):
        revision = state.revision
        assert state.set_depth(depth_format=depth_format) and state.revision == revision + 1
        assert state.scene.depth_format == depth_format and state.message is None
        fb = state.scene.render()
        expected = sr.render(scene.mesh, scene.camera, scene.size, scene.shading, scene.model, scene.cull,
                             depth_format=depth_format)
        assert np.array_equal(fb.depth_code, expected.depth_code) and expected.depth_code.max() < 2 ** bits
        rows, columns = np.nonzero(expected.coverage)
        for column, row in ((int(np.median(columns)), int(np.median(rows))), (0, 0)):
            values = pixel_values(fb, column, row, scene.camera.near, scene.camera.far)
            assert values["depth_code"] == int(expected.depth_code[row, column])
            assert values["object_id"] == int(expected.object_id[row, column])
            assert values["depth"] == pytest.approx(values["depth_code"] / (2 ** bits - 1), rel=1e-6)
        assert values["object_id"] == -1 and values["depth_code"] == 2 ** bits - 1  # (0, 0): cleared to 1.0
        # the comparison uses the scene's tolerances (softraster compare's: identical codes in shared mode)
        comparison, _, _ = compare_panels(state.scene, "shared", fb, fb)
        assert comparison.tolerances["depth_code_mismatches"] == 0 and comparison.passed
    assert pixel_values(scene.render(), 0, 0, 3.0, 20.0)["depth_code"] is None  # float32: no codes
    assert state.set_depth(depth_mode="reversed") and state.scene.depth_mode == "reversed"
    assert state.scene.depth_format == "unorm16"
    kept, revision = state.scene, state.revision
    for changes, name in (({"depth_format": "unorm32"}, "depth_format"), ({"depth_mode": "inverted"}, "depth_mode"),
                          ({"depth_format": 16}, "depth_format")):
        assert not state.set_depth(**changes)
        assert state.scene is kept and state.revision == revision and name in state.message, state.message
    assert state.set_depth("unorm16", "reversed") and state.revision == revision  # the same again: no new revision
    path = tmp_path / "saved.toml"
    path.write_text(scene_toml(state.scene))
    loaded = load_scene(str(path))
    assert (loaded.depth_format, loaded.depth_mode) == ("unorm16", "reversed")
    assert np.array_equal(loaded.render().depth_code, state.scene.render().depth_code)
    state.reset()
    assert (state.scene.depth_format, state.scene.depth_mode) == ("float32", "standard")


def test_precision_control_rerenders_the_numpy_panel_and_is_saved(tmp_path):
    """The numpy precision combo (state.set_precision): the numpy render computes in float64, the
    comparison with GL still passes (the same tolerance), bad names are refused, the saved scene
    keeps it and reset returns to the opened scene's."""
    state = ViewerState(sphere_scene(size=(64, 48)).replace(shading="phong"))
    scene = state.scene
    revision = state.revision
    assert state.set_precision("float64") and state.revision == revision + 1 and state.scene.precision == "float64"
    fb = state.scene.render()
    expected = sr.render(scene.mesh, scene.camera, scene.size, "phong", scene.model, scene.cull,
                         light=list(scene.lights), material=scene.material, precision="float64")
    assert np.array_equal(fb.color, expected.color)
    assert not np.array_equal(fb.color, scene.render().color)  # float32's colour differs in the last bits
    assert state_document(state.scene, compare_panels(state.scene, "shared", fb, state.scene.render(backend="gl",
                                                      mode="shared"))[0])["precision"] == "float64"
    kept = state.scene
    for bad in ("float16", 64, None):
        assert not state.set_precision(bad) and state.scene is kept and "precision" in state.message
    assert state.set_precision("float64") and state.revision == revision + 1  # the same again: no new revision
    path = tmp_path / "saved.toml"
    path.write_text(scene_toml(state.scene))
    assert load_scene(str(path)).precision == "float64"
    state.reset()
    assert state.scene.precision == "float32"


def test_pixel_at_maps_screen_to_framebuffer_pixels():
    assert pixel_at((10.0, 20.0), (10.0, 20.0), (320.0, 240.0), (64, 48)) == (0, 0)
    assert pixel_at((329.9, 259.9), (10.0, 20.0), (320.0, 240.0), (64, 48)) == (63, 47)
    assert pixel_at((330.0, 100.0), (10.0, 20.0), (320.0, 240.0), (64, 48)) is None
    assert pixel_at((15.0, 25.0), (10.0, 20.0), (320.0, 240.0), (64, 48)) == (1, 1)


def test_depth_curves_are_the_report_equations():
    curves = depth_curves(1.5, 20.0, 50)
    assert curves["depth"][0] == pytest.approx(0.0, abs=1e-12) and curves["depth"][-1] == pytest.approx(1.0)
    assert np.all(np.diff(curves["depth"]) > 0)
    assert np.allclose(curves["z_prime"], curves["distance"] / 20.0, rtol=1e-12)  # Z' is linear (Fig. 6)
    # Fig. 5: the window depth is a + b / d (an interpolation of 1 / d)
    d = curves["distance"]
    assert np.allclose(curves["depth"], (1 / 1.5 - 1 / d) / (1 / 1.5 - 1 / 20.0), rtol=1e-12, atol=1e-15)
    assert np.allclose(linearize(curves["depth"], 1.5, 20.0), d)


# --- the background worker: newest request wins, the UI never waits ------------------------------------


def test_worker_newest_request_wins_and_errors_are_messages():
    worker = LatestWorker("test")
    release = threading.Event()
    try:
        worker.submit(0, release.wait)
        time.sleep(0.05)
        for key in range(1, 6):
            worker.submit(key, lambda key=key: key * 10)
        start = time.perf_counter()
        assert worker.poll() == []  # poll never waits on the running job
        assert time.perf_counter() - start < 0.05
        release.set()
        assert worker.wait_idle(5.0)
        results = worker.poll()
        assert [r.key for r in results] == [0, 5] and results[1].value == 50 and worker.dropped == 4
        worker.submit(9, lambda: sr.Camera(near=-1.0))
        assert worker.wait_idle(5.0)
        (failed,) = worker.poll()
        assert failed.value is None and failed.error.startswith("near")
    finally:
        release.set()
        worker.close()


def test_worker_brings_softraster_warnings_with_each_result_not_to_stderr():
    import warnings

    from softraster.errors import SoftrasterWarning, warn

    worker = LatestWorker("test-warnings")
    try:
        with warnings.catch_warnings(record=True) as shown:
            warnings.simplefilter("default")  # once a location, as outside pytest
            for key in (1, 2):  # the same warning again: it comes with the second result too
                worker.submit(key, lambda: (warn("nothing covered here"), warn("nothing covered here"), 7)[2])
                assert worker.wait_idle(5.0)
            worker.submit(3, lambda: warnings.warn("not softraster's", UserWarning) or 8)
            assert worker.wait_idle(5.0)
        results = worker.poll()
        assert [(r.key, r.value, r.warnings) for r in results] == [
            (1, 7, ("nothing covered here",)), (2, 7, ("nothing covered here",)), (3, 8, ())]
        # softraster's went to the results only; another category's goes where it went
        assert [str(w.message) for w in shown] == ["not softraster's"]
        # a call on the worker's thread gives its warnings again on the calling thread
        with pytest.warns(SoftrasterWarning, match="from the worker's thread"):
            assert worker.call(lambda: warn("from the worker's thread") or 5) == 5
        assert Result(0, None, None, 0.0).warnings == ()
    finally:
        worker.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="thread priorities are set on Linux only")
def test_worker_threads_run_nicer_than_the_window():
    from softraster.viewer import session as session_module

    base = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    worker = LatestWorker("test-nice", nice=3)
    try:
        assert worker.call(lambda: os.getpriority(os.PRIO_PROCESS, threading.get_native_id())) == min(19, base + 3)
        assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == base  # this thread untouched
    finally:
        worker.close()
    assert session_module.WORKER_NICE > 0 and session_module.GL_NICE > 0


def test_display_image_is_the_texture_of_a_colour_or_a_heat_map():
    color = np.random.default_rng(3).uniform(-0.2, 1.2, (5, 7, 4)).astype(np.float32)
    image = display_image(color)
    assert image.dtype == np.uint8 and image.shape == (5, 7, 4) and image.flags.c_contiguous
    assert np.array_equal(image, to_unorm8(color))
    heat = np.arange(5 * 7 * 3, dtype=np.uint8).reshape(5, 7, 3)[:, ::-1]  # not contiguous
    shown = display_image(heat)
    assert shown.flags.c_contiguous and np.array_equal(shown[..., :3], heat) and (shown[..., 3] == 255).all()
    with pytest.raises(ParameterError, match="image"):
        display_image(np.zeros((5, 7), np.uint8))


def test_window_asks_for_no_multisampling():
    """hello_imgui's default of 8 samples tripled the cost of every frame on llvmpipe (docs/viewer.md,
    Speed): the viewer's RunnerParams ask for none, with idling off (the panels change on their own)."""
    if not os.environ.get("CI") and __import__("importlib").util.find_spec("imgui_bundle") is None:
        pytest.skip("imgui-bundle is not installed (pip install 'softraster[viewer]')")
    from softraster.viewer.app import ANTI_ALIASING_SAMPLES, FLAT_BACKGROUND, ViewerApp

    state = ViewerState(sphere_scene())
    session = ViewerSession(state)
    try:
        params, _ = ViewerApp(state, session).runner_params((640, 480))
        assert ANTI_ALIASING_SAMPLES == 0 and FLAT_BACKGROUND
        assert params.renderer_backend_options.open_gl_options.anti_aliasing_samples == 0
        assert not params.fps_idling.enable_idling and tuple(params.app_window_params.window_geometry.size) == (640, 480)
    finally:
        session.close()


def check_session_renders_compare_like_softraster_compare():
    state = ViewerState(sphere_scene(size=(96, 72), shading="gouraud"))
    session = ViewerSession(state)
    try:
        assert session.wait_settled(60), session.errors()
        reference = session.call_gl(lambda: compare_scene(state.scene, state.mode))
        numbers = session.difference.numbers
        assert numbers["coverage_mismatches"] == reference.metrics["coverage_mismatches"]
        assert numbers["color_max_abs"] == reference.metrics["color_max_abs"]
        assert numbers["passed"] == reference.passed is True
        assert np.array_equal(session.numpy.framebuffer.color, state.scene.render().color)
        assert np.array_equal(session.gl.framebuffer.coverage, reference.candidate.coverage)
        # dragging: reduced numpy render, then the full one once released; a stale one never wins
        state.set_camera(fov_y=60.0)
        session.update(interacting=True)
        deadline = time.monotonic() + 30
        while (session.numpy is None or session.numpy.revision != state.revision) and time.monotonic() < deadline:
            session.update(interacting=True)
            time.sleep(0.005)
        assert session.numpy.reduced and session.numpy.framebuffer.size == reduced_size(state.scene.size)
        assert not session.settled()
        assert session.wait_settled(60)
        assert not session.numpy.reduced and session.numpy.framebuffer.size == state.scene.size
        assert session.renders["numpy_reduced"] >= 1
        for index, fov in enumerate(np.linspace(30.0, 50.0, 24)):  # many changes: the last one is shown
            state.set_camera(fov_y=float(fov))
            session.update(interacting=index % 3 == 0)  # results of older states arrive after newer requests
            time.sleep(0.01 * (index % 4))
        assert session.wait_settled(60)
        assert session.numpy.revision == session.gl.revision == state.revision
        assert np.array_equal(session.numpy.framebuffer.color, state.scene.render().color)
        # (whether a stale request was dropped here depends on timing; the worker test above drops them
        # deterministically, with its job held by an event)
        gl = session.call_gl(lambda: state.scene.render(backend="gl", mode=state.mode))
        assert np.array_equal(session.gl.framebuffer.color, gl.color)
        # the textures' images are made on the workers, of exactly the panels' framebuffers
        assert np.array_equal(session.gl.image, to_unorm8(session.gl.framebuffer.color))
        assert np.array_equal(session.numpy.image, to_unorm8(session.numpy.framebuffer.color))
        assert np.array_equal(session.difference.image[..., :3], session.difference.heat)
        assert session.warnings() == []
    finally:
        session.close()


def check_warnings_come_with_the_renders_not_stderr():
    """A camera that looks away from the mesh: softraster's "nothing covered" comes with the
    numpy panel's result (session.warnings, what the window shows), again for a second such
    state, and goes once the mesh is in view again."""
    import contextlib
    import io

    state = ViewerState(sphere_scene(size=(64, 48)))
    session = ViewerSession(state)
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr):
            assert session.wait_settled(60), session.errors()
            assert session.warnings() == []
            for target in ((0.0, 0.0, 6.0), (0.0, 0.5, 6.0)):  # behind the eye at z = 3: nothing in view
                assert state.set_camera(target=target), state.message
                assert session.wait_settled(60), session.errors()
                assert any("softraster" in w.split(": ")[0] and "nothing covered" in w and "--fit" not in w
                           for w in session.warnings()), session.warnings()
                assert not session.numpy.framebuffer.coverage.any()
            assert state.set_camera(target=(0.0, 0.0, 0.0))
            assert session.wait_settled(60)
            assert session.warnings() == [] and session.numpy.framebuffer.coverage.any()
        assert "nothing covered" not in stderr.getvalue(), stderr.getvalue()
    finally:
        session.close()


def check_aspect_follows_the_panel_and_a_sphere_stays_round():
    state = ViewerState(sphere_scene(subdivisions=4))
    state.set_size(panel_size(320.6, 160.4))
    session = ViewerSession(state)
    try:
        assert session.wait_settled(60), session.errors()
        for name in ("gl", "numpy"):
            coverage = getattr(session, name).framebuffer.coverage
            rows, columns = np.nonzero(coverage)
            width, height = columns.max() - columns.min() + 1, rows.max() - rows.min() + 1
            # analytic: a unit sphere at distance 3 spans tan(asin(1/3)) / tan(22.5 deg) of the half height
            diameter = 160 * math.tan(math.asin(1 / 3)) / math.tan(math.radians(22.5))
            assert abs(width - diameter) <= 2 and abs(height - diameter) <= 2, (name, width, height, diameter)
    finally:
        session.close()


def check_depth_formats_in_both_panels():
    """unorm24 and unorm16: both panels render with the format, the inspector's depth code is
    sr.render's at the pixel for numpy and for GL, and the comparison passes with the scene's
    tolerances (identical codes in shared mode)."""
    state = ViewerState(sphere_scene(size=(80, 60), shading="gouraud"))
    session = ViewerSession(state)
    try:
        for depth_format in ("unorm24", "unorm16"):
            assert state.set_depth(depth_format=depth_format)
            assert session.wait_settled(60), session.errors()
            scene = state.scene
            expected = sr.render(scene.mesh, scene.camera, scene.size, scene.shading, scene.model, scene.cull,
                                 depth_format=depth_format)
            rows, columns = np.nonzero(expected.coverage)
            for column, row in ((int(np.median(columns)), int(np.median(rows))), (int(columns.min()), int(rows[columns.argmin()]))):
                for name in ("numpy", "gl"):
                    values = pixel_values(getattr(session, name).framebuffer, column, row, scene.camera.near, scene.camera.far)
                    assert values["depth_code"] == int(expected.depth_code[row, column]), (depth_format, name)
                    assert values["object_id"] == 0 and values["triangle_id"] == expected.triangle_id[row, column]
            numbers = session.difference.numbers
            assert numbers["passed"] and session.difference.comparison.tolerances["depth_code_mismatches"] == 0, numbers
            assert session.difference.comparison.metrics["depth_code_mismatches"] == 0
    finally:
        session.close()


SESSION_CHECKS = (check_session_renders_compare_like_softraster_compare,
                  check_aspect_follows_the_panel_and_a_sphere_stays_round, check_depth_formats_in_both_panels,
                  check_warnings_come_with_the_renders_not_stderr)


@pytest.mark.gl
def test_session_in_a_process_without_gl_on_its_main_thread():
    """The session's GL worker owns softraster's EGL context, as in ``softraster view``: a context
    created on the test process's main thread (by other GL tests) is not current on a worker
    thread, so the checks run in a fresh process."""
    result = subprocess.run([sys.executable, os.path.abspath(__file__), "session"], capture_output=True, text=True,
                            timeout=180, cwd=REPO)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.split() == [check.__name__ for check in SESSION_CHECKS]


def test_state_document_has_exactly_the_issue_keys():
    class Fake:
        metrics = {"coverage_mismatches": 2, "triangle_id_mismatches": 3, "triangle_id_mismatches_tied": 1,
                   "depth_max_abs": 1e-7, "color_max_abs": math.inf}
        failures = ["color_max_abs = inf > 0.0001"]
        passed = False

    document = state_document(sphere_scene(), Fake())
    assert tuple(document) == STATE_KEYS + RENDER_KEYS
    assert document["size"] == [160, 120] and document["color_max_abs"] == "inf" and document["passed"] is False
    json.dumps(document, allow_nan=False)


# --- a display for the window ---------------------------------------------------------------------------


@pytest.fixture(scope="session")
def xvfb_display():
    """An X display for the window: $DISPLAY when set, else a fresh ``Xvfb -screen 0 1280x800x24``
    for the session. Without either: skip (a user's machine) or fail (CI, conftest's rule)."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no display and no Xvfb for the viewer's window (Debian: apt-get install xvfb xauth)")
    read, write = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    os.close(write)
    try:
        with os.fdopen(read) as stream:
            number = stream.readline().strip()
        if not number:
            pytest.fail(f"Xvfb did not start: {server.stderr.read().decode(errors='replace')[-500:]}")
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(10)


def run_view(arguments, display, timeout=120, env=None):
    environment = dict(os.environ if env is None else env)
    if display is not None:
        environment["DISPLAY"] = display
    return subprocess.run([sys.executable, "-m", "softraster", "view", *arguments], capture_output=True, text=True,
                          timeout=timeout, env=environment)


# --- the headless command ---------------------------------------------------------------------------------


@pytest.mark.gl
def test_a_window_larger_than_the_screen_is_said(xvfb_display, tmp_path):
    """``--window 4000x3000`` on a 1280x800 screen passed with a 1280x800 screenshot, without a
    word. The command now warns, with both sizes, when the window did not open at the size asked."""
    result = run_view(["icosphere", "--size", "64x48", "--screenshot", str(tmp_path / "w.png"), "--frames", "1",
                       "--window", "4000x3000"], xvfb_display)
    assert result.returncode == 0, result.stdout + result.stderr
    height, width = read_png(tmp_path / "w.png").shape[:2]
    said = f"--window 4000x3000: the window opened at {width}x{height}"
    assert ((width, height) != (4000, 3000)) == (said in result.stderr), (width, height, result.stderr)


@pytest.mark.gl
def test_headless_command_panels_state_and_screenshot(xvfb_display, tmp_path):
    arguments = ["icosphere:subdivisions=3", "--size", "160x120", "--shading", "gouraud", "--fov", "50",
                 "--near", "1.2", "--far", "9", "--eye", "0.4", "0.3", "3", "--rotate", "10", "20", "0"]
    result = run_view([*arguments, "--screenshot", str(tmp_path / "window.png"), "--frames", "4",
                       "--panels-out", str(tmp_path / "panels"), "--state-out", str(tmp_path / "state.json"),
                       "--window", "1100x700"], xvfb_display)
    assert result.returncode == 0, result.stdout + result.stderr
    document = json.loads((tmp_path / "state.json").read_text())
    assert tuple(document) == STATE_KEYS + RENDER_KEYS
    assert document["shading"] == "gouraud" and document["fov_y"] == 50.0 and document["size"] == [160, 120]
    assert (document["near"], document["far"]) == (1.2, 9.0)
    scene = sphere_scene((160, 120), "gouraud").replace(
        camera=sr.Camera(eye=(0.4, 0.3, 3.0), fov_y=50.0, near=1.2, far=9.0),
        model_params={"translate": (0.0, 0.0, 0.0), "rotate_deg": (10.0, 20.0, 0.0), "scale": 1.0})
    reference = compare_scene(scene, "shared")
    assert document["passed"] is True and reference.passed
    for key, metric in (("coverage_mismatches", "coverage_mismatches"), ("triangle_mismatches", "triangle_id_mismatches"),
                        ("depth_max_abs", "depth_max_abs"), ("color_max_abs", "color_max_abs")):
        assert document[key] == reference.metrics[metric], key
    expected = reference.reference  # sr.render of the same state
    for name, render in (("softraster", expected), ("gl", reference.candidate)):
        image = read_png(tmp_path / "panels" / f"{name}.png")
        assert image.shape[:2] == (120, 160)
        shown = np.any(image[..., :3] > 0, axis=-1)  # Gouraud: every covered pixel is lit >= ambient 0.1
        assert shown.sum() > 2000
        assert np.array_equal(shown, expected.coverage), name
        assert np.array_equal(image, to_unorm8(render.color)), name
    diff = read_png(tmp_path / "panels" / "diff.png")
    assert diff.shape[:2] == (120, 160)
    window = read_png(tmp_path / "window.png")
    assert window.shape[:2] == (700, 1100) and len(np.unique(window.reshape(-1, window.shape[-1]), axis=0)) > 50


@pytest.mark.gl
def test_headless_command_honours_the_depth_buffer_overrides(xvfb_display, tmp_path):
    arguments = ["icosphere:subdivisions=2", "--size", "64x48", "--shading", "gouraud", "--eye", "0", "0", "3",
                 "--depth-format", "unorm16", "--depth-mode", "reversed"]
    result = run_view([*arguments, "--screenshot", str(tmp_path / "w.png"), "--frames", "1", "--panels-out",
                       str(tmp_path / "panels"), "--state-out", str(tmp_path / "s.json")], xvfb_display)
    assert result.returncode == 0, result.stdout + result.stderr
    document = json.loads((tmp_path / "s.json").read_text())
    assert tuple(document) == STATE_KEYS + RENDER_KEYS and document["passed"] is True
    assert (document["depth_format"], document["depth_mode"]) == ("unorm16", "reversed")
    scene = sphere_scene((64, 48), "gouraud", subdivisions=2).replace(depth_format="unorm16", depth_mode="reversed")
    expected = scene.render()
    assert np.array_equal(read_png(tmp_path / "panels" / "softraster.png"), to_unorm8(expected.color))
    gl_image = read_png(tmp_path / "panels" / "gl.png")
    assert np.array_equal(np.any(gl_image[..., :3] > 0, axis=-1), expected.coverage)
    assert read_png(tmp_path / "panels" / "diff.png").shape[:2] == (48, 64)


@pytest.mark.gl
def test_headless_command_exits_1_when_the_comparison_fails(xvfb_display, tmp_path):
    result = run_view(["icosphere:subdivisions=2", "--size", "64x48", "--shading", "phong", "--tolerance",
                       "color_max_abs=0", "--screenshot", str(tmp_path / "w.png"), "--state-out",
                       str(tmp_path / "s.json"), "--frames", "1"], xvfb_display)
    document = json.loads((tmp_path / "s.json").read_text())
    assert result.returncode == 1 and document["passed"] is False and document["color_max_abs"] > 0, result.stderr
    assert "FAIL" in result.stdout


def test_bad_input_and_no_display_are_one_clear_error(tmp_path):
    environment = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = run_view(["icosphere", "--screenshot", str(tmp_path / "w.png")], None, env=environment)
    assert result.returncode == 2 and "xvfb-run -a -s '-screen 0 1280x800x24' softraster view" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    # a DISPLAY no X server answers: one line (GLFW printed "Glfw Error 65550: ... Failed to open display" first)
    assert not os.path.exists("/tmp/.X11-unix/X4321")
    result = run_view(["icosphere", "--screenshot", str(tmp_path / "w.png")], None, env={**environment, "DISPLAY": ":4321"})
    assert result.returncode == 2 and "the X display ':4321' (DISPLAY) cannot be opened" in result.stderr, result.stderr
    assert "Glfw" not in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
    for arguments, expected in ((["icosphere", "--near", "30"], "near"), (["nowhere.obj"], "nowhere.obj"),
                                (["icosphere", "--tolerance", "colour=1"], "colour"),
                                (["icosphere", "--state-out", str(tmp_path / "s.json")], "--screenshot"),
                                (["icosphere", "--window", "100x100"], "--window: expected a window of at least 640x400"),
                                (["icosphere", "--window", "0x0"], "--window"),
                                (["icosphere", "--timeout", "0"], "--timeout: expected a number of seconds > 0"),
                                (["icosphere", "--timeout", "nan"], "--timeout"),
                                (["icosphere", "--size", "64x48", "--inspect", "70", "10"],
                                 "--inspect: expected a pixel with column < 64 and row < 48"),
                                (["icosphere", "--inspect", "9999", "10"],  # the frame follows its panel: beyond the window
                                 "--inspect: expected a pixel of the frame, which follows its panel inside the 1280x800"),
                                (["icosphere", "--state-out", str(tmp_path / "s.json")], "--screenshot too (the headless run)\n")):
        result = run_view(arguments, None, env=environment)
        assert result.returncode == 2 and expected in result.stderr and "Traceback" not in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not (tmp_path / "w.png").exists() and not (tmp_path / "s.json").exists()
    # without imgui-bundle: what to install, status 2
    blocked = tmp_path / "blocked" / "imgui_bundle"
    blocked.mkdir(parents=True)
    (blocked / "__init__.py").write_text("raise ImportError('imgui_bundle blocked by the test')\n")
    result = run_view(["icosphere"], None, env={**environment, "PYTHONPATH": str(blocked.parent)})
    assert result.returncode == 2 and "pip install 'softraster[viewer]'" in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.gl
def test_an_inspected_pixel_beyond_the_panels_frame_is_moved_and_said(xvfb_display, tmp_path):
    """--inspect 900 10 fits the 1280x800 window but not the frame that follows its panel (about
    300 wide): the inspector pins the nearest pixel of the frame, and the headless run says so (the
    window's status line says it too)."""
    result = run_view(["icosphere:subdivisions=1", "--inspect", "900", "10", "--screenshot", str(tmp_path / "w.png")],
                      xvfb_display)
    assert result.returncode == 0 and (tmp_path / "w.png").exists(), result.stderr
    warning = [line for line in result.stderr.splitlines() if "--inspect (900, 10)" in line]
    assert len(warning) == 1 and "softraster view: warning: --inspect (900, 10): outside the " in warning[0], result.stderr
    width = int(warning[0].split("outside the ")[1].split("x")[0])
    assert f"the inspector pinned ({width - 1}, 10)" in warning[0] and width < 900


@pytest.mark.gl
def test_gl_context_failure_is_one_clear_error(xvfb_display, tmp_path):
    """softraster's EGL context cannot be made (no EGL vendor): status 2 and the install hint."""
    environment = {**os.environ, "__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "none.json")}
    result = run_view(["icosphere:subdivisions=1", "--size", "32x24", "--screenshot", str(tmp_path / "w.png")],
                      xvfb_display, env=environment)
    assert result.returncode == 2 and "no headless OpenGL" in result.stderr and "apt-get install" in result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "w.png").exists()



# --- the window, driven by the Dear ImGui Test Engine (in a subprocess) ------------------------------------

#: The checks of :func:`gui_test`, in the order they run (each a test below).
GUI_CHECKS = ("sliders_change_the_camera_and_both_panels", "drag_renders_reduced_then_full",
              "refused_near_shows_a_message", "every_program", "every_model", "failed_mesh_load_keeps_the_model",
              "resize_aspect_follows_sphere_round", "inspector_equals_sr_render", "depth_buffer_combo",
              "orbit_zoom_and_pin",
              "save_reproduced_by_render", "warning_shown_in_the_window", "background_is_the_gl_clear", "reset")


def gui_test(ctx, app, results: dict, save_dir: str) -> None:
    """The Test Engine test: drives the window, records {check: "ok" or the failure} in ``results``."""
    from imgui_bundle import hello_imgui, imgui

    state, session = app.state, app.session

    def settle(seconds=90.0):
        deadline = time.monotonic() + seconds  # in time, not frames: a loaded machine draws few frames
        while time.monotonic() < deadline:
            ctx.yield_()
            if session.settled() and all(app.texture_revisions.get(p) == state.revision
                                         for p in ("gl", "softraster", "difference")):
                return
        raise AssertionError(f"not settled after {seconds} s: {session.errors()}")

    def combo(label, item):
        # the Test Engine's wildcards do not find combos: refer to them from their child window
        ctx.set_ref(ctx.window_info("//softraster view/controls").window)
        ctx.combo_click(f"{label}/{item}")

    def engine_ok(what):
        assert not ctx.is_error(), f"Test Engine error after {what}"

    def check(name, body):
        start = time.perf_counter()
        try:
            body()
            results[name] = "ok"
        except Exception as error:  # recorded, the next checks still run
            import traceback

            results[name] = f"{type(error).__name__}: {error}\n{traceback.format_exc(limit=3)}"
        results.setdefault("seconds", {})[name] = round(time.perf_counter() - start, 2)
        if ctx.is_error():
            results[name] = results[name] if results[name] != "ok" else "Test Engine error"
            ctx.recover_from_ui_context_errors() if hasattr(ctx, "recover_from_ui_context_errors") else None

    settle()

    def sliders():
        for label, field, value in (("fov (deg)", "fov_y", 61.5), ("near", "near", 0.75), ("far", "far", 12.5)):
            before = dict(renders=dict(session.renders), revision=state.revision)
            ctx.item_input_value(f"//**/{label}", value)
            engine_ok(label)
            settle()
            assert getattr(state.scene.camera, field) == pytest.approx(value, rel=1e-6), (label, state.scene.camera)
            assert state.revision > before["revision"]
            assert session.gl.revision == session.numpy.revision == state.revision
            assert session.renders["gl"] > before["renders"]["gl"] and session.renders["numpy"] > before["renders"]["numpy"]
        for label, key in (("scale", "scale"), ("shininess", None)):
            revision = state.revision
            ctx.item_input_value(f"//**/{label}", 0.8 if key else 12.0)
            engine_ok(label)
            settle()
            assert state.revision > revision
        assert state.scene.model_params["scale"] == pytest.approx(0.8) and state.scene.material.shininess == pytest.approx(12.0)

    def drag():
        reduced, fov = session.renders["numpy_reduced"], state.scene.camera.fov_y
        ctx.item_drag_with_delta("//**/fov (deg)", (60.0, 0.0))
        engine_ok("drag")
        settle()
        assert state.scene.camera.fov_y != fov
        assert session.renders["numpy_reduced"] > reduced, "no reduced render while dragging"
        assert not session.numpy.reduced and session.numpy.framebuffer.size == state.scene.size

    def refused():
        camera, revision = state.scene.camera, state.revision
        ctx.item_input_value("//**/near", 30.0)  # far is 12.5
        engine_ok("near 30")
        ctx.yield_(3)
        assert state.scene.camera == camera and state.revision == revision
        assert state.message and "near" in state.message and "below far" in state.message

    def programs():
        for name in ("depth", "linear_depth", "gouraud", "phong", "flat", "normals"):
            combo("program", name)
            engine_ok(name)
            settle()
            assert state.scene.shading == name
            assert session.difference.numbers["passed"], (name, session.difference.numbers)
            assert np.array_equal(session.numpy.framebuffer.color, state.scene.render().color), name

    def models():
        for index, choice in enumerate(state.choices):
            combo("model", choice.label)
            engine_ok(choice.label)
            settle()
            assert state.model == index and state.scene.mesh_spec == choice.spec, (choice.label, state.message)
            assert session.numpy.framebuffer.coverage.any(), choice.label
        combo("model", state.choices[0].label)
        settle()

    def failed_load():
        scene = state.scene
        ctx.item_input_value("//**/mesh file", "/nonexistent/broken.obj")
        ctx.item_click("//**/load")
        engine_ok("load")
        ctx.yield_(3)
        assert state.scene is scene and "not loaded" in (state.message or ""), state.message

    def resize():
        for window in ((1100, 700), (720, 720)):
            hello_imgui.change_window_size(window)
            for _ in range(5):
                ctx.yield_()
            settle()
            image_min, shown = app.panel_rects["softraster"]
            width, height = state.scene.size
            assert abs(width / height - shown[0] / shown[1]) < 0.01, (state.scene.size, shown)  # aspect = the panel's
            rows, columns = np.nonzero(session.numpy.framebuffer.coverage)
            across, down = columns.max() - columns.min() + 1, rows.max() - rows.min() + 1
            camera = state.scene.camera
            distance = float(np.linalg.norm(np.subtract(camera.eye, camera.target)))
            radius = state.scene.model_params["scale"]
            diameter = height * math.tan(math.asin(radius / distance)) / math.tan(math.radians(camera.fov_y / 2))
            assert abs(across - diameter) <= 2 and abs(down - diameter) <= 2, (window, across, down, diameter)

    def inspector():
        image_min, shown = app.panel_rects["softraster"]
        width, height = state.scene.size
        expected_fb = state.scene.render()
        gl_fb = session.call_gl(lambda: state.scene.render(backend="gl", mode=state.mode))
        rows, columns = np.nonzero(expected_fb.coverage)
        for column, row in ((int(np.median(columns)), int(np.median(rows))), (1, 1)):
            x = image_min[0] + (column + 0.5) * shown[0] / width
            y = image_min[1] + (row + 0.5) * shown[1] / height
            ctx.mouse_move_to_pos(imgui.ImVec2(x, y))
            ctx.yield_(2)
            values = app.inspected
            position = imgui.get_io().mouse_pos  # the Test Engine puts the mouse on whole pixels
            column, row = pixel_at((position.x, position.y), image_min, shown, (width, height))
            assert values is not None and values["pixel"] == (column, row), (column, row, values)
            camera = state.scene.camera
            assert values["softraster"] == {**pixel_values(expected_fb, column, row, camera.near, camera.far),
                                            "revision": state.revision, "reduced": False}
            assert values["gl"] == {**pixel_values(gl_fb, column, row, camera.near, camera.far),
                                    "revision": state.revision, "reduced": False}
        assert app.inspected["softraster"]["triangle_id"] == -1  # (1, 1) is background

    def orbit_zoom_pin():
        image_min, shown = app.panel_rects["gl"]
        centre = imgui.ImVec2(image_min[0] + shown[0] / 2, image_min[1] + shown[1] / 2)
        camera = state.scene.camera
        distance = np.linalg.norm(np.subtract(camera.eye, camera.target))
        ctx.mouse_move_to_pos(centre)
        ctx.mouse_drag_with_delta(imgui.ImVec2(60.0, 0.0))
        engine_ok("orbit")
        settle()
        moved = state.scene.camera
        assert moved.eye != camera.eye and np.linalg.norm(np.subtract(moved.eye, moved.target)) == pytest.approx(distance)
        ctx.mouse_move_to_pos(centre)
        ctx.mouse_wheel_y(2.0)
        settle()
        assert np.linalg.norm(np.subtract(state.scene.camera.eye, moved.target)) == pytest.approx(distance * 0.81, rel=1e-6)
        ctx.mouse_move_to_pos(centre)
        ctx.mouse_click(0)
        ctx.yield_(2)
        width, height = state.scene.size
        assert app.pinned is not None and abs(app.pinned[0] - width // 2) <= 1 and abs(app.pinned[1] - height // 2) <= 1
        # the pinned pixel's derivation comes from softraster explain, for this state and pixel
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            ctx.yield_()
            explanation = session.explanation
            if explanation is not None and (explanation.revision, explanation.pixel) == (state.revision, app.pinned):
                break
        assert explanation.error is None and (explanation.revision, explanation.pixel) == (state.revision, app.pinned)
        column, row = app.pinned
        fb = session.numpy.framebuffer
        assert explanation.report["triangle_id"] == fb.triangle_id[row, column] >= 0
        assert np.float32(explanation.report["depth"]) == fb.depth[row, column]
        assert explanation.text.startswith(f"pixel ({column}, {row})")

    def save():
        ctx.item_click("//**/save (Ctrl+S)")
        engine_ok("save")
        deadline = time.monotonic() + 90
        while not app.saved and time.monotonic() < deadline:
            ctx.yield_()
        assert app.saved, state.message
        folder = app.saved[-1]
        out = os.path.join(folder, "arrays.npz")
        result = subprocess.run([sys.executable, "-m", "softraster", "render", os.path.join(folder, "scene.toml"),
                                 "-o", os.path.join(folder, "render.png"), "--save-arrays", out],
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stderr
        with np.load(out) as arrays:
            for key, value in session.numpy.framebuffer.arrays().items():
                assert np.array_equal(arrays[key], value), key
        assert np.array_equal(read_png(os.path.join(folder, "softraster.png")), to_unorm8(session.numpy.framebuffer.color))
        # softraster compare on the saved scene: the numbers of the viewer's difference panel
        result = subprocess.run([sys.executable, "-m", "softraster", "compare", os.path.join(folder, "scene.toml"),
                                 "--mode", state.mode, "--json", "--no-progress"], capture_output=True, text=True,
                                timeout=120)
        assert result.returncode == 0, result.stderr
        metrics = json.loads(result.stdout)["comparisons"][0]["metrics"]
        saved_state = json.loads(open(os.path.join(folder, "state.json")).read())
        for key, metric in (("coverage_mismatches", "coverage_mismatches"), ("triangle_mismatches", "triangle_id_mismatches"),
                            ("depth_max_abs", "depth_max_abs"), ("color_max_abs", "color_max_abs")):
            assert saved_state[key] == metrics[metric] == session.difference.numbers[key], key
        ctx.key_press(imgui.Key.mod_ctrl | imgui.Key.s)  # the shortcut
        deadline = time.monotonic() + 90
        while len(app.saved) < 2 and time.monotonic() < deadline:
            ctx.yield_()
        assert len(app.saved) == 2 and app.saved[1] != folder

    def warning_shown():
        assert app.shown_warnings == [], app.shown_warnings
        assert state.set_camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 9.0)), state.message  # away from the sphere
        settle()
        for _ in range(3):
            ctx.yield_()  # the controls drawn with the final results
        assert any("nothing covered" in w for w in app.shown_warnings), app.shown_warnings

    def background():  # no layer of Dear ImGui's over the whole window: the clear has the colour it gave
        bg = imgui.get_style().color_(imgui.Col_.window_bg)
        clear = hello_imgui.get_runner_params().imgui_window_params.background_color
        assert (clear.x, clear.y, clear.z, clear.w) == pytest.approx((bg.x * bg.w, bg.y * bg.w, bg.z * bg.w, 1.0)), \
            ((clear.x, clear.y, clear.z, clear.w), (bg.x, bg.y, bg.z, bg.w))

    def reset():
        ctx.item_click("//**/reset")
        engine_ok("reset")
        settle()
        assert state.scene.camera == state.base.camera and state.scene.shading == state.base.shading

    def depth_buffer():
        combo("depth format", "unorm16")
        engine_ok("depth format")
        settle()
        assert state.scene.depth_format == "unorm16" and session.numpy.framebuffer.depth_code is not None
        assert session.gl.framebuffer.depth_code is not None and session.difference.numbers["passed"]
        assert session.difference.comparison.tolerances["depth_code_mismatches"] == 0
        rows, columns = np.nonzero(session.numpy.framebuffer.coverage)
        column, row = int(np.median(columns)), int(np.median(rows))
        expected = state.scene.render()
        values = app.inspect((column, row))
        for name in ("softraster", "gl"):
            assert values[name]["depth_code"] == int(expected.depth_code[row, column]), (name, values[name])
            assert values[name]["object_id"] == 0
        combo("depth format", "float32")
        settle()
        assert state.scene.depth_format == "float32" and session.numpy.framebuffer.depth_code is None
        combo("numpy precision", "float64")  # the numpy panel's lit arithmetic; GL's stays float32
        engine_ok("numpy precision")
        settle()
        assert state.scene.precision == "float64" and session.numpy.framebuffer.info["precision"] == "float64"
        assert session.difference.numbers["passed"]
        combo("numpy precision", "float32")
        settle()
        assert state.scene.precision == "float32"

    for name, body in zip(GUI_CHECKS, (sliders, drag, refused, programs, models, failed_load, resize, inspector,
                                       depth_buffer, orbit_zoom_pin, save, warning_shown, background, reset)):
        check(name, body)


def run_gui_tests(out_path: str, save_dir: str) -> None:
    """Open the viewer on a unit icosphere and run :func:`gui_test`; write the results as JSON."""
    from softraster.viewer.app import run_viewer

    scene = sphere_scene(subdivisions=3)
    state = ViewerState(scene)
    results: dict = {}
    try:
        run_viewer(state, window_size=(780, 720), save_dir=save_dir,
                   test_function=lambda ctx, app: gui_test(ctx, app, results, save_dir))
    except Exception as error:  # the engine's own verdict, after the checks were recorded
        results.setdefault("engine", f"{type(error).__name__}: {str(error)[-3000:]}")
    with open(out_path, "w") as stream:
        json.dump(results, stream, indent=2)


@pytest.fixture(scope="module")
def gui_results(xvfb_display, tmp_path_factory):
    if not os.environ.get("CI") and __import__("importlib").util.find_spec("imgui_bundle") is None:
        pytest.skip("imgui-bundle is not installed (pip install 'softraster[viewer]')")
    folder = tmp_path_factory.mktemp("gui")
    out = folder / "results.json"
    environment = {**os.environ, "DISPLAY": xvfb_display}
    result = subprocess.run([sys.executable, os.path.abspath(__file__), "gui", str(out), str(folder / "saved")],
                            capture_output=True, text=True, timeout=300, env=environment, cwd=str(folder))
    assert out.exists(), f"the GUI test process died (status {result.returncode}):\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    return json.loads(out.read_text()), result


@pytest.mark.gl
@pytest.mark.parametrize("name", GUI_CHECKS)
def test_window_through_the_test_engine(gui_results, name):
    results, process = gui_results
    assert results.get(name) == "ok", f"{results.get(name, 'not run')} {results.get('seconds')}\n{results.get('engine', '')}\n{process.stderr[-2000:]}"


@pytest.mark.gl
def test_window_shows_warnings_not_stderr(gui_results):
    results, process = gui_results
    assert results.get("warning_shown_in_the_window") == "ok"
    assert "nothing covered" not in process.stderr, process.stderr[-2000:]


@pytest.mark.gl
def test_window_test_engine_verdict(gui_results):
    results, process = gui_results
    assert "engine" not in results and process.returncode == 0, f"{results.get('engine')}\n{process.stderr[-2000:]}"


# --- idling and Ctrl+C in an interactive window (in a subprocess) -----------------------------------------


def run_idle_script(out_path: str) -> None:
    """Open the window interactively (no automation: it may idle) on an icosphere, with an
    ``on_frame`` hook that waits for hello_imgui to idle, counts the idle frames, changes the fov
    (the window must leave idling until the new state is shown and idle again), then sends
    itself SIGINT; records what it saw and how run_viewer ended, as JSON."""
    import signal as signals

    from softraster.viewer.app import IDLE_FPS, run_viewer

    state = ViewerState(sphere_scene(size=(96, 72), subdivisions=2))
    seen = {"phase": "first idle", "idle_fps": IDLE_FPS, "busy_frames_idling": 0}
    start = time.monotonic()

    def on_frame(app):
        now = time.monotonic()
        idling = app.hello_imgui.get_runner_params().fps_idling
        if now - start > 150:
            seen["timeout"] = seen["phase"]
            app.hello_imgui.get_runner_params().app_shall_exit = True
            return
        if not app.quiet() and idling.enable_idling:
            seen["busy_frames_idling"] += 1  # work pending, and the window allowed to idle: a bug
        if seen["phase"] == "first idle" and idling.is_idling:
            seen.update(phase="counting", count_from=now, count_frames=0, first_idle_after=round(now - start, 2),
                        pinned=list(app.pinned), size=list(app.state.scene.size), message=app.state.message)
        elif seen["phase"] == "counting":
            seen["count_frames"] += 1
            if now - seen["count_from"] >= 2.0:
                seen["idle_frames_per_second"] = seen["count_frames"] / (now - seen["count_from"])
                seen["revision_before"] = app.state.revision
                assert app.state.set_camera(fov_y=52.0), app.state.message
                seen["phase"] = "changed"
        elif seen["phase"] == "changed":
            seen["enable_idling_after_change"] = bool(idling.enable_idling)  # this frame's decision
            seen["phase"] = "second idle"
        elif seen["phase"] == "second idle" and idling.is_idling and app.session.quiet():
            session = app.session
            seen["shown_after_change"] = [session.gl.revision, session.numpy.revision, session.difference.revision,
                                          app.state.revision, session.numpy.reduced]
            seen["phase"] = "interrupted"
            os.kill(os.getpid(), signals.SIGINT)  # Ctrl+C: the window closes at the next frame
        elif seen["phase"] == "interrupted":
            seen["frames_after_interrupt"] = seen.get("frames_after_interrupt", 0) + 1

    try:
        run_viewer(state, window_size=(640, 400), on_frame=on_frame, pinned=(9999, 9999))  # beyond the frame
        seen["ended"] = "returned"
    except KeyboardInterrupt:
        seen["ended"] = "KeyboardInterrupt"
    seen["handler_restored"] = signals.getsignal(signals.SIGINT) is signals.default_int_handler
    with open(out_path, "w") as stream:
        json.dump(seen, stream, indent=2)


@pytest.mark.gl
def test_an_unchanging_window_idles_and_wakes_for_a_change_and_ctrl_c_closes_it(xvfb_display, tmp_path):
    """hello_imgui idles only while nothing is pending (at most IDLE_FPS frames a second, not the
    60 of MAX_FPS), leaves idling the frame the state changes, shows the new state, idles again;
    SIGINT closes the window at the next frame and run_viewer raises KeyboardInterrupt. The window
    opens pinned beyond its frame: the pin moves to the last pixel, with a message."""
    if not os.environ.get("CI") and __import__("importlib").util.find_spec("imgui_bundle") is None:
        pytest.skip("imgui-bundle is not installed (pip install 'softraster[viewer]')")
    out = tmp_path / "idle.json"
    result = subprocess.run([sys.executable, os.path.abspath(__file__), "idle", str(out)], capture_output=True,
                            text=True, timeout=240, env={**os.environ, "DISPLAY": xvfb_display}, cwd=str(tmp_path))
    assert out.exists(), f"status {result.returncode}:\n{result.stdout[-2000:]}\n{result.stderr[-2000:]}"
    seen = json.loads(out.read_text())
    assert "timeout" not in seen, seen
    assert seen["busy_frames_idling"] == 0, seen
    assert seen["idle_frames_per_second"] <= seen["idle_fps"] + 1.0, seen  # idling: 1 / IDLE_FPS s a frame at least
    assert seen["enable_idling_after_change"] is False, seen
    gl, numpy, difference, revision, reduced = seen["shown_after_change"]
    assert gl == numpy == difference == revision > seen["revision_before"] and not reduced, seen
    assert seen["ended"] == "KeyboardInterrupt" and seen["frames_after_interrupt"] <= 2, seen
    assert seen["handler_restored"], seen
    width, height = seen["size"]  # a pin beyond the frame is moved into it, and the window says so
    assert seen["pinned"] == [width - 1, height - 1] and "(9999, 9999) is outside" in (seen["message"] or ""), seen


@pytest.mark.gl
def test_ctrl_c_closes_the_interactive_command(xvfb_display, tmp_path):
    """``softraster view`` in a terminal, Ctrl+C: "interrupted", exit status 130, no traceback."""
    if not os.environ.get("CI") and __import__("importlib").util.find_spec("imgui_bundle") is None:
        pytest.skip("imgui-bundle is not installed (pip install 'softraster[viewer]')")
    process = subprocess.Popen([sys.executable, "-m", "softraster", "view", "icosphere:subdivisions=2", "--size",
                                "96x72", "--window", "640x400", "--save-dir", str(tmp_path / "saved")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=str(tmp_path),
                               env={**os.environ, "DISPLAY": xvfb_display})
    try:
        time.sleep(10.0)  # the window open (earlier, the command line's own Ctrl+C handling answers the same)
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 130, (process.returncode, stdout[-1000:], stderr[-2000:])
    assert "interrupted" in stderr and "Traceback" not in stderr, stderr[-2000:]


@pytest.mark.parametrize("size, factor", [((1023, 767), 4), ((1023, 1022), 4), ((10, 7), 4), ((3, 1), 4),
                                          ((641, 479), 2), ((1, 1), 2)])
def test_the_reduced_size_is_the_size_over_the_factor_rounded(size, factor):
    """viewer.state.reduced_size: (W, H) divided by the factor, rounded to the nearest whole pixel
    (Python's round: halves to even), at least 1 each: the dragged preview keeps the panel's aspect
    as closely as whole pixels can (1023 / 4 = 255.75 is 256, not 255)."""
    from softraster.viewer.state import reduced_size

    expected = tuple(max(1, round(n / factor)) for n in size)
    assert reduced_size(size, factor) == expected
    if size == (1023, 1022):
        assert reduced_size(size, factor) == (256, 256)


def _small_state():
    from softraster.viewer.state import ViewerState

    spec = MeshSpec(builtin="icosphere", parameters={"subdivisions": 1})
    mesh, _ = load_scene_mesh(spec, None)
    scene = Scene(mesh=mesh, mesh_spec=spec, camera=sr.Camera(eye=(0.0, 0.0, 3.0)), size=(32, 24), name="sphere")
    return ViewerState(scene)


def test_changing_the_gl_mode_is_a_new_revision_and_the_same_mode_is_not():
    """ViewerState.set_mode: renders are requested per revision, so a new GL input mode (the GL
    panel renders anew with it) counts as one; the mode it already has does not."""
    state = _small_state()
    from softraster.compare import MODES

    other = next(mode for mode in MODES if mode != state.mode)
    before = state.revision
    assert state.set_mode(other) and state.mode == other and state.revision == before + 1
    assert state.set_mode(other) and state.revision == before + 1
    assert not state.set_mode("no such mode") and state.revision == before + 1


def test_zoom_keeps_the_distance_within_its_range_both_ways():
    """viewer.state.zoom: the distance to the target times the factor, kept within ZOOM_RANGE (so a
    long wheel spin can neither reach the target nor run off to infinity); the direction is kept."""
    from softraster.viewer.state import ZOOM_RANGE, zoom

    camera = sr.Camera(eye=(0.0, 0.0, 3.0))
    far = zoom(camera, 1e9)
    assert np.linalg.norm(far.eye) == ZOOM_RANGE[1] and math.isclose(far.eye[2], ZOOM_RANGE[1])
    near = zoom(camera, 1e-9)
    assert np.linalg.norm(near.eye) == ZOOM_RANGE[0] and near.eye[2] > 0


def test_a_model_index_past_the_catalogue_is_refused_with_a_message():
    """ViewerState.select_model: an index outside [0, len(choices) - 1] is refused (False, a message,
    the model kept), the last index itself is taken."""
    state = _small_state()
    count = len(state.choices)
    assert not state.select_model(count) and state.model == 0 and "refused: model" in state.message
    assert not state.select_model(-1) and state.model == 0
    assert state.select_model(count - 1) and state.model == count - 1  # the last index itself is taken


if __name__ == "__main__":
    if sys.argv[1:] == ["session"]:
        for check in SESSION_CHECKS:
            check()
            print(check.__name__, flush=True)
    elif len(sys.argv) == 4 and sys.argv[1] == "gui":
        run_gui_tests(sys.argv[2], sys.argv[3])
    elif len(sys.argv) == 3 and sys.argv[1] == "idle":
        run_idle_script(sys.argv[2])
    else:
        sys.exit(f"usage: {sys.argv[0]} session | gui RESULTS.json SAVE_DIR | idle RESULTS.json")
