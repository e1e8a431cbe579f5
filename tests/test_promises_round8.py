"""Promises of docstrings and docs that no other test held: found by an eighth round of planted
bugs (docs/testing.md), one test (or a small group) per surviving bug, in the modules the earlier
rounds covered least (rasterize, workers, camera, depth_buffer, interpolate, fragments,
triangle_setup, memory, depth, objects, golden_store, image_io and its OutputSet, stages).
Each compares with an independent truth: the documented contract or message, a
closed form, exact arithmetic, a count by hand or a brute-force computation; none with
softraster's own earlier output. Each test's docstring ends by naming the planted bug it catches."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import softraster as sr
from softraster.errors import ParameterError


# --------------------------------------------------------------------------- rasterize


@pytest.mark.parametrize("rows, width, budget", [
    ([3], [10], 5),  # every row alone is more than the budget: one row a block
    ([2, 1, 4], [3, 7, 2], 6),
    ([1, 1, 1, 1], [4, 4, 4, 4], 8),
    ([5], [1], 100),
])
def test_span_blocks_are_consecutive_runs_of_whole_rows_of_at_least_one_row(rows, width, budget):
    """rasterize._span_blocks: "consecutive runs of whole rows of at most ``budget`` samples (at
    least one row each)". Checked against the rows counted by hand: the runs cover 0 .. total
    without a gap, none is empty, and a run of several rows holds at most ``budget`` samples.
    (Catches ``stop = max(stop, first)``: an empty run (first, first), yielded for ever, where a
    single row is wider than the budget.)"""
    from softraster.rasterize import _span_blocks

    rows, width = np.array(rows, np.int64), np.array(width, np.int64)
    row_width = np.repeat(width, rows)  # the samples of each flat row, by hand
    total = int(rows.sum())
    blocks = list(itertools.islice(_span_blocks(rows, width, budget), total + 1))  # at most one run a row
    assert blocks[0][0] == 0 and blocks[-1][1] == total
    for (first, stop), (following, _) in zip(blocks, blocks[1:] + [(total, None)]):
        assert first < stop == following  # none empty, no gap
        assert stop - first == 1 or int(row_width[first:stop].sum()) <= budget


# --------------------------------------------------------------------------- workers


@pytest.mark.parametrize("value, expected", [
    (" 2 ", (2, None)),  # surrounding blanks are ignored
    ("\t16\n", (16, None)),
    ("", (1, None)),
])
def test_softraster_threads_takes_whole_numbers_up_to_the_maximum(monkeypatch, value, expected):
    """workers._default_threads: "a whole number 1 .. THREADS_MAX; unset or empty: 1", the value
    taken with its surrounding blanks stripped. (Catches a missing ``.strip()``, which refused
    " 2 " with a warning and used 1 thread.)"""
    from softraster import workers

    assert workers.THREADS_MAX == 256
    monkeypatch.setenv("SOFTRASTER_THREADS", value)
    assert workers._default_threads() == expected


@pytest.mark.parametrize("in_flight", [1, 3])
def test_run_in_order_keeps_at_most_in_flight_items_ahead_of_consume(in_flight):
    """workers.run_in_order: with workers, ``function`` runs "at most ``in_flight`` items ahead of
    ``consume``", and every item is consumed in order. Counted by hand: when item k is consumed,
    the items drawn from the iterator are at most k + 1 + in_flight. (Catches the bound
    ``len(pending) > in_flight + 1``: one item more in flight.)"""
    from concurrent.futures import ThreadPoolExecutor

    from softraster.workers import Workers, run_in_order

    drawn, consumed, ahead = [], [], []

    def items():
        for k in range(10):
            drawn.append(k)
            yield (k,)

    def consume(item, result):
        ahead.append(len(drawn) - len(consumed) - 1)  # items drawn beyond this one
        consumed.append((item[0], result))

    with ThreadPoolExecutor(max_workers=2) as executor:
        run_in_order(Workers(executor), lambda k: k * k, items(), consume, in_flight)
    assert consumed == [(k, k * k) for k in range(10)]
    assert max(ahead) == in_flight  # reached (10 items > in_flight), never passed


# --------------------------------------------------------------------------- camera


def test_camera_replace_keeps_every_field_it_is_not_given():
    """Camera.replace: "a copy with some fields changed": the others are the camera's own, each
    field checked against the values given by hand."""
    camera = sr.Camera(eye=(1.0, 2.0, 9.0), target=(0.5, -1.0, 0.0), up=(1.0, 0.0, 0.0), fov_y=30.0, near=0.5, far=40.0)
    for field, value in (("eye", (3.0, 3.0, 3.0)), ("target", (0.0, 0.0, 1.0)), ("up", (0.0, 0.0, 1.0)),
                         ("fov_y", 60.0), ("near", 2.0), ("far", 80.0)):
        copy = camera.replace(**{field: value})
        expected = dict(eye=(1.0, 2.0, 9.0), target=(0.5, -1.0, 0.0), up=(1.0, 0.0, 0.0), fov_y=30.0, near=0.5,
                        far=40.0)
        expected[field] = value
        assert {name: getattr(copy, name) for name in expected} == expected


# --------------------------------------------------------------------------- depth_buffer


def test_a_key_buffer_of_width_zero_is_refused_by_name():
    """KeyBuffer: width is "the width W of the buffer's pixels (W x H)"; 0 is a ParameterError
    naming width (not a ZeroDivisionError of ``size % 0``). (Catches ``self.width < 0``.)"""
    from softraster.depth_buffer import STANDARD, KeyBuffer

    with pytest.raises(ParameterError) as error:
        KeyBuffer(np.zeros(12, np.int64), None, STANDARD, 0, 0)
    assert str(error.value) == "width: expected the width W of the buffer's 12 pixels (W x H), got 0"


@pytest.mark.parametrize("width", [(1 << 16) - 1, 1 << 16])
def test_row_counts_of_a_fully_covered_row_of_65536_pixels(width):
    """KeyBuffer.row_counts: how many pixels of each row are covered. A row of exactly 2^16
    pixels, every one covered (key 0 < the clear key), counts 2^16, by hand; a uint16 sum would
    wrap to 0 (it is used only "where a row has fewer than 2^16 pixels"). (Catches
    ``width <= (1 << 16)`` for the uint16 count.)"""
    from softraster.depth_buffer import STANDARD, KeyBuffer

    buffer = KeyBuffer(np.zeros(2 * width, np.int64), None, STANDARD, width, 0)
    np.testing.assert_array_equal(buffer.row_counts(), [width, width])


@pytest.mark.parametrize("setup", [("unorm16", "standard"), ("unorm24", "reversed"), ("float32", "reversed")])
def test_a_nan_depth_fails_the_depth_test_beside_finite_ones(setup):
    """depth_buffer.wins_depth_test: "NaN never wins", also when the other fragments of the call
    are finite (a unorm NaN is stored as code 0, the nearest code: its key must fail anyway). By
    hand: against the cleared buffer, the finite fragment wins and the NaN one does not.
    (Catches the failing key given only where *every* depth is NaN, ``nan.all()``.)"""
    from softraster.depth_buffer import depth_setup, stored_value, wins_depth_test

    chosen = depth_setup(*setup)
    clear = stored_value(np.array([chosen.clear_depth] * 2, np.float32), chosen)
    wins = wins_depth_test(np.array([np.nan, 0.5], np.float32), np.array([0, 1]), clear,
                           np.array([-1, -1]), chosen)
    assert wins.tolist() == [False, True]


# --------------------------------------------------------------------------- interpolate


def test_edge_planes_are_set_up_about_the_centre_of_corner_zeros_pixel():
    """interpolate.edge_planes: "origin = (floor(x_0) + 0.5, floor(y_0) + 0.5), the centre of
    corner 0's pixel", and ``planes[t, k] = (E_k(o), a.y - b.y, b.x - a.x)`` with ``E_k(p)``
    twice the signed area of (p, a, b): written out by hand for a corner 0 at (2.75, 5.25) (not
    rounded to the nearest centre, (3.5, 5.5)). (Catches ``rint`` for ``floor``.)"""
    from softraster.interpolate import edge_planes

    corners = np.array([[[2.75, 5.25], [9.0, 5.0], [4.0, 11.5]]], np.float32)
    planes, origin = edge_planes(corners)
    assert origin.tolist() == [[2.5, 5.5]]
    o = (2.5, 5.5)
    for k in range(3):
        a, b = corners[0, (k + 1) % 3].astype(float), corners[0, (k + 2) % 3].astype(float)
        twice_area = (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        assert planes[0, k].tolist() == [twice_area, a[1] - b[1], b[0] - a[0]]


# --------------------------------------------------------------------------- fragments


def _no_triangles(size):
    """The SetupTriangles of an empty mesh (nothing covers anything)."""
    from softraster.clipping import clip_triangles
    from softraster.triangle_setup import setup_triangles

    return setup_triangles(clip_triangles(np.zeros((0, 4), np.float32), np.zeros((0, 3), np.int64)), size)


def test_fragment_blocks_of_nothing_visible_is_one_empty_piece():
    """fragments.fragment_blocks: "One empty piece when nothing is visible", from Visible winners
    and from a KeyBuffer alike; and Fragments.chunks, which it gives "bit for bit", yields one
    empty piece too. (Catches ``range(0, visible.pixel.size, block)`` and ``range(0, self.count,
    size)``: no piece at all.)"""
    from softraster.depth_buffer import STANDARD, KeyBuffer, Visible, cleared_buffer
    from softraster.fragments import fragment_blocks

    size = (5, 3)
    triangles = _no_triangles(size)
    empty = Visible(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.float32), 0)
    pieces = list(fragment_blocks(empty, triangles, size))
    assert [piece.count for piece in pieces] == [0]
    assert [piece.count for piece in pieces[0].chunks()] == [0]
    keys = KeyBuffer(cleared_buffer(15), triangles, STANDARD, 5, 0)
    assert [piece.count for piece in fragment_blocks(keys, triangles, size)] == [0]


def test_fragment_blocks_of_a_key_buffer_take_whole_rows_when_the_block_is_smaller_than_a_row():
    """fragments.fragment_blocks: the pieces of a KeyBuffer are bands of whole rows, "up to a
    row's W when ``block`` is smaller than that" (not a ParameterError of ranges). With nothing
    covered: one band of every row, by hand. (Catches ``visible.ranges(block)``.)"""
    from softraster.depth_buffer import STANDARD, KeyBuffer, cleared_buffer
    from softraster.fragments import fragment_blocks

    size = (6, 4)
    triangles = _no_triangles(size)
    keys = KeyBuffer(cleared_buffer(24), triangles, STANDARD, 6, 0)
    pieces = list(fragment_blocks(keys, triangles, size, block=1, lazy=True))
    assert [(piece.start, piece.count, piece.rows) for piece in pieces] == [(0, 0, (0, 4))]


# --------------------------------------------------------------------------- triangle_setup


@pytest.mark.parametrize("cull", [np.array(["back"]), np.array(["back", "none"]), ["back"], 1])
def test_validate_cull_refuses_anything_but_a_mode_string(cull):
    """triangle_setup.validate_cull: "``cull`` if it is one of CULL_MODES, else ParameterError":
    an array or list holding a mode is not a mode (not returned as if it were, nor a ValueError
    of an array's truth value). (Catches the ``isinstance(cull, str)`` test dropped.)"""
    from softraster.triangle_setup import validate_cull

    assert validate_cull("back") == "back"
    with pytest.raises(ParameterError) as error:
        validate_cull(cull)
    assert error.value.parameter == "cull"


# --------------------------------------------------------------------------- memory


def test_a_block_of_exactly_large_from_bytes_starts_on_a_large_page():
    """memory.frame_arrays: arrays start "on a LARGE_PAGE boundary from LARGE_FROM bytes": an
    array of exactly 4 MiB starts on a 2 MiB boundary. (Catches ``size > LARGE_FROM``.)"""
    from softraster import memory

    assert memory.LARGE_FROM == 1 << 22 and memory.LARGE_PAGE == 1 << 21
    exactly, = memory.frame_arrays([((1 << 22,), np.uint8)])
    assert exactly.ctypes.data % (1 << 21) == 0
    assert exactly.nbytes == 1 << 22


def test_blocks_are_tracked_up_to_exactly_recycle_bytes_and_dropped_oldest_first(monkeypatch):
    """memory: "up to RECYCLE_BYTES of blocks are tracked", and room is made by "dropping unused
    tracked ones of other sizes, oldest first", a recycled block being "now the newest". By hand,
    with RECYCLE_BYTES = 10,000 and blocks of 3,000, 4,000 and 5,000 bytes (an array of n bytes
    takes a block of n + 64): 3,000 + 4,000 + 3,000 is exactly 10,000, all tracked; then, with only
    A (3,000) and B (4,000) tracked, A used again is the newest, so a 5,000-byte block drops B,
    leaving 3,000 + 5,000. (Catches ``held + nbytes < RECYCLE_BYTES`` and a recycled block left
    in its old place, which would drop A and leave 4,000 + 5,000.)"""
    from softraster import memory

    assert memory.COUNTED  # CPython with the GIL, as this project runs
    sizes = lambda: sorted(block.size for block in memory._tracked)  # noqa: E731
    monkeypatch.setattr(memory, "RECYCLE_BYTES", 10_000)
    monkeypatch.setattr(memory, "_tracked", [])
    full = memory.frame_arrays([((3000 - 64,), np.uint8), ((4000 - 64,), np.uint8), ((3000 - 64,), np.uint8)])
    assert sizes() == [3000, 3000, 4000] and memory.recycled_bytes() == 10_000  # exactly full: all tracked
    del full
    monkeypatch.setattr(memory, "_tracked", [])
    first = memory.frame_arrays([((3000 - 64,), np.uint8), ((4000 - 64,), np.uint8)])  # A, then B
    assert sizes() == [3000, 4000]
    del first
    again = memory.frame_arrays([((3000 - 64,), np.uint8)])  # A again: now the newest, B the oldest
    del again
    kept = memory.frame_arrays([((5000 - 64,), np.uint8)])
    assert sizes() == [3000, 5000] and memory.recycled_bytes() == 8000
    del kept


# --------------------------------------------------------------------------- depth


def test_a_near_plane_of_exactly_1e18_is_in_the_analysis_domain():
    """depth.analysis_planes: near and far are "both finite distances in [1e-18, 1e18]": near =
    1e18 is inside, so with far = 2e18 the error names far (beyond the domain), not near.
    (Catches ``n < ANALYSIS_MAX``.)"""
    from softraster.depth import analysis_planes

    with pytest.raises(ParameterError) as error:
        analysis_planes(1e18, 2e18)
    assert error.value.parameter == "far"
    assert str(error.value).startswith("far: expected a distance in [1e-18, 1e18]")
    with pytest.raises(ParameterError) as error:
        analysis_planes(1.5e18, 2e18)
    assert error.value.parameter == "near"


@pytest.mark.parametrize("fmt", ["unorm16", "float32"])
def test_decode_refuses_booleans_as_stored_values(fmt):
    """depth.decode: stored values must be "numbers" (integer or float codes); a boolean array is
    the ParameterError naming stored, not codes 0 and 1. (Catches ``kind not in "biuf"``.)"""
    from softraster.depth import decode

    assert decode(np.array([0, 65535]), "unorm16").tolist() == [0.0, 1.0]
    with pytest.raises(ParameterError, match=r"^stored: expected numbers"):
        decode(np.array([True, False]), fmt)


# --------------------------------------------------------------------------- objects


def test_split_faces_takes_unsigned_face_indices():
    """objects.split_faces: ``combined_id`` is "a numpy array of integer face indices"; an
    unsigned array is one (uint8, uint32: no -1 in it), split by hand: faces 0, 1 of the first
    object (2 faces) and 0 of the second. (Catches the dtype test ``kind not in "i"``.)"""
    from softraster.objects import combine, split_faces

    mesh = sr.Mesh(positions=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float),
                   faces=np.array([[0, 1, 2], [1, 3, 2]]))
    combined = combine([sr.Object(mesh), sr.Object(mesh)])
    for dtype in (np.uint8, np.uint32, np.int16):
        triangle_id, object_id = split_faces(np.array([[0, 1], [2, 3]], dtype), combined)
        assert triangle_id.tolist() == [[0, 1], [0, 1]] and object_id.tolist() == [[0, 0], [1, 1]]


