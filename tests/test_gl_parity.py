"""softraster (numpy) against real OpenGL (llvmpipe through softraster.gl), pixel by pixel.

Acceptance (issue 4, softraster.compare.TOLERANCES) on every case x shading x input mode:

* ``shared`` (GL gets softraster's clip coordinates): zero coverage mismatches, triangle ids
  identical except at exact depth ties, depth |diff| <= 1e-6, colour |diff| <= 1e-4;
* ``full`` (GL's vertex shader transforms): coverage mismatches <= 1e-4 of the covered pixels,
  depth <= 1e-5, colour <= 2e-4, 8-bit images identical on >= 99.9 % of the pixels and never
  more than one level apart.

Every wider tolerance is in :data:`EXCEPTIONS`, with its reason and the measured values.
Run ``python tests/test_gl_parity.py`` for the table of measurements of every case.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

import softraster as sr
from softraster.compare import TOLERANCES, compare_framebuffers, scene_file_scenes, scene_tolerances, summary, tolerance_failures
from softraster.compare import tolerances_for as compare_tolerances_for
from softraster.testing import running_in_ci
from softraster.vertex import VertexOutput

try:
    from helpers import window_to_clip
except ImportError:  # run as a script from elsewhere
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from helpers import window_to_clip

pytestmark = pytest.mark.gl

SHADINGS = ("depth", "linear_depth", "gouraud", "phong", "flat", "normals")
MODES = ("shared", "full")
REPO = Path(__file__).resolve().parent.parent

#: Wider tolerances per (shading, mode), each with its measured reason: softraster.compare.EXCEPTIONS
#: (the library applies them too, in `softraster compare` and softraster.testing.assert_gl_parity).
#: Case-specific ones are in Case.exceptions.
#: llvmpipe sets up attribute planes in float32 from float32 window positions; on sub-pixel
#: triangles (area 0.04 .. 0.2 px^2 on spot at fov 10) that costs up to 5.1e-4 in the
#: barycentrics (numpy: float64 from the same float32 positions), and where the normals of such a
#: triangle differ strongly (spot's creases) the normals view differs by 1.7e-4 (measured).
SUBPIXEL_ATTRIBUTES = {("normals", "shared"): {"color_max_abs": 3e-4}}


def tolerances_for(shading: str, mode: str, case=None) -> dict:
    """TOLERANCES[mode] with EXCEPTIONS and the case's own exceptions."""
    return compare_tolerances_for(shading, mode, case.exceptions.get((shading, mode)) if case is not None else None)


# --------------------------------------------------------------------------- meshes


def shared_mesh_folders() -> list[Path]:
    """SOFTRASTER_MESH_PATH (os.pathsep-separated), then the checkout's ../shared/meshes."""
    folders = [Path(p) for p in os.environ.get("SOFTRASTER_MESH_PATH", "").split(os.pathsep) if p]
    return folders + [REPO.parent / "shared" / "meshes"]


@functools.lru_cache(maxsize=None)
def shared_mesh(name: str) -> sr.Mesh:
    """A mesh of ../shared/meshes, centred and scaled to the unit sphere; skipped (failed in CI) when missing."""
    for folder in shared_mesh_folders():
        if (folder / name).is_file():
            return sr.load_mesh(str(folder / name)).normalized()
    message = f"{name} not found in {', '.join(map(str, shared_mesh_folders()))} (set SOFTRASTER_MESH_PATH)"
    if running_in_ci():
        pytest.fail(message, pytrace=False)
    pytest.skip(message)


def sliver_fan(count: int = 400) -> sr.Mesh:
    """``count`` long thin triangles from an apex at the left to a far edge at the right."""
    ys = np.linspace(-1.5, 1.5, count + 1)
    positions = np.concatenate([[[-2.5, 0.1, 0.0]], np.stack([np.full_like(ys, 2.5), ys, 0.3 * ys], 1)])
    faces = np.stack([np.zeros(count, np.int64), np.arange(1, count + 1), np.arange(2, count + 2)], 1)
    return sr.Mesh(positions, faces, name="sliver_fan")


def with_bad_normals() -> sr.Mesh:
    """Vertex normals that are NaN (every fourth) or zero (every seventh): both sides shade a pixel
    whose interpolated normal is not finite or of zero length with the ambient term alone (the
    shared mode's upload had turned NaN into 0, which GL then lit)."""
    mesh = sr.primitives.icosphere(2)
    normals = mesh.normals.copy()
    normals[1::4] = np.nan
    normals[::7] = 0.0
    return sr.Mesh(mesh.positions, mesh.faces, normals, name="icosphere_bad_normals")


def with_nan_vertex() -> sr.Mesh:
    mesh = sr.primitives.icosphere(2)
    positions = mesh.positions.copy()
    positions[5] = np.nan
    return sr.Mesh(positions, mesh.faces, mesh.normals, name="icosphere_nan")


# --------------------------------------------------------------------------- cases


@dataclass(frozen=True)
class Case:
    name: str
    mesh: object  # callable -> Mesh
    camera: sr.Camera = sr.Camera(eye=(0.0, 0.0, 4.0))
    size: tuple = (192, 160)
    model: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0)  # translate, rotate_deg, scale
    cull: str = "none"
    light: object = None
    material: object = None
    shadings: tuple = SHADINGS
    marks: tuple = field(default=(), compare=False)
    exceptions: dict = field(default_factory=dict, compare=False, hash=False)

    def model_matrix(self):
        translate, rotate, scale = self.model
        return sr.model_matrix(translate=translate, rotate_deg=rotate, scale=scale)

    def args(self):
        return dict(model=self.model_matrix(), cull=self.cull, light=self.light, material=self.material)


