"""``softraster explain``: agrees with the framebuffer at random pixels of every scene, gives the
hand-derived numbers on hand-built cases, says why empty pixels are empty, and its JSON has
the documented keys."""

from __future__ import annotations

import json
import pathlib
import warnings
import zlib

import numpy as np
import pytest

import softraster as sr
from softraster.cli import main
from softraster.errors import ParameterError
from softraster.explain import explain_pixel, format_report, to_json
from softraster.figures import is_figure_file, load_figure
from softraster.scene import load_scene
from softraster.primitives import icosphere
from reference import brute_force

REPO = pathlib.Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"

#: The keys docs/explain.md documents (with "gl" when --gl is given).
KEYS = {"format", "pixel", "window_pixel", "size", "shading", "cull", "depth_format", "depth_mode", "objects",
        "pixel_centre", "pixel_centre_fixed", "triangle_id", "object_id", "depth", "depth_code", "color", "color_8bit", "bary", "reason", "candidates", "depth_test", "vertices",
        "clipping", "culling", "edges", "barycentrics", "depth_codes", "lighting"}


def scenes():
    params = []
    for path in sorted(SCENES.glob("*.toml")):
        if is_figure_file(path):
            panels = load_figure(path, (40, 36)).panels
            picks = {"fig03_near": [1, 3, 4], "fig04_far": [2], "fig10_monkey_shading": [0, 1, 2],
                     "fig11_cow_shading": [0, 2],  # and every depth buffer of the z-fighting scenes (several objects)
                     "zfight_decal": range(len(panels)), "zfight_planes": range(len(panels))}.get(path.stem, [0])
            params += [pytest.param(panels[i].scene, id=f"{path.stem}#{i}") for i in picks]
        else:
            params.append(pytest.param(load_scene(path).replace(size=(40, 36)), id=path.stem))
    return params


def assert_agrees(report, framebuffer, x, y):
    assert report["triangle_id"] == framebuffer.triangle_id[y, x]
    assert np.float32(report["depth"]) == framebuffer.depth[y, x]
    np.testing.assert_array_equal(np.array(report["color"], np.float32), framebuffer.color[y, x])
    np.testing.assert_array_equal(np.array(report["bary"], np.float32), framebuffer.bary[y, x])
    assert report["color_8bit"] == sr.to_unorm8(framebuffer.color[y, x]).tolist()
    assert report["object_id"] == framebuffer.object_id[y, x]
    if framebuffer.depth_code is None:
        assert report["depth_code"] is None
    else:
        assert report["depth_code"] == framebuffer.depth_code[y, x]


@pytest.mark.parametrize("scene", scenes())
def test_explain_agrees_with_the_framebuffer_at_random_pixels(scene):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        framebuffer = scene.render()
    rng = np.random.default_rng(zlib.crc32(scene.name.encode()))  # the same pixels on every run
    covered, empty = np.argwhere(framebuffer.coverage), np.argwhere(~framebuffer.coverage)
    picks = [covered[i] for i in rng.choice(len(covered), min(8, len(covered)), replace=False)] if len(covered) else []
    picks += [empty[i] for i in rng.choice(len(empty), min(3, len(empty)), replace=False)] if len(empty) else []
    for y, x in picks:
        report = explain_pixel(scene, (int(x), int(y)))
        assert_agrees(report, framebuffer, int(x), int(y))
        assert KEYS <= set(report)
        json.loads(to_json(report))  # serialisable, no NaN
        assert f"fb.color[{y}, {x}]" in format_report(report)
        if report["triangle_id"] >= 0:
            winner = [t for t in report["depth_test"] if t["passes"]][-1]
            assert winner["face"] == report["triangle_id"] and report["reason"] == "covered"
            assert report["lighting"]["color"] == report["color"] or scene.shading in ("depth", "linear_depth")


def test_every_scene_file_is_explained():
    assert {p.id.split("#")[0] for p in scenes()} == {path.stem for path in SCENES.glob("*.toml")}
    formats = {(p.values[0].depth_format, p.values[0].depth_mode) for p in scenes()}
    assert {("float32", "standard"), ("unorm24", "standard"), ("unorm16", "standard"), ("float32", "reversed")} <= formats
    assert any(p.values[0].objects is not None for p in scenes())


# --------------------------------------------------------------------------- hand-built cases

SIZE = (16, 16)
#: Camera at the origin looking down -z with a 90 degree FOV: a point (X, Y, -1) lands at window
#: x = (X + 1) * 8, y = (Y + 1) * 8 (to float32 rounding, far below the 1/256-pixel grid), w = 1.
CAMERA = sr.Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y=90.0, near=0.5, far=2.0)


def on_plane(window_points, z=-1.0):
    """World points at depth -z that project onto the given window positions (16 x 16, fov 90)."""
    return [((wx / 8.0 - 1.0) * -z, (wy / 8.0 - 1.0) * -z, z) for wx, wy in window_points]


def explain_window(mesh, column, row, **kwargs):
    """Explain window pixel (column, row from the bottom) of a 16 x 16 frame."""
    return explain_pixel(mesh, (column, SIZE[1] - 1 - row), camera=CAMERA, size=SIZE, **kwargs)


