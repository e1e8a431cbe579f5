"""Stage 3, triangle setup: perspective divide, viewport, sub-pixel snapping, area, culling.

As llvmpipe's lp_setup_tri.c: window x, y (float32) have the pixel-centre offset 0.5
subtracted and are rounded to nearest-even on a grid of 1/256 pixel (:data:`SUBPIXEL_BITS`
= 8), so that pixel (i, j) has its centre at the integer point ``(i << 8, j << 8)``.
The signed area is computed in integers; zero-area triangles are always dropped; faces
are culled on the sign of that area (positive = counter-clockwise in y-up window space =
front). Corners keep their order; ``orientation`` (+1 counter-clockwise, -1 clockwise)
tells the rasterizer which way round the edges go.

Depth is not interpolated from the snapped positions but, as in llvmpipe (lp_state_setup.c),
from a float32 plane equation through the *unsnapped* window positions, set up in
llvmpipe's corner order (corners 0 and 1 swapped for counter-clockwise triangles) and
evaluated at pixel centres with fused multiply-adds: :func:`depth_plane`.

Reference twin (the same rule functions, one triangle at a time, written to be read):
``softraster/reference/setup.py``. The rules: :func:`viewport_fused` (which vertices get the
fused viewport rounding), :func:`snap`, :func:`usable_corners` (the far-corner drop),
:func:`signed_area`, :func:`keeps_triangle` (zero area and culling), :func:`depth_plane`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .clipping import ClippedTriangles
from .conventions import PIXEL_CENTER, SUBPIXEL_BITS, viewport_transform
from .errors import ParameterError

CULL_MODES = ("none", "back", "front")


def validate_cull(cull) -> str:
    """``cull`` if it is one of :data:`CULL_MODES`, else ParameterError."""
    if not isinstance(cull, str) or cull not in CULL_MODES:
        raise ParameterError("cull", f"one of {', '.join(CULL_MODES)}", cull)
    return cull


def keeps_triangles(area: np.ndarray, cull, face: np.ndarray) -> np.ndarray:
    """:func:`keeps_triangle` with one cull mode for all (``cull`` a str) or one per mesh face
    (``cull`` an (F,) array of :data:`CULL_MODES`, as scenes of several objects have; triangle t
    takes the mode of its ``face[t]``). area (T,) int64, face (T,) int64 -> (T,) bool."""
    return by_cull_mode(keeps_triangle, area, cull, face)


def by_cull_mode(rule, values: np.ndarray, cull, face: np.ndarray) -> np.ndarray:
    """``rule(values, mode) -> (T,) bool`` with one cull mode for all (``cull`` a str) or one per
    mesh face (an (F,) array of :data:`CULL_MODES`; triangle t takes the mode of its ``face[t]``):
    each mode's triangles at once. values (T,), face (T,) int64 -> (T,) bool."""
    if isinstance(cull, str):
        return rule(values, cull)
    per_triangle = np.asarray(cull)[face]
    keep = np.zeros(values.shape, bool)
    for mode in CULL_MODES:  # three modes, each over all its triangles at once
        chosen = np.flatnonzero(per_triangle == mode)
        keep[chosen] = rule(values[chosen], mode)
    return keep