def test_an_empty_object_list_is_refused_with_the_message_of_its_name():
    """objects.as_objects: an empty list names ``name``; for sr.render's ``mesh`` a Mesh is offered
    too ("a softraster.Mesh or a non-empty list of softraster.Object"), for any other name only
    "a non-empty list of softraster.Object". (Catches the two messages swapped.)"""
    from softraster.objects import as_objects

    with pytest.raises(ParameterError) as error:
        as_objects([])
    assert str(error.value) == "mesh: expected a softraster.Mesh or a non-empty list of softraster.Object, got '[]'"
    with pytest.raises(ParameterError) as error:
        as_objects([], "objects")
    assert str(error.value) == "objects: expected a non-empty list of softraster.Object, got '[]'"


# --------------------------------------------------------------------------- golden_store


def _golden_entry(name):
    """A manifest entry of the documented shape (softraster.golden_store._entry_problem), by hand."""
    digest = "0" * 64
    return {"name": name, "scene_file": f"{name}.json", "backend": "numpy", "renderer": "softraster",
            "parameters": {}, "scene_sha256": digest, "covered_pixels": 0,
            "outputs": {"png": {"file": f"{name}.png", "sha256": digest, "bytes": 0},
                        "npz": {"file": f"{name}.npz", "sha256": digest, "bytes": 0}}}


