"""Bad inputs hunts found unrefused (huge TOML integers, a PLY list length
beyond the file, images Pillow refuses with ValueError, the viewer's setters given wrong types, a
mesh search path naming a file, a scene's background, an .npz that is no zip; mesh file tokens of
thousands of characters, a PLY of another version, a sweep over [[object]], panel sizes): each gets one
line from softraster's exception hierarchy, never a traceback, and writes nothing."""

from __future__ import annotations

import errno
import io
import os
import pathlib
import re
import struct
import subprocess
import sys
import warnings

import numpy as np
import pytest

import softraster as sr
from softraster.cli import main
from softraster.figures import load_figure
from softraster.image_io import read_png
from softraster.viewer.state import fit_size, panel_size, reduced_size

SCENES = pathlib.Path(__file__).resolve().parent.parent / "scenes"
HUGE = "9" * 400  # a TOML integer beyond float's range (about 1.8e308)


def _run(argv, capsys) -> tuple[int, str]:
    """(exit status, stderr) of the softraster command; a traceback fails the test by raising."""
    status = main([str(a) for a in argv])
    return status, capsys.readouterr().err


# --- finding 1: TOML integers beyond float's range, or beyond int()'s 4300 digits ---------------------

@pytest.mark.parametrize("text, key", [
    (f'[mesh]\nbuiltin = "cube"\n[camera]\neye = [{HUGE}, 0, 5]\n', "camera.eye"),
    (f'size = [{HUGE}, 16]\n[mesh]\nbuiltin = "cube"\n', "size"),
    (f'[mesh]\nbuiltin = "cube"\n[camera]\nfov_y = {HUGE}\n', "camera.fov_y"),
    (f'[mesh]\nbuiltin = "cube"\n[model]\nscale = {HUGE}\n', "model.scale"),
    (f'[mesh]\nbuiltin = "cube"\n[[light]]\ncolor = {HUGE}\n', "light.color"),
    (f'[mesh]\nbuiltin = "cube"\n[material]\nshininess = {HUGE}\n', "material.shininess"),
    (f'background = [{HUGE}, 0, 0]\n[mesh]\nbuiltin = "cube"\n', "background"),
])
def test_a_scene_integer_beyond_float_range_names_the_key(tmp_path, capsys, text, key):
    scene = tmp_path / "huge.toml"
    scene.write_text(text)
    with pytest.raises(sr.SceneError, match=rf"huge\.toml: '{key}' must be a finite number"):
        sr.load_scene(scene)
    status, err = _run(["render", scene, "-o", tmp_path / "x.png", "--no-progress"], capsys)
    assert status == 2 and "Traceback" not in err and f"'{key}'" in err
    assert not (tmp_path / "x.png").exists()


def test_a_scene_integer_of_5000_digits_is_refused_by_its_size(tmp_path):
    scene = tmp_path / "digits.toml"
    scene.write_text(f'x = {"9" * 5000}\n[mesh]\nbuiltin = "cube"\n')
    with pytest.raises(sr.SceneError, match=r"digits\.toml: an integer of more than 4300 digits"):
        sr.load_scene(scene)


def test_one_figure_file_with_a_huge_integer_does_not_break_figures_list(tmp_path, capsys):
    (tmp_path / "ok.toml").write_text('size = [8, 8]\n[mesh]\nbuiltin = "cube"\n'
                                      '[figure]\nsweep = {parameter = "camera.fov_y", values = [30, 40]}\n')
    (tmp_path / "bad.toml").write_text('size = [8, 8]\n[mesh]\nbuiltin = "cube"\n'
                                       f'[figure]\nsweep = {{parameter = "camera.fov_y", values = [{HUGE}]}}\n')
    status, err = _run(["figures", "--scenes", tmp_path, "--list"], capsys)
    assert "Traceback" not in err and "OverflowError" not in err
    assert "'camera.fov_y' must be a finite number" in err


# --- finding 2: a binary PLY list length that no numpy dtype can hold ---------------------------------

@pytest.mark.parametrize("count_type, code, length", [("uint", "<I", 2**32 - 1), ("int", "<i", 2**31 - 1),
                                                       ("uint", "<I", 2**31)])
def test_a_binary_ply_with_a_huge_list_length_is_truncated_not_a_numpy_error(tmp_path, capsys, count_type, code,
                                                                                length):
    header = ("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
              f"property float z\nelement face 1\nproperty list {count_type} int vertex_indices\nend_header\n")
    body = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack(code, length) + struct.pack("<3i", 0, 1, 2)
    path = tmp_path / "huge_list.ply"
    path.write_bytes(header.encode() + body)
    with pytest.raises(sr.MeshError, match=r"huge_list\.ply: the binary data ends in face 1 of the 1"):
        sr.load_mesh(path)
    status, err = _run(["render", path, "-o", tmp_path / "x.png", "--no-progress"], capsys)
    assert status == 2 and "Traceback" not in err and not (tmp_path / "x.png").exists()


