"""Stage 7, shading: the colour of one visible pixel, for every shading softraster has.

The pixel's face has vertices (v0, v1, v2) and the pixel the perspective-correct barycentrics
``bary`` of them (stage 5), so every attribute is ``bary_0 a_0 + bary_1 a_1 + bary_2 a_2``
(:func:`softraster.interpolate.interpolate_attribute`)::

    depth         gray = window depth z (gl_FragCoord.z)
    linear_depth  gray = z_e / far, z_e = 2 n f / (f + n - (2 z - 1)(f - n))    depth.eye_distance
                  (z_e = n f / (n + z (f - n)) for reversed Z), in the render's precision
    gouraud       colour = the lighting at each vertex, interpolated
    phong         the world position and normal interpolated, then the lighting there
    flat          the lighting at the face's centroid with its normal cross(b - a, c - a)
    normals       normalize(interpolated normal) * 0.5 + 0.5

The lighting (softraster.lighting, docs/equations.md), with unit N, L = normalize(light - P),
V = normalize(eye - P), R = reflect(-L, N) = 2 (N.L) N - L::

    colour = k_a + sum over lights of light_colour (max(N.L, 0) k_d + max(R.V, 0)^n k_s)

(Blinn-Phong: N.H with H = normalize(L + V) instead of R.V.) :func:`lighting_terms` spells out
each term for one point; :func:`shade` takes the colour from :func:`phong_lighting`, the one
place the equations are summed.

Everything a lit shading computes is in the scene's precision (``Lighting.dtype``: float32 as
GLSL, or float64): the corner values and the barycentrics are rounded to it first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..depth_mapping import eye_distance
from ..interpolate import interpolate_attribute
from ..lighting import ambient, diffuse, dot, normalize, phong_lighting, reflect, specular
from ..lighting_shaders import face_normal_and_centroid
from ..shading import precision_type

#: The shadings the reference pipeline knows (the engine's built-in ones).
SHADINGS = ("depth", "linear_depth", "gouraud", "phong", "flat", "normals")


@dataclass(frozen=True)
class Lighting:
    """What shading reads besides the pixel: the mesh, the vertex stage's output, the camera,
    the lights (tuple of PointLight), the material, the precision ("float32" or "float64") and the
    depth buffer's mode (the Z'-buffer's linearization follows it)."""

    mesh: object
    vertices: object
    camera: object
    lights: tuple
    material: object
    precision: str = "float32"
    depth_mode: str = "standard"

    @property
    def dtype(self) -> type:
        return precision_type(self.precision)


def corner_values(per_vertex: np.ndarray, mesh, face: int, dtype=np.float64) -> np.ndarray:
    """(1, 3, C) of ``dtype``: a per-vertex attribute at the face's three corners."""
    return per_vertex[mesh.faces[face]][None].astype(dtype)


def interpolated(per_vertex: np.ndarray, mesh, face: int, bary: np.ndarray, dtype=np.float64) -> np.ndarray:
    """(1, C) of ``dtype``: sum_k bary_k attribute_k over the face's corners."""
    return interpolate_attribute(bary[None], corner_values(per_vertex, mesh, face, dtype), dtype)


def gray(value) -> np.ndarray:
    return np.array([value, value, value, 1.0], dtype=np.float32)


def shading_point(shading: str, face: int, bary: np.ndarray, scene: Lighting):
    """Where and with which normal a lit shading evaluates the lighting, (position (3,),
    normal (3,)) of the scene's type, for phong (per pixel) and flat (the face's centroid); None otherwise."""
    vertices, dtype = scene.vertices, scene.dtype
    if shading == "phong":
        return (interpolated(vertices.world_position, scene.mesh, face, bary, dtype)[0],
                interpolated(vertices.world_normal, scene.mesh, face, bary, dtype)[0])
    if shading == "flat":
        normal, centroid = face_normal_and_centroid(corner_values(vertices.world_position, scene.mesh, face, dtype))
        return centroid[0], normal[0]
    return None


def shade(shading: str, face: int, bary: np.ndarray, depth, scene: Lighting) -> np.ndarray:
    """The colour (4,) float32 of a pixel showing ``face`` with barycentrics ``bary`` (3,)
    float64 and window depth ``depth`` (float32)."""
    camera, vertices, dtype = scene.camera, scene.vertices, scene.dtype
    if shading == "depth":
        return gray(depth)                                           # the Z-buffer
    if shading == "linear_depth":                                    # the Z'-buffer: z_e / far
        distance = eye_distance(np.array([depth], dtype=dtype), camera.near, camera.far, scene.depth_mode)[0]
        return gray(distance / dtype(camera.far))                    # in the render's precision
    if shading == "gouraud":                                         # light the 3 vertices, interpolate
        position, normal = vertices.world_position[scene.mesh.faces[face]], vertices.world_normal[scene.mesh.faces[face]]
        vertex_colors, _ = phong_lighting(position, normal, camera.eye, scene.lights, scene.material, dtype)
        return interpolate_attribute(bary[None], vertex_colors[None], dtype)[0].astype(np.float32)
    if shading in ("phong", "flat"):                                 # light one point
        position, normal = shading_point(shading, face, bary, scene)
        color, _ = phong_lighting(position[None], normal[None], camera.eye, scene.lights, scene.material, dtype)
        return color[0].astype(np.float32)
    if shading == "normals":                                         # the normal as a colour
        unit, _ = normalize(interpolated(vertices.world_normal, scene.mesh, face, bary, dtype))
        return np.append(unit[0] * 0.5 + 0.5, 1.0).astype(np.float32)
    raise ValueError(shading)


def lighting_terms(position: np.ndarray, normal: np.ndarray, eye, lights, material, dtype=np.float64) -> dict:
    """Each term of the lighting at one point (position, normal (3,), any length), computed in
    ``dtype`` (float64 or float32): N, V and per light L, R (or H), N.L, R.V (or N.H), diffuse and
    specular (RGB), and the sum k_a + sum c (I_d + I_s) as phong_lighting computes it."""
    position = np.asarray(position, dtype=dtype)
    unit_normal, degenerate = normalize(np.asarray(normal, dtype=dtype)[None])           # N
    view_dir, _ = normalize(np.asarray(eye, dtype=dtype)[None] - position[None])        # V
    per_light = []
    for light in lights:
        light_dir, _ = normalize(np.asarray(light.position, dtype=dtype)[None] - position[None])   # L
        if material.model == "blinn_phong":
            half, _ = normalize(light_dir + view_dir)                                   # H
            mirror, cosine, name = half, dot(unit_normal, half), "H"
        else:
            mirror = reflect(-light_dir, unit_normal)                                   # R = reflect(-L, N)
            cosine, name = dot(mirror, view_dir), "R"
        per_light.append({
            "position": list(light.position), "light_color": list(light.color),
            "L": light_dir[0], name: mirror[0],
            "N.L": float(dot(unit_normal, light_dir)[0]),
            ("R.V" if name == "R" else "N.H"): float(cosine[0]),
            "diffuse": diffuse(unit_normal, light_dir, material)[0],                   # max(N.L, 0) k_d
            "specular": specular(unit_normal, light_dir, view_dir, material)[0],       # max(R.V, 0)^n k_s
        })
    color, _ = phong_lighting(position[None], np.asarray(normal)[None], eye, lights, material, dtype)
    return {"N": unit_normal[0], "V": view_dir[0], "ambient": ambient(material, dtype), "lights": per_light,
            "degenerate_normal": bool(degenerate[0]), "color": color[0]}
