"""Shading: turns :class:`~softraster.fragments.Fragments` into colours, once per visible pixel.

A shader is a callable ``shader(fragments, context) -> (N, 4) colour`` registered under a
name with :func:`register_shader`; ``render(..., shading=name)`` looks it up here. This module
registers the report's two depth views; :mod:`softraster.lighting_shaders` adds the lit ones
when it is imported, which ``import softraster`` does (the package imports it, and every
``softraster.x`` import runs the package first), so the registry below never imports upward.

* ``"depth"`` (the report's Z-buffer): gray = window depth, GL's gl_FragCoord.z.
* ``"linear_depth"`` (the report's Z'-buffer): gray = z_e / far, with z_e from
  :func:`softraster.depth.linearize`. Its range is [near / far, 1], not [0, 1] (erratum 3).

Reference twin (every shading, one pixel at a time): ``softraster/reference/shading.py``.
"""

from __future__ import annotations

import threading
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .camera import Camera
from .conventions import checked_flag
from .depth_mapping import eye_distance
from .errors import ParameterError, closest_name
from .fragments import Fragments
from .mesh import Mesh
from .vertex import VertexOutput


#: The types the lit shadings may compute in (``RenderSettings.precision``): float32, GLSL's
#: ``float`` (the default), or float64.
PRECISIONS = ("float32", "float64")
#: The built-in lit shadings (softraster.lighting_shaders): the lighting equations and a material.
LIT_SHADINGS = ("gouraud", "phong", "flat", "normals")
#: The built-in shadings whose arithmetic the precision sets: the lit ones and the Z'-buffer's
#: linearization (the Z-buffer's gray is gl_FragCoord.z itself, the same in both).
PRECISION_SHADINGS = LIT_SHADINGS + ("linear_depth",)


def check_precision(precision) -> str:
    """``precision`` if it is one of :data:`PRECISIONS`, else ParameterError naming it."""
    if not isinstance(precision, str) or precision not in PRECISIONS:
        raise ParameterError("precision", f"one of {', '.join(PRECISIONS)}", precision)
    return precision


def precision_type(precision: str) -> type:
    """np.float32 or np.float64: the numpy type of a precision (checked: :func:`check_precision`)."""
    return np.float64 if check_precision(precision) == "float64" else np.float32


@dataclass(frozen=True)
class ShadingContext:
    """Everything a shader may read besides the fragments.

    mesh: the mesh drawn; vertices: the vertex stage's output for it (world positions, normals);
    camera: the camera; model (4, 4) float64; lights: tuple of lights; material: the material
    (both from :mod:`softraster.lighting`, None for the depth views); precision: "float32" or
    "float64", the type the lit shadings and the Z'-buffer compute in
    (:data:`softraster.shading.PRECISIONS`); depth_mode: the depth buffer's mode ("standard",
    "reversed", "reversed_infinite"), which the Z'-buffer's linearization follows.
    """

    mesh: Mesh
    vertices: VertexOutput
    camera: Camera
    model: np.ndarray
    lights: tuple = ()
    material: object = None
    precision: str = "float32"
    depth_mode: str = "standard"
    cache: dict = field(default_factory=dict)
    degenerate: Counter = field(default_factory=Counter)
    lock: object = field(default_factory=threading.RLock, compare=False, repr=False)

    def __post_init__(self):
        check_precision(self.precision)

    @property
    def dtype(self) -> type:
        """np.float32 or np.float64: the type of :attr:`precision`."""
        return precision_type(self.precision)

    def cached(self, name: str, make: Callable[[], object]) -> object:
        """``cache[name]``, made by ``make()`` once per render, also when several threads shade
        blocks of the frame at once (:data:`softraster.workers.THREADS`)."""
        value = self.cache.get(name)
        if value is None:
            with self.lock:
                value = self.cache.get(name)
                if value is None:
                    value = self.cache[name] = make()
        return value

    def note_degenerate(self, where: str, count: int) -> None:
        """Count ``count`` vertices, pixels or faces (``where``) shaded from a zero-length normal."""
        if count:
            with self.lock:
                self.degenerate[where] += count

    def warnings(self) -> list[str]:
        """The messages of what the shaders replaced, one per kind, with the totals."""
        return [f"{count} {where} with a zero-length or non-finite normal shaded with the ambient term only"
                for where, count in sorted(self.degenerate.items())]