def test_the_viewer_refuses_a_ply_with_a_huge_list_length_without_raising(tmp_path):
    from softraster.viewer.state import ViewerState

    header = ("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
              "property float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n")
    path = tmp_path / "huge_list.ply"
    path.write_bytes(header.encode() + struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<I", 2**32 - 1))
    state = ViewerState(sr.Scene(mesh=sr.primitives.cube(), camera=sr.Camera()))
    assert state.load_file(str(path)) is False
    assert state.message.startswith("refused: ") and "huge_list.ply" in state.message


# --- finding 3: image files Pillow rejects with ValueError -----------------------------------------------

@pytest.mark.parametrize("name, data", [
    ("eof.png", b"P3\n"),                                        # a PPM cut short in its header
    ("maxval.png", b"P6\n8 8\n0\n" + b"\0" * 192),               # maxval 0
    ("token.png", b"P2\n8 8\n255\n" + b"x " * 64),               # a PGM of letters
    ("sgi.png", b"\x01\xda" + b"\xff" * 510),                    # an SGI header of nonsense
    ("qoi.png", b"qoif" + struct.pack(">II", 8, 8) + b"\x03\x00" + b"\x00" * 3),  # a QOI without data
])
def test_a_malformed_image_is_an_output_error(tmp_path, capsys, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(sr.OutputError, match=rf"{name}: cannot be read as an image"):
        read_png(path)
    sr.save_png(np.zeros((8, 8, 4), np.float32), tmp_path / "a.png")
    status, err = _run(["golden", "diff", tmp_path / "a.png", path], capsys)
    assert status == 2 and "Traceback" not in err and "cannot be read as an image" in err


# --- finding 4: the viewer's state refuses values of the wrong type, as it refuses bad values ---------------

@pytest.mark.parametrize("change", [
    lambda s: s.set_camera(near="1"),
    lambda s: s.set_camera(far=None),
    lambda s: s.set_light(position=5),
    lambda s: s.set_material(gloss=1.0),
    lambda s: s.set_size(5),
    lambda s: s.orbit(float("inf"), 0.0),
    lambda s: s.zoom("2"),
    lambda s: s.select_model("1"),
    lambda s: s.select_model(1.5),
    lambda s: s.load_file(None),
], ids=["near-str", "far-none", "light-int", "material-unknown", "size-int", "orbit-inf", "zoom-str",
        "model-str", "model-float", "file-none"])
def test_viewer_state_changes_never_raise(change):
    from softraster.viewer.state import ViewerState

    state = ViewerState(sr.Scene(mesh=sr.primitives.cube(), camera=sr.Camera()))
    before = state.scene
    assert change(state) is False
    assert state.scene is before and state.message.startswith("refused: ")


# --- finding 5: SOFTRASTER_MESH_PATH naming a file ------------------------------------------------------

def test_a_mesh_path_naming_a_file_is_said_to_be_no_folder(tmp_path, monkeypatch, capsys):
    mesh = tmp_path / "tri.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", str(mesh))
    monkeypatch.chdir(tmp_path / "..")
    with pytest.raises(sr.MeshError, match=r"SOFTRASTER_MESH_PATH names .*tri\.obj, which is not a folder"):
        sr.load_mesh("tri.obj")
    assert main(["meshes"]) == 0
    assert f"{mesh} (not a folder)" in capsys.readouterr().out


# --- finding 6: a scene file's NaN background names the file -------------------------------------------

def test_a_scene_files_nan_background_names_the_file(tmp_path):
    scene = tmp_path / "bg.toml"
    scene.write_text('background = [nan, 0, 0]\n[mesh]\nbuiltin = "cube"\n')
    with pytest.raises(sr.SceneError, match=r"bg\.toml: background: expected an RGB or RGBA colour of finite"):
        sr.load_scene(scene)


# --- finding 7: an .npz that is no zip archive -----------------------------------------------------------


def _save_npy(path) -> None:
    """One .npy array written under ``path`` (an .npz name), the file closed."""
    with open(path, "wb") as handle:
        np.save(handle, np.zeros((4, 4)))

@pytest.mark.parametrize("kind, make, fragment", [
    ("npy", lambda p: _save_npy(p), "a single .npy array"),
    ("text", lambda p: p.write_text("hello"), "not a zip archive"),
])
def test_an_npz_that_is_not_a_zip_archive_says_so(tmp_path, capsys, kind, make, fragment):
    good = tmp_path / "good.npz"
    sr.save_arrays(good, **sr.render(sr.primitives.cube(), sr.Camera(), (4, 4)).arrays())
    bad = tmp_path / f"{kind}.npz"
    make(bad)
    status, err = _run(["golden", "diff", good, bad], capsys)
    assert status == 2 and "Traceback" not in err
    assert fragment in err and "pickled" not in err


@pytest.mark.parametrize("digits", [400, 5000])  # beyond a float; beyond what Python prints (4300 digits)
def test_a_huge_integer_is_refused_and_shown_by_its_size(digits):
    """ParameterError shows an integer of more than SHOWN_INTEGER_BITS bits by its size: its digits
    may be more than str() prints (ValueError), and thousands of them say nothing. The viewer's
    setters refuse one with that message instead of raising (OverflowError from float())."""
    from softraster.scene import MeshSpec, Scene, load_scene_mesh
    from softraster.viewer.state import ViewerState

    huge = 10 ** digits
    with pytest.raises(sr.ParameterError, match=r"got \(an integer of \d+ bits, 0, 3\)$"):
        sr.Camera(eye=(huge, 0, 3))
    spec = MeshSpec(builtin="icosphere", parameters={"subdivisions": 1})
    mesh, _ = load_scene_mesh(spec, None)
    state = ViewerState(Scene(mesh=mesh, mesh_spec=spec, camera=sr.Camera(eye=(0.0, 0.0, 3.0)), size=(32, 24),
                              name="s"))
    for change in (lambda: state.set_camera(near=huge), lambda: state.orbit(huge, 0), lambda: state.zoom(huge)):
        assert change() is False and "an integer of" in state.message and len(state.message) < 120, state.message


# --- round six: long tokens of mesh files, the PLY version, a sweep over [[object]], a framebuffer's depth ---

DIGITS = "9" * 5000  # past Python's 4,300-digit limit of int()

PLY_TRIANGLE = ("ply\nformat ascii {version}\nelement vertex {count}\nproperty float x\nproperty float y\n"
                "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                "0 0 0\n1 0 0\n0 1 0\n3 0 1 {last}\n")


@pytest.mark.parametrize("name, text, words", [
    ("index.obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 {DIGITS}\n", "a whole number of 5000 digits"),
    ("word.obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x{'a' * 5000}\n", "is not a whole number"),
    ("number.obj", f"v 0 0 x{'a' * 5000}\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "is not a number"),
    ("list.ply", PLY_TRIANGLE.format(version="1.0", count=3, last=DIGITS), "a whole number of 5000 digits"),
    ("count.ply", PLY_TRIANGLE.format(version="1.0", count=DIGITS, last=2), "element 'vertex': '9999"),
    ("header.ply", PLY_TRIANGLE.format(version="1.0", count=3, last=2).replace("end_header", "x" * 5000 + "\nend_header"),
     "unexpected PLY header line"),
    ("counts.off", f"OFF\n3 1 {DIGITS}\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "expected the counts"),
])
def test_a_mesh_file_token_of_thousands_of_characters_is_shown_shortened(tmp_path, capsys, name, text, words):
    """A token of 5000 characters is named by its start and length (the message stays short), and a
    whole number beyond int()'s 4300 digits is said to be one (before: 'is not a whole number', or,
    in a PLY header's element count, a ValueError traceback)."""
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(sr.MeshError) as caught:
        sr.load_mesh(str(path))
    message = str(caught.value)
    assert words in message and "characters)" in message, message[:300]
    assert len(message) < 800, len(message)
    status, err = _run(["render", path, "-o", tmp_path / "out.png"], capsys)
    assert status != 0 and "Traceback" not in err and len(err) < 900 and not (tmp_path / "out.png").exists()


def test_a_ply_of_another_version_is_refused(tmp_path):
    path = tmp_path / "v2.ply"
    path.write_text(PLY_TRIANGLE.format(version="2.0", count=3, last=2))
    with pytest.raises(sr.MeshError, match=r"v2\.ply:2: PLY version '2\.0'; expected 1\.0"):
        sr.load_mesh(str(path))
    path.write_text(PLY_TRIANGLE.format(version="1.0", count=3, last=2))
    assert sr.load_mesh(str(path)).faces.shape == (1, 3)  # the same file at version 1.0 reads


@pytest.mark.parametrize("parameter", ["object", "object.mesh", "object.model.scale"])
def test_a_sweep_over_the_object_list_is_refused_with_what_to_do(tmp_path, parameter):
    """[[object]] is a list of tables: no dotted key names one value of it (before, the message
    suggested 'object.builtin', itself refused)."""
    path = tmp_path / "sweep.toml"
    path.write_text(f'[mesh]\nbuiltin = "cube"\n[figure]\nsweep = {{ parameter = "{parameter}", values = [1, 2] }}\n')
    with pytest.raises(sr.SceneError, match=r"\[\[object\]\] tables are a list.*figure\.panels") as caught:
        load_figure(str(path))
    assert "object.builtin" not in str(caught.value)


def test_a_framebuffer_whose_depth_alone_has_another_size_blames_depth():
    """When colour, ids and barycentrics agree on (H, W) and depth does not, the message names
    depth (before: colour, measured against depth's shape)."""
    arrays = dict(color=np.zeros((4, 5, 4), np.float32), triangle_id=np.zeros((4, 5), np.int64),
                  bary=np.zeros((4, 5, 3), np.float32))
    with pytest.raises(sr.ParameterError, match=r"framebuffer\.depth: .*H, W = 4, 5: the other arrays' shape.*\(3, 5\)"):
        sr.Framebuffer(depth=np.zeros((3, 5), np.float32), **arrays)
    arrays["color"] = np.zeros((3, 5, 4), np.float32)  # colour the odd one out: colour is named
    with pytest.raises(sr.ParameterError, match=r"framebuffer\.color: .*H, W = 4, 5: depth's shape"):
        sr.Framebuffer(depth=np.zeros((4, 5), np.float32), **arrays)


@pytest.mark.parametrize("call, name", [
    (lambda: fit_size((0, 5), (10, 10)), "size"),
    (lambda: fit_size((5, 5), (None, 10)), "panel size"),
    (lambda: fit_size((5, 5), (1, 2, 3)), "panel size"),
    (lambda: reduced_size((5, 5), 0), "reduced size factor"),
    (lambda: reduced_size((0, 5)), "size"),
    (lambda: panel_size(None, 3), "panel size"),
    (lambda: panel_size("3", 3), "panel size"),
])
def test_the_viewers_panel_sizes_refuse_what_imgui_never_gives(call, name):
    """No ZeroDivisionError or TypeError from the panel arithmetic: a ParameterError naming it."""
    with pytest.raises(sr.ParameterError, match=rf"^{name}: expected"):
        call()


class _FullStream(io.StringIO):
    """Standard output on a full disk: every write fails as /dev/full's does."""

    def write(self, text):
        raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("argv", [["depth"], ["meshes"], ["explain", "cube", "--size", "16x16", "--pixel", "8,8", "--json"]])
def test_a_failing_standard_output_is_one_line_not_a_traceback(monkeypatch, capsys, argv):
    monkeypatch.setattr(sys, "stdout", _FullStream())
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2 and "cannot write to standard output (No space left on device)" in err and "Traceback" not in err
    assert isinstance(sys.stdout, _FullStream)  # given back as it was


def test_output_redirected_to_dev_full_is_said_to_fail(tmp_path):
    """The real thing: ``softraster render ... > /dev/full`` (before: an OSError traceback from print)."""
    with open("/dev/full", "w") as full:
        run = subprocess.run([sys.executable, "-m", "softraster", "render", "cube", "--size", "16x16", "-o",
                              str(tmp_path / "r.png")], stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    assert run.stderr.strip().endswith("cannot write to standard output (No space left on device)"), run.stderr
    assert "Traceback" not in run.stderr


def test_clipping_coordinates_near_float32s_range_warn_nothing_in_any_caller(tmp_path, capsys):
    """The clipper's rules (plane distances, DIFFERENT_SIGNS, the new vertex) overflow quietly
    wherever they are called: sr.render did, but zfight.predict and the stages' clip picture
    printed numpy's RuntimeWarnings (a plane scaled by 1e19 or 1e30)."""
    from softraster import zfight

    plane = sr.primitives.plane()
    scene = tmp_path / "huge.toml"
    scene.write_text('size = [16, 16]\n[mesh]\nbuiltin = "plane"\n[model]\nscale = 1e30\n')
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        zfight.predict([sr.Object(plane, model=np.diag([1e19] * 3 + [1])), sr.Object(plane)], sr.Camera(), (16, 16))
        # its own warning is expected: scaled by 1e30, the normals' squared length underflows float32
        warnings.filterwarnings("ignore", "128 pixels with a zero-length or non-finite normal", sr.SoftrasterWarning)
        status, err = _run(["stages", scene, "--out", tmp_path / "stages"], capsys)
    assert status == 0 and "RuntimeWarning" not in err, err


@pytest.mark.parametrize("field, value", [("mesh", None), ("model_params", {"scale": 0.2}), ("material", None),
                                          ("cull", "front")])
def test_one_mesh_changes_to_a_scene_of_objects_are_refused_not_dropped(field, value):
    """Scene.replace(mesh=..., model_params=..., material=..., cull=...) on a scene of [[object]]
    tables was taken and rendered nothing different (each object has its own); the command line
    already refused them. The same values (a no-op) and the scene-wide fields still pass."""
    from softraster.scene import load_scene

    scene = load_scene(str(SCENES / "zfight_planes.toml"))
    assert scene.objects is not None
    if field in ("mesh", "material"):
        value = sr.primitives.torus() if field == "mesh" else sr.Material(ambient=1.0)
    with pytest.raises(sr.ParameterError, match=rf"^Scene\.replace\({field}=\.\.\.\): expected no change of the "
                                                r"one-mesh fields.*each sr\.Object has its own"):
        scene.replace(**{field: value})
    assert scene.replace(**{field: getattr(scene, field)}) is not None  # the same value: nothing changes
    assert scene.replace(camera=scene.camera.replace(fov_y=30.0)).camera.fov_y == 30.0
    plain = scene.replace(objects=None, object_specs=None, **{field: value})  # one mesh again: taken
    assert plain.objects is None


def test_the_viewer_refuses_one_mesh_controls_on_a_scene_of_objects():
    from softraster.scene import load_scene
    from softraster.viewer.state import ViewerState

    state = ViewerState(load_scene(str(SCENES / "zfight_planes.toml")))
    revision = state.revision
    for change, word in ((lambda: state.set_material(ambient=(1.0, 1.0, 1.0)), "material"),
                         (lambda: state.set_model_params(scale=0.2), "model")):
        assert change() is False
        assert state.message.startswith(f"refused: {word}: expected a scene of one mesh"), state.message
    assert state.revision == revision  # nothing taken


def _two_pngs(tmp_path, capsys):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert _run(["render", "cube", "--size", "32x32", "-o", a], capsys)[0] == 0
    assert _run(["render", "cube", "--size", "32x32", "--rotate", "0", "5", "0", "-o", b], capsys)[0] == 0
    return a, b


def test_golden_diff_refuses_bounds_named_on_what_two_images_do_not_hold(tmp_path, capsys):
    """``--tolerance depth_max_abs=0`` on two PNGs passed silently (images have no depth); a
    profile (exact) still checks its colour bounds, as docs/golden.md says."""
    a, b = _two_pngs(tmp_path, capsys)
    status, err = _run(["golden", "diff", a, b, "--tolerance", "depth_max_abs=0,triangle_id_mismatches=0"], capsys)
    assert status == 2 and "--tolerance depth_max_abs: expected bounds on colours alone" in err, err
    assert "triangle_id_mismatches" in err
    status, _ = _run(["golden", "diff", a, b, "--tolerance", "exact"], capsys)
    assert status == 1  # the colours differ: exact's colour bounds fail
    status, err = _run(["golden", "diff", a, b, "--tolerance", "depth_max_abs=none"], capsys)
    assert status == 1 and "expected bounds" not in err, err  # dropped by name: not refused; the default's colour bounds fail


def test_golden_diff_ssim_min_alone_bounds_the_ssim_only(tmp_path, capsys):
    """``--ssim-min X`` alone failed on any differing pixel (max_abs 0 and fraction 0 came with it);
    it now bounds the SSIM alone, failing only when the SSIM is below X."""
    a, b = _two_pngs(tmp_path, capsys)
    from softraster import golden

    ssim = golden.compare(str(a), str(b)).metrics["ssim"]
    assert 0.5 < ssim < 0.999
    assert _run(["golden", "diff", a, b, "--ssim-min", "0.5"], capsys)[0] == 0
    status, out = main(["golden", "diff", str(a), str(b), "--ssim-min", "0.9999"]), capsys.readouterr().out
    assert status == 1 and "SSIM" in out and "pixels (" not in out.split("FAIL", 1)[1]
    assert _run(["golden", "diff", a, b, "--ssim-min", "0.5", "--max-abs", "0"], capsys)[0] == 1  # pixels bounded too


LONG = "x" * 100_000


@pytest.mark.parametrize("text", [
    f'shading = "{LONG}"\n[mesh]\nbuiltin = "cube"\n',
    f'{LONG} = 1\n[mesh]\nbuiltin = "cube"\n',
    f'[mesh]\nbuiltin = "{LONG}"\n',
    f'[mesh]\nbuiltin = "cube"\n{LONG} = 1\n',
    f'depth_format = "{LONG}"\n[mesh]\nbuiltin = "cube"\n',
    'background = [' + ", ".join(["0.5"] * 100_000) + ']\n[mesh]\nbuiltin = "cube"\n',
    f'[mesh]\nfile = "{LONG}.obj"\n',
    f'cull = "{LONG}"\n[mesh]\nbuiltin = "cube"\n',
    f'[mesh]\nbuiltin = "cube"\n[camera]\neye = "{LONG}"\n',
])
def test_a_scene_value_of_100000_characters_is_shown_by_its_start_and_length(tmp_path, capsys, text):
    """Every scene-file message echoed the value whole: a 100,000-character shading name made a
    100 KB line (a background of 100,000 numbers, 500 KB)."""
    scene = tmp_path / "long.toml"
    scene.write_text(text)
    status, err = _run(["render", scene, "-o", tmp_path / "out.png"], capsys)
    assert status == 2 and err.startswith("softraster render: error: ") and len(err) < 600, err[:600]
    assert "characters)" in err or "items (" in err, err
    assert not (tmp_path / "out.png").exists()


def test_shown_keeps_short_values_as_they_are_and_shortens_long_ones():
    from softraster.errors import SHOWN_CHARACTERS, SHOWN_ITEMS, shown

    assert shown("phong") == "phong" and shown((1, 2)) == (1, 2) and shown(np.float64(0.5)) == 0.5
    assert repr(shown("y" * (SHOWN_CHARACTERS + 1))) == f"{'y' * (SHOWN_CHARACTERS // 2)!r}... ({SHOWN_CHARACTERS + 1} characters)"
    assert repr(shown(list(range(SHOWN_ITEMS + 1)))) == f"a list of {SHOWN_ITEMS + 1} items (0, 1, 2, 3, ...)"
    error = sr.ParameterError("shading", "a shading's name", "z" * 5000)
    assert str(error) == f"shading: expected a shading's name, got {'z' * 40!r}... (5000 characters)"


@pytest.mark.parametrize("name, hint", [("nope.obj", None), ("spot.obj", None), ("suzane.obj", "suzanne.obj"),
                                        ("suzanne.ply", "suzanne.obj"), ("cubee", "cube")])
def test_did_you_mean_compares_mesh_names_without_their_extension(tmp_path, capsys, monkeypatch, name, hint):
    """'nope.obj' was 'close' to 'suzanne.obj' for the '.obj' they share."""
    monkeypatch.chdir(tmp_path)
    status, err = _run(["render", name, "-o", tmp_path / "o.png"], capsys)
    assert status == 2
    assert (f"did you mean '{hint}'?" in err) if hint else ("did you mean" not in err), err


def _nothing_covered_warning(mesh, camera) -> str:
    with pytest.warns(sr.SoftrasterWarning) as caught:
        sr.render(mesh, camera, size=(32, 32))
    return " ".join(str(w.message) for w in caught if "nothing covered" in str(w.message))


def test_a_mesh_lost_to_the_clip_planes_is_told_the_depths_to_take_it_in_not_to_frame_it():
    """Before: 'frame it with --fit', which keeps the planes and cannot help. The depths are the
    vertices' w (eye at 5, a unit sphere: 4 to 6), rounded outwards."""
    message = _nothing_covered_warning(sr.primitives.icosphere(2), sr.Camera(eye=(0, 0, 5), near=10.0, far=20.0))
    assert "view depths 4 to 6 from the eye: a near plane below 4 and a far plane beyond 6" in message, message
    assert "--fit" not in message
    message = _nothing_covered_warning(sr.primitives.icosphere(2), sr.Camera(eye=(0, 0, 5), near=0.5, far=3.3))
    assert "a near plane below 4 and a far plane beyond 6" in message, message


@pytest.mark.parametrize("scale, words", [(1e300, "overflow float32 once transformed"), (1e-300, "vanish in float32")])
def test_a_mesh_beyond_float32s_range_is_told_to_be_scaled_not_framed(scale, words):
    """A mesh of coordinates near 1e300 or 1e-300 cannot be framed (Scene.fitted leaves the camera):
    the hint says to scale it."""
    mesh = sr.Mesh(positions=np.array([[0, 0, 0], [scale, 0, 0], [0, scale, 0]], float), faces=np.array([[0, 1, 2]]))
    message = _nothing_covered_warning(mesh, sr.Camera())
    assert words in message and "--normalize" in message and "--fit" not in message, message


@pytest.mark.parametrize("extension", [".pbm", ".pgm", ".pfm"])
def test_an_output_named_as_a_bitmap_gray_or_float_netpbm_is_refused_before_rendering(tmp_path, capsys, extension):
    """Pillow takes these for PPM and wrote a colour P6 under a name that says 1-bit, gray or float."""
    status, err = _run(["render", "cube", "--size", "16x16", "-o", tmp_path / f"x{extension}"], capsys)
    assert status == 2 and f"'{extension}' names" in err and "use .ppm or .png" in err, err
    assert not list(tmp_path.iterdir())
    assert _run(["render", "cube", "--size", "16x16", "-o", tmp_path / "x.ppm"], capsys)[0] == 0
    assert (tmp_path / "x.ppm").read_bytes()[:2] == b"P6"


def test_a_saved_view_of_a_scene_named_with_control_characters_reads_back(tmp_path):
    """The viewer's scene file escaped only backslashes and quotes: a name with a newline, NUL,
    DEL or ESC (possible through a TOML escape) gave a file softraster could not read."""
    import tomllib

    from softraster.scene import load_scene
    from softraster.viewer.state import scene_toml

    name = 'a\nb\x00c\x7fd\x1be\t"q"\\ é ✓'
    scene = sr.Scene(mesh=sr.primitives.cube(), mesh_spec=sr.scene.MeshSpec(builtin="cube"), name=name)
    text = scene_toml(scene)
    assert tomllib.loads(text)["name"] == name
    path = tmp_path / "saved.toml"
    path.write_text(text, encoding="utf-8")
    assert load_scene(str(path)).name == name


@pytest.mark.gl
def test_compare_names_the_figure_panel_each_warning_comes_from(capsys):
    """`softraster compare scenes/` opened with two anonymous 'nothing covered' warnings (of the
    report's near and far sweeps, empty on purpose); they now name the panel, as figures does,
    without the framing advice."""
    with pytest.warns(sr.SoftrasterWarning) as caught:
        status = main(["compare", str(SCENES / "fig03_near.toml"), "--no-progress"])
    assert status == 0
    empty = [str(w.message) for w in caught if "nothing covered" in str(w.message)]
    assert empty and all(m.startswith("fig03_near, panel 'near = 3.8': mesh 'suzanne.obj': nothing covered") for m in empty), empty
    assert all("--fit" not in m for m in empty)



def _empty_framebuffer():
    return sr.Framebuffer(color=np.zeros((0, 0, 4), np.float32), depth=np.zeros((0, 0), np.float32),
                          triangle_id=np.zeros((0, 0), np.int64), bary=np.zeros((0, 0, 3), np.float32))


@pytest.mark.parametrize("call, name", [
    (lambda: sr.depth.limit_distance(0.01, 1.5, 20, "unorm16", samples=10 ** 12), "samples"),  # was MemoryError
    (lambda: sr.depth.limit_distance(0.01, 1.5, 20, "unorm16", samples=4.5), "samples"),  # was TypeError
    (lambda: sr.compare.compare_framebuffers(_empty_framebuffer(), _empty_framebuffer()), "reference"),  # ZeroDivision
    (lambda: sr.compare.float32_ulps(np.zeros(3), np.zeros(4)), "b"),  # was numpy's broadcast ValueError
    (lambda: sr.compare.float32_ulps("a", "b"), "a"),  # was float()'s ValueError
    (lambda: sr.golden.parameter_changes("x", "y"), "stored"),  # was TypeError
    (lambda: sr.compare.tolerance_failures("x"), "metrics"),  # blamed mode
    (lambda: sr.compare.resolve_tolerances("x", "shared"), "shading"),  # was accepted
    (lambda: sr.depth.eye_distance(float("nan"), 1.5, 20, "reversed"), "depth"),  # blamed reversed_depth
    (lambda: sr.zfight.predict([], sr.Camera(), (16, 16)), "objects"),  # blamed mesh
    (lambda: sr.zfight.predict([sr.primitives.cube()], sr.Camera(), (16, 16)), r"objects\[0\]"),  # blamed mesh[0]
])
def test_public_helpers_refuse_bad_arguments_naming_them(call, name):
    with pytest.raises(sr.ParameterError, match=rf"^{name}: expected"):
        call()


def test_parameter_changes_of_parameters_nested_past_the_recursion_limit_is_a_parameter_error():
    deep = current = {}
    for _ in range(5000):
        current["a"] = {}
        current = current["a"]
    with pytest.raises(sr.ParameterError, match=r"^stored: expected render parameters nested a few levels deep"):
        sr.golden.parameter_changes(deep, {})


def test_float32_ulps_of_values_beyond_float32_is_quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        ulps = sr.compare.float32_ulps(np.array([1e300]), np.array([np.finfo(np.float32).max]))
    assert ulps.tolist() == [1]  # inf is one step past the largest float32


@pytest.mark.parametrize("change, name", [("set_light(color='white')", "light.color"), ("set_size('32x32')", "size"),
                                          ("set_size({1: 2})", "size"), ("set_light(position='abc')", "light.position")])
def test_the_viewer_refuses_a_string_or_dict_for_a_vector_not_its_characters(change, name):
    """set_light(color="white") said got ('w', 'h', 'i', 't', 'e'); set_size({1: 2}) got (1,)."""
    from softraster.viewer.state import ViewerState

    state = ViewerState(sr.Scene(mesh=sr.primitives.cube(), mesh_spec=sr.scene.MeshSpec(builtin="cube")))
    assert eval(f"state.{change}") is False  # noqa: S307 - the test's own literal calls
    assert state.message.startswith(f"refused: {name}: expected a sequence of numbers (a list, tuple or array), got ")
    assert "('" not in state.message


@pytest.mark.parametrize("call, name", [
    (lambda: sr.render(sr.primitives.cube(), sr.Camera(), size=(8, 8), background=np.array([[0.1, 0.2], [0.3, 0.4]])),
     "background"),
    (lambda: sr.Material(ambient=np.ones((3, 1))), r"material\.ambient"),
    (lambda: sr.PointLight(color=[[1.0, 1.0, 1.0]]), r"light\.color"),
])
def test_nested_colours_are_refused_not_flattened(call, name):
    """The API flattened a (2, 2) background into RGBA and a (3, 1) ambient into RGB; a scene file's
    nested lists were already refused."""
    with pytest.raises(sr.ParameterError, match=rf"^{name}: expected"):
        call()


@pytest.mark.parametrize("argv", [["render", "cube", "--near", "1_0"], ["render", "cube", "--eye", "0", "0", "\u0665"],
                                  ["depth", "--far", "2_0"], ["render", "cube", "--background", "1_0", "0", "0"]])
def test_command_line_numbers_refuse_underscores_and_other_scripts_digits(tmp_path, capsys, argv):
    """float() reads '1_0' as 10 and Arabic-Indic digits as numbers; a mesh file's numbers refuse
    both, and now so does the command line."""
    with pytest.raises(SystemExit) as caught:
        main(argv + (["-o", str(tmp_path / "o.png")] if argv[0] == "render" else []))
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert "expected a number, got" in err or "expected 3 or 4 numbers" in err, err
    assert not (tmp_path / "o.png").exists()


def test_a_geometric_depth_table_from_near_zero_is_refused(capsys):
    status, err = _run(["depth", "--spacing", "geometric", "--projection", "orthographic", "--near", "0"], capsys)
    assert status == 2 and "--spacing geometric: expected a near distance > 0" in err, err


def test_a_closed_standard_output_still_runs_the_command(monkeypatch, tmp_path):
    """With standard output closed (``>&-``: sys.stdout is None) print() writes nothing and the
    command succeeds, as before standard output was guarded (then: AttributeError on None)."""
    monkeypatch.setattr(sys, "stdout", None)
    assert main(["render", "cube", "--size", "16x16", "-o", str(tmp_path / "r.png")]) == 0
    assert (tmp_path / "r.png").exists() and sys.stdout is None
    run = subprocess.run(f'"{sys.executable}" -m softraster depth >&-', shell=True, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr


def test_a_panel_squeezed_below_nothing_shows_nothing_and_does_not_stop_the_viewer():
    """A window narrower than the controls gives the image panels a negative width (imgui's
    available space minus spacing): fit_size shows nothing there instead of refusing it, which
    would stop the viewer every frame; NaN is still refused."""
    assert fit_size((640, 480), (-5.3, 300.0)) == (0.0, 0.0)
    assert fit_size((640, 480), (320.0, 300.0)) == (320.0, 240.0)
    with pytest.raises(sr.ParameterError, match="^panel size: expected finite numbers of pixels"):
        fit_size((640, 480), (float("nan"), 300.0))


def test_a_mesh_through_the_eyes_plane_is_not_told_a_negative_near_plane():
    plane = sr.primitives.plane()
    model = sr.model_matrix(translate=(0, 0, 4.8), rotate_deg=(90, 0, 0), scale=0.5)
    with pytest.warns(sr.SoftrasterWarning) as caught:
        sr.render(plane, sr.Camera(), size=(32, 32), model=model)
    message = " ".join(str(w.message) for w in caught if "nothing covered" in str(w.message))
    assert "reaches the eye's plane or goes behind it" in message and "below -" not in message, message


def test_an_ascii_ply_index_past_int64_is_out_of_range_not_an_overflow(tmp_path):
    path = tmp_path / "huge_index.ply"
    path.write_text(PLY_TRIANGLE.format(version="1.0", count=3, last="9" * 30))
    with pytest.raises(sr.MeshError, match=r"huge_index\.ply:13: face 1 of 1: vertex index 9{30} out of range "
                                           r"\(the file has 3 vertices, indices 0\.\.2\)"):
        sr.load_mesh(str(path))


def test_shown_caps_tables_and_sets_too():
    from softraster.errors import shown

    assert shown({"a": 1}) == {"a": 1}
    long = repr(shown({"r": "x" * 1000}))
    assert long.startswith("a dict of 1 items ({'r': 'xxx") and len(long) < 120
    assert len(repr(shown([{"a": "x" * 500}]))) < 120


def test_crossing_a_plane_from_an_infinite_distance_is_quiet():
    """inf * 0 in DIFFERENT_SIGNS is NaN: no crossing (as Mesa's float C computes it), and no
    RuntimeWarning from a caller outside sr.render."""
    from softraster.clipping import crosses_plane

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        assert crosses_plane(np.float32([np.inf, 1.0]), np.float32([0.0, -1.0])).tolist() == [False, True]


def test_a_save_folder_given_to_the_viewer_is_checked_before_the_window_opens(tmp_path, monkeypatch, capsys):
    """--save-dir under a file is refused up front (before: when the save button was pressed);
    the default folder is checked only when something is saved, so a file of its name in the
    working folder does not stop the viewer from opening."""
    from softraster.commands import view as view_command

    monkeypatch.chdir(tmp_path)
    (tmp_path / view_command.SAVE_DIR_DEFAULT).write_text("not a folder")
    status, err = _run(["view", "cube", "--save-dir", tmp_path / view_command.SAVE_DIR_DEFAULT / "x"], capsys)
    assert status == 2 and "is a file, not a folder (--save-dir)" in err, err


def test_the_mesh_path_expands_the_home_folder_and_names_a_folder_that_does_not_exist(tmp_path, monkeypatch, capsys):
    """SOFTRASTER_MESH_PATH=~/meshes was searched as a folder named '~'; an entry that does not exist
    was listed as searched without a word."""
    home = tmp_path / "home"
    (home / "meshes").mkdir(parents=True)
    (home / "meshes" / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", "~/meshes")
    assert sr.load_mesh("tri.obj").faces.shape == (1, 3)
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", f"{tmp_path / 'nowhere'}{os.pathsep}~/meshes")
    with pytest.raises(sr.MeshError, match=rf"SOFTRASTER_MESH_PATH names {tmp_path / 'nowhere'}, which does not exist"):
        sr.load_mesh("other.obj")


def test_a_scene_files_mesh_path_expands_the_home_folder(tmp_path, monkeypatch):
    """``mesh.file = "~/meshes/tri.obj"`` was searched as a folder named '~' beside the scene file,
    while SOFTRASTER_MESH_PATH expanded it; a mesh name starting with ~ is now a home folder in both
    (and in load_mesh)."""
    home = tmp_path / "home"
    (home / "meshes").mkdir(parents=True)
    (home / "meshes" / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    monkeypatch.setenv("HOME", str(home))
    scene = tmp_path / "s.toml"
    scene.write_text('[mesh]\nfile = "~/meshes/tri.obj"\n')
    assert sr.load_scene(str(scene)).mesh.faces.shape == (1, 3)
    assert sr.load_mesh("~/meshes/tri.obj").faces.shape == (1, 3)
    with pytest.raises(sr.MeshError, match=re.escape(f"{home / 'meshes' / 'none.obj'}: no such mesh file")):
        sr.load_mesh("~/meshes/none.obj")


def test_a_figures_output_name_collision_names_the_figure(tmp_path, capsys):
    """Figure a's panel file a_01_x.png and figure a_01_x's sheet are one file: the message said
    only the path twice; it now names the figure and how --panels names files."""
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (scenes / "a.toml").write_text('size = [16, 16]\n[mesh]\nbuiltin = "cube"\n[figure]\ntitle = "t"\n'
                                   'panels = [{ label = "x" }]\n')
    (scenes / "a_01_x.toml").write_text('size = [16, 16]\n[mesh]\nbuiltin = "cube"\n[figure]\ntitle = "u"\n'
                                        'panels = [{ label = "y" }]\n')
    status, err = _run(["figures", "--scenes", scenes, "--out", tmp_path / "out", "--panels", "--no-progress"], capsys)
    assert status == 2 and "figure a_01_x (" in err and "named twice as an output" in err and "--panels names" in err, err
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_output_piped_into_a_reader_that_stops_ends_quietly_with_status_141():
    """``softraster depth --json | head -c 100`` (13 MB of JSON): the closed pipe is no error message and no
    traceback at exit (status 141, as a shell's SIGPIPE)."""
    run = subprocess.run(f'"{sys.executable}" -m softraster depth --samples 20000 --json | head -c 100 > /dev/null; '
                         'echo "status=${PIPESTATUS[0]}" >&2', shell=True, executable="/bin/bash", capture_output=True,
                         text=True, timeout=300)
    assert run.stderr.strip() == "status=141", run.stderr


@pytest.mark.parametrize("command, argv, message", [
    ("render", ["--fov", "-10"], "softraster render: error: --fov: expected degrees in the open interval (0, 180), got -10.0"),
    ("explain", ["--pixel", "1,1", "--fov", "180"], "softraster explain: error: --fov: expected degrees in the open interval"),
    ("render", ["--eye", "1e300", "0", "0"], "softraster render: error: --eye: expected coordinates of magnitude at most 1e+18"),
    ("stages", ["--target", "1e300", "0", "0"], "softraster stages: error: --target: expected coordinates of magnitude"),
    ("render", ["--up", "0", "0", "0"], "softraster render: error: --up: expected a non-zero vector, got (0.0, 0.0, 0.0)"),
])
def test_a_camera_option_is_named_as_given(tmp_path, capsys, command, argv, message):
    """``--fov -10`` said "fov_y: expected ...", the camera's field; now the option is named, as
    --near and --far are."""
    out = ["-o", str(tmp_path / "x.png")] if command == "render" else (["--out", str(tmp_path / "st")]
                                                                          if command == "stages" else [])
    status, err = _run([command, "icosphere", *argv, "--size", "8x8", *out], capsys)
    assert status == 2 and message in err and "Traceback" not in err and err.count("\n") == 1, err
    assert not list(tmp_path.iterdir())


def test_a_renamed_parameter_error_keeps_its_value_or_its_absence():
    from softraster.errors import ParameterError

    given = ParameterError("fov_y", "degrees", None).renamed("--fov")
    assert str(given) == "--fov: expected degrees, got None" and given.parameter == "--fov" and given.got is None
    absent = ParameterError("fov_y", "degrees").renamed("--fov")
    assert str(absent) == "--fov: expected degrees" and absent.expected == "degrees"


@pytest.mark.parametrize("argv, message", [
    (["icosphere", "--near", "30"], "--near: expected a distance below far = 20 (the scene's camera; give --far too), got 30.0"),
    (["icosphere", "--far", "1"], "--far: expected a distance beyond near = 1.5 (the scene's camera; give --near too), got 1.0"),
    (["icosphere", "--near", "0"], "--near: expected a positive distance (near > 0), got 0.0"),  # said "near:"
    (["icosphere", "--near", "3", "--far", "2"], "--far: expected a distance greater than near = 3.0, got 2.0"),
    (["MESH", "--near", "3", "--far", "2"], "--far: expected a distance greater than near = 3.0, got 2.0"),
    (["MESH", "--near", "100"], "--near: expected a distance below far = {far:.6g} (the camera fitted to the mesh; give --far too)"),
    (["MESH", "--far", "1.6"], "--far: expected a distance beyond near = {near:.6g} (the camera fitted to the mesh; give --near"),
])
def test_a_near_or_far_given_alone_names_the_option_and_the_other_plane(tmp_path, capsys, argv, message):
    """``--near 100`` on a mesh file said "far: expected a distance greater than near = 100.0, got
    20.0": the check ran on the camera before the fit, and named the far plane the user never gave
    (which the fit replaces anyway), with the fitted near's 16 digits for --far. Now the option
    given is named, with the plane it meets and where that comes from; a fit sees the planes only
    after it (--near 2 with a fit is accepted: the fitted far is 4.9)."""
    mesh = tmp_path / "sphere.obj"
    sphere = sr.primitives.icosphere(2)
    mesh.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in (sphere.positions * 1.3).tolist())
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in sphere.faces.tolist()))
    argv = [str(mesh) if a == "MESH" else a for a in argv]
    fitted = sr.Scene(mesh=sr.load_mesh(str(mesh))).fitted().camera  # the planes a fit gives it (about 2.2 and 4.9)
    message = message.format(near=fitted.near, far=fitted.far)
    status, err = _run(["render", *argv, "--size", "8x8", "-o", tmp_path / "x.png"], capsys)
    assert status == 2 and message in err and "Traceback" not in err, err
    assert not (tmp_path / "x.png").exists()
    status, err = _run(["render", str(mesh), "--near", "2", "--size", "8x8", "-o", tmp_path / "y.png"], capsys)
    assert status == 0 and (tmp_path / "y.png").exists(), err
