"""The pipeline, stage by stage. ``render`` = visibility (stages 1-6), then shading.

    vertex_stage        object -> clip space, world varyings          vertex.py
    clip_triangles      Sutherland-Hodgman against the view volume    clipping.py
    setup_triangles     divide, viewport, snap, cull                  triangle_setup.py
    rasterize           edge functions, fill rule                     rasterize.py
    depth_test          GL_LESS, float32, draw order at ties          depth_buffer.py
                        (or unorm24/16 codes; GL_GREATER for reversed Z)

Several objects (:class:`softraster.objects.Object`) are concatenated into one face list in
draw order (:func:`softraster.objects.combine`) and go through the same stages once.
    interpolate_fragments  barycentrics of the visible pixels         fragments.py / interpolate.py
    shader              colour per visible pixel                      shading.py
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from .camera import Camera
from .backends import OTHER_BACKENDS, check_gl_mode, depth_info, vertex_output_unchecked, validate_clip_faces
from .clipping import clip_triangles
from .coverage import warn_if_nothing_covered
from .conventions import DEPTH_CLEAR, validate_size, window_band_to_image
from .depth_buffer import depth_setup, stored_as_depth
from .errors import ParameterError, warn, warn_dropped_nonfinite
from .fragments import Fragments, PendingFragments, fill_image, fragment_blocks, interpolate_fragments
from .framebuffer import Framebuffer
from .memory import frame_arrays
from .objects import Combined, as_objects, combine, split_faces
from .occlusion import occlusion_key_buffer
from .settings import RenderSettings
from .shading import PRECISION_SHADINGS, ShadingContext, get_shader
from .triangle_setup import setup_triangles
from .validate import background_color, check_mesh_and_camera
from .workers import pool as workers_pool, run_in_order


def rasterize_clip(clip: np.ndarray, faces: np.ndarray, size, cull="none", viewport_fma: bool = True,
                   depth_format: str = "float32", depth_mode: str = "standard", draws=None):
    """Stages 2-6 from clip coordinates (V, 4) float32 and faces (F, 3) int64.

    cull: "none", "back", "front", or an (F,) array of them (one per face).
    viewport_fma: round the viewport transform of the mesh's vertices as llvmpipe does for a
    program without a geometry shader (fused multiply-add); False for one with (render decides
    it from the shading: :attr:`softraster.settings.RenderSettings.viewport_fma`).
    depth_format, depth_mode: the depth buffer (:class:`softraster.depth_buffer.DepthSetup`); the
    reversed modes clip and map depth with the zero-to-one clip range (the clip coordinates must
    come from the reversed projection).
    draws: the first faces of the draw calls GL draws the faces in, one per object (None: one
    draw call); llvmpipe culls some triangles a second time batch by batch of each draw
    (:data:`softraster.clipping.DRAW_BATCH`).

    Returns (fragments, stats) with stats = dict(dropped_nonfinite, triangles_rasterized,
    fragments_tested), and stats["depth_code"]: the winners' (N,) uint32 unorm codes, in the
    order of the fragments (None for float32).
    """
    size = validate_size(size)
    visible, triangles, stats = visible_pixels(clip, faces, size, cull, viewport_fma, depth_format, depth_mode, draws)
    return interpolate_fragments(visible, triangles, size), stats


def visible_pixels(clip: np.ndarray, faces: np.ndarray, size, cull="none", viewport_fma: bool = True,
                   depth_format: str = "float32", depth_mode: str = "standard", draws=None):
    """Stages 2-4 and 6 of :func:`rasterize_clip` (the same arguments), without the interpolation:
    (visible, triangles, stats) = the :class:`~softraster.depth_buffer.Visible` winners, the
    :class:`~softraster.triangle_setup.SetupTriangles` they index, and rasterize_clip's stats
    (:func:`tested_buffer`, decoded). :func:`softraster.fragments.fragment_blocks` interpolates
    them piece by piece."""
    buffer, triangles, stats = tested_buffer(clip, faces, size, cull, viewport_fma, depth_format, depth_mode, draws)
    visible = buffer.visible()
    if not buffer.setup.standard:
        stats["depth_code"] = visible.code
    return visible, triangles, stats


def tested_buffer(clip: np.ndarray, faces: np.ndarray, size, cull="none", viewport_fma: bool = True,
                  depth_format: str = "float32", depth_mode: str = "standard", draws=None):
    """Stages 2-4 and 6 of :func:`rasterize_clip` (the same arguments), the depth buffer not decoded:
    (buffer, triangles, stats) = the :class:`~softraster.depth_buffer.KeyBuffer`, the
    :class:`~softraster.triangle_setup.SetupTriangles` its keys name, and rasterize_clip's stats
    without depth_code (the pieces of :func:`softraster.fragments.fragment_blocks` carry their codes).
    The depth test runs in two passes with hierarchical-Z culling (:mod:`softraster.occlusion`, the
    same result): stats["fragments_tested"] counts the fragments that reached the depth test,
    stats["triangles_occluded"] the triangles skipped unrasterized because they would have lost."""
    setup = depth_setup(depth_format, depth_mode)
    size = validate_size(size)
    clip, faces = validate_clip_faces(clip, faces)
    if not isinstance(cull, str) and np.shape(cull) != (faces.shape[0],):
        raise ParameterError("cull", f"one cull mode or one per face ({faces.shape[0]})", np.shape(cull))
    clipped = clip_triangles(clip, faces, setup.clip_range, draws)
    triangles = setup_triangles(clipped, size, cull, viewport_fma, setup.clip_range)
    buffer = occlusion_key_buffer(triangles, size, setup)  # = depth_test(rasterize(...)), occluded ones skipped
    stats = {
        "dropped_nonfinite": clipped.dropped_nonfinite,
        "triangles_rasterized": int(triangles.face.size),
        "fragments_tested": buffer.fragments_tested,  # fragments that reached the depth test
        "triangles_occluded": buffer.triangles_occluded,  # skipped by the occlusion test (softraster.occlusion)
    }
    return buffer, triangles, stats


def framebuffer_from_fragments(fragments: Fragments, shade, background, info=None,
                               shade_name: str = "shade", depth_code=None, depth_format: str = "float32",
                               depth_mode: str = "standard") -> Framebuffer:
    """Assemble the dense Framebuffer, shading the fragments block by block (bounded memory):
    ``shade(part) -> (part.count, 4)`` colours for each :meth:`Fragments.chunks` piece; any other
    shape is a ParameterError naming ``shade_name``. For a unorm depth buffer the stored codes are
    ``depth_code`` (N,) (stats["depth_code"] of :func:`rasterize_clip`) or, when it is None, the
    fragments' own ``Fragments.depth_code`` (read as codes of ``depth_format``); neither is a
    ParameterError. fb.depth is then code / (2^b - 1) and fb.depth_code the codes; the reversed
    modes clear the depth to 0."""
    return assemble_framebuffer(fragments.size, fragments.chunks(), fragments.count, shade, background, info,
                                shade_name, depth_code, depth_format, depth_mode)


def assemble_framebuffer(size, pieces, count: int, shade, background, info=None, shade_name: str = "shade",
                         depth_code=None, depth_format: str = "float32", depth_mode: str = "standard",
                         threads: int | None = None) -> Framebuffer:
    """:func:`framebuffer_from_fragments` from ``pieces``: consecutive Fragments of ``count``
    visible pixels in all (:meth:`Fragments.chunks`, or :func:`softraster.fragments.fragment_blocks`,
    which interpolates each piece as it comes, or its :class:`~softraster.fragments.PendingFragments`,
    interpolated by whichever thread shades them); every image is filled piece by piece, so the
    memory beyond the (H, W) images is a few pieces'. threads: 1 shades and writes the pieces in this
    thread; None (default) hands them to :func:`softraster.workers.pool` (the result is the same).

    Pieces that name their rows (``PendingFragments.rows``, the pieces decoded from a
    :class:`~softraster.depth_buffer.KeyBuffer`: together they hold every row once) each fill their
    own band of rows of every image and write into it while it is in the cache; the images are not
    filled first. count may then be None (not known before the pieces are decoded), and a unorm
    buffer's codes come with the pieces (``Fragments.depth_code``) instead of ``depth_code``."""
    setup = depth_setup(depth_format, depth_mode)
    if count is None and depth_code is not None:
        raise ParameterError("depth_code", "None when count is None (the pieces carry their codes)", "an array")
    if setup.bits is not None and depth_code is not None and np.shape(depth_code) != (count,):
        raise ParameterError("depth_code", f"the ({count},) stored codes of a {setup.format} buffer",
                             np.shape(depth_code))
    pieces = iter(pieces)
    first = next(pieces, None)
    banded = isinstance(first, PendingFragments) and first.rows is not None  # each piece fills its own rows
    pieces = iter(()) if first is None else itertools.chain([first], pieces)
    fills = [(background_color(background), np.float32, (4,)), (0.0, np.float32, (3,)),
             (setup.clear_depth if setup.reversed else DEPTH_CLEAR, np.float32, ()), (-1, np.int64, ())]
    if setup.bits is not None:
        fills.append((0 if setup.reversed else setup.top_code, np.uint32, ()))
    width, height = size
    # colour, barycentrics, depth, triangle id (, codes), in recycled frame memory (softraster.memory)
    images = frame_arrays([((height, width) + channels, dtype) for _, dtype, channels in fills])
    if not banded:  # filled first, written into later
        images = [fill_image(image, fill) for image, (fill, _, _) in zip(images, fills)]

    def write(start: int, part) -> None:  # one piece: shade it and write its pixels (its own) into every image
        rows = part.rows if isinstance(part, PendingFragments) else None
        if isinstance(part, PendingFragments):
            part = part()
        colors = np.asarray(shade(part))  # cast to the image's float32 as it is written (one copy, not two)
        if colors.dtype.kind not in "biuf":  # complex, strings, objects: not colours
            raise ParameterError(shade_name, "a shader returning real numbers (float or integer RGBA)",
                                 f"an array of {colors.dtype}")
        if colors.shape != (part.count, 4):
            raise ParameterError(shade_name, f"a shader returning ({part.count}, 4) RGBA colours", colors.shape)
        targets = images
        if banded:  # the piece's band of every image, filled then written while it is in the cache
            if rows is None:
                raise ParameterError("pieces", "pieces that all name their rows, or none")
            row0, row1 = rows
            band = window_band_to_image(row0, row1, height)
            targets = [fill_image(image[band], fill) for image, (fill, _, _) in zip(images, fills)]
            part = part.in_band(row0, row1)
            written.append(rows)
        part.image(colors, None, out=targets[0])
        part.image(part.bary, None, out=targets[1])  # cast to the image's float32 as it is written, piece by piece
        part.image(part.face, None, out=targets[3])
        if setup.bits is None:
            part.image(part.depth, None, out=targets[2])
        else:  # the piece's own codes (Fragments.depth_code), else those given for all
            code = part.depth_code if depth_code is None else depth_code[start:start + part.count]
            if code is None:
                raise ParameterError("depth_code", f"the stored codes of a {setup.format} buffer")
            code = np.asarray(code, np.uint32)
            part.image(stored_as_depth(code, setup), None, out=targets[2])
            part.image(code, None, out=targets[4])

    def numbered():  # (start, piece): where each piece's codes begin
        start = 0
        for part in pieces:
            if isinstance(part, PendingFragments):
                start = part.start
            yield start, part
            start += part.count

    written = []  # the bands of rows written (banded pieces)
    workers = workers_pool() if threads is None or threads > 1 else None
    run_in_order(workers, write, numbered(), lambda item, result: None, 4)  # no thread writes once it returns
    bands = sorted(written)
    edges = [0] + [row1 for _, row1 in bands]
    if banded and ([row0 for row0, _ in bands] != edges[:-1] or edges[-1] != height):  # a gap: unwritten memory
        raise ParameterError("pieces", f"bands of rows that together hold each of the {height} rows once", bands)
    return Framebuffer(color=images[0], depth=images[2], triangle_id=images[3], bary=images[1], info=dict(info or {}),
                       depth_code=images[4] if setup.bits is not None else None)


