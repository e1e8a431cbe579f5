"""Stage 5, interpolation: the barycentrics of a pixel centre in its winning triangle.

At the centre p = (i + 0.5, j + 0.5) of a pixel (window coordinates, float64, from the
*unsnapped* corners: the snapped ones decide coverage only)::

    E_k(p) = area2(p, v[k+1], v[k+2]), a plane about o                    edge_planes
    b_k = E_k / sum_j E_j                 (screen space: linear in x, y)  plane_barycentrics
    lambda_k = (E_k / w_k) / sum_j (E_j / w_j)    (perspective-correct)   perspective_planes, plane_barycentrics
    for a piece of a clipped face: bary = sum_k lambda_k weights_k        original_barycentrics
    (no negative zeros)                                                  no_negative_zeros

``bary`` is then the perspective-correct barycentric of the mesh face's three vertices:
every attribute is ``sum_k bary_k attribute_k`` (interpolate_attribute).
"""

from __future__ import annotations

import numpy as np

from ..interpolate import edge_planes, no_negative_zeros, original_barycentrics, perspective_planes, plane_barycentrics


def barycentrics(triangle, column: int, row: int) -> dict:
    """Barycentrics at pixel (column, row from the bottom) of a set-up triangle:
    dict(screen (3,), perspective (3,), face (3,)) float64, and the planes they come from:
    edge (3, 3), perspective_planes (3, 3) (rows k: c_k, dx_k, dy_k) and origin (2,)."""
    edges, origin = edge_planes(triangle.window[None, :, :2])                   # E_k as planes about o
    planes = perspective_planes(edges, triangle.inv_w[None])                    # E_k / w_k
    where = np.array([column]), np.array([row])
    screen = plane_barycentrics(edges, origin, *where)                          # linear in window space
    perspective = plane_barycentrics(planes, origin, *where)                    # divided by w, renormalised
    face = original_barycentrics(perspective, triangle.weights[None]) if triangle.piece else perspective
    return {"screen": screen[0], "perspective": perspective[0], "face": no_negative_zeros(np.array(face))[0],
            "edge": edges[0], "perspective_planes": planes[0], "origin": origin[0]}
