"""Stage 1, vertices: object space -> world -> eye -> clip space.

For each vertex p of the mesh (docs/conventions.md)::

    world = M (p, 1)                 the model matrix
    eye   = V world                  the camera's view matrix (look-at)
    clip  = P eye                    the projection (Handmade Math's HMM_Perspective)

softraster computes ``clip = (P V) M (p, 1)`` in float64 and rounds it once to float32, the
32-bit gl_Position the clipper consumes. The normal goes to world space with the normal
matrix ``(M^-1)^T`` and is *not* renormalised (GLSL passes it on raw too).

These products are one rule, :func:`softraster.vertex.vertex_stage`; it is called here on
all vertices at once (a matrix product of the whole vertex array), which is also how
the engine rounds them. :func:`vertex_coordinates` shows the steps for a few vertices.
"""

from __future__ import annotations

import numpy as np

from ..conventions import matrix_product, validate_size
from ..backends import vertex_output
from ..vertex import VertexOutput


def transform_vertices(mesh, camera, size, model=None, depth_mode: str = "standard") -> VertexOutput:
    """Stage 1 for a whole mesh: clip (V, 4) float32, world_position (V, 3), world_normal (V, 3).
    depth_mode: the reversed modes project with softraster.depth.perspective_reversed."""
    return vertex_output(mesh, camera, validate_size(size), model, depth_mode)   # the one vertex rule


def vertex_coordinates(mesh, camera, size, model, vertex_ids, vertices: VertexOutput) -> dict:
    """The coordinates of some vertices in each space, for reading (``softraster explain``).

    vertex_ids (K,) int; vertices: :func:`transform_vertices` of the mesh. Returns a dict of
    (K, n) float64 arrays: object (K, 3), world (K, 3), eye (K, 3), clip (K, 4) (the float32
    gl_Position, as the clipper sees it) and ndc (K, 3) = clip.xyz * (1 / clip.w) in float32: the
    reciprocal first, as llvmpipe and the engine's viewport transform divide (a true division
    differs in the last bit for about a quarter of the values).
    """
    width, height = validate_size(size)
    ids = np.asarray(vertex_ids, dtype=np.int64)
    world = vertices.world_position[ids]                                  # M (p, 1), float64
    view = camera.view_matrix()
    eye = matrix_product(np.concatenate([world, np.ones((ids.size, 1))], axis=1), view.T)  # V world
    clip = vertices.clip[ids]                                             # P V M (p, 1), float32
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip[:, :3] * (np.float32(1.0) / clip[:, 3:4])              # the perspective divide
    return {"object": mesh.positions[ids], "world": world, "eye": eye[:, :3], "clip": clip, "ndc": ndc}
