"""Coverage: the fill rule, watertight triangulations, analytic pixel counts."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import softraster as sr

from helpers import coverage_counts, covered_centres, window_to_clip
from softraster import rasterize as rasterize_module

SIZE = (32, 32)

#: The routings of small boxes (rasterize's two paths): as shipped (shapes of few boxes as spans),
#: every small box as a dense tile, every box as spans. Each coverage test of this file runs with each.
ROUTES = {"default": {}, "tiles": {"TILE_BUCKET_LEAST": 1}, "spans": {"EXACT_SIDE": 0}}


@pytest.fixture(autouse=True, params=list(ROUTES))
def route(request, monkeypatch):
    for name, value in ROUTES[request.param].items():
        monkeypatch.setattr(rasterize_module, name, value)
    return request.param


def test_square_split_along_diagonal_through_pixel_centres_is_covered_once():
    # corners on pixel centres: the horizontal, vertical and diagonal edges all pass through centres
    corners = [(2.5, 3.5), (12.5, 3.5), (12.5, 13.5), (2.5, 13.5)]
    clip = window_to_clip(corners, SIZE)
    counts = coverage_counts(clip, [[0, 1, 2], [0, 2, 3]], SIZE)
    expected = np.zeros(SIZE[::-1], np.int64)
    # left edge (x = 2.5) and bottom edge (y = 3.5) are inclusive, right and top are not
    expected[3:13, 2:12] = 1
    np.testing.assert_array_equal(counts, expected)


@pytest.mark.parametrize("order", [[[0, 1, 2], [0, 2, 3]], [[0, 2, 1], [0, 3, 2]], [[1, 2, 3], [1, 3, 0]]])
def test_fill_rule_is_independent_of_winding_and_diagonal(order):
    corners = [(4.5, 4.5), (20.5, 4.5), (20.5, 9.5), (4.5, 9.5)]
    counts = coverage_counts(window_to_clip(corners, SIZE), order, SIZE)
    expected = np.zeros(SIZE[::-1], np.int64)
    expected[4:9, 4:20] = 1
    np.testing.assert_array_equal(counts, expected)


def test_fan_around_a_pixel_centre_covers_it_exactly_once():
    centre = (10.5, 10.5)
    ring = [(10.5 + 6 * np.cos(a), 10.5 + 6 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 9)[:-1]]
    ring = [(round(x * 256) / 256, round(y * 256) / 256) for x, y in ring]
    positions = [centre] + ring
    faces = [[0, 1 + k, 1 + (k + 1) % 8] for k in range(8)]
    counts = coverage_counts(window_to_clip(positions, SIZE), faces, SIZE)
    assert counts[10, 10] == 1
    # no gap and no double cover anywhere: the union is the octagon, counted exactly
    np.testing.assert_array_equal(counts, _centres_inside_polygon_exact(ring, SIZE).astype(np.int64))


def _centres_inside_polygon_exact(vertices, size):
    """Independent count with exact rationals: a centre is inside a convex CCW polygon when it
    is strictly left of every edge, or on a left/bottom edge (the fill rule)."""
    width, height = size
    covered = np.zeros((height, width), bool)
    vertices = [(Fraction(x), Fraction(y)) for x, y in vertices]
    for j in range(height):
        for i in range(width):
            px, py = Fraction(2 * i + 1, 2), Fraction(2 * j + 1, 2)
            inside = True
            for (ax, ay), (bx, by) in zip(vertices, vertices[1:] + vertices[:1]):
                edge = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
                dx, dy = bx - ax, by - ay
                owns = dy < 0 or (dy == 0 and dx > 0)
                if edge < 0 or (edge == 0 and not owns):
                    inside = False
                    break
            covered[j, i] = inside
    return covered


@pytest.mark.parametrize(
    "triangle",
    [
        [(1.25, 2.0), (20.75, 3.5), (9.0, 27.125)],
        [(3.5, 3.5), (28.5, 3.5), (3.5, 28.5)],  # legs on pixel centres
        [(0.0, 0.0), (32.0, 0.0), (0.0, 32.0)],
        [(5.0, 1.0), (6.0, 30.0), (5.5, 30.0)],  # long and thin
    ],
)
def test_triangle_coverage_equals_exact_count(triangle):
    expected = _centres_inside_polygon_exact(triangle, SIZE).astype(np.int64)
    assert expected.any()
    for faces in ([[0, 1, 2]], [[0, 2, 1]]):  # counter-clockwise and clockwise: the same pixels
        counts = coverage_counts(window_to_clip(triangle, SIZE), faces, SIZE)
        np.testing.assert_array_equal(counts, expected)


@pytest.mark.parametrize("x0, y0, x1, y1", [(0.0, 0.0, 32.0, 32.0), (3.25, 1.75, 17.5, 9.0), (-5.0, -5.0, 8.5, 40.0)])
def test_rectangle_coverage_equals_analytic_count(x0, y0, x1, y1):
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    counts = coverage_counts(window_to_clip(corners, SIZE), [[0, 1, 2], [0, 2, 3]], SIZE)
    # centres c = i + 0.5 with x0 <= c < x1 (left inclusive, right exclusive), inside the framebuffer
    centres_x = np.arange(SIZE[0]) + 0.5
    centres_y = np.arange(SIZE[1]) + 0.5
    inside = ((centres_y[:, None] >= y0) & (centres_y[:, None] < y1)) & ((centres_x >= x0) & (centres_x < x1))
    np.testing.assert_array_equal(counts, inside.astype(np.int64))


grid = st.integers(min_value=0, max_value=24 * 4).map(lambda v: v / 4)  # quarter pixels: many centres on edges


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(grid, grid), min_size=1, max_size=25, unique=True), st.randoms(use_true_random=False))
def test_random_triangulations_of_a_rectangle_cover_each_pixel_once(points, random):
    from scipy.spatial import Delaunay

    x0, y0, x1, y1 = 2.0, 3.0, 26.0, 27.0
    interior = [(x0 + px, y0 + py) for px, py in points if 0 < px < 24 and 0 < py < 24]
    boundary = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    positions = np.array(boundary + interior, dtype=np.float64)
    triangulation = Delaunay(positions, qhull_options="QJ" if len(interior) < 2 else "Qbb Qc Qz")
    faces = triangulation.simplices.copy()
    # shuffle the draw order and the winding: coverage must not depend on either
    faces = faces[random.sample(range(len(faces)), len(faces))]
    for row in faces:
        if random.random() < 0.5:
            row[[1, 2]] = row[[2, 1]]
    counts = coverage_counts(window_to_clip(positions, SIZE), faces, SIZE)
    columns = np.arange(SIZE[0]) + 0.5
    rows = np.arange(SIZE[1]) + 0.5
    inside = ((rows[:, None] >= y0) & (rows[:, None] < y1)) & ((columns[None, :] >= x0) & (columns[None, :] < x1))
    np.testing.assert_array_equal(counts, inside.astype(np.int64))


def test_sliver_collinear_in_float_but_not_once_snapped_draws_nothing():
    # llvmpipe: the unsnapped corners are collinear in float32, so the depth plane is NaN
    # (1 / 0 area) and the NaN depth fails GL_LESS; the quad behind keeps its pixels
    import warnings

    import softraster as sr

    quad = [(0.0, 0.0), (32.0, 0.0), (32.0, 32.0), (0.0, 32.0)]
    sliver = [(1.5, 5.5 + 1.5 / 256), (9.5, 5.5 + 0.5 / 256), (17.5, 5.5 - 0.5 / 256)]
    clip = np.concatenate([window_to_clip(quad, SIZE, depth=0.2), window_to_clip(sliver, SIZE, depth=0.7)])
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fragments, stats = sr.rasterize_clip(clip, faces, SIZE)
    assert stats["triangles_rasterized"] == 3  # the sliver has snapped area: it is rasterized
    assert fragments.count == SIZE[0] * SIZE[1]
    assert set(np.unique(fragments.face)) == {0, 1}
    without_sliver, _ = sr.rasterize_clip(clip[:4], faces[:2], SIZE)
    np.testing.assert_array_equal(fragments.depth, without_sliver.depth)
    np.testing.assert_allclose(fragments.depth, 0.2, atol=1e-7)
    assert np.all(np.isfinite(fragments.bary))


def test_a_corner_at_the_origin_of_clip_space_is_dropped_quietly():
    import warnings

    import softraster as sr

    clip = np.array([(0.0, 0.0, 0.0, 0.0), (0.5, 0.0, 0.0, 1.0), (0.0, 0.5, 0.0, 1.0)], np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fragments, stats = sr.rasterize_clip(clip, np.array([[0, 1, 2]]), SIZE)
    assert fragments.count == 0 and stats["triangles_rasterized"] == 0


def test_setup_arrays_are_component_major_and_take_triangles_keeps_values_and_layout():
    from softraster.clipping import clip_triangles
    from softraster.triangle_setup import setup_triangles, take_triangles

    mesh = sr.primitives.icosphere(2)
    clip = sr.clip_coordinates(mesh, sr.Camera(eye=(0, 0, 1.3), near=0.4), (64, 48))  # some faces clipped
    triangles = setup_triangles(clip_triangles(clip, mesh.faces), (64, 48))
    assert triangles.weights is not None and triangles.face.size > 100
    index = np.random.default_rng(1).integers(0, triangles.face.size, 500)
    mask = np.arange(triangles.face.size) % 3 == 0
    for name in ("fixed", "window", "depth_plane", "inv_w"):
        array = getattr(triangles, name)
        assert array.shape[0] == triangles.face.size and array.T.flags.c_contiguous, name
        for picked in (index, mask):
            assert take_triangles(array, picked).T.flags.c_contiguous, name
            np.testing.assert_array_equal(take_triangles(array, picked), np.asarray(array)[picked])


@pytest.mark.parametrize("channels", [(), (3,), (4,)])
def test_fragment_images_scatter_whole_pixels_exactly(channels):
    from softraster.fragments import Fragments, filled_image

    size, rng = (37, 23), np.random.default_rng(2)
    pixel = np.sort(rng.choice(37 * 23, 300, replace=False))
    values = rng.normal(size=(300,) + channels).astype(np.float32)
    values.reshape(-1)[::7] = np.float32("nan")  # bit patterns are copied, NaNs included
    fragments = Fragments(size, pixel, np.zeros(300, np.int64), np.zeros((300, 3)), np.zeros(300, np.float32),
                          np.ones(300, bool))
    fill = np.arange(1, 1 + int(np.prod(channels)), dtype=np.float32).reshape(channels)
    expected = np.empty((23, 37) + channels, np.float32)
    expected[...] = fill
    rows, columns = 23 - 1 - pixel // 37, pixel % 37  # window row j counts from the bottom
    expected[rows, columns] = values
    assert fragments.image(values, fill, np.float32).tobytes() == expected.tobytes()
    out = filled_image(size, fill, np.float32, channels)
    for part in fragments.chunks(64):
        part.image(values[np.searchsorted(pixel, part.pixel)], None, out=out)
    assert out.tobytes() == expected.tobytes()
    # an image in another memory layout is written too (no flat view of it exists)
    fortran = np.asfortranarray(filled_image(size, fill, np.float32, channels))
    fragments.image(values, None, out=fortran)
    assert np.array_equal(fortran, expected, equal_nan=True)
    if channels:  # values of one channel fill every channel of a pixel, as numpy's assignment does
        gray = fragments.image(values[:, :1], 0.0, np.float32)
        assert gray.shape == (23, 37, 1)
        wide = fragments.image(values[:, :1], None, out=filled_image(size, fill, np.float32, channels))
        np.testing.assert_array_equal(wide[rows, columns], np.broadcast_to(values[:, :1], values.shape))


def _pairs(triangles, size):
    """The fragments of ``rasterize`` as (pixel, triangle, column, row) arrays, sorted by pixel
    then triangle."""
    chunks = list(rasterize_module.rasterize(triangles, size))
    fields = [np.concatenate([getattr(c, name) for c in chunks]) for name in ("pixel", "triangle", "column", "row")]
    order = np.lexsort((fields[1], fields[0]))
    return [field[order] for field in fields]


def test_the_two_paths_and_their_routing_give_the_same_fragments(monkeypatch, route):
    from softraster.clipping import clip_triangles
    from softraster.triangle_setup import setup_triangles

    size = (160, 120)
    mesh = sr.primitives.icosphere(4)  # 5,120 faces: hundreds of small boxes of a few shapes, and large ones
    clip = sr.clip_coordinates(mesh, sr.Camera(eye=(0.3, 0.2, 1.6), near=0.3), size)  # near-clipped too
    triangles = setup_triangles(clip_triangles(clip, mesh.faces), size)
    calls = {"tile": 0, "span": 0}
    for path in ("tile", "span"):
        original = getattr(rasterize_module, f"{path}_fragments")

        def spy(*args, _original=original, _path=path):
            calls[_path] += args[1].size  # the boxes handed to the path
            yield from _original(*args)

        monkeypatch.setattr(rasterize_module, f"{path}_fragments", spy)
    pixel, triangle, column, row = _pairs(triangles, size)
    assert np.array_equal(pixel, row * size[0] + column)  # the columns and rows the depth keys use
    bounds = rasterize_module.pixel_bounds(triangles.fixed, size)
    nonempty = (bounds[2] >= bounds[0]) & (bounds[3] >= bounds[1])
    side = rasterize_module.EXACT_SIDE
    small = nonempty & (bounds[2] - bounds[0] < side) & (bounds[3] - bounds[1] < side)
    key = rasterize_module.tile_shape_keys(bounds[:, small])
    many = int((np.bincount(key)[key] >= rasterize_module.TILE_BUCKET_LEAST).sum()) if key.size else 0
    assert calls["tile"] == many and calls["span"] == int(nonempty.sum()) - many
    if route == "default":  # both paths ran, and shapes of few boxes went to the spans
        assert 0 < many < small.sum() and calls["span"] > 0
    # every pair exactly once (no pixel of a triangle twice), the same pairs whatever the routing
    assert not np.any((np.diff(pixel) == 0) & (np.diff(triangle) == 0))
    monkeypatch.setattr(rasterize_module, "EXACT_SIDE", 0)  # every box as spans
    spans = _pairs(triangles, size)
    assert all(np.array_equal(mine, theirs) for mine, theirs in zip((pixel, triangle, column, row), spans))


# Round 4 of planted bugs: the clamps of the boxes to the framebuffer, the zero-area drop, the
# corner limit (a brute force over the window with Python integers, independent of both paths).

@pytest.mark.parametrize("corners", [
    [(-40.3, -30.7), (100.2, 10.1), (20.6, 90.9)],   # a big triangle past every side of the window
    [(-3.2, -2.1), (4.7, -1.3), (1.1, 5.9)],         # a small box over the bottom-left corner
    [(61.3, 40.2), (70.8, 44.6), (62.1, 53.3)],      # a small box over the top-right corner
    [(-1e5, 20.25), (30.5, -1e5), (30.5, 1e5)],      # corners far outside, as the float32 clipper makes them
])
def test_rasterize_never_makes_a_pixel_outside_the_window(corners):
    """pixel_bounds clamps each box to the framebuffer (and rasterize yields covered pixels of the
    window only): a set-up triangle whose corners lie outside the window (the float32 clipper's
    rounding of minute clip coordinates lands corners up to ~1e6 pixels away, usable_corners) covers
    exactly the window's centres inside it, none beyond the left, right, bottom or top side (a
    column W would wrap into the next row's column 0, a negative one into the row below)."""
    from softraster.clipping import ClippedTriangles
    from softraster.triangle_setup import setup_triangles

    size = (64, 48)
    clip = window_to_clip(corners, size)
    clipped = ClippedTriangles(vertices=clip, corners=np.array([[0, 1, 2]]), created=np.zeros(3, bool),
                               weights=None, face=np.array([0]))
    triangles = setup_triangles(clipped, size)
    assert triangles.face.size == 1
    chunks = list(rasterize_module.rasterize(triangles, size))
    column = np.concatenate([c.column for c in chunks]) if chunks else np.zeros(0, np.int64)
    row = np.concatenate([c.row for c in chunks]) if chunks else np.zeros(0, np.int64)
    pixel = np.concatenate([c.pixel for c in chunks]) if chunks else np.zeros(0, np.int64)
    assert np.all((column >= 0) & (column < size[0]) & (row >= 0) & (row < size[1]))
    assert np.array_equal(pixel, row * size[0] + column)
    got = set(zip(column.tolist(), row.tolist()))
    assert len(got) == column.size  # each pixel once
    expected = covered_centres(triangles.fixed[0], size)
    assert expected and got == expected


