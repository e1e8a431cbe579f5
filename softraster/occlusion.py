"""Hierarchical-Z occlusion culling (issue 12), exact: the depth test of stage 6 in two passes, with
the triangles of the second pass that cannot win any depth test skipped before they are rasterized.

Pass 1 rasterizes the front-facing triangles (counter-clockwise, ``SetupTriangles.orientation > 0``)
and folds their fragments into the buffer of keys (:mod:`softraster.depth_buffer`) as always.
From that buffer a max pyramid is built (:func:`occlusion_pyramid`): level 0 holds, for each cell
of 8 x 8 pixels, the largest *order* (``key >> 32``: the float32 bits of the stored depth, or the
unorm code, counted from the far end for GL_GREATER, so that a smaller order always passes)
held by any of its pixels; level l + 1 the largest of 2 x 2 cells of level l. An empty pixel holds
the clear value's order, the largest a fragment can reach or fail against, so it never culls.

Pass 2 holds the rest (the back faces: on a closed mesh they are covered by front faces wherever
they are not at a silhouette). For each of its triangles a sound bound is computed
(:func:`nearest_orders`): an order no fragment of the triangle can be below. The triangle is
skipped when that bound is *strictly* greater than the pyramid's largest order over every cell its
pixel box touches (:func:`occluded`; the level where the box spans at most 2 x 2 cells). Then
every fragment it has is strictly behind what each of its pixels already holds: its key (order in
the high bits) is greater than the held one, so it fails the test whatever the draw order (the
buffer only gets nearer, and a tie in the order would need an equal order, excluded by the strict
comparison). Removing such a fragment leaves every pixel's minimum key, and so every output, as it
was: the result is bit-identical to testing every fragment. The remaining triangles of pass 2 are
rasterized, and each of their fragments first meets an early depth test (:func:`early_depth_test`,
GL's early-Z, exact by the same argument at one pixel): where the key the buffer holds is below
the triangle's bound (``order << 32``), the fragment loses and is dropped before its depth is
computed; the rest are tested as always. (Spot at 1024 x 1024: of pass 2's 81,739 fragments, 641
reach the key computation; Suzanne: 11,185 of 139,904.)

The bound. A fragment's depth is ``d = clamp(fma32(dzdy, j, fma32(dzdx, i, a0)))`` at a covered
pixel centre (i, j) (:func:`softraster.interpolate.fragment_depth`), with the triangle's float32
plane (a0, dzdx, dzdy). The plane f(x, y) = a0 + dzdx x + dzdy y is affine, and a covered centre
lies in the closed triangle of the snapped corners v_k (fixed point / 256, the rasterizer's
coordinates), so f at a covered centre is a convex combination of the f(v_k): at least their
minimum. Each fma32 rounds once (relative error at most u = 2^-24, plus 2^-150 below the normal
range), so ``|d - f(i, j)| <= 2 u (1 + u) S + 2^-149`` with ``S = |a0| + |dzdx| i_max + |dzdy| j_max``
(i, j >= 0 inside the clamped box). The bound subtracts :data:`MARGIN` ``* S'`` (S' the same with
the corners' |x|, |y| too, which also covers the float64 rounding of the f(v_k), a few 2^-53 S')
plus 2^-140 from min f(v_k) (adds it to max f(v_k) for GL_GREATER), rounds the result to float32
*towards* the safe side, clamps it to [0, 1] and converts it with the buffer's own
:func:`~softraster.depth_buffer.stored_value` and :func:`~softraster.depth_buffer.stored_keys`:
clamping, float32 rounding of ``z (2^b - 1)`` and rint are all monotone, so the bound's order is
at most (GL_LESS) the order of every fragment of the triangle. Non-finite planes, or a bound
that is not finite, never cull.

Memory: the pyramid is about an int32 per 48 pixels, made from the buffer band by band (its
largest temporary: an int64 per 8 pixels); the per-triangle arrays of pass 2 are a few int64 each.
"""

from __future__ import annotations

import numpy as np

from .conventions import SUBPIXEL_BITS, float32_toward
from .depth_buffer import (STANDARD, DepthSetup, KeyBuffer, Visible, cleared_buffer, fold_chunks, fragment_keys,
                           stored_keys, stored_value)
