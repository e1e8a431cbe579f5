"""Golden images (issue 6): generate, check, diff, assert_matches_golden, and their reliability.

Scenes are small built-in-mesh scenes written into tmp_path (48 x 40 unless a test needs more).
"""

from __future__ import annotations

import io
import json
import errno
import os
import pathlib
import pickle
import signal
import tempfile
import struct
import subprocess
import sys
import time
import warnings
import zipfile

import numpy as np
import pytest

import softraster as sr
from softraster import golden, golden_check
from softraster.cli import main
from softraster.compare import compare_framebuffers, one_code_apart, tolerance_failures
from softraster.image_io import png_bytes, read_png, to_unorm8
from softraster.scene import file_digest, load_scene
from softraster.testing import assert_matches_golden, failure_paths
from softraster.golden_check import parameter_changes
from softraster.golden_images import compare

SIZE = (48, 40)
REPO = pathlib.Path(__file__).resolve().parent.parent


def scene_text(size=SIZE, shading="phong", mesh='builtin = "icosphere"\nsubdivisions = 2', rotate_y=0.0, fov=45.0,
               name=None) -> str:
    lines = [f'name = "{name}"'] if name else []
    lines += [
        f"size = [{size[0]}, {size[1]}]",
        f'shading = "{shading}"',
        "[mesh]", mesh,
        "[model]", f"rotate_deg = [10.0, {rotate_y}, 0.0]",
        "[camera]", "eye = [0.0, 0.0, 3.5]", f"fov_y = {fov}",
    ]
    return "\n".join(lines) + "\n"


def write_scene(folder: pathlib.Path, stem: str, **options) -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{stem}.toml"
    path.write_text(scene_text(**options))
    return path


@pytest.fixture
def scenes(tmp_path):
    """Three small scenes: phong, gouraud on a torus, flat; in tmp_path/scenes."""
    folder = tmp_path / "scenes"
    write_scene(folder, "ball", rotate_y=20.0)
    write_scene(folder, "ring", shading="gouraud", mesh='builtin = "torus"\nmajor_segments = 16\nminor_segments = 8')
    write_scene(folder, "facets", shading="flat", rotate_y=35.0)
    return folder