def _write_manifest(folder, scenes, version=1):
    import json

    from softraster.golden_store import MANIFEST_FORMAT

    data = {"format": MANIFEST_FORMAT, "format_version": version, "softraster_version": "0.0-test", "scenes": scenes}
    (folder / "manifest.json").write_text(json.dumps(data))
    return str(folder)


def test_a_manifest_naming_a_scene_twice_is_corrupt(tmp_path):
    """golden_store.read_manifest: a malformed scene entry is a GoldenError; two entries of one
    name are "scene '<name>' appears twice" (the entries themselves valid, by hand). (Catches the
    duplicate test dropped.)"""
    from softraster.errors import GoldenError
    from softraster.golden_store import read_manifest

    folder = _write_manifest(tmp_path, [_golden_entry("a"), _golden_entry("b")])
    assert [entry["name"] for entry in read_manifest(folder)["scenes"]] == ["a", "b"]
    folder = _write_manifest(tmp_path, [_golden_entry("a"), _golden_entry("b"), _golden_entry("a")])
    with pytest.raises(GoldenError, match=r"corrupt manifest: scene 'a' appears twice$"):
        read_manifest(folder)


def test_a_manifest_version_of_true_is_not_the_integer_1(tmp_path):
    """golden_store.read_manifest: "format_version must be an integer": JSON true is refused
    (Python's True == 1 would pass for version 1). (Catches the bool test dropped.)"""
    from softraster.errors import GoldenError
    from softraster.golden_store import read_manifest

    folder = _write_manifest(tmp_path, [_golden_entry("a")], version=True)
    with pytest.raises(GoldenError, match=r"corrupt manifest: format_version must be an integer, got True$"):
        read_manifest(folder)


