"""Figures: every figure of scenes/ as a contact sheet with the expected panels, each panel
checked against what the report's figure shows (closed-form expectations, not our output)."""

from __future__ import annotations

import io
import math
import os
import pathlib
import textwrap
import warnings

import numpy as np
import pytest

import softraster as sr
from helpers import refused
from softraster.cli import main
from softraster.commands.demo import demo_scene_path
from softraster.figures import (
    contact_sheet,
    find_figures,
    load_figure,
    render_figure,
    select_figures,
    sweep_label,
)
from softraster.image_io import read_png, to_unorm8
from softraster.progress import ProgressBar

REPO = pathlib.Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"

#: figure file -> number of panels
EXPECTED_PANELS = {
    "blinn_phong": 4,
    "fig01_aspect": 4,
    "fig02_fov": 5,
    "fig03_near": 5,
    "fig04_far": 5,
    "fig07_zbuffer": 5,
    "fig08_linear_zbuffer": 5,
    "fig09_linear_zbuffer_transform": 5,
    "fig10_monkey_shading": 3,
    "fig11_cow_shading": 3,
    "lowpoly_shading": 3,
    "zfight_decal": 3,
    "zfight_planes": 3,
}

_CACHE: dict = {}


def rendered(name):
    """(figure, sheet, panel images) of scenes/<name>.toml, rendered once per test session;
    skipped when the figure's mesh (../shared/meshes) is not available."""
    if name not in _CACHE:
        try:
            figure = load_figure(SCENES / f"{name}.toml")
        except sr.SceneError as error:
            if "not found; searched" in str(error):
                pytest.skip(f"mesh not available: {error}")
            raise
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", sr.SoftrasterWarning)
            sheet, images = render_figure(figure)
        _CACHE[name] = (figure, sheet, images)
        _WARNED[name] = [str(w.message) for w in caught]
    return _CACHE[name]


#: figure name -> the SoftrasterWarnings its render said (rendered()).
_WARNED: dict = {}