def test_triangle_with_corners_on_pixel_centres():
    # corners at the centres of pixels (2, 2), (12, 2), (2, 12): fixed point (512, 512), (3072, 512), (512, 3072)
    mesh = sr.Mesh(np.array(on_plane([(2.5, 2.5), (12.5, 2.5), (2.5, 12.5)])), np.array([[0, 1, 2]]))
    report = explain_window(mesh, 5, 4)  # centre (5.5, 4.5) = fixed (1280, 1024)
    assert report["pixel_centre_fixed"] == [1280, 1024]
    assert report["vertices"]["fixed"] == [[512, 512], [3072, 512], [512, 3072]]
    assert report["culling"]["signed_area"] == 2560 * 2560 and report["culling"]["front_facing"]
    # E_k = dx (p.y - a.y) - dy (p.x - a.x), edge k from v[k+1] to v[k+2], by hand:
    # E0: a = (3072, 512), (dx, dy) = (-2560, 2560): -2560 * 512 - 2560 * (1280 - 3072) = 3276800
    # E1: a = (512, 3072), (dx, dy) = (0, -2560): 0 + 2560 * (1280 - 512) = 1966080 (a left edge)
    # E2: a = (512, 512), (dx, dy) = (2560, 0): 2560 * (1024 - 512) = 1310720 (a bottom edge)
    assert [e["value"] for e in report["edges"]] == [3276800, 1966080, 1310720]
    assert [e["inclusive"] for e in report["edges"]] == [False, True, True]
    assert [e["kind"] for e in report["edges"]] == ["right", "left", "bottom"]
    # screen barycentrics E_k / area = 0.5, 0.3, 0.2; all w = 1, so the perspective ones are the same
    np.testing.assert_allclose(report["barycentrics"]["screen"], [0.5, 0.3, 0.2], atol=1e-6)
    np.testing.assert_allclose(report["barycentrics"]["perspective"], [0.5, 0.3, 0.2], atol=1e-6)
    np.testing.assert_allclose(report["barycentrics"]["inv_w"], [1.0, 1.0, 1.0], rtol=1e-6)
    np.testing.assert_allclose(report["bary"], [0.5, 0.3, 0.2], atol=1e-6)
    # depth: z_ndc = (f + n - 2 f n / w) / (f - n) = (2.5 - 2) / 1.5 = 1/3, window depth (1/3 + 1) / 2 = 2/3
    assert report["depth"] == pytest.approx(2.0 / 3.0, abs=1e-6)
    assert report["depth_codes"]["unorm16"] == round(2.0 / 3.0 * 65535)
    assert report["depth_codes"]["unorm24"] == round(2.0 / 3.0 * (2**24 - 1))
    assert report["depth_codes"]["z_eye"] == pytest.approx(1.0, rel=1e-6)  # Z' = z_e / far = 1 / 2
    assert report["depth_codes"]["z_prime"] == pytest.approx(0.5, rel=1e-6)
    assert report["color"] == pytest.approx([2.0 / 3.0] * 3 + [1.0], abs=1e-6)  # shading "depth": gray = depth
    # the centre (2.5, 4.5) lies exactly on the left edge x = 2.5: E1 = 0, drawn (inclusive)
    on_left = explain_window(mesh, 2, 4)
    assert on_left["edges"][1]["value"] == 0 and on_left["edges"][1]["inclusive"] and on_left["triangle_id"] == 0
    assert "exactly on edge 1 (a left edge, inclusive)" in on_left["candidates"][0]["pieces"][0]["decision"]
    # ... and (7.5, 7.5) exactly on the hypotenuse x + y = 15, a right edge: E0 = 0, not drawn
    on_right = explain_window(mesh, 7, 7)
    assert on_right["triangle_id"] == -1 and on_right["candidates"][0]["pieces"][0]["edges"][0]["value"] == 0
    assert on_right["reason"] == "outside the edges of every candidate triangle"
    assert "E0 = 0 = 0 on a non-inclusive right edge" in on_right["candidates"][0]["pieces"][0]["decision"]


@pytest.mark.parametrize("winding", ["ccw", "cw"])
def test_centre_on_an_edge_shared_by_two_triangles_belongs_to_exactly_one(winding):
    # a square of pixel centres (2.5 .. 12.5)^2 cut along the diagonal; A below right, B above left.
    # On the diagonal, A's edge (12.5, 12.5) -> (2.5, 2.5) runs down: a left edge of A, inclusive;
    # B's edge (2.5, 2.5) -> (12.5, 12.5) runs up: a right edge of B, exclusive. So A owns it.
    a, b = [(2.5, 2.5), (12.5, 2.5), (12.5, 12.5)], [(2.5, 2.5), (12.5, 12.5), (2.5, 12.5)]
    if winding == "cw":
        a, b = a[::-1], b[::-1]
    mesh = sr.Mesh(np.array(on_plane(a + b)), np.array([[0, 1, 2], [3, 4, 5]]))
    framebuffer = sr.render(mesh, CAMERA, SIZE, "depth")
    for k in range(3, 12):
        report = explain_window(mesh, k, k)  # centre (k + 0.5, k + 0.5) on the diagonal
        assert report["triangle_id"] == 0 == framebuffer.triangle_id[SIZE[1] - 1 - k, k]
        by_face = {c["face"]: c["pieces"][0] for c in report["candidates"]}
        on_a = [e for e in by_face[0]["edges"] if e["value"] == 0]
        on_b = [e for e in by_face[1]["edges"] if e["value"] == 0]
        assert len(on_a) == len(on_b) == 1
        assert on_a[0]["inclusive"] and on_a[0]["kind"] == "left" and by_face[0]["covers"]
        assert not on_b[0]["inclusive"] and on_b[0]["kind"] == "right" and not by_face[1]["covers"]
        assert len(report["depth_test"]) == 1  # only one fragment reaches the depth test


