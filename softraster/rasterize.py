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

Vectorisation: each triangle's pixel bounding box is cut into tiles of Sx x Sy pixels,
Sx, Sy fitted to the box (its exact sides up to :data:`EXACT_SIDE`, powers of two up to
:data:`TILE` above). Tiles of equal shape form a bucket, evaluated as one dense boolean
(Sy, Sx, tiles) block, sample-major so that numpy's inner loops run over the tiles, and chunked
so that no block has more than :data:`BLOCK_SAMPLES` samples. Peak memory of this stage is about
``34 bytes x BLOCK_SAMPLES`` (~ 36 MB, when every sample is covered: 2 bytes per sample for the
edge tests, 32 per covered sample for the decoding and the yielded chunk, measured) plus about
230 bytes per tile (the edge functions and bookkeeping of the bucket-sorted tiles, measured on
the 327,680-triangle icosphere). Blocks of fewer than :data:`JOIN_BELOW` fragments are joined
before they are handed on (at most twice that many fragments held).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Iterator

import numpy as np

from .conventions import SUBPIXEL_BITS
from .triangle_setup import SetupTriangles, take_triangles

#: Largest tile side in pixels.
TILE = 64
#: Boxes up to this side get tiles of exactly their size.
EXACT_SIDE = 8
#: Most samples (tile pixels) evaluated in one dense block.
BLOCK_SAMPLES = 1 << 20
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
    x, y = [fixed[:, k, 0] for k in range(3)], [fixed[:, k, 1] for k in range(3)]
    ceil = (1 << SUBPIXEL_BITS) - 1  # first centre at or right of (above) the lowest corner
    return np.stack([
        np.maximum((np.minimum(np.minimum(x[0], x[1]), x[2]) + ceil) >> SUBPIXEL_BITS, 0),
        np.maximum((np.minimum(np.minimum(y[0], y[1]), y[2]) + ceil) >> SUBPIXEL_BITS, 0),
        np.minimum(np.maximum(np.maximum(x[0], x[1]), x[2]) >> SUBPIXEL_BITS, width - 1),
        np.minimum(np.maximum(np.maximum(y[0], y[1]), y[2]) >> SUBPIXEL_BITS, height - 1),
    ])


def _next_power_of_two(values: np.ndarray) -> np.ndarray:
    return np.left_shift(1, np.ceil(np.log2(np.maximum(values, 1))).astype(np.int64))


def tiles(bounds: np.ndarray):
    """Cut the boxes (4, T) into tiles. Returns triangle (K,), x0 (K,), y0 (K,) (the tile's first
    pixel), shape_x (K,), shape_y (K,) (its size Sx, Sy), all int64, in triangle order; boxes
    that are empty give no tiles."""
    extent_x, extent_y = bounds[2] - bounds[0] + 1, bounds[3] - bounds[1] + 1
    triangle = np.flatnonzero((extent_x > 0) & (extent_y > 0))
    if triangle.size < extent_x.size:
        bounds, extent_x, extent_y = bounds[:, triangle], extent_x[triangle], extent_y[triangle]
    # exact sides for small boxes (no wasted samples), powers of two up to TILE above
    big_x, big_y = extent_x > EXACT_SIDE, extent_y > EXACT_SIDE
    if not (big_x.any() or big_y.any()):  # every box is one tile of its own size (small triangles, the common case)
        return triangle, bounds[0], bounds[1], extent_x, extent_y
    shape_x = np.where(big_x, np.minimum(_next_power_of_two(extent_x), TILE), extent_x)
    shape_y = np.where(big_y, np.minimum(_next_power_of_two(extent_y), TILE), extent_y)
    count_x, count_y = -(-extent_x // shape_x), -(-extent_y // shape_y)  # tiles across, up
    per_triangle = count_x * count_y
    item = np.repeat(np.arange(triangle.size), per_triangle)
    local = np.arange(item.size) - np.repeat(np.cumsum(per_triangle) - per_triangle, per_triangle)
    across = count_x[item]
    x0 = bounds[0, item] + (local % across) * shape_x[item]
    y0 = bounds[1, item] + (local // across) * shape_y[item]
    return triangle[item], x0, y0, shape_x[item], shape_y[item]


def cover_tiles(origin, step_x, step_y, tile_width: int, tile_height: int, last_x=None, last_y=None) -> np.ndarray:
    """The edge tests of n tiles of one shape Sx x Sy, sample-major.

    origin, step_x, step_y: per edge k, an (n,) int64 array (:func:`edge_functions` of the tiles);
    last_x, last_y: (n,) int64 offset of the box's last column / row in each tile, or None where
    the tiles fit their boxes (exact sides). Returns covered (Sy, Sx, n) bool: ``covered[oy, ox, t]``
    for pixel ``(x0[t] + ox, y0[t] + oy)``. Memory: 2 bytes per sample.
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
    if last_x is not None:  # a wide tile may overhang its box on the last tile across
        covered &= (offset_x <= last_x)[None, :, :]
    if last_y is not None:
        covered &= (offset_y <= last_y)[:, None, :]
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


def rasterize(triangles: SetupTriangles, size: tuple[int, int]) -> Iterator[FragmentChunk]:
    """Yield the covered pixel centres of every triangle, block by block.

    triangles: T triangles of non-zero area; size: (W, H).
    Every (pixel, triangle) pair covered under the fill rule appears exactly once.
    """
    width, _ = size
    if triangles.fixed.shape[0] == 0:
        return
    bounds = pixel_bounds(triangles.fixed, size)  # (4, T) pixel boxes, clamped to the framebuffer
    triangle, x0, y0, shape_x, shape_y = tiles(bounds)  # the boxes cut into tiles
    key = (shape_x * (TILE + 1) + shape_y).astype(np.int16)  # one key per tile shape (< 2^15 for TILE <= 180)
    order = np.argsort(key, kind="stable")  # radix sort: tiles of one shape side by side
    key, triangle, x0, y0 = key[order], triangle[order], x0[order], y0[order]
    del order, shape_x, shape_y
    x_last, y_last = bounds[2, triangle], bounds[3, triangle]  # the box's last pixel (tiles may overhang)
    origin, step_x, step_y = edge_functions(take_triangles(triangles.fixed, triangle),
                                            triangles.orientation[triangle], x0, y0)  # per tile, fill rule folded in
    pending, pending_count = [], 0  # small blocks' chunks, handed on together
    starts = np.flatnonzero(np.diff(key, prepend=-1))
    for begin, end in zip(starts, np.append(starts[1:], key.size)):  # one bucket per tile shape
        tile_width, tile_height = int(key[begin]) // (TILE + 1), int(key[begin]) % (TILE + 1)
        per_block = max(1, BLOCK_SAMPLES // (tile_width * tile_height))
        for start in range(begin, end, per_block):  # blocks of at most BLOCK_SAMPLES samples
            items = slice(start, min(start + per_block, end))
            covered = cover_tiles(
                [e[items] for e in origin], [e[items] for e in step_x], [e[items] for e in step_y],
                tile_width, tile_height,
                x_last[items] - x0[items] if tile_width > EXACT_SIDE else None,
                y_last[items] - y0[items] if tile_height > EXACT_SIDE else None,
            )
            chunk = covered_fragments(covered, x0[items], y0[items], triangle[items], width)
            del covered  # only the chunks live while they are consumed
            if chunk is not None and chunk.pixel.size >= JOIN_BELOW:
                yield chunk
            elif chunk is not None:
                pending.append(chunk)
                pending_count += chunk.pixel.size
            del chunk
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
