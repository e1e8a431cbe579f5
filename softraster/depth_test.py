"""Stage 6, the depth test: GL_LESS against a float32 depth buffer cleared to 1.0.

Reference twin: ``softraster/reference/depth_test.py``.

GL processes primitives in order, and a fragment passes when ``depth < stored``. The
survivor at a pixel is therefore the fragment of least depth, and among fragments of equal
depth the one drawn first (the lowest index in draw order, i.e. the lowest face index).
softraster reaches the same result order-independently: each fragment gets the 64-bit key
``(float32 bits of depth) << 32 | (triangle + 1)`` (non-negative float32 bit patterns sort as
the numbers), and each pixel keeps the minimum key. The cleared buffer holds the key of
depth 1.0 and triangle "0" (none), so a fragment at depth exactly 1.0 fails, as GL_LESS
against 1.0 does; a NaN depth gets the largest key and fails too.

The rule is one function, :func:`depth_keys` (with :func:`stored_depth` for the -0.0 case);
:func:`wins_depth_test` states it for one fragment against the stored one, as the readable
reference twin ``softraster/reference/depth_test.py`` applies it, fragment by fragment in
draw order.

Order of work: this stage calls the depth interpolation of stage 5
(:func:`softraster.interpolate.fragment_depth`) on each fragment before testing it; the
attribute interpolation of stage 5 then runs on the survivors only (:mod:`softraster.fragments`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from .conventions import DEPTH_CLEAR
from .interpolate import fragment_depth
from .rasterize import FragmentChunk
from .triangle_setup import SetupTriangles, take_triangles

_CLEAR_KEY = np.int64(np.float32(DEPTH_CLEAR).view(np.int32)) << 32


@dataclass(frozen=True)
class Visible:
    """The fragments that survived the depth test, one per covered pixel.

    pixel (N,) int64: window index j * W + i (j from the bottom row), ascending.
    triangle (N,) int64: index into SetupTriangles.
    depth (N,) float32: the stored window depth.
    fragments_tested: how many fragments were tested in all (for benchmarks).
    """

    pixel: np.ndarray
    triangle: np.ndarray
    depth: np.ndarray
    fragments_tested: int


#: Key of a fragment that fails every test: a NaN depth (GL_LESS with NaN is false).
_FAILING_KEY = np.iinfo(np.int64).max


def stored_depth(depth: np.ndarray) -> np.ndarray:
    """The value a depth buffer compares and keeps: float32, with -0.0 turned into +0.0
    (-0.0 + 0.0 = +0.0). (N,) -> (N,) float32."""
    return np.asarray(depth, dtype=np.float32) + np.float32(0.0)


def depth_keys(depth: np.ndarray, triangle: np.ndarray) -> np.ndarray:
    """(N,) float32 depth in [0, 1] (or NaN) and (N,) int64 triangle -> (N,) int64 keys,
    ordered as GL_LESS in draw order. -0.0 counts as +0.0; NaN fails against everything."""
    depth = stored_depth(depth)
    keys = (depth.view(np.int32).astype(np.int64) << 32) | (triangle + 1)
    nan = np.isnan(depth)
    if nan.any():
        keys[nan] = _FAILING_KEY
    return keys


def wins_depth_test(depth, triangle, held_depth, held_triangle):
    """GL_LESS in draw order, for fragments (depth, triangle) against what the buffer holds
    (held_depth, held_triangle; held_triangle = -1 and held_depth = 1.0 for the cleared buffer):
    True where the fragment replaces it, i.e. its key (:func:`depth_keys`) is smaller: a strictly
    smaller depth wins; at equal depth the triangle drawn first keeps the pixel (a later one
    fails GL_LESS); depth 1.0 fails against the clear value; NaN never wins.
    All (N,) arrays (or scalars) -> (N,) bool."""
    depth, held_depth = np.atleast_1d(depth), np.atleast_1d(held_depth)
    return depth_keys(depth, np.atleast_1d(triangle)) < depth_keys(held_depth, np.atleast_1d(held_triangle))


def depth_test(chunks: Iterable[FragmentChunk], triangles: SetupTriangles, pixel_count: int) -> Visible:
    """Resolve visibility over all fragment chunks of a frame.

    chunks: the rasterizer's output; triangles: what it rasterized; pixel_count: W * H.
    Memory: one int64 key per pixel plus one chunk at a time.
    """
    buffer = np.full(pixel_count, _CLEAR_KEY, dtype=np.int64)
    tested = 0
    for chunk in chunks:
        depth = fragment_depth(take_triangles(triangles.depth_plane, chunk.triangle), chunk.column, chunk.row)
        np.minimum.at(buffer, chunk.pixel, depth_keys(depth, chunk.triangle))
        tested += chunk.pixel.size
    pixel = np.flatnonzero((buffer & 0xFFFFFFFF) != 0)
    key = buffer[pixel]
    depth = (key >> 32).astype(np.int32).view(np.float32)
    return Visible(pixel=pixel, triangle=(key & 0xFFFFFFFF) - 1, depth=depth, fragments_tested=tested)