THREE_LIGHTS = (
    sr.PointLight(position=(7.5, 5.0, 4.5), color=(1.0, 0.9, 0.8)),
    sr.PointLight(position=(-6.0, 2.0, 3.0), color=(0.2, 0.3, 0.9)),
    sr.PointLight(position=(0.0, -5.0, 2.0), color=(0.3, 0.6, 0.2)),
)

CASES = [
    # every built-in mesh and the report's two models, all shadings
    Case("icosphere", lambda: sr.primitives.icosphere(3), size=(256, 256)),
    Case("torus", lambda: sr.primitives.torus(), model=((0, 0, 0), (35, 20, 0), 1.0)),
    Case("uv_sphere", lambda: sr.primitives.uv_sphere(16, 32), model=((0, 0, 0), (20, 30, 0), 1.2)),
    Case("plane", lambda: sr.primitives.plane(2.0, 2.0, 6, 4), model=((0, 0, 0), (-50, 25, 10), 1.3)),
    Case("cube", lambda: sr.primitives.cube(1.5), model=((0, 0, 0), (30, 40, 0), 1.0)),
    Case("suzanne", lambda: shared_mesh("suzanne.obj"), camera=sr.Camera(eye=(0.0, 0.0, 3.0)), size=(320, 240)),
    Case("spot", lambda: shared_mesh("spot_triangulated.obj"), camera=sr.Camera(eye=(1.5, 0.5, 2.5)), size=(300, 300)),
    # hard cases
    Case(  # a floor through the camera: faces cross the near plane and w = 0; vertices at w = 0 exactly
        "floor_through_camera_w0",
        lambda: sr.primitives.plane(20.0, 20.0, 16, 16),
        camera=sr.Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y=90.0, near=0.1, far=30.0),
        model=((0, -1, 0), (-90, 0, 0), 1.0),
    ),
    Case(  # the near plane cuts a sphere: the inside shows
        "near_plane_cuts_sphere",
        lambda: sr.primitives.icosphere(3),
        camera=sr.Camera(eye=(0.3, 0.2, 1.8), target=(0.0, 0.0, 0.0), near=1.5, far=20.0),
    ),
    Case("partly_outside_viewport", lambda: sr.primitives.icosphere(4), size=(200, 150), model=((1.7, 1.1, 0), (0, 0, 0), 1.0)),
    Case("crosses_all_four_edges", lambda: sr.primitives.torus(), model=((0, 0, 0), (70, 0, 10), 2.6)),
    Case("odd_size_257x193", lambda: sr.primitives.torus(), size=(257, 193), model=((0, 0, 0), (30, 20, 0), 1.0)),
    Case("tiny_framebuffer_13x7", lambda: sr.primitives.icosphere(2), size=(13, 7)),
    Case(
        "fov_10",
        lambda: shared_mesh("spot_triangulated.obj"),
        camera=sr.Camera(eye=(0.0, 0.3, 12.0), fov_y=10.0),
        size=(256, 256),
        exceptions=SUBPIXEL_ATTRIBUTES,
    ),
    Case(
        "fov_120",
        lambda: shared_mesh("suzanne.obj"),
        camera=sr.Camera(eye=(0.2, 0.1, 1.3), fov_y=120.0, near=0.1, far=20.0),
        size=(256, 192),
    ),
    Case("cull_back_suzanne", lambda: shared_mesh("suzanne.obj"), camera=sr.Camera(eye=(1.0, 0.5, 2.5)), cull="back"),
    Case("cull_front_suzanne", lambda: shared_mesh("suzanne.obj"), camera=sr.Camera(eye=(1.0, 0.5, 2.5)), cull="front"),
    Case("cull_back_torus", lambda: sr.primitives.torus(), model=((0, 0, 0), (40, 0, 0), 1.0), cull="back"),
    Case("cull_front_torus", lambda: sr.primitives.torus(), model=((0, 0, 0), (40, 0, 0), 1.0), cull="front"),
    Case(  # 327,680 triangles at 128 x 128: most smaller than a pixel
        "many_tiny_triangles",
        lambda: sr.primitives.icosphere(7),
        size=(128, 128),
        shadings=("depth", "phong", "flat"),
        marks=(pytest.mark.slow,),
    ),
    Case("long_thin_fan", sliver_fan, size=(256, 160), model=((0, 0, 0), (10, 15, 3), 1.0)),
    Case("long_thin_strip", lambda: sr.primitives.plane(3.2, 2.4, 1, 300), size=(240, 200), model=((0, 0, 0), (0, 0, 3), 1.0)),
    Case(
        "three_lights_blinn_rgb_material",
        lambda: sr.primitives.torus(),
        model=((0, 0, 0), (35, 20, 0), 1.0),
        light=THREE_LIGHTS,
        material=sr.Material(ambient=(0.05, 0.1, 0.15), diffuse=(0.8, 0.5, 0.3), specular=(0.4, 0.6, 0.9), shininess=64.0, model="blinn_phong"),
        shadings=("gouraud", "phong", "flat"),
    ),
    Case("nan_vertex_dropped", with_nan_vertex),
    Case("nan_and_zero_normals", with_bad_normals, shadings=("gouraud", "phong", "flat", "normals")),
    # lit from behind: for a zero normal reflect(-L, 0) = -L, so R.V > 0 here: a degenerate pixel that
    # were lit would get specular; both sides give it the ambient term alone
    Case("nan_and_zero_normals_backlit", with_bad_normals, light=sr.PointLight(position=(0.5, 1.0, -6.0)),
         shadings=("gouraud", "phong")),
    # shininess 0: pow(0, 0), undefined in GLSL, is 0 on llvmpipe (exp2(0 * log2 0)), so the
    # pixels facing away from the reflection get no specular and the others all of k_s
    Case("shininess_zero_phong", lambda: sr.primitives.icosphere(3),
         material=sr.Material(specular=(0.9, 0.6, 0.3), shininess=0.0), shadings=("gouraud", "phong", "flat")),
    Case("shininess_zero_blinn", lambda: sr.primitives.torus(), model=((0, 0, 0), (35, 20, 0), 1.0),
         material=sr.Material(specular=(0.9, 0.6, 0.3), shininess=0.0, model="blinn_phong"),
         shadings=("gouraud", "phong", "flat")),
]