def folder_bytes(folder: pathlib.Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def run_cli(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def scene_lines(out: str) -> dict[str, str]:
    return {line.split()[1]: line for line in out.splitlines() if line.startswith(("PASS", "FAIL"))}


# --- generate and check ------------------------------------------------------------------------


def test_generate_writes_png_npz_and_a_complete_manifest(scenes, tmp_path):
    out = tmp_path / "goldens"
    result = golden.generate([scenes], out)
    assert [e["name"] for e in result.entries] == ["ball", "facets", "ring"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["format"] == golden.MANIFEST_FORMAT
    assert manifest["format_version"] == golden.FORMAT_VERSION
    assert manifest["softraster_version"] == sr.__version__
    assert "created" not in json.dumps(manifest)  # no timestamp anywhere
    listed = {"manifest.json"}
    for entry in manifest["scenes"]:
        scene_path = scenes / f"{entry['name']}.toml"
        assert entry["scene_file"] == f"../scenes/{entry['name']}.toml"
        assert entry["scene_sha256"] == file_digest(scene_path)
        assert entry["parameters"] == json.loads(json.dumps(load_scene(scene_path).parameters()))
        assert entry["backend"] == "numpy" and entry["renderer"] == "softraster"
        assert entry["softraster_version"] == sr.__version__
        for kind in ("png", "npz"):
            output = entry["outputs"][kind]
            path = out / output["file"]
            assert file_digest(path) == output["sha256"] and path.stat().st_size == output["bytes"]
            assert output["file"] == f"{entry['name']}.{output['sha256'][:16]}.{kind}"
            listed.add(output["file"])
        arrays = golden.load_arrays(out / entry["outputs"]["npz"]["file"])
        assert sorted(arrays) == sorted(golden.ARRAY_NAMES)
        assert arrays["color"].dtype == np.float32 and arrays["color"].shape == (SIZE[1], SIZE[0], 4)
        assert arrays["depth"].dtype == np.float32 and arrays["triangle_id"].dtype == np.int64
        assert arrays["bary"].shape == (SIZE[1], SIZE[0], 3)
        fb = load_scene(scene_path).render()
        for name, array in fb.arrays().items():
            np.testing.assert_array_equal(arrays[name], array)
        np.testing.assert_array_equal(read_png(out / entry["outputs"]["png"]["file"]), to_unorm8(fb.color))
        assert entry["covered_pixels"] == int(fb.coverage.sum()) > 100
    assert set(os.listdir(out)) == listed
    assert golden.check(out).passed


def test_check_passes_and_prints_one_line_per_scene_and_a_summary(scenes, tmp_path, capsys):
    out = tmp_path / "goldens"
    code, stdout, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out)
    assert code == 0, stderr
    assert "golden [" in stderr  # the progress bar, on stderr
    assert "3 scene(s)" in stdout
    code, stdout, _ = run_cli(capsys, "golden", "check", out, "--no-progress")
    assert code == 0, stdout
    lines = scene_lines(stdout)
    assert sorted(lines) == ["ball", "facets", "ring"]
    assert all(line.startswith("PASS") for line in lines.values())
    assert "3 scene(s), all passed" in stdout.splitlines()[-1]
    code, stdout, _ = run_cli(capsys, "golden", "check", out, "--json", "--jobs", "2")
    report = json.loads(stdout)
    assert code == 0 and report["passed"] and report["summary"] == {"scenes": 3, "passed": 3, "failed": 0}
    assert all(s["metrics"]["color_max_abs"] == 0 and s["metrics"]["psnr"] == "inf" for s in report["scenes"])


def test_png_has_no_time_chunk_and_npz_entries_have_a_fixed_date(scenes, tmp_path):
    out = tmp_path / "goldens"
    entry = golden.generate([scenes / "ball.toml"], out).entries[0]
    data = (out / entry["outputs"]["png"]["file"]).read_bytes()
    chunks, offset = [], 8
    while offset < len(data):
        (length,) = struct.unpack(">I", data[offset:offset + 4])
        chunks.append(data[offset + 4:offset + 8])
        offset += 12 + length
    assert chunks[0] == b"IHDR" and chunks[-1] == b"IEND" and set(chunks) == {b"IHDR", b"IDAT", b"IEND"}
    with zipfile.ZipFile(out / entry["outputs"]["npz"]["file"]) as archive:
        infos = archive.infolist()
    assert [i.filename for i in infos] == [f"{n}.npy" for n in golden.ARRAY_NAMES]
    assert all(i.date_time == golden.ZIP_DATE_TIME for i in infos)
    arrays = {"a": np.arange(6, dtype=np.float32).reshape(2, 3), "b": np.array([-1, 2], np.int64)}
    first = golden.npz_bytes(arrays)
    assert golden.npz_bytes(arrays) == first
    with np.load(io.BytesIO(first)) as loaded:
        np.testing.assert_array_equal(loaded["a"], arrays["a"])
        np.testing.assert_array_equal(loaded["b"], arrays["b"])


def test_outputs_are_byte_identical_across_runs_and_jobs(scenes, tmp_path):
    runs = {}
    for label, jobs in (("first", 1), ("second", 1), ("parallel", 2), ("parallel3", 3)):
        out = tmp_path / f"goldens_{label}"
        golden.generate([scenes], out, jobs=jobs)
        runs[label] = folder_bytes(out)
    assert runs["first"] == runs["second"] == runs["parallel"] == runs["parallel3"]
    # regenerating in place writes nothing and changes nothing
    before = folder_bytes(tmp_path / "goldens_first")
    result = golden.generate([scenes], tmp_path / "goldens_first", jobs=2)
    assert result.written == [] and result.removed == []
    assert folder_bytes(tmp_path / "goldens_first") == before


# --- check failures ----------------------------------------------------------------------------


def test_changed_scene_parameter_fails_naming_the_scene_the_hash_and_the_metric(scenes, tmp_path, capsys):
    out = tmp_path / "goldens"
    golden.generate([scenes], out)
    write_scene(scenes, "ball", rotate_y=20.0, fov=50.0)
    code, stdout, _ = run_cli(capsys, "golden", "check", out, "--no-progress")
    assert code == 1
    lines = scene_lines(stdout)
    assert lines["ring"].startswith("PASS") and lines["facets"].startswith("PASS")
    failed = lines["ball"]
    assert failed.startswith("FAIL  ball")
    assert f"scene file changed: {scenes / 'ball.toml'}" in failed
    assert "camera.fov_y: 45.0 -> 50.0" in failed
    assert "coverage_mismatches = " in failed and "color_max_abs = " in failed
    assert "1 FAILED" in stdout.splitlines()[-1]
    report = golden.check(out)
    kinds = {f["kind"] for f in report.failed[0]["failures"]}
    assert kinds == {"scene_changed", "parameters_changed", "tolerance"}


def test_changed_mesh_file_fails_on_the_parameters_and_the_metric(tmp_path):
    """The scene file is unchanged; the mesh it names is not: the manifest's mesh hash and the
    re-render both catch it."""
    folder = tmp_path / "scenes"
    folder.mkdir()
    obj = folder / "quad.obj"
    obj.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3\nf 1 3 4\n")
    write_scene(folder, "quad", shading="depth", mesh='file = "quad.obj"')
    out = tmp_path / "goldens"
    golden.generate([folder], out)
    assert golden.check(out).passed
    obj.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -0.5 1 0\nf 1 2 3\nf 1 3 4\n")
    report = golden.check(out)
    failures = report.scenes[0]["failures"]
    assert {f["kind"] for f in failures} == {"parameters_changed", "tolerance"}
    assert any("mesh_sha256" in f["message"] for f in failures)
    assert any(f["message"].startswith("coverage_mismatches = ") for f in failures)


def test_changed_stored_file_fails_on_its_sha256_naming_the_file(scenes, tmp_path, capsys):
    out = tmp_path / "goldens"
    entries = {e["name"]: e for e in golden.generate([scenes], out).entries}
    png = out / entries["ball"]["outputs"]["png"]["file"]
    image = read_png(png).copy()
    image[5, 7, 0] ^= 0x10
    png.write_bytes(png_bytes(image))
    npz = out / entries["ring"]["outputs"]["npz"]["file"]
    arrays = golden.load_arrays(npz)
    arrays["color"][20, 24, 1] += 0.25
    npz.write_bytes(golden.npz_bytes(arrays))
    code, stdout, _ = run_cli(capsys, "golden", "check", out, "--no-progress")
    assert code == 1
    lines = scene_lines(stdout)
    assert lines["facets"].startswith("PASS")
    assert lines["ball"].startswith("FAIL") and f"stored output changed: {png}" in lines["ball"]
    assert lines["ring"].startswith("FAIL") and f"stored output changed: {npz}" in lines["ring"]


def test_a_golden_that_disagrees_with_the_renderer_fails_on_the_metric(scenes, tmp_path):
    """A stored render changed *and re-hashed* (as if a renderer change had been baked in): the
    hashes hold, the re-render comparison catches it."""
    out = tmp_path / "goldens"
    golden.generate([scenes], out)
    manifest = json.loads((out / "manifest.json").read_text())
    entry = next(e for e in manifest["scenes"] if e["name"] == "facets")
    arrays = golden.load_arrays(out / entry["outputs"]["npz"]["file"])
    covered = np.argwhere(arrays["triangle_id"] >= 0)[0]
    arrays["color"][tuple(covered)] += np.float32(1e-3)
    data = golden.npz_bytes(arrays)
    (out / entry["outputs"]["npz"]["file"]).write_bytes(data)
    entry["outputs"]["npz"]["sha256"] = golden.sha256_bytes(data)
    entry["outputs"]["npz"]["bytes"] = len(data)  # the record as a regeneration writes it
    (out / "manifest.json").write_text(json.dumps(manifest))
    report = golden.check(out)
    failed = report.failed
    assert [s["name"] for s in failed] == ["facets"]
    assert [f["kind"] for f in failed[0]["failures"]] == ["tolerance"]
    assert failed[0]["failures"][0]["message"].startswith("color_max_abs = ")
    assert golden.check(out, tolerances=golden.parse_tolerances("exact,color_max_abs=2e-3")).passed


def test_missing_scene_and_missing_output_fail(scenes, tmp_path, capsys):
    out = tmp_path / "goldens"
    entries = {e["name"]: e for e in golden.generate([scenes], out).entries}
    (scenes / "ring.toml").unlink()
    (out / entries["facets"]["outputs"]["npz"]["file"]).unlink()
    code, stdout, _ = run_cli(capsys, "golden", "check", out, "--no-progress")
    assert code == 1
    lines = scene_lines(stdout)
    assert f"scene file missing: {scenes / 'ring.toml'}" in lines["ring"]
    assert "stored output missing: " in lines["facets"] and entries["facets"]["outputs"]["npz"]["file"] in lines["facets"]
    assert lines["ball"].startswith("PASS")


# --- bad input ---------------------------------------------------------------------------------


def test_corrupt_manifests_are_errors(scenes, tmp_path, capsys):
    out = tmp_path / "goldens"
    golden.generate([scenes], out)
    manifest = out / "manifest.json"
    good = manifest.read_text()
    cases = {
        '{"format": "softraster-golden", "format_version": 1, "scenes": [': "corrupt manifest: not valid JSON",
        '{"hello": 1}': "not a softraster golden manifest",
        good.replace('"scene_sha256"', '"scene_hash"', 1): "corrupt manifest: scene ",
        good.replace('"file": "', '"file": "../', 1): "corrupt manifest: scene ",
        '{"format": "softraster-golden", "format_version": "1", "scenes": []}': "format_version must be an integer",
    }
    for text, message in cases.items():
        manifest.write_text(text)
        code, stdout, stderr = run_cli(capsys, "golden", "check", out)
        assert code == 2 and message in stderr and stdout == "", (text[:40], stderr)
    manifest.unlink()
    code, _, stderr = run_cli(capsys, "golden", "check", out)
    assert code == 2 and "no manifest.json: not a golden folder" in stderr
    code, _, stderr = run_cli(capsys, "golden", "check", tmp_path / "nowhere")
    assert code == 2 and "no such golden folder" in stderr


def test_a_manifest_of_an_incompatible_version_says_which_version_made_it(scenes, tmp_path, capsys):
    out = tmp_path / "goldens"
    golden.generate([scenes], out)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest.update(format_version=99, softraster_version="9.9.9")
    (out / "manifest.json").write_text(json.dumps(manifest))
    code, _, stderr = run_cli(capsys, "golden", "check", out)
    assert code == 2
    assert "made by softraster 9.9.9 with manifest format version 99" in stderr and "upgrade softraster" in stderr
    # generating into it refuses (it would throw away a newer softraster's goldens) unless forced
    code, _, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out, "--no-progress")
    assert code == 2 and "9.9.9" in stderr and "--force" in stderr
    code, _, _ = run_cli(capsys, "golden", "generate", scenes, "--out", out, "--no-progress", "--force")
    assert code == 0 and golden.check(out).passed


def test_unknown_and_bad_scenes_are_errors(scenes, tmp_path, capsys):
    out = tmp_path / "goldens"
    code, _, stderr = run_cli(capsys, "golden", "generate", tmp_path / "missing.toml", "--out", out)
    assert code == 2 and "missing.toml: no such scene file or folder" in stderr
    (tmp_path / "empty").mkdir()
    code, _, stderr = run_cli(capsys, "golden", "generate", tmp_path / "empty", "--out", out)
    assert code == 2 and "without scene files" in stderr
    (scenes / "broken.toml").write_text('size = [48, 40]\nshadng = "phong"\n[mesh]\nbuiltin = "cube"\n')
    code, _, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out)
    assert code == 2 and "broken.toml: unknown key 'shadng'" in stderr and "did you mean 'shading'" in stderr
    assert not out.exists()  # nothing rendered or written before every scene is known good
    (scenes / "broken.toml").unlink()
    other = tmp_path / "other"
    write_scene(other, "ball")
    code, _, stderr = run_cli(capsys, "golden", "generate", scenes, other, "--out", out)
    assert code == 2 and "two scenes are named 'ball'" in stderr


