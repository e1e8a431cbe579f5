"""An independent brute-force rasterizer for the tests, in float64, one ray per pixel centre.

It shares no code with softraster's pipeline (no clipper, no snapping, no edge functions):
a point of triangle (C0, C1, C2) in clip space is ``C = sum b_k C_k`` (clip coordinates are
linear in object space), and it lies on the ray through the pixel centre (x_n, y_n) in NDC
iff ``C.x = x_n C.w`` and ``C.y = y_n C.w``. With ``b0 + b1 + b2 = 1`` that is a 3x3 linear
system per pixel and triangle. The point is drawn when every b_k >= 0 and it lies inside the
clip volume (w > 0, -w <= z <= w); the nearest one (least z / w) wins. The b_k are the
perspective-correct barycentrics of the original triangle.
"""

from __future__ import annotations

import numpy as np


def brute_force(clip: np.ndarray, faces: np.ndarray, size, cull: str = "none"):
    """clip (V, 4) float (float64 math), faces (F, 3), size (W, H), small framebuffers only.

    Returns triangle_id (H, W) int64 (-1 empty), depth (H, W) float64, bary (H, W, 3) float64,
    margin (H, W) float64: distance in pixels (estimated from gradients) of the pixel centre to
    the nearest edge, or near/far cut, of any triangle passing close to it,
    all with row 0 at the top.
    """
    width, height = size
    clip = np.asarray(clip, dtype=np.float64)
    columns, rows = np.meshgrid(np.arange(width), np.arange(height))  # rows: window j from bottom
    x_ndc = (columns + 0.5) * 2.0 / width - 1.0
    y_ndc = (rows + 0.5) * 2.0 / height - 1.0
    best_depth = np.full((height, width), np.inf)
    best_id = np.full((height, width), -1, np.int64)
    best_bary = np.zeros((height, width, 3))
    margin = np.full((height, width), np.inf)
    for face_index, face in enumerate(faces):  # tests only: a loop over a handful of triangles
        corners = clip[face]  # (3, 4)
        # Rows of the system: sum b_k (C_k.x - x_n C_k.w) = 0, same for y, sum b_k = 1.
        ax = corners[None, None, :, 0] - x_ndc[..., None] * corners[None, None, :, 3]
        ay = corners[None, None, :, 1] - y_ndc[..., None] * corners[None, None, :, 3]
        system = np.stack([ax, ay, np.ones_like(ax)], axis=-2)  # (H, W, 3, 3)
        rhs = np.broadcast_to(np.array([0.0, 0.0, 1.0]), (height, width, 3))
        determinant = np.linalg.det(system)
        solvable = np.abs(determinant) > 1e-14
        bary = np.zeros((height, width, 3))
        bary[solvable] = np.linalg.solve(system[solvable], rhs[solvable][..., None])[..., 0]
        point = bary @ corners  # (H, W, 4)
        w = point[..., 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            z_ndc = point[..., 2] / w
        inside_volume = (w > 0) & (np.abs(point[..., 2]) <= w)
        inside = solvable & np.all(bary >= 0, axis=-1) & inside_volume
        # Orientation in window space: sign of the projected area (needs all w > 0 to be meaningful,
        # so culling tests use triangles in front of the camera).
        if cull != "none":
            ndc = corners[:, :2] / corners[:, 3:4]
            area = (ndc[1, 0] - ndc[0, 0]) * (ndc[2, 1] - ndc[0, 1]) - (ndc[2, 0] - ndc[0, 0]) * (ndc[1, 1] - ndc[0, 1])
            if (cull == "back" and area < 0) or (cull == "front" and area > 0):
                inside[:] = False
        # Pixel-space distance to the triangle's edges: |b_k| / |grad b_k| in pixels, estimated
        # by finite differences of the solution over one pixel.
        boundaries = np.concatenate([bary, (point[..., 2] + w)[..., None], (w - point[..., 2])[..., None]], axis=-1)
        edge_distance = _edge_distance_pixels(boundaries)  # to the edges and the near/far cut
        touching = solvable & inside_volume & np.all(bary >= -1e-3, axis=-1)
        margin = np.where(touching, np.minimum(margin, np.min(np.abs(edge_distance), axis=-1)), margin)
        depth = (z_ndc + 1.0) / 2.0
        better = inside & (depth < best_depth)  # strict: earlier face wins ties, as GL_LESS
        best_depth[better] = depth[better]
        best_id[better] = face_index
        best_bary[better] = bary[better]
    best_depth[best_id < 0] = 1.0
    flip = lambda a: a[::-1].copy()  # noqa: E731  (window rows -> image rows; independent of softraster)
    return flip(best_id), flip(best_depth), flip(best_bary), flip(margin)


def _edge_distance_pixels(bary: np.ndarray) -> np.ndarray:
    """|f| divided by its gradient per pixel, for boundary functions f (H, W, K): the distance
    (in pixels) to the line f = 0."""
    gx = np.gradient(bary, axis=1)
    gy = np.gradient(bary, axis=0)
    gradient = np.sqrt(gx**2 + gy**2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(gradient > 0, bary / gradient, np.inf)
