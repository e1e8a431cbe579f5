"""Stage 5, interpolation of depth and barycentrics at covered pixel centres.

* Depth is interpolated linearly in window space (GL's gl_FragCoord.z):
  ``z = sum_k b_k z_k`` with the screen-space barycentrics ``b_k = E_k / area``.
* Every other attribute is interpolated perspective-correct (GLSL ``smooth``):
  ``lambda_k = (b_k / w_k) / sum_j (b_j / w_j)``.
* Fragments of clipped triangles get barycentrics with respect to the *original* face:
  ``bary = sum_k lambda_k weights_k`` (weights from the clipper). Because the clipper's new
  vertices are linear in clip space, this is exactly the perspective-correct barycentric of
  the original triangle.
"""

from __future__ import annotations

import numpy as np

from .conventions import DEPTH_RANGE


def screen_barycentrics(edges: np.ndarray, area: np.ndarray) -> np.ndarray:
    """edges (N, 3) int64, area (N,) int64 -> b (N, 3) float64, sum 1, linear in window space."""
    return edges.astype(np.float64) / area[:, None].astype(np.float64)


def fragment_depth(screen_bary: np.ndarray, corner_depth: np.ndarray) -> np.ndarray:
    """Window depth z = sum_k b_k z_k, clamped to the depth range as GL does.

    screen_bary (N, 3) float64, corner_depth (N, 3) float32 -> (N,) float32.
    """
    depth = np.einsum("nk,nk->n", screen_bary, corner_depth.astype(np.float64))
    return np.clip(depth, *DEPTH_RANGE).astype(np.float32)


def perspective_barycentrics(screen_bary: np.ndarray, inv_w: np.ndarray) -> np.ndarray:
    """lambda_k = (b_k / w_k) / sum_j (b_j / w_j). screen_bary (N, 3), inv_w (N, 3) -> (N, 3) float64."""
    weighted = screen_bary * inv_w
    return weighted / weighted.sum(axis=1, keepdims=True)


def original_barycentrics(perspective_bary: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Map barycentrics of a clipped piece to its original face.

    perspective_bary (N, 3) float64, weights (N, 3, 3) float64 (corner k's weights of the
    original vertices) -> (N, 3) float64.
    """
    return np.einsum("nk,nkv->nv", perspective_bary, weights)


def interpolate_attribute(bary: np.ndarray, corner_values: np.ndarray) -> np.ndarray:
    """sum_k bary_k value_k. bary (N, 3), corner_values (N, 3, C) -> (N, C) float64."""
    return np.einsum("nk,nkc->nc", bary, corner_values)