def test_a_manifest_digest_in_capitals_is_not_a_sha256(tmp_path):
    """golden_store: the digests are sha256 hex as hashlib writes them, 64 lower-case digits
    (``_hex64``); capitals are a malformed entry. (Catches ``[0-9a-fA-F]``.)"""
    from softraster.errors import GoldenError
    from softraster.golden_store import read_manifest

    entry = _golden_entry("a")
    entry["scene_sha256"] = "AB" * 32
    folder = _write_manifest(tmp_path, [entry])
    with pytest.raises(GoldenError, match=r"corrupt manifest: scene a: 'scene_sha256' missing or not a sha256$"):
        read_manifest(folder)


def test_a_manifest_entry_of_an_unknown_backend_is_corrupt(tmp_path):
    """golden_store: an entry's backend is one of BACKENDS ("numpy", "gl"); another is the
    malformed entry "unknown backend 'vulkan'". (Catches the backend test dropped.)"""
    from softraster.errors import GoldenError
    from softraster.golden_store import BACKENDS, read_manifest

    assert BACKENDS == ("numpy", "gl")
    entry = _golden_entry("a")
    entry["backend"] = "vulkan"
    with pytest.raises(GoldenError, match=r"corrupt manifest: scene a: unknown backend 'vulkan'$"):
        read_manifest(_write_manifest(tmp_path, [entry]))


