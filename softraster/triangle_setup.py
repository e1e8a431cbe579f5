"""Stage 3, triangle setup: perspective divide, viewport, sub-pixel snapping, area, culling.

As llvmpipe's lp_setup_tri.c: window x, y (float32) have the pixel-centre offset 0.5
subtracted and are rounded to nearest-even on a grid of 1/256 pixel (:data:`SUBPIXEL_BITS`
= 8), so that pixel (i, j) has its centre at the integer point ``(i << 8, j << 8)``.
The signed area is computed in integers; zero-area triangles are always dropped; faces
are culled on the sign of that area (positive = counter-clockwise in y-up window space =
front). Clockwise triangles that survive are turned counter-clockwise by swapping
corners 1 and 2, so that the rasterizer sees one orientation only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clipping import ClippedTriangles
from .conventions import SUBPIXEL_BITS, viewport_transform
from .errors import ParameterError

CULL_MODES = ("none", "back", "front")

#: Window x, y (pixels) of a pixel centre, subtracted before snapping (GL's half-pixel centres).
PIXEL_CENTER_OFFSET = np.float32(0.5)


@dataclass(frozen=True)
class SetupTriangles:
    """Triangles ready for the rasterizer, all counter-clockwise with non-zero area.

    fixed (T, 3, 2) int64: snapped window x, y in 1/256 pixel, relative to pixel centres:
        pixel (i, j)'s centre is the point (i * 256, j * 256).
    depth (T, 3) float32: window z of the corners (GL's gl_FragCoord.z at the corners).
    inv_w (T, 3) float64: 1 / w_clip of the corners, for perspective-correct interpolation.
    weights (T, 3, 3) float64: corner weights with respect to the original face (ClippedTriangles).
    face (T,) int64: original face index (draw order).
    area (T,) int64: twice the signed area in fixed units (> 0).
    front_facing (T,) bool: whether the triangle was counter-clockwise before reordering.
    """

    fixed: np.ndarray
    depth: np.ndarray
    inv_w: np.ndarray
    weights: np.ndarray
    face: np.ndarray
    area: np.ndarray
    front_facing: np.ndarray


def snap(window_xy: np.ndarray) -> np.ndarray:
    """Window x, y (..., 2) float32 to fixed point (..., 2) int64: rint((x - 0.5) * 256)."""
    shifted = (window_xy.astype(np.float32) - PIXEL_CENTER_OFFSET) * np.float32(1 << SUBPIXEL_BITS)
    return np.rint(shifted).astype(np.int64)


def signed_area(fixed: np.ndarray) -> np.ndarray:
    """Twice the signed area of triangles (T, 3, 2) int64 -> (T,) int64, > 0 when counter-clockwise (y up)."""
    ax, ay = fixed[:, 0, 0], fixed[:, 0, 1]
    return (fixed[:, 1, 0] - ax) * (fixed[:, 2, 1] - ay) - (fixed[:, 2, 0] - ax) * (fixed[:, 1, 1] - ay)


def setup_triangles(clipped: ClippedTriangles, size: tuple[int, int], cull: str = "none") -> SetupTriangles:
    """Divide, map to the viewport, snap, cull and orient the clipped triangles.

    clipped: the clipper's output (T0 triangles); size: (W, H); cull: "none", "back" or "front".
    Returns :class:`SetupTriangles` with T <= T0 triangles, in draw order.
    """
    if cull not in CULL_MODES:
        raise ParameterError("cull", f"one of {', '.join(CULL_MODES)}", cull)
    window = viewport_transform(clipped.clip, size)  # (T, 3, 3) float32
    fixed = snap(window[..., :2])
    area = signed_area(fixed)
    keep = area != 0
    if cull == "back":
        keep &= area > 0
    elif cull == "front":
        keep &= area < 0
    fixed, area = fixed[keep], area[keep]
    depth = window[keep][..., 2]
    inv_w = 1.0 / clipped.clip[keep][..., 3].astype(np.float64)
    weights = clipped.weights[keep]
    front = area > 0
    order = np.where(front[:, None], [0, 1, 2], [0, 2, 1])  # clockwise -> counter-clockwise
    rows = np.arange(order.shape[0])[:, None]
    return SetupTriangles(
        fixed=fixed[rows, order],
        depth=depth[rows, order],
        inv_w=inv_w[rows, order],
        weights=weights[rows, order],
        face=clipped.face[keep],
        area=np.abs(area),
        front_facing=front,
    )
