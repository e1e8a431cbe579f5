"""``softraster explain``: why one pixel has the triangle, depth and colour it has.

A tool above the pipeline. It finds the triangles whose pixel boxes hold the pixel centre
with the vectorised engine (clipper and setup, for every face at once: well under a second
for 327,680 triangles), then derives that pixel with the readable reference stages
(:mod:`softraster.reference`) for those triangles only, so that every number it prints
comes from the rule functions that produced the framebuffer: it agrees exactly with what
:func:`softraster.render` stores there (tests/test_explain.py checks it on every scene).

:func:`explain_pixel` returns a dict with stable keys (docs/explain.md); :func:`format_report`
prints it as a derivation in pipeline order.
"""

from __future__ import annotations

import json
import math

import numpy as np

from .backends import DEFAULT_GL_MODE, check_gl_mode
from .camera import Camera
from .clipping import clip_triangles, faces_in_pipeline, outcodes, plane_names, planes_to_clip
from .conventions import (PIXEL_CENTER, SUBPIXEL_BITS, checked_flag, depth_viewport, validate_pixel, validate_size,
                          viewport_transform)
from .depth import encode, eye_distance
from .depth_buffer import depth_setup, stored_as_depth, stored_depth, stored_value, wins_depth_test
from .errors import ParameterError
from .image_io import to_unorm8
from .lighting import quiet_float_errors
from .lighting_shaders import resolve_lighting
from .mesh import Mesh
from .objects import Object, as_objects, combine
from .pipeline import render
from .rasterize import covers, edge_function, inclusive_edges, pixel_bounds
from .reference.clipping import clip_triangle
from .reference.depth_buffer import depths, fragcoord
from .reference.interpolate import barycentrics
from .reference.pipeline import background_color
from .reference.rasterize import box, edges
from .reference.setup import setup_triangle
from .reference.shading import Lighting, SHADINGS, interpolated, lighting_terms, shade, shading_point
from .reference.vertex import transform_vertices, vertex_coordinates
from .scene import Scene
from .settings import RenderSettings
from .shading import LIT_SHADINGS, PRECISION_SHADINGS, check_precision, get_shader, uses_geometry_stage
from .transforms import model_matrix
from .triangle_setup import draw_pipeline_area, orientation, setup_triangles, signed_area, snap, usable_corners, validate_cull

#: Version of the report's layout (docs/explain.md); bumped when a documented key changes.
FORMAT_VERSION = 1


# --------------------------------------------------------------------------- inputs


def parse_pixel(text) -> tuple[int, int]:
    """'X,Y' (or a pair) -> (x, y) ints; ParameterError naming ``pixel`` otherwise
    (:func:`softraster.conventions.validate_pixel` without the frame)."""
    return validate_pixel(text)


def _render_arguments(scene_or_mesh, camera, size, shading, model, cull, background, light, material,
                      depth_format=None, depth_mode=None, precision=None) -> dict:
    """The render arguments of a Scene (with any argument given here overriding it), of a Mesh
    or of a list of softraster Objects (several meshes, each with its model, material, cull)."""
    defaults = dict(camera=Camera(), size=RenderSettings.size, shading=RenderSettings.shading,  # sr.render's
                    model=RenderSettings.model, cull=RenderSettings.cull, background=RenderSettings.background,
                    light=RenderSettings.lights, material=RenderSettings.material,
                    depth_format=RenderSettings.depth_format, depth_mode=RenderSettings.depth_mode,
                    precision=RenderSettings.precision)
    if isinstance(scene_or_mesh, Scene):
        scene = scene_or_mesh
        arguments = dict(mesh=scene.mesh if scene.objects is None else list(scene.objects), camera=scene.camera,
                         size=scene.size, shading=scene.shading, model=scene.model if scene.objects is None else None,
                         cull=scene.cull if scene.objects is None else "none", background=scene.background,
                         light=list(scene.lights), material=scene.material if scene.objects is None else None,
                         depth_format=scene.depth_format, depth_mode=scene.depth_mode, precision=scene.precision)
    elif isinstance(scene_or_mesh, Mesh) or as_objects(scene_or_mesh) is not None:
        arguments = dict(mesh=scene_or_mesh, **defaults)
    else:
        raise ParameterError("scene_or_mesh", "a softraster Scene, Mesh or list of Objects (a scene file: "
                             "sr.load_scene(path))", type(scene_or_mesh).__name__)
    for key, value in (("camera", camera), ("size", size), ("shading", shading), ("model", model), ("cull", cull),
                       ("background", background), ("light", light), ("material", material),
                       ("depth_format", depth_format), ("depth_mode", depth_mode), ("precision", precision)):
        if value is not None:
            arguments[key] = value
    if not isinstance(arguments["camera"], Camera):
        raise ParameterError("camera", "a softraster.Camera", type(arguments["camera"]).__name__)
    arguments["size"] = validate_size(arguments["size"])
    get_shader(arguments["shading"])
    if arguments["shading"] not in SHADINGS:
        raise ParameterError("shading", f"one of {', '.join(SHADINGS)} (the ones explain knows)", arguments["shading"])
    validate_cull(arguments["cull"])
    arguments["setup"] = depth_setup(arguments["depth_format"], arguments["depth_mode"])
    check_precision(arguments["precision"])
    if arguments["model"] is None and as_objects(arguments["mesh"]) is None:
        arguments["model"] = model_matrix()
    return arguments


# --------------------------------------------------------------------------- helpers


def _floats(values) -> list:
    """Numbers as JSON-ready floats (float32 values exactly, as their float64 value); NaN -> None."""
    array = np.asarray(values, dtype=np.float64)
    return [None if not math.isfinite(v) else v for v in array.reshape(-1).tolist()] if array.ndim else \
        (None if not math.isfinite(float(array)) else float(array))


def _nested(values) -> list:
    """An array of any shape as nested lists of JSON-ready floats."""
    array = np.asarray(values, dtype=np.float64)
    return _floats(array) if array.ndim <= 1 else [_nested(row) for row in array]


def _bits32(value) -> str:
    return f"0x{int(np.asarray(value, dtype=np.float32).view(np.uint32)):08x}"


def _box_holds(bounds: np.ndarray, column: int, row: int) -> np.ndarray:
    return (bounds[0] <= column) & (column <= bounds[2]) & (bounds[1] <= row) & (row <= bounds[3])


def _plane_names(code: int, clip_range: str = "negative_one_to_one") -> list[str]:
    """The names of the planes (near / far in the camera's terms: clipping.plane_names) of outcode ``code``."""
    names = plane_names(clip_range)
    return [names[p].split(" ")[0] for p in range(len(names)) if (code >> p) & 1]


# --------------------------------------------------------------------------- candidates (vectorised)


