"""The pipeline, stage by stage. ``render`` = visibility (stages 1-6), then shading.

    vertex_stage        object -> clip space, world varyings          vertex.py
    clip_triangles      Sutherland-Hodgman against the view volume    clipping.py
    setup_triangles     divide, viewport, snap, cull                  triangle_setup.py
    rasterize           edge functions, fill rule                     rasterize.py
    depth_test          GL_LESS, float32, draw order at ties          depth_test.py
    interpolate_fragments  barycentrics of the visible pixels         fragments.py / interpolate.py
    shader              colour per visible pixel                      shading.py
"""

from __future__ import annotations

import warnings

import numpy as np

from .camera import Camera
from .clipping import clip_triangles
from .conventions import DEPTH_CLEAR, validate_size
from .depth_test import depth_test
from .errors import ParameterError, SoftrasterWarning, warn_dropped_nonfinite
from .fragments import Fragments, filled_image, interpolate_fragments
from .framebuffer import Framebuffer
from .mesh import Mesh
from .rasterize import rasterize
from .shading import ShadingContext, get_shader, uses_geometry_stage
from .transforms import model_matrix
from .triangle_setup import setup_triangles
from .vertex import VertexOutput, vertex_stage


def _validated_model(model) -> np.ndarray:
    if model is None:
        return model_matrix()
    matrix = np.asarray(model, dtype=np.float64)
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise ParameterError("model", "a finite 4x4 matrix", getattr(matrix, "shape", model))
    return matrix


def _check_inputs(mesh, camera):
    if not isinstance(mesh, Mesh):
        raise ParameterError("mesh", "a softraster.Mesh (see sr.load_mesh)", type(mesh).__name__)
    if not isinstance(camera, Camera):
        raise ParameterError("camera", "a softraster.Camera", type(camera).__name__)


def _vertex_output(mesh: Mesh, camera: Camera, size: tuple[int, int], model: np.ndarray) -> VertexOutput:
    width, height = size
    return vertex_stage(
        mesh.positions, mesh.normals, model, camera.view_matrix(), camera.projection_matrix(width / height)
    )


def vertex_output(mesh: Mesh, camera: Camera, size, model=None) -> VertexOutput:
    """Stage 1 for a mesh and camera: clip coordinates (V, 4) float32 and world varyings."""
    _check_inputs(mesh, camera)
    return _vertex_output(mesh, camera, validate_size(size), _validated_model(model))


def validate_clip_faces(clip, faces) -> tuple[np.ndarray, np.ndarray]:
    """clip as (V, 4) float32 and faces as (F, 3) int64 indices into it, else ParameterError."""
    try:
        clip = np.asarray(clip, dtype=np.float32)
    except (TypeError, ValueError):
        raise ParameterError("clip", "an array of numbers of shape (V, 4)") from None
    if clip.ndim != 2 or clip.shape[1] != 4 or clip.shape[0] == 0:
        raise ParameterError("clip", "an array of shape (V, 4) with V >= 1", getattr(clip, "shape", None))
    faces_in = np.asarray(faces)
    if faces_in.ndim != 2 or faces_in.shape[1] != 3 or faces_in.shape[0] == 0:
        raise ParameterError("faces", "an array of shape (F, 3) with F >= 1", faces_in.shape)
    if not np.issubdtype(faces_in.dtype, np.integer):
        raise ParameterError("faces", "integer vertex indices", faces_in.dtype.name)
    faces = faces_in.astype(np.int64)
    if faces.min() < 0 or faces.max() >= clip.shape[0]:
        raise ParameterError("faces", f"indices in [0, {clip.shape[0] - 1}]", (int(faces.min()), int(faces.max())))
    return clip, faces


def clip_coordinates(mesh: Mesh, camera: Camera, size, model=None) -> np.ndarray:
    """(V, 4) float32: gl_Position of every vertex, exactly what the clipper consumes."""
    return vertex_output(mesh, camera, size, model).clip


