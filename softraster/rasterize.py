"""Stage 4, rasterization: integer edge functions at pixel centres, with GL's fill rule.

Coordinates are the fixed-point ones of :mod:`softraster.triangle_setup`: pixel (i, j)
has its centre at (i << 8, j << 8), y up. For a counter-clockwise triangle (v0, v1, v2)
(clockwise ones are handled by negating their edge functions), edge k runs from ``a = v[k + 1]`` to
``b = v[k + 2]`` (indices mod 3), opposite corner k, and its edge function is::

    E_k(p) = (b.x - a.x) (p.y - a.y) - (b.y - a.y) (p.x - a.x)        (exact in int64)

which is > 0 inside, 0 on the edge, and equals the doubled area at corner k, so that
``E_k(p) / area`` is corner k's screen-space barycentric.

Fill rule (llvmpipe, lp_setup_tri.c, in GL's y-up window coordinates): a pixel centre
exactly on an edge is drawn when the edge is a *left* edge (``b.y < a.y``: the triangle is
to its right) or a *bottom* edge (``b.y == a.y`` and ``b.x > a.x``). Hence a centre on an
edge shared by two triangles is drawn exactly once. This function is the only place that
knows the rule: :func:`inclusive_edges`; a centre is covered when :func:`covers` holds for
all three edges (the block test below folds the same comparison into its steps).

Reference twin (one triangle, one pixel of its box at a time, the same rule functions
:func:`edge_function`, :func:`inclusive_edges`, :func:`covers` and :func:`pixel_bounds`):
``softraster/reference/rasterize.py``.

Vectorisation, two paths (issue 12), with the same output:

* Small boxes (both sides at most :data:`EXACT_SIDE` pixels, the common case of big meshes) are
  dense tiles of exactly their size. Tiles of equal shape form a bucket, evaluated as one dense
  boolean (Sy, Sx, tiles) block, sample-major so that numpy's inner loops run over the tiles, in
  blocks of at most :data:`BLOCK_SAMPLES` samples (:func:`tile_fragments`). A shape with fewer
  than :data:`TILE_BUCKET_LEAST` boxes goes to the spans instead (:func:`as_tiles`).
* Larger boxes, and small ones of rare shapes, are rasterized by exact integer row spans
  (:func:`span_fragments`): on each row of the box the covered centres are one run of columns,
  and :func:`edge_span` solves ``covers(E_k + t * step_x_k)`` for the run's ends by floor
  division, per edge (:func:`floor_quotient`: exact), or :func:`float_edge_span`, the same ends
  in float64 where the edge functions' reach over every span box of the call is below 2^51
  (the usual case: no integer division, fewer conversions). Only covered pixels are ever made (power-of-two tiles evaluated 5.4 samples per fragment on the
  1,280-triangle icosphere at 1024 x 1024). The rows of all boxes are cut into runs of at most
  :data:`BLOCK_SAMPLES` box samples.

Memory: about 2 bytes per dense sample and 32 per covered pixel of a block (the chunk), a few
int64 per span row, plus about 290 bytes per triangle (boxes, the sort of the dense tiles, gathered
corners, edge functions; measured with tracemalloc on the icosphere of 327,680 and of 1.3 M
triangles: 93 and 353 MiB in all).
Blocks of fewer than :data:`JOIN_BELOW` fragments are joined before they are handed on (at most
twice that many fragments held).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Iterator

import numpy as np

from .conventions import SUBPIXEL_BITS
from .triangle_setup import SetupTriangles, take_triangles

#: Largest dense tile side the bucket keys can hold (``key = Sx (TILE + 1) + Sy``); the dense path
#: takes boxes with both sides at most ``min(EXACT_SIDE, TILE)``.
TILE = 64
#: Boxes with both sides up to this many pixels are dense tiles of their own size (in shapes of at
#: least TILE_BUCKET_LEAST boxes), the rest spans.
EXACT_SIDE = 8
#: Tile shapes with fewer boxes than this in a frame (or pass) are rasterized as spans instead:
#: each bucket costs a dozen numpy calls, more than a few boxes' rows of spans (issue 12: Spot's
#: 160 small boxes made 55 buckets a frame, about 5 ms of its rasterization).
TILE_BUCKET_LEAST = 64
#: Most samples (dense tile pixels, or span box pixels) of one block: 2^17 keeps a block's int64
#: arrays (at most 1 MiB each) near a core's L2 cache, with half the numpy calls per row of 2^16
#: (issue 12: rasterization and depth test 8-10 % faster for Spot, Suzanne and icosphere(3)).
BLOCK_SAMPLES = 1 << 17
#: Blocks of fewer fragments are handed on together, once they reach this many (fewer calls of the
#: depth test's numpy functions for meshes of many tile shapes); bigger blocks pass on alone.
JOIN_BELOW = 1 << 14



@dataclass(frozen=True)
class FragmentChunk:
    """Covered pixel centres of some triangles (one block of the rasterizer, or several small ones).

    pixel (N,) int64: window index j * W + i (j counted from the bottom row).
    column (N,) int64 and row (N,) int64: i and j of the pixel.
    triangle (N,) int64: index into the SetupTriangles.
    """

    pixel: np.ndarray
    column: np.ndarray
    row: np.ndarray
    triangle: np.ndarray


def edge_functions(fixed: np.ndarray, orientation: np.ndarray, x0: np.ndarray, y0: np.ndarray):
    """The three edge functions of triangles, each as its value at a pixel and its steps.

    fixed (N, 3, 2) int64 corners, orientation (N,) +1 / -1, x0, y0 (N,) int64: a pixel (i, j).
    A clockwise triangle's edges are negated, which is the same edge run the other way: every
    triangle is counter-clockwise to the rasterizer. The fill rule is folded in: a centre p is
    covered when ``E_k(p) + inclusive_k > 0`` for k = 0, 1, 2.

    Returns three lists of three (N,) int64 arrays, per edge k:
    ``origin[k] = E_k(x0, y0) + inclusive_k``, ``step_x[k] = E_k(i + 1, j) - E_k(i, j)`` and
    ``step_y[k] = E_k(i, j + 1) - E_k(i, j)``.
    """
    origin_x, origin_y = x0 << SUBPIXEL_BITS, y0 << SUBPIXEL_BITS  # the pixel centre in fixed point
    origin, step_x, step_y = [], [], []
    for k in range(3):  # edge k runs from a = v[k + 1] to b = v[k + 2]
        ax, ay = fixed[:, (k + 1) % 3, 0], fixed[:, (k + 1) % 3, 1]
        dx = (fixed[:, (k + 2) % 3, 0] - ax) * orientation
        dy = (fixed[:, (k + 2) % 3, 1] - ay) * orientation
        origin.append(edge_function(ax, ay, dx, dy, origin_x, origin_y) + inclusive_edges(dx, dy))
        step_x.append(-dy << SUBPIXEL_BITS)
        step_y.append(dx << SUBPIXEL_BITS)
    return origin, step_x, step_y


def edge_function(ax, ay, dx, dy, px, py):
    """``E(p) = dx (p.y - a.y) - dy (p.x - a.x)`` for the edge from ``a`` with direction
    (dx, dy) = b - a, at the point p, all in fixed point (int64 arrays or Python ints, exact):
    > 0 left of the edge (inside a counter-clockwise triangle), 0 on it."""
    return dx * (py - ay) - dy * (px - ax)


def covers(edge_value, inclusive):
    """The coverage test of one edge at a pixel centre: ``E + inclusive > 0`` (a centre exactly
    on the edge, E = 0, is covered only by an inclusive edge); a centre is covered when all
    three edges pass."""
    return edge_value + inclusive > 0


def inclusive_edges(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """The fill rule, for edges (dx, dy) = b - a (N,) int64 of counter-clockwise triangles:
    1 where the edge owns the pixel centres on it, else 0. Left edges (dy < 0) and bottom edges
    (dy == 0, dx > 0) in y-up window space are inclusive.
    """
    return ((dy < 0) | ((dy == 0) & (dx > 0))).astype(np.int64)


def pixel_bounds(fixed: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Inclusive pixel box of the centres each triangle can cover, clamped to the framebuffer.

    fixed (T, 3, 2) int64 -> (4, T) int64 rows (x_min, y_min, x_max, y_max); empty when min > max.
    """
    width, height = size
    ceil = (1 << SUBPIXEL_BITS) - 1  # first centre at or right of (above) the lowest corner
    bounds = np.empty((4, np.shape(fixed)[0]), np.int64)
    for axis, (low, high) in enumerate(((bounds[0], bounds[2]), (bounds[1], bounds[3]))):
        a, b, c = (fixed[:, k, axis] for k in range(3))
        np.minimum(np.minimum(a, b, out=low), c, out=low)  # (min + ceil) >> bits, at least 0
        low += ceil
        low >>= SUBPIXEL_BITS
        np.maximum(low, 0, out=low)
        np.maximum(np.maximum(a, b, out=high), c, out=high)  # max >> bits, at most the last pixel
        high >>= SUBPIXEL_BITS
        np.minimum(high, (width, height)[axis] - 1, out=high)
    return bounds


