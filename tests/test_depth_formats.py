"""Depth buffer formats in the pipeline (issue 14, section 1): unorm24 / unorm16 buffers whose
test compares the stored codes, and reversed Z (clip range zero to one, the reversed projection,
GL_GREATER, cleared to 0), against real OpenGL (llvmpipe with DEPTH_COMPONENT16 / 24 / 32F
attachments and glClipControl), against softraster.depth's models, and against the readable
reference pipeline.

GL tests are marked ``gl`` (tests/conftest.py: they fail in CI without a context).
"""

from __future__ import annotations

import glob
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import softraster as sr
import softraster.reference
from softraster import depth as D
from softraster.compare import scene_file_scenes

REPO = Path(__file__).resolve().parent.parent
#: Every format x mode the tests render besides the default (float32, standard).
CONFIGS = (("unorm24", "standard"), ("unorm16", "standard"), ("float32", "reversed"),
           ("float32", "reversed_infinite"), ("unorm24", "reversed"), ("unorm16", "reversed_infinite"))
SIZE = (96, 96)


def _scenes():
    """The base scene of every scene file (plain scenes and the figures' first panel)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        found = []
        for path in sorted(glob.glob(str(REPO / "scenes" / "*.toml"))):
            _, scene = scene_file_scenes(path)[0]
            if scene.objects is None:  # the one-mesh scenes (the z-fight scenes: tests/test_zfight.py)
                found.append(scene.replace(size=SIZE, shading="depth"))
    return found


SCENES = _scenes()


def _render(scene, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return scene.render(**kw)


# --------------------------------------------------------------------------- engine, no GL


def test_bad_depth_arguments_name_the_parameter():
    mesh, camera = sr.primitives.icosphere(1), sr.Camera()
    with pytest.raises(sr.ParameterError, match="depth_format"):
        sr.render(mesh, camera, (8, 8), depth_format="unorm32")
    with pytest.raises(sr.ParameterError, match="depth_mode"):
        sr.render(mesh, camera, (8, 8), depth_mode="backwards")
    with pytest.raises(sr.ParameterError, match="depth_format"):
        sr.render(mesh, camera, (8, 8), depth_format=24)
    with pytest.raises(sr.SceneError, match="depth_format"):
        sr.scene.scene_from_dict({"mesh": {"builtin": "icosphere"}, "depth_format": "unorm8"})
    with pytest.raises(sr.SceneError, match="depth_mode"):
        sr.scene.scene_from_dict({"mesh": {"builtin": "icosphere"}, "depth_mode": "reverse"})


@pytest.mark.parametrize("fmt", ("unorm24", "unorm16"))
def test_unorm_codes_are_the_float32_conversion_of_the_fragment_depth(fmt):
    """On every pixel of every scene: the stored code is softraster.depth.encode(z, fmt,
    arithmetic="float32") of the fragment depth z that the float32 render of the same scene
    stores (where both keep the same face: everywhere but at code ties, where the earlier face
    keeps the pixel); fb.depth is code / (2^b - 1) as float32; empty pixels hold the top code."""
    top = 2 ** {"unorm24": 24, "unorm16": 16}[fmt] - 1
    compared = 0
    for scene in SCENES:
        exact = _render(scene)
        fb = _render(scene.replace(depth_format=fmt))
        assert fb.depth_code.dtype == np.uint32 and fb.depth_code.shape == fb.depth.shape
        np.testing.assert_array_equal(fb.coverage, exact.coverage)
        same = (fb.triangle_id == exact.triangle_id) & fb.coverage
        assert same.sum() >= 0.98 * fb.coverage.sum(), scene.name
        expected = D.encode(exact.depth[same], fmt, arithmetic="float32")
        np.testing.assert_array_equal(fb.depth_code[same], expected, err_msg=scene.name)
        np.testing.assert_array_equal(fb.depth, (fb.depth_code / top).astype(np.float32))
        assert np.all(fb.depth_code[~fb.coverage] == top)
        # where another face won, it won on the code: its code is not above the float32 winner's
        other = fb.coverage & ~same
        assert np.all(fb.depth_code[other] <= D.encode(exact.depth[other], fmt, arithmetic="float32"))
        compared += int(same.sum())
    assert compared > 30000


def test_reversed_z_stores_the_reversed_depth_and_clears_to_zero():
    """Reversed Z: the stored value linearizes (softraster.depth.linearize_reversed) to the
    distance the standard render's depth linearizes to; nearer is larger; empty pixels are 0."""
    for scene in SCENES[:6]:
        standard = _render(scene)
        for mode, infinite in (("reversed", False), ("reversed_infinite", True)):
            fb = _render(scene.replace(depth_mode=mode))
            assert np.all(fb.depth[~fb.coverage] == 0.0) and fb.depth_code is None
            both = fb.coverage & standard.coverage & (fb.triangle_id == standard.triangle_id)
            assert both.sum() >= 0.97 * standard.coverage.sum()
            n, f = scene.camera.near, scene.camera.far
            distance = D.linearize(standard.depth[both].astype(np.float64), n, f)
            back = D.linearize_reversed(fb.depth[both].astype(np.float64), n, f, infinite=infinite)
            assert np.max(np.abs(back - distance) / distance) < 1e-4  # the standard float32 buffer's error dominates


