"""Stage 3, triangle setup: perspective divide, viewport, sub-pixel snapping, area, culling.

As llvmpipe's lp_setup_tri.c: window x, y (float32) have the pixel-centre offset 0.5
subtracted and are rounded to nearest-even on a grid of 1/256 pixel (:data:`SUBPIXEL_BITS`
= 8), so that pixel (i, j) has its centre at the integer point ``(i << 8, j << 8)``.
The signed area is computed in integers; zero-area triangles are always dropped; faces
are culled on the sign of that area (positive = counter-clockwise in y-up window space =
front). Clockwise triangles that survive are turned counter-clockwise by swapping
corners 1 and 2, so that the rasterizer sees one orientation only.

Depth is not interpolated from the snapped positions but, as in llvmpipe (lp_state_setup.c),
from a float32 plane equation through the *unsnapped* window positions, set up in
llvmpipe's corner order (corners 0 and 1 swapped for counter-clockwise triangles) and
evaluated at pixel centres with fused multiply-adds: :func:`depth_plane`.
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
    window (T, 3, 3) float32: unsnapped window x, y, z of the corners (y up, pixel centres at +0.5).
    depth_plane (T, 3) float32: (a0, dzdx, dzdy), depth at pixel (i, j) = a0 + dzdx i + dzdy j.
    inv_w (T, 3) float64: 1 / w_clip of the corners, for perspective-correct interpolation.
    weights (T, 3, 3) float64: corner weights with respect to the original face (ClippedTriangles).
    face (T,) int64: original face index (draw order).
    area (T,) int64: twice the signed area in fixed units (> 0).
    front_facing (T,) bool: whether the triangle was counter-clockwise before reordering.
    """

    fixed: np.ndarray
    window: np.ndarray
    depth_plane: np.ndarray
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


def depth_plane(window: np.ndarray) -> np.ndarray:
    """llvmpipe's depth plane, float32 op by op: window (T, 3, 3) float32 in llvmpipe's corner
    order -> (T, 3) float32 (a0, dzdx, dzdy), relative to pixel centres."""
    x, y, z = (window[..., k] for k in range(3))
    half = np.float32(0.5)
    dx01, dy01 = x[:, 0] - x[:, 1], y[:, 0] - y[:, 1]
    dx20, dy20 = x[:, 2] - x[:, 0], y[:, 2] - y[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        one_over_area = np.float32(1.0) / (dx01 * dy20 - dy01 * dx20)
    dz01, dz20 = z[:, 0] - z[:, 1], z[:, 2] - z[:, 0]
    dzdx = dz01 * (dy20 * one_over_area) - dz20 * (dy01 * one_over_area)
    dzdy = dz20 * (dx01 * one_over_area) - dz01 * (dx20 * one_over_area)
    a0 = z[:, 0] - (dzdx * (x[:, 0] - half) + dzdy * (y[:, 0] - half))
    return np.stack([a0, dzdx, dzdy], axis=1).astype(np.float32)


def setup_triangles(clipped: ClippedTriangles, size: tuple[int, int], cull: str = "none") -> SetupTriangles:
    """Divide, map to the viewport, snap, cull and orient the clipped triangles.

    clipped: the clipper's output (T0 triangles); size: (W, H); cull: "none", "back" or "front".
    Returns :class:`SetupTriangles` with T <= T0 triangles, in draw order.
    """
    if cull not in CULL_MODES:
        raise ParameterError("cull", f"one of {', '.join(CULL_MODES)}", cull)
    window = viewport_transform(clipped.clip, size, fused=~clipped.created)  # (T, 3, 3) float32
    fixed = snap(window[..., :2])
    area = signed_area(fixed)
    keep = area != 0
    if cull == "back":
        keep &= area > 0
    elif cull == "front":
        keep &= area < 0
    fixed, area, window = fixed[keep], area[keep], window[keep]
    inv_w = 1.0 / clipped.clip[keep][..., 3].astype(np.float64)
    weights = clipped.weights[keep]
    front = area > 0
    back = np.flatnonzero(~front)

    def corners_swapped(array, first, second):
        """A copy of (T, 3, ...) with corners ``first`` and ``second`` exchanged where ``rows``."""
        result = array.copy()
        result[rows, first], result[rows, second] = array[rows, second], array[rows, first]
        return result

    rows = np.flatnonzero(front)
    llvmpipe_window = corners_swapped(window, 0, 1)  # llvmpipe sets up CCW triangles as (v1, v0, v2)
    rows = back  # clockwise -> counter-clockwise: (v0, v2, v1)
    return SetupTriangles(
        fixed=corners_swapped(fixed, 1, 2),
        window=corners_swapped(window, 1, 2),
        depth_plane=depth_plane(llvmpipe_window),
        inv_w=corners_swapped(inv_w, 1, 2),
        weights=corners_swapped(weights, 1, 2),
        face=clipped.face[keep],
        area=np.abs(area),
        front_facing=front,
    )