def covered(figure, index):
    """Coverage mask of a panel (from the panel's framebuffer); a panel that covers nothing must
    say so (the SoftrasterWarning "nothing covered"), one that covers a pixel must not."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", sr.SoftrasterWarning)
        coverage = figure.panels[index].scene.render().coverage
    said_empty = any("nothing covered" in str(w.message) for w in caught)
    assert said_empty == (not coverage.any()), [str(w.message) for w in caught]
    return coverage


def test_find_figures_lists_exactly_the_figure_files():
    names = [pathlib.Path(p).stem for p in find_figures(SCENES)]
    assert names == sorted(EXPECTED_PANELS)


@pytest.mark.parametrize("name", sorted(EXPECTED_PANELS))
def test_contact_sheet_has_the_expected_panels(name):
    figure, sheet, images = rendered(name)
    assert len(figure.panels) == len(sheet.boxes) == len(images) == EXPECTED_PANELS[name]
    assert len({p.label for p in figure.panels}) == len(figure.panels), "every panel says what changes"
    height, width = sheet.image.shape[:2]
    assert sheet.image.dtype == np.uint8 and sheet.image.shape[2] == 3
    for panel, box, image in zip(figure.panels, sheet.boxes, images):
        x0, y0, x1, y1 = box
        assert (x1 - x0, y1 - y0) == panel.scene.size
        assert 0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height
        assert np.array_equal(sheet.image[y0:y1, x0:x1], image)
        # the label is drawn under the panel: dark text pixels on the white sheet
        under = sheet.image[y1 + 1 : y1 + 16, x0:x1]
        assert (under < 128).any()
    # a panel that covers nothing is named in a warning (by its label), and only such a panel
    empty = {panel.label for panel, image in zip(figure.panels, images) if (image == image[0, 0]).all()}
    named = {panel.label for panel in figure.panels
             if any(f"panel {panel.label!r}" in message and "nothing covered" in message for message in _WARNED[name])}
    assert named == empty, (named, empty)
    # boxes do not overlap
    for i, a in enumerate(sheet.boxes):
        for b in sheet.boxes[i + 1 :]:
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]
    # the title is drawn above the panels
    assert (sheet.image[: min(b[1] for b in sheet.boxes)] < 128).any()
    # the panels differ from one another (the parameter changes something)
    for i in range(len(images)):
        for j in range(i + 1, len(images)):
            assert images[i].shape != images[j].shape or not np.array_equal(images[i], images[j]), (i, j)


def test_figure_rendering_is_deterministic():
    figure = load_figure(SCENES / "lowpoly_shading.toml")
    first, _ = render_figure(figure)
    second, _ = render_figure(load_figure(SCENES / "lowpoly_shading.toml"))
    assert np.array_equal(first.image, second.image) and first.boxes == second.boxes


def test_an_empty_panel_warns_naming_the_figure_and_panel_without_framing_advice():
    """The report's near-plane sweep ends in a panel whose near plane is past the monkey: the
    warning names the figure and the panel and says why, without render's --fit advice (figures
    has no --fit), once; the panels that show the monkey warn nothing."""
    figure = load_figure(SCENES / "fig03_near.toml", (48, 36))
    with pytest.warns(sr.SoftrasterWarning) as record:
        render_figure(figure)
    messages = [str(w.message) for w in record if issubclass(w.category, sr.SoftrasterWarning)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        empty = [p.label for p in figure.panels if not p.scene.render().coverage.any()]
    assert len(messages) == len(empty) == 1
    assert messages[0].startswith(f"fig03_near, panel '{empty[0]}': mesh 'suzanne.obj': nothing covered")
    assert "lie between the camera and the near plane" in messages[0] and "--fit" not in messages[0]


# --- each figure shows what the report's figure shows -------------------------------------------


@pytest.mark.parametrize("name, mesh", [("fig10_monkey_shading", "suzanne.obj"), ("fig11_cow_shading", "spot_triangulated.obj")])
def test_shading_figures_are_gouraud_phong_flat_under_the_report_light(name, mesh):
    figure, _, images = rendered(name)
    assert [p.scene.shading for p in figure.panels] == ["gouraud", "phong", "flat"]
    for panel in figure.panels:
        assert [l.position for l in panel.scene.lights] == [(7.5, 5.0, 4.5)]
        assert panel.scene.mesh_spec.file == mesh and panel.scene.mesh_spec.normalize
    # same silhouette, different shading
    masks = [covered(figure, i) for i in range(3)]
    assert np.array_equal(masks[0], masks[1]) and np.array_equal(masks[1], masks[2])
    assert masks[0].mean() > 0.15
    # flat: constant inside each triangle, jumps across triangle edges (the report's
    # "discontinuous surface"); Gouraud and Phong are continuous across the edges
    flat_within, flat_across = _edge_jumps(figure, 2, images[2])
    assert flat_within == 0.0
    for index in (0, 1):
        within, across = _edge_jumps(figure, index, images[index])
        assert within > 0.5 and flat_across > 2 * across


def _edge_jumps(figure, index, image):
    """Mean |difference| of horizontally neighbouring pixels of the same triangle, and of
    different triangles at nearly the same depth (an edge of the surface, not a silhouette)."""
    fb = figure.panels[index].scene.render()
    ids = fb.triangle_id
    distance = sr.depth.linearize(fb.depth.astype(np.float64), 1.5, 20.0)
    both = (ids[:, 1:] >= 0) & (ids[:, :-1] >= 0)
    same = both & (ids[:, 1:] == ids[:, :-1])
    across = both & ~same & (np.abs(np.diff(distance, axis=1)) < 0.02)
    jump = np.abs(np.diff(image[..., 0].astype(int), axis=1))
    assert same.sum() > 1000 and across.sum() > 1000
    return jump[same].mean(), jump[across].mean()


def test_lowpoly_figure_phong_keeps_the_highlight_gouraud_misses():
    figure, _, images = rendered("lowpoly_shading")
    gouraud, phong, flat = (image[..., :3].astype(int).sum(axis=2) for image in images)
    assert phong.max() > gouraud.max() + 150


def _window_depth(d, n=1.5, f=20.0):
    return f / (f - n) * (1.0 - n / d)  # (z_ndc + 1) / 2 of a point at distance d, by hand


@pytest.mark.parametrize("name, shading", [("fig07_zbuffer", "depth"), ("fig08_linear_zbuffer", "linear_depth")])
def test_depth_figures_move_the_object_away_with_near_1_5_and_far_20(name, shading):
    figure, _, images = rendered(name)
    distances = [p.scene.camera.eye[2] for p in figure.panels]
    assert distances == sorted(distances) and len(distances) >= 4
    medians = []
    for index, (panel, image) in enumerate(zip(figure.panels, images)):
        assert panel.scene.shading == shading
        assert (panel.scene.camera.near, panel.scene.camera.far) == (1.5, 20.0)
        gray = image[..., 0][covered(figure, index)] / 255.0
        d = distances[index]  # the monkey (normalised: within radius 1) lies at distances d +- 1
        low, high = (_window_depth(d - 1), _window_depth(d + 1)) if shading == "depth" else ((d - 1) / 20, (d + 1) / 20)
        assert low - 0.01 <= np.median(gray) <= high + 0.01, (d, np.median(gray), low, high)
        medians.append(np.median(gray))
    assert medians == sorted(medians)
    change_far = medians[-1] - medians[-2]  # 12 -> 18
    if shading == "depth":  # the report: far away, moving the object hardly changes the Z-buffer
        assert change_far < 0.06 and medians[1] - medians[0] > 0.15
    else:  # the Z'-buffer changes smoothly with distance
        assert change_far > 0.25


def test_fig9_linear_depth_is_consistent_with_the_model_transform():
    """Z'-buffer gray = (eye z - world z) / far at every pixel, world z from the mesh through the
    panel's own model matrix: closer parts darker, whatever the scale and rotation."""
    figure, _, images = rendered("fig09_linear_zbuffer_transform")
    scales = [p.scene.model_params["scale"] for p in figure.panels]
    assert all(s != 1.0 for s in scales)
    assert len({p.scene.model_params["rotate_deg"] for p in figure.panels}) == len(figure.panels)
    for panel in figure.panels:
        scene = panel.scene
        fb = scene.render()
        mask = fb.coverage
        world = (np.c_[scene.mesh.positions, np.ones(scene.mesh.vertex_count)] @ scene.model.T)[:, :3]
        corners = world[scene.mesh.faces[fb.triangle_id[mask]]]  # (N, 3, 3)
        point = np.einsum("nk,nkc->nc", fb.bary[mask].astype(np.float64), corners)
        expected = (scene.camera.eye[2] - point[:, 2]) / scene.camera.far
        np.testing.assert_allclose(fb.color[mask][:, 0], expected, atol=2e-4)