# --------------------------------------------------------------------------- image_io


@pytest.mark.parametrize("shape", [(0, 4, 3), (4, 0, 4), (0, 0)])
def test_an_image_without_pixels_is_refused_by_name(shape):
    """image_io: colour is "(H, W, 4|3) ... or (H, W) gray" of at least one pixel; an image of no
    row or no column is the ParameterError naming color and its shape (not an error of Pillow's
    writer). (Catches the H >= 1, W >= 1 test dropped.)"""
    from softraster.image_io import image_bytes

    with pytest.raises(ParameterError) as error:
        image_bytes(np.zeros(shape, np.float32))
    assert error.value.parameter == "color"
    assert str(error.value).startswith("color: expected an (H, W, 4), (H, W, 3) or (H, W) array, got (")


def test_an_image_exactly_at_its_formats_side_limit_is_written():
    """image_io.IMAGE_SIDE_LIMITS: the largest (width, height) a format holds; an image "beyond"
    it is refused. WebP's 16383 pixels wide is written (a RIFF/WEBP file), 16384 is the documented
    OutputError. (Catches ``width >= limit[0]``.)"""
    from softraster.errors import OutputError
    from softraster.image_io import IMAGE_SIDE_LIMITS, image_bytes

    assert IMAGE_SIDE_LIMITS["WEBP"] == (16383, 16383)
    data = image_bytes(np.zeros((1, 16383, 3), np.uint8), "WEBP")
    assert data[:4] == b"RIFF" and data[8:12] == b"WEBP"
    with pytest.raises(OutputError, match=r"^WEBP images are at most 16383 pixels wide and 16383 high; this one is "
                                          r"16384x1 \(PNG or TIFF hold it\)$"):
        image_bytes(np.zeros((1, 16384, 3), np.uint8), "WEBP")