def find_candidates(clip: np.ndarray, faces: np.ndarray, size, column: int, row: int, viewport_fma: bool,
                    clip_range: str = "negative_one_to_one") -> np.ndarray:
    """The faces (ascending, int64) with a triangle (or clipped piece) of non-zero area whose
    pixel box holds window pixel (column, row): the engine's clipper and setup on every face,
    no culling (culled candidates are reported as culled)."""
    triangles = setup_triangles(clip_triangles(clip, faces, clip_range), size, "none", viewport_fma, clip_range)
    if triangles.face.size == 0:
        return np.zeros(0, np.int64)
    return np.unique(triangles.face[_box_holds(pixel_bounds(triangles.fixed, size), column, row)])


def faces_clipped_away(clip: np.ndarray, faces: np.ndarray, size, column: int, row: int, viewport_fma: bool,
                       clip_range: str = "negative_one_to_one") -> list:
    """Faces outside some plane that clipping took from this pixel centre: [{"face", "outside"}].

    A face whose corners all have w > 0 is projected whole, without clipping, and rasterized by
    the engine's rules (snapping, the fill rule): it is reported when that triangle covers the
    centre. A face with a corner at w <= 0 has no such projection (it crosses the eye's plane);
    it is reported when the line of sight through the centre meets the face in front of the eye
    (:func:`sight_line_hits`), and "outside" names the planes that point lies outside (near or far:
    the part of the face the clipper cut away at this pixel)."""
    clip = np.asarray(clip, np.float32)
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.isfinite(clip).all(axis=1)
        codes = np.where(finite, outcodes(clip, clip_range), 0)
    face_codes = codes[faces]
    outside = planes_to_clip(face_codes) != 0
    positive = (clip[faces, 3] > 0).all(axis=1) & finite[faces].all(axis=1)
    crossing = _crossing_faces_clipped_away(clip, faces, size, column, row, outside & ~positive & finite[faces].all(axis=1),
                                            clip_range)
    selected = np.flatnonzero(outside & positive)
    if selected.size == 0:
        return crossing
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        window = viewport_transform(clip[faces[selected]], size, fused=viewport_fma, clip_range=clip_range)  # (S, 3, 3)
    usable = usable_corners(window).all(axis=1)
    fixed = snap(np.where(usable[:, None, None], window[..., :2], np.float32(0)))
    area = signed_area(fixed)
    turn = orientation(area)
    px, py = column << SUBPIXEL_BITS, row << SUBPIXEL_BITS
    inside = usable & (area != 0)
    for k in range(3):
        ax, ay = fixed[:, (k + 1) % 3, 0], fixed[:, (k + 1) % 3, 1]
        dx, dy = (fixed[:, (k + 2) % 3, 0] - ax) * turn, (fixed[:, (k + 2) % 3, 1] - ay) * turn
        inside &= covers(edge_function(ax, ay, dx, dy, px, py), inclusive_edges(dx, dy))
    whole = [{"face": int(selected[n]), "outside": _plane_names(int(planes_to_clip(face_codes[selected[n]])), clip_range)}
             for n in np.flatnonzero(inside)]
    return sorted(whole + crossing, key=lambda item: item["face"])


def sight_line_hits(corners: np.ndarray, ndc_x: float, ndc_y: float) -> tuple[np.ndarray, np.ndarray]:
    """Where the line of sight through NDC point (ndc_x, ndc_y) meets each triangle, in clip space.

    corners (S, 3, 4) float64 clip coordinates. A point of the triangle is ``sum_k b_k c_k`` (its
    barycentrics b, which clip space keeps: the projection is linear there); it lies on the line
    of sight when ``x = ndc_x w`` and ``y = ndc_y w``. With ``b0 + b1 + b2 = 1`` that is a 3 x 3
    linear system per triangle, solved here by Cramer's rule (elementwise, so the result does not
    depend on a LAPACK build). Returns (b (S, 3) float64, hit (S,) bool): hit where the system is
    regular, every b_k >= 0 (the point is on the triangle) and its w > 0 (in front of the eye).
    """
    rows = np.stack([corners[..., 0] - ndc_x * corners[..., 3], corners[..., 1] - ndc_y * corners[..., 3],
                     np.ones(corners.shape[:2])], axis=1)                     # (S, 3 equations, 3 unknowns)
    right = np.array([0.0, 0.0, 1.0])

    def det(m):
        return (m[:, 0, 0] * (m[:, 1, 1] * m[:, 2, 2] - m[:, 1, 2] * m[:, 2, 1])
                - m[:, 0, 1] * (m[:, 1, 0] * m[:, 2, 2] - m[:, 1, 2] * m[:, 2, 0])
                + m[:, 0, 2] * (m[:, 1, 0] * m[:, 2, 1] - m[:, 1, 1] * m[:, 2, 0]))

    denominator = det(rows)
    regular = denominator != 0
    safe = np.where(regular, denominator, 1.0)
    b = np.empty(corners.shape[:2])
    for k in range(3):                                                        # Cramer: column k replaced
        replaced = rows.copy()
        replaced[:, :, k] = right
        b[:, k] = det(replaced) / safe
    w = (b * corners[..., 3]).sum(axis=1)
    return b, regular & (b >= 0).all(axis=1) & (w > 0)


def _crossing_faces_clipped_away(clip, faces, size, column, row, selected_mask, clip_range) -> list:
    selected = np.flatnonzero(selected_mask)
    if selected.size == 0:
        return []
    width, height = size
    ndc_x, ndc_y = 2.0 * (column + PIXEL_CENTER) / width - 1.0, 2.0 * (row + PIXEL_CENTER) / height - 1.0
    corners = clip[faces[selected]].astype(np.float64)                         # (S, 3, 4)
    b, hit = sight_line_hits(corners, ndc_x, ndc_y)
    point = (b[:, :, None] * corners).sum(axis=1).astype(np.float32)          # (S, 4) the face at the pixel
    codes = outcodes(point, clip_range)
    return [{"face": int(selected[n]), "outside": _plane_names(int(codes[n]), clip_range)}
            for n in np.flatnonzero(hit & (codes != 0))]


# --------------------------------------------------------------------------- one candidate (reference)


def _edge_report(triangle, column: int, row: int) -> list[dict]:
    """The three edge functions of a set-up triangle at the pixel, with the fill rule."""
    px, py = column << SUBPIXEL_BITS, row << SUBPIXEL_BITS
    result = []
    for k, (ax, ay, dx, dy, inclusive) in enumerate(edges(triangle)):
        value = edge_function(ax, ay, dx, dy, px, py)
        kind = "left" if dy < 0 else "bottom" if dy == 0 and dx > 0 else "right" if dy > 0 else "top"
        result.append({
            "edge": k, "from_corner": (k + 1) % 3 if triangle.orientation > 0 else (k + 2) % 3,
            "to_corner": (k + 2) % 3 if triangle.orientation > 0 else (k + 1) % 3,
            "a": [ax, ay], "dx": dx, "dy": dy, "value": value, "kind": kind, "inclusive": bool(inclusive),
            "passes": bool(covers(value, inclusive)), "on_edge": value == 0,
        })
    return result


