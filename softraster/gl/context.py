"""The one OpenGL context of a process: a moderngl standalone context on EGL (headless).

Mesa's llvmpipe (software) on machines without a GPU, the GPU's driver where there is one.
Besides moderngl, a few GL entry points that moderngl does not wrap (glTexImage2D for a
32-bit float depth buffer, glClearBuffer* for integer targets, glClipControl for reversed Z)
are called through ctypes,
on function pointers from ``eglGetProcAddress``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from dataclasses import dataclass, field

from ..errors import GLUnavailableError

#: OpenGL version required (the report's shaders are GLSL 4.50 here: geometry shaders, gl_PrimitiveID).
REQUIRED_GL_VERSION = 450

INSTALL_HINT = (
    "install the GL extra (pip install softraster[gl], i.e. moderngl and glcontext) and Mesa's EGL "
    "and GL libraries (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)"
)

# GL enums used through ctypes (values from the Khronos gl.xml registry).
GL_TEXTURE_2D = 0x0DE1
GL_DEPTH_COMPONENT = 0x1902
GL_FLOAT = 0x1406
GL_DEPTH_COMPONENT32F = 0x8CAC
GL_DEPTH_COMPONENT16 = 0x81A5
GL_DEPTH_COMPONENT24 = 0x81A6
GL_UNSIGNED_NORMALIZED = 0x8C17
GL_TEXTURE_INTERNAL_FORMAT = 0x1003
GL_TEXTURE_DEPTH_SIZE = 0x884A
GL_TEXTURE_DEPTH_TYPE = 0x8C16
GL_COLOR = 0x1800
GL_DEPTH = 0x1801
GL_NO_ERROR = 0
GL_LOWER_LEFT = 0x8CA1
GL_NEGATIVE_ONE_TO_ONE = 0x935E
GL_ZERO_TO_ONE = 0x935F


@dataclass(frozen=True)
class RawGL:
    """GL functions that moderngl does not offer, as ctypes callables."""

    glBindTexture: object
    glTexImage2D: object
    glGetTexLevelParameteriv: object
    glClearBufferfv: object
    glClearBufferiv: object
    glGetError: object
    glClipControl: object


@dataclass(frozen=True)
class GLContext:
    """The process's context: ``moderngl`` context, raw GL functions, and the renderer strings.

    caches: what lives as long as this context, by name: "programs" (softraster.gl.programs,
    {(shading, mode): compiled program}), "targets" (softraster.gl.targets.TargetCache) and
    "parking" (its permanent 1 x 1 framebuffer).
    Kept on the context itself, so that nothing outlives it or is confused with another
    context's objects.
    """

    ctx: object
    raw: RawGL
    renderer: str
    version: str
    vendor: str
    caches: dict = field(default_factory=dict, compare=False, repr=False)


_CONTEXT: GLContext | None = None
_FAILURE: GLUnavailableError | None = None


def _load_raw_gl() -> RawGL:
    """Function pointers of the current context through eglGetProcAddress (EGL 1.5 / Mesa return core functions too)."""
    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        egl = ctypes.CDLL(name)
    except OSError as error:
        raise GLUnavailableError(f"cannot load libEGL ({error}); {INSTALL_HINT}") from None
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    u, i, p = ctypes.c_uint, ctypes.c_int, ctypes.c_void_p

    def function(symbol, result, *arguments):
        address = egl.eglGetProcAddress(symbol.encode())
        if not address:
            raise GLUnavailableError(f"eglGetProcAddress('{symbol}') returned nothing; {INSTALL_HINT}")
        return ctypes.CFUNCTYPE(result, *arguments)(address)

    return RawGL(
        glBindTexture=function("glBindTexture", None, u, u),
        glTexImage2D=function("glTexImage2D", None, u, i, i, i, i, i, u, u, p),
        glGetTexLevelParameteriv=function("glGetTexLevelParameteriv", None, u, i, u, ctypes.POINTER(i)),
        glClearBufferfv=function("glClearBufferfv", None, u, i, ctypes.POINTER(ctypes.c_float)),
        glClearBufferiv=function("glClearBufferiv", None, u, i, ctypes.POINTER(i)),
        glGetError=function("glGetError", u),
        glClipControl=function("glClipControl", None, u, u),  # GL 4.5 core (reversed Z, tests/test_depth_gl.py)
    )


def gl_context() -> GLContext:
    """The cached context of this process, created on first use.

    Raises :class:`softraster.errors.GLUnavailableError` (saying what to install) when moderngl,
    EGL or an OpenGL 4.5 implementation is missing; the failure is cached too.
    """
    global _CONTEXT, _FAILURE
    if _CONTEXT is not None:
        return _CONTEXT
    if _FAILURE is not None:
        raise _FAILURE
    try:
        try:
            import moderngl
        except ImportError as error:
            raise GLUnavailableError(f"moderngl is not installed ({error}); {INSTALL_HINT}") from None
        try:
            ctx = moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL_VERSION)
        except Exception as error:  # glcontext raises bare Exceptions for a missing libEGL or driver
            raise GLUnavailableError(
                f"no headless OpenGL {REQUIRED_GL_VERSION // 100}.{REQUIRED_GL_VERSION // 10 % 10} context "
                f"through EGL ({type(error).__name__}: {error}); {INSTALL_HINT}"
            ) from None
        raw = _load_raw_gl()
        info = ctx.info
        _CONTEXT = GLContext(
            ctx=ctx, raw=raw, renderer=info["GL_RENDERER"], version=info["GL_VERSION"], vendor=info["GL_VENDOR"]
        )
        return _CONTEXT
    except GLUnavailableError as error:
        _FAILURE = error
        raise


def gl_available() -> bool:
    """Whether an OpenGL 4.5 context can be had (creates it on first call)."""
    try:
        gl_context()
    except GLUnavailableError:
        return False
    return True


def renderer_info() -> dict[str, str]:
    """GL_RENDERER, GL_VERSION and GL_VENDOR of the context, e.g.
    ``{"renderer": "llvmpipe (LLVM 15.0.6, 256 bits)", "version": "4.5 (Core Profile) Mesa 22.3.6", ...}``."""
    context = gl_context()
    return {"renderer": context.renderer, "version": context.version, "vendor": context.vendor}


def check_gl_error(context: GLContext, where: str) -> None:
    """Raise GLUnavailableError when moderngl's or the raw GL error flag is set."""
    error = context.ctx.error
    raw_error = context.raw.glGetError()
    if error != "GL_NO_ERROR" or raw_error != GL_NO_ERROR:
        raise GLUnavailableError(f"OpenGL error {error} / 0x{raw_error:04x} during {where}")
