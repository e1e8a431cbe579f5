"""Why a render covers nothing: each face's fate, counted from the pipeline's own stages.

A render that covers no pixel is almost always a camera or mesh problem (the mesh is off-centre,
behind the camera, beyond the far plane, culled, or flat). :func:`face_fates` runs the stages
that decide visibility (vertex transform, the clipper's outcodes, the triangle setup with and
without culling) on the whole mesh at once and says, per reason, how many faces it removed;
:func:`warn_if_nothing_covered` turns that into one SoftrasterWarning. Nothing here is a
separate rule: every test is the stage's own function (``clipping.outcodes``,
``clipping.clip_triangles``, ``triangle_setup.setup_triangles``).
"""

from __future__ import annotations

import numpy as np

from .clipping import clip_triangles, outcodes
from .errors import warn
from .triangle_setup import setup_triangles

#: Outcode bits of the clipper (clipping.CLIP_PLANES order): the four sides, near, far.
SIDE_BITS, NEAR_BIT, FAR_BIT = 0b001111, 0b010000, 0b100000

#: The reasons of :func:`face_fates`, in the order they are decided, with their wording.
REASONS = {
    "nonfinite": "have a NaN or infinite vertex",
    "behind_camera": "lie behind the camera",
    "before_near": "lie between the camera and the near plane",
    "beyond_far": "lie beyond the far plane",
    "outside_sides": "lie outside the field of view",
    "degenerate": "have zero area on screen (degenerate, seen edge-on, or smaller than the 1/256-pixel snapping grid)",
    "culled": "are culled",
    "between_pixels": "cover no pixel centre (smaller than a pixel, or between pixel centres)",
}


def face_fates(clip: np.ndarray, faces: np.ndarray, size, cull: str = "none") -> dict:
    """How many of the faces each stage removes, in the order the pipeline removes them.

    clip (V, 4) float32: the vertex stage's gl_Position; faces (F, 3) int64; size (W, H);
    cull: as for render. Returns {reason: count} over :data:`REASONS` (each face counted once,
    under the first stage that removes it; a face outside several planes counts under the
    first of near, far, sides) plus "faces" (F) and "drawn" (faces left to the rasterizer).
    Vectorised: one pass of each stage over the whole mesh.
    """
    clip = np.asarray(clip, dtype=np.float32)
    faces = np.asarray(faces, dtype=np.int64)
    finite_vertex = np.isfinite(clip).all(axis=1)
    finite = finite_vertex[faces].all(axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        codes = np.where(finite_vertex, outcodes(clip), 0)[faces]  # (F, 3)
    all_outside = codes[:, 0] & codes[:, 1] & codes[:, 2]
    behind = finite & (clip[faces, 3] <= 0).all(axis=1)
    rest = finite & ~behind
    before_near = rest & (all_outside & NEAR_BIT != 0)
    beyond_far = rest & ~before_near & (all_outside & FAR_BIT != 0)
    sides = rest & ~before_near & ~beyond_far & (all_outside & SIDE_BITS != 0)
    inside = rest & (all_outside == 0)
    fates = {"faces": int(faces.shape[0]), "nonfinite": int((~finite).sum()), "behind_camera": int(behind.sum()),
             "before_near": int(before_near.sum()), "beyond_far": int(beyond_far.sum()),
             "outside_sides": int(sides.sum()), "degenerate": 0, "culled": 0, "between_pixels": 0, "drawn": 0}
    candidates = np.flatnonzero(inside)
    if candidates.size:
        clipped = clip_triangles(clip, faces[candidates])
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            unculled = np.unique(setup_triangles(clipped, size, "none").face)
            kept = unculled if cull == "none" else np.unique(setup_triangles(clipped, size, cull).face)
        fates["degenerate"] = int(candidates.size - unculled.size)
        fates["culled"] = int(unculled.size - kept.size)
        fates["drawn"] = int(kept.size)
    return fates


def nothing_covered_message(fates: dict, mesh_name: str = "mesh") -> str:
    """One sentence from :func:`face_fates`: 'mesh 'x': nothing covered: of 968 faces, 968 lie
    outside the field of view'."""
    parts = [f"{fates[key]} {wording}" for key, wording in REASONS.items() if key != "between_pixels" and fates[key]]
    if fates["drawn"]:
        parts.append(f"{fates['drawn']} {REASONS['between_pixels']}")
    total = fates["faces"]
    return f"mesh '{mesh_name}': nothing covered: of {total} face(s), " + ", ".join(parts or ["none reach the screen"])


def warn_if_nothing_covered(framebuffer, mesh, camera, clip, size, cull: str = "none") -> dict | None:
    """When ``framebuffer`` covers no pixel, warn (SoftrasterWarning) why, with the mesh's
    bounding box and the camera; returns the fates (None when something is covered).
    clip (V, 4) float32: the vertex stage's output for ``mesh`` (``pipeline.render_with`` passes
    it; this module sits below the pipeline)."""
    if framebuffer.coverage.any():
        return None
    fates = face_fates(clip, mesh.faces, size, cull)
    message = nothing_covered_message(fates, mesh.name)
    finite = mesh.finite_positions()
    if finite.shape[0]:
        low, high = finite.min(axis=0), finite.max(axis=0)
        message += (f"; the mesh spans {_vector(low)} to {_vector(high)} (before the model transform), the camera "
                    f"at {_vector(camera.eye)} looks at {_vector(camera.target)}, near {camera.near:g}, far "
                    f"{camera.far:g}, fov_y {camera.fov_y:g} (frame it with --fit or Scene.fitted(), or centre "
                    f"it with --normalize)")
    warn(message)
    return fates


def _vector(values) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in values) + ")"
