"""Stage 5 (depth) and stage 6, the depth test: GL_LESS against a float32 buffer cleared to 1.0
(or a unorm24 / unorm16 buffer; GL_GREATER against a buffer cleared to 0 for reversed Z).

For each covered pixel centre (i, j) of a triangle, in draw order::

    z = fma(dzdy, j, fma(dzdx, i, a0)), clamped to [0, 1]      fragment_depth (the depth plane;
                                                               unclamped, gl_FragCoord.z, the shaders'
                                                               depth: fragcoord)
    s = what the buffer stores for z                           stored_value: float32 z itself,
                                                               or the code rint(float32(z (2^b - 1)))
    if s < the stored value (> for reversed Z):                wins_depth_test
        store s and the triangle
    (equal stored values: the triangle drawn first keeps the pixel; the clear value fails
     against itself; NaN, from a degenerate sliver's plane, always fails; -0.0 is stored as +0.0)
"""

from __future__ import annotations

import numpy as np

from ..depth_buffer import STANDARD, stored_depth, stored_value, wins_depth_test
from ..interpolate import fragcoord_depth, fragment_depth


def depths(triangle, pixels: list) -> np.ndarray:
    """Window depth (float32) at the pixels (column, row from the bottom) of one triangle."""
    column = np.array([c for c, _ in pixels], dtype=np.int64)
    row = np.array([r for _, r in pixels], dtype=np.int64)
    plane = np.broadcast_to(triangle.plane, (len(pixels), 3))
    return fragment_depth(plane, column, row)                       # the depth plane, fused multiply-adds


def fragcoord(triangle, column: int, row: int) -> np.float32:
    """gl_FragCoord.z of one fragment (float32): the depth plane at the centre, not clamped (what
    the depth programs show; the test and the buffer take it clamped, :func:`depths`)."""
    return fragcoord_depth(triangle.plane[None], np.array([column]), np.array([row]))[0]


class DepthBuffer:
    """The depth buffer and the id of the triangle stored at each pixel, window pixel
    index j * W + i (j from the bottom). A cleared pixel holds the clear value (1.0; 0.0 for
    reversed Z; as a code for unorm buffers) and triangle -1. ``depth`` keeps the winning
    fragment's depth (clamped, as tested), ``stored`` what the buffer holds."""

    def __init__(self, pixel_count: int, setup=None):
        setup = STANDARD if setup is None else setup                # a DepthSetup: format and test
        self.setup = setup
        clear = np.full(pixel_count, setup.clear_depth, dtype=np.float32)
        self.depth = clear
        self.stored = stored_value(clear, setup) if setup.bits is not None else clear.copy()
        self.triangle = np.full(pixel_count, -1, dtype=np.int64)

    def test(self, pixel: int, depth, triangle: int) -> bool:
        """The depth test for one fragment; True (and stored) when it passes."""
        if not wins_depth_test(depth, triangle, self.stored[pixel], self.triangle[pixel], self.setup)[0]:
            return False                                            # fails: the pixel keeps what it has
        self.depth[pixel] = stored_depth(depth)                     # passes: depth and id are written
        self.stored[pixel] = stored_value(np.atleast_1d(depth), self.setup)[0]
        self.triangle[pixel] = triangle
        return True