def test_the_nan_warning_counts_pixels_not_rows_or_channels():
    """image_io: "warns when float colour has NaN, written as 0", counting pixels: by hand, one
    pixel with NaN in two channels and one with NaN in one channel are 2 pixels (not 3 channels).
    (Catches the NaN test taken along the wrong axis.)"""
    from softraster.errors import SoftrasterWarning
    from softraster.image_io import image_bytes

    colour = np.full((2, 3, 4), 0.5, np.float32)
    colour[0, 0, :2] = np.nan
    colour[1, 1, 3] = np.nan
    with pytest.warns(SoftrasterWarning) as caught:
        image_bytes(colour)
    assert [str(w.message) for w in caught] == ["color: 2 pixel(s) with NaN written as 0 (black)"]


def test_unorm8_takes_booleans_as_zero_and_one():
    """image_io.to_unorm8: ParameterError only "for anything but real numbers (strings, objects,
    complex)"; numpy booleans are the numbers 0 and 1: codes 0 and 255, as round(c * 255).
    (Catches booleans refused, ``kind not in "iuf"``.)"""
    from softraster.image_io import to_unorm8

    assert to_unorm8(np.array([[True, False, True]])).tolist() == [[255, 0, 255]]
    with pytest.raises(ParameterError):
        to_unorm8(np.array([1 + 2j]))


def test_sixteen_bit_gray_is_read_rounded_to_eight_bits(tmp_path):
    """image_io.read_png: "16-bit gray is scaled to 8 bits (round(v 255 / 65535))": by hand with
    Fractions (no ties: v / 257 is never k + 1/2) for levels just below and above a half step.
    (Catches ``floor(levels)``, truncation.)"""
    from fractions import Fraction

    from PIL import Image

    from softraster.image_io import read_png

    levels = np.array([[0, 128, 129, 385, 386, 65535]], np.uint16)
    path = tmp_path / "gray16.png"
    image = Image.fromarray(levels)
    assert image.mode == "I;16"
    image.save(path)
    expected = [round(Fraction(int(v) * 255, 65535)) for v in levels[0]]
    assert expected == [0, 0, 1, 1, 2, 255]
    image = read_png(path)
    assert image.shape == (1, 6, 3) and image[0, :, 0].tolist() == expected and (image[..., 0] == image[..., 2]).all()


@pytest.mark.parametrize("mode", ["a", "ab", "r+b"])
def test_atomic_write_refuses_modes_other_than_a_new_file(tmp_path, mode):
    """image_io.atomic_write: ``mode`` "wb" or "w", "else ParameterError" naming mode, and
    nothing written. (Catches appending modes let through.)"""
    from softraster.image_io import atomic_write

    with pytest.raises(ParameterError) as error:
        with atomic_write(tmp_path / "x.txt", mode):
            pass
    assert error.value.parameter == "mode"
    assert list(tmp_path.iterdir()) == []


def test_read_png_refuses_an_empty_path_by_name():
    """image_io.read_png: ``path`` "a file path ... ParameterError for anything else": an empty
    string is the ParameterError "path: expected an image file path, not an empty string" (not an
    error about a file named ''). (Catches the empty-name test dropped.)"""
    from softraster.image_io import read_png

    for empty in ("", b""):
        with pytest.raises(ParameterError) as error:
            read_png(empty)
        assert str(error.value) == "path: expected an image file path, not an empty string"


