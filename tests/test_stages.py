"""``softraster stages`` and softraster.stages: the pictures come from the engine's stages and say
what the framebuffer says; the fill-rule marks are checked by an exact computation of their own."""

from __future__ import annotations

import os
from fractions import Fraction

import numpy as np
import pytest

import softraster as sr
from softraster import stages as S
from softraster.camera import Camera
from softraster.cli import main
from softraster.clipping import outcodes
from softraster.commands.common import scene_from_source
from softraster.mesh import Mesh
from softraster.scene import MeshSpec, Scene

pytest.importorskip("matplotlib")

SIZE = 32  # the exact-edge scene: a 32 x 32 frame, fov 90 at distance 1, so x_window = 16 x + 16


def window_mesh(corners_window, faces) -> Mesh:
    """A mesh in the plane z = 0 whose corners land on the given window positions (x, y) of the
    exact-edge scene (camera at z = 1, fov 90, SIZE x SIZE)."""
    xy = (np.asarray(corners_window, dtype=np.float64) - SIZE / 2) / (SIZE / 2)
    return Mesh(positions=np.column_stack([xy, np.zeros(len(xy))]), faces=np.asarray(faces), name="exact")


def exact_scene() -> Scene:
    """Corners on pixel centres (i + 0.5): a square of two triangles sharing a diagonal through
    centres, a triangle whose top edge (not inclusive) runs along a row of centres, and one whose
    left edge (inclusive) runs down a column of centres, and a triangle off every centre."""
    c = lambda i, j: (i + 0.5, j + 0.5)  # noqa: E731
    corners = [c(2, 2), c(12, 2), c(12, 12), c(2, 12),          # square, diagonal (2,2)-(12,12)
               c(16, 4), c(26, 10), c(22, 10),                  # top edge y = 10.5 from (26,10) to (22,10)
               c(16, 20), c(24, 16), c(24, 29),                 # right-facing triangle
               (4.3, 20.1), (10.7, 21.9), (6.2, 28.6)]           # off-grid
    faces = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]]
    mesh = window_mesh(corners, faces)
    camera = Camera(eye=(0.0, 0.0, 1.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_y=90.0, near=0.5, far=4.0)
    return Scene(mesh=mesh, mesh_spec=MeshSpec(builtin="exact"), camera=camera, size=(SIZE, SIZE), shading="phong",
                 name="exact")


def small_scene(source="icosphere:subdivisions=2", size=(48, 40), **camera) -> Scene:
    scene = scene_from_source(source).replace(size=size)
    return scene.replace(camera=scene.camera.replace(**camera)) if camera else scene


def on_boundary_pixels(frame: S.StageFrame) -> set:
    """Independently: image pixels (row, column) whose centre lies on the closed boundary of a
    rasterized triangle, with exact fractions on its snapped corners (pixel units)."""
    width, height = frame.size
    found = set()
    for corners in frame.triangles.fixed.tolist():
        (ax, ay), (bx, by), (cx, cy) = [(Fraction(x, 256), Fraction(y, 256)) for x, y in corners]
        area = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay)
        xs, ys = (ax, bx, cx), (ay, by, cy)
        for j in range(max(0, int(np.ceil(min(ys)))), min(height - 1, int(np.floor(max(ys)))) + 1):
            for i in range(max(0, int(np.ceil(min(xs)))), min(width - 1, int(np.floor(max(xs)))) + 1):
                lam = [((bx - i) * (cy - j) - (cx - i) * (by - j)) / area,
                       ((cx - i) * (ay - j) - (ax - i) * (cy - j)) / area,
                       ((ax - i) * (by - j) - (bx - i) * (ay - j)) / area]
                if min(lam) == 0:  # on an edge of the closed triangle (all >= 0, one is 0)
                    found.add((height - 1 - j, i))
    return found


@pytest.fixture(scope="module")
def exact_frame():
    return S.run_stages(exact_scene())


@pytest.mark.parametrize("make", [exact_scene, lambda: small_scene(),
                                  lambda: small_scene("torus", (40, 36), eye=(0.0, 0.6, 1.6), near=1.0),
                                  lambda: small_scene("cube", (36, 36)).replace(shading="flat", cull="back")])