@functools.lru_cache(maxsize=None)
def case_mesh(case: Case) -> sr.Mesh:
    return case.mesh()


@functools.lru_cache(maxsize=64)
def numpy_render(case: Case, shading: str):
    """The numpy render of a case (the same for both GL input modes)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        return sr.render(case_mesh(case), case.camera, case.size, shading, **case.args())


def gl_render(case: Case, shading: str, mode: str):
    from softraster.gl import render_gl

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        return render_gl(case_mesh(case), case.camera, case.size, shading, mode=mode, **case.args())


def measure(case: Case, shading: str, mode: str) -> tuple[dict, object, object]:
    reference = numpy_render(case, shading)
    candidate = gl_render(case, shading, mode)
    return compare_framebuffers(reference, candidate), reference, candidate


PARAMS = [
    pytest.param(case, shading, mode, id=f"{case.name}-{shading}-{mode}", marks=case.marks)
    for case in CASES
    for shading in case.shadings
    for mode in MODES
]


@pytest.mark.parametrize("case, shading, mode", PARAMS)
def test_parity(case, shading, mode):
    metrics, reference, candidate = measure(case, shading, mode)
    failures = tolerance_failures(metrics, mode, tolerances_for(shading, mode, case))
    where = metrics["coverage_mismatch_pixels"][:10].tolist()
    assert not failures, (
        f"{case.name} {shading} {mode} on {candidate.info['renderer']} ({candidate.info['gl_version']}): "
        f"{failures}\n{summary(metrics)}\nfirst coverage mismatches (row, col): {where}"
    )
    assert metrics["covered_reference"] > 0, "the case draws nothing: it tests nothing"
    fragcoord_z, covered = candidate.info["fragcoord_z"], candidate.coverage
    np.testing.assert_array_equal(np.clip(fragcoord_z[covered], 0, 1), candidate.depth[covered])
    assert candidate.info["backend"] == "gl" and candidate.info["mode"] == mode
    if mode == "shared":  # coverage, faces and depth to the last bit, on every program
        np.testing.assert_array_equal(reference.triangle_id, candidate.triangle_id)
        np.testing.assert_array_equal(reference.depth, candidate.depth)
        if shading in ("depth", "linear_depth"):  # gray = gl_FragCoord.z (unclamped), or its z_e / far in float32: to the bit
            np.testing.assert_array_equal(reference.color, candidate.color)


# --------------------------------------------------------------------------- the GL renderer itself


class _RecordingContext:
    """A moderngl context that records the textures and framebuffers it makes, and can be told
    to fail making a framebuffer."""

    def __init__(self, ctx, fail_framebuffer=False):
        self._ctx, self.made, self.fail_framebuffer = ctx, [], fail_framebuffer

    def __getattr__(self, name):
        return getattr(self._ctx, name)

    def _record(self, item):
        self.made.append(item)
        return item

    def texture(self, *args, **kwargs):
        return self._record(self._ctx.texture(*args, **kwargs))

    def depth_texture(self, *args, **kwargs):
        return self._record(self._ctx.depth_texture(*args, **kwargs))

    def framebuffer(self, *args, **kwargs):
        if self.fail_framebuffer and args and len(args[0]) == 4:  # the render targets', not the parking one
            raise sr.GLUnavailableError("framebuffer creation failed (test)")
        return self._record(self._ctx.framebuffer(*args, **kwargs))


@pytest.mark.parametrize("failure", ["framebuffer", "depth_format"])
def test_render_targets_release_what_they_made_when_a_step_fails(monkeypatch, failure):
    import moderngl

    from softraster.gl import gl_context, targets

    context = gl_context()
    recording = _RecordingContext(context.ctx, fail_framebuffer=failure == "framebuffer")
    fake = dataclasses.replace(context, ctx=recording, caches={})
    if failure == "depth_format":  # the driver gives another depth storage than DEPTH_COMPONENT32F
        monkeypatch.setattr(targets, "depth_format", lambda context, texture: {"depth bits": 24})
    cache = targets.TargetCache(fake)
    parking = list(recording.made)
    assert parking == [fake.caches["parking"]]
    with pytest.raises(sr.GLUnavailableError):
        cache.get((24, 16))
    made = [item for item in recording.made if item not in parking]
    assert len(made) == 5  # four colour targets and the depth buffer, each released again
    assert all(type(item.mglo).__name__ == "InvalidObject" for item in made), made
    assert cache.entries == {}
    cache.release()
    assert isinstance(context.ctx, moderngl.Context)
    fb = sr.render(sr.primitives.icosphere(1), sr.Camera(), (24, 16), "depth", backend="gl")  # GL still fine
    assert fb.coverage.any()


def test_caches_live_on_the_context_and_release_targets_frees_them():
    from softraster.gl import gl_context, release_targets

    context = gl_context()
    mesh = sr.primitives.icosphere(1)
    first = sr.render(mesh, sr.Camera(), (30, 20), "phong", backend="gl")
    assert ("phong", "full") in context.caches["programs"] and (30, 20) in context.caches["targets"].entries
    assert "parking" in context.caches
    held = context.caches["targets"].entries[(30, 20)]
    release_targets(context)
    assert "targets" not in context.caches and type(held.color.mglo).__name__ == "InvalidObject"
    release_targets(context)  # nothing to release: no error
    again = sr.render(mesh, sr.Camera(), (30, 20), "phong", backend="gl")
    np.testing.assert_array_equal(again.color, first.color)


def test_renderer_info_and_framebuffer_layout():
    from softraster.gl import renderer_info

    info = renderer_info()
    assert info["renderer"] and info["version"] and info["vendor"]
    mesh = sr.primitives.icosphere(2)
    fb = sr.render(mesh, sr.Camera(), (64, 48), "phong", backend="gl")
    assert fb.color.shape == (48, 64, 4) and fb.color.dtype == np.float32
    assert fb.depth.shape == (48, 64) and fb.depth.dtype == np.float32
    assert fb.triangle_id.dtype == np.int64 and fb.bary.shape == (48, 64, 3)
    assert fb.info["renderer"] == info["renderer"] and fb.info["mode"] == "full"
    empty = ~fb.coverage
    assert empty.any() and np.all(fb.depth[empty] == 1.0) and np.all(fb.triangle_id[empty] == -1)
    assert np.allclose(fb.bary[fb.coverage].sum(axis=1), 1.0, atol=1e-5)


def test_row_zero_is_the_top_in_gl_too():
    """A triangle in the upper half of the window (y up) lands in the first rows of the arrays."""
    from softraster.gl import rasterize_clip_gl

    size = (16, 16)
    clip = window_to_clip([(2.0, 12.0), (14.0, 12.0), (8.0, 15.0)], size)
    fb = rasterize_clip_gl(clip, np.array([[0, 1, 2]]), size)
    rows = np.flatnonzero(fb.coverage.any(axis=1))
    assert rows.size and rows.max() < 4


def test_depth_buffer_is_32_bit_float():
    """The DEPTH_COMPONENT32F buffer keeps every float32 depth exactly: values a 24-bit unorm
    buffer could not hold come back bit for bit, equal to the R32F copy of gl_FragCoord.z."""
    from softraster.gl import rasterize_clip_gl

    size = (32, 32)
    depth = np.array([0.0123457, 0.1876543, 0.0914159])  # below 0.25 float32 is finer than 24-bit unorm
    clip = window_to_clip([(0.0, 0.0), (32.0, 0.0), (0.0, 32.0)], size, depth=depth)
    fb = rasterize_clip_gl(clip, np.array([[0, 1, 2]]), size)
    stored = fb.depth[fb.coverage]
    assert stored.size > 400
    assert np.array_equal(stored, fb.info["fragcoord_z"][fb.coverage])
    unorm24 = (np.rint(stored.astype(np.float64) * (2**24 - 1)) / (2**24 - 1)).astype(np.float32)
    assert np.mean(stored != unorm24) > 0.9  # not quantised to 24 bits


def test_render_targets_survive_many_sizes():
    """More sizes than the target cache holds (the moderngl framebuffer-release trap)."""
    from softraster.gl.targets import MAX_CACHED_SIZES

    mesh = sr.primitives.icosphere(1)
    for k in range(MAX_CACHED_SIZES + 3):
        size = (20 + k, 17 + 2 * k)
        fb = sr.render(mesh, sr.Camera(), size, "depth", backend="gl")
        assert fb.size == size and fb.coverage.any()
    again = sr.render(mesh, sr.Camera(), (20, 17), "depth", backend="gl")
    assert np.array_equal(again.triangle_id, sr.render(mesh, sr.Camera(), (20, 17), "depth").triangle_id)


def test_gl_errors_are_softraster_errors():
    from softraster.gl import render_gl

    mesh = sr.primitives.icosphere(1)
    with pytest.raises(sr.ParameterError, match="mode"):
        render_gl(mesh, sr.Camera(), (8, 8), "depth", mode="half")
    with pytest.raises(sr.ParameterError, match="shading"):
        render_gl(mesh, sr.Camera(), (8, 8), "toon")
    with pytest.raises(sr.ParameterError, match="light"):
        render_gl(mesh, sr.Camera(), (8, 8), "phong", light=[sr.PointLight()] * 9)
    with pytest.raises(sr.ParameterError, match="cull"):
        render_gl(mesh, sr.Camera(), (8, 8), "depth", cull="sideways")


def test_nan_faces_are_dropped_and_counted():
    from softraster.gl import render_gl

    with pytest.warns(sr.SoftrasterWarning, match="NaN"):
        fb = render_gl(with_nan_vertex(), sr.Camera(), (64, 64), "depth")
    assert fb.info["dropped_nonfinite"] == 5  # vertex 5 of icosphere(2) has five faces


def test_unavailable_gl_says_what_to_install(monkeypatch):
    """Without moderngl the error names the extra and Debian's EGL packages."""
    import builtins

    from softraster.gl import context as gl_context_module

    real_import = builtins.__import__

    def no_moderngl(name, *args, **kwargs):
        if name == "moderngl":
            raise ImportError("No module named 'moderngl'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(gl_context_module, "_CONTEXT", None)
    monkeypatch.setattr(gl_context_module, "_FAILURE", None)
    monkeypatch.setattr(builtins, "__import__", no_moderngl)
    with pytest.raises(sr.GLUnavailableError) as error:
        gl_context_module.gl_context()
    for needed in ("softraster[gl]", "libegl1", "libegl-mesa0", "libgl1-mesa-dri"):
        assert needed in str(error.value)
    assert gl_context_module.gl_available() is False


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("blinn", [False, True], ids=["phong", "blinn_phong"])
def test_a_light_on_a_vertex_gives_the_numpy_colour_not_nan(mode, blinn):
    """A light exactly at a lit vertex: L = normalize(0). numpy's normalize gives (0, 0, 0) (that
    light adds nothing there for n > 0); GLSL's builtin would give NaN, which Gouraud would spread
    over the whole triangle. lighting.glsl's normalize_or_zero is the numpy twin. The vertex and
    the light are exact in float32, so both sides see L = 0 exactly (identity model matrix)."""
    from softraster.gl import render_gl

    positions = np.array([[0.5, 0.25, 0.0], [-1.0, -0.75, 0.0], [1.0, -0.5, 0.0]])
    mesh = sr.Mesh(positions, np.array([[0, 1, 2]]), np.tile([0.0, 0.0, 1.0], (3, 1)), name="lit_vertex")
    camera, size = sr.Camera(eye=(0.0, 0.0, 3.0)), (48, 40)
    light = sr.PointLight(position=(0.5, 0.25, 0.0))
    material = sr.Material(model="blinn_phong" if blinn else "phong")
    reference = sr.render(mesh, camera, size, "gouraud", light=light, material=material)
    candidate = render_gl(mesh, camera, size, "gouraud", light=light, material=material, mode=mode)
    assert reference.coverage.sum() > 100 and np.isfinite(reference.color).all()
    assert np.isfinite(candidate.color).all(), "GL's lighting gave NaN at the light"
    metrics = compare_framebuffers(reference, candidate)
    assert tolerance_failures(metrics, mode, tolerances_for("gouraud", mode)) == [], summary(metrics)


#: GLSL functions named otherwise than their numpy twin (the reason is in the comment above each).
GLSL_FUNCTION_RENAMES = {
    "normalize_or_zero": "normalize",  # GLSL forbids redefining the builtin normalize
    "write_visibility": "Fragments",   # writes the fields of a Fragments entry
}
#: Names GLSL reserves, renamed in the GLSL twin (GLSL name -> numpy name; said in a comment there).
GLSL_NAME_RENAMES = {"half_vector": "half", "centroid_point": "centroid"}
#: Twins whose GLSL parameters are not the numpy function's, with what they are instead
#: (documented in the comment above each GLSL function).
GLSL_SIGNATURES = {
    # mode shared: numpy's vertex stage runs in numpy; GL gets its result, a VertexOutput
    ("vertex_shared.glsl", "vertex_stage"): lambda: [f.name for f in dataclasses.fields(VertexOutput)],
    # numpy's (mesh, camera, size, model) are the attributes and uniforms of the GLSL stage
    ("vertex_output.glsl", "vertex_output"): lambda: [],
}

_GLSL_FUNCTION = re.compile(r"^(?P<type>\w+)\s+(?P<name>\w+)\s*\((?P<params>[^)]*)\)\s*\{", re.MULTILINE)
_GLSL_STRUCT = re.compile(r"^struct\s+(?P<name>\w+)\s*\{(?P<body>[^}]*)\}", re.MULTILINE)


def _comment_block(text: str, start: int) -> list[str]:
    block = []
    for line in reversed(text[:start].rstrip("\n").splitlines()):
        if not line.startswith("//"):
            break
        block.append(line)
    return block[::-1]


def _twin(block: list[str], where: str):
    """(module path, name, object) of the '// numpy twin: path::name' line of a comment block."""
    twins = [line.split("numpy twin:")[1] for line in block if "numpy twin:" in line]
    assert twins, f"{where} has no '// numpy twin:' comment above it"
    module, _, name = twins[0].strip().split(" ")[0].partition("::")
    module_name = "softraster." + module.removeprefix("softraster/").removesuffix(".py").replace("/", ".")
    twin = getattr(importlib.import_module(module_name), name, None)
    assert twin is not None, f"{where}: {twins[0]} does not exist"
    return module, name, twin


def _glsl_parameters(text: str) -> list[tuple[str, str]]:
    """(qualifier, name) of each parameter of a GLSL parameter list ('out vec3 n, vec3 a[3]')."""
    parameters = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        words = item.split()
        qualifier = words[0] if words[0] in ("in", "out", "inout") else "in"
        parameters.append((qualifier, words[-1].split("[")[0]))
    return parameters


def test_every_glsl_function_names_its_numpy_twin_with_its_parameters():
    """Each function of the GLSL sources (but main) has a '// numpy twin: path::name' comment in
    the comment block right above it, naming an existing softraster function of the same name,
    whose parameters have the names of the GLSL function's (in) parameters, in order (renames of
    GLSL-reserved words: GLSL_NAME_RENAMES; other signatures: GLSL_SIGNATURES, each documented).
    GLSL out parameters stand for what numpy returns: the comment says so. A numpy twin's
    ``dtype`` (the lighting's precision, float32 or float64) has no GLSL parameter: GLSL's float
    is float32. Each GLSL struct with a twin has the twin dataclass's fields."""
    from softraster.gl.programs import SHADER_DIR

    checked = 0
    for path in sorted(SHADER_DIR.iterdir()):
        text = path.read_text()
        for match in _GLSL_FUNCTION.finditer(text):
            name = match.group("name")
            if name == "main":
                continue
            where = f"{path.name}: {name}"
            block = _comment_block(text, match.start())
            _, function, twin = _twin(block, where)
            assert function == GLSL_FUNCTION_RENAMES.get(name, name), f"{where} points at {function}"
            parameters = _glsl_parameters(match.group("params"))
            inputs = [GLSL_NAME_RENAMES.get(p, p) for q, p in parameters if q != "out"]
            outputs = [GLSL_NAME_RENAMES.get(p, p) for q, p in parameters if q == "out"]
            if (path.name, name) in GLSL_SIGNATURES:
                expected = GLSL_SIGNATURES[(path.name, name)]()
            elif dataclasses.is_dataclass(twin):  # a GLSL function filling some fields of a record
                fields = [f.name for f in dataclasses.fields(twin)]
                assert set(inputs) <= set(fields), f"{where}: {inputs} are not all fields of {function} {fields}"
                expected = inputs
            else:  # a numpy twin's ``dtype`` is its precision: GLSL's float is float32, no parameter
                expected = [p for p in inspect.signature(twin).parameters if p != "dtype"]
            assert inputs == expected, f"{where}({', '.join(inputs)}): its numpy twin takes ({', '.join(expected)})"
            if outputs:
                returned = " ".join(block)
                assert "numpy returns (" in returned and all(re.search(rf"\b{o}\b", returned) for o in outputs), (
                    f"{where}: out parameters {outputs} must be what its twin returns, said in its comment")
            checked += 1
        for match in _GLSL_STRUCT.finditer(text):
            where = f"{path.name}: struct {match.group('name')}"
            _, _, twin = _twin(_comment_block(text, match.start()), where)
            members = [line.strip().split()[-1] for line in match.group("body").strip().rstrip(";").split(";")]
            assert members == [f.name for f in dataclasses.fields(twin)], f"{where}: {members}"
    assert checked >= 13
    # the renames are said where they are made, and are names the numpy twins use
    for path in sorted(SHADER_DIR.iterdir()):
        text = path.read_text()
        for glsl, numpy_name in GLSL_NAME_RENAMES.items():
            if re.search(rf"\b{glsl}\b", text):
                assert re.search(rf"//.*\b{numpy_name}\b", text), f"{path.name}: the rename {numpy_name} -> {glsl} is not said"


# --------------------------------------------------------------------------- fill rule, snapping, clipping


def numpy_ids(clip, faces, size, cull="none") -> np.ndarray:
    """(H, W) int64 triangle ids of the numpy pipeline from clip coordinates, row 0 at the top."""
    fragments, _ = sr.rasterize_clip(clip, faces, size, cull)
    return fragments.image(fragments.face, -1, np.int64)


def numpy_depth(clip, faces, size) -> np.ndarray:
    fragments, _ = sr.rasterize_clip(clip, faces, size)
    return fragments.image(fragments.depth, 1.0, np.float32)


# Pairs of triangles sharing an edge through pixel centres (window x, y; y up; 16 x 16 pixels).
SHARED_EDGES = {
    # A above, B below a horizontal edge y = 5.5 from x = 2.5 to 10.5
    "horizontal": ([(2.5, 5.5), (10.5, 5.5), (6.5, 9.5)], [(2.5, 5.5), (6.5, 1.5), (10.5, 5.5)]),
    # A left, B right of a vertical edge x = 5.5 from y = 2.5 to 10.5
    "vertical": ([(5.5, 2.5), (5.5, 10.5), (1.5, 6.5)], [(5.5, 2.5), (9.5, 6.5), (5.5, 10.5)]),
    # a square of pixel centres split along its diagonal (outer edges horizontal and vertical)
    "square_diagonal": ([(2.5, 2.5), (12.5, 2.5), (12.5, 12.5)], [(2.5, 2.5), (12.5, 12.5), (2.5, 12.5)]),
    "square_antidiagonal": ([(2.5, 2.5), (12.5, 2.5), (2.5, 12.5)], [(12.5, 2.5), (12.5, 12.5), (2.5, 12.5)]),
}


@pytest.mark.parametrize("name", sorted(SHARED_EDGES))
@pytest.mark.parametrize("winding", ["ccw", "cw"])
def test_fill_rule_on_shared_edges_matches_llvmpipe(name, winding):
    """Pixel centres on horizontal and vertical edges: GL and numpy draw the same pixels with the
    same triangle, and GL draws each centre on the shared edge exactly once (tested with both
    depth orders: a centre covered by both shows the nearer triangle in both orders, a gap shows -1)."""
    from softraster.gl import rasterize_clip_gl

    size = (16, 16)
    first, second = SHARED_EDGES[name]
    if winding == "cw":
        first, second = first[::-1], second[::-1]
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    shown = []
    for near_first in (True, False):
        depth = np.repeat([0.3, 0.6] if near_first else [0.6, 0.3], 3)
        clip = window_to_clip(first + second, size, depth=depth)
        gl = rasterize_clip_gl(clip, faces, size)
        np.testing.assert_array_equal(gl.triangle_id, numpy_ids(clip, faces, size), err_msg=f"{name} near_first={near_first}")
        shown.append(gl.triangle_id)
        # and exactly the same depth: window z of the corners, float32 plane
        np.testing.assert_array_equal(gl.depth, numpy_depth(clip, faces, size))
    both = (shown[0] == 0) & (shown[1] == 1)  # the nearer one each time: covered twice
    assert not both.any(), f"{name}: pixel centres drawn twice at {np.argwhere(both).tolist()}"


def test_llvmpipe_owns_left_and_bottom_edges():
    """Direct evidence of the fill rule in GL's y-up window coordinates: of an axis-aligned
    rectangle of pixel centres (2.5 .. 12.5)^2, GL draws the left column and the bottom row
    (window y = 2.5), not the right column nor the top row, as softraster/rasterize.py says."""
    from softraster.gl import rasterize_clip_gl

    size = (16, 16)
    first, second = SHARED_EDGES["square_diagonal"]
    clip = window_to_clip(first + second, size)
    drawn = rasterize_clip_gl(clip, np.array([[0, 1, 2], [3, 4, 5]]), size).coverage[::-1]  # row index = window y
    # window pixel (i, j) has its centre at (i + 0.5, j + 0.5): the rectangle spans i, j in 2 .. 12
    assert drawn[2, 2:12].all(), "bottom edge (y = 2.5) is inclusive"
    assert not drawn[12, 2:13].any(), "top edge (y = 12.5) is exclusive"
    assert drawn[2:12, 2].all(), "left edge (x = 2.5) is inclusive"
    assert not drawn[2:13, 12].any(), "right edge (x = 12.5) is exclusive"
    assert drawn.sum() == 10 * 10


@pytest.mark.parametrize("seed", range(6))
def test_random_clip_space_triangles_match_exactly(seed):
    """Random triangles in clip space, many crossing the near plane, w = 0 and the viewport
    edges, some overlapping: shared mode must give identical coverage, identical triangle ids
    (but at exact depth ties) and identical depth."""
    from softraster.gl import rasterize_clip_gl

    rng = np.random.default_rng(seed)
    size = (97, 61)
    count = 300
    w = rng.uniform(-0.5, 2.0, size=(count * 3, 1))
    xyz = rng.uniform(-1.6, 1.6, size=(count * 3, 3)) * np.abs(w)
    xyz[::7] *= 4.0  # some far outside the view volume
    clip = np.concatenate([xyz, w], axis=1).astype(np.float32)
    faces = np.arange(count * 3).reshape(count, 3)
    gl = rasterize_clip_gl(clip, faces, size)
    fragments, _ = sr.rasterize_clip(clip, faces, size)
    reference = sr.Framebuffer(
        color=np.zeros(gl.color.shape, np.float32),
        depth=fragments.image(fragments.depth, 1.0, np.float32),
        triangle_id=fragments.image(fragments.face, -1, np.int64),
        bary=fragments.image(fragments.bary.astype(np.float32), 0.0, np.float32),
    )
    metrics = compare_framebuffers(reference, gl)
    assert metrics["covered_reference"] > 1000
    assert metrics["coverage_mismatches"] == 0, summary(metrics)
    assert metrics["triangle_id_mismatches_not_tied"] == 0, summary(metrics)
    assert metrics["depth_max_abs"] == 0.0, summary(metrics)  # identical depth, as the docstring says (measured 0.0)


def test_minute_clip_coordinates_drop_the_far_corner_pieces_quietly():
    """Clip coordinates of 1e-27 to 1e-4: the float32 clipper (Mesa's, reproduced exactly) makes
    a corner at w = -1.3e-33, 1e8 pixels off screen. softraster drops the pieces with a corner
    beyond 2^21 pixels (triangle_setup._WINDOW_LIMIT: past it int64 edge functions could
    overflow) without a warning, and draws only pixels that llvmpipe draws too (llvmpipe wraps
    such a corner's int32 fixed-point coordinates and draws more: measured 292 pixels to 54)."""
    from softraster.gl import rasterize_clip_gl

    clip = np.array([[-9.315240458818153e-05, -3.9861413824837655e-05, 8.834190521156415e-05, 8.75156038091518e-05],
                     [-3.5189084719028374e-12, -5.115794073085045e-12, -5.542444107831113e-12, 6.225995847347621e-12],
                     [-1.539034211201659e-27, 3.1662213174458326e-27, -2.61595713228015e-27, 1.1649382084264795e-27]],
                    np.float32)
    faces, size = np.array([[0, 1, 2]]), (64, 64)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fragments, stats = sr.rasterize_clip(clip, faces, size)
    assert stats["triangles_rasterized"] == 1 and fragments.count > 0
    ids = fragments.image(fragments.face, -1, np.int64)
    gl = rasterize_clip_gl(clip, faces, size)
    assert np.all(gl.triangle_id[ids >= 0] == 0)


def test_flat_program_depth_is_the_unfused_viewport_of_llvmpipe():
    """Why softraster's "flat" rasterizes with an unfused viewport transform: llvmpipe runs the
    viewport of a program WITH a geometry shader in C (x * (1/w) * scale + trans, two roundings)
    and fuses it (LLVM fmuladd) in a program WITHOUT one. GL's flat program and its depth program
    draw the same pixels with the same faces but not the same depth; softraster reproduces each
    exactly (shading.register_shader(..., geometry_stage=True))."""
    case = next(c for c in CASES if c.name == "odd_size_257x193")
    with_gs, without_gs = gl_render(case, "flat", "shared"), gl_render(case, "depth", "shared")
    np.testing.assert_array_equal(with_gs.triangle_id, without_gs.triangle_id)
    covered = with_gs.coverage
    assert np.count_nonzero(with_gs.depth[covered] != without_gs.depth[covered]) > 100
    np.testing.assert_array_equal(without_gs.depth, numpy_render(case, "depth").depth)
    flat = numpy_render(case, "flat")
    np.testing.assert_array_equal(flat.triangle_id, with_gs.triangle_id)
    np.testing.assert_array_equal(flat.depth, with_gs.depth)


# --------------------------------------------------------------------------- every scene of scenes/


def scene_panels() -> list:
    """(id, Scene) of every scene file of scenes/ and every panel of its figure."""
    panels = []
    for path in sorted((REPO / "scenes").glob("*.toml")):
        try:
            panels += [(scene.name if label is not None else path.stem, scene) for label, scene in scene_file_scenes(path)]
        except sr.SceneError as error:  # a missing shared mesh: reported by the test, not at collection
            panels.append((path.stem, error))
    return panels


def scene_measurements(scene) -> list[tuple[str, str, dict, list[str]]]:
    """(shading, mode, metrics, failures) of one scene in every shading and both modes."""
    results = []
    for shading in SHADINGS:
        variant = scene.replace(shading=shading)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sr.SoftrasterWarning)
            reference = variant.render()
            for mode in MODES:
                metrics = compare_framebuffers(reference, variant.render(backend="gl", mode=mode))
                # scene_tolerances: the scene's depth format's bounds and its predicted z-fighting (issue 14)
                results.append((shading, mode, metrics, tolerance_failures(metrics, mode,
                                                                           scene_tolerances(variant, shading, mode))))
    return results


