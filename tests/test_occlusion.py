"""The occlusion test of the depth buffer (softraster.occlusion): the triangles it skips are exactly
ones that would have lost every depth test, and the result is the same bit for bit.

* brute force: the frame is rendered with the culling off; every skipped triangle has no pixel in
  the final triangle ids, and each of its fragments fails against the final buffer *and* against
  the buffer it was skipped on (pass 1's);
* the bound (nearest_orders) is at most the order of every fragment of every triangle, on renders
  and on planted planes whose float32 fused multiply-adds cancel (large a0, the fragment depth off
  the exact plane by many of its own ulps): with the margin set to 0 these are caught;
* the pyramid is the maximum over its cells, with the clear value where nothing was drawn.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

import softraster as sr
from softraster import occlusion
from softraster.clipping import clip_triangles
from softraster.depth_buffer import (DEPTH_FORMATS, DEPTH_MODES, cleared_buffer, clear_key, depth_setup, depth_test,
                                     fold_chunks, fragment_keys, stored_keys, stored_value)
from softraster.interpolate import fragment_depth
from softraster.backends import vertex_output
from softraster.mesh import Mesh
from softraster.rasterize import pixel_bounds, rasterize
from softraster.triangle_setup import setup_triangles

SETUPS = [(f, m) for f in DEPTH_FORMATS for m in DEPTH_MODES]


def soup(seed: int, count: int = 120, ties: bool = True) -> Mesh:
    """Overlapping random triangles, with reversed-winding duplicates (exact ties between a front
    and a back face) and same-winding ones, shuffled."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-1, 1, (count * 3, 3)) * [1.4, 1.4, 0.8]
    if ties:
        points[:, 2] = np.round(points[:, 2] * 4) / 4
    faces = np.arange(count * 3).reshape(count, 3)
    twin = faces[rng.choice(count, count // 2, replace=False)]
    faces = np.concatenate([faces, twin[:, ::-1], twin[: count // 4]])
    return Mesh(points, faces[rng.permutation(len(faces))])


def setup_of(mesh, camera, size, depth_format="float32", depth_mode="standard", cull="none"):
    setup = depth_setup(depth_format, depth_mode)
    vertices = vertex_output(mesh, camera, size, None, setup.mode)
    clipped = clip_triangles(vertices.clip, mesh.faces, setup.clip_range)
    return setup_triangles(clipped, size, cull, True, setup.clip_range), setup


def cases():
    sphere = sr.primitives.icosphere(3)
    yield "icosphere", sphere, sr.Camera(eye=(0, 0, 3)), (96, 80)
    yield "icosphere_near", sphere, sr.Camera(eye=(0, 0, 0.6), near=0.2), (64, 70)  # near-clipped
    for seed in (1, 2):
        yield f"soup{seed}", soup(seed), sr.Camera(eye=(0, 0, 3), near=0.5), (73, 61)


CASES = list(cases())


def skip_problems(mesh, camera, size, depth_format, depth_mode) -> tuple[list[str], int]:
    """Brute force: what is wrong with the triangles the occlusion test skips (empty: nothing),
    and how many it skipped."""
    triangles, setup = setup_of(mesh, camera, size, depth_format, depth_mode)
    return triangle_problems(triangles, size, setup)


def triangle_problems(triangles, size, setup) -> tuple[list[str], int]:
    """:func:`skip_problems` of set-up triangles (also planted ones: test_occlusion_adversarial.py)."""
    width, height = size
    problems = []
    plain = depth_test(rasterize(triangles, size), triangles, width * height, setup, width)
    culled = occlusion.occlusion_depth_test(triangles, size, setup)
    for field in ("pixel", "triangle", "depth", "code"):
        a, b = getattr(plain, field), getattr(culled, field)
        if (a is None) != (b is None) or (a is not None and (a.dtype != b.dtype or a.tobytes() != b.tobytes())):
            problems.append(f"{field} differs")
    # the skipped ones, against pass 1's buffer
    first = triangles.orientation > 0
    buffer = cleared_buffer(width * height, setup)
    keys_of = fragment_keys(triangles, setup)
    fold_chunks(buffer, rasterize(triangles, size, only=first), keys_of)
    hidden = occlusion.occluded_triangles(buffer, triangles, np.flatnonzero(~first), size, setup)
    if hidden.size != culled.triangles_occluded:
        problems.append("triangles_occluded is not the number skipped")
    if np.isin(plain.triangle, hidden).any():
        problems.append("a skipped triangle shows in the final image")
    final = cleared_buffer(width * height, setup)
    fold_chunks(final, rasterize(triangles, size), keys_of)
    mask = np.zeros(triangles.face.size, bool)
    mask[hidden] = True
    fragments = 0
    for chunk in rasterize(triangles, size, only=mask):
        keys = keys_of(chunk)
        if not (keys > buffer[chunk.pixel]).all():
            problems.append("a skipped fragment passes against pass 1's buffer")
        if not (keys > final[chunk.pixel]).all():
            problems.append("a skipped fragment passes against the final buffer")
        fragments += chunk.pixel.size
    if culled.fragments_tested + fragments != plain.fragments_tested:
        problems.append("fragments_tested + the skipped fragments is not every fragment")
    return problems, int(hidden.size)


@pytest.mark.parametrize("fine", [None, (4, 1), (0, 1)], ids=["default", "cells_everywhere", "boxes_only"])
@pytest.mark.parametrize("depth_format,depth_mode", SETUPS)
@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_skipped_triangles_lose_every_depth_test(monkeypatch, case, depth_format, depth_mode, fine):
    """fine: (FINE_CELLS, FINE_SIDE): the default, the finer cell test for every box, or none."""
    if fine is not None:
        monkeypatch.setattr(occlusion, "FINE_CELLS", fine[0])
        monkeypatch.setattr(occlusion, "FINE_SIDE", fine[1])
    name, mesh, camera, size = case
    problems, skipped = skip_problems(mesh, camera, size, depth_format, depth_mode)
    assert problems == []
    if name == "icosphere":
        assert skipped > 0, "the far side of a sphere is occluded"


def test_a_wrong_sense_for_reversed_z_is_caught(monkeypatch):
    """The planted wrong comparison sense: the reversed-Z bound from the farthest corner (the
    minimum of f, GL_LESS's nearest) culls triangles that win; the brute-force check sees it."""
    monkeypatch.setattr(occlusion, "nearest_corner", lambda values, setup=None: np.minimum(np.minimum(*values[:2]), values[2]))
    monkeypatch.setattr(occlusion, "FINE_SIDE", 1)  # the cell test too, for every box
    found = []
    for _, mesh, camera, size in CASES:
        found += skip_problems(mesh, camera, size, "float32", "reversed")[0]
        found += skip_problems(mesh, camera, size, "unorm16", "reversed_infinite")[0]
    assert "triangle differs" in found


def fragment_minimum_orders(triangles, size, setup):
    """(T,) the smallest order (key >> 32) of each triangle's fragments (int64 max where none)."""
    lowest = np.full(triangles.face.size, np.iinfo(np.int64).max, np.int64)
    keys_of = fragment_keys(triangles, setup)
    for chunk in rasterize(triangles, size):
        np.minimum.at(lowest, chunk.triangle, keys_of(chunk) >> 32)
    return lowest


@pytest.mark.parametrize("depth_format,depth_mode", SETUPS)
def test_bound_is_below_every_fragment_of_renders(depth_format, depth_mode):
    for _, mesh, camera, size in CASES:
        triangles, setup = setup_of(mesh, camera, size, depth_format, depth_mode)
        index = np.arange(triangles.face.size)
        bounds = pixel_bounds(triangles.fixed, size)
        nearest = occlusion.nearest_orders(triangles, index, bounds, setup)
        lowest = fragment_minimum_orders(triangles, size, setup)
        assert (nearest <= lowest).all()
        assert (nearest >= 0).any()


def planted_planes(setup, count=4000, seed=5):
    """Triangles whose corners are pixel centres, with planes f = a0 - p i - q j (p, q in [0.5, 3],
    a0 up to 6,000) that come back to a depth in (0.2, 0.8) at corner 0, the nearest corner (the
    other two step away from it, to larger f for GL_LESS, smaller for GL_GREATER): the first
    rounding of fma32, of a sum near 1,000 to 3,000, puts the fragment depth at corner 0 up to
    2^-12 off the plane, thousands of its own float32 ulps."""
    rng = np.random.default_rng(seed)
    x0, y0 = rng.integers(600, 1000, count), rng.integers(600, 1000, count)
    p = rng.uniform(0.5, 3.0, count).astype(np.float32)
    q = rng.uniform(0.5, 3.0, count).astype(np.float32)
    target = rng.uniform(0.2, 0.8, count)
    a0 = (target + p.astype(np.float64) * x0 + q.astype(np.float64) * y0).astype(np.float32)
    away = 1 if setup.reversed else -1  # towards larger i, j: smaller f (farther for GL_GREATER)
    k = rng.integers(1, 4, count)
    xs = np.stack([x0, x0 + away * k, x0 + away * 3 * k], axis=1)
    ys = np.stack([y0, y0 + away * 3 * k, y0 + away * k], axis=1)
    fixed = np.stack([xs, ys], axis=2).astype(np.int64) << 8  # corners on pixel centres
    plane = np.stack([a0, -p, -q], axis=1).astype(np.float32)
    triangles = types.SimpleNamespace(depth_plane=plane, fixed=fixed)
    bounds = np.stack([xs.min(1), ys.min(1), xs.max(1), ys.max(1)])
    return triangles, bounds, xs, ys


def corner_violations(setup):
    """How many planted triangles have a corner-pixel fragment whose order is below the bound."""
    triangles, bounds, xs, ys = planted_planes(setup)
    nearest = occlusion.nearest_orders(triangles, np.arange(xs.shape[0]), bounds, setup)
    count = 0
    for k in range(3):
        depth = fragment_depth(triangles.depth_plane, xs[:, k], ys[:, k])
        order = stored_keys(stored_value(depth, setup), np.full(depth.size, -1), setup) >> 32
        count += int(np.count_nonzero(order < nearest))
    return count


@pytest.mark.parametrize("depth_format,depth_mode", [("float32", "standard"), ("float32", "reversed"),
                                                     ("unorm24", "standard"), ("unorm24", "reversed_infinite")])
def test_bound_holds_where_fma32_rounds_far_off_the_plane(depth_format, depth_mode):
    setup = depth_setup(depth_format, depth_mode)
    assert corner_violations(setup) == 0


@pytest.mark.parametrize("depth_format,depth_mode", [("float32", "standard"), ("float32", "reversed"),
                                                     ("unorm24", "standard")])
def test_a_zero_margin_is_caught(monkeypatch, depth_format, depth_mode):
    """The planted unsound margin (0): the corner fragments fall below the bound."""
    setup = depth_setup(depth_format, depth_mode)
    monkeypatch.setattr(occlusion, "MARGIN", 0.0)
    monkeypatch.setattr(occlusion, "MARGIN_TINY", 0.0)
    assert corner_violations(setup) > 0


def test_pyramid_is_the_cell_maximum_with_clear_pixels_never_culling(monkeypatch):
    rng = np.random.default_rng(3)
    size = (37, 21)
    setup = depth_setup("unorm16", "reversed")
    buffer = np.full(size[0] * size[1], clear_key(setup), np.int64)
    drawn = rng.random(buffer.size) < 0.7
    buffer[drawn] = (rng.integers(0, 60000, drawn.sum()) << 32) | 5
    levels = occlusion.occlusion_pyramid(buffer, size)
    monkeypatch.setattr(occlusion, "BAND_PIXELS", 3 * size[0])  # bands of 3 rows: the same pyramid
    assert all(a.tobytes() == b.tobytes() for a, b in zip(levels, occlusion.occlusion_pyramid(buffer, size)))
    image = (buffer >> 32).reshape(size[1], size[0])
    for number, level in enumerate(levels):
        side = 8 << number
        for r in range(level.shape[0]):
            for c in range(level.shape[1]):
                cell = image[r * side:(r + 1) * side, c * side:(c + 1) * side]
                assert level[r, c] == (cell.max() if cell.size else -1)
    assert levels[-1].shape == (1, 1) and levels[-1][0, 0] == int(clear_key(setup) >> 32)


def test_render_info_counts_the_skipped_triangles():
    mesh = sr.primitives.icosphere(3)
    camera = sr.Camera(eye=(0, 0, 3))
    on = sr.render(mesh, camera, size=(128, 128))
    occlusion_flag = occlusion.ENABLED
    try:
        occlusion.ENABLED = False
        off = sr.render(mesh, camera, size=(128, 128))
    finally:
        occlusion.ENABLED = occlusion_flag
    assert on.info["triangles_occluded"] > 0 and off.info["triangles_occluded"] == 0
    assert on.info["fragments_tested"] < off.info["fragments_tested"]
    for field in ("color", "depth", "triangle_id", "bary"):
        assert getattr(on, field).tobytes() == getattr(off, field).tobytes()
