"""Pictures of every stage of one frame (``softraster stages``), computed by the engine's own stage
functions, in the chain of :mod:`softraster.pipeline`::

    vertex_output -> clip_triangles -> setup_triangles -> rasterize -> depth_test
                  -> interpolate_fragments -> shader (framebuffer_from_fragments)

:func:`run_stages` runs that chain once and keeps every intermediate result (a :class:`StageFrame`,
whose framebuffer is bit-identical to ``sr.render``'s); :func:`stage_pictures` draws them:

1. ``clip``: the mesh in clip space (side view y against w, where the view volume is the wedge
   |y| <= w between the near plane z = -w and the far plane z = w) and the clipper's output in NDC (x, y in [-1, 1]), with the faces the clipper cut
   (orange) and the faces it removed (red) marked; below, when a face was cut, that face clipped
   plane by plane (:func:`draw_clip_passes`) and its triangles as they leave the clipper;
2. ``snap``: a zoomed crop around one pixel of the snapped corners on the 1/256 fixed-point
   grid (dots) beside their unsnapped window positions (crosses), with an inset of the 1/256 grid
   around the corner there that snapping moved most;
3. ``coverage``: the covered pixels, with the pixels whose centre lies exactly on an edge of some
   triangle marked: green where the fill rule drew it, red where it left it out;
4. ``depth_raw``: the window depth as gray (the report's Z-buffer), 1.0 (white) where empty;
5. ``depth_linear``: the report's Z' = linearize(depth) / far (:func:`softraster.depth.linearize`);
6. ``triangle_id``: each face in a random colour (a fixed hash of its index: deterministic);
7. ``shaded``: the shaded result, as ``softraster render`` writes it.

The pixel pictures (3 to 7) hold the frame's pixels exactly (each pixel an s x s block, s the
integer :attr:`Stage.scale`); :attr:`Stage.box` says where in the captioned picture.
:func:`write_stages` writes them and the contact sheet (matplotlib, the ``plots`` extra).
"""

from __future__ import annotations

import math
import os
import dataclasses
from dataclasses import dataclass

import numpy as np

from .backends import depth_info, objects_vertex_output, validate_clip_faces, vertex_output
from .clipping import ClippedTriangles, clip_triangles, outcodes, plane_distance, plane_distances, planes_to_clip
from .conventions import SUBPIXEL_BITS, validate_pixel, window_pixels_to_image
from .depth import eye_distance
from .depth_buffer import DepthSetup, Visible, depth_test
from .errors import ParameterError, SoftrasterError, warn, warn_dropped_nonfinite
from .figures import SHEET_BACKGROUND, TEXT_COLOR, contact_sheet, panel_image, text_font
from .fragments import Fragments, interpolate_fragments
from .framebuffer import Framebuffer
from .image_io import OutputSet, joined, png_bytes
from .objects import Combined, combine, split_faces
from .pipeline import framebuffer_from_fragments, object_shader, warn_if_empty
from .rasterize import covers, edge_function, inclusive_edges, pixel_bounds, rasterize
from .reference.clipping import clip_triangle
from .scene import Scene, checked_scene
from .shading import PRECISION_SHADINGS, ShadingContext, get_shader
from .triangle_setup import SetupTriangles, setup_triangles, take_triangles
from .vertex import VertexOutput

#: The pictures, in pipeline order: (name, title).
STAGES = (
    ("clip", "1. clip space and NDC"),
    ("snap", "2. snapping to 1/256 pixel"),
    ("coverage", "3. coverage and the fill rule"),
    ("depth_raw", "4. depth buffer (raw)"),
    ("depth_linear", "5. depth linearized, Z'"),
    ("triangle_id", "6. triangle ids"),
    ("shaded", "7. shaded result"),
)

#: Colours of the coverage picture (RGB uint8).
EMPTY_COLOR = (24, 24, 32)
COVERED_COLOR = (190, 190, 190)
FILL_RULE_DRAWN_COLOR = (0, 190, 0)
FILL_RULE_LEFT_OUT_COLOR = (230, 30, 30)

#: The pixel pictures are scaled up by a whole factor until their longer side reaches this.
MIN_PICTURE_SIDE = 320

#: Longest side of a picture on the contact sheet (bigger ones are scaled down to it: sheet_picture).
SHEET_PICTURE_SIDE = 1024

#: Half the side of the snap crop, in pixels.
CROP_RADIUS = 3

#: Most box samples evaluated at once when finding the centres on edges.
EDGE_BLOCK = 1 << 20

#: Most faces drawn one by one in the clip picture (above it, an even sample of them, said in the caption).
MAX_DRAWN_FACES = 60000


# --- running the chain ---------------------------------------------------------------------------


@dataclass(frozen=True)
class EdgeCentres:
    """Pixel centres that lie exactly on an edge of a triangle (E_k = 0 for some k, the other two
    >= 0): where the fill rule decides.

    pixel (N,) int64: window index j * W + i (j from the bottom); triangle (N,) int64: index into
    the SetupTriangles; edge (N, 3) bool: which edge functions are 0; drawn (N,) bool: whether the
    fill rule lets that triangle cover the centre.
    """

    pixel: np.ndarray
    triangle: np.ndarray
    edge: np.ndarray
    drawn: np.ndarray


@dataclass(frozen=True)
class StageFrame:
    """Every intermediate result of one frame, from the engine's stage functions.

    vertices: stage 1 (clip (V, 4) float32); clipped: stage 2; triangles: stage 3; chunks: the
    rasterizer's FragmentChunks (stage 4); visible: stage 6; fragments: stage 5 on the visible;
    framebuffer: the shaded result; edge_centres: :func:`edge_centres` of ``triangles``;
    faces (F, 3) int64: the faces drawn, indices into ``vertices`` (for several objects their
    concatenation in draw order); combined: the objects' :class:`~softraster.objects.Combined`
    (None for one mesh); depth: the depth buffer's :class:`~softraster.depth_buffer.DepthSetup`.
    """

    scene: Scene
    vertices: VertexOutput
    clipped: ClippedTriangles
    triangles: SetupTriangles
    chunks: tuple
    visible: Visible
    fragments: Fragments
    framebuffer: Framebuffer
    edge_centres: EdgeCentres
    faces: np.ndarray
    combined: Combined | None
    depth: DepthSetup

    @property
    def size(self) -> tuple[int, int]:
        return self.scene.size

    @property
    def face_ids(self) -> np.ndarray:
        """(H, W) int64: the face seen at each pixel as an index into :attr:`faces` (what
        ``triangles.face`` holds), -1 where empty; fb.triangle_id for one mesh, for several
        objects fb.triangle_id plus the object's first face."""
        ids = self.framebuffer.triangle_id
        if self.combined is None:
            return ids
        seen = ids >= 0
        out = np.full(ids.shape, -1, np.int64)
        out[seen] = ids[seen] + self.combined.face_offset[self.framebuffer.object_id[seen]]
        return out


