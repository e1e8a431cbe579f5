"""Render targets: the float32 textures a GL render writes, kept per framebuffer size.

One :class:`RenderTargets` per (W, H): colour RGBA32F, an R32F copy of gl_FragCoord.z, the
triangle id R32I, barycentrics RGBA32F, and a DEPTH_COMPONENT32F depth buffer. moderngl's
``depth_texture`` is 24-bit (GL_DEPTH_COMPONENT24), so its storage is re-specified with
glTexImage2D as DEPTH_COMPONENT32F and checked (internal format, 32 depth bits, GL_FLOAT).

moderngl 5.13 trap: creating a framebuffer after releasing one that was bound fails with
GL_INVALID_OPERATION (moderngl restores the binding of the deleted framebuffer). Targets are
therefore cached and reused; when the cache is full the least recently used entry is released
only after a permanent 1 x 1 "parking" framebuffer has been bound (so is everything released by
:func:`release_targets` or after a failed creation). The cache and the parking framebuffer live
on the context object (``GLContext.caches``).
"""

from __future__ import annotations

import ctypes
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..conventions import window_rows_to_image
from ..errors import GLUnavailableError
from .context import (
    GL_COLOR,
    GL_DEPTH,
    GL_DEPTH_COMPONENT,
    GL_DEPTH_COMPONENT32F,
    GL_FLOAT,
    GL_TEXTURE_2D,
    GL_TEXTURE_DEPTH_SIZE,
    GL_TEXTURE_DEPTH_TYPE,
    GL_TEXTURE_INTERNAL_FORMAT,
    GLContext,
    check_gl_error,
)

#: Most framebuffer sizes kept alive at once.
MAX_CACHED_SIZES = 8
#: Most bytes of render targets kept alive at once (a 4096 x 4096 set is 704 MiB, kept alone).
MAX_CACHED_BYTES = 1 << 30
#: Bytes per pixel of one set of targets: 16 + 4 + 4 + 16 + 4.
BYTES_PER_PIXEL = 44

#: Colour attachment index of each target (targets.glsl's layout locations).
COLOR, DEPTH_COPY, TRIANGLE, BARY = 0, 1, 2, 3


@dataclass
class RenderTargets:
    """The textures and framebuffer for one size (W, H); see the module docstring."""

    size: tuple[int, int]
    color: object
    depth_copy: object
    triangle: object
    bary: object
    depth_buffer: object
    framebuffer: object

    def release(self) -> None:
        for item in (self.framebuffer, self.color, self.depth_copy, self.triangle, self.bary, self.depth_buffer):
            item.release()

    def clear(self, context: GLContext, background: np.ndarray) -> None:
        """Bind and clear: colour to ``background`` (4,), depth copy and depth buffer to 1.0,
        triangle id to -1, barycentrics to 0 (glClearBuffer*, so the integer target is cleared right)."""
        raw = context.raw
        self.framebuffer.use()
        floats = lambda *values: (ctypes.c_float * 4)(*values)  # noqa: E731
        raw.glClearBufferfv(GL_COLOR, COLOR, floats(*[float(v) for v in background]))
        raw.glClearBufferfv(GL_COLOR, DEPTH_COPY, floats(1.0, 0.0, 0.0, 0.0))
        raw.glClearBufferiv(GL_COLOR, TRIANGLE, (ctypes.c_int * 4)(-1, 0, 0, 0))
        raw.glClearBufferfv(GL_COLOR, BARY, floats(0.0, 0.0, 0.0, 0.0))
        raw.glClearBufferfv(GL_DEPTH, 0, floats(1.0, 0.0, 0.0, 0.0))

    def read(self) -> dict[str, np.ndarray]:
        """The targets as image arrays (row 0 = top): color (H, W, 4) float32, depth (H, W)
        float32 (the R32F copy), triangle_id (H, W) int64, bary (H, W, 3) float32 and
        depth_buffer (H, W) float32 (the DEPTH_COMPONENT32F buffer)."""
        width, height = self.size

        def image(texture, dtype, channels):
            data = np.frombuffer(texture.read(alignment=1), dtype=dtype)
            shape = (height, width) if channels == 1 else (height, width, channels)
            return window_rows_to_image(data.reshape(shape))  # glReadPixels: bottom row first

        return {
            "color": image(self.color, np.float32, 4).copy(),
            "depth": image(self.depth_copy, np.float32, 1).copy(),  # gl_FragCoord.z, unclamped
            "triangle_id": image(self.triangle, np.int32, 1).astype(np.int64),
            "bary": image(self.bary, np.float32, 4)[..., :3].copy(),
            "depth_buffer": image(self.depth_buffer, np.float32, 1).copy(),
        }


