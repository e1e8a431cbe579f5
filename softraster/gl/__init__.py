"""softraster's GL side: the same scene rendered by real OpenGL (moderngl, headless EGL).

::

    from softraster.gl import render_gl, gl_available, renderer_info
    fb = render_gl(mesh, camera, (W, H), "phong", mode="full")   # or sr.render(..., backend="gl")

``render_gl`` returns the :class:`softraster.framebuffer.Framebuffer` of the numpy renderer
(colour, depth, triangle id, barycentrics), so that the two can be compared pixel by pixel
(:mod:`softraster.compare`). GLSL sources: ``softraster/gl/shaders``; each function there has
the name and parameter names of its numpy twin (the exceptions, forced by GLSL, are listed in
docs/gl.md). Needs ``pip install softraster[gl]`` and
Mesa's EGL (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri); without them every entry point
raises :class:`softraster.errors.GLUnavailableError` saying so.
"""

from ..backends import register_backend
from .context import INSTALL_HINT, GLContext, gl_available, gl_context, renderer_info
from .programs import MODES, PROGRAMS, shader_source
from .renderer import MAX_LIGHTS, rasterize_clip_gl, render_gl, render_gl_settings
from .targets import release_targets

register_backend("gl", render_gl_settings)  # sr.render(..., backend="gl") (softraster.backends.OTHER_BACKENDS)

__all__ = [
    "GLContext", "INSTALL_HINT", "MAX_LIGHTS", "MODES", "PROGRAMS", "gl_available", "gl_context",
    "rasterize_clip_gl", "release_targets", "render_gl", "render_gl_settings", "renderer_info", "shader_source",
]