def cover_tiles(origin, step_x, step_y, tile_width: int, tile_height: int) -> np.ndarray:
    """The edge tests of n tiles of one shape Sx x Sy, sample-major.

    origin, step_x, step_y: per edge k, an (n,) int64 array (:func:`edge_functions` of the tiles).
    Returns covered (Sy, Sx, n) bool: ``covered[oy, ox, t]`` for pixel ``(x0[t] + ox, y0[t] + oy)``.
    Memory: 2 bytes per sample.
    """
    offset_x = np.arange(tile_width, dtype=np.int64)[:, None]  # (Sx, 1)
    offset_y = np.arange(tile_height, dtype=np.int64)[:, None]  # (Sy, 1)
    covered = np.empty((tile_height, tile_width, origin[0].size), bool)
    inside = np.empty_like(covered)
    for k in range(3):  # E_k + inclusive_k = along_x + along_y > 0  <=>  along_x > -along_y
        along_x = origin[k] + offset_x * step_x[k]  # (Sx, n)
        minus_along_y = offset_y * -step_y[k]  # (Sy, n)
        np.greater(along_x[None, :, :], minus_along_y[:, None, :], out=inside if k else covered)  # no (Sy, Sx, n) int64
        if k:
            covered &= inside
    return covered


def covered_fragments(covered: np.ndarray, x0: np.ndarray, y0: np.ndarray, owner: np.ndarray, width: int):
    """The fragments of one block: covered (Sy, Sx, n) bool of tiles whose first pixel is
    (x0, y0) (n,) int64, of triangles owner (n,) int64. Returns a FragmentChunk, or None when
    nothing is covered. Memory: 32 bytes per covered sample, the chunk's included."""
    tile_width, tiles_in_block = covered.shape[1], covered.shape[2]
    flat = np.flatnonzero(covered)  # = (oy * Sx + ox) * n + item
    if flat.size == 0:
        return None
    # decoded in place, each array dropped once used: at most four (N,) int64 alive at a time
    sample = flat // tiles_in_block
    item = np.subtract(flat, sample * tiles_in_block, out=flat)
    oy = sample // tile_width
    ox = np.subtract(sample, oy * tile_width, out=sample)
    del flat, sample
    column = np.take(x0, item)
    column += ox
    del ox
    row = np.take(y0, item)
    row += oy
    del oy
    triangle = np.take(owner, item)
    del item
    pixel = row * width
    pixel += column
    return FragmentChunk(pixel=pixel, column=column, row=row, triangle=triangle)


