"""softraster.depth: the report's depth equations, their inverses, derivatives, storage
formats and resolution, the `softraster depth` command, and the report's errata
(docs/depth.md lists each erratum with the test here that computes it)."""

from __future__ import annotations

import json
import math
import os
import pathlib
import re
import sys
import warnings
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import softraster as sr
from softraster import depth as D
from softraster.cli import main
from softraster.errors import ParameterError, SoftrasterError
from softraster.testing import running_in_ci
from softraster.transforms import perspective

N, F = 1.5, 20.0  # the report's near and far planes
Q24 = 1.0 / (2**24 - 1)
Q16 = 1.0 / (2**16 - 1)


# --------------------------------------------------------------------------- strategies

# near in [1e-3, 1e2], far / near in [1.01, 1e6], a distance inside [near, far] (log-uniform)
planes = st.tuples(
    st.floats(-3.0, 2.0), st.floats(math.log10(1.01), 6.0)
).map(lambda t: (10.0 ** t[0], 10.0 ** t[0] * 10.0 ** t[1]))


def _inside(near, far, t):
    return float(np.clip(near * (far / near) ** t, near, far))


# --------------------------------------------------------------------------- analytic values


def test_analytic_values_at_near_far_and_midpoints():
    a, b = D.depth_coefficients(N, F)
    assert a == pytest.approx(40 / 37, rel=1e-15) and b == pytest.approx(-60 / 37, rel=1e-15)
    assert D.window_depth(N, N, F) == pytest.approx(0.0, abs=1e-15)
    assert D.window_depth(F, N, F) == pytest.approx(1.0, abs=1e-15)
    # the distance midpoint lands at f / (n + f), the harmonic midpoint 2nf / (n + f) at 0.5
    middle = (N + F) / 2
    assert D.window_depth(middle, N, F) == pytest.approx(F / (N + F), rel=1e-15)  # 0.930233
    harmonic = 2 * N * F / (N + F)
    assert D.window_depth(harmonic, N, F) == pytest.approx(0.5, rel=1e-15)
    assert D.linearize(0.0, N, F) == pytest.approx(N, rel=1e-15)
    assert D.linearize(1.0, N, F) == pytest.approx(F, rel=1e-15)
    assert D.linearize(0.5, N, F) == pytest.approx(harmonic, rel=1e-15)  # 2.790698
    # infinite far plane: depth 1 - n/d; orthographic: linear
    assert D.window_depth_infinite(N, N) == 0.0 and D.window_depth_infinite(2 * N, N) == 0.5
    assert D.linearize_infinite(1.0, N) == math.inf
    assert D.window_depth_orthographic(middle, N, F) == pytest.approx(0.5, rel=1e-15)
    assert D.linearize_orthographic(0.5, N, F) == pytest.approx(middle, rel=1e-15)
    assert D.reversed_window_depth(N, N, F) == pytest.approx(1.0, rel=1e-15)
    assert D.reversed_window_depth(F, N, F) == pytest.approx(0.0, abs=1e-16)
    assert D.reversed_window_depth(4 * N, N, F, infinite=True) == 0.25


def test_window_depth_is_the_matrix_path():
    """window_depth, window_depth_infinite, window_depth_orthographic equal the matrices' clip ->
    NDC -> window path, and the reversed depth is 1 - window depth."""
    d = np.geomspace(N, F, 257)
    points = np.stack([np.zeros_like(d), np.zeros_like(d), -d, np.ones_like(d)])
    for matrix, expected in (
        (perspective(45.0, 1.5, N, F), D.window_depth(d, N, F)),
        (D.perspective_infinite(45.0, 1.5, N), D.window_depth_infinite(d, N)),
        (sr.orthographic(-1, 1, -1, 1, N, F), D.window_depth_orthographic(d, N, F)),
    ):
        clip = matrix @ points
        np.testing.assert_allclose((clip[2] / clip[3] + 1) / 2, expected, rtol=0, atol=4e-16)
    np.testing.assert_allclose(D.reversed_window_depth(d, N, F), 1 - D.window_depth(d, N, F), rtol=0, atol=4e-16)
    np.testing.assert_allclose(D.reversed_window_depth(d, N, F, infinite=True), 1 - D.window_depth_infinite(d, N),
                               rtol=0, atol=4e-16)
    # reversed Z's own matrix, with glClipControl's ZERO_TO_ONE depth = z_ndc (real GL: test_depth_gl.py)
    for infinite in (False, True):
        clip = D.perspective_reversed(45.0, 1.5, N, F, infinite=infinite) @ points
        np.testing.assert_allclose(clip[2] / clip[3], D.reversed_window_depth(d, N, F, infinite=infinite),
                                   rtol=0, atol=4e-16)
        np.testing.assert_array_equal(D.perspective_reversed(45.0, 1.5, N, F, infinite)[[0, 1, 3]],
                                      perspective(45.0, 1.5, N, F)[[0, 1, 3]])
    # the infinite projection is the limit far -> infinity
    np.testing.assert_allclose(D.window_depth(d, N, 1e13), D.window_depth_infinite(d, N), rtol=0, atol=1e-12)
    np.testing.assert_allclose(perspective(45.0, 1.5, N, 1e13), D.perspective_infinite(45.0, 1.5, N), atol=1e-12)


# --------------------------------------------------------------------------- round trips


@settings(max_examples=300, deadline=None)
@given(planes, st.lists(st.floats(0.0, 1.0), min_size=1, max_size=64))
def test_roundtrip_within_the_stated_float64_bound(pair, ts):
    near, far = pair
    d = np.array([_inside(near, far, t) for t in ts])
    back = D.linearize(D.window_depth(d, near, far), near, far)
    assert back.dtype == np.float64
    assert np.all(np.abs(back - d) / d <= D.roundtrip_bound(d, near, far, np.float64))


@settings(max_examples=300, deadline=None)
@given(planes, st.lists(st.floats(0.0, 1.0), min_size=1, max_size=64))
def test_roundtrip_within_the_stated_float32_bound(pair, ts):
    near, far = pair
    d = np.array([_inside(near, far, t) for t in ts], dtype=np.float32)
    depth = D.window_depth(d, near, far)
    back = D.linearize(depth, near, far)
    assert depth.dtype == np.float32 and back.dtype == np.float32
    error = np.abs(back.astype(np.float64) - d) / d
    assert np.all(error <= D.roundtrip_bound(d, near, far, np.float32))


@settings(max_examples=200, deadline=None)
@given(planes, st.lists(st.floats(0.0, 1.0), min_size=1, max_size=64), st.sampled_from([np.float32, np.float64]))
def test_depth_roundtrip_within_the_stated_bound(pair, zs, dtype):
    near, far = pair
    z = np.array(zs, dtype=dtype)
    back = D.window_depth(D.linearize(z, near, far), near, far)
    assert back.dtype == dtype
    assert np.all(np.abs(back.astype(np.float64) - z) <= D.depth_roundtrip_bound(near, far, dtype))


def test_roundtrip_numbers_for_the_report_planes():
    """The numbers docs/depth.md quotes: worst relative round-trip error over [1.5, 20]."""
    d = np.linspace(N, F, 100001)
    worst64 = np.max(np.abs(D.linearize(D.window_depth(d, N, F), N, F) - d) / d)
    d32 = d.astype(np.float32)
    back32 = D.linearize(D.window_depth(d32, N, F), N, F).astype(np.float64)
    worst32 = np.max(np.abs(back32 - d32) / d32)
    assert worst64 < 3e-15 and worst32 < 1.2e-6
    assert worst64 == pytest.approx(2.9e-15, rel=0.01) and worst32 == pytest.approx(9.7e-7, rel=0.01)  # as quoted
    assert worst32 < D.roundtrip_bound(F, N, F, np.float32) == pytest.approx(3.656e-6, rel=1e-3)
    assert D.roundtrip_bound(F, N, F, np.float64) == pytest.approx(6.81e-15, rel=1e-3)


@settings(max_examples=150, deadline=None)
@given(planes, st.lists(st.floats(0.0, 1.0), min_size=1, max_size=32))
def test_other_projections_roundtrip(pair, ts):
    near, far = pair
    d = np.array([_inside(near, far, t) for t in ts])
    rel = 64 * 2.0**-53 * (1 + d / near)
    np.testing.assert_array_less(np.abs(D.linearize_infinite(D.window_depth_infinite(d, near), near) - d) / d, rel + 1e-300)
    r = D.reversed_window_depth(d, near, far)
    np.testing.assert_array_less(np.abs(D.linearize_reversed(r, near, far) - d) / d, 16 * 2.0**-53 * (1 + far / near))
    r_inf = D.reversed_window_depth(d, near, far, infinite=True)
    np.testing.assert_array_less(np.abs(D.linearize_reversed(r_inf, near, far, infinite=True) - d) / d, 4 * 2.0**-53)
    back = D.linearize_orthographic(D.window_depth_orthographic(d, near, far), near, far)
    np.testing.assert_array_less(np.abs(back - d), 8 * 2.0**-53 * (far + near))
    for projection in D.PROJECTIONS:
        back = D.to_distance(D.to_depth(d, near, far, projection), near, far, projection)
        assert np.all(np.abs(back - d) <= 64 * 2.0**-53 * (d + far * far / near))


