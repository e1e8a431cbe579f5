"""Small builders shared by the tests: clip coordinates from window positions, coverage counts,
and :func:`refused` (a call refused with one ParameterError naming the parameter)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from softraster.errors import ParameterError

from softraster.clipping import clip_triangles
from softraster.rasterize import rasterize
from softraster.triangle_setup import setup_triangles


def window_to_clip(window_xy, size, depth=0.5, w=1.0) -> np.ndarray:
    """Clip coordinates (V, 4) float32 that land exactly on window positions (V, 2)
    (exact in float32 for power-of-two sizes and positions on the 1/256 grid)."""
    width, height = size
    window_xy = np.asarray(window_xy, dtype=np.float64)
    ndc_x = window_xy[:, 0] * 2.0 / width - 1.0
    ndc_y = window_xy[:, 1] * 2.0 / height - 1.0
    depth = np.broadcast_to(np.asarray(depth, dtype=np.float64), ndc_x.shape)
    return (np.stack([ndc_x, ndc_y, 2.0 * depth - 1.0, np.ones_like(ndc_x)], axis=1) * w).astype(np.float32)


def coverage_counts(clip, faces, size, cull="none") -> np.ndarray:
    """(H, W) int64 with row 0 at the BOTTOM (window rows): how many triangles cover each
    pixel centre, counting every fragment before the depth test."""
    width, height = size
    triangles = setup_triangles(clip_triangles(np.asarray(clip, np.float32), np.asarray(faces, np.int64)), size, cull)
    counts = np.zeros(width * height, np.int64)
    for chunk in rasterize(triangles, size):
        counts += np.bincount(chunk.pixel, minlength=width * height)
    return counts.reshape(height, width)


def covered_centres(corners, size) -> set[tuple[int, int]]:
    """Brute force: the pixels (i, j) (j from the bottom) whose centres a triangle covers under
    GL's fill rule, with Python integers. corners: three (x, y) integers in 1/256 pixel relative
    to the pixel centres (centre (i, j) at (256 i, 256 j)), either winding; zero area covers
    nothing. Only the window's centres (size (W, H)) are tried."""
    (ax, ay), (bx, by), (cx, cy) = corners = [(int(x), int(y)) for x, y in corners]
    area = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay)
    if area == 0:
        return set()
    if area < 0:
        corners = [corners[0], corners[2], corners[1]]  # counter-clockwise
    edges = [(corners[(k + 1) % 3], corners[(k + 2) % 3]) for k in range(3)]
    covered = set()
    width, height = size
    low = [max(0, -(-min(c[axis] for c in corners) // 256)) for axis in (0, 1)]  # first centre at or above
    high = [min(limit - 1, max(c[axis] for c in corners) // 256) for axis, limit in ((0, width), (1, height))]
    for j in range(low[1], high[1] + 1):
        for i in range(low[0], high[0] + 1):
            px, py = 256 * i, 256 * j
            inside = True
            for (ex, ey), (fx, fy) in edges:
                dx, dy = fx - ex, fy - ey
                value = dx * (py - ey) - dy * (px - ex)
                owns = dy < 0 or (dy == 0 and dx > 0)  # left and bottom edges own their centres
                if value < 0 or (value == 0 and not owns):
                    inside = False
                    break
            if inside:
                covered.add((i, j))
    return covered


def refused(call, *words, error=ParameterError) -> str:
    """The message of the ``error`` (default ParameterError) ``call()`` raises, which must hold
    each of ``words``; no numpy RuntimeWarning or ComplexWarning on the way (every warning is an
    error)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(error) as caught:
            call()
    message = str(caught.value)
    for word in words:
        assert word in message, message
    return message
