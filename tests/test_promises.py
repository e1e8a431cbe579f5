"""Promises of docstrings and docs that no other test held: found by planting bugs one at a time
(a third round of mutants; each test here fails on one of them). Each is checked against an
independent truth: the documented value, a decode by Pillow, a count of the arrays, tomllib."""

from __future__ import annotations

import inspect
import io
import json
import pathlib
import tomllib

import numpy as np
import pytest

import softraster as sr
from softraster.cli import main

REPO = pathlib.Path(__file__).resolve().parent.parent


def test_the_default_size_is_512_by_512_everywhere():
    from softraster.settings import RenderSettings

    assert inspect.signature(sr.render).parameters["size"].default == (512, 512)
    assert RenderSettings(sr.Camera()).size == (512, 512)


def test_a_version_is_the_packages_one():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert sr.__version__ == project["version"]


def test_the_default_depth_buffer_adds_no_info_entries():
    fb = sr.render(sr.primitives.icosphere(1), sr.Camera(), (8, 8), "depth")
    assert "depth_format" not in fb.info and "depth_mode" not in fb.info
    reversed_fb = sr.render(sr.primitives.icosphere(1), sr.Camera(), (8, 8), "depth", depth_mode="reversed")
    assert reversed_fb.info["depth_mode"] == "reversed" and reversed_fb.info["depth_format"] == "float32"