def edge_span(value: np.ndarray, step: np.ndarray, lo: np.ndarray, hi: np.ndarray, small: bool = False,
              parallel: bool = True) -> None:
    """Narrow the spans [lo, hi] (offsets t along a row, in place) to the centres one edge covers.

    value (R,) int64: ``E + inclusive`` of the edge at the row's first box pixel (t = 0); step (R,)
    int64: its change per pixel to the right (:func:`edge_functions`' step_x). :func:`covers`
    (``value + t step > 0``) solved for t in exact integer arithmetic: t >= floor(-value / step) + 1
    for step > 0, t <= -floor(-value / -step) - 1 for step < 0, every t or none for step = 0.
    small: every |value| and |step| is below :data:`FLOAT_QUOTIENT_BELOW`, so that the floor
    quotients may be found in float64 (:func:`floor_quotient`, the same integers). parallel: False
    when no step is 0 (no row runs along this edge: the test for them is skipped). The engine
    calls it only where the numbers are too large for :func:`float_edge_span` (small False).
    """
    magnitude = np.abs(step)
    np.maximum(magnitude, 1, out=magnitude)
    quotient = floor_quotient(np.negative(value), magnitude, small)  # floor(-value / |step|), exact
    bound = np.add(quotient, 1)
    np.maximum(lo, bound, out=lo, where=step > 0)  # rising: t >= floor(-value / step) + 1
    np.subtract(-1, quotient, out=bound)
    np.minimum(hi, bound, out=hi, where=step < 0)  # falling: t <= -1 - floor(-value / -step)
    if parallel:
        flat = np.flatnonzero(step == 0)
        hi[flat[value[flat] <= 0]] = -1  # parallel to the row and outside it: nothing


