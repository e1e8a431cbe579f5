"""The GL renderer: the same scene through real OpenGL, returned as a softraster Framebuffer.

Faces are drawn *unindexed* (each face's three corners expanded into the vertex arrays), so
that gl_PrimitiveID is the face index, and each corner carries the unit vector (1,0,0),
(0,1,0) or (0,0,1): GL interpolates it perspective-correct, which gives the barycentrics of
the original face also on the pieces of clipped faces. State: depth test GL_LESS against a
DEPTH_COMPONENT32F buffer cleared to 1.0, glFrontFace(GL_CCW), face culling per ``cull``, no
blending, viewport (0, 0, W, H), glDepthRange(0, 1).

Input modes (:data:`softraster.gl.programs.MODES`):

* ``"full"``: GL's vertex shader computes gl_Position = (projection * view) * (model * p), the
  order of :func:`softraster.vertex.vertex_stage`, from float32 copies of the float64 matrices
  of :mod:`softraster.transforms`.
* ``"shared"``: gl_Position is :func:`softraster.clip_coordinates` (the float32 clip coordinates
  the numpy clipper consumes), world position and normal those of
  :func:`softraster.pipeline.vertex_output`: only clipping, rasterization and shading differ.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..conventions import validate_size
from ..errors import ParameterError, warn_dropped_nonfinite
from ..framebuffer import Framebuffer
from ..lighting import Material
from ..mesh import Mesh
from ..pipeline import _background, _check_inputs, _validated_model, validate_clip_faces, vertex_output
from ..shading import get_shader
from ..transforms import normal_matrix
from ..triangle_setup import validate_cull
from .context import GLContext, check_gl_error, gl_context
from .programs import MODES, program
from .targets import render_targets

#: Most lights the GLSL programs take (lighting.glsl's MAX_LIGHTS).
MAX_LIGHTS = 8

_REFLECTION_MODEL = {"phong": 0, "blinn_phong": 1}


def expand_faces(values: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per-vertex values (V, C) to per-corner float32 values (3F, C), face after face."""
    return np.ascontiguousarray(np.asarray(values)[faces.reshape(-1)], dtype=np.float32)


def corner_vectors(kept: np.ndarray) -> np.ndarray:
    """(3F, 3) float32: (1,0,0), (0,1,0), (0,0,1) at the corners of each kept face (F,) bool;
    (0,0,0) at the corners of a dropped face (the vertex stage then moves it outside the view volume)."""
    corners = np.tile(np.eye(3, dtype=np.float32), (kept.shape[0], 1))
    corners[np.repeat(~kept, 3)] = 0.0
    return corners