# --------------------------------------------------------------------------- stages


def test_edge_centres_are_drawn_only_where_every_edge_passes_the_fill_rule():
    """stages.edge_centres: ``drawn`` is "whether the fill rule lets that triangle cover the
    centre": every edge's test passes. A counter-clockwise right triangle with corners on the
    centres (1.5, 1.5), (6.5, 1.5), (1.5, 6.5) of an 8 x 8 window, by hand: its left edge (x = 1.5)
    and bottom edge (y = 1.5) own their centres, its hypotenuse (i + j = 7) owns none, so a centre
    is drawn exactly where it is not on the hypotenuse. (Catches ``any`` for ``all``.)"""
    from helpers import window_to_clip

    from softraster.clipping import clip_triangles
    from softraster.stages import edge_centres
    from softraster.triangle_setup import setup_triangles

    size = (8, 8)
    clip = window_to_clip([(1.5, 1.5), (6.5, 1.5), (1.5, 6.5)], size)
    triangles = setup_triangles(clip_triangles(clip, np.array([[0, 1, 2]])), size)
    centres = edge_centres(triangles, size)
    found = {(int(p) % 8, int(p) // 8): bool(d) for p, d in zip(centres.pixel, centres.drawn)}
    on_edges = {(1, j) for j in range(1, 7)} | {(i, 1) for i in range(1, 7)} | {(i, 7 - i) for i in range(1, 7)}
    assert found == {(i, j): i + j != 7 for i, j in on_edges}


# --------------------------------------------------------------------------- image_io: OutputSet


def test_a_failed_commit_removes_the_new_files_it_had_renamed_into_place(tmp_path, monkeypatch):
    """image_io.OutputSet.commit: "A commit that fails half-way (a rename refused) puts back the
    files it had replaced ... and removes the new ones": the first of two new files renamed into
    place, the second rename refused, the folder is left empty, as before the command (listed by
    hand). (Catches the new files left in place.)"""
    import os

    from softraster.errors import OutputError
    from softraster.image_io import OutputSet

    outputs = OutputSet()
    outputs.write(tmp_path / "a.txt", "A")
    outputs.write(tmp_path / "b.txt", "B")
    real_replace, calls = os.replace, []

    def refuse_the_second(source, target, *args, **kwargs):
        calls.append(target)
        if len(calls) == 2:
            raise PermissionError(13, "Permission denied")
        return real_replace(source, target, *args, **kwargs)

    monkeypatch.setattr(os, "replace", refuse_the_second)
    with pytest.raises(OutputError, match=r"b\.txt: cannot be written \(Permission denied\)$"):
        outputs.commit()
    monkeypatch.undo()
    assert sorted(os.listdir(tmp_path)) == []
    assert outputs.state == "aborted"


def test_add_all_skips_none_entries(tmp_path):
    """image_io.OutputSet.add_all: ":meth:`add` each of ``paths`` ... None entries skipped"
    (an option not given): the declared paths are the others, in order. (Catches None passed on
    to add.)"""
    from softraster.image_io import OutputSet

    with OutputSet() as outputs:
        first, second = str(tmp_path / "a.png"), str(tmp_path / "b.npz")
        assert outputs.add_all([first, None, second, None]) == [first, second]
        assert outputs.paths == (first, second)


def test_a_folder_name_with_a_nul_character_is_refused_by_name(tmp_path):
    """image_io: a folder name holding a NUL character is the OutputError "<parameter>: expected
    a folder name, got '...' (a NUL character)" (the system refuses such names; os.path.exists only
    says False). (Catches the NUL test dropped.)"""
    from softraster.errors import OutputError
    from softraster.image_io import check_output_folder

    name = str(tmp_path / "out\0put")
    with pytest.raises(OutputError) as error:
        check_output_folder(name, "--out")
    assert str(error.value) == f"--out: expected a folder name, got {name!r} (a NUL character)"


def test_check_output_paths_skips_none_entries(tmp_path):
    """image_io.check_output_paths: "None entries are skipped"; the others come back as strings,
    in order. (Catches None checked as a path.)"""
    from softraster.image_io import check_output_paths

    first, second = tmp_path / "a.png", tmp_path / "b.npz"
    assert check_output_paths(None, first, None, second) == [str(first), str(second)]
