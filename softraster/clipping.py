"""Stage 2, clipping in homogeneous clip space (Sutherland-Hodgman), as Mesa's draw_pipe_clip.c.

Reference twin (the same rules, one triangle at a time, written to be read):
``softraster/reference/clipping.py``.

The clip volume is ``-w <= x, y, z <= w`` (with glClipControl's zero-to-one depth range,
reversed Z's, ``0 <= z <= w``: :func:`clip_planes`, from :func:`softraster.conventions.ndc_depth_min`). Each plane is a 4-vector ``plane`` and a vertex
``v`` is inside when ``dist = plane . v >= 0``. The planes, in Mesa's order
(draw_context.c, ``draw->plane[0..5]``)::

    0: x <= w   (-1,  0,  0, 1)     3: y >= -w  ( 0,  1,  0, 1)
    1: x >= -w  ( 1,  0,  0, 1)     4: z >= -w  ( 0,  0,  1, 1)   near
    2: y <= w   ( 0, -1,  0, 1)     5: z <= w   ( 0,  0, -1, 1)   far

A triangle is clipped only against the planes some of its vertices are outside of, one
plane at a time in this order. On an edge from an inside vertex ``v_in`` to an outside
vertex ``v_out`` the new vertex is ``v_out + t (v_in - v_out)`` with the one parameter
``t = dist_out / (dist_out - dist_in)`` for the position *and* every varying. softraster's
only varyings here are the weights of the original triangle's three vertices, ``weights``;
every attribute a shader needs is those weights applied to the original vertices, which is
the same linear interpolation GL applies to each attribute. The clipped polygon goes on as a
triangle fan. Nothing is divided by w here, so triangles crossing w = 0 come out right (the
near plane removes everything with w < 0; the one point with w = 0 left inside the volume,
the origin of clip space, is dropped by the triangle setup).

All six planes clip exactly, with no guard band, as llvmpipe does in the draw module for
OpenGL rendering into a framebuffer object (its guard band is enabled only for its linear
2D path).

Each rule is one named function, which the vectorised clipper here and its readable twin
``softraster/reference/clipping.py`` (one polygon, one edge at a time: read it first) both
call: :func:`plane_distance`, :func:`planes_to_clip`, :func:`trivially_rejected`,
:func:`keeps_corner`, :func:`crosses_plane`, :func:`intersection`, :func:`clip_vertex` and
:func:`fan_corners`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .conventions import ndc_depth_min
from .errors import ParameterError

#: The six clip planes in Mesa's order; rows are (a, b, c, d) with dist = a x + b y + c z + d w.
CLIP_PLANES = np.array(
    [
        [-1, 0, 0, 1],
        [1, 0, 0, 1],
        [0, -1, 0, 1],
        [0, 1, 0, 1],
        [0, 0, 1, 1],
        [0, 0, -1, 1],
    ],
    dtype=np.float32,
)

def plane_names(clip_range: str = "negative_one_to_one") -> tuple[str, ...]:
    """The six planes' names in Mesa's order (:data:`CLIP_PLANES`), in the camera's terms: with
    glClipControl's zero-to-one clip range (the reversed depth modes, whose projection maps the
    near plane to z = w and the far one, or infinity for reversed_infinite, to z = 0) plane 4,
    z >= 0, is the far plane and plane 5, z <= w, the near one."""
    sides = ("right (x <= w)", "left (x >= -w)", "top (y <= w)", "bottom (y >= -w)")
    if clip_range == "zero_to_one":
        return sides + ("far (z >= 0)", "near (z <= w)")
    return sides + ("near (z >= -w)", "far (z <= w)")


def near_far_bits(clip_range: str = "negative_one_to_one") -> tuple[int, int]:
    """(near, far): the outcode bits (:func:`outcodes`) of the near and the far plane of the clip
    range (:func:`plane_names`): bits 4 and 5, swapped for the zero-to-one range of reversed Z."""
    return (1 << 5, 1 << 4) if clip_range == "zero_to_one" else (1 << 4, 1 << 5)


#: Clip planes per glClipControl depth mode (:data:`softraster.conventions.CLIP_RANGES`).
_PLANES_BY_RANGE = {}


def clip_planes(clip_range: str = "negative_one_to_one") -> np.ndarray:
    """The six clip planes (6, 4) float32 for glClipControl's depth mode: :data:`CLIP_PLANES`, with
    the near plane ``z >= ndc_depth_min * w`` (:func:`softraster.conventions.ndc_depth_min`):
    (0, 0, 1, 1) for GL's default, (0, 0, 1, 0), i.e. z >= 0, for "zero_to_one"."""
    planes = _PLANES_BY_RANGE.get(clip_range)
    if planes is None:
        planes = CLIP_PLANES.copy()
        planes[4, 3] = -ndc_depth_min(clip_range)
        planes.setflags(write=False)
        planes = _PLANES_BY_RANGE[clip_range] = planes
    return planes


