"""Stage 6, the depth test: GL_LESS against a depth buffer cleared to 1.0 (float32 by default),
or, for reversed Z, GL_GREATER against a buffer cleared to 0.

Reference twin: ``softraster/reference/depth_buffer.py``.

The buffer's format and the comparison are a :class:`DepthSetup` (``depth_format`` float32,
unorm24 or unorm16; ``depth_mode`` standard, reversed or reversed_infinite). The fragment's depth
(gl_FragCoord.z, float32, clamped to [0, 1]) is first converted to what the buffer stores
(:func:`stored_value`): float32 as it is (-0.0 as +0.0), a unorm buffer the code
``rint(float32(z * (2^b - 1)))`` (llvmpipe's float32 conversion,
``softraster.depth.encode(z, fmt, arithmetic="float32")``); the test compares those stored values.

GL processes primitives in order, and a fragment passes when ``stored < held`` (GL_LESS; GL_GREATER
for reversed Z). The survivor at a pixel is therefore the fragment of least (greatest) stored
value, and among fragments of equal stored value the one drawn first (the lowest index in draw
order, i.e. the lowest face index; objects are drawn one after the other). softraster reaches
the same result order-independently: each fragment gets the 64-bit key
``(order of its stored value) << 32 | (triangle + 1)`` (:func:`stored_keys`: the float32 bits,
non-negative bit patterns sort as the numbers, or the unorm code; for GL_GREATER the distance of
that to the largest value), and each pixel keeps the minimum key. The cleared buffer holds the
key of the clear value and triangle "0" (none), so a fragment whose stored value equals the
clear value fails, as GL_LESS against 1.0 (GL_GREATER against 0) does; a NaN depth gets the
largest key and fails too.

The rule is :func:`depth_keys` (with :func:`stored_value` / :func:`stored_depth` for the
conversion); :func:`wins_depth_test` states it for one fragment against the stored one, as the
readable reference twin ``softraster/reference/depth_buffer.py`` applies it, fragment by fragment
in draw order.

Order of work: this stage calls the depth interpolation of stage 5
(:func:`softraster.interpolate.fragment_depth`) on each fragment before testing it; the
attribute interpolation of stage 5 then runs on the survivors only (:mod:`softraster.fragments`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from .conventions import DEPTH_CLEAR
from .depth_mapping import perspective_reversed
from .errors import ParameterError
from .interpolate import depth_plane_table, exact_depth_sums, fragment_depth, table_fragment_depth
from .memory import frame_arrays
from .rasterize import FragmentChunk
from .triangle_setup import SetupTriangles, take_triangles
from .workers import pool as workers_pool, run_in_order

_CLEAR_KEY = np.int64(np.float32(DEPTH_CLEAR).view(np.int32)) << 32

#: Depth buffer formats of a render: GL_DEPTH_COMPONENT32F, GL_DEPTH_COMPONENT24, GL_DEPTH_COMPONENT16.
DEPTH_FORMATS = ("float32", "unorm24", "unorm16")

#: Depth modes: "standard" (GL's default: clip range -1 to 1, GL_LESS, cleared to 1, the camera's
#: projection) and reversed Z, "reversed" (glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE),
#: softraster.depth.perspective_reversed, GL_GREATER, cleared to 0) and "reversed_infinite" (the
#: same with the far plane at infinity).
DEPTH_MODES = ("standard", "reversed", "reversed_infinite")

_UNORM_BITS = {"unorm24": 24, "unorm16": 16}
_FLOAT_ONE_BITS = int(np.float32(1.0).view(np.int32))


@dataclass(frozen=True)
class DepthSetup:
    """A depth buffer's format and test (validated: :func:`depth_setup`).

    format: one of :data:`DEPTH_FORMATS`; mode: one of :data:`DEPTH_MODES`.
    """

    format: str = "float32"
    mode: str = "standard"

    @property
    def bits(self) -> int | None:
        """Bits of a unorm format (24, 16), None for float32."""
        return _UNORM_BITS.get(self.format)

    @property
    def top_code(self) -> int | None:
        """2^b - 1, the code of depth 1.0, for unorm formats (None for float32)."""
        return None if self.bits is None else (1 << self.bits) - 1

    @property
    def reversed(self) -> bool:
        """Reversed Z: GL_GREATER, cleared to 0, clip range zero to one."""
        return self.mode != "standard"

    @property
    def infinite(self) -> bool:
        return self.mode == "reversed_infinite"

    @property
    def clip_range(self) -> str:
        """glClipControl's depth mode (:data:`softraster.conventions.CLIP_RANGES`)."""
        return "zero_to_one" if self.reversed else "negative_one_to_one"

    @property
    def clear_depth(self) -> float:
        """glClearDepth: 1.0, or 0.0 for reversed Z."""
        return 0.0 if self.reversed else DEPTH_CLEAR

    @property
    def function(self) -> str:
        """glDepthFunc: "less" (GL_LESS) or "greater" (GL_GREATER, reversed Z)."""
        return "greater" if self.reversed else "less"

    @property
    def standard(self) -> bool:
        """The default set-up (float32, standard): the renders softraster always made."""
        return self.format == "float32" and self.mode == "standard"

    def projection_matrix(self, camera, aspect: float) -> np.ndarray:
        """(4, 4) float64: the camera's projection (standard) or the reversed-Z one,
        :func:`softraster.depth_mapping.perspective_reversed` (with the infinite far plane for
        "reversed_infinite")."""
        if not self.reversed:
            return camera.projection_matrix(aspect)
        return perspective_reversed(camera.fov_y, aspect, camera.near, camera.far, infinite=self.infinite)


