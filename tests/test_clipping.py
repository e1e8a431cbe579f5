"""Clipping and interpolation against an independent brute-force ray caster (tests/reference.py)."""

import warnings

import numpy as np
import pytest

import softraster as sr
import softraster.conventions
from reference import brute_force

SIZE = (48, 40)
CAMERA = sr.Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), fov_y=60.0, near=1.0, far=10.0)

#: World-space triangles, each a case of the clipper.
CASES = {
    "inside": [(-1.0, -1.0, -4.0), (1.5, -0.5, -5.0), (0.0, 1.2, -3.0)],
    "crosses_near": [(-1.0, -0.8, -0.5), (1.0, -0.6, -3.0), (0.2, 1.0, -4.0)],
    "crosses_w_zero": [(-0.5, -0.5, 2.0), (1.0, -0.3, -3.0), (-0.2, 0.8, -4.0)],  # one vertex behind the eye
    "two_behind": [(-0.5, -0.5, 1.0), (0.8, -0.2, 3.0), (0.1, 0.4, -3.0)],
    "wholly_behind": [(-1.0, -1.0, 2.0), (1.0, -1.0, 3.0), (0.0, 1.0, 2.5)],
    "beyond_far": [(-1.0, -1.0, -12.0), (1.0, -1.0, -13.0), (0.0, 1.0, -11.0)],
    "crosses_far": [(-3.0, -2.0, -8.0), (3.0, -1.5, -14.0), (0.0, 3.0, -9.0)],
    "left": [(-9.0, -0.5, -4.0), (0.5, -1.0, -4.0), (0.0, 1.0, -4.0)],
    "right": [(-0.5, -0.5, -4.0), (9.0, 0.0, -4.0), (0.0, 1.0, -4.0)],
    "top": [(-1.0, -0.5, -4.0), (1.0, -0.5, -4.0), (0.2, 9.0, -4.0)],
    "bottom": [(-1.0, 0.5, -4.0), (0.0, -9.0, -4.0), (1.0, 0.5, -4.0)],
    "all_sides": [(-30.0, -20.0, -4.0), (30.0, -20.0, -4.0), (0.0, 30.0, -4.0)],
    "corner_and_near": [(-6.0, 5.0, -0.3), (3.0, -4.0, -6.0), (4.0, 4.0, -2.0)],
}


def _render_both(positions, faces, cull="none"):
    """(framebuffer, brute force) of the faces; a render that covers nothing must say so (the
    SoftrasterWarning "nothing covered"), and one that covers a pixel must not."""
    mesh = sr.Mesh(np.array(positions, float), np.array(faces))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", sr.SoftrasterWarning)
        framebuffer = sr.render(mesh, CAMERA, SIZE, "depth", cull=cull)
    said_empty = any("nothing covered" in str(w.message) for w in caught)
    assert said_empty == (not framebuffer.coverage.any()), [str(w.message) for w in caught]
    clip = sr.clip_coordinates(mesh, CAMERA, SIZE)
    return framebuffer, brute_force(clip.astype(np.float64), mesh.faces, SIZE, cull)


@pytest.mark.parametrize("case", sorted(CASES))
def test_clipped_coverage_depth_and_barycentrics_match_brute_force(case):
    framebuffer, (reference_id, reference_depth, reference_bary, margin) = _render_both(CASES[case], [[0, 1, 2]])
    # Sub-pixel snapping moves edges by at most 1/512 pixel (plus float32 rounding): only pixel
    # centres that close to an edge may disagree with the exact float64 reference.
    ambiguous = margin < 1.0 / 128
    disagree = framebuffer.triangle_id != reference_id
    assert not np.any(disagree & ~ambiguous), f"{case}: {int((disagree & ~ambiguous).sum())} pixels differ"
    both = (framebuffer.triangle_id >= 0) & (reference_id >= 0)
    if case in ("wholly_behind", "beyond_far"):
        assert not framebuffer.coverage.any()
        return
    assert both.sum() > 20
    np.testing.assert_allclose(framebuffer.depth[both], reference_depth[both], atol=2e-6)
    np.testing.assert_allclose(framebuffer.bary[both], reference_bary[both], atol=2e-4)
    assert np.all(framebuffer.depth[framebuffer.coverage] >= 0) and np.all(framebuffer.depth <= 1)


def test_several_overlapping_clipped_triangles_resolve_like_the_reference():
    positions, faces = [], []
    for index, name in enumerate(sorted(CASES)):
        positions += CASES[name]
        faces.append([3 * index, 3 * index + 1, 3 * index + 2])
    framebuffer, (reference_id, _, _, margin) = _render_both(positions, faces)
    disagree = (framebuffer.triangle_id != reference_id) & (margin >= 1.0 / 128)
    assert int(disagree.sum()) == 0