#: Largest polygon a triangle can become when no corner lies exactly on a plane: 3 corners plus
#: one per plane. A corner exactly on a plane (distance 0, e.g. w = 0 with x = 0) is kept *and*
#: starts or ends a crossing, as in Mesa's do_clip_tri (DIFFERENT_SIGNS(0, d) holds for d != 0),
#: so a pass can emit duplicate vertices and grow the polygon by more than one slot; the arrays
#: then grow as needed (the duplicates only add zero-area triangles to the fan).
MAX_POLYGON = 3 + len(CLIP_PLANES)


@dataclass(frozen=True)
class ClippedTriangles:
    """The triangles that leave the clipper, in draw order (face order, then fan order), as
    corners indexing a vertex table, so that the triangle setup transforms each vertex once.

    vertices (V', 4) float32: clip coordinates; the mesh's V vertices first, then the corners
        of the clipped pieces (3 rows per piece, copies of mesh vertices included).
    corners (T, 3) int64: rows of ``vertices``; every corner is inside the view volume
        (w >= 0; a corner can have w = 0 only when x = y = z = 0 too, and setup drops it).
    created (V',) bool: rows made by the clipper (the others hold a mesh vertex's own values).
    weights (T, 3, 3) float64 or None: ``weights[t, k]`` are the barycentric weights of corner k
        with respect to the *original* face's three vertices (a unit row for an unclipped
        corner); None when no face needed clipping (the identity everywhere).
    face (T,) int64: the mesh face each triangle comes from.
    piece (T,) bool or None: triangles made by clipping a face (for the others ``weights`` is the
        identity); None when weights is None.
    dropped_nonfinite: number of faces dropped because a vertex is NaN or infinite.
    pipeline (T,) bool or None: triangles of a batch that llvmpipe's draw module runs through its
        primitive pipeline, which culls them a second time (:func:`batch_in_pipeline`,
        :func:`softraster.triangle_setup.keeps_in_draw_pipeline`); None when no batch is (no
        face has a corner outside the view volume).
    """

    vertices: np.ndarray
    corners: np.ndarray
    created: np.ndarray
    weights: np.ndarray | None
    face: np.ndarray
    piece: np.ndarray | None = None
    dropped_nonfinite: int = 0
    pipeline: np.ndarray | None = None

    @property
    def any_clipped(self) -> bool:
        """Whether some face was clipped into pieces. False: ``weights`` and ``piece`` are None,
        every triangle is a whole face and its barycentric weights are the identity."""
        return self.weights is not None

    @property
    def clip(self) -> np.ndarray:
        """(T, 3, 4) float32: the clip coordinates of each triangle's corners."""
        return np.take(self.vertices, self.corners, axis=0)


def plane_distances(vertices: np.ndarray, clip_range: str = "negative_one_to_one") -> np.ndarray:
    """Signed distances to the six planes (:func:`clip_planes`), ``dot(plane, v)`` in float32
    (each is one rounded sum, e.g. ``w - x``, whatever the order of the terms: the others are zero).

    vertices (..., 4) float32 -> (..., 6) float32; >= 0 means inside that plane.
    """
    with np.errstate(over="ignore", invalid="ignore"):  # beyond float32's range: inf (the sign is what counts)
        return np.asarray(vertices, dtype=np.float32) @ clip_planes(clip_range).T


def outcodes(vertices: np.ndarray, clip_range: str = "negative_one_to_one") -> np.ndarray:
    """Bit p set where a vertex is outside plane p. vertices (..., 4) float32 -> (...,) int64."""
    outside = plane_distances(vertices, clip_range) < 0
    return outside.astype(np.int64) @ (np.int64(1) << np.arange(len(CLIP_PLANES), dtype=np.int64))


