"""The depth equations cross-checked against rendering: planes facing the camera at known
distances, rendered by softraster and by real OpenGL (moderngl, EGL), and a real
DEPTH_COMPONENT24 buffer read back to show its quantization steps (the report's Fig. 7), and a
real reversed-Z set-up (glClipControl, a DEPTH_COMPONENT32F buffer) against softraster.depth.

GL tests are marked ``gl`` and get their context from tests/conftest.py's ``gl_context``:
without a GL 4.5 context they skip, except in CI (``CI=true``), where they fail. The GL side is
softraster.gl.render_gl and, for the DEPTH_COMPONENT24 buffer, this file's minimal moderngl
program.
"""

from __future__ import annotations

import numpy as np
import pytest

import softraster as sr
from softraster import depth as D
from softraster.transforms import rotation_y, translation

N, F = 1.5, 20.0
Q24 = 2**24 - 1
DISTANCES = (1.5001, 1.55, 1.6, 2.0, 2.7906977, 3.35, 5.0, 7.7, 10.0, 15.0, 19.9, 19.999)
SIZE = (48, 32)

# a camera at the origin looking down -z; planes are moved to z = -d by their model matrix
CAMERA = sr.Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), fov_y=45.0, near=N, far=F)
PLANE = sr.primitives.plane(200.0, 200.0)  # fills the view at every distance up to far


def _plane_model(distance: float, yaw_deg: float = 0.0) -> np.ndarray:
    return translation((0.0, 0.0, -distance)) @ rotation_y(yaw_deg)


# --------------------------------------------------------------------------- softraster alone


@pytest.mark.parametrize("distance", DISTANCES)
def test_softraster_plane_depth_linearizes_to_its_distance(distance):
    """The stored (float32) depth of a plane at a known distance, linearized, is the distance
    within the float32 round-trip bound of softraster.depth.roundtrip_bound."""
    fb = sr.render(PLANE, CAMERA, SIZE, shading="depth", model=_plane_model(distance))
    assert fb.coverage.all()
    stored = fb.depth
    assert stored.dtype == np.float32
    bound = D.roundtrip_bound(distance, N, F, np.float32)
    for linear in (D.linearize(stored.astype(np.float64), N, F), D.linearize(stored, N, F).astype(np.float64)):
        assert np.max(np.abs(linear - distance)) / distance <= bound
    # against the exact window depth: the float32 arithmetic error is absolute, of order
    # u (f + n) / (f - n) (so many ulps of a depth near 0), within depth_roundtrip_bound
    exact = D.window_depth(distance, N, F)
    assert np.max(np.abs(stored.astype(np.float64) - exact)) <= D.depth_roundtrip_bound(N, F, np.float32)
    # the camera-at-a-distance form of the same scene (plane at the origin) agrees
    camera = CAMERA.replace(eye=(0.0, 0.0, distance), target=(0.0, 0.0, 0.0))
    moved = sr.render(PLANE, camera, SIZE, shading="depth")
    assert np.max(np.abs(D.linearize(moved.depth.astype(np.float64), N, F) - distance)) / distance <= bound


def test_softraster_linear_depth_view_is_distance_over_far():
    for distance in (2.0, 10.0):
        fb = sr.render(PLANE, CAMERA, SIZE, shading="linear_depth", model=_plane_model(distance))
        np.testing.assert_allclose(fb.color[..., 0], distance / F, rtol=4 * D.roundtrip_bound(distance, N, F, np.float32))


@pytest.mark.parametrize("depth_mode", ["reversed", "reversed_infinite"])
def test_the_linear_depth_view_is_distance_over_far_with_reversed_z_too(depth_mode):
    """The Z'-buffer program linearizes the depth it reads by the buffer's own mapping: with
    reversed Z, z_e = n f / (n + r (f - n)) (n / r at infinity), not the report's
    2nf / (f + n - z_n (f - n)), which read a reversed depth of a plane at 2 as 0.2287 of far
    where 2 / 20 = 0.1 is right. numpy and GL alike (float32, as GLSL; both within 1e-6 of the
    exact distance / far)."""
    from softraster.gl import render_gl

    for distance in (2.0, 10.0):
        model = _plane_model(distance)
        fb = sr.render(PLANE, CAMERA, SIZE, shading="linear_depth", model=model, depth_mode=depth_mode)
        gl = render_gl(PLANE, CAMERA, SIZE, "linear_depth", model=model, depth_mode=depth_mode, mode="shared")
        covered = fb.coverage
        assert covered.sum() > 100
        np.testing.assert_allclose(fb.color[..., 0][covered], distance / F, rtol=1e-6)
        np.testing.assert_array_equal(fb.color, gl.color)