@pytest.mark.parametrize("cull", ["back", "front"])
def test_culling_matches_reference_orientation(cull):
    triangles = [CASES["inside"], CASES["inside"][::-1]]
    positions = triangles[0] + [(x + 0.3, y, z - 1.0) for x, y, z in triangles[1]]
    framebuffer, (reference_id, _, _, margin) = _render_both(positions, [[0, 1, 2], [3, 4, 5]], cull)
    assert set(np.unique(framebuffer.triangle_id)) == {-1, 0 if cull == "back" else 1}
    assert not np.any((framebuffer.triangle_id != reference_id) & (margin >= 1.0 / 128))


def test_perspective_correct_interpolation_recovers_world_position_on_tilted_plane():
    # a tilted quad; the world position interpolated with fb.bary must be the ray's hit point
    quad = np.array([(-3.0, -2.0, -2.0), (3.0, -2.0, -7.0), (3.0, 2.0, -7.0), (-3.0, 2.0, -2.0)])
    mesh = sr.Mesh(quad, np.array([[0, 1, 2], [0, 2, 3]]))
    framebuffer = sr.render(mesh, CAMERA, SIZE, "depth")
    covered = framebuffer.coverage
    corners = quad[mesh.faces[framebuffer.triangle_id[covered]]]  # (N, 3, 3)
    world = np.einsum("nk,nkc->nc", framebuffer.bary[covered].astype(np.float64), corners)
    # ray through the pixel centre from the eye at the origin
    rows, columns = np.nonzero(covered)
    width, height = SIZE
    x_ndc = (columns + 0.5) * 2 / width - 1
    y_ndc = ((height - 1 - rows) + 0.5) * 2 / height - 1
    tan_half = np.tan(np.radians(CAMERA.fov_y) / 2)
    direction = np.stack([x_ndc * tan_half * width / height, y_ndc * tan_half, -np.ones_like(x_ndc)], 1)
    normal = np.cross(quad[1] - quad[0], quad[3] - quad[0])
    t = (quad[0] @ normal) / (direction @ normal)
    hit = direction * t[:, None]
    np.testing.assert_allclose(world, hit, atol=2e-4)
    # an affine (screen-space) interpolation of the same corners is far off on this plane
    window = (sr.clip_coordinates(mesh, CAMERA, SIZE).astype(np.float64))
    window = window[:, :2] / window[:, 3:4]
    faces = mesh.faces[framebuffer.triangle_id[covered]]
    a, b, c = (window[faces[:, k]] for k in range(3))
    p = np.stack([x_ndc, y_ndc], 1)
    area = lambda u, v, w: (v[:, 0] - u[:, 0]) * (w[:, 1] - u[:, 1]) - (w[:, 0] - u[:, 0]) * (v[:, 1] - u[:, 1])  # noqa: E731
    affine = np.stack([area(p, b, c), area(a, p, c), area(a, b, p)], 1) / area(a, b, c)[:, None]
    affine_world = np.einsum("nk,nkc->nc", affine, corners)
    assert np.abs(affine_world - hit).max() > 0.1


@pytest.mark.parametrize("distance", [1.5, 2.0, 5.0, 12.5, 19.0])
def test_depth_and_linear_depth_of_a_plane_at_known_distance(distance):
    near, far = 1.5, 20.0
    camera = sr.Camera(eye=(0, 0, 0), target=(0, 0, -1), near=near, far=far)
    plane = sr.primitives.plane(width=100.0, height=100.0)
    model = sr.model_matrix(translate=(0, 0, -distance))
    depth = sr.render(plane, camera, (16, 12), "depth", model=model)
    expected = (far + near) / (far - near) / 2 - near * far / ((far - near) * distance) + 0.5  # (z_ndc + 1) / 2
    if distance == near:
        expected = 0.0
    assert depth.coverage.all() or distance == near
    covered = depth.coverage
    np.testing.assert_allclose(depth.depth[covered], expected, atol=2e-7)
    linear = sr.render(plane, camera, (16, 12), "linear_depth", model=model)
    np.testing.assert_allclose(linear.color[covered][:, 0], distance / far, rtol=2e-6)