def render(
    mesh,
    camera: Camera,
    size=RenderSettings.size,
    shading: str = RenderSettings.shading,
    model=RenderSettings.model,
    cull: str = RenderSettings.cull,
    background=RenderSettings.background,
    light=RenderSettings.lights,
    material=RenderSettings.material,
    backend: str = "numpy",
    gl_mode: str = "full",
    depth_format: str = RenderSettings.depth_format,
    depth_mode: str = RenderSettings.depth_mode,
    precision: str = RenderSettings.precision,
) -> Framebuffer:
    """Render a mesh, or several objects: visibility by the numpy pipeline (or GL with
    backend="gl"), then shading. The front door: builds the :class:`~softraster.settings.RenderSettings`
    (where the arguments are checked and the defaults live) and calls :func:`render_with`.

    mesh: a Mesh, or a list of :class:`softraster.objects.Object` (``sr.Object(mesh, model,
    material, cull)``) drawn in the order listed (then model, cull and material stay unset);
    size: (W, H) pixels; shading: a name of :func:`softraster.shading.shading_names`;
    model: 4x4 model matrix (default identity); cull: "none", "back" or "front";
    background: RGB(A) where nothing is drawn; light: a PointLight or a list of them;
    material: a Material (both for the lit shadings); gl_mode: with backend="gl", "full" (GL
    transforms the vertices) or "shared" (GL gets softraster's clip coordinates);
    depth_format: "float32" (GL_DEPTH_COMPONENT32F), "unorm24" or "unorm16" (the test compares
    the stored codes, fb.depth_code); depth_mode: "standard" (GL_LESS, cleared to 1), "reversed"
    or "reversed_infinite" (reversed Z: clip range zero to one, the reversed projection,
    GL_GREATER, cleared to 0; docs/depth.md); precision: "float32" (GLSL's float, default) or
    "float64", the type the lit shadings compute in (docs/equations.md, "Precision"; the GL
    backend computes in float32 whatever it says).
    """
    if not isinstance(backend, str) or (backend != "numpy" and backend not in OTHER_BACKENDS):  # (a list: unhashable)
        raise ParameterError("backend", "'numpy' or 'gl'", backend)
    objects = as_objects(mesh)
    if objects is None:
        check_mesh_and_camera(mesh, camera)
    settings = RenderSettings(camera, size, shading, model, cull, background, light, material, depth_format,
                              depth_mode, objects, precision)
    warn_if_precision_unused(settings.precision, backend, settings.shading)
    return render_with(None if objects is not None else mesh, settings, backend, gl_mode)