def finite_faces(clip: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: faces whose three clip coordinates (V, 4) are finite (as clipping.clip_triangles keeps them)."""
    return np.all(np.isfinite(clip[faces]), axis=(1, 2))


def _set_uniform(prog, name: str, value) -> None:
    """Set a uniform if the compiler kept it (unused uniforms are optimised away)."""
    if name in prog:
        prog[name].value = value


def _set_matrix(prog, name: str, matrix: np.ndarray) -> None:
    """Write a float64 row-major matrix as the float32 column-major uniform GLSL reads."""
    if name in prog:
        prog[name].write(np.ascontiguousarray(np.asarray(matrix, dtype=np.float32).T).tobytes())


def _set_lighting(prog, camera: Camera, lights, material: Material) -> None:
    if len(lights) > MAX_LIGHTS:
        raise ParameterError("light", f"at most {MAX_LIGHTS} lights on the GL backend", len(lights))
    _set_uniform(prog, "eye", tuple(camera.eye))
    _set_uniform(prog, "light_count", len(lights))
    for k, light in enumerate(lights):
        _set_uniform(prog, f"lights[{k}].position", tuple(light.position))
        _set_uniform(prog, f"lights[{k}].color", tuple(light.color))
    _set_uniform(prog, "material.ambient", tuple(material.ambient))
    _set_uniform(prog, "material.diffuse", tuple(material.diffuse))
    _set_uniform(prog, "material.specular", tuple(material.specular))
    _set_uniform(prog, "material.shininess", material.shininess)
    _set_uniform(prog, "material.model", _REFLECTION_MODEL[material.model])


def draw(context: GLContext, prog, attributes: dict[str, np.ndarray], size, cull: str, background) -> dict[str, np.ndarray]:
    """Draw 3F corners as F unindexed triangles into the targets of ``size`` and read them back.

    attributes: name -> (3F, C) float32 per-corner values (those the program does not use are
    skipped). Returns the arrays of :meth:`softraster.gl.targets.RenderTargets.read`.
    """
    import moderngl

    validate_cull(cull)
    ctx = context.ctx
    targets = render_targets(context, size)
    count = next(iter(attributes.values())).shape[0]
    buffers, content = [], []
    vao = None
    try:
        for name, values in attributes.items():
            if name not in prog:
                continue
            values = np.ascontiguousarray(values, dtype=np.float32)
            buffer = ctx.buffer(values.tobytes())
            buffers.append(buffer)
            content.append((buffer, f"{values.shape[1]}f", name))
        vao = ctx.vertex_array(prog, content)
        targets.clear(context, background)
        ctx.enable_only(moderngl.DEPTH_TEST | (moderngl.CULL_FACE if cull != "none" else moderngl.NOTHING))
        ctx.depth_func = "<"
        ctx.front_face = "ccw"
        if cull != "none":
            ctx.cull_face = cull  # moderngl's names are GL's: "back", "front"
        vao.render(moderngl.TRIANGLES, vertices=count)
        check_gl_error(context, "drawing")
        arrays = targets.read()
        check_gl_error(context, "reading the render targets")
    finally:
        if vao is not None:
            vao.release()
        for buffer in buffers:
            buffer.release()
    return arrays


def _framebuffer(arrays: dict[str, np.ndarray], context: GLContext, info: dict) -> Framebuffer:
    """Framebuffer.depth is the DEPTH_COMPONENT32F buffer: the window depth the depth test used,
    clamped to [0, 1] as GL clamps it on the way there. The R32F copy of gl_FragCoord.z is kept in
    info["fragcoord_z"]: llvmpipe does *not* clamp gl_FragCoord.z, which is the depth plane
    extrapolated to the pixel centre and can fall below 0 by ~1e-5 at pixel centres just outside
    a steep near-clipped triangle (measured: -2.6e-5, -5.4e-5 in tests/test_gl_parity.py's random
    clip-space triangles)."""
    covered = arrays["triangle_id"] >= 0
    depth_buffer = arrays["depth_buffer"]
    fragcoord_z = arrays["depth"]
    info = {
        "backend": "gl",
        "renderer": context.renderer,
        "gl_version": context.version,
        "gl_vendor": context.vendor,
        **info,
        "fragcoord_z": fragcoord_z,
        "fragcoord_z_differs": int(np.count_nonzero((depth_buffer != fragcoord_z) & covered)),
    }
    return Framebuffer(
        color=arrays["color"], depth=depth_buffer, triangle_id=arrays["triangle_id"], bary=arrays["bary"], info=info
    )


def render_gl(
    mesh: Mesh,
    camera: Camera,
    size=(512, 512),
    shading: str = "depth",
    model=None,
    cull: str = "none",
    background=(0.0, 0.0, 0.0, 1.0),
    light=None,
    material=None,
    mode: str = "full",
) -> Framebuffer:
    """Render with OpenGL: the arguments of :func:`softraster.render`, plus ``mode`` ("full" or "shared").

    Returns a :class:`~softraster.framebuffer.Framebuffer` like the numpy renderer's: color
    (H, W, 4) float32 (RGBA32F target), depth (H, W) float32 (the DEPTH_COMPONENT32F depth
    buffer, 1.0 where nothing was drawn), triangle_id (H, W) int64 (gl_PrimitiveID, -1 where
    nothing was drawn), bary (H, W, 3) float32 (0 where nothing was drawn). info: backend "gl",
    renderer, gl_version, gl_vendor, mode, shading, dropped_nonfinite, fragcoord_z ((H, W)
    float32, the R32F copy of gl_FragCoord.z) and fragcoord_z_differs (covered pixels where it
    differs from the depth buffer: only where it lies outside [0, 1], see :func:`_framebuffer`).
    """
    from ..lighting_shaders import resolve_lighting

    _check_inputs(mesh, camera)
    if mode not in MODES:
        raise ParameterError("mode", "'full' or 'shared'", mode)
    size = validate_size(size)
    get_shader(shading)  # unknown names: the same error as the numpy backend
    background = _background(background)
    model = _validated_model(model)
    lights, material = resolve_lighting(light, material)
    context = gl_context()
    prog = program(context, shading, mode)

    vertices = vertex_output(mesh, camera, size, model)
    faces = mesh.faces
    kept = finite_faces(vertices.clip, faces)
    dropped = int((~kept).sum())
    warn_dropped_nonfinite(mesh.name, dropped)
    corner = corner_vectors(kept)
    if mode == "full":
        safe_positions = np.where(np.isfinite(mesh.positions), mesh.positions, 0.0)
        attributes = {  # named after the arguments of vertex.py::vertex_stage (vertex_full.glsl)
            "positions": expand_faces(safe_positions, faces),
            "normals": expand_faces(mesh.normals, faces),
            "corner": corner,
        }
        width, height = size
        _set_matrix(prog, "projection", camera.projection_matrix(width / height))
        _set_matrix(prog, "view", camera.view_matrix())
        _set_matrix(prog, "model", model)
        _set_matrix(prog, "normal_matrix", normal_matrix(model))
    else:
        attributes = {
            "clip": np.where(np.repeat(kept, 3)[:, None], expand_faces(vertices.clip, faces), 0.0).astype(np.float32),
            "world_position": expand_faces(np.nan_to_num(vertices.world_position), faces),
            "world_normal": expand_faces(np.nan_to_num(vertices.world_normal), faces),
            "corner": corner,
        }
    _set_lighting(prog, camera, lights, material)
    _set_uniform(prog, "near", camera.near)
    _set_uniform(prog, "far", camera.far)
    arrays = draw(context, prog, attributes, size, cull, background)
    return _framebuffer(arrays, context, {"mode": mode, "shading": shading, "dropped_nonfinite": dropped})


def rasterize_clip_gl(clip: np.ndarray, faces: np.ndarray, size, cull: str = "none", background=(0.0, 0.0, 0.0, 1.0)) -> Framebuffer:
    """GL twin of :func:`softraster.rasterize_clip`: draw given clip coordinates with the depth program.

    clip (V, 4) float32 as gl_Position, faces (F, 3) int64. Returns a Framebuffer (color = the
    Z-buffer view) with exactly the window positions the numpy rasterizer sees: for tests of the
    fill rule, snapping and clipping on hand-made coordinates.
    """
    size = validate_size(size)
    clip, faces = validate_clip_faces(clip, faces)
    context = gl_context()
    prog = program(context, "depth", "shared")
    kept = finite_faces(clip, faces)
    attributes = {
        "clip": np.where(np.repeat(kept, 3)[:, None], expand_faces(clip, faces), 0.0).astype(np.float32),
        "corner": corner_vectors(kept),
    }
    arrays = draw(context, prog, attributes, size, cull, _background(background))
    return _framebuffer(arrays, context, {"mode": "clip", "shading": "depth", "dropped_nonfinite": int((~kept).sum())})