def _decision(edge_list: list[dict]) -> str:
    failed = [e["edge"] for e in edge_list if not e["passes"]]
    on = [e for e in edge_list if e["on_edge"]]
    if failed:
        reasons = [f"E{e['edge']} = {e['value']}" + (" = 0 on a non-inclusive " + e["kind"] + " edge" if e["on_edge"] else " < 0")
                   for e in edge_list if not e["passes"]]
        return "outside: " + ", ".join(reasons)
    if on:
        return "covered: centre exactly on " + ", ".join(f"edge {e['edge']} (a {e['kind']} edge, inclusive)" for e in on)
    return "covered: E0, E1, E2 > 0"


class _Frame:
    """What the derivation of one pixel needs of the frame: the objects (one for a single mesh)
    with their faces concatenated in draw order, their vertex stage outputs, the depth set-up."""

    def __init__(self, args: dict, lights, material):
        self.setup = args["setup"]
        objects = as_objects(args["mesh"])
        self.several = objects is not None
        if not self.several:
            if not isinstance(args["mesh"], Mesh):
                raise ParameterError("mesh", "a softraster.Mesh (see sr.load_mesh)", type(args["mesh"]).__name__)
            objects = (Object(args["mesh"], args["model"], material, args["cull"]),)
        self.objects = objects
        self.combined = combine(objects)
        self.parts = [transform_vertices(o.mesh, args["camera"], args["size"], o.model, self.setup.mode)
                      for o in objects]                                   # stage 1, every vertex
        self.clip = np.concatenate([part.clip for part in self.parts])
        self.faces = self.combined.faces
        self.cull = args["cull"]
        self.in_pipeline = faces_in_pipeline(self.clip, self.faces, self.setup.clip_range,
                                             self.combined.face_offset[:-1])  # culled twice by llvmpipe
        self.scenes = [Lighting(o.mesh, self.parts[k], args["camera"], lights, o.material, args["precision"],
                                self.setup.mode) for k, o in enumerate(objects)]

    def face_cull(self, face: int) -> str:
        return str(self.combined.cull[face]) if self.several else self.cull

    def local(self, face: int) -> tuple[int, int]:
        """(object index, face index within the object) of a face in draw order."""
        owner = int(self.combined.object_of(np.int64(face)))
        return owner, face - int(self.combined.face_offset[owner])


def _candidate(face: int, frame: _Frame, size, viewport_fma: bool, column: int, row: int):
    """Clip, set up and edge-test one face (index in draw order) at the pixel with the reference
    stages. Returns (report dict, clipped, [Triangle], [(piece, Triangle, depth)] covering)."""
    clip_range, cull = frame.setup.clip_range, frame.face_cull(face)
    clipped = clip_triangle(frame.clip[frame.faces[face]], clip_range)
    pieces = [setup_triangle(face, piece, clipped.status == "clipped", size, cull, viewport_fma, clip_range,
                             bool(frame.in_pipeline[face]))
              for piece in clipped.pieces]
    piece_reports, covering = [], []
    for index, triangle in enumerate(pieces):
        x_min, y_min, x_max, y_max = box(triangle, size)
        entry = {"piece": index, "box": [x_min, y_min, x_max, y_max],
                 "box_holds": bool(x_min <= column <= x_max and y_min <= row <= y_max),
                 "area": triangle.area, "front_facing": triangle.front_facing, "dropped": triangle.dropped}
        if triangle.dropped in ("far corner",):
            entry.update(covers=False, decision="dropped: a corner beyond 2^21 pixels or not finite")
        elif triangle.area == 0:
            entry.update(covers=False, decision="dropped: zero area")
        else:
            entry["edges"] = _edge_report(triangle, column, row)
            entry["covers"] = bool(entry["box_holds"] and all(e["passes"] for e in entry["edges"]))
            entry["decision"] = _decision(entry["edges"]) if entry["box_holds"] else "outside: the box does not hold the centre"
            if entry["covers"] and triangle.dropped == "culled":
                entry["decision"] += f"; but culled ({'front' if triangle.front_facing else 'back'} facing, cull={cull})"
            elif entry["covers"] and triangle.dropped == "culled in the draw module":
                det = float(draw_pipeline_area(triangle.window[None])[0])
                entry["decision"] += (f"; but culled by llvmpipe's draw module (a face of its batch of the draw is clipped, "
                                      f"so its float32 area {det!r} of the unsnapped corners is tested too: "
                                      f"{'back facing' if not det > 0 else 'front facing'}, cull={cull})")
            elif entry["covers"]:
                depth = depths(triangle, [(column, row)])[0]
                entry["depth"] = _floats(depth)
                covering.append((index, triangle, depth))
        piece_reports.append(entry)
    owner, local = frame.local(face)
    report = {"face": local, "object": owner, "draw_face": face, "clip_status": clipped.status, "cull": cull,
              "pieces": piece_reports, "covers": bool(covering),
              "culled": any(p["dropped"] in ("culled", "culled in the draw module") and "but culled" in p.get("decision", "")
                            for p in piece_reports)}
    if covering:
        report["depth"] = _floats(covering[0][2])
    return report, clipped, pieces, covering


def _stored_text(value, setup) -> str:
    return repr(float(value)) if setup.bits is None else f"code {int(value)}"


# --------------------------------------------------------------------------- the explanation