Shader = Callable[[Fragments, ShadingContext], np.ndarray]
#: The report's programs and the debug view, each with its GLSL twin in ``softraster/gl/shaders``:
#: registered once, never replaced.
BUILTIN_SHADINGS = ("depth", "linear_depth", "gouraud", "phong", "flat", "normals")
_SHADERS: dict[str, Shader] = {}
_GEOMETRY_STAGE: set[str] = set()


def register_shader(name: str, shader: Shader, geometry_stage: bool = False) -> None:
    """Make ``shader`` available as ``render(..., shading=name)``.

    geometry_stage: whether its GL twin runs a geometry shader (the report's flat shading).
    llvmpipe then does the viewport transform of *every* vertex without a fused multiply-add,
    and softraster's rasterizer follows it (:func:`uses_geometry_stage`).
    """
    if (not isinstance(name, str) or not name or not name.isascii() or not name.isprintable()
            or any(c.isspace() for c in name)):
        raise ParameterError("shading name", "a non-empty ASCII name without spaces (e.g. 'toon' or 'toon-2')", name)
    if name in BUILTIN_SHADINGS and name in _SHADERS:
        raise ParameterError("shading name", f"a name not taken by the built-in shadings ({', '.join(BUILTIN_SHADINGS)}), "
                             "whose GLSL twins the comparison with OpenGL runs", name)
    if not callable(shader):
        raise ParameterError("shader", "a callable shader(fragments, context) -> (N, 4) colours", shader)
    geometry_stage = checked_flag("geometry_stage", geometry_stage)
    _SHADERS[name] = shader
    if geometry_stage:
        _GEOMETRY_STAGE.add(name)
    else:
        _GEOMETRY_STAGE.discard(name)


def uses_geometry_stage(name: str) -> bool:
    """Whether the shading ``name`` has a geometry stage in GL (changes the viewport rounding)."""
    get_shader(name)  # raises for unknown names
    return name in _GEOMETRY_STAGE


def shading_names() -> tuple[str, ...]:
    """The registered shading names, sorted."""
    return tuple(sorted(_SHADERS))


def get_shader(name: str) -> Shader:
    """The shader registered as ``name``; ParameterError listing the names otherwise."""
    names = shading_names()
    if not isinstance(name, str) or name not in _SHADERS:
        close = closest_name(name, names) if isinstance(name, str) else None
        hint = f" (did you mean {close!r}?)" if close else ""
        raise ParameterError("shading", f"one of {', '.join(names)}{hint}", name)
    return _SHADERS[name]


def gray(values: np.ndarray) -> np.ndarray:
    """(N,) -> (N, 4) float32 RGBA (v, v, v, 1)."""
    values = np.asarray(values, dtype=np.float32)
    return np.stack([values, values, values, np.ones_like(values)], axis=1)


def depth_shader(fragments: Fragments, context: ShadingContext) -> np.ndarray:
    """The report's Z-buffer: gray = gl_FragCoord.z (unclamped, :attr:`Fragments.frag_z`: the
    depth test and the buffer see it clamped to [0, 1], the shader does not). GLSL twin:
    gl/shaders/depth.frag."""
    return gray(fragments.frag_z)


def linear_depth_shader(fragments: Fragments, context: ShadingContext) -> np.ndarray:
    """The report's Z'-buffer: gray = z_e / far, z_e the eye distance of gl_FragCoord.z (unclamped,
    as depth_shader's) in the depth buffer's mode (:func:`softraster.depth.eye_distance`: the
    report's linearize for the standard mapping, linearize_reversed for reversed Z), computed in
    the context's precision (float32, GLSL's float, by default). GLSL twin:
    gl/shaders/linear_depth.frag."""
    camera, dtype = context.camera, context.dtype
    z_prime = eye_distance(fragments.frag_z.astype(dtype), camera.near, camera.far, context.depth_mode) / dtype(camera.far)
    return gray(z_prime)


register_shader("depth", depth_shader)
register_shader("linear_depth", linear_depth_shader)
