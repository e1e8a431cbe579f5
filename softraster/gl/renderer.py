"""The GL renderer: the same scene through real OpenGL, returned as a softraster Framebuffer.

Faces are drawn *unindexed* (each face's three corners expanded into the vertex arrays), so
that gl_PrimitiveID is the face index, and each corner carries the unit vector (1,0,0),
(0,1,0) or (0,0,1): GL interpolates it perspective-correct, which gives the barycentrics of
the original face also on the pieces of clipped faces. State: depth test GL_LESS against a
DEPTH_COMPONENT32F buffer cleared to 1.0 (``depth_format`` "unorm24" / "unorm16":
DEPTH_COMPONENT24 / 16; ``depth_mode`` reversed: glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE),
GL_GREATER, cleared to 0, the projection softraster.depth.perspective_reversed),
glFrontFace(GL_CCW), face culling per ``cull``, no blending, viewport (0, 0, W, H),
glDepthRange(0, 1). Several objects (a list of softraster.Object) are one draw call each, in
order, into the same targets, with their own model matrix, material and cull state; the
triangle target holds gl_PrimitiveID plus the object's first face in the combined list
(``primitive_offset``), split again by softraster.objects.split_faces.

Input modes (:data:`softraster.gl.programs.MODES`):

* ``"full"``: GL's vertex shader computes gl_Position = (projection * view) * (model * p), the
  order of :func:`softraster.vertex.vertex_stage`, from float32 copies of the float64 matrices
  of :mod:`softraster.transforms`.
* ``"shared"``: gl_Position is :func:`softraster.clip_coordinates` (the float32 clip coordinates
  the numpy clipper consumes), world position and normal those of
  :func:`softraster.backends.vertex_output`: only clipping, rasterization and shading differ.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..conventions import validate_size
from ..depth_buffer import DEPTH_MODES, STANDARD, DepthSetup, depth_setup, stored_as_depth
from ..errors import ParameterError, warn_dropped_nonfinite
from ..framebuffer import Framebuffer
from ..lighting import Material
from ..mesh import Mesh
from ..objects import as_objects, combine, split_faces
from ..backends import depth_info, validate_clip_faces, vertex_output
from ..settings import RenderSettings
from ..transforms import normal_matrix
from ..triangle_setup import validate_cull
from ..validate import background_color, check_mesh_and_camera
from .context import GL_LOWER_LEFT, GL_NEGATIVE_ONE_TO_ONE, GL_ZERO_TO_ONE, GLContext, check_gl_error, gl_context
from .programs import check_mode, program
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


def draw(context: GLContext, prog, attributes: dict[str, np.ndarray], size, cull: str, background,
         setup: DepthSetup = STANDARD) -> dict[str, np.ndarray]:
    """Draw 3F corners as F unindexed triangles into the targets of ``size`` and read them back.

    attributes: name -> (3F, C) float32 per-corner values (those the program does not use are
    skipped); setup: the depth buffer's format and test. Returns the arrays of
    :meth:`softraster.gl.targets.RenderTargets.read`.
    """
    return draw_passes(context, prog, [(attributes, cull, None)], size, background, setup)


def draw_passes(context: GLContext, prog, passes, size, background, setup: DepthSetup = STANDARD) -> dict[str, np.ndarray]:
    """Several draw calls, in order, into one cleared set of targets, then read them back.

    passes: a list of (attributes, cull, prepare), one draw call each: attributes as for
    :func:`draw`, cull its face culling, prepare None or a callable run before the draw call
    (it sets the pass's uniforms). The depth buffer is ``setup.format``, the depth function and
    clear value and glClipControl are ``setup``'s (glClipControl is set back to GL's default
    afterwards).
    """
    import moderngl

    for _, cull, _ in passes:
        validate_cull(cull)
    ctx = context.ctx
    targets = render_targets(context, size, setup.format)
    buffers, vaos = [], []
    try:
        context.raw.glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE if setup.clip_range == "zero_to_one"
                                  else GL_NEGATIVE_ONE_TO_ONE)
        targets.clear(context, background, setup.clear_depth)
        ctx.depth_func = ">" if setup.function == "greater" else "<"
        ctx.front_face = "ccw"
        for attributes, cull, prepare in passes:
            count = next(iter(attributes.values())).shape[0]
            content = []
            for name, values in attributes.items():
                if name not in prog:
                    continue
                values = np.ascontiguousarray(values, dtype=np.float32)
                buffer = ctx.buffer(values.tobytes())
                buffers.append(buffer)
                content.append((buffer, f"{values.shape[1]}f", name))
            vao = ctx.vertex_array(prog, content)
            vaos.append(vao)
            _set_uniform(prog, "primitive_offset", 0)  # programs are cached: every pass sets its own
            if prepare is not None:
                prepare()
            ctx.enable_only(moderngl.DEPTH_TEST | (moderngl.CULL_FACE if cull != "none" else moderngl.NOTHING))
            if cull != "none":
                ctx.cull_face = cull  # moderngl's names are GL's: "back", "front"
            vao.render(moderngl.TRIANGLES, vertices=count)
            check_gl_error(context, "drawing")
        arrays = targets.read()
        check_gl_error(context, "reading the render targets")
    finally:
        if setup.clip_range != "negative_one_to_one":
            context.raw.glClipControl(GL_LOWER_LEFT, GL_NEGATIVE_ONE_TO_ONE)  # GL's default, for everything else
        ctx.depth_func = "<"
        for vao in vaos:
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
    extra = {}
    if arrays.get("depth_code") is not None:  # unorm: the stored value is the code; as a float code / (2^b - 1)
        extra["depth_readback"] = depth_buffer  # GL's own float conversion (unorm16: not always correctly rounded)
        depth_buffer = stored_as_depth(arrays["depth_code"], depth_setup(arrays["depth_format"]))
    fragcoord_z = arrays["depth"]
    info = {
        "backend": "gl",
        "renderer": context.renderer,
        "gl_version": context.version,
        "gl_vendor": context.vendor,
        **info,
        "fragcoord_z": fragcoord_z,
        "fragcoord_z_differs": int(np.count_nonzero((depth_buffer != fragcoord_z) & covered)),
        **extra,
    }
    return Framebuffer(
        color=arrays["color"], depth=depth_buffer, triangle_id=arrays["triangle_id"], bary=arrays["bary"], info=info,
        depth_code=arrays.get("depth_code"),
    )


def _mesh_attributes(mesh: Mesh, vertices, mode: str, kept: np.ndarray) -> dict[str, np.ndarray]:
    """The per-corner attributes of one mesh for input ``mode`` (see the module docstring)."""
    faces = mesh.faces
    corner = corner_vectors(kept)
    if mode == "full":
        safe_positions = np.where(np.isfinite(mesh.positions), mesh.positions, 0.0)
        return {  # named after the arguments of vertex.py::vertex_stage (vertex_full.glsl)
            "positions": expand_faces(safe_positions, faces),
            "normals": expand_faces(mesh.normals, faces),
            "corner": corner,
        }
    return {
        "clip": np.where(np.repeat(kept, 3)[:, None], expand_faces(vertices.clip, faces), 0.0).astype(np.float32),
        "world_position": expand_faces(np.nan_to_num(vertices.world_position), faces),
        "world_normal": expand_faces(vertices.world_normal, faces),
        "corner": corner,
    }


def render_gl(
    mesh,
    camera: Camera,
    size=RenderSettings.size,
    shading: str = RenderSettings.shading,
    model=RenderSettings.model,
    cull: str = RenderSettings.cull,
    background=RenderSettings.background,
    light=RenderSettings.lights,
    material=RenderSettings.material,
    mode: str = "full",
    depth_format: str = RenderSettings.depth_format,
    depth_mode: str = RenderSettings.depth_mode,
) -> Framebuffer:
    """Render with OpenGL: the arguments of :func:`softraster.render`, plus ``mode`` ("full" or "shared").

    Returns a :class:`~softraster.framebuffer.Framebuffer` like the numpy renderer's: color
    (H, W, 4) float32 (RGBA32F target), depth (H, W) float32 (the depth buffer: DEPTH_COMPONENT32F,
    or DEPTH_COMPONENT24 / 16 read back as floats, with their codes in depth_code; the clear
    value where nothing was drawn), triangle_id (H, W) int64 (gl_PrimitiveID, -1 where
    nothing was drawn), object_id (H, W) int64, bary (H, W, 3) float32 (0 where nothing was drawn).
    info: backend "gl", renderer, gl_version, gl_vendor, mode, shading, precision ("float32": GLSL's
    float), dropped_nonfinite, fragcoord_z ((H, W) float32, the R32F copy of gl_FragCoord.z) and
    fragcoord_z_differs (covered pixels where it differs from the depth buffer: only where it lies
    outside [0, 1], see :func:`_framebuffer`; for unorm buffers everywhere the code rounds it).
    """
    objects = as_objects(mesh)
    if objects is None:
        check_mesh_and_camera(mesh, camera)
    settings = RenderSettings(camera, size, shading, model, cull, background, light, material, depth_format,
                              depth_mode, objects)
    return render_gl_settings(None if objects is not None else mesh, settings, mode)


def render_gl_settings(mesh, settings: RenderSettings, mode: str = "full") -> Framebuffer:
    """:func:`render_gl` from a :class:`~softraster.settings.RenderSettings` (``mesh`` None when
    ``settings.objects`` holds the objects): what ``sr.render(..., backend="gl")`` calls."""
    if settings.objects is None:
        check_mesh_and_camera(mesh, settings.camera)
    check_mode(mode)
    objects, camera, size, shading, setup = settings.objects, settings.camera, settings.size, settings.shading, \
        settings.depth
    background, lights = settings.background, settings.lights
    objects_drawn = settings.drawn_objects(mesh)
    context = gl_context()
    prog = program(context, shading, mode)
    width, height = size
    combined = combine(objects_drawn)
    passes, dropped = [], 0
    for index, item in enumerate(objects_drawn):
        vertices = vertex_output(item.mesh, camera, size, item.model, setup.mode)
        kept = finite_faces(vertices.clip, item.mesh.faces)
        dropped += int((~kept).sum())

        def prepare(item=item, offset=int(combined.face_offset[index])):
            if mode == "full":
                _set_matrix(prog, "projection", setup.projection_matrix(camera, width / height))
                _set_matrix(prog, "view", camera.view_matrix())
                _set_matrix(prog, "model", item.model)
                _set_matrix(prog, "normal_matrix", normal_matrix(item.model))
            _set_lighting(prog, camera, lights, item.material)
            _set_uniform(prog, "near", camera.near)
            _set_uniform(prog, "far", camera.far)
            _set_uniform(prog, "depth_mode", DEPTH_MODES.index(setup.mode))  # the Z'-buffer's linearization
            _set_uniform(prog, "primitive_offset", offset)

        passes.append((_mesh_attributes(item.mesh, vertices, mode, kept), item.cull, prepare))
    warn_dropped_nonfinite(", ".join(dict.fromkeys(o.mesh.name for o in objects_drawn)), dropped)
    arrays = draw_passes(context, prog, passes, size, background, setup)
    info = {"mode": mode, "shading": shading, "precision": "float32", "dropped_nonfinite": dropped,  # GLSL's float
            **depth_info(setup)}
    if objects is None:
        return _framebuffer(arrays, context, info)
    triangle_id, object_id = split_faces(arrays["triangle_id"], combined)
    arrays["triangle_id"] = triangle_id
    framebuffer = _framebuffer(arrays, context, {**info, "objects": len(objects)})
    return Framebuffer(color=framebuffer.color, depth=framebuffer.depth, triangle_id=triangle_id,
                       bary=framebuffer.bary, info=framebuffer.info, object_id=object_id,
                       depth_code=framebuffer.depth_code)


def rasterize_clip_gl(clip: np.ndarray, faces: np.ndarray, size, cull: str = "none", background=(0.0, 0.0, 0.0, 1.0),
                      depth_format: str = "float32", depth_mode: str = "standard") -> Framebuffer:
    """GL twin of :func:`softraster.rasterize_clip`: draw given clip coordinates with the depth program
    (into a depth buffer of ``depth_format``, tested as ``depth_mode`` says).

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
    setup = depth_setup(depth_format, depth_mode)
    arrays = draw(context, prog, attributes, size, cull, background_color(background), setup)
    return _framebuffer(arrays, context, {"mode": "clip", "shading": "depth", "dropped_nonfinite": int((~kept).sum()),
                                          **depth_info(setup)})
