"""Exact depth ties against OpenGL, id for id, in both GL input modes.

GL_LESS keeps the fragment drawn first when two fragments have exactly the same depth
(docs/conventions.md: "equal depth: earlier face wins"). The mesh-level parity cases hardly
ever produce exact ties, so a depth test that lets the later face win (``<=``) passed them
(issue 17). Here ties are made on purpose:

* duplicated faces (the same corners twice, sharing the vertices or with copied vertices): every
  pixel of the copy is an exact tie in both renderers, whatever the input mode;
* coplanar faces of two different tessellations of one quad, drawn in a shuffled order: facing
  the camera every overlapping pixel is an exact tie in both renderers; tilted, part of them are;
* several objects (one GL draw call each): the same object twice, and two coplanar objects, in
  float32, unorm24 and unorm16 depth buffers and with reversed Z (a coarser buffer makes more
  exact ties of the stored codes).

In "shared" mode (GL gets softraster's clip coordinates) the ids and depths must be identical
everywhere. In "full" mode GL's vertex shader computes clip coordinates that differ from
softraster's by float32 ulps, so a tilted plane's two tessellations tie at different pixels in
the two renderers (measured: 640 and 2165 of the id mismatches of the tilted cases fall on ties
of one renderer only); there the ids must agree on every pixel that is an exact tie in both.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import softraster as sr

pytestmark = pytest.mark.gl

SIZE = (160, 128)
CAMERA = sr.Camera(eye=(0.0, 0.0, 4.0))
MODES = ("shared", "full")


def doubled(mesh: sr.Mesh, copy_vertices: bool) -> sr.Mesh:
    """The mesh with every face drawn twice: faces F..2F-1 repeat faces 0..F-1."""
    if copy_vertices:
        positions = np.concatenate([mesh.positions, mesh.positions])
        normals = np.concatenate([mesh.normals, mesh.normals])
        faces = np.concatenate([mesh.faces, mesh.faces + mesh.positions.shape[0]])
    else:
        positions, normals, faces = mesh.positions, mesh.normals, np.concatenate([mesh.faces, mesh.faces])
    return sr.Mesh(positions, faces, normals, name="doubled")


def layers(*meshes: sr.Mesh, seed: int = 0) -> tuple[sr.Mesh, list[np.ndarray]]:
    """One mesh of several meshes' faces in a shuffled draw order; per layer the new indices of
    its faces (layer k's face f is face ``index[k][f]`` of the result)."""
    positions, faces, offset = [], [], 0
    for mesh in meshes:
        positions.append(mesh.positions)
        faces.append(mesh.faces + offset)
        offset += mesh.positions.shape[0]
    faces = np.concatenate(faces)
    order = np.random.default_rng(seed).permutation(faces.shape[0])  # new face n is old face order[n]
    new_index = np.empty_like(order)
    new_index[order] = np.arange(order.size)
    counts = np.cumsum([0] + [m.faces.shape[0] for m in meshes])
    return (sr.Mesh(np.concatenate(positions), faces[order], name="layers"),
            [new_index[counts[k]:counts[k + 1]] for k in range(len(meshes))])


def render(mesh, model, backend, mode="full", shading="depth"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        return sr.render(mesh, CAMERA, SIZE, shading, model=model, backend=backend, gl_mode=mode)


DUPLICATED = {
    "torus_shared_vertices": (lambda: doubled(sr.primitives.torus(), False), (35.0, 20.0, 0.0)),
    "icosphere_copied_vertices": (lambda: doubled(sr.primitives.icosphere(2), True), (10.0, 30.0, 0.0)),
}


@pytest.mark.parametrize("shading", ["depth", "flat"])
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", sorted(DUPLICATED))
def test_duplicated_faces_the_first_copy_wins_in_gl_and_numpy_id_for_id(name, mode, shading):
    build, rotate = DUPLICATED[name]
    mesh = build()
    first_copy = mesh.faces.shape[0] // 2
    model = sr.model_matrix(rotate_deg=rotate)
    numpy_fb, gl_fb = render(mesh, model, "numpy", shading=shading), render(mesh, model, "gl", mode, shading)
    assert numpy_fb.coverage.sum() > 3000
    # GL itself: every pixel is a tie between a face and its copy, and GL keeps the one drawn first
    assert np.all(gl_fb.triangle_id[gl_fb.coverage] < first_copy)
    assert np.all(numpy_fb.triangle_id[numpy_fb.coverage] < first_copy)
    np.testing.assert_array_equal(numpy_fb.triangle_id, gl_fb.triangle_id)  # measured: identical in both modes
    if mode == "shared":
        np.testing.assert_array_equal(numpy_fb.depth, gl_fb.depth)


def two_tessellations():
    """The same 2 x 2 quad in z = 0 cut into 4 x 4 and into 3 x 5 cells: coplanar, different corners."""
    return layers(sr.primitives.plane(2.0, 2.0, 4, 4), sr.primitives.plane(2.0, 2.0, 3, 5), seed=17)


def tie_winner(layer_fbs, index) -> tuple[np.ndarray, np.ndarray]:
    """From renders of each layer alone: (pixels where every layer covers and all depths are
    equal, the face drawn first there in the combined mesh), (H, W) bool and int64."""
    tied = np.logical_and.reduce([fb.coverage for fb in layer_fbs])
    tied &= np.logical_and.reduce([fb.depth == layer_fbs[0].depth for fb in layer_fbs[1:]])
    combined_ids = np.stack([np.where(fb.coverage, idx[np.maximum(fb.triangle_id, 0)], -1)
                             for fb, idx in zip(layer_fbs, index)])
    return tied, combined_ids.min(axis=0)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("rotate", [(0.0, 0.0, 30.0), (20.0, 0.0, 0.0), (-50.0, 25.0, 10.0)],
                         ids=["facing", "tilted_x", "tilted_xyz"])
def test_coplanar_tessellations_break_exact_ties_by_draw_order_like_gl(rotate, mode):
    mesh, index = two_tessellations()
    model = sr.model_matrix(rotate_deg=rotate)
    parts = [sr.Mesh(mesh.positions, mesh.faces[idx], name=f"layer{k}") for k, idx in enumerate(index)]
    numpy_fb, gl_fb = render(mesh, model, "numpy"), render(mesh, model, "gl", mode)
    numpy_tied, numpy_first = tie_winner([render(part, model, "numpy") for part in parts], index)
    gl_tied, gl_first = tie_winner([render(part, model, "gl", mode) for part in parts], index)
    # the ties are real and many: at least a third of the plane's pixels (measured 2327 .. 6084)
    assert numpy_tied.sum() > numpy_fb.coverage.sum() / 3
    # each renderer keeps the face drawn first at its own exact ties
    np.testing.assert_array_equal(numpy_fb.triangle_id[numpy_tied], numpy_first[numpy_tied])
    np.testing.assert_array_equal(gl_fb.triangle_id[gl_tied], gl_first[gl_tied])
    both = numpy_tied & gl_tied
    assert both.sum() > numpy_tied.sum() / 3
    np.testing.assert_array_equal(numpy_fb.triangle_id[both], gl_fb.triangle_id[both])
    if mode == "shared" or rotate == (0.0, 0.0, 30.0):  # same clip coordinates, or a plane of one depth
        np.testing.assert_array_equal(numpy_tied, gl_tied)
        np.testing.assert_array_equal(numpy_fb.triangle_id, gl_fb.triangle_id)
    if mode == "shared":
        np.testing.assert_array_equal(numpy_fb.depth, gl_fb.depth)


# --------------------------------------------------------------------------- ties across objects

#: (depth_format, depth_mode) of the depth buffers: a coarser one turns near-ties into exact ties
#: of the stored codes (unorm16: every overlapping pixel of the two coplanar objects, measured).
DEPTH_BUFFERS = [("float32", "standard"), ("unorm24", "standard"), ("unorm16", "standard"), ("float32", "reversed")]


def object_scenes():
    Object = sr.Object
    turned = sr.model_matrix(rotate_deg=(35.0, 20.0, 0.0))
    tilted = sr.model_matrix(rotate_deg=(20.0, 0.0, 0.0))
    torus = sr.primitives.torus()
    return {
        "same_object_twice": [Object(torus, turned), Object(torus, turned)],
        "coplanar_objects": [Object(sr.primitives.plane(2.0, 2.0, 4, 4), tilted),
                             Object(sr.primitives.plane(2.0, 2.0, 3, 5), tilted)],
    }


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("depth_format, depth_mode", DEPTH_BUFFERS)
@pytest.mark.parametrize("name", ["same_object_twice", "coplanar_objects"])
def test_ties_across_objects_go_to_the_object_drawn_first_like_gl(name, depth_format, depth_mode, mode):
    """GL draws each object with its own draw call, in order; at equal stored depth (or code) the
    object drawn first keeps the pixel. Ids and object ids against GL: identical everywhere in
    mode shared, and so are the stored values there (float32 depths, unorm codes); in mode full wherever both renderers tie (the object drawn twice: everywhere;
    coplanar objects in unorm16 or reversed float32: everywhere, measured; in float32 and unorm24
    GL's own clip coordinates tie other pixels, 3618 of 5682 ids differ, measured)."""
    objects = object_scenes()[name]
    arguments = dict(depth_format=depth_format, depth_mode=depth_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        numpy_fb = sr.render(objects, CAMERA, SIZE, "depth", **arguments)
        gl_fb = sr.render(objects, CAMERA, SIZE, "depth", backend="gl", gl_mode=mode, **arguments)
    assert numpy_fb.coverage.sum() > 3000
    if name == "same_object_twice":
        assert np.all(numpy_fb.object_id[numpy_fb.coverage] == 0)
        assert np.all(gl_fb.object_id[gl_fb.coverage] == 0)
    if mode == "shared":  # the same stored values: float32 depths, or unorm codes
        np.testing.assert_array_equal(numpy_fb.depth, gl_fb.depth)
        if depth_format != "float32":
            np.testing.assert_array_equal(numpy_fb.depth_code, gl_fb.depth_code)
    exact_everywhere = mode == "shared" or name == "same_object_twice" or depth_format == "unorm16" or depth_mode == "reversed"
    if exact_everywhere:
        np.testing.assert_array_equal(numpy_fb.object_id, gl_fb.object_id)
        np.testing.assert_array_equal(numpy_fb.triangle_id, gl_fb.triangle_id)
    else:  # each object alone in each renderer: where both renderers tie, both keep object 0
        np.testing.assert_array_equal(numpy_fb.coverage, gl_fb.coverage)
        tied = []
        for backend, fb in (("numpy", numpy_fb), ("gl", gl_fb)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", sr.SoftrasterWarning)
                alone = [sr.render([item], CAMERA, SIZE, "depth", backend=backend, gl_mode=mode, **arguments)
                         for item in objects]
            stored = [a.depth if a.depth_code is None else a.depth_code for a in alone]
            ties = alone[0].coverage & alone[1].coverage & (stored[0] == stored[1])
            np.testing.assert_array_equal(fb.object_id[ties], 0)
            tied.append(ties)
        both = tied[0] & tied[1]
        assert both.sum() > 1000
        np.testing.assert_array_equal(numpy_fb.triangle_id[both], gl_fb.triangle_id[both])