def _extent(mask):
    rows, columns = np.nonzero(mask)
    return rows.max() - rows.min() + 1, columns.max() - columns.min() + 1


def test_fig1_aspect_changes_the_window_not_the_shape():
    figure, _, _ = rendered("fig01_aspect")
    sizes = [p.scene.size for p in figure.panels]
    assert len({h for _, h in sizes}) == 1 and [w for w, _ in sizes] == sorted((w for w, _ in sizes), reverse=True)
    extents = [_extent(covered(figure, i)) for i in range(len(sizes))]
    assert len({h for h, _ in extents}) == 1  # the same height in every window: no squish
    assert extents[0][1] == extents[1][1]  # and the same width where it fits


def test_fig2_fov_zooms_as_one_over_tan():
    figure, _, _ = rendered("fig02_fov")
    fovs = [p.scene.camera.fov_y for p in figure.panels]
    assert fovs == sorted(fovs)
    heights = [_extent(covered(figure, i))[0] for i in range(len(fovs))]
    for fov, height in zip(fovs[1:], heights[1:]):  # (the first panel may be cut by the window)
        predicted = heights[-1] * math.tan(math.radians(fovs[-1]) / 2) / math.tan(math.radians(fov) / 2)
        assert abs(height - predicted) <= 0.05 * predicted + 2