def test_output_folders_that_cannot_be_made_are_errors(scenes, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    code, _, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", blocker / "goldens")
    assert code == 2 and "cannot create the golden folder" in stderr
    code, _, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", blocker)
    assert code == 2 and "exists and is not a folder" in stderr
    assert blocker.read_text() == "not a folder"


def test_a_read_only_output_folder_is_an_error(scenes, tmp_path, capsys, monkeypatch):
    locked = tmp_path / "read_only"
    locked.mkdir()
    locked.chmod(0o555)
    if os.access(locked, os.W_OK):
        # running as root, where a mode of 0o555 does not stop writes: make the folder refuse
        # files the way the kernel would for anyone else
        real_mkstemp = tempfile.mkstemp

        def refusing_mkstemp(*args, dir=None, **kwargs):
            if dir is not None and os.path.samefile(dir, locked):
                raise PermissionError(errno.EACCES, "Permission denied")
            return real_mkstemp(*args, dir=dir, **kwargs)

        monkeypatch.setattr(tempfile, "mkstemp", refusing_mkstemp)
    try:
        code, _, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", locked)
        assert code == 2 and "not writable" in stderr and "Permission denied" in stderr
        assert os.listdir(locked) == []
    finally:
        locked.chmod(0o755)


def test_a_second_generate_on_a_busy_folder_is_refused(scenes, tmp_path):
    out = tmp_path / "goldens"
    golden.generate([scenes], out)
    with golden.folder_lock(str(out), exclusive=True):
        with pytest.raises(sr.GoldenError, match="in use by another"):
            golden.generate([scenes], out)
        with pytest.raises(sr.GoldenError, match="in use by another"):
            golden.check(out)
    assert golden.check(out).passed


def test_parameter_errors_cross_process_boundaries():
    """A ParameterError has three arguments: it must survive pickling (a worker's error is
    pickled back to the parent), with its fields and its message."""
    error = sr.ParameterError("light", "at most 8 lights on the GL backend", 9)
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is sr.ParameterError and str(back) == str(error)
    assert (back.parameter, back.expected, back.got) == ("light", "at most 8 lights on the GL backend", 9)
    from softraster.conventions import validate_size

    with pytest.raises(sr.ParameterError, match="size: expected width and height") as raised:
        golden.run_tasks(validate_size, [(8, 8), (0, 0), (4, 4)], jobs=2)
    assert raised.value.got == (0, 0)


def test_a_worker_that_dies_is_a_golden_error_not_a_traceback():
    with pytest.raises(sr.GoldenError, match="a worker process died abruptly"):
        golden.run_tasks(os._exit, [3, 3], jobs=2)


@pytest.mark.gl
def test_a_scene_that_fails_to_render_in_a_worker_is_a_one_line_error(scenes, tmp_path, capsys):
    """Nine lights pass the scene loader but not the GL backend (at most 8): with --jobs 2 the
    worker's ParameterError reaches the command as the one-line error of exit status 2."""
    lights = "".join(f"[[light]]\nposition = [{k}.0, 5.0, 4.5]\n" for k in range(9))
    (scenes / "lights.toml").write_text(scene_text() + lights)
    out = tmp_path / "goldens"
    code, stdout, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out, "--backend", "gl",
                                   "--jobs", "2", "--no-progress")
    assert code == 2 and stdout == ""
    assert stderr.strip() == "softraster golden generate: error: light: expected at most 8 lights on the GL backend, got 9"
    assert not (out / "manifest.json").exists()


def test_check_of_a_nan_colour_reports_nan(scenes, tmp_path, capsys):
    """A stored golden with a NaN colour (re-hashed, as if a renderer had written it): the colour
    metric is NaN, which fails the tolerance and is printed, not a traceback."""
    out = tmp_path / "goldens"
    golden.generate([scenes], out)
    manifest = json.loads((out / "manifest.json").read_text())
    entry = next(e for e in manifest["scenes"] if e["name"] == "ball")
    arrays = golden.load_arrays(out / entry["outputs"]["npz"]["file"])
    arrays["color"][tuple(np.argwhere(arrays["triangle_id"] >= 0)[0])] = np.nan
    data = golden.npz_bytes(arrays)
    (out / entry["outputs"]["npz"]["file"]).write_bytes(data)
    entry["outputs"]["npz"]["sha256"] = golden.sha256_bytes(data)
    (out / "manifest.json").write_text(json.dumps(manifest))
    code, stdout, stderr = run_cli(capsys, "golden", "check", out, "--no-progress")
    assert code == 1 and "Traceback" not in stderr
    line = scene_lines(stdout)["ball"]
    assert line.startswith("FAIL") and "colour nan" in line and "color_max_abs = nan > 0.0" in line
    assert scene_lines(stdout)["ring"].startswith("PASS")
    code, stdout, _ = run_cli(capsys, "golden", "check", out, "--json")
    report = json.loads(stdout)
    ball = next(s for s in report["scenes"] if s["name"] == "ball")
    assert code == 1 and ball["metrics"]["color_max_abs"] == "nan" and ball["metrics"]["depth_max_abs"] == 0


def test_check_with_gl_but_no_opengl_is_status_2(scenes, tmp_path, capsys, monkeypatch):
    """As softraster compare: no OpenGL is bad input (exit 2 with the hint), not a failure per scene."""
    import softraster.gl as gl_package

    out = tmp_path / "goldens"
    golden.generate([scenes], out)

    def unavailable():
        raise sr.GLUnavailableError("no EGL here; install libegl1 libegl-mesa0 libgl1-mesa-dri")

    monkeypatch.setattr(gl_package, "gl_context", unavailable)
    code, stdout, stderr = run_cli(capsys, "golden", "check", out, "--backend", "gl", "--no-progress")
    assert code == 2 and stdout == "" and "libegl-mesa0" in stderr
    assert golden.check(out).passed  # the numpy goldens with their own backend need no GL


FIGURE = """size = [40, 32]
shading = "phong"
[mesh]
builtin = "icosphere"
subdivisions = 1
[camera]
eye = [0.0, 0.0, 3.5]
[figure]
title = "two shadings"
panels = [{ label = "Phong" }, { label = "flat", shading = "flat" }]
"""


def test_a_figure_file_gives_one_golden_per_panel(scenes, tmp_path):
    """As softraster compare does (scene_file_scenes): a figure file's panels are the goldens,
    named <figure>#<k>, each the render of that panel's scene; check finds each panel again."""
    (scenes / "pair.toml").write_text(FIGURE)
    out = tmp_path / "goldens"
    entries = {e["name"]: e for e in golden.generate([scenes], out).entries}
    assert sorted(entries) == ["ball", "facets", "pair#1", "pair#2", "ring"]
    assert entries["pair#1"]["label"] == "Phong" and entries["pair#2"]["label"] == "flat" and "label" not in entries["ball"]
    assert entries["pair#2"]["outputs"]["png"]["file"].startswith("pair_2.")
    assert entries["pair#2"]["parameters"]["shading"] == "flat"
    base = load_scene(scenes / "pair.toml")
    for name, shading in (("pair#1", "phong"), ("pair#2", "flat")):
        stored = golden.load_arrays(golden.golden_file(out, name))
        direct = sr.render(base.mesh, base.camera, (40, 32), shading, light=list(base.lights), material=base.material)
        np.testing.assert_array_equal(stored["color"], direct.color)
        np.testing.assert_array_equal(stored["triangle_id"], direct.triangle_id)
    assert golden.check(out).passed
    # a panel that is gone fails its entry, naming the panel
    (scenes / "pair.toml").write_text(FIGURE.replace(', { label = "flat", shading = "flat" }', ""))
    report = golden.check(out)
    failed = {s["name"]: s for s in report.failed}
    assert sorted(failed) == ["pair#1", "pair#2"]  # the file changed: both; the second is gone too
    assert [f["kind"] for f in failed["pair#1"]["failures"]] == ["scene_changed"]
    assert any(f["kind"] == "scene_error" and "without the panel 'pair#2'" in f["message"]
               for f in failed["pair#2"]["failures"])


def test_check_loads_each_scene_file_once(scenes, tmp_path, monkeypatch):
    """A figure's panels share their scene file: check loads it once for all its entries, in the
    parent (a worker gets the Scene in its task), with --jobs too."""
    (scenes / "pair.toml").write_text(FIGURE)
    out = tmp_path / "goldens"
    golden.generate([scenes], out)
    loads = []
    real = golden_check.scene_file_scenes

    def counting(path):
        loads.append(os.path.basename(path))
        return real(path)

    monkeypatch.setattr(golden_check, "scene_file_scenes", counting)  # where check reads the scene files
    for jobs in (1, 2):
        loads.clear()
        report = golden.check(out, jobs=jobs)
        assert report.passed and len(report.scenes) == 5
        assert sorted(loads) == ["ball.toml", "facets.toml", "pair.toml", "ring.toml"]


