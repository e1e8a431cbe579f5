"""``render``: the reference pipeline, the loops that tie the stages together.

    for each face, in order (draw order):                 visibility()
        clip it against the view volume               clipping.clip_triangle
    (then, for each face, whether a face of its batch of the draw was clipped: batch_in_pipeline)
        for each piece (one, or the clipped fan):
            set it up: divide, viewport, snap, cull   setup.setup_triangle
            for each pixel centre it covers:          rasterize.covered_pixels
                its depth from the depth plane        depth_buffer.depths
                the depth test against the buffer     depth_buffer.DepthBuffer.test
    for each pixel some triangle won:
        its barycentrics in the winning triangle      interpolate.barycentrics
        its colour                                    shading.shade (a registered shader:
                                                      called with this one fragment)

Same signature and result as :func:`softraster.render` (numpy backend), bit for bit; a list
of objects (softraster.Object) is drawn as one face list, object after object
(softraster.objects.combine), each face with its object's cull mode and shaded with its
object's mesh and material. A shader registered with :func:`softraster.register_shader` is
called once per drawn pixel, with a Fragments of that one pixel: bit for bit the engine's
result when the shader computes each fragment's colour from that fragment alone.
"""

from __future__ import annotations

import numpy as np

from ..clipping import batch_in_pipeline, draw_batches
from ..conventions import validate_size, window_pixels_to_image
from ..depth_buffer import depth_setup, stored_as_depth
from ..errors import ParameterError, warn_dropped_nonfinite
from ..fragments import Fragments
from ..framebuffer import Framebuffer
from ..lighting import quiet_float_errors
from ..lighting_shaders import resolve_lighting
from ..objects import Object, as_objects, combine, split_faces
from ..shading import ShadingContext, check_precision, get_shader, uses_geometry_stage
from ..triangle_setup import validate_cull
from ..validate import background_color, check_camera, check_mesh_and_camera, check_object_arguments
from .clipping import clip_triangle
from .depth_buffer import DepthBuffer, depths, fragcoord
from .interpolate import barycentrics
from .rasterize import covered_pixels
from .setup import setup_triangle
from .shading import SHADINGS, Lighting, shade
from .vertex import transform_vertices


def triangles(faces: np.ndarray, clip: np.ndarray, size, cull, viewport_fma: bool,
              clip_range: str = "negative_one_to_one", draws=None):
    """Stages 2 and 3 for every face (F, 3) of clip coordinates (V, 4) float32, in draw order:
    yields (face, ClippedTriangle, [Triangle]) with every piece's set-up Triangle (dropped ones
    included, with their reason). cull: one mode, or one per face (F,); draws: the first faces of
    the draw calls (one per object; None: one)."""
    clipped_faces = [clip_triangle(clip[corners], clip_range) for corners in faces]          # stage 2
    outside = np.array([c.status in ("clipped", "rejected", "emptied") for c in clipped_faces], bool)
    in_pipeline = batch_in_pipeline(outside, draw_batches(len(faces), draws))  # llvmpipe culls these twice
    for face, clipped in enumerate(clipped_faces):
        face_cull = cull if isinstance(cull, str) else str(cull[face])          # this face's object's
        yield face, clipped, [setup_triangle(face, piece, clipped.status == "clipped", size, face_cull, viewport_fma,
                                             clip_range, bool(in_pipeline[face]))
                              for piece in clipped.pieces]                       # stage 3


def visibility(clip: np.ndarray, faces: np.ndarray, size, cull="none", viewport_fma: bool = True,
               depth_format: str = "float32", depth_mode: str = "standard", draws=None):
    """Stages 2 to 6 from clip coordinates (V, 4) float32 and faces (F, 3) int64 (the reference
    twin of :func:`softraster.pipeline.rasterize_clip`). Returns (DepthBuffer, the Triangles
    drawn, in draw order (``buffer.triangle`` indexes this list), the count of faces dropped
    for a non-finite corner)."""
    width, height = size
    setup = depth_setup(depth_format, depth_mode)
    buffer = DepthBuffer(width * height, setup)
    kept, dropped_nonfinite = [], 0
    for face, clipped, pieces in triangles(faces, clip, size, cull, viewport_fma, setup.clip_range, draws):
        dropped_nonfinite += clipped.status == "non-finite"
        for triangle in pieces:
            if triangle.dropped:                                                 # far corner, zero area, culled (twice)
                continue
            triangle.index = len(kept)
            kept.append(triangle)
            pixels = covered_pixels(triangle, size)                              # stage 4
            if not pixels:
                continue
            for (column, row), depth in zip(pixels, depths(triangle, pixels)):   # stage 5: depth
                buffer.test(row * width + column, depth, triangle.index)         # stage 6
    return buffer, kept, dropped_nonfinite