@pytest.mark.parametrize("name, key", [("fig03_near", "near"), ("fig04_far", "far")])
def test_fig3_fig4_clipping_planes_eat_the_object(name, key):
    figure, _, _ = rendered(name)
    values = [getattr(p.scene.camera, key) for p in figure.panels]
    assert values == (sorted(values) if key == "near" else sorted(values, reverse=True))
    coverage = [int(covered(figure, i).sum()) for i in range(len(values))]
    assert coverage[0] > 0.15 * 256 * 256
    assert all(a > b for a, b in zip(coverage, coverage[1:]))
    assert coverage[-1] == 0  # completely clipped away


# --- layout and sizes ---------------------------------------------------------------------------------


def test_contact_sheet_layout_of_mixed_sizes():
    images = [np.full((30, 40, 3), 10 * i, np.uint8) for i in range(1, 6)]
    images[1] = np.full((50, 20, 3), 99, np.uint8)
    sheet = contact_sheet(images, [f"panel {i}" for i in range(5)], "Title", "Caption text " * 20, columns=3)
    assert len(sheet.boxes) == 5
    (a, b, c, d, e) = sheet.boxes
    assert a[1] == c[1] and d[1] == e[1] and d[1] > a[3]  # two rows
    assert d[0] < e[0] and a[2] <= b[0] and b[2] <= c[0]
    for image, (x0, y0, x1, y1) in zip(images, sheet.boxes):
        assert np.array_equal(sheet.image[y0:y1, x0:x1], image)
    # the caption is wrapped to the sheet's width: several lines of text below the grid
    below = sheet.image[max(box[3] for box in sheet.boxes) + 20 :]
    text_rows = np.flatnonzero((below < 128).any(axis=(1, 2)))
    assert text_rows.size and text_rows.max() - text_rows.min() > 20


def test_size_option_scales_an_aspect_sweep(tmp_path):
    path = tmp_path / "aspect.toml"
    path.write_text(textwrap.dedent("""
        size = [200, 100]
        [mesh]
        builtin = "icosphere"
        [figure]
        sweep = { parameter = "size", values = [[200, 100], [100, 100]] }
    """))
    figure = load_figure(path, size=(80, 40))
    assert [p.scene.size for p in figure.panels] == [(80, 40), (40, 40)]
    assert [p.label for p in figure.panels] == ["size 80x40 (aspect 2)", "size 40x40 (aspect 1)"]  # the sizes drawn
    other = load_figure(SCENES / "lowpoly_shading.toml", size=(50, 30))
    assert {p.scene.size for p in other.panels} == {(50, 30)}


def test_panels_times_sweep_is_a_grid():
    figure = load_figure(SCENES / "blinn_phong.toml")
    assert figure.columns == 2 and figure.rows == 2
    assert [(p.scene.material.shininess, p.scene.material.model) for p in figure.panels] == [
        (8.0, "phong"), (8.0, "blinn_phong"), (64.0, "phong"), (64.0, "blinn_phong")]
    assert figure.panels[0].label == "n = 8, phong"


def test_labels():
    assert sweep_label("camera.fov_y", 30.0, None) == "camera.fov_y = 30"
    assert sweep_label("camera.eye", [0, 0, 2.5], "distance {value[2]:g}") == "distance 2.5"
    assert sweep_label("size", [384, 256], None) == "size 384x256 (aspect 1.5)"


def test_select_figures():
    paths = find_figures(SCENES)
    assert [pathlib.Path(p).stem for p in select_figures(paths, ["fig10"])] == ["fig10_monkey_shading"]
    assert len(select_figures(paths, ["fig0"])) == 7
    assert [pathlib.Path(p).stem for p in select_figures(paths, ["fig11,lowpoly_shading"])] == [
        "fig11_cow_shading", "lowpoly_shading"]
    with pytest.raises(sr.SceneError, match="did you mean"):
        select_figures(paths, ["lowpoly_shadng"])


