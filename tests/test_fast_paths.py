"""The engine's fast forms (issue 12) against the readable rule functions they stand for, bit for
bit: lighting on component rows, the depth plane from a float64 table, the in-place
interpolation, the shaders' corner tables, the image fill and the y-flip. (Whole renders against
the readable reference pipeline: tests/test_reference.py.)"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import softraster as sr
from softraster import lighting
from softraster.conventions import float32_toward, fma32, window_pixels_to_image
from softraster.fragments import filled_image, interpolate_block, interpolation_table
from softraster.interpolate import (depth_plane_table, edge_planes, exact_depth_sums, fragment_depth, no_negative_zeros,
                                    original_barycentrics, perspective_planes, plane_barycentrics, table_fragment_depth)


def _bits(array):
    return np.ascontiguousarray(array).tobytes()


@pytest.mark.parametrize("model", ["phong", "blinn_phong"])
@pytest.mark.parametrize("shininess", [32.0, 0.0, 1.0, 7.5])
def test_lighting_on_component_rows_is_phong_lighting_bit_for_bit(model, shininess):
    rng = np.random.default_rng(12)
    count = 4000
    position = rng.standard_normal((count, 3)) * 2.0
    normal = rng.standard_normal((count, 3)) * rng.choice([1e-3, 1.0, 1e3], (count, 1))
    normal[:7] = 0.0  # zero-length normals: ambient only
    normal[7] = np.nan
    lights = (sr.PointLight(position=(1.0, 2.0, 3.0)), sr.PointLight(position=(-2.0, 0.5, 1.0), color=(0.3, 0.6, 0.9)))
    position[8] = lights[0].position  # a point on a light: L = 0
    position[9] = (0.0, 0.0, 3.0)  # a point at the eye: V = 0
    coloured = sr.Material(ambient=(0.1, 0.2, 0.05), diffuse=0.6, specular=(0.5, 0.4, 0.3), shininess=shininess,
                           model=model)
    gray = sr.Material(shininess=shininess, model=model)  # gray coefficients: one channel's numbers for all three
    for chosen, material in ((lights[:1], coloured), (lights, coloured), (lights[0], coloured), (lights[:1], gray),
                             (lights, gray)):
        expected, expected_degenerate = lighting.phong_lighting(position, normal, (0.0, 0.0, 3.0), chosen, material)
        rows = np.ascontiguousarray(normal.T)
        got, degenerate = lighting.phong_lighting_components(np.ascontiguousarray(position.T), rows, (0.0, 0.0, 3.0),
                                                             chosen, material)
        assert _bits(got.T) == _bits(expected)
        np.testing.assert_array_equal(degenerate, expected_degenerate)
        assert degenerate[:8].all() and not degenerate[8:].any()


def test_table_depth_is_fragment_depth_bit_for_bit():
    rng = np.random.default_rng(3)
    planes = np.stack([rng.random(500), rng.standard_normal(500) * 1e-3, rng.standard_normal(500) * 1e-3], axis=1)
    planes = planes.astype(np.float32)
    planes[:20, 0] = rng.standard_normal(20).astype(np.float32) * np.float32(1e-37)  # sums near the smallest normal
    planes[20:30] = np.float32(0.0)
    planes[30, 1] = np.nan  # a NaN plane: NaN depth
    triangle = rng.integers(0, 500, 20000)
    column, row = rng.integers(0, 4096, 20000), rng.integers(0, 4096, 20000)
    expected = fragment_depth(planes[triangle], column, row)
    got = table_fragment_depth(depth_plane_table(planes), triangle, column, row)
    assert got.dtype == np.float32 and _bits(got) == _bits(expected)


def test_exact_depth_sums_need_no_double_rounding_test():
    from softraster.conventions import MAX_SIDE

    rng = np.random.default_rng(11)
    count = 3000
    scale = 10.0 ** rng.integers(-12, 1, (count, 3))
    planes = (rng.standard_normal((count, 3)) * scale).astype(np.float32)
    planes[:5] = (0.75, 3e-30, 0.0)  # a tiny slope next to a large offset: the sums are inexact in float64
    planes[5:10] = (0.0, 0.0, 0.0)
    planes[10] = (np.inf, 0.0, 0.0)
    table = depth_plane_table(planes)
    exact = exact_depth_sums(table)
    assert not exact[:5].any() and exact[5:10].all() and not exact[10]
    assert 0.2 < exact.mean() < 1.0  # both kinds among the random planes
    chosen = np.flatnonzero(exact)
    triangle = rng.choice(chosen, 50000)
    column = rng.integers(0, MAX_SIDE, 50000)
    row = rng.integers(0, MAX_SIDE, 50000)
    column[:100], row[:100] = MAX_SIDE - 1, MAX_SIDE - 1
    expected = fragment_depth(planes[triangle], column, row)
    got = table_fragment_depth(table, triangle, column, row, exact=True)
    assert _bits(got) == _bits(expected)

    def two_sum_error(p, q):  # the exact error of the float64 sum p + q
        t = p + q
        back = t - p
        return (p - (t - back)) + (q - back)

    a0, dzdx, dzdy = table[:, triangle]
    assert not two_sum_error(dzdx * column, a0).any()  # every flagged sum is exact in float64
    inner = (dzdx * column + a0).astype(np.float32).astype(np.float64)
    assert not two_sum_error(dzdy * row, inner).any()


def test_fma32_of_tiny_sums_is_one_correct_rounding():
    rng = np.random.default_rng(5)
    a = (rng.standard_normal(2000) * 2.0 ** -140).astype(np.float32)  # subnormal float32 products and sums
    b = rng.integers(0, 64, 2000).astype(np.float32)
    c = (rng.standard_normal(2000) * 2.0 ** -126).astype(np.float32)
    result = fma32(a, b, c)
    for x, y, z, r in zip(a, b, c, result):
        exact = Fraction(float(x)) * Fraction(float(y)) + Fraction(float(z))
        error = abs(Fraction(float(r)) - exact)
        for neighbour in (np.nextafter(r, np.float32(-np.inf)), np.nextafter(r, np.float32(np.inf))):
            other = abs(Fraction(float(neighbour)) - exact)
            assert error < other or (error == other and int(r.view(np.int32)) % 2 == 0)


def _readable_barycentrics(visible, triangles, size):
    width = size[0]
    row, column = np.divmod(visible.pixel, width)
    planes, origin = edge_planes(triangles.window[visible.triangle][:, :, :2])
    planes = perspective_planes(planes, triangles.inv_w[visible.triangle])
    perspective = plane_barycentrics(planes, origin, column, row)
    bary = np.array(perspective)
    if triangles.any_clipped:
        piece = np.flatnonzero(triangles.piece[visible.triangle])
        bary[piece] = original_barycentrics(perspective[piece], triangles.weights[visible.triangle[piece]])
    return no_negative_zeros(bary)


@pytest.mark.parametrize("upward", [True, False])
def test_float32_toward_is_the_nearest_float32_on_the_safe_side(upward):
    """conventions.float32_toward (occlusion's bounds, zfight's windows) against exact rationals:
    the float32 is on the asked side of the float64 and its neighbour towards the value is not."""
    rng = np.random.default_rng(7)
    values = np.concatenate([rng.uniform(-2.0, 2.0, 3000), rng.uniform(0, 1, 1000) * 2.0 ** rng.integers(-140, 120, 1000),
                             np.float32(rng.uniform(0, 1, 500)).astype(np.float64),  # exact float32: unchanged
                             [0.0, -0.0, 1e-46, -1e-46, 3.5e38, -3.5e38, 1e300, -1e300, np.inf, -np.inf]])
    result = float32_toward(values, upward)
    assert result.dtype == np.float32 and result.shape == values.shape
    away = np.float32(-np.inf if upward else np.inf)
    for value, rounded in zip(values.tolist(), result.tolist()):
        with np.errstate(over="ignore"):  # the neighbour of the largest float32 is inf
            neighbour = float(np.nextafter(np.float32(rounded), away))
        if upward:
            assert rounded >= value and (neighbour < value or rounded == -np.inf), (value, rounded)
        else:
            assert rounded <= value and (neighbour > value or rounded == np.inf), (value, rounded)
    assert np.isnan(float32_toward(np.array([np.nan]), upward)).all()
    nearest = np.float32(0.1)  # 0.100000001..., above 0.1
    assert float32_toward(np.float64(0.1), upward) == (nearest if upward else np.nextafter(nearest, np.float32(-1)))


@pytest.mark.parametrize("eye", [(0.0, 0.0, 3.0), (0.0, 0.0, 1.05)])  # far, and near-clipped (pieces)
def test_in_place_interpolation_is_the_readable_functions_bit_for_bit(eye):
    from softraster.backends import clip_coordinates
    from softraster.pipeline import visible_pixels

    mesh, size = sr.primitives.icosphere(2), (173, 97)
    camera = sr.Camera(eye=eye, near=0.1)
    clip = clip_coordinates(mesh, camera, size)
    visible, triangles, _ = visible_pixels(clip, mesh.faces, size)
    assert triangles.any_clipped == (eye[2] < 2)
    out = np.empty((3, visible.pixel.size)).T
    got = interpolate_block(visible, triangles, size, slice(0, None), out, interpolation_table(triangles))
    assert _bits(got) == _bits(_readable_barycentrics(visible, triangles, size))


@pytest.mark.parametrize("shading", ["phong", "gouraud", "normals"])
def test_face_and_vertex_corner_tables_give_the_same_colours(shading, monkeypatch):
    from softraster import lighting_shaders

    mesh = sr.primitives.icosphere(2)
    camera = sr.Camera(eye=(0.0, 0.0, 3.0))
    by_face = sr.render(mesh, camera, (96, 80), shading)
    monkeypatch.setattr(lighting_shaders, "FACE_TABLE_FACES", 0)  # every mesh through the per-vertex table
    by_vertex = sr.render(mesh, camera, (96, 80), shading)
    assert by_face.coverage.any()
    assert _bits(by_face.color) == _bits(by_vertex.color)


@pytest.mark.parametrize("fill, channels", [((0.0, 0.0, 0.0, 1.0), (4,)), (0.0, (3,)), (-0.0, (3,)),
                                            ((0.0, -0.0, 0.0), (3,)), (np.nan, (2,)), (1.0, ()), (-1, ())])
def test_filled_image_holds_the_fill_bits_everywhere(fill, channels):
    dtype = np.int64 if fill == -1 else np.float32
    image = filled_image((37, 23), fill, dtype, channels)
    pixel = np.empty(channels, dtype)
    pixel[...] = fill
    assert image.shape == (23, 37) + channels
    expected = _bits(np.broadcast_to(pixel, image.shape))
    same = _bits(image) == expected  # a bool: pytest's explanation of two long byte strings took minutes
    assert same, "the image is not the fill's bits everywhere"


def test_the_y_flip_of_window_indices():
    for width, height in ((7, 5), (1, 9), (1024, 768)):
        pixel = np.arange(width * height)
        expected = (height - 1 - pixel // width) * width + pixel % width
        np.testing.assert_array_equal(window_pixels_to_image(pixel, (width, height)), expected)


@pytest.mark.parametrize("shading", ["phong", "gouraud", "depth", "flat"])
def test_two_threads_render_the_same_bits_and_warnings(shading, monkeypatch):
    import warnings

    from softraster import fragments, workers

    monkeypatch.setattr(fragments, "SHADING_BLOCK", 512)  # many blocks, so the threads interleave
    mesh = sr.primitives.icosphere(2)
    normals = mesh.normals.copy()
    normals[::3] = 0.0  # faces with zero-length normals at every corner: the warning counts pixels of many blocks
    mesh = sr.Mesh(mesh.positions, mesh.faces, normals)
    camera = sr.Camera(eye=(0.0, 0.0, 3.0))
    objects = [sr.Object(mesh), sr.Object(sr.primitives.icosphere(1), model=np.diag([0.4, 0.4, 0.4, 1.0]))]
    results = {}
    for threads in (1, 2):
        monkeypatch.setattr(workers, "THREADS", threads)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            one = sr.render(mesh, camera, (120, 90), shading, depth_format="unorm24")
            several = sr.render(objects, camera, (120, 90), shading)
        results[threads] = ([{k: _bits(v) for k, v in fb.arrays().items()} for fb in (one, several)],
                            sorted(str(w.message) for w in caught))
    assert results[1] == results[2]
    if shading in ("phong", "gouraud"):
        assert any("zero-length or non-finite normal" in message for message in results[2][1])


def test_floor_quotient_in_float64_is_numpy_floor_divide():
    """The span ends' quotients (rasterize.floor_quotient) in float64 for operands below 2^52:
    numpy's exact int64 floor_divide, on random operands and on the adversarial ones whose quotient
    lies as near an integer as such operands allow (n = q d - 1, q d near 2^52)."""
    from softraster.rasterize import FLOAT_QUOTIENT_BELOW, floor_quotient

    rng = np.random.default_rng(21)
    largest = FLOAT_QUOTIENT_BELOW - 1
    divisor = np.concatenate([rng.integers(1, 1 << 33, 20000), rng.integers(1, 1 << 8, 20000),
                              [1, 2, 3, largest, largest, 1 << 40, (1 << 40) + 1, 7, 7, 7]])
    numerator = np.concatenate([rng.integers(-largest, largest, 40000, endpoint=True),
                                [largest, -largest, 0, largest, -largest, -1, 1, 13, -13, 14]])
    # n = q d + r with r in {-1, 0, 1} and q d up to 2^52: quotients as near integers as the operands allow
    close = np.concatenate([rng.integers(1, 1 << 20, 5000), rng.integers(1 << 25, 1 << 26, 5000)])
    close_divisor = np.concatenate([rng.integers(1 << 30, 1 << 31, 5000), rng.integers(1 << 25, 1 << 26, 5000)])
    divisor = np.concatenate([divisor, close_divisor, close_divisor, close_divisor])
    numerator = np.concatenate([numerator, close * close_divisor - 1, close * close_divisor, -close * close_divisor + 1])
    assert np.abs(numerator).max() < FLOAT_QUOTIENT_BELOW
    expected = np.floor_divide(numerator, divisor)
    np.testing.assert_array_equal(floor_quotient(numerator.copy(), divisor, small=True), expected)
    np.testing.assert_array_equal(floor_quotient(numerator.copy(), divisor, small=False), expected)


def test_edge_span_ends_are_the_same_in_float64_and_in_integers():
    """edge_span with small=True (float64 quotients) narrows the spans exactly as in int64, and
    parallel=False (no step 0) as parallel=True where no step is 0; float_edge_span as both."""
    from softraster.rasterize import edge_span, float_edge_span

    rng = np.random.default_rng(22)
    count = 30000
    value = rng.integers(-(1 << 46), 1 << 46, count)
    step = rng.integers(-(1 << 31), 1 << 31, count)
    step[500:][step[500:] == 0] = 1
    step[:500] = 0
    value[:250] = rng.integers(-5, 1, 250)  # parallel and outside (value <= 0) or on the edge
    # quotients that are whole numbers or a step from one: centres exactly on a sloped edge, where
    # floor and ceil differ from a rounding's neighbours (steps up to 2^20, values up to 2^50)
    close = slice(500, 20500)
    near_step = rng.integers(1, 1 << 20, 20000) * rng.choice([-1, 1], 20000)
    quotient = rng.integers(-(1 << 29), 1 << 29, 20000)
    step[close], value[close] = near_step, -quotient * near_step + rng.integers(-1, 2, 20000)
    spans = []
    for small in (False, True):
        lo, hi = np.zeros(count, np.int64), np.full(count, 4096, np.int64)
        edge_span(value.copy(), step, lo, hi, small)
        spans.append((lo, hi))
    np.testing.assert_array_equal(spans[0][0], spans[1][0])
    np.testing.assert_array_equal(spans[0][1], spans[1][1])
    sloped = slice(500, None)  # no step 0 there: the test for rows along the edge may be skipped
    lo, hi = np.zeros(count - 500, np.int64), np.full(count - 500, 4096, np.int64)
    edge_span(value[sloped].copy(), step[sloped], lo, hi, True, parallel=False)
    np.testing.assert_array_equal(lo, spans[0][0][sloped])
    np.testing.assert_array_equal(hi, spans[0][1][sloped])
    # float_edge_span (the spans of blocks whose numbers are small, in float64): the same ends
    lo, hi = np.zeros(count), np.full(count, 4096.0)
    divisor = step.astype(np.float64)
    divisor[step == 0] = np.nan
    float_edge_span(-value.astype(np.float64), divisor, lo, hi)
    np.testing.assert_array_equal(lo, spans[0][0])
    np.testing.assert_array_equal(hi, spans[0][1])
    lo, hi = np.zeros(count - 500), np.full(count - 500, 4096.0)
    float_edge_span(-value[sloped].astype(np.float64), divisor[sloped], lo, hi, parallel=False)
    np.testing.assert_array_equal(lo, spans[0][0][sloped])
    np.testing.assert_array_equal(hi, spans[0][1][sloped])


def test_keys_from_two_halves_are_depth_keys():
    """The depth test's default keys written as two 32-bit halves (depth_buffer._standard_keys):
    depth_keys' int64 numbers, for -0.0, 0, 1, subnormals, NaN and triangle numbers up to 2^31 - 2."""
    from softraster import depth_buffer

    rng = np.random.default_rng(23)
    count = 20000
    depth = rng.random(count).astype(np.float32)
    depth[:6] = [-0.0, 0.0, 1.0, np.float32(1e-45), np.float32(1.1754942e-38), np.nan]
    triangle = rng.integers(0, depth_buffer.HALVES_TRIANGLES, count)
    triangle[:3] = [0, depth_buffer.HALVES_TRIANGLES - 1, 1]
    expected = depth_buffer.depth_keys(depth.copy(), triangle)
    got = depth_buffer._standard_keys(depth.copy(), triangle, nan_free=False)
    assert got.dtype == np.int64
    np.testing.assert_array_equal(got, expected)
    finite = ~np.isnan(depth)
    np.testing.assert_array_equal(depth_buffer._standard_keys(depth[finite].copy(), triangle[finite], nan_free=True),
                                  expected[finite])


