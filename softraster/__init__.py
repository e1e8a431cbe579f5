"""softraster: a pure-numpy reference software rasterizer that computes what OpenGL computes.

Public API (stable)::

    import softraster as sr
    mesh = sr.load_mesh("model.obj")
    camera = sr.Camera(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), fov_y=45.0, near=1.5, far=20.0)
    fb = sr.render(mesh, camera, size=(W, H), shading="depth")
    sr.save_png(fb.color, "out.png")
"""

from . import depth, primitives, reference
from .camera import Camera
from .errors import (
    ComparisonError,
    GLUnavailableError,
    GoldenError,
    MeshError,
    OutputError,
    ParameterError,
    SceneError,
    SoftrasterError,
    SoftrasterWarning,
)
from .fragments import Fragments
from .framebuffer import Framebuffer
from .image_io import read_png, save_arrays, save_png, to_unorm8
from .lighting import Material, PointLight
from . import lighting_shaders  # noqa: F401  (registers the lit shaders with softraster.shading)
from .mesh import Mesh, load_mesh
from .objects import Object
from .backends import clip_coordinates
from .pipeline import rasterize_clip, render
from . import gl  # noqa: F401  (registers backend="gl" with the pipeline; moderngl is imported only when used)
from . import explain, stages  # the teaching tools: sr.explain.explain_pixel, sr.stages.write_stages (matplotlib when drawn)
from .explain import explain_pixel
from .scene import Scene, load_scene
from .shading import register_shader, shading_names
from .transforms import look_at, model_matrix, normal_matrix, orthographic, perspective

from .version import __version__

__all__ = [
    "Camera", "ComparisonError", "Fragments", "Framebuffer", "GLUnavailableError", "GoldenError",
    "Material", "Mesh", "MeshError", "Object", "OutputError", "ParameterError", "PointLight", "SceneError",
    "SoftrasterError", "SoftrasterWarning", "clip_coordinates", "depth", "explain", "explain_pixel", "load_mesh", "look_at",
    "model_matrix", "normal_matrix", "orthographic", "perspective", "primitives", "rasterize_clip",
    "read_png", "reference", "register_shader", "render", "Scene", "load_scene", "save_arrays", "save_png", "shading_names", "stages", "to_unorm8",
]