def plane_distance(vertices: np.ndarray, plane_index: int, clip_range: str = "negative_one_to_one") -> np.ndarray:
    """Signed distance to one plane, ``dot(clip_planes(clip_range)[plane_index], v)`` in float32
    (as :func:`plane_distances`, one plane). vertices (..., 4) float32 -> (...,) float32."""
    with np.errstate(over="ignore", invalid="ignore"):  # as plane_distances: inf beyond float32's range
        return vertices @ clip_planes(clip_range)[plane_index]


def planes_to_clip(codes: np.ndarray) -> np.ndarray:
    """The planes a triangle is clipped against: those some corner is outside of, the OR of
    the corners' outcodes. codes (..., 3) int64 -> (...,) int64 bit mask (bit p = plane p)."""
    return codes[..., 0] | codes[..., 1] | codes[..., 2]


def trivially_rejected(codes: np.ndarray) -> np.ndarray:
    """A triangle wholly outside one plane (every corner outside it) is dropped unclipped:
    the AND of the corners' outcodes is not 0. codes (..., 3) int64 -> (...,) bool."""
    return (codes[..., 0] & codes[..., 1] & codes[..., 2]) != 0


def keeps_corner(dist: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman keeps a polygon corner at distance ``dist`` when ``dist >= 0``
    (a corner exactly on the plane is inside). (...,) float32 -> (...,) bool."""
    return dist >= 0


def crosses_plane(dist_prev: np.ndarray, dist_cur: np.ndarray) -> np.ndarray:
    """Whether the edge prev -> cur gets a new vertex: Mesa's DIFFERENT_SIGNS(dist_cur,
    dist_prev), ``dist_cur * dist_prev <= 0 and dist_cur != dist_prev`` (so an edge with one
    end exactly on the plane and the other strictly off it crosses, and emits a vertex there).
    (...,) float32 each -> (...,) bool."""
    # past float32's range a product is +-inf, its sign the test's; inf * 0 is NaN: no crossing, as in Mesa's C
    with np.errstate(over="ignore", invalid="ignore"):
        return (dist_cur * dist_prev <= 0) & (dist_cur != dist_prev)


def intersection(dist_prev: np.ndarray, dist_cur: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where edge prev -> cur meets the plane, as Mesa 22.3 computes it (draw_pipe_clip.c).

    The new vertex is interpolated from the corner *nearer* the plane (the inside one on a
    tie): ``base + t (other - base)`` (:func:`clip_vertex`) with
    ``t = dist_cur / (dist_cur - dist_prev)`` when the base is ``cur`` and
    ``t = -dist_prev / (dist_cur - dist_prev)`` when it is ``prev``, in float32.
    dist_prev, dist_cur (...,) float32 -> base_is_cur (...,) bool, t (...,) float32 (meaningful
    where :func:`crosses_plane`; elsewhere whatever the division gives, no warning).
    """
    going_out = dist_cur < 0
    # base = cur when it is strictly nearer, or on a tie when it is the inside one
    base_is_cur = np.where(going_out, -dist_cur < dist_prev, ~(-dist_prev < dist_cur))
    denominator = (dist_cur - dist_prev).astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(base_is_cur, dist_cur / denominator, -dist_prev / denominator).astype(np.float32)
    return base_is_cur, t