def test_float32_in_float32_arithmetic_out():
    d32, z32 = np.array([2.0, 5.0], dtype=np.float32), np.array([0.25, 0.75], dtype=np.float32)
    for function, argument in (
        (lambda x: D.window_depth(x, N, F), d32), (lambda x: D.linearize(x, N, F), z32),
        (lambda x: D.window_depth_derivative(x, N, F), d32), (lambda x: D.linearize_derivative(x, N, F), z32),
        (lambda x: D.window_depth_infinite(x, N), d32), (lambda x: D.linearize_infinite(x, N), z32),
        (lambda x: D.window_depth_orthographic(x, N, F), d32), (lambda x: D.linearize_orthographic(x, N, F), z32),
        (lambda x: D.reversed_window_depth(x, N, F), d32), (lambda x: D.linearize_reversed(x, N, F), z32),
        (lambda x: D.z_prime(x, N, F), z32),
    ):
        assert function(argument).dtype == np.float32
        assert function(argument.astype(np.float64)).dtype == np.float64
        assert np.asarray(function(argument.astype(np.int64) + 2)).dtype == np.float64
        assert function(argument[:, None]).shape == (2, 1)
    # float32 arithmetic is what a shader does: it differs from float64 by float32 roundings
    assert D.window_depth(np.float32(5.0), N, F) == np.float32(0.7567568)
    assert D.window_depth(np.float32(N), N, F) == np.float32(2.0**-24)  # (z_ndc + 1) / 2 at z_ndc = -1 + ulp
    assert D.window_depth(N, N, F) == pytest.approx(0.0, abs=2e-16)
    # the storage models always compute in float64
    assert D.quantize(np.float32(0.3), "unorm24").dtype == np.float64


# --------------------------------------------------------------------------- derivatives


@pytest.mark.parametrize("projection", D.PROJECTIONS)
def test_derivatives_against_finite_differences(projection):
    d = np.geomspace(N * 1.01, F * 0.99, 101)
    h = 1e-6 * d
    numeric = (D.to_depth(d + h, N, F, projection) - D.to_depth(d - h, N, F, projection)) / (2 * h)
    np.testing.assert_allclose(D.depth_derivative(d, N, F, projection), numeric, rtol=1e-7)
    z = D.to_depth(d, N, F, projection)
    k = 1e-7
    numeric = (D.to_distance(z + k, N, F, projection) - D.to_distance(z - k, N, F, projection)) / (2 * k)
    np.testing.assert_allclose(D.distance_derivative(z, N, F, projection), numeric, rtol=1e-6)
    np.testing.assert_allclose(D.depth_derivative(d, N, F, projection) * D.distance_derivative(z, N, F, projection),
                               1.0, rtol=1e-12)


def test_reversed_derivative_and_values():
    d = np.geomspace(N * 1.01, F * 0.99, 51)
    h = 1e-6 * d
    numeric = (D.reversed_window_depth(d + h, N, F) - D.reversed_window_depth(d - h, N, F)) / (2 * h)
    np.testing.assert_allclose(-D.window_depth_derivative(d, N, F), numeric, rtol=1e-7)
    # analytic derivative at near and far: f / ((f - n) n) and n / ((f - n) f)
    assert D.window_depth_derivative(N, N, F) == pytest.approx(F / ((F - N) * N))  # 0.7207 per metre
    assert D.window_depth_derivative(F, N, F) == pytest.approx(N / ((F - N) * F))  # 0.004054 per metre


# --------------------------------------------------------------------------- storage formats


def test_unorm24_steps_are_one_over_two_to_the_24_minus_one():
    z = np.linspace(0.3, 0.3 + 2000 * Q24, 20001)
    levels = np.unique(D.quantize(z, "unorm24"))
    np.testing.assert_allclose(np.diff(levels), Q24, rtol=1e-8)  # float64 rounding of k / (2^24 - 1) only
    codes = D.encode(z, "unorm24")
    assert codes.dtype == np.uint32 and np.all(np.diff(np.unique(codes)) == 1)
    assert D.quantum(0.3, "unorm24") == Q24 == 1 / 16777215
    assert D.encode(1.0, "unorm24") == 2**24 - 1 and D.encode(0.0, "unorm24") == 0
    assert np.all(D.encode([-0.5, 1.5], "unorm16") == [0, 65535])  # clamped to [0, 1] as GL does
    # round to nearest (GL's float-to-unorm conversion)
    k = 1234567
    assert D.encode((k + 0.49) * Q24, "unorm24") == k and D.encode((k + 0.51) * Q24, "unorm24") == k + 1
    assert D.quantize((k - 0.3) * Q24, "unorm24") == pytest.approx(k * Q24, rel=1e-15)
    np.testing.assert_allclose(np.diff(np.unique(D.quantize(np.linspace(0, 1, 300001), "unorm16"))), Q16, rtol=1e-9)


def test_float_formats():
    z = np.random.default_rng(0).uniform(0, 1, 1000)
    np.testing.assert_array_equal(D.quantize(z, "float32"), z.astype(np.float32).astype(np.float64))
    np.testing.assert_array_equal(D.encode(z, "reversed_float32"), (1 - z).astype(np.float32))
    np.testing.assert_array_equal(D.quantize(z, "reversed_float32"), 1 - (1 - z).astype(np.float32).astype(np.float64))
    assert D.quantum(0.75, "float32") == 2.0**-24 and D.quantum(0.75, "reversed_float32") == 2.0**-25
    assert D.quantum(1e-3, "reversed_float32") == 2.0**-24  # ulp of 0.999


def _brute_force_width(d, fmt, levels):
    """Bucket width by search of representable values: the stored value of d, its neighbours
    among ``levels`` (sorted representable window depths), midpoints, linearize, subtract."""
    z = D.window_depth(d, N, F)
    i = np.searchsorted(levels, z)
    i = np.clip(i, 1, len(levels) - 1)
    i = np.where(np.abs(levels[i - 1] - z) <= np.abs(levels[i] - z), i - 1, i)  # nearest level
    lo = (levels[np.maximum(i - 1, 0)] + levels[i]) / 2
    hi = (levels[i] + levels[np.minimum(i + 1, len(levels) - 1)]) / 2
    return D.linearize(hi, N, F) - D.linearize(lo, N, F)


def test_resolution_against_brute_force_unorm16():
    levels = np.arange(2**16) * Q16  # every representable value
    d = np.geomspace(N * 1.001, F * 0.999, 97)
    np.testing.assert_allclose(D.resolution(d, N, F, "unorm16"), _brute_force_width(d, "unorm16", levels), rtol=1e-9)


def test_resolution_against_brute_force_float32():
    """Representable float32 values around the stored depth, found by stepping bit patterns."""
    d = np.geomspace(2.0, F * 0.999, 41)  # bucket widths >> float64 rounding of the distances
    expected = []
    for distance in d:
        bits = int(np.float32(D.window_depth(distance, N, F)).view(np.int32))
        levels = np.arange(bits - 3, bits + 4, dtype=np.int32).view(np.float32).astype(np.float64)
        expected.append(_brute_force_width(np.array([distance]), "float32", levels)[0])
    np.testing.assert_allclose(D.resolution(d, N, F, "float32"), expected, rtol=1e-7)


def test_resolution_against_brute_force_unorm24_scan():
    """Scan distances finely around d, store each, and measure the run of equal codes containing d."""
    for d in (1.7, 3.0, 8.0, 19.0):
        width = float(D.resolution(d, N, F, "unorm24"))
        grid = d + np.linspace(-3 * width, 3 * width, 60001)
        codes = D.encode(D.window_depth(grid, N, F), "unorm24")
        mine = codes == D.encode(D.window_depth(d, N, F), "unorm24")
        run = grid[mine]
        assert np.all(np.diff(np.flatnonzero(mine)) == 1)  # one contiguous run
        assert run[-1] - run[0] == pytest.approx(width, rel=2e-4)  # grid spacing 1e-4 width


def test_resolution_against_brute_force_reversed_float32():
    d = np.geomspace(2.0, F * 0.9, 23)
    exact = D.resolution(d, N, F, "reversed_float32")
    for distance, width in zip(d, exact):
        r = np.float32(D.reversed_window_depth(distance, N, F))
        bits = np.arange(int(r.view(np.int32)) - 1, int(r.view(np.int32)) + 2, dtype=np.int32)
        levels = bits.view(np.float32).astype(np.float64)
        lo, hi = (levels[0] + levels[1]) / 2, (levels[1] + levels[2]) / 2
        brute = D.linearize_reversed(lo, N, F) - D.linearize_reversed(hi, N, F)
        assert width == pytest.approx(brute, rel=1e-6)


