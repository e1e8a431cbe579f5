"""The lit shadings' precision (RenderSettings.precision): float32 as GLSL computes, the default,
and float64 for checking the report's equations; and the specular power, one evaluation on
every CPU (lighting.specular_power). The references here are independent: Python's math.pow,
the float64 computation, OpenGL (llvmpipe) and the reference pipeline.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

import softraster as sr
from softraster.compare import TOLERANCES
from softraster.errors import ParameterError, SceneError
from softraster.lighting import SQUARING_MAX, Material, PointLight, phong_lighting, specular_power
from softraster.reference import render as reference_render
from softraster.scene import scene_from_dict
from softraster.settings import RenderSettings
from softraster.shading import PRECISIONS
from softraster.viewer.state import scene_toml

LIT = ("gouraud", "phong", "flat", "normals")
CAMERA = sr.Camera(eye=(0.4, 0.3, 3.2))
MESH = sr.primitives.icosphere(3)


def _cosines(dtype, count=20001):
    rng = np.random.default_rng(7)
    values = np.concatenate([rng.random(count), [0.0, 1.0, 1e-30, 0.5, 1.0 - 2.0 ** -24, 1.0 + 2.0 ** -23]])
    return values.astype(dtype)


# ----------------------------------------------------------------------------- specular_power


@pytest.mark.parametrize("dtype", [np.float32, np.float64], ids=["float32", "float64"])
@pytest.mark.parametrize("n", [1.0, 2.0, 3.0, 5.0, 8.0, 32.0, 40.0, 48.0, 64.0, 127.0, 256.0, 257.0, 1000.0, 4096.0,
                               65536.0])
def test_integer_powers_are_within_their_bound_of_the_exact_power(dtype, n):
    """x^n by repeated squaring: every multiplication rounds once, so the relative error is at most
    about (n - 1) unit roundoffs u (a square doubles its input's error and adds one rounding), and
    where products fall among the subnormals each rounding adds at most half the smallest
    subnormal s (carried on by factors <= 1): |x^n - exact| <= n u exact + n s, against math.pow
    of the same (exact) input. Also what the bound allows is used: the error is not zero. Above
    SQUARING_MAX of the type (256 for float32) the float64 polynomial rounded once: within one
    rounding (u) of the exact power."""
    x = _cosines(dtype)
    got = specular_power(x, n)
    assert got.dtype == dtype
    exact = np.array([math.pow(float(v), n) for v in x])
    unit = float(np.finfo(dtype).eps) / 2
    smallest = float(np.finfo(dtype).smallest_subnormal)
    error = np.abs(got.astype(np.float64) - exact)
    assert np.all(error <= n * unit * exact + n * smallest)
    if n > SQUARING_MAX[dtype]:
        assert np.all(error <= 1.0001 * unit * exact + smallest)
    if n > 2:
        assert error.max() > 0  # rounded in dtype, not computed wider


@pytest.mark.parametrize("dtype", [np.float32, np.float64], ids=["float32", "float64"])
def test_small_powers_are_the_exact_products(dtype):
    x = _cosines(dtype)
    assert np.array_equal(specular_power(x, 0.0), (x > 0).astype(dtype))  # 0^0 = 0, as GLSL's pow on llvmpipe
    assert np.array_equal(specular_power(x, 1.0), x)
    assert np.array_equal(specular_power(x, 2.0), x * x)
    assert np.array_equal(specular_power(x, 3.0), x * (x * x))
    assert np.array_equal(specular_power(x, 4.0), (x * x) * (x * x))


@pytest.mark.parametrize("n", [0.5, 1.5, 7.3, 31.999, 100.25, 2.0 ** 17, 1e6 + 0.5])
def test_other_powers_are_within_their_bound_of_the_exact_power(n):
    """2^(n log2 x) from additions and multiplications: log2 x to a few units in the last place,
    so the relative error is about (1 + |n log2 x|) times a few units: bound 4e-16 (1 + |t|)."""
    x = _cosines(np.float64)
    got = specular_power(x, n)
    exact = np.array([math.pow(float(v), n) for v in x])
    t = np.abs(n * np.log2(np.where(x > 0, x, 1.0)))  # 0^n = 0: no error to bound
    bound = 4e-16 * (1.0 + t) * exact + 2.0 ** -1074 * 4
    assert np.all(np.abs(got - exact) <= bound)
    assert specular_power(np.array([0.0]), n)[0] == 0.0
    as32 = specular_power(x.astype(np.float32), n)
    assert as32.dtype == np.float32
    wide = np.array([math.pow(float(v), n) for v in x.astype(np.float32)])
    assert np.all(np.abs(as32.astype(np.float64) - wide) <= 2.0 ** -23 * wide + 1e-44)


def test_the_lighting_never_calls_numpys_power(monkeypatch):
    """numpy's power is SVML's on AVX-512 processors and the C library's elsewhere, and their last
    bits differ: the lit shadings must not depend on it (any shininess, both precisions)."""
    def refused(*args, **kwargs):
        raise AssertionError("np.power called")

    monkeypatch.setattr(np, "power", refused)
    for shininess in (32.0, 7.5):
        material = Material(shininess=shininess)
        for precision in PRECISIONS:
            for shading in ("gouraud", "phong", "flat"):
                sr.render(MESH, CAMERA, (24, 24), shading, material=material, precision=precision)
    phong_lighting(np.zeros((2, 3)), np.ones((2, 3)), (0, 0, 5), PointLight(), Material(model="blinn_phong"))


# ----------------------------------------------------------------------------- the setting


def test_float32_is_the_default_and_both_are_recorded():
    assert RenderSettings(CAMERA).precision == "float32"
    fb = sr.render(MESH, CAMERA, (16, 16), "phong")
    assert fb.info["precision"] == "float32"
    assert sr.render(MESH, CAMERA, (16, 16), "phong", precision="float64").info["precision"] == "float64"
    assert scene_from_dict({"mesh": {"builtin": "cube"}}).precision == "float32"


@pytest.mark.parametrize("bad", ["float16", "double", "", None, 32, np.float32, "Float32"])
def test_a_bad_precision_is_one_clear_error(bad):
    builds = [lambda: RenderSettings(CAMERA, precision=bad),
              lambda: sr.render(MESH, CAMERA, (8, 8), "phong", precision=bad),
              lambda: reference_render(MESH, CAMERA, (8, 8), "phong", precision=bad)]
    if bad is not None:  # explain's None: the scene's own precision
        builds.append(lambda: sr.explain_pixel(MESH, (4, 4), camera=CAMERA, size=(8, 8), shading="phong",
                                               precision=bad))
    for build in builds:
        with pytest.raises(ParameterError, match="precision"):
            build()
    with pytest.raises(SceneError, match="'precision' must be one of float32, float64"):
        scene_from_dict({"mesh": {"builtin": "cube"}, "precision": bad}, path="bad.toml")
    with pytest.raises(ParameterError, match=f"got {bad!r}" if bad is not None else "got None"):
        sr.render(MESH, CAMERA, (8, 8), "phong", precision=bad)


def test_lights_and_coefficients_stay_where_float32_lighting_is_exact_enough():
    """A light beyond 1e18 (whose squared distance overflows float32) and intensities beyond
    float32's largest are refused, naming the field; at 1e18 both precisions agree."""
    with pytest.raises(ParameterError, match="light.position: expected coordinates of magnitude at most 1e"):
        PointLight(position=(1e20, 1e20, 1e20))
    for build, name in ((lambda: PointLight(color=1e39), "light.color"), (lambda: Material(diffuse=1e39), "material.diffuse"),
                        (lambda: Material(ambient=(0.1, 4e38, 0.1)), "material.ambient")):
        with pytest.raises(ParameterError, match=f"{name}: expected numbers of magnitude at most 3.4"):
            build()
    far = [PointLight(position=(1e18, 1e18, 1e18))]
    single = sr.render(MESH, CAMERA, (48, 40), "phong", light=far)
    double = sr.render(MESH, CAMERA, (48, 40), "phong", light=far, precision="float64")
    assert np.abs(single.color.astype(np.float64) - double.color).max() <= 2e-5
    assert single.color[..., 0].max() > 0.2  # lit by the light, not only by the ambient 0.1


@pytest.mark.parametrize("shading", LIT + ("depth", "linear_depth"))
def test_only_the_colour_of_the_lit_shadings_depends_on_the_precision(shading):
    """Depth, ids and barycentrics are the same arrays; the float32 colour is within 2e-5 of the
    float64 one (a few float32 roundings of colours below 1.4), and differs somewhere (it is
    computed in float32, not rounded from float64) for the lit shadings and the Z'-buffer, whose
    linearization is computed in the precision too; the Z-buffer's gray is the depth itself."""
    single = sr.render(MESH, CAMERA, (96, 96), shading)
    double = sr.render(MESH, CAMERA, (96, 96), shading, precision="float64")
    for name in ("depth", "triangle_id", "bary"):
        assert np.array_equal(getattr(single, name), getattr(double, name))
    difference = np.abs(single.color.astype(np.float64) - double.color)
    assert difference.max() <= 2e-5
    assert (difference.max() > 0) == (shading in LIT + ("linear_depth",))


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("shading", LIT)
def test_the_reference_pipeline_computes_each_precision_bit_for_bit(precision, shading):
    material = Material(shininess=7.5, model="blinn_phong") if shading == "phong" else Material()
    lights = [PointLight(), PointLight(position=(-3.0, 1.0, 2.0), color=(0.3, 0.5, 0.2))]
    mesh = sr.primitives.icosphere(1)
    args = (mesh, CAMERA, (20, 16), shading)
    engine = sr.render(*args, light=lights, material=material, precision=precision)
    reference = reference_render(*args, light=lights, material=material, precision=precision)
    assert np.array_equal(engine.color, reference.color)
    assert reference.info["precision"] == precision


@pytest.mark.parametrize("precision", PRECISIONS)
def test_explain_shows_the_colour_of_the_render_in_its_precision(precision):
    fb = sr.render(MESH, CAMERA, (32, 32), "phong", precision=precision)
    report = sr.explain_pixel(MESH, (16, 16), camera=CAMERA, size=(32, 32), shading="phong", precision=precision)
    assert report["precision"] == precision
    assert np.array_equal(np.float32(report["color"]), fb.color[16, 16])
    assert np.array_equal(np.float32(report["lighting"]["terms"]["color"]), fb.color[16, 16])


def test_float32_lighting_is_within_its_bound_of_the_float64_equations():
    rng = np.random.default_rng(3)
    position = rng.normal(size=(5000, 3))
    normal = rng.normal(size=(5000, 3))
    lights = (PointLight(), PointLight(position=(-4.0, 2.0, 1.0), color=(0.5, 0.7, 0.9)))
    for model in ("phong", "blinn_phong"):
        material = Material(shininess=48.0, model=model)
        single, bad32 = phong_lighting(position, normal, (0.5, 1.0, 6.0), lights, material, np.float32)
        double, bad64 = phong_lighting(position, normal, (0.5, 1.0, 6.0), lights, material)
        assert single.dtype == np.float32 and double.dtype == np.float64
        assert np.array_equal(bad32, bad64)
        assert np.abs(single - double).max() <= 5e-5  # n = 48 amplifies the cosine's rounding 48 times


def test_golden_parameter_changes_read_an_absent_precision_as_float32():
    from softraster.golden_check import parameter_changes

    stored = scene_from_dict({"mesh": {"builtin": "cube"}, "precision": "float64"}).parameters()
    current = scene_from_dict({"mesh": {"builtin": "cube"}, "precision": "float32"}).parameters()
    assert "precision" not in current
    assert parameter_changes(stored, current) == ["precision: float64 -> float32"]
    assert parameter_changes(current, {**current, "precision": "float32"}) == []


def test_the_precision_is_a_scene_key_the_viewer_saves_and_the_command_line_sets(tmp_path):
    scene = scene_from_dict({"mesh": {"builtin": "icosphere", "subdivisions": 2}, "precision": "float64",
                             "size": [24, 24]})
    assert scene.precision == "float64" and scene.parameters()["precision"] == "float64"
    assert "precision" not in scene.replace(precision="float32").parameters()  # old manifests stay valid
    text = scene_toml(scene)
    assert 'precision = "float64"' in text
    path = tmp_path / "saved.toml"
    path.write_text(text)
    again = sr.load_scene(str(path))
    assert again.precision == "float64"
    assert np.array_equal(again.render().color, scene.render().color)
    out = tmp_path / "out.png"
    run = subprocess.run([sys.executable, "-m", "softraster", "render", str(path), "--precision", "float32",
                          "-o", str(out), "--json"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert '"precision": "float32"' in run.stdout
    bad = subprocess.run([sys.executable, "-m", "softraster", "render", str(path), "--precision", "half",
                          "-o", str(out)], capture_output=True, text=True)
    assert bad.returncode == 2 and "precision" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.gl
def test_the_comparison_with_gl_renders_the_scenes_precision():
    """softraster compare and assert_gl_parity render the numpy side in the scene's precision;
    GL's framebuffer says float32."""
    from softraster.compare import compare_render, compare_scene
    from softraster.testing import assert_gl_parity

    scene = scene_from_dict({"mesh": {"builtin": "icosphere", "subdivisions": 2}, "precision": "float64",
                             "size": [48, 40], "shading": "phong"})
    comparison = compare_scene(scene, "shared")
    assert np.array_equal(comparison.reference.color, scene.render().color)
    assert comparison.to_json()["precision"] == "float64" and "numpy's shading in float64" in comparison.report()
    assert not np.array_equal(comparison.reference.color, scene.replace(precision="float32").render().color)
    assert comparison.reference.info["precision"] == "float64" and comparison.candidate.info["precision"] == "float32"
    assert comparison.passed
    direct = compare_render(scene.mesh, scene.camera, scene.size, "phong", mode="shared", precision="float64")
    assert direct.reference.info["precision"] == "float64"
    assert assert_gl_parity(scene.mesh, scene.camera, scene.size, "phong", precision="float64").passed
    with pytest.warns(sr.SoftrasterWarning, match="precision 'float64' is the numpy backend's: the gl backend"):
        gl = sr.render(scene.mesh, scene.camera, scene.size, "phong", backend="gl", precision="float64")
    assert gl.info["precision"] == "float32"


@pytest.mark.gl
@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("shading", LIT)
def test_each_precision_agrees_with_opengl(precision, shading):
    """Both precisions hold the shared-mode colour tolerance against llvmpipe (GL computes in
    float32; the difference is GL's own interpolation, docs/equations.md "Precision")."""
    mesh = sr.load_mesh(sr.scene.find_mesh_file("suzanne.obj", None)).normalized()
    settings = dict(camera=sr.Camera(eye=(0.6, 0.4, 3.0)), size=(160, 120), shading=shading,
                    material=Material(shininess=40.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        ours = sr.render(mesh, precision=precision, **settings)
        gl = sr.render(mesh, backend="gl", gl_mode="shared", **settings)
    same = (ours.triangle_id >= 0) & (ours.triangle_id == gl.triangle_id)
    assert same.sum() > 2000
    difference = np.abs(ours.color[same].astype(np.float64) - gl.color[same])
    assert difference.max() <= TOLERANCES["shared"]["color_max_abs"]


@pytest.mark.gl
def test_a_gl_golden_of_a_float64_scene_says_that_gl_computed_float32(tmp_path):
    from softraster import golden

    scene_file = tmp_path / "ball64.toml"
    scene_file.write_text('precision = "float64"\nsize = [24, 24]\n[mesh]\nbuiltin = "icosphere"\nsubdivisions = 1\n')
    result = golden.generate([str(scene_file)], tmp_path / "g", backend="gl")
    (entry,) = result.entries
    assert entry["parameters"]["precision"] == "float64"
    assert any("the gl backend computes the shading in float32" in w for w in entry["warnings"]), entry["warnings"]


def test_float64_asked_of_gl_warns_once_and_only_for_the_lit_shadings():
    """Only where the precision changes the numbers: the lit shadings and the Z'-buffer's
    linearization (the GL backend computes both in float32), not the Z-buffer's gray."""
    from softraster.pipeline import warn_if_precision_unused

    for precision, backend, shading, warns in (("float64", "gl", "phong", True), ("float64", "gl", "depth", False),
                                               ("float64", "gl", "linear_depth", True), ("float32", "gl", "phong", False),
                                               ("float64", "numpy", "phong", False)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            warn_if_precision_unused(precision, backend, shading)
        assert len(caught) == int(warns), (precision, backend, shading)
        if warns:
            assert issubclass(caught[0].category, sr.SoftrasterWarning) and caught[0].filename == __file__
    with warnings.catch_warnings(record=True) as caught:  # the numpy backend in float64: nothing to say
        warnings.simplefilter("always")
        sr.render(MESH, CAMERA, (16, 16), "phong", precision="float64")
    assert not caught


def test_stages_and_explain_say_the_precision_in_their_text(tmp_path):
    stages = subprocess.run([sys.executable, "-m", "softraster", "stages", "icosphere:subdivisions=1", "--size", "48x40",
                             "--shading", "gouraud", "--precision", "float64", "--out", str(tmp_path / "st")],
                            capture_output=True, text=True)
    assert stages.returncode == 0, stages.stderr
    assert "contact sheet (icosphere, 48x40, gouraud in float64, pixel" in stages.stdout
    for precision, ambient in (("float32", "ambient k_a = (0.100000001, 0.100000001, 0.100000001)"),
                               ("float64", "ambient k_a = (0.1, 0.1, 0.1)")):
        explain = subprocess.run([sys.executable, "-m", "softraster", "explain", "icosphere:subdivisions=2", "--size",
                                  "64x48", "--shading", "phong", "--pixel", "32,24", "--precision", precision],
                                 capture_output=True, text=True)
        assert explain.returncode == 0, explain.stderr
        assert f"shading phong in {precision}" in explain.stdout and ambient in explain.stdout