def take_triangles(array: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``array[index]`` for an array (T, ...) stored component-major (``array.T`` C-contiguous,
    as every per-triangle array of :class:`SetupTriangles`), keeping that layout.

    array (T, ...) and index (N,) int64 or (T,) bool -> (N, ...).
    """
    return np.take(array.T, np.flatnonzero(index) if index.dtype == bool else index, axis=-1).T


def at_corners(per_vertex: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Per-vertex values (V, C) at corners (3, M) int64 (row k = corner k) -> (M, 3, C), gathered
    component by component and stored component-major (``result.T`` C-contiguous)."""
    return np.take(np.ascontiguousarray(per_vertex.T), corners, axis=1).T


@dataclass(frozen=True)
class SetupTriangles:
    """Triangles ready for the rasterizer, all with non-zero area, in draw order.

    fixed (T, 3, 2) int64: snapped window x, y in 1/256 pixel, relative to pixel centres:
        pixel (i, j)'s centre is the point (i * 256, j * 256).
    orientation (T,) int64: +1 counter-clockwise (front facing), -1 clockwise, in y-up window space.
    area (T,) int64: twice the absolute area in fixed units (> 0).
    window (T, 3, 3) float32: unsnapped window x, y, z of the corners (y up, pixel centres at +0.5).
    depth_plane (T, 3) float32: (a0, dzdx, dzdy), depth at pixel (i, j) = a0 + dzdx i + dzdy j.
    inv_w (T, 3) float64: 1 / w_clip of the corners, for perspective-correct interpolation.
    weights (T, 3, 3) float64 or None: corner weights with respect to the original face
        (ClippedTriangles); None when no triangle was clipped (the identity for all).
    piece (T,) bool or None: triangles made by the clipper (the others have identity weights);
        None when weights is None.
    face (T,) int64: original face index.

    Layout: fixed, window, depth_plane and inv_w are stored component-major (``fixed.T`` is a
    C-contiguous (2, 3, T) array), so that ``fixed[:, k, 0]`` is one contiguous run of T
    numbers: the stages that follow work on whole components, not on rows of three.
    Gather rows with :func:`take_triangles`, which keeps the layout.
    """

    fixed: np.ndarray
    orientation: np.ndarray
    area: np.ndarray
    window: np.ndarray
    depth_plane: np.ndarray
    inv_w: np.ndarray
    weights: np.ndarray | None
    piece: np.ndarray | None
    face: np.ndarray

    @property
    def any_clipped(self) -> bool:
        """Whether some face was clipped into pieces. False: ``weights`` and ``piece`` are None,
        every triangle is a whole face and its barycentric weights are the identity."""
        return self.weights is not None

    @property
    def front_facing(self) -> np.ndarray:
        """(T,) bool: gl_FrontFacing."""
        return self.orientation > 0

    @functools.cached_property
    def weight_rows(self) -> np.ndarray | None:
        """(3, 3, T) float64 C-contiguous, ``[k, v, t] = weights[t, k, v]`` (None when nothing was
        clipped): the weights component-major, made once per frame, so that the pieces' fragments
        gather them as (3, 3, n) rows (:func:`softraster.interpolate.original_barycentric_rows`)."""
        return None if self.weights is None else np.ascontiguousarray(np.moveaxis(self.weights, 0, -1))


def snap(window_xy: np.ndarray) -> np.ndarray:
    """Window x, y (..., 2) float32 to fixed point (..., 2) int64: rint((x - 0.5) * 256)."""
    shifted = (window_xy.astype(np.float32) - np.float32(PIXEL_CENTER)) * np.float32(1 << SUBPIXEL_BITS)
    return np.rint(shifted).astype(np.int64)


def signed_area(fixed: np.ndarray) -> np.ndarray:
    """Twice the signed area of triangles (T, 3, 2) int64 -> (T,) int64, > 0 when counter-clockwise (y up)."""
    ax, ay = fixed[:, 0, 0], fixed[:, 0, 1]
    return (fixed[:, 1, 0] - ax) * (fixed[:, 2, 1] - ay) - (fixed[:, 2, 0] - ax) * (fixed[:, 1, 1] - ay)


def depth_plane(window: np.ndarray, swap_first_two: np.ndarray) -> np.ndarray:
    """llvmpipe's depth plane, float32 op by op (lp_state_setup.c).

    window (T, 3, 3) float32; swap_first_two (T,) bool: set the plane up from corners
    (1, 0, 2) instead of (0, 1, 2), as llvmpipe does for counter-clockwise triangles.
    Returns (T, 3) float32 (a0, dzdx, dzdy), relative to pixel centres, stored component-major.
    """
    x0, y0, z0 = (np.where(swap_first_two, window[:, 1, c], window[:, 0, c]) for c in range(3))
    x1, y1, z1 = (np.where(swap_first_two, window[:, 0, c], window[:, 1, c]) for c in range(3))
    x2, y2, z2 = window[:, 2, 0], window[:, 2, 1], window[:, 2, 2]
    half = np.float32(PIXEL_CENTER)
    dx01, dy01 = x0 - x1, y0 - y1
    dx20, dy20 = x2 - x0, y2 - y0
    # A sliver whose unsnapped corners are collinear in float32 (but not once snapped) gets
    # 1 / 0 = inf and a NaN plane, as in llvmpipe; its NaN depth then fails the depth test.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        one_over_area = np.float32(1.0) / (dx01 * dy20 - dy01 * dx20)
        dz01, dz20 = z0 - z1, z2 - z0
        dzdx = dz01 * (dy20 * one_over_area) - dz20 * (dy01 * one_over_area)
        dzdy = dz20 * (dx01 * one_over_area) - dz01 * (dx20 * one_over_area)
        a0 = z0 - (dzdx * (x0 - half) + dzdy * (y0 - half))
    return np.stack([a0, dzdx, dzdy]).astype(np.float32, copy=False).T


#: Largest |window x|, |window y| a corner may have (2^21 pixels): the integer arithmetic of
#: setup and rasterization (snapped coordinates up to 2^29, products of two differences summed
#: in int64) is exact below it. Corners inside the view volume lie in [0, W] x [0, H]; only
#: corners the float32 clipper makes from minute clip coordinates (|x|, |w| ~ 1e-12 and below)
#: land far outside, ~1e6 pixels at worst in random searches. A triangle with a corner beyond the
#: limit, or a non-finite one (w = 0), is dropped; vertices no triangle uses are not snapped there.
_WINDOW_LIMIT = np.float32(1 << 21)


def viewport_fused(created: np.ndarray, viewport_fma: bool) -> np.ndarray:
    """Which vertices get the fused viewport rounding (:func:`softraster.conventions.viewport_transform`):
    the mesh's own vertices when ``viewport_fma`` (llvmpipe's vertex shader path, no geometry
    shader), never the vertices the clipper made (draw_pipe_clip.c rounds twice).
    created (V,) bool -> (V,) bool."""
    return ~np.asarray(created) & viewport_fma


def usable_corners(window: np.ndarray) -> np.ndarray:
    """Corners the integer setup can take: finite window x, y within 2^21 pixels (the far-corner
    drop; a triangle with any other corner is dropped quietly, as llvmpipe draws nothing of it
    either). window (..., 3) float32 -> (...,) bool (NaN and inf give False)."""
    with np.errstate(invalid="ignore"):
        return (np.abs(window[..., 0]) <= _WINDOW_LIMIT) & (np.abs(window[..., 1]) <= _WINDOW_LIMIT)


def keeps_triangle(area: np.ndarray, cull: str) -> np.ndarray:
    """Zero-area triangles are always dropped; ``cull="back"`` keeps the counter-clockwise ones
    (area > 0, front facing), ``"front"`` the clockwise ones. area (T,) int64 (:func:`signed_area`)
    -> (T,) bool."""
    if cull == "back":
        return area > 0
    if cull == "front":
        return area < 0
    return area != 0


def draw_pipeline_area(window: np.ndarray) -> np.ndarray:
    """Twice the signed area of triangles as the cull stage of llvmpipe's draw module computes it
    (draw_pipe_cull.c), in float32 from the *unsnapped* window corners: e = v0 - v2, f = v1 - v2,
    ``det = e.x f.y - e.y f.x``, each operation rounded once (no fused multiply-add).
    window (T, 3, >=2) float32 -> (T,) float32: > 0 counter-clockwise in y-up window space."""
    window = np.asarray(window, dtype=np.float32)
    e = window[:, 0, :2] - window[:, 2, :2]
    f = window[:, 1, :2] - window[:, 2, :2]
    return e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]


