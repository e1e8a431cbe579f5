"""Stage 5, interpolation of depth and barycentrics at covered pixel centres.

* Depth is interpolated linearly in window space (GL's gl_FragCoord.z): ``z = sum_k b_k z_k``
  with the screen-space barycentrics b_k, evaluated as llvmpipe does, as the float32 plane
  ``a0 + dzdx i + dzdy j`` of :func:`softraster.triangle_setup.depth_plane` with fused
  multiply-adds, then clamped to the depth range.
* Screen-space barycentrics for attributes come from the unsnapped window positions (the
  snapped ones decide coverage only), in float64.
* Every other attribute is interpolated perspective-correct (GLSL ``smooth``):
  ``lambda_k = (b_k / w_k) / sum_j (b_j / w_j)``.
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


def screen_barycentrics(window_xy: np.ndarray, column: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Barycentrics, linear in window space, of pixel centres (i + 0.5, j + 0.5).

    window_xy (N, 3, 2) float (corner window x, y), column i (N,), row j (N,) -> b (N, 3) float64,
    b_k = area(p, v[k+1], v[k+2]) / area(v0, v1, v2); b is stored component-major (``b.T``
    C-contiguous), as the per-triangle arrays of the setup.
    """
    px = column + PIXEL_CENTER
    py = row + PIXEL_CENTER
    x = [window_xy[:, k, 0] - px for k in range(3)]  # corners relative to p, float64
    y = [window_xy[:, k, 1] - py for k in range(3)]
    sub_areas = np.empty((3, px.shape[0]))
    total = sub_area_rows(x, y, sub_areas, px)  # px is no longer needed: scratch
    with np.errstate(divide="ignore", invalid="ignore"):
        sub_areas /= total
    return sub_areas.T


def sub_area_rows(x, y, out: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """The numerators of :func:`screen_barycentrics`, in place: ``out[k]`` = twice the signed area
    of (p, v[k+1], v[k+2]) = ``x[a] y[b] - y[a] x[b]`` (a, b = k+1, k+2 mod 3) from the corners
    relative to p, x and y three (N,) float64 rows each; returns their sum ``(s0 + s1) + s2``,
    written into ``scratch`` (N,), which is also used for the products. out (3, N) float64."""
    for k in range(3):
        a, b = (k + 1) % 3, (k + 2) % 3
        np.multiply(x[a], y[b], out=out[k])
        out[k] -= np.multiply(y[a], x[b], out=scratch)
    total = np.add(out[0], out[1], out=scratch)
    total += out[2]
    return total


def fragment_depth(plane: np.ndarray, column: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Window depth at pixel centres: plane (N, 3) float32 (a0, dzdx, dzdy), column i (N,),
    row j (N,) -> (N,) float32, ``fma(dzdy, j, fma(dzdx, i, a0))`` clamped to the depth range."""
    inner = fma32(plane[:, 1], column, plane[:, 0])  # integer pixel indices: exact as floats
    depth = fma32(plane[:, 2], row, inner)
    return np.clip(depth, np.float32(DEPTH_RANGE[0]), np.float32(DEPTH_RANGE[1]))  # NaN stays NaN


def depth_plane_table(plane: np.ndarray) -> np.ndarray:
    """(3, T) float64: the depth planes (T, 3) float32 of :func:`fragment_depth` as rows
    (a0, dzdx, dzdy), exact float64 copies, made once per frame for :func:`table_fragment_depth`."""
    return np.asarray(plane, dtype=np.float64).T.copy()


def _float32_quantum(values: np.ndarray) -> np.ndarray:
    """The spacing of the float32 grid each float32 value (held as float64) lies on: 2^(e - 23)
    for 2^e <= |x| < 2^(e + 1), 2^-149 for subnormals; +inf for 0 (a multiple of everything)."""
    _, exponent = np.frexp(values)
    quantum = np.ldexp(1.0, np.maximum(exponent - 24, -149))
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
    return np.clip(depth, np.float32(DEPTH_RANGE[0]), np.float32(DEPTH_RANGE[1]), out=depth)  # NaN stays NaN


def perspective_barycentrics(screen_bary: np.ndarray, inv_w: np.ndarray) -> np.ndarray:
    """lambda_k = (b_k / w_k) / sum_j (b_j / w_j). screen_bary (N, 3), inv_w (N, 3) -> (N, 3) float64
    (in the layout of the inputs)."""
    weighted = screen_bary * inv_w
    total = weighted[:, 0] + weighted[:, 1]
    total += weighted[:, 2]
    weighted /= total[:, None]  # in place: the same quotients
    return weighted


def original_barycentrics(perspective_bary: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Map barycentrics of a clipped piece to its original face.

    perspective_bary (N, 3) float64, weights (N, 3, 3) float64 (corner k's weights of the
    original vertices) -> (N, 3) float64, ``(l_0 w_0 + l_1 w_1) + l_2 w_2``, every product and sum
    rounded once (no fused multiply-add, whatever the CPU: einsum's kernels may fuse; its
    numbers, where it does not, up to the sign of a zero sum, which :func:`no_negative_zeros` drops).
    """
    lam = np.asarray(perspective_bary, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    result = lam[:, 0, None] * weights[:, 0]
    result += lam[:, 1, None] * weights[:, 1]
    result += lam[:, 2, None] * weights[:, 2]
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