# --------------------------------------------------------------------------- GL


class _GL:
    """softraster.gl's context (moderngl ``ctx``, raw GL entry points ``raw``) and a parking
    framebuffer."""

    def __init__(self, context):
        self.context, self.ctx, self.raw = context, context.ctx, context.raw
        self._parking = None

    def park(self):
        """Bind a framebuffer that is never released (releasing the bound one is a moderngl trap)."""
        if self._parking is None:
            self._parking = self.ctx.framebuffer([self.ctx.renderbuffer((1, 1))])
        self._parking.use()


@pytest.fixture(scope="module")
def gl(gl_context):
    """tests/conftest.py's ``gl_context`` (it skips outside CI and fails in CI when there is none)."""
    return _GL(gl_context)


VERTEX = """#version 450
uniform mat4 mvp;
in vec3 position;
void main() { gl_Position = mvp * vec4(position, 1.0); }
"""
FRAGMENT = """#version 450
out vec4 depth_copy;
void main() { depth_copy = vec4(gl_FragCoord.z, 0.0, 0.0, 1.0); }
"""


class _MinimalRenderer:
    """A GL program of our own, the smallest that does what the report's Z-buffer does: gl_Position = P V M p,
    gl_FragCoord.z copied to an R32F target, and a depth attachment made by moderngl's
    ``ctx.depth_texture`` (DEPTH_COMPONENT24, the usual window depth buffer)."""

    def __init__(self, gl: _GL, size):
        import moderngl

        self.moderngl, self.gl, self.size = moderngl, gl, size
        ctx = gl.ctx
        self.program = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT)
        self.copy = ctx.texture(size, 1, dtype="f4")
        self.depth = ctx.depth_texture(size)
        self.framebuffer = ctx.framebuffer(color_attachments=[self.copy], depth_attachment=self.depth)

    def depth_format(self) -> dict:
        """Internal format, depth bits and type of the depth attachment, as the driver reports
        them (glGetTexLevelParameteriv, softraster.gl.targets.depth_format)."""
        from softraster.gl.targets import depth_format

        return depth_format(self.gl.context, self.depth)

    def draw(self, mesh, camera, model) -> tuple[np.ndarray, np.ndarray]:
        """(gl_FragCoord.z copy, depth buffer read back as floats), both (H, W) float32, row 0 = top."""
        moderngl, ctx = self.moderngl, self.gl.ctx
        width, height = self.size
        mvp = (camera.projection_matrix(width / height) @ camera.view_matrix() @ model).astype(np.float32)
        corners = np.ascontiguousarray(mesh.positions[mesh.faces].reshape(-1, 3), dtype=np.float32)
        buffer = ctx.buffer(corners.tobytes())
        vao = ctx.vertex_array(self.program, [(buffer, "3f", "position")])
        try:
            self.program["mvp"].write(np.ascontiguousarray(mvp.T).tobytes())  # GLSL is column-major
            self.framebuffer.use()
            ctx.enable_only(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            self.framebuffer.clear(1.0, 0.0, 0.0, 1.0, depth=1.0)
            vao.render(moderngl.TRIANGLES)
            copy = np.frombuffer(self.copy.read(alignment=1), dtype=np.float32).reshape(height, width)
            stored = np.frombuffer(self.depth.read(alignment=1), dtype=np.float32).reshape(height, width)
        finally:
            vao.release()
            buffer.release()
        return copy[::-1].copy(), stored[::-1].copy()

    def release(self):
        self.gl.park()
        for item in (self.framebuffer, self.copy, self.depth, self.program):
            item.release()


@pytest.fixture(scope="module")
def minimal(gl):
    renderer = _MinimalRenderer(gl, SIZE)
    yield renderer
    renderer.release()


def _gl_depth(mesh, model, mode: str = "full") -> np.ndarray:
    """(H, W) float32 depth by GL (softraster.gl.render_gl), 1.0 where nothing is drawn."""
    from softraster.gl import render_gl

    return render_gl(mesh, CAMERA, SIZE, "depth", model=model, mode=mode).depth


@pytest.mark.gl
@pytest.mark.parametrize("distance", DISTANCES)
def test_gl_and_softraster_depth_agree(minimal, distance):
    """GL fed softraster's clip coordinates (mode shared) stores softraster's depth bit for bit;
    GL's own vertex stage (mode full, float32 arithmetic) is within one rounding of a float32 in
    [0.5, 1), 2^-24 (measured on llvmpipe: 0 or 5.96e-8 = 2^-24, by distance); this file's
    minimal program (its mvp multiplied in float64, as softraster does, and rounded once) agrees
    bit for bit (measured on llvmpipe)."""
    fb = sr.render(PLANE, CAMERA, SIZE, shading="depth", model=_plane_model(distance))
    np.testing.assert_array_equal(_gl_depth(PLANE, _plane_model(distance), "shared"), fb.depth)
    gl_depth = _gl_depth(PLANE, _plane_model(distance))
    assert np.all(gl_depth < 1.0)  # covered everywhere
    assert np.max(np.abs(gl_depth.astype(np.float64) - fb.depth)) <= 2.0**-24
    linear = D.linearize(gl_depth.astype(np.float64), N, F)
    assert np.max(np.abs(linear - distance)) / distance <= D.roundtrip_bound(distance, N, F, np.float32)
    copy, _ = minimal.draw(PLANE, CAMERA, _plane_model(distance))
    np.testing.assert_array_equal(copy, fb.depth)


SMALL_PLANE = sr.primitives.plane(2.0, 2.0)


@pytest.mark.gl
@pytest.mark.parametrize("distance", (1.8, 3.0, 10.0))
@pytest.mark.parametrize("yaw", (0.01, 1.0, 20.0, 60.0))
def test_gl_and_softraster_depth_agree_on_a_tilted_plane(minimal, distance, yaw):
    """A tilted plane wholly inside the view volume (no clipping): the depths agree within
    1e-6 (measured on llvmpipe: at most 2.1e-7, a few float32 ulps)."""
    model = _plane_model(distance, yaw) @ sr.transforms.rotation_x(7.0)
    gl_depth = _gl_depth(SMALL_PLANE, model)
    fb = sr.render(SMALL_PLANE, CAMERA, SIZE, shading="depth", model=model)
    np.testing.assert_array_equal(gl_depth < 1.0, fb.coverage)
    assert np.max(np.abs(gl_depth[fb.coverage].astype(np.float64) - fb.depth[fb.coverage])) <= 1e-6


def _codes_from_readback(stored: np.ndarray) -> np.ndarray:
    """The unorm24 code k whose float32(k / (2^24 - 1)) is the value read back (asserted exact)."""
    nearest = np.rint(stored.astype(np.float64) * Q24)
    candidates = nearest[..., None] + np.array([-1.0, 0.0, 1.0])
    values = (candidates / Q24).astype(np.float32)
    which = np.argmin(np.abs(values.astype(np.float64) - stored[..., None]), axis=-1)
    codes = np.take_along_axis(candidates, which[..., None], axis=-1)[..., 0]
    np.testing.assert_array_equal((codes / Q24).astype(np.float32), stored)  # on the unorm24 lattice
    return codes.astype(np.int64)


@pytest.mark.gl
def test_gl_depth_buffer_is_unorm24_with_steps_of_one_over_two_to_the_24_minus_one(minimal):
    """A real DEPTH_COMPONENT24 buffer: every value read back is k / (2^24 - 1); its code is
    softraster.depth.encode(gl_FragCoord.z, "unorm24") within one step -- and exactly the
    float32-arithmetic conversion (encode(..., arithmetic="float32")) on llvmpipe."""
    # ask the driver: DEPTH_COMPONENT24, 24 bits, GL_UNSIGNED_NORMALIZED
    assert minimal.depth_format() == {"internal format": 0x81A6, "depth bits": 24, "depth type": 0x8C17}
    fragcoord, stored = [], []
    for distance in (1.55, 1.6, 1.8, 2.0, 2.5, 3.0, 5.0, 8.0, 12.0, 19.0):
        for yaw in (0.0, 0.01, 1.0, 20.0):
            copy, readback = minimal.draw(PLANE, CAMERA, _plane_model(distance, yaw))
            covered = copy < 1.0
            fragcoord.append(copy[covered])
            stored.append(readback[covered])
    fragcoord, stored = np.concatenate(fragcoord), np.concatenate(stored)
    codes = _codes_from_readback(stored)
    softraster_codes = D.encode(fragcoord, "unorm24").astype(np.int64)
    difference = codes - softraster_codes
    assert np.all(np.abs(difference) <= 1)  # within one unorm24 step everywhere
    exact_match = np.mean(difference == 0)
    assert exact_match > 0.85  # measured on llvmpipe (Mesa 22.3): 91.9 % equal, the rest one lower
    gl_float32 = D.encode(fragcoord, "unorm24", arithmetic="float32").astype(np.int64)
    if "llvmpipe" in minimal.gl.ctx.info["GL_RENDERER"]:
        np.testing.assert_array_equal(codes, gl_float32)  # llvmpipe: rint(float32(z * (2^24 - 1)))
    # and the value read back is that code's k / (2^24 - 1), rounded to float32
    same = codes == gl_float32
    np.testing.assert_array_equal(D.quantize(fragcoord, "unorm24", "float32").astype(np.float32)[same], stored[same])
    # the staircase: distinct stored values differ by whole steps of 1 / (2^24 - 1)
    levels = np.unique(codes)
    steps = np.diff(levels / Q24)
    np.testing.assert_allclose(steps / (1.0 / Q24), np.rint(steps * Q24), rtol=1e-9)
    # the values that fall in one step are told apart by gl_FragCoord.z but not by the buffer
    assert len(np.unique(fragcoord)) > len(levels)


@pytest.mark.gl
def test_gl_unorm24_plane_sweep_shows_the_fig7_staircase(minimal):
    """Planes at distances a fraction of a unorm24 step apart store the same code; a few
    steps apart, different ones; and the distance read back from the buffer is within one
    resolution (softraster.depth.resolution) of the plane's distance."""
    for distance in (1.6, 2.0, 2.5):
        width = D.resolution(distance, N, F, "unorm24")
        _, near_value = minimal.draw(PLANE, CAMERA, _plane_model(distance))
        code = _codes_from_readback(near_value)
        assert len(np.unique(code)) == 1
        back = D.linearize(near_value.astype(np.float64), N, F)
        assert np.all(np.abs(back - distance) <= width + D.roundtrip_bound(distance, N, F, np.float32) * distance)
        _, farther = minimal.draw(PLANE, CAMERA, _plane_model(distance + 4 * width))
        moved = _codes_from_readback(farther)[0, 0] - code[0, 0]
        assert 2 <= moved <= 6  # about 4 steps: float32 vertex positions round the 4-step move


# --------------------------------------------------------------------------- reversed Z in real GL


class _FloatDepthRenderer(_MinimalRenderer):
    """The minimal program into a DEPTH_COMPONENT32F buffer, either the usual way (depth in
    [0, 1] from NDC z in [-1, 1], GL_LESS, cleared to 1) or reversed (glClipControl(GL_LOWER_LEFT,
    GL_ZERO_TO_ONE), softraster.depth.perspective_reversed, GL_GREATER, cleared to 0)."""

    def __init__(self, gl: _GL, size):
        from softraster.gl.targets import depth_texture_32f

        import moderngl

        self.moderngl, self.gl, self.size = moderngl, gl, size
        ctx = gl.ctx
        self.program = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT)
        self.copy = ctx.texture(size, 1, dtype="f4")
        self.depth = depth_texture_32f(gl.context, size)
        self.framebuffer = ctx.framebuffer(color_attachments=[self.copy], depth_attachment=self.depth)

    def draw_planes(self, distances, reversed_z: bool) -> np.ndarray:
        """The depth buffer's value at the centre pixel for each plane distance, (K,) float32."""
        from softraster.gl.context import GL_LOWER_LEFT, GL_NEGATIVE_ONE_TO_ONE, GL_ZERO_TO_ONE

        moderngl, ctx, raw = self.moderngl, self.gl.ctx, self.gl.raw
        width, height = self.size
        projection = (D.perspective_reversed(CAMERA.fov_y, width / height, N, F) if reversed_z
                      else CAMERA.projection_matrix(width / height))
        corners = np.ascontiguousarray(PLANE.positions[PLANE.faces].reshape(-1, 3), dtype=np.float32)
        buffer = ctx.buffer(corners.tobytes())
        vao = ctx.vertex_array(self.program, [(buffer, "3f", "position")])
        values = []
        try:
            raw.glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE if reversed_z else GL_NEGATIVE_ONE_TO_ONE)
            self.framebuffer.use()
            ctx.enable_only(moderngl.DEPTH_TEST)
            ctx.depth_func = ">" if reversed_z else "<"
            for distance in distances:
                mvp = (projection @ CAMERA.view_matrix() @ _plane_model(distance)).astype(np.float32)
                self.program["mvp"].write(np.ascontiguousarray(mvp.T).tobytes())
                self.framebuffer.clear(0.0, 0.0, 0.0, 1.0, depth=0.0 if reversed_z else 1.0)
                vao.render(moderngl.TRIANGLES)
                stored = np.frombuffer(self.depth.read(alignment=1), dtype=np.float32).reshape(height, width)
                copy = np.frombuffer(self.copy.read(alignment=1), dtype=np.float32).reshape(height, width)
                assert len(np.unique(stored)) == 1 and np.array_equal(stored, copy)  # a facing plane, stored as is
                values.append(stored[0, 0])
        finally:
            raw.glClipControl(GL_LOWER_LEFT, GL_NEGATIVE_ONE_TO_ONE)  # GL's default, for every other test
            ctx.depth_func = "<"
            vao.release()
            buffer.release()
        return np.array(values, dtype=np.float32)