def test_stage_chain_equals_render(make):
    """The chain run_stages runs is the engine's: its framebuffer is sr.render's, bit for bit."""
    scene = make()
    frame = S.run_stages(scene)
    expected = scene.render()
    for name, array in expected.arrays().items():
        np.testing.assert_array_equal(getattr(frame.framebuffer, name), array, err_msg=name)


def test_fill_rule_marks_are_the_centres_on_an_edge(exact_frame):
    marks = S.fill_rule_pixels(exact_frame)
    expected = on_boundary_pixels(exact_frame)
    assert len(expected) > 20  # the scene puts many centres on edges
    assert set(zip(*np.nonzero(marks))) == expected
    # both outcomes occur: the shared diagonal and the left edge drawn, the top edge left out
    coverage = S.coverage_image(exact_frame)
    colours = {tuple(coverage[r, c]) for r, c in expected}
    assert colours == {S.FILL_RULE_DRAWN_COLOR, S.FILL_RULE_LEFT_OUT_COLOR}
    # top edge of triangle 2, centres (22..26, 10): not drawn by triangle 2, nothing else there
    for i in range(22, 27):
        assert tuple(coverage[SIZE - 1 - 10, i]) == S.FILL_RULE_LEFT_OUT_COLOR
        assert exact_frame.framebuffer.triangle_id[SIZE - 1 - 10, i] == -1
    # the shared diagonal: each centre drawn exactly once, by one of the two triangles
    for k in range(3, 12):  # its inner centres (the corner (12, 12) is on the top and right edges)
        assert exact_frame.framebuffer.triangle_id[SIZE - 1 - k, k] in (0, 1)


@pytest.mark.parametrize("make", [lambda: small_scene(),
                                  lambda: small_scene("plane:segments_x=4,segments_y=4", (40, 40), eye=(0.0, 0.0, 4.0)),
                                  lambda: small_scene("torus", (40, 36), eye=(0.0, 0.6, 1.6), near=1.0)])
def test_fill_rule_marks_on_meshes(make):
    frame = S.run_stages(make())
    assert set(zip(*np.nonzero(S.fill_rule_pixels(frame)))) == on_boundary_pixels(frame)


def test_coverage_picture_counts_the_framebuffer_pixels(exact_frame, tmp_path):
    output = S.write_stages(exact_frame.scene, tmp_path)
    stage = next(s for s in output.stages if s.name == "coverage")
    picture = sr.read_png(os.path.join(tmp_path, stage.file_name))[..., :3]
    x0, y0, x1, y1 = stage.box
    pasted = picture[y0:y1, x0:x1]
    assert pasted.shape[:2] == (SIZE * stage.scale, SIZE * stage.scale)
    data = pasted[:: stage.scale, :: stage.scale]
    np.testing.assert_array_equal(data, stage.data)  # the file holds the frame's pixels exactly
    covered = np.isin(data.reshape(-1, 3).view([("", np.uint8)] * 3).ravel(),
                      np.array([S.COVERED_COLOR, S.FILL_RULE_DRAWN_COLOR], np.uint8).view([("", np.uint8)] * 3).ravel())
    covered = covered.reshape(SIZE, SIZE)
    np.testing.assert_array_equal(covered, exact_frame.framebuffer.triangle_id >= 0)
    assert covered.sum() == (exact_frame.framebuffer.triangle_id >= 0).sum() > 100


def test_pixel_pictures_hold_the_framebuffer(exact_frame):
    stages = {s.name: s for s in S.stage_pictures(exact_frame, (8, 20))}
    fb = exact_frame.framebuffer
    np.testing.assert_array_equal(stages["shaded"].data, sr.to_unorm8(fb.color)[..., :3])
    np.testing.assert_array_equal(stages["depth_raw"].data[..., 0], sr.to_unorm8(fb.depth))
    z_prime = sr.depth.linearize(fb.depth.astype(np.float64), 0.5, 4.0) / 4.0
    assert np.abs(stages["depth_linear"].data[..., 0].astype(int) - np.rint(z_prime * 255)).max() <= 1
    ids = stages["triangle_id"].data
    assert (ids[fb.triangle_id < 0] == 0).all() and (ids[fb.triangle_id >= 0].max(axis=1) > 0).all()
    for a in np.unique(fb.triangle_id[fb.triangle_id >= 0]):  # one colour per face, different faces differ
        assert len({tuple(c) for c in ids[fb.triangle_id == a]}) == 1
    assert len({tuple(c) for c in ids[fb.triangle_id >= 0]}) == np.unique(fb.triangle_id[fb.triangle_id >= 0]).size