def keeps_in_draw_pipeline(det: np.ndarray, cull: str) -> np.ndarray:
    """The cull stage of llvmpipe's draw module, which the triangles of a batch with a clipped
    face pass through before the setup culls them on the fixed-point area
    (:data:`softraster.clipping.DRAW_BATCH`): ``cull="back"`` keeps det > 0 (front facing), ``"front"``
    det <= 0 (a zero det counts as back facing there), ``"none"`` every triangle (no cull stage).
    det (T,) float32 (:func:`draw_pipeline_area`) -> (T,) bool. A sliver whose float32 and
    fixed-point areas differ in sign (or whose float32 area is 0) is dropped by one of the two.
    (det is never NaN: the setup keeps corners within 2^21 pixels, whose products stay finite.)"""
    if cull == "back":
        return det > 0
    if cull == "front":
        return ~(det > 0)
    return np.ones(det.shape, bool)


def culled_in_draw_batches(keep: np.ndarray, clipped: ClippedTriangles, window: np.ndarray, corners: np.ndarray,
                           cull) -> np.ndarray:
    """``keep`` (T,) bool of the clipper's triangles (``clipped``, corners (3, T) rows of its
    vertices, ``window`` (V', 3) float32 their window coordinates), with the kept triangles of a
    batch llvmpipe's draw module runs through its pipeline (``clipped.pipeline``) culled a second
    time (:func:`keeps_in_draw_pipeline` of :func:`draw_pipeline_area`, by each face's cull mode);
    ``keep`` itself where no batch does or nothing is culled."""
    if clipped.pipeline is None or (isinstance(cull, str) and cull == "none"):
        return keep
    second = np.flatnonzero(clipped.pipeline & keep)
    keep = keep.copy()
    keep[second] = by_cull_mode(keeps_in_draw_pipeline, draw_pipeline_area(at_corners(window, corners[:, second])),
                                cull, clipped.face[second])
    return keep


