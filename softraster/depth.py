"""Depth of a point, through the perspective matrix and back (the report's Z- and Z'-buffers),
and how precisely each depth-buffer format stores it.

Distances are positive, ``d = -z_eye``; window depth is affine in 1/d, ``depth = a + b / d``
(the derivation is in :mod:`softraster.depth_mapping`, which holds the equations).

Contents (docs/depth.md has the derivations and the numbers for near 1.5, far 20):

* from :mod:`softraster.depth_mapping` (re-exported here, so ``softraster.depth.linearize``
  is the same function), the mappings and their exact inverses, vectorised: :func:`window_depth` / :func:`linearize`
  (the report's), :func:`window_depth_infinite` / :func:`linearize_infinite` (far plane at
  infinity), :func:`window_depth_orthographic` / :func:`linearize_orthographic` (glOrtho, linear
  depth), :func:`reversed_window_depth` / :func:`linearize_reversed` (reversed Z);
  :func:`to_depth` / :func:`to_distance` pick one by ``projection``;
* their derivatives :func:`depth_derivative` (d depth / d distance) and
  :func:`distance_derivative` (d distance / d depth);
* storage models :func:`encode`, :func:`decode`, :func:`quantize` for the formats of
  :data:`FORMATS` and the spacing :func:`quantum` of their representable values;
* :func:`resolution` (the smallest distance step a format tells apart at a distance),
  :func:`storage_error`, :func:`depth_share`, :func:`range_share`, :func:`limit_distance` and
  :func:`precision_summary`, which put numbers on the report's claims;
* :func:`roundtrip_bound`, the stated error bound of ``linearize(window_depth(d))``;
* helpers for the report's errata: :func:`depth_coefficients`, :func:`report_printed_matrix`,
  :func:`frustum_extent`, :func:`z_prime`, :func:`z_prime_range`.

Arithmetic: every mapping and derivative computes in float32 when its array argument is
float32 (as a GLSL shader would, with near and far rounded to float32 first) and in float64
otherwise (Python numbers, ints and float64 arrays); the result has that dtype and the
argument's shape. The storage models and the resolution analysis always compute in float64,
which holds every unorm16/unorm24/float32 value exactly.
"""

from __future__ import annotations

import math

import numpy as np

from .conventions import checked_number
from .depth_mapping import (
    PROJECTIONS,
    PROJECTION_FUNCTIONS,
    checked_planes,
    checked_projection,
    depth_array,
    depth_coefficients,
    depth_derivative,
    distance_derivative,
    eye_distance,
    finite_number,
    first_bad,
    linearize,
    linearize_derivative,
    linearize_infinite,
    linearize_infinite_derivative,
    linearize_orthographic,
    linearize_orthographic_derivative,
    linearize_reversed,
    perspective_infinite,
    perspective_reversed,
    reversed_window_depth,
    to_depth,
    to_distance,
    validate_planes,
    window_depth,
    window_depth_derivative,
    window_depth_infinite,
    window_depth_infinite_derivative,
    window_depth_orthographic,
    window_depth_orthographic_derivative,
)
from .errors import ParameterError
from .transforms import COORDINATE_MAX, NEAR_MIN, validate_projection

#: Storage formats of :func:`encode` / :func:`quantize` / :func:`resolution`.
#: ``unorm16`` and ``unorm24`` are GL_DEPTH_COMPONENT16 / 24 (24 is the usual window depth
#: buffer); ``float32`` is GL_DEPTH_COMPONENT32F; ``reversed_float32`` is the reversed-Z float
#: buffer (it stores ``1 - depth``); ``unorm8`` is not a depth buffer but the 8-bit gray of a
#: PNG or a screen, which is what the report's Fig. 7 and 8 show.
FORMATS = ("unorm8", "unorm16", "unorm24", "float32", "reversed_float32")

#: The depth buffer formats (FORMATS without the 8-bit display).
BUFFER_FORMATS = ("unorm16", "unorm24", "float32", "reversed_float32")

