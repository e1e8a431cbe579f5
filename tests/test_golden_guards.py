"""The golden manifest is replaced only by a rename (issue 17, gap 1).

docs/golden.md and softraster/golden.py promise: a regeneration writes the new output files
beside the old ones, replaces ``manifest.json`` in one rename, and only then removes what no
manifest names, so that a failure or a crash at any moment leaves the previous set checking
clean. The interruption tests of test_golden.py stop a run at its first new output, before the
manifest is written, so a manifest written in place (with or without the old files removed
first) passed them. Here the failures are injected *inside* the manifest's write and *inside*
its rename, in process (a failing write, a failing rename) and in a subprocess killed with
SIGKILL halfway through the write and between the write and the rename.

Only public behaviour and os-level hooks are used (``golden.generate``, ``golden.check``,
``golden.MANIFEST_NAME``, ``golden.MANIFEST_FORMAT``; ``open``, ``os.fdopen``, ``os.write``,
``os.replace``, ``os.rename``), not the names of golden.py's internals: the manifest's bytes are
recognised by its ``"format": "softraster-golden"`` marker, whichever function writes them.
"""

from __future__ import annotations

import builtins
import errno
import io
import json
import os
import pathlib
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

import softraster
from softraster import golden

SCENE = """size = [32, 24]
shading = "{shading}"
[mesh]
builtin = "icosphere"
subdivisions = 1
[model]
rotate_deg = [10.0, {rotate}, 0.0]
[camera]
eye = [0.0, 0.0, 3.5]
"""

MARKER = golden.MANIFEST_FORMAT.encode()


def write_scenes(folder: pathlib.Path, rotate: float) -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    for stem, shading, offset in (("ball", "phong", 0.0), ("facets", "flat", 25.0)):
        (folder / f"{stem}.toml").write_text(SCENE.format(shading=shading, rotate=rotate + offset))
    return folder