def float_edge_span(negated: np.ndarray, divisor: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                    parallel: bool = True) -> None:
    """:func:`edge_span` in float64, for a block whose edge numbers are all below
    :data:`FLOAT_QUOTIENT_BELOW` / 2 (span_fragments' ``small``): the same spans, with no integer
    division nor per-edge conversions (issue 12). negated (R,) float64: ``-(E + inclusive)`` at the row's first box
    pixel (exact integers; overwritten); divisor (R,) float64: the edge's step_x, NaN where it is
    0 (a row along the edge); lo, hi (R,) float64 spans (exact integers), narrowed in place.

    r = -value / step rounded once: for step > 0, t >= floor(-value / step) + 1 = floor(r) + 1;
    for step < 0, t <= -1 - floor(-value / |step|) = ceil(r) - 1 (value + t step > 0 is
    t < -value / step = r). floor and ceil of the rounded quotient are those of the exact one, as in
    :func:`floor_quotient` (|numerator| < 2^53, so rounding never crosses an integer it did not
    start on); and ceil(fl(x)) = -floor(fl(-x)), rounding to nearest being symmetric, so ceil is exact
    too. Along the edge (NaN), every t or none: none where value <= 0."""
    with np.errstate(invalid="ignore"):  # NaN divisors: neither test holds, quietly (whatever numpy's version)
        if parallel:
            along = np.flatnonzero(np.isnan(divisor))
            hi[along[negated[along] >= 0]] = -1.0  # along the row and outside it (value <= 0): nothing
        np.divide(negated, divisor, out=negated)  # r (NaN along the edge: neither test below holds)
        bound = np.floor(negated)
        bound += 1.0
        np.maximum(lo, bound, out=lo, where=divisor > 0)  # rising: t >= floor(r) + 1
        np.ceil(negated, out=bound)
        bound -= 1.0
        np.minimum(hi, bound, out=hi, where=divisor < 0)  # falling: t <= ceil(r) - 1


#: Operands of magnitude below 2^52: exact in float64, and their rounded quotient has the floor of
#: the exact one (:func:`floor_quotient`).
FLOAT_QUOTIENT_BELOW = 1 << 52


