"""Stage 1, vertex processing: object space to clip space, plus the world-space varyings.

GLSL twin: ``vertex_stage`` in softraster/gl/shaders/vertex_full.glsl
(``gl_Position = (projection * view) * world``, ``world = model * position``), the same products
in the same order as here.

Reference twin: ``softraster/reference/vertex.py`` (which calls :func:`vertex_stage`: the
matrix products are the rule, computed once for all vertices).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .conventions import matrix_product
from .transforms import normal_matrix


@dataclass(frozen=True)
class VertexOutput:
    """What the vertex stage hands on, one row per mesh vertex.

    clip (V, 4) float32: gl_Position, exactly what the clipper consumes.
    world_position (V, 3) float64: M @ p, for lighting.
    world_normal (V, 3) float64: normal_matrix(M) @ n, not renormalised (GLSL passes it on raw too).
    """

    clip: np.ndarray
    world_position: np.ndarray
    world_normal: np.ndarray


def vertex_stage(
    positions: np.ndarray, normals: np.ndarray, model: np.ndarray, view: np.ndarray, projection: np.ndarray
) -> VertexOutput:
    """Transform vertices: ``clip = P @ V @ M @ (p, 1)`` in float64, rounded once to float32
    (every product :func:`softraster.conventions.matrix_product`, the same bits on every CPU).

    positions (V, 3) float64, normals (V, 3) float64, model/view/projection (4, 4) float64.
    """
    homogeneous = np.concatenate([positions, np.ones((positions.shape[0], 1))], axis=1)  # (V, 4)
    # Huge or infinite vertices become inf / NaN here, and the clipper drops their triangles with
    # softraster's own warning (errors.warn_dropped_nonfinite): no numpy RuntimeWarning.
    with np.errstate(invalid="ignore", over="ignore"):
        world = matrix_product(homogeneous, model.T)  # row-vector form of M @ p
        clip = matrix_product(world, matrix_product(projection, view).T)
        world_normal = matrix_product(normals, normal_matrix(model).T)
        clip32 = clip.astype(np.float32)
    return VertexOutput(clip=clip32, world_position=world[:, :3], world_normal=world_normal)