def test_resolution_analytic_agrees_with_exact_and_numbers():
    d = np.geomspace(N, F, 301)
    for fmt, rtol in (("unorm24", 1e-6), ("unorm16", 1e-3)):
        exact = D.resolution(d, N, F, fmt)
        analytic = D.resolution(d, N, F, fmt, method="analytic")
        np.testing.assert_allclose(analytic[1:-1], exact[1:-1], rtol=rtol)
        # at near and far (depth 0 and 1) only half of the bucket lies inside [0, 1]
        np.testing.assert_allclose(analytic[[0, -1]] / 2, exact[[0, -1]], rtol=rtol)
    # analytic resolution of unorm is q d^2 / |b|: 8.27e-8 m at near, 1.47e-5 m at far for unorm24;
    # the exact one at the ends is half of that (the half bucket inside the depth range)
    assert D.resolution(N, N, F, "unorm24", method="analytic") == pytest.approx(Q24 * N**2 * 37 / 60, rel=1e-12)
    assert D.resolution(N, N, F, "unorm24") == pytest.approx(4.135e-8, rel=1e-3)
    assert D.resolution(F, N, F, "unorm24", method="analytic") == pytest.approx(1.4702e-5, rel=1e-4)
    assert D.resolution(F, N, F, "unorm24") == pytest.approx(7.351e-6, rel=1e-4)
    assert D.resolution(F, N, F, "unorm16") == pytest.approx(1.882e-3, rel=1e-3)
    assert D.resolution(F, N, F, "unorm8") == pytest.approx(D.linearize(1.0, N, F) - D.linearize(1 - 0.5 / 255, N, F),
                                                            rel=1e-12)  # 0.486
    # reversed float32 keeps ~2^-24 d (f - d) / f: at most 6e-7 m over [1.5, 20]
    assert np.max(D.resolution(d, N, F, "reversed_float32")) < 6.5e-7
    # orthographic resolution is the same everywhere: (f - n) q
    orthographic = D.resolution(d, N, F, "unorm24", "orthographic")
    np.testing.assert_allclose(orthographic[1:-1], (F - N) * Q24, rtol=1e-12)
    np.testing.assert_allclose(orthographic[[0, -1]], (F - N) * Q24 / 2, rtol=1e-12)  # half buckets at the ends
    with pytest.raises(ParameterError, match="method"):
        D.resolution(2.0, N, F, "unorm24", method="guess")


def test_storage_error_is_within_half_a_bucket():
    d = np.geomspace(N, F, 513)
    for fmt in D.FORMATS:
        error = np.abs(D.storage_error(d, N, F, fmt))
        width = D.resolution(d, N, F, fmt)
        assert np.all(error <= width * (1 + 1e-9) + 1e-15), fmt  # never out of its bucket
        if fmt != "unorm8":  # fine formats: buckets nearly symmetric in distance
            assert np.all(error <= 0.5 * width * (1 + 1e-3) + 1e-15), fmt


def test_quantified_claims():
    """The report's "very little distinction", in numbers (docs/depth.md, erratum 6)."""
    summary = D.precision_summary(N, F)
    assert summary["share_first_fraction"] == pytest.approx(0.597015, abs=1e-6)  # first 10 % of [1.5, 20]
    assert D.range_share(0.1, N, F) == pytest.approx(F / (F - N) * (0.1 * (F - N)) / (N + 0.1 * (F - N)), rel=1e-14)
    assert summary["share_last_half"] == pytest.approx(N / (N + F), rel=1e-12)  # 0.0698
    assert summary["distance_at_half_depth"] == pytest.approx(2 * N * F / (N + F), rel=1e-14)  # 2.7907
    assert summary["fraction_at_half_depth"] == pytest.approx(N / (N + F), rel=1e-12)  # 7.0 %
    assert summary["slope_ratio"] == pytest.approx((F / N) ** 2, rel=1e-12)  # 177.8
    formats = summary["formats"]
    assert formats["unorm24"]["limit_distance"] is None  # 1 cm always told apart in [1.5, 20]
    assert formats["unorm24"]["crossing_distance"] == pytest.approx(521.6, rel=1e-4)
    assert formats["unorm16"]["limit_distance"] is None
    assert formats["unorm16"]["crossing_distance"] == pytest.approx(32.60, rel=1e-3)
    assert formats["unorm8"]["limit_distance"] == pytest.approx(2.035, rel=1e-3)  # the 8-bit image: 2 m
    # codes 0 .. rint(depth(3.35) (2^24 - 1)) = 10016248: 10016249 codes, 59.7 % of the 2^24
    top = int(np.rint(D.window_depth(N + 0.1 * (F - N), N, F) * (2 ** 24 - 1)))
    assert formats["unorm24"]["codes_first_fraction"] == top + 1 == 10016249
    assert formats["unorm16"]["codes_first_fraction"] == int(np.rint(D.window_depth(3.35, N, F) * 65535)) + 1 == 39126
    # with a farther far plane the unorm24 limit falls inside the range: near 1.5, far 1000
    limit = D.limit_distance(0.01, N, 1000.0, "unorm24")
    assert limit == pytest.approx(D.unorm_crossing_distance(0.01, N, 1000.0, "unorm24"), rel=1e-4)
    assert D.resolution(limit, N, 1000.0, "unorm24") == pytest.approx(0.01, rel=1e-4)  # one bucket's jump


@settings(max_examples=100, deadline=None)
@given(planes)
def test_half_depth_identity(pair):
    near, far = pair
    # the farther half of the distances gets n / (n + f) of the depth range, exactly the
    # fraction of the distance range that reaches depth 0.5
    assert 1 - D.range_share(0.5, near, far) == pytest.approx(near / (near + far), rel=1e-9, abs=1e-15)
    half = D.linearize(0.5, near, far)
    assert (half - near) / (far - near) == pytest.approx(near / (near + far), rel=1e-9, abs=1e-15)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "call, parameter",
    [
        (lambda: D.window_depth(2.0, 0.0, F), "near"),
        (lambda: D.window_depth(2.0, -1.0, F), "near"),
        (lambda: D.window_depth(2.0, N, N), "far"),
        (lambda: D.window_depth(2.0, N, 1.0), "far"),
        (lambda: D.window_depth(2.0, math.nan, F), "near"),
        (lambda: D.window_depth(2.0, N, math.inf), "far"),
        (lambda: D.window_depth(2.0, "1.5", F), "near"),
        (lambda: D.window_depth(2.0, True, F), "near"),
        (lambda: D.window_depth([2.0, math.nan], N, F), "distance"),
        (lambda: D.window_depth([2.0, -1.0], N, F), "distance"),
        (lambda: D.window_depth("far", N, F), "distance"),
        (lambda: D.linearize([0.5, math.inf], N, F), "depth"),
        (lambda: D.linearize(0.5, N, -F), "far"),
        (lambda: D.window_depth_infinite(2.0, 0.0), "near"),
        (lambda: D.window_depth_orthographic(2.0, -1.0, F), "near"),
        (lambda: D.quantize(0.5, "unorm32"), "fmt"),
        (lambda: D.quantize(math.nan, "unorm24"), "depth"),
        (lambda: D.resolution(2.0, N, F, "half"), "fmt"),
        (lambda: D.resolution(2.0, N, F, "unorm24", projection="fisheye"), "projection"),
        (lambda: D.range_share(1.5, N, F), "fraction"),
        (lambda: D.limit_distance(0.0, N, F, "unorm24"), "step"),
        (lambda: D.to_depth(2.0, N, F, "weird"), "projection"),
        (lambda: D.decode([0, 2**24], "unorm24"), "stored"),
        (lambda: D.decode(0.5, "unorm16"), "stored"),
    ],
)
def test_bad_input_names_the_parameter(call, parameter):
    with pytest.raises(ParameterError) as error:
        call()
    assert error.value.parameter == parameter
    assert isinstance(error.value, ValueError)


# --------------------------------------------------------------------------- the command


def test_command_table(capsys):
    assert main(["depth", "--near", "1.5", "--far", "20", "--samples", "5"]) == 0
    out = capsys.readouterr().out
    for text in ("unorm24", "reversed_float32", "59.7%", "never within [near, far]", "beyond 2.03"):
        assert text in out
    assert len(re.findall(r"^\s+20\s", out, flags=re.M)) >= 1