def test_triangle_cut_by_the_near_plane():
    # near 1, far 3: z_clip = -2 z_e - 3, w = -z_e. v2 at z_e = -0.5 is in front of the near plane:
    # its near distance z + w = -2 + 0.5 = -1.5; v0, v1 at z_e = -2 have z + w = 1 + 2 = 3.
    camera = sr.Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y=90.0, near=1.0, far=3.0)
    mesh = sr.Mesh(np.array([(-1.5, -1.5, -2.0), (1.5, -1.5, -2.0), (0.0, 0.2, -0.5)]), np.array([[0, 1, 2]]))
    framebuffer = sr.render(mesh, camera, SIZE, "phong")
    row, column = np.argwhere(framebuffer.coverage)[len(np.argwhere(framebuffer.coverage)) // 2]
    report = explain_pixel(mesh, (int(column), int(row)), camera=camera, size=SIZE, shading="phong")
    assert_agrees(report, framebuffer, int(column), int(row))
    clipping = report["clipping"]
    assert clipping["status"] == "clipped" and clipping["outside"] == [[], [], ["near"]]
    [cut] = clipping["cuts"]
    assert cut["name"].startswith("near") and (cut["corners_before"], cut["corners_after"]) == (3, 4)
    # each new vertex is interpolated from v2, the corner nearer the plane: t = 1.5 / (1.5 + 3) = 1/3 in float32,
    # giving z_e = -0.5 + (-1.5) / 3 = -1 (on the near plane): clip z = -1, w = 1, exactly in float32
    assert [v["t"] for v in cut["new_vertices"]] == [float(np.float32(1.5) / np.float32(4.5))] * 2
    assert sorted(v["distances"] for v in cut["new_vertices"]) == [[-1.5, 3.0], [3.0, -1.5]]
    for new in cut["new_vertices"]:
        assert new["position"][2:] == [-1.0, 1.0]
        assert new["weights"][2] == pytest.approx(2.0 / 3.0, abs=1e-7)  # 1 - t of v2
    assert len(clipping["pieces"]) == 2
    assert report["lighting"]["terms"]["lights"][0]["N.L"] is not None
    # a pixel that only the clipped-away tip covered
    tip = explain_pixel(mesh, (8, 0), camera=camera, size=SIZE, shading="phong")
    assert tip["triangle_id"] == -1 == framebuffer.triangle_id[0, 8]


def test_reasons_for_empty_pixels():
    mesh = sr.Mesh(np.array(on_plane([(2.5, 2.5), (12.5, 2.5), (2.5, 12.5)])), np.array([[0, 1, 2]]))
    assert explain_window(mesh, 14, 1)["reason"] == "no triangle's box holds the pixel centre"
    assert explain_window(mesh, 11, 11)["reason"] == "outside the edges of every candidate triangle"
    culled = explain_window(mesh, 5, 4, cull="back")  # counter-clockwise: front facing, culled by "front"
    assert culled["triangle_id"] == 0
    culled = explain_window(mesh, 5, 4, cull="front")
    assert culled["triangle_id"] == -1 and culled["reason"].startswith("culled: face 0")
    # the near plane moved past the whole triangle (distance 1): clipped away
    far_camera = CAMERA.replace(near=1.5, far=3.0)
    away = explain_pixel(mesh, (5, 11), camera=far_camera, size=SIZE)
    assert away["reason"] == "clipped away: face 0 (outside near)" and away["triangle_id"] == -1
    for report in (away, explain_window(mesh, 14, 1)):
        assert report["vertices"] is None and report["lighting"] is None and report["bary"] == [0.0, 0.0, 0.0]


def test_faces_crossing_the_eye_plane_are_reported_clipped_away_where_the_near_plane_cut_them():
    """A floor that runs from behind the eye (w < 0 there) to far in front: the bottom rows of the
    frame see the floor nearer than the near plane, which the clipper cut away. explain says so
    (the line of sight meets the face in front of the eye, before the near plane), and an
    independent render with the near plane moved to 0.05 covers those pixels with the same face;
    the sky above the horizon meets the floor's plane only behind the eye: not "clipped away"."""
    floor = sr.Mesh(np.array([[-10.0, -1.0, 5.0], [10.0, -1.0, 5.0], [10.0, -1.0, -40.0], [-10.0, -1.0, -40.0]]),
                    np.array([[0, 1, 2], [0, 2, 3]]))
    size = (40, 30)
    camera = sr.Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), fov_y=60.0, near=3.0, far=100.0)
    clip = sr.clip_coordinates(floor, camera, size)
    assert (clip[:, 3] < 0).any() and (clip[:, 3] > 0).any()  # the precondition: the faces cross w = 0
    framebuffer = sr.render(floor, camera, size, "depth")
    closer = sr.render(floor, camera.replace(near=0.05), size, "depth")
    x, y = 20, size[1] - 1                                         # the bottom row, middle
    assert framebuffer.triangle_id[y, x] == -1 and closer.triangle_id[y, x] >= 0
    report = explain_pixel(floor, (x, y), camera=camera, size=size, shading="depth")
    assert report["reason"] == f"clipped away: face {int(closer.triangle_id[y, x])} (outside near)"
    checked = 0
    for x, y in [(3, 29), (36, 27), (20, 26), (5, 2), (20, 10)]:
        report = explain_pixel(floor, (x, y), camera=camera, size=size, shading="depth")
        assert_agrees(report, framebuffer, x, y)
        if framebuffer.triangle_id[y, x] == -1:
            checked += 1
            clipped = closer.triangle_id[y, x] >= 0                  # the brute-force answer
            assert report["reason"].startswith("clipped away") == clipped, (x, y, report["reason"])
    assert checked >= 4