def test_written_files_have_the_permissions_of_plain_files(scenes, tmp_path):
    """atomic_write's temporary file is 0600 (mkstemp); what it leaves is 0666 less the umask."""
    from softraster.image_io import save_png

    old = os.umask(0o022)
    try:
        out = tmp_path / "goldens"
        golden.generate([scenes / "ball.toml"], out)
        modes = {p.name: p.stat().st_mode & 0o777 for p in out.iterdir()}
        assert set(modes.values()) == {0o644}, modes
        os.umask(0o077)
        save_png(np.zeros((2, 2, 4), np.float32), tmp_path / "private.png")
        assert (tmp_path / "private.png").stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(old)


@pytest.mark.parametrize("failing", ["fsync", "replace"])
def test_atomic_write_errors_name_the_file(tmp_path, monkeypatch, failing):
    from softraster.image_io import atomic_write, save_png

    target = tmp_path / "image.png"
    target.write_bytes(b"old")
    real = getattr(os, failing)

    def broken(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, failing, broken)
    with pytest.raises(sr.OutputError, match=rf"{target}: cannot be written \(No space left on device\)"):
        save_png(np.zeros((2, 2, 4), np.float32), target)
    monkeypatch.setattr(os, failing, real)
    assert target.read_bytes() == b"old" and os.listdir(tmp_path) == ["image.png"]  # nothing left behind
    with pytest.raises(sr.GoldenError):  # not an OSError: raised as it is
        with atomic_write(target) as stream:
            stream.write(b"new")
            raise sr.GoldenError("stop")
    assert target.read_bytes() == b"old" and os.listdir(tmp_path) == ["image.png"]


# --- regeneration: merge, cleanup, interruption -------------------------------------------------


def test_regeneration_replaces_the_set_and_removes_unreferenced_files(scenes, tmp_path):
    out = tmp_path / "goldens"
    first = golden.generate([scenes], out)
    (out / "README.txt").write_text("user file")
    (out / "photo.0123456789abcdef.png").write_bytes(b"looks like ours, is not")
    write_scene(scenes, "ball", rotate_y=25.0)
    second = golden.generate([scenes / "ball.toml"], out)
    old_ball = next(e for e in first.entries if e["name"] == "ball")
    assert sorted(second.removed) == sorted(
        [old_ball["outputs"][k]["file"] for k in ("png", "npz")]
        + [e["outputs"][k]["file"] for e in first.entries if e["name"] != "ball" for k in ("png", "npz")])
    assert [e["name"] for e in second.entries] == ["ball"]
    assert (out / "README.txt").exists() and (out / "photo.0123456789abcdef.png").exists()
    # --merge keeps the goldens of the scenes not given
    golden.generate([scenes], out)
    write_scene(scenes, "ring", shading="phong", mesh='builtin = "torus"\nmajor_segments = 16\nminor_segments = 8')
    merged = golden.generate([scenes / "ring.toml"], out, merge=True)
    assert [e["name"] for e in merged.entries] == ["ball", "facets", "ring"]
    assert len(merged.removed) == 2 and golden.check(out).passed


def _interrupt_generation(tmp_path, signal_number, jobs):
    """A golden set of three scenes, then a long regeneration of 48 other scenes into the same folder,
    interrupted once its first new output file exists. With jobs > 1 the signal goes to the whole
    process group, as a Ctrl-C in a terminal does."""
    out = tmp_path / "goldens"
    scenes = tmp_path / "scenes"
    for stem, rotate in (("ball", 20.0), ("tilt", 40.0), ("spin", 60.0)):
        write_scene(scenes, stem, rotate_y=rotate)
    golden.generate([scenes], out)
    before = folder_bytes(out)
    many = tmp_path / "many"
    for index in range(48):
        write_scene(many, f"big{index:02d}", size=(256, 192), rotate_y=float(index),
                    mesh='builtin = "icosphere"\nsubdivisions = 4')
    environment = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    process = subprocess.Popen([sys.executable, "-m", "softraster", "golden", "generate", str(many), "--out", str(out),
                                "--no-progress", "--jobs", str(jobs)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               env=environment, start_new_session=True)
    try:
        deadline = time.monotonic() + 60

        def new_outputs():
            return {name for name in os.listdir(out) if golden.OUTPUT_PATTERN.match(name)} - set(before)

        while not new_outputs():
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "the generation never wrote an output"
            time.sleep(0.002)
        new = new_outputs()
        assert process.poll() is None, "the run finished before it could be interrupted: make it longer"
        if jobs > 1:
            os.killpg(process.pid, signal_number)
        else:
            process.send_signal(signal_number)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return out, scenes, before, new, process.returncode, stderr.decode()


@pytest.mark.parametrize("signal_number, jobs", [(signal.SIGINT, 1), (signal.SIGKILL, 1), (signal.SIGINT, 3),
                                                 (signal.SIGTERM, 1), (signal.SIGHUP, 3), (signal.SIGTERM, 3)],
                         ids=["sigint", "sigkill", "ctrl-c-jobs3", "sigterm", "sighup-jobs3", "sigterm-jobs3"])
def test_an_interrupted_regeneration_leaves_the_previous_goldens_intact(tmp_path, signal_number, jobs):
    out, scenes, before, new, returncode, stderr = _interrupt_generation(tmp_path, signal_number, jobs)
    assert new  # it had started writing
    if signal_number == signal.SIGINT:
        assert returncode == 130 and "interrupted" in stderr and "Traceback" not in stderr, stderr
    elif signal_number in (signal.SIGTERM, signal.SIGHUP):  # timeout, kill, a closed terminal: as Ctrl-C
        name = signal.Signals(signal_number).name
        assert returncode == 128 + signal_number and f"stopped by {name}" in stderr, (returncode, stderr)
        assert "Traceback" not in stderr, stderr
    else:
        assert returncode == -signal.SIGKILL
    after = folder_bytes(out)
    assert after["manifest.json"] == before["manifest.json"]
    assert all(after[name] == data for name, data in before.items())  # every old file, byte for byte
    report = golden.check(out)
    assert report.passed, [s["failures"] for s in report.scenes]
    # atomic_write removes its temporary file on Ctrl-C (SIGKILL leaves it; so can a Ctrl-C in the
    # instant between its creation and the guard): whatever is left is recognised as ours
    left = [name for name in os.listdir(out) if name.startswith(".tmp-")]
    assert all(golden.TEMP_PATTERN.match(name) for name in left), left
    # the next complete run removes what the interrupted one left behind
    golden.generate([scenes], out)
    assert folder_bytes(out) == before


def _pool_left_behind() -> list:
    """The worker processes and the pool management threads of concurrent.futures still there."""
    import multiprocessing
    import threading

    return multiprocessing.active_children() + [t for t in threading.enumerate()
                                                if type(t).__name__ == "_ExecutorManagerThread" and t.is_alive()]


def test_ctrl_c_on_a_pool_stops_its_workers_before_it_goes_on():
    def finish(index, result):
        signal.raise_signal(signal.SIGINT)  # Ctrl-C while the caller stores the first result

    with pytest.raises(KeyboardInterrupt):
        golden.run_tasks(abs, list(range(-400, 0)), jobs=2, finish=finish)
    assert not _pool_left_behind()  # ended (killed if need be), not left to finish their tasks


def test_ctrl_c_inside_concurrent_futures_is_raised_only_once_it_has_returned(monkeypatch):
    """A KeyboardInterrupt raised inside concurrent.futures.wait can leave a future's lock held
    (its lock taking is not atomic with respect to signals); the pool's management thread then
    waits for that lock for ever, and Python joins that thread at exit: the process never ends."""
    from softraster import golden_tasks

    returned = []

    def wait(*args, **kwargs):
        signal.raise_signal(signal.SIGINT)
        result = real_wait(*args, **kwargs)
        returned.append(True)  # the Ctrl-C above did not interrupt it
        return result

    real_wait = golden_tasks.wait
    monkeypatch.setattr(golden_tasks, "wait", wait)
    with pytest.raises(KeyboardInterrupt):
        golden.run_tasks(abs, list(range(-400, 0)), jobs=2)
    assert returned == [True]
    assert not _pool_left_behind()


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="no signal masks here")
def test_the_pool_processes_start_with_ctrl_c_blocked_and_ignored():
    """Ctrl-C reaches the whole process group: a worker (or the forkserver) that it reached while
    starting, before it ignores SIGINT, died with a traceback and broke the pool."""
    import functools

    from softraster import golden_tasks

    started = golden.run_tasks(golden_tasks.started_blocked, [0, 1], jobs=2)
    masks = golden.run_tasks(functools.partial(signal.pthread_sigmask, signal.SIG_BLOCK), [[], []], jobs=2)
    handlers = golden.run_tasks(signal.getsignal, [signal.SIGINT] * 2, jobs=2)
    assert started == [True, True], started  # blocked from the fork to the initializer
    assert all(signal.SIGINT not in mask for mask in masks), masks  # then ignored and unblocked: what a task
    assert handlers == [signal.SIG_IGN] * 2  # starts inherits a plain mask
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])  # not left blocked here
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # nor the handler replaced