@quiet_float_errors  # huge vertices overflow to inf: explained as numbers, without numpy's warnings
def explain_pixel(scene_or_mesh, pixel, camera=None, size=None, shading=None, model=None, cull=None,
                  background=None, light=None, material=None, gl: bool = False, depth_format=None,
                  depth_mode=None, precision=None, gl_mode: str = DEFAULT_GL_MODE) -> dict:
    """Explain pixel (x, y) = (column, row from the top), as ``fb.color[y, x]`` of the render
    of a Scene (``scene_or_mesh``; the other arguments override its values), of a Mesh or of a
    list of softraster Objects, with :func:`softraster.render`'s arguments. ``gl``: also render
    with OpenGL and compare there, in the input mode ``gl_mode``: "shared" (default, as softraster
    compare: GL draws softraster's clip coordinates, so coverage and depth agree to the bit) or
    "full" (GL's vertex shader transforms the mesh: depth within about an ulp). ``precision``:
    the lit shadings' type, "float32" or "float64".

    Returns a dict with the keys of docs/explain.md: pixel, window_pixel, size, shading, cull,
    depth_format, depth_mode, triangle_id, object_id, depth, depth_code, color, color_8bit, bary,
    reason, candidates, depth_test, vertices, clipping, culling, edges, barycentrics, depth_codes,
    lighting, (gl).
    """
    gl = checked_flag("gl", gl)  # a string "no" would be true
    gl_mode = check_gl_mode(gl_mode, "gl_mode")
    args = _render_arguments(scene_or_mesh, camera, size, shading, model, cull, background, light, material,
                             depth_format, depth_mode, precision)
    camera, size, shading, cull, setup = args["camera"], args["size"], args["shading"], args["cull"], args["setup"]
    width, height = size
    x, y = validate_pixel(pixel, size)
    column, row = x, height - 1 - y                                  # window pixel, row from the bottom
    background_rgba = background_color(args["background"])
    lights, material = resolve_lighting(args["light"], args["material"])
    viewport_fma = not uses_geometry_stage(shading)
    frame = _Frame(args, lights, material)

    report = {"format": FORMAT_VERSION, "pixel": [x, y], "window_pixel": [column, row], "size": [width, height],
              "shading": shading, "precision": args["precision"], "cull": cull, "depth_format": setup.format,
              "depth_mode": setup.mode,
              "objects": len(frame.objects),
              "pixel_centre": [column + PIXEL_CENTER, row + PIXEL_CENTER],
              "pixel_centre_fixed": [column << SUBPIXEL_BITS, row << SUBPIXEL_BITS]}

    # candidates, then each explained with the reference stages
    candidates = find_candidates(frame.clip, frame.faces, size, column, row, viewport_fma, setup.clip_range)
    candidate_reports, fragments, triangles_of = [], [], {}
    for face in candidates.tolist():
        entry, clipped, pieces, covering = _candidate(face, frame, size, viewport_fma, column, row)
        candidate_reports.append(entry)
        triangles_of[face] = (clipped, pieces)
        fragments += [(face, index, triangle, depth) for index, triangle, depth in covering]
    report["candidates"] = candidate_reports

    # the depth test, in draw order (face order, then piece order), on the values the buffer stores
    clear = stored_value(np.array([setup.clear_depth], np.float32), setup)[0]
    held_stored, held_index, held, held_depth = clear, -1, None, None
    less = setup.function == "less"
    tests = []
    for draw, (face, piece, triangle, depth) in enumerate(fragments):
        stored = stored_value(np.atleast_1d(depth), setup)[0]
        passes = bool(wins_depth_test(depth, draw, held_stored, held_index, setup)[0])
        tie = bool(stored == held_stored) and not np.isnan(depth)
        owner, local = frame.local(face)
        if np.isnan(depth):
            why = "NaN depth fails the depth test"
        elif passes:
            why = f"{_stored_text(stored, setup)} {'<' if less else '>'} {_stored_text(held_stored, setup)}"
        elif tie and held is not None:
            why = "equal stored depth: the earlier triangle keeps the pixel"
        elif tie:
            why = f"the clear value {_stored_text(clear, setup)} is not {'<' if less else '>'} itself"
        else:
            why = f"{_stored_text(stored, setup)} {'>=' if less else '<='} {_stored_text(held_stored, setup)}"
        tests.append({"face": local, "object": owner, "piece": piece, "depth": _floats(depth), "depth_bits": _bits32(depth),
                      "stored": _floats(stored) if setup.bits is None else int(stored),
                      "against": None if held is None else {"face": frame.local(held[0])[1], "object": frame.local(held[0])[0],
                                                            "piece": held[1]},
                      "against_stored": _floats(held_stored) if setup.bits is None else int(held_stored),
                      "against_depth": _floats(stored_as_depth(np.atleast_1d(held_stored), setup)[0]),
                      "passes": passes, "tie": tie, "why": why})
        if passes:
            held_stored, held_index, held, held_depth = stored, draw, (face, piece, triangle), stored_depth(depth)
    report["depth_test"] = tests

    if held is None:
        report.update(_empty_pixel(report, candidate_reports, fragments, frame, size, column, row, viewport_fma,
                                   background_rgba))
    else:
        report.update(_winner(held, held_depth, held_stored, triangles_of, frame, camera, size, shading, column, row))
    if gl:
        report["gl"] = _gl_pixel(args, x, y, report, gl_mode)
    return report


def _empty_pixel(report, candidate_reports, fragments, frame: _Frame, size, column, row, viewport_fma, background) -> dict:
    away = faces_clipped_away(frame.clip, frame.faces, size, column, row, viewport_fma, frame.setup.clip_range)
    for item in away:                                                # faces as the framebuffer numbers them
        item["object"], item["face"] = frame.local(item["face"])
    culled = [c["face"] for c in candidate_reports if c["culled"]]
    clipped_away = "clipped away: " + ", ".join(f"face {a['face']} (outside {', '.join(a['outside'])})" for a in away)
    if fragments:
        reason = "every fragment failed the depth test"
    elif culled:
        reason = ("culled: " + ", ".join(f"face {f}" for f in culled) + " would cover the centre"
                  + (f"; and {clipped_away}" if away else ""))
    elif away:
        reason = clipped_away
    elif candidate_reports:
        reason = "outside the edges of every candidate triangle"
    else:
        reason = "no triangle's box holds the pixel centre"
    setup = frame.setup
    return {"triangle_id": -1, "object_id": -1, "depth": float(setup.clear_depth),
            "depth_code": None if setup.bits is None else (0 if setup.reversed else setup.top_code),
            "color": _floats(background), "color_8bit": to_unorm8(background).tolist(),
            "bary": [0.0, 0.0, 0.0], "reason": reason, "vertices": None,
            "clipping": {"clipped_away": away} if away else None, "culling": None, "edges": None,
            "barycentrics": None, "depth_codes": None, "lighting": None}


