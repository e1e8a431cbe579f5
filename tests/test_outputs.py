"""Nothing half-written: every command's outputs are one softraster.image_io.OutputSet, checked
before any rendering and renamed into place together; a command that fails (a bad output path, a
full disk, Ctrl-C, a rename refused) leaves no new file, no temporary file, and the previous files
byte for byte. And the output-path and image-I/O errors of the library name what is wrong."""

from __future__ import annotations

import errno
import json
import os
import pathlib
import time

import numpy as np
import pytest

import softraster as sr
from softraster import image_io
from softraster import stages as S
from softraster.cli import main
from softraster.image_io import OutputSet, read_png

REPO = pathlib.Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"

#: A figure of two tiny panels (a scenes folder of its own keeps figures fast).
FIGURE = """size = [16, 12]
shading = "phong"

[mesh]
builtin = "cube"

[figure]
title = "tiny"
caption = "two panels"
panels = [
    { label = "Phong", shading = "phong" },
    { label = "flat", shading = "flat" },
]
"""


def listing(folder: pathlib.Path) -> dict:
    """{relative path: bytes (files) or None (folders)} of everything under ``folder``."""
    found = {}
    for root, folders, files in os.walk(folder):
        for name in folders:
            found[os.path.relpath(os.path.join(root, name), folder)] = None
        for name in files:
            path = os.path.join(root, name)
            found[os.path.relpath(path, folder)] = pathlib.Path(path).read_bytes()
    return found


def temporaries(folder: pathlib.Path) -> list:
    return [name for name in listing(folder) if os.path.basename(name).startswith(image_io.TEMP_PREFIX)]