@pytest.mark.parametrize("name, scene", [pytest.param(n, s, id=n) for n, s in scene_panels()])
def test_every_scene_panel_in_every_shading_and_mode(name, scene):
    """Issue 4's acceptance on every scene of scenes/ (each panel of a figure), every shading, both modes."""
    if isinstance(scene, Exception):
        if running_in_ci():
            pytest.fail(str(scene), pytrace=False)
        pytest.skip(str(scene))
    bad = [f"{shading} {mode}: {failures}\n  {summary(metrics)}" for shading, mode, metrics, failures in scene_measurements(scene) if failures]
    assert not bad, f"{name}:\n" + "\n".join(bad)


# --------------------------------------------------------------------------- the table of measurements


def measurement_table(cases=CASES) -> list[str]:
    """One line per case x shading x mode with the main metrics (``python tests/test_gl_parity.py``)."""
    from softraster.gl import renderer_info

    info = renderer_info()
    lines = [f"# {info['renderer']} / {info['version']}"]
    for case in cases:
        for shading in case.shadings:
            for mode in MODES:
                metrics, _, _ = measure(case, shading, mode)
                failures = tolerance_failures(metrics, mode, tolerances_for(shading, mode, case))
                lines.append(f"{case.name:34s} {shading:12s} {mode:6s} {'FAIL ' + str(failures) if failures else 'ok'}  {summary(metrics)}")
    return lines


