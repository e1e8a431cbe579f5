"""Stage 5, interpolation: the barycentrics of a pixel centre in its winning triangle.

At the centre p = (i + 0.5, j + 0.5) of a pixel (window coordinates, float64, from the
*unsnapped* corners: the snapped ones decide coverage only)::

    b_k = area(p, v[k+1], v[k+2]) / area(v0, v1, v2)                screen_barycentrics
    lambda_k = (b_k / w_k) / sum_j (b_j / w_j)                       perspective_barycentrics
    for a piece of a clipped face: bary = sum_k lambda_k weights_k    original_barycentrics
    (no negative zeros)                                              no_negative_zeros

``bary`` is then the perspective-correct barycentric of the mesh face's three vertices:
every attribute is ``sum_k bary_k attribute_k`` (interpolate_attribute).
"""

from __future__ import annotations

import numpy as np

from ..interpolate import no_negative_zeros, original_barycentrics, perspective_barycentrics, screen_barycentrics


def barycentrics(triangle, column: int, row: int) -> dict:
    """Barycentrics at pixel (column, row from the bottom) of a set-up triangle:
    dict(screen (3,), perspective (3,), face (3,)) float64."""
    window_xy = triangle.window[None, :, :2]                                    # (1, 3, 2) float32
    screen = screen_barycentrics(window_xy, np.array([column]), np.array([row]))  # linear in window space
    perspective = perspective_barycentrics(screen, triangle.inv_w[None])         # divided by w, renormalised
    face = original_barycentrics(perspective, triangle.weights[None]) if triangle.piece else perspective
    return {"screen": screen[0], "perspective": perspective[0], "face": no_negative_zeros(np.array(face))[0]}
