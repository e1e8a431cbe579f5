"""The occlusion test (softraster.occlusion) on planted scenes made for its special cases, each
checked against an independent truth: the render with the culling off (``occlusion.ENABLED =
False``, and the one-pass :func:`~softraster.depth_buffer.depth_test`), bit for bit, and a brute
force over the skipped triangles (each of their fragments must fail against pass 1's buffer).

* exact ties: a back face drawn *before* the front faces, at their very depth, keeps its pixels
  (GL_LESS / GL_GREATER: the triangle drawn first wins a tie), and its bound equals the stored
  order exactly (unorm codes, and float32 at the clamped ends 0 and 1), so only the strict
  comparison keeps it;
* a box spanning exactly 3 cells at a level (the level boundary of the 2 x 2 test and of the
  8 x 8 cell test), its middle cell empty;
* a large back face whose only visible pixels are centres on its inclusive (left) edge, in a cell
  that holds nothing else of it: the cell test's fill-rule bound there is E + inclusive = 1;
* the margin of the bound against fma32's roundings, brute force at every pixel of a wide box far
  from x = 0 (and y = 0).

The triangles are planted directly as :class:`~softraster.triangle_setup.SetupTriangles` (corners
in pixel units, constant depth planes), so that every depth, edge value and box is exact.
"""

from __future__ import annotations

import numpy as np
import pytest

from softraster import occlusion
from softraster.depth_buffer import (cleared_buffer, depth_setup, depth_test, fold_chunks, fragment_keys)
from softraster.interpolate import fragcoord_depth
from softraster.rasterize import pixel_bounds, rasterize
from softraster.triangle_setup import SetupTriangles, signed_area
from test_occlusion import triangle_problems

SUBPIXEL = 256


def planted(shapes) -> SetupTriangles:
    """SetupTriangles in draw order from ``shapes``: (corners, depth, front) with corners three
    (x, y) in pixel units (pixel (i, j)'s centre is (i, j); multiples of 1/256), depth the constant
    window depth (float32), front True for counter-clockwise (pass 1), False for clockwise (the
    corners are reordered to the winding asked for)."""
    fixed, planes = [], []
    for corners, depth, front in shapes:
        corner = np.rint(np.asarray(corners, np.float64) * SUBPIXEL).astype(np.int64)[None]
        area = int(signed_area(corner)[0])
        assert area != 0
        if (area > 0) != front:
            corner = corner[:, ::-1]
        fixed.append(corner[0])
        planes.append((np.float32(depth), 0.0, 0.0))
    fixed = np.array(fixed, np.int64)
    count = fixed.shape[0]
    area = signed_area(fixed)
    plane = np.array(planes, np.float32)
    window = np.concatenate([fixed / SUBPIXEL + 0.5, np.repeat(plane[:, None, :1], 3, axis=1)], axis=2)
    major = lambda a: np.ascontiguousarray(a.T).T  # component-major, as SetupTriangles stores them
    return SetupTriangles(fixed=major(fixed), orientation=np.sign(area).astype(np.int64), area=np.abs(area),
                          window=major(window.astype(np.float32)), depth_plane=major(plane),
                          inv_w=major(np.ones((count, 3))), weights=None, piece=None,
                          face=np.arange(count, dtype=np.int64))


def quad(x0, y0, x1, y1, depth, front=True):
    """Two triangles covering exactly the pixel centres x0..x1, y0..y1 (corners on half pixels)."""
    a, b, c, d = (x0 - 0.5, y0 - 0.5), (x1 + 0.5, y0 - 0.5), (x1 + 0.5, y1 + 0.5), (x0 - 0.5, y1 + 0.5)
    return [((a, b, c), depth, front), ((a, c, d), depth, front)]


def transposed(shapes):
    """The same scene mirrored in the diagonal x = y (x and y swapped; windings kept)."""
    return [([(y, x) for x, y in corners], depth, front) for corners, depth, front in shapes]


def problems(triangles: SetupTriangles, size, setup, monkeypatch) -> list[str]:
    """What is wrong with the occlusion test on these triangles (empty: nothing): its result
    against the culling-off render (ENABLED = False), bit for bit, then test_occlusion.py's brute
    force: the one-pass depth_test, and the skipped triangles' fragments against pass 1's buffer and
    the final one (each must fail: a greater key)."""
    found = []
    culled_keys = occlusion.occlusion_key_buffer(triangles, size, setup)
    with monkeypatch.context() as patch:
        patch.setattr(occlusion, "ENABLED", False)
        off_keys = occlusion.occlusion_key_buffer(triangles, size, setup)
    if culled_keys.keys.tobytes() != off_keys.keys.tobytes():
        found.append("keys differ from ENABLED = False")
    return found + triangle_problems(triangles, size, setup)[0]  # the brute force of test_occlusion.py