def warn_if_precision_unused(precision: str, backend: str, shading: str) -> None:
    """Warn (SoftrasterWarning) when float64 is asked of a backend that computes in float32 for a
    shading the precision changes (:data:`softraster.shading.PRECISION_SHADINGS`): the GL
    backend's shaders compute GLSL's float whatever the precision (its framebuffer's
    ``info["precision"]`` says "float32"). What ``sr.render``, ``softraster render`` and golden
    generation say; ``Scene.render`` (the viewer's and compare's GL panel) does not."""
    if backend != "numpy" and precision != "float32" and shading in PRECISION_SHADINGS:
        warn(f"precision {precision!r} is the numpy backend's: the {backend} backend computes the shading in "
             "float32 (GLSL's float)")


def render_with(mesh, settings: RenderSettings, backend: str = "numpy", gl_mode: str = "full") -> Framebuffer:
    """Render ``mesh`` (None when ``settings.objects`` holds the objects) as ``settings`` say,
    with the numpy pipeline or another backend (``gl_mode``: the GL input mode).

    A render that covers no pixel warns (SoftrasterWarning) with the reason, counted from the
    stages (:func:`softraster.coverage.warn_if_nothing_covered`): whatever the entry point
    (``sr.render``, scenes, golden, the viewer) and the backend. Huge or infinite vertices become
    inf / NaN in the transforms and the clipper drops their triangles with softraster's own
    warning (errors.warn_dropped_nonfinite): numpy's overflow RuntimeWarnings are not raised."""
    check_gl_mode(gl_mode, "gl_mode")  # whatever the backend: a typo is not ignored until backend="gl"
    with np.errstate(over="ignore", invalid="ignore"):
        framebuffer = _render_backend(mesh, settings, backend, gl_mode)
    warn_if_empty(framebuffer, mesh, settings)
    return framebuffer