# --- diff --------------------------------------------------------------------------------------


def test_diff_of_arrays_and_images_with_a_heat_map(scenes, tmp_path, capsys):
    out = tmp_path / "goldens"
    entries = {e["name"]: e for e in golden.generate([scenes], out).entries}
    ball_npz = out / entries["ball"]["outputs"]["npz"]["file"]
    ball_png = out / entries["ball"]["outputs"]["png"]["file"]
    facets_npz = out / entries["facets"]["outputs"]["npz"]["file"]
    code, stdout, _ = run_cli(capsys, "golden", "diff", ball_npz, ball_npz)
    assert code == 0 and "arrays (float)" in stdout and "coverage mismatches 0/" in stdout
    heat = tmp_path / "heat.png"
    code, stdout, _ = run_cli(capsys, "golden", "diff", ball_npz, facets_npz, "--out", heat, "--json")
    report = json.loads(stdout)
    assert code == 0 and report["kind"] == "arrays" and report["metrics"]["triangle_id_mismatches"] > 0
    assert report["heat_map"] == str(heat) and report["heat_map_scale"] > 0
    image = read_png(heat)
    assert image.shape == (SIZE[1], SIZE[0], 3) and image.max() == 255
    mismatch = golden.load_arrays(ball_npz)["triangle_id"] >= 0
    mismatch ^= golden.load_arrays(facets_npz)["triangle_id"] >= 0
    assert (image[mismatch] == golden.COVERAGE_MISMATCH_COLOR).all()
    # a PNG against an npz: 8-bit comparison of the colours
    code, stdout, _ = run_cli(capsys, "golden", "diff", ball_png, ball_npz, "--max-abs", "0")
    assert code == 0 and "image (8-bit levels)" in stdout
    code, stdout, _ = run_cli(capsys, "golden", "diff", ball_png, facets_npz, "--max-abs", str(1 / 255),
                              "--max-differing-fraction", "0.001")
    assert code == 1 and "FAIL" in stdout and "differ by more than max_abs=0.00392157" in stdout
    code, stdout, _ = run_cli(capsys, "golden", "diff", ball_npz, facets_npz, "--tolerance", "full")
    assert code == 1 and "coverage_mismatch_fraction" in stdout
    small = tmp_path / "small.png"
    small.write_bytes(png_bytes(np.zeros((8, 8, 4), np.float32)))
    code, _, stderr = run_cli(capsys, "golden", "diff", ball_png, small)
    assert code == 2 and "is 8x8 but" in stderr
    code, _, stderr = run_cli(capsys, "golden", "diff", ball_png, tmp_path / "none.png")
    assert code == 2 and "none.png: no such file" in stderr


def test_heat_map_colours():
    difference = np.array([[0.0, 0.5, 1.0, np.inf]])
    image, scale = golden.heat_map(difference, coverage_mismatch=np.array([[False, False, False, False]]))
    assert scale == 1.0  # the largest finite difference
    assert image[0, 0].tolist() == [0, 0, 0] and image[0, 2].tolist() == [255, 255, 255]
    assert image[0, 3].tolist() == [255, 255, 255]  # NaN colour: infinite difference, white
    assert image[0, 1].tolist() == [255, 128, 0]  # half way: t = 0.5 -> (1, 0.5, 0)
    half, scale = golden.heat_map(difference, scale=2.0)
    assert scale == 2.0 and half[0, 2].tolist() == [255, 128, 0]
    marked, scale = golden.heat_map(np.zeros((2, 2)), coverage_mismatch=np.eye(2, dtype=bool))
    assert scale == 0.0
    assert marked[0, 0].tolist() == list(golden.COVERAGE_MISMATCH_COLOR) and marked[0, 1].tolist() == [0, 0, 0]


def test_parse_tolerances():
    assert golden.parse_tolerances(None) == golden.TOLERANCE_PROFILES["exact"]
    full = golden.parse_tolerances(["full"])
    assert full == golden.TOLERANCE_PROFILES["full"]
    assert "unorm8_identical_fraction_excluding_ties_min" in full and "unorm8_identical_fraction_min" not in full
    tolerances = golden.parse_tolerances(["exact", "color_max_abs=1e-4,ssim_min=0.99", "bary_max_abs=none"])
    assert tolerances["color_max_abs"] == 1e-4 and tolerances["ssim_min"] == 0.99 and "bary_max_abs" not in tolerances
    assert golden.parse_tolerances(["coverage_mismatches=3"]) == {**golden.TOLERANCE_PROFILES["exact"],
                                                                  "coverage_mismatches": 3}
    with pytest.raises(sr.ParameterError, match="did you mean 'color_max_abs'"):
        golden.parse_tolerances(["colour_max_abs=1"])
    with pytest.raises(sr.ParameterError, match="profile"):
        golden.parse_tolerances(["loose"])


# --- bounds and scales: one rule wherever they are parsed (trial F3) -----------------------------


@pytest.mark.parametrize("option, value, words", [
    ("--ssim-min", "nan", "an SSIM in [-1, 1]"),
    ("--ssim-min", "1.5", "an SSIM in [-1, 1]"),
    ("--max-differing-fraction", "2", "a fraction in [0, 1]"),
    ("--max-differing-fraction", "-0.1", "a fraction in [0, 1]"),
    ("--max-differing-fraction", "nan", "a fraction in [0, 1]"),
    ("--max-abs", "inf", "a finite number >= 0"),
    ("--max-abs", "-1", "a finite number >= 0"),
    ("--scale", "nan", "a finite number > 0"),
    ("--scale", "-1", "a finite number > 0"),
    ("--scale", "0", "a finite number > 0"),
    ("--scale", "inf", "a finite number > 0"),
    ("--tolerance", "ssim_min=nan", "tolerance ssim_min: expected an SSIM in [-1, 1]"),
    ("--tolerance", "coverage_mismatch_fraction=2", "tolerance coverage_mismatch_fraction: expected a fraction"),
    ("--tolerance", "unorm8_identical_fraction_min=1.5", "expected a fraction in [0, 1]"),
    ("--tolerance", "color_max_abs=-1", "tolerance color_max_abs: expected a finite number >= 0"),
    ("--tolerance", "depth_max_abs=inf", "tolerance depth_max_abs: expected a finite number >= 0"),
    ("--tolerance", "psnr_min=inf", "tolerance psnr_min: expected a finite number of dB"),
])
def test_golden_diff_refuses_bad_bounds_and_scales(option, value, words, ball, tmp_path, capsys):
    """Trial F3: --ssim-min nan failed every image ("SSIM 1.0 < nan"), --max-differing-fraction 2
    and --scale nan / -1 / 0 / inf were taken and drew meaningless heat maps. Now one line naming
    the option, before anything is read or written."""
    _, npz, png = ball
    heat = tmp_path / "heat.png"
    code, stdout, stderr = run_cli(capsys, "golden", "diff", npz, png, f"{option}={value}", "--out", heat)
    assert code == 2 and stdout == "" and stderr.count("\n") == 1, stderr
    name = option if option != "--tolerance" else ""
    assert stderr.startswith(f"softraster golden diff: error: {name}") and words in stderr
    assert not heat.exists()