def test_clip_status_of_faces():
    """Faces wholly inside the volume pass whole, faces wholly outside one plane are removed."""
    scene = small_scene("icosphere:subdivisions=2", (40, 40), eye=(0.0, 0.0, 1.6), near=1.0)
    frame = S.run_stages(scene)
    status = S.face_status(frame)
    codes = outcodes(frame.vertices.clip)[scene.mesh.faces]
    inside = (codes == 0).all(axis=1)
    outside = (codes[:, 0] & codes[:, 1] & codes[:, 2]) != 0
    assert inside.any() and outside.any() and (~inside & ~outside).any()
    assert (status[inside] == 0).all() and (status[outside] == 2).all()
    assert (status[~inside & ~outside] != 0).all()
    assert (status == 1).sum() == np.unique(frame.clipped.face[frame.clipped.piece]).size


def test_command_writes_every_picture(tmp_path, capsys):
    out = tmp_path / "stages"
    argv = ["stages", "icosphere:subdivisions=1", "--out", str(out), "--size", "40x30", "--pixel", "20,15"]
    assert main(argv) == 0
    names = [f"{n:02d}_{name}.png" for n, (name, _) in enumerate(S.STAGES, 1)] + ["contact_sheet.png"]
    assert sorted(os.listdir(out)) == sorted(names)
    for name in names:
        with open(out / name, "rb") as stream:
            assert stream.read(8) == b"\x89PNG\r\n\x1a\n"
        image = sr.read_png(out / name)
        assert image.ndim == 3 and min(image.shape[:2]) > 100
    assert "pixel 20,15" in capsys.readouterr().out
    first = (out / "03_coverage.png").read_bytes(), (out / "contact_sheet.png").read_bytes()
    assert main(argv) == 0  # deterministic: the same bytes again
    assert ((out / "03_coverage.png").read_bytes(), (out / "contact_sheet.png").read_bytes()) == first


@pytest.mark.parametrize("extra, needle", [
    (["--pixel", "40,3"], "pixel: expected X in [0, 39]"),
    (["--pixel=-1,3"], "pixel: expected X in [0, 39]"),
    (["--pixel", "-1,3"], "pixel: expected X in [0, 39]"),  # a negative list is a value, not an option
    (["--pixel", "3,-2.5"], "pixel"),
    (["--near", "-1"], "near"),
    (["--far", "0.5"], "far"),
    (["--shading", "glossy"], "shading"),
])
def test_bad_input_is_a_clear_error(tmp_path, capsys, extra, needle):
    out = tmp_path / "never"
    code = main(["stages", "icosphere:subdivisions=1", "--out", str(out), "--size", "40x30"] + extra)
    error = capsys.readouterr().err
    assert code == 2 and needle in error and "Traceback" not in error
    assert error.startswith("softraster stages: error:")
    assert not out.exists()  # nothing written


def test_bad_source_and_output(tmp_path, capsys):
    assert main(["stages", str(tmp_path / "missing.obj"), "--out", str(tmp_path / "o")]) == 2
    assert "missing.obj" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["stages", "cube", "--out", str(blocker), "--size", "20x20"]) == 2
    assert "not a folder" in capsys.readouterr().err and blocker.read_text() == "x"
    # a bad --pixel: one line, as softraster explain says it (conventions.validate_pixel), no usage block
    assert main(["stages", "cube", "--out", str(tmp_path / "o"), "--pixel", "a,b"]) == 2
    err = capsys.readouterr().err
    assert err == "softraster stages: error: pixel: expected two whole numbers X,Y (column, row from the top), got 'a,b'\n"
    assert main(["explain", "cube", "--pixel", "a,b"]) == 2
    assert capsys.readouterr().err == err.replace("stages", "explain")
    assert not (tmp_path / "o").exists()
    with pytest.raises(sr.errors.ParameterError, match="pixel"):
        S.validate_pixel((1.5, 2), (10, 10))


