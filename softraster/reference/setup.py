"""Stage 3, triangle setup: divide by w, map to the viewport, snap, area, cull, depth plane.

For one triangle (three clip-space corners, each inside the view volume)::

    ndc    = (x, y, z) / w                                  the perspective divide
    window = ((ndc.x + 1) W / 2, (ndc.y + 1) H / 2, (ndc.z + 1) / 2)     y up, in pixels
             (depth ndc.z itself with the zero-to-one clip range of reversed Z)
             (in float32: with a fused multiply-add for the mesh's own vertices, as llvmpipe's
              vertex shader path, and without one for the clipper's: viewport_fused)
    fixed  = rint((window.xy - 0.5) * 256)                  1/256 pixel, round half to even;
                                                            pixel (i, j)'s centre is (256 i, 256 j)
    drop a corner farther than 2^21 pixels (or not finite)  usable_corners
    area   = (b - a) x (c - a) in integers                  signed_area: > 0 counter-clockwise
    drop zero area; cull on the sign of the area            keeps_triangle
    in a batch of the draw with a clipped face, cull again on
    the float32 sign of the unsnapped area (llvmpipe's      keeps_in_draw_pipeline
    draw module)                                            (draw_pipeline_area)
    depth plane z(i, j) = a0 + dzdx i + dzdy j, in float32, from the *unsnapped* window
    corners (llvmpipe swaps corners 0 and 1 of counter-clockwise triangles first)   depth_plane
    1 / w per corner, for perspective-correct interpolation

Every step is the engine's rule function (softraster.conventions, softraster.triangle_setup),
called on one triangle.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..conventions import viewport_transform
from ..triangle_setup import (depth_plane, draw_pipeline_area, keeps_in_draw_pipeline, keeps_triangle, orientation,
                              signed_area, snap, usable_corners, viewport_fused)


@dataclass
class Triangle:
    """One triangle ready for the rasterizer (or the reason it was dropped, in ``dropped``).

    face: the mesh face; piece: made by the clipper; clip (3, 4) float32; weights (3, 3) float64
    (corner k's weights of the face's vertices); fused (3,) bool (viewport rounding); window
    (3, 3) float32; fixed (3, 2) int64; area: twice the signed area in fixed units; orientation
    +1 / -1; inv_w (3,) float64; plane (3,) float32: the depth plane (a0, dzdx, dzdy), computed when first
    read (only triangles that cover a pixel need it); index: the draw
    index among the triangles kept (set by the pipeline); dropped: None, "far corner",
    "zero area", "culled" or "culled in the draw module" (its float32 area's sign, in a batch with a
    clipped face: keeps_in_draw_pipeline).
    """

    face: int
    piece: bool
    clip: np.ndarray
    weights: np.ndarray
    fused: np.ndarray
    window: np.ndarray
    fixed: np.ndarray
    area: int
    orientation: int
    inv_w: np.ndarray
    dropped: str | None = None
    index: int = -1

    @property
    def front_facing(self) -> bool:
        return self.orientation > 0

    @functools.cached_property
    def plane(self) -> np.ndarray:
        """(a0, dzdx, dzdy) float32: the depth plane through the *unsnapped* window corners,
        set up from corners (1, 0, 2) for a counter-clockwise triangle (llvmpipe's order)."""
        return depth_plane(self.window[None], swap_first_two=np.array([self.area > 0]))[0]


def setup_triangle(face: int, corners: list, piece: bool, size, cull: str, viewport_fma: bool,
                   clip_range: str = "negative_one_to_one", in_pipeline: bool = False) -> Triangle:
    """Set up one triangle from its three clipper Corners (softraster.reference.clipping);
    clip_range: glClipControl's depth mode, for the viewport's depth; in_pipeline: its batch of
    the draw holds a clipped face, so llvmpipe's draw module culls it first
    (softraster.clipping.batch_in_pipeline)."""
    clip = np.stack([corner.position for corner in corners]).astype(np.float32)          # (3, 4)
    weights = np.stack([corner.weights for corner in corners])                            # (3, 3)
    created = np.array([corner.created for corner in corners])
    fused = viewport_fused(created, viewport_fma)                   # fma for the mesh's own vertices only
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        window = viewport_transform(clip, size, fused=fused, clip_range=clip_range)   # divide, viewport: (3, 3) float32
    usable = usable_corners(window)                                 # within 2^21 pixels and finite
    fixed = snap(np.where(usable[:, None], window[:, :2], np.float32(0)))   # (3, 2) int64, 1/256 pixel
    area = int(signed_area(fixed[None])[0])                         # twice the signed area, exact
    with np.errstate(divide="ignore"):                              # (w = 0 only in dropped triangles)
        inv_w = 1.0 / clip[:, 3].astype(np.float64)                 # 1 / w of each corner
    triangle = Triangle(face, piece, clip, weights, fused, window, fixed, area, int(orientation(np.array([area]))[0]), inv_w)
    if not usable.all():
        triangle.dropped = "far corner"                             # (or w = 0: not finite)
    elif area == 0:
        triangle.dropped = "zero area"
    elif not keeps_triangle(np.array([area]), cull)[0]:
        triangle.dropped = "culled"
    elif in_pipeline and not keeps_in_draw_pipeline(draw_pipeline_area(window[None]), cull)[0]:
        triangle.dropped = "culled in the draw module"              # the float32 area says the other face
    return triangle