def test_early_depth_test_drops_exactly_the_fragments_below_their_bound():
    """occlusion.early_depth_test keeps a fragment where the held key is at least its triangle's
    least key, drops it elsewhere (in order, fields together), and counts every fragment."""
    from softraster.occlusion import early_depth_test
    from softraster.rasterize import FragmentChunk

    rng = np.random.default_rng(24)
    buffer = rng.integers(0, 1 << 40, 5000)
    least = rng.integers(0, 1 << 40, 300)
    least[:50] = np.iinfo(np.int64).min  # none known: every fragment kept
    chunks = []
    for size in (1000, 0, 2500, 700):
        pixel = rng.integers(0, buffer.size, size)
        chunks.append(FragmentChunk(pixel, pixel % 100, pixel // 100, rng.integers(0, least.size, size)))
    seen = [0]
    got = list(early_depth_test(iter(chunks), buffer, least, seen))
    assert seen[0] == 4200
    kept = [np.flatnonzero(buffer[c.pixel] >= least[c.triangle]) for c in chunks]
    expected = [(c, k) for c, k in zip(chunks, kept) if k.size]
    assert len(got) == len(expected)
    for chunk, (source, index) in zip(got, expected):
        for name in ("pixel", "column", "row", "triangle"):
            np.testing.assert_array_equal(getattr(chunk, name), getattr(source, name)[index])


@pytest.mark.parametrize("size", [(1, 1), (7, 3), (64, 1030), (1024, 40)])
def test_covers_any_is_coverage_any(size):
    """Framebuffer.covers_any, searched band by band from the middle, is coverage.any()."""
    width, height = size
    rng = np.random.default_rng(width * 31 + height)
    images = [np.full((height, width), -1, np.int64) for _ in range(4)]
    images[1][0, 0] = 3  # a corner
    images[2][-1, -1] = 0  # the other corner, triangle 0
    images[3][rng.integers(height), rng.integers(width)] = 9
    for triangle_id in images:
        fb = sr.Framebuffer(color=np.zeros((height, width, 4), np.float32), depth=np.ones((height, width), np.float32),
                            triangle_id=triangle_id, bary=np.zeros((height, width, 3), np.float32))
        assert fb.covers_any() == bool(fb.coverage.any())


def test_plane_barycentrics_are_the_exact_ones_to_a_few_ulps():
    """interpolate.plane_barycentrics of the perspective planes against exact rational arithmetic
    from the same float32 corners and float64 1 / w: lambda_k = (E_k / w_k) / sum_j (E_j / w_j) to
    within 16 roundings of the triangle's own terms (2 R^2 / w, R its reach from the pixel), for
    triangles from a pixel to the whole window anywhere in a 4096-pixel window, pixels anywhere in
    their box (and the screen-space b_k of the edge planes likewise)."""
    from softraster.interpolate import edge_planes, perspective_planes, plane_barycentrics

    rng = np.random.default_rng(26)
    count = 400
    scale = 10.0 ** rng.uniform(0, np.log10(4000), (count, 1, 1))
    corners = (rng.uniform(0, 4096, (count, 1, 2)) + rng.uniform(-1, 1, (count, 3, 2)) * scale).astype(np.float32)
    inv_w = 10.0 ** rng.uniform(-3, 1, (count, 3))
    low, high = np.floor(corners.min(axis=1)), np.floor(corners.max(axis=1))
    column = rng.integers(low[:, 0], high[:, 0] + 1)
    row = rng.integers(low[:, 1], high[:, 1] + 1)
    edges, origin = edge_planes(corners)
    planes = perspective_planes(edges, inv_w)
    # the same planes about the window's origin (the centre of pixel (0, 0)): not within the bound
    centre = np.full_like(origin, 0.5)
    shift = centre - origin
    global_planes = planes.copy()
    global_planes[:, :, 0] = (planes[:, :, 0] + planes[:, :, 1] * shift[:, 0:1]) + planes[:, :, 2] * shift[:, 1:2]
    outside = 0
    for name, chosen, weights, where in (("perspective", planes, inv_w, origin), ("screen", edges, np.ones_like(inv_w), origin),
                                         ("window origin", global_planes, inv_w, centre)):
        got = plane_barycentrics(chosen, where, column, row)
        for n in range(count):
            p = (Fraction(int(column[n])) + Fraction(1, 2), Fraction(int(row[n])) + Fraction(1, 2))
            v = [(Fraction(float(corners[n, k, 0])), Fraction(float(corners[n, k, 1]))) for k in range(3)]
            area = [(v[(k + 1) % 3][0] - p[0]) * (v[(k + 2) % 3][1] - p[1]) - (v[(k + 1) % 3][1] - p[1]) * (v[(k + 2) % 3][0] - p[0])
                    for k in range(3)]
            q = [area[k] * Fraction(float(weights[n, k])) for k in range(3)]
            total = sum(q)
            if total == 0:
                continue
            # the triangle's own size: R, the farthest a corner is from p (or p from the origin o), in pixels;
            # every term of the planes is at most 2 R^2 / w (a plane about the window's origin is not)
            reach = max(max(abs(float(c) - float(x)) for c, x in zip(v[k], p)) for k in range(3)) + 1.0
            size = 2.0 * reach ** 2 * float(weights[n].max())
            bound = 16 * 2.0 ** -52 * size / abs(float(total)) + 2.0 ** -50
            within = all(abs(Fraction(float(got[n, k])) - q[k] / total) <= Fraction(bound) for k in range(3))
            if name == "window origin":
                outside += not within
            else:
                assert within, (name, n)
    assert outside > count // 20, "planes about the window's origin would pass the bound: it tests nothing"


def test_float32_quantum_from_the_exponent_bits_is_frexps():
    """The grid spacing of float32 values, read from the exponent field, equals its definition
    2^max(e - 24, -149) with frexp's e (inf for zeros), for every exponent, subnormals included."""
    from softraster.interpolate import _float32_quantum

    rng = np.random.default_rng(11)
    exponents = np.arange(256, dtype=np.uint32) << 23  # every biased exponent (255: inf / NaN, left out)
    bits = (rng.integers(0, 1 << 23, (256, 64), dtype=np.uint32) | exponents[:, None]).ravel()
    values = bits.view(np.float32)
    values = values[np.isfinite(values)]
    values = np.concatenate([values, -values, [0.0, -0.0]]).astype(np.float64)
    _, exponent = np.frexp(values)
    expected = np.ldexp(1.0, np.maximum(exponent - 24, -149))
    expected[values == 0] = np.inf
    np.testing.assert_array_equal(_float32_quantum(values), expected)



def test_spans_in_float64_and_in_integers_are_the_same_fragments(monkeypatch):
    """span_fragments finds its spans in float64 where every edge number is small
    (float_edge_span) and in int64 otherwise (edge_span): the same fragments in the same order."""
    from softraster import rasterize as rasterize_module
    from softraster.backends import clip_coordinates
    from softraster.clipping import clip_triangles
    from softraster.triangle_setup import setup_triangles

    mesh, size = sr.primitives.icosphere(3), (331, 217)
    camera = sr.Camera(eye=(0.4, 0.2, 1.6), near=0.1)  # large and small triangles, rows along edges
    triangles = setup_triangles(clip_triangles(clip_coordinates(mesh, camera, size), mesh.faces), size)
    index = np.arange(triangles.face.size)
    bounds = rasterize_module.pixel_bounds(triangles.fixed, size)
    index = index[(bounds[0] <= bounds[2]) & (bounds[1] <= bounds[3])]

    def fragments():
        chunks = list(rasterize_module.span_fragments(triangles, index, bounds[:, index], size[0]))
        return [np.concatenate([getattr(chunk, name) for chunk in chunks]) for name in ("pixel", "triangle")]

    calls = {"float": 0, "int": 0}
    for name, kind in (("float_edge_span", "float"), ("edge_span", "int")):
        def counted(*args, _function=getattr(rasterize_module, name), _kind=kind, **kwargs):
            calls[_kind] += 1
            return _function(*args, **kwargs)
        monkeypatch.setattr(rasterize_module, name, counted)
    in_float = fragments()
    assert calls["int"] == 0 and calls["float"] > 0  # every block in float64
    monkeypatch.setattr(rasterize_module, "FLOAT_QUOTIENT_BELOW", 0)  # no block is small: int64 throughout
    in_integers = fragments()
    assert calls["int"] == calls["float"] > 0
    assert in_float[0].size > 20000
    for got, expected in zip(in_float, in_integers):
        np.testing.assert_array_equal(got, expected)


def test_errstate_reaches_a_workers_task():
    """workers.Workers runs each task in a copy of the submitting thread's context, so that numpy's
    error state (np.errstate, a context variable) is the caller's in the pool's threads too (the
    engine's float-error silencing, quiet_float_errors, and a caller's np.errstate reach the depth
    keys and the shading that run there): a task submitted under a state sees that state."""
    from softraster import workers

    pool = workers.Workers(workers.ThreadPoolExecutor(max_workers=1))
    try:
        with np.errstate(all="raise"):
            state = pool.submit(np.geterr).result()
        assert state["invalid"] == "raise" and state["divide"] == "raise"
        with np.errstate(all="ignore"):
            state = pool.submit(np.geterr).result()
        assert state["invalid"] == "ignore"
    finally:
        pool.executor.shutdown()