from .rasterize import FragmentChunk, edge_functions, pixel_bounds, rasterize
from .triangle_setup import SetupTriangles, take_triangles

#: log2 of the side of level 0's cells (8 x 8 pixels).
CELL_SHIFT = 3
#: The bound's margin, times S' (the module docstring): 2^-22 = 4 u, twice the 2 u (1 + u) the
#: two roundings of fma32 can take, the rest for the float64 evaluation of the corners' f(v_k).
MARGIN = 2.0 ** -22
#: The margin's absolute part, for depths below float32's normal range (2^-149 per rounding).
MARGIN_TINY = 2.0 ** -140
#: Pixels of the buffer read at a time while level 0 of the pyramid is made (2 MiB of keys).
BAND_PIXELS = 1 << 18
#: Cells a side of the finer test (:func:`occluded_in_cells`; 0: only the 2 x 2 test of the box).
FINE_CELLS = 8
#: Boxes at least this many pixels wide or high get the finer test (:func:`occluded_in_cells`).
FINE_SIDE = 64
#: The occlusion test on (True) or off for every render (False: one pass, as before it; for A/B).
ENABLED = True
#: Bounds larger than this (|a0| + slopes times coordinates) never cull (no overflow to reason about).
LARGEST_BOUND = 2.0 ** 60


def nearest_corner(values, setup: DepthSetup = STANDARD) -> np.ndarray:
    """The plane's value at the nearest corner: values, three (S,) float64 arrays (f at the
    corners) -> (S,) their minimum (GL_LESS), or their maximum (GL_GREATER, reversed Z)."""
    pick = np.maximum if setup.reversed else np.minimum
    return pick(pick(values[0], values[1]), values[2])


def nearest_depths(triangles: SetupTriangles, index: np.ndarray, bounds: np.ndarray, setup: DepthSetup = STANDARD):
    """For triangles ``index`` (S,) with pixel boxes ``bounds`` (4, S): (near, margin, known), each
    (S,): the exact plane's value at the nearest corner (float64, :func:`nearest_corner`), the
    margin of the fragment depth's roundings (the module docstring), and where both are finite
    (elsewhere nothing is known and nothing is culled)."""
    plane = take_triangles(np.asarray(triangles.depth_plane, dtype=np.float32), index).astype(np.float64).T  # (3, S)
    a0, dzdx, dzdy = plane
    fixed = take_triangles(triangles.fixed, index)  # (S, 3, 2) int64, component-major
    scale = 1.0 / (1 << SUBPIXEL_BITS)
    xs = [fixed[:, k, 0] * scale for k in range(3)]  # exact: pixel units
    ys = [fixed[:, k, 1] * scale for k in range(3)]
    with np.errstate(over="ignore", invalid="ignore"):
        reach_x = np.maximum(np.maximum(np.abs(xs[0]), np.abs(xs[1])), np.maximum(np.abs(xs[2]), bounds[2]))
        reach_y = np.maximum(np.maximum(np.abs(ys[0]), np.abs(ys[1])), np.maximum(np.abs(ys[2]), bounds[3]))
        values = []  # f(v_k) = (a0 + dzdx x_k) + dzdy y_k, in place (an addition commutes exactly)
        for x, y in zip(xs, ys):
            value = np.multiply(dzdx, x)
            value += a0
            value += np.multiply(dzdy, y, out=y)  # y_k is not needed after this (reach_y is taken)
            values.append(value)
        size = np.abs(a0) + np.abs(dzdx) * reach_x + np.abs(dzdy) * reach_y  # S'
        margin = size * MARGIN + MARGIN_TINY
        near = nearest_corner(values, setup)
        known = np.isfinite(a0) & np.isfinite(dzdx) & np.isfinite(dzdy) & np.isfinite(near) & (size < LARGEST_BOUND)
    return near, margin, known


