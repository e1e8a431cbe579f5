"""Fuzzing (issue 13): random bytes and token soups as scene TOML and as OBJ / PLY / STL text,
through the command line (in-process, softraster.cli.main) and the API. Only softraster errors
may come out, exit statuses are 0, 1 or 2, numpy warns nothing, and no output is left
half-written (an image that exists is complete; no temporary file remains)."""

from __future__ import annotations

import os
import pathlib
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import softraster as sr
from softraster.cli import main
from softraster.image_io import read_png
from softraster.scene import load_scene

FUZZ = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

SCENE_TOKENS = ["[mesh]", "builtin", "file", "=", '"cube"', '"icosphere"', '"torus"', '"plane"', '"nowhere.obj"',
                "subdivisions", "radius", "normalize", "true", "false", "[camera]", "eye", "target", "up", "near", "far",
                "fov_y", "[model]", "translate", "rotate_deg", "scale", "[[light]]", "position", "color", "[material]",
                "shininess", "shading", '"phong"', '"flat"', '"bogus"', "cull", '"back"', "size", "[8, 8]", "[0, 8]",
                "[1, 2, 3]", "[0, 0, 5]", "0", "1", "-1", "2", "0.5", "1e308", "-1e308", "nan", "inf", "180", '"',
                "[", "]", "{", "}", ",", ".", "\n", "\n", " ", "#", "[figure]", "panels", "sweep", "title", "name",
                "\ufeff", "é", "\\u0000"]
MESH_TOKENS = ["v", "vn", "vt", "f", "o", "g", "1", "2", "3", "4", "-1", "0", "0.5", "1e30", "-1e300", "nan", "inf",
               "1/1/1", "2//2", "3/3", "/", "\n", "\n", " ", "#", "ply", "format", "ascii", "1.0", "binary_little_endian",
               "element", "vertex", "face", "property", "float", "x", "y", "z", "list", "uchar", "int", "vertex_indices",
               "end_header", "solid", "facet", "normal", "outer", "loop", "endloop", "endfacet", "endsolid", "é"]


def soup(tokens):
    return st.lists(st.sampled_from(tokens), max_size=60).map(" ".join).map(str.encode)


def scene_bytes():
    prefix = st.sampled_from([b"", b'[mesh]\nbuiltin = "cube"\n', b'size = [8, 8]\n[mesh]\nbuiltin = "plane"\n'])
    return st.tuples(prefix, st.one_of(st.binary(max_size=200), soup(SCENE_TOKENS))).map(b"".join)


def mesh_bytes():
    prefix = st.sampled_from([b"", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", b"ply\nformat ascii 1.0\n", b"solid x\n"])
    return st.tuples(prefix, st.one_of(st.binary(max_size=200), soup(MESH_TOKENS))).map(b"".join)


def run_cli(argv) -> int:
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # numpy's overflow / invalid warnings must not leak
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        status = main(argv)
    assert status in (0, 1, 2)
    return status


def check_outputs(folder: pathlib.Path, image: pathlib.Path, status: int) -> None:
    leftovers = [name for name in os.listdir(folder) if name.startswith(".tmp-")]
    assert not leftovers, leftovers
    if image.exists():
        assert status == 0
        read_png(image)  # complete and readable
    else:
        assert status != 0


@FUZZ
@given(data=scene_bytes())
def test_random_scene_files_through_the_cli(data, tmp_path_factory, capsys):
    folder = tmp_path_factory.mktemp("scene")
    scene = folder / "fuzz.toml"
    scene.write_bytes(data)
    image = folder / "out.png"
    status = run_cli(["render", str(scene), "-o", str(image), "--size", "8x8", "--no-progress"])
    check_outputs(folder, image, status)
    assert status in (0, 2)
    capsys.readouterr()


@FUZZ
@given(data=scene_bytes())
def test_random_scene_files_through_the_api(data, tmp_path_factory):
    folder = tmp_path_factory.mktemp("scene_api")
    scene = folder / "fuzz.toml"
    scene.write_bytes(data)
    try:
        loaded = load_scene(scene)
    except sr.SoftrasterError:
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        warnings.simplefilter("error", RuntimeWarning)
        loaded.replace(size=(8, 8)).render()


@pytest.mark.parametrize("extension", [".obj", ".ply", ".stl"])
def test_random_mesh_files(extension, tmp_path_factory, capsys):
    @FUZZ
    @given(data=mesh_bytes())
    def run(data):
        folder = tmp_path_factory.mktemp("mesh")
        path = folder / f"fuzz{extension}"
        path.write_bytes(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sr.SoftrasterWarning)  # the file's oddities, said in softraster's words
            warnings.simplefilter("error", RuntimeWarning)  # numpy's own warnings must not leak (a traceback here)
            try:
                sr.load_mesh(path)
            except sr.SoftrasterError:
                pass
        image = folder / "out.png"
        status = run_cli(["render", str(path), "-o", str(image), "--size", "8x8", "--no-progress"])
        check_outputs(folder, image, status)
        assert status in (0, 2)
        capsys.readouterr()

    run()