def clip_vertex(base: np.ndarray, other: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The clipper's new vertex ``base + t (other - base)`` in the dtype of ``base``: float32
    for clip positions, float64 for the varyings (t widened first). The same t serves the
    position and every varying. base, other (..., C); t broadcastable to them."""
    t = np.asarray(t).astype(base.dtype)
    with np.errstate(over="ignore", invalid="ignore"):  # coordinates near float32's range: inf or NaN, dropped later
        return (base + t * (other - base)).astype(base.dtype, copy=False)


def fan_corners(k: np.ndarray) -> tuple:
    """Corner slots of fan triangle k (k = 1 .. count - 2) of a clipped polygon, as Mesa
    emits them: (v[k], v[k + 1], v[0]). k int or (T,) int64 -> three of the same."""
    return k, k + 1, k * 0


def _clip_polygons_against_plane(position, varying, count, plane_index, clip_range="negative_one_to_one"):
    """One Sutherland-Hodgman pass over many polygons at once (Mesa's do_clip_tri inner loop).

    position (N, K, 4) float32, varying (N, K, 4) float64 (3 weights and the 'created' flag),
    count (N,) int64 corners in use. Returns the same three with at least K + 1 slots (more when
    corners lie exactly on the plane, see :data:`MAX_POLYGON`).

    For the edge from ``prev`` (slot k) to ``cur`` (slot k + 1), Mesa 22.3 keeps ``prev`` when
    ``dist_prev >= 0`` and makes a new vertex when DIFFERENT_SIGNS(dist_cur, dist_prev), i.e.
    ``dist_cur * dist_prev <= 0 and dist_cur != dist_prev``. The new vertex is interpolated
    from the corner *nearer* the plane (the inside one on a tie), ``base + t (other - base)``,
    with ``t = dist_cur / (dist_cur - dist_prev)`` when the base is ``cur`` and
    ``t = -dist_prev / (dist_cur - dist_prev)`` when it is ``prev``, all in float32.
    """
    polygons, slots = count.shape[0], position.shape[1]
    slot = np.arange(slots)
    in_use = slot[None, :] < count[:, None]
    following = np.where(slot[None, :] + 1 < count[:, None], slot[None, :] + 1, 0)  # edge k -> k+1 (wraps)
    dist_prev = plane_distance(position, plane_index, clip_range)  # (N, K) float32
    dist_cur = np.take_along_axis(dist_prev, following, axis=1)
    keep = in_use & keeps_corner(dist_prev)
    crossing = in_use & crosses_plane(dist_prev, dist_cur)
    cur_position = np.take_along_axis(position, following[..., None], axis=1)
    cur_varying = np.take_along_axis(varying, following[..., None], axis=1)
    base_is_cur, t = intersection(dist_prev, dist_cur)
    t = np.where(crossing, t, np.float32(0))
    choose = base_is_cur[..., None]
    base_position = np.where(choose, cur_position, position)
    other_position = np.where(choose, position, cur_position)
    base_varying = np.where(choose, cur_varying, varying)
    other_varying = np.where(choose, varying, cur_varying)
    new_position = clip_vertex(base_position, other_position, t[..., None])
    new_varying = clip_vertex(base_varying, other_varying, t[..., None])
    new_varying[..., 3] = 1.0  # made by the clipper
    # Emit, per slot k: [prev if kept] then [the new vertex on edge k -> k+1]; compact by cumsum.
    emit = np.stack([keep, crossing], axis=2).reshape(polygons, 2 * slots)
    candidates_position = np.stack([position, new_position], axis=2).reshape(polygons, 2 * slots, 4)
    candidates_varying = np.stack([varying, new_varying], axis=2).reshape(polygons, 2 * slots, 4)
    target = np.cumsum(emit, axis=1) - 1
    rows = np.broadcast_to(np.arange(polygons)[:, None], emit.shape)
    out_slots = max(slots + 1, int(emit.sum(axis=1).max(initial=0)))  # > slots + 1 with corners on the plane
    result_position = np.zeros((polygons, out_slots, 4), np.float32)
    result_varying = np.zeros((polygons, out_slots, 4), np.float64)
    result_position[rows[emit], target[emit]] = candidates_position[emit]
    result_varying[rows[emit], target[emit]] = candidates_varying[emit]
    return result_position, result_varying, emit.sum(axis=1)


def clip_polygons(corners: np.ndarray, codes: np.ndarray, clip_range: str = "negative_one_to_one"):
    """Clip triangles (N, 3, 4) float32 whose corner outcodes (N, 3) int64 say they cross a plane
    (the planes of :func:`clip_planes` for ``clip_range``).

    Returns position (N, K, 4) float32, varying (N, K, 4) float64 with K >= MAX_POLYGON (the
    three original-vertex weights, then 1.0 for corners the clipper made) and count (N,) int64
    (a polygon with count < 3 is empty).
    """
    polygons = corners.shape[0]
    position = corners.astype(np.float32)
    varying = np.zeros((polygons, 3, 4))
    varying[:, :, :3] = np.eye(3)
    count = np.full(polygons, 3, np.int64)
    mask = planes_to_clip(codes)
    for plane_index in range(len(CLIP_PLANES)):  # six passes, each over all polygons at once
        selected = np.flatnonzero(((mask >> plane_index) & 1).astype(bool) & (count >= 3))
        if selected.size == 0:
            continue
        new_position, new_varying, new_count = _clip_polygons_against_plane(
            position[selected], varying[selected], count[selected], plane_index, clip_range
        )
        width = max(position.shape[1], new_position.shape[1])
        grown_position = np.zeros((polygons, width, 4), np.float32)
        grown_varying = np.zeros((polygons, width, 4), np.float64)
        grown_position[:, : position.shape[1]], grown_varying[:, : position.shape[1]] = position, varying
        grown_position[selected] = 0.0
        grown_varying[selected] = 0.0
        grown_position[selected, : new_position.shape[1]] = new_position
        grown_varying[selected, : new_position.shape[1]] = new_varying
        count[selected] = new_count
        position, varying = grown_position, grown_varying
    return position, varying, count


def fan(position: np.ndarray, varying: np.ndarray, count: np.ndarray):
    """Polygons to triangles (v[k], v[k + 1], v[0]) for k = 1 .. count - 2, as Mesa emits them.

    Returns clip (T, 3, 4), varying (T, 3, C) and polygon (T,) int64 (the source row),
    ordered by polygon then k.
    """
    triangles = np.clip(count - 2, 0, None)
    polygon = np.repeat(np.arange(count.shape[0]), triangles)
    first = np.cumsum(triangles) - triangles
    k = np.arange(polygon.shape[0]) - np.repeat(first, triangles) + 1
    corner_index = np.stack(fan_corners(k), axis=1)  # (T, 3)
    rows = polygon[:, None]
    return position[rows, corner_index], varying[rows, corner_index], polygon


#: Triangles in one batch of llvmpipe's draw module: glDrawArrays of three vertices a face (as
#: softraster.gl draws) is cut into segments of 4095 vertices, 1365 triangles (draw_pt_vsplit.c),
#: counted from the first face of each draw call. A segment with a vertex outside a clip plane runs
#: whole through the draw module's primitive pipeline, whose stages are the clipper, then (with
#: culling on) a cull stage of its own (draw_pipe_validate.c), so that each of its triangles is
#: culled a second time, on the float32 sign of its area (triangle_setup.keeps_in_draw_pipeline).
#: Measured on llvmpipe (Mesa 22.3): a sliver whose float and fixed-point areas disagree in sign is
#: culled when a clipped face is among triangles 0 .. 1364 of its draw, kept when it is triangle 1365.
DRAW_BATCH = 1365


def draw_batches(face_count: int, draws=None) -> np.ndarray:
    """(F,) int64: the batch of llvmpipe's draw module (:data:`DRAW_BATCH`) of each of F faces drawn
    in order by draw calls whose first faces are ``draws`` (K,) int (ascending, the first 0;
    None: one draw call), numbered 0, 1, ... across the draws: face f of a draw starting at face
    s is in that draw's batch (f - s) // DRAW_BATCH."""
    index = np.arange(face_count, dtype=np.int64)
    if draws is None:
        return index // DRAW_BATCH
    starts = np.asarray(draws, dtype=np.int64).reshape(-1)
    if starts.size == 0 or starts[0] != 0 or (np.diff(starts) < 0).any():
        raise ParameterError("draws", "the first faces of the draw calls, ascending from 0", starts.tolist())
    draw = np.searchsorted(starts, index, side="right") - 1
    key = draw * (face_count // DRAW_BATCH + 1) + (index - starts[draw]) // DRAW_BATCH  # (draw, batch in it)
    if face_count == 0:
        return key
    return np.cumsum(np.concatenate([[0], key[1:] != key[:-1]]), dtype=np.int64)


def batch_in_pipeline(outside: np.ndarray, batch: np.ndarray) -> np.ndarray:
    """(F,) bool: the faces whose batch (``batch`` (F,) int64, :func:`draw_batches`) holds a face
    with a corner outside a clip plane (``outside`` (F,) bool: its outcodes' OR is not 0; a face
    clipped, wholly outside or cut to nothing; not one dropped for a non-finite corner): the
    batches llvmpipe's draw module runs through its primitive pipeline (:data:`DRAW_BATCH`)."""
    hit = np.zeros(int(batch.max()) + 1 if batch.size else 0, bool)
    hit[batch[outside]] = True
    return hit[batch]


def faces_in_pipeline(clip: np.ndarray, faces: np.ndarray, clip_range: str = "negative_one_to_one",
                      draws=None) -> np.ndarray:
    """(F,) bool: :func:`batch_in_pipeline` of every face (F, 3) int64 of clip coordinates (V, 4)
    float32, drawn by the draw calls ``draws`` (:func:`draw_batches`): the faces whose pieces
    :func:`clip_triangles` marks ``pipeline``, for a caller that sets up faces one at a time."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    finite, codes = face_outcodes(np.ascontiguousarray(clip, dtype=np.float32), faces, clip_range)
    return batch_in_pipeline(finite & (planes_to_clip(codes) != 0), draw_batches(faces.shape[0], draws))


def face_outcodes(clip: np.ndarray, faces: np.ndarray, clip_range: str = "negative_one_to_one"):
    """(finite, codes) of faces (F, 3) int64 of clip coordinates (V, 4) float32 C-contiguous:
    finite (F,) bool, every corner finite; codes (F, 3) int64, each corner's :func:`outcodes`
    (0 for a non-finite corner)."""
    finite_vertex = _all_four(np.isfinite(clip))
    with np.errstate(invalid="ignore", over="ignore"):
        vertex_codes = np.where(finite_vertex, outcodes(clip, clip_range), 0)  # per vertex, then per corner
    finite = finite_vertex[faces[:, 0]] & finite_vertex[faces[:, 1]] & finite_vertex[faces[:, 2]]
    return finite, np.take(vertex_codes, faces)


def _all_four(flags: np.ndarray) -> np.ndarray:
    """(V, 4) bool C-contiguous -> (V,) bool, ``flags.all(axis=1)``: the four bytes of a row read
    as one uint32 (numpy's reduction over an axis of 4 is 5 times slower)."""
    return flags.view(np.uint32)[:, 0] == np.frombuffer(b"\x01\x01\x01\x01", np.uint32)[0]


def clip_triangles(clip: np.ndarray, faces: np.ndarray, clip_range: str = "negative_one_to_one",
                   draws=None) -> ClippedTriangles:
    """Clip every face of a mesh against the view volume.

    clip (V, 4) float32: vertex clip coordinates; faces (F, 3) int64; clip_range: glClipControl's
    depth mode (:func:`clip_planes`: the near plane is z >= -w or z >= 0); draws: the first faces
    of the draw calls (objects) the faces are drawn in (:func:`draw_batches`; None: one).
    Faces wholly inside skip the clipper, faces wholly outside one plane are dropped, faces
    with a non-finite vertex are dropped and counted. Returns :class:`ClippedTriangles`, whose
    ``pipeline`` says which triangles llvmpipe's draw module culls a second time
    (:func:`batch_in_pipeline`).
    """
    clip = np.ascontiguousarray(clip, dtype=np.float32)
    finite, codes = face_outcodes(clip, faces, clip_range)
    any_outside = planes_to_clip(codes)
    inside = finite & (any_outside == 0)
    outside = finite & (any_outside != 0)  # clipped, wholly outside or cut to nothing
    crossing = np.flatnonzero(outside & ~trivially_rejected(codes))
    kept = np.flatnonzero(inside)
    dropped = int(faces.shape[0] - finite.sum())
    through = batch_in_pipeline(outside, draw_batches(faces.shape[0], draws)) if outside.any() else None
    if crossing.size == 0:  # nothing to clip: the faces pass in order
        return ClippedTriangles(
            vertices=clip, corners=faces if kept.size == faces.shape[0] else faces[kept],
            created=np.zeros(clip.shape[0], bool), weights=None, face=kept, dropped_nonfinite=dropped,
            pipeline=None if through is None else through[kept],
        )
    position, varying, count = clip_polygons(clip[faces[crossing]], codes[crossing], clip_range)
    clipped_clip, clipped_varying, polygon = fan(position, varying, count)
    pieces = polygon.size
    clipped_face = crossing[polygon]
    all_face = np.concatenate([kept, clipped_face])
    order = np.argsort(all_face, kind="stable")  # draw order = face order, fan order within a face
    unclipped = np.broadcast_to(np.eye(3), (kept.size, 3, 3))
    piece_rows = clip.shape[0] + np.arange(3 * pieces, dtype=np.int64).reshape(pieces, 3)
    return ClippedTriangles(
        vertices=np.concatenate([clip, clipped_clip.reshape(3 * pieces, 4)]),
        corners=np.concatenate([faces[kept], piece_rows])[order],
        created=np.concatenate([np.zeros(clip.shape[0], bool), clipped_varying[..., 3].reshape(-1) > 0]),
        weights=np.concatenate([unclipped, clipped_varying[..., :3]])[order],
        face=all_face[order],
        piece=np.concatenate([np.zeros(kept.size, bool), np.ones(pieces, bool)])[order],
        dropped_nonfinite=dropped,
        pipeline=through[all_face[order]],
    )
