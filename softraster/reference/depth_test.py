"""Stage 5 (depth) and stage 6, the depth test: GL_LESS against a float32 buffer cleared to 1.0.

For each covered pixel centre (i, j) of a triangle, in draw order::

    z = fma(dzdy, j, fma(dzdx, i, a0)), clamped to [0, 1]      fragment_depth (the depth plane)
    if z < the stored depth: store z and the triangle          wins_depth_test
    (equal depth: the triangle drawn first keeps the pixel; z = 1.0 fails against the clear
     value; NaN, from a degenerate sliver's plane, always fails; -0.0 is stored as +0.0)
"""

from __future__ import annotations

import numpy as np

from ..conventions import DEPTH_CLEAR
from ..depth_test import stored_depth, wins_depth_test
from ..interpolate import fragment_depth


def depths(triangle, pixels: list) -> np.ndarray:
    """Window depth (float32) at the pixels (column, row from the bottom) of one triangle."""
    column = np.array([c for c, _ in pixels], dtype=np.int64)
    row = np.array([r for _, r in pixels], dtype=np.int64)
    plane = np.broadcast_to(triangle.plane, (len(pixels), 3))
    return fragment_depth(plane, column, row)                       # the depth plane, fused multiply-adds


class DepthBuffer:
    """The depth buffer and the id of the triangle stored at each pixel, window pixel
    index j * W + i (j from the bottom). A cleared pixel holds depth 1.0 and triangle -1."""

    def __init__(self, pixel_count: int):
        self.depth = np.full(pixel_count, DEPTH_CLEAR, dtype=np.float32)
        self.triangle = np.full(pixel_count, -1, dtype=np.int64)

    def test(self, pixel: int, depth, triangle: int) -> bool:
        """GL_LESS for one fragment; True (and stored) when it passes."""
        if not wins_depth_test(depth, triangle, self.depth[pixel], self.triangle[pixel])[0]:
            return False                                            # fails: the pixel keeps what it has
        self.depth[pixel] = stored_depth(depth)                     # passes: depth and id are written
        self.triangle[pixel] = triangle
        return True
