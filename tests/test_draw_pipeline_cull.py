"""llvmpipe culls some triangles twice (docs/conventions.md, "culled twice").

glDrawArrays is cut into batches of 4095 vertices (1365 triangles) from each draw call's first
face; a batch with a face that has a corner outside a clip plane runs through Mesa's draw
pipeline, whose cull stage first culls every triangle of it on the float32 area of its unsnapped
window corners, before the setup culls it on the fixed-point area. A sliver whose two areas differ
in sign is then dropped, where it is drawn in a batch without a clipped face. Found by
tools/parity_sweep.py (seed 70141: one pixel of a sliver soup at 64 x 5, cull back, in `shared`
mode); every expectation here is llvmpipe's own image, the closed form of the batches, or exact
arithmetic.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest

import softraster as sr
from softraster.clipping import DRAW_BATCH, batch_in_pipeline, clip_triangles, draw_batches, faces_in_pipeline
from softraster.errors import ParameterError
from softraster.reference.pipeline import visibility
from softraster.triangle_setup import draw_pipeline_area, keeps_in_draw_pipeline, setup_triangles

SIZE = (64, 64)
# A sliver whose snapped corners turn counter-clockwise (fixed-point area > 0) while its unsnapped
# float32 corners turn clockwise: F lies 0.0016 pixel below the line A B and snaps onto the
# grid point just above it.
A, B, F = (10.5, 10.5), (40.50390625, 20.5), (25.5, 15.4984375)


def clip_of(window, z=0.0) -> np.ndarray:
    """(V, 4) float32 clip coordinates, w = 1, of window positions (V, 2) in the 64 x 64 frame."""
    window = np.asarray(window, np.float64)
    ndc = window / np.array(SIZE, np.float64) * 2.0 - 1.0
    return np.c_[ndc, np.full(len(window), z), np.ones(len(window))].astype(np.float32)


SLIVER = clip_of([A, B, F])
FILLER = clip_of([(50.0, 2.0), (51.0, 2.0), (50.5, 3.0)])  # a small triangle, inside
CLIPPED = clip_of([(50.0, 50.0), (60.0, 50.0), (55.0, 60.0)])
CLIPPED[2, 1] = 3.0  # its third corner beyond the top plane (y > w)


def faces_of(clip: np.ndarray) -> np.ndarray:
    return np.arange(len(clip), dtype=np.int64).reshape(-1, 3)


def numpy_ids(clip, cull, draws=None) -> np.ndarray:
    """(H, W) image rows, row 0 at the top: softraster's triangle ids (-1: nothing)."""
    fragments, _ = sr.rasterize_clip(clip, faces_of(clip), SIZE, cull, draws=draws)
    ids = np.full(SIZE[0] * SIZE[1], -1, np.int64)
    ids[fragments.pixel] = fragments.face
    return ids.reshape(SIZE[1], SIZE[0])[::-1]


# --------------------------------------------------------------------------- the rules, exactly


def test_the_sliver_has_areas_of_opposite_signs():
    """The case the rule exists for, in exact arithmetic: the float32 area (each operation rounded
    to float32, as draw_pipe_cull.c) is negative, the snapped corners' area positive."""
    clipped = clip_triangles(SLIVER, faces_of(SLIVER))
    triangles = setup_triangles(clipped, SIZE, "none")
    window = triangles.window[0, :, :2].astype(np.float64)
    e, f = window[0] - window[2], window[1] - window[2]
    r = lambda value: Fraction(float(np.float32(value)))  # noqa: E731 - one float32 rounding
    ex, ey, fx, fy = (r(value) for value in (e[0], e[1], f[0], f[1]))  # the float32 differences: exact here
    assert (ex, ey, fx, fy) == tuple(Fraction(float(v)) for v in (e[0], e[1], f[0], f[1]))
    det = r(float(r(ex * fy)) - float(r(ey * fx)))
    assert det < 0 and float(det) == float(draw_pipeline_area(triangles.window)[0])
    fixed = [tuple(Fraction(int(v)) for v in corner) for corner in triangles.fixed[0]]
    area = (fixed[1][0] - fixed[0][0]) * (fixed[2][1] - fixed[0][1]) - (fixed[1][1] - fixed[0][1]) * (fixed[2][0] - fixed[0][0])
    assert area > 0 and triangles.orientation[0] == 1


