"""Render targets: the float32 textures a GL render writes, kept per framebuffer size.

One :class:`RenderTargets` per (W, H) and depth format: colour RGBA32F, an R32F copy of
gl_FragCoord.z, the triangle id R32I, barycentrics RGBA32F, and a depth buffer of the format
(DEPTH_COMPONENT32F by default, DEPTH_COMPONENT24 or DEPTH_COMPONENT16). Its storage is
specified with glTexImage2D and checked by asking the driver (internal format, depth bits,
component type: :data:`DEPTH_TEXTURE_FORMATS`). A unorm buffer is read back as floats, each of
which is mapped to the one code k whose k / (2^b - 1) it is (:func:`codes_from_readback`).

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
    GL_DEPTH_COMPONENT16,
    GL_DEPTH_COMPONENT24,
    GL_DEPTH_COMPONENT32F,
    GL_FLOAT,
    GL_UNSIGNED_NORMALIZED,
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
    depth_format: str = "float32"

    def release(self) -> None:
        for item in (self.framebuffer, self.color, self.depth_copy, self.triangle, self.bary, self.depth_buffer):
            item.release()

    def clear(self, context: GLContext, background: np.ndarray, depth: float = 1.0) -> None:
        """Bind and clear: colour to ``background`` (4,), depth copy and depth buffer to ``depth``
        (1.0; 0.0 for reversed Z), triangle id to -1, barycentrics to 0 (glClearBuffer*, so the
        integer target is cleared right)."""
        raw = context.raw
        self.framebuffer.use()
        floats = lambda *values: (ctypes.c_float * 4)(*values)  # noqa: E731
        raw.glClearBufferfv(GL_COLOR, COLOR, floats(*[float(v) for v in background]))
        raw.glClearBufferfv(GL_COLOR, DEPTH_COPY, floats(float(depth), 0.0, 0.0, 0.0))
        raw.glClearBufferiv(GL_COLOR, TRIANGLE, (ctypes.c_int * 4)(-1, 0, 0, 0))
        raw.glClearBufferfv(GL_COLOR, BARY, floats(0.0, 0.0, 0.0, 0.0))
        raw.glClearBufferfv(GL_DEPTH, 0, floats(float(depth), 0.0, 0.0, 0.0))

    def read(self) -> dict[str, np.ndarray]:
        """The targets as image arrays (row 0 = top): color (H, W, 4) float32, depth (H, W)
        float32 (the R32F copy), triangle_id (H, W) int64, bary (H, W, 3) float32 and
        depth_buffer (H, W) float32 (the depth buffer read back as floats); for a unorm buffer
        also depth_code (H, W) uint32, its codes (:func:`codes_from_readback`)."""
        width, height = self.size

        def image(texture, dtype, channels):
            data = np.frombuffer(texture.read(alignment=1), dtype=dtype)
            shape = (height, width) if channels == 1 else (height, width, channels)
            return window_rows_to_image(data.reshape(shape))  # glReadPixels: bottom row first

        arrays = {
            "color": image(self.color, np.float32, 4).copy(),
            "depth": image(self.depth_copy, np.float32, 1).copy(),  # gl_FragCoord.z, unclamped
            "triangle_id": image(self.triangle, np.int32, 1).astype(np.int64),
            "bary": image(self.bary, np.float32, 4)[..., :3].copy(),
            "depth_buffer": image(self.depth_buffer, np.float32, 1).copy(),
        }
        bits = UNORM_BITS.get(self.depth_format)
        if bits is not None:
            arrays["depth_code"] = codes_from_readback(arrays["depth_buffer"], bits)
            arrays["depth_format"] = self.depth_format
        return arrays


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

#: softraster's depth formats (softraster.depth_buffer.DEPTH_FORMATS) -> what :func:`depth_format`
#: must report for the GL texture made for them.
DEPTH_TEXTURE_FORMATS = {
    "float32": DEPTH_32F_FORMAT,
    "unorm24": {"internal format": GL_DEPTH_COMPONENT24, "depth bits": 24, "depth type": GL_UNSIGNED_NORMALIZED},
    "unorm16": {"internal format": GL_DEPTH_COMPONENT16, "depth bits": 16, "depth type": GL_UNSIGNED_NORMALIZED},
}

#: Bits of the unorm depth formats.
UNORM_BITS = {"unorm24": 24, "unorm16": 16}


def codes_from_readback(values: np.ndarray, bits: int) -> np.ndarray:
    """The unorm codes (H, W) uint32 of a b-bit depth buffer read back as floats (H, W) float32:
    for each value the code k (of the nearest three to ``value * (2^b - 1)``) whose
    float32(k / (2^b - 1)) is nearest it. GLUnavailableError when a value is not within half a
    step of its code (the buffer is then not the unorm lattice it was asked for)."""
    top = float((1 << bits) - 1)
    values = np.asarray(values, dtype=np.float64)
    nearest = np.rint(values * top)
    candidates = nearest[..., None] + np.array([-1.0, 0.0, 1.0])
    as_float = (np.clip(candidates, 0, top) / top).astype(np.float32).astype(np.float64)
    which = np.argmin(np.abs(as_float - values[..., None]), axis=-1)
    codes = np.clip(np.take_along_axis(candidates, which[..., None], axis=-1)[..., 0], 0, top)
    if values.size and np.max(np.abs(codes / top - values)) > 0.5 / top:
        raise GLUnavailableError(f"the {bits}-bit depth buffer read back values off its unorm lattice")
    return codes.astype(np.uint32)


def depth_texture_of(context: GLContext, size: tuple[int, int], fmt: str = "float32"):
    """A moderngl depth texture whose storage is the GL format of ``fmt`` (DEPTH_COMPONENT32F,
    DEPTH_COMPONENT24 or DEPTH_COMPONENT16), verified by querying its internal format, depth bits
    and component type (released again when anything fails)."""
    expected = DEPTH_TEXTURE_FORMATS[fmt]
    raw = context.raw
    texture = context.ctx.depth_texture(size)
    try:
        raw.glBindTexture(GL_TEXTURE_2D, texture.glo)
        raw.glTexImage2D(GL_TEXTURE_2D, 0, expected["internal format"], size[0], size[1], 0, GL_DEPTH_COMPONENT,
                         GL_FLOAT, None)
        raw.glBindTexture(GL_TEXTURE_2D, 0)
        found = depth_format(context, texture)
        if found != expected:
            raise GLUnavailableError(f"the driver did not give the {fmt} depth buffer asked for: {found}, expected "
                                     f"{expected}")
    except BaseException:
        texture.release()
        raise
    return texture


def depth_texture_32f(context: GLContext, size: tuple[int, int]):
    """A moderngl depth texture whose storage is DEPTH_COMPONENT32F, verified (released again
    when anything fails)."""
    return depth_texture_of(context, size, "float32")


class TargetCache:
    """Render targets per size, least recently used released first (see the module docstring)."""

    def __init__(self, context: GLContext):
        self.context = context
        # keys: (W, H) for the float32 depth buffer, (W, H, format) for the others
        self.entries: OrderedDict[tuple, RenderTargets] = OrderedDict()
        self.parking = parking_framebuffer(context)

    def get(self, size: tuple[int, int], depth_format: str = "float32") -> RenderTargets:
        size = (int(size[0]), int(size[1]))
        key = size if depth_format == "float32" else size + (depth_format,)
        if key in self.entries:
            self.entries.move_to_end(key)
            return self.entries[key]
        self._make_room(size[0] * size[1] * BYTES_PER_PIXEL)
        targets = self._create(size, depth_format)
        self.entries[key] = targets
        return targets

    def _make_room(self, needed: int) -> None:
        used = sum(key[0] * key[1] * BYTES_PER_PIXEL for key in self.entries)
        while self.entries and (len(self.entries) >= MAX_CACHED_SIZES or used + needed > MAX_CACHED_BYTES):
            (width, height, *_), old = self.entries.popitem(last=False)
            self.parking.use()  # never release the bound framebuffer (the moderngl trap)
            old.release()
            used -= width * height * BYTES_PER_PIXEL

    def _create(self, size: tuple[int, int], depth_format: str = "float32") -> RenderTargets:
        """New targets of ``size``; whatever was created is released again when a step fails
        (a driver error, a depth buffer that is not 32-bit float)."""
        ctx = self.context.ctx
        check_gl_error(self.context, "the state before creating render targets")
        created = []
        try:
            for components, dtype in ((4, "f4"), (1, "f4"), (1, "i4"), (4, "f4")):
                created.append(ctx.texture(size, components, dtype=dtype))
            color, depth_copy, triangle, bary = created
            depth_buffer = depth_texture_of(self.context, size, depth_format)
            created.append(depth_buffer)
            framebuffer = ctx.framebuffer([color, depth_copy, triangle, bary], depth_buffer)
            created.append(framebuffer)
            check_gl_error(self.context, f"creating the render targets of size {size}")
        except BaseException:
            self.parking.use()  # never release the bound framebuffer (the moderngl trap)
            for item in reversed(created):
                item.release()
            raise
        return RenderTargets(size, color, depth_copy, triangle, bary, depth_buffer, framebuffer, depth_format)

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


def render_targets(context: GLContext, size: tuple[int, int], depth_format: str = "float32") -> RenderTargets:
    """The (cached) render targets of ``size`` (W, H) with a depth buffer of ``depth_format`` in
    ``context`` (the cache lives on the context object: :attr:`GLContext.caches`)."""
    cache = context.caches.get("targets")
    if cache is None:
        cache = context.caches["targets"] = TargetCache(context)
    return cache.get(size, depth_format)


def release_targets(context: GLContext) -> None:
    """Release the cached render targets of ``context`` (their memory back; the next render makes
    new ones)."""
    cache = context.caches.pop("targets", None)
    if cache is not None:
        cache.release()