def _winner(held, depth, stored, triangles_of, frame: _Frame, camera, size, shading, column, row) -> dict:
    """The winner's derivation. depth: its fragment depth, clamped to [0, 1] as the depth test
    took it (gl_FragCoord.z, what shaders read, is recomputed unclamped here); stored: what the
    buffer holds (the float32 depth, or the unorm code)."""
    draw_face, piece, triangle = held
    clipped, pieces = triangles_of[draw_face]
    owner, face = frame.local(draw_face)
    setup, obj, scene = frame.setup, frame.objects[owner], frame.scenes[owner]
    ids = obj.mesh.faces[face]
    coords = vertex_coordinates(obj.mesh, camera, size, obj.model, ids, frame.parts[owner])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        window = viewport_transform(coords["clip"], size, fused=not uses_geometry_stage(shading),
                                    clip_range=setup.clip_range)
    usable = usable_corners(window)
    fixed = snap(np.where(usable[:, None], window[:, :2], np.float32(0)))
    z_scale, z_offset = depth_viewport(setup.clip_range)
    matrices = {"model": _nested(obj.model + 0.0), "view": _nested(camera.view_matrix() + 0.0),  # (+ 0.0: no -0)
                "projection": _nested(setup.projection_matrix(camera, size[0] / size[1]) + 0.0),
                "viewport": f"x_w = x_ndc * {size[0] / 2:g} + {size[0] / 2:g}, y_w = y_ndc * {size[1] / 2:g} + "
                            f"{size[1] / 2:g}, z_w = z_ndc * {z_scale:g} + {z_offset:g} (float32, W x H = {size[0]} x "
                            f"{size[1]}: "
                            + ("two roundings, a multiply then an add, for every corner: the program has a geometry "
                               "shader)" if uses_geometry_stage(shading) else
                               "one fused rounding, fma, for the mesh's corners; two for the corners the clipper "
                               "makes)")}
    vertex_report = {"ids": ids.tolist(), "matrices": matrices, **{k: _nested(v) for k, v in coords.items()},
                     "window": _nested(window), "fixed": [[int(a), int(b)] if ok else None for (a, b), ok in zip(fixed, usable)],
                     "note": None if clipped.status == "inside" else
                     "the face was clipped: its corners outside the volume are not drawn (and one with w <= 0, "
                     "behind the eye, has no NDC, window or fixed-point values that mean anything); the covering "
                     "piece's corners are below"}
    covering = {"clip": _nested(triangle.clip), "window": _nested(triangle.window), "fixed": triangle.fixed.tolist(),
                "weights": _nested(triangle.weights), "fused_viewport": [bool(f) for f in triangle.fused]}
    clipping = {"status": clipped.status, "outcodes": list(clipped.codes),
                "outside": [_plane_names(c, setup.clip_range) for c in clipped.codes],
                "cuts": [{"plane": cut.plane, "name": cut.name, "corners_before": cut.corners_before,
                          "corners_after": cut.corners_after,
                          "new_vertices": [{"edge": v["edge"], "base": v["base"], "distances": v["distances"], "t": v["t"],
                                            "position": _floats(v["position"]), "weights": _floats(v["weights"])}
                                           for v in cut.new_vertices]} for cut in clipped.cuts],
                "pieces": [{"piece": n, "clip": _nested(p.clip), "dropped": p.dropped} for n, p in enumerate(pieces)],
                "covering_piece": piece, "covering": covering}
    twice = bool(frame.in_pipeline[draw_face]) and frame.face_cull(draw_face) != "none"  # llvmpipe's draw module too
    culling = {"signed_area": triangle.area, "orientation": "counter-clockwise" if triangle.orientation > 0 else "clockwise",
               "front_facing": triangle.front_facing, "decision": "kept",
               "draw_module_area": float(draw_pipeline_area(triangle.window[None])[0]) if twice else None}
    edge_list = _edge_report(triangle, column, row)

    # barycentrics, each with the numbers of its formula (Python floats: the IEEE doubles numpy computes)
    bary = barycentrics(triangle, column, row)
    ox, oy = (float(value) for value in bary["origin"])
    dx, dy = (column + PIXEL_CENTER) - ox, (row + PIXEL_CENTER) - oy  # exact

    def evaluated(planes) -> list[float]:  # plane_barycentrics' q_k = (c_k + dx_k dx) + dy_k dy
        return [(float(planes[k][0]) + float(planes[k][1]) * dx) + float(planes[k][2]) * dy for k in range(3)]

    edges, weighted = evaluated(bary["edge"]), evaluated(bary["perspective_planes"])
    total, wsum = (edges[0] + edges[1]) + edges[2], (weighted[0] + weighted[1]) + weighted[2]
    barys = {
        "origin": [ox, oy], "offset": [dx, dy], "edge_planes": _nested(bary["edge"]),
        "perspective_planes": _nested(bary["perspective_planes"]),
        "screen": _floats(bary["screen"]), "sub_areas": edges, "area": total,
        "edge_formula": [f"E{k}(p) = area2(p, v{(k + 1) % 3}, v{(k + 2) % 3}) = E{k}(o) + dE/dx (x - o.x) + dE/dy (y - o.y) = "
                         f"{float(bary['edge'][k][0])!r} + {float(bary['edge'][k][1])!r} * {dx!r} + "
                         f"{float(bary['edge'][k][2])!r} * {dy!r} = {edges[k]!r}" for k in range(3)],
        "screen_formula": [f"b{k} = E{k} / sum = {edges[k]!r} * (1 / {total!r}) = {float(bary['screen'][k])!r}"
                           for k in range(3)],
        "inv_w": _floats(triangle.inv_w), "weighted": weighted, "perspective": _floats(bary["perspective"]),
        "weighted_formula": [f"q{k} = E{k}(p) / w{k} = {float(bary['perspective_planes'][k][0])!r} + "
                             f"{float(bary['perspective_planes'][k][1])!r} * {dx!r} + {float(bary['perspective_planes'][k][2])!r} * {dy!r}"
                             f" = {weighted[k]!r}" for k in range(3)],
        "perspective_formula": [f"lambda{k} = q{k} / sum = {weighted[k]!r} * (1 / {wsum!r}) = {float(bary['perspective'][k])!r}"
                                for k in range(3)],
        "face": _floats(bary["face"]),
        "face_formula": None if not triangle.piece else
        [f"bary{v} = " + " + ".join(f"{float(bary['perspective'][k])!r} * {float(triangle.weights[k, v])!r}" for k in range(3))
         + f" = {float(bary['face'][v])!r}" for v in range(3)],
    }
    plane = triangle.plane
    frag_z = fragcoord(triangle, column, row)  # gl_FragCoord.z: what the shaders read (depth: clamped to [0, 1])
    clamp_note = "" if frag_z == depth or np.isnan(frag_z) else (
        f"; the depth test and the buffer take it clamped to [0, 1]: {float(depth)!r} (the depth programs show "
        f"gl_FragCoord.z itself, {float(frag_z)!r})")
    with np.errstate(divide="ignore"):
        z_eye = eye_distance(np.float64(depth), camera.near, camera.far, setup.mode)
    buffer_depth = stored_as_depth(np.atleast_1d(stored), setup)[0]      # what fb.depth holds
    depth_codes = {
        "plane": _floats(plane), "formula": f"z = fma(dzdy, j, fma(dzdx, i, a0)) = fma({float(plane[2])!r}, {row}, "
                                             f"fma({float(plane[1])!r}, {column}, {float(plane[0])!r})) = {float(frag_z)!r}"
                                             + clamp_note,
        "window_depth": _floats(depth), "fragcoord_z": _floats(frag_z), "float32_bits": _bits32(depth),
        "buffer": {"format": setup.format, "mode": setup.mode, "test": setup.function,
                   "stored": _floats(stored) if setup.bits is None else int(stored), "depth": _floats(buffer_depth)},
        "z_eye": _floats(z_eye), "far": float(camera.far), "z_prime": _floats(z_eye / camera.far),
        "unorm16": int(encode(np.float64(depth), "unorm16")), "unorm24": int(encode(np.float64(depth), "unorm24")),
        "unorm24_float32_arithmetic": int(encode(np.float64(depth), "unorm24", "float32")),
        "float32": _bits32(encode(np.float64(depth), "float32")),
    }
    with np.errstate(under="ignore", over="ignore", invalid="ignore"):  # as the engine's shaders
        color = shade(shading, face, bary["face"], frag_z, scene)
        lighting = _lighting(shading, face, bary["face"], frag_z, scene, color)
    return {"triangle_id": face, "object_id": owner, "depth": _floats(buffer_depth),
            "depth_code": None if setup.bits is None else int(stored),
            "color": _floats(color), "color_8bit": to_unorm8(color).tolist(),
            "bary": _floats(bary["face"].astype(np.float32)), "reason": "covered", "vertices": vertex_report,
            "clipping": clipping, "culling": culling, "edges": edge_list, "barycentrics": barys,
            "depth_codes": depth_codes, "lighting": lighting}