def test_draw_batches_count_1365_triangles_from_each_draws_first_face():
    batches = draw_batches(4000)
    assert batches.tolist() == [0] * 1365 + [1] * 1365 + [2] * 1270 and DRAW_BATCH == 1365
    # draws at faces 0, 10, 10 (an object of no faces) and 2000
    batches = draw_batches(3000, [0, 10, 10, 2000])
    expected = [0] * 10 + [1] * 1365 + [2] * (2000 - 10 - 1365) + [3] * 1000
    assert batches.tolist() == expected
    assert draw_batches(0).tolist() == [] and draw_batches(0, [0]).tolist() == []
    for bad in ([5], [0, 7, 3], []):
        with pytest.raises(ParameterError, match="draws"):
            draw_batches(20, bad)


def test_a_batch_is_in_the_pipeline_when_any_of_its_faces_is_outside():
    batch = np.array([0, 0, 0, 1, 1, 2, 3, 3])
    outside = np.array([False, True, False, False, False, True, False, False])
    assert batch_in_pipeline(outside, batch).tolist() == [True, True, True, False, False, True, False, False]
    assert batch_in_pipeline(np.zeros(0, bool), np.zeros(0, np.int64)).tolist() == []


@pytest.mark.parametrize("det, back, front", [(1e-30, True, False), (0.0, False, True), (-0.0, False, True),
                                              (-2.5, False, True)])
def test_the_draw_modules_cull_stage_takes_a_zero_area_as_back_facing(det, back, front):
    det = np.array([det], np.float32)
    assert keeps_in_draw_pipeline(det, "back")[0] == back
    assert keeps_in_draw_pipeline(det, "front")[0] == front
    assert keeps_in_draw_pipeline(det, "none")[0]


def test_faces_in_pipeline_agrees_with_the_clippers_marks():
    """explain's per-face flags (faces_in_pipeline) are the clipper's per-triangle ones."""
    clip = np.concatenate([SLIVER] + [FILLER] * 1400 + [CLIPPED] + [FILLER] * 5)
    faces = faces_of(clip)
    per_face = faces_in_pipeline(clip, faces)
    clipped = clip_triangles(clip, faces)
    assert per_face.tolist() == [False] * 1365 + [True] * (per_face.size - 1365)
    np.testing.assert_array_equal(clipped.pipeline, per_face[clipped.face])
    assert clip_triangles(np.concatenate([SLIVER, FILLER]), faces_of(np.concatenate([SLIVER, FILLER]))).pipeline is None


# --------------------------------------------------------------------------- against llvmpipe


def gl_ids(clip, cull) -> np.ndarray:
    from softraster.gl import rasterize_clip_gl

    return rasterize_clip_gl(clip, faces_of(clip), SIZE, cull).triangle_id


