"""The readable reference pipeline (softraster/reference/) gives the engine's framebuffer, bit for bit.

Every report figure scene at reduced size, the hard clipping cases (near plane, w = 0, wholly
behind, every side), culling, every shading, and Hypothesis-generated triangle soups up to
128 x 128. The engine itself is checked against GL and a brute-force ray caster elsewhere; here
two independent implementations of the same rules (one vectorised, one a loop per triangle and
per pixel) must agree on every bit of colour, depth, triangle id and barycentrics.
"""

from __future__ import annotations

import ast
import pathlib
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import softraster as sr
from softraster import reference
from softraster.errors import ParameterError
from softraster.figures import is_figure_file, load_figure
from softraster.scene import load_scene

from test_clipping import CAMERA as CLIP_CAMERA
from test_clipping import CASES as CLIP_CASES
from softraster.reference import clipping as reference_clipping
from softraster.reference.depth_buffer import DepthBuffer

REPO = pathlib.Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"
SHADINGS = ("depth", "linear_depth", "gouraud", "phong", "flat", "normals")


def render_both(mesh, camera, size, shading="depth", model=None, cull="none", background=(0.0, 0.0, 0.0, 1.0),
                light=None, material=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        engine = sr.render(mesh, camera, size, shading, model, cull, background, light, material)
        readable = reference.render(mesh, camera, size, shading, model, cull, background, light, material)
    return engine, readable


def assert_identical(engine, readable, what=""):
    """The four arrays equal bit for bit (dtype, shape and bytes: -0.0 and NaN included)."""
    for name in ("color", "depth", "triangle_id", "bary"):
        a, b = getattr(engine, name), getattr(readable, name)
        assert a.dtype == b.dtype and a.shape == b.shape, f"{what} {name}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}"
        if a.tobytes() != b.tobytes():
            differ = (a.view(np.uint8) != b.view(np.uint8)).reshape(a.shape[0], a.shape[1], -1).any(axis=2)
            where = np.argwhere(differ)[:3].tolist()
            pytest.fail(f"{what} {name}: {int(differ.sum())} pixels differ, e.g. at (row, column) {where}")


# One or more panels per scene file at reduced size: the sweeps' hard values (near and far
# planes cutting the monkey, the extreme FOVs and aspect ratios) and every shading.
PANELS = {
    "fig01_aspect": [0, 3], "fig02_fov": [0, 4], "fig03_near": [1, 2, 3], "fig04_far": [1, 3],
    "fig07_zbuffer": [0], "fig08_linear_zbuffer": [1], "fig09_linear_zbuffer_transform": [2],
    "fig10_monkey_shading": [0, 1, 2], "fig11_cow_shading": [0, 2], "blinn_phong": [1],
    "lowpoly_shading": [0, 2],
}


def figure_scenes():
    params = []
    for path in sorted(SCENES.glob("*.toml")):
        if is_figure_file(path):
            panels = load_figure(path, (40, 32)).panels
            for index in PANELS.get(path.stem, [0]):
                scene = panels[index].scene
                size = (28, 28) if "cow" in path.stem else scene.size  # Spot: 5856 faces
                params.append(pytest.param(scene.replace(size=size), id=f"{path.stem}#{index}"))
        else:
            params.append(pytest.param(load_scene(path).replace(size=(40, 32)), id=path.stem))
    return params


def test_every_scene_file_is_covered():
    """Each scene in scenes/ appears below (a new scene file must be added to the check)."""
    ids = {param.id.split("#")[0] for param in figure_scenes()}
    assert ids == {path.stem for path in SCENES.glob("*.toml")}
    assert len(figure_scenes()) >= 20


@pytest.mark.parametrize("scene", figure_scenes())
def test_scene_panels_are_bit_identical(scene):
    engine, readable = render_both(scene.mesh, scene.camera, scene.size, scene.shading, scene.model, scene.cull,
                                   scene.background, list(scene.lights), scene.material)
    assert_identical(engine, readable, scene.name)
    assert engine.coverage.any() or "near" in scene.name or "far" in scene.name


# --------------------------------------------------------------------------- clipping and culling


@pytest.mark.parametrize("case", sorted(CLIP_CASES))
def test_clipping_cases_are_bit_identical(case):
    """test_clipping's triangles (near plane, w = 0, two behind, wholly behind, beyond far, each
    side, all sides), each in a different shading, with a second triangle overlapping it."""
    positions = np.array(CLIP_CASES[case] + [(-2.0, -1.5, -5.0), (2.5, 0.0, -3.5), (0.0, 2.0, -6.0)], float)
    mesh = sr.Mesh(positions, np.array([[0, 1, 2], [3, 4, 5]]))
    shading = SHADINGS[sorted(CLIP_CASES).index(case) % len(SHADINGS)]
    engine, readable = render_both(mesh, CLIP_CAMERA, (48, 40), shading)
    assert_identical(engine, readable, case)
    assert (engine.triangle_id == 0).any() == (case not in ("wholly_behind", "beyond_far"))


HARD = {
    # a floor through the camera: faces cross the near plane and w = 0; vertices at w = 0 exactly
    "floor_through_camera_w0": dict(
        mesh=lambda: sr.primitives.plane(20.0, 20.0, 8, 8),
        camera=sr.Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y=90.0, near=0.1, far=30.0),
        model=sr.model_matrix(translate=(0, -1, 0), rotate_deg=(-90, 0, 0)), shading="phong"),
    "near_plane_cuts_sphere": dict(
        mesh=lambda: sr.primitives.icosphere(2),
        camera=sr.Camera(eye=(0.3, 0.2, 1.8), target=(0.0, 0.0, 0.0), near=1.5, far=20.0), shading="normals"),
    "crosses_all_four_edges": dict(
        mesh=lambda: sr.primitives.torus(), camera=sr.Camera(eye=(0.0, 0.0, 4.0)),
        model=sr.model_matrix(rotate_deg=(70, 0, 10), scale=2.6), shading="gouraud"),
    "cull_back_torus": dict(
        mesh=lambda: sr.primitives.torus(), camera=sr.Camera(eye=(0.0, 0.0, 4.0)),
        model=sr.model_matrix(rotate_deg=(40, 0, 0)), shading="flat", cull="back"),
    "cull_front_torus": dict(
        mesh=lambda: sr.primitives.torus(), camera=sr.Camera(eye=(0.0, 0.0, 4.0)),
        model=sr.model_matrix(rotate_deg=(40, 0, 0)), shading="phong", cull="front"),
    "cull_back_near_cut": dict(  # the rim of the cut still faces the eye
        mesh=lambda: sr.primitives.icosphere(2),
        camera=sr.Camera(eye=(0.3, 0.2, 1.8), target=(0.0, 0.0, 0.0), near=1.0, far=20.0), shading="depth",
        cull="back"),
    "cull_front_near_cut": dict(
        mesh=lambda: sr.primitives.icosphere(2),
        camera=sr.Camera(eye=(0.3, 0.2, 1.8), target=(0.0, 0.0, 0.0), near=1.5, far=20.0), shading="linear_depth",
        cull="front"),
    "three_lights_blinn": dict(
        mesh=lambda: sr.primitives.uv_sphere(8, 16), camera=sr.Camera(eye=(0.0, 0.0, 4.0)), shading="phong",
        light=[sr.PointLight((7.5, 5.0, 4.5), (1.0, 0.9, 0.8)), sr.PointLight((-6.0, 2.0, 3.0), (0.2, 0.3, 0.9))],
        material=sr.Material(ambient=(0.05, 0.1, 0.15), diffuse=(0.8, 0.5, 0.3), shininess=64.0, model="blinn_phong")),
}