def edge_centres(triangles: SetupTriangles, size: tuple[int, int]) -> EdgeCentres:
    """The pixel centres on an edge of each triangle, by the rasterizer's own edge functions.

    Every centre of each triangle's pixel box (:func:`softraster.rasterize.pixel_bounds`) is
    evaluated with the rasterizer's rules :func:`softraster.rasterize.edge_function`,
    :func:`~softraster.rasterize.inclusive_edges` and :func:`~softraster.rasterize.covers`, in
    blocks of at most :data:`EDGE_BLOCK` samples.
    """
    width, _ = size
    empty = EdgeCentres(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3), bool), np.zeros(0, bool))
    count = triangles.fixed.shape[0]
    if count == 0:
        return empty
    bounds = pixel_bounds(triangles.fixed, size)
    across = np.maximum(bounds[2] - bounds[0] + 1, 0)
    rows = np.maximum(bounds[3] - bounds[1] + 1, 0) * (across > 0)
    # bands of whole rows of each box, none over EDGE_BLOCK samples (a huge triangle gets several)
    band_rows = np.maximum(EDGE_BLOCK // np.maximum(across, 1), 1)
    bands = -(-rows // band_rows)
    owner = np.repeat(np.arange(count), bands)
    band = np.arange(owner.size) - np.repeat(np.cumsum(bands) - bands, bands)
    first_row = bounds[1, owner] + band * band_rows[owner]
    band_height = np.minimum(band_rows[owner], bounds[3, owner] + 1 - first_row)
    samples = across[owner] * band_height
    ends = np.cumsum(samples)
    parts = []
    start = 0
    while start < owner.size:
        stop = int(np.searchsorted(ends, ends[start] - samples[start] + EDGE_BLOCK, "right"))
        stop = min(max(stop, start + 1), owner.size)
        counts = samples[start:stop]
        item = np.repeat(np.arange(start, stop), counts)
        local = np.arange(item.size) - np.repeat(np.cumsum(counts) - counts, counts)
        triangle = owner[item]
        width_of = across[triangle]
        column = bounds[0, triangle] + local % width_of
        row = first_row[item] + local // width_of
        fixed = take_triangles(triangles.fixed, triangle)
        orientation = triangles.orientation[triangle]
        px, py = column << SUBPIXEL_BITS, row << SUBPIXEL_BITS  # the centre in fixed point
        raw, passes = [], []
        for k in range(3):  # edge k runs from a = v[k + 1] to b = v[k + 2] (softraster.rasterize)
            ax, ay = fixed[:, (k + 1) % 3, 0], fixed[:, (k + 1) % 3, 1]
            dx = (fixed[:, (k + 2) % 3, 0] - ax) * orientation
            dy = (fixed[:, (k + 2) % 3, 1] - ay) * orientation
            value = edge_function(ax, ay, dx, dy, px, py)
            raw.append(value)
            passes.append(covers(value, inclusive_edges(dx, dy)))
        raw = np.stack(raw, axis=1)  # (n, 3) E_k at the centre
        on = (raw == 0).any(axis=1) & (raw >= 0).all(axis=1)
        drawn = np.stack(passes, axis=1)[on].all(axis=1)  # the fill rule's decision
        parts.append((row[on] * width + column[on], triangle[on], raw[on] == 0, drawn))
        start = stop
    if not parts:
        return empty
    return EdgeCentres(*(np.concatenate([p[i] for p in parts]) for i in range(4)))


def run_stages(scene: Scene) -> StageFrame:
    """Run the engine's stage functions on ``scene`` (numpy backend), keeping each result: the
    chain of :func:`softraster.pipeline.render_with` with the scene's render settings (depth
    format and mode included; several objects concatenated in draw order as
    :func:`softraster.objects.combine` does, each fragment shaded with its own object).

    The framebuffer equals ``scene.render()`` bit for bit (tests/test_stages.py checks it)."""
    checked_scene(scene)
    settings = scene.render_settings()
    size, setup, objects = settings.size, settings.depth, settings.objects
    shader = get_shader(settings.shading)
    if objects is None:
        mesh = scene.mesh
        vertices = vertex_output(mesh, settings.camera, size, settings.model, setup.mode)
        combined, faces, cull, names = None, mesh.faces, settings.cull, mesh.name
    else:
        vertices = objects_vertex_output(objects, settings.camera, size, setup.mode)
        combined = combine(objects)
        faces, cull = combined.faces, combined.cull
        names = ", ".join(dict.fromkeys(o.mesh.name for o in objects))
    clip, faces = validate_clip_faces(vertices.clip, faces)
    if not isinstance(cull, str) and np.shape(cull) != (faces.shape[0],):
        raise ParameterError("cull", f"one cull mode or one per face ({faces.shape[0]})", np.shape(cull))
    clipped = clip_triangles(clip, faces, setup.clip_range, None if combined is None else combined.face_offset[:-1])
    triangles = setup_triangles(clipped, size, cull, settings.viewport_fma, setup.clip_range)
    chunks = tuple(rasterize(triangles, size))
    visible = depth_test(chunks, triangles, size[0] * size[1], setup, size[0])
    fragments = interpolate_fragments(visible, triangles, size)
    info = {"backend": "numpy", "renderer": "softraster (stages)", "shading": settings.shading,
            "precision": settings.precision, "dropped_nonfinite": clipped.dropped_nonfinite,
            "triangles_rasterized": int(triangles.face.size),
            "fragments_tested": visible.fragments_tested, **depth_info(setup)}
    depth_code = None if setup.standard else visible.code
    if objects is None:
        contexts = [ShadingContext(mesh=mesh, vertices=vertices, camera=settings.camera, model=settings.model,
                                   lights=settings.lights, material=settings.material,
                                   precision=settings.precision, depth_mode=setup.mode)]

        def shade(part: Fragments) -> np.ndarray:
            return shader(part, contexts[0])
    else:
        contexts = []
        for k, o in enumerate(objects):
            first, last = combined.vertex_offset[k], combined.vertex_offset[k + 1]
            own = VertexOutput(clip=vertices.clip[first:last], world_position=vertices.world_position[first:last],
                               world_normal=vertices.world_normal[first:last])
            contexts.append(ShadingContext(mesh=o.mesh, vertices=own, camera=settings.camera, model=o.model,
                                           lights=settings.lights, material=o.material,
                                           precision=settings.precision, depth_mode=setup.mode))
        info["objects"] = len(objects)
        shade = object_shader(shader, combined, contexts)
    framebuffer = framebuffer_from_fragments(fragments, shade, settings.background, info, shade_name="shading",
                                             depth_code=depth_code, depth_format=setup.format, depth_mode=setup.mode)
    if combined is not None:
        triangle_id, object_id = split_faces(framebuffer.triangle_id, combined)
        framebuffer = Framebuffer(color=framebuffer.color, depth=framebuffer.depth, triangle_id=triangle_id,
                                  bary=framebuffer.bary, info=framebuffer.info, object_id=object_id,
                                  depth_code=framebuffer.depth_code)
    warn_dropped_nonfinite(names, clipped.dropped_nonfinite)  # what sr.render warns about, the same way
    for context in contexts:
        for message in context.warnings():
            warn(message)
    warn_if_empty(framebuffer, scene.mesh if objects is None else None, settings)
    return StageFrame(scene=scene, vertices=vertices, clipped=clipped, triangles=triangles, chunks=chunks,
                      visible=visible, fragments=fragments, framebuffer=framebuffer,
                      edge_centres=edge_centres(triangles, size), faces=faces, combined=combined, depth=setup)


# --- the pixel pictures --------------------------------------------------------------------------


def _image_from_window(frame: StageFrame, pixel: np.ndarray, values: np.ndarray, fill) -> np.ndarray:
    """Scatter per-pixel RGB values at window pixels into an (H, W, 3) uint8 image (row 0 = top)."""
    width, height = frame.size
    image = np.empty((height * width, 3), np.uint8)
    image[:] = fill
    image[window_pixels_to_image(pixel, frame.size)] = values
    return image.reshape(height, width, 3)


def coverage_image(frame: StageFrame) -> np.ndarray:
    """(H, W, 3) uint8: covered pixels (those the depth test kept) in :data:`COVERED_COLOR`, the
    others in :data:`EMPTY_COLOR`; then every pixel whose centre lies exactly on an edge of some
    triangle in :data:`FILL_RULE_DRAWN_COLOR` where covered, :data:`FILL_RULE_LEFT_OUT_COLOR` where not."""
    pixels = frame.size[0] * frame.size[1]
    covered = np.zeros(pixels, bool)
    covered[frame.visible.pixel] = True
    on_edge = np.zeros(pixels, bool)
    on_edge[frame.edge_centres.pixel] = True
    colors = np.empty((pixels, 3), np.uint8)
    colors[:] = EMPTY_COLOR
    colors[covered] = COVERED_COLOR
    colors[on_edge & covered] = FILL_RULE_DRAWN_COLOR
    colors[on_edge & ~covered] = FILL_RULE_LEFT_OUT_COLOR
    return _image_from_window(frame, np.arange(pixels), colors, EMPTY_COLOR)


def fill_rule_pixels(frame: StageFrame) -> np.ndarray:
    """(H, W) bool, image rows: the pixels the coverage picture marks (a centre on an edge)."""
    width, height = frame.size
    marks = np.zeros(width * height, bool)
    marks[window_pixels_to_image(frame.edge_centres.pixel, frame.size)] = True
    return marks.reshape(height, width)


def gray_image(values: np.ndarray) -> np.ndarray:
    """(H, W) float in [0, 1] -> (H, W, 3) uint8 gray, as the report's depth images (unorm8)."""
    return panel_image(np.repeat(np.asarray(values, np.float32)[..., None], 3, axis=2))


def linear_depth(frame: StageFrame) -> np.ndarray:
    """(H, W) float32: the report's Z' = d / far, d the eye distance of the stored depth
    (:func:`softraster.depth.eye_distance`: linearize for the standard mode, linearize_reversed
    for the reversed ones); 1.0 where empty."""
    camera = frame.scene.camera
    with np.errstate(divide="ignore", invalid="ignore"):
        distance = eye_distance(frame.framebuffer.depth, camera.near, camera.far, frame.depth.mode)
    z_prime = (distance / np.float32(camera.far)).astype(np.float32)
    return np.where(frame.framebuffer.coverage, z_prime, np.float32(1.0)).astype(np.float32)


def id_colors(ids: np.ndarray) -> np.ndarray:
    """Face indices (...) int64 -> (..., 3) uint8 random-looking colours, a fixed hash of the index
    (splitmix64), so the same face has the same colour in every run; -1 (empty) is black."""
    x = (np.asarray(ids, np.int64).astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15))
    with np.errstate(over="ignore"):
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x = x ^ (x >> np.uint64(31))
    rgb = np.stack([(x >> np.uint64(s)) & np.uint64(0xFF) for s in (0, 8, 16)], axis=-1).astype(np.uint8)
    rgb = (64 + (rgb.astype(np.uint16) * 191) // 255).astype(np.uint8)  # never near black
    rgb[np.asarray(ids) < 0] = 0
    return rgb


# --- the plotted pictures ------------------------------------------------------------------------


def require_matplotlib() -> None:
    """SoftrasterError naming the ``plots`` extra when matplotlib is not installed (checked
    before any work, so that a bare install gets one line, not a traceback)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
    except ImportError:
        raise SoftrasterError("softraster stages needs matplotlib, which is not installed: "
                              "pip install 'softraster[plots]'") from None


def _matplotlib_figure(width_in: float, height_in: float):
    require_matplotlib()
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), dpi=100)


def _figure_array(figure) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def face_status(frame: StageFrame) -> np.ndarray:
    """(F,) int8 per mesh face: 0 passed the clipper whole, 1 cut into pieces, 2 removed (wholly
    outside a plane, clipped to nothing, or non-finite), from the clipper's output alone."""
    clipped = frame.clipped
    status = np.full(frame.faces.shape[0], 2, np.int8)
    if clipped.piece is None:
        status[clipped.face] = 0
    else:
        status[clipped.face[~clipped.piece]] = 0
        status[clipped.face[clipped.piece]] = 1
    return status


def _sample(count: int) -> np.ndarray:
    return np.arange(count) if count <= MAX_DRAWN_FACES else np.linspace(0, count - 1, MAX_DRAWN_FACES).astype(np.int64)


#: The clip coordinate each plane of :data:`softraster.clipping.CLIP_PLANES` tests against w.
PLANE_AXES = ("x", "x", "y", "y", "z", "z")


def passes_face(frame: StageFrame) -> int | None:
    """The face whose clipping the clip picture shows pass by pass: of the faces the clipper cut,
    the one cut by the most planes; of those, the ones whose triangles out of the clipper cover at
    least :data:`PASSES_FACE_AREA` of the largest such area in NDC (not a sliver seen edge-on);
    then the one a plane cuts most evenly (the share of its corners' distance on the inside of its
    planes nearest a half, so that both sides show), then the lowest index; None when no face was cut."""
    cut = np.flatnonzero(face_status(frame) == 1)
    if cut.size == 0:
        return None
    area = clipped_ndc_areas(frame, cut)
    corners = frame.vertices.clip[frame.faces[cut]]  # (n, 3, 4)
    mask = planes_to_clip(outcodes(corners, frame.depth.clip_range))  # (n,) bits
    planes = sum((mask >> plane) & 1 for plane in range(len(PLANE_AXES)))  # the passes of each face
    distance = plane_distances(corners, frame.depth.clip_range).astype(np.float64)  # (n, 3, 6)
    used = ((mask[:, None] >> np.arange(len(PLANE_AXES))) & 1).astype(bool)[:, None, :]  # (n, 1, 6)
    with np.errstate(invalid="ignore", divide="ignore"):
        inside = np.where(used, np.maximum(distance, 0), 0).sum(axis=(1, 2)) / np.where(used, np.abs(distance), 0).sum(axis=(1, 2))
    unevenness = np.nan_to_num(np.abs(inside - 0.5), nan=1.0)
    most = planes == planes.max()
    sliver = area < PASSES_FACE_AREA * area[most].max()  # next to the largest of those cut by as many planes
    return int(cut[np.lexsort((cut, unevenness, sliver, -planes))[0]])


#: A cut face whose clipped triangles cover less than this share of the largest such area (NDC) is
#: shown pass by pass only when no other face is cut by as many planes (:func:`passes_face`).
PASSES_FACE_AREA = 0.25


def clipped_ndc_areas(frame: StageFrame, faces: np.ndarray) -> np.ndarray:
    """(n,) float64: the area in NDC (x / w, y / w) of the triangles that leave the clipper for each
    of the mesh faces ``faces`` (n,) int64 (0 for a face the clipper left nothing of)."""
    clipped = frame.clipped
    position = clipped.vertices[clipped.corners].astype(np.float64)  # (T, 3, 4)
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = position[..., :2] / position[..., 3:4]
    edge1, edge2 = ndc[:, 1] - ndc[:, 0], ndc[:, 2] - ndc[:, 0]
    triangle_area = np.nan_to_num(np.abs(edge1[:, 0] * edge2[:, 1] - edge1[:, 1] * edge2[:, 0]) / 2, nan=0.0,
                                  posinf=0.0)
    total = np.bincount(clipped.face, weights=triangle_area, minlength=frame.faces.shape[0])
    return total[faces]


def draw_clip_passes(axes_row, corners: np.ndarray, clip_range: str, clipped=None) -> list:
    """One Sutherland-Hodgman pass per axes of ``axes_row``: the polygon before the pass (dashed)
    and after it (filled), drawn against the pass's own test: across, the signed distance to its
    plane (``dist = plane . v``, inside where >= 0, shaded; the plane is the line dist = 0),
    up, another clip coordinate (y for the x planes, x for the others), so that each corner's side
    of the plane is exactly where the picture puts it. corners (3, 4) float32 clip coordinates of
    one face; the passes are those of :func:`softraster.reference.clipping.clip_triangle` (its
    result ``clipped``, made here when not given). Returns its cuts."""
    clipped = clip_triangle(corners, clip_range) if clipped is None else clipped
    before = [np.asarray(corner, np.float64) for corner in np.asarray(corners)]
    for axes, cut in zip(axes_row, clipped.cuts):
        other = 1 if PLANE_AXES[cut.plane] == "x" else 0
        after = [corner.position.astype(np.float64) for corner in cut.polygon]
        flat = lambda polygon: np.array([[float(plane_distance(np.float32(v), cut.plane, clip_range)), v[other]]  # noqa: E731
                                         for v in polygon]).reshape(-1, 2)  # the clipper's own distance
        points = np.vstack([flat(before), flat(after)])
        centre = (points.min(axis=0) + points.max(axis=0)) / 2
        half = 0.6 * np.maximum(points.max(axis=0) - points.min(axis=0), 1e-9) + 1e-12
        (x_low, y_low), (x_high, y_high) = centre - half, centre + half
        axes.axvspan(0.0, max(x_high, 0.0), color="#4a90d9", alpha=0.14, lw=0)  # inside: dist >= 0
        axes.axvline(0.0, color="#1f5fa0", lw=1.2)
        ring = lambda polygon: np.vstack([flat(polygon), flat(polygon)[:1]])  # noqa: E731
        axes.plot(*ring(before).T, color="0.45", lw=1.0, ls="--")
        if after:
            axes.fill(*flat(after).T, facecolor="#ffb347", edgecolor="#d2691e", lw=1.2, alpha=0.8)
        made = flat([np.asarray(new["position"], np.float64) for new in cut.new_vertices])  # this pass's own
        axes.plot(made[:, 0], made[:, 1], "o", color="#c00000", ms=4)
        axes.set(xlim=(x_low, x_high), ylim=(y_low, y_high), xlabel=f"distance to the plane ({cut.name.split()[0]})",
                 ylabel=f"{'xyz'[other]}_clip")
        axes.set_title(f"{cut.name}: {cut.corners_before} -> {cut.corners_after} corners", fontsize=8)
        axes.tick_params(labelsize=6)
        axes.xaxis.label.set_fontsize(7)
        axes.yaxis.label.set_fontsize(7)
        before = after
    return clipped.cuts


def clip_picture(frame: StageFrame) -> tuple[np.ndarray, str]:
    """The mesh against the view volume: a side view (w, y) of clip space and the clipper's output
    in NDC (x, y); below, when a face was cut, that face's clipping pass by pass
    (:func:`passes_face`, :func:`draw_clip_passes`). Returns (RGB, caption)."""
    from matplotlib.collections import PolyCollection

    shown_face = passes_face(frame)
    corners = None if shown_face is None else frame.vertices.clip[frame.faces[shown_face]]
    clipped_face = None if corners is None else clip_triangle(corners, frame.depth.clip_range)
    passes = 0 if clipped_face is None else len(clipped_face.cuts)
    figure = _matplotlib_figure(10.0, 5.0 if not passes else 8.6)
    if passes:
        columns = max(passes + 1, 2)  # the passes, then the pieces that leave the clipper
        grid = figure.add_gridspec(2, 2 * columns, height_ratios=(1.6, 1.0), hspace=0.45)
        left, right = figure.add_subplot(grid[0, :columns]), figure.add_subplot(grid[0, columns:])
        pass_axes = [figure.add_subplot(grid[1, 2 * k:2 * k + 2]) for k in range(passes + 1)]
    else:
        left, right = figure.subplots(1, 2)
    status = face_status(frame)
    faces = frame.faces
    clip = frame.vertices.clip.astype(np.float64)
    palette = {0: ("none", "0.45"), 1: ("#ffb347", "#d2691e"), 2: ("#ff8080", "#c00000")}
    shown = _sample(faces.shape[0])
    finite = np.isfinite(clip).all(axis=1)
    for code in (0, 1, 2):
        chosen = shown[(status[shown] == code) & finite[faces[shown]].all(axis=1)]
        if chosen.size:
            face_color, edge_color = palette[code]
            left.add_collection(PolyCollection(clip[faces[chosen]][..., [3, 1]], facecolors=face_color,
                                               edgecolors=edge_color, linewidths=0.3))
    # where the near and far planes cut the w axis, from the projection's z and w rows: z = -w and
    # z = w for GL's clip range; z = w and z = 0 for reversed Z's zero-to-one range (no far plane
    # for reversed_infinite, whose z = 0 is at infinity)
    width, height = frame.size
    reversed_z = frame.depth.clip_range == "zero_to_one"
    P = frame.depth.projection_matrix(frame.scene.camera, width / height)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if reversed_z:
            w_near = float(P[3, 2] * -P[2, 3] / (P[2, 2] - P[3, 2]))
            w_far = float(P[3, 2] * -P[2, 3] / P[2, 2]) if P[2, 2] != 0 else math.inf
        else:
            w_near = float(P[3, 2] * -P[2, 3] / (P[2, 2] + P[3, 2]))
            w_far = float(P[3, 2] * -P[2, 3] / (P[2, 2] - P[3, 2]))
    camera = frame.scene.camera  # where the matrix's rows cancel (far / near near 1e36): the planes as given
    infinite = frame.depth.infinite
    w_near = w_near if math.isfinite(w_near) and w_near > 0 else float(camera.near)
    w_far = math.inf if infinite else (w_far if math.isfinite(w_far) and w_far > w_near else float(camera.far))
    w_values, y_values = clip[finite, 3], clip[finite, 1]
    w_high = min(max(float(np.max(w_values, initial=w_near)), w_near) * 1.15, w_far * 1.05)  # (inf: no far plane)
    w_low = min(float(np.min(w_values, initial=0.0)), 0.0) - 0.05 * w_high
    volume_end = min(w_far, w_high)
    left.fill([w_near, volume_end, volume_end, w_near], [-w_near, -volume_end, volume_end, w_near],
              color="#4a90d9", alpha=0.14, zorder=0)
    left.plot([0, w_high], [0, w_high], color="#4a90d9", lw=1)
    left.plot([0, w_high], [0, -w_high], color="#4a90d9", lw=1)
    left.axvline(w_near, color="#1f5fa0", lw=1.2)
    if w_far <= w_high:
        left.axvline(w_far, color="#1f5fa0", lw=1.2)
    left.text(w_near, 0.02, " near: z = w" if reversed_z else " near: z = -w", color="#1f5fa0", fontsize=8,
              transform=left.get_xaxis_transform())
    left.text(0.98, 0.96, "top: y = w", color="#1f5fa0", fontsize=8, ha="right", va="top", transform=left.transAxes)
    left.text(0.98, 0.04, "bottom: y = -w", color="#1f5fa0", fontsize=8, ha="right", transform=left.transAxes)
    y_span = max(float(np.max(np.abs(y_values), initial=1.0)), w_high) * 1.05
    left.set(xlim=(w_low, w_high), ylim=(-y_span, y_span), xlabel="w_clip (= distance in front of the eye)",
             ylabel="y_clip", title="clip space, side view: volume |y| <= w, "
             + ("0 <= z <= w (reversed Z" + (", no far plane)" if infinite else ")") if reversed_z else "-w <= z <= w"))
    left.title.set_fontsize(9)
    pieces = frame.clipped.clip.astype(np.float64)
    ndc = pieces[..., :2] / pieces[..., 3:4]
    piece_flag = frame.clipped.piece if frame.clipped.piece is not None else np.zeros(pieces.shape[0], bool)
    drawn = _sample(pieces.shape[0])
    ok = np.isfinite(ndc[drawn]).all(axis=(1, 2))
    for flag, (face_color, edge_color) in ((False, palette[0]), (True, palette[1])):
        chosen = drawn[ok & (piece_flag[drawn] == flag)]
        if chosen.size:
            right.add_collection(PolyCollection(ndc[chosen], facecolors=face_color, edgecolors=edge_color,
                                                linewidths=0.3))
    right.plot([-1, 1, 1, -1, -1], [-1, -1, 1, 1, -1], color="#4a90d9", lw=1.2)
    right.set(xlim=(-1.15, 1.15), ylim=(-1.15, 1.15), xlabel="x_ndc = x / w", ylabel="y_ndc = y / w",
              title="after clipping, NDC (volume: [-1, 1]^2)")
    right.title.set_fontsize(9)
    right.set_aspect("equal")
    if passes:
        draw_clip_passes(pass_axes[:-1], corners, frame.depth.clip_range, clipped_face)
        own = np.flatnonzero(frame.clipped.face == shown_face)  # the engine's triangles of that face
        face_ndc = ndc[own]
        pass_axes[-1].add_collection(PolyCollection(face_ndc, facecolors="#ffb347", edgecolors="#d2691e", linewidths=1.0))
        low, high = face_ndc.reshape(-1, 2).min(axis=0), face_ndc.reshape(-1, 2).max(axis=0)
        margin = 0.1 * max(float((high - low).max()), 1e-9)
        centre, half = (low + high) / 2, float((high - low).max()) / 2 + margin  # a square view: equal axes, no
        pass_axes[-1].set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half))
        pass_axes[-1].set_aspect("equal", adjustable="box")  # matplotlib warning that it ignores fixed limits
        pass_axes[-1].set_title(f"the {own.size} triangle(s) out, NDC", fontsize=8)
        pass_axes[-1].tick_params(labelsize=6)
    image = _figure_array(figure)
    counts = np.bincount(status, minlength=3)
    cut_pieces = int(piece_flag.sum())
    caption = (f"{faces.shape[0]} faces: {counts[0]} inside the view volume (gray), {counts[1]} cut by a clip "
               f"plane (orange; {cut_pieces} triangles after clipping), {counts[2]} removed (red: wholly outside "
               f"a plane, clipped to nothing or non-finite). Left: every face in clip space seen from the side (w, y); "
               f"right: the clipper's {pieces.shape[0]} output triangles divided by w.")
    if faces.shape[0] > MAX_DRAWN_FACES or pieces.shape[0] > MAX_DRAWN_FACES:
        caption += f" (An even sample of {MAX_DRAWN_FACES} triangles is drawn.)"
    if passes:
        made = own.size
        caption += (f" Below: face {face_namer(frame.combined)(shown_face)} clipped plane by plane (Sutherland-Hodgman), each "
                    f"pass drawn against its own test, the signed distance to its plane (inside, shaded, where it is >= 0): "
                    f"dashed the polygon before, orange after, red dots the corners the pass made (on the plane); right: its {made} triangle(s) as they leave the clipper (the engine's), the fan of the last polygon, in NDC.")
    return image, caption


