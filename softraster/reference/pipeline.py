"""``render``: the reference pipeline, the loops that tie the stages together.

    for each face, in order (draw order):                 visibility()
        clip it against the view volume               clipping.clip_triangle
        for each piece (one, or the clipped fan):
            set it up: divide, viewport, snap, cull   setup.setup_triangle
            for each pixel centre it covers:          rasterize.covered_pixels
                its depth from the depth plane        depth_test.depths
                the depth test against the buffer     depth_test.DepthBuffer.test
    for each pixel some triangle won:
        its barycentrics in the winning triangle      interpolate.barycentrics
        its colour                                    shading.shade

Same signature and result as :func:`softraster.render` (numpy backend), bit for bit.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..conventions import DEPTH_CLEAR, validate_size, window_pixels_to_image
from ..errors import ParameterError, warn_dropped_nonfinite
from ..framebuffer import Framebuffer
from ..lighting_shaders import resolve_lighting
from ..mesh import Mesh
from ..shading import get_shader, uses_geometry_stage
from ..triangle_setup import validate_cull
from .clipping import clip_triangle
from .depth_test import DepthBuffer, depths
from .interpolate import barycentrics
from .rasterize import covered_pixels
from .setup import setup_triangle
from .shading import SHADINGS, Lighting, shade
from .vertex import transform_vertices


def background_color(background) -> np.ndarray:
    """RGB or RGBA -> (4,) float32 (alpha 1 for RGB); ParameterError otherwise."""
    try:
        color = np.asarray(background, dtype=np.float32).reshape(-1)
    except (TypeError, ValueError):
        color = np.zeros(0)
    if color.shape == (3,):
        color = np.append(color, np.float32(1.0))
    if color.shape != (4,) or not np.all(np.isfinite(color)):
        raise ParameterError("background", "an RGB or RGBA colour of finite numbers", background)
    return color


def triangles(faces: np.ndarray, clip: np.ndarray, size, cull: str, viewport_fma: bool):
    """Stages 2 and 3 for every face (F, 3) of clip coordinates (V, 4) float32, in draw order:
    yields (face, ClippedTriangle, [Triangle]) with every piece's set-up Triangle (dropped ones
    included, with their reason)."""
    for face, corners in enumerate(faces):
        clipped = clip_triangle(clip[corners])                                   # stage 2
        yield face, clipped, [setup_triangle(face, piece, clipped.status == "clipped", size, cull, viewport_fma)
                              for piece in clipped.pieces]                       # stage 3


def visibility(clip: np.ndarray, faces: np.ndarray, size, cull: str = "none", viewport_fma: bool = True):
    """Stages 2 to 6 from clip coordinates (V, 4) float32 and faces (F, 3) int64 (the reference
    twin of :func:`softraster.pipeline.rasterize_clip`). Returns (DepthBuffer, the Triangles
    drawn, in draw order (``buffer.triangle`` indexes this list), the count of faces dropped
    for a non-finite corner)."""
    width, height = size
    buffer = DepthBuffer(width * height)
    kept, dropped_nonfinite = [], 0
    for face, clipped, pieces in triangles(faces, clip, size, cull, viewport_fma):
        dropped_nonfinite += clipped.status == "non-finite"
        for triangle in pieces:
            if triangle.dropped:                                                 # far corner, zero area, culled
                continue
            triangle.index = len(kept)
            kept.append(triangle)
            pixels = covered_pixels(triangle, size)                              # stage 4
            if not pixels:
                continue
            for (column, row), depth in zip(pixels, depths(triangle, pixels)):   # stage 5: depth
                buffer.test(row * width + column, depth, triangle.index)         # stage 6
    return buffer, kept, dropped_nonfinite


def render(mesh, camera, size=(512, 512), shading: str = "depth", model=None, cull: str = "none",
           background=(0.0, 0.0, 0.0, 1.0), light=None, material=None, backend: str = "numpy",
           gl_mode: str = "full") -> Framebuffer:
    """The reference pipeline: :func:`softraster.render` with the numpy backend, bit for bit,
    one triangle and one pixel at a time (slow: for small frames)."""
    if backend != "numpy":
        raise ParameterError("backend", "'numpy' (the reference pipeline is the numpy one)", backend)
    if not isinstance(mesh, Mesh):
        raise ParameterError("mesh", "a softraster.Mesh (see sr.load_mesh)", type(mesh).__name__)
    if not isinstance(camera, Camera):
        raise ParameterError("camera", "a softraster.Camera", type(camera).__name__)
    get_shader(shading)                                                          # a known name
    if shading not in SHADINGS:
        raise ParameterError("shading", f"one of {', '.join(SHADINGS)} (the reference pipeline's)", shading)
    color = background_color(background)
    size = validate_size(size)
    validate_cull(cull)
    lights, material = resolve_lighting(light, material)
    width, height = size

    vertices = transform_vertices(mesh, camera, size, model)                     # stage 1
    buffer, kept, dropped_nonfinite = visibility(vertices.clip, mesh.faces, size, cull,
                                                 not uses_geometry_stage(shading))   # stages 2 to 6
    warn_dropped_nonfinite(mesh.name, dropped_nonfinite)

    image = np.empty((height * width, 4), np.float32)
    image[:] = color
    depth_image = np.full(height * width, DEPTH_CLEAR, np.float32)
    id_image = np.full(height * width, -1, np.int64)
    bary_image = np.zeros((height * width, 3), np.float32)
    scene = Lighting(mesh, vertices, camera, lights, material)
    for pixel in np.flatnonzero(buffer.triangle >= 0):                           # every pixel drawn
        triangle = kept[buffer.triangle[pixel]]
        column, row = int(pixel % width), int(pixel // width)
        bary = barycentrics(triangle, column, row)["face"]                       # stage 5
        at = int(window_pixels_to_image(np.int64(pixel), size))                  # row 0 at the top
        image[at] = shade(shading, triangle.face, bary, buffer.depth[pixel], scene)   # stage 7
        depth_image[at], id_image[at], bary_image[at] = buffer.depth[pixel], triangle.face, bary
    return Framebuffer(color=image.reshape(height, width, 4), depth=depth_image.reshape(height, width),
                       triangle_id=id_image.reshape(height, width), bary=bary_image.reshape(height, width, 3),
                       info={"backend": "numpy", "renderer": "softraster.reference", "shading": shading})
