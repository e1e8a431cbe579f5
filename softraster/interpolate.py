"""Stage 5, interpolation of depth and barycentrics at covered pixel centres.

* Depth is interpolated linearly in window space (GL's gl_FragCoord.z): ``z = sum_k b_k z_k``
  with the screen-space barycentrics b_k, evaluated as llvmpipe does, as the float32 plane
  ``a0 + dzdx i + dzdy j`` of :func:`softraster.triangle_setup.depth_plane` with fused
  multiply-adds (:func:`fragcoord_depth`, what the depth shadings read), then clamped to the
  depth range for the depth test (:func:`fragment_depth`).
* Barycentrics for attributes come from the unsnapped window positions (the snapped ones decide
  coverage only), in float64, as planes set up once per triangle (llvmpipe's way, lp_setup_tri.c
  and lp_bld_interp.c): the edge function ``E_k(p)`` of the edge opposite corner k, twice the
  signed area of (p, v[k+1], v[k+2]), is affine in p (:func:`edge_planes`); the screen-space
  barycentric is ``b_k = E_k / sum_j E_j``.
* Every other attribute is interpolated perspective-correct (GLSL ``smooth``):
  ``lambda_k = (b_k / w_k) / sum_j (b_j / w_j) = (E_k / w_k) / sum_j (E_j / w_j)``: the planes
  divided by w_k (:func:`perspective_planes`), evaluated at the pixel centre and normalised by
  one reciprocal (:func:`plane_barycentrics`).
* Fragments of clipped triangles get barycentrics with respect to the *original* face:
  ``bary = sum_k lambda_k weights_k`` (weights from the clipper). Because the clipper's new
  vertices are linear in clip space, this is exactly the perspective-correct barycentric of
  the original triangle.

Reference twin (one pixel at a time, calling these same functions):
``softraster/reference/interpolate.py``.
"""

from __future__ import annotations

import numpy as np

from .conventions import DEPTH_RANGE, MAX_SIDE, PIXEL_CENTER, fma32, fused_round