@pytest.fixture(scope="module")
def float_depth(gl):
    renderer = _FloatDepthRenderer(gl, (8, 8))
    assert renderer.depth_format() == {"internal format": 0x8CAC, "depth bits": 32, "depth type": 0x1406}
    yield renderer
    renderer.release()


@pytest.mark.gl
def test_gl_reversed_z_stores_softraster_reversed_depth(float_depth):
    """A real reversed-Z set-up (glClipControl ZERO_TO_ONE, softraster.depth.perspective_reversed,
    a float32 buffer, GL_GREATER) stores reversed_window_depth(d) = n (f - d) / ((f - n) d) within
    float32 rounding, 1 at near and 0 at far; linearize_reversed gives the distance back."""
    distances = np.array((1.5001, 1.6, 2.0, 3.35, 5.0, 10.0, 15.0, 19.0, 19.999))
    stored = float_depth.draw_planes(distances, reversed_z=True).astype(np.float64)
    expected = D.reversed_window_depth(distances, N, F)
    # GL's float32 mvp and vertex transform: within float32 rounding of r (measured on llvmpipe:
    # at most 0.72 ulp; 2 ulps allowed for a GPU's own float32 arithmetic)
    ulp = np.spacing(expected.astype(np.float32)).astype(np.float64)
    assert np.all(np.abs(stored - expected) <= 2 * ulp)
    assert np.all(np.diff(stored) < 0)  # nearer is larger
    back = D.linearize_reversed(stored, N, F)
    assert np.all(np.abs(back - distances) / distances <= 1e-6)  # measured on llvmpipe: <= 4.5e-8


@pytest.mark.gl
def test_gl_reversed_z_resolves_far_planes_that_the_usual_float32_buffer_merges(float_depth):
    """Reversed Z's point, in a real float32 buffer: near far, 21 planes a few float32 ulps of the
    distance apart (2e-6 at d = 15) store 21 different reversed values, while the usual mapping,
    whose depth there is close to 1 where float32 is coarse, stores far fewer (each value holds
    several planes); softraster.depth.resolution predicts the ratio."""
    distances = 15.0 + 2e-6 * np.arange(21)
    reversed_values = float_depth.draw_planes(distances, reversed_z=True)
    usual_values = float_depth.draw_planes(distances, reversed_z=False)
    assert len(np.unique(reversed_values)) == distances.size
    assert len(np.unique(usual_values)) <= distances.size // 2  # measured on llvmpipe: 6
    usual, reversed_ = (D.resolution(15.0, N, F, fmt) for fmt in ("float32", "reversed_float32"))
    assert usual / reversed_ > 10  # 8.3e-6 against 2.6e-7 at d = 15: 32 times finer reversed
    assert reversed_ < 2e-6 < usual  # so 2e-6 apart: distinct reversed, about 4 planes per usual value