def test_corner_exactly_on_a_plane_and_at_w_zero_clips_without_error():
    # a corner at w = 0 with x = 0 lies on several planes at once: Mesa keeps it *and* starts a
    # crossing there, so one pass can add more than one corner (regression: IndexError)
    faces = np.array([[0, 1, 2]])
    degenerate = np.array([(0.0, 0.0, 0.5, 0.0), (3.0, 0.0, 0.0, 1.0), (0.0, 0.5, 0.0, 1.0)], np.float32)
    fragments, _ = sr.rasterize_clip(degenerate, faces, SIZE)
    assert fragments.count == 0  # what is left of it has no area
    clip = np.array([(0.0, -0.2, 0.0, 0.0), (3.0, 0.0, 0.0, 1.0), (0.0, 0.5, 0.0, 1.0)], np.float32)
    fragments, stats = sr.rasterize_clip(clip, faces, SIZE)
    reference_id, _, _, margin = brute_force(clip.astype(np.float64), faces, SIZE)
    covered = np.zeros(SIZE[::-1], bool)
    covered.reshape(-1)[softraster.conventions.window_pixels_to_image(fragments.pixel, SIZE)] = True
    assert covered.sum() > 100 and stats["triangles_rasterized"] >= 2
    assert not np.any((covered != (reference_id >= 0)) & (margin >= 1.0 / 128))


def test_a_corner_exactly_on_a_plane_stays_a_mesh_corner_and_both_its_edges_emit_a_vertex():
    """Mesa's loop (draw_pipe_clip.c), traced by hand for corners 0 on the right plane x = w
    (distance 0), 1 outside it (-2) and 2 inside (+1): corner 0 is kept (dist >= 0), edge 0 -> 1
    emits a vertex (DIFFERENT_SIGNS: 0 * -2 <= 0 and 0 != -2) at corner 0's position, edge 1 -> 2
    one between them, corner 2 is kept, and edge 2 -> 0 emits one at corner 0 again: five corners,
    corner 0 first and unmade by the clipper (its viewport rounding is the mesh corner's fused one),
    so the apex of the fan's three triangles. The engine makes the same triangles from the same corners."""
    from softraster.clipping import clip_triangles
    from softraster.reference.clipping import clip_triangle

    corners = np.array([[1.0, 0.0, 0.0, 1.0], [3.0, 0.5, 0.0, 1.0], [0.0, 0.5, 0.0, 1.0]], np.float32)
    clipped = clip_triangle(corners)
    assert clipped.status == "clipped"
    (cut,) = clipped.cuts
    assert (cut.name.split()[0], cut.corners_before, cut.corners_after) == ("right", 3, 5)
    assert len(clipped.pieces) == 3  # the fan (v[k], v[k+1], v[0]) of [c0, n01, n12, c2, n20]
    for piece in clipped.pieces:  # v[0], the apex of every piece: corner 0 itself, not made
        assert not piece[2].created and np.array_equal(piece[2].position, corners[0])
    assert [c.created for c in clipped.pieces[1][:2]] == [True, False]  # n12, then corner 2 kept
    made = [corner for piece in clipped.pieces for corner in piece if corner.created]
    assert sum(np.array_equal(c.position, corners[0]) for c in made) >= 1  # a made vertex on corner 0 itself
    engine = clip_triangles(corners, np.array([[0, 1, 2]]))
    assert engine.corners.shape[0] == 3
    np.testing.assert_array_equal(engine.vertices[engine.corners],
                                  np.array([[c.position for c in piece] for piece in clipped.pieces]))
    np.testing.assert_array_equal(engine.created[engine.corners],
                                  [[c.created for c in piece] for piece in clipped.pieces])


def test_an_edge_lying_on_a_plane_emits_no_vertex():
    """Mesa's DIFFERENT_SIGNS needs dist_cur != dist_prev: an edge with both ends on the plane
    (distances 0 and 0) is not crossed (t would be 0 / 0). Corners 0 and 1 on x = w, corner 2
    outside: kept c0, c1; new vertices on edges 1 -> 2 (at c1) and 2 -> 0 (at c0): four finite
    corners, none NaN; the engine's pieces are the same corners."""
    from softraster.clipping import clip_triangles
    from softraster.reference.clipping import clip_triangle

    corners = np.array([[1.0, 0.0, 0.0, 1.0], [1.0, 0.5, 0.0, 1.0], [3.0, 0.2, 0.0, 1.0]], np.float32)
    (cut,) = clip_triangle(corners).cuts
    assert (cut.corners_before, cut.corners_after) == (3, 4)
    assert [new["edge"] for new in cut.new_vertices] == [[1, 2], [2, 0]]
    assert all(np.isfinite(corner.position).all() for corner in cut.polygon)
    engine = clip_triangles(corners, np.array([[0, 1, 2]]))
    assert np.isfinite(engine.vertices[engine.corners]).all()
    np.testing.assert_array_equal(engine.vertices[engine.corners],
                                  [[c.position for c in piece] for piece in clip_triangle(corners).pieces])
