"""softraster compare (the command), softraster.compare's scene comparisons and
softraster.testing.assert_gl_parity: exit codes, JSON fields, the PNGs, failures that name the metric."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import softraster as sr
from helpers import refused
from softraster.cli import main
from softraster.compare import (
    EXCEPTIONS,
    TOLERANCES,
    check_comparison,
    compare_scene,
    resolve_tolerances,
    scene_file_scenes,
    tolerances_for,
)
from softraster.image_io import read_png
from softraster.scene import load_scene
from softraster.testing import assert_gl_parity

REPO = Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"
ICOSPHERE = str(SCENES / "icosphere_flat.toml")  # built-in mesh: needs no shared file
LOWPOLY = str(SCENES / "lowpoly_shading.toml")  # a figure of three panels, built-in mesh

gl = pytest.mark.gl


def small(path: str, size=(64, 48), **changes):
    return load_scene(path).replace(size=size, **changes)


def run_json(capsys, *argv) -> tuple[int, dict]:
    status = main(["compare", *argv, "--json"])
    out = capsys.readouterr().out
    return status, json.loads(out)


# --------------------------------------------------------------------------- tolerances (no GL needed)


def test_tolerances_for_applies_the_measured_exceptions():
    assert tolerances_for("phong", "shared") == TOLERANCES["shared"]
    gouraud = tolerances_for("gouraud", "full")
    assert "unorm8_identical_fraction_min" not in gouraud
    assert gouraud["unorm8_identical_fraction_excluding_ties_min"] == 0.999
    assert ("gouraud", "full") in EXCEPTIONS
    assert tolerances_for("phong", "full", {"color_max_abs": 1e-3, "depth_max_abs": None}) == {
        **{k: v for k, v in TOLERANCES["full"].items() if k != "depth_max_abs"}, "color_max_abs": 1e-3}
    with pytest.raises(sr.ParameterError, match="mode"):
        tolerances_for("phong", "half")


def test_resolve_tolerances_dicts_specs_profiles():
    assert resolve_tolerances("phong", "shared") == TOLERANCES["shared"]
    assert resolve_tolerances("phong", "shared", {"color_max_abs": 0})["color_max_abs"] == 0
    assert resolve_tolerances("phong", "shared", ["color_max_abs=0", "ssim_min=0.99"]) == {
        **TOLERANCES["shared"], "color_max_abs": 0, "ssim_min": 0.99}
    assert "depth_max_abs" not in resolve_tolerances("phong", "shared", "depth_max_abs=none")
    assert resolve_tolerances("phong", "shared", {"depth_max_abs": None}).keys() == TOLERANCES["shared"].keys() - {"depth_max_abs"}
    # the exceptions survive overrides of other keys
    assert "unorm8_identical_fraction_min" not in resolve_tolerances("gouraud", "full", ["color_max_abs=1e-3"])
    # a profile adds its bounds
    assert resolve_tolerances("phong", "shared", "exact")["bary_max_abs"] == 0.0
    # full mode: an override changes that bound and nothing else (it starts from tolerances_for,
    # not from golden's 'full' profile, whose 8-bit floor excludes ties)
    assert resolve_tolerances("phong", "full", ["color_max_abs=1e-3"]) == {**TOLERANCES["full"], "color_max_abs": 1e-3}
    assert resolve_tolerances("phong", "full", {"ssim_min": 0.99}) == {**TOLERANCES["full"], "ssim_min": 0.99}
    assert resolve_tolerances("gouraud", "full", "depth_max_abs=2e-5") == {**tolerances_for("gouraud", "full"),
                                                                          "depth_max_abs": 2e-5}
    for mode in ("shared", "full"):
        for shading in ("depth", "gouraud", "phong", "flat", "normals"):
            assert resolve_tolerances(shading, mode, []) == tolerances_for(shading, mode)
    with pytest.raises(sr.ParameterError, match="color_max_abs"):
        resolve_tolerances("phong", "shared", ["colour_max_abs=0"])
    with pytest.raises(sr.ParameterError, match="a number"):
        resolve_tolerances("phong", "shared", ["color_max_abs=small"])


def test_one_tuple_of_modes_and_compare_default():
    """compare's modes are the GL renderer's (softraster.gl.programs.MODES); its default is its own."""
    from softraster import compare
    from softraster.gl import programs

    assert compare.MODES is programs.MODES and compare.DEFAULT_MODE == "shared" in compare.MODES
    assert set(compare.MODES) == set(TOLERANCES)
    for call in (lambda: programs.shader_source("surface.vert", "half"), lambda: compare_scene(small(ICOSPHERE), "half"),
                 lambda: compare.tolerance_failures({}, "half")):  # one check (programs.check_mode): needs no GL
        with pytest.raises(sr.ParameterError, match=r"^mode: expected one of full, shared, got 'half'$"):
            call()


def test_scene_file_scenes_expands_figures():
    plain = scene_file_scenes(ICOSPHERE)
    assert [(label, scene.name) for label, scene in plain] == [(None, "icosphere_flat")]
    panels = scene_file_scenes(LOWPOLY)
    assert [label for label, _ in panels] == ["Gouraud", "Phong", "flat"]
    assert [scene.name for _, scene in panels] == ["lowpoly_shading#1", "lowpoly_shading#2", "lowpoly_shading#3"]
    assert [scene.shading for _, scene in panels] == ["gouraud", "phong", "flat"]


def test_bad_input_is_status_2_before_any_render(tmp_path, capsys):
    assert main(["compare", str(tmp_path / "missing.toml")]) == 2
    assert "no such scene file" in capsys.readouterr().err
    assert main(["compare", ICOSPHERE, "--tolerance", "colour_max=0"]) == 2
    assert "did you mean 'color_max_abs'" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text('shading = "phong"\n[mesh]\nbuiltin = "icosphere"\nsubdivision = 2\n')
    assert main(["compare", str(bad)]) == 2
    assert "subdivision" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["compare", ICOSPHERE, "--mode", "both"])
    assert exit_info.value.code == 2


def test_no_opengl_is_status_2_with_the_install_hint(monkeypatch, capsys):
    import softraster.gl as gl_package

    def unavailable():
        raise sr.GLUnavailableError("no EGL here; install libegl1 libegl-mesa0 libgl1-mesa-dri")

    monkeypatch.setattr(gl_package, "renderer_info", unavailable)
    assert main(["compare", ICOSPHERE, "--size", "16x16"]) == 2
    assert "libegl-mesa0" in capsys.readouterr().err


def test_assert_gl_parity_raises_gl_unavailable_not_a_skip(monkeypatch):
    import softraster.gl.renderer as renderer

    def unavailable():
        raise sr.GLUnavailableError("no OpenGL 4.5 context")

    monkeypatch.setattr(renderer, "gl_context", unavailable)
    with pytest.raises(sr.GLUnavailableError):
        assert_gl_parity(small(ICOSPHERE))


# --------------------------------------------------------------------------- the command, with GL


@gl
def test_passing_scene_exit_0_with_pngs_and_json(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["compare", ICOSPHERE, "--out", str(out), "--size", "80x60", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "llvmpipe" in text or "OpenGL" in text
    assert "mode shared: PASS" in text and "1 comparison(s), all within tolerance" in text
    diff, side = out / "icosphere_flat.shared.diff.png", out / "icosphere_flat.shared.side_by_side.png"
    heat = read_png(diff)
    assert heat.shape[:2] == (60, 80)
    sheet = read_png(side)
    assert sheet.shape[1] >= 3 * 80 and sheet.shape[0] > 60
    report = json.loads((out / "compare.json").read_text())
    assert report["passed"] and report["summary"] == {"comparisons": 1, "passed": 1, "failed": 0}
    assert report["comparisons"][0]["images"] == {"diff": str(diff), "side_by_side": str(side)}


@gl
def test_side_by_side_panels_are_numpy_gl_and_the_heat_map():
    """The three panels are, independently of the comparison's own arrays: sr.render of the scene
    (numpy), render_gl of it (GL), both through GL's unorm8 conversion; and a heat map that is
    black exactly where the two agree and white at the largest difference."""
    from softraster.gl import render_gl
    from softraster.image_io import to_unorm8

    scene = small(ICOSPHERE, size=(70, 50))
    comparison = compare_scene(scene, "full")
    assert comparison.name == scene.name and comparison.path == scene.path and comparison.label is None
    assert comparison.tolerances == resolve_tolerances(scene.shading, "full")
    heat, scale = comparison.heat_map()
    assert heat.shape == (50, 70, 3) and scale == comparison.metrics["color_max_abs"] > 0  # no mismatches here
    sheet = comparison.side_by_side_sheet()
    np.testing.assert_array_equal(sheet.image, comparison.side_by_side())
    np.testing.assert_array_equal(comparison.side_by_side(scale, heat), sheet.image)  # a heat map given is used
    with pytest.raises(sr.ParameterError):
        comparison.side_by_side(heat=heat)  # without the scale it was drawn at
    panels = [sheet.image[y0:y1, x0:x1] for x0, y0, x1, y1 in sheet.boxes]
    assert [panel.shape for panel in panels] == [(50, 70, 3)] * 3
    arguments = (scene.mesh, scene.camera, scene.size, scene.shading, scene.model, scene.cull, scene.background,
                 list(scene.lights), scene.material)
    numpy_color, gl_color = sr.render(*arguments).color, render_gl(*arguments, mode="full").color
    np.testing.assert_array_equal(panels[0], to_unorm8(numpy_color)[..., :3])
    np.testing.assert_array_equal(panels[1], to_unorm8(gl_color)[..., :3])
    difference = np.abs(numpy_color.astype(np.float64) - gl_color).max(axis=-1)
    np.testing.assert_array_equal(panels[2], heat)
    np.testing.assert_array_equal(heat[difference == 0], 0)  # agreement is black
    assert (heat[difference > 0].max(axis=-1) > 0).all()  # any difference shows
    np.testing.assert_array_equal(heat[difference == difference.max()], 255)  # the largest is white
    assert scale == difference.max()
    assert sheet.boxes[0][2] <= sheet.boxes[1][0] and sheet.boxes[1][2] <= sheet.boxes[2][0]  # left to right
    # the background is the scene's, outside the sphere's silhouette (radius 1 at distance 3.5)
    assert (panels[0][0, 0] == to_unorm8(np.array(scene.background))[:3]).all()


@gl
def test_json_fields(capsys):
    status, report = run_json(capsys, ICOSPHERE, "--size", "64x48", "--mode", "full")
    assert status == 0
    assert report["mode"] == "full" and report["renderer"] and report["gl_version"] and report["gl_vendor"]
    (entry,) = report["comparisons"]
    assert entry["name"] == "icosphere_flat" and entry["label"] is None and entry["shading"] == "flat"
    assert entry["size"] == [64, 48] and entry["passed"] is True and entry["failures"] == []
    assert entry["renderer"] == report["renderer"] and entry["gl_version"] == report["gl_version"]
    assert entry["tolerances"] == TOLERANCES["full"]
    metrics = entry["metrics"]
    for key in ("coverage_mismatches", "coverage_mismatch_pixels", "coverage_mismatch_fraction", "same_triangle",
                "triangle_id_mismatches", "triangle_id_mismatches_tied", "depth_max_abs", "depth_max_ulps",
                "color_max_abs", "color_percentiles", "unorm8_identical_fraction", "psnr", "ssim"):
        assert key in metrics, key
    assert set(metrics["color_percentiles"]) == {"50.0", "99.0", "99.9", "100.0"}
    assert isinstance(metrics["coverage_mismatch_pixels"], list)
    assert 0.999 <= metrics["unorm8_identical_fraction"] <= 1.0 and metrics["ssim"] > 0.99


@gl
def test_tolerance_of_zero_on_colour_fails_with_the_metric_named(tmp_path, capsys):
    """Phong in shared mode differs from llvmpipe by float32 rounding of the lighting (~1e-5):
    a tolerance of 0 on colour must fail, name color_max_abs and exit 1."""
    args = [LOWPOLY, "--size", "64x64", "--shading", "phong", "--tolerance", "color_max_abs=0"]
    status, report = run_json(capsys, *args)
    assert status == 1 and report["passed"] is False
    assert report["summary"]["failed"] == 3
    for entry in report["comparisons"]:
        assert entry["metrics"]["color_max_abs"] > 0
        assert any(line.startswith("color_max_abs = ") and line.endswith("> 0") for line in entry["failures"])
    assert main(["compare", *args, "--no-progress", "--out", str(tmp_path)]) == 1
    text = capsys.readouterr().out
    assert "EXCEEDED    color_max_abs" in text and "3 EXCEEDED a tolerance" in text
    assert (tmp_path / "lowpoly_shading_2.shared.side_by_side.png").is_file()


@gl
def test_figure_file_compares_every_panel(capsys):
    status, report = run_json(capsys, LOWPOLY, "--size", "48x48", "--mode", "full")
    assert status == 0
    assert [(e["name"], e["label"], e["shading"]) for e in report["comparisons"]] == [
        ("lowpoly_shading#1", "Gouraud", "gouraud"), ("lowpoly_shading#2", "Phong", "phong"),
        ("lowpoly_shading#3", "flat", "flat")]
    # Gouraud in full mode carries the measured half-level-tie exception
    assert "unorm8_identical_fraction_min" not in report["comparisons"][0]["tolerances"]


@gl
def test_several_scenes_and_text_report(capsys):
    assert main(["compare", ICOSPHERE, LOWPOLY, "--size", "40x40", "--no-progress"]) == 0
    text = capsys.readouterr().out
    for part in ("icosphere_flat: flat, 40x40", "lowpoly_shading#1 (Gouraud)", "GL          ", "OpenGL",
                 "coverage    0 mismatches", "depth       max |diff|", "float32 ulp", "percentiles p50",
                 "PSNR", "SSIM", "4 comparison(s), all within tolerance"):
        assert part in text, part


def test_output_stems_are_distinct():
    from softraster.commands.compare import output_stems

    assert output_stems(["a#1", "a#2", "b", "b", "a#1"]) == ["a_1", "a_2", "b", "b_2", "a_1_2"]
    # a suffixed stem that is another scene's own slug: still distinct
    assert output_stems(["a", "a", "a_2"]) == ["a", "a_2", "a_2_2"]
    assert output_stems(["a_2", "a", "a"]) == ["a_2", "a", "a_3"]
    names = ["x", "x#2", "x_2", "x 2", "x", "x_2_2", "x"]
    stems = output_stems(names)
    assert len(set(stems)) == len(names) and stems[0] == "x"


# --------------------------------------------------------------------------- the library


@gl
def test_two_different_scenes_fail_with_coverage_named(tmp_path):
    base = small(ICOSPHERE)
    moved = base.replace(model_params={**base.model_params, "translate": (0.4, 0.0, 0.0)})
    comparison = check_comparison("moved", base.shading, "shared", base.render(), moved.render(backend="gl", mode="shared"))
    assert not comparison.passed
    assert any(line.startswith("coverage_mismatch_fraction = ") for line in comparison.failures)
    assert comparison.metrics["coverage_mismatches"] == len(comparison.metrics["coverage_mismatch_pixels"]) > 0
    report = comparison.report()
    assert "FAIL" in report and "EXCEEDED    coverage_mismatch_fraction" in report and "at (row, col)" in report
    paths = comparison.write_images(tmp_path)
    heat = read_png(paths["diff"])
    row, column = comparison.metrics["coverage_mismatch_pixels"][0]
    assert tuple(heat[row, column, :3]) == (255, 0, 255)  # coverage mismatches in magenta
    assert heat.shape[:2] == (48, 64)


@gl
def test_assert_gl_parity_passes_on_scenes_paths_and_meshes():
    comparison = assert_gl_parity(small(ICOSPHERE))
    assert comparison.passed and comparison.mode == "shared" and comparison.metrics["coverage_mismatches"] == 0
    panels = assert_gl_parity(LOWPOLY, mode="full")
    assert [c.label for c in panels] == ["Gouraud", "Phong", "flat"]
    mesh = sr.primitives.torus()
    result = assert_gl_parity(mesh, sr.Camera(eye=(0.0, 1.0, 4.0)), (57, 43), "gouraud",
                              model=sr.model_matrix(rotate_deg=(30, 20, 0)), cull="back")
    assert result.shading == "gouraud" and result.size == (57, 43)
    with pytest.raises(sr.ParameterError):
        assert_gl_parity(LOWPOLY, sr.Camera())
    with pytest.raises(sr.ParameterError):
        assert_gl_parity(42)


@gl
def test_assert_gl_parity_failure_is_an_assertion_naming_the_metric():
    with pytest.raises(sr.ComparisonError) as error_info:
        assert_gl_parity(small(ICOSPHERE).replace(shading="phong"), tolerances={"color_max_abs": 0})
    error = error_info.value
    assert isinstance(error, AssertionError)
    message = str(error)
    assert "color_max_abs = " in message and "> 0" in message
    assert "OpenGL" in message and "icosphere_flat: phong, 64x48, mode shared" in message
    assert "coverage mismatches 0/" in message  # the summary line
    (failed,) = error.comparisons
    assert failed.metrics["color_max_abs"] > 0 and error.metrics is failed.metrics


@gl
def test_exact_depth_ties_are_counted_and_accepted():
    """The same triangles under other face indices: the reference draws n degenerate faces first
    (ids n..2n-1 show), the candidate a first copy of the plane (ids 0..n-1 show). Every covered
    pixel is then a triangle-id mismatch at an exact depth tie, which shared mode accepts."""
    plane = sr.primitives.plane(2.0, 2.0, 3, 2)
    count = plane.face_count
    degenerate = np.zeros((count, 3), np.int64)
    reference_mesh = sr.Mesh(plane.positions, np.concatenate([degenerate, plane.faces]), plane.normals, name="ref")
    candidate_mesh = sr.Mesh(plane.positions, np.concatenate([plane.faces, plane.faces]), plane.normals, name="cand")
    camera, size = sr.Camera(eye=(0.0, 0.3, 3.0)), (40, 32)
    reference = sr.render(reference_mesh, camera, size, "depth")
    candidate = sr.render(candidate_mesh, camera, size, "depth", backend="gl", gl_mode="shared")
    comparison = check_comparison("ties", "depth", "shared", reference, candidate)
    metrics = comparison.metrics
    assert metrics["covered_both"] > 0 and metrics["coverage_mismatches"] == 0
    assert metrics["triangle_id_mismatches"] == metrics["triangle_id_mismatches_tied"] == metrics["covered_both"]
    assert metrics["triangle_id_mismatches_not_tied"] == 0 and comparison.passed
    assert f"{metrics['covered_both']} exact depth ties" in comparison.report()
    strict = check_comparison("ties", "depth", "shared", reference, candidate, {"triangle_id_mismatches": 0})
    assert strict.failures == [f"triangle_id_mismatches = {metrics['covered_both']} > 0"]
    # tolerances resolved once (as softraster compare does) are checked as they are: a dropped
    # bound stays dropped, and they come with no overrides to resolve again
    resolved = resolve_tolerances("depth", "shared", {"triangle_id_mismatches": 0, "depth_max_abs": None})
    again = check_comparison("ties", "depth", "shared", reference, candidate, resolved=resolved)
    assert again.tolerances == resolved and "depth_max_abs" not in again.tolerances
    assert again.failures == strict.failures
    with pytest.raises(sr.ParameterError):
        check_comparison("ties", "depth", "shared", reference, candidate, {"color_max_abs": 0}, resolved=resolved)


def test_one_unorm_code_apart_holds_every_pair_of_neighbouring_codes_read_as_float32():
    """The full-mode depth bound of a unorm buffer is one code as the depth images hold it: every
    pair of neighbouring unorm16 codes, each read back as float32 (code / 65535 rounded), differs
    by at most compare.one_code_apart, and some pair by more than one code alone (the float32
    rounding the viewer's trial found: 1.5318e-05 against 1/65535 = 1.5259e-05)."""
    from softraster.compare import depth_format_tolerances, one_code_apart

    top = 2 ** 16 - 1
    depths = (np.arange(top + 1, dtype=np.float64) / top).astype(np.float32).astype(np.float64)
    steps = np.diff(depths)
    assert steps.max() <= one_code_apart(top) and steps.max() > 1.0 / top
    assert depth_format_tolerances("unorm16", "full")["depth_max_abs"] == one_code_apart(top)
    top24 = 2 ** 24 - 1
    depths24 = (np.arange(top24 + 1, dtype=np.float64) / top24).astype(np.float32).astype(np.float64)
    assert np.diff(depths24).max() <= one_code_apart(top24)


# --------------------------------------------------------------------------- bad arguments (no GL needed)


@pytest.mark.parametrize("spec", ["coverage_mismatches=1.5", "depth_max_ulps=0.5", "covered_both_min=2.5",
                                  "unorm8_max_level_diff=1e-3"])
def test_a_bound_on_a_count_is_a_whole_number(spec):
    """A count of pixels, ulps or levels bounded by 1.5 was taken as it was (1.5 pixels)."""
    from softraster.compare import checked_tolerances, parse_tolerances

    key = spec.split("=")[0]
    with pytest.raises(sr.ParameterError, match=rf"^tolerance {key}: expected a whole number >= 0"):
        parse_tolerances([spec])
    with pytest.raises(sr.ParameterError, match=rf"^tolerance {key}: expected a whole number"):
        checked_tolerances({key: float(spec.split("=")[1])})
    with pytest.raises(sr.ParameterError, match=rf"^tolerance {key}: expected a whole number"):
        resolve_tolerances("phong", "full", {key: float(spec.split("=")[1])})
    assert parse_tolerances(["coverage_mismatches=2.0", "depth_max_ulps=1e3"]) == {
        **parse_tolerances(None), "coverage_mismatches": 2, "depth_max_ulps": 1000}


def test_compare_command_refuses_a_count_bound_of_a_fraction(capsys):
    assert main(["compare", ICOSPHERE, "--tolerance", "coverage_mismatches=1.5"]) == 2
    err = capsys.readouterr().err
    assert "tolerance coverage_mismatches: expected a whole number >= 0" in err and "Traceback" not in err, err


@pytest.mark.parametrize("call, error, start", [
    (lambda c: c.parse_tolerances(5), sr.ParameterError, "tolerance: expected specs: a string or a list"),
    (lambda c: c.parse_tolerances([None]), sr.ParameterError, "tolerance: expected specs: a string or a list"),
    (lambda c: c.resolve_tolerances("phong", "full", 5), sr.ParameterError, "tolerance: expected specs"),
    (lambda c: c.resolve_tolerances("phong", "full", None, [1]), sr.ParameterError, "base: expected a dict"),
    (lambda c: c.tolerances_for("phong", "full", [1]), sr.ParameterError, "extra: expected a dict"),
    (lambda c: c.tolerances_for("phong", "full", {"depth_max_ulps": 0.5}), sr.ParameterError,
     "tolerance depth_max_ulps: expected a whole number"),
    (lambda c: c.tolerance_failures(None, "full"), sr.ParameterError, "metrics: expected a dict of metrics"),
    (lambda c: c.tolerance_failures({"color_max_abs": "x"}, "full"), sr.ParameterError,
     "metrics['color_max_abs']: expected a number or None"),
    (lambda c: c.summary({}), sr.ParameterError, "metrics: expected the metrics of"),
    (lambda c: c.summary(None), sr.ParameterError, "metrics: expected a dict of metrics"),
    (lambda c: c.reported_metrics([]), sr.ParameterError, "metrics: expected a dict of metrics"),
    (lambda c: c.number("x"), sr.ParameterError, "value: expected a metric"),
    (lambda c: c.number(1.5, "x"), sr.ParameterError, "digits: expected a whole number >= 1"),
    (lambda c: c.scene_allowances(None, small(ICOSPHERE), "full"), sr.ParameterError, "tolerances: expected a dict"),
    (lambda c: c.scene_allowances({}, None, "full"), sr.ParameterError, "scene: expected a softraster Scene"),
    (lambda c: c.scene_allowances({}, small(ICOSPHERE), "half"), sr.ParameterError, "mode: expected one of"),
    (lambda c: c.scene_tolerances(None, "phong", "full"), sr.ParameterError, "scene: expected a softraster Scene"),
    (lambda c: c.resolve_scene_tolerances(None, "full"), sr.ParameterError, "scene: expected a softraster Scene"),
    (lambda c: c.compare_scene(None), sr.ParameterError, "scene: expected a softraster Scene"),
    (lambda c: c.depth_format_tolerances("unorm16", "half"), sr.ParameterError, "mode: expected one of"),
    (lambda c: c.one_code_apart(0), sr.ParameterError, "top_code: expected the top code"),
    (lambda c: c.image_framebuffer(None), sr.ParameterError, "color: expected an (H, W, 4) array"),
    (lambda c: c.image_framebuffer(np.zeros(3)), sr.ParameterError, "color: expected an (H, W, 4) array"),
    (lambda c: c.image_paths(None, "s", "full"), sr.OutputError, "folder: expected a file path"),
    (lambda c: c.image_paths("out", None, "full"), sr.ParameterError, "stem: expected a non-empty name"),
    (lambda c: c.scene_file_scenes(None), sr.SceneError, "scene file: expected a file path"),
    (lambda c: c.heat_map(None), sr.ParameterError, "difference: expected an (H, W) array"),
    (lambda c: c.heat_map("abc"), sr.ParameterError, "difference: expected an (H, W) array"),
    (lambda c: c.heat_map([[1, 2], [3]]), sr.ParameterError, "difference: expected an (H, W) array"),
    (lambda c: c.heat_map(np.zeros(3)), sr.ParameterError, "difference: expected an (H, W) array"),
    (lambda c: c.heat_map(-np.ones((2, 2))), sr.ParameterError, "difference: expected differences >= 0"),
    (lambda c: c.heat_map(np.zeros((2, 2)), None, np.zeros((3, 3), bool)), sr.ParameterError,
     "coverage_mismatch: expected a bool array of the difference's shape"),
    (lambda c: c.heat_map(np.zeros((2, 2)), None, "x"), sr.ParameterError, "coverage_mismatch: expected a bool"),
    (lambda c: c.difference_image(np.zeros(3), np.zeros(3)), sr.ParameterError, "reference: expected a colour image"),
    (lambda c: c.difference_image(np.full((1, 1, 3), 1e308), np.full((1, 1, 3), -1e308)), sr.ParameterError,
     "reference: expected colour values whose differences float64 holds"),
    (lambda c: c.difference_image(np.zeros((1, 1, 3)), np.full((1, 1, 3), 1e306), True), sr.ParameterError,
     "candidate: expected colour levels"),
])
def test_compare_functions_refuse_bad_arguments_by_name(call, error, start):
    """Each was a TypeError, AttributeError, KeyError, IndexError or ValueError from inside, a numpy
    RuntimeWarning, or a silent wrong result (a 1-d 'difference', a string mask drawn all magenta,
    an unknown mode taken as shared, 1 / 0)."""
    from softraster import compare

    message = refused(lambda: call(compare), error=error)
    assert message.startswith(start), message


def test_non_finite_colours_are_infinite_differences_without_numpy_warnings():
    """inf - inf and inf * 255 gave numpy RuntimeWarnings (difference_image, compare_framebuffers,
    golden compare); a NaN difference was drawn black when no difference was finite."""
    from softraster.compare import compare_framebuffers, difference_image, heat_map, image_framebuffer, tolerance_failures

    inf, zero = np.full((2, 2, 4), np.inf, np.float32), np.zeros((2, 2, 4), np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for reference, candidate in ((inf, zero), (inf, inf), (zero * np.nan, zero)):
            for eight_bit in (False, True):
                assert np.isposinf(difference_image(reference, candidate, eight_bit)).all()
            metrics = compare_framebuffers(image_framebuffer(reference), image_framebuffer(candidate))
            assert tolerance_failures(metrics, "shared")
        assert difference_image(np.full((1, 1, 3), 1e300), np.full((1, 1, 3), -1e300))[0, 0] == 2e300
        image, scale = heat_map(np.full((2, 2), np.nan))
        assert scale == 0.0 and (image == 255).all()
        image, _ = heat_map(np.full((2, 2), 1e308), 1e-300)
        assert (image == 255).all()


@pytest.mark.parametrize("band", [1, 700, 2_000])
def test_compare_framebuffers_measures_band_by_band_with_the_whole_frames_numbers(band, monkeypatch):
    """The metrics were computed on whole-frame float64 temporaries (about 280 bytes a pixel:
    softraster compare at 16000 x 4000 was killed for 25 GB). Band by band (COMPARE_BAND pixels,
    at least 16 rows; 1 forces 16-row bands), every count, maximum, percentile and pixel list is the
    one-band frame's, bit for bit, and PSNR and SSIM are scikit-image's whole-frame values up to
    the roundings of their means."""
    from skimage.metrics import peak_signal_noise_ratio, structural_similarity

    from softraster import compare as C
    from softraster.scene import MeshSpec, Scene

    scene = Scene(mesh=sr.primitives.torus(), mesh_spec=MeshSpec(builtin="torus"), size=(61, 83), shading="phong",
                  depth_format="unorm24").fitted()
    reference = scene.render()
    candidate = scene.replace(model_params={"rotate_deg": (0.0, 2.0, 0.5)}, shading="gouraud").render()
    whole = C.compare_framebuffers(reference, candidate)
    monkeypatch.setattr(C, "COMPARE_BAND", band)
    banded = C.compare_framebuffers(reference, candidate)
    assert banded.keys() == whole.keys()
    for key in whole:
        if key in ("psnr", "ssim"):
            assert banded[key] == pytest.approx(whole[key], rel=1e-13, abs=0), key
        elif isinstance(whole[key], np.ndarray):
            assert np.array_equal(banded[key], whole[key]), key
        else:
            assert banded[key] == whole[key], key
    # against brute force on the whole arrays, and scikit-image on the whole image
    ref_rgb, cand_rgb = (np.clip(fb.color[..., :3].astype(np.float64), 0, 1) for fb in (reference, candidate))
    same = reference.coverage & candidate.coverage & (reference.triangle_id == candidate.triangle_id)
    assert banded["ssim"] == pytest.approx(structural_similarity(ref_rgb, cand_rgb, data_range=1.0, channel_axis=-1,
                                                                 win_size=7), rel=1e-13)
    assert banded["psnr"] == pytest.approx(peak_signal_noise_ratio(ref_rgb, cand_rgb, data_range=1.0), rel=1e-13)
    assert banded["coverage_mismatch_pixels"].tolist() == np.argwhere(reference.coverage != candidate.coverage).tolist()
    assert banded["same_triangle"] == same.sum() > 0 and banded["coverage_mismatches"] > 0
    assert banded["triangle_id_mismatches"] > 0 and 0.5 < banded["ssim"] < 0.999
    color = np.abs(reference.color.astype(np.float64) - candidate.color).max(axis=-1)[same]
    assert banded["color_percentiles"] == dict(zip(C.PERCENTILES, np.percentile(color, C.PERCENTILES)))
    assert banded["depth_code_max_diff"] == np.abs(reference.depth_code.astype(np.int64) - candidate.depth_code)[same].max()


@pytest.mark.parametrize("field", ["depth", "color", "bary"])
def test_a_nan_in_a_later_band_reaches_the_maxima(field, monkeypatch):
    """The bands' maxima are joined with np.max, which keeps a NaN whichever band it is in (Python's
    max would drop one that comes after a finite maximum): a NaN anywhere fails the bounds."""
    from softraster import compare as C
    from softraster.scene import MeshSpec, Scene

    scene = Scene(mesh=sr.primitives.icosphere(2), mesh_spec=MeshSpec(builtin="icosphere"), size=(64, 64),
                  shading="phong").fitted()
    reference = scene.render()
    candidate = scene.replace(model_params={"rotate_deg": (0.0, 1.0, 0.0)}).render()
    arrays = {name: getattr(candidate, name).copy() for name in ("color", "depth", "triangle_id", "bary")}
    same = reference.coverage & candidate.coverage & (reference.triangle_id == candidate.triangle_id)
    row, column = np.argwhere(same)[-1]  # the last same-face pixel: a band after others with finite maxima
    assert row >= 32 and same[:16].any()
    arrays[field][row, column] = np.nan
    broken = sr.Framebuffer(**arrays, object_id=candidate.object_id)
    monkeypatch.setattr(C, "COMPARE_BAND", 1)  # 16-row bands
    metrics = C.compare_framebuffers(reference, broken)
    key = {"depth": "depth_max_abs", "color": "color_max_abs", "bary": "bary_max_abs"}[field]
    assert np.isnan(metrics[key]) and C.tolerance_failures(metrics, "shared"), metrics[key]
    if field == "depth":
        assert np.isnan(metrics["depth_max_abs_covered_both"])
    assert not np.isnan(C.compare_framebuffers(reference, candidate)["depth_max_abs"])


def test_the_predicted_fight_share_is_kept_per_scene_not_per_name():
    """The share of pixels beyond the z-fighting boundary was cached by path and name: two scenes
    made in code (no path, the default name) shared one entry, whatever their objects."""
    import warnings as warning_filters

    from softraster.compare import predicted_fight_share
    from softraster.scene import Scene

    plane = sr.Mesh([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [[0, 1, 2], [0, 2, 3]])
    camera = sr.Camera(eye=(0, 0, 5))

    def pair(gap):
        return Scene(mesh=plane, size=(32, 32), camera=camera, depth_format="unorm16",
                     objects=(sr.Object(plane), sr.Object(plane, sr.model_matrix(translate=(0, 0, gap)))))

    with warning_filters.catch_warnings():
        warning_filters.simplefilter("ignore")  # (the coplanar pair's own warnings)
        fighting, apart = predicted_fight_share(pair(1e-6)), predicted_fight_share(pair(1.0))
    assert fighting > 0.1 and apart == 0.0


@pytest.mark.gl
def test_a_frame_that_fights_everywhere_lowers_the_floors_to_zero_not_below():
    """Two copies of a plane that fill the frame: every pixel is beyond the predicted z-fighting
    boundary (share 1.0), and the floors 0.999 minus the share were -0.001: compare_scene refused
    its own acceptance ("unorm8_identical_fraction_min: expected a fraction in [0, 1]") in full
    mode (found by a sweep of random scenes of several objects). A floor is never below 0."""
    import warnings as warning_filters

    from softraster import compare as C
    from softraster.compare import compare_scene, predicted_fight_share, scene_tolerances
    from softraster.scene import Scene

    plane = sr.primitives.plane(4.0, 4.0, 4, 4)
    scene = Scene(mesh=plane, camera=sr.Camera(eye=(0, 0, 1.5), near=0.5, far=10.0), size=(16, 12), shading="flat",
                  objects=(sr.Object(plane), sr.Object(plane)))
    with warning_filters.catch_warnings():
        warning_filters.simplefilter("ignore")
        assert predicted_fight_share(scene) == 1.0
        floors = {key: value for key, value in scene_tolerances(scene, "flat", "full").items() if key.endswith("_min")}
        assert floors == {"unorm8_identical_fraction_min": 0.0}
        for mode in ("full", "shared"):  # both measured and checked; shared keeps its exact bounds
            comparison = compare_scene(scene, mode=mode)
            assert comparison.passed, (mode, comparison.failures)
        assert scene_tolerances(scene, "flat", "shared") == C.TOLERANCES["shared"]


def test_a_tolerance_is_ascii_and_given_once():
    """``color_max_abs=١`` (an Arabic-Indic one) was read as 1 by float(), where --size refuses it;
    ``color_max_abs=1,color_max_abs=2`` kept the last silently. Both are refused by name; a profile
    then a bound of one of its metrics is not a repeat."""
    from softraster.compare import parse_tolerances

    refused(lambda: parse_tolerances(["color_max_abs=\u0661"]), "tolerance color_max_abs: expected a number in ASCII digits")
    refused(lambda: parse_tolerances(["color_max_abs=1,color_max_abs=2"]),
            "expected each metric bounded once (color_max_abs is given as color_max_abs=1 and as color_max_abs=2)")
    refused(lambda: parse_tolerances(["depth_max_abs=1e-3", "depth_max_abs=none"]), "each metric bounded once")
    assert parse_tolerances(["full", "color_max_abs=1e-3"])["color_max_abs"] == 1e-3


# --------------------------------------------------------------------------- metrics against hand counts


def _hand_framebuffer(ids, depth, color=None):
    """A Framebuffer of the given (H, W) ids and depths (colour gray 0.5 unless given)."""
    from softraster.framebuffer import Framebuffer

    ids = np.asarray(ids, np.int64)
    depth = np.asarray(depth, np.float32)
    if color is None:
        color = np.full(ids.shape + (4,), 0.5, np.float32)
    return Framebuffer(color=np.asarray(color, np.float32), depth=depth, triangle_id=ids,
                       bary=np.zeros(ids.shape + (3,), np.float32))


def test_float32_ulps_counts_steps_across_zero_as_nextafter_does():
    """The ulp distance is the number of float32 steps between two values, zero and the sign
    of zero included: counted here by stepping with nextafter."""
    from softraster.compare import float32_ulps

    tiny = np.float32(1e-45)
    assert float32_ulps(np.array([-tiny]), np.array([tiny]))[0] == 2  # -s, (+-)0, +s
    assert float32_ulps(np.array([np.float32(-0.0)]), np.array([np.float32(0.0)]))[0] == 0
    generator = np.random.default_rng(3)
    for _ in range(40):
        start = np.float32(generator.choice([-1.0, 1.0]) * generator.uniform(0, 1e-44))
        steps = int(generator.integers(0, 30))
        value = start
        for _ in range(steps):  # brute force: one step up at a time
            value = np.nextafter(value, np.float32(np.inf))
        assert float32_ulps(np.array([start]), np.array([value]))[0] == steps, (start, steps)  # (-0.0 is a step)


def test_half_level_ties_are_within_their_bound_and_no_wider():
    """A colour 1e-5 of a level from a half level (k + 0.5) / 255 whose two sides round one level
    apart is a tie; one 0.005 of a level from it is not (HALF_LEVEL_TIE = 1e-4 levels)."""
    ids = np.zeros((1, 2), np.int64)
    depth = np.full((1, 2), 0.5)
    for offset, tie in ((1e-5, True), (5e-3, False)):
        below, above = (100.5 - offset) / 255.0, (100.5 + offset) / 255.0
        reference = _hand_framebuffer(ids, depth, np.array([[[below] * 3 + [1.0], [0.2, 0.2, 0.2, 1.0]]]))
        candidate = _hand_framebuffer(ids, depth, np.array([[[above] * 3 + [1.0], [0.2, 0.2, 0.2, 1.0]]]))
        metrics = sr.compare.compare_framebuffers(reference, candidate)
        assert metrics["unorm8_max_level_diff"] == 1
        assert metrics["unorm8_half_level_ties"] == int(tie), offset
        assert metrics["unorm8_identical_fraction"] == 0.5


def test_a_half_level_tie_counts_where_the_faces_differ_and_only_one_level_off():
    """A pixel showing another face in each render (a face drawn twice: either copy may win) whose
    colour sits on a half level in the reference and one level off in the candidate is a tie; one
    whose candidate colour is far from it is not, whatever the reference's value."""
    ids = np.array([[0, 0, 0]], np.int64)
    other = np.array([[5, 5, 5]], np.int64)
    depth = np.full((1, 3), 0.5)
    half = 25.5 / 255.0  # the ambient 0.1 exactly: 25.5 levels, 26 in 8 bits; an ulp below it, 25
    reference = _hand_framebuffer(ids, depth, np.array([[[half] * 3 + [1.0]] * 3]))
    candidate = _hand_framebuffer(other, depth, np.array([[[np.nextafter(np.float32(half), np.float32(0))] * 3 + [1.0],
                                                           [200 / 255.0] * 3 + [1.0], [half] * 3 + [1.0]]]))
    metrics = sr.compare.compare_framebuffers(reference, candidate)
    assert metrics["same_triangle"] == 0 and metrics["triangle_id_mismatches"] == 3
    assert metrics["unorm8_identical_fraction"] == pytest.approx(1 / 3)  # the third pixel's 8 bits agree
    assert metrics["unorm8_half_level_ties"] == 1  # the first: one level, on the half level; not the second
    assert metrics["unorm8_identical_fraction_excluding_ties"] == pytest.approx(1 / 2)


@gl
def test_a_face_drawn_twice_in_another_corner_order_passes_full_mode(tmp_path):
    """A mesh with one face listed twice (corners rotated: the same triangle) and unlit corners:
    GL's full mode picks either copy by an ulp of depth and interpolates the ambient 0.1 (25.5
    levels) with the other copy's roundings, so pixels land a level either side of 25.5. Those
    are half-level ties, and the comparison passes (before, 1.4 % of the pixels failed the 8-bit
    floor)."""
    positions = np.array([[-0.9, -0.7, 0.1], [0.8, -0.5, -0.2], [0.1, 0.9, 0.3], [0.5, 0.5, 0.5]])
    mesh = sr.Mesh(positions, np.array([[0, 1, 2], [1, 2, 0]]),
                   normals=np.zeros((4, 3)))  # zero normals: the ambient term alone, 25.5 levels
    scene = sr.Scene(mesh=mesh, size=(96, 80), camera=sr.Camera(eye=(0.0, 0.0, 3.0))).replace(shading="gouraud")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)  # the zero-length normals, said once
        comparison = sr.compare.compare_scene(scene, "full")
    metrics = comparison.metrics
    assert metrics["covered_both"] > 1000
    assert metrics["unorm8_max_level_diff_all"] <= 1
    assert metrics["unorm8_identical_fraction_excluding_ties"] >= 0.999, metrics["unorm8_half_level_ties"]
    assert comparison.passed, comparison.failures


def test_coverage_and_depth_metrics_are_the_hand_counts():
    """Reference covers 5 pixels, candidate 4: 2 only in the reference, 1 only in the candidate,
    3 in both, of which 1 shows another face at a depth 0.25 away (so depth_max_abs_covered_both
    is 0.25) and 2 the same face 1/1024 apart (depth_max_abs)."""
    reference = _hand_framebuffer([[0, 0, 1, 2, 3, -1]], [[0.5, 0.5, 0.5, 0.5, 0.5, 1.0]])
    candidate = _hand_framebuffer([[0, 0, 7, -1, -1, 4]],
                                  [[0.5, 0.5 + 1 / 1024, 0.75, 1.0, 1.0, 0.5]])
    metrics = sr.compare.compare_framebuffers(reference, candidate)
    assert (metrics["only_reference"], metrics["only_candidate"]) == (2, 1)
    assert metrics["coverage_mismatches"] == 3 and metrics["covered_both"] == 3 and metrics["same_triangle"] == 2
    assert metrics["triangle_id_mismatches"] == 1 and metrics["triangle_id_mismatches_tied"] == 0
    assert metrics["depth_max_abs"] == 1 / 1024
    assert metrics["depth_max_abs_covered_both"] == 0.25


def test_the_eight_bit_difference_rounds_each_side_to_its_level():
    """0.6 / 255 and 0.4 / 255 are levels 1 and 0 under GL's rounding: one level apart (a floor
    would put both at 0)."""
    from softraster.compare import difference_image

    got = difference_image(np.full((1, 1, 3), 0.6 / 255), np.full((1, 1, 3), 0.4 / 255), eight_bit=True)
    assert got[0, 0] == 1 / 255
    assert difference_image(np.full((1, 1, 3), 0.6 / 255), np.full((1, 1, 3), 0.4 / 255))[0, 0] == pytest.approx(0.2 / 255)


# --- round five of planted bugs: the survivors' tests ---------------------------------------------


def test_the_coverage_mismatch_fraction_is_of_the_covered_union_not_of_the_frame():
    """6 pixels, 4 covered by either render (the union), 2 of them by one only: the fraction the
    shared-mode bound of 0 and full mode's 1e-4 are about is 2 / 4, not 2 / 6 (hand count)."""
    reference = _hand_framebuffer([[0, 0, 1, -1, -1, -1]], [[0.5, 0.5, 0.5, 1.0, 1.0, 1.0]])
    candidate = _hand_framebuffer([[0, -1, 1, 2, -1, -1]], [[0.5, 1.0, 0.5, 0.5, 1.0, 1.0]])
    metrics = sr.compare.compare_framebuffers(reference, candidate)
    assert (metrics["covered_union"], metrics["coverage_mismatches"], metrics["pixels"]) == (4, 2, 6)
    assert metrics["coverage_mismatch_fraction"] == 0.5


def test_depth_ulps_are_measured_on_same_triangle_pixels_only():
    """Pixel 0 shows face 0 in both, one float32 step apart (1 ulp, counted by nextafter); pixel 1
    shows faces 1 and 2 at depths 0.5 and 0.75 (no common value): depth_max_ulps is 1, as
    depth_max_abs is that one step."""
    step = np.nextafter(np.float32(0.5), np.float32(1.0))
    reference = _hand_framebuffer([[0, 1]], [[0.5, 0.5]])
    candidate = _hand_framebuffer([[0, 2]], [[step, 0.75]])
    metrics = sr.compare.compare_framebuffers(reference, candidate)
    assert metrics["depth_max_ulps"] == 1
    assert metrics["depth_max_abs"] == float(step) - 0.5


def test_the_all_pixels_level_difference_counts_the_coverage_mismatches():
    """unorm8_max_level_diff_all is over every pixel: a pixel the reference draws white and the
    candidate leaves black is 255 levels apart, while the same-triangle pixel is 1 level apart
    (hand levels: 128 / 255 against 127 / 255)."""
    white, black = [1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 1.0]
    reference = _hand_framebuffer([[0, 1]], [[0.5, 0.5]], [[[128 / 255] * 3 + [1.0], white]])
    candidate = _hand_framebuffer([[0, -1]], [[0.5, 1.0]], [[[127 / 255] * 3 + [1.0], black]])
    metrics = sr.compare.compare_framebuffers(reference, candidate)
    assert metrics["unorm8_max_level_diff"] == 1
    assert metrics["unorm8_max_level_diff_all"] == 255
