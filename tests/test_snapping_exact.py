"""Off-grid vertices on the CPU: coverage against an exact rational count (issue 17, gap 3).

Most coverage tests put their vertices on the 1/256 grid, where the rounding of the snapping never
matters. Here the window positions are dyadic rationals off that grid (multiples of 1/4096),
many exactly halfway between two 1/256 steps, and the expected coverage is computed with
``fractions.Fraction`` and Python integers only, from the rules of docs/conventions.md:

* snapping: ``X = round_half_even((x - 1/2) * 256)`` (Python's ``round`` of a Fraction rounds
  half to even), so pixel (i, j)'s centre is the integer point (256 i, 256 j);
* zero snapped area: nothing drawn;
* edge functions in exact integers, a centre on an edge drawn only for left edges (``dy < 0``)
  and bottom edges (``dy == 0``, ``dx > 0``) of the counter-clockwise triangle.

The positions are chosen so that float32 holds every step of the pipeline's viewport transform
exactly (checked in :func:`clip_of`), so the rational reference and the float32 pipeline see the
same numbers. Each set of triangles is also checked to *discriminate*: the same reference with
another snapping rule (floor, ties rounded up, 4 sub-pixel bits) must predict other pixels.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import softraster as sr
from helpers import covered_centres

SIZE = (32, 32)
STEP = Fraction(1, 256)
HALF_STEP = Fraction(1, 512)


def round_half_even(value: Fraction) -> int:
    return round(value)


def round_floor(value: Fraction) -> int:
    return value.numerator // value.denominator


def round_half_up(value: Fraction) -> int:
    return round_floor(value + Fraction(1, 2))


def snapped(point, rounding=round_half_even, scale=256) -> tuple[int, int]:
    """Window (x, y) as Fractions -> fixed point in units of 1/256 pixel, relative to pixel centres.
    ``scale`` other than 256: snap to 1/scale, expressed in 1/256 units again."""
    x, y = point
    factor = 256 // scale
    return (rounding((x - Fraction(1, 2)) * scale) * factor, rounding((y - Fraction(1, 2)) * scale) * factor)


def exact_coverage(triangle, size=SIZE, rounding=round_half_even, scale=256) -> set[tuple[int, int]]:
    """The pixels (i, j) (j from the bottom) whose centres the triangle covers, exactly."""
    return covered_centres([snapped(p, rounding, scale) for p in triangle], size)


def clip_of(triangle, size=SIZE) -> np.ndarray:
    """Clip coordinates (3, 4) float32 (w = 1) whose window positions are exactly ``triangle``.
    Checks that float32 holds x_ndc = 2 x / W - 1 and x_ndc * W / 2 + W / 2 exactly."""
    width, height = size
    rows = []
    for x, y in triangle:
        ndc = [2 * x / width - 1, 2 * y / height - 1]
        as_float = [np.float32(float(v)) for v in ndc]
        assert all(Fraction(float(f)) == v for f, v in zip(as_float, ndc)), (x, y)
        back = [as_float[0] * np.float32(width / 2) + np.float32(width / 2),
                as_float[1] * np.float32(height / 2) + np.float32(height / 2)]
        assert Fraction(float(back[0])) == x and Fraction(float(back[1])) == y, (x, y)
        rows.append([*as_float, np.float32(0.0), np.float32(1.0)])
    return np.array(rows, np.float32)


def pipeline_coverage(triangle, size=SIZE) -> set[tuple[int, int]]:
    fragments, _ = sr.rasterize_clip(clip_of(triangle, size), np.array([[0, 1, 2]]), size)
    width = size[0]
    return {(int(p % width), int(p // width)) for p in fragments.pixel}


def F(value) -> Fraction:
    return Fraction(value)


C = Fraction(1, 2)  # a pixel centre offset
#: Hand-made triangles whose edges sit on or next to rows and columns of pixel centres once
#: snapped: half steps (ties) above and below a centre, and 0.25 / 0.75 steps either side.
HAND_MADE = {
    # bottom edge 0.5 step above row 5's centres: a tie, rounds to the even 1280 = on the centres
    # (bottom edges own their centres: row 5 drawn); ties-up would give 1281 (row 5 not drawn)
    "bottom_edge_tie_to_even_on_centres": [(F(2) + C, 5 + C + HALF_STEP), (F(20) + C, 5 + C + HALF_STEP), (F(11), F(18))],
    # 1.5 steps above: a tie that rounds up to the even 1282: off the centres (row 5 not drawn)
    "bottom_edge_tie_to_even_off_centres": [(F(2) + C, 5 + C + 3 * HALF_STEP), (F(20) + C, 5 + C + 3 * HALF_STEP), (F(11), F(18))],
    # left edge 0.75 steps right of column 4's centres: rounds to 1025, off them; floor gives 1024
    "left_edge_three_quarters": [(4 + C + Fraction(3, 4) * STEP, F(3)), (F(24), F(14)), (4 + C + Fraction(3, 4) * STEP, F(26))],
    # left edge 0.25 steps right: rounds back onto the centres (column 4 drawn)
    "left_edge_one_quarter": [(4 + C + Fraction(1, 4) * STEP, F(3)), (F(24), F(14)), (4 + C + Fraction(1, 4) * STEP, F(26))],
    # left edge a half step right: tie to the even 1024, on the centres; ties-up gives 1025
    "left_edge_tie": [(4 + C + HALF_STEP, F(3)), (F(24), F(14)), (4 + C + HALF_STEP, F(26))],
    # top edge 0.75 steps above row 20's centres: 5121, row 20 drawn; floor gives 5120 (on the
    # centres of a top edge: not drawn)
    "top_edge_three_quarters": [(F(3), F(4)), (F(27), F(4)), (F(15), 20 + C + Fraction(3, 4) * STEP)],
    # right edge 0.5 step left of column 25's centres: 6399.5 -> 6400 (odd neighbour 6399 lost)
    "right_edge_tie_odd": [(F(5), F(2)), (25 + C - HALF_STEP, F(2)), (25 + C - HALF_STEP, F(29))],
    # a sliver collinear only once snapped (all y within 0.5 step of row 1's centres): nothing drawn
    "collinear_once_snapped": [(1 + C, 1 + C), (20 + C, 1 + C + Fraction(3, 8) * STEP),
                               (10 + C, 1 + C + Fraction(1, 8) * STEP)],
    # a long thin triangle with every corner on a half step
    "thin_all_ties": [(1 + C + HALF_STEP, 2 + C + 3 * HALF_STEP), (30 + C - 5 * HALF_STEP, 3 + C + HALF_STEP),
                      (2 + C + 7 * HALF_STEP, 29 + C - HALF_STEP)],
}


def random_triangles(seed: int, count: int) -> list:
    """Corners at multiples of 1/4096 in [0.5, 31.5]^2; a third of the coordinates moved to the
    nearest half step of 1/256 (a rounding tie of the snapping)."""
    rng = np.random.default_rng(seed)
    triangles = []
    for _ in range(count):
        corners = []
        for _ in range(3):
            point = []
            for _ in range(2):
                value = Fraction(int(rng.integers(2048, 31 * 4096 + 2048)), 4096)
                if rng.random() < 1 / 3:  # onto a tie: (value - 1/2) * 256 = n + 1/2
                    value = Fraction(1, 2) + (round_floor((value - Fraction(1, 2)) * 256) + Fraction(1, 2)) / 256
                point.append(value)
            corners.append(tuple(point))
        triangles.append(corners)
    return triangles


def discriminates(triangles) -> dict[str, bool]:
    """Whether another snapping rule predicts other pixels for some triangle of the set."""
    rules = {"floor": (round_floor, 256), "ties_up": (round_half_up, 256), "4_bits": (round_half_even, 16)}
    return {name: any(exact_coverage(t, SIZE, rounding, scale) != exact_coverage(t) for t in triangles)
            for name, (rounding, scale) in rules.items()}


@pytest.mark.parametrize("name", sorted(HAND_MADE))
@pytest.mark.parametrize("winding", ["ccw", "cw"])
def test_hand_made_off_grid_triangles_cover_exactly_the_rational_pixels(name, winding):
    triangle = HAND_MADE[name] if winding == "ccw" else HAND_MADE[name][::-1]
    expected = exact_coverage(triangle)
    assert pipeline_coverage(triangle) == expected
    if name != "collinear_once_snapped":
        assert len(expected) > 20
    else:
        assert not expected


def test_the_hand_made_set_tells_every_wrong_snapping_rule_apart():
    assert discriminates(list(HAND_MADE.values())) == {"floor": True, "ties_up": True, "4_bits": True}
    # and each edge case says what its comment says
    tie_on = exact_coverage(HAND_MADE["bottom_edge_tie_to_even_on_centres"])
    tie_off = exact_coverage(HAND_MADE["bottom_edge_tie_to_even_off_centres"])
    assert any(j == 5 for _, j in tie_on) and not any(j == 5 for _, j in tie_off)
    assert not any(j == 5 for _, j in exact_coverage(HAND_MADE["bottom_edge_tie_to_even_on_centres"], rounding=round_half_up))
    assert not any(i == 4 for i, _ in exact_coverage(HAND_MADE["left_edge_three_quarters"]))
    assert any(i == 4 for i, _ in exact_coverage(HAND_MADE["left_edge_three_quarters"], rounding=round_floor))
    assert any(i == 4 for i, _ in exact_coverage(HAND_MADE["left_edge_tie"]))


@pytest.mark.parametrize("seed", range(3))
def test_random_off_grid_triangles_cover_exactly_the_rational_pixels(seed):
    triangles = random_triangles(seed, 48)
    assert discriminates(triangles) == {"floor": True, "ties_up": True, "4_bits": True}
    drawn = 0
    for triangle in triangles:
        expected = exact_coverage(triangle)
        assert pipeline_coverage(triangle) == expected, triangle
        drawn += len(expected)
    assert drawn > 500


def test_off_grid_shared_edges_are_watertight():
    """A fan of triangles around an off-grid centre vertex, every corner off the grid: each pixel
    centre of the union is drawn exactly once (the union computed exactly too)."""
    centre = (15 + C + HALF_STEP, 16 + C - HALF_STEP)
    ring = [(15 + C + Fraction(round(9 * np.cos(a) * 4096), 4096) + HALF_STEP,
             16 + C + Fraction(round(9 * np.sin(a) * 4096), 4096)) for a in np.linspace(0, 2 * np.pi, 12)[:-1]]
    triangles = [[centre, ring[k], ring[(k + 1) % len(ring)]] for k in range(len(ring))]
    counts: dict = {}
    for triangle in triangles:
        drawn = pipeline_coverage(triangle)
        assert drawn == exact_coverage(triangle)
        for pixel in drawn:
            counts[pixel] = counts.get(pixel, 0) + 1
    assert set(counts.values()) == {1} and len(counts) > 150