def test_progress_bar():
    log = io.StringIO()
    bar = ProgressBar(4, stream=log, width=8, label="figures")
    bar.step("a")
    bar.step("b")
    assert log.getvalue().splitlines() == ["figures [##------] 1/4  a", "figures [####----] 2/4  b"]

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    bar = ProgressBar(2, stream=term, width=4)
    bar.step("x")
    bar.step("y")
    bar.close()
    # on a terminal the bar is tqdm's, redrawn in place: carriage returns, each step's text, one final newline
    shown = term.getvalue()
    assert shown.startswith("\r") and shown.count("\n") == 1 and shown.endswith("\n")
    assert "1/2" in shown and "x]" in shown and "2/2" in shown and shown.rstrip().endswith("y]")
    quiet = io.StringIO()
    ProgressBar(3, stream=quiet, enabled=False).step("z")
    assert quiet.getvalue() == ""


# --- the commands --------------------------------------------------------------------------------------


def test_figures_help(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["figures", "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for option in ("--out", "--only", "--size", "--scenes", "--panels"):
        assert option in out


def test_figures_command_writes_labelled_sheets(tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["figures", "--out", str(out), "--only", "lowpoly,blinn", "--size", "96x96", "--panels"]) == 0
    captured = capsys.readouterr()
    assert "figures [" in captured.err and "7/7" in captured.err
    sheet = read_png(out / "lowpoly_shading.png")
    figure = load_figure(SCENES / "lowpoly_shading.toml", size=(96, 96))
    expected, _ = render_figure(figure)
    assert np.array_equal(sheet, expected.image)
    # independent of render_figure: each panel of the written sheet is sr.render of the scene the
    # file describes (built here in code), through GL's unorm8 conversion
    mesh = sr.primitives.icosphere(1)
    camera = sr.Camera(eye=(0.0, 0.0, 3.5), fov_y=45.0, near=1.5, far=20.0)
    light = sr.PointLight(position=(7.5, 5.0, 4.5))
    material = sr.Material(ambient=0.1, diffuse=(0.25, 0.45, 0.8), specular=0.6, shininess=48.0)
    for (x0, y0, x1, y1), shading in zip(expected.boxes, ("gouraud", "phong", "flat")):
        direct = sr.render(mesh, camera, (96, 96), shading, light=light, material=material)
        np.testing.assert_array_equal(sheet[y0:y1, x0:x1], to_unorm8(direct.color)[..., :3])
        panel = sheet[y0:y1, x0:x1].astype(np.int64)
        # a known property: the sphere (circumradius 1 at distance 3.5, fov 45) covers no pixel
        # centre farther than 48 tan(asin(1 / 3.5)) / tan(22.5 deg) = 34.6 px from the centre
        rows, columns = np.mgrid[0:96, 0:96] + 0.5
        outside = np.hypot(rows - 48, columns - 48) > 34.6
        assert (panel[outside] == 0).all() and panel[48, 48].sum() > 0
        if shading == "flat":  # one colour per visible face: at most the 80 faces, at least a dozen
            colours = {tuple(c) for c in panel[~outside & (panel.sum(axis=-1) > 0)]}
            assert 12 <= len(colours) <= 80
    names = sorted(os.listdir(out))
    assert "blinn_phong.png" in names and "lowpoly_shading_02_phong.png" in names
    assert not [n for n in names if n.startswith(".tmp")]  # atomic writes leave nothing behind
    assert str(out / "lowpoly_shading.png") in captured.out


def test_figures_command_errors(tmp_path, capsys):
    assert main(["figures", "--out", str(tmp_path), "--only", "fig99"]) == 2
    assert "no figure named 'fig99'" in capsys.readouterr().err
    bad = tmp_path / "scenes"
    bad.mkdir()
    (bad / "a.toml").write_text('[mesh]\nfile = "absent.obj"\n[figure]\npanels = [{}]\n')
    (bad / "b.toml").write_text('[mesh]\nbuiltin = "cube"\n[figure]\npanels = [{ shadin = "flat" }]\n')
    assert main(["figures", "--out", str(tmp_path / "o"), "--scenes", str(bad), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "2 figure(s)" in err and "absent.obj" in err and "searched" in err and "shadin" in err
    assert not (tmp_path / "o").exists()  # nothing rendered or written


def test_figures_list(capsys):
    assert main(["figures", "--out", "unused", "--list", "--only", "blinn"]) == 0
    out = capsys.readouterr().out
    assert "blinn_phong:" in out and out.count("[phong, 224x224]") == 4


def test_demo_needs_nothing_outside_the_package(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SOFTRASTER_MESH_PATH", str(tmp_path / "no_meshes_here"))
    monkeypatch.chdir(tmp_path)
    assert pathlib.Path(demo_scene_path()).is_file()
    assert main(["demo", "--out", "demo", "--size", "48x48", "--no-progress"]) == 0
    printed = capsys.readouterr().out.split()
    assert len(printed) == 13 and printed[-1].endswith("demo.png")
    for path in printed:
        assert os.path.isfile(path)
    shadings = {p.scene.shading for p in load_figure(demo_scene_path()).panels}
    assert shadings == set(sr.shading_names()) and len(shadings) == 6
    meshes = {p.scene.mesh_spec.builtin for p in load_figure(demo_scene_path()).panels}
    assert meshes == {"torus", "icosphere"}
    panel = read_png(printed[3])
    assert panel.shape[:2] == (48, 48)
    sheet = read_png(printed[-1])
    assert sheet.shape[1] > 6 * 48


def test_demo_help(capsys):
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    assert "--out" in capsys.readouterr().out


# --- bad arguments -------------------------------------------------------------------------------

_IMAGE = np.zeros((4, 4, 3), np.uint8)


@pytest.mark.parametrize("call, error, start", [
    (lambda F: F.contact_sheet(None, None), sr.ParameterError, "images: expected a list of images"),
    (lambda F: F.contact_sheet([], []), sr.ParameterError, "images: expected at least one image"),
    (lambda F: F.contact_sheet([_IMAGE], None), sr.ParameterError, "labels: expected a list of 1 caption(s)"),
    (lambda F: F.contact_sheet([_IMAGE, _IMAGE], "ab"), sr.ParameterError, "labels: expected a list of 2 caption(s)"),
    (lambda F: F.contact_sheet([_IMAGE], [5]), sr.ParameterError, "labels: expected a list of 1 caption(s)"),
    (lambda F: F.contact_sheet([_IMAGE], ["a"], title=None), sr.ParameterError, "title: expected a text"),
    (lambda F: F.contact_sheet([_IMAGE], ["a"], caption=5), sr.ParameterError, "caption: expected a text"),
    (lambda F: F.contact_sheet([_IMAGE], ["a"], columns=-1), sr.ParameterError, "columns: expected a whole number"),
    (lambda F: F.contact_sheet([_IMAGE] * 2, ["a", "b"], columns=1.5), sr.ParameterError, "columns: expected a whole"),
    (lambda F: F.contact_sheet([np.full((4, 4, 3), np.nan)], ["a"]), sr.ParameterError,
     "images[0]: expected an (H, W, 3), (H, W, 4) or (H, W) image of 8-bit values"),
    (lambda F: F.contact_sheet([_IMAGE, np.full((4, 4, 3), 0.5)], ["a", "b"]), sr.ParameterError,
     "images[1]: expected an (H, W, 3)"),
    (lambda F: F.contact_sheet([np.full((4, 4, 3), 300)], ["a"]), sr.ParameterError, "images[0]: expected"),
    (lambda F: F.contact_sheet([np.zeros((4, 4, 5), np.uint8)], ["a"]), sr.ParameterError, "images[0]: expected"),
    (lambda F: F.contact_sheet([np.zeros(4)], ["a"]), sr.ParameterError, "images[0]: expected"),
    (lambda F: F.contact_sheet([[[1, 2], [3]]], ["a"]), sr.ParameterError, "images[0]: expected"),
    (lambda F: F.contact_sheet(["abc"], ["a"]), sr.ParameterError, "images[0]: expected"),
    (lambda F: F.sweep_label(None, 1, None), sr.ParameterError, "parameter: expected"),
    (lambda F: F.sweep_label("fov", 1, "{nope}"), sr.ParameterError, "template: expected a format string"),
    (lambda F: F.sweep_label("fov", 1, "{"), sr.ParameterError, "template: expected a format string"),
    (lambda F: F.sweep_label("fov", 1, 5), sr.ParameterError, "template: expected a format string"),
    (lambda F: F.panel_label(None), sr.ParameterError, "override: expected a dict"),
    (lambda F: F.panel_label({"label": 5}), sr.ParameterError, "label: expected the panel's caption (str)"),
    (lambda F: F.list_scene_files(None), sr.SceneError, "scenes folder: expected a file path"),
    (lambda F: F.list_scene_files(""), sr.SceneError, "scenes folder: expected a file path"),
    (lambda F: F.list_scene_files(SCENES / "nosuchfolder"), sr.SceneError, f"{SCENES / 'nosuchfolder'}: no such"),
    (lambda F: F.list_scene_files(SCENES / "blinn_phong.toml"), sr.SceneError, f"{SCENES / 'blinn_phong.toml'}: is a file"),
    (lambda F: F.find_figures(5), sr.SceneError, "scenes folder: expected a file path"),
    (lambda F: F.select_figures(None, ["fig10"]), sr.ParameterError, "paths: expected a list of figure file paths"),
    (lambda F: F.select_figures([5], ["fig10"]), sr.ParameterError, "paths: expected a list of figure file paths"),
    (lambda F: F.select_figures(find_figures(SCENES), [5]), sr.ParameterError, "only: expected figure names"),
    (lambda F: F.select_figures(find_figures(SCENES), [""]), sr.ParameterError, "only: expected a figure name"),
    (lambda F: F.select_figures(find_figures(SCENES), [" , "]), sr.ParameterError, "only: expected a figure name"),
    (lambda F: F.select_figures(find_figures(SCENES), []), sr.ParameterError, "only: expected a figure name"),
    (lambda F: F.close_figure_names(None, ["fig10"]), sr.ParameterError, "wanted: expected a figure name"),
    (lambda F: F.close_figure_names("fig", ["fig10"], -1), sr.ParameterError, "n: expected a whole number >= 1"),
    (lambda F: F.slug(None), sr.ParameterError, "text: expected a name or label (str)"),
    (lambda F: F.slug(b"ab"), sr.ParameterError, "text: expected a name or label (str)"),
    (lambda F: F.load_figure(None), sr.SceneError, "figure file: expected a file path"),
    (lambda F: F.figure_from_data(None, "x.toml"), sr.ParameterError, "data: expected the parsed TOML"),
    (lambda F: F.figure_from_data({}, None), sr.SceneError, "figure file: expected a file path"),
    (lambda F: F.figure_panel_data({}, {}), sr.ParameterError, "figure: expected a validated [figure] table"),
    (lambda F: F.panel_image(np.float32(0.5)), sr.ParameterError, "color: expected an (H, W, 4) or (H, W, 3)"),
    (lambda F: F.panel_image(np.zeros(3)), sr.ParameterError, "color: expected an (H, W, 4) or (H, W, 3)"),
    (lambda F: F.render_figure(None), sr.ParameterError, "figure: expected a softraster Figure"),
    (lambda F: F.render_panel(load_figure(SCENES / "blinn_phong.toml"), None), sr.ParameterError,
     "panel: expected a Panel"),
    (lambda F: F.figure_paths(None, "out"), sr.ParameterError, "figure: expected a softraster Figure"),
    (lambda F: F.zfight_boundary_overlay(_IMAGE, None), sr.ParameterError, "scene: expected a softraster Scene"),
    (lambda F: F.write_figure(load_figure(SCENES / "blinn_phong.toml"), "out", outputs="x"), sr.ParameterError,
     "outputs: expected an OutputSet"),
])
def test_figure_functions_refuse_bad_arguments_by_name(call, error, start):
    """Each was a TypeError, AttributeError, KeyError, IndexError or ValueError from inside, a numpy
    RuntimeWarning (NaN pixels), or a silent wrong result: 0.5 drawn as 0, 300 as 44, an (H, W)
    image broadcast across the colour channels, 'ab' as the labels 'a' and 'b', [''] selecting no
    figure, n = -1 dropping the best match."""
    from softraster import figures

    message = refused(lambda: call(figures), error=error)
    assert message.startswith(start), message


def test_contact_sheet_takes_gray_and_whole_number_images_as_8_bit():
    gray = np.arange(16, dtype=np.uint8).reshape(4, 4) * 10
    sheet = contact_sheet([gray, gray.astype(np.float64), np.dstack([gray] * 3).astype(np.int64)], ["", "", ""])
    for x0, y0, x1, y1 in sheet.boxes:
        assert np.array_equal(sheet.image[y0:y1, x0:x1], np.dstack([gray] * 3))
    from softraster.figures import format_value

    assert format_value(10**400) == str(10**400) and format_value(2.5) == "2.5"


@pytest.mark.parametrize("only", ["", ",", " "])
def test_figures_only_of_no_name_is_refused_naming_only(only, tmp_path, capsys):
    """--only '' selected nothing and said the scenes folder had no figure files."""
    assert main(["figures", "--only", only, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "--only: expected a figure name or prefix" in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


def test_figures_scenes_of_an_empty_name_is_refused(capsys):
    """--scenes '' listed the default scenes folder's figures."""
    assert main(["figures", "--scenes", "", "--list"]) == 2
    captured = capsys.readouterr()
    assert "--scenes: expected a folder of scene files" in captured.err and captured.out == "", captured


def test_a_scaled_aspect_sweep_labels_the_sizes_it_draws():
    """With --size, an aspect sweep's panels are scaled by the factors of the base size; their
    labels said the file's sizes (384x256, aspect 1.5) under panels of 96 x 48. Each label now
    names its panel's own size and aspect."""
    figure = load_figure(SCENES / "fig01_aspect.toml", (64, 48))
    for panel in figure.panels:
        width, height = panel.scene.size
        assert panel.label == f"size {width}x{height} (aspect {width / height:.3g})", panel.label
    assert [p.scene.size for p in figure.panels] == [(96, 48), (64, 48), (48, 48), (32, 48)]
    unscaled = load_figure(SCENES / "fig01_aspect.toml")
    assert [p.label for p in unscaled.panels][0] == "size 384x256 (aspect 1.5)"


@pytest.mark.parametrize("command", [["render", "-o", "{out}/x.png"], ["stages", "--out", "{out}/st"],
                                     ["explain", "--pixel", "1,1"]])
def test_a_figure_file_with_a_bad_panel_is_refused_by_every_command(tmp_path, capsys, command):
    """figures, compare and golden refused a figure file whose sweep sets near = -2 in a panel;
    render, stages and explain rendered its base scene as if nothing were wrong. Every command
    that takes the file refuses it, naming the panel."""
    path = tmp_path / "bad.toml"
    path.write_text(textwrap.dedent("""
        size = [16, 16]
        [mesh]
        builtin = "icosphere"
        [figure]
        sweep = { parameter = "camera.near", values = [1, -2] }
    """))
    argv = [command[0], str(path)] + [part.format(out=tmp_path) for part in command[1:]]
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert "panel #2 (camera.near = -2): near: expected a positive distance" in error and "Traceback" not in error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]  # nothing written


def test_the_zfight_overlay_is_refused_on_a_panel_of_one_mesh(tmp_path):
    """``overlay = "zfight_boundary"`` on a scene of one mesh drew nothing, without a word: it draws
    where two [[object]] tables may fight. Now the figure is refused, naming the panel; the
    repository's z-fight figures (two objects in every panel) load."""
    from softraster.figures import load_figure

    path = tmp_path / "ov.toml"
    path.write_text('size = [16, 16]\n[mesh]\nbuiltin = "cube"\n[figure]\ntitle = "t"\noverlay = "zfight_boundary"\n'
                    'panels = [{ label = "x" }]\n')
    with pytest.raises(sr.SceneError, match=r"ov\.toml: \[figure\] overlay = \"zfight_boundary\" draws the predicted "
                       r"z-fighting of two or more \[\[object\]\] tables; panel #1 has one mesh"):
        load_figure(str(path))
    scenes = pathlib.Path(__file__).resolve().parents[1] / "scenes"
    assert load_figure(str(scenes / "zfight_planes.toml")).overlay == "zfight_boundary"