@pytest.mark.gl
@pytest.mark.parametrize("cull", ["none", "back", "front"])
@pytest.mark.parametrize("layout, sliver_drawn_by_gl", [
    ("alone", {"none": True, "back": True, "front": False}),
    ("with an unclipped face", {"none": True, "back": True, "front": False}),
    ("with a clipped face", {"none": True, "back": False, "front": False}),
    ("with a face wholly outside", {"none": True, "back": False, "front": False}),
    ("with a clipped face 1364 faces on", {"none": True, "back": False, "front": False}),
    ("with a clipped face in the next batch", {"none": True, "back": True, "front": False}),
    ("at the end of a batch, a clipped face before it", {"none": True, "back": False, "front": False}),
    ("first of a batch, a clipped face before it", {"none": True, "back": True, "front": False}),
])
def test_the_sliver_is_culled_as_llvmpipe_culls_it(layout, sliver_drawn_by_gl, cull):
    outside = CLIPPED.copy()
    outside[:, 0] = 5.0  # every corner beyond the right plane: dropped unclipped, but its vertices count
    parts, index = {
        "alone": ([SLIVER], 0),
        "with an unclipped face": ([SLIVER, FILLER], 0),
        "with a clipped face": ([SLIVER, CLIPPED], 0),
        "with a face wholly outside": ([SLIVER, outside], 0),
        "with a clipped face 1364 faces on": ([SLIVER] + [FILLER] * 1363 + [CLIPPED], 0),
        "with a clipped face in the next batch": ([SLIVER] + [FILLER] * 1364 + [CLIPPED], 0),
        "at the end of a batch, a clipped face before it": ([FILLER] * 1363 + [CLIPPED, SLIVER], 1364),
        "first of a batch, a clipped face before it": ([FILLER] * 1364 + [CLIPPED, SLIVER], 1365),
    }[layout]
    clip = np.concatenate(parts)
    gl = gl_ids(clip, cull)
    assert bool((gl == index).any()) == sliver_drawn_by_gl[cull]  # what llvmpipe does (the test's premise)
    np.testing.assert_array_equal(numpy_ids(clip, cull), gl)
    buffer, kept, _ = visibility(clip, faces_of(clip), SIZE, cull)  # the reference pipeline: the same pixels
    reference = np.array([kept[t].face if t >= 0 else -1 for t in buffer.triangle]).reshape(SIZE[1], SIZE[0])[::-1]
    np.testing.assert_array_equal(reference, gl)


def random_slivers(seed: int) -> np.ndarray:
    """About 2,000 random slivers (a corner 1e-3 to 1e-2 pixel off the line of the others) over
    and around a 96 x 96 frame, 1 vertex in 500 beyond the far plane: clip (V, 4) float32."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1500, 2500))
    a = rng.uniform(-10, 106, (n, 2))
    b = a + rng.normal(size=(n, 2)) * rng.choice([2, 10, 40])
    c = a + (b - a) * rng.random((n, 1)) + rng.normal(size=(n, 2)) * rng.choice([1e-3, 3e-3, 1e-2])
    window = np.stack([a, b, c], 1).reshape(-1, 2)
    clip = np.c_[window / 48.0 - 1.0, rng.uniform(-0.9, 0.9, len(window)), np.ones(len(window))].astype(np.float32)
    clip[rng.random(len(clip)) < 0.002, 2] = 1.5
    return clip


@pytest.mark.gl
@pytest.mark.parametrize("seed, cull", [(11, "back"), (12, "front"), (13, "back"), (14, "front")])
def test_random_slivers_are_covered_as_llvmpipe_covers_them(seed, cull):
    from softraster.gl import rasterize_clip_gl

    clip = random_slivers(seed)
    faces = faces_of(clip)
    gl = rasterize_clip_gl(clip, faces, (96, 96), cull).triangle_id
    fragments, _ = sr.rasterize_clip(clip, faces, (96, 96), cull)
    ids = np.full(96 * 96, -1, np.int64)
    ids[fragments.pixel] = fragments.face
    np.testing.assert_array_equal(ids.reshape(96, 96)[::-1], gl)
    # the rule is exercised: triangles the fixed-point area keeps and the draw module drops
    clipped = clip_triangles(clip, faces)
    kept_by_setup = set(setup_triangles(clipped, (96, 96), cull).face.tolist())
    unculled_by_draw = dataclasses.replace(clipped, pipeline=None)
    assert len(set(setup_triangles(unculled_by_draw, (96, 96), cull).face.tolist()) - kept_by_setup) >= 1


def objects_of(clips_by_object, cull) -> list:
    """softraster Objects whose clip coordinates are ``clips`` (each (V, 4), w = 1) under
    CAMERA: world positions (x, y, 0) seen from (0, 0, 1) with a 90 degree field of view."""
    return [sr.Object(sr.Mesh(positions=np.c_[clip[:, :2].astype(np.float64), np.zeros(len(clip))],
                              faces=faces_of(clip), name=f"part{k}"), cull=cull)
            for k, clip in enumerate(clips_by_object)]


CAMERA = sr.Camera(eye=(0.0, 0.0, 1.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_y=90.0, near=0.5, far=10.0)


@pytest.mark.gl
@pytest.mark.parametrize("shading", ["depth", "phong", "flat"])
def test_each_object_is_its_own_draw_call(shading):
    """A clipped face of the next object is in another draw call, so another batch: the sliver is
    drawn; in the same object it is not. numpy and the reference pipeline give GL's ids."""
    together = objects_of([np.concatenate([SLIVER, CLIPPED])], "back")
    apart = objects_of([SLIVER, CLIPPED], "back")
    drawn = {}
    for name, objects in (("together", together), ("apart", apart)):
        gl = sr.render(objects, CAMERA, SIZE, shading, backend="gl", gl_mode="shared")
        numpy = sr.render(objects, CAMERA, SIZE, shading)
        np.testing.assert_array_equal(numpy.triangle_id, gl.triangle_id)
        np.testing.assert_array_equal(numpy.object_id, gl.object_id)
        reference = sr.reference.render(objects, CAMERA, SIZE, shading)
        np.testing.assert_array_equal(reference.triangle_id, numpy.triangle_id)
        np.testing.assert_array_equal(reference.color, numpy.color)
        drawn[name] = bool(((gl.object_id == 0) & (gl.triangle_id == 0)).any())
    assert drawn == {"together": False, "apart": True}