def test_depth_ties_are_reported_in_draw_order():
    triangle = on_plane([(2.5, 2.5), (12.5, 2.5), (2.5, 12.5)])
    mesh = sr.Mesh(np.array(triangle * 2), np.array([[0, 1, 2], [3, 4, 5]]))
    report = explain_window(mesh, 5, 4)
    first, second = report["depth_test"]
    assert first["passes"] and not second["passes"] and second["tie"]
    assert second["why"] == "equal stored depth: the earlier triangle keeps the pixel"
    assert report["triangle_id"] == 0


def test_unorm16_codes_tie_where_float32_depths_differ():
    """The far triangle drawn first, a nearer one 1e-5 in front of it: float32 depths differ (the
    near one wins GL_LESS), unorm16 codes are equal (a tie: the first one keeps the pixel)."""
    far, near = on_plane([(2.5, 2.5), (12.5, 2.5), (2.5, 12.5)], -1.0), on_plane([(2.5, 2.5), (12.5, 2.5), (2.5, 12.5)], -0.99999)
    mesh = sr.Mesh(np.array(far + near), np.array([[0, 1, 2], [3, 4, 5]]))
    as_float = explain_window(mesh, 5, 4)
    assert as_float["triangle_id"] == 1 and as_float["depth_code"] is None
    report = explain_window(mesh, 5, 4, depth_format="unorm16")
    first, second = report["depth_test"]
    assert first["depth"] > second["depth"] and first["stored"] == second["stored"]  # the precondition
    assert first["stored"] == int(sr.depth.encode(first["depth"], "unorm16", "float32"))
    assert second["tie"] and not second["passes"] and report["triangle_id"] == 0
    assert report["depth_code"] == first["stored"] and report["depth"] == pytest.approx(first["stored"] / 65535, abs=1e-7)
    framebuffer = sr.render(mesh, CAMERA, SIZE, "depth", depth_format="unorm16")
    assert_agrees(report, framebuffer, 5, SIZE[1] - 1 - 4)


def test_reversed_z_and_several_objects():
    """depth_mode reversed (GL_GREATER, cleared to 0, near plane z >= 0) with two objects, each
    with its own model and cull mode: ids within each object, the object's index."""
    triangle = sr.Mesh(np.array(on_plane([(2.5, 2.5), (12.5, 2.5), (2.5, 12.5)])), np.array([[0, 1, 2]]))
    objects = [sr.Object(triangle, sr.model_matrix(translate=(0.0, 0.0, -0.5)), cull="front"),
               sr.Object(triangle, None, sr.Material(diffuse=0.3), cull="back")]
    framebuffer = sr.render(objects, CAMERA, SIZE, "phong", depth_mode="reversed")
    report = explain_pixel(objects, (5, SIZE[1] - 1 - 4), camera=CAMERA, size=SIZE, shading="phong", depth_mode="reversed")
    assert_agrees(report, framebuffer, 5, SIZE[1] - 1 - 4)
    # object 0 (counter-clockwise, culled by "front") would cover it too; object 1 draws it
    assert (report["object_id"], report["triangle_id"]) == (1, 0) and report["objects"] == 2
    assert [(c["object"], c["culled"]) for c in report["candidates"]] == [(0, True), (1, False)]
    assert report["depth_codes"]["buffer"]["test"] == "greater"
    assert report["depth_codes"]["z_eye"] == pytest.approx(1.0, rel=1e-6)  # linearize_reversed: the plane z = -1


def test_every_lit_shading_has_its_terms():
    scene = load_scene(SCENES / "torus_two_lights.toml").replace(size=(48, 48))
    framebuffer = scene.render()
    y, x = np.argwhere(framebuffer.coverage)[100]
    for shading in ("gouraud", "phong", "flat", "normals", "linear_depth"):
        report = explain_pixel(scene, (int(x), int(y)), shading=shading)
        assert_agrees(report, scene.replace(shading=shading).render(), int(x), int(y))
        lighting = report["lighting"]
        if shading in ("phong", "flat"):
            assert len(lighting["terms"]["lights"]) == 2
            light = lighting["terms"]["lights"][0]
            assert {"L", "R", "N.L", "R.V", "diffuse", "specular"} <= set(light)
            assert light["diffuse"] == pytest.approx((np.array(scene.material.diffuse) * max(light["N.L"], 0.0)).tolist())
        if shading == "gouraud":
            assert len(lighting["vertices"]) == 3


