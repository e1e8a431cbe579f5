"""Why a render covers nothing: each face's fate, counted from the pipeline's own stages.

A render that covers no pixel is almost always a camera or mesh problem (the mesh is off-centre,
behind the camera, beyond the far plane, culled, or flat). :func:`face_fates` runs the stages
that decide visibility (vertex transform, the clipper's outcodes, the triangle setup with and
without culling, the rasterizer) on the whole mesh at once and says, per reason, how many faces
it removed;
:func:`warn_if_nothing_covered` turns that into one SoftrasterWarning. Nothing here is a
separate rule: every test is the stage's own function (``clipping.outcodes``,
``clipping.clip_triangles``, ``triangle_setup.setup_triangles``, ``rasterize.rasterize``). A face
that reaches pixel centres in a frame that covers nothing lost every fragment to the depth test
(its window depth rounds to the cleared value, as with a near plane far too close to the eye for
float32 depth, or is NaN): that is said as such, not as a framing problem.
"""

from __future__ import annotations

import math

import numpy as np

from .clipping import clip_triangles, near_far_bits, outcodes
from .errors import warn
from .rasterize import rasterize
from .triangle_setup import setup_triangles

#: Outcode bits of the clipper (clipping.CLIP_PLANES order): the four sides, then the depth planes
#: (near, far; far, near with reversed Z's clip range: clipping.near_far_bits).
SIDE_BITS = 0b001111

#: The reasons of :func:`face_fates`, in the order they are decided, with their wording.
REASONS = {
    "nonfinite": "have a NaN or infinite vertex in clip space (a NaN or infinite position, or one beyond float32's "
                 "range once transformed)",
    "behind_camera": "lie behind the camera",
    "before_near": "lie between the camera and the near plane",
    "beyond_far": "lie beyond the far plane",
    "outside_sides": "lie outside the field of view",
    "degenerate": "have zero area on screen (degenerate, seen edge-on, or smaller than the 1/256-pixel snapping grid)",
    "culled": "are culled",
    "between_pixels": "cover no pixel centre (smaller than a pixel, or between pixel centres)",
    "depth_failed": "cover pixel centres but every fragment failed the depth test (the window depth rounds to the "
                    "cleared depth, or is NaN)",
}

#: The advice on framing that ends a "nothing covered" message of a mesh in view of no pixel (for
#: the command line and the library; a window with its own camera controls leaves it out).
FRAMING_HINT = " (frame it with --fit or Scene.fitted(), or centre it with --normalize)"

#: What to try, per reason of :data:`REASONS` that is not a framing problem.
DEPTH_HINT = ("a window depth that rounds to the cleared value means the depth range is too wide for the buffer "
              "at that distance: a larger near plane, a smaller far/near ratio, or --depth-mode reversed")


