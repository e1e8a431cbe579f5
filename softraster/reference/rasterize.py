"""Stage 4, rasterization: which pixel centres a triangle covers.

In fixed point (1/256 pixel, pixel (i, j)'s centre at p = (256 i, 256 j), y up), for a
triangle (v0, v1, v2) turned counter-clockwise (a clockwise one has its edges negated)::

    for each pixel (i, j) of the triangle's box:                    pixel_bounds
        for each edge k, from a = v[k+1] to b = v[k+2]:
            (dx, dy) = (b - a) * orientation
            E_k = dx (p.y - a.y) - dy (p.x - a.x)                    edge_function, exact integers
            inclusive_k = 1 for a left edge (dy < 0) or a bottom edge (dy = 0, dx > 0)   inclusive_edges
        covered when E_k + inclusive_k > 0 for k = 0, 1, 2           covers

E_k > 0 inside, E_k = 0 on the edge: the fill rule (inclusive edges) gives a centre exactly on
an edge shared by two triangles to exactly one of them.
"""

from __future__ import annotations

import numpy as np

from ..rasterize import covers, edge_function, inclusive_edges, pixel_bounds
from ..conventions import SUBPIXEL_BITS


def edges(triangle) -> list[tuple[int, int, int, int, int]]:
    """The three edges of a set-up triangle, counter-clockwise: (ax, ay, dx, dy, inclusive) each."""
    fixed, turn = triangle.fixed, triangle.orientation
    result = []
    for k in range(3):                                              # edge k: v[k+1] -> v[k+2]
        ax, ay = int(fixed[(k + 1) % 3, 0]), int(fixed[(k + 1) % 3, 1])
        dx = (int(fixed[(k + 2) % 3, 0]) - ax) * turn               # clockwise: the edge run backwards
        dy = (int(fixed[(k + 2) % 3, 1]) - ay) * turn
        result.append((ax, ay, dx, dy, int(inclusive_edges(np.int64(dx), np.int64(dy)))))
    return result


def edge_values(triangle, column: int, row: int) -> list[tuple[int, int]]:
    """(E_k, inclusive_k) of the three edges at pixel (column, row)'s centre (row from the bottom)."""
    px, py = column << SUBPIXEL_BITS, row << SUBPIXEL_BITS          # the centre in fixed point
    return [(edge_function(ax, ay, dx, dy, px, py), inclusive) for ax, ay, dx, dy, inclusive in edges(triangle)]


def box(triangle, size) -> tuple[int, int, int, int]:
    """The pixel box (x_min, y_min, x_max, y_max) of centres the triangle can cover, inclusive,
    clamped to the framebuffer (empty when min > max)."""
    return tuple(int(v) for v in pixel_bounds(triangle.fixed[None], size)[:, 0])


def covered_pixels(triangle, size) -> list[tuple[int, int]]:
    """The pixels (column, row from the bottom) whose centres the triangle covers."""
    x_min, y_min, x_max, y_max = box(triangle, size)
    triangle_edges = edges(triangle)
    covered = []
    for row in range(y_min, y_max + 1):                             # every pixel of the box
        py = row << SUBPIXEL_BITS
        for column in range(x_min, x_max + 1):
            px = column << SUBPIXEL_BITS
            if all(covers(edge_function(ax, ay, dx, dy, px, py), inclusive)   # inside all three edges
                   for ax, ay, dx, dy, inclusive in triangle_edges):
                covered.append((column, row))
    return covered