def rasterize_clip(clip: np.ndarray, faces: np.ndarray, size, cull: str = "none", viewport_fma: bool = True):
    """Stages 2-6 from clip coordinates (V, 4) float32 and faces (F, 3) int64.

    viewport_fma: round the viewport transform of the mesh's vertices as llvmpipe does for a
    program without a geometry shader (fused multiply-add); False for one with (see
    :func:`softraster.shading.register_shader`).

    Returns (fragments, stats) with stats = dict(dropped_nonfinite, triangles_rasterized,
    fragments_tested).
    """
    size = validate_size(size)
    clip, faces = validate_clip_faces(clip, faces)
    clipped = clip_triangles(clip, faces)
    triangles = setup_triangles(clipped, size, cull, viewport_fma)
    visible = depth_test(rasterize(triangles, size), triangles, size[0] * size[1])
    fragments = interpolate_fragments(visible, triangles, size)
    stats = {
        "dropped_nonfinite": clipped.dropped_nonfinite,
        "triangles_rasterized": int(triangles.face.size),
        "fragments_tested": visible.fragments_tested,
    }
    return fragments, stats


def _background(background) -> np.ndarray:
    try:
        color = np.asarray(background, dtype=np.float32).reshape(-1)
    except (TypeError, ValueError):
        color = np.zeros(0)
    if color.shape == (3,):
        color = np.append(color, np.float32(1.0))
    if color.shape != (4,) or not np.all(np.isfinite(color)):
        raise ParameterError("background", "an RGB or RGBA colour of finite numbers", background)
    return color


def framebuffer_from_fragments(fragments: Fragments, shade, background, info=None,
                               shade_name: str = "shade") -> Framebuffer:
    """Assemble the dense Framebuffer, shading the fragments block by block (bounded memory):
    ``shade(part) -> (part.count, 4)`` colours for each :meth:`Fragments.chunks` piece; any other
    shape is a ParameterError naming ``shade_name``."""
    image = filled_image(fragments.size, _background(background), np.float32, (4,))
    bary = filled_image(fragments.size, 0.0, np.float32, (3,))
    for part in fragments.chunks():
        colors = np.asarray(shade(part), dtype=np.float32)
        if colors.shape != (part.count, 4):
            raise ParameterError(shade_name, f"a shader returning ({part.count}, 4) RGBA colours", colors.shape)
        part.image(colors, None, out=image)
        part.image(part.bary.astype(np.float32), None, out=bary)  # float32 block by block too
    return Framebuffer(
        color=image,
        depth=fragments.image(fragments.depth, DEPTH_CLEAR, np.float32),
        triangle_id=fragments.image(fragments.face, -1, np.int64),
        bary=bary,
        info=dict(info or {}),
    )


def render(
    mesh: Mesh,
    camera: Camera,
    size=(512, 512),
    shading: str = "depth",
    model=None,
    cull: str = "none",
    background=(0.0, 0.0, 0.0, 1.0),
    light=None,
    material=None,
    backend: str = "numpy",
    gl_mode: str = "full",
) -> Framebuffer:
    """Render a mesh: visibility by the numpy pipeline (or GL with backend="gl"), then shading.

    size: (W, H) pixels; shading: a name of :func:`softraster.shading.shading_names`;
    model: 4x4 model matrix (default identity); cull: "none", "back" or "front";
    background: RGB(A) where nothing is drawn; light: a PointLight or a list of them;
    material: a Material (both for the lit shadings); gl_mode: with backend="gl", "full" (GL
    transforms the vertices) or "shared" (GL gets softraster's clip coordinates).
    """
    if backend == "gl":
        from .gl import render_gl

        return render_gl(mesh, camera, size, shading, model, cull, background, light, material, mode=gl_mode)
    if backend != "numpy":
        raise ParameterError("backend", "'numpy' or 'gl'", backend)
    _check_inputs(mesh, camera)
    shader = get_shader(shading)
    background_color = _background(background)
    model = _validated_model(model)
    size = validate_size(size)
    vertices = _vertex_output(mesh, camera, size, model)
    fragments, stats = rasterize_clip(vertices.clip, mesh.faces, size, cull, not uses_geometry_stage(shading))
    warn_dropped_nonfinite(mesh.name, stats["dropped_nonfinite"])
    from .lighting_shaders import resolve_lighting

    lights, material = resolve_lighting(light, material)
    context = ShadingContext(mesh=mesh, vertices=vertices, camera=camera, model=model, lights=lights, material=material)
    info = {"backend": "numpy", "renderer": "softraster", "shading": shading, **stats}
    framebuffer = framebuffer_from_fragments(fragments, lambda part: shader(part, context), background_color, info,
                                             shade_name="shading")
    for message in context.warnings():
        warnings.warn(message, SoftrasterWarning, stacklevel=2)
    return framebuffer