def shown(triangles, size, setup, triangle: int) -> int:
    """Pixels triangle ``triangle`` keeps in the culling-off render (the scene means something)."""
    width, height = size
    plain = depth_test(rasterize(triangles, size), triangles, width * height, setup, width)
    return int(np.count_nonzero(plain.triangle == triangle))


# 1. exact ties: the bound equals the stored order (unorm codes; float32 at the ends of [0, 1])

# unorm: depths at a code (code / (2^b - 1)); unorm24's margin is about 4 z codes, so z is small there
TIES = [("unorm16", "standard", 30000 / 65535), ("unorm24", "standard", 838861 / 16777215),
        ("unorm16", "reversed", 45875 / 65535), ("unorm24", "reversed_infinite", 838861 / 16777215),
        ("float32", "standard", 0.0), ("float32", "reversed", 1.0)]


@pytest.mark.parametrize("large", [False, True], ids=["small_box", "large_box"])
@pytest.mark.parametrize("depth_format,depth_mode,depth", TIES, ids=[f"{f}-{m}" for f, m, _ in TIES])
def test_a_back_face_drawn_first_at_the_front_faces_depth_keeps_its_pixels(monkeypatch, depth_format, depth_mode,
                                                                             depth, large):
    """A back face drawn before the front faces covering the whole frame at the same constant depth
    wins every pixel it covers (the tie goes to the triangle drawn first), though every cell of the
    pyramid holds exactly its bound: nothing may be culled at an equal order."""
    setup = depth_setup(depth_format, depth_mode)
    size = (96, 80)
    corners = [(3.5, 2.5), (90.5, 10.5), (20.5, 75.5)] if large else [(3.5, 2.5), (30.5, 5.5), (10.5, 20.5)]
    triangles = planted([(corners, depth, False)] + quad(0, 0, size[0] - 1, size[1] - 1, depth))
    triangle, = np.flatnonzero(triangles.orientation < 0)
    bounds = pixel_bounds(triangles.fixed, size)
    near = occlusion.nearest_orders(triangles, np.array([triangle]), bounds[:, [triangle]], setup)
    held = occlusion.occlusion_pyramid(_pass_one(triangles, size, setup), size)[-1][0, 0]
    assert near[0] == held, "the bound is the stored order exactly (the tie the scene is made for)"
    assert shown(triangles, size, setup, triangle) > 0
    assert problems(triangles, size, setup, monkeypatch) == []


def _pass_one(triangles, size, setup):
    width, height = size
    buffer = cleared_buffer(width * height, setup)
    fold_chunks(buffer, rasterize(triangles, size, only=triangles.orientation > 0), fragment_keys(triangles, setup))
    return buffer


# 2. boxes spanning exactly 3 cells at a level, the middle one empty

@pytest.mark.parametrize("axis", ["x", "y"])
@pytest.mark.parametrize("depth_format,depth_mode", [("float32", "standard"), ("unorm16", "reversed")])
def test_a_box_of_three_cells_sees_its_middle_cell(monkeypatch, axis, depth_format, depth_mode):
    """The back face's box spans pixels 4..20 (level-0 cells 0, 1 and 2, 3 cells: too many for the
    2 x 2 test at that level); cells 0 and 2 are wholly covered by nearer front faces, cell 1 by
    nothing, and the back face shows there."""
    setup = depth_setup(depth_format, depth_mode)
    near, far = (0.25, 0.5) if not setup.reversed else (0.75, 0.5)
    size = (32, 32)
    shapes = [([(3.5, 0.5), (20.5, 0.5), (12.0, 6.5)], far, False)] + quad(0, 0, 7, 7, near) + quad(16, 0, 23, 7, near)
    if axis == "y":
        shapes = transposed(shapes)
    triangles = planted(shapes)
    assert shown(triangles, size, setup, 0) > 0
    assert problems(triangles, size, setup, monkeypatch) == []


@pytest.mark.parametrize("axis", ["x", "y"])
def test_a_box_of_nine_cells_sees_its_last_cell(monkeypatch, axis):
    """The cell test's level boundary (FINE_CELLS = 8 cells a side): a box of level-0 cells
    1..9 (9 cells: too many at level 0) whose 2 x 2 test fails; every cell but the last is covered
    by a nearer front face, and the back face shows in the last one."""
    setup = depth_setup("float32", "standard")
    size = (96, 16)
    # box x 8..79: cells 1..9 at level 0 (0..4 at level 1); the front face covers x 0..71, y 0..15
    shapes = [([(7.5, 0.5), (79.5, 0.5), (40.0, 6.5)], 0.5, False)] + quad(0, 0, 71, 15, 0.25)
    if axis == "y":
        shapes, size = transposed(shapes), size[::-1]
    triangles = planted(shapes)
    assert shown(triangles, size, setup, 0) > 0
    assert problems(triangles, size, setup, monkeypatch) == []