_UNORM_BITS = {"unorm8": 8, "unorm16": 16, "unorm24": 24}

#: Unit roundoff u = 2^-p of float32 (p = 24) and float64 (p = 53).
UNIT_ROUNDOFF = {np.dtype(np.float32): 2.0**-24, np.dtype(np.float64): 2.0**-53}

def _unit_roundoff(dtype) -> float:
    """u of ``dtype`` (float32 or float64, as :data:`UNIT_ROUNDOFF`), else ParameterError."""
    try:
        key = np.dtype(dtype)
    except TypeError:
        key = None
    if key not in UNIT_ROUNDOFF:
        raise ParameterError("dtype", "float32 or float64", dtype)
    return UNIT_ROUNDOFF[key]


#: Constant K of :func:`roundtrip_bound`.
ROUNDTRIP_K = 4.0



# --------------------------------------------------------------------------- validation

#: The distances the precision analysis takes for near and far: [ANALYSIS_MIN, ANALYSIS_MAX]
#: (near may also be 0 for "orthographic"). The float32 pipeline's depth arithmetic (the table's
#: "depth f32" / "lin f32" columns: n f, (f - n) d) must neither overflow nor vanish in float32:
#: products up to 1e36 and down to 1e-36 stay inside its range (1.2e-38 .. 3.4e38).
ANALYSIS_MIN, ANALYSIS_MAX = NEAR_MIN, COORDINATE_MAX  # the camera's own bounds (softraster.transforms)

#: The ratio far / near the analysis takes (perspective and infinite): at most MAX_FAR_NEAR,
#: because the float64 inverse of the depth mapping errs by about 4 u far / near relative
#: (:func:`roundtrip_bound`, u = 2^-53): 4.4e-4 at 1e12, and it is infinite from about 1e16 (f + n
#: and f - n round to the same float64). At least MIN_FAR_NEAR, so that float32 tells near and
#: far apart by 8 or more of its steps (its relative spacing is at most 2^-23 = 1.2e-7).
MAX_FAR_NEAR, MIN_FAR_NEAR = 1e12, 1.000001

#: :data:`MAX_FAR_NEAR` etc. as the messages print them.
_DOMAIN = "far/near between 1.000001 and 1e12"


def analysis_planes(near, far, projection: str = "perspective", names=("near", "far")) -> tuple[float, float]:
    """(near, far) as floats for the precision analysis (:func:`resolution`, :func:`storage_error`,
    :func:`limit_distance`, :func:`precision_summary`, ``softraster depth``), or a ParameterError
    naming ``names[0]`` / ``names[1]`` (the API's ``near`` / ``far``, the CLI's ``--near`` /
    ``--far``) and the domain: both finite distances in [1e-18, 1e18] (:data:`ANALYSIS_MIN`,
    :data:`ANALYSIS_MAX`; near may be 0 for orthographic), far / near between 1.000001 and 1e12
    (:data:`MIN_FAR_NEAR`, :data:`MAX_FAR_NEAR`; orthographic: only far >= 1.000001 near).
    Inside it every analysis function returns finite numbers without a numpy warning (tested by
    hypothesis), except where the format itself runs out (a bucket of the infinite projection
    that reaches depth 1, the float32 linearization of a depth that rounded to 1: inf)."""
    near_name, far_name = names
    projection = checked_projection(projection)
    orthographic = projection == "orthographic"
    n, f = finite_number(near_name, near), finite_number(far_name, far)
    magnitudes = "[1e-18, 1e18] (the float32 depth arithmetic holds them)"
    if n < 0.0 or (n == 0.0 and not orthographic):
        raise ParameterError(near_name, "a distance >= 0" if orthographic else "a positive distance (near > 0)", near)
    if not (ANALYSIS_MIN <= n <= ANALYSIS_MAX or (orthographic and n == 0.0)):
        raise ParameterError(near_name, f"a distance in {magnitudes}" + (" or 0" if orthographic else ""), near)
    if f <= n:
        raise ParameterError(far_name, f"a distance greater than {near_name} = {n:g}", far)
    if not ANALYSIS_MIN <= f <= ANALYSIS_MAX:
        raise ParameterError(far_name, f"a distance in {magnitudes}", far)
    if f < n * MIN_FAR_NEAR or (not orthographic and f > n * MAX_FAR_NEAR):
        span = (f"at least {n * MIN_FAR_NEAR:.7g} (float32 must tell it from {near_name} = {n:g})" if orthographic
                else f"a distance from {n * MIN_FAR_NEAR:.7g} to {n * MAX_FAR_NEAR:g} ({_DOMAIN}: the float32 "
                f"pipeline tells them apart, the float64 analysis stays within 1e-3)")
        raise ParameterError(far_name, span, far)
    return n, f