def test_icosphere_of_327680_triangles():
    """Candidates are found vectorised: only a handful of the 327,680 triangles are explained."""
    scene = sr.primitives.icosphere(7)
    report = explain_pixel(scene, (256, 256), camera=sr.Camera(eye=(0.0, 0.0, 4.0)), size=(512, 512), shading="phong")
    assert report["triangle_id"] >= 0 and 1 <= len(report["candidates"]) <= 12


def test_bad_pixels_and_arguments_are_refused():
    mesh = sr.primitives.icosphere(1)
    for pixel in ("3", "a,b", "1.5,2", (1, 2, 3)):
        with pytest.raises(ParameterError, match="pixel"):
            explain_pixel(mesh, pixel, size=(8, 8))
    with pytest.raises(ParameterError, match=r"X in \[0, 7\]"):
        explain_pixel(mesh, (8, 0), size=(8, 8))
    with pytest.raises(ParameterError, match="shading"):
        explain_pixel(mesh, (1, 1), size=(8, 8), shading="toon")
    with pytest.raises(ParameterError, match="scene"):
        explain_pixel("mesh.obj", (1, 1))


def test_explain_refuses_a_gl_flag_that_is_not_a_bool_and_a_background_of_bools():
    mesh = sr.primitives.icosphere(1)
    for gl in ("no", "yes", 1, None):  # "no" would have been true
        with pytest.raises(ParameterError, match=r"^gl: expected True or False"):
            explain_pixel(mesh, (1, 1), size=(8, 8), gl=gl)
    with pytest.raises(ParameterError, match=r"^background: expected an RGB or RGBA colour"):
        explain_pixel(mesh, (1, 1), size=(8, 8), background=(True, False, False))
    assert explain_pixel(mesh, (4, 4), size=(8, 8), gl=np.bool_(False))["pixel"] == [4, 4]


# --------------------------------------------------------------------------- the command