@pytest.mark.parametrize("cull", ["none", "back", "front"])
def test_zero_area_triangles_are_dropped_whatever_the_cull_mode(cull):
    """triangle_setup: zero-area triangles are always dropped (SetupTriangles holds triangles of
    non-zero area only), culled or not: a collinear face is never counted as rasterized, in any
    cull mode, beside one counter-clockwise and one clockwise face."""
    size = (32, 32)
    positions = [(2.5, 2.5), (12.5, 2.5), (2.5, 12.5),        # counter-clockwise (front)
                 (20.5, 20.5), (20.5, 28.5), (28.5, 20.5),    # clockwise (back)
                 (4.5, 20.5), (8.5, 24.5), (12.5, 28.5)]      # collinear: zero area once snapped
    faces = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    _, stats = sr.rasterize_clip(window_to_clip(positions, size), faces, size, cull=cull)
    assert stats["triangles_rasterized"] == {"none": 2, "back": 1, "front": 1}[cull]


@pytest.mark.parametrize("far_x, kept", [(2.0 ** 21 - 4096, True), (3.0e6, False), (5.0e6, False), (-5.0e6, False)])
def test_a_corner_beyond_2_21_pixels_drops_its_triangle(far_x, kept):
    """triangle_setup.usable_corners: a corner more than 2^21 pixels from the window's origin drops
    its triangle quietly (below it the snapped coordinates, up to 2^29, and the edge functions' products
    of two differences are exact in int64; beyond it they can overflow). A corner just inside the
    limit is kept, and then covers the window's centres the exact (Python integer) edge functions say."""
    from softraster.clipping import ClippedTriangles
    from softraster.triangle_setup import setup_triangles

    size = (64, 48)
    corners = [(far_x, 20.25), (30.5, 2.5), (30.5, 40.5)] if far_x > 0 else [(far_x, 20.25), (30.5, 40.5), (30.5, 2.5)]
    width, height = size
    ndc = np.array([[2.0 * x / width - 1.0, 2.0 * y / height - 1.0] for x, y in corners])
    clip = np.concatenate([ndc, np.zeros((3, 1)), np.ones((3, 1))], axis=1).astype(np.float32)
    clipped = ClippedTriangles(vertices=clip, corners=np.array([[0, 1, 2]]), created=np.zeros(3, bool),
                               weights=None, face=np.array([0]))
    triangles = setup_triangles(clipped, size)
    assert triangles.face.size == (1 if kept else 0)
    chunks = list(rasterize_module.rasterize(triangles, size))
    got = {(int(c), int(r)) for chunk in chunks for c, r in zip(chunk.column, chunk.row)}
    if kept:
        assert got and got == covered_centres(triangles.fixed[0], size)
    else:
        assert not got