def _format(fmt: str) -> str:
    if fmt not in FORMATS:
        raise ParameterError("fmt", f"one of {', '.join(FORMATS)}", fmt)
    return fmt


# --------------------------------------------------------------------------- storage


#: ``arithmetic`` of :func:`encode`: "exact" rounds depth * (2^N - 1) to the nearest integer
#: exactly; "float32" first rounds the product to float32, as Mesa's llvmpipe does (measured:
#: tests/test_depth_gl.py). The two differ by one code, the float32 one lower, where the exact
#: fraction is just above one half (8.1 % of the pixels of that test).
ARITHMETICS = ("exact", "float32")


def encode(depth, fmt: str, arithmetic: str = "exact") -> np.ndarray:
    """What a buffer of format ``fmt`` stores for window ``depth`` (clamped to [0, 1] first, as GL does).

    * ``unorm8/16/24``: the code ``round(depth * (2^N - 1))`` (GL's float-to-unorm conversion,
      round to nearest; ties to even), uint32. With ``arithmetic="float32"`` the product is
      formed in float32 first: ``rint(float32(float32(depth) * float32(2^N - 1)))``, which is
      what llvmpipe (Mesa 22.3) stores in a DEPTH_COMPONENT24 buffer, bit for bit. GL allows
      either ("one of the two closest integers, rounding to nearest preferred"). The float
      formats ignore ``arithmetic``.
    * ``float32``: float32(depth), round to nearest.
    * ``reversed_float32``: float32(1 - depth), with ``1 - depth`` formed in float64. A real
      reversed-Z pipeline computes the reversed value directly (:func:`reversed_window_depth`),
      which :func:`resolution` and :func:`storage_error` do.

    depth: scalar or array, any float dtype (float64 arithmetic). Returns the same shape.
    """
    fmt = _format(fmt)
    if arithmetic not in ARITHMETICS:
        raise ParameterError("arithmetic", "'exact' or 'float32'", arithmetic)
    z, _ = depth_array("depth", depth)
    z = np.clip(z.astype(np.float64), 0.0, 1.0)
    if fmt in _UNORM_BITS:
        scale = float(2 ** _UNORM_BITS[fmt] - 1)
        if arithmetic == "float32":
            product = z.astype(np.float32) * np.float32(scale)
            return np.rint(product.astype(np.float64)).astype(np.uint32)
        return np.rint(z * scale).astype(np.uint32)
    if fmt == "float32":
        return z.astype(np.float32)
    return (1.0 - z).astype(np.float32)


def decode(stored, fmt: str) -> np.ndarray:
    """The window depth (float64, same shape) a stored value of format ``fmt`` stands for.

    unorm: code / (2^N - 1); float32: the value; reversed_float32: 1 - value.
    """
    fmt = _format(fmt)
    stored = np.asarray(stored)
    if stored.dtype.kind not in "iuf" or stored.dtype == np.bool_:
        raise ParameterError("stored", "numbers", stored.dtype)
    if fmt in _UNORM_BITS:
        top = 2 ** _UNORM_BITS[fmt] - 1
        codes = stored.astype(np.float64)
        bad = ~np.isfinite(codes) | (codes < 0) | (codes > top) | (codes != np.rint(codes))
        if np.any(bad):
            raise ParameterError("stored", f"{fmt} codes, integers in [0, {top}]", first_bad(codes, bad))
        return codes / float(top)
    if fmt == "float32":
        return stored.astype(np.float32).astype(np.float64)
    return 1.0 - stored.astype(np.float32).astype(np.float64)


