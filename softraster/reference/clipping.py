"""Stage 2, clipping one triangle against the view volume (Sutherland-Hodgman).

A clip-space vertex v = (x, y, z, w) is inside the view volume when -w <= x, y, z <= w: six
planes, each a 4-vector ``plane`` with ``dist = plane . v >= 0`` inside (Mesa's order: x <= w,
x >= -w, y <= w, y >= -w, z >= -w (near), z <= w (far); :data:`softraster.clipping.CLIP_PLANES`).
With glClipControl's zero-to-one depth range (reversed Z) the near plane is z >= 0 instead
(:func:`softraster.clipping.clip_planes`, the rule ``softraster.conventions.ndc_depth_min``).

For one triangle::

    codes = the planes each corner is outside of                 (outcodes)
    if all three corners are outside one same plane: drop it      (trivially_rejected)
    polygon = the three corners
    for each plane some corner is outside of, in Mesa's order:    (planes_to_clip)
        walk the polygon's edges prev -> cur:
            keep prev if it is inside                             (keeps_corner)
            if the edge crosses the plane, add the point where it does:
                base = the end nearer the plane, t from the two distances   (intersection)
                new = base + t (other - base)                     (clip_vertex)
    cut the polygon into a fan of triangles (v[k], v[k+1], v[0])  (fan_corners)

Every corner carries, besides its position, its weights with respect to the original
triangle's three vertices (a unit row for an original corner), interpolated with the same t:
the attributes of any point of a piece are those weights applied to the original vertices.
Nothing is divided by w, so triangles crossing w = 0 (behind the eye) come out right.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..clipping import (CLIP_PLANES, clip_vertex, crosses_plane, fan_corners, intersection, keeps_corner,
                        outcodes, plane_distance, plane_names, planes_to_clip, trivially_rejected)


@dataclass
class Corner:
    """A polygon corner: clip position (4,) float32, weights (3,) float64 of the original
    triangle's vertices, and whether the clipper made it."""

    position: np.ndarray
    weights: np.ndarray
    created: bool = False


@dataclass
class Cut:
    """What one plane did to the polygon: the new vertices, each with the edge it lies on
    (slots of the polygon before the cut), its base corner slot, t and the new corner; ``polygon``
    the Corners the pass left (what the next plane gets)."""

    plane: int
    name: str
    corners_before: int
    corners_after: int
    new_vertices: list = field(default_factory=list)
    polygon: list = field(default_factory=list)


@dataclass
class ClippedTriangle:
    """The clipper's result for one triangle: ``pieces`` (lists of 3 Corners, in draw order),
    the outcodes of its corners, the ``cuts`` in plane order, and ``status``: "inside" (not
    clipped), "clipped", "rejected" (wholly outside the plane ``rejected_by``), "emptied" (cut
    to nothing) or "non-finite" (a corner is NaN or infinite: dropped)."""

    pieces: list
    codes: tuple
    cuts: list
    status: str
    rejected_by: int | None = None


def clip_triangle(corners: np.ndarray, clip_range: str = "negative_one_to_one") -> ClippedTriangle:
    """Clip one triangle, corners (3, 4) float32 clip coordinates, against the view volume of
    ``clip_range`` (glClipControl's depth mode). Returns a ClippedTriangle."""
    corners = np.asarray(corners, dtype=np.float32)
    polygon = [Corner(corners[k], np.eye(3)[k]) for k in range(3)]       # weights: unit rows
    if not np.isfinite(corners).all():                                   # NaN or inf: dropped, counted
        return ClippedTriangle([], (0, 0, 0), [], "non-finite")
    codes = outcodes(corners, clip_range)                                # (3,) bit p = outside plane p
    if trivially_rejected(codes):                                        # all outside one plane
        both = int(codes[0] & codes[1] & codes[2])
        return ClippedTriangle([], tuple(int(c) for c in codes), [], "rejected", (both & -both).bit_length() - 1)
    mask = int(planes_to_clip(codes))                                    # the planes to clip against
    if mask == 0:                                                        # wholly inside: passes as it is
        return ClippedTriangle([polygon], tuple(int(c) for c in codes), [], "inside")
    cuts = []
    for plane in range(len(CLIP_PLANES)):                                # Mesa's order
        if not (mask >> plane) & 1 or len(polygon) < 3:                  # only planes a corner is outside of
            continue
        polygon, cut = clip_polygon(polygon, plane, clip_range)
        cuts.append(cut)
    pieces = [[polygon[a], polygon[b], polygon[c]]                       # the fan (v[k], v[k+1], v[0])
              for a, b, c in (fan_corners(k) for k in range(1, len(polygon) - 1))]
    return ClippedTriangle(pieces, tuple(int(c) for c in codes), cuts, "clipped" if pieces else "emptied")


def clip_polygon(polygon: list, plane: int, clip_range: str = "negative_one_to_one") -> tuple[list, Cut]:
    """One Sutherland-Hodgman pass: the polygon (list of Corners) against one plane."""
    count = len(polygon)
    distance = [plane_distance(corner.position, plane, clip_range) for corner in polygon]   # float32, >= 0 inside
    result, cut = [], Cut(plane, plane_names(clip_range)[plane], count, 0)
    for k in range(count):                                               # the edge prev -> cur
        prev, cur = polygon[k], polygon[(k + 1) % count]
        dist_prev, dist_cur = distance[k], distance[(k + 1) % count]
        if keeps_corner(dist_prev):                                      # prev is inside: keep it
            result.append(prev)
        if crosses_plane(dist_prev, dist_cur):                           # the edge crosses: a new corner
            base_is_cur, t = intersection(dist_prev, dist_cur)           # from the corner nearer the plane
            base, other = (cur, prev) if base_is_cur else (prev, cur)
            new = Corner(clip_vertex(base.position, other.position, t),  # base + t (other - base), float32
                         clip_vertex(base.weights, other.weights, t),    # the same t for the weights, float64
                         created=True)
            result.append(new)
            cut.new_vertices.append({"edge": [k, (k + 1) % count], "base": (k + 1) % count if base_is_cur else k,
                                     "distances": [float(dist_prev), float(dist_cur)], "t": float(t),
                                     "position": new.position, "weights": new.weights})
    cut.corners_after, cut.polygon = len(result), result
    return result, cut