def depth_format(context: GLContext, texture) -> dict[str, int]:
    """The storage of a depth texture as the driver reports it (glGetTexLevelParameteriv):
    {"internal format", "depth bits", "depth type"}."""
    raw = context.raw
    found = {}
    raw.glBindTexture(GL_TEXTURE_2D, texture.glo)
    try:
        for name, pname in (
            ("internal format", GL_TEXTURE_INTERNAL_FORMAT),
            ("depth bits", GL_TEXTURE_DEPTH_SIZE),
            ("depth type", GL_TEXTURE_DEPTH_TYPE),
        ):
            value = ctypes.c_int()
            raw.glGetTexLevelParameteriv(GL_TEXTURE_2D, 0, pname, ctypes.byref(value))
            found[name] = value.value
    finally:
        raw.glBindTexture(GL_TEXTURE_2D, 0)
    return found


#: What :func:`depth_format` reports for the DEPTH_COMPONENT32F buffer of the render targets.
DEPTH_32F_FORMAT = {"internal format": GL_DEPTH_COMPONENT32F, "depth bits": 32, "depth type": GL_FLOAT}


def depth_texture_32f(context: GLContext, size: tuple[int, int]):
    """A moderngl depth texture whose storage is DEPTH_COMPONENT32F, verified (released again
    when anything fails)."""
    raw = context.raw
    texture = context.ctx.depth_texture(size)
    try:
        raw.glBindTexture(GL_TEXTURE_2D, texture.glo)
        raw.glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT32F, size[0], size[1], 0, GL_DEPTH_COMPONENT, GL_FLOAT,
                         None)
        raw.glBindTexture(GL_TEXTURE_2D, 0)
        found = depth_format(context, texture)
        if found != DEPTH_32F_FORMAT:
            raise GLUnavailableError(f"the driver did not give a 32-bit float depth buffer: {found}, expected "
                                     f"{DEPTH_32F_FORMAT}")
    except BaseException:
        texture.release()
        raise
    return texture


class TargetCache:
    """Render targets per size, least recently used released first (see the module docstring)."""

    def __init__(self, context: GLContext):
        self.context = context
        self.entries: OrderedDict[tuple[int, int], RenderTargets] = OrderedDict()
        self.parking = parking_framebuffer(context)

    def get(self, size: tuple[int, int]) -> RenderTargets:
        size = (int(size[0]), int(size[1]))
        if size in self.entries:
            self.entries.move_to_end(size)
            return self.entries[size]
        self._make_room(size[0] * size[1] * BYTES_PER_PIXEL)
        targets = self._create(size)
        self.entries[size] = targets
        return targets

    def _make_room(self, needed: int) -> None:
        used = sum(w * h * BYTES_PER_PIXEL for w, h in self.entries)
        while self.entries and (len(self.entries) >= MAX_CACHED_SIZES or used + needed > MAX_CACHED_BYTES):
            (width, height), old = self.entries.popitem(last=False)
            self.parking.use()  # never release the bound framebuffer (the moderngl trap)
            old.release()
            used -= width * height * BYTES_PER_PIXEL

    def _create(self, size: tuple[int, int]) -> RenderTargets:
        """New targets of ``size``; whatever was created is released again when a step fails
        (a driver error, a depth buffer that is not 32-bit float)."""
        ctx = self.context.ctx
        check_gl_error(self.context, "the state before creating render targets")
        created = []
        try:
            for components, dtype in ((4, "f4"), (1, "f4"), (1, "i4"), (4, "f4")):
                created.append(ctx.texture(size, components, dtype=dtype))
            color, depth_copy, triangle, bary = created
            depth_buffer = depth_texture_32f(self.context, size)
            created.append(depth_buffer)
            framebuffer = ctx.framebuffer([color, depth_copy, triangle, bary], depth_buffer)
            created.append(framebuffer)
            check_gl_error(self.context, f"creating the render targets of size {size}")
        except BaseException:
            self.parking.use()  # never release the bound framebuffer (the moderngl trap)
            for item in reversed(created):
                item.release()
            raise
        return RenderTargets(size, color, depth_copy, triangle, bary, depth_buffer, framebuffer)

    def release(self) -> None:
        """Release every cached set of targets (the parking framebuffer stays bound, and alive)."""
        self.parking.use()
        while self.entries:
            _, old = self.entries.popitem(last=False)
            old.release()


def parking_framebuffer(context: GLContext):
    """The context's permanent 1 x 1 framebuffer, bound before anything is released (the
    moderngl trap of the module docstring); never released itself (``context.caches["parking"]``)."""
    parking = context.caches.get("parking")
    if parking is None:
        parking = context.caches["parking"] = context.ctx.framebuffer([context.ctx.renderbuffer((1, 1))])
    return parking


def render_targets(context: GLContext, size: tuple[int, int]) -> RenderTargets:
    """The (cached) render targets of ``size`` (W, H) in ``context`` (the cache lives on the
    context object: :attr:`GLContext.caches`)."""
    cache = context.caches.get("targets")
    if cache is None:
        cache = context.caches["targets"] = TargetCache(context)
    return cache.get(size)


def release_targets(context: GLContext) -> None:
    """Release the cached render targets of ``context`` (their memory back; the next render makes
    new ones)."""
    cache = context.caches.pop("targets", None)
    if cache is not None:
        cache.release()