def edge_planes(window_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The edge functions of triangles as planes about a pixel centre o near each:
    window_xy (T, 3, 2) float32 (corner window x, y) -> (planes (T, 3, 3) float64, origin (T, 2)
    float64). origin = (floor(x_0) + 0.5, floor(y_0) + 0.5), the centre of corner 0's pixel;
    ``planes[t, k] = (E_k(o), dE_k/dx, dE_k/dy)`` for the edge from a = v[k+1] to b = v[k+2], with
    ``E_k(p) = (a.x - p.x)(b.y - p.y) - (a.y - p.y)(b.x - p.x)`` (twice the signed area of p, a, b),
    so ``dE_k/dx = a.y - b.y`` and ``dE_k/dy = b.x - a.x``. These float32 differences, and the
    corners relative to o, are exact in float64 unless the two numbers differ in magnitude by more
    than 2^29 (a corner at 1e-8 and one at 100); then they are rounded once, relative to the
    triangle's size. About o the plane's terms stay of the size of the triangle, so evaluating it
    loses no more than a few roundings of those (a plane about the window's origin would cancel
    terms of the window's size).

    Both are stored component-major (views of (3, 3, T) and (2, T) arrays: each coefficient of
    every triangle contiguous), as the engine gathers them (issue 12: a third of the time of
    writing (T, 3, 3) triangle by triangle)."""
    count = np.shape(window_xy)[0]
    corner_x = [np.asarray(window_xy[:, k, 0], dtype=np.float64) for k in range(3)]  # (T,) each
    corner_y = [np.asarray(window_xy[:, k, 1], dtype=np.float64) for k in range(3)]
    origin = np.empty((2, count))
    np.floor(corner_x[0], out=origin[0])
    np.floor(corner_y[0], out=origin[1])
    origin += PIXEL_CENTER
    x = [corner - origin[0] for corner in corner_x]  # corners relative to o
    y = [corner - origin[1] for corner in corner_y]
    planes = np.empty((3, 3, count))
    for k in range(3):
        a, b = (k + 1) % 3, (k + 2) % 3
        planes[k, 0] = x[a] * y[b] - y[a] * x[b]  # E_k(o)
        planes[k, 1] = corner_y[a] - corner_y[b]
        planes[k, 2] = corner_x[b] - corner_x[a]
    return planes.transpose(2, 0, 1), origin.T


def perspective_planes(planes: np.ndarray, inv_w: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The planes of ``E_k / w_k``: planes (T, 3, 3) of :func:`edge_planes`, inv_w (T, 3) float64
    (1 / w of each corner) -> (T, 3, 3) float64, each coefficient times its corner's 1 / w_k
    (written into ``out``, (T, 3, 3), when given; else laid out as ``planes``): coefficient by
    coefficient, each a loop over the triangles whatever the layout."""
    if out is None:
        out = np.empty_like(planes)  # the layout of planes (component-major from edge_planes)
    for k in range(3):
        for c in range(3):
            np.multiply(planes[:, k, c], inv_w[:, k], out=out[:, k, c])
    return out


def plane_barycentrics(planes: np.ndarray, origin: np.ndarray, column: np.ndarray, row: np.ndarray) -> np.ndarray:
    """The planes of N fragments' triangles evaluated at their pixel centres and normalised:
    planes (N, 3, 3) and origin (N, 2) (:func:`edge_planes`, or :func:`perspective_planes` for
    the perspective-correct ones), column i (N,), row j (N,) -> (N, 3) float64,
    ``q_k = (c_k + dx_k * dx) + dy_k * dy`` with (dx, dy) = (i + 0.5, j + 0.5) - o (exact), then
    ``q_k * (1 / ((q_0 + q_1) + q_2))``: the screen-space barycentrics b_k for edge planes, the
    perspective-correct lambda_k for perspective planes (one reciprocal per pixel, as llvmpipe's
    1 / w). Stored component-major (``result.T`` C-contiguous)."""
    dx = (np.asarray(column) + PIXEL_CENTER) - origin[:, 0]
    dy = (np.asarray(row) + PIXEL_CENTER) - origin[:, 1]
    values = np.empty((3, dx.shape[0]))
    for k in range(3):
        values[k] = (planes[:, k, 0] + planes[:, k, 1] * dx) + planes[:, k, 2] * dy
    with np.errstate(divide="ignore", invalid="ignore"):  # a zero sum (a degenerate fragment): inf or NaN
        reciprocal = 1.0 / ((values[0] + values[1]) + values[2])
        return (values * reciprocal).T


def fragcoord_depth(plane: np.ndarray, column: np.ndarray, row: np.ndarray) -> np.ndarray:
    """gl_FragCoord.z at pixel centres, before the clamp: plane (N, 3) float32 (a0, dzdx, dzdy),
    column i (N,), row j (N,) -> (N,) float32, ``fma(dzdy, j, fma(dzdx, i, a0))``. Outside [0, 1]
    where the plane is extrapolated: at a pixel centre the snapped corners cover but the
    triangle's own corners do not (an edge-on sliver), or beyond a clip plane's rounding. What
    the depth shadings show (llvmpipe's fragment shader reads this value; only the depth test
    and the buffer get it clamped)."""
    inner = fma32(plane[:, 1], column, plane[:, 0])  # integer pixel indices: exact as floats
    return fma32(plane[:, 2], row, inner)


def clamp_depth(depth: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Window depths (N,) float32 clamped to the depth range [0, 1], as the depth test and the
    buffer take them (GL's depth clamp of the fragment's z); NaN stays NaN."""
    return np.clip(depth, np.float32(DEPTH_RANGE[0]), np.float32(DEPTH_RANGE[1]), out=out)


def fragment_depth(plane: np.ndarray, column: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Window depth at pixel centres: plane (N, 3) float32 (a0, dzdx, dzdy), column i (N,),
    row j (N,) -> (N,) float32, ``fma(dzdy, j, fma(dzdx, i, a0))`` clamped to the depth range:
    :func:`clamp_depth` of :func:`fragcoord_depth`, what the depth test compares."""
    return clamp_depth(fragcoord_depth(plane, column, row))


def unclamped_where_clamped(depth: np.ndarray, plane: np.ndarray, triangle: np.ndarray, pixel: np.ndarray,
                            width: int) -> np.ndarray | None:
    """gl_FragCoord.z of visible fragments from their clamped depths: ``depth`` (N,) float32
    (:func:`fragment_depth`'s, the winners'), ``plane`` (T, 3) float32 the triangles' depth
    planes, ``triangle`` (N,) int64 each fragment's, ``pixel`` (N,) int64 window index
    ``j * W + i`` (``width`` = W). Where a depth lies on a bound of the depth range, the clamp may
    have changed it: there :func:`fragcoord_depth` is evaluated again. Returns the (N,) float32
    values, or None when no depth is on a bound (then gl_FragCoord.z is ``depth`` itself)."""
    low, high = np.float32(DEPTH_RANGE[0]), np.float32(DEPTH_RANGE[1])
    if depth.size == 0 or (depth.min() > low and depth.max() < high):  # the usual case: two reductions
        return None
    at = np.flatnonzero((depth <= low) | (depth >= high))
    result = depth.copy()
    row, column = np.divmod(pixel[at], width)
    result[at] = fragcoord_depth(plane[triangle[at]], column, row)
    return result


def depth_plane_table(plane: np.ndarray) -> np.ndarray:
    """(3, T) float64: the depth planes (T, 3) float32 of :func:`fragment_depth` as rows
    (a0, dzdx, dzdy), exact float64 copies, made once per frame for :func:`table_fragment_depth`."""
    return np.asarray(plane, dtype=np.float64).T.copy()


def _float32_quantum(values: np.ndarray) -> np.ndarray:
    """The spacing of the float32 grid each float32 value (held as float64) lies on: 2^(e - 23)
    for 2^e <= |x| < 2^(e + 1), 2^-149 for subnormals; +inf for 0 (a multiple of everything).
    From the float32's exponent field E: 2^(max(E, 1) - 150), built as a float64's bits (no
    frexp / ldexp). Non-finite values give some power of two (their planes are never exact)."""
    exponent = (np.asarray(values, dtype=np.float32).view(np.uint32) >> 23) & 0xFF  # biased, 0 for subnormals
    np.maximum(exponent, 1, out=exponent)
    bits = exponent.astype(np.int64)
    bits += 1023 - 150  # the float64 exponent of 2^(E - 150)
    bits <<= 52
    quantum = bits.view(np.float64)
    quantum[values == 0] = np.inf
    return quantum


def exact_depth_sums(table: np.ndarray) -> np.ndarray:
    """(T,) bool: the triangles whose float64 sums in :func:`fragment_depth` are exact at every
    pixel (i, j < :data:`~softraster.conventions.MAX_SIDE`), so that rounding each sum once to
    float32 is the fused multiply-add, with no double rounding to repair (:func:`table_fragment_depth`).

    table: :func:`depth_plane_table`. The sum ``dzdx i + a0`` is a multiple of
    u = min(quantum(dzdx), quantum(a0)) and at most B = |a0| + |dzdx| i_max in magnitude, so it is
    exact in float64 when B <= 2^52 u (margin included); its float32 rounding is a multiple of u
    too, and so ``dzdy j + inner`` is exact when |dzdy| j_max + B <= 2^52 min(quantum(dzdy), u).
    Non-finite planes, and bounds that could overflow float32, are never exact."""
    a0, dzdx, dzdy = table
    largest = float(MAX_SIDE - 1)
    inner_quantum = np.minimum(_float32_quantum(a0), _float32_quantum(dzdx))
    with np.errstate(over="ignore", invalid="ignore"):
        inner_bound = (np.abs(a0) + np.abs(dzdx) * largest) * (1.0 + 2.0 ** -40)
        outer_quantum = np.minimum(_float32_quantum(dzdy), inner_quantum)
        outer_bound = (np.abs(dzdy) * largest + inner_bound * (1.0 + 2.0 ** -20)) * (1.0 + 2.0 ** -40)
        return (np.isfinite(table).all(axis=0) & (outer_bound < 2.0 ** 100)
                & (inner_bound <= 2.0 ** 52 * inner_quantum) & (outer_bound <= 2.0 ** 52 * outer_quantum))


def table_fragment_depth(table: np.ndarray, triangle: np.ndarray, column: np.ndarray, row: np.ndarray,
                         exact: bool = False) -> np.ndarray:
    """:func:`fragment_depth` of fragments of triangles ``triangle`` (N,) int64 with the planes of
    :func:`depth_plane_table`: the same numbers (the same fused multiply-adds, fma32's rounding),
    with one gather and no float32 -> float64 conversions per fragment. ``exact``: every one of
    these triangles is in :func:`exact_depth_sums`, so each float64 sum is rounded once to float32
    without fma32's test for double roundings (the same result)."""
    gathered = np.take(table, triangle, axis=1)  # (3, N): a0, dzdx, dzdy
    gathered[1] *= column  # exact products (float32 times an integer below 2^24)
    if exact:
        gathered[1] += gathered[0]
        gathered[0] = gathered[1].astype(np.float32)  # fma(dzdx, i, a0), held as float64
        gathered[2] *= row
        gathered[2] += gathered[0]
        depth = gathered[2].astype(np.float32)  # fma(dzdy, j, inner)
    else:
        gathered[0] = fused_round(gathered[1], gathered[0])  # fma(dzdx, i, a0)
        gathered[2] *= row
        depth = fused_round(gathered[2], gathered[0])  # fma(dzdy, j, inner)
    return clamp_depth(depth, out=depth)  # NaN stays NaN


def original_barycentrics(perspective_bary: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Map barycentrics of a clipped piece to its original face.

    perspective_bary (N, 3) float64, weights (N, 3, 3) float64 (corner k's weights of the
    original vertices) -> (N, 3) float64, ``(l_0 w_0 + l_1 w_1) + l_2 w_2``, every product and sum
    rounded once (no fused multiply-add, whatever the CPU: einsum's kernels may fuse; its
    numbers, where it does not, up to the sign of a zero sum, which :func:`no_negative_zeros` drops).
    The result is stored component-major (``result.T`` C-contiguous):
    :func:`original_barycentric_rows` of the transposed inputs.
    """
    lam = np.asarray(perspective_bary, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    return original_barycentric_rows(lam.T, np.moveaxis(weights, 0, -1)).T


def original_barycentric_rows(perspective_rows: np.ndarray, weight_rows: np.ndarray) -> np.ndarray:
    """:func:`original_barycentrics` component-major, the same numbers: perspective_rows (3, N)
    float64 (row k: lambda_k), weight_rows (3, 3, N) float64 (``[k, v]``: corner k's weight of the
    face's vertex v) -> (3, N) float64, row v = ``(l_0 w_0v + l_1 w_1v) + l_2 w_2v``."""
    result = np.multiply(perspective_rows[0], weight_rows[0])  # (3, N): corner 0's share of each vertex
    result += np.multiply(perspective_rows[1], weight_rows[1])
    result += np.multiply(perspective_rows[2], weight_rows[2])
    return result


def no_negative_zeros(values: np.ndarray) -> np.ndarray:
    """``values + 0.0`` in place (-0.0 + 0.0 = +0.0): the barycentrics softraster returns have
    no negative zeros, clipped or not. values (N, 3) float64, modified and returned."""
    values += 0.0
    return values


def interpolate_attribute(bary: np.ndarray, corner_values: np.ndarray, dtype=np.float64) -> np.ndarray:
    """sum_k bary_k value_k, as ``(b_0 v_0 + b_1 v_1) + b_2 v_2``, in ``dtype`` (float64, or
    float32 as GLSL interpolates; bary and the corner values are rounded to it first). bary
    (N, 3), corner_values (N, 3, C) -> (N, C) of ``dtype``, stored component-major (``result.T``
    C-contiguous)."""
    weights = [np.ascontiguousarray(bary[:, k], dtype=dtype) for k in range(3)]
    corner_values = np.asarray(corner_values, dtype=dtype)
    result = np.empty((corner_values.shape[2], bary.shape[0]), dtype)
    term = np.empty(bary.shape[0], dtype)
    for c in range(corner_values.shape[2]):  # whole components (C is 3 or 4), in place
        np.multiply(weights[0], corner_values[:, 0, c], out=result[c])
        result[c] += np.multiply(weights[1], corner_values[:, 1, c], out=term)
        result[c] += np.multiply(weights[2], corner_values[:, 2, c], out=term)
    return result.T