@pytest.fixture
def figure_scenes(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    (folder / "tiny.toml").write_text(FIGURE)
    return folder


def fail_on_file(monkeypatch, number: int, failure=None):
    """Make the ``number``-th file an OutputSet writes fail half-way (OSError ENOSPC, or
    ``failure``): a full disk without root. Returns the list of calls."""
    real = image_io._write_data
    calls = []

    def writer(stream, data):
        calls.append(len(data))
        if len(calls) == number:
            stream.write(data[: len(data) // 2])
            stream.flush()
            raise failure() if failure is not None else OSError(errno.ENOSPC, "No space left on device")
        real(stream, data)

    monkeypatch.setattr(image_io, "_write_data", writer)
    return calls


# --- the commands: a file name taken by a folder is refused before anything is written --------------

BLOCKED = [
    ("stages", ["stages", "icosphere:subdivisions=1", "--size", "24x20", "--out", "{out}"], "contact_sheet.png"),
    ("demo", ["demo", "--size", "16x16", "--out", "{out}", "--no-progress"], "demo.png"),
    ("figures", ["figures", "--out", "{out}", "--no-progress"], "zfight_planes.png"),
    ("figures-panels", ["figures", "--scenes", "{scenes}", "--panels", "--out", "{out}", "--no-progress"],
     "tiny_02_flat.png"),
    ("render", ["render", "cube", "--size", "8x8", "-o", "{out}/x.png", "--save-arrays", "{out}/a.npz"], "a.npz"),
]


@pytest.mark.parametrize("argv, blocked", [c[1:] for c in BLOCKED], ids=[c[0] for c in BLOCKED])
def test_a_folder_in_place_of_an_output_file_is_refused_before_rendering(argv, blocked, tmp_path, figure_scenes,
                                                                        capsys, monkeypatch):
    out = tmp_path / "out"
    (out / blocked).mkdir(parents=True)
    (out / "keep.txt").write_bytes(b"previous")
    before = listing(out)

    def no_render(*args, **kwargs):
        raise AssertionError("rendered although an output path is bad")

    monkeypatch.setattr(sr.Scene, "render", no_render)
    monkeypatch.setattr(S, "run_stages", no_render)
    status = main([a.format(out=out, scenes=figure_scenes) for a in argv])
    err = capsys.readouterr().err
    assert status == 2 and f"{out / blocked}: is a folder, not a file name" in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert listing(out) == before


@pytest.mark.gl
def test_compare_refuses_a_folder_named_compare_json_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "c"
    (out / "compare.json").mkdir(parents=True)
    status = main(["compare", str(SCENES / "torus_two_lights.toml"), "--size", "24x24", "--out", str(out),
                   "--no-progress"])
    assert status == 2 and "compare.json: is a folder, not a file name" in capsys.readouterr().err
    assert listing(out) == {"compare.json": None}


@pytest.mark.parametrize("argv", [["render", "cube", "-o", "{d}/x.png", "--save-arrays", "{d}/x.png"],
                                  ["render", "cube", "-o", "{d}/x.png", "--save-arrays", "{d}/sub/../x.png"]])
def test_an_output_named_twice_is_refused(argv, tmp_path, capsys):
    (tmp_path / "sub").mkdir()
    assert main([a.format(d=tmp_path) for a in argv]) == 2
    assert "named twice as an output" in capsys.readouterr().err
    assert listing(tmp_path) == {"sub": None}


def test_a_read_only_output_folder_is_refused_before_rendering(tmp_path, capsys, monkeypatch):
    """A folder where no file can be created (read-only; simulated, since root may write anywhere)."""
    import tempfile

    out = tmp_path / "ro"
    out.mkdir()
    real = tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and os.path.realpath(dir) == os.path.realpath(out):
            raise PermissionError(errno.EACCES, "Permission denied")
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(S, "run_stages", lambda *a, **k: pytest.fail("rendered"))
    assert main(["stages", "icosphere:subdivisions=1", "--size", "24x20", "--out", str(out)]) == 2
    assert f"{out}: cannot write in {out} (Permission denied)" in capsys.readouterr().err
    assert main(["render", "cube", "-o", str(out / "x.png")]) == 2
    assert f"{out / 'x.png'}: cannot write in {out} (Permission denied)" in capsys.readouterr().err
    assert listing(out) == {}


# --- a full disk, a failed rename, Ctrl-C: nothing new, nothing temporary, the previous bytes ---------

FULL_DISK = [  # argv, the files written in all, an existing output file
    pytest.param(["stages", "icosphere:subdivisions=1", "--size", "24x20", "--out", "{out}"], 8, "03_coverage.png",
                 id="stages"),
    pytest.param(["demo", "--size", "16x16", "--out", "{out}", "--no-progress"], 13, "demo.png", id="demo"),
    pytest.param(["figures", "--scenes", "{scenes}", "--panels", "--out", "{out}", "--no-progress"], 3, "tiny.png",
                 id="figures"),
    pytest.param(["render", "cube", "--size", "8x8", "-o", "{out}/x.png", "--save-arrays", "{out}/a.npz"], 2, "x.png",
                 id="render"),
    pytest.param(["compare", str(SCENES / "torus_two_lights.toml"), "--size", "24x24", "--out", "{out}", "--no-progress"],
                 3, "compare.json", marks=pytest.mark.gl, id="compare"),
]


@pytest.mark.parametrize("argv, total, existing", FULL_DISK)
@pytest.mark.parametrize("which", ["first", "last"])
def test_a_full_disk_leaves_the_folder_as_it_was(argv, total, existing, which, tmp_path, figure_scenes, capsys,
                                                 monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / existing).write_bytes(b"previous output")
    (out / "unrelated.txt").write_bytes(b"not ours")
    before = listing(out)
    calls = fail_on_file(monkeypatch, 1 if which == "first" else total)
    status = main([a.format(out=out, scenes=figure_scenes) for a in argv])
    err = capsys.readouterr().err
    assert status == 2 and "cannot be written (No space left on device)" in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert len(calls) == (1 if which == "first" else total)
    assert listing(out) == before  # the previous file's bytes, no new file, no temporary file
    assert not temporaries(out)
    monkeypatch.undo()  # the same command on a disk with room writes every file
    assert main([a.format(out=out, scenes=figure_scenes) for a in argv]) == 0
    capsys.readouterr()
    after = listing(out)
    assert len(after) == len(before) - 1 + total and (out / existing).read_bytes() != b"previous output"
    assert not temporaries(out)


@pytest.mark.parametrize("failure", [KeyboardInterrupt, MemoryError])
def test_an_interrupted_stages_run_makes_no_folder(failure, tmp_path, capsys, monkeypatch):
    """Ctrl-C while the pictures are written (or during the render): the folder the run made is
    removed again; an existing folder keeps its files."""
    new = tmp_path / "new" / "deeper"
    fail_on_file(monkeypatch, 4, failure)
    assert main(["stages", "icosphere:subdivisions=1", "--size", "24x20", "--out", str(new)]) in (1, 2, 130)
    capsys.readouterr()
    assert listing(tmp_path) == {}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.undo()
    monkeypatch.setattr(S, "run_stages", interrupted)
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "01_clip.png").write_bytes(b"old")
    for target in (new, kept):
        assert main(["stages", "icosphere", "--out", str(target)]) == 130
        assert "interrupted" in capsys.readouterr().err
    assert listing(tmp_path) == {"kept": None, os.path.join("kept", "01_clip.png"): b"old"}


@pytest.mark.parametrize("name", ["SIGTERM", "SIGHUP"])
def test_a_stop_signal_cleans_up_as_ctrl_c_does(name, tmp_path, capsys, monkeypatch):
    """timeout, kill or a CI job's cancel send SIGTERM, a closed terminal SIGHUP: they left the
    temporary files and the new folder of a run behind (Ctrl-C did not). Now each is handed to the
    Ctrl-C handler: the folder the run made is removed, exit status 128 + the signal's number, and
    the handlers that were there before are put back."""
    import signal

    number = getattr(signal, name)
    before = signal.getsignal(number)
    real = image_io._write_data
    calls = []

    def writer(stream, data):  # the signal arrives half-way through the 4th picture
        calls.append(len(data))
        if len(calls) == 4:
            stream.write(data[: len(data) // 2])
            stream.flush()
            os.kill(os.getpid(), number)
            time.sleep(5)  # the handler raises before this ends
        real(stream, data)

    monkeypatch.setattr(image_io, "_write_data", writer)
    new = tmp_path / "new" / "deeper"
    started = time.monotonic()
    assert main(["stages", "icosphere:subdivisions=1", "--size", "24x20", "--out", str(new)]) == 128 + number
    assert time.monotonic() - started < 4.5 and f"stopped by {name}" in capsys.readouterr().err
    assert listing(tmp_path) == {} and signal.getsignal(number) == before


def test_a_stop_signal_ignored_by_nohup_stays_ignored(tmp_path, capsys, monkeypatch):
    """``nohup softraster ...`` (SIGHUP inherited ignored) stopped at a SIGHUP once the stop
    signals became Ctrl-C; an ignored signal is now left ignored: the run completes."""
    import signal

    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        real = image_io._write_data
        calls = []

        def writer(stream, data):
            calls.append(len(data))
            if len(calls) == 2:
                os.kill(os.getpid(), signal.SIGHUP)
                time.sleep(0.2)
            real(stream, data)

        monkeypatch.setattr(image_io, "_write_data", writer)
        out = tmp_path / "out"
        assert main(["stages", "icosphere:subdivisions=1", "--size", "24x20", "--out", str(out)]) == 0
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN and len(os.listdir(out)) >= 2
    finally:
        signal.signal(signal.SIGHUP, previous)
    capsys.readouterr()


def test_outputs_refuse_pipes_and_devices_and_write_through_links(tmp_path, capsys):
    """An output that is a named pipe or a device was replaced by a regular file (as root,
    ``-o /dev/null`` would have replaced /dev/null), and a symbolic link by the file, the file it
    pointed to left as it was. Now a pipe or a device is refused by name before anything is
    rendered, and a link is written through (the file it names replaced, the link kept, the name
    given used for the format and the messages), as ``cp`` does; a broken link is refused.""" 
    import stat

    pipe = tmp_path / "pipe.png"
    os.mkfifo(pipe)
    for target, words in ((pipe, "is a named pipe (FIFO), not a regular file"),
                          (pathlib.Path(os.devnull), "is a character device, not a regular file")):
        assert main(["render", "icosphere", "--size", "8x8", "-o", str(target)]) == 2
        assert f"{target}: {words}; expected a regular file to replace, or a new name" in capsys.readouterr().err
    assert stat.S_ISFIFO(os.stat(pipe).st_mode) and stat.S_ISCHR(os.stat(os.devnull).st_mode)
    (tmp_path / "real.png").write_bytes(b"old")
    (tmp_path / "blob").write_bytes(b"old")
    os.symlink("real.png", tmp_path / "link.png")
    os.symlink("blob", tmp_path / "named.png")  # the name given says the format, not the file's
    for link, file in (("link.png", "real.png"), ("named.png", "blob")):
        assert main(["render", "icosphere", "--size", "8x8", "-o", str(tmp_path / link), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["outputs"]["image"] == str(tmp_path / link)  # the name given
        assert os.path.islink(tmp_path / link) and os.readlink(tmp_path / link) == file
        assert read_png(tmp_path / file).shape == (8, 8, 4)
    os.symlink("nowhere.png", tmp_path / "dangling.png")  # as cp, a broken link is not written through
    assert main(["render", "icosphere", "--size", "8x8", "-o", str(tmp_path / "dangling.png")]) == 2
    assert "dangling.png: is a broken symbolic link (to 'nowhere.png')" in capsys.readouterr().err
    assert not (tmp_path / "nowhere.png").exists()
    assert not [name for name in os.listdir(tmp_path) if name.startswith(".tmp-")]


def test_a_rename_refused_half_way_puts_the_replaced_files_back(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("a.png", "b.png"):
        (out / name).write_bytes(b"old " + name.encode())
    before = listing(out)
    real = os.replace
    renames = []

    def replace(source, target, **kwargs):
        if os.path.basename(str(source)).startswith(image_io.TEMP_PREFIX + "old-"):
            return real(source, target, **kwargs)  # putting a previous file back
        renames.append(target)
        if len(renames) == 3:
            raise OSError(errno.EACCES, "Permission denied")
        return real(source, target, **kwargs)

    monkeypatch.setattr(os, "replace", replace)
    image = np.zeros((4, 4, 4), np.float32)
    with pytest.raises(sr.OutputError, match=r"c\.png: cannot be written \(Permission denied\)"):
        with OutputSet() as outputs:
            outputs.add_all([out / "a.png", out / "b.png", out / "c.png"])
            for name in ("a.png", "b.png", "c.png"):
                sr.save_png(image, out / name, outputs=outputs)
    assert len(renames) == 3  # a.png and b.png were replaced, then put back
    assert listing(out) == before


def test_output_set_api(tmp_path):
    """The transaction on its own: declared paths are checked at once, nothing is visible until the
    commit, a failed set leaves nothing and removes the folders it made."""
    folder = tmp_path / "made" / "here"
    with OutputSet() as outputs:
        assert outputs.folder(folder, "--out") == str(folder) and folder.is_dir()
        outputs.add(folder / "a.png", image=True)
        with pytest.raises(sr.OutputError, match="named twice as an output"):
            outputs.add(folder / "." / "a.png")
        with pytest.raises(sr.OutputError, match=r"--save-arrays .*b\.txt: expected a file name ending in \.npz"):
            outputs.add(folder / "b.txt", parameter="--save-arrays", extension=".npz", written_as="npz")
        with pytest.raises(sr.OutputError, match=r"the folder .*missing does not exist"):
            outputs.add(folder / "missing" / "c.png")
        outputs.write(folder / "a.png", b"png bytes")
        outputs.write(folder / "t.json", "{}\n")
        with pytest.raises(sr.OutputError, match="written twice"):
            outputs.write(folder / "t.json", "{}\n")
        assert all(name.startswith(image_io.TEMP_PREFIX) for name in os.listdir(folder))  # until the commit
        assert not (folder / "a.png").exists()
    assert outputs.state == "committed"
    assert listing(folder) == {"a.png": b"png bytes", "t.json": b"{}\n"}
    with pytest.raises(sr.OutputError, match="committed"):
        outputs.write(folder / "late.png", b"x")

    other = tmp_path / "other" / "deep"
    with pytest.raises(RuntimeError):
        with OutputSet() as outputs:
            outputs.folder(other)
            outputs.write(other / "x.png", b"x")
            raise RuntimeError("a late failure")
    assert outputs.state == "aborted" and not (tmp_path / "other").exists()


def test_single_file_writers_are_sets_of_one(tmp_path, monkeypatch):
    target = tmp_path / "a.npz"
    target.write_bytes(b"old")
    fail_on_file(monkeypatch, 1)
    with pytest.raises(sr.OutputError, match=rf"{target}: cannot be written \(No space left on device\)"):
        sr.save_arrays(target, a=np.zeros(3))
    assert listing(tmp_path) == {"a.npz": b"old"}


def test_write_stages_and_write_figure_alone_are_all_or_nothing(tmp_path, figure_scenes, monkeypatch):
    from softraster.figures import load_figure, write_figure
    from softraster.scene import scene_from_dict

    scene = scene_from_dict({"mesh": {"builtin": "cube"}, "size": [20, 16]})
    fail_on_file(monkeypatch, 8)
    with pytest.raises(sr.OutputError, match="contact_sheet.png: cannot be written"):
        S.write_stages(scene, tmp_path / "stages")
    figure = load_figure(figure_scenes / "tiny.toml")
    fail_on_file(monkeypatch, 3)
    with pytest.raises(sr.OutputError, match="tiny.png: cannot be written"):
        write_figure(figure, tmp_path / "figure", panels=True)
    assert listing(tmp_path) == {"scenes": None, os.path.join("scenes", "tiny.toml"): FIGURE.encode()}
    monkeypatch.undo()
    output = S.write_stages(scene, tmp_path / "stages")
    assert [os.path.basename(p) for p in output.files] == [s.file_name for s in output.stages]
    assert sorted(os.listdir(tmp_path / "stages")) == sorted(os.path.basename(p) for p in S.stage_paths("x"))


# --- the messages --------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [None, 5, 2.5, ["a.png"]])
def test_read_png_of_no_path_names_the_parameter(value):
    with pytest.raises(sr.ParameterError) as error:
        sr.read_png(value)
    assert error.value.parameter == "path" and "file path" in str(error.value)


@pytest.mark.parametrize("value", ["x", np.array(["0.5"]), np.array([1 + 2j]), np.array([None, 1.0])])
def test_to_unorm8_of_no_numbers_is_a_parameter_error(value):
    with pytest.raises(sr.ParameterError) as error:
        sr.to_unorm8(value)
    assert error.value.parameter == "color" and "numeric array" in str(error.value)
    np.testing.assert_array_equal(sr.to_unorm8([0.0, 0.5, 1.0, np.nan]), [0, 128, 255, 0])


def test_save_arrays_refuses_object_arrays_and_other_extensions(tmp_path):
    with pytest.raises(sr.ParameterError, match=r"array 'a': .*object arrays cannot be saved"):
        sr.save_arrays(tmp_path / "a.npz", a=np.array([object()]))
    with pytest.raises(sr.ParameterError, match=r"array 'b'"):
        sr.save_arrays(tmp_path / "a.npz", b=[[1, 2], [3]])
    for name in ("x.png", "x", "x.npy"):
        with pytest.raises(sr.OutputError, match=rf"{name}: expected a file name ending in \.npz"):
            sr.save_arrays(tmp_path / name, a=np.zeros(2))
    assert listing(tmp_path) == {}
    sr.save_arrays(tmp_path / "X.NPZ", a=np.zeros(2))
    assert np.load(tmp_path / "X.NPZ")["a"].tolist() == [0, 0]


@pytest.mark.parametrize("folder", [None, 5])
def test_write_stages_names_its_folder_parameter(folder):
    from softraster.scene import scene_from_dict

    with pytest.raises(sr.ParameterError) as error:
        S.write_stages(scene_from_dict({"mesh": {"builtin": "cube"}}), folder)
    assert error.value.parameter == "folder" and "folder path" in str(error.value)


@pytest.mark.parametrize("command", [["demo"], ["stages", "cube"], ["figures", "--no-progress"]])
def test_an_empty_out_says_the_folder_name_is_empty(command, capsys):
    assert main(command + ["--out", ""]) == 2
    err = capsys.readouterr().err
    assert "--out: the folder name is empty" in err and err.count("\n") == 1, err


def test_an_out_beside_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert main(["stages", "cube", "--out", str(tmp_path / "file")]) == 2
    assert "exists and is not a folder (--out)" in capsys.readouterr().err
    assert main(["demo", "--out", str(tmp_path / "file" / "sub")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert listing(tmp_path) == {"file": b"x"}


def test_render_names_the_file_pillow_cannot_write_before_rendering(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sr.Scene, "render", lambda *a, **k: pytest.fail("rendered"))
    target = tmp_path / "out.xbm"
    assert main(["render", "cube", "-o", str(target)]) == 2
    err = capsys.readouterr().err
    assert f"{target}: Pillow cannot write this image as XBM" in err, err
    assert listing(tmp_path) == {}


@pytest.mark.parametrize("flag, name, expected", [("--screenshot", "w.txt", ".png"), ("--state-out", "s.txt", ".json")])
def test_view_refuses_a_wrong_extension_before_the_window_opens(flag, name, expected, tmp_path, capsys):
    argv = ["view", "cube", "--screenshot", str(tmp_path / "w.png")] if flag != "--screenshot" else ["view", "cube"]
    assert main(argv + [flag, str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert f"{flag} {tmp_path / name}: expected a file name ending in {expected}" in err, err
    assert listing(tmp_path) == {}


def test_view_refuses_panels_out_over_a_file_and_names_twice(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert main(["view", "cube", "--screenshot", str(tmp_path / "w.png"), "--panels-out", str(tmp_path / "file")]) == 2
    assert "exists and is not a folder (--panels-out)" in capsys.readouterr().err
    (tmp_path / "panels").mkdir()
    assert main(["view", "cube", "--screenshot", str(tmp_path / "panels" / "gl.png"), "--panels-out",
                 str(tmp_path / "panels")]) == 2
    assert "named twice as an output" in capsys.readouterr().err
    assert listing(tmp_path) == {"file": b"x", "panels": None}


@pytest.mark.parametrize("call, error, start", [
    (lambda d: sr.save_png([[1, 2], [3]], d / "r.png"), sr.ParameterError, "color: expected a rectangular array"),
    (lambda d: image_io.save_image([[[1, 2, 3]], [[1, 2]]], d / "r.tga"), sr.ParameterError,
     "color: expected a rectangular array"),
    (lambda d: image_io.to_unorm8([[1, 2], [3]]), sr.ParameterError, "color: expected a rectangular array"),
    (lambda d: sr.save_png(np.zeros((2, 2, 4)), d / "o.png", outputs="x"), sr.ParameterError,
     "outputs: expected an OutputSet"),
    (lambda d: image_io.save_image(np.zeros((2, 2, 4)), d / "o.png", outputs=5), sr.ParameterError,
     "outputs: expected an OutputSet"),
    (lambda d: sr.save_arrays(d / "o.npz", outputs=True, a=np.zeros(2)), sr.ParameterError,
     "outputs: expected an OutputSet"),
    (lambda d: sr.save_arrays(d / "e.npz"), sr.ParameterError, "arrays: expected at least one array"),
    (lambda d: image_io.npz_bytes(None), sr.ParameterError, "arrays: expected a dict"),
    (lambda d: image_io.image_bytes(np.zeros((2, 2, 4)), 5), sr.ParameterError, "format: expected a Pillow image"),
    (lambda d: image_io.write_temporary(str(d / "t"), 5), sr.ParameterError, "data: expected the file's contents"),
    (lambda d: OutputSet().write(d / "t", None), sr.ParameterError, "data: expected the file's contents"),
    (lambda d: OutputSet().add_all("abc"), sr.ParameterError, "paths: expected a list of output paths"),
    (lambda d: OutputSet().add_all(None), sr.ParameterError, "paths: expected a list of output paths"),
    (lambda d: image_io.check_extension(None, ".npz", "x"), sr.OutputError, "output: expected a file path"),
    (lambda d: image_io.atomic_write(d / "a", "r").__enter__(), sr.ParameterError, "mode: expected 'wb' or 'w'"),
])
def test_image_io_refuses_bad_arguments_by_name_and_writes_nothing(call, error, start, tmp_path):
    """Each was a bare ValueError, AttributeError or TypeError (a ragged list, an outputs= of the wrong
    type), or a silent wrong result: an empty .npz, 'abc' declared as the outputs a, b and c, a file
    opened for reading by atomic_write."""
    with pytest.raises(error) as caught:
        call(tmp_path)
    assert str(caught.value).startswith(start), str(caught.value)
    assert listing(tmp_path) == {}


@pytest.mark.parametrize("name, limit", [("w.tga", "65535"), ("w.gif", "65535"), ("w.jpg", "65500"),
                                         ("w.webp", "16383"), ("w.pcx", "65534")])
def test_an_image_beyond_its_format_size_limit_is_refused_with_the_limit(name, limit, tmp_path):
    """A TGA or GIF 70000 pixels wide was an OverflowError from Pillow; a JPEG one printed libjpeg's
    message on stderr and said only that Pillow cannot write it."""
    with pytest.raises(sr.OutputError, match=rf"{name}: \w+ images are at most {limit} pixels wide") as caught:
        image_io.save_image(np.zeros((1, 70000, 3), np.uint8), tmp_path / name)
    assert "this one is 70000x1" in str(caught.value)
    assert listing(tmp_path) == {}
    sr.save_png(np.zeros((1, 70000, 3), np.uint8), tmp_path / "w.png")  # PNG has no such limit
    assert read_png(tmp_path / "w.png").shape == (1, 70000, 3)


def test_an_icon_format_that_would_rescale_the_image_is_refused(tmp_path, capsys):
    """ICO stored a 64x48 render as 48x36 (and any over 256 as 256), ICNS any as 1024x1024: silently."""
    with pytest.raises(sr.OutputError, match=r"i\.ico: Pillow's ICO writer would store this 64x48 image as 48x36"):
        image_io.save_image(np.zeros((48, 64, 4)), tmp_path / "i.ico")
    assert main(["render", "cube", "--size", "64x48", "-o", str(tmp_path / "r.icns")]) == 2
    err = capsys.readouterr().err
    assert "r.icns: Pillow's ICNS writer would store this 64x48 image as 1024x1024" in err and "Traceback" not in err
    assert listing(tmp_path) == {}
    image_io.save_image(np.zeros((32, 32, 4)), tmp_path / "i.ico")  # an icon size: kept as it is
    assert read_png(tmp_path / "i.ico").shape[:2] == (32, 32)