def floor_quotient(numerator: np.ndarray, divisor: np.ndarray, small: bool = False) -> np.ndarray:
    """floor(numerator / divisor) of (R,) int64 arrays, divisor >= 1, exactly (numpy's floor_divide);
    ``numerator`` may be overwritten (the int64 path divides in place). small: every |numerator| and divisor is below
    :data:`FLOAT_QUOTIENT_BELOW`; then the quotient is found in float64, 3 to 4 times faster
    (numpy's int64 division is not vectorised; issue 12). Why it is exact: both operands are exact
    in float64; let f = floor(n / d). Rounding is monotone and f is a float64, so fl(n / d) >= f.
    If n / d is not an integer, it is at least 1 / d below f + 1, while rounding moves it by at
    most half an ulp, at most |n / d| 2^-53 < 1 / d (as |n| < 2^53): fl(n / d) < f + 1. So
    floor(fl(n / d)) = f."""
    if not small:
        return np.floor_divide(numerator, divisor, out=numerator)
    quotient = np.divide(numerator, divisor)  # float64: both exact
    np.floor(quotient, out=quotient)
    return quotient.astype(np.int64)


def _span_blocks(rows: np.ndarray, width: np.ndarray, budget: int):
    """Cut the rows of boxes (rows (T,) and width (T,) int64, each >= 1) into consecutive runs of
    whole rows of at most ``budget`` samples (at least one row each): yields (first, stop) flat row
    indices (the rows of box t are numbered from ``cumsum(rows)[t - 1]``)."""
    row_end = np.cumsum(rows)
    sample_end = np.cumsum(rows * width)
    total, first = int(row_end[-1]), 0
    while first < total:
        box = int(np.searchsorted(row_end, first, "right"))  # the box holding row ``first``
        before = int(sample_end[box] - (row_end[box] - first) * width[box])  # samples of the rows before it
        last_box = int(np.searchsorted(sample_end, before + budget, "right"))  # first box that overflows
        if last_box >= rows.size:
            stop = total
        else:
            box_start = int(sample_end[last_box] - rows[last_box] * width[last_box])
            stop = int(row_end[last_box] - rows[last_box]) + max(0, (before + budget - box_start) // int(width[last_box]))
        stop = max(stop, first + 1)
        yield first, stop
        first = stop


def span_fragments(triangles: SetupTriangles, index: np.ndarray, bounds: np.ndarray, width: int):
    """The covered pixels of triangles ``index`` (S,) int64 with boxes ``bounds`` (4, S) (none
    empty) by exact integer row spans: for each row of a box, the covered columns are one run
    [lo, hi], found from the three edge functions by :func:`float_edge_span` (or :func:`edge_span`
    where the numbers are too large for float64). Yields FragmentChunks of
    at most :data:`BLOCK_SAMPLES` box samples each, rows in box order."""
    rows = bounds[3] - bounds[1] + 1
    across = bounds[2] - bounds[0] + 1
    origin, step_x, step_y = edge_functions(take_triangles(triangles.fixed, index), triangles.orientation[index],
                                            bounds[0], bounds[1])  # at each box's first pixel, fill rule folded in
    # one table of everything a row needs from its box, repeated for the box's rows in each block
    table = np.stack(origin + step_x + step_y + [across, bounds[0], bounds[1], index])  # (13, S)
    row_end = np.cumsum(rows)
    row_start = row_end - rows
    # |E| at any pixel of a box is at most |origin| + |step_x| (across - 1) + |step_y| (rows - 1), and
    # |step_x| is at most |step_x| across too: below 2^51, float_edge_span's float64 quotients are exact
    reach = sum(np.abs(origin[k]).astype(np.float64) + np.abs(step_x[k]) * across.astype(np.float64)
                + np.abs(step_y[k]) * (rows - 1.0) for k in range(3))
    small = bool(reach.max() < FLOAT_QUOTIENT_BELOW / 2)  # half: room for the float64 rounding of reach
    if small:  # the edges' numbers in float64, exact: -origin_k, -step_y_k, step_x_k (NaN for 0)
        divisor = np.stack(step_x).astype(np.float64)
        divisor[divisor == 0] = np.nan
        table = np.concatenate([np.negative(np.stack(origin + step_y), dtype=np.float64), divisor,
                                table[9:].astype(np.float64)])  # (13, S) float64, exact
    horizontal = [np.cumsum(step == 0) for step in step_x]  # [k][b]: boxes 0 .. b whose edge k runs along the rows
    for first, stop in _span_blocks(rows, across, BLOCK_SAMPLES):
        first_box = int(np.searchsorted(row_end, first, "right"))  # the boxes holding rows first .. stop - 1
        last_box = int(np.searchsorted(row_end, stop - 1, "right"))
        in_block = np.minimum(row_end[first_box:last_box + 1], stop) - np.maximum(row_start[first_box:last_box + 1], first)
        # the boxes' rows are consecutive: each box's numbers repeated for its rows (no gather)
        local = np.arange(first, stop) - np.repeat(row_start[first_box:last_box + 1], in_block)  # row within its box
        own = np.repeat(table[:, first_box:last_box + 1], in_block, axis=1)  # (13, R)
        parallel = [bool(horizontal[k][last_box] > (horizontal[k][first_box - 1] if first_box else 0))
                    for k in range(3)]  # an edge along the rows in this block
        if small:  # float64 (float_edge_span): the same spans, exact
            local_float = local.astype(np.float64)
            lo = np.zeros(local.size)
            hi = own[9] - 1.0
            for k in range(3):
                negated = own[3 + k] * local_float
                negated += own[k]  # -(E_k + inclusive_k) at the row's first box pixel
                float_edge_span(negated, own[6 + k], lo, hi, parallel[k])
            own = own[9:].astype(np.int64)  # across, x_min, y_min, triangle: exact integers
        else:
            lo = np.zeros(local.size, np.int64)
            hi = own[9] - 1
            for k in range(3):
                value = own[6 + k] * local
                value += own[k]  # E_k + inclusive_k at the row's first box pixel
                edge_span(value, own[3 + k], lo, hi, False, parallel[k])
            own = own[9:]
        lo = lo.astype(np.int64, copy=False)
        hi = hi.astype(np.int64, copy=False)
        length = np.maximum(hi - lo + 1, 0)
        count = int(length.sum())
        if count == 0:
            continue
        # run n of length L_n starts at output position p_n = cumsum - L_n; column = x_min + lo_n + (q - p_n)
        offset = own[1] + lo - (np.cumsum(length) - length)  # own: across, x_min, y_min, triangle
        column = np.repeat(offset, length)
        column += np.arange(count)
        row = np.repeat(own[2] + local, length)
        triangle = np.repeat(own[3], length)
        pixel = row * width
        pixel += column
        yield FragmentChunk(pixel=pixel, column=column, row=row, triangle=triangle)


def tile_shape_keys(bounds: np.ndarray) -> np.ndarray:
    """(S,) int16: one key per tile shape of boxes ``bounds`` (4, S) with both sides at most
    :data:`TILE`: ``Sx (TILE + 1) + Sy``."""
    extent_x, extent_y = bounds[2] - bounds[0] + 1, bounds[3] - bounds[1] + 1
    return (extent_x * (TILE + 1) + extent_y).astype(np.int16)


def as_tiles(bounds: np.ndarray, small: np.ndarray) -> np.ndarray:
    """(T,) bool: which of the boxes ``bounds`` (4, T) marked ``small`` (T,) bool (both sides at
    most :data:`EXACT_SIDE`, not empty) are rasterized as dense tiles: those whose tile shape has
    at least :data:`TILE_BUCKET_LEAST` of them; the rest go to the spans (a bucket of a few tiles
    costs more numpy calls than their rows of spans). Either path gives the same fragments."""
    small = small.copy()
    tiles = np.flatnonzero(small)
    if tiles.size:
        key = tile_shape_keys(bounds[:, tiles])
        small[tiles[np.bincount(key)[key] < TILE_BUCKET_LEAST]] = False
    return small


def tile_fragments(triangles: SetupTriangles, index: np.ndarray, bounds: np.ndarray, width: int):
    """The covered pixels of triangles ``index`` (S,) int64 whose boxes ``bounds`` (4, S) have both
    sides at most :data:`EXACT_SIDE` (none empty): each box is one dense tile of its own size,
    tiles of one shape evaluated together (:func:`cover_tiles`). Yields FragmentChunks."""
    key = tile_shape_keys(bounds)
    order = np.argsort(key, kind="stable")  # radix sort: tiles of one shape side by side
    key, triangle, x0, y0 = key[order], index[order], bounds[0][order], bounds[1][order]
    origin, step_x, step_y = edge_functions(take_triangles(triangles.fixed, triangle),
                                            triangles.orientation[triangle], x0, y0)  # per tile, fill rule folded in
    starts = np.flatnonzero(np.diff(key, prepend=-1))
    for begin, end in zip(starts, np.append(starts[1:], key.size)):  # one bucket per tile shape
        tile_width, tile_height = int(key[begin]) // (TILE + 1), int(key[begin]) % (TILE + 1)
        per_block = max(1, BLOCK_SAMPLES // (tile_width * tile_height))
        for start in range(begin, end, per_block):  # blocks of at most BLOCK_SAMPLES samples
            items = slice(start, min(start + per_block, end))
            covered = cover_tiles([e[items] for e in origin], [e[items] for e in step_x],
                                  [e[items] for e in step_y], tile_width, tile_height)
            chunk = covered_fragments(covered, x0[items], y0[items], triangle[items], width)
            del covered  # only the chunks live while they are consumed
            if chunk is not None:
                yield chunk


def rasterize(triangles: SetupTriangles, size: tuple[int, int], only: np.ndarray | None = None,
              bounds: np.ndarray | None = None) -> Iterator[FragmentChunk]:
    """Yield the covered pixel centres of every triangle, block by block.

    triangles: T triangles of non-zero area; size: (W, H); only: None, or (T,) bool: rasterize
    just these triangles (the passes of the occlusion test, :mod:`softraster.occlusion`; the
    chunks' triangle indices still index all T); bounds: None, or the (4, T)
    :func:`pixel_bounds` of all T (made once for several passes).
    Every (pixel, triangle) pair covered under the fill rule appears exactly once.
    Boxes with both sides at most :data:`EXACT_SIDE` pixels, of shapes with at least
    :data:`TILE_BUCKET_LEAST` such boxes (:func:`as_tiles`), are dense tiles (:func:`tile_fragments`),
    the others row spans (:func:`span_fragments`).
    """
    width, _ = size
    if triangles.fixed.shape[0] == 0:
        return
    if bounds is None:  # (4, T) pixel boxes, clamped to the framebuffer
        bounds = pixel_bounds(triangles.fixed, size)
    extent_x, extent_y = bounds[2] - bounds[0] + 1, bounds[3] - bounds[1] + 1
    small = (extent_x <= min(EXACT_SIDE, TILE)) & (extent_y <= min(EXACT_SIDE, TILE))
    nonempty = (extent_x > 0) & (extent_y > 0)
    if only is not None:
        nonempty &= only
    small = as_tiles(bounds, small & nonempty)
    pending, pending_count = [], 0  # small blocks' chunks, handed on together
    for path, chosen in ((tile_fragments, small), (span_fragments, ~small & nonempty)):
        index = np.flatnonzero(chosen)
        if index.size == 0:
            continue
        for chunk in path(triangles, index, bounds[:, index], width):
            if chunk.pixel.size >= JOIN_BELOW:
                yield chunk
                continue
            pending.append(chunk)
            pending_count += chunk.pixel.size
            if pending_count >= JOIN_BELOW:
                yield _joined(pending)
                pending, pending_count = [], 0
    if pending:
        yield _joined(pending)


def _joined(chunks: list[FragmentChunk]) -> FragmentChunk:
    """One chunk holding the fragments of several, in order."""
    if len(chunks) == 1:
        return chunks[0]
    return FragmentChunk(**{field.name: np.concatenate([getattr(chunk, field.name) for chunk in chunks])
                            for field in fields(FragmentChunk)})