def default_pixel(frame: StageFrame) -> tuple[int, int]:
    """(X, Y) image column and row: the first pixel (in image order) whose centre lies on an edge,
    else the covered pixel nearest the centre of the image, else the centre."""
    marks = fill_rule_pixels(frame)
    width, height = frame.size
    if marks.any():
        row, column = np.unravel_index(int(np.flatnonzero(marks)[0]), marks.shape)
        return int(column), int(row)
    covered = frame.framebuffer.coverage
    if covered.any():
        rows, columns = np.nonzero(covered)
        nearest = int(np.argmin((columns - width // 2) ** 2 + (rows - height // 2) ** 2))
        return int(columns[nearest]), int(rows[nearest])
    return width // 2, height // 2


#: Half the side of the snap picture's inset, in fixed-point steps (1/256 pixel): snapping moves
#: a corner by at most half a step each way, which this shows.
INSET_SPAN = 3


def inset_corner(fixed: np.ndarray, window: np.ndarray, pixel: tuple[int, int]) -> int:
    """Which corner the snap picture's inset shows: of corners ``fixed`` (C, 2) int64 (snapped,
    1/256 pixel) with their unsnapped positions ``window`` (C, 2) float64 in the same units, the
    one snapping moved farthest (the largest of its |dx|, |dy|); on a tie, the one nearest the
    centre of ``pixel`` (i, j) (window column and row), then the first. Returns its index."""
    moved = np.abs(fixed - window).max(axis=1)
    centre = np.asarray(pixel, np.int64) * (1 << SUBPIXEL_BITS)
    distance = ((fixed - centre) ** 2).sum(axis=1)
    return int(np.lexsort((np.arange(moved.size), distance, -moved))[0])


def snap_picture(frame: StageFrame, pixel: tuple[int, int]) -> tuple[np.ndarray, str]:
    """Crop of (2 CROP_RADIUS + 1)^2 pixels around ``pixel`` (X, Y): pixel boundaries and centres,
    the triangles' snapped edges, snapped corners (dots) and unsnapped ones (crosses); inset: the
    1/256 grid around the corner of the crop that snapping moved most (:func:`inset_corner`)."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    x_pixel, y_pixel = pixel
    width, height = frame.size
    i, j = x_pixel, height - 1 - y_pixel  # window column and row (j from the bottom)
    unit = 1 << SUBPIXEL_BITS
    triangles = frame.triangles
    fixed = triangles.fixed.astype(np.int64)  # (T, 3, 2): pixel (i, j)'s centre at (256 i, 256 j)
    low = np.array([i - CROP_RADIUS - 0.5, j - CROP_RADIUS - 0.5]) * unit
    high = np.array([i + CROP_RADIUS + 0.5, j + CROP_RADIUS + 0.5]) * unit
    near = ((fixed.max(axis=1) >= low) & (fixed.min(axis=1) <= high)).all(axis=1)
    chosen = np.flatnonzero(near)
    figure = _matplotlib_figure(6.4, 6.4)
    axes = figure.add_axes((0.1, 0.08, 0.86, 0.84))
    for k in range(-CROP_RADIUS, CROP_RADIUS + 2):  # pixel boundaries at centres +- 1/2
        axes.axvline(i + k - 0.5, color="0.8", lw=0.6, zorder=0)
        axes.axhline(j + k - 0.5, color="0.8", lw=0.6, zorder=0)
    centres = np.arange(-CROP_RADIUS, CROP_RADIUS + 1)
    grid_x, grid_y = np.meshgrid(i + centres, j + centres)
    axes.plot(grid_x.ravel(), grid_y.ravel(), "+", color="0.55", ms=5, zorder=1)
    axes.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, fill=True, color="#4a90d9", alpha=0.18, zorder=0))
    visible_id = int(frame.face_ids[y_pixel, x_pixel])
    snapped = fixed[chosen] / unit
    window = triangles.window[chosen][..., :2].astype(np.float64) - 0.5  # unsnapped, relative to centres
    if chosen.size:
        segments = np.concatenate([snapped[:, [0, 1]], snapped[:, [1, 2]], snapped[:, [2, 0]]])
        axes.add_collection(LineCollection(segments, colors="0.25", linewidths=0.8, zorder=2))
        owner = triangles.face[chosen] == visible_id
        if owner.any():
            own = snapped[owner]
            axes.add_collection(LineCollection(np.concatenate([own[:, [0, 1]], own[:, [1, 2]], own[:, [2, 0]]]),
                                               colors="#d2691e", linewidths=2.0, zorder=3))
        axes.plot(window[..., 0].ravel(), window[..., 1].ravel(), "x", color="#c00000", ms=5, zorder=4)
        axes.plot(snapped[..., 0].ravel(), snapped[..., 1].ravel(), "o", color="black", ms=3.5, zorder=5)
    axes.set(xlim=(i - CROP_RADIUS - 0.5, i + CROP_RADIUS + 0.5), ylim=(j - CROP_RADIUS - 0.5, j + CROP_RADIUS + 0.5),
             xlabel="window x - 1/2 (pixel centres at whole numbers)", ylabel="window y - 1/2 (y up)")
    axes.set_aspect("equal")
    axes.set_title(f"pixel X={x_pixel}, Y={y_pixel} (window i={i}, j={j})", fontsize=9)
    seen = f"thick orange: face {visible_id}, seen at the pixel" if visible_id >= 0 else "no face is seen at the pixel"
    caption = (f"Snapping: window x, y minus the half-pixel centre offset, rounded to the nearest 1/{unit} pixel "
               f"(crosses: unsnapped, dots: snapped corners; lines: the snapped edges the rasterizer tests; "
               f"{seen}). ")
    if chosen.size:
        corners_fixed = fixed[chosen].reshape(-1, 2)
        corners_window = (triangles.window[chosen][..., :2].astype(np.float64) - 0.5).reshape(-1, 2) * unit
        inside = np.flatnonzero(((corners_fixed >= low) & (corners_fixed <= high)).all(axis=1))
        among = inside if inside.size else np.arange(corners_fixed.shape[0])  # else the faces' corners beyond it
        shown = int(among[inset_corner(corners_fixed[among], corners_window[among], (i, j))])
        fx, fy = (int(v) for v in corners_fixed[shown])
        wx, wy = corners_window[shown]
        inset = figure.add_axes((0.62, 0.62, 0.32, 0.28))
        span = INSET_SPAN
        for k in range(-span, span + 1):  # the 1/256 grid: a line per fixed-point step
            inset.axvline(fx + k, color="0.8", lw=0.5)
            inset.axhline(fy + k, color="0.8", lw=0.5)
        inset.add_patch(Rectangle((fx - 0.5, fy - 0.5), 1, 1, fill=True, color="#4a90d9", alpha=0.25))
        inset.plot([wx], [wy], "x", color="#c00000", ms=8)
        inset.plot([fx], [fy], "o", color="black", ms=6)
        inset.plot([wx, fx], [wy, fy], color="#c00000", lw=0.8)
        inset.set(xlim=(fx - span, fx + span), ylim=(fy - span, fy + span),
                  xticks=list(range(fx - span + 1, fx + span)), yticks=list(range(fy - span + 1, fy + span)))
        inset.ticklabel_format(useOffset=False, style="plain")
        inset.tick_params(labelsize=5)
        inset.set_title(f"1/{unit} grid (a line per step)", fontsize=7)
        whose = "of the corners in the crop" if inside.size else "of the corners of the faces crossing the crop"
        caption += (f"Inset: {whose}, the one snapping moved most: unsnapped at "
                    f"({wx:.3f}, {wy:.3f}) / {unit}, snapped to the nearest step, fixed point ({fx}, {fy}) = "
                    f"({fx / unit:.5f}, {fy / unit:.5f}) pixels: moved by ({fx - wx:+.3f}, {fy - wy:+.3f}) / {unit} "
                    f"(at most 1/2 step each way; the shaded square: the window positions that snap there).")
    else:
        caption += "No triangle corner or edge lies in this crop."
    return _figure_array(figure), caption


# --- assembling ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Stage:
    """One stage picture: ``name`` (file stem), ``title``, ``caption``, ``picture`` (H, W, 3) uint8
    (the captioned image as written); for the pixel pictures ``data`` (H_f, W_f, 3) uint8 is the
    frame-sized image, pasted into ``picture`` at ``box`` (x0, y0, x1, y1) scaled by ``scale``."""

    name: str
    title: str
    caption: str
    picture: np.ndarray
    data: np.ndarray | None = None
    box: tuple | None = None
    scale: int = 1

    @property
    def file_name(self) -> str:
        number = [n for n, _ in STAGES].index(self.name) + 1
        return f"{number:02d}_{self.name}.png"


def _captioned(name: str, image: np.ndarray, caption: str, data=None, scale: int = 1) -> Stage:
    title = dict(STAGES)[name]
    sheet = contact_sheet([image], [""], title=title, caption=caption, columns=1)
    return Stage(name=name, title=title, caption=caption, picture=sheet.image, data=data, box=sheet.boxes[0],
                 scale=scale)


def _pixel_stage(name: str, data: np.ndarray, caption: str, labels=None, gray_range=None, named=str) -> Stage:
    """A picture of one colour per pixel, each pixel a square of ``scale`` pixels (at least
    :data:`MIN_PICTURE_SIDE` on its longer side); ``labels``: (ids (H, W) int64, -1 empty) to write
    each id at the centre of its pixels (:func:`label_ids`, as ``named(id)`` says it); ``gray_range``: (low, high) of the
    mesh's values in a gray picture, for the scale beside it (:func:`with_gray_scale`). The frame's
    pixels stay at ``box`` (the scale lies to their right)."""
    scale = picture_scale(data.shape)
    image = np.repeat(np.repeat(data, scale, axis=0), scale, axis=1)
    if labels is not None:
        image = label_ids(image, labels, scale, named)
    width = image.shape[1]
    if gray_range is not None:
        image = with_gray_scale(image, *gray_range)
    stage = _captioned(name, image, caption, data=data, scale=scale)
    x0, y0, _, y1 = stage.box
    return dataclasses.replace(stage, box=(x0, y0, x0 + width, y1))


def face_namer(combined):
    """How the triangle-id picture names a face of the frame's numbering (:attr:`StageFrame.face_ids`)
    as explain does: its number for one mesh (``combined`` None), "K:N" (face N of object K) for a
    scene of several objects (the :class:`~softraster.objects.Combined` faces)."""
    if combined is None:
        return str

    def named(face: int) -> str:
        owner = int(combined.object_of(np.int64(face)))
        return f"{owner}:{face - int(combined.face_offset[owner])}"

    return named


#: The gray scale beside the depth pictures: the gap before it, its width and the room for its numbers.
SCALE_GAP, SCALE_WIDTH, SCALE_TEXT = 10, 14, 84
#: The colour of the bracket that marks the mesh's range on the gray scale.
SCALE_RANGE_COLOR = (220, 30, 30)


def with_gray_scale(image: np.ndarray, low: float, high: float) -> np.ndarray:
    """``image`` (h, w, 3) uint8, a gray picture of values in [0, 1] (white 1), with a gray scale
    to its right: 1 at the top to 0 at the bottom, ticks at 0, 0.5 and 1, and the mesh's values
    [low, high] bracketed in red with their numbers (a depth of 0.95 to 0.99 looks white: the
    scale says where it lies). (h, w + SCALE_GAP + SCALE_WIDTH + SCALE_TEXT, 3) uint8."""
    from PIL import Image, ImageDraw

    height, width = image.shape[:2]
    canvas = np.empty((height, width + SCALE_GAP + SCALE_WIDTH + SCALE_TEXT, 3), np.uint8)
    canvas[:] = SHEET_BACKGROUND
    canvas[:, :width] = image
    ramp = np.rint(np.linspace(255.0, 0.0, height)).astype(np.uint8)  # row 0: value 1
    canvas[:, width + SCALE_GAP:width + SCALE_GAP + SCALE_WIDTH] = ramp[:, None, None]
    picture = Image.fromarray(canvas)
    draw = ImageDraw.Draw(picture)
    font = text_font(11)
    left, right = width + SCALE_GAP, width + SCALE_GAP + SCALE_WIDTH
    draw.rectangle((left, 0, right - 1, height - 1), outline=TEXT_COLOR)
    row = lambda value: int(round((1.0 - value) * (height - 1)))  # noqa: E731
    for value in (0.0, 0.5, 1.0):
        draw.text((right + 3, min(max(row(value), 6), height - 6)), f"{value:g}", fill=TEXT_COLOR, font=font, anchor="lm")
    if np.isfinite(low) and np.isfinite(high):
        top, bottom = row(min(max(high, 0.0), 1.0)), row(min(max(low, 0.0), 1.0))
        draw.rectangle((left - 4, top, left - 2, bottom), fill=SCALE_RANGE_COLOR)
        for value, y in ((high, top), (low, bottom)) if bottom - top >= 12 else ((high, top),):
            draw.text((right + 24, min(max(y, 6), height - 6)), f"{value:.4g}", fill=SCALE_RANGE_COLOR, font=font,
                      anchor="lm")
    return np.asarray(picture)


#: Face numbers are written on the triangle-id picture when each label fits: a face of at least
#: this many pixels, in a picture whose pixels are drawn at least this many times their size.
LABEL_LEAST_PIXELS, LABEL_LEAST_SCALE = 6, 4
#: ... and at most this many faces seen (more are unreadable at any size).
LABEL_MOST_FACES = 300


def picture_scale(shape) -> int:
    """How many times a pixel picture of ``shape`` (H, W, ...) draws each pixel: at least
    :data:`MIN_PICTURE_SIDE` on its longer side."""
    return max(1, MIN_PICTURE_SIDE // max(shape[:2]))


def labels_fit(seen: int, scale: int) -> bool:
    """Whether :func:`label_ids` writes the numbers of ``seen`` faces on a picture drawn ``scale`` times."""
    return scale >= LABEL_LEAST_SCALE and 0 < seen <= LABEL_MOST_FACES


def label_ids(image: np.ndarray, ids: np.ndarray, scale: int, named=str) -> np.ndarray:
    """``image`` (H s, W s, 3) uint8 with each id of ``ids`` (H, W) int64 (-1 empty) written at the
    centre of its pixels as ``named(id)`` (default its number), in white on black, where the labels fit (:data:`LABEL_LEAST_PIXELS`,
    :data:`LABEL_LEAST_SCALE`, :data:`LABEL_MOST_FACES`); the image unchanged otherwise. The
    centres are the mean row and column of each id's pixels (one bincount each)."""
    covered = ids >= 0
    seen, inverse = np.unique(ids[covered], return_inverse=True)
    if not labels_fit(seen.size, scale):
        return image
    rows, columns = np.nonzero(covered)
    count = np.bincount(inverse, minlength=seen.size)
    mean_row = np.bincount(inverse, weights=rows, minlength=seen.size) / count
    mean_column = np.bincount(inverse, weights=columns, minlength=seen.size) / count
    from PIL import Image, ImageDraw

    picture = Image.fromarray(np.ascontiguousarray(image))
    draw = ImageDraw.Draw(picture)
    font = text_font(max(10, min(16, 2 * scale)))
    for face, n, row, column in zip(seen.tolist(), count.tolist(), mean_row.tolist(), mean_column.tolist()):
        if n >= LABEL_LEAST_PIXELS:
            draw.text(((column + 0.5) * scale, (row + 0.5) * scale), named(face), fill=(255, 255, 255), font=font,
                      anchor="mm", stroke_width=2, stroke_fill=(0, 0, 0))
    return np.asarray(picture)


def depth_caption(frame: StageFrame) -> str:
    """The depth picture's caption: the buffer (format, mode, test, clear value), the range of the
    stored depth on the mesh and, for the unorm formats, of the stored codes (fb.depth_code)."""
    framebuffer, camera, setup = frame.framebuffer, frame.scene.camera, frame.depth
    covered = framebuffer.coverage
    depth = framebuffer.depth
    n_covered = int(covered.sum())
    low = float(depth[covered].min()) if n_covered else setup.clear_depth
    high = float(depth[covered].max()) if n_covered else setup.clear_depth
    if setup.reversed:
        mapping = ("reversed window depth r = z_clip / w_clip (clip range zero to one, "
                   f"{'infinite far plane' if setup.infinite else 'the reversed projection'}; 1 at near)")
    else:
        mapping = "window depth z_w = (z_ndc + 1) / 2"
    empty = "0.0 (black)" if setup.reversed else "1.0 (white)"
    caption = (f"Depth buffer {setup.format}, mode {setup.mode} (GL_{setup.function.upper()}, cleared to "
               f"{setup.clear_depth:g}): {mapping} as 8-bit gray, the report's Z-buffer: {low:.4f} to {high:.4f} on "
               f"the mesh, {empty} where empty; near {camera.near:g}, far {camera.far:g}.")
    if setup.bits is not None:
        codes = framebuffer.depth_code
        if n_covered:
            caption += (f" Stored {setup.bits}-bit codes (fb.depth_code, depth = code / {setup.top_code}): "
                        f"{int(codes[covered].min())} to {int(codes[covered].max())} on the mesh, "
                        f"{np.unique(codes[covered]).size} distinct; {0 if setup.reversed else setup.top_code} "
                        f"where empty.")
        else:
            caption += f" Stored {setup.bits}-bit codes (fb.depth_code): none on the mesh."
    return caption


#: The depth captions' words for the scale beside them (:func:`with_gray_scale`).
GRAY_SCALE_WORDS = " Right: the gray scale, the mesh's range bracketed in red."


def stage_pictures(frame: StageFrame, pixel: tuple[int, int] | None = None) -> list[Stage]:
    """The seven pictures of :data:`STAGES` for ``frame``; ``pixel`` (X, Y) centres the snap crop
    (default :func:`default_pixel`)."""
    pixel = default_pixel(frame) if pixel is None else validate_pixel(pixel, frame.size)
    framebuffer = frame.framebuffer
    covered = framebuffer.coverage
    n_covered = int(covered.sum())
    centres = frame.edge_centres
    marks = fill_rule_pixels(frame)
    drawn_marks = int((marks & covered).sum())
    stages = []
    image, caption = clip_picture(frame)
    stages.append(_captioned("clip", image, caption))
    image, caption = snap_picture(frame, pixel)
    stages.append(_captioned("snap", image, caption))
    dropped = frame.clipped.face.size - frame.triangles.face.size  # by the setup: zero area, culled, far corners
    dropped_text = (f" (the setup dropped {dropped} of the clipper's {frame.clipped.face.size}: zero area, culled or "
                    "a corner too far)" if dropped else "")
    stages.append(_pixel_stage("coverage", coverage_image(frame), (
        f"{n_covered} of {covered.size} pixels covered (gray) by {frame.triangles.face.size} rasterized triangles"
        f"{dropped_text}. "
        f"{int(marks.sum())} pixel centres lie exactly on a triangle edge ({centres.pixel.size} (triangle, centre) "
        f"pairs): the fill rule drew {drawn_marks} of those pixels (green: a left or bottom edge owns its centres) "
        f"and left {int(marks.sum()) - drawn_marks} empty (red).")))
    depth = framebuffer.depth
    raw_range = (float(depth[covered].min()), float(depth[covered].max())) if n_covered else (np.nan, np.nan)
    stages.append(_pixel_stage("depth_raw", gray_image(depth), depth_caption(frame) + GRAY_SCALE_WORDS,
                               gray_range=raw_range))
    z_prime = linear_depth(frame)
    low_l = float(z_prime[covered].min()) if n_covered else 1.0
    high_l = float(z_prime[covered].max()) if n_covered else 1.0
    if frame.depth.reversed:
        rule = (f"d = nf / (n + r (f - n)){' (n / r with the infinite far plane)' if frame.depth.infinite else ''}, "
                f"r the stored reversed depth (softraster.depth.linearize_reversed)")
    else:
        rule = "z_e = 2nf / (f + n - z_n (f - n)), z_n = 2 z_w - 1 (softraster.depth.linearize)"
    stages.append(_pixel_stage("depth_linear", gray_image(z_prime), (
        f"The report's Z' = distance / far with {rule}: {low_l:.4f} to {high_l:.4f} on the mesh, 1.0 where "
        f"empty." + GRAY_SCALE_WORDS), gray_range=(low_l, high_l) if n_covered else (np.nan, np.nan)))
    ids = frame.face_ids
    if frame.combined is None:
        what = "fb.triangle_id, each face a fixed random colour (black: -1, empty): "
        of = f"faces of {frame.faces.shape[0]} are seen."
    else:
        count = frame.combined.face_offset.size - 1
        what = (f"The face seen, numbered across the {count} objects in draw order (fb.triangle_id plus the "
                f"object's first face; fb.object_id says which object), each a fixed random colour (black: empty): ")
        of = (f"faces of {frame.faces.shape[0]} are seen, from {np.unique(framebuffer.object_id[covered]).size} "
              f"of the {count} objects.")
    seen = np.unique(ids[covered]).size
    named = face_namer(frame.combined)
    numbered = (f" Each face of at least {LABEL_LEAST_PIXELS} pixels carries its number (white)"
                + (", object:face" if frame.combined is not None else "") + ", as explain names it."
                if labels_fit(seen, picture_scale(ids.shape)) else "")
    stages.append(_pixel_stage("triangle_id", id_colors(ids), what + f"{seen} " + of + numbered, labels=ids,
                               named=named))
    stages.append(_pixel_stage("shaded", panel_image(framebuffer.color), (
        f"The shaded frame, '{frame.scene.shading}' shading"
        + (f" computed in {frame.scene.precision}" if frame.scene.shading in PRECISION_SHADINGS else "")
        + ", as softraster render writes it (8-bit).")))
    return stages


def precision_note(scene: Scene) -> str:
    """What the contact sheet's title and the command's summary line add to the shading's name:
    ' in float64' for a lit shading computed in float64 (not GL's float32), else ''."""
    return f" in {scene.precision}" if scene.precision != "float32" and scene.shading in PRECISION_SHADINGS else ""


def sheet_picture(picture: np.ndarray, side: int = None) -> np.ndarray:
    """(H, W, 3) uint8 as the contact sheet shows it: as it is when its longer side is at most
    ``side`` (default SHEET_PICTURE_SIDE), else scaled down to that side by averaging the pixels
    it covers (a box filter, so the captions and plots drawn in it stay legible; striding by a
    whole step made the 1024-pixel clip-space plot half as wide as the others). Deterministic."""
    from PIL import Image

    side = SHEET_PICTURE_SIDE if side is None else side
    height, width = picture.shape[:2]
    if max(height, width) <= side:
        return picture
    scale = side / max(height, width)
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    return np.asarray(Image.fromarray(np.ascontiguousarray(picture)).resize(size, Image.Resampling.BOX))


def stages_sheet(frame: StageFrame, stages: list[Stage]) -> np.ndarray:
    """The contact sheet of the stage pictures (without their captions), (H, W, 3) uint8."""
    width, height = frame.size
    title = f"softraster stages: {frame.scene.name}, {width}x{height}, {frame.scene.shading}"
    title += precision_note(frame.scene)
    if not frame.depth.standard:
        title += f", depth {frame.depth.format} {frame.depth.mode}"
    if frame.combined is not None:
        title += f", {frame.combined.face_offset.size - 1} objects"
    # pictures longer than SHEET_PICTURE_SIDE are shown scaled down to it (the stage files keep every pixel)
    images = [sheet_picture(stage.picture) for stage in stages]
    return contact_sheet(images, [""] * len(images), title=title, columns=4).image  # each picture has its title


@dataclass(frozen=True)
class StagesOutput:
    """What :func:`write_stages` wrote: the stage files in order, the contact sheet, the pixel used."""

    files: tuple
    sheet: str
    pixel: tuple
    stages: tuple
    frame: StageFrame


#: The contact sheet's file name (beside the stage files, :attr:`Stage.file_name`).
SHEET_NAME = "contact_sheet.png"


def stage_paths(folder) -> list[str]:
    """The files :func:`write_stages` writes into ``folder``: 01_clip.png ... 07_shaded.png, then
    contact_sheet.png (what a command declares in its :class:`~softraster.image_io.OutputSet`)."""
    folder = os.fspath(folder)
    names = [f"{number:02d}_{name}.png" for number, (name, _) in enumerate(STAGES, 1)]
    return [os.path.join(folder, name) for name in names + [SHEET_NAME]]


def write_stages(scene: Scene, folder, pixel=None, *, outputs: OutputSet | None = None) -> StagesOutput:
    """Run the stages, draw every picture and write them to ``folder`` (created if missing):
    01_clip.png ... 07_shaded.png and contact_sheet.png, all or nothing: every path is checked
    before any work, each file is written to a temporary file beside it, and all are renamed into
    place only when all were written (an :class:`~softraster.image_io.OutputSet`; ``outputs``, when
    given, is the caller's set, committed by the caller). On a failure (a full disk, Ctrl-C) no new
    file is left and the previous files are as they were."""
    require_matplotlib()  # before any work
    checked_scene(scene)
    if pixel is not None:
        validate_pixel(pixel, scene.size)
    with joined(outputs) as out:
        folder = out.folder(folder, "folder")
        paths = stage_paths(folder)
        if outputs is None:
            out.add_all(paths)  # before any rendering (a caller's set has declared them)
        frame = run_stages(scene)
        pixel = default_pixel(frame) if pixel is None else validate_pixel(pixel, frame.size)
        stages = stage_pictures(frame, pixel)
        for path, stage in zip(paths, stages):
            out.write(path, png_bytes(stage.picture))
        out.write(paths[-1], png_bytes(stages_sheet(frame, stages)))
    return StagesOutput(files=tuple(paths[:-1]), sheet=paths[-1], pixel=pixel, stages=tuple(stages), frame=frame)


__all__ = ["SHEET_NAME", "STAGES", "EdgeCentres", "Stage", "StageFrame", "StagesOutput", "coverage_image", "default_pixel",
           "depth_caption", "edge_centres", "fill_rule_pixels", "id_colors", "linear_depth", "run_stages",
           "stage_paths", "stage_pictures", "stages_sheet", "validate_pixel", "write_stages"]