def _terms_json(terms: dict) -> dict:
    return {"N": _floats(terms["N"]), "V": _floats(terms["V"]), "ambient": _floats(terms["ambient"]),
            "degenerate_normal": terms["degenerate_normal"], "color": _floats(terms["color"]),
            "lights": [{k: (_floats(v) if isinstance(v, (np.ndarray, float)) else v) for k, v in light.items()}
                       for light in terms["lights"]]}


def _lighting(shading, face, bary, depth, scene: Lighting, color) -> dict:
    camera = scene.camera
    result = {"shading": shading, "color": _floats(color), "color_8bit": to_unorm8(color).tolist()}
    if shading == "depth":
        result["formula"] = f"gray = gl_FragCoord.z = {float(depth)!r}"
    elif shading == "linear_depth":
        with np.errstate(divide="ignore"):
            z_e = eye_distance(np.asarray([depth], scene.dtype), camera.near, camera.far, scene.depth_mode)[0]
        result["formula"] = (f"gray = z_e / far = {float(z_e)!r} / {camera.far!r} = "
                             f"{float(z_e / scene.dtype(camera.far))!r} (in {np.dtype(scene.dtype).name}; z_e of "
                             f"the {scene.depth_mode} depth mapping)")
    if shading in LIT_SHADINGS:  # the constants of the equations, to check each term by hand
        material = scene.material
        result["material"] = {"ambient": _floats(np.broadcast_to(np.asarray(material.ambient, float), 3)),
                              "diffuse": _floats(np.broadcast_to(np.asarray(material.diffuse, float), 3)),
                              "specular": _floats(np.broadcast_to(np.asarray(material.specular, float), 3)),
                              "shininess": float(material.shininess), "model": material.model}
        result["eye"] = _floats(np.asarray(camera.eye, float))
    if shading in ("phong", "flat"):
        position, normal = shading_point(shading, face, bary, scene)
        result.update(position=_floats(position), normal=_floats(normal),
                      where="the interpolated world position and normal" if shading == "phong" else
                      "the face's centroid and its normal cross(b - a, c - a)",
                      terms=_terms_json(lighting_terms(position, normal, camera.eye, scene.lights, scene.material,
                                                       scene.dtype)))
    elif shading == "gouraud":
        ids = scene.mesh.faces[face]
        result["vertices"] = [_terms_json(lighting_terms(scene.vertices.world_position[v], scene.vertices.world_normal[v],
                                                         camera.eye, scene.lights, scene.material, scene.dtype))
                              for v in ids]
        weights = np.asarray(bary, dtype=scene.dtype)  # the barycentrics as the precision rounds them
        result["formula"] = "colour = " + " + ".join(f"{float(weights[k])!r} * colour(v{k})" for k in range(3))
    elif shading == "normals":
        normal = interpolated(scene.vertices.world_normal, scene.mesh, face, bary, scene.dtype)[0]
        result.update(normal=_floats(normal), formula="colour = normalize(N) * 0.5 + 0.5")
    return result


#: What each GL input mode means, as the text report says it.
GL_MODE_WORDS = {"shared": "GL drew softraster's clip coordinates", "full": "GL's vertex shader transformed the mesh"}


def _gl_pixel(args: dict, x: int, y: int, report: dict, mode: str) -> dict:
    """GL's id, depth and colour at the pixel (the whole frame rendered by OpenGL in input
    ``mode``), and the differences."""
    framebuffer = render(args["mesh"], args["camera"], args["size"], args["shading"], args["model"], args["cull"],
                         args["background"], args["light"], args["material"], backend="gl", gl_mode=mode,
                         depth_format=args["depth_format"], depth_mode=args["depth_mode"])
    depth, color = framebuffer.depth[y, x], framebuffer.color[y, x]
    ours_depth = np.float32(report["depth"] if report["depth"] is not None else np.nan)
    bary = framebuffer.bary[y, x]  # GL's own barycentrics (its interpolated corner weights) and gl_FragCoord.z
    fragcoord = framebuffer.info.get("fragcoord_z")
    ours_fragcoord = (report.get("depth_codes") or {}).get("fragcoord_z")
    return {"renderer": framebuffer.info.get("renderer"), "mode": mode,
            "bary": _floats(bary), "bary_difference": _floats(bary.astype(np.float64) - np.asarray(report["bary"], np.float64)),
            "fragcoord_z": None if fragcoord is None else _floats(fragcoord[y, x]),
            "fragcoord_z_difference": None if fragcoord is None or ours_fragcoord is None else
            _floats(np.float64(fragcoord[y, x]) - np.float64(ours_fragcoord)),
            "triangle_id": int(framebuffer.triangle_id[y, x]),
            "depth": _floats(depth), "color": _floats(color), "color_8bit": to_unorm8(color).tolist(),
            "object_id": int(framebuffer.object_id[y, x]) if getattr(framebuffer, "object_id", None) is not None else None,
            "same_triangle": int(framebuffer.triangle_id[y, x]) == report["triangle_id"],
            "depth_difference": _floats(np.float64(depth) - np.float64(ours_depth)),
            "color_difference": _floats(color.astype(np.float64) - np.asarray(report["color"], dtype=np.float64))}


# --------------------------------------------------------------------------- output