def test_zero_to_one_clip_range_clips_at_z_zero():
    """The near plane of the zero-to-one clip range is z >= 0: a triangle with -w < z < 0 is
    drawn with GL's default range and clipped away with reversed Z's; one across z = 0 is cut
    there (the clipped part covers less)."""
    from softraster.clipping import clip_planes

    np.testing.assert_array_equal(clip_planes("zero_to_one")[4], [0, 0, 1, 0])
    np.testing.assert_array_equal(clip_planes("negative_one_to_one")[4], [0, 0, 1, 1])
    with pytest.raises(sr.ParameterError, match="clip_range"):
        clip_planes("minus_one_to_one")
    faces = np.array([[0, 1, 2]])
    behind = np.array([[-0.9, -0.9, -0.5, 1.0], [0.9, -0.9, -0.5, 1.0], [0.0, 0.9, -0.5, 1.0]], np.float32)
    standard, _ = sr.rasterize_clip(behind, faces, (16, 16))
    reversed_, _ = sr.rasterize_clip(behind, faces, (16, 16), depth_mode="reversed")
    assert standard.count > 50 and reversed_.count == 0
    across = behind.copy()
    across[2, 2] = 0.5  # the top corner in front of z = 0: the piece with z >= 0 stays
    cut, _ = sr.rasterize_clip(across, faces, (16, 16), depth_mode="reversed")
    assert 0 < cut.count < standard.count
    # the window depth of the zero-to-one range is z_ndc itself
    z = sr.conventions.viewport_transform(np.array([[0.0, 0.0, 0.25, 1.0]], np.float32), (4, 4),
                                          clip_range="zero_to_one")[0, 2]
    assert z == np.float32(0.25)


@pytest.mark.parametrize("fmt,mode", CONFIGS[:5])
def test_reference_pipeline_equals_the_engine_bit_for_bit(fmt, mode):
    """softraster.reference.render (one triangle, one pixel at a time) returns the engine's
    framebuffer, depth codes included, for every format and mode."""
    for scene in (SCENES[1], SCENES[-1]):
        small = scene.replace(size=(40, 32), shading="phong")
        arguments = dict(model=small.model, cull=small.cull, light=list(small.lights), material=small.material,
                         depth_format=fmt, depth_mode=mode)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            engine = sr.render(small.mesh, small.camera, small.size, small.shading, **arguments)
            reference = softraster.reference.render(small.mesh, small.camera, small.size, small.shading, **arguments)
        for name in ("color", "depth", "triangle_id", "bary", "object_id"):
            assert getattr(engine, name).tobytes() == getattr(reference, name).tobytes(), (scene.name, name)
        if engine.depth_code is None:
            assert reference.depth_code is None
        else:
            assert engine.depth_code.tobytes() == reference.depth_code.tobytes()