def test_one_rule_for_bounds_in_check_compare_and_the_api(ball, tmp_path, capsys):
    _, npz, png = ball
    folder = os.path.dirname(npz)
    for command in (["golden", "check", folder], ["compare", "cube", "--no-progress"]):
        code, stdout, stderr = run_cli(capsys, *command, "--tolerance", "ssim_min=nan")
        assert code == 2 and "tolerance ssim_min: expected an SSIM in [-1, 1], got 'nan'" in stderr, stderr
    for bad in ({"ssim_min": float("nan")}, {"coverage_mismatch_fraction": 2}, {"color_max_abs": -1.0},
                {"colour_max_abs": 0}):
        with pytest.raises(sr.ParameterError, match="tolerance"):
            golden.check(folder, tolerances=bad)
        with pytest.raises(sr.ParameterError, match="tolerance"):
            tolerance_failures({}, tolerances=bad)
    comparison = golden.compare(npz, png)
    for kwargs, parameter in (({"max_differing_fraction": 2.0}, "max_differing_fraction"),
                              ({"max_abs": float("inf")}, "max_abs"), ({"ssim_min": float("nan")}, "ssim_min")):
        with pytest.raises(sr.ParameterError) as error:
            golden.image_failures(comparison, **kwargs)
        assert error.value.parameter == parameter
        with pytest.raises(sr.ParameterError):
            assert_matches_golden(golden.load_arrays(npz)["color"], png, save_on_failure=False, **kwargs)
    for scale in (float("nan"), -1.0, float("inf")):
        with pytest.raises(sr.ParameterError, match="scale"):
            golden.heat_map(np.zeros((2, 2)), scale=scale)
    for scale in (float("nan"), -1.0, 0.0, float("inf")):
        with pytest.raises(sr.ParameterError, match="scale"):
            golden.save_heat_map(comparison, tmp_path / "h.png", scale)
    assert not (tmp_path / "h.png").exists()
    # bounds inside the rule still work, at their edges too
    assert golden.image_failures(comparison, 1.0, 1.0, -1.0) == []
    assert golden.parse_tolerances(["ssim_min=-1", "coverage_mismatch_fraction=1", "psnr_min=-5"])["ssim_min"] == -1


# --- metrics that were not measured (trial F4) ---------------------------------------------------


def test_check_says_not_measured_when_no_pixel_shows_the_same_face(tmp_path, capsys):
    """Trial F4: after subdivisions 2 -> 3 no pixel shows the same face, and golden check printed
    "depth 0 (0 ulp), colour 0, bary 0" although nothing was compared. Now n/a with the reason in
    the text, null in the JSON (the keys stay)."""
    folder = tmp_path / "scenes"
    path = write_scene(folder, "ico", shading="flat")
    out = tmp_path / "goldens"
    golden.generate([path], out)
    code, stdout, _ = run_cli(capsys, "golden", "check", out, "--json", "--no-progress")
    unchanged = json.loads(stdout)["scenes"][0]["metrics"]
    assert code == 0 and unchanged["depth_max_abs"] == 0.0 and unchanged["not_measured"] == {}
    path.write_text(path.read_text().replace("subdivisions = 2", "subdivisions = 3"))
    code, stdout, _ = run_cli(capsys, "golden", "check", out, "--no-progress")
    line = scene_lines(stdout)["ico"]
    assert code == 1 and "depth, colour, bary: n/a: no pixel shows the same face in both" in line, line
    assert "depth 0 (0 ulp)" not in line and "colour 0 (p99" not in line and "max level n/a" in line
    code, stdout, _ = run_cli(capsys, "golden", "check", out, "--json", "--no-progress")
    metrics = json.loads(stdout)["scenes"][0]["metrics"]
    assert set(metrics) == set(unchanged)  # stable keys: null, not missing
    for key in ("depth_max_abs", "depth_max_ulps", "color_max_abs", "color_percentiles", "bary_max_abs",
                "unorm8_max_level_diff"):
        assert metrics[key] is None and metrics["not_measured"][key] == "no pixel shows the same face in both"
    assert metrics["same_triangle"] == 0 and metrics["triangle_id_mismatches"] > 0
    assert isinstance(metrics["depth_max_abs_covered_both"], float)  # covered by both: measured
    with pytest.raises(sr.ComparisonError, match=r"depth max \|difference\| n/a \(no pixel shows the same face"):
        assert_matches_golden(load_scene(path).render(), golden.golden_file(out, "ico", "npz"), save_on_failure=False)


def test_diff_of_images_reports_depth_and_coverage_as_not_measured(ball, tmp_path, capsys):
    """Trial F4: golden diff A.png B.png --json reported depth_max_abs 0, bary_max_abs 0,
    coverage_mismatches 0 and covered_* for PNGs, which have none of them."""
    fb, npz, png = ball
    other = tmp_path / "other.png"
    other.write_bytes(png_bytes(np.clip(fb.color + 0.1, 0, 1)))
    code, stdout, _ = run_cli(capsys, "golden", "diff", png, other, "--json")
    images = json.loads(stdout)["metrics"]
    code, stdout, _ = run_cli(capsys, "golden", "diff", npz, npz, "--json")
    arrays = json.loads(stdout)["metrics"]
    assert set(images) == set(arrays) and arrays["not_measured"] == {}
    for key in ("depth_max_abs", "depth_max_ulps", "bary_max_abs", "coverage_mismatches", "covered_reference",
                "covered_both", "same_triangle", "triangle_id_mismatches"):
        assert images[key] is None and "images have no" in images["not_measured"][key], key
    assert images["color_max_abs"] > 0.09 and images["unorm8_identical_fraction"] < 1.0
    # bounds on what images do not have do not apply to them ("images: colour"); colour bounds do
    code, stdout, _ = run_cli(capsys, "golden", "diff", png, png, "--tolerance", "exact")
    assert code == 0, stdout
    code, stdout, _ = run_cli(capsys, "golden", "diff", png, other, "--tolerance", "exact")
    assert code == 1 and "color_max_abs" in stdout and "depth_max_abs" not in stdout.split("FAIL", 1)[1]


def test_compare_report_says_not_measured_too():
    """The numpy-vs-GL report (softraster compare) reads the same: n/a where no pixel shows the
    same face, null in its JSON; the bounds on those metrics hold (no pixel exceeds them)."""
    from softraster.compare import check_comparison
    from softraster.primitives import icosphere

    reference = sr.render(icosphere(2), sr.Camera(eye=(0, 0, 3.5)), (24, 20), "flat")
    candidate = sr.render(icosphere(3), sr.Camera(eye=(0, 0, 3.5)), (24, 20), "flat")
    comparison = check_comparison("ico", "flat", "shared", reference, candidate)
    assert comparison.metrics["same_triangle"] == 0
    report = comparison.report()
    assert "depth       n/a: no pixel shows the same face in both" in report
    assert "colour      n/a: no pixel shows the same face in both" in report
    metrics = comparison.to_json()["metrics"]
    assert metrics["depth_max_abs"] is None and metrics["color_max_abs"] is None and metrics["bary_max_abs"] is None
    assert not any("depth_max_abs" in line or "color_max_abs" in line for line in comparison.failures)
    assert any("triangle_id_mismatches_not_tied" in line for line in comparison.failures)
    comparison.side_by_side()  # the caption says n/a, no TypeError
    with pytest.warns(sr.SoftrasterWarning, match="nothing covered"):
        empty = sr.render(icosphere(2), sr.Camera(eye=(0, 0, -3.5), target=(0, 0, -10)), (8, 8), "flat")
    assert empty.coverage.sum() == 0
    assert tolerance_failures(compare_framebuffers(empty, empty), tolerances=golden.TOLERANCE_PROFILES["exact"]) == []


# --- assert_matches_golden ---------------------------------------------------------------------


@pytest.fixture
def ball(scenes, tmp_path):
    """(framebuffer, golden npz path, golden png path) of the 'ball' scene."""
    out = tmp_path / "goldens"
    golden.generate([scenes / "ball.toml"], out)
    return (load_scene(scenes / "ball.toml").render(), golden.golden_file(out, "ball", "npz"),
            golden.golden_file(out, "ball", "png"))