def to_json(report: dict) -> str:
    """The report as JSON (keys of docs/explain.md)."""
    return json.dumps(report, indent=2, allow_nan=False, default=_json_default)


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return _floats(value)
    if isinstance(value, np.bool_):
        return bool(value)
    raise TypeError(type(value).__name__)


def _vec(values, digits: int | None = 9) -> str:
    """A vector as text: each number to ``digits`` significant digits (9: float32's), or with
    ``digits=None`` in the shortest form that reads back as the same float64 (``repr``)."""
    if values is None:
        return "-"
    return "(" + ", ".join(_number(v, digits) for v in values) + ")"


def _number(value, digits: int | None = 9) -> str:
    """One number of :func:`_vec`."""
    if value is None:
        return "nan"
    return repr(float(value)) if digits is None else f"{value:.{digits}g}"


def format_report(report: dict) -> str:
    """The derivation as text, in pipeline order. report: :func:`explain_pixel`'s dict
    (ParameterError for anything else)."""
    if not isinstance(report, dict) or not {"pixel", "window_pixel", "size", "shading", "triangle_id"} <= set(report):
        raise ParameterError("report", "the dict explain_pixel returns",
                             type(report).__name__ if not isinstance(report, dict) else f"a dict of keys {sorted(report)[:8]}")
    x, y = report["pixel"]
    i, j = report["window_pixel"]
    lines = [f"pixel ({x}, {y}) = fb.color[{y}, {x}]: window pixel i = {i}, j = {j} (from the bottom), "
             f"centre ({report['pixel_centre'][0]}, {report['pixel_centre'][1]}) at fixed "
             f"{tuple(report['pixel_centre_fixed'])} = (256 i, 256 j) (snapping takes the half pixel off: "
             f"X = rint((x - 0.5) 256)); {report['size'][0]}x{report['size'][1]}, shading {report['shading']}"
             + (f" in {report['precision']}" if report.get("precision") and report["shading"] in PRECISION_SHADINGS else "")
             + f", cull {report['cull']}, "
             f"depth buffer {report['depth_format']} {report['depth_mode']}"
             + (f", {report['objects']} objects" if report["objects"] > 1 else ""),
             f"result: triangle_id {report['triangle_id']}"
             + (f" of object {report['object_id']}" if report["objects"] > 1 else "")
             + f", depth {report['depth']!r}" + (f" (code {report['depth_code']})" if report["depth_code"] is not None else "")
             + f", colour {_vec(report['color'])} "
             f"= 8-bit {tuple(report['color_8bit'])}: {report['reason']}", ""]
    lines.append(f"1. candidates (triangles whose pixel box holds the centre): {len(report['candidates'])}")
    for candidate in report["candidates"]:
        owner = f" of object {candidate['object']}" if report["objects"] > 1 else ""
        lines.append(f"   face {candidate['face']}{owner} ({candidate['clip_status']}, cull {candidate['cull']})")
        for piece in candidate["pieces"]:
            lines.append(f"     piece {piece['piece']}: box {tuple(piece['box'])}, area {piece['area']}, "
                         f"{'front' if piece['front_facing'] else 'back'} facing: {piece['decision']}"
                         + (f", depth {piece['depth']!r}" if "depth" in piece else ""))
            px, py = report["pixel_centre_fixed"]
            for edge in piece.get("edges", []) if piece["box_holds"] else []:
                lines.append(f"       E{edge['edge']} = dx (py - ay) - dy (px - ax) = {edge['dx']} * ({py} - {edge['a'][1]}) - "
                             f"({edge['dy']}) * ({px} - {edge['a'][0]}) = {edge['value']}; {edge['kind']} edge, inclusive "
                             f"{int(edge['inclusive'])}: E + inclusive {'> 0, pass' if edge['passes'] else '<= 0, FAIL'}")
    lines.append("")
    lines.append(f"2. depth test ({'GL_LESS' if report['depth_mode'] == 'standard' else 'GL_GREATER'} on the stored "
                 f"{report['depth_format']} values, draw order; the buffer starts at "
                 f"{0.0 if report['depth_mode'] != 'standard' else 1.0})")
    if not report["depth_test"]:
        lines.append("   no fragment")
    for test in report["depth_test"]:
        several = report["objects"] > 1
        against = "the cleared buffer" if test["against"] is None else (
            f"face {test['against']['face']}" + (f" of object {test['against']['object']}" if several else ""))
        stored = "" if report["depth_format"] == "float32" else f", code {test['stored']}"
        lines.append(f"   face {test['face']}" + (f" of object {test['object']}" if several else "") + f" piece {test['piece']}: depth {test['depth']!r} ({test['depth_bits']}{stored}) "
                     f"against {against} ({test['against_stored']!r}): {'passes' if test['passes'] else 'fails'} "
                     f"({test['why']})")
    if report["triangle_id"] < 0:
        lines += ["", f"empty: {report['reason']}; triangle_id -1, the background colour"]
        return "\n".join(lines + _gl_lines(report))
    vertices = report["vertices"]
    lines += ["", f"3. the winner, face {report['triangle_id']}" + (f" of object {report['object_id']}" if report["objects"] > 1 else "")
              + f": vertices {vertices['ids']}"]
    matrices = vertices["matrices"]
    for name, letter, between in (("model", "M", "object -> world"), ("view", "V", "world -> eye"),
                                  ("projection", "P", "eye -> clip")):
        rows = "; ".join(" ".join(_number(v, 7) for v in row) for row in matrices[name])
        lines.append(f"   {letter} ({name}, {between}) = [{rows}]")
    lines.append(f"   viewport (ndc -> window): {matrices['viewport']}")
    for name in ("object", "world", "eye", "clip", "ndc", "window"):
        lines.append(f"   {name:7s}" + "  ".join(_vec(v, 7) for v in vertices[name]))
    lines.append("   fixed  " + "  ".join(str(tuple(v)) if v else "-" for v in vertices["fixed"]))
    if vertices["note"]:
        lines.append(f"   ({vertices['note']})")
    clipping = report["clipping"]
    lines.append(f"4. clipping: {clipping['status']}; corners outside: {clipping['outside']}")
    for cut in clipping["cuts"]:
        lines.append(f"   plane {cut['name']}: {cut['corners_before']} -> {cut['corners_after']} corners")
        for new in cut["new_vertices"]:
            lines.append(f"     edge {new['edge'][0]}->{new['edge'][1]}: distances {tuple(new['distances'])}, base corner "
                         f"{new['base']}, t = {new['t']!r}: new vertex {_vec(new['position'], 7)}, weights {_vec(new['weights'], 7)}")
    covering = clipping["covering"]
    lines.append(f"   covering piece {clipping['covering_piece']} of {len(clipping['pieces'])}: clip "
                 + "  ".join(_vec(v, 7) for v in covering["clip"]))
    lines.append("   window " + "  ".join(_vec(v, 9) for v in covering["window"]) + "  fixed "
                 + "  ".join(str(tuple(v)) for v in covering["fixed"]))
    culling = report["culling"]
    lines.append(f"5. culling: signed area {culling['signed_area']} (fixed units^2, doubled): {culling['orientation']}, "
                 f"{'front' if culling['front_facing'] else 'back'} facing, cull {report['cull']}: kept")
    if culling.get("draw_module_area") is not None:
        lines.append(f"   a face of its batch of the draw is clipped, so llvmpipe's draw module culled it first, on the "
                     f"float32 area of the unsnapped corners: {culling['draw_module_area']!r} (doubled, pixels^2): kept")
    lines.append("6. edges at the centre, of the snapped corners (integers, 1/256 pixel squared; they decide coverage): "
                 + "; ".join(f"E{e['edge']} = {e['value']} ({e['kind']}, inclusive {int(e['inclusive'])})"
                             for e in report["edges"]))
    barys = report["barycentrics"]
    lines.append(f"7. barycentrics, of the unsnapped window corners (float64, pixels squared; they weigh the attributes, "
                 f"not coverage): the edge functions E_k(p) as planes about o = ({barys['origin'][0]!r}, "
                 f"{barys['origin'][1]!r}), p - o = ({barys['offset'][0]!r}, {barys['offset'][1]!r})")
    outside = [k for k, area in enumerate(barys["sub_areas"]) if area * barys["area"] < 0]  # against the face's sign
    if outside:  # covered by the snapped corners, outside by the unsnapped ones
        lines.append("   snapping decided this pixel: the unsnapped centre lies outside edge "
                     + ", ".join(f"E{k} ({barys['sub_areas'][k]!r})" for k in outside)
                     + "; the snapped corners put it on or inside the triangle, so its barycentrics have a negative one")
    lines += [f"   {f}" for f in barys["edge_formula"] + barys["screen_formula"] + barys["weighted_formula"]
              + barys["perspective_formula"] + (barys["face_formula"] or [])]
    codes = report["depth_codes"]
    lines.append(f"8. depth: {codes['formula']}")
    buffer = codes["buffer"]
    lines.append(f"   the {buffer['format']} buffer ({buffer['mode']}, GL_{buffer['test'].upper()}) holds {buffer['stored']!r}, "
                 f"fb.depth = {buffer['depth']!r}")
    lines.append(f"   this window depth would be stored as unorm16 {codes['unorm16']}, "
                 f"unorm24 {codes['unorm24']} (llvmpipe's float32 product: {codes['unorm24_float32_arithmetic']}), "
                 f"float32 {codes['float32']}")
    lines.append(f"   eye depth z_e = {codes['z_eye']!r} (linearized), Z' = z_e / far = {codes['z_eye']!r} / {codes['far']!r} "
                 f"= {codes['z_prime']!r} (what the Z'-buffer shows)")
    lighting = report["lighting"]
    d = None if report.get("precision") == "float64" else 9  # the shading's type: float64's shortest, float32's 9
    lines.append(f"9. shading ({lighting['shading']})")
    if "material" in lighting:
        m = lighting["material"]
        cosine = "max(R.V, 0)" if m["model"] == "phong" else "max(N.H, 0)"
        lines.append(f"   material (reflection model {m['model']}): k_a = {_vec(m['ambient'])}, k_d = {_vec(m['diffuse'])}, k_s = "
                     f"{_vec(m['specular'])}, n = {m['shininess']!r}: I_d = max(N.L, 0) k_d, I_s = {cosine}^n k_s; "
                     f"eye {_vec(lighting['eye'])}")
    if "formula" in lighting:
        lines.append(f"   {lighting['formula']}")
    if "position" in lighting:
        lines.append(f"   at {lighting['where']}: P = {_vec(lighting['position'], d)}, normal {_vec(lighting['normal'], d)}")
    for label, terms in ([("", lighting["terms"])] if "terms" in lighting else
                         [(f"vertex {k}: ", t) for k, t in enumerate(lighting.get("vertices", []))]):
        lines.append(f"   {label}N = {_vec(terms['N'], d)}, V = {_vec(terms['V'], d)}, ambient k_a = {_vec(terms['ambient'], d)}")
        for n, light in enumerate(terms["lights"]):
            mirror = "R" if "R" in light else "H"
            cosine = "R.V" if "R.V" in light else "N.H"
            lines.append(f"   {label}light {n} at {_vec(light['position'], d)}: L = {_vec(light['L'], d)}, {mirror} = {_vec(light[mirror], d)}, "
                         f"N.L = {_number(light['N.L'], d)}, {cosine} = {_number(light[cosine], d)}, "
                         f"diffuse {_vec(light['diffuse'], d)}, "
                         f"specular {_vec(light['specular'], d)}")
        lines.append(f"   {label}colour = k_a + sum c (I_d + I_s) = {_vec(terms['color'], d)}")
    clamped = any(not 0.0 <= c <= 1.0 for c in report["color"])  # (NaN too)
    lines.append(f"   final colour {_vec(report['color'])} (float32), 8-bit {tuple(report['color_8bit'])}"
                 + (" (each channel clamped to [0, 1] first, as GL's unorm8 conversion)" if clamped else ""))
    return "\n".join(lines + _gl_lines(report))