#: The default set-up: float32, GL_LESS, cleared to 1.
STANDARD = DepthSetup()


def depth_setup(depth_format="float32", depth_mode="standard") -> DepthSetup:
    """A validated :class:`DepthSetup`; ParameterError naming ``depth_format`` or ``depth_mode``."""
    if not isinstance(depth_format, str) or depth_format not in DEPTH_FORMATS:
        raise ParameterError("depth_format", f"one of {', '.join(DEPTH_FORMATS)}", depth_format)
    if not isinstance(depth_mode, str) or depth_mode not in DEPTH_MODES:
        raise ParameterError("depth_mode", f"one of {', '.join(DEPTH_MODES)}", depth_mode)
    return STANDARD if (depth_format, depth_mode) == ("float32", "standard") else DepthSetup(depth_format, depth_mode)


@dataclass(frozen=True)
class Visible:
    """The fragments that survived the depth test, one per covered pixel.

    pixel (N,) int64: window index j * W + i (j from the bottom row), ascending.
    triangle (N,) int64: index into SetupTriangles.
    depth (N,) float32: the winning fragment's window depth (gl_FragCoord.z, clamped to [0, 1];
        for float32 buffers the stored value).
    fragments_tested: how many fragments reached the depth test (for benchmarks): every covered
        pixel of every triangle, less those of the triangles the occlusion test skipped.
    code (N,) uint32 or None: the stored unorm codes (None for float32 buffers).
    triangles_occluded: how many triangles the occlusion test skipped unrasterized
        (:mod:`softraster.occlusion`; 0 without it), each one that would have lost every test.
    """

    pixel: np.ndarray
    triangle: np.ndarray
    depth: np.ndarray
    fragments_tested: int
    code: np.ndarray | None = None
    triangles_occluded: int = 0


#: Key of a fragment that fails every test: a NaN depth (GL_LESS with NaN is false).
_FAILING_KEY = np.iinfo(np.int64).max


def stored_depth(depth: np.ndarray) -> np.ndarray:
    """The value a depth buffer compares and keeps: float32, with -0.0 turned into +0.0
    (-0.0 + 0.0 = +0.0). (N,) -> (N,) float32."""
    return np.asarray(depth, dtype=np.float32) + np.float32(0.0)


def stored_value(depth: np.ndarray, setup: DepthSetup = STANDARD) -> np.ndarray:
    """What the buffer stores for fragment depths (N,) float32 in [0, 1] (or NaN): float32
    (:func:`stored_depth`) or, for unorm formats, the uint32 code ``rint(float32(z * (2^b - 1)))``,
    the product rounded to float32 first as llvmpipe converts it (= softraster.depth.encode(z, fmt,
    arithmetic="float32"); NaN gives code 0, and its key fails anyway)."""
    if setup.bits is None:
        return stored_depth(depth)
    product = np.asarray(depth, dtype=np.float32) * np.float32(setup.top_code)
    with np.errstate(invalid="ignore"):
        return np.rint(np.nan_to_num(product, nan=0.0)).astype(np.uint32)