def test_command_prints_the_derivation_and_json(capsys):
    source = str(SCENES / "fig10_monkey_shading.toml")
    assert main(["explain", source, "--size", "48x48", "--pixel", "24,24"]) == 0
    text = capsys.readouterr().out
    for heading in ("1. candidates", "2. depth test", "3. the winner", "4. clipping", "5. culling", "7. barycentrics",
                    "8. depth", "9. shading", "N.L"):
        assert heading in text
    assert main(["explain", source, "--size", "48x48", "--pixel", "24,24", "--json", "--shading", "flat"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert KEYS <= set(report) and "gl" not in report and report["shading"] == "flat"
    framebuffer = load_scene(source).replace(size=(48, 48), shading="flat").render()
    assert_agrees(report, framebuffer, 24, 24)


def test_command_refuses_bad_input_in_one_line(capsys):
    assert main(["explain", "icosphere", "--pixel", "5"]) == 2
    assert "pixel" in capsys.readouterr().err
    assert main(["explain", "icosphere", "--size", "8x8", "--pixel", "9,1"]) == 2
    error = capsys.readouterr().err
    assert "X in [0, 7]" in error and "Traceback" not in error


@pytest.mark.gl
def test_gl_section_compares_with_opengl(capsys):
    source = str(SCENES / "fig07_zbuffer.toml")
    assert main(["explain", source, "--size", "48x48", "--pixel", "24,20", "--json", "--gl"]) == 0
    report = json.loads(capsys.readouterr().out)
    gl = report["gl"]
    assert gl["triangle_id"] == report["triangle_id"] >= 0 and gl["same_triangle"] and gl["mode"] == "shared"
    assert gl["depth_difference"] == 0.0 and gl["depth"] == report["depth"]  # shared: the same clip coordinates
    assert max(abs(d) for d in gl["color_difference"]) < 1e-5
    # GL's intermediate values at the pixel: its gl_FragCoord.z (the same plane: 0 apart) and its
    # barycentrics (float32 planes: within 1e-5 of ours), read back from its own targets
    assert gl["fragcoord_z"] == report["depth_codes"]["fragcoord_z"] and gl["fragcoord_z_difference"] == 0.0
    assert 0 < max(abs(d) for d in gl["bary_difference"]) < 1e-5 and abs(sum(gl["bary"]) - 1) < 1e-6
    assert main(["explain", source, "--size", "48x48", "--pixel", "24,20", "--gl"]) == 0
    text = capsys.readouterr().out
    assert "; shared mode: GL drew softraster's clip coordinates): triangle_id" in text
    assert "   GL's barycentrics (" in text and "the depth plane is the same" in text
    assert main(["explain", source, "--size", "48x48", "--pixel", "24,20", "--json", "--gl", "--mode", "full"]) == 0
    full = json.loads(capsys.readouterr().out)["gl"]
    assert full["mode"] == "full" and full["same_triangle"] and abs(full["depth_difference"]) < 1e-6
    assert main(["explain", source, "--size", "48x48", "--pixel", "24,20", "--mode", "full"]) == 2  # without --gl
    assert "--mode: expected --gl too" in capsys.readouterr().err
    with pytest.raises(sr.ParameterError, match="^gl_mode: expected one of full, shared"):
        explain_pixel(sr.primitives.icosphere(1), (4, 4), size=(8, 8), gl_mode="ful")


def test_the_report_says_which_edge_values_decide_coverage_and_when_snapping_did():
    """Step 6 (the snapped corners' integer edge values) and step 7 (the unsnapped float ones) both
    said E_k: an edge at window x = 32.501 gives E1 = 0 (on the edge, owned by the fill rule) in
    step 6 and E1(p) < 0 in step 7, with nothing to say why. The report names the units and what
    each decides, and flags the pixel that snapping decided (a barycentric slightly negative)."""
    x = 0.0313125  # window x = 32.501 at 64 pixels, fov 90, the plane 2 away
    mesh = sr.Mesh([(-1, -1, 0), (x, -1, 0), (x, 1, 0), (1, -1, 0), (1, 1, 0)], [[0, 1, 2], [1, 3, 4], [1, 4, 2]])
    report = explain_pixel(mesh, (32, 40), camera=sr.Camera(eye=(0, 0, 2), fov_y=90.0), size=(64, 64))
    text = format_report(report)
    assert report["triangle_id"] == 2 and [e["value"] for e in report["edges"]][1] == 0  # on the edge: the fill rule
    assert report["barycentrics"]["sub_areas"][1] < 0 and report["bary"][1] < 0
    assert "6. edges at the centre, of the snapped corners (integers, 1/256 pixel squared; they decide coverage)" in text
    assert "7. barycentrics, of the unsnapped window corners (float64, pixels squared" in text
    assert "   snapping decided this pixel: the unsnapped centre lies outside edge E1 (" in text
    inside = format_report(explain_pixel(mesh, (40, 40), camera=sr.Camera(eye=(0, 0, 2), fov_y=90.0), size=(64, 64)))
    assert "snapping decided" not in inside
    clockwise = sr.Mesh(mesh.positions, mesh.faces[:, ::-1].copy())  # every edge value negative, none outside
    back = explain_pixel(clockwise, (40, 40), camera=sr.Camera(eye=(0, 0, 2), fov_y=90.0), size=(64, 64))
    assert max(back["barycentrics"]["sub_areas"]) < 0 and "snapping decided" not in format_report(back)
    flagged = format_report(explain_pixel(clockwise, (32, 40), camera=sr.Camera(eye=(0, 0, 2), fov_y=90.0), size=(64, 64)))
    assert "snapping decided this pixel: the unsnapped centre lies outside edge E" in flagged  # wound either way


def test_the_lighting_section_gives_the_constants_of_its_equations():
    """k_a, k_d, k_s, n and the eye were not in the report, so I_d = max(N.L, 0) k_d and
    I_s = max(R.V, 0)^n k_s could not be checked from it; a clamped 8-bit value was not said."""
    material = sr.Material(ambient=0.2, diffuse=(3.0, 0.5, 0.1), specular=2.0, shininess=8.0)
    mesh = sr.primitives.icosphere(2)
    report = explain_pixel(mesh, (16, 16), camera=sr.Camera(eye=(0, 0, 3)), size=(32, 32), shading="phong",
                           material=material)
    lighting = report["lighting"]
    assert lighting["material"] == {"ambient": [0.2] * 3, "diffuse": [3.0, 0.5, 0.1], "specular": [2.0] * 3,
                                    "shininess": 8.0, "model": "phong"} and lighting["eye"] == [0.0, 0.0, 3.0]
    light = lighting["terms"]["lights"][0]
    assert light["diffuse"] == pytest.approx([max(light["N.L"], 0) * k for k in (3.0, 0.5, 0.1)], rel=1e-6)
    assert light["specular"] == pytest.approx([max(light["R.V"], 0) ** 8.0 * 2.0] * 3, rel=1e-5)
    text = format_report(report)
    assert "   material (reflection model phong): k_a = (0.2, 0.2, 0.2), k_d = (3, 0.5, 0.1), k_s = (2, 2, 2), n = 8.0" in text
    assert max(report["color"][:3]) > 1 and "(each channel clamped to [0, 1] first" in text
    assert "material" not in explain_pixel(mesh, (16, 16), camera=sr.Camera(eye=(0, 0, 3)), size=(32, 32),
                                           shading="depth")["lighting"]
    assert f"/ {report['depth_codes']['far']!r} = " in text  # Z' = z_e / far with far's number


def test_step_three_gives_the_matrices_of_the_chain_of_spaces():
    """The chain object -> world -> eye -> clip -> NDC -> window was given as coordinates only: the
    matrices M, V, P and the viewport were not in the report, so it could not be followed by hand.
    They are, and they take the report's own corners from one space to the next."""
    model = sr.model_matrix(translate=(0.2, -0.1, 0.0), rotate_deg=(10.0, 20.0, 0.0), scale=0.9)
    camera = sr.Camera(eye=(0.5, 0.3, 4.0), fov_y=50.0)
    report = explain_pixel(sr.primitives.icosphere(2), (24, 20), camera=camera, size=(48, 40), model=model)
    vertices = report["vertices"]
    m, v, p = (np.array(vertices["matrices"][k]) for k in ("model", "view", "projection"))
    assert np.array_equal(m, model) and np.allclose(v, camera.view_matrix()) and p.shape == (4, 4)
    homogeneous = lambda rows: np.c_[np.array(rows), np.ones(len(rows))]  # noqa: E731
    assert np.allclose(homogeneous(vertices["object"]) @ m.T, homogeneous(vertices["world"]), atol=1e-12)
    assert np.allclose((homogeneous(vertices["world"]) @ v.T)[:, :3], vertices["eye"], atol=1e-12)
    assert np.allclose(homogeneous(vertices["eye"]) @ p.T, vertices["clip"], rtol=1e-6, atol=1e-6)  # float32 clip
    ndc, window = np.array(vertices["ndc"]), np.array(vertices["window"])
    assert np.allclose((ndc[:, 0] + 1) * 24, window[:, 0], atol=1e-4) and np.allclose((ndc[:, 1] + 1) * 20, window[:, 1], atol=1e-4)
    text = format_report(report)
    assert "   M (model, object -> world) = [" in text and "   P (projection, eye -> clip) = [" in text
    assert "   viewport (ndc -> window): x_w = x_ndc * 24 + 24, y_w = y_ndc * 20 + 20, z_w = z_ndc * 0.5 + 0.5" in text
    assert "one fused rounding, fma, for the mesh's corners" in text
    for k in range(3):  # the formula as written, with fma's one rounding: the window x of each unclipped corner
        x = np.float32(np.float64(np.float32(ndc[k, 0])) * 24 + 24)
        assert x == np.float32(window[k, 0])
    flat = format_report(explain_pixel(sr.primitives.icosphere(2), (24, 20), camera=camera, size=(48, 40), model=model,
                                       shading="flat"))
    assert "two roundings, a multiply then an add, for every corner: the program has a geometry shader" in flat


@pytest.mark.parametrize("shading", ["depth", "linear_depth"])
def test_an_extrapolated_depth_is_explained_unclamped_and_clamped(shading):
    """An edge-on sliver's one pixel: its centre is covered by the snapped corners only, where the
    depth plane extrapolates to about -20. The depth test and the buffer take 0; the depth
    programs show gl_FragCoord.z itself, as GL's do. explain says both and gives the render's colour."""
    mesh = sr.Mesh([[-0.29082561, -0.20768282, 0.95646806], [-0.61892421, -0.44198282, -0.69261175],
                    [0.68412893, 0.48854646, -0.69087179]], [[0, 1, 2]], name="sliver")
    camera, size = sr.Camera(eye=(0.0, 0.0, 5.0), near=1.0, far=20.0), (48, 48)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        fb = sr.render(mesh, camera, size, shading)
        row, column = (int(v) for v in np.argwhere(fb.coverage)[0])
        report = explain_pixel(mesh, (column, row), camera=camera, size=size, shading=shading)
    codes = report["depth_codes"]
    assert codes["fragcoord_z"] < -1 and codes["window_depth"] == 0.0 == fb.depth[row, column]
    assert "clamped to [0, 1]: 0.0" in codes["formula"]
    assert np.array_equal(np.float32(report["color"]), fb.color[row, column])
    if shading == "depth":
        assert report["color"][0] == codes["fragcoord_z"]


@pytest.mark.parametrize("faces", [[[0, 1, 2]], [[0, 2, 1]]], ids=["counter_clockwise", "clockwise"])
def test_each_edge_runs_from_its_corner_to_its_corner(faces):
    """Each edge's from_corner and to_corner name the snapped corners it runs between: (dx, dy)
    is fixed[to] - fixed[from] (a clockwise triangle's edges run backwards), and the edge
    function's point a is one of the two; every edge starts where another ends."""
    mesh = sr.Mesh([[-0.5, -0.4, 0.0], [0.6, -0.3, 0.0], [0.1, 0.5, 0.0]], faces, name="one")
    report = explain_pixel(mesh, (16, 16), camera=sr.Camera(eye=(0.0, 0.0, 3.0)), size=(32, 32), shading="depth")
    fixed = np.array(report["vertices"]["fixed"])
    edges = report["candidates"][0]["pieces"][0]["edges"]
    for edge in edges:
        start, end = fixed[edge["from_corner"]], fixed[edge["to_corner"]]
        assert [int(v) for v in end - start] == [edge["dx"], edge["dy"]], edge
        assert edge["a"] in (start.tolist(), end.tolist())
    assert sorted(e["from_corner"] for e in edges) == [0, 1, 2] == sorted(e["to_corner"] for e in edges)


@pytest.mark.gl
def test_the_unorm24_code_of_llvmpipes_float32_product_is_the_code_gl_stores():
    """explain's ``unorm24_float32_arithmetic`` is the code llvmpipe stores (its product
    z (2^24 - 1) in float32, then rounded), read back from GL's DEPTH_COMPONENT24 buffer in shared
    mode at every pixel tried; the exact code differs from it at a third of them here."""
    from softraster.gl import render_gl

    mesh, camera, size = sr.primitives.icosphere(2), sr.Camera(eye=(0.0, 0.0, 3.0)), (24, 24)
    gl = render_gl(mesh, camera, size, "depth", mode="shared", depth_format="unorm24")
    rows, columns = np.nonzero(gl.coverage)
    differ = 0
    for row, column in list(zip(rows.tolist(), columns.tolist()))[::7][:30]:
        codes = explain_pixel(mesh, (column, row), camera=camera, size=size, shading="depth",
                              depth_format="unorm24")["depth_codes"]
        assert codes["unorm24_float32_arithmetic"] == int(gl.depth_code[row, column]), (row, column)
        differ += codes["unorm24"] != codes["unorm24_float32_arithmetic"]
    assert differ > 0, "no pixel where the two roundings differ: the test tells nothing"


# --- round five of planted bugs: the survivors' tests ---------------------------------------------


def test_the_barycentric_sub_areas_are_the_edge_functions_at_the_pixel_centre():
    """Corners on the centres of pixels (2, 2), (12, 2), (2, 12) and the centre p = (5.5, 4.5):
    by hand, E_k(p) = area2(p, v[k+1], v[k+2]) = 50, 30, 20 (pixels^2), their sum twice the area,
    100; the report's offset is p minus the planes' origin, and its evaluated sub-areas are those."""
    mesh = sr.Mesh(np.array(on_plane([(2.5, 2.5), (12.5, 2.5), (2.5, 12.5)])), np.array([[0, 1, 2]]))
    report = explain_pixel(mesh, (5, SIZE[1] - 1 - 4), camera=CAMERA, size=SIZE)
    barys = report["barycentrics"]
    np.testing.assert_allclose(barys["sub_areas"], [50.0, 30.0, 20.0], rtol=1e-5)
    assert barys["area"] == pytest.approx(100.0, rel=1e-5)
    ox, oy = barys["origin"]
    assert barys["offset"] == [5.5 - ox, 4.5 - oy]
    np.testing.assert_allclose(barys["weighted"], [50.0, 30.0, 20.0], rtol=1e-5)  # all w = 1


def test_an_empty_pixel_of_a_reversed_unorm_buffer_holds_the_clear_code_zero():
    """Reversed Z clears the buffer to depth 0 (GL_GREATER): an empty pixel of a reversed unorm24
    buffer holds code 0, depth 0, as the framebuffer says; the standard buffer's empty pixel the top code."""
    mesh = sr.Mesh(np.array(on_plane([(2.5, 2.5), (12.5, 2.5), (2.5, 12.5)])), np.array([[0, 1, 2]]))
    empty = (14, 1)  # image pixel (x, y) far from the triangle
    for mode, code, depth in (("reversed", 0, 0.0), ("standard", 2**24 - 1, 1.0)):
        report = explain_pixel(mesh, empty, camera=CAMERA, size=SIZE, depth_format="unorm24", depth_mode=mode)
        framebuffer = sr.render(mesh, CAMERA, SIZE, "depth", depth_format="unorm24", depth_mode=mode)
        assert report["triangle_id"] == -1
        assert report["depth_code"] == code == framebuffer.depth_code[empty[1], empty[0]]
        assert report["depth"] == depth == framebuffer.depth[empty[1], empty[0]]


def test_faces_crossing_the_eye_plane_in_a_tall_frame_are_clipped_away_where_the_ray_says():
    """A floor running from behind the eye (w < 0) to far in front, in a frame three times taller
    than wide: a pixel is "clipped away" exactly where the line of sight through its centre meets
    the floor in front of the eye but nearer than the near plane (3). The truth is the independent
    brute-force ray caster (tests/reference.py) on the clip coordinates of a camera whose near plane
    is 0.05: it draws those pixels, the real render does not. Pixels within a quarter pixel of an
    edge or cut are left out."""
    floor = sr.Mesh(np.array([[-10.0, -1.0, 5.0], [10.0, -1.0, 5.0], [10.0, -1.0, -40.0], [-10.0, -1.0, -40.0]]),
                    np.array([[0, 1, 2], [0, 2, 3]]))
    size = (8, 24)
    camera = sr.Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), fov_y=60.0, near=3.0, far=100.0)
    framebuffer = sr.render(floor, camera, size, "depth")
    ids, _, _, margin = brute_force(sr.clip_coordinates(floor, camera.replace(near=0.05), size), floor.faces, size)
    checked = clipped = 0
    x = 4
    for y in range(size[1]):
        if framebuffer.triangle_id[y, x] >= 0 or margin[y, x] < 0.25:
            continue
        report = explain_pixel(floor, (x, y), camera=camera, size=size, shading="depth")
        expected = ids[y, x] >= 0
        assert report["reason"].startswith("clipped away") == expected, (y, report["reason"])
        checked += 1
        clipped += expected
    assert checked >= 15 and clipped >= 5  # both kinds of empty pixel were seen