# 3. the bound's margin over a wide box far from x = 0

@pytest.mark.parametrize("axis", ["x", "y"])
def test_the_margin_covers_fma32_at_every_pixel_of_a_wide_box(axis):
    """nearest_depths' margin covers the roundings of the fragment depth (fma32, twice) at every
    pixel centre (i, j) of the box it is given (the module docstring: S sums |a0| and the slopes
    times i_max, j_max of the box), brute force against the exact plane (float64: exact here).
    The box reaches x = 2000 (y = 2000) while the triangle's corners stay near 0: a large slope
    across the box, where the depth before the clamp is ~3000 and fma32 rounds by up to 2^-13.
    (A box of pixel_bounds never reaches past its corners, x_max <= floor(max x_k) <= max |x_k|, so
    on renders the corners' reach alone covers it; this pins the box's own part of the formula.)"""
    setup = depth_setup("float32", "standard")
    slope = np.float32(1.5) + np.float32(2.0 ** -20 * 3)  # products with bits below float32's
    plane = (np.float32(0.5), slope, np.float32(0.0))
    triangles = planted([([(0.5, 0.5), (9.5, 0.5), (0.5, 9.5)], 0.5, False)])
    box = np.array([[0], [0], [2000], [10]], np.int64)
    if axis == "y":
        plane, box = (plane[0], plane[2], plane[1]), box[[1, 0, 3, 2]]
    triangles.depth_plane[0] = plane
    near, margin, known = occlusion.nearest_depths(triangles, np.array([0]), box, setup)
    assert known[0]
    i, j = np.meshgrid(np.arange(box[0, 0], box[2, 0] + 1), np.arange(box[1, 0], box[3, 0] + 1))
    i, j = i.ravel(), j.ravel()
    planes = np.repeat(np.array([plane], np.float32), i.size, axis=0)
    depth = fragcoord_depth(planes, i, j).astype(np.float64)
    exact = np.float64(plane[0]) + np.float64(plane[1]) * i + np.float64(plane[2]) * j
    error = np.abs(depth - exact)
    assert error.max() > 2.0 ** -16, "the scene rounds far from the plane"
    assert (error <= margin[0]).all(), f"fma32 is {error.max()} off the plane, the margin {margin[0]}"


# 4. the cell test's fill rule: a cell whose only covered centres lie on an inclusive edge

@pytest.mark.parametrize("depth_format,depth_mode", [("float32", "standard"), ("unorm24", "reversed")])
def test_centres_on_an_inclusive_edge_keep_their_cell(monkeypatch, depth_format, depth_mode):
    """A large back face (box x 15..100, y 3..60: the cell test, at level 1, cells of 16 pixels)
    whose left edge, inclusive, runs along the pixel centres of column 15, the last column of
    cell 0: the only centres it covers there lie on that edge (E = 0, E + inclusive = 1). Columns
    16.. are covered by a nearer front face, columns 0..15 by nothing: the back face shows in
    column 15, so cell 0 must count as covered."""
    setup = depth_setup(depth_format, depth_mode)
    near, far = (0.25, 0.5) if not setup.reversed else (0.75, 0.5)
    size = (128, 64)
    back = ([(15.0, 2.5), (15.0, 60.5), (100.0, 31.5)], far, False)
    triangles = planted([back] + quad(16, 0, size[0] - 1, size[1] - 1, near))
    bounds = pixel_bounds(triangles.fixed, size)[:, 0]
    assert bounds.tolist() == [15, 3, 100, 60]
    assert bounds[2] - bounds[0] >= occlusion.FINE_SIDE
    assert occlusion.level_shifts(bounds[:, None], 5, occlusion.FINE_CELLS)[0] == occlusion.CELL_SHIFT + 1
    width, height = size
    plain = depth_test(rasterize(triangles, size), triangles, width * height, setup, width)
    columns = plain.pixel[plain.triangle == 0] % width
    assert columns.size == 58 and (columns == 15).all()
    assert problems(triangles, size, setup, monkeypatch) == []


def test_centres_on_an_inclusive_edge_keep_their_cell_with_the_cell_test_everywhere(monkeypatch):
    """The same at level 0 with the cell test on every box (FINE_SIDE = 1): a back face whose left
    edge runs along column 7 (the last of cell 0), the rest of it behind a front face over
    columns 8..."""
    monkeypatch.setattr(occlusion, "FINE_SIDE", 1)
    setup = depth_setup("unorm16", "standard")
    size = (48, 24)
    back = ([(7.0, 1.5), (7.0, 20.5), (40.0, 10.5)], 0.5, False)
    triangles = planted([back] + quad(8, 0, size[0] - 1, size[1] - 1, 0.25))
    assert shown(triangles, size, setup, 0) == 19
    assert problems(triangles, size, setup, monkeypatch) == []
