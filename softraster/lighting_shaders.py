"""Lit shading models (thin wrappers of :mod:`softraster.lighting`) and the normals view.

* ``"gouraud"``: lighting per *vertex* in world space, colours interpolated perspective-correct
  (GLSL ``smooth``). GLSL twin: gl/shaders/gouraud.vert.
* ``"phong"``: world position and normal interpolated perspective-correct, the normal
  renormalised, lighting per pixel. GLSL twin: gl/shaders/phong.frag.
* ``"flat"``: one colour per face, as the report's geometry shader: face normal
  normalize(cross(b - a, c - a)) of the world-space corners, lit at the centroid (a + b + c) / 3;
  pieces of a clipped face keep the face's colour. GLSL twin: gl/shaders/flat.geom.
* ``"normals"``: normalize(interpolated world normal) * 0.5 + 0.5. GLSL twin: gl/shaders/normals.frag.

Zero-length normals give the ambient colour (never NaN); they are counted in a warning.

Precision (``RenderSettings.precision``, :attr:`ShadingContext.dtype`): the interpolated attributes
and the lighting are computed in float32, as GLSL's ``float`` (the default), or in float64 (to
check the report's equations): the corner values are rounded to that type once per render, the
barycentrics (float64, the framebuffer's) once per fragment; docs/equations.md states both
tolerances against OpenGL.

Reference twin (one pixel at a time, the same lighting functions): ``softraster/reference/shading.py``.
"""

from __future__ import annotations

import numpy as np

from .fragments import Fragments, pixel_items
from .lighting import (Material, PointLight, checked_lights, checked_material, normalize_in_place, phong_lighting,
                       phong_lighting_components, quiet_float_errors)
from .shading import ShadingContext, register_shader
from .triangle_setup import at_corners


def resolve_lighting(light, material) -> tuple[tuple[PointLight, ...], Material]:
    """Defaults and checks: light None -> (PointLight(),), a PointLight -> (light,), a list -> tuple."""
    lights = (PointLight(),) if light is None else checked_lights("light", light)
    return lights, Material() if material is None else checked_material("material", material)


def _faces_by_corner(context: ShadingContext) -> np.ndarray:
    """(3, F) int64: the mesh's faces, corner-major (row k = corner k of every face), once per render."""
    return context.cached("faces_by_corner", lambda: np.ascontiguousarray(context.mesh.faces.T))


def _face_corners(context: ShadingContext, per_vertex: np.ndarray) -> np.ndarray:
    """(F, 3, C) of the context's type: the per-vertex values (V, C) at the corners of every face."""
    return at_corners(np.asarray(per_vertex, dtype=context.dtype), _faces_by_corner(context))


#: Meshes of at most this many faces get per-face tables of corner values (one gather per fragment
#: from the face index); bigger ones gather the corners' vertex indices first, then their values
#: from a per-vertex table (a table of F rows would cost more to make than it saves).
FACE_TABLE_FACES = 1 << 16


def _corner_table(context: ShadingContext, name: str, per_vertex: tuple) -> np.ndarray:
    """The rows of the per-vertex arrays ``per_vertex`` (each (V, C); R = the sum of their C) in
    the context's type (:attr:`ShadingContext.dtype`), made once per render (``context.cache[name]``):
    (R, 3, F), row r of corner k of every face, for meshes of at most :data:`FACE_TABLE_FACES`
    faces, else (R, V)."""
    def make() -> np.ndarray:
        table = np.ascontiguousarray(np.concatenate([np.asarray(v, context.dtype).T for v in per_vertex]))  # (R, V)
        if context.mesh.faces.shape[0] <= FACE_TABLE_FACES:
            table = np.ascontiguousarray(np.take(table, _faces_by_corner(context), axis=1))  # (R, 3, F)
        return table

    return context.cached(name, make)


def _interpolated(fragments: Fragments, context: ShadingContext, name: str, per_vertex: tuple,
                  part: slice = slice(None), bary: np.ndarray | None = None) -> np.ndarray:
    """(R, M) of the context's type: the per-vertex arrays ``per_vertex`` interpolated at the
    fragments ``part`` (M of them), row by row: the numbers of
    :func:`softraster.interpolate.interpolate_attribute` (with ``dtype=context.dtype``) of the
    fragment's corner values, ``(b_0 v_0 + b_1 v_1) + b_2 v_2``, each corner's values gathered
    from :func:`_corner_table` into one scratch row (no (M, 3, C) array)."""
    table = _corner_table(context, name, per_vertex)
    face = fragments.face[part]
    bary = (shading_barycentrics(fragments, context) if bary is None else bary)[part]
    if table.ndim == 3:  # per face: gather by the face index
        sources, index = (lambda r, k: table[r, k]), (face, face, face)
    else:  # per vertex: the corners' vertex indices first
        corners = np.take(_faces_by_corner(context), face, axis=1)
        sources, index = (lambda r, k: table[r]), tuple(corners)
    result = np.empty((table.shape[0], face.size), table.dtype)
    term = np.empty(face.size, table.dtype)
    for r in range(table.shape[0]):
        np.take(sources(r, 0), index[0], out=result[r], mode="clip")  # indices are valid: no bounds copy
        result[r] *= bary[:, 0]
        for k in (1, 2):
            np.take(sources(r, k), index[k], out=term, mode="clip")
            term *= bary[:, k]
            result[r] += term
    return result