def test_framebuffer_repr_png_is_the_colour_as_saved():
    fb = sr.render(sr.primitives.torus(), sr.Camera(eye=(0, 1, 3)), size=(37, 23), shading="phong")
    data = fb._repr_png_()
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    import io

    from PIL import Image

    with Image.open(io.BytesIO(data)) as image:
        assert image.mode == "RGBA" and image.size == (37, 23)
        np.testing.assert_array_equal(np.asarray(image), sr.to_unorm8(fb.color))


def test_nonfinite_vertices_warn_as_render_does():
    positions = np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0], [0, 1, 0]], dtype=np.float64)
    mesh = Mesh(positions=positions, faces=np.array([[0, 1, 2], [0, 1, 3]]), name="holey")
    scene = Scene(mesh=mesh, mesh_spec=MeshSpec(builtin="holey"), size=(24, 24), name="holey")
    with pytest.warns(sr.SoftrasterWarning, match="holey.*1 triangle"):
        frame = S.run_stages(scene)
    with pytest.warns(sr.SoftrasterWarning):
        expected = scene.render()
    np.testing.assert_array_equal(frame.framebuffer.triangle_id, expected.triangle_id)
    assert (frame.framebuffer.triangle_id >= 0).any()


ZFIGHT_PLANES = os.path.join(os.path.dirname(__file__), "..", "scenes", "zfight_planes.toml")


def assert_frame_is_render(frame: S.StageFrame, expected: sr.Framebuffer) -> None:
    """Every array of the stages' framebuffer equals sr.render's bit for bit (depth_code and
    object_id included where the render has them)."""
    arrays = expected.arrays()
    assert frame.framebuffer.arrays().keys() == arrays.keys()
    for name, array in arrays.items():
        np.testing.assert_array_equal(getattr(frame.framebuffer, name), array, err_msg=name)
    assert (frame.framebuffer.depth_code is None) == (expected.depth_code is None)
    if expected.depth_code is not None:
        assert frame.framebuffer.depth_code.dtype == expected.depth_code.dtype
        np.testing.assert_array_equal(frame.framebuffer.depth_code, expected.depth_code)
    np.testing.assert_array_equal(frame.framebuffer.depth.view(np.uint32), expected.depth.view(np.uint32))


def coverage_count(frame: S.StageFrame) -> int:
    """Covered pixels counted in the coverage picture (gray or green)."""
    data = S.coverage_image(frame)
    return int(sum(((data == np.array(c, np.uint8)).all(axis=2)).sum()
                   for c in (S.COVERED_COLOR, S.FILL_RULE_DRAWN_COLOR)))


@pytest.mark.parametrize("depth_mode", ["standard", "reversed", "reversed_infinite"])
@pytest.mark.parametrize("depth_format", ["float32", "unorm24", "unorm16"])
def test_stage_chain_equals_render_for_every_depth_buffer(depth_format, depth_mode):
    """A close-up icosphere cut by the near and the far plane (distances 0.4 to 2.4 from the eye):
    the scene's depth format and mode go through the whole chain (projection, clip range, test,
    stored codes)."""
    scene = small_scene(size=(40, 32), eye=(0.0, 0.0, 1.4), near=0.45, far=2.0).replace(
        depth_format=depth_format, depth_mode=depth_mode)
    frame = S.run_stages(scene)
    expected = scene.render()
    assert expected.coverage.sum() > 200
    assert_frame_is_render(frame, expected)
    assert coverage_count(frame) == int(expected.coverage.sum())
    caption = S.depth_caption(frame)
    assert depth_format in caption and depth_mode in caption
    if depth_format != "float32":
        codes = expected.depth_code[expected.coverage]
        assert f"{int(codes.min())} to {int(codes.max())}" in caption
    # the depth buffer really is the scene's: the stored codes are there for unorm formats, and
    # the reversed modes and 16-bit codes give other depth values than the standard float32 buffer
    # (24-bit codes / (2^24 - 1) may round back to the float32 depths)
    assert (frame.framebuffer.depth_code is not None) == (depth_format != "float32")
    if depth_mode != "standard" or depth_format == "unorm16":
        standard = S.run_stages(scene.replace(depth_format="float32", depth_mode="standard")).framebuffer
        assert not np.array_equal(standard.depth, frame.framebuffer.depth)