def _gl_lines(report: dict) -> list[str]:
    """format_report's lines of the GL comparison (``--gl``), for a covered pixel or an empty one."""
    if "gl" not in report:
        return []
    lines, gl = [], report["gl"]
    how = GL_MODE_WORDS[gl["mode"]]
    lines += ["", f"OpenGL ({gl['renderer']}; {gl['mode']} mode: {how}): triangle_id {gl['triangle_id']}, "
              f"depth {gl['depth']!r}, colour "
              f"{_vec(gl['color'])}, 8-bit {tuple(gl['color_8bit'])}; same triangle: {gl['same_triangle']}, "
              f"depth difference {gl['depth_difference']!r}, colour difference {_vec(gl['color_difference'], 3)}"]
    if gl["same_triangle"] and report["triangle_id"] >= 0:  # the intermediate values GL hands back too
        lines.append(f"   GL's barycentrics {_vec(gl['bary'])} (ours {_vec(report['bary'])}: difference "
                     f"{_vec(gl['bary_difference'], 3)}), its gl_FragCoord.z {gl['fragcoord_z']!r} (difference "
                     f"{gl['fragcoord_z_difference']!r}): GL's float32 attribute planes against softraster's "
                     f"float64 ones; " + ("the depth plane is the same (the same clip coordinates)" if gl["mode"] == "shared"
                                          else "GL's own vertex transform rounds the corners, so its planes, apart"))
    return lines