def quantize(depth, fmt: str, arithmetic: str = "exact") -> np.ndarray:
    """``decode(encode(depth, fmt, arithmetic), fmt)``: the window depth a buffer of ``fmt`` gives back, float64.

    For unorm24: round(d * (2^24 - 1)) / (2^24 - 1), steps of exactly 1 / (2^24 - 1).
    """
    return decode(encode(depth, fmt, arithmetic), fmt)


def quantum(depth, fmt: str) -> np.ndarray:
    """Spacing of the representable values of ``fmt`` at window ``depth``, float64, same shape.

    unorm: 1 / (2^N - 1) everywhere. float32: the float32 ulp at the stored value (the gap to
    the next float32 away from zero, ``np.spacing``). reversed_float32: the float32 ulp at
    ``1 - depth``.
    """
    fmt = _format(fmt)
    z, _ = depth_array("depth", depth)
    z = np.clip(z.astype(np.float64), 0.0, 1.0)
    return _spacing(1.0 - z if fmt == "reversed_float32" else z, fmt)[()]


def _spacing(s: np.ndarray, fmt: str) -> np.ndarray:
    """Spacing of representable values at the exact stored value s (float64, s's shape)."""
    if fmt in _UNORM_BITS:
        return np.full(np.shape(s), 1.0 / float(2 ** _UNORM_BITS[fmt] - 1))
    stored = np.clip(s, 0.0, 1.0).astype(np.float32)
    return np.abs(np.spacing(stored)).astype(np.float64)


def _stored_value(d: np.ndarray, n: float, f: float, fmt: str, projection: str) -> np.ndarray:
    """Exact (float64) value that format ``fmt`` rounds: window depth, or 1 - depth for reversed."""
    if fmt != "reversed_float32":
        return to_depth(d, n, f, projection)
    if projection == "orthographic":
        return (f - d) / (f - n)
    return reversed_window_depth(d, n, f, infinite=projection == "infinite")


def _distance_of_stored(s: np.ndarray, n: float, f: float, fmt: str, projection: str) -> np.ndarray:
    """Inverse of :func:`_stored_value` in float64, exact formulas (no cancellation at r -> 0)."""
    if fmt != "reversed_float32":
        return to_distance(s, n, f, projection)
    if projection == "orthographic":
        return f - s * (f - n)
    return linearize_reversed(s, n, f, infinite=projection == "infinite")