def face_fates(clip: np.ndarray, faces: np.ndarray, size, cull: str = "none",
               clip_range: str = "negative_one_to_one") -> dict:
    """How many of the faces each stage removes, in the order the pipeline removes them.

    clip (V, 4) float32: the vertex stage's gl_Position; faces (F, 3) int64; size (W, H);
    cull: as for render. Returns {reason: count} over :data:`REASONS` (each face counted once,
    under the first stage that removes it; a face outside several planes counts under the
    first of near, far, sides) plus "faces" (F) and "drawn" (faces left to the rasterizer: those
    that reach a pixel centre are "depth_failed", since this is asked of a frame that covers
    nothing, the others "between_pixels"). clip_range: the depth mode's clip volume
    (``DepthSetup.clip_range``).
    Vectorised: one pass of each stage over the whole mesh.
    """
    clip = np.asarray(clip, dtype=np.float32)
    faces = np.asarray(faces, dtype=np.int64)
    finite_vertex = np.isfinite(clip).all(axis=1)
    finite = finite_vertex[faces].all(axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        codes = np.where(finite_vertex, outcodes(clip, clip_range), 0)[faces]  # (F, 3)
    all_outside = codes[:, 0] & codes[:, 1] & codes[:, 2]
    behind = finite & (clip[faces, 3] <= 0).all(axis=1)
    rest = finite & ~behind
    near_bit, far_bit = near_far_bits(clip_range)
    before_near = rest & (all_outside & near_bit != 0)
    beyond_far = rest & ~before_near & (all_outside & far_bit != 0)
    sides = rest & ~before_near & ~beyond_far & (all_outside & SIDE_BITS != 0)
    inside = rest & (all_outside == 0)
    fates = {"faces": int(faces.shape[0]), "nonfinite": int((~finite).sum()), "behind_camera": int(behind.sum()),
             "before_near": int(before_near.sum()), "beyond_far": int(beyond_far.sum()),
             "outside_sides": int(sides.sum()), "degenerate": 0, "culled": 0, "between_pixels": 0, "depth_failed": 0,
             "drawn": 0}
    candidates = np.flatnonzero(inside)
    if candidates.size:
        clipped = clip_triangles(clip, faces[candidates], clip_range)
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            unculled = np.unique(setup_triangles(clipped, size, "none", clip_range=clip_range).face)
            triangles = setup_triangles(clipped, size, cull, clip_range=clip_range)
            kept = np.unique(triangles.face)
            reached = np.zeros(triangles.face.size, bool)
            for chunk in rasterize(triangles, size):                       # stage 4, block by block
                reached[chunk.triangle] = True
        fates["degenerate"] = int(candidates.size - unculled.size)
        fates["culled"] = int(unculled.size - kept.size)
        fates["drawn"] = int(kept.size)
        fates["depth_failed"] = int(np.unique(triangles.face[reached]).size)
    return fates


def nothing_covered_message(fates: dict, mesh_name: str = "mesh") -> str:
    """One sentence from :func:`face_fates`: 'mesh 'x': nothing covered: of 968 faces, 968 lie
    outside the field of view'."""
    parts = [f"{fates[key]} {wording}" for key, wording in REASONS.items()
             if key not in ("between_pixels", "depth_failed") and fates[key]]
    between = fates["drawn"] - fates["depth_failed"]
    if between:
        parts.append(f"{between} {REASONS['between_pixels']}")
    if fates["depth_failed"]:
        parts.append(f"{fates['depth_failed']} {REASONS['depth_failed']}")
    total = fates["faces"]
    return f"mesh '{mesh_name}': nothing covered: of {total} face(s), " + ", ".join(parts or ["none reach the screen"])


def warn_if_nothing_covered(framebuffer, mesh, camera, clip, size, cull: str = "none",
                            clip_range: str = "negative_one_to_one") -> dict | None:
    """When ``framebuffer`` covers no pixel, warn (SoftrasterWarning) why, with the mesh's
    bounding box and the camera; returns the fates (None when something is covered).
    clip (V, 4) float32: the vertex stage's output for ``mesh`` (``pipeline.render_with`` passes
    it; this module sits below the pipeline)."""
    if framebuffer.covers_any():
        return None
    fates = face_fates(clip, mesh.faces, size, cull, clip_range)
    message = nothing_covered_message(fates, mesh.name)
    finite = mesh.finite_positions()
    if fates["depth_failed"]:
        message += (f"; near {_number(camera.near)}, far {_number(camera.far)} (far/near = {camera.far / camera.near:.3g}): "
                    f"{DEPTH_HINT}")
    elif finite.shape[0]:
        low, high = finite.min(axis=0), finite.max(axis=0)
        message += (f"; the mesh spans {_vector(low)} to {_vector(high)} (before the model transform), the camera "
                    f"at {_vector(camera.eye)} looks at {_vector(camera.target)}, near {_number(camera.near)}, far "
                    f"{_number(camera.far)}, fov_y {_number(camera.fov_y)}{framing_hint(fates, clip, mesh.faces, finite)}")
    warn(message)
    return fates


def framing_hint(fates: dict, clip: np.ndarray, faces: np.ndarray, positions: np.ndarray) -> str:
    """What to try when nothing is covered and the depth test is not the cause: where the clip
    planes alone remove the faces, the view depths that a near and far plane must take in (the
    camera's framing cannot help: :meth:`Scene.fitted` keeps the planes); where the coordinates
    overflow or vanish in float32, scaling the mesh (``--normalize``); else :data:`FRAMING_HINT`.
    clip (V, 4) float32 the vertex stage's output, faces (F, 3), positions (V', 3) the finite ones."""
    removed = fates["faces"] - fates["nonfinite"] - fates["behind_camera"]
    planes = fates["before_near"] + fates["beyond_far"]
    if planes and planes == removed:  # the near and far planes alone remove the faces
        w = clip[np.unique(faces), 3].astype(np.float64)
        w = w[np.isfinite(w)]
        if w.size and w.min() <= 0:  # it reaches the eye or goes behind it
            return (" (the mesh reaches the eye's plane or goes behind it: no near plane takes it all in; move the "
                    "camera back or the mesh away)")
        if w.size and not np.all(w == 1.0):  # perspective: w is the view depth
            near, far = _rounded(float(w.min()), math.floor), _rounded(float(w.max()), math.ceil)
            return (f" (the mesh lies at view depths {near:g} to {far:g} from the eye: a near plane below {near:g} "
                    f"and a far plane beyond {far:g} take it in; framing it keeps the planes)")
        return " (lower the near plane or raise the far plane to take it in; framing it keeps the planes)"
    extent = float(np.abs(positions).max()) if positions.size else 0.0
    if fates["nonfinite"] and extent > 1e30:
        return (f" (its coordinates, up to {extent:.3g}, overflow float32 once transformed: scale the mesh down, "
                "e.g. with --normalize)")
    if 0.0 < extent < 1e-30:
        return (f" (its coordinates, at most {extent:.3g}, vanish in float32: scale the mesh up, e.g. with "
                "--normalize)")
    return FRAMING_HINT


def _rounded(value: float, direction) -> float:
    """``value`` rounded to 3 significant digits by ``direction`` (math.floor: down, math.ceil: up),
    so that a bound said in few digits still holds (a near plane "below 1.74" of a mesh from 1.7438)."""
    if value == 0 or not math.isfinite(value):
        return value
    scale = 10.0 ** (math.floor(math.log10(abs(value))) - 2)
    return direction(value / scale) * scale


def _number(value: float) -> str:
    """``value`` in 6 digits (``:g``) when they give it back, else all its digits: a fov_y of
    179.9999 is not shown as the 180 it may not be."""
    short = f"{value:g}"
    return short if float(short) == value else repr(float(value))


def _vector(values) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in values) + ")"
