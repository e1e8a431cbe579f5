"""Z-fighting predicted: which of several overlapping surfaces a depth buffer format keeps at
each pixel, computed from the exact geometry and a bound on the pipeline's float32 error.

For every object of a scene and every pixel centre it covers, the eye-space ray through the
centre meets the object's face (the exact eye depth d, float64), and the face's exact plane in
window space gives the exact window depth (the plane through the corners of the float64 clip
coordinates). The pipeline computes that depth in float32 (vertex stage, divide, viewport,
llvmpipe's depth plane and its fused evaluation): :func:`depth_bound` bounds the difference by E
(docs/depth.md, "The error of a fragment's depth"; checked on every fragment of thousands of
triangles in tests/test_zfight.py). So the stored value (code, or float32) of each surface lies in
a known interval (:func:`order_interval`), and :func:`certain_winner` names the object that wins
the depth test whatever the rounding (GL_LESS, or GL_GREATER for reversed Z; equal values keep the
earlier drawn), or UNDECIDED where the intervals straddle a code boundary.
:meth:`Prediction.classes` sorts the pixels of two surfaces into NEAR, FAR (far wins or a tie
kept by the earlier drawn) and UNDECIDED; every decided pixel is won so in the render (numpy, and
llvmpipe in shared and, with ``vertex_arithmetic="float32"``, full mode).

The *boundary* of the fight, the curve a figure draws (:meth:`Prediction.boundary`): the outline of
the pixels where the exact window-depth gap of the two nearest surfaces is within the codes'
rounding plus both bounds (:meth:`Prediction.may_fight`); outside it the nearer wins certainly.
Per distance, :func:`onset_distance` (``softraster depth --separation``) gives where two surfaces
S apart on the view axis may start to fight. The storage-only model of the earlier prediction
stays: ``stored`` / ``winner`` (the exact depth encoded), ``resolution`` / ``ratio`` /
:meth:`Prediction.beyond` (softraster.depth.resolution against the separation).

Which face covers a pixel comes from a float32 render of each object on its own (coverage, not
depth, is what it contributes; coverage is checked against GL elsewhere).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import depth as D
from .clipping import clip_triangles
from .conventions import (COORDINATE_MAX, PIXEL_CENTER, SAMPLES_MOST, checked_count, checked_number, float32_toward,
                          fma32, matrix_product, validate_size, viewport_transform)
from .depth_buffer import DepthSetup, depth_setup
from .errors import ParameterError
from .mesh import Mesh
from .objects import Object, as_objects
from .pipeline import render
from .transforms import perspective, validate_projection
from .triangle_setup import (at_corners, culled_in_draw_batches, keeps_triangles, setup_triangles, signed_area, snap,
                             take_triangles, usable_corners, validate_cull, viewport_fused)
from .validate import check_camera, validated_model
from .vertex import vertex_stage

#: softraster.depth format names of the buffer formats and modes.
_FORMAT_MODEL = {("float32", False): "float32", ("float32", True): "reversed_float32",
                 ("unorm24", False): "unorm24", ("unorm24", True): "unorm24",
                 ("unorm16", False): "unorm16", ("unorm16", True): "unorm16"}


@dataclass(frozen=True)
class Prediction:
    """The predicted depth test of a scene, image arrays (row 0 at the top), K objects.

    distance (K, H, W) float64: exact eye depth of object k at each pixel, inf where it is absent.
    window (K, H, W) float64: its exact window depth (the exact plane of its face), NaN absent.
    error (K, H, W) float64: the bound E on |computed - exact| window depth (:class:`DepthBound`),
        inf where unbounded (a clipper's piece with vertex_arithmetic="float32"), NaN absent.
    low, high (K, H, W) float64: the orders (stored code or float32 value, negated for GL_GREATER;
        smaller passes) the computed depths within the bound can take (:func:`order_interval`).
    stored (K, H, W) float64: the value the buffer stores for the exact depth (a code, or a float32
        value), NaN absent.
    winner (H, W) int64: the object whose encoded exact depth wins (first drawn on a tie), -1 none.
    certain (H, W) int64: the object that wins whatever the arithmetic's error within the bounds,
        -1 the cleared buffer, :data:`UNDECIDED` when the bounds do not decide (:func:`certain_winner`).
    nearer, farther (H, W) int64: the two nearest objects by exact distance (-1 where fewer).
    margin (H, W) float64: the least exact window-depth gap of the two nearest surfaces at which the
        nearer is certain to be stored with a distinct value: E_1 + E_2 plus, for unorm formats, the
        codes' rounding (:func:`code_margin`).
    separation (H, W) float64: d2 - d1 of the two nearest surfaces (inf where fewer than two).
    resolution (H, W) float64: the format's resolution at d1 (softraster.depth.resolution).
    ratio (H, W) float64: resolution / separation (> 1: the two may store the same value).
    """

    distance: np.ndarray
    window: np.ndarray
    error: np.ndarray
    low: np.ndarray
    high: np.ndarray
    stored: np.ndarray
    winner: np.ndarray
    certain: np.ndarray
    nearer: np.ndarray
    farther: np.ndarray
    margin: np.ndarray
    separation: np.ndarray
    resolution: np.ndarray
    ratio: np.ndarray

    @property
    def two(self) -> np.ndarray:
        """(H, W) bool: pixels with at least two surfaces."""
        return self.farther >= 0

    def beyond(self) -> np.ndarray:
        """(H, W) bool: pixels beyond the storage-only boundary, ratio > 1 (the exact depths of the
        two nearest surfaces may be encoded to the same value there)."""
        with np.errstate(invalid="ignore"):
            return self.ratio > 1.0

    def may_fight(self) -> np.ndarray:
        """(H, W) bool: pixels where the nearer of the two nearest surfaces is not certain to be
        stored with the nearer value: their exact window-depth gap is at most :attr:`margin`
        (the quantisation plus both error bounds). Everywhere else the nearer wins whatever the
        draw order (tests/test_zfight.py)."""
        gap = self._gap()
        with np.errstate(invalid="ignore"):
            return self.two & ~(gap > self.margin)

    def _gap(self) -> np.ndarray:
        rows, cols = np.indices(self.nearer.shape)
        near, far = np.maximum(self.nearer, 0), np.maximum(self.farther, 0)
        return np.abs(self.window[far, rows, cols] - self.window[near, rows, cols])

    def classes(self) -> np.ndarray:
        """(H, W) int8, per pixel: :data:`ONE` (fewer than two surfaces), :data:`NEAR` (the nearer
        of the two nearest surfaces wins certainly), :data:`FAR` (another object, the farther or a
        tie kept by the earlier drawn, or the cleared buffer wins certainly), :data:`UNDECIDED_CLASS`
        (the error intervals straddle a code boundary: either may win)."""
        out = np.full(self.nearer.shape, ONE, np.int8)
        two = self.two
        out[two & (self.certain == self.nearer)] = NEAR
        out[two & (self.certain != self.nearer) & (self.certain != UNDECIDED)] = FAR
        out[two & (self.certain == UNDECIDED)] = UNDECIDED_CLASS
        return out

    def boundary(self) -> np.ndarray:
        """(H, W) bool: the outline of :meth:`may_fight`, its pixels with a 4-neighbour outside it
        (or on the image's edge): the predicted boundary of the fight, as a figure draws it."""
        inside = self.may_fight()
        padded = np.pad(inside, 1, constant_values=False)
        interior = padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
        return inside & ~interior


#: Pixel classes of :meth:`Prediction.classes`.
ONE, NEAR, FAR, UNDECIDED_CLASS = 0, 1, 2, 3


def _eye_rays(camera, size) -> np.ndarray:
    """(H, W, 3) float64: for each pixel centre (image rows, row 0 at the top) the eye-space
    point at eye depth 1 on its ray, (x_ndc aspect / c, y_ndc / c, -1) with c = 1 / tan(fov / 2)
    (the first two rows of the perspective and reversed projections)."""
    width, height = size
    c = 1.0 / np.tan(np.radians(camera.fov_y) / 2.0)
    x_ndc = 2.0 * (np.arange(width) + 0.5) / width - 1.0
    y_ndc = 2.0 * (np.arange(height) + 0.5) / height - 1.0
    x = np.broadcast_to(x_ndc[None, :] * (width / height) / c, (height, width))
    y = np.broadcast_to(y_ndc[::-1, None] / c, (height, width))  # image row 0 is the top
    return np.stack([x, y, -np.ones((height, width))], axis=-1)


def exact_distances(item: Object, camera, size, face_id: np.ndarray) -> np.ndarray:
    """(H, W) float64 exact eye depth of ``item``'s face ``face_id`` (H, W) int64 (-1: absent,
    giving inf) at each pixel centre: the ray through the centre meets the face's plane."""
    if not isinstance(item, Object):
        raise ParameterError("item", "a softraster.Object", type(item).__name__)
    check_camera(camera)
    width, height = validate_size(size)
    if not (isinstance(face_id, np.ndarray) and face_id.dtype.kind in "iu" and face_id.shape == (height, width)):
        shown = (f"an array of {face_id.dtype} of shape {face_id.shape}" if isinstance(face_id, np.ndarray)
                 else type(face_id).__name__)
        raise ParameterError("face_id", f"an ({height}, {width}) integer array (the size's H, W)", shown)
    view = matrix_product(camera.view_matrix(), item.model)
    homogeneous = np.concatenate([item.mesh.positions, np.ones((item.mesh.positions.shape[0], 1))], axis=1)
    eye = matrix_product(homogeneous, view.T)[:, :3]
    corners = eye[item.mesh.faces]  # (F, 3, 3)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    offset = np.einsum("fc,fc->f", normal, corners[:, 0])
    rays = _eye_rays(camera, size)
    distance = np.full(face_id.shape, np.inf)
    covered = face_id >= 0
    face = face_id[covered]
    with np.errstate(divide="ignore", invalid="ignore"):
        distance[covered] = offset[face] / np.einsum("nc,nc->n", normal[face], rays[covered])
    return distance


# --------------------------------------------------------------------------------------------
# The error of the computed fragment depth (docs/depth.md, "The error of a fragment's depth")
# --------------------------------------------------------------------------------------------

#: Unit roundoff of float32 (2^-24) and float64 (2^-53).
U32, U64 = 2.0**-24, 2.0**-53
#: Vertex arithmetics a bound can be made for: "float64" (softraster's vertex stage, and GL in
#: shared mode: clip = P V M p in float64, rounded once to float32) and "float32" (GL's own vertex
#: shader, full mode: float32 copies of the matrices and positions, float32 4-term dot products in
#: any order, fused or not).
VERTEX_ARITHMETICS = ("float64", "float32")
#: Relative slack on every bound: covers the float64 evaluation of the bound and of the exact
#: depths themselves (relative errors ~1e-15, against bounds whose terms are >= 2^-24 relative).
BOUND_SLACK = 2.0**-20


def check_vertex_arithmetic(vertex_arithmetic) -> None:
    """ParameterError naming ``vertex_arithmetic`` unless it is one of :data:`VERTEX_ARITHMETICS`."""
    if not isinstance(vertex_arithmetic, str) or vertex_arithmetic not in VERTEX_ARITHMETICS:
        raise ParameterError("vertex_arithmetic", f"one of {', '.join(VERTEX_ARITHMETICS)}", vertex_arithmetic)


def check_setup(setup) -> None:
    """ParameterError naming ``setup`` unless it is a :class:`softraster.depth_buffer.DepthSetup`."""
    if not isinstance(setup, DepthSetup):
        raise ParameterError("setup", "a softraster.depth_buffer.DepthSetup (depth_setup(format, mode))",
                             type(setup).__name__)


def gamma(n: int, u: float) -> float:
    """gamma_n = n u / (1 - n u): a sum or product chain of n roundings has relative error at most
    gamma_n (Higham, Accuracy and Stability, lemma 3.1). n: a count >= 0, u: a unit roundoff in
    (0, 1) with n u < 1 (ParameterError otherwise)."""
    n = checked_count("n", n, 0, 1 << 53)
    u = checked_number("u", u, "a unit roundoff in (0, 1)", 0.0, 1.0, above=True)
    if n * u >= 1.0:
        raise ParameterError("n", f"a count with n u < 1 (u = {u:g}): gamma_n is unbounded beyond", n)
    return n * u / (1.0 - n * u)


def rounding_bound(magnitude) -> np.ndarray:
    """The largest error of rounding a real of absolute value at most ``magnitude`` to float32,
    round to nearest: half the float32 spacing of the binade ``magnitude`` lies in,
    2^(floor(log2 m) - 24) (at least 2^-150, half the least subnormal; inf for inf). A result that
    rounds up across a power of two still errs by at most half the spacing below it, so this is
    valid for every real in [0, magnitude]. (N,) real numbers (any shape) -> (N,) float64."""
    m = np.asarray(magnitude)
    if m.dtype.kind not in "iuf":
        raise ParameterError("magnitude", "real numbers", m.dtype)
    m = m.astype(np.float64, copy=False)
    _, exponent = np.frexp(np.maximum(m, 2.0**-126))
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(m), np.ldexp(1.0, exponent - 25), np.inf)


# A computed quantity with its error bound: (v, e), v the float32 value as the pipeline computes it,
# e >= |v' - x| for every value v' a pipeline whose inputs lie within their bounds can compute, x the
# exact real. Magnitudes of such values are bounded by |v| + 2 e (both lie within e of x).

def _sub(a, b):
    v = (a[0] - b[0]).astype(np.float32)
    reach = np.abs(a[0].astype(np.float64) - b[0]) + 2.0 * (a[1] + b[1])
    return v, a[1] + b[1] + rounding_bound(reach)


def _add(a, b):
    return _sub(a, (-b[0], b[1]))


def _mul(a, b):
    v = (a[0] * b[0]).astype(np.float32)
    ma, mb = np.abs(a[0].astype(np.float64)), np.abs(b[0].astype(np.float64))
    propagated = (ma + 2.0 * a[1]) * b[1] + (mb + b[1]) * a[1]
    return v, propagated + rounding_bound((ma + 2.0 * a[1]) * (mb + 2.0 * b[1]))


def _reciprocal(a):
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        v = (np.float32(1.0) / a[0]).astype(np.float32)
        m = np.abs(a[0].astype(np.float64))
        low = m - 2.0 * a[1]
        propagated = np.where(low > 0, a[1] / (low * (m - a[1])), np.inf)
        return v, propagated + rounding_bound(np.where(low > 0, 1.0 / low, np.inf))


def _exact(v):
    v = np.asarray(v, dtype=np.float32)
    return v, np.zeros(v.shape)


def clip_error(positions: np.ndarray, model: np.ndarray, view: np.ndarray, projection: np.ndarray,
               clip32: np.ndarray, vertex_arithmetic: str = "float64") -> tuple[np.ndarray, np.ndarray]:
    """The vertex stage's output and its error: (clip64 (V, 4) float64 = P V M (p, 1) evaluated in
    float64, the reference "exact" clip coordinates; bound (V, 4) float64 >= |clip32 - exact|).

    With A = |P| |V| |M| |(p, 1)| (absolute values, element by element, multiplied out), every
    entry of a product of the four is a sum of the 64 terms of A's, each rounded at most 16 times
    by three levels of 4-term dot products (whichever way they are associated) and the rounding of
    the inputs: "float64": |clip32 - c| <= rounding(|clip32|) + gamma_16(2^-53) A (the final
    rounding to float32, the float64 products); "float32": gamma_16(2^-24) A (+ the float64
    reference's own gamma_16(2^-53) A).
    """
    check_vertex_arithmetic(vertex_arithmetic)
    homogeneous = np.concatenate([positions, np.ones((positions.shape[0], 1))], axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        world = matrix_product(homogeneous, model.T)
        clip64 = matrix_product(world, matrix_product(projection, view).T)  # vertex_stage's float64 products
        magnitude = matrix_product(matrix_product(np.abs(homogeneous), np.abs(model).T),
                                   matrix_product(np.abs(projection), np.abs(view)).T)
    reference = gamma(16, U64) * magnitude
    if vertex_arithmetic == "float64":
        bound = rounding_bound(np.abs(clip64) + reference) + reference
    else:
        bound = gamma(16, U32) * magnitude + reference
    return clip64, bound


def window_error(clip32: np.ndarray, clip_bound: np.ndarray, size, clip_range: str) -> np.ndarray:
    """(V, 3) float64 bounds on |computed - exact| of window x, y, z of vertices, from the clip
    coordinates (V, 4) float32 and their bounds: the divide ``1 / w`` and ``c (1 / w)`` rounded, the
    viewport ``ndc s + o`` rounded twice (a fused form rounds once and is bounded too), the depth's
    ``z_ndc / 2 + 1 / 2`` (the halving exact) or, zero to one, ``z_ndc`` itself
    (:func:`softraster.conventions.viewport_transform`)."""
    width, height = size
    inv_w = _reciprocal((clip32[:, 3], clip_bound[:, 3]))
    out = np.empty((clip32.shape[0], 3))
    for axis, half in ((0, width / 2.0), (1, height / 2.0)):
        ndc = _mul((clip32[:, axis], clip_bound[:, axis]), inv_w)
        out[:, axis] = _add(_mul(ndc, _exact(np.full(ndc[0].shape, half))), _exact(np.full(ndc[0].shape, half)))[1]
    ndc_z = _mul((clip32[:, 2], clip_bound[:, 2]), inv_w)
    if clip_range == "zero_to_one":
        out[:, 2] = ndc_z[1]
    else:
        halved = ((ndc_z[0] * np.float32(0.5)).astype(np.float32), 0.5 * ndc_z[1])
        out[:, 2] = _add(halved, _exact(np.full(ndc_z[0].shape, 0.5)))[1]
    return out


def _exact_window(clip64: np.ndarray, size, clip_range: str) -> np.ndarray:
    """(V, 3) float64 window x, y, z of the float64 clip coordinates (the exact reference)."""
    width, height = size
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip64[:, :3] / clip64[:, 3:4]
    window = np.empty(ndc.shape)
    window[:, 0] = ndc[:, 0] * (width / 2.0) + width / 2.0
    window[:, 1] = ndc[:, 1] * (height / 2.0) + height / 2.0
    window[:, 2] = ndc[:, 2] if clip_range == "zero_to_one" else ndc[:, 2] * 0.5 + 0.5
    return window


@dataclass(frozen=True)
class DepthBound:
    """The computed depth of each setup triangle's fragments, bounded (docs/depth.md, "The error
    of a fragment's depth"). Per triangle of ``triangles`` (T):

    exact (T, 3, 3) float64: exact window x, y, z of the corners (from the float64 clip coordinates).
    corner_error (T, 3, 3) float64: bounds on |computed - exact| of the float32 corners' x, y, z.
    gradient (T, 2) float64: |dz/dx|, |dz/dy| of the exact plane.
    gradient_error (T, 2) float64: bounds on |dzdx - d~z/dx|, |dzdy - d~z/dy| of llvmpipe's float32
        plane against the exact plane through the float32 corners.
    offset (T, 2) float32: x0 - 1/2, y0 - 1/2 of llvmpipe's corner 0; offset_error (T, 2) its rounding.
    a0_error (T,) float64: the roundings of a0 = z0 - (dzdx (x0 - 1/2) + dzdy (y0 - 1/2)).
    bounded (T,) bool: False where no bound is made (the clipper's pieces for GL's own float32
        vertex transform, or if setup's kept corners cannot be matched; non-finite gradient bounds).
    """

    triangles: object
    exact: np.ndarray
    corner_error: np.ndarray
    gradient: np.ndarray
    gradient_error: np.ndarray
    offset: np.ndarray
    offset_error: np.ndarray
    a0_error: np.ndarray
    bounded: np.ndarray

    def exact_depth(self, triangle: np.ndarray, column: np.ndarray, row: np.ndarray) -> np.ndarray:
        """(N,) float64 exact window depth of triangle (N,) at pixel centres (column, row) (row
        from the bottom): the exact plane through the exact corners."""
        corners = self.exact[triangle]
        b = _barycentrics(corners[:, :, :2], column + 0.5, row + 0.5)
        return np.einsum("nk,nk->n", b, corners[:, :, 2])

    def bound(self, triangle: np.ndarray, column: np.ndarray, row: np.ndarray) -> np.ndarray:
        """(N,) float64 E >= |computed - exact window depth| of triangle (N,) at (column, row):

        E = sum_k |b~_k| (Ez_k + |dz/dx| Ex_k + |dz/dy| Ey_k)           corners' errors, carried by the plane
          + Edzdx |i - x0'| + Edzdy |j - y0'|                          the float32 gradient, away from corner 0
          + (|dzdx| + Edzdx) rnd(x0') + (|dzdy| + Edzdy) rnd(y0')     x0' = x0 - 1/2 rounded
          + a0's roundings + rnd(|dzdx i + a0|) + rnd(|dzdy j + inner|)   the two fused multiply-adds
        times (1 + BOUND_SLACK); inf where not ``bounded``."""
        t = triangle
        tris = self.triangles
        window = take_triangles(tris.window, t).astype(np.float64)
        b = np.abs(_barycentrics(window[:, :, :2], column + 0.5, row + 0.5))
        err = self.corner_error[t]
        grad = self.gradient[t]
        corners = np.einsum("nk,nk->n", b, err[:, :, 2] + grad[:, 0:1] * err[:, :, 0] + grad[:, 1:2] * err[:, :, 1])
        plane = take_triangles(tris.depth_plane, t).astype(np.float64)
        a0, dzdx, dzdy = plane[:, 0], plane[:, 1], plane[:, 2]
        ge = self.gradient_error[t]
        offset = self.offset[t].astype(np.float64)
        setup = (ge[:, 0] * np.abs(column - offset[:, 0]) + ge[:, 1] * np.abs(row - offset[:, 1])
                 + (np.abs(dzdx) + ge[:, 0]) * self.offset_error[t, 0] + (np.abs(dzdy) + ge[:, 1]) * self.offset_error[t, 1]
                 + self.a0_error[t])
        inner = dzdx * column + a0
        inner32 = fma32(plane[:, 1].astype(np.float32), column, plane[:, 0].astype(np.float32)).astype(np.float64)
        evaluation = rounding_bound(np.abs(inner)) + rounding_bound(np.abs(dzdy * row + inner32))
        total = (corners + setup + evaluation) * (1.0 + BOUND_SLACK)
        return np.where(self.bounded[t], total, np.inf)


    def piece_depth(self, face: np.ndarray, column: np.ndarray, row: np.ndarray):
        """For pixels of faces the clipper cut into pieces (face (N,) int64, column, row from the
        bottom): (exact window depth, bound) (N,) float64, the bound the largest of those of the
        face's bounded pieces whose float32 corners hold the pixel centre (barycentrics >= -1e-9:
        the fill rule picks one of them), inf where none does."""
        tris = self.triangles
        exact = np.full(face.shape, np.nan)
        worst = np.full(face.shape, -np.inf)
        if tris.piece is None or face.size == 0:
            return exact, np.full(face.shape, np.inf)
        order = np.flatnonzero(tris.piece)
        order = order[np.argsort(tris.face[order], kind="stable")]
        faces_sorted = tris.face[order]
        first = np.searchsorted(faces_sorted, face, side="left")
        last = np.searchsorted(faces_sorted, face, side="right")
        for step in range(int((last - first).max(initial=0))):  # pieces per face: a few
            has = first + step < last
            t = order[np.minimum(first + step, order.size - 1)]
            window = take_triangles(tris.window, t).astype(np.float64)
            inside = has & np.all(_barycentrics(window[:, :, :2], column + 0.5, row + 0.5) >= -1e-9, axis=1)
            if not inside.any():
                continue
            chosen = np.flatnonzero(inside)
            value = self.bound(t[chosen], column[chosen], row[chosen])
            exact[chosen] = np.where(np.isnan(exact[chosen]), self.exact_depth(t[chosen], column[chosen], row[chosen]),
                                     exact[chosen])
            worst[chosen] = np.maximum(worst[chosen], value)
        return exact, np.where(np.isfinite(worst) & (worst >= 0), worst, np.inf)


def _barycentrics(xy: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """(N, 3) float64 barycentrics of points (px, py) with respect to triangles xy (N, 3, 2)."""
    x, y = xy[:, :, 0], xy[:, :, 1]
    sub = np.empty(x.shape)
    for k in range(3):
        a, c = (k + 1) % 3, (k + 2) % 3
        sub[:, k] = (x[:, a] - px) * (y[:, c] - py) - (y[:, a] - py) * (x[:, c] - px)
    with np.errstate(divide="ignore", invalid="ignore"):
        return sub / sub.sum(axis=1, keepdims=True)


def depth_bound(positions, faces, model, camera, size, depth_format="float32", depth_mode="standard",
                cull="none", viewport_fma: bool = True, vertex_arithmetic: str = "float64"):
    """The pipeline's stages 1-3 for one mesh (positions (V, 3), faces (F, 3), model (4, 4)) and the
    bound of its fragments' depths: (DepthBound, face_triangle (F,) int64: the setup triangle of each
    face, -1 where the face was dropped, culled or clipped into pieces: :meth:`DepthBound.piece_depth`).
    ParameterError (MeshError for positions and faces, checked as a softraster.Mesh takes them)
    naming a bad argument."""
    setup = depth_setup(depth_format, depth_mode)
    check_camera(camera)
    width, height = size = validate_size(size)
    check_vertex_arithmetic(vertex_arithmetic)
    if not isinstance(cull, np.ndarray):  # (an (F,) array: one mode per face, as keeps_triangles takes)
        validate_cull(cull)
    mesh = Mesh(positions, faces, name="depth_bound")
    positions, faces, model = mesh.positions, mesh.faces, validated_model(model)
    view, projection = camera.view_matrix(), setup.projection_matrix(camera, width / height)
    clip32 = vertex_stage(positions, np.zeros_like(positions), model, view, projection).clip
    clip64, clip_bound = clip_error(positions, model, view, projection, clip32, vertex_arithmetic)
    clipped = clip_triangles(clip32, faces, setup.clip_range)
    tris = setup_triangles(clipped, size, cull, viewport_fma, setup.clip_range)
    count = tris.face.shape[0]
    bounded = np.ones(count, bool)
    vertex = faces[tris.face]  # (T, 3): a whole face's corners keep the face's order
    per_vertex = window_error(clip32, clip_bound, size, setup.clip_range)
    exact_vertex = _exact_window(clip64, size, setup.clip_range)
    corner_error = per_vertex[vertex]
    exact = exact_vertex[vertex]
    if tris.piece is not None and tris.piece.any():
        piece = tris.piece
        kept = _kept_corners(clipped, size, cull, viewport_fma, setup.clip_range, tris)
        if kept is None or vertex_arithmetic != "float64":
            bounded &= ~piece
        else:
            corners = kept[piece]  # (P, 3) rows of clipped.vertices
            weights = tris.weights[piece]  # (P, 3, 3): corner k's weights of the face's vertices
            face_vertex = faces[tris.face[piece]]  # (P, 3)
            clip_bound_p, clip_exact_p = _piece_clip_error(clipped.vertices[corners], weights, clip64[face_vertex],
                                                           clip_bound, clip64, clip32, face_vertex,
                                                           positions, model, view, projection)
            flat32 = clipped.vertices[corners].reshape(-1, 4)
            corner_error[piece] = window_error(flat32, clip_bound_p.reshape(-1, 4), size, setup.clip_range).reshape(-1, 3, 3)
            exact[piece] = _exact_window(clip_exact_p.reshape(-1, 4), size, setup.clip_range).reshape(-1, 3, 3)
    # the exact plane's gradient
    d1, d2 = exact[:, 1] - exact[:, 0], exact[:, 2] - exact[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        area = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
        gradient = np.abs(np.stack([(d1[:, 2] * d2[:, 1] - d2[:, 2] * d1[:, 1]) / area,
                                    (d1[:, 0] * d2[:, 2] - d2[:, 0] * d1[:, 2]) / area], axis=1))
    # llvmpipe's plane (triangle_setup.depth_plane), its float32 corners taken as exact
    window = tris.window
    swap = tris.orientation > 0
    first = [np.where(swap, window[:, 1, c], window[:, 0, c]) for c in range(3)]
    second = [np.where(swap, window[:, 0, c], window[:, 1, c]) for c in range(3)]
    third = [window[:, 2, c] for c in range(3)]
    x0, y0, z0 = (_exact(v) for v in first)
    x1, y1, z1 = (_exact(v) for v in second)
    x2, y2, z2 = (_exact(v) for v in third)
    dx01, dy01, dx20, dy20 = _sub(x0, x1), _sub(y0, y1), _sub(x2, x0), _sub(y2, y0)
    one_over_area = _reciprocal(_sub(_mul(dx01, dy20), _mul(dy01, dx20)))
    dz01, dz20 = _sub(z0, z1), _sub(z2, z0)
    dzdx = _sub(_mul(dz01, _mul(dy20, one_over_area)), _mul(dz20, _mul(dy01, one_over_area)))
    dzdy = _sub(_mul(dz20, _mul(dx01, one_over_area)), _mul(dz01, _mul(dx20, one_over_area)))
    half = np.float32(PIXEL_CENTER)
    offset = np.stack([(x0[0] - half).astype(np.float32), (y0[0] - half).astype(np.float32)], axis=1)
    offset_error = rounding_bound(np.abs(np.stack([x0[0], y0[0]], axis=1).astype(np.float64) - PIXEL_CENTER))
    plane = tris.depth_plane
    p1 = plane[:, 1] * offset[:, 0]
    p2 = plane[:, 2] * offset[:, 1]
    s = (p1 + p2).astype(np.float32)
    a0_error = (rounding_bound(np.abs(p1.astype(np.float64))) + rounding_bound(np.abs(p2.astype(np.float64)))
                + rounding_bound(np.abs(p1.astype(np.float64) + p2)) + rounding_bound(np.abs(z0[0].astype(np.float64) - s)))
    gradient_error = np.stack([dzdx[1], dzdy[1]], axis=1)
    bound = DepthBound(triangles=tris, exact=exact, corner_error=corner_error, gradient=gradient,
                       gradient_error=gradient_error, offset=offset, offset_error=offset_error, a0_error=a0_error,
                       bounded=bounded & np.isfinite(gradient_error).all(axis=1))
    face_triangle = np.full(faces.shape[0], -1, np.int64)
    whole = np.flatnonzero(np.ones(count, bool) if tris.piece is None else ~tris.piece)
    face_triangle[tris.face[whole]] = whole
    return bound, face_triangle


def _kept_corners(clipped, size, cull, viewport_fma, clip_range, tris):
    """(T, 3) int64 rows of ``clipped.vertices`` of the triangles setup_triangles kept, found with
    its own rules (viewport_fused, usable_corners, snap, signed_area, keeps_triangles), or None if
    their window corners are not exactly setup's (then the pieces stay unbounded)."""
    fused = viewport_fused(clipped.created, viewport_fma)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        window = viewport_transform(clipped.vertices, size, fused=fused, clip_range=clip_range)
    usable = usable_corners(window)
    fixed = snap(np.where(usable[:, None], window[:, :2], np.float32(0)))
    corners = np.ascontiguousarray(clipped.corners.T)
    area = signed_area(at_corners(fixed, corners))
    cull_modes = cull if isinstance(cull, str) else np.asarray(cull)
    keep = usable[corners[0]] & usable[corners[1]] & usable[corners[2]] & keeps_triangles(area, cull_modes, clipped.face)
    keep = culled_in_draw_batches(keep, clipped, window, corners, cull_modes)
    kept = clipped.corners[keep]
    if kept.shape[0] != tris.face.shape[0] or not np.array_equal(window[kept], tris.window, equal_nan=True):
        return None
    return kept


def _piece_clip_error(corner32, weights, face_clip64, clip_bound, clip64, clip32, face_vertex,
                      positions, model, view, projection):
    """Clip-coordinate bounds of the corners of the clipper's pieces, (P, 3, 4) each: (bound, exact).
    A piece's corner k stands for the point X = sum_m w_km c_m of the face (w the clipper's weights,
    c the face's exact clip coordinates): any linear combination of them projects onto the face's
    plane in window space, so X is an exact point of that plane. Its bound, measured in float64:
    |c32_k - sum_m w_km c64_m| + sum_m |w_km| gamma_16(2^-53) A_m + 2^-50 (|c32_k| + sum_m |w_km| |c64_m|)
    (the float64 products of the vertex stage, the float64 evaluation). The clipper's arithmetic
    is not modelled op by op: its output is measured against the face."""
    homogeneous = np.concatenate([positions, np.ones((positions.shape[0], 1))], axis=1)
    magnitude = matrix_product(matrix_product(np.abs(homogeneous), np.abs(model).T),
                               matrix_product(np.abs(projection), np.abs(view)).T)
    reference = gamma(16, U64) * magnitude[face_vertex]  # (P, 3 face vertices, 4)
    exact = np.einsum("pkm,pmc->pkc", weights, face_clip64)
    spread = np.einsum("pkm,pmc->pkc", np.abs(weights), np.abs(face_clip64))
    bound = (np.abs(corner32.astype(np.float64) - exact) + np.einsum("pkm,pmc->pkc", np.abs(weights), reference)
             + 2.0**-50 * (np.abs(corner32.astype(np.float64)) + spread))
    return bound, exact


def _float32_within(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The least float32 >= low and the greatest float32 <= high (float64 (N,) -> float32 (N,))."""
    return float32_toward(low, upward=True), float32_toward(high, upward=False)


def _order(depth32: np.ndarray, setup) -> np.ndarray:
    """(N,) float64 order of float32 depths in the buffer's test, smaller = passes: the stored
    code (rint(float32(z (2^b - 1))), llvmpipe's conversion) or the float32 value, negated for
    GL_GREATER. Monotone in the depth, so an interval of depths gives an interval of orders."""
    if setup.bits is not None:
        stored = D.encode(depth32, setup.format, "float32").astype(np.float64)
    else:
        stored = depth32.astype(np.float64) + 0.0
    return -stored if setup.reversed else stored


def order_interval(window: np.ndarray, error: np.ndarray, setup) -> tuple[np.ndarray, np.ndarray]:
    """The orders (:func:`_order`) a fragment can be stored with when its exact window depth is
    ``window`` and the computed one lies within ``error`` of it (then clamped to [0, 1], as the
    pipeline clamps): (low, high) (N,) float64, (-inf, inf) where the depth is unbounded (inf error)."""
    check_setup(setup)
    with np.errstate(invalid="ignore"):
        low, high = _float32_within(np.clip(window - error, 0.0, 1.0), np.clip(window + error, 0.0, 1.0))
    a, b = _order(low, setup), _order(high, setup)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    unbounded = ~np.isfinite(error)
    return np.where(unbounded, -np.inf, lo), np.where(unbounded, np.inf, hi)


def certain_winner(low: np.ndarray, high: np.ndarray, clear: float) -> np.ndarray:
    """(H, W) int64: the object that wins the depth test at each pixel whatever the computed depths
    within their bounds, or :data:`UNDECIDED`; -1 where the cleared buffer certainly keeps the
    pixel (no object there, or none can pass). low, high (K, H, W) float64: order intervals
    (:func:`order_interval`, smaller passes), NaN where an object is absent (an unbounded one has
    (-inf, inf)); objects in draw order, the clear value ``clear``
    drawn before all. Object a wins certainly when for every b drawn before it (the clear value
    included) high_a < low_b and for every b drawn after it high_a <= low_b (equal orders keep the
    earlier one)."""
    count = low.shape[0]
    present = ~np.isnan(low)
    lo = np.where(present, low, np.inf)
    hi = np.where(present, high, np.inf)
    winner = np.full(low.shape[1:], UNDECIDED, np.int64)
    # the clear value keeps the pixel: every object present certainly fails (its least order >= clear)
    winner[np.all(lo >= clear, axis=0)] = -1
    for a in range(count):
        wins = present[a] & (hi[a] < clear)
        for b in range(count):
            if b != a:
                wins &= (hi[a] < lo[b]) if b < a else (hi[a] <= lo[b])
        winner[wins] = a
    return winner


#: certain_winner's mark of a pixel whose winner the bounds do not decide.
UNDECIDED = -2


def code_margin(window: np.ndarray, setup) -> np.ndarray:
    """(N,) float64: for a unorm buffer, the most a stored code can differ from ``window`` (2^b - 1)
    divided by 2^b - 1: half a code for the final rounding, plus the float32 rounding of the product
    where its spacing is below one (llvmpipe's ``rint(float32(z (2^b - 1)))``). 0 for float32 (the
    value stored is the computed depth, whose rounding the bound E includes)."""
    check_setup(setup)
    if setup.bits is None:
        return np.zeros(np.shape(window))
    product = np.abs(np.asarray(window, dtype=np.float64)) * setup.top_code
    rounding = rounding_bound(product)
    return (0.5 + np.where(rounding < 0.5, rounding, 0.0)) / setup.top_code


def predict(objects, camera, size, depth_format: str = "float32", depth_mode: str = "standard",
            vertex_arithmetic: str = "float64") -> Prediction:
    """The predicted depth test of ``objects`` (a list of softraster.Object) in a buffer of
    ``depth_format`` tested as ``depth_mode`` (see the module docstring). vertex_arithmetic:
    "float64" (softraster, and GL in shared mode) or "float32" (GL's own vertex shader, full mode)
    for the bounds (:func:`clip_error`)."""
    items = as_objects(objects, "objects")
    if items is None:
        raise ParameterError("objects", "a non-empty list of softraster.Object", type(objects).__name__)
    check_camera(camera)
    size = validate_size(size)
    setup = depth_setup(depth_format, depth_mode)
    check_vertex_arithmetic(vertex_arithmetic)  # (before the renders)
    n, f = camera.near, camera.far
    width, height = size
    distances, stored, windows, errors = [], [], [], []
    for item in items:
        alone = render(item.mesh, camera, size, "depth", item.model, item.cull, depth_mode=setup.mode)
        face_id = alone.triangle_id
        d = exact_distances(item, camera, size, face_id)
        present = np.isfinite(d)
        bound, face_triangle = depth_bound(item.mesh.positions, item.mesh.faces, item.model, camera, size,
                                           setup.format, setup.mode, item.cull, True, vertex_arithmetic)
        rows, cols = np.nonzero(present)
        triangle = face_triangle[face_id[rows, cols]]
        whole = triangle >= 0
        column, row = cols[whole], height - 1 - rows[whole]
        window = np.full(d.shape, np.nan)
        error = np.full(d.shape, np.nan)
        ray_window = axis_window(np.where(present, d, n), n, f, setup.mode)  # the ray's exact depth (clipped pieces)
        window[present] = ray_window[present]
        error[present] = np.inf
        window[rows[whole], cols[whole]] = bound.exact_depth(triangle[whole], column, row)
        error[rows[whole], cols[whole]] = bound.bound(triangle[whole], column, row)
        cut = ~whole  # pixels of faces the clipper cut: the bound of the pieces that hold the centre
        if cut.any():
            piece_window, piece_error = bound.piece_depth(face_id[rows[cut], cols[cut]], cols[cut],
                                                          height - 1 - rows[cut])
            known = np.isfinite(piece_error)
            window[rows[cut][known], cols[cut][known]] = piece_window[known]
            error[rows[cut][known], cols[cut][known]] = piece_error[known]
        value = D.encode(np.where(present, window, 0.5), setup.format, "exact").astype(np.float64)
        distances.append(d)
        windows.append(window)
        errors.append(error)
        stored.append(np.where(present, value, np.nan))
    distance, stored, window, error = np.stack(distances), np.stack(stored), np.stack(windows), np.stack(errors)
    present = np.isfinite(distance)
    order = -stored if setup.reversed else stored
    order = np.where(present, order, np.inf)
    winner = np.argmin(order, axis=0)  # the first of equal values: draw order
    winner[~present.any(axis=0)] = -1
    low, high = order_interval(np.where(present, window, 0.5), np.where(present, error, 0.0), setup)
    low, high = np.where(present, low, np.nan), np.where(present, high, np.nan)
    clear = float(_order(np.array([setup.clear_depth], np.float32), setup)[0])
    certain = certain_winner(low, high, clear)
    ranking = np.argsort(np.where(present, distance, np.inf), axis=0, kind="stable")
    count = present.sum(axis=0)
    nearer = np.where(count >= 1, ranking[0], -1)
    farther = np.where(count >= 2, ranking[1] if ranking.shape[0] > 1 else -1, -1)
    nearest = np.sort(distance, axis=0)
    d1 = nearest[0]
    d2 = nearest[1] if nearest.shape[0] > 1 else np.full(d1.shape, np.inf)
    two = np.isfinite(d1) & np.isfinite(d2)
    with np.errstate(invalid="ignore"):  # inf - inf where no surface: not used
        separation = np.where(two, d2 - d1, np.inf)
    rows, cols = np.indices(d1.shape)
    near, far = np.maximum(nearer, 0), np.maximum(farther, 0)
    near_window, far_window = window[near, rows, cols], window[far, rows, cols]
    with np.errstate(invalid="ignore"):
        margin = np.where(two, error[near, rows, cols] + error[far, rows, cols]
                          + code_margin(near_window, setup) + code_margin(far_window, setup), np.nan)
    model = _FORMAT_MODEL[(setup.format, setup.reversed)]
    projection = "perspective"
    resolution = np.full(d1.shape, np.nan)
    if two.any():
        if setup.infinite:  # the reversed infinite mapping r = n / d: its bucket width in distance
            r = D.reversed_window_depth(d1[two], n, f, infinite=True)
            quantum = D.quantum(1.0 - r, "reversed_float32") if setup.bits is None else np.full(r.shape, 1.0 / setup.top_code)
            resolution[two] = quantum * d1[two] ** 2 / n
        else:
            resolution[two] = D.resolution(np.clip(d1[two], n, f), n, f, model, projection)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(two, resolution / separation, np.nan)
    return Prediction(distance=distance, window=window, error=error, low=low, high=high, stored=stored,
                      winner=winner, certain=certain, nearer=nearer, farther=farther, margin=margin,
                      separation=separation, resolution=resolution, ratio=ratio)


# --------------------------------------------------------------------------------------------
# Per distance: where two surfaces S apart may start to fight, with the error bound
# --------------------------------------------------------------------------------------------

#: softraster.depth's buffer format names as (depth_format, depth_mode) of a render.
BUFFER_SETUPS = {"unorm16": ("unorm16", "standard"), "unorm24": ("unorm24", "standard"),
                 "float32": ("float32", "standard"), "reversed_float32": ("float32", "reversed")}


def axis_window(distance, near: float, far: float, depth_mode: str = "standard") -> np.ndarray:
    """(N,) float64 exact window depth at eye depth ``distance`` (any shape, distances > 0) in a depth
    mode (:data:`softraster.depth_buffer.DEPTH_MODES`); ParameterError naming the bad argument."""
    d = D.depth_array("distance", distance, positive=True)[0].astype(np.float64)
    depth_setup("float32", depth_mode)  # the one check of a depth mode
    if depth_mode == "standard":
        return D.window_depth(d, near, far)
    return D.reversed_window_depth(d, near, far, infinite=depth_mode == "reversed_infinite")


def axis_error(distance, near: float, far: float, depth_mode: str = "standard") -> np.ndarray:
    """(N,) float64: the bound E of :class:`DepthBound` for a fragment at eye depth ``distance`` on
    a surface whose corners lie at that depth on the view axis (clip coordinates from softraster's
    float64 vertex stage, an identity view): the corners' window-depth error (clip z and w rounded
    to float32, the divide, the viewport) plus the roundings of a0, of the two fused multiply-adds
    and of the sum in a0 (three roundings at the window depth: a tilted plane's, whose gradient
    terms are small beside them; an exactly facing plane has none). The per-distance counterpart
    of the per-pixel bound, for :func:`onset_distance`. distance: a number or (N,) (:func:`_axis_distances`)."""
    d = np.atleast_1d(_axis_distances(distance))
    setup = depth_setup("float32", depth_mode)
    projection = setup.projection_matrix(_AxisCamera(*_axis_planes(near, far)), 1.0)
    eye = np.stack([np.zeros_like(d), np.zeros_like(d), -d, np.ones_like(d)], axis=1)
    clip64 = matrix_product(eye, projection.T)
    magnitude = matrix_product(np.abs(eye), np.abs(projection).T)
    reference = gamma(16, U64) * magnitude
    clip32 = clip64.astype(np.float32)
    bound = rounding_bound(np.abs(clip64) + reference) + reference
    corner = window_error(clip32, bound, (2, 2), setup.clip_range)[:, 2]
    z = axis_window(d, near, far, depth_mode)
    return (corner + 3.0 * rounding_bound(np.abs(z))) * (1.0 + BOUND_SLACK)


def _axis_distances(distance) -> np.ndarray:
    """``distance`` as float64: a number or a 1-D array (N,) of eye depths in (0, COORDINATE_MAX]
    (1e18, the camera's far at most: beyond it the float32 clip coordinates overflow), else
    ParameterError naming ``distance``."""
    d = D.depth_array("distance", distance, positive=True)[0].astype(np.float64)
    if d.ndim > 1:
        raise ParameterError("distance", "a number or a 1-D array (N,) of distances", f"an array of shape {d.shape}")
    if np.any(d > COORDINATE_MAX):
        raise ParameterError("distance", f"distances of at most {COORDINATE_MAX:g}", float(d[d > COORDINATE_MAX].flat[0]))
    return d


def _axis_planes(near, far) -> tuple[float, float]:
    """(near, far) as floats, the planes of a perspective camera (transforms.validate_projection:
    1e-18 <= near < far <= 1e18), else ParameterError naming ``near`` or ``far``."""
    return validate_projection(_AxisCamera.fov_y, 1.0, near, far)[2:]


def _separation(separation) -> float:
    """``separation`` as a float in [0, COORDINATE_MAX] (0: coplanar surfaces), else ParameterError."""
    return checked_number("separation", separation, f"a finite distance in [0, {COORDINATE_MAX:g}]", 0.0,
                          COORDINATE_MAX)


def _buffer_setup(fmt) -> tuple[str, str]:
    """(depth_format, depth_mode) of a softraster.depth buffer format name (:data:`BUFFER_SETUPS`),
    else ParameterError naming ``fmt``."""
    if not isinstance(fmt, str) or fmt not in BUFFER_SETUPS:
        raise ParameterError("fmt", f"one of {', '.join(BUFFER_SETUPS)}", fmt)
    return BUFFER_SETUPS[fmt]


@dataclass(frozen=True)
class _AxisCamera:
    near: float
    far: float
    fov_y: float = 90.0

    def projection_matrix(self, aspect: float) -> np.ndarray:
        return perspective(self.fov_y, aspect, self.near, self.far)


def may_fight_at(distance, separation, near: float, far: float, fmt: str) -> np.ndarray:
    """(N,) bool: two surfaces on the view axis at eye depths d and d + S, the nearer drawn second,
    may store values that let the farther win: their exact window-depth gap is at most
    E(d) + E(d + S) (:func:`axis_error`) plus the codes' rounding (:func:`code_margin`).
    distance: a number or (N,), each in (0, 1e18]; separation S in [0, 1e18]; fmt: a
    softraster.depth buffer format (:data:`BUFFER_SETUPS`). ParameterError naming a bad one."""
    setup, z1, z2, error = _axis_pair(distance, separation, near, far, fmt)
    return np.abs(z2 - z1) <= error + code_margin(z1, setup) + code_margin(z2, setup)


def _axis_pair(distance, separation, near: float, far: float, fmt: str):
    """(setup, z1, z2, E(d) + E(d + S)) of two surfaces on the view axis at eye depths d and d + S
    in buffer format ``fmt``: its DepthSetup, their exact window depths and the sum of their
    bounds (:func:`axis_error`). The arguments checked as :func:`may_fight_at` says."""
    depth_format, depth_mode = _buffer_setup(fmt)
    setup = depth_setup(depth_format, depth_mode)
    d = _axis_distances(distance)
    near, far = _axis_planes(near, far)
    d2 = d + _separation(separation)
    z1, z2 = axis_window(d, near, far, depth_mode), axis_window(d2, near, far, depth_mode)
    return setup, z1, z2, axis_error(d, near, far, depth_mode) + axis_error(d2, near, far, depth_mode)


#: The share S / r(d) of pixels the nearer of two surfaces wins beyond its limit distance is a
#: prediction of storage alone: it holds where the two depths' float32 error E is below this part
#: of the storage step r(d) (both in window-depth units), so that the stored values are the exact
#: depths' buckets (measured, scenes/zfight_planes.toml: unorm16 0.281 rendered against 0.283
#: predicted; where E is near a step or above, as for unorm24 and float32 with near 0.1, far 100
#: around d = 50, the rendered shares 0.48 to 0.81 follow the rounding, not the geometry).
SHARE_ERROR_PART = 0.25


def share_predicted_at(distance, separation, near: float, far: float, fmt: str) -> np.ndarray:
    """(N,) bool: whether the storage share S / r(d) predicts how often the nearer of two surfaces
    S apart at eye depth d wins (the depths' bound E(d) + E(d + S), :func:`axis_error`, at most
    :data:`SHARE_ERROR_PART` of the storage step at d: one code of a unorm buffer, the float32
    spacing of the stored value of a float one). Arguments as :func:`may_fight_at`'s."""
    setup, z1, _, error = _axis_pair(distance, separation, near, far, fmt)
    if setup.bits is not None:
        step = np.full(np.shape(z1), 1.0 / setup.top_code)
    else:
        step = np.spacing(np.abs(z1).astype(np.float32)).astype(np.float64)
    return error <= SHARE_ERROR_PART * step


def onset_distance(separation: float, near: float, far: float, fmt: str, samples: int = 4096) -> float:
    """The least eye depth d in [near, far - S] at which two surfaces S apart may fight
    (:func:`may_fight_at`), inf if none: found on a geometric grid of ``samples`` distances, then
    refined by bisection to 1e-9 relative between the last grid point where they cannot fight and
    the first where they may. fmt: one of softraster.depth.BUFFER_FORMATS; separation in [0, 1e18]
    (0: coplanar surfaces, which may fight from near on); near, far a perspective camera's; samples
    an integer in [2, 100000]. ParameterError naming a bad one."""
    _buffer_setup(fmt)
    separation = _separation(separation)
    near, far = _axis_planes(near, far)
    samples = checked_count("samples", samples, 2, SAMPLES_MOST)
    top = far - separation
    if top <= near:
        return float("inf")
    grid = np.geomspace(near, top, samples)
    fight = may_fight_at(grid, separation, near, far, fmt)
    if not fight.any():
        return float("inf")
    first = int(np.argmax(fight))
    if first == 0:
        return float(near)
    low, high = grid[first - 1], grid[first]
    while high - low > 1e-9 * high:
        middle = 0.5 * (low + high)
        if may_fight_at(np.array([middle]), separation, near, far, fmt)[0]:
            high = middle
        else:
            low = middle
    return float(high)
