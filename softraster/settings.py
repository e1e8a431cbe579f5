"""The render record: everything a render needs besides the mesh, validated once, defaults here.

:class:`RenderSettings` is what every entry point hands to a backend: :func:`softraster.render`
(``sr.render(mesh, camera, ...)`` builds one from its arguments), :func:`softraster.gl.render_gl`,
:meth:`softraster.scene.Scene.render` (and through it golden sets and the viewer). Like
PyTorch3D's ``RasterizationSettings`` it is a frozen record of plain fields; unlike it, building
one checks every field (:class:`~softraster.errors.ParameterError` naming the field) and stores
it in the form the stages use, so a backend never re-validates.

The defaults below are the defaults of ``sr.render`` and ``render_gl`` (their signatures read
them from this class). Scene files keep their own defaults (``shading = "phong"``, the scene
file format's: :class:`softraster.scene.Scene`); a Scene turns its fields into this record
(:meth:`softraster.scene.Scene.render_settings`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import Camera
from .conventions import validate_size
from .depth_buffer import DepthSetup, depth_setup
from .errors import ParameterError
from .lighting import Material
from .lighting_shaders import resolve_lighting
from .objects import Object, as_objects
from .shading import check_precision, get_shader, uses_geometry_stage
from .triangle_setup import validate_cull
from .validate import background_color, check_camera, check_object_arguments, validated_model


@dataclass(frozen=True, eq=False)
class RenderSettings:
    """What a render needs besides the mesh. Build it with the arguments of ``sr.render``; each
    field is checked and stored as the stages use it.

    Args:
        camera: a :class:`softraster.Camera` (view and projection).
        size: (W, H) pixels, each >= 1; stored as a tuple of two ints.
        shading: a registered shading name (:func:`softraster.shading.shading_names`).
        model: the 4x4 model matrix (None: identity); stored as (4, 4) float64. None with
            ``objects`` (each Object has its own).
        cull: "none", "back" or "front" (always "none" with ``objects``: each has its own).
        background: RGB or RGBA where nothing is drawn; stored as (4,) float32 (alpha 1 for RGB).
        lights: a PointLight, a non-empty list of them, or None (one default PointLight); stored
            as a tuple. (``sr.render`` calls this argument ``light``.)
        material: a Material for the lit shadings (None: the default Material); None with
            ``objects``.
        depth_format: "float32" (GL_DEPTH_COMPONENT32F), "unorm24" or "unorm16".
        depth_mode: "standard" (GL_LESS, cleared to 1), "reversed" or "reversed_infinite"
            (docs/depth.md).
        objects: None for a one-mesh render, else the :class:`softraster.Object` list (stored as
            a tuple), drawn in that order; then model, cull and material must stay unset.
        precision: "float32" (default) or "float64", the type the lit shadings (gouraud, phong,
            flat, normals) interpolate their attributes and evaluate the lighting in: float32 as
            GLSL's ``float`` computes on the GPU, float64 to check the report's equations
            (docs/equations.md, "Precision", states each one's tolerance against OpenGL). Depth,
            triangle ids and barycentrics are the same under both; the GL backend always
            computes in float32.
    """

    camera: Camera
    size: tuple = (512, 512)
    shading: str = "depth"
    model: np.ndarray | None = None
    cull: str = "none"
    background: tuple = (0.0, 0.0, 0.0, 1.0)
    lights: tuple | None = None
    material: Material | None = None
    depth_format: str = "float32"
    depth_mode: str = "standard"
    objects: tuple | None = None
    precision: str = "float32"

    def __post_init__(self):
        objects = None if self.objects is None else as_objects(self.objects)
        if self.objects is not None and objects is None:
            raise ParameterError("objects", "None or a non-empty list of softraster.Object", type(self.objects).__name__)
        if objects is not None:
            check_object_arguments(self.model, self.cull, self.material)
        check_camera(self.camera)
        get_shader(self.shading)  # unknown names list the known ones
        values = {"background": background_color(self.background), "objects": objects}
        if objects is None:
            values["model"] = validated_model(self.model)
        values["size"] = validate_size(self.size)
        depth_setup(self.depth_format, self.depth_mode)
        check_precision(self.precision)
        values["cull"] = validate_cull(self.cull)
        lights, material = resolve_lighting(self.lights, None if objects is not None else self.material)
        values["lights"] = lights
        values["material"] = None if objects is not None else material
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @property
    def depth(self) -> DepthSetup:
        """The depth buffer's rules (:class:`softraster.depth_buffer.DepthSetup`)."""
        return depth_setup(self.depth_format, self.depth_mode)

    @property
    def viewport_fma(self) -> bool:
        """How stage 3 rounds the viewport transform of the mesh's own vertices, decided here by
        the shading's GL programme: llvmpipe compiles ``x_ndc * scale + offset`` to a fused
        multiply-add (one rounding) when the programme has no geometry stage, and to a multiply
        then an add (two roundings) when it has one (the flat shading's, registered with
        ``geometry_stage=True``: :func:`softraster.shading.register_shader`). The clipper's new
        vertices are never fused (:func:`softraster.triangle_setup.viewport_fused`)."""
        return not uses_geometry_stage(self.shading)

    def drawn_objects(self, mesh) -> tuple[Object, ...]:
        """The objects drawn: ``objects``, or the one mesh as an Object with this record's model,
        material and cull."""
        if self.objects is not None:
            return self.objects
        return (Object(mesh, self.model, self.material, self.cull),)