@pytest.mark.parametrize("depth_format, depth_mode", [("unorm24", "standard"), ("unorm16", "standard"),
                                                      ("float32", "reversed"), ("unorm16", "reversed_infinite")])
def test_stage_chain_equals_render_for_objects(depth_format, depth_mode):
    """Several objects ([[object]] tables): one pass over their concatenated faces, each shaded
    with its own material, as sr.render does; the z-fighting scene's pairs resolve as its buffer says."""
    scene = scene_from_source(ZFIGHT_PLANES).replace(size=(96, 72), depth_format=depth_format, depth_mode=depth_mode)
    assert scene.objects is not None and len(scene.objects) > 2
    frame = S.run_stages(scene)
    expected = scene.render()
    assert_frame_is_render(frame, expected)
    np.testing.assert_array_equal(frame.framebuffer.object_id, expected.object_id)
    assert np.unique(expected.object_id[expected.coverage]).size > 2
    assert coverage_count(frame) == int(expected.coverage.sum())
    # face_ids index the concatenated faces: the seen face's corners are the object's own
    ids = frame.face_ids[expected.coverage]
    local = expected.triangle_id[expected.coverage]
    owner = expected.object_id[expected.coverage]
    np.testing.assert_array_equal(frame.faces[ids] - frame.combined.vertex_offset[owner][:, None],
                                  np.stack([scene.objects[k].mesh.faces[t] for k, t in zip(owner, local)]))
    stages = {s.name: s for s in S.stage_pictures(frame)}
    np.testing.assert_array_equal(stages["triangle_id"].data, S.id_colors(frame.face_ids))
    assert "objects" in stages["triangle_id"].caption


def test_command_uses_the_depth_overrides(tmp_path, capsys):
    """--depth-format / --depth-mode reach the stages: the depth picture's caption names them and the codes."""
    out = tmp_path / "stages"
    assert main(["stages", "icosphere:subdivisions=1", "--size", "32x24", "--depth-format", "unorm16",
                 "--depth-mode", "reversed", "--out", str(out)]) == 0
    capsys.readouterr()
    scene = apply_depth(scene_from_source("icosphere:subdivisions=1").replace(size=(32, 24)), "unorm16", "reversed")
    expected = scene.render()
    caption = S.depth_caption(S.run_stages(scene))
    codes = expected.depth_code[expected.coverage]
    assert "unorm16" in caption and "reversed" in caption and f"{int(codes.min())} to {int(codes.max())}" in caption
    assert (out / "04_depth_raw.png").is_file()


def apply_depth(scene: Scene, depth_format: str, depth_mode: str) -> Scene:
    return scene.replace(depth_format=depth_format, depth_mode=depth_mode)