def stored_as_depth(stored: np.ndarray, setup: DepthSetup = STANDARD) -> np.ndarray:
    """The depth a stored value stands for, as float32 (what ``Framebuffer.depth`` holds):
    the value itself, or ``code / (2^b - 1)`` rounded once to float32. (N,) -> (N,) float32."""
    if setup.bits is None:
        return np.asarray(stored, dtype=np.float32)
    return (np.asarray(stored, dtype=np.float64) / setup.top_code).astype(np.float32)


def stored_keys(stored: np.ndarray, triangle: np.ndarray, setup: DepthSetup = STANDARD, nan=None) -> np.ndarray:
    """Keys of stored values (N,) (:func:`stored_value`) and (N,) int64 triangles -> (N,) int64,
    smaller = passes: ``order << 32 | (triangle + 1)`` with order the float32 bits or the code
    (GL_LESS), or the largest value's minus those (GL_GREATER). ``nan`` (N,) bool: fragments
    whose depth was NaN, which fail everything."""
    if setup.bits is None:
        order = np.asarray(stored, dtype=np.float32).view(np.int32).astype(np.int64)
        if setup.reversed:
            order = _FLOAT_ONE_BITS - order
    else:
        order = np.asarray(stored).astype(np.int64)
        if setup.reversed:
            order = setup.top_code - order
    keys = (order << 32) | (triangle + 1)
    if nan is not None and nan.any():
        keys[nan] = _FAILING_KEY
    return keys


def clear_key(setup: DepthSetup = STANDARD) -> np.int64:
    """The key of the cleared buffer: the clear value with triangle "0" (none)."""
    return stored_keys(stored_value(np.array([setup.clear_depth], np.float32), setup), np.array([-1]), setup)[0]


def depth_keys(depth: np.ndarray, triangle: np.ndarray, setup: DepthSetup = STANDARD) -> np.ndarray:
    """(N,) float32 depth in [0, 1] (or NaN) and (N,) int64 triangle -> (N,) int64 keys,
    ordered as the depth test in draw order. -0.0 counts as +0.0; NaN fails against everything."""
    if setup is not STANDARD:
        depth = np.asarray(depth, dtype=np.float32)
        return stored_keys(stored_value(depth, setup), triangle, setup, nan=np.isnan(depth))
    depth = stored_depth(depth)
    keys = (depth.view(np.int32).astype(np.int64) << 32) | (triangle + 1)
    nan = np.isnan(depth)
    if nan.any():
        keys[nan] = _FAILING_KEY
    return keys


def _standard_keys(depth: np.ndarray, triangle: np.ndarray, nan_free: bool) -> np.ndarray:
    """:func:`depth_keys` for the default set-up (float32, GL_LESS) of fragments of fewer than
    2^31 - 1 triangles: depth (N,) float32, triangle (N,) int64 -> the same keys,
    ``bits << 32 | (triangle + 1)``, written as the two 32-bit halves of each int64 (two passes
    over the fragments instead of five: the high half is ``depth + 0.0``'s bits, -0.0 as +0.0, both
    halves non-negative). ``nan_free``: no depth is NaN (finite planes), so no NaN test."""
    halves = np.empty((depth.size, 2), np.int32)  # each row one int64 key, in the machine's byte order
    np.add(triangle, 1, out=halves[:, _LOW_HALF], casting="unsafe")  # below 2^31: the low 32 bits
    np.add(depth, np.float32(0.0), out=halves[:, 1 - _LOW_HALF].view(np.float32))  # stored_depth, as bits
    keys = halves.view(np.int64).reshape(depth.size)
    if not nan_free:
        nan = np.isnan(depth)
        if nan.any():
            keys[nan] = _FAILING_KEY
    return keys