def test_assert_matches_golden_passes_on_the_same_render(ball):
    fb, npz, png = ball
    metrics = assert_matches_golden(fb, npz, tolerances={"coverage_mismatches": 0, "depth_max_abs": 0.0})
    assert metrics["coverage_mismatches"] == 0 and metrics["ssim"] == 1.0
    assert_matches_golden(fb, png)
    assert_matches_golden(fb.color, npz)
    assert_matches_golden(to_unorm8(fb.color), png)
    assert_matches_golden(to_unorm8(fb.color)[..., :3], png)  # RGB against RGBA: RGB compared
    assert not any(os.path.exists(p) for p in failure_paths(npz).values())


def test_assert_matches_golden_tolerance_semantics(ball):
    fb, npz, png = ball
    levels = to_unorm8(fb.color).astype(np.int16)
    one_up = np.clip(levels + 1, 0, 255).astype(np.uint8)  # every pixel one 8-bit level off (except 255s)
    with pytest.raises(AssertionError, match=r"differ by more than max_abs=0 "):
        assert_matches_golden(one_up, png, save_on_failure=False)
    assert_matches_golden(one_up, png, max_abs=1 / 255)  # one level is exactly 1/255: allowed
    spotted = to_unorm8(fb.color)
    spotted[:2, :3] = 255 - spotted[:2, :3]  # 6 pixels of 1920 far off
    with pytest.raises(sr.ComparisonError, match=r"6 of 1920 pixels \(0\.3125%\)"):
        assert_matches_golden(spotted, png, max_abs=1 / 255, save_on_failure=False)
    assert_matches_golden(spotted, png, max_abs=1 / 255, max_differing_fraction=6 / 1920)
    with pytest.raises(sr.ComparisonError, match="SSIM .* < ssim_min=0.9999"):
        assert_matches_golden(spotted, png, max_differing_fraction=1.0, ssim_min=0.9999, save_on_failure=False)
    assert_matches_golden(spotted, png, max_differing_fraction=1.0, ssim_min=0.5)
    # float comparison against an npz golden: a tiny offset is a difference unless allowed
    nudged = fb.color + np.float32(1e-5)
    with pytest.raises(sr.ComparisonError, match="float colours"):
        assert_matches_golden(nudged, npz, save_on_failure=False)
    assert_matches_golden(nudged, npz, max_abs=2e-5)
    nan = fb.color.copy()
    nan[0, 0, 0] = np.nan
    with pytest.raises(sr.ComparisonError, match="1 of 1920 pixels"):
        assert_matches_golden(nan, npz, max_abs=1.0, save_on_failure=False)
    # framebuffer metrics on top of the colour: a shifted render fails on coverage
    moved = load_scene_like(fb, npz)
    with pytest.raises(sr.ComparisonError, match="coverage_mismatches = "):
        assert_matches_golden(moved, npz, max_differing_fraction=1.0, tolerances={"coverage_mismatches": 0},
                              save_on_failure=False)


def load_scene_like(fb, npz):
    """The 'ball' scene moved by a few pixels: another Framebuffer of the same size."""
    scene = load_scene(pathlib.Path(npz).parent.parent / "scenes" / "ball.toml")
    return scene.replace(model_params={**scene.model_params, "translate": (0.2, 0.0, 0.0)}).render()


def test_assert_matches_golden_saves_actual_and_difference_on_failure(ball):
    fb, npz, png = ball
    wrong = fb.color.copy()
    wrong[10:14, 20:30, :3] = 1.0
    with pytest.raises(sr.ComparisonError) as failure:
        assert_matches_golden(wrong, png, max_abs=1 / 255)
    paths = failure_paths(png)
    message = str(failure.value)
    assert paths["actual"] in message and paths["diff"] in message
    assert message.startswith(f"actual does not match the golden {png} (48x40, image, 8-bit levels):")
    np.testing.assert_array_equal(read_png(paths["actual"]), to_unorm8(wrong))
    heat = read_png(paths["diff"])
    assert heat.shape == (40, 48, 3)
    differs = (to_unorm8(wrong) != to_unorm8(fb.color)).any(axis=-1)
    assert (heat[~differs] == 0).all() and (heat[differs].max(axis=-1) > 0).all()
    assert failure.value.saved and failure.value.metrics["unorm8_identical_fraction"] < 1
    # an npz golden and a Framebuffer: the actual arrays too; a later pass removes them all
    moved = load_scene_like(fb, npz)
    with pytest.raises(AssertionError):
        assert_matches_golden(moved, npz)
    arrays = golden.load_arrays(failure_paths(npz)["arrays"])
    np.testing.assert_array_equal(arrays["triangle_id"], moved.triangle_id)
    assert_matches_golden(fb, npz)
    assert_matches_golden(fb, png)
    assert not any(os.path.exists(p) for p in [*failure_paths(npz).values(), *failure_paths(png).values()])


def test_assert_matches_golden_bad_input(ball, tmp_path):
    fb, npz, png = ball
    with pytest.raises(sr.ComparisonError, match="is 24x20 but"):
        assert_matches_golden(np.zeros((20, 24, 4), np.float32), png)
    assert os.path.exists(failure_paths(png)["actual"])
    with pytest.raises(sr.GoldenError, match="no such file"):
        assert_matches_golden(fb, tmp_path / "nowhere.png")
    with pytest.raises(sr.GoldenError, match="no scene 'bal'; did you mean 'ball'"):
        golden.golden_file(pathlib.Path(npz).parent, "bal")
    with pytest.raises(sr.ParameterError):
        assert_matches_golden(np.zeros((4,)), png)


# --- independent truth -------------------------------------------------------------------------

PLANE = """size = [48, 40]
shading = "depth"
[mesh]
builtin = "plane"
[camera]
eye = [0.0, 0.0, 4.0]
fov_y = 90.0
near = 1.5
far = 20.0
"""


def test_golden_agrees_with_analytic_coverage_and_depth(tmp_path):
    """A 2 x 2 square at distance 4 with a 90 degree fov covers NDC |y| <= 1/4, |x| <= 1/(4 * 1.2):
    window x in [19, 29], y in [15, 25] for 48 x 40, i.e. exactly the 10 x 10 pixels whose centres
    lie inside (no centre on an edge); its depth is the window depth of view distance 4."""
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "plane.toml").write_text(PLANE)
    out = tmp_path / "goldens"
    golden.generate([tmp_path / "scenes"], out)
    arrays = golden.load_arrays(golden.golden_file(out, "plane"))
    expected = np.zeros((40, 48), bool)
    expected[40 - 25:40 - 15, 19:29] = True  # window rows 15..24 (y up) are image rows 15..24 from the top
    np.testing.assert_array_equal(arrays["triangle_id"] >= 0, expected)
    near, far, distance = 1.5, 20.0, 4.0
    window_depth = ((far + near) / (far - near) - 2 * far * near / ((far - near) * distance) + 1) / 2
    np.testing.assert_allclose(arrays["depth"][expected], window_depth, atol=1e-6)
    assert (arrays["depth"][~expected] == 1.0).all()
    assert set(np.unique(arrays["triangle_id"][expected])) == {0, 1}


@pytest.mark.gl
def test_golden_agrees_with_opengl(scenes, tmp_path):
    """Our goldens against llvmpipe: within issue 4's 'full' tolerances, directly and through
    'golden check --backend gl --tolerance full'; and GL-made goldens check clean against GL."""
    out = tmp_path / "goldens"
    golden.generate([scenes], out)
    for entry in golden.read_manifest(out)["scenes"]:
        stored = golden.framebuffer_from_arrays(golden.load_arrays(out / entry["outputs"]["npz"]["file"]))
        fb_gl = load_scene(scenes / f"{entry['name']}.toml").render(backend="gl")
        metrics = compare_framebuffers(stored, fb_gl)
        assert tolerance_failures(metrics, "full", golden.TOLERANCE_PROFILES["full"]) == [], (entry["name"], metrics)
        assert metrics["unorm8_max_level_diff_all"] <= 1 and metrics["coverage_mismatches"] == 0
    report = golden.check(out, backend="gl", tolerances=golden.parse_tolerances("full"))
    assert report.passed, [s["failures"] for s in report.scenes]
    assert all(s["backend"] == "gl" and s["renderer"] != "softraster" for s in report.scenes)
    gl_out = tmp_path / "goldens_gl"
    entries = golden.generate([scenes], gl_out, backend="gl", jobs=2).entries
    assert all(e["backend"] == "gl" and e["gl"]["version"] for e in entries)
    assert golden.check(gl_out).passed