@pytest.mark.gl
def test_explain_names_the_draw_modules_cull():
    """explain, on a pixel of the sliver: covered by its edges, culled by the draw module, empty as
    in GL's image; and the sliver drawn alone is explained as kept."""
    from softraster.explain import explain_pixel, format_report

    together = objects_of([np.concatenate([SLIVER, CLIPPED])], "back")
    alone = objects_of([SLIVER], "back")
    drawn = sr.render(alone, CAMERA, SIZE, "depth")
    rows, columns = np.nonzero(drawn.triangle_id == 0)
    pixel = (int(columns[0]), int(rows[0]))
    report = explain_pixel(together, pixel, camera=CAMERA, size=SIZE, shading="depth", gl=True)
    assert report["triangle_id"] == -1 and report["gl"]["triangle_id"] == -1
    sliver = [c for c in report["candidates"] if c["face"] == 0 and c["object"] == 0][0]
    assert sliver["culled"] and sliver["pieces"][0]["dropped"] == "culled in the draw module"
    assert "culled by llvmpipe's draw module" in sliver["pieces"][0]["decision"]
    assert "culled: face 0 would cover the centre" in report["reason"]
    kept = explain_pixel(alone, pixel, camera=CAMERA, size=SIZE, shading="depth")
    assert kept["triangle_id"] == 0 and kept["culling"]["draw_module_area"] is None
    text = format_report(report)
    assert "culled by llvmpipe's draw module" in text
    assert "\nOpenGL (" in text and "OpenGL (" in text.split("empty: ")[1]  # --gl is reported for an empty pixel too
    # a winner of a batch with a clipped face: the draw module's float32 area is reported
    clipped = sr.render(together, CAMERA, SIZE, "depth")
    rows, columns = np.nonzero(clipped.triangle_id == 1)
    winner = explain_pixel(together, (int(columns[0]), int(rows[0])), camera=CAMERA, size=SIZE, shading="depth")
    window = np.asarray(winner["clipping"]["covering"]["window"], np.float32)
    assert winner["triangle_id"] == 1 and winner["culling"]["draw_module_area"] == float(draw_pipeline_area(window[None])[0]) > 0
    assert "llvmpipe's draw module culled it first" in format_report(winner)