def warn_if_empty(framebuffer: Framebuffer, mesh, settings: RenderSettings) -> None:
    """When ``framebuffer`` covers no pixel, warn (SoftrasterWarning) why: for one mesh, each
    face's fate counted from the stages (:func:`softraster.coverage.warn_if_nothing_covered`);
    for objects, that none is in view. What :func:`render_with` and ``softraster stages`` say."""
    if framebuffer.covers_any():
        return
    if settings.objects is not None:
        warn(f"nothing covered: none of the {len(settings.objects)} object(s) is in view")
        return
    with np.errstate(over="ignore", invalid="ignore"):
        clip = vertex_output_unchecked(mesh, settings.camera, settings.size, settings.model, settings.depth).clip
    warn_if_nothing_covered(framebuffer, mesh, settings.camera, clip, settings.size, settings.cull,
                            settings.depth.clip_range)


def _render_backend(mesh, settings: RenderSettings, backend: str, gl_mode: str) -> Framebuffer:
    if isinstance(backend, str) and backend in OTHER_BACKENDS:
        return OTHER_BACKENDS[backend](mesh, settings, mode=gl_mode)
    if backend != "numpy":
        raise ParameterError("backend", "'numpy' or 'gl'", backend)
    if settings.objects is not None:
        return _render_objects(settings)
    check_mesh_and_camera(mesh, settings.camera)
    camera, size, shading, setup = settings.camera, settings.size, settings.shading, settings.depth
    shader = get_shader(shading)
    vertices = vertex_output_unchecked(mesh, camera, size, settings.model, setup)
    buffer, triangles, stats = tested_buffer(vertices.clip, mesh.faces, size, settings.cull, settings.viewport_fma,
                                             setup.format, setup.mode)
    warn_dropped_nonfinite(mesh.name, stats["dropped_nonfinite"])
    context = ShadingContext(mesh=mesh, vertices=vertices, camera=camera, model=settings.model, lights=settings.lights,
                             material=settings.material,
                             precision=settings.precision, depth_mode=setup.mode)
    info = {"backend": "numpy", "renderer": "softraster", "shading": shading, "precision": settings.precision, **stats,
            **depth_info(setup)}
    framebuffer = assemble_framebuffer(size, fragment_blocks(buffer, triangles, size, lazy=True), None,
                                       lambda part: shader(part, context), settings.background, info,
                                       shade_name=f"shading {shading!r}", depth_format=setup.format, depth_mode=setup.mode)
    for message in context.warnings():
        warn(message)
    return framebuffer