def bound_orders(near: np.ndarray, margin: np.ndarray, known: np.ndarray, setup: DepthSetup = STANDARD) -> np.ndarray:
    """The orders (``key >> 32``) no fragment can be below, from the nearest plane values ``near``
    (float64, any shape) and their margins: near - margin (+ for GL_GREATER) rounded to float32
    towards the far side, clamped to [0, 1], stored (:func:`~softraster.depth_buffer.stored_value`)
    and ordered as the keys are; -1 (never culls) where not ``known``."""
    with np.errstate(over="ignore", invalid="ignore"):
        bound = near + margin if setup.reversed else near - margin  # GL_GREATER: nearer is larger
        depth = float32_toward(bound, upward=setup.reversed)  # towards the far side
        known = known & np.isfinite(bound)
    depth = np.clip(np.where(known, depth, np.float32(0.0)), np.float32(0.0), np.float32(1.0)).ravel()
    orders = stored_keys(stored_value(depth, setup), np.full(depth.size, -1, np.int64), setup) >> 32
    orders[~known.ravel()] = -1
    return orders.reshape(np.shape(near))


def nearest_orders(triangles: SetupTriangles, index: np.ndarray, bounds: np.ndarray,
                   setup: DepthSetup = STANDARD) -> np.ndarray:
    """(S,) int64: for triangles ``index`` (S,) with pixel boxes ``bounds`` (4, S)
    (:func:`softraster.rasterize.pixel_bounds`), an order (``key >> 32``) that no fragment of
    the triangle is below, or -1 where none is known (never culled). The module docstring gives
    the argument."""
    near, margin, known = nearest_depths(triangles, index, bounds, setup)
    return bound_orders(near, margin, known, setup)