def test_without_matplotlib_stages_is_one_clear_line_and_writes_nothing(tmp_path, monkeypatch, capsys):
    """A bare install (no plots extra): one line naming the extra, exit 2, no folder made."""
    import sys

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises ImportError
    out = tmp_path / "stages"
    assert main(["stages", "cube", "--out", str(out), "--size", "32x32"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "softraster[plots]" in err and "Traceback" not in err
    assert not out.exists()


def test_negative_lists_after_long_options_are_values():
    """cli.join_negative_lists: only a comma list of numbers with a leading minus, only after a
    long option without '=', is joined; a plain negative number is left to argparse."""
    from softraster.cli import join_negative_lists

    assert join_negative_lists(["explain", "cube", "--pixel", "-1,10"]) == ["explain", "cube", "--pixel=-1,10"]
    assert join_negative_lists(["--pixel", "-1.5e2,-3"]) == ["--pixel=-1.5e2,-3"]
    assert join_negative_lists(["--near", "-1"]) == ["--near", "-1"]          # argparse reads -1 as a value itself
    assert join_negative_lists(["--pixel=1,2", "-1,2"]) == ["--pixel=1,2", "-1,2"]
    assert join_negative_lists(["-p", "-1,2"]) == ["-p", "-1,2"]              # short options: left alone
    assert join_negative_lists(["--", "-1,2"]) == ["--", "-1,2"]
    assert join_negative_lists(["--pixel", "-x,2"]) == ["--pixel", "-x,2"]    # not numbers


def test_sheet_pictures_are_scaled_down_by_averaging_not_striding():
    """A picture longer than SHEET_PICTURE_SIDE is shown at that side (the clip-space plot of a
    1024-pixel figure used to be shown at half width by striding), its pixels averaged: a 2x2
    checkerboard of black and white becomes mid gray, where striding would keep only black."""
    side = S.SHEET_PICTURE_SIDE
    picture = np.zeros((100, 2 * side, 3), np.uint8)
    picture[0::2, 0::2] = picture[1::2, 1::2] = 255
    shown = S.sheet_picture(picture)
    assert shown.shape == (50, side, 3) and shown.dtype == np.uint8
    assert np.all(np.abs(shown.astype(int) - 127.5) <= 1)
    small = picture[:, :side]
    assert S.sheet_picture(small) is small  # short enough: as it is


def test_an_empty_frame_warns_as_render_does(tmp_path, capsys):
    """softraster stages says why nothing is covered, with render's message (beyond the far plane)."""
    with pytest.warns(sr.SoftrasterWarning, match="12 lie beyond the far plane"):
        assert main(["stages", "cube", "--eye", "0", "0", "50", "--far", "20", "--size", "40x30",
                     "--out", str(tmp_path / "empty")]) == 0
    capsys.readouterr()


def test_stages_at_the_extreme_planes_draws_the_clip_space_picture(tmp_path, capsys):
    """near 1e-18 and far 1e18, the widest pair a Camera takes: the projection's rows cancel in
    float64 (its far plane's w from them is inf or NaN), and the clip-space picture places the
    planes at the camera's own distances instead (once a matplotlib ValueError on inf limits)."""
    out = tmp_path / "stages"
    with pytest.warns(sr.SoftrasterWarning, match="far/near = 1e\\+36"):  # and nothing covered: depths round to 1
        assert main(["stages", "icosphere", "--out", str(out), "--size", "16x16", "--near", "1e-18", "--far", "1e18"]) == 0
    capsys.readouterr()
    assert (out / "contact_sheet.png").is_file()
    assert (out / "01_clip.png").is_file()


def test_a_small_frames_triangle_ids_carry_their_face_numbers(exact_frame):
    """The triangle-id picture was random colours only, so the face explain names could not be
    found in it. In a small frame (pixels drawn 4 times or more) each face of at least 6 pixels
    carries its number at the centre of its pixels, in white on black: colours the id picture
    never has inside a face (each channel >= 64), and none where the face is too small."""
    stage = {s.name: s for s in S.stage_pictures(exact_frame, (8, 20))}["triangle_id"]
    assert stage.scale >= S.LABEL_LEAST_SCALE
    fb = exact_frame.framebuffer
    ids = np.repeat(np.repeat(fb.triangle_id, stage.scale, axis=0), stage.scale, axis=1)
    top, left = stage.box[1], stage.box[0]
    picture = stage.picture[top:top + ids.shape[0], left:left + ids.shape[1], :3]
    plain = S.id_colors(ids)
    drawn = np.any(picture != plain, axis=-1)
    for face in np.unique(fb.triangle_id[fb.triangle_id >= 0]):
        pixels = int((fb.triangle_id == face).sum())
        rows, columns = np.nonzero(fb.triangle_id == face)
        centre = (int((rows.mean() + 0.5) * stage.scale), int((columns.mean() + 0.5) * stage.scale))
        near_centre = drawn[max(0, centre[0] - 6):centre[0] + 6, max(0, centre[1] - 6):centre[1] + 6]
        assert near_centre.any() == (pixels >= S.LABEL_LEAST_PIXELS), face
    assert (picture[drawn & (ids >= 0)].min(axis=1) < 64).any()  # the black stroke of the numbers
    assert "carries its number" in stage.caption
    big = S.label_ids(np.zeros((64, 64, 3), np.uint8), np.zeros((64, 64), np.int64), 1)  # too coarse: unchanged
    assert not big.any()


def test_the_depth_pictures_carry_a_gray_scale_with_the_meshs_range(exact_frame):
    """The depth pictures had no scale: a depth of 0.95 to 0.99 looks white, a Z' of 0.1 to 0.2
    black, and nothing said where they lie. A gray scale stands to the right of the frame (1 at
    the top), the mesh's range bracketed in red; the frame's own pixels stay at the box."""
    stages = {s.name: s for s in S.stage_pictures(exact_frame, (8, 20))}
    fb = exact_frame.framebuffer
    for name in ("depth_raw", "depth_linear"):
        stage = stages[name]
        x0, y0, x1, y1 = stage.box
        assert (x1 - x0, y1 - y0) == (SIZE * stage.scale, SIZE * stage.scale)
        assert np.array_equal(stage.picture[y0:y1:stage.scale, x0:x1:stage.scale], stage.data)
        bar = stage.picture[y0 + 1:y1 - 1, x1 + S.SCALE_GAP + 2]  # a column inside the ramp (inside its outline)
        assert bar[0].min() >= 250 and bar[-1].max() <= 5 and (np.diff(bar[:, 0].astype(int)) <= 0).all()
        red = np.all(stage.picture[y0:y1, x1 + S.SCALE_GAP - 3] == S.SCALE_RANGE_COLOR, axis=-1)
        rows = np.flatnonzero(red)
        values = fb.depth[fb.coverage] if name == "depth_raw" else None
        if values is not None:  # the bracket spans the mesh's depths on the 0..1 scale
            assert abs(rows[0] - (1 - values.max()) * (y1 - y0 - 1)) <= 1 and abs(rows[-1] - (1 - values.min()) * (y1 - y0 - 1)) <= 1
        assert rows.size and "Right: the gray scale" in stage.caption


def test_the_face_numbers_of_several_objects_are_explains_object_and_face():
    """In a scene of [[object]] tables the picture numbered the faces across the objects (face 425)
    where explain says "face 105 of object 1": the label is K:N, as explain names it."""
    from softraster.explain import explain_pixel
    from softraster.objects import Object

    left = Object(sr.primitives.icosphere(1), sr.model_matrix(translate=(-1.1, 0.0, 0.0)))
    right = Object(sr.primitives.icosphere(1), sr.model_matrix(translate=(1.1, 0.0, 0.0)))
    scene = Scene(mesh=left.mesh, objects=(left, right), size=(40, 24), camera=Camera(eye=(0.0, 0.0, 5.0)))
    frame = S.run_stages(scene)
    named = S.face_namer(frame.combined)
    report = explain_pixel(scene, (30, 12))
    assert report["object_id"] == 1
    assert named(int(frame.face_ids[12, 30])) == f"1:{report['triangle_id']}"
    assert S.face_namer(None)(7) == "7"
    stage = {s.name: s for s in S.stage_pictures(frame, (30, 12))}["triangle_id"]
    assert "carries its number (white), object:face, as explain names it" in stage.caption


def test_the_snap_inset_shows_the_corner_snapping_moved_most():
    """The inset showed the corner nearest the pixel, which snapping had often moved by a hundredth
    of a step: nothing to see. It shows the one moved most (ties: nearest the pixel, then the
    first), checked here against a brute-force search of every corner, each snapped by the rule."""
    generator = np.random.default_rng(7)
    from softraster.triangle_setup import snap

    for trial in range(50):
        window = generator.uniform(0, 64, size=(generator.integers(1, 12), 2)).astype(np.float32)
        fixed = snap(window).astype(np.int64)  # the engine's rule: rint((x - 1/2) 256)
        steps = (window.astype(np.float64) - 0.5) * 256
        if trial % 5 == 0:  # ties on the distance moved
            steps[-1] = steps[0]
            fixed[-1] = fixed[0]
        pixel = tuple(int(v) for v in generator.integers(0, 64, 2))
        chosen = S.inset_corner(fixed, steps, pixel)
        moved = [max(abs(float(f) - float(w)) for f, w in zip(fixed[k], steps[k])) for k in range(len(fixed))]
        assert all(m <= 0.5 for m in moved)  # snapping moves a corner by at most half a step each way
        best = max(moved)
        near = [k for k in range(len(fixed)) if moved[k] == best]
        distance = lambda k: sum((int(fixed[k][a]) - 256 * pixel[a]) ** 2 for a in range(2))  # noqa: E731
        assert chosen == min(near, key=lambda k: (distance(k), k))


def test_the_clip_picture_shows_one_cut_face_pass_by_pass():
    """Below the clip-space views, one face cut by the clipper, plane by plane: the face is one of
    those cut by the most planes (counted here by the reference clipper's passes, face by face),
    each pass starts from the polygon the last one left, every corner a pass makes lies on its
    plane, and the triangles the caption counts are the engine's for that face, which are the
    fan of the last polygon. A frame that cuts nothing says nothing of passes."""
    from softraster.clipping import plane_distance
    from softraster.reference.clipping import clip_triangle

    frame = S.run_stages(small_scene("icosphere:subdivisions=2", (48, 40), eye=(0.6, 0.5, 1.4), near=0.9))
    face = S.passes_face(frame)
    status = S.face_status(frame)
    passes = {int(f): len(clip_triangle(frame.vertices.clip[frame.faces[f]]).cuts) for f in np.flatnonzero(status == 1)}
    assert face is not None and passes[face] == max(passes.values()) >= 2
    corners = frame.vertices.clip[frame.faces[face]]
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, passes[face])
    cuts = S.draw_clip_passes(np.atleast_1d(axes), corners, "negative_one_to_one")
    plt.close(figure)
    count = 3
    for cut in cuts:
        assert cut.corners_before == count
        count = cut.corners_after
        for new in cut.new_vertices:
            assert abs(float(plane_distance(np.asarray(new["position"], np.float32), cut.plane))) <= 1e-6
    engine = int(np.count_nonzero(frame.clipped.face == face))
    assert engine == count - 2 == len(clip_triangle(corners).pieces)
    caption = {s.name: s for s in S.stage_pictures(frame)}["clip"].caption
    assert f"Below: face {face} clipped plane by plane" in caption and f"its {engine} triangle(s)" in caption
    uncut = S.run_stages(small_scene())
    assert S.passes_face(uncut) is None
    assert "Below:" not in {s.name: s for s in S.stage_pictures(uncut)}["clip"].caption


def test_the_snap_inset_breaks_a_tie_on_the_distance_moved_by_the_nearest_corner():
    """Two corners moved by the same 0.25 of a step: the one nearer the pixel's centre is shown."""
    fixed = np.array([[2560, 0], [256, 256]], np.int64)  # pixel (1, 1)'s centre is (256, 256)
    window = fixed + np.array([[0.25, 0.0], [-0.25, 0.1]])
    assert S.inset_corner(fixed, window, (1, 1)) == 1
    assert S.inset_corner(fixed[::-1], window[::-1], (1, 1)) == 0


def test_the_clip_picture_shows_a_cut_face_that_is_not_a_sliver():
    """Of the faces cut by the most planes, the one shown pass by pass covers at least
    PASSES_FACE_AREA of the largest NDC area among them (areas from the reference clipper's
    pieces, face by face); before, an edge-on face near the silhouette could be chosen, its
    triangles out of the clipper drawn as a line."""
    from softraster.reference.clipping import clip_triangle

    frame = S.run_stages(small_scene("icosphere:subdivisions=2", (160, 120), eye=(0.0, 0.3, 1.9), near=1.0))
    status = S.face_status(frame)
    areas, passes = {}, {}
    for face in np.flatnonzero(status == 1):
        clipped = clip_triangle(frame.vertices.clip[frame.faces[face]])
        passes[int(face)] = len(clipped.cuts)
        total = 0.0
        for piece in clipped.pieces:
            p = np.array([np.asarray(corner.position, np.float64) for corner in piece])
            ndc = p[:, :2] / p[:, 3:4]
            total += abs((ndc[1, 0] - ndc[0, 0]) * (ndc[2, 1] - ndc[0, 1]) - (ndc[1, 1] - ndc[0, 1]) * (ndc[2, 0] - ndc[0, 0])) / 2
        areas[int(face)] = total
    most = max(passes.values())
    largest = max(area for face, area in areas.items() if passes[face] == most)
    chosen = S.passes_face(frame)
    assert passes[chosen] == most and areas[chosen] >= S.PASSES_FACE_AREA * largest, (areas[chosen], largest)
    slivers = [face for face, area in areas.items() if passes[face] == most and area < S.PASSES_FACE_AREA * largest]
    assert slivers  # the scene has slivers to avoid: the rule is tested, not idle
