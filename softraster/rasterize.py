"""Stage 4, rasterization: integer edge functions at pixel centres, with GL's fill rule.

Coordinates are the fixed-point ones of :mod:`softraster.triangle_setup`: pixel (i, j)
has its centre at (i << 8, j << 8), y up. For a counter-clockwise triangle (v0, v1, v2)
(clockwise ones are handled by negating their edge functions), edge k runs from ``a = v[k + 1]`` to ``b = v[k + 2]`` (indices mod 3), opposite corner k,
and its edge function is::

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
:data:`TILE` above). Tiles of equal shape
form a bucket, evaluated as one dense (tiles, Sy, Sx) block, chunked so that no block has
more than :data:`BLOCK_SAMPLES` samples. Peak memory of this stage is about
``80 bytes x BLOCK_SAMPLES`` (~ 84 MB) plus the fragments of one chunk.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from .conventions import SUBPIXEL_BITS
from .triangle_setup import SetupTriangles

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


def edge_planes(fixed: np.ndarray, orientation: np.ndarray) -> np.ndarray:
    """Edge functions as E_k = A_k x + B_k y + C_k, for triangles (T, 3, 2) int64 of
    orientation (T,) +1 / -1. A clockwise triangle's coefficients are negated, which is the
    same edge run the other way: every triangle is then counter-clockwise to the rasterizer.

    Returns (T, 3, 3) int64: [..., k, :] = (A_k, B_k, C_k), for x, y in fixed point.
    """
    x, y = fixed[..., 0], fixed[..., 1]
    planes = np.empty(x.shape + (3,), np.int64)
    for k in range(3):  # edge k runs from v[k + 1] to v[k + 2]
        ax, ay = x[:, (k + 1) % 3], y[:, (k + 1) % 3]
        dx = (x[:, (k + 2) % 3] - ax) * orientation
        dy = (y[:, (k + 2) % 3] - ay) * orientation
        planes[:, k, 0], planes[:, k, 1], planes[:, k, 2] = -dy, dx, dy * ax - dx * ay
    return planes


def inclusive_edges(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The fill rule, from the edge coefficients A = -dy, B = dx (T, 3) int64: 1 where edge k
    owns the pixel centres on it, else 0. Left edges (dy < 0) and bottom edges (dy == 0,
    dx > 0) of a counter-clockwise triangle in y-up window space are inclusive.
    """
    dy, dx = -A, B
    return ((dy < 0) | ((dy == 0) & (dx > 0))).astype(np.int64)