#: Which 32-bit half of an int64 holds its low bits (0 on little-endian machines).
_LOW_HALF = 0 if sys.byteorder == "little" else 1
#: Triangles the two-halves keys of :func:`_standard_keys` can number (triangle + 1 < 2^31).
HALVES_TRIANGLES = (1 << 31) - 1


def wins_depth_test(depth, triangle, held_depth, held_triangle, setup=None):
    """The depth test in draw order, for fragments (depth, triangle) against what the buffer holds
    (held_depth: the *stored* value, :func:`stored_value`, a float32 or a unorm code; held_triangle
    = -1 and held_depth = the clear value for the cleared buffer): True where the fragment
    replaces it, i.e. its key (:func:`depth_keys`) is smaller: a strictly smaller stored value
    wins (greater for reversed Z); at an equal stored value the triangle drawn first keeps the
    pixel (a later one fails GL_LESS); the clear value fails against itself; NaN never wins.
    setup: a DepthSetup (default: float32, GL_LESS). All (N,) arrays (or scalars) -> (N,) bool."""
    depth, held_depth = np.atleast_1d(depth), np.atleast_1d(held_depth)
    if setup is None or setup is STANDARD:
        return depth_keys(depth, np.atleast_1d(triangle)) < depth_keys(held_depth, np.atleast_1d(held_triangle))
    return depth_keys(depth, np.atleast_1d(triangle), setup) < stored_keys(held_depth, np.atleast_1d(held_triangle), setup)


def depth_test(chunks: Iterable[FragmentChunk], triangles: SetupTriangles, pixel_count: int,
               setup: DepthSetup = STANDARD, width: int | None = None) -> Visible:
    """Resolve visibility over all fragment chunks of a frame.

    chunks: the rasterizer's output; triangles: what it rasterized; pixel_count: W * H;
    setup: the buffer's format and test (default float32, GL_LESS); width: W, needed for the
    unorm formats (the winners' gl_FragCoord.z is evaluated again at their pixels).
    Memory: one int64 key per pixel plus one chunk at a time, then the (N,) results plus one
    block of :data:`DECODE_BLOCK` pixels while the buffer is decoded.
    (:func:`softraster.occlusion.occlusion_depth_test`: the same result in two passes, with the
    triangles of the second that cannot win skipped.)
    """
    if setup.bits is not None and width is None:
        raise ParameterError("width", "the framebuffer width (needed for unorm depth formats)", width)
    buffer = cleared_buffer(pixel_count, setup)
    tested = fold_chunks(buffer, chunks, fragment_keys(triangles, setup))
    return KeyBuffer(buffer, triangles, setup, width, tested).visible()


def cleared_buffer(pixel_count: int, setup: DepthSetup = STANDARD) -> np.ndarray:
    """(pixel_count,) int64: the cleared buffer's keys (:func:`clear_key`)."""
    buffer, = frame_arrays([((pixel_count,), np.int64)])  # recycled frame memory (softraster.memory)
    buffer.fill(_CLEAR_KEY if setup is STANDARD else clear_key(setup))
    return buffer


def fragment_keys(triangles: SetupTriangles, setup: DepthSetup = STANDARD):
    """The function chunk -> (N,) int64 keys (:func:`depth_keys` of the fragments' gl_FragCoord.z)
    for the triangles of a frame, with the frame's plane table made once."""
    planes = depth_plane_table(triangles.depth_plane)  # (3, T) float64, once per frame
    # finite planes give no NaN depth (finite products and sums; an overflow is inf, clamped to 1)
    nan_free = bool(np.isfinite(planes).all())
    exact = exact_depth_sums(planes)  # (T,) no double rounding possible: the common case
    all_exact = bool(exact.all())
    halves = setup is STANDARD and planes.shape[1] < HALVES_TRIANGLES

    def keys_of(chunk: FragmentChunk) -> np.ndarray:  # gl_FragCoord.z of every fragment, then its key
        chunk_exact = all_exact or bool(exact[chunk.triangle].all())
        depth = table_fragment_depth(planes, chunk.triangle, chunk.column, chunk.row, chunk_exact)
        if halves:
            return _standard_keys(depth, chunk.triangle, nan_free)
        return depth_keys(depth, chunk.triangle, setup)
    return keys_of