def occlusion_pyramid(buffer: np.ndarray, size: tuple[int, int]) -> list[np.ndarray]:
    """The max pyramid of a buffer of keys (W * H,) int64 (window index j * W + i): level l is an
    int32 array (rows, columns) whose cell (r, c) holds the largest order (``key >> 32``) of the
    pixels i in [c 2^s, (c + 1) 2^s), j in [r 2^s, (r + 1) 2^s), s = :data:`CELL_SHIFT` + l
    (pixels outside the framebuffer count as -1); the last level is 1 x 1.

    Level 0 is made from the keys themselves: the largest key of a set of pixels has the largest
    order (the order is in the high bits), so three halvings along the rows (the maxima of
    neighbouring pairs, contiguous reads), one maximum over each cell's 8 rows, then ``>> 32``, in
    bands of :data:`BAND_PIXELS` pixels (the largest temporary: half a band's keys, and an int64
    per 8 pixels)."""
    width, height = size
    cell = 1 << CELL_SHIFT
    keys = np.ascontiguousarray(buffer, dtype=np.int64).reshape(height, width)
    columns, rows = -(-width // cell), -(-height // cell)
    full = width - width % cell  # columns in whole cells; the rest is one cell of fewer
    across = np.empty((height, columns), np.int64)  # the maximum of each row's runs of 8 pixels
    band = max(1, BAND_PIXELS // max(width, 1))  # rows at a time: the temporaries stay small
    for first in range(0, height, band):
        part = keys[first:first + band]
        if full:
            half = part[:, :full]
            for _ in range(CELL_SHIFT):
                pairs = half.reshape(half.shape[0], half.shape[1] // 2, 2)
                half = np.maximum(pairs[:, :, 0], pairs[:, :, 1])
            across[first:first + band, :full // cell] = half
        if full < width:
            across[first:first + band, -1] = part[:, full:].max(axis=1)
    whole = height - height % cell
    level = np.empty((rows, columns), np.int64)
    if whole:
        level[:whole // cell] = across[:whole].reshape(whole // cell, cell, columns).max(axis=1)
    if whole < height:
        level[-1] = across[whole:].max(axis=0)
    level = (level >> 32).astype(np.int32)
    levels = [level]
    while level.shape[0] > 1 or level.shape[1] > 1:
        r, c = level.shape
        if r % 2 or c % 2:
            level = np.pad(level, ((0, r % 2), (0, c % 2)), constant_values=-1)
        level = np.maximum(np.maximum(level[0::2, 0::2], level[0::2, 1::2]), np.maximum(level[1::2, 0::2], level[1::2, 1::2]))
        levels.append(level)
    return levels


def level_shifts(bounds: np.ndarray, levels: int, most: int) -> np.ndarray:
    """(S,) int64: for pixel boxes ``bounds`` (4, S), the shift ``CELL_SHIFT + l`` of the finest of
    ``levels`` pyramid levels l where each box spans at most ``most`` cells a side (the coarsest
    level where none does): one step per level for all boxes at once, not a loop per triangle."""
    x0, y0, x1, y1 = bounds
    shift = np.full(x0.size, CELL_SHIFT, np.int64)
    for _ in range(levels):
        wide = ((x1 >> shift) - (x0 >> shift) >= most) | ((y1 >> shift) - (y0 >> shift) >= most)
        if not wide.any():
            break
        shift[wide] += 1
    return np.minimum(shift, CELL_SHIFT + levels - 1)


def occluded(pyramid: list[np.ndarray], bounds: np.ndarray, nearest: np.ndarray) -> np.ndarray:
    """(S,) bool: the triangles with pixel boxes ``bounds`` (4, S) (none empty) and bounds
    ``nearest`` (S,) (:func:`nearest_orders`) that lose every depth test: nearest is strictly
    greater than the largest order of every cell their box touches, at the finest level where
    the box spans at most 2 x 2 cells (:func:`occlusion_pyramid`)."""
    x0, y0, x1, y1 = bounds
    shift = level_shifts(bounds, len(pyramid), 2)
    farthest = np.full(x0.size, np.iinfo(np.int64).max, np.int64)
    for number, level in enumerate(pyramid):
        chosen = np.flatnonzero(shift == CELL_SHIFT + number)
        if chosen.size == 0:
            continue
        s = CELL_SHIFT + number
        cx0, cx1 = np.take(x0, chosen) >> s, np.take(x1, chosen) >> s
        row0, row1 = (np.take(y0, chosen) >> s) * level.shape[1], (np.take(y1, chosen) >> s) * level.shape[1]
        cells = level.reshape(-1)  # flat: the cell (cy, cx) is cy * width + cx
        farthest[chosen] = np.maximum(np.maximum(np.take(cells, row0 + cx0), np.take(cells, row0 + cx1)),
                                      np.maximum(np.take(cells, row1 + cx0), np.take(cells, row1 + cx1)))
    return nearest > farthest


def occluded_in_cells(pyramid: list[np.ndarray], triangles: SetupTriangles, index: np.ndarray,
                      bounds: np.ndarray, nearest: tuple, setup: DepthSetup = STANDARD) -> np.ndarray:
    """(S,) bool: the finer test, cell by cell, for triangles ``index`` with boxes ``bounds`` (4, S)
    (none empty): at the finest level where the box spans at most :data:`FINE_CELLS` cells a side,
    each cell of the box is either one the triangle covers no pixel centre of (each edge function's
    largest value over the cell's centres, at a corner of their rectangle, fails the fill rule's
    test: exact integers) or one where the triangle's bound there, the plane's nearest value over
    the cell's centres (a corner of their rectangle) but no nearer than its nearest corner, less
    the margin, is strictly behind the cell's farthest stored order. True where every cell is.
    nearest: the triangles' (near, margin, known) of :func:`nearest_depths`."""
    x0, y0, x1, y1 = bounds
    shift = level_shifts(bounds, len(pyramid), FINE_CELLS)[:, None]  # (S, 1)
    slot = np.arange(FINE_CELLS, dtype=np.int64)
    cx = ((x0[:, None] >> shift) + slot[None, :])[:, None, :]  # (S, 1, G)
    cy = ((y0[:, None] >> shift) + slot[None, :])[:, :, None]  # (S, G, 1)
    shift = shift[:, :, None]
    px0 = np.maximum(cx << shift, x0[:, None, None]) - x0[:, None, None]  # the cell's centres, from the box corner
    px1 = np.minimum(((cx + 1) << shift) - 1, x1[:, None, None]) - x0[:, None, None]
    py0 = np.maximum(cy << shift, y0[:, None, None]) - y0[:, None, None]
    py1 = np.minimum(((cy + 1) << shift) - 1, y1[:, None, None]) - y0[:, None, None]
    inside = (px0 <= px1) & (py0 <= py1)  # (S, G, G): cells of the box
    origin, step_x, step_y = edge_functions(take_triangles(triangles.fixed, index), triangles.orientation[index], x0, y0)
    for k in range(3):  # the largest E_k + inclusive_k over the cell's centres > 0, or no centre is covered
        sx, sy = step_x[k][:, None, None], step_y[k][:, None, None]
        largest = origin[k][:, None, None] + np.maximum(sx * px0, sx * px1) + np.maximum(sy * py0, sy * py1)
        inside &= largest > 0
    near, margin, known = nearest
    plane = np.asarray(take_triangles(triangles.depth_plane, index), dtype=np.float64)
    a0, dzdx, dzdy = (plane[:, k][:, None, None] for k in range(3))
    fx0, fx1 = dzdx * (px0 + x0[:, None, None]), dzdx * (px1 + x0[:, None, None])  # exact products
    fy0, fy1 = dzdy * (py0 + y0[:, None, None]), dzdy * (py1 + y0[:, None, None])
    with np.errstate(over="ignore", invalid="ignore"):
        if setup.reversed:
            cell_near = np.minimum(a0 + np.maximum(fx0, fx1) + np.maximum(fy0, fy1), near[:, None, None])
        else:
            cell_near = np.maximum(a0 + np.minimum(fx0, fx1) + np.minimum(fy0, fy1), near[:, None, None])
    orders = bound_orders(cell_near, np.broadcast_to(margin[:, None, None], cell_near.shape),
                          np.broadcast_to(known[:, None, None], cell_near.shape), setup)
    farthest = np.full(inside.shape, np.iinfo(np.int64).max, np.int64)
    level_of = np.broadcast_to(shift - CELL_SHIFT, inside.shape)
    for number, level in enumerate(pyramid):
        chosen = inside & (level_of == number)
        if chosen.any():
            row, column = np.broadcast_to(cy, inside.shape)[chosen], np.broadcast_to(cx, inside.shape)[chosen]
            farthest[chosen] = level[row, column]
    return (~inside | (orders > farthest)).all(axis=(1, 2))


def occluded_triangles(buffer: np.ndarray, triangles: SetupTriangles, candidates: np.ndarray,
                       size: tuple[int, int], setup: DepthSetup = STANDARD) -> np.ndarray:
    """The triangles of ``candidates`` (S,) int64 that lose every depth test against ``buffer``
    (its keys after some other triangles were folded in) and against anything nearer: (K,) int64,
    a subset of candidates: :func:`occluded` at the box's 2 x 2 cells, then
    :func:`occluded_in_cells` for the rest (:func:`occlusion_pyramid`, :func:`nearest_orders`).
    Triangles with empty pixel boxes (they have no fragment) are never in it."""
    return occlusion_test(buffer, triangles, candidates, size, setup)[0]


def occlusion_test(buffer: np.ndarray, triangles: SetupTriangles, candidates: np.ndarray,
                   size: tuple[int, int], setup: DepthSetup = STANDARD,
                   bounds: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(hidden, boxed, orders): :func:`occluded_triangles` (K,) int64, and the candidates with
    non-empty pixel boxes, boxed (S,) int64, with their :func:`nearest_orders` (S,) int64 (-1: none
    known), the bounds the early test of their fragments compares with (:func:`early_depth_test`).
    bounds: None, or the (4, T) :func:`~softraster.rasterize.pixel_bounds` of all the triangles."""
    if bounds is None:
        bounds = pixel_bounds(take_triangles(triangles.fixed, candidates), size)
    else:
        bounds = np.take(bounds, candidates, axis=1)
    nonempty = np.flatnonzero((bounds[0] <= bounds[2]) & (bounds[1] <= bounds[3]))
    if nonempty.size < candidates.size:  # boxes without a pixel centre (slivers, off-screen) left out
        candidates, bounds = np.take(candidates, nonempty), np.take(bounds, nonempty, axis=1)
    if candidates.size == 0:
        return candidates, candidates, np.empty(0, np.int64)
    pyramid = occlusion_pyramid(buffer, size)
    near, margin, known = nearest_depths(triangles, candidates, bounds, setup)
    orders = bound_orders(near, margin, known, setup)
    hidden = occluded(pyramid, bounds, orders)
    large = (bounds[2] - bounds[0] >= FINE_SIDE) | (bounds[3] - bounds[1] >= FINE_SIDE)
    rest = np.flatnonzero(~hidden & large)  # small boxes: the 2 x 2 cells are as fine as it gets
    if FINE_CELLS and rest.size:
        hidden[rest] = occluded_in_cells(pyramid, triangles, candidates[rest], bounds[:, rest],
                                         (near[rest], margin[rest], known[rest]), setup)
    return candidates[hidden], candidates, orders


def bound_keys(count: int, boxed: np.ndarray, orders: np.ndarray) -> np.ndarray:
    """(count,) int64: for each of ``count`` triangles, the smallest key (``order << 32``) any of its
    fragments can have: triangles ``boxed`` get their ``orders`` (:func:`occlusion_test`), the
    others, and those with none known (-1), the smallest int64 (no fragment is ever dropped)."""
    keys = np.full(count, np.iinfo(np.int64).min, np.int64)
    known = orders >= 0
    keys[boxed[known]] = orders[known] << 32
    return keys


def early_depth_test(chunks, buffer: np.ndarray, least_keys: np.ndarray, seen: list):
    """The fragment chunks, less the fragments that lose against what ``buffer`` holds already
    (GL's early depth test, exact): a fragment of triangle t has a key of at least
    ``least_keys[t]`` (:func:`bound_keys`), so where the held key is below that, the held order is
    below the fragment's and it fails the test, whatever the draw order; the buffer only gets nearer,
    so dropping it leaves every pixel's minimum as it was. ``seen[0]`` counts every fragment of
    the chunks (those dropped too: they reached the depth test). Yields FragmentChunks, the empty
    ones left out. The buffer is read here, in the thread that folds the chunks in, so it holds what
    was folded before (with worker threads some folds may not have happened yet: fewer are dropped,
    the result is the same)."""
    for chunk in chunks:
        seen[0] += chunk.pixel.size
        if chunk.pixel.size == 0:
            continue
        passing = np.take(buffer, chunk.pixel) >= np.take(least_keys, chunk.triangle)
        if passing.all():
            yield chunk
            continue
        kept = np.flatnonzero(passing)
        if kept.size:
            yield FragmentChunk(np.take(chunk.pixel, kept), np.take(chunk.column, kept), np.take(chunk.row, kept),
                                np.take(chunk.triangle, kept))


def occlusion_depth_test(triangles: SetupTriangles, size: tuple[int, int], setup: DepthSetup = STANDARD) -> Visible:
    """:func:`softraster.depth_buffer.depth_test` of ``rasterize(triangles, size)``, the same
    Visible (bit for bit), in two passes with the occluded triangles of the second skipped (the
    module docstring): :func:`occlusion_key_buffer`, decoded."""
    return occlusion_key_buffer(triangles, size, setup).visible()


def occlusion_key_buffer(triangles: SetupTriangles, size: tuple[int, int], setup: DepthSetup = STANDARD) -> KeyBuffer:
    """The depth test of ``rasterize(triangles, size)`` in two passes, the occluded triangles of
    the second skipped (the module docstring): the :class:`~softraster.depth_buffer.KeyBuffer`
    before decoding. fragments_tested counts the fragments that reached the depth test (those the
    early test of pass 2 drops included: the same count as without it), triangles_occluded the
    triangles skipped. :data:`ENABLED` False (the one switch, for A/B
    measurements): one pass, nothing skipped. Memory: depth_test's, plus the pyramid and a few
    int64 per triangle of the second pass."""
    width, height = size
    buffer = cleared_buffer(width * height, setup)
    keys_of = fragment_keys(triangles, setup)
    first = triangles.orientation > 0
    if not ENABLED or first.all() or not first.any():
        tested = fold_chunks(buffer, rasterize(triangles, size), keys_of)
        return KeyBuffer(buffer, triangles, setup, width, tested)
    bounds = pixel_bounds(triangles.fixed, size)  # (4, T), once for both passes and the test
    tested = fold_chunks(buffer, rasterize(triangles, size, only=first, bounds=bounds), keys_of)
    hidden, boxed, orders = occlusion_test(buffer, triangles, np.flatnonzero(~first), size, setup, bounds)
    second = ~first
    second[hidden] = False
    seen = [0]  # the second pass's fragments, those the early test drops included
    fold_chunks(buffer, early_depth_test(rasterize(triangles, size, only=second, bounds=bounds), buffer,
                                         bound_keys(first.size, boxed, orders), seen), keys_of)
    return KeyBuffer(buffer, triangles, setup, width, tested + seen[0], int(hidden.size))