def _bucket(s: np.ndarray, fmt: str) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) float64: the interval of exact values that round to the same stored value as s."""
    if fmt in _UNORM_BITS:
        scale = float(2 ** _UNORM_BITS[fmt] - 1)
        code = np.rint(np.clip(s, 0.0, 1.0) * scale)
        return (code - 0.5) / scale, (code + 0.5) / scale
    stored = np.clip(s, 0.0, 1.0).astype(np.float32)
    below = np.nextafter(stored, np.float32(-np.inf)).astype(np.float64)
    above = np.nextafter(stored, np.float32(np.inf)).astype(np.float64)
    stored = stored.astype(np.float64)
    return (below + stored) / 2.0, (stored + above) / 2.0


def _distance_width(lo: np.ndarray, hi: np.ndarray, n: float, f: float, fmt: str, projection: str) -> np.ndarray:
    """|distance(hi) - distance(lo)| without cancellation: affine-in-1/d maps give
    Δd = Δs d(lo) d(hi) / |b| exactly; linear (orthographic) maps give Δs (f - n)."""
    if projection == "orthographic":
        return (hi - lo) * (f - n)
    b = n if projection == "infinite" else n * f / (f - n)
    with np.errstate(divide="ignore", invalid="ignore"):
        d_lo = _distance_of_stored(lo, n, f, fmt, projection)
        d_hi = _distance_of_stored(hi, n, f, fmt, projection)
        width = (hi - lo) * d_lo * d_hi / b
        # a bucket that reaches depth 1 of the infinite projection (or r = 0) spans infinity
        return np.where((d_lo > 0) & (d_hi > 0) & np.isfinite(d_lo) & np.isfinite(d_hi), np.abs(width), np.inf)


def resolution(distance, near: float, far: float, fmt: str, projection: str = "perspective", method: str = "exact"):
    """The smallest distance step format ``fmt`` tells apart at ``distance``, float64, same shape.

    method="exact": the width of the interval of distances whose stored value (round to
    nearest) equals the one stored for ``distance``; two points closer than this may store
    the same value, two points farther apart never do. Computed in closed form from the
    neighbouring representable values (no subtraction of nearly equal distances). Only the part
    of a bucket inside the depth range [0, 1] counts: at the ends (depth 0 and 1, e.g. near and
    far of the perspective projection) half of the bucket holds no distance of [near, far], and
    the width is that of the other half (unorm24 at far 20, near 1.5: 7.35e-6, not 1.47e-5).
    method="analytic": quantum(stored value) * |d distance / d stored value| at ``distance``
    (first order; agrees with "exact" to a relative 1e-5 or better except where the
    float32 spacing changes, at powers of two, where it may differ by a factor up to 2).
    """
    d, n, f, fmt, projection, s = _stored(distance, near, far, fmt, projection)
    if method == "exact":
        lo, hi = _bucket(s, fmt)
        # stored values lie in [0, 1]: at the two ends only the half of the bucket inside counts
        lo, hi = np.maximum(lo, 0.0), np.minimum(hi, 1.0)
        return _distance_width(lo, hi, n, f, fmt, projection)[()]
    if method == "analytic":
        q = _spacing(s, fmt)
        return (q / np.abs(depth_derivative(d, n, f, projection)))[()]
    raise ParameterError("method", "'exact' or 'analytic'", method)


def _stored(distance, near, far, fmt, projection):
    """Validated (distance float64, n, f, fmt, projection) and the value ``fmt`` stores for it."""
    n, f = analysis_planes(near, far, projection)
    fmt = _format(fmt)
    d, _ = depth_array("distance", distance, positive=projection != "orthographic")
    d = d.astype(np.float64)
    return d, n, f, fmt, projection, _stored_value(d, n, f, fmt, projection)


def storage_error(distance, near: float, far: float, fmt: str, projection: str = "perspective"):
    """Signed error (float64, same shape) of the distance read back from a ``fmt`` buffer.

    distance(stored value) - distance, with the exact depth rounded once to ``fmt`` and both
    mappings evaluated exactly in float64: the error the storage alone causes. Divide by
    ``distance`` for the relative error.
    """
    d, n, f, fmt, projection, s = _stored(distance, near, far, fmt, projection)
    if fmt == "reversed_float32":
        stored = np.clip(s, 0.0, 1.0).astype(np.float32).astype(np.float64)
    else:
        stored = quantize(s, fmt)
    return (_distance_of_stored(stored, n, f, fmt, projection) - d)[()]


# --------------------------------------------------------------------------- quantified claims


def depth_share(d0, d1, near: float, far: float, projection: str = "perspective"):
    """Share of the [0, 1] depth range spent on the distances between d0 and d1 (float64).

    |depth(d1) - depth(d0)|; d0, d1 broadcast together.
    """
    near, far = analysis_planes(near, far, projection)
    z0 = to_depth(np.asarray(d0, dtype=np.float64), near, far, projection)
    z1 = to_depth(np.asarray(d1, dtype=np.float64), near, far, projection)
    return np.abs(z1 - z0)[()]


def range_share(fraction, near: float, far: float, projection: str = "perspective"):
    """Share of the depth range used by the first ``fraction`` (0..1) of the distance range [near, far].

    = window depth at near + fraction (far - near). Perspective, near 1.5, far 20, fraction 0.1: 0.597.
    """
    frac, _ = depth_array("fraction", fraction)
    frac = frac.astype(np.float64)
    if np.any((frac < 0) | (frac > 1)):
        raise ParameterError("fraction", "values in [0, 1]", first_bad(frac, (frac < 0) | (frac > 1)))
    n, f = analysis_planes(near, far, projection)
    return depth_share(n, n + frac * (f - n), n, f, projection)


#: The most grid points :func:`limit_distance` takes (8 MB of float64 a grid; the bisection refines it).
LIMIT_SAMPLES_MAX = 1 << 20


def limit_distance(step: float, near: float, far: float, fmt: str, projection: str = "perspective",
                   method: str = "exact", samples: int = 4097) -> float:
    """The nearest distance in [near, far] beyond which ``fmt`` can no longer tell ``step`` apart.

    The smallest d with resolution(d) > step, or ``math.inf`` when the resolution stays within
    ``step`` over all of [near, far] (then, for unorm formats, the distance where it would
    cross, sqrt(step |b| / q), is beyond far). Found on a geometric grid of ``samples`` points
    and refined by bisection to a relative 1e-12.
    """
    step = finite_number("step", step)
    if step <= 0:
        raise ParameterError("step", "a positive distance", step)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or not 2 <= samples <= LIMIT_SAMPLES_MAX:
        raise ParameterError("samples", f"a whole number of grid points from 2 to {LIMIT_SAMPLES_MAX:,}", samples)
    n, f = analysis_planes(near, far, projection)
    grid = np.geomspace(n, f, samples) if n > 0 else np.linspace(n, f, samples)
    worse = resolution(grid, n, f, fmt, projection, method) > step
    if not np.any(worse):
        return math.inf
    first = int(np.argmax(worse))
    if first == 0:
        return n
    lo, hi = float(grid[first - 1]), float(grid[first])
    while hi - lo > 1e-12 * hi:
        mid = 0.5 * (lo + hi)
        if resolution(mid, n, f, fmt, projection, method) > step:
            hi = mid
        else:
            lo = mid
    return hi


def unorm_crossing_distance(step: float, near: float, far: float, fmt: str) -> float:
    """Perspective, unorm ``fmt``: the distance sqrt(step |b| (2^N - 1)) where the analytic
    resolution q d^2 / |b| reaches ``step`` (may lie beyond far: the projection's curve extended)."""
    fmt = _format(fmt)
    if fmt not in _UNORM_BITS:
        raise ParameterError("fmt", f"one of {', '.join(_UNORM_BITS)}", fmt)
    step = finite_number("step", step)
    _, b = depth_coefficients(*analysis_planes(near, far))
    return math.sqrt(step * abs(b) * float(2 ** _UNORM_BITS[fmt] - 1))


def precision_summary(near: float, far: float, fraction: float = 0.1, step: float = 0.01,
                      formats=FORMATS, projection: str = "perspective") -> dict:
    """The numbers behind the report's claim that depth "creates very little distinction"
    (docs/depth.md). A JSON-ready dict:

    * ``share_first_fraction``: share of [0, 1] used by the first ``fraction`` of [near, far];
    * ``share_last_half``: share used by the farther half of [near, far];
    * ``distance_at_half_depth``: the distance whose window depth is 0.5, and its
      ``fraction_at_half_depth`` of the distance range;
    * ``slope_near`` / ``slope_far``: d depth / d distance at near and far (per unit distance),
      and their ratio (f/n)^2 for perspective;
    * per format: resolution (exact) at near and far, max storage error over [near, far]
      (1025 geometric samples), the ``limit_distance`` for ``step`` (None = never within
      [near, far]) and, for unorm, the codes spent on the first ``fraction`` (how many: codes 0 to
      the code of its far end, ``codes_first_fraction``, of ``codes_total`` = 2^b).
    """
    n, f = analysis_planes(near, far, projection)
    fraction, step = finite_number("fraction", fraction), finite_number("step", step)  # numbers, before float()
    summary = {
        "near": n, "far": f, "projection": projection, "fraction": float(fraction), "step": float(step),
        "share_first_fraction": float(range_share(fraction, n, f, projection)),
        "share_last_half": float(1.0 - range_share(0.5, n, f, projection)),
    }
    half = float(to_distance(0.5, n, f, projection))
    summary["distance_at_half_depth"] = half
    summary["fraction_at_half_depth"] = (half - n) / (f - n)
    slope_near = float(depth_derivative(n, n, f, projection)) if n > 0 else float(1.0 / (f - n))
    slope_far = float(depth_derivative(f, n, f, projection))
    summary.update(slope_near=slope_near, slope_far=slope_far, slope_ratio=slope_near / slope_far)
    grid = np.geomspace(n, f, 1025) if n > 0 else np.linspace(n, f, 1025)
    per_format = {}
    for fmt in formats:
        error = np.abs(storage_error(grid, n, f, fmt, projection))
        entry = {
            "resolution_near": float(resolution(n, n, f, fmt, projection)),
            "resolution_far": float(resolution(f, n, f, fmt, projection)),
            "max_abs_error": float(np.max(error)),
            "max_rel_error": float(np.max(error / np.maximum(grid, 1e-300))),
        }
        limit = limit_distance(step, n, f, fmt, projection)
        entry["limit_distance"] = None if math.isinf(limit) else limit
        if fmt in _UNORM_BITS:
            codes = float(2 ** _UNORM_BITS[fmt] - 1)
            # codes 0 .. rint(share (2^b - 1)) hold the first fraction's depths: how many codes that is
            entry["codes_first_fraction"] = int(round(summary["share_first_fraction"] * codes)) + 1
            entry["codes_total"] = int(codes) + 1
            if projection == "perspective":
                entry["crossing_distance"] = unorm_crossing_distance(step, n, f, fmt)
        per_format[fmt] = entry
    summary["formats"] = per_format
    return summary


# --------------------------------------------------------------------------- round-trip bound


def roundtrip_bound(distance, near: float, far: float, dtype=np.float64):
    """Stated bound on |linearize(window_depth(d)) - d| / d when both run in ``dtype``:

        K u (1 + d (f + n) / (n f)),   K = 4,  u = 2^-24 (float32) or 2^-53 (float64).

    Why: window_depth's z_ndc carries an absolute rounding error of a few u (f+n)/(f-n);
    linearize's denominator f + n - z_n (f - n) = 2nf/d then has an absolute error of a few
    u (f + n), relative u d (f + n) / (2 n f) -- the cancellation grows with d. The constant K is
    measured with a margin (tests/test_depth.py checks it by hypothesis over many (near, far)).
    Returns float64, the shape of ``distance``. near, far: the analysis's domain (:func:`analysis_planes`).
    """
    n, f = analysis_planes(near, far)
    d, _ = depth_array("distance", distance, positive=True)
    u = _unit_roundoff(dtype)
    return (ROUNDTRIP_K * u * (1.0 + d.astype(np.float64) * (f + n) / (n * f)))[()]


#: Constant K' of :func:`depth_roundtrip_bound`.
DEPTH_ROUNDTRIP_K = 8.0


def depth_roundtrip_bound(near: float, far: float, dtype=np.float64) -> float:
    """Stated bound on |window_depth(linearize(z)) - z| (absolute, z in [0, 1]) in ``dtype``:
    K' u (f + n) / (f - n), K' = 8 (measured worst about 3.8; checked by hypothesis)."""
    n, f = analysis_planes(near, far)
    return DEPTH_ROUNDTRIP_K * _unit_roundoff(dtype) * (f + n) / (f - n)


def zprime_crossover(near: float, far: float) -> float:
    """Distance beyond which the 8-bit Z'-buffer (gray d / far, step far / 255 everywhere) tells
    distances apart better than the 8-bit Z-buffer (step d^2 / (255 |b|)): sqrt(far |b|) =
    far sqrt(n / (f - n)). Closer than this the raw Z-buffer image is the finer one. Near 1.5,
    far 20: 5.695."""
    _, b = depth_coefficients(*analysis_planes(near, far))
    return math.sqrt(float(far) * abs(b))


# --------------------------------------------------------------------------- errata helpers


def report_printed_matrix(fov_deg: float, aspect: float, near: float, far: float,
                          u_x: float = 1.0, f_x: float = 0.0, f_y: float = 0.0) -> np.ndarray:
    """The perspective matrix as the report prints it (erratum 1), (4, 4) float64.

    Its first row is (1, 0, 0, 0): x is not scaled by cot(fov/2) / aspect; its second row has
    ``aspect tan(fov/2) / u_x`` in the x column; its third row has undefined entries f_x, f_y
    where 0 belongs. u_x, f_x, f_y are symbols the report never defines; pass values to
    evaluate it. The z and w rows (with f_x = f_y = 0) are right, so the depth equations stand.
    """
    n, f = checked_planes(near, far)
    aspect, u_x, f_x, f_y = (finite_number(name, value) for name, value in (("aspect", aspect), ("u_x", u_x),
                                                                          ("f_x", f_x), ("f_y", f_y)))
    if u_x == 0.0:
        raise ParameterError("u_x", "a finite non-zero number (the report's x scale, which it divides by)", u_x)
    fov = checked_number("fov", fov_deg, "degrees in the open interval (0, 180)", 0.0, 180.0, above=True)
    if fov == 180.0:  # as validate_projection: tan(90 degrees) is no scale
        raise ParameterError("fov", "degrees in the open interval (0, 180)", fov_deg)
    t = math.tan(math.radians(fov) / 2.0)
    return np.array(
        [
            [1.0, 0.0, 0.0, 0.0],
            [aspect * t / u_x, 1.0 / t, 0.0, 0.0],
            [f_x, f_y, (n + f) / (n - f), 2.0 * n * f / (n - f)],
            [0.0, 0.0, -1.0, 0.0],
        ],
        dtype=np.float64,
    )


def frustum_extent(fov_y_deg: float, aspect: float, distance) -> tuple[np.ndarray, np.ndarray]:
    """(width, height) of the view volume's cross-section at ``distance`` for HMM_Perspective:
    height = 2 d tan(fov_y / 2) (fov is vertical, erratum 2), width = aspect * height.
    float64 arrays of the shape of ``distance``."""
    fov_y_deg, aspect, _, _ = validate_projection(fov_y_deg, aspect, 1.0, 2.0)
    d, _ = depth_array("distance", distance, positive=True)
    height = 2.0 * d.astype(np.float64) * math.tan(math.radians(fov_y_deg) / 2.0)
    return (aspect * height)[()], height[()]


def horizontal_fov(fov_y_deg: float, aspect: float) -> float:
    """The horizontal field of view (degrees) of HMM_Perspective(fov_y, aspect): 2 atan(aspect tan(fov_y / 2))."""
    fov_y_deg, aspect, _, _ = validate_projection(fov_y_deg, aspect, 1.0, 2.0)
    return math.degrees(2.0 * math.atan(aspect * math.tan(math.radians(fov_y_deg) / 2.0)))


def z_prime(depth, near: float, far: float):
    """The Z'-buffer's gray: linearize(depth) / far. Same shape and dtype rule as :func:`linearize`.
    near, far: the analysis's domain (:func:`analysis_planes`); float32 input may give inf where
    float32 runs out (a depth that rounded to 1 with far/near beyond about 1e7), without a warning."""
    near, far = analysis_planes(near, far)
    z, dtype = depth_array("depth", depth)
    with np.errstate(divide="ignore"):
        return linearize(z, near, far) / dtype.type(far)


def z_prime_range(near: float, far: float) -> tuple[float, float]:
    """(near / far, 1): the range of :func:`z_prime` over depth [0, 1] (erratum 3: not [0, 1])."""
    n, f = analysis_planes(near, far)
    return float(z_prime(0.0, n, f)), float(z_prime(1.0, n, f))