def test_command_json(capsys):
    assert main(["depth", "--near", "1.5", "--far", "20", "--samples", "7", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["table"]["distance"][0] == 1.5 and data["table"]["distance"][-1] == 20.0
    assert len(data["table"]["depth"]) == 7
    assert data["table"]["formats"]["unorm24"]["resolution"][-1] == pytest.approx(7.351e-6, rel=1e-4)  # half bucket
    assert data["summary"]["share_first_fraction"] == pytest.approx(0.597015, abs=1e-6)
    for projection in ("infinite", "orthographic"):
        assert main(["depth", "--projection", projection, "--json", "--samples", "3"]) == 0
        json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("argv", [["--near", "1", "--far", "1e9"], ["--projection", "infinite", "--far", "1e7"]],
                         ids=["far_1e9", "infinite_far_1e7"])
def test_command_with_infinite_values(argv, capsys):
    """Planes so far apart that float32 runs out (the float32 depth rounds to 1: its linearization
    is infinite) or that a format's bucket is infinitely wide: the table says inf, the JSON "inf"
    (softraster.compare.json_ready, the convention of every softraster JSON report)."""
    assert main(["depth", *argv, "--samples", "5"]) == 0
    captured = capsys.readouterr()
    assert "inf" in captured.out and "Traceback" not in captured.err and captured.err == ""
    assert main(["depth", *argv, "--samples", "5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    table = data["table"]
    values = [v for column in table.values() if isinstance(column, list) for v in column]
    values += [v for entry in table["formats"].values() for column in entry.values() for v in column]
    assert "inf" in values and None not in values
    assert all(isinstance(v, float) or v == "inf" for v in values)
    if argv[-1] == "1e9":
        assert table["linearized_float32"][-1] == "inf" and table["linearized"][-1] == pytest.approx(1e9)


def test_command_bad_input(capsys):
    assert main(["depth", "--near", "0", "--far", "20"]) == 2
    assert "near" in capsys.readouterr().err
    assert main(["depth", "--near", "5", "--far", "2"]) == 2
    assert "far" in capsys.readouterr().err
    assert main(["depth", "--samples", "1"]) == 2
    assert "samples" in capsys.readouterr().err


# --------------------------------------------------------------------------- the analysis's domain (trial F1)


@pytest.mark.parametrize(
    "near, far, option, words",
    [
        ("1", "1e200", "--far", "[1e-18, 1e18]"),
        ("1e-160", "1e160", "--near", "[1e-18, 1e18]"),
        ("1e-300", "1e300", "--near", "[1e-18, 1e18]"),
        ("1e-100", "1e100", "--near", "[1e-18, 1e18]"),
        ("1e-200", "1", "--near", "[1e-18, 1e18]"),
        ("1e-20", "1e20", "--near", "[1e-18, 1e18]"),
        ("0.001", "1e30", "--far", "[1e-18, 1e18]"),
        ("1e-10", "1e10", "--far", "far/near between 1.000001 and 1e12"),
        ("1", "1.0000001", "--far", "far/near between 1.000001 and 1e12"),
    ],
)
@pytest.mark.parametrize("extra", [[], ["--json"], ["--separation", "0.5"]], ids=["table", "json", "separation"])
def test_command_refuses_planes_outside_the_analysis_domain(near, far, option, words, extra, capsys):
    """Trial F1: extreme planes crashed (ZeroDivisionError after RuntimeWarnings) or named a
    'distance' option that does not exist. Now: one line naming the option and the domain."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["depth", "--near", near, "--far", far, *extra]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert captured.out == "" and len(lines) == 1, captured.err
    assert lines[0].startswith(f"softraster depth: error: {option}: expected ") and words in lines[0]
    assert "distance:" not in lines[0] and "Warning" not in captured.err


@pytest.mark.parametrize("argv, option", [
    (["--fraction", "2"], "--fraction"), (["--fraction", "nan"], "--fraction"), (["--step", "0"], "--step"),
    (["--step", "inf"], "--step"), (["--separation", "nan"], "--separation"), (["--separation", "-1"], "--separation"),
    (["--samples", "1"], "--samples"),
])
def test_command_names_its_other_options_as_typed(argv, option, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["depth", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"softraster depth: error: {option}: expected ") and err.count("\n") == 1, err


@pytest.mark.parametrize("near, far", [("1", "1e12"), ("1e-18", "1e-6"), ("1e6", "1e18"), ("1e-18", "1.000001e-18"),
                                       ("0.001", "1e9")])
def test_command_works_without_warnings_at_the_edges_of_the_domain(near, far, capsys):
    for projection in D.PROJECTIONS:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert main(["depth", "--near", near, "--far", far, "--projection", projection, "--json"]) == 0
            assert main(["depth", "--near", near, "--far", far, "--projection", projection,
                         "--separation", str(float(near) / 100)]) == 0
        assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    "call",
    [
        lambda n, f: D.precision_summary(n, f),
        lambda n, f: D.resolution(2.0, n, f, "unorm24"),
        lambda n, f: D.storage_error(2.0, n, f, "float32"),
        lambda n, f: D.limit_distance(0.01, n, f, "unorm16"),
        lambda n, f: D.range_share(0.1, n, f),
        lambda n, f: D.depth_share(1.0, 2.0, n, f),
        lambda n, f: D.unorm_crossing_distance(0.01, n, f, "unorm24"),
        lambda n, f: D.zprime_crossover(n, f),
        lambda n, f: D.z_prime([0.0, 1.0], n, f),
        lambda n, f: D.z_prime_range(n, f),
        lambda n, f: D.roundtrip_bound(2.0, n, f),
        lambda n, f: D.depth_roundtrip_bound(n, f),
    ],
    ids=["precision_summary", "resolution", "storage_error", "limit_distance", "range_share", "depth_share",
         "unorm_crossing_distance", "zprime_crossover", "z_prime", "z_prime_range", "roundtrip_bound",
         "depth_roundtrip_bound"],
)
@pytest.mark.parametrize("near, far, parameter", [(1.0, 1e200, "far"), (1e-160, 1e160, "near"), (1e-300, 1e300, "near"),
                                                  (1e-20, 1e20, "near"), (1e-10, 1e10, "far")])
def test_analysis_functions_refuse_planes_outside_the_domain(call, near, far, parameter):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError) as error:
            call(near, far)
    assert error.value.parameter == parameter


def _numbers(summary):
    values = [v for v in summary.values() if isinstance(v, float)]
    return values, {(fmt, key): v for fmt, entry in summary["formats"].items() for key, v in entry.items()
                    if isinstance(v, float)}


# near anywhere in [1e-18, 1e18], far / near in [1.000001, 1e12] (log-uniform), far <= 1e18
domain_planes = st.tuples(st.floats(-18.0, 18.0), st.floats(math.log10(D.MIN_FAR_NEAR), 12.0)).map(
    lambda t: (10.0 ** t[0], min(max(10.0 ** (t[0] + t[1]), 10.0 ** t[0] * D.MIN_FAR_NEAR), D.ANALYSIS_MAX))
).filter(lambda p: p[1] >= p[0] * D.MIN_FAR_NEAR)


@settings(max_examples=60, deadline=None)
@given(domain_planes, st.sampled_from(D.PROJECTIONS), st.floats(0.0, 1.0))
def test_analysis_inside_the_domain_is_finite_and_silent(pair, projection, t):
    """Every analysis function, on any near/far of the domain: no exception, no numpy warning,
    finite numbers -- except the infinite projection's buckets that reach depth 1 (a stored value
    of 1 is infinitely far there, which the format really cannot tell from infinity)."""
    near, far = pair
    d = _inside(near, far, t)
    from softraster.commands.depth import format_report, separation_report, table

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summary = D.precision_summary(near, far, projection=projection)
        rows = table(near, far, 7, "geometric", projection)
        format_report(rows, summary)
        separation_report(near / 100, near, far, projection)
        scalars, per_format = _numbers(summary)
        assert all(math.isfinite(v) for v in scalars), summary
        for (fmt, key), value in per_format.items():
            rounds_to_one = projection == "infinite" and fmt != "reversed_float32" and D.quantize(
                D.window_depth_infinite(far, near), fmt) == 1.0
            assert math.isfinite(value) or (rounds_to_one and key in ("resolution_far", "max_abs_error",
                                                                       "max_rel_error")), (fmt, key, value)
        for fmt in D.FORMATS:
            at_one = projection == "infinite" and fmt != "reversed_float32" and D.quantize(
                D.window_depth_infinite(d, near), fmt) == 1.0
            assert math.isfinite(D.storage_error(d, near, far, fmt, projection)) or at_one
            resolution = D.resolution(d, near, far, fmt, projection)
            assert resolution > 0 and (math.isfinite(resolution) or projection == "infinite")
        assert not np.isnan(rows["depth_float32"]).any() and not np.isnan(rows["linearized"]).any()
        # the errata helpers and the stated bounds: finite (float32's Z' may be inf where it runs out)
        assert np.all(np.isfinite(D.z_prime(np.linspace(0.0, 1.0, 5), near, far)))
        assert not np.isnan(D.z_prime(np.linspace(0.0, 1.0, 5, dtype=np.float32), near, far)).any()
        assert all(math.isfinite(v) for v in D.z_prime_range(near, far))
        if projection != "orthographic":
            assert math.isfinite(D.roundtrip_bound(d, near, far)) and math.isfinite(D.depth_roundtrip_bound(near, far))
            assert math.isfinite(D.unorm_crossing_distance(0.01, near, far, "unorm16"))
            assert math.isfinite(D.zprime_crossover(near, far))


def test_command_help(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["depth", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "--near" in out and "--plot" in out and "--json" in out


def test_command_plot(tmp_path, capsys):
    if not running_in_ci():  # in CI matplotlib (the test extra) must be there
        pytest.importorskip("matplotlib")
    out = tmp_path / "depth.png"
    assert main(["depth", "--samples", "3", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["depth.png"]  # no temporary left behind
    assert main(["depth", "--plot", str(tmp_path / "missing" / "x.png")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_command_plot_without_matplotlib(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert main(["depth", "--plot", str(tmp_path / "x.png")]) == 2
    assert "softraster[plots]" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
    from softraster.commands.depth import plot

    with pytest.raises(SoftrasterError, match="matplotlib"):
        plot(str(tmp_path / "x.png"), N, F)


@pytest.mark.parametrize("name", ["x.txt", "x.jpg", "x"])
def test_command_plot_refuses_a_name_that_is_not_png(name, tmp_path, capsys):
    """Trial F10: --plot x.txt wrote a PNG into x.txt without a word."""
    assert main(["depth", "--plot", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--plot" in err and "expected a file name ending in .png" in err
    assert list(tmp_path.iterdir()) == []


def test_command_table_says_depth_read_not_stored_depth(capsys):
    """Trial F10: for reversed_float32 the column showed the window depth under 'stored depth'
    (the buffer stores 1 - depth): the heading says what the column is."""
    assert main(["depth", "--samples", "3"]) == 0
    out = capsys.readouterr().out
    assert "stored depth" not in out and out.count("depth read") == len(D.FORMATS) + 1
    assert "reversed_float32 stores 1 - depth" in out


def test_docs_unorm8_resolution_sentence_matches_the_table():
    """Trial F10: docs/depth.md section 5 quoted the whole buckets (5.4 mm, 0.97 m) where its table
    and the command give the half bucket inside [0, 1]."""
    text = (pathlib.Path(__file__).resolve().parent.parent / "docs" / "depth.md").read_text(encoding="utf-8")
    match = re.search(r"its resolution is ([\d.]+) mm at near and ([\d.]+) m at far", text)
    assert match, "the unorm8 resolution sentence of section 5 is gone"
    assert float(match.group(1)) * 1e-3 == pytest.approx(D.resolution(N, N, F, "unorm8"), rel=0.02)
    assert float(match.group(2)) == pytest.approx(D.resolution(F, N, F, "unorm8"), rel=0.02)


# --------------------------------------------------------------------------- the report's errata


def _report_text() -> str:
    """The report, from $SOFTRASTER_SEED (a file or a folder) or shared/seed above this file."""
    candidates = []
    if os.environ.get("SOFTRASTER_SEED"):
        candidates.append(pathlib.Path(os.environ["SOFTRASTER_SEED"]))
    here = pathlib.Path(__file__).resolve()
    candidates += [parent / "shared" / "seed" for parent in here.parents]
    for candidate in candidates:
        files = sorted(candidate.glob("*.txt")) if candidate.is_dir() else [candidate] if candidate.is_file() else []
        for file in files:
            text = file.read_text(encoding="utf-8", errors="replace")
            if "OpenGL Viewer Report" in text:
                return text
    if running_in_ci():
        pytest.fail("the report (shared/seed/*.txt) is not found: set SOFTRASTER_SEED")
    pytest.skip("the report (shared/seed/*.txt) is not found: set SOFTRASTER_SEED")


def _caption(text: str, figure: int) -> str:
    match = re.search(rf"^Figure {figure}\b.*$", text, flags=re.M)
    assert match, f"Figure {figure} caption not found"
    return match.group(0)


def test_erratum_1_printed_matrix_is_garbled():
    fov, aspect = 45.0, 2.0
    printed = D.report_printed_matrix(fov, aspect, N, F)
    correct = perspective(fov, aspect, N, F)
    c = 1 / math.tan(math.radians(fov) / 2)
    # first two rows: the printed x row ignores fov and aspect; the y row has an x term
    assert printed[0, 0] == 1.0 and correct[0, 0] == pytest.approx(c / aspect)  # 1.2071
    assert printed[1, 0] == pytest.approx(aspect * math.tan(math.radians(fov) / 2))  # 0.828 where 0 belongs
    assert correct[1, 0] == 0.0 and correct[1, 1] == pytest.approx(c)
    # f_x, f_y sit where the correct matrix has 0; the z and w rows are otherwise right
    assert correct[2, 0] == correct[2, 1] == 0.0
    np.testing.assert_array_equal(printed[2:, 2:], correct[2:, 2:])
    np.testing.assert_array_equal(printed[3], correct[3])
    # consequence: a point on the right edge of the frustum, on the horizontal axis
    d = 5.0
    right_edge = np.array([aspect * d * math.tan(math.radians(fov) / 2), 0.0, -d, 1.0])
    x_correct = correct @ right_edge
    x_printed = printed @ right_edge
    assert x_correct[0] / x_correct[3] == pytest.approx(1.0)  # on the edge of the image
    assert x_printed[0] / x_printed[3] == pytest.approx(0.828427, rel=1e-6)  # inside it
    assert x_printed[1] / x_printed[3] == pytest.approx(0.686292, rel=1e-6)  # and moved up: a shear


def test_erratum_2_fov_is_vertical():
    fov, aspect, d = 60.0, 2.0, 5.0
    P = perspective(fov, aspect, N, F)
    half = d * math.tan(math.radians(fov) / 2)
    top = P @ np.array([0.0, half, -d, 1.0])
    side = P @ np.array([half, 0.0, -d, 1.0])
    assert top[1] / top[3] == pytest.approx(1.0)  # fov spans the vertical extent 2 d tan(fov / 2)
    assert side[0] / side[3] == pytest.approx(1 / aspect)  # the horizontal extent is aspect times wider
    width, height = D.frustum_extent(fov, aspect, d)
    assert height == pytest.approx(2 * half) and width == pytest.approx(2 * aspect * half)
    assert D.horizontal_fov(fov, aspect) == pytest.approx(98.2132, rel=1e-5)  # not 60
    # rendered: a square of side 2 d tan(fov / 2) fills the image's height and half its width
    side_length = 2 * half
    camera = sr.Camera(eye=(0, 0, d), target=(0, 0, 0), fov_y=fov, near=N, far=F)
    fb = sr.render(sr.primitives.plane(side_length * 0.999, side_length * 0.999), camera, (64, 32), shading="depth")
    rows, cols = np.nonzero(fb.coverage)
    assert (rows.min(), rows.max()) == (0, 31)
    assert (cols.min(), cols.max()) == (16, 47)


def test_erratum_3_z_prime_lies_in_near_over_far_to_one():
    low, high = D.z_prime_range(N, F)
    assert (low, high) == (pytest.approx(N / F), pytest.approx(1.0))  # [0.075, 1], not [0, 1]
    z = np.linspace(0, 1, 1001)
    gray = D.z_prime(z, N, F)
    assert gray.min() == pytest.approx(0.075) and gray.max() == pytest.approx(1.0)
    assert D.encode(gray, "unorm8").min() == 19  # the Z'-buffer image is never darker than 19 / 255


def test_erratum_4_window_depth_is_affine_in_one_over_distance():
    a, b = D.depth_coefficients(N, F)
    assert (a, b) == (pytest.approx(1.081081081), pytest.approx(-1.621621622))
    d = np.geomspace(N, F, 1001)
    depth = D.window_depth(d, N, F)
    np.testing.assert_allclose(depth, a + b / d, rtol=0, atol=1e-15)
    slope, intercept = np.polyfit(1 / d, depth, 1)
    assert (intercept, slope) == (pytest.approx(a, rel=1e-12), pytest.approx(b, rel=1e-12))
    # not proportional to 1/d: depth * d would be constant; it runs from 0 to 20
    assert (depth * d)[0] == pytest.approx(0.0, abs=1e-12) and (depth * d)[-1] == pytest.approx(F)
    # and not "an interpolation of the position between the planes": the middle distance
    # lands at 0.930, depth 0.5 at 2.79; it is a linear interpolation of 1 / d
    np.testing.assert_allclose(depth, (1 / N - 1 / d) / (1 / N - 1 / F), rtol=0, atol=1e-15)


def test_erratum_5_fig4_caption_says_near_for_far():
    text = _report_text()
    caption = _caption(text, 4)
    assert "modification of the far plane" in caption
    assert "near plane value decreases" in caption  # the sweep is of the far plane
    assert "far plane value" not in caption
    # the Fig. 3 caption, about the near plane, is the one the wording was copied from
    assert "near plane value increases" in _caption(text, 3)


def test_erratum_6_distinction_is_poorest_far_not_near():
    text = _report_text()
    assert "very little distinction amongst the depth values of objects near the camera" in text
    # the opposite holds: depth changes 177.8 times faster per metre at near than at far
    assert D.window_depth_derivative(N, N, F) / D.window_depth_derivative(F, N, F) == pytest.approx((F / N) ** 2)
    assert D.range_share(0.1, N, F) == pytest.approx(0.597, abs=5e-4)  # 59.7 % of [0, 1] on the first 10 %
    assert 1 - D.range_share(0.5, N, F) == pytest.approx(0.0698, abs=5e-5)  # 7.0 % on the farther half
    assert D.resolution(N, N, F, "unorm24") < D.resolution(F, N, F, "unorm24") / 177
    # in the 8-bit image the report looks at, 1 cm is told apart only up to 2.04 m
    assert D.limit_distance(0.01, N, F, "unorm8") == pytest.approx(2.035, abs=1e-3)
    # the report's own Fig. 7 caption says so: far changes do not show, near ones do
    assert "has to get very close to change the buffer" in _caption(text, 7)


def test_erratum_7_linearization_adds_no_precision():
    text = _report_text()
    assert "There is more precision for smaller z-values" in _caption(text, 6)
    # Fig. 6 (z_e / far) is a straight line: the 8-bit gray steps every far / 255 = 7.84 cm at
    # every distance, and the buffer's resolution underneath is unchanged by linearizing
    d = np.linspace(N, F, 400001)
    gray = D.encode(D.z_prime(D.window_depth(d, N, F), N, F), "unorm8")
    changes = d[1:][np.diff(gray.astype(np.int64)) != 0]
    np.testing.assert_allclose(np.diff(changes), F / 255, atol=1e-4)
    # the raw Z-buffer image is the finer one below sqrt(far |b|) = 5.695 m
    crossover = D.zprime_crossover(N, F)
    assert crossover == pytest.approx(5.695, abs=1e-3)
    assert D.resolution(crossover, N, F, "unorm8", method="analytic") == pytest.approx(F / 255, rel=1e-9)
    assert D.resolution(2.0, N, F, "unorm8") < F / 255 < D.resolution(10.0, N, F, "unorm8")


def test_erratum_8_z_e_is_the_distance_not_view_space_z():
    P = perspective(45.0, 1.0, N, F)
    point = np.array([0.0, 0.0, -5.0, 1.0])  # view space: z = -5
    clip = P @ point
    depth = (clip[2] / clip[3] + 1) / 2
    assert D.linearize(depth, N, F) == pytest.approx(5.0)  # the equation gives +5 = -z_view


def test_erratum_9_view_volume_is_a_frustum_not_a_box():
    w_near, h_near = D.frustum_extent(45.0, 1.5, N)
    w_far, h_far = D.frustum_extent(45.0, 1.5, F)
    assert (w_far * h_far) / (w_near * h_near) == pytest.approx((F / N) ** 2)  # 177.8 times larger


def test_numbers_quoted_in_docs_depth_md():
    """The remaining numbers of docs/depth.md: the resolution table, the 8-bit grays of Fig. 7,
    the float32 pipeline error and the reversed-Z figures."""
    table = {  # distance: (unorm8, unorm16, unorm24, float32, reversed_float32)
        2.0: (9.7e-3, 3.8e-5, 1.5e-7, 7.4e-8, 1.5e-7),
        2.7907: (0.019, 7.3e-5, 2.9e-7, 2.9e-7, 1.4e-7),  # just beyond depth 0.5
        5.0: (0.060, 2.4e-4, 9.2e-7, 9.2e-7, 2.3e-7),
        10.0: (0.24, 9.4e-4, 3.7e-6, 3.7e-6, 4.6e-7),
        20.0: (0.47, 1.9e-3, 7.35e-6, 7.35e-6, 1.7e-43),  # at the ends: the half bucket inside [0, 1]
        1.5: (2.7e-3, 1.06e-5, 4.1e-8, 9.7e-46, 4.1e-8),
    }
    for distance, expected in table.items():
        for fmt, value in zip(D.FORMATS, expected):
            assert D.resolution(distance, N, F, fmt) == pytest.approx(value, rel=0.05), (distance, fmt)
    assert D.resolution(5.0, N, F, "unorm24", "orthographic") == pytest.approx(1.1e-6, rel=0.01)
    assert np.max(D.resolution(np.geomspace(N, F, 1001), N, F, "reversed_float32", "infinite")) == pytest.approx(
        2.0e-6, rel=0.01)
    assert np.max(D.resolution(np.geomspace(N, F, 1001), N, F, "reversed_float32")) == pytest.approx(5.85e-7, rel=0.01)
    # Fig. 7 is the 8-bit image of the Z-buffer
    grays = D.encode(D.window_depth([3.35, 5.0, 10.0, 10.75, 20.0], N, F), "unorm8")
    assert list(grays) == [152, 193, 234, 237, 255]
    # the float32 form's depth error over [1.5, 20], at every float32 distance (docs/depth.md: 1.08e-7;
    # a grid of 10,001 saw 9.7e-8 only)
    low, high = int(np.float32(N).view(np.uint32)), int(np.float32(F).view(np.uint32))
    largest = 0.0
    for start in range(low, high + 1, 1 << 22):
        d = np.arange(start, min(start + (1 << 22), high + 1), dtype=np.uint32).view(np.float32)
        error = np.abs(D.window_depth(d, N, F).astype(np.float64) - D.window_depth(d.astype(np.float64), N, F))
        largest = max(largest, float(error.max()))
    assert largest == pytest.approx(1.0795e-7, rel=1e-4) and largest <= 1.08e-7
    assert D.limit_distance(0.01, N, 1000.0, "unorm24") == pytest.approx(502.0, abs=0.05)
    assert D.unorm_crossing_distance(0.01, N, F, "unorm24") == pytest.approx(521.6, abs=0.05)


def test_encode_float32_arithmetic():
    z = np.random.default_rng(3).uniform(0, 1, 100000)
    exact = D.encode(z, "unorm24").astype(np.int64)
    f32 = D.encode(z, "unorm24", arithmetic="float32").astype(np.int64)
    assert set(np.unique(f32 - exact)) <= {-1, 0, 1}
    assert np.mean(f32 == exact) > 0.75  # uniform depths: 79 % (float32 rounds 1/4 of a code at z > 0.5)
    sixteen = D.encode(z, "unorm16", "float32").astype(np.int64) - D.encode(z, "unorm16")
    assert np.all(np.abs(sixteen) <= 1) and np.mean(sixteen == 0) > 0.99
    np.testing.assert_array_equal(D.encode(z, "float32", "float32"), D.encode(z, "float32"))
    with pytest.raises(ParameterError) as error:
        D.encode(0.5, "unorm24", arithmetic="float16")
    assert error.value.parameter == "arithmetic"


# --------------------------------------------------------------------------- errata 2 and 3 (corrected) and 10-16


def _hmm_perspective_v1_9(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """Handmade Math 1.0 to 1.9's HMM_Perspective as a row-major matrix: TanThetaOver2 =
    tan(FOV / 2), Elements[0][0] = 1 / TanThetaOver2, Elements[1][1] = AspectRatio / TanThetaOver2
    (the z and w rows as in 1.10)."""
    t = math.tan(math.radians(fov_deg) / 2)
    matrix = perspective(fov_deg, aspect, near, far)
    matrix[0, 0], matrix[1, 1] = 1 / t, aspect / t
    return matrix


def test_erratum_2_handmade_math_version():
    """1.0-1.9 took a horizontal fov, 1.10.0 a vertical one; the report's printed y slot
    1/tan(fov/2) is 1.10's (softraster.transforms.perspective), not 1.9's aspect/tan(fov/2)."""
    fov, aspect, d = 60.0, 2.0, 5.0
    t = math.tan(math.radians(fov) / 2)
    old, new = _hmm_perspective_v1_9(fov, aspect, N, F), perspective(fov, aspect, N, F)
    side = old @ np.array([d * t, 0.0, -d, 1.0])
    assert side[0] / side[3] == pytest.approx(1.0)  # 1.9: fov spans the horizontal extent
    top = new @ np.array([0.0, d * t, -d, 1.0])
    assert top[1] / top[3] == pytest.approx(1.0)  # 1.10: fov spans the vertical extent
    printed = D.report_printed_matrix(fov, aspect, N, F)
    assert printed[1, 1] == pytest.approx(1 / t) == new[1, 1]  # the report's y slot is 1.10's
    assert old[1, 1] == pytest.approx(aspect / t) != pytest.approx(printed[1, 1])
    import softraster.transforms as T

    assert "1.10" in T.__doc__ and "horizontal" in T.__doc__  # the module names the version


def test_erratum_3_is_a_refinement():
    """The report says "a number between 0 and 1": true, as z_e / far lies in [n / f, 1] inside [0, 1]."""
    assert "dividing it by the far plane value to get a number between 0 and 1" in _report_text()
    low, high = D.z_prime_range(N, F)
    assert 0 < low == pytest.approx(N / F) and high == pytest.approx(1.0)
    gray = D.z_prime(np.linspace(0, 1, 1001), N, F)
    assert np.all((gray >= 0) & (gray <= 1 + 1e-12))


def _unit(v):
    from softraster.lighting import normalize

    unit, _ = normalize(np.asarray([v], dtype=np.float64))
    return unit


def test_erratum_10_specular_has_no_n_dot_l_gate():
    """N = (0, 0, 1), L = normalize(1, 0, -0.1) (the light below the surface), grazing
    V = normalize(-1, 0, 0.05): diffuse 0 but specular 0.349 with the default material."""
    from softraster import lighting as Lg

    text = _report_text()
    assert r"I_s = \max(\hat{R} \cdot \hat{V}, 0)^n * k_s" in text  # no N.L > 0 factor
    normal, light, view = _unit((0, 0, 1)), _unit((1, 0, -0.1)), _unit((-1, 0, 0.05))
    material = Lg.Material()  # k_s 0.5, shininess 32
    assert Lg.dot(normal, light)[0] < 0  # the point is unlit
    np.testing.assert_array_equal(Lg.diffuse(normal, light, material), 0.0)
    specular = Lg.specular(normal, light, view, material)[0]
    assert specular == pytest.approx([0.349] * 3, abs=5e-4)
    rgba, _ = Lg.phong_lighting(np.zeros((1, 3)), normal, view[0] * 10, Lg.PointLight(position=tuple(light[0] * 10)),
                                material)
    assert rgba[0, 0] == pytest.approx(0.1 + 0.349, abs=5e-4)  # a highlight on the unlit side


def test_erratum_11_r_is_a_choice():
    """R is never defined by the report; softraster takes reflect(-L, N) = 2 (N.L) N - L (the
    standard choice); Blinn-Phong's N.H is another, giving another number."""
    from softraster import lighting as Lg

    text = _report_text()
    assert r"reflection direction (\hat{R})" in text and r"\hat{R} =" not in text
    normal, light, view = _unit((0, 0, 1)), _unit((1, 0, 1)), _unit((0, 1, 1))
    np.testing.assert_allclose(Lg.reflect(-light, normal), 2 * Lg.dot(normal, light)[:, None] * normal - light,
                               atol=1e-15)
    # R = (-1, 0, 1) / sqrt 2: R.V = 1/2; H = normalize(L + V): N.H = sqrt(2/3) = 0.816
    phong = Lg.specular(normal, light, view, Lg.Material(specular=1.0, shininess=1.0))[0, 0]
    blinn = Lg.specular(normal, light, view, Lg.Material(specular=1.0, shininess=1.0, model="blinn_phong"))[0, 0]
    assert (phong, blinn) == (pytest.approx(0.5), pytest.approx(math.sqrt(2 / 3)))


def test_erratum_12_combination_and_light_colour_are_assumed():
    """The report states I_d, I_s, I_a but not how they combine nor a light colour; softraster
    assumes k_a + sum over lights of c (I_d + I_s)."""
    from softraster import lighting as Lg

    text = _report_text()
    assert "I_a = k_a" in text
    assert not re.search(r"I\s*=\s*I_a|I_a\s*\+|colou?r of the light|light colou?r", text)
    position, normal = np.array([[0.2, 0.0, 0.5]]), _unit((0.1, 0.3, 1))
    eye, material = (0.0, 1.0, 4.0), Lg.Material()
    lights = (Lg.PointLight(position=(3, 2, 4), color=(1.0, 0.5, 0.25)), Lg.PointLight(position=(-4, 1, 2)))
    rgba, _ = Lg.phong_lighting(position, normal, eye, lights, material)
    view = _unit(np.subtract(eye, position[0]))
    expected = np.array(material.ambient)
    for light in lights:
        direction = _unit(np.subtract(light.position, position[0]))
        expected = expected + np.array(light.color) * (Lg.diffuse(normal, direction, material)[0]
                                                       + Lg.specular(normal, direction, view, material)[0])
    np.testing.assert_allclose(rgba[0, :3], expected, rtol=1e-14)


def test_erratum_13_n_is_both_near_and_shininess():
    text = _report_text()
    assert r"z_e = \frac{2 * n * f}{f + n - z_n * (f - n)}" in text  # n: the near plane
    assert r"0)^n * k_s" in text  # n: the shininess


def test_erratum_14_projection_is_not_a_skew():
    """Parallel lines along the view axis converge under P (a skew keeps them parallel), and P has
    no off-diagonal (shear) terms in its x and y rows."""
    text = _report_text()
    assert "skewing the view space" in text
    P = perspective(45.0, 1.5, N, F)
    assert P[0, 1] == P[0, 2] == P[1, 0] == P[1, 2] == 0.0
    d = np.linspace(2.0, 19.0, 18)
    for offset in (-1.0, 1.0):  # the lines x = +-1, y = 0.5 running away from the camera
        points = np.stack([np.full_like(d, offset), np.full_like(d, 0.5), -d, np.ones_like(d)])
        clip = P @ points
        ndc = clip[:2] / clip[3]
        assert np.all(np.diff(np.abs(ndc[0])) < 0)  # towards the centre
    # x_ndc = c / a * x / d: the gap between the two lines shrinks as 1 / d
    gap = 2 * P[0, 0] / d
    assert gap[-1] / gap[0] == pytest.approx(2.0 / 19.0)
    # any affine map (a skew, a shear) keeps the two parallel: their gap would be constant
    shear = np.array([[1.0, 0.0, 0.3], [0.0, 1.0, 0.2], [0.0, 0.0, 1.0]])
    a = shear @ np.stack([np.full_like(d, -1.0), np.full_like(d, 0.5), -d])
    b = shear @ np.stack([np.full_like(d, 1.0), np.full_like(d, 0.5), -d])
    np.testing.assert_allclose(b[0] - a[0], 2.0)


def test_erratum_15_flat_shading_only_the_shading_is_discontinuous():
    """Flat shading gives the same silhouette and the same visible faces as Gouraud and Phong;
    only the colour jumps at the faces' shared edges."""
    text = _report_text()
    assert "discontinuous surface, with a lot of jagged edges" in text
    mesh = sr.primitives.icosphere(1)  # 80 faces, the low-poly scene's mesh
    camera = sr.Camera(eye=(0.0, 0.0, 3.5), fov_y=45.0, near=N, far=F)
    light = sr.PointLight(position=(7.5, 5.0, 4.5))
    renders = {s: sr.render(mesh, camera, (128, 128), s, light=light) for s in ("flat", "gouraud", "phong")}
    flat = renders["flat"]
    for other in ("gouraud", "phong"):
        np.testing.assert_array_equal(flat.coverage, renders[other].coverage)  # the same silhouette
        np.testing.assert_array_equal(flat.triangle_id, renders[other].triangle_id)
    ids = flat.triangle_id
    same = (ids[:, 1:] == ids[:, :-1]) & (ids[:, 1:] >= 0)
    across = (ids[:, 1:] != ids[:, :-1]) & (ids[:, 1:] >= 0) & (ids[:, :-1] >= 0)
    for name, fb in renders.items():
        jump = np.abs(np.diff(fb.color[..., :3], axis=1)).max(axis=2)
        if name == "flat":
            assert jump[same].max() == 0 and jump[across].max() > 0.05  # one colour per face, steps between
        else:  # continuous: no step across an edge bigger than the gradient's steps inside a face
            assert jump[across].max() <= 1.5 * jump[same].max(), name


def test_erratum_16_resolution_at_the_ends_is_half_a_bucket():
    """At far (depth 1) only the half of unorm24's top bucket below 1 holds distances of
    [near, far]: 7.35e-6 told apart, not the whole bucket's 1.47e-5."""
    q = 1.0 / (2**24 - 1)
    far = float(D.resolution(F, N, F, "unorm24"))
    whole = float(D.linearize(1.0 + q / 2, N, F) - D.linearize(1.0 - q / 2, N, F))
    half = float(D.linearize(1.0, N, F) - D.linearize(1.0 - q / 2, N, F))
    assert whole == pytest.approx(1.47e-5, rel=2e-3) and half == pytest.approx(7.35e-6, rel=2e-3)
    assert far == pytest.approx(half, rel=1e-9)
    # brute force: the distances in [near, far] that store the top code span 7.35e-6
    d = np.linspace(F - 3e-5, F, 300001)
    top = d[D.encode(D.window_depth(d, N, F), "unorm24") == 2**24 - 1]
    assert F - top.min() == pytest.approx(far, rel=1e-3)
    # and at near the bottom code 0 likewise
    assert float(D.resolution(N, N, F, "unorm24")) == pytest.approx(
        float(D.linearize(q / 2, N, F) - N), rel=1e-9)


def test_report_printed_matrix_checks_its_numbers():
    from helpers import refused

    refused(lambda: D.report_printed_matrix(45.0, "x", 1.5, 20.0), "aspect: expected a finite number")
    refused(lambda: D.report_printed_matrix(45.0, 1.0, 1.5, 20.0, u_x=0), "u_x: expected a finite non-zero number")
    refused(lambda: D.report_printed_matrix(45.0, 1.0, 1.5, 20.0, f_x=None), "f_x: expected a finite number")
    for fov in (0, -10, 180, 200, "45", None):  # 180: tan(90 degrees), as validate_projection refuses
        refused(lambda: D.report_printed_matrix(fov, 1.0, 1.5, 20.0), "fov: expected degrees in the open interval (0, 180)")


def test_command_plot_with_a_separation_draws_it(tmp_path, capsys):
    """--plot with --separation wrote nothing, silently (the z-fighting table returned first). It
    draws the resolution curves with the separation S and each format's 'told apart until' and
    'may fight from' marks; a plot without them differs."""
    if not running_in_ci():
        pytest.importorskip("matplotlib")
    from softraster.commands.depth import separation_report

    marked, plain = tmp_path / "zsep.png", tmp_path / "plain.png"
    assert main(["depth", "--near", "0.1", "--far", "100", "--separation", "6e-4", "--plot", str(marked)]) == 0
    out = capsys.readouterr().out
    assert "told apart until" in out and f"{marked}: Fig. 5, Fig. 6 and resolution curves, with the separation" in out
    assert main(["depth", "--near", "0.1", "--far", "100", "--plot", str(plain), "--json"]) == 0
    capsys.readouterr()
    assert marked.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and marked.read_bytes() != plain.read_bytes()
    assert main(["depth", "--near", "0.1", "--far", "100", "--separation", "6e-4", "--json",
                 "--plot", str(tmp_path / "j.png")]) == 0
    assert json.loads(capsys.readouterr().out)["separation"] == json.loads(json.dumps(
        separation_report(6e-4, 0.1, 100.0)))  # --json prints the report, the plot beside it
    assert (tmp_path / "j.png").exists()
    # what is drawn: S as a level, and each format's marks at the report's distances, named in the legend
    from softraster.commands.depth import depth_figure

    report = separation_report(6e-4, 0.1, 100.0)
    axes = depth_figure(0.1, 100.0, separation=report).axes[2]
    marks = {line.get_label(): line for line in axes.get_lines()}
    level = marks["separation S = 0.0006"]
    assert list(level.get_ydata()) == [6e-4, 6e-4]
    for fmt, entry in report["formats"].items():
        for key, words in (("told_apart_until", "told apart until"), ("may_fight_from", "may fight from")):
            if entry[key] is None:
                continue
            line = marks[f"{fmt}: {words} {entry[key]:.4g}"]
            assert list(line.get_xdata()) == [entry[key], entry[key]], (fmt, key)
    assert "reversed_float32: told apart up to far" in marks  # never fights: said, not drawn
    assert not [label for label in {line.get_label() for line in depth_figure(0.1, 100.0).axes[2].get_lines()}
                if "told apart" in label or "separation" in label]


def test_the_table_says_what_its_rows_could_be_taken_for(capsys):
    """The default table shows unorm24 with an abs error of 1e-15 at 5.2 and 12.6 (their depths
    happen to be codes: 2^24 - 1 is a multiple of 13 and 21), a smaller resolution at far than a
    row before (half a bucket) and float32's 9.7e-46 at near: each said under the tables."""
    from softraster.commands.depth import table, table_notes

    assert main(["depth"]) == 0
    out = capsys.readouterr().out
    assert "(unorm24 at 5.2, 12.6) means the depth of that distance happens to be a value the format stores" in out
    assert "the first and last rows' resolutions are half a bucket" in out
    rows = table(1.5, 20.0, 11, "linear", "perspective")
    exact = [d for d, e in zip(rows["distance"], rows["formats"]["unorm24"]["abs_error"]) if e <= 1e-12 * d]
    assert np.allclose(exact[1:-1], [5.2, 12.6])  # the rows the note names: checked, not assumed
    assert not any("happens to be" in line for line in table_notes(table(1.5, 20.0, 7, "geometric", "perspective")))


def test_the_float32_form_is_a_few_ulps_from_what_the_pipeline_stores():
    """docs/depth.md: window_depth's float32 form is not the renderer's arithmetic: a plane at
    distance d facing the camera is stored with softraster's own roundings (0 at near, where the
    form gives 2^-24; 0.930232525 at 10.75, where it gives 0.930232584)."""
    import warnings

    for distance, stored, form in ((1.5, 0.0, 2.0 ** -24), (10.75, 0.9302325248718262, 0.930232584476471)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sr.SoftrasterWarning)
            fb = sr.render(sr.primitives.plane(), sr.Camera(eye=(0.0, 0.0, distance), target=(0.0, 0.0, 0.0),
                                                          near=N, far=F), (8, 8), "depth")
        assert float(fb.depth[4, 4]) == stored
        assert float(D.window_depth(np.float32(distance), N, F)) == pytest.approx(form, abs=1e-12)


# --- round five of planted bugs: the survivors' tests ---------------------------------------------



def _exact_window_depth(d, n=N, f=F) -> Fraction:
    """The perspective window depth f (d - n) / (d (f - n)) in exact rational arithmetic."""
    d, n, f = Fraction(d), Fraction(n), Fraction(f)
    return f * (d - n) / (d * (f - n))


@pytest.mark.parametrize("fmt, codes", [("unorm8", 255), ("unorm16", 65535)])
def test_unorm_crossing_distance_is_where_one_code_spans_the_step(fmt, codes):
    """The analytic resolution of a unorm buffer of 2^b - 1 steps is q d^2 / |b| with q = 1 / (2^b - 1)
    and b = -n f / (f - n): it equals the step at d^2 = step (2^b - 1) n f / (f - n), computed here
    in exact rationals (for unorm8 a code count of 2^8 instead of 2^8 - 1 moves it by 0.2 %)."""
    step = Fraction(1, 100)
    n, f = Fraction(N), Fraction(F)
    squared = step * codes * n * f / (f - n)
    assert D.unorm_crossing_distance(0.01, N, F, fmt) == pytest.approx(float(squared) ** 0.5, rel=1e-13)


def test_depth_share_is_the_same_whichever_distance_comes_first():
    """The share of the depth range between two distances is |depth(d1) - depth(d0)|, positive
    and symmetric in the two (exact rationals of f (d - n) / (d (f - n)) as the truth)."""
    expected = float(_exact_window_depth(8.0) - _exact_window_depth(2.0))
    assert D.depth_share(2.0, 8.0, N, F) == pytest.approx(expected, rel=1e-14)
    assert D.depth_share(8.0, 2.0, N, F) == pytest.approx(expected, rel=1e-14)
    shares = D.depth_share(np.array([2.0, 8.0]), np.array([8.0, 2.0]), N, F)
    np.testing.assert_allclose(shares, [expected, expected], rtol=1e-14)


def test_limit_distance_is_near_when_the_step_is_never_told_apart():
    """A step far below the 8-bit resolution at near (half a bucket there: the distances of depths
    [0, 0.5 / 255], d(z) = n f / (f - z (f - n)) exactly) is lost from the first distance on: the
    limit is near itself, not the next sample of the search grid."""
    n, f = Fraction(N), Fraction(F)
    z = Fraction(1, 2 * 255)
    half_bucket = n * f / (f - z * (f - n)) - n
    step = 1e-6
    assert half_bucket > step  # the precondition, exactly
    assert D.limit_distance(step, N, F, "unorm8") == N
    assert D.limit_distance(step, N, F, "unorm8", samples=3) == N


def test_depth_command_table_z_prime_is_the_distance_over_far():
    """The table's Z' column is the report's Z' = z_e / far: near / far at the first row, 1 at the
    last, d / far between (the linearization inverts the mapping to a few ulps)."""
    from softraster.commands.depth import table

    rows = table(N, F, samples=5)
    np.testing.assert_allclose(rows["z_prime"], rows["distance"] / F, rtol=1e-12)
    assert rows["z_prime"][0] == pytest.approx(N / F, rel=1e-12) and rows["z_prime"][-1] == pytest.approx(1.0, rel=1e-12)