@pytest.mark.parametrize("name", sorted(HARD))
def test_hard_cases_are_bit_identical(name):
    case = dict(HARD[name])
    mesh = case.pop("mesh")()
    camera = case.pop("camera")
    engine, readable = render_both(mesh, camera, (40, 36), **case)
    assert_identical(engine, readable, name)
    assert engine.coverage.sum() > 50


def test_nan_vertices_are_dropped_and_counted_by_both():
    mesh = sr.primitives.icosphere(1)
    positions = mesh.positions.copy()
    positions[3] = np.nan
    mesh = sr.Mesh(positions, mesh.faces, mesh.normals, name="nan")
    for render in (sr.render, reference.render):
        with pytest.warns(sr.SoftrasterWarning, match="5 triangle"):
            render(mesh, sr.Camera(eye=(0.0, 0.0, 3.0)), (24, 24), "phong")
    assert_identical(*render_both(mesh, sr.Camera(eye=(0.0, 0.0, 3.0)), (24, 24), "phong"))


# --------------------------------------------------------------------------- clip space directly


def assert_same_visibility(clip, faces, size, cull="none", viewport_fma=True):
    """The reference stages 2-6 (and 5's barycentrics) against sr.rasterize_clip, from clip coordinates."""
    from softraster.reference.interpolate import barycentrics
    from softraster.reference.pipeline import visibility

    fragments, stats = sr.rasterize_clip(clip, faces, size, cull, viewport_fma)
    buffer, kept, _ = visibility(np.asarray(clip, np.float32), np.asarray(faces), size, cull, viewport_fma)
    assert len(kept) == stats["triangles_rasterized"]
    pixel = np.flatnonzero(buffer.triangle >= 0)
    np.testing.assert_array_equal(pixel, fragments.pixel)
    face = np.array([kept[t].face for t in buffer.triangle[pixel]], np.int64)
    np.testing.assert_array_equal(face, fragments.face)
    assert buffer.depth[pixel].tobytes() == fragments.depth.tobytes()
    width = size[0]
    bary = np.array([barycentrics(kept[buffer.triangle[p]], int(p % width), int(p // width))["face"] for p in pixel])
    assert bary.reshape(-1, 3).tobytes() == fragments.bary.reshape(-1, 3).tobytes()
    return fragments


@pytest.mark.parametrize("seed", range(3))
def test_random_clip_space_triangles(seed):
    """As test_gl_parity's: w in [-0.5, 2], many crossing the near plane, w = 0 and the sides."""
    rng = np.random.default_rng(seed)
    count, size = 40, (61, 45)
    w = rng.uniform(-0.5, 2.0, size=(count * 3, 1))
    xyz = rng.uniform(-1.6, 1.6, size=(count * 3, 3)) * np.abs(w)
    xyz[::7] *= 4.0
    clip = np.concatenate([xyz, w], axis=1).astype(np.float32)
    clip[5] = (0.0, 0.0, 0.0, 0.0)  # a corner at the origin of clip space (w = 0 on every plane)
    fragments = assert_same_visibility(clip, np.arange(count * 3).reshape(count, 3), size,
                                       ("none", "back", "front")[seed], viewport_fma=seed != 1)
    assert fragments.count > 200


def test_minute_clip_coordinates_drop_the_far_corner_pieces_in_both():
    """test_gl_parity's case: the float32 clipper makes a corner 1e8 pixels away (usable_corners)."""
    clip = np.array([[-9.315240458818153e-05, -3.9861413824837655e-05, 8.834190521156415e-05, 8.75156038091518e-05],
                     [-3.5189084719028374e-12, -5.115794073085045e-12, -5.542444107831113e-12, 6.225995847347621e-12],
                     [-1.539034211201659e-27, 3.1662213174458326e-27, -2.61595713228015e-27, 1.1649382084264795e-27]],
                    np.float32)
    from softraster.reference.clipping import clip_triangle
    from softraster.reference.setup import setup_triangle

    clipped = clip_triangle(clip)
    dropped = [setup_triangle(0, piece, True, (64, 64), "none", True).dropped for piece in clipped.pieces]
    assert "far corner" in dropped and None in dropped
    assert assert_same_visibility(clip, np.array([[0, 1, 2]]), (64, 64)).count > 0


# --------------------------------------------------------------------------- triangle soups


@st.composite
def soups(draw):
    """Random triangles around a camera at the origin: many cross the near plane, w = 0 and the
    sides, some overlap, some share vertices (exact depth ties and shared edges), some are tiny."""
    count = draw(st.integers(1, 12))
    vertex_count = 3 * count
    coordinate = st.floats(-4.0, 4.0, allow_nan=False, width=32)
    positions = np.array(draw(st.lists(st.tuples(coordinate, coordinate, st.floats(-6.0, 2.0, width=32)),
                                       min_size=vertex_count, max_size=vertex_count)), float)
    shared = draw(st.lists(st.integers(0, vertex_count - 1), min_size=vertex_count, max_size=vertex_count))
    faces = np.arange(vertex_count).reshape(count, 3)
    reuse = draw(st.lists(st.booleans(), min_size=vertex_count, max_size=vertex_count))
    faces = np.where(np.array(reuse).reshape(count, 3), np.array(shared).reshape(count, 3), faces)
    width, height = draw(st.integers(1, 128)), draw(st.integers(1, 128))
    shading = draw(st.sampled_from(SHADINGS))
    cull = draw(st.sampled_from(("none", "back", "front")))
    fov = draw(st.sampled_from((30.0, 60.0, 90.0, 120.0)))
    near = draw(st.sampled_from((0.1, 0.5, 1.0)))
    return positions, faces, (width, height), shading, cull, fov, near


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(soups())
def test_triangle_soups_are_bit_identical(soup):
    positions, faces, size, shading, cull, fov, near = soup
    mesh = sr.Mesh(positions, faces)
    camera = sr.Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y=fov, near=near, far=8.0)
    engine, readable = render_both(mesh, camera, size, shading, cull=cull)
    assert_identical(engine, readable, f"soup size={size} shading={shading} cull={cull}")


def test_coplanar_overlap_resolves_ties_in_draw_order_in_both():
    """Two identical triangles (exact depth ties everywhere): the first one drawn keeps every pixel."""
    triangle = [(-1.0, -1.0, -3.0), (1.5, -0.5, -4.0), (0.0, 1.2, -2.5)]
    mesh = sr.Mesh(np.array(triangle * 2, float), np.array([[0, 1, 2], [3, 4, 5]]))
    engine, readable = render_both(mesh, CLIP_CAMERA, (48, 40), "depth")
    assert_identical(engine, readable)
    assert set(np.unique(engine.triangle_id)) == {-1, 0}


# --------------------------------------------------------------------------- the code itself


def _custom_shader(fragments, context):
    """A registered shader of the kind users write: each fragment's colour from its own values
    (face, barycentrics, depth, facing) and the context (the world position, interpolated)."""
    corners = context.vertices.world_position[context.mesh.faces[fragments.face]]         # (N, 3, 3)
    position = np.einsum("nk,nkc->nc", fragments.bary, corners)
    red = (fragments.face % 7) / 6.0
    green = np.where(fragments.front_facing, fragments.depth, 1.0 - fragments.depth)
    blue = 0.5 + 0.5 * np.tanh(position[:, 0] + position[:, 2])
    return np.stack([red, green, blue, np.ones_like(red)], axis=1)


def test_registered_shaders_run_in_the_reference_too(monkeypatch):
    """reference.render calls a shader registered with sr.register_shader once per drawn pixel, and
    gets the engine's arrays bit for bit, for one mesh (culled, clipped by the near plane) and for
    objects; a shader returning the wrong shape is the engine's ParameterError."""
    monkeypatch.setitem(sr.shading._SHADERS, "test_custom", _custom_shader)  # removed again after the test
    mesh = sr.primitives.icosphere(2)
    camera = sr.Camera(eye=(0.0, 0.3, 1.6), near=0.9)                        # the near plane cuts the sphere
    engine, readable = render_both(mesh, camera, (36, 28), "test_custom", cull="front")  # the inside, seen through the cut
    assert_identical(engine, readable, "custom shader")
    assert engine.coverage.sum() > 200 and len(np.unique(engine.color[engine.coverage][:, 0])) > 3
    objects = [sr.Object(mesh, sr.model_matrix(translate=(-0.6, 0.0, -1.0))),
               sr.Object(sr.primitives.cube(), sr.model_matrix(translate=(0.5, 0.0, -0.5), scale=0.4), cull="front")]
    engine, readable = render_both(objects, sr.Camera(eye=(0.0, 0.0, 3.0)), (32, 24), "test_custom")
    assert_identical(engine, readable, "custom shader, objects")
    assert engine.object_id.max() == 1

    monkeypatch.setitem(sr.shading._SHADERS, "test_custom", lambda fragments, context: np.zeros((fragments.count, 3)))
    with pytest.raises(ParameterError, match="shading"):
        reference.render(mesh, camera, (12, 12), "test_custom")


def test_reference_rejects_what_the_engine_rejects():
    mesh, camera = sr.primitives.icosphere(1), sr.Camera()
    for kwargs, name in ((dict(size=(0, 4)), "size"), (dict(cull="sideways"), "cull"), (dict(shading="x"), "shading"),
                         (dict(background=(1, 2)), "background"), (dict(backend="gl"), "backend"),
                         (dict(model=np.eye(3)), "model")):
        with pytest.raises(ParameterError, match=name):
            reference.render(mesh, camera, **{"size": (8, 8), **kwargs})
    with pytest.raises(ParameterError, match="mesh"):
        reference.render("mesh", camera)


REFERENCE = REPO / "softraster" / "reference"
ENGINE_TWINS = {"clipping.py": "clipping.py", "triangle_setup.py": "setup.py", "rasterize.py": "rasterize.py",
                "depth_buffer.py": "depth_buffer.py", "interpolate.py": "interpolate.py", "fragments.py": "interpolate.py",
                "shading.py": "shading.py", "lighting.py": "shading.py", "lighting_shaders.py": "shading.py",
                "vertex.py": "vertex.py"}


@pytest.mark.parametrize("engine_module", sorted(ENGINE_TWINS))
def test_each_engine_stage_names_its_reference_twin(engine_module):
    docstring = ast.get_docstring(ast.parse((REPO / "softraster" / engine_module).read_text()))
    assert f"softraster/reference/{ENGINE_TWINS[engine_module]}" in docstring


RULES = {  # rule function -> the engine module that defines it: the reference must import, not copy, it
    "clipping.py": {"plane_distance", "intersection", "clip_vertex", "crosses_plane", "keeps_corner",
                    "planes_to_clip", "trivially_rejected", "fan_corners", "outcodes"},
    "setup.py": {"viewport_transform", "snap", "signed_area", "keeps_triangle", "usable_corners", "depth_plane",
                 "viewport_fused"},
    "rasterize.py": {"inclusive_edges", "edge_function", "covers", "pixel_bounds"},
    "depth_buffer.py": {"fragment_depth", "fragcoord_depth", "wins_depth_test", "stored_depth"},
    "interpolate.py": {"edge_planes", "perspective_planes", "plane_barycentrics", "original_barycentrics"},
    "shading.py": {"phong_lighting", "eye_distance", "interpolate_attribute", "face_normal_and_centroid"},
}


@pytest.mark.parametrize("module", sorted(RULES))
def test_reference_stages_import_the_engine_rules_and_define_none_of_them(module):
    tree = ast.parse((REFERENCE / module).read_text())
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.level == 2
                for alias in node.names}
    defined = {node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}
    assert RULES[module] <= imported, RULES[module] - imported
    assert not RULES[module] & defined
    assert not any(alias.name.startswith("_") for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                   for alias in node.names), "no private names across modules"


# --- round five of planted bugs: the survivors' tests ---------------------------------------------


def test_each_new_vertex_names_its_base_corner_the_one_nearer_the_plane():
    """A triangle with one corner beyond the right plane (x <= w, dist = w - x): corners at dist 1,
    -2, 1. Each edge that crosses gets a vertex on the plane (dist 0), interpolated from the corner
    nearer the plane (Mesa's rule, clipping.intersection): the recorded base is that corner's slot,
    t = 1/3 from it, and base + t (other - base) is the recorded position and its weights."""
    corners = np.array([[0.0, 0.0, 0.0, 1.0], [3.0, 0.0, 0.0, 1.0], [0.0, 0.5, 0.0, 1.0]], np.float32)
    clipped = reference_clipping.clip_triangle(corners)
    assert clipped.status == "clipped" and [cut.plane for cut in clipped.cuts] == [0]
    new = clipped.cuts[0].new_vertices
    assert [vertex["base"] for vertex in new] == [0, 2]
    for vertex in new:
        base = vertex["base"]
        other = vertex["edge"][1] if vertex["edge"][0] == base else vertex["edge"][0]
        distance = {slot: d for slot, d in zip(vertex["edge"], vertex["distances"])}
        assert abs(distance[base]) < abs(distance[other])
        assert vertex["t"] == np.float32(1.0 / 3.0)
        position = corners[base].astype(np.float64) + vertex["t"] * (corners[other] - corners[base].astype(np.float64))
        np.testing.assert_allclose(vertex["position"], position, rtol=0, atol=1e-7)
        assert abs(float(vertex["position"][3] - vertex["position"][0])) <= 1e-7  # on the plane x = w
        weights = np.eye(3)[base] + vertex["t"] * (np.eye(3)[other] - np.eye(3)[base])
        np.testing.assert_allclose(vertex["weights"], weights, rtol=0, atol=1e-15)


def test_the_reference_depth_buffer_keeps_negative_zero_as_positive_zero():
    """A fragment depth of -0.0 (an fma of opposite-signed zeros) passes against the cleared 1.0
    and is kept as +0.0, the one zero a depth buffer holds (depth_buffer.stored_depth: -0.0 + 0.0):
    in the stored value and in the depth the registered shaders read."""
    buffer = DepthBuffer(2)
    assert buffer.test(1, np.float32(-0.0), 0)
    assert buffer.depth[1] == 0.0 and not np.signbit(buffer.depth[1])
    assert not np.signbit(buffer.stored[1])
    assert not buffer.test(1, np.float32(0.0), 1)  # +0.0 ties with it: the earlier triangle keeps the pixel