@quiet_float_errors  # huge vertices overflow to inf and are dropped, counted, as sr.render does
def render(mesh, camera, size=(512, 512), shading: str = "depth", model=None, cull: str = "none",
           background=(0.0, 0.0, 0.0, 1.0), light=None, material=None, backend: str = "numpy",
           gl_mode: str = "full", depth_format: str = "float32", depth_mode: str = "standard",
           precision: str = "float32") -> Framebuffer:
    """The reference pipeline: :func:`softraster.render` with the numpy backend, bit for bit,
    one triangle and one pixel at a time (slow: for small frames)."""
    if backend != "numpy":
        raise ParameterError("backend", "'numpy' (the reference pipeline is the numpy one)", backend)
    objects = as_objects(mesh)
    if objects is None:
        check_mesh_and_camera(mesh, camera)
    check_camera(camera)
    setup = depth_setup(depth_format, depth_mode)
    check_precision(precision)
    if objects is not None:
        check_object_arguments(model, cull, material)                            # each Object has its own
    registered = None if shading in SHADINGS else get_shader(shading)           # a known name; custom: its function
    color = background_color(background)
    size = validate_size(size)
    validate_cull(cull)
    lights, material = resolve_lighting(light, material)
    width, height = size
    several = objects is not None
    if not several:                                                              # one mesh: one object
        objects = (Object(mesh, model, material, cull),)
    combined = combine(objects)

    parts = [transform_vertices(o.mesh, camera, size, o.model, setup.mode) for o in objects]   # stage 1
    clip = np.concatenate([p.clip for p in parts])
    buffer, kept, dropped_nonfinite = visibility(clip, combined.faces, size, combined.cull if several else cull,
                                                 not uses_geometry_stage(shading), setup.format,
                                                 setup.mode, combined.face_offset[:-1])   # stages 2 to 6
    warn_dropped_nonfinite(", ".join(dict.fromkeys(o.mesh.name for o in objects)), dropped_nonfinite)

    image = np.empty((height * width, 4), np.float32)
    image[:] = color
    depth_image = np.full(height * width, setup.clear_depth, np.float32)
    id_image = np.full(height * width, -1, np.int64)
    bary_image = np.zeros((height * width, 3), np.float32)
    code_image = None if setup.bits is None else np.full(height * width, 0 if setup.reversed else setup.top_code,
                                                         np.uint32)                 # the clear code
    scenes = [Lighting(o.mesh, parts[k], camera, lights, o.material, precision, setup.mode)
              for k, o in enumerate(objects)]
    contexts = [ShadingContext(o.mesh, parts[k], camera, o.model, lights, o.material, precision, setup.mode)
                for k, o in enumerate(objects)]
    for pixel in np.flatnonzero(buffer.triangle >= 0):                           # every pixel drawn
        triangle = kept[buffer.triangle[pixel]]
        owner = int(combined.object_of(np.int64(triangle.face)))                 # which object drew it
        face = triangle.face - int(combined.face_offset[owner])                  # its face in that object
        column, row = int(pixel % width), int(pixel // width)
        bary = barycentrics(triangle, column, row)["face"]                       # stage 5
        frag_z = fragcoord(triangle, column, row)                                # gl_FragCoord.z, unclamped
        at = int(window_pixels_to_image(np.int64(pixel), size))                  # row 0 at the top
        if registered is None:
            with np.errstate(under="ignore", over="ignore", invalid="ignore"):     # as the engine's shaders
                image[at] = shade(shading, face, bary, frag_z, scenes[owner])     # stage 7
        else:                                                                    # stage 7, one fragment
            one = Fragments(size, np.array([pixel]), np.array([face]), bary[None], buffer.depth[pixel:pixel + 1],
                            np.array([triangle.front_facing]), fragcoord_z=np.array([frag_z]))
            color = np.asarray(registered(one, contexts[owner]), dtype=np.float32)
            if color.shape != (1, 4):
                raise ParameterError("shading", "a shader returning (1, 4) RGBA colours for one fragment", color.shape)
            image[at] = color[0]
        stored = stored_as_depth(np.atleast_1d(buffer.stored[pixel]), setup)[0]   # code / (2^b - 1) for unorm
        depth_image[at], id_image[at], bary_image[at] = stored, triangle.face, bary
        if code_image is not None:
            code_image[at] = buffer.stored[pixel]
    info = {"backend": "numpy", "renderer": "softraster.reference", "shading": shading, "precision": precision}
    if not setup.standard:
        info.update(depth_format=setup.format, depth_mode=setup.mode)
    triangle_id, object_id = split_faces(id_image.reshape(height, width), combined)
    if several:
        info["objects"] = len(objects)
    return Framebuffer(color=image.reshape(height, width, 4), depth=depth_image.reshape(height, width),
                       triangle_id=triangle_id, bary=bary_image.reshape(height, width, 3), info=info,
                       object_id=object_id, depth_code=None if code_image is None else code_image.reshape(height, width))