@pytest.mark.gl
def test_default_gl_check_gives_each_scene_its_room(tmp_path):
    """``golden check --backend gl`` without --tolerance: the 'full' profile with each scene's own
    room, as ``softraster compare`` gives it (a unorm buffer's depth bound one code; the 8-bit
    floor lowered by the share of predicted z-fighting). On llvmpipe the repository's z-fighting
    scenes fail the bare profile (one unorm16 code of depth, 8-bit pixels where the surfaces
    fight) and pass this."""
    from softraster.compare import predicted_fight_share, scene_file_scenes

    files = [REPO / "scenes" / "zfight_decal.toml", REPO / "scenes" / "zfight_planes.toml"]
    out = tmp_path / "goldens"
    golden.generate(files, out)
    report = golden.check(out, backend="gl")
    assert report.passed, [(s["name"], s["failures"]) for s in report.scenes if not s["passed"]]
    profile = golden.TOLERANCE_PROFILES["full"]
    assert report.tolerances == profile
    scenes = {scene.name: scene for path in files for _, scene in scene_file_scenes(path)}
    for result in report.scenes:
        scene = scenes[result["name"]]
        own = result.get("tolerances", profile)
        assert own.keys() == profile.keys()
        depth = one_code_apart(2 ** 16 - 1) if scene.depth_format == "unorm16" else profile["depth_max_abs"]
        assert own["depth_max_abs"] == depth, (result["name"], own)
        floor = "unorm8_identical_fraction_excluding_ties_min"
        assert own[floor] == profile[floor] - predicted_fight_share(scene), (result["name"], own)
        assert ("tolerances" in result) == (own != profile)
    assert any(result.get("tolerances", {}).get("depth_max_abs", 0) > profile["depth_max_abs"] for result in report.scenes)
    assert any(predicted_fight_share(scene) > 0 for scene in scenes.values())
    if "llvmpipe" in report.scenes[0]["renderer"]:  # measured on llvmpipe: the bare profile is too tight here
        bare = golden.check(out, backend="gl", tolerances=golden.parse_tolerances("full"))
        messages = " ".join(f["message"] for s in bare.scenes for f in s["failures"])
        assert "depth_max_abs" in messages and "unorm8_identical_fraction_excluding_ties" in messages, messages
    exact = golden.check(out)  # numpy against its own goldens: exact, no room
    assert exact.passed and all("tolerances" not in s for s in exact.scenes)
    assert golden.default_tolerances("numpy", [{"backend": "gl"}]) == profile  # GL-made goldens, numpy renders


# --- bad arguments --------------------------------------------------------------------------------


@pytest.mark.parametrize("spec", ["coverage_mismatches=1.5", "depth_max_ulps=0.5"])
def test_golden_check_and_diff_refuse_a_count_bound_of_a_fraction(spec, tmp_path, capsys):
    """--tolerance coverage_mismatches=1.5 was taken as a bound of 1.5 pixels."""
    pngs = []
    for name in ("a.png", "b.png"):
        sr.save_png(np.zeros((4, 4, 4), np.float32), tmp_path / name)
        pngs.append(tmp_path / name)
    key = spec.split("=")[0]
    for argv in (["golden", "check", tmp_path / "gold", "--tolerance", spec],
                 ["golden", "diff", *pngs, "--tolerance", spec]):
        code, out, err = run_cli(capsys, *argv)
        assert code == 2 and f"tolerance {key}: expected a whole number >= 0 (the metric is a count)" in err, err
        assert "Traceback" not in err and out == ""


def test_golden_diff_refuses_an_empty_out_and_an_empty_image_name(tmp_path, capsys):
    """--out '' printed the comparison and wrote no heat map without a word; B '' said ': no such file'."""
    for name in ("a.png", "b.png"):
        sr.save_png(np.zeros((4, 4, 4), np.float32), tmp_path / name)
    code, out, err = run_cli(capsys, "golden", "diff", tmp_path / "a.png", tmp_path / "b.png", "--out", "")
    assert code == 2 and "--out: expected a file path, got ''" in err and out == "", err
    code, out, err = run_cli(capsys, "golden", "diff", tmp_path / "a.png", "")
    assert code == 2 and "candidate: expected a file path, got ''" in err and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]


@pytest.mark.parametrize("call, error, start", [
    (lambda d: golden.compare(np.full((2, 2, 3), 1e300), np.zeros((2, 2, 3))), sr.ParameterError,
     "reference: expected colour values within float32's range"),
    (lambda d: golden.as_comparable(np.full((2, 2, 4), -1e39, np.float64), "candidate"), sr.ParameterError,
     "candidate: expected colour values within float32's range"),
    (lambda d: golden.image_failures(None), sr.ParameterError, "comparison: expected a Comparison"),
    (lambda d: golden.save_heat_map(None, d / "h.png"), sr.ParameterError, "comparison: expected a Comparison"),
    (lambda d: golden.compare(np.zeros((2, 2, 3)), np.zeros((2, 2, 3))).differing_count(float("nan")),
     sr.ParameterError, "max_abs: expected a finite number >= 0"),
    (lambda d: golden.compare(np.zeros((2, 2, 3)), np.zeros((2, 2, 3))).differing_fraction("x"),
     sr.ParameterError, "max_abs: expected a finite number >= 0"),
    (lambda d: golden.framebuffer_from_arrays(None), sr.ParameterError, "arrays: expected a dict"),
    (lambda d: golden.golden_file(d, None), sr.ParameterError, "name: expected a scene name"),
    (lambda d: golden.generate(write_scene(d / "s", "ball"), d / "g", merge="no"), sr.ParameterError,
     "merge: expected True or False"),
    (lambda d: golden.generate(write_scene(d / "s", "ball"), d / "g", force=1), sr.ParameterError,
     "force: expected True or False"),
])
def test_golden_functions_refuse_bad_arguments_by_name(call, error, start, tmp_path):
    """Each was a numpy RuntimeWarning (a cast beyond float32), an AttributeError or TypeError from
    inside, or a silent wrong result: a NaN threshold counting every pixel, merge='no' merging."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(error) as caught:
            call(tmp_path)
    assert str(caught.value).startswith(start), str(caught.value)
    assert not (tmp_path / "g").exists()


def test_golden_compare_of_infinite_colours_fails_without_numpy_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        comparison = golden.compare(np.full((4, 4, 4), np.inf, np.float32), np.full((4, 4, 4), np.inf, np.float32))
        assert comparison.max_abs == np.inf and golden.image_failures(comparison)
        assert golden.levels_text(float("nan"), True) == "nan"


# --- round five of planted bugs: the survivors' tests ---------------------------------------------


def test_an_rgb_image_is_compared_on_rgb_only_whatever_the_other_sides_alpha():
    """An (H, W, 3) image has no alpha: against an RGBA image of the same RGB and alpha 128 / 255
    the comparison is on RGB only (golden_images.compare's rule: RGB when either side has no
    alpha), so nothing differs; the other way round too."""
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3) * 7
    rgba = np.concatenate([rgb, np.full((2, 3, 1), 128, np.uint8)], axis=2)
    for reference, candidate in ((rgb, rgba), (rgba, rgb)):
        comparison = compare(reference, candidate)
        assert comparison.max_abs == 0.0 and comparison.differing_count() == 0
    assert compare(rgba, rgba.copy()).max_abs == 0.0
    other = rgba.copy()
    other[..., 3] = 255
    assert compare(rgba, other).max_abs == 127 / 255  # two RGBA images: alpha counts


def test_a_list_that_grew_is_one_change_of_the_whole_list():
    """parameter_changes: a light added to the list is one line for 'lights' (both lists shown), not
    one line per leaf of the new light; a changed leaf of a list of the same length keeps its path."""
    stored = {"lights": [{"position": [1.0, 2.0, 3.0], "color": [1.0, 1.0, 1.0]}]}
    grown = {"lights": [{"position": [1.0, 2.0, 3.0], "color": [1.0, 1.0, 1.0]},
                        {"position": [4.0, 5.0, 6.0], "color": [0.5, 0.5, 0.5]}]}
    changes = parameter_changes(stored, grown)
    assert len(changes) == 1 and changes[0].startswith("lights: [") and "-> [" in changes[0], changes
    moved = {"lights": [{"position": [1.0, 2.5, 3.0], "color": [1.0, 1.0, 1.0]}]}
    assert parameter_changes(stored, moved) == ["lights[0].position[1]: 2.0 -> 2.5"]