def test_an_rgb_background_in_a_scene_file_is_opaque(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('size = [8, 8]\nbackground = [0.2, 0.3, 0.4]\n[mesh]\nbuiltin = "icosphere"\n'
                    '[camera]\neye = [0.0, 0.0, 10.0]\n')
    scene = sr.load_scene(str(path))
    assert tuple(scene.background) == (0.2, 0.3, 0.4, 1.0)
    fb = scene.render()
    empty = ~fb.coverage
    assert empty.any() and fb.coverage.any() and (fb.color[empty][:, 3] == 1.0).all()


def test_a_normalized_built_in_mesh_is_not_the_cached_plain_one():
    from softraster.scene import MeshSpec, load_scene_mesh

    plain, _ = load_scene_mesh(MeshSpec(builtin="cube", parameters={"size": 3.0}), None)
    scaled, _ = load_scene_mesh(MeshSpec(builtin="cube", parameters={"size": 3.0}, normalize=True), None)
    assert np.abs(plain.positions).max() == pytest.approx(1.5)
    assert np.linalg.norm(scaled.positions, axis=1).max() == pytest.approx(1.0)


def test_render_json_counts_the_covered_pixels_and_keeps_the_planes_given(tmp_path, capsys):
    out = tmp_path / "x.png"
    assert main(["render", "icosphere:subdivisions=2", "--size", "40x30", "--near", "0.5", "--far", "9",
                 "-o", str(out), "--save-arrays", str(tmp_path / "a.npz"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    arrays = np.load(tmp_path / "a.npz")
    assert report["covered_pixels"] == int(np.count_nonzero(arrays["triangle_id"] >= 0)) > 0
    text = json.dumps(report)
    assert '"near": 0.5' in text and '"far": 9.0' in text


def test_a_gray_png_decodes_as_equal_rgb_and_read_png_keeps_la_and_palette_alpha(tmp_path):
    from PIL import Image

    from softraster.image_io import png_bytes, read_png

    gray = np.linspace(0.0, 1.0, 12).reshape(3, 4)
    decoded = np.asarray(Image.open(io.BytesIO(png_bytes(gray))))
    assert decoded.ndim == 3 and decoded.shape[2] in (3, 4)
    assert (decoded[..., 0] == decoded[..., 1]).all() and (decoded[..., 1] == decoded[..., 2]).all()
    assert decoded[..., 0].tolist() == np.rint(gray * 255).astype(int).tolist()
    la = np.zeros((2, 2, 2), np.uint8)
    la[..., 0], la[..., 1] = 200, [[0, 255], [128, 7]]
    Image.fromarray(la, "LA").save(tmp_path / "la.png")
    back = read_png(str(tmp_path / "la.png"))
    assert back.shape == (2, 2, 4) and back[..., 3].tolist() == [[0, 255], [128, 7]]
    palette = Image.new("P", (2, 1))
    palette.putpalette([10, 20, 30, 40, 50, 60] + [0] * 762)
    palette.putdata([0, 1])
    palette.info["transparency"] = 0
    palette.save(tmp_path / "p.png", transparency=0)
    back = read_png(str(tmp_path / "p.png"))
    assert back.shape == (1, 2, 4) and back[0, :, 3].tolist() == [0, 255]


def test_the_progress_bar_rounds_and_counts_as_its_docstring_says():
    from softraster.progress import ProgressBar

    bar = ProgressBar(7, stream=io.StringIO(), width=24, enabled=False)
    bar.step()
    assert bar.line().count("#") == round(24 / 7) == 3  # round, not floor
    bar = ProgressBar(12, stream=io.StringIO(), enabled=False)
    for _ in range(3):
        bar.step()
    assert " 3/12" in bar.line()
    for _ in range(20):
        bar.step()
    assert bar.count == 12  # never past the total


def test_softraster_threads_takes_the_largest_and_refuses_other_digits(monkeypatch):
    from softraster import workers

    monkeypatch.setenv("SOFTRASTER_THREADS", str(workers.THREADS_MAX))
    assert workers._default_threads() == (workers.THREADS_MAX, None)
    monkeypatch.setenv("SOFTRASTER_THREADS", "\u0662")  # an Arabic-Indic 2: a digit, not a whole number here
    threads, warning = workers._default_threads()
    assert threads == 1 and "SOFTRASTER_THREADS" in warning


def test_figures_only_prefers_a_whole_name_to_the_names_it_begins():
    from softraster.figures import select_figures

    assert select_figures(["a/fig1.toml", "a/fig10.toml"], "fig1") == ["a/fig1.toml"]
    assert select_figures(["a/fig1.toml", "a/fig10.toml"], "fig10") == ["a/fig10.toml"]


def test_a_face_with_every_w_zero_is_behind_the_camera_and_each_face_counts_once():
    from softraster.coverage import face_fates

    clip = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0],          # w = 0
                     [5.0, 0.0, 30.0, 1.0], [6.0, 0.0, 30.0, 1.0], [5.0, 1.0, 30.0, 1.0]],     # beyond far, right
                    np.float32)
    fates = face_fates(clip, np.array([[0, 1, 2], [3, 4, 5]]), (8, 8))
    assert fates["behind_camera"] == 1
    assert sum(count for reason, count in fates.items() if reason not in ("faces", "drawn")) + fates["drawn"] == 2


def test_a_non_finite_model_entry_is_named_by_its_row_and_column():
    model = np.eye(4)
    model[0, 3] = np.nan
    with pytest.raises(sr.ParameterError, match=r"model\[0\]\[3\]"):
        sr.render(sr.primitives.icosphere(1), sr.Camera(), (8, 8), model=model)


def test_json_output_turns_the_progress_bar_off(tmp_path, capsys):
    """A command asked for --json prints the JSON alone: no progress lines on stderr either (a
    script reading both streams gets nothing to filter); without --json, the bar is there."""
    scene = tmp_path / "s.toml"
    scene.write_text('size = [8, 8]\n[mesh]\nbuiltin = "icosphere"\n')
    assert main(["golden", "generate", str(scene), "--out", str(tmp_path / "g"), "--json"]) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)
    assert "golden [" not in captured.err and "#" not in captured.err
    assert main(["golden", "generate", str(scene), "--out", str(tmp_path / "h")]) == 0
    assert "[" in capsys.readouterr().err  # the plain bar of a stream that is not a terminal