def orientation(area: np.ndarray) -> np.ndarray:
    """+1 for counter-clockwise (front facing, area > 0), -1 for clockwise. (T,) int64 -> (T,) int64."""
    return np.where(area > 0, 1, -1)


def setup_triangles(
    clipped: ClippedTriangles, size: tuple[int, int], cull="none", viewport_fma: bool = True,
    clip_range: str = "negative_one_to_one",
) -> SetupTriangles:
    """Divide, map to the viewport, snap and cull the clipped triangles.

    clipped: the clipper's output (T0 triangles); size: (W, H); cull: "none", "back" or "front",
    or an (F,) array of them, one per mesh face (:func:`keeps_triangles`);
    clip_range: glClipControl's depth mode, for the viewport's depth
    (:func:`softraster.conventions.depth_viewport`);
    viewport_fma: fused viewport rounding for the mesh's own vertices (never for the clipper's),
    decided by the shading's GL programme: :attr:`softraster.settings.RenderSettings.viewport_fma`.
    Each vertex of ``clipped.vertices`` is transformed and snapped once, then gathered per corner.
    Returns :class:`SetupTriangles` with T <= T0 triangles, in draw order.
    """
    if isinstance(cull, str):
        validate_cull(cull)
    else:
        cull = np.asarray(cull)
        for mode in np.unique(cull):
            validate_cull(str(mode))
    fused = viewport_fused(clipped.created, viewport_fma) if clipped.any_clipped else viewport_fma  # one form when it can
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        window = viewport_transform(clipped.vertices, size, fused=fused, clip_range=clip_range)  # (V', 3) float32
    # a corner at the origin of clip space (w = 0) has 1 / w = inf and x_w = 0 * inf = NaN
    usable = usable_corners(window)
    fixed = snap(window[:, :2] if usable.all() else np.where(usable[:, None], window[:, :2], np.float32(0)))
    corners = np.ascontiguousarray(clipped.corners.T)  # (3, T): corner k of every triangle
    fixed = at_corners(fixed, corners)  # (T, 3, 2)
    area = signed_area(fixed)
    keep = usable[corners[0]] & usable[corners[1]] & usable[corners[2]] & keeps_triangles(area, cull, clipped.face)
    keep = culled_in_draw_batches(keep, clipped, window, corners, cull)
    weights, piece, face = clipped.weights, clipped.piece, clipped.face
    if not keep.all():  # (copies only when something is dropped)
        corners, fixed, area, face = corners[:, keep], take_triangles(fixed, keep), area[keep], face[keep]
        weights, piece = (weights[keep], piece[keep]) if clipped.any_clipped else (None, None)
    window = at_corners(window, corners)  # (T, 3, 3)
    w = np.take(clipped.vertices[:, 3], corners)  # (3, T)
    front = area > 0  # llvmpipe's corner order for the depth plane
    return SetupTriangles(
        fixed=fixed,
        orientation=orientation(area),
        area=np.abs(area),
        window=window,
        depth_plane=depth_plane(window, swap_first_two=front),
        inv_w=(1.0 / w.astype(np.float64)).T,
        weights=weights,
        piece=piece,
        face=face,
    )