def scene_table() -> list[str]:
    lines = []
    for name, scene in scene_panels():
        if isinstance(scene, Exception):
            lines.append(f"{name:34s} skipped: {scene}")
            continue
        for shading, mode, metrics, failures in scene_measurements(scene):
            lines.append(f"{name:34s} {shading:12s} {mode:6s} {'FAIL ' + str(failures) if failures else 'ok'}  {summary(metrics)}")
    return lines


if __name__ == "__main__":
    import sys

    wanted = set(sys.argv[1:])
    print("\n".join(measurement_table([c for c in CASES if not wanted or c.name in wanted])))
    if not wanted or "scenes" in wanted:
        print("\n".join(scene_table()))


@pytest.mark.parametrize("depth_mode", ["standard", "reversed", "reversed_infinite"])
@pytest.mark.parametrize("depth_format", ["float32", "unorm24"])
def test_the_depth_programs_show_gl_fragcoord_z_unclamped(depth_mode, depth_format):
    """gl_FragCoord.z is the depth plane at the centre, not clamped: at a pixel whose centre the
    snapped corners cover and the real ones do not (an edge-on sliver), the plane extrapolates to
    -20 here, which llvmpipe's Z-buffer program shows while its depth test and buffer take 0.
    numpy showed the clamped 0. Both depth programs, in shared mode: the depth program's colour
    to the last bit (GL's own gl_FragCoord.z read back is the same number), Z' within 1e-6 (its
    division in float32 on GL), the reference pipeline equal to the engine."""
    from softraster.gl import render_gl

    mesh = sr.Mesh([[-0.29082561, -0.20768282, 0.95646806], [-0.61892421, -0.44198282, -0.69261175],
                    [0.68412893, 0.48854646, -0.69087179]], [[0, 1, 2]], name="edge_on_sliver")
    camera, size = sr.Camera(eye=(0.0, 0.0, 5.0), near=1.0, far=20.0), (48, 48)
    settings = dict(depth_mode=depth_mode, depth_format=depth_format)
    for shading in ("depth", "linear_depth"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sr.SoftrasterWarning)
            reference = sr.render(mesh, camera, size, shading, **settings)
            candidate = render_gl(mesh, camera, size, shading, mode="shared", **settings)
            readable = sr.reference.render(mesh, camera, size, shading, **settings)
        covered = candidate.coverage
        assert covered.sum() >= 1 and np.array_equal(reference.coverage, covered)
        fragcoord_z = candidate.info["fragcoord_z"][covered]
        assert (fragcoord_z < 0).any() or (fragcoord_z > 1).any(), "the case no longer extrapolates: it tests nothing"
        np.testing.assert_array_equal(reference.depth, candidate.depth)  # the buffer: clamped, to the bit
        if shading == "depth":
            np.testing.assert_array_equal(reference.color[covered][:, 0], fragcoord_z)
            np.testing.assert_array_equal(reference.color, candidate.color)
        else:
            np.testing.assert_allclose(reference.color, candidate.color, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(readable.color, reference.color)
