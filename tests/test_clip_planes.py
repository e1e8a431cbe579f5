"""One clip plane at a time (issue 17, gap 4): a triangle that only the near plane cuts, and one
for each other plane alone, against the brute-force ray caster of tests/reference.py.

The ``crosses_near`` case of test_clipping.py is also cut by the side planes, which remove the
same part, so it passed without a near-plane pass. Here each triangle lies inside five of the six
half-spaces ``-w <= x, y, z <= w`` (checked with exact rational distances, computed here from the
inequalities, not from softraster's plane table), so the plane under test is the only one that
cuts it, and it has one corner outside, so the clipped polygon is a quadrilateral (two fan
triangles). For the near and far planes the part cut off projects inside the viewport onto many
pixel centres (counted independently), so a missing pass draws them.

Bounds against the reference, with their reasons (measured on these cases: depth 1.7e-7,
barycentrics 6e-8 at most):

* depth: 1e-6. softraster's depth is llvmpipe's float32 plane through float32 window depths of
  float32 clip coordinates (the clipper's new corners included), the reference's exact float64:
  a few float32 ulps of values <= 1 (2^-24 = 6e-8 each) plus the plane's slope times the 1/512
  pixel the snapping moves an edge;
* barycentrics: 1e-6. softraster's are float64 from the float32 window positions of float32 clip
  corners; one ulp of a window position (2^-19 px below 48 px) over a triangle 15 to 40 pixels
  high moves a barycentric by ~1e-7.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import softraster as sr
from reference import brute_force

SIZE = (48, 40)

#: Each plane as "coordinate index, sign": inside when sign * coordinate <= w.
PLANES = {"right": (0, 1), "left": (0, -1), "top": (1, 1), "bottom": (1, -1), "far": (2, 1), "near": (2, -1)}

#: Per plane a triangle in clip space (x, y, z, w), its first corner alone outside that plane.
TRIANGLES = {
    "right": [(1.5, 0.1, 0.2, 1.2), (-0.6, -0.7, -0.3, 1.0), (-0.2, 0.8, 0.4, 1.6)],
    "left": [(-1.6, -0.2, 0.1, 1.1), (0.7, -0.6, 0.3, 1.4), (0.3, 0.7, -0.2, 0.9)],
    "top": [(0.1, 1.7, 0.2, 1.3), (-0.8, -0.5, 0.1, 1.0), (0.7, -0.6, -0.3, 1.5)],
    "bottom": [(-0.2, -1.8, -0.1, 1.2), (0.8, 0.5, 0.2, 1.6), (-0.7, 0.6, 0.3, 1.0)],
    "far": [(0.7, 0.8, 3.0, 1.0), (-1.0, -0.9, -0.6, 1.2), (0.9, -0.8, 0.0, 1.0)],
    "near": [(0.7, 0.8, -3.0, 1.0), (-1.0, -0.9, 0.6, 1.2), (0.9, -0.8, 0.0, 1.0)],
}


def exact(triangle) -> list[tuple[Fraction, ...]]:
    return [tuple(Fraction(float(np.float32(c))) for c in corner) for corner in triangle]


def distance(corner, plane) -> Fraction:
    """w - sign * coordinate: >= 0 inside the half-space."""
    axis, sign = PLANES[plane]
    return corner[3] - sign * corner[axis]


def clip_polygon_exact(polygon, plane):
    """Sutherland-Hodgman against one half-space, in exact rationals."""
    result = []
    for k, current in enumerate(polygon):
        following = polygon[(k + 1) % len(polygon)]
        d0, d1 = distance(current, plane), distance(following, plane)
        if d0 >= 0:
            result.append(current)
        if (d0 >= 0) != (d1 >= 0):
            t = d0 / (d0 - d1)
            result.append(tuple(a + t * (b - a) for a, b in zip(current, following)))
    return result


def clip(triangle) -> np.ndarray:
    return np.array(triangle, np.float32)


@pytest.mark.parametrize("plane", sorted(TRIANGLES))
def test_the_case_is_cut_by_its_plane_alone(plane):
    """Independent of softraster: every corner inside the other five half-spaces (so the triangle,
    their convex hull, is too), exactly one corner outside this plane, w > 0 everywhere."""
    corners = exact(TRIANGLES[plane])
    assert all(corner[3] > 0 for corner in corners)
    for other in PLANES:
        distances = [distance(corner, other) for corner in corners]
        if other == plane:
            assert sum(d < 0 for d in distances) == 1 and distances[0] < 0
        else:
            assert all(d > 0 for d in distances), other
    assert len(clip_polygon_exact(corners, plane)) == 4


def cut_off_centres(triangle, plane) -> int:
    """Pixel centres inside the triangle's projection whose ray meets it beyond the plane (near:
    z / w < -1, far: z / w > 1), in float64 without softraster: the pixels a missing pass draws."""
    corners = np.array(triangle, np.float64)
    width, height = SIZE
    x_ndc = (np.arange(width) + 0.5) * 2 / width - 1
    y_ndc = (np.arange(height) + 0.5) * 2 / height - 1
    xs, ys = np.meshgrid(x_ndc, y_ndc)
    # barycentrics b of the ray's point: sum b_k (C_k.x - x C_k.w) = 0, same in y, sum b_k = 1
    a = np.stack([corners[:, 0] - xs[..., None] * corners[:, 3], corners[:, 1] - ys[..., None] * corners[:, 3],
                  np.ones(xs.shape + (3,))], axis=-2)
    b = np.linalg.solve(a, np.broadcast_to([0.0, 0.0, 1.0], xs.shape + (3,))[..., None])[..., 0]
    point = b @ corners
    beyond = point[..., 2] < -point[..., 3] if plane == "near" else point[..., 2] > point[..., 3]
    return int(((b >= 0).all(axis=-1) & beyond).sum())


@pytest.mark.parametrize("plane", sorted(TRIANGLES))
def test_one_plane_cuts_a_quadrilateral_that_matches_the_reference(plane):
    triangle = TRIANGLES[plane]
    faces = np.array([[0, 1, 2]])
    fragments, stats = sr.rasterize_clip(clip(triangle), faces, SIZE)
    assert stats["triangles_rasterized"] == 2, "the plane cut the triangle into a quadrilateral: two triangles"
    reference_id, reference_depth, reference_bary, margin = brute_force(clip(triangle).astype(np.float64), faces, SIZE)
    ids = fragments.image(fragments.face, -1, np.int64)
    depth = fragments.image(fragments.depth, 1.0, np.float32)
    bary = fragments.image(fragments.bary, 0.0, np.float64)
    clear = margin >= 1.0 / 128  # pixel centres farther than the snapping can move an edge
    assert not np.any((ids != reference_id) & clear), f"{int(((ids != reference_id) & clear).sum())} pixels differ"
    both = (ids >= 0) & (reference_id >= 0)
    assert both.sum() > 100
    np.testing.assert_allclose(depth[both], reference_depth[both], rtol=0, atol=1e-6)
    np.testing.assert_allclose(bary[both], reference_bary[both], rtol=0, atol=1e-6)
    if plane in ("near", "far"):
        assert cut_off_centres(triangle, plane) > 50
        # none of those is drawn, and the survivors lie in the depth range
        assert np.all(fragments.depth >= 0) and np.all(fragments.depth <= 1)


@pytest.mark.parametrize("seed", range(3))
def test_fragment_depths_stay_in_the_depth_range_where_the_clipper_cuts(seed):
    """Fragments.depth is window depth in [0, 1] (softraster/fragments.py): a piece the near plane
    cuts has depth 0 along the cut, and a pixel centre the *snapped* piece covers can lie just
    outside the unsnapped one, where its depth plane is below 0; the clamp of the depth range
    brings it back, as llvmpipe does. Random clip-space triangles crossing every plane and w = 0
    (the cases of test_gl_parity's random test, on the CPU): none outside [0, 1] (measured: in
    each seed one visible pixel at depth exactly 0.0, at -2.3e-5 to -1.4e-4 without the clamp)."""
    rng = np.random.default_rng(seed)
    count = 300
    w = rng.uniform(-0.5, 2.0, size=(count * 3, 1))
    xyz = rng.uniform(-1.6, 1.6, size=(count * 3, 3)) * np.abs(w)
    coordinates = np.concatenate([xyz, w], axis=1).astype(np.float32)
    fragments, _ = sr.rasterize_clip(coordinates, np.arange(count * 3).reshape(count, 3), (97, 61))
    assert fragments.count > 1000
    assert np.all((fragments.depth >= 0) & (fragments.depth <= 1))
    assert np.count_nonzero((fragments.depth == 0) | (fragments.depth == 1)) > 0  # the clamp was needed