def pixel_bounds(fixed: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Inclusive pixel box of the centres each triangle can cover, clamped to the framebuffer.

    fixed (T, 3, 2) int64 -> (T, 4) int64 columns (x_min, y_min, x_max, y_max); empty when min > max.
    """
    width, height = size
    lowest = np.minimum(np.minimum(fixed[:, 0], fixed[:, 1]), fixed[:, 2])  # (T, 2)
    highest = np.maximum(np.maximum(fixed[:, 0], fixed[:, 1]), fixed[:, 2])
    low = -((-lowest) >> SUBPIXEL_BITS)  # ceil: first centre at or right of the leftmost corner
    high = highest >> SUBPIXEL_BITS  # floor
    low = np.maximum(low, 0)
    high = np.minimum(high, [width - 1, height - 1])
    return np.concatenate([low, high], axis=1)


def _next_power_of_two(values: np.ndarray) -> np.ndarray:
    return np.left_shift(1, np.ceil(np.log2(np.maximum(values, 1))).astype(np.int64))


def tiles(bounds: np.ndarray):
    """Cut the boxes (T, 4) into tiles. Returns triangle (K,), x0 (K,), y0 (K,), and the tile
    shape (K, 2) = (Sx, Sy), all int64; boxes that are empty give no tiles."""
    extent = bounds[:, 2:] - bounds[:, :2] + 1  # (T, 2) box width, height
    nonempty = (extent[:, 0] > 0) & (extent[:, 1] > 0)
    triangle = np.flatnonzero(nonempty)
    origin = bounds[:, :2]
    if triangle.size < nonempty.size:
        extent, origin = extent[nonempty], origin[nonempty]
    # exact sides for small boxes (no wasted samples), powers of two up to TILE above
    big = extent > EXACT_SIDE
    if not big.any():  # every box is one tile of its own size (small triangles, the common case)
        return triangle, origin[:, 0], origin[:, 1], extent
    shape = extent.copy()
    shape[big] = np.minimum(_next_power_of_two(extent[big]), TILE)  # (T', 2)
    count = -(-extent // shape)  # tiles across, up
    per_triangle = count[:, 0] * count[:, 1]
    item_triangle = np.repeat(np.arange(triangle.size), per_triangle)
    first = np.cumsum(per_triangle) - per_triangle
    local = np.arange(item_triangle.size) - first[item_triangle]
    tile_x = local % count[item_triangle, 0]
    tile_y = local // count[item_triangle, 0]
    x0 = origin[item_triangle, 0] + tile_x * shape[item_triangle, 0]
    y0 = origin[item_triangle, 1] + tile_y * shape[item_triangle, 1]
    return triangle[item_triangle], x0, y0, shape[item_triangle]


def rasterize(triangles: SetupTriangles, size: tuple[int, int]) -> Iterator[FragmentChunk]:
    """Yield the covered pixel centres of every triangle, block by block.

    triangles: T triangles of non-zero area; size: (W, H).
    Every (pixel, triangle) pair covered under the fill rule appears exactly once.
    """
    width, _ = size
    if triangles.fixed.shape[0] == 0:
        return
    bounds = pixel_bounds(triangles.fixed, size)
    triangle, x0, y0, shape = tiles(bounds)
    coefficients = edge_planes(triangles.fixed, triangles.orientation)  # (T, 3, 3): A, B, C
    # inside  <=>  E_k + inclusive_k > 0 for k = 0, 1, 2: fold the fill rule into C
    coefficients[..., 2] += inclusive_edges(coefficients[..., 0], coefficients[..., 1])
    bucket_key = shape[:, 0] * (TILE + 1) + shape[:, 1]
    by_bucket = np.argsort(bucket_key, kind="stable")
    keys, starts = np.unique(bucket_key[by_bucket], return_index=True)
    for key, begin, end in zip(keys, starts, np.append(starts[1:], by_bucket.size)):  # one pass per tile shape
        members = by_bucket[begin:end]
        tile_width, tile_height = int(key // (TILE + 1)), int(key % (TILE + 1))
        per_block = max(1, BLOCK_SAMPLES // (tile_width * tile_height))
        offset_x = np.arange(tile_width, dtype=np.int64)
        offset_y = np.arange(tile_height, dtype=np.int64)
        for start in range(0, members.size, per_block):
            items = members[start : start + per_block]
            owner = triangle[items]
            block = np.take(coefficients, owner, axis=0)  # (n, 3, 3); np.take gathers rows faster than indexing
            owner_bounds = np.take(bounds, owner, axis=0)
            column = x0[items, None] + offset_x  # (n, Sx) pixel i
            row = y0[items, None] + offset_y  # (n, Sy) pixel j
            # tiles of an exact side fit their box; wider ones may overhang it on the last tile
            inside_x = np.ones((1, 1), bool) if tile_width <= EXACT_SIDE else (column <= owner_bounds[:, 2:3])
            inside_y = np.ones((1, 1), bool) if tile_height <= EXACT_SIDE else (row <= owner_bounds[:, 3:4])
            covered = np.broadcast_to(inside_x[:, None, :] & inside_y[:, :, None], (items.size, tile_height, tile_width)).copy()
            x, y = column << SUBPIXEL_BITS, row << SUBPIXEL_BITS  # pixel centres in fixed point
            inside = np.empty_like(covered)
            for k in range(3):  # E_k + inclusive_k = (A x + C') + B y > 0  <=>  A x + C' > -B y
                along_x = block[:, k, 0, None] * x + block[:, k, 2, None]  # (n, Sx)
                minus_along_y = -block[:, k, 1, None] * y  # (n, Sy)
                np.greater(along_x[:, None, :], minus_along_y[:, :, None], out=inside)  # no (n, Sy, Sx) int64
                covered &= inside
            item, oy, ox = np.nonzero(covered)
            if item.size == 0:
                continue
            pixel_column = column[item, ox]
            pixel_row = row[item, oy]
            yield FragmentChunk(
                pixel=pixel_row * width + pixel_column, column=pixel_column, row=pixel_row, triangle=owner[item]
            )
