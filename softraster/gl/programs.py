"""The GLSL programs of the GL renderer, one per shading and input mode.

Sources live in ``softraster/gl/shaders``; a line ``#include "name.glsl"`` is replaced by that
file's text (plain text substitution, recursively). ``vertex_stage.glsl`` stands for the
vertex stage of the input mode: ``vertex_full.glsl`` (GL transforms object-space positions with
the float32 matrices) or ``vertex_shared.glsl`` (GL gets softraster's clip coordinates).

============  =============  =========  ==================  =====================================
shading       vertex         geometry   fragment            numpy twin
============  =============  =========  ==================  =====================================
depth         surface.vert   -          depth.frag          shading.py::depth_shader
linear_depth  surface.vert   -          linear_depth.frag   shading.py::linear_depth_shader
gouraud       gouraud.vert   -          gouraud.frag        lighting_shaders.py::gouraud_shader
phong         surface.vert   -          phong.frag          lighting_shaders.py::phong_shader
flat          flat.vert      flat.geom  flat.frag           lighting_shaders.py::flat_shader
normals       surface.vert   -          normals.frag        lighting_shaders.py::normals_shader
============  =============  =========  ==================  =====================================
"""

from __future__ import annotations

import re
from pathlib import Path

from ..backends import GL_MODES, check_gl_mode
from ..errors import GLUnavailableError, ParameterError
from .context import GLContext

SHADER_DIR = Path(__file__).with_name("shaders")

#: shading -> (vertex, geometry or None, fragment) shader files.
PROGRAMS = {
    "depth": ("surface.vert", None, "depth.frag"),
    "linear_depth": ("surface.vert", None, "linear_depth.frag"),
    "gouraud": ("gouraud.vert", None, "gouraud.frag"),
    "phong": ("surface.vert", None, "phong.frag"),
    "flat": ("flat.vert", "flat.geom", "flat.frag"),
    "normals": ("surface.vert", None, "normals.frag"),
}

#: The input modes (:data:`softraster.backends.GL_MODES`, the one tuple of them): "full" (GL's vertex
#: shader computes the clip coordinates; render_gl's default) and "shared" (GL gets softraster's
#: clip coordinates). ``check_mode``: their one check (:func:`softraster.backends.check_gl_mode`),
#: which the renderer, softraster compare and the viewer call.
MODES = GL_MODES
check_mode = check_gl_mode

_INCLUDE = re.compile(r'^[ \t]*#include[ \t]+"([^"]+)"[ \t]*$', re.MULTILINE)


def shader_source(name: str, mode: str, _seen: tuple[str, ...] = ()) -> str:
    """The text of shader file ``name`` with its includes substituted, for input ``mode``."""
    check_mode(mode)
    if name == "vertex_stage.glsl":
        name = f"vertex_{mode}.glsl"
    if name in _seen:
        raise GLUnavailableError(f"shader include cycle: {' -> '.join(_seen + (name,))}")
    path = SHADER_DIR / name
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise GLUnavailableError(f"shader file {path} is missing or unreadable ({error}); reinstall softraster") from None

    def substitute(match: re.Match) -> str:
        return f"// ---- begin {match.group(1)}\n{shader_source(match.group(1), mode, _seen + (name,))}// ---- end {match.group(1)}"

    return _INCLUDE.sub(substitute, text)


def program(context: GLContext, shading: str, mode: str):
    """The compiled moderngl program for ``shading`` in input ``mode`` (cached on the context:
    ``context.caches["programs"]``)."""
    if shading not in PROGRAMS:
        raise ParameterError("shading", f"a shading with a GL program: {', '.join(PROGRAMS)}", shading)
    cache = context.caches.setdefault("programs", {})
    key = (shading, mode)
    if key not in cache:
        vertex, geometry, fragment = PROGRAMS[shading]
        try:
            cache[key] = context.ctx.program(
                vertex_shader=shader_source(vertex, mode),
                geometry_shader=shader_source(geometry, mode) if geometry else None,
                fragment_shader=shader_source(fragment, mode),
            )
        except GLUnavailableError:
            raise
        except Exception as error:  # moderngl raises a bare Error with the compiler log
            raise GLUnavailableError(f"GLSL program '{shading}' ({mode}) failed to build: {error}") from None
    return cache[key]
