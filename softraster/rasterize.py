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
knows the rule: :func:`inclusive_edges`.

Vectorisation: each triangle's pixel bounding box is cut into tiles of Sx x Sy pixels,
Sx, Sy fitted to the box (its exact sides up to :data:`EXACT_SIDE`, powers of two up to
:data:`TILE` above). Tiles of equal shape form a bucket, evaluated as one dense boolean
(Sy, Sx, tiles) block, sample-major so that numpy's inner loops run over the tiles, and chunked
so that no block has more than :data:`BLOCK_SAMPLES` samples. Peak memory of this stage is about
``52 bytes x BLOCK_SAMPLES`` (~ 55 MB, measured with every sample covered, the yielded chunk
included) plus about 230 bytes per tile (the edge functions and bookkeeping of the bucket-sorted
tiles, measured on the 327,680-triangle icosphere).
"""

from __future__ import annotations

from dataclasses import dataclass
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



@dataclass(frozen=True)
class FragmentChunk:
    """Covered pixel centres of some triangles (one block of the rasterizer).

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
        origin.append(dx * (origin_y - ay) - dy * (origin_x - ax) + inclusive_edges(dx, dy))
        step_x.append(-dy << SUBPIXEL_BITS)
        step_y.append(dx << SUBPIXEL_BITS)
    return origin, step_x, step_y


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


def rasterize(triangles: SetupTriangles, size: tuple[int, int]) -> Iterator[FragmentChunk]:
    """Yield the covered pixel centres of every triangle, block by block.

    triangles: T triangles of non-zero area; size: (W, H).
    Every (pixel, triangle) pair covered under the fill rule appears exactly once.

    A bucket of n tiles of Sx x Sy pixels is evaluated sample-major: the edge tests of one
    block are a (Sy, Sx, n) boolean array, so that numpy's inner loops run over the n tiles.
    """
    width, _ = size
    if triangles.fixed.shape[0] == 0:
        return
    bounds = pixel_bounds(triangles.fixed, size)
    triangle, x0, y0, shape_x, shape_y = tiles(bounds)
    key = (shape_x * (TILE + 1) + shape_y).astype(np.int16)  # one key per tile shape (< 2^15 for TILE <= 180)
    order = np.argsort(key, kind="stable")  # radix sort: tiles of one shape side by side
    key, triangle, x0, y0 = key[order], triangle[order], x0[order], y0[order]
    del order, shape_x, shape_y
    x_last, y_last = bounds[2, triangle], bounds[3, triangle]  # the box's last pixel (tiles may overhang)
    origin, step_x, step_y = edge_functions(take_triangles(triangles.fixed, triangle),
                                            triangles.orientation[triangle], x0, y0)
    starts = np.flatnonzero(np.diff(key, prepend=-1))
    for begin, end in zip(starts, np.append(starts[1:], key.size)):  # one pass per tile shape
        tile_width, tile_height = int(key[begin]) // (TILE + 1), int(key[begin]) % (TILE + 1)
        per_block = max(1, BLOCK_SAMPLES // (tile_width * tile_height))
        offset_x = np.arange(tile_width, dtype=np.int64)[:, None]  # (Sx, 1)
        offset_y = np.arange(tile_height, dtype=np.int64)[:, None]  # (Sy, 1)
        for start in range(begin, end, per_block):
            items = slice(start, min(start + per_block, end))
            n = items.stop - items.start
            covered = np.empty((tile_height, tile_width, n), bool)
            inside = np.empty_like(covered)
            for k in range(3):  # E_k + inclusive_k = along_x + along_y > 0  <=>  along_x > -along_y
                along_x = origin[k][items] + offset_x * step_x[k][items]  # (Sx, n)
                minus_along_y = offset_y * -step_y[k][items]  # (Sy, n)
                np.greater(along_x[None, :, :], minus_along_y[:, None, :], out=inside if k else covered)
                if k:
                    covered &= inside
            # tiles of an exact side fit their box; wider ones may overhang it on the last tile
            if tile_width > EXACT_SIDE:
                covered &= (x0[items] + offset_x <= x_last[items])[None, :, :]
            if tile_height > EXACT_SIDE:
                covered &= (y0[items] + offset_y <= y_last[items])[:, None, :]
            flat = np.flatnonzero(covered)  # = (oy * Sx + ox) * n + item
            del covered, inside
            if flat.size == 0:
                continue
            # decode in place (bounded memory): flat -> item, sample -> ox
            sample = flat // n
            item = np.subtract(flat, sample * n, out=flat)
            oy = sample // tile_width
            ox = np.subtract(sample, oy * tile_width, out=sample)
            column = np.take(x0[items], item)
            column += ox
            row = np.take(y0[items], item)
            row += oy
            owner = np.take(triangle[items], item)
            del flat, sample, item, oy, ox
            pixel = row * width
            pixel += column
            yield FragmentChunk(pixel=pixel, column=column, row=row, triangle=owner)