def fold_chunks(buffer: np.ndarray, chunks: Iterable[FragmentChunk], keys_of) -> int:
    """Test fragment chunks against the buffer (keys, in place: the minimum per pixel) and return
    how many fragments were tested. keys_of: :func:`fragment_keys`. With worker threads the keys
    are made by the workers while this thread rasterizes and folds them in; every chunk is folded
    in when this returns."""
    tested = 0

    def fold(item, keys) -> None:
        nonlocal tested
        np.minimum.at(buffer, item[0].pixel, keys)  # the minimum: in any order
        tested += item[0].pixel.size

    run_in_order(workers_pool(), keys_of, ((chunk,) for chunk in chunks), fold, 3)
    return tested


@dataclass(frozen=True)
class KeyBuffer:
    """The depth buffer after stage 6, not decoded yet: the :class:`Visible` winners come from it
    whole (:meth:`visible`) or band of rows by band (:meth:`ranges`, :meth:`visible_in`), so
    that a render never holds the whole frame's winners at once (issue 12: nor touches their fresh
    memory, which cost more than decoding them).

    keys (P,) int64: each pixel's least key (:func:`depth_keys`), window index j * W + i, folded
        into :func:`cleared_buffer` (every key at most the clear key; a pixel is covered where its
        key is below it, i.e. names a triangle).
    triangles: what was rasterized; setup: the buffer's format and test; width: W (needed for
        the unorm formats, whose winners' gl_FragCoord.z is evaluated again at their pixels).
    fragments_tested, triangles_occluded: as in :class:`Visible`.
    """

    keys: np.ndarray
    triangles: SetupTriangles
    setup: DepthSetup
    width: int | None
    fragments_tested: int
    triangles_occluded: int = 0

    def __post_init__(self):
        if self.setup.bits is not None and self.width is None:
            raise ParameterError("width", "the framebuffer width (needed for unorm depth formats)", self.width)
        if self.width is not None and (self.width < 1 or self.keys.size % self.width):
            raise ParameterError("width", f"the width W of the buffer's {self.keys.size} pixels (W x H)", self.width)

    def covered(self, keys: np.ndarray) -> np.ndarray:
        """(M,) bool: which of the buffer's ``keys`` (M,) name a triangle (are below the clear key)."""
        return keys < self.clear

    @property
    def clear(self) -> np.int64:
        """The cleared buffer's key (:func:`clear_key`); covered pixels hold smaller ones."""
        return _CLEAR_KEY if self.setup is STANDARD else clear_key(self.setup)

    @property
    def row_width(self) -> int:
        """Pixels a row: the width W (the whole buffer as one row when it is not known)."""
        return self.width if self.width else max(self.keys.size, 1)

    def row_bands(self) -> range:
        """The first rows of bands of whole rows of at most :data:`DECODE_BLOCK` pixels (one row
        at least), the blocks :meth:`visible` and :meth:`row_counts` read the buffer in."""
        rows = self.keys.size // self.row_width
        return range(0, rows, max(1, DECODE_BLOCK // self.row_width))

    def row_counts(self) -> np.ndarray:
        """(rows,) int64: how many pixels of each row are covered (read band by band: a byte per
        pixel of a band)."""
        width, bands = self.row_width, self.row_bands()
        counts = np.empty(self.keys.size // width, np.int64)
        count_type = np.uint16 if width < (1 << 16) else np.int64
        for row in bands:
            covered = self.covered(self.keys[row * width:(row + bands.step) * width])
            # a byte per pixel summed along each row, as uint16 where a row has fewer than 2^16 pixels:
            # the counts of count_nonzero(axis=1), 4 times faster (issue 12)
            counts[row:row + bands.step] = covered.view(np.uint8).reshape(-1, width).sum(axis=1, dtype=count_type)
        return counts

    def ranges(self, most: int) -> list[tuple[int, int, int, int]]:
        """Consecutive bands of whole rows covering the buffer, none empty, each with at most
        ``most`` covered pixels (``most`` >= W): (row0, row1, first, count), the rows [row0, row1)
        holding the covered pixels first .. first + count - 1 of the frame (in :meth:`visible`'s
        order). One band of every row when nothing is covered."""
        if most < self.row_width:
            raise ParameterError("most", f"at least a row's {self.row_width} pixels a band", most)
        before = np.concatenate([[0], np.cumsum(self.row_counts())])  # covered pixels before each row
        result, row, rows = [], 0, before.size - 1
        while row < rows:  # greedy: the most rows that hold at most ``most`` covered pixels
            stop = max(int(np.searchsorted(before, before[row] + most, "right")) - 1, row + 1)
            result.append((row, stop, int(before[row]), int(before[stop] - before[row])))
            row = stop
        return result

    def visible_in(self, row0: int, row1: int) -> Visible:
        """The :class:`Visible` winners of the rows [row0, row1) (the frame's counts kept; a byte
        per pixel of the band while it is decoded)."""
        return self.band(row0, row1)[0]

    def band(self, row0: int, row1: int) -> tuple[Visible, np.ndarray]:
        """(visible, covered): :meth:`visible_in` of the rows [row0, row1), and their coverage
        (row1 - row0, W') bool, row 0 = window row row0 (W' = :attr:`row_width`): the winners'
        pixels are exactly its True entries, in its C order (``flatnonzero(covered) + row0 W' ==
        visible.pixel``)."""
        rows = self.keys.size // self.row_width
        if not 0 <= row0 < row1 <= rows:
            raise ParameterError("rows", f"a band [row0, row1) of the buffer's {rows} rows", (row0, row1))
        start = row0 * self.row_width
        block = self.keys[start:row1 * self.row_width]
        covered = self.covered(block)
        where = np.flatnonzero(covered)
        winners = self._empty(where.size)
        self._decode(block, where, start, *winners)
        visible = Visible(*winners[:3], fragments_tested=self.fragments_tested, code=winners[3],
                          triangles_occluded=self.triangles_occluded)
        return visible, covered.reshape(row1 - row0, self.row_width)

    def visible(self) -> Visible:
        """The :class:`Visible` winners of the whole frame, decoded band by band (memory: the
        results plus one band of at most :data:`DECODE_BLOCK` pixels, no whole-frame temporaries)."""
        width, bands = self.row_width, self.row_bands()
        before = np.concatenate([[0], np.cumsum(self.row_counts())])
        winners = self._empty(int(before[-1]))
        for row in bands:
            stop = min(row + bands.step, before.size - 1)
            out = slice(int(before[row]), int(before[stop]))
            block = self.keys[row * width:stop * width]
            self._decode(block, np.flatnonzero(self.covered(block)), row * width,
                         *(None if array is None else array[out] for array in winners))
        return Visible(*winners[:3], fragments_tested=self.fragments_tested, code=winners[3],
                       triangles_occluded=self.triangles_occluded)

    def _empty(self, count: int) -> tuple:
        """(pixel, triangle, depth, code) of ``count`` winners, not filled (code None for float32)."""
        return (np.empty(count, np.int64), np.empty(count, np.int64), np.empty(count, np.float32),
                None if self.setup.bits is None else np.empty(count, np.uint32))

    def _decode(self, block, where, start: int, pixel, triangle, depth, code) -> None:
        """Decode the covered pixels ``where`` (M,) of ``block`` (keys of the pixels from ``start``)
        into the (M,) outputs, in place: pixel index, triangle (low 32 bits - 1), depth."""
        setup = self.setup
        np.add(where, start, out=pixel)
        key = np.take(block, where)
        np.bitwise_and(key, 0xFFFFFFFF, out=triangle)
        triangle -= 1
        key >>= 32  # the order of the stored value
        if setup.bits is None and not setup.reversed:  # float32, GL_LESS (any equal DepthSetup, not only STANDARD)
            depth.view(np.int32)[...] = key  # the float32 bits
        elif setup.bits is None:  # reversed float32: the stored value is the depth
            depth.view(np.int32)[...] = _FLOAT_ONE_BITS - key
        else:
            code[...] = setup.top_code - key if setup.reversed else key
            row = pixel // self.width
            depth[...] = stored_depth(fragment_depth(take_triangles(self.triangles.depth_plane, triangle),
                                                     pixel - row * self.width, row))


#: Buffer pixels decoded per block at the end of :func:`depth_test` (2^16: 512 KiB of keys).
DECODE_BLOCK = 1 << 16