def test_the_vertices_ndc_are_the_ones_their_window_coordinates_come_from():
    """Step 3's NDC are what the viewport transforms: for every vertex of an icosphere in a
    40 x 36 frame (viewport scales 20 and 18, not powers of two), the report's window x, y is the
    fused multiply-add of its ndc, round(ndc s + o) (computed exactly in float64, rounded once),
    and its ndc is the clip coordinates times the float32 reciprocal of w, as llvmpipe divides."""
    from softraster.conventions import viewport_transform
    from softraster.reference.vertex import transform_vertices, vertex_coordinates

    mesh = icosphere(2)
    camera = sr.Camera(eye=(0.3, 0.4, 3.1), fov_y=50.0)
    size = (40, 36)
    vertices = transform_vertices(mesh, camera, size)
    ids = np.arange(mesh.vertex_count)
    coords = vertex_coordinates(mesh, camera, size, None, ids, vertices)
    clip = coords["clip"]
    window = viewport_transform(clip, size, fused=True)
    for axis, half in ((0, 20.0), (1, 18.0)):
        exact = coords["ndc"][:, axis].astype(np.float64) * half + half
        np.testing.assert_array_equal(window[:, axis], exact.astype(np.float32))
    np.testing.assert_array_equal(coords["ndc"], clip[:, :3] * (np.float32(1.0) / clip[:, 3:4]))