def folder_bytes(folder: pathlib.Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture
def golden_set(tmp_path):
    """A golden set made from scenes at one angle, and the same scenes turned, in another folder
    (a regeneration from them writes new outputs and a new manifest, while the set's own scene
    files stay as they were); returns (turned scenes, out, the set's bytes)."""
    out = tmp_path / "goldens"
    golden.generate([write_scenes(tmp_path / "scenes", 0.0)], out)
    return write_scenes(tmp_path / "turned", 40.0), out, folder_bytes(out)


def assert_previous_set_intact(out: pathlib.Path, before: dict[str, bytes]) -> None:
    after = folder_bytes(out)
    assert after.get(golden.MANIFEST_NAME) == before[golden.MANIFEST_NAME], "the manifest was changed"
    changed = [name for name, data in before.items() if after.get(name) != data]
    assert not changed, f"files of the previous set changed or removed: {changed}"
    report = golden.check(out)
    assert report.passed, [scene["failures"] for scene in report.scenes]


# --------------------------------------------------------------------------- in-process hooks


class _FailingFile:
    """A writable file object that fails (after writing half of it) the write that completes the
    manifest's format marker."""

    def __init__(self, stream, error):
        self._stream, self._error, self._seen = stream, error, b""

    def write(self, data):
        chunk = data.encode() if isinstance(data, str) else bytes(data)
        if MARKER in self._seen[-len(MARKER):] + chunk:
            self._stream.write(data[: len(data) // 2])
            self._stream.flush()
            raise self._error
        self._seen += chunk
        return self._stream.write(data)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._stream.close()
        return False

    def __iter__(self):
        return iter(self._stream)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _writes(mode) -> bool:
    return isinstance(mode, str) and any(flag in mode for flag in "wax+")


def hook_file_writes(monkeypatch, wrap):
    """Route every file opened for writing (open, io.open, os.fdopen) through ``wrap(stream)``
    and every os.write through ``wrap`` too."""
    real_open, real_fdopen, real_write = builtins.open, os.fdopen, os.write

    def hooked_open(file, mode="r", *args, **kwargs):
        stream = real_open(file, mode, *args, **kwargs)
        return wrap(stream) if _writes(mode) else stream

    def hooked_fdopen(fd, mode="r", *args, **kwargs):
        stream = real_fdopen(fd, mode, *args, **kwargs)
        return wrap(stream) if _writes(mode) else stream

    def hooked_write(fd, data):
        if MARKER in bytes(data):
            real_write(fd, bytes(data)[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device (injected)")
        return real_write(fd, data)

    monkeypatch.setattr(builtins, "open", hooked_open)
    monkeypatch.setattr(io, "open", hooked_open)
    monkeypatch.setattr(os, "fdopen", hooked_fdopen)
    monkeypatch.setattr(os, "write", hooked_write)


def test_a_manifest_write_that_fails_halfway_leaves_the_previous_set_checking_clean(golden_set, monkeypatch):
    scenes, out, before = golden_set
    with monkeypatch.context() as patch:
        hook_file_writes(patch, lambda stream: _FailingFile(stream, OSError(errno.ENOSPC, "No space left (injected)")))
        with pytest.raises(softraster.SoftrasterError) as raised:
            golden.generate([scenes], out)
    assert "manifest" in str(raised.value) or str(out) in str(raised.value)
    assert_previous_set_intact(out, before)


@pytest.mark.parametrize("function", ["replace", "rename"])
def test_a_manifest_rename_that_fails_leaves_the_previous_set_checking_clean(golden_set, monkeypatch, function):
    scenes, out, before = golden_set
    renamed = []

    def failing(real):
        def rename(source, destination, *args, **kwargs):
            if os.path.basename(os.fspath(destination)) == golden.MANIFEST_NAME:
                renamed.append(os.fspath(destination))
                raise OSError(errno.EIO, "Input/output error (injected)")
            return real(source, destination, *args, **kwargs)
        return rename

    with monkeypatch.context() as patch:
        for name in ("replace", "rename"):  # both: a writer may use either
            patch.setattr(os, name, failing(getattr(os, name)))
        with pytest.raises(softraster.SoftrasterError):
            golden.generate([scenes], out)
    assert renamed, "the new manifest never went through a rename"
    assert_previous_set_intact(out, before)
    # and the next regeneration succeeds and checks clean
    golden.generate([scenes], out)
    assert golden.check(out).passed


def test_the_manifest_is_only_ever_replaced_by_a_rename(golden_set, monkeypatch):
    """A reader holding the old manifest open keeps reading the old one whole; the manifest path is
    never opened for writing; its new bytes arrive complete in one rename."""
    scenes, out, before = golden_set
    manifest = out / golden.MANIFEST_NAME
    old_inode = manifest.stat().st_ino
    opened_for_writing, renames = [], []
    real_open, real_os_open = builtins.open, os.open
    real_replace, real_rename = os.replace, os.rename
    write_flags = os.O_WRONLY | os.O_RDWR | os.O_APPEND | os.O_TRUNC | os.O_CREAT

    def is_manifest(path) -> bool:
        return isinstance(path, (str, bytes, os.PathLike)) and os.path.basename(os.fsdecode(path)) == golden.MANIFEST_NAME

    def hooked_open(file, mode="r", *args, **kwargs):
        if is_manifest(file) and _writes(mode):
            opened_for_writing.append((os.fspath(file), mode))
        return real_open(file, mode, *args, **kwargs)

    def hooked_os_open(path, flags, *args, **kwargs):
        if is_manifest(path) and flags & write_flags:
            opened_for_writing.append((os.fspath(path), flags))
        return real_os_open(path, flags, *args, **kwargs)

    def recording(real):
        def rename(source, destination, *args, **kwargs):
            if is_manifest(destination):
                with real_open(source, "rb") as stream:
                    renames.append(stream.read())
            return real(source, destination, *args, **kwargs)
        return rename

    with real_open(manifest, "rb") as reader:
        with monkeypatch.context() as patch:
            patch.setattr(builtins, "open", hooked_open)
            patch.setattr(io, "open", hooked_open)
            patch.setattr(os, "open", hooked_os_open)
            patch.setattr(os, "replace", recording(real_replace))
            patch.setattr(os, "rename", recording(real_rename))
            golden.generate([scenes], out)
        assert reader.read() == before[golden.MANIFEST_NAME], "the old manifest was overwritten in place"
    assert not opened_for_writing, f"the manifest was opened for writing: {opened_for_writing}"
    new_manifest = manifest.read_bytes()
    assert new_manifest != before[golden.MANIFEST_NAME]
    assert renames == [new_manifest], "the new manifest did not arrive whole in one rename"
    assert manifest.stat().st_ino != old_inode
    assert golden.check(out).passed


# --------------------------------------------------------------------------- SIGKILL in a subprocess

#: Run in a subprocess: hooks, then golden.generate. argv: scenes, out, "write" or "rename".
KILLED_RUN = r"""
import builtins, io, os, signal, sys
import softraster
from softraster import golden

expected = os.environ["EXPECTED_SOFTRASTER"]
assert os.path.dirname(os.path.abspath(softraster.__file__)) == expected, (softraster.__file__, expected)
scenes, out, where = sys.argv[1:4]
marker = golden.MANIFEST_FORMAT.encode()

def die():
    sys.stdout.flush()
    os.kill(os.getpid(), signal.SIGKILL)

if where == "rename":  # the new manifest is written whole; die before it is renamed into place
    def hook(real):
        def rename(source, destination, *args, **kwargs):
            if os.path.basename(os.fspath(destination)) == golden.MANIFEST_NAME:
                die()
            return real(source, destination, *args, **kwargs)
        return rename
    os.replace, os.rename = hook(os.replace), hook(os.rename)
else:  # die halfway through the write of the manifest's bytes, whichever file they go to
    class Killing:
        def __init__(self, stream):
            self._stream = stream
        def write(self, data):
            chunk = data.encode() if isinstance(data, str) else bytes(data)
            if marker in chunk:
                self._stream.write(data[: len(data) // 2])
                self._stream.flush()
                os.fsync(self._stream.fileno())
                die()
            return self._stream.write(data)
        def __enter__(self):
            return self
        def __exit__(self, *exc):
            self._stream.close()
        def __getattr__(self, name):
            return getattr(self._stream, name)
    real_open, real_fdopen, real_write = builtins.open, os.fdopen, os.write
    writes = lambda mode: isinstance(mode, str) and any(flag in mode for flag in "wax+")
    def hooked_open(file, mode="r", *args, **kwargs):
        stream = real_open(file, mode, *args, **kwargs)
        return Killing(stream) if writes(mode) else stream
    def hooked_fdopen(fd, mode="r", *args, **kwargs):
        stream = real_fdopen(fd, mode, *args, **kwargs)
        return Killing(stream) if writes(mode) else stream
    def hooked_write(fd, data):
        if marker in bytes(data):
            real_write(fd, bytes(data)[: len(data) // 2])
            die()
        return real_write(fd, data)
    builtins.open = io.open = hooked_open
    os.fdopen, os.write = hooked_fdopen, hooked_write

golden.generate([scenes], out)
print("finished without being killed")
"""


@pytest.mark.parametrize("where", ["write", "rename"])
def test_a_run_killed_inside_the_manifest_write_or_before_its_rename_leaves_the_previous_set(golden_set, tmp_path,
                                                                                              where):
    scenes, out, before = golden_set
    package = os.path.dirname(os.path.abspath(softraster.__file__))  # the softraster under test (maybe a copy)
    environment = dict(os.environ, PYTHONPATH=os.path.dirname(package) + os.pathsep + os.environ.get("PYTHONPATH", ""),
                       EXPECTED_SOFTRASTER=package)
    result = subprocess.run([sys.executable, "-c", KILLED_RUN, str(scenes), str(out), where], cwd=tmp_path,
                            env=environment, capture_output=True, text=True, timeout=120)
    assert result.returncode == -signal.SIGKILL, (
        f"the run was not killed inside the manifest's {where} (exit {result.returncode}): "
        f"{result.stdout}{result.stderr[-2000:]}")
    assert_previous_set_intact(out, before)
    # the next complete run leaves exactly what a run into an empty folder leaves
    golden.generate([scenes], out)
    fresh = tmp_path / "fresh"
    golden.generate([scenes], fresh)
    assert folder_bytes(out) == folder_bytes(fresh)


# --- manifests edited by hand, and NaN colours in golden diff --------------------------------------

def _edited_manifest(out: pathlib.Path, edit) -> None:
    import json

    path = out / golden.MANIFEST_NAME
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize("key", ["camera", "size", "lights", "material", "model", "background"])
@pytest.mark.parametrize("value", [None, "text", 5, [], {}])
def test_golden_check_of_stored_parameters_of_another_type_reports_them(golden_set, capsys, key, value):
    """A manifest whose stored parameters are of another type (edited by hand): the check fails
    naming the parameter and both values, with no traceback (it used to raise TypeError: the
    marker of a missing key reached json.dumps)."""
    from softraster.cli import main

    _, out, _ = golden_set
    _edited_manifest(out, lambda data: data["scenes"][0]["parameters"].__setitem__(key, value))
    status = main(["golden", "check", str(out), "--no-progress"])
    captured = capsys.readouterr()
    assert status == 1, captured.out + captured.err
    assert "Traceback" not in captured.err and "render parameters changed" in captured.out, captured.out
    assert f"{key}" in captured.out.split("render parameters changed", 1)[1]


@pytest.mark.parametrize("edit, words", [
    (lambda data: data.__setitem__("scenes", []), "'scenes' is empty"),
    (lambda data: data.__setitem__("softraster_version", []), "softraster_version must be a string"),
])
def test_golden_check_refuses_an_empty_or_odd_manifest(golden_set, capsys, edit, words):
    from softraster.cli import main

    _, out, _ = golden_set
    _edited_manifest(out, edit)
    status = main(["golden", "check", str(out), "--no-progress"])
    error = capsys.readouterr().err.strip()
    assert status == 2 and words in error and error.count("\n") == 0, error


def test_golden_diff_of_a_nan_colour_says_nan_and_an_infinite_largest_difference(tmp_path, capsys):
    """B's colour all NaN: the colour metrics are NaN (as golden check reports them) and the largest
    per-pixel difference is infinite, "inf (NaN colour)", not the largest float (1.79769e+308)."""
    import numpy as np

    from softraster.cli import main

    fb = softraster.render(softraster.primitives.icosphere(1), softraster.Camera(eye=(0, 0, 3)), (16, 16), "flat")
    arrays = fb.arrays()
    softraster.save_arrays(tmp_path / "a.npz", **arrays)
    arrays["color"] = np.full_like(arrays["color"], np.nan)
    softraster.save_arrays(tmp_path / "b.npz", **arrays)
    status = main(["golden", "diff", str(tmp_path / "a.npz"), str(tmp_path / "b.npz"), "--max-abs", "0.5"])
    out = capsys.readouterr().out.replace(str(tmp_path), "DIR")  # (the folder's name holds "nan")
    assert status == 1 and "1.79769e+308" not in out and "colour nan (p99 nan)" in out, out
    assert "largest difference inf (NaN colour)" in out, out
    comparison = golden.compare(str(tmp_path / "a.npz"), str(tmp_path / "b.npz"))
    assert comparison.max_abs == np.inf


def test_the_manifest_lists_its_scenes_by_name_whatever_order_it_is_given():
    """manifest_bytes sorts the scenes by name itself (the same bytes for any order of the
    entries, so a set regenerated in another order is byte-identical)."""
    import json

    from softraster.golden_store import manifest_bytes

    entries = [{"name": name, "value": index} for index, name in enumerate(["b", "c", "a"])]
    written = json.loads(manifest_bytes(entries))
    assert [scene["name"] for scene in written["scenes"]] == ["a", "b", "c"]
    assert manifest_bytes(entries) == manifest_bytes(entries[::-1])


def test_a_regeneration_removes_only_old_outputs_that_still_hold_what_the_manifest_recorded(tmp_path):
    """A hand-edited manifest that names a user's file (or a scene file) as an output does not
    get it deleted when the set is regenerated: an old output is removed only when its sha256 is
    still the one recorded (before, any name of the old manifest was unlinked)."""
    scenes = write_scenes(tmp_path / "set", 0.0)
    golden.generate([scenes / "ball.toml", scenes / "facets.toml"], scenes)
    (scenes / "notes.txt").write_text("precious")
    manifest_path = scenes / golden.MANIFEST_NAME
    manifest = json.loads(manifest_path.read_text())
    by_name = {entry["name"]: entry for entry in manifest["scenes"]}
    old_outputs = [by_name["ball"]["outputs"]["npz"]["file"], by_name["facets"]["outputs"]["npz"]["file"]]
    by_name["ball"]["outputs"]["png"]["file"] = "notes.txt"  # sha256 kept: the png's, not the notes'
    by_name["facets"]["outputs"]["png"]["file"] = "facets.toml"
    manifest_path.write_text(json.dumps(manifest))
    golden.generate([scenes / "ball.toml"], scenes)  # facets dropped: its old outputs unreferenced
    assert (scenes / "notes.txt").read_text() == "precious"
    assert (scenes / "facets.toml").exists()
    assert not (scenes / old_outputs[1]).exists()  # facets' npz: still what was recorded, removed
    assert (scenes / old_outputs[0]).exists()  # ball's: regenerated, the same content, kept
    assert golden.check(scenes).passed


def test_golden_check_catches_a_png_swapped_between_two_entries(golden_set):
    """Each entry's PNG is named with its own sha256, so swapping two entries' png records by hand
    kept every file consistent with the manifest: check passed. The PNG must be the stored arrays'
    colour in 8 bits (an independent decode: Pillow's, against GL's unorm conversion of the .npz)."""
    _, out, _ = golden_set
    assert golden.check(out).passed
    manifest_path = out / golden.MANIFEST_NAME
    manifest = json.loads(manifest_path.read_text())
    first, second = manifest["scenes"][0]["outputs"], manifest["scenes"][1]["outputs"]
    first["png"], second["png"] = second["png"], first["png"]
    manifest_path.write_text(json.dumps(manifest))
    report = golden.check(out)
    assert not report.passed
    for scene in report.scenes:  # the colour (and, when the two PNGs' sizes differ, the size) disagrees
        assert {failure["kind"] for failure in scene["failures"]} == {"output_mismatch"}, scene["failures"]
        assert any("differs from the stored arrays' colour" in failure["message"] for failure in scene["failures"])


@pytest.mark.parametrize("kind", ["png", "npz"])
def test_golden_check_compares_the_recorded_sizes_and_coverage_with_the_files(golden_set, kind):
    """The manifest's ``bytes`` of each output and ``covered_pixels`` of each scene are checked
    against the files (they were written and never read: edited by hand, the check passed)."""
    _, out, _ = golden_set
    entry = lambda data: data["scenes"][0]  # noqa: E731
    _edited_manifest(out, lambda data: entry(data)["outputs"][kind].__setitem__("bytes", entry(data)["outputs"][kind]["bytes"] + 1))
    failures = golden.check(out).scenes[0]["failures"]
    assert [f["kind"] for f in failures] == ["output_mismatch"]
    assert re.search(rf"\.{kind}: (\d+) bytes, the manifest says (\d+)$", failures[0]["message"]), failures
    _edited_manifest(out, lambda data: entry(data)["outputs"][kind].__setitem__("bytes", entry(data)["outputs"][kind]["bytes"] - 1))
    assert golden.check(out).passed
    _edited_manifest(out, lambda data: entry(data).__setitem__("covered_pixels", entry(data)["covered_pixels"] + 1))
    failures = golden.check(out).scenes[0]["failures"]
    stored = np.load(out / json.loads((out / golden.MANIFEST_NAME).read_text())["scenes"][0]["outputs"]["npz"]["file"])
    covered = int(np.count_nonzero(stored["triangle_id"] >= 0))  # counted here from the stored ids
    assert [f["message"] for f in failures] == [f"stored arrays cover {covered} pixels, the manifest says {covered + 1}"]


@pytest.mark.parametrize("where, value", [("bytes", "big"), ("bytes", -5), ("bytes", True), ("bytes", 1.5),
                                          ("covered_pixels", "many"), ("covered_pixels", None), ("covered_pixels", -1)])
def test_golden_check_refuses_recorded_sizes_and_coverage_that_are_not_counts(golden_set, capsys, where, value):
    from softraster.cli import main

    _, out, _ = golden_set

    def edit(data):
        entry = data["scenes"][0]
        if where == "bytes":
            entry["outputs"]["npz"]["bytes"] = value
        elif value is None:
            del entry["covered_pixels"]
        else:
            entry["covered_pixels"] = value
    _edited_manifest(out, edit)
    assert main(["golden", "check", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    field = "outputs.npz.bytes missing or not the file's size" if where == "bytes" else "'covered_pixels' missing or not"
    assert "corrupt manifest: scene" in err and field in err and repr(value) in err and "Traceback" not in err, err
