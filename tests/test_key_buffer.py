"""The depth buffer decoded band by band (issue 12): :class:`softraster.depth_buffer.KeyBuffer`'s
bands of rows hold the frame's winners in order, the pieces of ``fragment_blocks`` made from it are
those made from the whole frame's winners, bit for bit, and the framebuffer each piece fills band
by band is the one filled first and written into. With the exact pixel centres and the clipped
pieces' barycentrics written as ordered sums."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import softraster as sr
from softraster import clipping, triangle_setup, workers
from softraster.backends import vertex_output
from softraster.conventions import MAX_PIXELS, MAX_SIDE, pixel_centres
from softraster.depth_buffer import (DEPTH_FORMATS, DEPTH_MODES, STANDARD, DepthSetup, KeyBuffer, clear_key, cleared_buffer,
                                     depth_setup)
from softraster.errors import ParameterError
from softraster.fragments import PendingFragments, fill_image, fragment_blocks, interpolate_fragments
from softraster.interpolate import no_negative_zeros, original_barycentrics
from softraster.occlusion import occlusion_key_buffer
from softraster.pipeline import assemble_framebuffer

SETUPS = list(itertools.product(DEPTH_FORMATS, DEPTH_MODES))


def _same(first, second) -> bool:
    """Whether two arrays (or None) hold the same bytes: a bool, so that a failing assert reports
    at once (pytest would diff the bytes of whole images)."""
    if first is None or second is None:
        return first is None and second is None
    first, second = np.ascontiguousarray(first), np.ascontiguousarray(second)
    return first.dtype == second.dtype and first.shape == second.shape and \
        bool(np.array_equal(first.reshape(-1).view(np.uint8), second.reshape(-1).view(np.uint8)))


def _tested(mesh, camera, size, setup):
    """The KeyBuffer of a render of ``mesh`` and the triangles it names."""
    clip = vertex_output(mesh, camera, size, depth_mode=setup.mode).clip
    clipped = clipping.clip_triangles(clip, mesh.faces, setup.clip_range)
    triangles = triangle_setup.setup_triangles(clipped, size, "none", True, setup.clip_range)
    return occlusion_key_buffer(triangles, size, setup), triangles


CASES = [  # (mesh, camera, size): far, near-clipped (pieces), one column, one row, nothing in view
    (sr.primitives.icosphere(2), sr.Camera(eye=(0.0, 0.0, 3.0)), (173, 97)),
    (sr.primitives.icosphere(2), sr.Camera(eye=(0.0, 0.0, 1.05), near=0.1), (64, 80)),
    (sr.primitives.torus(), sr.Camera(eye=(0.3, 0.2, 2.5)), (1, 57)),
    (sr.primitives.torus(), sr.Camera(eye=(0.3, 0.2, 2.5)), (61, 1)),
    (sr.primitives.cube(), sr.Camera(eye=(0.0, 0.0, -3.0), target=(0.0, 0.0, -6.0)), (40, 30)),
]


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("depth_format, depth_mode", SETUPS)
def test_bands_hold_the_whole_frames_winners_in_order(case, depth_format, depth_mode):
    mesh, camera, size = CASES[case]
    setup = depth_setup(depth_format, depth_mode)
    buffer, triangles = _tested(mesh, camera, size, setup)
    whole = buffer.visible()
    assert triangles.any_clipped == (case in (1, 2, 3)) and (whole.pixel.size == 0) == (case == 4)
    # independently of the decoder: a pixel is covered where its key names a triangle (low 32 bits)
    low = buffer.keys & 0xFFFFFFFF
    np.testing.assert_array_equal(whole.pixel, np.flatnonzero(low))
    np.testing.assert_array_equal(whole.triangle, low[whole.pixel] - 1)
    if setup.bits is None and not setup.reversed:
        assert _same(whole.depth, (buffer.keys[whole.pixel] >> 32).astype(np.int32).view(np.float32))
    np.testing.assert_array_equal(buffer.row_counts(), np.count_nonzero(low.reshape(size[1], size[0]), axis=1))
    for most in sorted({size[0], 100 if size[0] <= 100 else size[0], 1 << 15}):
        bands = buffer.ranges(most)
        assert bands[0][0] == 0 and bands[-1][1] == size[1]
        assert all(a[1] == b[0] for a, b in zip(bands, bands[1:]))  # consecutive, every row once
        assert all(count <= most for *_, count in bands)
        assert sum(count for *_, count in bands) == whole.pixel.size
        for row0, row1, first, count in bands:
            part = buffer.visible_in(row0, row1)
            chosen = slice(first, first + count)
            assert part.pixel.size == count
            again, covered = buffer.band(row0, row1)  # and the band's coverage: exactly its winners' pixels
            assert covered.shape == (row1 - row0, size[0]) and covered.dtype == bool
            assert _same(np.flatnonzero(covered) + row0 * size[0], part.pixel) and _same(again.pixel, part.pixel)
            for name in ("pixel", "triangle", "depth", "code"):
                assert _same(getattr(part, name), None if getattr(whole, name) is None
                             else getattr(whole, name)[chosen]), name


def test_bands_narrower_than_a_row_are_refused():
    mesh, camera, size = CASES[0]
    buffer, _ = _tested(mesh, camera, size, depth_setup())
    with pytest.raises(ParameterError, match="most"):
        buffer.ranges(size[0] - 1)


def test_a_unorm_buffer_needs_its_width():
    mesh, camera, size = CASES[0]
    buffer, triangles = _tested(mesh, camera, size, depth_setup("unorm16"))
    with pytest.raises(ParameterError, match="width"):
        KeyBuffer(buffer.keys, triangles, buffer.setup, None, 0)


@pytest.mark.parametrize("case", [0, 1, 4])
@pytest.mark.parametrize("depth_format, depth_mode", [("float32", "standard"), ("unorm16", "reversed"),
                                                      ("unorm24", "standard")])
def test_pieces_of_the_buffer_are_those_of_the_whole_frame(case, depth_format, depth_mode):
    mesh, camera, size = CASES[case]
    setup = depth_setup(depth_format, depth_mode)
    buffer, triangles = _tested(mesh, camera, size, setup)
    whole = interpolate_fragments(buffer.visible(), triangles, size)
    assert _same(whole.depth_code, buffer.visible().code)
    pending = list(fragment_blocks(buffer, triangles, size, block=300, lazy=True))
    assert all(isinstance(p, PendingFragments) and p.rows is not None for p in pending)
    assert [p.rows for p in pending] == [band[:2] for band in buffer.ranges(300)]
    pieces = [p() for p in pending]
    assert [p.count for p in pieces] == [p.count for p in pending]
    assert [p.start for p in pending] == list(np.cumsum([0] + [p.count for p in pieces])[:-1])
    for name in ("pixel", "face", "bary", "depth", "front_facing", "depth_code"):
        joined = None if getattr(whole, name) is None else np.concatenate([getattr(p, name) for p in pieces])
        assert _same(joined, getattr(whole, name)), name
    eager = list(fragment_blocks(buffer, triangles, size, block=300))
    assert all(_same(a.bary, b.bary) for a, b in zip(eager, pieces))


@pytest.mark.parametrize("case", [0, 1, 4])
@pytest.mark.parametrize("depth_format, depth_mode", [("float32", "standard"), ("float32", "reversed"),
                                                      ("unorm16", "reversed_infinite"), ("unorm24", "standard")])
@pytest.mark.parametrize("threads", [1, 2])
def test_the_framebuffer_filled_band_by_band_is_the_one_filled_first(case, depth_format, depth_mode, threads,
                                                                     monkeypatch):
    monkeypatch.setattr(workers, "THREADS", threads)  # 2: the pieces are written by the pool's threads
    mesh, camera, size = CASES[case]
    setup = depth_setup(depth_format, depth_mode)
    buffer, triangles = _tested(mesh, camera, size, setup)
    visible = buffer.visible()
    background = (0.25, -0.0, 0.5, 0.75)

    def shade(part):  # a colour of every fragment's own numbers, so that a misplaced pixel shows
        return np.stack([part.bary[:, 0], part.depth, part.face * 0.5, part.front_facing * 1.0], axis=1)

    banded = assemble_framebuffer(size, fragment_blocks(buffer, triangles, size, block=200, lazy=True), None, shade,
                                  background, depth_format=setup.format, depth_mode=setup.mode)
    filled = assemble_framebuffer(size, interpolate_fragments(visible, triangles, size).chunks(200), visible.pixel.size,
                                  shade, background, depth_code=visible.code, depth_format=setup.format,
                                  depth_mode=setup.mode, threads=1)
    assert banded.arrays().keys() == filled.arrays().keys()
    for name, array in filled.arrays().items():
        assert _same(banded.arrays()[name], array), name
    if visible.pixel.size == 0:  # nothing in view: every pixel is the clear value
        assert _same(banded.color, np.broadcast_to(np.float32(background), banded.color.shape))


def test_a_standard_setup_equal_to_the_default_decodes_as_it():
    mesh, camera, size = CASES[0]
    buffer, triangles = _tested(mesh, camera, size, depth_setup())
    again = KeyBuffer(buffer.keys, triangles, DepthSetup(), size[0], 0).visible()  # equal, not the same object
    assert again.pixel.size > 0 and _same(again.depth, buffer.visible().depth)


def test_a_buffer_and_a_band_that_do_not_fit_are_refused():
    mesh, camera, size = CASES[0]
    buffer, triangles = _tested(mesh, camera, size, depth_setup())
    with pytest.raises(ParameterError, match="width"):
        KeyBuffer(buffer.keys[:-1], triangles, buffer.setup, size[0], 0)
    for rows in ((0, 0), (-1, 3), (5, 2), (0, size[1] + 1)):
        with pytest.raises(ParameterError, match="rows"):
            buffer.visible_in(*rows)
    empty = KeyBuffer(cleared_buffer(0), triangles, buffer.setup, None, 0).visible()
    assert empty.pixel.size == 0


def test_banded_pieces_must_hold_every_row_once():
    mesh, camera, size = CASES[0]
    buffer, triangles = _tested(mesh, camera, size, depth_setup())
    pieces = list(fragment_blocks(buffer, triangles, size, block=500, lazy=True))
    assert len(pieces) > 2
    shade = lambda part: np.zeros((part.count, 4))  # noqa: E731
    for broken in (pieces[:1] + pieces[2:], pieces[:-1], pieces + pieces[-1:]):
        with pytest.raises(ParameterError, match="pieces"):
            assemble_framebuffer(size, broken, None, shade, (0, 0, 0), threads=1)
    with pytest.raises(ParameterError, match="depth_code"):
        assemble_framebuffer(size, pieces, None, shade, (0, 0, 0), depth_code=np.zeros(3, np.uint32),
                             depth_format="unorm16")


def test_pieces_that_name_their_rows_cannot_be_mixed_with_others():
    mesh, camera, size = CASES[0]
    buffer, triangles = _tested(mesh, camera, size, depth_setup())
    pieces = list(fragment_blocks(buffer, triangles, size, block=500, lazy=True))
    mixed = [pieces[0], PendingFragments(pieces[1].start, pieces[1].count, pieces[1].make)] + pieces[2:]
    with pytest.raises(ParameterError, match="pieces"):
        assemble_framebuffer(size, mixed, None, lambda part: np.zeros((part.count, 4)), (0, 0, 0), threads=1)


def test_fill_image_fills_a_band_in_place():
    image = np.zeros((9, 5, 4), np.float32)
    band = fill_image(image[2:6], (1.0, -0.0, 0.5, 2.0))
    assert band.base is image or band.base is image.base
    expected = np.zeros_like(image)
    expected[2:6] = np.float32([1.0, -0.0, 0.5, 2.0])
    assert _same(image, expected)


def test_pixel_centres_are_exact_for_every_width():
    rng = np.random.default_rng(3)
    for width in (1, 2, 3, 7, 640, 1023, 1024, 4097, MAX_SIDE):
        height = min(MAX_SIDE, MAX_PIXELS // width)
        count = width * height
        pixel = np.unique(np.concatenate([rng.integers(0, count, 20000), [0, width - 1, width, count - width,
                                                                            count - 1]]))
        px, py = pixel_centres(pixel.astype(np.int64), width)
        row, column = np.divmod(pixel, width)
        assert px.dtype == py.dtype == np.float64
        assert _same(px, column + 0.5) and _same(py, row + 0.5), width


def test_original_barycentrics_are_the_ordered_sums_of_products():
    rng = np.random.default_rng(8)
    lam = rng.standard_normal((500, 3)) * 10.0 ** rng.integers(-8, 8, (500, 1))
    weights = rng.standard_normal((500, 3, 3))
    lam[:7] = 0.0
    weights[:7] = -1.0  # products -0.0: the sum is zero, and no_negative_zeros makes it +0.0
    got = no_negative_zeros(original_barycentrics(lam, weights))
    for n in range(lam.shape[0]):
        for v in range(3):  # Python floats: IEEE doubles, each product and sum rounded once
            terms = [float(lam[n, k]) * float(weights[n, k, v]) for k in range(3)]
            expected = (terms[0] + terms[1]) + terms[2] + 0.0
            assert got[n, v].tobytes() == np.float64(expected).tobytes()


@pytest.mark.parametrize("case", [0, 1, 2, 3])
def test_pieces_of_a_band_write_by_mask_what_scattering_by_index_writes(case):
    """The pieces decoded from a band write into it by boolean assignment (Fragments.in_band knows
    their coverage): the same bytes as the scatter by index, for every dtype and pixel shape the
    framebuffer has, NaN bit patterns included; a band the piece was not decoded from is written
    by index (nothing is assumed of it)."""
    mesh, camera, size = CASES[case]
    buffer, triangles = _tested(mesh, camera, size, depth_setup())
    width, height = size
    rng = np.random.default_rng(case)
    shapes = [((4,), np.float32), ((3,), np.float32), ((), np.float32), ((), np.int64)]
    checked = 0
    for pending in fragment_blocks(buffer, triangles, size, block=max(width, 200), lazy=True):
        row0, row1 = pending.rows
        piece = pending()
        band = piece.in_band(row0, row1)
        assert "_covered" in band.__dict__  # the mask path is taken
        plain = piece.in_band(row0, row1)
        plain.__dict__.pop("_covered")  # the same fragments, written by index
        for channels, dtype in shapes:
            values = rng.normal(size=(piece.count,) + channels).astype(dtype if dtype != np.int64 else np.float64)
            values = values.astype(dtype)
            if dtype == np.float32:
                values.reshape(-1)[::5] = np.float32("nan")
            by_mask, by_index = (np.full((row1 - row0, width) + channels, 7, dtype) for _ in range(2))
            band.image(values, None, out=by_mask)
            plain.image(values, None, out=by_index)
            assert _same(by_mask, by_index), (channels, dtype)
            # the whole-frame image, its band written through the flip of window rows
            whole = np.full((height, width) + channels, 7, dtype)
            expected = whole.copy()
            band.image(values, None, out=whole[sr.conventions.window_band_to_image(row0, row1, height)])
            rows, columns = height - 1 - piece.pixel // width, piece.pixel % width
            expected[rows, columns] = values
            assert _same(whole, expected)
            checked += piece.count
        if row1 - row0 > 1:  # another band than the piece's: no mask
            assert "_covered" not in piece.in_band(row0, row1 - 1).__dict__
    assert checked > 0


@pytest.mark.parametrize("width", [1000, 70000, None])
def test_row_counts_count_every_covered_pixel_of_long_rows(width):
    """KeyBuffer.row_counts sums a byte per pixel along the rows, as uint16 below 2^16 pixels a row
    and as int64 beyond (a buffer of unknown width is one row): count_nonzero's numbers."""
    rng = np.random.default_rng(25)
    pixels = 140000
    keys = np.full(pixels, clear_key(STANDARD), np.int64)
    covered = rng.random(pixels) < 0.97
    keys[covered] = (np.int64(np.float32(0.5).view(np.int32)) << 32) + 1
    buffer = KeyBuffer(keys, None, STANDARD, width, int(covered.sum()))
    row = buffer.row_width
    np.testing.assert_array_equal(buffer.row_counts(), np.count_nonzero(covered.reshape(-1, row), axis=1))