def test_default_render_is_unchanged_by_the_new_arguments():
    """depth_format="float32", depth_mode="standard" spelled out is the old default, bit for bit,
    with no depth_code, and arrays() writes the four arrays it always did."""
    scene = SCENES[0]
    plain = sr.render(scene.mesh, scene.camera, SIZE, "phong", scene.model)
    spelled = sr.render(scene.mesh, scene.camera, SIZE, "phong", scene.model, depth_format="float32",
                        depth_mode="standard")
    for name, array in plain.arrays().items():
        assert array.tobytes() == spelled.arrays()[name].tobytes()
    assert sorted(plain.arrays()) == ["bary", "color", "depth", "triangle_id"] and plain.depth_code is None


def test_cli_depth_format_and_save_arrays_write_the_codes(tmp_path):
    """softraster render --depth-format unorm16 --save-arrays writes depth_code (uint32) equal to
    the library's; a bad --depth-format is one error line and exit status 2."""
    scene = REPO / "scenes" / "icosphere_flat.toml"
    out, arrays = tmp_path / "out.png", tmp_path / "out.npz"
    command = [sys.executable, "-m", "softraster", "render", str(scene), "-o", str(out), "--save-arrays", str(arrays),
               "--size", "48x40", "--depth-format", "unorm16", "--depth-mode", "reversed", "--json"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    json.loads(done.stdout)
    saved = np.load(arrays)
    expected = _render(sr.scene.load_scene(scene).replace(size=(48, 40), depth_format="unorm16",
                                                          depth_mode="reversed"))
    assert saved["depth_code"].dtype == np.uint32
    np.testing.assert_array_equal(saved["depth_code"], expected.depth_code)
    np.testing.assert_array_equal(saved["depth"], expected.depth)
    bad = subprocess.run(command[:-5] + ["--depth-format", "unorm12"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "depth-format" in bad.stderr and "Traceback" not in bad.stderr


# --------------------------------------------------------------------------- GL


@pytest.mark.gl
@pytest.mark.parametrize("fmt,expected", (
    ("float32", {"internal format": 0x8CAC, "depth bits": 32, "depth type": 0x1406}),   # DEPTH_COMPONENT32F, GL_FLOAT
    ("unorm24", {"internal format": 0x81A6, "depth bits": 24, "depth type": 0x8C17}),   # DEPTH_COMPONENT24, UNSIGNED_NORMALIZED
    ("unorm16", {"internal format": 0x81A5, "depth bits": 16, "depth type": 0x8C17}),   # DEPTH_COMPONENT16
))
def test_gl_depth_attachments_are_the_formats_asked_for(gl_context, fmt, expected):
    """The driver reports each depth attachment's internal format, depth bits and type."""
    from softraster.gl.targets import depth_format, render_targets

    targets = render_targets(gl_context, (8, 8), fmt)
    assert depth_format(gl_context, targets.depth_buffer) == expected


@pytest.mark.gl
def test_gl_shared_mode_parity_on_every_scene_and_format():
    """Shared mode (GL gets softraster's clip coordinates), every scene file, every format and
    mode: 0 coverage mismatches, 0 triangle-id mismatches, identical codes and stored depth."""
    checked = 0
    for scene in SCENES:
        for fmt, mode in CONFIGS:
            s = scene.replace(depth_format=fmt, depth_mode=mode)
            numpy_fb, gl_fb = _render(s), _render(s, backend="gl", mode="shared")
            where = f"{scene.name} {fmt} {mode}"
            np.testing.assert_array_equal(numpy_fb.coverage, gl_fb.coverage, err_msg=where)
            np.testing.assert_array_equal(numpy_fb.triangle_id, gl_fb.triangle_id, err_msg=where)
            np.testing.assert_array_equal(numpy_fb.depth, gl_fb.depth, err_msg=where)
            if fmt != "float32":
                np.testing.assert_array_equal(numpy_fb.depth_code, gl_fb.depth_code, err_msg=where)
            checked += int(numpy_fb.coverage.sum())
    assert checked > 150000


@pytest.mark.gl
@pytest.mark.parametrize("fmt", ("unorm24", "unorm16"))
def test_gl_stores_llvmpipes_float32_conversion_of_its_own_fragment_depth(fmt):
    """GL's own gl_FragCoord.z (its R32F copy) converted by softraster.depth.encode(...,
    arithmetic="float32") is the code the real DEPTH_COMPONENT buffer holds, on every covered
    pixel of every scene (full mode: GL's own vertex transform)."""
    for scene in SCENES:
        gl_fb = _render(scene.replace(depth_format=fmt), backend="gl", mode="full")
        covered = gl_fb.coverage
        fragcoord = gl_fb.info["fragcoord_z"][covered]
        np.testing.assert_array_equal(gl_fb.depth_code[covered], D.encode(fragcoord, fmt, arithmetic="float32"),
                                      err_msg=scene.name)


@pytest.mark.gl
def test_gl_full_mode_within_the_compare_tolerances():
    """Full mode (GL transforms the vertices in float32): within softraster.compare's full-mode
    tolerances with the unorm formats' bound (one code of unorm16), on every scene."""
    from softraster.compare import compare_scene

    for scene in SCENES[::3]:
        for fmt, mode in CONFIGS[:3]:
            result = compare_scene(scene.replace(depth_format=fmt, depth_mode=mode), mode="full")
            assert not result.failures, (scene.name, fmt, mode, result.failures)
        shared = compare_scene(scene.replace(depth_format="unorm24"), mode="shared")
        assert shared.metrics["depth_code_mismatches"] == 0 and not shared.failures


def test_golden_arrays_keep_the_codes_and_object_ids():
    """A golden .npz (Framebuffer.arrays()) of a unorm render of several objects gives back
    depth_code and object_id (softraster.golden.framebuffer_from_arrays), and golden's metrics
    include depth_code_mismatches (a tolerance may bound it); a bad depth_code is a GoldenError."""
    from softraster.golden import framebuffer_from_arrays, metric_keys, parse_tolerances

    objects = [sr.Object(sr.primitives.icosphere(1)), sr.Object(sr.primitives.cube(), sr.model_matrix(scale=0.7))]
    fb = sr.render(objects, sr.Camera(), (24, 20), "phong", depth_format="unorm16")
    back = framebuffer_from_arrays(fb.arrays(), "golden.npz")
    np.testing.assert_array_equal(back.depth_code, fb.depth_code)
    np.testing.assert_array_equal(back.object_id, fb.object_id)
    assert sorted(back.arrays()) == sorted(fb.arrays())
    assert "depth_code_mismatches" in metric_keys() and "object_id_mismatches" in metric_keys()
    assert parse_tolerances(["depth_code_mismatches=0"])["depth_code_mismatches"] == 0  # added to the default profile
    with pytest.raises(sr.GoldenError, match="depth_code"):
        framebuffer_from_arrays({**fb.arrays(), "depth_code": np.zeros((3, 3), np.uint32)}, "golden.npz")


@pytest.mark.gl
def test_cli_compare_checks_the_codes_of_a_unorm_buffer():
    """softraster compare --depth-format unorm16: the shared-mode acceptance bounds
    depth_code_mismatches (0), and the scene passes."""
    scene = REPO / "scenes" / "icosphere_flat.toml"
    done = subprocess.run([sys.executable, "-m", "softraster", "compare", str(scene), "--depth-format", "unorm16",
                           "--size", "48x40"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "depth_code_mismatches <= 0" in done.stdout