def object_fragments(part: Fragments, combined: Combined, index: int, selected: np.ndarray) -> Fragments:
    """The fragments ``selected`` (M,) int64 of ``part`` that belong to object ``index``, with
    their face index made local to the object (what its shader and mesh expect)."""
    subset = part.subset(selected)
    return dataclasses.replace(subset, face=subset.face - combined.face_offset[index])


def object_shader(shader, combined: Combined, contexts: list) -> object:
    """``shade(part) -> (part.count, 4)`` for a frame of several objects: each fragment of ``part``
    shaded by ``shader`` with its own object's ShadingContext (``contexts[k]`` for object k), its
    face index made local to the object. A loop over the objects present, each shaded at once."""

    def shade(part: Fragments) -> np.ndarray:
        colors = np.empty((part.count, 4), np.float32)
        owner = combined.object_of(part.face)
        for index in np.unique(owner):
            selected = np.flatnonzero(owner == index)
            colors[selected] = shader(object_fragments(part, combined, int(index), selected), contexts[index])
        return colors

    return shade


def _render_objects(settings: RenderSettings):
    """render() for several objects: one pass over their concatenated faces (draw order = list
    order), each fragment shaded with its own object's mesh, vertices and material."""
    objects, camera, size, shading, setup = settings.objects, settings.camera, settings.size, settings.shading, \
        settings.depth
    shader = get_shader(shading)
    combined = combine(objects)
    parts = [vertex_output_unchecked(o.mesh, camera, size, o.model, setup) for o in objects]
    clip = np.concatenate([p.clip for p in parts])
    buffer, triangles, stats = tested_buffer(clip, combined.faces, size, combined.cull, settings.viewport_fma,
                                             setup.format, setup.mode, combined.face_offset[:-1])
    warn_dropped_nonfinite(", ".join(dict.fromkeys(o.mesh.name for o in objects)), stats["dropped_nonfinite"])
    contexts = [ShadingContext(mesh=o.mesh, vertices=parts[k], camera=camera, model=o.model, lights=settings.lights,
                               material=o.material, precision=settings.precision, depth_mode=setup.mode)
                for k, o in enumerate(objects)]
    info = {"backend": "numpy", "renderer": "softraster", "shading": shading, "precision": settings.precision, **stats,
            **depth_info(setup), "objects": len(objects)}
    framebuffer = assemble_framebuffer(size, fragment_blocks(buffer, triangles, size, lazy=True), None,
                                       object_shader(shader, combined, contexts),
                                       settings.background, info, shade_name=f"shading {shading!r}",
                                       depth_format=setup.format, depth_mode=setup.mode)
    triangle_id, object_id = split_faces(framebuffer.triangle_id, combined)
    for context in contexts:
        for message in context.warnings():
            warn(message)
    return Framebuffer(color=framebuffer.color, depth=framebuffer.depth, triangle_id=triangle_id, bary=framebuffer.bary,
                       info=framebuffer.info, object_id=object_id, depth_code=framebuffer.depth_code)