def shading_barycentrics(fragments: Fragments, context: ShadingContext) -> np.ndarray:
    """(N, 3) of the context's type, component-major: the fragments' barycentrics (float64) as the
    attributes are interpolated with them (float32: each rounded once, as GL's varyings)."""
    if context.dtype == np.float64:
        return fragments.bary
    return fragments.bary.astype(context.dtype, order="K")


def gouraud_vertex_colors(context: ShadingContext) -> np.ndarray:
    """(V, 4) of the context's type: the lighting at every vertex (Gouraud's vertex stage), once per render."""
    def make() -> np.ndarray:
        vertices = context.vertices
        vertex_color, degenerate = phong_lighting(
            vertices.world_position, vertices.world_normal, context.camera.eye, context.lights, context.material,
            context.dtype)
        used = np.zeros(vertex_color.shape[0], bool)
        used[context.mesh.faces] = True
        context.note_degenerate("vertices", int((degenerate & used).sum()))
        return vertex_color

    return context.cached("gouraud", make)


@quiet_float_errors
def gouraud_shader(fragments: Fragments, context: ShadingContext) -> np.ndarray:
    """Lighting at the vertices, colours interpolated with the fragments' barycentrics."""
    colors = gouraud_vertex_colors(context)
    if not context.cached("gouraud_opaque", lambda: bool((colors[:, 3] == 1.0).all())):
        return _interpolated(fragments, context, "gouraud_corners", (colors,)).T
    # alpha 1 at every vertex: its interpolation 1 b_0 + 1 b_1 + 1 b_2 is (b_0 + b_1) + b_2, no gathers
    rgba = np.empty((4, fragments.count), context.dtype)
    bary = shading_barycentrics(fragments, context)
    rgba[:3] = _interpolated(fragments, context, "gouraud_rgb_corners", (colors[:, :3],), bary=bary)
    np.add(bary[:, 0], bary[:, 1], out=rgba[3])
    rgba[3] += bary[:, 2]
    return rgba.T


@quiet_float_errors
def phong_shader(fragments: Fragments, context: ShadingContext) -> np.ndarray:
    """Position and normal interpolated per pixel, normal renormalised, lighting per pixel
    (:func:`softraster.lighting.phong_lighting_components`: phong_lighting's numbers on component rows)."""
    vertices = context.vertices
    attributes = _interpolated(fragments, context, "phong_corners", (vertices.world_position, vertices.world_normal))
    color, degenerate = phong_lighting_components(attributes[:3], attributes[3:], context.camera.eye, context.lights,
                                                  context.material)  # (6, N) rows: position, normal
    context.note_degenerate("pixels", int(degenerate.sum()))
    return color.T


def face_normal_and_centroid(world_corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The report's geometry shader: world_corners (F, 3, 3) -> (cross(b - a, c - a) (F, 3), centroid (F, 3))."""
    a, b, c = world_corners[:, 0], world_corners[:, 1], world_corners[:, 2]
    return np.cross(b - a, c - a), (a + b + c) / 3.0


def flat_face_colors(context: ShadingContext) -> np.ndarray:
    """The geometry stage of flat shading, once per render: (F, 4) of the context's type, one colour per face.

    Faces with a zero-length normal (zero area) are counted in the warning once, as Gouraud
    counts its vertices: such a face has no area on screen either, so it is never drawn."""
    def make() -> np.ndarray:
        corners = _face_corners(context, context.vertices.world_position)  # (F, 3, 3)
        normal, centroid = face_normal_and_centroid(corners)
        color, degenerate = phong_lighting(centroid, normal, context.camera.eye, context.lights, context.material,
                                           context.dtype)
        context.note_degenerate("faces", int(degenerate.sum()))
        return color

    return context.cached("flat", make)


@quiet_float_errors
def flat_shader(fragments: Fragments, context: ShadingContext) -> np.ndarray:
    """One colour per face: lighting at the centroid with the geometric face normal."""
    colors = context.cached("flat_float32", lambda: pixel_items(flat_face_colors(context).astype(np.float32)))  # (F,) 16-byte RGBA items
    return np.take(colors, fragments.face).view(np.float32).reshape(fragments.count, 4)  # float32 as the framebuffer


@quiet_float_errors
def normals_shader(fragments: Fragments, context: ShadingContext) -> np.ndarray:
    """Debug view: normalize(interpolated world normal) * 0.5 + 0.5, alpha 1."""
    normal = _interpolated(fragments, context, "normal_corners", (context.vertices.world_normal,))  # (3, N)
    rgba = np.empty((4, normal.shape[1]), normal.dtype)
    degenerate = normalize_in_place(normal, rgba[3])  # normalize()'s numbers, in place
    context.note_degenerate("pixels", int(degenerate.sum()))
    np.multiply(normal, 0.5, out=rgba[:3])
    rgba[:3] += 0.5
    rgba[3] = 1.0
    return rgba.T


register_shader("gouraud", gouraud_shader)
register_shader("phong", phong_shader)
register_shader("flat", flat_shader, geometry_stage=True)
register_shader("normals", normals_shader)
